"""The catalogue of bad inputs: every entry point, one clear error each.

Each case feeds spacebot one bad input -- a task or system file written into a
temporary folder, a bad argument of the Python API, or a command line -- and
says which exception type it must raise (one per kind of problem,
`spacebot.core.errors`) and which fragments of the message name the problem (the
file, the key, the value or the point of the path).  Command lines must exit
with code 2 and print exactly one line on stderr, no traceback.

docs/make_errors_table.py runs the same catalogue and writes docs/errors.md,
the table of these errors with the messages as printed.  System-file cases
already in tests/test_model.py (unknown keys, missing jets and forces,
non-positive forces, zero-length directions, jets along one axis, malformed
YAML, SDFormat effort limits, a missing model file, an unknown joint) are not
repeated here; the table lists them from there.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import os
import re
from pathlib import Path
from typing import Callable

import numpy as np
import pytest

from spacebot import cli
from spacebot.analysis.motion import LoadMotion
from spacebot.config.files import MODELS_DIR
from spacebot.config.studies import MassModelConfig, load_mass_model
from spacebot.config.system import load_system_config
from spacebot.core.errors import (
    CollisionError,
    ConfigError,
    InfeasibleError,
    OutputError,
    SingularityError,
    UnreachableError,
)
from spacebot.path.curves import LinePath, SplinePath
from spacebot.planning import (
    AccuracyTarget,
    MakePathProblem,
    Plan,
    PlanBdg,
    PlanConventional,
    PlanConvex,
    PlanPath,
)
from spacebot.planning.problem import LoadTask
from spacebot.search import LoadTask as SearchLoadTask
from spacebot.simulation.options import SimulationOptions
from spacebot.simulation.run import Simulate
from spacebot.sizing import JET, LightestDesign, MakeSizingTasks, SizeLimit
from spacebot.system.model import MakeSpaceRobot

PAPER_SYSTEM = MODELS_DIR / "paper_system.yaml"
REFERENCE_TASK = MODELS_DIR / "tasks" / "reference.yaml"
REFERENCE_RCS16 = MODELS_DIR / "tasks" / "reference_rcs16.yaml"
USAGE = None  # a command-line usage error, reported by argparse
LINE = "path:\n  line: {start: [2.0, 0.5, -0.6], end: [2.6, -0.5, -0.8]}\n"
GRID = 200  # grid points for task-file cases (fine enough for every path here)


@dataclasses.dataclass
class Context:
    """What a case may use: a fresh folder and the paper's robot."""

    tmp: Path
    robot: object

    def write(self, text: "str | bytes", name: str = "task.yaml") -> Path:
        path = self.tmp / name
        if isinstance(text, bytes):
            path.write_bytes(text)
        else:
            path.write_text(text)
        return path

    def task(self, text: str, num_points: int = GRID):
        """LoadTask of a task file with this text (on the paper's robot)."""
        return LoadTask(self.write(text), num_points, robot=self.robot)

    def system(self, text: str):
        """MakeSpaceRobot of a system file with this text."""
        return MakeSpaceRobot(self.write(text, "system.yaml"))

    def paper_system(self, old: str, new: str, count: int = 1) -> str:
        text = PAPER_SYSTEM.read_text()
        assert old in text, old
        return text.replace(old, new, count)

    def line_problem(self, num_points: int = 50, **kwargs):
        path = LinePath([2.0, 0.5, -0.6], [2.6, -0.5, -0.8])
        return MakePathProblem(self.robot, path, num_points, **kwargs)

    def saved_plan(self) -> Path:
        plan = PlanBdg(self.line_problem())
        path = self.tmp / "plan.npz"
        plan.Save(path)
        return path


@dataclasses.dataclass
class Case:
    """One bad input.  run(ctx) makes the call (API) or returns argv (CLI)."""

    id: str
    entry: str  # the entry point: "task file", "system file", "API", "CLI"
    bad: str  # the bad input, in a few words
    run: Callable[[Context], object]
    # The exception type; for CLI cases the one behind the line, or USAGE for
    # argparse's own usage errors (no spacebot exception).
    error: "type | None"
    fragments: tuple[str, ...]

    @property
    def is_cli(self) -> bool:
        return self.entry == "CLI"


def _task_case(id, bad, text, error, *fragments, num_points=GRID):
    return Case(id, "task file", bad, lambda c: c.task(text, num_points), error,
                ("task.yaml",) + fragments)


def _system_case(id, bad, old, new, error, *fragments, count=1):
    return Case(id, "system file", bad,
                lambda c: c.system(c.paper_system(old, new, count)), error,
                ("system.yaml",) + fragments)


def _line(start="[2.0, 0.5, -0.6]", end="[2.6, -0.5, -0.8]", extra=""):
    return f"path:\n  line: {{start: {start}, end: {end}}}\n{extra}"


def _spline(points: str, extra=""):
    return f"path:\n  spline:\n    waypoints: {points}\n{extra}"


ARC = "path:\n  arc: {{center: [2.4, 0.0, 0.0], start: {start}, axis: {axis}{angle}}}\n"


def _arc(start="[2.4, 0.8, -0.6]", axis="[1.0, 0.0, 0.0]", angle=", angle_rad: 2.0"):
    return ARC.format(start=start, axis=axis, angle=angle) + "elbow_sign: -1\n"


# An arc on the sphere of radius 1.99999 m about the shoulder (1.5, 0, 0): the
# arm is stretched to within |sin phi6| = 0.006 of straight all along it.
STRETCHED = (
    "path:\n  arc: {center: [1.5, 0.0, 0.0], start: [3.099992, 0.0, -1.199994], "
    "axis: [0.0, 1.0, 0.0], angle_rad: 0.3}\n"
)

