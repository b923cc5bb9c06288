"""spacebot: time-optimal motion of space manipulators under jet and motor limits.

Reproduces and extends Dubowsky, Vance & Torres, "The Control of Space
Manipulators Subject to Spacecraft Attitude Control Saturation Limits".

The public API, in the order data flows::

    problem = spacebot.LoadTask("package://spacebot/tasks/reference.yaml")
    # (a move task: LoadTask finds its path first, problem.path_search)
    plan = spacebot.PlanPath(problem, "bdg")          # or "convex", "conventional"
    result = spacebot.Simulate(plan, "nominal")       # the full nonlinear model
    verdict = spacebot.CheckMotion(problem, motion)   # any given motion
    report = spacebot.SizeTasks([...], times)         # the smallest actuators
    spacebot.ExportBasilisk(plan, "to_basilisk")      # a Basilisk scenario and replay

The stages are packages (`spacebot.config`, `system`, `geometry`, `path`, `kinematics`,
`dynamics`, `planning`, `search`, `simulation`, `sizing`, `analysis`, `export`, `plots`,
`cli`);
each exports its public names.
"""

from spacebot.analysis.check import CheckMotion
from spacebot.analysis.check_result import CheckResult
from spacebot.analysis.compare import CompareModes
from spacebot.analysis.in_flight import FlyWithJetFailure, JetFailure
from spacebot.analysis.montecarlo import (
    MakeCampaignSpec,
    MonteCarloResult,
    RunCampaign,
    RunMonteCarlo,
)
from spacebot.analysis.motion import JointMotion, LoadMotion, Motion, TimingLaw
from spacebot.config.files import REFERENCE_TASK_URL
from spacebot.config.task import load_task_config
from spacebot.core.errors import (
    CollisionError,
    ConfigError,
    InfeasibleError,
    OutputError,
    PlannerError,
    SingularityError,
    SpacebotError,
    UnreachableError,
)
from spacebot.export import ExportBasilisk, ReadReplayLog, RunReplay
from spacebot.geometry import Clearance, RobotScene
from spacebot.planning import (
    AccuracyTarget,
    CalcLimitCurve,
    LimitCurve,
    MakePathProblem,
    PathClearance,
    PathProblem,
    Plan,
    PlanAccuracy,
    PlanBdg,
    PlanConventional,
    PlanConvex,
    PlanPath,
    PredictAccuracy,
)
from spacebot.search import FindMotion, LoadTask, PathSearch, WriteFoundTask
from spacebot.simulation.options import SimulationOptions, VariantOptions
from spacebot.simulation.result import SimulationResult
from spacebot.simulation.run import Simulate
from spacebot.sizing import LightestDesign, SizeTasks, SizingReport
from spacebot.system.model import MakeSpaceRobot, SpaceRobot

__version__ = "0.1.0"

__all__ = [
    "AccuracyTarget",
    "FindMotion",
    "CalcLimitCurve",
    "CheckMotion",
    "Clearance",
    "CheckResult",
    "CompareModes",
    "ExportBasilisk",
    "FlyWithJetFailure",
    "CollisionError",
    "ConfigError",
    "InfeasibleError",
    "JetFailure",
    "JointMotion",
    "LightestDesign",
    "LimitCurve",
    "LoadMotion",
    "LoadTask",
    "PathSearch",
    "WriteFoundTask",
    "MakeCampaignSpec",
    "MakePathProblem",
    "MakeSpaceRobot",
    "MonteCarloResult",
    "Motion",
    "OutputError",
    "PathClearance",
    "PathProblem",
    "Plan",
    "PlanBdg",
    "PlanConventional",
    "PlanConvex",
    "PlanAccuracy",
    "PlanPath",
    "PlannerError",
    "PredictAccuracy",
    "REFERENCE_TASK_URL",
    "ReadReplayLog",
    "RobotScene",
    "RunReplay",
    "RunCampaign",
    "RunMonteCarlo",
    "SimulationOptions",
    "SimulationResult",
    "Simulate",
    "SingularityError",
    "SizeTasks",
    "SizingReport",
    "SpaceRobot",
    "SpacebotError",
    "TimingLaw",
    "UnreachableError",
    "VariantOptions",
    "load_task_config",
]
