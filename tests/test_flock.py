"""Boids against published order parameters, geometry checked by pymunk's own queries, media."""

from __future__ import annotations

import math

import numpy as np
import pymunk
import pytest

from liquidplay.fields import Fields, UniformFlow
from liquidplay.flock import AgentKind, Flock, FlockDef
from liquidplay.obstacles import distance_to_edges
from liquidplay.vicsek import order_parameter, periodic_pairs, run_vicsek
from liquidplay.world import World
from tests.conftest import needs_numba

DT = 1.0 / 30.0


class PoolStandIn:
    """A still (or uniformly flowing) pool of fluid particles on a square grid."""

    def __init__(self, x0, y0, x1, y1, spacing=5.0, velocity=(0.0, 0.0)):
        xs = np.arange(x0 + 0.5 * spacing, x1, spacing)
        ys = np.arange(y0 + 0.5 * spacing, y1, spacing)
        gx, gy = np.meshgrid(xs, ys)
        self.positions = np.stack((gx.ravel(), gy.ravel()), axis=1)
        self.velocities = np.tile(np.asarray(velocity, dtype=float), (len(self.positions), 1))
        self.count = len(self.positions)
        self.h = 2.0 * spacing


def _nearest_particle_distance(points, fluid):
    d2 = ((points[:, None, :] - fluid.positions[None, :, :]) ** 2).sum(axis=2)
    return np.sqrt(d2.min(axis=1))


def _settle_wrapped(definition, seed, seconds=30.0, n=200, side=600.0):
    flock = Flock(None, definition, bounds=(0.0, 0.0, side, side), seed=seed, wrap=True)
    flock.add(np.random.default_rng(seed).uniform(0.0, side, (n, 2)))
    phis, dmin = [], np.inf
    steps = int(seconds / DT)
    for k in range(steps):
        flock.step(DT)
        if k >= steps - 90:  # the last 3 s
            phis.append(order_parameter(flock.velocities))
            _, _, dx, dy = periodic_pairs(flock.positions, definition.separation_radius, (side, side))
            if len(dx):
                dmin = min(dmin, float(np.hypot(dx, dy).min()))
    return float(np.mean(phis)), dmin


@pytest.fixture(scope="module")
def settled_flocks():
    return [_settle_wrapped(FlockDef(), seed) for seed in (0, 1)]


def test_flock_of_200_with_all_rules_aligns(settled_flocks):
    for phi, _ in settled_flocks:
        assert phi >= 0.9


def test_settled_flock_keeps_half_the_separation_radius(settled_flocks):
    half = 0.5 * FlockDef().separation_radius
    for _, dmin in settled_flocks:
        assert dmin >= half


def test_flock_without_alignment_stays_as_disordered_as_random_headings():
    # N random unit headings: |Σ e^{iθ}|/N is Rayleigh-distributed with σ = 1/√(2N), mean
    # √π/(2√N) ≈ 0.063 for N = 200 and 99th percentile √(ln 100 / N) ≈ 0.15. A flock that
    # aligns reaches ≥ 0.9 (test above); without the alignment rule it must look random.
    n = 200
    p99 = math.sqrt(math.log(100.0) / n)
    for seed in (0, 1):
        phi, _ = _settle_wrapped(FlockDef(alignment_weight=0.0), seed, seconds=20.0, n=n)
        assert phi <= p99


