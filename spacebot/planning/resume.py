"""The rest of a path planned from any state (S0, S'0): a motion resumed mid-way,
or replanned after its limits changed.

`PlanFromState` plans from S0 to the end of the problem's path starting at
speed S'0, on the problem's own grid from S0 on (S0 added to it where it is
not a grid point: the problem is moved to the refined grid, `OnGrid`).  The
rest of the path is the same problem sliced (`spacebot.dynamics.rows.TailOf`):
the kinematics, required forces and rows of the later grid points are reused,
not computed again.  By Bellman's principle, from a state on a time-optimal
profile with nothing changed the plan of the rest is the rest of that plan
(tests/test_resume.py: to 1e-14 s with the switching points, 1e-11 s with the
convex planner).

A start speed above the Limit Curve at S0 (the remaining actuators cannot
hold it: a jet failed mid-motion) is braked through (`BrakeFromState`): the
smallest uniform overload lambda >= 1 of every limit is found by bisection
for which braking as hard as lambda times the limits allow, from (S0, S'0)
on, stays within them and reaches a state from which the rest plans within
the true limits; the plan is that braking, then the rest.  Its status says
how long the limits were exceeded and by how much.  With brake=False such a
start is refused (InfeasibleError naming the largest speed that can).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from spacebot.core.checks import CheckNumber
from spacebot.core.errors import InfeasibleError, PlannerError
from spacebot.dynamics.rows import TailOf
from spacebot.planning.bdg import PlanBdg
from spacebot.planning.limit_curve import (
    AccelerationBounds,
    CalcBoundCoefficients,
    CalcLimitCurve,
)
from spacebot.planning.plan import Plan
from spacebot.planning.problem import PathProblem
from spacebot.planning.smooth import CheckEndConditions
from spacebot.planning.timing import times_from_speeds

ON_GRID_TOLERANCE = 1e-12
"""S0 within this share of the path's length of a grid point is that point."""


def TailProblem(problem: PathProblem, start_at: float, start_speed: float) -> PathProblem:
    """problem from S0 = start_at on, starting at S' = start_speed: its grid
    from S0 (added where it is not a grid point), its dynamics sliced there.
    Raises ConfigError for S0 outside [0, length) or a speed not >= 0."""
    length = problem.path.length
    s0 = CheckNumber("start-at S0", start_at, low=0.0, high=length, high_open=True,
                     requirement=f"within the path, [0, {length:.6g}) "
                     f"{problem.s_unit}")
    v0 = CheckNumber("start speed", start_speed, low=0.0)
    s = problem.s
    k = int(np.argmin(np.abs(s - s0)))
    if abs(s[k] - s0) > ON_GRID_TOLERANCE * max(1.0, length):
        problem = problem.OnGrid(np.sort(np.concatenate([s, [s0]])))
        s = problem.s
        k = int(np.flatnonzero(s == s0)[0])
    tail = TailOf(problem.dynamics, k, len(s))
    return dataclasses.replace(problem, dynamics=tail, start_speed=float(v0))


def PlanFromState(problem: PathProblem, start_at: float, start_speed: float,
                  plan_function=None, brake: bool = True) -> Plan:
    """The plan of the rest of problem's path from S0 = start_at at S' =
    start_speed (see the module docstring); its times count from S0.
    plan_function(problem) -> Plan: the planner of the rest (default: the
    switching-point planner, `PlanBdg`).  A start speed above the Limit Curve
    at S0 is braked through (`BrakeFromState`), or with brake=False refused
    (InfeasibleError).  Raises ConfigError for a state outside the path."""
    plan_function = PlanBdg if plan_function is None else plan_function
    tail = TailProblem(problem, start_at, start_speed)
    if tail.rate_limits:
        # A jerk limit too small for the rest's end speeds is refused, not
        # braked through (braking holds the second-order limits only).
        CheckEndConditions(tail)
    dyn = tail.dynamics
    # The Limit Curve at S0 alone (the planner computes the rest's).
    first = TailOf(dyn, 0, dyn.num_points, stop=1)
    top = float(min(CalcLimitCurve(first).sdot[0], first.v_max[0]))
    if tail.start_speed > top * (1 + 1e-12):
        if not brake:
            raise InfeasibleError(
                f"the start speed S' = {tail.start_speed:.6g} at S = {dyn.s[0]:.6g} "
                f"{tail.s_unit} is above the Limit Curve there ({top:.6g}): the "
                "actuators cannot hold it")
        return BrakeFromState(tail, plan_function)
    try:
        return plan_function(tail)
    except InfeasibleError as first:
        if not brake:
            raise
        # Held at S0 but not slowed down in time for a dip of the Limit Curve
        # ahead: braked through too (where even that fails, the planner's own
        # words say why).
        try:
            return BrakeFromState(tail, plan_function)
        except InfeasibleError:
            raise first from None


# Braking: the overload factors tried reach at most this (beyond: refused).
MAX_OVERLOAD = 1e3
# The bisection on the overload stops at this relative width.
OVERLOAD_TOLERANCE = 1e-2


