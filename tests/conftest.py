"""Shared fixtures of the spacebot tests."""

import pytest

from spacebot.model import MakeSpaceRobot


@pytest.fixture(scope="session")
def robot():
    """The paper's system (models/paper_system.yaml) as a standalone plant."""
    return MakeSpaceRobot()
