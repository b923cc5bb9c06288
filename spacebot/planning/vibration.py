"""Vibration-aware timing: the fastest motion that leaves the flexible
appendages (`spacebot.system.appendages`) ringing less than a bound.

The modal model.  The planners plan with the appendages welded.  Along the
path, the torque each weld must carry to keep its appendage rigid, with the
base free (the base's own generalized force zero) and the arm on the path,
is a row on (S'', S'^2) like any other:

    f(S) = h_m(S) S'' + h_b(S) S'^2,
    h_m = (M_ar - M_ab M_bb^-1 M_br) q',
    h_b = (M_ar - M_ab M_bb^-1 M_br) q'' + C_a - M_ab M_bb^-1 C_b,

with M the flexible plant's mass matrix at zero deflection (a: the hinges, b:
the base, r: the arm) and C its velocity terms at the zero-momentum base
velocity (Drake's inverse dynamics).  Released, the hinges obey
M_eff theta'' + C theta' + K theta = -f(t), M_eff the Schur complement of M
over the base (the arm following the path).  In the modes of (K, M_eff) at
the path's end, each mode's complex amplitude xi' = p xi + g / (2 i w_d)
(p = -zeta w + i w_d, eta = 2 Re xi) integrates in closed form over the plan's
intervals (g linear in time on each), so the residual amplitude 2 |xi(T)| of
every mode is a smooth function of the profile x = S'^2 on the grid.

The planner.  Rounds of the smooth planner's kind (`spacebot.planning.smooth`:
a quadratic model of the time on the limit sides and the rate rows' inner
tangents) with each mode's amplitude linearised about the round's profile
and kept inside a polygon of its bound, within a trust region; the bound is
elastic (an exact l1 penalty) from a start that breaks it.  A round is
accepted when the true time plus penalty falls, else the region shrinks.
The answer is then flown in the flexible simulation (spacebot's nominal
variant).  The model's bound is tried from four times the bound split over
the modes down (`MODEL_BOUND_SCALES`), each plan slower than the last, until
a flight meets the bound: the first that does is the plan.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from typing import Optional

import numpy as np
import scipy.sparse as sp
from pydrake.multibody.tree import MultibodyForces
from pydrake.solvers import ClarabelSolver, MathematicalProgram

from spacebot.core.errors import ConfigError, InfeasibleError
from spacebot.planning.convex import ProfileBounds, PrunedSides, StartConvex
from spacebot.planning.convex_lp import ProfileTime, Solves
from spacebot.planning.plan import Plan, PlanDiagnostics
from spacebot.planning.problem import PathProblem
from spacebot.planning.smooth import (
    AddTimeModel,
    CheckPositionDependent,
    LinearisedRateRows,
)

_logger = logging.getLogger(__name__)

POLYGON_SIDES = 16
"""Sides of the polygon inside each mode's bound disc (the linear program's
inner approximation: a bound met by the polygon is met within cos(pi/16))."""

MAX_ROUNDS = 60
MODEL_BOUND_SCALES = (4.0, 2.8, 2.0, 1.4, 1.0, 0.7, 0.5, 0.35, 0.25, 0.125)
"""The model's bound, as multiples of the deflection bound split over the
modes, tried in turn (tighter and tighter, each plan from the fastest one)
until a flight meets the bound: one flexible simulation each, after the
fastest plan's."""

TIME_RTOL = 1e-5
"""The rounds stop once feasible and the time falls by less than this."""


