"""Figures of the modes: the side-by-side comparison and a static-file
animation of the spacecraft and arm (matplotlib, GIF through Pillow)."""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.animation import FuncAnimation, PillowWriter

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


def AnimateModes(robot, results: dict, path_stem: "str | os.PathLike",
                 frames: int = 30, half_length: float = 1.5, radius: float = 0.5):
    """Writes a GIF (``<path_stem>.gif``, Pillow) of the spacecraft (its
    outline in the X-Z plane of W, half_length and radius [m]) and arm, one
    panel per simulation of results {title: SimulationResult}; returns its
    path.  Frames are evenly spaced in each run's own time."""
    titles = list(results)
    fig, axes = plt.subplots(1, len(titles), figsize=(2.6 * len(titles), 2.6),
                             squeeze=False)
    axes = axes[0]
    tracks = {title: ArmPointsOverTime(robot, results[title], frames) for title in titles}
    artists = []
    for ax, title in zip(axes, titles):
        ax.set_xlim(-2.0, 4.0)
        ax.set_ylim(-2.5, 2.0)
        ax.set_aspect("equal")
        ax.set_xlabel("X_W [m]")
        ax.set_ylabel("Z_W [m]")
        ax.set_title(title, fontsize=9)
        base_line, = ax.plot([], [], "k-")
        arm_line, = ax.plot([], [], "o-", color="tab:blue", ms=3)
        tip_line, = ax.plot([], [], "-", color="tab:red", lw=0.8)
        label = ax.text(0.02, 0.95, "", transform=ax.transAxes, fontsize=8, va="top")
        artists.append((base_line, arm_line, tip_line, label))

    def draw(f):
        for title, (base_line, arm_line, tip_line, label) in zip(titles, artists):
            t, points = tracks[title]
            result = results[title]
            i = int(np.searchsorted(result.t, t[f]))
            i = min(i, len(result.t) - 1)
            outline = _base_outline(robot, result.base_angles[i], result.base_position[i],
                                    half_length, radius)
            base_line.set_data(outline[:, 0], outline[:, 2])
            arm_line.set_data(points[f, 1:, 0], points[f, 1:, 2])
            tip_line.set_data(points[: f + 1, -1, 0], points[: f + 1, -1, 2])
            label.set_text(f"t = {t[f]:.2f} s")
        return [a for group in artists for a in group]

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


