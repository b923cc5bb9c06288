"""Tests of spacebot.system.model and the system schema against independent derivations.

Reference values come from the paper (Dubowsky, Vance & Torres, Table I and
eq. (6)) and from spacebot's stated assumptions where it is silent (the
model files' comments), typed in here, never read from the model files.
"""

import re
from pathlib import Path

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import Propeller
from pydrake.multibody.tree import MultibodyForces
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Sine

from spacebot.config.files import MODELS_DIR
from spacebot.config.system import load_system_config
from spacebot.core.errors import ConfigError
from spacebot.system.model import (
    AddSpaceRobotToBuilder,
    DrakePositions,
    MakeSpaceRobot,
    PaperAllocationInverse,
    PaperCoordinates,
    paper_angles_from_rotation,
)

PAPER_SYSTEM = MODELS_DIR / "paper_system.yaml"
PAPER_SDF = MODELS_DIR / "space_manipulator.sdf"

# Assumed (the paper is silent): the arm's mount point in B [m].
P_BM = np.array([1.5, 0.0, 0.0])
# An offset of the spacecraft's centre of mass from its body frame origin, used to
# check that everything about "the base centre of mass" really uses it [m].
P_BBCM_OFFSET = np.array([0.1, 0.05, -0.02])


def Rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def Ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def Rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def random_base_pose(rng):
    rpy = RollPitchYaw(rng.uniform(-np.pi, np.pi, 3))
    return RigidTransform(rpy.ToRotationMatrix(), rng.uniform(-2.0, 2.0, 3))


@pytest.fixture(scope="module")
def offset_system_file(tmp_path_factory):
    """The paper's system with the spacecraft's CoM moved off its frame origin."""
    folder = tmp_path_factory.mktemp("offset_com")
    sdf = PAPER_SDF.read_text()
    old = "<pose>0 0 0 0 0 0</pose>\n        <mass>80.0</mass>"
    assert old in sdf
    offset = " ".join(repr(float(x)) for x in P_BBCM_OFFSET)
    sdf = sdf.replace(old, f"<pose>{offset} 0 0 0</pose>\n        <mass>80.0</mass>")
    (folder / "offset.sdf").write_text(sdf)
    system = PAPER_SYSTEM.read_text().replace(
        "package://spacebot/space_manipulator.sdf", "offset.sdf"
    )
    (folder / "offset_system.yaml").write_text(system)
    return folder / "offset_system.yaml"


@pytest.fixture(scope="module")
def offset_robot(offset_system_file):
    return MakeSpaceRobot(offset_system_file)


# --- 1. Table I and the arm's geometry ----------------------------------------


@pytest.mark.parametrize(
    "body_name, mass, com, inertia",
    [
        # Table I: spacecraft, centre of mass at the origin of B.
        ("spacecraft", 80.0, [0.0, 0.0, 0.0], [20.0, 70.0, 70.0]),
        # Assumed: a massless turret between phi4 and phi5.
        ("turret", 0.0, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]),
        # Table I: links 1 m long, centre of mass at mid-length along link X.
        ("link1", 4.0, [0.5, 0.0, 0.0], [0.01, 0.34, 0.34]),
        ("link2", 4.0, [0.5, 0.0, 0.0], [0.01, 0.34, 0.34]),
    ],
)
def test_mass_properties_match_table_I(robot, body_name, mass, com, inertia):
    body = robot.plant.GetBodyByName(body_name)
    M_BBo_B = body.default_spatial_inertia()
    # The file's decimals are parsed and shifted (Bo -> Bcm) with a few flops on
    # numbers <= 80: agreement to 1e-12 absolute is well above round-off (~1e-14).
    assert M_BBo_B.get_mass() == pytest.approx(mass, abs=1e-12)
    np.testing.assert_allclose(M_BBo_B.get_com(), com, rtol=0, atol=1e-12)
    I_BBcm_B = (
        M_BBo_B.CalcRotationalInertia()
        .ShiftToCenterOfMass(M_BBo_B.get_mass(), M_BBo_B.get_com())
        .CopyToFullMatrix3()
    )
    np.testing.assert_allclose(I_BBcm_B, np.diag(inertia), rtol=0, atol=1e-12)


