"""Tests of spacebot.path.curves: arc-length paths P(S) with P'(S) and P''(S).

Every check compares against an independent derivation: finite differences of
P, brute-force polyline lengths, Rodrigues' rotation formula, or a reference
spline built from the documented construction and integrated by scipy's
adaptive quadrature.
"""

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.interpolate import CubicSpline

from spacebot.core.errors import ConfigError
from spacebot.path.curves import ArcPath, LinePath, PolylinePath, SplinePath

TASK_WAYPOINTS = np.array(
    [
        [2.0, 0.5, -0.6],
        [2.3, 0.1, -0.9],
        [2.6, -0.3, -0.7],
        [2.4, -0.6, -0.2],
        [2.1, -0.2, 0.1],
    ]
)
JOINT_WAYPOINTS = np.array(
    [
        [0.0, -0.5, 1.2],
        [0.4, -0.2, 1.6],
        [1.1, 0.3, 1.0],
        [1.5, 0.1, 0.6],
    ]
)


def make_paths():
    """One path of each kind, with ids for pytest."""
    return {
        "line": LinePath([2.0, 0.5, -0.6], [2.6, -0.5, -0.8]),
        "arc": ArcPath(
            center=[2.2, 0.0, -0.5], start=[2.2, 0.6, -0.5], axis=[1.0, 0.0, 0.0],
            angle_rad=2.0,
        ),
        "spline": SplinePath(TASK_WAYPOINTS),
        "spline3": SplinePath(TASK_WAYPOINTS[:3]),  # natural end conditions
        "joint_spline": SplinePath(JOINT_WAYPOINTS, space="joint"),
    }


PATHS = make_paths()


@pytest.fixture(params=sorted(PATHS))
def path(request):
    return PATHS[request.param]


def knots_s(path):
    """Arc length S of each waypoint of a SplinePath, by independent quadrature.

    The reference curve is the documented construction: a cubic spline through
    the waypoints at their cumulative chord lengths, not-a-knot end conditions
    (natural for two or three points).  Its arc length is integrated piece by
    piece with scipy's adaptive quadrature (each piece is smooth).
    """
    w = path.waypoints
    u = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(w, axis=0), axis=1))])
    bc = "natural" if len(w) <= 3 else "not-a-knot"
    dc = CubicSpline(u, w, bc_type=bc).derivative(1)
    pieces = [
        quad(lambda x: np.linalg.norm(dc(x)), a, b, epsabs=0, epsrel=1e-13, limit=200)[0]
        for a, b in zip(u[:-1], u[1:])
    ]
    return np.concatenate([[0.0], np.cumsum(pieces)])


def interior_points(path, h, n=41, rng_seed=1):
    """Random S in (2h, L - 2h), at least 10 h from any spline knot.

    Away from the knots P is C-infinity (the spline's third derivative jumps
    at a knot), so the finite-difference truncation orders below hold.
    """
    rng = np.random.default_rng(rng_seed)
    s = rng.uniform(2 * h, path.length - 2 * h, 4 * n)
    if isinstance(path, SplinePath):
        knots = knots_s(path)
        s = s[np.min(np.abs(s[:, None] - knots[None, :]), axis=1) > 10 * h]
    return np.sort(s[:n])


def test_unit_speed(path):
    s = np.linspace(0.0, path.length, 2001)
    dp = path.Evaluate(s).dp
    # P' is normalised analytically (c'/|c'|, a unit direction, or a unit
    # tangent of the circle): only round-off remains.
    np.testing.assert_allclose(np.linalg.norm(dp, axis=1), 1.0, rtol=0, atol=1e-12)


