"""A jet failing in flight, and the rest replanned (`spacebot.analysis.in_flight`).

On the 16-jet reference plan: a jet stuck off mid-motion, replanned, completes
the path, no sooner than the plan with no failure and reported beside a plan
made knowing the failure from the start; the base's disturbance and the path
error, with and without the (sampled) base hold, are far smaller than flying
the old plan on with the jet gone.  Every single stuck-open jet of the 16 is
countered by the rest (a plan knowing it from the start exists, its jets
cancelling the stuck one's wrench at rest), and on the paper's six each is
refused, naming the wrench the rest cannot make.  The simulated failure
itself is checked against an independent one: a jet failed at t = 0 flies as
a silent jet (`SimulationOptions.silent_jets`, a Propeller of no thrust).
"""

from __future__ import annotations

import numpy as np
import pytest

from spacebot.analysis.in_flight import (
    CheckJetFailure,
    FlyWithJetFailure,
    JetFailure,
)
from spacebot.config.files import MODELS_DIR
from spacebot.core.errors import ConfigError
from spacebot.planning import LoadTask, PlanBdg, PlanPath
from spacebot.simulation.options import VariantOptions
from spacebot.simulation.run import Simulate

RCS16 = MODELS_DIR / "tasks" / "reference_rcs16.yaml"
REFERENCE = MODELS_DIR / "tasks" / "reference.yaml"


@pytest.fixture(scope="module")
def plan16():
    return PlanPath(LoadTask(RCS16), "bdg")


def _options(problem, hold):
    # The base hold as a flight computer runs it: sampled at 50 Hz.
    return VariantOptions("nominal", problem.actuation, attitude_control=hold,
                          control_period_s=0.02 if hold else None)


@pytest.fixture(scope="module")
def flights(plan16):
    failure = JetFailure(("A_px",), 0.5, "off")
    out = {}
    for hold in (False, True):
        for replan in (True, False):
            out[hold, replan] = FlyWithJetFailure(plan16, failure, "nominal",
                                                  _options(plan16.problem, hold), replan)
    return out


def test_a_jet_stuck_off_is_replanned_and_completes(flights, plan16):
    flight = flights[False, True]
    summary = flight.Summary()
    # The first grid time at or after detection (t = 0.52 s).
    k = flight.replanning.index
    assert plan16.t[k - 1] < 0.52 <= plan16.t[k] == summary["replanned_at_s"]
    assert summary["replan_compute_s"] > 0
    assert flight.completion_time_s >= plan16.duration - 1e-9
    assert summary["known_failure_time_s"] is not None  # measured 1.648 s
    # Replanned, the motion ends on the path's end, at rest, on time.
    result = flight.result
    assert result.plan_duration_s == pytest.approx(flight.completion_time_s, rel=1e-12)
    assert result.max_path_error_m < 1e-5  # measured 9.8e-7 m
    assert result.max_base_displacement_m < 1e-6  # measured 9.2e-8 m


@pytest.mark.parametrize("hold", [False, True])
def test_replanning_beats_flying_the_old_plan_on(flights, hold):
    replanned, flown_on = flights[hold, True], flights[hold, False]
    for metric in ("max_base_displacement_m", "max_base_rotation_rad",
                   "max_path_error_m"):
        ours, theirs = getattr(replanned.result, metric), getattr(flown_on.result, metric)
        assert ours < 0.01 * theirs, (metric, ours, theirs)  # measured 1e-5 .. 1e-6 of it
    assert flown_on.Summary()["replanned_at_s"] is None


def test_a_failure_at_the_start_flies_as_a_silent_jet(plan16):
    """Stuck off from t = 0, never replanned: the same flight as the jet
    silenced in the simulated plant (another mechanism: its Propeller's
    thrust ratio zero)."""
    gate = FlyWithJetFailure(plan16, JetFailure(("B_pt",), 0.0, "off"), "nominal",
                             replan=False).result
    silent = Simulate(plan16, "nominal", VariantOptions("nominal", silent_jets=("B_pt",)))
    np.testing.assert_allclose(gate.base_position[-1], silent.base_position[-1], atol=1e-9)
    assert gate.max_base_rotation_rad == pytest.approx(silent.max_base_rotation_rad,
                                                       rel=1e-6)


