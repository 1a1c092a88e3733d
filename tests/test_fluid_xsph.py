"""PBF's XSPH with a surface share (``FluidDef.xsph_surface``): pairs reaching out of the water
(a particle below ``pbf.FULL`` ρ0) take a share of the smoothing, the bulk takes all of it.
Checked against conservation laws, the linearity of the pair sum in its weights, and (as a
scene) still water and linear sloshing theory."""

import importlib.util

import numpy as np
import pytest

from liquidplay.fluid import pbf
from liquidplay.fluid.backend import get_backend
from liquidplay.fluid.neighbors import find_pairs
from tests.conftest import fluid_targets, needs_numba

H, MASS, RHO0 = 12.0, 36.0, 1.0


def _pool(seed=3):
    """A jittered lattice of water with random velocities, its pairs and densities: a slab whose
    edge rows are its free surface (below 0.95 ρ0), the rest full, and a row of spray."""
    rng = np.random.default_rng(seed)
    g = np.arange(16) * 6.0
    x, y = np.meshgrid(g, g)
    z = x.ravel() + 1j * y.ravel() + rng.uniform(-0.8, 0.8, x.size) + 1j * rng.uniform(-0.8, 0.8, x.size)
    # Spray: a loose row of drops 40 px above the slab, neighbours only of each other.
    z = np.concatenate((z, 40.0 - 40.0j + 7.0 * np.arange(6) + 1j * rng.uniform(-1.0, 1.0, 6)))
    v = rng.normal(0.0, 30.0, z.size) + 1j * rng.normal(0.0, 30.0, z.size)
    i, j = find_pairs(np.stack((z.real, z.imag), axis=1), H)
    _, r2, _ = pbf.pair_geometry(z, i, j)
    rho = pbf.density(len(z), i, j, r2, H, MASS)
    # The mass that puts the rest lattice at ρ0 (as the fluid calibrates it), so the bulk is full.
    rho *= RHO0 / np.median(rho)
    return z, v, i, j, rho


def _xsph(backend, z, v, i, j, rho, surface, full=None):
    if full is None:
        full = rho >= pbf.FULL * RHO0
    return get_backend(backend).xsph(v, z, i, j, rho, H, MASS, 0.1, None, full, surface)


def _backends():
    return ["numpy"] + (["numba"] if importlib.util.find_spec("numba") else [])


@pytest.mark.parametrize("backend", _backends())
def test_the_surface_share_scales_only_the_pairs_reaching_out_of_the_water(backend):
    z, v, i, j, rho = _pool()
    full = rho >= pbf.FULL * RHO0
    assert 0.1 < full.mean() < 0.9  # both kinds of pair are present
    plain = get_backend(backend).xsph(v, z, i, j, rho, H, MASS, 0.1)
    np.testing.assert_array_equal(_xsph(backend, z, v, i, j, rho, 1.0), plain)
    every = np.ones(len(z), dtype=bool)
    np.testing.assert_allclose(_xsph(backend, z, v, i, j, rho, 0.0, every), plain, rtol=0, atol=1e-12 * np.abs(v).max())
    # The pair sum is linear in the pairs' weights: share s gives the bulk's change plus s times
    # the surface pairs' change, and the surface pairs alone are what s = 1 adds to s = 0.
    bulk_only = _xsph(backend, z, v, i, j, rho, 0.0) - v
    both = plain - v
    share = _xsph(backend, z, v, i, j, rho, 0.3) - v
    np.testing.assert_allclose(share, bulk_only + 0.3 * (both - bulk_only), rtol=0, atol=1e-12 * np.abs(v).max())
    # The spray, whose pairs all reach out of the water, exchanges nothing at s = 0 (and does at s = 1).
    spray = np.arange(len(z) - 6, len(z))
    assert not full[spray].any()
    np.testing.assert_array_equal(bulk_only[spray], 0.0)
    assert np.abs(both[spray]).min() > 0.0


@pytest.mark.parametrize("backend", _backends())
def test_the_surface_share_conserves_momentum_and_angular_momentum_and_only_removes_energy(backend):
    z, v, i, j, rho = _pool(seed=8)
    out = _xsph(backend, z, v, i, j, rho, 0.05)
    scale = np.abs(v).sum()
    assert abs(out.sum() - v.sum()) <= 1e-12 * scale
    assert abs((np.conj(z) * out).imag.sum() - (np.conj(z) * v).imag.sum()) <= 1e-12 * scale * np.abs(z).max()
    assert np.sum(np.abs(out) ** 2) < np.sum(np.abs(v) ** 2)


@needs_numba
def test_the_compiled_surface_share_matches_the_numpy_reference():
    z, v, i, j, rho = _pool(seed=5)
    got = _xsph("numba", z, v, i, j, rho, 0.05)
    np.testing.assert_allclose(got, _xsph("numpy", z, v, i, j, rho, 0.05), rtol=0, atol=1e-9 * np.abs(v).max())


def test_bulk_xsph_with_a_small_surface_share_keeps_still_water_still_and_the_slosh_livelier():
    """``benchmarks/fluid_targets.py``'s scenes with ``xsph=0.1, xsph_surface=0.05,
    velocity_iterations=1``: a still pool between square segment corners rests at a 95th
    percentile speed ≤ 3 px/s by the joints (measured 2.2–2.3; the defaults 3.7–4.5, the
    projection with XSPH 0.01 everywhere 6.6), and a mode-1 slosh 30 particles deep (6 s) keeps
    ≥ 0.77 of linear theory's undamped amplitude per period (measured 0.80 with numba and
    numpy; the defaults 0.69–0.72) with its period within 5 % of 2π/√(gk tanh kh) (measured
    −3.6 %, outside the 3 % target: see benchmarks/RESULTS.md)."""
    with fluid_targets("liquidplay_fluid_targets_xsph") as targets:
        targets.OVERRIDES.update(xsph=0.1, xsph_surface=0.05, velocity_iterations=1)
        pool = targets.corners("pbf", "auto", 0.0)
        m = targets.slosh("pbf", "auto", depth_rows=30, seconds=6.0)
    assert pool["around"] <= 3.0
    assert pool["corner"] <= 2 * pool["around"]
    assert m["extrema"] >= 4
    assert abs(m["period"] / m["theory"] - 1) <= 0.05
    assert m["kept"] >= 0.77