@pytest.mark.parametrize("backend", ["numpy", pytest.param("numba", marks=needs_numba)])
def test_cohesion_alone_steers_each_agent_toward_its_neighbours_centre(backend):
    """Three agents at rest, only the cohesion rule on: the first step's velocity of each points
    from it to the mean position of the other two (both within the cohesion radius), and its size
    is the rule's weight times Reynolds' steering (desired velocity max_speed along it, less the
    velocity 0, within max_force) for dt. Without it (alignment alone, which agents at rest give
    nothing to follow) nothing moves."""
    def first_step(weight):
        definition = FlockDef(separation_weight=0.0, alignment_weight=1.0 - weight, cohesion_weight=weight,
                              wander_weight=0.0, min_speed=0.0, view_angle=2.0 * math.pi, backend=backend)
        flock = Flock(None, definition, seed=0)
        flock.add([[0.0, 0.0], [30.0, 0.0], [30.0, 30.0]], np.zeros((3, 2)))
        start = flock.positions.copy()
        flock.step(DT)
        return start, flock.velocities, definition

    start, v, definition = first_step(0.5)
    assert definition.max_speed < definition.max_force  # from rest the steering is not truncated
    for k in range(3):
        toward = np.delete(start, k, axis=0).mean(axis=0) - start[k]
        np.testing.assert_allclose(v[k], toward / np.hypot(*toward) * 0.5 * definition.max_speed * DT, rtol=1e-9)
    assert np.all(first_step(0.0)[1] == 0.0)


@pytest.mark.parametrize("backend", ["numpy", pytest.param("numba", marks=needs_numba)])
def test_a_flock_with_every_rule_off_steps_and_stays_still(backend):
    """Every weight may be 0 ("0 switches a rule off"): a flock at rest with all of them off
    has nothing asking it to move."""
    flock = Flock(None, FlockDef(separation_weight=0.0, alignment_weight=0.0, cohesion_weight=0.0,
                                 wander_weight=0.0, min_speed=0.0, backend=backend), seed=0)
    flock.add([[0.0, 0.0], [30.0, 0.0]], np.zeros((2, 2)))
    start = flock.positions.copy()
    flock.step(DT)
    assert np.all(flock.velocities == 0.0)
    np.testing.assert_array_equal(flock.positions, start)


def test_vicsek_model_orders_at_low_noise_and_not_at_full_noise():
    n = 300
    phi_low, _, _ = run_vicsek(n, eta=0.5, steps=400, seed=1)
    phi_high, _, _ = run_vicsek(n, eta=2.0 * math.pi, steps=400, seed=1)
    assert phi_low > 0.95
    # Random headings: E|Σ e^{iθ}|/N = √π/(2√N) ≈ 0.05 for N = 300.
    assert phi_high < 0.15


def test_order_parameter_of_aligned_and_opposed_velocities():
    assert order_parameter(np.array([[3.0, 4.0], [6.0, 8.0]])) == pytest.approx(1.0)
    assert order_parameter(np.array([[1.0, 0.0], [-1.0, 0.0]])) == pytest.approx(0.0)
    assert order_parameter(np.zeros((4, 2))) == 0.0


def test_periodic_neighbours_match_minimum_image_brute_force():
    rng = np.random.default_rng(5)
    w, h, r = 300.0, 200.0, 40.0
    p = rng.uniform(0.0, 1.0, (300, 2)) * (w, h)
    i, j, dx, dy = periodic_pairs(p, r, (w, h))
    d = p[None, :, :] - p[:, None, :]
    d[..., 0] -= w * np.round(d[..., 0] / w)
    d[..., 1] -= h * np.round(d[..., 1] / h)
    bi, bj = np.nonzero(np.triu(np.hypot(d[..., 0], d[..., 1]) < r, 1))
    assert sorted(zip(i.tolist(), j.tolist())) == sorted(zip(bi.tolist(), bj.tolist()))
    np.testing.assert_allclose(dx, d[i, j, 0])
    np.testing.assert_allclose(dy, d[i, j, 1])


def _seen_by_first(offset, view_angle=math.radians(270.0)):
    flock = Flock(None, FlockDef(view_angle=view_angle))
    flock.add([[0.0, 0.0]], [[100.0, 0.0]])  # heading +x
    flock.add([offset], [[0.0, 100.0]])
    owner, other, _, _ = flock.neighbours()
    return bool(np.any((owner == 0) & (other == 1)))


