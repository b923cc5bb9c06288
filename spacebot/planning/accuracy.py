"""How accurate a plan is: its discretisation error, predicted, and a grid
refined until the prediction meets a target.

A plan fixes S(t) exactly (S'' constant on every interval) and feeds forward
the actuators' commands as piecewise cubics in time through the exact
required forces at four samples of every interval (`spacebot.planning.
feedforward`).  Between those samples the commands miss the forces the motion
needs; where q(S) bends sharply (near a singular configuration, at full
stretch, near the roll axis) they miss by much more than on ordinary paths,
and the base, held by nothing but the feedforward, drifts.

`PredictAccuracy` measures that miss and what it does, without simulating:

1. the defect dtau(t) = (what the feedforward plays) - (the generalized
   forces the planned motion needs), at r = 1/6, 1/2, 5/6 of every interval
   (the commands are exact at r = 0, 1/3, 2/3, 1), the jets' forces through
   their allocation, so a layout's straight-line pieces are measured too;
2. its mean over each interval by Simpson's rule on those seven points;
3. the response of the floating system to it, to first order: the
   generalized acceleration error M(q)^-1 dtau, constant over the interval,
   integrated twice along the plan's time: the base's displacement (its
   centre of mass) and rotation, and the end effector's displacement
   (base motion plus J_arm dq).

It is the linear part of what an exact simulation of the feedforward would
show (the terms it leaves out are second order in the defect, or the
integrator's own error).  `PlanToAccuracy` plans, predicts, splits the
intervals whose defect contributes most (to the fourth root of their share,
assuming second-order convergence, which the end of a path at rest near a
singular configuration shows), re-plans on the refined grid, and repeats.

The prediction covers the held base (the jets fly); with the jets off
(free-floating, wheels) it is not made (None).
"""

from __future__ import annotations

import dataclasses
import logging
from typing import Optional

import numpy as np
from pydrake.multibody.tree import MultibodyForces

from spacebot.core.errors import ConfigError
from spacebot.kinematics.common import ArmKinematics, CompiledTerms
from spacebot.kinematics.pose_terms import PoseKinematics

_logger = logging.getLogger(__name__)

SAMPLE_FRACTION = 0.5
"""Where inside every interval the defect is measured (normalised time)."""

MEAN_OVER_MIDPOINT = -144.0 / 270.0
"""The defect's mean over an interval over its value at r = 1/2.  A cubic
through four equally spaced samples misses a smooth f by
-f/4! r (r - 1/3) (r - 2/3) (r - 1): 1/144 of -f/4! at r = 1/2,
-1/270 of it on average.  (Checked on the last interval of a path ending at
rest at 99 % stretch, the worst case seen: 23 samples give a mean within
1 % of this rule's.)"""

HOLD_S = 0.5
"""The time after the plan [s] over which the errors are predicted (the arm
at rest, the feedforward zero, the velocity errors left drifting): the
simulation's default hold (`spacebot.simulation.options.SimulationOptions`)."""

FEEDBACK_ABOVE = 0.005
"""Above this fraction of the target, the open-loop prediction (the defect's
acceleration integrated on its own) is redone with the linearized dynamics:
there the arm's own error changes the forces on the base (on the campaign's
worst seed the open loop says 3.7e-7 m, the linearized dynamics 5.9e-6 m, the
simulation 5.5e-6 m; on the 7-DOF pose task the tool 9.4e-8, 1.0e-6 and
9.7e-7 m).  The reference task's open loop, 0.1 % of the base's target and
0.2 % of the path's, stays below it (and costs nothing more)."""

CONVERGENCE_ORDER = 2.0
"""The order in the interval length assumed when an interval is split."""


@dataclasses.dataclass(frozen=True)
class AccuracyTarget:
    """What a plan refined to accuracy must meet, predicted: base_drift_m
    [m] (the base's centre of mass), path_error_m [m] (the end effector)."""

    base_drift_m: float = 1e-6
    path_error_m: float = 1e-5
    max_rounds: int = 4
    max_grid_points: int = 40000


@dataclasses.dataclass
class PlanAccuracy:
    """A plan's predicted discretisation error (`PredictAccuracy`).

    base_drift_m, base_rotation_rad, path_error_m: the largest predicted
    base displacement [m], rotation [rad] and end-effector displacement [m]
    over the plan.  share: (N-1,) each interval's contribution to the final
    base drift and path error [m] (what `PlanToAccuracy` refines by).
    """

    base_drift_m: float
    base_rotation_rad: float
    path_error_m: float
    share: np.ndarray = dataclasses.field(repr=False)
    # True when the prediction took in the dynamics' response to the errors.
    feedback: bool = False

    def Meets(self, target: AccuracyTarget) -> bool:
        return (self.base_drift_m <= target.base_drift_m
                and self.path_error_m <= target.path_error_m)


