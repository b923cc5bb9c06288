"""What each actuation adds to the simulation (`spacebot.dynamics.actuation`).

free: the jets are off (the plan's jet forces are zero) and the plant starts
with zero momentum: the base moves as the arm pushes it.  wheels: the
simulated plant also has the reaction wheels as bodies on actuated revolute
joints (`spacebot.system.wheels.AddWheelBodies`), driven by the plan's feedforward
wheel torques through `WheelDrive`, which saturates them at the wheels'
torque and stops a wheel from spinning up past its capacity (momentum =
spin inertia x speed).  The result gains the wheels' torques and stored
momentum over time.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.systems.framework import LeafSystem
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from spacebot.core.errors import ConfigError
from spacebot.simulation.stepping import LogAtStops
from spacebot.system.wheels import WHEEL


def PlanActuation(plan):
    """The actuation a plan was made for (`spacebot.dynamics.actuation`)."""
    return plan.problem.actuation


def CheckModeOptions(plan, options) -> None:
    """Refuses (ConfigError) jet feedback (attitude_control, as in variant
    model-error) for a plan made with the jets off."""
    actuation = PlanActuation(plan)
    if not actuation.uses_jets and options.attitude_control:
        raise ConfigError(
            f"the plan is for mode {actuation.name}, with the jets off; attitude control "
            "through the jets (variant model-error) needs mode held")


def WheelFeedforwardTrajectory(plan, hold_s: float = 0.0) -> PiecewisePolynomial:
    """The plan's wheel torques (nw) [N m] as a Drake piecewise cubic with
    breaks at the grid times: the rows' cubics (`Plan.IntervalCubics`) of
    the wheels, then zeros for hold_s."""
    c, dt = plan.IntervalCubics()
    dyn = plan.problem.dynamics
    cols = [i for i, g in enumerate(dyn.row_groups) if g == WHEEL]
    c = c[:, :, cols]
    t = plan.t
    traj = None
    for i in range(len(dt)):
        value = np.stack([c[i, 0], c[i].sum(axis=0)], axis=1)
        deriv = np.stack([c[i, 1], c[i, 1] + 2 * c[i, 2] + 3 * c[i, 3]], axis=1) / dt[i]
        piece = PiecewisePolynomial.CubicHermite(t[i : i + 2], value, deriv)
        if traj is None:
            traj = piece
        else:
            traj.ConcatenateInTime(piece)
    if hold_s > 0:
        traj.ConcatenateInTime(PiecewisePolynomial.ZeroOrderHold(
            [t[-1], t[-1] + hold_s], np.zeros((len(cols), 2))))
    return traj


# How far above its rated capacity a wheel's speed stop sits (relative).  A
# plan keeps the momentum within the capacity at the grid points; between
# them the cubic feedforward can pass it by O(dt^4) (~1e-6 relative on the
# shipped tasks), which a stop exactly at the capacity would turn into
# chattering (the simulator then crawls); 1e-4 lets that rounding through
# and still stops a wheel that is really driven past its capacity.
WHEEL_STOP_MARGIN = 1e-4


class WheelDrive(LeafSystem):
    """The wheels' motors: commanded torques (nw) [N m] clipped to
    +-max_torque_Nm, and zero where a wheel at its momentum capacity (plus
    `WHEEL_STOP_MARGIN`) would spin up further.  Inputs ``command`` (nw)
    and ``state`` (plant state); output ``torque`` (nw)."""

    def __init__(self, robot):
        super().__init__()
        plant, wheels = robot.plant, robot.wheels
        self._tau = wheels.max_torque_Nm
        self._h_max = wheels.max_momentum_Nms
        self._J = wheels.spin_inertia_kgm2
        self._v_at = plant.num_positions() + np.array(
            [j.velocity_start() for j in robot.wheel_joints])
        nw = wheels.num_wheels
        self._command = self.DeclareVectorInputPort("command", nw)
        self._state = self.DeclareVectorInputPort("state", plant.num_multibody_states())
        self.DeclareVectorOutputPort("torque", nw, self._calc)

    def _calc(self, context, output):
        tau = np.clip(self._command.Eval(context), -self._tau, self._tau)
        h = self._J * self._state.Eval(context)[self._v_at]
        full = ((np.abs(h) >= self._h_max * (1.0 + WHEEL_STOP_MARGIN))
                & (np.sign(tau) == np.sign(h)))
        output.SetFromVector(np.where(full, 0.0, tau))


def AddWheelDrive(builder, plan, robot, options, logs: dict) -> list:
    """In wheels mode: the wheel feedforward, its `WheelDrive` and the logs
    "wheel_torque" into the plant's wheels' actuation (a no-op otherwise).
    Returns the (TrajectorySource, trajectory) it plays ([] if none)."""
    if not PlanActuation(plan).uses_wheels:
        return []
    plant = robot.plant
    trajectory = WheelFeedforwardTrajectory(plan, options.hold_s)
    source = builder.AddSystem(TrajectorySource(trajectory))
    drive = builder.AddSystem(WheelDrive(robot))
    builder.Connect(source.get_output_port(), drive.GetInputPort("command"))
    builder.Connect(plant.get_state_output_port(), drive.GetInputPort("state"))
    instance = plant.GetModelInstanceByName("reaction_wheels")
    builder.Connect(drive.get_output_port(), plant.get_actuation_input_port(instance))
    logs["wheel_torque"] = LogAtStops(drive.get_output_port(), builder)
    return [(source, trajectory)]


def InitialVelocities(plan, robot, v0: np.ndarray) -> np.ndarray:
    """The plant's velocities at the plan's start: in free and wheels modes
    the base moves with zero momentum from the start (its velocity per unit
    S' times S'(0), in B = W at the start pose)."""
    if not PlanActuation(plan).moves_base:
        return v0
    v = v0.copy()
    v[robot.base_v_start : robot.base_v_start + 6] = (
        plan.problem.dynamics.base_velocity[0] * plan.sdot[0])
    return v


def ModeResult(result, plan, robot, logs: dict, x: np.ndarray, p_WE: np.ndarray):
    """result with the mode's entries: the mode; the path error of an
    inertial path (distance of p_WE (M, 3) from it); in wheels mode the
    wheels' applied torques and stored momentum (M, nw) (spin inertia x
    (joint speed + the base's rate about the axis))."""
    actuation = PlanActuation(plan)
    changes = {"mode": actuation.name}
    if plan.problem.frame == "inertial":
        changes["path_error"] = plan.problem.path.Project(p_WE)[1]
    if actuation.uses_wheels:
        wheels = robot.wheels
        nq = robot.plant.num_positions()
        spin = x[:, nq + np.array([j.velocity_start() for j in robot.wheel_joints])]
        w_W = x[:, nq + robot.base_v_start : nq + robot.base_v_start + 3]
        i = robot.base_q_start
        R = np.array([_rotation(xi[i : i + 4]) for xi in x])
        w_B = np.einsum("mji,mj->mi", R, w_W)
        changes["wheel_momentum_Nms"] = wheels.spin_inertia_kgm2 * (
            spin + w_B @ wheels.axes_B)
        changes["wheel_torque_Nm"] = logs["wheel_torque"].data().T
        changes["wheel_max_momentum_Nms"] = wheels.max_momentum_Nms
        changes["wheel_max_torque_Nm"] = wheels.max_torque_Nm
    return dataclasses.replace(result, **changes)


def _rotation(wxyz):
    from pydrake.common.eigen_geometry import Quaternion
    from pydrake.math import RotationMatrix

    return RotationMatrix(Quaternion(wxyz / np.linalg.norm(wxyz))).matrix()
