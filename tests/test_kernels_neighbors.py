"""The 2D SPH kernels and the neighbour search, against analytic integrals and brute force."""

import math

import numpy as np
import pytest

from liquidplay.fluid import kernels
from liquidplay.fluid.neighbors import candidate_ranges, cell_order, find_pairs, pairs_sorted
from liquidplay.fluid.scratch import Scratch
from tests.conftest import BACKENDS, needs_numba


def _disc_integral(values_of_r, h, n=4000):
    # ∫_disc f(r) dA = ∫_0^h f(r) 2π r dr, midpoint rule.
    r = (np.arange(n) + 0.5) * (h / n)
    return float(np.sum(values_of_r(r) * 2 * math.pi * r) * (h / n))


@pytest.mark.parametrize("h", [0.5, 1.0, 12.0])
def test_poly6_integrates_to_one_over_its_disc(h):
    assert _disc_integral(lambda r: kernels.poly6(r, h), h) == pytest.approx(1.0, rel=1e-5)


@pytest.mark.parametrize("h", [0.5, 1.0, 12.0])
def test_spiky_integrates_to_one_over_its_disc(h):
    assert _disc_integral(lambda r: kernels.spiky(r, h), h) == pytest.approx(1.0, rel=1e-5)


@pytest.mark.parametrize("h", [0.5, 1.0, 12.0])
def test_kernel_peaks_are_the_2d_normalisations(h):
    # Analytic 2D values at r = 0 (Müller 2003's kernels normalised over a disc, not a ball):
    # poly6 4/(πh²), spiky 10/(πh²). The 3D constants would give 315/(64πh³) and 15/(πh³).
    zero = np.zeros(1)
    assert kernels.poly6(zero, h)[0] == pytest.approx(4.0 / (math.pi * h**2), rel=1e-12)
    assert kernels.spiky(zero, h)[0] == pytest.approx(10.0 / (math.pi * h**2), rel=1e-12)
    assert abs(kernels.poly6(zero, h)[0] - 315.0 / (64.0 * math.pi * h**3)) > 0.1 * kernels.poly6(zero, h)[0]


def test_kernels_vanish_outside_support():
    h = 2.0
    r = np.array([2.0, 2.5, 10.0])
    for f in (kernels.poly6, kernels.spiky, kernels.viscosity_laplacian, kernels.spiky_gradient_factor):
        assert np.all(f(r, h) == 0)


@pytest.mark.parametrize("r", [0.1, 0.37, 0.8, 0.99])
def test_spiky_gradient_matches_finite_difference(r):
    h, eps = 1.0, 1e-6
    fd = (kernels.spiky(r + eps, h) - kernels.spiky(r - eps, h)) / (2 * eps)
    assert kernels.spiky_gradient_factor(r, h) == pytest.approx(fd, rel=1e-5)


@pytest.mark.parametrize("r", [0.1, 0.37, 0.8, 0.99])
def test_poly6_gradient_matches_finite_difference(r):
    h, eps = 1.0, 1e-6
    fd = (kernels.poly6(r + eps, h) - kernels.poly6(r - eps, h)) / (2 * eps)
    # ∇W = g · r⃗, so dW/dr = g · r.
    assert kernels.poly6_gradient_factor(r, h) * r == pytest.approx(fd, rel=1e-5)


@pytest.mark.parametrize("r", [0.2, 0.5, 0.9])
def test_viscosity_laplacian_is_the_laplacian_of_its_log_kernel(r):
    # 40/(π h⁵)(h − r) is the 2D Laplacian W'' + W'/r of the Müller viscosity kernel family; check
    # it numerically against the radial Laplacian of its potential W(r) = ∫∫ (closed form below).
    h, eps = 1.0, 1e-4
    c = 40 / (math.pi * h**5)

    def w(s):  # a radial function whose 2D Laplacian is c (h − s): W = c (h s²/4 − s³/9)
        return c * (h * s * s / 4 - s**3 / 9)

    lap = (w(r + eps) - 2 * w(r) + w(r - eps)) / eps**2 + (w(r + eps) - w(r - eps)) / (2 * eps) / r
    assert kernels.viscosity_laplacian(r, h) == pytest.approx(lap, rel=1e-4)


