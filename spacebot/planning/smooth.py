"""Smooth plans: the fastest motion along the path under third-order limits.

The rows and first-order bounds are the convex planner's, unchanged: the
limit sides of every interval in x = S'^2 (`spacebot.planning.interval_sides`,
pruned as there) and x between 0 and the Limit Curve.  To them come the rate
rows of the task's jerk and torque-rate limits (`spacebot.dynamics.rates`):

    |v_j(x) - v_{j-1}(x)| <= R tau_j(x)   at every junction j,

linear on the left and, on the right, R times a convex function of x (the
time between the middles of two intervals).  A convex function lies above
its tangents, so the constraint with tau_j replaced by its tangent at a
profile x^i is an inner approximation of the true one, exact at x^i.  This
is the convex-concave procedure of sequential convex programming for
time-optimal path following (Debrouwere, Van Loock, Pipeleers et al.,
"Time-optimal path following for robots with convex-concave constraints
using sequential convex programming", IEEE T-RO 2013): each round solves
a quadratic model of the traversal time (its Hessian scaled by
`HESSIAN_SCALE`; Drake's MathematicalProgram, Clarabel) on the rows and the
linearised rate rows, about the last round's profile, and a line search
along the segment to its answer keeps the time falling.  Every round's
profile is feasible for the true problem, and the time falls round after
round to a local optimum (rounds stop when it falls by less than
`SMOOTH_RTOL`).

The first profile.  From rest to rest the bang-bang optimum scaled to speed
lambda S' (lambda^2 x) meets every second-order row (the rows are linear in
(S'', S'^2) and hold at rest) and changes its rates by lambda^3: lambda =
(R / rate)^(1/3) at the worst junction makes it feasible.  With a moving end
(a task's start or end speed) it cannot be scaled; the rounds then start
from the bang-bang profile with the rate rows elastic (an l1 penalty on their
excess, `ELASTIC_WEIGHT`), until the excess is gone.

The result is checked as every plan is: the second-order limits inside every
interval (`HoldInsideIntervals`) and the jet facets (`SolveOnActiveRows`),
re-solving where they break; the rate rows' use is in the plan's
diagnostics (`SmoothDiagnostics.peak_rate_use`).
"""

from __future__ import annotations

import dataclasses
import logging
import time
from typing import Optional

import numpy as np
import scipy.sparse as sp
from pydrake.solvers import MathematicalProgram

from spacebot.core.errors import ConfigError, InfeasibleError
from spacebot.dynamics.rates import (
    JunctionTimeGradient,
    JunctionTimes,
    RateRows,
)
from spacebot.planning.active_rows import SolveOnActiveRows
from spacebot.planning.convex import ProfileBounds, PrunedSides, StartConvex
from spacebot.planning.convex_cone import CheckSolved
from spacebot.planning.convex_lp import ProfileTime, Solves, TimeGradient
from spacebot.planning.interval_sides import IntervalSides
from spacebot.planning.intervals import HoldInsideIntervals
from spacebot.planning.plan import Plan, PlanDiagnostics
from spacebot.planning.problem import PathProblem

_logger = logging.getLogger(__name__)

SMOOTH_RTOL = 1e-7
"""The rounds stop when the time falls by less than this fraction in one."""

MAX_ROUNDS = 60
"""Rounds of sequential convex programming at most."""

ELASTIC_WEIGHT = 1e3
"""The l1 penalty on the rate rows' excess [s per unit of scaled excess] while
a profile with a moving end is made feasible."""

HESSIAN_SCALE = 0.3
"""Each round's quadratic model of the time takes the time's Hessian times
this.  The Hessian itself limits a round to growing S'^2 about 1.7-fold
(Newton's step on 1 / sqrt(x)), below the 3-fold the rate rows' tangents
allow; 0.3 takes the reference task from 9-12 rounds to 5-8 at N = 1000
(measured, path jerk 1-100).  Any model is safe: every point of the round's
set is feasible, and the line search keeps the time falling."""

CHUNK = 50
"""Intervals per block of the quadratic model's matrix (`_round`)."""

