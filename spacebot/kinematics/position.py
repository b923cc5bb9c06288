"""Inverse kinematics of a non-redundant arm along a position or joint path:
q(S), q'(S), q''(S).

The base is held at the identity pose, so the world frame W coincides with
the spacecraft frame B and task paths (p_BE) are world positions.

q(S) comes from the closed form of the paper's arm (a roll joint followed by a
planar two-link arm) or, for any non-redundant arm, from Newton's method with
continuation along S.  The derivatives are exact, from Drake's Jacobian J and
bias acceleration J'q':  J q' = P',  J q'' = P'' - J'q'.
"""

import logging

import numpy as np
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.solvers import Solve

from spacebot.core.errors import ConfigError, SingularityError, UnreachableError
from spacebot.kinematics.common import (
    DEFAULT_SINGULARITY_TOLERANCE,
    ArmKinematics,
    CompiledTerms,
    PathKinematics,
)
from spacebot.path.curves import Path
from spacebot.system.model import SpaceRobot, contiguous_index

_logger = logging.getLogger(__name__)

def _positions_and_jacobians(kin: ArmKinematics, q: np.ndarray):
    """p_WE (N, 3), the arm columns of its translational Jacobian (N, 3, na)
    and the mass matrix M(q) (N, nv, nv) at joint angles q (N, na), one reused
    context (M from the same cached position kinematics)."""
    plant, context, robot = kin.plant, kin.context, kin.robot
    N, nv = len(q), plant.num_velocities()
    # Every grid point's full position vector at once; the loop only calls Drake.
    positions = np.tile(robot.FullPositions(np.zeros(robot.num_arm_joints)), (N, 1))
    positions[:, robot.arm_q_indices] = q
    p = np.empty((N, 3, 1))
    J = np.empty((N, 3, nv))
    M = np.empty((N, nv, nv))
    origin = np.zeros(3)
    wrt = JacobianWrtVariable.kV
    frame_E, frame_W = kin.frame_E, kin.frame_W
    SetPositions = plant.SetPositions
    PointsPositions = plant.CalcPointsPositions
    Jacobian = plant.CalcJacobianTranslationalVelocity
    MassMatrix = plant.CalcMassMatrix
    for k in range(N):
        SetPositions(context, positions[k])
        p[k] = PointsPositions(context, frame_E, origin, frame_W)
        J[k] = Jacobian(context, wrt, frame_E, origin, frame_W, frame_W)
        M[k] = MassMatrix(context)
    return p[:, :, 0], J[:, :, contiguous_index(kin.cols)], M


def _bias_accelerations(kin: ArmKinematics, q: np.ndarray, v: np.ndarray):
    """The end effector's bias acceleration J'v (N, 3) and the plant's inverse
    dynamics at vdot = 0 (N, nv) at q, v (N, na) each (the base at the
    identity pose, at rest), from the same cached velocity kinematics.  With
    no applied forces that is Drake's bias term C(q, v) v (the same numbers,
    one call about 1 us cheaper than CalcInverseDynamics)."""
    plant, context, robot = kin.plant, kin.context, kin.robot
    nq, nv = plant.num_positions(), plant.num_velocities()
    x = np.concatenate(
        [robot.FullPositions(np.zeros(robot.num_arm_joints)), np.zeros(nv)]
    )
    states = np.tile(x, (len(q), 1))
    states[:, robot.arm_q_indices] = q
    states[:, nq + robot.arm_v_indices] = v
    out = np.empty((len(q), 3, 1))
    tau = np.empty((len(q), nv))
    origin = np.zeros(3)
    wrt = JacobianWrtVariable.kV
    frame_E, frame_W = kin.frame_E, kin.frame_W
    SetState = plant.SetPositionsAndVelocities
    Bias = plant.CalcBiasTranslationalAcceleration
    BiasTerm = plant.CalcBiasTerm
    for k in range(len(q)):
        SetState(context, states[k])
        out[k] = Bias(context, wrt, frame_E, origin, frame_W, frame_W)
        tau[k] = BiasTerm(context)
    return out[:, :, 0], tau


