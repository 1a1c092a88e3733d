"""The minimal cases of the defects the stateful fuzzing of the embedding API found
(``tests/test_api_stateful.py``): each call once, with the clear error or the state it must give.
"""

from __future__ import annotations

import math

import numpy as np
import pymunk
import pytest

from liquidplay import FanFlow, Fields, Flock, FlockDef, SourceFlow, SpoutDef, UniformFlow, VortexFlow, World
from liquidplay.fields import BoxRegion, CircleRegion
from liquidplay.fluid import Fluid, FluidDef, FluidKind
from tests.conftest import BACKENDS, needs_numba

BOUNDS = (0.0, 0.0, 200.0, 200.0)


def _fluid(backend="numpy", **kw) -> Fluid:
    space = pymunk.Space()
    space.gravity = (0, 900)
    fluid = Fluid(space, FluidDef(backend=backend, bounds=BOUNDS, **kw))
    fluid.add_box((50, 50, 100, 100))  # 64 particles
    return fluid


# -- rows: remove, set_positions, set_kinds, set_colors, set_lifetimes ----------------------------
ROW_CALLS = {
    "remove": lambda f, rows: f.remove(rows),
    "set_positions": lambda f, rows: f.set_positions(rows, np.full((np.size(rows), 2), 60.0)),
    "set_kinds": lambda f, rows: f.set_kinds(rows, 0),
    "set_colors": lambda f, rows: f.set_colors(rows, (1, 2, 3, 4)),
    "set_lifetimes": lambda f, rows: f.set_lifetimes(rows, 1.0),
}


@pytest.mark.parametrize("call", sorted(ROW_CALLS))
@pytest.mark.parametrize("rows", [[64], [-1], [1.5]], ids=["past-the-end", "negative", "float"])
def test_a_bad_row_is_refused_by_name_and_changes_nothing(call, rows):
    fluid = _fluid()
    before = fluid.positions.copy()
    with pytest.raises(ValueError, match=call):
        ROW_CALLS[call](fluid, rows)
    assert fluid.count == 64 and np.array_equal(fluid.positions, before)


def test_remove_takes_a_boolean_mask_as_the_rows_it_marks():
    # A mask was read as the rows 0 and 1 (True → 1, False → 0): two particles went, not 32.
    fluid = _fluid()
    low = fluid.positions[:, 1] > 75
    keep = set(fluid.ids[~low].tolist())
    assert fluid.remove(low) == 32
    assert set(fluid.ids.tolist()) == keep


def test_a_mask_of_the_wrong_length_is_refused():
    fluid = _fluid()
    with pytest.raises(ValueError, match="remove: a boolean mask needs one entry per particle"):
        fluid.remove(np.ones(10, dtype=bool))


def test_remove_by_stable_id_through_a_mask_survives_the_reordering_of_a_step():
    fluid = _fluid()
    doomed = fluid.ids[:5].copy()
    fluid.step(1 / 60)  # re-sorts the rows
    assert fluid.remove(np.isin(fluid.ids, doomed)) == 5
    assert not np.isin(doomed, fluid.ids).any()


# -- kinds ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", [0.5, True, "lava", 2, -1])
def test_a_kind_that_is_not_an_index_or_a_name_is_refused(kind):
    fluid = _fluid(kinds=(FluidKind(), FluidKind("steam", gravity_scale=-0.3)))
    for call in (lambda: fluid.add_particles([[10, 10]], kind=kind), lambda: fluid.add_box((0, 0, 20, 20), kind),
                 lambda: fluid.add_circle((20, 20), 8, kind), lambda: fluid.set_kinds([0], kind),
                 lambda: fluid.create_group(box=(120, 120, 150, 150), kind=kind)):
        with pytest.raises(ValueError, match="kind"):
            call()
    assert fluid.count == 64 and not fluid.kinds.any()


def test_a_kind_may_be_given_by_name():
    fluid = _fluid(kinds=(FluidKind(), FluidKind("steam", gravity_scale=-0.3)))
    ids = fluid.add_particles([[10, 10], [20, 10]], kind="steam")
    assert fluid.kinds[np.isin(fluid.ids, ids)].tolist() == [1, 1]
    fluid.set_kinds([0], "steam")
    assert fluid.kinds[0] == 1


def test_a_spout_of_a_kind_the_fluid_lacks_is_refused_when_attached():
    # It raised from inside a later step, after the spout had counted the particles as emitted.
    fluid = _fluid()
    with pytest.raises(ValueError, match="add_spout: SpoutDef.kind"):
        fluid.add_spout(SpoutDef(position=(100, 20), kind=3))
    assert fluid.spouts == []


