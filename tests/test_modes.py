"""The free and wheels modes: their required forces against Drake's forward
dynamics of the whole floating system, their planning (first-order limits
binding, planners agreeing) and their simulation (momentum, attitude, path)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RigidTransform, RotationMatrix

from spacebot.config.files import MODELS_DIR, REFERENCE_TASK_URL
from spacebot.config.task import load_task_config
from spacebot.dynamics.actuation import ParseActuation
from spacebot.dynamics.modes import BaseMotionAlongPath, CalcModeForces
from spacebot.path.curves import LinePath, MakePath
from spacebot.planning import LoadTask, MakePathProblem, PlanBdg, PlanConvex, PlanPath
from spacebot.simulation.run import Simulate
from spacebot.system.model import MakeSpaceRobot, rotation_from_paper_angles

TASKS = MODELS_DIR / "tasks"
WHEELS_SYSTEM = MODELS_DIR / "paper_system_wheels.yaml"
# Planner agreement the issue asks for (the two discretisations differ by
# O(ds^2) on a grid of 1000; measured < 1e-5 on these tasks).
AGREE = 2e-3


def _random_pose(rng):
    R = RotationMatrix(Quaternion(_unit(rng.normal(size=4))))
    return RigidTransform(R, rng.normal(size=3))


def _unit(x):
    return x / np.linalg.norm(x)


def _forward_dynamics_check(robot, mode, seed, wheels=None):
    """At random grid points of random lines, random S' and S'', and a random
    base pose: the base moves with the mode's velocity (rotated into W), the
    arm gets the mode's motor torques and the base the mode's wrench (wheels:
    the moment -A tau_w), and Drake's forward dynamics of the whole floating
    plant must give the planned arm accelerations q'' S'^2 + q' S'' and, in
    wheels mode, zero base angular acceleration.  Returns the largest
    relative error, and the largest momentum relative to the arm's."""
    rng = np.random.default_rng(seed)
    plant = robot.plant
    context = plant.CreateDefaultContext()
    nv = plant.num_velocities()
    base = robot.base_v_start + np.arange(6)
    arm = robot.arm_v_indices
    worst, worst_momentum = 0.0, 0.0
    for _ in range(3):
        start = np.array([2.0, 0.0, -0.6]) + rng.uniform(-0.3, 0.3, 3)
        end = start + rng.uniform(-0.4, 0.4, 3)
        problem = MakePathProblem(robot, LinePath(start, end), 60, mode="held")
        kin = problem.dynamics.kinematics
        modal = CalcModeForces(robot, kin, ParseActuation(mode))
        for k in rng.choice(len(kin.s), 4, replace=False):
            sdot, sddot = rng.uniform(0.1, 1.0), rng.uniform(-2.0, 2.0)
            X_WB = _random_pose(rng)
            R = X_WB.rotation().matrix()
            q = robot.FullPositions(kin.q[k], X_WB)
            v = np.zeros(nv)
            v[arm] = kin.dq[k] * sdot
            u = modal.base_velocity[k] * sdot
            v[base[:3]], v[base[3:]] = R @ u[:3], R @ u[3:]
            plant.SetPositionsAndVelocities(context, np.concatenate([q, v]))
            # Drake's spatial momentum of the whole system: zero linear
            # momentum in both modes; zero angular momentum in free mode.
            h = plant.CalcSpatialMomentumInWorldAboutPoint(context, np.zeros(3))
            scale = np.abs(plant.CalcMassMatrix(context)[np.ix_(base, arm)] @ v[arm]).max()
            check = np.concatenate([h.rotational(), h.translational()]) if mode == "free" \
                else h.translational()
            worst_momentum = max(worst_momentum, np.abs(check).max() / scale)
            F = modal.forces_m[k] * sddot + modal.forces_b[k] * sdot**2
            tau = np.zeros(nv)
            tau[arm] = F[6:]
            # The base wrench [M; F] about Bcm in B -> Drake's base entries
            # (moment about Bo, force, in W).
            M_B, F_B = F[:3], F[3:6]
            M_Bo = M_B + np.cross(robot.p_BBcm_B, F_B)
            tau[base[:3]], tau[base[3:]] = R @ M_Bo, R @ F_B
            M = plant.CalcMassMatrix(context)
            Cv = plant.CalcBiasTerm(context)
            vdot = np.linalg.solve(M, tau - Cv)
            want = kin.ddq[k] * sdot**2 + kin.dq[k] * sddot
            err = np.abs(vdot[arm] - want).max() / max(np.abs(want).max(), 1.0)
            if mode == "wheels":
                err = max(err, np.abs(vdot[base[:3]]).max())
            worst = max(worst, err)
    return worst, worst_momentum


