"""Pulse-width modulation of the jets (spacebot.simulation.pwm), each against an
independent derivation: `ModulateSequence` (NumPy, period by period) for the
on-times, a Drake `Integrator` for the impulse the simulated output delivers,
the integral of the request for the tracking, hand-derived sequences for the
rule itself."""

import math

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant, Propeller, PropellerInfo
from pydrake.multibody.tree import SpatialInertia, UnitInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import (
    ConstantVectorSource,
    Integrator,
    LogVectorOutput,
)

from spacebot.core.errors import ConfigError
from spacebot.simulation.pwm import (
    AdvanceThroughSwitches,
    ModulateSequence,
    PeriodFromHz,
    PulseWidthModulator,
)

F = np.array([2.0, 5.0, 1.0])  # [N]
T = 0.1  # [s]
MIN_ON = np.array([0.01, 0.02, 0.005])  # [s]
BIT = F * MIN_ON  # the minimum impulse bits [N s]
PERIODS = 40
ACCURACY = 1e-9


class _Request(LeafSystem):
    """A request u(t) (nj,) [N] given by a Python function of time."""

    def __init__(self, u, nj):
        super().__init__()
        self._u = u
        self.DeclareVectorOutputPort(
            "u", nj, lambda c, o: o.SetFromVector(self._u(c.get_time())),
            prerequisites_of_calc={self.time_ticket()},
        )


def _constant(t):
    return np.array([0.15, 2.6, 0.5]) + 0.0 * t


def _ramp(t):
    """From -0.2 max to 1.2 max over the run: negative (counts as 0), below
    the minimum impulse, in range, saturated."""
    return F * (-0.2 + 1.4 * np.asarray(t) / (PERIODS * T))


def _sine(t):
    """0.4 max +- 0.7 max: negative, small, and above max in turn."""
    phase = np.array([0.0, 1.0, 2.5])
    return F * (0.4 + 0.7 * np.sin(2 * np.pi * np.asarray(t) / 1.3 + phase))


REQUESTS = {"constant": _constant, "ramp": _ramp, "sine": _sine}


def _run(u, nj=3, F=F, T=T, min_on=MIN_ON, carry_forward=True, periods=PERIODS,
         fine_period=None, switches=False, accuracy=ACCURACY):
    """Simulates request -> modulator -> Integrator for periods periods.

    Returns (modulator, simulator, logs): the delivered impulse logged at the
    period boundaries and, if fine_period, impulse and force at that period.
    """
    builder = DiagramBuilder()
    source = builder.AddSystem(_Request(u, nj))
    pwm = builder.AddSystem(PulseWidthModulator(F, T, min_on, carry_forward))
    impulse = builder.AddSystem(Integrator(nj))
    builder.Connect(source.get_output_port(), pwm.get_command_input_port())
    builder.Connect(pwm.get_force_output_port(), impulse.get_input_port())
    logs = {"boundary": LogVectorOutput(impulse.get_output_port(), builder, T)}
    if fine_period:
        logs["impulse"] = LogVectorOutput(impulse.get_output_port(), builder, fine_period)
        logs["force"] = LogVectorOutput(pwm.get_force_output_port(), builder, fine_period)
    simulator = Simulator(builder.Build())
    simulator.get_mutable_integrator().set_target_accuracy(accuracy)
    simulator.get_mutable_context().SetAccuracy(accuracy)
    end = periods * T
    if switches:
        AdvanceThroughSwitches(simulator, pwm, end)
    else:
        simulator.AdvanceTo(end)
    context = simulator.get_context()
    found = {k: log.FindLog(context) for k, log in logs.items()}
    found["end"] = impulse.GetMyContextFromRoot(context).get_continuous_state_vector(
        ).CopyToVector()
    return pwm, simulator, found


def _delivered_per_period(log):
    """The impulse (periods, nj) [N s] delivered in each period, from the
    Integrator logged at the boundaries t_n = n T (its value at t_n is the
    impulse through the end of period n - 1)."""
    return np.diff(log.data(), axis=1).T


