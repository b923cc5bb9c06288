"""Planner edge cases: handled, or refused with a clear error, never a wrong time.

Dynamic singularities (the binding m*_i crossing zero), a Limit Curve that
dips to (almost) zero or touches zero, tiny paths, very fine grids (N = 20000)
and the cases the property tests found.  "Never a wrong time" is checked
against the other optimal planner, against a closed form (tiny paths), or by
grid convergence.
"""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

from spacebot.config.files import REFERENCE_TASK_URL
from spacebot.core.errors import ConfigError, InfeasibleError, SingularityError
from spacebot.path.curves import LinePath, SplinePath
from spacebot.planning import (
    CONVEX_MIN_SPACING,
    CalcLimitCurve,
    LoadTask,
    MakePathProblem,
    PlanBdg,
    PlanConvex,
    PlanPath,
)
from spacebot.sizing import JET, MakeSizingTasks, SizeLimit

# The two optimal planners solve one discrete model; they agree to the
# interior-point tolerance (the issue asks for 0.5 %; they do far better).
AGREEMENT = 1e-4


def _agree(problem, agreement=AGREEMENT):
    bdg, convex = PlanBdg(problem), PlanConvex(problem)
    assert abs(convex.duration / bdg.duration - 1) <= agreement, (
        bdg.duration, convex.duration)
    for plan in (bdg, convex):
        assert np.all(np.isfinite(plan.sdot)) and np.all(plan.sdot[1:-1] > 0)
        assert plan.LimitUse().max() <= 1 + 1e-6
    return bdg, convex


@pytest.fixture(scope="module")
def reference(robot):
    return LoadTask(REFERENCE_TASK_URL, 1000, robot=robot)


def test_dynamic_singularity_on_the_reference_task(reference):
    """On the reference task the binding jet's m*_i crosses zero at S = 2.197 m:
    S''* jumps there, a switching point sits at it, and both planners agree."""
    dyn = reference.dynamics
    curve = CalcLimitCurve(dyn)
    crossings = []
    for k in range(len(dyn.s) - 1):
        for i in set(curve.binding[k]):
            if i >= 0 and np.sign(dyn.m[k, i]) != np.sign(dyn.m[k + 1, i]):
                crossings.append((dyn.s[k], dyn.limit_names[i]))
    near = [(s, name) for s, name in crossings if abs(s - 2.197) < 0.01]
    assert near, crossings
    bdg, _ = _agree(reference)
    # A switching point within a few grid spacings of the singular point.
    ds = dyn.s[1]
    assert any(abs(s - near[0][0]) < 5 * ds for s in bdg.diagnostics.switching_points)
    # The profile stays under the Limit Curve through it (no spike, no NaN).
    k = np.searchsorted(dyn.s, near[0][0])
    window = slice(k - 10, k + 10)
    assert np.all(bdg.sdot[window] <= curve.sdot[window] * (1 + 1e-9))
    print("dynamic singularity:", near, "switching points",
          bdg.diagnostics.switching_points,
          f"time {bdg.duration:.6f} s")


def test_limit_curve_dipping_towards_zero_near_the_roll_axis(robot):
    """A line passing 5 mm from the roll axis (tolerance lowered to 1 mm): phi4
    turns fast there, the Limit Curve dips to a few cm/s, and the planners
    still agree; with the default tolerance the path is refused."""
    path = LinePath([2.5, 0.1, -0.005], [2.5, -0.1, -0.005])
    with pytest.raises(SingularityError, match="phi4 axis"):
        MakePathProblem(robot, path, 1000)
    with pytest.raises(ConfigError, match="too coarse") as info:
        MakePathProblem(robot, path, 200, singularity_tolerance=1e-3)
    needed = int(re.search(r"use at least (\d+) grid points", str(info.value)).group(1))
    problem = MakePathProblem(robot, path, needed, singularity_tolerance=1e-3)
    curve = CalcLimitCurve(problem.dynamics)
    assert curve.sdot.min() < 0.05 * np.median(curve.sdot)
    # Many tiny speeds: the convex time is a few 1e-4 long (its tolerance).
    bdg, convex = _agree(problem, agreement=5e-3)
    print(f"Limit Curve min {curve.sdot.min():.4g} m/s (median "
          f"{np.median(curve.sdot):.4g}); bdg {bdg.duration:.6f} s, convex "
          f"{convex.duration:.6f} s")


