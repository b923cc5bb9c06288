"""spacebot's speed against the peers, all measured in one run.

    python benchmarks/run.py --out benchmarks/results [--repeats 5] [--quick]

Measures (medians over repeats, after one untimed warm-up call):

* path dynamics (inverse kinematics + m*, b*) against N;
* switching-point (BDG) and convex plan time for N in {100, 1000, 10000};
* end to end (path dynamics + planning) against the ``toppra`` library on the
  same problem (same inverse dynamics, jet and motor limits, grid), with the
  optimal times;
* Drake's `Toppra` on the case its class accepts (welded-base arm, joint
  torque limits, joint-space path);
* the nominal simulation's real-time factor, with the verification bounds.

Writes ``results.md`` (tables) and ``results.json`` (every number) into the
output folder, atomically, with the machine they were measured on.
"""

from __future__ import annotations

import argparse
import datetime
import importlib.metadata
import json
import logging
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import peers  # noqa: E402

from spacebot.dynamics import CalcPathDynamics, uniform_grid  # noqa: E402
from spacebot.io import atomic_write_text  # noqa: E402
from spacebot.kinematics import SolvePathKinematics  # noqa: E402
from spacebot.model import MakeSpaceRobot  # noqa: E402
from spacebot.paths import MakePath, SplinePath  # noqa: E402
from spacebot.planning import MakePathProblem, PlanBdg, PlanConvex  # noqa: E402
from spacebot.schema import REFERENCE_TASK_URL, load_task_config  # noqa: E402
from spacebot.simulation import Simulate, VariantOptions  # noqa: E402

_logger = logging.getLogger("benchmarks")

# The targets.
END_TO_END_BUDGET_S = 0.100  # at N = 1000
OPTIMAL_TIME_AGREEMENT = 1e-3  # relative, against toppra on the same problem
REAL_TIME_FACTOR_TARGET = 5.0
# The simulation issue's bounds (nominal feedforward, reference task).
SIMULATION_BOUNDS = {
    "max_base_displacement_m": 1e-5,
    "max_base_rotation_rad": 5e-5,
    "max_path_error_m": 1e-3,
}
# Drake's Toppra case: the joint-space path and torque limit of the
# cross-check in tests/test_planning.py (jets unlimited in effect).
JOINT_PATH_WAYPOINTS = [[0.3, -0.5, 1.2], [0.9, -0.2, 0.8], [1.5, 0.3, 1.0]]
JOINT_CASE_MOTOR_TORQUE_NM = 2.0
JOINT_CASE_JET_FORCE_N = 1e6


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
    out = Timing(statistics.median(walls))
    out.cpu = statistics.median(cpus)
    return out, walls, result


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


def log_log_slope(n, t) -> float:
    """Least-squares slope of log t against log n (1: linear)."""
    return float(np.polyfit(np.log(n), np.log(t), 1)[0])


def bench_path_dynamics(robot, path, elbow_sign, sizes, repeats):
    rows = []
    for N in sizes:
        s = uniform_grid(path.length, N)
        t_kin, _, kin = timed(
            lambda: SolvePathKinematics(robot, path, s, elbow_sign), repeats
        )
        t_dyn, _, _ = timed(lambda: CalcPathDynamics(robot, kin), repeats)
        rows.append({
            "N": N, "kinematics_s": t_kin, "dynamics_s": t_dyn,
            "total_s": t_kin + t_dyn, "per_point_us": 1e6 * (t_kin + t_dyn) / N,
            "total_cpu_s": t_kin.cpu + t_dyn.cpu,
        })
        _logger.info("path dynamics N=%d: %.4f s", N, t_kin + t_dyn)
    return rows


