"""A payload held at the end effector (spacebot.system.payload) against
independent derivations.

* Its path dynamics are those of the same body written into the model file by
  hand (an SDFormat link welded to link2), and Drake's inverse dynamics of the
  whole floating system with the base held.
* As its mass goes to zero the optimal time goes to the pinned payload-free
  time; the time rises with the mass; a heavier task needs larger jets.
* The simulation flies the payload (the base stays put).
* The command line's --payload-mass, and every bad input refused naming its key.
"""

import dataclasses
import json
import math
import re

import numpy as np
import pytest
from pydrake.math import RollPitchYaw, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import MultibodyForces

from spacebot import Simulate, sizing
from spacebot.cli import main
from spacebot.config.files import REFERENCE_TASK_URL, resolve_url
from spacebot.config.task import (
    PayloadConfig,
    ShapeConfig,
    check_payload_config,
    load_task_config,
)
from spacebot.core.errors import ConfigError
from spacebot.planning import LoadTask, PlanPath
from spacebot.system.model import MakeSpaceRobot

SDF = resolve_url("package://spacebot/space_manipulator.sdf")
SYSTEM = resolve_url("package://spacebot/paper_system.yaml")
# The reference task's switching-point time at N = 1000 on the grid
# (tests/data/pinned_results.json "reference/bdg/time_s").
PINNED_TIME_S = 2.4864132019400578

# The payload of the dynamics comparisons.
MASS_KG = 12.5
COM_E_M = np.array([0.21, -0.13, 0.08])


def random_inertia(seed: int) -> np.ndarray:
    """A physically valid, non-diagonal rotational inertia about the centre of
    mass [kg m^2]: a solid box's principal moments (which always keep the
    triangle inequality), turned by a random rotation."""
    rng = np.random.default_rng(seed)
    a, b, c = rng.uniform(0.1, 0.6, 3)
    moments = MASS_KG / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
    R = RotationMatrix(RollPitchYaw(rng.uniform(-np.pi, np.pi, 3))).matrix()
    return R @ np.diag(moments) @ R.T


INERTIA = random_inertia(2024)


def hand_edited_model(tmp_path, mass, com, inertia):
    """A copy of the paper's SDFormat file with a link "payload" welded to
    link2 (its frame at com in E, E's axes; its inertia about its origin),
    and a system file naming it.  Returns (the system file, the model file)."""
    text = SDF.read_text()
    J = [[float(x) for x in row] for row in inertia]
    com = [float(x) for x in com]
    mass = float(mass)
    link = f"""
    <link name="payload">
      <pose relative_to="end_effector">{com[0]!r} {com[1]!r} {com[2]!r} 0 0 0</pose>
      <inertial>
        <mass>{mass!r}</mass>
        <inertia>
          <ixx>{J[0][0]!r}</ixx><iyy>{J[1][1]!r}</iyy><izz>{J[2][2]!r}</izz>
          <ixy>{J[0][1]!r}</ixy><ixz>{J[0][2]!r}</ixz><iyz>{J[1][2]!r}</iyz>
        </inertia>
      </inertial>
    </link>
    <joint name="payload_weld" type="fixed">
      <parent>link2</parent>
      <child>payload</child>
    </joint>
  </model>"""
    assert text.count("</model>") == 1
    sdf = tmp_path / "with_payload.sdf"
    sdf.write_text(text.replace("</model>", link))
    system = tmp_path / "with_payload_system.yaml"
    lines = SYSTEM.read_text().splitlines()
    assert sum(line.startswith("model:") for line in lines) == 1
    system.write_text("\n".join(f"model: {sdf}" if line.startswith("model:") else line
                                for line in lines) + "\n")
    return system, sdf


def payload_config(mass=MASS_KG, com=COM_E_M, inertia=INERTIA, **kwargs):
    return PayloadConfig(mass_kg=float(mass), com_E_m=[float(x) for x in com],
                         inertia_kgm2=[[float(x) for x in row] for row in inertia],
                         **kwargs)


def reference_config(**changes):
    config = load_task_config(REFERENCE_TASK_URL)
    return dataclasses.replace(config, **changes)


def rel_err(actual, expected):
    return np.max(np.abs(actual - expected)) / max(1.0, np.max(np.abs(expected)))


@pytest.fixture(scope="module")
def robot():
    return MakeSpaceRobot()


# --- 1. The dynamics are the hand-written body's --------------------------------------


@pytest.fixture(scope="module")
def edited(tmp_path_factory):
    return hand_edited_model(tmp_path_factory.mktemp("payload"), MASS_KG, COM_E_M,
                             INERTIA)


@pytest.fixture(scope="module")
def payload_problem():
    return LoadTask(reference_config(payload=payload_config()), 100)