TASK_CASES = [
    # --- the file itself
    Case("task-missing-file", "task file", "no such file",
         lambda c: LoadTask(c.tmp / "nowhere.yaml", GRID, robot=c.robot), ConfigError,
         ("nowhere.yaml", "no such file")),
    Case("task-is-a-folder", "task file", "a folder instead of a file",
         lambda c: LoadTask(c.tmp, GRID, robot=c.robot), ConfigError,
         ("is a folder, not a file",)),
    Case("task-binary", "task file", "not text (binary bytes)",
         lambda c: LoadTask(c.write(b"\xff\xfe\x00path"), GRID, robot=c.robot),
         ConfigError, ("task.yaml", "not a text file")),
    _task_case("task-malformed-yaml", "malformed YAML (unclosed bracket)",
               "path: {line: {start: [2.0, 0.5, -0.6], end: [2.6, -0.5\n", ConfigError,
               "malformed YAML", "line 1"),
    _task_case("task-tab-indent", "malformed YAML (tab indentation)",
               "path:\n\tline: {}\n", ConfigError, "malformed YAML", "'\\t'"),
    _task_case("task-empty", "empty file", "", ConfigError, "empty"),
    _task_case("task-root-list", "a list instead of keys", "- 1\n- 2\n", ConfigError,
               "mapping of keys", "a list"),
    _task_case("task-root-scalar", "a bare word instead of keys", "hello\n",
               ConfigError, "mapping of keys", "'hello'"),
    # --- keys
    _task_case("task-unknown-key", "unknown top-level key", LINE + "colour: red\n",
               ConfigError, "colour", "unknown"),
    _task_case("task-unknown-line-key", "unknown key inside path.line",
               _line(end="[2.6, -0.5, -0.8], via: [1, 2, 3]"), ConfigError, "via"),
    _task_case("task-unknown-path-kind", "unknown kind of path",
               "path: {circle: {start: [2.0, 0.5, -0.6]}}\n", ConfigError, "circle"),
    _task_case("task-duplicate-key", "a key given twice",
               LINE + "elbow_sign: 1\nelbow_sign: -1\n", ConfigError, "elbow_sign",
               "twice", "line 4"),
    _task_case("task-no-path", "no path", "path: {}\n", ConfigError, "exactly one",
               "none"),
    _task_case("task-two-paths", "two kinds of path at once",
               "path:\n  line: {start: [2.0, 0.5, -0.6], end: [2.6, -0.5, -0.8]}\n"
               "  spline: {waypoints: [[2.0, 0.0, 0.0], [2.5, 0.0, 0.0]]}\n",
               ConfigError, "exactly one", "'line', 'spline'"),
    # --- wrong types
    _task_case("task-point-is-word", "a word for a point", _line(start="abc"),
               ConfigError, "path.line.start", "expected a list", "'abc'"),
    _task_case("task-coordinate-is-word", "a word for a coordinate",
               _line(start="[2.0, x, -0.6]"), ConfigError, "path.line.start[1]",
               "expected a number", "'x'"),
    _task_case("task-point-two-numbers", "a point of 2 numbers",
               _line(start="[2.0, 0.5]"), ConfigError, "path.line.start", "3 numbers"),
    _task_case("task-elbow-word", "elbow_sign a word", LINE + "elbow_sign: up\n",
               ConfigError, "elbow_sign", "expected an integer", "'up'"),
    _task_case("task-elbow-fraction", "elbow_sign 1.5", LINE + "elbow_sign: 1.5\n",
               ConfigError, "elbow_sign", "expected an integer", "'1.5'"),
    _task_case("task-elbow-zero", "elbow_sign 0", LINE + "elbow_sign: 0\n",
               ConfigError, "elbow_sign must be +1 or -1", "got 0"),
    _task_case("task-limit-word", "a word for a limit",
               LINE + "limits: {jet_force_N: lots}\n", ConfigError,
               "limits.jet_force_N", "expected a number", "'lots'"),
    # --- NaN and infinity
    _task_case("task-nan-start", "NaN in a line's start",
               _line(start="[.nan, 0.5, -0.6]"), ConfigError, "path.line.start",
               "finite", "nan"),
    _task_case("task-inf-end", "infinity in a line's end",
               _line(end="[.inf, -0.5, -0.8]"), ConfigError, "path.line.end", "finite",
               "inf"),
    _task_case("task-nan-waypoint", "NaN in a waypoint",
               _spline("[[2.0, 0.5, -0.6], [2.3, .nan, -0.7], [2.6, -0.5, -0.8]]"),
               ConfigError, "path.spline.waypoints", "finite"),
    _task_case("task-nan-joint-waypoint", "NaN in a joint waypoint",
               "path: {joint_spline: {waypoints: [[0.1, 0.2, .nan], [0.3, 0.4, 0.5]]}}\n",
               ConfigError, "path.joint_spline.waypoints", "finite"),
    _task_case("task-nan-jet-limit", "NaN jet limit",
               LINE + "limits: {jet_force_N: .nan}\n", ConfigError,
               "limits.jet_force_N", "positive", "nan"),
    _task_case("task-inf-motor-limit", "infinite motor limit",
               LINE + "limits: {motor_torque_Nm: .inf}\n", ConfigError,
               "limits.motor_torque_Nm", "positive", "inf"),
    _task_case("task-nan-start-speed", "NaN start speed", LINE + "start_speed: .nan\n",
               ConfigError, "start_speed", "nan"),
    _task_case("task-inf-end-speed", "infinite end speed", LINE + "end_speed: .inf\n",
               ConfigError, "end_speed", "inf"),
    # --- negative or zero limits
    _task_case("task-zero-jet-limit", "jet limit 0", LINE + "limits: {jet_force_N: 0}\n",
               ConfigError, "limits.jet_force_N", "positive", "0"),
    _task_case("task-negative-motor-limit", "motor limit -3",
               LINE + "limits: {motor_torque_Nm: -3}\n", ConfigError,
               "limits.motor_torque_Nm", "positive", "-3"),
    _task_case("task-negative-speed", "end speed -0.1", LINE + "end_speed: -0.1\n",
               ConfigError, "end_speed", ">= 0", "-0.1"),
    # --- empty, one-point, zero-length paths, repeated waypoints
    _task_case("task-zero-length-line", "line with start = end",
               _line(end="[2.0, 0.5, -0.6]"), ConfigError, "path.line", "zero length"),
    _task_case("task-sub-nanometre-line", "line of 1e-10 m",
               _line(end="[2.0000000001, 0.5, -0.6]"), ConfigError, "zero length"),
    _task_case("task-empty-spline", "spline with no waypoints", _spline("[]"),
               ConfigError, "path.spline.waypoints", "at least 2 points", "got 0"),
    _task_case("task-one-point-spline", "spline of one waypoint",
               _spline("[[2.0, 0.5, -0.6]]"), ConfigError, "at least 2 points", "got 1"),
    _task_case("task-repeated-waypoint", "a waypoint repeated",
               _spline("[[2.0, 0.5, -0.6], [2.3, 0.0, -0.7], [2.3, 0.0, -0.7], "
                       "[2.6, -0.5, -0.8]]"),
               ConfigError, "waypoints 1 and 2", "repeat", "[2.3, 0.0, -0.7]"),
    _task_case("task-ragged-waypoints", "waypoints of different sizes",
               _spline("[[2.0, 0.5, -0.6], [2.3, 0.0], [2.6, -0.5, -0.8]]"),
               ConfigError, "path.spline.waypoints", "3 numbers"),
    _task_case("task-joint-spline-size", "joint waypoints of 2 angles for 3 joints",
               "path: {joint_spline: {waypoints: [[0.1, 0.2], [0.3, 0.4]]}}\n",
               ConfigError, "2 angles", "3 joints"),
    _task_case("task-arc-no-angle", "arc without angle_rad", _arc(angle=""),
               ConfigError, "path.arc.angle_rad", "missing"),
    _task_case("task-arc-negative-angle", "arc angle -1", _arc(angle=", angle_rad: -1"),
               ConfigError, "path.arc.angle_rad", "> 0", "-1"),
    _task_case("task-arc-axis-tilted", "arc axis not normal to the radius",
               _arc(axis="[0.0, 1.0, 0.0]"), ConfigError, "path.arc.axis", "normal"),
    _task_case("task-arc-zero-axis", "arc axis of zero length",
               _arc(axis="[0.0, 0.0, 0.0]"), ConfigError, "path.arc.axis", "zero length"),
    _task_case("task-arc-zero-radius", "arc start at its centre",
               _arc(start="[2.4, 0.0, 0.0]"), ConfigError, "zero radius"),
    # --- the arm cannot follow the path
    _task_case("task-unreachable-line", "line ending beyond reach",
               _line(end="[4.6, -0.5, -0.8]"), UnreachableError, "out of reach", "S = ",
               "p_BE"),
    _task_case("task-unreachable-waypoint", "spline through a point beyond reach",
               _spline("[[2.0, 0.5, -0.6], [3.8, 0.0, -0.7], [2.6, -0.5, -0.8]]"),
               UnreachableError, "out of reach", "S = "),
    _task_case("task-through-roll-axis", "line through the phi4 axis",
               _line(start="[2.5, 0.3, 0.0]", end="[2.5, -0.3, 0.0]"), SingularityError,
               "singularity at S = ", "phi4 axis"),
    _task_case("task-stretched-arm", "arc with the arm stretched straight",
               STRETCHED, SingularityError, "singularity at S = ", "stretched"),
    # --- the grid
    _task_case("task-grid-too-coarse", "5 grid points on a 1.2 m line", LINE,
               ConfigError, "too coarse", "--grid-points", num_points=5),
    _task_case("task-grid-too-coarse-arc", "200 grid points on 16 turns of an arc",
               _arc(angle=", angle_rad: 100"), ConfigError, "too coarse",
               "use at least"),
    # --- the system it names
    # (these load the system they name, so they take no robot)
    Case("task-system-missing", "task file", "system file not there",
         lambda c: LoadTask(c.write(LINE + "system: nowhere.yaml\n"), GRID),
         ConfigError, ("task.yaml", "nowhere.yaml", "no such file")),
    Case("task-system-unknown-package", "task file", "system URL of an unknown package",
         lambda c: LoadTask(c.write(LINE + "system: package://nopkg/system.yaml\n"), GRID),
         ConfigError, ("task.yaml", "cannot resolve", "nopkg")),
    # --- speeds the limits do not allow
    Case("task-start-above-limit-curve", "task file", "start speed above the Limit Curve",
         lambda c: PlanBdg(c.task(LINE + "start_speed: 100\n")), InfeasibleError,
         ("start speed 100", "above the Limit Curve")),
    Case("task-end-above-limit-curve-convex", "task file",
         "end speed above the Limit Curve (convex planner)",
         lambda c: PlanConvex(c.task(LINE + "end_speed: 50\n")), InfeasibleError,
         ("end speed 50", "above the Limit Curve")),
]


def _all_jets_at_cm(c):
    """Six jets through the spacecraft's centre of mass: no moments at all."""
    text = re.sub(r"p_BJ: \[[^]]*\]", "p_BJ: [0.0, 0.0, 0.0]", PAPER_SYSTEM.read_text())
    return c.system(text)


SYSTEM_CASES = [
    _system_case("system-duplicate-key", "a key given twice",
                 "base_body: spacecraft\n", "base_body: spacecraft\nbase_body: arm\n",
                 ConfigError, "base_body", "twice"),
    _system_case("system-jet-point-nan", "NaN in a jet's point",
                 "p_BJ: [0.0, 0.4, 0.0]", "p_BJ: [.nan, 0.4, 0.0]", ConfigError,
                 "jets[0].p_BJ", "finite"),
    _system_case("system-jet-direction-inf", "infinity in a jet's direction",
                 "direction_B: [0.0, 1.0, 0.0]", "direction_B: [0.0, .inf, 0.0]",
                 ConfigError, "jets[2].direction_B", "finite"),
    _system_case("system-jet-point-two-numbers", "a jet point of 2 numbers",
                 "p_BJ: [0.0, 0.4, 0.0]", "p_BJ: [0.0, 0.4]", ConfigError,
                 "jets[0].p_BJ", "3 numbers"),
    _system_case("system-jet-force-word", "a word for a jet force",
                 "min_force_N: -10.0", "min_force_N: ten", ConfigError,
                 "jets[0].min_force_N", "expected a number", "'ten'"),
    _system_case("system-jet-max-force-inf", "infinite jet force",
                 "max_force_N: 10.0", "max_force_N: .inf", ConfigError,
                 "jets[0].max_force_N", "not finite"),
    _system_case("system-jet-one-sided", "one jet one-way: the six cannot hold the base",
                 "min_force_N: -10.0", "min_force_N: 0.0", ConfigError,
                 "no wrench along", "M_z", "cannot hold the base"),
    _system_case("system-jet-min-positive", "jet with min force > 0",
                 "min_force_N: -10.0", "min_force_N: 1.0", ConfigError,
                 "jets[0].min_force_N", "0 (one-way jet) or negative", "1.0"),
    _system_case("system-jet-max-negative", "jet with negative max force",
                 "max_force_N: 10.0", "max_force_N: -2.0", ConfigError,
                 "jets[0].max_force_N", "positive", "-2.0"),
    _system_case("system-jet-zero-range", "jet of zero range (min = max = 0)",
                 "min_force_N: -10.0, max_force_N: 10.0",
                 "min_force_N: 0.0, max_force_N: 0.0", ConfigError,
                 "jets[0]", "zero range"),
    _system_case("system-every-jet-zero-range", "every jet of zero range",
                 "min_force_N: -10.0, max_force_N: 10.0",
                 "min_force_N: 0.0, max_force_N: 0.0", ConfigError,
                 "jets[0]", "zero range", count=6),
    _system_case("system-jet-isp-zero", "jet with isp_s <= 0",
                 "max_force_N: 10.0}", "max_force_N: 10.0, isp_s: 0.0}", ConfigError,
                 "jets[0].isp_s", "positive", "0.0"),
    _system_case("system-jet-min-on-time-negative", "jet with negative min_on_time_s",
                 "max_force_N: 10.0}", "max_force_N: 10.0, min_on_time_s: -0.01}",
                 ConfigError, "jets[0].min_on_time_s", "-0.01"),
    _system_case("system-jet-names-repeat", "two jets of one name",
                 "name: jet2,", "name: jet1,", ConfigError, "jets", "jet1", "repeat"),
    _system_case("system-five-jets", "five jets (cannot hold 6 wrench directions)",
                 "  - {name: jet6, p_BJ: [1.25, 0.0, 0.0], direction_B: [0.0, 0.0, 1.0], "
                 "min_force_N: -10.0, max_force_N: 10.0}\n", "", ConfigError,
                 "5 jets", "at least 6", "cannot hold the base"),
    Case("system-jets-through-one-point", "system file",
         "all jets through the centre of mass", _all_jets_at_cm, ConfigError,
         ("system.yaml", "span only 3", "cannot hold the base")),
    _system_case("system-unknown-ik", "unknown inverse_kinematics",
                 "inverse_kinematics: paper_closed_form", "inverse_kinematics: magic",
                 ConfigError, "inverse_kinematics", "'magic'"),
    _system_case("system-motor-unknown-joint", "motor for a joint not in the arm",
                 "motors: []", "motors: [{joint: phi9, free_speed_rad_s: 5.0}]",
                 ConfigError, "motors[0].joint", "'phi9'"),
    _system_case("system-motor-zero-speed", "motor free speed 0",
                 "motors: []", "motors: [{joint: phi5, free_speed_rad_s: 0.0}]",
                 ConfigError, "motors[0].free_speed_rad_s", "positive"),
    _system_case("system-motor-nan-speed", "motor free speed NaN",
                 "motors: []", "motors: [{joint: phi5, free_speed_rad_s: .nan}]",
                 ConfigError, "motors[0].free_speed_rad_s", "nan"),
    _system_case("system-unknown-base", "base body not in the model",
                 "base_body: spacecraft", "base_body: mothership", ConfigError,
                 "base_body", "'mothership'"),
    _system_case("system-unknown-end-effector", "end-effector frame not in the model",
                 "end_effector_frame: end_effector", "end_effector_frame: gripper",
                 ConfigError, "end_effector_frame", "'gripper'"),
    Case("system-sdf-malformed", "system file", "model file that is not SDFormat",
         lambda c: c.system(c.paper_system(
             "package://spacebot/space_manipulator.sdf",
             os.fspath(c.write("<sdf version='1.9'><model name='x'>", "robot.sdf")))),
         ConfigError, ("robot.sdf", "cannot parse")),
]


