"""Real reaction control systems: one-way and redundant jets, the facet rows
of the base wrenches they can make, failed jets.

Independent derivations: the paper's inverse allocation (six jets), linear
programs over the jet forces (scipy's HiGHS) for "can the jets make this
wrench", and the paper's system written as twelve one-way jets.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.optimize import linprog

from spacebot.config.files import MODELS_DIR
from spacebot.core.errors import ConfigError
from spacebot.planning import LoadTask, PlanBdg, PlanConvex
from spacebot.system.jets import JetSet
from spacebot.system.model import MakeSpaceRobot

TWELVE = MODELS_DIR / "paper_system_12_one_way.yaml"
GRID = 200


@pytest.fixture(scope="module")
def paper_robot():
    return MakeSpaceRobot()


@pytest.fixture(scope="module")
def twelve_robot():
    return MakeSpaceRobot(TWELVE)


def _can_make(jets: JetSet, W: np.ndarray) -> bool:
    """An LP over the jet forces: some F within the limits gives A F = W."""
    res = linprog(np.zeros(jets.num_jets), A_eq=jets.allocation, b_eq=W,
                  bounds=list(zip(jets.lower, jets.upper)), method="highs")
    return res.status == 0


def RandomJetSet(rng, robot, n: int, one_way: bool = True) -> JetSet:
    """A seeded random layout of n jets on the paper's spacecraft that can
    hold the base (drawn again until it can)."""
    for _ in range(1000):
        p = rng.uniform(-1, 1, (n, 3)) * [1.25, 0.6, 0.6]
        u = rng.normal(size=(n, 3))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        A = np.vstack([np.cross(p - robot.p_BBcm_B, u).T, u.T])
        upper = rng.uniform(5.0, 15.0, n)
        lower = np.zeros(n) if one_way else -upper
        jets = JetSet(names=tuple(f"j{i}" for i in range(n)), allocation=A,
                      lower=lower, upper=upper, isp_s=np.full(n, 220.0),
                      min_on_time_s=np.zeros(n))
        try:
            jets.CheckHolds()
            return jets
        except ConfigError:
            continue
    raise AssertionError("no random layout holds the base")


def test_six_two_way_jets_facets_are_the_papers_rows(paper_robot):
    """For six two-way jets the facets are the rows of A^-1, each jet's
    limits on its own row."""
    facets = paper_robot.jets.Facets()
    np.testing.assert_allclose(facets.normals, np.linalg.inv(paper_robot.allocation),
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(facets.lower, paper_robot.jets.lower, rtol=1e-12)
    np.testing.assert_allclose(facets.upper, paper_robot.jets.upper, rtol=1e-12)
    assert facets.names == list(paper_robot.jets.names)


def test_twelve_one_way_jets_make_the_papers_wrench_set(paper_robot, twelve_robot):
    """Split into opposed one-way pairs, the jets give the same facet slabs."""
    ours = twelve_robot.jets.Facets()
    np.testing.assert_allclose(ours.normals, paper_robot.jets.Facets().normals,
                               atol=1e-12)
    np.testing.assert_allclose(ours.upper, 10.0, rtol=1e-12)
    np.testing.assert_allclose(ours.lower, -10.0, rtol=1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_facets_agree_with_a_linear_program(paper_robot, seed):
    """On random layouts (8-10 jets, one-way and two-way), a wrench satisfies
    every facet row exactly when an LP finds jet forces that make it: scaled
    random wrenches just inside and just outside the boundary."""
    rng = np.random.default_rng(seed)
    jets = RandomJetSet(rng, paper_robot, 8 + seed % 3, one_way=seed % 2 == 0)
    facets = jets.Facets()
    for _ in range(25):
        direction = rng.normal(size=6)
        # The largest multiple of the direction in the set, from the facets.
        value = facets.normals @ direction
        with np.errstate(divide="ignore"):
            limits = np.where(value > 0, facets.upper / value,
                              np.where(value < 0, facets.lower / value, np.inf))
        scale = float(limits.min())
        assert _can_make(jets, 0.999 * scale * direction)
        assert not _can_make(jets, 1.001 * scale * direction)


def test_one_way_six_jets_are_refused_naming_a_direction_they_cannot_make(paper_robot):
    """Six one-way jets cannot hold the base: the error names a wrench
    direction, and no jet forces make any positive multiple of it."""
    jets = dataclasses.replace(paper_robot.jets, lower=np.zeros(6))
    with pytest.raises(ConfigError, match="cannot hold the base") as error:
        jets.CheckHolds()
    assert "no wrench along" in str(error.value)
    facets = jets.Facets()
    bad = np.flatnonzero(facets.lower >= 0)[0]
    assert not _can_make(jets, -1e-3 * facets.normals[bad])


def test_a_failure_on_the_papers_six_jets_is_refused(paper_robot):
    with pytest.raises(ConfigError, match="jet3 failed.*no wrench along"):
        paper_robot.jets.WithFailed(["jet3"])
    with pytest.raises(ConfigError, match="no jet named 'jet9'"):
        paper_robot.jets.WithFailed(["jet9"])


def test_twelve_one_way_jets_plan_the_papers_time(twelve_robot):
    """The paper's system as twelve one-way jets gives its optimal time, with
    both planners, on the same grid (1e-6 relative)."""
    paper = LoadTask(MODELS_DIR / "tasks" / "reference.yaml", GRID)
    twelve = LoadTask(MODELS_DIR / "tasks" / "reference.yaml", GRID, robot=twelve_robot)
    assert twelve.dynamics.num_jet_rows == 6
    for planner in (PlanBdg, PlanConvex):
        ours, theirs = planner(twelve), planner(paper)
        assert ours.duration == pytest.approx(theirs.duration, rel=1e-6)


@pytest.mark.parametrize("seed", range(3))
def test_random_redundant_layouts_both_planners_agree(paper_robot, seed):
    """Seeded random one-way layouts of 8-12 jets (some with hundreds of facet
    rows, planned on the rows that bind): switching points and convex agree
    within 0.2 % (measured: < 2e-6)."""
    rng = np.random.default_rng(100 + seed)
    robot = MakeSpaceRobot()
    robot.jets = RandomJetSet(rng, robot, 8 + 2 * seed)
    problem = LoadTask(MODELS_DIR / "tasks" / "line.yaml", GRID, robot=robot)
    bdg, convex = PlanBdg(problem), PlanConvex(problem)
    assert convex.duration == pytest.approx(bdg.duration, rel=2e-3)
    # Every facet row holds at both ends of every interval.
    assert bdg.LimitUse().max() <= 1 + 1e-6


def test_a_wrench_within_the_planners_tolerance_outside_is_allocated(twelve_robot):
    """A plan keeps the facets to 1 + 1e-9: a wrench that far outside the set
    is allocated (drawn back onto it), one 1e-6 outside is refused."""
    from spacebot.core.errors import InfeasibleError

    jets = twelve_robot.jets
    facets = jets.Facets()
    W = 10.0 * np.linalg.inv(facets.normals)[:, 0]  # on facet 0's upper side
    F = jets.Allocate((1 + 5e-10) * W[None, :])
    np.testing.assert_allclose(jets.allocation @ F[0], W, rtol=1e-8, atol=1e-8)
    assert F.min() >= 0 and F.max() <= 10.0
    with pytest.raises(InfeasibleError):
        jets.Allocate((1 + 1e-6) * W[None, :])
