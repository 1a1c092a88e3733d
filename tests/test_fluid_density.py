"""Kinds of different density (``FluidKind.density``) against independent numbers.

Buoyancy (a light layer rises above water, a heavy blob sinks to the floor), Archimedes in a light
fluid (a body in oil floats at the draft the oil's own density gives), conservation of the mass-weighted momentum Σ m_i v_i and of kinetic
energy in free flight, confinement with a control that leaks, and the unchanged equal-mass path.
"""

import numpy as np
import pymunk
import pytest

from liquidplay import Fluid, FluidDef, FluidKind
from liquidplay.world import World
from tests.conftest import needs_numba

DT = 1 / 60
SPACING = 6.0
BACKENDS = ["numpy", pytest.param("numba", marks=needs_numba)]
WATER, OIL, HEAVY = FluidKind("water"), FluidKind("oil", density=0.8), FluidKind("heavy", density=1.5)


def _lattice(x0, y0, x1, y1):
    """Rest-lattice points (the fill's own spacing) of the box, as an (n, 2) array."""
    return np.array([(x, y) for y in np.arange(y0, y1 + 1e-9, SPACING) for x in np.arange(x0, x1 + 1e-9, SPACING)])


def _tank(backend, kinds=(WATER, OIL, HEAVY), width=240.0, height=200.0, solver="pbf", gravity=(0, 980)):
    space = pymunk.Space()
    space.gravity = gravity
    fluid = Fluid(space, FluidDef(spacing=SPACING, kinds=kinds, backend=backend, solver=solver,
                                  bounds=(0, 0, width, height)))
    return space, fluid


def _interface(fluid, light, heavy, x_lo, x_hi):
    """The height (y) that best splits the particles of the strip x_lo..x_hi into ``light`` above
    and ``heavy`` below (most particles on their own side), and how many are on the wrong side."""
    p, k = fluid.positions, fluid.kinds
    sel = (p[:, 0] >= x_lo) & (p[:, 0] < x_hi) & ((k == light) | (k == heavy))
    y, up = p[sel, 1], k[sel] == light
    order = np.argsort(y)
    up = up[order]
    # Splitting after the m-th highest particle: light ones above plus heavy ones below.
    right = np.concatenate(([0], np.cumsum(up))) + np.concatenate(([0], np.cumsum((~up)[::-1])))[::-1]
    m = int(np.argmax(right))
    ys = y[order]
    level = ys[m - 1] if m == len(ys) else (ys[m] if m == 0 else 0.5 * (ys[m - 1] + ys[m]))
    return float(level), int(len(ys) - right[m])


SLAB_W, SLAB_H = 180.0, 150.0


def _slab(backend, slab_kind=FluidKind("oil", density=0.8)):
    """A tank 16 rows deep of water with a slab 7 rows thick of ``slab_kind`` under its top 5
    rows, clear of the side walls by 4 spacings."""
    space, fluid = _tank(backend, kinds=(WATER, slab_kind), width=SLAB_W, height=SLAB_H)
    pts = _lattice(3, 60, SLAB_W - 3, SLAB_H - 3)
    slab = (pts[:, 1] > 88) & (pts[:, 1] < 130) & (pts[:, 0] > 24) & (pts[:, 0] < SLAB_W - 24)
    fluid.add_particles(pts[~slab], kind=0)
    fluid.add_particles(pts[slab], kind=1)
    return fluid


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_submerged_oil_slab_rises_into_a_flat_layer_on_top_of_the_water(backend):
    fluid = _slab(backend)
    columns = np.arange(18.0, SLAB_W - 18.0 - 23.0, 24.0)  # four spacings wide, off the side walls
    levels = []
    for frame in range(900):
        fluid.step(DT)
        if frame >= 600 and frame % 10 == 0:
            levels.append([_interface(fluid, 1, 0, x, x + 4 * SPACING)[0] for x in columns])
    y, k = fluid.positions[:, 1], fluid.kinds
    assert y[k == 1].mean() < y[k == 0].mean() - 30.0  # the order flipped: oil on top
    # The interface, column by column over the last 5 s, is flat within one spacing (measured
    # 3.4-3.5 px on both backends) ...
    level = np.mean(levels, axis=0)
    assert np.ptp(level) <= SPACING
    # ... and at most 10 % of the oil is left below it: single particles that a packing of water
    # locks in (a one-particle bubble's buoyancy, 0.2 m g, is less than it takes to squeeze past
    # its neighbours at depth; measured 3-9 of 154).
    wrong = sum(_interface(fluid, 1, 0, x, x + 4 * SPACING)[1] for x in columns)
    assert wrong <= 0.1 * np.count_nonzero(k == 1)
    # The layer lies on the water: the oil's top is at the free surface, not under water.
    assert np.quantile(y[k == 1], 0.02) < np.quantile(y[k == 0], 0.02)


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_heavy_blob_sinks_through_water_to_the_floor(backend):
    space, fluid = _tank(backend, kinds=(WATER, HEAVY), width=SLAB_W, height=SLAB_H)
    pts = _lattice(3, 60, SLAB_W - 3, SLAB_H - 3)
    blob = np.hypot(pts[:, 0] - 90, pts[:, 1] - 85) < 20
    fluid.add_particles(pts[~blob], kind=0)
    fluid.add_particles(pts[blob], kind=1)
    for _ in range(300):
        fluid.step(DT)
    y, k = fluid.positions[:, 1], fluid.kinds
    # From 85 it fell through the water to the floor (147 is a particle on it) ...
    assert y[k == 1].mean() > 125.0
    # ... and lies under the water: above it only water.
    assert np.quantile(y[k == 1], 0.9) > np.quantile(y[k == 0], 0.5)