@pytest.fixture(scope="module")
def wheel_robot():
    return MakeSpaceRobot(WHEELS_SYSTEM)


@pytest.mark.parametrize("seed", [0, 1])
def test_free_forces_reproduce_drakes_floating_dynamics(seed):
    """1e-9: the forces come from Drake's mass matrix and inverse dynamics at
    the identity pose; the check runs Drake's forward dynamics (mass matrix
    and bias term) at a random pose, so only rounding separates them
    (measured ~1e-13)."""
    err, momentum = _forward_dynamics_check(MakeSpaceRobot(), "free", seed)
    assert err <= 1e-9
    assert momentum <= 1e-9


@pytest.mark.parametrize("seed", [2, 3])
def test_wheels_forces_reproduce_drakes_floating_dynamics(wheel_robot, seed):
    """Same check in wheels mode: the required base moment applied, the base
    does not start to turn (angular acceleration ~1e-13 rad/s^2) and the arm
    moves as planned; the linear momentum stays zero."""
    err, momentum = _forward_dynamics_check(wheel_robot, "wheels", seed)
    assert err <= 1e-9
    assert momentum <= 1e-9


def _random_wheels(seed, count=4):
    """The HR16 system with count wheels on seeded random axes."""
    from spacebot.config.system import ReactionWheelConfig, load_system_config

    rng = np.random.default_rng(seed)
    config = load_system_config(WHEELS_SYSTEM)
    config.model = str(MODELS_DIR / "space_manipulator.sdf")
    config.reaction_wheels = [
        ReactionWheelConfig(name=f"rw{i}", axis_B=list(_unit(rng.normal(size=3))),
                            max_torque_Nm=0.2, max_momentum_Nms=1.0)
        for i in range(count)]
    return MakeSpaceRobot(config)


@pytest.mark.parametrize("which", ["HR16 x3", "random x4"])
def test_wheel_momentum_is_minus_the_rest_angular_momentum(wheel_robot, which):
    """A h = -L: the wheels' stored momentum per unit S' against Drake's
    spatial momentum of the base and arm (about the origin; the linear
    momentum is zero, so any point gives the same), at points of a line,
    for the shipped wheels and four on seeded random axes (the minimum-norm
    h = -A^+ L; rounding, 1e-12).  The wheel torques' rows give the moment
    the base needs: -A tau = M."""
    robot = wheel_robot if which == "HR16 x3" else _random_wheels(7)
    problem = MakePathProblem(robot, LinePath([2.0, 0.5, -0.6], [2.6, -0.5, -0.8]),
                              40, mode="wheels")
    dyn = problem.dynamics
    tau = dyn.forces_b @ dyn.force_rows.G[:robot.wheels.num_wheels].T
    np.testing.assert_allclose(-robot.wheels.axes_B @ tau.T, dyn.forces_b[:, :3].T,
                               atol=1e-12)
    plant = robot.plant
    context = plant.CreateDefaultContext()
    A = robot.wheels.axes_B
    for k in (0, 7, 23, 39):
        v = np.zeros(plant.num_velocities())
        v[robot.arm_v_indices] = dyn.kinematics.dq[k]
        v[robot.base_v_start:robot.base_v_start + 6] = dyn.base_velocity[k]
        plant.SetPositionsAndVelocities(context, np.concatenate(
            [robot.FullPositions(dyn.kinematics.q[k]), v]))
        L = plant.CalcSpatialMomentumInWorldAboutPoint(context, np.zeros(3)).rotational()
        np.testing.assert_allclose(A @ dyn.wheel_momentum_per_speed[k], -L, atol=1e-12)


@pytest.fixture(scope="module")
def free_reference():
    return PlanPath(LoadTask(REFERENCE_TASK_URL, 1000, mode="free"), "bdg")


def test_free_simulation_keeps_zero_momentum_and_follows_the_path(free_reference):
    """Jets off, motor feedforward only: Drake's simulation of the floating
    plant keeps the total momentum at zero (relative to the arm's momentum in
    the base, 1e-8: the integrator's accuracy is 1e-9) and the end effector
    on the base-frame path (1e-6 m; measured ~2e-8 m), while the base moves
    centimetres and turns ~0.12 rad."""
    result = Simulate(free_reference, "nominal")
    dyn = free_reference.problem.dynamics
    robot = free_reference.problem.robot
    context = robot.plant.CreateDefaultContext()
    arm_momentum = 0.0
    for k in range(0, len(dyn.s), 50):
        robot.plant.SetPositions(context, robot.FullPositions(dyn.kinematics.q[k]))
        M = robot.plant.CalcMassMatrix(context)
        base = robot.base_v_start + np.arange(6)
        arm_momentum = max(arm_momentum, np.abs(
            M[np.ix_(base, robot.arm_v_indices)] @ dyn.kinematics.dq[k]).max()
            * free_reference.sdot[k])
    print("free:", result.Summary(), "momentum / arm momentum",
          np.abs(result.momentum).max() / arm_momentum)
    assert np.abs(result.momentum).max() <= 1e-8 * arm_momentum
    assert result.max_path_error_m <= 1e-6
    assert result.max_base_rotation_rad > 0.05  # the base really moved
    assert result.max_motor_demand_over_capability <= 1 + 1e-6
    assert result.mode == "free"


