"""Verification by simulation (the paper's Figs. 7-9), measured."""

import dataclasses

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from spacebot.config.files import DEFAULT_SYSTEM_URL, REFERENCE_TASK_URL
from spacebot.config.system import load_system_config
from spacebot.config.task import LimitsConfig, LinePathConfig, PathConfig, TaskConfig
from spacebot.core.errors import ConfigError
from spacebot.planning import LoadTask, PlanBdg
from spacebot.simulation.base_hold import BaseHoldController
from spacebot.simulation.diagram import MakeSimulationDiagram
from spacebot.simulation.options import SimulationOptions, VariantOptions
from spacebot.simulation.run import Simulate
from spacebot.system.model import MakeSpaceRobot

# A plan keeps its limits to round-off at the grid points (BDG refuses a plan
# above 1e-7; here they hold to ~1e-13).
MAX_DEMAND = 1.0 + 1e-9


@pytest.fixture(scope="module")
def plan():
    return PlanBdg(LoadTask(REFERENCE_TASK_URL, 1000))


@pytest.fixture(scope="module")
def nominal(plan):
    return Simulate(plan, "nominal")


def test_nominal_feedforward_holds_the_base(nominal):
    """The issue's bounds; the paper reports < 6e-4 m."""
    assert nominal.max_base_displacement_m <= 1e-5
    assert nominal.max_base_rotation_rad <= 5e-5
    assert nominal.max_path_error_m <= 1e-3
    # The plan uses the jets fully but never beyond their limits.
    assert nominal.max_jet_demand_over_capability == pytest.approx(1.0, abs=1e-6)
    assert np.all(nominal.jet_feedback == 0)
    print("nominal:", nominal.Summary())


def test_stepping_at_the_grid_times_keeps_loose_accuracy_exact(plan, nominal):
    """The simulator stops at every grid time, where T*(t) jumps, and plays
    the feedforward one interval at a time, so no Runge-Kutta step sees the
    jump: with the error control 1e4
    times looser the nominal base still moves < 1e-8 m (stepping through the
    jumps, accuracy 1e-5 gave 1.2e-6 m; 1e-9 gave 1.8e-9 m)."""
    loose = Simulate(plan, "nominal", VariantOptions("nominal", accuracy=1e-5))
    assert loose.max_base_displacement_m <= 1e-8
    assert loose.max_base_rotation_rad <= 1e-8
    assert loose.max_path_error_m <= 1e-7
    assert nominal.max_base_displacement_m <= 1e-8
    # One Runge-Kutta step per interval, and no more: a step across a jump
    # (or a second step before each, as the simulator once took) would show
    # as about twice the steps (measured 1151 for 999 intervals and the 0.5 s
    # hold at 10 ms, 3492 derivative evaluations; 2150 with a delta step).
    intervals = len(plan.t) - 1 + 50
    assert intervals - 50 <= nominal.integrator_steps <= 1.25 * intervals
    assert nominal.derivative_evaluations >= 3 * nominal.integrator_steps
    assert nominal.Summary()["integrator_steps"] == nominal.integrator_steps


def test_base_hold_controller_matches_plant_kinematics():
    """The controller reads the base pose from the floating joint's state in
    NumPy; the same law through the plant and Drake's AngleAxis agrees to
    rounding, for rotations up to near pi and unnormalised quaternions."""
    robot = MakeSpaceRobot()
    rng = np.random.default_rng(3)
    for X_WB0 in (RigidTransform(), RigidTransform(RollPitchYaw(0.3, -0.2, 1.0),
                                                   [0.1, 0.2, 0.3])):
        controller = BaseHoldController(
            robot, np.array([1.0, 2.0, 3.0]), np.array([0.4, 0.5, 0.6]), 7.0, 8.0, X_WB0
        )
        context = controller.CreateDefaultContext()
        for scale in (1e-7, 1e-2, 0.5, 3.0):
            for _ in range(10):
                X_WB = RigidTransform(RollPitchYaw(*(scale * rng.normal(size=3))),
                                      rng.normal(size=3))
                q = robot.FullPositions(rng.normal(size=3), X_WB)
                q[robot.base_q_start : robot.base_q_start + 4] *= 1 + 1e-9
                x = np.concatenate([q, rng.normal(size=robot.plant.num_velocities())])
                controller.get_input_port().FixValue(context, x)
                fast = controller.get_output_port().Eval(context)
                slow = robot.JetForcesFromBaseWrench(controller.CalcBaseHoldWrench(x))
                np.testing.assert_allclose(fast, slow, rtol=1e-12, atol=1e-12)


