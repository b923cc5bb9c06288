"""The fastest collision-free motion between two poses: a move task's path found.

`FindMotion` turns a move task (`move: {start, goal}`) into an ordinary task:

1. the start and goal as joint angles (`spacebot.search.endpoints`), checked
   against the joint limits, the arm's reach and the clearance; a goal given as
   a tip point or pose takes each joint's turn nearest the start (`NearestTurn`:
   no joint winds the long way round);
2. the starting guesses (`StartingGuesses`): the straight line in joint
   space, the straight line in Cartesian space (the tip's line; for a 6/7-
   joint arm with the orientation slerped between the ends), and bumped
   joint paths through K via points, drawn from a seeded stream;
3. each timed by the ordinary planner on the task's grid (`PlanPath`, the
   switching-point method, its clearance certified);
4. the REFINE_STARTS most promising ones improved by sequential convex steps
   on a coarser grid (`spacebot.search.refine`);
5. the fastest of all that `PlanPath` accepts, as a task: a `joint_spline`
   path through its waypoints (or the Cartesian line), written with
   `WriteFoundTask` so that `plan` on the file gives the same time.

Nothing here knows which actuator binds: the time is the core's planner's.
"""

from __future__ import annotations

import copy
import dataclasses
import logging
import os
import time
from typing import Callable, Optional

import numpy as np
from pydrake.common.yaml import yaml_dump_typed

from spacebot.config.files import MODELS_DIR
from spacebot.config.task import (
    JointSplinePathConfig,
    LinePathConfig,
    OrientationConfig,
    OrientationKeyConfig,
    PathConfig,
    TaskConfig,
)
from spacebot.core.errors import (
    CollisionError,
    ConfigError,
    InfeasibleError,
    SpacebotError,
)
from spacebot.core.files import atomic_write_text
from spacebot.dynamics.rates import RateLimits
from spacebot.path.curves import SplinePath
from spacebot.planning import PlanPath
from spacebot.planning.clearance import SceneOf
from spacebot.planning.problem import MakePathProblem, PathProblem, WithTipSpeedLimit
from spacebot.search.endpoints import (
    CheckEndpointClear,
    EndpointJoints,
    EndpointPose,
    NearestTurn,
)
from spacebot.search.refine import JointPathFamily, RefineOptions, RefinePath

_logger = logging.getLogger(__name__)

SEARCH_COORDINATES = 15
"""About how many via-point coordinates the searched joint splines have: K =
max(2, round(15 / joints)) via points between start and goal (each
coordinate costs one problem a step).  On the reference move (3 joints):
3 via points 2.02 s, 5 via points 2.00 s, 7 no better and slower a step; a
7-joint arm gets 2 (14 coordinates)."""


def NumViaPoints(num_joints: int) -> int:
    """The via points of a searched joint spline of an arm of num_joints."""
    return max(2, round(SEARCH_COORDINATES / num_joints))

SEARCH_GRID_POINTS = 80
"""The refinement's grid.  Its times run 0.5-1 % above the task grid's
(N = 1000), the same for every path, so it ranks paths alike; the found path
is timed again on the task's grid."""

NUM_BUMPED_GUESSES = 4
"""Bumped joint paths among the starting guesses (seeded)."""

BUMP_RAD = 0.5
"""The largest displacement of a bumped guess from the joint line [rad]."""

REFINE_STARTS = 1
"""How many of the best starting guesses are refined (measured on the
reference move: the second best refined to the same time within 0.3 %, at
twice the cost)."""


@dataclasses.dataclass
class Guess:
    """A starting guess: its name, its task (None: not applicable), its time by
    `PlanPath` on the task's grid [s] (None: refused, note says why) and that
    plan."""

    name: str
    config: Optional[TaskConfig] = None
    time_s: Optional[float] = None
    note: str = ""
    via: Optional[np.ndarray] = None
    error: Optional[SpacebotError] = None
    plan: object = dataclasses.field(default=None, repr=False)


