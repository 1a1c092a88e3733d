"""Particles against the static shapes of the user's Space: confinement, push-out, friction."""

import math

import numpy as np
import pymunk
import pytest

from liquidplay import Fluid, FluidDef
from liquidplay.fluid.backend import get_backend
from liquidplay.fluid.fluid import FAST
from liquidplay.fluid.sources import SpoutDef
from tests.conftest import needs_numba

DT = 1 / 60


def _fire_at_wall(with_wall: bool, thickness_in_radii: float = 1.0, angle_deg: float = 0.0):
    space = pymunk.Space()
    space.gravity = (0, 0)
    d = FluidDef(spacing=6.0)
    fluid = Fluid(space, d, bounds=(0, 0, 400, 2600))
    wall_x = 200.0
    if with_wall:
        # A wall one particle radius thick: a segment whose radius is half a particle radius.
        space.add(pymunk.Segment(space.static_body, (wall_x, -50), (wall_x, 2650),
                                 0.5 * thickness_in_radii * fluid.radius))
    # 100 particles, far enough apart not to interact, at sub-pixel start offsets.
    k = np.arange(100)
    start = np.stack((wall_x - 40.0 - 0.0137 * k, 300.0 + 20.0 * k), 1)
    a = np.radians(angle_deg)
    # Far above the speed cap: the fluid clamps it to its maximum.
    v = 1e6 * np.array([np.cos(a), np.sin(a)])
    fluid.add_particles(start, np.broadcast_to(v, start.shape))
    for _ in range(30):
        fluid.step(DT)
    return fluid, wall_x


@pytest.mark.parametrize("angle", [0.0, 30.0, -45.0])
def test_fast_particles_never_pass_a_thin_wall_and_all_pass_without_it(angle):
    fluid, wall_x = _fire_at_wall(True, angle_deg=angle)
    assert np.sum(fluid.positions[:, 0] > wall_x) == 0
    control, _ = _fire_at_wall(False, angle_deg=angle)
    assert np.sum(control.positions[:, 0] > wall_x) == control.count == 100


def test_fired_particles_move_at_the_speed_cap_of_half_a_kernel_per_substep():
    fluid = Fluid(pymunk.Space(), FluidDef(spacing=6.0), bounds=(0, 0, 4000, 400))
    fluid.add_particles([(10.0, 200.0)], [(1e6, 0.0)])
    fluid.step(DT)
    cap = 0.5 * fluid.h * fluid.definition.substeps / DT
    assert np.hypot(*fluid.velocities[0]) == pytest.approx(cap, rel=1e-9)
    assert fluid.positions[0, 0] == pytest.approx(10.0 + cap * DT, rel=1e-9)


def _scene_with_shapes():
    space = pymunk.Space()
    space.gravity = (0, 980)
    body = space.static_body
    shapes = [
        pymunk.Segment(body, (40, 300), (260, 380), 2.0),
        pymunk.Segment(body, (360, 420), (560, 330), 0.0),
        pymunk.Circle(body, 30, offset=(300, 250)),
        pymunk.Poly(body, [(420, 180), (520, 200), (500, 260), (400, 240)], radius=3.0),
        pymunk.Poly.create_box_bb(body, pymunk.BB(100, 480, 500, 500), radius=1.0),
    ]
    for s in shapes:
        s.friction = 0.5
    space.add(*shapes)
    return space, shapes


def test_no_particle_ends_a_frame_inside_a_segment_circle_or_poly():
    space, shapes = _scene_with_shapes()
    fluid = Fluid(space, FluidDef(), bounds=(0, 0, 600, 600))
    spout = fluid.add_spout(SpoutDef(position=(300, 20), angle=math.pi / 2, speed=600, rate=600, spread=math.radians(60), width=400))
    worst = np.inf
    for frame in range(150):
        fluid.step(DT)
        if frame % 10 == 9:
            # pymunk's own point queries are the independent reference here.
            for p in fluid.positions:
                for s in shapes:
                    worst = min(worst, s.point_query(tuple(p)).distance)
    assert spout.emitted > 500
    # The walls hold a particle's centre ``wall_radius`` off (the radius less WALL_INSET with the
    # walls' density, the default), never closer.
    assert worst >= fluid.wall_radius - 1e-6
    assert fluid.wall_radius >= 0.5 * fluid.radius