def _paper_closed_form(robot, kin: ArmKinematics, points, elbow_sign, tol):
    """The paper's arm: roll phi4 about X, then a planar arm in (phi5, phi6)."""
    if robot.num_arm_joints != 3:
        raise ConfigError("paper_closed_form inverse kinematics needs 3 arm joints")
    kin.set(np.zeros(3))
    j4, j5, j6 = robot.arm_joints
    p_M = kin.frame_origin(j4.frame_on_child())
    L1 = np.linalg.norm(kin.frame_origin(j6.frame_on_child()) - p_M)
    L2 = np.linalg.norm(kin.position() - kin.frame_origin(j6.frame_on_child()))
    d = points.p - p_M
    h = np.hypot(d[:, 1], d[:, 2])  # distance of E from the roll axis
    r2 = d[:, 0] ** 2 + h**2
    c6 = (r2 - L1**2 - L2**2) / (2 * L1 * L2)
    # Round-off may put a point at full stretch a few 1e-16 beyond |c6| = 1:
    # that is the stretched-arm singularity below, not out of reach.
    bad = np.flatnonzero(np.abs(c6) > 1.0 + 1e-12)
    if bad.size:
        k = int(bad[0])
        raise UnreachableError(
            f"path point S = {points.s[k]:.6g} m, p_BE = "
            f"{np.round(points.p[k], 6).tolist()} is out of reach (distance "
            f"{np.sqrt(r2[k]):.6g} m from the shoulder; reach {abs(L1 - L2):.6g}.."
            f"{L1 + L2:.6g} m)"
        )
    phi6 = elbow_sign * np.arccos(np.clip(c6, -1.0, 1.0))
    _check_singular(points.s, h, "the wrist is on the phi4 axis (distance", "m)", tol)
    _check_singular(
        points.s, np.abs(np.sin(phi6)), "the arm is stretched or folded (|sin phi6|",
        ")", tol,
    )
    phi4 = np.unwrap(np.arctan2(d[:, 1], -d[:, 2]))
    phi5 = np.unwrap(
        np.arctan2(h, d[:, 0]) - np.arctan2(L2 * np.sin(phi6), L1 + L2 * np.cos(phi6))
    )
    return np.column_stack([phi4, phi5, phi6])


def _check_singular(s, measure, what, unit, tol):
    bad = np.flatnonzero(measure < tol)
    if bad.size:
        k = int(bad[np.argmin(measure[bad])])
        raise SingularityError(
            f"path passes through a singularity at S = {s[k]:.6g}: {what} "
            f"{measure[k]:.3g} {unit} < tolerance {tol:g}"
        )


def _initial_guess(robot, kin, p0, elbow_sign):
    """A first IK solution by Drake's InverseKinematics, on the elbow branch."""
    plant = robot.plant
    best = None
    rng = np.random.default_rng(0)
    for trial in range(20):
        ik = InverseKinematics(plant, with_joint_limits=True)
        ik.AddPositionConstraint(
            robot.end_effector_frame, np.zeros(3), plant.world_frame(), p0, p0
        )
        q_var = ik.q()
        seed = robot.FullPositions(rng.uniform(-np.pi, np.pi, robot.num_arm_joints))
        prog = ik.get_mutable_prog()
        base = slice(robot.base_q_start, robot.base_q_start + 7)
        prog.AddBoundingBoxConstraint(seed[base], seed[base], q_var[base])
        result = Solve(prog, seed)
        if result.is_success():
            q_arm = robot.ArmPositions(result.GetSolution(q_var))
            # The branch is the sign of phi6 as an angle (phi6 = 4.4 rad is
            # the elbow of -1.9 rad): the sign of sin(phi6).
            if np.sign(np.sin(q_arm[-1])) == elbow_sign:
                return q_arm
            best = q_arm if best is None else best
    if best is None:
        raise UnreachableError(
            f"path point S = 0, p_BE = {np.round(p0, 6).tolist()} is out of reach "
            "(Drake's InverseKinematics found no solution)"
        )
    raise UnreachableError(
        f"no solution with elbow_sign {elbow_sign:+d} at S = 0, p_BE = "
        f"{np.round(p0, 6).tolist()}"
    )


