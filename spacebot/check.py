"""Check a given motion against the jet and motor limits, and scale it to fit.

The paper notes that any motion lying above the optimal one in the phase plane
violates a limit.  `CheckMotion` takes a timed motion along a task's path and
answers: does it saturate a jet or a motor, where, by how much, and how much
slower must it run to stay within every limit?

A motion is one of

- a timing law S(t): a `PiecewisePolynomial` with one row, or samples (t, S)
  fitted by `TimingLaw`;
- a joint trajectory q(t) of the arm: a `PiecewisePolynomial` with na rows, or
  samples (t, q) fitted by `JointMotion`; it is projected onto the path;
- a `Plan` (from any planner or setting, on any grid of the same path).

Samples are fitted by Drake's
``PiecewisePolynomial.CubicWithContinuousSecondDerivatives`` with its
not-a-knot end conditions: the C2 cubic spline through the rows, so S'' (or
q'') is continuous and piecewise linear, and no end speed is imposed.

**Demand.**  Along the path T* = m*(S) S'' + b*(S) S'^2 (eqs. 5-7).  m* and b*
are computed exactly at every sample's S (`PathProblem.DynamicsAt`, not
interpolated from the problem's grid; samples that fall on the grid reuse it).
The use of limit i is demand over capability, T*_i / upper_i where T*_i >= 0
and T*_i / lower_i where T*_i < 0, with the capability at the sample's speed
|S'| for a motor with a torque-speed line.  Use <= 1 is within the limit.

**Sampling.**  A `Plan` is checked in the planners' shared discrete model: at
both ends of every interval (with that interval's constant S''), which is how
every planner meets its limits.  Intervals longer than the problem's grid step
are subdivided so that no sample step exceeds it.  A trajectory is sampled at
both ends of every segment (with that segment's polynomial, so a jump of S''
at a break is seen on both sides) and at interior points, at least
MIN_SUBDIVISIONS sub-steps per segment and no sub-step longer in S than the
problem's grid step.  Between samples the demand departs from the sampled
values by the curvature of T*(t): O(h^2) of the sample step h.

**Time scale.**  Running the motion slower by c (t -> t0 + c (t - t0)) gives
S' -> S'/c and S'' -> S''/c^2, so T* -> T*/c^2.  A limit without a
torque-speed line is met when c >= sqrt(use); with a line, capability
cap0 + slope |S'|/c, the smallest c solves cap0 c^2 + slope |S'| c = |T*| (a
quadratic, solved in closed form per sample).  min_time_scale is the largest
of these over samples and limits (< 1: the motion could run faster), rounded
up by SCALE_MARGIN so that the scaled motion checks <= 1 in floating point.
"""

from __future__ import annotations

import csv
import dataclasses
import logging
import os
from typing import Optional, Union

import numpy as np
import scipy.optimize
from pydrake.trajectories import PiecewisePolynomial
from scipy.spatial import cKDTree

from spacebot.errors import ConfigError
from spacebot.io import atomic_write_csv
from spacebot.kinematics import _ArmKinematics
from spacebot.planning import PlanPath
from spacebot.planning.plan import Plan
from spacebot.planning.problem import PathProblem

_logger = logging.getLogger(__name__)

FEASIBILITY_TOLERANCE = 1e-6
"""Use up to 1 + this counts as within the limit: the convex planner meets its
limits to this relative slack (its interior-point tolerance); the
switching-point planner to 1e-12."""

SCALE_MARGIN = 1e-9
"""Relative amount by which min_time_scale is rounded up, so that the motion
scaled by it checks <= 1 despite round-off (in S, m*, b* and the spline)."""

DEFAULT_PATH_TOLERANCE = 1e-3
"""Largest distance of a joint trajectory's end effector from the task's path
[m] (joint-space paths: of the joint angles [rad]), and the largest excursion
of a timing law beyond [0, length] of the path.  Fitted splines of samples
taken on the path stay within it for any sensible sampling."""

BRANCH_TOLERANCE_RAD = 0.1
"""Largest difference [rad] between a joint trajectory's angles and the task's
inverse kinematics at the same S.  Another elbow branch differs by 2 |phi6|,
far more than this away from singular points (which the task excludes)."""

