"""Tests of spacebot.dynamics.rows: m*(S) S'' + b*(S) S'^2 = T* (the paper's eqs. 5-7).

T* is checked against derivations that share nothing with the code's split of
inverse dynamics into m and b: Drake's inverse dynamics at the full (v, v'),
the mass matrix and bias term with the paper's eq. (6) written out by hand,
Newton-Euler for the whole system (rate of momentum = jet wrench), and a
separate welded-base model for the motor torques.
"""

import dataclasses
import os

import numpy as np
import pytest
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import MultibodyForces

from spacebot.config.files import DEFAULT_SYSTEM_URL, resolve_url
from spacebot.config.system import MotorConfig, load_system_config
from spacebot.core.errors import ConfigError
from spacebot.dynamics.actuation import CalcPathDynamics, MakePathDynamics
from spacebot.kinematics.solve import SolvePathKinematics
from spacebot.path.curves import ArcPath, LinePath, SplinePath
from spacebot.system.model import ConfigureParser, MakeSpaceRobot

DX, DY, DZ = 1.25, 0.4, 0.4  # jet lever arms [m], the assumed layout / Table I
TAU_MAX = 15.0  # motor limit [N m], Table I
NUM_POINTS = 21

PATHS = {
    "line": (LinePath([2.0, 0.5, -0.6], [2.6, -0.5, -0.8]), 1),
    "line_elbow_down": (LinePath([2.0, 0.5, -0.6], [2.6, -0.5, -0.8]), -1),
    "arc": (
        ArcPath(center=[2.4, 0.0, -0.6], start=[2.4, 0.4, -0.6], axis=[0.3, 0.0, 1.0],
                angle_rad=2.5),
        1,
    ),
    "spline": (
        SplinePath([[2.0, 0.5, -0.6], [2.3, 0.1, -0.9], [2.6, -0.3, -0.7],
                    [2.4, -0.6, -0.2], [2.1, -0.2, 0.1]]),
        1,
    ),
    "joint_spline": (
        SplinePath([[0.0, -0.5, 1.2], [0.4, -0.2, 1.6], [1.1, 0.3, 1.0]], space="joint"),
        1,
    ),
}


@pytest.fixture(scope="module")
def robot():
    return MakeSpaceRobot()


@pytest.fixture(scope="module")
def dynamics(robot):
    """PathDynamics of every path on NUM_POINTS grid points."""
    return {
        name: MakePathDynamics(robot, path, NUM_POINTS, elbow_sign)
        for name, (path, elbow_sign) in PATHS.items()
    }


@pytest.fixture(scope="module")
def welded():
    """The same SDFormat arm with the spacecraft welded to the world."""
    plant = MultibodyPlant(time_step=0.0)
    parser = Parser(plant)
    ConfigureParser(parser)
    parser.AddModels(os.fspath(resolve_url("package://spacebot/space_manipulator.sdf")))
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("spacecraft"))
    plant.mutable_gravity_field().set_gravity_vector(np.zeros(3))
    plant.Finalize()
    joints = [plant.GetJointByName(name) for name in ("phi4", "phi5", "phi6")]
    return plant, joints


def random_speeds(n, seed):
    """S' in [0.05, 1] m/s and S'' in [-2, 2] m/s^2 at n grid points."""
    rng = np.random.default_rng(seed)
    return rng.uniform(0.05, 1.0, n), rng.uniform(-2.0, 2.0, n)


def full_state(robot, kin, k, sdot, sddot):
    """q, v = [0_base, q' S'], v' = [0_base, q'' S'^2 + q' S''] at grid point k."""
    q = robot.FullPositions(kin.q[k])
    v = robot.FullVelocities(kin.dq[k] * sdot)
    vdot = robot.FullVelocities(kin.ddq[k] * sdot**2 + kin.dq[k] * sddot)
    return q, v, vdot


def paper_eq6(wrench):
    """Jet forces F1..F6 from the base wrench [M_X, M_Y, M_Z, F_X, F_Y, F_Z]
    about the spacecraft centre of mass, by the paper's eq. (6)."""
    MX, MY, MZ, FX, FY, FZ = wrench
    return np.array([
        FX / 2 - MZ / (2 * DY),
        FX / 2 + MZ / (2 * DY),
        FY / 2 + MX / (2 * DZ),
        FY / 2 - MX / (2 * DZ),
        FZ / 2 + MY / (2 * DX),
        FZ / 2 - MY / (2 * DX),
    ])


def rel_err(actual, expected):
    return np.max(np.abs(actual - expected)) / max(1.0, np.max(np.abs(expected)))


