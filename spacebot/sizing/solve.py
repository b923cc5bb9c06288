"""The smallest limit of one kind: a cone program, or a root search.

Where the limits depend on position only the feasible set of (F, tau) for a
required time is convex: the limits enter the time-optimal program
(`spacebot.planning.convex`) linearly, so F, tau become decision variables of
the same second-order cone program and the smallest F is one SOCP per task
(method "convex"), then polished onto the switching-point planner: the root
of its minimum time against the limit, bracketed next to the cone program's
value.  With torque-speed lines (limits that depend on S') the program is not
convex, and sizing is a root search on the switching-point planner alone
("bisection"): the minimum time never increases when a limit grows.  Both
give the smallest limit to `ROOT_RTOL` (1e-12) relative.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from typing import Optional, Sequence

import numpy as np
import scipy.sparse as sp
from pydrake.solvers import MathematicalProgram
from scipy.optimize import brentq

from spacebot.core.errors import ConfigError, InfeasibleError
from spacebot.core.jobs import Progress, RunJobs
from spacebot.planning.convex_cone import (
    DEFAULT_SOLVER,
    AddTraversal,
    CheckSolved,
    LimitRows,
    MakeSolver,
    row_scale,
)
from spacebot.sizing.limits import (
    JET,
    KINDS,
    MOTOR,
    ROOT_RTOL,
    CheckAboveFloor,
    CheckFixedLimit,
    ChooseMethod,
    GroupMask,
    MinimumTime,
    OtherKind,
    ReferenceLimit,
    ReplaceLimits,
    SizingTask,
    TaskList,
    UnitBounds,
)

_logger = logging.getLogger(__name__)

# A limit this many times the task's own is taken as "no finite limit does it".
_MAX_GROWTH = 1e6


def _add_task(prog, task: SizingTask, variables: dict, fixed: dict):
    """Adds one task's traversal with |T*_i| <= its kind's limit, which is a
    decision variable (variables[kind]) or fixed (fixed[kind], None: the
    problem's own), and sum(t) <= the required time."""
    problem = ReplaceLimits(task.problem, fixed.get(JET), fixed.get(MOTOR))
    dyn = problem.dynamics
    z, t = AddTraversal(prog, dyn, problem.start_speed, problem.end_speed,
                        name=f"_{task.name}")
    N, K = dyn.m.shape
    scale = row_scale(dyn)
    masks = {kind: np.tile(GroupMask(dyn, kind), N) for kind in KINDS}
    for right_end in (False, True):
        A = sp.diags(scale) @ LimitRows(dyn, right_end)
        for kind in KINDS:
            rows = np.flatnonzero(masks[kind])
            A_kind = A[rows].tocsc()
            if kind in variables:
                # L lo_unit <= T* <= L hi_unit (`UnitBounds`), scaled:
                # s T* - s hi_unit L <= 0  and  s T* - s lo_unit L >= 0.
                lo_unit, hi_unit = (np.tile(u, N) for u in UnitBounds(dyn, kind))
                for unit, lo, hi in ((hi_unit, -np.inf, 0.0), (lo_unit, 0.0, np.inf)):
                    column = sp.csc_matrix(-(scale[rows] * unit)[:, None])
                    prog.AddLinearConstraint(
                        sp.hstack([A_kind, column]).tocsc(),
                        np.full(rows.size, lo), np.full(rows.size, hi),
                        np.concatenate([z, [variables[kind]]]),
                    )
            else:
                prog.AddLinearConstraint(
                    A_kind, dyn.lower.ravel()[rows] * scale[rows],
                    dyn.upper.ravel()[rows] * scale[rows], z,
                )
    prog.AddLinearConstraint(np.ones((1, N - 1)), [-np.inf], [task.required_time_s], t)


def SolveSizing(tasks: Sequence[SizingTask], weights: dict, fixed: dict,
                solver: str = DEFAULT_SOLVER) -> dict:
    """Minimises sum(weights[k] * L_k) over the limits in weights, the others
    fixed; returns {kind: value}.  Raises InfeasibleError if no limits do it.

    tasks: every task must meet its required time.  weights: {kind: cost per
    N or N m}, the limits that are decision variables.  fixed: {kind: limit}
    of the others (None: each task's own).  solver: the Drake solver's name.
    """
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


class _TimeOf:
    """The task's minimum time [s] as a function of one kind's limit (the
    others as fixed), remembered: a root search asks for few values twice."""

    def __init__(self, task: SizingTask, kind: str, fixed: dict):
        self.task, self.kind, self.fixed = task, kind, fixed
        self.values: dict[float, float] = {}

    def __call__(self, limit: float) -> float:
        if limit not in self.values:
            self.values[limit] = MinimumTime(self.task.problem,
                                             **{**self.fixed, self.kind: limit})
        return self.values[limit]

    def Meets(self, limit: float) -> bool:
        return self(limit) <= self.task.required_time_s


def _smallest_in(time: _TimeOf, lo: float, hi: float, rtol: float) -> float:
    """The smallest limit in (lo, hi] with which the task meets its time, to
    rtol relative, given that lo misses it and hi meets it.

    The minimum time falls monotonically and continuously as the limit grows
    (it is infinite where the limit cannot hold the arm up on the path), so
    the crossing is bracketed: bisection (geometric) until the time at lo is
    finite, then Brent's method (scipy's brentq) on (required / time)^2 - 1, and the
    answer is moved to the side that meets the time.  Written here because
    the answer must meet the time, not only lie near the root.
    """
    required = time.task.required_time_s
    while hi - lo > rtol * hi and not math.isfinite(time(lo)):
        mid = math.sqrt(lo * hi)
        lo, hi = (lo, mid) if time.Meets(mid) else (mid, hi)
    if hi - lo <= rtol * hi or time(hi) == required:
        return hi
    # On (required / time)^2 - 1, not time - required: where one kind binds
    # the time is c / sqrt(limit) (S'' scales with the limit), so this is
    # linear in the limit and Brent's secant steps land on the root at once
    # (measured: `size` on the two shipped tasks plans 78 -> 65 times).
    root = brentq(lambda limit: (required / time(limit)) ** 2 - 1.0, lo, hi,
                  xtol=1e-300, rtol=rtol / 4)
    # Brent's last bracket is among the planner's answers remembered: a limit
    # that meets the time within rtol above one that misses it is the answer,
    # without planning again (65 -> 63).
    meets = [v for v, t in time.values.items() if t <= required]
    misses = [v for v, t in time.values.items() if t > required]
    if meets and misses:
        below = max(misses)
        above = min((v for v in meets if v > below), default=math.inf)
        if above - below <= rtol * above:
            return above
    for candidate in (root, root * (1 + rtol / 4), root * (1 + rtol / 2)):
        if candidate < hi and time.Meets(candidate):
            return candidate
    return hi


def PolishUp(task: SizingTask, kind: str, value: float, fixed: dict,
             rtol: float = ROOT_RTOL, time: Optional[_TimeOf] = None) -> float:
    """The smallest `kind` limit (others as fixed) with which the
    switching-point planner meets the task's time, found near the cone
    program's value.

    The cone program's own tolerance leaves its value off the switching
    points' answer (either way; measured up to 5e-5 relative where the other
    kind binds too), so the bracket is centred on the one-kind estimate
    value (T(value) / T_required)^2 (the time is c / sqrt(limit) where this
    kind alone binds), twice as wide as the estimate's correction (at least
    1e-6), widened 4x until it holds the crossing, then `_smallest_in` to
    rtol (with `PolishedMax`: `size` on the two shipped tasks plans 63 -> 46
    times).  Near the floor time, where the time is flat in the limit, the
    bracket grows until it holds the crossing.  time: the task's remembered
    minimum times of this kind with fixed (a `_TimeOf`; default a new one)."""
    if not (math.isfinite(value) and value > 0):
        return BisectTask(task, kind, fixed, rtol)
    time = _TimeOf(task, kind, fixed) if time is None else time
    t_value = time(value)
    estimate = value * (t_value / task.required_time_s) ** 2 if math.isfinite(
        t_value) else value
    width = max(1e-6, 2.0 * abs(estimate / value - 1.0))
    if width > 0.5:  # far from the cone program's value: search afresh
        return BisectTask(task, kind, fixed, rtol)
    floor = ReferenceLimit(task.problem, kind) / _MAX_GROWTH
    hi, step = estimate * (1 + width), width
    while not time.Meets(hi):
        if step > 1:
            return BisectTask(task, kind, fixed, rtol)
        step *= 4
        hi = estimate * (1 + step)
    lo, step = min(estimate * (1 - width), hi * (1 - 1e-6)), width
    while time.Meets(lo):
        if lo < floor:
            return lo
        step = min(step * 4, 0.5)
        hi, lo = lo, lo * (1 - step)
    return _smallest_in(time, lo, hi, rtol)


def PolishedMax(tasks: Sequence[SizingTask], kind: str, value: float,
                fixed: dict) -> float:
    """max over tasks of `PolishUp`(task, kind, value, fixed), polishing
    only the tasks that miss their time at the largest polished so far: the
    task slowest at value first, then each other task is checked once at
    that limit (a task meeting its time there has its own smallest limit at
    or below it).  Each task's planned times are remembered across the
    check and its polish.  On the two shipped tasks: 6 planner calls for the
    line task's polish become 1."""
    times = [_TimeOf(task, kind, fixed) for task in tasks]
    slowest = [t(value) / t.task.required_time_s for t in times]
    order = np.argsort(slowest)[::-1]
    best = PolishUp(tasks[order[0]], kind, value, fixed, time=times[order[0]])
    for i in order[1:]:
        if not times[i].Meets(best):
            best = max(best, PolishUp(tasks[i], kind, value, fixed, time=times[i]))
    return best


# --------------------------------------------------------------------------
# Root search on the switching-point planner alone


def BisectTask(task: SizingTask, kind: str, fixed: dict,
               rtol: float = ROOT_RTOL) -> float:
    """The smallest `kind` limit with which the task meets its time, the
    others as fixed, on the (monotone) minimum time alone: a bracket around
    a first guess, grown by factors of 2 until it holds the crossing, then
    `_smallest_in` to rtol relative.

    The guess: where this kind alone binds, the time scales as
    1 / sqrt(limit) (S'' scales with the limit), so
    L = L_ref (T(L_ref) / T_required)^2; the bracket starts 5 % either side of
    it (measured: 8 evaluations of the planner a search, instead of 13 from
    the task's own limit by halving).
    """
    time = _TimeOf(task, kind, fixed)
    ref = ReferenceLimit(task.problem, kind)
    t_ref = time(ref)
    guess = ref * (t_ref / task.required_time_s) ** 2 if math.isfinite(t_ref) else ref
    hi, step = guess * 1.05, 2.0
    while not time.Meets(hi):
        hi *= step
        if hi > _MAX_GROWTH * ref:
            raise InfeasibleError(
                f"task {task.name!r}: no {kind} up to {hi:.6g} lets it finish in "
                f"{task.required_time_s:.6g} s"
            )
    lo = min(guess / 1.05, hi / 1.05)
    while time.Meets(lo):
        hi, lo = lo, lo / step
        if lo < ref / _MAX_GROWTH:
            return hi
    return _smallest_in(time, lo, hi, rtol)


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



def SizeTask(task: SizingTask, kind: str, fixed: dict, method: str,
             solver: str = DEFAULT_SOLVER) -> tuple[float, float]:
    """One task's (smallest `kind` limit [N or N m], floor time [s]), the
    others as fixed, by method "convex" (with solver) or "bisection": a
    picklable job."""
    floor = CheckAboveFloor(task, kind, fixed)
    if method == "convex":
        value = SolveSizing([task], {kind: 1.0}, fixed, solver)[kind]
        return PolishUp(task, kind, value, fixed), floor
    return BisectTask(task, kind, fixed), floor


def SizeLimit(
    tasks: Sequence[SizingTask],
    kind: str,
    other: Optional[float] = None,
    method: str = "auto",
    executor=None,
    progress: Optional[Progress] = None,
) -> LimitSizing:
    """The smallest limit of `kind` ("jet_force_N" or "motor_torque_Nm") with
    which every one of tasks takes at most its required time.

    other: the other kind's limit [N or N m] (None: each task's own, as in its
    task file or the model).  method: "convex" (one SOCP per task), "bisection"
    (on the switching-point planner) or "auto" (convex where it applies).
    executor: where the per-task jobs run (None: here, in turn; see
    `spacebot.core.jobs`).  progress: progress(done, total) after each task.
    Raises InfeasibleError when a required time is not above what that path
    allows with this kind unlimited.
    """
    if kind not in KINDS:
        raise ConfigError(f"unknown limit {kind!r}; choose one of {', '.join(KINDS)}")
    tasks = TaskList(tasks)
    CheckFixedLimit(OtherKind(kind), other)
    chosen = ChooseMethod(tasks, method)
    fixed = {OtherKind(kind): other}
    jobs = [(task, kind, fixed, chosen) for task in tasks]
    results = RunJobs(SizeTask, jobs, executor, progress, what=f"sizing {kind}")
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
