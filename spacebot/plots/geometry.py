"""Figures of the robot's shapes: the spacecraft, the arm and the payload drawn
from their collision shapes (`spacebot.geometry.scene.RobotScene`) in 3-D at a
few poses along a path, with the closest approach marked (`PlotScene`), and the
clearance along the path (`PlotClearance`).

`PlotShapes` draws one pose's shapes into 3-D axes (the animation of
`spacebot.plots.modes` uses `ShapeOutlines`, their outlines projected on a
plane).  Shapes take their visual's colour where the model gives one (a
visual of the same name on the same body), else one colour per group:
spacecraft, arm, payload.

Every Plot function takes ``ax=None`` and returns ``(fig, ax)``; none calls
``plt.show()``; style and saving are `spacebot.plots.common`'s.
"""

from __future__ import annotations

from typing import Optional, Sequence

import matplotlib.ticker
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from spacebot.plots.common import NewAxes, SetEqualAxes3D

GROUP_COLORS = {
    "spacecraft": (0.70, 0.70, 0.76, 1.0),
    "arm": (0.90, 0.55, 0.20, 1.0),
    "payload": (0.20, 0.60, 0.85, 1.0),
}
"""The colour (RGBA) of a group's shapes whose model gives no visual colour."""

CLOSEST_COLOR = "red"
"""The colour of the closest-approach segment."""

_AROUND = 18  # facets around a round shape
_RINGS = 3  # rings of a hemisphere


# --- the shapes' surfaces -----------------------------------------------------


def _grid_quads(X: np.ndarray, Y: np.ndarray, Z: np.ndarray) -> list[np.ndarray]:
    """The quadrilaterals (4, 3) of a surface given on a grid (m, n)."""
    P = np.stack([X, Y, Z], axis=-1)
    quads = np.stack([P[:-1, :-1], P[:-1, 1:], P[1:, 1:], P[1:, :-1]], axis=2)
    return list(quads.reshape(-1, 4, 3))


def _ellipsoid(a: float, b: float, c: float, z0: float = 0.0,
               lat=(0.0, np.pi)) -> list[np.ndarray]:
    theta = np.linspace(0.0, 2.0 * np.pi, _AROUND + 1)
    rings = max(2, int(round(_RINGS * (lat[1] - lat[0]) / (0.5 * np.pi))))
    phi = np.linspace(lat[0], lat[1], rings + 1)[:, None]
    return _grid_quads(a * np.sin(phi) * np.cos(theta), b * np.sin(phi) * np.sin(theta),
                       z0 + c * np.cos(phi) + 0.0 * theta)


def _cylinder_side(r: float, length: float) -> list[np.ndarray]:
    theta = np.linspace(0.0, 2.0 * np.pi, _AROUND + 1)
    z = np.array([-0.5, 0.5])[:, None] * length
    return _grid_quads(r * np.cos(theta) + 0.0 * z, r * np.sin(theta) + 0.0 * z,
                       z + 0.0 * theta)


def ShapeSurface(kind: str, size: Sequence[float]) -> list[np.ndarray]:
    """A shape's surface as polygons (each (k, 3)) in its own frame G [m]:
    box (x, y, z); sphere (r,); cylinder and capsule (r, length) along z;
    ellipsoid (a, b, c)."""
    if kind == "box":
        h = 0.5 * np.asarray(size, dtype=float)
        faces = []
        for axis in range(3):
            u, v = [k for k in range(3) if k != axis]
            for sign in (-1.0, 1.0):
                face = np.zeros((4, 3))
                face[:, axis] = sign * h[axis]
                face[:, u] = np.array([-1, 1, 1, -1]) * h[u]
                face[:, v] = np.array([-1, -1, 1, 1]) * h[v]
                faces.append(face)
        return faces
    if kind == "sphere":
        return _ellipsoid(size[0], size[0], size[0])
    if kind == "ellipsoid":
        return _ellipsoid(*size)
    r, length = float(size[0]), float(size[1])
    polygons = _cylinder_side(r, length)
    if kind == "cylinder":
        theta = np.linspace(0.0, 2.0 * np.pi, _AROUND, endpoint=False)
        for z in (-0.5 * length, 0.5 * length):
            polygons.append(np.column_stack([r * np.cos(theta), r * np.sin(theta),
                                             np.full_like(theta, z)]))
        return polygons
    if kind == "capsule":
        return (polygons + _ellipsoid(r, r, r, 0.5 * length, (0.0, 0.5 * np.pi))
                + _ellipsoid(r, r, r, -0.5 * length, (0.5 * np.pi, np.pi)))
    raise ValueError(f"unknown shape kind {kind!r}")


