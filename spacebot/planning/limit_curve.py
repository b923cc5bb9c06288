"""The Limit Curve S'_m(S) (the paper's eq. 10) and the acceleration bounds.

At grid point k each limit i reads

    lo_i + lo'_i S' <= m_i S'' + b_i S'^2 <= hi_i + hi'_i S'

so, for m_i != 0, it bounds S'' between two quadratics in y = S':
L_i(y) <= S'' <= U_i(y).  S''_min = max_i L_i, S''_max = min_i U_i.  The Limit
Curve is the smallest y > 0 at which some pair crosses, L_i(y) = U_j(y): a
quadratic root per pair, computed in closed form for all K^2 pairs at all grid
points at once.  A limit with m_i = 0 (a dynamic singularity) bounds S'
directly, lo_i <= b_i y^2 <= hi_i, and joins the minimum the same way.

For limits without velocity dependence the crossing of a pair is linear in
x = S'^2 and this is the exact solution of the two-variable LP
"max x s.t. lo <= m a + b x <= hi".
"""

from __future__ import annotations

import dataclasses

import numpy as np

from spacebot.core.errors import InfeasibleError
from spacebot.dynamics.rows import Rows

# |m_i| below this fraction of the largest |m| of that limit on the path counts
# as zero (the limit then bounds S' alone).
SINGULAR_M_FRACTION = 1e-10


@dataclasses.dataclass
class BoundCoefficients:
    """S'' bounds as quadratics in y = S' at every grid point.

    lower: (N, K, 3) coefficients c0 + c1 y + c2 y^2 of L_i (-inf rows where
    limit i is singular); upper likewise for U_i.  singular: (N, K) bool.
    Singular limits: lo_i + lo'_i y - b_i y^2 <= 0 and b_i y^2 - hi_i - hi'_i y <= 0.
    """

    lower: np.ndarray
    upper: np.ndarray
    singular: np.ndarray
    b: np.ndarray
    lo: np.ndarray
    lo_slope: np.ndarray
    hi: np.ndarray
    hi_slope: np.ndarray


def CalcBoundCoefficients(dyn: Rows) -> BoundCoefficients:
    """The quadratic S'' bounds of every limit at every grid point."""
    m, b = dyn.m, dyn.b
    scale = np.maximum(np.max(np.abs(m), axis=0, keepdims=True), 1e-300)
    singular = np.abs(m) <= SINGULAR_M_FRACTION * scale
    safe_m = np.where(singular, 1.0, m)
    positive = m > 0
    # For m > 0 the lower bound comes from lo, for m < 0 from hi.
    lo_c0 = np.where(positive, dyn.lower, dyn.upper)
    lo_c1 = np.where(positive, dyn.lower_slope, dyn.upper_slope)
    up_c0 = np.where(positive, dyn.upper, dyn.lower)
    up_c1 = np.where(positive, dyn.upper_slope, dyn.lower_slope)
    lower = np.stack([lo_c0 / safe_m, lo_c1 / safe_m, -b / safe_m], axis=-1)
    upper = np.stack([up_c0 / safe_m, up_c1 / safe_m, -b / safe_m], axis=-1)
    lower[singular] = [-np.inf, 0.0, 0.0]
    upper[singular] = [np.inf, 0.0, 0.0]
    return BoundCoefficients(
        lower, upper, singular, b, dyn.lower, dyn.lower_slope, dyn.upper,
        dyn.upper_slope,
    )


def _first_positive_root(c0, c1, c2):
    """Smallest y > 0 where c0 + c1 y + c2 y^2 reaches 0 from c0 < 0 (inf: never).

    Where c0 >= 0 already (infeasible at rest) the answer is 0.
    """
    c0, c1, c2 = np.broadcast_arrays(c0, c1, c2)
    out = np.full(c0.shape, np.inf)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        disc = c1 * c1 - 4.0 * c2 * c0
        sq = np.sqrt(np.maximum(disc, 0.0))
        q = -0.5 * (c1 + np.where(c1 >= 0, sq, -sq))
        r1 = np.where(c2 != 0, q / c2, np.inf)
        r2 = np.where(q != 0, c0 / q, np.inf)
        roots = np.stack([r1, r2])
        roots = np.where((roots > 0) & np.isfinite(roots) & (disc >= 0), roots, np.inf)
        first = roots.min(axis=0)
    out = np.where(np.isfinite(c0), first, np.inf)
    out = np.where(c0 >= 0, 0.0, out)
    return out


# Grid points per block of the (block, K, K) pair arrays: small enough to stay
# in cache (K = 18 interval rows: 64 x 324 doubles, 170 kB per array).
_PAIR_BLOCK = 64


