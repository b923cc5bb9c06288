"""Verification by simulation: the plan fed forward into the full nonlinear model.

`MakeSimulationDiagram` builds, in Drake's order (plant, parse, finalize,
controllers, build):

    plan T*(t) ──► jet feedforward ──►(+)──► Saturation ──► Propeller jets ──► plant
                                      ▲
    plant state ──► BaseHoldController (PD on base pose, through the allocation)
    plan T*(t) ──► joint torques (+ optional joint PD) ──► Saturation ──► plant

The simulated actuators are the planned ones: the jets saturate at the plan's
jet limits, and the motors at the plan's motor limits -- both in the
Saturation block and in the plant itself, whose joint actuators' effort limits
(MultibodyPlant clamps its actuation input to them; parsed from the SDFormat
file's ``<effort>``) are set to the plan's.  So a task that raises a motor
limit above the robot file's simulates motors of that strength, the answer to
"what if my motors gave 21 N m".  `SimulationOptions.motor_limits = "model"`
keeps the robot file's motors instead (a modelling error: the plan asks for
motors the robot does not have).

The simulated plant may differ from the planning model (modelling errors: body
masses and inertias, jet misalignment and force scale) and its jets may be
weaker than the plan assumes (jets-short) or silent (jets-off).
`Simulate` runs it and returns a `SimulationResult` with the logged arrays and
the metrics (largest base displacement [m] and rotation [rad], largest
distance of the end effector from the path [m], the jets' and motors' largest
demand over capability).  The demand over capability of jets and motors is
taken on the logged commands and on the feedforward T*(t) the simulator
applies, sampled densely inside every interval (so that an excess between
grid points shows).
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from typing import Optional

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant, Propeller, PropellerInfo
from pydrake.multibody.tree import RotationalInertia, SpatialInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import (
    Adder,
    ConstantVectorSource,
    Demultiplexer,
    Gain,
    LogVectorOutput,
    MatrixGain,
    Saturation,
    TrajectorySource,
)
from pydrake.trajectories import PiecewisePolynomial

from spacebot.dynamics import model_signature
from spacebot.errors import ConfigError
from spacebot.kinematics import SolvePathKinematics
from spacebot.limits import MOTOR
from spacebot.model import AddSpaceRobot, SpaceRobot, paper_angles_from_rotation
from spacebot.paths import PolylinePath
from spacebot.planning.plan import Plan
from spacebot.pwm import AdvanceThroughSwitches
from spacebot.simulation_jets import (
    AddImpulseIntegrator,
    AddPulseWidthModulation,
    FeedbackAllocation,
)
from spacebot.simulation_modes import (
    AddWheelDrive,
    CheckModeOptions,
    InitialVelocities,
    ModeResult,
    PlanMode,
)
from spacebot.simulation_result import SimulationResult

_logger = logging.getLogger(__name__)

VARIANTS = ("nominal", "model-error", "jets-off", "jets-short", "pwm")
# The control rate of on/off (pwm) flight when none is given [Hz].
DEFAULT_PWM_HZ = 50.0
MOTOR_LIMITS = ("plan", "model")

# Samples of the feedforward T*(t) per plan interval for the demand over
# capability: T*(t) is a cubic on each interval, whose largest departure from
# the limits inside it is found to ~0.5 % of that departure.
FEEDFORWARD_SAMPLES_PER_INTERVAL = 16


@dataclasses.dataclass
class SimulationOptions:
    """How to simulate a plan.  Fractions are relative (0.03 = 3 %)."""

    # Feed the plan's jet forces forward (False: jets-off).
    jet_feedforward: bool = True
    # PD control of the base pose through the jets.
    attitude_control: bool = False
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
    # the jets' saturation and the thrusters (None: continuous throttling).
    pwm_hz: Optional[float] = None
    # What happens to a pulse shorter than a jet's minimum on-time: carried
    # into the next period (sigma-delta) or dropped.
    pwm_carry_forward: bool = True
    # Time simulated after the plan ends, arm at rest [s].
    hold_s: float = 0.5
    # Integrator accuracy (Drake's error-controlled RK3) and log period [s].
    accuracy: float = 1e-9
    log_period_s: float = 2e-3
    # Dispersions of one run of a Monte Carlo campaign (`spacebot.montecarlo`).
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
                    "log_period_s"):
            value = getattr(self, key)
            if not (np.isfinite(value) and value > 0):
                raise ConfigError(f"simulation option {key} must be > 0, got {value!r}")
        if self.motor_limits not in MOTOR_LIMITS:
            raise ConfigError(
                f"simulation option motor_limits must be one of "
                f"{', '.join(MOTOR_LIMITS)}, got {self.motor_limits!r}"
            )
        if self.pwm_hz is not None:
            from spacebot.pwm import PeriodFromHz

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


def VariantOptions(variant: str, mode: str = "held", **overrides) -> SimulationOptions:
    """The options of a named variant (`simulate --variant`) for a plan of
    mode (`spacebot.modes`).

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
    if mode == "free":
        preset["accuracy"] = min(preset.get("accuracy", 1e-9), 1e-9)
    options = SimulationOptions(**{**preset, **overrides})
    options.check()
    return options


