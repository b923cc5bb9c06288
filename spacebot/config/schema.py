"""Configuration schemas: dataclasses loaded with Drake's ``yaml_load_typed``.

Every file spacebot reads (system files, task files) is described here, once.
Unknown keys are errors; missing required fields and non-physical values are
reported naming the file, the key and the value.
"""


import dataclasses
import importlib.resources
import math
import os
from pathlib import Path
from typing import Optional

import numpy as np
from pydrake.common.yaml import yaml_load_typed

from spacebot.core.checks import CheckPositiveLimit
from spacebot.core.errors import ConfigError

MODELS_DIR = Path(importlib.resources.files("spacebot.models"))
"""The ``models/`` folder (installed as ``spacebot.models``), the Drake package
``spacebot``: a real directory, as Drake's package map needs one."""

PACKAGE_XML = MODELS_DIR / "package.xml"
DEFAULT_SYSTEM_URL = "package://spacebot/paper_system.yaml"
REFERENCE_TASK_URL = "package://spacebot/tasks/reference.yaml"

_NAN = math.nan


@dataclasses.dataclass
class JetConfig:
    """One reaction jet: a line of action fixed in the base frame B."""

    # A name for logs and plots.
    name: str = ""
    # A point on the jet's line of action, in B [m] (which point does not matter).
    p_BJ: list[float] = dataclasses.field(default_factory=list)
    # The direction of positive force, in B (any non-zero length; normalised).
    direction_B: list[float] = dataclasses.field(default_factory=list)
    # Force limits along direction_B [N]: min_force_N = 0 for a one-way jet
    # (it only pushes along direction_B), min_force_N < 0 < max_force_N for a
    # two-way jet.
    min_force_N: float = _NAN
    max_force_N: float = _NAN
    # Specific impulse [s] (optional: without it propellant is reported as
    # null and the feedforward minimises total impulse instead).
    isp_s: Optional[float] = None
    # Shortest pulse the valve can fire [s] (optional; on/off flight only).
    min_on_time_s: float = 0.0


@dataclasses.dataclass
class MotorConfig:
    """An optional torque-speed line for one joint motor (the paper's eq. 8).

    |tau| <= tau_max (1 - |omega| / free_speed_rad_s), with tau_max the effort
    limit of the joint in the SDFormat file.
    """

    # The arm joint this motor drives (a name in SystemConfig.arm_joints).
    joint: str = ""
    # The no-load speed of the motor [rad/s]; .inf for no speed dependence.
    free_speed_rad_s: float = math.inf


@dataclasses.dataclass
class ReactionWheelConfig:
    """One reaction wheel, its spin axis fixed in the base frame B."""

    # A name for logs and plots.
    name: str = ""
    # The spin axis in B (any non-zero length; normalised).  Positive wheel
    # torque spins the wheel up about it (and pushes the base about -axis_B).
    axis_B: list[float] = dataclasses.field(default_factory=list)
    # The largest torque the wheel's motor makes, either way [N m].
    max_torque_Nm: float = _NAN
    # The largest angular momentum the wheel stores, either way [N m s].
    max_momentum_Nms: float = _NAN
    # Optional top speed [rad/s]: the simulated wheel's spin inertia is
    # max_momentum_Nms / max_speed_rad_s (`spacebot.system.wheels`).
    max_speed_rad_s: Optional[float] = None


@dataclasses.dataclass
class SystemConfig:
    """A space manipulator: robot model, arm, end effector and jets."""

    # The SDFormat robot, as a package:// URL or a path relative to this file.
    model: str = ""
    # The spacecraft body; it must have no joint to the world (free floating).
    base_body: str = ""
    # The arm's joints, base to tip (revolute, each with an actuator).
    arm_joints: list[str] = dataclasses.field(default_factory=list)
    # The end-effector frame E; task paths give p_BE.
    end_effector_frame: str = ""
    # "paper_closed_form" (roll + planar two-link arm) or "newton" (any arm).
    inverse_kinematics: str = "newton"
    # The reaction jets, in the order of T*.
    jets: list[JetConfig] = dataclasses.field(default_factory=list)
    # Optional torque-speed lines of the joint motors.
    motors: list[MotorConfig] = dataclasses.field(default_factory=list)
    # Optional reaction wheels (at least three, spanning 3-D): `mode: wheels`.
    reaction_wheels: list[ReactionWheelConfig] = dataclasses.field(
        default_factory=list)
    # The arm's nominal posture [rad] (one angle per arm joint; optional): the
    # start of the inverse kinematics of pose paths and the target of the
    # "posture" redundancy objective (`spacebot.kinematics.pose`).
    nominal_posture: list[float] = dataclasses.field(default_factory=list)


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