def test_fills_skip_points_inside_walls():
    space, shapes = _scene_with_shapes()
    fluid = Fluid(space, FluidDef(), bounds=(0, 0, 600, 600))
    fluid.add_box((0, 150, 600, 520))
    for p in fluid.positions:
        for s in shapes:
            assert s.point_query(tuple(p)).distance >= fluid.radius - 1e-6


def _pool_and_fill(doubled_by_hand: bool):
    """A settled pool 300 px wide and 100 deep, then a box 180 × 100 px filled over it, its
    lower half in the water (``add_box``), or the same lattice points added as they are
    (``add_particles``, which takes positions as given). Returns how many particles the fill
    added and the fastest water over the next second (px/s)."""
    space = pymunk.Space()
    space.gravity = (0, 980)
    fluid = Fluid(space, FluidDef(), bounds=(0, 0, 300, 300))
    fluid.add_box((0, 200, 300, 300))
    for _ in range(60):
        fluid.step(DT)
    box = (60, 150, 240, 250)
    added = len(fluid.add_particles(fluid._lattice(*box, "test")) if doubled_by_hand else fluid.add_box(box))
    fastest = 0.0
    for _ in range(60):
        fluid.step(DT)
        fastest = max(fastest, float(np.abs(fluid.velocities).max()))
    return added, fastest


def test_a_fill_over_water_merges_into_it_instead_of_packing_it_twice():
    """The fill adds only the part of the box above the water (about 180 × 50 px of lattice:
    250–300 particles), which falls ~50 px into the pool: nothing moves much faster than that
    fall, √(2g·50 px) = 313 px/s. The same points added by hand double the water's density in
    the overlap, and the step throws it apart at thousands of px/s."""
    added, fastest = _pool_and_fill(False)
    assert 200 < added < 350
    assert fastest < 2 * math.sqrt(2 * 980 * 50)
    doubled, thrown = _pool_and_fill(True)
    assert doubled > 450 and thrown > 1500
    space = pymunk.Space()
    fluid = Fluid(space, FluidDef(), bounds=(0, 0, 300, 300))
    assert len(fluid.add_box((0, 200, 300, 300))) > 0 and len(fluid.add_box((0, 200, 300, 300))) == 0


def test_wall_friction_slows_particles_sliding_on_a_floor():
    def slide(friction):
        space = pymunk.Space()
        space.gravity = (0, 980)
        floor = pymunk.Segment(space.static_body, (-10, 300), (5000, 300), 0)
        floor.friction = friction
        space.add(floor)
        fluid = Fluid(space, FluidDef(), bounds=(0, 0, 5000, 400))
        fluid.add_particles([(50, 300 - fluid.radius)], [(400, 0)])
        for _ in range(60):
            fluid.step(DT)
        return fluid.positions[0, 0]

    # Coulomb: on a frictionless floor the particle keeps its speed; with μ = 0.5 it decelerates
    # at μg, stopping after v²/(2μg) ≈ 163 px.
    assert slide(0.0) == pytest.approx(50 + 400 * 60 * DT, rel=0.02)
    assert slide(0.5) == pytest.approx(50 + 400**2 / (2 * 0.5 * 980), rel=0.1)


def test_spout_emits_at_its_rate_and_drain_counts_by_kind():
    space = pymunk.Space()
    space.gravity = (0, 980)
    kinds = (FluidDef().kinds[0], type(FluidDef().kinds[0])("poison"))
    fluid = Fluid(space, FluidDef(kinds=kinds), bounds=(0, 0, 400, 400))
    fluid.add_spout(SpoutDef(position=(100, 50), rate=60, speed=100, kind=0))
    fluid.add_spout(SpoutDef(position=(300, 50), rate=30, speed=100, kind=1, count=20))
    drain = fluid.add_drain((0, 350, 400, 400))
    for _ in range(120):
        fluid.step(DT)
    assert fluid.emitted.tolist() == [120, 20]
    assert drain.counts[0] > 50 and drain.counts[1] == 20
    # Conservation of particles: present = emitted − drained.
    assert fluid.count == fluid.emitted.sum() - drain.total


