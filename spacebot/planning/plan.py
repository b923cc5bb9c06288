"""The `Plan`: a timing law S(t) along a path, with its actuator demands.

On the grid s_0 < ... < s_{N-1} the plan holds S' at every grid point and a
constant S'' on every interval, so on interval k (t_k <= t <= t_{k+1})

    S(t) = s_k + S'_k tau + S''_k tau^2 / 2,   tau = t - t_k,

with S'_{k+1}^2 = S'_k^2 + 2 S''_k (s_{k+1} - s_k) and
t_{k+1} - t_k = 2 (s_{k+1} - s_k) / (S'_k + S'_{k+1}).  The limits hold at both
ends of every interval: at grid point k with (S'_k, S''_k) and at grid point
k+1 with (S'_{k+1}, S''_k).  So T* is within its limits on both sides of every
grid point, and inside an interval (where x = S'^2 is linear in S) it departs
from them only by the curvature of m*(S), b*(S): O(ds^2), not O(ds).

This module holds the timing law (`Plan`, evaluation at any time, the Drake
trajectories of S and q); `Plan` takes its feedforward methods from
`spacebot.planning.feedforward` and its file methods from
`spacebot.planning.plan_files` (mixins), the piecewise-cubic helpers from
`spacebot.planning.cubics`.
"""

from __future__ import annotations

import dataclasses
from typing import Optional

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from spacebot.core.errors import ConfigError
from spacebot.dynamics.rates import RateSummary
from spacebot.geometry.clearance import Clearance
from spacebot.planning.accuracy import PredictAccuracy
from spacebot.planning.cubics import PolynomialFromCoefficients
from spacebot.planning.feedforward import PlanFeedforward
from spacebot.planning.limit_curve import LimitCurve
from spacebot.planning.plan_files import PlanFiles
from spacebot.planning.problem import PathProblem
from spacebot.planning.timing import times_from_speeds


@dataclasses.dataclass
class PlanDiagnostics:
    """What a planner found on the way, beside the plan (None: not measured
    by that planner).

    plan_time_s: planning time [s] (convex: build_time_s + solve_time_s);
    solver, objective_s: the cone program's solver and optimal cost [s];
    limit_curve: the Limit Curve the planner used; switching_points: S of the
    switching points found; seeded_switches, repaired_steps: switching points
    seeded where no curve covered the path, steps repaired by sweeps;
    non_monotone_at: the S where a coarse grid may have cut below the
    optimum; possibly_suboptimal: the plan holds every limit but may be
    slower than this grid's optimum; speed_bounded: first-order bounds
    lowered the profile; acceleration_fraction: the trapezoid's (conventional);
    tightened_intervals, interval_rounds: intervals whose limits were
    tightened at their ends so that the limits hold inside them too, and the
    rounds of re-planning it took (`HoldInsideIntervals`); peak_interval_use:
    the largest demand over capability inside any interval; time_scale: the
    factor a scaled plan's time was multiplied by; braking_s,
    braking_overload: a plan from a state its limits cannot hold or slow in
    time exceeded them for braking_s [s] while braking, by a use up to
    braking_overload (> 1; `spacebot.planning.resume`).
    """

    plan_time_s: Optional[float] = None
    build_time_s: Optional[float] = None
    solve_time_s: Optional[float] = None
    solver: Optional[str] = None
    objective_s: Optional[float] = None
    limit_curve: Optional[LimitCurve] = None
    switching_points: list[float] = dataclasses.field(default_factory=list)
    seeded_switches: int = 0
    repaired_steps: int = 0
    non_monotone_at: Optional[float] = None
    possibly_suboptimal: bool = False
    speed_bounded: bool = False
    acceleration_fraction: Optional[float] = None
    tightened_intervals: int = 0
    interval_rounds: int = 0
    peak_interval_use: Optional[float] = None
    time_scale: Optional[float] = None
    # Rows the plan was found on when planned on an active subset
    # (`spacebot.planning.active_rows`); None: on all.
    active_rows: Optional[int] = None
    braking_s: Optional[float] = None
    braking_overload: Optional[float] = None


