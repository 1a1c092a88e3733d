"""The fluid against independent numbers: hydrostatics, Martin & Moyce's dam break, conservation."""

import numpy as np
import pymunk
import pytest

from liquidplay import Fluid, FluidDef
from liquidplay.fluid import sph
from liquidplay.fluid.fluid import FAST
from tests.conftest import BACKENDS, needs_numba

G = 980.0
DT = 1 / 60


def _space(gravity=G):
    space = pymunk.Space()
    space.gravity = (0, gravity)
    return space


@pytest.fixture(scope="module", params=BACKENDS)
def settled_tank(request):
    """A tank 30 particles wide and 40 deep, settled for 5 s."""
    s = 6.0
    width, height = 30 * s, 48 * s
    fluid = Fluid(_space(), FluidDef(spacing=s, backend=request.param), bounds=(0, 0, width, height))
    fluid.add_box((0, height - 40 * s, width, height))
    start_count = fluid.count
    energies = []
    for _ in range(300):
        fluid.step(DT)
        energies.append(fluid.kinetic_energy())
    return fluid, np.array(energies), start_count


def test_still_water_settles_and_kinetic_energy_decays(settled_tank):
    fluid, energies, _ = settled_tank
    # Energy at the end is a small fraction of the settling peak, and still falling overall.
    assert energies[-60:].mean() < 0.05 * energies.max()
    assert energies[-30:].mean() < energies[60:90].mean()


def test_still_water_density_error_within_bounds(settled_tank):
    fluid, _, _ = settled_tank
    compression = np.maximum(fluid.compute_densities() / fluid.definition.rest_density - 1.0, 0.0)
    assert compression.mean() <= 0.01
    assert compression.max() <= 0.05


def test_still_water_stays_in_the_tank_and_finite(settled_tank):
    fluid, _, start_count = settled_tank
    x0, y0, x1, y1 = fluid.bounds
    p = fluid.positions
    assert fluid.count == start_count
    assert np.all(np.isfinite(p)) and np.all(np.isfinite(fluid.velocities))
    r = fluid.wall_radius  # how far the bounds hold a centre (inside the radius with the walls' density)
    assert np.all((p[:, 0] >= x0 + r - 1e-9) & (p[:, 0] <= x1 - r + 1e-9))
    assert np.all((p[:, 1] >= y0 + r - 1e-9) & (p[:, 1] <= y1 - r + 1e-9))


def test_settled_surface_height_matches_the_volume(settled_tank):
    # Incompressible: the particles' volume N m/ρ0 spread over the tank width gives the depth.
    # Tolerance 1.5 spacings: ≤ 1 % compression over 40 rows (0.4 spacing) plus the roughness of
    # the free surface, whose top particles sit up to a radius below it. A fluid 10 % compressed
    # would miss by 4 spacings.
    fluid, _, _ = settled_tank
    s = fluid.definition.spacing
    width = fluid.bounds[2] - fluid.bounds[0]
    expected = fluid.count * fluid.mass / fluid.definition.rest_density / width
    surface = np.percentile(fluid.positions[:, 1], 1) - fluid.radius
    depth = fluid.bounds[3] - surface
    assert depth == pytest.approx(expected, abs=1.5 * s)


# Martin & Moyce (1952), column width a and height 2a: Z = z/a at T = t √(2g/a).
MARTIN_MOYCE_T = np.array([0.832, 1.219, 1.997, 2.547, 3.345])
MARTIN_MOYCE_Z = np.array([1.217, 1.474, 2.292, 2.995, 4.134])


def _dam_break(a, backend="auto", **fields):
    fluid = Fluid(_space(), FluidDef(backend=backend, **fields), bounds=(0, 0, 7 * a, 2.6 * a))
    fluid.add_box((0, 2.6 * a - 2 * a, a, 2.6 * a))
    scale = np.sqrt(2 * G / a)
    t, samples = 0.0, []
    while t * scale < MARTIN_MOYCE_T[-1] + 0.2:
        fluid.step(DT)
        t += DT
        front = (fluid.positions[:, 0].max() + fluid.radius) / a
        samples.append((t * scale, front))
    return np.array(samples)


