"""How `Simulate` steps the diagram through a plan, and when it logs.

The feedforward T*(t) jumps at the plan's grid times (S'' does), and a
Runge-Kutta step evaluates its input at both of its ends.  A step that ends
exactly at a jump would see the next interval's value there (a piecewise
polynomial takes the right segment at a break), one that straddles it sees
both: either costs O(step x jump) of error, which error control can only
shrink with many small steps.  So the simulator stops at every grid time
t_k, and each source whose values jump there plays one interval at a time
(`IntervalPieces`, through `TrajectorySource.UpdateTrajectory` at the
stop): every step lies on one interval's own smooth cubic, its end value
included.  (Before, the simulator also stopped at t_k - delta and crossed
the jump in a step of delta: one more step per interval, whose error was
O(delta x jump).)

The logs are forced, not periodic: a periodic log event ends an integrator
step at every log time, so the loggers publish where the simulator stops
anyway -- at the start, at every grid time t_k, with the commands' values
before the jump logged at t_k - delta (delta = 1e-6 of the shortest
interval; the state there is the state at t_k, off by O(delta)), and, where
the stops would be further apart than the log period (a coarse grid, the
hold after the plan), at equally spaced times in between.

Measured on the reference plan (N = 1000, 2.986 s simulated, accuracy 1e-6):
3503 integrator steps and 10 539 derivative evaluations with a log event
every 2 ms; 2150 steps and 6489 evaluations with the logs at the stops and
the delta step; 1151 steps and 3492 evaluations one interval at a time
(integration 169 -> 115 ms nominal, 193 -> 133 ms with the PD base hold,
interleaved in one process).  The nominal base stays within 1e-9 m and
2e-9 rad each way; the PD variant's metrics move by 1e-7 relative (the
integrator's accuracy is 1e-6).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.systems.framework import TriggerType
from pydrake.systems.primitives import LogVectorOutput

from spacebot.simulation.pwm import AdvanceThroughSwitches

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
    at_grid (M,): True at a plan grid time (where the sources' next piece
    starts; the values before it are logged at t_k - delta)."""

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


def IntervalPieces(trajectory, t: np.ndarray) -> list:
    """trajectory (a PiecewisePolynomial whose breaks include the grid times
    t (N,)) cut at the grid times: N pieces, piece k its segments from t_k
    to t_{k+1} (the last one, from t_{N-1} to its end; None if it ends
    there)."""
    breaks = np.asarray(trajectory.get_segment_times())
    scale = max(1.0, float(np.max(np.abs(breaks))))
    starts = np.searchsorted(breaks, np.asarray(t) - 1e-12 * scale)
    if not np.allclose(breaks[starts], t, rtol=0, atol=1e-9 * scale):
        raise AssertionError("the feedforward's breaks miss a grid time")
    ends = np.append(starts[1:], len(breaks) - 1)
    return [trajectory.slice(int(a), int(b - a)) if b > a else None
            for a, b in zip(starts, ends)]


def StepThroughPlan(simulator, diagram, schedule: StopSchedule, modulator=None,
                    sources=()) -> None:
    """Advances simulator along schedule from its context's time, forcing a
    publish (the logs) at the start, at every stop and, with the values
    before the jump, at every grid time.

    modulator: the diagram's pulse-width modulator(s), whose switch times it
    stops at (`AdvanceThroughSwitches`), or None.  sources: (TrajectorySource,
    `IntervalPieces` of its trajectory) pairs, played one interval at a time
    (the sources keep the last piece played: a diagram is simulated once).
    """
    context = simulator.get_mutable_context()

    def advance(stop):
        if modulator is None:
            simulator.AdvanceTo(stop)
        else:
            AdvanceThroughSwitches(simulator, modulator, stop)

    def play(k):
        """Interval k's pieces into the sources (a change of the systems,
        which the context's caches do not see: the caller sets the time)."""
        for source, pieces in sources:
            if k < len(pieces) and pieces[k] is not None:
                source.UpdateTrajectory(pieces[k])

    k = 0
    play(k)
    context.SetTime(context.get_time())  # the sources' outputs are stale
    diagram.ForcedPublish(context)
    for stop, grid in zip(schedule.times.tolist(), schedule.at_grid.tolist()):
        advance(stop)
        if grid:
            # Back to exactly the simulator's time after (its next AdvanceTo
            # refuses a context whose time moved).
            now = context.get_time()
            context.SetTime(now - schedule.delta)
            diagram.ForcedPublish(context)  # the commands' values before it
            k += 1
            play(k)
            context.SetTime(now)  # also marks the sources' outputs stale
        diagram.ForcedPublish(context)
