"""Smooth plans under third-order limits (`spacebot.planning.smooth`): every
rate row and every second-order limit held, the bang-bang limit, a whole
nonlinear program (SNOPT) on the same problem, the rates' discretisation
against a closed form, and check's report of them."""

import dataclasses

import numpy as np
import pytest
import test_campaign as campaign
from pydrake.trajectories import PiecewisePolynomial

from spacebot.analysis.check import CheckMotion
from spacebot.config.files import MODELS_DIR
from spacebot.core.errors import ConfigError, InfeasibleError, SpacebotError
from spacebot.dynamics.rates import ALL_RATES, MakeRateRows, RateLimits
from spacebot.planning import LoadTask, PlanPath
from spacebot.planning.smooth import PlanSmooth
from spacebot.planning.smooth_nlp import PlanSmoothNlp

REFERENCE = MODELS_DIR / "tasks" / "reference.yaml"


def _with(problem, **limits):
    return dataclasses.replace(problem, rate_limits=RateLimits(**limits))


@pytest.fixture(scope="module")
def reference(robot):
    return LoadTask(REFERENCE, 300, robot=robot)


def _check_plan(plan):
    """Every rate row within its limit at every junction, every second-order
    limit inside every interval."""
    rates = plan.problem.RateRows()
    assert rates.Use(plan.sdot**2).max() <= 1 + 1e-6
    assert plan.IntervalPeakUse().max() <= 1 + 1e-9
    assert plan.LimitUse().max() <= 1 + 1e-9


@pytest.mark.parametrize("limits", [
    {"max_path_jerk": 10.0},
    {"max_joint_jerk_rad_s3": 5.0},
    {"max_torque_rate_Nm_s": 20.0},
    {"max_path_jerk": 30.0, "max_joint_jerk_rad_s3": 20.0, "max_torque_rate_Nm_s": 50.0},
], ids=["path-jerk", "joint-jerk", "torque-rate", "all-three"])
def test_smooth_plan_holds_every_limit_and_binds_its_own(reference, limits):
    plan = PlanPath(_with(reference, **limits))
    assert plan.method == "smooth"
    _check_plan(plan)
    # The third-order limit binds somewhere (else the plan would be bang-bang).
    use = plan.problem.RateRows().Use(plan.sdot**2)
    assert use.max() >= 1 - 1e-6
    bang = PlanPath(reference)
    assert plan.duration > bang.duration * (1 + 1e-3)
    # Its summary reports the same use, and its jerk is far below bang-bang's.
    summary = plan.Summary()
    assert max(summary["peak_rate_use"].values()) == pytest.approx(use.max(), rel=1e-12)
    assert bang.Summary()["peak_path_jerk"] > 10 * summary["peak_path_jerk"]


def test_the_time_tends_to_the_bang_bang_time(reference):
    bang = PlanPath(reference, "convex")
    times = [PlanPath(_with(reference, max_path_jerk=J)).duration
             for J in (3.0, 30.0, 300.0, 3e3, 3e5)]
    assert all(a > b for a, b in zip(times, times[1:])), times
    assert times[0] > bang.duration * 1.2
    # The largest bound leaves the bang-bang plan feasible: its time.
    assert times[-1] == pytest.approx(bang.duration, rel=1e-9)


def test_snopt_on_the_whole_problem_agrees_on_the_reference_task(reference):
    problem = _with(reference, max_path_jerk=10.0, max_torque_rate_Nm_s=40.0)
    scp = PlanSmooth(problem, hold_inside_intervals=False)
    nlp = PlanSmoothNlp(problem, "snopt")
    assert nlp.diagnostics.peak_rate_use <= 1 + 1e-6
    # The same discrete problem: the same local optimum, well within 2 %.
    assert scp.duration <= nlp.duration * 1.02
    assert scp.duration == pytest.approx(nlp.duration, rel=1e-6)


def test_snopt_agrees_on_ten_seeded_random_tasks(robot, workspace):
    done, seed = [], 0
    while len(done) < 10:
        seed += 1
        rng = np.random.default_rng(1000 + seed)
        try:
            problem = LoadTask(campaign.RandomTask(seed, *workspace), 150, robot=robot)
            bang = PlanPath(problem, "convex")
        except SpacebotError:
            continue  # refused tasks (singular, unreachable) are campaign's business
        rates = bang.RateSummary()
        # A bound between 2 % and 30 % of the bang-bang plan's peak: it binds.
        kind = ("max_path_jerk", "max_joint_jerk_rad_s3", "max_torque_rate_Nm_s")[
            rng.integers(3)]
        peak = {"max_path_jerk": rates["peak_path_jerk"],
                "max_joint_jerk_rad_s3": max(rates["peak_joint_jerk_rad_s3"]),
                "max_torque_rate_Nm_s": max(rates["peak_torque_rate_Nm_s"])}[kind]
        limited = _with(problem, **{kind: float(peak * rng.uniform(0.02, 0.3))})
        scp = PlanSmooth(limited, hold_inside_intervals=False)
        nlp = PlanSmoothNlp(limited, "snopt")
        assert limited.RateRows().Use(scp.sdot**2).max() <= 1 + 1e-6
        assert scp.duration > bang.duration
        assert scp.duration <= nlp.duration * 1.02, (seed, kind)
        done.append((seed, kind, scp.duration / nlp.duration - 1))
    print("SCP vs SNOPT:", [(s, k, f"{r:+.1e}") for s, k, r in done])


