"""Pose paths on the 6- and 7-DOF arms (spacebot.path, spacebot.kinematics.pose).

Every number is checked against an independent derivation: the pose by Drake's
forward kinematics of q(S), q' and q'' against central differences of q(S)
(whose error halves twice when the step halves: second order), the time of
the switching-point planner against the convex program's, the plan against
Drake's simulation of the full floating-base dynamics, and the tip-speed
bound against the plan's tip speed.
"""

from __future__ import annotations

import contextlib
import io
import json

import numpy as np
import pytest
from pydrake.math import RollPitchYaw, RotationMatrix

from spacebot import cli
from spacebot.config.files import MODELS_DIR
from spacebot.config.task import load_task_config
from spacebot.core.errors import SingularityError, UnreachableError
from spacebot.kinematics.pose import ResolveArm
from spacebot.kinematics.pose_terms import PoseErrors, PoseOf
from spacebot.kinematics.solve import SolvePathKinematics
from spacebot.path.curves import LinePath, SplinePath
from spacebot.path.orientation import (
    FixedOrientation,
    PosePath,
    SlerpOrientation,
    SplineOrientation,
)
from spacebot.path.rotations import RotationVector
from spacebot.planning import LoadTask, MakePathProblem, PlanBdg, PlanConvex
from spacebot.planning.problem import CheckGridResolution, WithTipSpeedLimit
from spacebot.simulation.run import Simulate
from spacebot.system.model import MakeSpaceRobot

ARM7_TASK = MODELS_DIR / "tasks" / "arm7_pose.yaml"
ARM6_TASK = MODELS_DIR / "tasks" / "arm6_pose.yaml"


@pytest.fixture(scope="module")
def arm7():
    return MakeSpaceRobot(MODELS_DIR / "arm7_system.yaml")


@pytest.fixture(scope="module")
def arm6():
    return MakeSpaceRobot(MODELS_DIR / "arm6_system.yaml")


def arm7_task(robot, objective, num_points):
    """The shipped 7-DOF task with this redundancy objective."""
    config = load_task_config(ARM7_TASK)
    config.redundancy = objective
    return LoadTask(config, num_points, robot=robot)


def _quaternion(R):
    return RotationMatrix(R).ToQuaternion().wxyz()


def random_pose_path(robot, rng, kind, redundancy=None):
    """A pose path from the pose of a random posture to that of a nearby one:
    a line for the tip, slerp or a spline (through a middle key) for the
    orientation.  Postures: each joint within 1.2 rad of the nominal posture
    (across the workspace, within the joint limits)."""
    na = robot.num_arm_joints
    q_a = np.asarray(robot.config.nominal_posture) + rng.uniform(-1.2, 1.2, na)
    q_b = q_a + rng.uniform(-0.5, 0.5, na)
    q_m = 0.5 * (q_a + q_b) + rng.uniform(-0.1, 0.1, na)
    p, R = PoseOf(robot, np.array([q_a, q_m, q_b]))
    line = LinePath(p[0], p[2])
    keys = np.array([_quaternion(R[i]) for i in range(3)])
    if kind == "slerp":
        profile = SlerpOrientation(keys[[0, 2]], np.array([0.0, line.length]))
    else:
        profile = SplineOrientation(keys, np.array([0.0, 0.5, 1.0]) * line.length)
    return PosePath(line, profile, redundancy, nominal_posture=q_a), q_a


def _difference_errors(robot, path, s0, h):
    """Largest |central difference - q'| and |second difference - q''| at s0
    (M,) with step h."""
    s = np.concatenate([s0 - h, s0, s0 + h])
    kin = SolvePathKinematics(robot, path, s)
    M = len(s0)
    q_m, q_0, q_p = kin.q[:M], kin.q[M:2 * M], kin.q[2 * M:]
    d1 = (q_p - q_m) / (2 * h) - kin.dq[M:2 * M]
    d2 = (q_p - 2 * q_0 + q_m) / h**2 - kin.ddq[M:2 * M]
    return np.abs(d1).max(), np.abs(d2).max()


