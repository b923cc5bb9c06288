"""The simulated plant's departures from the planning model, and its
actuators: `ApplyBodyErrors` (body mass, inertia and centre-of-mass errors, in
a plant context), `SimulatedJetInfos` (misaligned, scaled or silent jets, as
Drake PropellerInfos), `SetMotorLimits` (the motors' stall torques, as the
plant's joint-actuator effort limits) and `ActuationMatrix` (arm torques to
the plant's actuation vector).  `spacebot.simulation.diagram` builds the
simulation of them.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import PropellerInfo
from pydrake.multibody.tree import RotationalInertia, SpatialInertia

from spacebot.core.errors import ConfigError
from spacebot.core.limits import MOTOR
from spacebot.planning.plan import Plan
from spacebot.simulation.options import SimulationOptions
from spacebot.system.model import SpaceRobot


def ApplyBodyErrors(robot: SpaceRobot, context, options: SimulationOptions) -> None:
    """Sets the simulated bodies' spatial inertias in the plant context
    (robot.plant's) from options: per body, its mass and its rotational
    inertia about its centre of mass scaled by (1 + the fractions of
    body_errors, body_mass_errors / body_inertia_errors and the seeded
    random_error_fraction), its centre of mass moved by body_com_offsets_m
    [m, in its body frame].  Massless bodies are left alone.  Unknown body
    names are refused (ConfigError).  The same options give the same
    inertias on every call (the random errors draw from options.seed)."""
    plant = robot.plant
    errors = dict(options.body_errors)
    rng = np.random.default_rng(options.seed)
    instance = robot.base_body.model_instance()
    bodies = [plant.get_body(i) for i in plant.GetBodyIndices(instance)]
    names = {b.name() for b in bodies}
    unknown = set(errors) - names
    if unknown:
        raise ConfigError(f"body_errors names unknown bodies {sorted(unknown)}")
    for key in ("body_mass_errors", "body_inertia_errors", "body_com_offsets_m"):
        unknown = set(getattr(options, key)) - names
        if unknown:
            raise ConfigError(f"{key} names unknown bodies {sorted(unknown)}; the "
                              f"bodies are {', '.join(sorted(names))}")
    for body in bodies:
        M = body.CalcSpatialInertiaInBodyFrame(context)
        if M.get_mass() == 0:
            continue
        f_mass = errors.get(body.name(), 0.0)
        f_inertia = errors.get(body.name(), 0.0)
        if options.random_error_fraction:
            p = options.random_error_fraction
            f_mass += rng.uniform(-p, p)
            f_inertia += rng.uniform(-p, p)
        f_mass += options.body_mass_errors.get(body.name(), 0.0)
        f_inertia += options.body_inertia_errors.get(body.name(), 0.0)
        mass = M.get_mass() * (1 + f_mass)
        p_BoBcm = M.get_com()
        J = M.Shift(p_BoBcm).CalcRotationalInertia().CopyToFullMatrix3() * (1 + f_inertia)
        # The central inertia moves with an offset centre of mass.
        p_BoBcm = p_BoBcm + np.asarray(options.body_com_offsets_m.get(body.name(),
                                                                      np.zeros(3)))
        I_Bcm = RotationalInertia(J[0, 0], J[1, 1], J[2, 2], J[0, 1], J[0, 2], J[1, 2])
        new = SpatialInertia.MakeFromCentralInertia(mass, p_BoBcm, I_Bcm)
        body.SetSpatialInertiaInBodyFrame(context, new)


def SimulatedJetInfos(robot: SpaceRobot,
                      options: SimulationOptions) -> list[PropellerInfo]:
    """The simulated jets as Drake PropellerInfos (one per jet, file order),
    on the base body: the robot's own (`SpaceRobot.PropellerInfos`) unless
    options tilt a jet (jet_misalignment_rad or jet_tilts_rad [rad], about a
    seeded random axis normal to its direction), scale its thrust
    (jet_force_scale x jet_thrust_scales) or silence it (silent_jets: zero
    thrust).  X_BP puts the jet's z axis along its (tilted) thrust direction
    at its point on the base; no moment (moment_ratio 0)."""
    nj = robot.num_jets
    tilts = (np.full(nj, options.jet_misalignment_rad) if options.jet_tilts_rad is None
             else np.asarray(options.jet_tilts_rad, dtype=float))
    scales = options.jet_force_scale * (
        np.ones(nj) if options.jet_thrust_scales is None
        else np.asarray(options.jet_thrust_scales, dtype=float))
    for key, values in (("jet_tilts_rad", tilts), ("jet_thrust_scales", scales)):
        if values.shape != (nj,):
            raise ConfigError(f"simulation option {key} needs one number per jet "
                              f"({nj}), got {values.size}")
    unknown = [n for n in options.silent_jets if n not in robot.jets.names]
    if unknown:
        raise ConfigError(f"silent jet {unknown[0]!r} is not a jet; the jets are "
                          f"{', '.join(robot.jets.names)}")
    scales = np.where([n in options.silent_jets for n in robot.jets.names], 0.0, scales)
    if np.all(tilts == 0) and np.all(scales == 1):
        return robot.PropellerInfos()
    rng = np.random.default_rng(options.seed + 1)
    infos = []
    for p_BcmJ, u, tilt, scale in zip(robot.p_BcmJ_B, robot.u_B, tilts, scales):
        axis = np.cross(u, rng.normal(size=3))
        axis /= np.linalg.norm(axis)
        R = RotationMatrix(AngleAxis(tilt, axis))
        u_sim = R.multiply(u)
        X_BP = RigidTransform(
            RotationMatrix.MakeFromOneVector(u_sim, 2), p_BcmJ + robot.p_BBcm_B
        )
        infos.append(
            PropellerInfo(robot.base_body.index(), X_BP,
                          thrust_ratio=float(scale), moment_ratio=0.0)
        )
    return infos


def SetMotorLimits(robot: SpaceRobot, plan: Plan,
                   options: SimulationOptions) -> np.ndarray:
    """The simulated motors' stall torques (na,) [N m], set as the effort
    limits of the simulated plant's joint actuators (MultibodyPlant clamps
    its actuation input to them) so that the plant and the Saturation block
    agree: the plan's motor limits, or with motor_limits = "model" the robot
    file's."""
    dyn = plan.problem.dynamics
    if options.motor_limits == "model":
        tau_lim = np.asarray(robot.motor_max_Nm, dtype=float)
    else:
        motor = np.array([g == MOTOR for g in dyn.row_groups])
        tau_lim = np.maximum(np.abs(dyn.upper[:, motor]),
                             np.abs(dyn.lower[:, motor])).max(axis=0) * dyn.actuator_scale
    plant = robot.plant
    by_joint = {plant.get_joint_actuator(i).joint().index(): plant.get_joint_actuator(i)
                for i in plant.GetJointActuatorIndices()}
    for joint, limit in zip(robot.arm_joints, tau_lim):
        by_joint[joint.index()].set_effort_limit(float(limit))
    return tau_lim


def ActuationMatrix(robot: SpaceRobot) -> np.ndarray:
    """The matrix (nu, na) that maps the arm's torques (joint order) [N m]
    to the plant's actuation vector (actuator order)."""
    plant = robot.plant
    B = np.zeros((plant.num_actuated_dofs(), robot.num_arm_joints))
    for column, joint in enumerate(robot.arm_joints):
        for i in plant.GetJointActuatorIndices():
            actuator = plant.get_joint_actuator(i)
            if actuator.joint().index() == joint.index():
                B[actuator.input_start(), column] = 1.0
    return B
