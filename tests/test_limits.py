"""The one form of limits (spacebot.core.limits, spacebot.dynamics.rows.Rows) and the
first-order bounds, against independent derivations.

- The rows on (S'', S'^2) are the actuators' rows G applied to the required
  generalized forces, which are Drake's inverse dynamics on the held base.
- A first-order bound S' <= v is honoured by every planner; for a bound far
  below the Limit Curve the optimal time tends to the closed form L / v (plus
  the time to reach v, which vanishes with v).
- The peak use inside an interval (analytic, on the feedforward's cubics)
  against dense samples of the exact dynamics.
- Holding the limits inside intervals: the plans stay within 1 + 1e-9 between
  grid points on a bent spline, where the grid planners go above.
"""

import dataclasses

import numpy as np
import pytest

from spacebot.core.limits import (
    DemandOverCapability,
    ForceRows,
    SpeedBounds,
    StackRows,
)
from spacebot.path.curves import SplinePath
from spacebot.planning import LoadTask, MakePathProblem, PlanPath
from spacebot.planning.limit_curve import CalcLimitCurve

LINE = "package://spacebot/tasks/line.yaml"
N = 400


@pytest.fixture(scope="module")
def line(robot):
    return LoadTask(LINE, N, robot)


def test_rows_are_the_actuator_rows_on_the_required_forces(robot, line):
    dyn = line.dynamics
    G = dyn.force_rows.G
    np.testing.assert_allclose(dyn.m, dyn.forces_m @ G.T, rtol=0, atol=1e-12)
    # Jets: the allocation of the rows' forces gives back the base wrench.
    nj = dyn.num_jet_rows
    wrench = (robot.allocation @ dyn.m[:, :nj].T).T
    np.testing.assert_allclose(wrench, dyn.forces_m[:, :6], atol=1e-9)
    # Motors: the joint torques themselves.
    np.testing.assert_array_equal(dyn.b[:, nj:], dyn.forces_b[:, 6:])
    assert dyn.row_groups == ["jet"] * nj + ["motor"] * robot.num_arm_joints


def test_demand_over_capability_rule():
    values = np.array([2.0, -3.0, 0.0, 1.0, -1.0, np.nan])
    lower = np.array([-4.0, -6.0, 0.0, -1.0, 0.0, -1.0])
    upper = np.array([4.0, 6.0, 0.0, 0.0, 1.0, 1.0])
    np.testing.assert_array_equal(
        DemandOverCapability(values, lower, upper), [0.5, 0.5, 0.0, np.inf, np.inf, np.inf]
    )


def test_stacked_rows_keep_order_and_groups():
    a = ForceRows(np.eye(2, 3), -np.ones((4, 2)), np.ones((4, 2)), np.zeros((4, 2)),
                  np.zeros((4, 2)), ["a1", "a2"], ["x", "x"])
    b = dataclasses.replace(a, G=np.ones((2, 3)), names=["b1", "b2"], groups=["y", "y"])
    both = StackRows([a, b])
    assert both.names == ["a1", "a2", "b1", "b2"] and both.groups == ["x", "x", "y", "y"]
    assert both.G.shape == (4, 3) and both.lower.shape == (4, 4)


def _bounded(problem, v):
    bounds = SpeedBounds(np.full((problem.dynamics.num_points, 1), v), ["tip_speed"])
    return dataclasses.replace(problem, dynamics=problem.dynamics.WithSpeedBounds(bounds))


@pytest.mark.parametrize("fraction", [0.5, 0.05])
def test_every_planner_honours_a_speed_bound(line, fraction):
    free = PlanPath(line, "bdg")
    v = fraction * free.sdot.max()
    problem = _bounded(line, v)
    plans = {m: PlanPath(problem, m) for m in ("bdg", "convex", "conventional")}
    for method, plan in plans.items():
        assert plan.sdot.max() <= v * (1 + 1e-9), method
        assert "tip_speed" in plan.BindingLimits(), method
        assert plan.LimitUse().max() <= 1 + 1e-6, method
    assert plans["bdg"].duration == pytest.approx(plans["convex"].duration, rel=1e-5)
    assert plans["bdg"].duration > free.duration
    assert plans["conventional"].duration >= plans["bdg"].duration
    # Closed form: at least L / v; with v far below the curve, little more.
    length = line.dynamics.length
    assert plans["bdg"].duration >= length / v
    if fraction < 0.1:
        assert plans["bdg"].duration < 1.02 * length / v


