"""The path search: a move task's fastest collision-free path found
(`FindMotion`), and `LoadTask`, which takes move tasks and ordinary ones.

Modules, each with one job:

* `endpoints`: a move's start and goal as joint angles, checked (limits,
  reach, collisions).
* `refine`: a joint path improved by sequential convex steps on the core's
  rows (`RefinePath`).
* `move`: the starting guesses, their timing, the search (`FindMotion`,
  `PathSearch`) and the found path written as a task (`WriteFoundTask`).
"""

from __future__ import annotations

import dataclasses
import os
from typing import Optional

from pydrake.common.yaml import yaml_dump_typed

from spacebot.config.task import TaskConfig
from spacebot.planning.problem import (
    CheckPayloadMass,
    NamingTask,
    PathProblem,
    ReadTask,
    TaskProblem,
    TaskRobot,
)
from spacebot.search.move import FindMotion, PathSearch, StartingGuesses, WriteFoundTask
from spacebot.search.refine import RefineOptions, RefinePath
from spacebot.system.signature import ModelSignature

# The searches of this process, by task, settings and model: a move task loaded
# again (another command's LoadTask, a notebook cell run twice) finds the
# same path without searching again (the search is deterministic).
_SEARCHES: dict = {}
_KEPT_SEARCHES = 8

__all__ = ["FindMotion", "LoadTask", "PathSearch", "RefineOptions", "RefinePath",
           "StartingGuesses", "WriteFoundTask"]


def LoadTask(task: "TaskConfig | str | os.PathLike", num_points: int = 1000,
             robot=None, failed_jets=(), mode=None,
             payload_mass_kg: Optional[float] = None, seed: int = 0) -> PathProblem:
    """`spacebot.planning.LoadTask`, and for a move task the problem of the path
    its search found (`FindMotion` with these settings; deterministic for
    seed), with the search as the problem's path_search.  A move task loaded
    again in the same process with the same settings and model reuses its
    search."""
    config, name, where = ReadTask(task)
    settings = dict(num_points=num_points, failed_jets=failed_jets, mode=mode,
                    payload_mass_kg=CheckPayloadMass(payload_mass_kg))
    if config.move is None:
        return TaskProblem(config, robot=robot, name=name, where=where, **settings)
    with NamingTask(where):
        robot = TaskRobot(config, robot, payload_mass_kg)

        def load(ordinary: TaskConfig) -> PathProblem:
            return TaskProblem(ordinary, robot=robot, where=None, **settings)

        key = (yaml_dump_typed(config), num_points, tuple(failed_jets),
               config.mode if mode is None else str(getattr(mode, "name", mode)),
               payload_mass_kg, seed, ModelSignature.Of(robot),
               yaml_dump_typed(robot.config))
        search = _SEARCHES.get(key)
        if search is None:
            search = FindMotion(config, load, robot, seed=seed)
            _SEARCHES[key] = search
            while len(_SEARCHES) > _KEPT_SEARCHES:
                _SEARCHES.pop(next(iter(_SEARCHES)))
        problem = load(search.config)
    return dataclasses.replace(problem, name=name, path_search=search)
