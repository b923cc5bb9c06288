"""How `Simulate` steps the diagram through a plan, and when it logs.

The feedforward T*(t) jumps at the plan's grid times (S'' does), and a
Runge-Kutta step evaluates its input at both of its ends.  A step that ends
exactly at a jump sees the next interval's value there (a piecewise
polynomial takes the right segment at a break), one that straddles it sees
both: either costs O(step x jump) of error, which error control can only
shrink with many small steps.  So the simulator stops at t_k - delta, then at
t_k, for every grid time t_k (delta = 1e-6 of the shortest interval): every
step lies on one interval's smooth cubic, except a step of delta whose error
is O(delta x jump).  (Crossing delta by one explicit Euler step instead saves
two derivative evaluations, but the simulator then needs an Initialize, which
costs as much: measured 123 us against 160 us for the step.)

The logs are forced, not periodic: a periodic log event ends an integrator
step at every log time, so the loggers publish where the simulator stops
anyway -- at the start, at every grid time t_k and just before it, at
t_k - delta (the commands jump there: both their values are logged), and,
where the stops would be further apart than the log period (a coarse grid,
the hold after the plan), at equally spaced times in between.

Measured on the reference plan (N = 1000, 2.986 s simulated, accuracy 1e-6):
3503 integrator steps and 10 539 derivative evaluations with a log event
every 2 ms; 2154 steps and 6543 evaluations with the logs at the stops (2059
samples); the nominal base stays within 1e-9 m and 2e-9 rad either way.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.systems.framework import TriggerType
from pydrake.systems.primitives import LogVectorOutput

from spacebot.pwm import AdvanceThroughSwitches

LOG_GAP_S = 0.01
"""The longest time between two log samples when no log period is given [s]:
the grid times of a plan of 1000 points are 2-3 ms apart, the hold after it
has none."""


def LogAtStops(port, builder):
    """A VectorLogSink on port that logs only when `StepThroughPlan` forces it
    (no periodic event that would end an integrator step)."""
    return LogVectorOutput(port, builder, publish_triggers={TriggerType.kForced})


@dataclasses.dataclass(frozen=True)
class StopSchedule:
    """Where the simulator stops and logs: times (M,) [s], increasing, and
    at_grid (M,): True at a plan grid time (approached by the delta step)."""

    times: np.ndarray
    at_grid: np.ndarray
    delta: float

    @classmethod
    def Make(cls, t: np.ndarray, end: float,
             log_period: float | None = None) -> StopSchedule:
        """The stops of a plan with grid times t (N,) simulated to end [s]:
        every grid time after the first and, in every gap between stops longer
        than log_period (default `LOG_GAP_S`), equally spaced ones no further
        apart than that."""
        log_period = LOG_GAP_S if log_period is None else log_period
        t = np.asarray(t, dtype=float)
        delta = 1e-6 * float(np.min(np.diff(t)))
        # Stops in between stay before t_k - delta (a period below 4 delta
        # would put one past it).
        log_period = max(log_period, 4.0 * delta)
        knots = np.append(t, end) if end > t[-1] else t
        gaps = np.diff(knots)
        pieces = np.maximum(1, np.ceil(gaps / log_period * (1 - 1e-12)).astype(int))
        # Gap k gives pieces[k] stops: start_k + gap_k j / pieces[k], j = 1..,
        # the last one the next knot exactly.
        gap_of = np.repeat(np.arange(len(gaps)), pieces)
        j = np.arange(len(gap_of)) - np.repeat(np.cumsum(pieces) - pieces, pieces) + 1
        times = knots[gap_of] + gaps[gap_of] * j / pieces[gap_of]
        last = j == pieces[gap_of]
        times[last] = knots[1:]
        at_grid = last & (gap_of + 1 < len(t))  # the end of the hold is no grid time
        return cls(times, at_grid, delta)


def StepThroughPlan(simulator, diagram, schedule: StopSchedule, modulator=None) -> None:
    """Advances simulator along schedule from its context's time, forcing a
    publish (the logs) at the start, at every stop and just before every grid
    time.

    modulator: the diagram's pulse-width modulator(s), whose switch times it
    stops at (`AdvanceThroughSwitches`), or None.
    """
    context = simulator.get_mutable_context()

    def advance(stop):
        if modulator is None:
            simulator.AdvanceTo(stop)
        else:
            AdvanceThroughSwitches(simulator, modulator, stop)

    diagram.ForcedPublish(context)
    for stop, grid in zip(schedule.times.tolist(), schedule.at_grid.tolist()):
        if grid:  # the interval's own cubic up to t_k - delta, then the jump
            advance(stop - schedule.delta)
            diagram.ForcedPublish(context)  # the commands' values before it
        advance(stop)
        diagram.ForcedPublish(context)
