"""Reaction wheels: their rows on the required forces, their momentum bounds,
and their bodies in a simulated plant.

A wheel i spins about a unit axis a_i fixed in the base frame B.  Its motor
applies a torque tau_i on the wheel about a_i and -tau_i a_i on the base, so
the wheels give the base the moment M = -A tau (A = [a_1 ... a_nw], 3 x nw)
and no force.  In wheels mode (`spacebot.dynamics.modes`) the base does not rotate,
so M is the required moment on the base (about any point: the wheels make a
pure couple) and the wheel torques are the minimum-norm solution

    tau = -A^+ M,

one row a wheel on the required forces, |tau_i| <= max_torque_Nm (exact for
three independent axes; with more wheels the minimum-norm allocation is
spacebot's choice).  With zero total momentum and the base not rotating,
the wheels' stored momentum h (nw,) balances the angular momentum L of the
base and arm, A h = -L; L = L'(S) S' is linear in the path speed, so

    h = -A^+ L'(S) S',   |h_i| <= max_momentum_Nms  <=>  S' <= h_max_i / |(A^+ L')_i|,

a first-order bound (`spacebot.core.limits.SpeedBounds`) at every grid point.
"""

from __future__ import annotations

import dataclasses
from typing import Optional

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    RevoluteJoint,
    RotationalInertia,
    SpatialInertia,
)

from spacebot.core.errors import ConfigError
from spacebot.core.limits import ForceRows, SpeedBounds

WHEEL = "wheel"

# The simulated wheel's top speed when its system file gives none [rad/s]:
# 6000 rpm, the top speed of the common large-wheel classes (an assumption;
# it only sets the spin inertia, h_max / top speed, of the simulated wheel).
DEFAULT_TOP_SPEED_RAD_S = 6000.0 * 2.0 * np.pi / 60.0


@dataclasses.dataclass
class WheelSet:
    """The reaction wheels of a system.

    names: (nw,).  axes_B: unit spin axes in B (3, nw).  max_torque_Nm,
    max_momentum_Nms, top_speed_rad_s: (nw,).
    """

    names: list[str]
    axes_B: np.ndarray
    max_torque_Nm: np.ndarray
    max_momentum_Nms: np.ndarray
    top_speed_rad_s: np.ndarray

    @property
    def num_wheels(self) -> int:
        return len(self.names)

    @property
    def allocation(self) -> np.ndarray:
        """Wheel torques (nw,) from the base's required moment: -A^+ (nw, 3)."""
        return -np.linalg.pinv(self.axes_B)

    @property
    def spin_inertia_kgm2(self) -> np.ndarray:
        """Each simulated wheel's inertia about its axis (nw,) [kg m^2]."""
        return self.max_momentum_Nms / self.top_speed_rad_s

    def TorquesFromMoment(self, M_B: np.ndarray) -> np.ndarray:
        """Wheel torques (..., nw) [N m] that give the base the moment M_B
        (..., 3) [N m] in B."""
        return np.asarray(M_B) @ self.allocation.T


def MakeWheelSet(config) -> Optional[WheelSet]:
    """The wheels of a `spacebot.config.system.SystemConfig` (None without any)."""
    wheels = config.reaction_wheels
    if not wheels:
        return None
    axes = np.array([w.axis_B for w in wheels], dtype=float)
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    return WheelSet(
        names=[w.name for w in wheels], axes_B=axes.T,
        max_torque_Nm=np.array([w.max_torque_Nm for w in wheels], dtype=float),
        max_momentum_Nms=np.array([w.max_momentum_Nms for w in wheels], dtype=float),
        top_speed_rad_s=np.array([DEFAULT_TOP_SPEED_RAD_S if w.max_speed_rad_s is None
                                  else w.max_speed_rad_s for w in wheels], dtype=float),
    )


def RequireWheels(robot, where: str = "mode wheels") -> WheelSet:
    """robot's wheels; ConfigError naming its system file when it has none."""
    if robot.wheels is None:
        raise ConfigError(
            f"{where}: the system {robot.system_file} has no reaction_wheels (add "
            "at least three to its system file, or choose mode held or free)")
    return robot.wheels


def WheelRows(wheels: WheelSet, num_points: int, num_arm_joints: int) -> ForceRows:
    """One row a wheel on the required forces F = [M; F_base; tau_arm]:
    tau_i = (-A^+ M)_i within +-max_torque_Nm [N m]."""
    nw = wheels.num_wheels
    G = np.zeros((nw, 6 + num_arm_joints))
    G[:, :3] = wheels.allocation
    zeros = np.zeros((num_points, nw))
    return ForceRows(
        G=G, lower=np.tile(-wheels.max_torque_Nm, (num_points, 1)),
        upper=np.tile(wheels.max_torque_Nm, (num_points, 1)),
        lower_slope=zeros, upper_slope=zeros.copy(),
        names=[f"{n} torque" for n in wheels.names], groups=[WHEEL] * nw,
    )


def WheelMomentumPerSpeed(wheels: WheelSet, L_per_speed: np.ndarray) -> np.ndarray:
    """The wheels' stored momentum per unit S' (N, nw) [N m s per (m/s)]
    from the base and arm's angular momentum per unit S', L' (N, 3) in B."""
    return -np.asarray(L_per_speed) @ np.linalg.pinv(wheels.axes_B).T


def WheelMomentumBounds(wheels: WheelSet, h_per_speed: np.ndarray) -> SpeedBounds:
    """S' <= h_max_i / |h'_i(S)| for every wheel (N, nw) (inf where h' = 0)."""
    with np.errstate(divide="ignore"):
        v = wheels.max_momentum_Nms[None, :] / np.abs(h_per_speed)
    return SpeedBounds(v, [f"{n} momentum" for n in wheels.names])


def AddWheelBodies(plant, base_body, wheels: WheelSet) -> list:
    """Adds one body a wheel, on a revolute joint about its axis at the base's
    centre of mass, with an actuator (effort limit max_torque_Nm), in a model
    instance "reaction_wheels"; returns the joints (wheel order).  Call before
    Finalize.

    A wheel's spin inertia is max_momentum / top speed; its transverse inertia
    is a thin disc's (half the spin inertia, the least Drake accepts) and its
    mass negligible (`WHEEL_MASS_KG`): the wheels' mass belongs to the
    spacecraft body's, so that with the base not rotating the simulated base
    and arm are the planning model's.
    """
    instance = plant.AddModelInstance("reaction_wheels")
    p_BBcm = np.asarray(base_body.default_com(), dtype=float)
    joints = []
    for name, axis, J, tau in zip(wheels.names, wheels.axes_B.T,
                                  wheels.spin_inertia_kgm2, wheels.max_torque_Nm):
        inertia = SpatialInertia.MakeFromCentralInertia(
            WHEEL_MASS_KG, np.zeros(3), RotationalInertia(J / 2, J / 2, J))
        body = plant.AddRigidBody(name, instance, inertia)
        X_BF = RigidTransform(RotationMatrix.MakeFromOneVector(axis, 2), p_BBcm)
        frame = plant.AddFrame(FixedOffsetFrame(f"{name}_mount", base_body.body_frame(),
                                                X_BF))
        joint = plant.AddJoint(RevoluteJoint(f"{name}_spin", frame, body.body_frame(),
                                             [0.0, 0.0, 1.0]))
        plant.AddJointActuator(f"{name}_motor", joint, float(tau))
        joints.append(joint)
    return joints


# A simulated wheel's mass [kg]: Drake needs a positive mass to carry an
# inertia; 1e-9 kg moves the system's centre of mass by ~1e-11 m.
WHEEL_MASS_KG = 1e-9
