"""The convex planner's linear program (`PlanConvex(..., program="lp"|"auto")`):
the same optimal time as the cone program and the switching-point planner,
whatever the pruning, on the shipped tasks and on seeded random tasks.

Measured on the first 60 seeds of tests/test_campaign.py at N = 1000 (52
plan): the linear program was certified on every one (greatest profile 10,
bad sides slack 13, first-order gap 29 of them, 4 needing a second gradient
LP), pruning changed its time by at most 5e-11, and it was never slower than
either other planner; the switching-point time was up to 1.9e-4 longer (seed
39, the cone program agreeing with the LP) and the cone program's up to 1.4e-5
(seed 6, the switching points agreeing with the LP).  The tests below keep a
few of each.  No timings are asserted here: `make bench` measures them.
"""

import dataclasses
import re
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linprog

from spacebot.config.files import REFERENCE_TASK_URL
from spacebot.core.errors import ConfigError, InfeasibleError
from spacebot.core.limits import SpeedBounds
from spacebot.dynamics.rows import IntervalConstraints
from spacebot.path.curves import LinePath
from spacebot.planning import LoadTask, MakePathProblem, PlanBdg, PlanConvex, convex
from spacebot.planning.limit_curve import CalcLimitCurve

sys.path.insert(0, str(Path(__file__).parent))
import test_campaign as campaign  # noqa: E402  (its random tasks; not its hooks)

N = 1000
TASKS = {"reference": REFERENCE_TASK_URL, "line": "package://spacebot/tasks/line.yaml"}
# The agreement between the programs and the switching points.
AGREE = 1e-6
# The cone program's own interior-point tolerance: its time is up to ~1e-5
# long (measured 1.4e-5 on seeded random tasks, and it moves by ~1e-6 when
# its inputs change by rounding alone).
SOCP_AGREE = 2e-5
# Pruning drops only sides that cannot bind: the answer moves by the solver's
# rounding alone.
SAME = 1e-9
# Seeds where the three planners agree to AGREE (and which certificate they
# exercise: 2 first-order gap, 9 bad sides slack, 14 greatest profile, 49 a
# second gradient LP).
AGREEING_SEEDS = [2, 9, 14, 49]
# Seeds where another planner is off by more (6: the cone program 1.4e-5 long;
# 10 and 39: the switching points 5e-6 and 1.9e-4 long; 10's first LP is 3e-6
# long, the second gradient LP finds the optimum): the LP is never slower
# than either.
OTHER_SEEDS = [6, 10, 39]


def _grid(problem, **options):
    return PlanConvex(problem, hold_inside_intervals=False, **options)


def _rel(a, b) -> float:
    return a.duration / b.duration - 1.0


@pytest.fixture(scope="module")
def shipped(robot):
    return {name: LoadTask(url, N, robot=robot) for name, url in TASKS.items()}


def _random_problem(seed, robot, workspace):
    task = campaign.RandomTask(seed, *workspace)
    try:
        return LoadTask(task, N, robot=robot)
    except ConfigError as e:
        match = re.search(r"use at least (\d+) grid points", str(e))
        if not match:
            raise
        return LoadTask(task, int(match.group(1)), robot=robot)


def _check_lp_plan(plan):
    d = plan.diagnostics
    assert d.program == "lp" and not d.possibly_suboptimal, plan.status
    assert d.certificate in ("greatest profile", "bad sides slack", "first-order gap")
    assert "linear program" in plan.status and plan.method == "convex"
    assert d.sides_kept < d.sides_total
    assert d.solve_time_s <= d.plan_time_s and d.build_time_s <= d.plan_time_s
    # Every limit holds (the rescale removes the solver's excess exactly).
    assert plan.LimitUse().max() <= 1 + 1e-9


@pytest.mark.parametrize("name", TASKS)
def test_lp_socp_and_switching_points_agree_on_the_shipped_tasks(shipped, name):
    problem = shipped[name]
    bdg = PlanBdg(problem, hold_inside_intervals=False)
    socp = _grid(problem, program="socp")
    lp, auto = _grid(problem, program="lp"), _grid(problem, program="auto")
    assert socp.diagnostics.program == "socp"
    for plan in (lp, auto):
        _check_lp_plan(plan)
        assert abs(_rel(plan, bdg)) <= AGREE, (plan.duration, bdg.duration)
        assert abs(_rel(plan, socp)) <= AGREE, (plan.duration, socp.duration)
    assert lp.duration == auto.duration
    print(f"{name}: bdg {bdg.duration:.12f}, socp {_rel(socp, bdg):+.1e}, "
          f"lp {_rel(lp, bdg):+.1e} ({lp.diagnostics.certificate}, "
          f"{lp.diagnostics.sides_kept} of {lp.diagnostics.sides_total} sides)")


