"""Verification by simulation: runs the diagram of a plan
(`spacebot.simulation.diagram.MakeSimulationDiagram`) and measures it.

`Simulate` builds the diagram, sets the simulated plant's body errors and the
plan's initial state (`InitializePlanSimulator`), steps through the plan's
grid times (`AdvancePlanSimulation`, `spacebot.simulation.stepping`) and
returns a `SimulationResult` with the logged arrays and the metrics (largest
base displacement [m] and rotation [rad], largest distance of the end
effector from the path [m], the jets' and motors' largest demand over
capability).  The demand over capability of jets and motors is taken on the
logged commands and on the feedforward T*(t) the simulator applies, sampled
densely inside every interval (so that an excess between grid points shows).
The same two functions run a `PlanSimulation` inside a user's own diagram.
"""

from __future__ import annotations

import logging
import time
from typing import Optional

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram

from spacebot.core.errors import ConfigError
from spacebot.dynamics.actuation import HeldBase
from spacebot.kinematics.pose_terms import PoseErrors
from spacebot.kinematics.solve import SolvePathKinematics
from spacebot.path.curves import PolylinePath
from spacebot.path.orientation import PosePath
from spacebot.path.rotations import RotationAngle
from spacebot.planning.plan import Plan
from spacebot.simulation.diagram import MakeSimulationDiagram, PlanSimulation
from spacebot.simulation.jets import JetImpulse
from spacebot.simulation.modes import InitialVelocities, ModeResult
from spacebot.simulation.options import (
    VARIANTS,
    ResidualWindow,
    SimulationOptions,
    VariantOptions,
)
from spacebot.simulation.result import SimulationResult
from spacebot.simulation.simulated_plant import ApplyBodyErrors
from spacebot.simulation.stepping import IntervalPieces, StepThroughPlan, StopSchedule
from spacebot.system.model import SpaceRobot, paper_angles_from_rotation

__all__ = [
    "FEEDFORWARD_SAMPLES_PER_INTERVAL",
    "AdvancePlanSimulation",
    "InitializePlanSimulator",
    "Simulate",
]

_logger = logging.getLogger(__name__)

# Samples of the feedforward T*(t) per plan interval for the demand over
# capability: T*(t) is a cubic on each interval, whose largest departure from
# the limits inside it is found to ~0.5 % of that departure.
FEEDFORWARD_SAMPLES_PER_INTERVAL = 16


def InitializePlanSimulator(simulator: Simulator, parts: PlanSimulation) -> None:
    """Readies simulator (of a diagram holding parts, `AddPlanSimulation`'s
    record) to simulate parts.plan: the simulated plant's body errors
    (`ApplyBodyErrors`) and the plan's initial state (q(0), and v(0) = the
    planned joint rates; in free and wheels modes the base's velocity of
    zero momentum) in the plant's context, the integrator's target accuracy
    (options.accuracy; the context's too with on/off jets, for the
    modulator's switch-offs), then `Simulator.Initialize`."""
    plan, options, robot, plant = parts.plan, parts.options, parts.robot, parts.plant
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    ApplyBodyErrors(robot, plant_context, options)
    q0 = robot.FullPositions(plan.problem.dynamics.kinematics.q[0])
    v0 = robot.FullVelocities(plan.problem.dynamics.kinematics.dq[0] * plan.sdot[0])
    v0 = InitialVelocities(plan, robot, v0)  # free, wheels: the base moves
    plant.SetPositions(plant_context, q0)
    plant.SetVelocities(plant_context, v0)
    simulator.get_mutable_integrator().set_target_accuracy(options.accuracy)
    if parts.modulator is not None:
        context.SetAccuracy(options.accuracy)  # the modulator's switch-offs
    simulator.Initialize()