def _arm_terms(robot, q: np.ndarray, kinematics):
    """The end effector's translational Jacobian in the arm's columns
    (N, 3, na) and the mass matrix (N, nv, nv) at arm angles q (N, na)."""
    terms = CompiledTerms(robot, len(q))
    if terms is not None and robot.num_arm_joints == 3:
        _, J, M = terms.Positions(q)
        return J, M
    if robot.num_arm_joints in (6, 7):
        J = PoseKinematics(robot).poses_and_jacobians(q)[2][:, 3:]
    else:
        kin = ArmKinematics(robot)
        J = np.empty((len(q), 3, robot.num_arm_joints))
        for k in range(len(q)):
            kin.set(q[k])
            J[k] = kin.jacobian()
    M = kinematics.PlantTerms(robot.plant)
    if M is not None:
        return J, M[0]
    plant = robot.plant
    context = plant.CreateDefaultContext()
    x = robot.FullPositions(np.zeros(robot.num_arm_joints))
    M = np.empty((len(q), plant.num_velocities(), plant.num_velocities()))
    for k in range(len(q)):
        x[robot.arm_q_indices] = q[k]
        plant.SetPositions(context, x)
        M[k] = plant.CalcMassMatrix(context)
    return J, M


def PredictAccuracy(plan, hold_s: float = HOLD_S, feedback: Optional[bool] = None,
                    target: AccuracyTarget = AccuracyTarget()
                    ) -> Optional[PlanAccuracy]:
    """The predicted discretisation error of plan over the plan and hold_s
    [s] after it (see the module docstring), or None where it is not made
    (the jets off).  feedback: with the linearized dynamics' own response to
    the errors (`_LinearizedErrors`), None: where the open-loop prediction
    exceeds FEEDBACK_ABOVE of target, and for arms of more than three joints
    (on the shipped 6- and 7-DOF pose tasks the open loop says 2.4x and 10x
    less than the simulation).  Cached on the plan."""
    problem = plan.problem
    if problem is None:
        raise ConfigError("this plan has no problem attached (load it with one)")
    if not problem.actuation.uses_jets:
        return None
    key = ("accuracy", plan.sdot.tobytes(), plan.t.tobytes(), id(problem), hold_s,
           feedback, target)
    if key in plan._cache:
        return plan._cache[key]
    dyn, robot = problem.dynamics, problem.robot
    n = len(plan.s) - 1
    dt, a = np.diff(plan.t), plan.sddot
    tau = SAMPLE_FRACTION * dt
    s_in = np.minimum(plan.s[:-1] + plan.sdot[:-1] * tau + 0.5 * a * tau**2, plan.s[1:])
    sdot_in = np.maximum(plan.sdot[:-1] + a * tau, 0.0)
    inner = problem.DynamicsAt(s_in)
    needed = inner.forces_m * a[:, None] + inner.forces_b * (sdot_in**2)[:, None]
    played = plan.PlayedForcesAt(SAMPLE_FRACTION)  # (n, nF)
    mean = MEAN_OVER_MIDPOINT * (played - needed)
    # The defect as Drake's generalized forces.
    p_cm = robot.p_BBcm_B
    nv = robot.plant.num_velocities()
    base = robot.base_v_start + np.arange(6)
    gen = np.zeros((n, nv))
    gen[:, base] = robot.BaseGeneralizedForces(mean[:, :6].T).T
    gen[:, robot.arm_v_indices] = mean[:, 6:]
    q = dyn.kinematics.q
    J_arm, M = _arm_terms(robot, q, dyn.kinematics)
    acc = np.linalg.solve(M[:-1], gen[:, :, None])[:, :, 0]  # (n, nv)
    # Constant acceleration error on every interval, integrated twice.
    # The hold: one more "interval" of hold_s without a defect.
    steps = np.append(dt, hold_s)
    x = _OpenLoopErrors(np.vstack([acc, np.zeros((1, nv))]), steps)
    open_loop = _Errors(x, robot, dyn.kinematics.p_BE, J_arm)
    if feedback is None:  # the coupling matters where the open loop is not small
        feedback = (robot.num_arm_joints > 3
                    or open_loop[0] > FEEDBACK_ABOVE * target.base_drift_m
                    or open_loop[2] > FEEDBACK_ABOVE * target.path_error_m)
    if feedback:
        x = _LinearizedErrors(plan, gen, M, steps)
    drift_m, rotation_rad, tip_m = _Errors(x, robot, dyn.kinematics.p_BE, J_arm)
    # Each interval's share of the end's errors: its acceleration error acts
    # for the rest of the plan.
    remaining = (plan.t[-1] + hold_s - plan.t[:-1]) - 0.5 * dt
    lever = np.linalg.norm(acc[:, base[3:]], axis=1) + np.linalg.norm(
        acc[:, base[:3]], axis=1) * (np.linalg.norm(p_cm) + np.max(
            np.linalg.norm(dyn.kinematics.p_BE, axis=1)))
    arm = np.linalg.norm(np.einsum("kij,kj->ki", J_arm[:-1], acc[:, robot.arm_v_indices]),
                         axis=1)
    share = (lever + arm) * dt * remaining
    out = PlanAccuracy(base_drift_m=drift_m, base_rotation_rad=rotation_rad,
                       path_error_m=tip_m, share=share, feedback=bool(feedback))
    plan._cache[key] = out
    return out


