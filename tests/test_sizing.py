"""Actuator sizing (spacebot.sizing) against independent derivations.

Every limit found is checked on the switching-point planner (the planner the
sizing does not use when it solves a cone program), the two sizing methods
against each other, and the minimum time against its exact scaling law:
scaling every limit by lambda scales x = S'^2 by lambda, so the time by
1/sqrt(lambda) (position-dependent limits, zero end speeds).
"""

import concurrent.futures
import dataclasses
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from spacebot import sizing
from spacebot.cli import main
from spacebot.config.files import DEFAULT_SYSTEM_URL, REFERENCE_TASK_URL, resolve_url
from spacebot.config.studies import MassModelConfig, load_mass_model
from spacebot.config.system import MotorConfig, load_system_config
from spacebot.config.task import load_task_config
from spacebot.core.errors import ConfigError, InfeasibleError, SpacebotError
from spacebot.path.curves import MakePath
from spacebot.planning import LoadTask, MakePathProblem, PlanPath
from spacebot.system.model import MakeSpaceRobot

sys.path.insert(0, str(Path(__file__).parent))
import test_campaign as campaign  # noqa: E402  (its random tasks; not its hooks)

N = 200  # sizing runs many plans; 200 points keep each under 0.03 s
LINE_TASK = "package://spacebot/tasks/line.yaml"
# The cone program's solution is accurate to ~1e-6; bisection stops at 1e-6.
METHOD_AGREEMENT = 5e-3  # the 0.5%; measured agreement is ~1e-5


@pytest.fixture(scope="module")
def reference(robot):
    return LoadTask(REFERENCE_TASK_URL, N, robot)


@pytest.fixture(scope="module")
def line(robot):
    return LoadTask(LINE_TASK, N, robot)


@pytest.fixture(scope="module")
def two_tasks(reference, line):
    # Per-task times: the reference task 20% slower than its optimum, the line 30%.
    # Sizing works on the grid: the times of the grid plans.
    times = [1.2 * PlanPath(reference, hold_inside_intervals=False).duration,
             1.3 * PlanPath(line, hold_inside_intervals=False).duration]
    return sizing.MakeSizingTasks([reference, line], times)


@pytest.fixture(scope="module")
def jet_sizing(two_tasks):
    return sizing.SizeLimit(two_tasks, sizing.JET, method="convex")


@pytest.fixture(scope="module")
def motor_sizing(two_tasks):
    return sizing.SizeLimit(two_tasks, sizing.MOTOR, method="convex")


def _times(tasks, **limits):
    return np.array([sizing.MinimumTime(t.problem, **limits) for t in tasks])


def _required(tasks):
    return np.array([t.required_time_s for t in tasks])


@pytest.mark.parametrize("kind", sizing.KINDS)
def test_limits_found_are_tight(two_tasks, jet_sizing, motor_sizing, kind):
    found = jet_sizing if kind == sizing.JET else motor_sizing
    at = _times(two_tasks, **{kind: found.value})
    below = _times(two_tasks, **{kind: 0.99 * found.value})
    assert np.all(at <= _required(two_tasks))
    assert np.any(below > _required(two_tasks))
    # The task that sets the limit is the one that needs the most.
    assert found.value == max(found.per_task)
    assert found.task_times_s == pytest.approx(at.tolist(), rel=1e-12)


@pytest.mark.parametrize("kind", sizing.KINDS)
def test_convex_and_bisection_sizing_agree(two_tasks, jet_sizing, motor_sizing, kind):
    convex = jet_sizing if kind == sizing.JET else motor_sizing
    bisection = sizing.SizeLimit(two_tasks, kind, method="bisection")
    assert bisection.method == "bisection" and convex.method == "convex"
    for a, b in zip(convex.per_task, bisection.per_task):
        assert a == pytest.approx(b, rel=METHOD_AGREEMENT)
    # Measured: 1e-5.  Both bracket the true limit from above to their tolerances.
    assert convex.value == pytest.approx(bisection.value, rel=1e-4)


