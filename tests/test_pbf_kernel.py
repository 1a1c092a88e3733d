"""PBF's density kernel (``FluidDef.pbf_kernel``) against finite differences and the rest lattice.

With ``"spiky"`` and ``"wendland"`` the step of each iteration follows the true gradient of the
constraint it projects; with ``"poly6"`` it does not (Macklin & Müller 2013 take poly6's density and
the spiky kernel's gradient). Either way the calibrated rest lattice is at ρ0 exactly, so it is a
fixed point of the solve, and the walls' rows complete a half lattice to the full one.
"""

import math

import numpy as np
import pymunk
import pytest

from liquidplay import Fluid, FluidDef
from liquidplay.fluid import kernels, pbf
from tests.conftest import BACKENDS

SPACING = 6.0
H = 2 * SPACING
KERNELS = ["poly6", "spiky", "wendland"]


def _kernel(name: str) -> kernels.PbfKernel:
    return kernels.pbf_kernel(name, SPACING, H)


def _all_pairs(z: np.ndarray):
    i, j = np.triu_indices(len(z), 1)
    r2 = np.abs(z[i] - z[j]) ** 2
    keep = r2 < H * H
    return i[keep], j[keep], r2[keep]


def _constraint(z: np.ndarray, kernel: kernels.PbfKernel, mass: float, rho0: float) -> np.ndarray:
    i, j, r2 = _all_pairs(z)
    return pbf.density(len(z), i, j, r2, H, mass, kernel) / rho0 - 1.0


def _step_gradient(z: np.ndarray, k: int, kernel: kernels.PbfKernel, mass: float, rho0: float) -> complex:
    """∇_k C_k as the iteration takes it: (m/ρ0) c Σ_j slope r̂ (``PbfKernel.gradient_constant``,
    ``gradient_share``)."""
    d = z[k] - np.delete(z, k)
    r = np.abs(d)
    near = r < H
    r, d = r[near], d[near]
    return (mass / rho0) * kernel.gradient_constant * complex(
        np.sum(kernels.gradient_share(r, H - r, kernel) * d / r))


@pytest.mark.parametrize("kernel", KERNELS)
def test_the_iterations_step_is_the_constraints_own_gradient_except_with_poly6(kernel):
    rng = np.random.default_rng(7)
    z = rng.uniform(0, 4 * H, 60) + 1j * rng.uniform(0, 4 * H, 60)
    mass, rho0, eps = 1.7, 1.0, 1e-5
    name, kernel = kernel, _kernel(kernel)
    errors = []
    for k in range(60):
        if np.sum(np.abs(z - z[k]) < H) < 4:
            continue  # a lone particle has no gradient to compare
        numeric = 0j
        for unit in (1.0, 1j):
            plus, minus = z.copy(), z.copy()
            plus[k] += eps * unit
            minus[k] -= eps * unit
            slope = (_constraint(plus, kernel, mass, rho0)[k] - _constraint(minus, kernel, mass, rho0)[k]) / (2 * eps)
            numeric += slope * unit
        errors.append(abs(_step_gradient(z, k, kernel, mass, rho0) - numeric) / abs(numeric))
    assert len(errors) > 30
    if name != "poly6":
        assert max(errors) < 1e-6
    else:
        # poly6's gradient vanishes as r → 0 and peaks at r = h/√5, the spiky one's grows to r = 0.
        assert np.median(errors) > 0.2


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("kernel", KERNELS)
def test_the_rest_lattice_is_a_fixed_point_of_the_density_solve(backend, kernel):
    space = pymunk.Space()
    space.gravity = (0, 0)
    fluid = Fluid(space, FluidDef(spacing=SPACING, backend=backend, pbf_kernel=kernel, xsph=0.0),
                  bounds=(0, 0, 400, 400))
    fluid.add_box((100, 100, 300, 300))
    start = np.array(fluid.positions)
    inside = np.all(np.abs(start - 200.0) < 100.0 - H, axis=1)
    rho = fluid.compute_densities()
    assert np.abs(rho[inside] / fluid.definition.rest_density - 1.0).max() < 1e-12
    # The edge is never over-dense (no pressure); its outermost rows lack neighbours.
    assert rho[~inside].max() < fluid.definition.rest_density * (1 + 1e-12)
    assert rho[~inside].min() < 0.9 * fluid.definition.rest_density
    for _ in range(10):
        fluid.step(1 / 60)
    end = np.array(fluid.positions)  # the fluid sorts its particles by cell: compare as sets
    by_place = [p[np.lexsort((np.round(p[:, 1], 6), np.round(p[:, 0], 6)))] for p in (start, end)]
    assert np.abs(by_place[1] - by_place[0]).max() < 1e-9


