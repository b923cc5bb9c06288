"""Plot functions: they draw what the plans hold, label every axis with units,
and save byte-identical files."""

import inspect
import os
import re

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from spacebot.config.files import MODELS_DIR  # noqa: E402
from spacebot.planning import (  # noqa: E402
    CalcLimitCurve,
    LoadTask,
    PlanBdg,
    PlanConventional,
)
from spacebot.plots import plans as plotting  # noqa: E402
from spacebot.plots.common import SaveFigure  # noqa: E402

REFERENCE_TASK = MODELS_DIR / "tasks" / "reference.yaml"
# Modest grid: the figures' content does not depend on resolution.
GRID_POINTS = 200
UNITS = re.compile(r"\[[^\]]+\]")


@pytest.fixture(scope="module")
def problem(robot):
    return LoadTask(REFERENCE_TASK, GRID_POINTS, robot=robot)


@pytest.fixture(scope="module")
def bdg(problem):
    return PlanBdg(problem)


@pytest.fixture(scope="module")
def conventional(problem):
    return PlanConventional(problem)


@pytest.fixture(autouse=True)
def close_figures():
    yield
    plt.close("all")


def _assert_labelled(ax, three_d=False):
    labels = [ax.get_xlabel(), ax.get_ylabel()]
    if three_d:
        labels.append(ax.get_zlabel())
    for label in labels:
        assert UNITS.search(label), f"axis label {label!r} has no [unit]"


def _profile_lines(ax):
    return {
        line.get_gid().split(":", 1)[1]: line
        for line in ax.get_lines()
        if (line.get_gid() or "").startswith("profile:")
    }


def test_path_3d(problem, bdg):
    fig, ax = plotting.PlotPath3D(problem, bdg, arm_samples=4)
    _assert_labelled(ax, three_d=True)
    assert ax.get_title()
    labels = [t.get_text() for t in ax.texts]
    assert labels == problem.robot.jet_names
    arms = [line for line in ax.get_lines() if line.get_label().startswith("arm at")]
    assert len(arms) == 4
    # Each arm pose is mount -> elbow -> end effector (roll and shoulder coincide)
    # and ends on the path: at t = 0 at its start, at t = T at its end.
    for arm in arms:
        assert len(arm.get_data_3d()[0]) == 3
    p_BE = problem.dynamics.kinematics.p_BE
    first_tip = np.array([c[-1] for c in arms[0].get_data_3d()])
    last_tip = np.array([c[-1] for c in arms[-1].get_data_3d()])
    # Tolerance: forward kinematics of the same IK solution, round-off only.
    np.testing.assert_allclose(first_tip, p_BE[0], atol=1e-9)
    np.testing.assert_allclose(last_tip, p_BE[-1], atol=1e-9)
    # The mount is where the model puts the roll joint.
    mount = np.array([c[0] for c in arms[0].get_data_3d()])
    np.testing.assert_allclose(mount, [1.5, 0.0, 0.0], atol=1e-12)
    # Equal scale on all three axes: box sides proportional to the data ranges.
    ranges = np.array([np.ptp(ax.get_xlim()), np.ptp(ax.get_ylim()), np.ptp(ax.get_zlim())])
    aspect = np.asarray(ax.get_box_aspect())
    np.testing.assert_allclose(aspect / aspect[0], ranges / ranges[0], rtol=1e-9)


def test_path_3d_without_plan_samples_along_s(problem):
    fig, ax = plotting.PlotPath3D(problem, arm_samples=3)
    arms = [line.get_label() for line in ax.get_lines()]
    arms = [label for label in arms if label.startswith("arm")]
    assert arms[0] == "arm at S = 0.00 m" and len(arms) == 3


