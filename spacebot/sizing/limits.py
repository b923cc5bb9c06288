"""Sizing tasks and their limits: which limits a task keeps or drops, its
minimum time with them, and the floor times (one kind unlimited).

A sizing study sizes one system: every jet at one force limit F [N], every
motor at one torque limit tau [N m].  ``JET`` and ``MOTOR`` name the two kinds
of limit; a limit given as None keeps each task's own, math.inf removes it.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Optional, Sequence

import numpy as np

from spacebot.config.studies import MassModelConfig
from spacebot.core.errors import ConfigError, InfeasibleError
from spacebot.core.limits import JET as JET_GROUP
from spacebot.core.limits import MOTOR as MOTOR_GROUP
from spacebot.core.limits import JetRows
from spacebot.planning.bdg import PlanBdg
from spacebot.planning.clearance import CheckPathClearance
from spacebot.planning.problem import PathProblem

JET = "jet_force_N"
MOTOR = "motor_torque_Nm"
KINDS = (JET, MOTOR)
SIZING_METHODS = ("auto", "convex", "bisection")

# The root search on the switching-point planner stops when the smallest
# limit is known to this relative accuracy (every sizing result is exact to it).
ROOT_RTOL = 1e-12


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
    """Pairs each of problems with its required time: required_time_s [s], one
    for all or one each.

    Raises ConfigError for an empty task set, a count mismatch, or a required
    time that is not a positive finite number, and CollisionError for a
    path closer than its task's clearance_m (`CheckPathClearance`).
    """
    problems = TaskList(problems)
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
        CheckPathClearance(problem)  # a path through the spacecraft is not sized
        nj = problem.dynamics.jets.num_jets
        na = int(GroupMask(problem.dynamics, MOTOR).sum())
        if nj == 0 or na == 0:
            raise ConfigError(f"task {problem.name!r}: sizing needs both jets and motors")
        if tasks and (nj, na) != CountActuators(tasks):
            raise ConfigError(
                f"task {problem.name!r} has {nj} jets and {na} motors, task "
                f"{tasks[0].name!r} {CountActuators(tasks)[0]} and "
                f"{CountActuators(tasks)[1]}: a sizing study sizes one system"
            )
        tasks.append(SizingTask(_portable(problem), float(T)))
    return tasks


def TaskList(tasks: Sequence) -> list:
    """The tasks as a list; raises ConfigError when there are none."""
    tasks = list(tasks)
    if not tasks:
        raise ConfigError("sizing needs at least one task; the task set is empty")
    for task in tasks:
        problem = getattr(task, "problem", task)
        if problem.rate_limits:
            raise ConfigError(
                f"{problem.name}: sizing plans on the switching points, which cannot "
                f"hold the task's third-order limits ({problem.rate_limits.Describe()}); "
                "size without them")
    return tasks


def _portable(problem: PathProblem) -> PathProblem:
    """The problem without its robot and path (Drake objects do not pickle);
    planning needs only the dynamics and the end speeds."""
    return dataclasses.replace(problem, robot=None, path=None)


def GroupMask(dyn, kind: str) -> np.ndarray:
    """(K,) True for the rows of a kind (JET or MOTOR)."""
    group = JET_GROUP if kind == JET else MOTOR_GROUP
    return np.array([g == group for g in dyn.row_groups], dtype=bool)


def UnitBounds(dyn, kind: str) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) (K_kind,) of the rows of a kind with that kind's limit
    at 1: for the jets every working jet at 1 N (one-way [0, 1], two-way
    [-1, 1]), whose facet rows scale with the limit; for the motors -1, 1.
    A row of the kind at limit L spans L (lower, upper)."""
    if kind == JET:
        # With a control margin a limit L plans with (1 - margin) L.
        rows = JetRows(dyn.jets.WithForceLimit(dyn.kept_fraction), 1,
                       dyn.forces_m.shape[1] - 6, dyn.jet_facets)
        return rows.lower[0], rows.upper[0]
    n = int(GroupMask(dyn, kind).sum())
    return -np.ones(n) * dyn.kept_fraction, np.ones(n) * dyn.kept_fraction


def OtherKind(kind: str) -> str:
    """MOTOR for kind JET, JET for kind MOTOR."""
    return MOTOR if kind == JET else JET


def _dropped(problem: PathProblem, kind: str) -> PathProblem:
    """The problem with the `kind` limits removed (unlimited)."""
    group = JET_GROUP if kind == JET else MOTOR_GROUP
    return dataclasses.replace(problem, dynamics=problem.dynamics.WithoutGroup(group))