@pytest.mark.parametrize("position", [(math.nan, 20), (100, math.inf), (1, 2, 3)])
def test_a_spout_needs_a_finite_position(position):
    with pytest.raises(ValueError, match="SpoutDef.position"):
        SpoutDef(position=position)


@pytest.mark.parametrize("box", [(math.nan, 0, 10, 10), (0, 0, math.inf, 10), (0, 0, 10)])
def test_a_drain_needs_four_finite_corners(box):
    with pytest.raises(ValueError, match="add_drain"):
        _fluid().add_drain(box)


# -- positions' shape and the time step -----------------------------------------------------------
@pytest.mark.parametrize("positions", [[1.0, 2.0, 3.0], np.zeros((4, 3)), np.zeros((2, 2, 2)), "ab"])
def test_positions_of_the_wrong_shape_are_refused_by_name(positions):
    with pytest.raises(ValueError, match="add_particles: positions"):
        _fluid().add_particles(positions)


def test_one_point_is_one_particle():
    fluid = _fluid()
    fluid.add_particles((150.0, 150.0))
    assert fluid.count == 65 and tuple(fluid.positions[-1]) == (150.0, 150.0)


@pytest.mark.parametrize("dt", ["0.1", None, True, 0, -1 / 60, math.nan, math.inf])
def test_a_time_step_that_is_not_a_positive_number_is_named(dt):
    fluid = _fluid()
    flock = Flock(fluid.space, FlockDef(bounds=BOUNDS, backend="numpy"))
    world = World(fluid.space, fluid=fluid, flock=flock)
    for step in (fluid.step, flock.step, world.step):
        with pytest.raises(ValueError, match="dt must be a positive finite number"):
            step(dt)
    assert fluid.time == 0 and world.frame == 0


def test_a_numpy_time_step_is_a_time_step():
    fluid = _fluid()
    fluid.step(np.float32(1 / 60))
    assert fluid.frame == 1


# -- bodies -------------------------------------------------------------------------------------
@pytest.mark.parametrize("backend", BACKENDS)
def test_a_dynamic_body_without_mass_is_named_before_the_fluid_moves(backend):
    # A zero-area polygon has no mass from its density; the coupling held the body as if
    # infinitely heavy and pymunk then refused to step it (AssertionError) with the fluid moved.
    fluid = _fluid(backend)
    body = pymunk.Body()
    body.position = (75, 120)
    shape = pymunk.Poly(body, [(0, 0), (10, 0), (20, 0)])
    shape.density = 1.0
    fluid.space.add(body, shape)
    assert body.mass == 0
    world = World(fluid.space, fluid=fluid)
    before = fluid.positions.copy()
    with pytest.raises(ValueError, match="too light"):
        world.step(1 / 60)
    assert np.array_equal(fluid.positions, before)


# -- the flock -----------------------------------------------------------------------------------
@pytest.mark.parametrize("positions, velocities", [([[math.nan, 5]], None), ([[5, 5]], [[math.inf, 0]]),
                                                   ([[1, 2, 3]], None)])
def test_a_flock_refuses_non_finite_or_misshapen_agents(positions, velocities):
    # A NaN agent was accepted and stepped into a NaN flock.
    flock = Flock(None, FlockDef(backend="numpy"))
    with pytest.raises(ValueError, match="Flock.add"):
        flock.add(positions, velocities)
    assert flock.count == 0


def test_a_flock_refuses_an_unknown_kind_without_drawing_random_numbers():
    flock = Flock(None, FlockDef(backend="numpy"))
    state = flock.rng.bit_generator.state
    with pytest.raises(ValueError, match="agent kind"):
        flock.add([[5, 5]], kind=7)
    assert flock.rng.bit_generator.state == state


def test_a_flock_refuses_non_finite_velocities_set_later():
    flock = Flock(None, FlockDef(backend="numpy"))
    flock.add([[5, 5], [9, 9]])
    before = flock.velocities.copy()
    with pytest.raises(ValueError, match="set_velocities"):
        flock.set_velocities([1], [[math.nan, 0]])
    assert np.array_equal(flock.velocities, before)


