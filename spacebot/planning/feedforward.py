"""A plan's feedforward: the actuators' commands along it and what they cost.

The required generalized forces at four samples of every interval
(`spacebot.planning.cubics.INTERVAL_FRACTIONS`), the jets' allocation of the
base wrench there, the cubics through them that the feedforward plays, its
peaks, propellant, and the rows' largest use inside the intervals, as the
mixin `PlanFeedforward` of `spacebot.planning.plan.Plan`.
"""

from __future__ import annotations

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from spacebot.core.errors import ConfigError
from spacebot.core.limits import DemandOverCapability
from spacebot.planning.cubics import (
    INTERVAL_FRACTIONS,
    CubicCandidates,
    CubicRange,
    CubicsThrough,
)
from spacebot.system.allocation import IspOrNone, PropellantOfCubics

# Straight pieces an interval where the allocation changes state inside it.
_SUBSAMPLES = 12



class PlanFeedforward:
    """The feedforward methods of `Plan` (a mixin): they read the plan's s,
    sdot, sddot, t, problem and `_dyn()`, and keep what they compute in its
    `_cache`, keyed by the profile and problem it belongs to."""

    def IntervalForces(self) -> tuple[np.ndarray, np.ndarray]:
        """The required generalized forces F (base wrench [M; F] about its
        centre of mass in B, then the joint torques) inside every interval at
        the normalised times r = (t - t_k) / dt_k of `INTERVAL_FRACTIONS`:
        values (N-1, 4, nF) [N m, N], and dt (N-1,) [s].  Computed once a plan
        (the thirds are new path points: IK and inverse dynamics there)."""
        key = ("forces", self.sdot.tobytes(), self.t.tobytes(), id(self.problem))
        if key in self._cache:
            return self._cache[key]
        dyn = self._dyn()
        n = len(self.s) - 1
        fractions = INTERVAL_FRACTIONS
        dt = np.diff(self.t)
        a = self.sddot
        tau = fractions[None, 1:3] * dt[:, None]  # (n, 2)
        s_in = np.minimum(
            self.s[:-1, None] + self.sdot[:-1, None] * tau + 0.5 * a[:, None] * tau**2,
            self.s[1:, None],
        )
        sdot_in = np.maximum(self.sdot[:-1, None] + a[:, None] * tau, 0.0)
        inner = self.problem.DynamicsAt(s_in.ravel())
        nF = dyn.forces_m.shape[1]
        values = np.empty((n, 4, nF))
        values[:, 1:3] = (inner.forces_m * np.repeat(a, 2)[:, None]
                          + inner.forces_b * (sdot_in.ravel() ** 2)[:, None]
                          ).reshape(n, 2, nF)
        sdot_end = np.maximum(self.sdot[:-1] + a * dt, 0.0)
        values[:, 0] = dyn.forces_m[:-1] * a[:, None] + dyn.forces_b[:-1] * (
            self.sdot[:-1] ** 2)[:, None]
        values[:, 3] = dyn.forces_m[1:] * a[:, None] + dyn.forces_b[1:] * (
            sdot_end ** 2)[:, None]
        self._cache[key] = (values, dt)
        return values, dt

    def IntervalCubics(self) -> tuple[np.ndarray, np.ndarray]:
        """The rows' values inside every interval as cubics in the normalised
        time r = (t - t_k) / dt_k: coefficients (N-1, 4, K) of r^0..r^3, and
        dt (N-1,) [s].

        The rows (for the paper's system T*: jet forces [N], joint torques
        [N m]) jump where S'' does, at the grid times, so each interval gets
        its own cubic through the exact values at four times inside it (left
        end, thirds, right end); its error is O(dt^4) of an interval dt, far
        below the planner's discretisation error.
        """
        values, dt = self.IntervalForces()
        G = self._dyn().force_rows.G
        return CubicsThrough(values @ G.T), dt

    def CommandSamples(self) -> tuple[np.ndarray, np.ndarray]:
        """The actuators' commands at the four samples of every interval
        (`IntervalForces`): (N-1, 4, nj + na) [jet forces [N] (file order),
        joint torques [N m]], and dt (N-1,) [s].

        The jet forces are the minimum-propellant allocation of the base
        wrench at every sample (`JetSet.Allocate`), within the jets' limits.
        Allocated once a plan.
        """
        key = ("commands", self.sdot.tobytes(), self.t.tobytes(), id(self.problem))
        if key in self._cache:
            return self._cache[key]
        values, dt = self.IntervalForces()
        n = values.shape[0]
        if not self._dyn().actuation.uses_jets:  # jets off (`spacebot.dynamics.modes`)
            jets = np.zeros((4 * n, self._dyn().jets.num_jets))
        else:
            # A plan braking over its limits saturates the jets there.
            jets = self._dyn().jets.Allocate(values[..., :6].reshape(4 * n, 6),
                                             saturate=self._overloaded)
        out = (np.concatenate([jets.reshape(n, 4, -1), values[..., 6:]], axis=-1), dt)
        self._cache[key] = out
        return out

    @property
    def _overloaded(self) -> bool:
        """True for a plan that brakes over its limits (its jets saturate)."""
        return getattr(self.diagnostics, "braking_overload", None) is not None

    def CommandCubics(self) -> tuple[np.ndarray, np.ndarray]:
        """The cubics in r through `CommandSamples`: coefficients
        (N-1, 4, nj + na) of r^0..r^3, and dt (N-1,) [s].  Where the
        allocation is linear (six two-way jets) the jets' cubics make the
        same base wrench as the wrench's own cubic."""
        samples, dt = self.CommandSamples()
        return CubicsThrough(samples), dt

    def _FeedforwardPieces(self) -> list:
        """The cubic Hermite pieces the feedforward plays, per interval:
        [(r (2,), values (2, K), d/dr (2, K)), ...] with r in the interval's
        normalised time (views of `_FeedforwardArrays`); computed once a plan."""
        key = ("pieces", self.sdot.tobytes(), self.t.tobytes(), id(self.problem))
        if key in self._cache:
            return self._cache[key]
        interval, r, value, deriv = self._FeedforwardArrays()
        starts = np.searchsorted(interval, np.arange(len(self.s)))
        pieces = [[(r[k], value[k], deriv[k]) for k in range(starts[i], starts[i + 1])]
                  for i in range(len(self.s) - 1)]
        self._cache[key] = pieces
        return pieces

    def _FeedforwardArrays(self) -> tuple:
        """The pieces of `_FeedforwardPieces` stacked in their order: the
        interval of each (P,), r (P, 2), values (P, 2, K) and d/dr (P, 2, K);
        computed once a plan."""
        key = ("piece arrays", self.sdot.tobytes(), self.t.tobytes(), id(self.problem))
        if key in self._cache:
            return self._cache[key]
        c, _ = self.CommandCubics()
        if self._dyn().jets.linear_allocation:
            # One cubic Hermite piece an interval.
            ends = np.array([0.0, 1.0])
            value = np.stack([c[:, 0], c.sum(axis=1)], axis=1)
            deriv = np.stack([c[:, 1], c[:, 1] + 2.0 * c[:, 2] + 3.0 * c[:, 3]], axis=1)
            out = (np.arange(len(c)), np.tile(ends, (len(c), 1)), value, deriv)
        else:
            out = self._allocated_pieces(c)
        self._cache[key] = out
        return out

    def _allocated_pieces(self, c: np.ndarray) -> tuple:
        """The feedforward pieces of every interval for a layout whose
        allocation is not linear, stacked as `_FeedforwardArrays` returns them.

        The minimum-propellant allocation is piecewise linear in the wrench
        (a linear program's): where every jet keeps its state (at its lower
        limit, at its upper limit, or between) at the four samples of an
        interval, it is one linear map there, so the cubic through the
        allocated samples makes the wrench's own cubic (error O(dt^4)); the
        jets at a limit stay exactly there.  Where a jet changes state, or a
        cubic could leave the limits, the jets play straight lines between
        the wrench's cubic allocated at _SUBSAMPLES + 1 points (within the
        limits: a box is convex; error O((dt / _SUBSAMPLES)^2)).  The motors
        keep their cubics.
        """
        jets = self._dyn().jets
        nj = jets.num_jets
        samples, _ = self.CommandSamples()
        r = INTERVAL_FRACTIONS
        F = samples[:, :, :nj]
        tol = 1e-9 * max(1.0, float(np.max(jets.upper)))
        state = np.where(F <= jets.lower + tol, 0, np.where(F >= jets.upper - tol, 2, 1))
        steady = np.all(state == state[:, :1], axis=(1, 2))
        high, low = CubicRange(F)
        steady &= np.all((high <= jets.upper) & (low >= jets.lower), axis=1)
        slopes = np.column_stack([np.zeros_like(r), np.ones_like(r), 2 * r, 3 * r**2])
        deriv = np.einsum("pj,njk->npk", slopes, c)
        fixed = state[:, 0] != 1  # (n, nj): jets at a limit all interval long
        ends = np.array([0, 3])
        n, K = len(samples), samples.shape[2]
        # One piece a steady interval, _SUBSAMPLES an unsteady one, in order.
        count = np.where(steady, 1, _SUBSAMPLES)
        first = np.cumsum(count) - count  # each interval's first piece
        interval = np.repeat(np.arange(n), count)
        P = int(count.sum())
        rs, values, derivs = np.empty((P, 2)), np.empty((P, 2, K)), np.empty((P, 2, K))
        # Steady: the cubic through the samples, the jets at a limit fixed there.
        i = np.flatnonzero(steady)
        d = deriv[i][:, ends]
        d[:, :, :nj] = np.where(fixed[i][:, None, :], 0.0, d[:, :, :nj])
        rs[first[i]] = r[ends]
        values[first[i]] = samples[i][:, ends]
        derivs[first[i]] = d
        # Where the state changes, the wrench's cubic (through the force
        # samples) is allocated at _SUBSAMPLES more points and played as
        # straight lines between them.
        unsteady = np.flatnonzero(~steady)
        if unsteady.size:
            fine = np.linspace(0.0, 1.0, _SUBSAMPLES + 1)
            values_in, _ = self.IntervalForces()
            wrench_c = CubicsThrough(values_in[unsteady][..., :6])  # (u, 4, 6)
            W = np.einsum("pj,ujk->upk", np.vander(fine, 4, increasing=True), wrench_c)
            W[:, 0], W[:, -1] = values_in[unsteady, 0, :6], values_in[unsteady, 3, :6]
            F_fine = jets.Allocate(W.reshape(-1, 6), saturate=self._overloaded).reshape(
                len(unsteady), len(fine), nj)
            F_fine[:, 0], F_fine[:, -1] = F[unsteady, 0], F[unsteady, 3]
            motor_c = c[unsteady][..., nj:]
            motors = np.einsum("pj,ujk->upk", np.vander(fine, 4, increasing=True), motor_c)
            motors_d = np.einsum("pj,ujk->upk", np.column_stack(
                [np.zeros_like(fine), np.ones_like(fine), 2 * fine, 3 * fine**2]), motor_c)
            motors[:, 0] = samples[unsteady, 0, nj:]
            motors[:, -1] = samples[unsteady, 3, nj:]
            value = np.concatenate([F_fine, motors], axis=2)  # (u, 13, K)
            secant = np.diff(F_fine, axis=1) / np.diff(fine)[None, :, None]
            k = (first[unsteady][:, None] + np.arange(_SUBSAMPLES)).ravel()
            rs[k] = np.tile(np.column_stack([fine[:-1], fine[1:]]), (len(unsteady), 1))
            values[k] = np.stack([value[:, :-1], value[:, 1:]], axis=2).reshape(-1, 2, K)
            d = np.empty((len(unsteady), _SUBSAMPLES, 2, K))
            d[:, :, 0, :nj] = secant
            d[:, :, 1, :nj] = secant
            d[:, :, 0, nj:] = motors_d[:, :-1]
            d[:, :, 1, nj:] = motors_d[:, 1:]
            derivs[k] = d.reshape(-1, 2, K)
        return interval, rs, values, derivs

    def PlayedForcesAt(self, r: float) -> np.ndarray:
        """The generalized forces the feedforward plays at normalised time r
        of every interval (N-1, nF): the jets' commanded forces through their
        allocation (base wrench [M; F] about its centre of mass, in B), then
        the joint torques; the same cubic Hermite pieces
        `FeedforwardTrajectory` plays, evaluated here in NumPy."""
        pieces = self._FeedforwardPieces()
        out = []
        for interval in pieces:
            for ends, value, deriv in interval:
                if ends[0] <= r <= ends[1]:
                    break
            h = ends[1] - ends[0]
            u = (r - ends[0]) / h
            out.append((2 * u**3 - 3 * u**2 + 1) * value[0]
                       + (u**3 - 2 * u**2 + u) * h * deriv[0]
                       + (3 * u**2 - 2 * u**3) * value[1]
                       + (u**3 - u**2) * h * deriv[1])
        commands = np.array(out)
        jets = self._dyn().jets
        nj = jets.num_jets
        return np.hstack([commands[:, :nj] @ jets.allocation.T, commands[:, nj:]])

    def JetForcesAtIntervalEnds(self) -> np.ndarray:
        """The planned jet forces (N-1, 2, nj) [N] at the left and right end of
        every interval (both sides of every grid point)."""
        samples, _ = self.CommandSamples()
        nj = self._dyn().jets.num_jets
        return samples[:, [0, 3], :nj]

    def PeakJetForces(self) -> np.ndarray:
        """The largest |F_j| (nj,) [N] at the interval ends (file order)."""
        return np.abs(self.JetForcesAtIntervalEnds()).max(axis=(0, 1))

    def PeakJointTorques(self) -> np.ndarray:
        """The largest |tau| (na,) [N m] on both sides of every grid point."""
        values, _ = self.IntervalForces()
        return np.abs(values[:, [0, 3], 6:]).max(axis=(0, 1))

    def Propellant(self) -> dict:
        """Total impulse [N s] and propellant [kg] of the planned jet forces
        as `FeedforwardTrajectory` plays them, per jet and in total,
        integrated exactly: on their cubics (`spacebot.system.allocation.
        PropellantOfCubics`) piece by piece.  A two-way jet counts |F|;
        propellant None without every jet's Isp."""
        jets = self._dyn().jets
        nj = jets.num_jets
        isp = IspOrNone(jets.isp_s)
        dt = np.diff(self.t)
        interval, r, value, deriv = self._FeedforwardArrays()
        h = (r[:, 1] - r[:, 0])[:, None]
        p0, p1 = value[:, 0, :nj], value[:, 1, :nj]
        m0, m1 = deriv[:, 0, :nj] * h, deriv[:, 1, :nj] * h
        coeffs = np.stack([p0, m0, -3 * p0 - 2 * m0 + 3 * p1 - m1,
                           2 * p0 + m0 - 2 * p1 + m1], axis=1)
        return PropellantOfCubics(coeffs, dt[interval] * h[:, 0], isp)

    def IntervalPeakUse(self) -> np.ndarray:
        """The largest demand over capability (N-1, K) of every row inside
        every interval, ends included, on the cubics of `IntervalCubics`.

        A cubic's extremes on [0, 1] are at the ends or where its derivative
        c1 + 2 c2 r + 3 c3 r^2 vanishes: those r are evaluated exactly.  The
        limits take the path speed at each r (torque-speed lines) and are
        interpolated linearly between the grid points.  A cubic through four
        equispaced samples stays within 1.6311 (its Lebesgue constant) times
        their largest magnitude, so a row with constant limits whose samples
        stay below 1/1.64 of its smaller capability cannot reach it inside
        the interval: there its use at the four samples is returned instead
        of the exact peak (< 0.61; what matters is that nothing above 1 is
        missed, and layouts with many jet rows have mostly such rows).
        """
        dyn = self._dyn()
        values, dt = self.IntervalForces()
        samples = values @ dyn.force_rows.G.T  # (n, 4, K)
        n, _, K = samples.shape
        k = np.arange(n)
        cap = np.minimum.reduce([-dyn.lower[k], dyn.upper[k], -dyn.lower[k + 1],
                                 dyn.upper[k + 1]])
        sloped = np.any(dyn.lower_slope != 0, axis=0) | np.any(dyn.upper_slope != 0,
                                                                axis=0)
        high, low = CubicRange(samples)
        exact = (high >= cap) | (-low >= cap) | sloped[None, :]
        out = np.empty((n, K))
        if not exact.all():
            fractions = INTERVAL_FRACTIONS
            lo = dyn.lower[k][:, None] + (dyn.lower[k + 1] - dyn.lower[k])[:, None] * (
                fractions[None, :, None])
            hi = dyn.upper[k][:, None] + (dyn.upper[k + 1] - dyn.upper[k])[:, None] * (
                fractions[None, :, None])
            out[:] = DemandOverCapability(samples, lo, hi).max(axis=1)
        i, j = np.nonzero(exact)
        if i.size:
            out[i, j] = self._exact_peak_use(CubicsThrough(samples[i, :, j][..., None])
                                             [..., 0], dt, i, j)
        return out

    def _exact_peak_use(self, c, dt, i, j) -> np.ndarray:
        """The exact largest use (M,) of the cubics c (M, 4) of rows j (M,)
        on intervals i (M,) (`IntervalPeakUse`)."""
        dyn = self._dyn()
        r, value = CubicCandidates(c)
        sdot = np.maximum(self.sdot[i, None] + (self.sddot * dt)[i, None] * r, 0.0)
        lo0, lo1 = dyn.lower[i, j][:, None], dyn.lower[i + 1, j][:, None]
        hi0, hi1 = dyn.upper[i, j][:, None], dyn.upper[i + 1, j][:, None]
        los0, los1 = dyn.lower_slope[i, j][:, None], dyn.lower_slope[i + 1, j][:, None]
        his0, his1 = dyn.upper_slope[i, j][:, None], dyn.upper_slope[i + 1, j][:, None]
        lower = lo0 + (lo1 - lo0) * r + (los0 + (los1 - los0) * r) * sdot
        upper = hi0 + (hi1 - hi0) * r + (his0 + (his1 - his0) * r) * sdot
        return DemandOverCapability(value, lower, upper).max(axis=-1)

    def FeedforwardTrajectory(self, hold_s: float = 0.0) -> PiecewisePolynomial:
        """The actuators' commands (jet forces [N] in file order, joint
        torques [N m]) as a Drake piecewise cubic with breaks at the grid
        times: the cubics of `CommandCubics` (for layouts whose allocation
        is not linear, the jets as straight lines between the allocated
        samples).  After the plan a segment of zeros of length hold_s
        follows (the arm at rest).
        """
        if self.problem is None:
            raise ConfigError("this plan has no problem attached (load it with one)")
        t = self.t
        dt = np.diff(t)
        traj = None
        for i, interval in enumerate(self._FeedforwardPieces()):
            for r, value, deriv in interval:
                piece = PiecewisePolynomial.CubicHermite(
                    t[i] + dt[i] * r, value.T, deriv.T / dt[i])
                if traj is None:
                    traj = piece
                else:
                    traj.ConcatenateInTime(piece)
        K = traj.rows()
        if hold_s > 0:
            traj.ConcatenateInTime(PiecewisePolynomial.ZeroOrderHold(
                [t[-1], t[-1] + hold_s], np.zeros((K, 2))
            ))
        return traj