def ReplaceLimits(
    problem: PathProblem, jet: Optional[float], motor: Optional[float]
) -> PathProblem:
    """The problem with the limits set to jet [N] and motor [N m] (every jet,
    every motor): None keeps one, math.inf drops it."""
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
    """The minimum time [s] of the problem with the limits replaced: every jet
    at jet_force_N [N], every motor at motor_torque_Nm [N m].

    None keeps the problem's limit, math.inf removes it.  Returns math.inf when
    the path cannot be traversed (a limit too small to hold the arm up on it).
    """
    try:
        # On the grid, as the cone program sizes (and without the robot a
        # pickled job does not carry).
        return PlanBdg(ReplaceLimits(problem, jet_force_N, motor_torque_Nm),
                       hold_inside_intervals=False).duration
    except InfeasibleError:
        return math.inf


def ReferenceLimit(problem: PathProblem, kind: str) -> float:
    """The problem's own (largest) limit of a kind [N or N m]."""
    dyn = problem.dynamics
    if kind == JET:
        return float(np.max(np.maximum(np.abs(dyn.jets.lower), dyn.jets.upper))
                     * dyn.actuator_scale)
    cols = GroupMask(dyn, kind)
    return float(np.max(np.maximum(np.abs(dyn.lower[:, cols]), dyn.upper[:, cols]))
                 * dyn.actuator_scale)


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
    if fixed.get(OtherKind(kind)) == math.inf:
        return 0.0
    return MinimumTime(task.problem, **{**fixed, kind: math.inf})


def CheckAboveFloor(task: SizingTask, kind: str, fixed: dict) -> float:
    """FloorTime(task, kind, fixed) [s], raising InfeasibleError when the
    task's required time is not above it."""
    floor = FloorTime(task, kind, fixed)
    if task.required_time_s <= floor * (1 + 1e-9):
        raise InfeasibleError(
            f"task {task.name!r}: the required time {task.required_time_s:.6g} s is "
            f"not above {floor:.6g} s, the fastest this path allows with "
            f"{_describe(task, OtherKind(kind), fixed)} and no {kind} limit at all: no "
            f"finite {kind} does it"
        )
    return floor


def CheckFixedLimit(kind: str, value) -> None:
    """Raises ConfigError unless value, the fixed limit of kind [N or N m], is
    None, math.inf or a positive finite number."""
    if value is None or value == math.inf:
        return
    if not (isinstance(value, (int, float, np.floating)) and math.isfinite(value)
            and value > 0):
        raise ConfigError(
            f"the fixed {kind} must be a positive number (or math.inf for none), "
            f"got {value!r}"
        )


def ChooseMethod(tasks: Sequence[SizingTask], method: str, auto: str = "bisection"
                 ) -> str:
    """The sizing method for the tasks: method ("auto", "convex" or
    "bisection") with "auto" resolved to `auto` ("bisection" unless said;
    "convex" falls back to "bisection" where a limit depends on S').

    One limit of one kind ("auto" for `SizeLimit` and the frontier) is
    fastest as a root search on the switching-point planner: measured on the
    two shipped tasks, 0.29 s against 1.4 s for a cone program per task, with
    the same smallest limit to 1e-12.  The lightest design over both kinds
    (`LightestDesign`) asks with auto="convex", then searches the ratio of
    the limits on the switching points instead where the time scales as
    1 / sqrt(limits) (`spacebot.sizing.rays`).  Raises
    ConfigError for an unknown method or convex on S'-dependent limits.
    """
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
        return "bisection" if velocity else auto
    return method


def CountActuators(tasks: Sequence[SizingTask]) -> tuple[int, int]:
    """(number of jets, number of motors) of the tasks' system."""
    dyn = tasks[0].problem.dynamics
    return dyn.jets.num_jets, int(GroupMask(dyn, MOTOR).sum())


def ActuatorMass(tasks, mass_model: MassModelConfig, jet_force_N, motor_torque_Nm):
    """mass_model's actuator mass [kg] of the tasks' system with every jet
    at jet_force_N [N] and every motor at motor_torque_Nm [N m] (arrays
    broadcast)."""
    nj, na = CountActuators(list(tasks))
    return (nj * mass_model.jet_kg_per_N * np.asarray(jet_force_N)
            + na * mass_model.motor_kg_per_Nm * np.asarray(motor_torque_Nm))

