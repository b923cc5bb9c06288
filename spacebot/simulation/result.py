"""The result of one simulation of a plan: its logged arrays and metrics.

`spacebot.simulation.run.Simulate` fills a `SimulationResult`; its metrics are
the largest base displacement [m] and rotation [rad], the largest distance of
the end effector from the path [m], and the jets' and motors' largest demand
over capability (`PeakDemand`), on the logged commands and on the feedforward
sampled at the grid points and inside every interval.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from spacebot.core.errors import ConfigError
from spacebot.core.limits import DemandOverCapability
from spacebot.simulation.options import SimulationOptions
from spacebot.system.allocation import IspOrNone, PropellantOfImpulse


@dataclasses.dataclass(frozen=True)
class DemandPeak:
    """Where an actuator came nearest to (or beyond) its capability."""

    # The jet's or motor's name.
    actuator: str
    # Demand over capability (> 1: it saturated, or would have).
    ratio: float
    # When [s].
    t_s: float
    # "feedforward at a grid point", "feedforward inside an interval" or
    # "logged command" (feedforward + feedback, as the simulator logged it).
    source: str


@dataclasses.dataclass
class SimulationResult:
    """Logged arrays (M samples) and metrics of one simulation.

    t (M,) [s]; base_position (M, 3): displacement of the base centre of mass
    in W [m]; base_angles (M, 3): the paper's (phi1, phi2, phi3) [rad];
    base_rotation (M,): rotation angle from the start [rad]; q, qdot (M, na)
    [rad, rad/s]; p_BE (M, 3) end effector in B [m]; path_error (M,) its
    distance from the path [m]; jet_feedforward, jet_feedback, jet_applied
    (M, nj) [N]; joint_torque_demand (M, na): feedforward (+ joint PD) torque
    commands, joint_torque (M, na): the torques applied after the motors'
    saturation [N m]; momentum (M, 6): [L about the system centre of mass; p]
    in W.

    The simulated actuators: jet_lower_N, jet_upper_N (nj,) the jets'
    saturation [N] (jet_capability_N (nj,) the larger magnitude of the two);
    motor_capability_Nm (na,) the motors' stall torque (the plant's
    joint-actuator effort limits) [N m] and motor_free_speed_rad_s (na,) their
    torque-speed lines (inf: none), |tau| <= stall (1 - |qdot| / free speed).

    feedforward_t (P,) [s], feedforward_Tstar (P, nj + na) [N, N m],
    feedforward_qdot (P, na) [rad/s]: the feedforward the simulator applies
    (the jets' zero in jets-off) and the planned joint rates, sampled at
    `spacebot.simulation.run.FEEDFORWARD_SAMPLES_PER_INTERVAL` points inside
    every plan interval and at both of its ends (the right one from inside the interval);
    feedforward_at_grid (P,): True at those ends.  actuator_names
    (nj + na): the jets', then the motors' names.

    jet_impulse_Ns (nj,): the impulse each simulated jet delivered, the
    integral of |F_j| of its applied force (a Drake Integrator in the
    diagram) [N s]; jet_isp_s (nj,) their specific impulses [s] (nan: not
    given).
    """

    variant: str
    options: SimulationOptions
    t: np.ndarray
    base_position: np.ndarray
    base_angles: np.ndarray
    base_rotation: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    p_BE: np.ndarray
    path_error: np.ndarray
    jet_feedforward: np.ndarray
    jet_feedback: np.ndarray
    jet_applied: np.ndarray
    jet_capability_N: np.ndarray
    jet_lower_N: np.ndarray
    jet_upper_N: np.ndarray
    joint_torque_demand: np.ndarray
    joint_torque: np.ndarray
    motor_capability_Nm: np.ndarray
    motor_free_speed_rad_s: np.ndarray
    feedforward_t: np.ndarray
    feedforward_Tstar: np.ndarray
    feedforward_qdot: np.ndarray
    feedforward_at_grid: np.ndarray
    actuator_names: list
    momentum: np.ndarray
    plan_duration_s: float
    wall_time_s: float
    jet_impulse_Ns: np.ndarray = None
    # The integrator's work: steps taken and derivative evaluations (what the
    # wall time costs, independent of the machine's load).
    integrator_steps: int = 0
    derivative_evaluations: int = 0
    jet_isp_s: np.ndarray = None
    # The actuation mode (`spacebot.dynamics.modes`); in wheels mode the wheels'
    # applied torques and stored momentum (M, nw) [N m, N m s] and their
    # limits (nw,).
    mode: str = "held"
    wheel_torque_Nm: np.ndarray = None
    wheel_momentum_Nms: np.ndarray = None
    wheel_max_torque_Nm: np.ndarray = None
    wheel_max_momentum_Nms: np.ndarray = None
    # Pose paths (`spacebot.path.orientation`): the tool's rotation angle from the
    # path's orientation at the plan's S(t) (M,) [rad] (None: a position path).
    orientation_error: np.ndarray = None
    # Flexible appendages (`spacebot.system.appendages`): their names, hinge
    # deflections (M, n) [rad], the base's angular velocity in W (M, 3)
    # [rad/s], and the window after the motion over which residual
    # vibration is measured [s].
    appendage_names: list = None
    appendage_deflection_rad: np.ndarray = None
    base_angular_velocity: np.ndarray = None
    residual_window_s: float = 0.0

    @property
    def _after_motion(self) -> np.ndarray:
        """The samples of the residual window after the motion."""
        end = self.plan_duration_s
        return (self.t >= end - 1e-12) & (self.t <= end + self.residual_window_s + 1e-12)

    @property
    def max_appendage_deflection_rad(self) -> list:
        """Each appendage's largest |deflection| during the motion [rad]."""
        during = self.t <= self.plan_duration_s + 1e-12
        return np.abs(self.appendage_deflection_rad[during]).max(axis=0).tolist()

    @property
    def residual_appendage_deflection_rad(self) -> list:
        """Each appendage's largest |deflection| over the residual window
        after the motion ends [rad]."""
        return np.abs(self.appendage_deflection_rad[self._after_motion]).max(
            axis=0).tolist()

    @property
    def residual_base_rate_rad_s(self) -> float:
        """The base's largest angular speed over the residual window [rad/s]."""
        return float(np.linalg.norm(self.base_angular_velocity[self._after_motion],
                                    axis=1).max())

    @property
    def sample_durations_s(self) -> np.ndarray:
        """The time (M,) [s] each log sample stands for: half the gaps to its
        neighbours (the logs are taken where the simulator stops, at the grid
        times: not equally spaced)."""
        gaps = np.diff(self.t)
        return 0.5 * (np.append(gaps, 0.0) + np.insert(gaps, 0, 0.0))

    @property
    def max_orientation_error_rad(self):
        """The largest `orientation_error` [rad] (None for a position path)."""
        if self.orientation_error is None:
            return None
        return float(np.max(self.orientation_error))

    @property
    def max_wheel_momentum_Nms(self):
        """The largest stored momentum of every wheel (nw,) [N m s] (None
        outside wheels mode)."""
        if self.wheel_momentum_Nms is None:
            return None
        return np.abs(self.wheel_momentum_Nms).max(axis=0)

    def Propellant(self) -> dict:
        """The impulse the simulated jets delivered and the propellant they
        burnt, per jet and in total (`spacebot.system.allocation.PropellantOfImpulse`)."""
        return PropellantOfImpulse(self.jet_impulse_Ns, IspOrNone(self.jet_isp_s))

    @property
    def total_impulse_Ns(self) -> float:
        """Sum over the jets of the integral of |F_j| [N s]."""
        return self.Propellant()["total_impulse_Ns"]

    @property
    def propellant_kg(self):
        """The propellant burnt [kg], or None without every jet's Isp."""
        return self.Propellant()["propellant_kg"]

    @property
    def max_base_displacement_m(self) -> float:
        return float(np.max(np.linalg.norm(self.base_position, axis=1)))

    @property
    def max_base_rotation_rad(self) -> float:
        return float(np.max(self.base_rotation))

    @property
    def max_path_error_m(self) -> float:
        return float(np.max(self.path_error))

    @property
    def max_jet_demand_over_capability(self) -> float:
        """`PeakDemand("jets")`'s ratio: <= 1, the jets never saturated."""
        return self.PeakDemand("jets").ratio

    @property
    def max_motor_demand_over_capability(self) -> float:
        """`PeakDemand("motors")`'s ratio: <= 1, the motors never saturated."""
        return self.PeakDemand("motors").ratio

    def PeakDemand(self, kind: str, where: str = "anywhere") -> "DemandPeak":
        """The largest demand over capability of the jets or the motors.

        kind: "jets" (F/hi where F > 0, F/lo where F < 0; inf for a pull on
        a one-way jet) or "motors" (|tau| over the stall torque on the
        torque-speed line at the joint's rate).  where: "anywhere", over the
        logged commands (feedforward + feedback, at the simulated rates)
        and the densely sampled feedforward (at the planned rates); "grid",
        over the feedforward at the grid points only (both sides of each),
        where the planners keep the limits.
        """
        if kind not in ("jets", "motors"):
            raise ConfigError(f"kind must be 'jets' or 'motors', got {kind!r}")
        if where not in ("anywhere", "grid"):
            raise ConfigError(f"where must be 'anywhere' or 'grid', got {where!r}")
        nj = len(self.jet_upper_N)
        ff = self.feedforward_at_grid if where == "grid" else slice(None)
        if kind == "jets":
            names = self.actuator_names[:nj]
            cases = [(self.feedforward_Tstar[ff, :nj], None, self.feedforward_t[ff])]
            if where == "anywhere":
                cases.append((self.jet_feedforward + self.jet_feedback, None, self.t))
        else:
            names = self.actuator_names[nj:]
            cases = [(self.feedforward_Tstar[ff, nj:], self.feedforward_qdot[ff],
                      self.feedforward_t[ff])]
            if where == "anywhere":
                cases.append((self.joint_torque_demand, self.qdot, self.t))
        best = DemandPeak("", 0.0, 0.0, "")
        for source, (T, qdot, t) in zip(("feedforward", "logged command"), cases):
            if kind == "jets":
                use = DemandOverCapability(T, self.jet_lower_N, self.jet_upper_N)
            else:
                cap = self.motor_capability_Nm * np.maximum(
                    0.0, 1.0 - np.abs(qdot) / self.motor_free_speed_rad_s
                )
                use = DemandOverCapability(T, -cap, cap)
            if use.size == 0:
                continue
            i, j = np.unravel_index(int(np.argmax(use)), use.shape)
            if use[i, j] > best.ratio or not best.actuator:
                if source == "feedforward":
                    at_grid = self.feedforward_at_grid[ff][i]
                    source = "feedforward " + (
                        "at a grid point" if at_grid else "inside an interval")
                best = DemandPeak(names[j], float(use[i, j]), float(t[i]), source)
        return best

    @property
    def real_time_factor(self) -> float:
        return float(self.t[-1] / self.wall_time_s)

    def Summary(self) -> dict:
        """The metrics, as plain Python (for JSON)."""
        ff = np.abs(self.jet_feedforward).max()
        fb = np.abs(self.jet_feedback).max()
        return {
            "variant": self.variant,
            "max_base_displacement_m": self.max_base_displacement_m,
            "max_base_rotation_rad": self.max_base_rotation_rad,
            "max_path_error_m": self.max_path_error_m,
            "max_jet_demand_over_capability": self.max_jet_demand_over_capability,
            "max_motor_demand_over_capability": self.max_motor_demand_over_capability,
            "peak_feedforward_jet_force_N": float(ff),
            "peak_feedback_jet_force_N": float(fb),
            "simulated_time_s": float(self.t[-1]),
            "plan_duration_s": self.plan_duration_s,
            "real_time_factor": self.real_time_factor,
            "integrator_steps": self.integrator_steps,
            "derivative_evaluations": self.derivative_evaluations,
            **self.Propellant(),
            "mode": self.mode,
            **({} if self.wheel_momentum_Nms is None else {
                "max_wheel_momentum_Nms": self.max_wheel_momentum_Nms.tolist()}),
            **({} if self.orientation_error is None else {
                "max_orientation_error_rad": self.max_orientation_error_rad}),
            **({} if not self.appendage_names else {
                "appendages": list(self.appendage_names),
                "max_appendage_deflection_rad": self.max_appendage_deflection_rad,
                "residual_appendage_deflection_rad":
                    self.residual_appendage_deflection_rad,
                "residual_window_s": self.residual_window_s,
                "residual_base_rate_rad_s": self.residual_base_rate_rad_s}),
        }
