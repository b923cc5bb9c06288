"""A planning problem: a robot, a path on a grid, its dynamics and its limits."""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import math
import os
from typing import Optional

import numpy as np

from spacebot.config.task import (
    MAX_PAYLOAD_MASS_KG,
    TaskConfig,
    check_mode_and_frame,
    check_task_config,
    load_task_config,
)
from spacebot.core.checks import CheckGridPoints, CheckNumber, CheckPositive
from spacebot.core.errors import ConfigError, SpacebotError
from spacebot.dynamics.actuation import Actuation, HeldBase, ParseActuation
from spacebot.dynamics.rates import MakeRateRows, RateLimits
from spacebot.dynamics.rows import PathDynamics, Rows, UniformGrid
from spacebot.dynamics.tip_speed import TipSpeedBounds
from spacebot.kinematics.common import DEFAULT_SINGULARITY_TOLERANCE
from spacebot.kinematics.inertial import SolveInertialPathKinematics
from spacebot.kinematics.solve import SolvePathKinematics
from spacebot.path.curves import Path
from spacebot.path.task import MakeTaskPath
from spacebot.planning.clearance import CheckHeldPayload, CheckShapesFor
from spacebot.system.model import MakeSpaceRobot, SpaceRobot
from spacebot.system.payload import MakePayload

_logger = logging.getLogger(__name__)

MAX_JOINT_STEP_RAD = 0.05
"""The largest change of any joint angle between neighbouring grid points [rad].

A coarser grid is refused.  Why: the planners keep the limits at the grid
points and the time they find converges to first order in the grid spacing
(tests/test_planning.py): on the reference task a joint step of 0.03 rad costs
1.4 % of the time and 0.3 rad costs 26 %, and a step near pi could put phi4 on
the wrong turn.  0.05 rad (about 3 degrees) keeps the discretisation error of
the time at a few per cent at worst; N = 1000 on the paper's paths gives
steps of 0.003 rad.
"""


def CheckGridResolution(
    kinematics, max_joint_step_rad: float = MAX_JOINT_STEP_RAD
) -> None:
    """Refuses a grid on which some joint moves more than max_joint_step_rad
    between neighbouring grid points (ConfigError naming S and the number of
    grid points that would do).  kinematics: `PathKinematics` with q (N, na)."""
    q = np.asarray(kinematics.q)
    if len(q) < 2:
        return
    step = np.max(np.abs(np.diff(q, axis=0)), axis=1)
    k = int(np.argmax(step))
    if step[k] > max_joint_step_rad:
        n = len(q)
        # 10 % above the linear estimate: the largest step of a finer grid
        # samples the peak joint rate differently.
        needed = int(math.ceil(1.1 * (n - 1) * step[k] / max_joint_step_rad)) + 1
        raise ConfigError(
            f"the grid is too coarse for the path: the joints move {step[k]:.3g} rad "
            f"between grid points at S = {kinematics.s[k]:.6g}..{kinematics.s[k + 1]:.6g}"
            f" (at most {max_joint_step_rad:g} rad); use at least {needed} grid "
            "points (--grid-points)"
        )