def test_the_rates_tend_to_a_quintic_timing_laws_jerk(reference):
    # S(t) = L (10 u^3 - 15 u^4 + 6 u^5), u = t / T: S'' = 0 at both ends,
    # path jerk L (60 - 360 u + 360 u^2) / T^3.  Away from the ends the grid's
    # rates are the time derivatives (the ends' are conservative: a start
    # like t^3 reads 2.25 times its jerk there, rates.py's text).
    L, T = reference.dynamics.length, 6.0
    t = np.linspace(0.0, T, 6001)
    u = t / T
    S = L * (10 * u**3 - 15 * u**4 + 6 * u**5)
    Sdot = L * (30 * u**2 - 60 * u**3 + 30 * u**4) / T
    s_grid = reference.s
    rows = MakeRateRows(reference.dynamics, ALL_RATES, reference.robot.motor_names)
    rates = rows.Rates(np.interp(s_grid, S, Sdot**2))
    t_at = np.interp(s_grid, S, t)
    inner = (s_grid > 0.05 * L) & (s_grid < 0.95 * L)
    u_at = t_at[inner] / T
    jerk = L * (60 - 360 * u_at + 360 * u_at**2) / T**3
    np.testing.assert_allclose(rates[inner, 0], jerk, atol=0.01 * np.abs(jerk).max())
    # Each joint's jerk against the third differences of q(t).
    q = reference.KinematicsAt(S).q
    dt = t[1] - t[0]
    q3 = np.diff(q, 3, axis=0) / dt**3
    t3 = t[:-3] + 1.5 * dt
    for i in range(q.shape[1]):
        expected = np.interp(t_at[inner], t3, q3[:, i])
        np.testing.assert_allclose(rates[inner, 1 + i], expected,
                                   atol=0.02 * np.abs(expected).max())
    # check reports them for any motion: a timing law S(t).
    motion = PiecewisePolynomial.CubicShapePreserving(t[::10], S[None, ::10], True)
    result = CheckMotion(reference, motion, compute_optimal=False)
    assert result.rates["peak_path_jerk"] <= 2.25 * 60 * L / T**3 * 1.02
    assert result.rates["peak_rate_use"] is None


def test_check_reports_a_bang_bang_motion_over_a_jerk_limit(reference):
    bang = PlanPath(reference)
    limited = _with(reference, max_path_jerk=10.0)
    result = CheckMotion(limited, bang, compute_optimal=False)
    assert result.rate_violation.startswith("path jerk at")
    assert result.status.startswith("third-order limit exceeded")
    # Slowed by c the rates fall as 1 / c^3: the slow-down that fits them.
    use = result.rates["peak_rate_use"]["path jerk"]
    assert result.time_scale_limit == "path jerk"
    assert result.min_time_scale == pytest.approx(use ** (1 / 3), rel=1e-6)
    scaled = CheckMotion(limited, result.scaled_motion, compute_optimal=False)
    assert scaled.rate_violation is None
    smooth = PlanPath(limited)
    assert CheckMotion(limited, smooth, compute_optimal=False).rate_violation is None


def test_a_time_optimal_method_is_refused_with_third_order_limits(reference):
    with pytest.raises(ConfigError, match="method bdg cannot hold"):
        PlanPath(_with(reference, max_path_jerk=10.0), "bdg")


def test_a_jerk_limit_too_small_for_the_end_speeds_is_refused(reference):
    moving = dataclasses.replace(_with(reference, max_path_jerk=0.01), start_speed=0.5)
    with pytest.raises(InfeasibleError, match="too small for the path's end conditions"):
        PlanPath(moving)


def test_a_start_state_too_fast_for_the_jerk_limit_is_refused_not_braked(reference):
    from spacebot.planning.resume import PlanFromState

    tiny = _with(reference, max_path_jerk=1e-5)
    with pytest.raises(InfeasibleError, match="too small for the path's end conditions"):
        PlanFromState(tiny, 0.5, 0.05, PlanSmooth)


def test_a_moving_start_plans_from_the_elastic_rounds(reference):
    moving = dataclasses.replace(_with(reference, max_path_jerk=20.0), start_speed=0.3)
    plan = PlanPath(moving)
    assert plan.sdot[0] == pytest.approx(0.3)
    assert "elastic" in plan.status
    _check_plan(plan)
