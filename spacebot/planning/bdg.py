"""The paper's method: Bobrow-Dubowsky-Gibson switching points in the phase plane.

Integrate maximum S'' forward from the start and minimum S'' backward from the
end; between where they meet the Limit Curve, find the switching points on the
curve and integrate backward (minimum S'') and forward (maximum S'') from each.
The optimal profile is the lowest of all these curves (as in Pham's TOPP).

The integration is exact for the discrete model every spacebot planner shares
(see `spacebot.planning.plan`): with x = S'^2 and S'' constant on each
interval, x_{k+1} = x_k + 2 ds_k S''_k and the limits hold at both ends of
each interval, which are linear constraints in (S'_k, S''_k)
(`spacebot.dynamics.path_dynamics.IntervalConstraints`).  The Limit Curve used here is the
one of those interval constraints; it lies on or below eq. (10)'s.

* Forward, maximum S'':  x_{k+1} = x_k + 2 ds_k S''_max(k, S'_k)  (explicit).
* Backward, minimum S'': x_k solves x_k + 2 ds_k S''_min(k, S'_k) = x_{k+1}.
  S''_min is the maximum of the lower bounds L_i(y), each a quadratic in y = S'
  with a non-negative linear term, so y^2 + 2 ds S''_min(y) is the maximum of
  increasing functions and its inverse is the minimum of their inverses: one
  quadratic root per limit.

Any curve integrated this way from a point of the Limit Curve bounds every
feasible profile from above (the step maps are monotone), so taking the lowest
of them never cuts the optimum; the switching points make sure that curves
cover the whole path.  Discrete switching points are where
h_k = x_m[k] + 2 ds_k S''*_k - x_m[k+1] (the Limit Curve's own step against the
step a trajectory on it would take) changes sign from + to -: tangent points,
discontinuities of the curve and singular points (the binding m*_i crossing
zero, where S''* jumps) all show up this way.  Grid points that no curve covers
are seeded as extra switching points until every point is covered.

No library implements this algorithm for user-supplied T* bounds with
velocity-dependent limits on a shared grid (toppra uses reachability analysis
instead), so it is written here.
"""

from __future__ import annotations

import logging
import math
import time
from typing import Optional

import numpy as np

from spacebot.dynamics.path_dynamics import IntervalConstraints
from spacebot.core.errors import InfeasibleError, PlannerError
from spacebot.planning.active_rows import PlanOnCompactRows, SolveOnActiveRows
from spacebot.planning.intervals import HoldInsideIntervals
from spacebot.planning.limit_curve import (
    AccelerationBounds,
    CalcBoundCoefficients,
    CalcLimitCurve,
    CheckAdmissible,
)
from spacebot.planning.plan import Plan, PlanDiagnostics
from spacebot.planning.problem import PathProblem

_logger = logging.getLogger(__name__)

# Relative slack for "on or below the Limit Curve" in the floating-point steps.
_CURVE_SLACK = 1e-9
# Relative margin above the lowest curve past which a new curve stops
# (`_Integrator.Ceiling`): far above the steps' rounding.
_CEILING_SLACK = 1e-9
# Relative excess of a limit above which a finished plan is refused.
_LIMIT_SLACK = 1e-7


