"""Actuator sizing: the smallest jets and motors that do a set of tasks in time.

The paper's closing claim: the method designs the lightest system that performs
a set of tasks in a specified time.  For tasks i with required times T_i:

* the smallest jet force limit F (every jet, |F_j| <= F) with the motors as given,
* the smallest motor torque limit tau (every motor, |tau_j| <= tau) with the jets
  as given,
* the frontier F_min(tau) between the two, and the lightest pair on it for a
  linear actuator mass model (`spacebot.schema.MassModelConfig`),
* a design chart: the minimum task time over a grid of (F, tau).

Where the limits depend on position only the feasible set of (F, tau) for a
required time is convex: the limits enter the time-optimal program
(`spacebot.planning.convex`) linearly, so F, tau become decision variables of
the same second-order cone program and the smallest F is one SOCP per task
(method "convex"); the lightest pair is one SOCP over all tasks at once.  With
torque-speed lines (limits that depend on S') the program is not convex, and
sizing is a monotone bisection on the switching-point planner ("bisection"):
the minimum time never increases when a limit grows.

Sweeps (the frontier, the chart) are independent jobs run through a
`concurrent.futures.Executor` passed in: a process pool by default, or a Dask
client's `client.get_executor()`.  Jobs carry only NumPy data (the Drake plant
is left behind) and results are gathered in job order, so they do not depend
on the executor or the order jobs finish in.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import logging
import math
import multiprocessing
import os
from typing import Callable, Optional, Sequence

import numpy as np
import scipy.sparse as sp
from pydrake.solvers import MathematicalProgram

from spacebot.errors import ConfigError, InfeasibleError
from spacebot.limits import JET as JET_GROUP
from spacebot.limits import MOTOR as MOTOR_GROUP
from spacebot.planning.bdg import PlanBdg
from spacebot.planning.convex import (
    DEFAULT_SOLVER,
    AddTraversal,
    CheckSolved,
    LimitRows,
    MakeSolver,
    row_scale,
)
from spacebot.planning.problem import PathProblem
from spacebot.schema import MassModelConfig, check_mass_model, load_mass_model

_logger = logging.getLogger(__name__)

JET = "jet_force_N"
MOTOR = "motor_torque_Nm"
KINDS = (JET, MOTOR)
SIZING_METHODS = ("auto", "convex", "bisection")

# Bisection stops when the bracket is this narrow (relative).
BISECTION_RTOL = 1e-6
# A limit this many times the task's own is taken as "no finite limit does it".
_MAX_GROWTH = 1e6

Progress = Callable[[int, int], None]


# --------------------------------------------------------------------------
# Tasks, and the limits they keep or drop


@dataclasses.dataclass
class SizingTask:
    """One task of a sizing study: its problem and its required time [s].

    problem keeps only NumPy data (no Drake plant), so it pickles to any
    executor's workers.
    """

    problem: PathProblem
    required_time_s: float

    @property
    def name(self) -> str:
        return self.problem.name


def MakeSizingTasks(
    problems: Sequence[PathProblem], required_time_s: "float | Sequence[float]"
) -> list[SizingTask]:
    """Pairs each problem with its required time (one time for all, or one each).

    Raises ConfigError for an empty task set, a count mismatch, or a required
    time that is not a positive finite number.
    """
    problems = _task_list(problems)
    times = np.atleast_1d(np.asarray(required_time_s, dtype=float))
    if times.ndim != 1 or len(times) not in (1, len(problems)):
        raise ConfigError(
            f"give one required time for all tasks or one per task: {len(problems)} "
            f"tasks, {times.size} times"
        )
    times = np.broadcast_to(times, (len(problems),))
    tasks = []
    for problem, T in zip(problems, times):
        if not (math.isfinite(T) and T > 0):
            raise ConfigError(
                f"task {problem.name!r}: the required time must be a positive number "
                f"of seconds, got {float(T)!r}"
            )
        nj = problem.dynamics.num_jets
        na = problem.dynamics.m.shape[1] - nj
        if nj == 0 or na == 0:
            raise ConfigError(f"task {problem.name!r}: sizing needs both jets and motors")
        if tasks and (nj, na) != _counts(tasks):
            raise ConfigError(
                f"task {problem.name!r} has {nj} jets and {na} motors, task "
                f"{tasks[0].name!r} {_counts(tasks)[0]} and {_counts(tasks)[1]}: a "
                "sizing study sizes one system"
            )
        tasks.append(SizingTask(_portable(problem), float(T)))
    return tasks


def _task_list(tasks) -> list:
    tasks = list(tasks)
    if not tasks:
        raise ConfigError("sizing needs at least one task; the task set is empty")
    return tasks


def _portable(problem: PathProblem) -> PathProblem:
    """The problem without its robot and path (Drake objects do not pickle);
    planning needs only the dynamics and the end speeds."""
    return dataclasses.replace(problem, robot=None, path=None)


def _columns(dyn, kind: str) -> slice:
    nj = dyn.num_jets
    return slice(0, nj) if kind == JET else slice(nj, dyn.m.shape[1])


def _other(kind: str) -> str:
    return MOTOR if kind == JET else JET


def _dropped(problem: PathProblem, kind: str) -> PathProblem:
    """The problem with the `kind` limits removed (unlimited)."""
    group = JET_GROUP if kind == JET else MOTOR_GROUP
    return dataclasses.replace(problem, dynamics=problem.dynamics.WithoutGroup(group))


def _with(problem: PathProblem, jet: Optional[float], motor: Optional[float]):
    """The problem with the limits set: None keeps one, math.inf drops it."""
    for kind, value in ((JET, jet), (MOTOR, motor)):
        if value is not None and math.isinf(value):
            problem = _dropped(problem, kind)
    finite = {k: v for k, v in ((JET, jet), (MOTOR, motor))
              if v is not None and not math.isinf(v)}
    if finite:
        problem = problem.WithLimits(
            jet_force_N=finite.get(JET), motor_torque_Nm=finite.get(MOTOR)
        )
    return problem


def MinimumTime(problem: PathProblem, jet_force_N: Optional[float] = None,
                motor_torque_Nm: Optional[float] = None) -> float:
    """The minimum time [s] of the problem with the limits replaced.

    None keeps the problem's limit, math.inf removes it.  Returns math.inf when
    the path cannot be traversed (a limit too small to hold the arm up on it).
    """
    try:
        return PlanBdg(_with(problem, jet_force_N, motor_torque_Nm),
                       hold_inside_intervals=False).duration
    except InfeasibleError:
        return math.inf


def ReferenceLimit(problem: PathProblem, kind: str) -> float:
    """The problem's own (largest) limit of a kind [N or N m]."""
    dyn = problem.dynamics
    cols = _columns(dyn, kind)
    return float(np.max(np.maximum(np.abs(dyn.lower[:, cols]), dyn.upper[:, cols])))


