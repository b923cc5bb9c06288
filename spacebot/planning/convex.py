"""Convex time-optimal planning with Drake's MathematicalProgram.

Two programs solve the shared grid's discrete model (`spacebot.planning.plan`):

The cone program ("socp").  Variables x_k = S'^2 (N), a_k = S'' (N-1),
c_k <= sqrt(x_k) (N) and t_k (N-1), with

    minimise   sum_k t_k
    subject to x_{k+1} - x_k = 2 ds_k a_k                        (kinematics)
               lo <= m_k a_k + b_k x_k <= hi               (interval k, left end)
               lo <= m_{k+1} a_k + b_{k+1} x_{k+1} <= hi   (interval k, right end)
               c_k^2 <= x_k                                   (rotated cones)
               t_k (c_k + c_{k+1}) >= 2 ds_k                  (rotated cones)
               x_0, x_{N-1} given

t_k >= 2 ds_k / (sqrt x_k + sqrt x_{k+1}) is the interval's time at constant
S'', so the optimum equals the switching-point profile on the same grid.

The linear program ("lp").  With a_k = (x_{k+1} - x_k) / (2 ds_k) substituted,
every side of every row is a half-plane alpha x_k + beta x_{k+1} <= c in the
speeds of one interval.  Where no kept side has alpha > 0 and beta > 0 (both
speeds free) the feasible profiles are closed under the pointwise maximum, so
the greatest feasible profile exists, is faster than every other (the time
decreases in every x_k) and is the one solution of

    maximise sum_k x_k   subject to the same sides and bounds.

Before it is built, every interval's feasible polygon in (a_k, x_k) is
computed by clipping and the sides slack on all of it are dropped
(`spacebot.planning.interval_sides`): removing constraints that are strictly slack on a
convex set leaves the set unchanged, so the program's feasible profiles, and
its answer, are the same (about 5 of 36 sides an interval remain).  Where
some kept side is of the bad sign, the answer is still the optimum when those
sides are slack at it (it is then the greatest profile of the program without
them); otherwise an LP on the time's gradient there bounds how far it can
be from the optimum, or gives a faster profile to try next (`_certify`, up to
CERTIFICATE_ROUNDS).  An answer that none proves optimal is replaced by the
cone program on the kept sides (program "auto") or flagged possibly
suboptimal ("lp").  `ConvexDiagnostics` says which program gave the
plan and why it is optimal.

The linear constraints are assembled as one sparse matrix; only
position-dependent limits fit either program.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from typing import Optional

import numpy as np
import scipy.sparse as sp
from pydrake.solvers import (
    ClarabelSolver,
    CsdpSolver,
    GurobiSolver,
    IpoptSolver,
    MathematicalProgram,
    MosekSolver,
    ScsSolver,
    SnoptSolver,
    SolutionResult,
    SolverOptions,
)

from spacebot.dynamics.path_dynamics import IntervalConstraints
from spacebot.core.errors import ConfigError, InfeasibleError, PlannerError
from spacebot.planning.active_rows import PlanOnCompactRows, SolveOnActiveRows
from spacebot.planning.interval_sides import IntervalSides, PruneSides
from spacebot.planning.intervals import HoldInsideIntervals
from spacebot.planning.limit_curve import CalcLimitCurve, CheckAdmissible
from spacebot.planning.plan import Plan, PlanDiagnostics
from spacebot.planning.problem import PathProblem

_logger = logging.getLogger(__name__)

_SOLVERS = {
    cls.id().name(): cls
    for cls in (ClarabelSolver, ScsSolver, MosekSolver, GurobiSolver, CsdpSolver,
                IpoptSolver, SnoptSolver)
}
DEFAULT_SOLVER = ClarabelSolver.id().name()


CONVEX_MIN_SPACING = 1e-5
"""The finest grid spacing [m or rad] the cone programs (planning, sizing) take.

