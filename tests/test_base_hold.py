"""The continuous base hold's linear law against the rigid-body PD it
linearises (`spacebot.simulation.base_hold`)."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw

from spacebot.config.files import REFERENCE_TASK_URL
from spacebot.planning import LoadTask, PlanBdg
from spacebot.simulation.base_hold import BaseHoldController, LinearBaseHoldGain
from spacebot.simulation.options import VariantOptions
from spacebot.simulation.run import Simulate

GAINS = (np.array([1.0, 2.0, 3.0]), np.array([0.4, 0.5, 0.6]), 7.0, 8.0)
POSES = (RigidTransform(), RigidTransform(RollPitchYaw(0.3, -0.2, 1.0), [0.1, 0.2, 0.3]))


@pytest.mark.parametrize("pose", range(len(POSES)))
def test_linear_gain_is_the_rigid_body_laws_jacobian(robot, pose):
    """D of the closed form equals the central-difference Jacobian of the
    rigid-body law (`BaseHoldController._fast_wrench`) at the held state,
    column by column, and the law vanishes there."""
    X_WB0 = POSES[pose]
    law = BaseHoldController(robot, *GAINS, X_WB0)
    D, x0 = LinearBaseHoldGain(robot, *GAINS, X_WB0)
    rng = np.random.default_rng(pose)
    x0 = x0.copy()
    arm = robot.arm_q_indices
    x0[arm] = rng.normal(size=len(arm))  # the arm does not enter
    np.testing.assert_allclose(law._fast_wrench(x0), 0.0, atol=1e-12)
    h = 1e-6
    numeric = np.column_stack([
        (law._fast_wrench(x0 + h * e) - law._fast_wrench(x0 - h * e)) / (2 * h)
        for e in np.eye(len(x0))])
    np.testing.assert_allclose(D, numeric, atol=1e-7 * np.abs(D).max())


def test_linear_law_departs_at_second_order(robot):
    """The rigid-body wrench minus the linear one shrinks 4x as the state's
    departure from the hold halves (random directions, rotations included)."""
    X_WB0 = POSES[1]
    law = BaseHoldController(robot, *GAINS, X_WB0)
    D, x0 = LinearBaseHoldGain(robot, *GAINS, X_WB0)
    rng = np.random.default_rng(7)
    for _ in range(10):
        dx = rng.normal(size=len(x0))
        gaps = []
        for scale in (1e-2, 5e-3):
            x = x0 + scale * dx
            gaps.append(np.linalg.norm(law._fast_wrench(x) - D @ (x - x0)))
        assert gaps[0] / gaps[1] == pytest.approx(4.0, rel=0.05)


def test_model_error_laws_agree():
    """The model-error variant with either law: the held base's metrics agree
    to 1e-4 (measured 1e-6: its rotation is 0.2 mrad, where the laws differ at
    second order); their real-time factors are printed (the linear one's
    controller is C++)."""
    plan = PlanBdg(LoadTask(REFERENCE_TASK_URL, 1000))
    linear = Simulate(plan, "model-error")
    rigid = Simulate(plan, "model-error", VariantOptions("model-error",
                                                         attitude_law="rigid-body"))
    for key in ("max_base_displacement_m", "max_base_rotation_rad", "max_path_error_m"):
        assert getattr(linear, key) == pytest.approx(getattr(rigid, key), rel=1e-4), key
    print("real-time factors: linear", linear.real_time_factor,
          "rigid-body", rigid.real_time_factor)


def test_one_way_jets_laws_agree():
    """On the 16 one-way jets the linear law's wrench goes through the
    non-negative least squares allocation (`_AllocateWrench`): the model-error
    metrics agree with the rigid-body law's to 1e-3 (measured 6e-5; the base
    turns 0.5 mrad)."""
    plan = PlanBdg(LoadTask("package://spacebot/tasks/reference_rcs16.yaml", 300))
    linear = Simulate(plan, "model-error")
    rigid = Simulate(plan, "model-error", VariantOptions("model-error",
                                                         attitude_law="rigid-body"))
    for key in ("max_base_displacement_m", "max_base_rotation_rad"):
        assert getattr(linear, key) == pytest.approx(getattr(rigid, key), rel=1e-3), key