@pytest.mark.parametrize("fast", [False, True], ids=["defaults", "fast"])
@pytest.mark.parametrize("a", [120.0, 180.0])
def test_dam_break_front_follows_martin_and_moyce(a, fast):
    """The front within 20 % of Martin & Moyce's at T ≤ 3.35 at the defaults, 15 % with
    ``FluidDef.fast()``. The defaults' front leads by 10–18 % (measured; largest at T = 1.2):
    their water neither compresses first nor drags a pinned floor row, and free-slip walls let
    it collapse faster than the experiment's (``benchmarks/RESULTS.md``, "PBF's defaults")."""
    samples = _dam_break(a, **(FAST if fast else {}))
    z = np.interp(MARTIN_MOYCE_T, samples[:, 0], samples[:, 1])
    assert np.all(np.abs(z / MARTIN_MOYCE_Z - 1) <= (0.15 if fast else 0.20)), z
    # The shallow-water (Ritter) solution bounds every real front from above.
    assert np.all(samples[:, 1] < 1 + 2 * samples[:, 0])


@pytest.mark.parametrize("form, factor", [("monaghan", 1.0), ("muller", 2.0)])
def test_hydrostatic_pressure_grows_as_rho_g_depth_in_sph(form, factor):
    """SPH at rest: its pressure p = k(ρ − ρ0), from its own densities, grows linearly with
    depth d.

    Monaghan's pressure term gives p = ρ0 g d within 5 % (measured 1.029): SPH's density and
    pressure gradient share one kernel, whose rest-lattice gradient moment is 1.012, so a
    gradient is read at its size (poly6's density with the spiky gradient read 0.87 of it).
    Müller's symmetrised (p_i + p_j)/2 carries half the gradient in the bulk, so it settles at
    p = 2 ρ0 g d (measured 2.09; within 7.5 %).
    """
    s = 6.0
    width, height = 20 * s, 30 * s
    # K is the square lattice's: the bounds' friction keeps the particles on it (frictionless,
    # they slip towards a denser packing and K no longer describes them).
    # μ = 800 settles the column within the 5 s (at the default 250 Müller's form reads 2.17 at
    # 5 s and 2.08 at 10 s: still settling).
    d = FluidDef(spacing=s, solver="sph", sound_speed=2500.0, pressure_form=form, bounds_friction=1.0,
                 viscosity=800.0)
    fluid = Fluid(_space(), d, bounds=(0, 0, width, height))
    fluid.add_box((0, height - 24 * s, width, height))
    for _ in range(300):
        fluid.step(DT)
    assert fluid.last_substeps > 1
    p = d.sound_speed**2 * (np.asarray(fluid.densities) - d.rest_density)
    y = fluid.positions[:, 1]
    depth = y - np.percentile(y, 2)
    x = fluid.positions[:, 0]
    # Away from the floor and the side walls, where the kernel support is complete.
    inner = (depth > 3 * s) & (depth < 20 * s) & (x > 3 * s) & (x < width - 3 * s)
    slope, _ = np.polyfit(depth[inner], p[inner], 1)
    residual = p[inner] - np.polyval(np.polyfit(depth[inner], p[inner], 1), depth[inner])
    assert np.std(residual) < 0.1 * np.ptp(p[inner])  # linear in depth
    assert slope == pytest.approx(factor * d.rest_density * G, rel=0.05 if form == "monaghan" else 0.075)


@pytest.mark.parametrize("solver", ["pbf", "sph", "dfsph"])
def test_free_blob_conserves_momentum_and_never_gains_energy(solver):
    """Zero gravity, no walls touched: momentum drifts < 1e-3 of Σm|v|, energy never rises.

    The blob starts on the rest lattice (no stored pressure energy) moving as a rigid body
    (translation + spin), so any rise in kinetic energy would be energy the solver made.
    """
    s = 6.0
    d = FluidDef(spacing=s, solver=solver, sound_speed=800.0)
    fluid = Fluid(_space(0.0), d, bounds=(0, 0, 2000, 2000))
    fluid.add_circle((1000, 1000), 60)
    rel = fluid.positions - np.array([1000.0, 1000.0])
    spin = 0.8  # rad/s
    v = np.array([20.0, -10.0]) + spin * np.stack((-rel[:, 1], rel[:, 0]), 1)
    fluid.add_velocity(v)
    p0 = fluid.momentum()
    scale = fluid.mass * np.abs(fluid.velocities).sum()
    energy = fluid.kinetic_energy()
    for _ in range(200):
        fluid.step(DT)
        e = fluid.kinetic_energy()
        assert e <= energy * (1 + 1e-9)
        energy = e
    assert np.abs(fluid.momentum() - p0).max() < 1e-3 * scale
    assert not fluid.wall_contacts.any()


