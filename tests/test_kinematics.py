"""Tests of spacebot.kinematics.position: q(S), q'(S), q''(S) of the paper's arm.

References are independent of the code under test: the forward kinematics of
the paper's arm written out by hand, finite differences of q(S) from separate calls,
and (for the Newton solver) the closed form.
"""

import re

import numpy as np
import pytest

from spacebot.core.errors import ConfigError, SingularityError, UnreachableError
from spacebot.kinematics.solve import SolvePathKinematics
from spacebot.path.curves import ArcPath, LinePath, SplinePath
from spacebot.system.model import MakeSpaceRobot

P_BM = np.array([1.5, 0.0, 0.0])  # shoulder (roll and pitch axes meet here)
L1 = L2 = 1.0  # link lengths [m], Table I


@pytest.fixture(scope="module")
def robot():
    """The paper's system, closed-form inverse kinematics (paper_system.yaml)."""
    return MakeSpaceRobot()


@pytest.fixture(scope="module")
def newton_robot():
    """A second instance of the paper's system with the Newton solver."""
    robot = MakeSpaceRobot()
    robot.config.inverse_kinematics = "newton"
    return robot


def fk(q):
    """p_BE (N, 3) of the paper's arm, by hand:
    p_BM + Rx(phi4) [L1 cos phi5 + L2 cos(phi5+phi6), 0, -L1 sin phi5 - L2 sin(..)]."""
    q = np.atleast_2d(q)
    phi4, phi5, phi6 = q.T
    a = L1 * np.cos(phi5) + L2 * np.cos(phi5 + phi6)
    b = L1 * np.sin(phi5) + L2 * np.sin(phi5 + phi6)
    return P_BM + np.column_stack([a, b * np.sin(phi4), -b * np.cos(phi4)])


def wrap(angle):
    """Angles mod 2 pi into (-pi, pi]."""
    return np.angle(np.exp(1j * np.asarray(angle)))


TASK_WAYPOINTS = [
    [2.0, 0.5, -0.6],
    [2.3, 0.1, -0.9],
    [2.6, -0.3, -0.7],
    [2.4, -0.6, -0.2],
    [2.1, -0.2, 0.1],
]
PATHS = {
    # The example line task (models/tasks/line.yaml).
    "line": LinePath([2.0, 0.5, -0.6], [2.6, -0.5, -0.8]),
    "arc": ArcPath(
        center=[2.4, 0.0, -0.6], start=[2.4, 0.4, -0.6], axis=[0.3, 0.0, 1.0],
        angle_rad=2.5,
    ),
    "spline": SplinePath(TASK_WAYPOINTS),
    # Crosses y = 0 at z > 0: phi4 = atan2(y, -z) passes +-pi there.
    "across_pi": LinePath([2.5, 0.4, 0.5], [2.5, -0.4, 0.5]),
}
CASES = [(name, sign) for name in sorted(PATHS) for sign in (1, -1)]
CASE_IDS = [f"{name}{sign:+d}" for name, sign in CASES]