def test_without_the_density_ratio_the_slab_stays_where_it_was():
    # The control: the same slab of water's twin (density 1) goes nowhere.
    fluid = _slab("auto", FluidKind("twin"))
    for _ in range(300):
        fluid.step(DT)
    y, k = fluid.positions[:, 1], fluid.kinds
    assert abs(y[k == 1].mean() - 109.0) < 6.0


TANK_W, TANK_H, OIL_D = 220.0, 160.0, 72.0
BOX_W, BOX_H = 72.0, 36.0


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_body_floats_in_oil_at_the_draft_of_the_oils_own_density(backend):
    """Archimedes in a light fluid: a box of density 0.6 ρ0 in oil of 0.8 ρ0 sinks to the depth
    whose oil weighs what it does, draft = (0.6/0.8) H = 27 px. Bodies must feel each particle's
    own mass: counted as water's, the oil would hold it at 0.6 H = 21.6 px."""
    space, fluid = _tank(backend, kinds=(WATER, OIL), width=TANK_W, height=TANK_H)
    sb = space.static_body
    space.add(pymunk.Segment(sb, (0, TANK_H), (TANK_W, TANK_H), 0.0),
              pymunk.Segment(sb, (0, -200), (0, TANK_H), 0.0),
              pymunk.Segment(sb, (TANK_W, -200), (TANK_W, TANK_H), 0.0))
    surface = TANK_H - OIL_D
    draft = 0.6 / OIL.density * BOX_H
    body = pymunk.Body()
    # Dropped from 6 px above its draft (a start below it would trap oil on its top).
    body.position = (TANK_W / 2, surface + draft - BOX_H / 2 - 6.0)
    shape = pymunk.Poly.create_box(body, (BOX_W, BOX_H))
    shape.density = 0.6 * fluid.definition.rest_density
    shape.friction = 0.5
    space.add(body, shape)
    fluid.add_box((0, surface, TANK_W, TANK_H), kind=1)
    world = World(space, fluid)
    drafts = []
    for frame in range(300):
        world.step(DT)
        if frame >= 200:
            # The free surface far from the body: the median top particle of the end strips, plus a radius.
            p = fluid.positions
            far = p[(p[:, 0] < 45) | (p[:, 0] > TANK_W - 45)]
            top = np.sort(far[:, 1])[10] - fluid.radius
            drafts.append(body.position.y + BOX_H / 2 - top)
    # Measured 25.7 (numpy) and 25.5 px (numba; 25.8 and 25.3 before the polygon faces' rows): within
    # 6 %, as water's own floating test.
    assert float(np.mean(drafts)) == pytest.approx(draft, rel=0.12)


LAYERS_W, LAYERS_H, WATER_D, OIL_T = 240.0, 180.0, 72.0, 48.0


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_body_floats_in_water_under_oil_at_the_two_layer_archimedes_depth(backend):
    """Archimedes with two layers: a box of 0.9 ρ0 released with its bottom on the interface of
    water under oil (0.8) sinks until the water and the oil it displaces weigh what it does, its
    bottom (0.9 − 0.8)/(1 − 0.8) · H = 18 px below the interface. Light particles that crept down
    its sides would hold it deeper: without the bodies' rows in the density it sinks to 35 px."""
    space, fluid = _tank(backend, kinds=(WATER, OIL), width=LAYERS_W, height=LAYERS_H)
    interface0 = LAYERS_H - WATER_D
    body = pymunk.Body()
    body.position = (LAYERS_W / 2, interface0 - BOX_H / 2)
    shape = pymunk.Poly.create_box(body, (BOX_W, BOX_H))
    shape.density = 0.9 * fluid.definition.rest_density
    shape.friction = 0.5
    space.add(body, shape)
    fluid.add_box((0, interface0, LAYERS_W, LAYERS_H), kind=0)
    fluid.add_box((0, interface0 - OIL_T, LAYERS_W, interface0), kind=1)
    world = World(space, fluid)
    depths = []
    for frame in range(240):
        world.step(DT)
        if frame >= 150:  # it takes ~2.5 s to sink its 18 px through the water
            # The interface far from the body: the mean split of the two end strips, 34 px clear of it.
            level = 0.5 * (_interface(fluid, 1, 0, 0, 50)[0] + _interface(fluid, 1, 0, LAYERS_W - 50, LAYERS_W)[0])
            depths.append(body.position.y + BOX_H / 2 - level)
    draft = (0.9 - OIL.density) / (1.0 - OIL.density) * BOX_H
    # Measured 17.0 (numba) and 15.4 px (numpy); 18.1 and 17.8 with a polygon's rows flat at the
    # nearest point (not ending at its corners); without the bodies' rows 37.9 and 36.9 px.
    # The target is one spacing.
    assert float(np.mean(depths)) == pytest.approx(draft, abs=SPACING)


