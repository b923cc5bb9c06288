"""Questions asked of plans and motions: is a given motion within the limits
(`check`, on a `motion` and its `sampling`), how do the modes compare
(`compare`), will the plan hold on the real spacecraft (`montecarlo`), and
which redundancy objective is faster (`redundancy`).
"""

from spacebot.analysis.check import CheckMotion
from spacebot.analysis.check_result import CheckResult
from spacebot.analysis.compare import CompareModes
from spacebot.analysis.montecarlo import (
    MakeCampaignSpec,
    MonteCarloResult,
    RunCampaign,
    RunMonteCarlo,
)
from spacebot.analysis.motion import (
    JointMotion,
    LoadMotion,
    Motion,
    TimingLaw,
)
from spacebot.analysis.redundancy import CompareRedundancy

__all__ = [
    "CheckMotion",
    "CheckResult",
    "CompareModes",
    "CompareRedundancy",
    "JointMotion",
    "LoadMotion",
    "MakeCampaignSpec",
    "MonteCarloResult",
    "Motion",
    "RunCampaign",
    "RunMonteCarlo",
    "TimingLaw",
]