def test_inertia_is_a_valid_non_diagonal_body():
    off = INERTIA - np.diag(np.diag(INERTIA))
    assert np.max(np.abs(off)) > 0.05 * np.max(np.abs(INERTIA))
    moments = np.linalg.eigvalsh(INERTIA)
    assert moments[0] > 0 and moments[0] + moments[1] >= moments[2]
    check_payload_config(payload_config())  # accepted


def test_payload_dynamics_equal_the_hand_edited_model(payload_problem, edited):
    system, _ = edited
    by_hand = LoadTask(reference_config(system=str(system)), 100)
    assert by_hand.robot.payload is None and payload_problem.robot.payload is not None
    a, b = payload_problem.dynamics, by_hand.dynamics
    np.testing.assert_allclose(a.kinematics.q, b.kinematics.q, rtol=0, atol=1e-14)
    for name in ("forces_m", "forces_b", "m", "b"):
        assert rel_err(getattr(a, name), getattr(b, name)) <= 1e-12, name
    # The payload matters: without it the forces differ at the per-cent level.
    bare = LoadTask(reference_config(), 100)
    assert rel_err(bare.dynamics.forces_b, b.forces_b) > 1e-2


def test_payload_forces_are_drakes_inverse_dynamics_of_the_floating_system(
        payload_problem, edited):
    """Drake's inverse dynamics of the hand-edited model (parsed here, with
    no spacebot code), the base held: v = q' S', v' = q' S'' + q'' S'^2 with
    the base's rows zero.  The base's generalized forces, a wrench about its
    origin in W (= B here), shifted to its centre of mass."""
    _, sdf = edited
    plant = MultibodyPlant(time_step=0.0)
    Parser(plant).AddModels(str(sdf))
    plant.mutable_gravity_field().set_gravity_vector(np.zeros(3))
    plant.Finalize()
    base = plant.GetBodyByName("spacecraft")
    assert base.is_floating_base_body() and plant.num_velocities() == 9
    joints = [plant.GetJointByName(n) for n in ("phi4", "phi5", "phi6")]
    qi = [j.position_start() for j in joints]
    vi = [j.velocity_start() for j in joints]
    b0 = base.floating_velocities_start_in_v()
    p_BBcm = np.asarray(base.default_com())
    context = plant.CreateDefaultContext()
    forces = MultibodyForces(plant)
    dyn = payload_problem.dynamics
    kin = dyn.kinematics
    rng = np.random.default_rng(11)
    for k in (0, 23, 58, 99):
        sdot, sddot = rng.uniform(0.1, 1.0), rng.uniform(-2.0, 2.0)
        q = plant.GetDefaultPositions()  # identity base pose
        q[qi] = kin.q[k]
        v = np.zeros(9)
        v[vi] = kin.dq[k] * sdot
        vdot = np.zeros(9)
        vdot[vi] = kin.dq[k] * sddot + kin.ddq[k] * sdot**2
        plant.SetPositions(context, q)
        plant.SetVelocities(context, v)
        tau = plant.CalcInverseDynamics(context, vdot, forces)
        M_Bo, F = tau[b0:b0 + 3], tau[b0 + 3:b0 + 6]
        expected = np.concatenate([M_Bo - np.cross(p_BBcm, F), F, tau[vi]])
        got = dyn.forces_m[k] * sddot + dyn.forces_b[k] * sdot**2
        assert rel_err(got, expected) <= 1e-12, k


# --- 2. Times --------------------------------------------------------------------------


def test_light_payload_tends_to_the_pinned_time(robot):
    times = {m: PlanPath(LoadTask(REFERENCE_TASK_URL, 1000, robot, payload_mass_kg=m),
                         hold_inside_intervals=False).duration
             for m in (1e-3, 1e-6)}
    errors = {m: t / PINNED_TIME_S - 1.0 for m, t in times.items()}
    assert all(0.0 < e <= 1e-3 for e in errors.values()), errors
    # First order in the mass: a thousand times lighter, a thousand times closer.
    assert errors[1e-6] < 2e-3 * errors[1e-3]


MASSES = (0.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0)


def test_time_rises_with_payload_mass_and_names_the_binding_limits(robot):
    plans = [PlanPath(LoadTask(REFERENCE_TASK_URL, 400, robot, payload_mass_kg=m))
             for m in MASSES]
    times = np.array([p.duration for p in plans])
    assert np.all(np.diff(times) > 0), times
    for plan in plans:
        assert plan.BindingLimits()
        assert set(plan.BindingLimits()) <= set(robot.limit_names)
    assert plans[0].problem.robot.payload is None
    assert plans[-1].problem.robot.payload.mass_kg == 200.0