# -- fields --------------------------------------------------------------------------------------
@pytest.mark.parametrize("make, name", [
    (lambda: UniformFlow(velocity=(math.nan, 0)), "UniformFlow.velocity"),
    (lambda: SourceFlow(core_radius=0), "SourceFlow.core_radius"),
    (lambda: SourceFlow(strength=math.inf), "SourceFlow.strength"),
    (lambda: VortexFlow(center=(0, math.nan)), "VortexFlow.center"),
    (lambda: VortexFlow(core_radius=-1), "VortexFlow.core_radius"),
    (lambda: FanFlow(spread=0), "FanFlow.spread"),
    (lambda: FanFlow(range=0), "FanFlow.range"),
    (lambda: FanFlow(falloff=math.nan), "FanFlow.falloff"),
    (lambda: FanFlow(direction=math.inf), "FanFlow.direction"),
    (lambda: BoxRegion(0, 0, -1, 5), "BoxRegion"),
    (lambda: CircleRegion(radius=0), "CircleRegion.radius"),
    (lambda: UniformFlow(region=(0, 0, 5, 5)), "UniformFlow.region"),
])
def test_a_flow_is_checked_when_made(make, name):
    # A NaN flow surfaced as "add_velocity: dv must be finite" inside World.step, and a
    # source with no core on a particle divided 0 by 0.
    with pytest.raises(ValueError, match=name.replace(".", r"\.")):
        make()


def test_replacing_a_flow_field_is_checked_too():
    fields = Fields([SourceFlow(name="s")])
    with pytest.raises(ValueError, match="SourceFlow.core_radius"):
        fields.replace("s", core_radius=0.0)
    assert fields.flows[0].core_radius == 10.0


# -- the backends --------------------------------------------------------------------------------
@needs_numba
def test_dfsph_backends_agree_when_water_first_meets_a_wall():
    # The rest lattice sits at ρ0 exactly; rounding put a particle on either side of the solves'
    # thresholds, so the backends came apart by 2 px/s at first contact and 70 px/s a frame later.
    fluids = []
    for backend in ("numpy", "numba"):
        space = pymunk.Space()
        space.gravity = (0, 900)
        space.add(pymunk.Segment(space.static_body, (0, 150), (120, 200), 2))
        fluid = Fluid(space, FluidDef(backend=backend, solver="dfsph", bounds=BOUNDS))
        fluid.add_box((10, 10, 80, 140))
        fluids.append(fluid)
    for _ in range(14):
        for fluid in fluids:
            fluid.step(1 / 60)
    a, b = (f.velocities[np.argsort(f.ids)] for f in fluids)
    assert fluids[0].count == fluids[1].count
    assert np.abs(a - b).max() < 1e-6
    assert np.abs(a).max() > 100  # the water is moving, not held


# -- a refused step changes nothing ----------------------------------------------------------------
def _refusing(fluid, what):
    if what == "body":
        body = pymunk.Body(1, 100)
        body.position = (75, 150)
        fluid.space.add(body, pymunk.Poly.create_box(body, (10, 10)))
        body.velocity = (math.nan, 0)
    elif what == "gravity":
        fluid.space.gravity = (0, math.nan)
    else:
        fluid.space.add(pymunk.Segment(fluid.space.static_body, (0, 190), (math.nan, 190), 1))


@pytest.mark.parametrize("what", ["body", "gravity", "wall"])
def test_a_refused_step_emits_nothing_from_its_spouts(what):
    # The spouts emitted first, and the step raised after: each refused call added particles.
    fluid = _fluid()
    spout = fluid.add_spout(SpoutDef(position=(150, 20), rate=600))
    _refusing(fluid, what)
    state = fluid._rng.bit_generator.state
    for _ in range(3):
        with pytest.raises(ValueError):
            fluid.step(1 / 60)
    assert fluid.count == 64 and spout.emitted == 0 and fluid._rng.bit_generator.state == state


@pytest.mark.parametrize("what", ["body", "gravity", "wall"])
def test_a_refused_world_frame_runs_no_field(what):
    # World applied the fields' velocity change before the fluid refused the frame.
    fluid = _fluid()
    world = World(fluid.space, fluid=fluid, fields=Fields([UniformFlow(velocity=(300.0, 0.0))]))
    _refusing(fluid, what)
    with pytest.raises(ValueError):
        world.step(1 / 60)
    assert not fluid.velocities.any() and world.frame == 0


def test_an_empty_fluid_refuses_non_finite_gravity_too():
    space = pymunk.Space()
    space.gravity = (math.inf, 0)
    fluid = Fluid(space, FluidDef(backend="numpy", bounds=BOUNDS))
    with pytest.raises(ValueError, match="space.gravity"):
        fluid.step(1 / 60)