MIN_SUBDIVISIONS = 2
"""Least number of sub-steps a trajectory segment is sampled with."""

TIME_COLUMNS = ("t", "t_s")
"""Accepted names of a motion file's time column [s]."""

PATH_COLUMN = "S"
"""Name of a motion file's path-coordinate column [m, or rad on joint paths]."""


# --- motions ------------------------------------------------------------------


@dataclasses.dataclass
class Motion:
    """A timed motion along a path, as given.

    kind: "timing" (trajectory is S(t), 1 row) or "joints" (trajectory is the
    arm's q(t) [rad], na rows) or "plan" (plan holds it).
    trajectory: a Drake PiecewisePolynomial of time [s] (None for a plan).
    plan: the Plan (kind "plan" only).
    source: where it came from (a file name or "API"), for messages.
    columns: the column names of its samples (CSV header), if any.
    t_samples: (M,) [s] and values (M, d): the samples it was fitted to (None
    for a trajectory given as such).
    """

    kind: str
    trajectory: Optional[PiecewisePolynomial] = None
    plan: Optional[Plan] = None
    source: str = "API"
    columns: Optional[list[str]] = None
    t_samples: Optional[np.ndarray] = None
    values: Optional[np.ndarray] = None

    @property
    def start_time(self) -> float:
        """First time [s]."""
        if self.kind == "plan":
            return float(self.plan.t[0])
        return float(self.trajectory.start_time())

    @property
    def end_time(self) -> float:
        """Last time [s]."""
        if self.kind == "plan":
            return float(self.plan.t[-1])
        return float(self.trajectory.end_time())

    @property
    def duration(self) -> float:
        """Time span [s]."""
        return self.end_time - self.start_time

    def Save(self, filename: "str | os.PathLike") -> None:
        """Writes the motion: a plan as .npz (`Plan.Save`), samples as CSV.

        A trajectory given without samples is written at its break times,
        which `LoadMotion` fits again by the cubic spline (the same motion
        only if it was such a spline).  Files are written atomically.
        """
        name = os.fspath(filename)
        is_npz = name.lower().endswith(".npz")
        if self.kind == "plan":
            if not is_npz:
                raise ConfigError(f"{name}: a plan is saved as .npz")
            self.plan.Save(name)
            return
        if is_npz:
            raise ConfigError(f"{name}: a {_KIND_NAMES[self.kind]} is saved as .csv")
        if self.t_samples is not None:
            t, values, columns = self.t_samples, self.values, self.columns
        else:
            t = np.asarray(self.trajectory.get_segment_times())
            values = self.trajectory.vector_values(t).T
            columns = ["t"] + (
                [PATH_COLUMN] if self.kind == "timing"
                else [f"q{i}" for i in range(values.shape[1])]
            )
        atomic_write_csv(name, columns, np.column_stack([t, values]), fmt="%.17g")


_KIND_NAMES = {"timing": "timing law", "joints": "joint trajectory", "plan": "plan"}


def _check_samples(where: str, t, values, row_numbers=None):
    """Validates sample times (M,) and values (M, d); returns float arrays.

    row_numbers (M,): the file's row of each sample, for messages (None:
    samples are numbered from 0).
    """
    t = np.asarray(t, dtype=float).ravel()
    values = np.asarray(values, dtype=float)
    if values.ndim == 1:
        values = values[:, None]
    if values.shape[0] != t.size:
        raise ConfigError(
            f"{where}: {t.size} times but {values.shape[0]} sample values"
        )
    what = "row" if row_numbers is not None else "sample"
    rows = np.arange(t.size) if row_numbers is None else np.asarray(row_numbers)
    bad = ~np.isfinite(np.column_stack([t, values]))
    if np.any(bad):
        i, j = np.argwhere(bad)[0]
        column = "time" if j == 0 else f"value {j}"
        raise ConfigError(
            f"{where}: {what} {rows[i]} has a non-finite {column} "
            f"({np.column_stack([t, values])[i, j]!r}); values must be finite"
        )
    if t.size == 0:
        raise ConfigError(f"{where}: the motion has no samples")
    if np.ptp(t) == 0:
        raise ConfigError(
            f"{where}: the motion spans zero time (all {t.size} {what}s at "
            f"t = {t[0]:g} s)"
        )
    step = np.diff(t)
    nonpositive = np.flatnonzero(step <= 0)
    if nonpositive.size:
        i = int(nonpositive[0])
        if step[i] == 0:
            raise ConfigError(
                f"{where}: the time t = {t[i]:.9g} s repeats ({what}s {rows[i]} "
                f"and {rows[i + 1]}); times must increase"
            )
        raise ConfigError(
            f"{where}: times are not sorted: t = {t[i]:.9g} s ({what} {rows[i]}) "
            f"is followed by t = {t[i + 1]:.9g} s ({what} {rows[i + 1]}); times "
            "must increase"
        )
    if t.size < 3:
        raise ConfigError(
            f"{where}: needs at least 3 {what}s to fit a cubic spline, got {t.size}"
        )
    return t, values


