"""PBF's vorticity confinement (``FluidDef.vorticity``, ``liquidplay.fluid.vorticity``) against
analytic vortices: the SPH curl of a rigid rotation and of a Lamb–Oseen vortex, the direction
N = ∇|ω|/|∇|ω|| and the confinement force ε ω (N_y, −N_x), on both backends."""

import math

import numpy as np
import pymunk
import pytest

from liquidplay.fluid import Fluid, FluidDef, pbf
from liquidplay.fluid.backend import get_backend
from liquidplay.fluid.kernels import poly6_r2, rest_lattice_distances
from liquidplay.fluid.neighbors import find_pairs
from liquidplay.fluid.vorticity import confine, confine_loop, curl_scale, vorticity
from tests.conftest import BACKENDS, needs_numba

S = 6.0
H = 2 * S
R = 170.0
"""The disc of water: the rest lattice of spacing S within R of the origin."""
DT = 1 / 240
EPS = 20.0
RC = 48.0
"""The Lamb–Oseen core radius (8 spacings)."""
GAMMA = 2 * math.pi * RC * 60.0
"""Its circulation (px²/s): the peak vorticity Γ/(π r_c²) is 2.5/s."""


def _disc():
    """Positions (complex px), pairs, densities, mass and distance from the centre of the disc."""
    k = np.arange(-30, 31) * S
    x, y = np.meshgrid(k, k)
    z = (x + 1j * y).ravel()
    z = z[np.abs(z) <= R]
    r = rest_lattice_distances(S, H)
    mass = 1.0 / float(poly6_r2(r * r, H).sum())  # the fluid's calibration at ρ0 = 1
    i, j = find_pairs(np.c_[z.real, z.imag], H)
    rho = pbf.density(len(z), i, j, np.abs(z.take(i) - z.take(j)) ** 2, H, mass)
    return z, i, j, rho, mass, np.abs(z)


def _lamb_oseen(z, r):
    """Velocity (complex px/s), vorticity ω(r) = Γ/(π r_c²) exp(−r²/r_c²) (1/s) and the tangent θ̂
    of the Lamb–Oseen vortex, v_θ = Γ/(2π r)(1 − exp(−r²/r_c²))."""
    safe = np.where(r > 0, r, 1.0)
    tangent = 1j * z / safe
    speed = GAMMA / (2 * math.pi * safe) * (1 - np.exp(-r * r / RC**2))
    return speed * tangent, GAMMA / (math.pi * RC**2) * np.exp(-r * r / RC**2), tangent


def _confine(backend, v, z, i, j, rho, mass):
    args = (v, z, i, j, rho, H, mass, curl_scale(S, H), EPS, DT)
    loop = get_backend(backend).kernel(confine_loop)
    return confine(*args) if loop is None else loop(*args)


def test_the_curl_of_a_rigid_rotation_of_the_rest_lattice_is_twice_its_rate():
    z, i, j, rho, mass, r = _disc()
    omega = vorticity(0.8j * z, z, i, j, rho, H, mass, curl_scale(S, H))
    full = r < R - 2 * H  # neighbours (and theirs) all round
    np.testing.assert_allclose(omega[full], 1.6, rtol=1e-12)
    assert curl_scale(S, H) == pytest.approx(1 / 0.874, rel=2e-3)  # the lattice's gradient moment


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_rigid_rotation_gets_no_confinement_inside_and_a_spin_up_at_its_rim(backend):
    """Uniform |ω|: N has no direction, and the floor keeps rounding from giving it one."""
    z, i, j, rho, mass, r = _disc()
    v = 0.8j * z
    dv = _confine(backend, v, z, i, j, rho, mass) - v
    inside = r < R - 3 * H
    assert np.abs(dv[inside]).max() <= 1e-8 * DT * EPS * 1.6
    assert np.abs(dv[~inside]).max() > 0.5 * DT * EPS * 1.6  # the rim's ω does vary: it acts there


