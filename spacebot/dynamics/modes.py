"""Actuation modes: which generalized forces the actuators must supply.

`held` (the paper's): the jets hold the base still; the required forces are
the base wrench and the joint torques (`spacebot.dynamics.rows`).

`free`: jets off, total momentum zero.  The base moves so that the
generalized momentum of its six coordinates stays zero,

    M_bb v_b + M_ba q' S' = 0   =>   v_b = J_b(q) q' S',   J_b = -M_bb^-1 M_ba

(the base part of Umetani & Yoshida's Generalized Jacobian; at the base's
own pose, so v_b is expressed in B), and the base rows of the equations of
motion are zero: with v = [J_b q', q'] S' and, from those rows,
v'_b = -M_bb^-1 (M_ba v'_a + C_b(q, v)), the arm rows of Drake's inverse
dynamics are the motor torques, again m(S) S'' + b(S) S'^2:

    m = ID(q, v = 0,           v' = [J_b q', q'])
    b = ID(q, v = [J_b q', q'], v' = [-M_bb^-1 (M_ba q'' + C_b), q'']).

`wheels`: jets off, the base's attitude held by reaction wheels.  Its
angular velocity and acceleration are zero; its translation is free with
zero linear momentum (the wheels make no force), so the same elimination
runs on the three linear base coordinates only, and the base's angular rows
are the moment the wheels must make (`spacebot.system.wheels`).

The base motion depends on q(S) only, not on the timing, so it is computed
once along S; the planners see rows as for any mode (`spacebot.core.limits`).
The dynamics are invariant to the base's pose (zero gravity), so every
quantity is computed with the base at the identity pose and the base's
velocities read in B.
"""

from __future__ import annotations

import dataclasses
from typing import Optional

import numpy as np
from pydrake.multibody.tree import MultibodyForces

from spacebot.core.checks import CheckPositiveLimit
from spacebot.core.errors import SingularityError
from spacebot.core.limits import JointSpeedBounds, MotorRows, SpeedBounds, StackRows
from spacebot.dynamics.rows import ModePathDynamics
from spacebot.system.signature import ModelSignature
from spacebot.system.wheels import (
    RequireWheels,
    WheelMomentumBounds,
    WheelMomentumPerSpeed,
    WheelRows,
)


@dataclasses.dataclass
class ModeForces:
    """The required forces of a mode along a path of N grid points.

    forces_m, forces_b: (N, 6 + na) as `spacebot.dynamics.rows.PathDynamics`'s
    ([M; F] on the base about its centre of mass in B, then the joint
    torques): the free base coordinates' entries are exactly zero.
    base_velocity: the base's [w; v_Bo] in B per unit S' (N, 6) [rad/m,
    m/m].  angular_momentum: the base and arm's angular momentum per unit
    S' (N, 3) [N m s per m/s] in B (zero in free mode).
    """

    forces_m: np.ndarray
    forces_b: np.ndarray
    base_velocity: np.ndarray
    angular_momentum: np.ndarray


def CalcModeForces(robot, kinematics, actuation,
                   singularity_tolerance: float = 1e-9) -> ModeForces:
    """The required forces and base motion of actuation (a free or wheels
    `spacebot.dynamics.actuation.Actuation`) at the kinematics' grid
    (see the module docstring).  Raises SingularityError naming S where the
    free base block of the mass matrix loses rank (a dynamic singularity)."""
    plant = robot.plant
    context = plant.CreateDefaultContext()
    forces = MultibodyForces(plant)
    nq, nv = plant.num_positions(), plant.num_velocities()
    N, na = len(kinematics.s), robot.num_arm_joints
    base = robot.base_v_start + np.arange(6)
    free = base[actuation.free_base_coordinates]
    arm = robot.arm_v_indices
    q, dq, ddq = kinematics.q, kinematics.dq, kinematics.ddq
    x = np.concatenate([robot.FullPositions(np.zeros(na)), np.zeros(nv)])
    tau_m, tau_b = np.empty((N, nv)), np.empty((N, nv))
    base_velocity = np.zeros((N, 6))
    momentum = np.zeros((N, 3))
    for k in range(N):
        x[robot.arm_q_indices] = q[k]
        x[nq:] = 0.0
        plant.SetPositionsAndVelocities(context, x)
        M = plant.CalcMassMatrix(context)
        M_ff = M[np.ix_(free, free)]
        if free.size:
            cond = np.linalg.cond(M_ff)
            if not np.isfinite(cond) or 1.0 / cond < singularity_tolerance:
                raise SingularityError(
                    f"mode {actuation}: the base's mass matrix loses rank at S = "
                    f"{kinematics.s[k]:.6g} (a dynamic singularity)")
        v = np.zeros(nv)
        v[arm] = dq[k]
        v[free] = -np.linalg.solve(M_ff, M[np.ix_(free, arm)] @ dq[k])
        base_velocity[k] = v[base]
        momentum[k] = (M @ v)[base[:3]]
        tau_m[k] = M @ v  # ID(q, 0, v) is M v: the m-part
        x[nq:] = v
        plant.SetPositionsAndVelocities(context, x)
        coriolis = plant.CalcInverseDynamics(context, np.zeros(nv), forces)
        vdot = np.zeros(nv)
        vdot[arm] = ddq[k]
        vdot[free] = -np.linalg.solve(M_ff, M[np.ix_(free, arm)] @ ddq[k]
                                      + coriolis[free])
        tau_b[k] = plant.CalcInverseDynamics(context, vdot, forces)
    out = []
    zero = actuation.free_base_coordinates
    for tau in (tau_m, tau_b):
        wrench = robot.BaseWrenchAboutCm(tau[:, base].T, np.eye(3)).T
        wrench[:, zero] = 0.0  # eliminated: zero to rounding by construction
        out.append(np.hstack([wrench, tau[:, arm]]))
    if all(actuation.free_base):  # free floating: no momentum anywhere
        momentum[:] = 0.0
    return ModeForces(out[0], out[1], base_velocity, momentum)


