"""Pulse-width modulation of the reaction jets: force commands -> on/off forces.

Real thrusters are valves, open or shut.  `PulseWidthModulator` is a Drake
system that turns each one-way jet's continuous force command into a pulse of
its full force:

    command (nj) [N] ──► PulseWidthModulator ──► force (nj) [N], 0 or max

At every control period boundary t_n = n T it samples the command, saturated
to [0, max_force_N[j]] (a negative request counts as 0, one above the jet's
force as its force), and fires jet j for

    on_time = (request T + carried impulse) / max_force_N[j], clipped to [0, T]

from t_n; the jet is off for the rest of the period.  (A simulated plan
requests each period's planned impulse: `PeriodMeanTrajectory` holds the
plan's mean force over each period from its start, so the sample at t_n is
that mean.)  A pulse shorter than the jet's minimum on-time cannot be fired:
it is dropped.  `ModulateSequence` is
the same rule in NumPy, period by period, for analysis and as the tests'
reference.

Minimum on-time and carry_forward.  With carry_forward=True (the default)
the impulse a period could not deliver -- a dropped pulse's -- is carried into
the next period's request: a sigma-delta (error-feedback) modulator.  The
carried impulse is the requested impulse (of the saturated, sampled command)
minus the delivered one, and it stays in [0, max min_on_time), one
minimum-impulse bit (less a witness overshoot, below): a small request fires
a minimum pulse every few periods, and over time the jets deliver the
requested impulse, which is what holds the base (the plan's feedforward is
sized in impulse; a request the jets silently drop is a persistent
disturbance the base-hold loop would have to fight).
With carry_forward=False a dropped request is lost, as with a plain
deadband.  Saturation is not carried: a request above the jet's force is
clipped before it enters the modulator, so an overload is lost (as a
saturating jet loses it), not repaid later as a burst.  Only a carried bit
left over from earlier periods can meet a full period; then the period fires
in full and the rest of the bit stays carried.

How the switching stays exact in a simulation.  The force output is a function
of the discrete state only (each jet's on/off flag), never of time: between
events it is constant, so every Runge-Kutta stage of every step sees one value
and the integrators downstream integrate it without error.  A time-dependent
output, ``max if t < t_n + on_time else 0``, is not exact: Drake's
integrators evaluate the output at both ends of a step (RK3's last stage is at
the step's end), so at the switch-off instant a step ending there and a step
starting there need different values at the same time, and a step straddling
it integrates a jump that error control may not even notice (with such an
output, RK3 at accuracy 1e-9 stepped over the switch-offs in steps of a whole
period and delivered an impulse 6.7 % off).  The flags change only in events:

* the periodic update at t_n (offset 0) switches the period's pulses on;
* the switch-off is a witness function, crossing zero just after the earliest
  pending t_n + on_time.  Drake's Simulator isolates the crossing by bisection
  to within its witness window, max(working minimum step, 0.01 accuracy x 1 s),
  and switches the jet off there; the overshoot (<= the window, 1e-11 s at
  accuracy 1e-9) is known exactly and, with carry_forward, fed back into the
  next period's request, so the long-run impulse stays exact;
* a per-step update switches off, at the start of a step, every jet whose
  switch-off time has been reached exactly: a simulator stopped at
  `PulseWidthModulator.NextSwitchTime` in turn (`AdvanceThroughSwitches`)
  switches exactly on time, to rounding, and needs no bisection (10x fewer
  steps).  The witness function never returns 0, so a step ending exactly at
  a switch-off time does not trigger it (Drake's bisection would otherwise
  halve its way towards a zero it can never bracket).

pydrake cannot override DoCalcNextUpdateTime (a timed event at a time chosen
at run time), so the witness is the only way for the system itself to stop
the integrator at t_n + on_time.  Drake isolates witnesses only when the
context has an accuracy: call ``simulator.get_mutable_context().SetAccuracy``
(setting the integrator's target accuracy does not set it); the modulator
raises `ConfigError` otherwise.

Units: forces [N], times [s], impulses [N s].
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.analysis import SimulatorStatus
from pydrake.systems.framework import (
    BasicVector,
    EventStatus,
    LeafSystem,
    UnrestrictedUpdateEvent,
    WitnessFunctionDirection,
)
from pydrake.trajectories import PiecewisePolynomial

from spacebot.core.checks import CheckNumber, CheckPositive
from spacebot.core.errors import ConfigError

__all__ = [
    "PeriodFromHz", "CheckMinOnTimes", "ModulateSequence", "PeriodMeans",
    "PeriodMeanTrajectory", "PulseWidthModulator", "AdvanceThroughSwitches",
]


def PeriodFromHz(hz: float, flag: str = "--pwm-hz") -> float:
    """The control period [s] of a control rate hz [Hz] (`--pwm-hz`, or the
    option named flag).

    Refuses a frequency that is not a finite number > 0.
    """
    return 1.0 / CheckPositive(flag, hz)


def CheckMinOnTimes(jets, period: float, flag: str, hz: float) -> None:
    """Refuses (ConfigError naming flag and hz) a control period [s] shorter
    than a working jet's minimum on-time (`JetSet`): it could never fire."""
    slow = np.flatnonzero(jets.active & (jets.min_on_time_s > period))
    if slow.size:
        j = int(slow[0])
        raise ConfigError(
            f"{flag} {hz:g}: the control period {period:g} s is shorter than jet "
            f"{jets.names[j]}'s minimum on-time {jets.min_on_time_s[j]:g} s (it could "
            f"never fire); use at most {1.0 / jets.min_on_time_s[j]:g} Hz")


