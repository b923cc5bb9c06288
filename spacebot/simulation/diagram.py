"""The Drake diagram that simulates a plan: the plan fed forward into the
full nonlinear model.

`AddPlanSimulation` adds spacebot's simulated robot to a given
`DiagramBuilder` (in the style of Drake's examples/hardware_sim and the
manipulation course's MakeHardwareStation) and returns a `PlanSimulation`
record of what it added: the plant, the systems and their named ports, to
be wired to a user's own systems.  `MakeSimulationDiagram` builds the whole
diagram of it alone, with those ports exported by name
(`OUTPUT_PORT_NAMES`, `INPUT_PORT_NAMES`); it is what
`spacebot.simulation.run.Simulate` runs.  In Drake's order (plant, parse,
finalize, controllers, build):

    plan T*(t) ──► jet feedforward ──►(+)──► Saturation ──► Propeller jets ──► plant
                                      ▲
    plant state ──► base hold (PD on base pose, through the allocation: `base_hold`)
    plan T*(t) ──► joint torques (+ optional joint PD) ──► Saturation ──► plant

The simulated actuators are the planned ones: the jets saturate at the plan's
jet limits, and the motors at the plan's motor limits -- both in the
Saturation block and in the plant itself, whose joint actuators' effort limits
(MultibodyPlant clamps its actuation input to them; parsed from the SDFormat
file's ``<effort>``) are set to the plan's (`SetMotorLimits`).  So a task that
raises a motor limit above the robot file's simulates motors of that
strength.  `SimulationOptions.motor_limits = "model"` keeps the robot file's
motors instead (a modelling error: the plan asks for motors the robot does
not have).  The simulated plant may differ from the planning model
(`spacebot.simulation.simulated_plant`: its body errors are parameters of the
plant's context, set by `spacebot.simulation.run.InitializePlanSimulator`).
"""

from __future__ import annotations

import dataclasses
from typing import Optional

import numpy as np
from pydrake.multibody.plant import MultibodyPlant, Propeller
from pydrake.systems.framework import (
    Diagram,
    DiagramBuilder,
    InputPort,
    InputPortIndex,
    LeafSystem,
    OutputPort,
)
from pydrake.systems.primitives import (
    Adder,
    ConstantVectorSource,
    Demultiplexer,
    Gain,
    Integrator,
    MatrixGain,
    Saturation,
    TrajectorySource,
    VectorLogSink,
)
from pydrake.trajectories import PiecewisePolynomial

from spacebot.core.errors import ConfigError
from spacebot.planning.plan import Plan
from spacebot.simulation.controllers import AddBaseHoldFeedback, AddJointPd
from spacebot.simulation.jets import AddImpulseIntegrator, AddPulseWidthModulation
from spacebot.simulation.modes import AddWheelDrive, CheckModeOptions, PlanActuation
from spacebot.simulation.options import SimulationOptions, WithResidualHold
from spacebot.simulation.pwm import PeriodFromHz, PeriodMeanTrajectory
from spacebot.simulation.simulated_plant import (
    ActuationMatrix,
    SetMotorLimits,
    SimulatedJetInfos,
)
from spacebot.simulation.stepping import LogAtStops
from spacebot.system.model import AddSpaceRobot, SpaceRobot
from spacebot.system.signature import ModelSignature

OUTPUT_PORT_NAMES = (
    "state",
    "body_poses",
    "base_pose",
    "jet_forces_feedforward",
    "jet_forces_feedback",
    "jet_forces_commanded",
    "jet_forces_applied",
    "jet_spatial_forces",
    "joint_torques_commanded",
    "joint_torques_applied",
)
"""The output ports `MakeSimulationDiagram` exports, in this order (the
`PlanSimulation` fields of the same names), then "wheel_torques_applied" in
wheels mode."""

INPUT_PORT_NAMES = ("applied_generalized_force",)
"""The input ports `MakeSimulationDiagram` exports (optional: unconnected,
they apply nothing)."""


