"""The schemas of studies over tasks: the actuator mass model of sizing
(`MassModelConfig`) and the Monte Carlo dispersions (`DispersionConfig`)."""

# No "from __future__ import annotations" here: Drake's yaml_load_typed reads
# the dataclasses' field types, which must be real types, not strings.

import dataclasses
import math
import os
from typing import Optional

from spacebot.config.files import LoadTyped, resolve_url
from spacebot.core.errors import ConfigError

_NAN = math.nan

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
    config = LoadTyped(MassModelConfig, filename)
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
    # A payload held at the end effector (a task's payload), instead of the
    # three above: its mass, relative (a real client's mass is known to a few
    # per cent; its inertia scales with the drawn mass, times inertia_fraction
    # for its shape), and its centre of mass, per axis of E [m].
    payload_mass_fraction: float = 0.03
    payload_com_m: float = 0.01
    # Each jet's direction: tilt about a random axis normal to it [rad]
    # (0.0087 rad = 0.5 degrees), and its thrust per unit command: relative.
    jet_misalignment_rad: float = 0.0087
    jet_thrust_fraction: float = 0.02
    # Probability that one jet of a run (any, equally likely) gives no
    # thrust, unknown to the plan and to the base hold (0..1).
    failed_jet_probability: float = 0.0
    # Probability that one jet of a run (any working one, equally likely)
    # fails in flight, stuck off at a time uniform over the plan; detected one
    # base-hold period later, the rest of the path is replanned
    # (`spacebot.analysis.in_flight`) (0..1).
    jet_failure_probability: float = 0.0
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
_FRACTION_SPREADS = ("mass_fraction", "inertia_fraction", "payload_mass_fraction",
                     "jet_thrust_fraction")


def check_dispersion_config(config: DispersionConfig, where: str = "dispersions") -> None:
    """Raises ConfigError naming the key and value of a negative or non-finite
    spread, a probability outside [0, 1], a non-positive rate or requirement."""
    for field in dataclasses.fields(DispersionConfig):
        key, value = field.name, getattr(config, field.name)
        if key in ("requirements", "pwm_hz", "control_rate_hz",
                   "failed_jet_probability", "jet_failure_probability"):
            continue
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
            raise ConfigError(f"{where}: {key} must be a spread >= 0, got {value!r}")
    for key in _FRACTION_SPREADS:
        if getattr(config, key) >= 1.0 / 3.0:
            raise ConfigError(
                f"{where}: {key} must be < 1/3 (a 3-sigma error of -100 % or more "
                f"would make it vanish), got {getattr(config, key)!r}")
    for key in ("failed_jet_probability", "jet_failure_probability"):
        p = getattr(config, key)
        if not (isinstance(p, (int, float)) and 0.0 <= p <= 1.0):
            raise ConfigError(f"{where}: {key} must be in [0, 1], got {p!r}")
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
    config = LoadTyped(DispersionConfig, filename)
    check_dispersion_config(config, where=str(filename))
    return config