@dataclasses.dataclass
class ModalModel:
    """The appendages' modes along a path (module text): names (n,); the
    hinge-torque rows h_m, h_b (N, n) [N m per m/s^2, per (m/s)^2]; the
    modes of (K, M_eff) at the path's end: natural frequencies w (n,)
    [rad/s], damping ratios zeta (n,), shapes phi (n, n) (columns, M_eff
    normalised); s: the grid (N,)."""

    names: list
    s: np.ndarray
    h_m: np.ndarray
    h_b: np.ndarray
    w: np.ndarray
    zeta: np.ndarray
    phi: np.ndarray

    @classmethod
    def Of(cls, problem: PathProblem) -> "ModalModel":
        """The modal model of problem's path (its system's appendages; a
        ConfigError when it has none)."""
        from spacebot.system.model import MakeSpaceRobot

        robot = problem.robot
        if not robot.appendages:
            raise ConfigError(f"{problem.name}: max_residual_deflection_rad: the "
                              f"system {robot.system_file} has no appendages")
        if not problem.actuation.name == "free":
            raise ConfigError(
                f"{problem.name}: max_residual_deflection_rad plans for mode free (the "
                "base reacting to the arm, which rings the appendages); this task is "
                f"planned in mode {problem.actuation.name}, where the base does not swing "
                "them")
        flex = robot.cache.get("flexible")
        if flex is None:
            flex = robot.cache["flexible"] = MakeSpaceRobot(
                robot.system, payload=robot.payload, flexible=True)
        plant = flex.plant
        context = plant.CreateDefaultContext()
        nv = plant.num_velocities()
        b = flex.base_v_start + np.arange(6)
        r = flex.arm_v_indices
        a = np.array([j.velocity_start() for j in flex.appendage_joints])
        kin = problem.dynamics.kinematics
        N, n = len(problem.s), len(a)
        h_m, h_b = np.zeros((N, n)), np.zeros((N, n))
        zero, forces = np.zeros(nv), MultibodyForces(plant)
        # Per grid point: Drake's mass matrix and inverse dynamics have no
        # batched form in pydrake (about 0.2 ms a point).
        for k in range(N):
            plant.SetPositions(context, flex.FullPositions(kin.q[k]))
            M = plant.CalcMassMatrix(context)
            Mbb = M[np.ix_(b, b)]
            coupling = M[np.ix_(a, b)] @ np.linalg.inv(Mbb)
            S = M[np.ix_(a, r)] - coupling @ M[np.ix_(b, r)]
            v = np.zeros(nv)
            v[b] = -np.linalg.solve(Mbb, M[np.ix_(b, r)] @ kin.dq[k])
            v[r] = kin.dq[k]
            plant.SetVelocities(context, v)
            C = plant.CalcInverseDynamics(context, zero, forces)
            h_m[k] = S @ kin.dq[k]
            h_b[k] = S @ kin.ddq[k] + C[a] - coupling @ C[b]
            if k == N - 1:
                M_eff = M[np.ix_(a, a)] - coupling @ M[np.ix_(b, a)]
        K = np.diag([x.stiffness_Nm_per_rad for x in flex.appendages])
        Cd = np.diag([x.damping_Nms_per_rad for x in flex.appendages])
        # Generalized eigenproblem K phi = w^2 M_eff phi, M_eff-normalised.
        L = np.linalg.cholesky(M_eff)
        Li = np.linalg.inv(L)
        w2, U = np.linalg.eigh(Li @ K @ Li.T)
        phi = Li.T @ U
        zeta = np.diag(phi.T @ Cd @ phi) / (2 * np.sqrt(w2))
        if np.any(zeta >= 1.0):
            i = int(np.argmax(zeta))
            raise ConfigError(
                f"{robot.system_file}: appendages: coupled to the free-floating "
                f"spacecraft, a mode at {np.sqrt(w2[i]) / (2 * np.pi):.3g} Hz has a "
                f"damping ratio of {zeta[i]:.3g} (>= 1: it does not ring); lower the "
                "appendages' damping")
        return cls(names=[x.name for x in flex.appendages], s=problem.s.copy(),
                   h_m=h_m, h_b=h_b, w=np.sqrt(w2), zeta=zeta, phi=phi)

    @property
    def frequencies_Hz(self) -> np.ndarray:
        return self.w / (2 * np.pi)

    def _Terms(self, x: np.ndarray):
        """The pieces of the amplitudes at x (see `Amplitudes`)."""
        ds = np.diff(self.s)
        r = np.sqrt(np.maximum(x, 0.0))
        r = np.maximum(r, 1e-12 * max(float(r.max()), 1e-300))
        h = 2.0 * ds / (r[:-1] + r[1:])
        a = np.diff(x) / (2.0 * ds)
        # The modal forcing g = -phi^T f at both ends of every interval.
        Gm, Gb = -self.h_m @ self.phi, -self.h_b @ self.phi
        g0 = Gm[:-1] * a[:, None] + Gb[:-1] * x[:-1, None]
        g1 = Gm[1:] * a[:, None] + Gb[1:] * x[1:, None]
        wd = self.w * np.sqrt(1.0 - self.zeta**2)
        p = -self.zeta * self.w + 1j * wd
        to_end = np.cumsum(h[::-1])[::-1]  # T - t_k
        ph = p[None, :] * h[:, None]
        decay = np.exp(-ph)
        E0 = (1.0 - decay) / p[None, :]
        E1 = (1.0 - decay * (1.0 + ph)) / p[None, :] ** 2
        F = g0 * E0 + (g1 - g0) * E1 / h[:, None]
        phase = np.exp(p[None, :] * to_end[:, None])
        return dict(ds=ds, r=r, h=h, Gm=Gm, Gb=Gb, g0=g0, g1=g1, wd=wd, p=p,
                    decay=decay, E0=E0, E1=E1, F=F, phase=phase)

    def Amplitudes(self, x: np.ndarray) -> np.ndarray:
        """Each mode's complex amplitude xi(T) (n,) at the end of the profile
        x = S'^2 (N,) from rest (module text)."""
        z = self._Terms(x)
        return (z["phase"] * z["F"]).sum(axis=0) / (2j * z["wd"])

    def Jacobian(self, x: np.ndarray, free: np.ndarray) -> np.ndarray:
        """d xi / d x (n, N), by the chain rule through every interval's
        time h_k (which also shifts the phases of the intervals before it),
        acceleration and forcing (0 at fixed speeds)."""
        z = self._Terms(x)
        ds, r, h, p = z["ds"], z["r"], z["h"], z["p"]
        N = len(x)
        # dh_k / dx_k and dh_k / dx_{k+1}.
        w = -2.0 * ds / (r[:-1] + r[1:]) ** 2
        dh_left, dh_right = w / (2.0 * r[:-1]), w / (2.0 * r[1:])
        hh = h[:, None]
        dF_dh = z["g0"] * z["decay"] + (z["g1"] - z["g0"]) * (
            h[:, None] * z["decay"] / hh - z["E1"] / hh**2)
        dF_dg0 = z["E0"] - z["E1"] / hh
        dF_dg1 = z["E1"] / hh
        Gm, Gb, two_ds = z["Gm"], z["Gb"], 2.0 * ds[:, None]
        # F_k's derivatives in x_k (left) and x_{k+1} (right).
        dF_left = (dF_dg0 * (-Gm[:-1] / two_ds + Gb[:-1]) + dF_dg1 * (-Gm[1:] / two_ds)
                   + dF_dh * dh_left[:, None])
        dF_right = (dF_dg0 * (Gm[:-1] / two_ds) + dF_dg1 * (Gm[1:] / two_ds + Gb[1:])
                    + dF_dh * dh_right[:, None])
        # The phase of every interval k <= i moves with h_i: p C_i dh_i.
        C = np.cumsum(z["phase"] * z["F"], axis=0)
        J = np.zeros((N, len(p)), dtype=complex)
        J[:-1] += z["phase"] * dF_left + p[None, :] * C * dh_left[:, None]
        J[1:] += z["phase"] * dF_right + p[None, :] * C * dh_right[:, None]
        J = J / (2j * z["wd"])[None, :]
        return np.where(free[:, None], J, 0.0).T

    def Residuals(self, x: np.ndarray) -> np.ndarray:
        """Each appendage's predicted residual deflection amplitude (n,)
        [rad]: sum over modes of |phi_im| 2 |xi_m| (phases ignored: an upper
        bound of the model's)."""
        return np.abs(self.phi) @ (2.0 * np.abs(self.Amplitudes(x)))