def _describe(task: SizingTask, kind: str, fixed: dict) -> str:
    value = fixed.get(kind)
    value = ReferenceLimit(task.problem, kind) if value is None else value
    what, unit = ("jets", "N") if kind == JET else ("motors", "N m")
    return f"the {what} at {value:.6g} {unit}"


def FloorTime(task: SizingTask, kind: str, fixed: Optional[dict] = None) -> float:
    """The fastest the task can go with the `kind` limit removed and the other
    as fixed (None: the task's own; math.inf: removed too, when any positive
    time is possible for position-dependent limits) [s]."""
    fixed = fixed or {}
    if fixed.get(_other(kind)) == math.inf:
        return 0.0
    return MinimumTime(task.problem, **{**fixed, kind: math.inf})


def _floor_check(task: SizingTask, kind: str, fixed: dict) -> float:
    """FloorTime, raising InfeasibleError when the required time is not above it."""
    floor = FloorTime(task, kind, fixed)
    if task.required_time_s <= floor * (1 + 1e-9):
        raise InfeasibleError(
            f"task {task.name!r}: the required time {task.required_time_s:.6g} s is "
            f"not above {floor:.6g} s, the fastest this path allows with "
            f"{_describe(task, _other(kind), fixed)} and no {kind} limit at all: no "
            f"finite {kind} does it"
        )
    return floor


