"""Flow primitives against potential-flow theory: speeds, fluxes, circulation, confinement, drag."""

from __future__ import annotations

import math

import numpy as np
import pymunk
import pytest

from liquidplay.fields import (
    BoxRegion,
    CircleRegion,
    FanFlow,
    Fields,
    SourceFlow,
    UniformFlow,
    VortexFlow,
    flow_velocity,
)


def _circle(center, radius, n=4000):
    """Points, outward unit normals and arc-length weights of a circle (midpoint rule)."""
    t = (np.arange(n) + 0.5) * (2.0 * math.pi / n)
    normal = np.stack((np.cos(t), np.sin(t)), axis=1)
    pts = np.asarray(center, dtype=float) + radius * normal
    return pts, normal, np.full(n, 2.0 * math.pi * radius / n)


def _flux(fields, center, radius):
    pts, normal, ds = _circle(center, radius)
    u = fields.velocity_at(pts)
    return float(np.sum(np.einsum("ij,ij->i", u, normal) * ds))


def _circulation(fields, center, radius):
    pts, normal, ds = _circle(center, radius)
    tangent = np.stack((-normal[:, 1], normal[:, 0]), axis=1)
    u = fields.velocity_at(pts)
    return float(np.sum(np.einsum("ij,ij->i", u, tangent) * ds))


def test_particle_released_at_rest_in_vortex_circles_at_analytic_speed():
    gamma = 60000.0
    fields = Fields([VortexFlow(center=(0.0, 0.0), circulation=gamma, core_radius=5.0)])
    x = np.array([[120.0, 0.0]])
    v = np.zeros((1, 2))
    dt = 1.0 / 240.0
    for _ in range(int(2.0 / dt)):
        v += fields.apply_to_particles(x, v, dt, relaxation_time=0.05)
        x += v * dt
    r = float(np.hypot(*x[0]))
    speed = float(np.hypot(*v[0]))
    expected = gamma / (2.0 * math.pi * r)
    assert speed == pytest.approx(expected, rel=0.10)
    # It circles: the velocity is (almost) tangential, and it went round more than once.
    radial = float(np.dot(v[0], x[0]) / r)
    assert abs(radial) < 0.1 * speed
    assert 60.0 < r < 250.0


@pytest.mark.parametrize("radius", [20.0, 55.0, 200.0])
def test_source_flux_through_circles_equals_strength(radius):
    q = 30000.0
    fields = Fields([SourceFlow(center=(10.0, -5.0), strength=q, core_radius=8.0)])
    assert _flux(fields, (10.0, -5.0), radius) == pytest.approx(q, rel=1e-3)
    # A circle that encloses the source off-centre carries the same flux (Gauss).
    assert _flux(fields, (10.0 + 0.5 * radius, -5.0), radius) == pytest.approx(q, rel=1e-3)


def test_sink_flux_is_negative_strength():
    fields = Fields([SourceFlow(center=(0.0, 0.0), strength=-5000.0, core_radius=2.0)])
    assert _flux(fields, (0.0, 0.0), 40.0) == pytest.approx(-5000.0, rel=1e-3)


def test_source_flux_through_loop_enclosing_nothing_is_zero():
    q = 30000.0
    fields = Fields([SourceFlow(center=(0.0, 0.0), strength=q, core_radius=8.0)])
    for center, radius in [((300.0, 0.0), 50.0), ((0.0, -120.0), 100.0)]:
        assert abs(_flux(fields, center, radius)) < 1e-3 * q


def test_source_speed_stays_finite_inside_core():
    fields = Fields([SourceFlow(center=(0.0, 0.0), strength=1000.0, core_radius=10.0)])
    pts = np.array([[0.0, 0.0], [1e-9, 0.0], [5.0, 0.0], [10.0, 0.0]])
    speed = np.hypot(*fields.velocity_at(pts).T)
    assert np.all(np.isfinite(speed))
    assert speed[0] == 0.0
    # Rankine core: linear in r inside, continuous at the core radius.
    assert speed[2] == pytest.approx(0.5 * speed[3])
    assert speed[3] == pytest.approx(1000.0 / (2.0 * math.pi * 10.0))


def test_vortex_circulation_equals_gamma_and_is_source_free():
    fields = Fields([VortexFlow(center=(3.0, 4.0), circulation=-7000.0, core_radius=5.0)])
    assert _circulation(fields, (3.0, 4.0), 30.0) == pytest.approx(-7000.0, rel=1e-3)
    assert abs(_flux(fields, (3.0, 4.0), 30.0)) < 1e-6 * 7000.0


