"""Time-optimal planning along a path under motor-torque and jet-force limits.

`PlanPath(problem, method)` dispatches to the paper's switching-point method
("bdg"), the convex program ("convex") or the conventional trapezoid
("conventional").  All share one discrete model (see `plan`).

Modules, each with one job:

* `problem`: the path problem (`PathProblem`, `LoadTask`, `MakePathProblem`).
* `limit_curve`: the bounds on S'' and the Limit Curve they leave.
* `plan`: the `Plan` (the timing law S(t), its evaluation and trajectories)
  and `PlanDiagnostics`; its roles come from `feedforward` (the actuators'
  commands, their allocation, propellant and peak use inside the intervals),
  `plan_files` (saving, loading, the feedforward CSV), `cubics` (the cubics
  of the rows inside the intervals) and `timing` (the grid's times).
* `bdg`: the switching-point planner (`PlanBdg`) on `bdg_steps` (the
  phase plane's one-step maps), `bdg_curves` (max-S'' and min-S'' curves,
  their ceilings) and `bdg_sweeps` (sweeps and checks of a profile's steps).
* `convex`: the convex planner (`PlanConvex`) on `convex_cone` (the cone
  programs' building blocks, shared with sizing) and `convex_lp` (the linear
  program and its certificate); `interval_sides`: the sides of the intervals'
  rows and those that can bind.
* `conventional`: the conventional trapezoid (`PlanConventional`).
* `smooth`: the fastest plan under third-order limits (`PlanSmooth`, rounds
  of convex programs on the rate rows of `spacebot.dynamics.rates`);
  `smooth_nlp`: the same problem as one nonlinear program (SNOPT, IPOPT),
  for cross-checks.
* `vibration`: vibration-aware timing, the fastest motion whose flexible
  appendages' simulated residual vibration meets the task's bound
  (`PlanVibrationAware`, on the appendages' modal model).
* `intervals`, `active_rows`: planning with the limits held inside the
  intervals, and on the rows that can bind.
* `drake_toppra`: Drake's TOPPRA on the same problem, for comparison.
* `clearance`: the robot's clearance along a problem's path (`PathClearance`,
  on `spacebot.geometry`), which `PlanPath` checks first.
* `accuracy`: a plan's predicted discretisation error (`PredictAccuracy`)
  and the grid refined until it meets a target (`PlanToAccuracy`).
* `resume`: the rest of a path planned from any state (S0, S'0) on the
  problem's own rows from there (`PlanFromState`).
"""

from typing import Optional

from spacebot.core.errors import ConfigError
from spacebot.planning.accuracy import (
    AccuracyTarget,
    PlanAccuracy,
    PlanToAccuracy,
    PredictAccuracy,
)
from spacebot.planning.bdg import PlanBdg
from spacebot.planning.clearance import CheckPathClearance, PathClearance
from spacebot.planning.conventional import PlanConventional
from spacebot.planning.convex import PlanConvex
from spacebot.planning.convex_cone import CONVEX_MIN_SPACING
from spacebot.planning.limit_curve import CalcLimitCurve, LimitCurve
from spacebot.planning.plan import Plan
from spacebot.planning.problem import LoadTask, MakePathProblem, PathProblem
from spacebot.planning.smooth import CheckMethodHoldsRates, PlanSmooth
from spacebot.planning.vibration import PlanVibrationAware

METHODS = ("bdg", "convex", "conventional", "smooth")
"""The planners `PlanPath` runs.  "smooth" (`spacebot.planning.smooth`) is the
one that holds a task's third-order limits, and the default when it has any."""

def DefaultMethod(problem: PathProblem) -> str:
    """The planner a problem gets unless told: "smooth" with third-order
    limits, else "bdg"."""
    return "smooth" if problem.rate_limits else "bdg"


def PlanPath(problem: PathProblem, method: Optional[str] = None,
             accuracy: Optional[AccuracyTarget] = None, **options) -> Plan:
    """Plans the motion along problem's path with the named method: on the
    problem's grid, or with accuracy (an `AccuracyTarget`) on a grid refined
    until the plan's predicted discretisation error meets it
    (`PlanToAccuracy`; the problem's grid is the first).  method None: the
    problem's default (`DefaultMethod`); a time-optimal method other than
    "smooth" on a problem with third-order limits is refused (ConfigError).

    The path's clearance is checked first (`CheckPathClearance`): a path on
    which the robot's shapes collide, or come closer than the problem's
    clearance_m, is refused (ConfigError naming the pair and S).  The plan
    carries it (`Plan.clearance`)."""
    method = DefaultMethod(problem) if method is None else method
    if method not in METHODS:
        raise ConfigError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")
    CheckMethodHoldsRates(problem, method)
    clearance = CheckPathClearance(problem)
    if accuracy is not None:
        plan = PlanToAccuracy(problem, lambda p: _Plan(p, method, options), accuracy)
    else:
        plan = _Plan(problem, method, options)
    if problem.max_residual_deflection_rad is not None:
        # Re-timed until the appendages' simulated residual vibration meets it.
        plan = PlanVibrationAware(plan)
    plan.clearance = clearance
    return plan


def _Plan(problem: PathProblem, method: str, options: dict) -> Plan:
    if method == "bdg":
        return PlanBdg(problem, **options)
    if method == "convex":
        return PlanConvex(problem, **options)
    if method == "conventional":
        return PlanConventional(problem, **options)
    if method == "smooth":
        return PlanSmooth(problem, **options)
    raise ConfigError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")


__all__ = [
    "AccuracyTarget",
    "CONVEX_MIN_SPACING",
    "CalcLimitCurve",
    "CheckPathClearance",
    "LimitCurve",
    "LoadTask",
    "MakePathProblem",
    "METHODS",
    "PathClearance",
    "PathProblem",
    "Plan",
    "PlanAccuracy",
    "PlanToAccuracy",
    "PlanBdg",
    "PlanConventional",
    "PlanConvex",
    "PlanPath",
    "PlanSmooth",
    "PlanVibrationAware",
    "PredictAccuracy",
]