def resolve_url(url: str, relative_to: Optional[Path] = None) -> Path:
    """Returns the file behind a ``package://spacebot/...`` URL or a path.

    Relative paths are taken relative to ``relative_to`` (a folder).
    """
    if url.startswith("package://"):
        from pydrake.multibody.parsing import PackageMap

        package_map = PackageMap.MakeEmpty()
        package_map.AddPackageXml(str(PACKAGE_XML))
        try:
            return Path(package_map.ResolveUrl(url))
        except RuntimeError as e:
            raise ConfigError(f"cannot resolve {url!r}: {e}") from None
    path = Path(url)
    if not path.is_absolute() and relative_to is not None:
        path = relative_to / path
    return path


def _compose(filename: Path):
    """The YAML node tree of filename (ConfigError for unreadable or malformed
    YAML, an empty file, a root that is not a mapping, a key given twice)."""
    import yaml

    try:
        root = yaml.compose(filename.read_text(encoding="utf-8"), Loader=yaml.SafeLoader)
    except UnicodeDecodeError as e:
        raise ConfigError(f"{filename}: not a text file ({e.reason})") from None
    except yaml.YAMLError as e:
        message = " ".join(str(e).split())
        raise ConfigError(f"{filename}: malformed YAML: {message}") from None
    if root is None:
        raise ConfigError(f"{filename}: the file is empty")
    if not isinstance(root, yaml.MappingNode):
        kind = "a list" if isinstance(root, yaml.SequenceNode) else f"{root.value!r}"
        raise ConfigError(f"{filename}: must be a mapping of keys (key: value), got {kind}")
    stack = [root]
    while stack:
        node = stack.pop()
        if isinstance(node, yaml.MappingNode):
            seen = set()
            for key, value in node.value:
                name = getattr(key, "value", None)
                if isinstance(name, str) and name in seen:
                    raise ConfigError(
                        f"{filename}: line {key.start_mark.line + 1}: key {name!r} "
                        "is given twice"
                    )
                seen.add(name)
                stack.append(value)
        elif isinstance(node, yaml.SequenceNode):
            stack.extend(node.value)
    return root


def _type_problem(schema, node, where: str = "") -> Optional[str]:
    """The first key unknown to schema, or value whose type does not fit it, in
    the YAML node tree, as "key: expected ..., got ..." (None when all fit).
    Used to name the key when Drake's reader refuses without saying where."""
    import typing

    import yaml

    origin = typing.get_origin(schema)
    args = typing.get_args(schema)
    if origin is typing.Union:  # Optional[X]
        if isinstance(node, yaml.ScalarNode) and node.tag.endswith(":null"):
            return None
        return _type_problem([a for a in args if a is not type(None)][0], node, where)
    if dataclasses.is_dataclass(schema):
        if not isinstance(node, yaml.MappingNode):
            return f"{where or 'the file'}: expected a mapping of keys, got {node.value!r}"
        hints = typing.get_type_hints(schema)
        for key, value in node.value:
            if key.value not in hints:
                return (
                    f"{where or 'top level'}: unknown key {key.value!r} (known: "
                    f"{', '.join(hints)})"
                )
            name = f"{where}.{key.value}" if where else key.value
            problem = _type_problem(hints[key.value], value, name)
            if problem:
                return problem
        return None
    if origin is list:
        if not isinstance(node, yaml.SequenceNode):
            return f"{where}: expected a list, got {node.value!r}"
        for i, item in enumerate(node.value):
            problem = _type_problem(args[0], item, f"{where}[{i}]")
            if problem:
                return problem
        return None
    if not isinstance(node, yaml.ScalarNode):
        return f"{where}: expected a single value, got a {node.id}"
    if schema is float and not node.tag.endswith((":float", ":int")):
        return f"{where}: expected a number, got {node.value!r}"
    if schema is int and not node.tag.endswith(":int"):
        return f"{where}: expected an integer, got {node.value!r}"
    return None


def _load(schema, filename: Path):
    filename = Path(filename)
    if filename.is_dir():
        raise ConfigError(f"{filename}: is a folder, not a file")
    if not filename.is_file():
        raise ConfigError(f"{filename}: no such file")
    root = _compose(filename)
    try:
        return yaml_load_typed(schema=schema, filename=os.fspath(filename))
    except (RuntimeError, ValueError, TypeError) as e:
        message = _type_problem(schema, root) or " ".join(str(e).split())
        raise ConfigError(f"{filename}: {message}") from None
    except Exception as e:  # yaml.YAMLError and friends from the YAML reader.
        message = " ".join(str(e).split())
        raise ConfigError(f"{filename}: malformed YAML: {message}") from None


