"""The benchmark report: the targets checked and the Markdown tables.

Everything here reads the results dict that results.json holds (rows are flat
dicts of numbers, `benchmarks.run` documents the keys), so a report can be
written again from a saved results.json.  Each table is a list of `Column`s;
a row that lacks a column's keys (toppra not installed, the convex planner not
run at that N) shows "—" in it.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np

from benchmarks.cases import JointCase, Targets
from spacebot.simulation.options import VariantOptions

MISSING = "—"


@dataclasses.dataclass(frozen=True)
class Target:
    """One target of the speed issue, met or missed in this run."""

    # What is asked, in words.
    target: str
    # This run's numbers, in words.
    value: str
    met: bool


def log_log_slope(n, t) -> float:
    """Least-squares slope of log t against log n (1: linear)."""
    return float(np.polyfit(np.log(n), np.log(t), 1)[0])


def CheckTargets(results: dict, targets: Targets = Targets()) -> list[Target]:
    """The issue's targets, met or missed, from this run's numbers."""
    e2e = {row["N"]: row for row in results["end_to_end"]}
    out = []
    if 1000 in e2e:
        row = e2e[1000]
        out.append(Target(
            "end to end at N = 1000 <= 100 ms",
            f"{1e3 * row['spacebot_s']:.1f} ms wall "
            f"({1e3 * row['spacebot_cpu_s']:.1f} ms CPU)",
            row["spacebot_s"] <= targets.end_to_end_budget_s,
        ))
        if "toppra_interpolation_s" not in row:
            out.append(Target(
                "against toppra end to end (N = 1000)",
                "not measured: toppra is not installed (make bench installs it)",
                False,
            ))
        else:
            out.append(Target(
                "faster than toppra end to end (same problem, N = 1000)",
                f"{row['speedup_vs_toppra']:.1f}x faster "
                f"({1e3 * _beside(row):.1f} vs "
                f"{1e3 * row['toppra_interpolation_s']:.1f} ms wall; "
                f"{row['speedup_vs_toppra_cpu']:.1f}x in CPU time)",
                row["speedup_vs_toppra"] > 1.0 and row["speedup_vs_toppra_cpu"] > 1.0,
            ))
            rel = row["toppra_interpolation_vs_spacebot"]
            out.append(Target(
                "optimal time within 0.1 % of toppra's (same discrete model)",
                f"{row['spacebot_time_s']:.6f} s vs "
                f"{row['toppra_interpolation_time_s']:.6f} s ({rel:+.1e})",
                abs(rel) <= targets.optimal_time_agreement,
            ))
    for n in targets.toppra_speedup_sizes:
        row = e2e.get(n)
        if row is None or "speedup_vs_toppra" not in row:
            continue
        out.append(Target(
            f"end to end >= {targets.toppra_speedup:g}x faster than toppra (N = {n})",
            f"{row['speedup_vs_toppra']:.2f}x ({1e3 * _beside(row):.1f} vs "
            f"{1e3 * row['toppra_interpolation_s']:.1f} ms wall; "
            f"{row['speedup_vs_toppra_cpu']:.2f}x in CPU time)",
            row["speedup_vs_toppra"] >= targets.toppra_speedup,
        ))
    sizes = sorted(n for n in e2e if n >= 1000)
    if len(sizes) >= 2:
        slope = log_log_slope(np.array(sizes, dtype=float),
                              [e2e[k]["spacebot_s"] for k in sizes])
        high = targets.linear_slope_max
        out.append(Target(
            "cost at most linear in N (end to end, log-log slope over N >= 1000)",
            f"slope {slope:.2f}; "
            + ", ".join(f"{1e6 * e2e[k]['spacebot_s'] / k:.0f} us/point at N = {k}"
                        for k in sizes),
            slope <= high,
        ))
    planning = {row["N"]: row for row in results["planning"]}
    for n, budget in targets.convex_lp_budget_s:
        row = planning.get(n)
        if row is None or "convex_lp_s" not in row:
            continue
        rel = row["convex_lp_vs_bdg"]
        out.append(Target(
            f"convex planner (linear program) at N = {n} <= {1e3 * budget:.0f} ms, "
            f"time within {targets.convex_lp_agreement:g} of BDG's",
            f"{1e3 * row['convex_lp_s']:.1f} ms wall "
            f"({1e3 * row['convex_lp_cpu_s']:.1f} ms CPU; build "
            f"{1e3 * row['convex_lp_build_s']:.1f}, solve "
            f"{1e3 * row['convex_lp_solve_s']:.1f}); {rel:+.1e} from BDG",
            row["convex_lp_s"] <= budget and abs(rel) <= targets.convex_lp_agreement,
        ))
    default = VariantOptions("nominal").accuracy
    for row in results["simulation"]:
        if row["variant"] == "nominal" and row["accuracy"] == default:
            out.append(Target(
                "nominal simulation >= 5x real time at an accuracy that meets the bounds",
                f"{row['real_time_factor']:.1f}x (integration), "
                f"{row['real_time_factor_whole_call']:.1f}x (whole Simulate call) at "
                f"accuracy {row['accuracy']:g}; bounds "
                f"{'met' if row['meets_bounds'] else 'MISSED'}",
                row["real_time_factor"] >= targets.real_time_factor
                and row["meets_bounds"],
            ))
    wanted = dict(targets.variant_real_time_factor)
    for row in results["simulation"]:
        if row["variant"] in wanted and row["accuracy"] == default:
            factor = wanted[row["variant"]]
            out.append(Target(
                f"{row['variant']} simulation >= {factor:g}x real time (integration; "
                "whole Simulate call beside it)",
                f"{row['real_time_factor']:.1f}x (integration), "
                f"{row['real_time_factor_whole_call']:.1f}x (whole call)"
                + (f"; the fastest repeat {row['real_time_factor_best']:.1f}x, "
                   f"{row['derivative_evaluations']} derivative evaluations"
                   if "real_time_factor_best" in row else ""),
                row["real_time_factor"] >= factor,
            ))
    for row in results.get("sizing", []):
        out.append(Target(
            f"size on the two shipped tasks <= {targets.sizing_budget_s:g} s "
            "(N = 1000: problems + SizeTasks)",
            f"{row['total_s']:.2f} s wall (problems {row['problems_s']:.2f}, "
            f"SizeTasks {row['size_s']:.2f})",
            row["total_s"] <= targets.sizing_budget_s,
        ))
    thrusters = results.get("thrusters", [])
    if len(thrusters) >= 2:
        row = thrusters[-1]
        for planner in ("bdg", "convex"):
            out.append(Target(
                f"16-jet layout end to end within 2x of the 6-jet time ({planner}, "
                f"N = {row['N']})",
                f"{row[planner + '_vs_6_jets']:.2f}x ({_ms(row[planner + '_s'])} vs "
                f"{_ms(thrusters[0][planner + '_s'])} ms wall)",
                row[planner + "_vs_6_jets"] <= targets.thruster_layout_ratio,
            ))
    if len(thrusters) >= 2:
        row = thrusters[-1]
        out.append(Target(
            f"16-jet plan's minimum-propellant allocation <= "
            f"{_ms(targets.thruster_allocation_budget_s)} ms (N = {row['N']})",
            f"{_ms(row['allocation_s'])} ms wall",
            row["allocation_s"] <= targets.thruster_allocation_budget_s,
        ))
        out.append(Target(
            f"16-jet nominal simulation >= {targets.thruster_real_time_factor:g}x "
            "real time",
            f"{row['real_time_factor']:.1f}x",
            row["real_time_factor"] >= targets.thruster_real_time_factor,
        ))
    flights = results.get("in_flight", [])
    if flights:
        median = float(np.median([r["replan_s"] for r in flights]))
        out.append(Target(
            f"replanning the rest after a jet fails <= {_ms(targets.replan_budget_s)} ms "
            f"(16 jets, N = {flights[0]['N']}, median of {len(flights)})",
            f"{_ms(median)} ms wall (max {_ms(max(r['replan_s'] for r in flights))}; "
            f"{sum(r['braked'] for r in flights)} braked)",
            median <= targets.replan_budget_s,
        ))
    for row in results.get("smooth", [])[:1]:  # the jerk-limited plan
        out.append(Target(
            f"plan under third-order limits ({row['limits']}) <= "
            f"{targets.smooth_budget_s:g} s (N = {row['N']})",
            f"{_ms(row['smooth_s'])} ms wall ({row['rounds']} rounds)",
            row["smooth_s"] <= targets.smooth_budget_s,
        ))
    row = {r["N"]: r for r in results.get("end_to_end", [])}.get(1000)
    if row is not None and "speedup_vs_toppra" in row:
        out.append(Target(
            f"end to end >= {targets.toppra_speedup_in_flight:g}x faster than toppra "
            "(N = 1000; the in-flight budget)",
            f"{row['speedup_vs_toppra']:.2f}x",
            row["speedup_vs_toppra"] >= targets.toppra_speedup_in_flight,
        ))
    for row in results.get("accuracy", [])[:1]:  # the reference task
        out.append(Target(
            "default plan (grid to the accuracy target) on the reference task within "
            f"{100 * (targets.accuracy_overhead - 1):.0f} % of a 1000-point plan",
            f"{row['overhead']:.2f}x ({_ms(row['default_s'])} vs {_ms(row['fixed_s'])} ms "
            f"wall, {row['grid_points']} points)",
            row["overhead"] <= targets.accuracy_overhead,
        ))
    for row in results.get("clearance", [])[:1]:  # the reference task
        out.append(Target(
            "clearance check adds at most "
            f"{100 * (targets.clearance_overhead - 1):.0f} % to plan at N = 1000 on the "
            "reference task",
            f"{row['overhead']:.2f}x ({_ms(row['plan_checked_s'])} vs "
            f"{_ms(row['plan_s'])} ms wall, {row['samples']} samples)",
            row["overhead"] <= targets.clearance_overhead,
        ))
    budgets = {"reference move": targets.reference_move_budget_s,
               "arm7 move": targets.arm7_move_budget_s}
    for row in results.get("path_search", []):
        if results.get("quick"):
            continue  # a quick run stops the search early: not the target's search
        budget = budgets[row["task"]]
        out.append(Target(
            f"path search of the {row['task']} <= {budget:.0f} s",
            f"{row['search_s']:.1f} s wall ({row['evaluations']} timings, found "
            f"{row['time_s']:.3f} s)",
            row["search_s"] <= budget,
        ))
    for row in results.get("arms", []):
        out.append(Target(
            f"7-DOF pose task end to end at N = {row['N']} <= "
            f"{1e3 * targets.arm7_end_to_end_budget_s:.0f} ms",
            f"{1e3 * row['arm7_end_to_end_s']:.1f} ms wall "
            f"({1e3 * row['arm7_end_to_end_cpu_s']:.1f} ms CPU)",
            row["arm7_end_to_end_s"] <= targets.arm7_end_to_end_budget_s,
        ))
    return out


# ---- Columns ---------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class Column:
    """One column of a table: its header, the row keys it needs and its cell."""

    header: str
    # The row keys the cell reads; a row without one of them shows MISSING.
    needs: tuple[str, ...]
    # The cell's text from a row that has every key of needs.
    cell: Callable[[dict], str]

    def Text(self, row: dict) -> str:
        """The cell of row, or MISSING."""
        return self.cell(row) if all(k in row for k in self.needs) else MISSING


def _ms(x) -> str:
    """x [s] in milliseconds, one decimal."""
    return MISSING if x is None else f"{1e3 * x:.1f}"


def Value(header: str, key: str, spec: str = "") -> Column:
    """row[key] formatted by spec (a format spec such as '.6f')."""
    return Column(header, (key,), lambda row: format(row[key], spec))


def Ms(header: str, key: str) -> Column:
    """row[key] [s] in milliseconds."""
    return Column(header, (key,), lambda row: _ms(row[key]))


def WallCpu(header: str, name: str) -> Column:
    """'wall / CPU' [ms] of row's name_s and name_cpu_s."""
    wall, cpu = f"{name}_s", f"{name}_cpu_s"
    return Column(header, (wall, cpu), lambda row: f"{_ms(row[wall])} / {_ms(row[cpu])}")