def test_both_certificates_on_the_shipped_tasks(shipped):
    """Both tasks have sides that break the closure under the maximum, near a
    dynamic singularity (a jet's m* crossing zero): slack at the reference
    task's optimum, binding at the line's (the gradient LP certifies it)."""
    ref = _grid(shipped["reference"], program="lp").diagnostics
    line = _grid(shipped["line"], program="lp").diagnostics
    assert (ref.certificate, ref.solves) == ("bad sides slack", 1)
    assert (line.certificate, line.solves) == ("first-order gap", 2)
    assert line.certificate_gap_s <= convex.CERTIFICATE_RTOL * 2.0


@pytest.mark.parametrize("seed", AGREEING_SEEDS)
def test_lp_socp_and_switching_points_agree_on_random_tasks(robot, workspace, seed):
    problem = _random_problem(seed, robot, workspace)
    bdg = PlanBdg(problem, hold_inside_intervals=False)
    socp, lp = _grid(problem, program="socp"), _grid(problem, program="lp")
    _check_lp_plan(lp)
    assert abs(_rel(lp, bdg)) <= AGREE, (lp.duration, bdg.duration)
    assert abs(_rel(lp, socp)) <= SOCP_AGREE, (lp.duration, socp.duration)
    print(f"seed {seed}: lp {lp.diagnostics.certificate} ({lp.diagnostics.solves} "
          f"solves), vs bdg {_rel(lp, bdg):+.1e}, vs socp {_rel(lp, socp):+.1e}")


@pytest.mark.parametrize("seed", OTHER_SEEDS)
def test_lp_is_never_slower_than_either_planner(robot, workspace, seed):
    """Both other plans hold every limit, so neither is faster than the optimum
    the LP is certified to (to CERTIFICATE_RTOL); where they differ from each
    other, the LP sides with the faster."""
    problem = _random_problem(seed, robot, workspace)
    bdg = PlanBdg(problem, hold_inside_intervals=False)
    socp, lp = _grid(problem, program="socp"), _grid(problem, program="lp")
    _check_lp_plan(lp)
    assert lp.duration <= min(bdg.duration, socp.duration) * (1 + 1e-8)
    fastest = min(bdg.duration, socp.duration)
    assert lp.duration >= fastest * (1 - AGREE)
    print(f"seed {seed}: lp vs bdg {_rel(lp, bdg):+.1e}, vs socp {_rel(lp, socp):+.1e}")


@pytest.mark.parametrize("case", ["reference", "line", "seed 10", "seed 14"])
def test_pruning_never_changes_the_result(shipped, robot, workspace, case):
    problem = (shipped[case] if case in shipped
               else _random_problem(int(case.split()[1]), robot, workspace))
    pruned, full = _grid(problem, program="lp"), _grid(problem, program="lp", prune=False)
    assert full.diagnostics.sides_kept == full.diagnostics.sides_total
    assert pruned.diagnostics.sides_kept < 0.25 * pruned.diagnostics.sides_total
    assert abs(_rel(pruned, full)) <= SAME, (pruned.duration, full.duration)
    np.testing.assert_allclose(pruned.sdot, full.sdot, rtol=1e-6, atol=1e-9)


def _polygon_max(sides, keep_lo, keep_hi, x_lower, x_upper, k, r, sign):
    """max of sign * (row r of interval k) over the polygon of the kept sides
    and the bounds, by an independent 2-D LP (scipy's HiGHS) in (a, x)."""
    A, b = [], []
    for j in np.flatnonzero(keep_hi[k]):
        A.append([sides.p[k, j], sides.q[k, j]])
        b.append(sides.hi[k, j])
    for j in np.flatnonzero(keep_lo[k]):
        A.append([-sides.p[k, j], -sides.q[k, j]])
        b.append(-sides.lo[k, j])
    two_ds = sides.two_ds[k]
    # x_{k+1} = x + 2 ds a within its bounds.
    A += [[two_ds, 1.0], [-two_ds, -1.0]]
    b += [x_upper[k + 1], -x_lower[k + 1]]
    c = -sign * np.array([sides.p[k, r], sides.q[k, r]])
    out = linprog(c, A_ub=np.array(A), b_ub=np.array(b),
                  bounds=[(None, None), (x_lower[k], x_upper[k])], method="highs")
    assert out.status == 0, out.message
    return -out.fun


