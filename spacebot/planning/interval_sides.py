"""The rows of every interval as sides in (S''_k, S'_k^2), every interval's
feasible polygon there and the sides that cannot bind on it: the pruning of
the convex planner's linear program (`spacebot.planning.convex`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from spacebot.dynamics.rows import IntervalConstraints

PRUNE_MARGIN = 1e-6
"""A side is dropped when it is slack by more than this fraction of its limit
on the whole of its interval's polygon (sides closer to binding are kept, so
that the solver's tolerance cannot make a dropped one bind)."""


@dataclasses.dataclass
class IntervalSides:
    """The rows of every interval k = 0..N-2 in (a_k, x_k), scaled by their
    limits (as `spacebot.planning.convex_cone.row_scale`): row r reads
    lo <= p a_k + q x_k <= hi.

    Rows 0..K-1 are the limits at the interval's left end (m_k, b_k), rows
    K..2K-1 at its right end (m_{k+1} + 2 ds_k b_{k+1}, b_{k+1}), as in
    `IntervalConstraints`.  p, q, lo, hi: (N-1, 2K); two_ds: 2 ds_k (N-1,).
    Substituted, a side is alpha x_k + beta x_{k+1} with alpha = q - p / two_ds
    and beta = p / two_ds (`SpeedCoefficients`).
    """

    p: np.ndarray
    q: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    two_ds: np.ndarray

    @classmethod
    def Of(cls, dyn) -> "IntervalSides":
        rows = IntervalConstraints(dyn)
        lo, hi = rows.lower[:-1], rows.upper[:-1]
        with np.errstate(divide="ignore"):
            scale = 1.0 / np.maximum(np.maximum(np.abs(lo), np.abs(hi)), 1e-300)
        scale = np.where(np.isfinite(scale), scale, 1.0)
        return cls(p=rows.m[:-1] * scale, q=rows.b[:-1] * scale, lo=lo * scale,
                   hi=hi * scale, two_ds=2.0 * np.diff(dyn.s))

    def SpeedCoefficients(self) -> tuple[np.ndarray, np.ndarray]:
        """(alpha, beta) (N-1, 2K): the rows' coefficients of x_k and x_{k+1}."""
        beta = self.p / self.two_ds[:, None]
        return self.q - beta, beta

    def Values(self, x: np.ndarray) -> np.ndarray:
        """The scaled rows' values (N-1, 2K) on the profile x (N,)."""
        a = np.diff(x) / self.two_ds
        return self.p * a[:, None] + self.q * x[:-1, None]


def _clip(pa, px, count, d):
    """Sutherland-Hodgman: the convex polygons (rows of pa, px: vertices in
    order, count of them valid) cut by the half-planes whose signed values at
    the vertices are d (<= 0 inside).  Returns (pa, px, count), narrowest."""
    M, V = pa.shape
    j = np.arange(V)[None, :]
    valid = j < count[:, None]
    after = np.where(j + 1 < count[:, None], j + 1, 0)
    rows = np.arange(M)[:, None]
    d_after = d[rows, after]
    inside = (d <= 0) & valid
    cross = valid & ((d <= 0) != (d_after <= 0))
    emit = inside.astype(np.intp) + cross
    ends = np.cumsum(emit, axis=1)
    new_count = ends[:, -1]
    width = max(int(new_count.max(initial=0)), 1)
    out_a, out_x = np.zeros((M, width)), np.zeros((M, width))
    first = ends - emit
    r, c = np.nonzero(inside)
    out_a[r, first[r, c]] = pa[r, c]
    out_x[r, first[r, c]] = px[r, c]
    r, c = np.nonzero(cross)
    at = first[r, c] + inside[r, c]
    d0, d1 = d[r, c], d_after[r, c]
    w = d0 / (d0 - d1)  # in [0, 1]: the crossing lies on the edge
    n = after[r, c]
    out_a[r, at] = pa[r, c] + w * (pa[r, n] - pa[r, c])
    out_x[r, at] = px[r, c] + w * (px[r, n] - px[r, c])
    return out_a, out_x, new_count


def _pad_with_first(pa, px, count):
    """Fills the slots past each row's count with its first vertex (NaN for
    an empty polygon), so that a max or min over every slot is one over the
    vertices."""
    j = np.arange(pa.shape[1])[None, :]
    past = j >= count[:, None]
    first_a = np.where(count > 0, pa[:, 0], np.nan)[:, None]
    first_x = np.where(count > 0, px[:, 0], np.nan)[:, None]
    np.copyto(pa, np.broadcast_to(first_a, pa.shape), where=past)
    np.copyto(px, np.broadcast_to(first_x, px.shape), where=past)


