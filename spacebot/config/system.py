"""The system file's schema (`SystemConfig`): the robot's SDFormat file, its
jets, motors and reaction wheels, and their checks."""

# No "from __future__ import annotations" here: Drake's yaml_load_typed reads
# the dataclasses' field types, which must be real types, not strings.

import dataclasses
import math
import os
from typing import Optional

import numpy as np

from spacebot.config.files import LoadTyped, RequireKey, Vector3, resolve_url
from spacebot.core.errors import ConfigError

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
class AppendageConfig:
    """A flexible appendage (a solar-array wing, an antenna): a rigid body on a
    hinge of one body of the spacecraft, held by a torsional spring and
    damper.  Positions and axes are in that body's frame B, at zero
    deflection (`spacebot.system.appendages`)."""

    # A name for logs and plots (also its body's name in the plant).
    name: str = ""
    # The body it hangs on (normally the spacecraft's base_body).
    body: str = ""
    # The hinge: a point on its axis and its direction, in B [m].
    hinge_point_B_m: list[float] = dataclasses.field(default_factory=list)
    hinge_axis_B: list[float] = dataclasses.field(default_factory=list)
    # Its first mode with the spacecraft clamped: frequency [Hz] and damping
    # ratio in [0, 1) ...
    frequency_Hz: float = _NAN
    damping_ratio: float = _NAN
    # ... or the hinge's stiffness [N m/rad] and damping [N m s/rad] instead.
    stiffness_Nm_per_rad: Optional[float] = None
    damping_Nms_per_rad: Optional[float] = None
    # Its mass [kg], centre of mass in B [m] and principal moments of inertia
    # about the centre of mass along B's axes [kg m^2], with optional products
    # (Ixy, Ixz, Iyz).  The mass is the appendage's own, beyond the body's.
    mass_kg: float = _NAN
    com_B_m: list[float] = dataclasses.field(default_factory=list)
    inertia_kgm2: list[float] = dataclasses.field(default_factory=list)
    inertia_products_kgm2: list[float] = dataclasses.field(
        default_factory=lambda: [0.0, 0.0, 0.0])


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
    # Optional flexible appendages (passive: planned rigid, simulated flexible).
    appendages: list[AppendageConfig] = dataclasses.field(default_factory=list)


def load_system_config(filename: "os.PathLike | str") -> SystemConfig:
    """Loads and checks a system file (schema: `SystemConfig`)."""
    filename = resolve_url(os.fspath(filename))
    config = LoadTyped(SystemConfig, filename)
    for key in ("model", "base_body", "arm_joints", "end_effector_frame", "jets"):
        RequireKey(filename, key, getattr(config, key))
    if config.inverse_kinematics not in ("paper_closed_form", "newton"):
        raise ConfigError(
            f"{filename}: inverse_kinematics must be 'paper_closed_form' or "
            f"'newton', got {config.inverse_kinematics!r}"
        )
    for i, jet in enumerate(config.jets):
        where = f"jets[{i}]"
        RequireKey(filename, f"{where}.name", jet.name)
        Vector3(filename, f"{where}.p_BJ", jet.p_BJ)
        direction = Vector3(filename, f"{where}.direction_B", jet.direction_B)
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
    check_appendages(config.appendages, filename)
    return config


def check_appendages(appendages: list, filename) -> None:
    """Refuses (ConfigError naming the file and key) an appendage without a
    name or body, a hinge axis of zero length, a frequency that is not
    positive, a damping ratio outside [0, 1), both or neither of the
    (frequency, ratio) and (stiffness, damping) pairs, a mass that is not
    positive, inertia moments that are not positive or break the triangle
    inequality, and repeated names.  Whether the body exists is checked
    where the plant is built (`spacebot.system.appendages`)."""
    names = []
    for i, a in enumerate(appendages):
        where = f"appendages[{i}]"
        RequireKey(filename, f"{where}.name", a.name)
        RequireKey(filename, f"{where}.body", a.body)
        names.append(a.name)
        Vector3(filename, f"{where}.hinge_point_B_m", a.hinge_point_B_m)
        axis = Vector3(filename, f"{where}.hinge_axis_B", a.hinge_axis_B)
        if np.linalg.norm(axis) < 1e-9:
            raise ConfigError(
                f"{filename}: {where}.hinge_axis_B has zero length: {a.hinge_axis_B!r}")
        modal = not (math.isnan(a.frequency_Hz) and math.isnan(a.damping_ratio))
        physical = a.stiffness_Nm_per_rad is not None or a.damping_Nms_per_rad is not None
        if modal == physical:
            raise ConfigError(
                f"{filename}: {where} ({a.name}) needs either frequency_Hz and "
                "damping_ratio or stiffness_Nm_per_rad and damping_Nms_per_rad"
                + (", not both" if modal else ""))
        if modal:
            if not (math.isfinite(a.frequency_Hz) and a.frequency_Hz > 0):
                raise ConfigError(f"{filename}: {where}.frequency_Hz must be a positive "
                                  f"number of hertz, got {a.frequency_Hz!r}")
            if not (math.isfinite(a.damping_ratio) and 0.0 <= a.damping_ratio < 1.0):
                raise ConfigError(f"{filename}: {where}.damping_ratio must be in [0, 1) "
                                  f"(an underdamped mode), got {a.damping_ratio!r}")
        else:
            for key in ("stiffness_Nm_per_rad", "damping_Nms_per_rad"):
                value = getattr(a, key)
                if value is None:
                    raise ConfigError(f"{filename}: {where}.{key} is missing (give "
                                      "both stiffness and damping)")
                stiffness = key.startswith("stiff")
                if not (math.isfinite(value) and (value > 0 if stiffness else value >= 0)):
                    kind = "positive" if stiffness else "zero or positive"
                    raise ConfigError(f"{filename}: {where}.{key} must be {kind}, got "
                                      f"{value!r}")
        if not (math.isfinite(a.mass_kg) and a.mass_kg > 0):
            raise ConfigError(f"{filename}: {where}.mass_kg must be a positive number "
                              f"of kilograms, got {a.mass_kg!r}")
        Vector3(filename, f"{where}.com_B_m", a.com_B_m)
        moments = Vector3(filename, f"{where}.inertia_kgm2", a.inertia_kgm2)
        products = Vector3(filename, f"{where}.inertia_products_kgm2",
                           a.inertia_products_kgm2)
        inertia = np.diag(moments)
        inertia[0, 1] = inertia[1, 0] = products[0]
        inertia[0, 2] = inertia[2, 0] = products[1]
        inertia[1, 2] = inertia[2, 1] = products[2]
        principal = np.linalg.eigvalsh(inertia)
        if principal[0] <= 0 or 2 * principal.max() > principal.sum() * (1 + 1e-9):
            raise ConfigError(
                f"{filename}: {where}: inertia_kgm2 {list(a.inertia_kgm2)!r} (products "
                f"{list(a.inertia_products_kgm2)!r}) is not a body's: its principal "
                "moments must be positive and each at most the sum of the other two")
    if len(set(names)) != len(names):
        twice = sorted({n for n in names if names.count(n) > 1})
        raise ConfigError(f"{filename}: appendages: names must differ, {twice} repeat")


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
        RequireKey(filename, f"{where}.name", wheel.name)
        axis = Vector3(filename, f"{where}.axis_B", wheel.axis_B)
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
