"""Figures of a checked motion (`spacebot.analysis.check.CheckResult`).

`PlotCheckPhasePlane`: the motion, and the motion slowed to fit, over the
Limit Curve and the time-optimal profile.  `PlotCheckLimitUse`: every limit's
use over time.  `PlotCheckFeedforward`: the jet forces (with reaction
wheels: the wheels' torques) and motor torques the motion needs, over time.
Each takes the result and ``ax=None`` (``axes=None``), returns
``(fig, ax)`` and never calls ``plt.show()``; save with
`spacebot.plots.plans.SaveFigure`.
"""

from __future__ import annotations

from typing import Optional

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from spacebot.analysis.check_result import FEASIBILITY_TOLERANCE, CheckResult
from spacebot.core.limits import MOTOR
from spacebot.planning.limit_curve import CalcLimitCurve
from spacebot.plots.common import figure_style

MAX_TRACES = 12
"""Most limits `PlotCheckLimitUse` draws: those of the largest peak use (a
redundant layout's wrench set has hundreds or thousands of facets)."""


def _axes(ax, figsize):
    if ax is not None:
        return ax.figure, ax
    with figure_style():
        fig, ax = plt.subplots(figsize=figsize, layout="constrained")
    return fig, ax


def _units(result: CheckResult) -> tuple[str, str]:
    unit = result.problem.s_unit
    return unit, f"{unit}/s"


def _verdict(result: CheckResult) -> str:
    word = "feasible" if result.feasible else "infeasible"
    return f"{word}, worst use {result.worst_ratio:.3g} ({result.worst.limit})"


def PlotCheckPhasePlane(
    result: CheckResult, ax: Optional[Axes] = None
) -> tuple[Figure, Axes]:
    """The checked motion in the phase plane, S' [m/s] against S [m].

    Draws the Limit Curve of the task (its grid) with the inadmissible region
    above it, the time-optimal profile (if the result has one), the motion's
    samples S'(S), the motion slowed by min_time_scale (S'/c), and marks the
    worst and the first violation.  A motion above the optimal profile
    violates some limit (the paper's Fig. 4 remark).
    result: the CheckResult.
    ax: a matplotlib Axes to draw into, or None.
    Returns (fig, ax).
    """
    s_unit, v_unit = _units(result)
    fig, ax = _axes(ax, (9.0, 4.2))
    curve = CalcLimitCurve(result.problem.dynamics)
    sdot_curve = np.where(np.isfinite(curve.sdot), curve.sdot, np.nan)
    speeds = [np.max(np.abs(result.sdot))]
    if result.optimal_plan is not None:
        speeds.append(np.max(result.optimal_plan.sdot))
    top = 1.15 * max(speeds) if max(speeds) > 0 else 1.0
    ax.plot(curve.s, sdot_curve, color="black", linewidth=2.0, label="Limit Curve")
    ax.fill_between(curve.s, np.minimum(sdot_curve, top), top, color="0.85",
                    label="inadmissible (above the Limit Curve)")
    if result.optimal_plan is not None:
        plan = result.optimal_plan
        ax.plot(plan.s, plan.sdot, "--", color="tab:green",
                label=f"time-optimal {plan.duration:.3f} s")
    ax.plot(result.s, result.sdot, color="tab:blue", label=(
        f"motion {result.duration:.3f} s: {_verdict(result)}"))
    c = result.min_time_scale
    if c > 0 and not np.isclose(c, 1.0, rtol=FEASIBILITY_TOLERANCE, atol=0):
        ax.plot(result.s, result.sdot / c, ":", color="tab:purple",
                label=f"slowed by {c:.4g}: {c * result.duration:.3f} s")
    w = result.worst
    ax.plot([w.s], [result.sdot[w.sample]], "x", color="tab:red",
            markersize=9, markeredgewidth=2, label=f"worst: {w.limit} {w.ratio:.3g}",
            zorder=5)
    f = result.first_violation
    if f is not None:
        ax.plot([f.s], [result.sdot[f.sample]], "o", color="tab:red",
                markerfacecolor="white", markersize=7, markeredgewidth=1.5,
                label=f"first violation: {f.limit}, t = {f.time_s:.3g} s", zorder=5)
    ax.set_xlim(curve.s[0], curve.s[-1])
    low = min(0.0, 1.1 * float(np.min(result.sdot)))
    ax.set_ylim(low, top)
    ax.set_xlabel(f"path coordinate S [{s_unit}]")
    ax.set_ylabel(f"path speed S' [{v_unit}]")
    ax.set_title(f"Checked motion on task '{result.problem.name}': phase plane")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return fig, ax


