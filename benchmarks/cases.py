"""What the benchmarks measure: the problems, the sizes and the targets.

Each case is a dataclass; `benchmarks.run` times spacebot and the peers on
them and `benchmarks.report` turns the numbers into tables.
"""

from __future__ import annotations

import dataclasses

from spacebot.config.files import REFERENCE_TASK_URL
from spacebot.config.task import TaskConfig, load_task_config
from spacebot.path.curves import MakePath, Path, SplinePath
from spacebot.path.task import MakeTaskPath
from spacebot.planning import MakePathProblem, PathProblem
from spacebot.planning.problem import WithTipSpeedLimit
from spacebot.system.model import MakeSpaceRobot, SpaceRobot


@dataclasses.dataclass(frozen=True)
class Targets:
    """The speed issue's targets (`benchmarks.report.CheckTargets` checks them)."""

    # Budget of spacebot end to end (path dynamics + BDG) at N = 1000 [s].
    end_to_end_budget_s: float = 0.100
    # Largest relative difference of the optimal time from toppra's on the
    # same discrete model (interpolation), at N = 1000.
    optimal_time_agreement: float = 1e-3
    # Smallest real-time factor of the nominal simulation at the default accuracy.
    real_time_factor: float = 5.0
    # Largest log-log slope of end-to-end time against N (>= 1000): at most
    # linear.  (A slope below 1 is a per-call cost that N = 1000 does not yet
    # amortise: since the compiled path terms, about 0.8.)
    linear_slope_max: float = 1.2
    # Largest end-to-end time of the 16-jet layout over the 6-jet one.
    thruster_layout_ratio: float = 2.0
    # The 16-jet plan's minimum-propellant allocation [s] and its nominal
    # simulation's smallest real-time factor; replanning its rest after a jet
    # fails (median over the failures drawn) [s]; the smallest speed-up over
    # toppra end to end at N = 1000 of the in-flight issue.
    thruster_allocation_budget_s: float = 0.100
    thruster_real_time_factor: float = 20.0
    replan_budget_s: float = 0.005
    toppra_speedup_in_flight: float = 8.0
    # Budgets of the convex planner's linear program (grid plan, program
    # "auto") by N [s], and its largest relative difference from BDG's time.
    convex_lp_budget_s: tuple[tuple[int, float], ...] = ((1000, 0.060), (10000, 1.0))
    convex_lp_agreement: float = 1e-6
    # Smallest speed-up over toppra end to end (same problem), at these N.
    toppra_speedup: float = 3.0
    toppra_speedup_sizes: tuple[int, ...] = (1000, 10000)
    # Largest cost of the default plan (grid refined to the accuracy target)
    # over a 1000-point plan on the reference task, both with their summary.
    accuracy_overhead: float = 1.20
    # Largest cost of `plan` with the path's clearance check over the plan
    # alone, at N = 1000 on the reference task.
    clearance_overhead: float = 1.25
    # Budgets of the path search [s wall, 2 cores]: the reference move (3
    # joints) and the 7-DOF pose-to-pose move.
    reference_move_budget_s: float = 10.0
    arm7_move_budget_s: float = 30.0
    # Smallest real-time factors of the simulation by variant, at the default
    # accuracy, of the integration and of the whole Simulate call.
    variant_real_time_factor: tuple[tuple[str, float], ...] = (
        ("nominal", 20.0), ("model-error", 15.0))
    # Budget of `size` on the two shipped tasks (problems + SizeTasks) [s].
    sizing_budget_s: float = 2.0
    # Budget of a plan under third-order limits (the smooth planner, limits
    # held inside the intervals) at N = 1000 on the reference task [s].
    smooth_budget_s: float = 1.0
    # Budget of the 7-DOF pose task end to end (pose-path IK + redundancy +
    # m*, b* + BDG) at N = 1000 [s].
    arm7_end_to_end_budget_s: float = 0.100


@dataclasses.dataclass(frozen=True)
class SimulationBounds:
    """The simulation issue's bounds (nominal feedforward, reference task); the
    field names are `SimulationResult` attributes and results.json keys."""

    # Largest displacement of the base [m].
    max_base_displacement_m: float = 1e-5
    # Largest rotation of the base [rad].
    max_base_rotation_rad: float = 5e-5
    # Largest distance of the end effector from the path [m].
    max_path_error_m: float = 1e-3

    def items(self) -> list[tuple[str, float]]:
        """(name, bound) pairs in field order."""
        return list(dataclasses.asdict(self).items())