def test_limit_curve_touching_zero_is_refused(reference):
    """A limit that allows no force at one interior grid point (lower = upper =
    0 for jet1 there) makes the Limit Curve zero: the path cannot be traversed
    (at rest there nothing may accelerate), and both planners say so."""
    dyn = reference.dynamics
    k = 500
    lower, upper = dyn.lower.copy(), dyn.upper.copy()
    lower[k, 0] = upper[k, 0] = 0.0
    stuck = dataclasses.replace(
        reference, dynamics=dataclasses.replace(dyn, lower=lower, upper=upper)
    )
    assert CalcLimitCurve(stuck.dynamics).sdot[k] == 0
    # Named by the grid point or the interval that ends there.
    with pytest.raises(InfeasibleError, match=f"S = ({dyn.s[k]:.6g}|{dyn.s[k - 1]:.6g})"):
        PlanBdg(stuck)
    with pytest.raises(InfeasibleError):
        PlanConvex(stuck)


def test_tiny_path_times_follow_the_square_root_law(robot):
    """On a line short enough that m*, b* are constant and S'^2 terms vanish,
    the optimum is bang-bang: t = 2 sqrt(L / a_max), so t scales as sqrt(L).
    Lines of 1 cm, 1 mm and 1 um: the switching-point times follow the law
    to 0.5 %; the convex planner agrees at 1 mm and is refused (PlanPath) at
    1 um, where its solver tolerance would make the time wrong."""
    start = np.array([2.0, 0.5, -0.6])
    times = {}
    for length in (1e-2, 1e-3, 1e-6):
        problem = MakePathProblem(robot, LinePath(start, start + [length, 0, 0]), 100)
        times[length] = PlanBdg(problem).duration
        if length == 1e-3:
            # Spacing 1e-5, just above CONVEX_MIN_SPACING: the convex time is
            # 2e-4 long there (its tolerance), inside the 0.5 %.
            _agree(problem, agreement=5e-3)
        if length == 1e-6:
            with pytest.raises(ConfigError, match="too fine for the cone program"):
                PlanPath(problem, "convex")
    for length in (1e-3, 1e-6):
        law = times[1e-2] * np.sqrt(length / 1e-2)
        assert times[length] == pytest.approx(law, rel=5e-3), (length, times)
    print("tiny paths:", times)


def test_convex_refuses_a_micrometre_path(robot):
    """Below CONVEX_MIN_SPACING the solver's tolerances would make the time wrong
    (13 % long at a spacing of 1e-7, measured): the cone programs of planning
    and of sizing refuse the grid, the switching-point planner plans it."""
    start = np.array([2.0, 0.5, -0.6])
    problem = MakePathProblem(robot, LinePath(start, start + [1e-6, 0, 0]), 100)
    assert np.min(np.diff(problem.s)) < CONVEX_MIN_SPACING
    with pytest.raises(ConfigError, match="too fine for the cone program"):
        PlanConvex(problem)
    tasks = MakeSizingTasks([problem], 2 * PlanBdg(problem).duration)
    with pytest.raises(ConfigError, match="too fine for the cone program"):
        SizeLimit(tasks, JET, method="convex")
    assert SizeLimit(tasks, JET, method="bisection").value > 0


def test_very_fine_grid(robot, reference):
    """N = 20000 on the reference task: the two planners agree, the time is
    within 0.2 % of N = 1000 (first-order grid convergence from above), and
    every limit holds."""
    fine = LoadTask(REFERENCE_TASK_URL, 20000, robot=robot)
    bdg, convex = _agree(fine)
    coarse = PlanBdg(reference).duration
    assert bdg.duration <= coarse
    assert coarse / bdg.duration - 1 < 2e-3
    print(f"N = 20000: bdg {bdg.duration:.6f} s, convex {convex.duration:.6f} s; "
          f"N = 1000: {coarse:.6f} s")


