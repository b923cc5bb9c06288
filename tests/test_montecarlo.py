"""Control margins and Monte Carlo campaigns (spacebot.dynamics.margins,
spacebot.analysis.montecarlo), measured against closed forms and peer algorithms."""

import dataclasses
import json
import math

import numpy as np
import pytest
from scipy import stats

from spacebot import cli
from spacebot.analysis.montecarlo import (
    ClopperPearsonLower,
    DrawRunOptions,
    OrderStatisticIndex,
    RerunOne,
    RunMonteCarlo,
    RunSeed,
)
from spacebot.config.files import MODELS_DIR, REFERENCE_TASK_URL
from spacebot.config.studies import DispersionConfig, load_dispersion_config
from spacebot.config.task import load_task_config
from spacebot.core.errors import ConfigError
from spacebot.core.jobs import MakeProcessPool
from spacebot.path.curves import MakePath
from spacebot.planning import LoadTask, MakePathProblem, PlanBdg
from spacebot.simulation.base_hold import BaseHoldController, SampledBaseHoldController
from spacebot.simulation.options import SimulationOptions, VariantOptions
from spacebot.simulation.run import Simulate
from spacebot.sizing import JET, MakeSizingTasks, SizeLimit
from spacebot.system.model import MakeSpaceRobot

RCS16_TASK = "package://spacebot/tasks/reference_rcs16.yaml"
# Small campaigns on a coarse grid keep these tests to seconds a run.
GRID = 300


# --- the confidence bound and the order statistics ---------------------------


def test_clopper_pearson_known_values():
    """Hanson & Beard's success-only campaigns: 0 failures in 59 runs show
    95 % at 95 % confidence, in 852 runs 99.73 % at 90 %: (1 - C)^(1/n)."""
    assert ClopperPearsonLower(59, 59, 0.95) == pytest.approx(0.05 ** (1 / 59), rel=1e-15)
    assert 0.95 <= ClopperPearsonLower(59, 59, 0.95) < 0.9505
    assert 0.9973 <= ClopperPearsonLower(852, 852, 0.90) < 0.99731
    # 58 runs are too few for 95 % at 95 %.
    assert ClopperPearsonLower(58, 58, 0.95) < 0.95
    assert ClopperPearsonLower(0, 10, 0.9) == 0.0


def test_clopper_pearson_against_scipy():
    """On seeded random (k, n, C): the one-sided bound at C is the two-sided
    exact interval's lower end at 2C - 1 (scipy.stats.binomtest), and it is
    the p at which P(X >= k) = 1 - C (the definition, by the binomial tail),
    both to ~1e-12 (the beta quantile's rounding)."""
    rng = np.random.default_rng(18)
    for _ in range(40):
        n = int(rng.integers(1, 2000))
        k = int(rng.integers(1, n + 1))
        C = float(rng.uniform(0.55, 0.999))
        lower = ClopperPearsonLower(k, n, C)
        peer = stats.binomtest(k, n).proportion_ci(2 * C - 1, method="exact").low
        assert lower == pytest.approx(peer, rel=1e-9, abs=1e-12)
        assert stats.binom.sf(k - 1, n, lower) == pytest.approx(1 - C, rel=1e-7)


def test_order_statistic_bounds_the_quantile():
    """The chosen order statistic x_(j) bounds the p-quantile from above with
    the confidence it reports: counted on 4000 seeded samples of n uniform
    numbers (the p-quantile is p), within 4 binomial standard deviations."""
    j, c = OrderStatisticIndex(852, 0.9973, 0.9)
    assert j == 852 and c == pytest.approx(1 - 0.9973**852, rel=1e-12)
    rng = np.random.default_rng(7)
    for n, p, C in ((40, 0.5, 0.9), (100, 0.95, 0.9), (30, 0.9973, 0.9)):
        j, c = OrderStatisticIndex(n, p, C)
        assert c >= C or j == n
        samples = np.sort(rng.uniform(size=(4000, n)), axis=1)[:, j - 1]
        covered = np.mean(samples >= p)
        assert abs(covered - c) <= 4 * math.sqrt(c * (1 - c) / 4000) + 1e-3


def test_run_seeds_do_not_depend_on_each_other():
    seeds = [RunSeed(5, i) for i in range(1000)]
    assert len(set(seeds)) == 1000
    assert RunSeed(5, 17) == seeds[17] and RunSeed(6, 17) != seeds[17]


# --- margins ------------------------------------------------------------------


@pytest.fixture(scope="module")
def reference():
    return LoadTask(REFERENCE_TASK_URL, 1000)


