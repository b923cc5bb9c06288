"""The space manipulator as a Drake MultibodyPlant, read from the model
files: the spacecraft and arm (`model`), the reaction jets and the base
wrenches they can make (`jets`), reaction wheels (`wheels`), the
minimum-propellant allocation of a base wrench (`allocation`), the arm's
terms compiled from Drake's symbolic plant (`compiled_terms`) and the
model's signature (`signature`).
"""

from spacebot.system.allocation import (
    MinPropellantAllocation,
    PropellantOfImpulse,
)
from spacebot.system.jets import (
    JetSet,
    MakeJetSet,
    ParseFailedJets,
)
from spacebot.system.model import (
    AddSpaceRobot,
    ConfigureParser,
    MakeSpaceRobot,
    SpaceRobot,
)
from spacebot.system.signature import ModelSignature
from spacebot.system.wheels import (
    MakeWheelSet,
    WheelSet,
)

__all__ = [
    "AddSpaceRobot",
    "ConfigureParser",
    "JetSet",
    "MakeJetSet",
    "MakeSpaceRobot",
    "MakeWheelSet",
    "MinPropellantAllocation",
    "ModelSignature",
    "ParseFailedJets",
    "PropellantOfImpulse",
    "SpaceRobot",
    "WheelSet",
]
