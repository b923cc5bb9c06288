"""The robot's clearance along a path (spacebot.geometry, spacebot.planning.clearance)
against independent derivations.

* A path that drives the tool through the bus is refused by `PlanPath`, and
  reported (not refused) by `CheckMotion`.
* A path built to clear the bus by exactly 1 cm (link1's capsule against the
  bus's end face, in closed form) passes with clearance_m = 5 mm and is
  refused with 2 cm.
* The bound between samples: a panel 1 mm thick, between two grid points of a
  coarse grid, is found although no grid point touches it.
* On seeded random joint paths the certified lower bound is below the least
  of 2500 dense samples, and the least sampled distance is a real distance
  within the refinement tolerance of it.
* The distances are the closed forms of the capsule/cylinder geometry.
* The command line's JSON keys, and the 6- and 7-joint tasks.
"""

import dataclasses
import json
import math

import numpy as np
import pytest

from spacebot.analysis.check import CheckMotion
from spacebot.cli import main
from spacebot.config.files import REFERENCE_TASK_URL, resolve_url
from spacebot.config.task import JointSplinePathConfig, PathConfig, TaskConfig
from spacebot.core.errors import CollisionError
from spacebot.geometry.clearance import DEFAULT_TOLERANCE_M, RELATIVE_TOLERANCE
from spacebot.geometry.scene import DISTANCE_ERROR_M, RobotScene
from spacebot.path.curves import SplinePath
from spacebot.planning import LoadTask, MakePathProblem, PathClearance, PlanBdg, PlanPath
from spacebot.planning.clearance import SceneOf
from spacebot.system.model import MakeSpaceRobot

SDF = resolve_url("package://spacebot/space_manipulator.sdf")
SYSTEM = resolve_url("package://spacebot/paper_system.yaml")

# The paper's arm's shapes (models/space_manipulator.sdf): the bus, a cylinder
# of radius 0.5 m along X_B over x in [-1.5, 1.5]; the shoulder at the centre
# of its +X face; link1 a capsule of radius 0.05 m whose axis runs 0.15 m to
# 1.0 m along link1; link2 one of radius 0.05 m from 0.05 m to 0.8 m along
# link2; the tool a cylinder of radius 0.04 m from 0.85 m to 1.0 m.
FACE_X = 1.5
LINK1_START, LINK_RADIUS, TOOL_RADIUS = 0.15, 0.05, 0.04
# Drake's distances between cylinders and capsules are iterative: ~1e-8 m
# at the configurations of the closed-form tests here ...
DISTANCE_TOLERANCE = 1e-6
# ... but up to 1.9e-5 m (too far) with link1 near the bus's axis
# (test_drakes_capsule_to_cylinder_distance_accuracy).
GJK_ERROR_M = 5e-5


def joint_task(waypoints, **changes) -> TaskConfig:
    config = TaskConfig(path=PathConfig(joint_spline=JointSplinePathConfig(
        [list(map(float, w)) for w in waypoints])))
    return dataclasses.replace(config, **changes)


@pytest.fixture(scope="module")
def robot():
    return MakeSpaceRobot()


@pytest.fixture(scope="module")
def scene(robot):
    return RobotScene(robot)


def pair_distances(scene, q_arm) -> dict:
    distances, _ = scene.Evaluate(np.atleast_2d(q_arm))
    return dict(zip(scene.pair_names, distances[0]))


# --- 1. Through the bus -----------------------------------------------------------------


THROUGH_THE_BUS = [[0.0, 0.8, 0.5], [0.0, 0.8, 1.6], [0.0, 0.8, 2.6]]


def test_a_path_through_the_bus_is_refused_naming_the_pair_and_s(robot, scene):
    problem = LoadTask(joint_task(THROUGH_THE_BUS), 200, robot)
    with pytest.raises(CollisionError) as error:
        PlanPath(problem)
    message = str(error.value)
    assert "'bus'" in message and "'tool'" in message and "S = " in message, message
    assert "collide" in message and len(message.splitlines()) == 1
    # Independently: at the S the message names, the tool is inside the bus.
    s = float(message.split("S = ")[1].split()[0])
    q = problem.KinematicsAt(np.array([s])).q[0]
    assert pair_distances(scene, q)[("bus", "tool")] < 0.0
    # ... and where the path starts it is not.
    assert min(pair_distances(scene, THROUGH_THE_BUS[0]).values()) > 0.0


