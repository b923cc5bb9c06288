"""The geometry stage: the robot's shapes in a SceneGraph (`scene`) and the
clearance along a motion, with a bound that holds between samples
(`clearance`)."""

from spacebot.geometry.clearance import Clearance, ClearanceAlong
from spacebot.geometry.scene import RobotScene, Shape

__all__ = ["Clearance", "ClearanceAlong", "RobotScene", "Shape"]