@dataclasses.dataclass
class VibrationDiagnostics(PlanDiagnostics):
    """The vibration-aware stage: the bound [rad], the start plan's time [s]
    and simulated residual [rad], each flight's simulated residuals
    (per appendage) and the model's bound for it, rounds, the modes' natural
    frequencies [Hz] at the path's end."""

    bound_rad: Optional[float] = None
    start_time_s: Optional[float] = None
    start_residual_rad: Optional[list] = None
    simulated_residual_rad: list = dataclasses.field(default_factory=list)
    model_bounds_rad: list = dataclasses.field(default_factory=list)
    rounds: int = 0
    mode_frequencies_Hz: Optional[list] = None


def _model_round(parts, x_hat, rates, free, x_lower, x_upper, model, rho, delta,
                 weight, solves):
    """One trust-region round: minimise the time's quadratic model (+ the
    elastic penalty) within the rows, the rate rows' tangents, each mode's
    linearised amplitude inside a polygon of rho (n,), and |x - x_hat| <=
    delta x_hat.  Returns x (N,) or None when the solver fails."""
    s, A_rows, lo_rows, up_rows = parts
    N = len(x_hat)
    D = np.where(free & (x_hat > 0), x_hat, np.maximum(np.where(np.isfinite(x_upper),
                                                                 x_upper, 1.0), 1.0))
    prog = MathematicalProgram()
    y = prog.NewContinuousVariables(N, "y")
    lo = np.maximum(x_lower, np.where(free, x_hat * (1 - delta), x_lower))
    hi = np.minimum(x_upper, np.where(free, x_hat * (1 + delta) + delta * 1e-6 * D,
                                      x_upper))
    prog.AddBoundingBoxConstraint(lo / D, hi / D, y)
    Dm = sp.diags(D)
    prog.AddLinearConstraint((A_rows @ Dm).tocsc(), lo_rows, up_rows, y)
    if rates is not None:
        A_rate, up_rate = LinearisedRateRows(rates, x_hat, free)
        prog.AddLinearConstraint((A_rate @ Dm).tocsc(), np.full(len(up_rate), -np.inf),
                                 up_rate, y)
    AddTimeModel(prog, y, s, x_hat, D, free)
    # Each mode's amplitude xi_hat + J (x - x_hat), inside the polygon of
    # rho cos(pi / P) (+ slack), as P half-planes Re(e^{-i theta} xi) <= ...
    xi_hat = model.Amplitudes(x_hat)
    J = model.Jacobian(x_hat, free)
    n_modes = len(xi_hat)
    slack = prog.NewContinuousVariables(n_modes, "excess")
    prog.AddBoundingBoxConstraint(0.0, np.inf, slack)
    prog.AddLinearCost(np.full(n_modes, weight), 0.0, slack)
    theta = 2 * np.pi * np.arange(POLYGON_SIDES) / POLYGON_SIDES
    rotate = np.exp(-1j * theta)
    inner = np.cos(np.pi / POLYGON_SIDES)
    for m in range(n_modes):
        rows = np.real(rotate[:, None] * J[m][None, :]) * D[None, :]
        rhs = rho[m] * inner - np.real(rotate * xi_hat[m]) + np.real(
            rotate[:, None] * J[m][None, :]) @ x_hat
        A = np.hstack([rows, -np.ones((POLYGON_SIDES, 1))])
        prog.AddLinearConstraint(A, np.full(POLYGON_SIDES, -np.inf), rhs,
                                 np.concatenate([y, slack[m:m + 1]]))
    result = solves(prog)
    if not result.is_success():
        return None
    return np.maximum(np.clip(result.GetSolution(y) * D, x_lower, x_upper), 0.0)


