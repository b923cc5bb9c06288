"""The held base (the paper's mode): the required forces when the jets hold
the base still, and their rows.

Along a path the base is held still by the jets (v_base = 0, v'_base = 0), so
the generalized forces are Drake's floating-base inverse dynamics at
v = [0, q' S'] and v' = [0, q'' S'^2 + q' S''] (the paper's eq. 3).  Inverse
dynamics is linear in v' and, at fixed q, quadratic in v, so

    m = ID(q, v = 0, v' = [0, q'])          (the mass matrix times q')
    b = ID(q, v = [0, q'], v' = [0, q''])   (M q'' plus the Coriolis terms)

give the required generalized forces F = F_m S'' + F_b S'^2 exactly: the
wrench on the base about its centre of mass, in B, and the joint torques.
"""

from __future__ import annotations

from typing import Optional, Sequence

import numpy as np
from pydrake.multibody.tree import MultibodyForces

from spacebot.core.checks import CheckPositiveLimit
from spacebot.core.limits import JetRows, JointSpeedBounds, MotorRows, StackRows
from spacebot.dynamics.rows import ChooseJetFacets, PathDynamics
from spacebot.kinematics.common import PathKinematics
from spacebot.system.model import SpaceRobot
from spacebot.system.signature import ModelSignature


def CalcHeldPathDynamics(
    robot: SpaceRobot,
    kinematics: PathKinematics,
    jet_force_N: Optional[float] = None,
    motor_torque_Nm: Optional[float] = None,
    failed_jets: Sequence[str] = (),
    jet_facets: "Optional[np.ndarray] | str" = "choose",
    actuation=None,
) -> PathDynamics:
    """m*, b* and the limits of T* at the kinematics' grid points.

    actuation: the `spacebot.dynamics.actuation.HeldBase` these rows are for.

    jet_force_N, motor_torque_Nm: limits that replace every jet's and every
    motor's.  failed_jets: names of jets planned as giving no force (raises
    ConfigError for an unknown name or when the rest cannot hold the base).
    jet_facets: the jets' facet rows to keep (indices into `JetSet.Facets`),
    None for all, "choose" for `ChooseJetFacets` on this path.
    """
    plant = robot.plant
    N, na = len(kinematics.s), robot.num_arm_joints
    nq, nv = plant.num_positions(), plant.num_velocities()
    arm = robot.arm_v_indices
    # One state x = [q; v] per grid point, v = q' (the base at the identity
    # pose, at rest): T* = M(q) q' S'' + (M(q) q'' + c(q, q')) S'^2, so b* is
    # one inverse dynamics with vdot = q'' and m* = M(q) q' comes from the mass
    # matrix at the same state (no second state change: measured 30 % faster
    # than two inverse dynamics at two states).
    terms = kinematics.PlantTerms(plant)
    if terms is not None:
        # The IK's passes left M(q) and ID(q, q', 0): ID is affine in vdot.
        M, tau_v = terms
        tau_b = np.einsum("kij,kj->ki", M[:, :, arm], kinematics.ddq) + tau_v
    else:
        context, forces = plant.CreateDefaultContext(), MultibodyForces(plant)
        x = np.concatenate([robot.FullPositions(np.zeros(na)), np.zeros(nv)])
        states = np.tile(x, (N, 1))
        states[:, nq + arm] = kinematics.dq
        states[:, robot.arm_q_indices] = kinematics.q
        vdots = np.zeros((N, nv))
        vdots[:, arm] = kinematics.ddq
        tau_b = np.empty((N, nv))
        M = np.empty((N, nv, nv))
        SetState = plant.SetPositionsAndVelocities
        InverseDynamics = plant.CalcInverseDynamics
        MassMatrix = plant.CalcMassMatrix
        for k in range(N):
            SetState(context, states[k])
            tau_b[k] = InverseDynamics(context, vdots[k], forces)
            M[k] = MassMatrix(context)
    dq = kinematics.dq
    M_arm = M[:, :, arm]
    tau_m = np.einsum("kij,kj->ki", M_arm, dq)
    base = slice(robot.base_v_start, robot.base_v_start + 6)
    forces = []
    for tau in (tau_m, tau_b):
        # Base rows (N, 6) -> wrench [M; F] about Bcm in B (6, N); then the arm.
        wrench = robot.BaseWrenchAboutCm(tau[:, base].T, np.eye(3))
        forces.append(np.hstack([wrench.T, tau[:, arm]]))
    for name, value in (("jet_force_N", jet_force_N), ("motor_torque_Nm", motor_torque_Nm)):
        CheckPositiveLimit("limits", name, value)
    jets = robot.jets.WithFailed(failed_jets).WithForceLimit(jet_force_N)
    # Every actuator's rows on F; a new actuator adds its rows here.
    if isinstance(jet_facets, str):
        jet_facets = ChooseJetFacets(jets, forces[0][:, :6], forces[1][:, :6])
    jet_rows = JetRows(jets, N, na, jet_facets)
    rows = StackRows([
        jet_rows,
        MotorRows(robot, kinematics.dq, motor_torque_Nm),
    ])
    return PathDynamics(
        s=kinematics.s,
        m=forces[0] @ rows.G.T,
        b=forces[1] @ rows.G.T,
        lower=rows.lower,
        upper=rows.upper,
        lower_slope=rows.lower_slope,
        upper_slope=rows.upper_slope,
        limit_names=list(rows.names),
        speed_bounds=JointSpeedBounds(robot, kinematics.dq),
        kinematics=kinematics,
        forces_m=forces[0],
        forces_b=forces[1],
        force_rows=rows,
        num_jet_rows=jet_rows.num_rows,
        jets=jets,
        jet_facets=jet_facets,
        system_file=robot.system_file,
        model_signature=ModelSignature.Of(robot),
        actuation=actuation,
    )