def test_margin_scales_every_limit_and_the_time(reference):
    """With every force limit at (1 - R) the time-optimal plan is the same
    path at sqrt(1 - R) of the speed (S'' and S'^2 scale with the limits), so
    its time is T0 / sqrt(1 - R): to the planner's 1e-9.  Its peak jet forces
    and torques are (1 - R) of the unmargined plan's."""
    base = PlanBdg(reference)
    for R in (0.1, 0.2, 0.5):
        plan = PlanBdg(reference.WithMargin(R))
        assert plan.duration == pytest.approx(base.duration / math.sqrt(1 - R), rel=1e-9)
        np.testing.assert_allclose(plan.PeakJetForces(), (1 - R) * base.PeakJetForces(),
                                   rtol=1e-6, atol=1e-9)
        assert plan.Summary()["margin"] == R
        # Margins replace, they do not compound.
        assert reference.WithMargin(0.3).WithMargin(R).dynamics.upper == pytest.approx(
            reference.WithMargin(R).dynamics.upper)


def test_margin_on_a_redundant_layout_keeps_allocation_inside():
    """RCS-16 (one-way, redundant): the plan's allocated jet forces stay
    within (1 - R) of every jet's limit, and the simulation saturates at the
    full limits."""
    problem = LoadTask(RCS16_TASK, GRID)
    R = 0.25
    plan = PlanBdg(problem.WithMargin(R))
    full = problem.dynamics.jets
    F = plan.JetForcesAtIntervalEnds()
    assert np.all(F <= (1 - R) * full.upper + 1e-6)
    assert np.all(F >= (1 - R) * full.lower - 1e-6)
    assert plan.duration == pytest.approx(PlanBdg(problem).duration / math.sqrt(1 - R),
                                          rel=1e-6)
    result = Simulate(plan, "nominal", VariantOptions("nominal", hold_s=0.05))
    np.testing.assert_allclose(result.jet_upper_N, full.upper, rtol=1e-12)
    assert result.max_jet_demand_over_capability == pytest.approx(1 - R, abs=1e-3)


def test_margin_on_wheels_is_smaller_wheels_and_motors(tmp_path):
    """Wheels mode with a margin R plans as the same spacecraft with wheels
    of (1 - R) of the torque and of the momentum capacity and motors of
    (1 - R) of their torque, written as a system file: the same time to the
    planner's 1e-9, the momentum bound still binding.  The joints' speed
    limits are not feedback authority and stay."""
    R = 0.1
    task = MODELS_DIR / "tasks" / "reference_wheels_small.yaml"
    problem = LoadTask(task, GRID)
    margined = problem.WithMargin(R)
    names = problem.dynamics.speed_bounds.names
    wheel = [j for j, n in enumerate(names) if n.endswith(" momentum")]
    assert len(wheel) == 3 == len(names)
    v0, v1 = problem.dynamics.speed_bounds.v_max, margined.dynamics.speed_bounds.v_max
    np.testing.assert_allclose(v1, (1 - R) * v0, rtol=1e-15)
    limited = LoadTask(MODELS_DIR / "tasks" / "reference_speed_limited.yaml", GRID)
    assert limited.dynamics.speed_bounds.num_bounds > 0
    np.testing.assert_array_equal(limited.WithMargin(R).dynamics.speed_bounds.v_max,
                                  limited.dynamics.speed_bounds.v_max)
    text = (MODELS_DIR / "paper_system_wheels_small.yaml").read_text()
    text = text.replace("max_torque_Nm: 0.1,", f"max_torque_Nm: {0.1 * (1 - R)!r},")
    text = text.replace("max_momentum_Nms: 0.5,", f"max_momentum_Nms: {0.5 * (1 - R)!r},")
    system = tmp_path / "system.yaml"
    system.write_text(text)
    smaller = dataclasses.replace(load_task_config(task), system=str(system))
    robot = MakeSpaceRobot(system)
    path = MakePath(smaller.path)
    reference = MakePathProblem(robot, path, GRID, elbow_sign=smaller.elbow_sign,
                                motor_torque_Nm=15.0 * (1 - R), mode="wheels")
    plan, expected = PlanBdg(margined), PlanBdg(reference)
    assert "rw_z momentum" in plan.BindingLimits()
    assert plan.duration == pytest.approx(expected.duration, rel=1e-9)
    assert plan.duration > PlanBdg(problem).duration


