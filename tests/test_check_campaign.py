"""`check` judges every layout and mode (spacebot.analysis.check).

Random one-way reaction control systems (the generator of
tests/test_thruster_campaign.py, its seeds and paths): each layout's own
time-optimal plan, run 1 % faster (t -> t / 1.01, so S' x 1.01 and S'' x
1.01^2), is infeasible by exactly 1.01^2 = 1.0201 (the demand of a path
without torque-speed lines scales as the speed squared), run 1 % slower is
feasible, and the plan itself is feasible at use 1 -- read from a plan file
(.npz) and from its feedforward CSV (`plan --csv`, read as the plan's
piecewise-quadratic S(t)).  Where the faster motion's base wrench is out of
the jets' reach the summary says where and charges no propellant; it never
replaces the verdict.

Reaction wheels: `check` of a wheel plan charges the jets nothing and agrees
with `plan` on every wheel and motor use.

`make test` runs CI_LAYOUTS layouts; ``--campaign-tasks N`` runs N of them
(the option `make test-long` passes to the campaigns).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from spacebot import cli
from spacebot.analysis.check import CheckMotion
from spacebot.analysis.motion import LoadMotion, ScaleMotion
from spacebot.config.files import MODELS_DIR
from spacebot.planning import LoadTask, PlanPath
from spacebot.system.model import MakeSpaceRobot

sys.path.insert(0, str(Path(__file__).parent))
import test_thruster_campaign as thrusters  # noqa: E402  (its layouts; not its hooks)

CI_LAYOUTS = 6
GRID = 250
FASTER, SLOWER = 1 / 1.01, 1.01  # time scales: 1 % faster, 1 % slower
RATIO_TOLERANCE = 1e-6
TASKS = MODELS_DIR / "tasks"


def pytest_generate_tests(metafunc):
    if "layout" in metafunc.fixturenames:
        count = metafunc.config.getoption("campaign_tasks") or CI_LAYOUTS
        metafunc.parametrize("layout", range(count))


_ONE_WAY_SEEDS: list = []
_NEXT_SEED = [0]


def _one_way_seed(index: int) -> int:
    """The index-th seed (from 0) of the thruster campaign whose layout has
    only one-way jets (about two in three do); found once."""
    import tempfile

    with tempfile.TemporaryDirectory() as folder:
        while len(_ONE_WAY_SEEDS) <= index:
            seed = _NEXT_SEED[0]
            rng = np.random.default_rng(7000 + seed)
            system = yaml.safe_load(thrusters._random_system(rng, Path(folder))
                                    .read_text())
            if all(j["min_force_N"] == 0 for j in system["jets"]):
                _ONE_WAY_SEEDS.append(seed)
            _NEXT_SEED[0] = seed + 1
    return _ONE_WAY_SEEDS[index]


def _layout(seed: int, folder: Path):
    """The campaign's system file of a seed and its path's task file."""
    rng = np.random.default_rng(7000 + seed)
    system = thrusters._random_system(rng, folder)
    return system, TASKS / f"{('reference', 'line')[seed % 2]}.yaml"


def _verdicts(problem, motion) -> dict:
    """{time scale: CheckResult} of the motion as given, 1 % faster and 1 %
    slower."""
    return {c: CheckMotion(problem, motion if c == 1.0 else ScaleMotion(motion, c),
                           compute_optimal=False) for c in (1.0, FASTER, SLOWER)}


def _assert_verdicts(results: dict, where: str) -> dict:
    """The plan at use 1, 1 % faster at 1.0201, 1 % slower feasible;
    returns the deviations."""
    plan, fast, slow = results[1.0], results[FASTER], results[SLOWER]
    assert plan.feasible, f"{where}: {plan.status}"
    assert plan.worst_ratio == pytest.approx(1.0, abs=RATIO_TOLERANCE), where
    assert not fast.feasible, f"{where}: {fast.status}"
    assert fast.worst_ratio == pytest.approx(1.0201, abs=RATIO_TOLERANCE), where
    assert fast.min_time_scale == pytest.approx(1.01, rel=RATIO_TOLERANCE), where
    assert slow.feasible, f"{where}: {slow.status}"
    assert slow.worst_ratio == pytest.approx(1 / 1.0201, abs=RATIO_TOLERANCE), where
    # The summary gives the verdict whatever the jets can allocate; where
    # the wrench is out of reach it says so and charges no propellant.
    for r in results.values():
        summary = json.loads(json.dumps(r.Summary(), allow_nan=False))
        assert summary["feasible"] is r.feasible
        assert summary["worst_ratio"] == r.worst_ratio
    assert plan.UnachievableWrench() is None
    assert plan.Summary()["total_impulse_Ns"] > 0
    out = fast.UnachievableWrench()
    assert out is not None and out["samples"] >= 1, where
    assert out["worst_use"] == pytest.approx(fast.worst_ratio, rel=1e-12)
    assert out["first_time_s"] <= fast.worst_time_s <= out["last_time_s"]
    assert fast.Summary()["total_impulse_Ns"] is None
    assert np.isnan(fast.jet_forces[~fast.jet_wrench_achievable]).all()
    assert np.isfinite(fast.jet_forces[fast.jet_wrench_achievable]).all()
    return {"plan": abs(plan.worst_ratio - 1.0), "fast": abs(fast.worst_ratio - 1.0201),
            "slow": slow.worst_ratio}


def test_one_way_layout_check_gives_its_verdict(layout, tmp_path):
    seed = _one_way_seed(layout)
    system, task = _layout(seed, tmp_path)
    robot = MakeSpaceRobot(system)
    assert np.all(robot.jets.one_way) and not robot.jets.linear_allocation
    problem = LoadTask(task, GRID, robot=robot)
    plan = PlanPath(problem, "bdg")
    plan.Save(tmp_path / "plan.npz")
    plan.SaveFeedforwardCsv(tmp_path / "plan.csv")
    numbers = {}
    for name in ("plan.npz", "plan.csv"):
        motion = LoadMotion(tmp_path / name, problem)
        numbers[name] = _assert_verdicts(_verdicts(problem, motion),
                                         f"seed {seed}, {name}")
    # The 1 % faster timing law saved and read back: the same verdict.
    fast = ScaleMotion(LoadMotion(tmp_path / "plan.csv", problem), FASTER)
    fast.Save(tmp_path / "fast.csv")
    again = CheckMotion(problem, LoadMotion(tmp_path / "fast.csv", problem),
                        compute_optimal=False)
    assert again.worst_ratio == pytest.approx(1.0201, abs=RATIO_TOLERANCE)
    print(f"seed {seed}: {json.dumps(numbers)}")


# --- the shipped tasks through the command line ------------------------------------


def _cli_json(capsys, *argv) -> dict:
    assert cli.main(list(argv)) == 0
    return json.loads(capsys.readouterr().out)


def test_reference_rcs16_plan_csv_checks_as_its_plan(tmp_path, capsys):
    task = str(TASKS / "reference_rcs16.yaml")
    grid = ["--grid-points", "400"]
    planned = _cli_json(capsys, "plan", task, *grid, "--csv", str(tmp_path / "p.csv"),
                        "--json")
    data = _cli_json(capsys, "check", task, "--motion", str(tmp_path / "p.csv"), *grid,
                     "--json")
    assert data["feasible"] is True and data["motion_kind"] == "timing law"
    assert data["worst_ratio"] == pytest.approx(1.0, abs=RATIO_TOLERANCE)
    assert data["min_time_scale"] == pytest.approx(1.0, abs=RATIO_TOLERANCE)
    assert data["time_s"] == pytest.approx(planned["time_s"], rel=1e-9)
    assert data["unachievable_wrench"] is None
    assert data["total_impulse_Ns"] == pytest.approx(planned["total_impulse_Ns"],
                                                     rel=1e-2)
    # 1 % faster: the verdict, the worst limit and the slow-down; no propellant
    # where the wrench is out of reach.
    problem = LoadTask(task, 400)
    ScaleMotion(LoadMotion(tmp_path / "p.csv", problem), FASTER).Save(
        tmp_path / "fast.csv")
    data = _cli_json(capsys, "check", task, "--motion", str(tmp_path / "fast.csv"),
                     *grid, "--json")
    assert data["feasible"] is False
    assert data["worst_ratio"] == pytest.approx(1.0201, abs=RATIO_TOLERANCE)
    assert data["min_time_scale"] == pytest.approx(1.01, rel=RATIO_TOLERANCE)
    assert "+" in data["worst_limit"]  # a facet of the jets' wrench set
    assert data["unachievable_wrench"]["samples"] >= 1
    assert data["total_impulse_Ns"] is None and data["propellant_kg"] is None
    assert data["first_violation"]["time_s"] == pytest.approx(
        data["unachievable_wrench"]["first_time_s"])


def _wheel_agreement(problem, plan, result) -> float:
    """The largest relative difference between the check's peak use of every
    wheel and motor limit (rows and momentum bounds) and the plan's own."""
    dyn = problem.dynamics
    planned = dict(zip(dyn.limit_names, plan.LimitUse().max(axis=0)))
    planned.update(zip(dyn.speed_bounds.names, plan.SpeedUse().max(axis=0)))
    checked = result.PeakUse()
    assert set(checked) == set(planned)
    return max(abs(checked[n] - planned[n]) / max(planned[n], 1e-300) for n in planned)


