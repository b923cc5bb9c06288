"""The `Plan`: a timing law S(t) along a path, with its actuator demands.

On the grid s_0 < ... < s_{N-1} the plan holds S' at every grid point and a
constant S'' on every interval, so on interval k (t_k <= t <= t_{k+1})

    S(t) = s_k + S'_k tau + S''_k tau^2 / 2,   tau = t - t_k,

with S'_{k+1}^2 = S'_k^2 + 2 S''_k (s_{k+1} - s_k) and
t_{k+1} - t_k = 2 (s_{k+1} - s_k) / (S'_k + S'_{k+1}).  The limits hold at both
ends of every interval: at grid point k with (S'_k, S''_k) and at grid point
k+1 with (S'_{k+1}, S''_k).  So T* is within its limits on both sides of every
grid point, and inside an interval (where x = S'^2 is linear in S) it departs
from them only by the curvature of m*(S), b*(S): O(ds^2), not O(ds).
"""

from __future__ import annotations

import dataclasses
import io
import logging
import os
import zipfile
from typing import Optional

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from spacebot.errors import ConfigError, InfeasibleError
from spacebot.io import atomic_write_bytes, atomic_write_csv
from spacebot.planning.problem import PathProblem

_logger = logging.getLogger(__name__)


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


@dataclasses.dataclass
class Plan:
    """A planned motion along a path.

    s: grid (N,) [m]; sdot: S' at the grid (N,) [m/s]; sddot: S'' on each
    interval (N-1,) [m/s^2]; t: grid times (N,) [s]; method: the planner;
    status: a sentence for a person; problem: the PathProblem (None after
    `Plan.Load` without one).
    """

    s: np.ndarray
    sdot: np.ndarray
    sddot: np.ndarray
    t: np.ndarray
    method: str
    status: str
    problem: Optional[PathProblem] = None
    limit_names: list[str] = dataclasses.field(default_factory=list)
    info: dict = dataclasses.field(default_factory=dict)

    @classmethod
    def FromSpeeds(cls, problem: PathProblem, sdot, method: str, status: str,
                   info: Optional[dict] = None) -> "Plan":
        """A plan from S' (N,) at the grid; S'' and t follow."""
        s = problem.s
        sdot = np.maximum(np.asarray(sdot, dtype=float), 0.0)
        sddot = np.diff(sdot**2) / (2.0 * np.diff(s))
        return cls(
            s=s, sdot=sdot, sddot=sddot, t=times_from_speeds(s, sdot),
            method=method, status=status, problem=problem,
            limit_names=list(problem.dynamics.limit_names), info=dict(info or {}),
        )

    @property
    def duration(self) -> float:
        """Total time [s]."""
        return float(self.t[-1])

    @property
    def num_points(self) -> int:
        return len(self.s)

    @property
    def sddot_at_grid(self) -> np.ndarray:
        """S'' at each grid point (N,): the interval's to its right (last: left)."""
        return np.concatenate([self.sddot, self.sddot[-1:]])

    @property
    def sddot_before_grid(self) -> np.ndarray:
        """S'' just before each grid point (N,): the interval to its left
        (first: right)."""
        return np.concatenate([self.sddot[:1], self.sddot])

    def TstarAtGrid(self) -> np.ndarray:
        """T* (N, K) at the grid points with (S'_k, S''_k)."""
        return self._dyn().Tstar(self.sdot, self.sddot_at_grid)

    def TstarBeforeGrid(self) -> np.ndarray:
        """T* (N, K) at the grid points with (S'_k, S''_{k-1})."""
        return self._dyn().Tstar(self.sdot, self.sddot_before_grid)

    def PeakTstar(self) -> np.ndarray:
        """Largest |T*| (K,) over the grid points, on both sides of each."""
        after = np.abs(self.TstarAtGrid()).max(axis=0)
        return np.maximum(after, np.abs(self.TstarBeforeGrid()).max(axis=0))

    def LimitsAtGrid(self):
        """(lower, upper) limits (N, K) at the grid speeds."""
        return self._dyn().Limits(self.sdot)

    def LimitUse(self) -> np.ndarray:
        """Demand over capability (N, K): T*/hi where T* > 0, T*/lo where < 0,
        the larger of the two sides of each grid point."""
        lo, hi = self.LimitsAtGrid()
        uses = []
        for T in (self.TstarAtGrid(), self.TstarBeforeGrid()):
            with np.errstate(divide="ignore", invalid="ignore"):
                use = np.where(T >= 0, T / hi, T / lo)
            uses.append(np.where(np.isfinite(use), use, np.inf))
        return np.maximum(*uses)

    def BindingLimits(self, tolerance: float = 1e-4) -> list[str]:
        """Names of the limits reached (within tolerance) somewhere on the plan."""
        use = self.LimitUse()
        return [n for n, u in zip(self.limit_names, use.max(axis=0)) if u >= 1 - tolerance]

    def _dyn(self):
        if self.problem is None:
            raise ConfigError("this plan has no problem attached (load it with one)")
        return self.problem.dynamics

    # --- evaluation at any time -------------------------------------------

    def IntervalAt(self, t) -> np.ndarray:
        """Index k (M,) of the interval holding each time t (M,)."""
        t = np.asarray(t, dtype=float)
        return np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.s) - 2)

    def PathStateAt(self, t):
        """S, S', S'' at times t (M,) [s]; clamped to [0, duration]."""
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.duration)
        k = self.IntervalAt(t)
        tau = t - self.t[k]
        a = self.sddot[k]
        s = self.s[k] + self.sdot[k] * tau + 0.5 * a * tau**2
        s = np.minimum(s, self.s[k + 1])
        sdot = np.maximum(self.sdot[k] + a * tau, 0.0)
        return s, sdot, a

    def Evaluate(self, t) -> dict:
        """The motion at times t (M,): S, S', S'', q, qdot, qddot (M, na),
        p_BE (M, 3), and T* (M, K) = [jet forces N, joint torques N m]."""
        if self.problem is None:
            raise ConfigError("this plan has no problem attached (load it with one)")
        s, sdot, sddot = self.PathStateAt(t)
        dyn = self.problem.DynamicsAt(s)
        kin = dyn.kinematics
        return {
            "t": np.clip(np.atleast_1d(t), 0, self.duration),
            "s": s,
            "sdot": sdot,
            "sddot": sddot,
            "q": kin.q,
            "qdot": kin.dq * sdot[:, None],
            "qddot": kin.ddq * (sdot**2)[:, None] + kin.dq * sddot[:, None],
            "p_BE": kin.p_BE,
            "Tstar": dyn.Tstar(sdot, sddot),
        }

    # --- export -----------------------------------------------------------

    def PathTrajectory(self) -> PiecewisePolynomial:
        """S(t) as a piecewise-quadratic Drake trajectory (exact)."""
        breaks = self.t
        coeffs = []
        for k in range(len(self.s) - 1):
            coeffs.append(np.array([[self.s[k], self.sdot[k], 0.5 * self.sddot[k]]]))
        return _polynomial_from_coefficients(breaks, coeffs)

    def JointTrajectory(self, samples_per_interval: int = 1) -> PiecewisePolynomial:
        """q(t) as a cubic Hermite Drake trajectory through the grid (or finer)."""
        t = _refine(self.t, samples_per_interval)
        state = self.Evaluate(t)
        return PiecewisePolynomial.CubicHermite(t, state["q"].T, state["qdot"].T)

    def FeedforwardTrajectory(self, hold_s: float = 0.0) -> PiecewisePolynomial:
        """T*(t) (K rows: jet forces [N], joint torques [N m]) as a Drake
        piecewise cubic with breaks at the grid times.

        T* jumps where S'' does (at the grid times), so each interval gets its
        own cubic, interpolating the exact T* at four times inside it (left
        end, thirds, right end); the interpolation error is O(dt^4) of an
        interval dt, far below the planner's discretisation error.  The ends
        reuse the grid's m*, b* (at S'_k and S'_k + S''_k dt with the
        interval's S''), the thirds are new path points.  After the plan a
        segment of zeros of length hold_s follows (the arm at rest).
        """
        if self.problem is None:
            raise ConfigError("this plan has no problem attached (load it with one)")
        n = len(self.s) - 1
        fractions = np.linspace(0.0, 1.0, 4)
        dt = np.diff(self.t)
        a = self.sddot
        # Path state at the two interior samples of every interval.
        tau = fractions[None, 1:3] * dt[:, None]  # (n, 2)
        s_in = np.minimum(
            self.s[:-1, None] + self.sdot[:-1, None] * tau + 0.5 * a[:, None] * tau**2,
            self.s[1:, None],
        )
        sdot_in = np.maximum(self.sdot[:-1, None] + a[:, None] * tau, 0.0)
        inner = self.problem.DynamicsAt(s_in.ravel())
        grid = self.problem.dynamics
        K = grid.m.shape[1]
        values = np.empty((n, 4, K))
        values[:, 1:3] = inner.Tstar(sdot_in.ravel(), np.repeat(a, 2)).reshape(n, 2, K)
        sdot_end = np.maximum(self.sdot[:-1] + a * dt, 0.0)
        x_start, x_end = (self.sdot[:-1] ** 2)[:, None], (sdot_end**2)[:, None]
        values[:, 0] = grid.m[:-1] * a[:, None] + grid.b[:-1] * x_start
        values[:, 3] = grid.m[1:] * a[:, None] + grid.b[1:] * x_end
        # Cubic through the 4 samples in the normalised time r = tau / dt:
        # its values and time derivatives at both ends, one Hermite piece each.
        vander = np.vander(fractions, 4, increasing=True)
        c = np.linalg.solve(vander, values)  # (n, 4, K), r^0..r^3
        start, end = c[:, 0], c.sum(axis=1)
        d_start = c[:, 1] / dt[:, None]
        d_end = (c[:, 1] + 2.0 * c[:, 2] + 3.0 * c[:, 3]) / dt[:, None]
        t = self.t
        traj = PiecewisePolynomial.CubicHermite(
            t[:2], np.column_stack([start[0], end[0]]),
            np.column_stack([d_start[0], d_end[0]]),
        )
        for i in range(1, n):
            traj.ConcatenateInTime(PiecewisePolynomial.CubicHermite(
                t[i : i + 2], np.column_stack([start[i], end[i]]),
                np.column_stack([d_start[i], d_end[i]]),
            ))
        if hold_s > 0:
            traj.ConcatenateInTime(PiecewisePolynomial.ZeroOrderHold(
                [t[-1], t[-1] + hold_s], np.zeros((K, 2))
            ))
        return traj

    def Save(self, filename: "str | os.PathLike") -> None:
        """Writes the plan's arrays to a .npz file (atomically)."""
        buffer = io.BytesIO()
        np.savez(
            buffer, s=self.s, sdot=self.sdot, sddot=self.sddot, t=self.t,
            method=self.method, status=self.status,
            limit_names=np.array(self.limit_names),
            model_signature=(
                "" if self.problem is None else self.problem.dynamics.model_signature
            ),
            # The path as the arm's joint angles at the grid (N, na) [rad], so
            # that a loaded plan can be compared with another task's path.
            q=(self.info.get("q", np.zeros((0, 0))) if self.problem is None
               else self.problem.dynamics.kinematics.q),
        )
        atomic_write_bytes(filename, buffer.getvalue())

    @classmethod
    def Load(cls, filename: "str | os.PathLike",
             problem: Optional[PathProblem] = None) -> "Plan":
        """Reads a plan written by `Save`; attach the problem to evaluate it."""
        if not os.path.isfile(filename):
            raise ConfigError(f"{filename}: no such file")
        if not zipfile.is_zipfile(filename):
            raise ConfigError(
                f"{filename}: not a spacebot plan (not an .npz archive: another kind "
                "of file, or cut short)"
            )
        try:
            with np.load(os.fspath(filename)) as data:
                plan = cls(
                    s=data["s"], sdot=data["sdot"], sddot=data["sddot"], t=data["t"],
                    method=str(data["method"]), status=str(data["status"]),
                    problem=None, limit_names=[str(n) for n in data["limit_names"]],
                )
                signature = str(data["model_signature"]) if (
                    "model_signature" in data.files) else ""
                if "q" in data.files and data["q"].size:
                    plan.info["q"] = np.array(data["q"])
        except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile) as e:
            raise ConfigError(f"{filename}: not a spacebot plan ({e})") from None
        _check_consistent(filename, plan)
        if problem is not None:
            ours = problem.dynamics.model_signature.split("|", 1)[-1]
            if signature and signature.split("|", 1)[-1] != ours:
                raise ConfigError(
                    f"{filename}: the plan was made for another model "
                    f"({signature.split('|', 1)[0]}) than the problem's "
                    f"({problem.dynamics.system_file})"
                )
            if len(problem.s) != len(plan.s) or not np.allclose(problem.s, plan.s):
                raise ConfigError(
                    f"{filename}: the plan's grid does not match the problem's"
                )
            plan.problem = problem
        return plan

    def SaveFeedforwardCsv(self, filename: "str | os.PathLike") -> None:
        """Writes t, S, S', S'', q, T* at the grid points as CSV (atomically)."""
        dyn = self._dyn()
        T = self.TstarAtGrid()
        names = ["t_s", "S", "Sdot", "Sddot"]
        names += [f"q_{n}_rad" for n in self.limit_names[dyn.num_jets:]]
        names += [f"F_{n}_N" for n in self.limit_names[: dyn.num_jets]]
        names += [f"tau_{n}_Nm" for n in self.limit_names[dyn.num_jets:]]
        table = np.column_stack(
            [self.t, self.s, self.sdot, self.sddot_at_grid, dyn.kinematics.q, T]
        )
        atomic_write_csv(filename, names, table)

    def Summary(self) -> dict:
        """The plan's key numbers, as plain Python (for JSON)."""
        peak = self.PeakTstar()
        nj = self.problem.dynamics.num_jets
        return {
            "method": self.method,
            "status": self.status,
            "time_s": self.duration,
            "path_length_m": float(self.s[-1] - self.s[0]),
            "grid_points": int(len(self.s)),
            "peak_jet_force_N": peak[:nj].tolist(),
            "peak_joint_torque_Nm": peak[nj:].tolist(),
            "binding": self.BindingLimits(),
            "plan_time_s": self.info.get("plan_time_s"),
        }


