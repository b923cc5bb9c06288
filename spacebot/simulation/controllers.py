"""The controllers of the simulation diagram (`spacebot.simulation.diagram`):
the base hold's jet feedback (`AddBaseHoldFeedback`, a PD on the base pose
through the jets, `spacebot.simulation.base_hold`) and the optional joint PD
on the planned joint angles (`AddJointPd`, `HeldJointTrajectory`).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.framework import OutputPort
from pydrake.systems.primitives import MatrixGain, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from spacebot.planning.plan import Plan
from spacebot.simulation.base_hold import AddBaseHold, MakeSampledBaseHold
from spacebot.simulation.options import SimulationOptions
from spacebot.simulation.simulated_plant import ApplyBodyErrors
from spacebot.system.model import SpaceRobot


def AddBaseHoldFeedback(builder, robot: SpaceRobot, plan: Plan,
                        options: SimulationOptions) -> OutputPort:
    """The base hold's jet forces (nj,) [N]: a PD on the base pose, its gains
    sized by the simulated base's mass and inertia (Kp = I w^2, Kd = 2 zeta
    I w; the body errors of options applied) against the base's start pose
    X_WB0 = identity, continuous (`AddBaseHold`, options.attitude_law) or
    sampled (`MakeSampledBaseHold`, every options.control_period_s)."""
    plant = robot.plant
    context = plant.CreateDefaultContext()
    ApplyBodyErrors(robot, context, dataclasses.replace(options))  # sizes the gains
    w, zeta = options.attitude_bandwidth_rad_s, options.attitude_damping
    M_base = robot.base_body.CalcSpatialInertiaInBodyFrame(context)
    I_full = M_base.Shift(M_base.get_com()).CalcRotationalInertia().CopyToFullMatrix3()
    I_base = np.diag(I_full)
    mass = plant.CalcTotalMass(context)
    jets = plan.problem.dynamics.jets
    if options.hold_without_jets:  # told of a failure: the others hold the base
        jets = jets.WithFailed(options.hold_without_jets)
    gains = (robot, I_base * w**2, 2 * zeta * I_base * w, mass * w**2,
             2 * zeta * mass * w, RigidTransform(), jets)
    if options.control_period_s is None:
        return AddBaseHold(builder, plant, gains, options.attitude_law)
    controller = builder.AddSystem(
        MakeSampledBaseHold(gains, options, plan.duration + options.hold_s))
    builder.Connect(plant.get_state_output_port(), controller.get_input_port())
    return controller.get_output_port()


def HeldJointTrajectory(plan: Plan) -> PiecewisePolynomial:
    """The plan's q(t) (na,) [rad], then q(T) held still: a plan that ends
    moving (end_speed > 0) is followed by a hold at rest, not at q'(T) (Drake
    clamps a trajectory's derivative at its end value too)."""
    trajectory = plan.JointTrajectory()
    T = trajectory.end_time()
    q_T = trajectory.value(T)
    trajectory.ConcatenateInTime(
        PiecewisePolynomial.ZeroOrderHold([T, T + 1.0], np.hstack([q_T, q_T])))
    return trajectory


def AddJointPd(builder, robot: SpaceRobot, plan: Plan, options: SimulationOptions):
    """Optional PD tracking of the planned joint angles (off by default), in
    Drake's own systems: the planned [q; q'] from a TrajectorySource of the
    joint trajectory (`HeldJointTrajectory`: at rest after the plan), the arm's
    [q; v] picked from robot.plant's state by a MatrixGain, and a PidController
    (gains options.joint_kp [N m/rad], joint_kd [N m s/rad], no integral
    term); returns the controller (output: the joint torques (na,) [N m])."""
    from pydrake.systems.controllers import PidController

    plant = robot.plant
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