def _vector(filename, key, value, size=3) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.shape != (size,):
        raise ConfigError(
            f"{filename}: {key} must have {size} numbers, got {list(value)!r}"
        )
    if not np.all(np.isfinite(array)):
        raise ConfigError(f"{filename}: {key} must be finite, got {list(value)!r}")
    return array


def _require(filename, key, value):
    if value in ("", None) or (isinstance(value, list) and not value):
        raise ConfigError(f"{filename}: required key {key!r} is missing")


def load_system_config(filename: "os.PathLike | str") -> SystemConfig:
    """Loads and checks a system file (schema: `SystemConfig`)."""
    filename = resolve_url(os.fspath(filename))
    config = _load(SystemConfig, filename)
    for key in ("model", "base_body", "arm_joints", "end_effector_frame", "jets"):
        _require(filename, key, getattr(config, key))
    if config.inverse_kinematics not in ("paper_closed_form", "newton"):
        raise ConfigError(
            f"{filename}: inverse_kinematics must be 'paper_closed_form' or "
            f"'newton', got {config.inverse_kinematics!r}"
        )
    for i, jet in enumerate(config.jets):
        where = f"jets[{i}]"
        _require(filename, f"{where}.name", jet.name)
        _vector(filename, f"{where}.p_BJ", jet.p_BJ)
        direction = _vector(filename, f"{where}.direction_B", jet.direction_B)
        if np.linalg.norm(direction) < 1e-9:
            raise ConfigError(
                f"{filename}: {where}.direction_B has zero length: {jet.direction_B!r}"
            )
        for key in ("min_force_N", "max_force_N"):
            value = getattr(jet, key)
            if not math.isfinite(value):
                raise ConfigError(
                    f"{filename}: {where}.{key} is missing or not finite ({value!r})"
                )
        if jet.max_force_N == 0 and jet.min_force_N == 0:
            raise ConfigError(
                f"{filename}: {where} ({jet.name}) has zero range (min_force_N = "
                "max_force_N = 0): it can give no force"
            )
        if not jet.max_force_N > 0:
            raise ConfigError(
                f"{filename}: {where}.max_force_N must be positive, got "
                f"{jet.max_force_N!r}"
            )
        if not jet.min_force_N <= 0:
            raise ConfigError(
                f"{filename}: {where}.min_force_N must be 0 (one-way jet) or "
                f"negative (two-way jet), got {jet.min_force_N!r}"
            )
        if jet.isp_s is not None and not (
            isinstance(jet.isp_s, (int, float)) and math.isfinite(jet.isp_s)
            and jet.isp_s > 0
        ):
            raise ConfigError(
                f"{filename}: {where}.isp_s must be a positive number of seconds, "
                f"got {jet.isp_s!r}"
            )
        if not (math.isfinite(jet.min_on_time_s) and jet.min_on_time_s >= 0):
            raise ConfigError(
                f"{filename}: {where}.min_on_time_s must be zero or a positive "
                f"number of seconds, got {jet.min_on_time_s!r}"
            )
    names = [jet.name for jet in config.jets]
    if len(set(names)) != len(names):
        twice = sorted({n for n in names if names.count(n) > 1})
        raise ConfigError(f"{filename}: jets: names must differ, {twice} repeat")
    if len(config.jets) < 6:
        raise ConfigError(
            f"{filename}: jets: {len(config.jets)} jets cannot hold the base; a "
            "base wrench has 6 components, so at least 6 jets are needed"
        )
    for i, motor in enumerate(config.motors):
        if motor.joint not in config.arm_joints:
            raise ConfigError(
                f"{filename}: motors[{i}].joint {motor.joint!r} is not one of "
                f"arm_joints {config.arm_joints!r}"
            )
        if not motor.free_speed_rad_s > 0:
            raise ConfigError(
                f"{filename}: motors[{i}].free_speed_rad_s must be positive, got "
                f"{motor.free_speed_rad_s!r}"
            )
    check_reaction_wheels(config.reaction_wheels, filename)
    return config