def _CheckParameters(max_force_N, control_period_s, min_on_time_s, carry_forward):
    """(max_force (nj,), period, min_on_time (nj,)) after validation."""
    period = CheckPositive("control_period_s", control_period_s)
    F = np.atleast_1d(np.asarray(max_force_N, dtype=float))
    if F.ndim != 1 or F.size == 0:
        raise ConfigError(
            f"max_force_N must be a vector of one force per jet, got shape {F.shape}"
        )
    for j, value in enumerate(F):
        CheckPositive(f"max_force_N[{j}]", float(value))
    nj = F.size
    if min_on_time_s is None:
        min_on = np.zeros(nj)
    else:
        min_on = np.asarray(min_on_time_s, dtype=float)
        if min_on.ndim == 0:
            min_on = np.full(nj, float(min_on))
        if min_on.shape != (nj,):
            raise ConfigError(
                f"min_on_time_s must have one time per jet ({nj}), got shape {min_on.shape}"
            )
    for j, value in enumerate(min_on):
        CheckNumber(f"min_on_time_s[{j}]", float(value), low=0.0)
        if value > period:
            raise ConfigError(
                f"jet {j}'s minimum on-time {float(value)!r} s is longer than the control "
                f"period {period!r} s: it could never fire"
            )
    if not isinstance(carry_forward, (bool, np.bool_)):
        raise ConfigError(f"carry_forward must be True or False, got {carry_forward!r}")
    return F, period, min_on


def _Decide(request, carry, F, period, min_on, carry_forward):
    """One period's on-times (nj,) [s] and the impulse carried on (nj,) [N s].

    request (nj,) [N] is saturated to [0, F]; carry (nj,) [N s] is the impulse
    carried in.
    """
    wanted = np.clip(request, 0.0, F) * period + carry
    on_time = np.clip(wanted / F, 0.0, period)
    on_time = np.where(on_time < min_on, 0.0, on_time)
    carried = wanted - on_time * F if carry_forward else np.zeros_like(wanted)
    return on_time, carried


def ModulateSequence(
    requests,
    max_force_N,
    period: float,
    min_on_time=None,
    carry_forward: bool = True,
) -> np.ndarray:
    """The on-times (n_periods, nj) [s] of a sequence of sampled requests.

    requests (n_periods, nj) [N]: each jet's force request at the period
    boundaries t_n = n period; max_force_N (nj,) [N]; period [s];
    min_on_time (nj,) [s] or None (no minimum).  The rule of
    `PulseWidthModulator` (see the module docstring): jet j delivers
    on_times[n, j] max_force_N[j] in period n, its pulse starting at t_n.
    """
    F, T, min_on = _CheckParameters(max_force_N, period, min_on_time, carry_forward)
    U = np.asarray(requests, dtype=float)
    if U.ndim == 1 and F.size == 1:
        U = U[:, None]
    if U.ndim != 2 or U.shape[1] != F.size:
        raise ConfigError(
            f"requests must have shape (n_periods, {F.size}), got {U.shape}"
        )
    if not np.all(np.isfinite(U)):
        raise ConfigError("requests must be finite forces [N]")
    on_times = np.zeros_like(U)
    carry = np.zeros(F.size)
    for n, request in enumerate(U):
        on_times[n], carry = _Decide(request, carry, F, T, min_on, carry_forward)
    return on_times


