"""The space manipulator as a Drake MultibodyPlant, with its reaction jets.

`MakeSpaceRobot` reads a system file (`spacebot.config.system.SystemConfig`) and the
SDFormat robot it names, floats the base body (Drake's quaternion floating
joint), turns gravity off, and derives the jet allocation from the jets'
geometry.  Nothing about the paper's system is typed in here: it all comes from
``models/``.

Coordinates.  Drake's generalized velocities of the base are
``[w_WB_W, v_WB_W]`` (angular first).  The paper orders its nine coordinates
``(X, Y, Z, phi1, phi2, phi3, phi4, phi5, phi6)`` with phi1 about Y_B, phi2
about Z_B and phi3 about X_B, and its generalized forces
``T = (F_X, F_Y, F_Z, M_Y, M_Z, M_X, tau4, tau5, tau6)``.  The helpers at the
bottom convert between the two.
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import os
from typing import Optional

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import (
    AddMultibodyPlantSceneGraph,
    MultibodyPlant,
    PropellerInfo,
)
from pydrake.multibody.tree import RevoluteJoint
from pydrake.systems.framework import DiagramBuilder

from spacebot.config.files import DEFAULT_SYSTEM_URL, PACKAGE_XML, resolve_url
from spacebot.config.system import SystemConfig, load_system_config
from spacebot.core.errors import ConfigError
from spacebot.system.appendages import AddAppendageBodies, Appendage, MakeAppendages
from spacebot.system.compiled_terms import CompileArmTerms, CompilePoseTerms
from spacebot.system.jets import JetSet, MakeJetSet
from spacebot.system.payload import AddPayloadBody, Payload
from spacebot.system.wheels import AddWheelBodies, MakeWheelSet, WheelSet

_logger = logging.getLogger(__name__)

# Index permutation from Drake's base wrench [M_x, M_y, M_z, F_x, F_y, F_z] to
# the paper's (F_X, F_Y, F_Z, M_Y, M_Z, M_X).
PAPER_WRENCH_ORDER = np.array([3, 4, 5, 1, 2, 0])


def ConfigureParser(parser: Parser) -> None:
    """Makes ``package://spacebot/...`` resolve to the models folder."""
    parser.package_map().AddPackageXml(os.fspath(PACKAGE_XML))


