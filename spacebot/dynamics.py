"""Path-projected dynamics: m*(S) S'' + b*(S) S'^2 = T* (the paper's eqs. 5-7).

Along a path the base is held still by the jets (v_base = 0, v'_base = 0), so
the generalized forces are Drake's floating-base inverse dynamics at
v = [0, q' S'] and v' = [0, q'' S'^2 + q' S''] (the paper's eq. 3).  Inverse
dynamics is linear in v' and, at fixed q, quadratic in v, so

    m = ID(q, v = 0, v' = [0, q'])          (the mass matrix times q')
    b = ID(q, v = [0, q'], v' = [0, q''])   (M q'' plus the Coriolis terms)

give T = m S'' + b S'^2 exactly.  The base rows (a wrench on the base) become jet
forces through the allocation, T* = [jet forces (nj), motor torques (na)].

The limits are canonical arrays (toppra style): at grid point k,

    lower[k] + lower_slope[k] S' <= m[k] S'' + b[k] S'^2 <= upper[k] + upper_slope[k] S'

with the slopes non-zero only for motors with a torque-speed line,
tau_max (1 - |q'_j S'| / free_speed).
"""

from __future__ import annotations

import dataclasses
import logging
from typing import Optional

import numpy as np
from pydrake.multibody.tree import MultibodyForces

from spacebot.errors import ConfigError
from spacebot.kinematics import (
    DEFAULT_SINGULARITY_TOLERANCE,
    PathKinematics,
    SolvePathKinematics,
)
from spacebot.model import SpaceRobot, contiguous_index
from spacebot.paths import Path
from spacebot.schema import check_positive_limit

_logger = logging.getLogger(__name__)


@dataclasses.dataclass
class PathDynamics:
    """The dynamics and limits of a path on N grid points, K = nj + na limits.

    s: grid (N,) [m or rad].  kinematics: q, q', q'' at the grid.
    m, b: (N, K), in N or N m per (m/s^2) and per (m/s)^2.
    lower, upper: (N, K) limits [N, N m]; lower_slope, upper_slope: (N, K) their
    change per unit S' (zero unless a motor has a torque-speed line).
    limit_names: (K,) the jets' then the motors' names.
    """

    s: np.ndarray
    kinematics: PathKinematics
    m: np.ndarray
    b: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    lower_slope: np.ndarray
    upper_slope: np.ndarray
    limit_names: list[str]
    num_jets: int
    system_file: str
    model_signature: str

    @property
    def num_points(self) -> int:
        return len(self.s)

    @property
    def velocity_dependent(self) -> bool:
        """True when some limit depends on S' (eq. 8)."""
        return bool(np.any(self.lower_slope) or np.any(self.upper_slope))

    @property
    def length(self) -> float:
        return float(self.s[-1] - self.s[0])

    def Tstar(self, sdot, sddot) -> np.ndarray:
        """T* (N, K) at S' (N,) and S'' (N,)."""
        sdot = np.asarray(sdot, dtype=float)
        sddot = np.asarray(sddot, dtype=float)
        return self.m * sddot[:, None] + self.b * (sdot**2)[:, None]

    def Limits(self, sdot) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper limits (N, K) at path speeds S' (N,)."""
        sdot = np.asarray(sdot, dtype=float)[:, None]
        return self.lower + self.lower_slope * sdot, self.upper + self.upper_slope * sdot

    def WithLimits(
        self,
        jet_force_N: Optional[float] = None,
        motor_torque_Nm: Optional[float] = None,
    ) -> "PathDynamics":
        """A copy with symmetric jet and/or motor limits replaced.

        A motor torque-speed line keeps its shape: its slope scales with the
        new stall torque.
        """
        check_positive_limit("limits", "jet_force_N", jet_force_N)
        check_positive_limit("limits", "motor_torque_Nm", motor_torque_Nm)
        lower, upper = self.lower.copy(), self.upper.copy()
        lower_slope, upper_slope = self.lower_slope.copy(), self.upper_slope.copy()
        nj = self.num_jets
        if jet_force_N is not None:
            lower[:, :nj], upper[:, :nj] = -jet_force_N, jet_force_N
        if motor_torque_Nm is not None:
            scale = motor_torque_Nm / upper[:, nj:]
            lower_slope[:, nj:] *= scale
            upper_slope[:, nj:] *= scale
            lower[:, nj:], upper[:, nj:] = -motor_torque_Nm, motor_torque_Nm
        return dataclasses.replace(
            self, lower=lower, upper=upper, lower_slope=lower_slope,
            upper_slope=upper_slope,
        )


def IntervalConstraints(dyn: PathDynamics) -> PathDynamics:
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
    return dataclasses.replace(
        dyn,
        m=np.hstack([dyn.m, nxt(dyn.m) + two_ds * nxt(dyn.b)]),
        b=np.hstack([dyn.b, nxt(dyn.b)]),
        lower=np.hstack([dyn.lower, nxt(dyn.lower)]),
        upper=np.hstack([dyn.upper, nxt(dyn.upper)]),
        lower_slope=np.hstack([dyn.lower_slope, nxt(dyn.lower_slope)]),
        upper_slope=np.hstack([dyn.upper_slope, nxt(dyn.upper_slope)]),
        limit_names=list(dyn.limit_names) * 2,
    )


