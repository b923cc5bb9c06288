"""Check a given motion against the jet and motor limits, and scale it to fit.

The paper notes that any motion lying above the optimal one in the phase plane
violates a limit.  `CheckMotion` takes a timed motion along a task's path (a
timing law, a joint trajectory or a plan: `spacebot.analysis.motion`) and answers: does
it saturate a jet or a motor, where, by how much, and how much slower must it
run to stay within every limit?  The motion is sampled along the path as
`spacebot.analysis.sampling` describes.

**Demand.**  Along the path every row reads T*_i = m*_i(S) S'' + b*_i(S) S'^2
(eqs. 5-7; `spacebot.dynamics.rows.Rows`), computed at every sample's S
(`PathProblem.RowsAt`: the grid's where a sample falls on it, else
`PathProblem.DynamicsAt`).  A row's use is demand over capability
(`spacebot.core.limits.DemandOverCapability`: |T*_i| over the capability on its
side, at the sample's speed |S'| for a torque-speed line); a first-order bound
S' <= v_max is used by S' / v_max.  Use <= 1 is within the limit.

**Time scale.**  Running the motion slower by c (t -> t0 + c (t - t0)) gives
S' -> S'/c and S'' -> S''/c^2, so T* -> T*/c^2.  A limit without a
torque-speed line is met when c >= sqrt(use); with a line, capability
cap0 + slope |S'|/c, the smallest c solves cap0 c^2 + slope |S'| c = |T*| (a
quadratic, solved in closed form per sample); a first-order bound is met when
c >= S' / v_max.  min_time_scale is the largest
of these over samples and limits (< 1: the motion could run faster), rounded
up by SCALE_MARGIN so that the scaled motion checks <= 1 in floating point.

**Every facet.**  A redundant layout's planning problem may keep only the
facets of the achievable base wrenches that come near binding on its path
(`spacebot.dynamics.rows.ChooseJetFacets`); a motion that is not the plan
can break another one, so the check judges the jets on every facet.

**Feedforward and propellant.**  The verdict comes from the rows alone.  The
jet forces are the minimum-propellant allocation of the base wrench
(`JetSet.Allocate`) at the samples where the wrench is achievable (every jet
row's use <= 1 + FEASIBILITY_TOLERANCE); where it is not, a redundant
layout has no such forces (NaN) and the summary says where
(``unachievable_wrench``), with the impulse and propellant None; six two-way
jets have their unique forces A^-1 W everywhere, beyond their limits where
the wrench is out of reach.  An actuation without jets (`Actuation.uses_jets`
false: free floating, reaction wheels) charges them nothing; with wheels
(`Actuation.uses_wheels`) the base's moment is the wheels' torque.
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import os
from typing import Optional, Union

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from spacebot.analysis.motion import Motion, MotionFromTrajectory, ScaleMotion
from spacebot.analysis.sampling import SampleMotion
from spacebot.core.errors import ConfigError, InfeasibleError
from spacebot.core.files import atomic_write_csv
from spacebot.core.limits import JET, MOTOR
from spacebot.planning import PlanPath
from spacebot.planning.plan import Plan
from spacebot.planning.problem import PathProblem
from spacebot.system.allocation import IspOrNone, Propellant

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
    Tstar: (M, K) the rows' values (for the paper's six jets: jet forces N,
    then motor torques N m).  forces: (M, nF) the required generalized forces
    (base wrench [M; F] about its centre of mass in B, joint torques).
    use: (M, K + J) demand over capability (<= 1 within the limit) of the K
    rows, then S' over each of the J first-order bounds.
    time_scale: (M, K + J) the smallest slow-down meeting each limit at each
    sample.  limit_names: (K + J,) jet rows (for a redundant layout every
    facet of its wrench set), motors, wheels, first-order bounds;
    limit_groups: (K + J,) their actuator groups ("jet", "motor", "wheel",
    and "bound" for a first-order bound).
    worst: the largest use (a Violation even when it is <= 1); first_violation:
    the earliest sample above 1 + FEASIBILITY_TOLERANCE, or None.
    min_time_scale: the smallest c with which the motion slowed by c meets
    every limit (< 1: it could run faster); time_scale_limit: the limit that
    sets it.  scaled_motion: the motion slowed by min_time_scale.
    optimal_plan: the time-optimal (switching-point) plan on the same path,
    or None.  motion: the Motion checked; problem: the task.
    q: (M, na) the arm's angles [rad] at the samples: the task's inverse
    kinematics at S, with which T* is computed.
    jet_use: (M,) the largest use of the jets' rows at each sample (zeros
    without jet rows): the base wrench is achievable where it is
    <= 1 + FEASIBILITY_TOLERANCE.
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
    forces: np.ndarray
    worst: Violation
    first_violation: Optional[Violation]
    min_time_scale: float
    time_scale_limit: str
    scaled_motion: Motion
    optimal_plan: Optional[Plan] = None
    q: Optional[np.ndarray] = None
    jet_use: Optional[np.ndarray] = None
    limit_groups: Optional[list[str]] = None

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
    def jet_wrench_achievable(self) -> np.ndarray:
        """(M,) True where the jets can make the base wrench (every jet row's
        use <= 1 + FEASIBILITY_TOLERANCE; everywhere for an actuation
        without jets, which asks them for nothing)."""
        if not self.problem.actuation.uses_jets or self.jet_use is None:
            return np.ones(len(self.t), dtype=bool)
        return self.jet_use <= 1 + FEASIBILITY_TOLERANCE

    @functools.cached_property
    def jet_forces(self) -> np.ndarray:
        """Feedforward jet forces (M, nj) [N] at the samples t (file order).

        Zero for an actuation without jets.  Else the minimum-propellant
        allocation of the base wrench where it is achievable (a wrench
        within FEASIBILITY_TOLERANCE outside the set drawn back onto it);
        where it is not, NaN, except for six two-way jets, whose forces
        A^-1 W are unique (and there beyond their limits)."""
        jets = self.problem.dynamics.jets
        M = len(self.t)
        if not self.problem.actuation.uses_jets:
            return np.zeros((M, jets.num_jets))
        W = self.forces[:, :6]
        if jets.linear_allocation:
            return jets.Allocate(W)
        F = np.full((M, jets.num_jets), np.nan)
        ok = self.jet_wrench_achievable
        if ok.any():
            over = np.maximum(self.jet_use[ok], 1.0)[:, None]
            F[ok] = _allocate(jets, W[ok] / over)
        return F

    @property
    def wheel_torques(self) -> Optional[np.ndarray]:
        """Feedforward wheel torques (M, nw) [N m] at the samples t: the
        base's moment (None for an actuation without wheels)."""
        if not self.problem.actuation.uses_wheels:
            return None
        return self.problem.robot.wheels.TorquesFromMoment(self.forces[:, :3])

    @property
    def wheel_momenta(self) -> Optional[np.ndarray]:
        """The wheels' stored momentum (M, nw) [N m s] at the samples, |h'(S)|
        S' (h' interpolated linearly in S between grid points; None for an
        actuation without wheels)."""
        if not self.problem.actuation.uses_wheels:
            return None
        h = np.abs(self.problem.dynamics.wheel_momentum_per_speed)
        grid = self.problem.s
        per_speed = np.column_stack([np.interp(self.s, grid, h[:, k])
                                     for k in range(h.shape[1])])
        return per_speed * np.abs(self.sdot)[:, None]

    @property
    def joint_torques(self) -> np.ndarray:
        """Feedforward motor torques (M, na) [N m] at the samples t."""
        return self.forces[:, 6:]

    def Propellant(self) -> dict:
        """Total impulse [N s] and propellant [kg] of the jet forces, per jet
        and in total: the trapezoid rule on the samples (propellant None
        without every jet's Isp).  Every entry None where some sample has
        no jet forces (its wrench is out of the jets' reach): see
        `UnachievableWrench`."""
        F = self.jet_forces
        isp = IspOrNone(self.problem.dynamics.jets.isp_s)
        if np.isnan(F).any():
            return dict.fromkeys(("total_impulse_Ns", "impulse_per_jet_Ns",
                                  "propellant_kg", "propellant_per_jet_kg"))
        return Propellant(self.t, F, isp)

    def UnachievableWrench(self) -> Optional[dict]:
        """Where the jets cannot make the base wrench: None when they can at
        every sample, else the number of samples, the first and last of
        them (time [s], S) and the largest jet row's use there."""
        bad = np.flatnonzero(~self.jet_wrench_achievable)
        if not bad.size:
            return None
        i, k = int(bad[0]), int(bad[-1])
        return {"samples": int(bad.size), "first_time_s": float(self.t[i]),
                "first_s": float(self.s[i]), "last_time_s": float(self.t[k]),
                "last_s": float(self.s[k]),
                "worst_use": float(self.jet_use[bad].max())}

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
            "motion_kind": self.motion.kind_name,
            "motion": self.motion.source,
            "time_s": self.duration,
            "scaled_time_s": self.min_time_scale * self.duration,
            "optimal_time_s": self.optimal_time_s,
            "s_range": [float(self.s.min()), float(self.s.max())],
            "path_length": float(self.problem.path.length),
            "peak_use": self.PeakUse(),
            "peak_jet_force_N": _peaks(self.jet_forces),
            "peak_joint_torque_Nm": np.abs(self.joint_torques).max(axis=0).tolist(),
            "samples": int(len(self.t)),
            "status": self.status,
            "unachievable_wrench": self.UnachievableWrench(),
            **self.Propellant(),
            **self._ActuationSummary(),
        }

    def _ActuationSummary(self) -> dict:
        """The actuation's entries, as in a plan's summary (`ModeSummary`):
        mode, and with wheels each wheel's peak torque [N m] and stored
        momentum [N m s]."""
        actuation = self.problem.actuation
        out = {"mode": actuation.name}
        if actuation.uses_wheels:
            out["peak_wheel_torque_Nm"] = _peaks(self.wheel_torques)
            out["peak_wheel_momentum_Nms"] = _peaks(self.wheel_momenta)
        return out

    def SaveFeedforwardCsv(self, filename: "str | os.PathLike") -> None:
        """Writes t, S, S', S'', jet forces, motor torques and the arm's angles
        q at the samples (CSV, atomically).  The columns are named as in
        `Plan.SaveFeedforwardCsv` (q as ``q_<joint>_rad``, here last)."""
        dyn = self.problem.dynamics
        motors = [n for n, g in zip(dyn.limit_names, dyn.row_groups) if g == MOTOR]
        names = ["t_s", "S", "Sdot", "Sddot"]
        names += [f"F_{n}_N" for n in dyn.jets.names]
        names += [f"tau_{n}_Nm" for n in motors]
        names += [f"q_{n}_rad" for n in motors]
        columns = [self.t, self.s, self.sdot, self.sddot, self.jet_forces,
                   self.joint_torques, self.q]
        if self.wheel_torques is not None:
            columns.append(self.wheel_torques)
            names += [f"tau_{n}_Nm" for n in self.problem.robot.wheels.names]
        atomic_write_csv(filename, names, np.column_stack(columns))