def _other_model_problem(c):
    other = load_system_config(PAPER_SYSTEM)
    other.jets[4] = dataclasses.replace(other.jets[4], p_BJ=[-1.0, 0.0, 0.0])
    path = LinePath([2.0, 0.5, -0.6], [2.6, -0.5, -0.8])
    return MakePathProblem(MakeSpaceRobot(other), path, 50)


def _truncated_plan(c):
    path = c.saved_plan()
    path.write_bytes(path.read_bytes()[:300])
    return path


def _plan_without_arrays(c):
    path = c.tmp / "plan.npz"
    np.savez(path, colour=np.arange(3))
    return path


def _plan_with_edited_times(c):
    path = c.saved_plan()
    with np.load(path) as data:
        arrays = dict(data)
    arrays["t"] = 0.95 * arrays["t"]  # "5 % faster" by editing t alone
    np.savez(path, **arrays)
    return path


API_CASES = [
    Case("api-plan-load-edited-times", "API", "Plan.Load of a plan whose t was edited",
         lambda c: Plan.Load(_plan_with_edited_times(c)), ConfigError,
         ("plan.npz", "t does not follow from its S'", "Plan.WithTimeScale")),
    Case("api-line-word", "API", "LinePath('abc', ...)",
         lambda c: LinePath("abc", [2.6, -0.5, -0.8]), ConfigError,
         ("path.line.start", "3 numbers", "'abc'")),
    Case("api-line-dict", "API", "LinePath({...}, ...)",
         lambda c: LinePath({"x": 2.0}, [2.6, -0.5, -0.8]), ConfigError,
         ("path.line.start", "3 numbers")),
    Case("api-spline-ragged", "API", "SplinePath with waypoints of 3 and 2 numbers",
         lambda c: SplinePath([[2.0, 0.5, -0.6], [2.3, 0.0]]), ConfigError,
         ("path.spline.waypoints", "3 numbers")),
    Case("api-path-not-a-path", "API", "MakePathProblem with a list for the path",
         lambda c: MakePathProblem(c.robot, [[2.0, 0.5, -0.6]], 50), ConfigError,
         ("spacebot.path.curves.Path", "list")),
    Case("api-grid-one-point", "API", "num_points = 1",
         lambda c: c.line_problem(1), ConfigError, ("grid points", ">= 2", "1")),
    Case("api-grid-fraction", "API", "num_points = 2.5",
         lambda c: c.line_problem(2.5), ConfigError, ("grid points", "2.5")),
    Case("api-grid-not-rising", "API", "MakePathProblem(grid=...) not rising",
         lambda c: c.line_problem(grid=[0.0, 0.5, 0.4, 1.1832159566199232]), ConfigError,
         ("grid must rise strictly", "path's length")),
    Case("api-accuracy-out-of-points", "API",
         "PlanPath with an accuracy target no grid of 250 points meets",
         lambda c: PlanPath(c.line_problem(200), "bdg", AccuracyTarget(
             base_drift_m=1e-16, path_error_m=1e-16, max_grid_points=250)),
         ConfigError, ("accuracy target", "more than 250", "--grid-points")),
    Case("api-grid-too-coarse", "API", "num_points = 3 on a 1.2 m line",
         lambda c: c.line_problem(3), ConfigError, ("too coarse", "grid points")),
    Case("api-elbow-two", "API", "elbow_sign = 2",
         lambda c: c.line_problem(elbow_sign=2), ConfigError, ("elbow_sign", "2")),
    Case("api-start-speed-nan", "API", "start_speed = NaN",
         lambda c: c.line_problem(start_speed=float("nan")), ConfigError,
         ("start_speed", "nan")),
    Case("api-start-speed-negative", "API", "start_speed = -1",
         lambda c: c.line_problem(start_speed=-1.0), ConfigError,
         ("start_speed", ">= 0", "-1")),
    Case("api-singularity-tolerance", "API", "singularity_tolerance = -1",
         lambda c: c.line_problem(singularity_tolerance=-1.0), ConfigError,
         ("singularity_tolerance", "> 0")),
    Case("api-jet-limit-zero", "API", "jet_force_N = 0",
         lambda c: c.line_problem(jet_force_N=0.0), ConfigError,
         ("jet_force_N", "positive")),
    Case("api-with-limits-nan", "API", "WithLimits(motor_torque_Nm=NaN)",
         lambda c: c.line_problem().WithLimits(motor_torque_Nm=float("nan")),
         ConfigError, ("motor_torque_Nm", "nan")),
    Case("api-unknown-method", "API", "PlanPath(problem, 'rrt')",
         lambda c: PlanPath(c.line_problem(), "rrt"), ConfigError,
         ("unknown method", "'rrt'")),
    Case("api-unknown-solver", "API", "PlanConvex(problem, solver='Nope')",
         lambda c: PlanConvex(c.line_problem(), solver="Nope"), ConfigError,
         ("unknown solver", "'Nope'")),
    Case("api-convex-grid-too-fine", "API",
         "PlanPath(..., 'convex') on a 1 mm line with 1000 grid points",
         lambda c: PlanPath(MakePathProblem(
             c.robot, LinePath([2.0, 0.5, -0.6], [2.001, 0.5, -0.6]), 1000), "convex"),
         ConfigError, ("too fine", "cone program", "--method bdg")),
    Case("api-conventional-moving-ends", "API", "conventional plan with a start speed",
         lambda c: PlanConventional(c.line_problem(start_speed=0.1)), ConfigError,
         ("starts and ends at rest",)),
    Case("api-plan-load-missing", "API", "Plan.Load of a missing file",
         lambda c: Plan.Load(c.tmp / "nowhere.npz"), ConfigError,
         ("nowhere.npz", "no such file")),
    Case("api-plan-load-not-npz", "API", "Plan.Load of a text file",
         lambda c: Plan.Load(c.write("not a plan", "plan.npz")), ConfigError,
         ("plan.npz", "not a spacebot plan", "not an .npz archive")),
    Case("api-plan-load-truncated", "API", "Plan.Load of a half-written file",
         lambda c: Plan.Load(_truncated_plan(c)), ConfigError,
         ("plan.npz", "not a spacebot plan", "cut short")),
    Case("api-plan-load-other-arrays", "API", "Plan.Load of an .npz of other arrays",
         lambda c: Plan.Load(_plan_without_arrays(c)), ConfigError,
         ("plan.npz", "not a spacebot plan", "s is not a file")),
    Case("api-plan-load-other-grid", "API", "Plan.Load onto a problem of another grid",
         lambda c: Plan.Load(c.saved_plan(), c.line_problem(60)), ConfigError,
         ("plan.npz", "grid does not match")),
    Case("api-plan-load-other-model", "API", "Plan.Load onto a problem of another model",
         lambda c: Plan.Load(c.saved_plan(), _other_model_problem(c)), ConfigError,
         ("plan.npz", "another model")),
    Case("api-simulate-no-problem", "API", "Simulate a plan loaded without its problem",
         lambda c: Simulate(Plan.Load(c.saved_plan())), ConfigError,
         ("no problem attached",)),
    Case("api-save-into-folder", "API", "Plan.Save onto an existing folder",
         lambda c: PlanBdg(c.line_problem()).Save(c.tmp), OutputError,
         ("cannot write", "folder")),
    Case("api-csv-under-a-file", "API", "SaveFeedforwardCsv below a file",
         lambda c: PlanBdg(c.line_problem()).SaveFeedforwardCsv(
             c.write("x", "file.txt") / "ff.csv"), OutputError,
         ("cannot write", "file.txt is a file, not a folder")),
]


def _cli_task(c, text):
    return os.fspath(c.write(text))


