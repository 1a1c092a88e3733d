"""The walls' density and the hard projection (``wall_list.WALL_INSET``, ``Fluid.wall_radius``):
with ``wall_density`` on, the projection out of the static walls and the bounds sits 0.2
spacings inside the particle radius. Checked against linear sloshing theory, Newton (the floor
carries the water's weight), the compression target and tunnelling."""

import numpy as np
import pymunk
import pytest

from liquidplay import Fluid, FluidDef
from liquidplay.fluid.fluid import FAST
from liquidplay.fluid.wall_list import WALL_INSET
from tests.conftest import fluid_targets


def test_the_hard_projection_sits_inside_the_radius_only_with_the_walls_density():
    space = pymunk.Space()
    plain = Fluid(space, FluidDef(spacing=6.0, wall_density=False), bounds=(0, 0, 200, 200))
    dense = Fluid(pymunk.Space(), FluidDef(spacing=6.0), bounds=(0, 0, 200, 200))  # on by default
    sph = Fluid(pymunk.Space(), FluidDef(spacing=6.0, wall_density=True, solver="sph"), bounds=(0, 0, 200, 200))
    assert plain.wall_radius == plain.radius == 3.0
    assert dense.wall_radius == pytest.approx(3.0 - WALL_INSET * 6.0)
    assert sph.wall_radius == sph.radius  # the walls' density is PBF's


@pytest.mark.parametrize("on_bounds", [True, False], ids=["segments-on-bounds", "segments-inside"])
def test_water_on_the_inset_projection_weighs_on_the_floor_and_stays_incompressible(on_bounds):
    """A tank of frictionless segments 20 × 12 particles, settled 2 s with the walls' density:
    the floor, whose projection now lies inside the radius, still carries the water's whole
    weight (Newton), no particle comes much closer to it than the projection allows, and the water
    stays within a percent of ρ0 on average."""
    s, g, dt = 6.0, 980.0, 1 / 60
    inset = 0.0 if on_bounds else 30.0
    space = pymunk.Space()
    space.gravity = (0, g)
    x0, x1, floor_y = inset, inset + 20 * s, 24 * s
    floor = pymunk.Segment(space.static_body, (x0, floor_y), (x1, floor_y), 0)
    sides = [pymunk.Segment(space.static_body, (x, 0), (x, floor_y), 0) for x in (x0, x1)]
    for seg in (floor, *sides):
        seg.friction = 0.0
    space.add(floor, *sides)
    fluid = Fluid(space, FluidDef(spacing=s, wall_density=True), bounds=(0, 0, x1 + inset, floor_y + inset))
    fluid.add_box((x0, floor_y - 12 * s, x1, floor_y))
    pushes = []
    for frame in range(120):
        fluid.step(dt)
        if frame >= 60:
            pushes.append(fluid.contacts.impulse_of(floor)[1] / dt)
    assert np.mean(pushes) == pytest.approx(fluid.count * fluid.mass * g, rel=0.05)
    # (a particle in a corner, projected out of both walls in turn, may end a hair closer)
    assert (floor_y - fluid.positions[:, 1]).min() >= fluid.wall_radius - 0.05 * s
    compression = np.maximum(fluid.compute_densities() / fluid.definition.rest_density - 1.0, 0.0)
    assert compression.mean() <= 0.01


def test_fast_particles_do_not_cross_a_thin_wall_with_the_walls_density():
    """The inset projection is still decided against the substep's start: drops fired at
    2,000–12,000 px/s at a segment a radius thick all stay on their side."""
    space = pymunk.Space()
    fluid = Fluid(space, FluidDef(spacing=6.0, wall_density=True), bounds=(0, 0, 400, 2600))
    wall_x = 200.0
    space.add(pymunk.Segment(space.static_body, (wall_x, -50), (wall_x, 2650), 0.5 * fluid.radius))
    k = np.arange(100)
    fluid.add_particles(np.stack((wall_x - 40.0 - 0.0137 * k, 300.0 + 20.0 * k), 1),
                        velocities=np.stack((2000.0 + 100.0 * k, np.zeros(100)), 1))
    for _ in range(30):
        fluid.step(1 / 60)
        assert fluid.positions[:, 0].max() < wall_x
    assert fluid.positions[:, 0].max() == pytest.approx(wall_x - 0.5 * fluid.radius - fluid.wall_radius, abs=0.5)


def test_fast_is_the_defaults_with_its_fields_and_takes_overrides():
    d = FluidDef.fast(spacing=8.0, substeps=6)
    plain = FluidDef()
    assert (d.pbf_kernel, d.xsph, d.wall_density, d.iterations) == ("poly6", 0.05, False, 4)
    assert (plain.pbf_kernel, plain.xsph, plain.wall_density, plain.iterations) == ("wendland", 0.0, True, 5)
    assert (d.spacing, d.substeps) == (8.0, 6)
    assert d.h == 2.0 * 8.0 and plain.h == pytest.approx(2.3 * 6.0)  # each kernel's own support
    assert d.solver == plain.solver == "pbf"
    assert FluidDef.fast() == FluidDef(**FAST)


def test_the_support_is_the_solvers_own_unless_set():
    assert FluidDef(solver="sph").h == FluidDef(solver="dfsph").h == FluidDef(pbf_kernel="spiky").h == 12.0
    assert FluidDef(smoothing_ratio=2.1).h == pytest.approx(12.6)
    assert FluidDef(solver="sph", smoothing_ratio=2.3).h == pytest.approx(13.8)
    with pytest.raises(ValueError, match="smoothing_ratio"):
        FluidDef(smoothing_ratio=3.0)


@pytest.mark.parametrize("fields", [{}, FAST], ids=["defaults", "fast"])
def test_the_default_water_sloshes_with_linear_theorys_period_and_little_damping(fields):
    """``benchmarks/fluid_targets.py``'s mode-1 slosh (h/L = 0.5, 30 particles deep, A = 5 % of
    the depth, 6 s): the period within 3 % of 2π/√(gk tanh kh) at the defaults (measured −0.8 %
    over these 6 s) and ``FluidDef.fast()`` (+0.2 %); the defaults keep ≥ 0.8 of the amplitude
    per period (measured 0.830 with numba; with the walls' projection at the full radius such
    water kept 0.75), the fast setting's XSPH takes more (0.687 measured, ≥ 0.65 required)."""
    with fluid_targets("liquidplay_fluid_targets_inset") as targets:
        targets.OVERRIDES.update(fields)
        m = targets.slosh("pbf", "auto", depth_rows=30, seconds=6.0)
    assert m["extrema"] >= 4
    assert abs(m["period"] / m["theory"] - 1) <= 0.03
    assert m["kept"] >= (0.65 if fields else 0.8)
