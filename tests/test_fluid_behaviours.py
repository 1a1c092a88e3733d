"""Per-particle behaviours beside the solver: lifetimes and colour mixing."""

import math

import numpy as np
import pymunk
import pytest

from liquidplay.fluid import Fluid, FluidDef, FluidKind
from liquidplay.fluid.behaviours import rest_pair_weight
from tests.conftest import BACKENDS

FRAME = 1 / 60
STEAM = FluidKind("steam", -0.3, lifetime=0.5)


def _tank(backend: str, kinds=(FluidKind(), STEAM), gravity=(0, 980)) -> tuple[pymunk.Space, Fluid]:
    """A 300 × 200 box whose floor and sides are segments (so particles touch shapes)."""
    space = pymunk.Space()
    space.gravity = gravity
    for a, b in (((10, 210), (310, 210)), ((10, 10), (10, 210)), ((310, 10), (310, 210))):
        space.add(pymunk.Segment(space.static_body, a, b, 2))
    return space, Fluid(space, FluidDef(backend=backend, kinds=kinds, bounds=(0, 0, 320, 240)))


@pytest.mark.parametrize("backend", BACKENDS)
def test_the_count_follows_the_lifetimes_exactly(backend):
    space, fluid = _tank(backend)
    fluid.add_box((20, 100, 300, 205))
    n = fluid.count
    rng = np.random.default_rng(1)
    frames_to_live = rng.integers(1, 90, n)  # whole frames, so the expected count is integer arithmetic
    frames_to_live[::7] = 0  # forever
    fluid.set_lifetimes(np.arange(n), frames_to_live * FRAME)
    death = {int(i): (int(k) if k else math.inf) for i, k in zip(fluid.ids, frames_to_live)}
    converted = None
    for frame in range(1, 121):
        if frame == 30:
            # Later arrivals: steam lives 0.5 s (30 frames) from its creation...
            new = fluid.add_particles([(150.0, 30.0 + 6 * k) for k in range(5)], kind=1)
            death.update({int(i): 30 + 30 - 1 for i in new})
            # ...and water turned into steam from its conversion (its own lifetime is replaced).
            alive = [i for i, pid in enumerate(fluid.ids) if death[int(pid)] > 80]
            converted = fluid.ids[alive[:10]].copy()
            fluid.set_kinds(alive[:10], 1)
            death.update({int(i): 29 + 30 for i in converted})
        fluid.step(FRAME)
        expected = sorted(pid for pid, d in death.items() if d > frame)
        assert sorted(fluid.ids.tolist()) == expected, f"frame {frame}"
        # The batch removal keeps every per-particle array parallel to the ids.
        c = fluid.contacts
        assert len(fluid.touching) == len(fluid.kinds) == len(fluid.positions) == fluid.count
        per_shape = np.bincount(fluid.touching[fluid.touching >= 0], minlength=len(c.shapes))
        np.testing.assert_array_equal(c.counts.sum(axis=1), per_shape[: len(c.shapes)])
    assert fluid.expired.sum() == sum(1 for d in death.values() if d <= 120)
    assert fluid.expired[1] == 15  # 5 emitted and 10 converted steam particles
    assert not set(converted.tolist()) & set(fluid.ids.tolist())


def test_a_kind_lifetime_counts_from_creation_and_reactions_can_cancel_it():
    space, fluid = _tank("numpy")
    ids = fluid.add_particles([(100.0, 100.0), (140.0, 100.0)], kind=1)
    assert fluid.lifetimes == pytest.approx([0.5, 0.5])
    fluid.step(FRAME)
    fluid.set_kinds([1], 0)  # back to water: forever
    for _ in range(40):
        fluid.step(FRAME)
    assert fluid.ids.tolist() == [ids[1]] and fluid.lifetimes[0] == math.inf