def _excess(model: ModalModel, x: np.ndarray, rho: np.ndarray) -> float:
    """How far the modes' amplitudes 2 |xi| stand above rho, summed [rad]."""
    return float(np.maximum(2 * np.abs(model.Amplitudes(x)) - rho, 0.0).sum())


def _plan_to_model_bound(problem, model, x_start, rho, solver):
    """Rounds from x_start until every mode's 2 |xi| <= rho (n,) and the
    time settles: the profile x (N,) and the rounds."""
    dyn = problem.dynamics
    chosen, _, curve = StartConvex(problem, solver)
    x_lower, x_upper, free = ProfileBounds(problem, curve)
    _, (A_rows, lo_rows, up_rows) = PrunedSides(problem, x_lower, x_upper)
    parts = (dyn.s, A_rows, lo_rows, up_rows)
    rates = problem.RateRows()
    solves = Solves(chosen)
    x_hat = np.clip(x_start, x_lower, x_upper)
    T_hat = ProfileTime(dyn.s, x_hat)
    # The penalty outweighs the time: an excess of the smallest bound costs
    # 100 motions.
    weight = 100.0 * T_hat / max(float(rho.min()), 1e-12)
    # rho is a bound on 2 |xi|; the program bounds |xi| (the polygon's radius).
    half = 0.5 * rho
    merit = T_hat + weight * _excess(model, x_hat, rho)
    delta, rounds = 0.5, 0
    for rounds in range(1, MAX_ROUNDS + 1):
        x_new = _model_round(parts, x_hat, rates, free, x_lower, x_upper, model, half,
                             delta, weight, solves)
        if x_new is None:
            delta *= 0.5
            if delta < 1e-4:
                break
            continue
        T_new = ProfileTime(dyn.s, x_new)
        excess = _excess(model, x_new, rho)
        merit_new = T_new + weight * excess
        if merit_new < merit:
            settled = excess == 0.0 and merit - merit_new <= TIME_RTOL * T_new
            x_hat, T_hat, merit = x_new, T_new, merit_new
            delta = min(1.0, 1.5 * delta)
            if settled:
                break
        else:
            delta *= 0.5
            if delta < 1e-4:
                break
    return x_hat, rounds


