"""PBF's compression-rate projection (``liquidplay.fluid.divergence``, ``FluidDef.velocity_iterations``)
against conservation laws and linear sloshing theory."""

import numpy as np
import pytest

from liquidplay.fluid import divergence
from liquidplay.fluid.kernels import spiky_gradient_factor
from liquidplay.fluid.neighbors import find_pairs
from liquidplay.fluid.pbf import rest_lattice_sums
from tests.conftest import fluid_targets, needs_numba, oil_and_heavy_inverse_masses

H, MASS, RHO0 = 12.0, 36.0, 1.0


def _cloud(seed=4, n=400):
    """A jittered lattice of water at 6 px spacing with random velocities, and its pairs."""
    rng = np.random.default_rng(seed)
    g = np.arange(20) * 6.0
    x, y = np.meshgrid(g, g)
    z = (x.ravel() + 1j * y.ravel())[:n] + rng.uniform(-1.0, 1.0, n) + 1j * rng.uniform(-1.0, 1.0, n)
    v = rng.normal(0.0, 40.0, n) + 1j * rng.normal(0.0, 40.0, n)
    i, j = find_pairs(np.stack((z.real, z.imag), axis=1), H)
    return z, v, i, j


def _project(v, z, i, j, iterations=3, inv_mass=None):
    _, grad_ref = rest_lattice_sums(6.0, H)
    return divergence.project_compression(v, z, i, j, H, MASS, RHO0, 0.05, grad_ref, iterations, inv_mass)


def _compression_rate(v, z, i, j):
    """Dρ_i/Dt / ρ0 per particle, the spiky-gradient sum written out independently."""
    dz = z[i] - z[j]
    r = np.abs(dz)
    g = spiky_gradient_factor(r, H) * dz / r
    pair = (MASS / RHO0) * ((v[i] - v[j]) * np.conj(g)).real
    return np.bincount(i, pair, len(z)) + np.bincount(j, pair, len(z))


@pytest.mark.parametrize("weighted", [False, True], ids=["equal-masses", "oil-and-heavy"])
def test_the_projection_conserves_momentum_and_angular_momentum_and_never_adds_energy(weighted):
    z, v, i, j = _cloud()
    w = oil_and_heavy_inverse_masses(len(v)) if weighted else None
    m = 1.0 if w is None else 1.0 / w
    out = _project(v, z, i, j, inv_mass=w)
    scale = (m * np.abs(v)).sum()
    assert abs((m * out).sum() - (m * v).sum()) <= 1e-12 * scale
    angular = [(m * np.conj(z) * u).imag.sum() for u in (out, v)]
    assert abs(angular[0] - angular[1]) <= 1e-12 * scale * np.abs(z).max()
    assert np.sum(m * np.abs(out) ** 2) < np.sum(m * np.abs(v) ** 2)
    if weighted:  # the weighted steps still remove most of the closing-in
        before, after = _compression_rate(v, z, i, j), _compression_rate(_project(v, z, i, j, 5, w), z, i, j)
        closing = before > 1.0
        assert np.median(after[closing] / before[closing]) < 0.5


def test_the_projection_lowers_the_compression_rate_and_leaves_separation_alone():
    z, v, i, j = _cloud()
    before = _compression_rate(v, z, i, j)
    after = _compression_rate(_project(v, z, i, j, iterations=5), z, i, j)
    inside = np.flatnonzero((z.real > 2 * H) & (z.real < 114 - 2 * H) & (z.imag > 2 * H) & (z.imag < 114 - 2 * H))
    closing = inside[before[inside] > 0]
    assert len(closing) > 20
    # Jacobi steps on overlapping constraints: most of each particle's closing-in is gone.
    assert np.median(after[closing] / before[closing]) < 0.5
    # A rigid motion (a translation plus a rotation) closes in nowhere and is left as it was.
    rigid = (30.0 - 20.0j) + 0.8j * (z - z.mean())
    np.testing.assert_allclose(_project(rigid, z, i, j), rigid, rtol=0, atol=1e-9)


def test_a_line_of_particles_is_left_alone():
    """Particles stacked on one line (a one-particle-wide column along a wall) approach each
    other freely: the projection would otherwise hold them up as a rigid pillar."""
    z = 3.0 + 1j * np.arange(12) * 4.0
    v = 1j * np.linspace(50.0, -50.0, 12)  # the column closes in on its middle
    i, j = find_pairs(np.stack((z.real, z.imag), axis=1), H)
    np.testing.assert_array_equal(_project(v, z, i, j), v)


@needs_numba
@pytest.mark.parametrize("weighted", [False, True], ids=["equal-masses", "oil-and-heavy"])
def test_the_compiled_projection_matches_the_numpy_reference(weighted):
    from liquidplay.fluid.backend import compiled_loop

    z, v, i, j = _cloud(seed=9)
    w = oil_and_heavy_inverse_masses(len(v)) if weighted else None
    _, grad_ref = rest_lattice_sums(6.0, H)
    loop = compiled_loop(divergence.project_compression_loop)
    got = loop(v, z, i, j, H, MASS, RHO0, 0.05, grad_ref, 3, w)
    np.testing.assert_allclose(got, _project(v, z, i, j, inv_mass=w), rtol=0, atol=1e-9 * np.abs(v).max())