def PeriodMeans(trajectory, period: float, num_periods: int) -> np.ndarray:
    """The mean of a piecewise-cubic Drake PiecewisePolynomial over each
    control period [n T, (n + 1) T), n < num_periods: (num_periods, rows),
    exact to rounding (two-point Gauss-Legendre on every piece between the
    union of its breaks and the period boundaries; past its end the
    trajectory counts as zero).  pydrake binds no antiderivative of a
    PiecewisePolynomial, hence the quadrature."""
    end = trajectory.end_time()
    bounds = np.arange(num_periods + 1) * period
    cuts = np.union1d(bounds, np.asarray(trajectory.get_segment_times()))
    cuts = cuts[(cuts >= trajectory.start_time()) & (cuts <= min(end, bounds[-1]))]
    a, b = cuts[:-1], cuts[1:]
    mid, half = 0.5 * (a + b), 0.5 * (b - a)
    offset = half / math.sqrt(3.0)
    values = trajectory.vector_values(np.concatenate([mid - offset, mid + offset]))
    m = len(a)
    piece = (values[:, :m] + values[:, m:]) * half  # each piece's integral
    which = np.minimum((mid / period).astype(int), num_periods - 1)
    out = np.zeros((num_periods, values.shape[0]))
    np.add.at(out, which, piece.T)
    return out / period


def PeriodMeanTrajectory(trajectory, period: float, end_time: float):
    """The feedforward of on/off flight: each control period's mean of
    trajectory (a piecewise-cubic PiecewisePolynomial), held over the period
    from its start, up to end_time [s] (a Drake zero-order hold).  Sampled at
    the period boundaries by `PulseWidthModulator`, it requests each period's
    planned impulse: what a flight computer playing a plan asks of its valves
    (a sample of the force at the period's start would miss the impulse by the
    force's change over the period)."""
    n = max(1, int(math.ceil(end_time / period - 1e-9)))
    means = PeriodMeans(trajectory, period, n)
    breaks = np.arange(n + 1) * period
    return PiecewisePolynomial.ZeroOrderHold(breaks, np.vstack([means, means[-1:]]).T)