def test_a_spouts_particles_leave_at_its_speed_within_its_cone_and_width():
    """What a ``SpoutDef`` says: each particle leaves at ``speed`` along ``angle`` ± ``spread``/2
    (the jitter filling the cone), from the middles of the nozzle's slots a spacing wide (its edge
    slots' within half a spacing of ``width``/2), moved on by at
    most a frame's and a row's travel (a row of the jet may be split between two frames)."""
    fluid = Fluid(pymunk.Space(), FluidDef(), bounds=(0, 0, 2000, 2000))
    d = SpoutDef(position=(1000.0, 1000.0), angle=0.6, speed=300.0, rate=600.0, spread=0.4, width=12.0)
    spout = fluid.add_spout(d)
    rng = np.random.default_rng(2)
    for _ in range(30):
        spout.emit(fluid, DT, rng)
    assert fluid.count == 300
    v = fluid.velocities
    np.testing.assert_allclose(np.hypot(v[:, 0], v[:, 1]), d.speed, rtol=1e-12)
    off = np.arctan2(v[:, 1], v[:, 0]) - d.angle
    assert np.abs(off).max() <= d.spread / 2 and np.abs(off).max() > 0.45 * d.spread
    rel = fluid.positions - d.position
    axis = np.array([math.cos(d.angle), math.sin(d.angle)])
    across = rel @ np.array([-axis[1], axis[0]])
    # Each has flown up to a frame's travel along its own direction: up to speed·dt·sin(spread/2) across.
    edge = d.width / 2 - FluidDef().spacing / 2  # the middle of an edge slot
    assert np.abs(across).max() <= edge + d.speed * DT * math.sin(d.spread / 2)
    assert np.abs(across).max() > 0.9 * edge
    along = rel @ axis
    row = round(d.width / FluidDef().spacing) / d.rate  # s between rows
    assert along.min() > 0 and along.max() <= d.speed * (DT + row) + 1e-9


@pytest.mark.parametrize("solver", ["pbf", "sph"])
def test_a_spout_whose_rate_matches_its_width_and_speed_pours_a_jet_that_keeps_its_speed(solver):
    """Free flight (no gravity): a jet 36 px wide at 600 px/s and 600 particles/s leaves on the
    rest lattice (rows of six slots a spacing apart, a spacing behind each other), so nothing in it
    pushes: after 30 frames of pouring every particle still moves at the spout's speed within 1 %
    and none has come back behind the nozzle. Placed at random across the nozzle and at random
    times in the frame, the same jet's pairs would come far closer than a spacing and the solve
    would throw them apart (up to 1,450 px/s within four frames)."""
    fluid = Fluid(pymunk.Space(), FluidDef(solver=solver), bounds=(0, 0, 800, 2000))
    fluid.add_spout(SpoutDef(position=(400.0, 50.0), angle=math.pi / 2, speed=600.0, rate=600.0, spread=0.0,
                             width=36.0))
    for _ in range(30):
        fluid.step(DT)
    assert fluid.count == 300
    speed = np.hypot(*fluid.velocities.T)
    assert np.abs(speed / 600.0 - 1).max() <= 0.01
    assert fluid.positions[:, 1].min() >= 50.0


@needs_numba
def test_compiled_and_numpy_wall_projection_agree():
    def run(backend):
        space, _ = _scene_with_shapes()
        fluid = Fluid(space, FluidDef(backend=backend), bounds=(0, 0, 600, 600))
        fluid.add_box((100, 100, 500, 240))
        for _ in range(20):
            fluid.step(DT)
        return fluid.positions[np.argsort(fluid.ids)]

    assert np.abs(run("numpy") - run("numba")).max() < 1e-6


def test_fill_exclude_drops_points_deep_inside_a_solid_region():
    # A region far from any wall outline (a terrain cell's interior) is refused only by exclude.
    fluid = Fluid(pymunk.Space(), FluidDef(), bounds=(0, 0, 300, 300))
    ids = fluid.add_box((0, 0, 120, 60), exclude=lambda p: p[:, 0] < 60)
    assert len(ids) == fluid.count == 10 * 10
    assert fluid.positions[:, 0].min() > 60