@dataclasses.dataclass
class PathProblem:
    """Everything a planner needs, on one grid.

    start_speed, end_speed: S' at the ends [m/s].  dynamics: m*, b* and the
    limits at the grid, and the one home of the actuation, the failed jets
    and the margin (`actuation`, `failed_jets`, `margin` read them there).
    jet_force_N, motor_torque_Nm: the task's overrides (None: the model's
    limits).  frame: the path's frame ("base" or "inertial").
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
    frame: str = "base"
    max_joint_step_rad: float = MAX_JOINT_STEP_RAD
    # The tip-speed limit the problem plans with [m/s] (`WithTipSpeedLimit`).
    max_tip_speed_m_s: Optional[float] = None
    # The least distance the motion must keep between the robot's shapes [m]
    # (`spacebot.planning.clearance`).
    clearance_m: float = 0.0
    # The path search that found this path (`spacebot.search.PathSearch`;
    # None: the task gave its path).
    path_search: Optional[object] = None
    # The task's third-order limits (`spacebot.dynamics.rates`; empty: none).
    rate_limits: RateLimits = RateLimits()
    # The largest residual appendage vibration the task allows [rad] (None:
    # none asked; `spacebot.planning.vibration`).
    max_residual_deflection_rad: Optional[float] = None

    def RateRows(self):
        """The rate rows of the third-order limits on this problem's grid
        (`spacebot.dynamics.rates.MakeRateRows`; None without any)."""
        return MakeRateRows(self.dynamics, self.rate_limits, self.robot.motor_names)

    @property
    def actuation(self) -> Actuation:
        """What holds or moves the base (`spacebot.dynamics.actuation`)."""
        return self.dynamics.actuation

    @property
    def failed_jets(self) -> tuple:
        """The names of the jets planned as giving no force."""
        return tuple(self.dynamics.jets.failed) if self.dynamics.jets is not None else ()

    @property
    def s(self) -> np.ndarray:
        return self.dynamics.s

    @property
    def s_unit(self) -> str:
        """The unit of S: "rad" on a joint-space path, else "m"."""
        return "rad" if getattr(self.path, "space", "task") == "joint" else "m"

    def DynamicsAt(self, s: np.ndarray) -> PathDynamics:
        """Kinematics, m*, b* and limits at any path coordinates s (M,).

        The model's rows are computed exactly there (at the problem's
        margin); rows the problem's
        dynamics changed (tightened, dropped, replaced) keep their G and take
        their limits interpolated linearly in S between the grid points, as
        the first-order bounds always do.
        """
        kinematics = self.KinematicsAt(s)
        fresh = self.actuation.CalcPathDynamics(
            self.robot, kinematics, self.jet_force_N, self.motor_torque_Nm,
            self.failed_jets, jet_facets=self.dynamics.jet_facets,
        )
        if self.dynamics.model_rows:
            fresh = fresh.WithMargin(self.margin)
        fresh = dataclasses.replace(
            fresh, speed_bounds=self.dynamics.speed_bounds.Interpolated(s, self.s))
        return fresh if self.dynamics.model_rows else fresh.WithRowsOf(self.dynamics)

    def KinematicsAt(self, s: np.ndarray):
        """The arm's motion along the path at any path coordinates s (M,)
        (`spacebot.kinematics.common.PathKinematics`: q, dq, ddq)."""
        s = np.asarray(s, dtype=float)
        if self.frame != "base":
            return self.dynamics.kinematics.At(s)
        return SolvePathKinematics(
            self.robot, self.path, s, self.elbow_sign, self.singularity_tolerance,
            q_guess=self.dynamics.kinematics.q[0])

    def RowsAt(self, s: np.ndarray) -> tuple[Rows, np.ndarray, tuple]:
        """The rows (`spacebot.dynamics.rows.Rows`) at any path coordinates s (M,),
        the arm's angles there (M, na) [rad] and the required forces' factors
        (forces_m, forces_b) (M, nF): the grid's where s is a grid point, else
        `DynamicsAt`.  First-order bounds are interpolated linearly between
        grid points."""
        s = np.asarray(s, dtype=float)
        dyn = self.dynamics
        grid = self.s
        i = np.clip(np.searchsorted(grid, s), 0, len(grid) - 1)
        on_grid = grid[i] == s
        names = ("m", "b", "lower", "upper", "lower_slope", "upper_slope",
                 "forces_m", "forces_b")
        arrays = {n: getattr(dyn, n)[i].copy() for n in names}
        q = dyn.kinematics.q[i].copy()
        if not np.all(on_grid):
            unique, inverse = np.unique(s[~on_grid], return_inverse=True)
            _logger.info("dynamics at %d path points", unique.size)
            extra = self.DynamicsAt(unique)
            for n in names:
                arrays[n][~on_grid] = getattr(extra, n)[inverse]
            q[~on_grid] = extra.kinematics.q[inverse]
        forces = (arrays.pop("forces_m"), arrays.pop("forces_b"))
        rows = Rows(s=s, limit_names=list(dyn.limit_names),
                    speed_bounds=dyn.speed_bounds.Interpolated(s, grid), **arrays)
        return rows, q, forces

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

    def WithJetFacets(self, facets) -> "PathProblem":
        """A copy whose jet rows are these facets (indices into the jets'
        `JetSet.Facets`; None: all)."""
        dyn = self.dynamics
        return dataclasses.replace(self, dynamics=dyn.WithJets(dyn.jets, facets)
                                   if facets is not None else
                                   dyn.WithJets(dyn.jets, np.arange(
                                       dyn.jets.Facets().num_rows)))

    def WithFailedJets(self, failed_jets) -> "PathProblem":
        """A copy planned with these jets (names; with the problem's own failed
        ones) giving no force.  Raises ConfigError for an unknown name and when
        the rest cannot hold the base, naming the wrench direction lost."""
        failed = tuple(dict.fromkeys(tuple(self.failed_jets) + tuple(failed_jets)))
        if failed == tuple(self.failed_jets):
            return self
        jets = self.dynamics.jets.WithFailed(failed)
        return dataclasses.replace(self, dynamics=self.dynamics.WithJets(jets))

    def WithStuckJets(self, stuck_jets) -> "PathProblem":
        """A copy planned with these jets (names) stuck fully open: each a
        constant force the others counter (`JetSet.WithStuck`).  Raises
        ConfigError for an unknown or already failed name and when the rest
        cannot counter them, naming the wrench direction they cannot make."""
        if self.margin > 0 and tuple(stuck_jets):
            # WithMargin scales every facet's bounds, the stuck jet's constant
            # wrench in them too: the others would counter too little of it.
            raise ConfigError(f"a jet stuck open ({', '.join(stuck_jets)}) is not planned "
                              f"with a control margin (--margin {self.margin:g}): plan it "
                              "without")
        jets = self.dynamics.jets.WithStuck(stuck_jets)
        if jets is self.dynamics.jets:
            return self
        return dataclasses.replace(self, dynamics=self.dynamics.WithJets(jets))

    @property
    def stuck_jets(self) -> tuple:
        """The jets planned as stuck fully open (names)."""
        return tuple(self.dynamics.jets.stuck) if self.dynamics.jets is not None else ()

    def WithMargin(self, margin: float) -> "PathProblem":
        """A copy planned with (1 - margin) of every actuator's limits, the
        rest kept for feedback (`PathDynamics.WithMargin`; margin in [0, 1))."""
        return dataclasses.replace(self, dynamics=self.dynamics.WithMargin(margin))

    @property
    def margin(self) -> float:
        """The control margin the problem plans with (0: none)."""
        return self.dynamics.margin

    def OnGrid(self, s: np.ndarray) -> "PathProblem":
        """The same problem on other grid points s (N,) from 0 to the path's
        length, rising (a refined grid): kinematics, dynamics and first-order
        bounds computed there, with the problem's limits, failed jets,
        actuation, tip-speed limit and margin.  Refuses (ConfigError) a
        problem whose rows were changed by hand (`PathDynamics.model_rows`)."""
        if not self.dynamics.model_rows:
            raise ConfigError("this problem's rows were changed by hand: it cannot be "
                              "moved to another grid")
        problem = MakePathProblem(
            self.robot, self.path, grid=s, elbow_sign=self.elbow_sign,
            jet_force_N=self.jet_force_N, motor_torque_Nm=self.motor_torque_Nm,
            start_speed=self.start_speed, end_speed=self.end_speed, name=self.name,
            singularity_tolerance=self.singularity_tolerance,
            max_joint_step_rad=self.max_joint_step_rad, failed_jets=self.failed_jets,
            mode=self.actuation, frame=self.frame, clearance_m=self.clearance_m)
        if self.max_tip_speed_m_s is not None:
            problem = WithTipSpeedLimit(problem, self.max_tip_speed_m_s)
        problem = dataclasses.replace(
            problem, rate_limits=self.rate_limits,
            max_residual_deflection_rad=self.max_residual_deflection_rad)
        return problem.WithMargin(self.margin)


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
    max_joint_step_rad: float = MAX_JOINT_STEP_RAD,
    failed_jets=(),
    mode: "Actuation | str" = HeldBase,
    frame: str = "base",
    grid: Optional[np.ndarray] = None,
    clearance_m: float = 0.0,
) -> PathProblem:
    """The problem of a path on a uniform grid of num_points.

    Refuses (ConfigError) an elbow_sign other than +1 or -1, start or end
    speeds that are not finite and >= 0, a non-positive singularity tolerance
    and a grid on which a joint moves more than max_joint_step_rad between
    grid points (`CheckGridResolution`).  grid: the grid points S (N,)
    instead of a uniform grid of num_points (rising from 0 to the path's
    length).  clearance_m: the least distance the motion must keep between
    the robot's shapes [m] (>= 0; checked by `PlanPath`).
    """
    if not isinstance(path, Path):
        raise ConfigError(
            f"path must be a spacebot.path.curves.Path, got {type(path).__name__}")
    if isinstance(elbow_sign, bool) or elbow_sign not in (1, -1):
        raise ConfigError(f"elbow_sign must be +1 or -1, got {elbow_sign!r}")
    start_speed = CheckNumber("start_speed", start_speed, low=0.0)
    end_speed = CheckNumber("end_speed", end_speed, low=0.0)
    singularity_tolerance = CheckPositive("singularity_tolerance", singularity_tolerance)
    max_joint_step_rad = CheckPositive("max_joint_step_rad", max_joint_step_rad)
    clearance_m = CheckNumber("clearance_m", clearance_m, low=0.0)
    actuation = ParseActuation(mode, "the problem")
    check_mode_and_frame(actuation.name, frame, "the problem")
    s = UniformGrid(path.length, num_points) if grid is None else _CheckGrid(grid, path)
    if frame == "base":
        kinematics = SolvePathKinematics(robot, path, s, elbow_sign,
                                         singularity_tolerance)
    else:
        kinematics = SolveInertialPathKinematics(robot, path, s, elbow_sign, actuation,
                                                 singularity_tolerance)
    CheckGridResolution(kinematics, max_joint_step_rad)
    dynamics = actuation.CalcPathDynamics(
        robot, kinematics, jet_force_N, motor_torque_Nm, failed_jets)
    return PathProblem(
        robot=robot, path=path, elbow_sign=elbow_sign, dynamics=dynamics,
        start_speed=float(start_speed), end_speed=float(end_speed),
        jet_force_N=jet_force_N, motor_torque_Nm=motor_torque_Nm, name=name,
        singularity_tolerance=singularity_tolerance, frame=frame,
        max_joint_step_rad=max_joint_step_rad, clearance_m=float(clearance_m),
    )


def _CheckGrid(grid, path: Path) -> np.ndarray:
    """grid as grid points (N >= 2,) rising strictly from 0 to path's length."""
    s = np.asarray(grid, dtype=float)
    CheckGridPoints(len(s) if s.ndim == 1 else 0)
    if not (np.all(np.isfinite(s)) and s[0] == 0.0 and np.all(np.diff(s) > 0)
            and abs(s[-1] - path.length) <= 1e-12 * max(1.0, path.length)):
        raise ConfigError("grid must rise strictly from 0 to the path's length "
                          f"({path.length:.6g})")
    return s