def test_jets_off_drifts_and_conserves_momentum(plan, nominal):
    result = Simulate(plan, "jets-off")
    assert result.max_base_displacement_m >= 0.01 or result.max_base_rotation_rad >= 0.05
    # No external force: momentum about the system centre of mass stays at its
    # initial value.  Scale: the momentum the arm's links carry, their mass
    # times the end effector's top path speed.
    link_mass = 8.0
    scale = link_mass * plan.sdot.max()
    drift = np.max(np.abs(result.momentum - result.momentum[0]))
    assert drift <= 1e-8 * scale
    assert np.all(result.jet_applied == 0)
    print("jets-off:", result.Summary(), "momentum drift", drift)


def test_jets_short_saturate(plan, nominal):
    """Planned with jet limits 20 % above what the simulated jets give."""
    result = Simulate(plan, "jets-short")
    assert result.max_jet_demand_over_capability == pytest.approx(1.2, rel=1e-6)
    assert result.max_base_displacement_m >= 100 * max(
        nominal.max_base_displacement_m, 1e-9
    )
    assert result.max_base_displacement_m >= 1e-3
    print("jets-short:", result.Summary())


def test_modelling_error_with_and_without_pd(plan):
    with_pd = Simulate(plan, "model-error")
    without = Simulate(
        plan, "model-error", VariantOptions("model-error", attitude_control=False)
    )
    assert with_pd.max_base_displacement_m <= 1e-3
    assert without.max_base_displacement_m > 2 * with_pd.max_base_displacement_m
    ff = np.abs(with_pd.jet_feedforward).max()
    fb = np.abs(with_pd.jet_feedback).max()
    assert fb < 0.2 * ff  # the feedback share is small (Fig. 7)
    print("model-error + PD:", with_pd.Summary())
    print("model-error, no PD:", without.Summary())


def test_explicit_body_errors_and_jet_errors(plan):
    options = SimulationOptions(
        body_errors={"link1": 0.03, "link2": -0.03, "spacecraft": 0.03},
        jet_misalignment_rad=0.01, jet_force_scale=0.98, attitude_control=True,
    )
    result = Simulate(plan, "model-error", options)
    # Jet errors need jet force the time-optimal plan does not leave spare:
    # the PD loop saturates where the jets are at their limits, so it only
    # trims the drift (to within 2 mm) instead of removing it.
    assert result.max_base_displacement_m <= 2e-3
    assert np.abs(result.jet_feedback).max() > 0
    open_loop = Simulate(
        plan, "model-error", dataclasses.replace(options, attitude_control=False)
    )
    assert open_loop.max_base_displacement_m > result.max_base_displacement_m


def test_plan_from_another_model_is_refused(plan):
    other = load_system_config(DEFAULT_SYSTEM_URL)
    other.jets[4] = dataclasses.replace(other.jets[4], p_BJ=[-1.0, 0.0, 0.0])
    with pytest.raises(ConfigError, match="another model"):
        Simulate(plan, "nominal", system=other)


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        ({"attitude_bandwidth_rad_s": -1.0}, "attitude_bandwidth_rad_s"),
        ({"joint_kp": -5.0}, "joint_kp"),
        ({"random_error_fraction": -0.03}, "random_error_fraction"),
        ({"body_errors": {"link9": 0.1}}, "unknown bodies"),
        ({"motor_limits": "file"}, "motor_limits"),
    ],
)
def test_bad_options(plan, kwargs, needle):
    with pytest.raises(ConfigError, match=needle):
        Simulate(plan, "nominal", SimulationOptions(**kwargs))


def test_unknown_variant(plan):
    with pytest.raises(ConfigError, match="unknown variant"):
        Simulate(plan, "jets-sideways")


def test_cli_simulate_json_contract():
    import json
    import subprocess
    import sys

    out = subprocess.run(
        [sys.executable, "-m", "spacebot", "simulate", REFERENCE_TASK_URL, "--variant",
         "nominal", "--grid-points", "400", "--json"],
        capture_output=True, text=True,
    )
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    for key in ("variant", "max_base_displacement_m", "max_base_rotation_rad",
                "max_path_error_m", "max_jet_demand_over_capability",
                "max_motor_demand_over_capability"):
        assert key in data
    assert data["max_base_displacement_m"] < 1e-5
    bad = subprocess.run(
        [sys.executable, "-m", "spacebot", "simulate", REFERENCE_TASK_URL, "--variant",
         "sideways"], capture_output=True, text=True,
    )
    assert bad.returncode != 0 and len(bad.stderr.strip().splitlines()) == 1