def test_compiled_wall_projection_agrees_with_the_numpy_reference():
    """The one-call compiled projection (grid candidates, two passes, averaged corners) moves
    particles exactly as the numpy path does, with the same contacts."""
    pytest.importorskip("numba", reason="compares the compiled loops with the numpy reference: numba is not installed")
    from liquidplay.fluid.boundary import Colliders

    rng = np.random.default_rng(0)
    space = pymunk.Space()
    shapes = []
    for _ in range(60):
        a = rng.uniform(0, 300, 2)
        b = a + rng.uniform(-30, 30, 2)
        shapes.append(pymunk.Segment(space.static_body, tuple(a), tuple(b), float(rng.uniform(0, 2))))
    for _ in range(10):
        c = rng.uniform(0, 300, 2)
        corners = [(-8, -5), (8, -5), (8, 5), (-8, 5)]
        shapes.append(pymunk.Poly(space.static_body, [tuple(c + v) for v in corners], radius=1.0))
    shapes.append(pymunk.Circle(space.static_body, 12.0, (150, 150)))
    space.add(*shapes)
    start = rng.uniform(0, 300, 4000) + 1j * rng.uniform(0, 300, 4000)
    moved = start + rng.normal(0, 3, 4000) + 1j * rng.normal(0, 3, 4000)
    results = []
    for backend in ("numba", "numpy"):
        colliders = Colliders.from_shapes(shapes, margin=9.0)
        colliders.backend = get_backend(backend)
        z = moved.copy()
        c = colliders.project(z, start, 3.0)
        results.append((z, c))
    (za, ca), (zb, cb) = results
    assert len(ca.particles) > 500
    np.testing.assert_allclose(za, zb, rtol=0, atol=1e-9)
    key = lambda c: sorted(zip(c.particles.tolist(), c.collider.tolist()))
    assert key(ca) == key(cb)


def _segment_tank(on_bounds: bool, width: float, depth: float, **fluid_fields):
    """A tank of frictionless segments filled ``depth`` deep, lying on the world bounds or 30 px
    inside them; returns (fluid, floor segment, g)."""
    g = 980.0
    inset = 0.0 if on_bounds else 30.0
    space = pymunk.Space()
    space.gravity = (0, g)
    x0, x1, floor_y = inset, inset + width, 1.5 * depth
    floor = pymunk.Segment(space.static_body, (x0, floor_y), (x1, floor_y), 0)
    sides = [pymunk.Segment(space.static_body, (x, 0), (x, floor_y), 0) for x in (x0, x1)]
    for seg in (floor, *sides):
        seg.friction = 0.0
    space.add(floor, *sides)
    fluid = Fluid(space, FluidDef(**fluid_fields), bounds=(0, 0, x1 + inset, floor_y + inset))
    fluid.add_box((x0, floor_y - depth, x1, floor_y))
    return fluid, floor, g


@pytest.mark.parametrize("on_bounds, each", [(True, False), (False, False), (False, True), (True, "density"),
                                             (False, "density")],
                         ids=["segments-on-bounds", "segments-inside", "segments-inside-walls-each-iteration",
                              "segments-on-bounds-wall-density", "segments-inside-wall-density"])
def test_a_tank_floor_carries_the_weight_of_the_water_wherever_its_segments_lie(on_bounds, each):
    """Newton: water at rest in a tank of frictionless segments puts its whole weight on the
    floor segment (ρ0·g·d per unit width), whether the segments lie exactly on the world bounds
    or inside them. (The bounds are a wall too, but where a segment lies on a bound the segment
    is the wall that must report the force.) Projecting the walls after every iteration credits
    each push once, though the Chebyshev step extrapolates from the projected positions; with the
    walls' density the floor holds the water up through the density constraint and is credited
    its share of every step."""
    s, dt = 6.0, 1 / 60
    fields = dict(walls_each_iteration=True, wall_density=True) if each == "density" else dict(walls_each_iteration=each)
    fluid, floor, g = _segment_tank(on_bounds, 20 * s, 24 * s, **fields)
    pushes = []
    for frame in range(240):
        fluid.step(dt)
        if frame >= 120:
            pushes.append(fluid.contacts.impulse_of(floor)[1] / dt)
    weight = fluid.count * fluid.mass * g
    assert np.mean(pushes) == pytest.approx(weight, rel=0.05)