def _spline(t: np.ndarray, values: np.ndarray) -> PiecewisePolynomial:
    """The C2 not-a-knot cubic through values (M, d) at times t (M,)."""
    return PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
        t, values.T, False
    )


def TimingLaw(t, s, source: str = "API") -> Motion:
    """A timing law S(t) fitted to samples t (M,) [s], s (M,) [m or rad].

    The C2 not-a-knot cubic spline through the samples (Drake's
    CubicWithContinuousSecondDerivatives); times must increase, M >= 3.
    source: a name for messages (a file name).
    """
    t, values = _check_samples(source, t, s)
    return Motion(
        "timing", _spline(t, values), source=source, columns=["t", PATH_COLUMN],
        t_samples=t, values=values,
    )


def JointMotion(t, q, source: str = "API", joint_names=None) -> Motion:
    """A joint trajectory q(t) fitted to samples t (M,) [s], q (M, na) [rad].

    The C2 not-a-knot cubic spline through the samples, as in `TimingLaw`.
    source: a name for messages.  joint_names: the column names (na,) used
    when the motion is saved (default q0, q1, ...).
    """
    t, values = _check_samples(source, t, q)
    names = list(joint_names) if joint_names else [f"q{i}" for i in range(values.shape[1])]
    return Motion(
        "joints", _spline(t, values), source=source, columns=["t"] + names,
        t_samples=t, values=values,
    )


def MotionFromTrajectory(
    trajectory: PiecewisePolynomial, problem: PathProblem, source: str = "API"
) -> Motion:
    """A motion from a Drake PiecewisePolynomial trajectory of time [s]: one
    row is a timing law S(t), na rows (the arm of problem's robot) a joint
    trajectory q(t) [rad].  source: a name for messages."""
    rows, na = trajectory.rows(), problem.robot.num_arm_joints
    if trajectory.cols() != 1 or rows not in (1, na):
        raise ConfigError(
            f"{source}: a motion trajectory has 1 row (S) or {na} rows (the arm's "
            f"joints), got {rows} x {trajectory.cols()}"
        )
    if not trajectory.end_time() > trajectory.start_time():
        raise ConfigError(f"{source}: the motion spans zero time")
    return Motion("timing" if rows == 1 else "joints", trajectory, source=source)


