"""The path search (`spacebot.search`): a move task's fastest collision-free path.

Independent checks: every reported time is the ordinary planner's on an
ordinary task built here (the guesses' paths, the written task), the
clearance is the certified one of `PathClearance`, and the found motion is
flown open loop in the full nonlinear model.
"""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from spacebot.config.files import resolve_url
from spacebot.config.task import (
    EndpointConfig,
    LinePathConfig,
    MoveConfig,
    PathConfig,
    TaskConfig,
    load_task_config,
)
from spacebot.core.errors import CollisionError, ConfigError, UnreachableError
from spacebot.planning import PlanPath
from spacebot.planning import problem as planning_problem
from spacebot.planning.clearance import PathClearance
from spacebot.search import (
    FindMotion,
    LoadTask,
    RefineOptions,
    StartingGuesses,
    WriteFoundTask,
)
from spacebot.simulation.run import Simulate
from spacebot.system.model import MakeSpaceRobot

REFERENCE_MOVE = resolve_url("package://spacebot/tasks/reference_move.yaml")


@pytest.fixture(scope="module")
def reference_move():
    problem = LoadTask(REFERENCE_MOVE)
    return problem, PlanPath(problem, "bdg")


def test_reference_move_is_found_under_two_seconds(reference_move):
    problem, plan = reference_move
    search = problem.path_search
    assert search.found == "refined"
    assert plan.duration == search.time_s
    assert search.time_s <= 2.0
    # Never slower than a starting guess; the Cartesian line's time is the
    # planner's on that line as an ordinary task.
    assert search.time_s <= min(g.time_s for g in search.guesses if g.time_s)
    names = [g.name for g in search.guesses]
    assert names[:2] == ["joint_line", "cartesian_line"]
    config = load_task_config(REFERENCE_MOVE)
    line = copy.deepcopy(config)
    line.move = None
    line.path = PathConfig(line=LinePathConfig(start=[2.0, 1.0, -0.4],
                                               end=[2.9, -0.5, -0.5]))
    line_time = PlanPath(planning_problem.LoadTask(line), "bdg").duration
    assert search.guesses[1].time_s == pytest.approx(line_time, rel=1e-12)
    assert line_time == pytest.approx(3.800, abs=1e-3)
    # Collision-free with clearance_m 0.05: the certified bound, again.
    clearance = PathClearance(problem)
    assert clearance.lower_bound_m >= 0.05
    assert plan.clearance.min_clearance_m == pytest.approx(clearance.min_clearance_m)
    # Its ends are the move's: the tip at start and goal.
    p = problem.dynamics.kinematics.p_BE
    np.testing.assert_allclose(p[0], [2.0, 1.0, -0.4], atol=1e-9)
    np.testing.assert_allclose(p[-1], [2.9, -0.5, -0.5], atol=1e-9)


def test_written_path_replans_to_the_reported_time(reference_move, tmp_path):
    problem, plan = reference_move
    out = tmp_path / "found.yaml"
    WriteFoundTask(problem.path_search, out, source="reference_move.yaml")
    written = load_task_config(out)
    assert written.move is None and written.path.joint_spline is not None
    again = PlanPath(planning_problem.LoadTask(out), "bdg")
    assert abs(again.duration - problem.path_search.time_s) <= 1e-6


def test_found_motion_flies_open_loop(reference_move):
    _, plan = reference_move
    result = Simulate(plan, "nominal")
    assert result.max_base_displacement_m <= 1e-6
    assert result.max_path_error_m <= 1e-4


def _move(start, goal, system="package://spacebot/paper_system.yaml", **keys):
    config = TaskConfig(system=system, **keys)
    config.move = MoveConfig(start=start, goal=goal)
    return config


def _search(config, seed=0, iterations=6):
    robot = MakeSpaceRobot(config.system)

    def load(ordinary):
        return planning_problem.LoadTask(ordinary, robot=robot)

    return FindMotion(config, load, robot, seed=seed,
                      options=RefineOptions(max_iterations=iterations))


