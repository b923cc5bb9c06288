"""Limits that hold inside every interval, not only at the grid points.

The planners keep every row within its limits at both ends of every interval
(`spacebot.planning.plan`).  Inside an interval x = S'^2 is linear in S but
m*(S) and b*(S) are not, so a row can bulge past its limit between the ends by
O(ds^2) of the limit: measured, 6e-7 of the jet limit on the reference task at
N = 1000 and 7e-4 on a spline with sharp bends, enough to saturate a jet.

`HoldInsideIntervals` plans, measures the peak use inside every interval on the
feedforward the simulator applies (`Plan.IntervalPeakUse`), tightens the
offending rows' limits at the two ends of those intervals by the excess, and
plans again, until no row exceeds its limit by more than `INTERVAL_TOLERANCE`
anywhere.  The plan keeps the problem's true limits; its grid is unchanged.
"""

from __future__ import annotations

import dataclasses
import logging
from typing import Callable

import numpy as np

from spacebot.core.errors import PlannerError
from spacebot.planning.plan import Plan
from spacebot.planning.problem import PathProblem

_logger = logging.getLogger(__name__)

INTERVAL_TOLERANCE = 1e-9
"""The largest excess of demand over capability allowed inside an interval."""

# Each round aims this far below the limit, so that the next round's
# rounding does not land just above it.
_AIM = 0.1 * INTERVAL_TOLERANCE
_MAX_ROUNDS = 12


def HoldInsideIntervals(problem: PathProblem, solve: Callable[[PathProblem], Plan]
                        ) -> Plan:
    """solve(problem), re-planned with tightened limits until every row holds
    within INTERVAL_TOLERANCE inside every interval.

    solve: a grid planner (problem -> Plan).  Raises PlannerError when the
    excess does not settle in _MAX_ROUNDS rounds.
    """
    dyn = problem.dynamics
    factor = np.ones((dyn.num_points, dyn.num_rows))
    plan = solve(problem)
    tightened = np.zeros(dyn.num_points - 1, dtype=bool)
    for rounds in range(_MAX_ROUNDS + 1):
        plan = dataclasses.replace(plan, problem=problem)
        use = plan.IntervalPeakUse()
        peak = float(use.max())
        if peak <= 1.0 + INTERVAL_TOLERANCE:
            break
        if rounds == _MAX_ROUNDS or not np.isfinite(peak):
            k, i = np.unravel_index(int(np.argmax(use)), use.shape)
            raise PlannerError(
                f"the limits could not be held inside the intervals: "
                f"{dyn.limit_names[i]} at {use[k, i]:.12g} of its limit between "
                f"S = {dyn.s[k]:.6g} and {dyn.s[k + 1]:.6g} after {rounds} rounds; "
                "use more grid points"
            )
        over = use > 1.0 + INTERVAL_TOLERANCE
        tightened |= over.any(axis=1)
        # Both ends of each offending interval, by the excess (and the aim).
        with np.errstate(divide="ignore"):
            shrink = np.where(over, 1.0 / (use * (1.0 + _AIM)), 1.0)
        at_points = np.ones_like(factor)
        at_points[:-1] = shrink
        at_points[1:] = np.minimum(at_points[1:], shrink)
        factor *= at_points
        plan = solve(dataclasses.replace(problem, dynamics=dyn.WithRowScale(factor)))
    d = plan.diagnostics
    d.tightened_intervals = int(tightened.sum())
    d.interval_rounds = rounds
    d.peak_interval_use = peak
    if rounds:
        plan.status += (
            f"; limits tightened at the ends of {d.tightened_intervals} intervals "
            f"({rounds} round{'s' if rounds != 1 else ''}) so that they hold inside "
            "them too"
        )
        _logger.info("intervals: %d tightened in %d rounds, peak use %.12g",
                     d.tightened_intervals, rounds, peak)
    return plan