# --- The simulated motors are the planned ones (a task's raised motor limit) --


@pytest.fixture(scope="module")
def raised_motor_plan():
    """The line task with motors of 21.63 N m, above the robot file's 15 N m,
    and jets of 40 N, so that the shoulder phi5 binds (with the paper's 10 N
    jets the jets bind first and phi5 needs < 6 N m)."""
    task = TaskConfig(
        path=PathConfig(line=LinePathConfig(start=[2.0, 0.5, -0.6], end=[2.6, -0.5, -0.8])),
        elbow_sign=1, limits=LimitsConfig(jet_force_N=40.0, motor_torque_Nm=21.63),
    )
    plan = PlanBdg(LoadTask(task, 1000))
    assert "phi5" in plan.BindingLimits()
    assert MakeSpaceRobot().motor_max_Nm.max() < 21.63  # the file's are weaker
    return plan


def test_raised_motor_limit_simulates_the_planned_motors(raised_motor_plan):
    """The plant's joint actuators take the plan's effort limits (Drake's
    MultibodyPlant clamps actuation to them): the nominal run holds the base
    as with any plan (before: 6.4e-3 m, 0.019 rad, path error 0.13 m, phi5
    clamped at 15 N m while only the jets were reported)."""
    built = MakeSimulationDiagram(raised_motor_plan, VariantOptions("nominal"))
    plant = built.plant
    limits = [plant.get_joint_actuator(i).effort_limit()
              for i in plant.GetJointActuatorIndices()]
    np.testing.assert_array_equal(limits, [21.63] * 3)
    result = Simulate(raised_motor_plan, "nominal")
    print("raised motors:", result.Summary())
    assert result.max_base_displacement_m <= 1e-6
    assert result.max_base_rotation_rad <= 1e-6
    assert result.max_path_error_m <= 1e-6
    assert result.PeakDemand("motors", "grid").ratio == pytest.approx(1.0, abs=1e-9)
    assert result.PeakDemand("motors", "grid").actuator == "phi5"
    assert result.max_motor_demand_over_capability <= MAX_DEMAND
    assert result.max_jet_demand_over_capability <= MAX_DEMAND


def test_robot_file_motors_saturate_under_a_raised_plan(raised_motor_plan):
    """motor_limits="model" keeps the file's 15 N m: the motor ratio shows the
    saturation (21.63 / 15 at the grid points), phi5 is clamped and the base
    drifts."""
    result = Simulate(raised_motor_plan, "nominal",
                      VariantOptions("nominal", motor_limits="model"))
    file_limit = MakeSpaceRobot().motor_max_Nm
    np.testing.assert_array_equal(result.motor_capability_Nm, file_limit)
    assert result.PeakDemand("motors", "grid").ratio == pytest.approx(
        21.63 / file_limit[1], rel=1e-9)
    assert result.max_motor_demand_over_capability > 1.4
    assert np.abs(result.joint_torque[:, 1]).max() == pytest.approx(file_limit[1])
    assert result.max_base_displacement_m >= 1e-3
    print("file's motors:", result.Summary())


# --- Demand over capability between grid points ------------------------------


def test_demand_is_measured_between_grid_points(plan, nominal):
    """The feedforward is sampled inside every interval: in the interval where
    the plan's exact peak use lies (`Plan.IntervalPeakUse`, the cubic's
    extremes), T* from the inverse dynamics at the path state (an independent
    evaluation, `Plan.Evaluate`, 255 times inside it) agrees with it to the
    cubic's interpolation error, and the simulation's sampled demand never
    exceeds the peak nor the limit (the planners hold it between grid
    points)."""
    inside = plan.IntervalPeakUse()[:, :6]
    k = int(np.argmax(inside.max(axis=1)))
    t = np.linspace(plan.t[k], plan.t[k + 1], 257)
    t[-1] = np.nextafter(plan.t[k + 1], 0.0)  # the end, still on interval k
    T = plan.Evaluate(t)["Tstar"][:, :6]
    lo, hi = plan.LimitsAtGrid()
    exact = np.max(np.where(T > 0, T / hi[k, :6], T / lo[k, :6]))
    assert exact == pytest.approx(inside[k].max(), abs=1e-9)
    peak = nominal.PeakDemand("jets")
    assert peak.ratio <= inside.max() + 1e-12
    assert peak.ratio <= MAX_DEMAND
    assert nominal.PeakDemand("jets", "grid").ratio <= MAX_DEMAND


