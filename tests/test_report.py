"""`make reproduce` end to end (spacebot.cli.reproduce), on a coarser grid.

The summary's numbers are checked against their own definitions: the optimal
plans agree, the conventional plan is slower, and the paper's sizing remark
holds (motors of the optimal plan's peak torque keep the optimal time).
"""

import json

import pytest

from spacebot.cli.reproduce import Reproduce

FIGURES = ["fig3_path_3d", "fig4_phase_plane", "fig5_joint_torques", "fig6_jet_forces",
           "limit_use", "fig7_jets_model_error", "fig8a_displacement", "fig8b_rotation",
           "fig9_jet_saturation", "model_error_pd"]


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    out = tmp_path_factory.mktemp("results")
    return out, Reproduce(out, grid_points=300)


def test_every_figure_and_the_summary_are_written(reproduced):
    out, summary = reproduced
    for name in FIGURES:
        assert (out / f"{name}.png").stat().st_size > 0
        assert (out / f"{name}.svg").stat().st_size > 0
    assert json.loads((out / "summary.json").read_text()) == summary
    assert "the paper's example, reproduced" in (out / "summary.md").read_text()
    assert not list(out.glob(".*.tmp"))  # atomic writes leave no temporary file


def test_summary_numbers(reproduced):
    _, s = reproduced
    plans = s["plans"]
    assert plans["bdg"]["time_s"] == pytest.approx(plans["convex"]["time_s"], rel=1e-5)
    assert s["conventional_over_optimal"] > 1.2
    assert s["simulations"]["nominal"]["max_base_displacement_m"] < 1e-5
    assert s["simulations"]["jets-off"]["max_base_displacement_m"] > 1e-2


def test_the_papers_sizing_remark(reproduced, robot):
    sizing = reproduced[1]["sizing"]
    assert sizing["time_with_motors_at_peak_s"] == pytest.approx(
        sizing["optimal_time_s"], rel=1e-9)
    assert sizing["min_motor_torque_Nm"] <= sizing["peak_motor_torque_Nm"] * (1 + 1e-5)
    assert sizing["peak_motor_torque_Nm"] < 0.5 * robot.motor_max_Nm.min()
