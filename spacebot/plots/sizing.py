"""Figures of sizing studies: the design chart with its frontier.

Each function takes sizing results and ``ax=None``, returns ``(fig, ax)`` and
never calls ``plt.show()``; save with `spacebot.plots.plans.SaveFigure`.
"""

from __future__ import annotations

from typing import Optional

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from spacebot.plots.common import figure_style
from spacebot.sizing import Design, DesignChart, Frontier


def PlotDesignChart(
    chart: DesignChart,
    frontier: Optional[Frontier] = None,
    design: Optional[Design] = None,
    levels: int = 10,
    ax: Optional[Axes] = None,
) -> tuple[Figure, Axes]:
    """Contours of the longest task's minimum time [s] over (motor limit, jet
    limit), the required time as a heavy contour (one required time for all
    tasks; otherwise the contour where the worst time / required time is 1),
    the frontier from the cone programs and the lightest design, if given."""
    if ax is None:
        with figure_style():
            fig, ax = plt.subplots(figsize=(6.4, 4.6), layout="constrained")
    else:
        fig = ax.figure
    motors, jets = np.meshgrid(chart.motor_torque_Nm, chart.jet_force_N)
    longest = chart.longest_time_s
    finite = np.isfinite(longest)
    if finite.any():
        top = float(np.max(longest[finite]))
        shown = np.where(finite, longest, top * 1.05)
        filled = ax.contourf(motors, jets, shown, levels=levels, cmap="viridis_r")
        fig.colorbar(filled, ax=ax, label="longest task's minimum time [s]")
    same = np.allclose(chart.required_times_s, chart.required_times_s[0])
    if same:
        field, level = longest, float(chart.required_times_s[0])
        label = f"required time {level:.3g} s (chart)"
    else:
        field, level, label = chart.worst_ratio, 1.0, "every task just in time (chart)"
    field = np.where(np.isfinite(field), field, 1e3 * level)
    if np.nanmin(field) < level < np.nanmax(field):
        ax.contour(motors, jets, field, levels=[level], colors="white", linewidths=2.5)
        ax.plot([], [], color="white", lw=2.5, label=label)
    if frontier is not None:
        ax.plot(frontier.motor_torque_Nm, frontier.jet_force_N, "o--", color="tab:red",
                ms=4, lw=1.2, label=f"frontier ({frontier.method})")
        ax.axhline(frontier.jet_floor_N, color="tab:red", ls=":", lw=1)
        ax.axvline(frontier.motor_floor_Nm, color="tab:red", ls=":", lw=1)
    if design is not None:
        ax.plot([design.motor_torque_Nm], [design.jet_force_N], "*", color="tab:orange",
                ms=14, mec="k", label=f"lightest: {design.actuator_mass_kg:.3g} kg")
    ax.set_xlim(chart.motor_torque_Nm[0], chart.motor_torque_Nm[-1])
    ax.set_ylim(chart.jet_force_N[0], chart.jet_force_N[-1])
    ax.set_xlabel("motor torque limit [N m]")
    ax.set_ylabel("jet force limit [N]")
    ax.set_title("design chart: " + ", ".join(chart.task_names))
    ax.legend(loc="upper right", framealpha=0.85)
    return fig, ax
