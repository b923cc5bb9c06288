"""Minimum-propellant jet allocation (spacebot.system.allocation) and the redundant
one-way layout models/rcs16_one_way.yaml, against independent derivations:
the inverse of an invertible allocation, the split of two-way jets into
opposed one-way pairs, Drake's MathematicalProgram (Clp) sample by sample,
adaptive quadrature, and zonotope facets computed here from the columns of A.
"""

import itertools
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import yaml
from pydrake.solvers import ClpSolver, MathematicalProgram
from scipy import integrate
from scipy.optimize import linprog

import spacebot.system.allocation as allocation
from spacebot.core.errors import ConfigError, InfeasibleError
from spacebot.system.allocation import (
    G0,
    AbsCubicIntegrals,
    MinPropellantAllocation,
    Propellant,
    PropellantOfCubics,
    PropellantWeights,
)

MODELS = Path(__file__).resolve().parents[1] / "models"
RCS16 = MODELS / "rcs16_one_way.yaml"
PAPER = MODELS / "paper_system.yaml"
SDF = MODELS / "space_manipulator.sdf"


# ---------------------------------------------------------------- helpers


def BaseCentreOfMass(sdf: Path = SDF, link: str = "spacecraft") -> np.ndarray:
    """p_BBcm (3,) [m]: the base link's inertial pose in the SDFormat model
    (its link frame is B; the pose has no relative_to, so it is in B)."""
    root = ET.parse(sdf).getroot()
    for element in root.iter("link"):
        if element.get("name") == link:
            pose = element.find("inertial/pose")
            values = [float(v) for v in pose.text.split()] if pose is not None else [0] * 6
            return np.array(values[:3])
    raise AssertionError(f"no link {link!r} in {sdf}")


def Layout(system: Path):
    """(A (6, nj), lower (nj,), upper (nj,), isp_s list, jets list) of a system
    file, A built here from p_BJ relative to the base centre of mass."""
    jets = yaml.safe_load(system.read_text())["jets"]
    p = np.array([j["p_BJ"] for j in jets], dtype=float) - BaseCentreOfMass()
    u = np.array([j["direction_B"] for j in jets], dtype=float)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    A = np.vstack([np.cross(p, u).T, u.T])
    lower = np.array([j["min_force_N"] for j in jets], dtype=float)
    upper = np.array([j["max_force_N"] for j in jets], dtype=float)
    return A, lower, upper, [j.get("isp_s") for j in jets], jets


def FacetMargin(A, lower, upper) -> float:
    """The distance from the zero wrench to the nearest facet of the zonotope
    {A F : lower <= F <= upper} [in the mixed units of the wrench]; > 0 iff zero
    is strictly inside, <= 0 if it is outside or on the boundary.  Every facet
    is parallel to a hyperplane spanned by five independent columns of A: its
    unit normal n gives the bounds min, max of n.w over the zonotope, and the
    margin is min over facets of min(-min, max)."""
    nj = A.shape[1]
    combos = np.array(list(itertools.combinations(range(nj), 5)))
    blocks = A.T[combos].transpose(0, 2, 1)  # (K, 6, 5)
    U, s, _ = np.linalg.svd(blocks)
    independent = s[:, -1] > 1e-9 * s[:, 0]
    n = U[independent, :, 5]  # (K', 6) unit normals
    proj = n @ A  # (K', nj)
    high = np.maximum(proj * lower, proj * upper).sum(axis=1)
    low = np.minimum(proj * lower, proj * upper).sum(axis=1)
    return float(np.min(np.minimum(high, -low)))


def Capacity(A, lower, upper, direction) -> float:
    """The largest s with s d achievable (d = direction (6,)): an LP."""
    nj = A.shape[1]
    c = np.zeros(nj + 1)
    c[-1] = -1.0
    res = linprog(c, A_eq=np.hstack([A, -np.asarray(direction)[:, None]]),
                  b_eq=np.zeros(6), bounds=list(zip(lower, upper)) + [(0, None)],
                  method="highs")
    assert res.status == 0, res.message
    return float(res.x[-1])


def AxisCapacities(A, lower, upper) -> np.ndarray:
    """Capacity along +e_k and -e_k, k = 0..5 (M_x .. F_z): (12,)."""
    out = []
    for k in range(6):
        for sign in (1.0, -1.0):
            d = np.zeros(6)
            d[k] = sign
            out.append(Capacity(A, lower, upper, d))
    return np.array(out)


def RandomOneWayLayout(rng, nj):
    """A random one-way layout (positions in a 2 m cube, random directions)
    that can produce a wrench in every direction (facet margin > 0)."""
    while True:
        p = rng.uniform(-1.0, 1.0, (nj, 3))
        u = rng.normal(size=(nj, 3))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        A = np.vstack([np.cross(p, u).T, u.T])
        upper = rng.uniform(5.0, 25.0, nj)
        if FacetMargin(A, np.zeros(nj), upper) > 1e-3:
            return A, np.zeros(nj), upper


