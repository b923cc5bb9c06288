"""A seeded campaign of random tasks, planned and verified end to end.

Each seed draws one task the way a user would write it (a `TaskConfig`): a
straight line, a circular arc or a spline of 3-5 waypoints anywhere in the
arm's reach in front of the spacecraft (some of it out of reach or through a
singularity on purpose), a random elbow sign, jets of 3-20 N and motors of
2-30 N m (a quarter of them above the robot file's effort limits).  Each task
must either

* plan with both optimal planners (`PlanPath(problem, "bdg")` and
  `"convex"`) agreeing within 0.5 %, and the nominal simulation of the
  default BDG plan (its grid refined to the accuracy target,
  `spacebot.planning.accuracy`) verify it: the base moves <= 1e-6 m, as the
  plan predicted, and no jet or motor is ever asked more than 1 + 1e-9 of
  what the simulated actuator gives; or
* be refused with one clear spacebot error (ConfigError, UnreachableError,
  SingularityError, InfeasibleError or PlannerError).

`make test` runs the first CI_TASKS seeds; `make test-long` runs
``--campaign-tasks 120``.  A grid the path's joints cross too fast for is
refined once to the number of points the refusal names (at most
MAX_GRID_POINTS).

The demands are measured on the feedforward the simulator plays, at the grid
points and inside every interval: the planners hold the limits between grid
points too (`spacebot.planning.intervals`); before they did, 97 of 130 seeds
exceeded a limit between grid points (by up to 0.9 %, drifting up to 5.8e-5 m).
"""

from __future__ import annotations

import dataclasses
import re
from typing import Optional

import numpy as np
import pytest

from spacebot.config.task import (
    ArcPathConfig,
    LimitsConfig,
    LinePathConfig,
    PathConfig,
    SplinePathConfig,
    TaskConfig,
)
from spacebot.core.errors import (
    CollisionError,
    ConfigError,
    InfeasibleError,
    PlannerError,
    SingularityError,
    SpacebotError,
    UnreachableError,
)
from spacebot.planning import AccuracyTarget, LoadTask, PlanPath, PredictAccuracy
from spacebot.simulation.run import Simulate

CI_TASKS = 4
# The two optimal planners solve the same discrete model: they agree to the
# solver's tolerance (the planning issue's 0.5 %).
AGREEMENT = 5e-3
# A nominal simulation of a plan that keeps every limit moves the base by
# integration error only (~1e-9 m on the paper's tasks at accuracy 1e-9).
MAX_DISPLACEMENT_M = 1e-6
# Demand over capability: the planners keep the limits to round-off (BDG
# refuses above 1e-7 at a grid point; a rescaled convex plan holds them to
# ~1e-6 but only BDG plans are simulated here).
MAX_DEMAND = 1.0 + 1e-9
GRID_POINTS = 1000
MAX_GRID_POINTS = 4000
REFUSALS = (ConfigError, UnreachableError, SingularityError, InfeasibleError,
            PlannerError, CollisionError)


def pytest_generate_tests(metafunc):
    if "seed" in metafunc.fixturenames:
        count = metafunc.config.getoption("campaign_tasks") or CI_TASKS
        metafunc.parametrize("seed", range(count))


def _unit(rng, front: bool = False) -> np.ndarray:
    while True:
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        if not front or u[0] > 0.05:
            return u


def RandomTask(seed: int, shoulder: np.ndarray, reach: float) -> TaskConfig:
    """The task of a seed.  shoulder (3,): p_BM in B [m]; reach: the arm's
    length [m].  Points lie up to the reach from the shoulder, in front of
    it (x_B larger); splines and arcs may leave the reach, and paths may
    cross singularities: those tasks must be refused."""
    rng = np.random.default_rng(seed)
    kind = ("line", "arc", "spline")[rng.integers(3)]

    def point():
        return shoulder + rng.uniform(0.05, 1.0) * reach * _unit(rng, front=True)

    if kind == "line":
        path = PathConfig(line=LinePathConfig(start=point().tolist(),
                                              end=point().tolist()))
    elif kind == "arc":
        center, axis = point(), _unit(rng)
        e1 = np.cross(axis, _unit(rng))
        e1 /= np.linalg.norm(e1)
        radius = rng.uniform(0.05, 0.3) * reach
        path = PathConfig(arc=ArcPathConfig(
            center=center.tolist(), start=(center + radius * e1).tolist(),
            axis=axis.tolist(), angle_rad=float(rng.uniform(0.3, 3.0)),
        ))
    else:
        waypoints = [point()]
        for _ in range(int(rng.integers(3, 6)) - 1):
            waypoints.append(waypoints[-1] + rng.uniform(0.07, 0.3) * reach
                             * _unit(rng))
        path = PathConfig(spline=SplinePathConfig(
            waypoints=[w.tolist() for w in waypoints]))
    motor = (rng.uniform(15.0, 30.0) if rng.uniform() < 0.25
             else rng.uniform(2.0, 15.0))
    return TaskConfig(
        path=path, elbow_sign=int(rng.choice([1, -1])),
        limits=LimitsConfig(jet_force_N=float(rng.uniform(3.0, 20.0)),
                            motor_torque_Nm=float(motor)),
    )


