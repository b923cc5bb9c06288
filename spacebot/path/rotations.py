"""Rotations as the pose paths use them: quaternions ([w, x, y, z], Drake's
order), rotation vectors and angles, with care at angles near pi."""

from __future__ import annotations

import numpy as np


def QuaternionProduct(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The Hamilton product a b of quaternions (..., 4) [w, x, y, z]."""
    aw, av = a[..., :1], a[..., 1:]
    bw, bv = b[..., :1], b[..., 1:]
    return np.concatenate(
        [aw * bw - np.sum(av * bv, axis=-1, keepdims=True),
         aw * bv + bw * av + np.cross(av, bv)], axis=-1)


def QuaternionConjugate(q):
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def RotationFromQuaternion(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (N, 3, 3) of unit quaternions q (N, 4) [w, x, y, z]."""
    w, x, y, z = np.moveaxis(np.asarray(q, dtype=float), -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def RotationVector(R: np.ndarray) -> np.ndarray:
    """The rotation vectors (N, 3) [rad] of rotation matrices R (N, 3, 3):
    R = exp([r]x), |r| <= pi.  Vectorised; exact to rounding for angles up to
    pi - 1e-6 (the inverse of Rodrigues' formula, with the series of
    theta / (2 sin theta) near zero); near pi from the symmetric part."""
    R = np.asarray(R, dtype=float)
    skew, sin, theta = _skew_sin_angle(R)
    with np.errstate(divide="ignore", invalid="ignore"):
        factor = np.where(theta < 1e-4, 0.5 + theta**2 / 12.0, theta / (2.0 * sin))
    r = skew * factor[..., None]
    near_pi = theta > np.pi - 1e-6
    if np.any(near_pi):
        for k in np.flatnonzero(near_pi.ravel()):
            r.reshape(-1, 3)[k] = _near_pi(R.reshape(-1, 3, 3)[k])
    return r


def RotationAngle(R: np.ndarray) -> np.ndarray:
    """The rotation angles (N,) [rad] in [0, pi] of rotation matrices R
    (N, 3, 3): atan2 of the skew part's norm (sin) and (trace - 1) / 2 (cos),
    exact to rounding for small angles too (the norm of `RotationVector`)."""
    return _skew_sin_angle(np.asarray(R, dtype=float))[2]


def _skew_sin_angle(R):
    """(R - R^T)'s vector (..., 3), sin and the angle (...) of rotations R."""
    skew = np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0],
                     R[..., 1, 0] - R[..., 0, 1]], -1)
    cos = np.clip((np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    sin = 0.5 * np.linalg.norm(skew, axis=-1)
    return skew, sin, np.arctan2(sin, cos)


def _near_pi(R):
    # R = 2 n n^T - I at theta = pi: n from the largest column of (R + I) / 2.
    B = (R + np.eye(3)) / 2.0
    i = int(np.argmax(np.diag(B)))
    n = B[:, i] / np.sqrt(max(B[i, i], 1e-300))
    return np.pi * n / np.linalg.norm(n)