def _newton(robot, kin, points, elbow_sign, tol, q_guess=None):
    """Newton's method with continuation along S, using Drake's Jacobian."""
    if robot.num_arm_joints != 3:
        raise ConfigError(
            f"a task-space path needs a 3-joint arm (non-redundant), this one has "
            f"{robot.num_arm_joints}; give a joint_spline path instead"
        )
    q = np.zeros((len(points.s), 3))
    if q_guess is None:
        q_k = _initial_guess(robot, kin, points.p[0], elbow_sign)
    else:
        q_k = np.asarray(q_guess, dtype=float)
    for k in range(len(points.s)):
        if k > 0:  # predictor: first-order step along the path
            kin.set(q[k - 1])
            q_k = q[k - 1] + np.linalg.solve(kin.jacobian(), points.dp[k - 1]) * (
                points.s[k] - points.s[k - 1]
            )
        for _ in range(50):
            kin.set(q_k)
            error = points.p[k] - kin.position()
            if np.linalg.norm(error) < 1e-12:
                break
            J = kin.jacobian()
            sigma_min = np.linalg.svd(J, compute_uv=False)[-1]
            if sigma_min < tol:
                raise SingularityError(
                    f"path passes through a singularity at S = {points.s[k]:.6g}: "
                    f"smallest singular value of J {sigma_min:.3g} < tolerance {tol:g}"
                )
            q_k = q_k + np.linalg.solve(J, error)
        else:
            raise UnreachableError(
                f"path point S = {points.s[k]:.6g}, p_BE = "
                f"{np.round(points.p[k], 6).tolist()}: Newton's method did not "
                "converge (out of reach?)"
            )
        q[k] = q_k
    return q


def SolvePositionPathKinematics(
    robot: SpaceRobot,
    path: Path,
    s: np.ndarray,
    elbow_sign: int = 1,
    singularity_tolerance: float = DEFAULT_SINGULARITY_TOLERANCE,
    q_guess: np.ndarray | None = None,
) -> PathKinematics:
    """q(S), q'(S), q''(S) of the arm at grid points s (N,) along path.

    q_guess (na,): for the Newton solver, a start near the wanted IK branch
    at S = 0 (default: Drake's InverseKinematics on the elbow_sign branch).
    """
    points = path.Evaluate(s)
    kin = ArmKinematics(robot)
    na = robot.num_arm_joints
    if path.space == "joint":
        if points.p.shape[1] != na:
            raise ConfigError(
                f"joint path waypoints have {points.p.shape[1]} angles, the arm has "
                f"{na} joints"
            )
        q, dq, ddq = points.p, points.dp, points.ddp
        p_BE = np.empty((len(s), 3))
        for k in range(len(s)):
            kin.set(q[k])
            p_BE[k] = kin.position()
        return PathKinematics(points.s, q, dq, ddq, p_BE)

    if robot.config.inverse_kinematics == "paper_closed_form":
        q = _paper_closed_form(robot, kin, points, elbow_sign, singularity_tolerance)
    else:
        q = _newton(robot, kin, points, elbow_sign, singularity_tolerance, q_guess)
    # M(q) and ID(q, q', 0) on the way: CalcPathDynamics would set every
    # grid point's state again for them (IK + m*, b* of the reference task at
    # N = 1000: 28.7 -> 25.6 ms CPU, measured interleaved).
    # All grid points in one pass of the plant's compiled expressions where
    # they apply (`spacebot.system.compiled_terms`; Drake's calls to a few ulps).
    terms = CompiledTerms(robot, len(q))
    p_BE, J, M = (terms.Positions(q) if terms is not None
                  else _positions_and_jacobians(kin, q))
    dq = np.linalg.solve(J, points.dp[:, :, None])[:, :, 0]
    bias, tau = (terms.Velocities(q, dq) if terms is not None
                 else _bias_accelerations(kin, q, dq))
    ddq = np.linalg.solve(J, (points.ddp - bias)[:, :, None])[:, :, 0]
    residual = np.max(np.linalg.norm(p_BE - points.p, axis=1))
    if residual > 1e-9:
        raise ConfigError(
            f"{robot.system_file}: inverse kinematics misses the path by "
            f"{residual:.3g} m; is inverse_kinematics right for this arm?"
        )
    return PathKinematics(points.s, q, dq, ddq, p_BE, M, tau, robot.plant)
