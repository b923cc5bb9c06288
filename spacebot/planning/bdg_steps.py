"""The one-step maps of the switching-point planner's phase-plane integration.

The integration is exact for the discrete model every spacebot planner shares
(see `spacebot.planning.plan`): with x = S'^2 and S'' constant on each
interval, x_{k+1} = x_k + 2 ds_k S''_k and the limits hold at both ends of
each interval, which are linear constraints in (S'_k, S''_k)
(`spacebot.dynamics.rows.IntervalConstraints`).  The Limit Curve used here is
the one of those interval constraints; it lies on or below eq. (10)'s.

* Forward, maximum S'':  x_{k+1} = x_k + 2 ds_k S''_max(k, S'_k)  (explicit).
* Backward, minimum S'': x_k solves x_k + 2 ds_k S''_min(k, S'_k) = x_{k+1}.
  S''_min is the maximum of the lower bounds L_i(y), each a quadratic in y = S'
  with a non-negative linear term, so y^2 + 2 ds S''_min(y) is the maximum of
  increasing functions and its inverse is the minimum of their inverses: one
  quadratic root per limit.

Without speed terms every bound is affine in x, and both steps are minima of
affine maps of x, prepared once as arrays (`StepMaps._prepare_affine`): the
fast path the curves (`spacebot.planning.bdg_curves`) run on.
"""

from __future__ import annotations

import math

import numpy as np

from spacebot.dynamics.rows import IntervalConstraints
from spacebot.planning.limit_curve import CalcBoundCoefficients, CalcLimitCurve
from spacebot.planning.problem import PathProblem

# Relative slack for "on or below the Limit Curve" in the floating-point steps.
CURVE_SLACK = 1e-9


class StepMaps:
    """The phase plane of one problem's grid and its one-step maps.

    s (N,) [m or rad], ds (N-1,): the grid and its spacings; coeffs: the
    interval constraints' bound coefficients (`CalcBoundCoefficients`);
    curve, ym (N,) [m/s]: the actuators' Limit Curve (without first-order
    bounds) and its S'; K: rows a grid point.  Without speed terms also the
    affine forms of the steps (`_prepare_affine`).
    """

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
        # For `Curves.Ceiling`: where the forward step map x -> min_j (slope_j x +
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
            step = self.backward_step_affine(k, y_next)
        else:
            step = self.backward_step_general(k, y_next)
        if step is None:  # every S'_k up to the Limit Curve reaches y_next
            return self.ym[k]
        return step

    def backward_step_affine(self, k, y_next):
        """The affine form of `backward_step_general` (see `_prepare_affine`)."""
        x_next = y_next * y_next
        ym = self.ym[k]
        if self.g_top[k] <= x_next * (1 + CURVE_SLACK) and math.isfinite(ym):
            return None  # the curve passes above the Limit Curve here
        x = float(((x_next - self.bw_offset[k]) / self.bw_slope[k]).min())
        if x == math.inf:
            return None  # no lower bound on this interval
        if x < 0:
            return -1.0
        root = math.sqrt(x)
        if math.isfinite(ym):
            if root > ym * (1 + CURVE_SLACK):
                return -1.0
            root = min(root, ym)
        return root

    def backward_step_general(self, k, y_next):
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
            if g_top <= x_next * (1 + CURVE_SLACK):
                return None  # the curve passes above the Limit Curve here
            roots = roots[roots <= ym * (1 + CURVE_SLACK)]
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
