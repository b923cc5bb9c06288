"""Planning on the jet rows that bind, for layouts with many facets.

A redundant layout has many facet rows (the 16-jet layout shipped in
``models/``: 1070; 12 jets in general position: 792), but along one path only
a few come near binding, and every planner's cost grows with the row count.
So a path keeps the facets near binding on it (`spacebot.system.jets.NearFacets`),
and `SolveOnActiveRows` checks the plan made on them against every facet,
at both ends of every interval (and inside the intervals when the plan holds
its limits there), adding any facet it breaks and planning again
(constraint generation):

* a plan on fewer rows is at least as fast as the optimum on all of them,
* the final plan keeps every facet,

so it is the optimum on all rows, exactly (to the planners' tolerance), in
the planner's own discrete model: at both ends of every interval, and
inside the intervals when the plan holds its limits there.  Sizing's cone
program keeps the path's facets only; its answer is confirmed by the
switching-point planner (`spacebot.sizing.solve.PolishUp`), which checks them
all.
"""

from __future__ import annotations

import dataclasses
import logging
from typing import Callable

import numpy as np

from spacebot.core.errors import PlannerError, SpacebotError
from spacebot.core.limits import JET, NearRows
from spacebot.planning.cubics import CubicExtremes, CubicRange, CubicsThrough
from spacebot.planning.limit_curve import LimitCurve
from spacebot.planning.plan import Plan
from spacebot.planning.problem import PathProblem

_logger = logging.getLogger(__name__)

# A facet the plan uses above 1 + this joins the rows.
_TOLERANCE = 1e-9
_MAX_ROUNDS = 50


def SolveOnActiveRows(problem: PathProblem, solve: Callable[[PathProblem], Plan],
                      inside_intervals: bool = False) -> Plan:
    """solve(problem), planned again with every jet facet the plan breaks
    until it breaks none (module text).  The plan's problem is problem with
    the facets it was made with (a superset of problem's kept ones).

    inside_intervals: check inside every interval too (solve holds the
    limits there); False: at both ends of every interval.
    """
    plan = solve(problem)
    dyn = problem.dynamics
    if dyn.jet_facets is None or dyn.num_jet_rows == 0:
        return plan
    facets = np.asarray(dyn.jet_facets)
    for rounds in range(1, _MAX_ROUNDS + 1):
        broken = _BrokenFacets(plan, inside_intervals, skip=facets)
        _logger.info("jet facets: %d of %d kept, %d more broken (round %d)",
                     facets.size, dyn.jets.Facets().num_rows, broken.size, rounds)
        if broken.size == 0:
            plan.diagnostics.active_rows = int(facets.size)
            return plan
        facets = np.union1d(facets, broken)
        problem = problem.WithJetFacets(facets)
        plan = solve(problem)
    raise PlannerError(
        f"the plan kept breaking jet facets after {_MAX_ROUNDS} rounds of adding "
        f"them ({facets.size} of {dyn.jets.Facets().num_rows} kept); use more grid "
        "points")


# Consecutive samples screened together by `_NearFacetUse` (measured on the
# 16-jet plan's 1998 wrenches x 1035 facets: 8 -> 4.5 ms, 16 -> 4.0, 32 -> 6.4,
# against 14-21 ms for every pair in single precision).
_SCREEN_BLOCK = 16


