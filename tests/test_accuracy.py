"""A plan's own estimate of its discretisation error
(`spacebot.planning.accuracy`), checked against the full nonlinear
simulation of its feedforward, and the grid refined to a target.

The independent derivation is Drake's simulation of the plan
(`spacebot.simulation.run.Simulate`, error-controlled integration of the
floating multibody plant); the prediction is a linear response to the
feedforward's defect computed without simulating.
"""

import pathlib
import sys

import numpy as np
import pytest

from spacebot.config import REFERENCE_TASK_URL
from spacebot.core.errors import ConfigError, SingularityError, UnreachableError
from spacebot.path.curves import LinePath
from spacebot.planning import (
    AccuracyTarget,
    LoadTask,
    MakePathProblem,
    PlanBdg,
    PlanConvex,
    PlanPath,
    PlanToAccuracy,
    PredictAccuracy,
)
from spacebot.planning.accuracy import RefinedGrid
from spacebot.simulation.options import VariantOptions
from spacebot.simulation.run import Simulate

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from test_campaign import RandomTask  # noqa: E402

# The prediction is first order in the defect: it and the simulation agree to
# a factor (measured 1.0-1.6 on the cases below).  At 1e-9 m and below the
# nominal simulation's own integration error (accuracy 1e-6) shows: there
# the comparison simulates at 1e-10 (EXACT), where the 6-DOF pose task's
# tool error goes from 8.7e-8 to 4.7e-8 m (predicted 4.2e-8 m).
FACTOR = 2.0
NOISE_M = 3e-10
EXACT = VariantOptions("nominal", accuracy=1e-10)


def _agree(predicted, simulated, factor=FACTOR):
    return (predicted <= factor * simulated + NOISE_M
            and simulated <= factor * predicted + NOISE_M)


@pytest.fixture(scope="module")
def reference():
    return LoadTask(REFERENCE_TASK_URL)


@pytest.fixture(scope="module")
def workspace(robot):
    plant = robot.plant
    context = plant.CreateDefaultContext()
    shoulder = robot.arm_joints[0].frame_on_child().CalcPoseInWorld(context).translation()
    tip = robot.end_effector_frame.CalcPoseInWorld(context).translation()
    return shoulder, float(np.linalg.norm(tip - shoulder))


def test_reference_prediction_matches_its_simulation(reference):
    plan = PlanPath(reference, "bdg")
    accuracy = PredictAccuracy(plan)
    result = Simulate(plan, "nominal", EXACT)
    # An ordinary path: the open loop (measured 1.0-2.2x of the simulation),
    # without the linearized dynamics' cost; with them 1.0-1.5x.
    assert not accuracy.feedback
    linearized = PredictAccuracy(plan, feedback=True)
    for prediction, factor in ((accuracy, 2.5), (linearized, 2.0)):
        assert _agree(prediction.base_drift_m, result.max_base_displacement_m, factor)
        assert _agree(prediction.base_rotation_rad, result.max_base_rotation_rad, factor)
        assert _agree(prediction.path_error_m, result.max_path_error_m, factor)
    summary = plan.Summary(predict=True)
    assert summary["predicted_base_drift_m"] == accuracy.base_drift_m
    assert summary["predicted_path_error_m"] == accuracy.path_error_m


def test_reference_default_plan_is_not_refined(reference):
    """The adaptive grid does not tax ordinary paths: the reference task's
    prediction meets the target on its 1000 points, the plan is the same."""
    plain = PlanPath(reference, "bdg")
    default = PlanPath(reference, "bdg", AccuracyTarget())
    assert len(default.s) == len(plain.s) == 1000
    assert default.duration == plain.duration


@pytest.mark.parametrize("seed", [63, 72])
def test_campaign_seeds_near_singular_regions(robot, workspace, seed):
    """The two seeds of the random campaign whose 1000-point plans drift
    1.7e-6 and 5.5e-6 m (near full stretch): the linearized prediction sees
    it (the open loop alone said 1.4e-7 and 3.7e-7 m), and the default plan,
    refined where the defect is, predicts and simulates below 1e-6 m.
    (Planned by the planners alone: both seeds' paths sweep link 1 into the
    bus, which `PlanPath` refuses; the prediction is what is tested here.)"""
    problem = LoadTask(RandomTask(seed, *workspace), 1000, robot=robot)
    plan = PlanBdg(problem)
    accuracy = PredictAccuracy(plan)
    result = Simulate(plan, "nominal")
    assert accuracy.feedback
    assert result.max_base_displacement_m > 1e-6
    assert _agree(accuracy.base_drift_m, result.max_base_displacement_m, 1.5)
    assert _agree(accuracy.path_error_m, result.max_path_error_m, 1.5)
    target = AccuracyTarget()
    refined = PlanToAccuracy(problem, PlanBdg, target)
    assert len(refined.s) > len(plan.s)
    after = PredictAccuracy(refined)
    simulated = Simulate(refined, "nominal")
    assert after.base_drift_m <= target.base_drift_m
    assert after.path_error_m <= target.path_error_m
    assert simulated.max_base_displacement_m <= 1e-6
    assert _agree(after.base_drift_m, simulated.max_base_displacement_m)
    # The refined plan is a plan of the same discrete model on its grid:
    # both optimal planners agree there.
    convex = PlanConvex(refined.problem)
    assert convex.duration == pytest.approx(refined.duration, rel=5e-3)


