"""Static figures (matplotlib, saved as PNG and SVG files), one module per topic
over one common module (`common`: style, axes, reproducible saving): plans
(`plans`), checks (`check`), jets (`jets`), modes (`modes`), Monte Carlo
(`montecarlo`), pose paths (`poses`), simulations (`simulation`), sizing
(`sizing`).  Every function takes results and ``ax=None`` and returns
``(fig, ax)``; none calls ``plt.show()``.
"""

from spacebot.plots.common import (
    SaveFigure,
    figure_style,
)
from spacebot.plots.plans import (
    PlotJetForces,
    PlotJointTorques,
    PlotLimitUse,
    PlotPath3D,
    PlotPhasePlane,
)

__all__ = [
    "PlotJetForces",
    "PlotJointTorques",
    "PlotLimitUse",
    "PlotPath3D",
    "PlotPhasePlane",
    "SaveFigure",
    "figure_style",
]
