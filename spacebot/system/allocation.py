"""Minimum-propellant allocation of a base wrench to reaction jets.

A layout of nj jets has an allocation matrix A (6, nj): unit jet forces to the
base wrench [M; F] about the base centre of mass, in the base frame B (moment
first, Drake's order; `spacebot.system.model.SpaceRobot.allocation`).  Jet j's force
F_j [N] lies in [lower_j, upper_j]: a one-way jet has lower_j = 0, a two-way
jet lower_j < 0 < upper_j.

`MinPropellantAllocation` finds, at each of M samples, the jet forces that
produce the required wrench W_i exactly with the least propellant,

    minimise  sum_j w_j |F_j|   subject to   A F = W_i,  lower <= F <= upper,

with w_j = 1 / (Isp_j g0) [kg / (N s)] (`PropellantWeights`).  It is one
linear program per sample; the samples are stacked into block-diagonal sparse
programs (chunks of `CHUNK_SAMPLES` samples, the fastest size measured) solved
by HiGHS's dual simplex through `scipy.optimize.linprog`, then polished to
machine precision.  `Propellant` and `PropellantOfCubics` integrate the
impulse and the propellant of sampled or piecewise-cubic jet forces exactly.

Only numpy and scipy are used.
"""

from __future__ import annotations

from typing import Optional, Sequence

import numpy as np
import scipy.sparse as sp
from scipy.optimize import linprog

from spacebot.core.errors import ConfigError, InfeasibleError, PlannerError

# Standard gravity [m / s^2], the g0 of the specific impulse.
G0 = 9.80665

# Samples stacked into one block-diagonal linear program.  Measured for
# M = 4000 samples and nj = 6, 12, 16, 24 jets (2 cores): chunks of 100-200
# samples take 0.25-0.5 s in all; one program of all 4000 samples takes 1.5-2.5
# times as long, HiGHS's interior point 1.5-2.5 times as long as its dual
# simplex, and HiGHS's presolve adds 20-40 % (so it is off).
CHUNK_SAMPLES = 100

# The final residual |A F - W| is at most RESIDUAL_TOL (|W| + max |force|).
RESIDUAL_TOL = 1e-10

# Tie-break: relative slack of the minimum propellant allowed to the second
# (tie-breaking) program, and a reduced cost below which a jet counts as tied.
TIE_SLACK = 1e-11
_TIE_REDUCED_COST = 1e-9

# HiGHS tolerances (the program is scaled: forces by the largest force bound,
# moment rows by the largest lever arm, weights by the largest weight).
_HIGHS_OPTIONS = {
    "primal_feasibility_tolerance": 1e-10,
    "dual_feasibility_tolerance": 1e-10,
    "presolve": False,
}


def PropellantWeights(isp_s: Sequence[Optional[float]]) -> np.ndarray:
    """The weights w (nj,) of the propellant objective sum_j w_j |F_j|.

    isp_s: each jet's specific impulse [s] (nj,), None where unknown.
    Returns w_j = 1 / (Isp_j g0) [kg / (N s)] (so sum_j w_j |F_j| is the
    propellant mass flow [kg / s]) when every jet has an Isp; if any jet lacks
    one, w_j = 1 for every jet [dimensionless]: the allocation then minimises
    the total impulse sum_j |F_j| [N] instead.
    """
    isp = list(isp_s)
    if len(isp) == 0:
        raise ConfigError("isp_s: no jets")
    if any(x is None for x in isp):
        return np.ones(len(isp))
    isp = np.asarray(isp, dtype=float)
    if not np.all(np.isfinite(isp)) or np.any(isp <= 0):
        raise ConfigError(f"isp_s: every specific impulse must be > 0 s, got {isp}")
    return 1.0 / (isp * G0)


def TieBreakFactors(nj: int) -> np.ndarray:
    """phi (nj,): the strictly increasing factors of the tie-break.

    phi_j = sqrt(j + golden ratio), j = 0..nj-1: increasing, so ties go to the
    jets listed first, and irrational with no simple ratios between them, so
    that symmetric layouts (whose tied alternatives differ by combinations of a
    few jets with equal or opposite forces) have no ties left.
    """
    return np.sqrt(np.arange(nj) + (1.0 + np.sqrt(5.0)) / 2.0)