def _check_fixed(kind: str, value) -> None:
    if value is None or value == math.inf:
        return
    if not (isinstance(value, (int, float, np.floating)) and math.isfinite(value)
            and value > 0):
        raise ConfigError(
            f"the fixed {kind} must be a positive number (or math.inf for none), "
            f"got {value!r}"
        )


# --------------------------------------------------------------------------
# The cone program with limits as decision variables


def _add_task(prog, task: SizingTask, variables: dict, fixed: dict):
    """Adds one task's traversal with |T*_i| <= its kind's limit, which is a
    decision variable (variables[kind]) or fixed (fixed[kind], None: the
    problem's own), and sum(t) <= the required time."""
    problem = _with(task.problem, fixed.get(JET), fixed.get(MOTOR))
    dyn = problem.dynamics
    z, t = AddTraversal(prog, dyn, problem.start_speed, problem.end_speed,
                        name=f"_{task.name}")
    N, K = dyn.m.shape
    scale = row_scale(dyn)
    kind_of = np.where(np.arange(K) < dyn.num_jets, 0, 1)
    row_kind = np.tile(kind_of, N)
    for right_end in (False, True):
        A = sp.diags(scale) @ LimitRows(dyn, right_end)
        for index, kind in enumerate(KINDS):
            rows = np.flatnonzero(row_kind == index)
            A_kind = A[rows].tocsc()
            if kind in variables:
                # -L <= T* <= L, scaled:  s T* - s L <= 0  and  s T* + s L >= 0.
                s_col = sp.csc_matrix(scale[rows][:, None])
                for sign, lo, hi in ((-1.0, -np.inf, 0.0), (1.0, 0.0, np.inf)):
                    prog.AddLinearConstraint(
                        sp.hstack([A_kind, sign * s_col]).tocsc(),
                        np.full(rows.size, lo), np.full(rows.size, hi),
                        np.concatenate([z, [variables[kind]]]),
                    )
            else:
                prog.AddLinearConstraint(
                    A_kind, dyn.lower.ravel()[rows] * scale[rows],
                    dyn.upper.ravel()[rows] * scale[rows], z,
                )
    prog.AddLinearConstraint(np.ones((1, N - 1)), [-np.inf], [task.required_time_s], t)


def _solve_sizing(tasks: Sequence[SizingTask], weights: dict, fixed: dict,
                  solver: str = DEFAULT_SOLVER) -> dict:
    """Minimises sum(weights[k] * L_k) over the limits in weights, the others
    fixed; returns {kind: value}.  Raises InfeasibleError if no limits do it."""
    prog = MathematicalProgram()
    variables = {}
    for kind in weights:
        variables[kind] = prog.NewContinuousVariables(1, kind)[0]
        prog.AddBoundingBoxConstraint(0.0, np.inf, variables[kind])
    for task in tasks:
        _add_task(prog, task, variables, fixed)
    # The cost divided by its value at the tasks' own limits: O(1) for the solver.
    ref = sum(weights[k] * max(ReferenceLimit(t.problem, k) for t in tasks)
              for k in weights)
    prog.AddLinearCost(
        np.array([weights[k] / ref for k in weights]), 0.0,
        np.array([variables[k] for k in weights]),
    )
    chosen = MakeSolver(solver)
    result = chosen.Solve(prog)
    CheckSolved(result, chosen, "no limits let " + ", ".join(
        repr(t.name) for t in tasks) + " finish in time")
    return {k: float(result.GetSolution(v)) for k, v in variables.items()}