@dataclasses.dataclass(frozen=True)
class PlanSimulation:
    """What `AddPlanSimulation` added to a builder: the simulated robot, its
    systems and their ports (ports of systems inside the builder's diagram).

    Output ports (nx = plant.num_multibody_states(), nj jets, na arm joints):

    state: the plant's state [q; v] (nx,) [rad, m; rad/s, m/s].
    body_poses: every body's pose X_WB in W (the plant's abstract
        std::vector<RigidTransform>).
    base_pose: the base's floating-joint pose (7,): its quaternion (w, x, y,
        z) of R_WB, then p_WBo [m] in W (picked from the state).
    jet_forces_feedforward: the plan's jet forces T*(t) as fed forward (nj,)
        [N] (zero in jets-off).
    jet_forces_feedback: the base hold's jet forces (nj,) [N] (zero without
        attitude_control).
    jet_forces_commanded: their sum, before the jets' saturation (nj,) [N].
    jet_forces_applied: the forces the jets give (nj,) [N]: saturated at the
        simulated jets' limits, on/off with pwm_hz.
    jet_spatial_forces: the jets' spatial forces on the base (the
        Propeller's abstract std::vector<ExternallyAppliedSpatialForce>).
    joint_torques_commanded: the plan's joint torques (+ joint PD) (na,)
        [N m], before the motors' saturation.
    joint_torques_applied: the motors' torques after their saturation (na,)
        [N m], in joint order.
    wheel_torques_applied: in wheels mode the wheels' motors' torques (nw,)
        [N m] (`spacebot.simulation.modes.WheelDrive`), else None.

    Input port applied_generalized_force: the plant's (nv,) [N m, N]
    generalized forces added to the jets' and motors' (disturbances),
    optional (unconnected: none).

    The systems: plant (finalized, continuous), robot (its SpaceRobot),
    feedforward (the TrajectorySource of feedforward_trajectory, the plan's
    commands (nj + na) [N, N m] followed by hold_s of zeros), jets (the
    Propeller), jet_saturation and motor_saturation, base_hold (the system
    whose output is jet_forces_feedback; None without attitude_control),
    joint_pd (a PidController; None without joint gains), modulator (the
    PulseWidthModulator; None unless pwm_hz), impulse (the Integrator of the
    jets' |F| parts, `spacebot.simulation.jets.JetImpulse`).  sources: the
    (TrajectorySource, trajectory) pairs whose values jump at the plan's grid
    times, which `spacebot.simulation.stepping.StepThroughPlan` plays one
    interval at a time.  logs: VectorLogSinks ("state", "jet_ff", "jet_fb",
    "jet_applied", "tau", "tau_demand"; "wheel_torque" in wheels mode) that
    log only when a publish is forced (`StepThroughPlan`).

    The simulated actuators' limits: jet_lower_N, jet_upper_N (nj,) [N] the
    jets' saturation, jet_capability_N (nj,) the larger magnitude of the two,
    motor_capability_Nm (na,) [N m] the motors' stall torques.  plan and
    options: what was simulated; end_time_s: the plan's duration + hold_s [s].
    """

    plan: Plan
    options: SimulationOptions
    robot: SpaceRobot
    plant: MultibodyPlant
    feedforward: TrajectorySource
    feedforward_trajectory: PiecewisePolynomial
    jets: Propeller
    jet_saturation: Saturation
    motor_saturation: Saturation
    base_hold: Optional[LeafSystem]
    joint_pd: Optional[LeafSystem]
    modulator: Optional[LeafSystem]
    impulse: Integrator
    sources: list
    logs: dict
    state: OutputPort
    body_poses: OutputPort
    base_pose: OutputPort
    jet_forces_feedforward: OutputPort
    jet_forces_feedback: OutputPort
    jet_forces_commanded: OutputPort
    jet_forces_applied: OutputPort
    jet_spatial_forces: OutputPort
    joint_torques_commanded: OutputPort
    joint_torques_applied: OutputPort
    wheel_torques_applied: Optional[OutputPort]
    applied_generalized_force: InputPort
    jet_lower_N: np.ndarray
    jet_upper_N: np.ndarray
    jet_capability_N: np.ndarray
    motor_capability_Nm: np.ndarray
    end_time_s: float