def _peaks(values: np.ndarray) -> list:
    """The largest |value| of every column, None for a column with no value
    (all NaN)."""
    values = np.abs(np.asarray(values, dtype=float))
    known = ~np.isnan(values)
    return [float(values[known[:, k], k].max()) if known[:, k].any() else None
            for k in range(values.shape[1])]


def _allocate(jets, W: np.ndarray) -> np.ndarray:
    """`JetSet.Allocate` of achievable wrenches W (M, 6); a sample it still
    refuses (a wrench on the set's boundary beyond the allocation's
    precision) is allocated alone, and left NaN if refused again."""
    try:
        return jets.Allocate(W)
    except InfeasibleError:
        pass
    F = np.full((W.shape[0], jets.num_jets), np.nan)
    for i, w in enumerate(W):
        try:
            F[i] = jets.Allocate(w[None, :])[0]
        except InfeasibleError:
            _logger.info("check: no jet forces for the wrench of sample %d", i)
    return F


def _use_and_scale(rows, sdot, sddot):
    """Use (M, R), demand (M, R) and capability (M, R) on the demand's side
    (signed as the demand) and the smallest time scale (M, R) of every row
    and then every first-order bound (R = K + J).

    A row's use is `spacebot.core.limits.DemandOverCapability`.  On the side the
    demand is on, capability cap0 + slope |S'| (slope <= 0 for a torque-speed
    line); slowed by c: demand |T|/c^2, capability cap0 + slope |S'|/c, met
    when cap0 c^2 + slope |S'| c - |T| >= 0.  A bound S' <= v is met when
    slowed by S' / v.
    """
    T = rows.Tstar(sdot, sddot)
    use = rows.LimitUse(sdot, sddot)
    speed = np.abs(sdot)[:, None]
    positive = T >= 0
    demand = np.abs(T)
    cap0 = np.where(positive, rows.upper, -rows.lower)
    slope = np.where(positive, rows.upper_slope, -rows.lower_slope)
    cap = cap0 + slope * speed
    with np.errstate(divide="ignore", invalid="ignore"):
        b = slope * speed
        root = (-b + np.sqrt(b * b + 4.0 * cap0 * demand)) / (2.0 * cap0)
    scale = np.where(demand == 0, 0.0, np.where(cap0 > 0, root, np.inf))
    v = rows.speed_bounds.v_max
    speed_use = speed / v
    return (np.hstack([use, speed_use]), np.hstack([T, np.broadcast_to(speed, v.shape)]),
            np.hstack([np.where(positive, cap, -cap), v]), np.hstack([scale, speed_use]))