def _brute(points, radius):
    d = np.linalg.norm(points[:, None, :] - points[None, :, :], axis=2)
    a, b = np.nonzero(np.triu(d < radius, k=1))
    return set(zip(a.tolist(), b.tolist()))


def test_the_cubic_spline_reads_a_gradient_at_its_size_on_the_rest_lattice():
    """SPH's kernel (``sph``): on the square lattice at h = 2 spacings the cubic spline's rest
    lattice sum is the continuum's 1/spacing² within 0.2 %, and its gradient moment
    −Σ_j V x_j ∂W/∂x_j (V = 1/Σ W, 1 for a linear field read exactly) is 1.012; poly6's density
    with the spiky gradient, SPH's pair before, reads 0.874 of a gradient."""
    s, h = 6.0, 12.0
    g = np.arange(-3, 4) * s
    x, y = np.meshgrid(g, g)
    x, r = x.ravel(), np.hypot(x, y).ravel()
    near = r < h
    others = near & (r > 0)

    def moment(weights, slope):
        volume = 1.0 / weights(r[near]).sum()
        return float(-(volume * x[others] ** 2 / r[others] * slope(r[others])).sum())

    cubic = (lambda d: kernels.cubic_spline(d / h, h), lambda d: kernels.cubic_slope(d / h, h))
    assert kernels.cubic_spline(r[near] / h, h).sum() * s * s == pytest.approx(1.0, abs=0.002)
    assert moment(*cubic) == pytest.approx(1.012, abs=0.001)
    mixed = (lambda d: kernels.poly6(d, h), lambda d: kernels.spiky_gradient_factor(d, h))
    assert moment(*mixed) == pytest.approx(0.874, abs=0.001)


def test_sph_evaluates_the_cubic_spline_and_its_held_slope_exactly():
    """``sph._cubic_pairs`` (truncated powers, no branch) equals ``kernels.cubic_spline`` and
    ``kernels.cubic_slope`` (the spline's pieces, the slope held for q < 1/3) to rounding."""
    from liquidplay.fluid import sph
    from liquidplay.fluid.scratch import FRESH

    h = 12.0
    r = np.linspace(0.0, h, 2001)
    half, slope = sph._cubic_pairs(r, h, np.empty_like(r), np.empty_like(r), FRESH)
    sigma = 40.0 / (7.0 * math.pi * h * h)
    np.testing.assert_allclose(2.0 * sigma * half, kernels.cubic_spline(r / h, h), rtol=0, atol=1e-15 * sigma)
    np.testing.assert_allclose(slope, kernels.cubic_slope(r / h, h), rtol=0, atol=1e-14 * sigma / h)


@pytest.mark.parametrize("seed", range(5))
def test_pairs_match_brute_force_on_random_points(seed):
    rng = np.random.default_rng(seed)
    pts = rng.random((400, 2)) * 20 - 5
    i, j = find_pairs(pts, 1.3)
    assert set(zip(i.tolist(), j.tolist())) == _brute(pts, 1.3)
    assert np.all(i < j)


def test_pairs_include_coincident_points_and_points_on_cell_borders():
    radius = 1.0
    # A lattice exactly on cell borders (multiples of radius/2), duplicated: coincident pairs.
    g = np.arange(0, 5, 0.5)
    x, y = np.meshgrid(g, g)
    pts = np.stack((x.ravel(), y.ravel()), 1)
    pts = np.concatenate((pts, pts[:10]))
    i, j = find_pairs(pts, radius)
    assert set(zip(i.tolist(), j.tolist())) == _brute(pts, radius)
    assert len(_brute(pts, radius)) > 0


def test_pairs_sorted_rejects_unsorted_input():
    pts = np.array([[5.0, 5.0], [0.0, 0.0], [0.2, 0.1]])
    with pytest.raises(ValueError):
        pairs_sorted(pts[:, 0], pts[:, 1], 1.0)
    order = cell_order(pts[:, 0], pts[:, 1], 1.0)
    i, j = pairs_sorted(pts[order, 0], pts[order, 1], 1.0)
    assert len(i) == 1


