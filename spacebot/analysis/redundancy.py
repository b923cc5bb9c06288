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

import numpy as np

from spacebot.config.task import TaskConfig, load_task_config
from spacebot.core.errors import ConfigError
from spacebot.dynamics.rates import RateLimits
from spacebot.kinematics.pose_terms import PoseErrors
from spacebot.path.orientation import REDUNDANCY_OBJECTIVES, PosePath
from spacebot.planning import LoadTask, Plan, PlanBdg, PlanConvex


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
    if RateLimits.FromConfig(base.limits):
        raise ConfigError("the redundancy comparison plans on the switching points or "
                          "the convex program, which cannot hold the task's "
                          "third-order limits; compare without them")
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