def bench_planning(robot, path, task_limits, sizes, repeats, convex_max_n):
    rows = []
    for N in sizes:
        problem = MakePathProblem(robot, path, N, **task_limits)
        t_bdg, _, bdg = timed(lambda: PlanBdg(problem), repeats)
        row = {"N": N, "bdg_s": t_bdg, "bdg_cpu_s": t_bdg.cpu, "bdg_time_s": bdg.duration}
        if N <= convex_max_n:
            t_cvx, _, cvx = timed(lambda: PlanConvex(problem), max(1, repeats // 2))
            row.update({
                "convex_s": t_cvx, "convex_cpu_s": t_cvx.cpu,
                "convex_time_s": cvx.duration,
                "convex_vs_bdg": cvx.duration / bdg.duration - 1.0,
            })
        rows.append(row)
        _logger.info("planning N=%d: bdg %.4f s", N, t_bdg)
    return rows


def t_peer_cpu_ratio(row) -> float:
    """toppra's CPU time over spacebot's (the speed-up, load-independent)."""
    return row["toppra_interpolation_cpu_s"] / row["spacebot_cpu_s"]


def bench_end_to_end(robot, path, task_limits, sizes, repeats, toppra_max_n):
    """spacebot (IK + m*, b* + BDG) against toppra (its path and constraint
    on spacebot's IK and inverse dynamics + TOPPRA) on one problem."""
    rows = []
    for N in sizes:
        def ours():
            return PlanBdg(MakePathProblem(robot, path, N, **task_limits))

        t_ours, _, plan = timed(ours, repeats)
        lower, upper = plan.problem.dynamics.lower[0], plan.problem.dynamics.upper[0]
        row = {"N": N, "spacebot_s": t_ours, "spacebot_cpu_s": t_ours.cpu,
               "spacebot_time_s": plan.duration}
        if N <= toppra_max_n and peers.toppra_available():
            for scheme in ("interpolation", "collocation"):
                t_peer, _, (T, _) = timed(
                    lambda: peers.SolveToppraLibrary(
                        robot, path, N, lower, upper, task_limits["elbow_sign"],
                        discretization=scheme,
                    ),
                    max(1, repeats // 2) if N > 1000 else repeats,
                )
                row[f"toppra_{scheme}_s"] = t_peer
                row[f"toppra_{scheme}_cpu_s"] = t_peer.cpu
                row[f"toppra_{scheme}_time_s"] = T
                row[f"toppra_{scheme}_vs_spacebot"] = T / plan.duration - 1.0
            spline = peers.SplineJointPath(robot, path, N, task_limits["elbow_sign"])
            T, _ = peers.SolveToppraLibrary(
                robot, path, N, lower, upper, joint_path=spline
            )
            row["toppra_spline_path_time_s"] = T
            row["toppra_spline_path_vs_spacebot"] = T / plan.duration - 1.0
            row["speedup_vs_toppra"] = row["toppra_interpolation_s"] / t_ours
            row["speedup_vs_toppra_cpu"] = t_peer_cpu_ratio(row)
        rows.append(row)
        _logger.info("end to end N=%d: %.4f s", N, t_ours)
    return rows


def bench_drake_toppra(robot, sizes, repeats):
    """Drake's Toppra on its case, against spacebot and toppra on the same."""
    path = SplinePath(JOINT_PATH_WAYPOINTS, space="joint")
    limits = {"jet_force_N": JOINT_CASE_JET_FORCE_N,
              "motor_torque_Nm": JOINT_CASE_MOTOR_TORQUE_NM}
    rows = []
    for N in sizes:
        t_ours, _, plan = timed(
            lambda: PlanBdg(MakePathProblem(robot, path, N, **limits)), repeats
        )
        row = {"N": N, "spacebot_s": t_ours, "spacebot_cpu_s": t_ours.cpu,
               "spacebot_time_s": plan.duration}
        for scheme in ("interpolation", "collocation"):
            t_drake, _, (T, _) = timed(
                lambda: peers.SolveDrakeToppraOnGrid(
                    robot, path, N, JOINT_CASE_MOTOR_TORQUE_NM, scheme
                ),
                repeats,
            )
            row[f"drake_{scheme}_s"] = t_drake
            row[f"drake_{scheme}_cpu_s"] = t_drake.cpu
            row[f"drake_{scheme}_time_s"] = T
            row[f"drake_{scheme}_vs_spacebot"] = T / plan.duration - 1.0
        lower, upper = plan.problem.dynamics.lower[0], plan.problem.dynamics.upper[0]
        if peers.toppra_available():
            t_peer, _, (T, _) = timed(
                lambda: peers.SolveToppraLibrary(robot, path, N, lower, upper),
                max(1, repeats // 2),
            )
            row.update({"toppra_interpolation_s": t_peer,
                        "toppra_interpolation_cpu_s": t_peer.cpu,
                        "toppra_interpolation_time_s": T,
                        "toppra_interpolation_vs_spacebot": T / plan.duration - 1.0})
        rows.append(row)
        _logger.info("drake toppra N=%d: %.4f s", N, row["drake_interpolation_s"])
    return rows


def bench_simulation(robot, path, task_limits, repeats, accuracies):
    plan = PlanBdg(MakePathProblem(robot, path, 1000, **task_limits))
    rows = []
    for variant, accuracy in [("nominal", a) for a in accuracies] + [
        ("model-error", VariantOptions("model-error").accuracy)
    ]:
        options = VariantOptions(variant, accuracy=accuracy)
        results, totals = [], []
        for _ in range(max(1, repeats)):
            started = time.perf_counter()
            results.append(Simulate(plan, variant, options))
            totals.append(time.perf_counter() - started)
        r = results[-1]
        simulated = float(r.t[-1])
        row = {
            "variant": variant,
            "accuracy": accuracy,
            "simulated_s": simulated,
            "integration_s": statistics.median(x.wall_time_s for x in results),
            "simulate_call_s": statistics.median(totals),
        }
        row["real_time_factor"] = simulated / row["integration_s"]
        row["real_time_factor_whole_call"] = simulated / row["simulate_call_s"]
        for key in SIMULATION_BOUNDS:
            row[key] = getattr(r, key)
        row["meets_bounds"] = bool(
            variant == "nominal"
            and all(row[k] <= bound for k, bound in SIMULATION_BOUNDS.items())
        )
        rows.append(row)
        _logger.info(
            "simulation %s %g: rtf %.1f", variant, accuracy, row["real_time_factor"]
        )
    return rows


def targets(results) -> list[dict]:
    """The issue's targets, met or missed, from this run's numbers."""
    e2e = {row["N"]: row for row in results["end_to_end"]}
    out = []
    if 1000 in e2e:
        row = e2e[1000]
        out.append({
            "target": "end to end at N = 1000 <= 100 ms",
            "value": f"{1e3 * row['spacebot_s']:.1f} ms wall "
            f"({1e3 * row['spacebot_cpu_s']:.1f} ms CPU)",
            "met": row["spacebot_s"] <= END_TO_END_BUDGET_S,
        })
        if "toppra_interpolation_s" not in row:
            out.append({
                "target": "against toppra end to end (N = 1000)",
                "value": "not measured: toppra is not installed (make bench installs it)",
                "met": False,
            })
        else:
            out.append({
                "target": "faster than toppra end to end (same problem, N = 1000)",
                "value": f"{row['speedup_vs_toppra']:.1f}x faster "
                f"({1e3 * row['spacebot_s']:.1f} vs "
                f"{1e3 * row['toppra_interpolation_s']:.1f} ms wall; "
                f"{row['speedup_vs_toppra_cpu']:.1f}x in CPU time)",
                "met": row["speedup_vs_toppra"] > 1.0
                and row["speedup_vs_toppra_cpu"] > 1.0,
            })
            rel = row["toppra_interpolation_vs_spacebot"]
            out.append({
                "target": "optimal time within 0.1 % of toppra's (same discrete model)",
                "value": f"{row['spacebot_time_s']:.6f} s vs "
                f"{row['toppra_interpolation_time_s']:.6f} s ({rel:+.1e})",
                "met": abs(rel) <= OPTIMAL_TIME_AGREEMENT,
            })
    sizes = sorted(n for n in e2e if n >= 1000)
    if len(sizes) >= 2:
        n = np.array(sizes, dtype=float)
        slope = log_log_slope(n, [e2e[k]["spacebot_s"] for k in sizes])
        out.append({
            "target": "cost linear in N (end to end, log-log slope over N >= 1000)",
            "value": f"slope {slope:.2f}; "
            + ", ".join(f"{1e6 * e2e[k]['spacebot_s'] / k:.0f} us/point at N = {k}"
                        for k in sizes),
            "met": 0.8 <= slope <= 1.2,
        })
    nominal = [r for r in results["simulation"] if r["variant"] == "nominal"]
    default = VariantOptions("nominal").accuracy
    for row in nominal:
        if row["accuracy"] == default:
            out.append({
                "target": "nominal simulation >= 5x real time at an accuracy that "
                "meets the bounds",
                "value": f"{row['real_time_factor']:.1f}x (integration), "
                f"{row['real_time_factor_whole_call']:.1f}x (whole Simulate call) at "
                f"accuracy {row['accuracy']:g}; bounds "
                f"{'met' if row['meets_bounds'] else 'MISSED'}",
                "met": row["real_time_factor"] >= REAL_TIME_FACTOR_TARGET
                and row["meets_bounds"],
            })
    return out


def _ms(x):
    return "—" if x is None else f"{1e3 * x:.1f}"


def _wc(row, name):
    """'wall / CPU' [ms] of row's name_s and name_cpu_s."""
    return f"{_ms(row[name + '_s'])} / {_ms(row[name + '_cpu_s'])}"


def markdown(results) -> str:
    m = results["machine"]
    v = m["versions"]
    lines = [
        "# spacebot benchmarks",
        "",
        f"Measured {m['date_utc']} on {m['cpu']}, {m['cores']} cores "
        f"({m['usable_cores']} usable; load average "
        f"{m['load_average_at_start'][0]:.2f} at start, "
        f"{m['load_average_at_end'][0]:.2f} at end), Python {m['python']}, drake "
        f"{v['drake']} (its Clarabel for the convex plan), numpy {v['numpy']}, scipy "
        f"{v['scipy']}, toppra {v['toppra'] or 'NOT INSTALLED (make bench installs it)'}."
        f"  Medians over {results['repeats']} repeats after a warm-up call; times in "
        "ms, as wall / CPU time of the process where both are given (the machine may "
        "be shared; every ratio below is between numbers of this one run).  "
        "Reference task "
        "(`models/tasks/reference.yaml`, jet-bound) unless said otherwise.",
        "",
        "## Targets",
        "",
        "| target | this run | met |",
        "|---|---|---|",
    ]
    for t in results["targets"]:
        lines.append(f"| {t['target']} | {t['value']} | {'yes' if t['met'] else 'NO'} |")
    dyn = {r["N"]: r for r in results["path_dynamics"]}
    plan = {r["N"]: r for r in results["planning"]}
    if 1000 in dyn and 1000 in plan:
        d, p = dyn[1000], plan[1000]
        lines += [
            "",
            "Where the time goes at N = 1000 (wall): inverse kinematics "
            f"{_ms(d['kinematics_s'])} ms (Drake's point position, Jacobian and bias "
            f"acceleration per grid point), m*, b* {_ms(d['dynamics_s'])} ms (two "
            f"`CalcInverseDynamics` per grid point), switching points {_ms(p['bdg_s'])} "
            "ms (the Limit Curve over all pairs of interval limits, two forward and "
            "two backward sweeps).",
        ]
    lines += [
        "",
        "## End to end: path dynamics + planning, against toppra",
        "",
        "spacebot: IK + m*, b* + switching points.  toppra 0.6: `SecondOrderConstraint` "
        "with the same inverse dynamics (Drake, base held still, jets through the "
        "allocation), the same limits and grid, on spacebot's IK path, seidel solver; "
        "*interpolation* imposes the limits at both ends of every interval (spacebot's "
        "discrete model), *collocation* (toppra's default) at the grid points only.",
        "",
        "| N | spacebot | optimal time [s] | toppra interp. | optimal time [s] | "
        "rel. diff | toppra colloc. | optimal time [s] | rel. diff | "
        "speed-up wall (CPU) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results["end_to_end"]:
        if "toppra_interpolation_s" in r:
            lines.append(
                f"| {r['N']} | {_wc(r, 'spacebot')} | {r['spacebot_time_s']:.6f} | "
                f"{_wc(r, 'toppra_interpolation')} | "
                f"{r['toppra_interpolation_time_s']:.6f} | "
                f"{r['toppra_interpolation_vs_spacebot']:+.1e} | "
                f"{_wc(r, 'toppra_collocation')} | "
                f"{r['toppra_collocation_time_s']:.6f} | "
                f"{r['toppra_collocation_vs_spacebot']:+.1e} | "
                f"{r['speedup_vs_toppra']:.1f}x ({r['speedup_vs_toppra_cpu']:.1f}x) |"
            )
        else:
            lines.append(
                f"| {r['N']} | {_wc(r, 'spacebot')} | {r['spacebot_time_s']:.6f} | "
                "— | — | — | — | — | — | — |"
            )
    spline = [r for r in results["end_to_end"] if "toppra_spline_path_time_s" in r]
    if spline:
        lines += [
            "",
            "toppra on a `SplineInterpolator` through q at the grid (its derivatives "
            "instead of the exact q', q''): "
            + "; ".join(
                f"N = {r['N']}: {r['toppra_spline_path_time_s']:.6f} s "
                f"({r['toppra_spline_path_vs_spacebot']:+.1e})" for r in spline
            ) + ".",
        ]
    lines += [
        "",
        "## Path dynamics against N",
        "",
        "| N | kinematics | m*, b* | total wall / CPU | per point [us] |",
        "|---|---|---|---|---|",
    ]
    for r in results["path_dynamics"]:
        lines.append(
            f"| {r['N']} | {_ms(r['kinematics_s'])} | {_ms(r['dynamics_s'])} | "
            f"{_wc(r, 'total')} | {r['per_point_us']:.1f} |"
        )
    lines += [
        "",
        "## Planning against N",
        "",
        "| N | switching points | optimal time [s] | convex (Clarabel) | "
        "optimal time [s] | convex vs BDG |",
        "|---|---|---|---|---|---|",
    ]
    for r in results["planning"]:
        cvx = (
            f"{_wc(r, 'convex')} | {r['convex_time_s']:.6f} | "
            f"{r['convex_vs_bdg']:+.1e}" if "convex_s" in r else "— | — | —"
        )
        lines.append(
            f"| {r['N']} | {_wc(r, 'bdg')} | {r['bdg_time_s']:.6f} | {cvx} |"
        )
    lines += [
        "",
        "## Drake's Toppra on the case its class accepts",
        "",
        "Welded-base arm, joint torques within "
        f"{JOINT_CASE_MOTOR_TORQUE_NM:g} N m (jets unlimited in effect), joint-space "
        "spline; Drake's grid at the spline parameters of spacebot's arc-length grid. "
        "Drake parametrizes in the spline parameter u (S'' constant in u, not in S), "
        "so its discrete model differs from spacebot's by O(ds^2) even with "
        "interpolation.  End to end: plant + problem + solve.",
        "",
        "| N | spacebot | optimal time [s] | Drake interp. | optimal time [s] | "
        "rel. diff | Drake colloc. | optimal time [s] | rel. diff | toppra interp. | "
        "rel. diff |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results["drake_toppra"]:
        lines.append(
            f"| {r['N']} | {_wc(r, 'spacebot')} | {r['spacebot_time_s']:.6f} | "
            f"{_wc(r, 'drake_interpolation')} | {r['drake_interpolation_time_s']:.6f} | "
            f"{r['drake_interpolation_vs_spacebot']:+.1e} | "
            f"{_wc(r, 'drake_collocation')} | {r['drake_collocation_time_s']:.6f} | "
            f"{r['drake_collocation_vs_spacebot']:+.1e} | "
            + (
                f"{_wc(r, 'toppra_interpolation')} | "
                f"{r['toppra_interpolation_vs_spacebot']:+.1e} |"
                if "toppra_interpolation_s" in r else "— | — |"
            )
        )
    lines += [
        "",
        "## Simulation (reference task, N = 1000 plan)",
        "",
        "Real-time factor: simulated time over the integration's wall time "
        "(`SimulationResult.real_time_factor`), and over the whole `Simulate` call "
        "(diagram, feedforward trajectory, integration, metrics).",
        "",
        "| variant | accuracy | simulated [s] | integration | whole call | "
        "real-time factor | whole call | base [m] | rotation [rad] | path error [m] | "
        "bounds |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results["simulation"]:
        bounds = ("met" if r["meets_bounds"] else "MISSED") if r["variant"] == "nominal" \
            else "—"
        lines.append(
            f"| {r['variant']} | {r['accuracy']:g} | {r['simulated_s']:.3f} | "
            f"{_ms(r['integration_s'])} | {_ms(r['simulate_call_s'])} | "
            f"{r['real_time_factor']:.1f}x | {r['real_time_factor_whole_call']:.1f}x | "
            f"{r['max_base_displacement_m']:.2e} | {r['max_base_rotation_rad']:.2e} | "
            f"{r['max_path_error_m']:.2e} | {bounds} |"
        )
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default="benchmarks/results", help="output folder")
    parser.add_argument("--repeats", type=int, default=None,
                        help="timed calls per measurement (default 7; --quick: 2)")
    parser.add_argument("--quick", action="store_true",
                        help="small sizes and few repeats (a smoke run)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    logging.getLogger("spacebot").setLevel(logging.WARNING)
    repeats = args.repeats or (2 if args.quick else 7)
    if args.quick:
        sizes, dyn_sizes, accuracies = [100, 1000], [100, 1000], [1e-9]
    else:
        sizes = [100, 1000, 10000]
        dyn_sizes = [100, 300, 1000, 3000, 10000]
        accuracies = [1e-9, 1e-6]
    results = {"machine": machine(), "repeats": repeats, "quick": args.quick}
    config = load_task_config(REFERENCE_TASK_URL)
    robot = MakeSpaceRobot(config.system)
    path = MakePath(config.path)
    task_limits = {"jet_force_N": config.limits.jet_force_N,
                   "motor_torque_Nm": config.limits.motor_torque_Nm,
                   "elbow_sign": config.elbow_sign}
    started = time.perf_counter()
    results["path_dynamics"] = bench_path_dynamics(
        robot, path, config.elbow_sign, dyn_sizes, repeats
    )
    results["planning"] = bench_planning(
        robot, path, task_limits, sizes, repeats, convex_max_n=10000
    )
    results["end_to_end"] = bench_end_to_end(
        robot, path, task_limits, sizes, repeats, toppra_max_n=10000
    )
    results["drake_toppra"] = bench_drake_toppra(robot, [1000] if args.quick else sizes,
                                                 repeats)
    results["simulation"] = bench_simulation(
        robot, path, task_limits, min(repeats, 3), accuracies
    )
    results["machine"]["load_average_at_end"] = list(os.getloadavg())
    results["benchmark_wall_s"] = time.perf_counter() - started
    results["targets"] = targets(results)
    out = Path(args.out)
    atomic_write_text(out / "results.json", json.dumps(results, indent=2) + "\n")
    atomic_write_text(out / "results.md", markdown(results))
    print(markdown(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