def test_derivatives_match_finite_differences(path):
    h = 1e-4
    s = interior_points(path, h)
    p0 = path.Evaluate(s)
    pp, pm = path.Evaluate(s + h).p, path.Evaluate(s - h).p
    fd1 = (pp - pm) / (2 * h)
    fd2 = (pp - 2 * p0.p + pm) / h**2
    # Central difference: truncation h^2/6 |P'''| ~ 2e-9 (|P'''| is O(1-10) for
    # these paths), round-off eps |P| / h ~ 1e-11.
    np.testing.assert_allclose(p0.dp, fd1, rtol=0, atol=2e-7)
    # Second difference: truncation h^2/12 |P''''| ~ 1e-8, round-off
    # 4 eps |P| / h^2 ~ 3e-7 (|P| ~ 3).
    np.testing.assert_allclose(p0.ddp, fd2, rtol=0, atol=3e-6)
    # P'' is also the derivative of P' (truncation h^2/6 |P''''| <~ 2e-7 where
    # the splines bend most, |P''''| ~ 1e2; round-off 1e-12).
    dpp, dpm = path.Evaluate(s + h).dp, path.Evaluate(s - h).dp
    np.testing.assert_allclose(p0.ddp, (dpp - dpm) / (2 * h), rtol=0, atol=1e-6)


def test_length_equals_polyline_length(path):
    # A chord of length c over an arc of curvature k is short by c^3 k^2 / 24:
    # with 2e5 chords the polyline is short by ~ L (L k / 2e5)^2 / 24 < 1e-10 L.
    # It measures the curve's geometric length whatever the parameterisation.
    s = np.linspace(0.0, path.length, 200_001)
    p = path.Evaluate(s).p
    polyline = np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1))
    assert abs(polyline - path.length) <= 1e-8 * path.length
    # S is arc length everywhere, not only at the end: every chord of the
    # uniform grid has the grid's step (to the same polyline error per chord).
    chords = np.linalg.norm(np.diff(p, axis=0), axis=1)
    np.testing.assert_allclose(chords, s[1] - s[0], rtol=1e-8)
    np.testing.assert_allclose(path.Evaluate([0.0]).p[0], p[0], atol=0)


def test_line_geometry():
    start, end = np.array([2.0, 0.5, -0.6]), np.array([2.6, -0.5, -0.8])
    line = LinePath(start, end)
    assert line.length == pytest.approx(np.linalg.norm(end - start), rel=1e-15)
    s = np.linspace(0.0, line.length, 7)
    points = line.Evaluate(s)
    expected = start + np.outer(s / line.length, end - start)
    # Affine interpolation: round-off of |P| ~ 3 only.
    np.testing.assert_allclose(points.p, expected, atol=1e-14)
    np.testing.assert_allclose(points.ddp, 0.0, atol=0)


def test_arc_geometry():
    center = np.array([2.2, 0.1, -0.5])
    radial = np.array([0.0, 0.3, 0.4])  # radius 0.5, normal to the axis below
    axis = np.array([2.0, 0.0, 0.0])  # any length; normalised by ArcPath
    angle = 2.5
    arc = ArcPath(center, center + radial, axis, angle)
    radius = np.linalg.norm(radial)
    # Length = radius * angle, to round-off.
    assert arc.length == pytest.approx(radius * angle, rel=1e-15)

    # Rodrigues' formula: radial rotated about the unit axis by S / radius.
    k = axis / np.linalg.norm(axis)
    s = np.linspace(0.0, arc.length, 9)
    theta = s / radius
    rotated = (
        np.outer(np.cos(theta), radial)
        + np.outer(np.sin(theta), np.cross(k, radial))
        + np.outer(1 - np.cos(theta), k * (k @ radial))
    )
    points = arc.Evaluate(s)
    # Trigonometric round-off only.
    np.testing.assert_allclose(points.p, center + rotated, atol=1e-14)
    np.testing.assert_allclose(points.p[-1] - center, rotated[-1], atol=1e-14)
    # Curvature 1 / radius, pointing at the centre.
    np.testing.assert_allclose(
        points.ddp, -(points.p - center) / radius**2, atol=1e-13
    )


