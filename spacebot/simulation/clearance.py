"""The clearance of a simulated motion: the robot's shapes at the arm angles
the simulation flew (which leave the planned path by its tracking error),
with the sampling bound of `spacebot.geometry.clearance` between the logged
samples (their times; no splitting between them)."""

from __future__ import annotations

import numpy as np

from spacebot.geometry.clearance import Clearance, ClearanceAlong
from spacebot.planning.clearance import SceneOf
from spacebot.simulation.result import SimulationResult


def SimulatedClearance(result: SimulationResult, plan) -> Clearance:
    """result's clearance against plan's clearance_m; closest_at is the
    plan's S at the closest sample's time [m or rad]."""
    problem = plan.problem
    scene = SceneOf(problem.robot)
    t, keep = np.unique(np.asarray(result.t, dtype=float), return_index=True)
    q, qdot = result.q[keep], result.qdot[keep]
    if len(t) < 2:
        return ClearanceAlong(scene, np.array([0.0, 1.0]), np.vstack([q, q]),
                              np.zeros((2, q.shape[1])), np.zeros((2, q.shape[1])),
                              problem.clearance_m)
    qddot = np.gradient(qdot, t, axis=0)
    clearance = ClearanceAlong(scene, t, q, qdot, qddot, problem.clearance_m)
    if clearance.checked:
        clearance.closest_at = float(plan.PathStateAt(
            np.array([min(clearance.closest_at, plan.duration)]))[0][0])
    return clearance