def _check_consistent(filename, plan: Plan) -> None:
    """t and S'' of a loaded plan must follow from its S' (an edited file whose
    arrays disagree would be checked or simulated as something it is not)."""
    n = len(plan.s)
    shapes = (plan.sdot.shape == (n,) and plan.t.shape == (n,)
              and plan.sddot.shape == (n - 1,))
    if n < 2 or not shapes:
        raise ConfigError(f"{filename}: not a spacebot plan (arrays of mismatched sizes)")
    if not all(np.all(np.isfinite(a)) for a in (plan.s, plan.sdot, plan.sddot, plan.t)):
        raise ConfigError(f"{filename}: the plan holds values that are not finite")
    t = plan.t[0] + times_from_speeds(plan.s, plan.sdot)
    sddot = np.diff(plan.sdot**2) / (2.0 * np.diff(plan.s))
    scale = max(1.0, float(np.max(np.abs(plan.sddot))))
    for name, ours, theirs, tol in (("t", t, plan.t, 1e-9 * max(1.0, plan.t[-1])),
                                    ("S''", sddot, plan.sddot, 1e-7 * scale)):
        bad = np.flatnonzero(np.abs(ours - theirs) > tol)
        if bad.size:
            k = int(bad[0])
            raise ConfigError(
                f"{filename}: the plan's {name} does not follow from its S' (at grid "
                f"point {k}, S = {plan.s[k]:.6g}: {theirs[k]:.6g} against "
                f"{ours[k]:.6g}); was the file edited? Scale a plan's time with "
                "spacebot.check.ScalePlan"
            )


def _refine(t: np.ndarray, n: int) -> np.ndarray:
    if n <= 1:
        return t
    fractions = np.arange(n) / n
    fine = (t[:-1, None] + np.diff(t)[:, None] * fractions[None, :]).ravel()
    return np.concatenate([fine, t[-1:]])


def _polynomial_from_coefficients(breaks, coeffs) -> PiecewisePolynomial:
    from pydrake.polynomial import Polynomial

    polys = [np.array([[Polynomial(list(c[0]))]]) for c in coeffs]
    return PiecewisePolynomial(polys, list(breaks))
