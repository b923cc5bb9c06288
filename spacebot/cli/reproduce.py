"""`python -m spacebot reproduce`: the paper's example end to end.

Plans the reference task with the three planners, runs every simulation
variant, writes every figure (PNG and SVG) and a summary (Markdown and JSON)
that sets this project's numbers beside the paper's.  Progress goes to the
logger, step by step.
"""

from __future__ import annotations

import json
import logging
import os

import matplotlib.pyplot as plt
import numpy as np

from spacebot.config.files import REFERENCE_TASK_URL
from spacebot.core.files import atomic_write_text, make_output_folder
from spacebot.planning import LoadTask, PlanBdg, PlanConventional, PlanConvex
from spacebot.plots.common import SaveFigure
from spacebot.plots.plans import (
    PlotJetForces,
    PlotJointTorques,
    PlotLimitUse,
    PlotPath3D,
    PlotPhasePlane,
)
from spacebot.plots.simulation import (
    PlotBaseDisplacement,
    PlotBaseRotation,
    PlotJetFeedforwardFeedback,
)
from spacebot.simulation.options import VariantOptions
from spacebot.simulation.run import Simulate

_logger = logging.getLogger(__name__)

# The paper's reported numbers (section 5), for the side-by-side summary.
PAPER = {
    "optimal_time_s": 3.739,
    "conventional_time_s": 5.4,
    "nominal_base_displacement_m": 6e-4,
}


def Reproduce(out_dir: "str | os.PathLike", task=REFERENCE_TASK_URL,
              grid_points: int = 1000) -> dict:
    """Runs the paper's example; writes figures and summary to out_dir."""
    out = make_output_folder(out_dir)
    steps = 10
    step = iter(range(1, steps + 1))

    def progress(text):
        _logger.warning("[%d/%d] %s", next(step), steps, text)

    progress(f"path dynamics of {task} on {grid_points} grid points")
    problem = LoadTask(task, grid_points)
    progress("switching-point (BDG) plan")
    bdg = PlanBdg(problem)
    progress("convex plan (Clarabel)")
    convex = PlanConvex(problem)
    progress("conventional plan")
    conventional = PlanConventional(problem)
    progress("figures of the plans (Figs. 3-6)")
    figures = {
        "fig3_path_3d": PlotPath3D(problem, bdg)[0],
        "fig4_phase_plane": PlotPhasePlane([bdg, conventional])[0],
        "fig5_joint_torques": PlotJointTorques(bdg)[0],
        "fig6_jet_forces": PlotJetForces(bdg)[0],
        "limit_use": PlotLimitUse(bdg)[0],
    }
    _save(figures, out)
    progress("simulations: nominal, jets-off, jets-short, model error with / without PD")
    sims = {
        "nominal": Simulate(bdg, "nominal"),
        "jets-off": Simulate(bdg, "jets-off"),
        "jets-short": Simulate(bdg, "jets-short"),
        "model-error": Simulate(bdg, "model-error"),
        "model-error-no-pd": Simulate(
            bdg, "model-error", VariantOptions("model-error", attitude_control=False)
        ),
    }
    progress("figures of the simulations (Figs. 7-9)")
    names = problem.robot.jet_names
    figures = {
        "fig7_jets_model_error": PlotJetFeedforwardFeedback(sims["model-error"], names)[0],
        "fig8a_displacement": PlotBaseDisplacement(
            [sims["nominal"], sims["jets-off"]],
            ["with jet feedforward", "jets off"],
        )[0],
        "fig8b_rotation": PlotBaseRotation(
            [sims["nominal"], sims["jets-off"]],
            ["with jet feedforward", "jets off"],
        )[0],
        "fig9_jet_saturation": PlotBaseDisplacement(
            [sims["nominal"], sims["jets-short"]],
            ["jets as planned", "plan 20 % above the jets"],
        )[0],
        "model_error_pd": PlotBaseDisplacement(
            [sims["model-error"], sims["model-error-no-pd"]],
            ["3 % model error, PD attitude control", "3 % model error, no control"],
        )[0],
    }
    _save(figures, out)
    progress("the paper's sizing remark: how small the motors may be")
    # Sizing works on the grid (its cone program holds the limits at the grid
    # points), so the remark is measured on the grid plan.
    sizing = _sizing_remark(problem, PlanBdg(problem, hold_inside_intervals=False))
    progress("summary")
    summary = {
        "task": str(task),
        "grid_points": grid_points,
        "path_length_m": bdg.Summary()["path_length_m"],
        "plans": {p.method: p.Summary() for p in (bdg, convex, conventional)},
        "conventional_over_optimal": conventional.duration / bdg.duration,
        "simulations": {k: v.Summary() for k, v in sims.items()},
        "sizing": sizing,
        "paper": PAPER,
    }
    summary = _plain(summary)
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    atomic_write_text(out / "summary.md", _markdown(summary))
    progress(f"done: figures and summary in {out}")
    return summary


