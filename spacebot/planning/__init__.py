"""Time-optimal planning along a path under motor-torque and jet-force limits.

`PlanPath(problem, method)` dispatches to the paper's switching-point method
("bdg"), the convex program ("convex") or the conventional trapezoid
("conventional").  All share one discrete model (see `plan`).
"""

from spacebot.core.errors import ConfigError
from spacebot.planning.bdg import PlanBdg
from spacebot.planning.conventional import PlanConventional
from spacebot.planning.convex import CONVEX_MIN_SPACING, PlanConvex
from spacebot.planning.limit_curve import CalcLimitCurve, LimitCurve
from spacebot.planning.plan import Plan
from spacebot.planning.problem import LoadTask, MakePathProblem, PathProblem

METHODS = ("bdg", "convex", "conventional")

def PlanPath(problem: PathProblem, method: str = "bdg", **options) -> Plan:
    """Plans the motion along problem's path with the named method."""
    if method == "bdg":
        return PlanBdg(problem, **options)
    if method == "convex":
        return PlanConvex(problem, **options)
    if method == "conventional":
        return PlanConventional(problem, **options)
    raise ConfigError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")


__all__ = [
    "CONVEX_MIN_SPACING",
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
