"""The simulated jets' blocks of the verification diagram
(`spacebot.simulation.diagram.AddPlanSimulation`): the allocation of the base
hold's feedback wrench, on/off (PWM) flight and the delivered impulse."""

from __future__ import annotations

import numpy as np
from pydrake.systems.primitives import Integrator, MatrixGain, Saturation

from spacebot.simulation.pwm import CheckMinOnTimes, PeriodFromHz, PulseWidthModulator


class FeedbackAllocation:
    """The jet forces (nj,) of a feedback wrench [M; F] (6,), at every step.

    Two-way working jets only: the pseudo-inverse (for six jets the inverse),
    as in the paper.  With one-way jets the pseudo-inverse asks for negative
    forces, so the wrench is allocated by non-negative least squares
    (scipy.optimize.nnls; a two-way jet as two opposed one-way columns):
    the closest wrench the jets can push, in tens of microseconds a step.
    Failed jets give nothing.  The limits' upper ends are left to the
    Saturation block downstream.
    """

    def __init__(self, jets):
        act = jets.active
        self._nj = jets.num_jets
        self._act = np.flatnonzero(act)
        A = jets.allocation[:, act]
        two_way = ~jets.one_way[act]
        if np.all(two_way):
            self._pinv = np.linalg.pinv(A)
            self._columns = None
        else:
            self._pinv = None
            self._two = np.flatnonzero(two_way)
            self._columns = np.hstack([A, -A[:, two_way]])

    @property
    def linear_map(self):
        """The allocation as a matrix (nj, 6) when it is one (two-way working
        jets: the pseudo-inverse, zero rows for failed jets), else None."""
        if self._pinv is None:
            return None
        out = np.zeros((self._nj, self._pinv.shape[1]))
        out[self._act] = self._pinv
        return out

    def __call__(self, wrench: np.ndarray) -> np.ndarray:
        out = np.zeros(self._nj)
        if self._pinv is not None:
            out[self._act] = self._pinv @ wrench
            return out
        from scipy.optimize import nnls

        x, _ = nnls(self._columns, wrench)
        n = len(self._act)
        f = x[:n]
        f[self._two] -= x[n:]
        out[self._act] = f
        return out


def AddPulseWidthModulation(builder, forces, jets, lower, upper, options):
    """On/off jets: the saturated jet forces (an output port of nj) through a
    `spacebot.simulation.pwm.PulseWidthModulator` at options.pwm_hz; returns the port of
    the on/off forces (nj) and the modulator.

    A one-way jet is one channel 0..upper; a two-way jet two opposed
    channels, 0..upper and 0..-lower (a pair of valves), whose forces
    subtract.  A failed jet has none.  Each channel keeps its jet's minimum
    on-time.
    """
    period = PeriodFromHz(options.pwm_hz)
    CheckMinOnTimes(jets, period, "--pwm-hz", options.pwm_hz)
    channels = [(j, 1.0, upper[j]) for j in range(len(upper)) if upper[j] > 0]
    channels += [(j, -1.0, -lower[j]) for j in range(len(lower)) if lower[j] < 0]
    S = np.zeros((len(channels), len(upper)))
    for c, (j, sign, _) in enumerate(channels):
        S[c, j] = sign
    split = builder.AddSystem(MatrixGain(S))
    positive = builder.AddSystem(Saturation(np.zeros(len(channels)),
                                            np.full(len(channels), np.inf)))
    modulator = builder.AddSystem(PulseWidthModulator(
        np.array([cap for _, _, cap in channels]), period,
        np.array([jets.min_on_time_s[j] for j, _, _ in channels]),
        carry_forward=options.pwm_carry_forward))
    merge = builder.AddSystem(MatrixGain(S.T))
    builder.Connect(forces, split.get_input_port())
    builder.Connect(split.get_output_port(), positive.get_input_port())
    builder.Connect(positive.get_output_port(), modulator.get_input_port())
    builder.Connect(modulator.get_output_port(), merge.get_input_port())
    return merge.get_output_port(), modulator


def AddImpulseIntegrator(builder, forces, nj: int):
    """Adds systems integrating |F_j| of the applied jet forces (an output
    port of nj) as continuous state: the impulse [N s] each jet delivered,
    exact to the integrator's accuracy.  The positive and negative parts
    max(F, 0), max(-F, 0) are integrated apart (a MatrixGain [I; -I], one
    Saturation at [0, inf), an Integrator of 2 nj: three systems where
    |F| = max(F, 0) + max(-F, 0) took five, measured 9 us of the nominal
    diagram's 50 us an evaluation); `JetImpulse` adds them.  Returns the
    Integrator."""
    inf = np.full(2 * nj, np.inf)
    split = builder.AddSystem(MatrixGain(np.vstack([np.eye(nj), -np.eye(nj)])))
    parts = builder.AddSystem(Saturation(np.zeros(2 * nj), inf))
    integrator = builder.AddSystem(Integrator(2 * nj))
    builder.Connect(forces, split.get_input_port())
    builder.Connect(split.get_output_port(), parts.get_input_port())
    builder.Connect(parts.get_output_port(), integrator.get_input_port())
    return integrator


def JetImpulse(integrator, root_context) -> np.ndarray:
    """The impulse [N s] (nj,) each jet delivered so far, from the
    `AddImpulseIntegrator` integrator's state in root_context."""
    x = integrator.GetMyContextFromRoot(root_context).get_continuous_state_vector(
    ).CopyToVector()
    nj = len(x) // 2
    return x[:nj] + x[nj:]