def MinPropellantAllocation(
    A: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    weights: np.ndarray,
    W: np.ndarray,
    *,
    tie_break: bool = True,
) -> np.ndarray:
    """The minimum-propellant jet forces F (M, nj) [N] that produce W exactly.

    A: allocation (6, nj), base wrench [M; F] per unit jet force [m; 1].
    lower, upper: each jet's force bounds (nj,) [N] (lower = 0: one-way jet).
    weights: w (nj,) > 0, e.g. `PropellantWeights` [kg / (N s)]: 1 / (Isp g0),
    or all ones (minimum total impulse) when a jet lacks an Isp (any positive
    scale: only ratios matter).
    W: the required base wrenches (M, 6) [N m, N] (or one wrench (6,), then F
    is (nj,)).

    Each sample minimises sum_j w_j |F_j| subject to A F = W_i and the bounds;
    a two-way jet's |F_j| is handled by splitting F_j = F_j+ - F_j- with
    F_j+, F_j- >= 0.  The samples are solved together, CHUNK_SAMPLES at a
    time, as block-diagonal sparse linear programs by HiGHS (dual simplex).

    Polish.  HiGHS meets A F = W only to its feasibility tolerance.  Jets
    within 1e-7 x (largest force bound) of a bound (or of zero, for a two-way
    jet) are set to it exactly, and the remaining (free) jets are re-solved
    from the residual by least squares on the columns of A they own (exact when
    those columns have full column rank; otherwise this is the minimum-norm
    correction), twice, then clipped to the bounds; samples still off are
    redone with tighter snapping.  The result satisfies
    |A F_i - W_i| <= RESIDUAL_TOL (|W_i| + max_j max(|lower_j|, |upper_j|)).

    Tie-break (tie_break=True).  A symmetric layout often has many
    minimum-propellant allocations; solvers then return any vertex, and
    neighbouring samples can jump between vertices.  The allocation returned is
    instead the minimiser of sum_j w_j (1 + eps phi_j) |F_j| for all
    sufficiently small eps > 0, phi = `TieBreakFactors` strictly increasing:
    among the minimum-propellant allocations, the one of least
    sum_j phi_j w_j |F_j|.  Because an eps small enough to keep the
    propellant within 1e-9 would sit below HiGHS's optimality tolerance, it is
    solved lexicographically: samples whose first solution is dual degenerate
    (more than six jets with zero reduced cost, i.e. possibly tied) get a
    second program, minimise sum_j phi_j w_j |F_j| with the propellant at most
    (1 + TIE_SLACK) times its minimum, TIE_SLACK = 1e-11 (so the propellant
    exceeds the minimum by < 1e-9 relative, HiGHS's tolerances included).
    Which vertices (bases) are optimal does not depend on W, only whether they
    are feasible does; so one eps serves every W, the rule is the same at every
    sample (and independent of the other samples and the chunking), and the
    allocation is a continuous function of W wherever its minimiser is unique
    (phi generic).  On the symmetric 16-jet layout models/rcs16_one_way.yaml
    and a smooth W(t), the largest step of a jet force between samples halves
    when the sampling doubles (without the tie-break it stays ~9 N), and the
    propellant changes by ~1e-11 relative.  tie_break=False returns HiGHS's
    first solution (polished).

    Raises InfeasibleError naming the first sample whose wrench lies outside
    the jets' achievable set {A F : lower <= F <= upper} (or on its boundary
    beyond the precision above), ConfigError for malformed arguments and
    PlannerError if HiGHS fails for another reason.
    """
    A, lower, upper, weights, W2, single = _CheckArguments(A, lower, upper, weights, W)
    nj = A.shape[1]
    M = W2.shape[0]
    if M == 0:
        return np.zeros((0, nj))

    # Scaling: forces by the largest bound, moments by the largest lever arm,
    # weights by the largest weight.
    f_scale = float(np.max(np.maximum(np.abs(lower), np.abs(upper))))
    lever = np.linalg.norm(A[:3], axis=0).max() / max(
        np.linalg.norm(A[3:], axis=0).max(), 1e-300)
    lever = lever if np.isfinite(lever) and lever > 0 else 1.0
    row_scale = np.array([1 / lever] * 3 + [1.0] * 3)
    As = A * row_scale[:, None]
    Ws = W2 * row_scale[None, :] / f_scale
    lo_s, hi_s = lower / f_scale, upper / f_scale
    w_s = weights / weights.max()

    # Variables v >= 0 (nv per sample): F_j = sum over jet j's variables of
    # sign * v; a two-way jet has two, F+ and F-.
    jet, sign, vlo, vhi = [], [], [], []
    for j in range(nj):
        lo, hi = lo_s[j], hi_s[j]
        if lo < 0 < hi:
            jet += [j, j]
            sign += [1.0, -1.0]
            vlo += [0.0, 0.0]
            vhi += [hi, -lo]
        elif lo >= 0:
            jet.append(j)
            sign.append(1.0)
            vlo.append(lo)
            vhi.append(hi)
        else:  # hi <= 0: a jet that only pushes backwards
            jet.append(j)
            sign.append(-1.0)
            vlo.append(-hi)
            vhi.append(-lo)
    jet, sign = np.array(jet), np.array(sign)
    vlo, vhi = np.array(vlo), np.array(vhi)
    Av = As[:, jet] * sign[None, :]  # (6, nv)
    cost = w_s[jet]  # |F_j| per unit v
    tie_cost = cost * TieBreakFactors(nj)[jet]
    two_way = (lo_s < 0) & (hi_s > 0)

    V = np.empty((M, len(jet)))
    for start in range(0, M, CHUNK_SAMPLES):
        rows = slice(start, min(M, start + CHUNK_SAMPLES))
        V[rows] = _SolveChunk(
            Av, cost, tie_cost, vlo, vhi, Ws[rows], start, W2, tie_break)

    F = np.zeros((M, nj))
    np.add.at(F.T, jet, (V * sign[None, :]).T)
    F = _Polish(As, lo_s, hi_s, two_way, Ws, F)

    # Back to newtons; jets at a bound are at it exactly.
    F = np.where(F >= hi_s, upper, np.where(F <= lo_s, lower, np.clip(
        F * f_scale, lower, upper)))
    residual = np.linalg.norm(F @ A.T - W2, axis=1)
    bound = RESIDUAL_TOL * (np.linalg.norm(W2, axis=1) + f_scale)
    bad = np.flatnonzero(~(residual <= bound))
    if bad.size:
        i = int(bad[0])
        raise InfeasibleError(
            f"sample {i}: the jets cannot produce the base wrench W = "
            f"{_Format(W2[i])} [N m, N] to the required precision (residual "
            f"{residual[i]:.3g} > {bound[i]:.3g}); it lies on or just outside the "
            "boundary of the achievable wrench set"
        )
    return F[0] if single else F


