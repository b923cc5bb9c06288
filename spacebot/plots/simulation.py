"""Figures of simulations: the paper's Figs. 7-9.

Each function takes `SimulationResult` objects and ``ax=None``, returns
``(fig, ax)`` and never calls ``plt.show()``; save with
`spacebot.plots.plans.SaveFigure`.
"""

from __future__ import annotations

from typing import Optional, Sequence

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from spacebot.plots.common import figure_style
from spacebot.simulation.result import SimulationResult


def _axes(ax, figsize=(6.4, 3.6)):
    if ax is not None:
        return ax.figure, ax
    with figure_style():
        fig, ax = plt.subplots(figsize=figsize, layout="constrained")
    return fig, ax


def _label(result: SimulationResult, label: Optional[str]) -> str:
    return label if label is not None else result.variant


def _plot_over_time(results, labels, ax, log, values, ylabel, title):
    fig, ax = _axes(ax)
    labels = labels or [None] * len(results)
    for result, label in zip(results, labels):
        y = values(result)
        ax.plot(result.t, np.maximum(y, 1e-12) if log else y, label=_label(result, label))
    ax.axvline(results[0].plan_duration_s, color="0.4", ls=":", lw=1, label="plan ends")
    if log:
        ax.set_yscale("log")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(loc="best")
    return fig, ax


def PlotBaseDisplacement(
    results: Sequence[SimulationResult], labels: Optional[Sequence[str]] = None,
    ax: Optional[Axes] = None, log: bool = True,
) -> tuple[Figure, Axes]:
    """Base centre-of-mass displacement |p(t) - p(0)| [m] against t [s]
    (Figs. 8a, 9); log scale by default so that runs of different size show."""
    return _plot_over_time(
        results, labels, ax, log, lambda r: np.linalg.norm(r.base_position, axis=1),
        "base displacement [m]", "Spacecraft linear displacement",
    )


def PlotBaseRotation(
    results: Sequence[SimulationResult], labels: Optional[Sequence[str]] = None,
    ax: Optional[Axes] = None, log: bool = True,
) -> tuple[Figure, Axes]:
    """Base rotation angle from the start [rad] against t [s] (Fig. 8b)."""
    return _plot_over_time(
        results, labels, ax, log, lambda r: r.base_rotation,
        "base rotation [rad]", "Spacecraft rotation",
    )


def PlotBaseAngles(result: SimulationResult, ax: Optional[Axes] = None):
    """The paper's attitude angles phi1, phi2, phi3 [rad] against t [s]."""
    fig, ax = _axes(ax)
    for i, name in enumerate(("phi1 (about Y_B)", "phi2 (about Z_B)", "phi3 (about X_B)")):
        ax.plot(result.t, result.base_angles[:, i], label=name)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("attitude angle [rad]")
    ax.set_title(f"Spacecraft attitude ({result.variant})")
    ax.legend(loc="best")
    return fig, ax


def PlotJetFeedforwardFeedback(
    result: SimulationResult, jet_names: Sequence[str], ax: Optional[Axes] = None
) -> tuple[Figure, np.ndarray]:
    """Per jet: feedforward and feedback force [N] against t [s] (Fig. 7)."""
    nj = result.jet_feedforward.shape[1]
    if ax is not None:
        raise ValueError("PlotJetFeedforwardFeedback draws its own panels")
    with figure_style():
        fig, axes = plt.subplots(
            3, 2, sharex=True, figsize=(8.0, 6.4), layout="constrained", squeeze=False
        )
    axes = axes.ravel()
    for j in range(nj):
        a = axes[j]
        a.plot(result.t, result.jet_feedforward[:, j], label="feedforward (open loop)")
        a.plot(result.t, result.jet_feedback[:, j], label="feedback (PD)")
        a.set_title(jet_names[j])
        a.set_ylabel("force [N]")
    for a in axes[-2:]:
        a.set_xlabel("time t [s]")
    # Below the panels: inside one it would cover that jet's traces.
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=2)
    fig.suptitle(
        f"Reaction jet forces, open-loop and control components ({result.variant})"
    )
    return fig, axes