def check_reaction_wheels(wheels: list, filename) -> None:
    """Refuses (ConfigError naming the file and key) wheels without a name,
    with an axis that is not 3 finite numbers or has zero length, with
    limits that are not positive and finite, with repeated names, fewer
    than three, or axes that do not span 3-D (no torque about some axis)."""
    if not wheels:
        return
    axes = []
    for i, wheel in enumerate(wheels):
        where = f"reaction_wheels[{i}]"
        _require(filename, f"{where}.name", wheel.name)
        axis = _vector(filename, f"{where}.axis_B", wheel.axis_B)
        if np.linalg.norm(axis) < 1e-9:
            raise ConfigError(
                f"{filename}: {where}.axis_B has zero length: {wheel.axis_B!r}")
        axes.append(axis / np.linalg.norm(axis))
        for key in ("max_torque_Nm", "max_momentum_Nms", "max_speed_rad_s"):
            value = getattr(wheel, key)
            if key == "max_speed_rad_s" and value is None:
                continue
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(
                    f"{filename}: {where}.{key} must be a positive number, got "
                    f"{value!r}")
    names = [wheel.name for wheel in wheels]
    if len(set(names)) != len(names):
        twice = sorted({n for n in names if names.count(n) > 1})
        raise ConfigError(
            f"{filename}: reaction_wheels: names must differ, {twice} repeat")
    if len(wheels) < 3:
        raise ConfigError(
            f"{filename}: reaction_wheels: {len(wheels)} wheels cannot hold the "
            "attitude; a torque has 3 components, so at least 3 wheels are needed")
    _, sv, vt = np.linalg.svd(np.array(axes))
    if sv[-1] < 1e-6 * sv[0]:
        lost = np.round(vt[-1], 6) + 0.0
        raise ConfigError(
            f"{filename}: reaction_wheels: the axes do not span 3-D; no wheel "
            f"makes torque about {lost.tolist()} in B")


def load_task_config(filename: "os.PathLike | str") -> TaskConfig:
    """Loads and checks a task file (schema: `TaskConfig`)."""
    filename = resolve_url(os.fspath(filename))
    config = _load(TaskConfig, filename)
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
    if len(kinds) != 1:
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
    for key in ("start_speed", "end_speed"):
        value = getattr(config, key)
        if not (math.isfinite(value) and value >= 0):
            raise ConfigError(f"{where}: {key} must be >= 0, got {value!r}")
    check_mode_and_frame(config.mode, config.frame, where)
    CheckPositiveLimit(where, "max_tip_speed_m_s", config.max_tip_speed_m_s)
    if config.redundancy not in (None, "posture", "reaction"):
        raise ConfigError(
            f"{where}: redundancy must be 'posture' or 'reaction', got "
            f"{config.redundancy!r}"
        )


MODES = ("held", "free", "wheels")
FRAMES = ("base", "inertial")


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


@dataclasses.dataclass
class MassModelConfig:
    """A linear actuator mass model for sizing (assumptions, not data).

    The actuator mass of a design is
    num_jets * jet_kg_per_N * F + num_motors * motor_kg_per_Nm * tau
    for a jet force limit F [N] and a motor torque limit tau [N m].
    """

    # Mass of one jet per N of its force limit [kg/N].
    jet_kg_per_N: float = _NAN
    # Mass of one joint motor (with its gearing) per N m of its torque limit [kg/(N m)].
    motor_kg_per_Nm: float = _NAN


DEFAULT_MASS_MODEL_URL = "package://spacebot/sizing_mass_model.yaml"


def check_mass_model(config: MassModelConfig, where: str = "mass model") -> None:
    """Raises ConfigError unless both coefficients are positive and finite."""
    for key in ("jet_kg_per_N", "motor_kg_per_Nm"):
        value = getattr(config, key)
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ConfigError(
                f"{where}: {key} must be a positive number of kg, got {value!r} (a "
                "zero or negative coefficient makes that actuator free and the "
                "lightest design unbounded)"
            )


def load_mass_model(filename: "os.PathLike | str" = DEFAULT_MASS_MODEL_URL
                    ) -> MassModelConfig:
    """Loads and checks a mass model file (schema: `MassModelConfig`)."""
    filename = resolve_url(os.fspath(filename))
    config = _load(MassModelConfig, filename)
    check_mass_model(config, where=str(filename))
    return config


@dataclasses.dataclass
class RequirementsConfig:
    """What a Monte Carlo run must meet to succeed (`spacebot.analysis.montecarlo`)."""

    # Largest displacement of the base centre of mass over the run [m].
    max_base_displacement_m: float = 2e-3
    # Largest rotation of the base over the run [rad].
    max_base_rotation_rad: float = 2e-3
    # Largest distance of the end effector from the planned path [m].
    max_path_error_m: float = 5e-3
    # Pose paths only: the tool's largest rotation from the path's
    # orientation at the plan's S(t) [rad].
    max_orientation_error_rad: float = 5e-3


