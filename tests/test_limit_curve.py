"""The Limit Curve (eq. 10): exact at every grid point, against brute force and
closed forms."""

import dataclasses

import numpy as np
import pytest

from spacebot.config.files import DEFAULT_SYSTEM_URL
from spacebot.config.system import MotorConfig, load_system_config
from spacebot.path.curves import SplinePath
from spacebot.planning import MakePathProblem
from spacebot.planning.limit_curve import (
    AccelerationBounds,
    CalcBoundCoefficients,
    CalcLimitCurve,
)
from spacebot.system.model import MakeSpaceRobot

REFERENCE = [[2.0, 1.0, -0.4], [2.6, 0.6, -0.9], [3.0, -0.1, -0.8], [2.9, -0.5, -0.5]]


@pytest.fixture(scope="module")
def robot():
    return MakeSpaceRobot()


@pytest.fixture(scope="module")
def dynamics(robot):
    return MakePathProblem(robot, SplinePath(REFERENCE), 200).dynamics


def _interval_at(dyn, k, sdot):
    """S'' interval allowed by the T* limits at grid point k and speed sdot,
    straight from the definitions (eq. 9), limit by limit."""
    lo, hi = dyn.Limits(np.full(dyn.num_points, sdot))
    m, b = dyn.m[k], dyn.b[k]
    a1 = (lo[k] - b * sdot**2) / m
    a2 = (hi[k] - b * sdot**2) / m
    return np.max(np.minimum(a1, a2)), np.min(np.maximum(a1, a2))


def test_interval_has_zero_width_on_the_curve_and_is_empty_above(dynamics):
    curve = CalcLimitCurve(dynamics)
    assert np.all(np.isfinite(curve.sdot)) and np.all(curve.sdot > 0)
    for k in range(dynamics.num_points):
        amin, amax = _interval_at(dynamics, k, curve.sdot[k])
        scale = max(1.0, abs(amin))
        # Zero width up to the round-off of a root of a linear equation.
        assert abs(amax - amin) <= 1e-9 * scale
        amin, amax = _interval_at(dynamics, k, curve.sdot[k] * (1 + 1e-6))
        assert amin > amax  # empty just above
        i, j = curve.binding[k]
        assert i != j  # pairs of distinct limits bind on this path


def test_brute_force_scan_agrees(dynamics):
    """A scan in S' with bisection on feasibility finds the same curve."""
    curve = CalcLimitCurve(dynamics)
    for k in range(0, dynamics.num_points, 17):
        ok = lambda y: np.subtract(*_interval_at(dynamics, k, y)) <= 0  # noqa: E731
        ys = np.linspace(0, 3 * curve.sdot[k], 3001)
        feasible = np.array([ok(y) for y in ys])
        first_bad = int(np.argmin(feasible))
        assert feasible[:first_bad].all() and not feasible[first_bad]
        lo, hi = ys[first_bad - 1], ys[first_bad]
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if ok(mid) else (lo, mid)
        assert curve.sdot[k] == pytest.approx(lo, rel=1e-9)


def test_acceleration_bounds_match_definition(dynamics):
    coeffs = CalcBoundCoefficients(dynamics)
    rng = np.random.default_rng(1)
    for k in rng.integers(0, dynamics.num_points, 10):
        y = rng.uniform(0, 1.0)
        amin, amax = AccelerationBounds(coeffs, int(k), np.array([y]))
        ref = _interval_at(dynamics, int(k), y)
        assert amin[0] == pytest.approx(ref[0], rel=1e-12, abs=1e-12)
        assert amax[0] == pytest.approx(ref[1], rel=1e-12, abs=1e-12)


def _synthetic(dyn, m, b, lower, upper, lower_slope=None, upper_slope=None):
    N = dyn.num_points
    shape = (N, len(m))
    full = lambda v: np.broadcast_to(np.asarray(v, float), shape).copy()  # noqa: E731
    return dataclasses.replace(
        dyn, m=full(m), b=full(b), lower=full(lower), upper=full(upper),
        lower_slope=full(0.0 if lower_slope is None else lower_slope),
        upper_slope=full(0.0 if upper_slope is None else upper_slope),
        limit_names=[f"l{i}" for i in range(len(m))], num_jet_rows=0,
    )


