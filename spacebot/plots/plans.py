"""Figures of plans: the path in 3-D, the phase plane, actuator profiles.

The paper's Figs. 3-6: the manipulator path (`PlotPath3D`), the Limit Curve with
the optimal and conventional profiles (`PlotPhasePlane`), the joint motor
torques (`PlotJointTorques`) and the reaction jet forces (`PlotJetForces`)
along the path, plus the use of every limit (`PlotLimitUse`).

Every function takes result objects and ``ax=None`` (``axes=None`` for
multi-panel figures), draws into new axes when none are given, and returns
``(fig, ax)`` or ``(fig, axes)``; none calls ``plt.show()``; style and saving
are `spacebot.plots.common`'s.
"""

from __future__ import annotations

from typing import Optional, Sequence

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from spacebot.core.errors import ConfigError
from spacebot.core.limits import JET, MOTOR
from spacebot.planning.accuracy import PredictAccuracy
from spacebot.planning.limit_curve import CalcLimitCurve, LimitCurve
from spacebot.planning.plan import Plan
from spacebot.planning.problem import PathProblem
from spacebot.plots.common import NewAxes, NewPanels, SetEqualAxes3D


def _units(problem: Optional[PathProblem]) -> tuple[str, str]:
    """Units of S and S': metres for task-space paths, radians for joint paths."""
    unit = "m" if problem is None else problem.s_unit
    return unit, f"{unit}/s"


def _s_label(problem: Optional[PathProblem]) -> str:
    return f"path coordinate S [{_units(problem)[0]}]"


def _plan_label(plan: Plan) -> str:
    return f"{plan.method} {plan.duration:.3f} s"


def _problem(plan: Plan) -> PathProblem:
    if plan.problem is None:
        raise ConfigError("this plan has no problem attached (load it with one)")
    return plan.problem


# --- Fig. 3: the path in 3-D --------------------------------------------------


def _cylinder_wireframe(ax, center, length, diameter, count=24):
    """A cylinder along X_B: rings at both ends and lines along its side."""
    theta = np.linspace(0.0, 2.0 * np.pi, count + 1)
    r = 0.5 * diameter
    y, z = center[1] + r * np.cos(theta), center[2] + r * np.sin(theta)
    style = dict(color="0.55", linewidth=0.8)
    points = []
    for x in (center[0] - 0.5 * length, center[0] + 0.5 * length):
        ax.plot(np.full_like(theta, x), y, z, **style)
        points.append(np.column_stack([np.full_like(theta, x), y, z]))
    for k in range(0, count, 3):
        ax.plot(
            [center[0] - 0.5 * length, center[0] + 0.5 * length], [y[k], y[k]],
            [z[k], z[k]], **style,
        )
    return np.vstack(points)


def _arm_points(problem: PathProblem, q_arm: np.ndarray) -> np.ndarray:
    """Mount, joint and end-effector positions p_BX (M, 3) [m] at arm angles q_arm.

    One point per arm joint (the origin of its child frame) and the end
    effector, by the plant's forward kinematics, in the base body frame B.
    Consecutive coincident points (e.g. the roll and shoulder joints) merge.
    """
    robot = problem.robot
    plant = robot.plant
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, robot.FullPositions(q_arm))
    frame_B = robot.base_body.body_frame()
    frames = [joint.frame_on_child() for joint in robot.arm_joints]
    frames.append(robot.end_effector_frame)
    points = [
        plant.CalcPointsPositions(context, frame, np.zeros(3), frame_B)[:, 0]
        for frame in frames
    ]
    merged = [points[0]]
    for p in points[1:]:
        if np.linalg.norm(p - merged[-1]) > 1e-9:
            merged.append(p)
    return np.array(merged)


