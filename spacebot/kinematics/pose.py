"""Inverse kinematics of 6- and 7-joint arms along pose paths.

The base is held at the identity pose (W = B).  The task is the end
effector's spatial velocity in Drake's order, V = [w; v] (angular first), with
Drake's spatial Jacobian J (6, na) and bias acceleration J'q':

    J q' = x' = [w(S); p'(S)],     J q'' = x'' - J'q' = [w'(S); p''(S)] - J'q'.

A 6-joint arm: J is square; q(S) by Newton's method on the pose error
[log(R_des R^T); p_des - p], q', q'' from the two equations above, exact.

A 7-joint arm has one self-motion per pose.  It is resolved by a named
secondary objective, at velocity level in the null vector n of J:
q' = J^+ x' + n alpha(q, S), with

- "posture": alpha = k n.(q_nom - q), k = POSTURE_GAIN (gradient projection,
  Liegeois): the self-motion pulls the arm toward its nominal posture;
- "reaction": alpha minimises |G q'|^2 + lambda alpha^2 with G the map from
  joint rates to the jet forces that cancel the base reaction of the arm's
  acceleration: G = A^+ T H_bm (H_bm the base-arm block of the mass matrix,
  T the shift of its base wrench to the base centre of mass in B, A^+ the
  jets' allocation): the least-squares form of Nenchev's reaction null space
  (with 6 reaction components and one self-motion the reaction cannot vanish,
  so the arm picks the least).  That is the part of the jets' load that
  multiplies S'' (the "m" rows): alpha = -(Gn . G J^+ x') / (|Gn|^2 + lambda).

This velocity field is integrated once along the path (the midpoint rule on
TRACK_INTERVALS steps, the knots then projected back onto the pose; its
O(h^2) error only bends psi, which stays smooth: q(S) below is exact for the
psi it gives), which gives
the self-motion as one joint's angle psi(S) = q_r(S) (the joint whose share
of the self-motion is largest all along), a quintic spline through the
integrated angles.  Then q(S) is, at any S, the exact solution of the square
system [pose(q) = pose(S); q_r = psi(S)], and q', q'' are exact from the
augmented Jacobian [J; e_r^T] with psi', psi'':  the same function of S on any
grid, continuous, with derivatives that match finite differences.

Points off the track's knots start Newton's method from a quintic Hermite
interpolation of the track (q, q', q'' at the knots): the solution stays on
the track's branch, with no flips.
"""

from __future__ import annotations

import dataclasses
import logging
from typing import Optional

import numpy as np
from pydrake.math import RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.solvers import Solve
from scipy.interpolate import BSpline, make_interp_spline

from spacebot.core.errors import ConfigError, SingularityError, UnreachableError
from spacebot.kinematics.common import PathKinematics
from spacebot.kinematics.pose_terms import (
    PoseErrorVector,
    PoseKinematics,
    TaskTargets,
)
from spacebot.path.orientation import PosePath
from spacebot.system.model import SpaceRobot

_logger = logging.getLogger(__name__)

POSTURE_GAIN = 2.0
"""k of the posture objective [1 per unit S]: the self-motion relaxes toward
the nominal posture over about 1/k = 0.5 m of path."""

REACTION_REGULARISATION = 1e-3
"""lambda of the reaction objective over |G|^2 (Frobenius) [-]: keeps the
self-motion finite where Gn nearly vanishes."""

TRACK_INTERVALS = 64
"""Steps of the track along the path (the midpoint rule on the joints'
velocity field, then Newton's method at the knots).  The track only seeds
Newton's method and, on a 7-joint arm, defines psi(S); on the shipped 2.09 m
pose task the joints move at most 0.11 rad a step, and Newton's method from
the track's Hermite seeds converges in two steps."""

IK_RESTARTS = 20
"""Starts of Drake's InverseKinematics at S = 0 (the seed, then random
postures in [-pi, pi]) before a pose counts as out of reach (a local solver:
far from a solution SNOPT reports the constraints infeasible)."""

POSE_TOLERANCE = 1e-12
"""Newton's method stops when the pose error is below this [m, rad]."""

MAX_CORRECTION_RAD = 0.1
"""The largest Newton correction from the track's Hermite seed [rad]: more is
a jump to another branch (near a singularity), refused."""


