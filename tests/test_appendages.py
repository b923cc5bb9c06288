"""Flexible appendages (`spacebot.system.appendages`): the declared mode with
the spacecraft clamped, the coupled mode free-floating, the rigid limit, and
the planning model's lumped masses."""

import os

import numpy as np
import pytest
import yaml
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import Simulator

from spacebot.config.files import MODELS_DIR
from spacebot.planning import LoadTask, PlanPath
from spacebot.simulation import Simulate, SimulationOptions
from spacebot.system.appendages import AddAppendageBodies, CoupledFrequencies
from spacebot.system.model import ConfigureParser, MakeSpaceRobot

FLEXIBLE = os.fspath(MODELS_DIR / "arm7_flexible_system.yaml")
RIGID = os.fspath(MODELS_DIR / "arm7_system.yaml")


def _measured_mode(t, x):
    """Natural frequency [Hz] and damping ratio of a free decaying
    oscillation x(t), from its upward zero crossings (linearly interpolated)
    and the logarithmic decrement of its peaks."""
    up = np.nonzero((x[:-1] < 0) & (x[1:] >= 0))[0]
    crossings = t[up] - x[up] * (t[up + 1] - t[up]) / (x[up + 1] - x[up])
    period = np.mean(np.diff(crossings))
    peaks = [np.max(np.abs(x[(t >= a) & (t < b)]))
             for a, b in zip(crossings[:-1], crossings[1:])]
    delta = np.log(peaks[0] / peaks[-1]) / (len(peaks) - 1)
    zeta = delta / np.sqrt(4 * np.pi**2 + delta**2)
    wd = 2 * np.pi / period
    return wd / np.sqrt(1 - zeta**2) / (2 * np.pi), zeta


def _free_oscillation(plant, q0, duration, num=2001):
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q0)
    plant.get_actuation_input_port().FixValue(context, np.zeros(plant.num_actuated_dofs()))
    simulator = Simulator(plant, context)
    simulator.get_mutable_integrator().set_target_accuracy(1e-10)
    times = np.linspace(0.0, duration, num)
    states = []
    for t in times:
        simulator.AdvanceTo(t)
        states.append(plant.GetPositions(context).copy())
    return times, np.array(states)


def test_clamped_mode_is_the_declared_frequency_and_damping():
    # The spacecraft welded to the world: each wing a damped oscillator.
    robot = MakeSpaceRobot(FLEXIBLE, flexible=True)
    plant = MultibodyPlant(time_step=0.0)
    plant.mutable_gravity_field().set_gravity_vector(np.zeros(3))
    parser = Parser(plant)
    ConfigureParser(parser)
    parser.AddModels(os.fspath(MODELS_DIR / "arm7_manipulator.sdf"))
    base = plant.GetBodyByName("spacecraft")
    plant.WeldFrames(plant.world_frame(), base.body_frame(), RigidTransform())
    joints = AddAppendageBodies(plant, robot.appendages, base.model_instance(), True,
                                FLEXIBLE)
    plant.Finalize()
    q0 = np.zeros(plant.num_positions())
    q0[joints[0].position_start()] = 0.01
    t, q = _free_oscillation(plant, q0, 20.0)
    for i, joint in enumerate(joints):
        if i == 0:
            f, zeta = _measured_mode(t, q[:, joint.position_start()])
            declared = robot.config.appendages[i]
            assert f == pytest.approx(declared.frequency_Hz, rel=0.01)
            assert zeta == pytest.approx(declared.damping_ratio, rel=0.01)
        else:  # the other wing does not move: clamped, nothing couples them
            assert np.abs(q[:, joint.position_start()]).max() < 1e-12


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_seeded_random_appendages_have_their_declared_mode(tmp_path, seed):
    # A random hinge (point, axis), mass, centre of mass, inertia, frequency
    # and damping on the paper's spacecraft, clamped: the declared mode.
    rng = np.random.default_rng(seed)
    system = yaml.safe_load(open(MODELS_DIR / "paper_system.yaml"))
    system["model"] = os.fspath(MODELS_DIR / "space_manipulator.sdf")
    mass = float(rng.uniform(1.0, 10.0))
    a, b, c = rng.uniform(0.1, 2.0, 3)  # a solid box's edges: a body's inertia
    moments = mass / 12 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
    declared = {"frequency_Hz": float(rng.uniform(0.1, 2.0)),
                "damping_ratio": float(rng.uniform(0.0, 0.05))}
    system["appendages"] = [{
        "name": "wing", "body": system["base_body"],
        "hinge_point_B_m": rng.uniform(-1, 1, 3).tolist(),
        "hinge_axis_B": rng.normal(size=3).tolist(),
        "mass_kg": mass,
        "com_B_m": rng.uniform(-2, 2, 3).tolist(),
        "inertia_kgm2": moments.tolist(), **declared}]
    path = tmp_path / "system.yaml"
    path.write_text(yaml.safe_dump(system))
    robot = MakeSpaceRobot(path, flexible=True)
    plant = MultibodyPlant(time_step=0.0)
    plant.mutable_gravity_field().set_gravity_vector(np.zeros(3))
    parser = Parser(plant)
    ConfigureParser(parser)
    parser.AddModels(system["model"])
    base = plant.GetBodyByName(system["base_body"])
    plant.WeldFrames(plant.world_frame(), base.body_frame(), RigidTransform())
    joint, = AddAppendageBodies(plant, robot.appendages, base.model_instance(), True,
                                os.fspath(path))
    plant.Finalize()
    q0 = np.zeros(plant.num_positions())
    q0[joint.position_start()] = 0.01
    periods = 8.0 / declared["frequency_Hz"]
    t, q = _free_oscillation(plant, q0, periods, num=1601)
    f, zeta = _measured_mode(t, q[:, joint.position_start()])
    assert f == pytest.approx(declared["frequency_Hz"], rel=0.01)
    assert zeta == pytest.approx(declared["damping_ratio"], rel=0.01, abs=2e-4)