def test_search_is_deterministic_for_a_seed():
    config = _move(EndpointConfig(point=[2.2, 0.8, -0.9]),
                   EndpointConfig(point=[2.8, -0.6, -0.3]), clearance_m=0.02)
    first, second = _search(config, iterations=3), _search(config, iterations=3)
    assert first.time_s == second.time_s
    assert first.config == second.config
    # Another seed draws other bumped guesses.
    robot = MakeSpaceRobot(config.system)
    other = StartingGuesses(config, robot, first.start_q, first.goal_q, seed=1)
    assert [g.config for g in other[2:]] != [g.config for g in first.guesses[2:]]
    assert [g.config for g in other[:2]] == [g.config for g in first.guesses[:2]]


def test_a_goal_inside_the_bus_is_refused():
    config = _move(EndpointConfig(point=[2.0, 1.0, -0.4]),
                   EndpointConfig(point=[1.3, 0.2, -0.2]))
    with pytest.raises(CollisionError, match=r"move\.goal: the arm there is in collision"):
        _search(config)


def test_a_goal_out_of_reach_is_refused():
    config = _move(EndpointConfig(point=[2.0, 1.0, -0.4]),
                   EndpointConfig(point=[6.0, 0.0, 0.0]))
    with pytest.raises(UnreachableError, match=r"move\.goal: .*out of reach"):
        _search(config)


def test_start_equal_to_goal_is_refused():
    config = _move(EndpointConfig(point=[2.0, 1.0, -0.4]),
                   EndpointConfig(point=[2.0, 1.0, -0.4]))
    with pytest.raises(ConfigError, match="start and goal are the same"):
        _search(config)


def _random_pairs(seed: int, count: int):
    """Seeded start/goal tip points across the 3-DOF arm's workspace in front
    of the spacecraft (x in 1.9..3.1 m, |y| <= 1, z in -1..0.2 m)."""
    rng = np.random.default_rng(seed)
    return [(rng.uniform([1.9, -1.0, -1.0], [3.1, 1.0, 0.2]),
             rng.uniform([1.9, -1.0, -1.0], [3.1, 1.0, 0.2])) for _ in range(count)]


def CheckRandomMove(config, tmp_path, iterations):
    """A found motion: collision-free (certified), never slower than its best
    guess, re-planned from its written task to its time; (its time, the
    Cartesian line's or None)."""
    try:
        search = _search(config, iterations=iterations)
    except (UnreachableError, CollisionError) as e:
        return None, str(e)
    out = tmp_path / "found.yaml"
    WriteFoundTask(search, out)
    problem = planning_problem.LoadTask(out)
    plan = PlanPath(problem, "bdg")
    assert abs(plan.duration - search.time_s) <= 1e-6
    assert PathClearance(problem).lower_bound_m >= config.clearance_m
    best = min(g.time_s for g in search.guesses if g.time_s is not None)
    assert search.time_s <= best
    cartesian = next((g.time_s for g in search.guesses if g.name == "cartesian_line"),
                     None)
    return search.time_s, cartesian


def test_a_random_move(tmp_path):
    """One seeded random pair here; 30 in make test-long
    (tests/test_search_campaign.py)."""
    start, goal = _random_pairs(30, 1)[0]
    config = _move(EndpointConfig(point=start.tolist()), EndpointConfig(
        point=goal.tolist()), clearance_m=0.02)
    CheckRandomMove(config, tmp_path, iterations=4)


def test_cli_plan_of_a_move_task(tmp_path, capsys):
    from spacebot.cli.app import main

    out = tmp_path / "found.yaml"
    assert main(["plan", str(REFERENCE_MOVE), "--grid-points", "1000", "--json",
                 "--write-path", str(out)]) == 0
    summary = json.loads(capsys.readouterr().out)
    search = summary["path_search"]
    assert set(search) >= {"guesses", "time_s", "evaluations", "search_s"}
    assert [set(g) >= {"name", "time_s"} for g in search["guesses"]]
    assert search["time_s"] == summary["time_s"] <= 2.0
    assert search["evaluations"] > len(search["guesses"]) and search["search_s"] > 0
    assert main(["plan", str(out), "--grid-points", "1000", "--json"]) == 0
    again = json.loads(capsys.readouterr().out)
    assert abs(again["time_s"] - summary["time_s"]) <= 1e-6
    assert "path_search" not in again