def test_minimum_time_never_increases_with_a_limit(two_tasks):
    jets = np.linspace(3.0, 15.0, 7)
    motors = np.linspace(1.0, 9.0, 7)
    chart = sizing.CalcDesignChart(two_tasks, jets, motors,
                                   executor=concurrent.futures.ThreadPoolExecutor(2))
    times = chart.times_s
    assert np.all(np.isfinite(times))
    # Along either limit the time falls or stays (to the planner's round-off).
    assert np.all(np.diff(times, axis=1) <= 1e-9 * times[:, 1:, :])
    assert np.all(np.diff(times, axis=2) <= 1e-9 * times[:, :, 1:])
    assert np.any(np.diff(times, axis=1) < -1e-3) and np.any(np.diff(times, axis=2) < -1e-3)


@pytest.mark.parametrize("scale", [0.25, 4.0])
def test_minimum_time_scales_as_one_over_root_of_the_limits(reference, scale):
    base = sizing.MinimumTime(reference, 7.0, 3.0)
    scaled = sizing.MinimumTime(reference, 7.0 * scale, 3.0 * scale)
    assert scaled == pytest.approx(base / math.sqrt(scale), rel=1e-9)


def test_the_papers_remark_motors_shrink_to_their_peak(reference):
    """On the reference task the jets bind and the motors are never used to
    capacity: they can shrink to the largest torque the optimal plan uses
    without slowing it, and no further.  Sizing works on the grid, so the
    plan is the grid's (limits held at the grid points only)."""
    plan = PlanPath(reference, hold_inside_intervals=False)
    nj = reference.dynamics.num_jet_rows
    peak = float(plan.PeakTstar()[nj:].max())
    model_limit = sizing.ReferenceLimit(reference, sizing.MOTOR)
    assert peak < 0.5 * model_limit  # 5.7 of 15 N m at N = 1000
    at_peak = sizing.MinimumTime(reference, motor_torque_Nm=peak)
    assert at_peak == pytest.approx(plan.duration, rel=1e-9)
    # The sizing finds that limit (within the plan's non-uniqueness): a hair
    # above the optimal time (which is also the fastest with unlimited motors)
    # the smallest motor does not exceed the peak.
    tasks = sizing.MakeSizingTasks([reference], plan.duration * (1 + 1e-6))
    smallest = sizing.SizeLimit(tasks, sizing.MOTOR, method="bisection").value
    assert smallest <= peak * (1 + 1e-5)
    assert sizing.MinimumTime(reference, motor_torque_Nm=0.99 * smallest) > (
        tasks[0].required_time_s)


def test_frontier_lies_on_the_required_time(two_tasks, jet_sizing, motor_sizing):
    frontier = sizing.CalcFrontier(two_tasks, num_points=5,
                                   executor=concurrent.futures.ThreadPoolExecutor(2))
    assert np.all(np.diff(frontier.jet_force_N) < 0)  # more motor, less jet
    for jet, motor in zip(frontier.jet_force_N, frontier.motor_torque_Nm):
        ratio = _times(two_tasks, jet_force_N=jet, motor_torque_Nm=motor) / _required(
            two_tasks)
        assert ratio.max() <= 1.0 and ratio.max() > 1 - 1e-4
    # The asymptotes are the one-kind sizings with the other kind unlimited, which
    # cannot exceed the sizings with the other kind finite (to the cone
    # program's accuracy: on the line the motors alone bind, and the two agree).
    assert frontier.jet_floor_N <= jet_sizing.value * (1 + 1e-5)
    assert frontier.motor_floor_Nm <= motor_sizing.value * (1 + 1e-5)


def test_lightest_design_is_the_lightest_on_the_frontier(two_tasks):
    model = MassModelConfig(jet_kg_per_N=0.035, motor_kg_per_Nm=0.1)
    design = sizing.LightestDesign(two_tasks, model)
    assert np.all(np.array(design.task_times_s) <= _required(two_tasks))
    frontier = sizing.CalcFrontier(two_tasks, num_points=8, executor=None)
    masses = sizing.ActuatorMass(two_tasks, model, frontier.jet_force_N,
                                 frontier.motor_torque_Nm)
    assert design.actuator_mass_kg <= masses.min() * (1 + 1e-6)
    assert design.actuator_mass_kg == pytest.approx(
        6 * 0.035 * design.jet_force_N + 3 * 0.1 * design.motor_torque_Nm, rel=1e-12)
    # On the frontier: 1% less jet at that motor misses the time.
    less = _times(two_tasks, jet_force_N=0.99 * design.jet_force_N,
                  motor_torque_Nm=design.motor_torque_Nm)
    assert np.any(less > _required(two_tasks))


