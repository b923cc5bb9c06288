"""Checking a given motion against the limits (spacebot.analysis.check, issue 10).

The numbers are asserted against independent derivations: the closed form
1/c^2 of a time-scaled motion, the planners' own limit use, a bisection over
repeated checks, and the plan's own S(t) for projected joint trajectories.
"""

import dataclasses
import inspect
import json
import re

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from spacebot.analysis.check import CheckMotion  # noqa: E402
from spacebot.analysis.check_result import (  # noqa: E402
    DEFAULT_PATH_TOLERANCE,
    FEASIBILITY_TOLERANCE,
)
from spacebot.analysis.motion import (  # noqa: E402
    JointMotion,
    LoadMotion,
    Motion,
    ScaleMotion,
    TimingLaw,
)
from spacebot.cli import main  # noqa: E402
from spacebot.config.files import DEFAULT_SYSTEM_URL, MODELS_DIR  # noqa: E402
from spacebot.config.system import MotorConfig, load_system_config  # noqa: E402
from spacebot.core.errors import ConfigError  # noqa: E402
from spacebot.kinematics.solve import SolvePathKinematics  # noqa: E402
from spacebot.path.curves import LinePath, SplinePath  # noqa: E402
from spacebot.planning import LoadTask, MakePathProblem, Plan, PlanBdg  # noqa: E402
from spacebot.plots import check as check_plots  # noqa: E402
from spacebot.system.model import MakeSpaceRobot  # noqa: E402

REFERENCE_TASK = MODELS_DIR / "tasks" / "reference.yaml"
# The switching-point planner meets its limits to 1e-12; the issue asks for
# the optimal plan's worst ratio to be 1 within 1e-6.
RATIO_TOLERANCE = 1e-6
JOINTS = ["phi4", "phi5", "phi6"]


@pytest.fixture(scope="module")
def problem(robot):
    """The reference task (jet-bound: jets 1, 2, 6 bind) at N = 1000."""
    return LoadTask(REFERENCE_TASK, 1000, robot=robot)


@pytest.fixture(scope="module")
def optimal(problem):
    return PlanBdg(problem)


@pytest.fixture(scope="module")
def fast_check(problem, optimal):
    """The optimal plan run 5 % faster (t -> 0.95 t)."""
    return CheckMotion(problem, optimal.WithTimeScale(0.95), optimal_plan=optimal)


