"""Every shipped result pinned: the optimal times, check results and sizing
numbers of the shipped tasks, recorded (tests/data/pinned_results.json) on the
code before the limits became one form on the required forces.

The planners on the grid (hold_inside_intervals=False) must reproduce them to
1e-12 relative: the rows are the same numbers, only reached through another
product (G F instead of pinv(A) wrench).  Holding the limits inside every
interval as well (the default since) may only lengthen a time by what the
bulge between grid points costs: measured at most 4e-8 relative on these
tasks at N = 1000 (the convex solver's own tolerance is 1e-6).

The convex planner's default program became the linear program: its pinned
times ("convex") were re-recorded then, 7.3e-8 (reference) and 2.7e-7 (line)
shorter than the cone program's, which stay pinned as "convex-socp"; the
linear program's are within 1e-9 of the switching points' (checked below).
"""

import json
import pathlib

import numpy as np
import pytest

from spacebot import sizing
from spacebot.analysis.check import CheckMotion
from spacebot.config.files import REFERENCE_TASK_URL
from spacebot.config.studies import load_mass_model
from spacebot.planning import LoadTask, PlanConvex, PlanPath

PINNED = json.loads(
    (pathlib.Path(__file__).parent / "data" / "pinned_results.json").read_text()
)
TASKS = {"reference": REFERENCE_TASK_URL, "line": "package://spacebot/tasks/line.yaml"}
N = 1000
# The same rows through another product: rounding only.
SAME = 1e-12
# The convex planner's interior-point tolerance (its times differ from the
# switching points' by ~1e-7 already).
HELD = 1e-6
# What an interior-point solution holds to: the cone programs (the "socp"
# planner, the lightest design's motor limit) move by up to 5e-8 (plan time)
# and 1.4e-6 (sizing) when their inputs change by rounding alone (measured
# when m* began to come from the mass matrix instead of a second inverse
# dynamics: 1e-16 changes).
CONE = 2e-6
# The cone program's peak forces: where the time is flat in a profile's
# direction the interior point may stop anywhere along it within its
# tolerance; measured 4.7e-6 (line task) when b* began to come from the IK's
# M(q) and ID(q, q', 0) (M q'' + c: 1e-16 changes).
CONE_PEAK = 1e-5
# The cone program's lightest design, recorded before the ray search
# replaced it (test_sizing_numbers_are_unchanged): its mass, and its point on
# the flat bottom of the mass along the frontier.  The rays' design is 3.2e-8
# lighter, 2.8e-5 along the frontier; it is pinned to LINEAR (below) in
# "size/rays", recorded with the compiled path terms (the code before them
# gives the same mass and its point within 2e-13).
LIGHTEST_MASS = 1e-7
LIGHTEST_POINT = 1e-4
# The convex planner's linear program solves to 1e-10 (LP_OPTIONS): rounding
# changes of its inputs move its peaks by ~1e-12 (measured 1.4e-12).
LINEAR = 1e-9


@pytest.fixture(scope="module")
def problems(robot):
    return {name: LoadTask(url, N, robot) for name, url in TASKS.items()}


@pytest.mark.parametrize("name", TASKS)
@pytest.mark.parametrize("method", ["bdg", "convex", "convex-socp", "conventional"])
def test_grid_times_and_peaks_are_unchanged(problems, name, method):
    if method == "convex-socp":  # the cone program, no longer the default
        plan = PlanConvex(problems[name], hold_inside_intervals=False, program="socp")
    else:
        options = {} if method == "conventional" else {"hold_inside_intervals": False}
        plan = PlanPath(problems[name], method, **options)
    rel = {"convex-socp": CONE, "convex": LINEAR}.get(method, SAME)
    assert plan.duration == pytest.approx(PINNED[f"{name}/{method}/time_s"], rel=rel)
    np.testing.assert_allclose(plan.PeakTstar(), PINNED[f"{name}/{method}/peak"],
                               rtol=CONE_PEAK if method == "convex-socp" else rel)


@pytest.mark.parametrize("name", TASKS)
def test_the_convex_default_agrees_with_the_switching_points(name):
    # Two algorithms on one discrete model: the linear program's time is the
    # switching points' to its solver tolerance (1e-10 set in LP_OPTIONS).
    assert PINNED[f"{name}/convex/time_s"] == pytest.approx(
        PINNED[f"{name}/bdg/time_s"], rel=1e-9)


@pytest.mark.parametrize("name", TASKS)
@pytest.mark.parametrize("method", ["bdg", "convex"])
def test_times_held_inside_intervals_stay_close(problems, name, method):
    plan = PlanPath(problems[name], method)
    pinned = PINNED[f"{name}/{method}/time_s"]
    assert abs(plan.duration / pinned - 1) <= HELD
    assert plan.IntervalPeakUse().max() <= 1 + 1e-9