def test_view_angle_hides_neighbour_behind_and_shows_one_in_front():
    assert _seen_by_first((20.0, 0.0))  # straight ahead
    assert not _seen_by_first((-20.0, 0.0))  # straight behind, in the 90° blind cone
    assert _seen_by_first((-20.0 * math.cos(math.radians(60)), 20.0 * math.sin(math.radians(60))))  # 120° off
    assert not _seen_by_first((-20.0 * math.cos(math.radians(30)), 20.0 * math.sin(math.radians(30))))  # 150° off
    assert _seen_by_first((-20.0, 0.0), view_angle=2.0 * math.pi)  # no blind cone


WALL, BODY = 0b01, 0b10


def _maze_space():
    space = pymunk.Space()
    sb = space.static_body
    walls = [((0, 0), (800, 0)), ((800, 0), (800, 800)), ((800, 800), (0, 800)), ((0, 800), (0, 0)),
             ((200, 0), (200, 500)), ((400, 300), (400, 800)), ((600, 0), (600, 500)),
             ((200, 650), (350, 650)), ((450, 150), (600, 150))]
    for a, b in walls:
        s = pymunk.Segment(sb, a, b, 3.0)
        s.filter = pymunk.ShapeFilter(categories=WALL)
        space.add(s)
    for cx, cy in [(100, 300), (500, 600), (700, 700)]:
        s = pymunk.Poly(sb, [(cx - 30, cy - 20), (cx + 30, cy - 20), (cx + 30, cy + 20), (cx - 30, cy + 20)])
        s.filter = pymunk.ShapeFilter(categories=WALL)
        space.add(s)
    # Spinning dynamic bodies on pivots, and a kinematic rotor: obstacles that move.
    for k, (p, w) in enumerate([((100, 150), 1.0), ((300, 200), -0.8), ((500, 420), 0.7), ((700, 250), -1.2)]):
        b = pymunk.Body()
        b.position = p
        b.angular_velocity = w
        s = pymunk.Poly.create_box(b, (60, 20)) if k % 2 == 0 else pymunk.Circle(b, 18, (10, 0))
        s.density = 0.01
        s.filter = pymunk.ShapeFilter(categories=BODY)
        space.add(b, s, pymunk.PivotJoint(sb, b, p))
    kb = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
    kb.position = (300, 420)
    kb.angular_velocity = 0.6
    s = pymunk.Poly.create_box(kb, (120, 10))
    s.filter = pymunk.ShapeFilter(categories=BODY)
    space.add(kb, s)
    return space


def test_500_agents_in_a_maze_of_walls_and_bodies_never_penetrate_for_60_s():
    space = _maze_space()
    flock = Flock(space, FlockDef(), bounds=(0.0, 0.0, 800.0, 800.0), seed=0)
    rng = np.random.default_rng(0)
    candidates = rng.uniform(10.0, 790.0, (2000, 2))
    clear, _ = distance_to_edges(candidates, flock._edges())
    flock.add(candidates[clear > 10.0][:500])
    assert flock.count == 500
    walls_only = pymunk.ShapeFilter(mask=WALL)
    everything = pymunk.ShapeFilter()
    penetrations = crossings = 0
    world = World(space, flock=flock, space_substeps=1)  # World's order: flock, then space.step
    for _ in range(int(60.0 / DT)):
        old = flock.positions.copy()
        world.step(DT)
        # Checked with pymunk's own queries, not with the flock's geometry code.
        for p0, p1 in zip(old.tolist(), flock.positions.tolist()):
            info = space.point_query_nearest(p1, 0.0, everything)
            if info is not None and info.distance < 0.0:
                penetrations += 1
            if space.segment_query_first(p0, p1, 0.0, walls_only) is not None:
                crossings += 1
    assert penetrations == 0
    assert crossings == 0
    # They did fly about (not frozen against the walls).
    assert np.median(np.hypot(*flock.velocities.T)) >= FlockDef().min_speed


