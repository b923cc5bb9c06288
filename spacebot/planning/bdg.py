"""The paper's method: Bobrow-Dubowsky-Gibson switching points in the phase plane.

Integrate maximum S'' forward from the start and minimum S'' backward from the
end; between where they meet the Limit Curve, find the switching points on the
curve and integrate backward (minimum S'') and forward (maximum S'') from each.
The optimal profile is the lowest of all these curves (as in Pham's TOPP).

This module is the planner: the switching-point search and `PlanBdg`.  The
integration is exact for the discrete model every spacebot planner shares
(see `spacebot.planning.plan`); its one-step maps are in
`spacebot.planning.bdg_steps`, the curves in `spacebot.planning.bdg_curves`,
the sweeps that repair a profile's steps in `spacebot.planning.bdg_sweeps`.

Any curve integrated from a point of the Limit Curve bounds every feasible
profile from above (the step maps are monotone), so taking the lowest of them
never cuts the optimum; the switching points make sure that curves cover the
whole path.  Discrete switching points are where
h_k = x_m[k] + 2 ds_k S''*_k - x_m[k+1] (the Limit Curve's own step against the
step a trajectory on it would take) changes sign from + to -: tangent points,
discontinuities of the curve and singular points (the binding m*_i crossing
zero, where S''* jumps) all show up this way.  Grid points that no curve covers
are seeded as extra switching points until every point is covered.

No library implements this algorithm for user-supplied T* bounds with
velocity-dependent limits on a shared grid (toppra uses reachability analysis
instead), so it is written here.
"""

from __future__ import annotations

import logging
import time

import numpy as np

from spacebot.core.errors import InfeasibleError, PlannerError
from spacebot.planning.active_rows import PlanOnCompactRows, SolveOnActiveRows
from spacebot.planning.bdg_curves import Curves
from spacebot.planning.bdg_sweeps import Sweeps
from spacebot.planning.intervals import HoldInsideIntervals
from spacebot.planning.limit_curve import AccelerationBounds, CheckAdmissible
from spacebot.planning.plan import Plan, PlanDiagnostics
from spacebot.planning.problem import PathProblem

_logger = logging.getLogger(__name__)

# Relative excess of a limit above which a finished plan is refused.
_LIMIT_SLACK = 1e-7


class _Integrator(Curves, Sweeps):
    """One problem's phase plane with its curves, sweeps and the Limit
    Curve's S'' (for the switching points)."""

    def astar(self):
        """S'' on the Limit Curve at every grid point (N,)."""
        ym = np.where(np.isfinite(self.ym), self.ym, 0.0)
        amin, amax = AccelerationBounds(self.coeffs, np.arange(self.N), ym)
        return np.where(np.isfinite(amax), amax, amin)


def PlanBdg(problem: PathProblem, max_switches: int = 10000,
            hold_inside_intervals: bool = True) -> Plan:
    """The time-optimal plan by the switching-point algorithm.

    Supports limits that depend on S' (eq. 8), first-order bounds
    S' <= v_max and non-zero start and end speeds.  hold_inside_intervals:
    also hold every limit between the grid points (`HoldInsideIntervals`);
    False plans on the grid alone (as sizing does).  Raises InfeasibleError
    when the path cannot be traversed.
    """
    def grid(p):
        return PlanOnCompactRows(p, lambda q: _plan_on_grid(q, max_switches))

    def solve(p):
        return HoldInsideIntervals(p, grid) if hold_inside_intervals else grid(p)

    return SolveOnActiveRows(problem, solve, inside_intervals=hold_inside_intervals)


