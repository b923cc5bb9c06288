"""The ground floor every stage stands on: the exception types (`errors`),
the one validation path for numbers (`checks`), the one form of limits every
planner sees (`limits`: rows on the required forces and first-order speed
bounds), atomic file output (`files`) and independent jobs on an executor
(`jobs`).
"""

from spacebot.core.checks import (
    CheckGridPoints,
    CheckInteger,
    CheckNumber,
    CheckPositive,
    CheckPositiveLimit,
    CheckWorkers,
)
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
from spacebot.core.files import (
    atomic_write_bytes,
    atomic_write_csv,
    atomic_write_text,
    make_output_folder,
)
from spacebot.core.jobs import (
    MakeProcessPool,
    Progress,
    RunJobs,
)
from spacebot.core.limits import (
    ForceRows,
    JointSpeedBounds,
    SpeedBounds,
    StackRows,
)

__all__ = [
    "CheckGridPoints",
    "CheckInteger",
    "CheckNumber",
    "CheckPositive",
    "CheckPositiveLimit",
    "CheckWorkers",
    "ConfigError",
    "ForceRows",
    "CollisionError",
    "InfeasibleError",
    "JointSpeedBounds",
    "MakeProcessPool",
    "OutputError",
    "PlannerError",
    "Progress",
    "RunJobs",
    "SingularityError",
    "SpacebotError",
    "SpeedBounds",
    "StackRows",
    "UnreachableError",
    "atomic_write_bytes",
    "atomic_write_csv",
    "atomic_write_text",
    "make_output_folder",
]
