"""Flexible appendages: solar-array wings and antennas on torsional hinges.

An appendage of the system file (`spacebot.config.system.AppendageConfig`) is a
rigid body A hung on one body P of the spacecraft by a hinge: a point and an
axis fixed in P.  Its first mode is a torsional spring and damper about that
axis.  With P clamped, the mode is a damped oscillator of inertia I_h, A's
moment of inertia about the hinge axis through the hinge point, so a
frequency f and damping ratio zeta give

    k = I_h (2 pi f)^2,   c = 2 zeta I_h (2 pi f)

(or the system file gives k and c).  In a plant built for planning
(`AddAppendageBodies` with flexible=False) A is welded to P: the planners see
its mass lumped into the spacecraft, and the rows, the planners and every
check are unchanged.  In the simulated plant (flexible=True) the hinge is a
Drake RevoluteJoint with that viscous damping and a RevoluteSpring of
stiffness k at zero deflection: a passive joint, with no actuator.

Free-floating, the spacecraft swings back when A swings, so the mode's
inertia is A's hinge inertia less what the rest of the system lends it: the
Schur complement of the mass matrix on the hinge coordinates,
I_eff = M_aa - M_ab M_bb^-1 M_ba <= I_h, and the coupled frequency
sqrt(k / I_eff) is higher than the clamped one (`CoupledFrequencies`).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    RevoluteJoint,
    RevoluteSpring,
    RotationalInertia,
    SpatialInertia,
)

from spacebot.core.errors import ConfigError


@dataclasses.dataclass(frozen=True)
class Appendage:
    """One appendage: name, the body it hangs on, its hinge (point (3,) [m]
    and unit axis (3,) in that body's frame), its spatial inertia about the
    hinge point (mass [kg], centre of mass from the hinge (3,) [m], central
    inertia (3, 3) [kg m^2], in the body's axes), and the hinge's stiffness
    [N m/rad] and damping [N m s/rad]."""

    name: str
    body: str
    hinge_point_B_m: tuple
    hinge_axis_B: tuple
    mass_kg: float
    com_from_hinge_m: tuple
    central_inertia_kgm2: tuple
    stiffness_Nm_per_rad: float
    damping_Nms_per_rad: float

    @property
    def hinge_inertia_kgm2(self) -> float:
        """A's moment of inertia about its hinge axis [kg m^2]."""
        return HingeInertia(self.mass_kg, np.array(self.com_from_hinge_m),
                            np.array(self.central_inertia_kgm2),
                            np.array(self.hinge_axis_B))

    @property
    def clamped_frequency_Hz(self) -> float:
        """The mode's frequency with the spacecraft clamped [Hz]."""
        return float(np.sqrt(self.stiffness_Nm_per_rad / self.hinge_inertia_kgm2)
                     / (2 * np.pi))

    @property
    def clamped_damping_ratio(self) -> float:
        """The mode's damping ratio with the spacecraft clamped."""
        return float(self.damping_Nms_per_rad / (
            2 * np.sqrt(self.stiffness_Nm_per_rad * self.hinge_inertia_kgm2)))


def HingeInertia(mass_kg, com_from_hinge, central_inertia, axis) -> float:
    """The moment of inertia [kg m^2] about a unit axis through the hinge
    point of a body of mass_kg with centre of mass com_from_hinge (3,) from
    it and central inertia (3, 3) (parallel-axis theorem)."""
    r = np.asarray(com_from_hinge, dtype=float)
    a = np.asarray(axis, dtype=float)
    shift = mass_kg * (r @ r * np.eye(3) - np.outer(r, r))
    return float(a @ (np.asarray(central_inertia) + shift) @ a)


def MakeAppendages(config) -> list[Appendage]:
    """The `Appendage`s of a checked `SystemConfig` (file order; [] for none)."""
    out = []
    for a in config.appendages:
        axis = np.asarray(a.hinge_axis_B, dtype=float)
        axis = axis / np.linalg.norm(axis)
        inertia = np.diag(np.asarray(a.inertia_kgm2, dtype=float))
        ixy, ixz, iyz = (float(x) for x in a.inertia_products_kgm2)
        inertia[0, 1] = inertia[1, 0] = ixy
        inertia[0, 2] = inertia[2, 0] = ixz
        inertia[1, 2] = inertia[2, 1] = iyz
        r = np.asarray(a.com_B_m, dtype=float) - np.asarray(a.hinge_point_B_m, dtype=float)
        I_h = HingeInertia(a.mass_kg, r, inertia, axis)
        if a.stiffness_Nm_per_rad is not None:
            k, c = float(a.stiffness_Nm_per_rad), float(a.damping_Nms_per_rad)
        else:
            w = 2 * np.pi * a.frequency_Hz
            k, c = I_h * w**2, 2 * a.damping_ratio * I_h * w
        out.append(Appendage(
            name=a.name, body=a.body,
            hinge_point_B_m=tuple(float(x) for x in a.hinge_point_B_m),
            hinge_axis_B=tuple(float(x) for x in axis),
            mass_kg=float(a.mass_kg), com_from_hinge_m=tuple(float(x) for x in r),
            central_inertia_kgm2=tuple(tuple(float(x) for x in row) for row in inertia),
            stiffness_Nm_per_rad=k, damping_Nms_per_rad=c))
    return out


def AddAppendageBodies(plant, appendages: list[Appendage], model_instance,
                       flexible: bool, source: str) -> list:
    """Adds each appendage to plant (not finalized) as a body of
    model_instance, welded to its body (flexible=False, for planning) or on a
    damped revolute hinge with a spring (flexible=True, for simulation).
    Returns the hinges' joints (file order; [] when welded).  An appendage on
    a body the model has not, or named like one of its bodies, is refused
    (ConfigError naming source)."""
    joints = []
    for i, a in enumerate(appendages):
        where = f"{source}: appendages[{i}] ({a.name})"
        if not plant.HasBodyNamed(a.body, model_instance):
            raise ConfigError(f"{where}: body {a.body!r} is not a body of the model")
        if plant.HasBodyNamed(a.name, model_instance):
            raise ConfigError(f"{where}: name {a.name!r} is the name of a body of the "
                              "model: give the appendage another name")
        parent = plant.GetBodyByName(a.body, model_instance)
        J = np.array(a.central_inertia_kgm2)
        M = SpatialInertia.MakeFromCentralInertia(
            a.mass_kg, np.array(a.com_from_hinge_m),
            RotationalInertia(J[0, 0], J[1, 1], J[2, 2], J[0, 1], J[0, 2], J[1, 2]))
        body = plant.AddRigidBody(a.name, model_instance, M)
        X_PH = RigidTransform(np.array(a.hinge_point_B_m))
        if not flexible:
            plant.WeldFrames(parent.body_frame(), body.body_frame(), X_PH)
            continue
        hinge = plant.AddFrame(FixedOffsetFrame(f"{a.name}_hinge_point",
                                                parent.body_frame(), X_PH))
        joint = plant.AddJoint(RevoluteJoint(f"{a.name}_hinge", hinge, body.body_frame(),
                                             np.array(a.hinge_axis_B),
                                             damping=a.damping_Nms_per_rad))
        plant.AddForceElement(RevoluteSpring(joint, 0.0, a.stiffness_Nm_per_rad))
        joints.append(joint)
    return joints


def CoupledFrequencies(robot, q=None, arm_locked: bool = True,
                       modes: bool = False):
    """The appendages' undamped natural frequencies [Hz] with the spacecraft
    free-floating, at plant positions q (default: the plant's default), the
    arm joints locked (or free, arm_locked=False): the eigenfrequencies of K
    on the hinge coordinates against the Schur complement of the mass
    matrix over the base's six velocities (and the arm's).  robot: a
    flexible plant (`SpaceRobot` with appendage_joints); ascending order.
    modes: also return the mode shapes on the hinge angles (n, n), columns."""
    plant = robot.plant
    context = plant.CreateDefaultContext()
    if q is not None:
        plant.SetPositions(context, q)
    M = plant.CalcMassMatrix(context)
    a = np.array([j.velocity_start() for j in robot.appendage_joints])
    b = robot.base_v_start + np.arange(6)
    if not arm_locked:
        b = np.concatenate([b, robot.arm_v_indices])
    M_eff = M[np.ix_(a, a)] - M[np.ix_(a, b)] @ np.linalg.solve(M[np.ix_(b, b)],
                                                               M[np.ix_(b, a)])
    K = np.diag([x.stiffness_Nm_per_rad for x in robot.appendages])
    w2, shapes = np.linalg.eig(np.linalg.solve(M_eff, K))
    order = np.argsort(w2.real)
    f = np.sqrt(w2.real[order]) / (2 * np.pi)
    return (f, shapes.real[:, order]) if modes else f
