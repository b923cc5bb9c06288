"""Samples of a motion along a task's path: t, S, S', S'' (and a joint
trajectory's own q) at which `spacebot.analysis.check` evaluates the demand.

A `Plan` is sampled in the planners' shared discrete model: at both ends of
every interval (with that interval's constant S''), which is how every
planner meets its limits.  Intervals longer than the problem's grid step are
subdivided so that no sample step exceeds it.  A trajectory is sampled at
both ends of every segment (with that segment's polynomial, so a jump of S''
at a break is seen on both sides) and at interior points, at least
MIN_SUBDIVISIONS sub-steps per segment and no sub-step longer in S than the
problem's grid step.  Between samples the demand departs from the sampled
values by the curvature of T*(t): O(h^2) of the sample step h.

A joint trajectory is mapped to the path's space (the end effector p_BE by
forward kinematics, or q itself on a joint-space path) and projected onto the
path: S is the nearest path point's, S' = P'.p' and S'' = P'.p''.
"""

from __future__ import annotations

import dataclasses
from typing import Optional

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from spacebot.analysis.motion import Motion
from spacebot.core.errors import ConfigError
from spacebot.kinematics.common import CalcEndEffectorMotion
from spacebot.planning.plan import Plan
from spacebot.planning.problem import PathProblem

MIN_SUBDIVISIONS = 2
"""Least number of sub-steps a trajectory segment is sampled with."""


def _segment_coefficients(trajectory: PiecewisePolynomial):
    """Breaks (n+1,) and coefficients (n, rows, D) in local time, ascending."""
    n, rows = trajectory.get_number_of_segments(), trajectory.rows()
    polys = [[trajectory.getPolynomial(i, r, 0) for r in range(rows)] for i in range(n)]
    degree = max(p.GetDegree() for seg in polys for p in seg)
    coeffs = np.zeros((n, rows, degree + 1))
    for i, seg in enumerate(polys):
        for r, p in enumerate(seg):
            c = np.asarray(p.GetCoefficients(), dtype=float)
            coeffs[i, r, : c.size] = c
    return np.asarray(trajectory.get_segment_times()), coeffs


def _sample_trajectory(trajectory, subdivisions):
    """t (M,) and value, first and second derivative (M, rows) at both ends and
    subdivisions[i] - 1 interior points of every segment i (ends of a segment
    with its own polynomial: a break time appears twice)."""
    breaks, coeffs = _segment_coefficients(trajectory)
    seg = np.repeat(np.arange(len(breaks) - 1), subdivisions + 1)
    frac = np.concatenate([np.linspace(0.0, 1.0, n + 1) for n in subdivisions])
    h = np.diff(breaks)[seg]
    tau = frac * h
    c = coeffs[seg]  # (M, rows, D)
    D = c.shape[2]
    powers = tau[:, None] ** np.arange(D)[None, :]  # (M, D)
    j = np.arange(D)
    value = np.einsum("mrd,md->mr", c, powers)
    d1 = np.einsum("mrd,md->mr", c[:, :, 1:] * j[1:], powers[:, : D - 1])
    d2 = np.einsum(
        "mrd,md->mr", c[:, :, 2:] * (j[2:] * (j[2:] - 1)), powers[:, : max(D - 2, 0)]
    )
    return breaks[seg] + tau, value, d1, d2


def _subdivisions(delta_s: np.ndarray, ds: float) -> np.ndarray:
    """Sub-steps per segment: at least MIN_SUBDIVISIONS, none longer than ds."""
    n = np.ceil(np.abs(delta_s) / ds * (1 - 1e-9)).astype(int)
    return np.maximum(n, MIN_SUBDIVISIONS)


def _grid_step(problem: PathProblem) -> float:
    return float(np.max(np.diff(problem.s)))


def _clip_to_path(where: str, t, s, length, tolerance):
    outside = np.flatnonzero((s < -tolerance) | (s > length + tolerance))
    if outside.size:
        i = int(outside[0])
        raise ConfigError(
            f"{where}: the motion leaves the path at t = {t[i]:.6g} s: S = {s[i]:.6g} "
            f"is outside [0, {length:.6g}]"
        )
    return np.clip(s, 0.0, length)