@dataclasses.dataclass
class Plan(PlanFeedforward, PlanFiles):
    """A planned motion along a path.

    s: grid (N,) [m]; sdot: S' at the grid (N,) [m/s]; sddot: S'' on each
    interval (N-1,) [m/s^2]; t: grid times (N,) [s]; method: the planner;
    status: a sentence for a person; problem: the PathProblem (None after
    `Plan.Load` without one); diagnostics: what the planner found on the
    way; path_q: the arm's joint angles at the grid (N, na) [rad] recorded in
    a plan file (None: take them from the problem).
    """

    s: np.ndarray
    sdot: np.ndarray
    sddot: np.ndarray
    t: np.ndarray
    method: str
    status: str
    problem: Optional[PathProblem] = None
    limit_names: list[str] = dataclasses.field(default_factory=list)
    diagnostics: PlanDiagnostics = dataclasses.field(default_factory=PlanDiagnostics)
    path_q: Optional[np.ndarray] = None
    # The path's clearance (`spacebot.geometry.clearance.Clearance`; set by
    # `PlanPath`, None where it was not checked).
    clearance: Optional[Clearance] = None
    # Computed once: the forces inside the intervals and their allocation,
    # keyed by the profile and problem they belong to.
    _cache: dict = dataclasses.field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def FromSpeeds(cls, problem: PathProblem, sdot, method: str, status: str,
                   diagnostics: Optional[PlanDiagnostics] = None) -> "Plan":
        """A plan from S' (N,) at the grid; S'' and t follow."""
        s = problem.s
        sdot = np.maximum(np.asarray(sdot, dtype=float), 0.0)
        sddot = np.diff(sdot**2) / (2.0 * np.diff(s))
        return cls(
            s=s, sdot=sdot, sddot=sddot, t=times_from_speeds(s, sdot),
            method=method, status=status, problem=problem,
            limit_names=list(problem.dynamics.limit_names),
            diagnostics=diagnostics or PlanDiagnostics(),
        )

    @property
    def duration(self) -> float:
        """Total time [s]."""
        return float(self.t[-1])

    @property
    def num_points(self) -> int:
        return len(self.s)

    @property
    def sddot_at_grid(self) -> np.ndarray:
        """S'' at each grid point (N,): the interval's to its right (last: left)."""
        return np.concatenate([self.sddot, self.sddot[-1:]])

    @property
    def sddot_before_grid(self) -> np.ndarray:
        """S'' just before each grid point (N,): the interval to its left
        (first: right)."""
        return np.concatenate([self.sddot[:1], self.sddot])

    def TstarAtGrid(self) -> np.ndarray:
        """T* (N, K) at the grid points with (S'_k, S''_k)."""
        return self._dyn().Tstar(self.sdot, self.sddot_at_grid)

    def TstarBeforeGrid(self) -> np.ndarray:
        """T* (N, K) at the grid points with (S'_k, S''_{k-1})."""
        return self._dyn().Tstar(self.sdot, self.sddot_before_grid)

    def PeakTstar(self) -> np.ndarray:
        """Largest |T*| (K,) over the grid points, on both sides of each."""
        after = np.abs(self.TstarAtGrid()).max(axis=0)
        return np.maximum(after, np.abs(self.TstarBeforeGrid()).max(axis=0))

    def LimitsAtGrid(self):
        """(lower, upper) limits (N, K) at the grid speeds."""
        return self._dyn().Limits(self.sdot)

    def LimitUse(self) -> np.ndarray:
        """Demand over capability (N, K) of every row, the larger of the two
        sides of each grid point (`spacebot.core.limits.DemandOverCapability`)."""
        dyn = self._dyn()
        return np.maximum(dyn.LimitUse(self.sdot, self.sddot_at_grid),
                          dyn.LimitUse(self.sdot, self.sddot_before_grid))

    def SpeedUse(self) -> np.ndarray:
        """S' over every first-order bound (N, J) at the grid."""
        return self._dyn().SpeedUse(self.sdot)

    def BindingLimits(self, tolerance: float = 1e-4) -> list[str]:
        """Names of the limits reached (within tolerance) somewhere on the
        plan: rows, then first-order bounds."""
        dyn = self._dyn()
        use = np.concatenate([self.LimitUse().max(axis=0),
                              self.SpeedUse().max(axis=0, initial=0.0)])
        names = list(self.limit_names) + dyn.speed_bound_names
        return [n for n, u in zip(names, use) if u >= 1 - tolerance]

    def WithTimeScale(self, scale: float) -> "Plan":
        """The plan run slower by scale (> 0; < 1 runs it faster) on its grid:
        t -> t0 + scale (t - t0), S' / scale, S'' / scale^2 (exact)."""
        if not (np.isfinite(scale) and scale > 0):
            raise ConfigError(f"a time scale must be finite and positive, got {scale!r}")
        t0 = self.t[0]
        return dataclasses.replace(
            self, t=t0 + scale * (self.t - t0), sdot=self.sdot / scale,
            sddot=self.sddot / scale**2,
            status=f"{self.status} (time scaled by {scale:.6g})",
            diagnostics=PlanDiagnostics(time_scale=scale), _cache={},
        )

    def PathJointAngles(self) -> np.ndarray:
        """The arm's joint angles at the grid (N, na) [rad] (empty when
        neither the problem nor the plan file gives them)."""
        if self.path_q is not None:
            return self.path_q
        if self.problem is None:
            return np.zeros((0, 0))
        return self.problem.dynamics.kinematics.q

    def _dyn(self):
        if self.problem is None:
            raise ConfigError("this plan has no problem attached (load it with one)")
        return self.problem.dynamics

    # --- evaluation at any time -------------------------------------------

    def IntervalAt(self, t) -> np.ndarray:
        """Index k (M,) of the interval holding each time t (M,)."""
        t = np.asarray(t, dtype=float)
        return np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.s) - 2)

    def PathStateAt(self, t):
        """S, S', S'' at times t (M,) [s]; clamped to [0, duration]."""
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.duration)
        k = self.IntervalAt(t)
        tau = t - self.t[k]
        a = self.sddot[k]
        s = self.s[k] + self.sdot[k] * tau + 0.5 * a * tau**2
        s = np.minimum(s, self.s[k + 1])
        sdot = np.maximum(self.sdot[k] + a * tau, 0.0)
        return s, sdot, a

    def Evaluate(self, t) -> dict:
        """The motion at times t (M,): S, S', S'', q, qdot, qddot (M, na),
        p_BE (M, 3), and T* (M, K) = [jet forces N, joint torques N m]."""
        if self.problem is None:
            raise ConfigError("this plan has no problem attached (load it with one)")
        s, sdot, sddot = self.PathStateAt(t)
        dyn = self.problem.DynamicsAt(s)
        kin = dyn.kinematics
        return {
            "t": np.clip(np.atleast_1d(t), 0, self.duration),
            "s": s,
            "sdot": sdot,
            "sddot": sddot,
            "q": kin.q,
            "qdot": kin.dq * sdot[:, None],
            "qddot": kin.ddq * (sdot**2)[:, None] + kin.dq * sddot[:, None],
            "p_BE": kin.p_BE,
            "Tstar": dyn.Tstar(sdot, sddot),
        }

    # --- export -----------------------------------------------------------

    def PathTrajectory(self) -> PiecewisePolynomial:
        """S(t) as a piecewise-quadratic Drake trajectory (exact)."""
        breaks = self.t
        coeffs = []
        for k in range(len(self.s) - 1):
            coeffs.append(np.array([[self.s[k], self.sdot[k], 0.5 * self.sddot[k]]]))
        return PolynomialFromCoefficients(breaks, coeffs)

    def JointTrajectory(self, samples_per_interval: int = 1) -> PiecewisePolynomial:
        """q(t) as a cubic Hermite Drake trajectory through the grid (or finer)."""
        key = ("joint_trajectory", samples_per_interval, self.sdot.tobytes(),
               self.t.tobytes(), id(self.problem))
        if key not in self._cache:  # inverse kinematics at the samples: once
            t = _refine(self.t, samples_per_interval)
            state = self.Evaluate(t)
            self._cache[key] = (t, state["q"].T.copy(), state["qdot"].T.copy())
        t, q, qdot = self._cache[key]
        return PiecewisePolynomial.CubicHermite(t, q, qdot)

    def RateSummary(self) -> dict:
        """The plan's third-order numbers (`spacebot.dynamics.rates.RateSummary`:
        peak path jerk, joint jerks, torque rates at the grid's resolution, and
        with the task's third-order limits each one's peak use)."""
        problem = self.problem
        return RateSummary(problem.dynamics, self.sdot**2, problem.rate_limits,
                           problem.robot.motor_names)

    def VibrationSummary(self) -> dict:
        """With a residual-vibration bound (`spacebot.planning.vibration`): the
        bound [rad] and each appendage's residual deflection in the plan's last
        flexible flight [rad] (the plan's method stays its start's); else {}."""
        bound = getattr(self.diagnostics, "bound_rad", None)
        if bound is None:
            return {}
        return {"max_residual_deflection_rad": bound,
                "residual_appendage_deflection_rad":
                    list(self.diagnostics.simulated_residual_rad[-1])}

    def Summary(self, predict: bool = False) -> dict:
        """The plan's key numbers, as plain Python (for JSON); predict: with
        the plan's predicted errors (`PredictAccuracy`, as `plan --json`
        reports them; else None, at no cost)."""
        propellant = self.Propellant()
        accuracy = PredictAccuracy(self) if predict else None
        return {
            "method": self.method,
            "status": self.status,
            "time_s": self.duration,
            "path_length_m": float(self.s[-1] - self.s[0]),
            "grid_points": int(len(self.s)),
            "peak_jet_force_N": self.PeakJetForces().tolist(),
            "peak_joint_torque_Nm": self.PeakJointTorques().tolist(),
            "binding": self.BindingLimits(),
            "plan_time_s": self.diagnostics.plan_time_s,
            "failed_jets": list(self._dyn().jets.failed),
            "margin": self._dyn().margin,
            # The plan's own estimate of its discretisation error (None with
            # the jets off): what an exact simulation of its feedforward shows.
            "predicted_base_drift_m": None if accuracy is None else accuracy.base_drift_m,
            "predicted_path_error_m": None if accuracy is None else accuracy.path_error_m,
            **propellant,
            **self.RateSummary(),
            **self.VibrationSummary(),
            **self.problem.actuation.Summary(self),
            **(self.clearance.Summary() if self.clearance is not None else {}),
        }


def _refine(t: np.ndarray, n: int) -> np.ndarray:
    if n <= 1:
        return t
    fractions = np.arange(n) / n
    fine = (t[:-1, None] + np.diff(t)[:, None] * fractions[None, :]).ravel()
    return np.concatenate([fine, t[-1:]])