def smooth_points(path, margin, n=25):
    """n values of S in (margin, L - margin), farther than 0.01 from any spline
    waypoint: q''' jumps there, which would spoil the second difference."""
    s = np.linspace(margin, path.length - margin, 4 * n)
    if isinstance(path, SplinePath):
        grid = np.linspace(0.0, path.length, 20001)
        p = path.Evaluate(grid).p
        s_knots = [grid[np.argmin(np.linalg.norm(p - w, axis=1))] for w in path.waypoints]
        s = s[np.min(np.abs(s[:, None] - np.array(s_knots)[None, :]), axis=1) > 0.01]
    return s[:: max(1, len(s) // n)]


@pytest.mark.parametrize("name, elbow_sign", CASES, ids=CASE_IDS)
def test_forward_kinematics_reproduces_path(robot, name, elbow_sign):
    path = PATHS[name]
    s = np.linspace(0.0, path.length, 301)
    kin = SolvePathKinematics(robot, path, s, elbow_sign)
    target = path.Evaluate(s).p
    # Closed form, then exact trigonometry: round-off only (~1e-15 m).
    np.testing.assert_allclose(fk(kin.q), target, rtol=0, atol=1e-9)
    np.testing.assert_allclose(kin.p_BE, target, rtol=0, atol=1e-9)
    # The branch: the sign of phi6 (wrapped) is the elbow sign.
    assert np.all(np.sign(wrap(kin.q[:, 2])) == elbow_sign)
    # Drake's forward kinematics in a context of its own agrees.
    context = robot.plant.CreateDefaultContext()
    for k in (0, 150, 300):
        robot.plant.SetPositions(context, robot.FullPositions(kin.q[k]))
        p = robot.end_effector_frame.CalcPoseInWorld(context).translation()
        np.testing.assert_allclose(p, target[k], rtol=0, atol=1e-9)


@pytest.mark.parametrize("name, elbow_sign", CASES, ids=CASE_IDS)
def test_derivatives_match_finite_differences(robot, name, elbow_sign):
    path = PATHS[name]
    h1, h2 = 1e-5, 2.5e-4
    s = smooth_points(path, 2 * h2)
    kin = SolvePathKinematics(robot, path, s, elbow_sign)

    def q_at(x):  # separate calls; differences taken mod 2 pi
        return SolvePathKinematics(robot, path, x, elbow_sign).q

    fd1 = wrap(q_at(s + h1) - q_at(s - h1)) / (2 * h1)
    fd2 = (wrap(q_at(s + h2) - kin.q) - wrap(kin.q - q_at(s - h2))) / h2**2
    scale1 = max(1.0, np.max(np.abs(kin.dq)))
    scale2 = max(1.0, np.max(np.abs(kin.ddq)))
    # First difference: truncation h1^2/6 |q'''| ~ 1e-10 |q'''|, round-off of
    # the closed form (arccos, atan2: ~1e-15 rad) / h1 ~ 1e-10.
    np.testing.assert_allclose(kin.dq, fd1, rtol=0, atol=1e-7 * scale1)
    # Second difference: truncation h2^2/12 |q''''| ~ 5e-9 |q''''| (|q''''| reaches
    # ~1e3 where the spline's wrist passes 0.27 m from the roll axis), round-off
    # 4e-15 / h2^2 ~ 6e-8.
    np.testing.assert_allclose(kin.ddq, fd2, rtol=0, atol=1e-5 * scale2)


@pytest.mark.parametrize("elbow_sign", (1, -1))
def test_path_across_phi4_pi_is_continuous(robot, elbow_sign):
    path = PATHS["across_pi"]
    s = np.linspace(0.0, path.length, 201)
    kin = SolvePathKinematics(robot, path, s, elbow_sign)
    # Reachable and non-singular: the wrist stays >= 0.5 m from the roll axis
    # and |sin phi6| is far from zero (no exception above, and checked here).
    d = path.Evaluate(s).p - P_BM
    assert np.min(np.hypot(d[:, 1], d[:, 2])) >= 0.5 - 1e-12
    assert np.min(np.abs(np.sin(kin.q[:, 2]))) > 0.5
    # Continuous: neighbouring grid points differ by about |q'| dS (plus the
    # curvature term |q''| dS^2 / 2); a 2 pi jump would be 6.28.
    ds = s[1] - s[0]
    steps = np.abs(np.diff(kin.q, axis=0))
    bound = np.max(np.abs(kin.dq), axis=0) * ds + np.max(np.abs(kin.ddq), axis=0) * ds**2
    assert np.all(steps <= bound)
    assert np.max(steps) < 0.05
    # phi4 really passes +-pi (some odd multiple of pi lies strictly inside).
    phi4 = kin.q[:, 0]
    n = np.round((phi4[100] - np.pi) / (2 * np.pi))
    crossing = np.pi + 2 * np.pi * n
    assert min(phi4[0], phi4[-1]) < crossing - 0.1 < crossing + 0.1 < max(phi4[0], phi4[-1])
    assert abs(phi4[100] - crossing) < 1e-12  # y = 0 at the middle grid point


@pytest.mark.parametrize("name, elbow_sign", CASES, ids=CASE_IDS)
def test_newton_agrees_with_closed_form(robot, newton_robot, name, elbow_sign):
    path = PATHS[name]
    s = np.linspace(0.0, path.length, 101)
    closed = SolvePathKinematics(robot, path, s, elbow_sign)
    q_guess = closed.q[0] + np.array([2e-3, -1e-3, 1.5e-3])
    newton = SolvePathKinematics(newton_robot, path, s, elbow_sign, q_guess=q_guess)
    # Newton stops at |P - FK(q)| < 1e-12 m; with sigma_min(J) >~ 0.1 m/rad the
    # angles agree to ~1e-11 rad, and q', q'' (same formulas) likewise.
    np.testing.assert_allclose(newton.q, closed.q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(newton.dq, closed.dq, rtol=0, atol=1e-9)
    np.testing.assert_allclose(newton.ddq, closed.ddq, rtol=0, atol=1e-8)
    np.testing.assert_allclose(fk(newton.q), path.Evaluate(s).p, rtol=0, atol=1e-9)


@pytest.mark.parametrize("elbow_sign", (1, -1))
def test_newton_default_start_is_on_the_elbow_branch(newton_robot, elbow_sign):
    path = PATHS["line"]
    s = np.linspace(0.0, path.length, 51)
    kin = SolvePathKinematics(newton_robot, path, s, elbow_sign)
    np.testing.assert_allclose(fk(kin.q), path.Evaluate(s).p, rtol=0, atol=1e-9)
    # The elbow is named by the sign of phi6 as an angle, i.e. of sin(phi6):
    # phi6 = 4.4 rad is the elbow of phi6 = -1.9 rad.
    assert np.all(np.sign(np.sin(kin.q[:, 2])) == elbow_sign)


def test_joint_space_path_gives_q_directly(robot):
    waypoints = [[0.0, -0.5, 1.2], [0.4, -0.2, 1.6], [1.1, 0.3, 1.0], [1.5, 0.1, 0.6]]
    path = SplinePath(waypoints, space="joint")
    s = np.linspace(0.0, path.length, 57)
    kin = SolvePathKinematics(robot, path, s)
    points = path.Evaluate(s)
    np.testing.assert_array_equal(kin.q, points.p)
    np.testing.assert_array_equal(kin.dq, points.dp)
    np.testing.assert_array_equal(kin.ddq, points.ddp)
    # p_BE is the forward kinematics (round-off only).
    np.testing.assert_allclose(kin.p_BE, fk(kin.q), rtol=0, atol=1e-12)


def test_joint_space_path_with_wrong_size(robot):
    path = SplinePath([[0.0, 0.1], [0.5, 0.4]], space="joint")
    with pytest.raises(ConfigError, match="2 angles, the arm has 3"):
        SolvePathKinematics(robot, path, np.linspace(0.0, path.length, 5))


def numbers_after(label, message):
    """The numbers following `label` in message, e.g. 'S =' or 'p_BE ='."""
    tail = message.split(label, 1)[1]
    return [float(x) for x in re.findall(r"-?\d+(?:\.\d+)?(?:e-?\d+)?", tail)]


def test_unreachable_point_names_s_and_point(robot):
    start, end = np.array([2.0, 0.5, 0.5]), np.array([4.0, 0.5, 0.5])
    path = LinePath(start, end)
    s = np.linspace(0.0, path.length, 101)
    # First grid point farther than L1 + L2 = 2 m from the shoulder.
    p = start + np.outer(s, (end - start) / path.length)
    k = int(np.flatnonzero(np.linalg.norm(p - P_BM, axis=1) > 2.0)[0])
    with pytest.raises(UnreachableError) as info:
        SolvePathKinematics(robot, path, s)
    message = str(info.value)
    assert "out of reach" in message
    # The message rounds S to 6 significant digits and the point to 1e-6 m.
    assert numbers_after("S =", message)[0] == pytest.approx(s[k], rel=1e-5)
    np.testing.assert_allclose(numbers_after("p_BE =", message)[:3], p[k], atol=1e-6)


@pytest.mark.parametrize("which", ("closed_form", "newton"))
def test_roll_axis_singularity_names_s(robot, newton_robot, which):
    # The wrist crosses the phi4 axis (y = z = 0) at S = 0.3, 1 m from the shoulder.
    path = LinePath([2.5, 0.3, 0.0], [2.5, -0.3, 0.0])
    s = np.linspace(0.0, path.length, 101)
    if which == "closed_form":
        with pytest.raises(SingularityError, match="phi4 axis") as info:
            SolvePathKinematics(robot, path, s)
        # The worst grid point is the crossing itself.
        assert numbers_after("S =", str(info.value))[0] == pytest.approx(0.3, abs=1e-12)
    else:
        with pytest.raises(SingularityError, match="singular value") as info:
            SolvePathKinematics(newton_robot, path, s)
        # sigma_min(J) <= distance from the axis: it trips within the tolerance
        # 1e-2 m of the crossing, i.e. within two grid steps (6e-3 m) of S = 0.3.
        assert numbers_after("S =", str(info.value))[0] == pytest.approx(0.3, abs=0.013)


@pytest.mark.parametrize(
    "direction",
    ([0.8, 0.0, 0.6], [0.0, 0.0, 1.0], [0.0, 0.6, 0.8], [1.0, 0.0, 0.0],
     [0.6, 0.8, 0.0], [0.6, 0.0, -0.8]),
)
def test_full_stretch_is_a_singularity_named_by_s(robot, direction):
    # A line from 1 m to exactly L1 + L2 = 2 m from the shoulder (round-off
    # may put the end a few 1e-16 m beyond: still a stretched arm, not
    # unreachable).  Along the X axis the wrist is on the roll axis, too.
    u = np.array(direction)
    path = LinePath(P_BM + 1.0 * u, P_BM + 2.0 * u)
    s = np.linspace(0.0, path.length, 11)
    with pytest.raises(SingularityError) as info:
        SolvePathKinematics(robot, path, s)
    message = str(info.value)
    if direction[0] == 1.0:
        assert "phi4 axis" in message
    else:
        assert "stretched" in message
        assert numbers_after("S =", message)[0] == pytest.approx(path.length, abs=1e-12)


def test_beyond_full_stretch_is_unreachable(robot):
    u = np.array([0.6, 0.8, 0.0])
    path = LinePath(P_BM + 1.0 * u, P_BM + (2.0 + 1e-9) * u)
    with pytest.raises(UnreachableError, match="out of reach"):
        SolvePathKinematics(robot, path, np.linspace(0.0, path.length, 11))
