"""spacebot's speed against the peers, all measured in one run.

    python -m benchmarks.run --out benchmarks/results [--repeats 5] [--quick]

(from the repository root; `make bench` runs it).  Measures (medians over
repeats, after one untimed warm-up call):

* path dynamics (inverse kinematics + m*, b*) against N;
* switching-point (BDG) and convex plan time for N in {100, 1000, 10000}:
  the cone program (``convex_*``, program "socp") and the linear program
  (``convex_lp_*``, program "auto"), with where their time goes (build,
  prune, solve, post);
* end to end (path dynamics + planning) against the ``toppra`` library on the
  same problem (same inverse dynamics, jet and motor limits, grid), with the
  optimal times;
* Drake's `Toppra` on the case its class accepts (welded-base arm, joint
  torque limits, joint-space path);
* the nominal simulation's real-time factor, with the verification bounds;
* the reference task on the paper's six jets and on the 16-jet one-way
  layout: end to end by both planners, facet rows, allocation, propellant;
* `size` on the two shipped tasks (problems + `SizeTasks`).

Writes ``results.md`` (tables, `benchmarks.report`) and ``results.json`` (every
number) into the output folder, atomically, with the machine they were
measured on; a full run (not ``--quick``) also writes the same tables to
``docs/benchmarks.md`` (``--docs PATH`` elsewhere, ``--docs ""`` not at all).
Each row of results.json is a flat dict of numbers: times [s] as ``<name>_s``
(wall) and ``<name>_cpu_s``, optimal times as ``<name>_time_s``, relative
differences as ``<name>_vs_<other>``.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import importlib.metadata
import json
import logging
import math
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from benchmarks import peers
from benchmarks.cases import JointCase, PoseTaskCase, SimulationBounds, Suite, TaskCase
from benchmarks.report import CheckTargets, DocsPage, Markdown
from spacebot import sizing
from spacebot.analysis.montecarlo import DrawRunOptions, RunSeed
from spacebot.config.files import REFERENCE_TASK_URL
from spacebot.config.studies import load_dispersion_config
from spacebot.config.task import PayloadConfig, ShapeConfig, load_task_config
from spacebot.core.files import atomic_write_text
from spacebot.dynamics.actuation import CalcPathDynamics
from spacebot.dynamics.rows import UniformGrid
from spacebot.kinematics.solve import SolvePathKinematics
from spacebot.planning import (
    AccuracyTarget,
    LoadTask,
    PlanBdg,
    PlanConvex,
    PlanPath,
    PlanToAccuracy,
    PredictAccuracy,
)
from spacebot.planning.clearance import PathClearance, SceneOf
from spacebot.search import FindMotion, RefineOptions
from spacebot.simulation.options import VariantOptions
from spacebot.simulation.run import Simulate
from spacebot.system.model import MakeSpaceRobot

_logger = logging.getLogger("benchmarks")

TOPPRA_SCHEMES = ("interpolation", "collocation")
DRAKE_SCHEMES = ("interpolation", "collocation")


class Timing(float):
    """A median wall time [s] (the float) with the median CPU time of the
    process beside it (`cpu`, [s]; the machine may be shared: CPU time leaves
    out waiting for a core, not a core slowed by its neighbours)."""

    cpu: float


def timed(fn, repeats: int) -> tuple[Timing, list[float], object]:
    """Median wall time [s] of fn() over repeats calls after one warm-up (with
    its median CPU time as .cpu), all the wall times, and the last result."""
    result = fn()
    walls, cpus = [], []
    for _ in range(repeats):
        started, started_cpu = time.perf_counter(), time.process_time()
        result = fn()
        walls.append(time.perf_counter() - started)
        cpus.append(time.process_time() - started_cpu)
    return _median_timing(walls, cpus), walls, result


def _median_timing(walls: list[float], cpus: list[float]) -> Timing:
    """The `Timing` of the medians of walls and cpus [s]."""
    out = Timing(statistics.median(walls))
    out.cpu = statistics.median(cpus)
    return out


def timed_pair(fn_a, fn_b, repeats: int) -> tuple[Timing, Timing, object, object]:
    """`timed` of two calls taken in turn (a, b, a, b, ...; each warmed up
    once): both see the same moments of a shared machine, whose speed here
    varies by up to 2x within minutes, so their ratio is the machine's noise
    divided out.  Returns (Timing a, Timing b, last result a, last result b)."""
    result_a, result_b = fn_a(), fn_b()
    runs = {"a": ([], []), "b": ([], [])}
    for _ in range(repeats):
        for key, fn in (("a", fn_a), ("b", fn_b)):
            started, started_cpu = time.perf_counter(), time.process_time()
            result = fn()
            runs[key][0].append(time.perf_counter() - started)
            runs[key][1].append(time.process_time() - started_cpu)
            if key == "a":
                result_a = result
            else:
                result_b = result
    return (_median_timing(*runs["a"]), _median_timing(*runs["b"]), result_a,
            result_b)


def timed_parts(plan, repeats: int) -> tuple[Timing, dict, object]:
    """`timed` of a convex plan, with the medians [s] of where its time went
    (its diagnostics): build (limit curve, pruning, program), prune, solve
    (the solver's calls) and post (after the program: the rescale, the plan).
    """
    seen = []

    def run():
        started = time.perf_counter()
        result = plan()
        seen.append((time.perf_counter() - started, result.diagnostics))
        return result

    timing, _, result = timed(run, repeats)
    seen = seen[1:]  # not the warm-up
    parts = {
        "build": statistics.median(d.build_time_s for _, d in seen),
        "prune": statistics.median(d.prune_time_s or 0.0 for _, d in seen),
        "solve": statistics.median(d.solve_time_s for _, d in seen),
        "post": statistics.median(total - d.plan_time_s for total, d in seen),
    }
    return timing, parts, result


def timing_row(name: str, timing: Timing) -> dict:
    """{name_s: wall, name_cpu_s: CPU} of one timing [s]."""
    return {f"{name}_s": timing, f"{name}_cpu_s": timing.cpu}


def machine() -> dict:
    """What the numbers were measured on."""
    cpu = platform.processor() or "unknown"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    versions = {}
    for name in ("drake", "numpy", "scipy", "toppra"):
        try:
            versions[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            versions[name] = None
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count()
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "usable_cores": usable,
        "load_average_at_start": list(os.getloadavg()),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "versions": versions,
        "date_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(
            timespec="seconds"
        ),
    }


def BenchPathDynamics(task: TaskCase, suite: Suite) -> list[dict]:
    """Inverse kinematics and m*, b* against N."""
    rows = []
    for N in suite.dynamics_sizes:
        s = UniformGrid(task.path.length, N)
        t_kin, _, kin = timed(
            lambda: SolvePathKinematics(task.robot, task.path, s, task.elbow_sign),
            suite.repeats,
        )
        t_dyn, _, _ = timed(lambda: CalcPathDynamics(task.robot, kin), suite.repeats)
        rows.append({
            "N": N, "kinematics_s": t_kin, "dynamics_s": t_dyn,
            "total_s": t_kin + t_dyn, "per_point_us": 1e6 * (t_kin + t_dyn) / N,
            "total_cpu_s": t_kin.cpu + t_dyn.cpu,
        })
        _logger.info("path dynamics N=%d: %.4f s", N, t_kin + t_dyn)
    return rows


def BenchPlanning(task: TaskCase, suite: Suite) -> list[dict]:
    """BDG and the convex planner on one problem each N (dynamics not timed),
    with the limits held at the grid points (as toppra holds them); bdg_held_s:
    BDG holding them inside every interval too (`HoldInsideIntervals`)."""
    rows = []
    for N in suite.sizes:
        problem = task.MakeProblem(N)
        t_bdg, _, bdg = timed(lambda: PlanBdg(problem, hold_inside_intervals=False),
                              suite.repeats)
        t_held, _, held = timed(lambda: PlanBdg(problem), suite.repeats)
        row = {"N": N, "bdg_s": t_bdg, "bdg_cpu_s": t_bdg.cpu, "bdg_time_s": bdg.duration,
               "bdg_held_s": t_held, "bdg_held_time_s": held.duration}
        if N <= suite.convex_max_n:
            t_cvx, parts, cvx = timed_parts(
                lambda: PlanConvex(problem, hold_inside_intervals=False,
                                   program="socp"),
                max(1, suite.repeats // 2))
            row.update({
                "convex_s": t_cvx, "convex_cpu_s": t_cvx.cpu,
                "convex_time_s": cvx.duration,
                "convex_vs_bdg": cvx.duration / bdg.duration - 1.0,
                "convex_build_s": parts["build"], "convex_solve_s": parts["solve"],
            })
            # The linear program (program "auto": the cone program where it
            # cannot be certified); convex_lp_socp: 1 when it fell back.
            t_lp, parts, lp = timed_parts(
                lambda: PlanConvex(problem, hold_inside_intervals=False,
                                   program="auto"),
                suite.repeats)
            d = lp.diagnostics
            row.update({
                "convex_lp_s": t_lp, "convex_lp_cpu_s": t_lp.cpu,
                "convex_lp_time_s": lp.duration,
                "convex_lp_vs_bdg": lp.duration / bdg.duration - 1.0,
                "convex_lp_vs_convex": lp.duration / cvx.duration - 1.0,
                "convex_lp_build_s": parts["build"], "convex_lp_prune_s": parts["prune"],
                "convex_lp_solve_s": parts["solve"], "convex_lp_post_s": parts["post"],
                "convex_lp_solves": d.solves, "convex_lp_socp": int(d.program == "socp"),
                "convex_lp_sides_kept": d.sides_kept,
                "convex_lp_sides_total": d.sides_total,
            })
        rows.append(row)
        _logger.info("planning N=%d: bdg %.4f s", N, t_bdg)
    return rows


def BenchEndToEnd(task: TaskCase, suite: Suite) -> list[dict]:
    """spacebot (IK + m*, b* + BDG) against toppra (its path and constraint
    on spacebot's IK and inverse dynamics + TOPPRA) on one problem."""
    rows = []
    for N in suite.sizes:
        # The grid planner: toppra, too, holds the limits at the grid points.
        t_ours, _, plan = timed(
            lambda: PlanBdg(task.MakeProblem(N), hold_inside_intervals=False),
            suite.repeats)
        lower, upper = plan.problem.dynamics.lower[0], plan.problem.dynamics.upper[0]
        row = {"N": N, **timing_row("spacebot", t_ours), "spacebot_time_s": plan.duration}
        if N <= suite.toppra_max_n and peers.toppra_available():
            repeats = max(1, suite.repeats // 2) if N > 1000 else suite.repeats
            for scheme in TOPPRA_SCHEMES:
                # spacebot and toppra in turn, so that the speed-up compares
                # the same moments of the machine (the spacebot column stays
                # the timing above).
                t_pair, t_peer, _, (T, _) = timed_pair(
                    lambda: PlanBdg(task.MakeProblem(N), hold_inside_intervals=False),
                    lambda: peers.SolveToppraLibrary(
                        task.robot, task.path, N, lower, upper, task.elbow_sign,
                        discretization=scheme,
                    ),
                    repeats,
                )
                row[f"spacebot_beside_{scheme}_s"] = float(t_pair)
                row[f"spacebot_beside_{scheme}_cpu_s"] = t_pair.cpu
                row.update(timing_row(f"toppra_{scheme}", t_peer))
                row[f"toppra_{scheme}_time_s"] = T
                row[f"toppra_{scheme}_vs_spacebot"] = T / plan.duration - 1.0
            spline = peers.SplineJointPath(task.robot, task.path, N, task.elbow_sign)
            T, _ = peers.SolveToppraLibrary(
                task.robot, task.path, N, lower, upper, joint_path=spline
            )
            row["toppra_spline_path_time_s"] = T
            row["toppra_spline_path_vs_spacebot"] = T / plan.duration - 1.0
            # Against the spacebot runs taken in turn with toppra's.
            row["speedup_vs_toppra"] = (row["toppra_interpolation_s"]
                                        / row["spacebot_beside_interpolation_s"])
            # toppra's CPU time over spacebot's (the speed-up, load-independent).
            row["speedup_vs_toppra_cpu"] = (row["toppra_interpolation_cpu_s"]
                                            / row["spacebot_beside_interpolation_cpu_s"])
        rows.append(row)
        _logger.info("end to end N=%d: %.4f s", N, t_ours)
    return rows


def BenchDrakeToppra(task: TaskCase, case: JointCase, suite: Suite) -> list[dict]:
    """Drake's Toppra on its case, against spacebot and toppra on the same."""
    robot, path = task.robot, case.MakePath()
    rows = []
    for N in suite.drake_sizes:
        t_ours, _, plan = timed(
            lambda: PlanBdg(case.MakeProblem(robot, path, N), hold_inside_intervals=False),
            suite.repeats)
        row = {"N": N, **timing_row("spacebot", t_ours), "spacebot_time_s": plan.duration}
        for scheme in DRAKE_SCHEMES:
            t_drake, _, (T, _) = timed(
                lambda: peers.SolveDrakeToppraOnGrid(
                    robot, path, N, case.motor_torque_Nm, scheme
                ),
                suite.repeats,
            )
            row.update(timing_row(f"drake_{scheme}", t_drake))
            row[f"drake_{scheme}_time_s"] = T
            row[f"drake_{scheme}_vs_spacebot"] = T / plan.duration - 1.0
        lower, upper = plan.problem.dynamics.lower[0], plan.problem.dynamics.upper[0]
        if peers.toppra_available():
            t_peer, _, (T, _) = timed(
                lambda: peers.SolveToppraLibrary(robot, path, N, lower, upper),
                max(1, suite.repeats // 2),
            )
            row.update({**timing_row("toppra_interpolation", t_peer),
                        "toppra_interpolation_time_s": T,
                        "toppra_interpolation_vs_spacebot": T / plan.duration - 1.0})
        rows.append(row)
        _logger.info("drake toppra N=%d: %.4f s", N, row["drake_interpolation_s"])
    return rows


def SimulationTimings(results: list, totals: list[float]) -> dict:
    """The timing keys of a simulation row from repeated `Simulate` results
    and their whole-call times [s]: medians (integration_s, simulate_call_s,
    the real-time factors), the fastest repeat (integration_min_s,
    real_time_factor_best) and the integrator's work, the same in every
    repeat (integrator_steps, derivative_evaluations): what the machine's
    load does not change."""
    r = results[-1]
    simulated = float(r.t[-1])
    row = {"simulated_s": simulated,
           "integration_s": statistics.median(x.wall_time_s for x in results),
           "simulate_call_s": statistics.median(totals),
           "integration_min_s": min(x.wall_time_s for x in results),
           "integrator_steps": r.integrator_steps,
           "derivative_evaluations": r.derivative_evaluations}
    row["real_time_factor"] = simulated / row["integration_s"]
    row["real_time_factor_whole_call"] = simulated / row["simulate_call_s"]
    row["real_time_factor_best"] = simulated / row["integration_min_s"]
    return row


def BenchSimulation(task: TaskCase, suite: Suite,
                    bounds: SimulationBounds = SimulationBounds()) -> list[dict]:
    """Real-time factors of the N = 1000 plan's simulations, with the bounds."""
    plan = PlanBdg(task.MakeProblem(1000))
    runs = [("nominal", a) for a in suite.accuracies] + [
        ("model-error", VariantOptions("model-error").accuracy)
    ]
    rows = []
    for variant, accuracy in runs:
        options = VariantOptions(variant, accuracy=accuracy)
        results, totals = [], []
        for _ in range(max(1, suite.simulation_repeats)):
            started = time.perf_counter()
            results.append(Simulate(plan, variant, options))
            totals.append(time.perf_counter() - started)
        r = results[-1]
        row = {"variant": variant, "accuracy": accuracy,
               **SimulationTimings(results, totals)}
        for key, _ in bounds.items():
            row[key] = getattr(r, key)
        row["meets_bounds"] = bool(
            variant == "nominal" and all(row[k] <= bound for k, bound in bounds.items())
        )
        rows.append(row)
        _logger.info(
            "simulation %s %g: rtf %.1f", variant, accuracy, row["real_time_factor"]
        )
    rows.append(BenchCampaignRun(plan, suite, bounds))
    return rows


SIZING_TASKS = ("package://spacebot/tasks/reference.yaml",
                "package://spacebot/tasks/line.yaml")


def BenchSizing(suite: Suite, num_points: int = 1000,
                required_time_s: float = 3.0) -> list[dict]:
    """`size` on the two shipped tasks (SIZING_TASKS, required_time_s each):
    both path problems, then `SizeTasks`, timed apart."""
    robot = MakeSpaceRobot()
    problems = lambda: [LoadTask(url, num_points, robot) for url in SIZING_TASKS]  # noqa: E731
    t_problems, _, built = timed(problems, max(1, suite.repeats // 2))
    tasks = sizing.MakeSizingTasks(built, [required_time_s] * len(built))
    t_size, _, report = timed(lambda: sizing.SizeTasks(tasks),
                              max(1, min(3, suite.repeats)))
    summary = report.Summary()
    row = {"tasks": " + ".join(url.rsplit("/", 1)[-1] for url in SIZING_TASKS),
           "N": num_points, **timing_row("problems", t_problems),
           **timing_row("size", t_size),
           "total_s": float(t_problems) + float(t_size),
           "min_jet_force_N": summary["min_jet_force_N"],
           "min_motor_torque_Nm": summary["min_motor_torque_Nm"],
           "lightest_jet_force_N": summary["lightest"]["jet_force_N"],
           "lightest_motor_torque_Nm": summary["lightest"]["motor_torque_Nm"]}
    _logger.info("sizing: %.3f s", row["total_s"])
    return [row]
def BenchCampaignRun(plan, suite: Suite, bounds: SimulationBounds) -> dict:
    """Run 0 of a Monte Carlo campaign (`spacebot.analysis.montecarlo`, the default
    dispersions): the sampled base hold on noisy, delayed measurements, joint
    PD, dispersed masses and jets; the same keys as the other rows."""
    robot = plan.problem.robot
    plant = robot.plant
    bodies = [plant.get_body(i).name()
              for i in plant.GetBodyIndices(robot.base_body.model_instance())]
    options, _ = DrawRunOptions(load_dispersion_config(), RunSeed(0, 0), bodies,
                                list(robot.jets.names))
    results, totals = [], []
    for _ in range(max(1, suite.simulation_repeats)):
        started = time.perf_counter()
        results.append(Simulate(plan, "model-error", options))
        totals.append(time.perf_counter() - started)
    r = results[-1]
    row = {"variant": "montecarlo-run", "accuracy": options.accuracy,
           **SimulationTimings(results, totals)}
    for key, _ in bounds.items():
        row[key] = getattr(r, key)
    row["meets_bounds"] = False  # dispersed: the bounds are the nominal plan's
    _logger.info("simulation montecarlo-run: rtf %.1f", row["real_time_factor"])
    return row


THRUSTER_LAYOUTS = (("paper, 6 two-way", "package://spacebot/tasks/reference.yaml"),
                    ("RCS-16, one-way", "package://spacebot/tasks/reference_rcs16.yaml"))


def BenchThrusters(suite: Suite, num_points: int = 1000) -> list[dict]:
    """The reference task on each layout of THRUSTER_LAYOUTS: end to end
    (IK + m*, b* + facet rows + planning, limits at the grid points) by
    switching points and by convex, the facet rows, the plan's allocation
    and propellant, and the nominal simulation."""
    rows = []
    for layout, url in THRUSTER_LAYOUTS:
        task = TaskCase.Load(url)
        t_bdg, _, bdg = timed(
            lambda: PlanBdg(task.MakeProblem(num_points), hold_inside_intervals=False),
            suite.repeats)
        t_cvx, _, cvx = timed(
            lambda: PlanConvex(task.MakeProblem(num_points), hold_inside_intervals=False,
                               program="auto"),
            max(1, suite.repeats // 2))
        held = PlanBdg(task.MakeProblem(num_points))
        started = time.perf_counter()
        propellant = held.Propellant()
        allocation = time.perf_counter() - started
        sim = Simulate(held, "nominal")
        dyn = held.problem.dynamics
        rows.append({
            "layout": layout, "N": num_points, "jets": dyn.jets.num_jets,
            "facets": dyn.jets.Facets().num_rows, "facets_kept": dyn.num_jet_rows,
            **timing_row("bdg", t_bdg), **timing_row("convex", t_cvx),
            "bdg_time_s": bdg.duration, "convex_vs_bdg": cvx.duration / bdg.duration - 1,
            "allocation_s": allocation,
            "total_impulse_Ns": propellant["total_impulse_Ns"],
            "propellant_kg": propellant["propellant_kg"],
            "max_base_displacement_m": sim.max_base_displacement_m,
            "max_base_rotation_rad": sim.max_base_rotation_rad,
            "real_time_factor": sim.real_time_factor,
        })
        _logger.info("thrusters %s: bdg %.4f s, convex %.4f s", layout, t_bdg, t_cvx)
    base = rows[0]
    for row in rows:
        row["bdg_vs_6_jets"] = row["bdg_s"] / base["bdg_s"]
        row["convex_vs_6_jets"] = row["convex_s"] / base["convex_s"]
    return rows


def BenchArms(suite: Suite, num_points: int = 1000) -> list[dict]:
    """The 7-DOF arm's pose task (`PoseTaskCase`) end to end at num_points:
    the pose path, its IK with the redundancy resolution, m*, b*, then BDG
    (limits at the grid points); convex for the agreement."""
    task = PoseTaskCase.Load()
    t_bdg, _, bdg = timed(
        lambda: PlanBdg(task.MakeProblem(num_points), hold_inside_intervals=False),
        suite.repeats)
    t_kin, _, problem = timed(lambda: task.MakeProblem(num_points), suite.repeats)
    cvx = PlanConvex(problem, hold_inside_intervals=False)
    row = {"task": "arm7_pose", "N": num_points,
           "joints": task.robot.num_arm_joints, **timing_row("arm7_end_to_end", t_bdg),
           **timing_row("arm7_problem", t_kin), "bdg_time_s": bdg.duration,
           "convex_vs_bdg": cvx.duration / bdg.duration - 1}
    _logger.info("arms: 7-DOF end to end %.4f s", t_bdg)
    return [row]


def BenchAccuracy(suite: Suite) -> list[dict]:
    """The default plan (its grid refined to the accuracy target,
    `spacebot.planning.accuracy`, with its summary and predicted errors)
    against a plan on exactly 1000 points with its summary as before the
    prediction (its predicted drift taken outside the timing): on the reference task
    (no refinement: the cost of the prediction) and on the random campaign's
    two seeds that drift near full stretch (tests/test_campaign.py)."""
    # The campaign's seeded task generator lives with its test.
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from test_campaign import RandomTask

    robot = MakeSpaceRobot()
    context = robot.plant.CreateDefaultContext()
    shoulder = robot.arm_joints[0].frame_on_child().CalcPoseInWorld(context).translation()
    tip = robot.end_effector_frame.CalcPoseInWorld(context).translation()
    reach = float(np.linalg.norm(tip - shoulder))
    tasks = [("reference", REFERENCE_TASK_URL)] + [
        (f"campaign seed {seed}", RandomTask(seed, shoulder, reach))
        for seed in (() if suite.quick else (63, 72))]
    rows = []
    for name, task in tasks:
        repeats = suite.repeats if name == "reference" else max(1, suite.repeats // 3)

        # The planner alone (both campaign seeds sweep link 1 into the bus,
        # which `PlanPath` refuses: the prediction is measured here).
        def fixed():  # as before the accuracy: no prediction, no refinement
            plan = PlanBdg(LoadTask(task, 1000, robot=robot))
            return plan, plan.Summary(predict=False)

        def default():
            plan = PlanToAccuracy(LoadTask(task, 1000, robot=robot), PlanBdg,
                                  AccuracyTarget())
            return plan, plan.Summary(predict=True)

        t_fixed, t_default, (plan, _), (refined, after) = timed_pair(
            fixed, default, repeats)
        rows.append({
            "task": name, **timing_row("fixed", t_fixed),
            **timing_row("default", t_default),
            "overhead": float(t_default) / float(t_fixed),
            "grid_points": len(refined.s), "fixed_time_s": plan.duration,
            "default_time_s": refined.duration,
            "fixed_predicted_drift_m": PredictAccuracy(plan).base_drift_m,
            "default_predicted_drift_m": after["predicted_base_drift_m"],
        })
        _logger.info("accuracy %s: %d points, %.3g -> %.3g m", name, len(refined.s),
                     rows[-1]["fixed_predicted_drift_m"], after["predicted_base_drift_m"])
    return rows


def BenchClearance(suite: Suite) -> list[dict]:
    """`plan` at N = 1000 with and without the path's clearance check
    (`spacebot.planning.clearance`), on the reference task (with and without
    a 20 kg payload) and the 6- and 7-DOF pose tasks: the problem made and
    planned (BDG) each time, the robot and its clearance scene built once
    (the scene's build, a one-off per robot, is its own column)."""
    with_payload = load_task_config(REFERENCE_TASK_URL)
    with_payload.payload = PayloadConfig(
        mass_kg=20.0, com_E_m=[0.1, 0.0, 0.0],
        inertia_kgm2=[[0.5, 0, 0], [0, 0.5, 0], [0, 0, 0.5]],
        shape=ShapeConfig(box=[0.4, 0.3, 0.3]), name="oru")
    tasks = [("reference", REFERENCE_TASK_URL), ("reference, 20 kg payload", with_payload)]
    if not suite.quick:
        tasks += [(f"arm{n} pose", f"package://spacebot/tasks/arm{n}_pose.yaml")
                  for n in (6, 7)]
    rows = []
    for name, task in tasks:
        robot = LoadTask(task, 200).robot
        started = time.perf_counter()
        SceneOf(robot)
        scene_s = time.perf_counter() - started

        def without():  # the planner alone, as `PlanPath` calls it
            return PlanBdg(LoadTask(task, 1000, robot=robot))

        def with_check():
            return PlanPath(LoadTask(task, 1000, robot=robot), "bdg")

        t_without, t_with, _, plan = timed_pair(without, with_check, suite.repeats)
        clearance = plan.clearance
        started = time.perf_counter()
        for _ in range(suite.repeats):
            PathClearance(plan.problem)
        check_s = (time.perf_counter() - started) / suite.repeats
        rows.append({
            "task": name, **timing_row("plan", t_without),
            **timing_row("plan_checked", t_with),
            "overhead": float(t_with) / float(t_without), "check_s": check_s,
            "scene_build_s": scene_s, "samples": int(len(clearance.x)),
            "min_clearance_m": clearance.min_clearance_m,
            "lower_bound_m": clearance.lower_bound_m,
            "closest_pair": " / ".join(clearance.closest_pair),
        })
        _logger.info("clearance %s: %.2fx, %d samples", name, rows[-1]["overhead"],
                     rows[-1]["samples"])
    return rows


def BenchPathSearch(suite: Suite) -> list[dict]:
    """The path search of the shipped move tasks (`spacebot.search`): the
    reference move (3 joints) and, on a full run, the 7-DOF pose-to-pose move,
    each once (a search is seconds; its timings are the repeats), the robot
    built beforehand.  Quick runs stop the refinement after its first step."""
    tasks = [("reference move", "package://spacebot/tasks/reference_move.yaml")]
    if not suite.quick:
        tasks.append(("arm7 move", "package://spacebot/tasks/arm7_move.yaml"))
    options = RefineOptions(max_iterations=1) if suite.quick else RefineOptions()
    rows = []
    for name, task in tasks:
        config = load_task_config(task)
        robot = MakeSpaceRobot(config.system)
        SceneOf(robot)

        def load(ordinary, robot=robot):
            return LoadTask(ordinary, 1000, robot=robot)

        started, started_cpu = time.perf_counter(), time.process_time()
        search = FindMotion(config, load, robot, options=options)
        wall, cpu = time.perf_counter() - started, time.process_time() - started_cpu
        guesses = {g.name: g.time_s for g in search.guesses}
        rows.append({
            "task": name, "joints": robot.num_arm_joints, "search_s": wall,
            "search_cpu_s": cpu, "evaluations": search.evaluations,
            "per_evaluation_s": wall / search.evaluations, "time_s": search.time_s,
            "joint_line_s": guesses.get("joint_line"),
            "cartesian_line_s": guesses.get("cartesian_line"),
            "gain_over_cartesian": (1.0 - search.time_s / guesses["cartesian_line"]
                                    if guesses.get("cartesian_line") else None),
            "found": search.found,
        })
        _logger.info("path search %s: %.3f s found in %.1f s", name, search.time_s, wall)
    return rows


def BenchInFlight(suite: Suite, num_points: int = 1000) -> list[dict]:
    """Replanning the rest of the 16-jet reference plan after a jet fails
    (`spacebot.analysis.in_flight.Replan`: the problem with the jet failed,
    then `PlanFromState` on its rows from the plan's state at the handover),
    at seeded random failure times and jets, stuck off, detected 20 ms later;
    each once (a replanning's own time is what a flight computer spends)."""
    from spacebot.analysis.in_flight import CheckJetFailure, JetFailure, Replan

    task = TaskCase.Load("package://spacebot/tasks/reference_rcs16.yaml")
    plan = PlanBdg(task.MakeProblem(num_points))
    rng = np.random.default_rng(31)
    names = plan.problem.dynamics.jets.names
    rows = []
    for _ in range(3 if suite.quick else 8):
        failure = CheckJetFailure(plan, JetFailure(
            (str(rng.choice(names)),), float(rng.uniform(0.05, 0.9) * plan.duration),
            "off", 0.02))
        started = time.perf_counter()
        replanning = Replan(plan, failure)
        wall = time.perf_counter() - started
        rest = replanning.rest
        rows.append({
            "N": num_points, "jet": failure.jets[0], "failure_at_s": failure.at_s,
            "S0": float(rest.s[0]), "replan_s": wall,
            "plan_of_rest_s": replanning.compute_s,
            "braked": rest.diagnostics.braking_overload is not None,
            "completion_time_s": replanning.completion_time_s,
            "unfailed_time_s": plan.duration,
        })
        _logger.info("in flight %s at %.3f s: replanned in %.1f ms", failure.jets[0],
                     failure.at_s, 1e3 * wall)
    return rows


def BenchSmooth(task: TaskCase, suite: Suite, num_points: int = 1000) -> list[dict]:
    """The smooth planner (`spacebot.planning.smooth.PlanSmooth`, limits held
    inside every interval) on the reference task at N points, under a path
    jerk bound and under all three third-order limits, against the
    bang-bang plan's time."""
    from spacebot.dynamics.rates import RateLimits
    from spacebot.planning.smooth import PlanSmooth

    problem = task.MakeProblem(num_points)
    bang = PlanBdg(problem)
    rows = []
    for name, limits in (("path jerk 10", RateLimits(10.0)),
                         ("jerk 30, joint jerk 20, torque rate 50",
                          RateLimits(30.0, 20.0, 50.0))):
        limited = dataclasses.replace(problem, rate_limits=limits)
        wall, _, plan = timed(lambda: PlanSmooth(limited), max(1, suite.repeats // 2))
        d = plan.diagnostics
        rows.append({"N": num_points, "limits": name, "smooth_s": wall,
                     "smooth_cpu_s": wall.cpu, "time_s": plan.duration,
                     "bang_bang_time_s": bang.duration,
                     "slower_than_bang_bang": plan.duration / bang.duration - 1.0,
                     "rounds": d.rounds, "peak_rate_use": d.peak_rate_use})
        _logger.info("smooth %s: %.3f s in %.3f s", name, plan.duration, wall)
    return rows


# Plant derivative evaluations of the machine-speed probe (`MachineSpeed`).
PROBE_EVALUATIONS = 1000


def MachineSpeed(robot) -> float:
    """The machine's speed for Drake's work at this moment [s]: the best of
    three timings of PROBE_EVALUATIONS time derivatives of robot's plant,
    each at a new state (about 25 ms; the simulation's integration is such
    evaluations).  Taken before every section, so that a section run in one
    of the machine's slow phases shows as such in its own results."""
    plant = robot.plant
    context = plant.CreateDefaultContext()
    derivatives = plant.AllocateTimeDerivatives()
    x = plant.GetPositionsAndVelocities(context)
    x[plant.num_positions():] = 0.1
    best = math.inf
    for _ in range(3):
        started = time.perf_counter()
        for k in range(PROBE_EVALUATIONS):
            x[-1] = 1e-9 * k
            plant.SetPositionsAndVelocities(context, x)
            plant.CalcTimeDerivatives(context, derivatives)
        best = min(best, time.perf_counter() - started)
    return best


def RunSuite(suite: Suite, task: TaskCase, case: JointCase = JointCase()) -> dict:
    """Every measurement of suite: the dict results.json holds."""
    results = {"machine": machine(), "repeats": suite.repeats, "quick": suite.quick}
    started = time.perf_counter()
    sections = [
        ("path_dynamics", lambda: BenchPathDynamics(task, suite)),
        ("planning", lambda: BenchPlanning(task, suite)),
        ("end_to_end", lambda: BenchEndToEnd(task, suite)),
        ("drake_toppra", lambda: BenchDrakeToppra(task, case, suite)),
        ("simulation", lambda: BenchSimulation(task, suite)),
        ("thrusters", lambda: BenchThrusters(suite, 300 if suite.quick else 1000)),
        ("sizing", lambda: BenchSizing(suite, 300 if suite.quick else 1000)),
        ("arms", lambda: BenchArms(suite)),
        ("accuracy", lambda: BenchAccuracy(suite)),
        ("clearance", lambda: BenchClearance(suite)),
        ("path_search", lambda: BenchPathSearch(suite)),
        ("in_flight", lambda: BenchInFlight(suite, 300 if suite.quick else 1000)),
        ("smooth", lambda: BenchSmooth(task, suite, 300 if suite.quick else 1000)),
    ]
    results["machine_speed_s"] = {}
    for name, bench in sections:
        results["machine_speed_s"][name] = MachineSpeed(task.robot)
        results[name] = bench()
    results["machine_speed_s"]["end"] = MachineSpeed(task.robot)
    results["machine"]["load_average_at_end"] = list(os.getloadavg())
    results["benchmark_wall_s"] = time.perf_counter() - started
    results["targets"] = [dataclasses.asdict(t) for t in CheckTargets(results)]
    return results


# The generated docs page of a full run, from the repository root.
DOCS_PAGE = Path(__file__).resolve().parents[1] / "docs" / "benchmarks.md"


def DocsPath(docs: "str | None", quick: bool) -> "Path | None":
    """Where the docs page goes: docs (\"\": nowhere), else DOCS_PAGE on a full
    run and nowhere on a quick one (a smoke run's small sizes are not the
    project's numbers)."""
    if docs is None:
        return None if quick else DOCS_PAGE
    return Path(docs) if docs else None


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default="benchmarks/results", help="output folder")
    parser.add_argument("--repeats", type=int, default=None,
                        help="timed calls per measurement (default 7; --quick: 2)")
    parser.add_argument("--quick", action="store_true",
                        help="small sizes and few repeats (a smoke run)")
    parser.add_argument("--docs", default=None, metavar="PATH",
                        help="also write the tables here (default: docs/benchmarks.md "
                        "on a full run, nowhere with --quick; \"\": nowhere)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    logging.getLogger("spacebot").setLevel(logging.WARNING)
    suite = (Suite.Quick if args.quick else Suite.Full)(args.repeats)
    results = RunSuite(suite, TaskCase.Load())
    out = Path(args.out)
    report = Markdown(results)
    atomic_write_text(out / "results.json", json.dumps(results, indent=2) + "\n")
    atomic_write_text(out / "results.md", report)
    docs = DocsPath(args.docs, args.quick)
    if docs is not None:
        atomic_write_text(docs, DocsPage(results))
    print(report)
    return 0


if __name__ == "__main__":
    sys.exit(main())