def test_phase_plane(bdg, conventional):
    fig, ax = plotting.PlotPhasePlane([bdg, conventional])
    _assert_labelled(ax)
    assert ax.get_xlabel().endswith("[m]") and ax.get_ylabel().endswith("[m/s]")
    lines = _profile_lines(ax)
    for plan in (bdg, conventional):
        np.testing.assert_array_equal(lines[plan.method].get_ydata(), plan.sdot)
        np.testing.assert_array_equal(lines[plan.method].get_xdata(), plan.s)
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert f"bdg {bdg.duration:.3f} s" in legend
    assert f"conventional {conventional.duration:.3f} s" in legend
    assert "Limit Curve" in legend
    curve = next(line for line in ax.get_lines() if line.get_label() == "Limit Curve")
    np.testing.assert_array_equal(curve.get_ydata(), bdg.diagnostics.limit_curve.sdot)
    # Every switching point of the plan is marked, on the Limit Curve.
    marked = [
        line for line in ax.get_lines() if "switching" in line.get_label()
    ]
    xs = np.concatenate([line.get_xdata() for line in marked])
    np.testing.assert_array_equal(np.sort(xs), np.sort(bdg.diagnostics.switching_points))


def test_phase_plane_computes_limit_curve(conventional):
    # The conventional plan carries no Limit Curve: it is computed.
    assert conventional.diagnostics.limit_curve is None
    fig, ax = plotting.PlotPhasePlane(conventional)
    curve = next(line for line in ax.get_lines() if line.get_label() == "Limit Curve")
    expected = CalcLimitCurve(conventional.problem.dynamics).sdot
    np.testing.assert_array_equal(curve.get_ydata(), expected)


def test_phase_plane_into_given_axes(bdg):
    fig, ax = plt.subplots()
    out_fig, out_ax = plotting.PlotPhasePlane([bdg], ax=ax)
    assert out_fig is fig and out_ax is ax


@pytest.mark.parametrize(
    "function, unit, first, count",
    [
        (plotting.PlotJointTorques, "[N·m]", "jets", "motors"),
        (plotting.PlotJetForces, "[N]", 0, "jets"),
    ],
)
def test_actuator_panels(bdg, function, unit, first, count):
    dyn = bdg.problem.dynamics
    nj = dyn.num_jet_rows
    columns = range(nj, len(dyn.limit_names)) if count == "motors" else range(nj)
    fig, axes = function(bdg)
    assert len(axes) == len(columns)
    T_at = bdg.TstarAtGrid()
    lower, upper = bdg.LimitsAtGrid()
    for ax, col in zip(axes, columns):
        _assert_labelled(ax)
        assert ax.get_ylabel().endswith(unit)
        assert dyn.limit_names[col] in ax.get_title()
        profile, limit_hi, limit_lo = (
            next(line for line in ax.get_lines() if line.get_zorder() == 3),
            *[line for line in ax.get_lines() if line.get_linestyle() == "--"],
        )
        np.testing.assert_array_equal(limit_hi.get_ydata(), upper[:, col])
        np.testing.assert_array_equal(limit_lo.get_ydata(), lower[:, col])
        # The profile starts every interval with T* at its left grid point;
        # tolerance: the same products, summed in another order.
        np.testing.assert_allclose(
            profile.get_ydata()[::2], T_at[:-1, col], rtol=1e-12, atol=1e-12
        )
        assert np.all(np.abs(profile.get_ydata()) <= np.abs(upper[0, col]) * (1 + 1e-6))
    assert fig.legends, "a figure legend names the profile and the limits"


def test_actuator_panels_into_given_axes(bdg):
    fig, axes = plt.subplots(1, 3)
    out_fig, out_axes = plotting.PlotJointTorques(bdg, axes=axes)
    assert out_fig is fig and list(out_axes) == list(axes)
    with pytest.raises(ValueError, match="need 6 axes"):
        plotting.PlotJetForces(bdg, axes=axes)


def test_limit_use(bdg):
    fig, ax = plotting.PlotLimitUse(bdg)
    _assert_labelled(ax)
    use = bdg.LimitUse()
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert len(legend) == use.shape[1] + 1
    for k, line in enumerate(ax.get_lines()[: use.shape[1]]):
        np.testing.assert_array_equal(line.get_ydata(), np.minimum(use[:, k], 10.0))


