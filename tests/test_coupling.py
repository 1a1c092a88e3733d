"""Two-way coupling of the fluid with pymunk bodies, against independent numbers.

Archimedes (draft = density ratio × height), volume conservation (displacement), Newton's third
law (momentum), the direction of a torque, confinement by moving walls with a control that leaks,
pymunk's filter rule, sensors, determinism.
"""

import math

import numpy as np
import pymunk
import pytest

from liquidplay import Fluid, FluidDef, FluidKind
from liquidplay.fluid.coupling import filters_collide
from liquidplay.fluid.sources import SpoutDef
from liquidplay.world import World
from tests.conftest import BACKENDS

DT = 1 / 60
G = 980.0


def _tank(width, height, depth, gravity=G, definition=None):
    """A fluid in bounds (0, 0, width, height) with pymunk walls there too (so bodies rest on the
    same floor the water does); ``_fill`` it ``depth`` deep after adding the bodies (a fill skips
    points inside bodies, so nothing starts overlapping)."""
    space = pymunk.Space()
    space.gravity = (0, gravity)
    fluid = Fluid(space, definition or FluidDef(), bounds=(0, 0, width, height))
    sb = space.static_body
    walls = [pymunk.Segment(sb, (0, height), (width, height), 0.0),
             pymunk.Segment(sb, (0, -200), (0, height), 0.0),
             pymunk.Segment(sb, (width, -200), (width, height), 0.0)]
    space.add(*walls)
    return space, fluid


def _fill(fluid, depth):
    x0, _, x1, y1 = fluid.bounds
    fluid.add_box((x0, y1 - depth, x1, y1))


def _box_body(space, center, size, density, radius=0.0):
    body = pymunk.Body()
    body.position = center
    shape = pymunk.Poly.create_box(body, size, radius=radius)
    shape.density = density
    shape.friction = 0.5
    space.add(body, shape)
    return body, shape


def _surface_far_from(fluid, x_lo, x_hi):
    """Free-surface height (y) from the particles in the strip x_lo..x_hi: their volume N·m/ρ0
    over the strip width, measured up from the floor (robust to surface ripples)."""
    x = fluid.positions[:, 0]
    n = np.count_nonzero((x >= x_lo) & (x < x_hi))
    depth = n * fluid.mass / fluid.definition.rest_density / (x_hi - x_lo)
    return fluid.bounds[3] - depth


