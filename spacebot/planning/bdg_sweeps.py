"""The switching-point planner's sweeps and checks of a profile's steps.

A backward sweep of single min-S'' steps and a forward sweep of max-S''
steps under an upper bound give the fastest profile under it (`Sweeps.
Sweep`), where the lowest of the curves leaves steps that break a limit or
meets first-order bounds; `BrokenSteps` and `NonMonotoneTouches` say where a
profile's steps break a limit and where a coarse grid may have cut below the
optimum.
"""

from __future__ import annotations

import math

import numpy as np

from spacebot.core.errors import InfeasibleError, PlannerError
from spacebot.planning.bdg_steps import CURVE_SLACK, StepMaps


class Sweeps(StepMaps):
    """Sweeps of single steps and checks of profiles y (N,) of S' [m/s] on
    one problem's phase plane."""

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
        if start > y[0] * (1 + CURVE_SLACK) + 1e-12:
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
        if end > y[-1] * (1 + CURVE_SLACK) + 1e-12:
            raise InfeasibleError(
                f"the end speed {end:.6g} m/s cannot be reached: at most "
                f"{y[-1]:.6g} m/s at the end"
            )
        y[-1] = end
        return y, stalled