def _add_three_densities(fluid, pts, seed, speed):
    """Particles at ``pts``, each of water, oil or the heavy kind at random, with random
    velocities of rms ``speed`` (px/s) per axis."""
    rng = np.random.default_rng(seed)
    kinds = rng.integers(0, 3, len(pts))
    for kind in range(3):
        pick = kinds == kind
        fluid.add_particles(pts[pick], rng.normal(0, speed, (pick.sum(), 2)), kind=kind)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("solver", ["pbf", "sph"])
def test_mixed_densities_in_free_flight_conserve_momentum_and_never_gain_energy(backend, solver):
    # No gravity, no wall within reach: a blob of three densities on the rest lattice with
    # random velocities. Pair corrections and forces are equal and opposite in m_i Δv_i.
    space, fluid = _tank(backend, width=2000.0, height=2000.0, solver=solver, gravity=(0, 0))
    _add_three_densities(fluid, _lattice(900, 900, 1000, 1000), seed=3, speed=40.0)
    p0 = fluid.momentum()
    masses = fluid.masses
    assert set(np.round(masses / fluid.mass, 12)) == {0.8, 1.0, 1.5}
    assert np.allclose(p0, (masses[:, None] * fluid.velocities).sum(axis=0))
    energy = [fluid.kinetic_energy()]
    for _ in range(60):
        fluid.step(DT)
        energy.append(fluid.kinetic_energy())
    scale = float(np.abs(masses[:, None] * fluid.velocities).sum())
    assert np.abs(fluid.momentum() - p0).max() <= 1e-9 * scale
    assert np.all(np.diff(energy) <= 1e-9 * energy[0])


PAIR_PASSES = {
    # pass: (what both kinds carry, FluidDef settings, the largest kinetic-energy rise a frame may
    # show, a fraction of the start's; None: the pass is not dissipative)
    "tension": ({"tension": 1e6}, {}, None),
    "viscosity": ({"viscosity": 2000.0}, {}, 1e-9),
    "velocity_iterations": ({}, {"velocity_iterations": 2}, 1e-9),
    # The grain contacts may part a pair ``granular.SLACK`` of a diameter further than it started
    # (measured here: one frame of +1.8e-9, none with the slack at 0).
    "grains": ({"grain_friction": 1.0}, {}, 1e-8),
}


def _colliding_blocks(backend, own: dict, settings: dict):
    """The fluid after 90 frames of the two mixed blocks' collision, its kinetic energy at each
    frame and its momentum at the start."""
    kinds = (FluidKind("oil", density=0.8, **own), FluidKind("heavy", density=2.0, **own))
    fluid = Fluid(pymunk.Space(), FluidDef(kinds=kinds, backend=backend, bounds=(0, 0, 2000, 2000), **settings))
    fluid.add_box((900, 950, 960, 1010), velocity=(150, 0))
    fluid.add_box((1000, 965, 1060, 1025), velocity=(-150, 20))
    rng = np.random.default_rng(5)
    fluid.add_velocity(rng.normal(0, 30, (fluid.count, 2)))
    fluid.set_kinds(np.flatnonzero(rng.random(fluid.count) < 0.5), 1)
    assert set(np.round(fluid.masses / fluid.mass, 12)) == {0.8, 2.0}
    p0 = fluid.momentum()
    energy = [fluid.kinetic_energy()]
    for _ in range(90):
        fluid.step(DT)
        energy.append(fluid.kinetic_energy())
    return fluid, energy, p0


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("pass_name", sorted(PAIR_PASSES))
def test_each_pair_pass_with_oil_and_a_heavy_kind_conserves_momentum_in_free_flight(backend, pass_name):
    """Two blocks of oil (0.8) and a heavy kind (2.0) mixed at random collide with random
    velocities, no gravity and no wall within reach, with one pair pass acting between them: its
    exchanges are split by inverse mass, so Σ m_i v_i is kept to 1e-9 and (a dissipative pass)
    the kinetic energy never rises. The equal-mass exchanges these passes had lost 2–30 % of the
    momentum's scale here."""
    own, settings, rise = PAIR_PASSES[pass_name]
    fluid, energy, p0 = _colliding_blocks(backend, own, settings)
    scale = float(np.abs(fluid.masses[:, None] * fluid.velocities).sum())
    assert np.abs(fluid.momentum() - p0).max() <= 1e-9 * scale
    _, without, _ = _colliding_blocks(backend, {}, {})
    assert abs(energy[-1] - without[-1]) > 0.02 * energy[0]  # the pass acted: the blocks end otherwise
    if rise is not None:
        assert np.diff(energy).max() <= rise * energy[0]


