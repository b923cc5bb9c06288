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
small linear program per sample, all with the same matrix A: each sample's
optimal basis is found by a dual simplex walk over a table of bases shared by
all samples and calls (`_BasisWalk`, six-by-six solves in numpy); the samples
it leaves (outside the achievable set, or numerically hard) are stacked into
block-diagonal sparse programs (chunks of `CHUNK_SAMPLES` samples) solved by
HiGHS's dual simplex through `scipy.optimize.linprog`, then polished to
machine precision.  `Propellant` and `PropellantOfCubics` integrate the
impulse and the propellant of sampled or piecewise-cubic jet forces exactly.

Only numpy and scipy are used.
"""

from __future__ import annotations

import collections
import threading
from typing import Callable, Optional, Sequence

import numpy as np
import scipy.linalg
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

# The fast path (`_BasisWalk`).  A basic variable within _FAST_PRIMAL_TOL of
# its bound counts as feasible (scaled units: the largest force bound is 1;
# the linear programs allow 1e-10); pivots below _PIVOT_TOL, bases with a
# condition number above _MAX_BASIS_CONDITION and samples still infeasible
# after _MAX_PIVOTS pivots are left to the linear programs.  Every
# SEED_STRIDE-th sample is walked first, from a fixed basis; the others start
# from their seed's optimum.
_FAST_PRIMAL_TOL = 1e-12
_PIVOT_TOL = 1e-9
_MAX_BASIS_CONDITION = 1e10
_MAX_PIVOTS = 100
SEED_STRIDE = 16

# Polish: the snap distances of the jets to their bounds, in turn (scaled).
_SNAPS = (1e-7, 1e-10, 0.0)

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
    draw_back: Optional[Callable[[np.ndarray], np.ndarray]] = None,
) -> np.ndarray:
    """The minimum-propellant jet forces F (M, nj) [N] that produce W exactly.

    A: allocation (6, nj), base wrench [M; F] per unit jet force [m; 1].
    lower, upper: each jet's force bounds (nj,) [N] (lower = 0: one-way jet).
    weights: w (nj,) > 0, e.g. `PropellantWeights` [kg / (N s)]: 1 / (Isp g0),
    or all ones (minimum total impulse) when a jet lacks an Isp (any positive
    scale: only ratios matter).
    W: the required base wrenches (M, 6) [N m, N] (or one wrench (6,), then F
    is (nj,)).
    draw_back: None, or a function of wrenches (k, 6) [N m, N] returning
    wrenches (k, 6) that replace them, applied only to the samples the fast
    path cannot allocate, before the linear programs (`spacebot.system.jets.
    JetSet.Allocate` draws a plan's wrenches just outside the achievable set
    back onto it); errors name and print the replaced wrench.

    Each sample minimises sum_j w_j |F_j| subject to A F = W_i and the bounds;
    a two-way jet's |F_j| is handled by splitting F_j = F_j+ - F_j- with
    F_j+, F_j- >= 0.  With the tie-break (the default) every sample is first
    solved exactly by the fast path `_BasisWalk`: its optimal basis (six
    jets' variables between their bounds, the others at a bound) by a dual
    simplex walk whose bases and pivots are shared by all samples, then x_B
    from the six-by-six system (30-45 ms for the 12134 samples of the rcs16
    reference plan, against 4-7 s for the linear programs).
    The samples it leaves, and every sample with tie_break=False, are solved
    together, CHUNK_SAMPLES at a time, as block-diagonal sparse linear
    programs by HiGHS (dual simplex).

    Polish.  HiGHS meets A F = W only to its feasibility tolerance.  Jets
    within 1e-7 x (largest force bound) of a bound (or of zero, for a two-way
    jet) are set to it exactly, and the remaining (free) jets are re-solved
    from the residual by least squares on the columns of A they own (exact when
    those columns have full column rank; otherwise this is the minimum-norm
    correction), twice, then clipped to the bounds; samples still off are
    redone with tighter snapping.  A fast-path sample is a vertex already
    (its nonbasic jets exactly at a bound, A F = W to rounding): it is
    polished only if a jet is within the snap distance of a bound or of zero
    without being on it, or its residual misses the target.  The result
    satisfies |A F_i - W_i| <= RESIDUAL_TOL (|W_i| + max_j max(|lower_j|,
    |upper_j|)).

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
    propellant changes by ~1e-11 relative.  The fast path solves the same
    rule exactly (`_BasisWalk`): a reduced cost within _TIE_REDUCED_COST of
    zero is a tie, broken by the reduced cost of the tie-break cost; HiGHS's
    two programs meet it to their tolerances, and the first program's tie
    test misses some tied samples (on the rcs16 reference plan 39 of 12134
    samples kept an untie-broken vertex, 4-11 % more tie-break cost, at the
    same propellant).  tie_break=False returns HiGHS's first solution
    (polished).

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

    # The fast path (`_BasisWalk`) first; the samples it leaves (outside the
    # achievable set, on its boundary, or numerically hard) and every sample
    # without the tie-break go to HiGHS as before.
    V = np.zeros((M, len(jet)))
    rest = np.arange(M)
    near = np.zeros(M, dtype=bool)
    with _WALKS_LOCK:
        walk = _WalkOf(Av, cost, tie_cost, vlo, vhi) if tie_break else None
        if walk is not None:
            V, solved, near = walk.Vertices(Ws)
            rest = np.flatnonzero(~solved)
    if rest.size and draw_back is not None:
        W2 = W2.copy()
        W2[rest] = _CheckArguments(A, lower, upper, weights, draw_back(W2[rest]))[4]
        Ws[rest] = W2[rest] * row_scale[None, :] / f_scale
        if walk is not None:
            with _WALKS_LOCK:
                V[rest], solved, near[rest] = walk.Vertices(Ws[rest])
            rest = rest[~solved]
    for start in range(0, rest.size, CHUNK_SAMPLES):
        rows = rest[start:start + CHUNK_SAMPLES]
        V[rows] = _SolveChunk(
            Av, cost, tie_cost, vlo, vhi, Ws[rows], rows, W2, tie_break)

    # F = sum over each jet's variables (one, or F+ then F-) of sign * v.
    first = np.r_[True, jet[1:] != jet[:-1]]
    F = np.zeros((M, nj))
    F[:, jet[first]] = V[:, first] * sign[first]
    F[:, jet[~first]] += V[:, ~first] * sign[~first]
    polish = np.ones(M, dtype=bool)
    if walk is not None:
        target = 0.1 * RESIDUAL_TOL * (np.linalg.norm(Ws, axis=1) + 1.0)
        polish = near | ~(np.linalg.norm(Ws - _Wrenches(As, F), axis=1) <= target)
        polish[rest] = True
    if polish.all():
        F = _Polish(As, lo_s, hi_s, two_way, Ws, F)
    elif polish.any():
        F[polish] = _Polish(As, lo_s, hi_s, two_way, Ws[polish], F[polish])

    # Back to newtons; jets at a bound are at it exactly.
    F = np.where(F >= hi_s, upper, np.where(F <= lo_s, lower, np.clip(
        F * f_scale, lower, upper)))
    residual = np.linalg.norm(_Wrenches(A, F) - W2, axis=1)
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


def _Wrenches(A, F) -> np.ndarray:
    """The wrenches A F (m, 6) of jet forces F (m, nj).  By einsum rather than
    F @ A.T: a product this tall and thin runs on OpenBLAS's threads, which
    then keep spinning and, on a busy 2-core machine, took up to 0.1 s of
    the rcs16 plan's ~0.12 s allocation from the main thread."""
    return np.einsum("mj,kj->mk", F, A)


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


def _SolveChunk(Av, cost, tie_cost, vlo, vhi, Ws, index, W_original, tie_break):
    """The variables v (m, nv) of one chunk of samples (scaled units); index
    (m,): the samples' numbers in W_original (for the errors)."""
    m, nv = Ws.shape[0], Av.shape[1]
    A_eq = _BlockDiagonal(Av, m)
    lo, hi = np.tile(vlo, m), np.tile(vhi, m)
    res = _Linprog(np.tile(cost, m), A_eq, Ws.ravel(), lo, hi)
    if res.status == 2:
        _RaiseFirstInfeasible(Av, cost, vlo, vhi, Ws, index, W_original)
    if res.status != 0:
        raise PlannerError(
            f"HiGHS failed on samples {index[0]}..{index[-1]} of the jet "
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


class _BasisWalk:
    """The fast path of `MinPropellantAllocation` (scaled units: variables v
    (nv,), minimise cost . v subject to Av v = w, vlo <= v <= vhi, per sample).

    Why this method.  Profiled on the rcs16 reference plan (12134 samples in
    two calls, 16 one-way jets), HiGHS took 232 block-diagonal programs (122
    first programs of up to 600 x 1600, 110 tie-break programs) and ~90 % of
    the 4-7 s, the rest building them.  But every sample is the same small
    program with another right-hand side: the wrench matrix A is constant in
    the base frame.  A basis is six variables B with independent columns of
    A, the others at a bound.  For a boxed program every basis is dual
    feasible once each nonbasic variable sits at the bound its reduced cost
    asks for (d_j > 0: lower, d_j < 0: upper), and none of that depends on w:
    the duals, the reduced costs, the nonbasic values x_N and the tableau
    inv(A_B) A belong to the basis, computed once for all samples (`_Add`).
    A sample is optimal at a basis when x_B = inv(A_B) (w - A_N x_N) is
    within the bounds.  Otherwise the dual simplex step (the most violated
    basic variable leaves to its bound, the ratio test picks the entering
    one) depends only on the basis, the leaving row and its direction: an
    edge of a table of bases, also computed once (`_Edges`).  A pivot of a
    sample is then one 6 x 6 matrix-vector product and a look-up, in numpy
    over all the samples at once; a plan's samples visit ~120 bases.  Each
    sample starts from the optimal basis of the seed before it in W (every
    SEED_STRIDE-th sample, walked first from one fixed basis): neighbouring
    samples of a smooth W(t) mostly need 0 or 1 pivots (from the fixed basis
    up to ~19).  Measured on that plan: 30-45 ms for both calls, the table
    built in the first (the LPs took 4-7 s).  Rejected: HiGHS point by
    point with warm starts (scipy's linprog takes no basis, and one call
    costs ~3 ms here: 35 s for 12000); one batched program (1.5-2.5 times
    the chunks, CHUNK_SAMPLES); an explicit solution of every basis, one per
    tile of the zonotope, C(nv, 6) of them (8008 for rcs16, 10^5 for 24
    two-way jets), where the walk meets only the bases W needs.

    Tie-break.  A reduced cost |d_j| <= _TIE_REDUCED_COST counts as zero, as
    in the first program's tie test, and then the tie-break cost's reduced
    cost d2_j decides the bound, so the basis is optimal for the cost
    c + eps c2, c2 = sum_j phi_j w_j |F_j|, for all small eps > 0 (ties
    within _TIE_REDUCED_COST); the ratio test is the lexicographic one of that
    cost.  That optimum is unique where the tie-broken one is (phi generic),
    so the start changes the walk, not the answer.  On rcs16 the reduced
    costs of the bases met are below 2e-14 (exact ties of its symmetry),
    8.67e-10 (a near-tie of its rounded geometry: a tie for both paths) or
    above 0.06.  A sample that does not end optimal within _MAX_PIVOTS
    pivots, meets a ratio test without a candidate (w outside the achievable
    set, or pivots below _PIVOT_TOL only) or an ill-conditioned basis is left
    to the linear programs.
    """

    def __init__(self, Av, cost, tie_cost, vlo, vhi):
        self.Av, self.cost, self.tie_cost = Av, cost, tie_cost
        self.vlo, self.vhi = vlo, vhi
        nv = Av.shape[1]
        self.movable = vhi > vlo
        self.ids = {}  # a basis's bytes (sorted) -> its id, its row below
        # The table, one row a basis (capacity doubled as it fills): basis
        # (6,), inv(A_B), x_B's bounds' midpoint, half range and the bounds,
        # shift = x_B - midpoint at w = 0, x_N (0 at the basic ones), d and d2 (the
        # reduced costs of the cost and the tie-break cost), at_hi, free
        # (nonbasic and not fixed), the tableau inv(A_B) A, valid (A_B well
        # conditioned) and the edges next[u, r, up]: the basis after row r of
        # basis u leaves to its lower (up = 0) or upper (up = 1) bound, -1 not
        # known yet, -2 none.
        self._fields = {
            "basis": ((6,), np.intp), "inv": ((6, 6), float), "mid": ((6,), float),
            "half": ((6,), float), "lo": ((6,), float), "hi": ((6,), float),
            "shift": ((6,), float), "x_N": ((nv,), float),
            "d": ((nv,), float), "d2": ((nv,), float), "at_hi": ((nv,), bool),
            "free": ((nv,), bool), "tableau": ((6, nv), float), "valid": ((), bool),
            "next": ((6, 2), np.intp)}
        for name, (shape, dtype) in self._fields.items():
            setattr(self, name, np.zeros((0,) + shape, dtype=dtype))
        # Six columns of A by QR with column pivoting: the seeds' start.
        _, _, order = scipy.linalg.qr(Av, mode="economic", pivoting=True)
        self.start = int(self._Add(np.sort(order[:6])[None, :])[0])

    def _Add(self, bases: np.ndarray) -> np.ndarray:
        """The ids of bases (k, 6) (rows sorted), adding the new ones."""
        ids = np.empty(len(bases), dtype=np.intp)
        new = []
        size = len(self.ids)
        for i, b in enumerate(bases):
            key = b.tobytes()
            u = self.ids.get(key)
            if u is None:
                u = self.ids[key] = len(self.ids)
                new.append(b)
            ids[i] = u
        if not new:
            return ids
        B = np.array(new)
        k, nv = len(B), self.Av.shape[1]
        AB = self.Av[:, B].transpose(1, 0, 2)  # (k, 6, 6)
        inv = np.zeros((k, 6, 6))
        try:
            inv[:] = np.linalg.inv(AB)
        except np.linalg.LinAlgError:  # a singular basis among them
            for i in range(k):
                try:
                    inv[i] = np.linalg.inv(AB[i])
                except np.linalg.LinAlgError:
                    inv[i] = np.inf
        # The condition number in the infinity norm.
        cond = np.abs(AB).sum(axis=2).max(axis=1) * np.abs(inv).sum(axis=2).max(axis=1)
        valid = cond < _MAX_BASIS_CONDITION  # (False for inf and nan)
        inv[~valid] = 0.0
        basic = np.zeros((k, nv), dtype=bool)
        basic[np.arange(k)[:, None], B] = True
        y = np.einsum("ki,kij->kj", self.cost[B], inv)
        y2 = np.einsum("ki,kij->kj", self.tie_cost[B], inv)
        d = np.where(basic, 0.0, self.cost - y @ self.Av)
        d2 = np.where(basic, 0.0, self.tie_cost - y2 @ self.Av)
        tied = np.abs(d) <= _TIE_REDUCED_COST
        d[tied] = 0.0
        free = ~basic & self.movable
        at_hi = free & ((d < 0) | (tied & (d2 < 0)))
        x_N = np.where(basic, 0.0, np.where(at_hi, self.vhi, self.vlo))
        tableau = inv @ self.Av  # (k, 6, nv)
        lo, hi = self.vlo[B], self.vhi[B]
        mid = 0.5 * (lo + hi)
        if size + k > len(self.valid):
            capacity = max(2 * len(self.valid), size + k, 64)
            for name, (shape, dtype) in self._fields.items():
                grown = np.full((capacity,) + shape, -1 if name == "next" else 0,
                                dtype=dtype)
                grown[:size] = getattr(self, name)[:size]
                setattr(self, name, grown)
        rows = slice(size, size + k)
        self.basis[rows], self.inv[rows], self.mid[rows] = B, inv, mid
        self.half[rows], self.lo[rows], self.hi[rows] = 0.5 * (hi - lo), lo, hi
        self.shift[rows] = -np.einsum("kij,kj->ki", tableau, x_N) - mid
        self.x_N[rows], self.d[rows], self.d2[rows] = x_N, d, d2
        self.at_hi[rows], self.free[rows] = at_hi, free
        self.tableau[rows], self.valid[rows] = tableau, valid
        return ids

    def _Edges(self, u, r, up) -> None:
        """Fills next[u, r, up] for the distinct edges (k,) given: the dual
        simplex ratio test, lexicographic in (cost, tie-break cost)."""
        g = self.tableau[u, r]  # (k, nv): row r of inv(A_B) A
        g = np.where(up[:, None] == 1, g, -g)
        # Moving the duals along the leaving row, a nonbasic variable's
        # reduced cost d_j - t g_j changes sign at t = d_j / g_j.
        candidate = self.free[u] & np.where(
            self.at_hi[u], g < -_PIVOT_TOL, g > _PIVOT_TOL)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(candidate, np.maximum(self.d[u] / g, 0.0), np.inf)
            t_min = t.min(axis=1)
            # Those the step leaves with a reduced cost within the tie
            # tolerance are tied on the cost: the tie-break cost's ratio decides.
            first = candidate & ((t - t_min[:, None]) * np.abs(g) <= _TIE_REDUCED_COST)
            t2 = np.where(first, self.d2[u] / g, np.inf)
        q = np.argmin(t2, axis=1)
        some = np.isfinite(t_min)
        B = self.basis[u]
        B[np.arange(len(u)), r] = q
        B.sort(axis=1)
        nxt = np.full(len(u), -2, dtype=np.intp)
        if some.any():
            ids = self._Add(B[some])
            nxt[some] = np.where(self.valid[ids], ids, -2)
        self.next[u, r, up] = nxt

    def Walk(self, Ws: np.ndarray, u: np.ndarray):
        """Walks every sample w (m, 6) from its basis u (m,) to its optimal
        one.  Returns the last basis of every sample (m,), its x_B minus the
        midpoint of x_B's bounds (m, 6) and solved (m,): False where the walk
        gave up (left to the linear programs)."""
        m = Ws.shape[0]
        u = u.copy()
        Z = np.zeros((m, 6))
        solved = np.zeros(m, dtype=bool)
        active = np.flatnonzero(self.valid[u])
        for _ in range(_MAX_PIVOTS + 1):
            if active.size == 0:
                break
            ua = u[active]
            w = Ws[active]
            inv = self.inv[ua]
            z = self.shift[ua]
            for j in range(6):
                z += inv[:, :, j] * w[:, j:j + 1]
            violation = np.abs(z) - self.half[ua]
            r = np.argmax(violation, axis=1)
            k = np.arange(active.size)
            done = violation[k, r] <= _FAST_PRIMAL_TOL
            if done.any():
                Z[active[done]] = z[done]
                solved[active[done]] = True
                go = ~done
                active, ua, r, z, k = active[go], ua[go], r[go], z[go], k[: go.sum()]
            up = (z[k, r] > 0).astype(np.intp)
            nxt = self.next[ua, r, up]
            unknown = nxt == -1
            if unknown.any():
                edge = np.unique((ua[unknown] * 6 + r[unknown]) * 2 + up[unknown])
                self._Edges(edge // 12, (edge // 2) % 6, edge % 2)
                nxt = self.next[ua, r, up]
            keep = nxt >= 0
            active = active[keep]
            u[active] = nxt[keep]
        return u, Z, solved

    def Vertices(self, Ws: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The variables v (m, nv) of every sample w (m, 6), solved (m,):
        False where the walk gave up (v = 0 there), and near (m,): a basic
        variable within the polish's first snap distance of a bound without
        being on it.  Seeds (every SEED_STRIDE-th sample) walk from the fixed
        start, the others from their seed's optimal basis."""
        m = Ws.shape[0]
        seeds = np.arange(0, m, SEED_STRIDE)
        last, _, ok = self.Walk(Ws[seeds], np.full(seeds.size, self.start))
        start = np.where(ok, last, self.start)[np.arange(m) // SEED_STRIDE]
        u, Z, solved = self.Walk(Ws, start)
        u = np.where(solved, u, self.start)
        # Basic variables just outside their bounds (by _FAST_PRIMAL_TOL) are
        # put on them.
        x_B = np.clip(Z + self.mid[u], self.lo[u], self.hi[u])
        gap = self.half[u] - np.abs(Z)  # distance to the nearer bound
        near = solved & ((gap > 0) & (gap <= _SNAPS[0])).any(axis=1)
        V = self.x_N[u]
        np.put_along_axis(V, self.basis[u], x_B, axis=1)
        V[~solved] = 0.0
        return V, solved, near


# The tables of bases of the last few layouts (`_WalkOf`), most recent last;
# a table grows as samples walk it, under the lock.
_WALKS: collections.OrderedDict = collections.OrderedDict()
_WALKS_LOCK = threading.Lock()
_WALKS_KEPT = 4


def _WalkOf(Av, cost, tie_cost, vlo, vhi) -> Optional[_BasisWalk]:
    """The `_BasisWalk` of a program (kept for the next call: a plan's
    allocations are several calls on one layout), None where the fast path
    does not apply (fewer than six variables, or A of rank < 6)."""
    if Av.shape[1] < 6:
        return None
    key = b"".join(np.ascontiguousarray(x).tobytes()
                   for x in (Av, cost, tie_cost, vlo, vhi)) + bytes(Av.shape)
    walk = _WALKS.get(key)
    if walk is None:
        walk = _BasisWalk(Av, cost, tie_cost, vlo, vhi)
        _WALKS[key] = walk
        while len(_WALKS) > _WALKS_KEPT:
            _WALKS.popitem(last=False)
    _WALKS.move_to_end(key)
    return walk if walk.valid[walk.start] else None


def _RaiseFirstInfeasible(Av, cost, vlo, vhi, Ws, index, W_original):
    """Raises InfeasibleError for the first infeasible sample of a chunk
    (index (m,): the samples' numbers in W_original, increasing)."""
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
    i = int(index[lo_i])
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
    for snap in _SNAPS:
        if todo.size == 0:
            break
        Fi = F[todo]
        at_lo = Fi - lo <= snap
        at_hi = hi - Fi <= snap
        at_zero = two_way[None, :] & (np.abs(Fi) <= snap)
        Fi = np.where(at_lo, lo, np.where(at_hi, hi, np.where(at_zero, 0.0, Fi)))
        free = ~(at_lo | at_hi | at_zero)
        # Least squares / minimum norm on each pattern's free columns: the
        # pseudo-inverse of A with the other columns zeroed, (nj, 6) with
        # zero rows there, all patterns in one batched call.
        patterns, which = _SameRows(free)
        P = np.linalg.pinv(A[None, :, :] * patterns[:, None, :]) * patterns[:, :, None]
        P = P[which]  # (m, nj, 6)
        Wi = W[todo]
        for _ in range(2):
            Fi += np.einsum("mjk,mk->mj", P, Wi - _Wrenches(A, Fi))
        Fi = np.clip(Fi, lo, hi)
        residual = np.linalg.norm(W[todo] - Fi @ A.T, axis=1)
        ok = residual <= target[todo]
        # Taken where it meets the target (even if the LP's own point did, so
        # that the jets at a bound are at it exactly), or is at least closer.
        take = ok | (residual < np.linalg.norm(W[todo] - F[todo] @ A.T, axis=1))
        F[todo[take]] = Fi[take]
        todo = todo[~ok]
    return F


def _SameRows(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct rows (k, n) of a boolean matrix (m, n) and, for each of
    its rows, which one it is (m,)."""
    if mask.shape[1] <= 62:  # each row as one integer (np.unique(axis=0) sorts rows)
        key = mask.astype(np.int64) @ (np.int64(1) << np.arange(mask.shape[1]))
        _, first, which = np.unique(key, return_index=True, return_inverse=True)
        return mask[first], which.ravel()
    patterns, which = np.unique(mask, axis=0, return_inverse=True)
    return patterns, which.ravel()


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
    # Constant cubics (a jet held at a limit or off: most of a plan's) are
    # |c0|, which is what the general path below returns for them exactly.
    constant = (c[:, 1] == 0.0) & (c[:, 2] == 0.0) & (c[:, 3] == 0.0) & np.isfinite(c[:, 0])
    if constant.any():
        total = np.abs(c[:, 0])
        if not constant.all():
            total[~constant] = AbsCubicIntegrals(c[~constant])
        return total.reshape(shape)
    n = c.shape[0]
    magnitude = np.abs(c)
    scale = np.maximum(np.maximum(magnitude[:, 0], magnitude[:, 1]),
                       np.maximum(magnitude[:, 2], magnitude[:, 3]))
    scale = np.where(scale > 0, scale, 1.0)
    cn = c / scale[:, None]
    cubic = np.abs(cn[:, 3]) > 1e-13
    quad = ~cubic & (np.abs(cn[:, 2]) > 1e-13)
    flat = ~cubic & ~quad
    if flat.any():
        total = np.empty(n)
        total[flat] = _AbsFlatIntegrals(cn[flat]) * scale[flat]
        if not flat.all():
            total[~flat] = AbsCubicIntegrals(c[~flat])
        return total.reshape(shape)
    # Candidate split points (n, 3), NaN where none.
    split = np.full((n, 3), np.nan)
    if cubic.any():
        a = cn[cubic]
        comp = np.zeros((a.shape[0], 3, 3))
        comp[:, 1, 0] = 1.0
        comp[:, 2, 1] = 1.0
        comp[:, :, 2] = -a[:, :3] / a[:, 3:4]
        roots = np.linalg.eigvals(comp)
        real = np.abs(roots.imag) <= 1e-6 * (1 + np.abs(roots.real))
        split[cubic] = np.where(real, roots.real, np.nan)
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
    a = cn[np.nonzero(near)[0]]  # the cubic of each candidate
    r = split[near]
    r = _NewtonPolish(a, r)
    split = np.full((n, 3), np.nan)
    split[near] = np.where((r > 0) & (r < 1), r, np.nan)
    # Pieces [0, s1, s2, s3, 1] (sorted, NaN = absent, replaced by 1; the
    # three sorted by min and max).
    s1, s2, s3 = np.where(np.isnan(split), 1.0, split).T
    low, high = np.minimum(s1, s2), np.maximum(s1, s2)
    k = np.empty((n, 5))
    k[:, 0], k[:, 4] = 0.0, 1.0
    k[:, 1], k[:, 3] = np.minimum(low, s3), np.maximum(high, s3)
    k[:, 2] = np.maximum(low, np.minimum(high, s3))
    P = k * (cn[:, [0]] + k * (cn[:, [1]] / 2 + k * (cn[:, [2]] / 3 + k * cn[:, [3]] / 4)))
    total = np.abs(np.diff(P, axis=1)).sum(axis=1) * scale
    return total.reshape(shape)


def _NewtonPolish(a: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Roots r (m,) of the cubics a (m, 4) (coefficients r^0..r^3) after
    three Newton steps (a step of 0.1 or more is not taken)."""
    for _ in range(3):
        p = a[:, 0] + r * (a[:, 1] + r * (a[:, 2] + r * a[:, 3]))
        dp = a[:, 1] + r * (2 * a[:, 2] + r * 3 * a[:, 3])
        with np.errstate(divide="ignore", invalid="ignore"):
            step = np.where(dp != 0, p / dp, 0.0)
        r = np.where(np.abs(step) < 0.1, r - step, r)
    return r


def _AbsFlatIntegrals(cn: np.ndarray) -> np.ndarray:
    """`AbsCubicIntegrals` of normalised cubics cn (n, 4) of degree one to
    1e-13 (a jet's straight piece: most of the rest of a plan's), (n,): at
    most one split, at -c0 / c1 polished on the cubic; the general path's
    arithmetic on its one candidate (its other pieces are empty), so the
    same numbers."""
    c0, c1, c2, c3 = cn.T
    with np.errstate(divide="ignore", invalid="ignore"):
        split = np.where(c1 != 0, -c0 / c1, np.nan)
    near = (split > -0.5) & (split < 1.5)
    a = cn[near]
    r = split[near]
    r = _NewtonPolish(a, r)
    split = np.full(len(cn), np.nan)
    split[near] = np.where((r > 0) & (r < 1), r, np.nan)
    inside = ~np.isnan(split)

    def P(k):  # the antiderivative, as in AbsCubicIntegrals
        return k * (c0 + k * (c1 / 2 + k * (c2 / 3 + k * c3 / 4)))

    P0, P1 = P(0.0), P(1.0)
    Ps = P(np.where(inside, split, 1.0))
    return np.where(inside, np.abs(Ps - P0) + np.abs(P1 - Ps), np.abs(P1 - P0))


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
