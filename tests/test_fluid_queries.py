"""Particle queries (box, shape, ray) against brute force over every particle."""

import math

import numpy as np
import pymunk
import pytest

from liquidplay import World
from liquidplay.fluid import Fluid, FluidDef
from tests.conftest import BACKENDS


def _cloud(backend: str, n: int = 600, seed: int = 3) -> Fluid:
    """A random cloud stirred for a few frames, so the arrays are in the solver's own order."""
    space = pymunk.Space()
    space.gravity = (0, 400)
    fluid = Fluid(space, FluidDef(backend=backend, bounds=(0, 0, 400, 300)))
    rng = np.random.default_rng(seed)
    fluid.add_particles(rng.uniform((10, 10), (390, 290), (n, 2)), rng.normal(0, 200, (n, 2)))
    for _ in range(3):
        fluid.step(1 / 60)
    return fluid


def _by_id(fluid: Fluid, mask: np.ndarray) -> np.ndarray:
    return np.sort(fluid.ids[mask])


@pytest.mark.parametrize("backend", BACKENDS)
def test_query_box_finds_exactly_the_centres_inside(backend):
    fluid = _cloud(backend)
    rng = np.random.default_rng(7)
    x, y = fluid.positions.T
    for _ in range(40):
        x0, x1 = np.sort(rng.uniform(-50, 450, 2))
        y0, y1 = np.sort(rng.uniform(-50, 350, 2))
        expected = _by_id(fluid, (x >= x0) & (x <= x1) & (y >= y0) & (y <= y1))
        np.testing.assert_array_equal(fluid.query_box((x0, y0, x1, y1)), expected)
    # A box that is one particle's exact position still holds it (closed box).
    px, py = fluid.positions[17]
    assert fluid.ids[17] in fluid.query_box(pymunk.BB(px, py, px, py))


def _shapes(rng):
    body = pymunk.Body(1, 1)
    body.position = tuple(rng.uniform((50, 50), (350, 250)))
    body.angle = float(rng.uniform(0, 2 * math.pi))
    w, h = rng.uniform(10, 120, 2)
    yield pymunk.Poly.create_box(body, (w, h), radius=float(rng.uniform(0, 5)))
    yield pymunk.Circle(body, float(rng.uniform(2, 60)), tuple(rng.uniform(-20, 20, 2)))
    yield pymunk.Segment(body, tuple(rng.uniform(-80, 80, 2)), tuple(rng.uniform(-80, 80, 2)),
                         float(rng.uniform(0, 6)))
    tri = [tuple(v) for v in rng.uniform(-60, 60, (3, 2))]
    yield pymunk.Poly(body, tri)


@pytest.mark.parametrize("backend", BACKENDS)
def test_query_shape_matches_pymunk_point_queries(backend):
    fluid = _cloud(backend)
    rng = np.random.default_rng(11)
    found = 0
    for _ in range(10):
        for shape in _shapes(rng):
            shape.cache_bb()  # a shape outside a Space: bring pymunk's world transform up to date
            d = np.array([shape.point_query(tuple(p)).distance for p in fluid.positions])
            expected = _by_id(fluid, d <= fluid.radius)
            got = fluid.query_shape(shape)
            np.testing.assert_array_equal(got, expected, err_msg=type(shape).__name__)
            found += len(got)
    assert found > 200  # the shapes did overlap the cloud


def _brute_ray(fluid: Fluid, a, b):
    """Entering roots of |a + t(b − a) − c| = r for every particle, one at a time."""
    hits = []
    ax, ay = a
    dx, dy = b[0] - a[0], b[1] - a[1]
    r = fluid.radius
    for pid, (cx, cy) in zip(fluid.ids, fluid.positions):
        mx, my = ax - cx, ay - cy
        qa = dx * dx + dy * dy
        qb = mx * dx + my * dy
        qc = mx * mx + my * my - r * r
        disc = qb * qb - qa * qc
        if disc < 0:
            continue
        t = (-qb - math.sqrt(disc)) / qa
        if 0 <= t <= 1:
            hits.append((t, int(pid), cx, cy))
    return sorted(hits)


@pytest.mark.parametrize("backend", BACKENDS)
def test_raycast_matches_brute_force(backend):
    fluid = _cloud(backend)
    rng = np.random.default_rng(5)
    total = 0
    for _ in range(30):
        a = tuple(rng.uniform((-20, -20), (420, 320)))
        b = tuple(rng.uniform((-20, -20), (420, 320)))
        expected = _brute_ray(fluid, a, b)
        hits = fluid.raycast_all(a, b)
        assert [h[1] for h in expected] == hits.ids.tolist()
        np.testing.assert_allclose(hits.fractions, [h[0] for h in expected], rtol=0, atol=1e-12)
        total += len(hits)
        if expected:
            first = fluid.raycast(a, b)
            t, pid, cx, cy = expected[0]
            assert first.id == pid
            assert first.fraction == pytest.approx(t, abs=1e-12)
            px, py = first.point
            assert (px, py) == pytest.approx((a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])), abs=1e-9)
            # The normal is the disc's: unit length, from the centre to the entry point.
            nx, ny = first.normal
            assert math.hypot(nx, ny) == pytest.approx(1.0)
            assert (px - cx, py - cy) == pytest.approx((nx * fluid.radius, ny * fluid.radius), abs=1e-9)
        else:
            assert fluid.raycast(a, b) is None
    assert total > 50  # the rays did cross the cloud


