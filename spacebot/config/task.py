"""The task file's schema (`TaskConfig`): the path, its orientation, the
limits, the mode and frame, and their checks."""

# No "from __future__ import annotations" here: Drake's yaml_load_typed reads
# the dataclasses' field types, which must be real types, not strings.

import dataclasses
import math
import os
from typing import Optional

import numpy as np

from spacebot.config.files import DEFAULT_SYSTEM_URL, LoadTyped, resolve_url
from spacebot.core.checks import CheckNumber, CheckPositiveLimit
from spacebot.core.errors import ConfigError

_NAN = math.nan


@dataclasses.dataclass
class LinePathConfig:
    """A straight line for the end effector, p_BE from start to end [m]."""

    start: list[float] = dataclasses.field(default_factory=list)
    end: list[float] = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class ArcPathConfig:
    """A circular arc: from `start`, about the axis through `center`."""

    # Centre of the circle, in B [m].
    center: list[float] = dataclasses.field(default_factory=list)
    # First point of the arc, in B [m].
    start: list[float] = dataclasses.field(default_factory=list)
    # Axis of rotation (right hand), in B; normalised; must be normal to start-center.
    axis: list[float] = dataclasses.field(default_factory=list)
    # Swept angle [rad], > 0.
    angle_rad: float = _NAN


@dataclasses.dataclass
class SplinePathConfig:
    """A C2 cubic spline through waypoints of p_BE [m]."""

    waypoints: list[list[float]] = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class JointSplinePathConfig:
    """A C2 cubic spline through waypoints of the arm's joint angles [rad]."""

    waypoints: list[list[float]] = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class PathConfig:
    """Exactly one of the path kinds."""

    line: Optional[LinePathConfig] = None
    arc: Optional[ArcPathConfig] = None
    spline: Optional[SplinePathConfig] = None
    joint_spline: Optional[JointSplinePathConfig] = None
    # A fixed tip position p_BE [m] for a pure rotation (needs `orientation`,
    # slerp; S is then the rotation angle [rad]).
    point: Optional[list[float]] = None


@dataclasses.dataclass
class OrientationKeyConfig:
    """One key orientation R_BE of the end effector: exactly one of these."""

    # Unit quaternion [w, x, y, z] of R_BE.
    quaternion_wxyz: Optional[list[float]] = None
    # The rotation matrix R_BE, three rows (orthonormal, det +1).
    rotation_matrix: Optional[list[list[float]]] = None
    # Drake's roll-pitch-yaw angles [rad]: R_BE = Rz(yaw) Ry(pitch) Rx(roll).
    rpy_rad: Optional[list[float]] = None


@dataclasses.dataclass
class OrientationConfig:
    """The end effector's orientation along the path (`spacebot.path.orientation`)."""

    # "fixed" (one key), "slerp" (great arcs between the keys) or "spline"
    # (a C2 spline on SO(3) through the keys).
    interpolation: str = "fixed"
    # The key orientations, in path order.
    keys: list[OrientationKeyConfig] = dataclasses.field(default_factory=list)
    # Where each key is, as fractions of the path's length in [0, 1], rising
    # from 0 to 1 (default: evenly spaced).  Not for a pure rotation.
    at: list[float] = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class LimitsConfig:
    """Overrides of the model's actuator limits (symmetric, magnitudes)."""

    # |F_i| <= jet_force_N for every jet [N]; None keeps the system file's.
    jet_force_N: Optional[float] = None
    # |tau_j| <= motor_torque_Nm for every motor [N m]; None keeps the model's.
    motor_torque_Nm: Optional[float] = None
    # Third-order limits (`spacebot.dynamics.rates`; None: none): the path's
    # jerk, the third derivative of S [m/s^3, rad/s^3 on a joint-space path],
    # every joint's jerk [rad/s^3] and every motor's torque rate [N m/s].
    max_path_jerk: Optional[float] = None
    max_joint_jerk_rad_s3: Optional[float] = None
    max_torque_rate_Nm_s: Optional[float] = None


@dataclasses.dataclass
class ShapeConfig:
    """A collision shape at the payload's centre of mass (axes of E): exactly
    one of these [m]."""

    # Edge lengths [x, y, z].
    box: Optional[list[float]] = None
    # Radius.
    sphere: Optional[float] = None
    # [radius, length], its axis along z of E.
    cylinder: Optional[list[float]] = None