def _EveryFacet(problem: PathProblem) -> PathProblem:
    """problem with a jet row on every facet of the achievable base wrenches
    (problem itself when it keeps them all or has no jet rows)."""
    dyn = problem.dynamics
    if not problem.actuation.uses_jets or dyn.num_jet_rows == 0 or dyn.jet_facets is None:
        return problem
    if len(dyn.jet_facets) == dyn.jets.Facets().num_rows:
        return problem
    return problem.WithJetFacets(None)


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
    samples = SampleMotion(problem, motion, path_tolerance)
    rows_problem = _EveryFacet(problem)
    rows, q_task, (forces_m, forces_b) = rows_problem.RowsAt(samples.s)
    if samples.q is not None:
        gap = np.abs((samples.q - q_task + np.pi) % (2 * np.pi) - np.pi).max(axis=1)
        off = np.flatnonzero(gap > BRANCH_TOLERANCE_RAD)
        if off.size:
            i = int(off[0])
            raise ConfigError(
                f"{motion.source}: at t = {samples.t[i]:.6g} s the joint trajectory "
                f"leaves the task's inverse-kinematics branch (elbow_sign "
                f"{problem.elbow_sign:+d}): its angles differ by {gap[i]:.3g} rad at "
                f"S = {samples.s[i]:.6g}"
            )
    use, T, capability, scale = _use_and_scale(rows, samples.sdot, samples.sddot)
    names = list(rows.limit_names) + rows.speed_bound_names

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
    groups = list(rows_problem.dynamics.row_groups)
    groups += ["bound"] * (len(names) - len(groups))
    jet_cols = [k for k, g in enumerate(groups) if g == JET]
    jet_use = (use[:, jet_cols].max(axis=1) if jet_cols
               else np.zeros(len(samples.t)))
    if optimal_plan is None and compute_optimal:
        optimal_plan = PlanPath(problem, "bdg")
    result = CheckResult(
        motion=motion, problem=problem, t=samples.t, s=samples.s, sdot=samples.sdot,
        sddot=samples.sddot, Tstar=T[:, :rows.num_rows], use=use, time_scale=scale,
        limit_names=names,
        forces=forces_m * samples.sddot[:, None] + forces_b * (samples.sdot**2)[:, None],
        worst=worst, first_violation=first,
        min_time_scale=min_scale, time_scale_limit=names[j], scaled_motion=scaled,
        optimal_plan=optimal_plan, q=q_task, jet_use=jet_use, limit_groups=groups,
    )
    _logger.info("check: %s", result.status)
    return result


__all__ = [
    "BRANCH_TOLERANCE_RAD",
    "CheckMotion",
    "CheckResult",
    "DEFAULT_PATH_TOLERANCE",
    "FEASIBILITY_TOLERANCE",
    "Violation",
]

