"""The libraries a user would otherwise pick, set up on spacebot's problems.

* ``toppra`` (the library, a benchmark-only dependency): its
  `SecondOrderConstraint` with the same inverse dynamics spacebot uses (Drake's
  floating-base `CalcInverseDynamics` with the base held still, base rows
  through the jet allocation), the same jet and motor limits, on the same joint
  path q(S) (spacebot's inverse kinematics, exact q', q'').  toppra's
  ``Interpolation`` discretisation imposes the limits at both ends of every
  interval, exactly spacebot's discrete model; its default ``Collocation``
  imposes them at the grid points only (with S'' of the interval to the
  right), which allows slightly more and so finds a slightly shorter time.
* Drake's `Toppra`: on the case its class accepts, a joint-space path on the
  welded-base arm with joint-torque limits (no jets), on the same grid.

Each function returns (optimal time [s], detail dict) and is meant to be
timed end to end by the caller.
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.tree import MultibodyForces

from spacebot.core.errors import InfeasibleError
from spacebot.dynamics.rows import UniformGrid
from spacebot.kinematics.solve import SolvePathKinematics
from spacebot.path.curves import Path
from spacebot.planning.drake_toppra import JointPathPolynomial, SolveDrakeToppra
from spacebot.planning.timing import times_from_speeds
from spacebot.system.model import SpaceRobot


def toppra_available() -> bool:
    """True when the toppra library is installed (make bench installs it)."""
    try:
        _toppra()
    except ImportError:
        return False
    return True


def _toppra():
    import toppra  # benchmark-only dependency (benchmarks/requirements.txt)
    import toppra.algorithm
    import toppra.constraint
    import toppra.interpolator

    return toppra


class InverseDynamics:
    """w = [jet forces (nj); motor torques (na)] of the arm's (q, q', q'')
    with the base held still: Drake's floating-base inverse dynamics, the base
    rows through the allocation (one reused context, one 6x6 map)."""

    def __init__(self, robot: SpaceRobot):
        plant = robot.plant
        self.plant = plant
        self.context = plant.CreateDefaultContext()
        self.forces = MultibodyForces(plant)
        nq, nv = plant.num_positions(), plant.num_velocities()
        na = robot.num_arm_joints
        self.x = np.concatenate([robot.FullPositions(np.zeros(na)), np.zeros(nv)])
        self.vdot = np.zeros(nv)
        self.q_at, self.v_at = robot.arm_q_indices, nq + robot.arm_v_indices
        self.arm = robot.arm_v_indices
        self.base = slice(robot.base_v_start, robot.base_v_start + 6)
        # Base generalized forces -> jet forces, a constant linear map.
        to_wrench = robot.BaseWrenchAboutCm(np.eye(6), np.eye(3))
        self.to_jets = robot.allocation_pseudo_inverse @ to_wrench

    def __call__(self, q, qd, qdd):
        self.x[self.q_at] = q
        self.x[self.v_at] = qd
        self.vdot[self.arm] = qdd
        self.plant.SetPositionsAndVelocities(self.context, self.x)
        tau = self.plant.CalcInverseDynamics(self.context, self.vdot, self.forces)
        return np.concatenate([self.to_jets @ tau[self.base], tau[self.arm]])


def MakeJointPath(robot: SpaceRobot, path: Path, elbow_sign: int = 1):
    """The joint path q(S) as a toppra geometric path: spacebot's inverse
    kinematics (exact q', q'') wherever toppra evaluates it."""
    toppra = _toppra()

    class SpacebotJointPath(toppra.interpolator.AbstractGeometricPath):
        def __init__(self):
            self._cache = (None, None)

        def _kinematics(self, s):
            s = np.atleast_1d(np.asarray(s, dtype=float))
            key, kin = self._cache
            if key is None or key.shape != s.shape or not np.array_equal(key, s):
                kin = SolvePathKinematics(robot, path, s, elbow_sign)
                self._cache = (s.copy(), kin)
            return kin

        def __call__(self, path_positions, order=0):
            kin = self._kinematics(path_positions)
            out = (kin.q, kin.dq, kin.ddq)[order]
            return out if np.ndim(path_positions) else out[0]

        @property
        def dof(self):
            return robot.num_arm_joints

        @property
        def path_interval(self):
            return np.array([0.0, path.length])

    return SpacebotJointPath()


def SolveToppraLibrary(
    robot: SpaceRobot,
    path: Path,
    num_points: int,
    lower: np.ndarray,
    upper: np.ndarray,
    elbow_sign: int = 1,
    discretization: str = "interpolation",
    joint_path=None,
) -> tuple[float, dict]:
    """toppra's time-optimal parametrization of path under lower <= w <= upper
    (K,) each, w = [jet forces; motor torques], on spacebot's uniform grid of
    num_points.  joint_path: a toppra path to use instead of spacebot's IK
    (e.g. a spline through q at the grid)."""
    toppra = _toppra()
    s = UniformGrid(path.length, num_points)
    geometric = MakeJointPath(robot, path, elbow_sign) if joint_path is None else joint_path
    K = len(lower)
    F = np.vstack([np.eye(K), -np.eye(K)])
    g = np.concatenate([upper, -np.asarray(lower)])
    scheme = {
        "interpolation": toppra.constraint.DiscretizationType.Interpolation,
        "collocation": toppra.constraint.DiscretizationType.Collocation,
    }[discretization]
    constraint = toppra.constraint.SecondOrderConstraint(
        InverseDynamics(robot), lambda q: F, lambda q: g, robot.num_arm_joints,
        discretization_scheme=scheme,
    )
    instance = toppra.algorithm.TOPPRA(
        [constraint], geometric, gridpoints=s, solver_wrapper="seidel"
    )
    _, sd, _ = instance.compute_parameterization(0.0, 0.0)
    if sd is None or not np.all(np.isfinite(sd)):
        raise InfeasibleError(f"toppra found no parametrization ({discretization})")
    t = times_from_speeds(s, np.maximum(sd, 0.0))
    return float(t[-1]), {"sdot": sd, "discretization": discretization}


def SplineJointPath(robot: SpaceRobot, path: Path, num_points: int, elbow_sign: int = 1):
    """A user's usual toppra path: `toppra.SplineInterpolator` (a cubic spline)
    through spacebot's q at the grid points, its derivatives the spline's."""
    toppra = _toppra()
    s = UniformGrid(path.length, num_points)
    kin = SolvePathKinematics(robot, path, s, elbow_sign)
    return toppra.SplineInterpolator(s, kin.q)


def SolveDrakeToppraOnGrid(
    robot: SpaceRobot,
    path,
    num_points: int,
    motor_torque_Nm: float,
    discretization: str = "interpolation",
) -> tuple[float, dict]:
    """Drake's Toppra on a joint-space spline path, welded-base arm, symmetric
    joint-torque limits, with grid points at the spline parameters of
    spacebot's uniform arc-length grid (so both solve on the same grid)."""
    q_u = JointPathPolynomial(path)
    u = path.ParameterAt(UniformGrid(path.length, num_points))
    u[0], u[-1] = q_u.start_time(), q_u.end_time()
    duration = SolveDrakeToppra(robot, path, motor_torque_Nm, num_points,
                                discretization, gridpoints=u)
    return duration, {"discretization": discretization}