def CalcModePathDynamics(robot, kinematics, actuation,
                         motor_torque_Nm: Optional[float] = None):
    """The `spacebot.dynamics.rows.PathDynamics` of a free or wheels
    actuation: the motors' rows, with wheels the wheels' torque rows and
    momentum bounds, and the joints' speed bounds; no jet rows."""
    CheckPositiveLimit("limits", "motor_torque_Nm", motor_torque_Nm)
    N, na = len(kinematics.s), robot.num_arm_joints
    modal = CalcModeForces(robot, kinematics, actuation)
    parts = [MotorRows(robot, kinematics.dq, motor_torque_Nm)]
    bounds = [JointSpeedBounds(robot, kinematics.dq)]
    wheel_h = np.zeros((N, 0))
    wheel_bounds = ()
    if actuation.uses_wheels:
        wheels = RequireWheels(robot)
        parts.insert(0, WheelRows(wheels, N, na))
        wheel_h = WheelMomentumPerSpeed(wheels, modal.angular_momentum)
        bounds.append(WheelMomentumBounds(wheels, wheel_h))
        wheel_bounds = tuple(bounds[-1].names)
    rows = StackRows(parts)
    speed = SpeedBounds(np.hstack([b.v_max for b in bounds]),
                        [n for b in bounds for n in b.names])
    return ModePathDynamics(
        s=kinematics.s, m=modal.forces_m @ rows.G.T, b=modal.forces_b @ rows.G.T,
        lower=rows.lower, upper=rows.upper, lower_slope=rows.lower_slope,
        upper_slope=rows.upper_slope, limit_names=list(rows.names),
        speed_bounds=speed, kinematics=kinematics, forces_m=modal.forces_m,
        forces_b=modal.forces_b, force_rows=rows, num_jet_rows=0, jets=robot.jets,
        jet_facets=None, system_file=robot.system_file,
        model_signature=ModelSignature.Of(robot), actuation=actuation,
        base_velocity=modal.base_velocity, wheel_momentum_per_speed=wheel_h,
        wheel_bound_names=wheel_bounds,
    )


def BaseMotionAlongPath(s: np.ndarray, base_velocity: np.ndarray):
    """The base's pose along S from its velocity per unit S' (N, 6) [w; v_Bo]
    in B: R_WB (N, 3, 3) and p_WBo (N, 3) [m], starting at the identity.

    The pose depends on the path only, not on its timing (zero momentum).
    On each interval the body rates are the mean of its ends' (second order
    in the grid spacing), the rotation exact for them.
    """
    from pydrake.common.eigen_geometry import AngleAxis
    from pydrake.math import RotationMatrix

    def rotation(theta):
        angle = np.linalg.norm(theta)
        if angle == 0:
            return np.eye(3)
        return RotationMatrix(AngleAxis(angle, theta / angle)).matrix()

    N = len(s)
    R = np.empty((N, 3, 3))
    p = np.zeros((N, 3))
    R[0] = np.eye(3)
    for k in range(N - 1):
        mean = 0.5 * (base_velocity[k] + base_velocity[k + 1]) * (s[k + 1] - s[k])
        p[k + 1] = p[k] + R[k] @ rotation(0.5 * mean[:3]) @ mean[3:]
        R[k + 1] = R[k] @ rotation(mean[:3])
    return R, p


def ModeSummary(plan, actuation) -> dict:
    """The actuation's entries of a plan's summary: mode, and with wheels the
    peak torque [N m] and stored momentum [N m s] of every wheel."""
    dyn = plan.problem.dynamics
    out = {"mode": actuation.name}
    if actuation.uses_wheels:
        out["peak_wheel_torque_Nm"] = PeakWheelTorques(plan).tolist()
        out["peak_wheel_momentum_Nms"] = (
            np.abs(dyn.wheel_momentum_per_speed) * plan.sdot[:, None]).max(axis=0).tolist()
    return out


def PeakWheelTorques(plan) -> np.ndarray:
    """The largest |tau| of every wheel (nw,) [N m] on both sides of every
    grid point."""
    values, _ = plan.IntervalForces()
    wheels = plan.problem.robot.wheels
    tau = wheels.TorquesFromMoment(values[:, [0, 3], :3])
    return np.abs(tau).max(axis=(0, 1))
