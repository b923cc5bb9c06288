"""The switching-point planner's curves: max-S'' curves integrated forward,
min-S'' curves backward, and where a new curve may stop above the lowest so
far (`Curves.Ceiling`).

Any curve integrated this way from a point of the Limit Curve bounds every
feasible profile from above (the step maps, `spacebot.planning.bdg_steps`,
are monotone), so taking the lowest of them never cuts the optimum.  Without
speed terms long runs of steps are integrated at once: where one row bounds
S'' at every step of a run, the run is a linear recurrence
(`LinearRecurrence`), kept where it is as exact as the steps one by one
(`Inexact`).
"""

from __future__ import annotations

import math
from typing import Optional

import numpy as np

from spacebot.planning.bdg_steps import CURVE_SLACK, StepMaps

# Relative margin above the lowest curve past which a new curve stops
# (`Curves.Ceiling`): far above the steps' rounding.
_CEILING_SLACK = 1e-9


class Curves(StepMaps):
    """The max-S'' and min-S'' curves of one problem's phase plane (arrays
    (N,) of S' [m/s], nan outside a curve's domain)."""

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
        top = self.ym[1:] * (1 + CURVE_SLACK)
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
            if stop_below_curve and y_next > self.ym[k + 1] * (1 + CURVE_SLACK):
                break  # hits the Limit Curve
            y[k + 1] = min(y_next, self.ym[k + 1])
        return y

    def _forward_affine(self, k0, y0, stop_below_curve, ceiling=None):
        y = np.full(self.N, np.nan)
        y[k0] = y0
        up0, up2, ds, ym = self.up0, self.up2, self.ds, self.ym
        isfinite, sqrt = math.isfinite, math.sqrt
        top = ym * (1 + CURVE_SLACK)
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
        linear recurrence, solved at once (`LinearRecurrence`).  The rows are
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
            x_next = LinearRecurrence(a, c, x0)
            x_at = np.concatenate([[x0], x_next[:-1]])
            vals = up0 + up2 * x_at[:, None]
            least_rows = np.argmin(vals, axis=1)
            least = vals[pick, least_rows]
            wrong_row = vals[pick, rows] > least + eps4 * np.abs(least)
            y_next = np.sqrt(np.maximum(x_next, 0.0))
            bad = (Inexact(a, c, x_at, x_next) | ~np.isfinite(x_next) | (x_next < 0)
                   | (y_next > ym_next))
            if stop_below_curve:
                bad |= y_next > ym_next * (1 + CURVE_SLACK)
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
                step = self.backward_step_affine(k, y[k + 1])
            else:
                step = self.backward_step_general(k, y[k + 1])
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
        needs S' < 0 or meets the Limit Curve (`backward_step_affine`)."""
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
            x = LinearRecurrence(a, c, x_top)
            x_above = np.concatenate([[x_top], x[:-1]])
            vals = (x_above[:, None] - off) / slope
            least_rows = np.argmin(vals, axis=1)
            least = vals[pick, least_rows]
            wrong_row = vals[pick, rows] > least + eps4 * np.abs(least)
            root = np.sqrt(np.maximum(x, 0.0))
            bad = (~self.bw_affine[ks] | Inexact(a, c, x_above, x)
                   | ((self.g_top[ks] <= x_above * (1 + CURVE_SLACK)) & finite_ym)
                   | ~np.isfinite(x) | (x < 0) | (finite_ym & (root >= ym)))
            if _Reguess(rows, least_rows, wrong_row, bad, round_):
                continue
            bad |= wrong_row
            break
        n = int(np.argmax(bad)) if bad.any() else ks.size
        y[ks[:n]] = root[:n]
        return n


class _Runs:
    """When to try a run of steps at once (`Curves._forward_run`): runs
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


def LinearRecurrence(a: np.ndarray, c: np.ndarray, x0: float) -> np.ndarray:
    """x_1 .. x_n (n,) of x_{i+1} = a_i x_i + c_i from x_0 = x0, at once:
    x_i = P_i (x_0 + sum_{l < i} c_l / P_{l+1}), P_i = a_0 ... a_{i-1}.
    Written here because NumPy has no first-order linear recurrence.  Where
    the products drift far from 1 the sum cancels and loses digits: callers
    keep only the steps `Inexact` passes."""
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        P = np.cumprod(a)
        return P * (x0 + np.cumsum(c / P))


def Inexact(a, c, x, x_next) -> np.ndarray:
    """Steps (n,) of a `LinearRecurrence` run that are not its map
    x_next = a x + c to 8 ulps of its terms (lost digits, overflow), or whose
    a is outside [1/4, 4] (a map that shrinks or grows fast).  A run passing
    it is as exact as the steps taken one by one: each step is the map up to
    a few roundings, as theirs are."""
    with np.errstate(over="ignore", invalid="ignore"):
        scale = np.abs(a * x) + np.abs(c) + np.abs(x_next)
        off = np.abs(a * x + c - x_next) > 8 * np.finfo(float).eps * scale
        return off | ~np.isfinite(scale) | (a < 0.25) | (a > 4.0)