def ReadTask(task: "TaskConfig | str | os.PathLike") -> tuple[TaskConfig, str, str]:
    """(config, name, where) of a task file or TaskConfig: its checked
    config, its name (the file's stem; "task") and what its messages name
    (the file; "task")."""
    if isinstance(task, TaskConfig):
        check_task_config(task)
        return task, "task", "task"
    config = load_task_config(task)
    return config, os.path.splitext(os.path.basename(os.fspath(task)))[0], os.fspath(task)


@contextlib.contextmanager
def NamingTask(where: Optional[str]):
    """Re-raises a SpacebotError from the block as the same kind naming the
    task where (once: an error that names it already passes as it is; None:
    every error passes)."""
    try:
        yield
    except SpacebotError as e:
        if where is None or e.source == where:
            raise
        raise type(e)(f"{where}: {e}", source=where) from None


def CheckPayloadMass(payload_mass_kg: Optional[float]) -> Optional[float]:
    """A payload mass given instead of the task's: None, or a mass in
    [0, MAX_PAYLOAD_MASS_KG] [kg] (ConfigError otherwise)."""
    if payload_mass_kg is None:
        return None
    return CheckNumber("payload mass (kg)", payload_mass_kg, low=0.0,
                       high=MAX_PAYLOAD_MASS_KG)


