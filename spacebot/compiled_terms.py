"""The arm's kinematic and dynamic terms at every grid point in one NumPy pass.

`SolvePathKinematics` needs, at each grid point of a Cartesian path (the base
at the identity pose, at rest): the end effector's position p_WE(q), the arm
columns of its translational Jacobian J(q), the mass matrix M(q), and at
(q, v = q'): the bias acceleration J'v and the bias term C(q, v) v.  Drake
computes each at one state per call; six calls a point cost about 17 us a
point in Python-to-Drake overhead alone (23 of the 37 ms of planning the
reference task at N = 1000).

Drake's own symbolic plant (`MultibodyPlant.ToSymbolic`) gives the same terms
as expressions in the arm's q and v.  This module turns them into one NumPy
function evaluated on all grid points at once.  Written here because pydrake
does not bind Drake's C++ code generator (`symbolic::CodeGen`), and SymPy's
route (`pydrake.symbolic.to_sympy`, then `lambdify` with `cse`) costs about
0.65 s a model, more than it saves below some 40 000 grid points; walking
Drake's expression trees with shared subexpressions (hash-consed on their
structure) costs 45-95 ms.  The numbers are Drake's expressions evaluated
in floating point: they agree with Drake's numeric calls to a few units in
the last place (tests/test_compiled_terms.py), not bit for bit.
"""

from __future__ import annotations

import logging

import numpy as np
import pydrake.symbolic as sym
from pydrake.multibody.tree import JacobianWrtVariable

_logger = logging.getLogger(__name__)

# Expressions Drake's plant builds from revolute and prismatic joints and a
# floating base held at constant values; any other kind (or a non-finite
# constant) makes `CompileArmTerms` give None (the caller keeps Drake's
# numeric calls).
_x, _y = sym.Variable("x"), sym.Variable("y")
# Each kind's function as `Expression.Unapply` gives it (the sums' and
# products' are private to pydrake, so they are taken from samples).
_KIND = {
    expression.Unapply()[0]: kind
    for kind, expression in [
        ("+", _x + _y), ("*", _x * _y), ("/", _x / _y), ("power", sym.pow(_x, _y)),
        ("sin", sym.sin(_x)), ("cos", sym.cos(_x)), ("tan", sym.tan(_x)),
        ("sqrt", sym.sqrt(_x)), ("abs", sym.abs(_x)), ("exp", sym.exp(_x)),
        ("log", sym.log(_x)), ("arcsin", sym.asin(_x)), ("arccos", sym.acos(_x)),
        ("arctan", sym.atan(_x)), ("arctan2", sym.atan2(_x, _y)),
    ]
}
_LEAF = sym.Expression(_x).Unapply()[0]  # a constant's or a variable's
# The walk visits every node of Drake's trees, shared subtrees again each
# time: about 14 000 for the paper's arm (45-95 ms), 10^5 to 10^6 for a 6- or
# 7-DOF arm (seconds).  Past this many the walk stops and the caller keeps
# Drake's calls.
MAX_NODES = 40_000


class _Unsupported(Exception):
    pass


class _Emitter:
    """Straight-line NumPy code for a set of Drake expressions, each distinct
    subexpression computed once (a node's key is its kind and its operands'
    names, so equal subtrees get one name)."""

    def __init__(self, names: dict):
        self.names = names  # Variable.get_id() -> argument name
        self.lines: list[str] = []
        self.keys: dict = {}
        self.nodes = 0

    def _new(self, key, code: str) -> str:
        name = self.keys.get(key)
        if name is None:
            name = f"t{len(self.keys)}"
            self.keys[key] = name
            self.lines.append(f"    {name} = {code}")
        return name

    def operand(self, e) -> str:
        """The name (or literal) holding expression e."""
        self.nodes += 1
        if self.nodes > MAX_NODES:
            raise _Unsupported(f"more than {MAX_NODES} expression nodes")
        fn, args = e.Unapply()
        if fn is _LEAF:
            (leaf,) = args
            if isinstance(leaf, float):
                if not np.isfinite(leaf):
                    raise _Unsupported(f"a constant {leaf}")  # no literal for it
                return repr(leaf)
            name = self.names.get(leaf.get_id())
            if name is None:
                raise _Unsupported(f"unknown variable {leaf}")
            return name
        kind = _KIND.get(fn)
        if kind is None:
            raise _Unsupported(f"expression {e}")
        if kind in ("+", "*"):
            # Unapply gives the constant first, then the terms (factors).
            constant = float(args[0])
            if not np.isfinite(constant):
                raise _Unsupported(f"a constant {constant}")
            terms = [self.operand(a) for a in args[1:]]
            parts = ([] if constant == (kind == "*") else [repr(constant)]) + terms
            return self._new((kind, constant, *terms), f" {kind} ".join(parts))
        operands = [self.operand(a) for a in args]
        if kind == "power" and operands[1] == "2.0":
            base = operands[0]
            return self._new((kind, *operands), f"{base} * {base}")
        if kind == "/":
            return self._new((kind, *operands), " / ".join(operands))
        return self._new((kind, *operands), f"np.{kind}({', '.join(operands)})")

    def Function(self, arguments: list[str], outputs: list, name: str):
        """def name(arguments): every output's column, shape (N, len(outputs))."""
        columns = [self.operand(e if isinstance(e, sym.Expression) else sym.Expression(e))
                   for e in outputs]
        body = [f"def {name}({', '.join(arguments)}, out):", *self.lines]
        body += [f"    out[:, {i}] = {c}" for i, c in enumerate(columns)]
        body.append("    return out")
        namespace = {"np": np}
        exec(compile("\n".join(body), f"<spacebot.compiled_terms.{name}>", "exec"),
             namespace)
        self.lines, self.keys, self.nodes = [], {}, 0
        return namespace[name], len(outputs)