class BaseHoldController(LeafSystem):
    """PD on the base pose: wrench about the base centre of mass -> jet commands.

    Input ``state`` (plant state); output ``jet_commands`` (nj) [N].
    The error is taken against the base's initial pose X_WB0.

    The base's pose and velocity are read straight from its floating joint's
    state (quaternion wxyz and p_WBo; w_WB_W and v_WBo_W), in NumPy: no plant
    context is touched in the loop (`CalcBaseHoldWrench` is the same law
    through the plant, for the cross-check).
    """

    def __init__(self, robot: SpaceRobot, kp_rot, kd_rot, kp_pos, kd_pos, X_WB0,
                 jets=None):
        super().__init__()
        self._robot = robot
        self._gains = (np.asarray(kp_rot), np.asarray(kd_rot), kp_pos, kd_pos)
        self._R_WB0 = X_WB0.rotation()
        self._R_B0W = X_WB0.rotation().inverse().matrix()
        self._p_WBcm0 = X_WB0.multiply(robot.p_BBcm_B)
        nq = robot.plant.num_positions()
        self._q_at = robot.base_q_start
        self._v_at = nq + robot.base_v_start
        self._allocate = FeedbackAllocation(robot.jets if jets is None else jets)
        # Floats for `_fast_wrench`.
        self._c_B = tuple(float(c) for c in robot.p_BBcm_B)
        self._p0 = tuple(float(c) for c in self._p_WBcm0)
        self._kp_rot = tuple(float(k) for k in np.broadcast_to(self._gains[0], 3))
        self._kd_rot = tuple(float(k) for k in np.broadcast_to(self._gains[1], 3))
        self._rotated = not np.array_equal(self._R_B0W, np.eye(3))
        nx = robot.plant.num_multibody_states()
        self._state = self.DeclareVectorInputPort("state", nx)
        self._DeclareOutput()

    def _DeclareOutput(self):
        self.DeclareVectorOutputPort("jet_commands", self._robot.num_jets, self._calc)

    def _calc(self, context, output):
        output.SetFromVector(self._allocate(self._fast_wrench(self._state.Eval(context))))

    def _fast_wrench(self, x) -> np.ndarray:
        """`_wrench` of `_measure`(x) (6,), in float arithmetic: the callback
        runs at every integrator stage, and NumPy's per-call cost on
        3-vectors was most of it (the same numbers to rounding; the
        cross-check is `CalcBaseHoldWrench`)."""
        i, j = self._q_at, self._v_at
        qw, qx, qy, qz, px, py, pz = x[i : i + 7].tolist()
        wx, wy, wz, vx, vy, vz = x[j : j + 6].tolist()
        n = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        qw, qx, qy, qz = qw * n, qx * n, qy * n, qz * n
        r00, r01, r02 = 1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), \
            2 * (qx * qz + qw * qy)
        r10, r11, r12 = 2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), \
            2 * (qy * qz - qw * qx)
        r20, r21, r22 = 2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), \
            1 - 2 * (qx * qx + qy * qy)
        R = ((r00, r01, r02), (r10, r11, r12), (r20, r21, r22))
        cx, cy, cz = self._c_B
        # p_BoBcm_W = R c; v_WBcm = v + w x p_BoBcm_W.
        bx = r00 * cx + r01 * cy + r02 * cz
        by = r10 * cx + r11 * cy + r12 * cz
        bz = r20 * cx + r21 * cy + r22 * cz
        ux, uy, uz = vx + wy * bz - wz * by, vy + wz * bx - wx * bz, vz + wx * by - wy * bx
        if self._rotated:
            tx, ty, tz = _rotation_vector(np.array(R) @ self._R_B0W).tolist()
        else:
            # _rotation_vector(R) in floats, for the small angles of a held base.
            k0, k1, k2 = 0.5 * (r21 - r12), 0.5 * (r02 - r20), 0.5 * (r10 - r01)
            sin = math.sqrt(k0 * k0 + k1 * k1 + k2 * k2)
            cos = 0.5 * (r00 + r11 + r22 - 1.0)
            if sin > 1e-6 or cos > 0:
                angle = math.atan2(sin, cos)
                f = angle / sin if sin > 1e-12 else 1.0 + angle * angle / 6.0
                tx, ty, tz = f * k0, f * k1, f * k2
            else:
                tx, ty, tz = _rotation_vector(np.array(R)).tolist()
        kr0, kr1, kr2 = self._kp_rot
        kd0, kd1, kd2 = self._kd_rot
        kp, kd = self._gains[2], self._gains[3]
        ex, ey, ez = px + bx - self._p0[0], py + by - self._p0[1], pz + bz - self._p0[2]
        fx, fy, fz = -kp * ex - kd * ux, -kp * ey - kd * uy, -kp * ez - kd * uz
        # M_B = -kp_rot (R^T theta) - kd_rot (R^T w);  F_B = R^T f.
        return np.array([
            -kr0 * (r00 * tx + r10 * ty + r20 * tz) - kd0 * (r00 * wx + r10 * wy
                                                             + r20 * wz),
            -kr1 * (r01 * tx + r11 * ty + r21 * tz) - kd1 * (r01 * wx + r11 * wy
                                                             + r21 * wz),
            -kr2 * (r02 * tx + r12 * ty + r22 * tz) - kd2 * (r02 * wx + r12 * wy
                                                             + r22 * wz),
            r00 * fx + r10 * fy + r20 * fz,
            r01 * fx + r11 * fy + r21 * fz,
            r02 * fx + r12 * fy + r22 * fz,
        ])

    def _measure(self, x):
        """(R_WB, theta_W, w_W, p_WBcm, v_WBcm) of plant state x, in float
        arithmetic (a callback at every integrator stage: NumPy's per-call
        cost on 3-vectors is most of it)."""
        i, j = self._q_at, self._v_at
        R_WB = _rotation_from_quaternion(x[i : i + 4])
        p_WBo, w_W, v_WBo = x[i + 4 : i + 7], x[j : j + 3], x[j + 3 : j + 6]
        p_BoBcm_W = R_WB @ self._robot.p_BBcm_B
        theta_W = _rotation_vector(R_WB @ self._R_B0W)
        v_WBcm = v_WBo + _cross(w_W, p_BoBcm_W)
        return R_WB, theta_W, w_W, p_WBo + p_BoBcm_W, v_WBcm

    def _wrench(self, R_WB, theta_W, w_W, p_WBcm, v_WBcm):
        kp_rot, kd_rot, kp_pos, kd_pos = self._gains
        R_BW = R_WB.T
        M_B = -kp_rot * (R_BW @ theta_W) - kd_rot * (R_BW @ w_W)
        F_B = R_BW @ (-kp_pos * (p_WBcm - self._p_WBcm0) - kd_pos * v_WBcm)
        return np.concatenate([M_B, F_B])

    def CalcBaseHoldWrench(self, x: np.ndarray) -> np.ndarray:
        """The same wrench [M; F] about Bcm in B (6,) at plant state x, through
        the plant's kinematics and Drake's AngleAxis (slow; for tests)."""
        robot, plant = self._robot, self._robot.plant
        context = plant.CreateDefaultContext()
        plant.SetPositionsAndVelocities(context, x)
        X_WB = plant.EvalBodyPoseInWorld(context, robot.base_body)
        V_WB = plant.EvalBodySpatialVelocityInWorld(context, robot.base_body)
        R_WB = X_WB.rotation()
        error = (R_WB.multiply(self._R_WB0.inverse())).ToAngleAxis()
        v_WBcm = V_WB.Shift(R_WB.multiply(robot.p_BBcm_B)).translational()
        return self._wrench(
            R_WB.matrix(), error.axis() * error.angle(), V_WB.rotational(),
            X_WB.multiply(robot.p_BBcm_B), v_WBcm,
        )