def test_check_motion_reports_the_collision_without_raising(robot):
    problem = LoadTask(joint_task(THROUGH_THE_BUS), 200, robot)
    plan = PlanBdg(problem)  # does not check clearance
    result = CheckMotion(problem, plan)
    violation = result.clearance_violation
    assert violation is not None
    assert "'bus'" in violation and "'tool'" in violation and "S = " in violation
    summary = result.Summary()
    assert summary["min_clearance_m"] < 0.0
    assert summary["closest_pair"] == ["bus", "tool"]
    assert summary["clearance_violation"] == violation
    assert "clearance violated" in result.status


# --- 2. Clear by 1 cm -------------------------------------------------------------------

# With link2 straight on (phi6 = -phi5) nothing but link1 comes near the bus,
# and link1's nearest point to it is the centre of its capsule's near
# hemisphere, LINK1_START out along link1 at phi5 from the face's normal: it
# stands LINK1_START cos(phi5) off the face, inside its rim.  Clear by 1 cm
# where cos(phi5) = (0.01 + radius) / LINK1_START.
PHI5_1CM = math.acos((0.01 + LINK_RADIUS) / LINK1_START)
# A joint spline through three waypoints is natural: symmetric waypoints put
# phi5's peak at the middle one.
CLEAR_BY_1CM = [[-0.4, 0.3, -0.3], [0.0, PHI5_1CM, -PHI5_1CM], [0.4, 0.3, -0.3]]


def test_the_1cm_path_closes_to_1cm_by_dense_sampling(robot, scene):
    problem = LoadTask(joint_task(CLEAR_BY_1CM), 100, robot)
    s = np.linspace(0.0, problem.path.length, 2001)  # S = L / 2 among them
    distances, _ = scene.Evaluate(problem.KinematicsAt(s).q)
    k = np.unravel_index(np.argmin(distances), distances.shape)
    assert distances[k] == pytest.approx(0.01, abs=DISTANCE_TOLERANCE)
    assert scene.pair_names[k[1]] == ("bus", "link1")
    assert s[k[0]] == pytest.approx(problem.path.length / 2, abs=1e-12)


# 0.0085 passes, 0.0095 does not: the certified bound subtracts Drake's 1 mm
# distance error of a capsule-cylinder pair (DISTANCE_ERROR_M).
@pytest.mark.parametrize("clearance_m, passes", [(0.005, True), (0.0085, True),
                                                 (0.0095, False), (0.0101, False),
                                                 (0.02, False)])
def test_a_path_clear_by_1cm(robot, clearance_m, passes):
    problem = LoadTask(joint_task(CLEAR_BY_1CM, clearance_m=clearance_m), 100, robot)
    assert problem.clearance_m == clearance_m
    if passes:
        plan = PlanPath(problem)
        assert plan.clearance.ok and plan.clearance.lower_bound_m >= clearance_m
        assert plan.clearance.min_clearance_m == pytest.approx(0.01,
                                                               abs=DISTANCE_TOLERANCE)
        return
    with pytest.raises(CollisionError) as error:
        PlanPath(problem)
    message = str(error.value)
    assert "'bus'" in message and "'link1'" in message and "S = " in message, message
    assert f"clearance_m = {clearance_m:g} m" in message
    # The S named is where the pair is closer than required (the search stops
    # at the first such sample: the closest point need not be pinned).
    s = float(message.split("S = ")[1].split()[0])
    q = problem.KinematicsAt(np.array([s])).q[0]
    assert (pair_distances(SceneOf(problem.robot), q)[("bus", "link1")]
            < clearance_m + DISTANCE_ERROR_M)  # S as printed, to 6 digits


# --- 3. A panel thinner than the samples' spacing ---------------------------------------


PANEL_PHI5, PANEL_PHI6 = 1.0, 0.0
PANEL_N = 20
PANEL_SWEEP = 2.0  # phi4 from 0 to 2 rad: 0.105 rad a grid step
PANEL_THICKNESS = 0.001