def PlotPath3D(
    problem: PathProblem,
    plan: Optional[Plan] = None,
    ax: Optional[Axes] = None,
    arm_samples: int = 5,
    spacecraft_length_m: float = 3.0,
    spacecraft_diameter_m: float = 1.0,
    jet_arrow_m: float = 0.4,
) -> tuple[Figure, Axes]:
    """The end-effector path, the spacecraft, its jets and the arm, in frame B.

    The paper's Fig. 3.  Draws p_BE (N, 3) [m] along the path, the spacecraft
    as a cylinder wireframe along X_B centred at the base centre of mass, each
    jet as an arrow at its point p_BJ = p_BcmJ_B + p_BBcm_B along its
    direction u_B, and the arm (mount, elbow, end effector) at a few poses.

    problem: the PathProblem (its robot, grid and path kinematics).
    plan: optional; with a plan the arm poses are at equally spaced times and
        labelled with them, without one at equally spaced S.
    ax: a 3-D matplotlib Axes (projection="3d") to draw into, or None.
    arm_samples: number of arm poses drawn (>= 2 includes both path ends).
    spacecraft_length_m, spacecraft_diameter_m: size of the drawn cylinder [m].
        Drawing only: the models hold the spacecraft's mass and inertia, not
        its shape; the defaults are the paper's 3 m by 1 m.
    jet_arrow_m: drawn length of the jet arrows [m] (drawing only).
    Returns (fig, ax).
    """
    fig, ax, created = NewAxes(ax, (8.0, 6.2), projection="3d")
    robot = problem.robot
    kin = problem.dynamics.kinematics
    s_unit = _units(problem)[0]
    drawn = [kin.p_BE]

    p_BBcm = np.asarray(robot.p_BBcm_B, dtype=float)
    drawn.append(
        _cylinder_wireframe(ax, p_BBcm, spacecraft_length_m, spacecraft_diameter_m)
    )
    ax.plot([], [], [], color="0.55", linewidth=0.8, label="spacecraft (drawing)")

    p_BJ = robot.p_BcmJ_B + p_BBcm
    arrows = robot.u_B * jet_arrow_m
    ax.quiver(
        p_BJ[:, 0], p_BJ[:, 1], p_BJ[:, 2], arrows[:, 0], arrows[:, 1], arrows[:, 2],
        color="tab:red", linewidth=1.2, arrow_length_ratio=0.25, label="jet (+ force)",
    )
    for name, p, a in zip(robot.jet_names, p_BJ, arrows):
        # Off the cylinder's axis: beyond the arrow's tip, pushed outward so
        # that jets at one station (jet2, jet3) keep apart.  On the axis:
        # behind the arrow's base, clear of the other jets' labels.
        radial = (p - p_BBcm) * [0.0, 1.0, 1.0]
        if np.linalg.norm(radial) > 1e-9:
            at = p + 1.1 * a + 0.15 * radial / np.linalg.norm(radial)
        else:
            at = p - 0.35 * a
        ax.text(at[0], at[1], at[2], name, color="tab:red", fontsize=7,
                ha="center", va="center")
    drawn += [p_BJ, p_BJ + arrows]

    if arm_samples > 0:
        if plan is not None:
            times = np.linspace(0.0, plan.duration, arm_samples)
            q_samples = plan.Evaluate(times)["q"]
            labels = [f"t = {t:.2f} s" for t in times]
        else:
            ks = np.unique(np.linspace(0, len(problem.s) - 1, arm_samples).round())
            ks = ks.astype(int)
            q_samples = kin.q[ks]
            labels = [f"S = {problem.s[k]:.2f} {s_unit}" for k in ks]
        colors = plt.get_cmap("viridis")(np.linspace(0.0, 0.85, len(q_samples)))
        for q_arm, label, color in zip(q_samples, labels, colors):
            points = _arm_points(problem, q_arm)
            ax.plot(
                points[:, 0], points[:, 1], points[:, 2], "-o", color=color,
                markersize=3, linewidth=2.0, label=f"arm at {label}",
            )
            drawn.append(points)

    ax.plot(
        kin.p_BE[:, 0], kin.p_BE[:, 1], kin.p_BE[:, 2], color="black", linewidth=2.2,
        label=f"end-effector path ({problem.s[-1] - problem.s[0]:.2f} {s_unit})",
    )
    ax.scatter(*kin.p_BE[0], color="tab:green", s=25, label="start", depthshade=False)
    ax.scatter(*kin.p_BE[-1], color="tab:purple", s=25, label="end", depthshade=False)

    SetEqualAxes3D(ax, np.vstack(drawn), margin=0.05, zoom=1.1)
    ax.set_xlabel("$X_B$ [m]")
    ax.set_ylabel("$Y_B$ [m]")
    ax.set_zlabel("$Z_B$ [m]")
    title = f"End-effector path of task '{problem.name}' in the spacecraft frame B"
    if plan is not None:
        title += f"\n{plan.method} plan, {plan.duration:.3f} s"
    ax.set_title(title)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, 0.02), ncol=3, fontsize=7)
    if created:
        ax.view_init(elev=24, azim=-42)
    return fig, ax


