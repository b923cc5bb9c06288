"""Actuator sizing: the smallest jets and motors that do a set of tasks in time.

The paper's closing claim: the method designs the lightest system that performs
a set of tasks in a specified time.  For tasks i with required times T_i:

* the smallest jet force limit F (every jet, |F_j| <= F) with the motors as given,
* the smallest motor torque limit tau (every motor, |tau_j| <= tau) with the jets
  as given,
* the frontier F_min(tau) between the two, and the lightest pair on it for a
  linear actuator mass model (`spacebot.config.studies.MassModelConfig`),
* a design chart: the minimum task time over a grid of (F, tau).

The package: `limits` (tasks, limits, minimum and floor times), `solve` (the
cone program with limits as decision variables, and the bisection on the
switching-point planner), `rays` (the lightest design as a search over the
ratio of the limits, where the time scales as 1 / sqrt(limits)), `sweeps`
(frontier, lightest design, design chart).
Sweeps and per-task sizing run their jobs through `spacebot.core.jobs.RunJobs`:
``executor=None`` runs them here, in turn; pass a `concurrent.futures.Executor`
(`spacebot.core.jobs.MakeProcessPool`, a Dask client's ``get_executor()``) to run
them elsewhere.
"""

from spacebot.sizing.limits import (
    JET,
    KINDS,
    MOTOR,
    ROOT_RTOL,
    SIZING_METHODS,
    ActuatorMass,
    FloorTime,
    MakeSizingTasks,
    MinimumTime,
    ReferenceLimit,
    SizingTask,
)
from spacebot.sizing.rays import Homogeneous
from spacebot.sizing.solve import LimitSizing, SizeLimit
from spacebot.sizing.sweeps import (
    CalcDesignChart,
    CalcFrontier,
    ChartGrid,
    Design,
    DesignChart,
    Frontier,
    LightestDesign,
    SizeTasks,
    SizingReport,
)

__all__ = [
    "ActuatorMass",
    "ROOT_RTOL",
    "CalcDesignChart",
    "CalcFrontier",
    "ChartGrid",
    "Design",
    "DesignChart",
    "FloorTime",
    "Frontier",
    "Homogeneous",
    "JET",
    "KINDS",
    "LightestDesign",
    "LimitSizing",
    "MOTOR",
    "MakeSizingTasks",
    "MinimumTime",
    "ReferenceLimit",
    "SIZING_METHODS",
    "SizeLimit",
    "SizeTasks",
    "SizingReport",
    "SizingTask",
]