CLI_CASES = [
    Case("cli-no-command", "CLI", "no command", lambda c: [], USAGE,
         ("required", "command")),
    Case("cli-unknown-command", "CLI", "unknown command", lambda c: ["frobnicate"],
         USAGE, ("invalid choice", "'frobnicate'")),
    Case("cli-plan-no-task", "CLI", "plan without a task", lambda c: ["plan"],
         USAGE, ("required", "task")),
    Case("cli-plan-missing-file", "CLI", "plan of a missing file",
         lambda c: ["plan", os.fspath(c.tmp / "nowhere.yaml")], ConfigError,
         ("nowhere.yaml", "no such file")),
    Case("cli-unknown-method", "CLI", "--method rrt",
         lambda c: ["plan", os.fspath(REFERENCE_TASK), "--method", "rrt"], USAGE,
         ("--method", "invalid choice", "'rrt'")),
    Case("cli-grid-one", "CLI", "--grid-points 1",
         lambda c: ["plan", os.fspath(REFERENCE_TASK), "--grid-points", "1"],
         USAGE, ("--grid-points", ">= 2", "1")),
    Case("cli-size-workers-zero", "CLI", "size --workers 0",
         lambda c: ["size", os.fspath(REFERENCE_TASK), "--time", "3", "--workers", "0"],
         USAGE, ("--workers", ">= 1", "0")),
    Case("cli-montecarlo-workers-zero", "CLI", "montecarlo --workers 0",
         lambda c: ["montecarlo", os.fspath(LINE_TASK), "--runs", "2", "--seed", "1",
                    "--workers", "0"],
         USAGE, ("--workers", ">= 1", "0")),
    Case("cli-grid-word", "CLI", "--grid-points ten",
         lambda c: ["plan", os.fspath(REFERENCE_TASK), "--grid-points", "ten"],
         USAGE, ("--grid-points", "not an integer", "'ten'")),
    Case("cli-grid-too-coarse", "CLI", "--grid-points 5 on the reference task",
         lambda c: ["plan", os.fspath(REFERENCE_TASK), "--grid-points", "5"],
         ConfigError, ("too coarse", "--grid-points")),
    Case("cli-unknown-option", "CLI", "an unknown option",
         lambda c: ["plan", os.fspath(REFERENCE_TASK), "--fast"], USAGE,
         ("unrecognized arguments", "--fast")),
    Case("cli-solver-without-convex", "CLI", "--solver with --method bdg",
         lambda c: ["plan", os.fspath(REFERENCE_TASK), "--solver", "SCS"], ConfigError,
         ("--solver", "convex")),
    Case("cli-unknown-solver", "CLI", "--solver Nope",
         lambda c: ["plan", os.fspath(REFERENCE_TASK), "--method", "convex", "--solver",
                    "Nope", "--grid-points", "100"], ConfigError,
         ("unknown solver", "'Nope'")),
    Case("cli-unknown-variant", "CLI", "simulate --variant sideways",
         lambda c: ["simulate", os.fspath(REFERENCE_TASK), "--variant", "sideways"],
         USAGE, ("--variant", "invalid choice", "'sideways'")),
    Case("cli-malformed-task", "CLI", "plan of malformed YAML (a multi-line message)",
         lambda c: ["plan", _cli_task(c, "path: {line: [\n")], ConfigError,
         ("task.yaml", "malformed YAML")),
    Case("cli-unreachable", "CLI", "plan of a path beyond reach",
         lambda c: ["plan", _cli_task(c, _line(end="[4.6, -0.5, -0.8]"))],
         UnreachableError, ("task.yaml", "out of reach", "S = ")),
    Case("cli-singular", "CLI", "plan of a path through the roll axis",
         lambda c: ["plan", _cli_task(c, _line("[2.5, 0.3, 0.0]", "[2.5, -0.3, 0.0]"))],
         SingularityError, ("task.yaml", "singularity", "phi4 axis")),
    Case("cli-start-above-limit-curve", "CLI", "plan with a start speed of 100 m/s",
         lambda c: ["plan", _cli_task(c, LINE + "start_speed: 100\n"), "--grid-points",
                    "100"], InfeasibleError, ("start speed 100", "above the Limit Curve")),
    Case("cli-save-onto-folder", "CLI", "plan --save onto a folder",
         lambda c: ["plan", os.fspath(REFERENCE_TASK), "--grid-points", "100", "--save",
                    os.fspath(c.tmp)], OutputError, ("cannot write", "folder")),
    Case("cli-csv-below-a-file", "CLI", "plan --csv below a file",
         lambda c: ["plan", os.fspath(REFERENCE_TASK), "--grid-points", "100", "--csv",
                    os.fspath(c.write("x", "file.txt") / "ff.csv")], OutputError,
         ("cannot write", "file.txt is a file, not a folder")),
    Case("cli-failed-jets-unknown", "CLI", "--failed-jets with an unknown jet name",
         lambda c: ["plan", os.fspath(REFERENCE_TASK), "--grid-points", "100",
                    "--failed-jets", "jet9"], ConfigError,
         ("--failed-jets", "no jet named 'jet9'", "jet1")),
    Case("cli-failed-jets-uncontrollable", "CLI",
         "--failed-jets leaving the base uncontrollable (one of the paper's six)",
         lambda c: ["plan", os.fspath(REFERENCE_TASK), "--grid-points", "100",
                    "--failed-jets", "jet3"], ConfigError,
         ("jet3 failed", "no wrench along", "cannot hold the base")),
    Case("cli-failed-jets-two-of-rcs16", "CLI",
         "--failed-jets taking both +X jets of a quad pair (no +X push left on one side)",
         lambda c: ["check", os.fspath(REFERENCE_RCS16), "--grid-points", "100",
                    "--motion", os.fspath(c.saved_plan()), "--failed-jets",
                    "A_px,B_px,C_px,D_px"], ConfigError,
         ("failed", "no wrench along", "cannot hold the base")),
    Case("cli-pwm-hz-zero", "CLI", "simulate --variant pwm --pwm-hz 0",
         lambda c: ["simulate", os.fspath(REFERENCE_RCS16), "--variant", "pwm",
                    "--pwm-hz", "0"], ConfigError, ("--pwm-hz", "> 0", "got 0.0")),
    Case("cli-pwm-period-below-min-on-time", "CLI",
         "--pwm-hz 100 with 20 ms minimum on-time jets",
         lambda c: ["simulate", os.fspath(REFERENCE_RCS16), "--variant", "pwm",
                    "--pwm-hz", "100", "--grid-points", "100"], ConfigError,
         ("--pwm-hz 100", "shorter than jet A_px's minimum on-time", "50 Hz")),
    Case("cli-pwm-hz-without-pwm", "CLI", "--pwm-hz with --variant nominal",
         lambda c: ["simulate", os.fspath(REFERENCE_TASK), "--pwm-hz", "20"],
         ConfigError, ("--pwm-hz", "--variant pwm")),
    Case("cli-reproduce-out-below-a-file", "CLI", "reproduce --out below a file",
         lambda c: ["reproduce", "--out", os.fspath(c.write("x", "file.txt") / "out")],
         OutputError, ("cannot create output folder", "file.txt is a file")),
]

def _sizing(c, time_s=3.0):
    return MakeSizingTasks([c.line_problem(200)], time_s)


def _motion(c, text):
    return LoadMotion(c.write(text, "motion.csv"), c.line_problem(200))


LINE_TASK = MODELS_DIR / "tasks" / "line.yaml"

SIZE_CHECK_CASES = [
    Case("size-time-below-floor", "API", "required time below what unlimited jets allow",
         lambda c: SizeLimit(_sizing(c, 0.5), JET), InfeasibleError,
         ("required time 0.5 s", "no finite jet_force_N")),
    Case("size-time-negative", "API", "required time -1 s",
         lambda c: _sizing(c, -1.0), ConfigError, ("required time", "positive", "-1")),
    Case("size-time-nan", "API", "required time NaN",
         lambda c: _sizing(c, float("nan")), ConfigError, ("required time", "nan")),
    Case("size-times-count", "API", "3 required times for 1 task",
         lambda c: _sizing(c, [3.0, 4.0, 5.0]), ConfigError,
         ("one required time", "1 tasks, 3 times")),
    Case("size-empty-task-set", "API", "an empty task set",
         lambda c: MakeSizingTasks([], 3.0), ConfigError, ("task set is empty",)),
    Case("size-negative-mass", "API", "negative kg per N of jet",
         lambda c: LightestDesign(_sizing(c), MassModelConfig(-0.1, 0.1)), ConfigError,
         ("jet_kg_per_N", "positive number of kg", "-0.1")),
    Case("size-mass-model-file", "API", "mass model file with a zero coefficient",
         lambda c: load_mass_model(c.write("jet_kg_per_N: 0.03\nmotor_kg_per_Nm: 0\n",
                                           "mass.yaml")), ConfigError,
         ("mass.yaml", "motor_kg_per_Nm", "positive")),
    Case("size-unknown-method", "API", "sizing method 'guess'",
         lambda c: SizeLimit(_sizing(c), JET, method="guess"), ConfigError,
         ("unknown sizing method", "'guess'")),
    Case("size-bad-fixed-limit", "API", "the other limit fixed at -2",
         lambda c: SizeLimit(_sizing(c), JET, other=-2.0), ConfigError,
         ("fixed motor_torque_Nm", "positive", "-2")),
    Case("cli-size-infeasible-time", "CLI", "size --time 0.5 (below the floor)",
         lambda c: ["size", os.fspath(LINE_TASK), "--time", "0.5", "--grid-points",
                    "200"], InfeasibleError, ("required time 0.5 s", "no finite")),
    Case("cli-size-no-time", "CLI", "size without --time",
         lambda c: ["size", os.fspath(LINE_TASK)], USAGE, ("--time", "required")),
    Case("cli-size-time-zero", "CLI", "size --time 0",
         lambda c: ["size", os.fspath(LINE_TASK), "--time", "0"], USAGE,
         ("--time", "positive")),
    Case("cli-size-negative-mass", "CLI", "size --motor-kg-per-Nm -1",
         lambda c: ["size", os.fspath(LINE_TASK), "--time", "3", "--grid-points", "200",
                    "--motor-kg-per-Nm", "-1"], ConfigError,
         ("motor_kg_per_Nm", "positive")),
    Case("check-unsorted-times", "motion file", "times not sorted",
         lambda c: _motion(c, "t,S\n0,0\n0.2,0.1\n0.1,0.2\n0.3,0.3\n"), ConfigError,
         ("motion.csv", "not sorted", "row 3")),
    Case("check-repeated-time", "motion file", "a time repeated",
         lambda c: _motion(c, "t,S\n0,0\n0.1,0.1\n0.1,0.2\n0.3,0.3\n"), ConfigError,
         ("motion.csv", "repeats", "rows 3 and 4")),
    Case("check-missing-column", "motion file", "a joint column missing",
         lambda c: _motion(c, "t,phi4,phi6\n0,1,1\n0.1,1,1\n0.2,1,1\n"), ConfigError,
         ("motion.csv", "missing phi5")),
    Case("check-nan", "motion file", "NaN in a sample",
         lambda c: _motion(c, "t,S\n0,0\n0.1,nan\n0.2,0.2\n"), ConfigError,
         ("motion.csv", "row 3", "nan")),
    Case("check-zero-span", "motion file", "every sample at one time",
         lambda c: _motion(c, "t,S\n1,0\n1,0.1\n1,0.2\n"), ConfigError,
         ("motion.csv", "spans zero time")),
    Case("cli-check-bad-motion", "CLI", "check --motion of unsorted times",
         lambda c: ["check", os.fspath(LINE_TASK), "--grid-points", "200", "--motion",
                    os.fspath(c.write("t,S\n0,0\n0.2,0.1\n0.1,0.2\n", "motion.csv"))],
         ConfigError, ("motion.csv", "not sorted")),
    Case("cli-check-no-motion", "CLI", "check without --motion",
         lambda c: ["check", os.fspath(LINE_TASK)], USAGE, ("--motion", "required")),
]

WHEELS_SYSTEM = MODELS_DIR / "paper_system_wheels.yaml"


def _wheels_system(c, old: str, new: str, count: int = 1):
    """The HR16-class wheels system with old replaced by new."""
    text = WHEELS_SYSTEM.read_text()
    assert old in text, old
    return c.system(text.replace("package://spacebot/space_manipulator.sdf",
                                 os.fspath(MODELS_DIR / "space_manipulator.sdf"))
                    .replace(old, new, count))


def _wheel_case(id, bad, old, new, *fragments, count=1):
    return Case(id, "system file", bad, lambda c: _wheels_system(c, old, new, count),
                ConfigError, ("system.yaml",) + fragments)