def TaskRobot(config: TaskConfig, robot: Optional[SpaceRobot] = None,
              payload_mass_kg: Optional[float] = None) -> SpaceRobot:
    """The task's robot with the task's payload (its mass replaced by
    payload_mass_kg when given; 0: none) welded to the end effector: the
    system's, or robot rebuilt with that payload where it carries another."""
    payload = MakePayload(config.payload, CheckPayloadMass(payload_mass_kg))
    return (MakeSpaceRobot(config.system, payload) if robot is None
            else robot.WithPayload(payload))


def LoadTask(
    task: "TaskConfig | str | os.PathLike",
    num_points: int = 1000,
    robot: Optional[SpaceRobot] = None,
    failed_jets=(),
    mode: "Actuation | str | None" = None,
    payload_mass_kg: Optional[float] = None,
) -> PathProblem:
    """The problem of a task file (or TaskConfig) on num_points grid points,
    planned with failed_jets (names) giving no force, in mode (None: the
    task's; `spacebot.dynamics.modes`), the task's payload (its mass
    replaced by payload_mass_kg when given; 0: none) welded to the robot's
    end effector (robot: the system's robot, given to share one; a robot
    carrying another payload is rebuilt with this one).  A move task is
    refused: `spacebot.search.LoadTask` finds its path first."""
    config, name, where = ReadTask(task)
    if config.move is not None:
        raise ConfigError(
            f"{where}: a move task (spacebot finds its path): load it with "
            "spacebot.LoadTask (spacebot.search.LoadTask), which runs the path search",
            source=where)
    return TaskProblem(config, num_points, robot, failed_jets, mode, payload_mass_kg,
                       name=name, where=where)


