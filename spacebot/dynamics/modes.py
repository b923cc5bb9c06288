"""Actuation modes: which generalized forces the actuators must supply.

`held` (the paper's): the jets hold the base still; the required forces are
the base wrench and the joint torques (`spacebot.dynamics.path_dynamics`).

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

from spacebot.core.errors import ConfigError, SingularityError
from spacebot.kinematics.position import PathKinematics, SolvePathKinematics
from spacebot.core.limits import JointSpeedBounds, MotorRows, SpeedBounds, StackRows
from spacebot.config.schema import MODES, check_positive_limit
from spacebot.system.wheels import (
    RequireWheels,
    WheelMomentumBounds,
    WheelMomentumPerSpeed,
    WheelRows,
)

HELD, FREE, WHEELS = MODES


@dataclasses.dataclass
class ModeForces:
    """The required forces of a mode along a path of N grid points.

    forces_m, forces_b: (N, 6 + na) as `spacebot.dynamics.path_dynamics.PathDynamics`'s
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


def FreeBaseCoordinates(mode: str) -> np.ndarray:
    """Which of the base's six velocities ([w; v]) move freely (6,) bool."""
    if mode == FREE:
        return np.ones(6, dtype=bool)
    if mode == WHEELS:
        return np.array([False] * 3 + [True] * 3)
    if mode == HELD:
        return np.zeros(6, dtype=bool)
    raise ConfigError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")


def CalcModeForces(robot, kinematics, mode: str,
                   singularity_tolerance: float = 1e-9) -> ModeForces:
    """The required forces and base motion of mode at the kinematics' grid
    (see the module docstring).  Raises SingularityError naming S where the
    free base block of the mass matrix loses rank (a dynamic singularity)."""
    plant = robot.plant
    context = plant.CreateDefaultContext()
    forces = MultibodyForces(plant)
    nq, nv = plant.num_positions(), plant.num_velocities()
    N, na = len(kinematics.s), robot.num_arm_joints
    base = robot.base_v_start + np.arange(6)
    free = base[FreeBaseCoordinates(mode)]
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
                    f"mode {mode}: the base's mass matrix loses rank at S = "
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
    zero = FreeBaseCoordinates(mode)
    for tau in (tau_m, tau_b):
        wrench = robot.BaseWrenchAboutCm(tau[:, base].T, np.eye(3)).T
        wrench[:, zero] = 0.0  # eliminated: zero to rounding by construction
        out.append(np.hstack([wrench, tau[:, arm]]))
    if mode == FREE:
        momentum[:] = 0.0
    return ModeForces(out[0], out[1], base_velocity, momentum)


def CalcModePathDynamics(robot, kinematics, mode: str,
                         motor_torque_Nm: Optional[float] = None):
    """The `spacebot.dynamics.path_dynamics.PathDynamics` of a free or wheels mode: the
    motors' rows, in wheels mode the wheels' torque rows and momentum
    bounds, and the joints' speed bounds; no jet rows."""
    from spacebot.dynamics.path_dynamics import ModePathDynamics, model_signature

    check_positive_limit("limits", "motor_torque_Nm", motor_torque_Nm)
    N, na = len(kinematics.s), robot.num_arm_joints
    modal = CalcModeForces(robot, kinematics, mode)
    parts = [MotorRows(robot, kinematics.dq, motor_torque_Nm)]
    bounds = [JointSpeedBounds(robot, kinematics.dq)]
    wheel_h = np.zeros((N, 0))
    wheel_bounds = ()
    if mode == WHEELS:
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
        model_signature=model_signature(robot), mode=mode,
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


def ModeSummary(plan) -> dict:
    """The mode's entries of a plan's summary: mode, and in wheels mode the
    peak torque [N m] and stored momentum [N m s] of every wheel."""
    dyn = plan.problem.dynamics
    mode = dyn.mode
    out = {"mode": mode}
    if mode == WHEELS:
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


@dataclasses.dataclass
class InertialPathKinematics(PathKinematics):
    """q(S), q'(S), q''(S) of a path fixed in space (the frame of the
    spacecraft's start pose), with the base's pose along it.

    R_WB: (N, 3, 3); p_WBo: (N, 3) [m].  `At` evaluates the same solution
    at any S (its dense output: the ODE is solved once).
    """

    R_WB: np.ndarray = None
    p_WBo: np.ndarray = None
    ode: object = None

    def At(self, s) -> "InertialPathKinematics":
        """The kinematics at path coordinates s (M,) of the same solution."""
        return self.ode.Evaluate(np.asarray(s, dtype=float))


