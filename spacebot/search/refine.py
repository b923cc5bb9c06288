"""The path's shape improved by sequential convex programming: the time-optimal
program of the convex planner, with the path's via points as variables too.

A joint-space path is a C2 cubic spline through the start, K via points and
the goal (`SplinePath`, S its arc length).  On the normalised coordinate
sigma = S / L (L the path's length, so the grid does not move when the path
does) the rows of the core read

    lower <= (m L) sigma'' + (b L^2) sigma'^2 <= upper,

their coefficients smooth functions of the via points theta.  Each step
linearises the rows in theta about the current path and its time-optimal
profile z0 = (sigma'^2, sigma''),

    rows(z, theta) ~ rows(z, theta0) + d rows(z0, theta0) / d theta  dtheta,

adds the same for the signed distances of the pairs near their limit at the
grid (clearance_m plus a margin; gradients from Drake's witness points,
`RobotScene.DistanceGradients`; an l1 penalty where a path is too close)
and solves
the convex planner's cone program (`AddTraversal`, Clarabel through Drake's
MathematicalProgram) in (z, dtheta) inside a trust region |dtheta| <= rho.
A step is taken when the true time of the new path (the switching-point
planner on the search's grid) plus the penalty falls, the trust region
growing after good steps and shrinking after bad ones (a refused step is
solved again, smaller, on the same linearisation).  The rows' derivatives are
finite differences of the core's own rows (one `PathProblem` per via-point
coordinate): every actuator, mode and first-order bound the core knows is
in the search without a line of its own.

Why by hand: no library optimises a path against time-optimal timing under
these rows (Drake's KinematicTrajectoryOptimization and GCS take joint
velocity and acceleration limits only).  The time of the time-optimal
profile is not smooth in theta (the active rows switch), so a black-box
optimiser on it stalls (measured on the reference move: Nelder-Mead 800
timings 2.097 s, Powell 2.23 s, L-BFGS-B on differences 2.13 s); the joint
program in (z, theta) is smooth, and these steps reach 1.995 s.
"""

from __future__ import annotations

import dataclasses
import logging
from typing import Callable, Optional

import numpy as np
import scipy.sparse as sp
from pydrake.solvers import ClarabelSolver, MathematicalProgram, SolverOptions

from spacebot.core.errors import SpacebotError
from spacebot.core.limits import SpeedBounds
from spacebot.dynamics.rows import Rows
from spacebot.planning.bdg import PlanBdg
from spacebot.planning.convex_cone import AddTraversal, LimitRows, row_scale

_logger = logging.getLogger(__name__)

FD_STEP_RAD = 1e-5
"""The finite-difference step of the via points' angles [rad]."""

PENALTY_S_PER_M = 100.0
"""The l1 penalty of a clearance shortfall in the merit [s per m]: 1 cm too
close weighs as 1 s (far more than any time a step gains)."""

NEAR_M = 0.05
"""A pair's distance at a grid point is linearised in a step where it is
within NEAR_M of the clearance kept (a step that brings a farther one too
close is refused by the merit)."""

KEEP_ROW_SHARE = 0.2
"""A row is kept in a step's program where the current profile uses at least
this share of its limit (the rest are unlikely to bind inside the trust
region; a step that makes one bind is refused by the true time).  Measured on
the reference move: the program's solve 175 -> 78 ms, the found time within
0.1 %."""

_STEP_SOLVER_OPTIONS = SolverOptions()
# A step needs no more digits than its acceptance test resolves: the true
# time decides (on the reference move: 42 -> 38 interior-point iterations).
for _name, _value in (("tol_gap_abs", 1e-6), ("tol_gap_rel", 1e-6), ("tol_feas", 1e-7)):
    _STEP_SOLVER_OPTIONS.SetOption(ClarabelSolver.id(), _name, _value)


@dataclasses.dataclass
class RefineOptions:
    """How far the refinement goes: iterations, trust region, margins."""

    max_iterations: int = 60
    # The trust region's first, largest and smallest radius [rad].
    first_radius_rad: float = 0.4
    max_radius_rad: float = 0.5
    min_radius_rad: float = 2e-3
    # The clearance kept at the search's grid beyond clearance_m [m]: between
    # the grid points the path may come a little closer.
    clearance_margin_m: float = 0.01
    # Stop when the merit gained over the last `patience` steps is below
    # this share of it.
    tolerance: float = 1e-4
    patience: int = 8


@dataclasses.dataclass
class Candidate:
    """A path of the search and what it costs: via (K, na) [rad], the time of
    its time-optimal profile on the search's grid [s] (inf: not traversable),
    the clearance shortfall (sum over grid points and pairs of
    max(0, required - d)) [m] and the problem it was timed on."""

    via: np.ndarray
    time_s: float
    shortfall_m: float
    problem: object = None
    plan: object = None
    distances: Optional[np.ndarray] = None

    @property
    def merit(self) -> float:
        return self.time_s + PENALTY_S_PER_M * self.shortfall_m