@dataclasses.dataclass
class SpaceRobot:
    """A finalized plant of a free-floating spacecraft with an arm and jets.

    Array shapes use nj for the number of jets and na for the number of arm
    joints.  Forces are in newtons, torques in newton metres, lengths in metres.
    """

    plant: MultibodyPlant
    config: SystemConfig
    system_file: str
    base_body: object
    arm_joints: list
    end_effector_frame: object
    # Points on the jets' lines of action relative to the base centre of mass,
    # in B.  Shape (nj, 3).
    p_BcmJ_B: np.ndarray
    # Unit directions of positive jet force, in B.  Shape (nj, 3).
    u_B: np.ndarray
    # Motor torque limits (symmetric, from the SDFormat effort limits) [N m].
    # Shape (na,).
    motor_max_Nm: np.ndarray
    # Motor no-load speeds [rad/s] (inf: no torque-speed line).  Shape (na,).
    motor_free_speed_rad_s: np.ndarray
    # Base position of the centre of mass in B [m].  Shape (3,).
    p_BBcm_B: np.ndarray
    # Allocation: base wrench about the base centre of mass, in B, Drake order
    # [M; F], produced by unit jet forces.  Shape (6, nj).
    allocation: np.ndarray
    # The jets as planned (names, allocation, limits, Isp; `spacebot.system.jets`).
    jets: JetSet
    # Index of each arm joint's angle in q and its rate in v.  Shape (na,).
    arm_q_indices: np.ndarray
    arm_v_indices: np.ndarray
    # First index of the base's velocities (6 of them) in v.
    base_v_start: int
    # First index of the base's positions (quaternion, then position) in q.
    base_q_start: int
    # The reaction wheels of the system file (None: none; `spacebot.system.wheels`).
    wheels: Optional[WheelSet] = None
    # The wheels' joints when the plant has wheel bodies (simulation only).
    wheel_joints: list = dataclasses.field(default_factory=list)
    # Joint speed limits from the SDFormat joints' <velocity> [rad/s] (inf:
    # none).  Shape (na,).
    joint_speed_max_rad_s: Optional[np.ndarray] = None
    # The payload welded to the end effector (`spacebot.system.payload`; None:
    # none) and its body.
    payload: Optional[Payload] = None
    payload_body: object = None
    # The system file's flexible appendages (`spacebot.system.appendages`; []
    # for none), and their hinges' joints when the plant is flexible (for
    # simulation; [] when they are welded, as planned).
    appendages: list = dataclasses.field(default_factory=list)
    appendage_joints: list = dataclasses.field(default_factory=list)
    # What later stages build once per robot (the clearance scene).
    cache: dict = dataclasses.field(default_factory=dict, repr=False, compare=False)

    @functools.cached_property
    def arm_terms(self):
        """The end effector's kinematics and the mass matrix and bias term
        along the arm, compiled from Drake's symbolic plant for many points
        at once (`spacebot.system.compiled_terms.ArmTerms`; None where it cannot
        be).  Built on first use, 45-95 ms for the paper's arm (a few ms for
        another robot of a model compiled before in the process)."""
        return CompileArmTerms(self)

    @functools.cached_property
    def pose_terms(self):
        """The end effector's pose, spatial Jacobian and spatial bias
        acceleration, compiled likewise (`spacebot.system.compiled_terms.PoseTerms`,
        for the pose-path IK; None where it cannot be).  Built on first use,
        0.08-0.14 s for the 6- and 7-DOF arms (a few ms for another robot of
        a model compiled before in the process)."""
        return CompilePoseTerms(self)

    @property
    def arm_joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """The arm joints' position limits (lower (na,), upper (na,)) [rad]
        (-inf, inf where a joint has none)."""
        plant = self.plant
        return (plant.GetPositionLowerLimits()[self.arm_q_indices],
                plant.GetPositionUpperLimits()[self.arm_q_indices])

    @property
    def jet_names(self) -> list[str]:
        return list(self.jets.names)

    @property
    def num_jets(self) -> int:
        return self.jets.num_jets

    @property
    def num_arm_joints(self) -> int:
        return len(self.arm_joints)

    @property
    def motor_names(self) -> list[str]:
        return [joint.name() for joint in self.arm_joints]

    @property
    def limit_names(self) -> list[str]:
        """Names of the entries of T* = [jet forces, motor torques]."""
        return list(self.jet_names) + self.motor_names

    @property
    def allocation_pseudo_inverse(self) -> np.ndarray:
        """Jet forces from base wrench [M; F] (about Bcm, in B).  (nj, 6)."""
        if self.allocation.shape[0] == self.allocation.shape[1]:
            return np.linalg.inv(self.allocation)
        return np.linalg.pinv(self.allocation)

    def PropellerInfos(self) -> list[PropellerInfo]:
        """One Drake `PropellerInfo` a jet: force +z of P along the jet."""
        infos = []
        for p_BcmJ, u in zip(self.p_BcmJ_B, self.u_B):
            R_BP = RotationMatrix.MakeFromOneVector(u, 2)
            X_BP = RigidTransform(R_BP, p_BcmJ + self.p_BBcm_B)
            infos.append(
                PropellerInfo(
                    self.base_body.index(), X_BP, thrust_ratio=1.0, moment_ratio=0.0
                )
            )
        return infos

    def ArmPositions(self, q: np.ndarray) -> np.ndarray:
        """The arm joint angles (na,) of the plant positions q (nq,)."""
        return np.asarray(q)[self.arm_q_indices]

    def FullPositions(self, q_arm: np.ndarray, X_WB: Optional[RigidTransform] = None):
        """Plant positions (nq,) with the base at X_WB (identity) and arm q_arm."""
        q = np.zeros(self.plant.num_positions())
        q[self.base_q_start] = 1.0
        if X_WB is not None:
            q[self.base_q_start : self.base_q_start + 4] = (
                X_WB.rotation().ToQuaternion().wxyz()
            )
            q[self.base_q_start + 4 : self.base_q_start + 7] = X_WB.translation()
        q[self.arm_q_indices] = q_arm
        return q

    def FullVelocities(self, v_arm: np.ndarray) -> np.ndarray:
        """Plant velocities (nv,) with the base still and arm rates v_arm."""
        v = np.zeros(self.plant.num_velocities())
        v[self.arm_v_indices] = v_arm
        return v

    def BaseWrenchAboutCm(self, tau_base: np.ndarray, R_WB: np.ndarray) -> np.ndarray:
        """Base generalized forces -> wrench [M; F] about Bcm, in B.

        tau_base: the 6 base entries of Drake's generalized forces, a wrench
        [M_Bo_W; F_W] about the base origin in W.  Shape (6,) or (6, K).
        """
        tau_base = np.asarray(tau_base)
        M_W, F_W = tau_base[:3], tau_base[3:]
        R_BW = np.asarray(R_WB).T
        M_B, F_B = R_BW @ M_W, R_BW @ F_W
        # Shift the moment from Bo to Bcm: M_Bcm = M_Bo - p_BoBcm x F.
        M_Bcm = M_B - np.cross(self.p_BBcm_B, F_B, axis=0)
        return np.concatenate([M_Bcm, F_B])

    def BaseGeneralizedForces(self, wrench_Bcm_B: np.ndarray) -> np.ndarray:
        """Wrench [M; F] about Bcm, in B -> the base's 6 entries of Drake's
        generalized forces [M_Bo; F] with the base at the identity pose
        (W = B): the inverse of `BaseWrenchAboutCm` there.  Shape (6,) or
        (6, K)."""
        wrench = np.asarray(wrench_Bcm_B)
        M_Bcm, F = wrench[:3], wrench[3:]
        # Shift the moment from Bcm to Bo: M_Bo = M_Bcm + p_BoBcm x F.
        return np.concatenate([M_Bcm + np.cross(self.p_BBcm_B, F, axis=0), F])

    @property
    def system(self) -> "SystemConfig | str":
        """What to build this robot again from: its system file (model paths
        relative to it), or its SystemConfig when it came from no file."""
        return self.system_file if os.path.isfile(self.system_file) else self.config

    def WithPayload(self, payload: Optional[Payload]) -> "SpaceRobot":
        """This robot (payload the same) or a new one of the same system
        file carrying payload (None: none)."""
        if payload == self.payload:
            return self
        return AddSpaceRobot(MultibodyPlant(time_step=0.0), self.system, payload=payload)

    def JetForcesFromBaseWrench(self, wrench_Bcm_B: np.ndarray) -> np.ndarray:
        """Jet forces (nj,) or (nj, K) that produce a base wrench [M; F]."""
        return self.allocation_pseudo_inverse @ wrench_Bcm_B