def test_layout(robot, dynamics):
    dyn = dynamics["line"]
    assert dyn.limit_names == ["jet1", "jet2", "jet3", "jet4", "jet5", "jet6",
                               "phi4", "phi5", "phi6"]
    assert dyn.num_jet_rows == 6
    assert dyn.m.shape == dyn.b.shape == (NUM_POINTS, 9)
    np.testing.assert_allclose(dyn.s, np.linspace(0.0, PATHS["line"][0].length, NUM_POINTS))
    # The base of this model has its centre of mass at its origin.
    np.testing.assert_array_equal(robot.p_BBcm_B, np.zeros(3))


@pytest.mark.parametrize("name", sorted(PATHS))
def test_tstar_matches_full_inverse_dynamics(robot, dynamics, name):
    dyn = dynamics[name]
    kin = dyn.kinematics
    plant = robot.plant
    context = plant.CreateDefaultContext()
    forces = MultibodyForces(plant)
    base = slice(robot.base_v_start, robot.base_v_start + 6)
    sdot, sddot = random_speeds(dyn.num_points, seed=7)
    tstar = dyn.Tstar(sdot, sddot)
    expected = np.empty_like(tstar)
    for k in range(dyn.num_points):
        q, v, vdot = full_state(robot, kin, k, sdot[k], sddot[k])
        plant.SetPositions(context, q)
        plant.SetVelocities(context, v)
        tau = plant.CalcInverseDynamics(context, vdot, forces)
        wrench = robot.BaseWrenchAboutCm(tau[base], np.eye(3))
        expected[k, :6] = robot.allocation_pseudo_inverse @ wrench
        expected[k, 6:] = tau[robot.arm_v_indices]
        # Consistency: the jets' forces through the allocation are the base
        # wrench (the allocation of six jets is square and invertible).
        np.testing.assert_allclose(
            robot.allocation @ tstar[k, :6], wrench, rtol=0,
            atol=1e-9 * max(1.0, np.max(np.abs(wrench))),
        )
    # Inverse dynamics is exactly linear in v' and quadratic in v, so the
    # split m S'' + b S'^2 is exact: only round-off (~1e-15 relative) remains.
    assert rel_err(tstar, expected) < 1e-9


@pytest.mark.parametrize("name", sorted(PATHS))
def test_tstar_matches_mass_matrix_and_bias_with_eq6(robot, dynamics, name):
    dyn = dynamics[name]
    kin = dyn.kinematics
    plant = robot.plant
    context = plant.CreateDefaultContext()
    base = slice(robot.base_v_start, robot.base_v_start + 6)
    sdot, sddot = random_speeds(dyn.num_points, seed=11)
    tstar = dyn.Tstar(sdot, sddot)
    expected = np.empty_like(tstar)
    for k in range(dyn.num_points):
        q, v, vdot = full_state(robot, kin, k, sdot[k], sddot[k])
        plant.SetPositions(context, q)
        plant.SetVelocities(context, v)
        # Zero gravity: tau = M(q) v' + C(q, v) v.
        tau = plant.CalcMassMatrix(context) @ vdot + plant.CalcBiasTerm(context)
        # Base at the identity: Drake's base rows are [M about Bo; F] in B = W.
        # Shift the moment to the centre of mass by hand: M_cm = M_o - p x F.
        M_o, F = tau[base][:3], tau[base][3:]
        wrench = np.concatenate([M_o - np.cross(robot.p_BBcm_B, F), F])
        expected[k, :6] = paper_eq6(wrench)
        expected[k, 6:] = tau[robot.arm_v_indices]
    # Two exact evaluations of the same equations of motion: round-off only.
    assert rel_err(tstar, expected) < 1e-9


@pytest.mark.parametrize("name", ("line", "arc", "spline"))
def test_jet_wrench_is_rate_of_system_momentum(robot, dynamics, name):
    """Newton-Euler for the whole system: with the base still, the jets are the
    only external forces, so allocation @ F = d/dt of the system's spatial
    momentum about the (fixed) spacecraft centre of mass.

    With h(S) the momentum at v = [0, q'(S)], the momentum is h(S) S' and its
    rate is h'(S) S'^2 + h(S) S''; h' is a central difference of h from
    separate kinematics calls at S +- delta.
    """
    dyn = dynamics[name]
    path, elbow_sign = PATHS[name]
    plant = robot.plant
    context = plant.CreateDefaultContext()
    delta = 2.5e-5
    s = dyn.s[1:-1]  # interior grid points, so S +- delta is on the path

    def momentum(kin):
        out = np.empty((len(kin.s), 6))
        for k in range(len(kin.s)):
            plant.SetPositions(context, robot.FullPositions(kin.q[k]))
            plant.SetVelocities(context, robot.FullVelocities(kin.dq[k]))
            h = plant.CalcSpatialMomentumInWorldAboutPoint(context, robot.p_BBcm_B)
            out[k] = np.concatenate([h.rotational(), h.translational()])
        return out

    h0 = momentum(SolvePathKinematics(robot, path, s, elbow_sign))
    hp = momentum(SolvePathKinematics(robot, path, s + delta, elbow_sign))
    hm = momentum(SolvePathKinematics(robot, path, s - delta, elbow_sign))
    dh = (hp - hm) / (2 * delta)
    sdot, sddot = random_speeds(dyn.num_points, seed=3)
    tstar = dyn.Tstar(sdot, sddot)[1:-1]
    sdot, sddot = sdot[1:-1], sddot[1:-1]
    rate = dh * (sdot**2)[:, None] + h0 * sddot[:, None]
    jet_wrench = (robot.allocation @ tstar[:, :6].T).T
    # Central difference: truncation delta^2/6 |h'''| ~ 1e-10 |h'''| (<= 1e-8
    # relative here, scaling as delta^2), round-off ~1e-15 / delta ~ 4e-11.
    assert rel_err(jet_wrench, rate) < 1e-7