def test_a_payload_needs_larger_jets(robot):
    bare = LoadTask(REFERENCE_TASK_URL, 200, robot)
    loaded = LoadTask(REFERENCE_TASK_URL, 200, robot, payload_mass_kg=20.0)
    # A time both can meet with the motors as given: 20 % slower than the
    # loaded task's optimum with 10 N jets.
    T = 1.2 * PlanPath(loaded, hold_inside_intervals=False).duration
    jets = {}
    for name, problem in (("bare", bare), ("loaded", loaded)):
        found = sizing.SizeLimit(sizing.MakeSizingTasks([problem], T), sizing.JET,
                                 method="bisection").value
        # Tight: the task just fits at the limit found, not 1 % below.
        assert sizing.MinimumTime(problem, jet_force_N=found) <= T * (1 + 1e-6)
        assert sizing.MinimumTime(problem, jet_force_N=0.99 * found) > T
        jets[name] = found
    assert jets["loaded"] > 1.5 * jets["bare"], jets
    # With the payload only jets bind at 10 N, so the time scales as one over
    # the root of the jet limit: 1.2 times as long needs 10 / 1.2^2 N.
    binding = PlanPath(loaded, hold_inside_intervals=False).BindingLimits()
    assert binding and all(name.startswith("jet") for name in binding), binding
    assert jets["loaded"] == pytest.approx(10.0 / 1.2**2, rel=1e-6)


# --- 3. The simulation flies the payload ---------------------------------------------


def test_nominal_simulation_with_a_payload_holds_the_base(robot):
    problem = LoadTask(REFERENCE_TASK_URL, 1000, robot, payload_mass_kg=50.0)
    plan = PlanPath(problem)
    result = Simulate(plan, "nominal")
    assert result.max_base_displacement_m <= 1e-6
    # The simulated model is the payload's: the same plan with the
    # payload-free robot is refused as made for another model.
    wrong = dataclasses.replace(plan, problem=dataclasses.replace(problem, robot=robot))
    with pytest.raises(ConfigError, match="another model"):
        Simulate(wrong, "nominal")


# --- 4. The command line ---------------------------------------------------------------


BASE_TASK = """\
path:
  spline:
    waypoints:
      - [2.0, 1.0, -0.4]
      - [2.6, 0.6, -0.9]
      - [3.0, -0.1, -0.8]
      - [2.9, -0.5, -0.5]
"""


def run_plan(capsys, task, *flags):
    code = main(["plan", str(task), "--grid-points", "300", "--json", *flags])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    return json.loads(captured.out)


def test_cli_payload_mass(tmp_path, capsys):
    plain = tmp_path / "plain.yaml"
    plain.write_text(BASE_TASK)
    point = tmp_path / "point.yaml"
    point.write_text(BASE_TASK + "payload: {mass_kg: 20, com_E_m: [0, 0, 0], "
                     "inertia_kgm2: [0, 0, 0]}\n")
    heavy = tmp_path / "heavy.yaml"
    heavy.write_text(BASE_TASK + "payload: {mass_kg: 30, com_E_m: [0.1, 0, 0], "
                     "inertia_kgm2: [0.4, 0.5, 0.6], shape: {sphere: 0.1}}\n")
    free = run_plan(capsys, plain)
    flag = run_plan(capsys, plain, "--payload-mass", "20")
    file = run_plan(capsys, point)
    assert flag["time_s"] == pytest.approx(file["time_s"], rel=1e-12)
    assert flag["time_s"] > 2.0 * free["time_s"]
    assert run_plan(capsys, heavy)["time_s"] > flag["time_s"]
    removed = run_plan(capsys, heavy, "--payload-mass", "0")
    assert removed["time_s"] == pytest.approx(free["time_s"], rel=1e-12)
    # Without its shape the payload is no longer in the clearance either.
    assert "payload" not in removed["closest_pair"]


def test_cli_negative_payload_mass_is_one_line(tmp_path, capsys):
    task = tmp_path / "plain.yaml"
    task.write_text(BASE_TASK)
    with pytest.raises(SystemExit) as exit_:
        main(["plan", str(task), "--grid-points", "300", "--payload-mass", "-1"])
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--payload-mass" in err[0], err


# --- 5. Bad inputs ---------------------------------------------------------------------