class SampledBaseHoldController(BaseHoldController):
    """The base hold of `BaseHoldController` as a flight computer runs it:
    every period [s] it measures the base's attitude error, position, angular
    rate and velocity (12 numbers), adds seeded Gaussian noise of standard
    deviations noise (12,), and commands the wrench of the measurement taken
    delay_steps periods before, held until the next period (a zero-order
    hold).  The attitude it uses to express the wrench in B is the measured
    one, exp(theta) R_WB0.  Noise sample k belongs to the period starting at
    k period, so a run is the same whatever the integrator does.
    """

    def __init__(self, robot, kp_rot, kd_rot, kp_pos, kd_pos, X_WB0, jets=None, *,
                 period: float, delay_steps: int = 0, noise=np.zeros(12),
                 duration: float = 0.0, seed: int = 0):
        self._period = float(period)
        self._delay_steps = int(delay_steps)
        self._nj = robot.num_jets
        ticks = int(math.ceil(duration / period)) + 2
        sigma = np.asarray(noise, dtype=float)
        self._noise = (np.random.default_rng(seed + 2).normal(size=(ticks, 12)) * sigma
                       if np.any(sigma) else np.zeros((ticks, 12)))
        super().__init__(robot, kp_rot, kd_rot, kp_pos, kd_pos, X_WB0, jets)

    def _DeclareOutput(self):
        size = self._nj + 12 * self._delay_steps
        self._xd = self.DeclareDiscreteState(np.zeros(size))
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
        self.DeclareVectorOutputPort("jet_commands", self._nj, self._held,
                                     prerequisites_of_calc={self.xd_ticket()})

    def _held(self, context, output):
        output.SetFromVector(context.get_discrete_state(self._xd).value()[: self._nj])

    def _update(self, context, discrete_state):
        _, theta_W, w_W, p_WBcm, v_WBcm = self._measure(self._state.Eval(context))
        tick = min(int(round(context.get_time() / self._period)), len(self._noise) - 1)
        measured = np.concatenate([theta_W, p_WBcm - self._p_WBcm0, w_W, v_WBcm])
        measured += self._noise[tick]
        old = context.get_discrete_state(self._xd).value()
        fifo = np.concatenate([old[self._nj :], measured])
        used, fifo = fifo[:12], fifo[12:]
        theta, p, w, v = used[:3], used[3:6], used[6:9], used[9:]
        R_WB = _rotation_from_vector(theta) @ self._R_WB0.matrix()
        forces = self._allocate(self._wrench(R_WB, theta, w, p + self._p_WBcm0, v))
        discrete_state.get_mutable_vector(self._xd).SetFromVector(
            np.concatenate([forces, fifo]))