def _CheckArguments(A, lower, upper, weights, W):
    A = np.asarray(A, dtype=float)
    if A.ndim != 2 or A.shape[0] != 6 or A.shape[1] < 1:
        raise ConfigError(f"A: expected shape (6, nj), got {A.shape}")
    nj = A.shape[1]
    arrays = []
    for name, x in (("lower", lower), ("upper", upper), ("weights", weights)):
        x = np.asarray(x, dtype=float)
        if x.shape != (nj,):
            raise ConfigError(f"{name}: expected shape ({nj},), got {x.shape}")
        if not np.all(np.isfinite(x)):
            raise ConfigError(f"{name}: must be finite, got {x}")
        arrays.append(x)
    lower, upper, weights = arrays
    if not np.all(np.isfinite(A)):
        raise ConfigError("A: must be finite")
    if np.any(lower > upper):
        raise ConfigError(f"lower > upper for jets {np.flatnonzero(lower > upper)}")
    if np.any(weights <= 0):
        raise ConfigError(f"weights: must be > 0, got {weights}")
    if not np.any(np.maximum(np.abs(lower), np.abs(upper)) > 0):
        raise ConfigError("lower, upper: every jet's force is fixed at zero")
    W = np.asarray(W, dtype=float)
    single = W.ndim == 1
    W2 = W[None, :] if single else W
    if W2.ndim != 2 or W2.shape[1] != 6:
        raise ConfigError(f"W: expected shape (M, 6) or (6,), got {W.shape}")
    if not np.all(np.isfinite(W2)):
        i = int(np.flatnonzero(~np.all(np.isfinite(W2), axis=1))[0])
        raise ConfigError(f"W: sample {i} is not finite: {W2[i]}")
    return A, lower, upper, weights, W2, single


def _Format(x) -> str:
    return "[" + ", ".join(f"{v:.6g}" for v in x) + "]"


def _BlockDiagonal(block: np.ndarray, m: int) -> sp.csr_matrix:
    return sp.kron(sp.eye(m, format="csr"), sp.csr_matrix(block), format="csr")


