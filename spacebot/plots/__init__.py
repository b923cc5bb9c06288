"""Static figures (matplotlib, saved as PNG and SVG files), one module per topic
over one common module (`common`: style, axes, reproducible saving): plans
(`plans`), checks (`check`), the robot's shapes and clearance (`geometry`),
jets (`jets`), modes (`modes`), Monte Carlo (`montecarlo`), pose paths
(`poses`), simulations (`simulation`), sizing (`sizing`).  Every function
takes results and ``ax=None`` and returns ``(fig, ax)``; none calls
``plt.show()``.
"""

from spacebot.plots.common import (
    SaveFigure,
    figure_style,
)
from spacebot.plots.geometry import PlotClearance, PlotScene
from spacebot.plots.plans import (
    PlotJetForces,
    PlotJointTorques,
    PlotLimitUse,
    PlotPath3D,
    PlotPhasePlane,
)

__all__ = [
    "PlotClearance",
    "PlotJetForces",
    "PlotJointTorques",
    "PlotLimitUse",
    "PlotPath3D",
    "PlotPhasePlane",
    "PlotScene",
    "SaveFigure",
    "figure_style",
]