def _OpenLoopErrors(acc: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """The generalized position errors (N + 1, nv) at the grid times and the
    hold's end of a constant acceleration error acc (N, nv) on each step
    (N,) [s], from rest."""
    v = np.zeros((len(steps) + 1, acc.shape[1]))
    x = np.zeros_like(v)
    v[1:] = np.cumsum(acc * steps[:, None], axis=0)
    x[1:] = np.cumsum(v[:-1] * steps[:, None] + 0.5 * acc * steps[:, None] ** 2, axis=0)
    return x


def _Errors(x: np.ndarray, robot, p_BE: np.ndarray, J_arm: np.ndarray):
    """(base drift [m], base rotation [rad], end-effector error [m]), the
    largest over the rows of generalized position errors x (N + 1, nv); the
    last row is the hold's end (the arm where the plan ends)."""
    base = robot.base_v_start + np.arange(6)
    theta, p_Bo = x[:, base[:3]], x[:, base[3:]]
    drift = p_Bo + np.cross(theta, robot.p_BBcm_B)
    p = np.vstack([p_BE, p_BE[-1:]])
    J = np.concatenate([J_arm, J_arm[-1:]])
    tip = p_Bo + np.cross(theta, p) + np.einsum("kij,kj->ki", J, x[:, robot.arm_v_indices])
    return (float(np.max(np.linalg.norm(drift, axis=1))),
            float(np.max(np.linalg.norm(theta, axis=1))),
            float(np.max(np.linalg.norm(tip, axis=1))))


# Finite-difference steps of the inverse dynamics' Jacobians [rad, rad/s].
_STEP = 1e-6
# Each interval's linearized step on 2^_HALVINGS trapezoidal substeps.
_HALVINGS = 3

JACOBIAN_SAMPLES = 250
"""At most this many intervals get the inverse dynamics' Jacobians of the
linearized prediction (finite differences, nq_arm + nv calls each); between
them they are linear in the interval's index."""


def _LinearizedErrors(plan, gen: np.ndarray, M: np.ndarray, steps: np.ndarray):
    """The generalized position errors (N + 1, nv) of the linearized
    dynamics along the plan,

        M(q) dv' = dtau - (d ID / dq) dx - (d ID / dv) dv,

    dtau (N-1, nv) the defect on each interval (`gen`), the coefficients at
    each interval's start (Drake's inverse dynamics, forward differences:
    the arm's angles; every velocity; zero gravity makes the base's pose
    drop out), stepped on each interval for its constant coefficients (the
    trapezoidal rule on 8 substeps), then the hold (arm at rest, no defect).  Written
    here: Drake's plant gives the inverse dynamics, not its linearization
    along a trajectory."""
    problem = plan.problem
    robot, kin = problem.robot, problem.dynamics.kinematics
    plant = robot.plant
    context = plant.CreateDefaultContext()
    forces = MultibodyForces(plant)
    nq, nv = plant.num_positions(), plant.num_velocities()
    arm_q, arm_v = robot.arm_q_indices, robot.arm_v_indices
    n = len(plan.s) - 1
    x0 = np.concatenate([robot.FullPositions(np.zeros(robot.num_arm_joints)),
                         np.zeros(nv)])
    shifts = [(v, i) for v, i in zip(arm_v, arm_q)] + [(nv + j, nq + j) for j in range(nv)]

    def jacobian(k):  # (d ID/dq, d ID/dv) at interval k's start (nv, 2 nv)
        state = x0.copy()
        state[arm_q] = kin.q[min(k, n)]
        vdot = np.zeros(nv)
        if k < n:  # the hold (k = n): at rest where the plan ends
            state[nq + arm_v] = kin.dq[k] * plan.sdot[k]
            vdot[arm_v] = kin.dq[k] * plan.sddot[k] + kin.ddq[k] * plan.sdot[k] ** 2
        plant.SetPositionsAndVelocities(context, state)
        tau0 = plant.CalcInverseDynamics(context, vdot, forces)
        K = np.zeros((nv, 2 * nv))
        for column, index in shifts:
            shifted = state.copy()
            shifted[index] += _STEP
            plant.SetPositionsAndVelocities(context, shifted)
            K[:, column] = (plant.CalcInverseDynamics(context, vdot, forces) - tau0) / _STEP
        return K

    # The coefficients at up to JACOBIAN_SAMPLES intervals (every one on
    # short grids), linear in the interval index between them.
    at = np.unique(np.round(np.linspace(0, n - 1, min(n, JACOBIAN_SAMPLES))).astype(int))
    sampled = np.array([jacobian(k) for k in at])
    K = np.empty((n, nv, 2 * nv))
    for i in range(nv):
        for j in range(2 * nv):
            K[:, i, j] = np.interp(np.arange(n), at, sampled[:, i, j])
    K = np.concatenate([K, jacobian(n)[None]])
    A = np.zeros((n + 1, 2 * nv + 1, 2 * nv + 1))
    A[:, :nv, nv:2 * nv] = np.eye(nv)
    A[:, nv:2 * nv, :2 * nv] = -np.linalg.solve(M[:n + 1], K)
    A[:n, nv:2 * nv, -1] = np.linalg.solve(M[:n], gen[:, :, None])[:, :, 0]
    # Every interval's step for its constant coefficients, in one batch: the
    # trapezoidal rule (A-stable, second order) on 2^_HALVINGS substeps.
    h = (steps / 2**_HALVINGS)[:, None, None] * A
    eye = np.eye(A.shape[1])
    E = np.linalg.solve(eye - 0.5 * h, eye + 0.5 * h)
    for _ in range(_HALVINGS):
        E = E @ E
    y = np.zeros(2 * nv + 1)
    y[-1] = 1.0
    out = np.zeros((n + 2, nv))
    for k in range(n + 1):
        y = E[k] @ y
        out[k + 1] = y[:nv]
    return out


def RefinedGrid(s: np.ndarray, share: np.ndarray, allowed: float,
                max_points: int) -> np.ndarray:
    """s (N,) with interval k split into m_k equal parts, the fewest such
    that sum_k share_k / m_k^p <= allowed (p = CONVERGENCE_ORDER), at most
    max_points in all."""
    share = np.asarray(share, dtype=float)

    def splits(limit):
        return np.maximum(1, np.ceil((share / limit) ** (1.0 / CONVERGENCE_ORDER)))

    def error(limit):
        return float(np.sum(share / splits(limit) ** CONVERGENCE_ORDER))

    low, high = allowed * 1e-12, max(allowed, float(share.max()))
    for _ in range(100):  # bisection on the per-interval allowance (log scale)
        mid = np.sqrt(low * high)
        if error(mid) <= allowed:
            low = mid
        else:
            high = mid
    m = splits(low).astype(int)
    if len(s) + int(np.sum(m - 1)) > max_points:
        raise ConfigError(
            f"refining the grid to the accuracy target needs "
            f"{len(s) + int(np.sum(m - 1))} grid points (more than {max_points}); "
            "give --grid-points to plan on a grid of your choice")
    pieces = [np.linspace(s[k], s[k + 1], m[k] + 1)[:-1] for k in range(len(s) - 1)]
    return np.concatenate(pieces + [s[-1:]])


def PlanToAccuracy(problem, plan_function, target: AccuracyTarget = AccuracyTarget()):
    """plan_function(problem) refined until `PredictAccuracy` meets target:
    the plan (its problem on the final grid).  A problem whose accuracy is not
    predicted (the jets off) is planned once."""
    plan = plan_function(problem)
    for round_ in range(target.max_rounds):
        accuracy = PredictAccuracy(plan, target=target)
        if accuracy is None or accuracy.Meets(target):
            return plan
        ratio = max(accuracy.base_drift_m / target.base_drift_m,
                    accuracy.path_error_m / target.path_error_m)
        # The shares add up the final errors; keep half the target for what
        # the first-order shares miss.
        allowed = 0.5 * float(np.sum(accuracy.share)) / ratio
        grid = RefinedGrid(plan.problem.s, accuracy.share, allowed,
                           target.max_grid_points)
        _logger.info("accuracy round %d: predicted base drift %.3g m, path error "
                     "%.3g m; %d -> %d grid points", round_ + 1, accuracy.base_drift_m,
                     accuracy.path_error_m, len(plan.problem.s), len(grid))
        plan = plan_function(problem.OnGrid(grid))
    return plan
