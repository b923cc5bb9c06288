"""The figures of a path search: the guesses and the found path with the
spacecraft, their phase planes, their time and impulse side by side."""

from __future__ import annotations

from typing import Mapping, Optional

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from spacebot.plots.common import NewAxes, NewPanels, figure_style
from spacebot.plots.geometry import PlotScene

FOUND_COLOR = "black"


def _colors(names):
    cycle = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    return {n: FOUND_COLOR if n == "found" else cycle[i % len(cycle)]
            for i, n in enumerate(names)}


def PlotMoveScene(scene, plans: Mapping[str, object], found: str = "found",
                  ax: Optional[Axes] = None) -> tuple[Figure, Axes]:
    """The spacecraft and the arm at the start and goal of a move (`PlotScene`),
    with the tip's path of every plan in plans (name -> `Plan`), the found
    one (key found) thick and black.  Returns (fig, ax)."""
    path = plans[found].problem.dynamics.kinematics
    fig, ax = PlotScene(scene, [path.q[0], path.q[-1]], ax=ax, labels=["start", "goal"],
                        path_q=path.q)
    colors = _colors(list(plans))
    for name, plan in plans.items():
        p = plan.problem.dynamics.kinematics.p_BE
        ax.plot(p[:, 0], p[:, 1], p[:, 2], color=colors[name],
                lw=3.0 if name == found else 1.3, label=f"{name}: {plan.duration:.3f} s",
                gid=f"tip_path_{name}")
    ax.legend(loc="upper left", fontsize=8)
    return fig, ax


def PlotMovePhasePlanes(plans: Mapping[str, object], found: str = "found",
                        ax: Optional[Axes] = None) -> tuple[Figure, Axes]:
    """S'/L against the path's fraction S/L for every plan (name -> `Plan`):
    paths of different lengths on one axis.  Returns (fig, ax)."""
    fig, ax, _ = NewAxes(ax, (7.0, 4.2))
    colors = _colors(list(plans))
    for name, plan in plans.items():
        L = plan.problem.path.length
        ax.plot(plan.s / L, plan.sdot / L, color=colors[name],
                lw=2.6 if name == found else 1.2, label=f"{name} ({plan.duration:.3f} s)")
    ax.set_xlabel("fraction of the path S / L")
    ax.set_ylabel("S' / L  [1/s]")
    ax.set_title("time-optimal profiles on each path")
    ax.legend(fontsize=8)
    return fig, ax


def PlotMoveCosts(plans: Mapping[str, object], axes=None) -> tuple[Figure, np.ndarray]:
    """Two bar panels: each plan's time [s] and its jets' total impulse [N s]
    (the propellant's measure; Isp turns it into kilograms).  Returns (fig,
    axes)."""
    fig, axes, _ = NewPanels(axes, 2, 2, (4.2, 3.4))
    names = list(plans)
    colors = _colors(names)
    times = [plans[n].duration for n in names]
    impulses = [plans[n].Summary()["total_impulse_Ns"] for n in names]
    with figure_style():
        for ax, values, label in ((axes[0], times, "time [s]"),
                                  (axes[1], impulses, "total jet impulse [N s]")):
            ax.bar(range(len(names)), values, color=[colors[n] for n in names])
            ax.set_xticks(range(len(names)), names, rotation=35, ha="right", fontsize=8)
            ax.set_ylabel(label)
            for i, v in enumerate(values):
                ax.text(i, v, f"{v:.4g}", ha="center", va="bottom", fontsize=7)
    return fig, axes
