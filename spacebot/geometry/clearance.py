"""The least distance between the robot's shapes along a motion, with a bound
that holds between the samples.

A motion is given as samples of the arm's angles q at a coordinate x (the path
coordinate S of a path, or the time of a simulation), with dq/dx and
d2q/dx2 there.  Between two samples a and b, joint i turns by at most

    V_i = max(|q_b - q_a|, h (max(|q'_a|, |q'_b|) + h max(|q''_a|, |q''_b|)))

(h = x_b - x_a; the second term is |q'| at an end plus the change a q'' of up
to twice the ends' larger one gives it over the interval), so a point of a
shape moves by at most sum_i V_i R_i, R_i its largest distance from joint i's
axis over the interval, and a pair's signed distance changes by at most
delta = the sum of that over the joints that move one shape of the pair but
not the other.  R_i is the larger of its values at the interval's ends (from
the shape's corners or axis ends, `RobotScene.Evaluate`) plus how far the
joints beyond joint i can move the shape in the interval (bounded by
`RobotScene.fixed_radii`, true at every configuration).  Since
the distance at any x between a and b is at least d_a - delta(a, x) and at
least d_b - delta(x, b), the interval's least distance is at least

    (d_a + d_b - delta(a, b)) / 2,

whatever the shapes do between the samples, provided the joints' travel stays
within V (exact for a joint-space spline, whose q'' is linear in S between
knots; on a Cartesian path an assumption, that q'' changes by less than a
factor two over an interval, which the grid's 0.05 rad joint steps make
reasonable away from singularities; a simulation's q'' is the logged rates'
finite difference).  So a panel thinner than the samples' spacing is not
stepped over: the bound of the interval that crosses it falls below zero and
the interval is split.  Why not SceneGraph's continuous collision checks:
Drake has none for a swept articulated robot.

The bound also subtracts how far Drake's distance of the pair may be off
(`spacebot.geometry.scene.DISTANCE_ERROR_M`, 1 mm for pairs with a box,
cylinder or ellipsoid in them: an iterative query).

`ClearanceAlong` starts from a few samples of the given ones (the grid), splits
at the middle every interval whose bound is below the least sampled distance
less max(`tolerance_m`, `RELATIVE_TOLERANCE` of it) or below the required
clearance, and, when an interval is one grid step long, goes between grid
points with `motion_at` (the path's own kinematics there).  It stops as soon
as a sample is closer than the required clearance (the motion is refused; its
depth need not be pinned).  The result's `lower_bound_m` is the certified
least distance, `min_clearance_m` the least sampled one (a real
configuration's, within the tolerance of the bound once refined).
"""

from __future__ import annotations

import dataclasses
import logging
from typing import Callable, Optional

import numpy as np

from spacebot.geometry.scene import RobotScene

_logger = logging.getLogger(__name__)

DEFAULT_TOLERANCE_M = 2e-3
"""How close (m) the certified least distance must come to the least sampled
one (the refinement stops there)."""

FIRST_SAMPLES = 16
"""Intervals of the first sampling (evenly spaced grid points)."""

RELATIVE_TOLERANCE = 0.25
"""... or within this fraction of the least sampled distance, if that is more
(a far path needs no millimetres)."""

MAX_ROUNDS = 60
"""Rounds of splitting at most (each halves the intervals it splits)."""


