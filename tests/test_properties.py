"""Property-based cross-validation (hypothesis) over random reachable paths.

For random straight lines and splines inside the arm's workspace, away from
its singularities, and random jet and motor limits:

* the switching-point (BDG) and convex planners agree to 0.5 % (they solve
  the same discrete model, so the gap is only the solver's tolerance);
* every limit holds at every grid point, at both ends of every interval
  (computed here from m*, b* directly, not through `Plan.LimitUse`);
* S' stays under the Limit Curve of eq. (10) at every grid point;
* no time, speed or force is NaN, and the conventional plan is never faster
  than the optimal one;
* a nominal simulation of the plan keeps the base within its drift bound
  (1e-5 m, 5e-5 rad) -- fewer examples, each is a full Drake simulation.

Profiles (tests/conftest.py): "ci" in `make test` (fixed seed, 40 examples, 8
for the simulation), "long" on demand (`make test-long`, 200 and 40).
"""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest
from hypothesis import Phase, assume, event, given, note, settings
from hypothesis import strategies as st

from spacebot.core.errors import ConfigError, InfeasibleError, PlannerError
from spacebot.path.curves import LinePath, SplinePath
from spacebot.planning import (
    CalcLimitCurve,
    MakePathProblem,
    PlanBdg,
    PlanConventional,
    PlanConvex,
)
from spacebot.simulation.run import Simulate

# The agreement between the two optimal planners.
AGREEMENT = 5e-3
# Limits at the grid points: the switching-point planner meets them to
# round-off and refuses a plan above 1e-7 (PlannerError); the convex plan is
# rescaled onto them but keeps the interior-point tolerance (~1e-6) where the
# ends move.
LIMIT_SLACK = {"bdg": 1e-7, "convex": 1e-6}
# The drift bound of a nominal simulation (the simulation issue's bound).
MAX_DISPLACEMENT_M = 1e-5
MAX_ROTATION_RAD = 5e-5

# Where paths are drawn: distance r from the shoulder between these [m] (the
# arm reaches 0..2 m; the ends are the stretched and folded singularities) and
# distance h of the wrist from the roll axis at least H_MIN (h = 0 is singular).
R_RANGE = (0.9, 1.8)
H_MIN = 0.2


