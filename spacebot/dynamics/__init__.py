"""Path-projected dynamics: the rows every planner sees,
lo <= m(S) S'' + b(S) S'^2 <= hi, and first-order bounds on S'.  The
actuation, chosen once (`actuation`: `HeldBase`, `FreeFloating`,
`ReactionWheels`), decides which forces are required: the held base's
(`held`) or the free and wheels modes' (`modes`); `rows` holds the arrays and
how a copy changes them, `margins` the control margin, `tip_speed` a
tip-speed bound.
"""

from spacebot.dynamics.actuation import (
    ACTUATIONS,
    Actuation,
    CalcPathDynamics,
    FreeFloating,
    HeldBase,
    MakePathDynamics,
    ParseActuation,
    ReactionWheels,
)
from spacebot.dynamics.margins import CheckMargin
from spacebot.dynamics.rows import (
    IntervalConstraints,
    ModePathDynamics,
    PathDynamics,
    Rows,
    UniformGrid,
)
from spacebot.dynamics.tip_speed import TipSpeedBounds

__all__ = [
    "ACTUATIONS",
    "Actuation",
    "CalcPathDynamics",
    "CheckMargin",
    "FreeFloating",
    "HeldBase",
    "IntervalConstraints",
    "MakePathDynamics",
    "ModePathDynamics",
    "ParseActuation",
    "PathDynamics",
    "ReactionWheels",
    "Rows",
    "TipSpeedBounds",
    "UniformGrid",
]