@dataclasses.dataclass
class PayloadConfig:
    """A payload rigidly held at the end effector E (`spacebot.system.payload`)."""

    # Its mass [kg] (0: no payload).
    mass_kg: float = _NAN
    # Its centre of mass in E [m].
    com_E_m: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    # Its inertia about its centre of mass, in E [kg m^2]: a 3x3 list (in a
    # file also three principal moments, along E's axes).
    inertia_kgm2: list[list[float]] = dataclasses.field(
        default_factory=lambda: [[0.0] * 3 for _ in range(3)])
    # Its collision shape (None: none; it then is not checked for clearance).
    shape: Optional[ShapeConfig] = None
    # Its name (the geometry's, in clearance reports).
    name: str = "payload"


@dataclasses.dataclass
class PoseEndpointConfig:
    """A pose of the end effector E in B: its position and exactly one
    orientation form (those of `OrientationKeyConfig`; rpy is rpy_rad)."""

    # p_BE [m].
    position: list[float] = dataclasses.field(default_factory=list)
    quaternion_wxyz: Optional[list[float]] = None
    rotation_matrix: Optional[list[list[float]]] = None
    rpy_rad: Optional[list[float]] = None
    # The same as rpy_rad [rad] (the shorter spelling).
    rpy: Optional[list[float]] = None


@dataclasses.dataclass
class EndpointConfig:
    """Where a move starts or ends: exactly one of these."""

    # The tip's position p_BE [m] (a 3-joint arm, on the task's elbow_sign).
    point: Optional[list[float]] = None
    # The arm's joint angles [rad], one per joint.
    joints: Optional[list[float]] = None
    # The tip's pose (a 6- or 7-joint arm).
    pose: Optional[PoseEndpointConfig] = None


@dataclasses.dataclass
class MoveConfig:
    """A move: spacebot finds the path from start to goal (`spacebot.search`)."""

    start: EndpointConfig = dataclasses.field(default_factory=EndpointConfig)
    goal: EndpointConfig = dataclasses.field(default_factory=EndpointConfig)


OBJECTIVES = ("time", "propellant")


@dataclasses.dataclass
class TaskConfig:
    """A task: a path for the end effector (or the joints) and its limits."""

    path: PathConfig = dataclasses.field(default_factory=PathConfig)
    # Sign of phi6 on the inverse-kinematics branch (+1 or -1).
    elbow_sign: int = 1
    limits: LimitsConfig = dataclasses.field(default_factory=LimitsConfig)
    # The system, as a package:// URL or a path relative to the task file.
    system: str = DEFAULT_SYSTEM_URL
    # Path speed dS/dt at the start and at the end [m/s] (>= 0).
    start_speed: float = 0.0
    end_speed: float = 0.0
    # Actuation mode (`spacebot.dynamics.modes`): "held" (the jets hold the base
    # still), "free" (jets off, zero momentum, motors only) or "wheels"
    # (jets off, attitude held by the reaction wheels).
    mode: str = "held"
    # The path's frame: "base" (B) or, in free and wheels modes, "inertial"
    # (fixed in space, given in the frame of the spacecraft's start pose).
    frame: str = "base"
    # The end effector's orientation along the path (a pose path); None: the
    # position only.
    orientation: Optional[OrientationConfig] = None
    # How a redundant (7-joint) arm spends its extra joint along a pose path:
    # "posture" (stay near the nominal posture) or "reaction" (least base
    # reaction, the jets' load; Nenchev's reaction null space).  None: posture.
    redundancy: Optional[str] = None
    # The nominal posture [rad], one angle per arm joint; empty: the system's.
    nominal_posture: list[float] = dataclasses.field(default_factory=list)
    # The end effector's speed limit [m/s] (optional): S' <= v on the path.
    max_tip_speed_m_s: Optional[float] = None
    # A payload held at the end effector (None: none).
    payload: Optional[PayloadConfig] = None
    # The largest residual vibration of the system's flexible appendages
    # after the motion [rad] (None: none asked; `spacebot.planning.vibration`).
    max_residual_deflection_rad: Optional[float] = None
    # The least distance [m] between the arm (and payload) and the spacecraft,
    # and between links not joined to each other, along the motion (>= 0).
    clearance_m: float = 0.0
    # Instead of path: the start and goal of a move whose path spacebot finds.
    move: Optional[MoveConfig] = None
    # What the path search minimises: "time" or "propellant" (then within
    # max_time_s).
    objective: str = "time"
    # The longest the move may take [s] (> 0; required by objective: propellant).
    max_time_s: Optional[float] = None


