"""The one form of limits every planner sees, and the actuators that produce it.

Along a path the actuators must supply the required generalized forces

    F(S) = F_m(S) S'' + F_b(S) S'^2,    F = [wrench on the base about its
                                             centre of mass, in B, [M; F] (6);
                                             the arm's joint torques (na)]

(`spacebot.dynamics.rows`).  Every limit, whatever actuator it belongs to, is a named
row on F at each grid point k:

    lower[k] + lower_slope[k] S' <= G F <= upper[k] + upper_slope[k] S'

with a constant row matrix G (K, nF), plus first-order bounds S' <= v_max[k]
(`SpeedBounds`).  Substituting F gives the rows on (S'', S'^2) that the Limit
Curve, the planners, `check` and sizing consume (`spacebot.dynamics.rows.Rows`):
they never ask which actuator a row belongs to.  Each row carries a group name
("jet", "motor", ...) for reports and for sizing, which scales one group's
limits at a time.

Adding an actuator
------------------
Write a function that returns its `ForceRows` (and, for a capacity such as a
wheel's stored momentum or a joint's speed, its `SpeedBounds`), and stack them
in `spacebot.dynamics.held.CalcHeldPathDynamics`.  Nothing in `spacebot.planning`
changes.
"""

from __future__ import annotations

import dataclasses
from typing import Optional, Sequence

import numpy as np

from spacebot.core.errors import ConfigError

JET = "jet"
MOTOR = "motor"


@dataclasses.dataclass
class ForceRows:
    """K named rows on the required generalized forces F (nF,) at N grid points.

    G: (K, nF) row matrix.  lower, upper: (N, K) bounds [N or N m];
    lower_slope, upper_slope: (N, K) their change per unit S' [N s/m or
    N m s/m] (torque-speed lines).  names, groups: (K,) a row's name and the
    actuator group it limits.
    """

    G: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    lower_slope: np.ndarray
    upper_slope: np.ndarray
    names: list[str]
    groups: list[str]

    @property
    def num_rows(self) -> int:
        return self.G.shape[0]

    def Subset(self, keep: np.ndarray) -> "ForceRows":
        """The rows where keep (K,) is True."""
        keep = np.asarray(keep, dtype=bool)
        return ForceRows(
            G=self.G[keep], lower=self.lower[:, keep], upper=self.upper[:, keep],
            lower_slope=self.lower_slope[:, keep], upper_slope=self.upper_slope[:, keep],
            names=[n for n, k in zip(self.names, keep) if k],
            groups=[g for g, k in zip(self.groups, keep) if k],
        )


def StackRows(parts: Sequence[ForceRows]) -> ForceRows:
    """The rows of parts, in order, as one `ForceRows`."""
    return ForceRows(
        G=np.vstack([p.G for p in parts]),
        lower=np.hstack([p.lower for p in parts]),
        upper=np.hstack([p.upper for p in parts]),
        lower_slope=np.hstack([p.lower_slope for p in parts]),
        upper_slope=np.hstack([p.upper_slope for p in parts]),
        names=[n for p in parts for n in p.names],
        groups=[g for p in parts for g in p.groups],
    )


@dataclasses.dataclass
class SpeedBounds:
    """First-order bounds S' <= v_max[:, j] at N grid points.

    v_max: (N, J) [m/s or rad/s] (J = 0: none); names: (J,).
    """

    v_max: np.ndarray
    names: list[str]

    @classmethod
    def Empty(cls, num_points: int) -> "SpeedBounds":
        return cls(np.zeros((num_points, 0)), [])

    @property
    def num_bounds(self) -> int:
        return self.v_max.shape[1]

    def Interpolated(self, s_new: np.ndarray, s: np.ndarray) -> "SpeedBounds":
        """The bounds at path coordinates s_new (M,), linear in S between the
        grid s (N,) they are given on."""
        return SpeedBounds(InterpolateColumns(s_new, s, self.v_max), list(self.names))

    def Lowest(self) -> np.ndarray:
        """The binding bound at each grid point (N,) (inf where none)."""
        if self.num_bounds == 0:
            return np.full(self.v_max.shape[0], np.inf)
        return self.v_max.min(axis=1)


