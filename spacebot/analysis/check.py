"""Check a given motion against the jet and motor limits, and scale it to fit.

The paper notes that any motion lying above the optimal one in the phase plane
violates a limit.  `CheckMotion` takes a timed motion along a task's path (a
timing law, a joint trajectory or a plan: `spacebot.analysis.motion`) and answers: does
it saturate a jet or a motor, where, by how much, and how much slower must it
run to stay within every limit?  The motion is sampled along the path as
`spacebot.analysis.sampling` describes.

**Demand.**  Along the path every row reads T*_i = m*_i(S) S'' + b*_i(S) S'^2
(eqs. 5-7; `spacebot.dynamics.rows.Rows`), computed at every sample's S
(`PathProblem.RowsAt`: the grid's where a sample falls on it, else
`PathProblem.DynamicsAt`).  A row's use is demand over capability
(`spacebot.core.limits.DemandOverCapability`: |T*_i| over the capability on its
side, at the sample's speed |S'| for a torque-speed line); a first-order bound
S' <= v_max is used by S' / v_max.  Use <= 1 is within the limit.

**Time scale.**  Running the motion slower by c (t -> t0 + c (t - t0)) gives
S' -> S'/c and S'' -> S''/c^2, so T* -> T*/c^2.  A limit without a
torque-speed line is met when c >= sqrt(use); with a line, capability
cap0 + slope |S'|/c, the smallest c solves cap0 c^2 + slope |S'| c = |T*| (a
quadratic, solved in closed form per sample); a first-order bound is met when
c >= S' / v_max.  min_time_scale is the largest
of these over samples and limits (< 1: the motion could run faster), rounded
up by SCALE_MARGIN so that the scaled motion checks <= 1 in floating point.

**Every facet.**  A redundant layout's planning problem may keep only the
facets of the achievable base wrenches that come near binding on its path
(`spacebot.dynamics.rows.ChooseJetFacets`); a motion that is not the plan
can break another one, so the check judges the jets on every facet.

**Feedforward and propellant.**  The verdict comes from the rows alone.  The
jet forces are the minimum-propellant allocation of the base wrench
(`JetSet.Allocate`) at the samples where the wrench is achievable (every jet
row's use <= 1 + FEASIBILITY_TOLERANCE); where it is not, a redundant
layout has no such forces (NaN) and the summary says where
(``unachievable_wrench``), with the impulse and propellant None; six two-way
jets have their unique forces A^-1 W everywhere, beyond their limits where
the wrench is out of reach.  An actuation without jets (`Actuation.uses_jets`
false: free floating, reaction wheels) charges them nothing; with wheels
(`Actuation.uses_wheels`) the base's moment is the wheels' torque.
"""

from __future__ import annotations

import logging
from typing import Optional, Union

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from spacebot.analysis.check_result import (
    BRANCH_TOLERANCE_RAD,
    DEFAULT_PATH_TOLERANCE,
    FEASIBILITY_TOLERANCE,
    SCALE_MARGIN,
    CheckResult,
    Violation,
)
from spacebot.analysis.motion import Motion, MotionFromTrajectory, ScaleMotion
from spacebot.analysis.sampling import SampleMotion
from spacebot.core.errors import ConfigError
from spacebot.core.limits import JET
from spacebot.dynamics.rates import RateSummary
from spacebot.planning import PathClearance, PlanBdg
from spacebot.planning.plan import Plan
from spacebot.planning.problem import PathProblem
from spacebot.planning.smooth import PlanSmooth

_logger = logging.getLogger(__name__)