def Ratio(header: str, key: str) -> Column:
    """A factor row[key], as '2.5x'."""
    return Column(header, (key,), lambda row: f"{row[key]:.1f}x")


def RelativeDifference(key: str) -> Column:
    """row[key], a relative difference, as '+1.2e-06'."""
    return Value("rel. diff", key, "+.1e")


def Table(columns: list[Column], rows: list[dict]) -> list[str]:
    """The Markdown lines of a table: header, rule and one line per row."""
    lines = ["| " + " | ".join(c.header for c in columns) + " |",
             "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(c.Text(r) for c in columns) + " |" for r in rows]
    return lines


TARGET_COLUMNS = [
    Value("target", "target"),
    Value("this run", "value"),
    Column("met", ("met",), lambda t: "yes" if t["met"] else "NO"),
]

END_TO_END_COLUMNS = [
    Value("N", "N"),
    WallCpu("spacebot", "spacebot"),
    Value("optimal time [s]", "spacebot_time_s", ".6f"),
    WallCpu("toppra interp.", "toppra_interpolation"),
    Value("optimal time [s]", "toppra_interpolation_time_s", ".6f"),
    RelativeDifference("toppra_interpolation_vs_spacebot"),
    WallCpu("toppra colloc.", "toppra_collocation"),
    Value("optimal time [s]", "toppra_collocation_time_s", ".6f"),
    RelativeDifference("toppra_collocation_vs_spacebot"),
    Column("speed-up wall (CPU)", ("speedup_vs_toppra", "speedup_vs_toppra_cpu"),
           lambda r: f"{r['speedup_vs_toppra']:.1f}x ({r['speedup_vs_toppra_cpu']:.1f}x)"),
]

PATH_DYNAMICS_COLUMNS = [
    Value("N", "N"),
    Ms("kinematics", "kinematics_s"),
    Ms("m*, b*", "dynamics_s"),
    WallCpu("total wall / CPU", "total"),
    Value("per point [us]", "per_point_us", ".1f"),
]

PLANNING_COLUMNS = [
    Value("N", "N"),
    WallCpu("switching points", "bdg"),
    Value("optimal time [s]", "bdg_time_s", ".6f"),
    Ms("held inside intervals [ms]", "bdg_held_s"),
    Value("its time [s]", "bdg_held_time_s", ".6f"),
    WallCpu("convex SOCP (Clarabel)", "convex"),
    Value("optimal time [s]", "convex_time_s", ".6f"),
    Value("convex vs BDG", "convex_vs_bdg", "+.1e"),
    WallCpu("convex LP (Clarabel)", "convex_lp"),
    Column("LP build / solve [ms]", ("convex_lp_build_s", "convex_lp_solve_s"),
           lambda r: f"{_ms(r['convex_lp_build_s'])} / {_ms(r['convex_lp_solve_s'])}"),
    Value("LP vs BDG", "convex_lp_vs_bdg", "+.1e"),
]

DRAKE_TOPPRA_COLUMNS = [
    Value("N", "N"),
    WallCpu("spacebot", "spacebot"),
    Value("optimal time [s]", "spacebot_time_s", ".6f"),
    WallCpu("Drake interp.", "drake_interpolation"),
    Value("optimal time [s]", "drake_interpolation_time_s", ".6f"),
    RelativeDifference("drake_interpolation_vs_spacebot"),
    WallCpu("Drake colloc.", "drake_collocation"),
    Value("optimal time [s]", "drake_collocation_time_s", ".6f"),
    RelativeDifference("drake_collocation_vs_spacebot"),
    WallCpu("toppra interp.", "toppra_interpolation"),
    RelativeDifference("toppra_interpolation_vs_spacebot"),
]


def _bounds(row: dict) -> str:
    if row["variant"] != "nominal":
        return MISSING
    return "met" if row["meets_bounds"] else "MISSED"


SIMULATION_COLUMNS = [
    Value("variant", "variant"),
    Value("accuracy", "accuracy", "g"),
    Value("simulated [s]", "simulated_s", ".3f"),
    Ms("integration", "integration_s"),
    Ms("whole call", "simulate_call_s"),
    Ratio("real-time factor", "real_time_factor"),
    Ratio("whole call", "real_time_factor_whole_call"),
    Ratio("fastest repeat", "real_time_factor_best"),
    Value("steps", "integrator_steps", "d"),
    Value("derivative evals", "derivative_evaluations", "d"),
    Value("base [m]", "max_base_displacement_m", ".2e"),
    Value("rotation [rad]", "max_base_rotation_rad", ".2e"),
    Value("path error [m]", "max_path_error_m", ".2e"),
    Column("bounds", ("variant", "meets_bounds"), _bounds),
]


# ---- Prose -------------------------------------------------------------------

def _preamble(results: dict) -> str:
    m = results["machine"]
    v = m["versions"]
    return (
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
        "(`models/tasks/reference.yaml`, jet-bound) unless said otherwise."
    )


def _machine_speed(results: dict) -> list[str]:
    """The machine-speed probe before every section (`benchmarks.run.MachineSpeed`;
    older results have none)."""
    speed = results.get("machine_speed_s")
    if not speed:
        return []
    fastest = min(speed.values())
    parts = [f"{name.replace('_', ' ')} {1e3 * t:.1f}" + (
        f" ({t / fastest:.2f}x)" if t > 1.2 * fastest else "") for name, t in speed.items()]
    return ["", "Machine speed before each section (1000 time derivatives of the "
            "paper's plant, best of three, ms; in brackets where more than 1.2x the "
            "run's fastest, a slow phase of the machine): " + ", ".join(parts) + "."]


def _where_the_time_goes(results: dict) -> list[str]:
    dyn = {r["N"]: r for r in results["path_dynamics"]}
    plan = {r["N"]: r for r in results["planning"]}
    if 1000 not in dyn or 1000 not in plan:
        return []
    d, p = dyn[1000], plan[1000]
    return [
        "",
        "Where the time goes at N = 1000 (wall): inverse kinematics "
        f"{_ms(d['kinematics_s'])} ms (the closed form for q; the end "
        "effector's position and Jacobian and the mass matrix at q, then its "
        "bias acceleration and the bias term C(q, q') q' = ID(q, q', 0): "
        "Drake's symbolic plant compiled to one NumPy pass over all grid "
        "points, `spacebot/system/compiled_terms.py`), m*, b* "
        f"{_ms(d['dynamics_s'])} ms (M q' and M q'' + ID(q, q', 0), in NumPy, "
        f"then the rows), switching points {_ms(p['bdg_s'])} "
        "ms (the Limit Curve over all pairs of interval limits, two forward and "
        "two backward sweeps, runs of one binding row as linear recurrences).",
    ] + _convex_time(p)


def _convex_time(p: dict) -> list[str]:
    """Where the convex planner's time goes at one N (its planning row)."""
    if "convex_lp_s" not in p or "convex_build_s" not in p:
        return []
    return [
        "",
        f"The convex planner at N = {p['N']} (wall): the cone program "
        f"{_ms(p['convex_s'])} ms (build {_ms(p['convex_build_s'])}, Clarabel "
        f"{_ms(p['convex_solve_s'])}); the linear program {_ms(p['convex_lp_s'])} ms "
        f"(build {_ms(p['convex_lp_build_s'])}, of it pruning "
        f"{_ms(p['convex_lp_prune_s'])} to {p['convex_lp_sides_kept']} of "
        f"{p['convex_lp_sides_total']} limit sides; Clarabel "
        f"{_ms(p['convex_lp_solve_s'])} in {p['convex_lp_solves']} solve(s); rescale "
        f"and plan {_ms(p['convex_lp_post_s'])}).",
    ]


def _toppra_spline_path(results: dict) -> list[str]:
    spline = [r for r in results["end_to_end"] if "toppra_spline_path_time_s" in r]
    if not spline:
        return []
    return [
        "",
        "toppra on a `SplineInterpolator` through q at the grid (its derivatives "
        "instead of the exact q', q''): "
        + "; ".join(
            f"N = {r['N']}: {r['toppra_spline_path_time_s']:.6f} s "
            f"({r['toppra_spline_path_vs_spacebot']:+.1e})" for r in spline
        ) + ".",
    ]


END_TO_END_INTRO = (
    "spacebot: IK + m*, b* + switching points.  toppra 0.6: `SecondOrderConstraint` "
    "with the same inverse dynamics (Drake, base held still, jets through the "
    "allocation), the same limits and grid, on spacebot's IK path, seidel solver; "
    "*interpolation* imposes the limits at both ends of every interval (spacebot's "
    "discrete model), *collocation* (toppra's default) at the grid points only."
)

DRAKE_TOPPRA_INTRO = (
    "Welded-base arm, joint torques within "
    f"{JointCase().motor_torque_Nm:g} N m (jets unlimited in effect), joint-space "
    "spline; Drake's grid at the spline parameters of spacebot's arc-length grid. "
    "Drake parametrizes in the spline parameter u (S'' constant in u, not in S), "
    "so its discrete model differs from spacebot's by O(ds^2) even with "
    "interpolation.  End to end: plant + problem + solve."
)

THRUSTER_COLUMNS = [
    Value("layout", "layout"),
    Value("jets", "jets"),
    Column("facets (kept)", ("facets", "facets_kept"),
           lambda r: f"{r['facets']} ({r['facets_kept']})"),
    WallCpu("bdg", "bdg"),
    Ratio("vs 6 jets", "bdg_vs_6_jets"),
    WallCpu("convex", "convex"),
    Ratio("vs 6 jets", "convex_vs_6_jets"),
    Value("time [s]", "bdg_time_s", ".4f"),
    RelativeDifference("convex_vs_bdg"),
    Ms("allocation", "allocation_s"),
    Value("impulse [N s]", "total_impulse_Ns", ".2f"),
    Column("propellant [kg]", ("propellant_kg",),
           lambda r: (MISSING if r["propellant_kg"] is None
                      else f"{r['propellant_kg']:.4f}")),
    Value("base [m]", "max_base_displacement_m", ".1e"),
    Ratio("sim. real time", "real_time_factor"),
]

THRUSTER_INTRO = (
    "The reference path on the paper's six two-way jets and on the 16-jet one-way "
    "layout (`models/rcs16_one_way.yaml`).  End to end: IK + m*, b* + the facet rows "
    "kept on the path + planning with the limits at the grid points (every facet "
    "checked).  Allocation: the minimum-propellant jet forces of the held plan "
    "(HiGHS), with its propellant; the nominal simulation of that plan."
)

SIMULATION_INTRO = (
    "Real-time factor: simulated time over the integration's wall time "
    "(`SimulationResult.real_time_factor`), and over the whole `Simulate` call "
    "(diagram, feedforward trajectory, integration, metrics)."
)


@dataclasses.dataclass(frozen=True)
class Section:
    """One section of the report: a heading, prose and a table of one results key."""

    title: str
    # The results key whose rows the table shows.
    key: str
    columns: list[Column]
    # A paragraph between the heading and the table ("" for none).
    intro: str = ""
    # Lines after the table, from the whole results.
    after: Callable[[dict], list[str]] = lambda results: []


SIZING_COLUMNS = [
    Value("tasks", "tasks"),
    Value("N", "N"),
    Ms("problems [ms]", "problems_s"),
    WallCpu("SizeTasks", "size"),
    Ms("total [ms]", "total_s"),
    Value("smallest jet [N]", "min_jet_force_N", ".9g"),
    Value("smallest motor [N m]", "min_motor_torque_Nm", ".9g"),
    Value("lightest jet [N]", "lightest_jet_force_N", ".9g"),
    Value("lightest motor [N m]", "lightest_motor_torque_Nm", ".9g"),
]

SIZING_INTRO = (
    "`spacebot size reference.yaml line.yaml --time 3` without the interpreter's "
    "start-up: both path problems at N = 1000, then `SizeTasks` (the smallest jet "
    "limit, the smallest motor limit, each a root search on the switching points "
    "to 1e-12, and the lightest design, a search over the ratio of the two limits "
    "with one switching-point plan per task and ratio, `spacebot.sizing.rays`).")

SECTIONS = [
    Section("Targets", "targets", TARGET_COLUMNS, after=_where_the_time_goes),
    Section("End to end: path dynamics + planning, against toppra", "end_to_end",
            END_TO_END_COLUMNS, END_TO_END_INTRO, _toppra_spline_path),
    Section("Path dynamics against N", "path_dynamics", PATH_DYNAMICS_COLUMNS),
    Section("Planning against N", "planning", PLANNING_COLUMNS),
    Section("Drake's Toppra on the case its class accepts", "drake_toppra",
            DRAKE_TOPPRA_COLUMNS, DRAKE_TOPPRA_INTRO),
    Section("Simulation (reference task, N = 1000 plan)", "simulation",
            SIMULATION_COLUMNS, SIMULATION_INTRO),
    Section("Sizing (the two shipped tasks, 3 s each)", "sizing", SIZING_COLUMNS,
            SIZING_INTRO),
    Section("Reaction control systems: six jets and sixteen", "thrusters",
            THRUSTER_COLUMNS, THRUSTER_INTRO),
]


ARMS_COLUMNS = [
    Value("task", "task"), Value("N", "N"), Value("joints", "joints"),
    WallCpu("end to end", "arm7_end_to_end"),
    WallCpu("problem (IK + m*, b*)", "arm7_problem"),
    Value("BDG time [s]", "bdg_time_s", ".4f"), RelativeDifference("convex_vs_bdg"),
]
ARMS_INTRO = ("The 7-DOF servicing arm's pose task (models/tasks/arm7_pose.yaml, "
              "reaction-minimising redundancy) end to end as above: the pose path, "
              "its inverse kinematics with the redundancy resolution, m*, b* and "
              "BDG (the task file read once).")
SECTIONS.append(Section("Arms: the 7-DOF pose task", "arms", ARMS_COLUMNS, ARMS_INTRO))

ACCURACY_COLUMNS = [
    Value("task", "task"), WallCpu("1000 points", "fixed"), WallCpu("default", "default"),
    Value("cost", "overhead", ".2f"), Value("grid points", "grid_points"),
    Value("predicted drift, 1000 points [m]", "fixed_predicted_drift_m", ".3g"),
    Value("predicted drift, default [m]", "default_predicted_drift_m", ".3g"),
]
ACCURACY_INTRO = ("The default plan (no --grid-points: 1000 points, refined where the "
                  "plan's predicted base drift would exceed 1e-6 m or its path error "
                  "1e-5 m) against a plan on exactly 1000 points, each with its summary "
                  "(which predicts the errors), measured in turn.")
SECTIONS.append(Section("Accuracy: the default grid", "accuracy", ACCURACY_COLUMNS,
                        ACCURACY_INTRO))

CLEARANCE_COLUMNS = [
    Value("task", "task"), WallCpu("plan", "plan"),
    WallCpu("plan + clearance", "plan_checked"),
    Value("cost", "overhead", ".2f"), Value("check [s]", "check_s", ".2g"),
    Value("scene build [s]", "scene_build_s", ".2g"), Value("samples", "samples"),
    Value("least distance [m]", "min_clearance_m", ".4g"),
    Value("certified [m]", "lower_bound_m", ".4g"), Value("closest pair", "closest_pair"),
]
CLEARANCE_INTRO = ("`plan` at N = 1000 (the problem made and planned with BDG) with "
                   "and without the path's clearance check (SceneGraph signed distances "
                   "at adaptively chosen samples, with the bound between them; "
                   "docs/payloads.md), measured in turn; the robot and its scene are "
                   "built once (the scene's build is a one-off per robot).")
SECTIONS.append(Section("Clearance along the path", "clearance", CLEARANCE_COLUMNS,
                        CLEARANCE_INTRO))

SEARCH_COLUMNS = [
    Value("task", "task"), Value("joints", "joints"), WallCpu("search", "search"),
    Value("timings", "evaluations"), Ms("per timing [ms]", "per_evaluation_s"),
    Value("found [s]", "time_s", ".4f"), Value("joint line [s]", "joint_line_s", ".4f"),
    Value("Cartesian line [s]", "cartesian_line_s", ".4f"),
    Value("gain over Cartesian", "gain_over_cartesian", ".1%"), Value("found by", "found"),
]
SEARCH_INTRO = ("The path search of the shipped move tasks (docs/motion_search.md), "
                "once each (a search is seconds): its wall and CPU time, the timings "
                "of candidate paths it made (on the task's 1000-point grid and the "
                "refinement's 80-point grid; the wall time per timing includes the "
                "steps' programs), the found time and the straight lines'.")
SECTIONS.append(Section("Path search", "path_search", SEARCH_COLUMNS, SEARCH_INTRO))

IN_FLIGHT_COLUMNS = [
    Value("N", "N"), Value("jet", "jet"), Value("failure at [s]", "failure_at_s", ".3f"),
    Value("S0 [m]", "S0", ".4f"), Ms("replan [ms]", "replan_s"),
    Ms("plan of the rest [ms]", "plan_of_rest_s"), Value("braked", "braked"),
    Value("completion [s]", "completion_time_s", ".4f"),
    Value("unfailed [s]", "unfailed_time_s", ".4f"),
]
IN_FLIGHT_INTRO = ("A jet of the 16-jet reference plan stuck off at a seeded random "
                   "time, detected 20 ms later: the rest replanned from the plan's state "
                   "at the next grid time (`spacebot.analysis.in_flight.Replan`: the "
                   "problem with the jet failed, its rows re-chosen, then "
                   "`PlanFromState` with the limits held inside the intervals, braking "
                   "where the rest cannot hold the speed).")
SECTIONS.append(Section("In flight: replanning after a jet fails", "in_flight",
                        IN_FLIGHT_COLUMNS, IN_FLIGHT_INTRO))


SMOOTH_COLUMNS = [
    Value("N", "N"), Value("limits", "limits"), WallCpu("plan", "smooth"),
    Value("time [s]", "time_s", ".4f"), Value("bang-bang [s]", "bang_bang_time_s", ".4f"),
    Value("slower", "slower_than_bang_bang", ".1%"), Value("rounds", "rounds"),
    Value("peak rate use", "peak_rate_use", ".9f"),
]
SMOOTH_INTRO = ("The reference task under third-order limits (docs/smooth_plans.md): "
                "the smooth planner's rounds of convex programs, the limits held "
                "inside every interval, against the bang-bang plan.")
SECTIONS.append(Section("Smooth plans", "smooth", SMOOTH_COLUMNS, SMOOTH_INTRO))


def _body(results: dict) -> list[str]:
    """The machine, then every section of SECTIONS (the lines under the title)."""
    lines = [_preamble(results), *_machine_speed(results)]
    for section in SECTIONS:
        lines += ["", f"## {section.title}", ""]
        if section.intro:
            lines += [section.intro, ""]
        lines += Table(section.columns, results.get(section.key, []))
        lines += section.after(results)
    return lines


def Markdown(results: dict) -> str:
    """results.md: the machine, then every section of SECTIONS."""
    return "\n".join(["# spacebot benchmarks", "", *_body(results)]) + "\n"


# What docs/benchmarks.md says it is; the explanations live in docs/performance.md.
DOCS_HEADER = (
    "Generated by `make bench` (`python -m benchmarks.run`, the tables of "
    "`benchmarks/report.py`) from its run of {date}; do not edit: the next full "
    "run writes this page again, beside `benchmarks/results/results.md` and "
    "`results.json`.  How the benchmark is made, what the peers are given and "
    "where the time goes: [performance.md](performance.md)."
)


def DocsPage(results: dict) -> str:
    """docs/benchmarks.md: results.md's tables under a header that says the page
    is generated by `make bench`, and when (the run's `machine.date_utc`)."""
    date = results["machine"]["date_utc"]
    return "\n".join(["# Benchmarks", "", DOCS_HEADER.format(date=date), "",
                       *_body(results)]) + "\n"


def _beside(row: dict) -> float:
    """spacebot's end-to-end time [s] taken in turn with toppra's (interpolation)
    in row, the one its speed-up divides (older results: its own timing)."""
    return row.get("spacebot_beside_interpolation_s", row["spacebot_s"])