# --- Fig. 4: the phase plane --------------------------------------------------


def PlotPhasePlane(
    plans: "Plan | Sequence[Plan]",
    limit_curve: Optional[LimitCurve] = None,
    ax: Optional[Axes] = None,
) -> tuple[Figure, Axes]:
    """The Limit Curve and each plan's profile S'(S) in the phase plane.

    The paper's Fig. 4.  plans: one Plan or several (e.g. optimal and
    conventional) on the same path; each profile is drawn through its grid
    points, S (N,) [m] against S' (N,) [m/s], labelled with its method and time.
    Switching points (``plan.diagnostics.switching_points``, S values) are marked
    on the Limit Curve.
    limit_curve: the LimitCurve to draw; None takes it from the first plan's
        ``diagnostics.limit_curve`` or computes it from the first plan's problem.
    ax: a matplotlib Axes to draw into, or None.
    Returns (fig, ax).
    """
    plans = [plans] if isinstance(plans, Plan) else list(plans)
    if not plans:
        raise ValueError("PlotPhasePlane needs at least one plan")
    if limit_curve is None:
        limit_curve = next(
            (p.diagnostics.limit_curve for p in plans
             if p.diagnostics.limit_curve is not None), None
        )
    if limit_curve is None:
        limit_curve = CalcLimitCurve(_problem(plans[0]).dynamics)
    problem = plans[0].problem
    s_unit, v_unit = _units(problem)
    fig, ax, _ = NewAxes(ax, (9.0, 4.2))

    # Where the Limit Curve is unbounded (no limit binds) it is not drawn.
    curve = np.where(np.isfinite(limit_curve.sdot), limit_curve.sdot, np.nan)
    curve_top = float(np.nanmax(curve)) if np.any(np.isfinite(curve)) else 0.0
    profile_top = max(float(np.max(p.sdot)) for p in plans)
    # A Limit Curve that shoots up (near a dynamic singularity) would flatten
    # the profiles: the view stops at three times the fastest profile.
    top = max(curve_top, profile_top)
    if profile_top > 0:
        top = min(top, 3.0 * profile_top)
    top = 1.08 * top if top > 0 else 1.0
    ax.plot(limit_curve.s, curve, color="black", linewidth=2.0, label="Limit Curve")
    ax.fill_between(
        limit_curve.s, curve, max(top, curve_top), color="0.85",
        label="inadmissible (above the Limit Curve)",
    )
    styles = ["-", "--", "-.", ":"]
    colors = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple"]
    for i, plan in enumerate(plans):
        ax.plot(
            plan.s, plan.sdot, styles[i % len(styles)], color=colors[i % len(colors)],
            label=_plan_label(plan), gid=f"profile:{plan.method}",
        )
        switches = np.asarray(plan.diagnostics.switching_points, dtype=float)
        if switches.size:
            on_curve = np.interp(switches, limit_curve.s, curve)
            # A switching point the profile passes through is active; others are
            # candidates the final profile stays below.
            active = np.isclose(
                np.interp(switches, plan.s, plan.sdot), on_curve, rtol=1e-3, atol=1e-9
            )
            color = colors[i % len(colors)]
            for mask, face, what in (
                (active, color, "switching points"),
                (~active, "white", "switching-point candidates off the profile"),
            ):
                if np.any(mask):
                    ax.plot(
                        switches[mask], on_curve[mask], "o", color=color,
                        markerfacecolor=face, markersize=6, markeredgewidth=1.5,
                        label=f"{what} ({plan.method})", zorder=5,
                    )
    ax.set_ylim(0.0, top)
    ax.set_xlim(limit_curve.s[0], limit_curve.s[-1])
    ax.set_xlabel(f"path coordinate S [{s_unit}]")
    ax.set_ylabel(f"path speed S' [{v_unit}]")
    name = f" of task '{problem.name}'" if problem is not None else ""
    ax.set_title(f"Phase plane{name}: Limit Curve and profiles")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return fig, ax