@dataclasses.dataclass
class ArmTrack:
    """The arm along a pose path on its track's knots s (M,): q, dq, ddq (M, na)
    [rad, rad per unit S, rad per unit S^2].  redundant_joint: index r of the
    joint whose angle psi parametrises the self-motion (7 joints), else None;
    psi: the quintic spline psi(S) [rad]; objective: the redundancy objective."""

    s: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    redundant_joint: Optional[int] = None
    psi: Optional[BSpline] = None
    objective: Optional[str] = None


def _check_pose_arm(robot: SpaceRobot, path: PosePath) -> None:
    na = robot.num_arm_joints
    if na < 6 or na > 7:
        raise ConfigError(
            f"a pose path needs an arm of 6 or 7 joints, {robot.system_file} has {na}")
    if path.redundancy is not None and na == 6:
        raise ConfigError(
            f"redundancy: {path.redundancy!r} needs a redundant arm (7 joints); "
            f"{robot.system_file} has {na}, none to spare")
    if path.nominal_posture is not None and len(path.nominal_posture) != na:
        raise ConfigError(
            f"nominal_posture has {len(path.nominal_posture)} angles, the arm has {na}")


def NominalPosture(robot: SpaceRobot, path: PosePath) -> np.ndarray:
    """The nominal posture (na,) [rad]: the path's, else the system file's,
    else zeros."""
    if path.nominal_posture is not None:
        return path.nominal_posture
    if robot.config.nominal_posture:
        return np.asarray(robot.config.nominal_posture, dtype=float)
    return np.zeros(robot.num_arm_joints)


def _start_posture(robot, kin, path, q_seed, tol):
    """The arm at S = 0: Newton's least-norm steps from q_seed (a solution
    near it, fast); where they fail, leave the joint limits or move a joint
    more than pi/2, Drake's InverseKinematics (pose constraints, joint
    limits, the least squared distance from q_seed), polished by Newton."""
    targets = TaskTargets(path, np.array([0.0]))
    p0, R0 = targets[0], targets[1]
    try:  # Newton's least-norm steps from the seed: near it, and fast.
        q = _newton(kin, targets, np.array([0.0]), np.asarray(q_seed)[None, :], None,
                    tol)[0][0]
        lower, upper = robot.arm_joint_limits
        if np.all(q >= lower) and np.all(q <= upper) and np.max(
                np.abs(q - q_seed)) < np.pi / 2:
            return q
    except (UnreachableError, SingularityError):
        pass
    where = (f"S = 0: the pose p_BE = {np.round(p0[0], 6).tolist()}, R_BE = "
             f"{np.round(R0[0], 4).tolist()}")
    # The solver's tolerances (1e-6 m, 1e-6 rad) leave the last digits to
    # Newton's method; restarts from random postures for a local solver.
    rng = np.random.default_rng(0)
    lower, upper = robot.arm_joint_limits
    for trial in range(IK_RESTARTS):
        start = q_seed if trial == 0 else np.clip(
            rng.uniform(-np.pi, np.pi, len(q_seed)), lower, upper)
        q = _drake_ik(robot, kin, p0[0], R0[0], q_seed, start)
        if q is None:
            continue
        try:
            return _newton(kin, targets, np.array([0.0]), q[None, :], None, tol)[0][0]
        except (UnreachableError, SingularityError):
            continue
    raise UnreachableError(f"{where} is out of reach within the joint limits "
                           f"(Drake's InverseKinematics found no solution from "
                           f"{IK_RESTARTS} starts)")


def _drake_ik(robot, kin, p0, R0, q_near, start):
    """Drake's InverseKinematics at one pose: joint limits, the least squared
    distance from q_near, from start; the arm's angles (na,) or None."""
    plant = robot.plant
    ik = InverseKinematics(plant, with_joint_limits=True)
    ik.AddPositionConstraint(kin.frame_E, np.zeros(3), kin.frame_W, p0 - 1e-6,
                             p0 + 1e-6)
    ik.AddOrientationConstraint(kin.frame_W, RotationMatrix(R0), kin.frame_E,
                                RotationMatrix(), 1e-6)
    prog = ik.get_mutable_prog()
    q_var = ik.q()
    seed = robot.FullPositions(start)
    base = slice(robot.base_q_start, robot.base_q_start + 7)
    prog.AddBoundingBoxConstraint(seed[base], seed[base], q_var[base])
    arm = [q_var[i] for i in robot.arm_q_indices]
    prog.AddQuadraticErrorCost(np.eye(len(arm)), q_near, arm)
    result = Solve(prog, seed)
    if not result.is_success():
        return None
    return robot.ArmPositions(result.GetSolution(q_var))