def _principal_moments_as_matrix(root, filename):
    """Rewrites payload.inertia_kgm2 given as three principal moments into
    the diagonal 3x3 list that Drake's reader takes (it cannot read a key
    that is a list of numbers in one file and a list of lists in another);
    refuses (ConfigError) a flat list of another length."""
    import yaml

    for key, value in root.value:
        if key.value == "move" and isinstance(value, yaml.ScalarNode) and (
                value.tag.endswith(":null") or value.value in ("", "~", "null")):
            raise ConfigError(f"{filename}: move needs start and goal (move: {{start: "
                              "{point: [...]}, goal: {point: [...]}})")
        if key.value != "payload" or not isinstance(value, yaml.MappingNode):
            continue
        for i, (k, v) in enumerate(value.value):
            if (k.value == "inertia_kgm2" and isinstance(v, yaml.SequenceNode)
                    and v.value and all(isinstance(x, yaml.ScalarNode) for x in v.value)):
                if len(v.value) != 3:
                    raise ConfigError(
                        f"{filename}: payload.inertia_kgm2 must be three principal "
                        "moments or a 3x3 list, got "
                        f"[{', '.join(x.value for x in v.value)}]")
                zero = yaml.ScalarNode("tag:yaml.org,2002:float", "0.0")
                rows = [yaml.SequenceNode("tag:yaml.org,2002:seq", [
                    x if j == r else zero for j, x in enumerate(v.value)],
                    flow_style=True) for r in range(len(v.value))]
                value.value[i] = (k, yaml.SequenceNode("tag:yaml.org,2002:seq", rows))
    return root


def load_task_config(filename: "os.PathLike | str") -> TaskConfig:
    """Loads and checks a task file (schema: `TaskConfig`)."""
    filename = resolve_url(os.fspath(filename))
    config = LoadTyped(TaskConfig, filename, prepare=_principal_moments_as_matrix)
    check_task_config(config, where=str(filename))
    if not config.system.startswith("package://"):
        config.system = os.fspath(resolve_url(config.system, filename.parent))
    return config


def check_task_config(config: TaskConfig, where: str = "task") -> None:
    """Checks a task's values; raises ConfigError naming the key and value."""
    kinds = [
        name
        for name in ("line", "arc", "spline", "joint_spline", "point")
        if getattr(config.path, name) is not None
    ]
    if config.move is not None:
        if kinds:
            raise ConfigError(
                f"{where}: give either move (spacebot finds the path) or path, not "
                f"both (path has {', '.join(kinds)})")
        check_move_config(config, where)
    elif config.objective != "time" or config.max_time_s is not None:
        raise ConfigError(
            f"{where}: objective and max_time_s are for a move task (move: {{start, "
            "goal}); a task with a path is planned for the least time")
    elif len(kinds) != 1:
        raise ConfigError(
            f"{where}: path must have exactly one of line, arc, spline, "
            f"joint_spline, point; got {kinds or 'none'}"
        )
    if config.elbow_sign not in (1, -1):
        raise ConfigError(
            f"{where}: elbow_sign must be +1 or -1, got {config.elbow_sign!r}"
        )
    CheckPositiveLimit(where, "limits.jet_force_N", config.limits.jet_force_N)
    CheckPositiveLimit(where, "limits.motor_torque_Nm", config.limits.motor_torque_Nm)
    for key in ("max_path_jerk", "max_joint_jerk_rad_s3", "max_torque_rate_Nm_s"):
        CheckPositiveLimit(where, f"limits.{key}", getattr(config.limits, key))
    CheckPositiveLimit(where, "max_residual_deflection_rad",
                       config.max_residual_deflection_rad)
    for key in ("start_speed", "end_speed"):
        value = getattr(config, key)
        if not (math.isfinite(value) and value >= 0):
            raise ConfigError(f"{where}: {key} must be >= 0, got {value!r}")
    check_mode_and_frame(config.mode, config.frame, where)
    CheckPositiveLimit(where, "max_tip_speed_m_s", config.max_tip_speed_m_s)
    CheckNumber("clearance_m", config.clearance_m, low=0.0, where=where)
    if config.payload is not None:
        check_payload_config(config.payload, where)
    if config.redundancy not in (None, "posture", "reaction"):
        raise ConfigError(
            f"{where}: redundancy must be 'posture' or 'reaction', got "
            f"{config.redundancy!r}"
        )


