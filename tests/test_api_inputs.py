"""Hostile calls into the embedding API: a clear error naming the argument at the call, never a
corrupted state or an incidental error from deep inside a later step."""

from __future__ import annotations

import math
import os
import subprocess
import sys

import numpy as np
import pymunk
import pytest

from liquidplay.fluid.fluid import Fluid, FluidDef, FluidKind
from liquidplay.fluid.neighbors import MAX_CANDIDATES, cell_order, find_pairs, pairs_sorted
from liquidplay.world import World

BOUNDS = (0.0, 0.0, 200.0, 200.0)


def _fluid(**kw) -> Fluid:
    space = pymunk.Space()
    space.gravity = (0, 900)
    return Fluid(space, FluidDef(backend="numpy", **kw), bounds=BOUNDS)


@pytest.mark.parametrize("field", ["omega", "viscosity", "spacing", "xsph", "friction", "max_speed",
                                   "sound_speed", "surface_tension", "relaxation"])
@pytest.mark.parametrize("value", [math.nan, math.inf])
def test_fluiddef_refuses_non_finite_numbers(field, value):
    with pytest.raises(ValueError, match=f"FluidDef.{field}"):
        FluidDef(**{field: value})


def test_fluiddef_refuses_zero_sph_substeps():
    with pytest.raises(ValueError, match="max_sph_substeps"):
        FluidDef(max_sph_substeps=0)


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_fluid_kind_refuses_non_finite_gravity_scale(value):
    with pytest.raises(ValueError, match="gravity_scale"):
        FluidKind("steam", gravity_scale=value)


def test_non_finite_space_gravity_is_refused_at_step():
    fluid = _fluid()
    fluid.add_box((50, 50, 100, 100))
    fluid.space.gravity = (0, math.nan)
    with pytest.raises(ValueError, match="space.gravity"):
        fluid.step(1 / 60)


def test_non_finite_velocities_are_refused_where_they_enter():
    fluid = _fluid()
    with pytest.raises(ValueError, match="velocities"):
        fluid.add_particles([[50, 50]], velocities=[[math.nan, 0]])
    fluid.add_box((50, 50, 100, 100))
    n = fluid.count
    dv = np.zeros((n, 2))
    dv[3, 1] = math.inf
    with pytest.raises(ValueError, match="add_velocity"):
        fluid.add_velocity(dv)
    assert np.all(np.isfinite(fluid.velocities))


@pytest.mark.parametrize("box", [(math.nan, 0, 50, 50), (0, 0, math.inf, 50), (-math.inf, 0, 50, 50)])
def test_add_box_refuses_non_finite_corners(box):
    with pytest.raises(ValueError, match="add_box"):
        _fluid().add_box(box)


def test_add_circle_refuses_non_finite_centre_or_radius():
    fluid = _fluid()
    with pytest.raises(ValueError, match="add_circle"):
        fluid.add_circle((math.nan, 50), 10)
    with pytest.raises(ValueError, match="add_circle"):
        fluid.add_circle((50, 50), math.inf)


def test_huge_box_is_clipped_to_the_bounds_before_allocating():
    fluid = _fluid()
    # 1e5 × 1e5 at spacing 6 would be 2.8e8 lattice points (gigabytes) before any check.
    ids = fluid.add_box((0, 0, 1e5, 1e5))
    assert 0 < len(ids) <= (200 / 6 + 1) ** 2
    assert np.all((fluid.positions >= 0) & (fluid.positions <= 200))


def test_box_clipping_keeps_the_points_inside_the_bounds_in_place():
    inside = _fluid()
    inside.add_box((-60, 30, 100, 100))
    # The same lattice, the part inside the bounds: the clip must not shift it.
    want = _fluid()
    want.add_box((0, 30, 100, 100))
    got = np.unique(inside.positions, axis=0)
    ref = np.unique(want.positions, axis=0)
    assert np.array_equal(got[got[:, 0] >= 9], ref[ref[:, 0] >= 9])
    # No point outside the bounds was clamped onto the edge, on top of another.
    assert len(got) == inside.count


def test_box_over_max_particles_is_refused_before_allocating():
    fluid = _fluid(max_particles=100)
    with pytest.raises(ValueError, match="max_particles"):
        fluid.add_box((0, 0, 200, 200))
    assert fluid.count == 0


