"""The rows every planner sees: m*(S) S'' + b*(S) S'^2 = T* (the paper's eqs. 5-7)
and its limits, on a grid; how a copy changes them (limits, jets, margin).

The actuation (`spacebot.dynamics.actuation`) gives the required generalized
forces F = F_m S'' + F_b S'^2 (for the held base, `spacebot.dynamics.held`):
the wrench on the base about its centre of mass, in B, and the joint torques.

Every actuator limits F through named rows (`spacebot.core.limits`); substituted,
they are the canonical arrays (toppra style) every planner sees (`Rows`): at
grid point k,

    lower[k] + lower_slope[k] S' <= m[k] S'' + b[k] S'^2 <= upper[k] + upper_slope[k] S'

and S' <= v_max[k].  For the paper's jets and motors the rows are
T* = [jet forces (nj), motor torques (na)], the slopes non-zero only for motors
with a torque-speed line, tau_max (1 - |q'_j S'| / free_speed).
"""

from __future__ import annotations

import dataclasses
from typing import Optional

import numpy as np

from spacebot.core.checks import CheckGridPoints, CheckPositiveLimit
from spacebot.core.errors import ConfigError
from spacebot.core.limits import (
    JET,
    MOTOR,
    DemandOverCapability,
    ForceRows,
    InterpolateColumns,
    JetRows,
    SpeedBounds,
    StackRows,
    WithGroupLimit,
)
from spacebot.dynamics.margins import CheckMargin
from spacebot.kinematics.common import PathKinematics
from spacebot.system.jets import PRUNE_ABOVE, JetSet, NearFacets
from spacebot.system.signature import ModelSignature