@dataclasses.dataclass
class DispersionConfig:
    """The dispersions of a Monte Carlo campaign and its requirements.

    Spreads are standard deviations of Gaussians truncated at 3 sigma, drawn
    independently per body, per jet and per run; 0 turns one off.
    """

    # Each body's mass and rotational inertia: relative errors (0.03 = 3 %).
    mass_fraction: float = 0.03
    inertia_fraction: float = 0.05
    # Each body's centre of mass: offset per axis of its body frame [m].
    com_offset_m: float = 0.005
    # Each jet's direction: tilt about a random axis normal to it [rad]
    # (0.0087 rad = 0.5 degrees), and its thrust per unit command: relative.
    jet_misalignment_rad: float = 0.0087
    jet_thrust_fraction: float = 0.02
    # Probability that one jet of a run (any, equally likely) gives no
    # thrust, unknown to the plan and to the base hold (0..1).
    failed_jet_probability: float = 0.0
    # The base hold's control rate [Hz] and PD bandwidth [rad/s].
    control_rate_hz: float = 100.0
    attitude_bandwidth_rad_s: float = 4.0
    # PD tracking of the planned joint angles by the motors [N m/rad, N m s/rad]
    # (0, 0: the motors play the plan's torques alone).
    joint_kp: float = 200.0
    joint_kd: float = 40.0
    # The base pose and rate the base hold sees: delay uniform in
    # [0, max] (whole control periods) [s], and white noise per axis and
    # sample: attitude [rad], position [m], angular rate [rad/s], velocity [m/s].
    sensor_delay_max_s: float = 0.02
    attitude_noise_rad: float = 1e-4
    position_noise_m: float = 1e-4
    rate_noise_rad_s: float = 1e-5
    velocity_noise_m_s: float = 1e-5
    # On/off (PWM) flight at this control rate [Hz]; null: throttled jets.
    pwm_hz: Optional[float] = None
    # The requirements each run is judged against.
    requirements: RequirementsConfig = dataclasses.field(
        default_factory=RequirementsConfig)


DEFAULT_DISPERSIONS_URL = "package://spacebot/dispersions.yaml"

# Spreads of DispersionConfig that are fractions: a 3-sigma error must stay
# above -100 %.
_FRACTION_SPREADS = ("mass_fraction", "inertia_fraction", "jet_thrust_fraction")


def check_dispersion_config(config: DispersionConfig, where: str = "dispersions") -> None:
    """Raises ConfigError naming the key and value of a negative or non-finite
    spread, a probability outside [0, 1], a non-positive rate or requirement."""
    for field in dataclasses.fields(DispersionConfig):
        key, value = field.name, getattr(config, field.name)
        if key in ("requirements", "pwm_hz", "control_rate_hz",
                   "failed_jet_probability"):
            continue
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
            raise ConfigError(f"{where}: {key} must be a spread >= 0, got {value!r}")
    for key in _FRACTION_SPREADS:
        if getattr(config, key) >= 1.0 / 3.0:
            raise ConfigError(
                f"{where}: {key} must be < 1/3 (a 3-sigma error of -100 % or more "
                f"would make it vanish), got {getattr(config, key)!r}")
    p = config.failed_jet_probability
    if not (isinstance(p, (int, float)) and 0.0 <= p <= 1.0):
        raise ConfigError(f"{where}: failed_jet_probability must be in [0, 1], got {p!r}")
    for key in ("control_rate_hz", "pwm_hz"):
        value = getattr(config, key)
        if value is not None and not (math.isfinite(value) and value > 0):
            raise ConfigError(f"{where}: {key} must be > 0 Hz, got {value!r}")
    for field in dataclasses.fields(RequirementsConfig):
        value = getattr(config.requirements, field.name)
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ConfigError(
                f"{where}: requirements.{field.name} must be > 0, got {value!r}")


def load_dispersion_config(filename: "os.PathLike | str" = DEFAULT_DISPERSIONS_URL
                           ) -> DispersionConfig:
    """Loads and checks a dispersion file (schema: `DispersionConfig`; keys
    not given keep their defaults, unknown keys are errors)."""
    filename = resolve_url(os.fspath(filename))
    config = _load(DispersionConfig, filename)
    check_dispersion_config(config, where=str(filename))
    return config