def panel_system(tmp_path):
    """The paper's model with a box 1 mm thick on the spacecraft, standing
    across the circle the tool's centre sweeps as phi4 turns (at phi5 =
    PANEL_PHI5, phi6 = 0: the tool's centre 1.925 m out along the arm), at
    the roll angle halfway between grid points 9 and 10."""
    step = PANEL_SWEEP / (PANEL_N - 1)
    roll = 9.5 * step
    out = 1.0 + 0.925  # the tool's centre from the shoulder
    x = FACE_X + out * math.cos(PANEL_PHI5)
    r = out * math.sin(PANEL_PHI5)
    # Rolling by phi4 about X_B takes the arm's point (x, 0, -r) to
    # (x, r sin(phi4), -r cos(phi4)); the box's thin side (y) is along the
    # sweep there once rolled by the same angle.
    y, z = r * math.sin(roll), -r * math.cos(roll)
    panel = f"""
      <collision name="panel">
        <pose>{x!r} {y!r} {z!r} {roll!r} 0 0</pose>
        <geometry><box><size>0.2 {PANEL_THICKNESS!r} 0.2</size></box></geometry>
      </collision>
    </link>"""
    text = SDF.read_text()
    sdf = tmp_path / "with_panel.sdf"
    sdf.write_text(text.replace("</link>", panel, 1))  # the first: the spacecraft's
    system = tmp_path / "with_panel_system.yaml"
    lines = SYSTEM.read_text().splitlines()
    system.write_text("\n".join(f"model: {sdf}" if line.startswith("model:") else line
                                for line in lines) + "\n")
    return system, step, r


def test_a_thin_panel_between_grid_points_is_found(tmp_path):
    system, step, radius = panel_system(tmp_path)
    robot = MakeSpaceRobot(system)
    path = SplinePath([[0.0, PANEL_PHI5, PANEL_PHI6],
                       [PANEL_SWEEP / 2, PANEL_PHI5, PANEL_PHI6],
                       [PANEL_SWEEP, PANEL_PHI5, PANEL_PHI6]], space="joint")
    problem = MakePathProblem(robot, path, PANEL_N, max_joint_step_rad=0.2)
    q = problem.dynamics.kinematics.q
    np.testing.assert_allclose(q[:, 0], np.linspace(0, PANEL_SWEEP, PANEL_N), atol=1e-12)
    # The tool moves 0.17 m between grid points, the panel is 1 mm thick.
    assert radius * step > 100 * PANEL_THICKNESS
    scene = RobotScene(robot)
    panel_pairs = [p for p, names in enumerate(scene.pair_names) if "panel" in names]
    assert panel_pairs
    # At no grid point does anything touch the panel (or anything else).
    at_grid, _ = scene.Evaluate(q)
    assert at_grid.min() > 0.02
    # Halfway between grid points 9 and 10 the arm cuts through it.
    middle = problem.KinematicsAt(np.array([9.5 * step])).q
    assert min(pair_distances(scene, middle[0])[scene.pair_names[p]]
               for p in panel_pairs) < -0.02
    clearance = PathClearance(problem)
    assert clearance.collides and clearance.min_clearance_m < -0.02
    assert "panel" in clearance.closest_pair
    assert 9 * step < clearance.closest_at < 10 * step
    with pytest.raises(CollisionError, match="'panel'.*collide at S = "):
        PlanPath(problem)


# --- 4. The bound holds: seeded random joint paths -------------------------------------


CI_SEEDS = 3  # `--campaign-tasks K` runs K seeds (make test-long's option)
DENSE_POINTS = 2500
# The farthest any point of the arm is from each joint's axis [m] (phi4: the
# stretched arm's 2 m, plus the boom radius; phi5 likewise; phi6: link2): an
# independent Lipschitz constant of the distances in the joint angles.
ARM_REACH_M = np.array([2.05, 2.05, 1.05])


def pytest_generate_tests(metafunc):
    if "clearance_seed" in metafunc.fixturenames:
        count = metafunc.config.getoption("campaign_tasks") or CI_SEEDS
        metafunc.parametrize("clearance_seed", range(count))