def TaskProblem(config: TaskConfig, num_points: int = 1000,
                robot: Optional[SpaceRobot] = None, failed_jets=(),
                mode: "Actuation | str | None" = None,
                payload_mass_kg: Optional[float] = None, name: str = "task",
                where: Optional[str] = "task") -> PathProblem:
    """`LoadTask` of a checked task config that gives its path (`ReadTask`):
    its problem named name, its errors naming where (None: as raised)."""
    CheckGridPoints(num_points)
    # The mode string is parsed here, once: downstream asks the actuation.
    actuation = ParseActuation(config.mode if mode is None else mode, where or name)
    check_mode_and_frame(actuation.name, config.frame, where or name)
    # The task's jet limit is for the jets; the other modes fly them off.
    jet_force_N = config.limits.jet_force_N if actuation.uses_jets else None
    payload_mass_kg = CheckPayloadMass(payload_mass_kg)
    with NamingTask(where):
        robot = TaskRobot(config, robot, payload_mass_kg)
        problem = MakePathProblem(
            robot,
            MakeTaskPath(config),
            num_points=num_points,
            elbow_sign=config.elbow_sign,
            jet_force_N=jet_force_N,
            motor_torque_Nm=config.limits.motor_torque_Nm,
            start_speed=config.start_speed,
            end_speed=config.end_speed,
            name=name,
            failed_jets=failed_jets,
            mode=actuation,
            frame=config.frame,
            clearance_m=config.clearance_m,
        )
        if config.max_tip_speed_m_s is not None:
            problem = WithTipSpeedLimit(problem, config.max_tip_speed_m_s)
        problem = dataclasses.replace(
            problem, rate_limits=RateLimits.FromConfig(config.limits),
            max_residual_deflection_rad=config.max_residual_deflection_rad)
        CheckShapesFor(robot, config.clearance_m)
        CheckHeldPayload(robot, problem.dynamics.kinematics.q[0])
    return problem


def WithTipSpeedLimit(problem: PathProblem, max_tip_speed_m_s: float) -> PathProblem:
    """A copy of problem whose end effector moves at most max_tip_speed_m_s
    [m/s]: the first-order bound S' <= v / |p'(S)| (`TipSpeedBounds`; v on an
    arc-length path), which every planner honours."""
    CheckPositive("max_tip_speed_m_s", max_tip_speed_m_s)
    bounds = TipSpeedBounds(problem.path, problem.s, float(max_tip_speed_m_s))
    return dataclasses.replace(
        problem, dynamics=problem.dynamics.WithSpeedBounds(bounds),
        max_tip_speed_m_s=float(max_tip_speed_m_s))