@dataclasses.dataclass
class PathSearch:
    """What the path search did and found.

    guesses: the starting guesses; time_s: the found motion's time by
    `PlanPath` on the task's grid [s]; evaluations: the timings of candidate
    paths (on either grid); search_s: the search's wall time [s]; found: the
    name of the found path ("refined" or a guess's name); config: the found
    path as an ordinary task; start_q, goal_q: the ends' joint angles [rad].
    """

    guesses: list
    time_s: float
    evaluations: int
    search_s: float
    found: str
    config: TaskConfig
    start_q: np.ndarray
    goal_q: np.ndarray

    def Summary(self) -> dict:
        """The JSON of `plan --json`'s path_search (DESIGN's keys and found)."""
        return {
            "guesses": [{"name": g.name, "time_s": g.time_s}
                        | ({"note": g.note} if g.note else {}) for g in self.guesses],
            "time_s": self.time_s,
            "evaluations": self.evaluations,
            "search_s": self.search_s,
            "found": self.found,
        }

    @property
    def best_guess(self) -> Optional[Guess]:
        timed = [g for g in self.guesses if g.time_s is not None]
        return min(timed, key=lambda g: g.time_s) if timed else None


def _with_path(config: TaskConfig, path: PathConfig,
               orientation: Optional[OrientationConfig] = None) -> TaskConfig:
    """config as an ordinary task on path (its move keys dropped)."""
    found = copy.deepcopy(config)
    found.move, found.path, found.orientation = None, path, orientation
    found.objective, found.max_time_s = "time", None
    return found


def _joint_task(config: TaskConfig, waypoints: np.ndarray) -> TaskConfig:
    return _with_path(config, PathConfig(joint_spline=JointSplinePathConfig(
        waypoints=[[float(x) for x in row] for row in waypoints])))


def _via_fractions(k: int) -> np.ndarray:
    return np.arange(1, k + 1) / (k + 1)


def StartingGuesses(config: TaskConfig, robot, q_start, q_goal, seed: int = 0,
                    num_via: Optional[int] = None) -> list:
    """The starting guesses (`Guess`, untimed) of a move between arm angles
    q_start and q_goal: joint_line, cartesian_line (where both ends are a
    point or a pose) and NUM_BUMPED_GUESSES bumped joint paths drawn from
    default_rng(seed), each via point displaced by up to BUMP_RAD along one
    random direction (sin-shaped along the path), inside the joint limits.
    num_via: the via points (None: `NumViaPoints`)."""
    num_via = NumViaPoints(q_start.size) if num_via is None else num_via
    fractions = _via_fractions(num_via)
    line = q_start + fractions[:, None] * (q_goal - q_start)
    guesses = [Guess("joint_line", _joint_task(config, np.vstack([q_start, q_goal])),
                     via=line)]
    move = config.move
    if move.start.joints is None and move.goal.joints is None:
        (p0, r0), (p1, r1) = (EndpointPose(move.start, "move.start"),
                              EndpointPose(move.goal, "move.goal"))
        orientation = None
        if r0 is not None:
            orientation = OrientationConfig(interpolation="slerp", keys=[
                OrientationKeyConfig(quaternion_wxyz=[float(x) for x in r])
                for r in (r0, r1)])
        if np.linalg.norm(p1 - p0) < 1e-9:
            guesses.append(Guess("cartesian_line", note="start and goal share a tip "
                                 "position"))
        else:
            guesses.append(Guess("cartesian_line", _with_path(config, PathConfig(
                line=LinePathConfig(start=p0.tolist(), end=p1.tolist())), orientation)))
    rng = np.random.default_rng(seed)
    lower, upper = robot.arm_joint_limits
    for i in range(NUM_BUMPED_GUESSES):
        direction = rng.normal(size=q_start.size)
        direction *= BUMP_RAD / max(np.max(np.abs(direction)), 1e-12)
        via = np.clip(line + np.sin(np.pi * fractions)[:, None] * direction, lower, upper)
        guesses.append(Guess(f"bumped_{i + 1}", _joint_task(
            config, np.vstack([q_start, via, q_goal])), via=via))
    return guesses