MAX_PAYLOAD_MASS_KG = 1e6
"""The heaviest payload taken [kg] (1000 t, beyond anything an arm has moved:
the station arm berthed the 100 t Shuttle): a larger number is a mistake."""

MAX_PAYLOAD_COM_M = 10.0
"""The farthest a payload's centre of mass may be from E [m]: beyond it, the
number is taken for a mistake (millimetres for metres, a point in B)."""


def check_payload_config(payload: PayloadConfig, where: str = "task") -> None:
    """Checks a payload's values (`PayloadConfig`); raises ConfigError naming
    the key and value: a mass that is negative or not finite, a centre of
    mass not of three finite numbers or farther than MAX_PAYLOAD_COM_M from
    E, an inertia that is not symmetric positive definite (zero: a point
    mass) or breaks the triangle inequality, a shape that is not exactly one
    of box, sphere, cylinder with positive sizes, an empty name."""
    key = "payload.mass_kg"
    if isinstance(payload.mass_kg, bool) or not isinstance(
            payload.mass_kg, (int, float)) or math.isnan(payload.mass_kg):
        raise ConfigError(f"{where}: {key} is required (a mass >= 0 in kg), got "
                          f"{payload.mass_kg!r}")
    CheckNumber(key, payload.mass_kg, low=0.0, high=MAX_PAYLOAD_MASS_KG, where=where)
    com = _numbers(where, "payload.com_E_m", payload.com_E_m, (3,))
    if np.linalg.norm(com) > MAX_PAYLOAD_COM_M:
        raise ConfigError(
            f"{where}: payload.com_E_m must be within {MAX_PAYLOAD_COM_M:g} m of the "
            f"end effector, got {list(payload.com_E_m)!r} ({np.linalg.norm(com):.3g} m)")
    shape = (3,) if np.asarray(payload.inertia_kgm2, dtype=object).ndim == 1 else (3, 3)
    inertia = _numbers(where, "payload.inertia_kgm2", payload.inertia_kgm2, shape)
    if inertia.ndim == 1:
        inertia = np.diag(inertia)
    key, given = "payload.inertia_kgm2", payload.inertia_kgm2
    scale = max(1.0, float(np.max(np.abs(inertia))))
    if np.max(np.abs(inertia - inertia.T)) > 1e-9 * scale:
        raise ConfigError(f"{where}: {key} must be symmetric, got {given!r}")
    if payload.mass_kg == 0.0 and np.any(inertia != 0.0):
        raise ConfigError(
            f"{where}: {key} must be zero for a payload of mass 0 (a shape only), got "
            f"{given!r}")
    moments = np.linalg.eigvalsh(inertia)
    if np.any(inertia != 0.0) and moments[0] <= 0.0:
        raise ConfigError(
            f"{where}: {key} must be positive definite (or all zero: a point mass), "
            f"got {given!r} (principal moments {np.round(moments, 12).tolist()})")
    if moments[0] + moments[1] < moments[2] * (1.0 - 1e-9):
        raise ConfigError(
            f"{where}: {key} breaks the triangle inequality (no body has "
            f"principal moments {np.round(moments, 12).tolist()}: the two smaller "
            "must add up to at least the largest)")
    if payload.shape is not None:
        kinds = [k for k in ("box", "sphere", "cylinder")
                 if getattr(payload.shape, k) is not None]
        if len(kinds) != 1:
            raise ConfigError(
                f"{where}: payload.shape must have exactly one of box: [x, y, z], "
                f"sphere: r, cylinder: [r, length]; got {kinds or 'none'}")
        kind = kinds[0]
        size = {"box": (3,), "sphere": (), "cylinder": (2,)}[kind]
        values = _numbers(where, f"payload.shape.{kind}", getattr(payload.shape, kind),
                          size)
        if np.any(values <= 0.0):
            raise ConfigError(f"{where}: payload.shape.{kind} sizes must be > 0 m, got "
                              f"{getattr(payload.shape, kind)!r}")
    if not isinstance(payload.name, str) or not payload.name.strip() or (
            "::" in payload.name):
        raise ConfigError(f"{where}: payload.name must be a name (no '::'), got "
                          f"{payload.name!r}")