def ShapeGroup(scene, shape) -> str:
    """"spacecraft", "arm" or "payload": which part of the robot a shape is on."""
    robot = scene.robot
    if robot.payload_body is not None and shape.body == robot.payload_body.name():
        return "payload"
    if shape.body == robot.base_body.name():
        return "spacecraft"
    return "arm"


def ShapeColors(scene) -> list[tuple]:
    """Each shape's colour (RGBA): its visual's diffuse colour (a visual of the
    same name on the same body), else its group's (`GROUP_COLORS`)."""
    cached = getattr(scene, "_plot_colors", None)
    if cached is not None:
        return cached
    from pydrake.geometry import Role

    inspector = scene.scene_graph.model_inspector()
    visual = {}
    for gid in inspector.GetAllGeometryIds(Role.kIllustration):
        properties = inspector.GetIllustrationProperties(gid)
        if properties is None or not properties.HasProperty("phong", "diffuse"):
            continue
        rgba = properties.GetProperty("phong", "diffuse")
        body = scene.plant.GetBodyFromFrameId(inspector.GetFrameId(gid)).name()
        name = inspector.GetName(gid).split("::")[-1]
        visual[(body, name)] = (rgba.r(), rgba.g(), rgba.b(), rgba.a())
    colors = [visual.get((s.body, s.name), GROUP_COLORS[ShapeGroup(scene, s)])
              for s in scene.shapes]
    scene._plot_colors = colors
    return colors


def _moving(scene) -> np.ndarray:
    """For each shape: True when some arm joint moves it."""
    moves = getattr(scene, "moves", None)
    if moves is None or moves.size == 0:
        return np.array([ShapeGroup(scene, s) != "spacecraft" for s in scene.shapes])
    return moves.any(axis=0)


def _select(scene, which: str) -> np.ndarray:
    if which not in ("all", "fixed", "moving"):
        raise ValueError(f"which must be 'all', 'fixed' or 'moving', got {which!r}")
    moving = _moving(scene)
    if which == "all":
        return np.ones(len(scene.shapes), bool)
    return moving if which == "moving" else ~moving


def _transform(X: np.ndarray, points: np.ndarray) -> np.ndarray:
    return points @ X[:3, :3].T + X[:3, 3]


def ShapeSurfaces(scene, q_arm: np.ndarray, X_WB: Optional[np.ndarray] = None,
                  which: str = "all") -> list[tuple]:
    """(shape, polygons in W (list of (k, 3)) [m], RGBA) for the scene's shapes
    at arm angles q_arm, the base at X_WB (4x4; None: B itself); which:
    "all", "fixed" (the spacecraft's) or "moving" (the arm's and payload's)."""
    colors = ShapeColors(scene)
    chosen = _select(scene, which)
    out = []
    for k, (shape, X_BG) in enumerate(scene.ShapePoses(np.asarray(q_arm, float))):
        if not chosen[k]:
            continue
        X = X_BG if X_WB is None else np.asarray(X_WB) @ X_BG
        polygons = [_transform(X, p) for p in ShapeSurface(shape.kind, shape.size)]
        out.append((shape, polygons, colors[k]))
    return out