@dataclasses.dataclass
class Clearance:
    """The clearance of a motion.

    checked: False when the model has no collision shapes (nothing else is
    then set).  min_clearance_m: the least signed distance sampled [m]
    (negative: the shapes overlap by that much); lower_bound_m: the
    certified least distance between the samples; closest_pair: the two
    shapes' names; closest_at: the coordinate (S [m or rad], or t [s]) of
    the least sample; required_m: the clearance the task requires; x, distance:
    every sample taken, rising, and its least distance over the pairs;
    pair: each sample's closest pair (index into pair_names); pair_names;
    q_closest: the arm's angles at the closest sample.
    """

    checked: bool
    min_clearance_m: float = np.inf
    lower_bound_m: float = np.inf
    closest_pair: tuple = ()
    closest_at: float = np.nan
    required_m: float = 0.0
    x: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    distance: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    pair: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, int))
    pair_names: list = dataclasses.field(default_factory=list)
    q_closest: Optional[np.ndarray] = None
    # The samples' coordinates around the interval of the least certified bound.
    bound_between: tuple = ()
    bound_pair: tuple = ()

    @property
    def ok(self) -> bool:
        """True when the motion keeps the required clearance (certified)."""
        return (not self.checked) or self.lower_bound_m >= self.required_m

    @property
    def collides(self) -> bool:
        return self.checked and self.min_clearance_m < 0.0

    @property
    def violated(self) -> bool:
        """True when the motion collides or may come closer than required: a
        plan refuses it, a check reports it (`Violation`)."""
        return not self.ok or self.collides

    def Violation(self, at_name: str = "S", unit: str = "m") -> str:
        """One line naming the pair, the distance and where (for a refusal)."""
        a, b = self.closest_pair
        where = f"{at_name} = {self.closest_at:.6g} {unit}"
        if self.min_clearance_m < 0.0:
            return (f"{a!r} and {b!r} collide at {where} (they overlap by "
                    f"{-self.min_clearance_m:.3g} m)")
        if self.min_clearance_m < self.required_m:
            return (f"{a!r} and {b!r} come within {self.min_clearance_m:.3g} m at "
                    f"{where}, closer than clearance_m = {self.required_m:g} m")
        lo, hi = self.bound_between
        a, b = self.bound_pair
        return (f"{a!r} and {b!r} may come within {self.lower_bound_m:.3g} m between "
                f"{at_name} = {lo:.6g} and {hi:.6g} {unit} (the certified bound, with "
                f"Drake's distance error), closer than clearance_m = "
                f"{self.required_m:g} m")

    def Summary(self) -> dict:
        """The JSON keys of the command line (None where nothing is checked):
        closest_at_S_m is S (in rad on a joint-space path, as every S);
        clearance_lower_bound_m the certified bound that decides."""
        if not self.checked:
            return {"min_clearance_m": None, "closest_pair": None,
                    "closest_at_S_m": None, "clearance_lower_bound_m": None}
        return {"min_clearance_m": float(self.min_clearance_m),
                "closest_pair": list(self.closest_pair),
                "closest_at_S_m": float(self.closest_at),
                "clearance_lower_bound_m": float(self.lower_bound_m)}

    def Describe(self, at_name: str = "S", unit: str = "m") -> str:
        if not self.checked:
            return "clearance: not checked (the model has no pair of shapes to check)"
        a, b = self.closest_pair
        return (f"clearance: {self.min_clearance_m:.4g} m ({a} to {b}, at {at_name} = "
                f"{self.closest_at:.4g} {unit}; at least {self.lower_bound_m:.4g} m "
                "between samples)")


def _Travel(x, q, dq, ddq) -> np.ndarray:
    """Per joint, the most it turns between consecutive samples (K-1, na)."""
    h = np.diff(x)[:, None]
    rate = np.maximum(np.abs(dq[:-1]), np.abs(dq[1:]))
    curve = np.maximum(np.abs(ddq[:-1]), np.abs(ddq[1:]))
    return np.maximum(np.abs(np.diff(q, axis=0)), h * (rate + h * curve))


def _PairDelta(scene: RobotScene, travel: np.ndarray, R: np.ndarray) -> np.ndarray:
    """The most each pair's distance changes over each interval (K-1, P):
    travel (K-1, na) the joints' turns, R (K, na, n) the shapes' radii about
    the joints' axes at the samples."""
    # How far the joints beyond joint i move shape g in the interval (K-1, na, n).
    beyond = np.einsum("ij,kj,jg->kig", scene.outboard.astype(float), travel,
                       scene.fixed_radii)
    radius = np.maximum(R[:-1], R[1:]) + beyond
    a, b = scene.pair_a, scene.pair_b
    return (np.einsum("ki,kip,ip->kp", travel, radius[:, :, a], scene.moves_a)
            + np.einsum("ki,kip,ip->kp", travel, radius[:, :, b], scene.moves_b))


