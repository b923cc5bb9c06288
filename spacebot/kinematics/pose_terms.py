"""The end effector's pose along a pose path: its pose, spatial Jacobian and
bias at joint angles (one reusable context, or the compiled terms), the
path's targets at S, and the pose error between them."""

from __future__ import annotations

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable

from spacebot.kinematics.common import ArmKinematics, CompiledTerms
from spacebot.path.orientation import PosePath
from spacebot.path.rotations import RotationVector
from spacebot.system.model import SpaceRobot, contiguous_index


class PoseKinematics(ArmKinematics):
    """One context for the end effector's pose, spatial Jacobian and bias."""

    def __init__(self, robot: SpaceRobot):
        super().__init__(robot)
        self.q_full = robot.FullPositions(np.zeros(robot.num_arm_joints))
        self.q_at = contiguous_index(robot.arm_q_indices)
        self.cols = contiguous_index(robot.arm_v_indices)
        nq = self.plant.num_positions()
        self.x = np.concatenate([self.q_full, np.zeros(self.plant.num_velocities())])
        self.v_at = contiguous_index(nq + robot.arm_v_indices)
        base = slice(robot.base_v_start, robot.base_v_start + 6)
        self.base = base
        # Joint rates -> jet forces of the base reaction (the "reaction" map).
        T = robot.BaseWrenchAboutCm(np.eye(6), np.eye(3))
        self.jets_of_base = robot.allocation_pseudo_inverse @ T

    def poses_and_jacobians(self, q: np.ndarray):
        """p_WE (N, 3), R_WE (N, 3, 3) and J (N, 6, na) at arm angles q (N, na)."""
        terms = CompiledTerms(self.robot, len(q), "pose_terms")
        if terms is not None:
            return terms.Poses(q)
        plant, context, q_full = self.plant, self.context, self.q_full
        N = len(q)
        X = np.empty((N, 4, 4))
        J = np.empty((N, 6, self.robot.num_arm_joints))
        origin = np.zeros(3)
        wrt = JacobianWrtVariable.kV
        frame_W, frame_E, q_at, cols = self.frame_W, self.frame_E, self.q_at, self.cols
        SetPositions = plant.SetPositions
        Pose = plant.CalcRelativeTransform
        Jacobian = plant.CalcJacobianSpatialVelocity
        for k in range(N):
            q_full[q_at] = q[k]
            SetPositions(context, q_full)
            X[k] = Pose(context, frame_W, frame_E).GetAsMatrix4()
            J[k] = Jacobian(context, wrt, frame_E, origin, frame_W, frame_W)[:, cols]
        return X[:, :3, 3], X[:, :3, :3], J

    def biases(self, q: np.ndarray, v: np.ndarray, dynamics: bool = True):
        """The spatial bias acceleration J'v (N, 6) [w'; a] at q, v (N, na),
        and at the same states (the base at the identity pose, at rest) the
        mass matrix M(q) (N, nv, nv) and the inverse dynamics at vdot = 0
        (N, nv), for `spacebot.dynamics.held.CalcHeldPathDynamics` (with dynamics
        False: None, None, for the track's knots, which only need J'v)."""
        plant, context, x = self.plant, self.context, self.x
        N, nv = len(q), plant.num_velocities()
        # J'v in one pass of the compiled terms where they apply; M and the
        # bias term stay Drake's calls (their trees are too big to compile
        # for these arms).
        terms = CompiledTerms(self.robot, N, "pose_terms")
        out = terms.SpatialBias(q, v) if terms is not None else np.empty((N, 6))
        if terms is not None and not dynamics:
            return out, None, None
        M, tau = (np.empty((N, nv, nv)), np.empty((N, nv))) if dynamics else (None, None)
        origin = np.zeros(3)
        wrt = JacobianWrtVariable.kV
        frame_W, frame_E, q_at, v_at = self.frame_W, self.frame_E, self.q_at, self.v_at
        SetState = plant.SetPositionsAndVelocities
        Bias = plant.CalcBiasSpatialAcceleration
        # With no applied forces the inverse dynamics at vdot = 0 is Drake's
        # bias term C(q, v) v: the same numbers, a cheaper call.
        MassMatrix, BiasTerm = plant.CalcMassMatrix, plant.CalcBiasTerm
        for k in range(N):
            x[q_at] = q[k]
            x[v_at] = v[k]
            SetState(context, x)
            if terms is None:
                out[k] = Bias(context, wrt, frame_E, origin, frame_W, frame_W).get_coeffs()
            if dynamics:
                M[k] = MassMatrix(context)
                tau[k] = BiasTerm(context)
        return out, M, tau

    def jacobian_at(self, q_arm: np.ndarray, reaction: bool = False):
        """J (6, na) at one posture q_arm (na,) and, with reaction, there the
        reaction map G (nj, na): joint rates (per unit S) -> the jet forces
        holding the base against the arm's acceleration q' S'' (the m rows'
        base part), from the same context (one SetPositions: the track's
        midpoint rule asks for both at 256 single postures)."""
        self.q_full[self.q_at] = q_arm
        plant, context = self.plant, self.context
        plant.SetPositions(context, self.q_full)
        J = plant.CalcJacobianSpatialVelocity(
            context, JacobianWrtVariable.kV, self.frame_E, np.zeros(3), self.frame_W,
            self.frame_W)[:, self.cols]
        if not reaction:
            return J, None
        M = plant.CalcMassMatrix(context)
        return J, self.jets_of_base @ M[self.base, self.cols]


def TaskTargets(path: PosePath, s: np.ndarray):
    """The pose (p (N, 3), R (N, 3, 3)), x' (N, 6) and x'' (N, 6) at S."""
    points = path.Evaluate(s)
    R, w, dw = path.EvaluateOrientation(s)
    return (points.p, R, np.hstack([w, points.dp]), np.hstack([dw, points.ddp]))


def PoseErrorVector(p_des, R_des, p, R) -> np.ndarray:
    """[log(R_des R^T); p_des - p] (N, 6): the spatial step to the target."""
    return np.hstack([RotationVector(R_des @ np.transpose(R, (0, 2, 1))), p_des - p])


def PoseOf(robot: SpaceRobot, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The end effector's pose p_BE (M, 3) [m], R_BE (M, 3, 3) at arm angles q
    (M, na), base at the identity (forward kinematics)."""
    p, R, _ = PoseKinematics(robot).poses_and_jacobians(np.atleast_2d(q))
    return p, R


def PoseErrors(robot: SpaceRobot, path: PosePath, s: np.ndarray, q: np.ndarray):
    """The end effector's distance from the path's pose at S (M,) with arm
    angles q (M, na): position (M,) [m] and rotation angle (M,) [rad]."""
    p_des, R_des, _, _ = TaskTargets(path, s)
    p, R = PoseOf(robot, q)
    e = PoseErrorVector(p_des, R_des, p, R)
    return np.linalg.norm(e[:, 3:], axis=1), np.linalg.norm(e[:, :3], axis=1)
