"""What every inverse kinematics of the arm shares: the joint motion along a
path (`PathKinematics`), one reusable context for forward kinematics and
Jacobians (`ArmKinematics`), the end effector's motion at given joint angles,
and the rule that picks the compiled terms over Drake's calls.

The base is held at the identity pose, so the world frame W coincides with
the spacecraft frame B and task paths (p_BE) are world positions.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable

from spacebot.system.model import SpaceRobot

DEFAULT_SINGULARITY_TOLERANCE = 1e-2
"""Distance [m] of the wrist from the roll axis, and |sin phi6|, below which
a path point counts as singular (and the smallest singular value of J [m/rad]
for the Newton solver)."""


# Grid points from which the path kinematics take the compiled terms
# (`CompiledTerms`) instead of Drake's calls at each point.
COMPILED_TERMS_MIN_POINTS = 64


def CompiledTerms(robot: SpaceRobot, num_points: int, which: str = "arm_terms"):
    """robot's compiled terms (`SpaceRobot.arm_terms`, or `.pose_terms` for
    the pose-path IK) for a grid of num_points, or None: Drake's calls.

    Compiling costs 45-95 ms once per model and process (some 3000 points of
    Drake's calls), so it pays over the calls a process makes (a sweep, a
    sizing, a campaign), not on one short grid: below
    COMPILED_TERMS_MIN_POINTS, Drake's calls.  The rule depends on N alone,
    so a call always takes one route."""
    if num_points < COMPILED_TERMS_MIN_POINTS:
        return None
    return getattr(robot, which)


@dataclasses.dataclass
class PathKinematics:
    """Joint motion along a path at grid points S (N,).

    q, dq, ddq: joint angles [rad] and their derivatives with respect to S, each
    (N, na).  p_BE: the end effector by forward kinematics (N, 3) [m].
    """

    s: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    p_BE: np.ndarray
    # Computed on the way by the Cartesian IK (its loops set each grid point's
    # state anyway), for `spacebot.dynamics.held.CalcHeldPathDynamics`: the mass matrix
    # M(q) (N, nv, nv) and the velocity forces ID(q, v = q', vdot = 0) (N, nv)
    # of `plant` (the base at the identity pose, at rest); else None.
    mass_matrix: np.ndarray | None = None
    velocity_forces: np.ndarray | None = None
    plant: object = None

    def __getstate__(self):
        # A pickled copy (a worker's job) leaves the plant and its terms
        # behind: Drake's plant does not pickle, and the copy's dynamics
        # compute them again.
        state = dict(self.__dict__)
        state.update(mass_matrix=None, velocity_forces=None, plant=None)
        return state

    def PlantTerms(self, plant):
        """(M, ID(q, q', 0)) when they were computed for this plant, else None."""
        if self.plant is plant and self.mass_matrix is not None:
            return self.mass_matrix, self.velocity_forces
        return None


class ArmKinematics:
    """One reusable context for the arm's forward kinematics and Jacobians."""

    def __init__(self, robot: SpaceRobot):
        self.robot = robot
        self.plant = robot.plant
        self.context = self.plant.CreateDefaultContext()
        self.frame_W = self.plant.world_frame()
        self.frame_E = robot.end_effector_frame
        self.cols = robot.arm_v_indices

    def set(self, q_arm, v_arm=None):
        self.plant.SetPositions(self.context, self.robot.FullPositions(q_arm))
        if v_arm is not None:
            self.plant.SetVelocities(self.context, self.robot.FullVelocities(v_arm))

    def position(self):
        return self.plant.CalcPointsPositions(
            self.context, self.frame_E, np.zeros(3), self.frame_W
        )[:, 0]

    def jacobian(self):
        J = self.plant.CalcJacobianTranslationalVelocity(
            self.context, JacobianWrtVariable.kV, self.frame_E, np.zeros(3),
            self.frame_W, self.frame_W,
        )
        return J[:, self.cols]

    def bias(self):
        return self.plant.CalcBiasTranslationalAcceleration(
            self.context, JacobianWrtVariable.kV, self.frame_E, np.zeros(3),
            self.frame_W, self.frame_W,
        )[:, 0]

    def frame_origin(self, frame):
        return self.plant.CalcPointsPositions(
            self.context, frame, np.zeros(3), self.frame_W
        )[:, 0]


def CalcEndEffectorMotion(
    robot: SpaceRobot,
    q: np.ndarray,
    qdot: np.ndarray | None = None,
    qddot: np.ndarray | None = None,
):
    """The end effector's motion at arm angles q (M, na) [rad] of robot's arm,
    base at rest at the identity pose (W = B).

    Returns p_BE (M, 3) [m] and, when the rates qdot (M, na) [rad/s] and
    qddot (M, na) [rad/s^2] are given, its velocity J q' (M, 3) [m/s] and
    acceleration J q'' + J'q' (M, 3) [m/s^2] (else None, None).
    """
    kin = ArmKinematics(robot)
    p = np.empty((len(q), 3))
    pdot = np.empty_like(p) if qdot is not None else None
    pddot = np.empty_like(p) if qdot is not None else None
    for k in range(len(q)):
        kin.set(q[k], None if qdot is None else qdot[k])
        p[k] = kin.position()
        if qdot is not None:
            J = kin.jacobian()
            pdot[k] = J @ qdot[k]
            pddot[k] = J @ qddot[k] + kin.bias()
    return p, pdot, pddot


