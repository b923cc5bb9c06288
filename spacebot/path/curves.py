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
from scipy.spatial import cKDTree

from spacebot.config.task import PathConfig
from spacebot.core.errors import ConfigError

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

    def Project(self, points, num_samples: int = 2001) -> tuple[np.ndarray, np.ndarray]:
        """The path coordinate S (M,) of the path point nearest to each of
        points (M, d) -- in the path's space: p_BE in B [m] for task-space
        paths, joint angles [rad] for joint-space ones -- and the distance
        (M,) from it [m or rad].

        The nearest point of a polyline through num_samples path points (a
        k-d tree on the vertices, then the two segments at the nearest
        vertex), then Newton's method on the foot of the perpendicular,
        f(S) = (P(S) - p) . P'(S) = 0 with f' = 1 + (P - p) . P'' (|P'| = 1):
        exact to rounding.  A point whose Newton step leaves its polyline
        segment, or where f' < 1/2 (far from a curved path, where the distance
        is not convex), takes the nearest point of a polyline ten times finer
        instead (chord error length^2 kappa / (8 (10 num_samples)^2)).  Points
        beyond an end project onto that end.
        """
        d = self.Evaluate([0.0]).p.shape[1]
        points = _as_points("points to project", points, d)
        L = self.length
        s = np.linspace(0.0, L, int(num_samples))
        u, _ = _nearest_on_polyline(self.Evaluate(s).p, s, points)
        ok = np.ones(len(u), dtype=bool)
        for _ in range(4):
            e = self.Evaluate(u)
            r = e.p - points
            f = np.sum(r * e.dp, axis=1)
            df = 1.0 + np.sum(r * e.ddp, axis=1)
            with np.errstate(divide="ignore", invalid="ignore"):
                step = np.where(df > 0.5, f / df, np.inf)
            new = np.clip(u - np.where(np.isfinite(step), step, 0.0), 0.0, L)
            ok &= np.isfinite(step) & (np.abs(new - u) <= s[1])
            u = np.where(ok, new, u)
        distance = np.linalg.norm(self.Evaluate(u).p - points, axis=1)
        if not ok.all():
            fine = np.linspace(0.0, L, 10 * (int(num_samples) - 1) + 1)
            u[~ok], distance[~ok] = _nearest_on_polyline(
                self.Evaluate(fine).p, fine, points[~ok]
            )
        return u, distance


def _nearest_on_polyline(vertices: np.ndarray, s: np.ndarray, points: np.ndarray):
    """(S (M,), distance (M,)) of the nearest points of the polyline through
    vertices (n, d) at path coordinates s (n,) to points (M, d): exact for
    the polyline (the segments on both sides of the nearest vertex hold the
    nearest point when the vertices are dense against the curvature)."""
    _, idx = cKDTree(vertices).query(points)
    best = np.full(len(points), np.inf)
    foot = np.zeros(len(points))
    for shift in (-1, 0):
        i0 = np.clip(idx + shift, 0, len(vertices) - 2)
        a, b = vertices[i0], vertices[i0 + 1]
        ab = b - a
        r = np.clip(np.sum((points - a) * ab, axis=1) / np.sum(ab * ab, axis=1), 0, 1)
        d = np.linalg.norm(points - (a + r[:, None] * ab), axis=1)
        foot = np.where(d < best, s[i0] + r * (s[i0 + 1] - s[i0]), foot)
        best = np.minimum(best, d)
    return foot, best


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
        # du/dS at the sub-interval boundaries: `ParameterAt`'s first guess.
        self._du_ds = 1.0 / np.maximum(self._speed(self._u), 1e-300)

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
        # First guess: the cubic Hermite interpolant of u(S) through the
        # boundaries (values and du/dS), O(h^4) off, so that Newton's method
        # takes one or two steps, not five (every path evaluation does this).
        h = self._s[i + 1] - s0
        r = (s - s0) / np.where(h > 0, h, 1.0)
        r2, r3 = r * r, r * r * r
        u = ((2 * r3 - 3 * r2 + 1) * u0 + (r3 - 2 * r2 + r) * h * self._du_ds[i]
             + (3 * r2 - 2 * r3) * self._u[i + 1] + (r3 - r2) * h * self._du_ds[i + 1])
        # A zero speed at a boundary (a cusp): the first-order guess, as before.
        u = np.where(np.isfinite(u), u, u0 + (s - s0) * self._du_ds[i])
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


class PolylinePath(Path):
    """The polyline through vertices (n, d), parameterised by its arc length.

    For sampled curves, e.g. the end effector's path in B of a joint-space
    path (the image of P(S) under the forward kinematics, sampled densely).
    P'' is zero on every segment; `Project` is exact for the polyline.
    """

    def __init__(self, vertices, space: str = "task", where: str = "polyline"):
        self.space = space
        points = _as_points(where, vertices, 3 if space == "task" else None)
        chords = np.linalg.norm(np.diff(points, axis=0), axis=1)
        if len(points) < 2 or np.any(chords < 1e-15):
            raise ConfigError(f"{where} needs at least 2 distinct consecutive points")
        self.vertices = points
        self._s = np.concatenate([[0.0], np.cumsum(chords)])
        self.length = float(self._s[-1])

    def _evaluate(self, s):
        i = np.clip(np.searchsorted(self._s, s, side="right") - 1, 0, len(self._s) - 2)
        a, b = self.vertices[i], self.vertices[i + 1]
        dp = (b - a) / (self._s[i + 1] - self._s[i])[:, None]
        return a + (s - self._s[i])[:, None] * dp, dp, np.zeros_like(dp)

    def Project(self, points, num_samples: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """S (M,) and distance (M,) of the nearest polyline points to points
        (M, d) (exact; num_samples is unused: the vertices are the samples)."""
        points = _as_points("points to project", points, self.vertices.shape[1])
        return _nearest_on_polyline(self.vertices, self._s, points)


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
