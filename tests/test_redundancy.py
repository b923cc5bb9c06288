"""spacebot.analysis.redundancy: the objectives compared on one pose task."""

import numpy as np
import pytest

from spacebot.analysis.redundancy import CompareRedundancy, PoseTrackingErrors
from spacebot.config.files import MODELS_DIR, REFERENCE_TASK_URL
from spacebot.config.task import load_task_config
from spacebot.core.errors import ConfigError
from spacebot.planning import LoadTask, PlanBdg

ARM7_TASK = MODELS_DIR / "tasks" / "arm7_pose.yaml"


def test_compare_redundancy_matches_separate_plans():
    """Each objective's time is the plan of the task file with that
    redundancy key, planned on its own; the saving is 1 - t_reaction /
    t_posture (> 0 on the shipped task)."""
    comparison = CompareRedundancy(ARM7_TASK, 300)
    config = load_task_config(ARM7_TASK)
    config.redundancy = "posture"
    posture = PlanBdg(LoadTask(config, 300))
    assert comparison.times_s["posture"] == pytest.approx(posture.duration, rel=1e-12)
    assert comparison.times_s["reaction"] == pytest.approx(
        PlanBdg(LoadTask(ARM7_TASK, 300)).duration, rel=1e-12)
    assert comparison.saving == pytest.approx(
        1 - comparison.times_s["reaction"] / comparison.times_s["posture"])
    assert comparison.saving > 0.3
    assert set(comparison.Summary()["binding"]) == {"posture", "reaction"}
    with pytest.raises(ConfigError, match="method"):
        CompareRedundancy(ARM7_TASK, 300, method="fast")


def test_pose_tracking_errors_need_a_pose_path():
    plan = PlanBdg(LoadTask(REFERENCE_TASK_URL, 100))
    with pytest.raises(ConfigError, match="pose path"):
        PoseTrackingErrors(plan, None)
    assert np.isfinite(plan.duration)
