"""The lightest design by a search over the ratio of motor to jet limit.

Where every row is a jet or motor row on (S'', S'^2) without S' terms, no
first-order bound on S' applies and both end speeds are zero, scaling both
limits by c scales every feasible S'^2 profile by c, so every time by
1 / sqrt(c): T(c F, c tau) = T(F, tau) / sqrt(c) (tests/test_sizing.py checks
this law).  On the ray tau = r F the smallest F with which every task meets
its time is then in closed form,

    F(r) = F_ref max_i (T_i(F_ref, r F_ref) / T_required,i)^2,

one switching-point plan per task, and the lightest design is the minimum of
mass(r) = (w_F + w_tau r) F(r) over r alone.  The (F, tau) that meet the
times form a convex set (the cone program of `spacebot.sizing.solve` is its
description), so the mass along its boundary is unimodal in r: Brent's
bounded minimisation (scipy) on log r finds it.  F(r) comes from the
switching-point planner, which agrees with the cone program to its
tolerance; where it reports a plan "possibly not optimal" the search may
stop at a local minimum (the design still meets every time: each task is
planned at it).

Measured on the two shipped tasks at N = 1000: 28 switching-point plans
(about 0.5 s) where the cone program's solve alone took 2.3-2.7 s; the mass
is 3.2e-8 below the cone program's polished design, 4e-5 below it where two
tasks bind at the lightest (tests/test_sizing.py).
"""

from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np
from scipy.optimize import minimize_scalar

from spacebot.sizing.limits import (
    JET,
    MOTOR,
    GroupMask,
    MinimumTime,
    ReferenceLimit,
    SizingTask,
)

# Brent's tolerance on log r.  The mass is flat at a smooth minimum, so its
# error is ~ (this)^2; where two tasks' boundaries cross at the minimum (a
# kink) it is ~ this.
_LOG_RATIO_TOL = 1e-6


def Homogeneous(tasks: Sequence[SizingTask]) -> bool:
    """True when scaling both limits by c scales every task's time by
    1 / sqrt(c): every row a jet or motor row without S' terms, no finite
    first-order bound on S', and zero start and end speeds."""
    for task in tasks:
        problem, dyn = task.problem, task.problem.dynamics
        if dyn.velocity_dependent or problem.start_speed != 0 or problem.end_speed != 0:
            return False
        if np.any(np.isfinite(dyn.v_max)):
            return False
        if not np.all(GroupMask(dyn, JET) | GroupMask(dyn, MOTOR)):
            return False
    return True


class _Ray:
    """The tasks' smallest limits along rays and at the floors, each task
    planned at its own limits' scale (remembered per ratio)."""

    def __init__(self, tasks: Sequence[SizingTask]):
        self.tasks = list(tasks)
        self.jets = [ReferenceLimit(t.problem, JET) for t in self.tasks]
        self.motors = [ReferenceLimit(t.problem, MOTOR) for t in self.tasks]
        self.jet_of: dict[float, float] = {}
        # Each task's times on the rays planned: {ratio: T_i(F_ref, ratio F_ref)}.
        self.seen: list[dict[float, float]] = [{} for _ in self.tasks]

    def _smallest(self, jets, motors, scales) -> float:
        """max_i scale_i (T_i(jet_i, motor_i) / T_required,i)^2: the scale
        at which every task meets its time exactly (inf: one cannot)."""
        worst = 0.0
        for task, jet, motor, scale in zip(self.tasks, jets, motors, scales):
            time = MinimumTime(task.problem, jet, motor)
            worst = max(worst, scale * (time / task.required_time_s) ** 2)
        return worst

    def SmallestJet(self, ratio: float) -> float:
        """F(r) [N]: the smallest jet limit on the ray tau = ratio F.

        A task is planned on this ray only if it may bind here.  Its times
        on the rays already planned bound it: with r a planned ratio and r'
        this one, more motor per jet cannot slow it, so T(1, r') <= T(1, r)
        for r' >= r; and T(1, r') = sqrt(r / r') T(r / r', r) <= sqrt(r / r')
        T(1, r) for r' < r (homogeneity, then more jet).  So T(1, r') <=
        T(1, r) max(1, sqrt(r / r')).  Tasks go in order of that bound, and
        one whose bound is below the largest planned here is skipped
        (exactly: on the two shipped tasks 48 -> 28 plans, the same design)."""
        if ratio in self.jet_of:
            return self.jet_of[ratio]
        bounds = [min((t * max(1.0, math.sqrt(r / ratio)) for r, t in known.items()),
                      default=math.inf) for known in self.seen]
        worst = 0.0
        for i in np.argsort(bounds)[::-1]:
            task, jet = self.tasks[i], self.jets[i]
            if jet * (bounds[i] / task.required_time_s) ** 2 <= worst:
                continue
            time = MinimumTime(task.problem, jet, ratio * jet)
            self.seen[i][ratio] = time
            worst = max(worst, jet * (time / task.required_time_s) ** 2)
        self.jet_of[ratio] = worst
        return worst

    def Floor(self, kind: str) -> float:
        """The smallest limit of kind [N or N m] with the other unlimited."""
        unlimited = [math.inf] * len(self.tasks)
        if kind == JET:
            return self._smallest(self.jets, unlimited, self.jets)
        return self._smallest(unlimited, self.motors, self.motors)


def LightestOnRays(tasks: Sequence[SizingTask], weights: dict
                   ) -> Optional[tuple[float, float, list[float]]]:
    """(jet limit [N], motor limit [N m], each task's time there [s]) of the
    least weights[JET] F + weights[MOTOR] tau with which every task meets
    its time, for tasks that are `Homogeneous`; None where a floor is zero
    or infinite, or the times do not scale at the design (left to the cone
    program, which names the problem)."""
    ray = _Ray(tasks)
    w_jet, w_motor = weights[JET], weights[MOTOR]
    jet_floor, motor_floor = ray.Floor(JET), ray.Floor(MOTOR)
    if not all(math.isfinite(v) and v > 0 for v in (jet_floor, motor_floor)):
        return None
    # A first design on the ray through the two floors bounds the answer:
    # F >= jet_floor, tau >= motor_floor and its mass at most this one's.
    r0 = motor_floor / jet_floor
    mass0 = (w_jet + w_motor * r0) * ray.SmallestJet(r0)
    if not math.isfinite(mass0):
        return None
    lo = math.log(motor_floor / max((mass0 - w_motor * motor_floor) / w_jet, jet_floor))
    hi = math.log(max((mass0 - w_jet * jet_floor) / w_motor, motor_floor) / jet_floor)
    found = minimize_scalar(
        lambda log_ratio: (w_jet + w_motor * math.exp(log_ratio)) * ray.SmallestJet(
            math.exp(log_ratio)),
        bounds=(lo, hi), method="bounded", options={"xatol": _LOG_RATIO_TOL})
    ratio = math.exp(found.x)
    jet = ray.SmallestJet(ratio)
    # The scaling law holds to rounding: a task 1e-16 over its time scales
    # the design up by that much.  (Should the planner's times not scale,
    # the cone program decides.)
    for _ in range(3):
        times = [MinimumTime(t.problem, jet, ratio * jet) for t in ray.tasks]
        over = max(t / task.required_time_s for t, task in zip(times, ray.tasks))
        if over <= 1.0:
            return jet, ratio * jet, times
        jet *= over ** 2 * (1 + 4 * np.finfo(float).eps)
    return None