def test_a_fill_counts_against_max_particles_only_what_it_adds():
    """A fill over water adds only where there is none (``Fluid.MERGE_REACH``), so topping up a
    nearly full fluid is accepted while what it adds fits; a fill whose new particles would not
    fit is refused whole."""
    fluid = _fluid(max_particles=600)
    first = len(fluid.add_box((0, 100, 200, 200)))
    assert 500 < first <= 600
    more = fluid.add_box((0, 94, 200, 200))  # one row above the water: 33 new points
    assert 0 < len(more) <= 600 - first
    n = fluid.count
    with pytest.raises(ValueError, match="max_particles"):
        fluid.add_box((0, 0, 200, 90))
    assert fluid.count == n


def test_non_finite_static_segment_is_named_at_step():
    fluid = _fluid()
    fluid.add_box((50, 50, 100, 100))
    seg = pymunk.Segment(fluid.space.static_body, (0, 150), (math.nan, 150), 2)
    fluid.space.add(seg)
    with pytest.raises(ValueError, match="Segment.*non-finite"):
        fluid.step(1 / 60)


def _world_with_box(mass=1.0, body_type=pymunk.Body.DYNAMIC):
    fluid = _fluid()
    fluid.add_box((20, 100, 180, 190))
    if body_type == pymunk.Body.DYNAMIC:
        body = pymunk.Body(mass, pymunk.moment_for_box(mass, (20, 20)))
    else:
        body = pymunk.Body(body_type=body_type)
    body.position = (100, 95)
    fluid.space.add(body, pymunk.Poly.create_box(body, (20, 20)))
    return World(fluid.space, fluid), body


@pytest.mark.parametrize("attr, value, body_type", [
    ("position", (math.nan, 95), pymunk.Body.DYNAMIC),
    ("velocity", (math.nan, 0), pymunk.Body.DYNAMIC),
    ("angular_velocity", math.inf, pymunk.Body.DYNAMIC),
    ("velocity", (math.inf, 0), pymunk.Body.KINEMATIC),
])
def test_non_finite_body_is_named_before_coupling(attr, value, body_type):
    world, body = _world_with_box(body_type=body_type)
    setattr(body, attr, value)
    before = world.fluid.positions.copy()
    with pytest.raises(ValueError, match="non-finite state"):
        world.step(1 / 60)
    assert np.all(np.isfinite(world.fluid.positions))
    assert world.fluid.count == len(before)


def test_body_too_light_for_the_water_is_named():
    world, body = _world_with_box(mass=1e-300)
    with pytest.raises(ValueError, match="too light"):
        world.step(1 / 60)


def test_light_body_above_the_floor_runs():
    world, body = _world_with_box(mass=1e-3)
    for _ in range(5):
        world.step(1 / 60)
    assert math.isfinite(body.position.x) and math.isfinite(body.velocity.y)


def test_pair_search_caps_candidates_of_packed_points():
    # 3,000 points on one spot: 4.5 million pairs uncapped; the cap bounds them by 2·cap per point.
    pts = np.full((3000, 2), 5.0)
    i, j = find_pairs(pts, 1.0)
    assert len(i) <= 2 * MAX_CANDIDATES * 3000
    assert np.all(i < j)


def test_pair_search_cap_does_not_bind_at_rest_spacing():
    # A rest lattice at the largest smoothing ratio (4): every pair within h is still found.
    s, h = 1.0, 4.0
    g = np.stack(np.meshgrid(np.arange(40.0), np.arange(40.0)), -1).reshape(-1, 2) * s
    order = cell_order(g[:, 0], g[:, 1], h)
    p = g[order]
    i, j = pairs_sorted(p[:, 0], p[:, 1], h)
    d = np.hypot(*(g[:, None, :] - g[None, :, :]).transpose(2, 0, 1))
    assert len(i) == int(((d < h).sum() - len(g)) // 2)


def test_packed_start_degrades_instead_of_exhausting_memory():
    fluid = _fluid()
    fluid.add_particles(np.full((4000, 2), 100.0))
    fluid.step(1 / 60)
    assert fluid.count == 4000 and np.all(np.isfinite(fluid.positions))


def test_compiled_loops_work_without_a_writable_cache():
    pytest.importorskip("numba", reason="tests the compiled loops: numba is not installed")
    # No locator finds a writable cache folder: numba's cache=True raised at import before.
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env = dict(os.environ, NUMBA_CACHE_LOCATOR_CLASSES="ZipCacheLocator", PYTHONPATH=root)
    code = ("import numpy as np; from liquidplay.fluid.backend import get_backend; "
            "z = np.array([0, 1, 2], complex); print(len(get_backend('numba').pairs(z, 1.5)[0]))")
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.strip() == "2"