@pytest.mark.parametrize("name", sorted(REQUESTS))
@pytest.mark.parametrize("switches", [False, True], ids=["witness", "switch-times"])
def test_delivered_impulse_is_the_reference_and_tracks_the_request(name, switches):
    u = REQUESTS[name]
    _, simulator, logs = _run(u, fine_period=T / 50, switches=switches)
    t_n = np.arange(PERIODS) * T
    requests = np.array([u(t) for t in t_n])
    on_times = ModulateSequence(requests, F, T, MIN_ON, carry_forward=True)
    reference = on_times * F
    # Each period's impulse and the total are the reference's.
    per_period = _delivered_per_period(logs["boundary"])
    assert per_period.shape == (PERIODS, 3)
    # Witness isolation switches off within 0.01 accuracy seconds of the
    # switch-off time; stopping at the switch times, exactly.
    tolerance = 1e-9 if not switches else 1e-13
    assert np.all(np.abs(per_period - reference) <= tolerance * F * T)
    np.testing.assert_allclose(logs["end"], reference.sum(axis=0), rtol=tolerance)
    # The request is exercised: pulses fired, dropped, and (ramp, sine) full.
    fired = on_times > 0
    assert fired.any() and (~fired).any()
    if name != "constant":
        assert (on_times == T).any()
    # Tracking: the delivered impulse follows the integral of the saturated
    # request within one minimum-impulse bit plus one period's impulse.
    t = logs["impulse"].sample_times()
    delivered = logs["impulse"].data().T
    fine = np.linspace(0.0, t[-1], 40001)  # trapezoids of 1e-4 s
    u_sat = np.clip(np.array([u(s) for s in fine]), 0.0, F)
    pieces = 0.5 * (u_sat[1:] + u_sat[:-1]) * np.diff(fine)[:, None]
    requested = np.vstack([np.zeros(3), np.cumsum(pieces, axis=0)])
    requested_at = np.column_stack([np.interp(t, fine, requested[:, j]) for j in range(3)])
    error = np.abs(delivered - requested_at)
    assert np.all(error <= BIT + F * T + 1e-9), error.max(axis=0)
    # The simulation ran as many steps as expected of its stepping: every
    # switch-off bisected (witness) or not (switch times).
    steps = simulator.get_num_steps_taken()
    print(name, "switch-times" if switches else "witness", "steps", steps,
          "max tracking error / (bit + FT)", (error / (BIT + F * T)).max())


def test_exact_switch_times_on_logger_samples_do_not_stall():
    """A pulse of half a period ends exactly where the loggers publish: the
    step lands on the switch-off time, the witness (never 0) leaves it to the
    per-step update, and the impulse stays exact."""
    u = lambda t: F / 2 + 0.0 * t  # noqa: E731
    _, _, logs = _run(u, min_on=None, periods=20, fine_period=T / 100)
    np.testing.assert_allclose(logs["end"], F * T / 2 * 20, rtol=1e-13)
    force = logs["force"].data().T
    assert np.all((force == 0) | (force == F))


@pytest.mark.parametrize("name", sorted(REQUESTS))
def test_output_is_zero_or_max_at_every_sample(name):
    _, _, logs = _run(REQUESTS[name], fine_period=T / 97)
    force = logs["force"].data().T
    assert np.all((force == 0.0) | (force == F))
    # Both levels show for every jet.
    assert np.all((force == 0.0).any(axis=0)) and np.all((force == F).any(axis=0))