def test_primitives_superpose_by_addition():
    flows = [
        UniformFlow(velocity=(30.0, -10.0)),
        SourceFlow(center=(50.0, 50.0), strength=8000.0),
        VortexFlow(center=(-40.0, 20.0), circulation=20000.0),
        FanFlow(position=(0.0, 0.0), direction=math.pi / 2, speed=200.0, spread=1.2, range=300.0),
    ]
    rng = np.random.default_rng(3)
    pts = rng.uniform(-200.0, 200.0, size=(500, 2))
    total = Fields(flows).velocity_at(pts)
    expected = sum(flow_velocity(f, pts) for f in flows)
    np.testing.assert_allclose(total, expected, rtol=1e-12, atol=1e-12)
    # Fluxes add too: source inside, uniform and vortex carry none through a closed loop.
    assert _flux(Fields(flows[:3]), (50.0, 50.0), 25.0) == pytest.approx(8000.0, rel=1e-3)


def test_flow_confined_to_box_region_is_zero_outside():
    box = BoxRegion(0.0, 0.0, 100.0, 50.0)
    fields = Fields([UniformFlow(velocity=(40.0, 0.0), region=box)])
    u = fields.velocity_at(np.array([[50.0, 25.0], [150.0, 25.0], [50.0, -1.0]]))
    assert u.tolist() == [[40.0, 0.0], [0.0, 0.0], [0.0, 0.0]]


def test_flow_confined_to_circle_region_is_zero_outside():
    disc = CircleRegion(center=(0.0, 0.0), radius=60.0)
    fields = Fields([VortexFlow(circulation=10000.0, region=disc)])
    u = fields.velocity_at(np.array([[30.0, 0.0], [61.0, 0.0]]))
    assert np.hypot(*u[0]) == pytest.approx(10000.0 / (2.0 * math.pi * 30.0))
    assert u[1].tolist() == [0.0, 0.0]


def test_disabled_field_gives_zero_and_can_be_switched_back_on():
    fields = Fields([VortexFlow(circulation=10000.0, name="swirl"), UniformFlow(enabled=False)])
    pts = np.array([[30.0, 0.0], [0.0, 80.0]])
    on = fields.velocity_at(pts)
    fields.set_enabled("swirl", False)
    assert np.all(fields.velocity_at(pts) == 0.0)
    assert np.all(fields.apply_to_particles(pts, np.ones((2, 2)), 0.01, 0.1) == 0.0)
    fields.set_enabled(0, True)
    np.testing.assert_array_equal(fields.velocity_at(pts), on)


def test_fan_blows_along_axis_inside_cone_and_fades_with_distance():
    fan = FanFlow(position=(0.0, 0.0), direction=0.0, speed=300.0, spread=math.radians(60.0), range=400.0,
                  falloff=1.0)
    fields = Fields([fan])
    pts = np.array([[100.0, 0.0], [300.0, 20.0], [-100.0, 0.0], [100.0, 100.0], [500.0, 0.0]])
    u = fields.velocity_at(pts)
    assert u[0].tolist() == pytest.approx([300.0 * 0.75, 0.0])
    r = math.hypot(300.0, 20.0)
    assert u[1].tolist() == pytest.approx([300.0 * (1.0 - r / 400.0), 0.0])
    # Behind the fan, outside the cone (45° > 30°) and beyond its range: still air.
    assert np.all(u[2:] == 0.0)
    # The falloff is the exponent of (1 − r/range).
    steep = Fields([FanFlow(position=(0.0, 0.0), direction=0.0, speed=300.0, spread=math.radians(60.0),
                            range=400.0, falloff=2.0)])
    assert steep.velocity_at(pts[:1])[0].tolist() == pytest.approx([300.0 * 0.75**2, 0.0])


def test_particles_outside_every_field_are_not_braked():
    fields = Fields([UniformFlow(velocity=(100.0, 0.0), region=BoxRegion(0.0, 0.0, 10.0, 10.0))])
    pts = np.array([[5.0, 5.0], [50.0, 50.0]])
    v = np.array([[0.0, 0.0], [-30.0, 7.0]])
    dv = fields.apply_to_particles(pts, v, dt=0.1, relaxation_time=0.1)
    assert dv[0, 0] == pytest.approx(100.0 * (1.0 - math.exp(-1.0)))
    assert dv[1].tolist() == [0.0, 0.0]


def _plank_space(angle):
    space = pymunk.Space()
    body = pymunk.Body()
    body.angle = angle
    shape = pymunk.Poly.create_box(body, (100.0, 4.0))
    shape.density = 1e-3
    space.add(body, shape)
    return space, body


def test_plank_broadside_to_wind_gets_flat_plate_force_and_no_torque():
    rho, wind = 1e-4, 200.0
    space, body = _plank_space(math.pi / 2.0)  # long side across a wind blowing +x
    Fields([UniformFlow(velocity=(wind, 0.0))]).apply_to_bodies(space, air_density=rho)
    expected = 0.5 * rho * 2.0 * wind * wind * 100.0
    assert body.force.x == pytest.approx(expected, rel=1e-9)
    assert body.force.y == pytest.approx(0.0, abs=1e-9 * expected)
    assert body.torque == pytest.approx(0.0, abs=1e-6 * expected)


