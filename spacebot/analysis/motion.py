"""A timed motion along a task's path, as given: the input of `spacebot.analysis.check`.

A motion is one of

- a timing law S(t): a `PiecewisePolynomial` with one row, or samples (t, S)
  fitted by `TimingLaw` -- or samples (t, S, S', S'') of a motion of constant
  S'' between them (a plan's feedforward CSV), which `TimingLaw` reads
  exactly;
- a joint trajectory q(t) of the arm: a `PiecewisePolynomial` with na rows, or
  samples (t, q) fitted by `JointMotion`; it is projected onto the path;
- a `Plan` (from any planner or setting, on any grid of the same path).

Samples are fitted by Drake's
``PiecewisePolynomial.CubicWithContinuousSecondDerivatives`` with its
not-a-knot end conditions: the C2 cubic spline through the rows, so S'' (or
q'') is continuous and piecewise linear, and no end speed is imposed.
A plan is not such a spline: its S'' is constant on every interval and
jumps at the grid points (at switching points from one limit to another),
which a spline through its S rounds off, asking more of the limits there.
So samples that also give S' and S'' (the columns ``Sdot`` and ``Sddot``
of ``spacebot plan --csv``) are read as the piecewise-quadratic S(t) they
describe: on [t_k, t_k+1], S_k + S'_k tau + S''_k tau^2 / 2 (each row's S''
that of the interval starting there), when every interval's quadratic
meets the next row's S and S' within QUADRATIC_TOLERANCE.

**Time scale.**  Running the motion slower by c (t -> t0 + c (t - t0)) gives
S' -> S'/c and S'' -> S''/c^2 (`ScaleMotion`, `Plan.WithTimeScale`).
"""

from __future__ import annotations

import csv
import dataclasses
import logging
import os
from typing import Optional

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from spacebot.core.errors import ConfigError
from spacebot.core.files import atomic_write_csv
from spacebot.planning.cubics import PolynomialFromCoefficients
from spacebot.planning.plan import Plan
from spacebot.planning.problem import PathProblem

_logger = logging.getLogger(__name__)

TIME_COLUMNS = ("t", "t_s")
"""Accepted names of a motion file's time column [s]."""

PATH_COLUMN = "S"
"""Name of a motion file's path-coordinate column [m, or rad on joint paths]."""

SPEED_COLUMN = "Sdot"
"""Name of a motion file's path-speed column S' [m/s, or rad/s]."""

ACCELERATION_COLUMN = "Sddot"
"""Name of a motion file's path-acceleration column S'' [m/s^2, or rad/s^2]."""

QUADRATIC_TOLERANCE = 1e-8
"""Relative mismatch (of the largest |S|, and of the largest |S'|) allowed
between an interval's quadratic at its end and the next sample's S and S'
for samples (t, S, S', S'') to read as a piecewise-quadratic timing law.  A
plan's CSV, written to 12 digits, meets it with room (~1e-11)."""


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
    for a trajectory given as such); a piecewise-quadratic timing law's
    values are S, S', S'' (columns t, S, Sdot, Sddot).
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

    @property
    def kind_name(self) -> str:
        """The kind in words: "timing law", "joint trajectory" or "plan"."""
        return _KIND_NAMES[self.kind]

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
            raise ConfigError(f"{name}: a {self.kind_name} is saved as .csv")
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


def _quadratic_mismatch(t, values) -> tuple[int, float]:
    """The interval k whose quadratic (S_k, S'_k, S''_k over [t_k, t_k+1])
    misses the next sample's S or S' by the most, relative to the largest
    |S| or |S'|, and that mismatch."""
    s, v, a = values.T
    h = np.diff(t)
    miss_s = np.abs(s[:-1] + v[:-1] * h + 0.5 * a[:-1] * h**2 - s[1:])
    miss_v = np.abs(v[:-1] + a[:-1] * h - v[1:])
    tiny = np.finfo(float).tiny
    rel = np.maximum(miss_s / max(np.abs(s).max(), tiny),
                     miss_v / max(np.abs(v).max(), tiny))
    k = int(np.argmax(rel))
    return k, float(rel[k])


def _quadratics(t: np.ndarray, values: np.ndarray) -> PiecewisePolynomial:
    """The piecewise-quadratic S(t) of samples (M,) t and (M, 3) S, S', S''."""
    coeffs = [np.array([[s, v, 0.5 * a]]) for s, v, a in values[:-1]]
    return PolynomialFromCoefficients(t, coeffs)


