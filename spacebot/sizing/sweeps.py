"""Sweeps over the limits: the frontier F_min(tau), the lightest design on it,
and the design chart (minimum task times over a grid of (F, tau)).

Each sweep is a batch of independent jobs run by `spacebot.core.jobs.RunJobs`:
``executor=None`` runs them here, in turn; a `concurrent.futures.Executor`
(`spacebot.core.jobs.MakeProcessPool`, a Dask client's ``get_executor()``) runs
them there.  Jobs carry only NumPy data (the Drake plant is left behind) and
results are gathered in job order, so they do not depend on the executor.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Optional, Sequence

import numpy as np

from spacebot.config.studies import MassModelConfig, check_mass_model, load_mass_model
from spacebot.core.errors import ConfigError, InfeasibleError
from spacebot.core.jobs import Progress, RunJobs
from spacebot.sizing.limits import (
    JET,
    MOTOR,
    ActuatorMass,
    ChooseMethod,
    CountActuators,
    FloorTime,
    MinimumTime,
    SizingTask,
    TaskList,
)
from spacebot.sizing.rays import Homogeneous, LightestOnRays
from spacebot.sizing.solve import (
    LimitSizing,
    PolishedMax,
    SizeLimit,
    SizeTask,
    SolveSizing,
)


@dataclasses.dataclass
class Frontier:
    """The smallest jet limit for each motor limit: every task meets its time
    on and above the curve (jet_force_N (M,) [N] against motor_torque_Nm (M,)
    [N m]); the motor limit's floor (jets unlimited) and the jet limit's
    floor (motors unlimited) are its asymptotes."""

    motor_torque_Nm: np.ndarray
    jet_force_N: np.ndarray
    motor_floor_Nm: float
    jet_floor_N: float
    method: str


def _frontier_point(tasks, motor, method):
    """The smallest jet limit [N] with which every task meets its time at the
    motor limit motor [N m] (a picklable job)."""
    fixed = {MOTOR: motor}
    return max(SizeTask(t, JET, fixed, method)[0] for t in tasks)


def CalcFrontier(
    tasks: Sequence[SizingTask],
    num_points: int = 12,
    motor_torque_Nm: Optional[np.ndarray] = None,
    method: str = "auto",
    executor=None,
    progress: Optional[Progress] = None,
) -> Frontier:
    """The (motor limit, smallest jet limit) frontier for the tasks' times.

    motor_torque_Nm: where to evaluate it (M,) [N m]; default num_points
    between 1.02 times the motor floor (jets unlimited) and the motor limit
    beyond which more motor no longer saves jet force.  method: as for
    `SizeLimit`.  executor: where the points' jobs run (None: here, in turn;
    see `spacebot.core.jobs`).  progress: progress(done, total) after each point.
    """
    tasks = list(tasks)
    chosen = ChooseMethod(tasks, method)
    motor_floor = SizeLimit(tasks, MOTOR, other=math.inf, method=chosen).value
    jet_floor = SizeLimit(tasks, JET, other=math.inf, method=chosen).value
    if motor_torque_Nm is None:
        corner = SizeLimit(tasks, MOTOR, other=jet_floor * (1 + 1e-3),
                           method=chosen).value
        motor_torque_Nm = np.geomspace(motor_floor * 1.02, max(corner, motor_floor * 1.1),
                                       num_points)
    motor_torque_Nm = np.asarray(motor_torque_Nm, dtype=float)
    if np.any(motor_torque_Nm <= motor_floor):
        raise InfeasibleError(
            f"the frontier needs motor limits above {motor_floor:.6g} N m, the least "
            "with which the tasks meet their times even with unlimited jets"
        )
    jobs = [(tasks, float(m), chosen) for m in motor_torque_Nm]
    jets = RunJobs(_frontier_point, jobs, executor, progress, what="frontier")
    return Frontier(motor_torque_Nm, np.array(jets), motor_floor, jet_floor, chosen)


@dataclasses.dataclass
class Design:
    """The lightest (jet limit, motor limit) pair for a mass model.

    actuator_mass_kg = num_jets jet_kg_per_N F + num_motors motor_kg_per_Nm tau.
    """

    jet_force_N: float
    motor_torque_Nm: float
    actuator_mass_kg: float
    mass_model: MassModelConfig
    method: str
    task_times_s: list[float]
    # Bisection: the frontier the design was picked from (None for convex);
    # a chart of the same tasks reuses it.  Not part of the Summary.
    frontier: Optional[Frontier] = None

    def Summary(self) -> dict:
        """The design as plain Python (for JSON), without its frontier."""
        summary = dataclasses.asdict(self)
        del summary["frontier"]
        return summary


def _LightestByCone(tasks: Sequence[SizingTask], weights: dict) -> tuple[float, float]:
    """(jet limit [N], motor limit [N m]) of the lightest design by one cone
    program over both limits (weights: as for `SolveSizing`), its jet limit
    polished onto the switching points at its motor limit."""
    values = SolveSizing(tasks, weights, {})
    # The motor limit as the cone program gives it, plus a margin well
    # above its tolerance (~1e-8), so that the jet polish below never sits
    # on the motor floor's asymptote.
    motor = values[MOTOR] * (1 + 1e-7)
    # Its tolerance may also leave the motor limit below a task's floor
    # on the switching points (jets unlimited; measured 5.9e-5 below on a
    # seeded random task whose lightest design sits near that
    # asymptote), where no jet limit does: raise it 1e-6 above the floor.
    for task in tasks:
        for attempt in range(8):
            floor = FloorTime(task, JET, {MOTOR: motor})
            if floor < task.required_time_s:
                break
            # The one-kind scaling of the time, then growing steps where
            # it does not hold (speed bounds, a moving start).
            motor *= (floor / task.required_time_s) ** 2 * (1 + 1e-6) * (
                1 + 0.01 * (2 ** attempt - 1))
        else:
            raise InfeasibleError(
                f"task {task.name!r}: the cone program's motor limit "
                f"{values[MOTOR]:.6g} N m stays below the least with which the "
                "switching points meet its time with unlimited jets; use method "
                "'bisection'")
    jet = PolishedMax(tasks, JET, values[JET], {MOTOR: motor})
    return jet, motor


def LightestDesign(
    tasks: Sequence[SizingTask],
    mass_model: Optional[MassModelConfig] = None,
    method: str = "auto",
    executor=None,
    progress: Optional[Progress] = None,
) -> Design:
    """The lightest (F, tau) with which every task meets its time.

    Rays (what "auto" picks where the time scales as 1 / sqrt(limits),
    `spacebot.sizing.rays`): the lightest design over the ratio of motor to
    jet limit, on the switching-point planner.  Convex (what "auto" picks
    elsewhere, and "convex"): one SOCP over all tasks, minimising the
    actuator mass with both limits as decision variables, then the jet limit
    polished onto the switching points.  Bisection: the lightest point of
    the frontier (24 points), kept as the design's frontier.
    mass_model: None loads the documented defaults (`models/sizing_mass_model.yaml`).
    method: as for `SizeLimit`; the design's method says which ran ("rays",
    "convex" or "bisection").  executor, progress: for the frontier's jobs,
    as in `CalcFrontier`.
    """
    tasks = TaskList(tasks)
    mass_model = load_mass_model() if mass_model is None else mass_model
    check_mass_model(mass_model)
    chosen = ChooseMethod(tasks, method, auto="convex")
    nj, na = CountActuators(tasks)
    weights = {JET: nj * mass_model.jet_kg_per_N, MOTOR: na * mass_model.motor_kg_per_Nm}
    frontier, found = None, None
    if method == "auto" and chosen == "convex" and Homogeneous(tasks):
        found = LightestOnRays(tasks, weights)
    if found is not None:
        chosen = "rays"
        jet, motor, times = found
    elif chosen == "convex":
        jet, motor = _LightestByCone(tasks, weights)
    else:
        frontier = CalcFrontier(tasks, 24, method=chosen, executor=executor,
                                progress=progress)
        masses = ActuatorMass(tasks, mass_model, frontier.jet_force_N,
                              frontier.motor_torque_Nm)
        best = int(np.argmin(masses))
        motor = float(frontier.motor_torque_Nm[best])
        jet = float(frontier.jet_force_N[best])
    if found is None:
        times = [MinimumTime(t.problem, jet, motor) for t in tasks]
    return Design(jet, motor, float(ActuatorMass(tasks, mass_model, jet, motor)),
                  mass_model, chosen, times,
                  frontier=frontier if chosen == "bisection" else None)


@dataclasses.dataclass
class DesignChart:
    """Minimum task times over a grid of limits.

    jet_force_N (P,) [N], motor_torque_Nm (Q,) [N m]; times_s (tasks, P, Q) [s]
    (inf where a task cannot be done); required_times_s (tasks,).
    """

    jet_force_N: np.ndarray
    motor_torque_Nm: np.ndarray
    times_s: np.ndarray
    task_names: list[str]
    required_times_s: np.ndarray

    @property
    def worst_ratio(self) -> np.ndarray:
        """max over tasks of time / required time (P, Q): <= 1 meets every one."""
        return np.max(self.times_s / self.required_times_s[:, None, None], axis=0)

    @property
    def longest_time_s(self) -> np.ndarray:
        """The longest task's minimum time (P, Q) [s]."""
        return np.max(self.times_s, axis=0)