def _numbers(where: str, key: str, value, shape: tuple):
    """value as a float array of shape, finite; ConfigError naming key."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        array = None
    if array is None or array.shape != shape:
        what = {(): "a number", (2,): "2 numbers", (3,): "3 numbers",
                (3, 3): "a 3x3 list"}[shape]
        if key.endswith("inertia_kgm2"):
            what = "three principal moments or a 3x3 list"
        raise ConfigError(f"{where}: {key} must be {what}, got {value!r}")
    if not np.all(np.isfinite(array)):
        raise ConfigError(f"{where}: {key} must be finite, got {value!r}")
    return array


MODES = ("held", "free", "wheels")
FRAMES = ("base", "inertial")


def check_move_config(config: TaskConfig, where: str = "task") -> None:
    """Checks a move task's own keys (`MoveConfig`, objective, max_time_s);
    raises ConfigError naming the key and value.  What needs the robot (the
    joints' count and limits, reach, collisions) is checked by
    `spacebot.search`."""
    for end in ("start", "goal"):
        endpoint = getattr(config.move, end)
        kinds = [k for k in ("point", "joints", "pose") if getattr(endpoint, k) is not None]
        if len(kinds) != 1:
            raise ConfigError(
                f"{where}: move.{end} must have exactly one of point: [x, y, z], "
                f"joints: [...], pose: {{position: [...], rpy_rad: [...]}}; got "
                f"{kinds or 'none'}")
        key = f"move.{end}.{kinds[0]}"
        if endpoint.point is not None:
            _numbers(where, key, endpoint.point, (3,))
        elif endpoint.joints is not None:
            joints = np.asarray(endpoint.joints, dtype=float)
            if joints.ndim != 1 or joints.size == 0 or not np.all(np.isfinite(joints)):
                raise ConfigError(f"{where}: {key} must be finite joint angles [rad], "
                                  f"got {endpoint.joints!r}")
        else:
            pose = endpoint.pose
            _numbers(where, f"{key}.position", pose.position, (3,))
            forms = [k for k in ("quaternion_wxyz", "rotation_matrix", "rpy_rad", "rpy")
                     if getattr(pose, k) is not None]
            if len(forms) != 1:
                raise ConfigError(
                    f"{where}: {key} must have exactly one orientation: "
                    f"quaternion_wxyz, rotation_matrix, rpy_rad or rpy; got "
                    f"{forms or 'none'}")
    if config.frame != "base":
        raise ConfigError(f"{where}: a move is given in the base frame B (frame: base), "
                          f"got frame: {config.frame}")
    if config.start_speed != 0.0 or config.end_speed != 0.0:
        raise ConfigError(f"{where}: a move starts and ends at rest (start_speed and "
                          f"end_speed 0; got {config.start_speed:g} and "
                          f"{config.end_speed:g}): its path, and so S, is found")
    if config.orientation is not None:
        raise ConfigError(f"{where}: orientation is for a task with a path; a move's "
                          "orientations are its ends' poses (move.start.pose, "
                          "move.goal.pose)")
    if config.objective not in OBJECTIVES:
        raise ConfigError(f"{where}: objective must be one of {', '.join(OBJECTIVES)}, "
                          f"got {config.objective!r}")
    CheckPositiveLimit(where, "max_time_s", config.max_time_s)
    if config.objective == "propellant" and config.max_time_s is None:
        raise ConfigError(f"{where}: objective: propellant needs max_time_s (the longest "
                          "the move may take [s])")


def check_mode_and_frame(mode: str, frame: str, where: str = "task") -> None:
    """Refuses (ConfigError) an unknown mode or frame, and an inertial path
    in held mode (the base does not move there: give the path in B)."""
    if mode not in MODES:
        raise ConfigError(
            f"{where}: mode must be one of {', '.join(MODES)}, got {mode!r}")
    if frame not in FRAMES:
        raise ConfigError(
            f"{where}: frame must be one of {', '.join(FRAMES)}, got {frame!r}")
    if frame == "inertial" and mode == "held":
        raise ConfigError(
            f"{where}: frame: inertial needs mode free or wheels (in held mode the "
            "base stays still, so the path is given in the base frame B)")
