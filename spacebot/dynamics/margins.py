"""Control margins: plan with (1 - R) of every actuator, keep R for feedback.

A time-optimal plan drives some actuator to its limit somewhere; a feedback
loop that must correct a disturbance there has nothing left.  A margin R
(0 <= R < 1) plans with every force row's limits at (1 - R) of the
actuators' (`spacebot.dynamics.rows.PathDynamics.WithMargin`): the jets' limits
(for a redundant layout the zonotope of base wrenches shrinks by (1 - R)),
the motors' and any other actuator's rows.  The simulation then saturates
the actuators at their full limits, so the base hold and joint loops may use
the remaining R.  Planning time rises (the limits are lower), the margin for
feedback grows: `spacebot.analysis.montecarlo` measures that trade.
"""

from __future__ import annotations

from spacebot.core.checks import CheckNumber


def CheckMargin(margin, key: str = "--margin") -> float:
    """margin as a float in [0, 1) (the fraction of every actuator limit kept
    for feedback); ConfigError naming key otherwise."""
    return CheckNumber(key, margin, low=0.0, high=1.0, high_open=True)


__all__ = ["CheckMargin"]