def _fingerprint(config: TaskConfig) -> str:
    return yaml_dump_typed(config)


class _Timer:
    """Times tasks with `PlanPath` on the task's grid, once each."""

    def __init__(self, load: Callable):
        self.load = load
        self.evaluations = 0
        self._seen: dict = {}

    def Time(self, config: TaskConfig):
        """(the plan, None) or (None, the error that refused it)."""
        key = _fingerprint(config)
        if key not in self._seen:
            self.evaluations += 1
            try:
                # Candidates are timed by the switching points: a task's
                # third-order limits and residual bound apply to the found
                # path's own plan (`PlanPath` on the written task).
                problem = dataclasses.replace(
                    self.load(config), rate_limits=RateLimits(),
                    max_residual_deflection_rad=None)
                self._seen[key] = (PlanPath(problem, "bdg"), None)
            except SpacebotError as e:
                self._seen[key] = (None, e)
        return self._seen[key]


def _family_maker(reference: PathProblem) -> Callable:
    """Joint-spline problems with reference's robot, limits, failed jets,
    mode and tip-speed limit, on any grid."""
    def make(waypoints, num_points):
        problem = MakePathProblem(
            reference.robot, SplinePath(waypoints, space="joint",
                                        where="the search's path"),
            num_points=num_points, elbow_sign=reference.elbow_sign,
            jet_force_N=reference.jet_force_N,
            motor_torque_Nm=reference.motor_torque_Nm,
            failed_jets=reference.failed_jets, mode=reference.actuation,
            max_joint_step_rad=10.0)
        if reference.max_tip_speed_m_s is not None:
            problem = WithTipSpeedLimit(problem, reference.max_tip_speed_m_s)
        return problem
    return make


def _via_of(plan, fractions: np.ndarray) -> np.ndarray:
    """The joint angles of a planned path at fractions of its length."""
    problem = plan.problem
    return problem.KinematicsAt(fractions * problem.path.length).q


