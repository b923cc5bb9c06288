"""A real reaction control system: the shipped 16-jet one-way layout and the
paper's system as 12 one-way jets, planned, allocated, simulated, failed and
flown on/off.

Independent derivations: the other planner, the paper's six-jet plan, the
trapezoid integral of the logged jet forces, each layout's own limits.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from spacebot.config.files import MODELS_DIR
from spacebot.planning import LoadTask, PlanBdg, PlanConvex
from spacebot.simulation.options import VariantOptions
from spacebot.simulation.run import Simulate
from spacebot.system.model import MakeSpaceRobot

RCS16 = MODELS_DIR / "rcs16_one_way.yaml"
TWELVE = MODELS_DIR / "paper_system_12_one_way.yaml"
REFERENCE = MODELS_DIR / "tasks" / "reference.yaml"
REFERENCE_RCS16 = MODELS_DIR / "tasks" / "reference_rcs16.yaml"


@pytest.fixture(scope="module")
def rcs16():
    return MakeSpaceRobot(RCS16)


@pytest.fixture(scope="module")
def plan16(rcs16):
    return PlanBdg(LoadTask(REFERENCE, 1000, robot=rcs16))


def test_the_layout_is_redundant_one_way_and_sourced(rcs16):
    jets = rcs16.jets
    assert jets.num_jets == 16 and np.all(jets.one_way)
    assert np.all(jets.upper == 22.0) and np.all(jets.isp_s == 229.5)
    assert np.all(jets.min_on_time_s == 0.02)
    assert "MONARC-22-6" in RCS16.read_text()


def test_both_planners_agree_on_the_redundant_layout(rcs16):
    problem = LoadTask(REFERENCE, 300, robot=rcs16)
    bdg, convex = PlanBdg(problem), PlanConvex(problem)
    assert convex.duration == pytest.approx(bdg.duration, rel=2e-3)
    assert bdg.diagnostics.active_rows < problem.dynamics.jets.Facets().num_rows


def test_min_propellant_feedforward_holds_every_jet_the_pseudo_inverse_does_not(
        plan16):
    jets = plan16.problem.dynamics.jets
    F = plan16.JetForcesAtIntervalEnds()
    assert F.min() >= 0.0 and F.max() <= 22.0
    # The same wrenches by the pseudo-inverse: jets pulled (negative force)
    # and some pushed past 22 N or pulled by more than 1 N.
    values, _ = plan16.IntervalForces()
    W = values[:, [0, 3], :6].reshape(-1, 6)
    np.testing.assert_allclose(jets.allocation @ F.reshape(-1, 16).T, W.T,
                               atol=1e-9 * np.abs(W).max())
    P = jets.PseudoInverseForces(W)
    assert P.min() < -10.0  # measured: -16.5 N of a 0..22 N jet


def test_nominal_simulation_holds_the_base_and_counts_the_propellant(plan16):
    # Logged at least every 0.2 ms: the minimum-propellant forces switch between jets
    # within milliseconds.
    result = Simulate(plan16, "nominal", VariantOptions("nominal", log_period_s=2e-4))
    assert result.max_base_displacement_m <= 1e-6
    assert result.max_base_rotation_rad <= 5e-6
    assert result.max_jet_demand_over_capability <= 1 + 1e-9
    # The diagram's integral of |F| against the trapezoid on the logged forces.
    logged = np.trapezoid(np.abs(result.jet_applied), result.t, axis=0)
    # (Per jet the trapezoid is coarser: the forces jump at every grid time.)
    assert result.total_impulse_Ns == pytest.approx(logged.sum(), rel=1e-4)
    planned = plan16.Propellant()
    np.testing.assert_allclose(result.jet_impulse_Ns, planned["impulse_per_jet_Ns"],
                               rtol=1e-4)
    assert result.total_impulse_Ns == pytest.approx(planned["total_impulse_Ns"],
                                                    rel=1e-4)
    assert result.propellant_kg == pytest.approx(
        result.total_impulse_Ns / (229.5 * 9.80665), rel=1e-12)


def test_on_off_flight_delivers_each_jets_planned_impulse(rcs16):
    """Each period requests the plan's impulse over it: at any control rate
    every jet delivers its planned impulse (the closed-form integral of its
    allocated force) within one minimum impulse bit (22 N x 20 ms), the
    sigma-delta's carried remainder.  (Sampling the force at the period's
    start instead missed up to a period's change of it: measured 41 mm of
    base drift at 5 Hz, 9.3 mm now.)"""
    plan = PlanBdg(LoadTask(REFERENCE, 400, robot=rcs16))
    planned = np.array(plan.Propellant()["impulse_per_jet_Ns"])
    for hz in (5.0, 50.0):
        result = Simulate(plan, "pwm", VariantOptions("pwm", pwm_hz=hz))
        error = np.abs(result.jet_impulse_Ns - planned)
        assert error.max() <= 22.0 * 0.020 + 1e-6, (hz, error)  # measured 0.29, 0.39


def test_every_single_jet_failure_plans_and_is_no_faster(rcs16):
    problem = LoadTask(REFERENCE, 200, robot=rcs16)
    nominal = PlanBdg(problem).duration
    for name in problem.dynamics.jets.names:
        failed = problem.WithFailedJets([name])
        plan = PlanBdg(failed)
        assert plan.duration >= nominal * (1 - 1e-9), name
        assert plan.PeakJetForces()[list(failed.dynamics.jets.names).index(name)] == 0


def test_twelve_one_way_jets_burn_the_papers_propellant():
    paper = PlanBdg(LoadTask(REFERENCE, 400))
    twelve = PlanBdg(LoadTask(REFERENCE, 400, robot=MakeSpaceRobot(TWELVE)))
    assert twelve.duration == pytest.approx(paper.duration, rel=1e-9)
    assert twelve.Propellant()["total_impulse_Ns"] == pytest.approx(
        paper.Propellant()["total_impulse_Ns"], rel=1e-5)


def test_sizing_on_the_redundant_layout(rcs16):
    """The cone program and the bisection on switching points find the same
    smallest thruster force for the redundant layout, and with it the task
    takes its required time."""
    from spacebot import sizing

    problem = LoadTask(REFERENCE, 200, robot=rcs16)
    T = 1.2 * PlanBdg(problem, hold_inside_intervals=False).duration
    tasks = sizing.MakeSizingTasks([problem], T)
    cone = sizing.SizeLimit(tasks, sizing.JET, method="convex").value
    bisection = sizing.SizeLimit(tasks, sizing.JET, method="bisection").value
    assert cone == pytest.approx(bisection, rel=1e-4)
    assert cone < 22.0
    assert sizing.MinimumTime(problem, jet_force_N=cone) == pytest.approx(T, rel=1e-4)


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "spacebot", *args],
                          capture_output=True, text=True, check=False)


def test_cli_plan_reports_propellant_per_jet_and_failed_jets():
    out = _cli("plan", str(REFERENCE_RCS16), "--grid-points", "200", "--json",
               "--failed-jets", "A_px")
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    assert len(summary["peak_jet_force_N"]) == 16
    assert summary["peak_jet_force_N"][0] == 0.0
    assert summary["failed_jets"] == ["A_px"]
    assert summary["propellant_kg"] == pytest.approx(
        summary["total_impulse_Ns"] / (229.5 * 9.80665), rel=1e-12)


def test_dropping_the_jets_drops_their_facet_check(rcs16):
    """Unlimited jets (sizing's floor time) are not brought back by the check
    of every facet: the time is the motors' alone, faster than with jets."""
    from spacebot import sizing

    problem = LoadTask(REFERENCE, 200, robot=rcs16)
    with_jets = PlanBdg(problem, hold_inside_intervals=False).duration
    floor = sizing.MinimumTime(problem, jet_force_N=float("inf"))
    assert floor < with_jets * 0.9


def test_block_screening_finds_every_near_facet(plan16):
    """The facet check screens blocks of consecutive wrenches by a ball
    around their centre: on the plan's own wrenches, on wrenches twice as
    large and on scattered ones (no block is small), it returns exactly the
    (sample, facet) pairs and uses that trying every pair in double
    precision does."""
    from spacebot.planning.active_rows import _NearFacetUse

    dyn = plan16.problem.dynamics
    facets = dyn.jets.Facets()
    a = plan16.sddot[:, None]
    W = (dyn.forces_m[:-1, :6] * a + dyn.forces_b[:-1, :6] * plan16.sdot[:-1, None] ** 2)
    rng = np.random.default_rng(8)
    scattered = rng.permutation(W, axis=0) * rng.uniform(0.5, 2.0, size=(len(W), 1))
    among = np.arange(facets.num_rows)
    for wrenches in (W, 2.0 * W, scattered, W[:37]):  # (37: a part block)
        value = wrenches @ facets.normals.T
        use = np.maximum(value / facets.upper, value / facets.lower)
        i, j = np.nonzero(use > 0.999)
        got_i, got_j, got_use = _NearFacetUse(wrenches, facets, among)
        np.testing.assert_array_equal(got_i, i)
        np.testing.assert_array_equal(got_j, j)
        np.testing.assert_allclose(got_use, use[i, j], rtol=1e-14)
        assert i.size > 0 or len(wrenches) == 37