def model_signature(robot: SpaceRobot) -> str:
    """A short text that identifies the model a plan was made for."""
    plant = robot.plant
    context = plant.CreateDefaultContext()
    masses = [
        plant.get_body(i).get_mass(context) for i in plant.GetBodyIndices(
            robot.base_body.model_instance()
        )
    ]
    parts = [robot.system_file, ",".join(f"{m:.12g}" for m in masses)]
    parts += [f"{x:.12g}" for x in robot.allocation.ravel()]
    return "|".join(parts)


def CalcPathDynamics(
    robot: SpaceRobot,
    kinematics: PathKinematics,
    jet_force_N: Optional[float] = None,
    motor_torque_Nm: Optional[float] = None,
) -> PathDynamics:
    """m*, b* and the limits of T* at the kinematics' grid points.

    jet_force_N, motor_torque_Nm: symmetric limits that replace the model's.
    """
    plant = robot.plant
    context = plant.CreateDefaultContext()
    forces = MultibodyForces(plant)
    N, na, nj = len(kinematics.s), robot.num_arm_joints, robot.num_jets
    nq, nv = plant.num_positions(), plant.num_velocities()
    arm = robot.arm_v_indices
    # One state vector x = [q; v] per call; the base stays at the identity pose.
    x_m = np.concatenate([robot.FullPositions(np.zeros(na)), np.zeros(nv)])
    x_b = x_m.copy()
    vdot_m = np.zeros(nv)
    vdot_b = np.zeros(nv)
    q_at = contiguous_index(robot.arm_q_indices)
    v_at = contiguous_index(nq + arm)
    arm_at = contiguous_index(arm)
    tau_m = np.empty((N, nv))
    tau_b = np.empty((N, nv))
    q, dq, ddq = kinematics.q, kinematics.dq, kinematics.ddq
    SetState = plant.SetPositionsAndVelocities
    InverseDynamics = plant.CalcInverseDynamics
    for k in range(N):
        x_m[q_at] = q[k]
        vdot_m[arm_at] = dq[k]
        SetState(context, x_m)
        tau_m[k] = InverseDynamics(context, vdot_m, forces)
        x_b[q_at] = q[k]
        x_b[v_at] = dq[k]
        vdot_b[arm_at] = ddq[k]
        SetState(context, x_b)
        tau_b[k] = InverseDynamics(context, vdot_b, forces)
    m = np.empty((N, nj + na))
    b = np.empty((N, nj + na))
    base = slice(robot.base_v_start, robot.base_v_start + 6)
    pinv = robot.allocation_pseudo_inverse
    for out, tau in ((m, tau_m), (b, tau_b)):
        # Base rows (N, 6) -> wrench about Bcm in B (6, N) -> jet forces.
        wrench = robot.BaseWrenchAboutCm(tau[:, base].T, np.eye(3))
        out[:, :nj] = (pinv @ wrench).T
        out[:, nj:] = tau[:, arm]
    for name, value in (("jet_force_N", jet_force_N), ("motor_torque_Nm", motor_torque_Nm)):
        check_positive_limit("limits", name, value)
    jet_lo = robot.jet_min_N if jet_force_N is None else np.full(nj, -jet_force_N)
    jet_hi = robot.jet_max_N if jet_force_N is None else np.full(nj, jet_force_N)
    tau_max = (
        robot.motor_max_Nm if motor_torque_Nm is None else np.full(na, motor_torque_Nm)
    )
    lower = np.tile(np.concatenate([jet_lo, -tau_max]), (N, 1))
    upper = np.tile(np.concatenate([jet_hi, tau_max]), (N, 1))
    lower_slope = np.zeros((N, nj + na))
    upper_slope = np.zeros((N, nj + na))
    slope = tau_max / robot.motor_free_speed_rad_s * np.abs(kinematics.dq)
    upper_slope[:, nj:] = -slope
    lower_slope[:, nj:] = slope
    return PathDynamics(
        s=kinematics.s,
        kinematics=kinematics,
        m=m,
        b=b,
        lower=lower,
        upper=upper,
        lower_slope=lower_slope,
        upper_slope=upper_slope,
        limit_names=robot.limit_names,
        num_jets=nj,
        system_file=robot.system_file,
        model_signature=model_signature(robot),
    )


def uniform_grid(length: float, num_points: int) -> np.ndarray:
    """N uniform grid points on [0, length]."""
    if not (isinstance(num_points, (int, np.integer)) and num_points >= 2):
        raise ConfigError(f"grid points must be an integer >= 2, got {num_points!r}")
    return np.linspace(0.0, length, int(num_points))


def MakePathDynamics(
    robot: SpaceRobot,
    path: Path,
    num_points: int = 1000,
    elbow_sign: int = 1,
    jet_force_N: Optional[float] = None,
    motor_torque_Nm: Optional[float] = None,
    singularity_tolerance: float = DEFAULT_SINGULARITY_TOLERANCE,
) -> PathDynamics:
    """Kinematics and dynamics of a path on a uniform grid of num_points."""
    s = uniform_grid(path.length, num_points)
    kinematics = SolvePathKinematics(robot, path, s, elbow_sign, singularity_tolerance)
    return CalcPathDynamics(robot, kinematics, jet_force_N, motor_torque_Nm)
