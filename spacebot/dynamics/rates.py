"""Third-order limits: rows whose rate of change in time is bounded.

A time-optimal plan is bang-bang: S'' jumps at every switching point, so the
jet forces and motor torques step.  A third-order limit bounds how fast a
quantity linear in (S'', S'^2) may change:

    path jerk:     S'''                          |.| <= max_path_jerk
    joint jerk:    d/dt (q' S'' + q'' S'^2)      |.| <= max_joint_jerk_rad_s3
    torque rate:   d/dt (F_m S'' + F_b S'^2)_j   |.| <= max_torque_rate_Nm_s

each a "rate row" with coefficients m (N, R), b (N, R) at the grid points
like the planners' rows (`spacebot.dynamics.rows.Rows`), and one limit per
row.  Nothing here says which actuator a row belongs to either.

Discretisation (the planners' own: x_k = S'^2 at the grid points, S'' = a_k
constant on interval k).  A row's value on interval k is taken as the mean
of its two ends,

    v_k = ((m_k + m_{k+1}) a_k + b_k x_k + b_{k+1} x_{k+1}) / 2,

held over the interval's time T_k = 2 ds_k / (sqrt x_k + sqrt x_{k+1}).  Its
rate at junction j (between intervals j-1 and j) is the change of that value
over the time between the intervals' middles,

    r_j = (v_j - v_{j-1}) / tau_j,   tau_j = (T_{j-1} + T_j) / 2,

and at the path's ends the motion starts and ends steady (S'' = 0): v_{-1}
and v_{N-1} are the row's value at rest speed there (b x), over half the end
interval.  As the grid is refined, r_j tends to the row's time derivative on
any smooth motion away from the ends; a bang-bang plan's rates grow as 1/ds
where it switches.  At the ends the first interval's constant S'' stands for
a motion that starts like t^3: there the end junction reads 2.25 times the
start's jerk (S'' = J t gives a_0 = 0.75 J t_1 over tau_0 = t_1 / 3 for the
interval's time t_1), whatever the grid -- conservative, so a plan that meets
a bound on the grid meets it in time too, starting gentler than it must.
tau_j is convex in x (1 / (sqrt x_k + sqrt x_{k+1}) is), which is what the
sequential convex planner uses (`spacebot.planning.smooth`).
"""

from __future__ import annotations

import dataclasses
from typing import Optional

import numpy as np

from spacebot.core.errors import ConfigError

PATH_JERK = "path jerk"
JOINT_JERK = "joint jerk"
TORQUE_RATE = "torque rate"


@dataclasses.dataclass(frozen=True)
class RateLimits:
    """A task's third-order limits (None: none): max_path_jerk [m/s^3, or
    rad/s^3 on a joint-space path], max_joint_jerk_rad_s3 (every arm joint),
    max_torque_rate_Nm_s (every motor)."""

    max_path_jerk: Optional[float] = None
    max_joint_jerk_rad_s3: Optional[float] = None
    max_torque_rate_Nm_s: Optional[float] = None

    @classmethod
    def FromConfig(cls, limits) -> "RateLimits":
        """The third-order limits of a task's `LimitsConfig`."""
        return cls(limits.max_path_jerk, limits.max_joint_jerk_rad_s3,
                   limits.max_torque_rate_Nm_s)

    def __bool__(self) -> bool:
        return any(v is not None for v in dataclasses.astuple(self))

    def Check(self, where: str = "limits") -> "RateLimits":
        """self; ConfigError naming the key for a limit that is not a
        positive finite number."""
        for key, value in dataclasses.asdict(self).items():
            if value is None:
                continue
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                raise ConfigError(f"{where}.{key} must be a positive number, got "
                                  f"{value!r}")
        return self

    def Describe(self) -> str:
        """One line: the limits given."""
        units = {"max_path_jerk": "", "max_joint_jerk_rad_s3": " rad/s^3",
                 "max_torque_rate_Nm_s": " N m/s"}
        return ", ".join(f"{k} {v:g}{units[k]}" for k, v in dataclasses.asdict(self).items()
                         if v is not None)