def test_total_mass_and_centre_of_mass_at_zero(robot):
    plant = robot.plant
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, robot.FullPositions(np.zeros(3)))
    # 80 + 4 + 4 kg; arm straight along +X: link CoMs at x = 1.5+0.5 and 1.5+1.5.
    total = 88.0
    p_expected = np.array([(4.0 * 2.0 + 4.0 * 3.0) / total, 0.0, 0.0])
    # Sums of a few exact decimals: 1e-12.
    assert plant.CalcTotalMass(context) == pytest.approx(total, abs=1e-12)
    np.testing.assert_allclose(
        plant.CalcCenterOfMassPositionInWorld(context), p_expected, rtol=0, atol=1e-12
    )


def test_end_effector_straight_arm(robot):
    plant = robot.plant
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, robot.FullPositions(np.zeros(3)))
    p_BE = robot.end_effector_frame.CalcPoseInWorld(context).translation()
    # 1.5 m mount + 1 m + 1 m; exact decimals composed: 1e-12.
    np.testing.assert_allclose(p_BE, [3.5, 0.0, 0.0], rtol=0, atol=1e-12)


def test_forward_kinematics_closed_form(robot):
    plant = robot.plant
    context = plant.CreateDefaultContext()
    rng = np.random.default_rng(1)
    link1 = plant.GetBodyByName("link1")
    link2 = plant.GetBodyByName("link2")
    for _ in range(20):
        phi4, phi5, phi6 = rng.uniform(-np.pi, np.pi, 3)
        plant.SetPositions(context, robot.FullPositions(np.array([phi4, phi5, phi6])))
        # The closed form: roll about X_B, then a planar two-link arm in the
        # turret's X-Z plane (rotations about +Y tilt X towards -Z).
        r = Rx(phi4)
        p_BE = P_BM + r @ [
            np.cos(phi5) + np.cos(phi5 + phi6),
            0.0,
            -np.sin(phi5) - np.sin(phi5 + phi6),
        ]
        # The links' centres of mass at mid-length along each link.
        p_BL1cm = P_BM + r @ [0.5 * np.cos(phi5), 0.0, -0.5 * np.sin(phi5)]
        p_BL2cm = P_BM + r @ [
            np.cos(phi5) + 0.5 * np.cos(phi5 + phi6),
            0.0,
            -np.sin(phi5) - 0.5 * np.sin(phi5 + phi6),
        ]
        # Compositions of three rotations of O(1) lengths: round-off ~1e-15, 1e-12.
        np.testing.assert_allclose(
            robot.end_effector_frame.CalcPoseInWorld(context).translation(),
            p_BE, rtol=0, atol=1e-12,
        )
        for body, p_expected in ((link1, p_BL1cm), (link2, p_BL2cm)):
            p_WBcm = plant.EvalBodyPoseInWorld(context, body).multiply(
                body.default_com()
            )
            np.testing.assert_allclose(p_WBcm, p_expected, rtol=0, atol=1e-12)


def test_limits_from_model_files(robot):
    # Table I: motors 15 N m, jets 10 N (bidirectional).
    np.testing.assert_array_equal(robot.motor_max_Nm, [15.0, 15.0, 15.0])
    np.testing.assert_array_equal(robot.jets.upper, np.full(6, 10.0))
    np.testing.assert_array_equal(robot.jets.lower, np.full(6, -10.0))
    assert robot.motor_names == ["phi4", "phi5", "phi6"]
    assert robot.plant.num_positions() == 10 and robot.plant.num_velocities() == 9
    # In orbit: zero gravity (CalcInverseDynamics would not show it otherwise).
    np.testing.assert_array_equal(robot.plant.gravity_field().gravity_vector(), 0.0)
    assert robot.base_body.is_floating_base_body()


# --- 2. The paper's eq. (6) ---------------------------------------------------------


