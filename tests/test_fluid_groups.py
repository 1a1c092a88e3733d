"""Particle groups: handles by stable id, rigid and elastic shapes (shape matching)."""

import numpy as np
import pymunk
import pytest

from liquidplay.fluid import Fluid, FluidDef
from tests.conftest import BACKENDS

FRAME = 1 / 60


def _members(fluid: Fluid, group) -> np.ndarray:
    """(k, 2) positions of the group's particles in id order."""
    idx = group.indices()
    return fluid.positions[idx][np.argsort(fluid.ids[idx])]


def _pair_distances(p: np.ndarray) -> np.ndarray:
    d = np.linalg.norm(p[:, None] - p[None], axis=2)
    return d[np.triu_indices(len(p), 1)]


def _floor_scene(backend: str):
    space = pymunk.Space()
    space.gravity = (0, 980)
    space.add(pymunk.Segment(space.static_body, (0, 360), (400, 360), 3))
    return space, Fluid(space, FluidDef(backend=backend, bounds=(0, 0, 400, 400)))


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_rigid_group_keeps_every_pair_distance_through_a_fall_and_a_collision(backend):
    space, fluid = _floor_scene(backend)
    template = pymunk.Body(body_type=pymunk.Body.STATIC)
    template.position, template.angle = (200, 80), 0.5
    box = fluid.create_group(shape=pymunk.Poly.create_box(template, (60, 36)), flags="rigid")
    fluid.add_box((20, 300, 120, 355))  # some water on the floor beside it
    d0 = _pair_distances(_members(fluid, box))
    worst = 0.0
    lowest = 0.0
    sinking = []
    for frame in range(180):
        fluid.step(FRAME)
        p = _members(fluid, box)
        worst = max(worst, float(np.abs(_pair_distances(p) / d0 - 1).max()))
        lowest = max(lowest, float(p[:, 1].max()))
        if frame >= 150:
            sinking.append(fluid.velocities[box.indices(), 1].mean())
    assert worst < 1e-3
    (cx, cy), _ = box.pose()
    # It fell ~250 px and came to rest on the segment (surface at 357 + a particle radius): it
    # still rocks as it slides along the floor (its members' mean fall speed swings between
    # about −1 and 10 px/s from frame to frame), so the speed is averaged over the last half second.
    assert lowest > 350 and cy > 300
    assert abs(np.mean(sinking)) < 10
    assert box.count == 60


def _momenta(fluid: Fluid):
    """Momentum, angular momentum about the centre, and the kinetic energy of the motion relative
    to the rigid motion with those momenta."""
    x, v = fluid.positions, fluid.velocities
    r = x - x.mean(axis=0)
    ang = float((r[:, 0] * v[:, 1] - r[:, 1] * v[:, 0]).sum())
    omega = ang / float((r ** 2).sum())
    rigid = v.mean(axis=0) + omega * np.stack((-r[:, 1], r[:, 0]), axis=1)
    return v.sum(axis=0), ang, 0.5 * fluid.mass * float(((v - rigid) ** 2).sum())


@pytest.mark.parametrize("flags", ["rigid", "elastic"])
def test_a_group_alone_conserves_momentum_and_angular_momentum(flags):
    """Rigid groups never gain kinetic energy; an elastic one turns its deformation into motion
    and back, and damping wears the motion relative to its rigid fit down."""
    # XSPH off: it brakes rotation itself (its pair terms lie along the velocity difference).
    fluid = Fluid(pymunk.Space(), FluidDef(bounds=(-5000, -5000, 5000, 5000), xsph=0.0))
    group = fluid.create_group(box=(-30, -20, 30, 20), flags=flags, stiffness=0.5, damping=0.2)
    rng = np.random.default_rng(2)
    p = fluid.positions
    spin = 4.0 * np.stack((-p[:, 1], p[:, 0]), axis=1)
    fluid.add_velocity((30, -10) + spin + rng.normal(0, 40, p.shape))
    fluid.set_positions(np.arange(fluid.count), p + rng.normal(0, 0.8, p.shape))  # a little deformed
    fluid.step(FRAME)
    m0, l0, wobble0 = _momenta(fluid)
    e = fluid.kinetic_energy()
    for _ in range(60):
        fluid.step(FRAME)
        m, ang, wobble = _momenta(fluid)
        np.testing.assert_allclose(m, m0, rtol=1e-9, atol=1e-6)
        # The group pass conserves it to rounding; the density projection between the jelly's
        # squeezed neighbours moves it by ~1e-4 a frame.
        assert ang == pytest.approx(l0, rel=1e-6 if flags == "rigid" else 5e-3)
        if flags == "rigid":
            assert fluid.kinetic_energy() <= e * (1 + 1e-9) and wobble < 1e-9 * e
            e = fluid.kinetic_energy()
    if flags == "elastic":
        assert wobble < 0.2 * wobble0
    assert group.count == fluid.count