def test_speed_bound_joins_the_limit_curve(line):
    problem = _bounded(line, 0.05)
    curve = CalcLimitCurve(problem.dynamics)
    assert curve.sdot.max() <= 0.05
    assert curve.BindingNames(N // 2) == ("tip_speed", "tip_speed")
    actuators = CalcLimitCurve(problem.dynamics, speed_bounds=False)
    assert actuators.sdot[N // 2] > 0.05


def test_speed_bound_below_a_start_speed_is_refused(line):
    from spacebot.core.errors import InfeasibleError

    moving = dataclasses.replace(_bounded(line, 0.05), start_speed=0.1)
    for method in ("bdg", "convex"):
        with pytest.raises(InfeasibleError, match="start speed 0.1 m/s is above"):
            PlanPath(moving, method)


# A spline with sharp bends, where the rows bulge between grid points.
BENT = [[2.0, 1.0, -0.4], [2.6, 0.6, -0.9], [2.2, -0.1, -0.6], [2.9, -0.5, -0.5]]


@pytest.fixture(scope="module")
def bent(robot):
    return MakePathProblem(robot, SplinePath(BENT), 300, 1, jet_force_N=7.11)


def test_interval_peak_use_matches_dense_exact_samples(bent):
    plan = PlanPath(bent, "bdg", hold_inside_intervals=False)
    peak = plan.IntervalPeakUse()
    k = np.argsort(peak.max(axis=1))[-20:]  # the 20 worst intervals
    t = (plan.t[k, None] + np.diff(plan.t)[k, None] * np.linspace(0, 1, 201)[None]).ravel()
    s, sdot, sddot = plan.PathStateAt(t)
    sddot = np.repeat(plan.sddot[k], 201)  # the interval's own S'' at its ends
    dyn = bent.DynamicsAt(s)
    use = dyn.LimitUse(sdot, sddot).reshape(len(k), 201, -1).max(axis=1)
    # The cubic through four exact samples is O(dt^4) off the exact rows:
    # exact where a row comes near its limit; elsewhere (a row that cannot
    # reach it) the use at the samples, never above the true peak.
    near = use >= 0.999
    assert near.sum() >= len(k)
    np.testing.assert_allclose(peak[k][near], use[near], rtol=0, atol=2e-7)
    assert np.all(peak[k] <= use + 2e-7)


@pytest.mark.parametrize("method", ["bdg", "convex"])
def test_limits_hold_inside_every_interval(bent, method):
    grid = PlanPath(bent, method, hold_inside_intervals=False)
    held = PlanPath(bent, method)
    # On the grid alone a row bulges past its limit between grid points.
    assert grid.IntervalPeakUse().max() > 1 + 1e-6
    assert held.IntervalPeakUse().max() <= 1 + 1e-9
    assert held.diagnostics.tightened_intervals > 0
    assert "hold inside them" in held.status
    # The price: a hair of time, of the order of the bulge.
    assert grid.duration <= held.duration * (1 + 1e-6) < grid.duration * 1.01


def test_sizing_honours_a_speed_bound(line):
    from spacebot import sizing

    free = PlanPath(line, "bdg", hold_inside_intervals=False)
    problem = _bounded(line, 0.6 * free.sdot.max())
    required = 1.2 * PlanPath(problem, "bdg", hold_inside_intervals=False).duration
    tasks = sizing.MakeSizingTasks([problem], required)
    cone = sizing.SizeLimit(tasks, sizing.JET, method="convex").value
    bisection = sizing.SizeLimit(tasks, sizing.JET, method="bisection").value
    assert cone == pytest.approx(bisection, rel=1e-4)
    assert sizing.MinimumTime(problem, jet_force_N=cone) <= required * (1 + 1e-6)
    # Without the bound the same time needs smaller jets.
    unbounded = sizing.MakeSizingTasks([line], required)
    assert sizing.SizeLimit(unbounded, sizing.JET, method="convex").value < cone


def test_dynamics_between_grid_points_keep_the_problems_rows(line):
    """A problem whose rows were changed (a group dropped, limits tightened)
    keeps them between grid points: its G, its limits interpolated."""
    s = 0.5 * (line.s[10] + line.s[11])
    dropped = dataclasses.replace(line, dynamics=line.dynamics.WithoutGroup("motor"))
    inner = dropped.DynamicsAt([s])
    assert inner.limit_names == dropped.dynamics.limit_names
    assert inner.num_rows == dropped.dynamics.num_rows == line.dynamics.num_jet_rows
    exact = line.DynamicsAt([s])
    np.testing.assert_allclose(inner.m, exact.m[:, :line.dynamics.num_jet_rows], rtol=1e-12)
    tight = dataclasses.replace(line, dynamics=line.dynamics.WithRowScale(
        np.full_like(line.dynamics.lower, 0.5)))
    np.testing.assert_allclose(tight.DynamicsAt([s]).upper, 0.5 * exact.upper)
    # And the planners take them all the way (the holding between grid points
    # evaluates them there).
    plan = PlanPath(dropped, "bdg")
    assert plan.IntervalPeakUse().max() <= 1 + 1e-9
    assert plan.duration < PlanPath(line, "bdg").duration * (1 + 1e-6)


def test_a_plan_file_records_its_limits(line, tmp_path):
    from spacebot.planning import Plan

    plan = PlanPath(line, "bdg")
    plan.Save(tmp_path / "p.npz")
    same = Plan.Load(tmp_path / "p.npz", line)
    assert "planned for other limits" not in same.status
    other = Plan.Load(tmp_path / "p.npz", line.WithLimits(jet_force_N=8.0))
    assert "planned for other limits: jet1 -10..10" in other.status
    assert "now jet1 -8..8" in other.status