def test_spline_passes_through_waypoints_at_their_arc_length():
    for path in (PATHS["spline"], PATHS["spline3"], PATHS["joint_spline"]):
        s_knots = knots_s(path)
        # The total is the path's length: both are arc-length integrals of the
        # same smooth pieces (quadrature ~1e-14).
        assert path.length == pytest.approx(s_knots[-1], rel=1e-12)
        points = path.Evaluate(s_knots)
        # Position error = |P'| * (error of S), S to round-off (~1e-15).
        np.testing.assert_allclose(points.p, path.waypoints, rtol=0, atol=1e-12)


def test_spline_is_c2_across_knots():
    for path in (PATHS["spline"], PATHS["joint_spline"]):
        s_knots = knots_s(path)[1:-1]
        delta = 1e-7
        left = path.Evaluate(s_knots - delta)
        right = path.Evaluate(s_knots + delta)
        # A C2 path changes P'' by |P'''| * 2 delta ~ 1e-6 over the gap; a
        # jump in P'' (a C1 spline) would be O(1).  P and P' change by less.
        np.testing.assert_allclose(left.ddp, right.ddp, rtol=0, atol=1e-5)
        np.testing.assert_allclose(left.dp, right.dp, rtol=0, atol=1e-6)
        np.testing.assert_allclose(left.p, right.p, rtol=0, atol=1e-6)
        # The third derivative does jump at the knots (a cubic spline), so the
        # check above is about P'' and not an artefact of a smooth curve.
        h = 1e-4
        third = [
            (path.Evaluate(s + 2 * h).ddp - path.Evaluate(s + h).ddp) / h
            for s in (s_knots, s_knots - 3 * h)
        ]
        assert np.max(np.abs(third[0] - third[1])) > 1e-3


def test_joint_spline_space():
    path = PATHS["joint_spline"]
    assert path.space == "joint"
    assert PATHS["spline"].space == "task"
    assert path.Evaluate([0.0, path.length]).p.shape == (2, 3)
    # A joint spline may have any number of angles.
    five = SplinePath(np.column_stack([JOINT_WAYPOINTS, JOINT_WAYPOINTS[:, :2]]),
                      space="joint")
    assert five.Evaluate([0.5]).p.shape == (1, 5)


def test_evaluate_outside_the_path():
    line = PATHS["line"]
    with pytest.raises(ConfigError, match="outside"):
        line.Evaluate([line.length + 1e-3])
    with pytest.raises(ConfigError, match="outside"):
        line.Evaluate([-1e-3])


def test_zero_length_line():
    with pytest.raises(ConfigError, match="zero length"):
        LinePath([2.0, 0.5, -0.6], [2.0, 0.5, -0.6])


def test_repeated_waypoints_name_the_index():
    waypoints = TASK_WAYPOINTS.copy()
    waypoints[3] = waypoints[2]
    with pytest.raises(ConfigError, match=r"waypoints 2 and 3 repeat"):
        SplinePath(waypoints)
    with pytest.raises(ConfigError, match=r"path\.joint_spline\.waypoints 0 and 1"):
        SplinePath([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]],
                   space="joint", where="path.joint_spline")


def test_one_waypoint():
    with pytest.raises(ConfigError, match="at least 2 points, got 1"):
        SplinePath([[2.0, 0.5, -0.6]])


def test_bad_waypoint_shape():
    with pytest.raises(ConfigError, match="3 numbers"):
        SplinePath([[2.0, 0.5], [2.1, 0.4]])


def test_arc_axis_not_normal():
    with pytest.raises(ConfigError, match="normal"):
        ArcPath(center=[2.2, 0.0, -0.5], start=[2.2, 0.6, -0.5], axis=[0.0, 1.0, 1.0],
                angle_rad=1.0)


def test_arc_bad_values():
    with pytest.raises(ConfigError, match="zero length"):
        ArcPath([2.2, 0.0, -0.5], [2.2, 0.6, -0.5], [0.0, 0.0, 0.0], 1.0)
    with pytest.raises(ConfigError, match="zero radius"):
        ArcPath([2.2, 0.0, -0.5], [2.2, 0.0, -0.5], [1.0, 0.0, 0.0], 1.0)
    with pytest.raises(ConfigError, match="angle_rad"):
        ArcPath([2.2, 0.0, -0.5], [2.2, 0.6, -0.5], [1.0, 0.0, 0.0], 0.0)