def _rotation_from_vector(theta: np.ndarray) -> np.ndarray:
    """R (3x3) of the rotation vector theta (3,) [rad] (Rodrigues' formula;
    the inverse of `_rotation_vector`)."""
    x, y, z = theta.tolist()
    angle = math.sqrt(x * x + y * y + z * z)
    if angle == 0.0:
        return np.eye(3)
    x, y, z = x / angle, y / angle, z / angle
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b of two 3-vectors (np.cross costs ~10x more at this size)."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def _rotation_from_quaternion(wxyz: np.ndarray) -> np.ndarray:
    """R (3x3) of a quaternion [w, x, y, z] (normalized here)."""
    w, x, y, z = wxyz.tolist()
    n = 1.0 / math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w * n, x * n, y * n, z * n
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def _rotation_vector(R: np.ndarray) -> np.ndarray:
    """The axis times the angle (3,) [rad] of a rotation R (3x3), angle in
    [0, pi): from the skew part, exact to rounding for the small errors of
    a held base, and through the symmetric part near pi."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R.tolist()
    k0, k1, k2 = 0.5 * (r21 - r12), 0.5 * (r02 - r20), 0.5 * (r10 - r01)
    s = math.sqrt(k0 * k0 + k1 * k1 + k2 * k2)
    c = 0.5 * (r00 + r11 + r22 - 1.0)
    angle = math.atan2(s, c)
    if s > 1e-6 or c > 0:
        # angle / sin(angle), with its series near zero.
        factor = angle / s if s > 1e-12 else 1.0 + angle * angle / 6.0
        return np.array([factor * k0, factor * k1, factor * k2])
    skew = np.array([k0, k1, k2])
    # Near pi: the axis from the largest column of R + I.
    B = R + np.eye(3)
    axis = B[:, int(np.argmax(np.diag(B)))]
    axis = axis if axis @ skew >= 0 else -axis
    return angle * axis / np.linalg.norm(axis)


def _apply_errors(robot: SpaceRobot, context, options: SimulationOptions):
    plant = robot.plant
    errors = dict(options.body_errors)
    rng = np.random.default_rng(options.seed)
    instance = robot.base_body.model_instance()
    bodies = [plant.get_body(i) for i in plant.GetBodyIndices(instance)]
    names = {b.name() for b in bodies}
    unknown = set(errors) - names
    if unknown:
        raise ConfigError(f"body_errors names unknown bodies {sorted(unknown)}")
    for key in ("body_mass_errors", "body_inertia_errors", "body_com_offsets_m"):
        unknown = set(getattr(options, key)) - names
        if unknown:
            raise ConfigError(f"{key} names unknown bodies {sorted(unknown)}; the "
                              f"bodies are {', '.join(sorted(names))}")
    for body in bodies:
        M = body.CalcSpatialInertiaInBodyFrame(context)
        if M.get_mass() == 0:
            continue
        f_mass = errors.get(body.name(), 0.0)
        f_inertia = errors.get(body.name(), 0.0)
        if options.random_error_fraction:
            p = options.random_error_fraction
            f_mass += rng.uniform(-p, p)
            f_inertia += rng.uniform(-p, p)
        f_mass += options.body_mass_errors.get(body.name(), 0.0)
        f_inertia += options.body_inertia_errors.get(body.name(), 0.0)
        mass = M.get_mass() * (1 + f_mass)
        p_BoBcm = M.get_com()
        J = M.Shift(p_BoBcm).CalcRotationalInertia().CopyToFullMatrix3() * (1 + f_inertia)
        # The central inertia moves with an offset centre of mass.
        p_BoBcm = p_BoBcm + np.asarray(options.body_com_offsets_m.get(body.name(),
                                                                      np.zeros(3)))
        I_Bcm = RotationalInertia(J[0, 0], J[1, 1], J[2, 2], J[0, 1], J[0, 2], J[1, 2])
        new = SpatialInertia.MakeFromCentralInertia(mass, p_BoBcm, I_Bcm)
        body.SetSpatialInertiaInBodyFrame(context, new)


def _jet_infos(robot: SpaceRobot, options: SimulationOptions) -> list[PropellerInfo]:
    nj = robot.num_jets
    tilts = (np.full(nj, options.jet_misalignment_rad) if options.jet_tilts_rad is None
             else np.asarray(options.jet_tilts_rad, dtype=float))
    scales = options.jet_force_scale * (
        np.ones(nj) if options.jet_thrust_scales is None
        else np.asarray(options.jet_thrust_scales, dtype=float))
    for key, values in (("jet_tilts_rad", tilts), ("jet_thrust_scales", scales)):
        if values.shape != (nj,):
            raise ConfigError(f"simulation option {key} needs one number per jet "
                              f"({nj}), got {values.size}")
    unknown = [n for n in options.silent_jets if n not in robot.jets.names]
    if unknown:
        raise ConfigError(f"silent jet {unknown[0]!r} is not a jet; the jets are "
                          f"{', '.join(robot.jets.names)}")
    scales = np.where([n in options.silent_jets for n in robot.jets.names], 0.0, scales)
    if np.all(tilts == 0) and np.all(scales == 1):
        return robot.PropellerInfos()
    rng = np.random.default_rng(options.seed + 1)
    infos = []
    for p_BcmJ, u, tilt, scale in zip(robot.p_BcmJ_B, robot.u_B, tilts, scales):
        axis = np.cross(u, rng.normal(size=3))
        axis /= np.linalg.norm(axis)
        R = RotationMatrix(AngleAxis(tilt, axis))
        u_sim = R.multiply(u)
        X_BP = RigidTransform(
            RotationMatrix.MakeFromOneVector(u_sim, 2), p_BcmJ + robot.p_BBcm_B
        )
        infos.append(
            PropellerInfo(robot.base_body.index(), X_BP,
                          thrust_ratio=float(scale), moment_ratio=0.0)
        )
    return infos


class _Diagram:
    """The built diagram with its kept ports, logs and simulated robot."""


def MakeSimulationDiagram(plan: Plan, options: SimulationOptions,
                          system=None) -> _Diagram:
    """The Drake diagram that simulates plan (see the module docstring).

    system: the simulated robot's system file (default: the plan's).  A plan
    made for another model is refused.
    """
    options.check()
    if plan.problem is None:
        raise ConfigError("the plan has no problem attached; load it with its task")
    CheckModeOptions(plan, options)  # jets-off modes: no jet feedback
    planning_robot = plan.problem.robot
    builder = DiagramBuilder()
    plant = builder.AddSystem(MultibodyPlant(time_step=0.0))
    robot = AddSpaceRobot(
        plant, planning_robot.config if system is None else system,
        wheel_bodies=PlanMode(plan) == "wheels",
    )
    # Compare masses and jet geometry (not the file name) with the plan's model.
    ours = model_signature(robot).split("|", 1)[1]
    if ours != plan.problem.dynamics.model_signature.split("|", 1)[1]:
        raise ConfigError(
            "the plan was made for another model than the simulated one "
            f"({plan.problem.dynamics.system_file} vs {robot.system_file})"
        )
    nj, na = robot.num_jets, robot.num_arm_joints
    feedforward_trajectory = plan.FeedforwardTrajectory(hold_s=options.hold_s)
    feedforward = builder.AddSystem(TrajectorySource(feedforward_trajectory))
    split = builder.AddSystem(Demultiplexer([nj, na]))
    builder.Connect(feedforward.get_output_port(), split.get_input_port())
    jet_ff = split.get_output_port(0)
    if not options.jet_feedforward:
        zero = builder.AddSystem(Gain(0.0, nj))
        builder.Connect(jet_ff, zero.get_input_port())
        jet_ff = zero.get_output_port()
    # Feedback.
    if options.attitude_control:
        context = plant.CreateDefaultContext()
        _apply_errors(robot, context, dataclasses.replace(options))  # sizes the gains
        w, zeta = options.attitude_bandwidth_rad_s, options.attitude_damping
        M_base = robot.base_body.CalcSpatialInertiaInBodyFrame(context)
        I_full = M_base.Shift(M_base.get_com()).CalcRotationalInertia().CopyToFullMatrix3()
        I_base = np.diag(I_full)
        mass = plant.CalcTotalMass(context)
        gains = (robot, I_base * w**2, 2 * zeta * I_base * w, mass * w**2,
                 2 * zeta * mass * w, RigidTransform(), plan.problem.dynamics.jets)
        controller = builder.AddSystem(
            BaseHoldController(*gains) if options.control_period_s is None
            else _SampledController(gains, plan, options))
        builder.Connect(plant.get_state_output_port(), controller.get_input_port())
        jet_fb = controller.get_output_port()
    else:
        jet_fb = builder.AddSystem(ConstantVectorSource(np.zeros(nj))).get_output_port()
    total = builder.AddSystem(Adder(2, nj))
    builder.Connect(jet_ff, total.get_input_port(0))
    builder.Connect(jet_fb, total.get_input_port(1))
    # The jets saturate at the limits they were planned with (a failed jet:
    # at zero; a one-way jet: at [0, max]); a plan with a control margin used
    # (1 - margin) of them.
    planned_jets = plan.problem.dynamics.jets
    full = plan.problem.dynamics.actuator_scale
    cap_lo = planned_jets.lower * (options.jet_capability_scale * full)
    cap_hi = planned_jets.upper * (options.jet_capability_scale * full)
    jet_sat = builder.AddSystem(Saturation(cap_lo, cap_hi))
    builder.Connect(total.get_output_port(), jet_sat.get_input_port())
    applied = jet_sat.get_output_port()
    out = _Diagram()
    out.modulator = None
    if options.pwm_hz is not None:
        applied, out.modulator = AddPulseWidthModulation(
            builder, applied, planned_jets, cap_lo, cap_hi, options)
    jets = builder.AddSystem(Propeller(_jet_infos(robot, options)))
    builder.Connect(applied, jets.get_command_input_port())
    impulse = AddImpulseIntegrator(builder, applied, nj)
    builder.Connect(plant.get_body_poses_output_port(), jets.get_body_poses_input_port())
    builder.Connect(jets.get_spatial_forces_output_port(),
                    plant.get_applied_spatial_force_input_port())
    # Motors: feedforward (+ joint PD), saturated at the motor limits.
    tau_port = split.get_output_port(1)
    if options.joint_kp or options.joint_kd:
        joint_pd = _AddJointPd(builder, plant, robot, plan, options)
        tau_sum = builder.AddSystem(Adder(2, na))
        builder.Connect(tau_port, tau_sum.get_input_port(0))
        builder.Connect(joint_pd.get_output_port(), tau_sum.get_input_port(1))
        tau_port = tau_sum.get_output_port()
    tau_lim = _motor_limits(robot, plan, options)
    motor_sat = builder.AddSystem(Saturation(-tau_lim, tau_lim))
    builder.Connect(tau_port, motor_sat.get_input_port())
    actuation = _actuation_matrix(robot)
    to_actuators = builder.AddSystem(MatrixGain(actuation))
    builder.Connect(motor_sat.get_output_port(), to_actuators.get_input_port())
    builder.Connect(to_actuators.get_output_port(), plant.get_actuation_input_port())
    period = options.log_period_s
    out.logs = {
        "state": LogVectorOutput(plant.get_state_output_port(), builder, period),
        "jet_ff": LogVectorOutput(jet_ff, builder, period),
        "jet_fb": LogVectorOutput(jet_fb, builder, period),
        "jet_applied": LogVectorOutput(applied, builder, period),
        "tau": LogVectorOutput(motor_sat.get_output_port(), builder, period),
        "tau_demand": LogVectorOutput(tau_port, builder, period),
    }
    AddWheelDrive(builder, plan, robot, options, out.logs)  # wheels mode only
    out.feedforward = feedforward_trajectory  # what the source plays
    out.impulse = impulse
    out.diagram = builder.Build()
    out.robot = robot
    out.plant = plant
    out.jet_lower, out.jet_upper = cap_lo, cap_hi
    out.jet_capability = np.maximum(np.abs(cap_lo), np.abs(cap_hi))
    out.motor_capability = tau_lim
    return out


def _SampledController(gains, plan: Plan, options: SimulationOptions):
    period = options.control_period_s
    noise = np.repeat([options.attitude_noise_rad, options.position_noise_m,
                       options.rate_noise_rad_s, options.velocity_noise_m_s], 3)
    return SampledBaseHoldController(
        *gains, period=period, delay_steps=int(round(options.sensor_delay_s / period)),
        noise=noise, duration=plan.duration + options.hold_s, seed=options.seed)


def _motor_limits(robot: SpaceRobot, plan: Plan, options: SimulationOptions):
    """The simulated motors' stall torques (na,) [N m], set as the effort
    limits of the simulated plant's joint actuators (MultibodyPlant clamps
    its actuation input to them) so that the plant and the Saturation block
    agree: the plan's motor limits, or with motor_limits = "model" the robot
    file's."""
    dyn = plan.problem.dynamics
    if options.motor_limits == "model":
        tau_lim = np.asarray(robot.motor_max_Nm, dtype=float)
    else:
        motor = np.array([g == MOTOR for g in dyn.row_groups])
        tau_lim = np.maximum(np.abs(dyn.upper[:, motor]),
                             np.abs(dyn.lower[:, motor])).max(axis=0) * dyn.actuator_scale
    plant = robot.plant
    by_joint = {plant.get_joint_actuator(i).joint().index(): plant.get_joint_actuator(i)
                for i in plant.GetJointActuatorIndices()}
    for joint, limit in zip(robot.arm_joints, tau_lim):
        by_joint[joint.index()].set_effort_limit(float(limit))
    return tau_lim


