"""The path of a task file: a position or joint path (`spacebot.path.curves`),
or a pose path when the task gives an orientation."""

from __future__ import annotations

import numpy as np

from spacebot.config.task import TaskConfig
from spacebot.core.errors import ConfigError
from spacebot.path.curves import MakePath, Path
from spacebot.path.orientation import MakeOrientation, PosePath


def MakeTaskPath(config: TaskConfig) -> Path:
    """The path of a task: `MakePath`'s, or a `PosePath` when the task gives
    an orientation (or a pure rotation about path.point)."""
    path_config = config.path
    if config.orientation is None:
        if path_config.point is not None:
            raise ConfigError("path.point (a pure rotation) needs an orientation")
        if config.redundancy is not None:
            raise ConfigError(f"redundancy: {config.redundancy!r} is for pose paths "
                              "(give an orientation)")
        return MakePath(path_config)
    if path_config.joint_spline is not None:
        raise ConfigError("orientation is for task-space paths, not path.joint_spline")
    if path_config.point is not None:
        position = np.asarray(path_config.point, dtype=float)
        if position.shape != (3,) or not np.all(np.isfinite(position)):
            raise ConfigError(f"path.point must be 3 finite numbers, got "
                              f"{path_config.point!r}")
        length = None
    else:
        position = MakePath(path_config)
        length = position.length
    profile = MakeOrientation(config.orientation, length)
    return PosePath(position, profile, config.redundancy, config.nominal_posture)
