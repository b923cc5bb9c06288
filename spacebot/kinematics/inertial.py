"""The arm's motion along a path fixed in space (the frame of the
spacecraft's start pose) while the base moves with zero momentum (free
floating, or translating on reaction wheels): the translational Generalized
Jacobian of Umetani & Yoshida, integrated along S.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from spacebot.core.errors import ConfigError, SingularityError
from spacebot.kinematics.common import PathKinematics
from spacebot.kinematics.solve import SolvePathKinematics
from spacebot.path.orientation import PosePath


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

    def __init__(self, robot, path, actuation, tolerance):
        from pydrake.multibody.tree import JacobianWrtVariable

        self.robot, self.path, self.actuation, self.tol = robot, path, actuation, tolerance
        self.plant = robot.plant
        self.context = self.plant.CreateDefaultContext()
        self.na = robot.num_arm_joints
        base = robot.base_v_start + np.arange(6)
        self.base = base
        self.free = base[actuation.free_base_coordinates]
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
                f"mode {self.actuation}: the inertial path passes a dynamic singularity "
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
            raise SingularityError(f"mode {self.actuation}: the inertial path could not be "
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
                                actuation, singularity_tolerance: float = 1e-6
                                ) -> InertialPathKinematics:
    """The arm's motion along a path fixed in the frame of the spacecraft's
    start pose, in mode free or wheels (the base moves with zero momentum),
    at grid points s (N,).  The start is the inverse kinematics of P(0) on
    the elbow_sign branch; then the ODE of `_InertialPathOde` (DOP853, 1e-12).
    Raises SingularityError naming S at a dynamic singularity."""
    if not actuation.moves_base:
        raise ConfigError(f"frame: inertial needs mode free or wheels, got "
                          f"{actuation.name!r}")
    if path.space != "task":
        raise ConfigError("frame: inertial needs an end-effector path (line, arc, "
                          "spline), not a joint-space path")
    if isinstance(path, PosePath):
        raise ConfigError("frame: inertial takes a position path: an orientation "
                          "fixed in space is not supported (give the pose path in "
                          "the spacecraft frame, frame: base)")
    start = SolvePathKinematics(robot, path, np.array([0.0]), elbow_sign,
                                singularity_tolerance)
    ode = _InertialPathOde(robot, path, actuation, singularity_tolerance)
    ode.Solve(start.q[0])
    return ode.Evaluate(np.asarray(s, dtype=float))