def PlotCheckLimitUse(
    result: CheckResult, ax: Optional[Axes] = None
) -> tuple[Figure, Axes]:
    """Every limit's use (demand over capability) against time t [s].

    1 is the capability; jets solid, the others dashed; values above 10 are
    drawn at 10; the first violation is marked.  Of more than MAX_TRACES
    limits, the MAX_TRACES of the largest peak use are drawn.
    result: the CheckResult.
    ax: a matplotlib Axes to draw into, or None.
    Returns (fig, ax).
    """
    fig, ax = _axes(ax, (7.5, 4.0))
    use = np.minimum(result.use, 10.0)
    groups = result.limit_groups
    if groups is None:
        groups = list(result.problem.dynamics.row_groups)
        groups += ["bound"] * (len(result.limit_names) - len(groups))
    shown = np.arange(use.shape[1])
    if shown.size > MAX_TRACES:
        shown = np.sort(np.argsort(-result.use.max(axis=0), kind="stable")[:MAX_TRACES])
    colors = plt.get_cmap("tab10")(np.arange(shown.size) % 10)
    for color, k in zip(colors, shown):
        name, kind = result.limit_names[k], groups[k]
        label = name if name.startswith(kind) else f"{kind} {name}"
        ax.plot(result.t, use[:, k], "-" if kind == "jet" else "--", color=color,
                linewidth=1.3, label=label)
    # On top of the traces (a saturated jet runs along it), dotted so that
    # the trace under it still shows.
    ax.axhline(1.0, color="black", linestyle=":", linewidth=1.6, label="capability",
               zorder=3)
    f = result.first_violation
    if f is not None:
        ax.axvline(f.time_s, color="tab:red", linestyle=":", linewidth=1.2,
                   label=f"first violation ({f.limit})")
    ax.set_ylim(0.0, max(1.1, 1.05 * float(np.max(use))))
    ax.set_xlim(result.t[0], result.t[-1])
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("demand / capability [-]")
    what = ("each limit" if shown.size == use.shape[1]
            else f"the {shown.size} most used of {use.shape[1]} limits")
    ax.set_title(f"Use of {what}: {_verdict(result)}")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    return fig, ax


def PlotCheckFeedforward(result: CheckResult, axes=None) -> tuple[Figure, np.ndarray]:
    """The feedforward the motion needs: jet forces [N] (top; with reaction
    wheels, their torques [N·m]) and motor torques [N·m] (bottom) against
    time t [s], with the largest limits as dashed lines.  Jet forces are
    missing where the jets cannot make the base wrench, and zero where the
    actuation flies no jets.
    result: the CheckResult.
    axes: a sequence of two matplotlib Axes, or None.
    Returns (fig, axes) with axes an array (2,).
    """
    if axes is None:
        with figure_style():
            fig, axes = plt.subplots(2, 1, sharex=True, figsize=(7.5, 5.0),
                                     layout="constrained")
    axes = np.asarray(axes, dtype=object).ravel()
    if axes.size != 2:
        raise ValueError(f"need 2 axes, got {axes.size}")
    fig = axes[0].figure
    dyn = result.problem.dynamics
    motor = np.array([g == MOTOR for g in dyn.row_groups])
    motor_names = [n for n, m in zip(dyn.limit_names, motor) if m]
    if result.problem.actuation.uses_wheels:
        wheels = result.problem.robot.wheels
        top = (axes[0], result.wheel_torques, wheels.names,
               (-wheels.max_torque_Nm.max(), wheels.max_torque_Nm.max()),
               "wheel torque", "N·m")
    else:
        top = (axes[0], result.jet_forces, dyn.jets.names,
               (dyn.jets.lower.min(), dyn.jets.upper.max()), "jet force", "N")
    for ax, values, names, (lo, hi), quantity, unit in (
        top,
        (axes[1], result.joint_torques, motor_names,
         (dyn.lower[:, motor].min(), dyn.upper[:, motor].max()), "motor torque",
         "N·m"),
    ):
        for k, name in enumerate(names):
            ax.plot(result.t, values[:, k], linewidth=1.2, label=name)
        for limit in sorted({float(lo), float(hi)}):
            ax.axhline(limit, color="tab:red", linestyle="--", linewidth=1.0)
        ax.set_ylabel(f"{quantity} [{unit}]")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    axes[1].set_xlabel("time t [s]")
    axes[0].set_xlim(result.t[0], result.t[-1])
    axes[0].set_title(f"Feedforward of the checked motion ({result.duration:.3f} s)")
    return fig, axes


__all__ = ["PlotCheckFeedforward", "PlotCheckLimitUse", "PlotCheckPhasePlane"]
