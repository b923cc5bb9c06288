"""A reaction control system: the jets, the base wrenches they can make, and
the rows that limit a plan.

A jet j pushes along its unit direction with a force F_j in [lower_j,
upper_j] (one-way: lower_j = 0; two-way: lower_j < 0).  The base wrench
[M; F] about the base centre of mass, in B, is W = A F with the allocation
A (6, nj).  A plan may use any jet forces within their limits that produce
the wrench it needs, so the wrenches a plan may ask for are the zonotope

    Z = { A F : lower <= F <= upper }.

Its facets are a fixed set of linear rows for a layout: every 5 jets whose
wrench directions span a hyperplane give a normal c (orthogonal to them),
and on that normal Z spans

    sum_j min(d_j lower_j, d_j upper_j) <= c . W <= sum_j max(d_j lower_j, d_j upper_j),
    d_j = c . a_j.

W lies in Z exactly when it satisfies every facet row (a zonotope is the
intersection of its facets' slabs), so these rows replace the pseudo-inverse
rows of the paper without losing any wrench the jets can make.  Each normal
is scaled so that max_j |d_j| = 1: a row's value is in newtons of the
strongest jet on it.  For the paper's six two-way jets the facets are exactly
its twelve limits |(A^-1 W)_i| <= F_max (one row with two sides a jet).

No well-kept library enumerates zonotope facets for us (scipy's ConvexHull
in 6-D would need the 2^nj vertices), so `Facets` does it directly: one
batched SVD for all 5-subsets, then de-duplication of the normals.

`JetSet.CheckHolds` refuses a layout (or a set of failed jets) with zero on
or outside Z's boundary, naming a wrench direction the jets cannot make.
The plan's jet forces are allocated afterwards, minimising propellant
(`JetSet.Allocate`, `spacebot.system.allocation`).
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
from typing import Optional, Sequence

import numpy as np

from spacebot.core.errors import ConfigError
from spacebot.core.limits import NearRows
from spacebot.system.allocation import IspOrNone, MinPropellantAllocation, PropellantWeights

# Relative tolerances: a subset of 5 wrench directions spans a hyperplane when
# its 5th singular value exceeds this fraction of its 1st; two normals are the
# same facet when they agree to this (after scaling).
_RANK_RTOL = 1e-9
_SAME_NORMAL = 1e-9
# Zero must lie this far inside every facet (relative to the facet's span).
_HOLD_RTOL = 1e-9
# How far outside the achievable set a planned wrench may be and still be
# allocated (drawn back onto it): above the planners' 1e-9.
_PLAN_SLACK = 1e-8
WRENCH_AXES = ("M_x", "M_y", "M_z", "F_x", "F_y", "F_z")


@dataclasses.dataclass(frozen=True)
class WrenchFacets:
    """The facet rows of a zonotope of base wrenches.

    normals: (R, 6) rows c on W = [M; F];  lower, upper: (R,) bounds of c . W
    [N];  coefficients: (R, nj) d = c . a_j, the jets' share in each row;
    names: (R,) the jets at a limit on the facet, joined by "+".
    """

    normals: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    coefficients: np.ndarray
    names: list

    @property
    def num_rows(self) -> int:
        return self.normals.shape[0]


@dataclasses.dataclass(frozen=True, eq=False)
class JetSet:
    """The jets of a spacecraft, as planned: names, allocation, limits.

    allocation: (6, nj) base wrench [M; F] about the base centre of mass, in B,
    of unit jet forces.  lower, upper: (nj,) force limits [N] (a failed jet:
    0, 0).  isp_s: (nj,) specific impulses [s] (nan: not given);
    min_on_time_s: (nj,) [s].  failed: names of the jets planned at zero.
    """

    names: tuple
    allocation: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    isp_s: np.ndarray
    min_on_time_s: np.ndarray
    failed: tuple = ()
    source: str = ""
    # Jets stuck fully open (names): each pushes its largest force, always
    # (limits max, max); the rest must counter it (`WithStuck`).
    stuck: tuple = ()

    @property
    def num_jets(self) -> int:
        return len(self.names)

    @property
    def one_way(self) -> np.ndarray:
        """(nj,) True for a jet that only pushes (lower = 0)."""
        return self.lower >= 0

    @property
    def active(self) -> np.ndarray:
        """(nj,) True for a jet with a non-zero range (not failed)."""
        return (self.upper - self.lower) > 0

    @property
    def has_isp(self) -> bool:
        return bool(np.all(np.isfinite(self.isp_s)))

    def WithForceLimit(self, force_N: Optional[float]) -> "JetSet":
        """Every working jet at one force limit [N]: one-way jets [0, F], two-way
        jets [-F, F]; failed jets stay at zero.  None: unchanged."""
        if force_N is None:
            return self
        act = self.active
        lower = np.where(act & ~self.one_way, -force_N, 0.0)
        upper = np.where(act, force_N, 0.0)
        return dataclasses.replace(self, lower=lower, upper=upper)

    def WithFailed(self, failed: Sequence[str]) -> "JetSet":
        """The set with the named jets giving no force (limits 0, 0).

        Raises ConfigError for an unknown name, and when the working jets
        cannot hold the base (naming the wrench direction lost).
        """
        failed = tuple(dict.fromkeys(str(n).strip() for n in failed if str(n).strip()))
        if not failed:
            return self
        unknown = [n for n in failed if n not in self.names]
        if unknown:
            raise ConfigError(
                f"--failed-jets: no jet named {unknown[0]!r}; the jets are "
                f"{', '.join(self.names)}"
            )
        out = self._failing(failed)
        out.CheckHolds(f"with {', '.join(out.failed)} failed")
        return out

    def WithStuck(self, stuck: Sequence[str]) -> "JetSet":
        """The set with the named jets stuck fully open: each gives its largest
        force along its direction, always (limits max, max: a constant wrench
        the others must counter, which shifts every facet's bounds).

        Raises ConfigError for an unknown or already failed name, and when the
        rest cannot counter the stuck jets and still hold the base (naming
        the wrench direction they cannot make).
        """
        stuck = self.WorkingJets(stuck)
        if not stuck:
            return self
        mask = np.array([n in stuck for n in self.names])
        out = dataclasses.replace(
            self, lower=np.where(mask, self.upper, self.lower),
            upper=np.where(mask, self.upper, self.upper),
            stuck=tuple(n for n in self.names if n in stuck or n in self.stuck))
        out.CheckHolds(f"with {', '.join(out.stuck)} stuck open")
        return out

    def WorkingJets(self, names: Sequence[str], flag: str = "--jet-fails") -> tuple:
        """names (stripped, once each) after checking that each is a jet that
        has not failed or stuck already (ConfigError naming flag)."""
        names = tuple(dict.fromkeys(str(n).strip() for n in names if str(n).strip()))
        for name in names:
            if name not in self.names:
                raise ConfigError(f"{flag}: no jet named {name!r}; the jets are "
                                  f"{', '.join(self.names)}")
            if name in self.failed or name in self.stuck:
                how = "stuck open" if name in self.stuck else "failed (--failed-jets)"
                raise ConfigError(f"{flag}: jet {name} has already {how}")
        return names

    @property
    def stuck_wrench(self) -> np.ndarray:
        """(6,) the base wrench [M; F] the stuck-open jets make (zero: none)."""
        fixed = np.array([n in self.stuck for n in self.names])
        return self.allocation[:, fixed] @ self.upper[fixed]

    def _failing(self, failed: Sequence[str]) -> "JetSet":
        mask = np.array([n in failed for n in self.names])
        return dataclasses.replace(
            self, lower=np.where(mask, 0.0, self.lower),
            upper=np.where(mask, 0.0, self.upper),
            failed=tuple(n for n in self.names if n in failed or n in self.failed),
        )

    def Facets(self) -> WrenchFacets:
        """The facet rows of the achievable base wrenches (`WrenchFacets`),
        computed once a set."""
        cached = self.__dict__.get("_facets")
        if cached is None:
            cached = self._facets_now()
            object.__setattr__(self, "_facets", cached)
        return cached

    def _facets_now(self) -> WrenchFacets:
        act = self.active
        normals = _facet_normals(_key(self.allocation[:, act]))
        A = self.allocation
        d = normals @ A
        d[:, ~act] = 0.0
        d[np.abs(d) < 1e-12] = 0.0
        # A stuck-open jet's constant wrench shifts every facet's bounds.
        shift = normals @ self.stuck_wrench
        lower = np.minimum(d * self.lower, d * self.upper).sum(axis=1) + shift
        upper = np.maximum(d * self.lower, d * self.upper).sum(axis=1) + shift
        names = ["+".join(self.names[j] for j in np.flatnonzero(row)) for row in d]
        return WrenchFacets(normals, lower, upper, d, names)

    def CheckHolds(self, context: str = "") -> None:
        """Raises ConfigError unless the jets can make a base wrench in every
        direction (zero strictly inside the achievable set), naming a
        direction they cannot make."""
        where = f"{self.source}: jets" if self.source else "jets"
        if context:
            where += f" ({context})"
        act = self.active
        A = self.allocation[:, act]
        rank = np.linalg.matrix_rank(A, tol=1e-9) if A.size else 0
        if rank < 6:
            direction = np.linalg.svd(A.T if A.size else np.zeros((1, 6)))[2][-1]
            raise ConfigError(
                f"{where}: the working jets span only {rank} of the 6 base wrench "
                f"directions: no wrench along {_direction_text(direction)} can be "
                "made, so they cannot hold the base"
            )
        facets = self.Facets()
        span = facets.upper - facets.lower
        for sign, bound in ((1.0, facets.upper), (-1.0, -facets.lower)):
            bad = np.flatnonzero(bound <= _HOLD_RTOL * span)
            if bad.size:
                direction = sign * facets.normals[bad[0]]
                raise ConfigError(
                    f"{where}: no wrench along {_direction_text(direction)} can be "
                    "made (one-way jets push only one way), so they cannot hold "
                    "the base"
                )

    @property
    def linear_allocation(self) -> bool:
        """True when the allocation is a fixed linear map of the wrench: six
        two-way working jets (A^-1 W)."""
        act = self.active
        return bool(act.sum() == 6 and not np.any(self.one_way[act]))

    def Allocate(self, W: np.ndarray, saturate: bool = False) -> np.ndarray:
        """Jet forces (M, nj) [N] that make the base wrenches W (M, 6) at the
        least propellant (`spacebot.system.allocation.MinPropellantAllocation`).

        For six two-way working jets the allocation is unique: A^-1 W.
        saturate: a wrench outside the achievable set (a plan braking over its
        limits, `spacebot.planning.resume`) is first scaled back onto its
        boundary, towards zero, so that the jets saturate (else refused).
        """
        W = np.atleast_2d(np.asarray(W, dtype=float))
        if saturate:
            facets = self.Facets()
            value = W @ facets.normals.T
            use = np.maximum(value / facets.upper, value / facets.lower).max(axis=1)
            W = W / np.maximum(use, 1.0)[:, None]
        act = self.active
        if self.linear_allocation:
            # The working jets make the wrench less the stuck-open jets' own.
            F = np.zeros((W.shape[0], self.num_jets))
            F[:, act] = np.linalg.solve(self.allocation[:, act],
                                        (W - self.stuck_wrench).T).T
            stuck = np.array([n in self.stuck for n in self.names])
            F[:, stuck] = self.upper[stuck]
            return F
        weights = PropellantWeights(IspOrNone(self.isp_s))
        facets = self.Facets()

        def DrawBack(W: np.ndarray) -> np.ndarray:
            # A plan keeps the facets to its planners' tolerance (1 + 1e-9): a
            # wrench that far outside the set is drawn back onto it (a change
            # of at most 1e-8 of the wrench), so that the allocation exists.
            # Only the wrenches the allocation's fast path cannot allocate get
            # here (the others are inside the set, to 1e-12), which saves the
            # facet rows' product with every wrench.
            value = W @ facets.normals.T
            use = np.maximum(value / facets.upper, value / facets.lower).max(axis=1)
            over = (use > 1.0) & (use <= 1.0 + _PLAN_SLACK)
            return np.where(over[:, None], W / np.where(over, use, 1.0)[:, None], W)

        F = MinPropellantAllocation(self.allocation, self.lower, self.upper, weights, W,
                                    draw_back=DrawBack)
        # Rounding must not leave a one-way jet pulling (by 1e-15 N).
        return np.clip(F, self.lower, self.upper)

    def PseudoInverseForces(self, W: np.ndarray) -> np.ndarray:
        """The paper's allocation pinv(A) W (M, nj) of the working jets (for
        comparison: it ignores the jets' limits and one-way jets)."""
        act = self.active
        F = np.zeros((np.atleast_2d(W).shape[0], self.num_jets))
        F[:, act] = np.atleast_2d(W) @ np.linalg.pinv(self.allocation[:, act]).T
        return F


# Layouts with more facet rows than this keep, along a path, only the rows
# that come near binding there (`NearFacets`).
PRUNE_ABOVE = 48
# A facet within this fraction of binding somewhere on the path is kept.
NEAR_MARGIN = 0.003
# Directions in the (S'', S'^2) half-plane and grid-point stride of the test.
_DIRECTIONS = 17
_STRIDE = 16


def NearFacets(jets: JetSet, wrench_m: np.ndarray, wrench_b: np.ndarray,
               margin: float = NEAR_MARGIN) -> np.ndarray:
    """Indices of the facets (of `JetSet.Facets`) that come within margin of
    binding along a path: sorted (R',).

    wrench_m, wrench_b: (N, 6) the base wrench per unit S'' and per unit
    S'^2 at the grid points.  At grid point k the wrenches a plan may ask for
    are W = wrench_m u + wrench_b x (x = S'^2 >= 0): a half-plane through
    the zonotope, cut by the facets to a polygon.  Along every direction
    (u, x) = (cos t, sin t), t in [0, pi], the facet met first is the one of
    the largest c.W / bound; every facet within margin of that largest value
    is kept (at every _STRIDE-th grid point and the last, _DIRECTIONS
    directions).  A kept subset can miss a row that binds elsewhere: the
    planners check a plan against every facet and plan again with the rows
    it breaks (`spacebot.planning.active_rows`), so this only saves time.
    """
    facets = jets.Facets()
    points = np.unique(np.r_[np.arange(0, len(wrench_m), _STRIDE), len(wrench_m) - 1])
    # The facets' rows on (S'', S'^2) there, tested in single precision
    # (NEAR_MARGIN is far above its rounding, 6e-8; upper > 0 > lower:
    # `CheckHolds`).
    near = NearRows(wrench_m[points] @ facets.normals.T,
                    wrench_b[points] @ facets.normals.T, facets.lower, facets.upper,
                    _DIRECTIONS, margin, dtype=np.float32)
    return np.flatnonzero(near.any(axis=0))


def MakeJetSet(config, allocation: np.ndarray, source: str = "") -> JetSet:
    """The `JetSet` of a system file's jets (`spacebot.config.system.JetConfig`)."""
    jets = config.jets
    return JetSet(
        names=tuple(j.name for j in jets),
        allocation=np.asarray(allocation, dtype=float),
        lower=np.array([j.min_force_N for j in jets], dtype=float),
        upper=np.array([j.max_force_N for j in jets], dtype=float),
        isp_s=np.array([np.nan if j.isp_s is None else j.isp_s for j in jets],
                       dtype=float),
        min_on_time_s=np.array([j.min_on_time_s for j in jets], dtype=float),
        source=source,
    )


def ParseFailedJets(text: "str | Sequence[str] | None") -> tuple:
    """`--failed-jets NAME[,NAME...]` as a tuple of names (empty: none)."""
    if text is None:
        return ()
    if isinstance(text, str):
        text = text.split(",")
    names = tuple(n.strip() for n in text if n and n.strip())
    return names


def _direction_text(direction: np.ndarray) -> str:
    d = direction / np.max(np.abs(direction))
    parts = [f"{v:+.3g} {axis}" for v, axis in zip(d, WRENCH_AXES) if abs(v) > 1e-9]
    return "[" + ", ".join(parts) + "] (base wrench [M; F] about its centre of mass, in B)"


class _ArrayKey:
    """A hashable wrapper of an allocation matrix, for the facet cache."""

    def __init__(self, a: np.ndarray):
        self.a = np.ascontiguousarray(a, dtype=float)
        self._hash = hash((self.a.shape, self.a.tobytes()))

    def __hash__(self):
        return self._hash

    def __eq__(self, other):
        return self.a.shape == other.a.shape and np.array_equal(self.a, other.a)


def _key(a: np.ndarray) -> _ArrayKey:
    return _ArrayKey(a)


@functools.lru_cache(maxsize=64)
def _facet_normals(key: _ArrayKey) -> np.ndarray:
    """The distinct facet normals (R, 6) of the zonotope generated by the
    columns of key.a (6, n), each scaled so max_j |c . a_j| = 1 with the
    largest coefficient positive, in order of the first jet on them."""
    A = key.a
    n = A.shape[1]
    if n < 5:
        return np.zeros((0, 6))
    if n == 6 and np.linalg.matrix_rank(A, tol=1e-9) == 6:
        # Six independent jets: the facets are the rows of A^-1 (c . a_j =
        # delta_ij), computed as the paper's allocation is.
        out = np.linalg.inv(A)
        out.flags.writeable = False
        return out
    subsets = np.array(list(itertools.combinations(range(n), 5)), dtype=np.intp)
    normals = []
    # Batches keep the (batch, 5, 6) SVD inputs small for large layouts.
    for start in range(0, len(subsets), 20000):
        block = subsets[start:start + 20000]
        M = np.transpose(A[:, block], (1, 2, 0))  # (b, 5, 6): rows a_j^T
        _, sv, vt = np.linalg.svd(M)
        ok = sv[:, 4] > _RANK_RTOL * sv[:, 0]
        normals.append(vt[ok, 5, :])
    c = np.vstack(normals) if normals else np.zeros((0, 6))
    d = c @ A
    big = np.argmax(np.abs(d) * (1 + 1e-12 * np.arange(n)[::-1]), axis=1)
    scale = d[np.arange(len(c)), big]
    c = c / scale[:, None]
    # De-duplicate: equal normals up to rounding.
    rounded = np.round(c / _SAME_NORMAL) * _SAME_NORMAL
    _, first = np.unique(rounded, axis=0, return_index=True)
    c = c[np.sort(first)]
    d = c @ A
    d[np.abs(d) < 1e-12] = 0.0
    # Order: by the jets on each facet (lexicographic in file order).
    on = np.abs(d) > 0
    order = sorted(range(len(c)), key=lambda r: tuple(np.flatnonzero(on[r])))
    out = c[order]
    out.flags.writeable = False  # shared by every JetSet of this geometry
    return out