def test_allocation_inverse_is_paper_eq6(robot):
    dx, dy, dz = 1.25, 0.4, 0.4  # Table I
    h = 0.5
    # Eq. (6), columns T = (F_X, F_Y, F_Z, M_Y, M_Z, M_X, tau4, tau5, tau6).
    I_star = np.array([
        [h, 0, 0, 0, -1 / (2 * dy), 0, 0, 0, 0],
        [h, 0, 0, 0, 1 / (2 * dy), 0, 0, 0, 0],
        [0, h, 0, 0, 0, 1 / (2 * dz), 0, 0, 0],
        [0, h, 0, 0, 0, -1 / (2 * dz), 0, 0, 0],
        [0, 0, h, 1 / (2 * dx), 0, 0, 0, 0, 0],
        [0, 0, h, -1 / (2 * dx), 0, 0, 0, 0, 0],
        [0, 0, 0, 0, 0, 0, 1, 0, 0],
        [0, 0, 0, 0, 0, 0, 0, 1, 0],
        [0, 0, 0, 0, 0, 0, 0, 0, 1],
    ])
    computed = PaperAllocationInverse(robot)
    assert computed.shape == (9, 9)
    # A 6x6 inverse of entries <= 1.25: round-off ~1e-15 per entry, so 1e-12.
    for i in range(9):
        for j in range(9):
            assert computed[i, j] == pytest.approx(I_star[i, j], abs=1e-12), (i, j)


# --- 3. Base-stationary inverse dynamics (eq. 3) -----------------------------------


def test_base_stationary_inverse_dynamics(robot):
    plant = robot.plant
    context = plant.CreateDefaultContext()
    rng = np.random.default_rng(3)
    for _ in range(10):
        q = robot.FullPositions(rng.uniform(-np.pi, np.pi, 3), random_base_pose(rng))
        plant.SetPositions(context, q)
        plant.SetVelocities(context, robot.FullVelocities(rng.uniform(-2, 2, 3)))
        vdot = robot.FullVelocities(rng.uniform(-5, 5, 3))
        tau = plant.CalcInverseDynamics(context, vdot, MultibodyForces(plant))
        expected = plant.CalcMassMatrix(context) @ vdot + plant.CalcBiasTerm(context)
        # Two O(n) / O(n^2) algorithms on entries <= ~1e3: differences ~1e-13;
        # 1e-9 absolute leaves a wide margin yet catches any modelling error.
        np.testing.assert_allclose(tau, expected, rtol=0, atol=1e-9)


def test_base_wrench_is_rate_of_system_momentum(robot):
    """Newton-Euler for the whole system: with the base held still, the base's
    generalized force (a wrench at Bo, in W) equals dL/dt of the system."""
    plant = robot.plant
    context = plant.CreateDefaultContext()
    rng = np.random.default_rng(4)
    for _ in range(5):
        X_WB = random_base_pose(rng)
        q0 = rng.uniform(-np.pi, np.pi, 3)
        v0, a = rng.uniform(-2, 2, 3), rng.uniform(-5, 5, 3)

        def L(t):
            q_arm = q0 + v0 * t + a * t**2 / 2
            plant.SetPositions(context, robot.FullPositions(q_arm, X_WB))
            plant.SetVelocities(context, robot.FullVelocities(v0 + a * t))
            m = plant.CalcSpatialMomentumInWorldAboutPoint(context, X_WB.translation())
            return np.concatenate([m.rotational(), m.translational()])

        def D(h):
            return (L(h) - L(-h)) / (2 * h)

        h = 1e-3
        # Richardson extrapolation of central differences: truncation O(h^4) ~1e-12,
        # round-off ~eps*|L|/h ~1e-12; so 1e-8 absolute on rates of O(10).
        rate = (4 * D(h / 2) - D(h)) / 3
        plant.SetPositions(context, robot.FullPositions(q0, X_WB))
        plant.SetVelocities(context, robot.FullVelocities(v0))
        tau = plant.CalcInverseDynamics(
            context, robot.FullVelocities(a), MultibodyForces(plant)
        )
        s = robot.base_v_start
        np.testing.assert_allclose(tau[s : s + 6], rate, rtol=0, atol=1e-8)


# --- 4. Free floating: momentum and centre of mass are conserved ---------------


def _arm_momentum_about(plant, context, bodies, p_WP):
    """Sum over bodies of |own linear momentum| and |own angular momentum about P|."""
    linear = angular = 0.0
    for body in bodies:
        X_WB = plant.EvalBodyPoseInWorld(context, body)
        M_BBo_W = body.CalcSpatialInertiaInBodyFrame(context).ReExpress(X_WB.rotation())
        L_WBBo_W = M_BBo_W * plant.EvalBodySpatialVelocityInWorld(context, body)
        L_WBP_W = L_WBBo_W.Shift(p_WP - X_WB.translation())
        linear += np.linalg.norm(L_WBP_W.translational())
        angular += np.linalg.norm(L_WBP_W.rotational())
    return linear, angular