def InterpolateColumns(x_new: np.ndarray, x: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Every column of a (N, J), given at x (N,), interpolated linearly at
    x_new (M,): (M, J)."""
    out = np.empty((len(x_new), a.shape[1]))
    for j in range(a.shape[1]):
        out[:, j] = np.interp(x_new, x, a[:, j])
    return out


def JetRows(jets, num_points: int, num_arm_joints: int,
            facets: Optional[np.ndarray] = None) -> ForceRows:
    """The jets' rows: the facets of the base wrenches they can make.

    jets: a `spacebot.system.jets.JetSet`.  A plan may use any jet forces within
    their limits that give the base wrench W = [M; F] it needs, so W must lie
    in the zonotope {A F : lower <= F <= upper}; its facet rows c . W in
    [lower, upper] say exactly that (`spacebot.system.jets.JetSet.Facets`).  For the
    paper's six two-way jets they are one row a jet, (A^-1 W)_i within the
    jet's limits [N].  facets: indices of the facets to keep (None: all).
    """
    all_facets = jets.Facets()
    index = np.arange(all_facets.num_rows) if facets is None else np.asarray(facets)
    R = len(index)
    G = np.zeros((R, 6 + num_arm_joints))
    G[:, :6] = all_facets.normals[index]
    zeros = np.zeros((num_points, R))
    return ForceRows(
        G=G, lower=np.tile(all_facets.lower[index], (num_points, 1)),
        upper=np.tile(all_facets.upper[index], (num_points, 1)),
        lower_slope=zeros, upper_slope=zeros.copy(),
        names=[all_facets.names[i] for i in index], groups=[JET] * R,
    )


def MotorRows(robot, dq: np.ndarray, motor_torque_Nm: Optional[float] = None
              ) -> ForceRows:
    """One row a joint motor: |tau_j| <= tau_max_j (1 - |q'_j S'| / free_speed_j).

    dq: q'(S) at the grid (N, na) [rad per unit S]; motor_torque_Nm replaces
    every motor's stall torque [N m].  Without a no-load speed (inf) the
    slope is zero.
    """
    na, N = robot.num_arm_joints, len(dq)
    G = np.zeros((na, 6 + na))
    G[:, 6:] = np.eye(na)
    tau_max = (
        robot.motor_max_Nm if motor_torque_Nm is None else np.full(na, motor_torque_Nm)
    )
    slope = tau_max / robot.motor_free_speed_rad_s * np.abs(dq)
    return ForceRows(
        G=G, lower=np.tile(-tau_max, (N, 1)), upper=np.tile(tau_max, (N, 1)),
        lower_slope=slope, upper_slope=-slope, names=list(robot.motor_names),
        groups=[MOTOR] * na,
    )


def WithGroupLimit(rows: ForceRows, group: str, value: Optional[float]) -> ForceRows:
    """A copy with every row of one group limited symmetrically to +-value.

    A row's speed slope keeps its shape (a torque-speed line scales with its
    stall torque).  value None: unchanged.
    """
    if value is None:
        return rows
    cols = np.array([g == group for g in rows.groups])
    if not cols.any():
        raise ConfigError(f"no limit of the group {group!r} to replace")
    lower, upper = rows.lower.copy(), rows.upper.copy()
    lower_slope, upper_slope = rows.lower_slope.copy(), rows.upper_slope.copy()
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(upper[:, cols] != 0, value / upper[:, cols], 0.0)
    lower_slope[:, cols] *= scale
    upper_slope[:, cols] *= scale
    lower[:, cols], upper[:, cols] = -value, value
    return dataclasses.replace(
        rows, lower=lower, upper=upper, lower_slope=lower_slope,
        upper_slope=upper_slope,
    )


def NearRows(m: np.ndarray, b: np.ndarray, lower, upper, directions: int,
             margin: float, dtype=float) -> np.ndarray:
    """(N, K) True where row k at point n comes within margin of binding
    first along some direction of the (S'', S'^2) half-plane.

    Row k at point n reads lower <= m u + b x <= upper (lower < 0 < upper,
    no speed slopes).  Along each of `directions` directions (u, x) =
    (cos t, sin t), t in [0, pi], the row met first is the one whose value
    over the limit on its side is largest; every row within margin of that
    largest value (where it is positive) counts.  m, b: (N, K); lower,
    upper broadcast to them; dtype: the precision of the test.
    """
    m, b = np.asarray(m, dtype=dtype), np.asarray(b, dtype=dtype)
    inv_hi = (1.0 / np.asarray(upper)).astype(dtype)
    inv_lo = (1.0 / np.asarray(lower)).astype(dtype)
    near = np.zeros(np.broadcast_shapes(m.shape, inv_hi.shape), dtype=bool)
    for t in np.linspace(0.0, np.pi, directions):  # one (N, K) array at a time
        v = dtype(np.cos(t)) * m + dtype(np.sin(t)) * b
        gauge = np.maximum(v * inv_hi, v * inv_lo)
        top = gauge.max(axis=1, keepdims=True)
        near |= (gauge >= (1.0 - margin) * top) & (top > 0)
    return near


def DemandOverCapability(values: np.ndarray, lower: np.ndarray, upper: np.ndarray
                         ) -> np.ndarray:
    """The one rule for "within the limit": |value| over the capability on its
    side (upper where the value is >= 0, -lower where it is < 0); <= 1 is
    within.  A zero value uses nothing; a non-zero value on a side whose
    capability is zero or negative (a one-way jet pulled, a torque-speed line
    past its no-load speed) uses +inf.  Arrays broadcast; returns their shape.
    """
    values = np.asarray(values, dtype=float)
    positive = values >= 0
    capability = np.where(positive, upper, -np.asarray(lower))
    demand = np.abs(values)
    with np.errstate(divide="ignore", invalid="ignore"):
        use = np.where(
            demand == 0, 0.0, np.where(capability > 0, demand / capability, np.inf)
        )
    return np.where(np.isnan(use), np.inf, use)


def JointSpeedBounds(robot, dq: np.ndarray) -> SpeedBounds:
    """S' <= v_j / |q'_j(S)| for every arm joint j with a finite speed limit
    v_j (the SDFormat joint's <velocity>, `SpaceRobot.joint_speed_max_rad_s`)
    [rad/s]; dq: q'(S) (N, na).  None of them: no bounds (J = 0)."""
    limits = getattr(robot, "joint_speed_max_rad_s", None)
    N = len(dq)
    if limits is None or not np.any(np.isfinite(limits)):
        return SpeedBounds.Empty(N)
    cols = np.flatnonzero(np.isfinite(limits))
    with np.errstate(divide="ignore"):
        v = limits[cols][None, :] / np.abs(np.asarray(dq)[:, cols])
    return SpeedBounds(v, [f"{robot.motor_names[j]} speed" for j in cols])