def test_signed_distance_to_shapes_matches_pymunk():
    space = _maze_space()
    flock = Flock(space)
    pts = np.random.default_rng(2).uniform(-20.0, 820.0, (400, 2))
    sd, normal = distance_to_edges(pts, flock._edges())
    for p, d in zip(pts.tolist(), sd):
        info = space.point_query_nearest(p, 1e4, pymunk.ShapeFilter())
        assert d == pytest.approx(info.distance, abs=1e-6)
    np.testing.assert_allclose(np.hypot(*normal.T), 1.0)


def _fish_tank(current=(0.0, 0.0), n_fish=40, seed=0):
    space = pymunk.Space()
    for a, b in [((100, 100), (100, 300)), ((100, 300), (500, 300)), ((500, 300), (500, 100))]:
        space.add(pymunk.Segment(space.static_body, a, b, 2.0))
    # Water fills the tank from the surface at y = 150 down to the floor; air above.
    pool = PoolStandIn(102.0, 150.0, 498.0, 298.0, velocity=current)
    flock = Flock(space, FlockDef(), seed=seed)
    rng = np.random.default_rng(seed)
    flock.add(rng.uniform((150.0, 180.0), (450.0, 280.0), (n_fish, 2)), kind="fish")
    return space, pool, flock


def test_fish_in_a_tank_stay_in_the_water():
    space, pool, flock = _fish_tank()
    events = []
    for _ in range(int(20.0 / DT)):
        flock.step(DT, fluid=pool)  # World's order: the flock, then space.step
        space.step(DT)
        events += flock.events
        assert np.all(_nearest_particle_distance(flock.positions, pool) <= pool.h)
    assert events == []
    assert not flock.stranded.any()
    # They swim rather than park: the school keeps moving.
    assert np.median(np.hypot(*flock.velocities.T)) >= FlockDef().min_speed


def test_current_sweeps_a_school_along():
    def drift(current):
        space, pool, flock = _fish_tank(current=current, seed=3)
        start = flock.positions[:, 0].mean()
        samples = []
        for _ in range(int(3.0 / DT)):
            flock.step(DT, fluid=pool)
            samples.append(flock.positions[:, 0].mean() - start)
        return np.mean(samples)

    # The school is carried downstream (+x) by a current, not without one.
    assert drift((60.0, 0.0)) > drift((0.0, 0.0)) + 30.0


def test_fish_dropped_on_dry_ground_is_stranded_after_the_set_time():
    pool = PoolStandIn(0.0, 200.0, 200.0, 300.0)
    kinds = (AgentKind("fish", "water", stranded_time=1.5),)
    flock = Flock(None, FlockDef(kinds=kinds), seed=0)
    flock.add([[150.0, 250.0]], kind="fish")  # in the water
    flock.add([[700.0, 0.0]], kind="fish")  # far from it, on dry ground
    dt = 1.0 / 60.0
    stranded_at = None
    for _ in range(int(3.0 / dt)):
        flock.step(dt, fluid=pool)
        for e in flock.events:
            assert e.index == 1 and e.type == "stranded" and e.kind == "fish"
            stranded_at = e.time
    assert stranded_at == pytest.approx(1.5 + dt, abs=1.01 * dt)
    assert flock.stranded.tolist() == [False, True]
    # A stranded fish lies still.
    assert np.all(flock.velocities[1] == 0.0)


def test_stranded_fish_is_rescued_when_water_reaches_it():
    kinds = (AgentKind("fish", "water", stranded_time=0.5),)
    flock = Flock(None, FlockDef(kinds=kinds))
    flock.add([[50.0, 50.0]], kind=0)
    for _ in range(30):
        flock.step(DT)  # no fluid at all: dry everywhere
    assert flock.stranded[0]
    flood = PoolStandIn(0.0, 0.0, 100.0, 100.0)
    flock.step(DT, fluid=flood)
    assert [e.type for e in flock.events] == ["rescued"]
    assert not flock.stranded[0]