def contiguous_index(indices: np.ndarray):
    """A slice for consecutive indices (faster to assign through than an
    index array, in per-point loops), else the indices themselves."""
    indices = np.asarray(indices)
    if indices.size and np.all(np.diff(indices) == 1):
        return slice(int(indices[0]), int(indices[-1]) + 1)
    return indices


def _find(plant, finder, kind, name, filename):
    try:
        return finder(name)
    except RuntimeError:
        raise ConfigError(f"{filename}: {kind} {name!r} is not in the model") from None


def AddSpaceRobot(
    plant: MultibodyPlant,
    system: SystemConfig | str | os.PathLike = DEFAULT_SYSTEM_URL,
    wheel_bodies: bool = False,
    payload: Optional[Payload] = None,
    flexible: bool = False,
) -> SpaceRobot:
    """Parses the robot of a system into ``plant``, finalizes it, returns it.

    ``plant`` must be empty and not finalized.  Gravity is set to zero.
    wheel_bodies: also add the system's reaction wheels as bodies on
    actuated joints (`spacebot.system.wheels.AddWheelBodies`; for simulation).
    payload: a body welded to the end effector (`spacebot.system.payload`).
    flexible: the system's appendages on their sprung hinges (for
    simulation) rather than welded to their bodies (for planning; the same
    masses either way).
    """
    if isinstance(system, SystemConfig):
        config, system_file = system, "<SystemConfig>"
    else:
        system_file = os.fspath(resolve_url(os.fspath(system)))
        config = load_system_config(system_file)
    parser = Parser(plant)
    ConfigureParser(parser)
    model_path = resolve_url(
        config.model, relative_to=os.path.dirname(os.path.abspath(system_file))
    )
    if not model_path.is_file():
        raise ConfigError(f"{system_file}: model {config.model!r}: no such file")
    try:
        parser.AddModels(os.fspath(model_path))
    except RuntimeError as e:
        message = " ".join(str(e).split())
        raise ConfigError(f"{model_path}: cannot parse: {message}") from None
    plant.mutable_gravity_field().set_gravity_vector(np.zeros(3))
    base = _find(plant, plant.GetBodyByName, "base_body", config.base_body, system_file)
    wheels = MakeWheelSet(config)
    wheel_joints = AddWheelBodies(plant, base, wheels) if wheel_bodies and wheels else []
    payload_body = None
    if payload is not None:
        frame = _find(plant, plant.GetFrameByName, "end_effector_frame",
                      config.end_effector_frame, system_file)
        if plant.HasBodyNamed(payload.name, base.model_instance()):
            raise ConfigError(f"payload.name {payload.name!r} is the name of a body of "
                              f"the model {model_path.name}: give the payload another")
        payload_body = AddPayloadBody(plant, frame, payload, base.model_instance())
    appendages: list[Appendage] = MakeAppendages(config)
    appendage_joints = AddAppendageBodies(plant, appendages, base.model_instance(),
                                          flexible, system_file)
    plant.Finalize()
    if not base.is_floating_base_body():
        raise ConfigError(
            f"{system_file}: base_body {config.base_body!r} must float (no joint "
            "to the world)"
        )
    joints = [
        _find(plant, plant.GetJointByName, "arm joint", name, system_file)
        for name in config.arm_joints
    ]
    actuated = {
        plant.get_joint_actuator(i).joint().index(): plant.get_joint_actuator(i)
        for i in plant.GetJointActuatorIndices()
    }
    motor_max = []
    for joint in joints:
        if not isinstance(joint, RevoluteJoint):
            raise ConfigError(f"{system_file}: arm joint {joint.name()!r} is not revolute")
        actuator = actuated.get(joint.index())
        if actuator is None:
            raise ConfigError(
                f"{model_path}: arm joint {joint.name()!r} has no actuator (give it "
                "an <effort> limit)"
            )
        effort = actuator.effort_limit()
        if not (np.isfinite(effort) and effort > 0):
            raise ConfigError(
                f"{model_path}: joint {joint.name()!r} effort limit must be a "
                f"positive number, got {effort!r}"
            )
        motor_max.append(effort)
    if plant.num_velocities() != 6 + len(joints) + len(wheel_joints) + len(
            appendage_joints):
        raise ConfigError(
            f"{system_file}: the model has {plant.num_velocities() - 6} joint "
            f"velocities but arm_joints names {len(joints)}; only the base and the "
            "arm may move"
        )
    frame_E = _find(
        plant, plant.GetFrameByName, "end_effector_frame", config.end_effector_frame,
        system_file,
    )
    free_speed = np.full(len(joints), np.inf)
    for motor in config.motors:
        free_speed[config.arm_joints.index(motor.joint)] = motor.free_speed_rad_s

    p_BBcm = base.default_com()
    p_BJ = np.array([jet.p_BJ for jet in config.jets], dtype=float)
    u = np.array([jet.direction_B for jet in config.jets], dtype=float)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    p_BcmJ = p_BJ - p_BBcm
    allocation = np.vstack([np.cross(p_BcmJ, u).T, u.T])
    jets = MakeJetSet(config, allocation, source=system_file)
    jets.CheckHolds()
    base_q_start = base.floating_positions_start()
    base_v_start = base.floating_velocities_start_in_v()
    robot = SpaceRobot(
        plant=plant,
        config=config,
        system_file=system_file,
        base_body=base,
        arm_joints=joints,
        end_effector_frame=frame_E,
        p_BcmJ_B=p_BcmJ,
        u_B=u,
        motor_max_Nm=np.array(motor_max),
        motor_free_speed_rad_s=free_speed,
        p_BBcm_B=np.asarray(p_BBcm, dtype=float),
        allocation=allocation,
        jets=jets,
        arm_q_indices=np.array([j.position_start() for j in joints]),
        arm_v_indices=np.array([j.velocity_start() for j in joints]),
        base_v_start=base_v_start,
        base_q_start=base_q_start,
        wheels=wheels,
        wheel_joints=wheel_joints,
        joint_speed_max_rad_s=np.array(
            [float(j.velocity_upper_limits()[0]) for j in joints]),
        payload=payload,
        payload_body=payload_body,
        appendages=appendages,
        appendage_joints=appendage_joints,
    )
    _logger.debug("loaded %s with %d jets", system_file, robot.num_jets)
    return robot