def LoadMotion(filename: "str | os.PathLike", problem: PathProblem) -> Motion:
    """Reads a motion file.

    ``.npz``: a plan written by ``spacebot plan --save`` (`Plan.Save`).
    Otherwise CSV with a header row; ``#`` lines are comments.  A time column
    ``t`` (or ``t_s``) [s], then either ``S`` (a timing law, S in m; rad on a
    joint-space path) or one column per arm joint named as in the model
    (``phi4,phi5,phi6`` for the paper's arm) [rad].  Other columns are
    ignored, so the feedforward CSV of ``spacebot plan --csv`` reads as a
    timing law.  Rows are numbered as lines of the file in messages.
    filename: the file; problem: the task (its arm's joint names).
    """
    name = os.fspath(filename)
    if name.lower().endswith(".npz"):
        return Motion("plan", plan=Plan.Load(name), source=name)
    try:
        with open(name, newline="", encoding="utf-8") as f:
            text = f.read()
    except OSError as e:
        raise ConfigError(f"{name}: cannot read the motion file ({e.strerror})") from None
    lines = [
        (i + 1, line) for i, line in enumerate(text.splitlines())
        if line.strip() and not line.lstrip().startswith("#")
    ]
    if not lines:
        raise ConfigError(f"{name}: the motion file is empty (no header row)")
    header_row, header_line = lines[0]
    header = [h.strip() for h in next(csv.reader([header_line]))]
    joints = problem.robot.motor_names
    time_col = next((c for c in TIME_COLUMNS if c in header), None)
    if time_col is None:
        raise ConfigError(
            f"{name}: missing the time column (header row {header_row} has "
            f"{', '.join(header)}; need 't' and 'S', or 't' and {', '.join(joints)})"
        )
    if PATH_COLUMN in header:
        kind, wanted = "timing", [PATH_COLUMN]
    elif all(j in header for j in joints):
        kind, wanted = "joints", joints
    else:
        missing = [j for j in joints if j not in header]
        raise ConfigError(
            f"{name}: missing columns: need '{PATH_COLUMN}' (a timing law) or every "
            f"arm joint {', '.join(joints)} (a joint trajectory); missing "
            f"{', '.join(missing)}"
        )
    index = [header.index(c) for c in [time_col] + wanted]
    table = np.empty((len(lines) - 1, len(index)))
    rows = []
    for r, (row_number, line) in enumerate(lines[1:]):
        cells = next(csv.reader([line]))
        rows.append(row_number)
        for j, i in enumerate(index):
            column = header[i]
            if i >= len(cells) or not cells[i].strip():
                raise ConfigError(f"{name}: row {row_number} has no value for '{column}'")
            try:
                table[r, j] = float(cells[i])
            except ValueError:
                raise ConfigError(
                    f"{name}: row {row_number}, column '{column}': not a number "
                    f"({cells[i].strip()!r})"
                ) from None
            if not np.isfinite(table[r, j]):
                raise ConfigError(
                    f"{name}: row {row_number}, column '{column}' is {cells[i].strip()}"
                    "; values must be finite"
                )
    t, values = _check_samples(name, table[:, 0], table[:, 1:], row_numbers=rows)
    return Motion(
        kind, _spline(t, values), source=name, columns=[time_col] + wanted,
        t_samples=t, values=values,
    )


def ScaleMotion(motion: Motion, scale: float) -> Motion:
    """The motion run slower by scale (> 0; < 1 runs it faster):
    t -> t0 + scale (t - t0), with t0 the motion's start time.

    S' becomes S'/scale and S'' becomes S''/scale^2.  A plan keeps its grid
    (t, S', S'' scaled exactly); a trajectory is Drake's ScaleTime of it.
    """
    if not (np.isfinite(scale) and scale > 0):
        raise ConfigError(f"a time scale must be finite and positive, got {scale!r}")
    t0 = motion.start_time
    if motion.kind == "plan":
        return dataclasses.replace(motion, plan=motion.plan.WithTimeScale(scale))
    trajectory = motion.trajectory.Clone()
    trajectory.ScaleTime(scale)
    trajectory.shiftRight(t0 - scale * t0)
    t_samples = None if motion.t_samples is None else t0 + scale * (motion.t_samples - t0)
    return dataclasses.replace(motion, trajectory=trajectory, t_samples=t_samples)


def ScalePlan(plan: Plan, scale: float) -> Plan:
    """The plan run slower by scale (> 0; < 1 runs it faster) on its grid:
    t * scale, S' / scale, S'' / scale^2."""
    return ScaleMotion(Motion("plan", plan=plan), scale).plan


# --- sampling -----------------------------------------------------------------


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
class _Samples:
    t: np.ndarray
    s: np.ndarray
    sdot: np.ndarray
    sddot: np.ndarray
    q: Optional[np.ndarray] = None  # the motion's own joint angles (joints)