def test_sizing_with_a_margin():
    """Size with a margin R = size the unmargined task with the other
    actuator at (1 - R) of its limit, then divide by (1 - R): the rows are
    linear in the limits.  The two are different cone programs (rows scaled
    differently), each solved to the solver's tolerance: they agree to 1.1e-5
    (measured), so 1e-4."""
    problem = LoadTask(MODELS_DIR / "tasks" / "line.yaml", 200)
    R = 0.2
    T = 1.3 * PlanBdg(problem).duration
    margined = SizeLimit(MakeSizingTasks([problem.WithMargin(R)], T), JET).value
    motor = problem.dynamics.upper[0, -1]
    plain = SizeLimit(MakeSizingTasks([problem], T), JET, other=(1 - R) * motor).value
    assert margined == pytest.approx(plain / (1 - R), rel=1e-4)


def test_bad_margins():
    problem = LoadTask(MODELS_DIR / "tasks" / "line.yaml", 100)
    for bad in (-0.1, 1.0, 2.0, float("nan"), "x"):
        with pytest.raises(ConfigError, match=r"\[0, 1\)"):
            problem.WithMargin(bad)


# --- the simulation's new dispersions -----------------------------------------


def test_sampled_controller_delays_and_holds():
    """With a delay of 2 periods, the command after the 3rd update is the
    continuous law's (`CalcBaseHoldWrench`, through the plant and Drake's
    AngleAxis) of the 1st measured state: the FIFO, and the attitude rebuilt
    from the measured rotation vector (Rodrigues), agree to rounding."""
    robot = MakeSpaceRobot()
    gains = (robot, np.array([1.0, 2.0, 3.0]), np.array([0.4, 0.5, 0.6]), 7.0, 8.0)
    from pydrake.math import RigidTransform, RollPitchYaw

    X_WB0 = RigidTransform()
    sampled = SampledBaseHoldController(*gains, X_WB0, period=0.01, delay_steps=2,
                                        duration=1.0)
    law = BaseHoldController(*gains, X_WB0)
    context = sampled.CreateDefaultContext()
    rng = np.random.default_rng(4)
    states = []
    for _ in range(3):
        X_WB = RigidTransform(RollPitchYaw(*(1e-2 * rng.normal(size=3))),
                              1e-2 * rng.normal(size=3))
        x = np.concatenate([robot.FullPositions(rng.normal(size=3), X_WB),
                            1e-2 * rng.normal(size=robot.plant.num_velocities())])
        states.append(x)
        sampled.get_input_port().FixValue(context, x)
        update = sampled.EvalUniquePeriodicDiscreteUpdate(context)
        context.SetDiscreteState(update.value())
    expected = robot.JetForcesFromBaseWrench(law.CalcBaseHoldWrench(states[0]))
    np.testing.assert_allclose(sampled.get_output_port().Eval(context), expected,
                               rtol=1e-9, atol=1e-12)


@pytest.fixture(scope="module")
def line_plan():
    return PlanBdg(LoadTask(MODELS_DIR / "tasks" / "line.yaml", GRID))


def test_all_jets_silent_is_jets_off(line_plan):
    """Jets that give no thrust unknown to the plan: with every jet silent
    the base moves exactly as with the feedforward off (to the integrator's
    accuracy)."""
    names = tuple(line_plan.problem.dynamics.jets.names)
    silent = Simulate(line_plan, "nominal", SimulationOptions(silent_jets=names))
    off = Simulate(line_plan, "jets-off")
    assert silent.max_base_displacement_m == pytest.approx(off.max_base_displacement_m,
                                                           rel=1e-5)
    assert silent.max_base_displacement_m > 1e-3


def test_sampled_hold_approaches_the_continuous_one(line_plan):
    """At 500 Hz without noise or delay the sampled base hold is the
    continuous one to a few per cent (zero-order hold: an error of order
    bandwidth x period = 0.8 %)."""
    continuous = Simulate(line_plan, "model-error")
    sampled = Simulate(line_plan, "model-error",
                       VariantOptions("model-error", control_period_s=0.002))
    assert sampled.max_base_displacement_m == pytest.approx(
        continuous.max_base_displacement_m, rel=0.05)
    assert sampled.max_base_rotation_rad == pytest.approx(
        continuous.max_base_rotation_rad, rel=0.05)


