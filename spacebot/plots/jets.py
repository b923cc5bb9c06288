"""Figures of reaction control systems: the achievable wrench set with a
plan's demand on it, per-jet propellant, and layouts side by side.

Each function takes results and ``ax=None``, returns ``(fig, ax)`` and never
calls ``plt.show()``; save with `spacebot.plots.plans.SaveFigure`.
"""

from __future__ import annotations

from typing import Optional, Sequence

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from scipy.optimize import linprog
from scipy.spatial import HalfspaceIntersection

from spacebot.core.errors import ConfigError
from spacebot.planning.plan import Plan
from spacebot.plots.common import figure_style
from spacebot.system.jets import WRENCH_AXES

_UNITS = {"M": "N·m", "F": "N"}


def WrenchSection(facets, base: np.ndarray, axes: tuple[int, int]) -> np.ndarray:
    """The vertices (V, 2) of the section of the achievable wrench set
    {W : lower <= c . W <= upper for every facet} through the wrench base (6,)
    along two wrench components axes = (i, j): the (a, b) with
    base + a e_i + b e_j in the set, counter-clockwise.  base's own i and j
    components are ignored.  Computed with scipy's HalfspaceIntersection
    from an interior point found by a linear program (the Chebyshev centre).
    Raises ConfigError when the section is empty."""
    i, j = axes
    b0 = np.array(base, dtype=float)
    b0[[i, j]] = 0.0
    offset = facets.normals @ b0
    N2 = facets.normals[:, [i, j]]
    # Halfspaces A x + b <= 0: N2 x <= upper - offset and -N2 x <= offset - lower.
    A = np.vstack([N2, -N2])
    b = np.concatenate([-(facets.upper - offset), facets.lower - offset])
    norm = np.linalg.norm(A, axis=1)
    keep = norm > 0
    if np.any(b[~keep] > 0):
        raise ConfigError("the section through this wrench is empty")
    A, b, norm = A[keep], b[keep], norm[keep]
    res = linprog([0.0, 0.0, -1.0], A_ub=np.column_stack([A, norm]), b_ub=-b,
                  bounds=[(None, None), (None, None), (0, None)], method="highs")
    if res.status != 0 or res.x[2] <= 0:
        raise ConfigError("the section through this wrench is empty")
    hull = HalfspaceIntersection(np.column_stack([A, b]), res.x[:2])
    v = hull.intersections
    centre = v.mean(axis=0)
    order = np.argsort(np.arctan2(v[:, 1] - centre[1], v[:, 0] - centre[0]))
    return v[order]


def PlotWrenchSection(plan: Plan, axes: Sequence[str] = ("M_y", "F_z"),
                      ax: Optional[Axes] = None) -> tuple[Figure, Axes]:
    """The achievable base wrenches of the plan's jets, cut along two wrench
    components (names of `spacebot.system.jets.WRENCH_AXES`) through the plan's
    demand where its jet rows bind hardest, with the demand's path in those
    two components over the plan and the binding wrench marked."""
    names = list(WRENCH_AXES)
    try:
        i, j = (names.index(a) for a in axes)
    except ValueError:
        raise ConfigError(f"axes must be two of {names}, got {list(axes)}") from None
    dyn = plan.problem.dynamics
    facets = dyn.jets.Facets()
    values, _ = plan.IntervalForces()
    W = values[:, [0, 3], :6].reshape(-1, 6)
    use = np.maximum(W @ facets.normals.T / facets.upper,
                     W @ facets.normals.T / facets.lower).max(axis=1)
    k = int(np.argmax(use))
    section = WrenchSection(facets, W[k], (i, j))
    if ax is None:
        with figure_style():
            fig, ax = plt.subplots(figsize=(5.6, 4.6), layout="constrained")
    else:
        fig = ax.figure
    closed = np.vstack([section, section[:1]])
    ax.fill(closed[:, 0], closed[:, 1], color="tab:blue", alpha=0.15,
            label="achievable (others as at the binding wrench)")
    ax.plot(closed[:, 0], closed[:, 1], color="tab:blue", lw=1.2)
    ax.plot(W[:, i], W[:, j], color="0.4", lw=0.9, label="plan's demand")
    ax.plot([W[k, i]], [W[k, j]], "o", color="tab:red",
            label=f"binding: {use[k]:.4f} of the set")
    unit = lambda a: _UNITS[a[0]]  # noqa: E731
    ax.set_xlabel(f"{axes[0]} [{unit(axes[0])}]")
    ax.set_ylabel(f"{axes[1]} [{unit(axes[1])}]")
    ax.set_title(f"Base wrenches of {dyn.jets.num_jets} jets ({facets.num_rows} facets)",
                 fontsize=10)
    ax.legend(loc="best", fontsize=8)
    return fig, ax