# --- Path.Project: the nearest path point -----------------------------------


def test_project_recovers_the_foot_of_a_perpendicular(path):
    """Points p = P(s0) + d n with n normal to P'(s0) and d well below the
    radius of curvature: the foot is s0, the distance d (by construction)."""
    rng = np.random.default_rng(4)
    s0 = rng.uniform(0.02, 0.98, 60) * path.length
    e = path.Evaluate(s0)
    n = rng.normal(size=e.p.shape)
    n -= np.sum(n * e.dp, axis=1)[:, None] * e.dp
    n /= np.linalg.norm(n, axis=1)[:, None]
    d = rng.uniform(0.0, 0.05, len(s0))
    s, distance = path.Project(e.p + d[:, None] * n)
    np.testing.assert_allclose(s, s0, atol=1e-9)  # Newton to rounding
    np.testing.assert_allclose(distance, d, atol=1e-12)


def test_project_beyond_the_ends_of_a_line():
    line = PATHS["line"]
    beyond_end = line.end + 0.3 * line.direction + np.array([0.0, 0.0, 0.1])
    before_start = line.start - 0.2 * line.direction
    s, distance = line.Project([beyond_end, before_start])
    np.testing.assert_allclose(s, [line.length, 0.0], atol=1e-12)
    np.testing.assert_allclose(
        distance, [np.linalg.norm(beyond_end - line.end), 0.2], atol=1e-12
    )


def test_project_onto_an_arc_matches_the_closed_form():
    """Far and near points, inside and outside the arc's angle: the distance
    to a circle in its plane is sqrt((rho - R)^2 + h^2) where the point's
    angle lies on the arc, else the distance to the nearer end."""
    arc = PATHS["arc"]
    rng = np.random.default_rng(5)
    p = arc.center + rng.uniform(-1.5, 1.5, (200, 3))
    r = p - arc.center
    h = r @ arc.axis
    in_plane = r - h[:, None] * arc.axis
    rho = np.linalg.norm(in_plane, axis=1)
    theta = np.mod(np.arctan2(in_plane @ arc.e2, in_plane @ arc.e1), 2 * np.pi)
    ends = arc.Evaluate([0.0, arc.length]).p
    to_ends = np.linalg.norm(p[:, None, :] - ends[None], axis=2)
    expected = np.where(theta <= arc.angle, np.hypot(rho - arc.radius, h),
                        to_ends.min(axis=1))
    _, distance = arc.Project(p)
    np.testing.assert_allclose(distance, expected, atol=1e-9)


def test_project_far_from_a_spline_matches_a_fine_polyline():
    """Points up to 1 m away (where the distance is not convex along the
    path and Newton falls back): a brute-force polyline of 200001 points
    (chord error < 1e-10 m) and Project agree to its chord error and the
    fallback's (~1e-9 m)."""
    spline = PATHS["spline"]
    rng = np.random.default_rng(6)
    p = spline.Evaluate(rng.uniform(0, spline.length, 100)).p + rng.uniform(
        -1.0, 1.0, (100, 3))
    vertices = spline.Evaluate(np.linspace(0.0, spline.length, 200001)).p
    brute = PolylinePath(vertices).Project(p)[1]
    _, distance = spline.Project(p)
    np.testing.assert_allclose(distance, brute, atol=2e-9)


def test_polyline_path_projection_is_exact():
    square = PolylinePath([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])
    assert square.length == 3.0
    s, distance = square.Project([[0.5, -0.2, 0.0], [1.3, 0.4, 0.0], [0.5, 0.2, 1.0],
                                  [-1.0, 1.0, 0.0]])
    np.testing.assert_allclose(s, [0.5, 1.4, 0.5, 3.0])
    np.testing.assert_allclose(distance, [0.2, 0.3, np.hypot(0.2, 1.0), 1.0])
    with pytest.raises(ConfigError, match="points to project"):
        square.Project([[1.0, 2.0]])
