"""Planners: the switching-point method, the convex program, Drake's Toppra
and the conventional plan, cross-checked on one discrete model."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from spacebot.config.files import DEFAULT_SYSTEM_URL, MODELS_DIR, REFERENCE_TASK_URL
from spacebot.config.system import MotorConfig, load_system_config
from spacebot.core.errors import (
    ConfigError,
    InfeasibleError,
    SpacebotError,
    UnreachableError,
)
from spacebot.path.curves import ArcPath, LinePath, SplinePath
from spacebot.planning import (
    CalcLimitCurve,
    LoadTask,
    MakePathProblem,
    Plan,
    PlanBdg,
    PlanConventional,
    PlanConvex,
    PlanPath,
)
from spacebot.planning.drake_toppra import SolveDrakeToppra
from spacebot.system.model import MakeSpaceRobot

REFERENCE_TASK = MODELS_DIR / "tasks" / "reference.yaml"
# Agreement the issue asks for between independent planners at N = 1000.
AGREEMENT = 2e-3
# Limits hold at every grid point to this relative slack (solver tolerance of
# the interior-point method; the switching-point planner meets it to 1e-12).
LIMIT_SLACK = 1e-6


@pytest.fixture(scope="module")
def robot():
    return MakeSpaceRobot()


def _tasks(robot):
    """Reference task and five others (name -> PathProblem at N = 1000)."""
    ref = LoadTask(REFERENCE_TASK, 1000, robot=robot)
    return {
        "reference": ref,
        "line": MakePathProblem(robot, LinePath([2.0, 0.5, -0.6], [2.6, -0.5, -0.8]), 1000),
        "motors_bind": ref.WithLimits(motor_torque_Nm=2.0),
        # phi4 = atan2(y, -z) passes +-pi where y = 0 above the roll axis (z > 0).
        "crosses_pi": MakePathProblem(
            robot, LinePath([2.5, 0.5, 0.6], [2.3, -0.5, 0.7]), 1000
        ),
        "arc": MakePathProblem(
            robot, ArcPath([2.4, 0.0, 0.0], [2.4, 0.8, -0.6], [1.0, 0.0, 0.0], 2.0), 1000,
            elbow_sign=-1,
        ),
        "moving_ends": MakePathProblem(
            robot, LinePath([2.0, 0.5, -0.6], [2.6, -0.5, -0.8]), 1000,
            start_speed=0.2, end_speed=0.1,
        ),
    }


@pytest.fixture(scope="module")
def plans(robot):
    out = {}
    for name, problem in _tasks(robot).items():
        out[name] = (PlanBdg(problem), PlanConvex(problem))
    return out


def test_crossing_task_crosses_pi(plans):
    q4 = plans["crosses_pi"][0].problem.dynamics.kinematics.q[:, 0]
    assert q4.min() < np.pi < q4.max() or q4.min() < -np.pi < q4.max()
    assert np.max(np.abs(np.diff(q4))) < 0.01


@pytest.mark.parametrize(
    "name", ["reference", "line", "motors_bind", "crosses_pi", "arc", "moving_ends"]
)
def test_bdg_and_convex_agree(plans, name):
    bdg, convex = plans[name]
    assert bdg.duration == pytest.approx(convex.duration, rel=AGREEMENT)
    # They solve the same discrete problem: in fact they agree far closer.
    assert bdg.duration == pytest.approx(convex.duration, rel=1e-5)


def test_motors_bind_where_asked(plans):
    assert any(n.startswith("phi") for n in plans["motors_bind"][0].BindingLimits())
    ref = plans["reference"][0]
    assert all(n.startswith("jet") for n in ref.BindingLimits())
    # As in the paper: the motors stay well below their 15 N m.
    peak = np.max(np.abs(ref.TstarAtGrid()[:, 6:]))
    assert peak < 0.5 * 15.0


@pytest.mark.parametrize(
    "name", ["reference", "line", "motors_bind", "crosses_pi", "arc", "moving_ends"]
)
def test_every_limit_holds_and_profile_is_bang_bang(plans, name):
    for plan in plans[name]:
        use = plan.LimitUse()
        assert use.max() <= 1 + LIMIT_SLACK, plan.method
        curve = CalcLimitCurve(plan.problem.dynamics)
        assert np.all(plan.sdot <= curve.sdot * (1 + LIMIT_SLACK))
        active = use.max(axis=1) >= 1 - 1e-4
        assert active.mean() > 0.95, (plan.method, active.mean())


def test_moving_ends_respected(plans):
    bdg, convex = plans["moving_ends"]
    for plan in (bdg, convex):
        assert plan.sdot[0] == pytest.approx(0.2, abs=1e-9)
        assert plan.sdot[-1] == pytest.approx(0.1, abs=1e-9)


def test_velocity_dependent_limit_between_convex_bounds(robot):
    """A torque-speed line on every motor: the switching-point time lies between
    the convex plans with the motor limit at its loosest (stall torque) and at
    its tightest value along the plan."""
    config = load_system_config(DEFAULT_SYSTEM_URL)
    config.motors = [MotorConfig(joint=j, free_speed_rad_s=1.2) for j in config.arm_joints]
    slow = MakeSpaceRobot(config)
    stall = 2.0
    path = SplinePath(
        [[2.0, 1.0, -0.4], [2.6, 0.6, -0.9], [3.0, -0.1, -0.8], [2.9, -0.5, -0.5]]
    )
    problem = MakePathProblem(slow, path, 1000, motor_torque_Nm=stall)
    assert problem.dynamics.velocity_dependent
    plan = PlanBdg(problem)
    assert plan.LimitUse().max() <= 1 + 1e-9
    omega = np.abs(problem.dynamics.kinematics.dq * plan.sdot[:, None])
    tightest = stall * (1 - omega.max(axis=0) / 1.2).min()
    fixed = MakePathProblem(robot, path, 1000, motor_torque_Nm=stall)
    loose_time = PlanConvex(fixed).duration
    tight_time = PlanConvex(fixed.WithLimits(motor_torque_Nm=tightest)).duration
    assert loose_time < plan.duration < tight_time
    with pytest.raises(ConfigError, match="position-dependent"):
        PlanConvex(problem)


def test_agrees_with_drake_toppra(robot):
    """Welded-base arm with joint-torque limits: the arm rows of our
    base-stationary dynamics, jets unlimited in effect."""
    path = SplinePath(
        [[0.3, -0.5, 1.2], [0.9, -0.2, 0.8], [1.5, 0.3, 1.0]], space="joint"
    )
    problem = MakePathProblem(robot, path, 1000, jet_force_N=1e6, motor_torque_Nm=2.0)
    bdg, convex = PlanBdg(problem), PlanConvex(problem)
    drake = SolveDrakeToppra(robot, path, motor_torque_Nm=2.0, num_points=1000)
    assert bdg.duration == pytest.approx(drake, rel=AGREEMENT)
    assert convex.duration == pytest.approx(drake, rel=AGREEMENT)


@pytest.mark.parametrize("task", ["line", "reference"])
def test_grid_refinement_converges(robot, task):
    """Halving the grid spacing changes the time by less each time: about half
    as much (the discretisation is first order), from above (the discrete plan
    keeps the limits at both ends of every interval, so it is conservative)."""
    path = {
        "line": LinePath([2.0, 0.5, -0.6], [2.6, -0.5, -0.8]),
        "reference": SplinePath(
            [[2.0, 1.0, -0.4], [2.6, 0.6, -0.9], [3.0, -0.1, -0.8], [2.9, -0.5, -0.5]]
        ),
    }[task]
    times = [
        PlanBdg(MakePathProblem(robot, path, n)).duration
        for n in (126, 251, 501, 1001, 2001)
    ]
    changes = np.diff(times)
    assert np.all(changes < 0), times
    assert np.all(np.diff(np.abs(changes)) < 0), times
    np.testing.assert_allclose(changes[1:] / changes[:-1], 0.5, atol=0.1)
    print(f"grid refinement times ({task}):", times)


def test_conventional_is_slower(plans):
    bdg = plans["reference"][0]
    conventional = PlanConventional(bdg.problem)
    assert conventional.duration > bdg.duration
    assert conventional.LimitUse().max() == pytest.approx(1.0, rel=1e-9)
    # The paper's ratio is about 5.4 / 3.739 = 1.44; ours lies in the same range.
    assert 1.2 < conventional.duration / bdg.duration < 2.0


def test_plan_evaluation_and_export(plans, tmp_path):
    plan = plans["reference"][0]
    # Exact piecewise-quadratic S(t).
    t = np.linspace(0, plan.duration, 37)
    s, sdot, _ = plan.PathStateAt(t)
    traj = plan.PathTrajectory()
    np.testing.assert_allclose(traj.vector_values(t)[0], s, atol=1e-12)
    np.testing.assert_allclose(traj.EvalDerivative(t[5], 1)[0, 0], sdot[5], atol=1e-9)
    # At grid times, evaluation reproduces the grid's T*.
    state = plan.Evaluate(plan.t[:-1:50] + 1e-12)
    np.testing.assert_allclose(
        state["Tstar"], plan.TstarAtGrid()[:-1:50], rtol=1e-6, atol=1e-6
    )
    # qdot is the time derivative of q (central difference, h = 1e-5 s).
    h = 1e-5
    tm = np.array([0.7, 1.3])
    dq = (plan.Evaluate(tm + h)["q"] - plan.Evaluate(tm - h)["q"]) / (2 * h)
    np.testing.assert_allclose(dq, plan.Evaluate(tm)["qdot"], rtol=1e-6, atol=1e-8)
    # Save / load round trip and the CSV feedforward table.
    plan.Save(tmp_path / "plan.npz")
    loaded = Plan.Load(tmp_path / "plan.npz", plan.problem)
    assert loaded.duration == plan.duration and loaded.method == "bdg"
    plan.SaveFeedforwardCsv(tmp_path / "ff.csv")
    table = np.loadtxt(tmp_path / "ff.csv", delimiter=",", skiprows=1)
    assert table.shape == (plan.num_points, 4 + 3 + 9)
    np.testing.assert_allclose(table[:, 7:], plan.TstarAtGrid(), rtol=1e-10, atol=1e-9)
    joint = plan.JointTrajectory()
    np.testing.assert_allclose(
        joint.vector_values(plan.t[::100]).T,
        plan.problem.dynamics.kinematics.q[::100], atol=1e-9,
    )


# --- bad input ---------------------------------------------------------------


def test_unreachable_task(robot):
    with pytest.raises(UnreachableError, match="S = "):
        MakePathProblem(robot, LinePath([2.0, 0.5, -0.6], [4.0, 0.0, 0.0]), 100)


def test_zero_jet_limit_is_refused(plans):
    with pytest.raises(ConfigError, match="jet_force_N"):
        plans["line"][0].problem.WithLimits(jet_force_N=0.0)


def test_start_speed_above_limit_curve(robot):
    problem = MakePathProblem(
        robot, LinePath([2.0, 0.5, -0.6], [2.6, -0.5, -0.8]), 200, start_speed=50.0
    )
    for planner in (PlanBdg, PlanConvex):
        with pytest.raises(InfeasibleError, match="start speed"):
            planner(problem)


def test_unknown_method_and_solver(plans):
    problem = plans["line"][0].problem
    with pytest.raises(ConfigError, match="unknown method"):
        PlanPath(problem, "fastest")
    with pytest.raises(ConfigError, match="unknown solver"):
        PlanConvex(problem, solver="NoSuchSolver")


def _cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "spacebot", *args], capture_output=True, text=True,
    )


def test_cli_plan_json_contract():
    out = _cli("plan", REFERENCE_TASK_URL, "--method", "convex", "--grid-points", "300",
               "--json")
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    for key in ("method", "time_s", "path_length_m", "grid_points", "peak_jet_force_N",
                "peak_joint_torque_Nm", "binding"):
        assert key in data
    assert len(data["peak_jet_force_N"]) == 6 and len(data["peak_joint_torque_Nm"]) == 3
    assert data["grid_points"] == 300 and data["method"] == "convex"


@pytest.mark.parametrize(
    "args, needle",
    [
        (["plan", "missing.yaml"], "no such file"),
        (["plan", REFERENCE_TASK_URL, "--method", "fastest"], "invalid choice"),
        (["plan", REFERENCE_TASK_URL, "--method", "convex", "--solver", "Nope"],
         "unknown solver"),
        (["plan", REFERENCE_TASK_URL, "--grid-points", "1"], "must be >= 2"),
    ],
)
def test_cli_errors_are_one_line(args, needle):
    out = _cli(*args)
    assert out.returncode != 0
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], out.stderr


def test_cli_unreachable_and_zero_limit(tmp_path):
    task = tmp_path / "far.yaml"
    task.write_text("path:\n  line: {start: [2.0, 0.5, -0.6], end: [4.0, 0.0, 0.0]}\n")
    out = _cli("plan", str(task))
    assert out.returncode != 0 and "out of reach" in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1
    task.write_text(
        "path:\n  line: {start: [2.0, 0.5, -0.6], end: [2.6, -0.5, -0.8]}\n"
        "limits: {jet_force_N: 0.0}\n"
    )
    out = _cli("plan", str(task))
    assert out.returncode != 0 and "jet_force_N" in out.stderr


def test_linear_recurrence_is_the_step_by_step_one():
    from spacebot.planning.bdg_curves import Inexact as _Inexact
    from spacebot.planning.bdg_curves import LinearRecurrence as _LinearRecurrence

    rng = np.random.default_rng(3)
    a = 1.0 + 0.01 * rng.normal(size=500)
    c = 0.01 * rng.normal(size=500)
    x, ref = 0.7, []
    for ai, ci in zip(a, c):
        x = ai * x + ci
        ref.append(x)
    run = _LinearRecurrence(a, c, 0.7)
    # 500 steps of a map within 1 % of the identity: rounding only.
    np.testing.assert_allclose(run, ref, rtol=1e-12)
    assert not _Inexact(a, c, np.concatenate([[0.7], run[:-1]]), run).any()
    # A run far from 1 (products 1e6) cancels: _Inexact cuts it.
    a_far = np.full(200, 1.1)
    c_far = np.full(200, -0.1)  # fixed point 1: x_0 = 1 + 1e-9 drifts off
    far = _LinearRecurrence(a_far, c_far, 1.0 + 1e-9)
    assert _Inexact(a_far, c_far, np.concatenate([[1.0 + 1e-9], far[:-1]]), far).any()


@pytest.mark.parametrize("name", ["reference", "arc", "moving_ends", "motors_bind"])
def test_runs_of_steps_are_the_steps_one_by_one(robot, name, monkeypatch):
    # The switching-point planner integrates long runs of steps at once (one
    # linear recurrence a run); with runs switched off it takes every step
    # alone: the same profile to rounding.
    from spacebot.planning import bdg_curves as bdg

    problem = _tasks(robot)[name]
    runs = PlanBdg(problem, hold_inside_intervals=False)
    monkeypatch.setattr(bdg._Runs, "ready", lambda self: False)
    alone = PlanBdg(problem, hold_inside_intervals=False)
    np.testing.assert_allclose(runs.sdot, alone.sdot, rtol=1e-12, atol=1e-14)
    assert runs.duration == pytest.approx(alone.duration, rel=1e-13)


def _integrated_points(monkeypatch, problem, ceilings: bool):
    """The switching-point plan of problem and how many points its curves
    integrated, with or without the stops above the lowest curve."""
    from spacebot.planning import bdg

    counted = []
    forward, backward = bdg._Integrator.forward, bdg._Integrator.backward

    def counting_forward(self, *args, **kwargs):
        y = forward(self, *args, **kwargs)
        counted.append(int(np.sum(~np.isnan(y))))
        return y

    def counting_backward(self, *args, **kwargs):
        y, zero = backward(self, *args, **kwargs)
        counted.append(int(np.sum(~np.isnan(y))))
        return y, zero

    with monkeypatch.context() as m:
        m.setattr(bdg._Integrator, "forward", counting_forward)
        m.setattr(bdg._Integrator, "backward", counting_backward)
        if not ceilings:
            m.setattr(bdg._Integrator, "Ceiling", lambda self, curves: (None, None))
        plan = PlanBdg(problem, hold_inside_intervals=False)
    return plan, sum(counted)


# Seeds of tests/test_campaign.py whose tasks load at N = 400 (the others
# leave the reach or cross a singularity); 0: the reference task.
_CEILING_SEEDS = [0, 2, 3, 4, 6, 9, 11, 12, 14, 16, 17, 20]


@pytest.mark.parametrize("seed", _CEILING_SEEDS)
def test_curves_stop_above_the_lowest_without_changing_the_plan(monkeypatch, seed):
    """A curve that rises above the lowest one stops there (`_Integrator.
    Ceiling`): the plan is the same to the last bit as with every curve
    integrated to its end, on the reference task and on seeded random tasks
    of tests/test_campaign.py (or both refuse it alike), and the reference
    task integrates fewer points (2024 -> 1203 at N = 1000)."""
    sys.path.insert(0, str(Path(__file__).parent))
    import test_campaign as campaign

    robot = MakeSpaceRobot()
    if seed == 0:
        problem = LoadTask(REFERENCE_TASK_URL, 1000, robot)
    else:
        context = robot.plant.CreateDefaultContext()
        shoulder = robot.arm_joints[0].frame_on_child().CalcPoseInWorld(
            context).translation()
        reach = float(np.linalg.norm(robot.end_effector_frame.CalcPoseInWorld(
            context).translation() - shoulder))
        problem = LoadTask(campaign.RandomTask(seed, shoulder, reach), 400, robot)
    try:
        full, full_points = _integrated_points(monkeypatch, problem, ceilings=False)
    except SpacebotError as e:
        with pytest.raises(type(e)):
            PlanBdg(problem, hold_inside_intervals=False)
        return
    stopped, points = _integrated_points(monkeypatch, problem, ceilings=True)
    np.testing.assert_array_equal(stopped.sdot, full.sdot)
    assert stopped.status == full.status
    assert points <= full_points
    if seed == 0:
        assert points < 0.7 * full_points