@dataclasses.dataclass
class RateRows:
    """R rate rows at N grid points: value m S'' + b S'^2, |d value/dt| <=
    limit.  m, b: (N, R); limit (R,); names, groups (R,)."""

    s: np.ndarray
    m: np.ndarray
    b: np.ndarray
    limit: np.ndarray
    names: list
    groups: list

    @property
    def num_rows(self) -> int:
        return self.m.shape[1]

    def IntervalValueCoefficients(self) -> tuple[np.ndarray, np.ndarray]:
        """(alpha, beta) (N-1, R): v_k = alpha_k x_k + beta_k x_{k+1}, each
        interval's mean value in its end speeds x = S'^2."""
        P = 0.5 * (self.m[:-1] + self.m[1:])
        two_ds = 2.0 * np.diff(self.s)[:, None]
        return 0.5 * self.b[:-1] - P / two_ds, 0.5 * self.b[1:] + P / two_ds

    def ChangeBands(self) -> np.ndarray:
        """The rows' changes v_j - v_{j-1} at every junction j = 0..N-1 as
        three bands (N, R, 3): their coefficients of x_{j-1}, x_j, x_{j+1}
        (module text: steady at both ends; 0 past them)."""
        alpha, beta = self.IntervalValueCoefficients()
        N, R = self.m.shape
        bands = np.zeros((N, R, 3))
        bands[1:, :, 0] = -alpha          # - v_{j-1}: alpha_{j-1} x_{j-1}
        bands[1:, :, 1] -= beta           #            beta_{j-1} x_j
        bands[:-1, :, 1] += alpha         # + v_j:     alpha_j x_j
        bands[:-1, :, 2] = beta           #            beta_j x_{j+1}
        bands[0, :, 1] -= self.b[0]       # v_{-1}: at rest speed at S = 0
        bands[-1, :, 1] += self.b[-1]     # v_{N-1}: at rest speed at the end
        return bands

    def Changes(self, x: np.ndarray) -> np.ndarray:
        """The rows' changes v_j - v_{j-1} (N, R) at every junction of the
        profile x (N,)."""
        bands = self.ChangeBands()
        x_prev = np.concatenate([[0.0], x[:-1]])
        x_next = np.concatenate([x[1:], [0.0]])
        return (bands[:, :, 0] * x_prev[:, None] + bands[:, :, 1] * x[:, None]
                + bands[:, :, 2] * x_next[:, None])

    def Rates(self, x: np.ndarray) -> np.ndarray:
        """The rows' rates (N, R) at the junctions of the profile x (N,)
        [unit per s] (0 where the profile stops on both sides: no time
        passes to change in)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return self.Changes(x) / JunctionTimes(self.s, x)[:, None]

    def Use(self, x: np.ndarray) -> np.ndarray:
        """|rate| / limit (N, R) at every junction of the profile x."""
        with np.errstate(invalid="ignore"):
            use = np.abs(self.Rates(x)) / self.limit[None, :]
        return np.where(np.isnan(use), 0.0, use)


def IntervalTimes(s: np.ndarray, x: np.ndarray) -> np.ndarray:
    """T_k = 2 ds_k / (sqrt x_k + sqrt x_{k+1}) (N-1,) [s] (inf: stopped)."""
    r = np.sqrt(np.maximum(x, 0.0))
    with np.errstate(divide="ignore"):
        return 2.0 * np.diff(s) / (r[:-1] + r[1:])


def JunctionTimes(s: np.ndarray, x: np.ndarray) -> np.ndarray:
    """tau_j (N,) [s]: the time between the middles of intervals j-1 and j
    (half the end intervals at the path's ends)."""
    T = IntervalTimes(s, x)
    return 0.5 * (np.concatenate([[0.0], T]) + np.concatenate([T, [0.0]]))


def JunctionTimeGradient(s: np.ndarray, x: np.ndarray):
    """d tau_j / d x_i as three bands (N, 3): the derivatives of tau_j with
    respect to x_{j-1}, x_j, x_{j+1} (0 past the ends; a speed at zero is
    floored at 1e-12 of the largest, as `convex_lp.TimeGradient`)."""
    r = np.sqrt(np.maximum(x, 0.0))
    r = np.maximum(r, 1e-12 * max(float(r.max()), 1e-300))
    # dT_k/dx_k = dT_k/dx_{k+1} scaled: -2 ds / (r_k + r_{k+1})^2 / (2 r_.)
    w = -2.0 * np.diff(s) / (r[:-1] + r[1:]) ** 2
    dT_left, dT_right = w / (2.0 * r[:-1]), w / (2.0 * r[1:])
    N = len(x)
    bands = np.zeros((N, 3))
    # tau_j = (T_{j-1} + T_j) / 2: T_{j-1} in x_{j-1}, x_j; T_j in x_j, x_{j+1}.
    bands[1:, 0] += 0.5 * dT_left
    bands[1:, 1] += 0.5 * dT_right
    bands[:-1, 1] += 0.5 * dT_left
    bands[:-1, 2] += 0.5 * dT_right
    return bands


def MakeRateRows(dynamics, limits: RateLimits, motor_names=None) -> Optional[RateRows]:
    """The rate rows of limits on a path's dynamics (`PathDynamics`: its
    kinematics and required forces): one path-jerk row, one joint-jerk row a
    joint, one torque-rate row a motor (the last na columns of the forces).
    None when limits has none."""
    if not limits:
        return None
    limits.Check()
    s = dynamics.s
    N = len(s)
    ms, bs, lims, names, groups = [], [], [], [], []
    if limits.max_path_jerk is not None:
        ms.append(np.ones((N, 1)))
        bs.append(np.zeros((N, 1)))
        lims.append([limits.max_path_jerk])
        names.append("path jerk")
        groups.append(PATH_JERK)
    kin = dynamics.kinematics
    na = kin.q.shape[1]
    joint_names = list(motor_names) if motor_names is not None else [
        f"joint{i + 1}" for i in range(na)]
    if limits.max_joint_jerk_rad_s3 is not None:
        ms.append(kin.dq)
        bs.append(kin.ddq)
        lims.append([limits.max_joint_jerk_rad_s3] * na)
        names += [f"{n} jerk" for n in joint_names]
        groups += [JOINT_JERK] * na
    if limits.max_torque_rate_Nm_s is not None:
        ms.append(dynamics.forces_m[:, -na:])
        bs.append(dynamics.forces_b[:, -na:])
        lims.append([limits.max_torque_rate_Nm_s] * na)
        names += [f"{n} torque rate" for n in joint_names]
        groups += [TORQUE_RATE] * na
    return RateRows(s=s, m=np.hstack(ms), b=np.hstack(bs),
                    limit=np.concatenate([np.asarray(v, dtype=float) for v in lims]),
                    names=names, groups=groups)


ALL_RATES = RateLimits(1.0, 1.0, 1.0)
"""Every rate row with a unit limit: their use is their rate."""


def RateSummary(dynamics, x: np.ndarray, limits: RateLimits, motor_names) -> dict:
    """A motion's third-order numbers on a grid (x = S'^2 at dynamics' grid
    points), as plain Python: its peak path jerk, each joint's peak jerk
    [rad/s^3] and each motor's peak torque rate [N m/s] (module text: at the
    grid's resolution), and with limits each rate row's peak use
    (|rate| / limit; None without limits)."""
    rows = MakeRateRows(dynamics, ALL_RATES, motor_names)
    peak = np.abs(rows.Rates(x)).max(axis=0)
    groups = np.array(rows.groups)
    out = {
        "peak_path_jerk": float(peak[groups == PATH_JERK][0]),
        "peak_joint_jerk_rad_s3": peak[groups == JOINT_JERK].tolist(),
        "peak_torque_rate_Nm_s": peak[groups == TORQUE_RATE].tolist(),
        "peak_rate_use": None,
    }
    if limits:
        # The unit-limit rows' peaks over each limited group's limit.
        limit = {PATH_JERK: limits.max_path_jerk, JOINT_JERK: limits.max_joint_jerk_rad_s3,
                 TORQUE_RATE: limits.max_torque_rate_Nm_s}
        out["peak_rate_use"] = {name: float(p / limit[g]) for name, p, g in
                                zip(rows.names, peak, rows.groups) if limit[g] is not None}
    return out