@needs_numba
def test_numba_pairs_equal_numpy_pairs():
    from liquidplay.fluid.backend import NumbaBackend, NumpyBackend

    rng = np.random.default_rng(3)
    pts = rng.random((3000, 2)) * 60
    pts[:300] = np.round(pts[:300])
    order = cell_order(pts[:, 0], pts[:, 1], 2.0)
    z = (pts[order, 0] + 1j * pts[order, 1]).copy()
    a = NumpyBackend().pairs(z, 2.0)
    b = NumbaBackend().pairs(z, 2.0)
    assert set(zip(*map(np.ndarray.tolist, a))) == set(zip(*map(np.ndarray.tolist, b)))


@pytest.mark.parametrize("spread", [60.0, 1e6])
def test_compiled_ranges_equal_the_numpy_searchsorted_ranges(spread):
    """Dense cell table (compact water) and linear merge (a few particles across a huge world)
    both give exactly the numpy ranges."""
    pytest.importorskip("numba", reason="compares the compiled loops with the numpy reference: numba is not installed")
    from liquidplay.fluid.backend import compiled_loop
    from liquidplay.fluid.neighbors import cell_keys, ranges_from_keys, ranges_from_keys_loop

    rng = np.random.default_rng(5)
    pts = rng.random((2000, 2)) * spread
    keys, ncols = cell_keys(pts[:, 0], pts[:, 1], 2.0)
    keys = np.sort(keys)
    for got, want in zip(compiled_loop(ranges_from_keys_loop)(keys, ncols), ranges_from_keys(keys, ncols)):
        assert np.array_equal(got, want)


@pytest.mark.parametrize("backend", BACKENDS)
def test_fluid_pairs_within_any_radius_equal_brute_force(backend):
    import pymunk

    from liquidplay import Fluid, FluidDef

    fluid = Fluid(pymunk.Space(), FluidDef(backend=backend), bounds=(0, 0, 300, 300))
    fluid.add_box((10, 10, 150, 150))
    jitter = np.random.default_rng(0).normal(0.0, 1.5, (fluid.count, 2))
    fluid.set_positions(np.arange(fluid.count), fluid.positions + jitter)
    p = fluid.positions
    d = np.hypot(p[:, None, 0] - p[None, :, 0], p[:, None, 1] - p[None, :, 1])
    for radius in (4.0, 6.0, 15.0):
        i, j = fluid.pairs_within(radius)
        assert np.all(i < j)
        want = set(zip(*map(np.ndarray.tolist, np.nonzero(np.triu(d < radius, 1)))))
        assert set(zip(i.tolist(), j.tolist())) == want


@needs_numba
def test_compiled_cell_keys_equal_the_numpy_reference_bit_for_bit():
    from liquidplay.fluid.backend import NumbaBackend
    from liquidplay.fluid.neighbors import cell_keys

    rng = np.random.default_rng(9)
    z = rng.uniform(-50, 800, 2000) + 1j * rng.uniform(3, 600, 2000)
    z[:200] = np.round(z[:200] / 6) * 6  # points exactly on cell borders
    for radius in (2.0, 7.2, 12.0):
        keys, ncols = cell_keys(z.real, z.imag, radius)
        twin, twin_ncols = cell_keys(z.real, z.imag, radius, NumbaBackend())
        assert twin.tobytes() == keys.tobytes() and twin_ncols == ncols
    with pytest.raises(ValueError, match="radius"):
        cell_keys(z.real, z.imag, 0.0, NumbaBackend())


@needs_numba
def test_compiled_cell_index_equals_the_numpy_reference_bit_for_bit():
    from liquidplay.fluid.backend import NumbaBackend
    from liquidplay.fluid.neighbors import CellIndex, cell_keys

    rng = np.random.default_rng(4)
    z = rng.uniform(-50, 800, 3000) + 1j * rng.uniform(-3, 600, 3000)
    keys, ncols = cell_keys(z.real, z.imag, 12.0)
    order = np.argsort(keys, kind="stable")
    z, keys = z[order], keys[order]
    numpy_index = CellIndex.of_sorted(z, keys, ncols, 12.0)
    twin = CellIndex.of_sorted(z, keys, ncols, 12.0, NumbaBackend())
    assert twin.origin == numpy_index.origin == complex(z.real.min(), z.imag.min())
    assert twin.keyed.tobytes() == z.tobytes() and twin.keyed is not z
    z[0] += 1.0  # the index keeps the positions it was built from
    assert twin.keyed[0] != z[0]


