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
    rest = PlanFromState(failed, problem.s[k], plan.sdot[k])
    assert rest.duration >= plan.t[-1] - plan.t[k] - 1e-9


def test_a_state_above_the_limit_curve_brakes(reference):
    """Braking through the excess: refused with brake=False; braked, the
    excess reported (the largest use of any limit, as computed from the
    plan's own forces), the limits held again from the handover on, and from
    the handover state the rest plans within the limits on its own, in the
    same time (Bellman)."""
    problem, bdg, _ = reference
    k, v0 = 300, 3.0 * bdg.sdot[300]
    with pytest.raises(InfeasibleError, match="above the Limit Curve there"):
        PlanFromState(problem, problem.s[k], v0, brake=False)
    plan = PlanFromState(problem, problem.s[k], v0)
    assert plan.sdot[0] == pytest.approx(v0) and plan.sdot[-1] == 0.0
    assert plan.status.startswith("braked from")
    overload = plan.diagnostics.braking_overload
    assert overload > 1.0
    dyn = plan.problem.dynamics  # both ends of every interval
    use = np.maximum(dyn.LimitUse(plan.sdot, plan.sddot_at_grid).max(axis=1),
                     dyn.LimitUse(plan.sdot, plan.sddot_before_grid).max(axis=1))
    assert use.max() == pytest.approx(overload, rel=1e-9)
    over = np.flatnonzero(use > 1 + 1e-6)
    handover = over[-1] + 1
    assert plan.sdot[handover] < v0  # slowed (at first S'' may have to rise:
    # the lowest S'' the overloaded limits allow is positive there)
    rest = PlanFromState(plan.problem, plan.s[handover], plan.sdot[handover], brake=False)
    assert rest.duration == pytest.approx(plan.t[-1] - plan.t[handover], rel=1e-6)
    # The feedforward exists: the jets saturate where the plan is over.
    assert np.all(np.isfinite(plan.PeakJetForces()))


def test_random_jet_losses_mid_path_brake_or_plan():
    """Seeded: a random jet of the 16 lost at a random point of the
    reference plan, the rest planned from the plan's state there: it brakes
    (then holds the limits) or plans outright, and never crashes."""
    problem = LoadTask(RCS16, 400)
    plan = PlanBdg(problem)
    rng = np.random.default_rng(31)
    braked = 0
    for _ in range(8):
        name = str(rng.choice(problem.dynamics.jets.names))
        k = int(rng.integers(1, len(plan.s) - 2))
        rest = PlanFromState(problem.WithFailedJets([name]), plan.s[k], plan.sdot[k])
        assert rest.sdot[0] == pytest.approx(plan.sdot[k]) and rest.sdot[-1] == 0.0
        if rest.diagnostics.braking_overload is not None:
            braked += 1
            assert rest.status.startswith("braked from")
        use = rest.problem.dynamics.LimitUse(rest.sdot, rest.sddot_at_grid).max(axis=1)
        last_over = np.flatnonzero(use > 1 + 1e-6)
        if last_over.size:  # only while braking, and within its overload
            assert rest.diagnostics.braking_overload is not None
            assert use.max() <= rest.diagnostics.braking_overload * (1 + 1e-9)
    assert braked >= 1  # measured: 3 of 8


@pytest.mark.parametrize("s0, v0, words", [(-0.1, 0.0, "start-at S0"),
                                            (10.0, 0.0, "within the path"),
                                            (1.0, -0.5, "start speed")])
def test_a_state_outside_the_path_is_refused(reference, s0, v0, words):
    problem, _, _ = reference
    with pytest.raises(ConfigError, match=words):
        PlanFromState(problem, s0, v0)