def Residual(A, F, W, lower, upper):
    """|A F - W| / (|W| + max force), per sample."""
    scale = np.linalg.norm(W, axis=1) + np.max(np.maximum(np.abs(lower), np.abs(upper)))
    return np.linalg.norm(F @ A.T - W, axis=1) / scale


def DrakeMinimum(A, lower, upper, w, W) -> np.ndarray:
    """min sum_j w_j |F_j| s.t. A F = W, bounds, per sample, by Drake's
    MathematicalProgram and Clp: |F_j| <= t_j through t_j >= +-F_j."""
    solver = ClpSolver()
    out = []
    for wrench in W:
        prog = MathematicalProgram()
        F = prog.NewContinuousVariables(A.shape[1], "F")
        t = prog.NewContinuousVariables(A.shape[1], "t")
        prog.AddLinearEqualityConstraint(A, wrench, F)
        prog.AddBoundingBoxConstraint(lower, upper, F)
        eye = np.eye(A.shape[1])
        prog.AddLinearConstraint(np.hstack([eye, -eye]), np.full(A.shape[1], -np.inf),
                                 np.zeros(A.shape[1]), np.concatenate([F, t]))
        prog.AddLinearConstraint(np.hstack([-eye, -eye]), np.full(A.shape[1], -np.inf),
                                 np.zeros(A.shape[1]), np.concatenate([F, t]))
        prog.AddLinearCost(w, 0.0, t)
        result = solver.Solve(prog)
        assert result.is_success()
        out.append(result.get_optimal_cost())
    return np.array(out)


def PaperA6():
    A, lower, upper, _, _ = Layout(PAPER)
    return A, lower, upper