def _use_and_scale(rows, sdot, sddot):
    """Use (M, R), demand (M, R) and capability (M, R) on the demand's side
    (signed as the demand) and the smallest time scale (M, R) of every row
    and then every first-order bound (R = K + J).

    A row's use is `spacebot.core.limits.DemandOverCapability`.  On the side the
    demand is on, capability cap0 + slope |S'| (slope <= 0 for a torque-speed
    line); slowed by c: demand |T|/c^2, capability cap0 + slope |S'|/c, met
    when cap0 c^2 + slope |S'| c - |T| >= 0.  A bound S' <= v is met when
    slowed by S' / v.
    """
    T = rows.Tstar(sdot, sddot)
    use = rows.LimitUse(sdot, sddot)
    speed = np.abs(sdot)[:, None]
    positive = T >= 0
    demand = np.abs(T)
    cap0 = np.where(positive, rows.upper, -rows.lower)
    slope = np.where(positive, rows.upper_slope, -rows.lower_slope)
    cap = cap0 + slope * speed
    with np.errstate(divide="ignore", invalid="ignore"):
        b = slope * speed
        root = (-b + np.sqrt(b * b + 4.0 * cap0 * demand)) / (2.0 * cap0)
    scale = np.where(demand == 0, 0.0, np.where(cap0 > 0, root, np.inf))
    v = rows.speed_bounds.v_max
    speed_use = speed / v
    return (np.hstack([use, speed_use]), np.hstack([T, np.broadcast_to(speed, v.shape)]),
            np.hstack([np.where(positive, cap, -cap), v]), np.hstack([scale, speed_use]))


def _EveryFacet(problem: PathProblem) -> PathProblem:
    """problem with a jet row on every facet of the achievable base wrenches
    (problem itself when it keeps them all or has no jet rows)."""
    dyn = problem.dynamics
    if not problem.actuation.uses_jets or dyn.num_jet_rows == 0 or dyn.jet_facets is None:
        return problem
    if len(dyn.jet_facets) == dyn.jets.Facets().num_rows:
        return problem
    return problem.WithJetFacets(None)


def _MotionRates(problem: PathProblem, motion: Motion, samples) -> Optional[dict]:
    """The motion's third-order numbers on the task's grid
    (`spacebot.dynamics.rates.RateSummary`): a plan on that grid by its own
    speeds, any other motion by S'^2 interpolated at the grid points from its
    samples (None for a motion that does not move forward along the path)."""
    plan = getattr(motion, "plan", None)
    if plan is not None and len(plan.s) == problem.dynamics.num_points and np.allclose(
            plan.s, problem.s, rtol=0.0, atol=1e-12):
        x = plan.sdot**2
    else:
        s = np.asarray(samples.s)
        if np.any(np.diff(s) < -1e-12 * max(problem.dynamics.length, 1.0)):
            return None
        x = np.interp(problem.s, s, np.asarray(samples.sdot) ** 2)
    return RateSummary(problem.dynamics, x, problem.rate_limits,
                       problem.robot.motor_names)