MODE_CASES = [
    _task_case("task-mode-unknown", "an unknown mode", LINE + "mode: floating\n",
               ConfigError, "mode must be one of held, free, wheels", "'floating'"),
    _task_case("task-frame-unknown", "an unknown path frame",
               LINE + "mode: free\nframe: world\n",
               ConfigError, "frame must be one of base, inertial", "'world'"),
    _task_case("task-inertial-in-held", "frame: inertial in held mode",
               LINE + "frame: inertial\n", ConfigError,
               "frame: inertial needs mode free or wheels"),
    _task_case("task-wheels-without-wheels", "mode wheels on a system without wheels",
               LINE + "mode: wheels\n", ConfigError,
               "mode wheels", "has no reaction_wheels"),
    _task_case("task-inertial-dynamic-singularity",
               "an inertial path through a dynamic singularity",
               "path:\n  line: {start: [2.5, 0.0, -0.3], end: [3.6, 0.0, -0.3]}\n"
               "mode: free\nframe: inertial\n", SingularityError,
               "dynamic singularity", "S = 0.906", "Generalized Jacobian"),
    _wheel_case("system-wheels-two", "two reaction wheels",
                "  - {name: rw_z, axis_B: [0, 0, 1], max_torque_Nm: 0.2, "
                "max_momentum_Nms: 50.0, max_speed_rad_s: 628.3}\n", "",
                "2 wheels", "at least 3"),
    _wheel_case("system-wheels-in-a-plane", "three wheels whose axes lie in a plane",
                "axis_B: [0, 0, 1]", "axis_B: [1, 1, 0]", "do not span 3-D",
                "no wheel makes torque about"),
    _wheel_case("system-wheel-torque-zero", "a wheel of zero torque",
                "max_torque_Nm: 0.2", "max_torque_Nm: 0.0",
                "reaction_wheels[0].max_torque_Nm", "positive", "0.0"),
    _wheel_case("system-wheel-momentum-negative", "a wheel of negative capacity",
                "max_momentum_Nms: 50.0", "max_momentum_Nms: -5.0",
                "reaction_wheels[0].max_momentum_Nms", "positive", "-5.0"),
    _wheel_case("system-wheel-axis-zero", "a wheel axis of zero length",
                "axis_B: [1, 0, 0]", "axis_B: [0, 0, 0]",
                "reaction_wheels[0].axis_B", "zero length"),
    Case("api-free-mode-jet-limit", "API", "a jet limit in free mode (jets off)",
         lambda c: c.line_problem(mode="free", jet_force_N=5.0), ConfigError,
         ("mode free", "jets off")),
    Case("cli-compare-unknown-mode", "CLI", "compare --modes with an unknown mode",
         lambda c: ["compare", os.fspath(REFERENCE_TASK), "--modes", "held,floating"],
         ConfigError, ("--modes", "unknown mode 'floating'")),
    Case("cli-size-free-mode", "CLI", "size in a mode with the jets off",
         lambda c: ["size", os.fspath(REFERENCE_TASK), "--mode", "free", "--time", "2"],
         ConfigError, ("size trades jet force against motor torque", "mode free")),
    Case("cli-simulate-free-model-error", "CLI",
         "jet attitude control (variant model-error) in a jets-off mode",
         lambda c: ["simulate", os.fspath(REFERENCE_TASK), "--mode", "free", "--variant",
                    "model-error", "--grid-points", "200"],
         ConfigError, ("mode free", "jets off", "needs mode held")),
    Case("cli-plan-held-inertial", "CLI", "plan --mode held on an inertial-frame task",
         lambda c: ["plan", os.fspath(MODELS_DIR / "tasks" / "line_inertial.yaml"),
                    "--mode", "held"],
         ConfigError, ("line_inertial.yaml: frame: inertial needs mode free or wheels",)),
    Case("cli-plan-unknown-mode", "CLI", "plan --mode with an unknown mode",
         lambda c: ["plan", os.fspath(REFERENCE_TASK), "--mode", "floating"], USAGE,
         ("--mode", "invalid choice", "floating")),
]



# --- pose paths on the 6- and 7-DOF arms (spacebot.path.orientation, arm_kinematics)
def _pose_task(system: str, path: str, keys: str, extra: str = "",
               interpolation: str = "spline") -> str:
    return (f"system: package://spacebot/{system}\npath:\n{path}orientation:\n"
            f"  interpolation: {interpolation}\n  keys:\n{keys}{extra}")


ARM_LINE = "  line: {start: [3.35, 0.6, -0.54], end: [3.0, 0.9, -0.9]}\n"
ARM_KEYS = "    - {rpy_rad: [0.6, 1.2, 0.9]}\n    - {rpy_rad: [0.4, 1.0, 0.6]}\n"
NOMINAL_6 = "    - {rpy_rad: [0.6211, 1.2356, 0.9485]}\n"


def _arm_case(id, bad, text, error, *fragments):
    """A task file on the system it names (not the paper's robot)."""
    return Case(id, "task file", bad, lambda c: LoadTask(c.write(text), GRID), error,
                ("task.yaml",) + fragments)


POSE_CASES = [
    _arm_case("pose-unreachable", "a pose out of the arm's reach",
              _pose_task("arm7_system.yaml",
                         "  line: {start: [3.35, 0.6, -0.54], end: [5.5, 0.9, -0.9]}\n",
                         ARM_KEYS),
              UnreachableError, "S = ", "out of reach"),
    _arm_case("pose-start-unreachable", "a start pose out of reach",
              _pose_task("arm7_system.yaml",
                         "  line: {start: [5.5, 0.6, -0.54], end: [3.0, 0.9, -0.9]}\n",
                         ARM_KEYS),
              UnreachableError, "S = 0", "out of reach", "InverseKinematics"),
    _arm_case("pose-through-singularity", "a pose path into the wrist singularity",
              _pose_task("arm6_system.yaml",
                         "  line: {start: [3.3432, 0.6326, -0.5445], "
                         "end: [3.197, 0.839, -0.2611]}\n",
                         NOMINAL_6 + "    - {rpy_rad: [1.3, 0.0, 1.8708]}\n",
                         interpolation="slerp"),
              SingularityError, "singularity at S = "),
    _arm_case("pose-beyond-joint-limit", "a tool roll beyond the wrist's travel",
              _pose_task("arm6_system.yaml", "  point: [3.3432, 0.6326, -0.5445]\n",
                         NOMINAL_6 + "    - {rpy_rad: [2.9, 1.2356, 0.9485]}\n"
                         "    - {rpy_rad: [5.2, 1.2356, 0.9485]}\n"
                         "    - {rpy_rad: [7.5, 1.2356, 0.9485]}\n",
                         interpolation="slerp"),
              UnreachableError, "S = ", "beyond its limits"),
    _arm_case("pose-quaternion-not-unit", "a key quaternion of norm 1.1",
              _pose_task("arm7_system.yaml", ARM_LINE,
                         ARM_KEYS + "    - {quaternion_wxyz: [1.1, 0.0, 0.0, 0.0]}\n"),
              ConfigError, "keys[2].quaternion_wxyz", "at S = 0.58", "not a rotation",
              "norm is 1.1"),
    _arm_case("pose-matrix-not-orthogonal", "a key matrix that is not orthonormal",
              _pose_task("arm7_system.yaml", ARM_LINE,
                         "    - {rotation_matrix: [[1, 0, 0], [0, 1, 0.2], [0, 0, 1]]}\n"
                         + ARM_KEYS),
              ConfigError, "keys[0].rotation_matrix", "at S = 0 m", "not a rotation",
              "R^T R - I"),
    _arm_case("pose-redundancy-on-6-joints", "redundancy on a non-redundant arm",
              _pose_task("arm6_system.yaml", ARM_LINE, ARM_KEYS,
                         "redundancy: reaction\n"),
              ConfigError, "redundancy: 'reaction'", "needs a redundant arm",
              "has 6"),
    _arm_case("pose-on-3-joint-arm", "an orientation for the paper's 3-joint arm",
              _pose_task("paper_system.yaml", ARM_LINE, ARM_KEYS),
              ConfigError, "6 or 7 joints", "has 3"),
    _arm_case("pose-slerp-corner", "slerp keys that turn a corner",
              _pose_task("arm7_system.yaml", ARM_LINE,
                         ARM_KEYS + "    - {rpy_rad: [0.4, 0.2, 0.6]}\n",
                         interpolation="slerp"),
              ConfigError, "keys[1]", "at S = ", "corner", "spline"),
    _task_case("pose-redundancy-unknown", "an unknown redundancy objective",
               LINE + "redundancy: fastest\n", ConfigError, "redundancy",
               "'fastest'"),
    _task_case("pose-point-without-orientation", "path.point without an orientation",
               "path: {point: [2.0, 0.5, -0.6]}\n", ConfigError, "path.point",
               "needs an orientation"),
    _arm_case("pose-inertial-frame", "a pose path fixed in space (frame: inertial)",
              _pose_task("arm7_system.yaml", ARM_LINE, ARM_KEYS,
                         "mode: free\nframe: inertial\n"),
              ConfigError, "frame: inertial", "orientation", "frame: base"),
    _task_case("pose-tip-speed-negative", "a negative tip-speed limit",
               LINE + "max_tip_speed_m_s: -0.1\n", ConfigError, "max_tip_speed_m_s",
               "-0.1"),
]



def _dispersions(c, text):
    from spacebot.config.studies import load_dispersion_config

    return load_dispersion_config(c.write(text, "dispersions.yaml"))


def _dispersion_case(id, bad, text, *fragments):
    return Case(id, "dispersion file", bad, lambda c: _dispersions(c, text + "\n"),
                ConfigError, ("dispersions.yaml",) + fragments)


def _montecarlo(c, *extra):
    return ["montecarlo", os.fspath(LINE_TASK), "--runs", "2", "--seed", "1",
            "--grid-points", "100", "--workers", "1", *extra]


def _campaign(**kwargs):
    from spacebot.analysis.montecarlo import RunMonteCarlo

    return RunMonteCarlo(LINE_TASK, **{"runs": 2, "grid_points": 100, **kwargs})