def check_kinematics(robot, path, num_points=400):
    """The properties every solution must have; returns the kinematics."""
    s = np.linspace(0.0, path.length, num_points)
    kin = SolvePathKinematics(robot, path, s)
    # Forward kinematics (Drake, an independent evaluation) reproduces the pose.
    position, rotation = PoseErrors(robot, path, kin.s, kin.q)
    assert position.max() <= 1e-9 and rotation.max() <= 1e-9
    # Continuous: no grid step above the planner's grid-resolution bound
    # (raises otherwise), and within the joint limits of the SDFormat file.
    CheckGridResolution(kin)
    lower = robot.plant.GetPositionLowerLimits()[robot.arm_q_indices]
    upper = robot.plant.GetPositionUpperLimits()[robot.arm_q_indices]
    assert np.all(kin.q >= lower) and np.all(kin.q <= upper)
    # q', q'' against central differences of q(S): both second order, so
    # halving h divides the error by 4 (3..5 allows the next term; the
    # errors stay far above the rounding of q, 1e-15 / h^2 ~ 1e-10).
    # Away from the keys and waypoints, where the splines' third derivatives
    # (slerp's first) jump and the differences drop an order.
    s0 = np.array([0.13, 0.29, 0.46, 0.61, 0.78, 0.92]) * path.length
    breaks = list(path.orientation.s_keys)
    if isinstance(path.position, SplinePath):
        breaks += list(path.position.Project(path.position.waypoints)[0])
    s0 = s0[np.min(np.abs(s0[:, None] - np.array(breaks)), axis=1) > 0.025 * path.length]
    assert len(s0) >= 2
    coarse = _difference_errors(robot, path, s0, 1e-2 * path.length)
    fine = _difference_errors(robot, path, s0, 5e-3 * path.length)
    for c, f in zip(coarse, fine):
        assert c < 1e-2 * max(1.0, np.abs(kin.ddq).max())
        assert f < 1e-12 or 3.0 <= c / f <= 5.0, (c, f)
    return kin


@pytest.mark.parametrize("objective", ["posture", "reaction"])
def test_shipped_7dof_task(objective, arm7):
    path = arm7_task(arm7, objective, 300).path
    kin = check_kinematics(arm7, path)
    track = ResolveArm(arm7, path, 1e-2)
    assert track.objective == objective and track.redundant_joint is not None
    # The redundant joint follows its spline psi(S) exactly.
    np.testing.assert_allclose(kin.q[:, track.redundant_joint], track.psi(kin.s),
                               atol=1e-12)


def test_shipped_6dof_task(arm6):
    problem = LoadTask(ARM6_TASK, 300, robot=arm6)
    check_kinematics(arm6, problem.path)


@pytest.mark.parametrize("seed", range(6))
def test_random_pose_paths(seed, arm6, arm7):
    """Seeded random pose paths across the workspace on both arms, both
    orientation profiles and both objectives: at least 5 of every 6 solve
    (the straight line between two reachable poses may leave the workspace or
    cross a singularity: refused, naming S; 35 of these 36 solve), and every
    solution has every property."""
    rng = np.random.default_rng(seed)
    solved = 0
    cases = [(arm6, kind, None) for kind in ("slerp", "spline")]
    cases += [(arm7, kind, obj) for kind in ("slerp", "spline")
              for obj in ("posture", "reaction")]
    for robot, kind, objective in cases:
        path, q_a = random_pose_path(robot, rng, kind, objective)
        try:
            kin = check_kinematics(robot, path, 200)
        except (SingularityError, UnreachableError):
            continue
        solved += 1
        if robot.num_arm_joints == 6:  # the start posture is the one it left
            np.testing.assert_allclose(kin.q[0], q_a, atol=1e-9)
    assert solved >= 5


def test_grid_independent(arm7):
    """q(S) is one function of S: the grid's points and points in between,
    asked for separately, agree with a solve on a finer grid to 1e-12 rad."""
    problem = LoadTask(ARM7_TASK, 201, robot=arm7)
    fine = SolvePathKinematics(arm7, problem.path, np.linspace(0, problem.path.length,
                                                               2001))
    coarse = problem.dynamics.kinematics
    np.testing.assert_allclose(coarse.q, fine.q[::10], atol=1e-12)
    np.testing.assert_allclose(coarse.ddq, fine.ddq[::10], atol=1e-9)