def _jelly(backend: str, damping: float):
    """A 60 px jelly square dropped 140 px onto the floor: (rebound px, area error, residual / size)."""
    space = pymunk.Space()
    space.gravity = (0, 980)
    fluid = Fluid(space, FluidDef(backend=backend, bounds=(0, 0, 300, 400)))
    jelly = fluid.create_group(box=(120, 200, 180, 260), flags="elastic", stiffness=0.5, damping=damping)
    rest = _members(fluid, jelly)
    x, y = rest.T
    on_edge = np.isclose(x, x.min()) | np.isclose(x, x.max()) | np.isclose(y, y.min()) | np.isclose(y, y.max())
    c0 = rest.mean(axis=0)
    ring = np.flatnonzero(on_edge)[np.argsort(np.arctan2(*(rest[on_edge] - c0).T[::-1]))]

    def area(p):
        px, py = p[ring].T
        return 0.5 * abs(np.dot(px, np.roll(py, 1)) - np.dot(py, np.roll(px, 1)))

    heights = []
    for _ in range(240):
        fluid.step(FRAME)
        heights.append(_members(fluid, jelly)[:, 1].mean())
    heights = np.array(heights)
    impact = int(np.argmax(heights[:60]))
    rebound = heights[impact] - heights[impact:impact + 40].min()
    p = _members(fluid, jelly)
    # Residual of the best rigid fit of the rest square, computed here on its own (Kabsch in 2D).
    q = (rest - c0) @ [1, 1j]
    z = (p - p.mean(axis=0)) @ [1, 1j]
    rot = np.sum(z * np.conj(q))
    residual = np.sqrt(np.mean(np.abs(z - rot / abs(rot) * q) ** 2)) / 60
    return rebound, area(p) / area(rest) - 1, residual


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_jelly_square_returns_to_its_rest_shape_and_bounces_less_with_more_damping(backend):
    lively, area_err, residual = _jelly(backend, damping=0.0)
    damped, area_err_d, residual_d = _jelly(backend, damping=0.5)
    assert abs(area_err) < 0.05 and abs(area_err_d) < 0.05
    assert residual < 0.05 and residual_d < 0.05
    assert lively > 5  # it does bounce
    assert damped < 0.8 * lively


def test_groups_follow_their_particles_by_id_and_can_be_destroyed():
    space, fluid = _floor_scene("numpy")
    a = fluid.create_group(box=(50, 100, 110, 160))
    b = fluid.create_group(circle=((250, 100), 30), flags="rigid")
    water = fluid.add_box((150, 200, 250, 300))
    ids_a, ids_b = a.particles.copy(), b.particles.copy()
    for _ in range(20):
        fluid.step(FRAME)  # the arrays are reordered at every substep
    np.testing.assert_array_equal(a.particles, ids_a)
    np.testing.assert_array_equal(b.particles, ids_b)
    assert fluid.groups == (a, b)
    a.destroy(remove_particles=False)
    assert not a.alive and fluid.count == len(ids_a) + len(ids_b) + len(water)
    b.destroy()
    assert fluid.groups == () and fluid.count == len(ids_a) + len(water)
    assert not set(ids_b) & set(fluid.ids.tolist())
    with pytest.raises(ValueError, match="destroyed"):
        b.split()


def test_two_rigid_groups_joined_move_as_one_and_split_apart_again():
    fluid = Fluid(pymunk.Space(), FluidDef(bounds=(-2000, -2000, 2000, 2000)))
    a = fluid.create_group(box=(0, 0, 30, 30), flags="rigid")
    b = fluid.create_group(box=(60, 0, 90, 30), flags="rigid")
    ids_a, ids_b = a.particles.copy(), b.particles.copy()
    fluid.add_velocity(np.where(np.isin(fluid.ids, ids_a)[:, None], (0, 50), (0, -50)))  # a torque
    assert a.join(b) is a and not b.alive
    d0 = _pair_distances(_members(fluid, a))
    for _ in range(30):
        fluid.step(FRAME)
    assert np.abs(_pair_distances(_members(fluid, a)) / d0 - 1).max() < 1e-9
    assert abs(a.pose()[1]) > 0.3  # the pair spins as one body
    parts = a.split()
    assert parts[0] is a and len(parts) == 2
    assert sorted(map(tuple, (p.particles for p in parts))) == sorted([tuple(ids_a), tuple(ids_b)])
    assert parts[1].flags == {"rigid"}


