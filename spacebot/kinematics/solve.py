"""The one entry to the path kinematics: a pose path goes to the pose IK of
6/7-joint arms (`spacebot.kinematics.pose`), a position or joint path to the
non-redundant IK (`spacebot.kinematics.position`)."""

from __future__ import annotations

import numpy as np

from spacebot.kinematics.common import DEFAULT_SINGULARITY_TOLERANCE, PathKinematics
from spacebot.kinematics.pose import SolvePosePathKinematics
from spacebot.kinematics.position import SolvePositionPathKinematics
from spacebot.path.curves import Path
from spacebot.path.orientation import PosePath
from spacebot.system.model import SpaceRobot


def SolvePathKinematics(
    robot: SpaceRobot,
    path: Path,
    s: np.ndarray,
    elbow_sign: int = 1,
    singularity_tolerance: float = DEFAULT_SINGULARITY_TOLERANCE,
    q_guess: np.ndarray | None = None,
) -> PathKinematics:
    """q(S), q'(S), q''(S) of the arm at grid points s (N,) along path: each
    (N, na) [rad, rad/m, rad/m^2].

    elbow_sign picks the IK branch of a position path (ignored by pose paths).
    q_guess (na,): a start near the wanted IK branch at S = 0 (default:
    Drake's InverseKinematics).
    """
    if isinstance(path, PosePath):
        return SolvePosePathKinematics(robot, path, s, singularity_tolerance, q_guess)
    return SolvePositionPathKinematics(robot, path, s, elbow_sign, singularity_tolerance,
                                       q_guess)