RATE_TOLERANCE = 1e-6
"""The rate rows hold to the solver's tolerance, about this fraction of their
limits; the elastic rounds end once every excess is below a thousandth of it."""


@dataclasses.dataclass
class SmoothDiagnostics(PlanDiagnostics):
    """`PlanDiagnostics` of the smooth planner: rounds of sequential convex
    programming, the bang-bang time on the same grid [s], each round's time
    [s], the largest use of any rate row (|rate| / limit) and which."""

    rounds: int = 0
    bang_bang_time_s: Optional[float] = None
    round_times_s: list = dataclasses.field(default_factory=list)
    peak_rate_use: Optional[float] = None
    peak_rate_row: str = ""
    start: str = ""


def PlanSmooth(problem: PathProblem, hold_inside_intervals: bool = True,
               solver: str = "Clarabel") -> Plan:
    """The fastest plan under the problem's rows and its third-order limits
    (`PathProblem.rate_limits`), by sequential convex programming (module
    text).  Raises ConfigError without third-order limits or with
    velocity-dependent limits, InfeasibleError where the end speeds cannot be
    met within a rate limit."""
    if not problem.rate_limits:
        raise ConfigError("the smooth planner needs third-order limits (max_path_jerk, "
                          "max_joint_jerk_rad_s3 or max_torque_rate_Nm_s)")
    CheckPositionDependent(problem, "third-order limits")
    CheckEndConditions(problem)

    last = {}  # the last grid plan: re-solves (tightened rows) start from it

    def grid(p):
        plan = _plan_on_grid(p, solver, last.get("plan"))
        last["plan"] = plan
        return plan

    def solve(p):
        return HoldInsideIntervals(p, grid) if hold_inside_intervals else grid(p)

    plan = SolveOnActiveRows(problem, solve, inside_intervals=hold_inside_intervals)
    return plan


def CheckMethodHoldsRates(problem: PathProblem, method: str) -> None:
    """Refuses (ConfigError) a time-optimal method that ignores third-order
    limits on a problem that has them.  The conventional trapezoid is the
    paper's comparison plan and stays allowed."""
    if problem.rate_limits and method in ("bdg", "convex"):
        raise ConfigError(
            f"{problem.name}: method {method} cannot hold the task's third-order "
            f"limits ({problem.rate_limits.Describe()}): use method smooth (the "
            "default for a task with them)")


def CheckPositionDependent(problem: PathProblem, what: str) -> None:
    """Refuses (ConfigError) velocity-dependent limits (motor torque-speed
    lines), which the convex rounds of the smooth and vibration-aware
    planners cannot take."""
    if problem.dynamics.velocity_dependent:
        raise ConfigError(
            f"{problem.name}: {what} are planned by convex rounds, which take "
            "position-dependent limits only; this task's motor torque-speed lines "
            "depend on S' (drop them, or the third-order limits and residual bound)")


def CheckEndConditions(problem: PathProblem) -> None:
    """Refuses (InfeasibleError) a path too short for its end speeds under
    the path-jerk limit J alone: from S' = V0 to V1 with S'' = 0 at both
    ends the least distance is (V0 + V1) sqrt(|V1 - V0| / J) (jerk +-J for
    sqrt(|V1 - V0| / J) each)."""
    J = problem.rate_limits.max_path_jerk
    V0, V1 = problem.start_speed, problem.end_speed
    if J is None or V0 == V1:
        return
    need = (V0 + V1) * np.sqrt(abs(V1 - V0) / J)
    if need > problem.dynamics.length * (1 + 1e-12):
        raise InfeasibleError(
            f"max_path_jerk {J:g} is too small for the path's end conditions: from "
            f"S' = {V0:g} to {V1:g} with S'' = 0 at both ends takes at least "
            f"{need:.6g} {problem.s_unit} of path at that jerk, and the path is "
            f"{problem.dynamics.length:.6g} {problem.s_unit} long (raise max_path_jerk "
            "to at least "
            f"{(V0 + V1) ** 2 * abs(V1 - V0) / problem.dynamics.length ** 2:.6g})")


