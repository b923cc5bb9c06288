"""The smooth planner's problem as one nonlinear program, for cross-checks.

`spacebot.planning.smooth` reaches a local optimum of the third-order-limited
problem by rounds of convex programs.  Here the same discrete problem (the
same grid, limit sides and rate rows) is handed whole to a general nonlinear
solver through Drake's MathematicalProgram -- IPOPT or SNOPT -- in the speeds
r = S' at the grid points (x = r^2):

    minimise  sum_k 2 ds_k / (r_k + r_{k+1})
    s.t.      every kept limit side on x = r^2,
              |v_j(r^2) - v_{j-1}(r^2)| <= R tau_j(r)   (every rate row),
              0 <= r <= sqrt(Limit Curve), the end speeds fixed,

from the scaled bang-bang profile.  The constraints and the cost are given
with their exact derivatives (Drake's AutoDiff, evaluated in NumPy), so the
solvers see the problem's own sparsity-free but exact Jacobians.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.solvers import IpoptSolver, MathematicalProgram, SnoptSolver

from spacebot.core.errors import ConfigError, PlannerError
from spacebot.planning.convex import ProfileBounds, PrunedSides, StartConvex
from spacebot.planning.plan import Plan
from spacebot.planning.problem import PathProblem
from spacebot.planning.smooth import FirstProfile, SmoothDiagnostics

NLP_SOLVERS = {"ipopt": IpoptSolver, "snopt": SnoptSolver}


def _with_derivatives(value_and_jacobian):
    """A Drake cost or constraint function from f(r) -> (value (M,), dvalue/dr
    (M, N)): floats in, floats out; AutoDiff in, AutoDiff out (chain rule)."""
    def function(z):
        if z.dtype != object:
            return value_and_jacobian(np.asarray(z, dtype=float))[0]
        value, jacobian = value_and_jacobian(ExtractValue(z).ravel())
        return InitializeAutoDiff(value, jacobian @ ExtractGradient(z))
    return function


def PlanSmoothNlp(problem: PathProblem, solver: str = "ipopt") -> Plan:
    """The third-order-limited plan on problem's grid (limits at the grid
    points) by one nonlinear program (module text).  Raises ConfigError for
    an unknown solver or none available, PlannerError when it fails."""
    if solver not in NLP_SOLVERS:
        raise ConfigError(f"unknown solver {solver!r}; choose one of "
                          f"{', '.join(NLP_SOLVERS)}")
    if not problem.rate_limits:
        raise ConfigError("the smooth planner's program needs third-order limits")
    chosen = NLP_SOLVERS[solver]()
    if not chosen.available():
        raise ConfigError(f"{solver} is not available in this Drake")
    dyn = problem.dynamics
    _, started, curve = StartConvex(problem, "Clarabel")
    rates = problem.RateRows()
    N = dyn.num_points
    ds = np.diff(dyn.s)
    x_lower, x_upper, _ = ProfileBounds(problem, curve)
    _, (A, lo, up) = PrunedSides(problem, x_lower, x_upper)
    A = sp.csr_matrix(A)
    _, x0, _ = FirstProfile(problem, rates, "Clarabel")
    bands = rates.ChangeBands() / rates.limit[None, :, None]
    R = rates.num_rows
    D = sp.vstack([sp.diags([bands[1:, r, 0], bands[:, r, 1], bands[:-1, r, 2]],
                            [-1, 0, 1], shape=(N, N)) for r in range(R)]).tocsr()

    def interval_times(r):
        S = r[:-1] + r[1:]
        T = 2.0 * ds / S
        dT = -2.0 * ds / S**2  # d T_k / d r_k = d T_k / d r_{k+1}
        return T, dT

    def cost(r):
        T, dT = interval_times(r)
        g = np.zeros(N)
        g[:-1] += dT
        g[1:] += dT
        return np.array([T.sum()]), g[None, :]

    def limit_sides(r):
        return A @ (r * r), (A @ sp.diags(2.0 * r)).toarray()

    def rate_rows(r):
        T, dT = interval_times(r)
        tau = 0.5 * (np.concatenate([[0.0], T]) + np.concatenate([T, [0.0]]))
        k = np.arange(N - 1)
        J_tau = sp.csr_matrix(
            (np.concatenate([0.5 * dT, 0.5 * dT, 0.5 * dT, 0.5 * dT]),
             (np.concatenate([k + 1, k + 1, k, k]), np.concatenate([k, k + 1, k, k + 1]))),
            shape=(N, N))
        change = D @ (r * r)
        J_change = D @ sp.diags(2.0 * r)
        tiled_tau, tiled_J = np.tile(tau, R), sp.vstack([J_tau] * R)
        value = np.concatenate([change - tiled_tau, -change - tiled_tau])
        jac = sp.vstack([J_change - tiled_J, -J_change - tiled_J]).toarray()
        return value, jac

    prog = MathematicalProgram()
    r = prog.NewContinuousVariables(N, "r")
    prog.AddBoundingBoxConstraint(np.sqrt(x_lower), np.sqrt(x_upper), r)
    prog.AddCost(_Cost(cost), r)
    prog.AddConstraint(_with_derivatives(limit_sides), lo, up, r)
    prog.AddConstraint(_with_derivatives(rate_rows), np.full(2 * R * N, -np.inf),
                       np.zeros(2 * R * N), r)
    prog.SetInitialGuess(r, np.sqrt(x0))
    result = chosen.Solve(prog)
    solved = time.perf_counter()
    if not result.is_success():
        raise PlannerError(f"{solver}: {result.get_solution_result().name} on the smooth "
                           "planner's nonlinear program")
    speeds = np.clip(result.GetSolution(r), np.sqrt(x_lower), np.sqrt(x_upper))
    use = rates.Use(speeds**2)
    return Plan.FromSpeeds(
        problem, speeds, method="smooth-nlp",
        status=f"{solver}: {result.get_solution_result().name}",
        diagnostics=SmoothDiagnostics(
            plan_time_s=solved - started, solver=solver,
            objective_s=float(result.get_optimal_cost()), limit_curve=curve,
            peak_rate_use=float(use.max())))


class _Cost:
    """A scalar cost with its gradient from f(r) -> ((1,), (1, N))."""

    def __init__(self, value_and_gradient):
        self._f = value_and_gradient

    def __call__(self, z):
        if z.dtype != object:
            return self._f(np.asarray(z, dtype=float))[0][0]
        value, gradient = self._f(ExtractValue(z).ravel())
        return InitializeAutoDiff(value, gradient @ ExtractGradient(z))[0, 0]