def random_joint_path(seed):
    """3 or 4 waypoints of (phi4, phi5, phi6) in the arm's workspace."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 5))
    return np.column_stack([rng.uniform(-2.0, 2.0, n), rng.uniform(-1.2, 1.2, n),
                            rng.uniform(-2.4, 2.4, n)])


def test_the_certified_bound_is_below_dense_sampling(robot, scene, clearance_seed):
    waypoints = random_joint_path(clearance_seed)
    if min(pair_distances(scene, waypoints[0]).values()) < 0.0:
        pytest.skip("the path starts in collision")
    path = SplinePath(waypoints, space="joint")
    # 0.04 rad a grid step at most (the problem allows 0.05).
    num_points = int(math.ceil(path.length / 0.02)) + 1
    problem = MakePathProblem(robot, path, num_points)
    clearance = PathClearance(problem)
    s = np.linspace(0.0, path.length, DENSE_POINTS)
    q = problem.KinematicsAt(s).q
    distances, _ = scene.Evaluate(q)
    least = distances.min(axis=1)
    dense_min = least.min()
    assert clearance.lower_bound_m <= dense_min + 1e-9
    # An independent conservative bound between the dense samples: no point
    # moves farther than sum_i reach_i |dq_i| (no spacebot bound involved).
    moves = np.abs(np.diff(q, axis=0)) @ ARM_REACH_M
    true_floor = np.min(0.5 * (least[:-1] + least[1:] - moves))
    # The least sampled distance is a real one: the pair's at the path's own
    # angles at closest_at, so at least the true least distance.
    at = problem.KinematicsAt(np.array([clearance.closest_at])).q[0]
    assert pair_distances(scene, at)[tuple(clearance.closest_pair)] == pytest.approx(
        clearance.min_clearance_m, abs=1e-9)
    assert clearance.min_clearance_m >= true_floor - 1e-9
    if clearance.min_clearance_m < 0.0:
        # A collision: the search stops at the first sample that refuses the
        # path (its depth need not be pinned); the dense sampling collides too.
        assert dense_min < 0.0
        return
    # ... and within the refinement's tolerance of the dense least, and of
    # the certified bound.
    tolerance = max(DEFAULT_TOLERANCE_M, RELATIVE_TOLERANCE * clearance.min_clearance_m)
    assert clearance.min_clearance_m - dense_min <= tolerance + 1e-9
    assert clearance.min_clearance_m - clearance.lower_bound_m <= tolerance + 1e-9


# --- 5. Closed forms --------------------------------------------------------------------


@pytest.mark.parametrize("phi5", [-1.2, -1.0, -0.9])
def test_distances_are_the_closed_forms(scene, phi5):
    """phi6 = pi/2 - phi5 turns link2 to -Z_B, parallel to the bus's face and
    phi5's cos(phi5) off it: link2 and the tool then run across the face
    (inside its rim), link2 a capsule of radius 0.05, the tool a cylinder of
    radius 0.04 lying on its side, 0.1 m above the turret's top face (the
    turret stands 0.1 m off the face).  Every bus distance is the same at
    every roll phi4 (the bus is round about X_B)."""
    rng = np.random.default_rng(int(1000 * -phi5))
    phi6 = math.pi / 2 - phi5
    height = math.cos(phi5)  # the elbow's, and link2's axis', above the face
    # The elbow is at z = -sin(phi5) (y = 0 at phi4 = 0); link2's axis runs
    # from 0.05 to 0.8 m along -Z from it, the tool's from 0.85 to 1.0 m:
    # across the face (|z| < 0.5) and, for the tool, across the turret's top
    # (|z| < 0.08).
    elbow_z = -math.sin(phi5)
    assert elbow_z - 0.8 < 0.5 and elbow_z - 0.05 > -0.5  # link2 over the face
    assert elbow_z - 1.0 > -0.5 and elbow_z - 0.85 < 0.5  # the tool over it
    assert elbow_z - 1.0 < 0.08 and elbow_z - 0.85 > -0.08  # ... and the turret
    for phi4 in rng.uniform(-math.pi, math.pi, 3):
        d = pair_distances(scene, [phi4, phi5, phi6])
        assert d[("bus", "link1")] == pytest.approx(
            LINK1_START * math.cos(phi5) - LINK_RADIUS, abs=DISTANCE_TOLERANCE)
        assert d[("bus", "link2")] == pytest.approx(height - LINK_RADIUS,
                                                    abs=DISTANCE_TOLERANCE)
        assert d[("bus", "tool")] == pytest.approx(height - TOOL_RADIUS,
                                                   abs=DISTANCE_TOLERANCE)
        assert d[("turret", "tool")] == pytest.approx(height - TOOL_RADIUS - 0.1,
                                                      abs=DISTANCE_TOLERANCE)


@pytest.mark.parametrize("phi5", [0.0, 0.4, -0.7, 1.0, 1.3])
def test_link1_to_bus_is_its_near_hemisphere_off_the_face(scene, phi5):
    # link2 straight on, pointing away from the bus.
    d = pair_distances(scene, [0.3, phi5, -phi5])
    assert d[("bus", "link1")] == pytest.approx(
        LINK1_START * math.cos(phi5) - LINK_RADIUS, abs=DISTANCE_TOLERANCE)


def test_drakes_capsule_to_cylinder_distance_accuracy(scene):
    """link1 close to the roll axis (phi4 small, |phi5| <= 0.1): Drake's
    capsule-cylinder distance is up to 1.9e-5 m longer than the closed form
    (measured; the module's HOLD_TOLERANCE_M note says about 1e-7 m)."""
    errors = []
    for phi5 in np.linspace(-0.1, 0.1, 9):
        for phi4 in (0.0, 1e-3, 0.01, 0.3):
            d = pair_distances(scene, [phi4, phi5, 0.0])[("bus", "link1")]
            errors.append(d - (LINK1_START * math.cos(phi5) - LINK_RADIUS))
    assert np.max(np.abs(errors)) <= GJK_ERROR_M


def test_the_scene_checks_the_pairs_not_joined(scene):
    assert sorted(scene.pair_names) == [
        ("bus", "link1"), ("bus", "link2"), ("bus", "tool"),
        ("turret", "link2"), ("turret", "tool")]


# --- The payload's shape ---------------------------------------------------------------


CRATE_RADIUS, CRATE_COM = 0.1, 0.1  # a sphere 0.1 m beyond E along link2


def crate_robot():
    from spacebot.system.payload import Payload

    return MakeSpaceRobot(payload=Payload(
        5.0, (CRATE_COM, 0.0, 0.0), ((0.02, 0.0, 0.0), (0.0, 0.02, 0.0), (0.0, 0.0, 0.02)),
        shape=("sphere", (CRATE_RADIUS,)), name="crate"))


def crate_centre(q_arm):
    """The sphere's centre in B by hand: the shoulder at (1.5, 0, 0); phi5 and
    phi6 turn link1 and link2 (1 m each) about Y in the arm's plane, which
    phi4 rolls about X_B."""
    phi4, phi5, phi6 = q_arm
    planar = (np.array([math.cos(phi5), 0.0, -math.sin(phi5)])
              + (1.0 + CRATE_COM) * np.array([math.cos(phi5 + phi6), 0.0,
                                              -math.sin(phi5 + phi6)]))
    c, s = math.cos(phi4), math.sin(phi4)
    roll = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    return np.array([FACE_X, 0.0, 0.0]) + roll @ planar, roll


def point_to_bus(p):
    """Distance of a point outside the bus (radius 0.5, x in [-1.5, 1.5])."""
    dx = max(abs(p[0]) - FACE_X, 0.0)
    dr = max(math.hypot(p[1], p[2]) - 0.5, 0.0)
    return math.hypot(dx, dr)


@pytest.mark.parametrize("q_arm", [[0.0, -0.3, 2.6], [0.7, -0.3, 2.4], [-1.1, 0.5, -2.5],
                                   [2.0, 0.2, 2.2]])
def test_the_payload_shape_distances_are_the_closed_forms(q_arm):
    scene = RobotScene(crate_robot())
    assert ("link1", "crate") in scene.pair_names and ("bus", "crate") in scene.pair_names
    d = pair_distances(scene, q_arm)
    centre, roll = crate_centre(q_arm)
    assert d[("bus", "crate")] == pytest.approx(point_to_bus(centre) - CRATE_RADIUS,
                                                abs=DISTANCE_TOLERANCE)
    # link1's axis from 0.15 m to 1.0 m along it.
    u = roll @ np.array([math.cos(q_arm[1]), 0.0, -math.sin(q_arm[1])])
    shoulder = np.array([FACE_X, 0.0, 0.0])
    t = np.clip((centre - shoulder) @ u, LINK1_START, 1.0)
    to_link1 = np.linalg.norm(centre - (shoulder + t * u))
    assert d[("link1", "crate")] == pytest.approx(
        to_link1 - LINK_RADIUS - CRATE_RADIUS, abs=DISTANCE_TOLERANCE)


def test_a_path_that_drives_the_payload_into_the_bus_is_refused_naming_it():
    robot = crate_robot()
    waypoints = [[0.0, -0.3, 2.0], [0.0, -0.3, 2.4], [0.0, -0.3, 2.85]]
    # (LoadTask would give the task's payload -- none -- to a robot passed in.)
    problem = MakePathProblem(robot, SplinePath(waypoints, space="joint"), 100)
    assert problem.robot.payload is not None
    scene = RobotScene(robot)
    end = pair_distances(scene, [0.0, -0.3, 2.85])
    assert end[("bus", "crate")] < 0.0
    assert min(v for k, v in end.items() if "crate" not in k) > 0.0  # only the crate
    with pytest.raises(CollisionError, match="'bus' and 'crate' collide at S = "):
        PlanPath(problem)
    # Without the payload the same path is clear.
    assert PlanPath(LoadTask(joint_task(waypoints), 100)).duration > 0


# --- 6. The command line's JSON ---------------------------------------------------------


def clearance_keys(data):
    assert isinstance(data["min_clearance_m"], float) and data["min_clearance_m"] > 0
    assert (isinstance(data["closest_pair"], list) and len(data["closest_pair"]) == 2
            and all(isinstance(n, str) for n in data["closest_pair"]))
    assert isinstance(data["closest_at_S_m"], float)
    return data


def run_json(capsys, *args):
    code = main([*args, "--json"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    return json.loads(captured.out)


def test_cli_plan_and_check_report_the_clearance(tmp_path, capsys):
    task = str(resolve_url(REFERENCE_TASK_URL))
    saved = tmp_path / "plan.npz"
    planned = clearance_keys(run_json(capsys, "plan", task, "--grid-points", "300",
                                      "--save", str(saved)))
    # The reference path's closest approach: link1's near hemisphere to the
    # bus's face, 0.15 cos(phi5) - 0.05 at the path's largest |phi5| (near
    # both ends: the sampled least, at one of them, is within the
    # refinement's tolerance of it; Drake's distance within 5e-5 m).
    assert set(planned["closest_pair"]) == {"bus", "link1"}
    problem = LoadTask(REFERENCE_TASK_URL, 300)
    s = np.linspace(0.0, problem.path.length, 2001)
    phi5 = problem.KinematicsAt(s).q[:, 1]
    closest = LINK1_START * np.cos(np.abs(phi5)).min() - LINK_RADIUS
    assert closest - GJK_ERROR_M <= planned["min_clearance_m"] <= closest + max(
        DEFAULT_TOLERANCE_M, RELATIVE_TOLERANCE * closest)
    at = planned["closest_at_S_m"]
    assert min(at, problem.path.length - at) <= 0.1, at
    checked = clearance_keys(run_json(capsys, "check", task, "--grid-points", "300",
                                      "--motion", str(saved)))
    assert checked["clearance_violation"] is None
    for key in ("min_clearance_m", "closest_at_S_m"):
        assert checked[key] == pytest.approx(planned[key], rel=1e-12)
    assert checked["closest_pair"] == planned["closest_pair"]


def test_cli_simulate_reports_the_clearance(capsys):
    data = clearance_keys(run_json(capsys, "simulate", str(resolve_url(REFERENCE_TASK_URL)),
                                   "--variant", "nominal", "--grid-points", "300"))
    assert set(data["closest_pair"]) == {"bus", "link1"}
    assert data["min_clearance_m"] == pytest.approx(0.097, abs=2e-3)
    assert data["clearance_lower_bound_m"] <= data["min_clearance_m"]
    assert data["clearance_violation"] is None


def test_compare_reports_the_clearance_per_mode():
    from spacebot.analysis.compare import CompareModes

    rows = CompareModes(resolve_url("package://spacebot/tasks/line.yaml"), ["held"],
                        300).Summary()["results"]
    clearance_keys(rows["held"])
    assert set(rows["held"]["closest_pair"]) == {"bus", "link1"}


# --- 7. The 6- and 7-joint arms ---------------------------------------------------------


@pytest.mark.parametrize("task", ["arm6_pose", "arm7_pose"])
def test_the_six_and_seven_joint_tasks_plan_clear(task):
    problem = LoadTask(f"package://spacebot/tasks/{task}.yaml", 200)
    plan = PlanPath(problem)
    clearance = plan.clearance
    assert clearance is not None and clearance.checked
    assert clearance.lower_bound_m > 0.0 and clearance.min_clearance_m > 0.0
    # Independently, on dense samples of the path.
    scene = SceneOf(problem.robot)
    s = np.linspace(0.0, problem.path.length, 1001)
    distances, _ = scene.Evaluate(problem.KinematicsAt(s).q)
    assert distances.min() >= clearance.lower_bound_m - 1e-9
    assert distances.min() > 0.0
