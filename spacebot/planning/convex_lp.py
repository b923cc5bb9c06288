"""The convex planner's linear program: its constraints, solves and certificate.

With a_k = (x_{k+1} - x_k) / (2 ds_k) substituted (x_k = S'^2), every side
of every row is a half-plane alpha x_k + beta x_{k+1} <= c in the speeds of
one interval: the kept sides as one sparse matrix (`LpConstraints`), the
sides that break the closure under the pointwise maximum (`BadSides`), the
profile's time and its gradient (`ProfileTime`, `TimeGradient`), and the LP
on that gradient that bounds a profile's distance from the optimum
(`Certify`).  The planner that solves it is `spacebot.planning.convex`.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp
from pydrake.solvers import ClarabelSolver, MathematicalProgram, SolverOptions

from spacebot.planning.interval_sides import IntervalSides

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


def LpConstraints(sides: IntervalSides, keep_lo, keep_hi, N: int):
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


def ProfileTime(s: np.ndarray, x: np.ndarray) -> float:
    """The time [s] of the profile x (N,) (inf where it stops)."""
    r = np.sqrt(np.maximum(x, 0.0))
    denom = r[:-1] + r[1:]
    if np.any(denom <= 0):
        return np.inf
    return float(np.sum(2.0 * np.diff(s) / denom))


def TimeGradient(s: np.ndarray, x: np.ndarray, free: np.ndarray) -> np.ndarray:
    """-dT/dx (N,) of the profile's time (> 0; 0 at fixed speeds; a speed at
    zero is floored at 1e-12 of the largest)."""
    r = np.sqrt(np.maximum(x, 0.0))
    r = np.maximum(r, 1e-12 * max(float(r.max()), 1e-300))
    w = 2.0 * np.diff(s) / (r[:-1] + r[1:]) ** 2
    g = np.zeros_like(x)
    g[:-1] += w / (2.0 * r[:-1])
    g[1:] += w / (2.0 * r[1:])
    return np.where(free, g, 0.0)


def LpOptions(solver) -> SolverOptions:
    """LP_OPTIONS for Clarabel; other solvers keep their defaults."""
    options = SolverOptions()
    if solver.solver_id() == ClarabelSolver.id():
        for name, value in LP_OPTIONS.items():
            options.SetOption(solver.solver_id(), name, value)
    return options


class Solves:
    """The solver calls of one plan: their results and time."""

    def __init__(self, solver):
        self.solver = solver
        self.options = LpOptions(solver)
        self.count = 0
        self.time_s = 0.0

    def __call__(self, prog, options=None):
        started = time.perf_counter()
        result = self.solver.Solve(prog, None, self.options if options is None else options)
        self.time_s += time.perf_counter() - started
        self.count += 1
        return result


def ClampedSolution(result, x, x_lower, x_upper):
    """The solution of x in result, within x_lower..x_upper and >= 0."""
    out = np.minimum(np.maximum(result.GetSolution(x), x_lower), x_upper)
    return np.maximum(out, 0.0)


def Certify(A, lower, upper, solves, s, x_hat, x_lower, x_upper, free):
    """An LP on the time's gradient at x_hat: x' maximising g.x with
    g = -grad T(x_hat) over the same constraints (A x within lower..upper, x
    within x_lower..x_upper).  T is convex, so T(x_hat) - T* <= g.(x' - x_hat)
    for the optimal time T* (T* >= T(x_hat) - g.(x* - x_hat) and g.x* <=
    g.x').  Solved in y = g x / max(g) (g spans decades near the ends at
    rest: unscaled, Clarabel stalls).  Returns (gap [s], x') (gap inf and x'
    None when the solver failed).  The bound holds to the solver's tolerance
    (a gap below zero is that tolerance showing)."""
    g = TimeGradient(s, x_hat, free)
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