def IntervalPolygons(sides: IntervalSides, x_lower: np.ndarray, x_upper: np.ndarray):
    """Every interval's feasible polygon in (a_k, x_k): its sides and the
    bounds x_lower <= x <= x_upper at both ends (x_{k+1} = x_k + 2 ds_k a_k).

    Returns (a, x, count, bounded): vertices (N-1, V) in order, the number
    valid (0: empty) and whether the interval's bounds are finite (an
    unbounded interval's polygon is not computed: count 0).  The slots past
    a row's count repeat its first vertex (NaN where it has none).
    """
    lo0, up0, lo1, up1 = x_lower[:-1], x_upper[:-1], x_lower[1:], x_upper[1:]
    bounded = np.isfinite(up0) & np.isfinite(up1)
    up0, up1 = np.where(bounded, up0, lo0), np.where(bounded, up1, lo1)
    # The bounds' parallelogram: (x_k, x_{k+1}) at its four corners.
    corner_k = np.stack([lo0, lo0, up0, up0], axis=1)
    corner_k1 = np.stack([lo1, up1, up1, lo1], axis=1)
    pa = (corner_k1 - corner_k) / sides.two_ds[:, None]
    px = corner_k.copy()
    count = np.where(bounded, 4, 0)
    _pad_with_first(pa, px, count)
    R = sides.p.shape[1]
    for r in range(R):
        for sign, limit in ((1.0, sides.hi[:, r]), (-1.0, -sides.lo[:, r])):
            if not np.any(np.isfinite(limit)):
                continue
            with np.errstate(invalid="ignore"):
                d = (sign * sides.p[:, r])[:, None] * pa
                d += (sign * sides.q[:, r])[:, None] * px
                d -= limit[:, None]
                cut = np.flatnonzero((d > 0).any(axis=1))
            if cut.size == 0:
                continue
            a_new, x_new, n_new = _clip(pa[cut], px[cut], count[cut], d[cut])
            _pad_with_first(a_new, x_new, n_new)
            width = a_new.shape[1]
            if width > pa.shape[1]:
                # Every other row repeats its first vertex in the new slots.
                grow = width - pa.shape[1]
                pa = np.hstack([pa, np.repeat(pa[:, :1], grow, axis=1)])
                px = np.hstack([px, np.repeat(px[:, :1], grow, axis=1)])
            pa[cut, :width], px[cut, :width] = a_new, x_new
            if width < pa.shape[1]:
                pa[cut, width:], px[cut, width:] = a_new[:, :1], x_new[:, :1]
            count[cut] = n_new
    return pa, px, count, bounded


def PruneSides(sides: IntervalSides, x_lower: np.ndarray, x_upper: np.ndarray,
               margin: float = PRUNE_MARGIN):
    """Which sides can bind: (keep_lo, keep_hi) (N-1, 2K) bool.

    A side is dropped where it is slack by more than margin (its scaled
    units: a fraction of its limit) at every vertex of its interval's
    polygon (`IntervalPolygons`), hence on all of it.  Why the answer cannot
    change: the program's feasible profiles are those whose (a_k, x_k) lie in
    every interval's polygon (the bounds are kept); a polygon P = {sides S}
    and its subset S' of the sides tight somewhere on P: a point y of {S'}
    outside P would leave P, on the segment from a point of P, through a
    boundary point where some side of S is tight, which is therefore in S'
    and violated at y.  So {S'} = P and every program over it is unchanged.
    Intervals whose polygon is empty or unbounded keep every side.
    """
    pa, px, count, bounded = IntervalPolygons(sides, x_lower, x_upper)
    values = sides.p[:, :, None] * pa[:, None, :]
    values += sides.q[:, :, None] * px[:, None, :]
    top, bottom = values.max(axis=2), values.min(axis=2)
    keep_all = ((count == 0) | ~bounded)[:, None]
    with np.errstate(invalid="ignore"):
        keep_hi = np.isfinite(sides.hi) & (keep_all | ~(top < sides.hi - margin))
        keep_lo = np.isfinite(sides.lo) & (keep_all | ~(bottom > sides.lo + margin))
    return keep_lo, keep_hi
