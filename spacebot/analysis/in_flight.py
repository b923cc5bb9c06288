"""A jet failing in flight, and the rest of the motion replanned.

A plan made on the ground meets its first surprise in flight: a thruster
fails mid-motion, stuck off (no force) or stuck open (its full force, always).
`FlyWithJetFailure` flies a plan in the full nonlinear model
(`spacebot.simulation`) with the named jets failing at `JetFailure.at_s`;
after the detection delay the flight software replans the rest of the path
from the state it commands (the plan's S and S' at the first grid time at or
after detection: `Replan`, with `spacebot.planning.resume.PlanFromState` on
the problem with those jets failed or stuck, braking where the rest cannot
hold the current speed), and from then on the feedforward is the new plan's
(its jet forces allocated to the remaining jets).  With replan=False the old
plan is flown on with the jets gone, for comparison.

What it reports (`InFlightResult.Summary`, the `simulate --jet-fails` keys):
`replanned_at_s` (when the new plan took over), `replan_compute_s` (the
replanning's wall time), `completion_time_s` (when the motion ends), beside
`unfailed_time_s` (the plan with no failure) and `known_failure_time_s` (a
plan made knowing the failure from the start; null where that is refused),
and the simulation's base displacement, rotation and path error.

Where the paper is silent (spacebot's choices): the state replanned from is
the commanded one, not an estimate from sensors; the base hold (when on)
allocates to the jets that remain over the whole replanned flight (it is
told of the failure with the feedforward; before the failure it simply
leaves those jets out) and to every jet when the old plan is flown on (it
is never told); a stuck-open jet pushes its largest force along its
direction.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Optional

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from spacebot.core.errors import ConfigError, SpacebotError
from spacebot.planning import PlanPath
from spacebot.planning.plan import Plan
from spacebot.planning.resume import PlanFromState
from spacebot.planning.smooth import PlanSmooth
from spacebot.simulation.options import DEFAULT_PWM_HZ, SimulationOptions, VariantOptions
from spacebot.simulation.result import SimulationResult
from spacebot.simulation.run import Simulate

__all__ = ["STUCK", "JetFailure", "Replanning", "InFlightResult", "CheckJetFailure",
           "CheckDetectionDelay", "DetectionDelay", "FailedProblem", "Replan",
           "SplicedFeedforward", "FlyWithJetFailure"]

STUCK = ("off", "on")


@dataclasses.dataclass(frozen=True)
class JetFailure:
    """Jets (names) failing at at_s [s] into the plan: stuck "off" (no force)
    or "on" (stuck fully open); detected detection_delay_s [s] later (None:
    one control period of the base hold, `DetectionDelay`)."""

    jets: tuple
    at_s: float
    stuck: str = "off"
    detection_delay_s: Optional[float] = None


def DetectionDelay(options: SimulationOptions) -> float:
    """The default detection delay [s]: one control period of the base hold
    (its sampling period; else the on/off jets' period; else that of
    spacebot's default control rate, `DEFAULT_PWM_HZ`)."""
    if options.control_period_s is not None:
        return float(options.control_period_s)
    return 1.0 / (options.pwm_hz if options.pwm_hz is not None else DEFAULT_PWM_HZ)


def CheckDetectionDelay(delay) -> float:
    """delay [s] as a float >= 0 (ConfigError naming --detection-delay)."""
    if not (isinstance(delay, (int, float)) and math.isfinite(delay) and delay >= 0):
        raise ConfigError(f"--detection-delay must be >= 0 s, got {delay!r}")
    return float(delay)


def CheckJetFailure(plan: Plan, failure: JetFailure,
                    options: Optional[SimulationOptions] = None) -> JetFailure:
    """failure with its delay resolved; ConfigError (one line) for a jet
    that is unknown or failed already, a time outside [0, the plan's
    duration], a stuck mode other than off/on or a negative delay."""
    names = plan.problem.dynamics.jets.WorkingJets(failure.jets)
    if not names:
        raise ConfigError("--jet-fails: name at least one jet")
    at = failure.at_s
    if not (isinstance(at, (int, float)) and math.isfinite(at)
            and 0.0 <= at <= plan.duration):
        raise ConfigError(f"--at must be a time within the plan, [0, {plan.duration:.6g}] "
                          f"s, got {at!r}")
    if failure.stuck not in STUCK:
        raise ConfigError(f"--stuck must be one of {', '.join(STUCK)}, got "
                          f"{failure.stuck!r}")
    delay = failure.detection_delay_s
    if delay is None:
        delay = DetectionDelay(options or SimulationOptions())
    CheckDetectionDelay(delay)
    return dataclasses.replace(failure, jets=names, at_s=float(at),
                               detection_delay_s=float(delay))


def FailedProblem(problem, failure: JetFailure):
    """The problem with failure's jets failed (stuck off) or stuck open."""
    if failure.stuck == "on":
        return problem.WithStuckJets(failure.jets)
    return problem.WithFailedJets(failure.jets)


@dataclasses.dataclass
class Replanning:
    """What `Replan` made: the motion flown (plan: the old plan to grid
    point index, then rest), the rest alone, when it took over [s] and the
    replanning's wall time [s]."""

    plan: Plan
    rest: Plan
    index: int
    replanned_at_s: float
    compute_s: float

    @property
    def completion_time_s(self) -> float:
        return float(self.plan.duration)


def Replan(plan: Plan, failure: JetFailure) -> Optional[Replanning]:
    """The rest of plan replanned after failure (checked, `CheckJetFailure`)
    from the first grid point at or after its detection; None where the
    motion ends before.  Raises ConfigError where the remaining jets cannot
    hold the base (naming the wrench direction), InfeasibleError where the
    rest cannot be planned even braking."""
    detected = failure.at_s + failure.detection_delay_s
    index = int(np.searchsorted(plan.t, detected - 1e-12 * max(1.0, plan.duration)))
    if index >= len(plan.t) - 1:
        return None
    problem = FailedProblem(plan.problem, failure)
    started = time.perf_counter()
    # The rest by the planner that holds the task's limits: the smooth one
    # under third-order limits (its braking holds the second-order ones only).
    planner = PlanSmooth if problem.rate_limits else None
    rest = PlanFromState(problem, float(plan.s[index]), float(plan.sdot[index]), planner)
    compute = time.perf_counter() - started
    flown = Plan(
        s=plan.s, sdot=np.concatenate([plan.sdot[:index], rest.sdot]),
        sddot=np.concatenate([plan.sddot[:index], rest.sddot]),
        t=np.concatenate([plan.t[:index], plan.t[index] + rest.t]),
        method=plan.method,
        status=f"replanned at t = {plan.t[index]:.6g} s after {', '.join(failure.jets)} "
               f"failed ({failure.stuck}): {rest.status}",
        problem=plan.problem, limit_names=list(plan.limit_names))
    return Replanning(plan=flown, rest=rest, index=index,
                      replanned_at_s=float(plan.t[index]), compute_s=compute)


def SplicedFeedforward(plan: Plan, replanning: Replanning, hold_s: float):
    """The feedforward flown: plan's to the handover, then the rest's (its jet
    forces those of the failed problem's allocation), shifted to the
    handover time, then hold_s [s] of zeros."""
    old = plan.FeedforwardTrajectory()
    k = replanning.index
    breaks = np.asarray(old.get_segment_times())
    segments = int(np.searchsorted(breaks, plan.t[k] + 1e-12 * max(1.0, plan.duration))) - 1
    spliced = old.slice(0, segments) if segments > 0 else None
    rest = replanning.rest.FeedforwardTrajectory()
    jets = replanning.rest.problem.dynamics.jets
    if hold_s > 0:
        # At rest after the motion the base wrench is zero; with a jet stuck
        # open the others keep countering it (their allocation of zero).
        held = np.zeros(rest.rows())
        if jets.stuck:
            held[:jets.num_jets] = jets.Allocate(np.zeros((1, 6)))[0]
        end = rest.end_time()
        rest.ConcatenateInTime(PiecewisePolynomial.ZeroOrderHold(
            [end, end + hold_s], np.column_stack([held, held])))
    rest.shiftRight(float(plan.t[k]))
    if spliced is None:
        return rest
    spliced.ConcatenateInTime(rest)
    return spliced


@dataclasses.dataclass
class InFlightResult:
    """A flight with a jet failure (the module docstring)."""

    result: SimulationResult
    failure: JetFailure
    replanning: Optional[Replanning]
    replanned: bool
    unfailed_time_s: float
    known_failure_time_s: Optional[float]
    known_failure_note: Optional[str] = None
    replanned_asked: bool = True

    @property
    def completion_time_s(self) -> float:
        if self.replanning is None:
            return self.unfailed_time_s
        return self.replanning.completion_time_s

    def _ReplanStatus(self) -> str:
        if self.replanning is not None:
            return (f"replanned at {self.replanning.replanned_at_s:.6g} s: "
                    f"{self.replanning.rest.status}")
        if not self.replanned_asked:
            return "not replanned (the old plan flown on)"
        detected = self.failure.at_s + self.failure.detection_delay_s
        return (f"not replanned: detected at {detected:.6g} s, when the motion "
                f"ends ({self.unfailed_time_s:.6g} s)")

    def Summary(self) -> dict:
        out = self.result.Summary()
        replanning = self.replanning
        out.update({
            "jet_fails": list(self.failure.jets),
            "stuck": self.failure.stuck,
            "failure_at_s": self.failure.at_s,
            "detection_delay_s": self.failure.detection_delay_s,
            "replanned_at_s": None if replanning is None else replanning.replanned_at_s,
            "replan_compute_s": None if replanning is None else replanning.compute_s,
            "completion_time_s": self.completion_time_s,
            "unfailed_time_s": self.unfailed_time_s,
            "known_failure_time_s": self.known_failure_time_s,
            "replan_status": self._ReplanStatus(),
            # The braking's largest use of any limit (> 1: over them, the jets
            # saturating; the simulation's demand is after that saturation).
            "replan_overload": None if replanning is None
            else replanning.rest.diagnostics.braking_overload,
        })
        if self.known_failure_note:
            out["known_failure_note"] = self.known_failure_note
        return out


def FlyWithJetFailure(plan: Plan, failure: JetFailure, variant: str = "nominal",
                      options: Optional[SimulationOptions] = None,
                      replan: bool = True, known_failure: bool = True) -> InFlightResult:
    """plan flown with failure (see the module docstring), in the options of
    variant (default `VariantOptions(variant)`); replan=False: the old plan
    flown on with the jets gone.  known_failure=False: no plan made knowing
    the failure from the start (known_failure_time_s None)."""
    if options is None:
        options = VariantOptions(variant, plan.problem.actuation)
    if not plan.problem.actuation.uses_jets:
        raise ConfigError(f"--jet-fails: mode {plan.problem.actuation.name} flies with the "
                          "jets off; a jet failure applies to mode held")
    failure = CheckJetFailure(plan, failure, options)
    replanning = Replan(plan, failure) if replan else None
    known, note = None, None
    if known_failure:
        try:
            known = PlanPath(FailedProblem(plan.problem, failure), plan.method,
                             None).duration
        except SpacebotError as e:  # the failure known from the start cannot be planned
            note = " ".join(str(e).split())
    flown_options = dataclasses.replace(
        options, failing_jets=failure.jets, failing_at_s=failure.at_s,
        failing_stuck_open=failure.stuck == "on",
        hold_without_jets=failure.jets if replanning is not None else ())
    if replanning is None:
        result = Simulate(plan, variant, flown_options)
    else:
        result = Simulate(replanning.plan, variant, flown_options,
                          feedforward=SplicedFeedforward(plan, replanning,
                                                         flown_options.hold_s))
    return InFlightResult(result=result, failure=failure, replanning=replanning,
                          replanned=replanning is not None,
                          unfailed_time_s=plan.duration, known_failure_time_s=known,
                          known_failure_note=note, replanned_asked=replan)