def _hull_2d(points: np.ndarray) -> np.ndarray:
    """The convex hull (k, 2) of 2-D points, counter-clockwise (Qhull; a
    monotone chain where Qhull refuses flat input)."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        return points[ConvexHull(points).vertices]
    except QhullError:
        pass
    pts = np.unique(np.round(points, 12), axis=0)
    if len(pts) <= 2:
        return pts

    def half(sequence):
        chain = []
        for p in sequence:
            while len(chain) >= 2 and np.cross(chain[-1] - chain[-2], p - chain[-2]) <= 0:
                chain.pop()
            chain.append(p)
        return chain

    lower, upper = half(pts), half(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


def ShapeOutlines(scene, q_arm: np.ndarray, X_WB: Optional[np.ndarray] = None,
                  plane: tuple = (0, 2)) -> list[tuple]:
    """(shape, outline (k, 2) [m], RGBA) per shape at arm angles q_arm, the base
    at X_WB (4x4; None: B itself): the convex hull of the shape's surface
    points projected on the plane of the two axes in plane ((0, 2): X-Z)."""
    out = []
    for shape, polygons, rgba in ShapeSurfaces(scene, q_arm, X_WB):
        points = np.vstack(polygons)[:, list(plane)]
        out.append((shape, _hull_2d(points), rgba))
    return out


def _DrawShapes(ax, scene, q_arm, alpha, which, edge_alpha, X_WB) -> tuple[list, list]:
    """PlotShapes's collections and the points drawn (for the axes' limits)."""
    edge_alpha = min(1.0, 1.6 * alpha + 0.05) if edge_alpha is None else edge_alpha
    artists, points = [], []
    for shape, polygons, rgba in ShapeSurfaces(scene, q_arm, X_WB, which):
        face = (*rgba[:3], alpha)
        edge = (*(0.6 * np.asarray(rgba[:3])), edge_alpha)
        # Edges only where they are the shape's (a box's); round shapes' facets
        # stay unlined.
        collection = Poly3DCollection(
            polygons, facecolors=[face], edgecolors=[edge] if shape.kind == "box" else
            "none", linewidths=0.4 if shape.kind == "box" else 0.0)
        collection.set_gid(f"shape:{shape.name}")
        ax.add_collection3d(collection)
        artists.append(collection)
        points.append(np.vstack(polygons))
    return artists, points


def PlotShapes(ax: Axes, scene, q_arm: np.ndarray, alpha: float = 0.3,
               which: str = "all", edge_alpha: Optional[float] = None,
               X_WB: Optional[np.ndarray] = None) -> list:
    """Draws the scene's shapes at arm angles q_arm into the 3-D axes ax as
    translucent surfaces (Poly3DCollection, one per shape, gid
    ``shape:<name>``), each in its colour (`ShapeColors`).
    ax: a 3-D matplotlib Axes (projection="3d").
    scene: the `RobotScene`.
    q_arm: the arm's angles (na,) [rad].
    alpha: the faces' opacity (0..1).
    which: "all", "fixed" (the spacecraft's shapes) or "moving" (the arm's
        and payload's).
    edge_alpha: the edges' opacity (None: a little more than alpha).
    X_WB: the base's pose (4x4) in the axes' frame (None: frame B).
    Returns the collections (the axes' limits are left as they are)."""
    return _DrawShapes(ax, scene, q_arm, alpha, which, edge_alpha, X_WB)[0]


# --- the scene in 3-D ---------------------------------------------------------


def _end_effector(scene, Q: np.ndarray) -> np.ndarray:
    """p_BE (K, 3) [m] at arm angles Q (K, na), by the scene's plant."""
    robot, plant = scene.robot, scene.plant
    context = plant.CreateDefaultContext()
    out = []
    for q_arm in np.atleast_2d(Q):
        plant.SetPositions(context, robot.FullPositions(np.asarray(q_arm, float)))
        out.append(plant.CalcPointsPositions(context, robot.end_effector_frame,
                                             np.zeros(3), plant.world_frame())[:, 0])
    return np.array(out)


def ClosestPair(scene, clearance) -> int:
    """The index into scene.pair_names of a clearance's closest pair."""
    names = [tuple(p) for p in scene.pair_names]
    return names.index(tuple(clearance.closest_pair))


def _closest_label(clearance, at_name: str, unit: str) -> str:
    a, b = clearance.closest_pair
    return (f"d = {clearance.min_clearance_m:.4f} m ({a} to {b}) at "
            f"{at_name} = {clearance.closest_at:.3g} {unit}")


def PlotScene(
    scene,
    q_list: Sequence[np.ndarray],
    clearance=None,
    ax: Optional[Axes] = None,
    labels: Optional[Sequence[str]] = None,
    path_q: Optional[np.ndarray] = None,
    at_name: str = "S",
    unit: str = "m",
) -> tuple[Figure, Axes]:
    """The spacecraft, arm and payload from their collision shapes, in frame B.

    Draws the spacecraft's shapes once, the arm's and payload's at each pose
    of q_list (earlier poses fainter), the end-effector path as a line, and,
    with a clearance, its closest approach: the two closest points of the
    closest pair at clearance.q_closest (`RobotScene.ClosestPoints`) joined by
    a red segment (gid ``closest_approach``) labelled "d = ... m (a to b) at
    S = ...", with the arm drawn at that pose too (red edges).
    scene: the `RobotScene` (e.g. `spacebot.planning.clearance.SceneOf(robot)`).
    q_list: arm-angle vectors (na,) [rad], in path order.
    clearance: a `spacebot.geometry.clearance.Clearance` of the same scene, or
        None.
    ax: a 3-D matplotlib Axes (projection="3d") to draw into, or None.
    labels: one text per pose (e.g. "S = 0.5 m"), written at its end effector;
        None: none.
    path_q: the arm's angles along the whole path (N, na) for the
        end-effector line; None: through the poses of q_list.
    at_name, unit: the name and unit of the path coordinate in the label.
    Returns (fig, ax).
    """
    fig, ax, created = NewAxes(ax, (8.0, 6.2), projection="3d")
    Q = np.atleast_2d(np.asarray(q_list, dtype=float))
    if labels is not None and len(labels) != len(Q):
        raise ValueError(f"need {len(Q)} labels, got {len(labels)}")
    groups = {}
    for shape in scene.shapes:
        groups.setdefault(ShapeGroup(scene, shape), []).append(shape.name)
    drawn = []
    # The spacecraft does not move (B is the base's frame): once.
    drawn += _DrawShapes(ax, scene, Q[0], 0.22, "fixed", None, None)[1]
    alphas = np.linspace(0.12, 0.45, len(Q)) if len(Q) > 1 else [0.45]
    for q_arm, alpha in zip(Q, alphas):
        drawn += _DrawShapes(ax, scene, q_arm, float(alpha), "moving", None, None)[1]

    path = Q if path_q is None else np.atleast_2d(np.asarray(path_q, dtype=float))
    if len(path) > 400:
        path = path[np.unique(np.linspace(0, len(path) - 1, 400).round().astype(int))]
    p_E = _end_effector(scene, path)
    ax.plot(p_E[:, 0], p_E[:, 1], p_E[:, 2], color="black", linewidth=1.8,
            label="end-effector path", gid="end_effector_path")
    drawn.append(p_E)
    p_poses = _end_effector(scene, Q)
    ax.scatter(p_poses[:, 0], p_poses[:, 1], p_poses[:, 2], color="black", s=10,
               depthshade=False)
    if labels is not None:
        box = dict(boxstyle="round,pad=0.15", facecolor="white", alpha=0.7,
                   edgecolor="none")
        for p, text in zip(p_poses, labels):
            ax.text(p[0], p[1], p[2] - 0.07, text, fontsize=7, ha="center", va="top",
                    zorder=20, bbox=box)

    colors = ShapeColors(scene)
    # Each group's swatch: the colour most of its shapes have (the arm's
    # links, not its turret's housing).
    by_group = {}
    for shape, color in zip(scene.shapes, colors):
        by_group.setdefault(ShapeGroup(scene, shape), []).append(tuple(color))
    first = {g: max(set(cs), key=cs.count) for g, cs in by_group.items()}
    handles = [Patch(facecolor=first[g][:3], alpha=0.6, label=f"{g}: {', '.join(names)}")
               for g, names in groups.items()]
    handles.append(Line2D([], [], color="black", linewidth=1.8,
                          label=f"end-effector path ({len(Q)} poses, earlier fainter)"))
    if clearance is not None and getattr(clearance, "checked", False) and (
            clearance.q_closest is not None):
        pair = ClosestPair(scene, clearance)
        near = np.min(np.linalg.norm(Q - clearance.q_closest, axis=1)) < 1e-9
        if not near:
            artists, points = _DrawShapes(ax, scene, clearance.q_closest, 0.3, "moving",
                                          None, None)
            for artist in artists:
                artist.set_edgecolor((1.0, 0.0, 0.0, 0.5))
            drawn += points
        p_A, p_B = scene.ClosestPoints(clearance.q_closest, pair)
        segment = np.vstack([p_A, p_B])
        label = _closest_label(clearance, at_name, unit)
        ax.plot(segment[:, 0], segment[:, 1], segment[:, 2], "-o", color=CLOSEST_COLOR,
                linewidth=2.0, markersize=3, label=label, gid="closest_approach",
                zorder=10)
        middle = segment.mean(axis=0)
        ax.text(middle[0], middle[1], middle[2] + 0.12,
                f"d = {clearance.min_clearance_m:.4f} m", color=CLOSEST_COLOR,
                fontsize=7, ha="center", zorder=11, gid="closest_approach_label")
        handles.append(Line2D([], [], color=CLOSEST_COLOR, marker="o", markersize=3,
                              linewidth=2.0, label=f"closest approach: {label}"))
        drawn.append(segment)

    SetEqualAxes3D(ax, np.vstack(drawn))
    ax.set_xlabel("$X_B$ [m]")
    ax.set_ylabel("$Y_B$ [m]")
    ax.set_zlabel("$Z_B$ [m]")
    count = len(scene.shapes)
    ax.set_title(f"The robot's {count} collision shapes in the spacecraft frame B")
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, 0.02), ncol=1,
              fontsize=7)
    if created:
        ax.view_init(elev=30, azim=35)
    return fig, ax