@dataclasses.dataclass
class MotionSamples:
    """A motion sampled along the path, chronological (M samples; a break
    time may appear twice, once per side): t [s], s: S [m or rad], sdot: S'
    [m/s], sddot: S'' [m/s^2], and q (M, na) [rad]: a joint trajectory's own
    angles (None for a timing law or a plan)."""

    t: np.ndarray
    s: np.ndarray
    sdot: np.ndarray
    sddot: np.ndarray
    q: Optional[np.ndarray] = None  # the motion's own joint angles (joints)


def _timing_samples(problem, motion, tolerance) -> MotionSamples:
    length = problem.path.length
    breaks = np.asarray(motion.trajectory.get_segment_times())
    s_breaks = motion.trajectory.vector_values(breaks)[0]
    n = _subdivisions(np.diff(s_breaks), _grid_step(problem))
    t, s, sdot, sddot = _sample_trajectory(motion.trajectory, n)
    s = _clip_to_path(motion.source, t, s[:, 0], length, tolerance)
    return MotionSamples(t, s, sdot[:, 0], sddot[:, 0])


def _forward(problem, q, qdot=None, qddot=None):
    """P-space position p (M, d), and if rates are given p' and p'' (M, d):
    p_BE and its derivatives for task paths, q itself for joint-space paths."""
    if problem.path.space == "joint":
        return q, qdot, qddot
    return CalcEndEffectorMotion(problem.robot, q, qdot, qddot)


def _joint_samples(problem, motion, tolerance) -> MotionSamples:
    if problem.frame == "inertial":
        raise ConfigError(
            f"{motion.source}: a joint trajectory cannot be checked against a path "
            "fixed in space (frame: inertial): where its tip is on the path depends "
            "on the base's motion; check the plan file (plan --save) instead")
    na = problem.robot.num_arm_joints
    breaks = np.asarray(motion.trajectory.get_segment_times())
    q_breaks = motion.trajectory.vector_values(breaks).T
    p_breaks, _, _ = _forward(problem, q_breaks)
    # |dp| between breaks is the path length between them for a motion on
    # the path, up to the chord's shortfall.
    delta = np.linalg.norm(np.diff(p_breaks, axis=0), axis=1)
    n = _subdivisions(delta, _grid_step(problem))
    t, q, qdot, qddot = _sample_trajectory(motion.trajectory, n)
    if q.shape[1] != na:
        raise ConfigError(f"{motion.source}: {q.shape[1]} joints, the arm has {na}")
    p, pdot, pddot = _forward(problem, q, qdot, qddot)
    s, distance = problem.path.Project(p)
    unit = "rad" if problem.path.space == "joint" else "m"
    off = np.flatnonzero(distance > tolerance)
    if off.size:
        i = int(off[0])
        what = "the joint angles are" if unit == "rad" else "the end effector is"
        raise ConfigError(
            f"{motion.source}: the joint trajectory leaves the task's path at "
            f"t = {t[i]:.6g} s: {what} {distance[i]:.3g} {unit} from it (nearest "
            f"S = {s[i]:.6g}; tolerance {tolerance:g} {unit})"
        )
    tangent = problem.path.Evaluate(s).dp
    # On the path p' = P' S' and p'' = P' S'' + P'' S'^2 with |P'| = 1 and
    # P'.P'' = 0, so S' = P'.p' and S'' = P'.p''.
    sdot = np.sum(tangent * pdot, axis=1)
    sddot = np.sum(tangent * pddot, axis=1)
    return MotionSamples(t, s, sdot, sddot, q=q)


