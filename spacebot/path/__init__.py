"""Paths of the end effector or the joints, parameterised by S: position and
joint paths (`curves`), rotations (`rotations`), orientation profiles and pose
paths (`orientation`), and the path of a task file (`task`).
"""

from spacebot.path.curves import (
    ArcPath,
    LinePath,
    MakePath,
    Path,
    PathPoints,
    PolylinePath,
    SplinePath,
)
from spacebot.path.orientation import PosePath
from spacebot.path.task import MakeTaskPath

__all__ = [
    "ArcPath",
    "LinePath",
    "MakePath",
    "MakeTaskPath",
    "Path",
    "PathPoints",
    "PolylinePath",
    "PosePath",
    "SplinePath",
]
