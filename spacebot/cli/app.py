"""The command line: plan, simulate, check, size, compare, montecarlo, export, reproduce.

The contract: ``--json`` prints one JSON object on stdout; any problem exits
with code 2 and one line on stderr naming it (usage errors included), no
traceback; an unexpected failure exits with code 3, also on one line.
Set SPACEBOT_DEBUG=1 to see tracebacks of unexpected errors.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import logging
import os
import sys

import numpy as np

from spacebot.cli.args import (
    DEFAULT_GRID_POINTS,
    AddSharedFlags,
    Count,
    Parser,
    PositiveNumber,
)
from spacebot.core.errors import ConfigError, OutputError, SpacebotError

_logger = logging.getLogger("spacebot")

METHOD_HELP = ("planner (default: bdg, the switching points; smooth for a task with "
               "third-order limits)")


def _load(args, task):
    """The task's problem with the command's grid and failed jets (a move
    task's: the path its search found)."""
    from spacebot.search import LoadTask
    from spacebot.system.jets import ParseFailedJets

    problem = LoadTask(task, num_points=args.grid_points or DEFAULT_GRID_POINTS,
                       failed_jets=ParseFailedJets(args.failed_jets),
                       mode=getattr(args, "mode", None),
                       payload_mass_kg=getattr(args, "payload_mass", None))
    return problem.WithMargin(getattr(args, "margin", 0.0))


def _Accuracy(args):
    """The accuracy target of a plan without --grid-points (None with it:
    exactly that grid)."""
    from spacebot.planning import AccuracyTarget

    return AccuracyTarget() if args.grid_points is None else None


def _plan(args):
    from spacebot.planning import PlanPath
    from spacebot.planning.convex_cone import MakeSolver

    options = {}
    if args.solver is not None:  # before the task loads: a wrong option fails fast
        if args.method != "convex":
            raise ConfigError("--solver applies to --method convex only")
        MakeSolver(args.solver)  # raises ConfigError for an unknown solver
        options["solver"] = args.solver
    if args.write_path is not None and not os.fspath(args.write_path).endswith(
            (".yaml", ".yml")):
        raise ConfigError(f"--write-path must name a .yaml file, got {args.write_path}")
    problem = _load(args, args.task)
    if args.write_path is not None and problem.path_search is None:
        raise ConfigError("--write-path writes the path a move task's search found; "
                          f"{args.task} gives its path")
    resume = args.start_at is not None or args.start_speed is not None
    if resume:
        from spacebot.planning.resume import PlanFromState

        # The rest on the task's grid from S0 (no refinement: it would
        # re-grid the whole path).
        plan = PlanFromState(problem, args.start_at or 0.0, args.start_speed or 0.0,
                             lambda p: PlanPath(p, args.method, None, **options))
    else:
        plan = PlanPath(problem, args.method, _Accuracy(args), **options)
    if args.write_path is not None:
        from spacebot.search import WriteFoundTask

        WriteFoundTask(problem.path_search, args.write_path, source=os.fspath(args.task))
    if args.save:
        plan.Save(args.save)
    if args.csv:
        plan.SaveFeedforwardCsv(args.csv)
    if args.scene_figure:
        _SceneFigures(plan, args.scene_figure)
    summary = plan.Summary(predict=True)
    summary["task"] = os.fspath(args.task)
    if resume:
        summary["start_at_S"] = float(plan.s[0])
        summary["start_speed"] = float(plan.sdot[0])
        summary["braking_s"] = plan.diagnostics.braking_s
        summary["braking_overload"] = plan.diagnostics.braking_overload
    search = problem.path_search
    if search is not None:
        # The time is this command's plan of the found path (its grid and
        # method): `plan` on the written task gives the same.
        summary["path_search"] = search.Summary() | {"time_s": plan.duration}
    if args.json:
        return summary
    lines = [
        f"{summary['method']}: {summary['time_s']:.4f} s over "
        f"{summary['path_length_m']:.4f} {problem.s_unit} ({summary['grid_points']} grid "
        "points)",
        f"  status: {summary['status']}",
        "  peak jet forces [N]: "
        + ", ".join(f"{v:.3f}" for v in summary["peak_jet_force_N"]),
        "  peak joint torques [N m]: "
        + ", ".join(f"{v:.3f}" for v in summary["peak_joint_torque_Nm"]),
        f"  binding: {', '.join(summary['binding']) or 'none'}",
        f"  total impulse: {summary['total_impulse_Ns']:.4f} N s, propellant: "
        + ("n/a (no Isp)" if summary["propellant_kg"] is None
           else f"{summary['propellant_kg']:.6g} kg"),
    ]
    if plan.clearance is not None:  # (a braked rest has no clearance of its own)
        lines.append("  " + plan.clearance.Describe(unit=problem.s_unit))
    if search is not None:
        lines.append(f"  path search: {search.found} in {search.search_s:.1f} s, "
                     f"{search.evaluations} timings; starting guesses: " + ", ".join(
                         f"{g.name} {g.time_s:.4f} s" if g.time_s is not None
                         else f"{g.name} refused" for g in search.guesses))
    if summary["failed_jets"]:
        lines.append(f"  failed jets: {', '.join(summary['failed_jets'])}")
    if summary["peak_rate_use"]:
        lines.append("  third-order limits' use: " + ", ".join(
            f"{name} {use:.4g}" for name, use in summary["peak_rate_use"].items()))
    if "residual_appendage_deflection_rad" in summary:
        lines.append("  residual appendage deflection [rad]: " + ", ".join(
            f"{v:.4g}" for v in summary["residual_appendage_deflection_rad"])
            + f" (bound {summary['max_residual_deflection_rad']:g})")
    if not problem.actuation.uses_jets:
        lines.append(f"  mode: {summary['mode']} (jets off)")
    if "peak_wheel_torque_Nm" in summary:
        lines.append("  peak wheel torques [N m]: " + ", ".join(
            f"{v:.4g}" for v in summary["peak_wheel_torque_Nm"]))
        lines.append("  peak wheel momenta [N m s]: " + ", ".join(
            f"{v:.4g}" for v in summary["peak_wheel_momentum_Nms"]))
    return "\n".join(lines)


def _SceneFigures(plan, stem) -> None:
    """STEM.png/.svg: the robot's shapes at five poses along the plan's path
    with the closest approach; STEM_clearance.png/.svg: the clearance along
    it."""
    from spacebot.planning.clearance import SceneOf
    from spacebot.plots.common import FigureStem, SaveFigure
    from spacebot.plots.geometry import PlotClearance, PlotScene

    stem = FigureStem(stem)
    problem = plan.problem
    q = problem.dynamics.kinematics.q
    poses = [q[i] for i in np.linspace(0, len(q) - 1, 5).round().astype(int)]
    unit = problem.s_unit
    SaveFigure(PlotScene(SceneOf(problem.robot), poses, plan.clearance, path_q=q,
                         unit=unit)[0], stem)
    SaveFigure(PlotClearance(plan.clearance, required_m=problem.clearance_m,
                             unit=unit)[0], f"{stem}_clearance")


def _simulate(args):
    from spacebot.planning import PlanPath
    from spacebot.simulation.clearance import SimulatedClearance
    from spacebot.simulation.options import DEFAULT_PWM_HZ, VariantOptions
    from spacebot.simulation.run import Simulate

    if args.pwm_hz is not None and args.variant != "pwm":
        raise ConfigError("--pwm-hz applies to --variant pwm only")
    overrides = {}
    if args.variant == "pwm":
        overrides["pwm_hz"] = DEFAULT_PWM_HZ if args.pwm_hz is None else args.pwm_hz
    VariantOptions(args.variant, **overrides)  # checks --pwm-hz before planning
    failure = _JetFailure(args)  # its flags checked before planning
    problem = _load(args, args.task)
    options = VariantOptions(args.variant, problem.actuation, **overrides)
    if args.figure and not problem.robot.appendages:
        raise ConfigError("--figure draws the appendages' deflections; the system "
                          f"{problem.robot.system_file} has no appendages")
    plan = PlanPath(problem, args.method, _Accuracy(args))
    if failure is None:
        result = Simulate(plan, args.variant, options)
        summary = result.Summary()
    else:
        from spacebot.analysis.in_flight import FlyWithJetFailure

        flight = FlyWithJetFailure(plan, failure, args.variant, options,
                                   replan=not args.no_replan)
        result = flight.result
        summary = flight.Summary()
    clearance = SimulatedClearance(result, plan)
    summary.update(clearance.Summary())
    summary["clearance_violation"] = (
        clearance.Violation(unit=problem.s_unit) if clearance.violated else None)
    summary["task"] = os.fspath(args.task)
    summary["method"] = plan.method
    summary["margin"] = plan.problem.margin
    if options.pwm_hz is not None:
        summary["pwm_hz"] = options.pwm_hz
    if args.figure:
        from spacebot.plots.common import FigureStem, SaveFigure
        from spacebot.plots.flexible import PlotAppendageDeflections

        SaveFigure(PlotAppendageDeflections({args.variant: result})[0],
                   FigureStem(args.figure))
    if args.json:
        return summary
    head = f"{args.variant}: {plan.method} plan of {plan.duration:.4f} s simulated"
    if failure is not None:
        head += (f" with {', '.join(summary['jet_fails'])} stuck {summary['stuck']} at "
                 f"{summary['failure_at_s']:g} s, the motion completed at "
                 f"{summary['completion_time_s']:.4f} s; {summary['replan_status']}")
    return "\n".join(
        [head]
        + [f"  {k}: {v:.6g}" for k, v in summary.items() if isinstance(v, float)]
        + ["  " + clearance.Describe(unit=problem.s_unit)]
        + [f"  {name}: largest deflection {top:.4g} rad, residual {rest:.4g} rad over "
           f"{summary['residual_window_s']:g} s after the motion"
           for name, top, rest in zip(summary.get("appendages", []),
                                      summary.get("max_appendage_deflection_rad", []),
                                      summary.get("residual_appendage_deflection_rad", []))]
    )


def _export(args):
    from spacebot.export.basilisk import ExportBasilisk
    from spacebot.planning import PlanPath
    from spacebot.planning.plan import Plan
    from spacebot.simulation.pwm import PeriodFromHz

    PeriodFromHz(args.control_hz, "--control-hz")  # before the task loads: fail fast
    if args.plan is not None and args.method is not None:
        raise ConfigError("--method plans the motion; with --plan the saved plan is "
                          "exported as it is")
    if args.plan is not None:
        saved = Plan.Load(args.plan)  # its grid: the problem is loaded on it
        args.grid_points = len(saved.s)
        plan = Plan.Load(args.plan, _load(args, args.task))
    else:
        plan = PlanPath(_load(args, args.task), args.method, _Accuracy(args))
    source = {"task": os.fspath(args.task)}
    if args.plan is not None:
        source["plan"] = os.fspath(args.plan)
    exported = ExportBasilisk(plan, args.out, args.control_hz, source=source)
    summary = exported.Summary() | {"task": os.fspath(args.task), "to": args.to,
                                    "method": plan.method, "time_s": plan.duration}
    if args.json:
        return summary
    return (f"wrote a Basilisk scenario of the {plan.duration:.4f} s plan to {args.out} "
            f"({summary['periods']} control periods at {summary['control_hz']:g} Hz): "
            f"run it with  python {os.path.join(os.fspath(args.out), 'replay.py')}")


def _JetFailure(args):
    """The `JetFailure` of simulate's --jet-fails flags (None without them);
    the flags' consistency checked here, the jets and time against the plan
    by `spacebot.analysis.in_flight.CheckJetFailure`."""
    given = [f for f, v in (("--at", args.at), ("--stuck", args.stuck),
                            ("--detection-delay", args.detection_delay),
                            ("--no-replan", args.no_replan or None)) if v is not None]
    if args.jet_fails is None:
        if given:
            raise ConfigError(f"{given[0]} applies with --jet-fails NAME[,NAME...] only")
        return None
    from spacebot.analysis.in_flight import CheckDetectionDelay, JetFailure
    from spacebot.system.jets import ParseFailedJets

    if args.at is None:
        raise ConfigError("--jet-fails needs --at T: the time of the failure [s]")
    delay = args.detection_delay
    if delay is not None:
        CheckDetectionDelay(delay)
    names = ParseFailedJets(args.jet_fails)
    if not names:
        raise ConfigError("--jet-fails: name at least one jet")
    return JetFailure(jets=tuple(names), at_s=args.at, stuck=args.stuck or "off",
                      detection_delay_s=delay)


def _reproduce(args):
    from spacebot.cli.reproduce import Reproduce

    logging.getLogger("spacebot").setLevel(logging.WARNING)
    summary = Reproduce(args.out, grid_points=args.grid_points)
    return summary if args.json else f"wrote figures and summary to {args.out}"


def _size(args):
    from spacebot.config.studies import (
        DEFAULT_MASS_MODEL_URL,
        check_mass_model,
        load_mass_model,
    )
    from spacebot.core.jobs import MakeProcessPool
    from spacebot.sizing import (
        JET,
        MOTOR,
        CalcDesignChart,
        CalcFrontier,
        ChartGrid,
        LightestDesign,
        MakeSizingTasks,
        SizeLimit,
        SizingReport,
    )

    problems = [_load(args, task) for task in args.tasks]
    for task, problem in zip(args.tasks, problems):
        if not problem.actuation.uses_jets:  # sizing trades jets against motors
            raise ConfigError(
                f"{os.fspath(task)}: size trades jet force against motor torque; in "
                f"mode {problem.actuation.name} the jets are off: size in mode held "
                "(--mode held)")
    tasks = MakeSizingTasks(problems, args.time)
    mass_model = load_mass_model(args.mass_model or DEFAULT_MASS_MODEL_URL)
    overrides = {key: value for key, value in (("jet_kg_per_N", args.jet_kg_per_N),
                                               ("motor_kg_per_Nm", args.motor_kg_per_Nm))
                 if value is not None}
    if overrides:
        mass_model = dataclasses.replace(mass_model, **overrides)
        check_mass_model(mass_model, where="--jet-kg-per-N / --motor-kg-per-Nm")
    # --workers N: every job on a pool of N processes.  Without it the per-task
    # sizing runs here and the sweeps (the bisection design's frontier, the
    # chart) on a pool of all cores; workers start only when jobs come.
    # --workers 1 runs every job here, as for every command.
    pool = MakeProcessPool(args.workers) if args.workers != 1 else None
    per_task = None if args.workers in (None, 1) else pool
    with contextlib.nullcontext() if pool is None else pool:
        report = SizingReport(
            SizeLimit(tasks, JET, method=args.method, executor=per_task),
            SizeLimit(tasks, MOTOR, method=args.method, executor=per_task),
            LightestDesign(tasks, mass_model, args.method, executor=pool),
        )
        summary = report.Summary()
        summary["grid_points"] = args.grid_points
        summary["margin"] = args.margin
        if args.chart:
            from spacebot.plots.common import SaveFigure
            from spacebot.plots.sizing import PlotDesignChart

            def progress(what):
                def show(done, total):  # about every 20 %, on stderr
                    if done == total or done % -(-total // 5) == 0:
                        _logger.warning("%s: %d of %d", what, done, total)
                return show

            frontier = report.design.frontier  # bisection: the design's own
            if frontier is None:
                frontier = CalcFrontier(tasks, method=args.method, executor=pool,
                                        progress=progress("frontier"))
            jets, motors = ChartGrid(frontier, args.chart_points)
            chart = CalcDesignChart(tasks, jets, motors, executor=pool,
                                    progress=progress("design chart"))
            fig, _ = PlotDesignChart(chart, frontier, report.design)
            png, svg = SaveFigure(fig, args.chart)
            summary["chart"] = [os.fspath(png), os.fspath(svg)]
    if args.json:
        return summary
    lines = [
        f"smallest jet force limit (motors as given): {summary['min_jet_force_N']:.6g} N",
        f"smallest motor torque limit (jets as given): "
        f"{summary['min_motor_torque_Nm']:.6g} N m",
        f"lightest pair ({mass_model.jet_kg_per_N:g} kg/N per jet, "
        f"{mass_model.motor_kg_per_Nm:g} kg/(N m) per motor): "
        f"{summary['lightest']['jet_force_N']:.6g} N, "
        f"{summary['lightest']['motor_torque_Nm']:.6g} N m, "
        f"{summary['lightest']['actuator_mass_kg']:.4g} kg",
    ]
    for task in summary["tasks"]:
        lines.append(
            f"  {task['task']}: in {task['required_time_s']:.6g} s needs "
            f"{task['min_jet_force_N']:.6g} N or {task['min_motor_torque_Nm']:.6g} N m"
        )
    if args.margin:
        lines.append(f"  planned with a margin of {args.margin:g} (the limits above are "
                     "the actuators')")
    if "chart" in summary:
        lines.append(f"  chart: {', '.join(summary['chart'])}")
    return "\n".join(lines)


def _check(args):
    from spacebot.analysis.check import CheckMotion
    from spacebot.analysis.motion import LoadMotion

    problem = _load(args, args.task)
    motion = LoadMotion(args.motion, problem)
    result = CheckMotion(problem, motion, path_tolerance=args.path_tolerance)
    if args.save_scaled:
        result.scaled_motion.Save(args.save_scaled)
    if args.csv:
        result.SaveFeedforwardCsv(args.csv)
    if args.figure:
        from spacebot.plots.check import PlotCheckPhasePlane
        from spacebot.plots.common import FigureStem, SaveFigure

        SaveFigure(PlotCheckPhasePlane(result)[0], FigureStem(args.figure))
    summary = result.Summary()
    summary["task"] = os.fspath(args.task)
    summary["margin"] = problem.margin
    return summary if args.json else result.status


def build_parser() -> argparse.ArgumentParser:
    from spacebot.planning import METHODS

    parser = Parser(prog="spacebot", description=__doc__.splitlines()[0])
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)

    plan = sub.add_parser("plan", help="plan the fastest motion along a task's path")
    plan.add_argument("task", help="task YAML file")
    plan.add_argument("--method", choices=METHODS, default=None, help=METHOD_HELP)
    plan.add_argument("--solver", default=None, help="Drake solver for --method convex")
    plan.add_argument("--save", default=None, help="write the plan to this .npz")
    plan.add_argument("--csv", default=None, help="write the feedforward table (CSV)")
    plan.add_argument("--scene-figure", default=None, metavar="STEM",
                      help="write the robot's shapes at five poses along the path with "
                      "the closest approach (STEM.png, .svg) and the clearance along it "
                      "(STEM_clearance.png, .svg)")
    plan.add_argument("--start-at", type=float, default=None, metavar="S0",
                      help="plan the rest of the path from S = S0 (m, or rad on a joint "
                      "path), on the grid from there; time_s is the rest's")
    plan.add_argument("--start-speed", type=float, default=None, metavar="V0",
                      help="the path speed S' at --start-at (default 0)")
    plan.add_argument("--write-path", default=None, metavar="FILE.yaml",
                      help="a move task: write the found path as an ordinary task "
                      "(a joint_spline path) that plan, check, simulate and montecarlo "
                      "take")
    AddSharedFlags(plan, "grid-points-or-accuracy", "failed-jets", "mode", "margin",
                   "payload-mass", "json")
    plan.set_defaults(run=_plan)

    from spacebot.simulation.options import VARIANTS

    simulate = sub.add_parser(
        "simulate", help="plan, then simulate the plan in the full nonlinear model"
    )
    simulate.add_argument("task", help="task YAML file")
    simulate.add_argument("--variant", choices=VARIANTS, default="nominal",
                          help="simulation variant")
    simulate.add_argument("--method", choices=METHODS, default=None, help=METHOD_HELP)
    simulate.add_argument("--pwm-hz", type=float, default=None, metavar="F",
                          help="control rate of --variant pwm [Hz] (default 50)")
    simulate.add_argument("--jet-fails", default=None, metavar="NAME[,NAME...]",
                          help="these jets fail in flight at --at and the rest of the "
                          "path is replanned after --detection-delay")
    simulate.add_argument("--at", type=float, default=None, metavar="T",
                          help="the time of the failure into the plan [s]")
    simulate.add_argument("--stuck", choices=("off", "on"), default=None,
                          help="a failed jet gives no force (off, default) or its "
                          "largest (on: stuck open)")
    simulate.add_argument("--detection-delay", type=float, default=None, metavar="DT",
                          help="from the failure to the replanning [s] (default one "
                          "control period of the base hold, 0.02 s at 50 Hz)")
    simulate.add_argument("--figure", default=None, metavar="STEM",
                          help="write the appendages' deflections over time (PNG+SVG)")
    simulate.add_argument("--no-replan", action="store_true",
                          help="fly the old plan on with the jets failed (to compare)")
    AddSharedFlags(simulate, "grid-points-or-accuracy", "failed-jets", "mode", "margin",
                   "payload-mass", "json")
    simulate.set_defaults(run=_simulate)

    from spacebot.export.basilisk import DEFAULT_CONTROL_HZ, EXPORT_TARGETS

    export = sub.add_parser(
        "export", help="write a plan for another tool: a Basilisk scenario and its replay")
    export.add_argument("task", help="task YAML file")
    export.add_argument("--to", choices=EXPORT_TARGETS, required=True,
                        help="the tool to export to")
    export.add_argument("--out", required=True, metavar="DIR",
                        help="the folder to write (replaced whole if it holds an "
                        "earlier export)")
    export.add_argument("--control-hz", type=float, default=DEFAULT_CONTROL_HZ,
                        metavar="F", help="control rate of the commands [Hz] (default "
                        f"{DEFAULT_CONTROL_HZ:g})")
    export.add_argument("--plan", default=None, metavar="FILE.npz",
                        help="export this plan ('plan --save') instead of planning")
    export.add_argument("--method", choices=METHODS, default=None, help=METHOD_HELP)
    AddSharedFlags(export, "grid-points-or-accuracy", "failed-jets", "mode", "margin",
                   "payload-mass", "json")
    export.set_defaults(run=_export)

    reproduce = sub.add_parser("reproduce", help="the paper's example end to end")
    reproduce.add_argument("--out", default="results", help="output folder")
    AddSharedFlags(reproduce, "grid-points", "json")
    reproduce.set_defaults(run=_reproduce)

    from spacebot.sizing import SIZING_METHODS

    size = sub.add_parser(
        "size", help="the smallest jets and motors that do the tasks in a time"
    )
    size.add_argument("tasks", nargs="+", metavar="TASK", help="task YAML files")
    size.add_argument("--time", type=PositiveNumber, nargs="+", required=True,
                      metavar="T", help="required time [s]: one for all, or one per task")
    size.add_argument("--method", choices=SIZING_METHODS, default="auto",
                      help="convex: one cone program per task; bisection: on bdg")
    size.add_argument("--mass-model", default=None,
                      help="mass model YAML (default models/sizing_mass_model.yaml)")
    size.add_argument("--jet-kg-per-N", type=float, default=None)
    size.add_argument("--motor-kg-per-Nm", type=float, default=None)
    size.add_argument("--chart", default=None, metavar="STEM",
                      help="write the design chart to STEM.png and STEM.svg")
    size.add_argument("--chart-points", type=Count("--chart-points", 2), default=9)
    AddSharedFlags(size, "grid-points", "failed-jets", "mode", "margin", "payload-mass",
                   "workers", "json")
    size.set_defaults(run=_size)

    from spacebot.analysis.check_result import DEFAULT_PATH_TOLERANCE

    check = sub.add_parser(
        "check", help="check a given motion against the limits, and scale it to fit"
    )
    check.add_argument("task", help="task YAML file")
    check.add_argument("--motion", required=True, help=(
        "CSV with columns t,S (timing law) or t and one per arm joint (joint trajectory), "
        "or a plan .npz from 'plan --save'"))
    check.add_argument("--path-tolerance", type=float, default=DEFAULT_PATH_TOLERANCE,
                       help="how far a joint trajectory may leave the path, and a "
                       "timing law run past its ends [m; rad on a joint-space path]")
    check.add_argument("--figure", default=None, help="write the phase plane (PNG+SVG)")
    check.add_argument("--save-scaled", default=None,
                       help="write the motion scaled by min_time_scale: slowed to fit, "
                       "or sped up where it has margin (same format as --motion)")
    check.add_argument("--csv", default=None, help="write the feedforward table (CSV)")
    AddSharedFlags(check, "grid-points", "failed-jets", "mode", "margin", "payload-mass",
                   "json")
    check.set_defaults(run=_check)

    compare = sub.add_parser(
        "compare", help="one task in several actuation modes, side by side")
    compare.add_argument("task", help="task YAML file")
    compare.add_argument("--modes", default=None, metavar="MODE[,MODE...]",
                         help="modes to compare (default: held, free, and wheels "
                         "when the system has reaction wheels)")
    compare.add_argument("--method", choices=METHODS, default=None, help=METHOD_HELP)
    AddSharedFlags(compare, "grid-points", "margin", "payload-mass", "json")
    compare.set_defaults(run=_compare)

    from spacebot.cli.montecarlo import AddMonteCarloParser

    AddMonteCarloParser(sub)
    return parser


def _compare(args):
    from spacebot.analysis.compare import CompareModes, ParseModes

    comparison = CompareModes(args.task, ParseModes(args.modes), args.grid_points,
                              args.method, args.margin, args.payload_mass)
    return comparison.Summary() if args.json else comparison.Table()


def _jsonable(value):
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (np.floating, np.integer)):
        value = value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return None  # strict JSON has no inf or nan: null (e.g. no capability left)
    return value


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(message)s", stream=sys.stderr,
    )
    try:
        out = args.run(args)
    except SpacebotError as e:
        message = " ".join(str(e).split())
        task = getattr(args, "task", None)
        about_task = not isinstance(e, (ConfigError, OutputError))  # the path, its limits
        if about_task and task is not None and e.source is None:
            message = f"{os.fspath(task)}: {message}"  # name the file it is about
        print(f"spacebot: error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("spacebot: interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # an unexpected failure: still one line
        if os.environ.get("SPACEBOT_DEBUG"):
            raise
        print(
            f"spacebot: internal error: {type(e).__name__}: {' '.join(str(e).split())}",
            file=sys.stderr,
        )
        return 3
    if isinstance(out, dict):
        if getattr(args, "json", False):
            print(json.dumps(_jsonable(out), indent=None))
        else:
            print(json.dumps(_jsonable(out), indent=2))
    elif out is not None:
        print(out)
    return 0