def test_a_bar_cut_in_two_splits_into_its_pieces():
    fluid = Fluid(pymunk.Space(), FluidDef(bounds=(0, 0, 400, 400)))
    bar = fluid.create_group(box=(100, 100, 220, 118), flags="elastic")
    assert bar.split() == [bar]
    idx = bar.indices()
    x = fluid.positions[idx, 0]
    fluid.remove(idx[(x > 150) & (x < 162)])  # cut out two columns
    right, left = bar.split()  # largest first: 10 columns of 3 on the right, 8 on the left
    assert right is bar and right.count == 30 and left.count == 24
    assert fluid.positions[right.indices(), 0].min() > 160 > fluid.positions[left.indices(), 0].max()


@pytest.mark.parametrize("kwargs, match", [
    (dict(box=(0, 0, 60, 60), flags="wobbly"), "flags"),
    (dict(box=(0, 0, 60, 60), flags=("rigid", "elastic")), "flags"),
    (dict(box=(0, 0, 60, 60), flags="elastic", stiffness=0.0), r"stiffness.*\(0, 1\]"),
    (dict(box=(0, 0, 60, 60), flags="elastic", stiffness=1.5), "stiffness"),
    (dict(box=(0, 0, 60, 60), flags="elastic", damping=-0.1), r"damping.*\[0, 1\]"),
    (dict(box=(10, 10, 12, 12)), "no particles"),
    (dict(box=(900, 900, 990, 990)), "no particles"),
    (dict(circle=((50, 50), 20), box=(0, 0, 60, 60)), "exactly one"),
    (dict(), "exactly one"),
    (dict(box=(0, 0, 60, 60), kind=3), "kind"),
    (dict(shape="square"), "shape"),
])
def test_create_group_refuses_bad_input_and_builds_nothing(kwargs, match):
    fluid = Fluid(pymunk.Space(), FluidDef(bounds=(0, 0, 400, 400)))
    with pytest.raises(ValueError, match=match):
        fluid.create_group(**kwargs)
    assert fluid.count == 0 and fluid.groups == ()


def _rows_level() -> dict:
    import json
    from pathlib import Path

    return json.loads((Path(__file__).parent / "data" / "rows_level.json").read_text("utf-8"))


def test_a_level_pool_can_be_a_jelly_or_a_rigid_block():
    from liquidplay.build import build_scene
    from liquidplay.level import parse_level

    data = _rows_level()
    box = data["pools"][0]["box"]
    data["pools"] = [{"fluid": "water", "box": box, "group": "elastic", "stiffness": 0.7, "damping": 0.3}]
    fluid = build_scene(parse_level(data), backend="numpy").fluid
    (jelly,) = fluid.groups
    assert jelly.flags == {"elastic"} and jelly.stiffness == 0.7 and jelly.damping == 0.3
    assert jelly.count == fluid.count > 0
    data["pools"][0] = {"fluid": "water", "box": box, "group": "rigid"}
    assert build_scene(parse_level(data), backend="numpy").fluid.groups[0].flags == {"rigid"}


@pytest.mark.parametrize("extra, match", [
    ({"group": "wobbly"}, r"pools\[0\]\.group"),
    ({"group": "rigid", "stiffness": 0.5}, r"pools\[0\]\.stiffness.*elastic"),
    ({"stiffness": 0.5}, r"pools\[0\]\.stiffness"),
    ({"group": "elastic", "stiffness": 0}, r"pools\[0\]\.stiffness.*\(0, 1\]"),
    ({"group": "elastic", "damping": 1.5}, r"pools\[0\]\.damping.*\[0, 1\]"),
])
def test_a_level_with_a_bad_pool_group_is_refused_with_its_path(extra, match):
    from liquidplay.level import LevelError, parse_level

    data = _rows_level()
    data["pools"][0].update(extra)
    with pytest.raises(LevelError, match=match):
        parse_level(data)