def FindMotion(config: TaskConfig, load: Callable, robot, seed: int = 0,
               options: RefineOptions = RefineOptions()) -> PathSearch:
    """The path search of a move task (see the module docstring).

    load(TaskConfig) -> `PathProblem`: the problem of an ordinary task with
    the command's grid, mode, failed jets and payload (`spacebot.search.
    LoadTask`'s).  robot: the task's `SpaceRobot`.  Raises ConfigError for
    bad endpoints (joint count or limits, reach) and objective: propellant,
    CollisionError where start or goal is in collision or no path found is
    collision-free, InfeasibleError where none can be traversed or the
    fastest takes longer than max_time_s."""
    started = time.perf_counter()
    if config.objective != "time":
        raise ConfigError(
            "objective: propellant is not offered by the path search yet (it "
            "minimises the time); plan the found path with --method convex and read "
            "its propellant, or leave objective out")
    scene = SceneOf(robot)
    has_pairs = scene.has_shapes and bool(scene.pairs)
    q_start = EndpointJoints(robot, config.move.start, config, "move.start")
    q_goal = EndpointJoints(robot, config.move.goal, config, "move.goal")
    if config.move.goal.joints is None:  # a tip point or pose: the nearest turn
        q_goal = NearestTurn(robot, q_goal, q_start)
    if np.max(np.abs(q_goal - q_start)) < 1e-9:
        raise ConfigError("move: start and goal are the same configuration (joint "
                          f"angles {np.round(q_start, 6).tolist()}): there is nothing "
                          "to move")
    required = config.clearance_m
    for q, where in ((q_start, "move.start"), (q_goal, "move.goal")):
        CheckEndpointClear(scene if has_pairs else None, q, required, where)

    timer = _Timer(load)
    guesses = StartingGuesses(config, robot, q_start, q_goal, seed)
    reference = None
    for guess in guesses:
        if guess.config is None:
            continue
        plan, error = timer.Time(guess.config)
        if plan is None:
            guess.note, guess.error = str(error), error
            continue
        guess.time_s, guess.plan = plan.duration, plan
        if guess.name == "joint_line":
            reference = plan.problem
        if guess.via is None:  # the Cartesian line: its joints at the fractions
            guess.via = _via_of(plan, _via_fractions(NumViaPoints(q_start.size)))
    if reference is None:  # the joint line's problem, even where it collides
        reference = load(guesses[0].config)

    family = JointPathFamily(_family_maker(reference), q_start, q_goal,
                             SEARCH_GRID_POINTS, scene if has_pairs else None,
                             required + options.clearance_margin_m)
    seeds = [family.Evaluate(g.via) for g in guesses if g.via is not None]
    seeds = sorted((c for c in seeds if np.isfinite(c.merit)), key=lambda c: c.merit)
    candidates = []
    for start in seeds[:REFINE_STARTS]:
        best, accepted = RefinePath(family, start, options)
        candidates.append((best, accepted))

    found, found_name, found_time = None, "", np.inf
    best_guess = min((g for g in guesses if g.time_s is not None),
                     key=lambda g: g.time_s, default=None)
    if best_guess is not None:
        found, found_name, found_time = best_guess.config, best_guess.name, \
            best_guess.time_s
    for best, accepted in candidates:
        # The last accepted step first; an earlier one where the clearance
        # between the grid points refuses it.
        for candidate in reversed(accepted[-3:]):
            task = _joint_task(config, family.Waypoints(candidate.via))
            plan, _ = timer.Time(task)
            if plan is not None:
                if plan.duration < found_time:
                    found, found_name, found_time = task, "refined", plan.duration
                break
    if found is None:
        first = next(g for g in guesses if g.note)
        error = (CollisionError if any(isinstance(g.error, CollisionError)
                                       for g in guesses) else InfeasibleError)
        raise error(f"move: no collision-free path found from start to goal: every "
                    f"starting guess is refused (the first, {first.name}: {first.note}) "
                    "and the refinement found none")
    if config.max_time_s is not None and found_time > config.max_time_s:
        raise InfeasibleError(
            f"move: the fastest motion found takes {found_time:.6g} s, more than "
            f"max_time_s = {config.max_time_s:g} s")
    return PathSearch(
        guesses=guesses, time_s=float(found_time),
        evaluations=timer.evaluations + family.evaluations,
        search_s=time.perf_counter() - started, found=found_name, config=found,
        start_q=q_start, goal_q=q_goal)


def WriteFoundTask(search: PathSearch, filename: "str | os.PathLike",
                   source: str = "") -> None:
    """Writes the found path as an ordinary task file (atomically): `plan`
    on it gives search.time_s on the same grid.  The system is written
    relative to the file (a package:// URL as it is)."""
    config = copy.deepcopy(search.config)
    folder = os.path.dirname(os.path.abspath(os.fspath(filename)))
    if not config.system.startswith("package://"):
        system = os.path.abspath(config.system)
        shipped = os.path.relpath(system, MODELS_DIR)
        # A shipped system by its URL (it is found from any folder), another
        # relative to the file.
        config.system = (f"package://spacebot/{shipped}" if not shipped.startswith("..")
                         else os.path.relpath(system, folder))
    about = f" {source}" if source else ""
    header = (f"# The path spacebot's path search found for the move task{about}:\n"
              f"# {search.found}, {search.time_s:.6g} s by the switching-point planner "
              f"(the best starting guess: "
              + (f"{search.best_guess.name}, {search.best_guess.time_s:.6g} s"
                 if search.best_guess else "none") + ").\n")
    atomic_write_text(filename, header + yaml_dump_typed(config, defaults=TaskConfig()))