def _newton(kin, targets, s, q, track: Optional[ArmTrack], tol):
    """Newton's method on [pose; q_r = psi] at S (N,) from q (N, na);
    targets: `TaskTargets` at S.  Returns q (N, na) and, there, p_WE (N, 3)
    and J (N, 6, na)."""
    p_des, R_des = targets[0], targets[1]
    na = q.shape[1]
    r = None if track is None else track.redundant_joint
    psi = None if r is None else track.psi(s)
    q = q.copy()
    for _ in range(20):
        p, R, J = kin.poses_and_jacobians(q)
        e = PoseErrorVector(p_des, R_des, p, R)
        if r is not None:
            e = np.hstack([e, (psi - q[:, r])[:, None]])
        if np.max(np.abs(e)) < POSE_TOLERANCE:
            return q, p, J
        if na == 6 or r is not None:
            try:  # conditioning is checked once, at the solution
                q = q + np.linalg.solve(_augmented(J, r), e[:, :, None])[:, :, 0]
            except np.linalg.LinAlgError:
                _check_conditioning(s, _augmented(J, r), tol)
                raise
        else:  # the start of a 7-joint track: the least-norm step
            q = q + np.einsum("nji,nj->ni", J, np.linalg.solve(
                J @ np.transpose(J, (0, 2, 1)), e[:, :, None])[:, :, 0])
    error = np.max(np.abs(e), axis=1)
    k = int(np.flatnonzero(error >= POSE_TOLERANCE)[0])  # the first along S
    raise UnreachableError(
        f"path point S = {s[k]:.6g}: no inverse kinematics for the pose p_BE = "
        f"{np.round(p_des[k], 6).tolist()} (out of reach?): Newton's method left an "
        f"error of {error[k]:.3g} [m, rad]")


def _augmented(J: np.ndarray, r: Optional[int]) -> np.ndarray:
    """J (N, 6, na), with the row e_r^T when r is given: (N, na, na)."""
    if r is None:
        return J
    row = np.zeros((len(J), 1, J.shape[2]))
    row[:, 0, r] = 1.0
    return np.concatenate([J, row], axis=1)


def _check_conditioning(s, A, tol, A_inv=None):
    """SingularityError naming S where the smallest singular value of A (N,
    n, n) is below tol.  With A's inverse given, only the points where the
    cheap bound sigma_min >= 1 / |A^-1|_F (Frobenius) does not clear tol get
    an SVD."""
    check = np.arange(len(A))
    if A_inv is not None:
        check = np.flatnonzero(1.0 / np.linalg.norm(A_inv, axis=(1, 2)) < tol)
        if check.size == 0:
            return
    sigma = np.linalg.svd(A[check], compute_uv=False)[:, -1]
    bad = np.flatnonzero(sigma < tol)
    if bad.size:
        i = int(bad[np.argmin(sigma[bad])])
        k = int(check[i])
        raise SingularityError(
            f"path passes through a singularity at S = {s[k]:.6g}: smallest singular "
            f"value of the arm's Jacobian {sigma[i]:.3g} < tolerance {tol:g}")


def _rates(kin, targets, s, q, J, r, psi, tol, dynamics: bool = True):
    """q' and q'' (N, na) from [J; e_r^T] with x', x'' (and psi', psi''), after
    checking [J; e_r^T] for singularities (`_check_conditioning`), and M(q)
    and ID(q, q', 0) (`PoseKinematics.biases`; None, None without
    dynamics)."""
    dx, ddx = targets[2], targets[3]
    A = _augmented(J, r)
    try:
        A_inv = np.linalg.inv(A)
    except np.linalg.LinAlgError:
        A_inv = None
    _check_conditioning(s, A, tol, A_inv)
    if r is not None:
        dx = np.hstack([dx, psi.derivative(1)(s)[:, None]])
    dq = np.einsum("nij,nj->ni", A_inv, dx)
    bias, M, tau = kin.biases(q, dq, dynamics)
    ddx = ddx - bias
    if r is not None:
        ddx = np.hstack([ddx, psi.derivative(2)(s)[:, None]])
    ddq = np.einsum("nij,nj->ni", A_inv, ddx)
    return dq, ddq, M, tau