# -- the bounds hold every particle -------------------------------------------------------------------
def test_set_positions_outside_the_bounds_lands_on_them():
    fluid = _fluid()
    fluid.set_positions([0, 1], [[-100.0, 50.0], [500.0, 1e9]])
    r = fluid.radius
    assert fluid.positions[0].tolist() == [r, 50.0]
    assert fluid.positions[1].tolist() == [200.0 - r, 200.0 - r]


@pytest.mark.parametrize("flags", ["rigid", "elastic"])
def test_a_group_fitted_into_a_corner_stays_inside_the_bounds(flags):
    # A column of three in the corner, one particle put onto another: the rigid fit turned the
    # column and put a particle 1.3 px past the top bound.
    space = pymunk.Space()
    space.gravity = (0, 900)
    fluid = Fluid(space, FluidDef(spacing=8.0, backend="numpy", bounds=(0, 0, 160, 120)))
    group = fluid.create_group(box=(0, 0, 7, 23), flags=flags)
    assert fluid.positions[:, 1].tolist() == [4.0, 12.0, 20.0]
    fluid.set_positions([2], [[0.0, 0.0]])  # onto the first, in the corner
    for _ in range(3):
        fluid.step(1 / 240)
        assert fluid.positions.min() >= 0.0 and fluid.positions[:, 1].max() <= 120.0


@pytest.mark.parametrize("box", [(0, 0, math.nan, 5), (0, 0, 5, math.nan), (math.nan, 0, 5, 5)])
def test_a_nan_corner_of_a_fill_is_refused_in_any_position(box):
    # min/max passed a NaN in the first position and dropped it in the third: (0, 0, nan, 5)
    # filled nothing and raised nothing.
    fluid = _fluid()
    with pytest.raises(ValueError, match="add_box"):
        fluid.add_box(box)
    with pytest.raises(ValueError, match="create_group"):
        fluid.create_group(box=box)


@pytest.mark.parametrize("exclude", [lambda p: np.zeros(3, dtype=bool), lambda p: np.zeros((len(p), 2), dtype=bool)])
def test_an_exclude_of_the_wrong_shape_is_named(exclude):
    # numpy's boolean-index IndexError came out of add_box.
    fluid = _fluid()
    with pytest.raises(ValueError, match="exclude must return one bool per point"):
        fluid.add_box((120, 120, 160, 160), exclude=exclude)
    with pytest.raises(ValueError, match="exclude must return one bool per point"):
        fluid.create_group(box=(120, 120, 160, 160), exclude=exclude)
    assert fluid.count == 64


def test_an_exclude_mask_of_numbers_is_read_as_truth_values():
    fluid = _fluid()
    ids = fluid.add_box((120, 120, 160, 160), exclude=lambda p: (p[:, 0] > 140).astype(int))
    assert len(ids) and fluid.positions[-len(ids):, 0].max() <= 140


@needs_numba
@pytest.mark.xfail(strict=True, reason="open: with grains, particles put exactly on one point make the two backends' "
                   "density solves differ by 5e-3 px in one substep (found by test_api_stateful at "
                   "LIQUIDPLAY_API_FUZZ=6); not yet reduced further")
def test_pbf_backends_agree_with_grains_and_coincident_particles():
    fluids = []
    for backend in ("numpy", "numba"):
        space = pymunk.Space()
        space.gravity = (0, 900)
        kinds = (FluidKind(), FluidKind("sand", grain_friction=0.6))
        fluid = Fluid(space, FluidDef(spacing=8.0, backend=backend, kinds=kinds, bounds=(0, 0, 160, 120)))
        fluid.add_box((1, 0, 56, 31), kind=1)
        fluid.step(1 / 60)
        rng = np.random.default_rng(60)
        x, y = rng.uniform(-300, 500, 60), rng.uniform(-300, 500, 60)
        fluid.add_particles(np.stack((x, y), axis=1))  # clamped onto the bounds: some coincide
        fluids.append(fluid)
    a, b = fluids
    oa, ob = np.argsort(a.ids), np.argsort(b.ids)
    z = b._z.copy()
    z[ob] = a._z[oa]
    b._z = z  # one state: the first step's rounding (1e-14 px) taken out
    v = b._v.copy()
    v[ob] = a._v[oa]
    b._v = v
    for fluid in fluids:
        fluid.step(1 / 60)
    oa, ob = np.argsort(a.ids), np.argsort(b.ids)
    assert np.abs(a.positions[oa] - b.positions[ob]).max() < 1e-6