def _NearFacetUse(W: np.ndarray, facets, among: np.ndarray):
    """The (sample, facet) pairs (i (P,), j (P,) into `among`, in row-major
    order) where the demand over capability of the facets `among` at the
    wrenches W (M, 6) may exceed 0.999, with that use exactly (P,), on the
    side of its value (upper > 0 > lower: `JetSet.CheckHolds`).

    The samples follow the path, so consecutive ones lie close: in a block
    of `_SCREEN_BLOCK` with centre c and radius r, n . W <= n . c + |n| r, so
    only the facets a block's ball can bring within 0.999 of a limit are
    tried on its samples (a bound exact up to rounding at the 0.999 screen,
    far below the 1 + 1e-9 the caller asks for: the same pairs as trying
    all, measured).
    """
    normals = facets.normals[among]
    upper, lower = facets.upper[among], facets.lower[among]
    M, B = len(W), _SCREEN_BLOCK
    blocks = -(-M // B)
    padded = np.concatenate([W, np.repeat(W[-1:], blocks * B - M, axis=0)])
    padded = padded.reshape(blocks, B, 6)
    centres = padded.mean(axis=1)
    # (1 + 1e-9): the radius rounded up, far below the 1e-3 margin.
    radii = np.sqrt(((padded - centres[:, None, :]) ** 2).sum(axis=2)).max(axis=1)
    reach = (radii * (1 + 1e-9))[:, None] * np.sqrt((normals ** 2).sum(axis=1))[None, :]
    centre_value = centres @ normals.T
    # use > 0.999 is value > 0.999 upper or value < 0.999 lower (upper > 0 >
    # lower): two comparisons instead of two products and their maximum.
    block, j = np.nonzero((centre_value + reach > 0.999 * upper)
                          | (centre_value - reach < 0.999 * lower))
    i = (block[:, None] * B + np.arange(B)).ravel()
    j = np.repeat(j, B)
    inside = i < M
    i, j = i[inside], j[inside]
    value = np.einsum("mk,mk->m", W[i], normals[j])
    near = (value > 0.999 * upper[j]) | (value < 0.999 * lower[j])
    i, j, value = i[near], j[near], value[near]
    order = np.lexsort((j, i))
    i, j, value = i[order], j[order], value[order]
    return i, j, np.maximum(value / upper[j], value / lower[j])


def _BrokenFacets(plan: Plan, inside_intervals: bool,
                  skip: np.ndarray = np.zeros(0, dtype=np.intp)) -> np.ndarray:
    """Indices of the jets' facets (of `JetSet.Facets`, but those in skip,
    which the plan was made with) that the plan's
    base wrench breaks: at the interval ends, and with inside_intervals
    where a cubic through an interval's four samples can reach a facet
    (`spacebot.planning.cubics.CubicRange`), at the cubic's extremes
    (`CubicExtremes`).  At each interval the most broken facet."""
    dyn = plan.problem.dynamics
    facets = dyn.jets.Facets()
    among = np.setdiff1d(np.arange(facets.num_rows), skip)
    if among.size == 0:
        return among
    if not inside_intervals:
        # Both ends of every interval, from the grid's forces alone.
        a = plan.sddot[:, None]
        ends = np.stack([dyn.forces_m[:-1, :6] * a + dyn.forces_b[:-1, :6]
                         * (plan.sdot[:-1, None] ** 2),
                         dyn.forces_m[1:, :6] * a + dyn.forces_b[1:, :6]
                         * (plan.sdot[1:, None] ** 2)], axis=1)  # (n, 2, 6)
        i, j, use = _NearFacetUse(ends.reshape(-1, 6), facets, among)
        broken = use > 1.0 + _TOLERANCE
        if not broken.any():
            return among[:0]
        interval, j, use = i[broken] // 2, j[broken], use[broken]
        # The most broken facet of each interval.
        order = np.lexsort((-use, interval))
        first = np.r_[True, np.diff(interval[order]) != 0]
        return among[np.unique(j[order][first])]
    values, _ = plan.IntervalForces()  # (n, 4, nF)
    upper, lower = facets.upper[among], facets.lower[among]
    samples = values[..., :6] @ facets.normals[among].T  # (n, 4, R')
    use = np.maximum(samples * (1.0 / upper), samples * (1.0 / lower)).max(axis=1)
    high, low = CubicRange(samples)
    i, j = np.nonzero((high > upper) | (low < lower))
    if i.size:
        peak_high, peak_low = CubicExtremes(
            CubicsThrough(samples[i, :, j][..., None])[..., 0])
        use[i, j] = np.maximum.reduce([use[i, j], peak_high / upper[j],
                                       peak_low / lower[j]])
    rows = np.flatnonzero(use.max(axis=1) > 1.0 + _TOLERANCE)
    return among[np.unique(np.argmax(use[rows], axis=1))]


# Jet rows kept at a grid point: within this fraction of the first one met
# along some direction of the (S'', S'^2) half-plane there.
_POINT_MARGIN = 1e-3
_POINT_DIRECTIONS = 65
# The padding rows' limits are the first kept row's times this.
_PAD_SLACK = 1e6


def PlanOnCompactRows(problem: PathProblem, solve: Callable[[PathProblem], Plan]
                      ) -> Plan:
    """solve on the rows near binding at each grid point, the plan then
    attached to problem.

    A planner's rows need not be the same limit in one column at every grid
    point: each column at each point is just one constraint there (the
    interval constraints pair a point's rows with its own S'' and S'^2
    only).  So at every grid point the jet rows near binding there (along
    _POINT_DIRECTIONS directions of the (S'', S'^2) half-plane, within
    _POINT_MARGIN of the first met) are packed into the fewest columns,
    padded by a kept row with its limits a million times wider (never
    binding);
    the other groups' rows are kept whole.  The Limit Curve and the sweeps
    cost the row count (the pairs its square), so this pays when a layout
    keeps many facets: the 16-jet layout keeps about 35 on the reference
    path, of which 6 to 12 bound the polygon at any one grid point.  The
    plan is checked against every row of problem on both sides of every
    grid point, and a row it breaks joins at that point for another round,
    so the result is exact.  Errors are reported from the full rows.
    """
    dyn = problem.dynamics
    jet = np.array([g == JET for g in dyn.row_groups])
    cols = np.flatnonzero(jet)
    if dyn.jet_facets is None or cols.size <= 6:
        return solve(problem)
    near = NearRows(dyn.m[:, cols], dyn.b[:, cols], dyn.lower[:, cols],
                    dyn.upper[:, cols], _POINT_DIRECTIONS, _POINT_MARGIN)
    others = np.flatnonzero(~jet)
    rows = np.arange(dyn.num_points)[:, None]
    for rounds in range(1, _MAX_ROUNDS + 1):
        width = int(near.sum(axis=1).max())
        if width >= 0.8 * cols.size:
            return solve(problem)  # nothing to gain
        # Column c of point k: the c-th kept jet row there; past the count,
        # the first kept row with its limits a million times wider (a
        # constraint that never binds; finite, unlike an infinite limit).
        order = np.argsort(~near, axis=1, kind="stable")[:, :width]
        count = near.sum(axis=1)
        pad = np.arange(width)[None, :] >= count[:, None]
        order = np.where(pad, order[:, :1], order)
        column_of = np.hstack([cols[order], np.tile(others, (dyn.num_points, 1))])
        arrays = {n: getattr(dyn, n)[rows, column_of] for n in
                  ("m", "b", "lower", "upper", "lower_slope", "upper_slope")}
        slack = np.hstack([pad, np.zeros((dyn.num_points, others.size), dtype=bool)])
        for n in ("lower", "upper"):
            arrays[n] = np.where(slack, _PAD_SLACK * arrays[n], arrays[n])
        compact = dataclasses.replace(
            dyn, **arrays, limit_names=[f"row {c}" for c in range(column_of.shape[1])])
        try:
            plan = solve(dataclasses.replace(problem, dynamics=compact))
        except SpacebotError:
            return solve(problem)  # the same failure, named by the full rows
        out = Plan.FromSpeeds(problem, plan.sdot, plan.method, plan.status,
                              plan.diagnostics)
        # A row left out where it binds joins there, and the path is planned
        # again: the plan keeps every row of problem on both sides of every
        # grid point.
        broken = (out.LimitUse()[:, cols] > 1.0 + _TOLERANCE) & ~near
        if not broken.any():
            break
        if rounds == _MAX_ROUNDS:
            return solve(problem)  # on every row
        near |= broken
    curve = out.diagnostics.limit_curve
    if curve is not None:
        out.diagnostics.limit_curve = _RenamedCurve(curve, column_of, dyn)
    return out


def _RenamedCurve(curve: LimitCurve, column_of: np.ndarray, dyn) -> LimitCurve:
    """curve of compacted interval rows, its binding indices mapped back to
    the full interval rows (`IntervalConstraints`: K rows at the point, K at
    the next, then the first-order bounds)."""
    N, width = column_of.shape
    K = dyn.num_rows
    nxt = np.concatenate([np.arange(1, N), [N - 1]])
    mapping = np.hstack([column_of, K + column_of[nxt]])  # (N, 2 width)
    binding = curve.binding.copy()
    for side in range(2):
        i = binding[:, side]
        rows = (i >= 0) & (i < 2 * width)
        binding[rows, side] = mapping[np.flatnonzero(rows), i[rows]]
        bound = i >= 2 * width
        binding[bound, side] = 2 * K + i[bound] - 2 * width
    names = list(dyn.limit_names) * 2 + list(dyn.speed_bound_names)
    return dataclasses.replace(curve, binding=binding, limit_names=names)
