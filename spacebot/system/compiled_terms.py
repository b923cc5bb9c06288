"""The arm's kinematic and dynamic terms at every grid point in one NumPy pass.

`SolvePathKinematics` needs, at each grid point of a Cartesian path (the base
at the identity pose, at rest): the end effector's position p_WE(q), the arm
columns of its translational Jacobian J(q), the mass matrix M(q), and at
(q, v = q'): the bias acceleration J'v and the bias term C(q, v) v.  Drake
computes each at one state per call; six calls a point cost about 17 us a
point in Python-to-Drake overhead alone (23 of the 37 ms of planning the
reference task at N = 1000).  The pose-path IK of the 6- and 7-joint arms
(`spacebot.kinematics.pose`) likewise needs the end effector's pose, spatial
Jacobian and spatial bias acceleration at every point of its Newton steps
(`PoseTerms`; their mass matrix and bias term stay Drake's calls).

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

import collections
import logging
import threading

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
# time: about 14 000 for the paper's arm's five terms (45-95 ms), 6 800 and
# 17 300 for the 7-DOF arm's two pose functions (0.08-0.14 s for both), 10^5
# to 10^6 for a 6- or 7-DOF arm's mass matrix and bias term (seconds).  Past
# this many (per function) the walk stops and the caller keeps Drake's calls.
MAX_NODES = 40_000


# The compiled functions of this process, by their expressions' text (the
# most recently used _KEPT_FUNCTIONS).
_FUNCTIONS: collections.OrderedDict = collections.OrderedDict()
_FUNCTIONS_LOCK = threading.Lock()
_KEPT_FUNCTIONS = 32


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
        """def name(arguments): every output's column, shape (N, len(outputs)).

        Functions are kept (`_FUNCTIONS`) under the outputs' text: Drake
        prints an expression whole, constants to 17 digits, so equal text is
        the same expression, and a second robot of the same model (another
        instance, a worker's, a mode's) costs the printing (a few ms), not
        the walk."""
        outputs = [e if isinstance(e, sym.Expression) else sym.Expression(e)
                   for e in outputs]
        key = (name, tuple(arguments), tuple(e.to_string() for e in outputs))
        with _FUNCTIONS_LOCK:  # robots may be built on threads (a Dask executor)
            kept = _FUNCTIONS.get(key)
            if kept is not None:
                _FUNCTIONS.move_to_end(key)
                return kept
        columns = [self.operand(e) for e in outputs]
        body = [f"def {name}({', '.join(arguments)}, out):", *self.lines]
        body += [f"    out[:, {i}] = {c}" for i, c in enumerate(columns)]
        body.append("    return out")
        namespace = {"np": np}
        exec(compile("\n".join(body), f"<spacebot.system.compiled_terms.{name}>", "exec"),
             namespace)
        self.lines, self.keys, self.nodes = [], {}, 0
        function = namespace[name], len(outputs)
        with _FUNCTIONS_LOCK:
            _FUNCTIONS[key] = function
            while len(_FUNCTIONS) > _KEPT_FUNCTIONS:
                _FUNCTIONS.popitem(last=False)
        return function


class _SymbolicArm:
    """The robot's symbolic plant at the arm's q, v (variables) with the base
    at the identity pose, at rest: its context, frames and argument names."""

    def __init__(self, robot):
        plant = robot.plant.ToSymbolic()
        self.plant, self.context = plant, plant.CreateDefaultContext()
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
        plant.SetPositionsAndVelocities(self.context, x)
        self.frame_E = plant.get_frame(robot.end_effector_frame.index())
        self.frame_W = plant.world_frame()
        self.cols = robot.arm_v_indices
        names = {var.get_id(): f"q{i}" for i, var in enumerate(q)}
        names.update({var.get_id(): f"v{i}" for i, var in enumerate(v)})
        self.emit = _Emitter(names)
        self.qs, self.vs = [f"q{i}" for i in range(na)], [f"v{i}" for i in range(na)]

    def frames(self):
        """(context, frame_E, origin, frame_W, wrt) for Drake's calls."""
        return (self.context, self.frame_E, np.zeros(3), self.frame_W,
                JacobianWrtVariable.kV)