def _actuation_matrix(robot: SpaceRobot) -> np.ndarray:
    """Maps arm torques (joint order) to the plant's actuation vector."""
    plant = robot.plant
    B = np.zeros((plant.num_actuated_dofs(), robot.num_arm_joints))
    for column, joint in enumerate(robot.arm_joints):
        for i in plant.GetJointActuatorIndices():
            actuator = plant.get_joint_actuator(i)
            if actuator.joint().index() == joint.index():
                B[actuator.input_start(), column] = 1.0
    return B


def HeldJointTrajectory(plan: Plan) -> PiecewisePolynomial:
    """The plan's q(t), then q(T) held still: a plan that ends moving
    (end_speed > 0) is followed by a hold at rest, not at q'(T) (Drake clamps
    a trajectory's derivative at its end value too)."""
    trajectory = plan.JointTrajectory()
    T = trajectory.end_time()
    q_T = trajectory.value(T)
    trajectory.ConcatenateInTime(
        PiecewisePolynomial.ZeroOrderHold([T, T + 1.0], np.hstack([q_T, q_T])))
    return trajectory


def _AddJointPd(builder, plant, robot: SpaceRobot, plan: Plan, options):
    """Optional PD tracking of the planned joint angles (off by default), in
    Drake's own systems: the planned [q; q'] from a TrajectorySource of the
    joint trajectory (`HeldJointTrajectory`: at rest after the plan), the arm's
    [q; v] picked from the plant state by a MatrixGain, and a PidController
    (no integral term); returns the controller (output: the joint torques)."""
    from pydrake.systems.controllers import PidController

    na = robot.num_arm_joints
    reference = builder.AddSystem(
        TrajectorySource(HeldJointTrajectory(plan), output_derivative_order=1))
    nq, nx = plant.num_positions(), plant.num_multibody_states()
    pick = np.zeros((2 * na, nx))
    pick[np.arange(na), robot.arm_q_indices] = 1.0
    pick[na + np.arange(na), nq + robot.arm_v_indices] = 1.0
    arm_state = builder.AddSystem(MatrixGain(pick))
    pd = builder.AddSystem(PidController(np.full(na, options.joint_kp), np.zeros(na),
                                         np.full(na, options.joint_kd)))
    builder.Connect(plant.get_state_output_port(), arm_state.get_input_port())
    builder.Connect(arm_state.get_output_port(), pd.get_input_port_estimated_state())
    builder.Connect(reference.get_output_port(), pd.get_input_port_desired_state())
    return pd