def _CheckModel(plan: Plan, robot: SpaceRobot) -> None:
    """Refuses a plan made for another model than robot (masses and jet
    geometry, not the file name)."""
    if not ModelSignature.Of(robot).SameModel(plan.problem.dynamics.model_signature):
        raise ConfigError(
            "the plan was made for another model than the simulated one "
            f"({plan.problem.dynamics.system_file} vs {robot.system_file})"
        )


def _AddArmActuation(builder, robot: SpaceRobot, torques: OutputPort) -> None:
    """Connects the arm's torques (na,) [N m] (joint order) to the plant's
    actuation input, through a MatrixGain when the actuators' order is not
    the joints'."""
    plant = robot.plant
    actuation = ActuationMatrix(robot)
    if actuation.shape[0] == actuation.shape[1] and np.array_equal(
            actuation, np.eye(len(actuation))):
        # The joints' order is the actuators': no system to evaluate.
        builder.Connect(torques, plant.get_actuation_input_port())
    else:
        to_actuators = builder.AddSystem(MatrixGain(actuation))
        builder.Connect(torques, to_actuators.get_input_port())
        builder.Connect(to_actuators.get_output_port(), plant.get_actuation_input_port())


def _SourceOf(builder, system, index: int = 0) -> Optional[OutputPort]:
    """The output port connected to system's input port index in builder."""
    source = builder.connection_map().get((system, InputPortIndex(index)))
    if source is None:
        return None
    owner, output = source
    return owner.get_output_port(int(output))


class JetFailureGate(LeafSystem):
    """Jet forces (nj) in, the same out until at_s [s]; from then on the
    failing jets give zero (stuck off) or their stuck force.  The switch is a
    discrete state flipped by a timed event at at_s (the simulator stops
    there), so that the output is constant between events and no Runge-Kutta
    step straddles the jump."""

    def __init__(self, num_jets: int, failing: np.ndarray, stuck_N: np.ndarray,
                 at_s: float):
        super().__init__()
        self._keep = np.where(failing, 0.0, 1.0)
        self._push = np.asarray(stuck_N, dtype=float)
        self._forces = self.DeclareVectorInputPort("forces", num_jets)
        state = self.DeclareDiscreteState(np.array([1.0 if at_s <= 0 else 0.0]))
        self._state = state
        self.DeclareVectorOutputPort("forces", num_jets, self._Output,
                                     prerequisites_of_calc={self.all_sources_ticket()})
        if at_s > 0:
            self.DeclarePeriodicDiscreteUpdateEvent(1e9, at_s, self._Fail)

    def _Fail(self, context, discrete_state):
        discrete_state.get_mutable_vector(self._state).SetAtIndex(0, 1.0)

    def _Output(self, context, output):
        forces = self._forces.Eval(context)
        if context.get_discrete_state(self._state).GetAtIndex(0) > 0.5:
            forces = forces * self._keep + self._push
        output.SetFromVector(forces)


def _AddJetFailure(builder, forces: OutputPort, jets, options) -> OutputPort:
    """The jet forces (an output port of nj) with options.failing_jets failed
    from options.failing_at_s on (`JetFailureGate`)."""
    if options.failing_at_s is None:
        raise ConfigError("simulation option failing_jets needs failing_at_s")
    names = jets.WorkingJets(options.failing_jets, "simulation option failing_jets")
    failing = np.array([n in names for n in jets.names])
    stuck = np.where(failing & options.failing_stuck_open, jets.upper, 0.0)
    gate = builder.AddSystem(JetFailureGate(len(jets.names), failing, stuck,
                                            float(options.failing_at_s)))
    builder.Connect(forces, gate.get_input_port())
    return gate.get_output_port()


