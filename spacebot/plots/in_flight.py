"""Figures of jet failures in flight (`spacebot.analysis.in_flight`).

Each function returns ``(fig, ax)`` or ``(fig, axes)`` and never calls
``plt.show()``; save with `spacebot.plots.common.SaveFigure`.
"""

from __future__ import annotations

from typing import Mapping, Optional

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from spacebot.plots.common import NewAxes, NewPanels

__all__ = ["PlotFailurePhasePlane", "PlotFailureFlights", "PlotReplanTimes"]


def PlotFailurePhasePlane(plan, flight, ax: Optional[Axes] = None
                          ) -> tuple[Figure, Axes]:
    """The phase plane (S, S') of a flight with a jet failure: the Limit
    Curve with every jet and with the failure (stuck off or open), the plan
    with no failure, and the motion flown (the old plan to the handover, then
    the replanned rest, braking where it starts above the new curve)."""
    from spacebot.analysis.in_flight import FailedProblem
    from spacebot.planning.limit_curve import CalcLimitCurve

    fig, ax, _ = NewAxes(ax, (7.5, 4.2))
    failed = FailedProblem(plan.problem, flight.failure)
    for problem, label, style in ((plan.problem, "Limit Curve, every jet", "-"),
                                  (failed, "Limit Curve after the failure", "--")):
        curve = CalcLimitCurve(problem.dynamics)
        ax.plot(curve.s, np.minimum(curve.sdot, 4.0 * plan.sdot.max()), style, color="0.45",
                lw=1.2, label=label)
    ax.plot(plan.s, plan.sdot, color="C0", lw=2.0, label="plan with no failure")
    replanning = flight.replanning
    if replanning is not None:
        k = replanning.index
        rest = replanning.rest
        ax.plot(rest.s, rest.sdot, color="C3", lw=1.8, label="replanned rest")
        braking = rest.diagnostics.braking_s
        if braking:
            over = rest.problem.dynamics.LimitUse(rest.sdot, rest.sddot_at_grid).max(axis=1)
            inside = over > 1 + 1e-6
            ax.plot(rest.s[inside], rest.sdot[inside], ".", color="C1", ms=3,
                    label="braking over the limits")
        ax.axvline(plan.s[k], color="C3", ls=":", lw=1, label="handover")
    failure = flight.failure
    ax.set_title(f"{', '.join(failure.jets)} stuck {failure.stuck} at t = "
                 f"{failure.at_s:.3g} s")
    ax.set_xlabel(f"path S [{plan.problem.s_unit}]")
    ax.set_ylabel(f"path speed S' [{plan.problem.s_unit}/s]")
    ax.set_ylim(0, 1.3 * max(plan.sdot.max(),
                             0 if replanning is None else replanning.rest.sdot.max()))
    ax.legend(loc="best", fontsize=8)
    return fig, ax


def PlotFailureFlights(flights: Mapping[str, object], axes=None
                       ) -> tuple[Figure, np.ndarray]:
    """The base's displacement [m] and rotation [rad] against time of flights
    (label -> `InFlightResult`), on log scales, the failure marked."""
    fig, axes, _ = NewPanels(axes, 2, 2, (5.2, 3.6))
    for label, flight in flights.items():
        result = flight.result
        for ax, values in zip(axes, (np.linalg.norm(result.base_position, axis=1),
                                     result.base_rotation)):
            ax.plot(result.t, np.maximum(values, 1e-12), label=label)
    first = next(iter(flights.values()))
    for ax, name in zip(axes, ("base displacement [m]", "base rotation [rad]")):
        ax.axvline(first.failure.at_s, color="0.4", ls=":", lw=1, label="jet fails")
        ax.set_yscale("log")
        ax.set_xlabel("time t [s]")
        ax.set_ylabel(name)
        ax.legend(loc="best", fontsize=7)
    return fig, axes


def PlotReplanTimes(times_ms: np.ndarray, budget_ms: Optional[float] = None,
                    ax: Optional[Axes] = None) -> tuple[Figure, Axes]:
    """A histogram of replanning times [ms], the budget marked."""
    fig, ax, _ = NewAxes(ax, (5.5, 3.4))
    ax.hist(np.asarray(times_ms, dtype=float), bins=12, color="C0", alpha=0.8)
    if budget_ms is not None:
        ax.axvline(budget_ms, color="C3", ls="--", label=f"budget {budget_ms:g} ms")
        ax.legend(loc="best")
    ax.set_xlabel("replanning time [ms]")
    ax.set_ylabel("failures")
    ax.set_title("Replanning the rest after a jet fails")
    return fig, ax