def _timing_samples(problem, motion, tolerance) -> _Samples:
    length = problem.path.length
    breaks = np.asarray(motion.trajectory.get_segment_times())
    s_breaks = motion.trajectory.vector_values(breaks)[0]
    n = _subdivisions(np.diff(s_breaks), _grid_step(problem))
    t, s, sdot, sddot = _sample_trajectory(motion.trajectory, n)
    s = _clip_to_path(motion.source, t, s[:, 0], length, tolerance)
    return _Samples(t, s, sdot[:, 0], sddot[:, 0])


def _forward(problem, q, qdot=None, qddot=None):
    """P-space position p (M, d), and if rates are given p' and p'' (M, d):
    p_BE and its derivatives for task paths, q itself for joint-space paths."""
    if problem.path.space == "joint":
        return q, qdot, qddot
    kin = _ArmKinematics(problem.robot)
    p = np.empty((len(q), 3))
    pdot = np.empty_like(p) if qdot is not None else None
    pddot = np.empty_like(p) if qdot is not None else None
    for k in range(len(q)):
        kin.set(q[k], None if qdot is None else qdot[k])
        p[k] = kin.position()
        if qdot is not None:
            J = kin.jacobian()
            pdot[k] = J @ qdot[k]
            pddot[k] = J @ qddot[k] + kin.bias()
    return p, pdot, pddot


def _project(problem, points: np.ndarray):
    """S (M,) of the path points nearest to points (M, d), and the distance.

    A start at the nearest grid point (SciPy's cKDTree), then SciPy's Newton
    iteration (vectorised) on P'(S).(P(S) - p) = 0, which also holds at a
    point beyond an end of the path once extended along the end's tangent.
    """
    path, length = problem.path, problem.path.length
    kin = problem.dynamics.kinematics
    grid_points = kin.q if path.space == "joint" else kin.p_BE
    _, nearest = cKDTree(grid_points).query(points)
    s0 = problem.s[nearest]

    def residual(s):
        clipped = np.clip(s, 0.0, length)
        e = path.Evaluate(clipped)
        return np.sum(e.dp * (e.p - points), axis=1) + (s - clipped)

    def slope(s):
        clipped = np.clip(s, 0.0, length)
        e = path.Evaluate(clipped)
        inside = (s > 0) & (s < length)
        return np.where(inside, 1.0 + np.sum(e.ddp * (e.p - points), axis=1), 1.0)

    with np.errstate(all="ignore"):
        result = scipy.optimize.newton(
            residual, s0, fprime=slope, tol=1e-13 * max(1.0, length), maxiter=50,
            full_output=True, disp=False,
        )
    s = np.clip(np.where(result.converged, result.root, s0), 0.0, length)
    distance = np.linalg.norm(path.Evaluate(s).p - points, axis=1)
    return s, distance


def _joint_samples(problem, motion, tolerance) -> _Samples:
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
    s, distance = _project(problem, p)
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
    return _Samples(t, s, sdot, sddot, q=q)


def _plan_samples(problem, plan: Plan, tolerance) -> _Samples:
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
    return _Samples(t, np.clip(s, 0.0, length), sdot, a)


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
    ours = problem.path.Evaluate(np.clip(plan.s, 0.0, length)).p
    gap = np.linalg.norm(theirs - ours, axis=1)
    if gap.max() > tolerance:
        k = int(np.argmax(gap > tolerance))
        raise ConfigError(
            f"the plan's path differs from the task's at S = {plan.s[k]:.6g} "
            f"(by {gap[k]:.3g}); not the same path"
        )


def _dynamics_rows(problem: PathProblem, s: np.ndarray):
    """m, b, lower, upper, their slopes (M, K) and q (M, na) at S (M,): from
    the problem's grid where S is a grid point, else `DynamicsAt`."""
    dyn = problem.dynamics
    grid = problem.s
    i = np.clip(np.searchsorted(grid, s), 0, len(grid) - 1)
    on_grid = grid[i] == s
    names = ("m", "b", "lower", "upper", "lower_slope", "upper_slope")
    rows = {n: getattr(dyn, n)[i].copy() for n in names}
    rows["q"] = dyn.kinematics.q[i].copy()
    if not np.all(on_grid):
        unique, inverse = np.unique(s[~on_grid], return_inverse=True)
        _logger.info("check: dynamics at %d path points", unique.size)
        extra = problem.DynamicsAt(unique)
        for n in names:
            rows[n][~on_grid] = getattr(extra, n)[inverse]
        rows["q"][~on_grid] = extra.kinematics.q[inverse]
    return rows