def _Linprog(c, A_eq, b_eq, lo, hi, A_ub=None, b_ub=None):
    return linprog(
        c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq,
        bounds=np.column_stack([lo, hi]), method="highs-ds",
        options=_HIGHS_OPTIONS,
    )


def _SolveChunk(Av, cost, tie_cost, vlo, vhi, Ws, start, W_original, tie_break):
    """The variables v (m, nv) of one chunk of samples (scaled units)."""
    m, nv = Ws.shape[0], Av.shape[1]
    A_eq = _BlockDiagonal(Av, m)
    lo, hi = np.tile(vlo, m), np.tile(vhi, m)
    res = _Linprog(np.tile(cost, m), A_eq, Ws.ravel(), lo, hi)
    if res.status == 2:
        _RaiseFirstInfeasible(Av, cost, vlo, vhi, Ws, start, W_original)
    if res.status != 0:
        raise PlannerError(
            f"HiGHS failed on samples {start}..{start + m - 1} of the jet "
            f"allocation: {res.message}")
    V = res.x.reshape(m, nv)
    if not tie_break:
        return V
    # Possibly tied samples: more than six variables with zero reduced cost.
    y = np.asarray(res.eqlin.marginals).reshape(m, 6)
    reduced = cost[None, :] - y @ Av
    tied = np.flatnonzero(
        np.sum(np.abs(reduced) <= _TIE_REDUCED_COST, axis=1) > Av.shape[0])
    if tied.size == 0:
        return V
    k = tied.size
    p_min = V[tied] @ cost
    res2 = _Linprog(
        np.tile(tie_cost, k), _BlockDiagonal(Av, k), Ws[tied].ravel(),
        np.tile(vlo, k), np.tile(vhi, k),
        A_ub=_BlockDiagonal(cost[None, :], k),
        b_ub=p_min * (1 + TIE_SLACK) + TIE_SLACK * 1e-3,
    )
    if res2.status == 0:
        V[tied] = res2.x.reshape(k, nv)
    # Otherwise (HiGHS failed on the second program) keep the first solution.
    return V


def _RaiseFirstInfeasible(Av, cost, vlo, vhi, Ws, start, W_original):
    """Raises InfeasibleError for the first infeasible sample of a chunk."""
    lo_i, hi_i = 0, Ws.shape[0]  # the first infeasible sample is in [lo_i, hi_i)
    # Bisection: is the first half of the range feasible?
    while hi_i - lo_i > 1:
        mid = (lo_i + hi_i) // 2
        m = mid - lo_i
        res = _Linprog(
            np.tile(cost, m), _BlockDiagonal(Av, m), Ws[lo_i:mid].ravel(),
            np.tile(vlo, m), np.tile(vhi, m))
        if res.status == 2:
            hi_i = mid
        else:
            lo_i = mid
    i = start + lo_i
    raise InfeasibleError(
        f"sample {i}: the jets cannot produce the base wrench W = "
        f"{_Format(W_original[i])} [N m, N]: it lies outside the achievable set "
        "{A F : lower <= F <= upper}"
    )


def _Polish(A, lo, hi, two_way, W, F):
    """F (m, nj) with A F = W to machine precision (scaled units, in place)."""
    m, nj = F.shape
    F[:] = np.clip(F, lo, hi)
    target = 0.1 * RESIDUAL_TOL * (np.linalg.norm(W, axis=1) + 1.0)
    todo = np.arange(m)
    for snap in (1e-7, 1e-10, 0.0):
        if todo.size == 0:
            break
        Fi = F[todo]
        at_lo = Fi - lo <= snap
        at_hi = hi - Fi <= snap
        at_zero = two_way[None, :] & (np.abs(Fi) <= snap)
        Fi = np.where(at_lo, lo, np.where(at_hi, hi, np.where(at_zero, 0.0, Fi)))
        free = ~(at_lo | at_hi | at_zero)
        patterns, which = np.unique(free, axis=0, return_inverse=True)
        which = np.ravel(which)
        for g, pattern in enumerate(patterns):
            rows = np.flatnonzero(which == g)
            cols = np.flatnonzero(pattern)
            if cols.size == 0:
                continue
            P = np.linalg.pinv(A[:, cols])  # least squares / minimum norm
            for _ in range(2):
                R = W[todo[rows]] - Fi[rows] @ A.T
                Fi[np.ix_(rows, cols)] += R @ P.T
        Fi = np.clip(Fi, lo, hi)
        residual = np.linalg.norm(W[todo] - Fi @ A.T, axis=1)
        ok = residual <= target[todo]
        # Taken where it meets the target (even if the LP's own point did, so
        # that the jets at a bound are at it exactly), or is at least closer.
        take = ok | (residual < np.linalg.norm(W[todo] - F[todo] @ A.T, axis=1))
        F[todo[take]] = Fi[take]
        todo = todo[~ok]
    return F


