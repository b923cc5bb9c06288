"""The discrete model's timing law: the grid's times from the speeds at the grid.

Every spacebot planner's profile holds S' at the grid points and a constant
S'' on every interval (`spacebot.planning.plan`), so interval k takes
t_{k+1} - t_k = 2 (s_{k+1} - s_k) / (S'_k + S'_{k+1}).
"""

from __future__ import annotations

import numpy as np

from spacebot.core.errors import InfeasibleError


def times_from_speeds(s: np.ndarray, sdot: np.ndarray) -> np.ndarray:
    """Grid times t (N,) [s] of constant-S'' intervals with speeds sdot (N,)."""
    ds = np.diff(s)
    denom = sdot[:-1] + sdot[1:]
    if np.any(denom <= 0):
        k = int(np.flatnonzero(denom <= 0)[0])
        raise InfeasibleError(
            f"the path speed is zero on the interval S = {s[k]:.6g}..{s[k + 1]:.6g}: "
            "the path cannot be traversed"
        )
    return np.concatenate([[0.0], np.cumsum(2.0 * ds / denom)])
