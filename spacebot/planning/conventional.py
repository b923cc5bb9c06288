"""The paper's "conventional" plan: constant acceleration, velocity, deceleration.

The path speed rises at a constant S'' for a fraction of the time, cruises,
and falls at the opposite S'' for the same fraction.  On the shared grid
(`spacebot.planning.plan`) a profile of duration T has S'^2 and S'' scaling
as 1/T^2, so every T* scales as 1/T^2 and, for position-dependent limits, the
fastest feasible T is the unit profile's duration times the square root of its
largest demand over capability.  Velocity-dependent limits use bisection.
"""

from __future__ import annotations

import logging
import time

import numpy as np

from spacebot.core.errors import ConfigError, InfeasibleError, PlannerError
from spacebot.planning.intervals import INTERVAL_TOLERANCE
from spacebot.planning.plan import Plan, PlanDiagnostics
from spacebot.planning.problem import PathProblem

_logger = logging.getLogger(__name__)

DEFAULT_ACCELERATION_FRACTION = 0.25
"""Share of the total time spent accelerating (and again decelerating)."""


def trapezoid_speeds(s: np.ndarray, duration: float, fraction: float) -> np.ndarray:
    """S' (N,) at the grid s of the trapezoid of the given duration [s]."""
    length = s[-1] - s[0]
    v = length / (duration * (1.0 - fraction))
    a = v / (fraction * duration)
    s_rel = s - s[0]
    ramp = np.sqrt(2.0 * a * np.minimum(s_rel, length - s_rel).clip(min=0.0))
    return np.minimum(ramp, v)


def PlanConventional(
    problem: PathProblem, acceleration_fraction: float = DEFAULT_ACCELERATION_FRACTION
) -> Plan:
    """The fastest constant-acceleration / velocity / deceleration plan."""
    if not (0.0 < acceleration_fraction <= 0.5):
        raise ConfigError(
            f"acceleration fraction must be in (0, 0.5], got {acceleration_fraction!r}"
        )
    if problem.start_speed != 0 or problem.end_speed != 0:
        raise ConfigError("the conventional plan starts and ends at rest")
    started = time.perf_counter()

    def demand(duration):
        sdot = trapezoid_speeds(problem.s, duration, acceleration_fraction)
        plan = Plan.FromSpeeds(problem, sdot, "conventional", "")
        return plan, float(np.max(plan.LimitUse())), float(
            np.max(plan.SpeedUse(), initial=0.0))

    unit, ratio, speed_ratio = demand(1.0)
    if not np.isfinite(ratio):
        raise InfeasibleError("the conventional plan breaks a limit at every speed")
    # The rows' use scales as 1/T^2, a first-order bound's as 1/T.
    duration = max(np.sqrt(ratio), speed_ratio)
    if problem.dynamics.velocity_dependent:
        lo, hi = duration, duration
        while max(demand(hi)[1:]) > 1.0:
            hi *= 2.0
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if max(demand(mid)[1:]) <= 1.0 else (mid, hi)
        duration = hi
    # Inside the intervals too (`spacebot.planning.intervals`): slower by the
    # square root of the excess (exact for position-dependent limits).
    for _ in range(8):
        inside = float(demand(duration)[0].IntervalPeakUse().max())
        if inside <= 1.0 + INTERVAL_TOLERANCE:
            break
        duration *= np.sqrt(inside) * (1.0 + 0.1 * INTERVAL_TOLERANCE)
    else:
        raise PlannerError(
            f"the conventional plan still uses {inside:.12g} of a limit inside an "
            "interval after 8 slow-downs; use more grid points"
        )
    plan = Plan.FromSpeeds(
        problem,
        trapezoid_speeds(problem.s, duration, acceleration_fraction),
        method="conventional",
        status=(
            f"fastest trapezoid (acceleration over {acceleration_fraction:.0%} of "
            "the time, then cruise, then deceleration)"
        ),
        diagnostics=PlanDiagnostics(
            plan_time_s=time.perf_counter() - started,
            acceleration_fraction=acceleration_fraction,
        ),
    )
    return plan