def PlanVibrationAware(plan: Plan, solver: str = ClarabelSolver.id().name(),
                       simulate_options=None) -> Plan:
    """plan (of a free-floating task whose system has appendages) re-timed
    along its path, as fast as the modal model allows with every
    appendage's simulated residual deflection within the problem's
    max_residual_deflection_rad (module text).  The start plan's limits
    (second- and third-order) all hold.  Raises ConfigError without a bound
    or appendages, InfeasibleError when the simulated residual stays above
    the bound on every flight of MODEL_BOUND_SCALES."""
    from spacebot.simulation import Simulate, VariantOptions

    problem = plan.problem
    bound = problem.max_residual_deflection_rad
    if bound is None:
        raise ConfigError("the task asks no max_residual_deflection_rad")
    if problem.start_speed or problem.end_speed:
        raise ConfigError(
            f"{problem.name}: max_residual_deflection_rad times a motion from rest to "
            "rest (the appendages' state at a moving end is not known); this one "
            f"starts at S' = {problem.start_speed:g} and ends at {problem.end_speed:g}")
    CheckPositionDependent(problem, "a residual deflection bound")
    started = time.perf_counter()
    model = ModalModel.Of(problem)
    # The flights are `simulate`'s nominal ones of this plan's actuation.
    options = simulate_options or VariantOptions("nominal", problem.actuation)
    if not options.flexible_appendages:
        raise ConfigError("vibration-aware timing flies the flexible appendages: "
                          "simulation option flexible_appendages must be True")
    first = Simulate(plan, options=options)
    start_residual = first.residual_appendage_deflection_rad
    d = VibrationDiagnostics(
        bound_rad=bound, start_time_s=plan.duration, start_residual_rad=start_residual,
        mode_frequencies_Hz=model.frequencies_Hz.tolist())
    if max(start_residual) <= bound:
        d.simulated_residual_rad.append(start_residual)
        d.plan_time_s = plan.diagnostics.plan_time_s
        return dataclasses.replace(
            plan, diagnostics=d,
            status=(f"{plan.status}; residual appendage deflection "
                    f"{max(start_residual):.3g} rad within {bound:g} rad as planned"))
    # The model's bound per mode: the deflection bound over how much of it a
    # unit mode amplitude puts on the worst appendage (conservative: phases
    # ignored), tried from MODEL_BOUND_SCALES times that down: the first
    # plan whose flight meets the bound is the fastest found.  (The flights
    # do not answer the model's bound in proportion: the flown arm strays
    # from the path the model follows, so a tighter model bound is not
    # always a smaller simulated residual.)
    share = np.abs(model.phi).max(axis=0) * len(model.w)
    rho0 = np.full(len(model.w), bound) / share
    simulated = start_residual
    candidate = plan
    for scale in MODEL_BOUND_SCALES:
        rho = rho0 * scale
        # Each from the fastest plan (a start from the last, slower plan lands
        # in other local optima: measured, 10x less vibration at +38 % where
        # this finds it at +20 %).
        x, rounds = _plan_to_model_bound(problem, model, plan.sdot**2, rho, solver)
        d.rounds += rounds
        d.model_bounds_rad.append(rho.tolist())
        candidate = Plan.FromSpeeds(problem, np.sqrt(x), plan.method, "")
        # The rounds hold the limits at the grid points: inside the intervals
        # a row may bulge past its limit by O(ds^2); the least slow-down
        # (S'' and S'^2 scale together, every row with them) removes it.
        use = max(float(candidate.IntervalPeakUse().max()),
                  float(candidate.LimitUse().max()))
        if use > 1.0 + 1e-9:
            candidate = candidate.WithTimeScale(np.sqrt(use) * (1 + 1e-12))
        result = Simulate(candidate, options=options)
        simulated = result.residual_appendage_deflection_rad
        d.simulated_residual_rad.append(simulated)
        _logger.info("vibration-aware flight (model bound x%g): %.4g s, residual %s rad",
                     scale, candidate.duration, np.round(simulated, 6))
        if max(simulated) <= bound:
            break
    if max(simulated) > bound:
        predicted = float(model.Residuals(candidate.sdot**2).max())
        raise InfeasibleError(
            f"{problem.name}: the residual appendage deflection stays above "
            f"max_residual_deflection_rad {bound:g} rad: {max(simulated):.3g} rad "
            f"simulated after {len(d.simulated_residual_rad)} vibration-aware plans "
            f"({candidate.duration:.4g} s, where the modal model predicts "
            f"{predicted:.3g} rad; the fastest plan rang {max(start_residual):.3g} rad). "
            f"The flown arm strays {result.max_path_error_m:.3g} m from the path the "
            "model follows (its feedforward is the rigid model's): that sets the floor")
    d.plan_time_s = time.perf_counter() - started
    status = (f"vibration-aware ({plan.method} start {plan.duration:.4g} s ringing "
              f"{max(start_residual):.3g} rad): residual {max(simulated):.3g} rad within "
              f"{bound:g} rad in {len(d.simulated_residual_rad)} flights, "
              f"{candidate.duration / plan.duration - 1:+.1%} time")
    return dataclasses.replace(candidate, status=status, diagnostics=d)