def _meets(task: SizingTask, limits: dict) -> bool:
    return MinimumTime(task.problem, **limits) <= task.required_time_s


def _polish_up(task: SizingTask, kind: str, value: float, fixed: dict) -> float:
    """The solver's value raised, if needed, by the least relative step
    (1e-9, doubling to 1e-3) with which the switching-point planner meets the
    required time: the cone program's tolerance (~1e-8) can leave it a hair
    short.  Near the floor time the minimum time is so flat in the limit that
    1e-7 of time is a large step in the limit; there the bisection on the
    switching-point planner decides."""
    step = 1e-9
    candidate = value
    while not _meets(task, {**fixed, kind: candidate}):
        if step > 1e-3:
            _logger.info("sizing %r: the cone program's %s = %.6g misses the time on "
                         "the switching-point planner; bisecting", task.name, kind, value)
            return _bisect_task(task, kind, fixed)
        candidate = value * (1 + step)
        step *= 2
    return candidate


# --------------------------------------------------------------------------
# Bisection on the switching-point planner


def _bisect_task(task: SizingTask, kind: str, fixed: dict,
                 rtol: float = BISECTION_RTOL) -> float:
    """The smallest `kind` limit with which the task meets its time, by
    bisection on the (monotone) minimum time."""
    ref = ReferenceLimit(task.problem, kind)
    hi = ref
    while not _meets(task, {**fixed, kind: hi}):
        hi *= 2.0
        if hi > _MAX_GROWTH * ref:
            raise InfeasibleError(
                f"task {task.name!r}: no {kind} up to {hi:.6g} lets it finish in "
                f"{task.required_time_s:.6g} s"
            )
    lo = hi / 2.0
    while _meets(task, {**fixed, kind: lo}):
        hi, lo = lo, lo / 2.0
        if lo < ref / _MAX_GROWTH:
            return hi
    while hi - lo > rtol * hi:
        mid = math.sqrt(lo * hi)
        if _meets(task, {**fixed, kind: mid}):
            hi = mid
        else:
            lo = mid
    return hi


# --------------------------------------------------------------------------
# Running jobs through an executor


def MakeProcessPool(max_workers: int) -> concurrent.futures.ProcessPoolExecutor:
    """The default executor of the sweeps: a pool of max_workers processes."""
    # "spawn": the workers start clean instead of forking a process that holds
    # Drake's and the solvers' threads.
    return concurrent.futures.ProcessPoolExecutor(
        max_workers=max_workers, mp_context=multiprocessing.get_context("spawn")
    )


def _default_executor(num_jobs: int) -> concurrent.futures.Executor:
    return MakeProcessPool(max(1, min(os.cpu_count() or 1, num_jobs)))


def RunJobs(function, jobs: Sequence[tuple], executor=None,
            progress: Optional[Progress] = None, what: str = "jobs") -> list:
    """[function(*job) for job in jobs], through executor (None: a process pool).

    Results come back in job order whatever order they finish in.  progress,
    if given, is called as progress(done, total) after each job.  Any
    `concurrent.futures.Executor` works, including a Dask client's
    `get_executor()`.
    """
    jobs = list(jobs)
    own = executor is None
    if own:
        executor = _default_executor(len(jobs))
    try:
        futures = {executor.submit(function, *job): i for i, job in enumerate(jobs)}
        results = [None] * len(jobs)
        for done, future in enumerate(concurrent.futures.as_completed(futures), 1):
            results[futures[future]] = future.result()
            if progress is not None:
                progress(done, len(jobs))
            _logger.info("%s: %d of %d done", what, done, len(jobs))
    finally:
        if own:
            executor.shutdown(wait=True, cancel_futures=True)
    return results


# --------------------------------------------------------------------------
# Results