def test_closed_form_pair(dynamics):
    """|a + x| <= 1 and |a - x| <= 1 meet at x = 1 (S' = 1), a = 0."""
    dyn = _synthetic(dynamics, [1.0, 1.0], [1.0, -1.0], [-1.0, -1.0], [1.0, 1.0])
    curve = CalcLimitCurve(dyn)
    np.testing.assert_allclose(curve.sdot, 1.0, rtol=1e-15)


def test_one_joint_torque_speed_line_closed_form(dynamics):
    """One joint on a fixed base, q = S: I S'' = tau with
    |tau| <= tau_s (1 - |S'| / w_f): the curve is S'_m = w_f, the free speed."""
    inertia, tau_s, w_f = 0.34, 15.0, 2.5
    dyn = _synthetic(
        dynamics, [inertia], [0.0], [-tau_s], [tau_s],
        lower_slope=[tau_s / w_f], upper_slope=[-tau_s / w_f],
    )
    curve = CalcLimitCurve(dyn)
    np.testing.assert_allclose(curve.sdot, w_f, rtol=1e-14)
    assert (curve.binding == 0).all()  # the limit alone


def test_one_joint_centrifugal_closed_form(dynamics):
    """A point mass m_p at radius r on a joint, path along a circle of the
    joint angle with a radial force limit: F_r = m_p r S'^2 <= F_max gives the
    closed form S'_m = sqrt(F_max / (m_p r)) (a singular limit: m* = 0)."""
    m_p, r, f_max, tau = 4.0, 1.5, 10.0, 15.0
    dyn = _synthetic(
        dynamics, [m_p * r**2, 0.0], [0.0, m_p * r], [-tau, -f_max], [tau, f_max]
    )
    curve = CalcLimitCurve(dyn)
    np.testing.assert_allclose(curve.sdot, np.sqrt(f_max / (m_p * r)), rtol=1e-14)


def test_velocity_dependent_curve_is_lower_and_exact(robot):
    config = load_system_config(DEFAULT_SYSTEM_URL)
    config.motors = [MotorConfig(joint="phi5", free_speed_rad_s=1.5)]
    slow = MakeSpaceRobot(config)
    dyn = MakePathProblem(slow, SplinePath(REFERENCE), 100, motor_torque_Nm=3.0).dynamics
    loose = MakePathProblem(robot, SplinePath(REFERENCE), 100, motor_torque_Nm=3.0)
    curve = CalcLimitCurve(dyn)
    assert np.all(curve.sdot <= CalcLimitCurve(loose.dynamics).sdot * (1 + 1e-12))
    for k in range(dyn.num_points):
        amin, amax = _interval_at(dyn, k, curve.sdot[k])
        assert amin <= amax + 1e-9 * max(1, abs(amin))
        amin, amax = _interval_at(dyn, k, curve.sdot[k] * (1 + 1e-6))
        assert amin > amax


@pytest.mark.parametrize("seed", range(6))
def test_newton_crossing_equals_every_pair(seed):
    """The Limit Curve's first crossing by Newton steps from the right equals
    the smallest crossing over all K^2 pairs, index and value, on random
    rows (some infeasible at rest, some unbounded)."""
    from spacebot.planning.limit_curve import _best_pairs_affine, _best_pairs_affine_pairs

    rng = np.random.default_rng(seed)
    N, K = 300, 5 + 7 * seed
    lo0 = -rng.uniform(0.1, 5.0, (N, K))
    up0 = rng.uniform(0.1, 5.0, (N, K))
    lo0[:5, 0] = 0.2  # infeasible at rest at the first points
    c2 = rng.normal(size=(N, K))
    c2[-5:] = -np.abs(c2[-5:])  # L falls and U rises: never crossing
    coeffs = dataclasses.make_dataclass("C", ["lower", "upper"])(
        np.stack([lo0, np.zeros_like(c2), c2], axis=-1),
        np.stack([up0, np.zeros_like(c2), c2], axis=-1))
    best, x = _best_pairs_affine(coeffs)
    best_pairs, x_pairs = _best_pairs_affine_pairs(lo0, up0, c2)
    np.testing.assert_array_equal(x, x_pairs)
    finite = np.isfinite(x_pairs)
    np.testing.assert_array_equal(best[finite], best_pairs[finite])