class ArmTerms:
    """p_WE, J (arm columns), M at joint angles q and J'v, C(q, v) v at (q, v),
    for many points at once (the base at the identity pose, at rest)."""

    def __init__(self, robot):
        plant = robot.plant.ToSymbolic()
        context = plant.CreateDefaultContext()
        na = robot.num_arm_joints
        nq, nv = plant.num_positions(), plant.num_velocities()
        self.na, self.nv = na, nv
        q = sym.MakeVectorContinuousVariable(na, "q")
        v = sym.MakeVectorContinuousVariable(na, "v")
        x = np.array(
            [sym.Expression(c) for c in
             np.concatenate([robot.FullPositions(np.zeros(na)), np.zeros(nv)])]
        )
        x[robot.arm_q_indices] = q
        x[nq + robot.arm_v_indices] = v
        plant.SetPositionsAndVelocities(context, x)
        frame_E = plant.get_frame(robot.end_effector_frame.index())
        frame_W = plant.world_frame()
        origin, wrt = np.zeros(3), JacobianWrtVariable.kV
        p = plant.CalcPointsPositions(context, frame_E, origin, frame_W)[:, 0]
        J = plant.CalcJacobianTranslationalVelocity(
            context, wrt, frame_E, origin, frame_W, frame_W)[:, robot.arm_v_indices]
        M = plant.CalcMassMatrix(context)
        bias = plant.CalcBiasTranslationalAcceleration(
            context, wrt, frame_E, origin, frame_W, frame_W)[:, 0]
        tau = plant.CalcBiasTerm(context)
        names = {var.get_id(): f"q{i}" for i, var in enumerate(q)}
        names.update({var.get_id(): f"v{i}" for i, var in enumerate(v)})
        emit = _Emitter(names)
        qs, vs = [f"q{i}" for i in range(na)], [f"v{i}" for i in range(na)]
        self._positions, self._num_positions = emit.Function(
            qs, [*p, *J.ravel(), *M.ravel()], "positions")
        self._velocities, self._num_velocities = emit.Function(
            qs + vs, [*bias, *tau], "velocities")

    def Positions(self, q: np.ndarray):
        """p_WE (N, 3), J (N, 3, na), M (N, nv, nv) at q (N, na)."""
        N, na, nv = len(q), self.na, self.nv
        out = self._positions(*q.T, out=np.empty((N, self._num_positions)))
        return (out[:, :3], out[:, 3:3 + 3 * na].reshape(N, 3, na),
                out[:, 3 + 3 * na:].reshape(N, nv, nv))

    def Velocities(self, q: np.ndarray, v: np.ndarray):
        """J'v (N, 3) and C(q, v) v (N, nv) at q, v (N, na) each."""
        out = self._velocities(*q.T, *v.T, out=np.empty((len(q), self._num_velocities)))
        return out[:, :3], out[:, 3:]


def CompileArmTerms(robot) -> ArmTerms | None:
    """The robot's compiled terms, or None where its expressions are of a
    kind this module does not translate (or too many)."""
    try:
        return ArmTerms(robot)
    except _Unsupported as e:
        _logger.debug("%s: Drake's calls for the arm's terms (%s)", robot.system_file, e)
    except (RuntimeError, RecursionError) as e:  # Drake's scalar conversion, a deep tree
        _logger.warning("%s: the arm's terms did not compile (%s); Drake's calls "
                        "instead", robot.system_file, e)
    return None


__all__ = ["ArmTerms", "CompileArmTerms", "MAX_NODES"]
