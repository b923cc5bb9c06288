"""A plan exported to Basilisk (`spacebot.export.basilisk`) and replayed there.

The export itself: the contract's files and columns, the on-times' impulse
against the plan's own (a fine quadrature of its jet forces), and an export
that fails leaving nothing half-written.  The replay, in Basilisk (another
team's integrator and thruster model; `bsk` in its own virtualenv,
.venv-basilisk, which `make test` makes from tests/requirements-basilisk.txt;
without it these tests skip, saying so):

- the exported spacecraft has the plant's mass, centre of mass and inertia
  (1e-9) at the start and at three seeded random arm configurations, and the
  same free-floating response to joint torques as Drake's plant (1e-6);
- the replay of the reference plan, the 16-jet plan and the 7-DOF pose plan
  ends within 1e-4 rad of the planned joint angles and moves the base as
  spacebot's own on/off simulation at the same control rate and with the same
  joint servo does (within 10 %, or 1e-5 m / 1e-5 rad); the 16-jet plan burns
  the same propellant (1 %).
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from spacebot.core.errors import ConfigError, OutputError
from spacebot.export.basilisk import (
    SERVO_KD,
    SERVO_KP,
    BasiliskPython,
    ExportBasilisk,
    ReadReplayLog,
    RunReplay,
    SystemMassProperties,
)
from spacebot.planning import LoadTask, PlanPath
from spacebot.simulation.options import VariantOptions
from spacebot.simulation.run import Simulate

ROOT = Path(__file__).resolve().parents[1]
TASKS = ROOT / "models" / "tasks"
CONTRACT_FILES = {"spacecraft.json", "thruster_on_times.csv", "joint_torques.csv",
                  "joint_trajectory.csv", "replay.py"}


BASILISK = BasiliskPython()
needs_basilisk = pytest.mark.skipif(
    BASILISK is None, reason="no Python with Basilisk: make test installs it in "
    ".venv-basilisk (or set SPACEBOT_BASILISK_PYTHON)")


def _Replay(folder, *args) -> dict:
    return RunReplay(folder, *args, python=BASILISK)


def _ReadCsv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=float)


@pytest.fixture(scope="module")
def plans():
    """The shipped plans the replay is checked on (default grids, bdg)."""
    out = {}
    for name in ("reference", "reference_rcs16", "arm7_pose"):
        out[name] = PlanPath(LoadTask(TASKS / f"{name}.yaml"), "bdg")
    return out


@pytest.fixture(scope="module")
def exports(plans, tmp_path_factory):
    folder = tmp_path_factory.mktemp("basilisk")
    return {name: ExportBasilisk(plan, folder / name) for name, plan in plans.items()}


def _SignedImpulse(plan) -> np.ndarray:
    """Each jet's planned impulse ∫F dt [N s] (signed) of the feedforward the
    simulator plays, by Simpson's rule on each of its cubic pieces (exact; no
    period, no modulation -- the export integrates per period, by
    Gauss-Legendre)."""
    trajectory = plan.FeedforwardTrajectory()
    breaks = np.asarray(trajectory.get_segment_times())
    a, b = breaks[:-1], breaks[1:]
    nj = plan.problem.robot.num_jets
    # One-sided values at the pieces' ends (the forces jump at the breaks).
    inside = 1e-12 * (b - a)
    ends = [trajectory.vector_values(x)[:nj] for x in (a + inside, (a + b) / 2, b - inside)]
    return ((ends[0] + 4 * ends[1] + ends[2]) * (b - a) / 6).sum(axis=1)


def test_the_files_and_columns_are_the_contract(exports, plans):
    export = exports["reference"]
    assert {p.name for p in export.folder.iterdir()} == CONTRACT_FILES
    robot = plans["reference"].problem.robot
    header, on = _ReadCsv(export.folder / "thruster_on_times.csv")
    # Two-way jets: two opposed valves each, + then -.
    assert header == ["t_s"] + [f"on_{j}{s}_s" for j in robot.jet_names for s in "+-"]
    np.testing.assert_allclose(on[:, 0], np.arange(len(on)) * 0.02, atol=1e-12)
    assert np.all((on[:, 1:] >= 0) & (on[:, 1:] <= 0.02 + 1e-15))
    header, tau = _ReadCsv(export.folder / "joint_torques.csv")
    assert header == ["t_s"] + [f"tau_{n}_Nm" for n in robot.motor_names]
    header, q = _ReadCsv(export.folder / "joint_trajectory.csv")
    assert header[:4] == ["t_s"] + [f"q_{n}_rad" for n in robot.motor_names]
    plan = plans["reference"]
    np.testing.assert_allclose(q[0, 1:4], plan.Evaluate([0.0])["q"][0], atol=1e-12)
    spacecraft = json.loads((export.folder / "spacecraft.json").read_text())
    assert [j["name"] for j in spacecraft["joints"]] == robot.motor_names
    assert [t["name"] for t in spacecraft["thrusters"]] == [v.name for v in export.valves]
    # The torque per period is the plan's mean: its impulse over the plan (the
    # feedforward's cubics against the exact torques along the path: 2e-5 N m s
    # apart on this grid).
    t = np.linspace(0.0, plan.duration, 200_001)
    torque = plan.Evaluate(t)["Tstar"][:, robot.num_jets:]
    np.testing.assert_allclose(tau[:, 1:].sum(axis=0) * 0.02,
                               np.trapezoid(torque, t, axis=0), atol=1e-4)


@pytest.mark.parametrize("name", ["reference", "reference_rcs16", "arm7_pose"])
def test_on_times_deliver_each_jets_planned_impulse(exports, plans, name):
    """Within one minimum impulse bit per jet (the modulator's carried
    impulse; without a minimum on-time, exactly)."""
    export, plan = exports[name], plans[name]
    jets = plan.problem.dynamics.jets
    delivered = np.zeros(jets.num_jets)
    for v, column in zip(export.valves, export.on_times.T):
        delivered[v.jet] += v.sign * v.force_N * column.sum()
    bit = np.array([jets.min_on_time_s[j] * jets.upper[j] for j in range(jets.num_jets)])
    error = np.abs(delivered - _SignedImpulse(plan))
    assert np.all(error <= bit + 1e-6), (error, bit)
    if name == "reference_rcs16":
        assert error.max() > 0.1  # measured 0.44 N s: the 20 ms bits do show


def test_an_interrupted_export_leaves_no_half_written_folder(plans, tmp_path,
                                                             monkeypatch):
    plan = plans["reference"]
    out = tmp_path / "export"
    ExportBasilisk(plan, out)
    before = (out / "thruster_on_times.csv").read_bytes()

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(shutil, "copyfile", interrupted)
    with pytest.raises(KeyboardInterrupt):
        ExportBasilisk(plan, out, control_hz=25.0)
    with pytest.raises(KeyboardInterrupt):
        ExportBasilisk(plan, tmp_path / "new")
    # The earlier export is whole and untouched, the new folder never
    # appeared, nothing is left beside them.
    assert (out / "thruster_on_times.csv").read_bytes() == before
    assert {p.name for p in out.iterdir()} == CONTRACT_FILES
    assert sorted(p.name for p in tmp_path.iterdir()) == ["export"]


def test_export_refusals(plans, tmp_path):
    plan = plans["reference"]
    with pytest.raises(ConfigError, match="--control-hz must be a positive"):
        ExportBasilisk(plan, tmp_path / "a", control_hz=0.0)
    with pytest.raises(ConfigError, match="shorter than jet A_px's minimum on-time"):
        ExportBasilisk(plans["reference_rcs16"], tmp_path / "a", control_hz=100.0)
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "notes.txt").write_text("mine")
    with pytest.raises(OutputError, match="holds other files"):
        ExportBasilisk(plan, tmp_path / "taken")
    assert (tmp_path / "taken" / "notes.txt").read_text() == "mine"


@needs_basilisk
@pytest.mark.parametrize("name", ["reference", "arm7_pose"])
def test_the_spacecraft_in_basilisk_has_the_plants_mass_properties(exports, plans,
                                                                   name):
    robot = plans[name].problem.robot
    lower, upper = robot.arm_joint_limits
    rng = np.random.default_rng(33)
    configurations = [None] + [rng.uniform(np.maximum(lower, -np.pi),
                                           np.minimum(upper, np.pi)) for _ in range(3)]
    spacecraft = json.loads((exports[name].folder / "spacecraft.json").read_text())
    configurations[0] = [j["theta_init_rad"] for j in spacecraft["joints"]]
    found = _Replay(exports[name].folder, "--mass-properties=" + ";".join(
        ",".join(repr(float(x)) for x in q) for q in configurations))
    assert len(found) == len(configurations)
    for q, theirs in zip(configurations, found):
        ours = SystemMassProperties(robot, q)
        scale = max(1.0, float(np.abs(ours["inertia_kgm2"]).max()))
        assert theirs["mass_kg"] == pytest.approx(ours["mass_kg"], rel=1e-9)
        np.testing.assert_allclose(theirs["com_B_m"], ours["com_m"], atol=1e-9)
        np.testing.assert_allclose(theirs["inertia_about_com_B_kgm2"],
                                   ours["inertia_kgm2"], atol=1e-9 * scale)


def _DrakeResponse(robot, q0, torques, period):
    """Drake's free-floating plant from rest at q0 under joint torques held
    per period (periods, na) [N m], no jets: (final arm angles, base
    position, base rotation angle)."""
    from pydrake.all import (
        DiagramBuilder,
        MultibodyPlant,
        PiecewisePolynomial,
        Simulator,
        TrajectorySource,
    )

    from spacebot.system.model import AddSpaceRobot

    builder = DiagramBuilder()
    plant = builder.AddSystem(MultibodyPlant(0.0))
    ours = AddSpaceRobot(plant, robot.system)
    breaks = np.arange(len(torques) + 1) * period
    source = builder.AddSystem(TrajectorySource(PiecewisePolynomial.ZeroOrderHold(
        breaks, np.vstack([torques, torques[-1:]]).T)))
    builder.Connect(source.get_output_port(), plant.get_actuation_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.get_mutable_integrator().set_target_accuracy(1e-11)
    context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    plant.SetPositions(context, ours.FullPositions(np.asarray(q0)))
    for k in range(1, len(breaks)):  # stop at the torque steps
        simulator.AdvanceTo(breaks[k])
    X = plant.EvalBodyPoseInWorld(context, ours.base_body)
    q = plant.GetPositions(context)[ours.arm_q_indices]
    return q, X.translation(), X.rotation().ToAngleAxis().angle()


@needs_basilisk
def test_the_free_floating_response_to_joint_torques_is_drakes(exports, plans,
                                                               tmp_path):
    """Seeded random joint torques, held over 25 periods (0.5 s), no jets, the
    servo off: Basilisk's hub and spinning bodies against Drake's plant."""
    source = exports["reference"].folder
    folder = tmp_path / "torques"
    shutil.copytree(source, folder)
    header, on = _ReadCsv(folder / "thruster_on_times.csv")
    periods = 25
    rng = np.random.default_rng(7)
    torques = rng.uniform(-2.0, 2.0, size=(periods, 3))
    t = np.arange(periods) * 0.02
    for name, table in (("thruster_on_times.csv", np.zeros((periods, on.shape[1] - 1))),
                        ("joint_torques.csv", torques)):
        with open(folder / name) as f:
            first = f.readline()
        with open(folder / name, "w") as f:
            f.write(first)
            np.savetxt(f, np.column_stack([t, table]), delimiter=",", fmt="%.17g")
    theirs = _Replay(folder, "--open-loop")
    spacecraft = json.loads((folder / "spacecraft.json").read_text())
    q0 = [j["theta_init_rad"] for j in spacecraft["joints"]]
    q, p, angle = _DrakeResponse(plans["reference"].problem.robot, q0, torques, 0.02)
    np.testing.assert_allclose(theirs["final_joint_angles_rad"], q, atol=1e-6)
    assert theirs["max_base_rotation_rad"] >= angle - 1e-6  # its maximum over time
    log = ReadReplayLog(folder)
    assert log["base_rotation_rad"][-1] == pytest.approx(angle, abs=1e-6)
    assert log["base_displacement_m"][-1] == pytest.approx(np.linalg.norm(p), abs=1e-6)


def _Close(theirs, ours, floor):
    return abs(theirs - ours) <= max(0.10 * abs(ours), floor)


@needs_basilisk
@pytest.mark.parametrize("name", ["reference", "reference_rcs16",
                                  pytest.param("arm7_pose", marks=pytest.mark.long)])
def test_the_replay_flies_as_spacebots_on_off_simulation(exports, plans, name):
    plan = plans[name]
    replay = _Replay(exports[name].folder)
    # Error control at 1e-6: the servo is stiff on the 7-DOF arm's light wrist
    # (at 1e-9 its simulation takes 43 s, for base motions 3e-8 relative apart).
    options = VariantOptions("pwm", plan.problem.actuation, pwm_hz=50.0,
                             joint_kp=SERVO_KP, joint_kd=SERVO_KD, accuracy=1e-6)
    ours = Simulate(plan, "pwm", options)
    planned = plan.Evaluate([plan.duration])["q"][0]
    np.testing.assert_allclose(replay["final_joint_angles_rad"], planned, atol=1e-4)
    assert _Close(replay["max_base_displacement_m"], ours.max_base_displacement_m, 1e-5), (
        replay["max_base_displacement_m"], ours.max_base_displacement_m)
    assert _Close(replay["max_base_rotation_rad"], ours.max_base_rotation_rad, 1e-5), (
        replay["max_base_rotation_rad"], ours.max_base_rotation_rad)
    if plan.problem.dynamics.jets.has_isp:
        assert replay["propellant_kg"] == pytest.approx(ours.propellant_kg, rel=0.01)
    else:
        assert replay["propellant_kg"] is None


def test_cli_export(tmp_path):
    out = tmp_path / "cli"
    run = subprocess.run([sys.executable, "-m", "spacebot", "export",
                          str(TASKS / "reference.yaml"), "--to", "basilisk", "--out",
                          str(out), "--control-hz", "25", "--grid-points", "200", "--json"],
                         capture_output=True, text=True, check=False)
    assert run.returncode == 0, run.stderr
    summary = json.loads(run.stdout)
    assert summary["control_hz"] == 25.0 and summary["to"] == "basilisk"
    assert {p.name for p in out.iterdir()} == CONTRACT_FILES
    spacecraft = json.loads((out / "spacecraft.json").read_text())
    assert spacecraft["replay"]["control_period_s"] == pytest.approx(0.04)


@pytest.mark.parametrize("task", sorted(TASKS.glob("*.yaml")), ids=lambda p: p.stem)
def test_every_shipped_task_exports(task, tmp_path, request):
    """Every shipped task (move tasks: their found path; the reaction-wheel
    tasks in held mode, as their own mode is refused) exports, its on-times
    within the period and the spacecraft's mass the plant's.  The move tasks
    (a path search each, 6-13 s) export in make test-long."""
    from spacebot.search import LoadTask as LoadAnyTask

    if "move" in task.stem and not request.config.getoption("campaign_tasks"):
        pytest.skip("the move tasks' exports run in make test-long (--campaign-tasks)")

    problem = LoadAnyTask(task)
    if problem.actuation.uses_wheels:
        problem = LoadAnyTask(task, mode="held")
    plan = PlanPath(problem, "bdg", None)
    export = ExportBasilisk(plan, tmp_path / task.stem)
    assert {p.name for p in export.folder.iterdir()} == CONTRACT_FILES
    assert np.all((export.on_times >= 0) & (export.on_times <= 0.02 + 1e-15))
    if not problem.actuation.uses_jets:  # free floating: the jets stay shut
        assert not export.on_times.any()
    spacecraft = json.loads((export.folder / "spacecraft.json").read_text())
    masses = spacecraft["hub"]["mHub_kg"] + sum(j["mass_kg"] for j in spacecraft["joints"])
    assert masses == pytest.approx(spacecraft["system_at_start"]["mass_kg"], rel=1e-12)
    assert len(spacecraft["joints"]) == problem.robot.num_arm_joints


@needs_basilisk
@pytest.mark.parametrize("args, words", [
    (["--mass-properties=1,2"], "2 joint angles given, the arm has 3"),
    (["--mass-properties=a,b,c"], "could not convert string to float"),
    (["--step=0"], "--step must be a positive number of seconds"),
])
def test_replay_bad_inputs_say_one_line(exports, args, words):
    run = subprocess.run([BASILISK, str(exports["reference"].folder / "replay.py"),
                          str(exports["reference"].folder), *args],
                         capture_output=True, text=True, check=False,
                         env=os.environ | {"MPLBACKEND": "Agg"})
    assert run.returncode == 2
    last = run.stderr.strip().splitlines()[-1]
    assert last.startswith("replay: error:") and words in last
    assert "Traceback" not in run.stderr


@needs_basilisk
def test_replay_of_a_folder_that_is_no_export(tmp_path, exports):
    run = subprocess.run([BASILISK, str(exports["reference"].folder / "replay.py"),
                          str(tmp_path)], capture_output=True, text=True, check=False,
                         env=os.environ | {"MPLBACKEND": "Agg"})
    assert run.returncode == 2 and "no spacecraft.json (not an export)" in run.stderr