class PulseWidthModulator(LeafSystem):
    """Continuous jet force commands -> on/off jet forces (see the module docstring).

    Input port ``command`` (nj) [N]: the requested force of each one-way jet.
    Output port ``force`` (nj) [N]: each jet's force, 0 or max_force_N[j] at
    every instant (it depends on the state only: no direct feedthrough).

    max_force_N (nj,) [N] > 0; control_period_s [s] > 0; min_on_time_s (nj,)
    [s] >= 0, each at most the period, or None (no minimum); carry_forward:
    carry a dropped pulse's impulse into the next period (sigma-delta) or drop
    it.

    The simulator's context must have an accuracy (``context.SetAccuracy``):
    the switch-off times are isolated to 0.01 x accuracy seconds.
    """

    # The discrete state's blocks of nj entries.
    _ON, _T_OFF, _ON_TIME, _CARRY = range(4)

    def __init__(self, max_force_N, control_period_s: float,
                 min_on_time_s=None, carry_forward: bool = True):
        super().__init__()
        F, T, min_on = _CheckParameters(max_force_N, control_period_s, min_on_time_s,
                                        carry_forward)
        self._F, self._T, self._min_on = F, T, min_on
        self._carry_forward = bool(carry_forward)
        nj = self._nj = F.size
        # [on flag (1/0), switch-off time [s], on-time of the period [s],
        #  carried impulse [N s]], each (nj,); then the time of the last
        #  period boundary handled [s] (-inf: none yet).
        initial = np.zeros(4 * nj + 1)
        initial[-1] = -np.inf
        self._state_index = self.DeclareDiscreteState(initial)
        self._command = self.DeclareVectorInputPort("command", BasicVector(nj))
        self.DeclareVectorOutputPort(
            "force", BasicVector(nj), self._CalcForce,
            prerequisites_of_calc={self.xd_ticket()},
        )
        self.DeclarePeriodicUnrestrictedUpdateEvent(T, 0.0, self._OnPeriod)
        self.DeclarePerStepUnrestrictedUpdateEvent(self._OnStep)
        self._switch_off = self.MakeWitnessFunction(
            "pulse switch-off", WitnessFunctionDirection.kPositiveThenNonPositive,
            self._SwitchOffGuard, UnrestrictedUpdateEvent(self._OnSwitchOff),
        )

    # Parameters.
    @property
    def num_jets(self) -> int:
        return self._nj

    @property
    def max_force_N(self) -> np.ndarray:
        return self._F.copy()

    @property
    def control_period_s(self) -> float:
        return self._T

    @property
    def min_on_time_s(self) -> np.ndarray:
        return self._min_on.copy()

    @property
    def carry_forward(self) -> bool:
        return self._carry_forward

    def get_command_input_port(self):
        return self._command

    def get_force_output_port(self):
        return self.get_output_port(0)

    # Reading the state.
    def _Block(self, x, block):
        return x[block * self._nj:(block + 1) * self._nj]

    def OnTimes(self, context) -> np.ndarray:
        """The on-times (nj,) [s] decided at the last period boundary."""
        return self._Block(context.get_discrete_state(self._state_index).value(),
                           self._ON_TIME).copy()

    def CarriedImpulse(self, context) -> np.ndarray:
        """The impulse (nj,) [N s] requested and not yet delivered (with
        carry_forward; less the witness overshoot of the pulses fired)."""
        return self._Block(context.get_discrete_state(self._state_index).value(),
                           self._CARRY).copy()

    def NextSwitchTime(self, context) -> float:
        """The earliest pending switch-off time [s] after the context's time,
        else the next period boundary; the context's time itself when it is a
        period boundary whose update the simulator has not yet handled (Drake
        handles the update events of a step's end at the start of the next
        step: ``simulator.AdvanceTo(t)`` at time t handles them).  A simulator
        advanced to it in turn (``simulator.AdvanceTo(min(
        modulator.NextSwitchTime(c), t_end))``, c the modulator's context)
        switches every jet off exactly on time, with no witness isolation."""
        t = context.get_time()
        x = context.get_discrete_state(self._state_index).value()
        if x[-1] < t and self._NextBoundary(np.nextafter(t, -np.inf)) == t:
            return t  # the boundary's update is still pending (see above)
        on, t_off = self._Block(x, self._ON) > 0, self._Block(x, self._T_OFF)
        pending = t_off[on & (t_off > t)]
        boundary = self._NextBoundary(t)
        return float(min(pending.min(), boundary)) if pending.size else boundary

    def _NextBoundary(self, t: float) -> float:
        """The first period boundary after t [s], as Drake's periodic events
        compute it (ceil(t / T) T, else the next: the boundaries are k T
        rounded, whose quotient by T can round either way)."""
        k = math.ceil(t / self._T)
        return k * self._T if k * self._T > t else (k + 1) * self._T

    # Output.
    def _CalcForce(self, context, output):
        x = context.get_discrete_state(self._state_index).value()
        output.SetFromVector(np.where(self._Block(x, self._ON) > 0, self._F, 0.0))

    # Events.  Simultaneous events share one state buffer, in turn (per-step,
    # periodic, witness): every handler reads the buffer, so they compose.
    def _Pending(self, x):
        """Jets on with a pulse that ends inside the period (on flag set and
        on-time < period), and their switch-off times."""
        on = (self._Block(x, self._ON) > 0) & (self._Block(x, self._ON_TIME) < self._T)
        return on, self._Block(x, self._T_OFF)

    def _SwitchOffDue(self, t, x) -> bool:
        """Switches off (in x) the jets whose switch-off time t has reached;
        with carry_forward, feeds their overshoot back.  True if any."""
        on, t_off = self._Pending(x)
        due = on & (t >= t_off)
        if not due.any():
            return False
        nj = self._nj
        x[self._ON * nj:(self._ON + 1) * nj][due] = 0.0
        if self._carry_forward:
            carry = x[self._CARRY * nj:(self._CARRY + 1) * nj]
            carry[due] -= (t - t_off[due]) * self._F[due]
        return True

    def _Buffer(self, state):
        return state.get_mutable_discrete_state(self._state_index)

    def _OnStep(self, context, state):
        vector = self._Buffer(state)
        x = vector.value().copy()
        if not self._SwitchOffDue(context.get_time(), x):
            return EventStatus.DidNothing()
        vector.SetFromVector(x)
        return EventStatus.Succeeded()

    def _OnSwitchOff(self, context, event, state):
        vector = self._Buffer(state)
        x = vector.value().copy()
        self._SwitchOffDue(context.get_time(), x)
        vector.SetFromVector(x)
        return EventStatus.Succeeded()

    def _OnPeriod(self, context, state):
        t = context.get_time()
        request = self._command.Eval(context)
        bad = ~np.isfinite(request)
        if bad.any():
            j = int(np.flatnonzero(bad)[0])
            raise RuntimeError(
                f"PulseWidthModulator: jet {j}'s force command is {float(request[j])!r} "
                f"at t = {t!r} s"
            )
        vector = self._Buffer(state)
        x = vector.value().copy()
        self._SwitchOffDue(t, x)
        nj = self._nj
        carry = x[self._CARRY * nj:(self._CARRY + 1) * nj]
        on_time, carried = _Decide(request, carry, self._F, self._T, self._min_on,
                                   self._carry_forward)
        x[self._ON * nj:(self._ON + 1) * nj] = on_time > 0
        x[self._T_OFF * nj:(self._T_OFF + 1) * nj] = t + on_time
        x[self._ON_TIME * nj:(self._ON_TIME + 1) * nj] = on_time
        x[self._CARRY * nj:(self._CARRY + 1) * nj] = carried
        x[-1] = t
        vector.SetFromVector(x)
        return EventStatus.Succeeded()

    # The switch-off witness.
    def DoGetWitnessFunctions(self, context):
        if context.get_accuracy() is None:
            raise ConfigError(
                "PulseWidthModulator needs the simulator's context accuracy to switch "
                "its jets off on time: call simulator.get_mutable_context()."
                "SetAccuracy(accuracy) (the switch-off times are isolated to "
                "0.01 x accuracy seconds; the integrator's target accuracy does not "
                "set it)"
            )
        return [self._switch_off]

    def _SwitchOffGuard(self, context) -> float:
        """> 0 up to and at the earliest pending switch-off time, < 0 after it;
        never 0 (a step that ends exactly at the switch-off time leaves it to
        the per-step update).  The period when nothing is pending."""
        x = context.get_discrete_state(self._state_index).value()
        on, t_off = self._Pending(x)
        if not on.any():
            return self._T
        remaining = float(t_off[on].min()) - context.get_time()
        return remaining if remaining < 0 else max(remaining, 1e-300)


def AdvanceThroughSwitches(simulator, modulators, boundary_time: float):
    """Advances simulator to boundary_time [s], stopping at every period
    boundary and switch-off time of modulators (a `PulseWidthModulator` of
    the simulated diagram, or a list of them): every jet then switches
    exactly on time, without the witness isolation (and its bisection steps).

    Returns the last ``SimulatorStatus``.  The context still needs an accuracy
    (see the module docstring).
    """
    if isinstance(modulators, PulseWidthModulator):
        modulators = [modulators]
    root = simulator.get_context()
    contexts = [(m, m.GetMyContextFromRoot(root)) for m in modulators]
    status = None
    stalled = False
    while status is None or root.get_time() < boundary_time:
        t = root.get_time()
        stop = min([boundary_time] + [m.NextSwitchTime(c) for m, c in contexts])
        if stop == t:
            if stalled:
                raise RuntimeError(
                    f"AdvanceThroughSwitches: no progress at t = {t!r} s"
                )
            stalled = True
        else:
            stalled = False
        status = simulator.AdvanceTo(stop)
        if (not status.succeeded()
                or status.reason() != SimulatorStatus.ReturnReason.kReachedBoundaryTime):
            break
    return status
