"""The clearance of a problem's path: its robot's shapes along the whole path.

The distance between two shapes depends only on the arm's angles (every
checked pair is the arm or payload against the spacecraft, or two arm bodies),
so a path's clearance is the same for every timing of it.  `PathClearance`
computes it for a problem, on the path's own kinematics (between grid points
where the bound asks for it; `spacebot.geometry.clearance`); `PlanPath` does
so once, refuses a path that comes closer than the task's `clearance_m`
(`CollisionError`) and keeps the result as `Plan.clearance`; `check` reports
it as a violation.
"""

from __future__ import annotations

import logging

from spacebot.core.errors import CollisionError, ConfigError
from spacebot.geometry.clearance import Clearance, ClearanceAlong
from spacebot.geometry.scene import RobotScene
from spacebot.system.model import SpaceRobot

_logger = logging.getLogger(__name__)


def SceneOf(robot: SpaceRobot) -> RobotScene:
    """robot's `RobotScene`, built on first use (55-65 ms on an idle machine,
    a second parse of the model with a SceneGraph) and kept with it."""
    scene = robot.cache.get("scene")
    if scene is None:
        scene = robot.cache["scene"] = RobotScene(robot)
    return scene


def CheckShapesFor(robot: SpaceRobot, clearance_m: float) -> None:
    """Refuses (ConfigError) a required clearance on a model without shapes."""
    if clearance_m > 0.0 and not SceneOf(robot).has_shapes:
        raise ConfigError(
            f"clearance_m = {clearance_m:g} m needs collision shapes: the model "
            f"{robot.config.model} has no pair of shapes to check")


def CheckHeldPayload(robot: SpaceRobot, q_arm) -> None:
    """Refuses (ConfigError) a payload whose shape reaches into the last
    link's shapes other than the one that holds it (`RobotScene.
    HeldPayloadOverlap`; that pair is rigid, so it is never checked along a
    motion); nothing without a payload shape."""
    if robot.payload is None or robot.payload.shape is None:
        return
    overlap = SceneOf(robot).HeldPayloadOverlap(q_arm)
    if overlap is not None:
        name, depth = overlap
        raise ConfigError(
            f"payload: its shape reaches {depth:.3g} m into the arm's last link's shape "
            f"{name!r} (it is held at the end effector): move its com_E_m or shrink "
            "its shape")


def PathClearance(problem, required_m=None) -> Clearance:
    """The clearance along problem's path (`Clearance`; S is closest_at),
    against required_m (None: the problem's `clearance_m`).  Raises
    ConfigError when the task requires a clearance of a model without
    shapes, or the payload's shape reaches into the link that holds it."""
    required = problem.clearance_m if required_m is None else float(required_m)
    scene = SceneOf(problem.robot)
    kinematics = problem.dynamics.kinematics
    CheckShapesFor(problem.robot, required)
    CheckHeldPayload(problem.robot, kinematics.q[0])

    def motion_at(s):
        between = problem.KinematicsAt(s)
        return between.q, between.dq, between.ddq

    return ClearanceAlong(scene, kinematics.s, kinematics.q, kinematics.dq,
                          kinematics.ddq, required, motion_at)


def CheckPathClearance(problem) -> Clearance:
    """`PathClearance`, refusing (CollisionError, one line naming the pair and
    S) a path closer than the problem's clearance_m (or colliding)."""
    clearance = PathClearance(problem)
    if clearance.violated:
        raise CollisionError(
            f"the path is refused: {clearance.Violation(unit=problem.s_unit)}")
    return clearance