def _best_pairs_affine(c: BoundCoefficients):
    """Without speed terms, the smallest crossing x = y^2 over the pairs
    (i, j) at every grid point: (index i K + j (N,), x (N,)).

    g(x) = max_i L_i(x) - min_j U_j(x) is convex and piecewise linear in x,
    and the smallest crossing of any pair is its first root from g(0) < 0:
    bracketed by doubling, then reached by Newton steps from the right on
    all grid points at once (O(K) a step, not O(K^2)): each step's x is the
    crossing x = -d0 / d2 (as below) of the pair (i, j) that realises g
    there.  Grid points with
    g(0) >= 0 (infeasible at rest) take the pairs' own answer
    (`_best_pairs_affine_pairs`).  A hand-written bracketing because the
    numbers are the pairs' own (tests/test_limit_curve.py), measured 1.2x
    faster for 18 rows and 8x for 76.
    """
    lo0 = np.ascontiguousarray(c.lower[..., 0])
    up0 = np.ascontiguousarray(c.upper[..., 0])
    c2 = np.ascontiguousarray(c.lower[..., 2])
    N, K = lo0.shape

    def g(x):
        term = c2 * x[:, None]
        return (lo0 + term).max(axis=1) - (up0 + term).min(axis=1)

    def g_at(a, x):
        term = c2[a] * x[:, None]
        return (lo0[a] + term).max(axis=1) - (up0[a] + term).min(axis=1)

    at_rest = g(np.zeros(N)) >= 0
    hi = np.ones(N)
    above = g(hi) > 0
    while True:  # x beyond 1e300 counts as unbounded
        grow = ~above & (hi < 1e300)
        if not grow.any():
            break
        hi[grow] *= 2.0
        above[grow] = g(hi)[grow] > 0
    bounded = above
    # Newton from the right: the pair realising g at hi crosses in
    # [root, hi]; on a convex piecewise-linear g this ends on the root after
    # as many steps as pieces it passes (a few).
    x = np.where(bounded, hi, np.inf)
    best = np.zeros(N, dtype=np.intp)
    active = bounded.copy()
    for _ in range(4 * K + 4):
        if not active.any():
            break
        a = np.flatnonzero(active)
        term = c2[a] * x[a, None]
        i = (lo0[a] + term).argmax(axis=1)
        j = (up0[a] + term).argmin(axis=1)
        d0 = lo0[a, i] - up0[a, j]
        d2 = c2[a, i] - c2[a, j]
        with np.errstate(divide="ignore", invalid="ignore"):
            step = np.where(d2 > 0, -d0 / d2, x[a])
        best[a] = i * K + j
        moved = step < x[a]
        x[a] = np.minimum(step, x[a])
        active[a] = moved & (g_at(a, x[a]) > 0)
    x = np.where(bounded, x, np.inf)
    best = np.where(bounded, best, 0)
    if at_rest.any():
        b, xb = _best_pairs_affine_pairs(lo0[at_rest], up0[at_rest], c2[at_rest])
        best[at_rest], x[at_rest] = b, xb
    return best, x


def _best_pairs_affine_pairs(lo0, up0, c2):
    """`_best_pairs_affine` over every pair (i, j) at every grid point.

    L_i - U_j = d0 + d2 x with d0 = lo0_i - up0_j and d2 = c2_i - c2_j (a
    limit's two bounds share c2 = -b/m; singular rows have c2 = 0 and
    infinite offsets): the crossing is x = -d0 / d2 where d0 < 0 < d2, never
    (inf) where d0 < 0 and d2 <= 0, and 0 where d0 >= 0.  The same numbers as
    `_first_positive_root` squared, to rounding.
    """
    N, K = lo0.shape
    best = np.empty(N, dtype=np.intp)
    x_best = np.empty(N)
    with np.errstate(divide="ignore", invalid="ignore"):
        for a in range(0, N, _PAIR_BLOCK):
            b = min(a + _PAIR_BLOCK, N)
            d0 = lo0[a:b, :, None] - up0[a:b, None, :]
            d2 = c2[a:b, :, None] - c2[a:b, None, :]
            x = np.divide(d0, d2)
            np.negative(x, out=x)
            x[~(d2 > 0)] = np.inf
            x[d0 >= 0] = 0.0
            flat = x.reshape(b - a, K * K)
            i = flat.argmin(axis=1)
            best[a:b] = i
            x_best[a:b] = flat[np.arange(b - a), i]
    return best, x_best


@dataclasses.dataclass
class LimitCurve:
    """S'_m at grid points (N,) [m/s], with the pair of limits that define it.

    binding: (N, 2) indices (i, j) into limit_names; S''_min comes from limit i
    and S''_max from limit j at S'_m (i == j: the limit alone, e.g. a
    torque-speed line, a singular limit or a first-order bound S' <= v_max,
    whose names follow the rows').  -1 where the curve is unbounded.
    """

    s: np.ndarray
    sdot: np.ndarray
    binding: np.ndarray
    limit_names: list[str]

    @property
    def x(self) -> np.ndarray:
        """S'_m^2 (N,)."""
        return self.sdot**2

    def BindingNames(self, k: int) -> tuple[str, str]:
        i, j = self.binding[k]
        return (self.limit_names[i], self.limit_names[j]) if i >= 0 else ("", "")