class _Integrator:
    def __init__(self, problem: PathProblem):
        dyn = problem.dynamics
        self.s = dyn.s
        self.ds = np.diff(dyn.s)
        # Both ends of every interval, as constraints in (S'_k, S''_k).
        intervals = IntervalConstraints(dyn)
        self.coeffs = CalcBoundCoefficients(intervals)
        # The actuators' curve alone: first-order bounds are swept in after
        # the switching points (`PlanBdg`).
        self.curve = CalcLimitCurve(intervals, self.coeffs, speed_bounds=False)
        self.ym = self.curve.sdot
        self.N = len(dyn.s)
        self.K = dyn.m.shape[1]
        self.velocity_dependent = dyn.velocity_dependent
        self.dyn = dyn
        # Right-end rows: their speed term belongs to S'_{k+1}, not S'_k.
        right_end = np.zeros(2 * self.K, dtype=bool)
        right_end[self.K:] = True
        self.right_end = right_end
        self.lower_ok = np.isfinite(self.coeffs.lower[..., 0])
        self.two_ds = 2.0 * self.ds
        if not self.velocity_dependent:
            self._prepare_affine()

    def _prepare_affine(self):
        """Without speed terms every bound is affine in x = S'^2, so one step
        of either integration is a minimum of affine maps of x (arrays (N-1, R),
        R = 2K rows; singular rows give +inf and never bind):

            forward:   x_{k+1} = min_j (x_k (1 + 2 ds c2_j) + 2 ds up0_j)
            backward:  x_k = min_i (x_{k+1} - 2 ds lo0_i) / (1 + 2 ds c2_i)

        the second valid where every slope 1 + 2 ds c2_i is positive (then
        y^2 + 2 ds S''_min(y) increases in y); elsewhere the general step runs.
        """
        up, lo = self.coeffs.upper[:-1], self.coeffs.lower[:-1]
        two_ds = self.two_ds[:, None]
        self.up0 = np.ascontiguousarray(up[..., 0])
        self.up2 = np.ascontiguousarray(up[..., 2])
        finite = np.isfinite(lo[..., 0])
        self.bw_slope = 1.0 + two_ds * np.where(finite, lo[..., 2], 0.0)
        self.bw_affine = np.all(self.bw_slope > 0, axis=1)
        self.bw_offset = np.where(finite, two_ds * lo[..., 0], -np.inf)
        # For `Ceiling`: where the forward step map x -> min_j (slope_j x +
        # offset_j) increases on [0, X_k], X_k = S'_m(k)^2 (the curves stay
        # below the Limit Curve): the map is concave, so iff the slope of the
        # rows least at X_k (the largest of tied ones) is positive; and its
        # value there, the step from the Limit Curve.
        ym = self.ym[:-1]
        X = np.where(np.isfinite(ym), ym * ym, np.inf)[:, None]
        finite_up = np.isfinite(self.up0)
        slope = np.where(finite_up, 1.0 + two_ds * np.where(finite_up, self.up2, 0.0),
                         np.inf)
        with np.errstate(invalid="ignore", over="ignore"):
            at_top = np.where(finite_up, slope * X + two_ds * self.up0, np.inf)
        self.fw_top = np.min(at_top, axis=1)
        tied = at_top <= self.fw_top[:, None] + 1e-12 * np.abs(self.fw_top[:, None])
        # ... and S'' = 0 allowed at rest (every row's limits hold 0: jets,
        # motors and wheels without gravity), so the map is >= 0 on [0, X_k]
        # and a max-S'' curve never ends for want of a step.
        at_rest = np.min(np.where(finite_up, self.up0, np.inf), axis=1) >= 0
        self.fw_rising = (np.max(np.where(tied, slope, -np.inf), axis=1) > 0) & at_rest
        # The backward step inverts x -> max_i (bw_slope_i x + bw_offset_i),
        # convex: that rises on [0, X_k] iff the slope of the rows greatest at
        # x = 0 (the largest of tied ones) is positive (or there is no lower
        # bound).
        top0 = np.max(self.bw_offset, axis=1, keepdims=True)
        tied0 = self.bw_offset >= top0 - 1e-12 * np.abs(top0)
        self.bw_rising = ((np.max(np.where(tied0 & finite, self.bw_slope, -np.inf),
                                  axis=1) > 0)
                          & (top0[:, 0] <= 0)) | ~finite.any(axis=1)
        # y^2 + 2 ds S''_min(y) at the Limit Curve, y = ym_k (-inf: unbounded).
        x_m = np.where(np.isfinite(ym), ym * ym, 0.0)
        lo0 = np.where(finite, lo[..., 0], -np.inf)
        lo2 = np.where(finite, lo[..., 2], 0.0)
        with np.errstate(invalid="ignore"):
            self.g_top = x_m + self.two_ds * np.max(lo0 + lo2 * x_m[:, None], axis=1)
        self.g_top[~np.isfinite(ym)] = -np.inf

    def astar(self):
        """S'' on the Limit Curve at every grid point (N,)."""
        ym = np.where(np.isfinite(self.ym), self.ym, 0.0)
        amin, amax = AccelerationBounds(self.coeffs, np.arange(self.N), ym)
        return np.where(np.isfinite(amax), amax, amin)

    def Ceiling(self, lowest) -> tuple[Optional[np.ndarray], Optional[np.ndarray]]:
        """Where a new forward and a new backward curve may stop: (N,) each,
        just above lowest (N,), the lowest of the curves so far (nan where
        none is defined), where that is safe, else inf; (None, None) with
        speed terms.

        The planned profile is the lowest of the curves, E.  Let a new
        max-S'' curve F be above E at point k: F_k >= E_k = C_k for a curve
        C.  The fastest step from C_k reaches C_{k+1} or beyond (C is a
        max-S'' curve there, or a min-S'' one, whose next point is reachable),
        and the step map is concave in x, so from F_k in [C_k, X_k] it reaches
        at least the smaller of C_{k+1} and the step from the Limit Curve X_k:
        F_{k+1} >= E_{k+1} wherever the map rises on [0, X_k] or that step
        lands on or above E_{k+1} (where E_{k+1} is not defined, C ended at
        k on the Limit Curve -- with S'' = 0 allowed at rest, checked, no
        curve ends for want of a step -- and F ends there too if that step
        passes it).  Where that holds at every interval from k to the end, F
        never lowers the profile past k and may stop.  Backward, a min-S''
        curve above E stays above it (or ends where E's curve ends) wherever
        every step map before it rises and allows S'' <= 0 at rest.  The
        stops leave every plan the same
        to the last bit (the shipped tasks; the 225 random tasks of seeds
        0-259 of tests/test_campaign.py that plan, at N = 1000); points
        integrated 2024 -> 1203 on the reference task (switching points
        14.1 -> 10.2 ms), 5141 -> 2845 on the 16-jet layout, where the
        forward map falls near the Limit Curve on 12 intervals.
        """
        if self.velocity_dependent:
            return None, None
        defined = ~np.isnan(lowest)
        ceiling = np.where(defined, lowest * (1 + _CEILING_SLACK), np.inf)
        # Where E_{k+1} is not defined, C ended at k + 1 on the Limit Curve:
        # so does F if the step from the Limit Curve passes it there.
        top = self.ym[1:] * (1 + _CURVE_SLACK)
        x_next = np.where(defined[1:], np.minimum(lowest[1:], top), top) ** 2
        with np.errstate(invalid="ignore"):
            keeps = self.fw_rising | (self.fw_top > x_next * (1 + 2 * _CEILING_SLACK))
        # Forward from k: every interval k, ..., N - 2 keeps the order.
        forward_ok = np.append(np.flip(np.cumprod(np.flip(keeps))).astype(bool), True)
        # Backward from k: every interval 0, ..., k - 1 keeps it.
        backward_ok = np.concatenate([[True], np.cumprod(self.bw_rising).astype(bool)])
        return (np.where(forward_ok, ceiling, np.inf),
                np.where(backward_ok, ceiling, np.inf))

    def forward(self, k0, y0, stop_below_curve=True, ceiling=None):
        """Max-S'' curve from (k0, y0): y (N,) with nan outside its domain.

        ceiling: the curve stops at the first point above it (kept), if
        given (`Ceiling`)."""
        if not self.velocity_dependent:
            return self._forward_affine(k0, y0, stop_below_curve, ceiling)
        y = np.full(self.N, np.nan)
        y[k0] = y0
        for k in range(k0, self.N - 1):
            a = self.amax_exact(k, y[k])
            x_next = y[k] ** 2 + 2.0 * self.ds[k] * a
            if not np.isfinite(x_next) or x_next < 0:
                break  # stops: cannot move on (or no upper bound)
            y_next = math.sqrt(x_next)
            if stop_below_curve and y_next > self.ym[k + 1] * (1 + _CURVE_SLACK):
                break  # hits the Limit Curve
            y[k + 1] = min(y_next, self.ym[k + 1])
        return y

    def amax_exact(self, k, y):
        """S''_max on interval k from S'_k = y, with the right-end limits'
        speed term at S'_{k+1} = u = sqrt(y^2 + 2 ds a) solved exactly.

        A right-end row reads a <= C + c1 u with C = c0 + c2 y^2 and c1 <= 0
        (capability falls with speed): its left side rises and its right side
        falls with a, so the row allows a up to the crossing, where
        u^2 - 2 ds c1 u - (y^2 + 2 ds C) = 0, the positive root
        u = ds c1 + sqrt((ds c1)^2 + y^2 + 2 ds C); no a at all when
        y^2 + 2 ds C < 0 (even stopping, u = 0, breaks it).
        """
        up = self.coeffs.upper[k]
        K, ds, yy = self.K, self.ds[k], y * y
        with np.errstate(invalid="ignore", over="ignore"):
            left = up[:K, 0] + up[:K, 1] * y + up[:K, 2] * yy
            C = up[K:, 0] + up[K:, 2] * yy
            c1 = up[K:, 1]
            reach = yy + 2.0 * ds * C
            u = ds * c1 + np.sqrt(np.maximum((ds * c1) ** 2 + reach, 0.0))
            right = np.where(reach >= 0, (u * u - yy) / (2.0 * ds), -np.inf)
            right = np.where(np.isnan(right), np.where(np.isnan(C), np.inf, C), right)
        return float(min(np.min(left), np.min(right)))

    def forward_step(self, k, y):
        """S'_{k+1} of the max-S'' step from S'_k = y (inf: no upper bound;
        nan: the step cannot reach k + 1)."""
        if self.velocity_dependent:
            a = self.amax_exact(k, y)
        else:
            with np.errstate(invalid="ignore"):
                a = float((self.up0[k] + self.up2[k] * (y * y)).min())
        x_next = y * y + 2.0 * self.ds[k] * a
        if x_next == math.inf:
            return math.inf
        return math.sqrt(x_next) if x_next >= 0 else math.nan

    def backward_step(self, k, y_next):
        """The largest S'_k from which a feasible step reaches S'_{k+1} =
        y_next, capped at the Limit Curve (-1: none)."""
        if not self.velocity_dependent and self.bw_affine[k]:
            step = self._backward_step_affine(k, y_next)
        else:
            step = self._backward_step(k, y_next)
        if step is None:  # every S'_k up to the Limit Curve reaches y_next
            return self.ym[k]
        return step

    def Sweep(self, upper, start, end, max_rounds: int = 50):
        """`_sweep`, repeated with the upper bound lowered where a step still
        breaks a limit: with torque-speed lines the Limit Curve takes the
        right-end limits' speed term at S'_k, not S'_{k+1}, so it can lie a
        hair (O(ds)) above the speeds that allow any step."""
        upper = np.minimum(np.asarray(upper, dtype=float), self.ym)
        for _ in range(max_rounds):
            y, stalled = self._sweep(upper, start, end)
            bad = self.BrokenSteps(y)
            if bad.size == 0 and not stalled:
                return y
            for k in bad:
                upper[k] = self._highest_feasible_speed(k, y[k])
        raise PlannerError(
            f"the switching-point sweeps did not settle in {max_rounds} rounds (steps "
            f"at S = {', '.join(f'{self.s[k]:.6g}' for k in bad[:3])} still break a "
            "limit); try another number of grid points"
        )

    def _broken(self, k, y, y_next, rtol: float = 1e-12) -> np.ndarray:
        """For intervals k (M,) stepping from S'_k = y (M,) to y_next (M,):
        whether the step breaks a limit at either end by more than rtol of the
        limit (M,)."""
        dyn = self.dyn
        x, x_next = y * y, y_next * y_next
        a = (x_next - x) / self.two_ds[k]
        # S'' = (x_{k+1} - x_k) / (2 ds) carries a rounding error of about
        # eps x / ds: fine grids must not count it as a broken limit.
        a_noise = 8.0 * np.finfo(float).eps * np.maximum(x, x_next) / self.two_ds[k]
        bad = np.zeros(len(k), dtype=bool)
        for j, speed in ((k, y), (k + 1, y_next)):
            T = dyn.Tstar(speed, a, j)
            lo, hi = dyn.Limits(speed, j)
            scale = rtol * np.maximum(np.abs(hi), np.abs(lo)) + np.abs(
                dyn.m[j]) * a_noise[:, None]
            with np.errstate(invalid="ignore"):
                bad |= np.any((T > hi + scale) | (T < lo - scale), axis=1)
        return bad

    def _highest_feasible_speed(self, k, y_high):
        """The largest S'_k <= y_high whose max-S'' step keeps every limit at
        both ends.  With torque-speed lines the Limit Curve can sit O(ds)
        above it."""
        def ok(y):
            y_next = self.forward_step(k, y)
            return bool(y_next >= 0) and (y_next == math.inf or not self._broken(
                np.array([k]), np.array([y]), np.array([y_next]))[0])

        return self._largest_speed(k, y_high, ok, "keeps every limit")

    def _highest_moving_speed(self, k, y_high):
        """The largest S'_k <= y_high from which the max-S'' step still reaches
        k + 1 (where the step map falls as S' rises, a lower speed gets
        further)."""
        return self._largest_speed(k, y_high, lambda y: self.forward_step(k, y) >= 0,
                                   "reaches it")

    def _largest_speed(self, k, y_high, ok, what):
        """The largest S'_k in [0, y_high] where ok holds, by bisection (ok
        holds below it); InfeasibleError if not even at rest."""
        if not ok(0.0):
            raise InfeasibleError(
                f"the path cannot be traversed: no step from S = {self.s[k]:.6g} "
                f"to {self.s[k + 1]:.6g} {what}"
            )
        lo, hi = 0.0, y_high
        while hi - lo > 1e-13 * max(1.0, y_high):
            mid = 0.5 * (lo + hi)
            if ok(mid):
                lo = mid
            else:
                hi = mid
        return lo

    def NonMonotoneTouches(self, y, rtol: float = 1e-9):
        """The first S where y rides the Limit Curve, the binding forward step
        map x -> x + 2 ds S''_max(x) decreases (1 + 2 ds c2 < 0 for the binding
        bound) and a lower S'_k (sampled) does reach beyond y[k+1]: a gain the
        switching-point curves cannot see.  None if nowhere."""
        up = self.coeffs.upper[:-1]
        yk = y[:-1]
        on = np.isfinite(self.ym[:-1]) & (yk >= self.ym[:-1] * (1 - rtol)) & (yk > 0)
        if not on.any():
            return None
        k = np.flatnonzero(on)
        with np.errstate(invalid="ignore"):
            bounds = up[k, :, 0] + up[k, :, 1] * yk[k, None] + up[k, :, 2] * (
                yk[k, None] ** 2)
        j = np.argmin(np.where(np.isnan(bounds), np.inf, bounds), axis=1)
        slope = 1.0 + self.two_ds[k] * up[k, j, 2]
        for i in k[slope < 0]:
            # Only where a lower S'_k would in fact get past the profile's S'_{k+1}.
            reach = max(self.forward_step(i, v) for v in np.linspace(0.0, y[i], 33)[:-1])
            if reach > y[i + 1] * (1 + 1e-9):
                return float(self.s[i])
        return None

    def BrokenSteps(self, y, rtol: float = 1e-12) -> np.ndarray:
        """Intervals k whose step from S'_k = y[k] to y[k+1] breaks a limit at
        either end by more than rtol of the limit."""
        return np.flatnonzero(self._broken(np.arange(self.N - 1), y[:-1], y[1:], rtol))

    def _sweep(self, upper, start, end):
        """The fastest profile under `upper` (N,), an upper bound on S': a
        backward sweep keeps every point able to slow down to the next, a
        forward sweep every point reachable from the one before (as TOPP-RA's
        controllable and reachable sets, for this model's monotone steps).

        Raises InfeasibleError when no profile under `upper` joins the start
        speed to the end speed.  Returns (y, stalled): stalled is True when the
        forward sweep had to lower a speed (and upper with it).
        """
        N = self.N
        y = np.minimum(np.asarray(upper, dtype=float), self.ym)
        y[-1] = end
        for k in range(N - 2, -1, -1):
            bound = self.backward_step(k, y[k + 1])
            if bound < 0:
                raise InfeasibleError(
                    f"the path cannot be traversed: no speed at S = {self.s[k]:.6g} "
                    f"can be brought to {y[k + 1]:.6g} m/s at S = {self.s[k + 1]:.6g}"
                )
            y[k] = min(y[k], bound)
        if start > y[0] * (1 + _CURVE_SLACK) + 1e-12:
            raise InfeasibleError(
                f"the start speed {start:.6g} m/s cannot be slowed down in time: at "
                f"most {y[0]:.6g} m/s can reach the end state"
            )
        y[0] = start
        stalled = False
        for k in range(N - 1):
            reach = self.forward_step(k, y[k])
            if not reach >= 0:
                # Too fast to go on (a falling step map): slower here, and the
                # next round's backward sweep makes the steps before fit.
                if k == 0:
                    raise InfeasibleError(
                        f"the start speed {start:.6g} m/s is too fast to move on at "
                        f"S = {self.s[0]:.6g}"
                    )
                y[k] = upper[k] = self._highest_moving_speed(k, y[k])
                reach = self.forward_step(k, y[k])
                stalled = True
            y[k + 1] = min(y[k + 1], reach)
        if end > y[-1] * (1 + _CURVE_SLACK) + 1e-12:
            raise InfeasibleError(
                f"the end speed {end:.6g} m/s cannot be reached: at most "
                f"{y[-1]:.6g} m/s at the end"
            )
        y[-1] = end
        return y, stalled

    def _forward_affine(self, k0, y0, stop_below_curve, ceiling=None):
        y = np.full(self.N, np.nan)
        y[k0] = y0
        up0, up2, ds, ym = self.up0, self.up2, self.ds, self.ym
        isfinite, sqrt = math.isfinite, math.sqrt
        top = ym * (1 + _CURVE_SLACK)
        y_k = float(y0)
        k, runs = k0, _Runs()
        with np.errstate(invalid="ignore"):
            while k < self.N - 1:
                if ceiling is not None and y_k > ceiling[k]:
                    break  # above another curve from here on
                if runs.ready():
                    n = self._forward_run(k, y_k, stop_below_curve, y, runs.size)
                    runs.record(n)
                    if n:
                        if ceiling is not None:
                            over = y[k + 1:k + 1 + n] > ceiling[k + 1:k + 1 + n]
                            if over.any():
                                y[k + 2 + int(np.argmax(over)):k + 1 + n] = np.nan
                                break
                        k += n
                        y_k = float(y[k])
                        continue
                x = y_k * y_k
                a = float((up0[k] + up2[k] * x).min())
                x_next = x + 2.0 * ds[k] * a
                if not isfinite(x_next) or x_next < 0:
                    break  # stops: cannot move on (or no upper bound)
                y_next = sqrt(x_next)
                if stop_below_curve and y_next > top[k + 1]:
                    break  # hits the Limit Curve
                y_k = min(y_next, ym[k + 1])
                y[k + 1] = y_k
                k += 1
        return y

    def _forward_run(self, k, y_k, stop_below_curve, y, size) -> int:
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            return self._forward_run_unguarded(k, y_k, stop_below_curve, y, size)

    def _forward_run_unguarded(self, k, y_k, stop_below_curve, y, size) -> int:
        """Up to `size` max-S'' steps from (k, y_k) at once, written into
        y[k + 1:]; returns how many (0: the next step is the scalar loop's).

        On a run of intervals where one row bounds S'' at every step (the
        binding row changes a handful of times along a whole curve, measured
        on the shipped tasks), each step is the affine map
        x_{i+1} = (1 + 2 ds c2) x_i + 2 ds c0 of that row, so the run is a
        linear recurrence, solved at once (`_LinearRecurrence`).  The rows are
        guessed at x_k; where another row turns out least at the recurrence's
        x first, they are guessed again from there at that x (`_Reguess`, up
        to `_ROW_ROUNDS` times); the run is cut where a row is still wrong,
        and where a step would stop, meet or be capped by the Limit Curve:
        those steps the scalar loop takes.  The x differ from
        step-by-step ones by rounding only (a few ulps over a run).
        """
        stop = min(k + size, self.N - 1)
        ks = np.arange(k, stop)
        x0 = y_k * y_k
        up0, up2 = self.up0[ks], self.up2[ks]
        rows = np.argmin(up0 + up2 * x0, axis=1)
        two_ds = self.two_ds[ks]
        pick = np.arange(ks.size)
        ym_next = self.ym[ks + 1]
        eps4 = 4 * np.finfo(float).eps
        for round_ in range(_ROW_ROUNDS):
            a = 1.0 + two_ds * up2[pick, rows]
            c = two_ds * up0[pick, rows]
            x_next = _LinearRecurrence(a, c, x0)
            x_at = np.concatenate([[x0], x_next[:-1]])
            vals = up0 + up2 * x_at[:, None]
            least_rows = np.argmin(vals, axis=1)
            least = vals[pick, least_rows]
            wrong_row = vals[pick, rows] > least + eps4 * np.abs(least)
            y_next = np.sqrt(np.maximum(x_next, 0.0))
            bad = (_Inexact(a, c, x_at, x_next) | ~np.isfinite(x_next) | (x_next < 0)
                   | (y_next > ym_next))
            if stop_below_curve:
                bad |= y_next > ym_next * (1 + _CURVE_SLACK)
            if _Reguess(rows, least_rows, wrong_row, bad, round_):
                continue
            bad |= wrong_row
            break
        n = int(np.argmax(bad)) if bad.any() else ks.size
        y[k + 1:k + 1 + n] = y_next[:n]
        return n

    def backward(self, k0, y0, ceiling=None):
        """Min-S'' curve ending at (k0, y0), integrated towards the start.

        Returns (y, reached_zero): reached_zero is True when the curve would
        need S' < 0 (the motion cannot be brought to this state).  ceiling:
        as for `forward`, towards the start.
        """
        y = np.full(self.N, np.nan)
        y[k0] = y0
        affine = not self.velocity_dependent
        k, runs = k0 - 1, _Runs()
        while k >= 0:
            if ceiling is not None and y[k + 1] > ceiling[k + 1]:
                break  # above another curve from here back
            if affine and runs.ready():
                n = self._backward_run(k, float(y[k + 1]), y, runs.size)
                runs.record(n)
                if n:
                    if ceiling is not None:
                        # y[k], y[k - 1], ..., y[k - n + 1], nearest first.
                        over = (y[k - n + 1:k + 1] > ceiling[k - n + 1:k + 1])[::-1]
                        if over.any():
                            y[k - n + 1:k - int(np.argmax(over))] = np.nan
                            break
                    k -= n
                    continue
            if affine and self.bw_affine[k]:
                step = self._backward_step_affine(k, y[k + 1])
            else:
                step = self._backward_step(k, y[k + 1])
            if step is None:
                break
            if step < 0:
                return y, True
            y[k] = step
            k -= 1
        return y, False

    def _backward_run(self, k, y_next, y, size) -> int:
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            return self._backward_run_unguarded(k, y_next, y, size)

    def _backward_run_unguarded(self, k, y_next, y, size) -> int:
        """Up to `size` min-S'' steps back from S'_{k+1} = y_next at once,
        written into y[k], y[k - 1], ...; returns how many (0: the next step
        is the scalar one's).  As `_forward_run`: one guessed row a step,
        x_k = (x_{k+1} - offset) / slope, a linear recurrence; cut where
        another row is least, where a step is not affine, leaves the domain,
        needs S' < 0 or meets the Limit Curve (`_backward_step_affine`)."""
        lo = max(k - size + 1, 0)
        ks = np.arange(k, lo - 1, -1)
        x_top = y_next * y_next
        off, slope = self.bw_offset[ks], self.bw_slope[ks]
        rows = np.argmin((x_top - off) / slope, axis=1)
        pick = np.arange(ks.size)
        ym = self.ym[ks]
        finite_ym = np.isfinite(ym)
        eps4 = 4 * np.finfo(float).eps
        for round_ in range(_ROW_ROUNDS):
            a = 1.0 / slope[pick, rows]
            c = -off[pick, rows] * a
            x = _LinearRecurrence(a, c, x_top)
            x_above = np.concatenate([[x_top], x[:-1]])
            vals = (x_above[:, None] - off) / slope
            least_rows = np.argmin(vals, axis=1)
            least = vals[pick, least_rows]
            wrong_row = vals[pick, rows] > least + eps4 * np.abs(least)
            root = np.sqrt(np.maximum(x, 0.0))
            bad = (~self.bw_affine[ks] | _Inexact(a, c, x_above, x)
                   | ((self.g_top[ks] <= x_above * (1 + _CURVE_SLACK)) & finite_ym)
                   | ~np.isfinite(x) | (x < 0) | (finite_ym & (root >= ym)))
            if _Reguess(rows, least_rows, wrong_row, bad, round_):
                continue
            bad |= wrong_row
            break
        n = int(np.argmax(bad)) if bad.any() else ks.size
        y[ks[:n]] = root[:n]
        return n

    def _backward_step_affine(self, k, y_next):
        """The affine form of `_backward_step` (see `_prepare_affine`)."""
        x_next = y_next * y_next
        ym = self.ym[k]
        if self.g_top[k] <= x_next * (1 + _CURVE_SLACK) and math.isfinite(ym):
            return None  # the curve passes above the Limit Curve here
        x = float(((x_next - self.bw_offset[k]) / self.bw_slope[k]).min())
        if x == math.inf:
            return None  # no lower bound on this interval
        if x < 0:
            return -1.0
        root = math.sqrt(x)
        if math.isfinite(ym):
            if root > ym * (1 + _CURVE_SLACK):
                return -1.0
            root = min(root, ym)
        return root

    def _backward_step(self, k, y_next):
        """S'_k of the min-S'' step that ends at S'_{k+1} = y_next.

        None: the step leaves the domain (no lower bound, or the curve passes
        above the Limit Curve); -1: no S'_k >= 0 reaches y_next.
        """
        x_next = y_next**2
        ok = self.lower_ok[k]
        c = self.coeffs.lower[k][ok]  # a copy
        if c.shape[0] == 0:
            return None
        two_ds = 2.0 * self.ds[k]
        # The right-end limits' speed term is at S'_{k+1}, known here.
        right = self.right_end[ok]
        c[right, 0] += c[right, 1] * y_next
        c[right, 1] = 0.0
        # Roots of y^2 + 2 ds L_i(y) = x_next for every lower bound i; the
        # step's solution is the smallest root where the maximum of them,
        # y^2 + 2 ds S''_min(y), equals x_next.
        A = 1.0 + two_ds * c[:, 2]
        B = two_ds * c[:, 1]
        C = two_ds * c[:, 0] - x_next
        disc = B * B - 4.0 * A * C
        with np.errstate(divide="ignore", invalid="ignore"):
            sq = np.sqrt(np.where(disc >= 0, disc, np.nan))
            q = -0.5 * (B + np.where(B >= 0, sq, -sq))
            roots = np.concatenate([q / A, C / q])
        ym = self.ym[k]
        roots = roots[np.isfinite(roots) & (roots >= 0)]
        if np.isfinite(ym):
            g_top = ym * ym + two_ds * np.max(
                c[:, 0] + c[:, 1] * ym + c[:, 2] * ym * ym
            )
            if g_top <= x_next * (1 + _CURVE_SLACK):
                return None  # the curve passes above the Limit Curve here
            roots = roots[roots <= ym * (1 + _CURVE_SLACK)]
        if roots.size == 0:
            return -1.0
        g = roots**2 + two_ds * np.max(
            c[None, :, 0] + c[None, :, 1] * roots[:, None]
            + c[None, :, 2] * (roots**2)[:, None], axis=1
        )
        valid = roots[np.abs(g - x_next) <= 1e-9 * max(1.0, x_next)]
        if valid.size == 0:
            return -1.0
        return min(float(valid.min()), ym)


