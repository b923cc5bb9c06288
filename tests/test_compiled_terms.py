"""Tests of spacebot.system.compiled_terms: the arm's terms from Drake's symbolic
plant, evaluated on many points at once.

References: Drake's own numeric calls at one state at a time (the route the
compiled terms replace, kept as the fallback), on seeded random states over
the whole joint range; and plans made with each route.
"""

import collections
import sys
from pathlib import Path

import numpy as np
import pytest

import spacebot.system.compiled_terms as compiled_terms
from spacebot.config.files import MODELS_DIR
from spacebot.kinematics.common import ArmKinematics
from spacebot.kinematics.position import _bias_accelerations, _positions_and_jacobians
from spacebot.kinematics.solve import SolvePathKinematics
from spacebot.planning import LoadTask, PlanBdg, PlanPath
from spacebot.system.model import MakeSpaceRobot

sys.path.insert(0, str(Path(__file__).parent))
import test_campaign as campaign  # noqa: E402  (its random tasks; not its hooks)

# Every shipped system whose arm takes task-space position paths.
SYSTEMS = ["paper_system.yaml", "paper_system_wheels.yaml",
           "paper_system_wheels_large.yaml", "paper_system_wheels_small.yaml",
           "paper_system_12_one_way.yaml", "rcs16_one_way.yaml",
           "paper_system_speed_limited.yaml"]


def _numeric(robot):
    """A second instance of the system that keeps Drake's per-point calls."""
    twin = MakeSpaceRobot(robot.system_file)
    twin.__dict__["arm_terms"] = None
    return twin


@pytest.mark.parametrize("system", SYSTEMS)
def test_terms_match_drakes_calls_on_random_states(system):
    robot = MakeSpaceRobot(MODELS_DIR / system)
    terms = robot.arm_terms
    assert terms is not None
    rng = np.random.default_rng(sum(map(ord, system)))
    N = 400
    q = rng.uniform(-np.pi, np.pi, (N, robot.num_arm_joints))
    v = rng.uniform(-4.0, 4.0, (N, robot.num_arm_joints))
    kin = ArmKinematics(robot)
    expected = [*_positions_and_jacobians(kin, q), *_bias_accelerations(kin, q, v)]
    got = [*terms.Positions(q), *terms.Velocities(q, v)]
    for name, e, g in zip(["p_WE", "J", "M", "J'v", "C(q, v) v"], expected, got):
        assert g.shape == e.shape, name
        # A few units in the last place of the term's largest entry (an
        # entry that is zero in exact arithmetic comes out as 1e-17 or 0).
        assert np.max(np.abs(g - e)) < 1e-14 * np.max(np.abs(e)), name


def test_plans_with_and_without_the_compiled_terms_agree(robot):
    """The reference task and 20 seeded random tasks: the same optimal
    times (to rounding) and the same refusals by either route (planned with
    BDG alone: some of the random paths sweep the arm through the
    spacecraft, which `PlanPath` refuses before planning; the terms are
    what is compared here)."""
    numeric = _numeric(robot)
    assert robot.arm_terms is not None and numeric.arm_terms is None
    context = robot.plant.CreateDefaultContext()
    shoulder = robot.arm_joints[0].frame_on_child().CalcPoseInWorld(context).translation()
    tip = robot.end_effector_frame.CalcPoseInWorld(context).translation()
    reach = float(np.linalg.norm(tip - shoulder))
    planned = 0
    for seed in range(20):
        task = campaign.RandomTask(seed, shoulder, reach)
        outcomes = []
        for which in (robot, numeric):
            try:
                outcomes.append(PlanBdg(LoadTask(task, 300, robot=which)).duration)
            except Exception as e:  # the same refusal, whichever route
                outcomes.append(f"{type(e).__name__}: {e}")
        if isinstance(outcomes[0], float):
            planned += 1
            assert outcomes[1] == pytest.approx(outcomes[0], rel=1e-12), seed
        else:
            assert outcomes[0] == outcomes[1], seed
    assert planned >= 8


def test_path_kinematics_agree_on_a_task_path(robot):
    from spacebot.path.curves import ArcPath

    path = ArcPath([2.3, 0.8, 0.6], [2.3, 0.8, 0.9], [0.3, 1.0, 0.0], 2.4)
    s = np.linspace(0.0, path.length, 501)
    a = SolvePathKinematics(robot, path, s)
    b = SolvePathKinematics(_numeric(robot), path, s)
    for name in ("q", "dq", "ddq", "p_BE", "mass_matrix", "velocity_forces"):
        x, y = getattr(a, name), getattr(b, name)
        assert np.max(np.abs(x - y)) <= 1e-12 * max(1.0, np.max(np.abs(y))), name


def test_a_walk_past_its_budget_keeps_drakes_calls(monkeypatch):
    monkeypatch.setattr(compiled_terms, "MAX_NODES", 100)
    monkeypatch.setattr(compiled_terms, "_FUNCTIONS", collections.OrderedDict())
    robot = MakeSpaceRobot()
    assert robot.arm_terms is None
    monkeypatch.undo()
    # ... and the path kinematics on a long grid are Drake's calls' own.
    from spacebot.path.curves import LinePath

    path = LinePath([2.3, 0.6, 0.4], [2.0, 0.9, 0.9])
    s = np.linspace(0.0, path.length, 200)
    a = SolvePathKinematics(robot, path, s)
    b = SolvePathKinematics(_numeric(robot), path, s)
    np.testing.assert_array_equal(a.mass_matrix, b.mass_matrix)
    np.testing.assert_array_equal(a.ddq, b.ddq)
    # The 6-DOF arm's trees are past the default budget (seconds to walk).
    assert MakeSpaceRobot(MODELS_DIR / "arm6_system.yaml").arm_terms is None


