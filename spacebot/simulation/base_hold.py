"""The PD base hold through the jets: the attitude and position controllers
of the simulation's variants (`spacebot.simulation.run`).

The law: a wrench about the base centre of mass, in B,

    M_B = -Kp_rot R^T theta - Kd_rot R^T w,
    F_B = R^T (-kp (p_WBcm - p_WBcm0) - kd v_WBcm),

theta the rotation vector of R_WB R_WB0^T (the attitude error in W), w the
base's angular velocity, p_WBcm and v_WBcm its centre of mass's position and
velocity in W, allocated to the jets (`FeedbackAllocation`).

`AddBaseHold` adds the continuous form: this law linearised about the held
pose X_WB0, wrench = D (x - x0) with D its exact Jacobian there
(`LinearBaseHoldGain`), in one Drake `AffineSystem` (C++), the jets'
pseudo-inverse folded into it when every working jet is two-way; with
one-way jets the allocation (non-negative least squares) stays a small
Python system at every integrator stage.  The base of a held plan moves
by millimetres and milliradians, where the linear law is the rigid-body one
to first order in the base's rotation (the two wrenches differ by 1e-3 of
themselves at 1 mrad).  In Python, the rigid-body law cost 60 us an
evaluation of the diagram (the callback at every integrator stage), more than
the rest of the diagram.  `BaseHoldController` keeps that law exactly
(attitude_law "rigid-body"); `SampledBaseHoldController` runs it as a flight
computer does, every control period, where its cost does not matter.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import LeafSystem
from pydrake.systems.primitives import AffineSystem

from spacebot.simulation.jets import FeedbackAllocation
from spacebot.system.model import SpaceRobot


class BaseHoldController(LeafSystem):
    """PD on the base pose: wrench about the base centre of mass -> jet commands.

    Input ``state`` (plant state); output ``jet_commands`` (nj) [N].
    The error is taken against the base's initial pose X_WB0.

    The base's pose and velocity are read straight from its floating joint's
    state (quaternion wxyz and p_WBo; w_WB_W and v_WBo_W), in NumPy: no plant
    context is touched in the loop (`CalcBaseHoldWrench` is the same law
    through the plant, for the cross-check).
    """

    def __init__(self, robot: SpaceRobot, kp_rot, kd_rot, kp_pos, kd_pos, X_WB0,
                 jets=None):
        super().__init__()
        self._robot = robot
        self._gains = (np.asarray(kp_rot), np.asarray(kd_rot), kp_pos, kd_pos)
        self._R_WB0 = X_WB0.rotation()
        self._R_B0W = X_WB0.rotation().inverse().matrix()
        self._p_WBcm0 = X_WB0.multiply(robot.p_BBcm_B)
        nq = robot.plant.num_positions()
        self._q_at = robot.base_q_start
        self._v_at = nq + robot.base_v_start
        self._allocate = FeedbackAllocation(robot.jets if jets is None else jets)
        # Floats for `_fast_wrench`.
        self._c_B = tuple(float(c) for c in robot.p_BBcm_B)
        self._p0 = tuple(float(c) for c in self._p_WBcm0)
        self._kp_rot = tuple(float(k) for k in np.broadcast_to(self._gains[0], 3))
        self._kd_rot = tuple(float(k) for k in np.broadcast_to(self._gains[1], 3))
        self._rotated = not np.array_equal(self._R_B0W, np.eye(3))
        nx = robot.plant.num_multibody_states()
        self._state = self.DeclareVectorInputPort("state", nx)
        self._DeclareOutput()

    def _DeclareOutput(self):
        self.DeclareVectorOutputPort("jet_commands", self._robot.num_jets, self._calc)

    def _calc(self, context, output):
        output.SetFromVector(self._allocate(self._fast_wrench(self._state.Eval(context))))

    def _fast_wrench(self, x) -> np.ndarray:
        """`_wrench` of `_measure`(x) (6,), in float arithmetic: the callback
        runs at every integrator stage (attitude_law "rigid-body"), and
        NumPy's per-call cost on 3-vectors was most of it (the same numbers
        to rounding; the cross-check is `CalcBaseHoldWrench`)."""
        i, j = self._q_at, self._v_at
        qw, qx, qy, qz, px, py, pz = x[i : i + 7].tolist()
        wx, wy, wz, vx, vy, vz = x[j : j + 6].tolist()
        n = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        qw, qx, qy, qz = qw * n, qx * n, qy * n, qz * n
        r00, r01, r02 = 1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), \
            2 * (qx * qz + qw * qy)
        r10, r11, r12 = 2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), \
            2 * (qy * qz - qw * qx)
        r20, r21, r22 = 2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), \
            1 - 2 * (qx * qx + qy * qy)
        R = ((r00, r01, r02), (r10, r11, r12), (r20, r21, r22))
        cx, cy, cz = self._c_B
        # p_BoBcm_W = R c; v_WBcm = v + w x p_BoBcm_W.
        bx = r00 * cx + r01 * cy + r02 * cz
        by = r10 * cx + r11 * cy + r12 * cz
        bz = r20 * cx + r21 * cy + r22 * cz
        ux, uy, uz = vx + wy * bz - wz * by, vy + wz * bx - wx * bz, vz + wx * by - wy * bx
        if self._rotated:
            tx, ty, tz = _rotation_vector(np.array(R) @ self._R_B0W).tolist()
        else:
            # _rotation_vector(R) in floats, for the small angles of a held base.
            k0, k1, k2 = 0.5 * (r21 - r12), 0.5 * (r02 - r20), 0.5 * (r10 - r01)
            sin = math.sqrt(k0 * k0 + k1 * k1 + k2 * k2)
            cos = 0.5 * (r00 + r11 + r22 - 1.0)
            if sin > 1e-6 or cos > 0:
                angle = math.atan2(sin, cos)
                f = angle / sin if sin > 1e-12 else 1.0 + angle * angle / 6.0
                tx, ty, tz = f * k0, f * k1, f * k2
            else:
                tx, ty, tz = _rotation_vector(np.array(R)).tolist()
        kr0, kr1, kr2 = self._kp_rot
        kd0, kd1, kd2 = self._kd_rot
        kp, kd = self._gains[2], self._gains[3]
        ex, ey, ez = px + bx - self._p0[0], py + by - self._p0[1], pz + bz - self._p0[2]
        fx, fy, fz = -kp * ex - kd * ux, -kp * ey - kd * uy, -kp * ez - kd * uz
        # M_B = -kp_rot (R^T theta) - kd_rot (R^T w);  F_B = R^T f.
        return np.array([
            -kr0 * (r00 * tx + r10 * ty + r20 * tz) - kd0 * (r00 * wx + r10 * wy
                                                             + r20 * wz),
            -kr1 * (r01 * tx + r11 * ty + r21 * tz) - kd1 * (r01 * wx + r11 * wy
                                                             + r21 * wz),
            -kr2 * (r02 * tx + r12 * ty + r22 * tz) - kd2 * (r02 * wx + r12 * wy
                                                             + r22 * wz),
            r00 * fx + r10 * fy + r20 * fz,
            r01 * fx + r11 * fy + r21 * fz,
            r02 * fx + r12 * fy + r22 * fz,
        ])

    def _measure(self, x):
        """(R_WB, theta_W, w_W, p_WBcm, v_WBcm) of plant state x, in float
        arithmetic (with the rigid-body law, a callback at every integrator
        stage: NumPy's per-call cost on 3-vectors is most of it)."""
        i, j = self._q_at, self._v_at
        R_WB = _rotation_from_quaternion(x[i : i + 4])
        p_WBo, w_W, v_WBo = x[i + 4 : i + 7], x[j : j + 3], x[j + 3 : j + 6]
        p_BoBcm_W = R_WB @ self._robot.p_BBcm_B
        theta_W = _rotation_vector(R_WB @ self._R_B0W)
        v_WBcm = v_WBo + _cross(w_W, p_BoBcm_W)
        return R_WB, theta_W, w_W, p_WBo + p_BoBcm_W, v_WBcm

    def _wrench(self, R_WB, theta_W, w_W, p_WBcm, v_WBcm):
        kp_rot, kd_rot, kp_pos, kd_pos = self._gains
        R_BW = R_WB.T
        M_B = -kp_rot * (R_BW @ theta_W) - kd_rot * (R_BW @ w_W)
        F_B = R_BW @ (-kp_pos * (p_WBcm - self._p_WBcm0) - kd_pos * v_WBcm)
        return np.concatenate([M_B, F_B])

    def CalcBaseHoldWrench(self, x: np.ndarray) -> np.ndarray:
        """The same wrench [M; F] about Bcm in B (6,) at plant state x, through
        the plant's kinematics and Drake's AngleAxis (slow; for tests)."""
        robot, plant = self._robot, self._robot.plant
        context = plant.CreateDefaultContext()
        plant.SetPositionsAndVelocities(context, x)
        X_WB = plant.EvalBodyPoseInWorld(context, robot.base_body)
        V_WB = plant.EvalBodySpatialVelocityInWorld(context, robot.base_body)
        R_WB = X_WB.rotation()
        error = (R_WB.multiply(self._R_WB0.inverse())).ToAngleAxis()
        v_WBcm = V_WB.Shift(R_WB.multiply(robot.p_BBcm_B)).translational()
        return self._wrench(
            R_WB.matrix(), error.axis() * error.angle(), V_WB.rotational(),
            X_WB.multiply(robot.p_BBcm_B), v_WBcm,
        )


class SampledBaseHoldController(BaseHoldController):
    """The base hold of `BaseHoldController` as a flight computer runs it:
    every period [s] it measures the base's attitude error, position, angular
    rate and velocity (12 numbers), adds seeded Gaussian noise of standard
    deviations noise (12,), and commands the wrench of the measurement taken
    delay_steps periods before, held until the next period (a zero-order
    hold).  The attitude it uses to express the wrench in B is the measured
    one, exp(theta) R_WB0.  Noise sample k belongs to the period starting at
    k period, so a run is the same whatever the integrator does.
    """

    def __init__(self, robot, kp_rot, kd_rot, kp_pos, kd_pos, X_WB0, jets=None, *,
                 period: float, delay_steps: int = 0, noise=np.zeros(12),
                 duration: float = 0.0, seed: int = 0):
        self._period = float(period)
        self._delay_steps = int(delay_steps)
        self._nj = robot.num_jets
        ticks = int(math.ceil(duration / period)) + 2
        sigma = np.asarray(noise, dtype=float)
        self._noise = (np.random.default_rng(seed + 2).normal(size=(ticks, 12)) * sigma
                       if np.any(sigma) else np.zeros((ticks, 12)))
        super().__init__(robot, kp_rot, kd_rot, kp_pos, kd_pos, X_WB0, jets)

    def _DeclareOutput(self):
        size = self._nj + 12 * self._delay_steps
        self._xd = self.DeclareDiscreteState(np.zeros(size))
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
        self.DeclareVectorOutputPort("jet_commands", self._nj, self._held,
                                     prerequisites_of_calc={self.xd_ticket()})

    def _held(self, context, output):
        output.SetFromVector(context.get_discrete_state(self._xd).value()[: self._nj])

    def _update(self, context, discrete_state):
        _, theta_W, w_W, p_WBcm, v_WBcm = self._measure(self._state.Eval(context))
        tick = min(int(round(context.get_time() / self._period)), len(self._noise) - 1)
        measured = np.concatenate([theta_W, p_WBcm - self._p_WBcm0, w_W, v_WBcm])
        measured += self._noise[tick]
        old = context.get_discrete_state(self._xd).value()
        fifo = np.concatenate([old[self._nj :], measured])
        used, fifo = fifo[:12], fifo[12:]
        theta, p, w, v = used[:3], used[3:6], used[6:9], used[9:]
        R_WB = _rotation_from_vector(theta) @ self._R_WB0.matrix()
        forces = self._allocate(self._wrench(R_WB, theta, w, p + self._p_WBcm0, v))
        discrete_state.get_mutable_vector(self._xd).SetFromVector(
            np.concatenate([forces, fifo]))


def _rotation_from_vector(theta: np.ndarray) -> np.ndarray:
    """R (3x3) of the rotation vector theta (3,) [rad] (Rodrigues' formula;
    the inverse of `_rotation_vector`)."""
    x, y, z = theta.tolist()
    angle = math.sqrt(x * x + y * y + z * z)
    if angle == 0.0:
        return np.eye(3)
    x, y, z = x / angle, y / angle, z / angle
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b of two 3-vectors (np.cross costs ~10x more at this size)."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def _rotation_from_quaternion(wxyz: np.ndarray) -> np.ndarray:
    """R (3x3) of a quaternion [w, x, y, z] (normalized here)."""
    w, x, y, z = wxyz.tolist()
    n = 1.0 / math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w * n, x * n, y * n, z * n
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def _rotation_vector(R: np.ndarray) -> np.ndarray:
    """The axis times the angle (3,) [rad] of a rotation R (3x3), angle in
    [0, pi): from the skew part, exact to rounding for the small errors of
    a held base, and through the symmetric part near pi."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R.tolist()
    k0, k1, k2 = 0.5 * (r21 - r12), 0.5 * (r02 - r20), 0.5 * (r10 - r01)
    s = math.sqrt(k0 * k0 + k1 * k1 + k2 * k2)
    c = 0.5 * (r00 + r11 + r22 - 1.0)
    angle = math.atan2(s, c)
    if s > 1e-6 or c > 0:
        # angle / sin(angle), with its series near zero.
        factor = angle / s if s > 1e-12 else 1.0 + angle * angle / 6.0
        return np.array([factor * k0, factor * k1, factor * k2])
    skew = np.array([k0, k1, k2])
    # Near pi: the axis from the largest column of R + I.
    B = R + np.eye(3)
    axis = B[:, int(np.argmax(np.diag(B)))]
    axis = axis if axis @ skew >= 0 else -axis
    return angle * axis / np.linalg.norm(axis)


ATTITUDE_LAWS = ("linear", "rigid-body")
"""The continuous base hold's law (`SimulationOptions.attitude_law`)."""


def LinearBaseHoldGain(robot: SpaceRobot, kp_rot, kd_rot, kp_pos, kd_pos, X_WB0
                       ) -> tuple[np.ndarray, np.ndarray]:
    """(D (6, nx), x0 (nx,)): the Jacobian D of the base hold's wrench [M; F]
    (the module's law, `BaseHoldController`) with respect to the plant state
    at the held state x0 (base at X_WB0, at rest; the arm does not enter),
    in closed form.

    With R_WB = exp([theta]x) R0 and the base quaternion q = delta (x) q0,
    theta = 2 vec(q (x) q0*) to first order (normalising q changes nothing
    there), so dtheta = 2 (-v0 dw + (w0 I + [v0]x) dv) for q0 = (w0, v0).
    The terms of dR^T multiply errors that vanish at x0, so
    dM = -Kp_rot R0^T dtheta - Kd_rot R0^T dw_W and, with c = R0 p_BoBcm_B,
    dF = R0^T (-kp (dp_WBo - [c]x dtheta) - kd (dv_WBo - [c]x dw_W)).
    The base quaternion in the state must have q0's sign (w0 >= 0).
    """
    plant = robot.plant
    nq, nx = plant.num_positions(), plant.num_multibody_states()
    R0 = X_WB0.rotation().matrix()
    quaternion = X_WB0.rotation().ToQuaternion()
    w0, v0 = quaternion.w(), np.array([quaternion.x(), quaternion.y(), quaternion.z()])
    dtheta_dq = 2.0 * np.column_stack([-v0, w0 * np.eye(3) + _skew(v0)])  # (3, 4)
    c = R0 @ robot.p_BBcm_B
    Kr = np.diag(np.broadcast_to(kp_rot, 3)) @ R0.T
    Kw = np.diag(np.broadcast_to(kd_rot, 3)) @ R0.T
    D = np.zeros((6, nx))
    i, j = robot.base_q_start, nq + robot.base_v_start
    D[:3, i : i + 4] = -Kr @ dtheta_dq
    D[:3, j : j + 3] = -Kw
    D[3:, i : i + 4] = kp_pos * R0.T @ _skew(c) @ dtheta_dq
    D[3:, i + 4 : i + 7] = -kp_pos * R0.T
    D[3:, j : j + 3] = kd_pos * R0.T @ _skew(c)
    D[3:, j + 3 : j + 6] = -kd_pos * R0.T
    x0 = np.zeros(nx)
    x0[i : i + 4] = [w0, *v0]
    x0[i + 4 : i + 7] = X_WB0.translation()
    return D, x0


def _skew(a: np.ndarray) -> np.ndarray:
    """[a]x (3x3): [a]x b = a x b."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


class _AllocateWrench(LeafSystem):
    """Input ``wrench`` [M; F] (6) -> output ``jet_commands`` (nj) [N] by
    `FeedbackAllocation` (non-negative least squares for one-way jets)."""

    def __init__(self, allocation: FeedbackAllocation, num_jets: int):
        super().__init__()
        self._allocate = allocation
        self._wrench = self.DeclareVectorInputPort("wrench", 6)
        self.DeclareVectorOutputPort("jet_commands", num_jets, self._calc)

    def _calc(self, context, output):
        output.SetFromVector(self._allocate(self._wrench.Eval(context)))


def AddBaseHold(builder, plant, gains: tuple, law: str = "linear"):
    """Adds the continuous base hold of gains (robot, Kp_rot, Kd_rot, kp, kd,
    X_WB0, jets) on the plant's state and returns its jet-command output
    port: law "linear" (`LinearBaseHoldGain` in an AffineSystem; two-way jets'
    pseudo-inverse folded into it, else `_AllocateWrench`) or "rigid-body"
    (`BaseHoldController`)."""
    if law == "rigid-body":
        controller = builder.AddSystem(BaseHoldController(*gains))
        builder.Connect(plant.get_state_output_port(), controller.get_input_port())
        return controller.get_output_port()
    jets = gains[6]
    D, x0 = LinearBaseHoldGain(*gains[:6])
    allocation = FeedbackAllocation(jets)
    linear = allocation.linear_map
    # u = L D (x - x0): an AffineSystem without state (Drake's C++).
    gain = D if linear is None else linear @ D
    nx = D.shape[1]
    affine = builder.AddSystem(AffineSystem(
        np.zeros((0, 0)), np.zeros((0, nx)), np.zeros(0), np.zeros((len(gain), 0)),
        gain, -gain @ x0))
    builder.Connect(plant.get_state_output_port(), affine.get_input_port())
    if linear is not None:
        return affine.get_output_port()
    allocate = builder.AddSystem(_AllocateWrench(allocation, jets.num_jets))
    builder.Connect(affine.get_output_port(), allocate.get_input_port())
    return allocate.get_output_port()


def MakeSampledBaseHold(gains: tuple, options, duration: float):
    """The `SampledBaseHoldController` of gains and the simulation options
    (control period, sensor delay and noise, seed) for duration [s]."""
    period = options.control_period_s
    noise = np.repeat([options.attitude_noise_rad, options.position_noise_m,
                       options.rate_noise_rad_s, options.velocity_noise_m_s], 3)
    return SampledBaseHoldController(
        *gains, period=period, delay_steps=int(round(options.sensor_delay_s / period)),
        noise=noise, duration=duration, seed=options.seed)