def test_walls_each_iteration_settles_water_on_segments_inside_as_on_the_bounds():
    """Where the tank's segments lie must not change how the water packs. Without the walls'
    density (``FluidDef.fast()``), projected after the last iteration only, the floor row is
    pushed into the floor by it and put back by the projection, and the corners pack far tighter;
    with the walls projected after every iteration the most compressed particle of a tank whose
    segments lie inside the bounds is within a percent of the tank on the bounds (the bounds are
    enforced inside every iteration). With the walls' density (the default) the segments carry
    the rows behind them as the bounds do, and the two tanks agree within a percent without it."""
    s, dt = 6.0, 1 / 60

    def max_compression(on_bounds, each, **fields):
        fluid, _, _ = _segment_tank(on_bounds, 20 * s, 45 * s, walls_each_iteration=each, **fields)
        for _ in range(240):
            fluid.step(dt)
        return float(np.max(fluid.compute_densities()) / fluid.definition.rest_density - 1.0)

    on_bounds = max_compression(True, False, **FAST)
    inside_each = max_compression(False, True, **FAST)
    inside_last = max_compression(False, False, **FAST)
    assert inside_each == pytest.approx(on_bounds, abs=0.01)
    assert inside_last > on_bounds + 0.02
    assert max_compression(False, False) == pytest.approx(max_compression(True, False), abs=0.01)


def test_sph_particles_in_a_corner_move_no_faster_than_the_water_around_them():
    """A still SPH pool in a square tank of frictionless segments lying inside the world: where
    floor and wall meet, no particle may race (a particle wedged in the corner used to keep its
    speed into the second wall and reach the speed cap, ~2,500 px/s, doubling the substeps)."""
    s, g, dt = 6.0, 980.0, 1 / 60
    space = pymunk.Space()
    space.gravity = (0, g)
    x0, x1, floor_y = 30.0, 30.0 + 40 * s, 30.0 + 30 * s
    for a, b in (((x0, floor_y), (x1, floor_y)), ((x0, 0), (x0, floor_y)), ((x1, 0), (x1, floor_y))):
        seg = pymunk.Segment(space.static_body, a, b, 0)
        seg.friction = 0.0
        space.add(seg)
    fluid = Fluid(space, FluidDef(solver="sph"), bounds=(0, 0, x1 + 30, floor_y + 30))
    fluid.add_box((x0, floor_y - 20 * s, x1, floor_y))
    fastest = 0.0
    for frame in range(150):
        fluid.step(dt)
        if frame >= 60:
            p, v = fluid.positions, fluid.velocities
            near = np.minimum(np.hypot(p[:, 0] - x0, p[:, 1] - floor_y),
                              np.hypot(p[:, 0] - x1, p[:, 1] - floor_y)) < 2 * s
            fastest = max(fastest, float(np.hypot(*v[near].T).max(initial=0.0)))
    assert fastest < 60.0  # the settling pool moves at a few px/s; the cap is ~2,500


def _collider_arrays(c):
    return (c.verts, c.vertex_counts, c.radii, c.edge_a, c.edge_b, c.edge_n, c.edge_len, c.solid, *c._box)


