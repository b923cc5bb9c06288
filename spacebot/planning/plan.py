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
"""

from __future__ import annotations

import dataclasses
import io
import logging
import os
import zipfile
from typing import Optional

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from spacebot.core.errors import ConfigError, InfeasibleError
from spacebot.core.files import atomic_write_bytes, atomic_write_csv
from spacebot.core.limits import MOTOR, DemandOverCapability
from spacebot.dynamics.modes import ModeSummary
from spacebot.planning.limit_curve import LimitCurve
from spacebot.planning.problem import PathProblem

_logger = logging.getLogger(__name__)


def times_from_speeds(s: np.ndarray, sdot: np.ndarray) -> np.ndarray:
    """Grid times t (N,) [s] of constant-S'' intervals with speeds sdot (N,)."""
    ds = np.diff(s)
    denom = sdot[:-1] + sdot[1:]
    if np.any(denom <= 0):
        k = int(np.flatnonzero(denom <= 0)[0])
        raise InfeasibleError(
            f"the path speed is zero on the interval S = {s[k]:.6g}..{s[k + 1]:.6g}: "
            "the path cannot be traversed"
        )
    return np.concatenate([[0.0], np.cumsum(2.0 * ds / denom)])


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
    factor a scaled plan's time was multiplied by.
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


@dataclasses.dataclass
class Plan:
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
        return _polynomial_from_coefficients(breaks, coeffs)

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

    # Samples of every interval at the normalised times r = tau / dt below:
    # the ends reuse the grid's m*, b*, the thirds are new path points.
    _INTERVAL_FRACTIONS = np.linspace(0.0, 1.0, 4)

    def IntervalForces(self) -> tuple[np.ndarray, np.ndarray]:
        """The required generalized forces F (base wrench [M; F] about its
        centre of mass in B, then the joint torques) inside every interval at
        the normalised times r = (t - t_k) / dt_k of `_INTERVAL_FRACTIONS`:
        values (N-1, 4, nF) [N m, N], and dt (N-1,) [s].  Computed once a plan
        (the thirds are new path points: IK and inverse dynamics there)."""
        key = ("forces", self.sdot.tobytes(), self.t.tobytes(), id(self.problem))
        if key in self._cache:
            return self._cache[key]
        dyn = self._dyn()
        n = len(self.s) - 1
        fractions = self._INTERVAL_FRACTIONS
        dt = np.diff(self.t)
        a = self.sddot
        tau = fractions[None, 1:3] * dt[:, None]  # (n, 2)
        s_in = np.minimum(
            self.s[:-1, None] + self.sdot[:-1, None] * tau + 0.5 * a[:, None] * tau**2,
            self.s[1:, None],
        )
        sdot_in = np.maximum(self.sdot[:-1, None] + a[:, None] * tau, 0.0)
        inner = self.problem.DynamicsAt(s_in.ravel())
        nF = dyn.forces_m.shape[1]
        values = np.empty((n, 4, nF))
        values[:, 1:3] = (inner.forces_m * np.repeat(a, 2)[:, None]
                          + inner.forces_b * (sdot_in.ravel() ** 2)[:, None]
                          ).reshape(n, 2, nF)
        sdot_end = np.maximum(self.sdot[:-1] + a * dt, 0.0)
        values[:, 0] = dyn.forces_m[:-1] * a[:, None] + dyn.forces_b[:-1] * (
            self.sdot[:-1] ** 2)[:, None]
        values[:, 3] = dyn.forces_m[1:] * a[:, None] + dyn.forces_b[1:] * (
            sdot_end ** 2)[:, None]
        self._cache[key] = (values, dt)
        return values, dt

    def IntervalCubics(self) -> tuple[np.ndarray, np.ndarray]:
        """The rows' values inside every interval as cubics in the normalised
        time r = (t - t_k) / dt_k: coefficients (N-1, 4, K) of r^0..r^3, and
        dt (N-1,) [s].

        The rows (for the paper's system T*: jet forces [N], joint torques
        [N m]) jump where S'' does, at the grid times, so each interval gets
        its own cubic through the exact values at four times inside it (left
        end, thirds, right end); its error is O(dt^4) of an interval dt, far
        below the planner's discretisation error.
        """
        values, dt = self.IntervalForces()
        G = self._dyn().force_rows.G
        return CubicsThrough(values @ G.T), dt

    def CommandSamples(self) -> tuple[np.ndarray, np.ndarray]:
        """The actuators' commands at the four samples of every interval
        (`IntervalForces`): (N-1, 4, nj + na) [jet forces [N] (file order),
        joint torques [N m]], and dt (N-1,) [s].

        The jet forces are the minimum-propellant allocation of the base
        wrench at every sample (`JetSet.Allocate`), within the jets' limits.
        Allocated once a plan.
        """
        key = ("commands", self.sdot.tobytes(), self.t.tobytes(), id(self.problem))
        if key in self._cache:
            return self._cache[key]
        values, dt = self.IntervalForces()
        n = values.shape[0]
        if self._dyn().mode != "held":  # jets off (`spacebot.dynamics.modes`)
            jets = np.zeros((4 * n, self._dyn().jets.num_jets))
        else:
            jets = self._dyn().jets.Allocate(values[..., :6].reshape(4 * n, 6))
        out = (np.concatenate([jets.reshape(n, 4, -1), values[..., 6:]], axis=-1), dt)
        self._cache[key] = out
        return out

    def CommandCubics(self) -> tuple[np.ndarray, np.ndarray]:
        """The cubics in r through `CommandSamples`: coefficients
        (N-1, 4, nj + na) of r^0..r^3, and dt (N-1,) [s].  Where the
        allocation is linear (six two-way jets) the jets' cubics make the
        same base wrench as the wrench's own cubic."""
        samples, dt = self.CommandSamples()
        return CubicsThrough(samples), dt

    def _FeedforwardPieces(self) -> list:
        """The cubic Hermite pieces the feedforward plays, per interval:
        [(r (2,), values (2, K), d/dr (2, K)), ...] with r in the interval's
        normalised time; computed once a plan."""
        key = ("pieces", self.sdot.tobytes(), self.t.tobytes(), id(self.problem))
        if key in self._cache:
            return self._cache[key]
        c, _ = self.CommandCubics()
        if self._dyn().jets.linear_allocation:
            # One cubic Hermite piece an interval.
            ends = np.array([0.0, 1.0])
            value = np.stack([c[:, 0], c.sum(axis=1)], axis=1)
            deriv = np.stack([c[:, 1], c[:, 1] + 2.0 * c[:, 2] + 3.0 * c[:, 3]], axis=1)
            pieces = [[(ends, value[i], deriv[i])] for i in range(len(c))]
        else:
            pieces = self._allocated_pieces(c)
        self._cache[key] = pieces
        return pieces

    def _allocated_pieces(self, c: np.ndarray) -> list:
        """The feedforward pieces of every interval for a layout whose
        allocation is not linear: [(r (2,), values (2, K), d/dr (2, K)), ...]
        an interval.

        The minimum-propellant allocation is piecewise linear in the wrench
        (a linear program's): where every jet keeps its state (at its lower
        limit, at its upper limit, or between) at the four samples of an
        interval, it is one linear map there, so the cubic through the
        allocated samples makes the wrench's own cubic (error O(dt^4)); the
        jets at a limit stay exactly there.  Where a jet changes state, or a
        cubic could leave the limits, the jets play straight lines between
        the wrench's cubic allocated at _SUBSAMPLES + 1 points (within the
        limits: a box is convex; error O((dt / _SUBSAMPLES)^2)).  The motors
        keep their cubics.
        """
        jets = self._dyn().jets
        nj = jets.num_jets
        samples, _ = self.CommandSamples()
        r = self._INTERVAL_FRACTIONS
        F = samples[:, :, :nj]
        tol = 1e-9 * max(1.0, float(np.max(jets.upper)))
        state = np.where(F <= jets.lower + tol, 0, np.where(F >= jets.upper - tol, 2, 1))
        steady = np.all(state == state[:, :1], axis=(1, 2))
        high, low = CubicRange(F)
        steady &= np.all((high <= jets.upper) & (low >= jets.lower), axis=1)
        slopes = np.column_stack([np.zeros_like(r), np.ones_like(r), 2 * r, 3 * r**2])
        deriv = np.einsum("pj,njk->npk", slopes, c)
        fixed = state[:, 0] != 1  # (n, nj): jets at a limit all interval long
        ends = np.array([0, 3])
        # Where the state changes, the wrench's cubic (through the force
        # samples) is allocated at _SUBSAMPLES more points and played as
        # straight lines between them.
        unsteady = np.flatnonzero(~steady)
        fine = np.linspace(0.0, 1.0, _SUBSAMPLES + 1)
        if unsteady.size:
            values, _ = self.IntervalForces()
            wrench_c = CubicsThrough(values[unsteady][..., :6])  # (u, 4, 6)
            W = np.einsum("pj,ujk->upk", np.vander(fine, 4, increasing=True), wrench_c)
            W[:, 0], W[:, -1] = values[unsteady, 0, :6], values[unsteady, 3, :6]
            F_fine = jets.Allocate(W.reshape(-1, 6)).reshape(len(unsteady), len(fine), nj)
            F_fine[:, 0], F_fine[:, -1] = F[unsteady, 0], F[unsteady, 3]
            motor_c = c[unsteady][..., nj:]
            motors = np.einsum("pj,ujk->upk", np.vander(fine, 4, increasing=True), motor_c)
            motors_d = np.einsum("pj,ujk->upk", np.column_stack(
                [np.zeros_like(fine), np.ones_like(fine), 2 * fine, 3 * fine**2]), motor_c)
            motors[:, 0] = samples[unsteady, 0, nj:]
            motors[:, -1] = samples[unsteady, 3, nj:]
        where = {int(i): u for u, i in enumerate(unsteady)}
        pieces = []
        for i in range(len(samples)):
            if steady[i]:
                d = deriv[i, ends].copy()
                d[:, :nj][:, fixed[i]] = 0.0
                pieces.append([(r[ends], samples[i, ends], d)])
                continue
            u = where[i]
            value = np.concatenate([F_fine[u], motors[u]], axis=1)
            secant = np.diff(F_fine[u], axis=0) / np.diff(fine)[:, None]
            out = []
            for p in range(len(fine) - 1):
                d = np.concatenate([np.tile(secant[p], (2, 1)), motors_d[u, p : p + 2]],
                                   axis=1)
                out.append((fine[p : p + 2], value[p : p + 2], d))
            pieces.append(out)
        return pieces

    def JetForcesAtIntervalEnds(self) -> np.ndarray:
        """The planned jet forces (N-1, 2, nj) [N] at the left and right end of
        every interval (both sides of every grid point)."""
        samples, _ = self.CommandSamples()
        nj = self._dyn().jets.num_jets
        return samples[:, [0, 3], :nj]

    def PeakJetForces(self) -> np.ndarray:
        """The largest |F_j| (nj,) [N] at the interval ends (file order)."""
        return np.abs(self.JetForcesAtIntervalEnds()).max(axis=(0, 1))

    def PeakJointTorques(self) -> np.ndarray:
        """The largest |tau| (na,) [N m] on both sides of every grid point."""
        values, _ = self.IntervalForces()
        return np.abs(values[:, [0, 3], 6:]).max(axis=(0, 1))

    def Propellant(self) -> dict:
        """Total impulse [N s] and propellant [kg] of the planned jet forces
        as `FeedforwardTrajectory` plays them, per jet and in total,
        integrated exactly: on their cubics (`spacebot.system.allocation.
        PropellantOfCubics`) piece by piece.  A two-way jet counts |F|;
        propellant None without every jet's Isp."""
        from spacebot.system.allocation import IspOrNone, PropellantOfCubics

        jets = self._dyn().jets
        nj = jets.num_jets
        isp = IspOrNone(jets.isp_s)
        dt = np.diff(self.t)
        coeffs, durations = [], []
        for i, interval in enumerate(self._FeedforwardPieces()):
            for r, value, deriv in interval:
                h = r[1] - r[0]
                p0, p1 = value[0, :nj], value[1, :nj]
                m0, m1 = deriv[0, :nj] * h, deriv[1, :nj] * h
                coeffs.append([p0, m0, -3 * p0 - 2 * m0 + 3 * p1 - m1,
                               2 * p0 + m0 - 2 * p1 + m1])
                durations.append(dt[i] * h)
        return PropellantOfCubics(np.array(coeffs), np.array(durations), isp)

    def IntervalPeakUse(self) -> np.ndarray:
        """The largest demand over capability (N-1, K) of every row inside
        every interval, ends included, on the cubics of `IntervalCubics`.

        A cubic's extremes on [0, 1] are at the ends or where its derivative
        c1 + 2 c2 r + 3 c3 r^2 vanishes: those r are evaluated exactly.  The
        limits take the path speed at each r (torque-speed lines) and are
        interpolated linearly between the grid points.  A cubic through four
        equispaced samples stays within 1.6311 (its Lebesgue constant) times
        their largest magnitude, so a row with constant limits whose samples
        stay below 1/1.64 of its smaller capability cannot reach it inside
        the interval: there its use at the four samples is returned instead
        of the exact peak (< 0.61; what matters is that nothing above 1 is
        missed, and layouts with many jet rows have mostly such rows).
        """
        dyn = self._dyn()
        values, dt = self.IntervalForces()
        samples = values @ dyn.force_rows.G.T  # (n, 4, K)
        n, _, K = samples.shape
        k = np.arange(n)
        cap = np.minimum.reduce([-dyn.lower[k], dyn.upper[k], -dyn.lower[k + 1],
                                 dyn.upper[k + 1]])
        sloped = np.any(dyn.lower_slope != 0, axis=0) | np.any(dyn.upper_slope != 0,
                                                                axis=0)
        high, low = CubicRange(samples)
        exact = (high >= cap) | (-low >= cap) | sloped[None, :]
        out = np.empty((n, K))
        if not exact.all():
            fractions = self._INTERVAL_FRACTIONS
            lo = dyn.lower[k][:, None] + (dyn.lower[k + 1] - dyn.lower[k])[:, None] * (
                fractions[None, :, None])
            hi = dyn.upper[k][:, None] + (dyn.upper[k + 1] - dyn.upper[k])[:, None] * (
                fractions[None, :, None])
            out[:] = DemandOverCapability(samples, lo, hi).max(axis=1)
        i, j = np.nonzero(exact)
        if i.size:
            out[i, j] = self._exact_peak_use(CubicsThrough(samples[i, :, j][..., None])
                                             [..., 0], dt, i, j)
        return out

    def _exact_peak_use(self, c, dt, i, j) -> np.ndarray:
        """The exact largest use (M,) of the cubics c (M, 4) of rows j (M,)
        on intervals i (M,) (`IntervalPeakUse`)."""
        dyn = self._dyn()
        r, value = CubicCandidates(c)
        sdot = np.maximum(self.sdot[i, None] + (self.sddot * dt)[i, None] * r, 0.0)
        lo0, lo1 = dyn.lower[i, j][:, None], dyn.lower[i + 1, j][:, None]
        hi0, hi1 = dyn.upper[i, j][:, None], dyn.upper[i + 1, j][:, None]
        los0, los1 = dyn.lower_slope[i, j][:, None], dyn.lower_slope[i + 1, j][:, None]
        his0, his1 = dyn.upper_slope[i, j][:, None], dyn.upper_slope[i + 1, j][:, None]
        lower = lo0 + (lo1 - lo0) * r + (los0 + (los1 - los0) * r) * sdot
        upper = hi0 + (hi1 - hi0) * r + (his0 + (his1 - his0) * r) * sdot
        return DemandOverCapability(value, lower, upper).max(axis=-1)

    def FeedforwardTrajectory(self, hold_s: float = 0.0) -> PiecewisePolynomial:
        """The actuators' commands (jet forces [N] in file order, joint
        torques [N m]) as a Drake piecewise cubic with breaks at the grid
        times: the cubics of `CommandCubics` (for layouts whose allocation
        is not linear, the jets as straight lines between the allocated
        samples).  After the plan a segment of zeros of length hold_s
        follows (the arm at rest).
        """
        if self.problem is None:
            raise ConfigError("this plan has no problem attached (load it with one)")
        t = self.t
        dt = np.diff(t)
        traj = None
        for i, interval in enumerate(self._FeedforwardPieces()):
            for r, value, deriv in interval:
                piece = PiecewisePolynomial.CubicHermite(
                    t[i] + dt[i] * r, value.T, deriv.T / dt[i])
                if traj is None:
                    traj = piece
                else:
                    traj.ConcatenateInTime(piece)
        K = traj.rows()
        if hold_s > 0:
            traj.ConcatenateInTime(PiecewisePolynomial.ZeroOrderHold(
                [t[-1], t[-1] + hold_s], np.zeros((K, 2))
            ))
        return traj

    def Save(self, filename: "str | os.PathLike") -> None:
        """Writes the plan's arrays to a .npz file (atomically)."""
        buffer = io.BytesIO()
        np.savez(
            buffer, s=self.s, sdot=self.sdot, sddot=self.sddot, t=self.t,
            method=self.method, status=self.status,
            limit_names=np.array(self.limit_names),
            model_signature=(
                "" if self.problem is None else self.problem.dynamics.model_signature
            ),
            # The limits it was made for (`Rows.LimitsText`).
            limits="" if self.problem is None else self.problem.dynamics.LimitsText(),
            # The path as the arm's joint angles at the grid (N, na) [rad], so
            # that a loaded plan can be compared with another task's path.
            q=self.PathJointAngles(),
        )
        atomic_write_bytes(filename, buffer.getvalue())

    @classmethod
    def Load(cls, filename: "str | os.PathLike",
             problem: Optional[PathProblem] = None) -> "Plan":
        """Reads a plan written by `Save`; attach the problem to evaluate it."""
        if not os.path.isfile(filename):
            raise ConfigError(f"{filename}: no such file")
        if not zipfile.is_zipfile(filename):
            raise ConfigError(
                f"{filename}: not a spacebot plan (not an .npz archive: another kind "
                "of file, or cut short)"
            )
        try:
            with np.load(os.fspath(filename)) as data:
                plan = cls(
                    s=data["s"], sdot=data["sdot"], sddot=data["sddot"], t=data["t"],
                    method=str(data["method"]), status=str(data["status"]),
                    problem=None, limit_names=[str(n) for n in data["limit_names"]],
                )
                signature = str(data["model_signature"]) if (
                    "model_signature" in data.files) else ""
                if "q" in data.files and data["q"].size:
                    plan.path_q = np.array(data["q"])
                planned_for = str(data["limits"]) if "limits" in data.files else ""
        except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile) as e:
            raise ConfigError(f"{filename}: not a spacebot plan ({e})") from None
        _check_consistent(filename, plan)
        if problem is not None:
            ours = problem.dynamics.model_signature.split("|", 1)[-1]
            if signature and signature.split("|", 1)[-1] != ours:
                raise ConfigError(
                    f"{filename}: the plan was made for another model "
                    f"({signature.split('|', 1)[0]}) than the problem's "
                    f"({problem.dynamics.system_file})"
                )
            if len(problem.s) != len(plan.s) or not np.allclose(problem.s, plan.s):
                raise ConfigError(
                    f"{filename}: the plan's grid does not match the problem's"
                )
            ours = problem.dynamics.LimitsText()
            if planned_for and planned_for != ours:
                # Checking a plan against other limits is what `check` is for:
                # attached, and said.
                plan.status += f" (planned for other limits: {planned_for}; now {ours})"
                _logger.info("%s: planned for other limits than the problem's", filename)
            plan.problem = problem
        return plan

    def SaveFeedforwardCsv(self, filename: "str | os.PathLike") -> None:
        """Writes t, S, S', S'', q, the jet forces and joint torques at the grid
        points as CSV (atomically): each point's values with the S'' of the
        interval that starts there (the last: of the one that ends there)."""
        dyn = self._dyn()
        c, _ = self.CommandCubics()
        commands = np.vstack([c[:, 0], c[-1:].sum(axis=1)])
        motors = [n for n, g in zip(dyn.limit_names, dyn.row_groups) if g == MOTOR]
        names = ["t_s", "S", "Sdot", "Sddot"]
        names += [f"q_{n}_rad" for n in motors]
        names += [f"F_{n}_N" for n in dyn.jets.names]
        names += [f"tau_{n}_Nm" for n in motors]
        columns = [self.t, self.s, self.sdot, self.sddot_at_grid, dyn.kinematics.q,
                   commands]
        wheels = self.problem.robot.wheels if dyn.mode == "wheels" else None
        if wheels is not None:
            # The wheels' torques hold the attitude: their feedforward too.
            values, _ = self.IntervalForces()
            moments = np.vstack([values[:, 0, :3], values[-1:, -1, :3]])
            columns.append(wheels.TorquesFromMoment(moments))
            names += [f"tau_{n}_Nm" for n in wheels.names]
        atomic_write_csv(filename, names, np.column_stack(columns))

    def Summary(self) -> dict:
        """The plan's key numbers, as plain Python (for JSON)."""
        propellant = self.Propellant()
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
            **propellant,
            **ModeSummary(self),
        }