# --- Figs. 5 and 6: actuator profiles -------------------------------------------


def _interval_ends(plan: Plan) -> tuple[np.ndarray, np.ndarray]:
    """T* at both ends of every interval: S (2(N-1),) [m] and T* (2(N-1), K).

    On interval k the plan holds S'' = S''_k, so T* starts at
    m_k S''_k + b_k S'_k^2 and ends at m_{k+1} S''_k + b_{k+1} S'_{k+1}^2; where
    S'' changes, T* jumps at the grid point.  Rows alternate start, end.
    """
    dyn = _problem(plan).dynamics
    start = dyn.m[:-1] * plan.sddot[:, None] + dyn.b[:-1] * (plan.sdot[:-1] ** 2)[:, None]
    end = dyn.m[1:] * plan.sddot[:, None] + dyn.b[1:] * (plan.sdot[1:] ** 2)[:, None]
    s = np.column_stack([plan.s[:-1], plan.s[1:]]).ravel()
    T = np.stack([start, end], axis=1).reshape(-1, start.shape[1])
    return s, T


def _plot_actuators(plan, axes, values, names, quantity, unit, ncols, panel, title):
    """values: (s_ends (2(N-1),), T (2(N-1), n), lower (N, n), upper (N, n))."""
    problem = _problem(plan)
    s_ends, T, lower, upper = values
    columns = list(range(T.shape[1]))
    fig, axes, created = NewPanels(axes, len(columns), ncols, panel)
    for ax, col, name in zip(axes, columns, names):
        # Limits below the profile, so that a profile riding a limit shows.
        ax.plot(plan.s, upper[:, col], "--", color="tab:red", linewidth=1.0,
                label="limits", zorder=2)
        ax.plot(plan.s, lower[:, col], "--", color="tab:red", linewidth=1.0, zorder=2)
        ax.plot(s_ends, T[:, col], color="tab:blue", label=f"{quantity} ({plan.method})",
                zorder=3)
        span = max(np.max(np.abs(upper[:, col])), np.max(np.abs(lower[:, col])),
                   np.max(np.abs(T[:, col])))
        ax.set_ylim(-1.15 * span, 1.15 * span)
        ax.set_xlim(plan.s[0], plan.s[-1])
        peak = np.max(np.abs(T[:, col]))
        ax.set_title(f"{name}: peak |{quantity}| {peak:.3g} {unit}", fontsize=9)
        ax.set_ylabel(f"{quantity} [{unit}]")
        ax.set_xlabel(_s_label(problem))
        ax.grid(True, alpha=0.35)
    if created:
        fig.suptitle(f"{title} of task '{problem.name}', {_plan_label(plan)} plan")
        handles, labels = axes[0].get_legend_handles_labels()
        fig.legend(handles[::-1], labels[::-1], loc="outside lower center", ncol=2)
    else:
        handles, labels = axes[0].get_legend_handles_labels()
        axes[0].legend(handles[::-1], labels[::-1], loc="best", fontsize=7)
    return fig, axes


def PlotJointTorques(plan: Plan, axes=None) -> tuple[Figure, np.ndarray]:
    """Each joint motor's torque T*(S) [N·m] along the path, with its limits.

    The paper's Fig. 5: one panel per motor, torque against S [m] at both ends
    of every grid interval (S'' is constant on an interval, so T* may jump at a
    grid point); the lower and upper limits as dashed lines.
    plan: the Plan (with its problem attached).
    axes: a sequence of one matplotlib Axes per motor (na), or None.
    Returns (fig, axes) with axes an array (na,).
    """
    dyn = _problem(plan).dynamics
    columns = [k for k, g in enumerate(dyn.row_groups) if g == MOTOR]
    names = [f"motor {dyn.limit_names[c]}" for c in columns]
    s_ends, T = _interval_ends(plan)
    lower, upper = plan.LimitsAtGrid()
    values = (s_ends, T[:, columns], lower[:, columns], upper[:, columns])
    return _plot_actuators(
        plan, axes, values, names, "torque", "N·m", 1, (6.5, 1.9),
        "Joint motor torques"
    )