def test_a_constant_without_a_literal_is_not_compiled():
    import pydrake.symbolic as sym

    q = sym.Variable("q")
    emit = compiled_terms._Emitter({q.get_id(): "q0"})
    for e in (q + np.inf, np.inf * q, sym.Expression(np.nan) * q):
        with pytest.raises(compiled_terms._Unsupported):
            emit.operand(e)


def test_a_short_grid_keeps_drakes_calls_and_compiles_nothing():
    from spacebot.kinematics.common import COMPILED_TERMS_MIN_POINTS
    from spacebot.path.curves import LinePath

    robot = MakeSpaceRobot()
    path = LinePath([2.3, 0.6, 0.4], [2.0, 0.9, 0.9])
    short = np.linspace(0.0, path.length, COMPILED_TERMS_MIN_POINTS - 1)
    a = SolvePathKinematics(robot, path, short)
    assert "arm_terms" not in robot.__dict__  # not built for it
    b = SolvePathKinematics(_numeric(robot), path, short)
    np.testing.assert_array_equal(a.mass_matrix, b.mass_matrix)  # the same route
    SolvePathKinematics(robot, path, np.linspace(0.0, path.length, 200))
    assert robot.__dict__["arm_terms"] is not None


@pytest.mark.parametrize("system", ["arm6_system.yaml", "arm7_system.yaml"])
def test_pose_terms_match_drakes_calls_on_random_states(system):
    from spacebot.kinematics.pose_terms import PoseKinematics

    robot = MakeSpaceRobot(MODELS_DIR / system)
    terms = robot.pose_terms
    assert terms is not None
    rng = np.random.default_rng(sum(map(ord, system)))
    N, na = 300, robot.num_arm_joints
    q = rng.uniform(-np.pi, np.pi, (N, na))
    v = rng.uniform(-4.0, 4.0, (N, na))
    twin = _numeric(robot)
    twin.__dict__["pose_terms"] = None
    kin = PoseKinematics(twin)
    expected = [*kin.poses_and_jacobians(q), kin.biases(q, v, dynamics=False)[0]]
    got = [*terms.Poses(q), terms.SpatialBias(q, v)]
    for name, e, g in zip(["p_WE", "R_WE", "J", "J'v"], expected, got):
        assert g.shape == e.shape, name
        assert np.max(np.abs(g - e)) < 1e-14 * np.max(np.abs(e)), name


def test_pose_plans_with_and_without_the_compiled_terms_agree():
    """The shipped 7-DOF pose task (reaction-minimising redundancy) and the
    6-DOF one: the same kinematics to rounding, the same optimal time."""
    for url in ("package://spacebot/tasks/arm7_pose.yaml",
                "package://spacebot/tasks/arm6_pose.yaml"):
        compiled = LoadTask(url, 400)
        robot = compiled.robot
        assert robot.pose_terms is not None
        numeric = _numeric(robot)
        numeric.__dict__["pose_terms"] = None
        other = LoadTask(url, 400, robot=numeric)
        a, b = compiled.dynamics.kinematics, other.dynamics.kinematics
        for name in ("q", "dq", "ddq"):
            x, y = getattr(a, name), getattr(b, name)
            assert np.max(np.abs(x - y)) <= 1e-10 * max(1.0, np.max(np.abs(y))), name
        assert PlanPath(compiled, "bdg").duration == pytest.approx(
            PlanPath(other, "bdg").duration, rel=1e-10)


def test_a_second_robot_of_the_model_shares_the_functions_a_changed_one_does_not(
        tmp_path):
    """The compiled functions are kept under their expressions' text: a
    second instance of the paper's system gets the same functions; one whose
    forearm is 1e-12 heavier (an SDFormat copy) gets its own, and its mass
    matrix is Drake's for that model."""
    first, second = MakeSpaceRobot(), MakeSpaceRobot()
    assert second.arm_terms._positions is first.arm_terms._positions
    assert second.arm_terms._velocities is first.arm_terms._velocities
    sdf = (MODELS_DIR / "space_manipulator.sdf").read_text()
    assert sdf.count("<mass>4.0</mass>") == 2
    heavier = sdf.replace("<mass>4.0</mass>", "<mass>4.000000000004</mass>", 1)
    (tmp_path / "robot.sdf").write_text(heavier)
    system = (MODELS_DIR / "paper_system.yaml").read_text().replace(
        "package://spacebot/space_manipulator.sdf", str(tmp_path / "robot.sdf"))
    (tmp_path / "system.yaml").write_text(system)
    changed = MakeSpaceRobot(tmp_path / "system.yaml")
    assert changed.arm_terms._positions is not first.arm_terms._positions
    q = np.random.default_rng(5).uniform(-np.pi, np.pi, (100, 3))
    M_changed = changed.arm_terms.Positions(q)[2]
    M_drake = _positions_and_jacobians(ArmKinematics(changed), q)[2]
    assert np.max(np.abs(M_changed - M_drake)) < 1e-14 * np.max(np.abs(M_drake))
    assert np.max(np.abs(M_changed - first.arm_terms.Positions(q)[2])) > 0


def test_robots_built_on_threads_share_one_set_of_functions():
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(4) as pool:
        robots = list(pool.map(lambda _: MakeSpaceRobot(), range(4)))
        terms = list(pool.map(lambda r: r.arm_terms, robots))
    assert all(t is not None for t in terms)
    q = np.random.default_rng(9).uniform(-np.pi, np.pi, (80, 3))
    reference = terms[0].Positions(q)[2]
    for t in terms[1:]:
        np.testing.assert_array_equal(t.Positions(q)[2], reference)