@pytest.mark.parametrize("kind", ["phase", "path3d"])
def test_save_figure_is_deterministic_and_atomic(problem, bdg, conventional, kind,
                                                 tmp_path):
    # Constrained layout moves axes in the last digits over the first draws
    # (the 3-D axes longest), and SVG clip-path ids hash those digits.
    def make():
        if kind == "phase":
            return plotting.PlotPhasePlane([bdg, conventional])[0]
        return plotting.PlotPath3D(problem, bdg)[0]

    fig = make()
    png, svg = SaveFigure(fig, tmp_path / kind)
    assert (png.name, svg.name) == (f"{kind}.png", f"{kind}.svg")
    first = png.read_bytes(), svg.read_bytes()
    assert first[0].startswith(b"\x89PNG") and b"<svg" in first[1]
    SaveFigure(fig, tmp_path / kind)
    assert (png.read_bytes(), svg.read_bytes()) == first
    # A fresh figure of the same plans gives the same bytes too.
    png2, svg2 = SaveFigure(make(), tmp_path / "again")
    assert (png2.read_bytes(), svg2.read_bytes()) == first
    # Only the finished files: no temporary file is left behind.
    assert sorted(os.listdir(tmp_path)) == sorted(
        ["again.png", "again.svg", f"{kind}.png", f"{kind}.svg"]
    )
    assert b"<dc:date>" not in first[1]
    assert b"Software" not in first[0]
    # Saving changes no global setting.
    assert matplotlib.rcParams["svg.hashsalt"] is None


def test_public_functions_document_their_arguments():
    for name in plotting.__all__:
        function = getattr(plotting, name)
        doc = inspect.getdoc(function) or ""
        assert doc, f"{name} has no docstring"
        for parameter in inspect.signature(function).parameters:
            assert parameter in doc, f"{name}'s docstring does not mention {parameter!r}"


# --- the robot's shapes, the clearance and the animation -----------------------

from types import SimpleNamespace  # noqa: E402

from spacebot.config.task import (  # noqa: E402
    JointSplinePathConfig,
    PathConfig,
    PayloadConfig,
    ShapeConfig,
    load_task_config,
)
from spacebot.planning.clearance import PathClearance, SceneOf  # noqa: E402
from spacebot.plots import geometry as geometry_plots  # noqa: E402
from spacebot.plots.modes import AnimateModes  # noqa: E402


@pytest.fixture(scope="module")
def payload_problem(robot):
    config = load_task_config(REFERENCE_TASK)
    config.payload = PayloadConfig(
        name="canister", mass_kg=20.0, com_E_m=[0.15, 0.0, 0.0],
        inertia_kgm2=np.diag([0.3, 0.3, 0.3]).tolist(), shape=ShapeConfig(box=[0.3] * 3))
    return LoadTask(config, GRID_POINTS, robot=robot)


@pytest.fixture(scope="module")
def colliding_problem(robot):
    # The folding elbow drives the tool into the bus's end face.
    config = load_task_config(REFERENCE_TASK)
    config.path = PathConfig(joint_spline=JointSplinePathConfig(
        waypoints=[[0.0, 0.8, 0.5], [0.0, 0.8, 1.6], [0.0, 0.8, 2.6]]))
    return LoadTask(config, GRID_POINTS, robot=robot)


def _segment_length(ax) -> float:
    segment = next(line for line in ax.get_lines() if line.get_gid() == "closest_approach")
    x, y, z = (np.asarray(c, dtype=float) for c in segment.get_data_3d())
    assert len(x) == 2
    return float(np.linalg.norm([x[1] - x[0], y[1] - y[0], z[1] - z[0]]))


def _shape_gids(ax) -> list:
    return [c.get_gid() for c in ax.collections
            if (c.get_gid() or "").startswith("shape:")]