def AddPlanSimulation(builder: DiagramBuilder, plan: Plan, options: SimulationOptions,
                      system=None, feedforward=None) -> PlanSimulation:
    """Adds to builder the simulation of plan (see the module docstring): a
    continuous MultibodyPlant of the simulated robot (finalized), its jets
    (a Propeller on the base), the plan's feedforward, the base hold and
    joint PD of options, the jets' and motors' saturation, on/off jets, the
    jets' impulse and forced-only logs; returns the `PlanSimulation` record
    of them and of their ports.

    system: the simulated robot's system file (default: the plan's).  A plan
    without its problem, or made for another model, is refused
    (ConfigError), as are invalid options.  The body errors of options are
    not in the plant's default parameters: set them in the context
    (`spacebot.simulation.run.InitializePlanSimulator`, which also sets the
    plan's initial state).  feedforward: the commands to play instead of the
    plan's own (a PiecewisePolynomial of nj + na rows with breaks at the
    plan's grid times, through its hold: a motion replanned in flight,
    `spacebot.analysis.in_flight`).
    """
    options.check()
    if plan.problem is None:
        raise ConfigError("the plan has no problem attached; load it with its task")
    CheckModeOptions(plan, options)  # jets-off modes: no jet feedback
    planning_robot = plan.problem.robot
    # Flexible appendages ring on after the motion: hold long enough to see it.
    options = WithResidualHold(options, planning_robot.appendages)
    plant = builder.AddSystem(MultibodyPlant(time_step=0.0))
    robot = AddSpaceRobot(
        plant, planning_robot.config if system is None else system,
        wheel_bodies=PlanActuation(plan).uses_wheels,
        payload=planning_robot.payload,  # the plan's payload, in every variant
        flexible=options.flexible_appendages,  # sprung hinges (planned welded)
    )
    _CheckModel(plan, robot)
    nj, na = robot.num_jets, robot.num_arm_joints
    feedforward_trajectory = (plan.FeedforwardTrajectory(hold_s=options.hold_s)
                              if feedforward is None else feedforward)
    feedforward = builder.AddSystem(TrajectorySource(feedforward_trajectory))
    split = builder.AddSystem(Demultiplexer([nj, na]))
    played = feedforward.get_output_port()
    if options.pwm_hz is not None:
        # Flight at a control rate: each period's planned impulse of every jet
        # and motor (its mean force and torque, held from the period's start:
        # `PeriodMeanTrajectory`), what the pulse-width modulator samples.
        means = PeriodMeanTrajectory(feedforward_trajectory, PeriodFromHz(options.pwm_hz),
                                     plan.duration + options.hold_s)
        played = builder.AddSystem(TrajectorySource(means)).get_output_port()
    builder.Connect(played, split.get_input_port())
    jet_ff = split.get_output_port(0)
    if not options.jet_feedforward:
        zero = builder.AddSystem(Gain(0.0, nj))
        builder.Connect(jet_ff, zero.get_input_port())
        jet_ff = zero.get_output_port()
    # Feedback.
    base_hold = None
    if options.attitude_control:
        jet_fb = AddBaseHoldFeedback(builder, robot, plan, options)
        base_hold = jet_fb.get_system()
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
    modulator = None
    if options.pwm_hz is not None:
        applied, modulator = AddPulseWidthModulation(
            builder, applied, planned_jets, cap_lo, cap_hi, options)
    if options.failing_jets:
        applied = _AddJetFailure(builder, applied, planned_jets, options)
    jets = builder.AddSystem(Propeller(SimulatedJetInfos(robot, options)))
    builder.Connect(applied, jets.get_command_input_port())
    impulse = AddImpulseIntegrator(builder, applied, nj)
    builder.Connect(plant.get_body_poses_output_port(), jets.get_body_poses_input_port())
    builder.Connect(jets.get_spatial_forces_output_port(),
                    plant.get_applied_spatial_force_input_port())
    # Motors: feedforward (+ joint PD), saturated at the motor limits.
    tau_port = split.get_output_port(1)
    joint_pd = None
    if options.joint_kp or options.joint_kd:
        joint_pd = AddJointPd(builder, robot, plan, options)
        tau_sum = builder.AddSystem(Adder(2, na))
        builder.Connect(tau_port, tau_sum.get_input_port(0))
        builder.Connect(joint_pd.get_output_port(), tau_sum.get_input_port(1))
        tau_port = tau_sum.get_output_port()
    tau_lim = SetMotorLimits(robot, plan, options)
    motor_sat = builder.AddSystem(Saturation(-tau_lim, tau_lim))
    builder.Connect(tau_port, motor_sat.get_input_port())
    _AddArmActuation(builder, robot, motor_sat.get_output_port())
    logs = {  # taken where the simulator stops (`StepThroughPlan`)
        "state": LogAtStops(plant.get_state_output_port(), builder),
        "jet_ff": LogAtStops(jet_ff, builder),
        "jet_fb": LogAtStops(jet_fb, builder),
        "jet_applied": LogAtStops(applied, builder),
        "tau": LogAtStops(motor_sat.get_output_port(), builder),
        "tau_demand": LogAtStops(tau_port, builder),
    }
    # The sources whose values jump at the grid times (`StepThroughPlan`).
    sources = [(feedforward, feedforward_trajectory)] + AddWheelDrive(
        builder, plan, robot, options, logs)  # wheels mode only
    wheel_log: Optional[VectorLogSink] = logs.get("wheel_torque")
    # The base's floating-joint pose [quaternion wxyz; p_WBo], from the state
    # (a system without state, evaluated only when its output is asked for).
    pick = np.zeros((7, plant.num_multibody_states()))
    pick[np.arange(7), robot.base_q_start + np.arange(7)] = 1.0
    base_pose = builder.AddSystem(MatrixGain(pick))
    builder.Connect(plant.get_state_output_port(), base_pose.get_input_port())
    return PlanSimulation(
        plan=plan,
        options=options,
        robot=robot,
        plant=plant,
        feedforward=feedforward,
        feedforward_trajectory=feedforward_trajectory,  # what the source plays
        jets=jets,
        jet_saturation=jet_sat,
        motor_saturation=motor_sat,
        base_hold=base_hold,
        joint_pd=joint_pd,
        modulator=modulator,
        impulse=impulse,
        sources=sources,
        logs=logs,
        state=plant.get_state_output_port(),
        body_poses=plant.get_body_poses_output_port(),
        base_pose=base_pose.get_output_port(),
        jet_forces_feedforward=jet_ff,
        jet_forces_feedback=jet_fb,
        jet_forces_commanded=demand,
        jet_forces_applied=applied,
        jet_spatial_forces=jets.get_spatial_forces_output_port(),
        joint_torques_commanded=tau_port,
        joint_torques_applied=motor_sat.get_output_port(),
        wheel_torques_applied=None if wheel_log is None else _SourceOf(builder, wheel_log),
        applied_generalized_force=plant.get_applied_generalized_force_input_port(),
        jet_lower_N=cap_lo,
        jet_upper_N=cap_hi,
        jet_capability_N=np.maximum(np.abs(cap_lo), np.abs(cap_hi)),
        motor_capability_Nm=tau_lim,
        end_time_s=plan.duration + options.hold_s,
    )