def test_reference_wheels_check_charges_no_jets(tmp_path, capsys):
    """The plan file checked in the task's own mode (``mode: wheels``), its
    CSV with ``--mode wheels``: no jet impulse or force, and the plan's
    wheel torques, wheel momenta and motor torques and uses."""
    task = str(TASKS / "reference_wheels.yaml")
    grid = ["--grid-points", "300"]
    planned = _cli_json(capsys, "plan", task, *grid, "--save", str(tmp_path / "p.npz"),
                        "--csv", str(tmp_path / "p.csv"), "--json")
    assert planned["total_impulse_Ns"] == 0.0
    problem = LoadTask(task, 300)
    assert problem.actuation.uses_wheels and not problem.actuation.uses_jets
    plan = PlanPath(problem, "bdg")
    for name, mode, rel in (("p.npz", [], 1e-12), ("p.csv", ["--mode", "wheels"], 1e-6)):
        data = _cli_json(capsys, "check", task, "--motion", str(tmp_path / name), *grid,
                         *mode, "--json")
        assert data["mode"] == "wheels"
        assert data["feasible"] is True
        assert data["worst_ratio"] == pytest.approx(1.0, abs=RATIO_TOLERANCE)
        assert data["total_impulse_Ns"] == 0.0 and data["propellant_kg"] in (0.0, None)
        assert data["peak_jet_force_N"] == [0.0] * len(planned["peak_jet_force_N"])
        assert data["unachievable_wrench"] is None
        for key in ("peak_wheel_torque_Nm", "peak_wheel_momentum_Nms",
                    "peak_joint_torque_Nm"):
            assert data[key] == pytest.approx(planned[key], rel=rel), key
        result = CheckMotion(problem, LoadMotion(tmp_path / name, problem),
                             compute_optimal=False)
        assert _wheel_agreement(problem, plan, result) <= rel
    result.SaveFeedforwardCsv(tmp_path / "ff.csv")
    header = (tmp_path / "ff.csv").read_text().splitlines()[0].split(",")
    assert [h for h in header if h.startswith("tau_rw")] == [
        "tau_rw_x_Nm", "tau_rw_y_Nm", "tau_rw_z_Nm"]