def CalcLimitCurve(
    dyn: Rows, coeffs: BoundCoefficients | None = None, speed_bounds: bool = True
) -> LimitCurve:
    """The Limit Curve of the paper's eq. (10), exactly, at every grid point.

    speed_bounds: also take the first-order bounds S' <= v_max (the curve is
    then the lower of the two; the switching-point planner takes them apart).
    """
    c = CalcBoundCoefficients(dyn) if coeffs is None else coeffs
    N, K = dyn.m.shape
    # Pairs: L_i(y) - U_j(y) <= 0 for all i, j.  Shape (N, K, K).
    if np.any(c.lower[..., 1]) or np.any(c.upper[..., 1]):
        d = c.lower[:, :, None, :] - c.upper[:, None, :, :]
        pair = _first_positive_root(d[..., 0], d[..., 1], d[..., 2])
        flat = np.where(np.isnan(pair), np.inf, pair).reshape(N, K * K)
        best_pair = np.argmin(flat, axis=1)
        y_pair = flat[np.arange(N), best_pair]
    else:  # no speed terms: in x = y^2, one square root per grid point
        best_pair, x_pair = _best_pairs_affine(c)
        y_pair = np.sqrt(x_pair)
    # Singular limits: lo + lo' y - b y^2 <= 0 and b y^2 - hi - hi' y <= 0
    # (the roots are elementwise: taken at the singular entries only, which
    # most paths have none of).
    sing = np.full((N, K), np.inf)
    if c.singular.any():
        at = c.singular
        sing[at] = np.minimum(
            _first_positive_root(c.lo[at], c.lo_slope[at], -c.b[at]),
            _first_positive_root(-c.hi[at], -c.hi_slope[at], c.b[at]))
    best_sing = np.argmin(sing, axis=1)
    y_sing = sing[np.arange(N), best_sing]
    sdot = np.minimum(y_pair, y_sing)
    binding = np.stack([best_pair // K, best_pair % K], axis=1)
    use_sing = y_sing < y_pair
    binding[use_sing] = np.stack([best_sing, best_sing], axis=1)[use_sing]
    names = list(dyn.limit_names)
    if speed_bounds and dyn.has_speed_bounds:
        # The binding bound's name follows the rows' (index K + j).
        bounds = dyn.speed_bounds
        names += bounds.names
        j = np.argmin(bounds.v_max, axis=1)
        v = bounds.v_max[np.arange(N), j]
        first = v < sdot
        sdot = np.minimum(sdot, v)
        binding[first] = (K + j[first])[:, None]
    binding[~np.isfinite(sdot)] = -1
    return LimitCurve(dyn.s, sdot, binding, names)


def CheckAdmissible(curve: LimitCurve, start_speed: float, end_speed: float,
                    v_max: np.ndarray | None = None) -> None:
    """The checks every planner makes before it plans: the curve (and the
    first-order bounds v_max (N,), if given apart from it) must leave room to
    move inside the path, and the start and end speeds must lie on or under
    them.  Raises InfeasibleError naming the S and the binding limits."""
    top = curve.sdot if v_max is None else np.minimum(curve.sdot, v_max)
    zero = np.flatnonzero(top[1:-1] <= 0)
    if zero.size:
        k = int(zero[0]) + 1
        raise InfeasibleError(
            f"the limits allow no motion at S = {curve.s[k]:.6g} (Limit Curve is zero; "
            f"binding {', '.join(curve.BindingNames(k))})"
        )
    N = len(top)
    for name, k, speed in (("start", 0, start_speed), ("end", N - 1, end_speed)):
        if speed > top[k] * (1 + 1e-12):
            raise InfeasibleError(
                f"the {name} speed {speed:.6g} m/s is above the Limit Curve "
                f"({top[k]:.6g} m/s at S = {curve.s[k]:.6g})"
            )


def AccelerationBounds(coeffs: BoundCoefficients, k, sdot):
    """S''_min and S''_max at grid points k (int or (M,)) and speeds S' (M,).

    Returns (amin, amax); amin > amax where the state lies above the Limit Curve.
    """
    lo = coeffs.lower[k]
    up = coeffs.upper[k]
    y = np.asarray(sdot, dtype=float)[..., None]
    with np.errstate(invalid="ignore"):
        amin = np.max(lo[..., 0] + lo[..., 1] * y + lo[..., 2] * y * y, axis=-1)
        amax = np.min(up[..., 0] + up[..., 1] * y + up[..., 2] * y * y, axis=-1)
    return amin, amax
