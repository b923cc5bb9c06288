"""The actuation, chosen once: which actuators hold or move the base.

A task's ``mode`` string is parsed here, once, at the edge (`ParseActuation`);
everything downstream asks the object, never the string:

* `HeldBase` (the paper's, ``held``): the jets hold the base still; the
  required forces are the base wrench and the joint torques
  (`spacebot.dynamics.held`).
* `FreeFloating` (``free``): jets off, total momentum zero; the base moves
  (`spacebot.dynamics.modes`).
* `ReactionWheels` (``wheels``): jets off, the base's attitude held by
  reaction wheels, its translation free (`spacebot.dynamics.modes`).

Each knows which of the base's six velocities [w; v] move freely, whether it
flies the jets and the wheels, and the rows it produces
(`CalcPathDynamics`); the simulation asks the same object what to add to
its diagram (`spacebot.simulation.modes`).
"""

from __future__ import annotations

import dataclasses
from typing import Optional, Sequence

import numpy as np

from spacebot.config.task import MODES
from spacebot.core.errors import ConfigError
from spacebot.dynamics.held import CalcHeldPathDynamics
from spacebot.dynamics.modes import CalcModePathDynamics, ModeSummary
from spacebot.dynamics.rows import PathDynamics, UniformGrid
from spacebot.kinematics.common import DEFAULT_SINGULARITY_TOLERANCE
from spacebot.kinematics.solve import SolvePathKinematics


@dataclasses.dataclass(frozen=True)
class Actuation:
    """What holds or moves the base.  name: the mode's name in task files and
    JSON ("held", "free", "wheels"); free_base: which of the base's velocities
    [w; v] (6,) move freely; uses_jets, uses_wheels: which actuators fly."""

    name: str
    free_base: tuple
    uses_jets: bool
    uses_wheels: bool

    @property
    def free_base_coordinates(self) -> np.ndarray:
        """free_base as a (6,) bool array."""
        return np.array(self.free_base, dtype=bool)

    @property
    def holds_attitude(self) -> bool:
        """True where something (jets or wheels) holds the base's attitude."""
        return not any(self.free_base[:3])

    @property
    def moves_base(self) -> bool:
        """True where the base moves along a plan (zero momentum)."""
        return any(self.free_base)

    def CalcPathDynamics(self, robot, kinematics, jet_force_N: Optional[float] = None,
                         motor_torque_Nm: Optional[float] = None,
                         failed_jets: Sequence[str] = (),
                         jet_facets: "Optional[np.ndarray] | str" = "choose"
                         ) -> PathDynamics:
        """m*, b* and the limits of this actuation at the kinematics' grid
        (`spacebot.dynamics.rows.PathDynamics`).  jet_force_N, failed_jets and
        jet_facets apply to the jets (refused where they are off)."""
        if not self.uses_jets:
            if jet_force_N is not None or failed_jets:
                raise ConfigError(f"mode {self.name} plans with the jets off: no jet "
                                  "limits to set or fail (use mode held)")
            return CalcModePathDynamics(robot, kinematics, self, motor_torque_Nm)
        return CalcHeldPathDynamics(robot, kinematics, jet_force_N, motor_torque_Nm,
                                    failed_jets, jet_facets, actuation=self)

    def Summary(self, plan) -> dict:
        """This actuation's entries of a plan's summary (`ModeSummary`)."""
        return ModeSummary(plan, self)

    def __str__(self) -> str:
        return self.name


HeldBase = Actuation("held", (False,) * 6, uses_jets=True, uses_wheels=False)
FreeFloating = Actuation("free", (True,) * 6, uses_jets=False, uses_wheels=False)
ReactionWheels = Actuation("wheels", (False,) * 3 + (True,) * 3, uses_jets=False,
                           uses_wheels=True)
ACTUATIONS = {a.name: a for a in (HeldBase, FreeFloating, ReactionWheels)}
assert tuple(ACTUATIONS) == MODES


def ParseActuation(mode: "str | Actuation", where: str = "task") -> Actuation:
    """The actuation of a mode name (or the actuation itself); ConfigError
    naming where for an unknown name."""
    if isinstance(mode, Actuation):
        return mode
    try:
        return ACTUATIONS[mode]
    except (KeyError, TypeError):
        raise ConfigError(f"{where}: unknown mode {mode!r}; mode must be one of "
                          f"{', '.join(MODES)}") from None


def CalcPathDynamics(
    robot,
    kinematics,
    jet_force_N: Optional[float] = None,
    motor_torque_Nm: Optional[float] = None,
    failed_jets: Sequence[str] = (),
    jet_facets: "Optional[np.ndarray] | str" = "choose",
    actuation: "Actuation | str" = HeldBase,
) -> PathDynamics:
    """m*, b* and the limits of T* at the kinematics' grid points, for an
    actuation (default the paper's `HeldBase`; see `Actuation.CalcPathDynamics`).

    jet_force_N, motor_torque_Nm: limits that replace every jet's and every
    motor's.  failed_jets: names of jets planned as giving no force (raises
    ConfigError for an unknown name or when the rest cannot hold the base).
    jet_facets: the jets' facet rows to keep (indices into `JetSet.Facets`),
    None for all, "choose" for `ChooseJetFacets` on this path.
    """
    return ParseActuation(actuation).CalcPathDynamics(
        robot, kinematics, jet_force_N, motor_torque_Nm, failed_jets, jet_facets)


def MakePathDynamics(robot, path, num_points: int = 1000, elbow_sign: int = 1,
                     jet_force_N: Optional[float] = None,
                     motor_torque_Nm: Optional[float] = None,
                     singularity_tolerance: float = DEFAULT_SINGULARITY_TOLERANCE
                     ) -> PathDynamics:
    """Kinematics and held-base dynamics of a path on a uniform grid of
    num_points."""
    s = UniformGrid(path.length, num_points)
    kinematics = SolvePathKinematics(robot, path, s, elbow_sign, singularity_tolerance)
    return CalcPathDynamics(robot, kinematics, jet_force_N, motor_torque_Nm)