def test_com_offset_moves_the_simulated_centre_of_mass(line_plan):
    """A centre-of-mass offset of the spacecraft with the jets off: the base
    drifts otherwise than without it (the arm's reaction acts about another
    point), and the system's momentum stays zero (it starts at rest; the
    arm's own momenta are ~1 N s, the integrator's accuracy 1e-9)."""
    offset = SimulationOptions(jet_feedforward=False,
                               body_com_offsets_m={"spacecraft": [0.05, 0.0, 0.0]})
    with_offset = Simulate(line_plan, "jets-off", offset)
    plain = Simulate(line_plan, "jets-off")
    assert with_offset.max_base_displacement_m != pytest.approx(
        plain.max_base_displacement_m, rel=1e-4)
    drift = np.max(np.abs(with_offset.momentum - with_offset.momentum[0]))
    assert drift <= 1e-7
    with pytest.raises(ConfigError, match="unknown bodies"):
        Simulate(line_plan, "nominal",
                 SimulationOptions(body_com_offsets_m={"x": [0, 0, 0]}))


# --- dispersions --------------------------------------------------------------


def test_dispersion_file_documents_the_defaults():
    assert load_dispersion_config(MODELS_DIR / "dispersions.yaml") == DispersionConfig()


def test_draws_have_the_spreads(tmp_path):
    """2000 runs' draws: Gaussian spreads truncated at 3 sigma (standard
    deviation 0.9866 sigma), within 5 % (sampling error ~1.6 %); the failed
    jet at its probability; the delay uniform on whole periods."""
    d = dataclasses.replace(DispersionConfig(), failed_jet_probability=0.3)
    jets = [f"j{i}" for i in range(6)]
    draws = [DrawRunOptions(d, RunSeed(1, i), ["a", "b"], jets) for i in range(2000)]
    mass = np.array([o.body_mass_errors["a"] for o, _ in draws])
    thrust = np.array([o.jet_thrust_scales[2] for o, _ in draws]) - 1
    truncated_std = stats.truncnorm(-3, 3).std()
    assert np.std(mass) == pytest.approx(truncated_std * d.mass_fraction, rel=0.05)
    assert np.std(thrust) == pytest.approx(truncated_std * d.jet_thrust_fraction, rel=0.05)
    assert np.max(np.abs(mass)) <= 3 * d.mass_fraction
    failed = np.array([f for _, f in draws])
    assert np.mean(failed >= 0) == pytest.approx(0.3, abs=0.04)
    delays = np.array([o.sensor_delay_s for o, _ in draws]) / 0.01
    np.testing.assert_allclose(delays, np.round(delays), atol=1e-9)
    assert set(np.round(delays)) == {0.0, 1.0, 2.0}
    # Jets the plan already flies without are not drawn to fail; the other
    # draws are the same.
    known = [DrawRunOptions(d, RunSeed(1, i), ["a", "b"], jets, planned_failed=["j2"])
             for i in range(2000)]
    again = np.array([f for _, f in known])
    assert 2 not in again and np.array_equal(again >= 0, failed >= 0)
    assert all(o.jet_tilts_rad == p.jet_tilts_rad for (o, _), (p, _) in zip(known, draws))


# --- campaigns ----------------------------------------------------------------


def assert_same_runs(a, b):
    """The same runs bit for bit (nan, for no Isp, equal to nan)."""
    table = lambda r: np.array([dataclasses.astuple(x) for x in r.runs], dtype=float)  # noqa: E731
    np.testing.assert_array_equal(table(a), table(b))
    assert [x.seed for x in a.runs] == [x.seed for x in b.runs]


def _campaign(executor=None, runs=4, margin=0.0, **kwargs):
    return RunMonteCarlo(REFERENCE_TASK_URL, runs, seed=11, margin=margin,
                         executor=executor, grid_points=GRID, **kwargs)


@pytest.fixture(scope="module")
def serial():
    return _campaign()


def test_same_seed_same_aggregates_on_any_executor(serial):
    """1 worker (here), a pool of 2 processes and a Dask LocalCluster of 2
    worker processes: the same runs, bit for bit."""
    with MakeProcessPool(2) as pool:
        pooled = _campaign(pool)
    assert_same_runs(pooled, serial)
    assert json.dumps(pooled.Summary()) == json.dumps(serial.Summary())
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        dask = _campaign(client.get_executor())
    assert_same_runs(dask, serial)


def test_a_worst_seed_reruns_bit_for_bit(serial):
    worst = serial.worst
    spec = serial.spec
    again = RerunOne(spec, serial.Summary()["worst_seed"], index=worst.index)
    np.testing.assert_array_equal(np.array(dataclasses.astuple(again), dtype=float),
                                  np.array(dataclasses.astuple(worst), dtype=float))
    assert worst.requirement_use == max(r.requirement_use for r in serial.runs)