MONTECARLO_CASES = [
    Case("margin-one", "API", "a margin of 1 (nothing left to plan with)",
         lambda c: c.line_problem().WithMargin(1.0), ConfigError,
         ("--margin", "[0, 1)", "1.0")),
    Case("margin-negative", "API", "a margin of -0.1",
         lambda c: c.line_problem().WithMargin(-0.1), ConfigError, ("[0, 1)", "-0.1")),
    Case("cli-margin-out-of-range", "CLI", "plan --margin 1.5",
         lambda c: ["plan", os.fspath(REFERENCE_TASK), "--margin", "1.5"], USAGE,
         ("--margin", "[0, 1)", "1.5")),
    Case("cli-simulate-margin-word", "CLI", "simulate --margin half",
         lambda c: ["simulate", os.fspath(REFERENCE_TASK), "--margin", "half"], USAGE,
         ("--margin", "'half'")),
    Case("montecarlo-runs-zero", "API", "a campaign of 0 runs",
         lambda c: _campaign(runs=0), ConfigError, ("--runs", ">= 1", "0")),
    Case("montecarlo-confidence-one", "API", "confidence 1",
         lambda c: _campaign(confidence=1.0), ConfigError, ("--confidence", "(0, 1)")),
    Case("montecarlo-negative-seed", "API", "seed -1",
         lambda c: _campaign(seed=-1), ConfigError, ("--seed", ">= 0", "-1")),
    Case("cli-montecarlo-runs-zero", "CLI", "montecarlo --runs 0",
         lambda c: _montecarlo(c)[:2] + ["--runs", "0", "--seed", "1"], USAGE,
         ("--runs", ">= 1", "got 0")),
    Case("cli-montecarlo-runs-negative", "CLI", "montecarlo --runs -5",
         lambda c: _montecarlo(c)[:2] + ["--runs", "-5", "--seed", "1"], USAGE,
         ("--runs", ">= 1", "-5")),
    Case("cli-montecarlo-margin", "CLI", "montecarlo --margin 1",
         lambda c: _montecarlo(c, "--margin", "1"), USAGE, ("--margin", "[0, 1)")),
    Case("cli-montecarlo-confidence-zero", "CLI", "montecarlo --confidence 0",
         lambda c: _montecarlo(c, "--confidence", "0"), USAGE,
         ("--confidence", "(0, 1)", "'0'")),
    Case("cli-montecarlo-confidence-above-one", "CLI", "montecarlo --confidence 1.2",
         lambda c: _montecarlo(c, "--confidence", "1.2"), USAGE,
         ("--confidence", "(0, 1)", "'1.2'")),
    Case("cli-montecarlo-wheels-task", "CLI", "montecarlo on a jets-off (wheels) task",
         lambda c: ["montecarlo", os.fspath(MODELS_DIR / "tasks" / "reference_wheels.yaml"),
                    "--runs", "2", "--seed", "1"], ConfigError,
         ("reference_wheels.yaml", "mode held", "mode wheels")),
    Case("cli-check-joint-csv-inertial", "CLI",
         "check a joint trajectory against a path fixed in space",
         lambda c: ["check", os.fspath(MODELS_DIR / "tasks" / "line_inertial.yaml"),
                    "--motion", os.fspath(c.write("t,phi4,phi5,phi6\n0,0.69,-0.09,2.18\n"
                                                  "1,0.7,-0.08,2.17\n2,0.71,-0.07,2.16\n",
                                                  "motion.csv"))],
         ConfigError, ("motion.csv", "frame: inertial", "plan --save")),
    Case("cli-montecarlo-no-runs", "CLI", "montecarlo without --runs",
         lambda c: ["montecarlo", os.fspath(LINE_TASK), "--seed", "1"], ConfigError,
         ("needs --runs",)),
    Case("cli-montecarlo-no-seed", "CLI", "montecarlo without --seed",
         lambda c: ["montecarlo", os.fspath(LINE_TASK), "--runs", "2"], USAGE,
         ("--seed", "required")),
    _dispersion_case("dispersions-unknown-key", "a misspelt key", "mass_fractoin: 0.02",
                     "unknown key 'mass_fractoin'", "mass_fraction"),
    _dispersion_case("dispersions-unknown-requirement", "an unknown requirement",
                     "requirements: {max_speed: 1.0}", "requirements",
                     "unknown key 'max_speed'"),
    _dispersion_case("dispersions-negative-spread", "a negative spread",
                     "com_offset_m: -0.01", "com_offset_m", ">= 0", "-0.01"),
    _dispersion_case("dispersions-huge-mass-spread", "a mass spread whose 3 sigma is "
                     "-100 %", "mass_fraction: 0.4", "mass_fraction", "< 1/3"),
    _dispersion_case("dispersions-probability", "failed-jet probability 1.5",
                     "failed_jet_probability: 1.5", "failed_jet_probability", "[0, 1]",
                     "1.5"),
    _dispersion_case("dispersions-zero-requirement", "a requirement of 0",
                     "requirements: {max_path_error_m: 0.0}",
                     "requirements.max_path_error_m", "> 0"),
    _dispersion_case("dispersions-huge-payload-mass-spread", "a payload mass spread "
                     "whose 3 sigma is -100 %", "payload_mass_fraction: 0.5",
                     "payload_mass_fraction", "< 1/3", "0.5"),
    _dispersion_case("dispersions-negative-payload-com-spread", "a negative payload "
                     "centre-of-mass spread", "payload_com_m: -0.02", "payload_com_m",
                     ">= 0", "-0.02"),
    Case("cli-montecarlo-bad-dispersions", "CLI",
         "montecarlo --dispersions with a negative spread",
         lambda c: _montecarlo(c, "--dispersions", os.fspath(
             c.write("jet_thrust_fraction: -1\n", "dispersions.yaml"))), ConfigError,
         ("dispersions.yaml", "jet_thrust_fraction", ">= 0")),
    Case("cli-montecarlo-missing-dispersions", "CLI",
         "montecarlo --dispersions of a missing file",
         lambda c: _montecarlo(c, "--dispersions", os.fspath(c.tmp / "none.yaml")),
         ConfigError, ("none.yaml", "no such file")),
    Case("cli-montecarlo-out-below-a-file", "CLI", "montecarlo --out below a file",
         lambda c: _montecarlo(c, "--out", os.fspath(c.write("x", "file.txt") / "mc")),
         OutputError, ("cannot create output folder", "file.txt is a file")),
    Case("simulate-noise-without-sampling", "API",
         "sensor noise on a continuous base hold",
         lambda c: Simulate(PlanBdg(c.line_problem()), "model-error",
                            SimulationOptions(attitude_control=True,
                                              attitude_noise_rad=1e-4)),
         ConfigError, ("sensor noise", "control_period_s")),
    Case("simulate-unknown-attitude-law", "API", "a base-hold law that does not exist",
         lambda c: Simulate(PlanBdg(c.line_problem()), "model-error",
                            SimulationOptions(attitude_control=True,
                                              attitude_law="quaternion")),
         ConfigError, ("attitude_law", "linear, rigid-body", "'quaternion'")),
    Case("simulate-silent-jet-unknown", "API", "a silent jet that is not a jet",
         lambda c: Simulate(PlanBdg(c.line_problem()), "nominal",
                            SimulationOptions(silent_jets=("jet9",))),
         ConfigError, ("silent jet 'jet9'", "jet1")),
]

# --- payloads and clearance (spacebot.system.payload, spacebot.geometry) -------
def _payload(fields: str) -> str:
    return LINE + f"payload: {{{fields}}}\n"


INERTIA = "inertia_kgm2: [0.5, 0.5, 0.5]"
# The tool through the bus: the elbow folds link 2 back onto the spacecraft.
INTO_BUS = ("path:\n  joint_spline:\n    waypoints: [[0.0, 0.8, 0.5], [0.0, 0.8, 1.6], "
            "[0.0, 0.8, 2.6]]\n")
NO_SHAPES_SDF = MODELS_DIR / "space_manipulator.sdf"


def _shapeless_system(c: Context) -> Path:
    """The paper's system on a copy of its SDFormat robot without shapes."""
    text = re.sub(r"\s*<(collision|visual) name=.*?</\1>", "", NO_SHAPES_SDF.read_text(),
                  flags=re.S)
    sdf = c.write(text, "robot.sdf")
    return c.write(c.paper_system("package://spacebot/space_manipulator.sdf",
                                  os.fspath(sdf)), "system.yaml")


PAYLOAD_CASES = [
    _task_case("payload-negative-mass", "a payload of negative mass",
               _payload(f"mass_kg: -5.0, {INERTIA}"), ConfigError, "payload.mass_kg",
               "[0, 1e+06]", "-5"),
    _task_case("payload-nan-mass", "a payload mass that is not a number",
               _payload(f"mass_kg: .nan, {INERTIA}"), ConfigError, "payload.mass_kg",
               "nan"),
    _task_case("payload-no-mass", "a payload without its mass", _payload(INERTIA),
               ConfigError, "payload.mass_kg is required"),
    _task_case("payload-inertia-not-symmetric", "a payload inertia that is not symmetric",
               _payload("mass_kg: 20, inertia_kgm2: [[0.5, 0.1, 0], [0, 0.5, 0], "
                        "[0, 0, 0.5]]"), ConfigError, "payload.inertia_kgm2",
               "symmetric"),
    _task_case("payload-inertia-not-positive", "a payload inertia with a negative moment",
               _payload("mass_kg: 20, inertia_kgm2: [0.5, -0.5, 0.5]"), ConfigError,
               "payload.inertia_kgm2", "positive definite"),
    _task_case("payload-inertia-triangle", "a payload inertia no body has (the triangle "
               "inequality)", _payload("mass_kg: 20, inertia_kgm2: [0.1, 0.1, 0.5]"),
               ConfigError, "payload.inertia_kgm2", "triangle inequality"),
    _task_case("payload-inertia-shape", "a payload inertia of two numbers",
               _payload("mass_kg: 20, inertia_kgm2: [0.5, 0.5]"), ConfigError,
               "payload.inertia_kgm2", "three principal moments or a 3x3 list"),
    _task_case("payload-com-far", "a payload centre of mass 12 m from the tool",
               _payload(f"mass_kg: 20, com_E_m: [12.0, 0, 0], {INERTIA}"), ConfigError,
               "payload.com_E_m", "within 10 m", "12"),
    _task_case("payload-unknown-shape", "a payload shape of an unknown kind",
               _payload(f"mass_kg: 20, {INERTIA}, shape: {{cone: 0.2}}"), ConfigError,
               "payload.shape", "unknown key 'cone'"),
    _task_case("payload-two-shapes", "a payload with two shapes",
               _payload(f"mass_kg: 20, {INERTIA}, shape: {{sphere: 0.2, box: [1, 1, 1]}}"),
               ConfigError, "payload.shape must have exactly one", "box", "sphere"),
    _task_case("payload-zero-size", "a payload shape of zero size",
               _payload(f"mass_kg: 20, {INERTIA}, shape: {{box: [0.3, 0.0, 0.3]}}"),
               ConfigError, "payload.shape.box", "> 0"),
    _task_case("task-negative-clearance", "a negative required clearance",
               LINE + "clearance_m: -0.01\n", ConfigError, "clearance_m", ">= 0", "-0.01"),
    _task_case("payload-into-last-link", "a payload whose shape reaches into the last "
               "link", _payload(f"mass_kg: 20, com_E_m: [-0.5, 0, 0], {INERTIA}, shape: "
                                "{box: [0.3, 0.3, 0.3]}"), ConfigError,
               "payload", "last link", "'link2'", "com_E_m"),
    Case("task-path-collides", "task file", "a path that drives the tool through the bus",
         lambda c: PlanPath(c.task(INTO_BUS)), CollisionError,
         ("the path is refused", "'bus' and 'tool' collide", "S = ", "rad")),
    Case("task-path-too-close", "task file", "a path closer than its clearance_m",
         lambda c: PlanPath(c.task(LINE + "clearance_m: 0.5\n")), CollisionError,
         ("the path is refused", "closer than clearance_m = 0.5 m", "S = ")),
    Case("cli-plan-path-collides", "CLI", "plan of a path through the bus",
         lambda c: ["plan", os.fspath(c.write(INTO_BUS)), "--grid-points", "200"],
         CollisionError, ("task.yaml: the path is refused", "'bus' and 'tool' collide")),
    Case("task-clearance-without-shapes", "task file",
         "a required clearance on a model without shapes",
         lambda c: PlanPath(LoadTask(c.write(
             LINE + f"system: {_shapeless_system(c)}\nclearance_m: 0.01\n"), GRID)),
         ConfigError, ("task.yaml: clearance_m = 0.01 m needs collision shapes",
                      "no pair of shapes")),
    Case("api-negative-payload-mass", "API", "LoadTask with a negative payload mass",
         lambda c: LoadTask(REFERENCE_TASK, GRID, payload_mass_kg=-1.0), ConfigError,
         ("payload mass (kg)", "[0, 1e+06]", "-1")),
    Case("cli-negative-payload-mass", "CLI", "plan --payload-mass -1",
         lambda c: ["plan", os.fspath(REFERENCE_TASK), "--payload-mass", "-1"], USAGE,
         ("--payload-mass", "[0, 1e+06]", "-1")),
    Case("cli-huge-payload-mass", "CLI", "plan --payload-mass 1e9",
         lambda c: ["plan", os.fspath(REFERENCE_TASK), "--payload-mass", "1e9"], USAGE,
         ("--payload-mass", "[0, 1e+06]", "1e9")),
    _task_case("payload-name-of-a-shape", "a payload named as a shape of the model",
               _payload(f"mass_kg: 20, com_E_m: [0.2, 0, 0], {INERTIA}, name: bus, "
                        "shape: {sphere: 0.1}"), ConfigError,
               "payload.name 'bus'", "name of a shape"),
]