def MakeSpaceRobot(
    system: SystemConfig | str | os.PathLike = DEFAULT_SYSTEM_URL,
    payload: Optional[Payload] = None,
    flexible: bool = False,
) -> SpaceRobot:
    """A standalone continuous-time plant of the system (default: the paper's),
    with payload welded to its end effector (None: none) and its appendages
    welded (flexible=False, as planned) or on their sprung hinges."""
    return AddSpaceRobot(MultibodyPlant(time_step=0.0), system, payload=payload,
                         flexible=flexible)


def AddSpaceRobotToBuilder(
    builder: DiagramBuilder,
    system: SystemConfig | str | os.PathLike = DEFAULT_SYSTEM_URL,
) -> SpaceRobot:
    """Adds a continuous-time plant (and scene graph) of the system to builder."""
    plant, _ = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    return AddSpaceRobot(plant, system)


# --- The paper's coordinates ------------------------------------------------


def paper_angles_from_rotation(R_NB: np.ndarray) -> np.ndarray:
    """The paper's attitude (phi1, phi2, phi3) [rad] of a rotation R_NB (3x3).

    Convention (the paper gives no sequence; this one is spacebot's choice):
    body-fixed rotations about Y_B by phi1, then Z_B by phi2, then X_B by phi3, i.e.
    R_NB = Ry(phi1) Rz(phi2) Rx(phi3).  To first order phi_i is the small
    rotation about the named axis.  A stack R_NB (..., 3, 3) gives (..., 3).
    """
    R = np.asarray(R_NB)
    # Ry(a) Rz(b) Rx(c): R[1,0] = sin b; R[1,1] = cos b cos c; R[1,2] = -cos b sin c;
    # R[0,0] = cos a cos b; R[2,0] = -sin a cos b.
    phi2 = np.arcsin(np.clip(R[..., 1, 0], -1.0, 1.0))
    phi1 = np.arctan2(-R[..., 2, 0], R[..., 0, 0])
    phi3 = np.arctan2(-R[..., 1, 2], R[..., 1, 1])
    return np.stack([phi1, phi2, phi3], axis=-1)


