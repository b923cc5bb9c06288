"""A planning problem: a robot, a path on a grid, its dynamics and its limits."""

from __future__ import annotations

import dataclasses
import logging
import os
from typing import Optional

import numpy as np

from spacebot.dynamics import CalcPathDynamics, PathDynamics, uniform_grid
from spacebot.errors import ConfigError
from spacebot.kinematics import DEFAULT_SINGULARITY_TOLERANCE, SolvePathKinematics
from spacebot.model import MakeSpaceRobot, SpaceRobot
from spacebot.paths import MakePath, Path
from spacebot.schema import TaskConfig, check_task_config, load_task_config

_logger = logging.getLogger(__name__)


@dataclasses.dataclass
class PathProblem:
    """Everything a planner needs, on one grid.

    start_speed, end_speed: S' at the ends [m/s].  dynamics: m*, b* and the
    limits at the grid.  jet_force_N, motor_torque_Nm: the task's overrides
    (None: the model's limits).
    """

    robot: SpaceRobot
    path: Path
    elbow_sign: int
    dynamics: PathDynamics
    start_speed: float = 0.0
    end_speed: float = 0.0
    jet_force_N: Optional[float] = None
    motor_torque_Nm: Optional[float] = None
    name: str = "task"
    singularity_tolerance: float = DEFAULT_SINGULARITY_TOLERANCE

    @property
    def s(self) -> np.ndarray:
        return self.dynamics.s

    def DynamicsAt(self, s: np.ndarray) -> PathDynamics:
        """Kinematics, m*, b* and limits at any path coordinates s (M,)."""
        s = np.asarray(s, dtype=float)
        kinematics = SolvePathKinematics(
            self.robot, self.path, s, self.elbow_sign, self.singularity_tolerance,
            q_guess=self.dynamics.kinematics.q[0],
        )
        return CalcPathDynamics(
            self.robot, kinematics, self.jet_force_N, self.motor_torque_Nm
        )

    def WithLimits(self, jet_force_N=None, motor_torque_Nm=None) -> "PathProblem":
        """A copy with symmetric jet and/or motor limits replaced."""
        jet = self.jet_force_N if jet_force_N is None else jet_force_N
        motor = self.motor_torque_Nm if motor_torque_Nm is None else motor_torque_Nm
        return dataclasses.replace(
            self,
            dynamics=self.dynamics.WithLimits(jet_force_N, motor_torque_Nm),
            jet_force_N=jet,
            motor_torque_Nm=motor,
        )


def MakePathProblem(
    robot: SpaceRobot,
    path: Path,
    num_points: int = 1000,
    elbow_sign: int = 1,
    jet_force_N: Optional[float] = None,
    motor_torque_Nm: Optional[float] = None,
    start_speed: float = 0.0,
    end_speed: float = 0.0,
    name: str = "task",
    singularity_tolerance: float = DEFAULT_SINGULARITY_TOLERANCE,
) -> PathProblem:
    """The problem of a path on a uniform grid of num_points."""
    s = uniform_grid(path.length, num_points)
    kinematics = SolvePathKinematics(robot, path, s, elbow_sign, singularity_tolerance)
    dynamics = CalcPathDynamics(robot, kinematics, jet_force_N, motor_torque_Nm)
    return PathProblem(
        robot=robot, path=path, elbow_sign=elbow_sign, dynamics=dynamics,
        start_speed=float(start_speed), end_speed=float(end_speed),
        jet_force_N=jet_force_N, motor_torque_Nm=motor_torque_Nm, name=name,
        singularity_tolerance=singularity_tolerance,
    )


def LoadTask(
    task: "TaskConfig | str | os.PathLike",
    num_points: int = 1000,
    robot: Optional[SpaceRobot] = None,
) -> PathProblem:
    """The problem of a task file (or TaskConfig) on num_points grid points."""
    if isinstance(task, TaskConfig):
        config, name = task, "task"
        check_task_config(config)
    else:
        config = load_task_config(task)
        name = os.path.splitext(os.path.basename(os.fspath(task)))[0]
    if robot is None:
        robot = MakeSpaceRobot(config.system)
    if not isinstance(num_points, (int, np.integer)) or num_points < 2:
        raise ConfigError(f"grid points must be an integer >= 2, got {num_points!r}")
    return MakePathProblem(
        robot,
        MakePath(config.path),
        num_points=num_points,
        elbow_sign=config.elbow_sign,
        jet_force_N=config.limits.jet_force_N,
        motor_torque_Nm=config.limits.motor_torque_Nm,
        start_speed=config.start_speed,
        end_speed=config.end_speed,
        name=name,
    )