@pytest.mark.parametrize("name", TASKS)
def test_check_results_are_unchanged(problems, name):
    optimal = PlanPath(problems[name], "bdg", hold_inside_intervals=False)
    fast = CheckMotion(problems[name], optimal.WithTimeScale(0.95), optimal_plan=optimal)
    assert fast.worst_ratio == pytest.approx(PINNED[f"{name}/check095/worst_ratio"],
                                             rel=SAME)
    assert fast.Summary()["min_time_scale"] == pytest.approx(
        PINNED[f"{name}/check095/min_time_scale"], rel=SAME)
    # The plan rides its limit over whole stretches, so the largest use is
    # reached (to rounding) at many samples and which one is "the" worst is a
    # tie: the pinned worst time must be one of them, on the pinned limit.
    at = np.flatnonzero(np.isclose(fast.t, PINNED[f"{name}/check095/worst_time_s"],
                                   rtol=SAME, atol=0))
    limit = fast.limit_names.index(PINNED[f"{name}/check095/worst_limit"])
    assert at.size >= 1  # (a grid time is sampled at both its intervals' ends)
    assert fast.use[at, limit].max() == pytest.approx(fast.worst_ratio, rel=SAME)
    same = CheckMotion(problems[name], optimal, optimal_plan=optimal)
    assert same.worst_ratio == pytest.approx(PINNED[f"{name}/check1/worst_ratio"],
                                             rel=SAME)


def test_sizing_numbers_are_unchanged(problems):
    # Recorded when sizing became a root search on the switching points
    # (exact to 1e-12; the cone program's answers had been up to 2.4e-5 above
    # the smallest limit, test_sizing_is_the_exact_smallest_limit below).  The
    # lightest design's motor limit is the cone program's (CONE), and the jet
    # limit and times at it follow it.
    tasks = sizing.MakeSizingTasks([problems["reference"], problems["line"]], [3.0, 3.0])
    report = sizing.SizeTasks(tasks).Summary()
    pinned = PINNED["size"]
    assert report["min_jet_force_N"] == pytest.approx(pinned["min_jet_force_N"], rel=SAME)
    assert report["min_motor_torque_Nm"] == pytest.approx(
        pinned["min_motor_torque_Nm"], rel=SAME)
    # The lightest design's mass is flat along the frontier at its minimum,
    # so the cone program fixes the design's point only to about the square
    # root of its tolerance: measured, a 1e-16 change of the reference path's
    # inverse kinematics (its arc length inverted from a Hermite first guess)
    # moved the motor limit by 2.0e-5 and the mass by 1.3e-8.  The mass is the
    # pin; the point (and the line task's time there) within LIGHTEST_POINT.
    assert report["lightest"]["actuator_mass_kg"] == pytest.approx(
        pinned["lightest_actuator_mass_kg"], rel=LIGHTEST_MASS)
    assert report["lightest"]["jet_force_N"] == pytest.approx(
        pinned["lightest_jet_force_N"], rel=LIGHTEST_POINT)
    assert report["lightest"]["motor_torque_Nm"] == pytest.approx(
        pinned["lightest_motor_torque_Nm"], rel=LIGHTEST_POINT)
    for task in report["tasks"]:
        for key, value in pinned["tasks"][task["task"]].items():
            rel = LIGHTEST_POINT if key == "time_at_lightest_s" else SAME
            assert task[key] == pytest.approx(value, rel=rel), (task["task"], key)


def test_the_lightest_design_is_pinned_and_the_lightest_along_the_frontier(problems):
    """The ray search's design (what `size` reports on the shipped tasks),
    pinned to 1e-9; and, whatever the search did, no design on a 41-point
    scan along the frontier within 1 % of its ratio r = tau / F is lighter
    (a check of its optimum along the frontier, on the same scaling law the
    search uses).  Each point of the scan: F(r) from the scaling law T(cF, c tau) =
    T / sqrt(c), one switching-point plan per task at (7, 7 r).  (Measured:
    the scan's lightest is the design itself, to 4e-15; the mass along the
    frontier is not smooth at 1e-7 -- the active rows change -- so a fitted
    parabola does not fix the minimum better than that.)"""
    tasks = sizing.MakeSizingTasks([problems["reference"], problems["line"]], [3.0, 3.0])
    model = load_mass_model()
    design = sizing.LightestDesign(tasks, model)
    assert design.method == "rays"
    pinned = PINNED["size"]["rays"]
    assert design.actuator_mass_kg == pytest.approx(pinned["actuator_mass_kg"], rel=LINEAR)
    assert design.jet_force_N == pytest.approx(pinned["jet_force_N"], rel=LINEAR)
    assert design.motor_torque_Nm == pytest.approx(pinned["motor_torque_Nm"], rel=LINEAR)
    ratio = design.motor_torque_Nm / design.jet_force_N
    scan = []
    for r in ratio * np.exp(np.linspace(-0.01, 0.01, 41)):
        jet = max(7.0 * (sizing.MinimumTime(t.problem, 7.0, 7.0 * r)
                         / t.required_time_s) ** 2 for t in tasks)
        scan.append(float(sizing.ActuatorMass(tasks, model, jet, r * jet)))
    assert design.actuator_mass_kg <= min(scan) * (1 + 1e-12)


@pytest.mark.parametrize("name", TASKS)
@pytest.mark.parametrize("kind", [sizing.JET, sizing.MOTOR])
def test_sizing_is_the_exact_smallest_limit(problems, name, kind):
    # Independent of how it was found: with the pinned smallest limit the
    # switching points meet the required time; 1e-9 below it they miss it.
    required = PINNED["size"]["tasks"][name]["required_time_s"]
    value = PINNED["size"]["tasks"][name][f"min_{kind}"]
    assert sizing.MinimumTime(problems[name], **{kind: value}) <= required
    assert sizing.MinimumTime(problems[name], **{kind: value * (1 - 1e-9)}) > required