# --- the clearance along the path --------------------------------------------


def PlotClearance(
    clearance,
    ax: Optional[Axes] = None,
    required_m: Optional[float] = None,
    at_name: str = "S",
    unit: str = "m",
) -> tuple[Figure, Axes]:
    """The least distance between the robot's shapes along a motion.

    Draws clearance.distance [m] against clearance.x (a marker at each
    sample, coloured by its closest pair), the required clearance as a
    dashed horizontal line, the certified lower bound as a dotted one, the
    minimum marked and annotated with its pair, and the collision region
    (distance < 0) shaded.
    clearance: a `spacebot.geometry.clearance.Clearance`.
    ax: a matplotlib Axes to draw into, or None.
    required_m: the required clearance [m] drawn (None: clearance.required_m;
        drawn when > 0 or given).
    at_name, unit: the name and unit of the coordinate on the x axis (S and m
        for a task-space path; S and rad for a joint path; t and s for time).
    Returns (fig, ax).
    """
    fig, ax, _ = NewAxes(ax, (8.0, 3.6))
    coordinate = {"S": "path coordinate S", "t": "time t"}.get(at_name, at_name)
    ax.set_xlabel(f"{coordinate} [{unit}]")
    ax.set_ylabel("least distance between shapes [m]")
    if not clearance.checked:
        ax.text(0.5, 0.5, "clearance not checked: the model has no collision shapes",
                transform=ax.transAxes, ha="center", va="center")
        ax.set_title("Clearance along the path")
        return fig, ax
    x, d = np.asarray(clearance.x), np.asarray(clearance.distance)
    pairs = np.asarray(clearance.pair, dtype=int)
    names = clearance.pair_names
    ax.plot(x, d, "-", color="0.45", linewidth=1.0, zorder=2, gid="distance")
    colors = matplotlib.colormaps["tab10"]
    for n, p in enumerate(np.unique(pairs)):
        at = pairs == p
        a, b = names[p]
        ax.plot(x[at], d[at], "o", ms=3.5, color=colors(n % 10), zorder=3,
                label=f"{a} to {b}", gid=f"samples:{a}:{b}")
    required = clearance.required_m if required_m is None else float(required_m)
    if required > 0.0 or required_m is not None:
        ax.axhline(required, color="tab:orange", linestyle="--", linewidth=1.2,
                   label=f"required clearance {required:g} m", gid="required")
    if np.isfinite(clearance.lower_bound_m):
        ax.axhline(clearance.lower_bound_m, color="0.3", linestyle=":", linewidth=1.0,
                   label=f"certified lower bound {clearance.lower_bound_m:.4f} m",
                   gid="lower_bound")
    a, b = clearance.closest_pair
    ax.plot([clearance.closest_at], [clearance.min_clearance_m], "v", ms=9,
            color=CLOSEST_COLOR, zorder=4, gid="minimum",
            label=f"minimum {clearance.min_clearance_m:.4f} m")
    top = max(float(d.max()), required, 0.0)
    low = min(float(d.min()), clearance.lower_bound_m, required, 0.0)
    span = max(top - low, 1e-3)
    bottom = min(low - 0.08 * span, -0.1 * span)
    ax.set_ylim(bottom, top + 0.12 * span)
    ax.axhspan(bottom, 0.0, color="tab:red", alpha=0.12, zorder=0,
               label="collision (distance < 0)", gid="collision")
    if np.any(d < 0):
        ax.fill_between(x, d, 0.0, where=d < 0, color="tab:red", alpha=0.3, zorder=1)
    right = clearance.closest_at > 0.5 * (x.min() + x.max())
    ax.annotate(
        f"{clearance.min_clearance_m:.4f} m: {a} to {b}\nat {at_name} = "
        f"{clearance.closest_at:.3g} {unit}",
        xy=(clearance.closest_at, clearance.min_clearance_m),
        xytext=(-30 if right else 30, -32), textcoords="offset points", fontsize=8,
        ha="right" if right else "left", va="top", gid="minimum_label",
        bbox=dict(boxstyle="round,pad=0.2", facecolor="white", edgecolor="0.7"),
        arrowprops=dict(arrowstyle="->", color=CLOSEST_COLOR, linewidth=0.8))
    ax.set_title(f"Clearance along the path: {len(x)} samples, least "
                 f"{clearance.min_clearance_m:.4f} m")
    ax.legend(fontsize=7, loc="best", ncol=2)
    return fig, ax


__all__ = [
    "ClosestPair",
    "PlotClearance",
    "PlotScene",
    "PlotShapes",
    "ShapeColors",
    "ShapeGroup",
    "ShapeOutlines",
    "ShapeSurface",
    "ShapeSurfaces",
]