def _AbsLinearIntegral(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """int_0^1 |a + (b - a) r| dr, elementwise, exactly."""
    same = a * b >= 0
    with np.errstate(divide="ignore", invalid="ignore"):
        cross = (a * a + b * b) / (2 * (np.abs(a) + np.abs(b)))
    return np.where(same, 0.5 * np.abs(a + b), np.nan_to_num(cross))


def IspOrNone(isp_s: np.ndarray) -> list:
    """Specific impulses (nj,) [s] with nan for "not given" as the list of
    floats and None the functions here take."""
    return [None if not np.isfinite(v) else float(v) for v in isp_s]


def PropellantOfImpulse(impulse: np.ndarray, isp_s) -> dict:
    """The propellant summary of per-jet impulses (nj,) [N s]: total and
    per-jet impulse, and propellant [kg] (None without every jet's Isp;
    isp_s: a sequence with None entries)."""
    impulse = np.asarray(impulse, dtype=float)
    isp = list(isp_s)
    if len(isp) != impulse.shape[0]:
        raise ConfigError(
            f"isp_s: expected {impulse.shape[0]} entries (one a jet), got {len(isp)}")
    known = np.array([x is not None for x in isp])
    isp_arr = np.array([np.nan if x is None else float(x) for x in isp])
    if np.any(known & ~(isp_arr > 0)):
        raise ConfigError(f"isp_s: every specific impulse must be > 0 s, got {isp}")
    per_jet_kg = impulse / (isp_arr * G0)
    return {
        "total_impulse_Ns": float(impulse.sum()),
        "impulse_per_jet_Ns": impulse.tolist(),
        "propellant_kg": float(per_jet_kg.sum()) if known.all() else None,
        "propellant_per_jet_kg": per_jet_kg.tolist() if known.all() else None,
    }


def Propellant(t: np.ndarray, F: np.ndarray, isp_s: Sequence[Optional[float]]) -> dict:
    """Impulse and propellant of jet forces sampled at times t.

    t: sample times (M,) [s], non-decreasing; F: jet forces (M, nj) [N],
    taken linear between samples; isp_s: each jet's Isp [s] (nj,), None where
    unknown.  The integral of |F_j| of the linear interpolant is exact (an
    interval whose force changes sign is split at its zero).  For forces that
    are cubic between samples use `PropellantOfCubics`: a trapezoid of |F| is
    not their integral.

    Returns a dict: total_impulse_Ns = sum_j int |F_j| dt [N s];
    impulse_per_jet_Ns (nj,) [N s]; propellant_kg = sum_j impulse_j /
    (Isp_j g0) [kg], None if any jet lacks an Isp; propellant_per_jet_kg (nj,)
    [kg], NaN for a jet without an Isp.
    """
    t = np.asarray(t, dtype=float)
    F = np.asarray(F, dtype=float)
    if t.ndim != 1 or F.ndim != 2 or F.shape[0] != t.shape[0]:
        raise ConfigError(f"t (M,), F (M, nj) expected, got {t.shape}, {F.shape}")
    dt = np.diff(t)
    if np.any(dt < 0):
        raise ConfigError("t: sample times must be non-decreasing")
    per_interval = _AbsLinearIntegral(F[:-1], F[1:]) * dt[:, None]
    return PropellantOfImpulse(per_interval.sum(axis=0), isp_s)


def AbsCubicIntegrals(coeffs: np.ndarray) -> np.ndarray:
    """int_0^1 |c0 + c1 r + c2 r^2 + c3 r^3| dr for each cubic, exactly.

    coeffs: (..., 4) ascending powers of r.  Splits [0, 1] at the real roots
    in (0, 1) (eigenvalues of the companion matrix, polished by Newton steps on
    the cubic itself) and sums |P(b) - P(a)| of the antiderivative P over the
    pieces.  Returns (...).  A root misplaced by d changes the integral by
    O(d^2 |p'|), and a split where the cubic does not change sign changes
    nothing, so near-double roots are harmless.
    """
    c = np.asarray(coeffs, dtype=float)
    shape = c.shape[:-1]
    c = c.reshape(-1, 4)
    n = c.shape[0]
    scale = np.abs(c).max(axis=1)
    scale = np.where(scale > 0, scale, 1.0)
    cn = c / scale[:, None]
    # Candidate split points (n, 3), NaN where none.
    split = np.full((n, 3), np.nan)
    cubic = np.abs(cn[:, 3]) > 1e-13
    if cubic.any():
        a = cn[cubic]
        comp = np.zeros((a.shape[0], 3, 3))
        comp[:, 1, 0] = 1.0
        comp[:, 2, 1] = 1.0
        comp[:, :, 2] = -a[:, :3] / a[:, 3:4]
        roots = np.linalg.eigvals(comp)
        real = np.abs(roots.imag) <= 1e-6 * (1 + np.abs(roots.real))
        split[cubic] = np.where(real, roots.real, np.nan)
    quad = ~cubic & (np.abs(cn[:, 2]) > 1e-13)
    if quad.any():
        a0, a1, a2 = cn[quad, 0], cn[quad, 1], cn[quad, 2]
        disc = a1 * a1 - 4 * a2 * a0
        sq = np.sqrt(np.where(disc >= 0, disc, np.nan))
        q = -0.5 * (a1 + np.copysign(sq, a1))
        with np.errstate(divide="ignore", invalid="ignore"):
            split[quad, 0] = q / a2
            split[quad, 1] = np.where(q != 0, a0 / q, np.nan)
    lin = ~cubic & ~quad & (cn[:, 1] != 0)
    if lin.any():
        split[lin, 0] = -cn[lin, 0] / cn[lin, 1]
    # Newton polish on the cubic (roots inside or near [0, 1] only).
    near = (split > -0.5) & (split < 1.5)
    r = np.where(near, split, 0.5)
    for _ in range(3):
        p = cn[:, [0]] + r * (cn[:, [1]] + r * (cn[:, [2]] + r * cn[:, [3]]))
        dp = cn[:, [1]] + r * (2 * cn[:, [2]] + r * 3 * cn[:, [3]])
        with np.errstate(divide="ignore", invalid="ignore"):
            step = np.where(dp != 0, p / dp, 0.0)
        r = np.where(np.abs(step) < 0.1, r - step, r)
    split = np.where(near & (r > 0) & (r < 1), r, np.nan)
    # Pieces [0, s1, s2, s3, 1] (sorted, NaN = absent, replaced by 1).
    knots = np.sort(np.where(np.isnan(split), 1.0, split), axis=1)
    knots = np.hstack([np.zeros((n, 1)), knots, np.ones((n, 1))])
    k = knots
    P = k * (cn[:, [0]] + k * (cn[:, [1]] / 2 + k * (cn[:, [2]] / 3 + k * cn[:, [3]] / 4)))
    total = np.abs(np.diff(P, axis=1)).sum(axis=1) * scale
    return total.reshape(shape)


def PropellantOfCubics(coeffs: np.ndarray, dt: np.ndarray,
                       isp_s: Sequence[Optional[float]]) -> dict:
    """Impulse and propellant of jet forces that are cubic in each interval.

    coeffs: (n, 4, nj) [N]: in interval k, jet j's force is
    F_j(r) = sum_p coeffs[k, p, j] r^p (ascending powers) of the normalised
    time r = (t - t_k) / dt_k in [0, 1]; dt: interval durations (n,) [s];
    isp_s: each jet's Isp [s] (nj,), None where unknown.  int |F_j| dt is exact
    per interval (`AbsCubicIntegrals`: split at the real roots in (0, 1)).

    Returns the dict of `Propellant`.
    """
    coeffs = np.asarray(coeffs, dtype=float)
    dt = np.asarray(dt, dtype=float)
    if coeffs.ndim != 3 or coeffs.shape[1] != 4 or dt.shape != (coeffs.shape[0],):
        raise ConfigError(
            f"coeffs (n, 4, nj) and dt (n,) expected, got {coeffs.shape}, {dt.shape}")
    if np.any(dt < 0):
        raise ConfigError("dt: interval durations must be >= 0")
    per = AbsCubicIntegrals(np.moveaxis(coeffs, 1, 2))  # (n, nj)
    return PropellantOfImpulse((per * dt[:, None]).sum(axis=0), isp_s)
