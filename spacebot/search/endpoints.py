"""A move's start and goal as the arm's joint angles, checked: within the joint
limits, within reach, clear of the spacecraft."""

from __future__ import annotations

import re

import numpy as np

from spacebot.config.task import EndpointConfig, OrientationKeyConfig, TaskConfig
from spacebot.core.errors import CollisionError, ConfigError, SpacebotError
from spacebot.kinematics.solve import SolvePathKinematics
from spacebot.path.curves import LinePath
from spacebot.path.orientation import FixedOrientation, PosePath, QuaternionOfKey
from spacebot.system.model import SpaceRobot

_PROBE_M = 1e-3
"""The length of the one-point path an endpoint's inverse kinematics is
solved on [m] (only its first point, S = 0, is used)."""


def EndpointPose(endpoint: EndpointConfig, where: str):
    """(p_BE (3,) [m], the unit quaternion [w, x, y, z] of R_BE or None) of a
    point or pose endpoint."""
    if endpoint.point is not None:
        return np.asarray(endpoint.point, dtype=float), None
    pose = endpoint.pose
    key = OrientationKeyConfig(
        quaternion_wxyz=pose.quaternion_wxyz, rotation_matrix=pose.rotation_matrix,
        rpy_rad=pose.rpy_rad if pose.rpy is None else pose.rpy)
    return (np.asarray(pose.position, dtype=float),
            QuaternionOfKey(key, f"{where}.pose"))


def EndpointJoints(robot: SpaceRobot, endpoint: EndpointConfig, config: TaskConfig,
                   where: str) -> np.ndarray:
    """The arm's joint angles (na,) [rad] at an endpoint: given, or by the
    arm's inverse kinematics (a point on the task's elbow_sign; a pose on the
    task's redundancy resolution).  Raises ConfigError (a joint vector of
    the wrong length or outside the joint limits, a point for a redundant
    arm, a pose for a 3-joint arm) and UnreachableError / SingularityError
    naming where."""
    na = robot.num_arm_joints
    if endpoint.joints is not None:
        q = np.asarray(endpoint.joints, dtype=float)
        if q.shape != (na,):
            raise ConfigError(f"{where}.joints has {q.size} angles, the arm has {na} "
                              "joints")
        CheckJointLimits(robot, q, f"{where}.joints")
        return q
    if endpoint.point is not None and na != 3:
        raise ConfigError(f"{where}.point is for a 3-joint arm; this arm has {na} joints: "
                          "give joints: [...] or pose: {position: [...], rpy_rad: [...]}")
    if endpoint.pose is not None and na == 3:
        raise ConfigError(f"{where}.pose is for a 6- or 7-joint arm; this arm has 3 "
                          "joints: give point: [x, y, z] or joints: [...]")
    p, quaternion = EndpointPose(endpoint, where)
    line = LinePath(p, p + np.array([_PROBE_M, 0.0, 0.0]))
    path = line if quaternion is None else PosePath(
        line, FixedOrientation(quaternion, line.length), config.redundancy,
        config.nominal_posture)
    try:
        q = SolvePathKinematics(robot, path, np.array([0.0]), config.elbow_sign).q[0]
    except SpacebotError as e:
        # The probe path's words ("path point S = 0", "path passes through a
        # singularity at S = 0") said of the end itself.
        text = re.sub(r"path point S = 0(\.0)?( m)?, |^S = 0: ", "", str(e))
        text = re.sub(r"path passes through a singularity at S = 0(\.0)?: ",
                      "the arm is at a singularity there: ", text)
        raise type(e)(f"{where}: {text}") from None
    CheckJointLimits(robot, q, where)
    return q


def NearestTurn(robot: SpaceRobot, q: np.ndarray, near: np.ndarray) -> np.ndarray:
    """q (na,) with each joint angle moved by whole turns (2 pi k) to the one
    nearest near[j] within the joint's limits: the same tip pose, reached
    without winding a joint the long way round."""
    lower, upper = robot.arm_joint_limits
    out = np.array(q, dtype=float)
    for j in range(out.size):
        turns = np.round((near[j] - out[j]) / (2.0 * np.pi))
        for k in (turns, turns - 1, turns + 1):  # the nearest inside the limits
            candidate = out[j] + 2.0 * np.pi * k
            if lower[j] <= candidate <= upper[j] and abs(candidate - near[j]) <= np.pi:
                out[j] = candidate
                break
    return out


def CheckJointLimits(robot: SpaceRobot, q: np.ndarray, where: str) -> None:
    """Refuses (ConfigError) arm angles q (na,) outside the joint limits."""
    lower, upper = robot.arm_joint_limits
    bad = np.flatnonzero((q < lower) | (q > upper))
    if bad.size:
        j = int(bad[0])
        raise ConfigError(
            f"{where}: joint {robot.arm_joints[j].name()} at {q[j]:.6g} rad is outside "
            f"its limits [{lower[j]:.6g}, {upper[j]:.6g}] rad")


def CheckEndpointClear(scene, q: np.ndarray, required_m: float, where: str) -> None:
    """Refuses (CollisionError) an endpoint where two shapes are closer than
    required_m (or overlap), naming the pair."""
    if scene is None or not scene.pairs:
        return
    distances = scene.Distances(q[None, :])
    k = int(np.argmin(distances[0]))
    d = float(distances[0, k])
    if d < required_m or d < 0.0:
        a, b = scene.pair_names[k]
        what = (f"in collision: {a} and {b} overlap by {-d:.3g} m" if d < 0 else
                f"too close: {a} and {b} are {d:.3g} m apart (clearance_m "
                f"{required_m:g})")
        raise CollisionError(f"{where}: the arm there is {what}; no motion that keeps "
                             "the clearance starts or ends there")
