"""Figures of the modes: the side-by-side comparison and a static-file
animation of the spacecraft and arm (matplotlib, GIF through Pillow).

The animation draws the robot's collision shapes (the spacecraft, the arm and
the payload; `spacebot.geometry.scene`), their outlines projected on the X-Z
plane of W, when the model has them, and otherwise the spacecraft's outline
(a rectangle) and the arm as a line through its joints."""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.animation import FuncAnimation, PillowWriter
from matplotlib.patches import Polygon

from spacebot.core.errors import ConfigError
from spacebot.core.files import atomic_write_bytes
from spacebot.system.model import rotation_from_paper_angles


def ArmPointsOverTime(robot, result, frames: int = 30) -> tuple[np.ndarray, np.ndarray]:
    """The base's corner outline and the arm's points in W over a simulation,
    at the samples at or after `frames` evenly spaced times: (t (F,) [s],
    points (F, P, 3) [m]): the base centre of mass, then each arm joint's
    child frame origin, then the end effector."""
    plant = robot.plant
    context = plant.CreateDefaultContext()
    # The first samples at or after evenly spaced times (the logs are not
    # evenly spaced).
    times = np.linspace(result.t[0], result.t[-1], frames)
    index = np.clip(np.searchsorted(result.t, times), 0, len(result.t) - 1)
    from pydrake.math import RigidTransform, RotationMatrix

    out = []
    for i in index:
        R = RotationMatrix(rotation_from_paper_angles(result.base_angles[i]))
        p_WBcm = result.base_position[i]
        X_WB = RigidTransform(R, p_WBcm - R.multiply(robot.p_BBcm_B))
        plant.SetPositions(context, robot.FullPositions(result.q[i], X_WB))
        points = [p_WBcm]
        for frame in [j.frame_on_child() for j in robot.arm_joints] + [
                robot.end_effector_frame]:
            points.append(plant.CalcPointsPositions(
                context, frame, np.zeros(3), plant.world_frame())[:, 0])
        out.append(points)
    return result.t[index], np.array(out)


def _base_outline(robot, angles, p_WBcm, half_length, radius):
    R = rotation_from_paper_angles(angles)
    corners = np.array([[half_length, 0, radius], [half_length, 0, -radius],
                        [-half_length, 0, -radius], [-half_length, 0, radius],
                        [half_length, 0, radius]])
    return p_WBcm + (R @ corners.T).T


def _base_pose(robot, angles, p_WBcm) -> np.ndarray:
    """X_WB (4x4) of the base from its paper angles and centre of mass."""
    R = rotation_from_paper_angles(angles)
    X = np.eye(4)
    X[:3, :3] = R
    X[:3, 3] = p_WBcm - R @ np.asarray(robot.p_BBcm_B, dtype=float)
    return X


def _scene_or_none(robot, scene):
    """The robot's scene when it has shapes to draw, else None."""
    if scene is None:
        from spacebot.planning.clearance import SceneOf

        try:
            scene = SceneOf(robot)
        except ConfigError:  # a shape clearance cannot handle: the outline then
            return None
    return scene if scene.shapes else None