class JointPathFamily:
    """Joint-space paths from q_start to q_goal through K via points, timed on a
    grid of num_points: make_problem(waypoints (K+2, na), num_points) ->
    `PathProblem` (the task's robot, mode, limits and failed jets); scene: the
    robot's `RobotScene` (None: no clearance); required_m: the clearance the
    search keeps at the grid points."""

    def __init__(self, make_problem: Callable, q_start, q_goal, num_points: int,
                 scene=None, required_m: float = 0.0):
        self.make_problem = make_problem
        self.q_start = np.asarray(q_start, dtype=float)
        self.q_goal = np.asarray(q_goal, dtype=float)
        self.num_points = int(num_points)
        self.scene = scene
        self.required_m = float(required_m)
        self.evaluations = 0

    def Waypoints(self, via: np.ndarray) -> np.ndarray:
        return np.vstack([self.q_start, np.reshape(via, (-1, self.q_start.size)),
                          self.q_goal])

    def Problem(self, via: np.ndarray):
        """The path's problem on the search's grid (raises SpacebotError when it
        cannot be built: repeated waypoints, a cusp)."""
        return self.make_problem(self.Waypoints(via), self.num_points)

    def Evaluate(self, via: np.ndarray) -> Candidate:
        """The path's time on the search's grid and its clearance shortfall
        there (an untraversable or unbuildable path: an infinite time)."""
        self.evaluations += 1
        via = np.array(via, dtype=float)
        try:
            problem = self.Problem(via)
            plan = PlanBdg(problem, hold_inside_intervals=False)
        except SpacebotError as e:
            _logger.debug("search: a path refused (%s)", e)
            return Candidate(via, np.inf, np.inf)
        distances = None
        shortfall = 0.0
        if self.scene is not None and self.scene.pairs:
            distances = self.scene.Distances(problem.dynamics.kinematics.q)
            shortfall = float(np.sum(np.maximum(self.required_m - distances, 0.0)))
        return Candidate(via, plan.duration, shortfall, problem, plan, distances)


def _normalised(problem):
    """The rows on sigma = S / L: (m L, b L^2), the grid 0..1 and v_max / L."""
    dyn = problem.dynamics
    L = problem.path.length
    return Rows(s=dyn.s / L, m=dyn.m * L, b=dyn.b * L * L, lower=dyn.lower,
                upper=dyn.upper, lower_slope=dyn.lower_slope,
                upper_slope=dyn.upper_slope, limit_names=list(dyn.limit_names),
                speed_bounds=SpeedBounds(dyn.speed_bounds.v_max / L,
                                         list(dyn.speed_bounds.names)))


def _profile(candidate: Candidate, norm) -> np.ndarray:
    """z0 = [sigma'^2 (N); sigma'' (N-1)] of the candidate's time-optimal plan."""
    L = candidate.problem.path.length
    y = (candidate.plan.sdot / L) ** 2
    return np.concatenate([y, np.diff(y) / (2.0 * np.diff(norm.s))])


@dataclasses.dataclass
class _Linearization:
    """The rows and clearances of a candidate, linearised in its via points:
    what every step from it shares (a refused step re-solves with a smaller
    trust region, not re-linearises)."""

    norm: Rows
    sides: list  # LimitRows of both interval ends (sparse)
    scale: np.ndarray
    keep: list  # per side: the rows held (N K,) bool
    jac: list  # per side: d rows / d theta of the held rows (kept, P)
    near: Optional[np.ndarray] = None  # (M, 2) grid point and pair
    d_jac: Optional[np.ndarray] = None  # (M, P)
    d0: Optional[np.ndarray] = None  # (M,)


