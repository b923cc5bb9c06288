"""The export stage: a plan taken into other tools.

Modules:

- `basilisk`: `ExportBasilisk` writes a plan as a Basilisk scenario (the
  spacecraft in Basilisk's conventions, the thruster on-times and joint
  torques per control period, the planned joint trajectory) with a runnable
  replay; `RunReplay` runs it in a Python with Basilisk (`BasiliskPython`),
  `ReadReplayLog` reads its log; `BasiliskSpacecraft`, `OnTimeCommands`,
  `SystemMassProperties`.
- `basilisk_replay`: the replay script itself (copied into the export as
  replay.py; it imports Basilisk and NumPy only, never spacebot).

Modules inside spacebot import from these submodules, not from this package.
"""

from spacebot.export.basilisk import (
    DEFAULT_CONTROL_HZ,
    EXPORT_TARGETS,
    BasiliskExport,
    BasiliskPython,
    BasiliskSpacecraft,
    ExportBasilisk,
    OnTimeCommands,
    ReadReplayLog,
    RunReplay,
    SystemMassProperties,
)

__all__ = [
    "DEFAULT_CONTROL_HZ",
    "EXPORT_TARGETS",
    "BasiliskExport",
    "BasiliskPython",
    "BasiliskSpacecraft",
    "ExportBasilisk",
    "OnTimeCommands",
    "ReadReplayLog",
    "RunReplay",
    "SystemMassProperties",
]