class _InertialPathOde:
    """dy/dS for y = [q (na), R_WB (9), p_WBo (3)] along an inertial path:
    the end effector's velocity R J*(q) q' = P'(S), J* = J_E,base J_b + J_E,arm
    the translational Generalized Jacobian (at the base's pose), so
    q' = J*^-1 R^T P'(S); the base turns at R' = R [J_b,w q']x and moves at
    p' = R J_b,v q'."""

    def __init__(self, robot, path, mode, tolerance):
        from pydrake.multibody.tree import JacobianWrtVariable

        self.robot, self.path, self.mode, self.tol = robot, path, mode, tolerance
        self.plant = robot.plant
        self.context = self.plant.CreateDefaultContext()
        self.na = robot.num_arm_joints
        base = robot.base_v_start + np.arange(6)
        self.base = base
        self.free = base[FreeBaseCoordinates(mode)]
        self.wrt = JacobianWrtVariable.kV
        self.q_full = robot.FullPositions(np.zeros(self.na))

    def JStar(self, q):
        """J* (3, na) and J_b (6, na) at arm angles q (base at the identity)."""
        robot, plant = self.robot, self.plant
        self.q_full[robot.arm_q_indices] = q
        plant.SetPositions(self.context, self.q_full)
        M = plant.CalcMassMatrix(self.context)
        arm, free = robot.arm_v_indices, self.free
        J_b = np.zeros((plant.num_velocities(), self.na))
        J_b[free] = -np.linalg.solve(M[np.ix_(free, free)], M[np.ix_(free, arm)])
        J_b[arm] = np.eye(self.na)
        J_E = plant.CalcJacobianTranslationalVelocity(
            self.context, self.wrt, robot.end_effector_frame, np.zeros(3),
            plant.world_frame(), plant.world_frame())
        return J_E @ J_b, J_b[self.base]

    def __call__(self, s, y):
        na = self.na
        q, R = y[:na], y[na:na + 9].reshape(3, 3)
        J, J_b = self.JStar(q)
        sv = np.linalg.svd(J, compute_uv=False)
        if sv[-1] < self.tol * max(sv[0], 1.0):
            raise SingularityError(
                f"mode {self.mode}: the inertial path passes a dynamic singularity "
                f"at S = {float(s):.6g} (the Generalized Jacobian loses rank: "
                f"smallest singular value {sv[-1]:.3g})")
        dP = self.path.Evaluate(np.array([float(np.clip(s, 0.0, self.path.length))])).dp[0]
        dq = np.linalg.solve(J, R.T @ dP)
        w, v = J_b[:3] @ dq, J_b[3:] @ dq
        W = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
        return np.concatenate([dq, (R @ W).ravel(), R @ v])

    def Solve(self, q0):
        from scipy.integrate import solve_ivp

        y0 = np.concatenate([q0, np.eye(3).ravel(), np.zeros(3)])
        self.solution = solve_ivp(self, (0.0, self.path.length), y0, method="DOP853",
                                  rtol=1e-12, atol=1e-12, dense_output=True)
        if not self.solution.success:
            raise SingularityError(f"mode {self.mode}: the inertial path could not be "
                                   f"followed: {self.solution.message}")

    def Evaluate(self, s) -> InertialPathKinematics:
        """Kinematics at s (M,): q from the dense output, q' from the ODE, q''
        its central difference along the flow (step 1e-5 m: truncation
        ~1e-10, rounding ~1e-11 relative)."""
        na, h = self.na, 1e-5
        Y = self.solution.sol(np.clip(s, 0.0, self.path.length)).T
        q = Y[:, :na]
        dq, ddq = np.empty_like(q), np.empty_like(q)
        p_BE = np.empty((len(s), 3))
        for k, (sk, y) in enumerate(zip(s, Y)):
            f = self(sk, y)
            dq[k] = f[:na]
            ddq[k] = (self(sk + h, y + h * f)[:na] - self(sk - h, y - h * f)[:na]) / (2 * h)
            self.q_full[self.robot.arm_q_indices] = q[k]
            self.plant.SetPositions(self.context, self.q_full)
            p_BE[k] = self.plant.CalcPointsPositions(
                self.context, self.robot.end_effector_frame, np.zeros(3),
                self.plant.world_frame())[:, 0]
        return InertialPathKinematics(
            s=np.asarray(s, dtype=float), q=q, dq=dq, ddq=ddq, p_BE=p_BE,
            R_WB=Y[:, na:na + 9].reshape(-1, 3, 3), p_WBo=Y[:, na + 9:], ode=self)


def SolveInertialPathKinematics(robot, path, s: np.ndarray, elbow_sign: int,
                                mode: str, singularity_tolerance: float = 1e-6
                                ) -> InertialPathKinematics:
    """The arm's motion along a path fixed in the frame of the spacecraft's
    start pose, in mode free or wheels (the base moves with zero momentum),
    at grid points s (N,).  The start is the inverse kinematics of P(0) on
    the elbow_sign branch; then the ODE of `_InertialPathOde` (DOP853, 1e-12).
    Raises SingularityError naming S at a dynamic singularity."""
    if mode not in (FREE, WHEELS):
        raise ConfigError(f"frame: inertial needs mode free or wheels, got {mode!r}")
    if path.space != "task":
        raise ConfigError("frame: inertial needs an end-effector path (line, arc, "
                          "spline), not a joint-space path")
    from spacebot.path.orientation import PosePath

    if isinstance(path, PosePath):
        raise ConfigError("frame: inertial takes a position path: an orientation "
                          "fixed in space is not supported (give the pose path in "
                          "the spacecraft frame, frame: base)")
    start = SolvePathKinematics(robot, path, np.array([0.0]), elbow_sign,
                                singularity_tolerance)
    ode = _InertialPathOde(robot, path, mode, singularity_tolerance)
    ode.Solve(start.q[0])
    return ode.Evaluate(np.asarray(s, dtype=float))