def ClearanceAlong(
    scene: RobotScene,
    x: np.ndarray,
    q: np.ndarray,
    dq: np.ndarray,
    ddq: np.ndarray,
    required_m: float = 0.0,
    motion_at: Optional[Callable] = None,
    tolerance_m: float = DEFAULT_TOLERANCE_M,
) -> Clearance:
    """The clearance of the motion sampled at x (K,) rising, with the arm's
    angles q (K, na) and their first and second derivatives in x there (see
    the module docstring).  motion_at: x' (M,) -> (q, dq, ddq) at points
    between the samples (None: the bound stays at the samples' spacing)."""
    if not scene.has_shapes:
        return Clearance(checked=False, required_m=float(required_m))
    x = np.asarray(x, dtype=float)
    q, dq, ddq = (np.asarray(a, dtype=float) for a in (q, dq, ddq))
    K = len(x)
    grid_travel = np.vstack([np.zeros(q.shape[1]), np.cumsum(
        _Travel(x, q, dq, ddq), axis=0)])
    first = np.unique(np.linspace(0, K - 1, min(K, FIRST_SAMPLES + 1)).round().astype(int))
    # The samples, rising in x: their grid index (-1: between grid points).
    S = x[first]
    Q, DQ, DDQ = q[first], dq[first], ddq[first]
    G = first.copy()
    D, R = scene.Evaluate(Q)
    lb = np.zeros(0)
    for _ in range(MAX_ROUNDS):
        on_grid = (G[:-1] >= 0) & (G[1:] >= 0)
        travel = _Travel(S, Q, DQ, DDQ)
        travel[on_grid] = grid_travel[G[1:][on_grid]] - grid_travel[G[:-1][on_grid]]
        delta = _PairDelta(scene, travel, R)
        pair_lb = np.minimum(np.minimum(D[:-1], D[1:]),
                             0.5 * (D[:-1] + D[1:] - delta)) - scene.pair_error
        lb = pair_lb.min(axis=1)
        least = D.min()
        if least < required_m:  # refused already: no need to pin the depth
            break
        # The most a split can give an interval: its ends' distances less
        # Drake's error; where the target lies above that, splitting is vain.
        cap = (np.minimum(D[:-1], D[1:]) - scene.pair_error).min(axis=1)
        goal = least - max(tolerance_m, RELATIVE_TOLERANCE * least)
        need = ((lb < goal) & (cap > goal)) | ((lb < required_m) & (cap > required_m))
        # Split on the grid while an interval spans two grid steps or more,
        # then between grid points (with motion_at) while it moves at all.
        splits_on_grid = on_grid & (np.diff(G) >= 2)
        need &= splits_on_grid | ((motion_at is not None) & (delta.max(axis=1) > 1e-7))
        if not np.any(need):
            break
        k = np.flatnonzero(need)
        on = splits_on_grid[k]
        new_g = np.where(on, (G[k] + G[k + 1]) // 2, -1)
        new_x = np.where(on, x[np.maximum(new_g, 0)], 0.5 * (S[k] + S[k + 1]))
        new_q = np.empty((len(k), q.shape[1]))
        new_dq, new_ddq = np.empty_like(new_q), np.empty_like(new_q)
        g = new_g[on]
        new_q[on], new_dq[on], new_ddq[on] = q[g], dq[g], ddq[g]
        if not np.all(on):
            new_q[~on], new_dq[~on], new_ddq[~on] = motion_at(new_x[~on])
        new_D, new_R = scene.Evaluate(new_q)
        order = np.argsort(np.concatenate([S, new_x]), kind="stable")
        S = np.concatenate([S, new_x])[order]
        Q = np.concatenate([Q, new_q])[order]
        DQ = np.concatenate([DQ, new_dq])[order]
        DDQ = np.concatenate([DDQ, new_ddq])[order]
        G = np.concatenate([G, new_g])[order]
        D = np.concatenate([D, new_D])[order]
        R = np.concatenate([R, new_R])[order]
    else:
        _logger.warning("clearance: %d rounds of splitting did not settle", MAX_ROUNDS)
    best = np.unravel_index(int(np.argmin(D)), D.shape)
    _logger.info("clearance: %d samples, least %.4g m", len(S), D[best])
    weakest = int(np.argmin(lb)) if lb.size else 0
    weakest_pair = int(np.argmin(pair_lb[weakest]))
    return Clearance(
        checked=True, min_clearance_m=float(D[best]),
        lower_bound_m=float(min(lb.min() if lb.size else D[best], D[best])),
        bound_between=(float(S[weakest]), float(S[min(weakest + 1, len(S) - 1)])),
        bound_pair=scene.pair_names[weakest_pair],
        closest_pair=scene.pair_names[best[1]], closest_at=float(S[best[0]]),
        required_m=float(required_m), x=S, distance=D.min(axis=1),
        pair=D.argmin(axis=1), pair_names=list(scene.pair_names),
        q_closest=Q[best[0]].copy())