def _linearize(family: JointPathFamily, current: Candidate) -> Optional[_Linearization]:
    """current's linearisation (None where a shifted path cannot be built).
    Costs one `PathProblem` per via-point coordinate."""
    norm = _normalised(current.problem)
    z0 = _profile(current, norm)
    theta = current.via.ravel()
    P = theta.size
    sides = [LimitRows(norm, right) for right in (False, True)]
    values = [A @ z0 for A in sides]
    scale = row_scale(norm)
    bounded = np.isfinite(norm.lower.ravel()) | np.isfinite(norm.upper.ravel())
    keep = [bounded & (np.abs(v) * scale >= KEEP_ROW_SHARE) for v in values]
    jac = [np.zeros((k.sum(), P)) for k in keep]
    lin = _Linearization(norm, sides, scale, keep, jac)
    if current.distances is not None:
        # The grid's inner points (the ends do not move) near their limit.
        near = np.argwhere(current.distances[1:-1] < family.required_m + NEAR_M)
        near[:, 0] += 1
        if len(near):
            lin.near, lin.d_jac = near, np.zeros((len(near), P))
            lin.d0 = current.distances[near[:, 0], near[:, 1]]
            # d d / d q at each near grid point (one query each), chained
            # below with d q / d theta of the shifted paths.
            q_grid = current.problem.dynamics.kinematics.q
            d_dq = np.zeros((len(near), q_grid.shape[1]))
            for k in np.unique(near[:, 0]):
                at = np.flatnonzero(near[:, 0] == k)
                _, d_dq[at] = family.scene.DistanceGradients(q_grid[k], near[at, 1])
    for j in range(P):
        shifted = theta.copy()
        shifted[j] += FD_STEP_RAD
        try:
            problem_j = family.Problem(shifted)
        except SpacebotError:
            return None
        norm_j = _normalised(problem_j)
        for side in range(2):
            moved = LimitRows(norm_j, bool(side)) @ z0
            jac[side][:, j] = (moved - values[side])[keep[side]] / FD_STEP_RAD
        if lin.near is not None:
            dq = (problem_j.dynamics.kinematics.q - q_grid)[lin.near[:, 0]] / FD_STEP_RAD
            lin.d_jac[:, j] = np.einsum("mi,mi->m", d_dq, dq)
    return lin


def _step(family: JointPathFamily, current: Candidate, lin: _Linearization,
          radius: float):
    """One step's program from current (its linearisation lin) inside the
    trust region |dtheta| <= radius: (dtheta, predicted merit), or None where
    the solver fails."""
    norm = lin.norm
    P = current.via.size
    prog = MathematicalProgram()
    L = current.problem.path.length
    z, t = AddTraversal(prog, norm, current.problem.start_speed / L,
                        current.problem.end_speed / L)
    dtheta = prog.NewContinuousVariables(P, "dtheta")
    prog.AddBoundingBoxConstraint(-radius, radius, dtheta)
    variables = np.concatenate([z, dtheta])
    lower, upper, scale = norm.lower.ravel(), norm.upper.ravel(), lin.scale
    for side in range(2):
        k = lin.keep[side]
        if not np.any(k):
            continue
        A = sp.hstack([lin.sides[side][k], sp.csr_matrix(lin.jac[side])]).tocsr()
        A = sp.diags(scale[k]) @ A
        prog.AddLinearConstraint(A, lower[k] * scale[k], upper[k] * scale[k], variables)
    if lin.near is not None:
        M = len(lin.near)
        slack = prog.NewContinuousVariables(M, "slack")
        prog.AddBoundingBoxConstraint(0.0, np.inf, slack)
        # d0 + G dtheta + slack >= the clearance kept.
        prog.AddLinearConstraint(np.hstack([lin.d_jac, np.eye(M)]),
                                 family.required_m - lin.d0, np.full(M, np.inf),
                                 np.concatenate([dtheta, slack]))
        prog.AddLinearCost(np.full(M, PENALTY_S_PER_M), 0.0, slack)
    prog.AddLinearCost(np.ones(t.size), 0.0, t)
    result = ClarabelSolver().Solve(prog, None, _STEP_SOLVER_OPTIONS)
    if not result.is_success():
        _logger.debug("search: a step's program failed (%s)",
                      result.get_solution_result().name)
        return None
    return result.GetSolution(dtheta), float(result.get_optimal_cost())


def RefinePath(family: JointPathFamily, start: Candidate,
               options: RefineOptions = RefineOptions()) -> tuple[Candidate, list]:
    """Sequential convex steps from start (a `Candidate` of family with a
    finite time): (the best candidate, the accepted candidates in order).
    Limits that depend on S' (torque-speed lines) do not fit the cone
    program: start is returned as it is."""
    current = start
    if start.problem is None or start.problem.dynamics.velocity_dependent:
        return start, [start]
    accepted = [start]
    radius = options.first_radius_rad
    history = [current.merit]
    lin = None
    for iteration in range(options.max_iterations):
        if lin is None:
            lin = _linearize(family, current)
            if lin is None:
                break
        step = _step(family, current, lin, radius)
        if step is None:
            radius *= 0.4
        else:
            dtheta, predicted = step
            trial = family.Evaluate(current.via.ravel() + dtheta)
            gain, expected = current.merit - trial.merit, current.merit - predicted
            if np.isfinite(trial.merit) and gain > 0:
                current, lin = trial, None
                accepted.append(trial)
                if gain > 0.5 * expected:
                    radius = min(2.0 * radius, options.max_radius_rad)
            else:
                radius *= 0.4
        history.append(current.merit)
        _logger.debug("search: step %d, merit %.6g s, radius %.3g", iteration,
                      current.merit, radius)
        if radius < options.min_radius_rad:
            break
        if len(history) > options.patience and (
                history[-options.patience - 1] - history[-1]
                < options.tolerance * history[-1]):
            break
    return current, accepted