Below it the interior-point solver's absolute tolerances are no longer small
against the intervals' times: on a 1 mm line the convex time is 0.14 % long at
a spacing of 1e-6 and 13 % long at 1e-7 (the switching-point time is exact
there), so the program is refused rather than return a wrong time.
"""


def MakeSolver(name: str):
    """A Drake solver by its name ("Clarabel", "SCS", "Mosek", ...)."""
    cls = _SOLVERS.get(name)
    if cls is None:
        lowered = {k.lower(): k for k in _SOLVERS}
        cls = _SOLVERS.get(lowered.get(str(name).lower(), ""))
    if cls is None:
        raise ConfigError(
            f"unknown solver {name!r}; known: {', '.join(sorted(_SOLVERS))}"
        )
    solver = cls()
    if not solver.available() or not solver.enabled():
        raise ConfigError(f"solver {name!r} is not available in this Drake build")
    return solver


def LimitRows(dyn, right_end: bool) -> sp.csc_matrix:
    """The sparse rows (N K, 2N - 1) of T*_i = m_k a + b_k x_k over z = [x; a].

    Row k K + i is limit i at grid point k with the S'' of the interval on its
    right (right_end False; the last point takes the last interval's) or on
    its left (right_end True; the first point takes the first interval's).
    """
    N, K = dyn.m.shape
    rows = np.arange(N * K)
    k = np.repeat(np.arange(N), K)
    a_index = np.maximum(k - 1, 0) if right_end else np.minimum(k, N - 2)
    return sp.csc_matrix(
        (
            np.concatenate([dyn.b.ravel(), dyn.m.ravel()]),
            (np.concatenate([rows, rows]), np.concatenate([k, N + a_index])),
        ),
        shape=(N * K, 2 * N - 1),
    )


def row_scale(dyn) -> np.ndarray:
    """1 / the magnitude of each limit (N K,), 1 where it is unbounded.

    Scaling each row by its limit makes every bound O(1): limits that differ
    by orders of magnitude (a huge jet limit beside a motor limit) would
    otherwise cost the interior-point solver its accuracy.
    """
    with np.errstate(divide="ignore"):
        scale = 1.0 / np.maximum(np.maximum(np.abs(dyn.lower), np.abs(dyn.upper)), 1e-300)
    return np.where(np.isfinite(scale), scale, 1.0).ravel()


def CheckSpacing(ds: np.ndarray) -> None:
    """Refuses (ConfigError) grid spacings ds below CONVEX_MIN_SPACING."""
    if float(np.min(ds)) < CONVEX_MIN_SPACING:
        raise ConfigError(
            f"the grid spacing {float(np.min(ds)):.3g} is too fine for the cone program "
            f"(at least {CONVEX_MIN_SPACING:g}; its solver tolerance would make the time "
            "wrong): use fewer grid points, --method bdg, or sizing by bisection"
        )


def AddTraversal(prog: MathematicalProgram, dyn, start_speed: float, end_speed: float,
                 x_upper: Optional[np.ndarray] = None, name: str = ""):
    """Adds the traversal of a path's grid to prog, without its limits.

    Variables x_k = S'^2 (N), a_k = S'' (N-1), c_k <= sqrt(x_k) (N) and interval
    times t_k (N-1) with x_{k+1} - x_k = 2 ds_k a_k, the end speeds, x <= x_upper
    and x <= v_max^2 (the first-order bounds)
    and t_k (sqrt x_k + sqrt x_{k+1}) >= 2 ds_k as rotated Lorentz cones.
    Returns (z = [x; a] (2N-1,), t (N-1,)) so that sum(t) bounds the time.
    """
    N = dyn.num_points
    ds = np.diff(dyn.s)
    CheckSpacing(ds)
    x = prog.NewContinuousVariables(N, f"x{name}")
    a = prog.NewContinuousVariables(N - 1, f"a{name}")
    c = prog.NewContinuousVariables(N, f"c{name}")
    t = prog.NewContinuousVariables(N - 1, f"t{name}")
    z = np.concatenate([x, a])
    k = np.arange(N - 1)
    A_kin = sp.csc_matrix(
        (
            np.concatenate([np.ones(N - 1), -np.ones(N - 1), -2.0 * ds]),
            (np.concatenate([k, k, k]), np.concatenate([k + 1, k, N + k])),
        ),
        shape=(N - 1, 2 * N - 1),
    )
    prog.AddLinearEqualityConstraint(A_kin, np.zeros(N - 1), z)
    # First-order bounds S' <= v_max bound x directly (sizing passes none).
    x_upper = np.full(N, np.inf) if x_upper is None else x_upper.copy()
    x_upper = np.minimum(x_upper, dyn.v_max**2)
    x_lower = np.zeros(N)
    x_lower[0] = x_upper[0] = start_speed**2
    x_lower[-1] = x_upper[-1] = end_speed**2
    prog.AddBoundingBoxConstraint(x_lower, x_upper, x)
    prog.AddBoundingBoxConstraint(0.0, np.inf, c)
    # c_k^2 <= x_k * 1:  w = [x_k, 1, c_k] in the rotated Lorentz cone.
    A_c = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
    b_c = np.array([0.0, 1.0, 0.0])
    for i in range(N):
        prog.AddRotatedLorentzConeConstraint(A_c, b_c, [x[i], c[i]])
    # t_k (c_k + c_{k+1}) >= 2 ds_k:  w = [t_k, c_k + c_{k+1}, sqrt(2 ds_k)].
    A_t = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 1.0], [0.0, 0.0, 0.0]])
    for i in range(N - 1):
        b_t = np.array([0.0, 0.0, np.sqrt(2.0 * ds[i])])
        prog.AddRotatedLorentzConeConstraint(A_t, b_t, [t[i], c[i], c[i + 1]])
    return z, t


def CheckSolved(result, solver, infeasible: str) -> None:
    """Raises InfeasibleError (with the text `infeasible`) when the program has
    no solution, PlannerError when the solver failed for numerical reasons
    (the problem may still be feasible: the switching-point planner, or
    bisection sizing, do not depend on it)."""
    if result.is_success():
        return
    status = result.get_solution_result()
    detail = f"{solver.solver_id().name()}: {status.name}"
    if status in (SolutionResult.kInfeasibleConstraints,
                  SolutionResult.kInfeasibleOrUnbounded):
        raise InfeasibleError(f"{infeasible} ({detail})")
    raise PlannerError(
        f"the cone program's solver failed ({detail}); the problem may still be "
        "feasible: use --method bdg (planning) or --method bisection (sizing)"
    )


def _rescale_to_limits(problem, x_opt):
    """The interior-point tolerance leaves limits exceeded by ~1e-6.  T* is
    linear in (x, a), so scaling the profile's x by 1/u for the largest use u
    removes the excess exactly and lengthens the time by sqrt(u) (~1e-6)."""
    trial = Plan.FromSpeeds(problem, np.sqrt(x_opt), "convex", "")
    use = float(np.max(trial.LimitUse()))
    if use > 1.0 and problem.start_speed == 0 and problem.end_speed == 0:
        return x_opt / use
    return x_opt


PROGRAMS = ("socp", "lp", "auto")
"""The programs `PlanConvex` can solve: "socp" the cone program on every row
(as it always was); "lp" the linear program on the rows that can bind, with
its certificate of optimality (an answer it cannot certify is returned
flagged `possibly_suboptimal`); "auto" the linear program, replaced by the
cone program on the same rows where it cannot be certified."""

DEFAULT_PROGRAM = "auto"
"""The program `PlanConvex` solves unless told: the linear program, certified
or replaced by the cone program.  It is about 13 times faster than the cone
program at N = 1000 and nearer the optimum: the cone program's interior-point
tolerance leaves its time 7e-8 long on the reference task, 2.7e-7 on the
line, up to 1.4e-5 on seeded random tasks, where the linear program's is
within 1e-10 of the switching points' (both pinned in tests/test_pinned.py)."""

LP_OPTIONS = {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10,
              "static_regularization_constant": 1e-12,
              "iterative_refinement_enable": False}
"""Clarabel's settings on the linear programs.  Its defaults (tolerances 1e-8,
static regularization 1e-8) leave the time up to 1e-8 long at N = 10 000
(measured, reference and line tasks); these take it to ~1e-11 in fewer
iterations (20 instead of 30 at N = 10 000 on the reference task).  Without
iterative refinement of the KKT solves (each iteration's few refinement
steps cost more than they gain at this regularization): the solve 36.4 ->
31.8 ms at N = 1000 on the reference task, 1.8 -> 1.5 s at N = 30 000; the
times move by 1e-14 (reference), by < 2e-15 on 69 seeded random tasks, and
every certificate still holds (measured)."""

BAD_SIDE_MARGIN = 1e-6
"""A side of the bad sign counts as slack at the LP's answer when it is this
fraction of its limit away from binding there."""

CERTIFICATE_RTOL = 1e-8
"""The largest bound on (time - optimal time) / time with which an LP on the
time's gradient certifies a profile (`_certify`)."""

CERTIFICATE_ROUNDS = 3
"""LPs on the time's gradient tried before the cone program: each certifies
its profile or gives a faster one to certify next.  Measured on 52 seeded
random tasks (tests/test_convex_fast.py): 29 needed one, 4 of them a second
(seed 10: the first LP's profile 3e-6 slow, the next one's the optimum)."""


@dataclasses.dataclass
class ConvexDiagnostics(PlanDiagnostics):
    """`PlanDiagnostics` of the convex planner, with what it solved.

    program: "socp" or "lp", the program whose answer the plan is;
    certificate: why it is optimal ("cone program"; "greatest profile": no
    kept side breaks the closure under the maximum; "bad sides slack": the
    sides that do are slack at it; "first-order gap": an LP on the time's
    gradient bounds its distance from the optimum (`_certify`);
    "none": possibly suboptimal); certificate_gap_s: that bound [s];
    sides_kept, sides_total: the limit sides the program holds and the finite
    sides there are (a row's lower and upper limit at both ends of every
    interval; the cone program on every row counts each row once per grid
    point and end, as it builds them); solves: calls of the solver;
    prune_time_s: time spent on the interval polygons (part of build_time_s);
    fallback: why the cone program replaced the linear one ("" if it did not).
    Every certificate holds to the solver's tolerance (Clarabel with
    LP_OPTIONS: ~1e-11 of the time; SCS's default 1e-4 leaves 1e-4).
    objective_s is the time of the program's profile before
    `_rescale_to_limits` (the cone program's optimal cost, as before).
    """

    program: str = "socp"
    certificate: str = ""
    certificate_gap_s: Optional[float] = None
    sides_kept: Optional[int] = None
    sides_total: Optional[int] = None
    solves: int = 0
    prune_time_s: Optional[float] = None
    fallback: str = ""


def PlanConvex(problem: PathProblem, solver: str = DEFAULT_SOLVER,
               hold_inside_intervals: bool = True, program: str = DEFAULT_PROGRAM,
               prune: bool = True) -> Plan:
    """The time-optimal plan as a convex program.

    program: "socp" (the cone program on every row), "lp" or "auto" (the
    linear program on the rows that can bind; "auto" falls back to the cone
    program where the linear one cannot be certified optimal): see PROGRAMS.
    prune: drop the limit sides that cannot bind before building the LP
    (or its fallback; "socp" always holds every row).  First-order bounds
    S' <= v_max bound x = S'^2 directly.  hold_inside_intervals: also hold
    every limit between the grid points (`HoldInsideIntervals`).  Raises
    ConfigError for velocity-dependent limits, an unknown solver or program,
    and InfeasibleError when the path cannot be traversed.
    """
    if program not in PROGRAMS:
        raise ConfigError(
            f"unknown convex program {program!r}; choose one of {', '.join(PROGRAMS)}"
        )

    def on_grid(q):
        if program == "socp":
            return _plan_on_grid(q, solver)
        return _plan_lp(q, solver, fallback=program == "auto", prune=prune)

    def grid(p):
        # The linear program prunes the sides that cannot bind itself
        # (measured: faster than on per-point rows, which it would re-solve).
        return PlanOnCompactRows(p, on_grid) if program == "socp" else on_grid(p)

    def solve(p):
        return HoldInsideIntervals(p, grid) if hold_inside_intervals else grid(p)

    return SolveOnActiveRows(problem, solve, inside_intervals=hold_inside_intervals)


def _start(problem: PathProblem, solver: str):
    """What both programs check and compute first: (the chosen solver, the
    start time, the Limit Curve of both ends of every interval with the
    first-order bounds).  Raises ConfigError for velocity-dependent limits or
    an unknown solver, InfeasibleError for inadmissible end speeds."""
    dyn = problem.dynamics
    if dyn.velocity_dependent:
        raise ConfigError(
            "the convex planner takes position-dependent limits only; this task's "
            "motor torque-speed lines depend on S' (use --method bdg)"
        )
    chosen = MakeSolver(solver)
    started = time.perf_counter()
    curve = CalcLimitCurve(IntervalConstraints(dyn))
    CheckAdmissible(curve, problem.start_speed, problem.end_speed)
    return chosen, started, curve


def _plan_on_grid(problem: PathProblem, solver: str) -> Plan:
    """`PlanConvex` with the limits held at the grid points (the cone program
    on every row)."""
    dyn = problem.dynamics
    chosen, started, curve = _start(problem, solver)
    N = dyn.num_points

    prog = MathematicalProgram()
    x_upper = np.where(np.isfinite(curve.x), curve.x, np.inf)
    z, t = AddTraversal(prog, dyn, problem.start_speed, problem.end_speed, x_upper)
    scale = row_scale(dyn)
    for right_end in (False, True):
        A_lim = sp.diags(scale) @ LimitRows(dyn, right_end)
        prog.AddLinearConstraint(
            A_lim.tocsc(), dyn.lower.ravel() * scale, dyn.upper.ravel() * scale, z
        )
    prog.AddLinearCost(np.ones(N - 1), 0.0, t)
    built = time.perf_counter()
    result = chosen.Solve(prog)
    solved = time.perf_counter()
    CheckSolved(result, chosen, "the path cannot be traversed within the limits")
    x_opt = np.minimum(np.maximum(result.GetSolution(z[:N]), 0.0), x_upper)
    x_opt[0], x_opt[-1] = problem.start_speed**2, problem.end_speed**2
    x_opt = _rescale_to_limits(problem, x_opt)
    finite = int(np.isfinite(dyn.lower).sum() + np.isfinite(dyn.upper).sum())
    plan = Plan.FromSpeeds(
        problem,
        np.sqrt(x_opt),
        method="convex",
        status=f"optimal ({chosen.solver_id().name()}: "
        f"{result.get_solution_result().name})",
        diagnostics=ConvexDiagnostics(
            plan_time_s=solved - started,
            build_time_s=built - started,
            solve_time_s=solved - built,
            solver=chosen.solver_id().name(),
            objective_s=float(result.get_optimal_cost()),
            limit_curve=curve,
            speed_bounded=bool(np.any(np.sqrt(x_opt) >= dyn.v_max * (1 - 1e-6))),
            program="socp", certificate="cone program", solves=1,
            sides_kept=2 * finite, sides_total=2 * finite,
        ),
    )
    _logger.info("convex: %.6g s in %.3g s", plan.duration, solved - started)
    return plan


# ---- The linear program ------------------------------------------------------

def BadSides(sides: IntervalSides, keep_lo, keep_hi, free: np.ndarray):
    """The kept sides that break the closure under the pointwise maximum:
    (bad_lo, bad_hi) (N-1, 2K) bool.

    A side alpha x_k + beta x_{k+1} <= c holds at the maximum of two profiles
    that meet it unless alpha > 0 and beta > 0; a fixed speed (free False:
    the ends) counts as a constant.  A lower side lo <= value is
    -value <= -lo.
    """
    alpha, beta = sides.SpeedCoefficients()
    both = free[:-1, None] & free[1:, None]
    bad_hi = keep_hi & both & (alpha > 0) & (beta > 0)
    bad_lo = keep_lo & both & (alpha < 0) & (beta < 0)
    return bad_lo, bad_hi


def _lp_constraints(sides: IntervalSides, keep_lo, keep_hi, N: int):
    """The kept sides as one sparse matrix over x (N,): (A, lower, upper)."""
    k, r = np.nonzero(keep_lo | keep_hi)
    alpha, beta = sides.SpeedCoefficients()
    i = np.arange(k.size)
    A = sp.csc_matrix(
        (np.concatenate([alpha[k, r], beta[k, r]]),
         (np.concatenate([i, i]), np.concatenate([k, k + 1]))),
        shape=(k.size, N),
    )
    lower = np.where(keep_lo[k, r], sides.lo[k, r], -np.inf)
    upper = np.where(keep_hi[k, r], sides.hi[k, r], np.inf)
    return A, lower, upper


def _profile_time(s: np.ndarray, x: np.ndarray) -> float:
    """The time [s] of the profile x (N,) (inf where it stops)."""
    r = np.sqrt(np.maximum(x, 0.0))
    denom = r[:-1] + r[1:]
    if np.any(denom <= 0):
        return np.inf
    return float(np.sum(2.0 * np.diff(s) / denom))


def _time_gradient(s: np.ndarray, x: np.ndarray, free: np.ndarray) -> np.ndarray:
    """-dT/dx (N,) of the profile's time (> 0; 0 at fixed speeds; a speed at
    zero is floored at 1e-12 of the largest)."""
    r = np.sqrt(np.maximum(x, 0.0))
    r = np.maximum(r, 1e-12 * max(float(r.max()), 1e-300))
    w = 2.0 * np.diff(s) / (r[:-1] + r[1:]) ** 2
    g = np.zeros_like(x)
    g[:-1] += w / (2.0 * r[:-1])
    g[1:] += w / (2.0 * r[1:])
    return np.where(free, g, 0.0)


def _lp_options(solver) -> SolverOptions:
    """LP_OPTIONS for Clarabel; other solvers keep their defaults."""
    options = SolverOptions()
    if solver.solver_id() == ClarabelSolver.id():
        for name, value in LP_OPTIONS.items():
            options.SetOption(solver.solver_id(), name, value)
    return options


class _Solves:
    """The solver calls of one plan: their results and time."""

    def __init__(self, solver):
        self.solver = solver
        self.options = _lp_options(solver)
        self.count = 0
        self.time_s = 0.0

    def __call__(self, prog, options=None):
        started = time.perf_counter()
        result = self.solver.Solve(prog, None, self.options if options is None else options)
        self.time_s += time.perf_counter() - started
        self.count += 1
        return result


def _clamp(result, x, x_lower, x_upper):
    out = np.minimum(np.maximum(result.GetSolution(x), x_lower), x_upper)
    return np.maximum(out, 0.0)


def _certify(A, lower, upper, solves, s, x_hat, x_lower, x_upper, free):
    """An LP on the time's gradient at x_hat: x' maximising g.x with
    g = -grad T(x_hat) over the same constraints (A x within lower..upper, x
    within x_lower..x_upper).  T is convex, so T(x_hat) - T* <= g.(x' - x_hat)
    for the optimal time T* (T* >= T(x_hat) - g.(x* - x_hat) and g.x* <=
    g.x').  Solved in y = g x / max(g) (g spans decades near the ends at
    rest: unscaled, Clarabel stalls).  Returns (gap [s], x') (gap inf and x'
    None when the solver failed).  The bound holds to the solver's tolerance
    (a gap below zero is that tolerance showing)."""
    g = _time_gradient(s, x_hat, free)
    top = float(g.max(initial=0.0))
    if top <= 0:
        return 0.0, x_hat
    D = np.where(free, g / top, 1.0)
    prog = MathematicalProgram()
    y = prog.NewContinuousVariables(len(x_hat), "y")
    prog.AddBoundingBoxConstraint(x_lower * D, x_upper * D, y)
    prog.AddLinearConstraint((A @ sp.diags(1.0 / D)).tocsc(), lower, upper, y)
    prog.AddLinearCost(-free.astype(float), 0.0, y)
    result = solves(prog)
    if not result.is_success():
        return np.inf, None
    x_new = np.maximum(np.clip(result.GetSolution(y) / D, x_lower, x_upper), 0.0)
    return float(g @ (x_new - x_hat)), x_new


def _plan_lp(problem: PathProblem, solver: str, fallback: bool, prune: bool) -> Plan:
    """`PlanConvex` by the linear program, with the limits held at the grid
    points; fallback: the cone program where it cannot be certified."""
    dyn = problem.dynamics
    chosen, started, curve = _start(problem, solver)
    N = dyn.num_points
    CheckSpacing(np.diff(dyn.s))
    # x_k = S'^2 between 0 and the curve (and the first-order bounds), the
    # ends fixed: the bounds every interval's polygon is cut from.
    x_upper = np.minimum(np.where(np.isfinite(curve.x), curve.x, np.inf), dyn.v_max**2)
    x_lower = np.zeros(N)
    x_lower[0] = x_upper[0] = problem.start_speed**2
    x_lower[-1] = x_upper[-1] = problem.end_speed**2
    free = x_lower < x_upper
    sides = IntervalSides.Of(dyn)
    pruned = time.perf_counter()
    if prune:
        keep_lo, keep_hi = PruneSides(sides, x_lower, x_upper)
    else:
        keep_lo, keep_hi = np.isfinite(sides.lo), np.isfinite(sides.hi)
    prune_time = time.perf_counter() - pruned
    total = int(np.isfinite(sides.lo).sum() + np.isfinite(sides.hi).sum())
    kept = int(keep_lo.sum() + keep_hi.sum())
    bad_lo, bad_hi = BadSides(sides, keep_lo, keep_hi, free)

    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(N, "x")
    prog.AddBoundingBoxConstraint(x_lower, x_upper, x)
    A, lower, upper = _lp_constraints(sides, keep_lo, keep_hi, N)
    prog.AddLinearConstraint(A, lower, upper, x)
    # max sum x, scaled to O(1).
    x_scale = float(np.max(x_upper, initial=0.0, where=np.isfinite(x_upper)))
    prog.AddLinearCost(-np.ones(N) / max(x_scale, 1e-300), 0.0, x)
    built = time.perf_counter()
    solves = _Solves(chosen)
    reason, gap = "", None
    result = solves(prog)
    infeasible = result.get_solution_result() in (
        SolutionResult.kInfeasibleConstraints, SolutionResult.kInfeasibleOrUnbounded)
    if result.is_success() or infeasible or not fallback:
        # The same feasible profiles as the cone program's: infeasible is final.
        CheckSolved(result, chosen, "the path cannot be traversed within the limits")
        x_opt = _clamp(result, x, x_lower, x_upper)
        if not (bad_lo.any() or bad_hi.any()):
            certificate = "greatest profile"
        else:
            values = sides.Values(x_opt)
            slack = np.all(values[bad_hi] < sides.hi[bad_hi] - BAD_SIDE_MARGIN) and \
                np.all(values[bad_lo] > sides.lo[bad_lo] + BAD_SIDE_MARGIN)
            if slack:
                certificate = "bad sides slack"
            else:
                certificate = "none"
                for _ in range(CERTIFICATE_ROUNDS):
                    gap, x_next = _certify(A, lower, upper, solves, dyn.s, x_opt,
                                           x_lower, x_upper, free)
                    if gap <= CERTIFICATE_RTOL * _profile_time(dyn.s, x_opt):
                        certificate = "first-order gap"
                        break
                    if x_next is None or not (_profile_time(dyn.s, x_next)
                                              < _profile_time(dyn.s, x_opt)):
                        break
                    x_opt = x_next
                if certificate == "none":
                    bound = "" if gap is None else f" (up to {gap:.3g} s slower)"
                    reason = ("a side that breaks the closure under the maximum binds "
                              "and the linear program's profile may not be the "
                              f"optimum{bound}")
    else:
        certificate = "none"
        reason = (f"the linear program's solver failed "
                  f"({chosen.solver_id().name()}: {result.get_solution_result().name})")
    program = "lp"
    if certificate == "none" and fallback:
        program = "socp"
        result, x_opt = _cone_on_sides(problem, sides, keep_lo, keep_hi, x_upper,
                                       solves)
        certificate = "cone program"
    solved = time.perf_counter()
    objective = _profile_time(dyn.s, x_opt)
    x_opt[0], x_opt[-1] = problem.start_speed**2, problem.end_speed**2
    x_opt = _rescale_to_limits(problem, x_opt)
    name = chosen.solver_id().name()
    what = "linear" if program == "lp" else "cone"
    why = {
        "greatest profile": "the greatest feasible profile",
        "bad sides slack": "the greatest profile where the sides that are not "
                           "closed under the maximum are slack",
        "first-order gap": f"at most {max(gap or 0.0, 0.0):.1e} s from the optimum "
                           "by an LP on the time's gradient",
        "cone program": "the cone program's optimum",
    }.get(certificate, "")
    status = (f"optimal ({name}: {result.get_solution_result().name}; {what} program "
              f"on {kept} of {total} limit sides: {why})")
    if certificate == "none":
        status = f"possibly suboptimal ({name}; {reason})"
    elif reason:
        status += f"; {reason}, so the cone program was solved"
    plan = Plan.FromSpeeds(
        problem, np.sqrt(x_opt), method="convex", status=status,
        diagnostics=ConvexDiagnostics(
            plan_time_s=solved - started,
            build_time_s=built - started,
            solve_time_s=solves.time_s,
            solver=name,
            objective_s=objective,
            limit_curve=curve,
            speed_bounded=bool(np.any(np.sqrt(x_opt) >= dyn.v_max * (1 - 1e-6))),
            possibly_suboptimal=certificate == "none",
            program=program, certificate=certificate, certificate_gap_s=gap,
            sides_kept=kept, sides_total=total, solves=solves.count,
            prune_time_s=prune_time, fallback=reason if program == "socp" else "",
        ),
    )
    _logger.info("convex (%s, %s): %.6g s in %.3g s", program, certificate,
                 plan.duration, solved - started)
    return plan


def _cone_on_sides(problem, sides: IntervalSides, keep_lo, keep_hi, x_upper, solves):
    """The cone program on the kept sides (the same feasible profiles as on
    every row): (result, x (N,))."""
    dyn = problem.dynamics
    N = dyn.num_points
    prog = MathematicalProgram()
    z, t = AddTraversal(prog, dyn, problem.start_speed, problem.end_speed, x_upper)
    k, r = np.nonzero(keep_lo | keep_hi)
    i = np.arange(k.size)
    A = sp.csc_matrix(
        (np.concatenate([sides.q[k, r], sides.p[k, r]]),
         (np.concatenate([i, i]), np.concatenate([k, N + k]))),
        shape=(k.size, 2 * N - 1),
    )
    prog.AddLinearConstraint(A, np.where(keep_lo[k, r], sides.lo[k, r], -np.inf),
                             np.where(keep_hi[k, r], sides.hi[k, r], np.inf), z)
    prog.AddLinearCost(np.ones(N - 1), 0.0, t)
    result = solves(prog, SolverOptions())
    CheckSolved(result, solves.solver, "the path cannot be traversed within the limits")
    x_opt = np.minimum(np.maximum(result.GetSolution(z[:N]), 0.0), x_upper)
    return result, x_opt