# Found by tests/test_properties.py: two neighbouring Limit Curve points that
# no integrated curve joins (the curve must decelerate at S = 0.786 and cannot
# reach the next point); the switching-point profile used to break jet1 by 14 %
# there.  The sweeps now repair those steps: a plan within every limit, flagged
# as possibly not optimal (3.7 % slower than convex at N = 337, 1.4 % at 674,
# 4e-5 at 1348: a falling step map near S = 0.787).
UNJOINED = dict(
    waypoints=[[2.3776, 0.4034, -0.259], [2.0403, 0.0, -0.8415],
               [2.4305, 0.2944, -0.2179]],
    num_points=337, elbow_sign=-1, jet_force_N=3.0, motor_torque_Nm=2.0,
)


def test_bdg_never_returns_a_plan_that_breaks_a_limit(robot):
    c = UNJOINED
    problem = MakePathProblem(
        robot, SplinePath(c["waypoints"]), c["num_points"], c["elbow_sign"],
        jet_force_N=c["jet_force_N"], motor_torque_Nm=c["motor_torque_Nm"],
    )
    # The grid algorithms themselves (HoldInsideIntervals tightens each
    # planner's own profile differently on so coarse a grid).
    convex = PlanConvex(problem, hold_inside_intervals=False)
    assert convex.LimitUse().max() <= 1 + 1e-6
    bdg = PlanBdg(problem, hold_inside_intervals=False)
    assert bdg.diagnostics.repaired_steps > 0 and "repaired by sweeps" in bdg.status
    assert bdg.status.startswith("within every limit, possibly not optimal")
    assert bdg.LimitUse().max() <= 1 + 1e-7
    assert convex.duration * (1 - 1e-6) <= bdg.duration < convex.duration * 1.05
    finer = MakePathProblem(
        robot, SplinePath(c["waypoints"]), 4 * c["num_points"], c["elbow_sign"],
        jet_force_N=c["jet_force_N"], motor_torque_Nm=c["motor_torque_Nm"],
    )
    assert PlanBdg(finer).duration == pytest.approx(PlanConvex(finer).duration, rel=1e-3)


def test_bdg_warns_where_the_grid_is_coarse_for_a_falling_step(robot):
    """Near S = 0.56 of this path the max-S'' step map x -> x + 2 ds S''_max(x)
    falls as x rises (a strongly speed-bound limit, 1 + 2 ds c2 < 0), so a
    lower S'_k reaches a higher S'_{k+1} and the switching-point curves, which
    leave the Limit Curve, miss the grid's optimum.  The plan says so in its
    status, stays within every limit, and the gap to the convex optimum (same
    grid) shrinks with the grid: measured 0.75 %, 0.056 %, 0.0125 % at N =
    260, 520, 1040, about a factor 4 or more per halving of ds."""
    path = SplinePath([[2.8164, 0.0, -0.7191], [2.2737, 0.1482, -0.7191],
                       [2.7737, 0.1482, -0.7191]])
    gaps = []
    for n in (260, 520, 1040):
        problem = MakePathProblem(robot, path, n, 1, jet_force_N=2.0, motor_torque_Nm=2.0)
        bdg = PlanBdg(problem, hold_inside_intervals=False)
        convex = PlanConvex(problem, hold_inside_intervals=False)
        assert convex.LimitUse().max() <= 1 + 1e-6
        assert bdg.LimitUse().max() <= 1 + 1e-7
        assert bdg.status.startswith("within every limit, possibly not optimal")
        assert 0.55 < bdg.diagnostics.non_monotone_at < 0.58
        gaps.append(bdg.duration / convex.duration - 1)
    assert gaps[0] < 1e-2 and gaps[1] < gaps[0] / 4 and gaps[2] < gaps[1] / 4
    assert gaps[2] < 2e-4