@dataclasses.dataclass
class Outcome:
    """What became of one seed's task."""

    seed: int
    kind: str
    jet_force_N: float
    motor_torque_Nm: float
    refusal: Optional[SpacebotError] = None
    grid_points: int = 0
    bdg_s: float = float("nan")
    convex_s: float = float("nan")
    # The nominal simulation's numbers (of the BDG plan).
    summary: dict = dataclasses.field(default_factory=dict)
    jet: object = None
    motor: object = None
    jet_at_grid: float = float("nan")
    motor_at_grid: float = float("nan")
    predicted_drift_m: float = float("nan")

    @property
    def gap(self) -> float:
        return self.convex_s / self.bdg_s - 1.0

    def Line(self) -> str:
        head = (f"seed {self.seed}: {self.kind}, jets {self.jet_force_N:.2f} N, "
                f"motors {self.motor_torque_Nm:.2f} N m")
        if self.refusal is not None:
            return f"{head}: refused, {type(self.refusal).__name__}: {self.refusal}"
        s = self.summary
        return (
            f"{head}: N = {self.grid_points}, bdg {self.bdg_s:.6g} s, convex "
            f"{self.convex_s:.6g} s (gap {self.gap:+.2e}); base "
            f"{s['max_base_displacement_m']:.3g} m (predicted "
            f"{self.predicted_drift_m:.3g}), "
            f"{s['max_base_rotation_rad']:.3g} "
            f"rad, path {s['max_path_error_m']:.3g} m; jets {self.jet.ratio:.9f} "
            f"({self.jet.actuator}, {self.jet.source}; grid {self.jet_at_grid:.9f}), "
            f"motors {self.motor.ratio:.9f} ({self.motor.actuator}, "
            f"{self.motor.source}; grid {self.motor_at_grid:.9f})"
        )


def RunTask(seed: int, robot, shoulder, reach) -> Outcome:
    """Plans (both planners) and simulates one seed's task."""
    task = RandomTask(seed, shoulder, reach)
    kind = next(k for k in ("line", "arc", "spline") if getattr(task.path, k))
    out = Outcome(seed, kind, task.limits.jet_force_N, task.limits.motor_torque_Nm)
    try:
        try:
            problem = LoadTask(task, GRID_POINTS, robot=robot)
        except ConfigError as e:
            match = re.search(r"use at least (\d+) grid points", str(e))
            if not match or int(match.group(1)) > MAX_GRID_POINTS:
                raise
            problem = LoadTask(task, int(match.group(1)), robot=robot)
        bdg = PlanPath(problem, "bdg", AccuracyTarget())
        out.grid_points = len(bdg.s)
        convex = PlanPath(bdg.problem, "convex")
    except REFUSALS as e:
        out.refusal = e
        return out
    out.bdg_s, out.convex_s = bdg.duration, convex.duration
    result = Simulate(bdg, "nominal")
    out.summary = result.Summary()
    out.predicted_drift_m = PredictAccuracy(bdg).base_drift_m
    out.jet, out.motor = result.PeakDemand("jets"), result.PeakDemand("motors")
    out.jet_at_grid = result.PeakDemand("jets", "grid").ratio
    out.motor_at_grid = result.PeakDemand("motors", "grid").ratio
    return out


@pytest.fixture(scope="module")
def workspace(robot):
    """(shoulder p_BM (3,), reach [m]) of the model: where phi4's frame sits,
    and the end effector's distance from it with the arm stretched."""
    plant = robot.plant
    context = plant.CreateDefaultContext()
    shoulder = robot.arm_joints[0].frame_on_child().CalcPoseInWorld(context).translation()
    tip = robot.end_effector_frame.CalcPoseInWorld(context).translation()
    return shoulder, float(np.linalg.norm(tip - shoulder))


def test_random_task_plans_and_verifies_or_is_refused(robot, workspace, seed, request):
    out = RunTask(seed, robot, *workspace)
    print(out.Line())
    if out.refusal is not None:
        message = str(out.refusal)
        assert isinstance(out.refusal, REFUSALS)
        assert message.strip() and "Traceback" not in message
        return
    assert abs(out.gap) <= AGREEMENT, out.Line()
    s = out.summary
    # The planners keep every limit at the grid points (both sides of each).
    assert out.jet_at_grid <= MAX_DEMAND, out.Line()
    assert out.motor_at_grid <= MAX_DEMAND, out.Line()
    assert out.jet.ratio <= MAX_DEMAND, out.Line()
    assert out.motor.ratio <= MAX_DEMAND, out.Line()
    assert s["max_base_displacement_m"] <= MAX_DISPLACEMENT_M, out.Line()
    assert out.predicted_drift_m <= MAX_DISPLACEMENT_M, out.Line()
