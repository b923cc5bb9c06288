"""Figures of a plan replayed in another simulator (`spacebot.export`).

Each function returns ``(fig, axes)`` and never calls ``plt.show()``; save
with `spacebot.plots.common.SaveFigure`.
"""

from __future__ import annotations

from typing import Optional

import numpy as np
from matplotlib.figure import Figure

from spacebot.plots.common import NewPanels
from spacebot.simulation.result import SimulationResult

__all__ = ["PlotReplay"]


def PlotReplay(replay_log: dict, result: SimulationResult,
               title: Optional[str] = None) -> tuple[Figure, np.ndarray]:
    """The base's displacement [m] and rotation [rad] from the start against
    time [s]: the Basilisk replay's log (`spacebot.export.ReadReplayLog`)
    beside spacebot's own simulation of the same plan (result)."""
    fig, axes, _ = NewPanels(None, 2, 2, (5.0, 3.4))
    series = (("base_displacement_m", np.linalg.norm(result.base_position, axis=1),
               "base displacement [m]"),
              ("base_rotation_rad", result.base_rotation, "base rotation [rad]"))
    for ax, (key, ours, label) in zip(axes, series):
        ax.plot(result.t, ours, label="spacebot (Drake)", lw=2.0, color="C0")
        ax.plot(replay_log["t"], replay_log[key], label="Basilisk replay", lw=1.2,
                ls="--", color="C3")
        ax.axvline(result.plan_duration_s, color="0.4", ls=":", lw=1, label="plan ends")
        ax.set_xlabel("time t [s]")
        ax.set_ylabel(label)
        ax.legend(loc="best")
    fig.suptitle(title or "The plan in Basilisk and in spacebot, on/off jets")
    return fig, axes
