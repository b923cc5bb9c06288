"""Verification by simulation: the plan fed forward into the full nonlinear model.

`MakeSimulationDiagram` builds, in Drake's order (plant, parse, finalize,
controllers, build):

    plan T*(t) ──► jet feedforward ──►(+)──► Saturation ──► Propeller jets ──► plant
                                      ▲
    plant state ──► base hold (PD on base pose, through the allocation: `base_hold`)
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
import time
from typing import Optional

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant, Propeller, PropellerInfo
from pydrake.multibody.tree import RotationalInertia, SpatialInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import (
    Adder,
    ConstantVectorSource,
    Demultiplexer,
    Gain,
    MatrixGain,
    Saturation,
    TrajectorySource,
)
from pydrake.trajectories import PiecewisePolynomial

from spacebot.simulation.base_hold import ATTITUDE_LAWS, AddBaseHold, MakeSampledBaseHold
from spacebot.dynamics.path_dynamics import model_signature
from spacebot.core.errors import ConfigError
from spacebot.kinematics.position import SolvePathKinematics
from spacebot.core.limits import MOTOR
from spacebot.system.model import AddSpaceRobot, SpaceRobot, paper_angles_from_rotation
from spacebot.path.orientation import RotationAngle
from spacebot.path.curves import PolylinePath
from spacebot.planning.plan import Plan
from spacebot.simulation.jets import (
    AddImpulseIntegrator,
    AddPulseWidthModulation,
    JetImpulse,
)
from spacebot.simulation.modes import (
    AddWheelDrive,
    CheckModeOptions,
    InitialVelocities,
    ModeResult,
    PlanMode,
)
from spacebot.simulation.result import SimulationResult
from spacebot.simulation.stepping import (
    IntervalPieces,
    LogAtStops,
    StepThroughPlan,
    StopSchedule,
)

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
    # the jets' saturation and the thrusters (None: continuous throttling).
    pwm_hz: Optional[float] = None
    # What happens to a pulse shorter than a jet's minimum on-time: carried
    # into the next period (sigma-delta) or dropped.
    pwm_carry_forward: bool = True
    # Time simulated after the plan ends, arm at rest [s].
    hold_s: float = 0.5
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
            if key == "log_period_s" and value is None:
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
            from spacebot.simulation.pwm import PeriodFromHz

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
    mode (`spacebot.dynamics.modes`).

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
        if options.control_period_s is None:
            jet_fb = AddBaseHold(builder, plant, gains, options.attitude_law)
        else:
            controller = builder.AddSystem(
                MakeSampledBaseHold(gains, options, plan.duration + options.hold_s))
            builder.Connect(plant.get_state_output_port(), controller.get_input_port())
            jet_fb = controller.get_output_port()
        total = builder.AddSystem(Adder(2, nj))
        builder.Connect(jet_ff, total.get_input_port(0))
        builder.Connect(jet_fb, total.get_input_port(1))
        demand = total.get_output_port()
    else:  # no feedback: a zero source for its log, nothing to add
        jet_fb = builder.AddSystem(ConstantVectorSource(np.zeros(nj))).get_output_port()
        demand = jet_ff
    # The jets saturate at the limits they were planned with (a failed jet:
    # at zero; a one-way jet: at [0, max]); a plan with a control margin used
    # (1 - margin) of them.
    planned_jets = plan.problem.dynamics.jets
    full = plan.problem.dynamics.actuator_scale
    cap_lo = planned_jets.lower * (options.jet_capability_scale * full)
    cap_hi = planned_jets.upper * (options.jet_capability_scale * full)
    jet_sat = builder.AddSystem(Saturation(cap_lo, cap_hi))
    builder.Connect(demand, jet_sat.get_input_port())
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
    if actuation.shape[0] == actuation.shape[1] and np.array_equal(
            actuation, np.eye(len(actuation))):
        # The joints' order is the actuators': no system to evaluate.
        builder.Connect(motor_sat.get_output_port(), plant.get_actuation_input_port())
    else:
        to_actuators = builder.AddSystem(MatrixGain(actuation))
        builder.Connect(motor_sat.get_output_port(), to_actuators.get_input_port())
        builder.Connect(to_actuators.get_output_port(), plant.get_actuation_input_port())
    out.logs = {  # taken where the simulator stops (`StepThroughPlan`)
        "state": LogAtStops(plant.get_state_output_port(), builder),
        "jet_ff": LogAtStops(jet_ff, builder),
        "jet_fb": LogAtStops(jet_fb, builder),
        "jet_applied": LogAtStops(applied, builder),
        "tau": LogAtStops(motor_sat.get_output_port(), builder),
        "tau_demand": LogAtStops(tau_port, builder),
    }
    out.feedforward = feedforward_trajectory  # what the source plays
    # The sources whose values jump at the grid times (`StepThroughPlan`).
    out.sources = [(feedforward, feedforward_trajectory)] + AddWheelDrive(
        builder, plan, robot, options, out.logs)  # wheels mode only
    out.impulse = impulse
    out.diagram = builder.Build()
    out.robot = robot
    out.plant = plant
    out.jet_lower, out.jet_upper = cap_lo, cap_hi
    out.jet_capability = np.maximum(np.abs(cap_lo), np.abs(cap_hi))
    out.motor_capability = tau_lim
    return out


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
    from spacebot.kinematics.pose import PoseErrors
    from spacebot.path.orientation import PosePath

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


def _logged_poses(plant, robot: SpaceRobot, context, x: np.ndarray):
    """At the logged states x (M, nx): the base's R_WB (M, 3, 3) and p_WBo
    (M, 3) [m], the end effector's p_WE (M, 3) [m] and the system's momentum
    (M, 6) [L about its centre of mass; p] in W (the plant's calls; the
    arithmetic on them is vectorised by the caller)."""
    M = len(x)
    R_WB, p_WBo = np.empty((M, 3, 3)), np.empty((M, 3))
    p_WE, momentum = np.empty((M, 3)), np.empty((M, 6))
    origin, W, E, base = np.zeros(3), plant.world_frame(), robot.end_effector_frame, \
        robot.base_body
    for k in range(M):
        plant.SetPositionsAndVelocities(context, x[k])
        X_WB = plant.EvalBodyPoseInWorld(context, base)
        R_WB[k], p_WBo[k] = X_WB.rotation().matrix(), X_WB.translation()
        p_WE[k] = plant.CalcPointsPositions(context, E, origin, W)[:, 0]
        h = plant.CalcSpatialMomentumInWorldAboutPoint(
            context, plant.CalcCenterOfMassPositionInWorld(context))
        momentum[k] = h.get_coeffs()
    return R_WB, p_WBo, p_WE, momentum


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
    schedule = StopSchedule.Make(plan.t, end, options.log_period_s)
    sources = [(source, IntervalPieces(trajectory, plan.t))
               for source, trajectory in built.sources]
    started = time.perf_counter()
    StepThroughPlan(simulator, built.diagram, schedule, built.modulator, sources)
    wall = time.perf_counter() - started
    logs = {k: v.FindLog(context) for k, v in built.logs.items()}
    impulse = JetImpulse(built.impulse, context)
    t = logs["state"].sample_times()
    x = logs["state"].data().T
    ctx = plant.CreateDefaultContext()
    _apply_errors(robot, ctx, options)
    R_WB, p_WBo, p_W, momentum = _logged_poses(plant, robot, ctx, x)
    base_p = p_WBo + R_WB @ robot.p_BBcm_B
    p_BE = np.einsum("mji,mj->mi", R_WB, p_W - p_WBo)  # R_WB^T (p_WE - p_WBo)
    angles, rotation = paper_angles_from_rotation(R_WB), RotationAngle(R_WB)
    result = SimulationResult(
        variant=variant,
        options=options,
        t=t,
        base_position=base_p - base_p[0],
        base_angles=angles,
        base_rotation=rotation,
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
        momentum=momentum,
        jet_impulse_Ns=impulse,
        jet_isp_s=np.array(plan.problem.dynamics.jets.isp_s, dtype=float),
        plan_duration_s=plan.duration,
        wall_time_s=wall,
        integrator_steps=int(integrator.get_num_steps_taken()),
        derivative_evaluations=int(integrator.get_num_derivative_evaluations()),
    )
    result = ModeResult(result, plan, robot, logs, x, p_W)
    _logger.info(
        "%s: base %.3g m, %.3g rad, path error %.3g m, real-time factor %.1f",
        variant, result.max_base_displacement_m, result.max_base_rotation_rad,
        result.max_path_error_m, result.real_time_factor,
    )
    return result