@pytest.mark.parametrize("seed", [0, 1])
def test_wheels_on_a_random_one_way_layout(seed, tmp_path):
    """A random one-way layout given the paper's reaction wheels, planned with
    the jets off: the check charges the jets nothing (the old check asked
    them for the wheels' torque, out of their reach, and refused) and agrees
    with the plan on every wheel and motor use; 1 % faster breaks a limit."""
    seed = _one_way_seed(seed)
    system, task = _layout(seed, tmp_path)
    config = yaml.safe_load(system.read_text())
    wheels = yaml.safe_load((MODELS_DIR / "paper_system_wheels.yaml").read_text())
    config["reaction_wheels"] = wheels["reaction_wheels"]
    system.write_text(yaml.safe_dump(config))
    problem = LoadTask(task, GRID, robot=MakeSpaceRobot(system), mode="wheels")
    assert problem.actuation.uses_wheels and not problem.actuation.uses_jets
    plan = PlanPath(problem, "bdg")
    result = CheckMotion(problem, plan, compute_optimal=False)
    assert result.feasible
    assert result.worst_ratio == pytest.approx(1.0, abs=RATIO_TOLERANCE)
    assert _wheel_agreement(problem, plan, result) <= 1e-12
    summary = result.Summary()
    assert summary["total_impulse_Ns"] == 0.0 and summary["unachievable_wrench"] is None
    assert not np.any(result.jet_forces)
    assert summary["peak_wheel_torque_Nm"] == pytest.approx(
        plan.Summary()["peak_wheel_torque_Nm"], rel=1e-12)
    fast = CheckMotion(problem, plan.WithTimeScale(FASTER), compute_optimal=False)
    assert not fast.feasible and fast.worst_ratio > 1.01
    assert fast.Summary()["total_impulse_Ns"] == 0.0


def test_figures_of_a_redundant_layout_and_of_wheels(tmp_path):
    """The limit-use figure of a layout with hundreds of facets draws the
    MAX_TRACES most used (the worst among them); with wheels the top panel of
    the feedforward is the wheels' torques."""
    from spacebot.plots import check as plots

    system, task = _layout(_one_way_seed(0), tmp_path)
    problem = LoadTask(task, 150, robot=MakeSpaceRobot(system))
    plan = PlanPath(problem, "bdg")
    fast = CheckMotion(problem, plan.WithTimeScale(FASTER), compute_optimal=False)
    assert len(fast.limit_names) > 100 + plots.MAX_TRACES
    fig, ax = plots.PlotCheckLimitUse(fast)
    traces = [line for line in ax.get_lines() if line.get_label() != "capability"
              and not line.get_label().startswith("first violation")]
    assert len(traces) == plots.MAX_TRACES
    assert max(line.get_ydata().max() for line in traces) == pytest.approx(
        fast.worst_ratio, rel=1e-12)
    plots.PlotCheckFeedforward(fast)  # jet forces missing where out of reach
    wheels = LoadTask(TASKS / "reference_wheels.yaml", 150)
    result = CheckMotion(wheels, PlanPath(wheels, "bdg"), compute_optimal=False)
    fig, axes = plots.PlotCheckFeedforward(result)
    assert axes[0].get_ylabel().startswith("wheel torque")
    import matplotlib.pyplot as plt

    plt.close("all")