def PlotJetForces(plan: Plan, axes=None) -> tuple[Figure, np.ndarray]:
    """Each reaction jet's force [N] along the path, with its limits.

    The paper's Fig. 6: one panel per jet, the planned (minimum-propellant)
    force against S [m] at both ends of every grid interval; the lower and
    upper limits as dashed lines.
    plan: the Plan (with its problem attached).
    axes: a sequence of one matplotlib Axes per jet (nj), or None.
    Returns (fig, axes) with axes an array (nj,).
    """
    jets = _problem(plan).dynamics.jets
    s_ends = np.column_stack([plan.s[:-1], plan.s[1:]]).ravel()
    F = plan.JetForcesAtIntervalEnds().reshape(-1, jets.num_jets)
    N = plan.num_points
    values = (s_ends, F, np.tile(jets.lower, (N, 1)), np.tile(jets.upper, (N, 1)))
    return _plot_actuators(
        plan, axes, values, list(jets.names), "force", "N", 2, (3.6, 1.9),
        "Reaction jet forces"
    )


def PlotLimitUse(plan: Plan, ax: Optional[Axes] = None) -> tuple[Figure, Axes]:
    """Demand over capability of every limit along the path.

    `Plan.LimitUse` (N, K) against S [m]: at each grid point and limit,
    T*/upper where T* >= 0 and T*/lower where T* < 0, so 1 means the limit is
    reached (values above 10 are drawn at 10).  Jets solid, motors dashed.
    plan: the Plan (with its problem attached).
    ax: a matplotlib Axes to draw into, or None.
    Returns (fig, ax).
    """
    problem = _problem(plan)
    use = plan.LimitUse()
    groups = problem.dynamics.row_groups
    fig, ax, _ = NewAxes(ax, (7.0, 4.0))
    colors = plt.get_cmap("tab10")(np.arange(use.shape[1]) % 10)
    for k, (name, kind) in enumerate(zip(plan.limit_names, groups)):
        label = name if name.startswith(kind) else f"{kind} {name}"
        ax.plot(
            plan.s, np.minimum(use[:, k], 10.0), "-" if kind == JET else "--",
            color=colors[k], linewidth=1.3, label=label,
        )
    # On top of the traces (a saturated jet runs along it), dotted so that
    # the trace under it still shows.
    ax.axhline(1.0, color="black", linestyle=":", linewidth=1.6, label="capability",
               zorder=3)
    top = float(np.max(np.minimum(use, 10.0)))
    ax.set_ylim(0.0, max(1.1, 1.05 * top))
    ax.set_xlim(plan.s[0], plan.s[-1])
    ax.set_xlabel(_s_label(problem))
    ax.set_ylabel("demand / capability [-]")
    ax.set_title(
        f"Use of each limit, task '{problem.name}', {_plan_label(plan)} plan"
    )
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    return fig, ax


def PlotAccuracyShares(plan: Plan, ax: Optional[Axes] = None) -> tuple[Figure, Axes]:
    """Each interval's share of the plan's predicted errors [m] against S
    (`spacebot.planning.accuracy.PredictAccuracy`; log scale): where the
    feedforward misses the forces the motion needs, and where a refined grid
    splits.  Returns (fig, ax)."""
    accuracy = PredictAccuracy(plan)
    if accuracy is None:
        raise ConfigError("no accuracy prediction with the jets off")
    fig, ax, _ = NewAxes(ax, (7.0, 3.4))
    middle = 0.5 * (plan.s[1:] + plan.s[:-1])
    ax.semilogy(middle, np.maximum(accuracy.share, 1e-18), linewidth=1.0,
                label=f"{len(plan.s)} points: predicted drift "
                f"{accuracy.base_drift_m:.2g} m, path {accuracy.path_error_m:.2g} m")
    ax.set_xlabel(_s_label(plan.problem))
    ax.set_ylabel("share of the predicted error [m]")
    ax.set_title("Where the plan's feedforward misses the motion")
    ax.legend(fontsize=8)
    return fig, ax


__all__ = [
    "PlotAccuracyShares",
    "PlotJetForces",
    "PlotJointTorques",
    "PlotLimitUse",
    "PlotPath3D",
    "PlotPhasePlane",
]