def _surface_top(fluid, x_lo, x_hi):
    """Free-surface height (y) in the strip x_lo..x_hi: the median top particle of its columns
    plus one radius (a particle's cell reaches a radius above its centre)."""
    p = fluid.positions
    y = np.sort(p[(p[:, 0] >= x_lo) & (p[:, 0] < x_hi), 1])
    columns = int((x_hi - x_lo) / fluid.definition.spacing)
    return float(y[columns // 2]) - fluid.radius


def _settled_draft(world, body, half_height, frames=200, settle=120):
    """Mean depth (px) of a floating body's bottom below the free surface far from it (strip
    x 0..72), over the frames after ``settle``; ``half_height``: bottom below the body's centre."""
    drafts = []
    for frame in range(frames):
        world.step(DT)
        if frame >= settle:
            drafts.append(body.position.y + half_height - _surface_top(world.fluid, 0, 72))
    return float(np.mean(drafts))


# -- Archimedes ---------------------------------------------------------------------------------

TANK_W, TANK_TOP, TANK_D = 300.0, 200.0, 84.0
BOX_W, BOX_H = 72.0, 36.0


def _float_box(ratio, frames=200):
    space, fluid = _tank(TANK_W, TANK_TOP, TANK_D)
    # Start near the expected draft so the test measures the equilibrium, not a long bob.
    body, shape = _box_body(space, (TANK_W / 2, TANK_TOP - TANK_D - BOX_H / 2 + ratio * BOX_H), (BOX_W, BOX_H),
                            ratio * fluid.definition.rest_density)
    _fill(fluid, TANK_D)
    world = World(space, fluid)
    drafts, angles, impulses = [], [], []
    for frame in range(frames):
        world.step(DT)
        if frame >= frames - 80:
            drafts.append(body.position.y + BOX_H / 2 - _surface_top(fluid, 0, 72))
            angles.append(body.angle)
            impulses.append(fluid.contacts.impulse_of(shape))
    return fluid, body, np.mean(drafts), np.max(np.abs(angles)), np.mean(impulses, axis=0)


_FLOATS = {}


def _floating(ratio):
    if ratio not in _FLOATS:
        _FLOATS[ratio] = _float_box(ratio)
    return _FLOATS[ratio]


@pytest.mark.parametrize("ratio", [0.25, 0.5, 0.75])
def test_box_floats_with_draft_equal_to_density_ratio_times_height(ratio):
    fluid, body, draft, tilt, _ = _floating(ratio)
    # Relative: at ratio 0.25 the draft is 9 px, so a fixed spacing (6 px) would let a 60 %
    # buoyancy error pass. Measured errors are 4–9 %.
    assert draft == pytest.approx(ratio * BOX_H, rel=0.15)
    # W/H = 2 is stable upright at every ratio: it rocks a little, it does not roll over.
    assert tilt < 0.2


def test_floating_body_receives_its_weight_as_impulse_from_the_water():
    # Newton: in equilibrium the water's impulse per frame on a floating body is its weight × dt.
    fluid, body, _, _, mean = _floating(0.5)
    weight_dt = body.mass * G * DT
    assert mean[1] == pytest.approx(-weight_dt, rel=0.1)
    assert abs(mean[0]) < 0.05 * weight_dt


def test_box_twice_as_dense_as_water_sinks_to_the_floor():
    W, TOP, D = TANK_W, TANK_TOP, TANK_D
    space, fluid = _tank(W, TOP, D)
    body, shape = _box_body(space, (W / 2, TOP - D - 20), (BOX_W, BOX_H), 2.0 * fluid.definition.rest_density)
    # Frictionless, so the last film of water beneath it can escape sideways.
    shape.friction = 0.0
    _fill(fluid, D)
    world = World(space, fluid)
    for _ in range(150):
        world.step(DT)
    # It goes under and down to the floor, onto one row of particles (0.98 spacings numba, 1.01
    # numpy): near a body the floor counts in the particles' density too, so the film drains
    # (``pipeline._walls_by_bodies``; without it two rows stay, 2.03-2.09 spacings).
    s = fluid.definition.spacing
    assert TOP - 1.1 * s <= body.position.y + BOX_H / 2 <= TOP
    assert body.position.y - BOX_H / 2 > _surface_top(fluid, 0, 72) + s
    assert abs(body.velocity.y) < 20


def _film_gaps(backend: str, depth: float, density: float, frames: int) -> list[float]:
    """A 42 × 24 px frictionless box of ``density`` ρ0 released in a tank 216 px wide and
    ``depth`` px deep, its floor a static segment 30 px inside the world bounds (so only the
    walls' density near the body, ``pipeline._walls_by_bodies``, can count it). Returns the gap
    between the box's bottom and the floor, in spacings, over the last 30 of ``frames``."""
    s, width = 6.0, 216.0
    top = depth + 30.0
    space = pymunk.Space()
    space.gravity = (0, G)
    fluid = Fluid(space, FluidDef(backend=backend), bounds=(-30.0, -30.0, width + 30.0, top + 30.0))
    sb = space.static_body
    space.add(pymunk.Segment(sb, (0, 0), (0, top), 0.0), pymunk.Segment(sb, (width, 0), (width, top), 0.0),
              pymunk.Segment(sb, (0, top), (width, top), 0.0))
    body, shape = _box_body(space, (0.45 * width, top - depth + 24.0), (42.0, 24.0),
                            density * fluid.definition.rest_density)
    shape.friction = 0.0
    fluid.add_box((0, top - depth, width, top))
    world = World(space, fluid)
    gaps = []
    for frame in range(frames):
        world.step(DT)
        if frame >= frames - 30:
            gaps.append((top - shape.cache_bb().top) / s)
    return gaps


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_heavy_box_drains_the_film_beneath_it_down_to_one_row(backend):
    """A box of 2.5 ρ0 in water 14 spacings deep comes to rest on one row of particles: its
    bottom within a spacing of the floor (a particle's diameter; two rows would leave two).
    Without the walls' density near the body the film stays two rows thick (gap 2.0 spacings)."""
    gaps = _film_gaps(backend, 84.0, 2.5, 150)
    # One row at contact reads 0.98-1.00 spacings; the margin is well short of a second row.
    assert max(gaps) <= 1.1
    assert min(gaps) > 0.5  # on the row, not through it


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_heavy_box_drains_the_film_beneath_it_in_deep_water(backend):
    """The box of the test above at 2 ρ0 in water 36 spacings deep comes to rest on one row, its
    bottom within 1.1 spacings of the floor, as it does at 14 deep: the body's excess weight is
    the same, only the water's pressure around the film is higher. Measured 0.81–0.89 spacings
    on the two backends. With ``FluidDef.fast()`` (no walls' density) it stops on two rows
    (2.0–2.1): the water at the film's exits is as compressed as the film, so its edge
    particles are pushed in as hard as out (``benchmarks/RESULTS.md``, "Why the film stays")."""
    gaps = _film_gaps(backend, 216.0, 2.0, 240)
    assert max(gaps) <= 1.1
    assert min(gaps) > 0.5


def test_circle_of_half_the_water_density_floats_half_submerged():
    W, TOP, D = TANK_W, TANK_TOP, TANK_D
    space, fluid = _tank(W, TOP, D)
    R = 24.0
    body = pymunk.Body()
    body.position = (W / 2, TOP - D)
    circle = pymunk.Circle(body, R)
    circle.density = 0.5 * fluid.definition.rest_density
    space.add(body, circle)
    _fill(fluid, D)
    draft = _settled_draft(World(space, fluid), body, R)
    assert draft == pytest.approx(R, abs=fluid.definition.spacing)


# -- displacement -------------------------------------------------------------------------------

def test_lowering_a_body_raises_the_surface_by_submerged_area_over_tank_width():
    W, TOP, D = 360.0, 260.0, 90.0
    space, fluid = _tank(W, TOP, D)
    bw, bh = 120.0, 90.0  # tall enough that the risen water cannot spill over its top
    body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
    body.position = (W / 2, TOP - D - bh / 2 - 10)
    space.add(body, pymunk.Poly.create_box(body, (bw, bh)))
    _fill(fluid, D)
    world = World(space, fluid)
    h0 = _surface_far_from(fluid, 0, 60)
    # Lower the bottom 55 px at 110 px/s, then hold it there while the water settles.
    body.velocity = (0, 110.0)
    for frame in range(150):
        if frame == 30:
            body.velocity = (0, 0)
        world.step(DT)
    surfaces = []
    for _ in range(30):
        world.step(DT)
        # Both ends of the tank: the sloshing the body started raises one end as it lowers the other.
        surfaces.append(0.5 * (_surface_far_from(fluid, 0, 60) + _surface_far_from(fluid, W - 60, W)))
    h1 = np.mean(surfaces)
    bottom = body.position.y + bh / 2
    submerged_area = bw * (bottom - h1)
    rise = h0 - h1
    assert submerged_area > 0.3 * bw * bh
    # The rise falls short of the ideal by 7-12 % (water compressed under the body and a
    # residual slosh): measured 0.88-0.93 on both backends for start positions moved by 0-2e-12 px.
    assert rise == pytest.approx(submerged_area / W, rel=0.15)


# -- momentum -----------------------------------------------------------------------------------

def test_jet_gives_a_free_body_the_momentum_it_loses_in_zero_gravity():
    space = pymunk.Space()
    space.gravity = (0, 0)
    fluid = Fluid(space, FluidDef(), bounds=(0, 0, 1200, 600))
    body, _ = _box_body(space, (700, 300), (60, 120), 1.0)
    # A jet 5 particles wide and 40 long, at 400 px/s toward the body.
    fluid.add_box((300, 285, 540, 315), velocity=(400.0, 0.0))
    world = World(space, fluid)
    p_fluid0 = fluid.momentum()
    for _ in range(90):
        world.step(DT)
    gained = body.mass * np.array(body.velocity)
    lost = p_fluid0 - fluid.momentum()
    assert gained[0] > 0.3 * p_fluid0[0]  # a real transfer happened
    assert np.hypot(*(gained - lost)) <= 0.05 * np.hypot(*lost)


# -- torque ---------------------------------------------------------------------------------------

def _wheel(pool: bool):
    W, TOP = 400.0, 400.0
    space, fluid = _tank(W, TOP, 0)
    center = (200.0, 190.0)
    wheel = pymunk.Body()
    wheel.position = center
    paddles = [pymunk.Segment(wheel, (0, 0), (60 * np.cos(a), 60 * np.sin(a)), 3.0)
               for a in 0.3 + np.arange(6) * np.pi / 3]
    for s in paddles:
        s.density = 1.0  # neutrally buoyant: only the stream and the water's drag turn it
        s.friction = 0.5
    space.add(wheel, *paddles, pymunk.PivotJoint(space.static_body, wheel, center))
    surface = 240.0 if pool else 300.0
    _fill(fluid, TOP - surface)  # at 240 the lowest paddle tips dip ~15 px into the pool
    # Overflows at both side walls keep the pool level while the stream runs.
    fluid.add_drain((W - 20, 0, W, surface - 4))
    fluid.add_drain((0, 0, 20, surface - 4))
    # The stream falls 45 px right of the axle, at rest spacing (130/s × 6² px² = 400 px/s × 12 px).
    spout = fluid.add_spout(SpoutDef(position=(center[0] + 45, 20), angle=math.pi / 2, speed=400, rate=130,
                                     width=12, spread=0))
    world = World(space, fluid)
    spins = []
    for _ in range(90):
        world.step(DT)
        spins.append(wheel.angular_velocity)
    spout.enabled = False
    slowest = np.inf
    for _ in range(150):
        world.step(DT)
        slowest = min(slowest, abs(wheel.angular_velocity))
    return np.mean(spins[-30:]), wheel.angular_velocity, slowest


def test_water_wheel_turns_the_way_the_stream_pushes_and_stops_when_it_stops():
    # y grows downward: a push down on the right of the axle is a positive (clockwise on screen)
    # angular velocity.
    running, _, slowest = _wheel(pool=True)
    assert running > 2.0
    # The pool the paddle tips dip into brakes the wheel nearly to rest within the 2.5 s (measured
    # 4 % of its running spin after 1.4 s); the pool's own slosh may turn it a little again after.
    assert slowest < 0.1 * running


def test_water_wheel_without_a_pool_keeps_spinning_after_the_stream():
    # The control: nothing but water damps the wheel, so out of the water it spins on.
    running, after, _ = _wheel(pool=False)
    assert running > 2.0
    assert after > 0.9 * running


# -- confinement ----------------------------------------------------------------------------------

def _paddle_scene(with_paddle):
    W, TOP = 400.0, 400.0
    space, fluid = _tank(W, TOP, 0.0)
    fluid.add_box((200, TOP - 100, W, TOP))
    paddle = None
    if with_paddle:
        paddle = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        paddle.position = (150, 0)
        # Thinner than a particle: only the swept projection keeps water from slipping through.
        space.add(paddle, pymunk.Segment(paddle, (0, -40), (0, TOP + 40), 1.0))
    world = World(space, fluid)
    worst = np.inf
    for frame in range(120):
        if paddle is not None:
            # 600 px/s, the fastest a level moves a paddle: 0.25 s right, 0.25 s back.
            paddle.velocity = (600.0 if (frame // 15) % 2 == 0 else -600.0, 0.0)
        world.step(DT)
        wall_x = paddle.position.x if paddle is not None else 150.0
        worst = min(worst, float(fluid.positions[:, 0].min() - wall_x))
    return fluid, worst


def test_fast_kinematic_paddle_pushes_water_and_lets_none_through_while_the_control_leaks():
    fluid, worst = _paddle_scene(True)
    assert worst >= fluid.radius - 1e-6
    assert fluid.positions[:, 0].max() > 300  # it pushed the water
    control, worst_control = _paddle_scene(False)
    assert worst_control < 0  # without the paddle the water runs past its line


def _wave_machine(with_box):
    W, TOP = 600.0, 600.0
    space = pymunk.Space()
    space.gravity = (0, G)
    fluid = Fluid(space, FluidDef(), bounds=(0, 0, W, TOP))
    center = (W / 2, TOP / 2)
    half = 100.0
    box = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
    box.position = center
    if with_box:
        corners = [(-half, -half), (half, -half), (half, half), (-half, half)]
        space.add(box, *[pymunk.Segment(box, corners[k], corners[(k + 1) % 4], 2.0) for k in range(4)])
    else:
        space.add(box)
    fluid.add_box((center[0] - half + 6, center[1], center[0] + half - 6, center[1] + half - 6))
    world = World(space, fluid)
    leaked = 0
    for frame in range(150):
        # LiquidFun's wave machine rocks its box back and forth.
        box.angular_velocity = 1.5 * np.cos(2.0 * frame * DT)
        world.step(DT)
        rel = (fluid.positions[:, 0] - box.position.x) + 1j * (fluid.positions[:, 1] - box.position.y)
        local = rel * np.exp(-1j * box.angle)
        outside = (np.abs(local.real) > half) | (np.abs(local.imag) > half)
        leaked = max(leaked, int(np.count_nonzero(outside)))
    return leaked, box


def test_rotating_box_keeps_all_its_water_while_the_control_spills():
    leaked, box = _wave_machine(True)
    assert abs(box.angle) > 0.5  # it really rocked
    assert leaked == 0
    leaked_control, _ = _wave_machine(False)
    assert leaked_control > 100


# -- stability --------------------------------------------------------------------------------

def test_very_light_and_very_heavy_bodies_stay_stable():
    """A box of 10 ρ0 plunges to the floor beside one of 0.1 ρ0: nothing blows up. The plunge's
    wave still sloshes the tank after 3 s and throws the light box about (its motion is chaotic
    in the rounding), so it is checked against the water around it: it moves with the water, and
    stays afloat. Its draft in still water is the next test's."""
    W, TOP, D = 360.0, 200.0, 84.0
    space, fluid = _tank(W, TOP, D)
    rho0 = fluid.definition.rest_density
    light, _ = _box_body(space, (100, TOP - D - 10), (80, 40), 0.1 * rho0)
    heavy, heavy_shape = _box_body(space, (260, TOP - D - 30), (80, 40), 10.0 * rho0)
    heavy_shape.friction = 0.0
    _fill(fluid, D)
    world = World(space, fluid)
    spins, sinks, water, drafts, fastest = [], [], [], [], []
    for frame in range(180):
        world.step(DT)
        assert np.all(np.isfinite(fluid.positions))
        if frame >= 120:  # the last second
            fastest.append(float(np.abs(fluid.velocities).max()))
            spins.append(light.angular_velocity)
            sinks.append(light.velocity.y)
            near = np.abs(fluid.positions[:, 0] - light.position.x) < 100
            water.append(np.mean(np.square(fluid.velocities[near, 1])))
            # The surface in a strip beside the box, 10 px clear of it, away from the near wall.
            x = light.position.x
            lo = x + 50 if x < W / 2 else x - 110
            drafts.append(light.position.y + 20 - _surface_top(fluid, lo, lo + 60))
    assert np.isfinite(light.position).all() and np.isfinite(heavy.position).all()
    # On the floor: on at most a row of water (see the sinking test), or on the floor segment
    # itself, which pymunk lets a resting contact overlap by a fraction of a pixel (0.28 px).
    assert TOP - 1.1 * fluid.definition.spacing <= heavy.position.y + 20 <= TOP + 1.0
    # Afloat: less than half of it under the surface beside it (the wave at times leaves water on
    # its top), never sunk below it.
    s = fluid.definition.spacing
    assert -s <= float(np.mean(drafts)) <= 20.0
    # It rides the wave: its RMS vertical speed over the last second is that of the water within
    # 100 px of it (measured 0.7-1.2 times over start positions 1 px apart), its RMS spin under
    # 2 rad/s (0.4-1.4 measured); a runaway would be far above both.
    assert np.sqrt(np.mean(np.square(sinks))) < 2.0 * np.sqrt(np.mean(water))
    assert np.sqrt(np.mean(np.square(spins))) < 2.0
    # No runaway: a runaway particle runs at the speed cap, half a kernel radius a substep
    # (1,440 px/s); the wave's splashes at the walls reach 340-430 px/s in the last second.
    assert max(fastest) < 600


def test_a_very_light_box_floats_at_its_draft_in_still_water():
    """Archimedes at 0.1 ρ0: a box 80 × 40 px floats with a tenth of its height under the surface
    (4 px) within half a spacing, the resolution of a surface of particles (measured 1.7 px with
    numba, 2.1 with numpy; without the bodies' rows in the density it floats at 3.8)."""
    W, TOP, D = 360.0, 200.0, 84.0
    space, fluid = _tank(W, TOP, D)
    light, _ = _box_body(space, (W / 2, TOP - D - 10), (80, 40), 0.1 * fluid.definition.rest_density)
    _fill(fluid, D)
    world = World(space, fluid)
    draft = _settled_draft(world, light, 20.0, frames=180, settle=120)
    assert draft == pytest.approx(4.0, abs=0.5 * fluid.definition.spacing)


def test_feather_light_pinned_plank_hit_by_a_dam_break_stays_on_its_pivot():
    """A plank of 1/1000 the water's density on a PivotJoint under a dam break.

    The contact solve treats bodies as free, so the joint must win back what the water takes:
    the water cannot make a body faster than the particles' own speed cap, and a joint with a
    stiff error bias (70 % of its error fixed per 1/60 s, as the level builder uses) holds the
    pivot within a few particle spacings (measured 12.8 px). With pymunk's default bias (10 % per
    frame) the same plank drifts 47 px off its pivot (51 with ``FluidDef.fast()``): the control.
    """
    def run(error_bias):
        space = pymunk.Space()
        space.gravity = (0, G)
        fluid = Fluid(space, FluidDef(), bounds=(0, 0, 800, 400))
        plank = pymunk.Body()
        plank.position = (600, 300)
        shape = pymunk.Poly.create_box(plank, (10, 100))
        shape.density = 0.001 * fluid.definition.rest_density
        pivot = pymunk.PivotJoint(space.static_body, plank, (600, 300))
        if error_bias is not None:
            pivot.error_bias = error_bias
        space.add(plank, shape, pivot)
        fluid.add_box((0, 150, 280, 400))
        world = World(space, fluid)
        cap = 0.5 * fluid.h * fluid.definition.substeps / DT
        worst = 0.0
        for _ in range(240):
            world.step(DT)
            worst = max(worst, np.hypot(plank.position.x - 600, plank.position.y - 300))
            assert plank.velocity.length <= 2 * cap
        assert np.all(np.isfinite(fluid.positions))
        return worst

    stiff = run((1 - 0.7) ** 60)
    assert stiff < 4 * FluidDef().spacing
    assert run(None) > 3 * stiff  # the control drifts several times as far (3.7× measured)


# -- filters, sensors, contacts ----------------------------------------------------------------

def test_pymunk_filter_rule():
    everything = pymunk.ShapeFilter()
    assert filters_collide(everything, everything)
    assert not filters_collide(pymunk.ShapeFilter(categories=0b10), pymunk.ShapeFilter(mask=0b01))
    assert not filters_collide(pymunk.ShapeFilter(group=2), pymunk.ShapeFilter(group=2))
    assert filters_collide(pymunk.ShapeFilter(group=2), pymunk.ShapeFilter(group=3))


def _shelf_scene(shelf_filter=None, sensor=False, body_type=pymunk.Body.KINEMATIC):
    space = pymunk.Space()
    space.gravity = (0, G)
    fluid = Fluid(space, FluidDef(filter=pymunk.ShapeFilter(categories=0b100)), bounds=(0, 0, 300, 400))
    body = space.static_body if body_type == pymunk.Body.STATIC else pymunk.Body(body_type=body_type)
    # Wall to wall: water can only get below it through it.
    shelf = pymunk.Poly(body, [(-10, 200), (310, 200), (310, 212), (-10, 212)])
    if shelf_filter is not None:
        shelf.filter = shelf_filter
    shelf.sensor = sensor
    space.add(shelf) if body_type == pymunk.Body.STATIC else space.add(body, shelf)
    fluid.add_box((90, 100, 210, 160))
    world = World(space, fluid)
    touched = 0
    passed = np.zeros(fluid.count, dtype=bool)
    for _ in range(60):
        world.step(DT)
        touched = max(touched, fluid.contacts.count_of(shelf))
        passed |= fluid.positions[:, 1] > 212
    # Particles that got below the shelf in the second (water that fell through runs up the side
    # walls after it lands, so a few may be above it again at the end).
    below = int(np.count_nonzero(passed))
    return fluid, shelf, below, touched


@pytest.mark.parametrize("body_type", [pymunk.Body.KINEMATIC, pymunk.Body.STATIC])
def test_shape_whose_filter_excludes_the_fluid_lets_water_through(body_type):
    fluid, _, below, touched = _shelf_scene(None, body_type=body_type)
    assert below == 0 and touched > 0
    fluid, _, below, touched = _shelf_scene(pymunk.ShapeFilter(mask=0b011), body_type=body_type)
    assert below == fluid.count and touched == 0


def test_sensor_reports_particles_but_does_not_push_them():
    fluid, shelf, below, touched = _shelf_scene(sensor=True)
    assert below == fluid.count
    assert touched > 0
    fluid2, shelf2, _, _ = _shelf_scene(sensor=True)
    assert fluid2.contacts.impulse_of(shelf2).tolist() == [0.0, 0.0]


def test_contacts_count_particles_by_kind_and_touching_follows_the_particles():
    space = pymunk.Space()
    space.gravity = (0, G)
    kinds = (FluidKind("water"), FluidKind("poison"))
    fluid = Fluid(space, FluidDef(kinds=kinds), bounds=(0, 0, 300, 300))
    body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
    plate = pymunk.Segment(body, (-10, 250), (310, 250), 2.0)
    space.add(body, plate)
    fluid.add_box((30, 200, 150, 240), kind=0)
    fluid.add_box((150, 200, 270, 240), kind=1)
    world = World(space, fluid)
    for _ in range(90):
        world.step(DT)
    c = fluid.contacts
    k = c.index(plate)
    assert k >= 0 and c.shapes[k] is plate
    on_plate = fluid.touching == k
    assert c.counts[k].tolist() == [np.count_nonzero(on_plate & (fluid.kinds == 0)),
                                    np.count_nonzero(on_plate & (fluid.kinds == 1))]
    # The bottom layer rests on the plate: one row of particles of both kinds (packed up to a
    # radius apart along a wall), not the whole fluid.
    assert c.counts[k, 0] >= 10 and c.counts[k, 1] >= 10
    assert c.counts[k].sum() <= 300 / fluid.radius
    assert np.all(fluid.positions[on_plate, 1] < 250)
    assert np.all(fluid.positions[on_plate, 1] > 250 - 2 - 2 * fluid.radius)
    # The plate carries the water's weight: impulse per frame ≈ total particle mass × g × dt.
    assert c.impulse_of(plate)[1] == pytest.approx(fluid.count * fluid.mass * G * DT, rel=0.1)


# -- determinism -------------------------------------------------------------------------------

def test_scene_with_bodies_run_twice_is_bit_identical():
    def run():
        space, fluid = _tank(360, 300, 80)
        _box_body(space, (120, 190), (60, 30), 0.5)
        _fill(fluid, 80)
        b = pymunk.Body()
        b.position = (250, 180)
        c = pymunk.Circle(b, 20)
        c.density = 0.7
        space.add(b, c)
        _fill(fluid, 80)
        fluid.add_spout(SpoutDef(position=(180, 20), rate=120, speed=200, spread=math.radians(30)))
        world = World(space, fluid)
        for _ in range(90):
            world.step(DT)
        bodies = np.array([[*bb.position, bb.angle, *bb.velocity] for bb in space.bodies])
        return fluid.positions.copy(), fluid.velocities.copy(), fluid.touching.copy(), bodies

    a, b = run(), run()
    for x, y in zip(a, b):
        assert x.tobytes() == y.tobytes()


# -- compiled loops --------------------------------------------------------------------------

def _mixed_bodies_scene(solver="pbf"):
    """A tank with a box, a rounded box, a circle, a segment and a two-shape body in the water."""
    space, fluid = _tank(420, 300, 100, definition=FluidDef(solver=solver))
    _box_body(space, (80, 200), (50, 24), 0.5)
    _box_body(space, (160, 205), (40, 20), 0.8, radius=2.0)
    for kind, x in (("circle", 240), ("segment", 310), ("pair", 370)):
        body = pymunk.Body()
        body.position = (x, 200)
        if kind == "circle":
            shapes = [pymunk.Circle(body, 14)]
        elif kind == "segment":
            shapes = [pymunk.Segment(body, (-20, 0), (20, 0), 3.0)]
        else:
            shapes = [pymunk.Circle(body, 8, offset=(-12, 0)), pymunk.Poly.create_box(body, (16, 16))]
        for s in shapes:
            s.density = 0.6
        space.add(body, *shapes)
    _fill(fluid, 100)
    return space, fluid


@pytest.mark.parametrize("solver", ["pbf", "sph"])
def test_compiled_coupling_agrees_with_the_numpy_reference(solver):
    """The numba loops of the coupling (poses, contacts, friction and impulses, the contact-mass
    solve) and the numpy path give the same step from the same state, to rounding, with both
    solvers (PBF finds body contacts through its cell index, SPH through the grid)."""
    pytest.importorskip("numba", reason="compares the compiled loops with the numpy reference: numba is not installed")
    runs = []
    for compiled in (True, False):
        space, fluid = _mixed_bodies_scene(solver)  # the same start: the default backend
        world = World(space, fluid)
        for _ in range(40):  # both scenes identical (deterministic) until the switch below
            world.step(DT)
        fluid.use_backend("numba" if compiled else "numpy")  # every pass, walls included
        world.step(DT)
        bodies = np.array([[*b.position, b.angle, *b.velocity, b.angular_velocity] for b in space.bodies])
        runs.append((fluid.positions.copy(), fluid.velocities.copy(), bodies, fluid.contacts.counts.copy(),
                     fluid.contacts.impulses.copy()))
    (pa, va, ba, ca, ia), (pb, vb, bb, cb, ib) = runs
    assert np.count_nonzero(ca[-5:]) > 0  # the bodies are in the water
    np.testing.assert_allclose(pa, pb, rtol=0, atol=1e-9)
    np.testing.assert_allclose(va, vb, rtol=0, atol=1e-7)
    np.testing.assert_allclose(ba, bb, rtol=1e-9, atol=1e-9)
    assert ca.tolist() == cb.tolist()
    np.testing.assert_allclose(ia, ib, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("friction", [0.0, 1.0])
def test_moving_belt_carries_water_by_its_shape_friction(friction):
    """A kinematic belt sliding at 60 px/s under a puddle: Coulomb friction against the belt's
    own velocity drags the water along when the shape has friction, and not at all without.
    The puddle takes ~1.5 s to come up to the belt's speed (1 s: 42 px/s, 2 s: 59 px/s)."""
    space = pymunk.Space()
    space.gravity = (0, G)
    fluid = Fluid(space, FluidDef(friction=1.0), bounds=(0, 0, 2000, 400))
    belt = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
    belt.position = (1000, 300)
    belt.velocity = (60.0, 0.0)
    shape = pymunk.Poly.create_box(belt, (1800, 20))
    shape.friction = friction
    space.add(belt, shape)
    fluid.add_box((900, 250, 1000, 289))
    world = World(space, fluid)
    for _ in range(120):
        world.step(DT)
    on_belt = fluid.touching == fluid.contacts.index(shape)
    assert np.count_nonzero(on_belt) >= 10
    mean_vx = float(fluid.velocities[:, 0].mean())
    if friction:
        assert mean_vx == pytest.approx(60.0, abs=12.0)
    else:
        assert abs(mean_vx) < 3.0


def test_velocities_reach_bodies_the_same_in_a_space_that_sleeps_bodies():
    """A Space with sleeping enabled gets the bodies' velocities one by one (a batch write would
    wake every body); the water's push arrives exactly as through the batch write."""
    def run(sleep_time):
        space, fluid = _tank(TANK_W, TANK_TOP, TANK_D)
        space.sleep_time_threshold = sleep_time
        body, _ = _box_body(space, (TANK_W / 2, TANK_TOP - TANK_D - 10), (BOX_W, BOX_H),
                            0.5 * fluid.definition.rest_density)
        _fill(fluid, TANK_D)
        world = World(space, fluid)
        for _ in range(20):
            world.step(DT)
        return np.array([*body.position, body.angle, *body.velocity, body.angular_velocity])

    batch, one_by_one = run(float("inf")), run(10.0)
    assert abs(batch[4]) > 1.0  # the body is moving in the water
    assert batch.tobytes() == one_by_one.tobytes()


def test_box_floats_at_its_draft_with_the_sph_solver_too():
    """The coupling does not depend on the solver: with Müller SPH (its own substeps and
    collision pass) a box of half the water's density floats half submerged."""
    space, fluid = _tank(TANK_W, TANK_TOP, TANK_D, definition=FluidDef(solver="sph"))
    body, _ = _box_body(space, (TANK_W / 2, TANK_TOP - TANK_D), (BOX_W, BOX_H), 0.5 * fluid.definition.rest_density)
    _fill(fluid, TANK_D)
    draft = _settled_draft(World(space, fluid), body, BOX_H / 2)
    assert draft == pytest.approx(0.5 * BOX_H, rel=0.15)
    assert abs(body.angle) < 0.2


def test_contacts_find_a_shape_by_identity_among_many():
    """``FluidContacts.index`` is a lookup by identity: right for every shape, −1 for one the
    fluid does not see, and it keeps working when two shapes are equal but not the same."""
    from liquidplay.fluid.contacts import FluidContacts

    body = pymunk.Body(body_type=pymunk.Body.STATIC)
    shapes = tuple(pymunk.Segment(body, (k, 0), (k, 10), 1) for k in range(500))
    c = FluidContacts(shapes, np.zeros((500, 1), np.int64), np.zeros((500, 2)), np.zeros(0, np.intp))
    assert [c.index(s) for s in shapes] == list(range(500))
    assert c.index(pymunk.Segment(body, (0, 0), (0, 10), 1)) == -1
    assert c.count_of(shapes[7]) == 0 and c.impulse_of(shapes[7]).tolist() == [0.0, 0.0]


def test_the_contact_report_follows_the_spaces_shapes_from_step_to_step():
    """The fluid shares its shapes tuple and row index between steps while the walls, bodies
    and sensors stay the same; when they change (a dig swaps terrain segments, a body is
    added) the report lists exactly the Space's shapes again and finds each by identity."""
    from liquidplay.terrain import Terrain

    space = pymunk.Space()
    space.gravity = (0, 500)
    grid = np.zeros((60, 100), np.uint8)
    grid[40:, :] = 1
    terrain = Terrain(grid, cell_size=2.0)
    terrain.attach(space)
    fluid = Fluid(space, FluidDef(), bounds=(0, 0, 200, 120))
    fluid.add_box((20, 40, 180, 78))
    for _ in range(20):
        fluid.step(1 / 60)
    first = fluid.contacts
    fluid.step(1 / 60)
    second = fluid.contacts
    assert second.shapes is first.shapes and second._rows is first._rows
    assert sum(second.count_of(s) for s in terrain.shapes()) > 0
    old = set(terrain.shapes())
    terrain.dig([(60.0, 82.0), (140.0, 82.0)], radius=6.0)
    box = pymunk.Body(1.0, 100.0)
    box.position = (100, 20)
    space.add(box, pymunk.Poly.create_box(box, (10, 10)))
    fluid.step(1 / 60)
    third = fluid.contacts
    assert third.shapes is not second.shapes
    seen = [s for s in space.shapes if not s.sensor]
    assert sorted(map(id, third.shapes)) == sorted(map(id, seen))
    assert [third.index(s) for s in third.shapes] == list(range(len(third.shapes)))
    gone = [s for s in old if s not in set(terrain.shapes())]
    assert gone and all(third.index(s) == -1 for s in gone)


def test_the_bodies_constants_read_through_chipmunk_equal_pymunks_properties():
    """``BodyCoupling`` reads each body's centre of gravity, mass, moment and type, and each
    shape's friction, through the Chipmunk calls pymunk's properties make (a fast path) when
    pymunk has them. Both reads give the same figures, for a dynamic box off its centre, a body
    that cannot turn (infinite moment) and a kinematic one, and both follow the user's changes."""
    space = pymunk.Space()
    space.gravity = (0, G)
    fluid = Fluid(space, FluidDef(backend="numpy"), bounds=(0, 0, 300, 300))
    fluid.add_box((0, 200, 300, 300))
    off = pymunk.Body(50.0, 900.0)
    off.center_of_gravity = (3.0, -2.0)
    stiff = pymunk.Body(20.0, math.inf)
    kinematic = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
    shapes = []
    for k, body in enumerate((off, stiff, kinematic)):
        body.position = (60.0 + 90.0 * k, 200.0)
        shape = pymunk.Poly.create_box(body, (30, 20))
        shape.friction = 0.2 + 0.3 * k
        shapes.append(shape)
        space.add(body, shape)
    fluid.step(DT)
    coupling = fluid._coupling
    # pymunk 7 (pyproject's range) exposes the handles; a pymunk without them takes the property
    # read only, which this test would then have to cover alone.
    assert coupling._handles is not None

    def same():
        fast, slow = coupling._read_constants(), coupling._read_constants_by_property()
        for a, b in zip(fast, slow):
            assert np.array_equal(a, b)
        return fast

    cog, inv_m, inv_i, friction = same()
    assert cog[0] == 3.0 - 2.0j and inv_m[0] == 1 / 50.0 and inv_i[1] == 0.0 and inv_m[2] == 0.0
    assert np.allclose(friction, [0.2, 0.5, 0.8])
    off.mass = 80.0
    shapes[1].friction = 0.9
    _, inv_m, _, friction = same()
    assert inv_m[0] == 1 / 80.0 and friction[1] == 0.9