def test_summary_is_the_contract(serial, tmp_path):
    summary = serial.Summary()
    for key in ("runs", "seed", "margin", "plan_time_s", "success_rate",
                "success_lower_bound", "p50", "p95", "p9973", "worst_seed"):
        assert key in summary
    for key in ("p50", "p95", "p9973"):
        assert set(summary[key]) == {"max_base_displacement_m", "max_base_rotation_rad",
                                     "max_path_error_m"}
    n, k = summary["runs"], summary["successes"]
    assert summary["success_lower_bound"] == ClopperPearsonLower(k, n, 0.9)
    # 4 runs: P99.73 at 90 % needs more, so it is the largest run.
    assert summary["p9973"]["max_base_displacement_m"] == max(
        r.max_base_displacement_m for r in serial.runs)
    csv, js = serial.Save(tmp_path / "out")
    table = np.genfromtxt(csv, delimiter=",", names=True)
    np.testing.assert_array_equal(table["max_base_displacement_m"],
                                  serial.Column("max_base_displacement_m"))
    assert json.loads(js.read_text())["worst_seed"] == summary["worst_seed"]
    assert np.all(np.isnan(table["max_orientation_error_rad"]))  # a position path


def test_a_pose_path_campaign_judges_the_tool_orientation():
    """On the 7-DOF pose task each run also reports the tool's orientation
    error (the simulation's metric, re-run bit for bit) and is judged on it:
    with a requirement below every run's error no run succeeds, and the
    percentiles carry the metric."""
    from spacebot.analysis.montecarlo import POSE_METRIC

    task = MODELS_DIR / "tasks" / "arm7_pose.yaml"
    result = RunMonteCarlo(task, runs=2, seed=3, grid_points=200)
    errors = result.Column(POSE_METRIC)
    assert np.all(np.isfinite(errors)) and np.all(errors > 0)
    assert POSE_METRIC in result.Summary()["p50"]
    strict = dataclasses.replace(
        load_dispersion_config(), requirements=dataclasses.replace(
            load_dispersion_config().requirements,
            max_orientation_error_rad=0.5 * errors.min()))
    # Run 0 again (the same seed) judged against it: the same error, failed.
    judged = RunMonteCarlo(task, runs=1, seed=3, grid_points=200, dispersions=strict)
    assert judged.successes == 0
    assert judged.Column(POSE_METRIC)[0] == errors[0]


def test_margins_trade_time_for_displacement(tmp_path):
    """Margins 0, 0.1, 0.2 on the same dispersed plants (the same seed): the
    plan time rises as 1 / sqrt(1 - R) and the P99.73 base displacement falls
    (at R = 0 the jets saturate and the base hold has nothing left)."""
    with MakeProcessPool(2) as pool:
        results = [_campaign(pool, runs=4, margin=R) for R in (0.0, 0.1, 0.2)]
    times = [r.plan_time_s for r in results]
    assert times[0] < times[1] < times[2]
    p9973 = [r.Summary()["p9973"]["max_base_displacement_m"] for r in results]
    assert p9973[0] > p9973[1] > p9973[2]
    assert results[0].Column("saturation_time_s").max() > 0.5
    assert results[2].Column("saturation_time_s").max() < 0.1
    # The trade chart of the saved campaigns' summary.json files is the
    # chart of the results.
    from spacebot.cli.montecarlo import TradeChartMain as plot_main
    from spacebot.plots.montecarlo import MarginTrade

    files = [r.Save(tmp_path / f"m{i}")[1] for i, r in enumerate(results)]
    saved = [json.loads(f.read_text()) for f in files]
    for key, value in MarginTrade(results).items():
        np.testing.assert_array_equal(MarginTrade(saved[::-1])[key], value)
    assert plot_main([str(tmp_path / "trade"), *map(str, files)]) == 0
    assert (tmp_path / "trade.png").stat().st_size > 0