def test_near_singular_line_refined_to_a_tight_target(robot):
    """A line ending at rest at 99.4 % stretch, 0.11 m from the roll axis:
    a tight target splits the last intervals, and the simulation follows the
    prediction down."""
    reach, offset = 1.987, 0.11
    path = LinePath([2.6, 0.8, -0.8], [1.5 + np.sqrt(reach**2 - offset**2), offset, 0.0])
    problem = MakePathProblem(robot, path, 1000)
    plan = PlanPath(problem, "bdg")
    before = PredictAccuracy(plan)
    target = AccuracyTarget(base_drift_m=before.base_drift_m / 3,
                            path_error_m=before.path_error_m / 3)
    refined = PlanPath(problem, "bdg", target)
    after = PredictAccuracy(refined, target=target)
    assert after.base_drift_m <= target.base_drift_m
    simulated = Simulate(refined, "nominal")
    # Down there the simulation's own integration error (~2e-9 m) shows.
    assert simulated.max_base_displacement_m <= 2.5 * target.base_drift_m + 2e-9
    coarse = Simulate(plan, "nominal")
    assert simulated.max_base_displacement_m < coarse.max_base_displacement_m
    # Only where the defect is: most of the path keeps its spacing.
    spacing = np.diff(refined.problem.s)
    assert np.sum(spacing < 0.99 * np.diff(problem.s)[0]) < 0.2 * len(spacing)


@pytest.mark.parametrize("task", ["arm7_pose", pytest.param("arm6_pose",
                                                          marks=pytest.mark.long)])
def test_pose_path_prediction_matches_its_simulation(task):
    """The 6- and 7-DOF pose tasks: the default prediction takes in the
    dynamics' response (the open loop alone says 2.4x and 10x less) and
    matches the simulation (measured 1.03x on the 7-DOF tool, 0.9x on the
    6-DOF's).  The tool tracks the pose within 1e-5 m and 3e-5 rad."""
    from spacebot.analysis.redundancy import PoseTrackingErrors

    problem = LoadTask(f"package://spacebot/tasks/{task}.yaml")
    plan = PlanPath(problem, "bdg", AccuracyTarget())
    result = Simulate(plan, "nominal", EXACT)
    accuracy = PredictAccuracy(plan)
    assert accuracy.feedback
    assert _agree(accuracy.path_error_m, result.max_path_error_m)
    assert _agree(accuracy.base_drift_m, result.max_base_displacement_m)
    assert PredictAccuracy(plan, feedback=False).path_error_m < accuracy.path_error_m
    _, position, rotation = PoseTrackingErrors(plan, result)
    assert position.max() <= 1e-5 and rotation.max() <= 3e-5


def test_on_grid_keeps_the_problem(reference):
    """A problem moved onto its own grid is the same problem; with a margin
    and a tip-speed limit it keeps both."""
    same = reference.OnGrid(reference.s)
    np.testing.assert_allclose(same.dynamics.m, reference.dynamics.m, rtol=0, atol=1e-12)
    np.testing.assert_allclose(same.dynamics.b, reference.dynamics.b, rtol=0, atol=1e-12)
    from spacebot.planning.problem import WithTipSpeedLimit

    limited = WithTipSpeedLimit(reference, 0.5).WithMargin(0.1)
    grid = np.linspace(0.0, reference.path.length, 777)
    moved = limited.OnGrid(grid)
    assert moved.margin == 0.1 and moved.max_tip_speed_m_s == 0.5
    assert PlanPath(moved, "bdg").duration == pytest.approx(
        PlanPath(limited, "bdg").duration, rel=2e-3)


