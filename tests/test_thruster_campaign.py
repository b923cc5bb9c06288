"""A seeded campaign of random reaction control systems, planned, allocated
and simulated end to end.

Each seed draws a layout a user could write: 8 to 14 one-way jets (a third
of the seeds with some two-way ones) at random points of the paper's
spacecraft, in random directions, of 5 to 25 N with an Isp, drawn again until
it can hold the base; written as a system file beside the paper's robot; and
one of the shipped paths.  Each must plan with both optimal planners agreeing
within 0.2 %, keep every jet within its limits at both ends of every interval
in the minimum-propellant feedforward, and verify in a nominal simulation
(base <= 1e-5 m, no jet asked more than 1 + 1e-9 of its capability, the
simulated impulse equal to the plan's within 1e-4).

`make test` runs CI_SEEDS seeds; `make test-long` runs ``--campaign-tasks``
of them (the option of tests/test_campaign.py).
"""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from spacebot.config.files import MODELS_DIR
from spacebot.core.errors import ConfigError
from spacebot.planning import LoadTask, PlanBdg, PlanConvex
from spacebot.simulation.run import Simulate
from spacebot.system.model import MakeSpaceRobot

CI_SEEDS = 2
GRID = 600


def _seeds(config):
    count = config.getoption("campaign_tasks") or CI_SEEDS
    return list(range(count))


def pytest_generate_tests(metafunc):
    if "layout_seed" in metafunc.fixturenames:
        metafunc.parametrize("layout_seed", _seeds(metafunc.config))


def _random_system(rng, folder) -> str:
    """A system file of the paper's robot with a random layout that holds
    the base; its path."""
    paper = yaml.safe_load((MODELS_DIR / "paper_system.yaml").read_text())
    paper["model"] = str(MODELS_DIR / "space_manipulator.sdf")
    for _ in range(200):
        n = int(rng.integers(8, 15))
        two_way = rng.random(n) < (0.3 if rng.random() < 1 / 3 else 0.0)
        jets = []
        for j in range(n):
            p = rng.uniform(-1, 1, 3) * [1.4, 0.5, 0.5]
            u = rng.normal(size=3)
            force = float(rng.uniform(5.0, 25.0))
            jets.append({"name": f"j{j}", "p_BJ": p.round(4).tolist(),
                         "direction_B": (u / np.linalg.norm(u)).round(4).tolist(),
                         "min_force_N": -force if two_way[j] else 0.0,
                         "max_force_N": round(force, 3), "isp_s": 220.0})
        paper["jets"] = jets
        path = folder / "system.yaml"
        path.write_text(yaml.safe_dump(paper))
        try:
            MakeSpaceRobot(path)
            return path
        except ConfigError:
            continue
    raise AssertionError("no random layout holds the base")


def test_random_reaction_control_system(layout_seed, tmp_path):
    rng = np.random.default_rng(7000 + layout_seed)
    robot = MakeSpaceRobot(_random_system(rng, tmp_path))
    task = ("reference", "line")[layout_seed % 2]
    problem = LoadTask(MODELS_DIR / "tasks" / f"{task}.yaml", GRID, robot=robot)
    bdg, convex = PlanBdg(problem), PlanConvex(problem)
    assert convex.duration == pytest.approx(bdg.duration, rel=2e-3)
    jets = problem.dynamics.jets
    F = bdg.JetForcesAtIntervalEnds()
    assert np.all(F >= jets.lower - 1e-12) and np.all(F <= jets.upper + 1e-12)
    result = Simulate(bdg, "nominal")
    assert result.max_base_displacement_m <= 1e-5
    assert result.max_jet_demand_over_capability <= 1 + 1e-9
    assert result.total_impulse_Ns == pytest.approx(
        bdg.Propellant()["total_impulse_Ns"], rel=1e-4)
