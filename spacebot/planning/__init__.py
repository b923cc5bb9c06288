"""Time-optimal planning along a path under motor-torque and jet-force limits.

`PlanPath(problem, method)` dispatches to the paper's switching-point method
("bdg"), the convex program ("convex") or the conventional trapezoid
("conventional").  All share one discrete model (see `plan`).
"""

import numpy as np

from spacebot.errors import ConfigError
from spacebot.planning.bdg import PlanBdg
from spacebot.planning.conventional import PlanConventional
from spacebot.planning.convex import PlanConvex
from spacebot.planning.limit_curve import CalcLimitCurve, LimitCurve
from spacebot.planning.plan import Plan
from spacebot.planning.problem import LoadTask, MakePathProblem, PathProblem

METHODS = ("bdg", "convex", "conventional")

CONVEX_MIN_SPACING = 1e-5
"""The finest grid spacing [m or rad] that `PlanPath` gives the convex planner.

Below it the interior-point solver's absolute tolerances are no longer small
against the intervals' times: on a 1 mm line the convex time is 0.14 % long at
a spacing of 1e-6 and 13 % long at 1e-7 (the switching-point time is exact
there), so `PlanPath` refuses rather than return a wrong time.
"""


def PlanPath(problem: PathProblem, method: str = "bdg", **options) -> Plan:
    """Plans the motion along problem's path with the named method."""
    if method == "bdg":
        return PlanBdg(problem, **options)
    if method == "convex":
        spacing = float(np.min(np.diff(problem.s)))
        if spacing < CONVEX_MIN_SPACING:
            raise ConfigError(
                f"the grid spacing {spacing:.3g} is too fine for the convex planner "
                f"(at least {CONVEX_MIN_SPACING:g}; its solver tolerance would make the "
                "time wrong): use fewer grid points or --method bdg"
            )
        return PlanConvex(problem, **options)
    if method == "conventional":
        return PlanConventional(problem, **options)
    raise ConfigError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")


__all__ = [
    "CalcLimitCurve",
    "LimitCurve",
    "LoadTask",
    "MakePathProblem",
    "METHODS",
    "PathProblem",
    "Plan",
    "PlanBdg",
    "PlanConventional",
    "PlanConvex",
    "PlanPath",
]