def TimingLaw(t, s, source: str = "API", sdot=None, sddot=None) -> Motion:
    """A timing law S(t) fitted to samples t (M,) [s], s (M,) [m or rad].

    The C2 not-a-knot cubic spline through the samples (Drake's
    CubicWithContinuousSecondDerivatives); times must increase, M >= 3.
    With sdot (M,) [m/s] and sddot (M,) [m/s^2] too: the piecewise-quadratic
    S(t) with S'' = sddot[k] on [t_k, t_k+1] from s[k], sdot[k] (the last
    sddot is not used), as a plan's samples describe it; ConfigError unless
    each interval's quadratic meets the next sample's S and S' within
    QUADRATIC_TOLERANCE.
    source: a name for messages (a file name).
    """
    if (sdot is None) != (sddot is None):
        raise ConfigError(f"{source}: give both sdot and sddot, or neither")
    if sdot is None:
        t, values = _check_samples(source, t, s)
        return Motion(
            "timing", _spline(t, values), source=source, columns=["t", PATH_COLUMN],
            t_samples=t, values=values,
        )
    t, values = _check_samples(source, t, np.column_stack([
        np.ravel(s), np.ravel(sdot), np.ravel(sddot)]))
    k, miss = _quadratic_mismatch(t, values)
    if miss > QUADRATIC_TOLERANCE:
        raise ConfigError(
            f"{source}: S, S' and S'' do not describe a motion of constant S'' "
            f"between samples {k} and {k + 1} (t = {t[k]:.9g}..{t[k + 1]:.9g} s): "
            f"it misses the next sample's S or S' by {miss:.3g} of the largest")
    return _quadratic_law(t, values, source,
                          ["t", PATH_COLUMN, SPEED_COLUMN, ACCELERATION_COLUMN])


def _quadratic_law(t, values, source, columns) -> Motion:
    return Motion("timing", _quadratics(t, values), source=source, columns=columns,
                  t_samples=t, values=values)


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
    (``phi4,phi5,phi6`` for the paper's arm) [rad].  A timing law that also
    has columns ``Sdot`` and ``Sddot`` consistent with constant S'' between
    rows (within QUADRATIC_TOLERANCE) reads as that piecewise-quadratic S(t)
    (see the module text; otherwise they are ignored and S is fitted by the
    spline).  Other columns are ignored, so the feedforward CSV of
    ``spacebot plan --csv`` reads as the plan's own timing law.  Rows are
    numbered as lines of the file in messages.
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
        if SPEED_COLUMN in header and ACCELERATION_COLUMN in header:
            wanted += [SPEED_COLUMN, ACCELERATION_COLUMN]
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
    if kind == "timing" and values.shape[1] == 3:  # t, S, S', S'': a plan's S(t)?
        k, miss = _quadratic_mismatch(t, values)
        if miss <= QUADRATIC_TOLERANCE:
            return _quadratic_law(t, values, name, [time_col] + wanted)
        _logger.info("%s: its %s and %s columns miss constant S'' between rows %d "
                     "and %d by %.3g; fitting S alone", name, SPEED_COLUMN,
                     ACCELERATION_COLUMN, rows[k], rows[k + 1], miss)
        values, wanted = values[:, :1], wanted[:1]
    return Motion(
        kind, _spline(t, values), source=name, columns=[time_col] + wanted,
        t_samples=t, values=values,
    )


def ScaleMotion(motion: Motion, scale: float) -> Motion:
    """The motion run slower by scale (> 0; < 1 runs it faster):
    t -> t0 + scale (t - t0), with t0 the motion's start time.

    S' becomes S'/scale and S'' becomes S''/scale^2.  A plan keeps its grid
    (t, S', S'' scaled exactly); a trajectory is Drake's ScaleTime of it (the
    samples of a piecewise-quadratic timing law keep their S, their S' and
    S'' scaled).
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
    values = motion.values
    if motion.kind == "timing" and values is not None and values.shape[1] == 3:
        values = values / np.array([1.0, scale, scale**2])
    return dataclasses.replace(motion, trajectory=trajectory, t_samples=t_samples,
                               values=values)


__all__ = [
    "JointMotion",
    "LoadMotion",
    "Motion",
    "MotionFromTrajectory",
    "ACCELERATION_COLUMN",
    "PATH_COLUMN",
    "QUADRATIC_TOLERANCE",
    "SPEED_COLUMN",
    "ScaleMotion",
    "TIME_COLUMNS",
    "TimingLaw",
]