def _task_rate(kin, dx, q, objective, q_nom):
    """q' (na,) at one point of task rate dx (6,): J^-1 dx on a 6-joint arm;
    J^+ dx + n alpha on a 7-joint one (objective "posture" or "reaction", see
    the module docstring), with its null vector n (na,) (zeros on 6 joints)."""
    J, G = kin.jacobian_at(q, reaction=objective == "reaction")
    if objective is None:
        return np.linalg.solve(J, dx), np.zeros(len(q))
    a = J.T @ np.linalg.solve(J @ J.T, dx)
    n = NullVector(J)
    if objective == "reaction":
        Gn, Ga = G @ n, G @ a
        alpha = -(Gn @ Ga) / (Gn @ Gn + REACTION_REGULARISATION * np.sum(G * G))
    else:
        alpha = POSTURE_GAIN * (n @ (q_nom - q))
    return a + n * alpha, n


# Column indices of J without column i, row i = 0..6.
_WITHOUT_ONE = np.array([[j for j in range(7) if j != i] for i in range(7)])


def NullVector(J: np.ndarray) -> np.ndarray:
    """The unit null vector (7,) of a full-rank J (6, 7): its cofactors,
    n_i = (-1)^i det(J without column i) (the 7-D cross product of J's rows;
    one batched determinant, cheaper than an SVD per point)."""
    minors = np.linalg.det(np.transpose(J[:, _WITHOUT_ONE], (1, 0, 2)))
    n = minors * (-1.0) ** np.arange(7)
    return n / np.linalg.norm(n)


def _track(robot, kin, path, q0, tol) -> ArmTrack:
    """The arm along the whole path on TRACK_INTERVALS steps: the midpoint
    rule on the velocity field (J^-1 x' on 6 joints, J^+ x' + n alpha on 7), every knot
    then projected back onto the pose by one batched Newton solve."""
    na = robot.num_arm_joints
    half = np.linspace(0.0, path.length, 2 * TRACK_INTERVALS + 1)
    every = TaskTargets(path, half)  # at the knots and the midpoints
    s = half[::2]
    targets = tuple(a[::2] for a in every)
    h = s[1] - s[0]
    q = np.empty((len(s), na))
    q[0] = q0
    objective = None if na == 6 else (path.redundancy or "posture")
    q_nom = NominalPosture(robot, path)
    null = np.empty((len(s), na))
    dx = every[2]

    def rate(qk, i):
        return _task_rate(kin, dx[i], qk, objective, q_nom)

    for k in range(len(s) - 1):  # the midpoint rule
        k1, null[k] = rate(q[k], 2 * k)
        k2, _ = rate(q[k] + 0.5 * h * k1, 2 * k + 1)
        q[k + 1] = q[k] + h * k2
    q, _, J = _newton(kin, targets, s, q, None, tol)
    if na == 6:
        dq, ddq, _, _ = _rates(kin, targets, s, q, J, None, None, tol, dynamics=False)
        return ArmTrack(s, q, dq, ddq)
    null[-1] = rate(q[-1], 2 * len(s) - 2)[1]
    # The joint that carries the largest share of the self-motion all along.
    r = int(np.argmax(np.min(np.abs(null), axis=0)))
    # Quintic (C4): q''' stays continuous, so second differences of q(S)
    # converge at second order across the knots too.
    psi = make_interp_spline(s, q[:, r], k=5)
    dq, ddq, _, _ = _rates(kin, targets, s, q, J, r, psi, tol, dynamics=False)
    return ArmTrack(s, q, dq, ddq, redundant_joint=r, psi=psi, objective=objective)