def test_tilted_plank_in_wind_is_pushed_downwind_and_turns_broadside():
    space, body = _plank_space(math.radians(20.0))
    pivot = pymunk.PivotJoint(space.static_body, body, (0.0, 0.0))
    space.add(pivot)
    fields = Fields([UniformFlow(velocity=(300.0, 0.0))])
    fields.apply_to_bodies(space, air_density=1e-4)
    assert body.force.x > 0.0
    assert abs(body.torque) > 0.0
    # Released on a pivot, the centre of pressure ahead of the centre swings it broadside.
    max_turn = 0.0
    for _ in range(240):
        fields.apply_to_bodies(space, air_density=1e-4)
        space.step(1 / 120)
        max_turn = max(max_turn, abs(math.sin(body.angle)))
    assert max_turn > math.sin(math.radians(70.0))


def test_body_moving_with_the_wind_feels_no_force():
    space, body = _plank_space(0.7)
    body.velocity = (150.0, -20.0)
    Fields([UniformFlow(velocity=(150.0, -20.0))]).apply_to_bodies(space)
    assert body.force.length == pytest.approx(0.0, abs=1e-12)


def _body_with(*make_shapes):
    """A dynamic body at the origin with the shapes ``make(body)`` of each maker."""
    space = pymunk.Space()
    body = pymunk.Body()
    space.add(body)
    for make in make_shapes:
        shape = make(body)
        shape.density = 1e-3
        space.add(shape)
    return space, body


def test_a_segment_along_the_wind_feels_only_skin_friction_and_a_circle_its_drag():
    """A two-sided plate edge-on to the wind takes ½ ρ C_f U² L along it, downwind; a circle
    ½ ρ C_D (2r) U² at its centre (no torque)."""
    rho, wind = 1e-4, 200.0
    space, body = _body_with(lambda b: pymunk.Segment(b, (-50.0, 0.0), (50.0, 0.0), 1.0))
    Fields([UniformFlow(velocity=(wind, 0.0))]).apply_to_bodies(space, air_density=rho, friction_coefficient=0.05)
    assert body.force.x == pytest.approx(0.5 * rho * 0.05 * wind**2 * 100.0, rel=1e-9)
    assert body.force.y == pytest.approx(0.0, abs=1e-12)
    space, body = _body_with(lambda b: pymunk.Circle(b, 15.0))
    Fields([UniformFlow(velocity=(0.0, -wind))]).apply_to_bodies(space, air_density=rho, circle_drag_coefficient=1.2)
    assert body.force.y == pytest.approx(-0.5 * rho * 1.2 * 30.0 * wind**2, rel=1e-9)
    assert body.force.x == pytest.approx(0.0, abs=1e-12) and body.torque == pytest.approx(0.0, abs=1e-9)


def test_a_wedge_nose_into_the_wind_is_pushed_by_its_windward_faces_only():
    """A triangle, apex upwind (a = 40 px long, base 2b = 60 px): its two slanted faces, length
    ℓ = √(a² + b²), each take ½ ρ C_N (U b/ℓ)² ℓ along their normal, x-part × b/ℓ, so
    F_x = ρ C_N U² b³/ℓ² in all (without skin friction); the base lies in the wake. Counting the
    base instead gives ρ C_N U² b, counting every face the sum of both."""
    rho, wind, a, b = 1e-4, 200.0, 40.0, 30.0
    space, body = _body_with(lambda s: pymunk.Poly(s, [(-a, 0.0), (0.0, -b), (0.0, b)]))
    Fields([UniformFlow(velocity=(wind, 0.0))]).apply_to_bodies(space, air_density=rho, friction_coefficient=0.0)
    assert body.force.x == pytest.approx(rho * 2.0 * wind**2 * b**3 / (a * a + b * b), rel=1e-9)
    assert body.force.y == pytest.approx(0.0, abs=1e-9 * body.force.x)


def test_a_plank_spinning_in_still_air_is_braked_without_being_pushed():
    """Drag on a body turning in still air opposes the turn (it takes energy: τ ω < 0) and, the
    plank being symmetric about its centre, sums to no force."""
    for w, angle in ((2.0, 0.3), (-2.0, 0.3), (2.0, 0.3 + math.pi / 2)):  # lying, then standing
        space, body = _plank_space(angle)
        body.angular_velocity = w
        Fields([UniformFlow(velocity=(0.0, 0.0))]).apply_to_bodies(space, air_density=1e-4)
        assert body.torque * w < 0.0
        assert body.force.length == pytest.approx(0.0, abs=1e-9 * abs(body.torque))
