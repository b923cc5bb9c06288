"""Convex time-optimal planning with Drake's MathematicalProgram.

Two programs solve the shared grid's discrete model (`spacebot.planning.plan`):

The cone program ("socp"): the traversal time sum_k t_k over x_k = S'^2,
a_k = S'' and rotated cones t_k (sqrt x_k + sqrt x_{k+1}) >= 2 ds_k, the
limits at both ends of every interval (written out in
`spacebot.planning.convex_cone`); its optimum equals the switching-point
profile on the same grid.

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
be from the optimum, or gives a faster profile to try next (`convex_lp.Certify`,
up to CERTIFICATE_ROUNDS).  An answer that none proves optimal is replaced by the
cone program on the kept sides (program "auto") or flagged possibly
suboptimal ("lp").  `ConvexDiagnostics` says which program gave the
plan and why it is optimal.

The linear constraints are assembled as one sparse matrix; only
position-dependent limits fit either program.  This module is the planner
(`PlanConvex`); the cone program's building blocks are in
`spacebot.planning.convex_cone`, the linear program's in
`spacebot.planning.convex_lp`.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from typing import Optional

import numpy as np
import scipy.sparse as sp
from pydrake.solvers import MathematicalProgram, SolutionResult

from spacebot.core.errors import ConfigError
from spacebot.dynamics.rows import IntervalConstraints
from spacebot.planning.active_rows import PlanOnCompactRows, SolveOnActiveRows
from spacebot.planning.convex_cone import (
    DEFAULT_SOLVER,
    AddTraversal,
    CheckSolved,
    CheckSpacing,
    ConeOnSides,
    LimitRows,
    MakeSolver,
    row_scale,
)
from spacebot.planning.convex_lp import (
    BadSides,
    Certify,
    ClampedSolution,
    LpConstraints,
    ProfileTime,
    Solves,
)
from spacebot.planning.interval_sides import IntervalSides, PruneSides
from spacebot.planning.intervals import HoldInsideIntervals
from spacebot.planning.limit_curve import CalcLimitCurve, CheckAdmissible
from spacebot.planning.plan import Plan, PlanDiagnostics
from spacebot.planning.problem import PathProblem

_logger = logging.getLogger(__name__)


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

BAD_SIDE_MARGIN = 1e-6
"""A side of the bad sign counts as slack at the LP's answer when it is this
fraction of its limit away from binding there."""

CERTIFICATE_RTOL = 1e-8
"""The largest bound on (time - optimal time) / time with which an LP on the
time's gradient certifies a profile (`Certify`)."""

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
    gradient bounds its distance from the optimum (`Certify`);
    "none": possibly suboptimal); certificate_gap_s: that bound [s];
    sides_kept, sides_total: the limit sides the program holds and the finite
    sides there are (a row's lower and upper limit at both ends of every
    interval; the cone program on every row counts each row once per grid
    point and end, as it builds them); solves: calls of the solver;
    prune_time_s: time spent on the interval polygons (part of build_time_s);
    fallback: why the cone program replaced the linear one ("" if it did not).
    Every certificate holds to the solver's tolerance (Clarabel with
    `convex_lp.LP_OPTIONS`: ~1e-11 of the time; SCS's default 1e-4 leaves 1e-4).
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
        return PlanLinearProgramOnGrid(q, solver, fallback=program == "auto", prune=prune)

    def grid(p):
        # The linear program prunes the sides that cannot bind itself
        # (measured: faster than on per-point rows, which it would re-solve).
        return PlanOnCompactRows(p, on_grid) if program == "socp" else on_grid(p)

    def solve(p):
        return HoldInsideIntervals(p, grid) if hold_inside_intervals else grid(p)

    return SolveOnActiveRows(problem, solve, inside_intervals=hold_inside_intervals)


def StartConvex(problem: PathProblem, solver: str):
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


def ProfileBounds(problem: PathProblem, curve):
    """The bounds of x_k = S'^2 on the grid: (x_lower, x_upper, free) (N,)
    each.  Between 0 and the Limit Curve (and the first-order bounds), the
    end speeds fixed (free False there): the bounds every interval's polygon
    is cut from."""
    dyn = problem.dynamics
    x_upper = np.minimum(np.where(np.isfinite(curve.x), curve.x, np.inf), dyn.v_max**2)
    x_lower = np.zeros(dyn.num_points)
    x_lower[0] = x_upper[0] = problem.start_speed**2
    x_lower[-1] = x_upper[-1] = problem.end_speed**2
    return x_lower, x_upper, x_lower < x_upper


def PrunedSides(problem: PathProblem, x_lower: np.ndarray, x_upper: np.ndarray):
    """The limit sides that can bind within the bounds, as the linear
    program holds them: (sides, (A, lower, upper)) (`PruneSides`,
    `LpConstraints`)."""
    sides = IntervalSides.Of(problem.dynamics)
    keep_lo, keep_hi = PruneSides(sides, x_lower, x_upper)
    return sides, LpConstraints(sides, keep_lo, keep_hi, problem.dynamics.num_points)


def _plan_on_grid(problem: PathProblem, solver: str) -> Plan:
    """`PlanConvex` with the limits held at the grid points (the cone program
    on every row)."""
    dyn = problem.dynamics
    chosen, started, curve = StartConvex(problem, solver)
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

def PlanLinearProgramOnGrid(problem: PathProblem, solver: str, fallback: bool,
                            prune: bool) -> Plan:
    """`PlanConvex` by the linear program, with the limits held at the grid
    points; fallback: the cone program where it cannot be certified."""
    dyn = problem.dynamics
    chosen, started, curve = StartConvex(problem, solver)
    N = dyn.num_points
    CheckSpacing(np.diff(dyn.s))
    x_lower, x_upper, free = ProfileBounds(problem, curve)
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
    A, lower, upper = LpConstraints(sides, keep_lo, keep_hi, N)
    prog.AddLinearConstraint(A, lower, upper, x)
    # max sum x, scaled to O(1).
    x_scale = float(np.max(x_upper, initial=0.0, where=np.isfinite(x_upper)))
    prog.AddLinearCost(-np.ones(N) / max(x_scale, 1e-300), 0.0, x)
    built = time.perf_counter()
    solves = Solves(chosen)
    reason, gap = "", None
    result = solves(prog)
    infeasible = result.get_solution_result() in (
        SolutionResult.kInfeasibleConstraints, SolutionResult.kInfeasibleOrUnbounded)
    if result.is_success() or infeasible or not fallback:
        # The same feasible profiles as the cone program's: infeasible is final.
        CheckSolved(result, chosen, "the path cannot be traversed within the limits")
        x_opt = ClampedSolution(result, x, x_lower, x_upper)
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
                    gap, x_next = Certify(A, lower, upper, solves, dyn.s, x_opt,
                                           x_lower, x_upper, free)
                    if gap <= CERTIFICATE_RTOL * ProfileTime(dyn.s, x_opt):
                        certificate = "first-order gap"
                        break
                    if x_next is None or not (ProfileTime(dyn.s, x_next)
                                              < ProfileTime(dyn.s, x_opt)):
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
        result, x_opt = ConeOnSides(problem, sides, keep_lo, keep_hi, x_upper,
                                       solves)
        certificate = "cone program"
    solved = time.perf_counter()
    objective = ProfileTime(dyn.s, x_opt)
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
