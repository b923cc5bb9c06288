"""Vibration-aware timing (`spacebot.planning.vibration`) on the flexible 7-DOF
servicer: the modal model against the flexible simulation, its exact
Jacobian, and the plan that meets a residual-vibration bound against the
time-optimal and the jerk-limited ones."""

import dataclasses

import numpy as np
import pytest

from spacebot.config.files import MODELS_DIR
from spacebot.core.errors import ConfigError
from spacebot.dynamics.rates import RateLimits
from spacebot.planning import LoadTask, PlanPath
from spacebot.planning.vibration import ModalModel, PlanVibrationAware
from spacebot.simulation import Simulate, VariantOptions

FLEXIBLE_TASK = MODELS_DIR / "tasks" / "arm7_pose_flexible.yaml"
N = 300


@pytest.fixture(scope="module")
def problem():
    return LoadTask(FLEXIBLE_TASK, N)


@pytest.fixture(scope="module")
def fastest(problem):
    plan = PlanPath(problem)
    return plan, Simulate(plan, options=VariantOptions("nominal", problem.actuation))


def test_the_jacobian_is_the_amplitudes_derivative(problem, fastest):
    model = ModalModel.Of(problem)
    x = fastest[0].sdot ** 2
    free = np.ones(len(x), dtype=bool)
    free[[0, -1]] = False
    J = model.Jacobian(x, free)
    base = model.Amplitudes(x)
    rng = np.random.default_rng(3)
    for i in rng.choice(np.flatnonzero(free), 12, replace=False):
        step = 1e-6 * x[i]
        x_i = x.copy()
        x_i[i] += step
        np.testing.assert_allclose(J[:, i], (model.Amplitudes(x_i) - base) / step,
                                   rtol=1e-4, atol=1e-9 * np.abs(J).max())


def test_the_modal_model_predicts_the_simulated_residual(problem, fastest):
    plan, flown = fastest
    model = ModalModel.Of(problem)
    # The coupled modes with the arm on the path (the Schur complement over
    # the base), near the clamped 0.5 Hz and higher.
    assert np.all(model.frequencies_Hz > 0.5) and np.all(model.frequencies_Hz < 0.75)
    predicted = model.Residuals(plan.sdot**2)
    simulated = np.array(flown.residual_appendage_deflection_rad)
    assert simulated.max() > 0.1  # the free-floating servicer rings its wings
    np.testing.assert_allclose(predicted, simulated, rtol=0.15)


def test_ten_times_less_vibration_and_what_jerk_limits_alone_give(problem, fastest):
    plan, flown = fastest
    start = max(flown.residual_appendage_deflection_rad)
    bound = start / 10
    aware = PlanPath(dataclasses.replace(problem, max_residual_deflection_rad=bound))
    d = aware.diagnostics
    assert max(d.simulated_residual_rad[-1]) <= bound
    assert aware.IntervalPeakUse().max() <= 1 + 1e-9
    slower = aware.duration / plan.duration - 1
    assert 0 < slower <= 0.30, slower  # measured +19.9 % at N = 300
    assert "vibration-aware" in aware.status
    # Jerk limits alone, at the same time: several times the vibration.
    J = 3.0
    for _ in range(30):  # the path-jerk bound whose plan takes as long
        jerky = PlanPath(dataclasses.replace(problem, rate_limits=RateLimits(J)))
        if abs(jerky.duration / aware.duration - 1) < 0.02:
            break
        J *= (jerky.duration / aware.duration) ** 3
    residual = max(Simulate(jerky, options=VariantOptions("nominal", problem.actuation))
                   .residual_appendage_deflection_rad)
    assert residual > 3 * bound, residual
    print(f"10x less vibration at {slower:+.1%} time; jerk limit {J:.3g} at the same "
          f"time leaves {residual:.3g} rad ({start / residual:.1f}x less)")


def test_a_bound_the_fastest_plan_meets_leaves_it_alone(problem, fastest):
    plan, flown = fastest
    loose = dataclasses.replace(problem, max_residual_deflection_rad=1.0)
    kept = PlanVibrationAware(dataclasses.replace(plan, problem=loose))
    assert kept.duration == plan.duration
    assert "within 1 rad as planned" in kept.status


def test_a_bound_needs_appendages_and_mode_free(robot):
    rigid = LoadTask(MODELS_DIR / "tasks" / "reference_free.yaml", 100, robot=robot)
    with pytest.raises(ConfigError, match="has no appendages"):
        ModalModel.Of(rigid)
    held = LoadTask(FLEXIBLE_TASK, N, mode="held")
    with pytest.raises(ConfigError, match="plans for mode free"):
        ModalModel.Of(held)