def test_the_slosh_keeps_more_of_its_amplitude_with_the_projection_than_with_xsph_alone():
    """Mode-1 sloshing, 30 particles deep in a tank twice as long (``benchmarks/fluid_targets.py``'s
    scene, 6 s): with one projection step a substep and XSPH at 0.01 the period is linear theory's
    2π/√(gk tanh kh) within 3 % and the water keeps ≥ 0.75 of its amplitude per period (measured
    0.79 with numba, 0.81 with numpy; real water keeps > 0.95); with the defaults (XSPH 0.05, no
    projection) it keeps 0.69."""
    with fluid_targets("liquidplay_fluid_targets_divergence") as targets:
        targets.OVERRIDES.update(xsph=0.01, velocity_iterations=1)
        m = targets.slosh("pbf", "auto", depth_rows=30, seconds=6.0)
    assert m["extrema"] >= 4
    assert abs(m["period"] / m["theory"] - 1) <= 0.03
    assert m["kept"] >= 0.75


def _project_with(v, z, i, j, iterations, limit=0.0, inside=None, omega=1.0):
    _, grad_ref = rest_lattice_sums(6.0, H)
    return divergence.project_compression(v, z, i, j, H, MASS, RHO0, 0.05, grad_ref, iterations, None, limit, inside,
                                          omega)


def test_the_tolerance_stops_the_steps_once_the_compression_left_is_within_it():
    """SPH's adaptive count (``FluidDef.sph_velocity_tolerance``): with a limit between the
    compression rates left after k − 1 and after k fixed steps, the projection ends exactly
    where k fixed steps end; a limit above everything still runs the first step; 0 runs all."""
    z, v, i, j = _cloud(seed=11)
    fixed = [v] + [_project_with(v, z, i, j, k) for k in range(1, 7)]
    # Σ max(C_i, 0)/n over the particles the spread gate lets the projection act on (all of this
    # jittered lattice but a corner's), C_i the compression rate the next step would correct.
    dz = z[i] - z[j]
    w = np.maximum(H * H - np.abs(dz) ** 2, 0.0) ** 3
    moments = (np.bincount(i, w * a, len(z)) + np.bincount(j, w * a, len(z))
               for a in (dz.real ** 2, dz.imag ** 2, dz.real * dz.imag))
    acts = divergence.spread_ratio(*moments) >= divergence.SPREAD
    left = [np.maximum(_compression_rate(u, z, i, j), 0.0)[acts].sum() / len(z) for u in fixed]
    assert all(a > b for a, b in zip(left[1:], left[2:]))  # each step leaves less
    k = 3
    limit = 0.5 * (left[k - 1] + left[k])
    np.testing.assert_array_equal(_project_with(v, z, i, j, 6, limit=limit), fixed[k])
    np.testing.assert_array_equal(_project_with(v, z, i, j, 6, limit=1e9), fixed[1])
    np.testing.assert_array_equal(_project_with(v, z, i, j, 6, limit=0.0), fixed[6])


def test_only_the_particles_inside_are_corrected_and_omega_scales_a_step():
    z, v, i, j = _cloud(seed=12)
    np.testing.assert_array_equal(_project_with(v, z, i, j, 3, inside=np.zeros(len(v), dtype=bool)), v)
    full, half = (_project_with(v, z, i, j, 1, omega=w) - v for w in (1.0, 0.5))
    np.testing.assert_allclose(half, 0.5 * full, rtol=0, atol=1e-12 * np.abs(full).max())
    # A particle left out still moves when its neighbours' multipliers push it, but its own
    # closing-in is no longer corrected: fewer particles inside, less change.
    inside = z.real < 60.0
    part = _project_with(v, z, i, j, 3, inside=inside) - v
    assert 0 < np.sum(np.abs(part) ** 2) < np.sum(np.abs(_project_with(v, z, i, j, 3) - v) ** 2)


@needs_numba
def test_the_compiled_projection_matches_the_reference_with_a_tolerance_a_mask_and_omega():
    from liquidplay.fluid.backend import compiled_loop

    z, v, i, j = _cloud(seed=13)
    _, grad_ref = rest_lattice_sums(6.0, H)
    inside = z.real < 80.0
    ref_steps = [np.maximum(_compression_rate(_project_with(v, z, i, j, k, inside=inside, omega=0.5), z, i, j), 0)
                 for k in (2, 3)]
    limit = 0.5 * float(ref_steps[0][inside].sum() + ref_steps[1][inside].sum()) / len(v)
    loop = compiled_loop(divergence.project_compression_loop)
    got = loop(v, z, i, j, H, MASS, RHO0, 0.05, grad_ref, 8, None, limit, inside, 0.5)
    want = _project_with(v, z, i, j, 8, limit=limit, inside=inside, omega=0.5)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * np.abs(v).max())
    assert np.abs(want - _project_with(v, z, i, j, 8, inside=inside, omega=0.5)).max() > 1e-6  # it stopped early