class _Runs:
    """When to try a run of steps at once (`_Integrator._forward_run`): runs
    grow from 16 steps to 1024 while they succeed; after a run of fewer than
    `_SHORT` steps, the next 8 are taken one by one.  (A run costs about as
    much as 15 single steps whatever its length: near a switching point the
    binding row changes every step or two, measured on the reference task,
    where runs of one step each took 4 ms of a 30 ms plan.)"""

    def __init__(self):
        self.size, self.wait = 16, 0

    def ready(self) -> bool:
        if self.wait:
            self.wait -= 1
            return False
        return True

    def record(self, n: int):
        if n == self.size:
            self.size = min(2 * self.size, 1024)
        elif n < _SHORT:
            self.size, self.wait = 16, 8


_SHORT = 4
# Guesses of a run's rows: at its start, then, where the run would be cut
# because another row is least, from there on the rows least at the x the
# last guess gave (on the 16-jet layout the least facet changes every few
# steps: runs of the reference task there 409 -> 162).
_ROW_ROUNDS = 3


def _Reguess(rows, least_rows, wrong_row, bad, round_) -> bool:
    """Whether to plan the run again with rows past its first wrong row
    replaced (in place) by least_rows: when the run is cut by a wrong row
    before anything else would cut it, and rounds remain."""
    if round_ == _ROW_ROUNDS - 1 or not wrong_row.any():
        return False
    m = int(np.argmax(wrong_row))
    if bad[: m + 1].any():
        return False  # cut first (or there) for another reason
    rows[m:] = least_rows[m:]
    return True


