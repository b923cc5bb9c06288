"""Inverse kinematics along a path: q(S), q'(S), q''(S).  One entry
(`solve.SolvePathKinematics`) dispatches a pose path to the 6/7-joint pose IK
(`pose`) and a position or joint path to the non-redundant IK (`position`);
`common` holds what they share; `inertial` follows a path fixed in space
while the base moves with zero momentum.
"""

from spacebot.kinematics.common import (
    DEFAULT_SINGULARITY_TOLERANCE,
    ArmKinematics,
    CalcEndEffectorMotion,
    PathKinematics,
)
from spacebot.kinematics.inertial import (
    InertialPathKinematics,
    SolveInertialPathKinematics,
)
from spacebot.kinematics.pose import SolvePosePathKinematics
from spacebot.kinematics.pose_terms import PoseErrors, PoseOf
from spacebot.kinematics.solve import SolvePathKinematics

__all__ = [
    "ArmKinematics",
    "CalcEndEffectorMotion",
    "DEFAULT_SINGULARITY_TOLERANCE",
    "InertialPathKinematics",
    "PathKinematics",
    "PoseErrors",
    "PoseOf",
    "SolveInertialPathKinematics",
    "SolvePathKinematics",
    "SolvePosePathKinematics",
]