def test_a_fluid_without_lifetimes_or_mixing_allocates_nothing():
    _, fluid = _tank("numpy", kinds=(FluidKind(),))
    fluid.add_box((20, 100, 300, 205))
    fluid.step(FRAME)
    extras = fluid._extras
    assert extras.expire is None and extras.color is None and extras.group is None
    assert fluid.colors.shape == (fluid.count, 4) and np.all(fluid.colors == (60, 140, 255, 255))


RED = FluidKind("red", color=(255, 0, 0, 255), color_mixing=20)
BLUE = FluidKind("blue", color=(0, 0, 255, 255), color_mixing=20)


@pytest.mark.parametrize("backend", BACKENDS)
def test_two_colours_stirred_approach_the_mean_and_conserve_colour_mass(backend):
    _, fluid = _tank(backend, kinds=(RED, BLUE))
    for k in range(8):  # stripes 6 particles wide, red and blue in turn
        fluid.add_box((20 + 35 * k, 130, 55 + 35 * k, 205), kind=k % 2)
    rng = np.random.default_rng(4)
    mass0 = fluid.colors.sum(axis=0)
    mean = mass0 / fluid.count
    spread = [np.sqrt(((fluid.colors - mean) ** 2).mean(axis=0))]
    for frame in range(150):
        if frame % 30 == 0:  # stir
            fluid.add_velocity(rng.normal(0, 150, (fluid.count, 2)))
        fluid.step(FRAME)
        assert np.all(fluid.colors >= 0) and np.all(fluid.colors <= 255)
        if frame % 30 == 29:
            spread.append(np.sqrt(((fluid.colors - mean) ** 2).mean(axis=0)))
    mass = fluid.colors.sum(axis=0)
    np.testing.assert_allclose(mass, mass0, rtol=1e-6, atol=0)
    spread = np.array(spread)
    # Red and blue approach their mean (127.5, 0, 127.5), steadily; green and alpha never move.
    for c in (0, 2):
        assert np.all(np.diff(spread[:, c]) < 0)
        assert spread[-1, c] < 0.25 * spread[0, c]
    assert np.all(spread[:, 1] == 0) and np.all(spread[:, 3] == 0)


def test_two_particles_trade_colour_at_the_stated_rate():
    """Alone, a pair's colour difference decays by (1 − 2 k·dt·w/W₀) per step."""
    fluid = Fluid(pymunk.Space(), FluidDef(kinds=(RED, BLUE)))
    fluid.add_particles([(100.0, 100.0)], kind=0)
    fluid.add_particles([(105.0, 100.0)], kind=1)
    w = 1 - 5.0 / fluid.h
    factor = 1 - 2 * 20 * FRAME * w / rest_pair_weight(fluid.definition.spacing, fluid.h)
    for _ in range(5):
        fluid.step(FRAME)
    diff = fluid.colors[0, 0] - fluid.colors[1, 0]
    assert diff == pytest.approx(255 * factor ** 5, rel=1e-9)


def test_a_kind_without_mixing_keeps_its_colour_beside_one_that_mixes():
    plain = FluidKind("plain", color=(0, 255, 0, 255))
    _, fluid = _tank("numpy", kinds=(RED, plain))
    fluid.add_box((20, 110, 160, 205), kind=0)
    fluid.add_box((160, 110, 300, 205), kind=1)
    for _ in range(30):
        fluid.step(FRAME)
    green = fluid.kinds == 1
    assert np.all(fluid.colors[green] == (0, 255, 0, 255))
    assert np.all(fluid.colors[~green] == (255, 0, 0, 255))


@pytest.mark.parametrize("field, value", [("lifetime", -1.0), ("color_mixing", -0.5), ("color_mixing", 61.0),
                                          ("color", (0, 0, 300, 255)), ("color", (1, 2, 3))])
def test_kinds_refuse_bad_behaviour_values(field, value):
    with pytest.raises(ValueError, match=field):
        FluidKind("bad", **{field: value})


