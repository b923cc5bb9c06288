"""A tip-speed limit as a first-order bound on S'."""

from __future__ import annotations

import numpy as np

from spacebot.core.limits import SpeedBounds
from spacebot.path.curves import Path


def TipSpeedBounds(path: Path, s: np.ndarray, max_tip_speed_m_s: float):
    """The first-order bound of a tip-speed limit v [m/s] at S (N,): the tip
    moves at |p'(S)| S', so S' <= v / |p'(S)| -- v itself on an arc-length
    path (|p'| = 1), none (inf) where the tip stands still (a pure rotation).
    Returns a `spacebot.core.limits.SpeedBounds` (N, 1) named "tip speed"."""
    speed = np.linalg.norm(path.Evaluate(s).dp, axis=1)
    with np.errstate(divide="ignore"):
        v = np.where(speed > 1e-12, max_tip_speed_m_s / np.maximum(speed, 1e-300),
                     np.inf)
    return SpeedBounds(v[:, None], ["tip speed"])
