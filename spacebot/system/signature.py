"""Which model a plan was made for: the system file, the default masses and
the jets' allocation, as one record (saved with a plan, compared on load)."""

from __future__ import annotations

import dataclasses

from spacebot.system.model import SpaceRobot


@dataclasses.dataclass(frozen=True)
class ModelSignature:
    """system_file: the system file the model came from; model: the default
    masses of the spacecraft's bodies and the jets' allocation matrix, and a
    payload's centre of mass and inertia, as text to 12 digits (what decides
    the dynamics)."""

    system_file: str = ""
    model: str = ""

    @classmethod
    def Of(cls, robot: SpaceRobot) -> "ModelSignature":
        """robot's signature (no context is made: the default masses)."""
        plant = robot.plant
        masses = [plant.get_body(i).default_mass() for i in plant.GetBodyIndices(
            robot.base_body.model_instance())]
        parts = [",".join(f"{m:.12g}" for m in masses)]
        parts += [f"{x:.12g}" for x in robot.allocation.ravel()]
        if robot.payload is not None:  # its mass is among the masses above
            parts.append("payload:" + ",".join(f"{x:.12g}" for x in (
                *robot.payload.com_E_m, *robot.payload.inertia.ravel())))
        return cls(robot.system_file, "|".join(parts))

    @classmethod
    def Parse(cls, text: str) -> "ModelSignature":
        """The signature written by `str` (a plan file's)."""
        system_file, _, model = str(text).partition("|")
        return cls(system_file, model)

    def SameModel(self, other: "ModelSignature") -> bool:
        """True when other describes the same dynamics (wherever its file is)."""
        return self.model == other.model

    def __bool__(self) -> bool:
        return bool(self.system_file or self.model)

    def __str__(self) -> str:
        return f"{self.system_file}|{self.model}"