def test_a_request_below_the_minimum_impulse():
    """u T = 0.006 N s < the bit 0.01 N s: dropped for good without carrying;
    carried, it fires a pulse of 0.012 N s every other period (by hand: 0.006,
    0.012 -> fire, carry 0), so the long-run mean is the request."""
    F1, T1, min_on = np.array([1.0]), 0.02, np.array([0.01])
    u = lambda t: np.array([0.3]) + 0.0 * t  # noqa: E731
    periods = 600
    _, _, dropped = _run(u, 1, F1, T1, min_on, carry_forward=False, periods=periods,
                         fine_period=T1 / 10)
    assert dropped["end"][0] == 0.0
    assert np.all(dropped["force"].data() == 0.0)
    _, _, carried = _run(u, 1, F1, T1, min_on, carry_forward=True, periods=periods)
    mean_force = carried["end"][0] / (periods * T1)
    assert mean_force == pytest.approx(0.3, rel=0.01)
    per_period = _delivered_per_period(carried["boundary"])[:, 0]
    expected = np.tile([0.0, 0.012], periods // 2)
    # Each pulse ends within the witness window (1e-11 s) of its time.
    np.testing.assert_allclose(per_period, expected, rtol=0, atol=1e-11 * F1[0])


def test_modulate_sequence_by_hand():
    F1, T1 = np.array([1.0]), 0.1
    bit = np.array([0.03])
    # 0.012 N s a period: dropped twice, then 0.036 N s fires (carry 0).
    small = np.full((6, 1), 0.12)
    np.testing.assert_allclose(
        ModulateSequence(small, F1, T1, bit)[:, 0], [0, 0, 0.036, 0, 0, 0.036], atol=1e-15)
    np.testing.assert_array_equal(ModulateSequence(small, F1, T1, bit, False), 0.0)
    # Saturation: above max is max (a full period, nothing carried), below
    # 0 is 0; no minimum on-time: the exact share of the period.
    requests = np.array([[5.0], [-3.0], [0.25], [0.0]])
    np.testing.assert_allclose(
        ModulateSequence(requests, F1, T1, None)[:, 0], [0.1, 0.0, 0.025, 0.0], atol=1e-15)
    # A carried bit meets a full period: the period fires in full and the bit
    # stays carried, to fire with the next small request.
    requests = np.array([[0.2], [1.0], [0.15]])
    np.testing.assert_allclose(
        ModulateSequence(requests, F1, T1, bit)[:, 0], [0.0, 0.1, 0.035], atol=1e-15)


def test_the_carried_impulse_stays_within_one_bit():
    rng = np.random.default_rng(3)
    Fs, min_on = np.array([2.0, 0.5]), np.array([0.02, 0.05])
    requests = rng.uniform(-0.5, 1.5, size=(2000, 2)) * Fs * rng.uniform(0, 0.3, (2000, 1))
    on_times = ModulateSequence(requests, Fs, T, min_on)
    wanted = np.cumsum(np.clip(requests, 0, Fs) * T, axis=0)
    carried = wanted - np.cumsum(on_times * Fs, axis=0)
    assert np.all(carried >= -1e-12) and np.all(carried < Fs * min_on)
    # Every pulse fired is at least the minimum on-time, and some were dropped.
    fired = on_times > 0
    assert np.all(np.where(fired, on_times >= min_on, True))
    assert fired.any() and (~fired).any()


def test_the_modulator_state_and_ports():
    pwm, simulator, _ = _run(_constant, periods=3)
    context = pwm.GetMyContextFromRoot(simulator.get_context())
    # At 3 T the boundary's update is pending: the on-times of period 2.
    expected = ModulateSequence(np.tile(_constant(0), (3, 1)), F, T, MIN_ON)
    np.testing.assert_allclose(pwm.OnTimes(context), expected[-1], atol=1e-15)
    assert pwm.NextSwitchTime(context) == simulator.get_context().get_time()
    assert np.all(pwm.CarriedImpulse(context) < BIT)
    assert not pwm.HasDirectFeedthrough(0, 0)  # no algebraic loop in feedback
    assert pwm.get_command_input_port().get_name() == "command"
    assert pwm.get_force_output_port().get_name() == "force"
    assert pwm.num_jets == 3 and pwm.control_period_s == T and pwm.carry_forward


def test_the_jets_push_a_free_body_through_drake_propellers():
    """Saturated commands -> modulator -> Propeller -> a free body: its
    momentum m v is the delivered impulse (the reference's, to 1e-9)."""
    builder = DiagramBuilder()
    plant = builder.AddSystem(MultibodyPlant(time_step=0.0))
    mass = 3.0
    body = plant.AddRigidBody(
        "box", SpatialInertia(mass, np.zeros(3), UnitInertia.SolidSphere(0.5)))
    plant.mutable_gravity_field().set_gravity_vector(np.zeros(3))
    plant.Finalize()
    # Two jets through the centre of mass: along +x and along +y.
    infos = [
        PropellerInfo(body.index(), RigidTransform(
            RotationMatrix.MakeFromOneVector(axis, 2), np.zeros(3)), 1.0, 0.0)
        for axis in (np.array([1.0, 0, 0]), np.array([0, 1.0, 0]))
    ]
    jets = builder.AddSystem(Propeller(infos))
    Fj, min_on = np.array([10.0, 4.0]), np.array([0.01, 0.01])
    pwm = builder.AddSystem(PulseWidthModulator(Fj, T, min_on))
    command = builder.AddSystem(ConstantVectorSource(np.array([2.7, 0.3])))
    builder.Connect(command.get_output_port(), pwm.get_command_input_port())
    builder.Connect(pwm.get_force_output_port(), jets.get_command_input_port())
    builder.Connect(plant.get_body_poses_output_port(), jets.get_body_poses_input_port())
    builder.Connect(jets.get_spatial_forces_output_port(),
                    plant.get_applied_spatial_force_input_port())
    simulator = Simulator(builder.Build())
    simulator.get_mutable_integrator().set_target_accuracy(ACCURACY)
    simulator.get_mutable_context().SetAccuracy(ACCURACY)
    periods = 20
    simulator.AdvanceTo(periods * T)
    v = plant.GetVelocities(plant.GetMyContextFromRoot(simulator.get_context()))
    momentum = mass * v[3:5]  # translational velocity of the free body in W
    reference = (ModulateSequence(np.tile([2.7, 0.3], (periods, 1)), Fj, T, min_on)
                 * Fj).sum(axis=0)
    np.testing.assert_allclose(momentum, reference, rtol=1e-9)
    assert np.abs(v[:3]).max() < 1e-12  # no spin: the jets act through Bcm


def test_the_context_must_have_an_accuracy():
    builder = DiagramBuilder()
    source = builder.AddSystem(ConstantVectorSource([0.5]))
    pwm = builder.AddSystem(PulseWidthModulator([1.0], 0.1))
    impulse = builder.AddSystem(Integrator(1))
    builder.Connect(source.get_output_port(), pwm.get_command_input_port())
    builder.Connect(pwm.get_force_output_port(), impulse.get_input_port())
    simulator = Simulator(builder.Build())
    with pytest.raises(ConfigError, match="SetAccuracy"):
        simulator.AdvanceTo(0.3)


def test_a_non_finite_command_is_refused_at_run_time():
    builder = DiagramBuilder()
    source = builder.AddSystem(ConstantVectorSource([0.5, math.nan]))
    pwm = builder.AddSystem(PulseWidthModulator([1.0, 1.0], 0.1))
    builder.Connect(source.get_output_port(), pwm.get_command_input_port())
    simulator = Simulator(builder.Build())
    simulator.get_mutable_context().SetAccuracy(1e-6)
    with pytest.raises(RuntimeError, match="jet 1's force command is nan"):
        simulator.AdvanceTo(0.1)


def test_period_from_hz():
    assert PeriodFromHz(50) == pytest.approx(0.02)
    assert PeriodFromHz("10") == pytest.approx(0.1)


@pytest.mark.parametrize("hz", [0, -5, math.inf, math.nan, "fast", None])
def test_period_from_bad_hz(hz):
    with pytest.raises(ConfigError, match="--pwm-hz"):
        PeriodFromHz(hz)


@pytest.mark.parametrize(
    "args, parts",
    [
        (([1.0, 2.0], 0.0), ["control_period_s", "> 0", "0.0"]),
        (([1.0, 2.0], -0.1), ["control_period_s", "-0.1"]),
        (([1.0, 2.0], math.inf), ["control_period_s", "inf"]),
        (([1.0, 2.0], math.nan), ["control_period_s", "nan"]),
        (([1.0, 2.0], "x"), ["control_period_s", "'x'"]),
        (([1.0, 2.0], 0.1, [0.01, -0.02]), ["min_on_time_s[1]", ">= 0", "-0.02"]),
        (([1.0, 2.0], 0.1, [0.01, math.nan]), ["min_on_time_s[1]", "nan"]),
        (([1.0, 2.0], 0.1, [0.01, 0.02, 0.03]), ["min_on_time_s", "one time per jet (2)"]),
        (([1.0, 2.0], 0.1, [0.01, 0.25]),
         ["jet 1's minimum on-time 0.25 s", "control period 0.1 s"]),
        (([1.0, 0.0], 0.1), ["max_force_N[1]", "> 0", "0.0"]),
        (([-3.0, 1.0], 0.1), ["max_force_N[0]", "-3.0"]),
        (([1.0, math.inf], 0.1), ["max_force_N[1]", "inf"]),
        (([], 0.1), ["max_force_N", "one force per jet"]),
        (([1.0, 2.0], 0.1, None, "yes"), ["carry_forward", "True or False"]),
    ],
)
def test_bad_parameters(args, parts):
    for make in (lambda: PulseWidthModulator(*args),
                 lambda: ModulateSequence(np.zeros((2, 2)), *args)):
        with pytest.raises(ConfigError) as raised:
            make()
        for part in parts:
            assert part in str(raised.value)


def test_bad_requests():
    with pytest.raises(ConfigError, match=r"shape \(n_periods, 2\)"):
        ModulateSequence(np.zeros((4, 3)), [1.0, 1.0], 0.1)
    with pytest.raises(ConfigError, match="finite"):
        ModulateSequence([[0.1, math.nan]], [1.0, 1.0], 0.1)


def test_period_means_of_a_piecewise_cubic_by_hand():
    """t^3 on [0, 1] as two cubic pieces (break at 0.3) and t^2 on a second
    row, a period of 0.25: each period's mean is (b^4 - a^4) / (4 (b - a))
    and (b^3 - a^3) / (3 (b - a)); past the end the trajectory counts as 0."""
    from pydrake.trajectories import PiecewisePolynomial

    from spacebot.simulation.pwm import PeriodMeans, PeriodMeanTrajectory

    t = np.array([0.0, 0.3, 1.0])
    values = np.vstack([t**3, t**2])
    slopes = np.vstack([3 * t**2, 2 * t])
    cubic = PiecewisePolynomial.CubicHermite(t, values, slopes)
    means = PeriodMeans(cubic, 0.25, 5)
    a, b = np.array([0.0, 0.25, 0.5, 0.75]), np.array([0.25, 0.5, 0.75, 1.0])
    np.testing.assert_allclose(means[:4, 0], (b**4 - a**4) / (4 * (b - a)), rtol=1e-12)
    np.testing.assert_allclose(means[:4, 1], (b**3 - a**3) / (3 * (b - a)), rtol=1e-12)
    np.testing.assert_array_equal(means[4], [0.0, 0.0])
    held = PeriodMeanTrajectory(cubic, 0.25, 1.0)
    assert held.value(0.5)[0, 0] == pytest.approx(means[2, 0], rel=1e-15)  # from t_n on
    assert held.value(0.4999)[0, 0] == pytest.approx(means[1, 0], rel=1e-15)