# --- the check ----------------------------------------------------------------


@dataclasses.dataclass
class Violation:
    """One limit's use at one sample: time [s], path coordinate S [m or rad],
    the limit's name (a jet or a motor), its use (demand over capability),
    the demand T* and the capability on its side [N or N m] (by how much:
    demand - capability), and the index of the sample in the CheckResult's
    arrays."""

    time_s: float
    s: float
    limit: str
    ratio: float
    demand: float = float("nan")
    capability: float = float("nan")
    sample: int = 0

    def Summary(self) -> dict:
        """The violation as plain Python (for JSON)."""
        return {"time_s": self.time_s, "s": self.s, "limit": self.limit,
                "ratio": self.ratio, "demand": self.demand,
                "capability": self.capability}


@dataclasses.dataclass
class CheckResult:
    """A motion checked against a task's limits.

    Samples (M, chronological; a break time may appear twice, once per side):
    t [s], s [m or rad], sdot [m/s], sddot [m/s^2].
    Tstar: (M, K) demand, [jet forces N, motor torques N m] (the feedforward).
    use: (M, K) demand over capability (<= 1 within the limit).
    time_scale: (M, K) the smallest slow-down meeting each limit at each sample.
    limit_names: (K,) jets then motors; num_jets.
    worst: the largest use (a Violation even when it is <= 1); first_violation:
    the earliest sample above 1 + FEASIBILITY_TOLERANCE, or None.
    min_time_scale: the smallest c with which the motion slowed by c meets
    every limit (< 1: it could run faster); time_scale_limit: the limit that
    sets it.  scaled_motion: the motion slowed by min_time_scale.
    optimal_plan: the time-optimal (switching-point) plan on the same path,
    or None.  motion: the Motion checked; problem: the task.
    """

    motion: Motion
    problem: PathProblem
    t: np.ndarray
    s: np.ndarray
    sdot: np.ndarray
    sddot: np.ndarray
    Tstar: np.ndarray
    use: np.ndarray
    time_scale: np.ndarray
    limit_names: list[str]
    num_jets: int
    worst: Violation
    first_violation: Optional[Violation]
    min_time_scale: float
    time_scale_limit: str
    scaled_motion: Motion
    optimal_plan: Optional[Plan] = None

    @property
    def feasible(self) -> bool:
        """True when no limit's use exceeds 1 + FEASIBILITY_TOLERANCE."""
        return self.first_violation is None

    @property
    def worst_ratio(self) -> float:
        """The largest use of any limit at any sample."""
        return self.worst.ratio

    @property
    def worst_limit(self) -> str:
        """The limit of the largest use."""
        return self.worst.limit

    @property
    def worst_time_s(self) -> float:
        """The time [s] of the largest use."""
        return self.worst.time_s

    @property
    def duration(self) -> float:
        """The motion's time span [s]."""
        return self.motion.duration

    @property
    def optimal_time_s(self) -> Optional[float]:
        return None if self.optimal_plan is None else self.optimal_plan.duration

    @property
    def jet_forces(self) -> np.ndarray:
        """Feedforward jet forces (M, nj) [N] at the samples t."""
        return self.Tstar[:, : self.num_jets]

    @property
    def joint_torques(self) -> np.ndarray:
        """Feedforward motor torques (M, na) [N m] at the samples t."""
        return self.Tstar[:, self.num_jets:]

    @property
    def status(self) -> str:
        """A sentence for a person."""
        w = self.worst
        where = f"{w.limit} at t = {w.time_s:.4g} s, S = {w.s:.4g}"
        scaled = (
            f"the smallest time scale that fits is {self.min_time_scale:.6g} "
            f"({self.min_time_scale * self.duration:.4g} s)"
        )
        optimal = (
            "" if self.optimal_plan is None
            else f" (time-optimal on this path: {self.optimal_time_s:.4g} s)"
        )
        if self.feasible:
            return (
                f"feasible: worst use {w.ratio:.6g} of {where}; the motion takes "
                f"{self.duration:.4g} s, {scaled}{optimal}"
            )
        f = self.first_violation
        return (
            f"infeasible: {f.limit} first exceeded at t = {f.time_s:.4g} s, "
            f"S = {f.s:.4g} (use {f.ratio:.6g}); worst use {w.ratio:.6g} of "
            f"{where} (demand {w.demand:.4g}, capability {w.capability:.4g}); "
            f"{scaled}{optimal}"
        )

    def PeakUse(self) -> dict:
        """The largest use of each limit, {name: ratio}."""
        return {n: float(u) for n, u in zip(self.limit_names, self.use.max(axis=0))}

    def Summary(self) -> dict:
        """The check's key numbers, as plain Python (for JSON)."""
        peak = np.abs(self.Tstar).max(axis=0)
        return {
            "feasible": self.feasible,
            "worst_ratio": self.worst.ratio,
            "worst_limit": self.worst.limit,
            "worst_time_s": self.worst.time_s,
            "worst_s": self.worst.s,
            "worst": self.worst.Summary(),
            "first_violation": (
                None if self.first_violation is None else self.first_violation.Summary()
            ),
            "min_time_scale": self.min_time_scale,
            "time_scale_limit": self.time_scale_limit,
            "motion_kind": _KIND_NAMES[self.motion.kind],
            "motion": self.motion.source,
            "time_s": self.duration,
            "scaled_time_s": self.min_time_scale * self.duration,
            "optimal_time_s": self.optimal_time_s,
            "s_range": [float(self.s.min()), float(self.s.max())],
            "path_length": float(self.problem.path.length),
            "peak_use": self.PeakUse(),
            "peak_jet_force_N": peak[: self.num_jets].tolist(),
            "peak_joint_torque_Nm": peak[self.num_jets:].tolist(),
            "samples": int(len(self.t)),
            "status": self.status,
        }

    def SaveFeedforwardCsv(self, filename: "str | os.PathLike") -> None:
        """Writes t, S, S', S'', jet forces and motor torques at the samples
        (CSV, atomically)."""
        nj = self.num_jets
        names = ["t_s", "S", "Sdot", "Sddot"]
        names += [f"F_{n}_N" for n in self.limit_names[:nj]]
        names += [f"tau_{n}_Nm" for n in self.limit_names[nj:]]
        table = np.column_stack([self.t, self.s, self.sdot, self.sddot, self.Tstar])
        atomic_write_csv(filename, names, table)