def rotation_from_paper_angles(phi: np.ndarray) -> np.ndarray:
    """R_NB = Ry(phi1) Rz(phi2) Rx(phi3) (3x3) from the paper's angles [rad]."""
    return (
        RotationMatrix.MakeYRotation(phi[0])
        @ RotationMatrix.MakeZRotation(phi[1])
        @ RotationMatrix.MakeXRotation(phi[2])
    ).matrix()


def PaperCoordinates(robot: SpaceRobot, q: np.ndarray) -> np.ndarray:
    """The paper's 9 coordinates (X, Y, Z, phi1..phi6) from plant positions q.

    (X, Y, Z) is the base centre of mass in the world frame N (Drake's W) [m].
    """
    context = robot.plant.CreateDefaultContext()
    robot.plant.SetPositions(context, q)
    X_WB = robot.plant.EvalBodyPoseInWorld(context, robot.base_body)
    p_WBcm = X_WB.multiply(robot.p_BBcm_B)
    angles = paper_angles_from_rotation(X_WB.rotation().matrix())
    return np.concatenate([p_WBcm, angles, robot.ArmPositions(q)])


def DrakePositions(robot: SpaceRobot, paper_q: np.ndarray) -> np.ndarray:
    """Plant positions q (nq,) from the paper's 9 coordinates."""
    paper_q = np.asarray(paper_q, dtype=float)
    R_WB = RotationMatrix(rotation_from_paper_angles(paper_q[3:6]))
    p_WBo = paper_q[:3] - R_WB.multiply(robot.p_BBcm_B)
    return robot.FullPositions(paper_q[6:], RigidTransform(R_WB, p_WBo))


def PaperAllocationInverse(robot: SpaceRobot) -> np.ndarray:
    """The map T (paper order) -> T* = [jet forces, motor torques].

    For the paper's jets this is its eq. (6).  Shape (nj + na, 6 + na).
    """
    nj, na = robot.num_jets, robot.num_arm_joints
    inverse = np.zeros((nj + na, 6 + na))
    # T*_jets = pinv(A) [M; F]; [M; F] = P^T T_base where P reorders to paper.
    pinv = robot.allocation_pseudo_inverse
    inverse[:nj, :6] = pinv[:, PAPER_WRENCH_ORDER]
    inverse[nj:, 6:] = np.eye(na)
    return inverse