def _orientation_error(plan: Plan, t: np.ndarray, q: np.ndarray):
    """On a pose path, the tool's rotation angle (M,) [rad] from the path's
    orientation at the plan's S(t) (S = L after the plan; forward kinematics
    of the simulated q in B); None on a position path."""
    from spacebot.arm_kinematics import PoseErrors
    from spacebot.orientation import PosePath

    path = plan.problem.path
    if not isinstance(path, PosePath):
        return None
    s, _, _ = plan.PathStateAt(np.minimum(t, plan.duration))
    return PoseErrors(plan.problem.robot, path, s, q)[1]


def _path_distance(plan: Plan, p_BE: np.ndarray) -> np.ndarray:
    """Distance of points (M, 3) from the planned end-effector path [m].

    Task-space paths: `Path.Project` (exact to rounding).  Joint-space paths:
    the projection onto the polyline through the end effector's positions at
    20001 path points (chord error ~1e-9 m).
    """
    problem = plan.problem
    path = problem.path
    if path.space == "task":
        return path.Project(p_BE)[1]
    fine = np.linspace(0.0, path.length, 20001)
    image = SolvePathKinematics(
        problem.robot, path, fine, problem.elbow_sign, problem.singularity_tolerance,
        q_guess=problem.dynamics.kinematics.q[0],
    ).p_BE
    return PolylinePath(image, where="the end effector's path").Project(p_BE)[1]