def test_search_figures_draw_every_path(reference_move):
    import matplotlib.pyplot as plt

    from spacebot.planning.clearance import SceneOf
    from spacebot.plots.search import PlotMoveCosts, PlotMovePhasePlanes, PlotMoveScene

    problem, plan = reference_move
    plans = {g.name: g.plan for g in problem.path_search.guesses if g.plan is not None}
    plans["found"] = plan
    fig, ax = PlotMoveScene(SceneOf(problem.robot), plans)
    lines = {line.get_gid(): line for line in ax.get_lines() if line.get_gid()}
    x, y, z = lines["tip_path_found"].get_data_3d()
    np.testing.assert_allclose(np.column_stack([x, y, z]),
                               problem.dynamics.kinematics.p_BE)
    assert {f"tip_path_{n}" for n in plans} <= set(lines)
    fig2, ax2 = PlotMovePhasePlanes(plans)
    assert len(ax2.get_lines()) == len(plans)
    fig3, axes = PlotMoveCosts(plans)
    heights = [p.get_height() for p in axes[0].patches]
    assert heights == pytest.approx([p.duration for p in plans.values()])
    for f in (fig, fig2, fig3):
        plt.close(f)


def test_every_command_takes_a_move_task(reference_move, tmp_path, capsys):
    """simulate, check, compare and montecarlo on the move task fly the found
    path (in this process the fixture's search is reused, so each costs its
    own work only)."""
    from spacebot.cli.app import main

    problem, plan = reference_move
    task = str(REFERENCE_MOVE)

    def run(*argv):
        assert main(list(argv)) == 0
        return json.loads(capsys.readouterr().out)

    sim = run("simulate", task, "--grid-points", "1000", "--json")
    assert sim["plan_duration_s"] == pytest.approx(plan.duration, rel=1e-12)
    assert sim["max_base_displacement_m"] <= 1e-6
    saved = tmp_path / "plan.npz"
    assert main(["plan", task, "--grid-points", "1000", "--save", str(saved)]) == 0
    capsys.readouterr()
    check = run("check", task, "--grid-points", "1000", "--motion", str(saved), "--json")
    assert check["feasible"] is True
    compare = run("compare", task, "--modes", "held", "--json")
    assert compare["results"]["held"]["time_s"] == pytest.approx(plan.duration, rel=1e-12)
    mc = run("montecarlo", task, "--runs", "1", "--seed", "1", "--workers", "1", "--json",
             "--out", str(tmp_path / "mc"))
    assert mc["plan_time_s"] == pytest.approx(plan.duration, rel=1e-12) and mc["runs"] == 1


def test_written_task_names_a_shipped_system_by_its_url(tmp_path):
    """A found path on a shipped system is written with its package:// URL (it
    loads from any folder); another system relative to the file."""
    from spacebot.search import PathSearch

    config = load_task_config(resolve_url("package://spacebot/tasks/arm7_move.yaml"))
    config.move = None
    config.path = PathConfig(line=LinePathConfig(start=[3.35, 0.6, -0.54],
                                                 end=[2.4, -0.2, -1.0]))
    search = PathSearch(guesses=[], time_s=1.0, evaluations=0, search_s=0.0, found="x",
                        config=config, start_q=np.zeros(7), goal_q=np.zeros(7))
    out = tmp_path / "deep" / "found.yaml"
    WriteFoundTask(search, out)
    assert load_task_config(out).system.endswith("arm7_system.yaml")
    assert "system: package://spacebot/arm7_system.yaml" in out.read_text()
    own = tmp_path / "own_system.yaml"
    own.write_text((resolve_url("package://spacebot/paper_system.yaml")).read_text())
    config.system = str(own)
    WriteFoundTask(search, out)
    assert "system: ../own_system.yaml" in out.read_text()
    assert "for the move task:" in out.read_text()