def ChartGrid(frontier: Frontier, num_points: int = 9) -> tuple[np.ndarray, np.ndarray]:
    """A (jet limits (P,) [N], motor limits (Q,) [N m]) grid of num_points
    each way around a frontier:
    from 0.8 times each floor to 1.25 times the frontier's largest jet limit
    and 1.3 times its largest motor limit."""
    jets = np.linspace(0.8 * frontier.jet_floor_N, 1.25 * frontier.jet_force_N.max(),
                       num_points)
    motors = np.linspace(0.8 * frontier.motor_floor_Nm,
                         1.3 * frontier.motor_torque_Nm.max(), num_points)
    return jets, motors


def _chart_row(task: SizingTask, jet: float, motors: Sequence[float]) -> list[float]:
    """The task's minimum times [s] at jet limit jet [N] and each motor limit
    of motors [N m] (a picklable job)."""
    return [MinimumTime(task.problem, jet, m) for m in motors]


def CalcDesignChart(
    tasks: Sequence[SizingTask],
    jet_force_N: np.ndarray,
    motor_torque_Nm: np.ndarray,
    executor=None,
    progress: Optional[Progress] = None,
) -> DesignChart:
    """Each task's minimum time at every (jet limit, motor limit) of the grid,
    by the switching-point planner: one job per task (of tasks) and jet limit.

    jet_force_N (P,) [N], motor_torque_Nm (Q,) [N m]: the grid.  executor:
    where the jobs run (None: here, in turn; see `spacebot.core.jobs`).  progress:
    progress(done, total) after each job.
    """
    tasks = TaskList(tasks)
    jets = np.asarray(jet_force_N, dtype=float)
    motors = np.asarray(motor_torque_Nm, dtype=float)
    for name, values in (("jet_force_N", jets), ("motor_torque_Nm", motors)):
        if values.ndim != 1 or values.size == 0 or not np.all(np.isfinite(values)) \
                or np.any(values <= 0):
            raise ConfigError(f"chart {name} must be positive finite numbers, got {values}")
    jobs = [(task, float(F), motors.tolist()) for task in tasks for F in jets]
    rows = RunJobs(_chart_row, jobs, executor, progress, what="design chart")
    times = np.array(rows, dtype=float).reshape(len(tasks), jets.size, motors.size)
    return DesignChart(jets, motors, times, [t.name for t in tasks],
                       np.array([t.required_time_s for t in tasks]))


