"""Posture against reaction-minimising redundancy, and pose-path figures.

`CompareRedundancy` plans one pose task on a 7-joint arm with each
redundancy objective (`spacebot.kinematics.pose`: "posture", "reaction") and
reports the optimal times, the binding limits and the time the reaction null
space saves.  `PoseTrackingErrors` measures a simulation against the pose
path; the plot functions draw the joint angles along S with their limits,
both objectives' phase-plane profiles, and the simulated pose error.
"""

from __future__ import annotations

import dataclasses
import os
from typing import Optional

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from spacebot.config.schema import TaskConfig, load_task_config
from spacebot.core.errors import ConfigError
from spacebot.kinematics.pose import PoseErrors
from spacebot.path.orientation import REDUNDANCY_OBJECTIVES, PosePath
from spacebot.planning import LoadTask, Plan, PlanBdg, PlanConvex
from spacebot.planning.problem import PathProblem


@dataclasses.dataclass
class RedundancyComparison:
    """One pose task planned with each redundancy objective.

    plans: objective -> Plan.  times_s: objective -> optimal time [s].
    binding: objective -> names of the limits reached on the plan.
    """

    task: str
    plans: dict
    times_s: dict
    binding: dict

    @property
    def saving(self) -> float:
        """The fraction of the posture objective's time the reaction
        objective saves (> 0: reaction is faster)."""
        return 1.0 - self.times_s["reaction"] / self.times_s["posture"]

    def Summary(self) -> dict:
        """Plain numbers: each objective's time [s] and binding limits, the
        saving [-]."""
        return {"task": self.task, "times_s": dict(self.times_s),
                "binding": {k: list(v) for k, v in self.binding.items()},
                "saving": self.saving}


def CompareRedundancy(task: "str | os.PathLike | TaskConfig", num_points: int = 1000,
                      method: str = "bdg", robot=None) -> RedundancyComparison:
    """Plans the task (a file or TaskConfig with an orientation, on a 7-joint
    arm) once per redundancy objective with method ("bdg" or "convex") on
    num_points grid points."""
    planner = {"bdg": PlanBdg, "convex": PlanConvex}.get(method)
    if planner is None:
        raise ConfigError(f"method must be 'bdg' or 'convex', got {method!r}")
    base = task if isinstance(task, TaskConfig) else load_task_config(task)
    plans, times, binding = {}, {}, {}
    for objective in REDUNDANCY_OBJECTIVES:
        config = dataclasses.replace(base, redundancy=objective)
        plan = planner(LoadTask(config, num_points, robot=robot))
        robot = plan.problem.robot
        plans[objective] = plan
        times[objective] = plan.duration
        binding[objective] = plan.BindingLimits()
    name = "task" if isinstance(task, TaskConfig) else os.path.basename(os.fspath(task))
    return RedundancyComparison(name, plans, times, binding)


def PoseTrackingErrors(plan: Plan, result) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The simulated end effector's distance from the pose path over the
    plan: t (M,) [s], position error (M,) [m], rotation error (M,) [rad] --
    forward kinematics of the simulated q against the path's pose at the
    plan's S(t) (base frame B; the base is held).  result: a
    `spacebot.simulation.result.SimulationResult` of plan."""
    path = plan.problem.path
    if not isinstance(path, PosePath):
        raise ConfigError("PoseTrackingErrors needs a plan on a pose path")
    inside = result.t <= plan.duration
    s, _, _ = plan.PathStateAt(result.t[inside])
    position, rotation = PoseErrors(plan.problem.robot, path, s, result.q[inside])
    return result.t[inside], position, rotation


def _axes(ax, figsize):
    if ax is not None:
        return ax.figure, ax
    fig, ax = plt.subplots(figsize=figsize, layout="constrained")
    return fig, ax


def PlotJointAngles(problem: PathProblem, ax: Optional[Axes] = None
                    ) -> tuple[Figure, Axes]:
    """The arm's joint angles q(S) (N, na) [rad] along the problem's grid,
    with each joint's limits (dashed) where they are within the plot's range.
    Returns (fig, ax)."""
    fig, ax = _axes(ax, (7.0, 3.8))
    robot, kin = problem.robot, problem.dynamics.kinematics
    lower = robot.plant.GetPositionLowerLimits()[robot.arm_q_indices]
    upper = robot.plant.GetPositionUpperLimits()[robot.arm_q_indices]
    colors = plt.get_cmap("tab10")(np.arange(robot.num_arm_joints))
    for j, (name, color) in enumerate(zip(robot.motor_names, colors)):
        ax.plot(kin.s, kin.q[:, j], color=color, label=name)
    ax.axhline(np.max(upper), color="0.4", linestyle="--", linewidth=0.8,
               label=f"joint limits ({np.min(lower):.2f} .. {np.max(upper):.2f} rad)")
    ax.axhline(np.min(lower), color="0.4", linestyle="--", linewidth=0.8)
    ax.set_xlabel("path coordinate S [m]")
    ax.set_ylabel("joint angle [rad]")
    ax.legend(fontsize=7, ncol=4, loc="lower center")
    ax.set_title(f"Joint angles along the pose path ('{problem.name}')")
    return fig, ax


def PlotRedundancyComparison(comparison: RedundancyComparison,
                             ax: Optional[Axes] = None) -> tuple[Figure, Axes]:
    """Each objective's optimal profile S'(S) [m/s] against S [m] in the
    phase plane, labelled with its time and binding limits.  Returns (fig, ax)."""
    fig, ax = _axes(ax, (7.0, 4.0))
    styles = {"posture": ("tab:blue", "-"), "reaction": ("tab:red", "-")}
    for objective, plan in comparison.plans.items():
        color, line = styles.get(objective, ("black", "-"))
        binding = ", ".join(comparison.binding[objective])
        ax.plot(plan.s, plan.sdot, color=color, linestyle=line,
                label=f"{objective}: {plan.duration:.3f} s (binding: {binding})")
    ax.set_xlabel("path coordinate S [m]")
    ax.set_ylabel("path speed S' [m/s]")
    ax.set_title(f"Redundancy objectives on '{comparison.task}':\nreaction saves "
                 f"{100 * comparison.saving:.1f} % of the time")
    ax.legend(fontsize=7, loc="lower center")
    ax.set_ylim(bottom=0.0)
    return fig, ax


def PlotPoseTracking(plan: Plan, result, ax: Optional[Axes] = None
                     ) -> tuple[Figure, Axes]:
    """The simulated pose error over the plan (`PoseTrackingErrors`):
    position [m] and rotation [rad] against time [s], log scale.  Returns
    (fig, ax)."""
    fig, ax = _axes(ax, (7.0, 3.4))
    t, position, rotation = PoseTrackingErrors(plan, result)
    floor = 1e-16  # log scale: exact zeros at the start
    ax.semilogy(t, np.maximum(position, floor), label="position error [m]")
    ax.semilogy(t, np.maximum(rotation, floor), label="rotation error [rad]")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("pose error [m, rad]")
    ax.set_title("Simulated end effector against the pose path (nominal)")
    ax.legend(fontsize=8)
    return fig, ax
