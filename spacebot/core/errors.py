"""The exception types of spacebot: one per kind of problem.

Every error a user can cause is one of these, with a message that names the
problem (file, key, value, or the point of the path).  The CLI prints the
message on one line and exits non-zero.
"""

from __future__ import annotations

from typing import Optional


class SpacebotError(Exception):
    """Base class of every error spacebot raises on purpose.

    source: the file the message names, set where the error is raised or
    re-raised with that file in its message (`spacebot.planning.LoadTask`
    re-raises errors about a task with the task file); None when the message
    names no file.  The command line names the task file itself for errors
    about the path and its limits whose source is None.
    """

    def __init__(self, *args, source: Optional[str] = None):
        super().__init__(*args)
        self.source = source


class ConfigError(SpacebotError, ValueError):
    """A model, system, task or motion file, or an argument, is malformed."""


class UnreachableError(SpacebotError):
    """A point of the path lies outside the arm's workspace."""


class SingularityError(SpacebotError):
    """The path passes through (or too near) a kinematic singularity."""


class CollisionError(SpacebotError):
    """The path brings the robot's shapes into contact, or closer than the
    task's clearance_m (`spacebot.planning.clearance`)."""


class InfeasibleError(SpacebotError):
    """The limits do not allow the requested motion (path, time or sizing)."""


class PlannerError(SpacebotError):
    """A planner could not find a plan it can vouch for (a numerical failure
    on this path and grid, not a property of the task); another method or grid
    may succeed."""


class OutputError(SpacebotError, OSError):
    """A file that spacebot was asked to write cannot be written."""