def test_fixed_orientation_and_pure_rotation(arm7):
    """A fixed orientation keeps R constant (w = 0); a pure rotation about a
    fixed tip point has S = the rotation angle: |w| = 1 rad per unit S."""
    q0 = np.asarray(arm7.config.nominal_posture)
    p, R = PoseOf(arm7, q0)
    fixed = PosePath(LinePath(p[0], p[0] + [-0.3, 0.2, -0.2]),
                     FixedOrientation(_quaternion(R[0]), 0.0 + np.sqrt(0.17)))
    kin = check_kinematics(arm7, fixed, 200)
    _, R_all = PoseOf(arm7, kin.q)
    assert np.abs(RotationVector(R_all @ R[0].T)).max() <= 1e-9
    turn = RollPitchYaw([0.0, 0.0, 0.8]).ToRotationMatrix().matrix()
    keys = np.array([_quaternion(R[0]), _quaternion(turn @ R[0])])
    spin = PosePath(p[0], SlerpOrientation(keys, np.array([0.0, 0.8])))
    assert spin.pure_rotation and spin.length == pytest.approx(0.8, abs=1e-12)
    _, w, _ = spin.EvaluateOrientation(np.linspace(0, 0.8, 7))
    np.testing.assert_allclose(np.linalg.norm(w, axis=1), 1.0, atol=1e-12)
    kin = check_kinematics(arm7, spin, 200)
    p_all, _ = PoseOf(arm7, kin.q)
    assert np.abs(p_all - p[0]).max() <= 1e-9


@pytest.fixture(scope="module")
def arm7_plans(arm7):
    """The shipped 7-DOF task at N = 1000 with each objective: bdg, convex."""
    plans = {}
    for objective in ("posture", "reaction"):
        problem = arm7_task(arm7, objective, 1000)
        plans[objective] = (PlanBdg(problem), PlanConvex(problem))
    return plans


def test_planners_agree_on_7dof(arm7_plans):
    """The switching-point and convex planners, two formulations of the same
    discrete problem, agree within 0.2 % (found: < 1e-6) on both objectives."""
    for bdg, convex in arm7_plans.values():
        print(bdg.duration, convex.duration)
        assert convex.duration == pytest.approx(bdg.duration, rel=2e-3)


def test_reaction_objective_is_no_slower(arm7_plans):
    """The reaction null space spares the jets: on the shipped task it plans
    in 2.92 s against 4.92 s for the posture objective (the README's numbers),
    with the jets binding in both."""
    posture = arm7_plans["posture"][0]
    reaction = arm7_plans["reaction"][0]
    print("posture", posture.duration, posture.BindingLimits())
    print("reaction", reaction.duration, reaction.BindingLimits())
    assert reaction.duration <= posture.duration
    assert reaction.duration == pytest.approx(2.918, abs=2e-3)
    assert posture.duration == pytest.approx(4.916, abs=2e-3)
    assert any(name.startswith("jet") for name in posture.BindingLimits())


def test_tip_speed_limit(arm7):
    """max_tip_speed_m_s bounds S' by v on an arc-length path: the plan's tip
    speed, J q' S' by forward kinematics, stays at or below v and reaches it."""
    problem = WithTipSpeedLimit(LoadTask(ARM7_TASK, 400, robot=arm7), 0.3)
    plan = PlanBdg(problem)
    assert "tip speed" in plan.BindingLimits()
    kin = problem.dynamics.kinematics
    tip = np.linalg.norm(np.diff(PoseOf(arm7, kin.q)[0], axis=0), axis=1) / np.diff(kin.s)
    assert np.max(plan.sdot * np.concatenate([tip, tip[-1:]])) <= 0.3 * (1 + 1e-6)
    assert np.max(plan.sdot) == pytest.approx(0.3, rel=1e-9)