@pytest.mark.parametrize("name", sorted(PATHS))
def test_motor_rows_equal_welded_base_inverse_dynamics(robot, dynamics, welded, name):
    """Jets strong enough to hold the base: the motors see a welded-base arm."""
    dyn = dynamics[name]
    kin = dyn.kinematics
    plant, joints = welded
    context = plant.CreateDefaultContext()
    forces = MultibodyForces(plant)
    sdot, sddot = random_speeds(dyn.num_points, seed=5)
    tstar = dyn.Tstar(sdot, sddot)
    expected = np.empty((dyn.num_points, 3))
    for k in range(dyn.num_points):
        q = np.zeros(plant.num_positions())
        v = np.zeros(plant.num_velocities())
        vdot = np.zeros(plant.num_velocities())
        for j, joint in enumerate(joints):
            q[joint.position_start()] = kin.q[k, j]
            v[joint.velocity_start()] = kin.dq[k, j] * sdot[k]
            vdot[joint.velocity_start()] = (
                kin.ddq[k, j] * sdot[k] ** 2 + kin.dq[k, j] * sddot[k]
            )
        plant.SetPositions(context, q)
        plant.SetVelocities(context, v)
        tau = plant.CalcInverseDynamics(context, vdot, forces)
        expected[k] = [tau[joint.velocity_start()] for joint in joints]
    # The same rigid-body equations restricted to the arm: round-off only.
    assert rel_err(tstar[:, 6:], expected) < 1e-9


def acceleration_range(m, b, lower, upper, sdot):
    """The paper's eq. (10): S'' range (N,) allowed by the rows given, at S'."""
    with np.errstate(divide="ignore", invalid="ignore"):
        a = (lower - b * sdot**2) / m
        c = (upper - b * sdot**2) / m
    lo, hi = np.minimum(a, c), np.maximum(a, c)
    active = np.abs(m) > 1e-12
    lo, hi = np.where(active, lo, -np.inf), np.where(active, hi, np.inf)
    return np.max(lo, axis=1), np.min(hi, axis=1)


def test_huge_jets_leave_only_the_motors(dynamics):
    dyn = dynamics["line"].WithLimits(jet_force_N=1e12)
    sdot = np.full(dyn.num_points, 0.3)
    lower, upper = dyn.Limits(sdot)
    s_all = acceleration_range(dyn.m, dyn.b, lower, upper, sdot[:, None])
    motors = slice(6, 9)
    s_motors = acceleration_range(dyn.m[:, motors], dyn.b[:, motors], lower[:, motors],
                                  upper[:, motors], sdot[:, None])
    # Jet rows allow |S''| ~ 1e12 / |m*|, so the range is the motors' exactly.
    np.testing.assert_array_equal(s_all[0], s_motors[0])
    np.testing.assert_array_equal(s_all[1], s_motors[1])
    # With the paper's 10 N jets some jet binds somewhere (the paper's finding).
    base = dynamics["line"]
    lower, upper = base.Limits(sdot)
    s_paper = acceleration_range(base.m, base.b, lower, upper, sdot[:, None])
    assert np.any(s_paper[1] < s_motors[1])