@dataclasses.dataclass
class Rows:
    """The limits every planner sees: K named rows on (S'', S'^2) at N grid
    points and first-order bounds on S' (see `spacebot.core.limits`).

    At grid point k, row i reads

        lower[k, i] + lower_slope[k, i] S' <= m[k, i] S'' + b[k, i] S'^2
                                           <= upper[k, i] + upper_slope[k, i] S'

    and S' <= v_max[k].  s: grid (N,) [m or rad].  m, b: (N, K).  lower,
    upper, lower_slope, upper_slope: (N, K).  limit_names: (K,).
    speed_bounds: the first-order bounds (N, J), J >= 0.  Nothing here says
    which actuator a row belongs to.
    """

    s: np.ndarray
    m: np.ndarray
    b: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    lower_slope: np.ndarray
    upper_slope: np.ndarray
    limit_names: list[str]
    speed_bounds: SpeedBounds

    @property
    def v_max(self) -> np.ndarray:
        """The lowest first-order bound on S' at each grid point (N,) (inf:
        none)."""
        return self.speed_bounds.Lowest()

    @property
    def speed_bound_names(self) -> list[str]:
        return list(self.speed_bounds.names)

    @property
    def num_points(self) -> int:
        return len(self.s)

    @property
    def num_rows(self) -> int:
        return self.m.shape[1]

    @property
    def velocity_dependent(self) -> bool:
        """True when some limit depends on S' (eq. 8)."""
        return bool(np.any(self.lower_slope) or np.any(self.upper_slope))

    @property
    def has_speed_bounds(self) -> bool:
        return bool(np.any(np.isfinite(self.v_max)))

    @property
    def length(self) -> float:
        return float(self.s[-1] - self.s[0])

    def Tstar(self, sdot, sddot, k=None) -> np.ndarray:
        """The rows' values m S'' + b S'^2 (M, K) at S' (M,), S'' (M,) and
        grid points k (M,) (None: every grid point, M = N)."""
        sdot = np.asarray(sdot, dtype=float)
        sddot = np.asarray(sddot, dtype=float)
        m, b = (self.m, self.b) if k is None else (self.m[k], self.b[k])
        return m * sddot[..., None] + b * (sdot**2)[..., None]

    def Limits(self, sdot, k=None) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper limits (M, K) at path speeds S' (M,) and grid
        points k (None: every grid point)."""
        sdot = np.asarray(sdot, dtype=float)[..., None]
        if k is None:
            return (self.lower + self.lower_slope * sdot,
                    self.upper + self.upper_slope * sdot)
        return (self.lower[k] + self.lower_slope[k] * sdot,
                self.upper[k] + self.upper_slope[k] * sdot)

    def LimitUse(self, sdot, sddot, k=None) -> np.ndarray:
        """Demand over capability (M, K) of every row at grid points k with
        (S', S'') (`spacebot.core.limits.DemandOverCapability`)."""
        lo, hi = self.Limits(sdot, k)
        return DemandOverCapability(self.Tstar(sdot, sddot, k), lo, hi)

    def LimitsText(self) -> str:
        """The rows' limits as a short text ("name lo..hi", the extremes over
        the path; "+speed" for a speed-dependent row), and the first-order
        bounds: what a plan records to say which limits it was made for."""
        parts = []
        for i, name in enumerate(self.limit_names):
            speed = "+speed" if (np.any(self.lower_slope[:, i])
                                 or np.any(self.upper_slope[:, i])) else ""
            parts.append(f"{name} {self.lower[:, i].max():.12g}.."
                         f"{self.upper[:, i].min():.12g}{speed}")
        for j, name in enumerate(self.speed_bound_names):
            parts.append(f"{name} <= {self.speed_bounds.v_max[:, j].min():.12g}")
        return ", ".join(parts)

    def SpeedUse(self, sdot) -> np.ndarray:
        """S' / v_max of every first-order bound (N, J) at the grid speeds (0
        where S' = 0, inf where a bound is 0 and S' is not)."""
        sdot = np.asarray(sdot, dtype=float)[:, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(sdot == 0, 0.0, sdot / self.speed_bounds.v_max)


@dataclasses.dataclass
class PathDynamics(Rows):
    """The dynamics and limits of a path on N grid points.

    The rows (`Rows`) come from the required generalized forces
    F = forces_m S'' + forces_b S'^2, forces_m, forces_b: (N, nF), nF = 6 + na
    ([M; F] on the base about its centre of mass, in B, then the joint
    torques) [N, N m per (m/s^2) and per (m/s)^2], through the actuators'
    rows (`spacebot.core.limits.ForceRows`): m = forces_m G^T, b = forces_b G^T.
    kinematics: q, q', q'' at the grid.  row_groups: (K,) the actuator group
    of each row.  num_jet_rows: the leading rows, the jets' (the facets of
    the base wrenches they can make, `spacebot.system.jets`).  jets: the jets as
    planned (limits, failures), which allocate the base wrench.
    """

    kinematics: PathKinematics = None
    forces_m: np.ndarray = None
    forces_b: np.ndarray = None
    force_rows: ForceRows = None
    num_jet_rows: int = 0
    jets: JetSet = None
    # The facets of jets (indices into `JetSet.Facets`) the jet rows are:
    # None, all of them; else those near binding on this path (`NearFacets`).
    jet_facets: Optional[np.ndarray] = None
    # True while the rows are the model's actuators' (with the task's symmetric
    # limits, at (1 - margin)); False once they were tightened, dropped or
    # replaced otherwise.
    model_rows: bool = True
    system_file: str = ""
    model_signature: ModelSignature = ModelSignature()
    # The actuation these forces are for (`spacebot.dynamics.actuation`): the
    # one home of the mode.
    actuation: object = None
    # The control margin R the rows were planned with: every force row's
    # limits (and jets) at (1 - R) of the actuators' (`WithMargin`).
    margin: float = 0.0

    @property
    def row_groups(self) -> list[str]:
        return list(self.force_rows.groups)

    def WithRowsOf(self, other: "PathDynamics") -> "PathDynamics":
        """These forces (at this grid) limited by other's rows: other's G, its
        limits interpolated linearly in S onto this grid."""
        fr = other.force_rows

        def along(a):
            return InterpolateColumns(self.s, other.s, a)

        rows = ForceRows(G=fr.G, lower=along(fr.lower), upper=along(fr.upper),
                         lower_slope=along(fr.lower_slope),
                         upper_slope=along(fr.upper_slope), names=list(fr.names),
                         groups=list(fr.groups))
        return dataclasses.replace(
            WithForceRows(self, rows), m=self.forces_m @ fr.G.T,
            b=self.forces_b @ fr.G.T, limit_names=list(fr.names),
            num_jet_rows=other.num_jet_rows, jets=other.jets,
            jet_facets=other.jet_facets, model_rows=False, margin=other.margin,
        )

    def WithLimits(
        self,
        jet_force_N: Optional[float] = None,
        motor_torque_Nm: Optional[float] = None,
    ) -> "PathDynamics":
        """A copy with every jet's and/or every motor's limit replaced: each
        working jet at jet_force_N [N] (one-way [0, F], two-way [-F, F]), each
        motor at +-motor_torque_Nm [N m].

        A motor torque-speed line keeps its shape: its slope scales with the
        new stall torque.
        """
        CheckPositiveLimit("limits", "jet_force_N", jet_force_N)
        CheckPositiveLimit("limits", "motor_torque_Nm", motor_torque_Nm)
        # The limits are the actuators'; with a control margin the rows keep
        # (1 - margin) of them.
        keep = self.kept_fraction
        jet_force_N = None if jet_force_N is None else jet_force_N * keep
        motor_torque_Nm = None if motor_torque_Nm is None else motor_torque_Nm * keep
        out = self
        if jet_force_N is not None:
            # The facets' normals do not change with the limits: same rows.
            out = out.WithJets(self.jets.WithForceLimit(jet_force_N), self.jet_facets)
        rows = WithGroupLimit(out.force_rows, MOTOR, motor_torque_Nm)
        return WithForceRows(out, rows)

    def WithJets(self, jets: JetSet, facets: Optional[np.ndarray] = None
                 ) -> "PathDynamics":
        """A copy whose jet rows are those of jets (other limits, failed jets):
        the facets of the base wrenches they can make (facets: which, indices
        into `JetSet.Facets`; None: as `CalcPathDynamics` chooses)."""
        others = self.force_rows.Subset([g != JET for g in self.force_rows.groups])
        if facets is None:
            facets = ChooseJetFacets(jets, self.forces_m[:, :6], self.forces_b[:, :6])
        new = JetRows(jets, self.num_points, self.forces_m.shape[1] - 6, facets)
        rows = StackRows([new, others])
        return dataclasses.replace(
            WithForceRows(self, rows), m=self.forces_m @ rows.G.T,
            b=self.forces_b @ rows.G.T, limit_names=list(rows.names),
            num_jet_rows=new.num_rows, jets=jets, jet_facets=facets,
        )


    def WithoutGroup(self, group: str) -> "PathDynamics":
        """A copy without the rows of one actuator group (that actuator
        unlimited)."""
        return self.WithRowSubset(np.array([g != group for g in self.force_rows.groups]))

    def WithRowSubset(self, keep: np.ndarray) -> "PathDynamics":
        """A copy with only the rows where keep (K,) is True."""
        keep = np.asarray(keep, dtype=bool)
        rows = self.force_rows.Subset(keep)
        jet_rows = rows.groups.count(JET)
        return dataclasses.replace(
            WithForceRows(self, rows), m=self.m[:, keep], b=self.b[:, keep],
            limit_names=list(rows.names), num_jet_rows=jet_rows, model_rows=False,
            # Without jet rows there are no facets left to check.
            jet_facets=self.jet_facets if jet_rows else None,
        )

    def WithRowScale(self, factor: np.ndarray) -> "PathDynamics":
        """A copy with every row's limits (and their slopes) at every grid
        point multiplied by factor (N, K) (<= 1 tightens)."""
        factor = np.asarray(factor, dtype=float)
        rows = dataclasses.replace(
            self.force_rows, lower=self.lower * factor, upper=self.upper * factor,
            lower_slope=self.lower_slope * factor,
            upper_slope=self.upper_slope * factor,
        )
        return dataclasses.replace(WithForceRows(self, rows), model_rows=False)

    def WithMargin(self, margin: float) -> "PathDynamics":
        """A copy planned with (1 - margin) of every actuator's limits: every
        force row's limits and slopes (jets, motors, and any actuator that
        adds rows), and the jets' own limits (so the plan's allocation stays
        within them), scaled; a redundant layout's wrench set shrinks by
        (1 - margin).  The rest is left for feedback.  margin in [0, 1)
        (`spacebot.dynamics.margins.CheckMargin`); it replaces the copy's own margin,
        it does not compound.  First-order bounds (speeds) are unchanged."""
        margin = CheckMargin(margin)
        if margin == self.margin:
            return self
        factor = (1.0 - margin) / self.kept_fraction
        out = self.WithRowScale(np.full(self.lower.shape, factor))
        jets = dataclasses.replace(self.jets, lower=self.jets.lower * factor,
                                   upper=self.jets.upper * factor)
        # Still the model's rows, at (1 - margin): a copy elsewhere on the
        # path gets them with the same margin (`PathProblem.DynamicsAt`).
        return dataclasses.replace(out, jets=jets, margin=margin,
                                   model_rows=self.model_rows)

    @property
    def actuator_scale(self) -> float:
        """The actuators' limits over the rows' (1 / (1 - margin))."""
        return 1.0 / self.kept_fraction

    @property
    def kept_fraction(self) -> float:
        """The fraction of every actuator limit the rows plan with, 1 - margin
        (the one place the margin becomes a factor)."""
        return 1.0 - self.margin

    def WithSpeedBounds(self, bounds: SpeedBounds) -> "PathDynamics":
        """A copy with these first-order bounds (N, J) added to its own."""
        if bounds.v_max.shape[0] != self.num_points:
            raise ConfigError(
                f"speed bounds on {bounds.v_max.shape[0]} grid points for a path of "
                f"{self.num_points}"
            )
        own = self.speed_bounds
        return dataclasses.replace(self, speed_bounds=SpeedBounds(
            np.hstack([own.v_max, bounds.v_max]), own.names + list(bounds.names)))


@dataclasses.dataclass
class ModePathDynamics(PathDynamics):
    """The dynamics of a free or wheels mode (`spacebot.dynamics.modes`), with the
    base's velocity per unit S' (N, 6) [w; v_Bo] in B and the wheels'
    stored momentum per unit S' (N, nw) [N m s per m/s]."""

    base_velocity: np.ndarray = None
    wheel_momentum_per_speed: np.ndarray = None
    # The names of the speed bounds that are wheels' momentum capacities.
    wheel_bound_names: tuple = ()

    def WithMargin(self, margin: float) -> "PathDynamics":
        """`PathDynamics.WithMargin`, and (1 - margin) of every wheel's momentum
        capacity: the stored momentum is proportional to S', so its bound
        S' <= h_max / |h'(S)| scales by the same factor.  The joints' speed
        limits stay."""
        out = super().WithMargin(margin)
        if out is self or not self.wheel_bound_names:
            return out
        factor = out.kept_fraction / self.kept_fraction
        cols = [j for j, n in enumerate(self.speed_bounds.names)
                if n in self.wheel_bound_names]
        v = self.speed_bounds.v_max.copy()
        v[:, cols] *= factor
        return dataclasses.replace(out, speed_bounds=SpeedBounds(
            v, list(self.speed_bounds.names)))

    def WithJets(self, jets: JetSet, facets=None) -> "PathDynamics":
        raise ConfigError(f"mode {self.actuation} plans with the jets off: no jet limits "
                          "to set or fail (use mode held)")


_NOT_PER_GRID = frozenset({"G", "jet_facets"})


def TailOf(obj, start: int, num_points: int, stop: Optional[int] = None):
    """A copy of obj (`PathDynamics`, its kinematics, force rows or speed
    bounds) on grid points start..stop (None: to the end): every per-grid
    array (first axis num_points) of it and of its kinematics, force rows and
    speed bounds sliced [start:stop]; what does not depend on the grid point
    (G, the jets and their facets, the plant) kept."""
    changes = {}
    for field in dataclasses.fields(obj):
        value = getattr(obj, field.name)
        if field.name in _NOT_PER_GRID:
            continue
        if isinstance(value, np.ndarray) and value.ndim and value.shape[0] == num_points:
            changes[field.name] = value[start:stop]
        elif isinstance(value, (PathKinematics, ForceRows, SpeedBounds)):
            changes[field.name] = TailOf(value, start, num_points, stop)
    return dataclasses.replace(obj, **changes)


def WithForceRows(dyn: PathDynamics, rows: ForceRows) -> PathDynamics:
    """dyn with its limits taken from rows (same G: m and b stay)."""
    return dataclasses.replace(
        dyn, force_rows=rows, lower=rows.lower, upper=rows.upper,
        lower_slope=rows.lower_slope, upper_slope=rows.upper_slope,
    )


def IntervalConstraints(dyn: Rows) -> Rows:
    """The limits of every interval as 2K rows in (S'_k, S''_k), k = 0..N-1.

    Row block 1 is the limit at the interval's left end, m_k a + b_k x_k.
    Row block 2 is the limit at its right end, m_{k+1} a + b_{k+1} x_{k+1}, with
    x_{k+1} = x_k + 2 ds_k a:  (m_{k+1} + 2 ds_k b_{k+1}) a + b_{k+1} x_k.  Its
    torque-speed slope belongs to S'_{k+1}: the switching-point integrator
    evaluates it there (the Limit Curve of these rows takes S'_k).  The last
    grid point, which starts no interval, repeats its own limits.
    """
    ds = np.diff(dyn.s)
    nxt = lambda a: np.concatenate([a[1:], a[-1:]])  # noqa: E731
    two_ds = np.concatenate([2.0 * ds, [0.0]])[:, None]
    return Rows(
        s=dyn.s,
        m=np.hstack([dyn.m, nxt(dyn.m) + two_ds * nxt(dyn.b)]),
        b=np.hstack([dyn.b, nxt(dyn.b)]),
        lower=np.hstack([dyn.lower, nxt(dyn.lower)]),
        upper=np.hstack([dyn.upper, nxt(dyn.upper)]),
        lower_slope=np.hstack([dyn.lower_slope, nxt(dyn.lower_slope)]),
        upper_slope=np.hstack([dyn.upper_slope, nxt(dyn.upper_slope)]),
        limit_names=list(dyn.limit_names) * 2,
        speed_bounds=dyn.speed_bounds,
    )


def ChooseJetFacets(jets: JetSet, wrench_m: np.ndarray, wrench_b: np.ndarray):
    """The facet rows a path keeps: all (None) for layouts of at most
    `PRUNE_ABOVE` facets, else those near binding on it (`NearFacets`)."""
    if jets.Facets().num_rows <= PRUNE_ABOVE:
        return None
    return NearFacets(jets, wrench_m, wrench_b)


def UniformGrid(length: float, num_points: int) -> np.ndarray:
    """N uniform grid points on [0, length]."""
    return np.linspace(0.0, length, CheckGridPoints(num_points))


