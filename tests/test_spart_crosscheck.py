"""spacebot's dynamics against SPART (SPARTpy, the Python port of SPART:
https://github.com/Matteodambr/SPART), a toolkit no one here wrote, on the
paper's system written as URDF (tests/data/paper_system.urdf; its turret has
1e-9 kg where the SDFormat one is massless, a difference of ~1e-11 in these
numbers).  At seeded random joint states: the mass matrix, the base-still
generalized forces (held mode) and the zero-momentum joint torques (free
mode), all to 1e-9 relative.

SPARTpy is a test-only dependency (requirements.txt); it compiles its C core
with gcc on first import.  Without it the test is skipped, saying so.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from spacebot.dynamics.actuation import CalcPathDynamics, FreeFloating
from spacebot.dynamics.modes import CalcModeForces
from spacebot.kinematics.common import PathKinematics
from spacebot.system.model import MakeSpaceRobot

SPART = pytest.importorskip(
    "SPARTpy", reason="SPARTpy (pip install spartpy) is not installed").SPART

URDF = Path(__file__).parent / "data" / "paper_system.urdf"
# Relative agreement: the turret's 1e-9 kg gives ~3e-11; rounding ~1e-14.
RELATIVE = 1e-9


class _Spart:
    """SPART's inverse dynamics at one joint configuration (base at the
    identity attitude, so body and inertial frames agree)."""

    def __init__(self, q, r0):
        self.sp = sp = SPART(str(URDF))
        self.n = sp.robot.n_links_joints
        RJ, RL, rJ, rL, e, g = sp.kinematics(np.eye(3), r0, q)
        self.kin = sp.diff_kinematics(np.eye(3), r0, rL, e, g)
        self.I0, self.Im = sp.i_i(np.eye(3), RL)

    def ID(self, u0, um, u0dot, umdot) -> np.ndarray:
        """[tau0 (6: moment about the base CoM, force); taum (na)]."""
        Bij, Bi0, P0, pm = self.kin
        sp = self.sp
        t0, tL = sp.velocities(Bij, Bi0, P0, pm, u0, um)
        t0d, tLd = sp.accelerations(t0, tL, P0, pm, Bi0, Bij, u0, um, u0dot, umdot)
        tau0, taum = sp.inverse_dynamics(np.zeros(6), np.zeros((6, self.n)), t0, tL,
                                         t0d, tLd, P0, pm, self.I0, self.Im, Bij, Bi0)
        return np.concatenate([np.ravel(tau0), np.ravel(taum)])

    def MassMatrix(self, na) -> np.ndarray:
        cols = []
        for i in range(6 + na):
            a = np.zeros(6 + na)
            a[i] = 1.0
            cols.append(self.ID(np.zeros(6), np.zeros(na), a[:6], a[6:]))
        return np.column_stack(cols)


@pytest.fixture(scope="module")
def robot():
    return MakeSpaceRobot()


def _states(seed, count=4):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        yield (rng.uniform(-np.pi, np.pi, 3), rng.normal(size=3), rng.normal(size=3),
               rng.normal(size=3))


def _kinematics(q, dq, ddq):
    return PathKinematics(s=np.zeros(1), q=q[None], dq=dq[None], ddq=ddq[None],
                          p_BE=np.zeros((1, 3)))


@pytest.mark.parametrize("seed", [0, 1])
def test_mass_matrix_and_held_forces_agree_with_spart(robot, seed):
    plant = robot.plant
    context = plant.CreateDefaultContext()
    order = np.concatenate([robot.base_v_start + np.arange(6), robot.arm_v_indices])
    for q, dq, ddq, r0 in _states(seed):
        spart = _Spart(q, r0)
        plant.SetPositions(context, robot.FullPositions(q))
        M = plant.CalcMassMatrix(context)[np.ix_(order, order)]
        H = spart.MassMatrix(3)
        assert np.abs(M - H).max() <= RELATIVE * np.abs(H).max()
        dyn = CalcPathDynamics(robot, _kinematics(q, dq, ddq))
        # F = forces_m S'' + forces_b S'^2 at (S', S'') = (1, 0) and (0, 1).
        held_b = spart.ID(np.zeros(6), dq, np.zeros(6), ddq)
        held_m = spart.ID(np.zeros(6), np.zeros(3), np.zeros(6), dq)
        for ours, theirs in ((dyn.forces_b[0], held_b), (dyn.forces_m[0], held_m)):
            assert np.abs(ours - theirs).max() <= RELATIVE * np.abs(theirs).max()


@pytest.mark.parametrize("seed", [2, 3])
def test_free_floating_joint_torques_agree_with_spart(robot, seed):
    """SPART's own zero-momentum torques: its mass matrix H gives the base
    velocity u0 = -H00^-1 H0m q', its inverse dynamics the bias C at (u0,
    q'), and eliminating the base rows (zero base force) the joint torques
    Hm0 u0' + Hmm q'' + Cm with u0' = -H00^-1 (H0m q'' + C0)."""
    for q, dq, ddq, r0 in _states(seed):
        spart = _Spart(q, r0)
        H = spart.MassMatrix(3)
        u0 = -np.linalg.solve(H[:6, :6], H[:6, 6:] @ dq)
        C = spart.ID(u0, dq, np.zeros(6), np.zeros(3))
        u0dot = -np.linalg.solve(H[:6, :6], H[:6, 6:] @ ddq + C[:6])
        theirs = spart.ID(u0, dq, u0dot, ddq)
        assert np.abs(theirs[:6]).max() <= 1e-12 * np.abs(theirs).max()
        modal = CalcModeForces(robot, _kinematics(q, dq, ddq), FreeFloating)
        np.testing.assert_allclose(modal.base_velocity[0], u0, rtol=0,
                                   atol=RELATIVE * np.abs(u0).max())
        ours = modal.forces_b[0][6:]
        assert np.abs(ours - theirs[6:]).max() <= RELATIVE * np.abs(theirs[6:]).max()