def test_birds_do_not_fly_into_water():
    pool = PoolStandIn(0.0, 300.0, 600.0, 400.0)
    flock = Flock(None, FlockDef(), bounds=(0.0, 0.0, 600.0, 400.0), seed=4)
    rng = np.random.default_rng(4)
    flock.add(rng.uniform((50.0, 50.0), (550.0, 250.0), (60, 2)),
              np.tile([0.0, 100.0], (60, 1)), kind="bird")  # all diving at the water
    for _ in range(int(10.0 / DT)):
        flock.step(DT, fluid=pool)
        assert np.all(flock.positions[:, 1] < 300.0)
        assert not flock.in_water.any()


def test_two_runs_with_the_same_seed_are_bit_identical():
    def run(seed):
        space = _maze_space()
        flock = Flock(space, FlockDef(), bounds=(0.0, 0.0, 800.0, 800.0), seed=seed)
        pts = np.random.default_rng(9).uniform(10.0, 790.0, (600, 2))
        clear, _ = distance_to_edges(pts, flock._edges())
        flock.add(pts[clear > 10.0][:150])
        flock.goal = (700.0, 100.0)
        world = World(space, flock=flock)
        for _ in range(90):
            world.step(DT)
        return flock.positions.tobytes() + flock.velocities.tobytes()

    assert run(1) == run(1)
    assert run(1) != run(2)


def test_goal_seeking_brings_the_flock_to_the_goal():
    flock = Flock(None, FlockDef(), seed=0)
    flock.add(np.random.default_rng(0).uniform(0.0, 100.0, (30, 2)))
    flock.goal = (600.0, 400.0)
    start = np.hypot(*(flock.positions - flock.goal).T).mean()
    for _ in range(int(10.0 / DT)):
        flock.step(DT)
    end = np.hypot(*(flock.positions - flock.goal).T).mean()
    assert start > 500.0
    assert end < 100.0


def test_agents_flee_a_predator_flock():
    def final_distance(with_predator):
        prey = Flock(None, FlockDef(), seed=1)
        prey.add(np.random.default_rng(1).uniform(-40.0, 40.0, (30, 2)))
        hawk = Flock(None, FlockDef(kinds=(AgentKind("hawk", "air"),)), seed=2)
        hawk.add([[0.0, 0.0]], [[0.0, 0.0]])
        if with_predator:
            prey.predators = [hawk]
        for _ in range(60):
            prey.step(DT)
        return np.hypot(*prey.positions.T).min()

    assert final_distance(True) > final_distance(False) + 10.0
    assert final_distance(True) > FlockDef().flee_radius * 0.5


def test_followers_keep_up_with_their_leader():
    # The leader rides a kinematic body the "player" drives at 60 px/s.
    space = pymunk.Space()
    carrier = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
    carrier.velocity = (60.0, 0.0)
    space.add(carrier)
    flock = Flock(space, FlockDef(), seed=0)
    flock.add([[0.0, 0.0]])
    flock.attach(0, carrier)
    flock.add(np.random.default_rng(0).uniform(-300.0, -100.0, (10, 2)))
    flock.leader = 0
    gaps, speeds = [], []
    world = World(space, flock=flock, space_substeps=1)
    for _ in range(int(10.0 / DT)):
        world.step(DT)
        gaps.append(np.hypot(*(flock.positions[1:] - flock.positions[0]).T))
        speeds.append(flock.velocities[1:, 0].mean())
    assert carrier.position.x == pytest.approx(600.0)
    # They started 100–300 px behind, close in, and then trail in a queue that keeps pace:
    # nearest follower near leader_distance, the queue no longer than one separation radius
    # per follower, its length steady, and the followers' mean speed the leader's.
    assert gaps[-1].min() < 2.0 * FlockDef().leader_distance + FlockDef().separation_radius
    assert gaps[-1].max() < 10 * FlockDef().separation_radius
    assert gaps[-1].max() <= gaps[int(5.0 / DT)].max() + 5.0
    assert np.mean(speeds[-int(3.0 / DT):]) == pytest.approx(60.0, rel=0.15)