def test_nominal_simulation_on_7dof(arm7):
    """Drake's simulation of the full floating-base model under the plan's
    feedforward (jets and all seven motors) holds the base and follows the
    pose path: base displacement <= 1e-6 m, and over the plan the end
    effector's pose (forward kinematics of the simulated q against the pose
    path at the plan's S(t)) within 1e-6 m and 1e-6 rad.  N = 3000: the
    feedforward between grid points is exact only to the grid's resolution
    (at N = 1000: 4.0e-7 m and 2.1e-6 rad; at N = 3000: 2.6e-8 m and 1.4e-7
    rad)."""
    problem = LoadTask(ARM7_TASK, 3000, robot=arm7)
    plan = PlanBdg(problem)
    result = Simulate(plan, "nominal")
    print(result.Summary())
    assert result.max_base_displacement_m <= 1e-6
    assert result.max_base_rotation_rad <= 1e-6
    inside = result.t <= plan.duration
    s, _, _ = plan.PathStateAt(result.t[inside])
    position, rotation = PoseErrors(arm7, problem.path, s, result.q[inside])
    print("pose error", position.max(), rotation.max())
    assert position.max() <= 1e-6 and rotation.max() <= 1e-6
    # The simulation's own metric: the same, and after the plan at S = L.
    np.testing.assert_allclose(result.orientation_error[inside], rotation, rtol=1e-12,
                               atol=1e-15)
    assert result.max_orientation_error_rad <= 1e-6
    assert result.Summary()["max_orientation_error_rad"] == result.max_orientation_error_rad
    assert result.max_jet_demand_over_capability <= 1.0 + 1e-6


def _cli_json(argv):
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert cli.main(argv + ["--json"]) == 0
    return json.loads(out.getvalue())


def test_check_and_size_on_7dof(arm7_plans, tmp_path):
    """The commands on top run unchanged on the 7-DOF pose task: `check`
    finds the saved optimal plan feasible with a limit reached (worst ratio
    1, the plan's own bound), and `size` finds jets weaker than the model's
    10 N enough for 1.5 times the optimal time (the time falls as the jet
    limit grows, so the smallest limit for a longer time is below 10 N)."""
    task = str(ARM7_TASK)
    saved = tmp_path / "plan.npz"
    reaction = arm7_plans["reaction"][0]
    reaction.Save(saved)
    checked = _cli_json(["check", task, "--motion", str(saved)])
    assert checked["feasible"] and checked["worst_ratio"] == pytest.approx(1.0, abs=1e-6)
    sized = _cli_json(["size", task, "--time", f"{1.5 * reaction.duration:.6f}",
                       "--grid-points", "300"])
    assert 1.0 < sized["min_jet_force_N"] < 10.0


@pytest.mark.parametrize("seed", range(3))
def test_planners_agree_on_random_7dof_paths(seed, arm7):
    """On seeded random spline pose paths of the 7-DOF arm, with each
    redundancy objective, the two planners agree within 0.2 % (found: within
    1.3e-5 on twelve such paths)."""
    for objective in ("posture", "reaction"):
        path, _ = random_pose_path(arm7, np.random.default_rng(100 + seed), "spline",
                                   objective)
        problem = MakePathProblem(arm7, path, 300)
        bdg, convex = PlanBdg(problem), PlanConvex(problem)
        assert convex.duration == pytest.approx(bdg.duration, rel=2e-3)


def test_pure_rotation_plans(arm7):
    """A pure rotation (S the angle) plans like any path: the planners agree
    within 0.2 %, and a tip-speed limit (the tip stands still: no bound)
    leaves the time unchanged."""
    q0 = np.asarray(arm7.config.nominal_posture)
    p, R = PoseOf(arm7, q0)
    turn = RollPitchYaw([0.0, 0.4, 0.8]).ToRotationMatrix().matrix()
    keys = np.array([_quaternion(R[0]), _quaternion(turn @ R[0])])
    angle = np.linalg.norm(RotationVector(turn[None])[0])
    spin = PosePath(p[0], SlerpOrientation(keys, np.array([0.0, angle])), "reaction")
    problem = MakePathProblem(arm7, spin, 300)
    bdg, convex = PlanBdg(problem), PlanConvex(problem)
    assert convex.duration == pytest.approx(bdg.duration, rel=2e-3)
    slow = PlanBdg(WithTipSpeedLimit(problem, 0.01))
    assert slow.duration == pytest.approx(bdg.duration, rel=1e-12)


def test_start_far_from_the_nominal_posture(arm7):
    """A start pose far from the nominal posture (every joint 2 rad away,
    beyond Newton's pi/2 reach from it) falls back to Drake's
    InverseKinematics; the solution has every property all the same."""
    path, q_a = random_pose_path(arm7, np.random.default_rng(7), "spline", "posture")
    path.nominal_posture = q_a + 2.0 * np.sign(np.cos(np.arange(7)))
    kin = check_kinematics(arm7, path, 200)
    assert np.max(np.abs(kin.q[0] - path.nominal_posture)) > 0.1
