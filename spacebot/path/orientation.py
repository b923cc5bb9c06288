"""End-effector orientation profiles along a path, and pose paths.

A pose path gives the end effector's position p_BE(S) (a `spacebot.path.curves`
path: S is the tip's arc length [m], |p'| = 1) and its orientation R_BE(S),
with the orientation's rate and acceleration per unit S:

    R'(S) = [w(S)]x R(S),    w' = dw/dS,

w in B [rad/m] (for a pure rotation, [rad/rad]).  Three profiles:

- fixed: one key, w = 0.
- slerp: great arcs on SO(3) between consecutive keys, R = R_k exp([a_k]x u)
  with a_k = log(R_k^T R_k+1) and u the fraction of the segment: w = R_k a_k /
  dS_k is constant on each segment.  Where it would jump at a key (a corner,
  which the arm cannot follow at S' > 0) the keys are refused: two keys, or
  keys along one great arc at a steady rate.
- spline: a C2 spline on SO(3) through the keys, the normalised C2 cubic
  spline c(S) through the (sign-aligned) key quaternions: q = c / |c|.  With
  r = |c|,  q' = (c' - q (q.c')) / r  and  q'' = (c'' - 2 q' r' - q r'') / r,
  r' = q.c',  r'' = q'.c' + q.c''.  The angular rate of a unit quaternion is
  w = 2 vec(q' q*) and its derivative w' = 2 vec(q'' q*) (the other term,
  2 q' q'*, is the real number 2 |q'|^2).  Both are exact.

A pure rotation (`path: {point: ...}`) holds the tip still; S is then the
rotation angle [rad] (slerp only: each great arc's angle is its length in S).

Quaternions are [w, x, y, z] arrays (Drake's order), R = R(q) maps E to B.
"""

from __future__ import annotations

import numpy as np
from pydrake.math import RollPitchYaw, RotationMatrix
from scipy.interpolate import CubicSpline

from spacebot.config.task import OrientationConfig, OrientationKeyConfig
from spacebot.core.errors import ConfigError
from spacebot.path.curves import Path, PathPoints
from spacebot.path.rotations import (
    QuaternionConjugate,
    QuaternionProduct,
    RotationFromQuaternion,
    RotationVector,
)

UNIT_TOLERANCE = 1e-6
"""How far from 1 a key quaternion's norm, and how far from orthonormal a key
rotation matrix (max |R^T R - I|), may be [-]: YAML keys typed with six or
more digits pass, anything else is not a rotation."""

REDUNDANCY_OBJECTIVES = ("posture", "reaction")

CORNER_TOLERANCE = 1e-9
"""The largest jump of slerp's rate at a key, relative to 1 + |w| [-]: keys
on one great arc at a steady rate pass; any other jump is a corner."""