def test_an_excess_inside_an_interval_is_reported(nominal):
    """Bookkeeping: one feedforward sample inside an interval raised to 1.001
    of jet3's limit is the peak, named and placed; the grid points' ratio is
    unchanged."""
    Tstar = nominal.feedforward_Tstar.copy()
    i = int(np.flatnonzero(~nominal.feedforward_at_grid)[500])
    Tstar[i, 2] = -1.001 * abs(nominal.jet_lower_N[2])
    bumped = dataclasses.replace(nominal, feedforward_Tstar=Tstar)
    peak = bumped.PeakDemand("jets")
    assert peak.actuator == "jet3" and peak.ratio == pytest.approx(1.001)
    assert peak.t_s == nominal.feedforward_t[i]
    assert peak.source == "feedforward inside an interval"
    assert bumped.PeakDemand("jets", "grid") == nominal.PeakDemand("jets", "grid")
    assert bumped.Summary()["max_jet_demand_over_capability"] == pytest.approx(1.001)


def test_logged_rotation_angles_are_drakes():
    """The vectorised rotation angle of the logs (`RotationAngle`) equals
    Drake's AngleAxis angle, from 1e-10 rad to near pi (absolute 1e-15 below
    1e-3 rad)."""
    from spacebot.path.rotations import RotationAngle

    rng = np.random.default_rng(11)
    rotations = [RotationMatrix(RollPitchYaw(*(scale * rng.normal(size=3))))
                 for scale in (1e-10, 1e-6, 1e-3, 0.3, 1.5) for _ in range(20)]
    ours = RotationAngle(np.array([R.matrix() for R in rotations]))
    drake = np.array([R.ToAngleAxis().angle() for R in rotations])
    np.testing.assert_allclose(ours, drake, rtol=1e-12, atol=1e-15)


def test_stop_schedule_stops_at_every_grid_time_and_within_the_log_period():
    from spacebot.simulation.stepping import StopSchedule

    rng = np.random.default_rng(5)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(1e-4, 3e-2, size=200))])
    end = t[-1] + 0.5
    schedule = StopSchedule.Make(t, end, 0.01)
    # The grid times exactly, flagged; the end, not flagged; gaps within 0.01.
    np.testing.assert_array_equal(schedule.times[schedule.at_grid], t[1:])
    assert schedule.times[-1] == end and not schedule.at_grid[-1]
    gaps = np.diff(np.concatenate([[0.0], schedule.times]))
    assert gaps.min() > 0 and gaps.max() <= 0.01 * (1 + 1e-12)
    assert schedule.delta == pytest.approx(1e-6 * np.diff(t).min())


def test_interval_pieces_play_each_intervals_own_cubic(plan):
    """Cut at the grid times, the feedforward's pieces are its values inside
    each interval, and at the interval's end they take the interval's own
    cubic (the left limit), not the next one's: the jump at t_k is the
    right value less piece k-1's end value."""
    from spacebot.simulation.stepping import IntervalPieces

    trajectory = plan.FeedforwardTrajectory(hold_s=0.5)
    pieces = IntervalPieces(trajectory, plan.t)
    assert len(pieces) == len(plan.t)
    rng = np.random.default_rng(3)
    for k in rng.choice(len(plan.t) - 1, size=40, replace=False):
        a, b = plan.t[k], plan.t[k + 1]
        assert (pieces[k].start_time(), pieces[k].end_time()) == pytest.approx((a, b))
        inside = a + (b - a) * rng.uniform(0.01, 0.99)
        np.testing.assert_allclose(pieces[k].value(inside), trajectory.value(inside),
                                   rtol=1e-14, atol=1e-12)
        left = pieces[k].value(b)
        before = trajectory.value(b - 1e-9 * (b - a))
        np.testing.assert_allclose(left, before, rtol=1e-6, atol=1e-9)
    # The hold: the last piece, zeros to the end.
    assert pieces[-1].end_time() == pytest.approx(plan.t[-1] + 0.5)
    assert np.all(pieces[-1].value(plan.t[-1] + 0.25) == 0)
    # At the grid times the jumps are real: the pieces keep them apart.
    jumps = [np.abs(pieces[k + 1].value(t) - pieces[k].value(t)).max()
             for k, t in enumerate(plan.t[1:-1])]
    assert max(jumps) > 1e-3
    assert IntervalPieces(plan.FeedforwardTrajectory(), plan.t)[-1] is None
