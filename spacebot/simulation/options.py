"""The options of a simulation of a plan (`SimulationOptions`), the named
variants (`VariantOptions`, `VARIANTS`) and their checks.

Units: SI throughout (m, rad, s, N, N m); fractions are relative (0.03 = 3 %).
The options say what the simulated robot is (its departures from the planning
model: body mass, inertia and centre-of-mass errors, jet misalignment and
thrust scale, silent jets, motor limits), how it is controlled (jet
feedforward, the base hold's PD and its sampling, sensing delay and noise,
joint PD, on/off jets) and how the simulation runs (integrator accuracy, log
period, the hold after the plan).  `spacebot.simulation.diagram` builds the
diagram of them, `spacebot.simulation.run.Simulate` runs it.
"""

from __future__ import annotations

import dataclasses
from typing import Optional

import numpy as np

from spacebot.core.errors import ConfigError
from spacebot.dynamics.actuation import Actuation, HeldBase, ParseActuation
from spacebot.planning.accuracy import HOLD_S
from spacebot.simulation.base_hold import ATTITUDE_LAWS
from spacebot.simulation.pwm import PeriodFromHz

VARIANTS = ("nominal", "model-error", "jets-off", "jets-short", "pwm")
# The control rate of on/off (pwm) flight when none is given [Hz].
DEFAULT_PWM_HZ = 50.0
MOTOR_LIMITS = ("plan", "model")