def QuaternionOfKey(key: OrientationKeyConfig, where: str, at: str = "") -> np.ndarray:
    """The unit quaternion of one key, checked to be a rotation; at: where
    on the path the key is (for messages, e.g. " (the key at S = 0.5 m)")."""
    given = [name for name in ("quaternion_wxyz", "rotation_matrix", "rpy_rad")
             if getattr(key, name) is not None]
    if len(given) != 1:
        raise ConfigError(
            f"{where} must give exactly one of quaternion_wxyz, rotation_matrix, "
            f"rpy_rad; got {given or 'none'}")
    if key.quaternion_wxyz is not None:
        q = np.asarray(key.quaternion_wxyz, dtype=float)
        if q.shape != (4,) or not np.all(np.isfinite(q)):
            raise ConfigError(f"{where}.quaternion_wxyz must be 4 finite numbers, got "
                              f"{key.quaternion_wxyz!r}")
        norm = float(np.linalg.norm(q))
        if abs(norm - 1.0) > UNIT_TOLERANCE:
            raise ConfigError(
                f"{where}.quaternion_wxyz {q.tolist()}{at} is not a rotation: its norm is "
                f"{norm:.9g}, not 1 (within {UNIT_TOLERANCE:g})")
        return q / norm
    if key.rotation_matrix is not None:
        R = np.asarray(key.rotation_matrix, dtype=float)
        if R.shape != (3, 3) or not np.all(np.isfinite(R)):
            raise ConfigError(f"{where}.rotation_matrix must be 3 rows of 3 finite "
                              f"numbers, got {key.rotation_matrix!r}")
        error = float(np.max(np.abs(R.T @ R - np.eye(3))))
        if error > UNIT_TOLERANCE or np.linalg.det(R) < 0:
            raise ConfigError(
                f"{where}.rotation_matrix {R.tolist()}{at} is not a rotation: "
                f"max |R^T R - I| = {error:.3g} (at most {UNIT_TOLERANCE:g}), det = "
                f"{np.linalg.det(R):.6g} (must be +1)")
        # The nearest rotation (polar factor) removes the typed digits' error.
        U, _, Vt = np.linalg.svd(R)
        return RotationMatrix(U @ Vt).ToQuaternion().wxyz()
    rpy = np.asarray(key.rpy_rad, dtype=float)
    if rpy.shape != (3,) or not np.all(np.isfinite(rpy)):
        raise ConfigError(f"{where}.rpy_rad must be 3 finite numbers, got "
                          f"{key.rpy_rad!r}")
    return RollPitchYaw(rpy).ToQuaternion().wxyz()


class OrientationProfile:
    """R_BE(S) on [0, length]: `Evaluate(s)` -> (R (N, 3, 3), w (N, 3),
    dw (N, 3)), w = the rotation's rate per unit S in B [rad/m], dw its
    derivative [rad/m^2] (see the module docstring)."""

    kind: str
    length: float
    s_keys: np.ndarray

    def Evaluate(self, s):  # pragma: no cover - abstract
        raise NotImplementedError


class FixedOrientation(OrientationProfile):
    """One orientation all along."""

    kind = "fixed"

    def __init__(self, q: np.ndarray, length: float):
        self.q = np.asarray(q, dtype=float)
        self.length = float(length)
        self.s_keys = np.array([0.0])

    def Evaluate(self, s):
        s = np.atleast_1d(np.asarray(s, dtype=float))
        R = np.broadcast_to(RotationFromQuaternion(self.q), (len(s), 3, 3)).copy()
        return R, np.zeros((len(s), 3)), np.zeros((len(s), 3))


class SlerpOrientation(OrientationProfile):
    """Great arcs between key quaternions q (K, 4) at S = s_keys (K,)."""

    kind = "slerp"

    def __init__(self, q: np.ndarray, s_keys: np.ndarray):
        self.q, self.s_keys = np.asarray(q, dtype=float), np.asarray(s_keys, dtype=float)
        self.length = float(self.s_keys[-1])
        R = RotationFromQuaternion(self.q)
        self._R = R
        # a_k in E_k (body of key k) and its image R_k a_k in B.
        self._a = RotationVector(np.einsum("kji,kjl->kil", R[:-1], R[1:]))
        self._w = np.einsum("kij,kj->ki", R[:-1], self._a) / np.diff(self.s_keys)[:, None]
        # A rate that jumps at a key is a corner: the joints' rates would jump
        # there, which no finite force does at S' > 0.
        jump = np.linalg.norm(np.diff(self._w, axis=0), axis=1)
        corners = np.flatnonzero(jump > CORNER_TOLERANCE * (1.0 + np.linalg.norm(
            self._w[1:], axis=1)))
        if corners.size:
            k = int(corners[0]) + 1
            raise ConfigError(
                f"orientation.keys[{k}] (the key at S = {self.s_keys[k]:.6g}): slerp "
                f"turns a corner there (its rate jumps by {jump[k - 1]:.3g} rad per "
                "unit S), which the arm cannot follow without stopping; use "
                "interpolation: spline (C2 through the keys), or keys on one great arc")

    def Evaluate(self, s):
        s = np.atleast_1d(np.asarray(s, dtype=float))
        k = np.clip(np.searchsorted(self.s_keys, s, side="right") - 1, 0,
                    len(self.s_keys) - 2)
        u = (s - self.s_keys[k]) / (self.s_keys[k + 1] - self.s_keys[k])
        step = RotationMatrixExp(self._a[k] * u[:, None])
        R = np.einsum("nij,njk->nik", self._R[k], step)
        return R, self._w[k].copy(), np.zeros((len(s), 3))