def test_setters_refuse_bad_values_and_change_nothing():
    fluid = Fluid(pymunk.Space())
    fluid.add_particles([(100.0, 100.0), (140.0, 100.0)])
    with pytest.raises(ValueError, match="seconds"):
        fluid.set_lifetimes([0, 1], [-1.0, 2.0])
    with pytest.raises(ValueError, match=r"\[0, 255\]"):
        fluid.set_colors([0], (0, 0, 256, 255))
    assert np.all(fluid.lifetimes == math.inf) and fluid._extras.color is None


def test_particles_turned_into_a_mixing_kind_take_its_colour_and_mix():
    _, fluid = _tank("numpy", kinds=(FluidKind(), RED, BLUE))
    fluid.add_box((20, 150, 300, 205))
    right = np.flatnonzero(fluid.positions[:, 0] > 160)
    fluid.set_kinds(np.arange(fluid.count), 1)  # a reaction turns all the water red...
    fluid.set_kinds(right, 2)  # ...and the right half blue
    assert np.all(fluid.colors[right] == (0, 0, 255, 255))
    red0 = fluid.colors[:, 0].sum()
    for _ in range(20):
        fluid.step(FRAME)
    assert fluid.colors[:, 0].sum() == pytest.approx(red0, rel=1e-9)
    assert 0 < fluid.colors[fluid.kinds == 2, 0].max() < 255  # blue met red and blended


def _rows_level() -> dict:
    import json
    from pathlib import Path

    return json.loads((Path(__file__).parent / "data" / "rows_level.json").read_text("utf-8"))


def test_a_level_gives_kinds_lifetimes_and_colour_mixing():
    from liquidplay.build import build_scene
    from liquidplay.level import parse_level

    data = _rows_level()
    data["fluids"] = [{"name": "steam", "lifetime": 2.5}, {"name": "dye", "color": [230, 40, 40], "color_mixing": 4}]
    level = parse_level(data)
    assert level.fluid("steam").lifetime == 2.5 and level.fluid("steam").gravity_scale == -0.3
    kinds = {k.name: k for k in build_scene(level, backend="numpy").fluid.definition.kinds}
    assert kinds["steam"].lifetime == 2.5 and kinds["water"].lifetime == 0
    assert kinds["dye"].color == (230, 40, 40, 255) and kinds["dye"].color_mixing == 4


@pytest.mark.parametrize("key, value, expected", [
    ("lifetime", -1, r"\[0, 3600\]"), ("lifetime", "long", r"\[0, 3600\]"), ("color_mixing", 100, r"\[0, 60\]"),
])
def test_a_level_with_a_bad_lifetime_or_mixing_rate_is_refused_with_its_path(key, value, expected):
    from liquidplay.level import LevelError, parse_level

    data = _rows_level()
    data["fluids"] = [{"name": "water"}, {"name": "steam", key: value}]
    with pytest.raises(LevelError, match=rf"fluids\[1\]\.{key}.*{expected}"):
        parse_level(data)


@pytest.mark.parametrize("backend", BACKENDS)
def test_the_same_scene_with_every_behaviour_twice_is_bit_identical(backend):
    def run():
        _, fluid = _tank(backend, kinds=(RED, BLUE, STEAM))
        fluid.add_box((20, 150, 150, 205), kind=0)
        fluid.add_box((150, 150, 300, 205), kind=1)
        fluid.create_group(box=(60, 40, 100, 80), flags="elastic", kind=1)
        fluid.create_group(box=(200, 40, 240, 70), flags="rigid", kind=0)
        fluid.set_lifetimes(np.arange(0, fluid.count, 5), 0.4)
        for frame in range(40):
            if frame == 10:
                fluid.set_kinds(np.arange(0, fluid.count, 7), 2)
            fluid.step(FRAME)
        return fluid

    a, b = run(), run()
    for name in ("ids", "positions", "velocities", "kinds", "colors", "lifetimes"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert [g.particles.tolist() for g in a.groups] == [g.particles.tolist() for g in b.groups]
    assert a.expired.sum() > 0