@dataclasses.dataclass
class SimulationOptions:
    """How to simulate a plan.  Fractions are relative (0.03 = 3 %)."""

    # Feed the plan's jet forces forward (False: jets-off).
    jet_feedforward: bool = True
    # PD control of the base pose through the jets, and its law when
    # continuous (`spacebot.simulation.base_hold`): "linear", the rigid-body PD
    # linearised about the held pose (a Drake AffineSystem; with one-way jets
    # the allocation stays in Python), or "rigid-body".
    attitude_control: bool = False
    attitude_law: str = "linear"
    # Bandwidth [rad/s] and damping ratio of the base PD loop; gains follow from
    # the simulated base's mass and inertia (Kp = I w^2, Kd = 2 zeta I w).
    attitude_bandwidth_rad_s: float = 4.0
    attitude_damping: float = 1.0
    # Optional PD tracking of the planned joint angles [N m/rad, N m s/rad].
    joint_kp: float = 0.0
    joint_kd: float = 0.0
    # Simulated jets saturate at the plan's jet limits times this (jets-short:
    # 1/1.2, the plan asks 20 % more than the jets can give).
    jet_capability_scale: float = 1.0
    # Errors of the simulated plant against the planning model: per body name,
    # a fraction on its mass and rotational inertia.
    body_errors: dict = dataclasses.field(default_factory=dict)
    # Seeded random errors within +- this fraction on every body's mass and
    # inertia (independently), added to body_errors.
    random_error_fraction: float = 0.0
    seed: int = 0
    # Jet misalignment: each simulated jet's direction tilted by this angle
    # [rad] about a seeded random axis normal to it.
    jet_misalignment_rad: float = 0.0
    # Simulated jet force per unit command (1: exact).
    jet_force_scale: float = 1.0
    # The simulated motors' torque limits (the Saturation block's and the
    # plant's joint-actuator effort limits): "plan", the limits the plan was
    # made with (the task's motor_torque_Nm, else the robot file's); "model",
    # the robot file's <effort> limits whatever the task asked.
    motor_limits: str = "plan"
    # On/off jets: a pulse-width modulator at this control rate [Hz] between
    # the jets' saturation and the thrusters (None: continuous throttling);
    # the plan's jet forces and motor torques are then played as each
    # period's mean, held (`spacebot.simulation.pwm.PeriodMeanTrajectory`).
    pwm_hz: Optional[float] = None
    # What happens to a pulse shorter than a jet's minimum on-time: carried
    # into the next period (sigma-delta) or dropped.
    pwm_carry_forward: bool = True
    # Time simulated after the plan ends, arm at rest [s].
    hold_s: float = HOLD_S
    # Fly the system's appendages on their sprung hinges (False: welded, the
    # rigid model the plan was made on).
    flexible_appendages: bool = True
    # With flexible appendages: the window after the plan ends over which
    # their residual vibration is measured [s] (the hold is at least this
    # long; None: two periods of the slowest appendage's clamped mode).
    residual_window_s: Optional[float] = None
    # Integrator accuracy (Drake's error-controlled RK3).
    accuracy: float = 1e-9
    # The logs are taken at every grid time of the plan and at least every
    # log_period_s [s] (None: every `simulation_stepping.LOG_GAP_S` where the
    # grid times are further apart, and in the hold).
    log_period_s: Optional[float] = None
    # Dispersions of one run of a Monte Carlo campaign (`spacebot.analysis.montecarlo`).
    # Per body name, fractions on its mass alone and on its rotational inertia
    # alone (added to body_errors), and the offset of its centre of mass in
    # its body frame [m] (3 numbers).
    body_mass_errors: dict = dataclasses.field(default_factory=dict)
    body_inertia_errors: dict = dataclasses.field(default_factory=dict)
    body_com_offsets_m: dict = dataclasses.field(default_factory=dict)
    # Per jet (file order): its tilt [rad] about a seeded random axis normal
    # to it (replaces jet_misalignment_rad), its thrust per unit command
    # (times jet_force_scale).  None: as the scalar options say.
    jet_tilts_rad: Optional[tuple] = None
    jet_thrust_scales: Optional[tuple] = None
    # Jets that give no thrust in the simulated plant, unknown to the plan and
    # to the base hold's allocation (names).
    silent_jets: tuple = ()
    # A sampled base hold: the PD wrench computed every control_period_s [s]
    # from the base pose and rate as measured, held in between (None: a
    # continuous PD on the true state).  What it measures is sensor_delay_s
    # old (rounded to whole periods) and carries seeded Gaussian noise of
    # these standard deviations per axis and sample: attitude [rad], position
    # [m], angular rate [rad/s], velocity [m/s].
    control_period_s: Optional[float] = None
    # A jet failure in flight (`spacebot.analysis.in_flight`): these jets
    # (names) stop at failing_at_s [s] (stuck off: no force), or, with
    # failing_stuck_open, push their largest force from then on; the base hold
    # allocates to the other jets than hold_without_jets (names).
    failing_jets: tuple = ()
    failing_at_s: Optional[float] = None
    failing_stuck_open: bool = False
    hold_without_jets: tuple = ()
    sensor_delay_s: float = 0.0
    attitude_noise_rad: float = 0.0
    position_noise_m: float = 0.0
    rate_noise_rad_s: float = 0.0
    velocity_noise_m_s: float = 0.0

    def check(self):
        self._check_dispersions()

        for key in ("attitude_bandwidth_rad_s", "attitude_damping", "joint_kp",
                    "joint_kd", "random_error_fraction", "jet_misalignment_rad",
                    "hold_s"):
            value = getattr(self, key)
            if not (np.isfinite(value) and value >= 0):
                raise ConfigError(f"simulation option {key} must be >= 0, got {value!r}")
        for key in ("jet_capability_scale", "jet_force_scale", "accuracy",
                    "log_period_s", "residual_window_s"):
            value = getattr(self, key)
            if key in ("log_period_s", "residual_window_s") and value is None:
                continue
            if not (np.isfinite(value) and value > 0):
                raise ConfigError(f"simulation option {key} must be > 0, got {value!r}")
        if self.attitude_law not in ATTITUDE_LAWS:
            raise ConfigError(
                f"simulation option attitude_law must be one of "
                f"{', '.join(ATTITUDE_LAWS)}, got {self.attitude_law!r}"
            )
        if self.motor_limits not in MOTOR_LIMITS:
            raise ConfigError(
                f"simulation option motor_limits must be one of "
                f"{', '.join(MOTOR_LIMITS)}, got {self.motor_limits!r}"
            )
        if self.pwm_hz is not None:
            PeriodFromHz(self.pwm_hz)
        if self.random_error_fraction >= 1:
            raise ConfigError("simulation option random_error_fraction must be < 1")
        for name, value in self.body_errors.items():
            if not (np.isfinite(value) and value > -1):
                raise ConfigError(f"body error of {name!r} must be > -1, got {value!r}")

    def _check_dispersions(self):
        for key in ("sensor_delay_s", "attitude_noise_rad", "position_noise_m",
                    "rate_noise_rad_s", "velocity_noise_m_s"):
            value = getattr(self, key)
            if not (np.isfinite(value) and value >= 0):
                raise ConfigError(f"simulation option {key} must be >= 0, got {value!r}")
        sensing = (self.sensor_delay_s or self.attitude_noise_rad or self.position_noise_m
                   or self.rate_noise_rad_s or self.velocity_noise_m_s)
        if self.control_period_s is None:
            if sensing:
                raise ConfigError(
                    "simulation options: sensor noise and delay need a sampled base "
                    "hold (control_period_s)")
        elif not (np.isfinite(self.control_period_s) and self.control_period_s > 0):
            raise ConfigError(
                f"simulation option control_period_s must be > 0, got "
                f"{self.control_period_s!r}")
        for key in ("body_mass_errors", "body_inertia_errors"):
            for name, value in getattr(self, key).items():
                if not (np.isfinite(value) and value > -1):
                    raise ConfigError(f"{key} of {name!r} must be > -1, got {value!r}")
        for name, value in self.body_com_offsets_m.items():
            if np.shape(value) != (3,) or not np.all(np.isfinite(value)):
                raise ConfigError(
                    f"body_com_offsets_m of {name!r} must be 3 finite numbers [m], "
                    f"got {value!r}")
        for key in ("jet_tilts_rad", "jet_thrust_scales"):
            value = getattr(self, key)
            ok = value is None or np.all(np.isfinite(value) & (np.asarray(value) >= 0))
            if not ok:
                raise ConfigError(f"simulation option {key} must be >= 0, got {value!r}")


