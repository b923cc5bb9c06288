"""Figures of smooth plans and flexible appendages (`spacebot.planning.smooth`,
`spacebot.planning.vibration`, `spacebot.system.appendages`).

Each function returns ``(fig, ax)`` or ``(fig, axes)`` and never calls
``plt.show()``; save with `spacebot.plots.common.SaveFigure`.
"""

from __future__ import annotations

from typing import Mapping, Optional, Sequence

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from spacebot.plots.common import NewAxes, NewPanels, figure_style

__all__ = ["PlotAppendageDeflections", "PlotSmoothPlans", "PlotResidualTrade"]


def PlotAppendageDeflections(results: Mapping[str, object], axes=None
                             ) -> tuple[Figure, np.ndarray]:
    """Each appendage's hinge deflection over time, one panel an appendage,
    for every simulation of results ({label: SimulationResult} of flexible
    plants), the end of each motion marked."""
    first = next(iter(results.values()))
    names = first.appendage_names
    fig, axes, _ = NewPanels(axes, len(names), 1, (7.5, 2.4))
    for i, (label, result) in enumerate(results.items()):
        color = f"C{i}"
        for ax, column in zip(axes, result.appendage_deflection_rad.T):
            ax.plot(result.t, 1e3 * column, color=color, lw=1.2, label=label)
            ax.axvline(result.plan_duration_s, color=color, ls=":", lw=0.9)
    for ax, name in zip(axes, names):
        ax.set_ylabel(f"{name} [mrad]")
        ax.axhline(0.0, color="0.6", lw=0.6)
    axes[0].set_title("appendage deflection (dotted: each motion's end)")
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    return fig, axes


def PlotSmoothPlans(plans: Mapping[str, object], axes=None) -> tuple[Figure, np.ndarray]:
    """The phase plane (S, S') and the path acceleration S''(t) of each plan
    ({label: Plan}): a bang-bang plan's S'' steps, a smooth one's ramps."""
    if axes is None:
        with figure_style():
            fig, axes = plt.subplots(1, 2, figsize=(11.0, 3.8), layout="constrained")
    axes = np.asarray(axes, dtype=object).ravel()
    fig = axes[0].figure
    for i, (label, plan) in enumerate(plans.items()):
        axes[0].plot(plan.s, plan.sdot, color=f"C{i}", lw=1.6, label=label)
        t = np.repeat(plan.t, 2)[1:-1]
        axes[1].plot(t, np.repeat(plan.sddot, 2), color=f"C{i}", lw=1.3, label=label)
    unit = next(iter(plans.values())).problem.s_unit
    axes[0].set_xlabel(f"path S [{unit}]")
    axes[0].set_ylabel(f"path speed S' [{unit}/s]")
    axes[0].set_title("phase plane")
    axes[1].set_xlabel("time [s]")
    axes[1].set_ylabel(f"path acceleration S'' [{unit}/s$^2$]")
    axes[1].set_title("path acceleration")
    axes[0].legend(loc="best", fontsize=8)
    return fig, axes


def PlotResidualTrade(curves: Mapping[str, Sequence[tuple[float, float]]],
                      start_time_s: float, start_residual_rad: float,
                      ax: Optional[Axes] = None) -> tuple[Figure, Axes]:
    """Residual appendage vibration against motion time, one curve a family
    ({label: [(time [s], residual [rad]), ...]}), with the fastest plan's
    point and the lines of 10x less vibration and of +30 % time."""
    fig, ax, _ = NewAxes(ax, (6.8, 4.2))
    for i, (label, points) in enumerate(curves.items()):
        points = sorted(points)
        ax.plot([p[0] for p in points], [p[1] for p in points], "o-", color=f"C{i}",
                lw=1.4, ms=4, label=label)
    ax.plot([start_time_s], [start_residual_rad], "k*", ms=10, label="time-optimal")
    ax.axhline(start_residual_rad / 10, color="0.5", ls="--", lw=0.9,
               label="10x less vibration")
    ax.axvline(1.3 * start_time_s, color="0.5", ls=":", lw=0.9, label="+30 % time")
    ax.set_yscale("log")
    ax.set_xlabel("motion time [s]")
    ax.set_ylabel("residual deflection [rad]")
    ax.set_title("time against residual vibration")
    ax.legend(loc="best", fontsize=8)
    return fig, ax
