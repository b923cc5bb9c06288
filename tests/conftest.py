"""Shared fixtures of the spacebot tests, and the hypothesis profiles.

Profiles (tests/test_properties.py): "ci" is what `make test` runs -- a fixed
seed (derandomized) and a small example budget; "long" is the on-demand run
(`make test-long`).  Choose with the environment variable HYPOTHESIS_PROFILE.
"""

import os

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, settings

from spacebot.system.model import MakeSpaceRobot

# No "explain" phase: it re-runs a failing example hundreds of times (minutes of
# planning); the failing example and its notes are printed all the same.
_PHASES = [Phase.explicit, Phase.reuse, Phase.generate, Phase.target, Phase.shrink]

settings.register_profile(
    "ci",
    max_examples=40,
    derandomize=True,
    deadline=None,
    database=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
    phases=_PHASES,
)
settings.register_profile(
    "long",
    max_examples=200,
    deadline=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
    phases=_PHASES,
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture(scope="session")
def robot():
    """The paper's system (models/paper_system.yaml) as a standalone plant."""
    return MakeSpaceRobot()


@pytest.fixture(scope="session")
def workspace(robot):
    """(shoulder, reach) of the paper's arm, as tests/test_campaign.py draws
    its random tasks from."""
    context = robot.plant.CreateDefaultContext()
    shoulder = robot.arm_joints[0].frame_on_child().CalcPoseInWorld(context).translation()
    tip = robot.end_effector_frame.CalcPoseInWorld(context).translation()
    return shoulder, float(np.linalg.norm(tip - shoulder))


def pytest_addoption(parser):
    parser.addoption(
        "--campaign-tasks", type=int, default=None, dest="campaign_tasks",
        help="number of seeded random tasks of tests/test_campaign.py "
        "(default: its CI_TASKS)",
    )
    parser.addoption(
        "--search-pairs", type=int, default=None, dest="search_pairs",
        help="number of seeded random start/goal pairs of tests/test_search_campaign.py "
        "(default: none, the campaign is skipped; make test-long runs 30)",
    )


def pytest_collection_modifyitems(config, items):
    """Tests marked long (slow variants of tests CI runs in a faster form)
    run only with --campaign-tasks, as make test-long passes it."""
    if config.getoption("campaign_tasks"):
        return
    skip = pytest.mark.skip(
        reason="a slow variant: runs in make test-long (--campaign-tasks)")
    for item in items:
        if "long" in item.keywords:
            item.add_marker(skip)