def test_free_base_motion_depends_on_the_path_only(free_reference):
    """Zero momentum: the base's final pose after the free plan is the same
    when the plan runs twice as slowly (Drake's simulation, both: measured
    1.3e-12; 1e-10 allows the integrator's 1e-9 accuracy), and it is the pose
    integrated along S from the base velocity per unit S' (the Generalized
    Jacobian; second order on 1000 points: measured 5.5e-8 rad, 2e-8 m)."""
    R, p = BaseMotionAlongPath(free_reference.s,
                               free_reference.problem.dynamics.base_velocity)
    ends = []
    for plan in (free_reference, free_reference.WithTimeScale(2.0)):
        result = Simulate(plan, "nominal")
        end = np.searchsorted(result.t, plan.duration)
        ends.append((rotation_from_paper_angles(result.base_angles[end]),
                     result.base_position[end]))
    for R_end, p_end in ends:
        assert np.abs(R_end - R[-1]).max() <= 1e-6
        # base_position is the centre of mass's: Bo = Bcm in this model.
        assert np.abs(p_end - p[-1]).max() <= 1e-7
    assert np.abs(ends[0][0] - ends[1][0]).max() <= 1e-10


@pytest.mark.parametrize("task", ["reference.yaml", "line.yaml"])
def test_free_is_faster_than_held(task):
    """With the jets off and the base free only the motors bind, and the
    plans are faster than the held ones (reference 0.918 s vs 2.486 s)."""
    held = PlanPath(LoadTask(TASKS / task, 1000), "bdg")
    free = PlanPath(LoadTask(TASKS / task, 1000, mode="free"), "bdg")
    assert free.duration < held.duration
    assert set(free.BindingLimits()) <= {"phi4", "phi5", "phi6"}
    assert np.all(np.array(free.PeakJetForces()) == 0)


def test_inertial_path_in_free_mode():
    """A line fixed in space: the end effector follows it in Drake's
    simulation (1e-4 m; measured ~1e-7 m) while the base turns; both planners
    agree."""
    problem = LoadTask(TASKS / "line_inertial.yaml", 400)
    plan = PlanPath(problem, "bdg")
    convex = PlanPath(problem, "convex")
    assert convex.duration == pytest.approx(plan.duration, rel=AGREE)
    result = Simulate(plan, "nominal")
    print("inertial:", result.Summary())
    assert result.max_path_error_m <= 1e-4
    assert result.max_base_rotation_rad > 0.01
    # The base-frame image of the path is not the path: the frame matters.
    assert problem.path.Project(result.p_BE)[1].max() > 1e-3


def test_wheels_hold_attitude_and_stay_within_their_limits():
    """HR16-class wheels: Drake's simulation with the wheels as bodies holds
    the attitude (1e-5 rad; measured ~1e-9) and the base-frame path (1e-6 m)
    with the wheels' torques and momenta within their limits; the simulated
    momentum is the planned one; the total momentum stays zero."""
    plan = PlanPath(LoadTask(TASKS / "reference_wheels.yaml", 1000), "bdg")
    result = Simulate(plan, "nominal")
    summary = plan.Summary()
    print("wheels:", result.Summary(), summary["peak_wheel_torque_Nm"])
    assert result.max_base_rotation_rad <= 1e-5
    assert result.max_path_error_m <= 1e-6
    assert np.all(np.abs(result.wheel_torque_Nm) <= result.wheel_max_torque_Nm + 1e-12)
    assert np.all(result.max_wheel_momentum_Nms <= result.wheel_max_momentum_Nms)
    np.testing.assert_allclose(result.max_wheel_momentum_Nms,
                               summary["peak_wheel_momentum_Nms"], rtol=1e-3)
    assert max(summary["peak_wheel_torque_Nm"]) == pytest.approx(0.2, rel=1e-9)
    assert np.abs(result.momentum).max() <= 1e-9