def _move(start="{point: [2.0, 1.0, -0.4]}", goal="{point: [2.9, -0.5, -0.5]}",
          extra=""):
    return f"move:\n  start: {start}\n  goal: {goal}\n{extra}"


ARM7 = "system: " + os.fspath(MODELS_DIR / "arm7_system.yaml") + "\n"
ARM7_POSE = "{pose: {position: [3.35, 0.6, -0.54], rpy_rad: [0.6, 1.2, 0.9]}}"


def _load_move(c: Context, text: str):
    return SearchLoadTask(c.write(text), GRID)


def _move_case(id, bad, text, error, *fragments):
    return Case(id, "task file", bad, lambda c: _load_move(c, text), error,
                ("task.yaml",) + fragments)


MOVE_CASES = [
    _move_case("move-goal-out-of-reach", "a move whose goal is out of reach",
               _move(goal="{point: [6.0, 0.0, 0.0]}"), UnreachableError, "move.goal",
               "out of reach"),
    _move_case("move-goal-in-collision", "a move whose goal is inside the bus",
               _move(goal="{point: [1.3, 0.2, -0.2]}"), CollisionError, "move.goal",
               "in collision", "bus"),
    _move_case("move-start-too-close", "a move whose start is closer than clearance_m",
               _move(extra="clearance_m: 0.2\n"), CollisionError, "move.start",
               "clearance_m 0.2"),
    _move_case("move-start-is-goal", "a move whose start and goal are one configuration",
               _move(goal="{point: [2.0, 1.0, -0.4]}"), ConfigError,
               "start and goal are the same configuration"),
    _move_case("move-joints-wrong-length", "a move start of 2 joint angles for 3 joints",
               _move(start="{joints: [0.1, 0.2]}"), ConfigError,
               "move.start.joints has 2 angles, the arm has 3 joints"),
    _move_case("move-joints-outside-limits", "a move start beyond a joint's limits",
               ARM7 + _move(start="{joints: [5.0, 0, 0, 0, 0, 0, 0]}", goal=ARM7_POSE),
               ConfigError, "move.start.joints", "outside its limits", "5"),
    _move_case("move-point-for-7-joints", "a move to a point for a 7-joint arm",
               ARM7 + _move(start=ARM7_POSE), ConfigError, "move.goal.point is for a "
               "3-joint arm", "7 joints"),
    _move_case("move-pose-for-3-joints", "a move to a pose for the 3-joint arm",
               _move(goal=ARM7_POSE), ConfigError, "move.goal.pose is for a 6- or "
               "7-joint arm"),
    _move_case("move-and-path", "a task with both move and path",
               _move() + LINE,
               ConfigError, "either move", "not both", "line"),
    _move_case("move-endpoint-two-kinds", "a move start given as a point and joints",
               _move(start="{point: [2.0, 1.0, -0.4], joints: [0, 0, 1]}"), ConfigError,
               "move.start must have exactly one of", "point", "joints"),
    _move_case("move-empty", "an empty move: key", "move:\n", ConfigError,
               "move needs start and goal"),
    _move_case("move-start-speed", "a move with a start speed",
               _move(extra="start_speed: 0.3\n"), ConfigError,
               "a move starts and ends at rest", "0.3"),
    _move_case("move-goal-singular", "a move whose goal puts the wrist on the roll axis",
               _move(goal="{point: [1.5, 0.0, 0.0]}"), SingularityError, "move.goal",
               "the arm is at a singularity there"),
    _move_case("move-with-orientation", "a move task with an orientation profile",
               _move(extra="orientation: {interpolation: fixed, keys: [{rpy_rad: "
                     "[0, 0, 0]}]}\n"), ConfigError,
               "orientation is for a task with a path", "move.goal.pose"),
    _move_case("move-inertial-frame", "a move task in the inertial frame",
               _move(extra="mode: free\nframe: inertial\n"), ConfigError,
               "a move is given in the base frame B"),
    _move_case("move-propellant-without-max-time", "objective: propellant without "
               "max_time_s", _move(extra="objective: propellant\n"), ConfigError,
               "objective: propellant needs max_time_s"),
    _move_case("move-max-time-not-positive", "max_time_s: 0",
               _move(extra="max_time_s: 0\n"), ConfigError, "max_time_s",
               "positive", "0"),
    _move_case("move-unknown-objective", "objective: energy",
               _move(extra="objective: energy\n"), ConfigError,
               "objective must be one of time, propellant", "'energy'"),
    _move_case("move-propellant-objective", "objective: propellant (not offered yet)",
               _move(extra="objective: propellant\nmax_time_s: 4.0\n"), ConfigError,
               "objective: propellant is not offered by the path search"),
    _task_case("path-with-max-time", "max_time_s on a task that gives its path",
               LINE + "max_time_s: 3.0\n", ConfigError,
               "objective and max_time_s are for a move task"),
    Case("move-through-planning-loadtask", "API", "a move task given to "
         "spacebot.planning.LoadTask", lambda c: LoadTask(c.write(_move()), GRID),
         ConfigError, ("task.yaml", "a move task", "spacebot.LoadTask")),
    Case("cli-write-path-of-a-path-task", "CLI", "plan --write-path of a task with a path",
         lambda c: ["plan", os.fspath(REFERENCE_TASK), "--grid-points", "200",
                    "--write-path", os.fspath(c.tmp / "found.yaml")], ConfigError,
         ("--write-path writes the path a move task's search found",)),
    Case("cli-start-at-outside-the-path", "CLI", "plan --start-at beyond the path's end",
         lambda c: ["plan", os.fspath(REFERENCE_TASK), "--start-at", "3.0"], ConfigError,
         ("start-at S0 must be within the path", "[0, 2.27955) m", "3.0")),
    Case("cli-negative-start-speed", "CLI", "plan --start-speed -1",
         lambda c: ["plan", os.fspath(REFERENCE_TASK), "--start-at", "1.0",
                    "--start-speed", "-1"], ConfigError, ("start speed", ">= 0", "-1")),
    Case("cli-start-speed-beyond-braking", "CLI", "plan from a speed no braking can "
         "take", lambda c: ["plan", os.fspath(REFERENCE_TASK), "--start-at", "1.0",
                            "--start-speed", "1000"], InfeasibleError,
         ("the start speed S' = 1000 at S = 1 m is above the Limit Curve",
          "cannot be braked even at 1000 times the limits")),
    Case("cli-write-path-not-yaml", "CLI", "plan --write-path found.txt",
         lambda c: ["plan", os.fspath(REFERENCE_TASK), "--write-path",
                    os.fspath(c.tmp / "found.txt")], ConfigError,
         ("--write-path must name a .yaml file", "found.txt")),
]

def _export(c, *extra, task=REFERENCE_TASK, out=None):
    return ["export", os.fspath(task), "--to", "basilisk", "--out",
            os.fspath(out if out is not None else c.tmp / "export"), "--grid-points",
            "200", *extra]


def _reference_plan(c):
    path = c.tmp / "reference.npz"
    PlanBdg(LoadTask(REFERENCE_TASK, 200, robot=c.robot)).Save(path)
    return path


def _folder_with_notes(c):
    folder = c.tmp / "mine"
    folder.mkdir()
    (folder / "notes.txt").write_text("not an export")
    return folder


def _jet_fails(*extra, task=REFERENCE_RCS16):
    return ["simulate", os.fspath(task), "--grid-points", "200", *extra]


IN_FLIGHT_CASES = [
    Case("cli-jet-fails-at-outside-the-plan", "CLI", "simulate --jet-fails A_px --at 9",
         lambda c: _jet_fails("--jet-fails", "A_px", "--at", "9"), ConfigError,
         ("--at must be a time within the plan", "got 9.0")),
    Case("cli-jet-fails-unknown-jet", "CLI", "simulate --jet-fails nope",
         lambda c: _jet_fails("--jet-fails", "nope", "--at", "0.5"), ConfigError,
         ("--jet-fails: no jet named 'nope'", "A_px")),
    Case("cli-jet-fails-already-failed", "CLI",
         "simulate --failed-jets A_px --jet-fails A_px",
         lambda c: _jet_fails("--failed-jets", "A_px", "--jet-fails", "A_px",
                              "--at", "0.5"),
         ConfigError, ("jet A_px has already failed",)),
    Case("cli-jet-fails-negative-delay", "CLI", "simulate --detection-delay -0.01",
         lambda c: _jet_fails("--jet-fails", "A_px", "--at", "0.5", "--detection-delay",
                              "-0.01"), ConfigError,
         ("--detection-delay must be >= 0 s", "-0.01")),
    Case("cli-jet-fails-without-at", "CLI", "simulate --jet-fails A_px (no --at)",
         lambda c: _jet_fails("--jet-fails", "A_px"), ConfigError,
         ("--jet-fails needs --at T",)),
    Case("cli-at-without-jet-fails", "CLI", "simulate --at 0.5 (no --jet-fails)",
         lambda c: _jet_fails("--at", "0.5"), ConfigError,
         ("--at applies with --jet-fails",)),
    Case("cli-jet-stuck-open-not-countered", "CLI",
         "simulate --jet-fails jet1 --stuck on (the paper's six)",
         lambda c: _jet_fails("--jet-fails", "jet1", "--at", "0.5", "--stuck", "on",
                              task=REFERENCE_TASK), ConfigError,
         ("with jet1 stuck open", "no wrench along", "cannot hold the base")),
]

EXPORT_CASES = [
    Case("cli-export-unknown-target", "CLI", "export --to mujoco",
         lambda c: ["export", os.fspath(REFERENCE_TASK), "--to", "mujoco", "--out",
                    os.fspath(c.tmp / "x")], USAGE,
         ("--to", "invalid choice: 'mujoco'", "basilisk")),
    Case("cli-export-control-hz-zero", "CLI", "export --control-hz 0",
         lambda c: _export(c, "--control-hz", "0"), ConfigError,
         ("--control-hz must be a positive number (> 0)", "got 0.0")),
    Case("cli-export-period-below-min-on-time", "CLI",
         "export --control-hz 100 with 20 ms thrusters",
         lambda c: _export(c, "--control-hz", "100", task=REFERENCE_RCS16), ConfigError,
         ("--control-hz 100", "shorter than jet A_px's minimum on-time 0.02 s",
          "at most 50 Hz")),
    Case("cli-export-unwritable-out", "CLI", "export --out below a file",
         lambda c: _export(c, out=c.write("x", "file.txt") / "export"), OutputError,
         ("cannot write", "file.txt is a file, not a folder")),
    Case("cli-export-out-holds-other-files", "CLI", "export --out a folder of other files",
         lambda c: _export(c, out=_folder_with_notes(c)), OutputError,
         ("holds other files than a Basilisk export",)),
    Case("cli-export-plan-for-another-model", "CLI", "export --plan of another system",
         lambda c: _export(c, "--plan", os.fspath(_reference_plan(c)),
                           task=REFERENCE_RCS16),
         ConfigError, ("the plan was made for another model", "paper_system.yaml")),
    Case("cli-export-period-longer-than-the-plan", "CLI", "export --control-hz 1e-9",
         lambda c: _export(c, "--control-hz", "1e-9"), ConfigError,
         ("--control-hz 1e-09", "longer than the plan")),
    Case("cli-export-plan-with-method", "CLI", "export --plan FILE --method convex",
         lambda c: _export(c, "--plan", os.fspath(_reference_plan(c)), "--method",
                           "convex"), ConfigError,
         ("with --plan the saved plan is exported as it is",)),
    Case("cli-export-wheels-mode", "CLI", "export a plan in wheels mode",
         lambda c: _export(c, task=MODELS_DIR / "tasks" / "reference_wheels.yaml"),
         ConfigError, ("mode wheels", "reaction wheels", "--mode held")),
]