def CheckMotion(
    problem: PathProblem,
    motion: Union[Motion, Plan, PiecewisePolynomial],
    *,
    optimal_plan: Optional[Plan] = None,
    compute_optimal: bool = True,
    path_tolerance: float = DEFAULT_PATH_TOLERANCE,
) -> CheckResult:
    """Checks a motion against the limits of problem; see the module text.

    problem: the task (path, dynamics and limits) to check against.
    motion: a Motion, a Plan, or a Drake PiecewisePolynomial of time [s]
        (1 row: S(t); na rows: q(t) [rad]).
    optimal_plan: the time-optimal plan to compare with; None plans it with
        the switching-point method when compute_optimal (else none).
    path_tolerance: how far a joint trajectory may stray from the path [m, or
        rad on joint-space paths] (DEFAULT_PATH_TOLERANCE).
    Raises ConfigError when the motion leaves the path (naming the time) or
    is not a motion of this path.
    """
    if isinstance(motion, Plan):
        motion = Motion("plan", plan=motion)
    elif isinstance(motion, PiecewisePolynomial):
        motion = MotionFromTrajectory(motion, problem)
    if not (np.isfinite(path_tolerance) and path_tolerance > 0):
        raise ConfigError(f"path tolerance must be positive, got {path_tolerance!r}")
    samples = SampleMotion(problem, motion, path_tolerance)
    rows_problem = _EveryFacet(problem)
    rows, q_task, (forces_m, forces_b) = rows_problem.RowsAt(samples.s)
    if samples.q is not None:
        gap = np.abs((samples.q - q_task + np.pi) % (2 * np.pi) - np.pi).max(axis=1)
        off = np.flatnonzero(gap > BRANCH_TOLERANCE_RAD)
        if off.size:
            i = int(off[0])
            raise ConfigError(
                f"{motion.source}: at t = {samples.t[i]:.6g} s the joint trajectory "
                f"leaves the task's inverse-kinematics branch (elbow_sign "
                f"{problem.elbow_sign:+d}): its angles differ by {gap[i]:.3g} rad at "
                f"S = {samples.s[i]:.6g}"
            )
    use, T, capability, scale = _use_and_scale(rows, samples.sdot, samples.sddot)
    names = list(rows.limit_names) + rows.speed_bound_names

    def violation(i, j):
        return Violation(float(samples.t[i]), float(samples.s[i]), names[j],
                         float(use[i, j]), float(T[i, j]), float(capability[i, j]),
                         int(i))

    i, j = np.unravel_index(int(np.argmax(use)), use.shape)
    worst = violation(i, j)
    over = np.flatnonzero(use.max(axis=1) > 1 + FEASIBILITY_TOLERANCE)
    first = None
    if over.size:
        i = int(over[0])
        first = violation(i, int(np.argmax(use[i])))
    i, j = np.unravel_index(int(np.argmax(scale)), scale.shape)
    min_scale = float(scale[i, j]) * (1 + SCALE_MARGIN)
    if not np.isfinite(min_scale):
        raise ConfigError(
            f"{motion.source}: no slow-down meets limit {names[j]} at "
            f"t = {samples.t[i]:.6g} s (its capability is zero on the side demanded)"
        )
    time_scale_limit = names[j]
    rates = _MotionRates(problem, motion, samples)
    if rates is not None and rates["peak_rate_use"]:
        # Slowed by c, a motion's rates fall as 1 / c^3 (its S'' as 1 / c^2
        # over intervals lasting c times as long).
        rate_name = max(rates["peak_rate_use"], key=rates["peak_rate_use"].get)
        rate_scale = rates["peak_rate_use"][rate_name] ** (1.0 / 3.0) * (1 + SCALE_MARGIN)
        if rate_scale > min_scale:
            min_scale, time_scale_limit = rate_scale, rate_name
    scaled = ScaleMotion(motion, min_scale) if min_scale > 0 else motion
    groups = list(rows_problem.dynamics.row_groups)
    groups += ["bound"] * (len(names) - len(groups))
    jet_cols = [k for k, g in enumerate(groups) if g == JET]
    jet_use = (use[:, jet_cols].max(axis=1) if jet_cols
               else np.zeros(len(samples.t)))
    # The path's clearance: reported, not refused (the optimal plan on a
    # path that collides is still the comparison asked for).
    clearance = PathClearance(problem)
    if optimal_plan is None and compute_optimal:
        # The fastest motion under the same limits (third-order ones too).
        optimal_plan = PlanSmooth(problem) if problem.rate_limits else PlanBdg(problem)
        optimal_plan.clearance = clearance
    result = CheckResult(
        motion=motion, problem=problem, t=samples.t, s=samples.s, sdot=samples.sdot,
        sddot=samples.sddot, Tstar=T[:, :rows.num_rows], use=use, time_scale=scale,
        limit_names=names,
        forces=forces_m * samples.sddot[:, None] + forces_b * (samples.sdot**2)[:, None],
        worst=worst, first_violation=first,
        min_time_scale=min_scale, time_scale_limit=time_scale_limit,
        scaled_motion=scaled,
        optimal_plan=optimal_plan, q=q_task, jet_use=jet_use, limit_groups=groups,
        clearance=clearance, rates=rates,
    )
    _logger.info("check: %s", result.status)
    return result


__all__ = [
    "BRANCH_TOLERANCE_RAD",
    "CheckMotion",
    "CheckResult",
    "DEFAULT_PATH_TOLERANCE",
    "FEASIBILITY_TOLERANCE",
    "Violation",
]