@pytest.mark.parametrize("kernel", KERNELS)
def test_the_bounds_rows_complete_a_half_lattice_to_the_rest_lattices_sum(kernel):
    kernel = _kernel(kernel)
    step, psi, _ = pbf.bound_rows(SPACING, H, kernel=kernel)
    d = 0.5 * SPACING  # a particle at rest one radius from the wall
    reach = int(math.ceil(H / SPACING)) + 1
    cols = np.arange(-reach, reach + 1) * SPACING
    rows = -np.arange(reach + 1) * SPACING  # its own row and those behind it, away from the wall
    r = np.hypot(*np.meshgrid(cols, rows)).ravel()
    r = r[r < H]
    own = kernels.density_share(H * H - r * r, H - r, kernel).sum()
    lattice_r = np.hypot(*np.meshgrid(cols, cols)).ravel()
    lattice_r = lattice_r[lattice_r < H]
    lattice = kernels.density_share(H * H - lattice_r ** 2, H - lattice_r, kernel).sum()
    beyond = np.interp(d, np.arange(len(psi)) * step, psi)
    assert own + beyond == pytest.approx(lattice, rel=1e-9)


@pytest.mark.parametrize("kernel", KERNELS)
def test_one_iteration_with_artificial_pressure_agrees_between_the_backends(kernel):
    """s_corr's reference W(Δq) is each kernel's own: the compiled iteration must read it as the
    numpy reference does (a compressed random cloud, where every term of the step acts)."""
    pytest.importorskip("numba", reason="compares the compiled iteration with the numpy reference")
    from liquidplay.fluid.backend import NumbaBackend, NumpyBackend

    rng = np.random.default_rng(3)
    z = rng.uniform(0, 10 * SPACING, 300) + 1j * rng.uniform(0, 10 * SPACING, 300)
    i, j, _ = _all_pairs(z)
    mass, rho0 = 1.0, 0.5 * pbf.density(len(z), i, j, np.abs(z[i] - z[j]) ** 2, H, 1.0, _kernel(kernel)).mean()
    _, grad_ref = pbf.rest_lattice_sums(SPACING, H)
    moved = []
    for backend in (NumpyBackend(), NumbaBackend()):
        out = z.copy()
        backend.pbf_iteration(out, i, j, H, mass, rho0, 0.05, 0.01, 0.2 * H, 4, grad_ref, 0.75, kernel=_kernel(kernel))
        moved.append(out - z)
    assert np.abs(moved[0]).max() > 0.1 * SPACING  # the cloud is compressed: the step acts
    np.testing.assert_allclose(moved[1], moved[0], rtol=0, atol=1e-9 * SPACING)


@pytest.mark.parametrize("backend", BACKENDS)
def test_still_water_on_wendlands_kernel_stays_still_with_twice_the_substeps(backend):
    """Water at rest is an exact solution. With the constraint's own gradient (Wendland) the solve
    is a descent step, so more iterations a second leave still water stiller; poly6's density
    stepped along the spiky gradient is not one, and at 8 substeps a frame the same tank moves at
    60–90 px/s (95th percentile; ``benchmarks/fluid_geometries.py --only still --set substeps=8``).
    Both at ``FluidDef.fast()``'s other settings (h = 2 spacings, XSPH 0.05,
    no walls' density, 4 iterations)."""
    space = pymunk.Space()
    space.gravity = (0, 980)
    width, depth = 40 * SPACING, 30 * SPACING
    fluid = Fluid(space, FluidDef.fast(spacing=SPACING, backend=backend, pbf_kernel="wendland", smoothing_ratio=2.0,
                                       substeps=8),
                  bounds=(0, 0, width, depth + 10 * SPACING))
    fluid.add_box((0, 10 * SPACING, width, depth + 10 * SPACING))
    for _ in range(180):
        fluid.step(1 / 60)
    speed = np.hypot(*fluid.velocities.T)
    assert np.percentile(speed, 95) < 10.0  # px/s after 3 s; a fall of one spacing is 108 px/s


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_stack_of_particles_at_one_point_comes_apart_on_wendlands_kernel(backend):
    """Wendland's gradient vanishes at r = 0, so particles placed at one point (``set_positions``,
    or the bounds clamping several into a corner) would stay stacked forever as one heavy
    particle; a coincident pair steps along its golden-angle direction with the slope's peak
    instead (``pbf.coincident_slope``). Five particles at one point in zero gravity end a frame
    more than half a spacing apart, finite (five at one point are five times the rest density:
    they leave at the speed cap, which is what limits them)."""
    fluid = Fluid(pymunk.Space(), FluidDef(spacing=SPACING, backend=backend), bounds=(0, 0, 400, 400))
    assert fluid.definition.pbf_kernel == "wendland"
    fluid.add_particles(np.full((5, 2), 200.0))
    fluid.step(1 / 60)
    p = fluid.positions
    gaps = np.hypot(*(p[:, None] - p[None]).transpose(2, 0, 1))[np.triu_indices(5, 1)]
    assert gaps.min() > 0.5 * SPACING
    assert np.isfinite(p).all() and np.isfinite(fluid.velocities).all()