BAD_PAYLOADS = [
    ("{mass_kg: -1}", "payload.mass_kg"),
    ("{mass_kg: .nan}", "payload.mass_kg"),
    ("{mass_kg: .inf}", "payload.mass_kg"),
    ("{mass_kg: 1, inertia_kgm2: [[1, 0.1, 0], [0, 1, 0], [0, 0, 1]]}",
     r"payload.inertia_kgm2 must be symmetric"),
    ("{mass_kg: 1, inertia_kgm2: [[1, 0, 0], [0, 1, 0], [0, 0, -1]]}",
     r"payload.inertia_kgm2 must be positive definite"),
    ("{mass_kg: 1, inertia_kgm2: [1, 1, 3]}",
     r"payload.inertia_kgm2 breaks the triangle inequality"),
    ("{mass_kg: 1, com_E_m: [0, 10.5, 0]}", r"payload.com_E_m must be within 10 m"),
    ("{mass_kg: 1, shape: {cone: 1}}", r"payload.shape: unknown key 'cone'"),
    ("{mass_kg: 1, shape: {box: [0.1, 0.1, 0.1], sphere: 0.1}}",
     r"payload.shape must have exactly one of"),
]


@pytest.mark.parametrize("payload, needle", BAD_PAYLOADS)
def test_bad_payload_in_a_file(tmp_path, payload, needle):
    task = tmp_path / "task.yaml"
    task.write_text(BASE_TASK + f"payload: {payload}\n")
    with pytest.raises(ConfigError, match=needle) as error:
        load_task_config(task)
    assert len(str(error.value).splitlines()) == 1


@pytest.mark.parametrize("changes, needle", [
    ({"mass_kg": -1.0}, "payload.mass_kg"),
    ({"mass_kg": math.inf}, "payload.mass_kg"),
    ({"inertia_kgm2": (INERTIA + np.triu(np.full((3, 3), 0.01), 1)).tolist()},
     "payload.inertia_kgm2 must be symmetric"),
    ({"inertia_kgm2": np.diag([0.3, 0.2, -0.01]).tolist()},
     "payload.inertia_kgm2 must be positive definite"),
    ({"inertia_kgm2": np.diag([0.1, 0.2, 0.35]).tolist()},
     "payload.inertia_kgm2 breaks the triangle inequality"),
    ({"com_E_m": [6.0, 6.0, 6.0]}, "payload.com_E_m must be within 10 m"),
    ({"shape": ShapeConfig(box=[0.1, 0.1, 0.1], cylinder=[0.1, 0.2])},
     "payload.shape must have exactly one of"),
])
def test_bad_payload_in_a_task_config(changes, needle):
    config = reference_config(payload=dataclasses.replace(payload_config(), **changes))
    with pytest.raises(ConfigError, match=needle):
        LoadTask(config, 50)


@pytest.mark.parametrize("mass", [-1.0, math.nan, math.inf])
def test_bad_payload_mass_argument(robot, mass):
    with pytest.raises(ConfigError, match="payload mass"):
        LoadTask(REFERENCE_TASK_URL, 50, robot, payload_mass_kg=mass)


def test_negative_clearance_is_refused(tmp_path):
    task = tmp_path / "task.yaml"
    task.write_text(BASE_TASK + "clearance_m: -0.01\n")
    with pytest.raises(ConfigError, match="clearance_m"):
        load_task_config(task)
    with pytest.raises(ConfigError, match="clearance_m"):
        LoadTask(reference_config(clearance_m=-0.01), 50)


def test_payload_reaching_into_the_last_link_is_refused(robot):
    config = reference_config(payload=payload_config(
        com=[-0.5, 0.0, 0.0], shape=ShapeConfig(box=[0.3, 0.3, 0.3])))
    with pytest.raises(ConfigError, match=re.escape("last link's shape 'link2'")):
        PlanPath(LoadTask(config, 300, robot))
    # Held clear of link2 (the box beyond E) it plans.
    config = reference_config(payload=payload_config(
        com=[0.16, 0.0, 0.0], shape=ShapeConfig(box=[0.3, 0.3, 0.3])))
    assert PlanPath(LoadTask(config, 300, robot)).duration > 0


# --- Drake's Toppra cross-check ----------------------------------------------------


def test_drake_toppra_cross_check_carries_the_payload():
    """tests/test_planning.py's cross-check with Drake's Toppra (welded base,
    joint-torque limits, jets unlimited in effect), on a robot carrying a
    10 kg payload."""
    from spacebot.path.curves import SplinePath
    from spacebot.planning import MakePathProblem, PlanBdg
    from spacebot.planning.drake_toppra import SolveDrakeToppra
    from spacebot.system.payload import MakePayload

    robot = MakeSpaceRobot(payload=MakePayload(payload_config(mass=10.0)))
    path = SplinePath([[0.3, -0.5, 1.2], [0.9, -0.2, 0.8], [1.5, 0.3, 1.0]],
                      space="joint")
    problem = MakePathProblem(robot, path, 1000, jet_force_N=1e6, motor_torque_Nm=2.0)
    drake = SolveDrakeToppra(robot, path, motor_torque_Nm=2.0, num_points=1000)
    assert PlanBdg(problem).duration == pytest.approx(drake, rel=2e-3)
