"""Paths parameterised by arc length.

A path maps the path coordinate S in [0, length] to a point P(S) with its
derivatives P'(S) and P''(S).  Task-space paths give p_BE, the end effector in
the spacecraft frame B [m], with S the end effector's arc length [m]; joint-space
paths give the arm's joint angles [rad], with S the joint-space arc length.
Every path has |P'(S)| = 1.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.interpolate import CubicSpline

from spacebot.errors import ConfigError
from spacebot.schema import PathConfig

# Gauss-Legendre rule for arc-length integrals: 16 points are exact for
# polynomials of degree 31; |c'(u)| of a cubic piece is smooth, so each
# sub-interval below is integrated to round-off.
_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)
_SUBINTERVALS = 16


@dataclasses.dataclass(frozen=True)
class PathPoints:
    """A path sampled at S (N,): P, P', P'' each of shape (N, d)."""

    s: np.ndarray
    p: np.ndarray
    dp: np.ndarray
    ddp: np.ndarray


class Path:
    """Base class: `length` [m or rad] and `Evaluate(s)`.

    ``space`` is "task" (P is p_BE) or "joint" (P is the arm's joint angles).
    """

    space = "task"
    length: float

    def Evaluate(self, s) -> PathPoints:
        """P(S), P'(S), P''(S) at S (N,) -> PathPoints with arrays (N, d)."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        if np.any(s < -1e-12) or np.any(s > self.length * (1 + 1e-12) + 1e-12):
            raise ConfigError(
                f"path coordinate outside [0, {self.length:.6g}]: "
                f"{s.min():.6g} .. {s.max():.6g}"
            )
        return PathPoints(s, *self._evaluate(np.clip(s, 0.0, self.length)))

    def _evaluate(self, s):  # pragma: no cover - abstract
        raise NotImplementedError


def _plain(value):
    """value as plain Python numbers for messages (no ``np.float64(...)``)."""
    return np.asarray(value, dtype=float).tolist()


def _as_points(where: str, value, dim: int | None = 3) -> np.ndarray:
    wanted = f"{where} must be points of {dim or 'the same number of'} numbers"
    if value is None or isinstance(value, (str, bytes, dict)):
        raise ConfigError(f"{wanted}, got {value!r}")
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{wanted}, got {value!r}") from None
    if array.size == 0:
        raise ConfigError(f"{where} is empty")
    if array.ndim == 1:
        array = array[None, :]
    if array.ndim != 2 or (dim is not None and array.shape[1] != dim):
        raise ConfigError(f"{wanted}, got {value!r}")
    if not np.all(np.isfinite(array)):
        raise ConfigError(f"{where} must be finite, got {value!r}")
    return array


class LinePath(Path):
    """A straight line from p_start to p_end (each (3,), in B) [m]."""

    def __init__(self, start, end):
        self.start = _as_points("path.line.start", start)[0]
        self.end = _as_points("path.line.end", end)[0]
        self.length = float(np.linalg.norm(self.end - self.start))
        if self.length < 1e-9:
            raise ConfigError(
                f"path.line has zero length ({self.length:.3g} m): start "
                f"{_plain(self.start)} equals end {_plain(self.end)}"
            )
        self.direction = (self.end - self.start) / self.length

    def _evaluate(self, s):
        p = self.start + s[:, None] * self.direction
        dp = np.broadcast_to(self.direction, p.shape).copy()
        return p, dp, np.zeros_like(p)


class ArcPath(Path):
    """A circular arc from `start` about `axis` through `center` by angle [rad]."""

    def __init__(self, center, start, axis, angle_rad):
        self.center = _as_points("path.arc.center", center)[0]
        start = _as_points("path.arc.start", start)[0]
        axis = _as_points("path.arc.axis", axis)[0]
        if np.linalg.norm(axis) < 1e-9:
            raise ConfigError(f"path.arc.axis has zero length: {_plain(axis)}")
        self.axis = axis / np.linalg.norm(axis)
        radial = start - self.center
        self.radius = float(np.linalg.norm(radial))
        if self.radius < 1e-9:
            raise ConfigError("path.arc: start equals center (zero radius)")
        if abs(radial @ self.axis) > 1e-9 * max(1.0, self.radius):
            raise ConfigError("path.arc.axis must be normal to start - center")
        try:
            angle_rad = float(angle_rad)
        except (TypeError, ValueError):
            raise ConfigError(
                f"path.arc.angle_rad must be a number, got {angle_rad!r}"
            ) from None
        if np.isnan(angle_rad):
            raise ConfigError("path.arc.angle_rad is missing (or NaN)")
        if not (np.isfinite(angle_rad) and angle_rad > 0):
            raise ConfigError(f"path.arc.angle_rad must be > 0, got {angle_rad!r}")
        self.e1 = radial / self.radius
        self.e2 = np.cross(self.axis, self.e1)
        self.angle = float(angle_rad)
        self.length = self.radius * self.angle

    def _evaluate(self, s):
        theta = (s / self.radius)[:, None]
        c, sn = np.cos(theta), np.sin(theta)
        p = self.center + self.radius * (c * self.e1 + sn * self.e2)
        dp = -sn * self.e1 + c * self.e2
        ddp = -(c * self.e1 + sn * self.e2) / self.radius
        return p, dp, ddp


class SplinePath(Path):
    """A C2 cubic spline through waypoints (M, d), re-parameterised by arc length.

    The spline c(u) interpolates the waypoints at their cumulative chord
    lengths u with not-a-knot end conditions (natural for three points).  S is
    the exact arc length: S(u) = integral |c'(u)| du by Gauss-Legendre
    quadrature, inverted by Newton's method, so P(S) = c(u(S)),
    P'(S) = c'/|c'| and P''(S) = (c'' - (c''.t) t)/|c'|^2.
    """

    def __init__(self, waypoints, space: str = "task", where: str = "path.spline"):
        self.space = space
        dim = 3 if space == "task" else None
        if isinstance(waypoints, (list, tuple)) and len(waypoints) < 2:
            raise ConfigError(
                f"{where}.waypoints needs at least 2 points, got {len(waypoints)}"
            )
        points = _as_points(f"{where}.waypoints", waypoints, dim)
        if len(points) < 2:
            raise ConfigError(
                f"{where}.waypoints needs at least 2 points, got {len(points)}"
            )
        chords = np.linalg.norm(np.diff(points, axis=0), axis=1)
        repeated = np.flatnonzero(chords < 1e-9)
        if repeated.size:
            i = int(repeated[0])
            raise ConfigError(
                f"{where}.waypoints {i} and {i + 1} repeat the point "
                f"{_plain(points[i])}"
            )
        self.waypoints = points
        u = np.concatenate([[0.0], np.cumsum(chords)])
        bc = "natural" if len(points) == 3 else "not-a-knot"
        if len(points) == 2:
            bc = "natural"
        self._c = CubicSpline(u, points, bc_type=bc)
        self._dc = self._c.derivative(1)
        self._ddc = self._c.derivative(2)
        # Cumulative arc length at sub-interval boundaries: _SUBINTERVALS per
        # spline piece, so that no sub-interval straddles a knot (where the
        # third derivative jumps and Gauss-Legendre loses its accuracy).
        self._u = np.concatenate(
            [np.linspace(a, b, _SUBINTERVALS + 1)[:-1] for a, b in zip(u[:-1], u[1:])]
            + [u[-1:]]
        )
        lengths = self._quad(self._u[:-1], self._u[1:])
        self._s = np.concatenate([[0.0], np.cumsum(lengths)])
        self.length = float(self._s[-1])

    @property
    def spline(self) -> CubicSpline:
        """The SciPy cubic c(u) through the waypoints, u the cumulative chord
        length [m, or rad on a joint-space path]: P(S) = c(u(S))."""
        return self._c

    def _speed(self, u):
        return np.linalg.norm(self._dc(u), axis=-1)

    def _quad(self, a, b):
        half = 0.5 * (b - a)
        mid = 0.5 * (b + a)
        nodes = mid[:, None] + half[:, None] * _GL_X[None, :]
        return half * (self._speed(nodes) @ _GL_W)

    def ParameterAt(self, s) -> np.ndarray:
        """The spline parameter u (N,) at arc length s (N,)."""
        s = np.asarray(s, dtype=float)
        i = np.clip(np.searchsorted(self._s, s, side="right") - 1, 0, len(self._u) - 2)
        u0, s0 = self._u[i], self._s[i]
        u = u0 + (s - s0) / np.maximum(self._speed(u0), 1e-300)
        for _ in range(30):
            f = s0 + self._quad(u0, u) - s
            step = f / self._speed(u)
            u = np.clip(u - step, self._u[0], self._u[-1])
            if np.max(np.abs(step)) < 1e-15 * max(1.0, self._u[-1]):
                break
        return u

    def _evaluate(self, s):
        u = self.ParameterAt(s)
        d1, d2 = self._dc(u), self._ddc(u)
        speed = np.linalg.norm(d1, axis=1)
        if np.any(speed < 1e-9):
            k = int(np.argmin(speed))
            raise ConfigError(f"path has a cusp (zero speed) at S = {s[k]:.6g}")
        t = d1 / speed[:, None]
        dp = t
        ddp = (d2 - np.sum(d2 * t, axis=1)[:, None] * t) / speed[:, None] ** 2
        return self._c(u), dp, ddp


def MakePath(config: PathConfig) -> Path:
    """The path a task file's ``path:`` names."""
    if config.line is not None:
        return LinePath(config.line.start, config.line.end)
    if config.arc is not None:
        c = config.arc
        return ArcPath(c.center, c.start, c.axis, c.angle_rad)
    if config.spline is not None:
        return SplinePath(config.spline.waypoints)
    if config.joint_spline is not None:
        return SplinePath(
            config.joint_spline.waypoints, space="joint", where="path.joint_spline"
        )
    raise ConfigError("path must have one of line, arc, spline, joint_spline")