def _box_of_segments(with_walls, backend):
    space, fluid = _tank(backend, width=400.0, height=400.0)
    if with_walls:
        sb = space.static_body
        r = 0.5 * fluid.radius
        corners = [(100, 100), (300, 100), (300, 300), (100, 300)]
        space.add(*(pymunk.Segment(sb, a, b, r) for a, b in zip(corners, corners[1:] + corners[:1])))
    _add_three_densities(fluid, _lattice(110, 200, 290, 290), seed=7, speed=600.0)
    for _ in range(90):
        fluid.step(DT)
    p = fluid.positions
    return int(np.count_nonzero((p[:, 0] < 100) | (p[:, 0] > 300) | (p[:, 1] < 100) | (p[:, 1] > 300)))


@pytest.mark.parametrize("backend", BACKENDS)
def test_no_particle_of_any_density_leaks_from_a_closed_box_and_the_open_control_leaks(backend):
    assert _box_of_segments(True, backend) == 0
    assert _box_of_segments(False, backend) > 50


def test_kinds_outside_the_stable_density_range_are_refused_with_the_range():
    for bad in (0.2, 4.5, -1.0, float("nan")):
        with pytest.raises(ValueError, match=r"density"):
            FluidKind("oil", density=bad)
    with pytest.raises(ValueError, match="dfsph"):
        FluidDef(solver="dfsph", kinds=(WATER, OIL))


def test_a_kind_of_density_one_takes_the_equal_mass_path():
    # Every kind at 1: no mass ratios at all (the passes run their equal-mass arithmetic).
    space, fluid = _tank("auto", kinds=(WATER, FluidKind("twin", density=1.0)))
    assert fluid._density_ratio is None and fluid._inverse_masses() is None
    fluid.add_box((10, 150, 100, 190))
    assert np.all(fluid.masses == fluid.mass)


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_declared_but_unused_density_changes_nothing_until_a_particle_has_it(backend):
    scenes = []
    for kinds in ((WATER,), (WATER, OIL, HEAVY)):
        space, fluid = _tank(backend, kinds=kinds)
        fluid.add_box((3, 100, 120, 197), velocity=(150, 0))
        for _ in range(30):
            fluid.step(DT)
        scenes.append(fluid)
    plain, declared = scenes
    assert plain.positions.tobytes() == declared.positions.tobytes()
    assert plain.velocities.tobytes() == declared.velocities.tobytes()
    # The first particle of oil switches the mass-weighted passes on.
    declared.set_kinds(np.arange(10), 1)
    declared.step(DT)
    plain.step(DT)
    assert declared._weighted and plain.positions.tobytes() != declared.positions.tobytes()


def _rows_level() -> dict:
    import json
    from pathlib import Path

    return json.loads((Path(__file__).parent / "data" / "rows_level.json").read_text("utf-8"))


def test_a_level_gives_a_kind_its_density_and_the_scene_its_particle_masses():
    from liquidplay.build import build_scene
    from liquidplay.level import parse_level

    data = _rows_level()
    data["fluids"] = [{"name": "oil", "color": [40, 34, 24], "density": 0.8}]
    level = parse_level(data)
    assert level.fluid("oil").density == 0.8 and level.fluid("water").density == 1.0
    kinds = {k.name: k for k in build_scene(level, backend="numpy").fluid.definition.kinds}
    assert kinds["oil"].density == 0.8 and kinds["water"].density == 1.0


@pytest.mark.parametrize("value", [0.2, 5, -1, "heavy", True])
def test_a_level_with_a_density_outside_the_stable_range_is_refused_with_its_path_and_range(value):
    from liquidplay.level import LevelError, parse_level

    data = _rows_level()
    data["fluids"] = [{"name": "water"}, {"name": "oil", "density": value}]
    with pytest.raises(LevelError, match=r"fluids\[1\]\.density.*\[0\.25, 4\]"):
        parse_level(data)