class ArmTerms:
    """p_WE, J (arm columns), M at joint angles q and J'v, C(q, v) v at (q, v),
    for many points at once (the base at the identity pose, at rest)."""

    def __init__(self, robot):
        arm = _SymbolicArm(robot)
        plant, (context, frame_E, origin, frame_W, wrt) = arm.plant, arm.frames()
        self.na, self.nv = arm.na, arm.nv
        p = plant.CalcPointsPositions(context, frame_E, origin, frame_W)[:, 0]
        J = plant.CalcJacobianTranslationalVelocity(
            context, wrt, frame_E, origin, frame_W, frame_W)[:, arm.cols]
        M = plant.CalcMassMatrix(context)
        bias = plant.CalcBiasTranslationalAcceleration(
            context, wrt, frame_E, origin, frame_W, frame_W)[:, 0]
        tau = plant.CalcBiasTerm(context)
        self._positions, self._num_positions = arm.emit.Function(
            arm.qs, [*p, *J.ravel(), *M.ravel()], "positions")
        self._velocities, self._num_velocities = arm.emit.Function(
            arm.qs + arm.vs, [*bias, *tau], "velocities")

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


class PoseTerms:
    """The end effector's pose p_WE, R_WE and spatial Jacobian J (arm columns,
    rows [w; v]) at q and its spatial bias acceleration J'v [w'; a] at (q, v),
    for many points at once: the pose-path IK's terms
    (`spacebot.kinematics.pose`).  The mass matrix and bias term of a 6- or
    7-joint arm are left out: their trees take seconds to walk (1.8 s and
    3.6 s for the 7-DOF arm), the kinematics' 0.08-0.14 s."""

    def __init__(self, robot):
        arm = _SymbolicArm(robot)
        plant, (context, frame_E, origin, frame_W, wrt) = arm.plant, arm.frames()
        self.na = arm.na
        X = plant.CalcRelativeTransform(context, frame_W, frame_E).GetAsMatrix34()
        J = plant.CalcJacobianSpatialVelocity(
            context, wrt, frame_E, origin, frame_W, frame_W)[:, arm.cols]
        bias = plant.CalcBiasSpatialAcceleration(
            context, wrt, frame_E, origin, frame_W, frame_W).get_coeffs()
        self._poses, self._num_poses = arm.emit.Function(
            arm.qs, [*X.ravel(), *J.ravel()], "poses")
        self._bias, self._num_bias = arm.emit.Function(
            arm.qs + arm.vs, list(bias), "spatial_bias")

    def Poses(self, q: np.ndarray):
        """p_WE (N, 3), R_WE (N, 3, 3) and J (N, 6, na) at q (N, na)."""
        N = len(q)
        out = self._poses(*q.T, out=np.empty((N, self._num_poses)))
        X = out[:, :12].reshape(N, 3, 4)
        return X[:, :, 3], X[:, :, :3], out[:, 12:].reshape(N, 6, self.na)

    def SpatialBias(self, q: np.ndarray, v: np.ndarray):
        """J'v (N, 6), [w'; a], at q, v (N, na) each."""
        return self._bias(*q.T, *v.T, out=np.empty((len(q), self._num_bias)))


def _Compile(cls, robot):
    try:
        return cls(robot)
    except _Unsupported as e:
        _logger.debug("%s: Drake's calls for the arm's terms (%s)", robot.system_file, e)
    except (RuntimeError, RecursionError) as e:  # Drake's scalar conversion, a deep tree
        _logger.warning("%s: the arm's terms did not compile (%s); Drake's calls "
                        "instead", robot.system_file, e)
    return None


def CompileArmTerms(robot) -> ArmTerms | None:
    """The robot's compiled terms, or None where its expressions are of a
    kind this module does not translate (or too many)."""
    return _Compile(ArmTerms, robot)


def CompilePoseTerms(robot) -> PoseTerms | None:
    """The robot's compiled pose terms, or None (as `CompileArmTerms`)."""
    return _Compile(PoseTerms, robot)


__all__ = ["ArmTerms", "CompileArmTerms", "CompilePoseTerms", "MAX_NODES", "PoseTerms"]