@dataclasses.dataclass
class TaskCase:
    """A task-space problem: the robot, the path and the task's limits."""

    robot: SpaceRobot
    path: Path
    # Sign of phi6 on the inverse-kinematics branch (+1 or -1).
    elbow_sign: int
    # The task's jet and motor limits [N], [N m]; None keeps the model's.
    jet_force_N: float | None
    motor_torque_Nm: float | None

    @classmethod
    def Load(cls, url: str = REFERENCE_TASK_URL) -> TaskCase:
        """The task file at url (a package:// URL or a path) on its system."""
        config = load_task_config(url)
        return cls(robot=MakeSpaceRobot(config.system), path=MakePath(config.path),
                   elbow_sign=config.elbow_sign,
                   jet_force_N=config.limits.jet_force_N,
                   motor_torque_Nm=config.limits.motor_torque_Nm)

    def MakeProblem(self, num_points: int) -> PathProblem:
        """The path problem on num_points grid points (path dynamics included)."""
        return MakePathProblem(self.robot, self.path, num_points,
                               jet_force_N=self.jet_force_N,
                               motor_torque_Nm=self.motor_torque_Nm,
                               elbow_sign=self.elbow_sign)


@dataclasses.dataclass(frozen=True)
class JointCase:
    """Drake's Toppra's case: the joint-space path and torque limit of the
    cross-check in tests/test_planning.py (jets unlimited in effect)."""

    # Joint-space waypoints of the spline [rad].  Shape (3, na).
    waypoints: tuple[tuple[float, ...], ...] = ((0.3, -0.5, 1.2), (0.9, -0.2, 0.8),
                                                (1.5, 0.3, 1.0))
    # |tau_j| <= motor_torque_Nm for every motor [N m].
    motor_torque_Nm: float = 2.0
    # A jet limit too large to bind [N].
    jet_force_N: float = 1e6

    def MakePath(self) -> SplinePath:
        """The joint-space spline through the waypoints."""
        return SplinePath([list(q) for q in self.waypoints], space="joint")

    def MakeProblem(self, robot: SpaceRobot, path: Path, num_points: int) -> PathProblem:
        """The path problem of path on num_points grid points under these limits."""
        return MakePathProblem(robot, path, num_points, jet_force_N=self.jet_force_N,
                               motor_torque_Nm=self.motor_torque_Nm)


@dataclasses.dataclass(frozen=True)
class Suite:
    """Which sizes, accuracies and repeats one run measures."""

    # Timed calls per measurement (after one untimed warm-up call).
    repeats: int
    # Grid sizes of planning and end to end.
    sizes: tuple[int, ...]
    # Grid sizes of the path dynamics (inverse kinematics + m*, b*).
    dynamics_sizes: tuple[int, ...]
    # Grid sizes of the Drake Toppra case.
    drake_sizes: tuple[int, ...]
    # Integrator accuracies of the nominal simulation.
    accuracies: tuple[float, ...]
    # Largest N the convex planner and the toppra library are timed at.
    convex_max_n: int = 10000
    toppra_max_n: int = 10000
    # True for the smoke run (--quick).
    quick: bool = False

    @classmethod
    def Full(cls, repeats: int | None = None) -> Suite:
        """Every size (the README's tables); 7 repeats by default."""
        return cls(repeats=repeats or 7, sizes=(100, 1000, 10000),
                   dynamics_sizes=(100, 300, 1000, 3000, 10000),
                   drake_sizes=(100, 1000, 10000), accuracies=(1e-9, 1e-6))

    @classmethod
    def Quick(cls, repeats: int | None = None) -> Suite:
        """Small sizes and few repeats (2 by default): a smoke run."""
        return cls(repeats=repeats or 2, sizes=(100, 1000), dynamics_sizes=(100, 1000),
                   drake_sizes=(1000,), accuracies=(1e-9,), quick=True)

    @property
    def simulation_repeats(self) -> int:
        """Simulations per variant (each takes about a second)."""
        return min(self.repeats, 3)



ARM7_TASK_URL = "package://spacebot/tasks/arm7_pose.yaml"
"""The 7-DOF arm's pose task (reaction redundancy) of the arms benchmark."""


@dataclasses.dataclass
class PoseTaskCase:
    """A pose-path task (orientation, redundancy) on its robot.  As for
    `TaskCase`, the task file is read once; every problem builds its pose
    path afresh (its arm resolution, cached on the path, is not reused
    between timed runs)."""

    robot: SpaceRobot
    config: TaskConfig

    @classmethod
    def Load(cls, url: str = ARM7_TASK_URL) -> "PoseTaskCase":
        config = load_task_config(url)
        return cls(robot=MakeSpaceRobot(config.system), config=config)

    def MakeProblem(self, num_points: int) -> PathProblem:
        """The path problem on num_points grid points: the pose path, its IK
        with the redundancy resolution, m*, b* (and the tip-speed bound)."""
        problem = MakePathProblem(self.robot, MakeTaskPath(self.config), num_points,
                                  jet_force_N=self.config.limits.jet_force_N,
                                  motor_torque_Nm=self.config.limits.motor_torque_Nm)
        if self.config.max_tip_speed_m_s is not None:
            problem = WithTipSpeedLimit(problem, self.config.max_tip_speed_m_s)
        return problem