def test_wind_field_carries_birds():
    fields = Fields([UniformFlow(velocity=(50.0, 0.0))])
    def mean_x(f):
        flock = Flock(None, FlockDef(alignment_weight=0.0, cohesion_weight=0.0), seed=3)
        flock.add(np.zeros((20, 2)) + np.arange(20)[:, None] * 30.0, np.tile([0.0, 80.0], (20, 1)))
        x0 = flock.positions[:, 0].mean()
        for _ in range(60):
            flock.step(DT, fields=f)
        return flock.positions[:, 0].mean() - x0

    assert mean_x(fields) - mean_x(None) == pytest.approx(50.0 * 60 * DT, rel=0.1)


def test_attached_agent_follows_and_pushes_its_body():
    space = pymunk.Space()
    body = pymunk.Body(2.0, 100.0)
    body.position = (100.0, 100.0)
    space.add(body, pymunk.Circle(body, 5.0))
    flock = Flock(space, FlockDef(), seed=0)
    flock.add([[0.0, 0.0]], [[0.0, 0.0]])
    flock.attach(0, body)
    flock.goal = (400.0, 100.0)
    for _ in range(30):
        flock.step(DT)
        np.testing.assert_array_equal(flock.positions[0], tuple(body.position))
        space.step(DT)
    assert body.position.x > 120.0  # the agent's steering moved the body toward its goal


@pytest.mark.parametrize("index", [-1, 1, 1.0, True, "0"])
def test_attach_and_detach_refuse_an_index_that_names_no_agent(index):
    """One agent: -1 would wrap to it, 1 is past the end, 1.0, True and "0" are not rows. Each is
    a ValueError naming the call, and nothing is attached."""
    body = pymunk.Body(2.0, 100.0)
    flock = Flock(None, FlockDef(), seed=0)
    flock.add([[0.0, 0.0]], [[0.0, 0.0]])
    with pytest.raises(ValueError, match="Flock.attach: index"):
        flock.attach(index, body)
    with pytest.raises(ValueError, match="Flock.detach: index"):
        flock.detach(index)
    flock.step(DT)  # nothing was tied to the body
    assert tuple(body.position) == (0.0, 0.0) and tuple(body.force) == (0.0, 0.0)


def test_attach_refuses_what_is_not_a_body_or_a_body_that_is_not_finite():
    flock = Flock(None, FlockDef(), seed=0)
    flock.add([[0.0, 0.0]], [[0.0, 0.0]])
    with pytest.raises(TypeError, match="pymunk.Body"):
        flock.attach(0, (10.0, 10.0))
    body = pymunk.Body(2.0, 100.0)
    body.velocity = (math.nan, 0.0)
    with pytest.raises(ValueError, match="finite"):
        flock.attach(0, body)
    np.testing.assert_array_equal(flock.positions, [[0.0, 0.0]])


@pytest.mark.parametrize("view_angle", [math.radians(270.0), 2.0 * math.pi])
def test_compiled_neighbour_rules_agree_with_the_numpy_reference(view_angle):
    """The numba pass over the pairs (separation, alignment, cohesion) and the numpy gathers
    give the same step from the same state, to rounding; the rule radii differ, so the
    per-rule radius cut is exercised."""
    pytest.importorskip("numba", reason="compares the compiled loops with the numpy reference: numba is not installed")
    from liquidplay.fluid.backend import NumpyBackend

    definition = FlockDef(view_angle=view_angle, separation_radius=14.0, alignment_radius=30.0,
                          cohesion_radius=45.0)

    def settled(seed=4):
        flock = Flock(None, definition, bounds=(0.0, 0.0, 500.0, 500.0), seed=seed)
        flock.add(np.random.default_rng(seed).uniform(50.0, 450.0, (300, 2)))
        for _ in range(40):
            flock.step(DT)
        return flock

    compiled, reference = settled(), settled()
    assert compiled.positions.tobytes() == reference.positions.tobytes()
    compiled.step(DT)
    reference.backend = NumpyBackend()
    reference.step(DT)
    assert len(compiled.neighbours()[0]) > 300  # the agents do have neighbours
    np.testing.assert_allclose(compiled.velocities, reference.velocities, rtol=0, atol=1e-9)
    np.testing.assert_allclose(compiled.positions, reference.positions, rtol=0, atol=1e-9)