def test_refined_grid_splits_by_the_fourth_root_rule():
    s = np.linspace(0.0, 1.0, 5)
    share = np.array([0.0, 1.0, 16.0, 0.0])
    grid = RefinedGrid(s, share, allowed=1.0, max_points=100)
    splits = np.array([np.sum((grid > a) & (grid < b)) + 1 for a, b in zip(s[:-1], s[1:])])
    assert np.sum(share / splits**2) <= 1.0
    assert splits[0] == splits[3] == 1 and splits[2] >= 4
    assert grid[0] == 0.0 and grid[-1] == 1.0 and np.all(np.diff(grid) > 0)
    with pytest.raises(ConfigError, match="grid points"):
        RefinedGrid(s, share * 1e12, allowed=1.0, max_points=100)


def test_bad_grid_is_refused(robot):
    path = LinePath([2.0, 0.5, -0.6], [2.6, -0.5, -0.8])
    with pytest.raises(ConfigError, match="rise strictly"):
        MakePathProblem(robot, path, grid=[0.0, 0.5, 0.4, path.length])


def NearSingularLine(seed: int, shoulder: np.ndarray, reach: float) -> LinePath:
    """A seeded line from anywhere in front of the shoulder to a point at 99 %
    of the arm's stretch within 0.1 m of the roll axis (X_B through the
    shoulder): the end at rest near both of the arm's singular sets."""
    rng = np.random.default_rng(seed)
    r, d, phi = 0.99 * reach, rng.uniform(0.02, 0.1), rng.uniform(0.0, 2.0 * np.pi)
    end = shoulder + np.array([np.sqrt(r * r - d * d), d * np.cos(phi), d * np.sin(phi)])
    direction = np.array([rng.uniform(0.3, 1.0), *rng.uniform(-1.0, 1.0, 2)])
    start = shoulder + rng.uniform(0.5, 0.9) * reach * direction / np.linalg.norm(direction)
    return LinePath(start.tolist(), end.tolist())


@pytest.mark.parametrize("seed", range(6))
def test_default_plan_near_singular_lines(robot, workspace, seed):
    """Seeded lines ending at 99 % stretch within 0.1 m of the roll axis: the
    default plan (refined to the accuracy target) predicts and simulates a
    base drift <= 1e-6 m, the two agreeing (measured within 15 % on seeds
    0-5; seed 3 passes 7 mm from the roll axis and is refused)."""
    try:
        problem = MakePathProblem(robot, NearSingularLine(seed, *workspace), 1000)
    except (SingularityError, UnreachableError) as e:
        assert str(e).strip() and "\n" not in str(e)
        return
    plan = PlanPath(problem, "bdg", AccuracyTarget())
    accuracy = PredictAccuracy(plan)
    result = Simulate(plan, "nominal")
    assert accuracy.base_drift_m <= 1e-6 and result.max_base_displacement_m <= 1e-6
    assert _agree(accuracy.base_drift_m, result.max_base_displacement_m, 2.5) or (
        result.max_base_displacement_m <= 3e-9)  # the integrator's own error


@pytest.mark.parametrize("task, seed", [
    pytest.param("arm7_pose", 2, marks=pytest.mark.long), ("arm6_pose", 1)])
def test_pose_prediction_on_a_perturbed_pose_task(task, seed, tmp_path):
    """A shipped pose task with its waypoints moved up to 8 cm and its
    orientation keys up to 0.1 rad (seeded): the default prediction of the
    tool's error is within a factor of 2 of the exact simulation (measured
    0.88-1.11x on seeds 0-2 of both arms) and the tool tracks the pose within
    1e-5 m and 3e-5 rad."""
    import yaml

    from spacebot.analysis.redundancy import PoseTrackingErrors
    from spacebot.config import MODELS_DIR

    config = yaml.safe_load((MODELS_DIR / "tasks" / f"{task}.yaml").read_text())
    rng = np.random.default_rng(seed)
    config["system"] = str(MODELS_DIR / f"{task.split('_')[0]}_system.yaml")
    waypoints = np.array(config["path"]["spline"]["waypoints"])
    config["path"]["spline"]["waypoints"] = (
        waypoints + rng.uniform(-0.08, 0.08, waypoints.shape)).tolist()
    for key in config["orientation"]["keys"]:
        key["rpy_rad"] = (np.array(key["rpy_rad"]) + rng.uniform(-0.1, 0.1, 3)).tolist()
    path = tmp_path / "task.yaml"
    path.write_text(yaml.safe_dump(config))
    plan = PlanPath(LoadTask(path), "bdg", AccuracyTarget())
    result = Simulate(plan, "nominal", EXACT)
    accuracy = PredictAccuracy(plan)
    assert _agree(accuracy.path_error_m, result.max_path_error_m)
    _, position, rotation = PoseTrackingErrors(plan, result)
    assert position.max() <= 1e-5 and rotation.max() <= 3e-5