def _lighter_nowhere_near(tasks, design, model, step=1e-3):
    """The design's mass is no more than on the frontier 0.1 % either side
    along it: the smallest jet limit on the rays tau = r F, r = the design's
    ratio times (1 -+ step), from the scaling law T(cF, c tau) = T / sqrt(c)
    and two plans per task."""
    ratio = design.motor_torque_Nm / design.jet_force_N
    for r in (ratio * (1 - step), ratio * (1 + step)):
        jet = max(7.0 * (sizing.MinimumTime(t.problem, 7.0, 7.0 * r)
                         / t.required_time_s) ** 2 for t in tasks)
        mass = float(sizing.ActuatorMass(tasks, model, jet, r * jet))
        assert design.actuator_mass_kg <= mass


def _kink_tasks(reference, line, two_tasks, model):
    """The two tasks with the line's time 0.1 % below its time at the
    reference's own lightest design: both bind at the pair's lightest (1 %
    below, the line alone would)."""
    alone = sizing.LightestDesign(two_tasks[:1], model)
    at = sizing.MinimumTime(line, alone.jet_force_N, alone.motor_torque_Nm)
    return sizing.MakeSizingTasks([reference, line],
                                  [two_tasks[0].required_time_s, 0.999 * at])


def test_lightest_design_on_rays_against_the_cone_program(reference, line, two_tasks):
    """The ray search (what auto picks here) and the cone program over both
    limits find the same lightest design; the rays' is never heavier, and
    no design along the frontier next to it is lighter.  Measured: the
    rays' mass 3.2e-8 below the cone program's polished design on the
    shipped tasks at N = 1000 (whose point is off by 2.8e-5), and 4.0e-5
    below it where two tasks bind (a kink of the frontier; here, N = 200):
    the polish moves the jet limit only, at the cone program's motor limit,
    which there is off the lightest by its tolerance to first order."""
    model = load_mass_model()
    kink = _kink_tasks(reference, line, two_tasks, model)
    for tasks in (two_tasks, kink):
        rays = sizing.LightestDesign(tasks, model)
        cone = sizing.LightestDesign(tasks, model, method="convex")
        assert (rays.method, cone.method) == ("rays", "convex")
        assert rays.actuator_mass_kg <= cone.actuator_mass_kg * (1 + 1e-10)
        assert rays.actuator_mass_kg >= cone.actuator_mass_kg * (1 - 1e-4)
        assert np.all(np.array(rays.task_times_s) <= _required(tasks))
        assert rays.task_times_s == pytest.approx(_times(
            tasks, jet_force_N=rays.jet_force_N, motor_torque_Nm=rays.motor_torque_Nm
        ).tolist(), rel=1e-15)
        _lighter_nowhere_near(tasks, rays, model)
    # At the kink both tasks meet their times exactly.
    assert np.array(rays.task_times_s) / _required(kink) == pytest.approx(1.0, rel=1e-6)