@pytest.mark.parametrize("which", ["reference", "payload"])
def test_plot_scene(problem, payload_problem, which):
    problem = problem if which == "reference" else payload_problem
    scene = SceneOf(problem.robot)
    clearance = PathClearance(problem)
    kin = problem.dynamics.kinematics
    at = np.linspace(0, len(kin.s) - 1, 5).round().astype(int)
    labels = [f"S = {kin.s[k]:.2f} m" for k in at]
    fig, ax = geometry_plots.PlotScene(scene, kin.q[at], clearance, labels=labels,
                                       path_q=kin.q)
    _assert_labelled(ax, three_d=True)
    # The closest approach: its length is the least distance (Drake's witness
    # points of the same pair at the same angles; round-off only).
    assert abs(_segment_length(ax) - clearance.min_clearance_m) <= 1e-6
    segment = next(line for line in ax.get_lines() if line.get_gid() == "closest_approach")
    a, b = clearance.closest_pair
    assert segment.get_label().startswith(f"d = {clearance.min_clearance_m:.4f} m")
    assert f"({a} to {b})" in segment.get_label() and "at S = " in segment.get_label()
    # The spacecraft once, the arm (and payload) at every pose, plus the
    # closest pose when it is not one of them.
    fixed = sum(not m for m in geometry_plots._moving(scene))
    moving = len(scene.shapes) - fixed
    drawn = _shape_gids(ax)
    near = np.min(np.linalg.norm(kin.q[at] - clearance.q_closest, axis=1)) < 1e-9
    assert len(drawn) == fixed + moving * (len(at) + (0 if near else 1))
    assert {f"shape:{s.name}" for s in scene.shapes} == set(drawn)
    if which == "payload":
        assert "shape:canister" in drawn
    # The legend names every shape; the pose labels are written.
    legend = " ".join(t.get_text() for t in ax.get_legend().get_texts())
    for shape in scene.shapes:
        assert shape.name in legend
    texts = [t.get_text() for t in ax.texts]
    assert all(label in texts for label in labels)
    # The end-effector line ends where the path does.
    path = next(line for line in ax.get_lines() if line.get_gid() == "end_effector_path")
    end = np.array([c[-1] for c in path.get_data_3d()])
    np.testing.assert_allclose(end, kin.p_BE[-1], atol=1e-9)
    # Equal scale on all three axes.
    ranges = np.array([np.ptp(ax.get_xlim()), np.ptp(ax.get_ylim()), np.ptp(ax.get_zlim())])
    aspect = np.asarray(ax.get_box_aspect())
    np.testing.assert_allclose(aspect / aspect[0], ranges / ranges[0], rtol=1e-9)


def test_plot_scene_of_a_collision(colliding_problem):
    clearance = PathClearance(colliding_problem)
    assert clearance.collides
    scene = SceneOf(colliding_problem.robot)
    fig, ax = geometry_plots.PlotScene(scene, [clearance.q_closest], clearance, unit="rad")
    # The witness points of the overlap: as far apart as the depth.
    assert abs(_segment_length(ax) + clearance.min_clearance_m) <= 1e-6
    segment = next(line for line in ax.get_lines() if line.get_gid() == "closest_approach")
    assert "(bus to tool)" in segment.get_label() and segment.get_label().endswith("rad")


def test_plot_shapes_draws_each_shape(problem):
    scene = SceneOf(problem.robot)
    fig = plt.figure()
    ax = fig.add_subplot(projection="3d")
    q = problem.dynamics.kinematics.q[0]
    artists = geometry_plots.PlotShapes(ax, scene, q, alpha=0.2)
    assert [a.get_gid() for a in artists] == [f"shape:{s.name}" for s in scene.shapes]
    assert all(abs(a.get_facecolor()[0][3] - 0.2) < 1e-12 for a in artists)
    only_arm = geometry_plots.PlotShapes(ax, scene, q, which="moving")
    assert "shape:bus" not in [a.get_gid() for a in only_arm]
    # The bus is drawn where the model puts it: 3 m by 1 m about B's origin.
    bus = np.vstack(next(p for s, p, _ in geometry_plots.ShapeSurfaces(scene, q)
                         if s.name == "bus"))
    # Tolerance: the round side is a polygon of _AROUND facets.
    facets = 0.5 * (1.0 - np.cos(np.pi / geometry_plots._AROUND)) + 1e-9
    np.testing.assert_allclose(bus.min(axis=0), [-1.5, -0.5, -0.5], atol=facets)
    np.testing.assert_allclose(bus.max(axis=0), [1.5, 0.5, 0.5], atol=facets)
    with pytest.raises(ValueError, match="which"):
        geometry_plots.PlotShapes(ax, scene, q, which="base")