def _LinearRecurrence(a: np.ndarray, c: np.ndarray, x0: float) -> np.ndarray:
    """x_1 .. x_n (n,) of x_{i+1} = a_i x_i + c_i from x_0 = x0, at once:
    x_i = P_i (x_0 + sum_{l < i} c_l / P_{l+1}), P_i = a_0 ... a_{i-1}.
    Written here because NumPy has no first-order linear recurrence.  Where
    the products drift far from 1 the sum cancels and loses digits: callers
    keep only the steps `_Inexact` passes."""
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        P = np.cumprod(a)
        return P * (x0 + np.cumsum(c / P))


def _Inexact(a, c, x, x_next) -> np.ndarray:
    """Steps (n,) of a `_LinearRecurrence` run that are not its map
    x_next = a x + c to 8 ulps of its terms (lost digits, overflow), or whose
    a is outside [1/4, 4] (a map that shrinks or grows fast).  A run passing
    it is as exact as the steps taken one by one: each step is the map up to
    a few roundings, as theirs are."""
    with np.errstate(over="ignore", invalid="ignore"):
        scale = np.abs(a * x) + np.abs(c) + np.abs(x_next)
        off = np.abs(a * x + c - x_next) > 8 * np.finfo(float).eps * scale
        return off | ~np.isfinite(scale) | (a < 0.25) | (a > 4.0)