def test_colliders_patched_after_a_terrain_change_equal_a_full_rebuild():
    """Rebuilding the walls from the previous colliders (rows of the unchanged shapes copied)
    gives the same arrays, bit for bit, in the Space's order, as reading every shape again; a
    new shape with more vertices than the old rows falls back to a full build."""
    from liquidplay.fluid.boundary import Colliders
    from liquidplay.terrain import Terrain

    space = pymunk.Space()
    grid = np.zeros((60, 80), np.uint8)
    grid[40:, :] = 1
    grid[20:30, 30:50] = 2
    terrain = Terrain(grid, cell_size=2.0)
    terrain.attach(space)
    ball = pymunk.Circle(space.static_body, 6.0, (20, 20))
    space.add(ball)
    statics = lambda: [s for s in space.shapes if s.body is space.static_body]
    before = Colliders.from_shapes(statics(), margin=9.0)
    assert terrain.dig([(40.0, 80.0), (90.0, 84.0)], radius=9.0) > 0
    space.remove(ball)
    assert len(terrain.last_rebuilt_chunks) >= 2
    shapes = statics()
    patched = Colliders.from_shapes(shapes, margin=9.0, previous=before)
    full = Colliders.from_shapes(shapes, margin=9.0)
    assert patched.shapes == full.shapes == shapes
    new_rows = sum(1 for s in shapes if s not in set(before.shapes))
    assert 0 < new_rows < len(shapes) // 2
    for x, y in zip(_collider_arrays(patched), _collider_arrays(full)):
        assert x.dtype == y.dtype and np.array_equal(x, y)
    # A box (four vertices) among two-vertex rows: the padding widens, so a full build.
    box = pymunk.Poly.create_box(space.static_body, (10, 10))
    widened = Colliders.from_shapes(shapes + [box], margin=9.0, previous=patched)
    assert widened.verts.shape[1] == 4 and widened.shapes[-1] is box
    for x, y in zip(_collider_arrays(widened), _collider_arrays(Colliders.from_shapes(shapes + [box], 9.0))):
        assert np.array_equal(x, y)


def test_a_fluid_on_dug_terrain_keeps_walls_equal_to_a_fresh_build(monkeypatch):
    """The fluid's walls after digs and algae-like cell changes between steps are the colliders
    a fresh fluid would build from the same Space, though only the changed chunks' shapes were
    read again."""
    from liquidplay.fluid.boundary import Colliders
    from liquidplay.terrain import Terrain

    read = []
    original = Colliders._read_shapes
    monkeypatch.setattr(Colliders, "_read_shapes", staticmethod(lambda s: read.append(len(s)) or original(s)))

    space = pymunk.Space()
    space.gravity = (0, 500)
    grid = np.zeros((100, 150), np.uint8)
    grid[70:, :] = 1
    terrain = Terrain(grid, cell_size=2.0)
    terrain.attach(space, friction=0.4)
    space.add(pymunk.Segment(space.static_body, (0, 200), (300, 200), 1.0))
    fluid = Fluid(space, FluidDef(), bounds=(0, 0, 300, 200))
    fluid.add_box((20, 60, 280, 130))
    for k in range(12):
        if k % 3 == 0:
            terrain.dig([(30.0 + 20 * k, 145.0)], radius=8.0)
        else:
            terrain.set_cells(np.array([[60, 10 + 11 * k]]), 3)
        fluid.step(DT)
        assert not terrain.solid_at(fluid.positions).any()
    walls = fluid._current_walls()
    # One read per step (the changed chunks' segments), each a small part of the walls.
    assert len(read) >= 12 and 0 < max(read[-12:]) < walls.count / 4
    other = Fluid(space, FluidDef(), bounds=(0, 0, 300, 200))
    fresh = other._current_walls()
    assert walls.shapes == fresh.shapes
    for x, y in zip(_collider_arrays(walls), _collider_arrays(fresh)):
        assert np.array_equal(x, y)
    assert np.array_equal(fluid._walls_friction, other._walls_friction)


def test_the_broadphase_median_is_numpys_median_bit_for_bit():
    """The grid's cell size comes from one partition instead of ``np.median``: the same value
    for odd and even counts, repeated values and a single collider."""
    from liquidplay.fluid.grid_build import median

    rng = np.random.default_rng(5)
    for m in (1, 2, 3, 4, 7, 10, 233, 234):
        for values in (rng.uniform(0, 50, m), np.round(rng.uniform(0, 5, m)), np.full(m, 0.1)):
            assert median(values) == float(np.median(values))