@pytest.mark.parametrize("name", TASKS)
def test_every_dropped_side_is_implied_by_the_kept_ones(shipped, name):
    """The proof of `PruneSides`, checked: on a sample of intervals, every
    dropped side's largest value over the polygon of the kept sides and the
    bounds is within its limit."""
    problem = shipped[name]
    dyn = problem.dynamics
    curve = CalcLimitCurve(IntervalConstraints(dyn))
    x_upper = np.minimum(curve.x, dyn.v_max**2)
    x_lower = np.zeros(dyn.num_points)
    x_lower[[0, -1]] = x_upper[[0, -1]] = [problem.start_speed**2, problem.end_speed**2]
    sides = convex.IntervalSides.Of(dyn)
    keep_lo, keep_hi = convex.PruneSides(sides, x_lower, x_upper)
    rng = np.random.default_rng(0)
    intervals = np.unique(np.concatenate([[0, 1, dyn.num_points - 2],
                                          rng.integers(0, dyn.num_points - 1, 40)]))
    checked = 0
    for k in intervals:
        for r in range(sides.p.shape[1]):
            for sign, limit, kept in ((1.0, sides.hi[k, r], keep_hi[k, r]),
                                      (-1.0, -sides.lo[k, r], keep_lo[k, r])):
                if kept or not np.isfinite(limit):
                    continue
                top = _polygon_max(sides, keep_lo, keep_hi, x_lower, x_upper, k, r, sign)
                assert top <= limit + 1e-9, (k, r, sign, top, limit)
                checked += 1
    assert checked > 20 * len(intervals)


def test_unsure_lp_falls_back_to_the_cone_program(shipped, monkeypatch):
    """Without its gradient LP the line task's LP answer (a binding side that
    breaks the closure) is not certified: "lp" flags it possibly suboptimal,
    "auto" solves the cone program on the kept sides instead, and says so."""
    monkeypatch.setattr(convex, "CERTIFICATE_ROUNDS", 0)
    problem = shipped["line"]
    bdg = PlanBdg(problem, hold_inside_intervals=False)
    lp, auto = _grid(problem, program="lp"), _grid(problem, program="auto")
    assert lp.diagnostics.possibly_suboptimal and lp.diagnostics.certificate == "none"
    assert lp.status.startswith("possibly suboptimal")
    d = auto.diagnostics
    assert (d.program, d.certificate, d.solves) == ("socp", "cone program", 2)
    assert d.fallback and "cone program was solved" in auto.status
    assert not d.possibly_suboptimal
    assert abs(_rel(auto, bdg)) <= AGREE
    assert auto.LimitUse().max() <= 1 + 1e-9


def test_moving_ends_speed_bounds_and_holding_inside_intervals(shipped):
    """Moving ends (the ends' speeds fixed, no rescale), a first-order bound,
    and the default re-planning that holds the limits inside the intervals."""
    ref = shipped["reference"]
    moving = dataclasses.replace(ref, start_speed=0.05, end_speed=0.03)
    bdg, lp = PlanBdg(moving, hold_inside_intervals=False), _grid(moving, program="lp")
    _check_lp_plan(lp)
    assert lp.sdot[0] == pytest.approx(0.05) and lp.sdot[-1] == pytest.approx(0.03)
    assert abs(_rel(lp, bdg)) <= AGREE
    dyn = ref.dynamics
    cap = 0.8 * float(np.max(PlanBdg(ref).sdot))
    bounded = dataclasses.replace(ref, dynamics=dyn.WithSpeedBounds(
        SpeedBounds(np.full((dyn.num_points, 1), cap), ["cap"])))
    bdg, lp = PlanBdg(bounded, hold_inside_intervals=False), _grid(bounded, program="lp")
    _check_lp_plan(lp)
    assert lp.diagnostics.speed_bounded and lp.sdot.max() <= cap * (1 + 1e-12)
    assert abs(_rel(lp, bdg)) <= AGREE
    held = PlanConvex(ref, program="auto")
    assert held.IntervalPeakUse().max() <= 1 + 1e-9
    assert abs(held.duration / PlanBdg(ref).duration - 1) <= AGREE


def test_the_lp_refuses_what_the_cone_program_refuses(shipped, robot):
    ref = shipped["reference"]
    with pytest.raises(ConfigError, match="unknown convex program"):
        PlanConvex(ref, program="milp")
    with pytest.raises(ConfigError, match="unknown solver"):
        PlanConvex(ref, program="lp", solver="Nope")
    dyn = ref.dynamics
    sloped = dataclasses.replace(ref, dynamics=dataclasses.replace(
        dyn, upper_slope=-0.1 * np.abs(dyn.upper), lower_slope=0.1 * np.abs(dyn.upper)))
    for program in convex.PROGRAMS:
        with pytest.raises(ConfigError, match="position-dependent limits only"):
            PlanConvex(sloped, program=program)
    fast = dataclasses.replace(ref, start_speed=10.0)
    messages = []
    for program in convex.PROGRAMS:
        with pytest.raises(InfeasibleError, match="above the Limit Curve") as e:
            PlanConvex(fast, program=program)
        messages.append(str(e.value))
    assert len(set(messages)) == 1
    # A 1 mm line on 1000 grid points (as tests/test_bad_inputs.py refuses it).
    tiny = MakePathProblem(robot, LinePath([2.0, 0.5, -0.6], [2.001, 0.5, -0.6]), 1000)
    for program in convex.PROGRAMS:
        with pytest.raises(ConfigError, match="too fine for the cone program"):
            PlanConvex(tiny, program=program, hold_inside_intervals=False)