def _sim_examples() -> int:
    return max(2, settings.default.max_examples // 5)


@pytest.fixture(scope="module")
def shoulder(robot):
    """The shoulder point p_BM (where phi4's axis meets phi5's) [m]."""
    plant = robot.plant
    context = plant.CreateDefaultContext()
    frame = robot.arm_joints[0].frame_on_child()
    return frame.CalcPoseInWorld(context).translation()


# A point by its distance r from the shoulder, its angle from the roll axis
# (so that h = r sin(angle) >= H_MIN) and its azimuth about the axis.
points = st.tuples(
    st.floats(*R_RANGE),
    st.floats(0.25, 1.35),
    st.floats(-np.pi, np.pi),
)
# A unit direction by two angles.
directions = st.tuples(st.floats(-1.0, 1.0), st.floats(-np.pi, np.pi))


def _cartesian(shoulder, point):
    r, angle, azimuth = point
    return shoulder + r * np.array(
        [np.cos(angle), np.sin(angle) * np.sin(azimuth), -np.sin(angle) * np.cos(azimuth)]
    )


def _unit(direction):
    z, phi = direction
    rho = np.sqrt(1.0 - z * z)
    return np.array([rho * np.cos(phi), rho * np.sin(phi), z])


def _keeps_away_from_singularities(shoulder, p):
    """True when the sampled path p (M, 3) stays off the stretched and folded
    arm and off the roll axis (cheap: the closed-form distances)."""
    d = p - shoulder
    r = np.linalg.norm(d, axis=1)
    h = np.hypot(d[:, 1], d[:, 2])
    return bool(r.min() > 0.6 and r.max() < 1.9 and h.min() > 0.75 * H_MIN)


@st.composite
def reachable_paths(draw, kind=None, step=(0.15, 0.8)):
    """(kind, waypoints (M, 3) relative to nothing yet): a line (2 points) or a
    spline (3-4 points), from a workspace point by steps of random direction
    and length in `step` [m]."""
    kind = kind or draw(st.sampled_from(["line", "spline"]))
    count = 2 if kind == "line" else draw(st.integers(3, 4))
    start = draw(points)
    steps = draw(st.lists(st.tuples(directions, st.floats(*step)),
                          min_size=count - 1, max_size=count - 1))
    return kind, start, steps


def _make_path(shoulder, drawn):
    kind, start, steps = drawn
    p = [_cartesian(shoulder, start)]
    for direction, length in steps:
        p.append(p[-1] + length * _unit(direction))
    p = np.array(p)
    path = LinePath(p[0], p[1]) if kind == "line" else SplinePath(p)
    samples = path.Evaluate(np.linspace(0.0, path.length, 200)).p
    assume(_keeps_away_from_singularities(shoulder, samples))
    note(f"{kind} through {np.round(p, 4).tolist()}, length {path.length:.4f} m")
    return path


def _problem(robot, path, elbow_sign, num_points=None, **kwargs):
    """The problem on a grid fine enough for the path (refined if refused)."""
    n = int(150 * path.length) + 100 if num_points is None else num_points
    try:
        return MakePathProblem(robot, path, n, elbow_sign, **kwargs)
    except ConfigError as e:
        match = re.search(r"use at least (\d+) grid points", str(e))
        if not match:
            raise
        return MakePathProblem(robot, path, int(match.group(1)), elbow_sign, **kwargs)


def _check_limits_at_every_grid_point(plan, slack):
    """T* = m S'' + b S'^2 within [lower, upper] at both ends of every interval."""
    dyn = plan.problem.dynamics
    x = plan.sdot**2
    a = plan.sddot
    left = dyn.m[:-1] * a[:, None] + dyn.b[:-1] * x[:-1, None]
    right = dyn.m[1:] * a[:, None] + dyn.b[1:] * x[1:, None]
    scale = np.maximum(np.abs(dyn.lower), np.abs(dyn.upper))
    for T, rows in ((left, slice(None, -1)), (right, slice(1, None))):
        assert np.all(np.isfinite(T))
        over = np.maximum(T - dyn.upper[rows], dyn.lower[rows] - T) / scale[rows]
        assert over.max() <= slack, (plan.method, over.max())


def _plan_or_error(planner, problem):
    try:
        return planner(problem), None
    except (InfeasibleError, PlannerError) as e:
        return None, e


planning_cases = given(
    drawn=reachable_paths(),
    elbow_sign=st.sampled_from([1, -1]),
    jet_force_N=st.floats(2.0, 40.0),
    motor_torque_Nm=st.floats(2.0, 30.0),
    end_fraction=st.sampled_from([0.0, 0.0, 0.3]),
)


def _plan_both(robot, shoulder, drawn, elbow_sign, jet_force_N, motor_torque_Nm,
               end_fraction):
    """(problem, eq. 10 Limit Curve, bdg plan or None, convex plan or None).

    None for a planner that refused: BDG with PlannerError (never a wrong
    plan), or both with InfeasibleError for moving ends they cannot reach.
    """
    path = _make_path(shoulder, drawn)
    problem = _problem(robot, path, elbow_sign, jet_force_N=jet_force_N,
                       motor_torque_Nm=motor_torque_Nm)
    curve = CalcLimitCurve(problem.dynamics)
    assert np.all(curve.sdot > 0) and not np.any(np.isnan(curve.sdot))
    if end_fraction:
        # Moving ends, below the Limit Curve there.
        problem = dataclasses.replace(
            problem, start_speed=end_fraction * curve.sdot[0],
            end_speed=end_fraction * curve.sdot[-1],
        )
    convex, convex_error = _plan_or_error(PlanConvex, problem)
    bdg, bdg_error = _plan_or_error(PlanBdg, problem)
    if isinstance(bdg_error, PlannerError):
        # The sweeps repair what the curves leave unjoined; the post-condition
        # behind them must never fire.
        raise AssertionError(f"bdg refused: {bdg_error}")
    if bdg_error is not None:
        assert isinstance(bdg_error, InfeasibleError), bdg_error
        event("bdg: infeasible moving ends")
    if isinstance(convex_error, PlannerError):
        # The solver failed numerically (seen once in 250 random paths): a clear
        # error, not a time; the switching-point planner must then plan it.
        event("convex: solver failed (PlannerError)")
        assert bdg is not None, (bdg_error, convex_error)
        convex_error, convex = None, None
    elif convex_error is not None:
        # Only moving ends may be infeasible; then BDG may not return a plan.
        assert isinstance(convex_error, InfeasibleError) and end_fraction > 0
        assert bdg is None, "bdg planned what convex calls infeasible"
        event("convex: infeasible moving ends")
    elif isinstance(bdg_error, InfeasibleError):
        raise AssertionError(f"bdg: {bdg_error}, but convex planned it")
    note(f"N = {problem.dynamics.num_points}: bdg "
         f"{bdg.duration if bdg else bdg_error}, convex "
         f"{convex.duration if convex else convex_error}")
    return problem, curve, bdg, convex


@planning_cases
def test_every_plan_keeps_every_limit_under_the_limit_curve(robot, shoulder, **drawn):
    problem, curve, bdg, convex = _plan_both(robot, shoulder, **drawn)
    plans = [p for p in (bdg, convex) if p is not None]
    for plan in plans:
        for array in (plan.s, plan.sdot, plan.sddot, plan.t):
            assert np.all(np.isfinite(array)), plan.method
        assert plan.duration > 0
        _check_limits_at_every_grid_point(plan, LIMIT_SLACK[plan.method])
        # Under eq. (10)'s Limit Curve at every grid point.
        assert np.all(plan.sdot <= curve.sdot * (1 + 1e-9) + 1e-12), plan.method
    if plans and not drawn["end_fraction"]:
        conventional = PlanConventional(problem)
        assert np.isfinite(conventional.duration)
        assert conventional.duration >= min(p.duration for p in plans) * (1 - 1e-6)


# No shrinking: a failure is reported as found (shrinking re-plans hundreds of
# times).
@settings(phases=[Phase.explicit, Phase.reuse, Phase.generate])
@planning_cases
def test_switching_point_and_convex_planners_agree(robot, shoulder, **drawn):
    """Within 0.5 %; where the switching-point plan warns that it is possibly
    not optimal on its grid (a falling step map, or steps its curves did not
    join: see test_planning_edges), never faster than the convex optimum and
    within 0.5 % on a grid four times finer."""
    problem, _, bdg, convex = _plan_both(robot, shoulder, **drawn)
    if bdg is None or convex is None:
        return
    gap = convex.duration / bdg.duration - 1.0
    if bdg.diagnostics.possibly_suboptimal:
        event("bdg warned: possibly not optimal on this grid")
        assert gap <= 1e-4  # the cone program stops within ~1e-5 of its optimum
        if abs(gap) > AGREEMENT:
            event("refined 4x")
            path = bdg.problem.path
            finer = _problem(robot, path, problem.elbow_sign,
                             jet_force_N=drawn["jet_force_N"],
                             motor_torque_Nm=drawn["motor_torque_Nm"],
                             num_points=4 * problem.dynamics.num_points)
            finer = dataclasses.replace(finer, start_speed=problem.start_speed,
                                        end_speed=problem.end_speed)
            bdg, convex = PlanBdg(finer), PlanConvex(finer)
            gap = convex.duration / bdg.duration - 1.0
    event("agree to 0.01 %" if abs(gap) <= 1e-4 else
          "convex faster by > 0.01 %" if gap < 0 else "bdg faster by > 0.01 %")
    assert abs(gap) <= AGREEMENT


@settings(max_examples=_sim_examples())
@given(
    drawn=reachable_paths(kind="line", step=(0.1, 0.4)),
    elbow_sign=st.sampled_from([1, -1]),
)
def test_nominal_simulation_stays_within_the_drift_bound(
    robot, shoulder, drawn, elbow_sign
):
    path = _make_path(shoulder, drawn)
    plan = PlanBdg(_problem(robot, path, elbow_sign))
    result = Simulate(plan, "nominal")
    summary = result.Summary()
    note(f"plan {plan.duration:.4f} s; {summary}")
    for key in ("max_base_displacement_m", "max_base_rotation_rad", "max_path_error_m"):
        assert np.isfinite(summary[key]), key
    assert result.max_base_displacement_m <= MAX_DISPLACEMENT_M
    assert result.max_base_rotation_rad <= MAX_ROTATION_RAD