def _use_and_scale(T, rows, sdot):
    """Use (M, K), capability (M, K) on the demand's side (signed as T*) and
    the smallest time scale (M, K) of every limit.

    On the side the demand is on, capability cap0 + slope |S'| (slope <= 0
    for a torque-speed line); slowed by c: demand |T|/c^2, capability
    cap0 + slope |S'|/c, met when cap0 c^2 + slope |S'| c - |T| >= 0.
    """
    speed = np.abs(sdot)[:, None]
    positive = T >= 0
    demand = np.abs(T)
    cap0 = np.where(positive, rows["upper"], -rows["lower"])
    slope = np.where(positive, rows["upper_slope"], -rows["lower_slope"])
    cap = cap0 + slope * speed
    with np.errstate(divide="ignore", invalid="ignore"):
        use = np.where(demand == 0, 0.0, np.where(cap > 0, demand / cap, np.inf))
        b = slope * speed
        root = (-b + np.sqrt(b * b + 4.0 * cap0 * demand)) / (2.0 * cap0)
    scale = np.where(demand == 0, 0.0, np.where(cap0 > 0, root, np.inf))
    return use, np.where(positive, cap, -cap), scale


def CheckMotion(
    problem: PathProblem,
    motion: Union[Motion, Plan, PiecewisePolynomial],
    *,
    optimal_plan: Optional[Plan] = None,
    compute_optimal: bool = True,
    path_tolerance: float = DEFAULT_PATH_TOLERANCE,
) -> CheckResult:
    """Checks a motion against the limits of problem; see the module text.

    problem: the task (path, dynamics and limits) to check against.
    motion: a Motion, a Plan, or a Drake PiecewisePolynomial of time [s]
        (1 row: S(t); na rows: q(t) [rad]).
    optimal_plan: the time-optimal plan to compare with; None plans it with
        the switching-point method when compute_optimal (else none).
    path_tolerance: how far a joint trajectory may stray from the path [m, or
        rad on joint-space paths] (DEFAULT_PATH_TOLERANCE).
    Raises ConfigError when the motion leaves the path (naming the time) or
    is not a motion of this path.
    """
    if isinstance(motion, Plan):
        motion = Motion("plan", plan=motion)
    elif isinstance(motion, PiecewisePolynomial):
        motion = MotionFromTrajectory(motion, problem)
    if not (np.isfinite(path_tolerance) and path_tolerance > 0):
        raise ConfigError(f"path tolerance must be positive, got {path_tolerance!r}")
    if motion.kind == "plan":
        samples = _plan_samples(problem, motion.plan, path_tolerance)
    elif motion.kind == "timing":
        samples = _timing_samples(problem, motion, path_tolerance)
    else:
        samples = _joint_samples(problem, motion, path_tolerance)
    rows = _dynamics_rows(problem, samples.s)
    if samples.q is not None:
        gap = np.abs((samples.q - rows["q"] + np.pi) % (2 * np.pi) - np.pi).max(axis=1)
        off = np.flatnonzero(gap > BRANCH_TOLERANCE_RAD)
        if off.size:
            i = int(off[0])
            raise ConfigError(
                f"{motion.source}: at t = {samples.t[i]:.6g} s the joint trajectory "
                f"leaves the task's inverse-kinematics branch (elbow_sign "
                f"{problem.elbow_sign:+d}): its angles differ by {gap[i]:.3g} rad at "
                f"S = {samples.s[i]:.6g}"
            )
    T = rows["m"] * samples.sddot[:, None] + rows["b"] * (samples.sdot**2)[:, None]
    use, capability, scale = _use_and_scale(T, rows, samples.sdot)
    names = list(problem.dynamics.limit_names)

    def violation(i, j):
        return Violation(float(samples.t[i]), float(samples.s[i]), names[j],
                         float(use[i, j]), float(T[i, j]), float(capability[i, j]),
                         int(i))

    i, j = np.unravel_index(int(np.argmax(use)), use.shape)
    worst = violation(i, j)
    over = np.flatnonzero(use.max(axis=1) > 1 + FEASIBILITY_TOLERANCE)
    first = None
    if over.size:
        i = int(over[0])
        first = violation(i, int(np.argmax(use[i])))
    i, j = np.unravel_index(int(np.argmax(scale)), scale.shape)
    min_scale = float(scale[i, j]) * (1 + SCALE_MARGIN)
    if not np.isfinite(min_scale):
        raise ConfigError(
            f"{motion.source}: no slow-down meets limit {names[j]} at "
            f"t = {samples.t[i]:.6g} s (its capability is zero on the side demanded)"
        )
    scaled = ScaleMotion(motion, min_scale) if min_scale > 0 else motion
    if optimal_plan is None and compute_optimal:
        optimal_plan = PlanPath(problem, "bdg")
    result = CheckResult(
        motion=motion, problem=problem, t=samples.t, s=samples.s, sdot=samples.sdot,
        sddot=samples.sddot, Tstar=T, use=use, time_scale=scale, limit_names=names,
        num_jets=problem.dynamics.num_jets, worst=worst, first_violation=first,
        min_time_scale=min_scale, time_scale_limit=names[j], scaled_motion=scaled,
        optimal_plan=optimal_plan,
    )
    _logger.info("check: %s", result.status)
    return result


__all__ = [
    "BRANCH_TOLERANCE_RAD",
    "CheckMotion",
    "CheckResult",
    "DEFAULT_PATH_TOLERANCE",
    "FEASIBILITY_TOLERANCE",
    "JointMotion",
    "LoadMotion",
    "Motion",
    "MotionFromTrajectory",
    "ScaleMotion",
    "ScalePlan",
    "TimingLaw",
    "Violation",
]