def _plan_samples(problem, plan: Plan, tolerance) -> MotionSamples:
    length = problem.path.length
    if abs(plan.s[0]) > tolerance or abs(plan.s[-1] - length) > tolerance:
        raise ConfigError(
            f"the plan runs over S = {plan.s[0]:.6g}..{plan.s[-1]:.6g}, the task's "
            f"path over 0..{length:.6g}: not the same path"
        )
    if plan.problem is not None and plan.problem is not problem:
        theirs = plan.problem.path.Evaluate(np.clip(plan.s, 0, plan.problem.path.length))
        ours = problem.path.Evaluate(np.clip(plan.s, 0, length))
        gap = np.linalg.norm(theirs.p - ours.p, axis=1)
        if gap.max() > tolerance:
            k = int(np.argmax(gap > tolerance))
            raise ConfigError(
                f"the plan's path differs from the task's at S = {plan.s[k]:.6g} "
                f"(by {gap[k]:.3g}); not the same path"
            )
    if plan.problem is None:
        _check_saved_path(problem, plan, tolerance)
    ds = np.diff(plan.s)
    n = np.maximum(np.ceil(ds / _grid_step(problem) * (1 - 1e-9)).astype(int), 1)
    k = np.repeat(np.arange(len(ds)), n + 1)
    frac = np.concatenate([np.linspace(0.0, 1.0, m + 1) for m in n])
    a = plan.sddot[k]
    s = plan.s[k] + frac * ds[k]
    s[frac == 1.0] = plan.s[k + 1][frac == 1.0]  # exactly the grid point
    sdot = np.sqrt(np.maximum(plan.sdot[k] ** 2 + 2.0 * a * (s - plan.s[k]), 0.0))
    sdot[frac == 1.0] = plan.sdot[k + 1][frac == 1.0]
    denom = plan.sdot[k] + sdot
    with np.errstate(divide="ignore", invalid="ignore"):
        tau = np.where(denom > 0, 2.0 * (s - plan.s[k]) / denom, 0.0)
    t = np.where(frac == 1.0, plan.t[k + 1], plan.t[k] + tau)
    return MotionSamples(t, np.clip(s, 0.0, length), sdot, a)


def _check_saved_path(problem, plan: Plan, tolerance) -> None:
    """A plan loaded from a file: its joint angles along the grid (saved with
    it) must trace this task's path (end-effector points, or the joint angles
    of a joint-space path) within tolerance."""
    q = plan.path_q
    if q is None or len(q) != len(plan.s):
        raise ConfigError(
            "the plan file does not record its path (saved by an older spacebot): "
            "cannot check that it is this task's path; save it again with plan --save"
        )
    theirs, _, _ = _forward(problem, q)
    length = problem.path.length
    if problem.frame == "inertial":
        # The path is fixed in space and the base moves along it: compare the
        # tip in B of the task's own joint motion q(S) at the plan's S.
        at = problem.dynamics.kinematics.At(np.clip(plan.s, 0.0, length))
        ours, _, _ = _forward(problem, at.q)
    else:
        ours = problem.path.Evaluate(np.clip(plan.s, 0.0, length)).p
    gap = np.linalg.norm(theirs - ours, axis=1)
    if gap.max() > tolerance:
        k = int(np.argmax(gap > tolerance))
        raise ConfigError(
            f"the plan's path differs from the task's at S = {plan.s[k]:.6g} "
            f"(by {gap[k]:.3g}); not the same path"
        )



def SampleMotion(
    problem: PathProblem, motion: Motion, path_tolerance: float
) -> MotionSamples:
    """The samples of motion (any kind) along problem's path; see the module text.

    problem: the task whose path and grid step set the samples.
    motion: a Motion (timing law, joint trajectory or plan).
    path_tolerance: how far a joint trajectory may stray from the path, and a
        timing law run past its ends [m, or rad on joint-space paths].
    Raises ConfigError when the motion leaves the path (naming the time) or
    is not a motion of this path.
    """
    if motion.kind == "plan":
        return _plan_samples(problem, motion.plan, path_tolerance)
    if motion.kind == "timing":
        return _timing_samples(problem, motion, path_tolerance)
    return _joint_samples(problem, motion, path_tolerance)


__all__ = ["MIN_SUBDIVISIONS", "MotionSamples", "SampleMotion"]
