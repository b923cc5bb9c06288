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

A start speed above the Limit Curve at S0 (the actuators cannot hold it), or
one from which the end cannot be reached within the limits, is refused
(InfeasibleError naming the largest speed that can); braking through the
excess is not planned yet.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from spacebot.core.checks import CheckNumber
from spacebot.core.errors import InfeasibleError
from spacebot.dynamics.rows import TailOf
from spacebot.planning.bdg import PlanBdg
from spacebot.planning.limit_curve import CalcLimitCurve
from spacebot.planning.plan import Plan
from spacebot.planning.problem import PathProblem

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
                  plan_function=None) -> Plan:
    """The plan of the rest of problem's path from S0 = start_at at S' =
    start_speed (see the module docstring); its times count from S0.
    plan_function(problem) -> Plan: the planner of the rest (default: the
    switching-point planner, `PlanBdg`).  Raises ConfigError for a state
    outside the path, InfeasibleError for a start speed above the Limit
    Curve at S0 or one from which the end cannot be reached."""
    plan_function = PlanBdg if plan_function is None else plan_function
    tail = TailProblem(problem, start_at, start_speed)
    dyn = tail.dynamics
    # The Limit Curve at S0 alone (the planner computes the rest's).
    first = TailOf(dyn, 0, dyn.num_points, stop=1)
    top = float(min(CalcLimitCurve(first).sdot[0], first.v_max[0]))
    if tail.start_speed > top * (1 + 1e-12):
        raise InfeasibleError(
            f"the start speed S' = {tail.start_speed:.6g} at S = {dyn.s[0]:.6g} "
            f"{tail.s_unit} is above the Limit Curve there ({top:.6g}): the actuators "
            "cannot hold it (braking through the excess is not planned)")
    return plan_function(tail)