def RotationMatrixExp(r: np.ndarray) -> np.ndarray:
    """exp([r]x) (N, 3, 3) of rotation vectors r (N, 3) [rad] (Rodrigues)."""
    r = np.asarray(r, dtype=float)
    theta = np.linalg.norm(r, axis=-1)
    half = theta / 2.0
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(theta < 1e-8, 0.5 - theta**2 / 48.0, np.sin(half) / theta)
    q = np.concatenate([np.cos(half)[..., None], r * scale[..., None]], axis=-1)
    return RotationFromQuaternion(q)


class SplineOrientation(OrientationProfile):
    """The normalised C2 cubic spline through key quaternions q (K, 4) at
    S = s_keys (K,) (signs aligned so neighbours have q_k . q_k+1 >= 0;
    not-a-knot ends, natural for two or three keys, as `SplinePath`)."""

    kind = "spline"

    def __init__(self, q: np.ndarray, s_keys: np.ndarray):
        q = np.array(q, dtype=float)
        for k in range(1, len(q)):
            if q[k] @ q[k - 1] < 0:
                q[k] = -q[k]
        self.q, self.s_keys = q, np.asarray(s_keys, dtype=float)
        self.length = float(self.s_keys[-1])
        bc = "natural" if len(q) <= 3 else "not-a-knot"
        self._c = CubicSpline(self.s_keys, q, bc_type=bc)
        self._dc, self._ddc = self._c.derivative(1), self._c.derivative(2)

    def Evaluate(self, s):
        s = np.atleast_1d(np.asarray(s, dtype=float))
        c, dc, ddc = self._c(s), self._dc(s), self._ddc(s)
        r = np.linalg.norm(c, axis=1)
        if np.any(r < 1e-3):
            k = int(np.argmin(r))
            raise ConfigError(f"the orientation spline passes near zero at S = "
                              f"{s[k]:.6g}: give keys closer together")
        q = c / r[:, None]
        dr = np.sum(q * dc, axis=1)
        dq = (dc - q * dr[:, None]) / r[:, None]
        ddr = np.sum(dq * dc, axis=1) + np.sum(q * ddc, axis=1)
        ddq = (ddc - 2 * dq * dr[:, None] - q * ddr[:, None]) / r[:, None]
        w = 2.0 * QuaternionProduct(dq, QuaternionConjugate(q))[:, 1:]
        dw = 2.0 * QuaternionProduct(ddq, QuaternionConjugate(q))[:, 1:]
        return RotationFromQuaternion(q), w, dw


