"""Figures of Monte Carlo campaigns: the margin trade chart and the metrics'
histograms.

Each function takes campaign results (`spacebot.analysis.montecarlo.MonteCarloResult`)
and ``ax=None`` / ``axes=None``, returns ``(fig, ax)`` and never calls
``plt.show()``; save with `spacebot.plots.plans.SaveFigure`.
"""

from __future__ import annotations

from typing import Sequence

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from spacebot.analysis.montecarlo import METRICS, MonteCarloResult
from spacebot.plots.common import figure_style

_LABELS = {
    "max_base_displacement_m": ("largest base displacement", "m"),
    "max_base_rotation_rad": ("largest base rotation", "rad"),
    "max_path_error_m": ("largest path error", "m"),
}


def _summaries(results) -> list[dict]:
    """Campaign summaries sorted by margin, from `MonteCarloResult`s or their
    summaries (`MonteCarloResult.Summary()`, or a campaign's summary.json)."""
    out = [r.Summary() if isinstance(r, MonteCarloResult) else dict(r) for r in results]
    return sorted(out, key=lambda s: s["margin"])


def MarginTrade(results: Sequence["MonteCarloResult | dict"]) -> dict:
    """The trade of campaigns at several margins (results or their
    summaries), sorted by margin: margin (M,), plan time [s] (M,), and per
    metric (M,) its P99.73 and P50 and the success lower bound (M,)."""
    summaries = _summaries(results)
    out = {"margin": np.array([s["margin"] for s in summaries]),
           "plan_time_s": np.array([s["plan_time_s"] for s in summaries])}
    for key in ("p50", "p9973"):
        for m in METRICS:
            out[f"{key}_{m}"] = np.array([s[key][m] for s in summaries])
    out["success_lower_bound"] = np.array([s["success_lower_bound"] for s in summaries])
    return out


def PlotMarginTrade(results: Sequence["MonteCarloResult | dict"], axes=None
                    ) -> tuple[Figure, np.ndarray]:
    """Margin [-] against plan time [s] (left) and against the P99.73 (solid)
    and P50 (dashed) of the base displacement [m] and rotation [rad] (right,
    two scales), the requirements dotted: what a margin buys and costs.
    axes: two Axes, or None for a new figure."""
    trade = MarginTrade(results)
    if axes is None:
        with figure_style():
            fig, axes = plt.subplots(1, 2, figsize=(9.6, 3.8), layout="constrained")
    else:
        fig = axes[0].figure
    margin = trade["margin"]
    ax = axes[0]
    ax.plot(margin, trade["plan_time_s"], "o-", color="k")
    for x, t in zip(margin, trade["plan_time_s"]):
        ax.annotate(f"{t:.3f} s", (x, t), textcoords="offset points", xytext=(4, -10))
    ax.set_xlabel("control margin R (plan with 1 - R of every limit)")
    ax.set_ylabel("plan time [s]")
    ax.set_title("the time a margin costs")
    ax = axes[1]
    right = ax.twinx()
    first = _summaries(results)[0]
    requirements = first["requirements"]
    for axis, metric, color in ((ax, "max_base_displacement_m", "tab:blue"),
                                (right, "max_base_rotation_rad", "tab:red")):
        name, unit = _LABELS[metric]
        axis.plot(margin, trade[f"p9973_{metric}"], "o-", color=color,
                  label=f"{name}, P99.73")
        axis.plot(margin, trade[f"p50_{metric}"], "s--", color=color, alpha=0.6,
                  label=f"{name}, P50")
        axis.axhline(requirements[metric], color=color, ls=":", lw=1)
        axis.set_ylabel(f"{name} [{unit}]", color=color)
        axis.set_ylim(bottom=0)
    right.grid(False)
    ax.set_xlabel("control margin R")
    n = first["runs"]
    ax.set_title(f"what it buys ({n} runs a margin; requirements dotted)")
    lines = ax.get_lines() + right.get_lines()
    ax.legend([h for h in lines if h.get_label()[0] != "_"],
              [h.get_label() for h in lines if h.get_label()[0] != "_"],
              loc="upper right", fontsize=7)
    return fig, np.array([axes[0], axes[1], right])


def PlotMetricHistograms(result: MonteCarloResult, axes=None, bins: int = 20
                         ) -> tuple[Figure, np.ndarray]:
    """Histograms of the runs' metrics (one panel each, `METRICS`) with the
    requirement (red) and the P50 / P95 / P99.73 order statistics (dashed).
    axes: len(METRICS) Axes, or None for a new figure."""
    if axes is None:
        with figure_style():
            fig, axes = plt.subplots(1, len(METRICS), figsize=(10.5, 3.2),
                                     layout="constrained")
    else:
        fig = np.ravel(axes)[0].figure
    summary = result.Summary()
    requirements = result.spec.dispersions.requirements
    for ax, metric in zip(np.ravel(axes), METRICS):
        name, unit = _LABELS[metric]
        values = result.Column(metric)
        ax.hist(values, bins=bins, color="tab:gray", edgecolor="k", lw=0.4)
        ax.axvline(getattr(requirements, metric), color="tab:red", lw=2,
                   label="requirement")
        for key, style in (("p50", ":"), ("p95", "--"), ("p9973", "-.")):
            ax.axvline(summary[key][metric], color="k", ls=style, lw=1, label=key)
        ax.set_xlabel(f"{name} [{unit}]")
        ax.set_ylabel("runs")
        ax.legend(fontsize=7)
    np.ravel(axes)[0].set_title(
        f"{result.num_runs} runs, margin {result.spec.margin:g}: success "
        f"{summary['success_rate']:.3f} (>= {summary['success_lower_bound']:.3f} at "
        f"{result.confidence:g})", loc="left")
    return fig, np.ravel(axes)


__all__ = ["MarginTrade", "PlotMarginTrade", "PlotMetricHistograms"]