@dataclasses.dataclass
class LimitSizing:
    """The smallest limit of one kind with which every task meets its time.

    kind: "jet_force_N" or "motor_torque_Nm"; value: that limit [N or N m];
    per_task: each task's own smallest limit; method: "convex" or "bisection";
    fixed: the other limit (None: each task's own); task_times_s: each task's
    minimum time at value [s], by the switching-point planner; floor_s: each
    task's fastest time with this kind unlimited [s].
    """

    kind: str
    value: float
    per_task: list[float]
    method: str
    task_names: list[str]
    required_times_s: list[float]
    task_times_s: list[float]
    floor_s: list[float]
    fixed: Optional[float] = None

    def Summary(self) -> dict:
        return dataclasses.asdict(self)


def _choose_method(tasks, method: str) -> str:
    if method not in SIZING_METHODS:
        raise ConfigError(
            f"unknown sizing method {method!r}; choose one of {', '.join(SIZING_METHODS)}"
        )
    velocity = any(t.problem.dynamics.velocity_dependent for t in tasks)
    if method == "convex" and velocity:
        raise ConfigError(
            "convex sizing takes position-dependent limits only; these tasks' motor "
            "torque-speed lines depend on S' (use method 'bisection')"
        )
    if method == "auto":
        return "bisection" if velocity else "convex"
    return method


def _size_task(task: SizingTask, kind: str, fixed: dict, method: str,
               solver: str = DEFAULT_SOLVER) -> float:
    """One task's (smallest `kind` limit, floor time) (a picklable job)."""
    floor = _floor_check(task, kind, fixed)
    if method == "convex":
        value = _solve_sizing([task], {kind: 1.0}, fixed, solver)[kind]
        return _polish_up(task, kind, value, fixed), floor
    return _bisect_task(task, kind, fixed), floor


