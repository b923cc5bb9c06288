"""Figures of pose paths on 6/7-joint arms: the joint angles along the path,
the redundancy objectives' profiles side by side, and the simulated pose
error."""

from __future__ import annotations

from typing import Optional

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from spacebot.analysis.redundancy import PoseTrackingErrors, RedundancyComparison
from spacebot.planning import Plan
from spacebot.planning.problem import PathProblem
from spacebot.plots.common import NewAxes


def PlotJointAngles(problem: PathProblem, ax: Optional[Axes] = None
                    ) -> tuple[Figure, Axes]:
    """The arm's joint angles q(S) (N, na) [rad] along the problem's grid,
    with each joint's limits (dashed) where they are within the plot's range.
    Returns (fig, ax)."""
    fig, ax, _ = NewAxes(ax, (7.0, 3.8))
    robot, kin = problem.robot, problem.dynamics.kinematics
    lower, upper = robot.arm_joint_limits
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
    fig, ax, _ = NewAxes(ax, (7.0, 4.0))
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
    fig, ax, _ = NewAxes(ax, (7.0, 3.4))
    t, position, rotation = PoseTrackingErrors(plan, result)
    floor = 1e-16  # log scale: exact zeros at the start
    ax.semilogy(t, np.maximum(position, floor), label="position error [m]")
    ax.semilogy(t, np.maximum(rotation, floor), label="rotation error [rad]")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("pose error [m, rad]")
    ax.set_title("Simulated end effector against the pose path (nominal)")
    ax.legend(fontsize=8)
    return fig, ax
