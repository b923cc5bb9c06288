"""The cone programs' building blocks (planning and sizing) with Drake's
MathematicalProgram.

The cone program.  Variables x_k = S'^2 (N), a_k = S'' (N-1),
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
Here: the traversal's variables and cones (`AddTraversal`), the limit rows
as sparse matrices (`LimitRows`, `row_scale`), the program on the sides an
interval keeps (`ConeOnSides`), the solvers by name (`MakeSolver`) and what
their results mean (`CheckSolved`).  The linear constraints are assembled as
one sparse matrix; only position-dependent limits fit.
"""

from __future__ import annotations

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

from spacebot.core.errors import ConfigError, InfeasibleError, PlannerError
from spacebot.planning.interval_sides import IntervalSides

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


def ConeOnSides(problem, sides: IntervalSides, keep_lo, keep_hi, x_upper, solves):
    """The cone program on the kept sides keep_lo, keep_hi (N-1, 2K) of
    sides (the same feasible profiles as on every row), x = S'^2 <= x_upper
    (N,): (result, x (N,)).  solves: calls the solver, solves(prog, options)
    -> result, with the solver as solves.solver (`convex_lp.Solves`)."""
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