def SizeLimit(
    tasks: Sequence[SizingTask],
    kind: str,
    other: Optional[float] = None,
    method: str = "auto",
    executor=None,
    progress: Optional[Progress] = None,
) -> LimitSizing:
    """The smallest limit of `kind` ("jet_force_N" or "motor_torque_Nm") with
    which every task takes at most its required time.

    other: the other kind's limit [N or N m] (None: each task's own, as in its
    task file or the model).  method: "convex" (one SOCP per task), "bisection"
    (on the switching-point planner) or "auto" (convex where it applies).
    executor: where the per-task jobs run; None runs them here, in turn
    (the sweeps, `CalcFrontier` and `CalcDesignChart`, default to a pool).
    Raises InfeasibleError when a required time is not above what that path
    allows with this kind unlimited.
    """
    if kind not in KINDS:
        raise ConfigError(f"unknown limit {kind!r}; choose one of {', '.join(KINDS)}")
    tasks = _task_list(tasks)
    _check_fixed(_other(kind), other)
    chosen = _choose_method(tasks, method)
    fixed = {_other(kind): other}
    jobs = [(task, kind, fixed, chosen) for task in tasks]
    if executor is None:
        results = []
        for done, job in enumerate(jobs, 1):
            results.append(_size_task(*job))
            if progress is not None:
                progress(done, len(jobs))
    else:
        results = RunJobs(_size_task, jobs, executor, progress, what=f"sizing {kind}")
    per_task = [value for value, _ in results]
    floors = [floor for _, floor in results]
    value = max(per_task)
    times = [MinimumTime(t.problem, **{**fixed, kind: value}) for t in tasks]
    return LimitSizing(
        kind=kind, value=value, per_task=per_task, method=chosen,
        task_names=[t.name for t in tasks],
        required_times_s=[t.required_time_s for t in tasks],
        task_times_s=times, floor_s=floors, fixed=other,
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
    fixed = {MOTOR: motor}
    return max(_size_task(t, JET, fixed, method)[0] for t in tasks)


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
    beyond which more motor no longer saves jet force.
    """
    tasks = list(tasks)
    chosen = _choose_method(tasks, method)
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

    def Summary(self) -> dict:
        return dataclasses.asdict(self)


def _counts(tasks) -> tuple[int, int]:
    dyn = tasks[0].problem.dynamics
    return dyn.num_jets, dyn.m.shape[1] - dyn.num_jets


def ActuatorMass(tasks, mass_model: MassModelConfig, jet_force_N, motor_torque_Nm):
    """The mass model's actuator mass [kg] of a design (arrays broadcast)."""
    nj, na = _counts(list(tasks))
    return (nj * mass_model.jet_kg_per_N * np.asarray(jet_force_N)
            + na * mass_model.motor_kg_per_Nm * np.asarray(motor_torque_Nm))


def LightestDesign(
    tasks: Sequence[SizingTask],
    mass_model: Optional[MassModelConfig] = None,
    method: str = "auto",
    executor=None,
    progress: Optional[Progress] = None,
) -> Design:
    """The lightest (F, tau) with which every task meets its time.

    Convex: one SOCP over all tasks, minimising the actuator mass with both
    limits as decision variables.  Bisection: the lightest point of the
    frontier (24 points), then the jet limit polished at that motor limit.
    mass_model: None loads the documented defaults (`models/sizing_mass_model.yaml`).
    """
    tasks = _task_list(tasks)
    mass_model = load_mass_model() if mass_model is None else mass_model
    check_mass_model(mass_model)
    chosen = _choose_method(tasks, method)
    nj, na = _counts(tasks)
    if chosen == "convex":
        weights = {JET: nj * mass_model.jet_kg_per_N,
                   MOTOR: na * mass_model.motor_kg_per_Nm}
        values = _solve_sizing(tasks, weights, {})
        # The motor limit as the cone program gives it, plus a margin well
        # above its tolerance (~1e-8), so that the jet polish below never sits
        # on the motor floor's asymptote.
        motor = values[MOTOR] * (1 + 1e-7)
        jet = max(_polish_up(t, JET, values[JET], {MOTOR: motor}) for t in tasks)
    else:
        frontier = CalcFrontier(tasks, 24, method=chosen, executor=executor,
                                progress=progress)
        masses = ActuatorMass(tasks, mass_model, frontier.jet_force_N,
                              frontier.motor_torque_Nm)
        best = int(np.argmin(masses))
        motor = float(frontier.motor_torque_Nm[best])
        jet = float(frontier.jet_force_N[best])
    times = [MinimumTime(t.problem, jet, motor) for t in tasks]
    return Design(jet, motor, float(ActuatorMass(tasks, mass_model, jet, motor)),
                  mass_model, chosen, times)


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
    """A (jet limits (P,) [N], motor limits (Q,) [N m]) grid around a frontier:
    from 0.8 times each floor to 1.25 times the frontier's largest jet limit
    and 1.3 times its largest motor limit."""
    jets = np.linspace(0.8 * frontier.jet_floor_N, 1.25 * frontier.jet_force_N.max(),
                       num_points)
    motors = np.linspace(0.8 * frontier.motor_floor_Nm,
                         1.3 * frontier.motor_torque_Nm.max(), num_points)
    return jets, motors


def _chart_row(task: SizingTask, jet: float, motors: Sequence[float]) -> list[float]:
    return [MinimumTime(task.problem, jet, m) for m in motors]


def CalcDesignChart(
    tasks: Sequence[SizingTask],
    jet_force_N: np.ndarray,
    motor_torque_Nm: np.ndarray,
    executor=None,
    progress: Optional[Progress] = None,
) -> DesignChart:
    """Each task's minimum time at every (jet limit, motor limit) of the grid,
    by the switching-point planner: one job per task and jet limit."""
    tasks = _task_list(tasks)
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
    given) and the lightest pair for the tasks' required times."""
    tasks = list(tasks)
    jet = SizeLimit(tasks, JET, method=method, executor=executor, progress=progress)
    motor = SizeLimit(tasks, MOTOR, method=method, executor=executor, progress=progress)
    design = LightestDesign(tasks, mass_model, method, executor, progress)
    return SizingReport(jet, motor, design)