@needs_numba
def test_compiled_search_hands_out_its_own_pairs_unless_asked_for_scratch():
    from liquidplay.fluid.backend import NumbaBackend

    rng = np.random.default_rng(5)
    backend = NumbaBackend()
    z = rng.uniform(0, 60, 400) + 1j * rng.uniform(0, 60, 400)
    z = z[cell_order(z.real, z.imag, 4.0)]
    want = sorted(zip(*(a.tolist() for a in pairs_sorted(z.real, z.imag, 4.0))))
    owned = backend.pairs(z, 4.0)
    kept = (owned[0].copy(), owned[1].copy())
    work = backend.pairs(z, 4.0, scratch=True)
    for got in (owned, work):
        assert sorted(zip(got[0].tolist(), got[1].tolist())) == want
    # A second search of other points (fewer: into the same work arrays) leaves the owned pairs
    # as they were, and overwrites the scratch ones (views of the work arrays).
    w = rng.uniform(100, 130, 200) + 1j * rng.uniform(0, 30, 200)
    other = backend.pairs(w[cell_order(w.real, w.imag, 4.0)], 4.0, scratch=True)
    assert np.array_equal(owned[0], kept[0]) and np.array_equal(owned[1], kept[1])
    assert np.shares_memory(work[0], other[0]) and not np.shares_memory(owned[0], other[0])


def _pairs_in_ranges(x, y, radius):
    """The search's definition, point by point: pairs closer than ``radius`` among each point's
    two candidate ranges (``candidate_ranges``: own row, then next row, each capped), in order."""
    own_end, lo, hi = candidate_ranges(x, y, radius)
    own, below = [], []
    for k in range(len(x)):
        for band, qs in ((own, range(k + 1, own_end[k])), (below, range(lo[k], hi[k]))):
            band.extend((k, q) for q in qs if (x[k] - x[q]) ** 2 + (y[k] - y[q]) ** 2 < radius * radius)
    return own + below


@pytest.mark.parametrize("scene", ["column", "origin", "clump", "spray"])
def test_numpy_search_lists_the_pairs_of_its_ranges_in_order_fresh_or_into_scratch(scene):
    """Its tables are as wide as a block's widest point, so most points' rows run past their own
    range (into the next row, past the last point): only pairs inside the ranges are listed."""
    rng = np.random.default_rng(11)
    radius = 2.0
    if scene == "column":  # narrower than a radius: the own row wraps into the next one at once
        pts = np.stack((rng.uniform(0, 1.5, 600), rng.uniform(0, 40, 600)), 1)
    elif scene == "origin":  # points at and around (0, 0), where a table's padding lies
        pts = rng.uniform(-6, 6, (300, 2))
    elif scene == "clump":  # one cell holds more than MAX_CANDIDATES points: the ranges are capped
        pts = np.concatenate((rng.uniform(10, 10.5, (150, 2)), rng.uniform(0, 30, (400, 2))))
    else:
        pts = rng.uniform(0, 200, (800, 2))
    order = cell_order(pts[:, 0], pts[:, 1], radius)
    x, y = pts[order, 0].copy(), pts[order, 1].copy()
    want = _pairs_in_ranges(x, y, radius)
    work = Scratch()
    for got in (pairs_sorted(x, y, radius), pairs_sorted(x, y, radius, work=work)):
        assert list(zip(got[0].tolist(), got[1].tolist())) == want
    if scene == "clump":
        assert len(want) < len(_brute(np.stack((x, y), 1), radius))  # the cap dropped pairs
    else:
        assert set(want) == _brute(np.stack((x, y), 1), radius)
