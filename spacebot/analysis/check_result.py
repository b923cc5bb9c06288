"""The verdict of a checked motion (`CheckResult`): the use of every limit
at every sample, the worst one, the slow-down that fits, and the feedforward
it implies (jet forces where the wrench is achievable, joint torques, wheel
torques and momenta, propellant); `spacebot.analysis.check.CheckMotion`
makes it.
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import os
from typing import Optional

import numpy as np

from spacebot.analysis.motion import Motion
from spacebot.core.errors import InfeasibleError
from spacebot.core.files import atomic_write_csv
from spacebot.core.limits import MOTOR
from spacebot.geometry.clearance import Clearance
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


RATE_KEYS = ("peak_path_jerk", "peak_joint_jerk_rad_s3", "peak_torque_rate_Nm_s",
             "peak_rate_use")
"""The third-order keys of a check's summary (`spacebot.dynamics.rates.RateSummary`;
null for a motion that does not move forward along the path)."""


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
    # The path's clearance (`spacebot.geometry.clearance.Clearance`; None: not
    # checked).  A motion closer than the task's clearance_m is a violation
    # of its own (`clearance_violation`), beside the limits' verdict.
    clearance: Optional[Clearance] = None
    # The motion's third-order numbers on the task's grid
    # (`spacebot.dynamics.rates.RateSummary`; None: it does not move forward
    # along the path).  Exceeding a third-order limit is a violation of its
    # own (`rate_violation`), beside the limits' verdict.
    rates: Optional[dict] = None

    @property
    def rate_violation(self) -> Optional[str]:
        """One line naming the third-order limit the motion exceeds most
        (above 1 + FEASIBILITY_TOLERANCE), or None."""
        use = (self.rates or {}).get("peak_rate_use")
        if not use:
            return None
        name = max(use, key=use.get)
        if use[name] <= 1 + FEASIBILITY_TOLERANCE:
            return None
        return f"{name} at {use[name]:.6g} of its limit"

    @property
    def clearance_violation(self) -> Optional[str]:
        """One line naming the pair and S where the motion comes closer than
        the task's clearance_m (or collides), or None."""
        c = self.clearance
        if c is None or not c.violated:
            return None
        return c.Violation(unit=self.problem.s_unit)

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
            F[ok] = AllocateAchievable(jets, W[ok] / over)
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
        # A clash comes first: the limits' verdict follows it.
        clash = ("" if self.clearance_violation is None
                 else f"clearance violated: {self.clearance_violation}; limits ")
        if self.rate_violation is not None:
            clash = f"third-order limit exceeded: {self.rate_violation}; " + (
                clash or "limits ")
        if self.feasible:
            return (
                f"{clash}feasible: worst use {w.ratio:.6g} of {where}; the motion takes "
                f"{self.duration:.4g} s, {scaled}{optimal}"
            )
        f = self.first_violation
        return (
            f"{clash}infeasible: {f.limit} first exceeded at t = {f.time_s:.4g} s, "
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
            "peak_jet_force_N": PeakValues(self.jet_forces),
            "peak_joint_torque_Nm": np.abs(self.joint_torques).max(axis=0).tolist(),
            "samples": int(len(self.t)),
            "status": self.status,
            "unachievable_wrench": self.UnachievableWrench(),
            **self.Propellant(),
            **self._ActuationSummary(),
            **(Clearance(checked=False).Summary() if self.clearance is None
               else self.clearance.Summary()),
            "clearance_violation": self.clearance_violation,
            **(self.rates or dict.fromkeys(RATE_KEYS)),
            "rate_violation": self.rate_violation,
        }

    def _ActuationSummary(self) -> dict:
        """The actuation's entries, as in a plan's summary (`ModeSummary`):
        mode, and with wheels each wheel's peak torque [N m] and stored
        momentum [N m s]."""
        actuation = self.problem.actuation
        out = {"mode": actuation.name}
        if actuation.uses_wheels:
            out["peak_wheel_torque_Nm"] = PeakValues(self.wheel_torques)
            out["peak_wheel_momentum_Nms"] = PeakValues(self.wheel_momenta)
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


def PeakValues(values: np.ndarray) -> list:
    """The largest |value| of every column, None for a column with no value
    (all NaN)."""
    values = np.abs(np.asarray(values, dtype=float))
    known = ~np.isnan(values)
    return [float(values[known[:, k], k].max()) if known[:, k].any() else None
            for k in range(values.shape[1])]


def AllocateAchievable(jets, W: np.ndarray) -> np.ndarray:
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