def test_every_stuck_open_jet_of_the_16_is_countered():
    problem = LoadTask(RCS16, 200)
    for name in problem.dynamics.jets.names:
        stuck = problem.WithStuckJets([name])
        jets = stuck.dynamics.jets
        at_rest = jets.Allocate(np.zeros((1, 6)))[0]
        np.testing.assert_allclose(jets.allocation @ at_rest, 0.0, atol=1e-9)
        assert at_rest[list(jets.names).index(name)] == pytest.approx(22.0)
        plan = PlanBdg(stuck)
        assert plan.duration >= PlanBdg(problem).duration - 1e-9
        forces = plan.JetForcesAtIntervalEnds()
        assert np.all(forces[..., list(jets.names).index(name)] == pytest.approx(22.0))


def test_a_stuck_open_jet_on_a_linear_layout_is_countered():
    """Seven seeded two-way jets, one stuck open: the six that remain have a
    unique (linear) allocation, which must make the wrench less the stuck
    jet's own."""
    from spacebot.system.jets import JetSet

    rng = np.random.default_rng(7)
    A = rng.normal(size=(6, 7))
    limit = np.array([1.0] * 6 + [0.05])  # a small jet the others can counter
    jets = JetSet(names=tuple(f"j{i}" for i in range(7)), allocation=A,
                  lower=-limit, upper=limit, isp_s=np.full(7, np.nan),
                  min_on_time_s=np.zeros(7)).WithStuck(["j6"])
    assert jets.linear_allocation
    W = rng.normal(size=(5, 6)) * 0.01
    F = jets.Allocate(W)
    np.testing.assert_allclose(F @ A.T, W, atol=1e-12)
    np.testing.assert_array_equal(F[:, 6], 0.05)


def test_a_stuck_open_jet_with_a_margin_is_refused():
    problem = LoadTask(RCS16, 200).WithMargin(0.1)
    with pytest.raises(ConfigError, match="not planned with a control margin"):
        problem.WithStuckJets(["A_px"])


def test_a_stuck_open_jet_of_the_papers_six_is_refused_naming_the_wrench():
    problem = LoadTask(REFERENCE, 200)
    for name in problem.dynamics.jets.names:
        with pytest.raises(ConfigError, match=f"with {name} stuck open.*no wrench along"):
            problem.WithStuckJets([name])


def test_a_stuck_open_jet_in_flight_is_countered_after_replanning(plan16):
    flight = FlyWithJetFailure(plan16, JetFailure(("A_px",), 0.5, "on"), "nominal")
    flown_on = FlyWithJetFailure(plan16, JetFailure(("A_px",), 0.5, "on"), "nominal",
                                 replan=False)
    # It brakes (the rest cannot hold the speed with A_px pushing), says so,
    # and ends within the limits (its jets saturating while it brakes over
    # them); measured: the base moves 0.093x and turns 0.24x as much as flown
    # on (2.0 cm against 21 cm, 0.041 against 0.17 rad).
    assert flight.replanning.rest.status.startswith("braked from")
    ours, theirs = flight.result, flown_on.result
    assert ours.max_base_displacement_m < 0.15 * theirs.max_base_displacement_m
    assert ours.max_base_rotation_rad < 0.35 * theirs.max_base_rotation_rad


@pytest.mark.parametrize("failure, words", [
    (JetFailure(("nope",), 0.5), "no jet named 'nope'"),
    (JetFailure(("A_px",), -0.1), "--at must be a time within the plan"),
    (JetFailure(("A_px",), 99.0), "--at must be a time within the plan"),
    (JetFailure(("A_px",), 0.5, "sideways"), "--stuck must be one of off, on"),
    (JetFailure(("A_px",), 0.5, "off", -0.01), "--detection-delay must be >= 0"),
])
def test_bad_failures_are_refused(plan16, failure, words):
    with pytest.raises(ConfigError, match=words):
        CheckJetFailure(plan16, failure)


def test_an_already_failed_jet_is_refused():
    plan = PlanBdg(LoadTask(RCS16, 200, failed_jets=("A_px",)))
    with pytest.raises(ConfigError, match="jet A_px has already failed"):
        CheckJetFailure(plan, JetFailure(("A_px",), 0.5))