def test_larger_wheels_scale_the_time_as_one_over_root_torque():
    """Where only the wheels' torque rows bind (no momentum, motor or speed
    limit), the rows are homogeneous in (S'', S'^2): wheels of k times the
    torque run the path k^-1/2 times as long.  The larger wheels (1 N m)
    against the HR16-class (0.2 N m): 1/sqrt(5) (measured to 4e-16; the
    planner's own tolerance is 1e-9)."""
    times = []
    for system in ("paper_system_wheels.yaml", "paper_system_wheels_large.yaml"):
        robot = MakeSpaceRobot(MODELS_DIR / system)
        path = MakePath(load_task_config(REFERENCE_TASK_URL).path)
        problem = MakePathProblem(robot, path, 1000, mode="wheels")
        plan = PlanPath(problem, "bdg")
        assert set(plan.BindingLimits()) <= {"rw_x torque", "rw_y torque", "rw_z torque"}
        times.append(plan.duration)
    assert times[1] == pytest.approx(times[0] / np.sqrt(5.0), rel=1e-9)


def test_wheel_momentum_capacity_binds_and_planners_agree():
    """Small wheels (0.5 N m s): the momentum bound S' <= h_max / |h'| is
    active on the plan, both planners honour it and agree within 0.2 %
    (measured 2.2e-6), and the simulated wheels stay within their capacity
    and hold the attitude."""
    problem = LoadTask(TASKS / "reference_wheels_small.yaml", 1000)
    bdg, convex = PlanPath(problem, "bdg"), PlanPath(problem, "convex")
    assert convex.duration == pytest.approx(bdg.duration, rel=AGREE)
    for plan in (bdg, convex):
        assert "rw_z momentum" in plan.BindingLimits()
        assert plan.SpeedUse().max() <= 1 + 1e-9
    result = Simulate(bdg, "nominal")
    print("small wheels:", bdg.duration, convex.duration, result.Summary())
    # The bound holds at the grid points; between them S' and h'(S) vary
    # and the momentum can pass the capacity by O(ds^2): measured 3.6e-6.
    capacity = result.wheel_max_momentum_Nms
    assert np.all(result.max_wheel_momentum_Nms <= capacity * (1 + 1e-5))
    assert result.max_base_rotation_rad <= 1e-5  # measured 1.6e-9


def test_joint_speed_limit_binds_and_planners_agree():
    """The speed-limited arm (<velocity> 1 rad/s): phi4's speed bound binds
    on the free reference task and both planners agree within 0.2 %; the
    planned joint rates stay within 1 rad/s."""
    problem = LoadTask(TASKS / "reference_speed_limited.yaml", 1000)
    bdg, convex = PlanPath(problem, "bdg"), PlanPath(problem, "convex")
    assert convex.duration == pytest.approx(bdg.duration, rel=AGREE)
    assert "phi4 speed" in bdg.BindingLimits()
    rates = np.abs(problem.dynamics.kinematics.dq * bdg.sdot[:, None])
    assert rates.max() == pytest.approx(1.0, rel=1e-6)


@pytest.mark.parametrize("seed", [11, 12])
def test_free_mode_on_seeded_random_lines(seed):
    """Random lines in reach: both planners agree (0.5 %, as the held
    campaign asks) and Drake's simulation keeps the end effector on the path
    (1e-6 m) with zero total momentum, the jets off.  (The planners alone:
    seed 11's line brings the tool 2 mm into the bus, which `PlanPath`
    refuses; the free-floating dynamics are what is tested here.)"""
    rng = np.random.default_rng(seed)
    start = np.array([2.2, 0.0, -0.5]) + rng.uniform(-0.3, 0.3, 3)
    end = start + rng.uniform(-0.5, 0.5, 3)
    problem = MakePathProblem(MakeSpaceRobot(), LinePath(start, end), 400, mode="free")
    bdg, convex = PlanBdg(problem), PlanConvex(problem)
    assert convex.duration == pytest.approx(bdg.duration, rel=5e-3)
    result = Simulate(bdg, "nominal")
    assert result.max_path_error_m <= 1e-6
    assert np.abs(result.momentum).max() <= 1e-7
    assert result.max_jet_demand_over_capability == 0


def _cli(*args):
    out = subprocess.run([sys.executable, "-m", "spacebot", *args], capture_output=True,
                         text=True, check=True)
    return json.loads(out.stdout)