def PlanBdg(problem: PathProblem, max_switches: int = 10000,
            hold_inside_intervals: bool = True) -> Plan:
    """The time-optimal plan by the switching-point algorithm.

    Supports limits that depend on S' (eq. 8), first-order bounds
    S' <= v_max and non-zero start and end speeds.  hold_inside_intervals:
    also hold every limit between the grid points (`HoldInsideIntervals`);
    False plans on the grid alone (as sizing does).  Raises InfeasibleError
    when the path cannot be traversed.
    """
    def grid(p):
        return PlanOnCompactRows(p, lambda q: _plan_on_grid(q, max_switches))

    def solve(p):
        return HoldInsideIntervals(p, grid) if hold_inside_intervals else grid(p)

    return SolveOnActiveRows(problem, solve, inside_intervals=hold_inside_intervals)


def _plan_on_grid(problem: PathProblem, max_switches: int) -> Plan:
    """`PlanBdg` with the limits held at the grid points."""
    started = time.perf_counter()
    it = _Integrator(problem)
    N, ym = it.N, it.ym
    v_max = problem.dynamics.v_max
    if not np.all(np.isfinite(ym[:-1]) | np.isinf(ym[:-1])):
        raise InfeasibleError("the Limit Curve is not defined everywhere")
    CheckAdmissible(it.curve, problem.start_speed, problem.end_speed, v_max)
    # The lowest of the curves so far (nan where none is defined).
    forward = it.forward(0, problem.start_speed)
    if np.isnan(forward[1]) and problem.start_speed == 0:
        raise InfeasibleError(
            "the path cannot be started: no positive S'' is allowed at S = 0"
        )
    lowest = forward
    backward, zero_hit = it.backward(N - 1, problem.end_speed, it.Ceiling(lowest)[1])
    if zero_hit:
        raise InfeasibleError(
            "the path cannot be traversed: the end state cannot be reached "
            "(deceleration limits)"
        )
    lowest = np.fmin(lowest, backward)

    # Discrete switching points: sign change of h from + to -.
    x_m = np.where(np.isfinite(ym), ym**2, np.inf)
    astar = it.astar()
    with np.errstate(invalid="ignore"):
        h = x_m[:-1] + 2.0 * it.ds * astar[:-1] - x_m[1:]
    finite = np.isfinite(h)
    with np.errstate(invalid="ignore"):
        sign_change = finite[:-1] & finite[1:] & (h[:-1] > 0) & (h[1:] <= 0)
    candidates = (np.flatnonzero(sign_change) + 1).tolist()

    def add_switch(k, lowest):
        ahead, behind = it.Ceiling(lowest)
        f = it.forward(k, ym[k], ceiling=ahead)
        b, _ = it.backward(k, ym[k], behind)
        return np.fmin(lowest, np.where(np.isnan(f), b, f))

    for k in candidates:
        lowest = add_switch(k, lowest)
    seeded = 0
    while True:
        covered = ~np.isnan(lowest)
        profile = np.where(covered, lowest, np.inf)
        if covered.all():
            break
        uncovered = np.flatnonzero(~covered)
        k = int(uncovered[np.argmin(x_m[uncovered])])
        if not np.isfinite(ym[k]) or seeded >= max_switches:
            raise InfeasibleError(
                f"the switching-point search left S = {it.s[k]:.6g} uncovered "
                "(no finite Limit Curve there)"
            )
        lowest = add_switch(k, lowest)
        seeded += 1
    # The lowest of the curves bounds every feasible profile from above.  Where
    # two neighbouring points are joined by no curve (a switching point whose
    # own curves leave at once, an end speed no curve reaches, a torque-speed
    # line's O(ds) offset of the Limit Curve) a step of it breaks a limit;
    # then backward and forward sweeps under it make every step feasible.
    profile = np.minimum(profile, ym)
    # First-order bounds: the lowest curve clipped to them, then the sweeps
    # make it the fastest profile under both (they bound every feasible
    # profile from above, as the curves do).
    speed_bounded = bool(np.any(profile > v_max))
    profile = np.minimum(profile, v_max)
    profile[0], profile[-1] = problem.start_speed, problem.end_speed
    repaired = it.BrokenSteps(profile).size
    if repaired or speed_bounded:
        profile = it.Sweep(profile, problem.start_speed, problem.end_speed)
    coarse = it.NonMonotoneTouches(profile)
    # A falling step map on the Limit Curve, or (limits of position only)
    # repaired steps: the curves may have cut below this grid's optimum (the
    # convex planner finds it).  With torque-speed lines repairs are expected:
    # their Limit Curve lies O(ds) above the speeds that allow a step; with
    # first-order bounds, where the bounds cut the curves.
    velocity = it.velocity_dependent
    suspect = coarse is not None or (bool(repaired) and not velocity
                                     and not speed_bounded)
    advice = "refine the grid" + ("" if velocity else " or use the convex planner")
    interior_zero = np.flatnonzero(profile[1:-1] <= 0)
    if interior_zero.size:
        k = int(interior_zero[0]) + 1
        raise InfeasibleError(
            f"the path cannot be traversed: the fastest profile stops at "
            f"S = {it.s[k]:.6g}"
        )
    elapsed = time.perf_counter() - started
    plan = Plan.FromSpeeds(
        problem, profile, method="bdg",
        status=(
            ("optimal" if not suspect else "within every limit, possibly not optimal")
            + f" (switching points: {len(candidates)} found, {seeded} seeded"
            + (f"; {repaired} steps repaired by sweeps"
               + ("" if velocity else
                  f", so the curves did not bound the optimum there: {advice}")
               if repaired else "")
            + ")"
            + (f"; warning: the grid is coarse for the step near S = {coarse:.6g} "
               "(the max-S'' step falls as S' rises there), where the profile can be "
               f"slower than this grid's optimum: {advice}" if coarse is not None
               else "")
        ),
        diagnostics=PlanDiagnostics(
            plan_time_s=elapsed,
            switching_points=[float(it.s[k]) for k in candidates],
            seeded_switches=seeded,
            limit_curve=it.curve,
            repaired_steps=int(repaired),
            non_monotone_at=coarse,
            possibly_suboptimal=suspect,
            speed_bounded=speed_bounded,
        ),
    )
    # Post-condition: never hand out a plan that breaks a limit (seen where two
    # neighbouring Limit Curve points are joined by no integrated curve).
    use = np.hstack([plan.LimitUse(), plan.SpeedUse()])
    if use.max() > 1.0 + _LIMIT_SLACK:
        k, i = np.unravel_index(int(np.argmax(use)), use.shape)
        raise PlannerError(
            f"the switching-point plan would break "
            f"{(plan.limit_names + problem.dynamics.speed_bound_names)[i]} by "
            f"{100 * (use[k, i] - 1):.3g} % at S = {it.s[k]:.6g}; try "
            + ("another number of grid points" if velocity else
               "--method convex or another number of grid points")
        )
    if suspect:
        _logger.info("bdg: %s", plan.status)
    _logger.info("bdg: %.6g s in %.3g s of planning", plan.duration, elapsed)
    return plan