def _sample_feedforward(plan: Plan, feedforward, jet_feedforward: bool):
    """(t (P,), T* (P, K), qdot (P, na), at_grid (P,)): the feedforward
    trajectory and the planned joint rates at FEEDFORWARD_SAMPLES_PER_INTERVAL
    points of every plan interval from its start, and just before its end
    (inside it: a piecewise polynomial takes the next segment at a break);
    at_grid marks the interval ends."""
    n = FEEDFORWARD_SAMPLES_PER_INTERVAL
    r = np.append(np.arange(n) / n, 1.0 - 1e-9)
    dt = np.diff(plan.t)
    t = (plan.t[:-1, None] + dt[:, None] * r[None, :]).ravel()
    T = feedforward.vector_values(t).T
    if not jet_feedforward:
        T[:, : plan.problem.dynamics.jets.num_jets] = 0.0
    qdot = plan.JointTrajectory().derivative(1).vector_values(t).T
    at_grid = np.tile((r == 0) | (r == r[-1]), len(dt))
    return t, T, qdot, at_grid


def _stop_times(t: np.ndarray, end: float) -> np.ndarray:
    """Where the simulator stops: just before and at every grid time t (N,)
    after the first, then at end.

    The feedforward T*(t) jumps at the grid times (S'' does), and a Runge-Kutta
    step evaluates its input at both of its ends.  A step that ends exactly at
    a jump would see the next interval's value there (a piecewise polynomial
    takes the right segment at a break), one that straddles it would see
    both: either costs O(step x jump) of error, which error control can only
    shrink with many small steps.  Stopping at t_k - delta, then at t_k, keeps
    every step on one interval's smooth cubic, except a step of delta
    (1e-6 of the shortest interval) whose error is O(delta x jump).
    """
    breaks = np.asarray(t, dtype=float)[1:]
    delta = 1e-6 * float(np.min(np.diff(t)))
    stops = np.column_stack([breaks - delta, breaks]).ravel()
    return np.concatenate([stops[stops > 0], [end]]) if end > breaks[-1] else stops