@needs_numba
def test_compiled_broadphase_lists_equal_the_numpy_reference():
    """The counting-sort grid fill lists every collider in the cells its box reaches, ascending
    within a cell, the same arrays as the numpy stable sort, for boxes of every size (points,
    boxes spanning many cells, boxes on cell borders); and a fluid's walls grid is the same
    whichever built it."""
    from liquidplay.fluid.backend import compiled_loop, get_backend
    from liquidplay.fluid.grid_build import grid_lists, grid_lists_loop

    fill = compiled_loop(grid_lists_loop)
    rng = np.random.default_rng(11)
    for trial in range(60):
        m = int(rng.integers(1, 200))
        x0 = np.round(rng.uniform(-40, 400, m), 1 if trial % 2 else 6)
        y0 = np.round(rng.uniform(-40, 300, m), 1 if trial % 2 else 6)
        x1 = x0 + rng.uniform(0, 80, m) * (rng.random(m) > 0.2)
        y1 = y0 + rng.uniform(0, 80, m) * (rng.random(m) > 0.2)
        cell = float(rng.choice([2.0, 5.0, 16.7]))
        ref = grid_lists(x0, x1, y0, y1, float(x0.min()), float(y0.min()), cell)
        got = fill(x0, x1, y0, y1, float(x0.min()), float(y0.min()), cell)
        assert (int(got[0]), int(got[1])) == ref[:2]
        for x, y in zip(got[2:], ref[2:]):
            assert x.dtype == y.dtype and np.array_equal(x, y)
    from liquidplay.fluid.boundary import Colliders, _Grid

    space = pymunk.Space()
    for k in range(40):
        space.add(pymunk.Segment(space.static_body, (10 * k, 300 - 3 * k), (10 * k + 25, 290 - 2 * k), 1.0))
    walls = Colliders.from_shapes(list(space.shapes), margin=4.5)
    a, b = _Grid.build(walls._box, 4.5), _Grid.build(walls._box, 4.5, backend=get_backend("numba"))
    assert (a.cell, a.ox, a.oy, a.ncols, a.nrows) == (b.cell, b.ox, b.oy, b.ncols, b.nrows)
    for x, y in ((a.cell_keys, b.cell_keys), (a.cell_items, b.cell_items), (a.cell_start, b.cell_start)):
        assert np.array_equal(x, y)


@needs_numba
@pytest.mark.parametrize("with_owner", [False, True])
def test_compiled_contact_settling_equals_the_numpy_reference_bit_for_bit(with_owner):
    from liquidplay.fluid.backend import compiled_loop
    from liquidplay.fluid.boundary import TOUCH_TOLERANCE, Contacts
    from liquidplay.fluid.collide import settle_contacts, settle_contacts_loop

    rng = np.random.default_rng(5)
    n, walls = 400, 7
    z = rng.uniform(-5, 105, n) + 1j * rng.uniform(-5, 85, n)  # some beyond each bound, corners too
    hit = rng.integers(0, n, 120)  # repeats: a particle pushed by two walls keeps the last
    contacts = Contacts(hit.astype(np.intp), rng.integers(0, walls, 120).astype(np.intp),
                        np.exp(1j * rng.uniform(0, 6.3, 120)), rng.normal(0, 0.3, 120) + 1j * rng.normal(0, 0.3, 120))
    wall_mu = rng.uniform(0, 1, walls)
    box = (3.0, 3.0, 97.0, 77.0)
    vw0 = rng.normal(size=n) + 0j
    out = {}
    for name in ("numpy", "numba"):
        zz, normal, mu = z.copy(), np.zeros(n, complex), np.zeros(n)
        owner = np.full(n, -1, np.intp) if with_owner else None
        vw = vw0.copy() if with_owner else None
        impulse = np.zeros(walls, complex)
        if name == "numpy":
            owner = settle_contacts(zz, normal, mu, owner, vw, contacts, wall_mu, 0.7, impulse, 40.0, box, 0.3)
        else:
            if owner is None:
                owner = np.full(n, -1, np.intp)
            compiled_loop(settle_contacts_loop)(
                zz, normal, mu, owner, np.zeros(0, complex) if vw is None else vw, contacts.particles,
                contacts.collider, contacts.normal, contacts.displacement, wall_mu, 0.7, impulse, 40.0, *box, 0.3,
                TOUCH_TOLERANCE, np.zeros(0))
        out[name] = (zz, normal, mu, owner, impulse) + ((vw,) if vw is not None else ())
    assert (out["numpy"][1] == 1j).any() and (out["numpy"][1] == -1).any()  # bounds contacts happened
    for what, a, b in zip(("z", "normal", "mu", "owner", "impulse", "vw"), out["numpy"], out["numba"]):
        assert a.tobytes() == b.tobytes(), what
