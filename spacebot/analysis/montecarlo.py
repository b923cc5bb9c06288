"""Monte Carlo dispersion campaigns: will the plan hold on the real spacecraft?

A campaign plans a task once (with a control margin R, `spacebot.dynamics.margins`),
then simulates the plan in closed loop (`spacebot.simulation.run.Simulate`, a
sampled base hold on noisy, delayed measurements) on N dispersed plants:
every body's mass, inertia and centre of mass (a payload held at the end
effector with spreads of its own), every jet's direction and thrust, possibly
a jet that fails unknown to the plan (`DispersionConfig`).
Each run is judged against named requirements (`RequirementsConfig`).

Seeds.  Run i draws everything from its own seed, ``RunSeed(seed, i)`` (a
`numpy.random.SeedSequence` of (seed, i)), so a run does not depend on the
others, on the number of workers or on the order runs finish:
``RerunOne(spec, RunSeed(seed, i))`` reproduces run i bit for bit, alone.
A payload's draws come from a stream of their own (`PAYLOAD_STREAM`), so a task
with a payload draws every other body, jet and delay as the task without it.

Statistics.  With k successes in n runs the success rate's one-sided lower
confidence bound at confidence C is the exact binomial (Clopper-Pearson)

    p_lo = B^-1(1 - C; k, n - k + 1)         (B: the beta distribution),

which for k = n is (1 - C)^(1/n): 0 failures in 59 runs give 0.95 at 95 %,
in 852 runs 0.9973 at 90 % (Hanson & Beard, NASA/TP-2010-216447).  The
percentiles are order statistics: the p-th percentile reported is x_(j), the
j-th smallest of the n runs, with j the smallest index for which x_(j) bounds
the true p-quantile from above with confidence C (P(x_(j) >= q_p) =
BinomCDF(j - 1; n, p) >= C); with too few runs for that, the largest run,
and the confidence it does have is reported (`percentile_confidence`).
For 852 runs the P99.73 is the largest run, at 90 %.

`RunMonteCarlo` runs a campaign on any executor (`spacebot.core.jobs.RunJobs`: a
process pool, a Dask client's ``get_executor()``, or here); `MonteCarloResult`
holds the per-run table, `Summary()` the command line's JSON and
`Save(out)` writes runs.csv and summary.json atomically.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import logging
import math
import os
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from spacebot.analysis.in_flight import FlyWithJetFailure, JetFailure
from spacebot.config.studies import (
    DEFAULT_DISPERSIONS_URL,
    DispersionConfig,
    RequirementsConfig,
    check_dispersion_config,
    load_dispersion_config,
)
from spacebot.config.task import load_task_config
from spacebot.core.checks import CheckInteger, CheckNumber
from spacebot.core.errors import ConfigError, InfeasibleError
from spacebot.core.files import atomic_write_csv, atomic_write_text, make_output_folder
from spacebot.core.jobs import Progress, RunJobs
from spacebot.dynamics.actuation import ParseActuation
from spacebot.dynamics.margins import CheckMargin
from spacebot.planning import PlanPath
from spacebot.search import LoadTask
from spacebot.simulation.options import SimulationOptions
from spacebot.simulation.run import Simulate

_logger = logging.getLogger(__name__)

METRICS = ("max_base_displacement_m", "max_base_rotation_rad", "max_path_error_m")
"""The metrics with a requirement on every task (`RequirementsConfig`'s fields)."""
POSE_METRIC = "max_orientation_error_rad"
"""The metric with a requirement on pose paths only (nan on position paths)."""
PERCENTILES = (("p50", 0.50), ("p95", 0.95), ("p9973", 0.9973))
DEFAULT_CONFIDENCE = 0.9
# Gaussian spreads are truncated at this many standard deviations.
TRUNCATE_SIGMA = 3.0
# A jet saturates where its demand exceeds its limit by more than rounding.
_SATURATED = 1.0 + 1e-9
PAYLOAD_STREAM = 1
"""The payload's draws: numpy's default_rng of SeedSequence(run_seed,
spawn_key=(PAYLOAD_STREAM,)), a stream independent of the run's own."""
FAILURE_STREAM = 2
"""The in-flight jet failure's draws (`DrawInFlightFailure`), likewise."""


@dataclasses.dataclass(frozen=True)
class CampaignSpec:
    """What every run of a campaign shares (plain data: it pickles).

    task: the task file (path or package:// URL).  grid_points, method:
    the plan's.  margin: the control margin R in [0, 1).  failed_jets: jets
    the plan knows are off (names).  dispersions: the spreads and the
    requirements.  payload_mass_kg: the payload's mass instead of the task's
    (`LoadTask`; 0: none; None: the task's).
    """

    task: str
    margin: float = 0.0
    dispersions: DispersionConfig = dataclasses.field(default_factory=DispersionConfig)
    grid_points: int = 1000
    method: Optional[str] = None
    failed_jets: tuple = ()
    payload_mass_kg: Optional[float] = None


@dataclasses.dataclass(frozen=True)
class RunResult:
    """One run's outcome: its seed, whether it met the requirements, the
    metrics [m, rad, m], the jets' largest demand over capability, how long
    some jet was saturated [s], the impulse [N s] and propellant [kg] (nan
    without Isp) the jets spent, the jet that failed (-1: none) and the
    sensor delay [s]; on a pose path the tool's orientation error [rad]
    (nan on a position path); the simulated payload's mass [kg] (nan: no
    payload)."""

    index: int
    seed: int
    success: bool
    max_base_displacement_m: float
    max_base_rotation_rad: float
    max_path_error_m: float
    max_jet_demand_over_capability: float
    saturation_time_s: float
    total_impulse_Ns: float
    propellant_kg: float
    failed_jet: int
    sensor_delay_s: float
    requirement_use: float
    max_orientation_error_rad: float = math.nan
    payload_mass_kg: float = math.nan
    # A jet failing in flight (`DrawInFlightFailure`): its index (-1: none),
    # when [s], when the rest was replanned [s] (nan: not replanned) and when
    # the motion ended [s].
    in_flight_failed_jet: int = -1
    failure_at_s: float = math.nan
    replanned_at_s: float = math.nan
    completion_time_s: float = math.nan


CSV_COLUMNS = tuple(f.name for f in dataclasses.fields(RunResult))


def RunSeed(seed: int, index: int) -> int:
    """The seed of run index (>= 0) of a campaign of seed (>= 0): 32 bits of
    `numpy.random.SeedSequence(seed, spawn_key=(index,))`, independent of
    every other run's."""
    state = np.random.SeedSequence(int(seed), spawn_key=(int(index),)).generate_state(1)
    return int(state[0])


def _truncated(rng: np.random.Generator, sigma: float, size=None) -> np.ndarray:
    """Gaussian draws of standard deviation sigma, clipped at TRUNCATE_SIGMA."""
    bound = TRUNCATE_SIGMA * sigma
    return np.clip(rng.normal(0.0, 1.0, size) * sigma, -bound, bound)


def DrawRunOptions(dispersions: DispersionConfig, run_seed: int, body_names: Sequence[str],
                   jet_names: Sequence[str], plan_duration_s: float = 0.0,
                   planned_failed: Sequence[str] = (), payload_body: Optional[str] = None):
    """The `SimulationOptions` of one run: everything drawn from
    numpy's default_rng(run_seed) in a fixed order (per body: mass,
    inertia, centre of mass; per jet: tilt, thrust; the failed jet; the
    delay), then the simulation's own seeded draws (tilt axes, noise) from
    run_seed.  body_names: the bodies (their order fixes the draws);
    jet_names: the jets, file order; planned_failed: jets the plan already
    flies without, not drawn to fail (they give no force anyway).

    payload_body: the name of the payload's body (None: none), left out of
    the bodies' draws and drawn from its own stream (`PAYLOAD_STREAM`; mass,
    inertia, centre of mass), so the other draws are those of the same
    bodies without it."""
    d = dispersions
    rng = np.random.default_rng(run_seed)
    mass, inertia, com = {}, {}, {}
    for name in body_names:
        if name == payload_body:
            continue
        mass[name] = float(_truncated(rng, d.mass_fraction))
        inertia[name] = float(_truncated(rng, d.inertia_fraction))
        com[name] = _truncated(rng, d.com_offset_m, 3)
    if payload_body is not None:
        payload = np.random.default_rng(
            np.random.SeedSequence(int(run_seed), spawn_key=(PAYLOAD_STREAM,)))
        f_mass = float(_truncated(payload, d.payload_mass_fraction))
        f_shape = float(_truncated(payload, d.inertia_fraction))
        mass[payload_body] = f_mass
        # Its inertia is its mass times its shape's: it scales with the drawn
        # mass, and inertia_fraction stays for the shape's (the mass
        # distribution's) own uncertainty, as on every other body.
        inertia[payload_body] = (1.0 + f_mass) * (1.0 + f_shape) - 1.0
        # Its body frame has E's axes: the offset is per axis of E.
        com[payload_body] = _truncated(payload, d.payload_com_m, 3)
    nj = len(jet_names)
    tilts = np.abs(_truncated(rng, d.jet_misalignment_rad, nj))
    thrust = 1.0 + _truncated(rng, d.jet_thrust_fraction, nj)
    fails = rng.uniform() < d.failed_jet_probability
    known = set(planned_failed)
    working = [j for j, n in enumerate(jet_names) if n not in known]
    failed = working[int(rng.integers(len(working)))] if fails and working else -1
    period = 1.0 / d.control_rate_hz
    delay = period * math.floor(rng.uniform(0.0, d.sensor_delay_max_s) / period + 0.5)
    options = SimulationOptions(
        attitude_control=True,
        attitude_bandwidth_rad_s=d.attitude_bandwidth_rad_s,
        joint_kp=d.joint_kp,
        joint_kd=d.joint_kd,
        seed=run_seed,
        body_mass_errors=mass,
        body_inertia_errors=inertia,
        body_com_offsets_m=com,
        jet_tilts_rad=tuple(tilts.tolist()),
        jet_thrust_scales=tuple(thrust.tolist()),
        silent_jets=(jet_names[failed],) if failed >= 0 else (),
        control_period_s=period,
        sensor_delay_s=delay,
        attitude_noise_rad=d.attitude_noise_rad,
        position_noise_m=d.position_noise_m,
        rate_noise_rad_s=d.rate_noise_rad_s,
        velocity_noise_m_s=d.velocity_noise_m_s,
        pwm_hz=d.pwm_hz,
        accuracy=1e-6,
    )
    options.check()
    return options, failed


def DrawInFlightFailure(dispersions: DispersionConfig, run_seed: int,
                        jet_names: Sequence[str], plan_duration_s: float,
                        planned_failed: Sequence[str] = ()):
    """The jet (index into jet_names, -1: none) failing in flight in run
    run_seed and when [s] (uniform over the plan), from a stream of its own
    (`FAILURE_STREAM`: the run's other draws are those of a campaign without
    it); jets the plan already flies without are not drawn."""
    rng = np.random.default_rng(
        np.random.SeedSequence(int(run_seed), spawn_key=(FAILURE_STREAM,)))
    fails = rng.uniform() < dispersions.jet_failure_probability
    working = [j for j, n in enumerate(jet_names) if n not in set(planned_failed)]
    jet = int(working[int(rng.integers(len(working)))]) if working else -1
    at = float(rng.uniform(0.0, plan_duration_s))
    return (jet, at) if fails and jet >= 0 else (-1, math.nan)


@functools.lru_cache(maxsize=4)
def _campaign_plan(task: str, grid_points: int, method: Optional[str], margin: float,
                   failed_jets: tuple, payload_mass_kg: Optional[float] = None):
    """The plan of a campaign, once a process (each worker plans it itself:
    Drake objects do not pickle; planning is deterministic, so every worker
    has the same plan, bit for bit).  payload_mass_kg: `LoadTask`'s."""
    problem = LoadTask(task, num_points=grid_points, failed_jets=failed_jets,
                       payload_mass_kg=payload_mass_kg)
    return PlanPath(problem.WithMargin(margin), method)


def CampaignPlan(spec: CampaignSpec):
    """The `Plan` every run of spec simulates."""
    return _campaign_plan(spec.task, spec.grid_points, spec.method, spec.margin,
                          tuple(spec.failed_jets), spec.payload_mass_kg)


def CampaignPayloadMass(spec: CampaignSpec) -> Optional[float]:
    """The payload's nominal mass a campaign plans with [kg]: spec's
    payload_mass_kg when given, else the task's payload's, None when the task
    has none."""
    if spec.payload_mass_kg is not None:
        return float(spec.payload_mass_kg)
    payload = load_task_config(spec.task).payload
    return None if payload is None else float(payload.mass_kg)


def _saturation_time(result) -> float:
    """How long [s] some jet's demand (feedforward + feedback) exceeded its
    limit, on the log samples."""
    demand = result.jet_feedforward + result.jet_feedback
    over = (demand > result.jet_upper_N * _SATURATED + 1e-12) | (
        demand < result.jet_lower_N * _SATURATED - 1e-12)
    return float(result.sample_durations_s[np.any(over, axis=1)].sum())


def RunOne(spec: CampaignSpec, index: int, run_seed: int) -> RunResult:
    """Run index of a campaign, drawn from run_seed (see `RunSeed`)."""
    plan = CampaignPlan(spec)
    robot = plan.problem.robot
    plant = robot.plant
    bodies = [plant.get_body(i).name()
              for i in plant.GetBodyIndices(robot.base_body.model_instance())]
    payload = robot.payload
    options, failed = DrawRunOptions(spec.dispersions, run_seed, bodies,
                                     list(robot.jets.names), plan.duration,
                                     planned_failed=spec.failed_jets,
                                     payload_body=None if payload is None else payload.name)
    jet, at = DrawInFlightFailure(spec.dispersions, run_seed, list(robot.jets.names),
                                  plan.duration, planned_failed=spec.failed_jets)
    flight = None
    if jet >= 0:
        failure = JetFailure((robot.jets.names[jet],), at, "off",
                             detection_delay_s=options.control_period_s)
        try:
            flight = FlyWithJetFailure(plan, failure, "model-error", options,
                                       known_failure=False)
        except (ConfigError, InfeasibleError):  # the rest cannot hold the base or be
            # planned: flown on, unplanned (replanned_at_s nan)
            flight = FlyWithJetFailure(plan, failure, "model-error", options, replan=False,
                                       known_failure=False)
        result = flight.result
    else:
        result = Simulate(plan, "model-error", options)
    req = spec.dispersions.requirements
    metrics = METRICS if result.orientation_error is None else METRICS + (POSE_METRIC,)
    values = {m: float(getattr(result, m)) for m in metrics}
    use = max(values[m] / getattr(req, m) for m in metrics)
    propellant = result.propellant_kg
    return RunResult(
        index=int(index), seed=int(run_seed), success=bool(use <= 1.0), **values,
        max_jet_demand_over_capability=float(result.max_jet_demand_over_capability),
        saturation_time_s=_saturation_time(result),
        total_impulse_Ns=float(result.total_impulse_Ns),
        propellant_kg=math.nan if propellant is None else float(propellant),
        failed_jet=failed, sensor_delay_s=float(options.sensor_delay_s),
        requirement_use=float(use),
        payload_mass_kg=math.nan if payload is None else float(
            payload.mass_kg * (1.0 + options.body_mass_errors[payload.name])),
        in_flight_failed_jet=jet, failure_at_s=at,
        replanned_at_s=math.nan if flight is None or flight.replanning is None
        else flight.replanning.replanned_at_s,
        completion_time_s=plan.duration if flight is None else flight.completion_time_s,
    )


def _run_job(spec: CampaignSpec, index: int, seed: int) -> RunResult:
    """The job of `RunMonteCarlo` (module level: it pickles)."""
    return RunOne(spec, index, RunSeed(seed, index))


def ClopperPearsonLower(successes: int, runs: int, confidence: float) -> float:
    """The exact one-sided lower confidence bound of a success probability
    from successes of runs (Clopper-Pearson): B^-1(1 - C; k, n - k + 1), 0
    for k = 0, (1 - C)^(1/n) for k = n."""
    from scipy.stats import beta

    k, n = int(successes), int(runs)
    CheckConfidence(confidence)
    if not (n > 0 and 0 <= k <= n):
        raise ConfigError(f"need 0 <= successes <= runs and runs > 0, got {k} of {n}")
    if k == 0:
        return 0.0
    if k == n:
        return float((1.0 - confidence) ** (1.0 / n))
    return float(beta.ppf(1.0 - confidence, k, n - k + 1))


def OrderStatisticIndex(runs: int, p: float, confidence: float) -> tuple[int, float]:
    """(j, c): the smallest 1-based index j whose order statistic x_(j) of runs
    samples bounds the p-quantile from above with confidence c >=
    confidence (c = BinomCDF(j - 1; runs, p)); j = runs, with the confidence
    it has, when no index does."""
    from scipy.stats import binom

    j = np.arange(1, runs + 1)
    c = binom.cdf(j - 1, runs, p)
    ok = np.flatnonzero(c >= confidence)
    k = int(ok[0]) if ok.size else runs - 1
    return k + 1, float(c[k])


def CheckConfidence(confidence) -> float:
    """confidence as a float in (0, 1); ConfigError otherwise."""
    return CheckNumber("--confidence", confidence, low=0.0, high=1.0, low_open=True,
                       high_open=True)


def CheckRuns(runs) -> int:
    """runs as an int >= 1; ConfigError otherwise."""
    return CheckInteger("--runs", runs, 1)


@dataclasses.dataclass
class MonteCarloResult:
    """A campaign's runs (in run order) and what it was.

    runs: `RunResult` (n,).  seed, confidence: the campaign's.  spec: what the
    runs share.  plan_time_s: the plan's duration [s].
    """

    spec: CampaignSpec
    seed: int
    confidence: float
    plan_time_s: float
    runs: list

    def Column(self, name: str) -> np.ndarray:
        """One field of every run (n,)."""
        return np.array([getattr(r, name) for r in self.runs], dtype=float)

    @property
    def num_runs(self) -> int:
        return len(self.runs)

    @property
    def successes(self) -> int:
        return int(sum(r.success for r in self.runs))

    def Percentile(self, name: str, p: float) -> float:
        """The order-statistic p-percentile of a metric (see the module text)."""
        j, _ = OrderStatisticIndex(self.num_runs, p, self.confidence)
        return float(np.sort(self.Column(name))[j - 1])

    @property
    def worst(self) -> RunResult:
        """The run that came nearest to (or furthest beyond) a requirement
        (largest metric over requirement; the first of equals)."""
        return self.runs[int(np.argmax(self.Column("requirement_use")))]

    def Summary(self) -> dict:
        """The command line's JSON (plain Python)."""
        n = self.num_runs
        out = {
            "task": self.spec.task,
            "runs": n,
            "seed": int(self.seed),
            "margin": float(self.spec.margin),
            "payload_mass_kg": CampaignPayloadMass(self.spec),
            "plan_time_s": float(self.plan_time_s),
            "confidence": float(self.confidence),
            "successes": self.successes,
            "success_rate": self.successes / n,
            "success_lower_bound": ClopperPearsonLower(self.successes, n, self.confidence),
        }
        metrics = METRICS
        if not np.any(np.isnan(self.Column(POSE_METRIC))):  # a pose path
            metrics = METRICS + (POSE_METRIC,)
        for key, p in PERCENTILES:
            out[key] = {m: self.Percentile(m, p) for m in metrics}
        out["percentile_confidence"] = {
            key: OrderStatisticIndex(n, p, self.confidence)[1] for key, p in PERCENTILES}
        out["worst_seed"] = int(self.worst.seed)
        out["worst_run"] = int(self.worst.index)
        out["requirements"] = dataclasses.asdict(self.spec.dispersions.requirements)
        out["peak_saturation_time_s"] = float(self.Column("saturation_time_s").max())
        out["max_jet_demand_over_capability"] = float(
            self.Column("max_jet_demand_over_capability").max())
        impulse = self.Column("total_impulse_Ns")
        propellant = self.Column("propellant_kg")
        out["total_impulse_Ns"] = {"p50": self.Percentile("total_impulse_Ns", 0.5),
                                   "max": float(impulse.max())}
        out["propellant_kg"] = None if np.any(np.isnan(propellant)) else {
            "p50": self.Percentile("propellant_kg", 0.5), "max": float(propellant.max())}
        out["failed_jet_runs"] = int(np.count_nonzero(self.Column("failed_jet") >= 0))
        return out

    def Save(self, out: "str | os.PathLike") -> tuple[Path, Path]:
        """Writes out/runs.csv (one row a run, `CSV_COLUMNS`) and
        out/summary.json, each atomically; returns their paths."""
        folder = make_output_folder(out)
        table = np.array([[float(getattr(r, c)) for c in CSV_COLUMNS] for r in self.runs])
        csv = atomic_write_csv(folder / "runs.csv", CSV_COLUMNS, table, fmt="%.17g")
        summary = atomic_write_text(
            folder / "summary.json", json.dumps(_plain(self.Summary()), indent=2) + "\n")
        return csv, summary


def _plain(value):
    """nan and inf as null (strict JSON)."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def MakeCampaignSpec(task: "str | os.PathLike", margin: float = 0.0,
                     dispersions: "DispersionConfig | str | os.PathLike | None" = None,
                     grid_points: int = 1000, method: Optional[str] = None,
                     failed_jets: Sequence[str] = (),
                     payload_mass_kg: Optional[float] = None) -> CampaignSpec:
    """What every run of a campaign shares, checked: margin in [0, 1);
    dispersions a `DispersionConfig`, a dispersion file, or None for
    models/dispersions.yaml; payload_mass_kg >= 0 the payload's mass instead
    of the task's (0: none; None: the task's)."""
    margin = CheckMargin(margin)
    if payload_mass_kg is not None:
        payload_mass_kg = CheckNumber("--payload-mass", payload_mass_kg, low=0.0)
    task = os.fspath(task)
    actuation = ParseActuation(load_task_config(task).mode, task)
    if not actuation.uses_jets:
        raise ConfigError(
            f"{task}: montecarlo disperses the jets' attitude hold (mode held); this "
            f"task is mode {actuation.name}, with the jets off")
    if dispersions is None:
        dispersions = load_dispersion_config(DEFAULT_DISPERSIONS_URL)
    elif not isinstance(dispersions, DispersionConfig):
        dispersions = load_dispersion_config(dispersions)
    else:
        check_dispersion_config(dispersions)
    return CampaignSpec(task=task, margin=margin, dispersions=dispersions,
                        grid_points=int(grid_points), method=method,
                        failed_jets=tuple(failed_jets), payload_mass_kg=payload_mass_kg)


def RunCampaign(spec: CampaignSpec, seed: int, indices: Sequence[int], executor=None,
                progress: Optional[Progress] = None) -> list:
    """The `RunResult` of runs indices (each drawn from `RunSeed`(seed, i)), in
    that order, on executor (`spacebot.core.jobs.RunJobs`)."""
    return RunJobs(_run_job, [(spec, int(i), int(seed)) for i in indices], executor,
                   progress, what="Monte Carlo runs")


def CheckSeed(seed) -> int:
    """seed as an int >= 0; ConfigError otherwise."""
    return CheckInteger("--seed", seed, 0)


def RunMonteCarlo(task: "str | os.PathLike", runs: int, seed: int = 0, margin: float = 0.0,
                  dispersions: "DispersionConfig | str | os.PathLike | None" = None,
                  executor=None, progress: Optional[Progress] = None,
                  confidence: float = DEFAULT_CONFIDENCE, grid_points: int = 1000,
                  method: Optional[str] = None, failed_jets: Sequence[str] = (),
                  payload_mass_kg: Optional[float] = None) -> MonteCarloResult:
    """A campaign of runs closed-loop simulations of task's plan.

    task: a task file or package:// URL.  runs >= 1; seed >= 0 (run i's seed
    is `RunSeed`(seed, i)).  margin: the control margin R in [0, 1).
    dispersions: a `DispersionConfig`, a dispersion file, or None for
    models/dispersions.yaml.  executor: where the runs go (`RunJobs`: None
    here; a process pool; a Dask client's ``get_executor()``); the results
    do not depend on it.  progress(done, total) after each run.
    confidence in (0, 1): of the success bound and the percentiles.
    payload_mass_kg: the payload's mass instead of the task's [kg] (0: none;
    `LoadTask`).
    """
    runs = CheckRuns(runs)
    seed = CheckSeed(seed)
    confidence = CheckConfidence(confidence)
    spec = MakeCampaignSpec(task, margin, dispersions, grid_points, method, failed_jets,
                            payload_mass_kg)
    plan = CampaignPlan(spec)  # here first: a bad task fails before any job
    _logger.info("campaign: %d runs of a %.4g s plan (margin %g)", runs, plan.duration,
                 spec.margin)
    results = RunCampaign(spec, seed, range(runs), executor, progress)
    return MonteCarloResult(spec=spec, seed=seed, confidence=confidence,
                            plan_time_s=float(plan.duration), runs=list(results))


def RerunOne(spec: CampaignSpec, run_seed: int, index: int = 0) -> RunResult:
    """One run of spec from its seed (a campaign's ``worst_seed``): the same
    numbers as in the campaign, bit for bit."""
    return RunOne(spec, index, int(run_seed))


__all__ = [
    "CSV_COLUMNS", "CampaignPayloadMass", "CampaignPlan", "CampaignSpec", "CheckConfidence",
    "CheckRuns", "CheckSeed", "MakeCampaignSpec", "RunCampaign",
    "ClopperPearsonLower", "DrawRunOptions", "METRICS", "MonteCarloResult", "POSE_METRIC",
    "OrderStatisticIndex", "PAYLOAD_STREAM", "FAILURE_STREAM", "DrawInFlightFailure",
    "PERCENTILES", "RequirementsConfig",
    "RerunOne", "RunMonteCarlo", "RunOne", "RunResult", "RunSeed",
]