@pytest.mark.parametrize("backend", BACKENDS)
def test_the_confinement_of_a_lamb_oseen_vortex_is_eps_omega_along_its_flow(backend):
    z, i, j, rho, mass, r = _disc()
    v, omega, tangent = _lamb_oseen(z, r)
    inside = r < R - 2 * H
    got = vorticity(v, z, i, j, rho, H, mass, curl_scale(S, H))
    # The SPH curl within 1.5 % of the peak (measured 1.03 %, at the centre: the kernel's second-order
    # error, which smooths the peak).
    assert np.abs(got - omega)[inside].max() <= 0.015 * omega.max()
    f = (_confine(backend, v, z, i, j, rho, mass) - v) / (DT * EPS)
    # |ω| falls outward everywhere, so N = −r̂ and f = ε ω θ̂: along the flow, spinning it up.
    band = (r > 0.3 * RC) & (r < 2 * RC)
    direction = (f[band] / np.abs(f[band]) * np.conj(tangent[band])).real
    assert direction.min() > 0.9999  # measured 0.99999986
    np.testing.assert_allclose(np.abs(f[band]), omega[band], rtol=0.04)  # measured ≤ 3.1 %
    assert (f[band] * np.conj(v[band])).real.min() > 0  # it adds kinetic energy there


@needs_numba
def test_the_compiled_confinement_agrees_with_the_numpy_reference():
    z, i, j, rho, mass, r = _disc()
    v, _, _ = _lamb_oseen(z, r)
    v = v + np.random.default_rng(3).normal(0, 5, (len(z), 2)) @ np.array([1, 1j])  # jitter: every N acts
    ref = _confine("numpy", v, z, i, j, rho, mass)
    twin = _confine("numba", v, z, i, j, rho, mass)
    np.testing.assert_allclose(twin, ref, rtol=0, atol=1e-9 * np.abs(v).max())
    assert np.abs(ref - v).max() > 1e-3


def test_zero_strength_returns_the_velocities_untouched():
    z, i, j, rho, mass, r = _disc()
    v = 0.8j * z
    assert confine(v, z, i, j, rho, H, mass, curl_scale(S, H), 0.0, DT) is v
    assert confine(v, z, i[:0], j[:0], rho, H, mass, curl_scale(S, H), EPS, DT) is v


@pytest.mark.parametrize("bad", [-1.0, 1e4, float("nan"), "strong"])
def test_a_bad_vorticity_strength_is_a_clear_error(bad):
    with pytest.raises((ValueError, TypeError), match="vorticity"):
        FluidDef(vorticity=bad)


@pytest.mark.parametrize("backend", BACKENDS)
def test_confinement_spins_a_free_vortex_up_and_gives_it_energy_where_plain_pbf_keeps_its_spin(backend):
    """A Lamb–Oseen blob in zero gravity, 1 s. Without confinement PBF's central XSPH keeps its
    angular momentum (to 2·10⁻⁵ in 1 s) and only dissipates energy; ε = 30 px/s pushes its rim along the
    flow (an external force per particle): spin and kinetic energy rise, momentum is not kept.

    The size of the push, through the whole step (``FluidDef.vorticity`` to the pass): over the
    first frame, before the flow has changed, the spin Σ d × u the confinement adds is the torque
    of f = ε ω θ̂ for 1/60 s, ε/60 · Σ r ω(r) with ω the analytic Lamb–Oseen vorticity (measured
    0.974 of it on both backends: the SPH curl smooths the peak; an ε read twice would give 1.95)."""
    got, first_frame = {}, {}
    for eps in (0.0, 30.0):
        space = pymunk.Space()
        fluid = Fluid(space, FluidDef(spacing=S, backend=backend, vorticity=eps, bounds=(-400, -400, 400, 400)))
        z0, _, _, _, _, r0 = _disc()
        v0, _, _ = _lamb_oseen(z0, r0)
        fluid.add_particles(np.c_[z0.real, z0.imag], np.c_[v0.real, v0.imag])

        def state():
            p, u = fluid.positions, fluid.velocities
            d = p - p.mean(axis=0)
            return float((d[:, 0] * u[:, 1] - d[:, 1] * u[:, 0]).sum()), float((u * u).sum()), u.sum(axis=0)

        spin0, energy0, _ = state()
        for frame in range(60):
            fluid.step(1 / 60)
            if frame == 0:
                first_frame[eps] = state()[0]
        spin, energy, momentum = state()
        got[eps] = spin / spin0, energy / energy0, float(np.abs(momentum).max() / np.abs(v0).sum())
    assert abs(got[0.0][0] - 1) < 1e-4 and got[0.0][1] < 1 and got[0.0][2] < 1e-9, got
    assert got[30.0][0] > 1.02 and got[30.0][1] > 1.2 and got[30.0][2] > 1e-4, got  # 1.045, 1.31, 2.2e-3
    z0, _, _, _, _, r0 = _disc()
    _, omega, _ = _lamb_oseen(z0, r0)
    torque = 30.0 / 60 * float((r0 * omega).sum())
    assert (first_frame[30.0] - first_frame[0.0]) / torque == pytest.approx(1.0, abs=0.05)