def AnimateModes(robot, results: dict, path_stem: "str | os.PathLike",
                 frames: int = 30, half_length: float = 1.5, radius: float = 0.5,
                 scene=None):
    """Writes a GIF (``<path_stem>.gif``, Pillow) of the spacecraft and arm,
    one panel per simulation of results {title: SimulationResult}; returns its
    path.  Frames are evenly spaced in each run's own time.  Side view: the
    X-Z plane of W.

    With collision shapes (scene: a `spacebot.geometry.scene.RobotScene`;
    None: `spacebot.planning.clearance.SceneOf(robot)`), each shape (the
    spacecraft's, the arm's, the payload's) is drawn as the filled outline of
    its projection, in its colour, with the arm's joints as a thin line over
    them; without shapes, the spacecraft is a rectangle (half_length and
    radius [m]) and the arm a line through its joints."""
    titles = list(results)
    fig, axes = plt.subplots(1, len(titles), figsize=(2.6 * len(titles), 2.6),
                             squeeze=False)
    axes = axes[0]
    tracks = {title: ArmPointsOverTime(robot, results[title], frames) for title in titles}
    scene = _scene_or_none(robot, scene)
    # The shapes' outlines at every frame of every run, and the panels' extent.
    outlines = {}
    lo, hi = np.array([-2.0, -2.5]), np.array([4.0, 2.0])
    if scene is not None:
        from spacebot.plots.geometry import ShapeOutlines

        for title in titles:
            result, (t, _) = results[title], tracks[title]
            index = np.minimum(np.searchsorted(result.t, t), len(result.t) - 1)
            outlines[title] = [
                ShapeOutlines(scene, result.q[i],
                              _base_pose(robot, result.base_angles[i],
                                         result.base_position[i]))
                for i in index]
            points = np.vstack([o for frame in outlines[title] for _, o, _ in frame])
            margin = 0.1
            lo = np.minimum(lo, points.min(axis=0) - margin)
            hi = np.maximum(hi, points.max(axis=0) + margin)
    artists = []
    for ax, title in zip(axes, titles):
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.set_xlabel("X_W [m]")
        ax.set_ylabel("Z_W [m]")
        ax.set_title(title, fontsize=9)
        patches = []
        if scene is not None:
            for shape, outline, rgba in outlines[title][0]:
                patch = Polygon(outline, closed=True, facecolor=(*rgba[:3], 0.55),
                                edgecolor=tuple(0.6 * np.asarray(rgba[:3])),
                                linewidth=0.5, gid=f"shape:{shape.name}",
                                zorder=1 if shape.body == robot.base_body.name() else 2)
                ax.add_patch(patch)
                patches.append(patch)
        base_line, = ax.plot([], [], "k-")
        if scene is None:
            arm_line, = ax.plot([], [], "o-", color="tab:blue", ms=3)
        else:
            arm_line, = ax.plot([], [], "o-", color="0.15", ms=2, lw=0.6, zorder=3)
        tip_line, = ax.plot([], [], "-", color="tab:red", lw=0.8, zorder=4)
        label = ax.text(0.02, 0.95, "", transform=ax.transAxes, fontsize=8, va="top")
        artists.append((base_line, arm_line, tip_line, label, patches))

    def draw(f):
        for title, (base_line, arm_line, tip_line, label, patches) in zip(titles, artists):
            t, points = tracks[title]
            result = results[title]
            i = int(np.searchsorted(result.t, t[f]))
            i = min(i, len(result.t) - 1)
            if scene is None:
                outline = _base_outline(robot, result.base_angles[i],
                                        result.base_position[i], half_length, radius)
                base_line.set_data(outline[:, 0], outline[:, 2])
            else:
                for patch, (_, outline, _) in zip(patches, outlines[title][f]):
                    patch.set_xy(outline)
            arm_line.set_data(points[f, 1:, 0], points[f, 1:, 2])
            tip_line.set_data(points[: f + 1, -1, 0], points[: f + 1, -1, 2])
            label.set_text(f"t = {t[f]:.2f} s")
        return [a for group in artists for a in group[:4] + tuple(group[4])]

    fig.tight_layout()
    animation = FuncAnimation(fig, draw, frames=frames, blit=False)
    path = Path(f"{os.fspath(path_stem)}.gif")
    path.parent.mkdir(parents=True, exist_ok=True)
    with matplotlib.rc_context({"savefig.dpi": 80}):
        tmp = path.with_suffix(".tmp.gif")
        animation.save(tmp, writer=PillowWriter(fps=8))
    atomic_write_bytes(path, tmp.read_bytes())
    tmp.unlink()
    plt.close(fig)
    return path


def PlotModeComparison(comparison, ax=None):
    """Bars of the planned time [s] and the base's largest rotation [rad] per
    mode of a `spacebot.analysis.compare.ModeComparison`; returns (fig, ax) (two
    axes)."""
    summary = comparison.Summary()["results"]
    modes = list(summary)
    if ax is None:
        fig, ax = plt.subplots(1, 2, figsize=(7, 2.8))
    else:
        fig = ax[0].figure
    ax[0].bar(modes, [summary[m]["time_s"] for m in modes], color="tab:blue")
    ax[0].set_ylabel("planned time [s]")
    ax[1].bar(modes, [summary[m]["max_base_rotation_rad"] for m in modes],
              color="tab:orange")
    ax[1].set_ylabel("largest base rotation [rad]")
    ax[1].set_yscale("log")
    fig.tight_layout()
    return fig, ax