@pytest.mark.parametrize("seed", [3, 21])
def test_lightest_design_on_rays_on_random_tasks(robot, seed):
    """Seeded random tasks of tests/test_campaign.py (the first two that
    plan), each required 1.25 times its optimum: rays against the cone
    program as above."""
    context = robot.plant.CreateDefaultContext()
    shoulder = robot.arm_joints[0].frame_on_child().CalcPoseInWorld(context).translation()
    reach = float(np.linalg.norm(
        robot.end_effector_frame.CalcPoseInWorld(context).translation() - shoulder))
    problems = []
    for s in range(seed, seed + 40):
        try:
            problem = LoadTask(campaign.RandomTask(s, shoulder, reach), N, robot)
            problems.append((problem, PlanPath(problem, hold_inside_intervals=False)))
        except SpacebotError:  # out of reach, singular: refused, not sized
            continue
        if len(problems) == 2:
            break
    tasks = sizing.MakeSizingTasks([p for p, _ in problems],
                                   [1.25 * plan.duration for _, plan in problems])
    model = load_mass_model()
    rays = sizing.LightestDesign(tasks, model)
    cone = sizing.LightestDesign(tasks, model, method="convex")
    assert (rays.method, cone.method) == ("rays", "convex")
    assert cone.actuator_mass_kg * (1 - 5e-5) <= rays.actuator_mass_kg <= (
        cone.actuator_mass_kg * (1 + 1e-10))
    assert np.all(np.array(rays.task_times_s) <= _required(tasks))
    _lighter_nowhere_near(tasks, rays, model)


def test_the_cone_program_sizes_where_time_does_not_scale(reference, robot):
    """A tip speed bound (first order in S') or a moving start breaks the
    scaling law: the lightest design is the cone program's."""
    config = load_task_config(REFERENCE_TASK_URL)
    for changed in (dataclasses.replace(config, max_tip_speed_m_s=0.5),
                    dataclasses.replace(config, start_speed=0.05)):
        problem = LoadTask(changed, N, robot)
        tasks = sizing.MakeSizingTasks([problem], 1.2 * PlanPath(
            problem, hold_inside_intervals=False).duration)
        assert not sizing.Homogeneous(tasks)
        design = sizing.LightestDesign(tasks)
        assert design.method == "convex"
        assert np.all(np.array(design.task_times_s) <= _required(tasks))
    assert sizing.Homogeneous(sizing.MakeSizingTasks([reference], 3.0))


def test_sweeps_are_reproducible_across_executors(two_tasks):
    jets, motors = np.array([5.0, 9.0]), np.array([2.0, 6.0])
    serial = sizing.CalcDesignChart(two_tasks, jets, motors,
                                    executor=concurrent.futures.ThreadPoolExecutor(1))
    calls = []
    pooled = sizing.CalcDesignChart(
        two_tasks, jets, motors, executor=None,
        progress=lambda done, total: calls.append((done, total)))
    np.testing.assert_array_equal(serial.times_s, pooled.times_s)
    assert calls[-1] == (4, 4) and len(calls) == 4


def test_a_dask_clients_executor_works_unchanged(two_tasks):
    distributed = pytest.importorskip("distributed")
    jets, motors = np.array([5.0, 9.0]), np.array([2.0, 6.0])
    expected = sizing.CalcDesignChart(two_tasks, jets, motors,
                                      executor=concurrent.futures.ThreadPoolExecutor(1))
    with distributed.Client(n_workers=1, threads_per_worker=1, processes=True,
                            dashboard_address=None) as client:
        chart = sizing.CalcDesignChart(two_tasks, jets, motors,
                                       executor=client.get_executor())
    np.testing.assert_array_equal(chart.times_s, expected.times_s)


def test_velocity_dependent_limits_size_by_bisection():
    """Torque-speed lines make the program non-convex: sizing bisects on the
    switching-point planner, and the limit it finds is tight."""
    config = load_system_config(DEFAULT_SYSTEM_URL)
    config.motors = [MotorConfig(joint=j, free_speed_rad_s=1.5) for j in config.arm_joints]
    problem = MakePathProblem(MakeSpaceRobot(config), MakePath(load_task_config(
        LINE_TASK).path), N, name="line, torque-speed lines")
    assert problem.dynamics.velocity_dependent
    tasks = sizing.MakeSizingTasks([problem], 1.3 * PlanPath(problem).duration)
    with pytest.raises(ConfigError, match="torque-speed"):
        sizing.SizeLimit(tasks, sizing.MOTOR, method="convex")
    found = sizing.SizeLimit(tasks, sizing.MOTOR)
    assert found.method == "bisection"
    T = tasks[0].required_time_s
    assert sizing.MinimumTime(tasks[0].problem, motor_torque_Nm=found.value) <= T
    assert sizing.MinimumTime(tasks[0].problem, motor_torque_Nm=0.99 * found.value) > T