class PosePath(Path):
    """A pose path: position (a task-space `Path`, or a fixed point for a pure
    rotation) and an `OrientationProfile` on the same S.

    `Evaluate` gives the position part (as every task-space path; `Project`
    measures the tip's distance from it); `EvaluateOrientation` the rotation.
    redundancy ("posture", "reaction" or None) and nominal_posture (na,)
    [rad] say how a redundant arm resolves its extra joint along the path
    (`spacebot.kinematics.pose`).
    """

    space = "task"

    def __init__(self, position: "Path | np.ndarray", orientation: OrientationProfile,
                 redundancy: str | None = None, nominal_posture=None):
        if isinstance(position, Path):
            self.position, self.point = position, None
        else:
            self.position, self.point = None, np.asarray(position, dtype=float)
        self.orientation = orientation
        self.length = float(orientation.length)
        if redundancy not in (None,) + REDUNDANCY_OBJECTIVES:
            raise ConfigError(f"redundancy must be 'posture' or 'reaction', got "
                              f"{redundancy!r}")
        self.redundancy = redundancy
        self.nominal_posture = (None if nominal_posture is None or len(nominal_posture) == 0
                                else np.asarray(nominal_posture, dtype=float))
        self.resolutions: dict = {}  # the arm's resolution of this path, per robot

    @property
    def pure_rotation(self) -> bool:
        """True when the tip stays at one point (S is the rotation angle)."""
        return self.position is None

    def _evaluate(self, s):
        if self.position is not None:
            e = self.position.Evaluate(s)
            return e.p, e.dp, e.ddp
        p = np.broadcast_to(self.point, (len(s), 3)).copy()
        return p, np.zeros_like(p), np.zeros_like(p)

    def EvaluateOrientation(self, s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """R_BE (N, 3, 3), w (N, 3) [rad per unit S] and w' (N, 3) at S (N,)."""
        s = self.CheckedCoordinates(s)
        return self.orientation.Evaluate(np.clip(s, 0.0, self.length))

    def CheckedCoordinates(self, s) -> np.ndarray:
        """S (N,) as floats; ConfigError (from `Evaluate`) outside [0, length]."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        if np.any(s < -1e-12) or np.any(s > self.length * (1 + 1e-12) + 1e-12):
            self.Evaluate(s)  # raises, naming the range
        return s

    def EvaluatePose(self, s) -> tuple[PathPoints, tuple]:
        """(position `PathPoints`, (R, w, w')) at S (N,)."""
        return self.Evaluate(s), self.EvaluateOrientation(s)


def MakeOrientation(config: OrientationConfig, length: float | None,
                    where: str = "orientation") -> OrientationProfile:
    """The profile of a task's ``orientation:`` on a position path of this
    length [m]; length None: a pure rotation (slerp; S is the angle)."""
    kind = config.interpolation
    if kind not in ("fixed", "slerp", "spline"):
        raise ConfigError(f"{where}.interpolation must be 'fixed', 'slerp' or 'spline', "
                          f"got {kind!r}")
    keys = config.keys
    wanted = 1 if kind == "fixed" else 2
    if len(keys) < wanted or (kind == "fixed" and len(keys) != 1):
        raise ConfigError(f"{where}: {kind} needs {'exactly one key' if kind == 'fixed' else 'at least 2 keys'}, got {len(keys)}")  # noqa: E501
    if length is None:
        if kind != "slerp":
            raise ConfigError(f"{where}: a pure rotation (path.point) needs "
                              f"interpolation: slerp (S is its angle), got {kind!r}")
        if config.at:
            raise ConfigError(f"{where}.at: not for a pure rotation (the keys sit at "
                              "their cumulative angle)")
    if config.at and len(config.at) != len(keys):
        raise ConfigError(f"{where}.at has {len(config.at)} fractions for "
                          f"{len(keys)} keys")
    at = (np.asarray(config.at, dtype=float) if config.at
          else np.linspace(0.0, 1.0, len(keys)))
    if len(keys) > 1 and length is not None and not (
            at[0] == 0.0 and at[-1] == 1.0 and np.all(np.diff(at) > 0)):
        raise ConfigError(f"{where}.at must rise from 0 to 1, got {at.tolist()}")
    q = []
    for i, key in enumerate(keys):
        s_text = ("" if length is None else f" (the key at S = {at[i] * length:.6g} m)"
                  if len(keys) > 1 else " (the key all along S)")
        q.append(QuaternionOfKey(key, f"{where}.keys[{i}]", s_text))
    q = np.array(q)
    if length is None:
        angles = np.linalg.norm(RotationVector(np.einsum(
            "kji,kjl->kil", RotationFromQuaternion(q[:-1]),
            RotationFromQuaternion(q[1:]))), axis=1)
        small = np.flatnonzero(angles < 1e-9)
        if small.size:
            raise ConfigError(f"{where}.keys[{small[0]}] and [{small[0] + 1}] are the "
                              "same orientation: a pure rotation needs them to differ")
        return SlerpOrientation(q, np.concatenate([[0.0], np.cumsum(angles)]))
    if kind == "fixed":
        return FixedOrientation(q[0], length)
    cls = SlerpOrientation if kind == "slerp" else SplineOrientation
    return cls(q, at * length)