def test_same_scene_twice_is_bit_identical():
    def run():
        space = _space()
        space.add(pymunk.Segment(space.static_body, (100, 250), (300, 330), 3))
        fluid = Fluid(space, FluidDef(), bounds=(0, 0, 400, 400))
        fluid.add_box((20, 20, 200, 200))
        for _ in range(600):
            fluid.step(DT)
        return fluid.positions.copy(), fluid.velocities.copy(), fluid.ids.copy()

    a, b = run(), run()
    for x, y in zip(a, b):
        assert x.tobytes() == y.tobytes()


@needs_numba
def test_numpy_and_numba_backends_agree():
    def run(backend):
        fluid = Fluid(_space(), FluidDef(backend=backend), bounds=(0, 0, 300, 300))
        fluid.add_box((0, 150, 150, 300))
        for _ in range(20):
            fluid.step(DT)
        order = np.argsort(fluid.ids)
        return fluid.positions[order]

    assert np.abs(run("numpy") - run("numba")).max() < 1e-6


@pytest.mark.parametrize("sigma", [0.0, 20000.0])
def test_surface_tension_rounds_a_square_blob_into_the_circle_of_equal_area(sigma):
    """Müller's colour-field surface tension (SPH): a 120 × 120 px square of water in zero gravity
    pulls into a disc of the same area, radius 120/√π ≈ 67.7 px. Without it (the control) the
    corners stay out near the square's half-diagonal, 85 px. Müller's viscosity damps the
    blob's shape oscillations (the central form leaves them ringing past the 2 s measured)."""
    d = FluidDef(solver="sph", surface_tension=sigma, sound_speed=800.0, viscosity=200.0,
                 viscosity_form="muller", backend="numpy")
    fluid = Fluid(_space(0.0), d, bounds=(0, 0, 1000, 1000))
    fluid.add_box((440, 440, 560, 560))
    for _ in range(120):
        fluid.step(DT)
    p = fluid.positions
    r = np.hypot(*(p - p.mean(axis=0)).T)
    disc = 120.0 / np.sqrt(np.pi)
    if sigma > 0:
        assert np.percentile(r, 99) == pytest.approx(disc, rel=0.05)
    else:
        assert np.percentile(r, 99) > 1.1 * disc
    assert np.all(np.isfinite(p))


@pytest.mark.parametrize("solver", ["pbf", "sph"])
@pytest.mark.parametrize("backend", BACKENDS)
def test_a_step_with_no_neighbour_pairs_works_on_every_backend(backend, solver):
    """Drops too far apart to be neighbours: the pair sums are empty. The free-fall and the
    densities (each particle alone: its self term m·W(0)) are the closed form: PBF's Wendland
    kernel (κ·4/(π h⁸)·h⁵, κ its lattice scale) for ``compute_densities`` and PBF's solve, poly6
    (4/(π h⁸)·h⁶) for ``compute_densities`` under SPH, SPH's own mass and cubic spline for SPH's
    solve. The drops are far from the bounds: no walls' density either."""
    fluid = Fluid(_space(), FluidDef(backend=backend, solver=solver), bounds=(0, 0, 800, 600))
    fluid.add_particles([[100.0, 100.0], [300.0, 100.0], [500.0, 300.0]])
    fluid.step(DT)
    assert np.allclose(fluid.velocities[:, 1], G * DT)
    if solver == "pbf":
        assert fluid.definition.pbf_kernel == "wendland"
        alone = fluid.mass * fluid._kernel.scale * 4.0 / (np.pi * fluid.h**3)
    else:
        alone = fluid.mass * 4.0 / (np.pi * fluid.h**2)
    assert np.allclose(fluid.compute_densities(), alone)
    if solver == "sph":  # the cubic spline at r = 0: 40/(7π h²)
        alone = sph.rest_mass(fluid.definition.spacing, fluid.h, 1.0) * 40.0 / (7.0 * np.pi * fluid.h**2)
    assert np.allclose(fluid.densities, alone)