@dataclasses.dataclass(frozen=True)
class SimulationDiagram:
    """The diagram `MakeSimulationDiagram` built (its ports exported by the
    names of `OUTPUT_PORT_NAMES` and `INPUT_PORT_NAMES`) and the
    `PlanSimulation` record of its parts (their ports are the subsystems'
    ones inside diagram)."""

    diagram: Diagram
    parts: PlanSimulation

    @property
    def plant(self) -> MultibodyPlant:
        return self.parts.plant

    @property
    def robot(self) -> SpaceRobot:
        return self.parts.robot


def MakeSimulationDiagram(plan: Plan, options: SimulationOptions,
                          system=None, feedforward=None) -> SimulationDiagram:
    """The whole Drake diagram that simulates plan (`AddPlanSimulation` in a
    builder of its own), with the record's ports exported by name: outputs
    `OUTPUT_PORT_NAMES` (then "wheel_torques_applied" in wheels mode),
    inputs `INPUT_PORT_NAMES`.

    system: the simulated robot's system file (default: the plan's).  A plan
    made for another model is refused.
    """
    builder = DiagramBuilder()
    parts = AddPlanSimulation(builder, plan, options, system, feedforward)
    for name in OUTPUT_PORT_NAMES + ("wheel_torques_applied",):
        port = getattr(parts, name)
        if port is not None:
            builder.ExportOutput(port, name)
    for name in INPUT_PORT_NAMES:
        builder.ExportInput(getattr(parts, name), name)
    diagram = builder.Build()
    diagram.set_name("spacebot_plan_simulation")
    return SimulationDiagram(diagram=diagram, parts=parts)