# --- bad input -------------------------------------------------------------


def test_required_time_below_the_floor_is_refused(reference):
    floor = sizing.MinimumTime(reference, jet_force_N=math.inf)
    tasks = sizing.MakeSizingTasks([reference], 0.9 * floor)
    with pytest.raises(InfeasibleError, match=r"'reference'.*no finite jet_force_N"):
        sizing.SizeLimit(tasks, sizing.JET)
    floor = sizing.MinimumTime(reference, motor_torque_Nm=math.inf)
    tasks = sizing.MakeSizingTasks([reference], floor)
    with pytest.raises(InfeasibleError, match="no finite motor_torque_Nm"):
        sizing.SizeLimit(tasks, sizing.MOTOR, method="bisection")


@pytest.mark.parametrize("times, match", [
    ([], "one required time"), ([-1.0], "positive"), ([math.nan], "positive"),
    ([1.0, 2.0, 3.0], "one required time"),
])
def test_bad_required_times_are_refused(reference, line, times, match):
    with pytest.raises(ConfigError, match=match):
        sizing.MakeSizingTasks([reference, line], times)


def test_an_empty_task_set_is_refused():
    with pytest.raises(ConfigError, match="empty"):
        sizing.MakeSizingTasks([], 3.0)
    for call in (lambda: sizing.SizeLimit([], sizing.JET),
                 lambda: sizing.LightestDesign([]),
                 lambda: sizing.CalcDesignChart([], [1.0], [1.0])):
        with pytest.raises(ConfigError, match="empty"):
            call()


@pytest.mark.parametrize("jet, motor", [(-0.035, 0.1), (0.035, 0.0), (math.nan, 0.1)])
def test_bad_mass_coefficients_are_refused(two_tasks, jet, motor):
    with pytest.raises(ConfigError, match="must be a positive number of kg"):
        sizing.LightestDesign(two_tasks, MassModelConfig(jet, motor))


def test_a_mass_model_file_with_a_negative_coefficient(tmp_path):
    bad = tmp_path / "mass.yaml"
    bad.write_text("jet_kg_per_N: -0.1\nmotor_kg_per_Nm: 0.1\n")
    with pytest.raises(ConfigError, match=r"mass.yaml: jet_kg_per_N"):
        load_mass_model(bad)
    assert load_mass_model().jet_kg_per_N > 0  # the documented defaults load


# --- command line ------------------------------------------------------------


@pytest.mark.parametrize("workers", [[], ["--workers", "1"]], ids=["here", "workers-1"])
def test_cli_size_json(capsys, jet_sizing, workers):
    """--workers 1 runs every job here, as in montecarlo: the same sizing."""
    reference_file = resolve_url(REFERENCE_TASK_URL)
    line_file = resolve_url(LINE_TASK)
    times = [str(t) for t in jet_sizing.required_times_s]
    code = main(["size", str(reference_file), str(line_file), "--time", *times,
                 "--grid-points", str(N), "--json", *workers])
    out = capsys.readouterr().out
    assert code == 0
    summary = json.loads(out)
    assert summary["min_jet_force_N"] == pytest.approx(jet_sizing.value, rel=1e-9)
    assert summary["min_motor_torque_Nm"] > 0
    assert {t["task"] for t in summary["tasks"]} == {"reference", "line"}
    assert summary["lightest"]["actuator_mass_kg"] > 0


@pytest.mark.parametrize("argv, match", [
    (["--time", "0.5"], "not above"),
    (["--time", "-2"], "must be a positive number"),
    (["--time", "3", "--jet-kg-per-N", "-1"], "jet_kg_per_N must be a positive"),
    (["--time", "3", "4", "5"], "one required time"),
])
def test_cli_size_bad_input_is_one_line(capsys, argv, match):
    try:
        code = main(["size", str(resolve_url(REFERENCE_TASK_URL)), "--grid-points",
                     str(N)] + argv)
    except SystemExit as e:  # argparse's own checks exit from parse_args
        code = e.code
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and match in err