def InsideWrenches(rng, A, lower, upper, M, fill=0.9):
    """M wrenches A F of random F in the box (some at its vertices)."""
    F = lower + (upper - lower) * rng.uniform(0, 1, (M, A.shape[1]))
    vertices = rng.uniform(0, 1, (M // 4, A.shape[1])) < 0.5
    F[: M // 4] = np.where(vertices, upper, lower)
    return fill * (F @ A.T)


# ------------------------------------------------------------- allocation


def test_propellant_weights():
    w = PropellantWeights([229.5, 220.0])
    np.testing.assert_allclose(w, [1 / (229.5 * G0), 1 / (220.0 * G0)], rtol=1e-15)
    np.testing.assert_array_equal(PropellantWeights([229.5, None, 220.0]), np.ones(3))
    with pytest.raises(ConfigError):
        PropellantWeights([229.5, -1.0])


def test_six_two_way_jets_invert_the_allocation():
    """Six two-way jets (A invertible): the only allocation is A^-1 W."""
    A, lower, upper = PaperA6()
    rng = np.random.default_rng(1)
    W = rng.uniform(-1, 1, (500, 6)) * 3.0
    G = np.linalg.solve(A, W.T).T
    assert np.all(np.abs(G) <= upper)
    F = MinPropellantAllocation(A, lower, upper, np.ones(6), W)
    np.testing.assert_allclose(F, G, rtol=0, atol=1e-12)
    # One wrench in, one allocation out.
    np.testing.assert_allclose(
        MinPropellantAllocation(A, lower, upper, np.ones(6), W[3]), G[3], atol=1e-12)


def test_split_two_way_jets_take_the_positive_and_negative_parts():
    """Each two-way jet of the paper split into two opposed one-way jets: the
    allocation is the positive and negative parts of A6^-1 W, with the same
    impulse as the two-way jets."""
    A6, lower6, upper6 = PaperA6()
    A12 = np.hstack([A6, -A6])
    lower12, upper12 = np.zeros(12), np.concatenate([upper6, -lower6])
    t = np.linspace(0.0, 8.0, 801)
    rng = np.random.default_rng(2)
    sign = np.array([1, -1, 1, 1, -1, -1])
    # Jet forces of constant sign along t, so that sampling them linearly gives
    # the same impulse for the two-way jet and its one-way pair.
    G = sign * (1.5 + np.sin(np.outer(t, rng.uniform(0.5, 2.0, 6)) + rng.uniform(0, 6, 6)))
    W = G @ A6.T
    F12 = MinPropellantAllocation(A12, lower12, upper12, np.ones(12), W)
    np.testing.assert_allclose(F12[:, :6], np.maximum(G, 0), atol=1e-12)
    np.testing.assert_allclose(F12[:, 6:], np.maximum(-G, 0), atol=1e-12)
    F6 = MinPropellantAllocation(A6, lower6, upper6, np.ones(6), W)
    two_way = Propellant(t, F6, [None] * 6)
    one_way = Propellant(t, F12, [None] * 12)
    assert one_way["total_impulse_Ns"] == pytest.approx(two_way["total_impulse_Ns"],
                                                       rel=1e-13)
    # Random wrenches (signs changing sample to sample): the same impulse rate.
    W = rng.uniform(-1, 1, (300, 6)) * 3.0
    G = np.linalg.solve(A6, W.T).T
    F12 = MinPropellantAllocation(A12, lower12, upper12, np.ones(12), W)
    np.testing.assert_allclose(F12[:, :6] - F12[:, 6:], G, atol=1e-12)
    np.testing.assert_allclose(F12.sum(axis=1), np.abs(G).sum(axis=1), rtol=1e-12)


@pytest.mark.parametrize("seed", range(8))
def test_random_redundant_layouts_match_drake(seed):
    """Random one-way layouts of 8 to 24 jets: the propellant equals an
    independent per-sample LP (Drake's MathematicalProgram, Clp) to 1e-7,
    bounds hold exactly, and the residual is <= 1e-10 relative."""
    rng = np.random.default_rng(100 + seed)
    nj = int(rng.integers(8, 25))
    A, lower, upper = RandomOneWayLayout(rng, nj)
    if seed % 2:
        isp = list(rng.uniform(200.0, 300.0, nj))
    else:
        isp = [None] * nj
    w = PropellantWeights(isp)
    W = InsideWrenches(rng, A, lower, upper, 40)
    F = MinPropellantAllocation(A, lower, upper, w, W)
    assert np.all(F >= lower) and np.all(F <= upper)
    assert Residual(A, F, W, lower, upper).max() <= 1e-10
    ours = F @ w
    drake = DrakeMinimum(A, lower, upper, w, W)
    np.testing.assert_allclose(ours, drake, rtol=1e-7, atol=1e-9 * upper.max() * w.max())
    # Without the tie-break: the same propellant (random layouts have no ties).
    F0 = MinPropellantAllocation(A, lower, upper, w, W, tie_break=False)
    np.testing.assert_allclose(F0 @ w, ours, rtol=1e-9)


def test_mixed_two_way_and_one_way_jets_match_drake():
    rng = np.random.default_rng(7)
    A, lower, upper = RandomOneWayLayout(rng, 10)
    lower = lower.copy()
    lower[:4] = -upper[:4] * rng.uniform(0.3, 1.0, 4)  # four two-way jets
    w = rng.uniform(0.5, 2.0, 10)
    W = InsideWrenches(rng, A, lower, upper, 40)
    F = MinPropellantAllocation(A, lower, upper, w, W)
    assert np.all(F >= lower) and np.all(F <= upper)
    assert Residual(A, F, W, lower, upper).max() <= 1e-10
    np.testing.assert_allclose(np.abs(F) @ w, DrakeMinimum(A, lower, upper, w, W),
                               rtol=1e-7, atol=1e-9)


def test_zero_wrench_fires_nothing_and_saturation_is_exact():
    A, lower, upper, isp, _ = Layout(RCS16)
    w = PropellantWeights(isp)
    F = MinPropellantAllocation(A, lower, upper, w, np.zeros((3, 6)))
    np.testing.assert_array_equal(F, 0.0)
    # Vertices of the zonotope (the extreme wrench along a random direction c:
    # the jets with c.a_j > 0 at full thrust, the others off) have one
    # allocation only, on the bounds; and single jets at full thrust.
    c = np.random.default_rng(10).normal(size=(20, 6))
    vertices = np.where(c @ A > 0, upper, lower)
    W = np.vstack([vertices @ A.T, (A * upper).T])
    F = MinPropellantAllocation(A, lower, upper, w, W)
    assert Residual(A, F, W, lower, upper).max() <= 1e-10
    np.testing.assert_array_equal(F[:20], vertices)


def test_pseudo_inverse_breaks_one_way_bounds():
    """pinv(A) W, the paper's allocation, asks one-way jets for negative force
    on the same wrenches that the minimum-propellant allocation produces."""
    A, lower, upper, isp, _ = Layout(RCS16)
    rng = np.random.default_rng(3)
    W = InsideWrenches(rng, A, lower, upper, 400, fill=0.3)
    F = MinPropellantAllocation(A, lower, upper, PropellantWeights(isp), W)
    assert F.min() >= 0.0
    P = W @ np.linalg.pinv(A).T
    negative = P.min(axis=1) < 0
    print(f"rcs16: pinv(A) W has a negative jet force at {negative.mean():.0%} of "
          f"{len(W)} samples, down to {P.min():.2f} N (bounds 0..{upper.max():.0f} N); "
          f"minimum-propellant forces >= {F.min():.1f} N")
    assert negative.mean() > 0.9
    assert P.min() < -0.2 * upper.max()
    # Also on the random layouts.
    A, lower, upper = RandomOneWayLayout(rng, 12)
    W = InsideWrenches(rng, A, lower, upper, 200, fill=0.3)
    P = W @ np.linalg.pinv(A).T
    assert P.min() < -0.1 * upper.max()


def SmoothWrench(M, duration=10.0):
    t = np.linspace(0.0, duration, M)
    W = np.column_stack([
        10 * np.sin(0.7 * t), 15 * np.cos(0.5 * t), 12 * np.sin(0.3 * t + 1),
        20 * np.sin(0.4 * t), 8 * np.cos(0.9 * t), 10 * np.sin(0.6 * t + 2)])
    return t, W


def test_tie_break_makes_the_allocation_continuous():
    """The symmetric rcs16 layout has tied minimum-propellant allocations.  With
    the tie-break the allocation of a smooth W(t) is continuous: its largest
    step between neighbouring samples halves when the sampling doubles.  The
    propellant differs from the untie-broken one by < 1e-9 relative."""
    A, lower, upper, isp, _ = Layout(RCS16)
    w = PropellantWeights(isp)
    jumps, jumps_untied = [], []
    for M in (1000, 2000):
        t, W = SmoothWrench(M)
        F = MinPropellantAllocation(A, lower, upper, w, W)
        F0 = MinPropellantAllocation(A, lower, upper, w, W, tie_break=False)
        jumps.append(np.abs(np.diff(F, axis=0)).max())
        jumps_untied.append(np.abs(np.diff(F0, axis=0)).max())
        np.testing.assert_allclose(F @ w, F0 @ w, rtol=1e-9)
        assert Residual(A, F, W, lower, upper).max() <= 1e-10
    dW = np.abs(np.diff(SmoothWrench(1000)[1], axis=0)).max()
    print(f"largest step of a jet force between samples, M = 1000, 2000: "
          f"tie-break {jumps[0]:.3g}, {jumps[1]:.3g} N; without {jumps_untied[0]:.3g}, "
          f"{jumps_untied[1]:.3g} N (largest wrench step {dW:.3g})")
    assert jumps[1] < 0.6 * jumps[0]
    assert jumps[0] < 50 * dW


def test_tie_break_does_not_depend_on_the_batch():
    """The tie-broken allocation of a sample is the same whatever the other
    samples and the chunking (the tie-break is a property of each sample)."""
    A, lower, upper, isp, _ = Layout(RCS16)
    w = PropellantWeights(isp)
    _, W = SmoothWrench(500)
    F = MinPropellantAllocation(A, lower, upper, w, W)
    order = np.random.default_rng(4).permutation(len(W))
    Fp = MinPropellantAllocation(A, lower, upper, w, W[order])
    np.testing.assert_allclose(Fp, F[order], atol=1e-9)


def test_infeasible_sample_is_named(monkeypatch):
    A, lower, upper, isp, _ = Layout(RCS16)
    w = PropellantWeights(isp)
    _, W = SmoothWrench(600)
    W = W * 0.5
    W[450] = [0, 0, 0, 200.0, 0, 0]  # F_x beyond all +X jets together
    W[520] = [0, 0, 0, 200.0, 0, 0]
    with pytest.raises(InfeasibleError, match=r"sample 450: .*200"):
        MinPropellantAllocation(A, lower, upper, w, W)
    # Also when the first infeasible sample is the first of its chunk, or the last.
    monkeypatch.setattr(allocation, "CHUNK_SAMPLES", 50)
    for bad in (400, 449):
        W2 = W.copy()
        W2[bad] = [0, 0, 0, 0, 0, -100.0]
        with pytest.raises(InfeasibleError, match=f"sample {bad}:"):
            MinPropellantAllocation(A, lower, upper, w, W2)


def test_bad_arguments():
    A, lower, upper, isp, _ = Layout(RCS16)
    w = PropellantWeights(isp)
    with pytest.raises(ConfigError):
        MinPropellantAllocation(A[:5], lower, upper, w, np.zeros((1, 6)))
    with pytest.raises(ConfigError):
        MinPropellantAllocation(A, upper, lower, w, np.zeros((1, 6)))
    with pytest.raises(ConfigError):
        MinPropellantAllocation(A, lower, upper, -w, np.zeros((1, 6)))
    with pytest.raises(ConfigError, match="sample 1"):
        MinPropellantAllocation(A, lower, upper, w, [[0] * 6, [np.nan] * 6])


# ------------------------------------------------------------- propellant

_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(4)


def DenseAbsIntegral(c, panels=100_000) -> float:
    """int_0^1 |sum_p c_p r^p| dr by composite 4-point Gauss-Legendre on
    equal panels (knowing nothing of the roots; h = 1e-5, so a kink costs
    O(h^2 |p'|) ~ 1e-10 at most).  Adaptive QUADPACK (scipy.integrate.quad)
    is not used: it misses the lobe between two close roots by ~1e-9."""
    h = 1.0 / panels
    r = (np.arange(panels)[:, None] + (_GAUSS_X + 1) / 2) * h
    return float((np.abs(np.polynomial.polynomial.polyval(r, c)) @ _GAUSS_W).sum() * h / 2)


def test_abs_cubic_integral_matches_quadrature():
    rng = np.random.default_rng(5)
    cubics = []
    for _ in range(200):
        roots = rng.uniform(-0.3, 1.3, 3)
        cubics.append(np.polynomial.polynomial.polyfromroots(roots) * rng.uniform(-30, 30))
    cubics += [rng.normal(size=4) * 10 for _ in range(100)]
    cubics += [
        [0.25, -1.0, 1.0, 0.0],  # (r - 1/2)^2: double root
        [0.0, 0.0, 0.0, 0.0],
        [3.0, 0.0, 0.0, 0.0],
        [-2.0, 4.0, 0.0, 0.0],  # linear, crosses at 1/2
        [0.0, 1.0, -3.0, 2.0],  # r (r - 1/2)(2r - 2): roots 0, 1/2, 1
        [-0.1, 1.0, 0.0, 1e-14],  # tiny cubic term
        [0.1, -1.0, 1e-9, 1e-12],
        np.polynomial.polynomial.polyfromroots([0.3, 0.3 + 1e-9, 0.8]),
    ]
    cubics = np.array(cubics, dtype=float)
    exact = AbsCubicIntegrals(cubics)
    for c, value in zip(cubics, exact):
        ref = DenseAbsIntegral(c)
        assert value == pytest.approx(ref, rel=1e-9, abs=1e-11 * (1 + np.abs(c).max())), c
    # The pair of close roots that adaptive quadrature gets wrong.
    c = np.polynomial.polynomial.polyfromroots([0.97980724, 0.51130902, 0.510216]) * -15.83
    assert AbsCubicIntegrals(c) == pytest.approx(DenseAbsIntegral(c), rel=1e-11)
    assert abs(integrate.quad(lambda r: abs(np.polynomial.polynomial.polyval(r, c)),
                              0, 1, limit=500)[0] / AbsCubicIntegrals(c) - 1) > 1e-9


def test_propellant_of_cubics():
    rng = np.random.default_rng(6)
    n, nj = 30, 3
    coeffs = rng.normal(size=(n, 4, nj)) * 5
    dt = rng.uniform(0.05, 0.2, n)
    isp = [229.5, 220.0, 200.0]
    out = PropellantOfCubics(coeffs, dt, isp)
    # Dense reference: every interval and jet by quadrature.
    ref = np.zeros(nj)
    for k in range(n):
        for j in range(nj):
            ref[j] += dt[k] * DenseAbsIntegral(coeffs[k, :, j], panels=20_000)
    np.testing.assert_allclose(out["impulse_per_jet_Ns"], ref, rtol=1e-9)
    assert out["total_impulse_Ns"] == pytest.approx(ref.sum(), rel=1e-9)
    kg = ref / (np.array(isp) * G0)
    np.testing.assert_allclose(out["propellant_per_jet_kg"], kg, rtol=1e-9)
    assert out["propellant_kg"] == pytest.approx(kg.sum(), rel=1e-9)
    # The trapezoid of |F| at the interval ends is not this integral.
    ends = np.abs(coeffs[:, 0, :]) + np.abs(coeffs.sum(axis=1))
    trapezoid = (0.5 * ends * dt[:, None]).sum(axis=0)
    assert np.max(np.abs(trapezoid - ref) / ref) > 1e-2
    # Without every Isp: impulse only.
    out = PropellantOfCubics(coeffs, dt, [229.5, None, 200.0])
    assert out["propellant_kg"] is None
    assert out["propellant_per_jet_kg"] is None


def test_propellant_of_samples_is_exact_for_linear_forces():
    """Propellant integrates |F| of the linear interpolant exactly, including
    intervals where a two-way jet's force changes sign."""
    rng = np.random.default_rng(8)
    t = np.cumsum(rng.uniform(0.01, 0.1, 50))
    F = rng.normal(size=(50, 4)) * 10
    out = Propellant(t, F, [None] * 4)
    coeffs = np.zeros((49, 4, 4))
    coeffs[:, 0] = F[:-1]
    coeffs[:, 1] = F[1:] - F[:-1]
    ref = PropellantOfCubics(coeffs, np.diff(t), [None] * 4)
    np.testing.assert_allclose(out["impulse_per_jet_Ns"], ref["impulse_per_jet_Ns"],
                               rtol=1e-13)
    assert out["propellant_kg"] is None
    # One-way forces: the trapezoid rule.
    Fp = np.abs(F)
    out = Propellant(t, Fp, [229.5] * 4)
    np.testing.assert_allclose(out["impulse_per_jet_Ns"], np.trapezoid(Fp, t, axis=0),
                               rtol=1e-13)
    assert out["propellant_kg"] == pytest.approx(
        np.trapezoid(Fp, t, axis=0).sum() / (229.5 * G0), rel=1e-13)


# ---------------------------------------------------------- rcs16 layout


def test_rcs16_layout_keeps_the_paper_system_and_the_jet_contract():
    rcs = yaml.safe_load(RCS16.read_text())
    paper = yaml.safe_load(PAPER.read_text())
    assert set(rcs) == set(paper)
    for key in paper:
        if key != "jets":
            assert rcs[key] == paper[key], key
    jets = rcs["jets"]
    assert len(jets) >= 16
    assert len({j["name"] for j in jets}) == len(jets)
    keys = {"name", "p_BJ", "direction_B", "min_force_N", "max_force_N", "isp_s",
            "min_on_time_s"}
    for jet in jets:
        assert set(jet) == keys, jet["name"]
        assert jet["min_force_N"] == 0.0
        assert jet["max_force_N"] == pytest.approx(22.0)
        assert 220.0 <= jet["isp_s"] <= 235.0
        assert 0.0 < jet["min_on_time_s"] <= 0.05
        assert np.linalg.norm(jet["direction_B"]) == pytest.approx(1.0, abs=1e-8)
        # On (or just off) the 3 m x 1 m cylinder's hull, near its ends.
        x, y, z = jet["p_BJ"]
        assert abs(x) <= 1.5 and 0.45 <= np.hypot(y, z) <= 0.6, jet["name"]
    # The base centre of mass read from the SDFormat model.
    np.testing.assert_array_equal(BaseCentreOfMass(), [0.0, 0.0, 0.0])


def test_rcs16_produces_every_wrench_even_after_any_single_failure():
    A, lower, upper, _, jets = Layout(RCS16)
    assert np.linalg.matrix_rank(A) == 6
    margin = FacetMargin(A, lower, upper)
    assert margin > 1.0  # [N, N m]: a ball of this radius about zero is inside
    failed = []
    for j in range(A.shape[1]):
        keep = np.arange(A.shape[1]) != j
        failed.append(FacetMargin(A[:, keep], lower[keep], upper[keep]))
    assert min(failed) > 0.5, dict(zip([j["name"] for j in jets], failed))
    # The same by LP: positive capacity along the 12 axes and random directions.
    rng = np.random.default_rng(9)
    directions = rng.normal(size=(100, 6))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    axes = AxisCapacities(A, lower, upper)
    assert np.all(axes > 20.0)
    assert all(Capacity(A, lower, upper, d) >= margin - 1e-9 for d in directions)
    worst = np.full(12, np.inf)
    for j in range(A.shape[1]):
        keep = np.arange(A.shape[1]) != j
        worst = np.minimum(worst, AxisCapacities(A[:, keep], lower[keep], upper[keep]))
        assert all(Capacity(A[:, keep], lower[keep], upper[keep], d) > 0
                   for d in directions[:20])
    # The capacities stated in the YAML's comments [N m, N].
    np.testing.assert_allclose(axes, np.repeat([43.3, 53.6, 53.6, 86.7, 36.7, 36.7], 2),
                               atol=0.05)
    np.testing.assert_allclose(worst, np.repeat([23.7, 27.4, 27.4, 63.6, 20.7, 20.7], 2),
                               atol=0.05)
    print(f"rcs16: facet margin {margin:.2f}, worst after one failure {min(failed):.2f}; "
          f"axis capacities {np.round(axes, 1)}, after the worst failure "
          f"{np.round(worst, 1)}")


def test_rcs16_minimum_propellant_of_a_smooth_wrench():
    A, lower, upper, isp, _ = Layout(RCS16)
    t, W = SmoothWrench(400)
    F = MinPropellantAllocation(A, lower, upper, PropellantWeights(isp), W)
    out = Propellant(t, F, isp)
    assert out["propellant_kg"] == pytest.approx(
        out["total_impulse_Ns"] / (229.5 * G0), rel=1e-12)
    assert np.all(F >= 0) and Residual(A, F, W, lower, upper).max() <= 1e-10
    print(f"rcs16, smooth wrench over {t[-1]:.0f} s: {out['total_impulse_Ns']:.1f} N s, "
          f"{out['propellant_kg'] * 1e3:.1f} g of hydrazine")


# ------------------------------------------------ fast path (basis walk)


def HighsPerPoint(A, lower, upper, w, W, tie_break=False):
    """The plain per-point linear program, by HiGHS (scipy's linprog), in a
    formulation of its own: variables F and t with -t <= F <= t, minimise
    w . t subject to A F = W_i and the bounds (forces scaled by the largest
    bound, weights by the largest weight).  With tie_break, second program:
    minimise (phi w) . t with w . t at most its minimum (1 + 1e-11).
    Returns F (M, nj) [N] and the minimum propellant w . |F| (M,)."""
    nj = A.shape[1]
    f = float(np.max(np.maximum(np.abs(lower), np.abs(upper))))
    ws = w / w.max()
    eye = np.eye(nj)
    A_ub = np.block([[eye, -eye], [-eye, -eye]])
    A_eq = np.hstack([A, np.zeros((6, nj))])
    bounds = [(lo / f, hi / f) for lo, hi in zip(lower, upper)] + [(0, None)] * nj
    c1 = np.r_[np.zeros(nj), ws]
    c2 = np.r_[np.zeros(nj), ws * allocation.TieBreakFactors(nj)]
    options = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}
    F, cost = [], []
    for wrench in W:
        res = linprog(c1, A_ub=A_ub, b_ub=np.zeros(2 * nj), A_eq=A_eq, b_eq=wrench / f,
                      bounds=bounds, method="highs", options=options)
        assert res.status == 0, res.message
        cost.append(res.fun * w.max() * f)
        if tie_break:
            res2 = linprog(c2, A_ub=np.vstack([A_ub, c1]),
                           b_ub=np.r_[np.zeros(2 * nj), res.fun * (1 + 1e-11) + 1e-13],
                           A_eq=A_eq, b_eq=wrench / f, bounds=bounds, method="highs",
                           options=options)
            assert res2.status == 0, res2.message
            res = res2
        F.append(res.x[:nj] * f)
    return np.array(F), np.array(cost)


def FreeJets(F, lower, upper, tol=1e-9):
    """(M, nj) True where a jet is strictly between its bounds (and, two-way,
    not at zero): the part of the optimal basis a sample shows."""
    two_way = (lower < 0) & (upper > 0)
    return ((F > lower + tol) & (F < upper - tol) & ~(two_way & (np.abs(F) <= tol)))


def CountingLinprog(monkeypatch):
    """Counts the module's linear programs (the fast path solves none)."""
    calls = []
    real = allocation._Linprog

    def Counted(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(allocation, "_Linprog", Counted)
    return calls


def FastPathWrenches(rng, A, lower, upper, w):
    """Wrenches that exercise the fast path: random ones inside (some the
    images of the box's vertices), a path across many bases, the points on
    it where the optimal basis changes (found by bisection: primal
    degenerate), the zonotope's vertices (one allocation, on the bounds), a
    few just inside its boundary and zero.  Returns (W (M, 6), the number of
    distinct optimal active sets on the path, the vertices' allocations)."""
    inside = InsideWrenches(rng, A, lower, upper, 30)
    # Straight lines between wrenches near four of the zonotope's vertices.
    corners = 0.9 * np.where(rng.normal(size=(4, 6)) @ A > 0, upper, lower) @ A.T
    s = np.linspace(0.0, 3.0, 61)
    k = np.minimum(s.astype(int), 2)
    path = corners[k] + (s - k)[:, None] * (corners[k + 1] - corners[k])
    free = FreeJets(MinPropellantAllocation(A, lower, upper, w, path), lower, upper)
    patterns = len({row.tobytes() for row in free})
    switches = []
    for i in np.flatnonzero(np.any(free[1:] != free[:-1], axis=1))[:10]:
        a, b = 0.0, 1.0  # the basis changes between path[i] + a d and + b d
        d = path[i + 1] - path[i]
        start = free[i]
        for _ in range(45):
            mid = 0.5 * (a + b)
            F = MinPropellantAllocation(A, lower, upper, w, path[i] + mid * d)
            if np.array_equal(FreeJets(F[None], lower, upper)[0], start):
                a = mid
            else:
                b = mid
        switches.append(path[i] + b * d)
    directions = rng.normal(size=(4, 6))
    vertices = np.where(directions @ A > 0, upper, lower)
    near = np.array([(1 - 1e-7) * Capacity(A, lower, upper, d) * d
                     for d in directions[:3]])
    W = np.vstack([inside, path, np.array(switches).reshape(-1, 6), vertices @ A.T, near,
                   np.zeros((1, 6))])
    return W, patterns, vertices


@pytest.mark.parametrize("seed", range(6))
def test_fast_path_matches_per_point_highs_on_random_layouts(seed, monkeypatch):
    """The fast path (`allocation._BasisWalk`) on random one-way, two-way and
    mixed layouts (each with a failed jet too) against the per-point linear
    program by HiGHS (`HighsPerPoint`, its own formulation) and against the
    module's own block-diagonal HiGHS programs (the allocation before the
    fast path): the same propellant to 1e-9, the same forces (generic
    layouts: one minimum), bounds exact, residual <= 1e-10, on random
    wrenches, a path across many bases and the points where the basis
    changes, the zonotope's vertices, points just inside its boundary and
    zero; no linear program solved."""
    rng = np.random.default_rng(300 + seed)
    nj = int(rng.integers(7, 19))
    A, lower, upper = RandomOneWayLayout(rng, nj)
    lower = lower.copy()
    kind = ("one-way", "two-way", "mixed")[seed % 3]
    two_way = {"one-way": np.zeros(nj, bool), "two-way": np.ones(nj, bool),
               "mixed": rng.uniform(size=nj) < 0.5}[kind]
    lower[two_way] = -upper[two_way] * rng.uniform(0.3, 1.0, two_way.sum())
    # And a failed jet (bounds 0, 0: a fixed variable).
    A = np.hstack([A, RandomOneWayLayout(rng, 7)[0][:, :1]])
    lower, upper = np.r_[lower, 0.0], np.r_[upper, 0.0]
    nj += 1
    w = rng.uniform(0.5, 2.0, nj) if seed % 2 else np.ones(nj)
    W, patterns, vertices = FastPathWrenches(rng, A, lower, upper, w)
    assert patterns >= 3, f"the path met only {patterns} bases"

    calls = CountingLinprog(monkeypatch)
    F = MinPropellantAllocation(A, lower, upper, w, W)
    assert not calls, f"{len(calls)} linear programs ({kind}, {nj} jets)"
    assert np.all(F >= lower) and np.all(F <= upper)
    assert Residual(A, F, W, lower, upper).max() <= 1e-10
    np.testing.assert_array_equal(F[-8:-4], vertices)
    np.testing.assert_array_equal(F[-1], 0.0)

    F_ref, cost_ref = HighsPerPoint(A, lower, upper, w, W)
    scale = upper.max() * w.max()
    np.testing.assert_allclose(np.abs(F) @ w, cost_ref, rtol=1e-9, atol=1e-11 * scale)
    np.testing.assert_allclose(F, F_ref, rtol=0, atol=1e-6 * upper.max())

    # The module's HiGHS programs, the fast path turned off.
    monkeypatch.setattr(allocation, "_WalkOf", lambda *args: None)
    F_lp = MinPropellantAllocation(A, lower, upper, w, W)
    assert calls
    np.testing.assert_allclose(F, F_lp, rtol=0, atol=1e-7 * upper.max())
    print(f"{kind}, {nj} jets: {len(W)} wrenches, {patterns} bases on the path, "
          f"|F - HiGHS per point| <= {np.abs(F - F_ref).max():.1e} N, "
          f"|F - block programs| <= {np.abs(F - F_lp).max():.1e} N")


@pytest.mark.parametrize("two_way", [False, True])
def test_fast_path_breaks_exact_ties_as_the_lexicographic_programs(two_way, monkeypatch):
    """Dual degenerate programs: a random layout with four of its jets
    duplicated (same column, bounds and weight: exact ties).  The fast path
    gives the lexicographic minimum (least propellant, then least
    sum phi_j w_j |F_j|) of the per-point HiGHS programs, which puts a
    duplicate's force on the jet listed first until it saturates; on the
    symmetric rcs16 layout too."""
    rng = np.random.default_rng(41 + two_way)
    A8, lower8, upper8 = RandomOneWayLayout(rng, 8)
    lower8 = lower8.copy()
    if two_way:
        lower8[:3] = -upper8[:3]
    A = np.hstack([A8, A8[:, :4]])
    lower, upper = np.r_[lower8, lower8[:4]], np.r_[upper8, upper8[:4]]
    w8 = rng.uniform(0.5, 2.0, 8)
    w = np.r_[w8, w8[:4]]
    s = np.linspace(0.0, 1.0, 40)[:, None]
    W = np.vstack([InsideWrenches(rng, A, lower, upper, 40, fill=0.7),
                   (0.8 * (lower + (upper - lower) * (0.2 + 0.6 * s))) @ A.T])
    calls = CountingLinprog(monkeypatch)
    F = MinPropellantAllocation(A, lower, upper, w, W)
    assert not calls
    F_ref, cost_ref = HighsPerPoint(A, lower, upper, w, W, tie_break=True)
    np.testing.assert_allclose(np.abs(F) @ w, cost_ref, rtol=1e-9)
    np.testing.assert_allclose(F, F_ref, rtol=0, atol=1e-6 * upper.max())
    # A duplicate fires only with its original at the bound in its direction.
    tol = 1e-9 * upper.max()
    for j in range(4):
        copy = F[:, 8 + j]
        assert np.all((copy <= tol) | (F[:, j] >= upper[j] - tol))
        assert np.all((copy >= -tol) | (F[:, j] <= lower[j] + tol))
    assert np.any(np.abs(F[:, 8:]) > tol)  # the duplicates are used somewhere

    A, lower, upper, isp, _ = Layout(RCS16)
    w = PropellantWeights(isp)
    W = SmoothWrench(60)[1]
    F = MinPropellantAllocation(A, lower, upper, w, W)
    assert not calls
    F_ref, cost_ref = HighsPerPoint(A, lower, upper, w, W, tie_break=True)
    np.testing.assert_allclose(F @ w, cost_ref, rtol=1e-9)
    np.testing.assert_allclose(F, F_ref, rtol=0, atol=1e-6 * upper.max())


def test_fast_path_does_not_depend_on_where_the_walk_starts(monkeypatch):
    """Every sample's answer is its own unique (tie-broken) minimum: the same
    whatever the seeds (every sample one, or one for all), the order of the
    samples and the table of bases left by earlier calls; and the same (to
    HiGHS's precision) when the walk gives up on most samples after two
    pivots and leaves them to the linear programs."""
    A, lower, upper, isp, _ = Layout(RCS16)
    w = PropellantWeights(isp)
    _, W = SmoothWrench(300)
    W = np.vstack([W, InsideWrenches(np.random.default_rng(12), A, lower, upper, 100)])
    allocation._WALKS.clear()
    F = MinPropellantAllocation(A, lower, upper, w, W)
    for stride in (1, 7, 10_000):
        monkeypatch.setattr(allocation, "SEED_STRIDE", stride)
        allocation._WALKS.clear()
        np.testing.assert_allclose(
            MinPropellantAllocation(A, lower, upper, w, W), F, rtol=0, atol=1e-11)
    order = np.random.default_rng(13).permutation(len(W))
    np.testing.assert_allclose(
        MinPropellantAllocation(A, lower, upper, w, W[order]), F[order], rtol=0, atol=1e-11)
    monkeypatch.setattr(allocation, "_MAX_PIVOTS", 2)
    allocation._WALKS.clear()
    calls = CountingLinprog(monkeypatch)
    np.testing.assert_allclose(
        MinPropellantAllocation(A, lower, upper, w, W), F, rtol=0, atol=1e-7 * upper.max())
    assert calls
    allocation._WALKS.clear()