def test_queries_follow_moved_and_removed_particles():
    fluid = _cloud("numpy", n=200)
    pid = int(fluid.ids[0])
    fluid.set_positions([0], [(200.0, 150.0)])
    assert pid in fluid.query_box((199, 149, 201, 151))
    fluid.remove([0])
    assert pid not in fluid.query_box((199, 149, 201, 151))
    empty = Fluid(pymunk.Space())
    assert len(empty.query_box((0, 0, 800, 600))) == 0
    assert empty.raycast((0, 0), (800, 600)) is None


def test_a_ray_starting_inside_a_particle_does_not_hit_it():
    fluid = Fluid(pymunk.Space())
    fluid.add_particles([(100.0, 100.0), (130.0, 100.0)])
    hit = fluid.raycast((100.0, 100.0), (200.0, 100.0))
    assert hit.id == 1 and hit.point == pytest.approx((130.0 - fluid.radius, 100.0))
    assert hit.normal == pytest.approx((-1.0, 0.0))


@pytest.mark.parametrize("bad", [(0, 0, 1), (5, 0, 1, 1), (0, float("nan"), 1, 1), "box"])
def test_query_box_refuses_bad_boxes(bad):
    with pytest.raises(ValueError, match="aabb"):
        Fluid(pymunk.Space()).query_box(bad)


def test_raycast_and_query_shape_refuse_bad_input():
    fluid = Fluid(pymunk.Space())
    with pytest.raises(ValueError, match="raycast"):
        fluid.raycast((0, 0), (float("inf"), 1))
    with pytest.raises(ValueError, match="query_shape"):
        fluid.query_shape("not a shape")


def _surface(fluid: Fluid, centre: float) -> float:
    """The water's top (px) away from ``centre``: the median of the top particle of six columns
    60–105 px either side, less a particle radius."""
    p = fluid.positions
    tops = [p[np.abs(p[:, 0] - x) < 3, 1].min() for x in centre + np.array([-105, -90, -75, 75, 90, 105])]
    return float(np.median(tops)) - fluid.radius


def _pool_with_box_placed_into_it(backend: str, clear: bool):
    """A still pool 240 px wide and 120 deep; a 36 px box of half the water's density is then
    placed with its centre on the surface, half into the water. Returns the box's body, the fluid,
    the particles removed and the fastest water speed (px/s) over the 1.5 s after."""
    space = pymunk.Space()
    space.gravity = (0, 980)
    fluid = Fluid(space, FluidDef(backend=backend), bounds=(0, 0, 240, 240))
    fluid.add_box((0, 120, 240, 240))
    for _ in range(60):
        fluid.step(1 / 60)
    body = pymunk.Body(648.0, pymunk.moment_for_box(648.0, (36, 36)))  # 0.5 ρ0 × 36²
    body.position = (120, _surface(fluid, 120.0))
    shape = pymunk.Poly.create_box(body, (36, 36))
    space.add(body, shape)
    removed = fluid.remove_in_shape(shape) if clear else 0
    world = World(space, fluid)
    fastest = 0.0
    for _ in range(90):
        world.step(1 / 60)
        fastest = max(fastest, float(np.abs(fluid.velocities).max()))
    return body, fluid, removed, fastest


def test_remove_in_shape_removes_exactly_the_particles_the_shape_touches():
    fluid = _cloud("numpy")
    shape = pymunk.Circle(pymunk.Body(body_type=pymunk.Body.STATIC), 60.0, (200.0, 150.0))
    touching = fluid.query_shape(shape)
    n = fluid.count
    kept = np.setdiff1d(fluid.ids, touching)
    assert len(touching) > 10
    assert fluid.remove_in_shape(shape) == len(touching)
    assert fluid.count == n - len(touching)
    assert np.array_equal(np.sort(fluid.ids), kept)
    assert fluid.remove_in_shape(shape) == 0 and len(fluid.query_shape(shape)) == 0


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_body_placed_into_cleared_water_floats_calmly_and_one_placed_over_water_splashes(backend):
    """With the water it covers removed first, the half-density box floats with its centre on
    the surface (Archimedes: half its volume under) within a spacing, and the water round it
    stays calm. Placed over the water instead (the control), the water is pushed out of it at
    once and splashes at over 1,000 px/s."""
    body, fluid, removed, fastest = _pool_with_box_placed_into_it(backend, clear=True)
    assert removed > 20
    assert fastest < 300
    assert abs(body.position.y - _surface(fluid, body.position.x)) < fluid.definition.spacing
    _, _, _, splash = _pool_with_box_placed_into_it(backend, clear=False)
    assert splash > 1000


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_ray_from_far_away_hits_what_the_same_ray_inside_the_bounds_hits(backend):
    """A ray's segment is clipped to the particles' reach before it is cast: a ray from 10¹⁴ px
    away along the same line enters the same particles in the same order at the same points (its
    squared length, 4·10²⁸, and the pieces of its broad phase, ~3·10⁹ px each, are out of the
    cast's way), and an end point past ±10¹⁵ px, where a float no longer resolves a particle, is
    a ValueError rather than an empty answer."""
    fluid = _cloud(backend)
    near = fluid.raycast_all((-20.0, 150.0), (420.0, 150.0))
    far = fluid.raycast_all((-1e14, 150.0), (1e14, 150.0))
    assert len(near) > 5
    assert far.ids.tolist() == near.ids.tolist()
    np.testing.assert_allclose(far.points, near.points, rtol=0, atol=1e-9)
    assert np.all(np.diff(far.fractions) >= 0.0) and np.all(np.abs(far.fractions - 0.5) < 1e-11)
    with pytest.raises(ValueError, match="within"):
        fluid.raycast((-1e300, 150.0), (1e300, 150.0))