def test_cli_montecarlo_json_and_files(tmp_path, capsys):
    out = tmp_path / "campaign"
    code = cli.main(["montecarlo", str(MODELS_DIR / "tasks" / "reference.yaml"),
                     "--runs", "2", "--seed", "3", "--workers", "1", "--grid-points",
                     str(GRID), "--json", "--out", str(out), "--margin", "0.1"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    summary = json.loads(captured.out)
    assert summary["runs"] == 2 and summary["margin"] == 0.1
    assert "2/2" in captured.err  # the progress bar
    assert (out / "runs.csv").is_file() and (out / "summary.json").is_file()
    code = cli.main(["montecarlo", str(MODELS_DIR / "tasks" / "reference.yaml"),
                     "--seed", "3", "--grid-points", str(GRID), "--margin",
                     "0.1", "--rerun", str(summary["worst_seed"]), "--json"])
    rerun = json.loads(capsys.readouterr().out)
    assert rerun["seed"] == summary["worst_seed"]
    rows = np.genfromtxt(out / "runs.csv", delimiter=",", names=True)
    worst = rows[rows["seed"] == summary["worst_seed"]][0]
    assert rerun["max_base_displacement_m"] == worst["max_base_displacement_m"]


def test_an_interrupted_campaign_writes_nothing(tmp_path, monkeypatch, capsys):
    import spacebot.analysis.montecarlo as montecarlo

    def interrupt(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(montecarlo, "RunJobs", interrupt)
    out = tmp_path / "campaign"
    code = cli.main(["montecarlo", str(MODELS_DIR / "tasks" / "line.yaml"), "--runs", "3",
                     "--seed", "1", "--workers", "1", "--grid-points", "100", "--out",
                     str(out)])
    assert code == 130
    assert list(out.iterdir()) == []



@pytest.mark.long
def test_cli_campaign_in_fresh_pools_is_the_same(tmp_path, monkeypatch, capsys, serial):
    """The command line runs a campaign in chunks, each on a fresh pool of
    workers (pydrake leaks every simulated diagram): chunks of 2 runs on 2
    workers give the API's serial runs, bit for bit."""
    import spacebot.cli.montecarlo as montecarlo_cli

    monkeypatch.setattr(montecarlo_cli, "RECYCLE_RUNS", 1)
    out = tmp_path / "campaign"
    code = cli.main(["montecarlo", REFERENCE_TASK_URL, "--runs", str(serial.num_runs),
                     "--seed", str(serial.seed), "--workers", "2", "--grid-points",
                     str(GRID), "--json", "--no-progress", "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    rows = np.genfromtxt(out / "runs.csv", delimiter=",", names=True)
    expected = np.array([dataclasses.astuple(r) for r in serial.runs], dtype=float)
    np.testing.assert_array_equal(np.array(rows.tolist(), dtype=float), expected)


def test_joint_pd_reference_rests_after_a_plan_that_ends_moving():
    """A plan that ends at S' > 0: the joint PD's reference is q(t) during
    the plan (its trajectory, unchanged) and q(T) at rest after it."""
    from spacebot.simulation.controllers import HeldJointTrajectory

    problem = LoadTask(MODELS_DIR / "tasks" / "line.yaml", GRID)
    moving = MakePathProblem(problem.robot, problem.path, GRID,
                             elbow_sign=problem.elbow_sign, end_speed=0.2)
    plan = PlanBdg(moving)
    T = plan.duration
    assert np.linalg.norm(plan.JointTrajectory().EvalDerivative(T, 1)) > 0.05
    held = HeldJointTrajectory(plan)
    for t in (0.3 * T, 0.9 * T):
        np.testing.assert_array_equal(held.value(t), plan.JointTrajectory().value(t))
    for t in (T + 1e-3, T + 0.5, T + 5.0):
        np.testing.assert_array_equal(held.value(t), plan.JointTrajectory().value(T))
        np.testing.assert_array_equal(held.EvalDerivative(t, 1), np.zeros((3, 1)))


# --- a payload at the end effector --------------------------------------------

PAYLOAD = ("payload: {name: oru, mass_kg: 20.0, com_E_m: [0.1, 0.0, 0.0], "
           "inertia_kgm2: [0.5, 0.5, 0.5], shape: {box: [0.4, 0.3, 0.3]}}\n")


@pytest.fixture(scope="module")
def payload_task(tmp_path_factory):
    """The reference task holding a 20 kg payload (an 8.2 s plan)."""
    task = tmp_path_factory.mktemp("payload") / "payload.yaml"
    task.write_text((MODELS_DIR / "tasks" / "reference.yaml").read_text()
                    + "system: package://spacebot/paper_system.yaml\n" + PAYLOAD)
    return task


def test_payload_dispersion_keys(tmp_path):
    """The payload's spreads: documented defaults, read from a file, and a
    negative, non-finite or (mass) >= 1/3 spread refused, the key and value
    named."""
    d = DispersionConfig()
    assert (d.payload_mass_fraction, d.payload_com_m) == (0.03, 0.01)
    file = tmp_path / "dispersions.yaml"
    file.write_text("payload_mass_fraction: 0.05\npayload_com_m: 0.02\n")
    loaded = load_dispersion_config(file)
    assert (loaded.payload_mass_fraction, loaded.payload_com_m) == (0.05, 0.02)
    assert loaded.mass_fraction == d.mass_fraction
    for key, value, message in (
            ("payload_mass_fraction", "-0.01", ">= 0, got -0.01"),
            ("payload_mass_fraction", ".inf", ">= 0, got inf"),
            ("payload_mass_fraction", "0.34", "< 1/3.*got 0.34"),
            ("payload_com_m", "-0.5", ">= 0, got -0.5"),
            ("payload_com_m", ".nan", ">= 0, got nan")):
        file.write_text(f"{key}: {value}\n")
        match = f"dispersions.yaml: {key} must be .*{message}"
        with pytest.raises(ConfigError, match=match):
            load_dispersion_config(file)


def test_payload_draws_are_its_own():
    """The payload body is drawn from its own stream and spreads: every other
    body's, jet's and the delay's draws are those without it, bit for bit;
    its mass has payload_mass_fraction's spread (not mass_fraction's), its
    inertia scales with the drawn mass times its shape's inertia_fraction
    error, its centre of mass has payload_com_m's spread (2000 draws, within
    5 %)."""
    d = dataclasses.replace(DispersionConfig(), failed_jet_probability=0.3,
                            mass_fraction=0.1, payload_mass_fraction=0.02)
    jets = [f"j{i}" for i in range(6)]
    truncated_std = stats.truncnorm(-3, 3).std()
    plain, held = [], []
    for i in range(2000):
        plain.append(DrawRunOptions(d, RunSeed(1, i), ["a", "b"], jets))
        held.append(DrawRunOptions(d, RunSeed(1, i), ["a", "oru", "b"], jets,
                                   payload_body="oru"))
    for (o, f), (p, g) in zip(plain, held):
        assert f == g and o.sensor_delay_s == p.sensor_delay_s
        assert o.jet_tilts_rad == p.jet_tilts_rad
        assert o.jet_thrust_scales == p.jet_thrust_scales
        for name in ("a", "b"):
            assert o.body_mass_errors[name] == p.body_mass_errors[name]
            assert o.body_inertia_errors[name] == p.body_inertia_errors[name]
            np.testing.assert_array_equal(o.body_com_offsets_m[name],
                                          p.body_com_offsets_m[name])
    mass = np.array([p.body_mass_errors["oru"] for p, _ in held])
    inertia = np.array([p.body_inertia_errors["oru"] for p, _ in held])
    com = np.array([p.body_com_offsets_m["oru"] for p, _ in held])
    assert np.std(mass) == pytest.approx(truncated_std * 0.02, rel=0.05)
    assert np.max(np.abs(mass)) <= 3 * 0.02
    shape = (1 + inertia) / (1 + mass) - 1
    assert np.std(shape) == pytest.approx(truncated_std * d.inertia_fraction, rel=0.05)
    assert np.std(com) == pytest.approx(truncated_std * d.payload_com_m, rel=0.05)
    # A payload of known mass stays at it, the other bodies dispersed.
    exact = dataclasses.replace(d, payload_mass_fraction=0.0)
    options, _ = DrawRunOptions(exact, RunSeed(1, 0), ["a", "oru"], jets,
                                payload_body="oru")
    assert options.body_mass_errors["oru"] == 0.0 and options.body_mass_errors["a"] != 0


def test_payload_campaign_disperses_the_payload(payload_task):
    """A seeded campaign of a payload task: each run's payload mass is
    drawn about the nominal 20 kg with payload_mass_fraction (within its 3
    sigma, not the generic mass_fraction's 30 %), and reruns bit for bit;
    with payload_mass_fraction 0 it is the nominal exactly while the other
    bodies are still dispersed with mass_fraction."""
    from spacebot.analysis.montecarlo import CampaignPlan
    d = dataclasses.replace(DispersionConfig(), mass_fraction=0.1)
    result = RunMonteCarlo(payload_task, runs=2, seed=5, grid_points=GRID, dispersions=d)
    summary = result.Summary()
    assert summary["payload_mass_kg"] == 20.0
    assert summary["plan_time_s"] == pytest.approx(8.2, abs=0.1)
    masses = result.Column("payload_mass_kg")
    assert np.all(masses != 20.0) and np.all(np.abs(masses / 20.0 - 1) <= 3 * 0.03)
    again = RerunOne(result.spec, result.runs[1].seed, index=1)
    row = lambda run: np.array(dataclasses.astuple(run), dtype=float)  # noqa: E731
    np.testing.assert_array_equal(row(again), row(result.runs[1]))
    known = dataclasses.replace(d, payload_mass_fraction=0.0)
    exact = RunMonteCarlo(payload_task, runs=1, seed=5, grid_points=GRID,
                          dispersions=known)
    assert exact.Column("payload_mass_kg")[0] == 20.0
    robot = CampaignPlan(exact.spec).problem.robot
    bodies = [robot.plant.get_body(i).name()
              for i in robot.plant.GetBodyIndices(robot.base_body.model_instance())]
    assert "oru" in bodies and "spacecraft" in bodies
    options, _ = DrawRunOptions(known, exact.runs[0].seed, bodies, list(robot.jets.names),
                                payload_body="oru")
    assert options.body_mass_errors["oru"] == 0.0
    assert 0 < abs(options.body_mass_errors["spacecraft"]) <= 3 * 0.1


def test_cli_payload_mass_zero_is_the_task_without_it(payload_task, serial, tmp_path,
                                                      capsys):
    """montecarlo --payload-mass 0 on a payload task plans and flies the task
    without the payload: the same plan time and run 0, bit for bit, as the
    reference task's campaign of the same seed; the summary records the mass
    (null on a task without a payload)."""
    assert serial.Summary()["payload_mass_kg"] is None
    assert np.all(np.isnan(serial.Column("payload_mass_kg")))
    out = tmp_path / "campaign"
    code = cli.main(["montecarlo", str(payload_task), "--payload-mass", "0", "--runs",
                     "1", "--seed", str(serial.seed), "--workers", "1", "--grid-points",
                     str(GRID), "--json", "--no-progress", "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    summary = json.loads(captured.out)
    assert summary["payload_mass_kg"] == 0.0
    assert summary["plan_time_s"] == serial.plan_time_s
    assert json.loads((out / "summary.json").read_text())["payload_mass_kg"] == 0.0
    rows = np.genfromtxt(out / "runs.csv", delimiter=",", names=True)
    np.testing.assert_array_equal(np.array(rows.tolist(), dtype=float),
                                  np.array(dataclasses.astuple(serial.runs[0]),
                                           dtype=float))
    with pytest.raises(SystemExit) as exit:
        cli.main(["montecarlo", str(payload_task), "--payload-mass", "-1", "--runs", "1",
                  "--seed", "1"])
    assert exit.value.code == 2
    assert "--payload-mass" in capsys.readouterr().err


def test_in_flight_failures_are_drawn_on_a_stream_of_their_own():
    """jet_failure_probability: the failing jet (any working one) at its
    probability, its time uniform over the plan; the other draws of a run
    are those of the same campaign without it."""
    from spacebot.analysis.montecarlo import DrawInFlightFailure

    d = dataclasses.replace(DispersionConfig(), jet_failure_probability=0.4)
    jets = [f"j{i}" for i in range(6)]
    draws = [DrawInFlightFailure(d, RunSeed(2, i), jets, 2.0, planned_failed=["j3"])
             for i in range(2000)]
    jet = np.array([j for j, _ in draws])
    at = np.array([a for j, a in draws if j >= 0])
    assert np.mean(jet >= 0) == pytest.approx(0.4, abs=0.04)
    assert 3 not in set(jet) and set(jet[jet >= 0]) == {0, 1, 2, 4, 5}
    assert stats.kstest(at / 2.0, "uniform").pvalue > 0.01
    assert np.all(np.isnan([a for j, a in draws if j < 0]))
    (plain, failed), (other, failed_too) = (
        DrawRunOptions(c, RunSeed(2, 5), ["a"], jets) for c in (DispersionConfig(), d))
    assert failed == failed_too and plain.body_mass_errors == other.body_mass_errors
    assert plain.jet_thrust_scales == other.jet_thrust_scales
    assert plain.sensor_delay_s == other.sensor_delay_s


def test_a_run_with_a_jet_failing_in_flight_replans():
    from spacebot.analysis.montecarlo import MakeCampaignSpec, RunOne

    d = dataclasses.replace(DispersionConfig(), jet_failure_probability=1.0)
    spec = MakeCampaignSpec(MODELS_DIR / "tasks" / "reference_rcs16.yaml", dispersions=d,
                            grid_points=400)
    run = RunOne(spec, 0, RunSeed(3, 1))
    assert run.in_flight_failed_jet >= 0 and run.failed_jet == -1
    assert run.replanned_at_s >= run.failure_at_s + 1.0 / d.control_rate_hz - 1e-12
    assert run.completion_time_s >= 1.37  # no sooner than the plan (1.3736 s)