def test_free_floating_conserves_momentum_and_centre_of_mass():
    builder = DiagramBuilder()
    robot = AddSpaceRobotToBuilder(builder)
    plant = robot.plant
    # Jets off (no Propeller); the motors play sinusoids, never all zero.
    torques = builder.AddSystem(
        Sine(
            amplitudes=np.array([1.0, 6.0, 3.0]),  # N m
            frequencies=np.array([1.3, 2.1, 2.9]),  # rad/s
            phases=np.array([0.4, 1.0, 2.0]),  # rad
        )
    )
    builder.Connect(torques.get_output_port(0), plant.get_actuation_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    # Default RK3 with error control; 1e-10 keeps the drift far below 1e-8 (below).
    simulator.get_mutable_integrator().set_target_accuracy(1e-10)
    plant_context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    plant.SetPositions(plant_context, robot.FullPositions(np.array([0.3, -0.5, 1.0])))
    simulator.Initialize()

    links = [plant.GetBodyByName(name) for name in ("link1", "link2")]
    p_WScm0 = plant.CalcCenterOfMassPositionInWorld(plant_context)
    p_WLcm0 = [plant.EvalBodyPoseInWorld(plant_context, b).multiply(b.default_com())
               for b in links]
    P_err = H_err = com_err = 0.0
    P_scale = H_scale = link_travel = base_travel = 0.0
    for t in np.linspace(0.0, 5.0, 101)[1:]:
        simulator.AdvanceTo(t)
        p_WScm = plant.CalcCenterOfMassPositionInWorld(plant_context)
        L = plant.CalcSpatialMomentumInWorldAboutPoint(plant_context, p_WScm)
        P_err = max(P_err, np.linalg.norm(L.translational()))
        H_err = max(H_err, np.linalg.norm(L.rotational()))
        com_err = max(com_err, np.linalg.norm(p_WScm - p_WScm0))
        linear, angular = _arm_momentum_about(plant, plant_context, links, p_WScm)
        P_scale, H_scale = max(P_scale, linear), max(H_scale, angular)
        for body, p0 in zip(links, p_WLcm0):
            p = plant.EvalBodyPoseInWorld(plant_context, body).multiply(body.default_com())
            link_travel = max(link_travel, np.linalg.norm(p - p0))
        X_WB = plant.EvalBodyPoseInWorld(plant_context, robot.base_body)
        base_travel = max(base_travel, np.linalg.norm(X_WB.translation()))

    print(f"momentum scale: linear {P_scale:.3g} kg m/s, angular {H_scale:.3g} kg m^2/s;"
          f" drift: linear {P_err:.3g}, angular {H_err:.3g};"
          f" CoM drift {com_err:.3g} m; link travel {link_travel:.3g} m,"
          f" base travel {base_travel:.3g} m")
    # The motion must be large enough to make the test meaningful.
    assert P_scale > 1.0 and H_scale > 1.0 and link_travel > 0.5 and base_travel > 0.01
    # Internal motor torques cancel exactly, so the exact P and H stay zero: what is
    # left is integration error, relative ~accuracy (1e-10) of what the links carry
    # (measured: ~2e-10 and ~3e-10 absolute against scales of ~10, i.e. ~2e-11).
    assert P_err <= 1e-8 * P_scale
    assert H_err <= 1e-8 * H_scale
    # The CoM is a mass-weighted mean of positions whose integration error is of
    # relative size ~accuracy against how far they travel; the links travel ~2.6 m,
    # so 1e-8 of that (~3e-8 m) is the bound (measured: ~5e-12 m).
    assert com_err <= 1e-8 * link_travel


# --- 5. Jets as Drake Propellers match the allocation ---------------------------


@pytest.mark.parametrize("which", ["paper", "offset_com"])
@pytest.mark.parametrize("base_pose", ["identity", "random"])
def test_propeller_wrench_matches_allocation(which, base_pose, offset_system_file):
    builder = DiagramBuilder()
    system = PAPER_SYSTEM if which == "paper" else offset_system_file
    robot = AddSpaceRobotToBuilder(builder, system)
    plant = robot.plant
    propeller = builder.AddSystem(Propeller(robot.PropellerInfos()))
    builder.Connect(
        plant.get_body_poses_output_port(), propeller.get_body_poses_input_port()
    )
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    propeller_context = propeller.GetMyMutableContextFromRoot(context)
    rng = np.random.default_rng(5)
    X_WB = RigidTransform() if base_pose == "identity" else random_base_pose(rng)
    plant.SetPositions(plant_context, robot.FullPositions(rng.uniform(-1, 1, 3), X_WB))
    R_BW = X_WB.rotation().inverse().matrix()
    p_BoBcm_B = robot.base_body.default_com()
    if which == "offset_com":
        np.testing.assert_allclose(p_BoBcm_B, P_BBCM_OFFSET, atol=1e-15)

    def base_wrench_about_cm_in_B(command):
        propeller.get_command_input_port().FixValue(propeller_context, command)
        total = np.zeros(6)
        forces = propeller.get_spatial_forces_output_port().Eval(propeller_context)
        for f in forces:
            assert f.body_index == robot.base_body.index()
            M_B = R_BW @ f.F_Bq_W.rotational()
            F_B = R_BW @ f.F_Bq_W.translational()
            p_BcmBq_B = f.p_BoBq_B - p_BoBcm_B
            total += np.concatenate([M_B + np.cross(p_BcmBq_B, F_B), F_B])
        return total

    nj = robot.num_jets
    for j in range(nj):
        for magnitude in (1.0, 3.7, -2.5):
            command = np.zeros(nj)
            command[j] = magnitude
            # Lever arms <= 1.3 m, forces <= 3.7 N, a rotation there and back:
            # round-off ~1e-15, so 1e-12 absolute.
            np.testing.assert_allclose(
                base_wrench_about_cm_in_B(command), robot.allocation[:, j] * magnitude,
                rtol=0, atol=1e-12,
            )
    command = rng.uniform(-10, 10, nj)
    np.testing.assert_allclose(
        base_wrench_about_cm_in_B(command), robot.allocation @ command, rtol=0, atol=1e-11
    )

    # The same jet forces applied to the plant give base generalized forces that
    # robot.BaseWrenchAboutCm (used on inverse-dynamics output) maps back to
    # allocation @ command; the arm feels nothing.
    forces = MultibodyForces(plant)
    world = plant.world_frame()
    R_WB = X_WB.rotation().matrix()
    for f in propeller.get_spatial_forces_output_port().Eval(propeller_context):
        plant.get_body(f.body_index).AddInForce(
            plant_context, R_WB @ f.p_BoBq_B, f.F_Bq_W, world, forces
        )
    tau = plant.CalcGeneralizedForces(plant_context, forces)
    s = robot.base_v_start
    # Forces <= 10 N on lever arms <= 1.3 m: round-off ~1e-14, so 1e-11.
    np.testing.assert_allclose(
        robot.BaseWrenchAboutCm(tau[s : s + 6], R_WB), robot.allocation @ command,
        rtol=0, atol=1e-11,
    )
    np.testing.assert_allclose(tau[robot.arm_v_indices], 0.0, rtol=0, atol=1e-11)
    np.testing.assert_allclose(
        robot.JetForcesFromBaseWrench(robot.allocation @ command), command,
        rtol=0, atol=1e-11,
    )


def test_allocation_jet1_by_hand(robot):
    # Jet 1: unit force along +X_B through (0, dy, 0): moment r x F = (0, 0, -dy).
    np.testing.assert_allclose(robot.allocation[:, 0], [0, 0, -0.4, 1, 0, 0], atol=1e-15)


def test_allocation_about_offset_centre_of_mass(offset_robot):
    # Moments are about the base CoM: lever arm p_BJ - p_BBcm (the assumed jet layout).
    p_BJ = np.array([[0, 0.4, 0], [0, -0.4, 0], [0, 0, -0.4],
                     [0, 0, 0.4], [-1.25, 0, 0], [1.25, 0, 0]])
    u = np.repeat(np.eye(3), 2, axis=0)
    expected = np.vstack([np.cross(p_BJ - P_BBCM_OFFSET, u).T, u.T])
    np.testing.assert_allclose(offset_robot.allocation, expected, rtol=0, atol=1e-15)


# --- 6. Bad input: clear ConfigErrors naming file and key --------------------------


def _write_system(tmp_path, text, name="system.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _paper_text():
    return PAPER_SYSTEM.read_text()


def _assert_config_error(func, path, *fragments):
    with pytest.raises(ConfigError) as info:
        func(path)
    message = str(info.value)
    assert str(path) in message, message
    for fragment in fragments:
        assert fragment in message, message
    return message


def test_unknown_key(tmp_path):
    path = _write_system(tmp_path, _paper_text() + "colour: red\n")
    _assert_config_error(load_system_config, path, "colour")


def test_unknown_key_in_a_jet(tmp_path):
    text = _paper_text().replace("name: jet3,", "name: jet3, thrust_N: 3,")
    path = _write_system(tmp_path, text)
    _assert_config_error(load_system_config, path, "thrust_N")


def test_missing_jets(tmp_path):
    text = re.sub(r"jets:\n(  - .*\n)+", "", _paper_text())
    assert "jet1" not in text
    path = _write_system(tmp_path, text)
    _assert_config_error(load_system_config, path, "'jets'", "missing")


def test_jet_without_max_force(tmp_path):
    text = _paper_text().replace(", max_force_N: 10.0}", "}", 1)
    path = _write_system(tmp_path, text)
    _assert_config_error(load_system_config, path, "jets[0].max_force_N", "missing")


@pytest.mark.parametrize("value", ["0.0", "-1.0"])
def test_non_positive_max_force(tmp_path, value):
    text = _paper_text().replace("max_force_N: 10.0", f"max_force_N: {value}", 1)
    path = _write_system(tmp_path, text)
    _assert_config_error(load_system_config, path, "jets[0].max_force_N", value)


def test_zero_length_jet_direction(tmp_path):
    text = _paper_text().replace(
        "direction_B: [0.0, 1.0, 0.0]", "direction_B: [0.0, 0.0, 0.0]", 1
    )
    path = _write_system(tmp_path, text)
    _assert_config_error(load_system_config, path, "jets[2].direction_B", "zero length")


def test_jets_that_cannot_hold_the_base(tmp_path):
    # All six jets along +X_B at different points: forces span 1 direction and
    # moments p x X_B span 2, so the allocation has rank 3.
    text = re.sub(r"direction_B: \[[^]]*\]", "direction_B: [1.0, 0.0, 0.0]", _paper_text())
    path = _write_system(tmp_path, text)
    load_system_config(path)  # The file itself is well formed.
    _assert_config_error(MakeSpaceRobot, path, "jets", "span only", " 3 ",
                         "cannot hold the base")


def test_malformed_yaml(tmp_path):
    text = _paper_text().replace("[phi4, phi5, phi6]", "[phi4, phi5")
    path = _write_system(tmp_path, text)
    _assert_config_error(load_system_config, path, "malformed YAML")


def _system_with_sdf(tmp_path, sdf_text):
    sdf = tmp_path / "robot.sdf"
    sdf.write_text(sdf_text)
    text = _paper_text().replace("package://spacebot/space_manipulator.sdf", str(sdf))
    return _write_system(tmp_path, text), sdf


def _replace_phi5_limit(new_limit):
    sdf = PAPER_SDF.read_text()
    joint = re.search(r'<joint name="phi5".*?</joint>', sdf, re.S).group(0)
    old = "<limit><effort>15.0</effort></limit>"
    assert old in joint
    return sdf.replace(joint, joint.replace(old, new_limit))


def test_sdf_zero_effort_limit(tmp_path):
    # Drake makes no actuator for an effort limit of 0.
    sdf_text = _replace_phi5_limit("<limit><effort>0</effort></limit>")
    path, sdf = _system_with_sdf(tmp_path, sdf_text)
    with pytest.raises(ConfigError) as info:
        MakeSpaceRobot(path)
    message = str(info.value)
    assert str(sdf) in message and "'phi5'" in message and "actuator" in message, message


def test_sdf_missing_effort_limit(tmp_path):
    # No <effort>: SDFormat's default (-1) means unlimited, which is not a limit.
    path, sdf = _system_with_sdf(tmp_path, _replace_phi5_limit("<limit></limit>"))
    with pytest.raises(ConfigError) as info:
        MakeSpaceRobot(path)
    message = str(info.value)
    assert str(sdf) in message and "'phi5'" in message and "effort" in message, message


def test_missing_model_file(tmp_path):
    text = _paper_text().replace(
        "package://spacebot/space_manipulator.sdf", str(tmp_path / "nowhere.sdf")
    )
    path = _write_system(tmp_path, text)
    _assert_config_error(MakeSpaceRobot, path, "nowhere.sdf", "no such file")


def test_unknown_arm_joint(tmp_path):
    text = _paper_text().replace("[phi4, phi5, phi6]", "[phi4, phi5, elbow]")
    path = _write_system(tmp_path, text)
    _assert_config_error(MakeSpaceRobot, path, "'elbow'")


# --- 7. The paper's coordinates ---------------------------------------------------


@pytest.mark.parametrize("which", ["paper", "offset_com"])
def test_paper_coordinates_round_trip(robot, offset_robot, which):
    robot = robot if which == "paper" else offset_robot
    plant = robot.plant
    context = plant.CreateDefaultContext()
    rng = np.random.default_rng(7)
    for _ in range(20):
        x = np.concatenate([
            rng.uniform(-2, 2, 3),  # X, Y, Z of the base CoM [m]
            rng.uniform(-0.5, 0.5, 3),  # phi1..phi3, small (away from phi2 = pi/2)
            rng.uniform(-1, 1, 3),  # phi4..phi6
        ])
        q = DrakePositions(robot, x)
        # Quaternion round trips and atan2/asin of O(1) entries: round-off ~1e-15.
        np.testing.assert_allclose(PaperCoordinates(robot, q), x, rtol=0, atol=1e-12)
        # Independently: the plant's base pose is R = Ry(phi1) Rz(phi2) Rx(phi3) and
        # (X, Y, Z) is where the base's centre of mass is.
        plant.SetPositions(context, q)
        X_WB = plant.EvalBodyPoseInWorld(context, robot.base_body)
        np.testing.assert_allclose(
            X_WB.rotation().matrix(), Ry(x[3]) @ Rz(x[4]) @ Rx(x[5]), rtol=0, atol=1e-12
        )
        p_WBcm = X_WB.multiply(robot.base_body.default_com())
        np.testing.assert_allclose(p_WBcm, x[:3], rtol=0, atol=1e-12)


@pytest.mark.parametrize("angle", [-1.2, -0.3, 0.05, 0.7, 1.4])
def test_paper_angles_single_axis(angle):
    # phi1 about Y_B, phi2 about Z_B, phi3 about X_B (spacebot's choice); 1e-12 for
    # asin/atan2 of exact rotation matrices.
    cases = [
        (RotationMatrix.MakeYRotation(angle), [angle, 0, 0]),
        (RotationMatrix.MakeZRotation(angle), [0, angle, 0]),
        (RotationMatrix.MakeXRotation(angle), [0, 0, angle]),
    ]
    for R, expected in cases:
        np.testing.assert_allclose(
            paper_angles_from_rotation(R.matrix()), expected, rtol=0, atol=1e-12
        )


def test_models_dir_is_the_repository_models():
    assert (MODELS_DIR / "package.xml").is_file()
    assert Path(PAPER_SYSTEM).is_file() and Path(PAPER_SDF).is_file()


def test_base_generalized_forces_invert_the_wrench_about_the_cm(robot):
    """`BaseGeneralizedForces` is `BaseWrenchAboutCm`'s inverse at the
    identity pose, and the moment about Bo is the cm's plus p_BoBcm x F
    (checked by Drake's SpatialForce shift)."""
    from pydrake.multibody.math import SpatialForce

    rng = np.random.default_rng(7)
    wrenches = rng.normal(size=(6, 5))
    generalized = robot.BaseGeneralizedForces(wrenches)
    np.testing.assert_allclose(robot.BaseWrenchAboutCm(generalized, np.eye(3)), wrenches,
                               rtol=0, atol=1e-14)
    for k in range(5):
        at_cm = SpatialForce(wrenches[:3, k], wrenches[3:, k])
        at_origin = at_cm.Shift(-robot.p_BBcm_B)  # from Bcm to Bo
        np.testing.assert_allclose(generalized[:, k], at_origin.get_coeffs(),
                                   rtol=0, atol=1e-14)