def PlotLayoutComparison(rows: Sequence[dict], ax: Optional[Axes] = None
                         ) -> tuple[Figure, np.ndarray]:
    """Time [s] and total impulse [N s] of one task on several layouts, as
    bars: rows of {"layout", "time_s", "total_impulse_Ns"}."""
    if ax is None:
        with figure_style():
            fig, ax = plt.subplots(1, 2, figsize=(8.0, 3.2), layout="constrained")
    else:
        ax = np.asarray(ax, dtype=object).ravel()
        fig = ax[0].figure
    labels = [r["layout"] for r in rows]
    x = np.arange(len(rows))
    for a, key, what in ((ax[0], "time_s", "optimal time [s]"),
                         (ax[1], "total_impulse_Ns", "total impulse [N·s]")):
        a.bar(x, [r[key] for r in rows], color="tab:blue")
        a.set_xticks(x, labels, rotation=15, fontsize=8)
        a.set_ylabel(what)
    return fig, ax


def PlotSingleFailures(nominal_s: float, failures: dict, ax: Optional[Axes] = None
                       ) -> tuple[Figure, Axes]:
    """The optimal time [s] with each single jet failed ({name: time}), the
    time with every jet working as a line."""
    if ax is None:
        with figure_style():
            fig, ax = plt.subplots(figsize=(7.0, 3.2), layout="constrained")
    else:
        fig = ax.figure
    names = list(failures)
    ax.bar(np.arange(len(names)), [failures[n] for n in names], color="tab:orange")
    ax.axhline(nominal_s, color="black", ls="--", lw=1, label="every jet working")
    ax.set_xticks(np.arange(len(names)), names, rotation=60, fontsize=7)
    ax.set_ylabel("optimal time [s]")
    low = min(nominal_s, min(failures.values()))
    ax.set_ylim(0.95 * low, 1.02 * max(failures.values()))
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title("One jet failed", fontsize=10)
    return fig, ax


def PlotPwmDrift(rates_hz: Sequence[float], drift_m: Sequence[float],
                 continuous_m: float, ax: Optional[Axes] = None) -> tuple[Figure, Axes]:
    """Base displacement [m] of on/off (PWM) flight against the control rate
    [Hz], with the continuous plan's as a line."""
    if ax is None:
        with figure_style():
            fig, ax = plt.subplots(figsize=(5.2, 3.4), layout="constrained")
    else:
        fig = ax.figure
    ax.loglog(rates_hz, drift_m, "o-", color="tab:red", label="on/off jets (PWM)")
    ax.axhline(continuous_m, color="tab:blue", ls="--", lw=1, label="continuous jets")
    ax.set_xlabel("control rate [Hz]")
    ax.set_ylabel("largest base displacement [m]")
    ax.legend(loc="best", fontsize=8)
    return fig, ax


__all__ = ["PlotLayoutComparison", "PlotPwmDrift", "PlotSingleFailures",
           "PlotWrenchSection", "WrenchSection"]
