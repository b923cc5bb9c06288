"""What every figure shares: spacebot's style, new axes and panels, and
reproducible saving (`SaveFigure`: PNG and SVG byte-identical from run to
run, written atomically).

Nothing here changes matplotlib's global settings: `figure_style` is a context
for the few settings the figures use, and `SaveFigure` fixes ``svg.hashsalt``
only while it saves.
"""

from __future__ import annotations

import contextlib
import io
import os
from pathlib import Path
from typing import Iterator, Optional

import matplotlib
import matplotlib.pyplot as plt
import matplotlib.ticker
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from spacebot.core.files import atomic_write_bytes

SAVE_DPI = 120
"""Resolution of saved PNG files [dots per inch]."""

SVG_HASHSALT = "spacebot"
"""Salt of the SVG element ids, fixed so that saved SVG files are reproducible."""

_STYLE = {
    "font.size": 9.0,
    "axes.titlesize": 10.0,
    "legend.fontsize": 8.0,
    "legend.framealpha": 0.9,
    "axes.grid": True,
    "grid.alpha": 0.35,
    "lines.linewidth": 1.5,
}


@contextlib.contextmanager
def figure_style() -> Iterator[None]:
    """A context with spacebot's figure settings (font sizes, grid).

    The plot functions create their figures inside it; wrap your own figure
    creation in it to match.  Global rcParams are restored on exit.
    """
    with matplotlib.rc_context(_STYLE):
        try:
            yield
        finally:
            # A backend that starts inside the context (the notebooks' inline
            # one, on the first figure) turns interactive mode on; keep it on,
            # or later figures are never shown.
            interactive = matplotlib.is_interactive()
    matplotlib.interactive(interactive)


def SetEqualAxes3D(ax, points: np.ndarray, margin: float = 0.04,
                   zoom: float = 1.05) -> None:
    """3-D axes ax around points (K, 3) [m] with a margin (a fraction of the
    largest extent), the same scale on all three axes and five ticks each."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    pad = margin * np.max(hi - lo)
    lo, hi = lo - pad, hi + pad
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(hi - lo, zoom=zoom)
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(matplotlib.ticker.MaxNLocator(5))


def NewAxes(ax: Optional[Axes], figsize, **subplot_kw) -> tuple[Figure, Axes, bool]:
    """(fig, ax, created): ax's figure, or a new figure with one axes."""
    if ax is not None:
        return ax.figure, ax, False
    with figure_style():
        fig, ax = plt.subplots(figsize=figsize, layout="constrained", subplot_kw=subplot_kw)
    return fig, ax, True


def NewPanels(
    axes, count: int, ncols: int, panel_size
) -> tuple[Figure, np.ndarray, bool]:
    """(fig, axes (count,), created) for a figure with one panel per actuator."""
    if axes is not None:
        flat = np.asarray(axes, dtype=object).ravel()
        if flat.size != count:
            raise ValueError(f"need {count} axes, got {flat.size}")
        return flat[0].figure, flat, False
    nrows = int(np.ceil(count / ncols))
    with figure_style():
        fig, grid = plt.subplots(
            nrows, ncols, sharex=True, squeeze=False, layout="constrained",
            figsize=(panel_size[0] * ncols, panel_size[1] * nrows + 0.5),
        )
    flat = grid.ravel()
    for extra in flat[count:]:
        extra.remove()
    return fig, flat[:count], True


# --- saving -------------------------------------------------------------------

# The saved formats and their metadata: no software tag in PNG, no date in SVG.
_FORMATS = {"png": {"Software": None}, "svg": {"Date": None}}


def _render_settled(fig: Figure, max_cycles: int = 8) -> dict[str, bytes]:
    """The bytes of fig in each of _FORMATS, once its layout has settled.

    A layout engine (constrained layout) places the axes from the text extents
    of the previous draw, and PNG and SVG measure text slightly differently, so
    the first few draws of a figure differ in the last digits (and SVG clip-path
    ids hash those digits).  Rendering both formats until the axes positions
    repeat exactly brings a fresh figure and one saved before to the same
    bytes.
    """
    previous = None
    for _ in range(max_cycles):
        rendered = {}
        for fmt, metadata in _FORMATS.items():
            buffer = io.BytesIO()
            fig.savefig(buffer, format=fmt, dpi=SAVE_DPI, metadata=metadata)
            rendered[fmt] = buffer.getvalue()
        if fig.get_layout_engine() is None:
            return rendered
        positions = [ax.get_position().bounds for ax in fig.axes]
        if positions == previous:
            return rendered
        previous = positions
    return rendered


def FigureStem(path: "str | os.PathLike") -> str:
    """The stem `SaveFigure` takes from a name a user gave: OUT, OUT.png or
    OUT.svg all mean OUT (written as OUT.png and OUT.svg)."""
    path = os.fspath(path)
    stem, ext = os.path.splitext(path)
    return stem if ext in (".png", ".svg") else path


def SaveFigure(fig: Figure, path_stem: "str | os.PathLike") -> tuple[Path, Path]:
    """Writes fig to ``<path_stem>.png`` and ``<path_stem>.svg``, reproducibly.

    Same figure, same bytes: the SVG has no date and fixed element ids
    (``svg.hashsalt`` = SVG_HASHSALT while saving), the PNG no software tag,
    both at SAVE_DPI, and the layout is settled first (a few draws).  Each file
    is rendered into memory and then written atomically
    (`spacebot.core.files.atomic_write_bytes`), so an interrupted save leaves no
    half-written file.
    fig: the matplotlib Figure.
    path_stem: the file name without extension; folders are created.
    Returns the (png, svg) paths.
    """
    stem = os.fspath(path_stem)
    with matplotlib.rc_context({"svg.hashsalt": SVG_HASHSALT}):
        rendered = _render_settled(fig)
    png = atomic_write_bytes(f"{stem}.png", rendered["png"])
    svg = atomic_write_bytes(f"{stem}.svg", rendered["svg"])
    return png, svg


__all__ = ["NewAxes", "NewPanels", "SAVE_DPI", "SVG_HASHSALT", "SaveFigure", "figure_style"]