def test_in_a_wrapped_world_a_wall_at_the_seam_blocks_agents_from_both_sides():
    """A wall just inside the left edge of a periodic world: agents flying right reach it across
    the seam, and must not cross it or land on it there either."""
    side = 400.0
    space = pymunk.Space()
    wall = pymunk.Segment(space.static_body, (4.0, 0.0), (4.0, side), 2.0)
    space.add(wall)
    flock = Flock(space, FlockDef(), bounds=(0.0, 0.0, side, side), seed=3, wrap=True)
    rng = np.random.default_rng(3)
    flock.add(rng.uniform((200.0, 20.0), (380.0, 380.0), (150, 2)))
    flock.goal = (side - 1.0, side / 2)  # pulls them right, toward the seam
    flock.set_velocities(slice(None), np.column_stack((np.full(flock.count, 100.0), flock.velocities[:, 1])))
    wall_only = pymunk.ShapeFilter()
    penetrations = crossings = 0
    for _ in range(int(20.0 / DT)):
        old = flock.positions.copy()
        flock.step(DT)
        new = flock.positions
        # The wall is at x = 4: an agent may not be within its radius of it (pymunk's query), and
        # no move may take it from x > 4 to x < 4 through the seam or directly.
        for p in new.tolist():
            info = space.point_query_nearest(p, 0.0, wall_only)
            if info is not None and info.distance < FlockDef().agent_radius - 1e-6:
                penetrations += 1
        jumped = np.abs(new[:, 0] - old[:, 0]) > side / 2  # wrapped across the seam
        crossings += int(np.count_nonzero(jumped))
    assert penetrations == 0
    assert crossings == 0


def test_force_budget_serves_the_urgent_requests_first():
    # Reynolds 1987's prioritised allocation: with a budget of 5, a request of 3 is served
    # whole, the next (4) gets the 2 left, the last nothing.
    from liquidplay.steering import allocate

    ax, ay = allocate([(np.array([3.0]), np.array([0.0])), (np.array([0.0]), np.array([4.0])),
                       (np.array([-1.0]), np.array([0.0]))], 5.0)
    assert ax.tolist() == [3.0] and ay.tolist() == [2.0]


def test_a_flock_runs_on_the_backend_its_definition_names_and_a_level_passes_its_own():
    """One backend choice for the whole scene: ``FlockDef.backend`` picks the flock's pair search
    and rule sums as ``FluidDef.backend`` does the fluid's, and a level built for the numpy
    backend gets a numpy flock (no compiled loop behind the user's back)."""
    from liquidplay.build import build_scene
    from liquidplay.level import default_levels_dir, load_level

    assert Flock(None, FlockDef(backend="numpy")).backend.name == "numpy"
    with pytest.raises(ValueError, match="backend"):
        FlockDef(backend="fortran")
    scene = build_scene(load_level(default_levels_dir() / "10_fish_school.json"), "numpy")
    assert scene.flock.backend.name == "numpy" and scene.fluid.backend.name == "numpy"
    before = scene.flock.positions.copy()
    scene.flock.step(DT)
    assert np.abs(scene.flock.positions - before).max() > 0  # it steps on that backend