def _band_matrix(bands: np.ndarray) -> sp.csr_matrix:
    """The (N, N) matrix of three bands (N, 3) on (x_{j-1}, x_j, x_{j+1})."""
    N = bands.shape[0]
    return sp.diags([bands[1:, 0], bands[:, 1], bands[:-1, 2]], [-1, 0, 1],
                    shape=(N, N), format="csr")


def LinearisedRateRows(rates: RateRows, x_hat: np.ndarray, free: np.ndarray):
    """The rate rows linearised at x_hat: (A, upper) with A x <= upper, two
    rows (+-) per junction and rate row, each scaled by its limit (seconds)."""
    s = rates.s
    tau_hat = JunctionTimes(s, x_hat)
    grad = JunctionTimeGradient(s, x_hat)
    # Fixed speeds (the ends) take no part in the tangent.
    grad[1:, 0] *= free[:-1]
    grad[:, 1] *= free
    grad[:-1, 2] *= free[1:]
    G = _band_matrix(grad)
    offset = tau_hat - G @ x_hat  # tangent: tau_hat + G (x - x_hat)
    blocks, uppers = [], []
    bands = rates.ChangeBands() / rates.limit[None, :, None]
    for r in range(rates.num_rows):
        D = _band_matrix(bands[:, r, :])
        blocks += [D - G, -D - G]
        uppers += [offset, offset]
    return sp.vstack(blocks).tocsc(), np.concatenate(uppers)


def FirstProfile(problem: PathProblem, rates: RateRows, solver: str):
    """The bang-bang profile on the grid (the convex planner's linear program,
    limits at the grid points) and the first profile of the rounds: it
    scaled to meet every rate row (rest to rest), else itself."""
    from spacebot.planning.convex import PlanLinearProgramOnGrid

    bang = PlanLinearProgramOnGrid(problem, solver, fallback=True, prune=True)
    x = bang.sdot**2
    if problem.start_speed == 0 and problem.end_speed == 0:
        peak = float(rates.Use(x).max())
        if peak > 1.0:
            x = x * (1.0 / peak) ** (2.0 / 3.0) * (1 - 1e-9)
        return bang, x, "scaled bang-bang"
    return bang, x, "bang-bang, rate rows elastic"


