"""Control margins: plan with (1 - R) of every actuator, keep R for feedback.

A time-optimal plan drives some actuator to its limit somewhere; a feedback
loop that must correct a disturbance there has nothing left.  A margin R
(0 <= R < 1) plans with every force row's limits at (1 - R) of the
actuators' (`spacebot.dynamics.path_dynamics.PathDynamics.WithMargin`): the jets' limits
(for a redundant layout the zonotope of base wrenches shrinks by (1 - R)),
the motors' and any other actuator's rows.  The simulation then saturates
the actuators at their full limits, so the base hold and joint loops may use
the remaining R.  Planning time rises (the limits are lower), the margin for
feedback grows: `spacebot.analysis.montecarlo` measures that trade.
"""

from __future__ import annotations

import math

from spacebot.core.errors import ConfigError


def CheckMargin(margin, key: str = "--margin") -> float:
    """margin as a float in [0, 1); ConfigError naming key otherwise."""
    try:
        value = float(margin)
    except (TypeError, ValueError):
        raise ConfigError(f"{key} must be a number in [0, 1), got {margin!r}") from None
    if not (math.isfinite(value) and 0.0 <= value < 1.0):
        raise ConfigError(
            f"{key} must be in [0, 1) (the fraction of every actuator limit kept "
            f"for feedback), got {margin!r}"
        )
    return value


__all__ = ["CheckMargin"]