def AdvancePlanSimulation(simulator: Simulator, root: Diagram,
                          parts: PlanSimulation) -> None:
    """Advances simulator (readied by `InitializePlanSimulator`) to the end
    of the plan and its hold (parts.end_time_s [s]), stopping at every grid
    time of the plan, playing the feedforward one interval at a time and
    forcing a publish of root (the simulator's diagram: the forced-only logs)
    at the stops (`spacebot.simulation.stepping.StepThroughPlan`)."""
    plan, options = parts.plan, parts.options
    schedule = StopSchedule.Make(plan.t, parts.end_time_s, options.log_period_s)
    sources = [(source, IntervalPieces(trajectory, plan.t))
               for source, trajectory in parts.sources]
    StepThroughPlan(simulator, root, schedule, parts.modulator, sources)


def _orientation_error(plan: Plan, t: np.ndarray, q: np.ndarray):
    """On a pose path, the tool's rotation angle (M,) [rad] from the path's
    orientation at the plan's S(t) (S = L after the plan; forward kinematics
    of the simulated q in B); None on a position path."""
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


def _AppendageLogs(robot: SpaceRobot, options, x: np.ndarray) -> dict:
    """The SimulationResult fields of a flexible robot's appendages (none
    without any): their hinge angles and the base's angular velocity."""
    if not robot.appendage_joints:
        return {}
    nq = robot.plant.num_positions()
    return dict(
        appendage_names=[a.name for a in robot.appendages],
        appendage_deflection_rad=x[:, [j.position_start() for j in robot.appendage_joints]],
        base_angular_velocity=x[:, nq + robot.base_v_start + np.arange(3)],
        residual_window_s=ResidualWindow(options, robot.appendages),
    )


def Simulate(plan: Plan, variant: str = "nominal",
             options: Optional[SimulationOptions] = None, system=None,
             feedforward=None) -> SimulationResult:
    """Simulates plan in the full nonlinear model; returns the logs and metrics.

    variant: its name in the result (one of `VARIANTS`); options default to
    `VariantOptions(variant, actuation)` for the plan's actuation.  system: the
    simulated robot's system file (default: the plan's; a plan made for
    another model is refused).  feedforward: the commands to play instead of
    the plan's (`AddPlanSimulation`).  The diagram is `MakeSimulationDiagram`'s.
    """
    if options is None:
        options = VariantOptions(variant, HeldBase if plan.problem is None
                                 else plan.problem.actuation)
    elif variant not in VARIANTS:
        raise ConfigError(
            f"unknown variant {variant!r}; choose one of {', '.join(VARIANTS)}"
        )
    built = MakeSimulationDiagram(plan, options, system, feedforward)
    parts = built.parts
    options = parts.options  # its hold lengthened for appendages' residual vibration
    robot, plant = parts.robot, parts.plant
    ff_t, ff_T, ff_qdot, ff_at_grid = _sample_feedforward(
        plan, parts.feedforward_trajectory, options.jet_feedforward
    )
    simulator = Simulator(built.diagram)
    context = simulator.get_mutable_context()
    InitializePlanSimulator(simulator, parts)
    integrator = simulator.get_integrator()
    started = time.perf_counter()
    AdvancePlanSimulation(simulator, built.diagram, parts)
    wall = time.perf_counter() - started
    logs = {k: v.FindLog(context) for k, v in parts.logs.items()}
    impulse = JetImpulse(parts.impulse, context)
    t = logs["state"].sample_times()
    x = logs["state"].data().T
    ctx = plant.CreateDefaultContext()
    ApplyBodyErrors(robot, ctx, options)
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
        jet_capability_N=parts.jet_capability_N,
        jet_lower_N=parts.jet_lower_N,
        jet_upper_N=parts.jet_upper_N,
        joint_torque_demand=logs["tau_demand"].data().T,
        joint_torque=logs["tau"].data().T,
        motor_capability_Nm=parts.motor_capability_Nm,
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
        **_AppendageLogs(robot, options, x),
    )
    result = ModeResult(result, plan, robot, logs, x, p_W)
    _logger.info(
        "%s: base %.3g m, %.3g rad, path error %.3g m, real-time factor %.1f",
        variant, result.max_base_displacement_m, result.max_base_rotation_rad,
        result.max_path_error_m, result.real_time_factor,
    )
    return result
