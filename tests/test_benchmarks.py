"""`make bench` runs: a smoke test of `python -m benchmarks.run --quick` from
the repository root (no timings are asserted; toppra is optional here, make
bench installs it)."""

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_quick_benchmark_writes_the_tables(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "benchmarks.run", "--quick", "--repeats", "1", "--out",
         str(tmp_path)],
        capture_output=True, text=True, cwd=ROOT,
    )
    assert out.returncode == 0, out.stderr
    table = (tmp_path / "results.md").read_text()
    for heading in ("## Targets", "## End to end", "## Path dynamics against N",
                    "## Planning against N", "## Drake's Toppra", "## Simulation",
                    "## Reaction control systems", "## Sizing", "## Accuracy",
                    "## Clearance", "## Path search", "## In flight",
                    "## Smooth plans"):
        assert heading in table
    data = json.loads((tmp_path / "results.json").read_text())
    assert data["machine"]["cpu"] and data["machine"]["versions"]["drake"]
    # The machine-speed probe before every section (and at the end), and its line.
    speed = data["machine_speed_s"]
    assert set(speed) == {"path_dynamics", "planning", "end_to_end", "drake_toppra",
                          "simulation", "thrusters", "sizing", "arms", "accuracy",
                          "clearance", "path_search", "in_flight", "smooth", "end"}
    assert all(0 < t < 10 for t in speed.values())
    assert "Machine speed before each section" in table
    assert {row["N"] for row in data["end_to_end"]} == {100, 1000}
    # The planners agree on one discrete model whatever the speed.
    for row in data["planning"]:
        assert abs(row["convex_vs_bdg"]) <= 1e-5
    layouts = {row["jets"]: row for row in data["thrusters"]}
    assert set(layouts) == {6, 16} and abs(layouts[16]["convex_vs_bdg"]) <= 2e-3
    # Sizing at N = 300: the smallest limits lie below the lightest design's
    # (the lightest pair trades one against the other).
    size = data["sizing"][0]
    assert 0 < size["min_jet_force_N"] <= size["lightest_jet_force_N"]
    assert 0 < size["min_motor_torque_Nm"] <= size["lightest_motor_torque_Nm"]
    # The reference task's default plan is its 1000-point plan (no refinement).
    reference = data["accuracy"][0]
    assert reference["grid_points"] == 1000
    assert reference["default_time_s"] == reference["fixed_time_s"]
    nominal = [r for r in data["simulation"] if r["variant"] == "nominal"]
    assert nominal and all(r["meets_bounds"] for r in nominal)
    if data["machine"]["versions"]["toppra"]:
        e2e = {row["N"]: row for row in data["end_to_end"]}
        assert abs(e2e[1000]["toppra_interpolation_vs_spacebot"]) <= 1e-3