# Straight pieces an interval where the allocation changes state inside it.
_SUBSAMPLES = 12

# The Lebesgue constant of cubic interpolation at four equispaced nodes on
# [0, 1] (1.6311), rounded up.
_LEBESGUE_4 = 1.64


def CubicExtremes(c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The largest and smallest values (M,) over r in [0, 1] of the cubics of
    coefficients c (M, 4) (r^0..r^3): at the ends or where the derivative
    c1 + 2 c2 r + 3 c3 r^2 vanishes, exactly."""
    _, value = CubicCandidates(c)
    return value.max(axis=1), value.min(axis=1)


def CubicCandidates(c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The points r (M, 5) in [0, 1] where the cubics of coefficients c
    (M, 4) (r^0..r^3) may take their extremes -- the ends and the roots of
    c1 + 2 c2 r + 3 c3 r^2 inside (others repeat r = 0) -- and the cubics'
    values there (M, 5)."""
    A, B, C = 3.0 * c[:, 3], 2.0 * c[:, 2], c[:, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        disc = np.sqrt(np.where(B * B - 4 * A * C >= 0, B * B - 4 * A * C, np.nan))
        q = -0.5 * (B + np.where(B >= 0, disc, -disc))
        roots = np.stack([q / A, C / q, -C / B], axis=-1)  # (M, 3)
    roots = np.where(np.isfinite(roots) & (roots > 0) & (roots < 1), roots, 0.0)
    r = np.concatenate([np.zeros((len(c), 1)), np.ones((len(c), 1)), roots], axis=-1)
    return r, c[:, :1] + c[:, 1:2] * r + c[:, 2:3] * r**2 + c[:, 3:4] * r**3


def CubicRange(samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bounds (high, low) (n, K) of the cubics through samples (n, 4, K) at
    r = 0, 1/3, 2/3, 1 over [0, 1].  The cubic minus the chord through its
    end samples interpolates the residuals (0, d1, d2, 0), so it stays within
    the Lebesgue constant times max |d|: high = max(v0, v3) + 1.64 max |d|,
    low = min(v0, v3) - 1.64 max |d|; tight when the samples lie nearly on a
    line, as they do on a fine grid."""
    v0, v1, v2, v3 = samples[:, 0], samples[:, 1], samples[:, 2], samples[:, 3]
    d = np.maximum(np.abs(v1 - (2.0 * v0 + v3) / 3.0), np.abs(v2 - (v0 + 2.0 * v3) / 3.0))
    bulge = _LEBESGUE_4 * d
    return np.maximum(v0, v3) + bulge, np.minimum(v0, v3) - bulge


def CubicsThrough(values: np.ndarray) -> np.ndarray:
    """Coefficients (n, 4, K) of r^0..r^3 of the cubics through values
    (n, 4, K) at `Plan._INTERVAL_FRACTIONS`."""
    vander = np.vander(Plan._INTERVAL_FRACTIONS, 4, increasing=True)
    return np.linalg.solve(vander, values)


def _check_consistent(filename, plan: Plan) -> None:
    """t and S'' of a loaded plan must follow from its S' (an edited file whose
    arrays disagree would be checked or simulated as something it is not)."""
    n = len(plan.s)
    shapes = (plan.sdot.shape == (n,) and plan.t.shape == (n,)
              and plan.sddot.shape == (n - 1,))
    if n < 2 or not shapes:
        raise ConfigError(f"{filename}: not a spacebot plan (arrays of mismatched sizes)")
    if not all(np.all(np.isfinite(a)) for a in (plan.s, plan.sdot, plan.sddot, plan.t)):
        raise ConfigError(f"{filename}: the plan holds values that are not finite")
    t = plan.t[0] + times_from_speeds(plan.s, plan.sdot)
    sddot = np.diff(plan.sdot**2) / (2.0 * np.diff(plan.s))
    scale = max(1.0, float(np.max(np.abs(plan.sddot))))
    for name, ours, theirs, tol in (("t", t, plan.t, 1e-9 * max(1.0, plan.t[-1])),
                                    ("S''", sddot, plan.sddot, 1e-7 * scale)):
        bad = np.flatnonzero(np.abs(ours - theirs) > tol)
        if bad.size:
            k = int(bad[0])
            raise ConfigError(
                f"{filename}: the plan's {name} does not follow from its S' (at grid "
                f"point {k}, S = {plan.s[k]:.6g}: {theirs[k]:.6g} against "
                f"{ours[k]:.6g}); was the file edited? Scale a plan's time with "
                "Plan.WithTimeScale"
            )


def _refine(t: np.ndarray, n: int) -> np.ndarray:
    if n <= 1:
        return t
    fractions = np.arange(n) / n
    fine = (t[:-1, None] + np.diff(t)[:, None] * fractions[None, :]).ravel()
    return np.concatenate([fine, t[-1:]])


def _polynomial_from_coefficients(breaks, coeffs) -> PiecewisePolynomial:
    from pydrake.polynomial import Polynomial

    polys = [np.array([[Polynomial(list(c[0]))]]) for c in coeffs]
    return PiecewisePolynomial(polys, list(breaks))