def _csv(path, header, rows):
    lines = [",".join(header)] + [",".join(f"{v:.17g}" for v in row) for row in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


# --- Must show ------------------------------------------------------------------


def test_optimal_plan_checks_feasible_with_ratio_one(problem, optimal):
    result = CheckMotion(problem, optimal, optimal_plan=optimal)
    assert result.feasible and result.first_violation is None
    assert result.worst_ratio == pytest.approx(1.0, abs=RATIO_TOLERANCE)
    # The same numbers as the planner's own limit use, on both ends of every
    # interval (the shared discrete model).
    assert result.worst_ratio == pytest.approx(optimal.LimitUse().max(), rel=1e-12)
    assert result.worst_limit in optimal.BindingLimits()
    assert result.min_time_scale == pytest.approx(1.0, abs=RATIO_TOLERANCE)
    assert result.optimal_time_s == pytest.approx(optimal.duration, rel=1e-12)
    # Feedforward: the plan's own T* at the grid.
    assert np.abs(result.Tstar).max(axis=0) == pytest.approx(optimal.PeakTstar(),
                                                            rel=1e-12)


def test_five_percent_faster_is_infeasible_by_one_over_095_squared(fast_check):
    # Jet-bound path (no torque-speed line): T* = m S''/c^2 + b S'^2/c^2, so the
    # use of every limit grows by exactly 1/0.95^2.
    r = fast_check
    assert not r.feasible
    assert r.worst_ratio == pytest.approx(1 / 0.95**2, rel=RATIO_TOLERANCE)
    assert r.worst_limit.startswith("jet")
    assert r.min_time_scale == pytest.approx(1 / 0.95, rel=RATIO_TOLERANCE)
    assert r.scaled_motion.duration == pytest.approx(r.optimal_time_s, rel=1e-6)
    f = r.first_violation
    assert f is not None and f.ratio > 1 + FEASIBILITY_TOLERANCE
    assert f.time_s <= r.worst.time_s and f.limit.startswith("jet")
    # By how much, in newtons: the jet's demand is 1/0.95^2 of its limit.
    limit = r.problem.dynamics.upper[0, r.limit_names.index(r.worst_limit)]
    assert abs(r.worst.demand) == pytest.approx(limit / 0.95**2, rel=RATIO_TOLERANCE)
    assert abs(r.worst.capability) == pytest.approx(limit, rel=1e-12)
    summary = r.Summary()
    assert summary["feasible"] is False
    assert summary["first_violation"]["limit"] == f.limit


def _assert_scale_is_tight(problem, motion, result):
    c = result.min_time_scale
    scaled = CheckMotion(problem, result.scaled_motion, compute_optimal=False)
    assert scaled.worst_ratio <= 1.0 and scaled.feasible
    # 1 % less time scale, and 1 % less slow-down: both violate a limit.
    for less in (0.99 * c, 1 + 0.99 * (c - 1)):
        again = CheckMotion(problem, ScaleMotion(motion, less), compute_optimal=False)
        assert again.worst_ratio > 1 and not again.feasible


def test_slow_down_fits_and_one_percent_less_does_not(problem, optimal, fast_check):
    motion = Motion("plan", plan=optimal.WithTimeScale(0.95))
    _assert_scale_is_tight(problem, motion, fast_check)


def test_slow_down_of_a_timing_law_file(problem, optimal, tmp_path):
    # An S(t) CSV of the 5 %-faster plan, read back as a C2 spline.
    fast = optimal.WithTimeScale(0.95)
    t = np.linspace(0.0, fast.duration, 120)
    s = fast.PathStateAt(t)[0]
    motion = LoadMotion(_csv(tmp_path / "timing.csv", ["t", "S"], np.c_[t, s]), problem)
    result = CheckMotion(problem, motion, compute_optimal=False)
    assert not result.feasible
    _assert_scale_is_tight(problem, motion, result)
    # The scaled motion, saved and read back, is the same motion.
    result.scaled_motion.Save(tmp_path / "slow.csv")
    again = CheckMotion(problem, LoadMotion(tmp_path / "slow.csv", problem),
                        compute_optimal=False)
    assert again.worst_ratio == pytest.approx(1.0 / (1 + 1e-9) ** 2, rel=1e-9)


def test_slow_down_with_a_torque_speed_line_matches_bisection():
    """With a torque-speed line the capability rises as the motion slows, so
    the scale is below sqrt(worst use); it must match a bisection over checks."""
    config = load_system_config(DEFAULT_SYSTEM_URL)
    config.motors = [MotorConfig(joint=j, free_speed_rad_s=1.2) for j in config.arm_joints]
    robot = MakeSpaceRobot(config)
    problem = MakePathProblem(
        robot, LinePath([2.0, 0.5, -0.6], [2.6, -0.5, -0.8]), 400, motor_torque_Nm=2.0
    )
    assert problem.dynamics.velocity_dependent
    optimal = PlanBdg(problem)
    motion = Motion("plan", plan=optimal.WithTimeScale(0.8))
    result = CheckMotion(problem, motion, optimal_plan=optimal)
    assert not result.feasible
    assert result.min_time_scale < np.sqrt(result.worst_ratio) * (1 - 1e-6)
    lo, hi = 1.0, 2.0
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        ok = CheckMotion(problem, ScaleMotion(motion, mid), compute_optimal=False)
        lo, hi = (lo, mid) if ok.worst_ratio <= 1 else (mid, hi)
    assert result.min_time_scale == pytest.approx(hi, rel=1e-8)
    _assert_scale_is_tight(problem, motion, result)


def test_trajectory_of_the_optimal_plan_checks_as_the_plan(problem, optimal):
    # The plan's exact piecewise-quadratic S(t) as a Drake trajectory: sampled
    # by segment (both ends with the segment's own S''), it is the plan.
    result = CheckMotion(problem, optimal.PathTrajectory(), optimal_plan=optimal)
    assert result.worst_ratio == pytest.approx(1.0, abs=RATIO_TOLERANCE)
    assert result.motion.kind == "timing"


def test_joint_trajectory_projects_onto_the_plan(problem, optimal, tmp_path):
    t = np.linspace(0.0, optimal.duration, 400)
    state = optimal.Evaluate(t)
    path = _csv(tmp_path / "joints.csv", ["t"] + JOINTS, np.c_[t, state["q"]])
    motion = LoadMotion(path, problem)
    assert motion.kind == "joints"
    result = CheckMotion(problem, motion, optimal_plan=optimal)
    # At the file's rows the spline is the plan's q: the projection gives the
    # plan's own S(t) there.
    rows = np.isin(result.t, t)
    s_plan = optimal.PathStateAt(result.t[rows])[0]
    assert result.s[rows] == pytest.approx(s_plan, abs=1e-9)
    # The joint trajectory through 400 samples is near the optimum (the C2
    # spline rounds off the jumps of S'' at the switching points).
    assert 1.0 < result.worst_ratio < 1.5
    # The Hermite joint trajectory of the plan itself checks to 1e-3.
    hermite = CheckMotion(problem, optimal.JointTrajectory(), optimal_plan=optimal)
    assert hermite.worst_ratio == pytest.approx(1.0, abs=1e-3)


def test_joint_trajectory_leaving_the_path_names_the_time(problem, optimal):
    t = np.linspace(0.0, optimal.duration, 200)
    q = optimal.Evaluate(t)["q"]
    t_leave = 1.0
    # From t_leave on, phi5 drifts off smoothly: 0.2 rad/s^2 (t - t_leave)^2,
    # about 1.5 m from the shoulder, so 1 mm off about 0.06 s later.
    q[:, 1] += 0.2 * np.maximum(t - t_leave, 0.0) ** 2
    with pytest.raises(ConfigError, match="leaves the task's path at t = ") as e:
        CheckMotion(problem, JointMotion(t, q, source="drift"), compute_optimal=False)
    named = float(re.search(r"at t = ([0-9.e+-]+) s", str(e.value)).group(1))
    assert t_leave < named < t_leave + 0.15


def test_joint_trajectory_on_the_other_elbow_branch_is_refused(problem, optimal):
    t = np.linspace(0.0, optimal.duration, 100)
    s = optimal.PathStateAt(t)[0]
    q = SolvePathKinematics(problem.robot, problem.path, s, -problem.elbow_sign).q
    with pytest.raises(ConfigError, match="inverse-kinematics branch"):
        CheckMotion(problem, JointMotion(t, q), compute_optimal=False)


def test_plan_on_another_grid_and_another_path(problem, robot):
    coarse = PlanBdg(LoadTask(REFERENCE_TASK, 300, robot=robot))
    result = CheckMotion(problem, coarse, compute_optimal=False)
    # Subdivided to the task's grid step; the coarse plan meets its limits
    # at its grid, in between it departs by O(ds^2).
    step = np.max(np.diff(problem.s))
    assert np.max(np.diff(np.unique(result.s))) <= step * (1 + 1e-9)
    assert result.worst_ratio == pytest.approx(1.0, abs=1e-2)
    other = PlanBdg(MakePathProblem(robot, LinePath([2.0, 0.5, -0.6], [2.6, -0.5, -0.8]),
                                    200))
    with pytest.raises(ConfigError, match="not the same path"):
        CheckMotion(problem, other, compute_optimal=False)


def test_plan_from_another_setting(problem):
    # Planned for jets 20 % stronger, checked against the task's: the binding
    # jets run at 1.2 times the task's limit (the motors stay far below theirs).
    jet_limit = problem.dynamics.upper[0, 0]
    strong = PlanBdg(problem.WithLimits(jet_force_N=1.2 * jet_limit))
    result = CheckMotion(problem, strong, compute_optimal=False)
    assert result.worst_ratio == pytest.approx(1.2, rel=1e-9)
    assert result.worst_limit.startswith("jet")
    assert result.min_time_scale == pytest.approx(np.sqrt(1.2), rel=1e-8)


def test_joint_trajectory_on_a_joint_space_path(robot):
    path = SplinePath([[0.5, 0.3, 1.2], [0.8, 0.6, 1.0], [1.1, 0.4, 0.7]], space="joint")
    joint_problem = MakePathProblem(robot, path, 600)
    optimal = PlanBdg(joint_problem)
    t = np.linspace(0.0, optimal.duration, 300)
    motion = JointMotion(t, optimal.Evaluate(t)["q"])
    result = CheckMotion(joint_problem, motion, optimal_plan=optimal)
    rows = np.isin(result.t, t)
    assert result.s[rows] == pytest.approx(optimal.PathStateAt(result.t[rows])[0],
                                           abs=1e-9)
    assert result.worst_limit in optimal.BindingLimits()


def test_timing_law_beyond_the_path_names_the_time(problem):
    length = problem.path.length
    t = np.linspace(0.0, 2.0, 21)
    with pytest.raises(ConfigError, match=r"leaves the path at t = ") as e:
        CheckMotion(problem, TimingLaw(t, (length + 0.01) * t / 2.0),
                    compute_optimal=False)
    named = float(re.search(r"at t = ([0-9.e+-]+) s", str(e.value)).group(1))
    # S(t) = (L + 0.01) t / 2 passes L + tolerance (1 mm) at this time; the
    # check names the first sample after it (sample step <= the grid step).
    crossing = 2.0 * (length + DEFAULT_PATH_TOLERANCE) / (length + 0.01)
    step = np.max(np.diff(problem.s)) / ((length + 0.01) / 2.0)
    assert crossing <= named <= crossing + step


# --- Bad input ------------------------------------------------------------------


@pytest.mark.parametrize(
    "text, needle",
    [
        ("t,S\n0,0\n0.2,0.1\n0.1,0.2\n0.3,0.3\n",
         r"times are not sorted: t = 0.2 s \(row 3\) is followed by t = 0.1 s \(row 4\)"),
        ("t,S\n0,0\n0.1,0.1\n0.1,0.2\n0.3,0.3\n",
         r"the time t = 0.1 s repeats \(rows 3 and 4\)"),
        ("t,phi4,phi6\n0,1,1\n0.1,1,1\n0.2,1,1\n", r"missing columns: .*missing phi5"),
        ("S,phi4\n0,1\n", r"missing the time column"),
        ("t,S\n0,0\n0.1,nan\n0.2,0.2\n", r"row 3, column 'S' is nan"),
        ("t,S\n1,0\n1,0.1\n1,0.2\n", r"spans zero time"),
        ("t,S\n0,0\n0.1,abc\n0.2,0.2\n", r"row 3, column 'S': not a number"),
        ("t,S\n0,0\n0.1,\n0.2,0.2\n", r"row 3 has no value for 'S'"),
        ("t,S\n0,0\n0.1,0.1\n", r"at least 3 rows"),
        ("", r"empty"),
    ],
    ids=["unsorted", "repeated", "missing-joint", "missing-time", "nan", "zero-span",
         "not-a-number", "empty-cell", "too-few", "empty-file"],
)
def test_bad_motion_files_give_one_clear_error(problem, tmp_path, text, needle):
    path = tmp_path / "motion.csv"
    path.write_text(text)
    with pytest.raises(ConfigError, match=needle) as e:
        LoadMotion(path, problem)
    assert str(path) in str(e.value)


def test_bad_samples_in_the_api(problem):
    with pytest.raises(ConfigError, match="sample 1 has a non-finite"):
        TimingLaw([0.0, 0.1, 0.2], [0.0, np.nan, 0.2])
    with pytest.raises(ConfigError, match="spans zero time"):
        JointMotion([0.0, 0.0, 0.0], np.zeros((3, 3)))
    with pytest.raises(ConfigError, match="1 row .* or 3 rows"):
        from pydrake.trajectories import PiecewisePolynomial

        CheckMotion(problem, PiecewisePolynomial.FirstOrderHold([0, 1], np.zeros((2, 2))))
    with pytest.raises(ConfigError, match="a plan is saved as .npz"):
        Motion("plan", plan=Plan.FromSpeeds(
            problem, np.ones(len(problem.s)), "test", "test")).Save("x.csv")


# --- command line -----------------------------------------------------------------


def test_cli_check_json_and_outputs(optimal, tmp_path, capsys):
    plan_file = tmp_path / "fast.npz"
    optimal.WithTimeScale(0.95).Save(plan_file)
    code = main([
        "check", str(REFERENCE_TASK), "--motion", str(plan_file), "--json",
        "--figure", str(tmp_path / "phase.png"), "--save-scaled",
        str(tmp_path / "slow.npz"), "--csv", str(tmp_path / "ff.csv"),
    ])
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    for key in ("feasible", "worst_ratio", "worst_limit", "worst_time_s",
                "min_time_scale", "first_violation", "optimal_time_s"):
        assert key in data
    assert data["feasible"] is False
    assert data["worst_ratio"] == pytest.approx(1 / 0.95**2, rel=RATIO_TOLERANCE)
    assert data["min_time_scale"] == pytest.approx(1 / 0.95, rel=RATIO_TOLERANCE)
    assert (tmp_path / "phase.png").exists() and (tmp_path / "phase.svg").exists()
    assert (tmp_path / "ff.csv").read_text().startswith("t_s,S,Sdot,Sddot,F_jet1_N")
    code = main(["check", str(REFERENCE_TASK), "--motion", str(tmp_path / "slow.npz"),
                 "--json"])
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    assert data["feasible"] is True and data["worst_ratio"] <= 1.0


def test_cli_check_bad_motion_is_one_line(tmp_path, capsys):
    path = tmp_path / "bad.csv"
    path.write_text("t,S\n0,0\n0.2,0.1\n0.1,0.2\n")
    assert main(["check", str(REFERENCE_TASK), "--motion", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not sorted" in err[0]
    assert main(["check", str(REFERENCE_TASK), "--motion", str(tmp_path / "no.csv")]) == 2
    assert "cannot read" in capsys.readouterr().err


# --- figures ------------------------------------------------------------------------


def test_check_figures_label_their_axes(fast_check):
    units = re.compile(r"\[[^\]]+\]")
    fig, ax = check_plots.PlotCheckPhasePlane(fast_check)
    assert units.search(ax.get_xlabel()) and units.search(ax.get_ylabel())
    fig, ax = check_plots.PlotCheckLimitUse(fast_check)
    assert units.search(ax.get_xlabel()) and units.search(ax.get_ylabel())
    top = max(line.get_ydata().max() for line in ax.get_lines()[:9])
    assert top == pytest.approx(fast_check.worst_ratio, rel=1e-12)
    fig, axes = check_plots.PlotCheckFeedforward(fast_check)
    assert all(units.search(a.get_ylabel()) for a in axes)


def test_public_functions_document_their_arguments():
    from spacebot.analysis import check

    for module in (check, check_plots):
        for name in module.__all__:
            function = getattr(module, name)
            if not inspect.isfunction(function):
                continue
            doc = inspect.getdoc(function) or ""
            assert doc, f"{name} has no docstring"
            for parameter in inspect.signature(function).parameters:
                assert parameter in doc, f"{name}: {parameter!r} undocumented"


def test_scale_motion_keeps_the_start(optimal):
    motion = TimingLaw([1.0, 2.0, 3.0, 4.0], [0.0, 0.1, 0.3, 0.4])
    slow = ScaleMotion(motion, 2.0)
    assert slow.start_time == 1.0 and slow.end_time == pytest.approx(7.0)
    assert slow.trajectory.value(3.0)[0, 0] == pytest.approx(0.1)
    plan = dataclasses.replace(optimal.WithTimeScale(2.0))
    assert plan.duration == pytest.approx(2 * optimal.duration)
    with pytest.raises(ConfigError, match="positive"):
        ScaleMotion(motion, 0.0)


def test_a_saved_plan_of_another_path_of_the_same_length_is_refused(robot, tmp_path):
    """A plan file records its path (joint angles at the grid): checked against a
    task whose path has the same length but lies elsewhere, it is refused."""
    line = LoadTask(MODELS_DIR / "tasks" / "line.yaml", 200, robot)
    plan_file = tmp_path / "line.npz"
    PlanBdg(line).Save(plan_file)
    shifted = tmp_path / "shifted.yaml"
    shifted.write_text(
        "path:\n  line: {start: [2.0, 0.5, -0.55], end: [2.6, -0.5, -0.75]}\n")
    other = LoadTask(shifted, 200, robot)
    assert other.path.length == pytest.approx(line.path.length, rel=1e-12)
    with pytest.raises(ConfigError, match=r"path differs from the task's at S = 0 \(by"):
        CheckMotion(other, LoadMotion(plan_file, other))
    # Its own task accepts it.
    assert CheckMotion(line, LoadMotion(plan_file, line)).feasible


# --- plans as CSV, the jets' summary (issue: check refuses what it judges) ----------


def test_timing_law_with_speeds_is_the_plan(problem, optimal, tmp_path):
    """Samples (t, S, S', S'') of a plan read as its piecewise-quadratic
    S(t): the plan's own verdict, where a spline through S alone rounds off
    the jumps of S'' and asks more of the limits."""
    law = TimingLaw(optimal.t, optimal.s, sdot=optimal.sdot, sddot=optimal.sddot_at_grid)
    result = CheckMotion(problem, law, optimal_plan=optimal)
    assert result.feasible
    assert result.worst_ratio == pytest.approx(1.0, abs=RATIO_TOLERANCE)
    spline = CheckMotion(problem, TimingLaw(optimal.t, optimal.s), compute_optimal=False)
    assert spline.worst_ratio > 1 + 1e-3
    # The feedforward CSV of the plan reads the same way; its S, S', S''
    # saved again by a scaled motion read back as the scaled plan.
    optimal.SaveFeedforwardCsv(tmp_path / "plan.csv")
    motion = LoadMotion(tmp_path / "plan.csv", problem)
    assert motion.columns == ["t_s", "S", "Sdot", "Sddot"]
    fast = ScaleMotion(motion, 1 / 1.01)
    fast.Save(tmp_path / "fast.csv")
    again = CheckMotion(problem, LoadMotion(tmp_path / "fast.csv", problem),
                        compute_optimal=False)
    assert again.worst_ratio == pytest.approx(1.0201, abs=RATIO_TOLERANCE)
    assert again.duration == pytest.approx(optimal.duration / 1.01, rel=1e-12)


def test_inconsistent_speeds(problem, optimal, tmp_path):
    sdot = optimal.sdot * 1.001
    with pytest.raises(ConfigError, match="do not describe a motion of constant S''"):
        TimingLaw(optimal.t, optimal.s, sdot=sdot, sddot=optimal.sddot_at_grid)
    with pytest.raises(ConfigError, match="both sdot and sddot"):
        TimingLaw(optimal.t, optimal.s, sdot=sdot)
    # In a file such columns are not the motion's: S alone is fitted.
    path = _csv(tmp_path / "m.csv", ["t", "S", "Sdot", "Sddot"],
                np.c_[optimal.t, optimal.s, sdot, optimal.sddot_at_grid])
    motion = LoadMotion(path, problem)
    assert motion.columns == ["t", "S"] and motion.values.shape[1] == 1


def test_six_two_way_jets_keep_their_forces_beyond_the_limits(problem, optimal):
    """The paper's six two-way jets: 1 % faster uses 1.0201 of the binding
    jet; the unique forces A^-1 W stay in the feedforward (beyond the limit
    there) and the summary says where the wrench is out of reach."""
    result = CheckMotion(problem, optimal.WithTimeScale(1 / 1.01), optimal_plan=optimal)
    assert not result.feasible
    assert result.worst_ratio == pytest.approx(1.0201, abs=RATIO_TOLERANCE)
    jets = problem.dynamics.jets
    assert np.isfinite(result.jet_forces).all()
    assert np.abs(result.jet_forces).max() == pytest.approx(1.0201 * jets.upper.max(),
                                                            rel=RATIO_TOLERANCE)
    summary = json.loads(json.dumps(result.Summary(), allow_nan=False))
    out = summary["unachievable_wrench"]
    assert out["samples"] >= 1 and out["worst_use"] == pytest.approx(result.worst_ratio)
    assert summary["total_impulse_Ns"] > 0
    assert summary["mode"] == "held" and "peak_wheel_torque_Nm" not in summary