def VariantOptions(variant: str, mode: "Actuation | str" = HeldBase,
                   **overrides) -> SimulationOptions:
    """The options of a named variant (`simulate --variant`) for a plan of
    an actuation (`spacebot.dynamics.actuation`; or its mode name).

    nominal: feedforward alone.  model-error: seeded random +-3 % errors on
    every body's mass and inertia, with PD attitude control.  jets-off: no jet
    feedforward, no control.  jets-short: the plan asks 20 % more jet force
    than the simulated jets give.

    In free mode the accuracy is at most 1e-9 (unless overridden): nothing
    holds the base there, and its motion and the zero momentum are the
    integration's (measured on the free reference plan at 1e-6: the momentum
    1.1e-8 of the arm's, the final base attitude 6e-10 rad apart between the
    plan and the same plan twice as slow; at 1e-9: 9.9e-11 and 1.3e-12).  In
    wheels mode the wheels hold the attitude and 1e-6 keeps it (and the
    wheels' limits) to the tests' bounds.
    """
    presets = {
        # Error control at 1e-6: stepping at the grid times keeps the nominal
        # base still to ~1e-9 m at any accuracy up to 1e-4 (measured); the
        # model-error metrics move by < 1e-4 of themselves from 1e-9.
        "nominal": {"accuracy": 1e-6},
        "model-error": {"random_error_fraction": 0.03, "attitude_control": True,
                        "accuracy": 1e-6},
        "jets-off": {"jet_feedforward": False},
        "jets-short": {"jet_capability_scale": 1.0 / 1.2},
        "pwm": {"pwm_hz": DEFAULT_PWM_HZ},
    }
    if variant not in presets:
        raise ConfigError(
            f"unknown variant {variant!r}; choose one of {', '.join(VARIANTS)}"
        )
    preset = dict(presets[variant])
    if not ParseActuation(mode, "VariantOptions").holds_attitude:
        preset["accuracy"] = min(preset.get("accuracy", 1e-9), 1e-9)
    options = SimulationOptions(**{**preset, **overrides})
    options.check()
    return options


def ResidualWindow(options: SimulationOptions, appendages: list) -> float:
    """The window after the motion over which appendages' residual vibration
    is measured [s]: options.residual_window_s, or two periods of the slowest
    appendage's clamped mode (0 without appendages)."""
    if not appendages or not options.flexible_appendages:
        return 0.0
    if options.residual_window_s is not None:
        return float(options.residual_window_s)
    return 2.0 / min(a.clamped_frequency_Hz for a in appendages)


def WithResidualHold(options: SimulationOptions, appendages: list) -> SimulationOptions:
    """options, its hold lengthened to the residual window (`ResidualWindow`)
    where that is longer."""
    window = ResidualWindow(options, appendages)
    if window <= options.hold_s:
        return options
    return dataclasses.replace(options, hold_s=window)