def _angular_momentum(fluid):
    p = fluid.positions - fluid.positions.mean(axis=0)
    v = fluid.velocities
    return fluid.mass * float(np.sum(p[:, 0] * v[:, 1] - p[:, 1] * v[:, 0]))


def _spun_disc_kept(definition: FluidDef) -> float:
    """L(5 s)/L(0) of a disc of water 60 px across spun as a rigid body at 0.5 rad/s, in zero
    gravity and far from any wall (asserted: a wall would void the measure)."""
    fluid = Fluid(_space(0.0), definition, bounds=(0, 0, 1000, 1000))
    fluid.add_circle((500, 500), 60)
    rel = fluid.positions - fluid.positions.mean(axis=0)
    fluid.add_velocity(0.5 * np.stack((-rel[:, 1], rel[:, 0]), 1))
    start = _angular_momentum(fluid)
    for _ in range(300):
        fluid.step(DT)
    assert not fluid.wall_contacts.any()
    return _angular_momentum(fluid) / start


@pytest.mark.parametrize("form, kept", [("central", 0.98), ("muller", None)])
def test_a_spinning_sph_blob_keeps_its_angular_momentum(form, kept):
    """Zero gravity, no walls: an SPH disc of water spun as a rigid body for 5 s. Central pair
    forces (the pressure and Cleary's viscosity, the default) conserve its angular momentum to
    ≥ 0.98. The control, Müller's viscosity (pair forces along the velocity difference), brakes
    the rigid rotation: less than half is left."""
    ratio = _spun_disc_kept(FluidDef(solver="sph", viscosity_form=form))
    if kept is not None:
        assert ratio >= kept
    else:
        assert ratio < 0.5


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_spinning_pbf_blob_keeps_its_angular_momentum(backend):
    """Zero gravity, no walls: a PBF disc of water spun as a rigid body for 5 s keeps ≥ 0.99 of
    its angular momentum (density corrections along the pair axis and central XSPH have no
    torque). XSPH exchanging the whole velocity difference keeps 0.84 here."""
    assert _spun_disc_kept(FluidDef(solver="pbf", backend=backend)) >= 0.99


@pytest.mark.parametrize("backend", BACKENDS)
def test_chebyshev_acceleration_reduces_the_compression_of_a_deep_tank(backend):
    """PBF with the same 4 × 4 iterations: the Chebyshev-accelerated iterations leave a tank
    50 particles deep at most 0.75 × the mean compression of plain Jacobi (measured 0.65× at 60
    deep, 0.56× at 90), and the water still puts its weight on the floor (within 5 %)."""
    s, depth = 6.0, 50
    means, floor_push = [], []
    for rho in (0.0, 0.9):
        space = _space()
        floor = pymunk.Segment(space.static_body, (0, depth * s * 1.1), (20 * s, depth * s * 1.1), 0)
        floor.friction = 0.0
        space.add(floor)
        fluid = Fluid(space, FluidDef(chebyshev=rho, backend=backend), bounds=(0, 0, 20 * s, depth * s * 1.1))
        fluid.add_box((0, depth * s * 0.1, 20 * s, depth * s * 1.1))
        pushes = []
        for frame in range(180):
            fluid.step(DT)
            if frame >= 120:
                pushes.append(fluid.contacts.impulse_of(floor)[1] / DT)
        compression = np.maximum(fluid.compute_densities() / fluid.definition.rest_density - 1.0, 0.0)
        means.append(compression.mean())
        floor_push.append(np.mean(pushes) / (fluid.count * fluid.mass * G))
    assert means[1] <= 0.75 * means[0]
    assert floor_push[1] == pytest.approx(1.0, abs=0.05)