def _plan_on_grid(problem: PathProblem, max_switches: int) -> Plan:
    """`PlanBdg` with the limits held at the grid points."""
    started = time.perf_counter()
    it = _Integrator(problem)
    N, ym = it.N, it.ym
    v_max = problem.dynamics.v_max
    if not np.all(np.isfinite(ym[:-1]) | np.isinf(ym[:-1])):
        raise InfeasibleError("the Limit Curve is not defined everywhere")
    CheckAdmissible(it.curve, problem.start_speed, problem.end_speed, v_max)
    # The lowest of the curves so far (nan where none is defined).
    forward = it.forward(0, problem.start_speed)
    if np.isnan(forward[1]) and problem.start_speed == 0:
        raise InfeasibleError(
            "the path cannot be started: no positive S'' is allowed at S = 0"
        )
    lowest = forward
    backward, zero_hit = it.backward(N - 1, problem.end_speed, it.Ceiling(lowest)[1])
    if zero_hit:
        raise InfeasibleError(
            "the path cannot be traversed: the end state cannot be reached "
            "(deceleration limits)"
        )
    lowest = np.fmin(lowest, backward)

    # Discrete switching points: sign change of h from + to -.
    x_m = np.where(np.isfinite(ym), ym**2, np.inf)
    astar = it.astar()
    with np.errstate(invalid="ignore"):
        h = x_m[:-1] + 2.0 * it.ds * astar[:-1] - x_m[1:]
    finite = np.isfinite(h)
    with np.errstate(invalid="ignore"):
        sign_change = finite[:-1] & finite[1:] & (h[:-1] > 0) & (h[1:] <= 0)
    candidates = (np.flatnonzero(sign_change) + 1).tolist()

    def add_switch(k, lowest):
        ahead, behind = it.Ceiling(lowest)
        f = it.forward(k, ym[k], ceiling=ahead)
        b, _ = it.backward(k, ym[k], behind)
        return np.fmin(lowest, np.where(np.isnan(f), b, f))

    for k in candidates:
        lowest = add_switch(k, lowest)
    seeded = 0
    while True:
        covered = ~np.isnan(lowest)
        profile = np.where(covered, lowest, np.inf)
        if covered.all():
            break
        uncovered = np.flatnonzero(~covered)
        k = int(uncovered[np.argmin(x_m[uncovered])])
        if not np.isfinite(ym[k]) or seeded >= max_switches:
            raise InfeasibleError(
                f"the switching-point search left S = {it.s[k]:.6g} uncovered "
                "(no finite Limit Curve there)"
            )
        lowest = add_switch(k, lowest)
        seeded += 1
    # The lowest of the curves bounds every feasible profile from above.  Where
    # two neighbouring points are joined by no curve (a switching point whose
    # own curves leave at once, an end speed no curve reaches, a torque-speed
    # line's O(ds) offset of the Limit Curve) a step of it breaks a limit;
    # then backward and forward sweeps under it make every step feasible.
    profile = np.minimum(profile, ym)
    # First-order bounds: the lowest curve clipped to them, then the sweeps
    # make it the fastest profile under both (they bound every feasible
    # profile from above, as the curves do).
    speed_bounded = bool(np.any(profile > v_max))
    profile = np.minimum(profile, v_max)
    profile[0], profile[-1] = problem.start_speed, problem.end_speed
    repaired = it.BrokenSteps(profile).size
    if repaired or speed_bounded:
        profile = it.Sweep(profile, problem.start_speed, problem.end_speed)
    coarse = it.NonMonotoneTouches(profile)
    # A falling step map on the Limit Curve, or (limits of position only)
    # repaired steps: the curves may have cut below this grid's optimum (the
    # convex planner finds it).  With torque-speed lines repairs are expected:
    # their Limit Curve lies O(ds) above the speeds that allow a step; with
    # first-order bounds, where the bounds cut the curves.
    velocity = it.velocity_dependent
    suspect = coarse is not None or (bool(repaired) and not velocity
                                     and not speed_bounded)
    advice = "refine the grid" + ("" if velocity else " or use the convex planner")
    interior_zero = np.flatnonzero(profile[1:-1] <= 0)
    if interior_zero.size:
        k = int(interior_zero[0]) + 1
        raise InfeasibleError(
            f"the path cannot be traversed: the fastest profile stops at "
            f"S = {it.s[k]:.6g}"
        )
    elapsed = time.perf_counter() - started
    plan = Plan.FromSpeeds(
        problem, profile, method="bdg",
        status=(
            ("optimal" if not suspect else "within every limit, possibly not optimal")
            + f" (switching points: {len(candidates)} found, {seeded} seeded"
            + (f"; {repaired} steps repaired by sweeps"
               + ("" if velocity else
                  f", so the curves did not bound the optimum there: {advice}")
               if repaired else "")
            + ")"
            + (f"; warning: the grid is coarse for the step near S = {coarse:.6g} "
               "(the max-S'' step falls as S' rises there), where the profile can be "
               f"slower than this grid's optimum: {advice}" if coarse is not None
               else "")
        ),
        diagnostics=PlanDiagnostics(
            plan_time_s=elapsed,
            switching_points=[float(it.s[k]) for k in candidates],
            seeded_switches=seeded,
            limit_curve=it.curve,
            repaired_steps=int(repaired),
            non_monotone_at=coarse,
            possibly_suboptimal=suspect,
            speed_bounded=speed_bounded,
        ),
    )
    # Post-condition: never hand out a plan that breaks a limit (seen where two
    # neighbouring Limit Curve points are joined by no integrated curve).
    use = np.hstack([plan.LimitUse(), plan.SpeedUse()])
    if use.max() > 1.0 + _LIMIT_SLACK:
        k, i = np.unravel_index(int(np.argmax(use)), use.shape)
        raise PlannerError(
            f"the switching-point plan would break "
            f"{(plan.limit_names + problem.dynamics.speed_bound_names)[i]} by "
            f"{100 * (use[k, i] - 1):.3g} % at S = {it.s[k]:.6g}; try "
            + ("another number of grid points" if velocity else
               "--method convex or another number of grid points")
        )
    if suspect:
        _logger.info("bdg: %s", plan.status)
    _logger.info("bdg: %.6g s in %.3g s of planning", plan.duration, elapsed)
    return plan