SMOOTH_CASES = [
    _task_case("task-path-jerk-zero", "a path-jerk limit of zero",
               LINE + "limits: {max_path_jerk: 0.0}\n", ConfigError,
               "limits.max_path_jerk", "positive", "0.0"),
    _task_case("task-joint-jerk-negative", "a negative joint-jerk limit",
               LINE + "limits: {max_joint_jerk_rad_s3: -2.0}\n", ConfigError,
               "limits.max_joint_jerk_rad_s3", "positive", "-2.0"),
    _task_case("task-torque-rate-zero", "a torque-rate limit of zero",
               LINE + "limits: {max_torque_rate_Nm_s: 0}\n", ConfigError,
               "limits.max_torque_rate_Nm_s", "positive"),
    _task_case("task-residual-deflection-zero", "a residual deflection bound of zero",
               LINE + "max_residual_deflection_rad: 0.0\n", ConfigError,
               "max_residual_deflection_rad", "positive"),
    Case("cli-plan-jerk-too-small-for-end-speed", "CLI",
         "a jerk limit too small for the path's end conditions",
         lambda c: ["plan", _cli_task(c, LINE + "start_speed: 0.5\n"
                                      "limits: {max_path_jerk: 0.01}\n")],
         InfeasibleError, ("max_path_jerk 0.01 is too small for the path's end "
                           "conditions", "from S' = 0.5 to 0", "at least")),
    Case("cli-plan-bdg-with-jerk-limit", "CLI",
         "--method bdg on a task with a jerk limit",
         lambda c: ["plan", _cli_task(c, LINE + "limits: {max_path_jerk: 5.0}\n"),
                    "--method", "bdg"],
         ConfigError, ("method bdg cannot hold", "max_path_jerk 5", "method smooth")),
]

VIBRATION_CASES = [
    Case("cli-plan-residual-bound-without-appendages", "CLI",
         "max_residual_deflection_rad on a system without appendages",
         lambda c: ["plan", _cli_task(c, LINE + "mode: free\n"
                                      "max_residual_deflection_rad: 0.01\n"),
                    "--grid-points", "200"],
         ConfigError, ("max_residual_deflection_rad", "has no appendages")),
    Case("cli-plan-residual-bound-held", "CLI",
         "max_residual_deflection_rad in held mode",
         lambda c: ["plan", os.fspath(c.write(
             (MODELS_DIR / "tasks" / "arm7_pose_flexible.yaml").read_text()
             .replace("../arm7_flexible_system.yaml",
                      os.fspath(MODELS_DIR / "arm7_flexible_system.yaml"))
             .replace("mode: free", "mode: held")
             + "max_residual_deflection_rad: 0.01\n")), "--grid-points", "300"],
         ConfigError, ("max_residual_deflection_rad plans for mode free", "mode held")),
]

# --- flexible appendages (spacebot.system.appendages)
FLEXIBLE_SYSTEM = MODELS_DIR / "arm7_flexible_system.yaml"


def _flexible_system(c, old: str, new: str):
    """The flexible 7-DOF servicer's system file with old replaced by new
    (in its first appendage)."""
    text = FLEXIBLE_SYSTEM.read_text()
    assert old in text, old
    return c.system(text.replace("package://spacebot/arm7_manipulator.sdf",
                                 os.fspath(MODELS_DIR / "arm7_manipulator.sdf"))
                    .replace(old, new, 1))


def _appendage_case(id, bad, old, new, *fragments):
    return Case(id, "system file", bad, lambda c: _flexible_system(c, old, new),
                ConfigError, ("system.yaml",) + fragments)


APPENDAGE_CASES = [
    _appendage_case("system-appendage-frequency-zero", "an appendage frequency of zero",
                    "frequency_Hz: 0.5", "frequency_Hz: 0.0",
                    "appendages[0].frequency_Hz", "positive", "0.0"),
    _appendage_case("system-appendage-damping-one", "a damping ratio of 1",
                    "damping_ratio: 0.005", "damping_ratio: 1.0",
                    "appendages[0].damping_ratio", "[0, 1)", "1.0"),
    _appendage_case("system-appendage-damping-negative", "a negative damping ratio",
                    "damping_ratio: 0.005", "damping_ratio: -0.1",
                    "appendages[0].damping_ratio", "[0, 1)", "-0.1"),
    _appendage_case("system-appendage-unknown-body", "an appendage on an unknown body",
                    "    body: spacecraft", "    body: bus_panel",
                    "appendages[0] (array_left)", "'bus_panel' is not a body"),
    _appendage_case("system-appendage-axis-zero", "a hinge axis of zero length",
                    "hinge_axis_B: [1.0, 0.0, 0.0]", "hinge_axis_B: [0.0, 0.0, 0.0]",
                    "appendages[0].hinge_axis_B", "zero length"),
    _appendage_case("system-appendage-no-mode", "an appendage with neither mode nor "
                    "stiffness", "frequency_Hz: 0.5", "stiffness_Nm_per_rad: 60.0",
                    "appendages[0] (array_left)", "needs either frequency_Hz",
                    "not both"),
    _appendage_case("system-appendage-mass-zero", "an appendage of zero mass",
                    "mass_kg: 3.0", "mass_kg: 0.0", "appendages[0].mass_kg", "positive"),
    _appendage_case("system-appendage-inertia-impossible",
                    "inertia moments breaking the triangle inequality",
                    "inertia_kgm2: [1.0, 0.16, 1.16]", "inertia_kgm2: [1.0, 0.16, 3.0]",
                    "appendages[0]", "not a body's", "sum of the other two"),
    _appendage_case("system-appendage-named-like-a-body",
                    "an appendage named like a body of the model",
                    "name: array_left", "name: spacecraft",
                    "'spacecraft' is the name of a body"),
]

CASES = (TASK_CASES + SYSTEM_CASES + API_CASES + CLI_CASES + SIZE_CHECK_CASES
         + MODE_CASES + POSE_CASES + MONTECARLO_CASES + PAYLOAD_CASES
         + MOVE_CASES + EXPORT_CASES + IN_FLIGHT_CASES + APPENDAGE_CASES + SMOOTH_CASES
         + VIBRATION_CASES)

# Cases of tests/test_model.py, listed in docs/errors.md but not run again here.
TEST_MODEL_CASES = [
    ("system file", "unknown key", "test_unknown_key"),
    ("system file", "unknown key in a jet", "test_unknown_key_in_a_jet"),
    ("system file", "no jets", "test_missing_jets"),
    ("system file", "jet without max_force_N", "test_jet_without_max_force"),
    ("system file", "jet max_force_N 0 or -1", "test_non_positive_max_force"),
    ("system file", "jet direction of zero length", "test_zero_length_jet_direction"),
    ("system file", "all jets along X_B (rank 3)", "test_jets_that_cannot_hold_the_base"),
    ("system file", "malformed YAML", "test_malformed_yaml"),
    ("model file", "SDFormat effort limit 0", "test_sdf_zero_effort_limit"),
    ("model file", "SDFormat joint without effort limit", "test_sdf_missing_effort_limit"),
    ("system file", "model file not there", "test_missing_model_file"),
    ("system file", "arm joint not in the model", "test_unknown_arm_joint"),
]

def run_case(case: Case, ctx: Context):
    """Runs one case; returns (exception type name, message as printed).

    API and file cases: the exception raised, which must be case.error.  CLI
    cases: `spacebot.cli.app.main` must exit 2 with one stderr line and no
    traceback; the line is the message (test_cli_type_matches_api checks that
    it is the library exception's).  AssertionError when a case does not fail
    as it must.
    """
    if case.is_cli:
        argv = case.run(ctx)
        err = io.StringIO()
        out = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
            try:
                code = cli.main(argv)
            except SystemExit as e:
                code = e.code
        text = err.getvalue()
        assert code == 2, (code, text)
        assert "Traceback" not in text, text
        lines = text.strip().splitlines()
        assert len(lines) == 1, text
        name = "usage (argparse)" if case.error is USAGE else case.error.__name__
        return name, lines[0]
    with pytest.raises(case.error) as info:
        case.run(ctx)
    return type(info.value).__name__, str(info.value)


@pytest.fixture()
def ctx(tmp_path, robot):
    return Context(tmp_path, robot)


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input(case, ctx):
    name, message = run_case(case, ctx)
    assert message.strip()
    for fragment in case.fragments:
        assert fragment in message, f"{fragment!r} not in {message!r}"
    # An exception type per kind of problem, and the kinds do not overlap.
    if not case.is_cli:
        assert name == case.error.__name__, name


def test_cli_type_matches_api(ctx):
    """The CLI prints the message of the library's exception: the same text as
    the API raises (for a case of each kind)."""
    for text, error in ((LINE + "start_speed: 100\n", InfeasibleError),
                        (_line(end="[4.6, -0.5, -0.8]"), UnreachableError)):
        path = ctx.write(text)
        with pytest.raises(error) as info:
            PlanBdg(LoadTask(path, 100))
        _, line = run_case(
            Case("x", "CLI", "", lambda c: ["plan", os.fspath(path), "--grid-points",
                                            "100"], error, ()), ctx)
        message = " ".join(str(info.value).split())
        if path.name not in message:  # the CLI names the task file it is about
            message = f"{path}: {message}"
        assert line == f"spacebot: error: {message}"


def test_catalogue_ids_unique_and_documented():
    ids = [c.id for c in CASES]
    assert len(ids) == len(set(ids))
    docs = Path(__file__).resolve().parents[1] / "docs" / "errors.md"
    text = docs.read_text()
    missing = [i for i in ids if f"`{i}`" not in text]
    assert not missing, f"docs/errors.md lacks {missing}: run docs/make_errors_table.py"
    for _, _, test in TEST_MODEL_CASES:
        assert test in text


def test_the_catalogue_is_large_and_covers_every_kind():
    kinds = {c.error for c in CASES} - {USAGE}
    assert {ConfigError, UnreachableError, SingularityError, InfeasibleError,
            OutputError} <= kinds
    assert len(CASES) + len(TEST_MODEL_CASES) >= 100