def _BrakingSpeeds(coeffs, s, v0, overload):
    """S' (N,) braking from v0 at grid point 0 to the path's end as hard as
    overload times the limits allow (NaN from where the state leaves the
    overloaded limits' curve, or the arm has stopped: 0 after).  The S''
    bounds are quadratics in S' whose constant and linear terms scale with
    the limits."""
    scaled = dataclasses.replace(
        coeffs, lower=coeffs.lower * np.array([overload, overload, 1.0]),
        upper=coeffs.upper * np.array([overload, overload, 1.0]))
    v = np.full(len(s), np.nan)
    v[0] = v0
    for k in range(len(s) - 1):
        amin, amax = AccelerationBounds(scaled, k, np.array([v[k]]))
        if amin[0] > amax[0] * (1 + 1e-12) + 1e-12:
            break  # above the overloaded limits' curve too
        v[k + 1] = np.sqrt(max(v[k] ** 2 + 2.0 * amin[0] * (s[k + 1] - s[k]), 0.0))
        if v[k + 1] == 0.0:
            v[k + 1:] = 0.0
            break
    return v


def BrakeFromState(tail: PathProblem, plan_function=None) -> Plan:
    """The plan of a tail problem (`TailProblem`) whose start speed the
    limits cannot hold or cannot slow down in time: braking, then the rest
    (the module docstring).  Raises InfeasibleError where no overload up to
    MAX_OVERLOAD brakes it."""
    plan_function = PlanBdg if plan_function is None else plan_function
    dyn, s, v0 = tail.dynamics, tail.s, tail.start_speed
    coeffs = CalcBoundCoefficients(dyn)
    curve = np.minimum(CalcLimitCurve(dyn).sdot, dyn.v_max)
    n = len(s)

    def rest_from(k, v, planner=None):
        """The rest from grid point k at speed v, or None where it cannot be
        planned.  The attempts of the search plan on the grid alone (the
        limits inside the intervals are held by the final plan only)."""
        planner = planner or (lambda p: PlanBdg(p, hold_inside_intervals=False))
        try:
            return planner(dataclasses.replace(
                tail, dynamics=TailOf(dyn, k, n), start_speed=float(v)))
        except (InfeasibleError, PlannerError):
            return None

    # A speed at or below the plan of the rest from rest at S0 (an admissible
    # profile to the end) can always be planned from: the search hands over
    # at the first such point of the braking (one planning per attempt).
    from_rest = rest_from(0, 0.0)
    if from_rest is None:
        raise InfeasibleError(f"the rest of the path from S = {s[0]:.6g} {tail.s_unit} "
                              "cannot be planned even from rest")
    reachable = from_rest.sdot

    def attempt(overload):
        """(braking speeds to k, the rest from k) at overload, or None."""
        v = _BrakingSpeeds(coeffs, s, v0, overload)
        ok = np.flatnonzero(np.isfinite(v[:-1]) & (v[:-1] <= reachable[:-1] * (1 + 1e-9)))
        if ok.size == 0:
            return None
        k = int(ok[0])
        rest = rest_from(k, v[k])
        return None if rest is None else (v[:k + 1], rest)

    low, high, found = 1.0, 2.0, None
    while found is None:
        found = attempt(high)
        if found is None:
            if high >= MAX_OVERLOAD:
                raise InfeasibleError(
                    f"the start speed S' = {v0:.6g} at S = {s[0]:.6g} {tail.s_unit} is "
                    f"above the Limit Curve there ({curve[0]:.6g}) and cannot be braked "
                    f"even at {MAX_OVERLOAD:g} times the limits")
            low, high = high, min(2.0 * high, MAX_OVERLOAD)
    while high - low > OVERLOAD_TOLERANCE * high:
        middle = 0.5 * (low + high)
        got = attempt(middle)
        if got is None:
            low = middle
        else:
            high, found = middle, got
    braking, rest = found
    k = len(braking) - 1
    final = rest_from(k, braking[-1], plan_function)
    if final is None:  # the search's plan, its limits held at the grid points only
        rest.status += " (the limits held at the grid points only)"
    if tail.rate_limits:
        rest.status += " (braking holds the second-order limits, not the third-order ones)"
    else:
        rest = final
    sdot = np.concatenate([braking[:-1], rest.sdot])
    plan = Plan.FromSpeeds(tail, sdot, rest.method, rest.status)
    points = np.arange(k + 1)
    # Every limit's use at both ends of every interval (the S'' of the
    # interval after and before each point): (k + 1, K).
    dyn_rest = plan.problem.dynamics
    uses = np.maximum(
        dyn_rest.LimitUse(plan.sdot[points], plan.sddot_at_grid[points], points),
        dyn_rest.LimitUse(plan.sdot[points], plan.sddot_before_grid[points], points))
    use = uses.max(axis=1)
    over = use > 1 + 1e-9
    t = times_from_speeds(s[:k + 1], braking)
    over_s = float(np.sum(np.diff(t)[over[:-1]])) if k else 0.0
    peak = float(use.max()) if k else 1.0
    worst = dyn_rest.limit_names[int(np.argmax(uses.max(axis=0)))]
    over_text = (f"{100 * (peak - 1):.3g} %" if peak < 2 else f"{peak:.3g}x")
    over_part = ("all the way" if abs(over_s - t[-1]) <= 1e-9 * max(1.0, t[-1])
                 else f"for {over_s:.4g} s of it")
    excess = (f"over the limits {over_part}, by up to {over_text} ({worst})"
              if over_s > 0 else f"within the limits ({worst} nearest)")
    plan.status = (f"braked from S' = {v0:.6g} at S = {s[0]:.6g} {tail.s_unit} for "
                   f"{t[-1]:.4g} s, {excess}; then {rest.status}")
    plan.diagnostics = dataclasses.replace(plan.diagnostics, braking_s=over_s,
                                           braking_overload=peak)
    return plan