def Simulate(plan: Plan, variant: str = "nominal",
             options: Optional[SimulationOptions] = None, system=None) -> SimulationResult:
    """Simulates plan in the full nonlinear model; returns the logs and metrics.

    options default to `VariantOptions(variant, mode)` for the plan's mode.
    """
    if options is None:
        mode = "held" if plan.problem is None else plan.problem.dynamics.mode
        options = VariantOptions(variant, mode)
    elif variant not in VARIANTS:
        raise ConfigError(
            f"unknown variant {variant!r}; choose one of {', '.join(VARIANTS)}"
        )
    built = MakeSimulationDiagram(plan, options, system)
    robot, plant = built.robot, built.plant
    ff_t, ff_T, ff_qdot, ff_at_grid = _sample_feedforward(
        plan, built.feedforward, options.jet_feedforward
    )
    simulator = Simulator(built.diagram)
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    _apply_errors(robot, plant_context, options)
    q0 = robot.FullPositions(plan.problem.dynamics.kinematics.q[0])
    v0 = robot.FullVelocities(plan.problem.dynamics.kinematics.dq[0] * plan.sdot[0])
    v0 = InitialVelocities(plan, robot, v0)  # free, wheels: the base moves
    plant.SetPositions(plant_context, q0)
    plant.SetVelocities(plant_context, v0)
    integrator = simulator.get_mutable_integrator()
    integrator.set_target_accuracy(options.accuracy)
    if built.modulator is not None:
        context.SetAccuracy(options.accuracy)  # the modulator's switch-offs
    simulator.Initialize()
    end = plan.duration + options.hold_s
    started = time.perf_counter()
    for stop in _stop_times(plan.t, end):
        if built.modulator is None:
            simulator.AdvanceTo(stop)
        else:
            AdvanceThroughSwitches(simulator, built.modulator, stop)
    wall = time.perf_counter() - started
    logs = {k: v.FindLog(context) for k, v in built.logs.items()}
    impulse = np.array(built.impulse.GetMyContextFromRoot(context)
                       .get_continuous_state_vector().CopyToVector())
    t = logs["state"].sample_times()
    x = logs["state"].data().T
    ctx = plant.CreateDefaultContext()
    _apply_errors(robot, ctx, options)
    base_p, angles, rotation, p_BE, momentum, p_W = [], [], [], [], [], []
    for xi in x:
        plant.SetPositionsAndVelocities(ctx, xi)
        X_WB = plant.EvalBodyPoseInWorld(ctx, robot.base_body)
        base_p.append(X_WB.multiply(robot.p_BBcm_B))
        R = X_WB.rotation()
        angles.append(paper_angles_from_rotation(R.matrix()))
        rotation.append(R.ToAngleAxis().angle())
        p_WE = plant.CalcPointsPositions(ctx, robot.end_effector_frame, np.zeros(3),
                                         plant.world_frame())[:, 0]
        p_BE.append(X_WB.inverse().multiply(p_WE))
        p_W.append(p_WE)
        p_WScm = plant.CalcCenterOfMassPositionInWorld(ctx)
        h = plant.CalcSpatialMomentumInWorldAboutPoint(ctx, p_WScm)
        momentum.append(np.concatenate([h.rotational(), h.translational()]))
    base_p = np.array(base_p)
    p_BE = np.array(p_BE)
    result = SimulationResult(
        variant=variant,
        options=options,
        t=t,
        base_position=base_p - base_p[0],
        base_angles=np.array(angles),
        base_rotation=np.array(rotation),
        q=x[:, robot.arm_q_indices],
        qdot=x[:, plant.num_positions() + robot.arm_v_indices],
        p_BE=p_BE,
        path_error=_path_distance(plan, p_BE),
        orientation_error=_orientation_error(plan, t, x[:, robot.arm_q_indices]),
        jet_feedforward=logs["jet_ff"].data().T,
        jet_feedback=logs["jet_fb"].data().T,
        jet_applied=logs["jet_applied"].data().T,
        jet_capability_N=built.jet_capability,
        jet_lower_N=built.jet_lower,
        jet_upper_N=built.jet_upper,
        joint_torque_demand=logs["tau_demand"].data().T,
        joint_torque=logs["tau"].data().T,
        motor_capability_Nm=built.motor_capability,
        motor_free_speed_rad_s=np.asarray(robot.motor_free_speed_rad_s, dtype=float),
        feedforward_t=ff_t,
        feedforward_Tstar=ff_T,
        feedforward_qdot=ff_qdot,
        feedforward_at_grid=ff_at_grid,
        actuator_names=list(robot.limit_names),
        momentum=np.array(momentum),
        jet_impulse_Ns=impulse,
        jet_isp_s=np.array(plan.problem.dynamics.jets.isp_s, dtype=float),
        plan_duration_s=plan.duration,
        wall_time_s=wall,
    )
    result = ModeResult(result, plan, robot, logs, x, np.array(p_W))
    _logger.info(
        "%s: base %.3g m, %.3g rad, path error %.3g m, real-time factor %.1f",
        variant, result.max_base_displacement_m, result.max_base_rotation_rad,
        result.max_path_error_m, result.real_time_factor,
    )
    return result
