"""The rest of a path planned from any state (`spacebot.planning.resume`).

Bellman's principle is the independent check: from a state on a time-optimal
profile, with nothing changed, the time-optimal rest is the rest of that plan.
"""

from __future__ import annotations

import numpy as np
import pytest

from spacebot.config.files import resolve_url
from spacebot.core.errors import ConfigError, InfeasibleError
from spacebot.planning import PlanBdg, PlanConvex
from spacebot.planning.problem import LoadTask
from spacebot.planning.resume import PlanFromState, TailProblem

REFERENCE = resolve_url("package://spacebot/tasks/reference.yaml")
RCS16 = resolve_url("package://spacebot/tasks/reference_rcs16.yaml")


@pytest.fixture(scope="module")
def reference():
    problem = LoadTask(REFERENCE, 1000)
    return problem, PlanBdg(problem), PlanConvex(problem)


def test_bellman_from_random_states_on_the_optimal_profile(reference):
    problem, bdg, convex = reference
    for k in np.random.default_rng(11).integers(1, problem.dynamics.num_points - 2, 6):
        rest = PlanFromState(problem, problem.s[k], bdg.sdot[k])
        assert rest.duration == pytest.approx(bdg.t[-1] - bdg.t[k], abs=1e-9)
        np.testing.assert_allclose(rest.sdot, bdg.sdot[k:], rtol=0, atol=1e-9)
        rest = PlanFromState(problem, problem.s[k], convex.sdot[k], PlanConvex)
        assert rest.duration == pytest.approx(convex.t[-1] - convex.t[k], abs=1e-6)


def test_the_tail_reuses_the_grid_and_adds_an_off_grid_start(reference):
    problem, bdg, _ = reference
    tail = TailProblem(problem, problem.s[400], 0.3)
    np.testing.assert_array_equal(tail.s, problem.s[400:])
    np.testing.assert_array_equal(tail.dynamics.m, problem.dynamics.m[400:])
    np.testing.assert_array_equal(tail.dynamics.kinematics.q,
                                  problem.dynamics.kinematics.q[400:])
    s0 = 0.5 * (problem.s[400] + problem.s[401])
    v0 = float(np.interp(s0, bdg.s, bdg.sdot))
    rest = PlanFromState(problem, s0, v0)
    assert rest.s[0] == s0 and rest.sdot[0] == pytest.approx(v0)
    np.testing.assert_array_equal(rest.s[1:], problem.s[401:])
    # The rest's time is the plan's from there, to the grid's first order.
    remaining = bdg.t[-1] - np.interp(s0, bdg.s, bdg.t)
    assert rest.duration == pytest.approx(remaining, rel=2e-3)


def test_a_jet_lost_mid_path_slows_the_rest():
    problem = LoadTask(RCS16, 1000)
    plan = PlanBdg(problem)
    k = 350
    failed = problem.WithFailedJets([problem.dynamics.jets.names[0]])
    try:
        rest = PlanFromState(failed, problem.s[k], plan.sdot[k])
    except InfeasibleError as e:  # the rest cannot hold the speed there
        assert "above the Limit Curve" in str(e)
        rest = PlanFromState(failed, problem.s[k], 0.0)
    assert rest.duration >= plan.t[-1] - plan.t[k] - 1e-9


def test_a_state_above_the_limit_curve_is_refused(reference):
    problem, bdg, _ = reference
    with pytest.raises(InfeasibleError, match="above the Limit Curve there"):
        PlanFromState(problem, problem.s[300], 3.0 * bdg.sdot[300])


@pytest.mark.parametrize("s0, v0, words", [(-0.1, 0.0, "start-at S0"),
                                            (10.0, 0.0, "within the path"),
                                            (1.0, -0.5, "start speed")])
def test_a_state_outside_the_path_is_refused(reference, s0, v0, words):
    problem, _, _ = reference
    with pytest.raises(ConfigError, match=words):
        PlanFromState(problem, s0, v0)