@dataclasses.dataclass
class SizingReport:
    """The answer to "which actuators do these tasks in time?".

    jet: the smallest jet limit, motors as in each task; motor: the smallest
    motor limit, jets as in each task; design: the lightest pair.
    """

    jet: LimitSizing
    motor: LimitSizing
    design: Design

    def Summary(self) -> dict:
        """The CLI's JSON: min_jet_force_N, min_motor_torque_Nm, lightest, tasks."""
        return {
            "min_jet_force_N": self.jet.value,
            "min_motor_torque_Nm": self.motor.value,
            "method": self.jet.method,
            "lightest": {
                "jet_force_N": self.design.jet_force_N,
                "motor_torque_Nm": self.design.motor_torque_Nm,
                "actuator_mass_kg": self.design.actuator_mass_kg,
                "mass_model": dataclasses.asdict(self.design.mass_model),
                "method": self.design.method,
            },
            "tasks": [
                {
                    "task": name,
                    "required_time_s": T,
                    "min_jet_force_N": jet,
                    "time_at_suite_min_jet_force_s": t_jet,
                    "fastest_with_unlimited_jets_s": floor_jet,
                    "min_motor_torque_Nm": motor,
                    "time_at_suite_min_motor_torque_s": t_motor,
                    "fastest_with_unlimited_motors_s": floor_motor,
                    "time_at_lightest_s": t_design,
                }
                for name, T, jet, t_jet, floor_jet, motor, t_motor, floor_motor, t_design
                in zip(self.jet.task_names, self.jet.required_times_s, self.jet.per_task,
                       self.jet.task_times_s, self.jet.floor_s, self.motor.per_task,
                       self.motor.task_times_s, self.motor.floor_s,
                       self.design.task_times_s)
            ],
        }


def SizeTasks(
    tasks: Sequence[SizingTask],
    mass_model: Optional[MassModelConfig] = None,
    method: str = "auto",
    executor=None,
    progress: Optional[Progress] = None,
) -> SizingReport:
    """The smallest jet limit (motors given), the smallest motor limit (jets
    given) and the lightest pair for the tasks' required times.

    mass_model, method: as for `LightestDesign`.  executor: where every job
    runs (None: here, in turn; see `spacebot.core.jobs`).  progress:
    progress(done, total) after each job of each step.
    """
    tasks = list(tasks)
    jet = SizeLimit(tasks, JET, method=method, executor=executor, progress=progress)
    motor = SizeLimit(tasks, MOTOR, method=method, executor=executor, progress=progress)
    design = LightestDesign(tasks, mass_model, method, executor, progress)
    return SizingReport(jet, motor, design)

