"""The path search on seeded random moves across the workspace (make test-long).

Pairs of arm configurations are drawn uniformly inside the joint limits
(the 3-joint arm's in [-pi, pi]), each redrawn until it is 5 cm clear of
the spacecraft; the move's ends are their tip points
(3 joints, on the start's elbow branch) or tip poses (the 7-joint arm).
Ends the arms cannot take (in collision, singular, out of reach on the
branch) are refusals, counted.  Every found motion must be collision-free
(certified), re-plan from its written task to its reported time within
1e-6 and be no slower than its best starting guess; the gains over the
Cartesian line are printed (median, worst).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from pydrake.math import RigidTransform
from test_search import CheckRandomMove, _move

from spacebot.config.files import MODELS_DIR
from spacebot.config.task import EndpointConfig, PoseEndpointConfig, TaskConfig
from spacebot.core.errors import CollisionError, SingularityError, UnreachableError
from spacebot.kinematics.common import ArmKinematics
from spacebot.planning.clearance import SceneOf
from spacebot.search.endpoints import EndpointJoints
from spacebot.system.model import MakeSpaceRobot

SEED = 2027
SEVEN_DOF_SHARE = 1 / 3
CLEARANCE_M = 0.02


def _endpoints(robot, rng, pose: bool):
    """Two ends, each 5 cm clear of the spacecraft as the move takes it (the
    arm's angles there by the move's own inverse kinematics: the paper's
    closed form may pick the other roll solution than the one drawn, the
    7-joint arm's pose IK another posture), and the elbow sign of the
    3-joint arm's move."""
    plant = robot.plant
    lower = np.maximum(plant.GetPositionLowerLimits()[robot.arm_q_indices], -np.pi)
    upper = np.minimum(plant.GetPositionUpperLimits()[robot.arm_q_indices], np.pi)
    kin = ArmKinematics(robot)
    scene = SceneOf(robot)
    config = TaskConfig()
    ends = []
    while len(ends) < 2:
        q = rng.uniform(lower, upper)
        kin.set(q)
        p = kin.position()
        if pose:
            X = RigidTransform(kin.frame_E.CalcPoseInWorld(kin.context))
            end = EndpointConfig(pose=PoseEndpointConfig(
                position=p.tolist(),
                quaternion_wxyz=X.rotation().ToQuaternion().wxyz().tolist()))
        else:
            if not ends:  # the move's elbow branch: the first end's
                config.elbow_sign = 1 if np.sin(q[-1]) >= 0 else -1
            end = EndpointConfig(point=p.tolist())
        try:
            q = EndpointJoints(robot, end, config, "end")
        except (SingularityError, UnreachableError):
            continue
        if np.min(scene.Distances(q[None, :])) >= 0.05:
            ends.append(end)
    return ends, config.elbow_sign


@pytest.fixture(scope="module")
def pairs(request):
    count = request.config.getoption("search_pairs")
    if not count:
        pytest.skip("the random-move campaign runs in make test-long (--search-pairs)")
    return count


def test_random_move_campaign(pairs, tmp_path):
    rng = np.random.default_rng(SEED)
    robots = {"paper": MakeSpaceRobot(),
              "arm7": MakeSpaceRobot(MODELS_DIR / "arm7_system.yaml")}
    seven = int(round(pairs * SEVEN_DOF_SHARE))
    results, refused = [], []
    for i in range(pairs):
        name = "arm7" if i < seven else "paper"
        robot = robots[name]
        (start, goal), elbow_sign = _endpoints(robot, rng, pose=name == "arm7")
        config = _move(start, goal, system=str(robot.system_file),
                       clearance_m=CLEARANCE_M, elbow_sign=elbow_sign)
        try:
            time_s, cartesian = CheckRandomMove(config, tmp_path, iterations=40)
        except (SingularityError, UnreachableError, CollisionError) as e:
            refused.append((name, type(e).__name__, str(e)[:120]))
            continue
        if time_s is None:
            refused.append((name, "refused", cartesian[:120]))
            continue
        results.append((name, time_s, cartesian))
        print(f"{i:2d} {name:5s} found {time_s:.4f} s, Cartesian line "
              + (f"{cartesian:.4f} s" if cartesian else "refused"), flush=True)
    gains = [1 - t / c for _, t, c in results if c is not None]
    print(json.dumps({"pairs": pairs, "found": len(results), "refused": len(refused),
                      "refusals": refused,
                      "gain_over_cartesian": {"median": float(np.median(gains)),
                                              "worst": float(np.min(gains)),
                                              "best": float(np.max(gains)),
                                              "with_cartesian": len(gains)},
                      "by_arm": {n: sum(r[0] == n for r in results) for n in robots}},
                     indent=1))
    assert len(results) >= 0.9 * pairs