def test_free_floating_mode_is_stiffer_as_the_schur_complement_says():
    robot = MakeSpaceRobot(FLEXIBLE, flexible=True)
    q0 = robot.FullPositions(np.array(robot.config.nominal_posture))
    f_locked = CoupledFrequencies(robot, q0)
    f_free, shapes = CoupledFrequencies(robot, q0, arm_locked=False, modes=True)
    clamped = robot.appendages[0].clamped_frequency_Hz
    # Free-floating, the spacecraft swings back: every mode is above the
    # clamped one; the arm free lends less inertia still.
    assert np.all(f_locked > clamped * 1.02)
    assert np.all(f_free >= f_locked - 1e-9)
    # Simulated: start in the first mode's shape, zero torques (arm free).
    hinges = [j.position_start() for j in robot.appendage_joints]
    q_start = q0.copy()
    q_start[hinges] = 0.01 * shapes[:, 0] / np.abs(shapes[:, 0]).max()
    t, q = _free_oscillation(robot.plant, q_start, 12.0, num=1201)
    modal = np.linalg.solve(shapes, q[:, hinges].T)[0]  # the first modal coordinate
    f, zeta = _measured_mode(t, modal)
    assert f == pytest.approx(f_free[0], rel=0.01)


def test_the_planning_model_lumps_the_appendages_into_the_spacecraft():
    # Welded, the system's mass and inertia are the rigid arm7 system's plus
    # each wing's, by the parallel-axis theorem.
    flexible, rigid = MakeSpaceRobot(FLEXIBLE), MakeSpaceRobot(RIGID)
    q = flexible.FullPositions(np.array(flexible.config.nominal_posture))
    totals = []
    for robot in (flexible, rigid):
        context = robot.plant.CreateDefaultContext()
        robot.plant.SetPositions(context, q)
        bodies = robot.plant.GetBodyIndices(robot.base_body.model_instance())
        M = robot.plant.CalcSpatialInertia(context, robot.plant.world_frame(), bodies)
        totals.append((M.get_mass(), M.get_mass() * M.get_com(),
                       M.CalcRotationalInertia().CopyToFullMatrix3()))
    mass = rigid_mass = totals[1][0]
    first = totals[1][1].copy()
    inertia = totals[1][2].copy()
    for a, c in zip(flexible.appendages, flexible.config.appendages):
        r = np.array(c.com_B_m)
        mass += a.mass_kg
        first += a.mass_kg * r
        inertia += np.array(a.central_inertia_kgm2) + a.mass_kg * (r @ r * np.eye(3)
                                                                   - np.outer(r, r))
    assert totals[0][0] == pytest.approx(mass, rel=1e-12)
    assert mass == pytest.approx(rigid_mass + 6.0)
    np.testing.assert_allclose(totals[0][1], first, atol=1e-10)
    np.testing.assert_allclose(totals[0][2], inertia, atol=1e-9)


def test_very_stiff_appendages_fly_as_the_rigid_model(tmp_path):
    # 200 Hz wings, well damped, on the free-floating servicer (the base
    # moves 8 cm): the flexible simulation is the rigid one to 1e-6 m.
    system = yaml.safe_load(open(FLEXIBLE))
    system["model"] = os.fspath(MODELS_DIR / "arm7_manipulator.sdf")
    for a in system["appendages"]:
        a["frequency_Hz"], a["damping_ratio"] = 200.0, 0.7
    (tmp_path / "stiff.yaml").write_text(yaml.safe_dump(system))
    task = yaml.safe_load(open(MODELS_DIR / "tasks" / "arm7_pose_flexible.yaml"))
    task["system"] = "stiff.yaml"
    (tmp_path / "task.yaml").write_text(yaml.safe_dump(task))
    plan = PlanPath(LoadTask(tmp_path / "task.yaml"))
    flexible = Simulate(plan, options=SimulationOptions(hold_s=0.2))
    rigid = Simulate(plan, options=SimulationOptions(hold_s=0.2,
                                                     flexible_appendages=False))
    assert rigid.max_base_displacement_m > 0.05
    assert rigid.appendage_names is None
    assert 0 < max(flexible.max_appendage_deflection_rad) < 1e-6
    np.testing.assert_array_equal(flexible.t, rigid.t)
    assert np.abs(flexible.base_position - rigid.base_position).max() <= 1e-6