def _sizing_remark(problem, plan) -> dict:
    """The paper's closing claim, measured on the task: the motors are never
    used to capacity and can shrink to the optimal plan's peak torque without
    slowing it; the smallest motors and jets for (a hair above) that time."""
    from spacebot.sizing import JET, MOTOR, MakeSizingTasks, MinimumTime, SizeLimit

    peak = float(plan.PeakJointTorques().max())
    tasks = MakeSizingTasks([problem], plan.duration * (1 + 1e-6))
    return {
        "optimal_time_s": plan.duration,
        "peak_motor_torque_Nm": peak,
        "time_with_motors_at_peak_s": MinimumTime(problem, motor_torque_Nm=peak),
        "min_motor_torque_Nm": SizeLimit(tasks, MOTOR).value,
        "min_jet_force_N": SizeLimit(tasks, JET).value,
        "required_time_s": tasks[0].required_time_s,
    }


def _save(figures, out):
    for name, fig in figures.items():
        SaveFigure(fig, out / name)
        plt.close(fig)


def _plain(value):
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    return value


def _markdown(s: dict) -> str:
    p, sims = s["plans"], s["simulations"]
    lines = [
        "# spacebot: the paper's example, reproduced",
        "",
        f"Task `{s['task']}`: {s['path_length_m']:.3f} m path, {s['grid_points']} grid "
        "points.  The paper's Fig. 3 path is not given, so times compare in kind, "
        "not digit for digit.",
        "",
        "| quantity | spacebot | paper |",
        "|---|---|---|",
        f"| optimal time (switching points) | {p['bdg']['time_s']:.3f} s | "
        f"{s['paper']['optimal_time_s']} s |",
        f"| optimal time (convex, Clarabel) | {p['convex']['time_s']:.3f} s | — |",
        f"| conventional time | {p['conventional']['time_s']:.3f} s | "
        f"about {s['paper']['conventional_time_s']} s |",
        f"| conventional / optimal | {s['conventional_over_optimal']:.2f} | "
        f"{s['paper']['conventional_time_s'] / s['paper']['optimal_time_s']:.2f} |",
        f"| limits that bind | {', '.join(p['bdg']['binding'])} | the jets |",
        f"| peak motor torque | {max(p['bdg']['peak_joint_torque_Nm']):.2f} N m of 15 | "
        "below capacity |",
        f"| nominal base displacement | {sims['nominal']['max_base_displacement_m']:.2e} m"
        f" | < {s['paper']['nominal_base_displacement_m']} m |",
        f"| optimal time with motors of the peak torque "
        f"({s['sizing']['peak_motor_torque_Nm']:.2f} N m) | "
        f"{s['sizing']['time_with_motors_at_peak_s']:.3f} s | the motors could be "
        "smaller |",
        f"| smallest motors / jets for {s['sizing']['required_time_s']:.4f} s | "
        f"{s['sizing']['min_motor_torque_Nm']:.2f} N m / "
        f"{s['sizing']['min_jet_force_N']:.2f} N | — |",
        "",
        "| simulation | base displacement [m] | base rotation [rad] | path error [m] | "
        "jet demand / capability |",
        "|---|---|---|---|---|",
    ]
    for name, r in sims.items():
        lines.append(
            f"| {name} | {r['max_base_displacement_m']:.3e} | "
            f"{r['max_base_rotation_rad']:.3e} | {r['max_path_error_m']:.3e} | "
            f"{r['max_jet_demand_over_capability']:.3f} |"
        )
    lines += ["", "Figures: fig3 … fig9 (PNG and SVG) beside this file.", ""]
    return "\n".join(lines)