def test_shape_outlines_are_the_projections(problem):
    scene = SceneOf(problem.robot)
    outlines = {s.name: o for s, o, _ in geometry_plots.ShapeOutlines(
        scene, problem.dynamics.kinematics.q[0])}
    # The bus seen from the side (X-Z): a 3 m by 1 m rectangle.
    bus = outlines["bus"]
    np.testing.assert_allclose(bus.min(axis=0), [-1.5, -0.5], atol=1e-9)
    np.testing.assert_allclose(bus.max(axis=0), [1.5, 0.5], atol=1e-9)


def test_plot_clearance(payload_problem):
    clearance = PathClearance(payload_problem)
    fig, ax = geometry_plots.PlotClearance(clearance, required_m=0.05)
    _assert_labelled(ax)
    lines = {line.get_gid(): line for line in ax.get_lines()}
    np.testing.assert_array_equal(lines["distance"].get_xdata(), clearance.x)
    np.testing.assert_array_equal(lines["distance"].get_ydata(), clearance.distance)
    samples = [g for g in lines if (g or "").startswith("samples:")]
    assert sum(len(lines[g].get_xdata()) for g in samples) == len(clearance.x)
    np.testing.assert_array_equal(lines["required"].get_ydata(), [0.05, 0.05])
    assert list(lines["minimum"].get_xdata()) == [clearance.closest_at]
    assert list(lines["minimum"].get_ydata()) == [clearance.min_clearance_m]
    a, b = clearance.closest_pair
    note = next(t for t in ax.texts if t.get_gid() == "minimum_label").get_text()
    assert f"{a} to {b}" in note and f"{clearance.min_clearance_m:.4f} m" in note
    # The collision region is shaded, below zero.
    region = next(p for p in ax.patches if p.get_gid() == "collision")
    ys = region.get_patch_transform().transform(region.get_path().vertices)[:, 1]
    assert ys.max() == 0.0 and ys.min() == ax.get_ylim()[0] < 0.0


def test_plot_clearance_of_a_collision(colliding_problem):
    clearance = PathClearance(colliding_problem)
    fig, ax = geometry_plots.PlotClearance(clearance, unit="rad")
    assert ax.get_xlabel() == "path coordinate S [rad]"
    assert ax.get_ylim()[0] < clearance.min_clearance_m < 0.0
    # No required clearance on this task: no line for it.
    assert "required" not in [line.get_gid() for line in ax.get_lines()]
    assert len(ax.collections) >= 1  # the samples below zero, filled


def test_plot_clearance_unchecked():
    from spacebot.geometry.clearance import Clearance

    fig, ax = geometry_plots.PlotClearance(Clearance(checked=False))
    assert "not checked" in ax.texts[0].get_text()


def test_geometry_functions_document_their_arguments():
    for name in ("PlotScene", "PlotClearance", "PlotShapes"):
        function = getattr(geometry_plots, name)
        doc = inspect.getdoc(function) or ""
        for parameter in inspect.signature(function).parameters:
            assert parameter in doc, f"{name}'s docstring does not mention {parameter!r}"


def _still_run(problem, plan, frames=6):
    """A stand-in for a SimulationResult: the plan's arm angles, the base held
    at the identity."""
    t = np.linspace(0.0, plan.duration, 2 * frames)
    return SimpleNamespace(
        t=t, q=plan.Evaluate(t)["q"], base_angles=np.zeros((len(t), 3)),
        base_position=np.tile(np.asarray(problem.robot.p_BBcm_B, float), (len(t), 1)))


@pytest.mark.parametrize("shapes", [True, False])
def test_animation_writes_gif(problem, bdg, tmp_path, shapes):
    from PIL import Image

    run = _still_run(problem, bdg)
    scene = None if shapes else SimpleNamespace(shapes=[])
    path = AnimateModes(problem.robot, {"held": run, "again": run}, tmp_path / "anim",
                        frames=4, scene=scene)
    assert path == tmp_path / "anim.gif"
    assert path.read_bytes().startswith(b"GIF8")
    with Image.open(path) as image:
        assert image.n_frames >= 2
    assert sorted(os.listdir(tmp_path)) == ["anim.gif"]