def ResolveArm(robot: SpaceRobot, path: PosePath, tol: float,
               q_guess: Optional[np.ndarray] = None) -> ArmTrack:
    """The arm's track along path (cached on the path, per robot): the start
    posture nearest q_guess (default: the nominal posture) and the track."""
    _check_pose_arm(robot, path)
    key = (id(robot), None if q_guess is None else tuple(np.round(q_guess, 9)), tol)
    cached = path.resolutions.get(key)
    if cached is not None and cached[0] is robot:
        return cached[1]
    for (_, _, tol_cached), (robot_cached, track) in path.resolutions.items():
        # A start at a cached track's own start posture is that track.
        if (robot_cached is robot and tol_cached == tol and q_guess is not None
                and np.max(np.abs(track.q[0] - q_guess)) < 1e-9):
            return track
    kin = PoseKinematics(robot)
    seed = NominalPosture(robot, path) if q_guess is None else np.asarray(q_guess)
    q0 = _start_posture(robot, kin, path, seed, tol)
    track = _track(robot, kin, path, q0, tol)
    path.resolutions[key] = (robot, track)
    return track


def _hermite(track: ArmTrack, s: np.ndarray) -> np.ndarray:
    """The quintic Hermite interpolation (N, na) of the track at S (N,)."""
    k = np.clip(np.searchsorted(track.s, s, side="right") - 1, 0, len(track.s) - 2)
    h = (track.s[k + 1] - track.s[k])[:, None]
    t = ((s - track.s[k])[:, None]) / h
    t2, t3 = t * t, t * t * t
    t4, t5 = t3 * t, t3 * t2
    return ((1 - 10 * t3 + 15 * t4 - 6 * t5) * track.q[k]
            + (t - 6 * t3 + 8 * t4 - 3 * t5) * h * track.dq[k]
            + (0.5 * t2 - 1.5 * t3 + 1.5 * t4 - 0.5 * t5) * h * h * track.ddq[k]
            + (10 * t3 - 15 * t4 + 6 * t5) * track.q[k + 1]
            + (-4 * t3 + 7 * t4 - 3 * t5) * h * track.dq[k + 1]
            + (0.5 * t3 - t4 + 0.5 * t5) * h * h * track.ddq[k + 1])


def SolvePosePathKinematics(robot: SpaceRobot, path: PosePath, s: np.ndarray,
                            tol: float, q_guess: Optional[np.ndarray] = None):
    """q(S), q'(S), q''(S) (N, na) of a 6- or 7-joint arm along a pose path at
    S (N,), as a `spacebot.kinematics.position.PathKinematics` (p_BE by forward
    kinematics).  Raises UnreachableError (a pose out of reach, or a joint
    beyond its limits), SingularityError and ConfigError (a redundancy
    objective on a 6-joint arm, an arm of other than 6 or 7 joints), each
    naming S."""
    track = ResolveArm(robot, path, tol, q_guess)
    s = path.CheckedCoordinates(s)
    kin = PoseKinematics(robot)
    seed = _hermite(track, np.clip(s, 0.0, path.length))
    targets = TaskTargets(path, s)
    q, p, J = _newton(kin, targets, s, seed, track, tol)
    moved = np.max(np.abs(q - seed), axis=1)
    if np.any(moved > MAX_CORRECTION_RAD):
        k = int(np.argmax(moved))
        raise SingularityError(
            f"path point S = {s[k]:.6g}: the inverse kinematics left its branch "
            f"(a {moved[k]:.3g} rad jump from the track); a singularity is near")
    r = track.redundant_joint
    lower, upper = robot.arm_joint_limits
    beyond = (q < lower - 1e-12) | (q > upper + 1e-12)
    if np.any(beyond):
        k, j = np.argwhere(beyond)[0]
        name = robot.arm_joints[j].name()
        raise UnreachableError(
            f"path point S = {s[k]:.6g}: joint {name!r} would be at {q[k, j]:.6g} rad, "
            f"beyond its limits [{lower[j]:.6g}, {upper[j]:.6g}] rad")
    # The check in _rates: [J; e_r^T] is singular wherever J is (and where
    # the joint r stops moving the self-motion).
    dq, ddq, M, tau = _rates(kin, targets, s, q, J, r, track.psi, tol)
    return PathKinematics(s, q, dq, ddq, p, M, tau, robot.plant)