def test_torque_speed_line(robot, dynamics):
    config = load_system_config(DEFAULT_SYSTEM_URL)
    config = dataclasses.replace(
        config, motors=[MotorConfig(joint="phi5", free_speed_rad_s=2.0)]
    )
    slow = MakeSpaceRobot(config)
    path, elbow_sign = PATHS["line"]
    dyn = MakePathDynamics(slow, path, NUM_POINTS, elbow_sign)
    reference = dynamics["line"]
    assert dyn.velocity_dependent
    assert not reference.velocity_dependent
    # Same model, same dynamics.
    np.testing.assert_array_equal(dyn.m, reference.m)
    np.testing.assert_array_equal(dyn.b, reference.b)
    # tau_max (1 - |q'_5 S'| / free_speed): slope -tau_max |q'_5| / 2 on the upper
    # limit, +tau_max |q'_5| / 2 on the lower; every other limit flat.
    slope = TAU_MAX * np.abs(dyn.kinematics.dq[:, 1]) / 2.0
    np.testing.assert_allclose(dyn.upper_slope[:, 7], -slope, rtol=1e-15)
    np.testing.assert_allclose(dyn.lower_slope[:, 7], slope, rtol=1e-15)
    others = np.delete(np.arange(9), 7)
    np.testing.assert_array_equal(dyn.upper_slope[:, others], 0.0)
    np.testing.assert_array_equal(dyn.lower_slope[:, others], 0.0)
    sdot = np.linspace(0.0, 0.5, NUM_POINTS)
    lower, upper = dyn.Limits(sdot)
    omega = np.abs(dyn.kinematics.dq[:, 1] * sdot)
    np.testing.assert_allclose(upper[:, 7], TAU_MAX * (1 - omega / 2.0), rtol=1e-14)
    np.testing.assert_allclose(lower[:, 7], -TAU_MAX * (1 - omega / 2.0), rtol=1e-14)
    # A smaller stall torque keeps the line's shape: the slope scales with it.
    half = dyn.WithLimits(motor_torque_Nm=TAU_MAX / 2)
    np.testing.assert_allclose(half.upper_slope, dyn.upper_slope / 2, rtol=1e-15)
    np.testing.assert_allclose(half.Limits(sdot)[1][:, 7], upper[:, 7] / 2, rtol=1e-14)


def test_with_limits_replaces_jet_limits(robot, dynamics):
    dyn = dynamics["line"]
    np.testing.assert_array_equal(dyn.upper[:, :6], 10.0)
    np.testing.assert_array_equal(dyn.lower[:, :6], -10.0)
    five = dyn.WithLimits(jet_force_N=5)
    np.testing.assert_array_equal(five.upper[:, :6], 5.0)
    np.testing.assert_array_equal(five.lower[:, :6], -5.0)
    np.testing.assert_array_equal(five.upper[:, 6:], TAU_MAX)
    np.testing.assert_array_equal(five.lower[:, 6:], -TAU_MAX)
    np.testing.assert_array_equal(five.m, dyn.m)
    np.testing.assert_array_equal(five.b, dyn.b)
    np.testing.assert_array_equal(dyn.upper[:, :6], 10.0)  # the original is unchanged
    # The same as asking CalcPathDynamics for 5 N jets.
    direct = CalcPathDynamics(robot, dyn.kinematics, jet_force_N=5.0)
    np.testing.assert_array_equal(direct.upper, five.upper)
    np.testing.assert_array_equal(direct.lower, five.lower)
    with pytest.raises(ConfigError, match="jet_force_N"):
        dyn.WithLimits(jet_force_N=-1.0)
    with pytest.raises(ConfigError, match="motor_torque_Nm"):
        CalcPathDynamics(robot, dyn.kinematics, motor_torque_Nm=0.0)


def test_bad_grid(robot):
    with pytest.raises(ConfigError, match="grid points"):
        MakePathDynamics(robot, PATHS["line"][0], num_points=1)


@pytest.mark.parametrize("name", ["line", "arc", "spline"])
def test_the_ik_passes_plant_terms_are_the_inverse_dynamics(robot, name):
    """The Cartesian IK leaves M(q) and ID(q, q', 0) for CalcPathDynamics,
    which then forms b* = M q'' + ID(q, q', 0): the same required forces as
    Drake's inverse dynamics at vdot = q'' (the loop without them) to
    rounding.  Another plant (a robot built again) does not take them: its
    dynamics come from its own inverse dynamics."""
    path, elbow_sign = PATHS[name]
    s = np.linspace(0.0, path.length, 200)
    kin = SolvePathKinematics(robot, path, s, elbow_sign)
    assert kin.PlantTerms(robot.plant) is not None
    bare = dataclasses.replace(kin, mass_matrix=None, velocity_forces=None, plant=None)
    fast, loop = CalcPathDynamics(robot, kin), CalcPathDynamics(robot, bare)
    for a, b in ((fast.forces_m, loop.forces_m), (fast.forces_b, loop.forces_b)):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * np.abs(b).max())
    another = MakeSpaceRobot()
    assert kin.PlantTerms(another.plant) is None
    other = CalcPathDynamics(another, kin)
    np.testing.assert_allclose(other.forces_b, loop.forces_b, rtol=0,
                               atol=1e-12 * np.abs(loop.forces_b).max())