def test_cli_plan_simulate_compare_json():
    plan = _cli("plan", str(TASKS / "reference_wheels.yaml"), "--json",
                "--grid-points", "300")
    assert plan["mode"] == "wheels" and len(plan["peak_wheel_momentum_Nms"]) == 3
    free = _cli("plan", str(TASKS / "line.yaml"), "--mode", "free", "--json")
    assert free["mode"] == "free" and free["total_impulse_Ns"] == 0.0
    compare = _cli("compare", str(TASKS / "line.yaml"), "--modes", "held,free",
                   "--json", "--grid-points", "300")
    held, free = compare["results"]["held"], compare["results"]["free"]
    assert free["time_s"] < held["time_s"]
    assert free["total_impulse_Ns"] == 0 < held["total_impulse_Ns"]
    assert free["max_base_rotation_rad"] > held["max_base_rotation_rad"]
    sim = _cli("simulate", str(TASKS / "reference_wheels_small.yaml"), "--json",
               "--grid-points", "300")
    assert sim["mode"] == "wheels"
    # 300 points: passes the capacity by 4e-5 between grid points (O(ds^2)).
    assert max(sim["max_wheel_momentum_Nms"]) <= 0.5 * (1 + 1e-4)


def test_feedforward_csv_has_the_wheel_torques(tmp_path):
    """plan --csv in wheels mode: one tau column a wheel, the same torques
    as the simulation's wheel feedforward (the rows' cubics) at the grid
    times, to rounding; the jets' columns are zero (jets off)."""
    from spacebot.simulation.modes import WheelFeedforwardTrajectory

    plan = PlanPath(LoadTask(TASKS / "reference_wheels_small.yaml", 200), "bdg")
    out = tmp_path / "ff.csv"
    plan.SaveFeedforwardCsv(out)
    table = np.genfromtxt(out, delimiter=",", names=True)
    wheels = [f"tau_{n}_Nm" for n in plan.problem.robot.wheels.names]
    csv = np.column_stack([table[n] for n in wheels])
    trajectory = WheelFeedforwardTrajectory(plan)
    expected = np.array([trajectory.value(t)[:, 0] for t in plan.t])
    np.testing.assert_allclose(csv, expected, rtol=0, atol=1e-10)
    assert np.abs(csv).max() == pytest.approx(0.1, rel=1e-9)  # rw torque binds
    assert all(np.all(table[f"F_{n}_N"] == 0) for n in plan.problem.robot.jets.names)


def test_check_a_saved_plan_of_an_inertial_path(tmp_path, capsys):
    """A plan of a path fixed in space, saved and checked against its task:
    its joint angles trace the task's own q(S) (the base moves), so it is
    the task's path, and the time-optimal plan uses a limit fully (ratio 1
    to 1e-9)."""
    from spacebot import cli

    task = str(TASKS / "line_inertial.yaml")
    saved = tmp_path / "plan.npz"
    assert cli.main(["plan", task, "--grid-points", "200", "--save", str(saved)]) == 0
    capsys.readouterr()
    assert cli.main(["check", task, "--grid-points", "200", "--motion", str(saved),
                     "--json"]) == 0
    checked = json.loads(capsys.readouterr().out)
    assert checked["feasible"]
    assert checked["worst_ratio"] == pytest.approx(1.0, abs=1e-9)


def test_compare_with_a_margin(capsys):
    """compare --margin R: every mode planned with (1 - R) of its limits.
    Where only force rows bind (held: jets; free: motors), the time is
    T0 / sqrt(1 - R) to the planner's 1e-9."""
    from spacebot import cli

    R = 0.19
    args = ["compare", str(TASKS / "reference_wheels.yaml"), "--grid-points", "200",
            "--modes", "held,free", "--json"]
    assert cli.main(args) == 0
    plain = json.loads(capsys.readouterr().out)
    assert cli.main(args + ["--margin", str(R)]) == 0
    margined = json.loads(capsys.readouterr().out)
    assert plain["margin"] == 0.0 and margined["margin"] == R
    for mode in ("held", "free"):  # wheels: test_margin_on_wheels_is_smaller_...
        assert margined["results"][mode]["time_s"] == pytest.approx(
            plain["results"][mode]["time_s"] / np.sqrt(1 - R), rel=1e-9)


def test_free_mode_variants_integrate_at_1e_9():
    """Every entry to the simulation (Simulate's default, the command line's
    VariantOptions) integrates a free-mode plan at 1e-9, the others as
    their preset; an explicit accuracy is kept."""
    from spacebot.simulation.options import VariantOptions

    for variant in ("nominal", "jets-off", "pwm"):
        assert VariantOptions(variant, "free").accuracy == 1e-9
    assert VariantOptions("nominal").accuracy == 1e-6
    assert VariantOptions("nominal", "wheels").accuracy == 1e-6
    assert VariantOptions("nominal", "free", accuracy=1e-7).accuracy == 1e-7