def TimeHessianBlocks(s: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The traversal time's Hessian in x, interval by interval: (N-1, 3) with
    each interval's d2T_k/dx_k^2, d2T_k/dx_k dx_{k+1}, d2T_k/dx_{k+1}^2
    (T_k = 2 ds_k / (r_k + r_{k+1}), r = sqrt x; speeds floored as in
    `convex_lp.TimeGradient`).  T is convex: each block is positive
    semidefinite."""
    r = np.sqrt(np.maximum(x, 0.0))
    r = np.maximum(r, 1e-12 * max(float(r.max()), 1e-300))
    ds = np.diff(s)
    S = r[:-1] + r[1:]
    h00 = ds * (S**-3 * r[:-1] ** -2 + 0.5 * S**-2 * r[:-1] ** -3)
    h11 = ds * (S**-3 * r[1:] ** -2 + 0.5 * S**-2 * r[1:] ** -3)
    h01 = ds * S**-3 / (r[:-1] * r[1:])
    return np.column_stack([h00, h01, h11])


def AddTimeModel(prog, y, s: np.ndarray, x_hat: np.ndarray, D: np.ndarray,
                 free: np.ndarray) -> None:
    """Adds to prog the quadratic model of the traversal time about x_hat in
    y = x / D: T(x_hat + D dy) ~ T + g.dy + dy' H dy / 2, H the time's
    Hessian times HESSIAN_SCALE (fixed speeds left out).  H is tridiagonal:
    it goes to the solver in dense blocks of CHUNK intervals (Drake takes a
    quadratic cost's matrix dense; one N x N matrix costs ~20 ms a round at
    N = 1000)."""
    N = len(x_hat)
    g = -TimeGradient(s, x_hat, free) * D
    H = TimeHessianBlocks(s, x_hat) * HESSIAN_SCALE
    Hs = H * np.column_stack([D[:-1] ** 2 * free[:-1],
                              D[:-1] * D[1:] * free[:-1] * free[1:],
                              D[1:] ** 2 * free[1:]])
    y_hat = x_hat / D
    for k0 in range(0, N - 1, CHUNK):
        k1 = min(k0 + CHUNK, N - 1)  # intervals k0..k1-1, points k0..k1
        n = k1 - k0 + 1
        Q = np.zeros((n, n))
        i = np.arange(k1 - k0)
        Q[i, i] += Hs[k0:k1, 0]
        Q[i + 1, i + 1] += Hs[k0:k1, 2]
        Q[i, i + 1] = Q[i + 1, i] = Hs[k0:k1, 1]
        b = -Q @ y_hat[k0:k1 + 1]
        # Each point's gradient once: a block's first point is the last
        # one's end, counted there (except the first block's).
        first = 0 if k0 == 0 else 1
        b[first:] += g[k0 + first:k1 + 1]
        prog.AddQuadraticCost(Q, b, y[k0:k1 + 1], is_convex=True)


def _round(prog_parts, x_hat, D, linearised, free, x_lower, x_upper, elastic, solves):
    """One round: the quadratic model of the time about x_hat (in y = x / D)
    on the rows and the rate rows linearised there (linearised: (A, upper),
    `LinearisedRateRows`).  Returns (x of the model's minimum, its largest
    rate excess (elastic) or 0, result)."""
    s, A_rows, lo_rows, up_rows = prog_parts
    N = len(x_hat)
    prog = MathematicalProgram()
    y = prog.NewContinuousVariables(N, "y")
    prog.AddBoundingBoxConstraint(x_lower / D, x_upper / D, y)
    Dm = sp.diags(D)
    prog.AddLinearConstraint((A_rows @ Dm).tocsc(), lo_rows, up_rows, y)
    A_rate, up_rate = linearised
    A_rate = (A_rate @ Dm).tocsc()
    AddTimeModel(prog, y, s, x_hat, D, free)
    if elastic:
        slack = prog.NewContinuousVariables(A_rate.shape[0], "excess")
        prog.AddBoundingBoxConstraint(0.0, np.inf, slack)
        A = sp.hstack([A_rate, -sp.eye(A_rate.shape[0])]).tocsc()
        prog.AddLinearConstraint(A, np.full(len(up_rate), -np.inf), up_rate,
                                 np.concatenate([y, slack]))
        prog.AddLinearCost(np.full(A_rate.shape[0], ELASTIC_WEIGHT), 0.0, slack)
    else:
        prog.AddLinearConstraint(A_rate, np.full(len(up_rate), -np.inf), up_rate, y)
    result = solves(prog)
    if not result.is_success():
        return None, np.inf, result
    x_new = np.maximum(np.clip(result.GetSolution(y) * D, x_lower, x_upper), 0.0)
    excess = float(np.max(result.GetSolution(slack), initial=0.0)) if elastic else 0.0
    return x_new, excess, result


def _scaled_into(x: np.ndarray, sides: IntervalSides, rates: RateRows):
    """x scaled (by the largest factor <= 1 on x, lambda^2) into every limit
    side and rate row, or None where a side does not hold at rest (a
    constant force, which scaling cannot keep)."""
    if np.any(sides.lo > 0) or np.any(sides.hi < 0):
        return None
    v = sides.Values(x)
    with np.errstate(divide="ignore", invalid="ignore"):
        use = np.where(v > 0, v / sides.hi, np.where(v < 0, v / sides.lo, 0.0))
    use2 = float(np.nanmax(use, initial=0.0))
    use3 = float(rates.Use(x).max())
    scale = min(1.0, 1.0 / max(use2, 1e-300), max(use3, 1e-300) ** (-2.0 / 3.0))
    return x * scale * (1 - 1e-9) if scale < 1.0 else x


def _plan_on_grid(problem: PathProblem, solver: str, warm: Optional[Plan] = None
                  ) -> Plan:
    dyn = problem.dynamics
    chosen, started, curve = StartConvex(problem, solver)
    rates = problem.RateRows()
    N = dyn.num_points
    x_lower, x_upper, free = ProfileBounds(problem, curve)
    sides, (A_rows, lo_rows, up_rows) = PrunedSides(problem, x_lower, x_upper)
    parts = (dyn.s, A_rows, lo_rows, up_rows)
    x_warm = None
    if warm is not None and len(warm.sdot) == N and not problem.start_speed \
            and not problem.end_speed:
        x_warm = _scaled_into(warm.sdot**2, sides, rates)
    prior = 0  # rounds of the earlier solves this one continues
    if x_warm is not None:
        bang_time = warm.diagnostics.bang_bang_time_s
        x_hat, start, prior = x_warm, warm.diagnostics.start, warm.diagnostics.rounds
    else:
        bang, x_hat, start = FirstProfile(problem, rates, solver)
        bang_time = bang.duration
    elastic = x_warm is None and start.endswith("elastic")
    solves = Solves(chosen)
    times = [ProfileTime(dyn.s, x_hat)]
    rounds, stopped = 0, ""
    for rounds in range(1, MAX_ROUNDS + 1):
        D = np.where(free & (x_hat > 0), x_hat, np.maximum(x_upper, 1.0))
        D = np.where(np.isfinite(D), D, 1.0)
        linearised = LinearisedRateRows(rates, x_hat, free)
        x_new, excess, result = _round(parts, x_hat, D, linearised, free, x_lower,
                                       x_upper, elastic, solves)
        if x_new is None:
            if rounds > 1 and not elastic:
                # Every round's profile is feasible: keep the last one.
                stopped = (f"; stopped after round {rounds - 1}: the solver's "
                           f"{result.get_solution_result().name} on the next")
                rounds -= 1
                break
            CheckSolved(result, chosen, "the path cannot be traversed within the "
                        "limits and the third-order limits")
        if elastic:
            x_hat = x_new
            times.append(ProfileTime(dyn.s, x_hat))
            if excess <= RATE_TOLERANCE * 1e-3:
                elastic = False  # feasible: the ordinary rounds from here
            continue
        # The segment from x_hat to x_new lies in this round's (inner) set:
        # every point on it is feasible; step back along it until the time
        # falls.
        T_hat, step = times[-1], 1.0
        x_try, T_try = x_new, ProfileTime(dyn.s, x_new)
        while not T_try < T_hat and step > 1e-3:
            step *= 0.5
            x_try = x_hat + step * (x_new - x_hat)
            T_try = ProfileTime(dyn.s, x_try)
        if not T_try < T_hat:
            break
        x_hat = x_try
        times.append(T_try)
        if T_hat - T_try <= SMOOTH_RTOL * T_try:
            break
    if elastic:
        raise InfeasibleError(
            f"{problem.name}: no motion meets the third-order limits "
            f"({problem.rate_limits.Describe()}) with the path's end speeds "
            f"S' = {problem.start_speed:g} and {problem.end_speed:g}: the rate rows "
            "stay exceeded after the elastic rounds")
    solved = time.perf_counter()
    use = rates.Use(x_hat)
    j, r = np.unravel_index(int(np.argmax(use)), use.shape)
    plan = Plan.FromSpeeds(
        problem, np.sqrt(x_hat), method="smooth",
        status=(f"smooth ({problem.rate_limits.Describe()}): {prior + rounds} "
                f"round{'s' if prior + rounds != 1 else ''} of "
                f"sequential convex programming from the {start} profile, "
                f"{times[-1] / bang_time - 1:+.2%} on the bang-bang time{stopped}"),
        diagnostics=SmoothDiagnostics(
            plan_time_s=solved - started, solve_time_s=solves.time_s,
            solver=chosen.solver_id().name(), objective_s=times[-1],
            limit_curve=curve, rounds=prior + rounds, bang_bang_time_s=bang_time,
            round_times_s=times, peak_rate_use=float(use[j, r]),
            peak_rate_row=rates.names[r], start=start))
    _logger.info("smooth: %.6g s (bang-bang %.6g s) in %d rounds, %.3g s",
                 plan.duration, bang_time, rounds, solved - started)
    return plan
