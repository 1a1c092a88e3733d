"""Reduced scenes of ``benchmarks/fluid_targets.py``: the physics that holds and must keep holding.

The full scenes print the validation table (a benchmark, not a test); here the same scene code
runs small, and only conservation laws, hydrostatics and the walls holding no standing column,
already met, are asserted.
"""

import importlib.util

import numpy as np
import pytest

from liquidplay import Fluid, FluidDef
from tests.conftest import fluid_targets

BACKENDS = ["numpy", pytest.param("numba", marks=pytest.mark.skipif(
    importlib.util.find_spec("numba") is None, reason="numba (the fast extra) is not installed"))]


@pytest.fixture(scope="module")
def targets():
    with fluid_targets("liquidplay_fluid_targets") as module:
        yield module


def test_independent_density_is_rest_density_inside_a_rest_lattice(targets):
    import pymunk

    fluid = Fluid(pymunk.Space(), FluidDef(spacing=6.0), bounds=(0, 0, 300, 300))
    fluid.add_box((0, 0, 300, 300))
    rho = targets.measured_density(fluid)
    p = fluid.positions
    inner = np.all((p > 2 * fluid.h) & (p < 300 - 2 * fluid.h), axis=1)
    assert inner.sum() > 1000
    np.testing.assert_allclose(rho[inner], 1.0, rtol=1e-12)
    # The free edge has fewer neighbours: below rest density, never above.
    assert rho.max() <= 1.0 + 1e-12 and rho.min() < 0.8


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("solver", ["pbf", "sph", "dfsph"])
def test_spinning_disc_in_free_flight_conserves_momentum_to_1e_9(targets, solver, backend):
    drift, kept, touched = targets.spin(solver, backend, seconds=1.5)
    assert not touched
    assert drift <= 1e-9
    assert 0.0 < kept <= 1.0 + 1e-9  # nothing creates angular momentum


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_dfsph_box_of_twice_the_waters_density_rests_on_one_row(targets, backend):
    """The table's body scene with DFSPH, 3 s: the 2 ρ0 box comes to rest within a spacing of the
    floor (on one row of particles: 0.85–1.01 spacings over the last second, both backends).
    Particles of the rest lattice at ρ0 exactly are out of the divergence solve's bulk
    (``dfsph.ROUNDING``); counted in it, their expansion is corrected too and the film holds two
    rows (1.92–2.00)."""
    m = targets.body_gap("dfsph", backend, seconds=3.0)
    assert m["range"][1] <= 1.1
    assert m["range"][0] > 0.5  # on the row, not through it


@pytest.mark.parametrize("backend", BACKENDS)
def test_pbf_tank_walls_inside_the_bounds_carry_hydrostatic_pressure(targets, backend):
    """Side-wall segments feel p = ρ0 g d (slope within 10 %), the floor the water's weight."""
    m = targets.tank_scene("pbf", backend, rows_deep=30, inside=True, settle_s=3.0, average_s=1.0,
                           columns=24, panel_rows=4)
    assert m["wall_slope"] == pytest.approx(1.0, abs=0.10)
    assert m["floor"] == pytest.approx(1.0, abs=0.10)


@pytest.mark.parametrize("backend", BACKENDS)
def test_pbf_tank_side_walls_on_the_bounds_feel_hydrostatic_pressure_wherever_their_joints_lie(targets, backend):
    """The side walls' slope over 60 px segments of a tank 45 deep, averaged over 12 placements
    of their joints 1 px apart, is ρ0·g within 3 %, and the floor carries the water's weight. With
    the walls' density (the default) the rows behind a wall are continued across its joints, so
    each placement alone reads ρ0·g within 3 % too (measured 0.986–1.018 on the two backends;
    without it, ``FluidDef.fast()``, a row at a joint pushes one segment and one placement reads
    a row's share off: 1.045 at the scene's own joints, up to 1.09 at others)."""
    m = targets.tank_scene("pbf", backend, rows_deep=45, inside=False, settle_s=2.0, average_s=1.2,
                           columns=24, panel_rows=10)
    assert m["wall_slope"] == pytest.approx(1.0, abs=0.03)
    low, high = m["placement_slopes"]
    assert max(high - 1.0, 1.0 - low) <= 0.03  # no placement alone is a row off
    assert m["floor"] == pytest.approx(1.0, abs=0.03)  # measured 1.020 after these 2 s (1.011 settled longer)


def test_joint_speed_ratio_flags_a_particle_racing_by_a_joint_but_not_a_chain_sliding_through(targets):
    """The corner scene's reading, on a still lattice (speeds ≤ 1 px/s) around a joint at the
    origin: one particle a spacing from the joint at 50 px/s reads ≥ 40; a row of particles
    sliding at 15 px/s from 4 spacings out to 1 spacing from the joint reads 1 (as fast as the
    flow it belongs to), although its speed is over twice the ring's 95th percentile, the
    statistic that reads such a chain as a racing particle."""
    s = targets.S
    g = np.arange(-8, 9) * s
    pos = np.stack(np.meshgrid(g + 0.5 * s, g + 0.5 * s), axis=-1).reshape(-1, 2)
    dist = np.hypot(pos[:, 0], pos[:, 1])[:, None]
    still = np.random.default_rng(1).uniform(0.0, 1.0, len(pos))

    racing = still.copy()
    racing[np.argmin(np.abs(dist[:, 0] - s))] = 50.0
    ratio, (near, ring) = targets.joint_speed_ratio(dist, racing)
    assert ratio >= 40 and near == 50.0 and ring <= 1.0

    chain = still.copy()
    row = np.flatnonzero((pos[:, 1] == 0.5 * s) & (pos[:, 0] > 0) & (dist[:, 0] < 4 * s))
    chain[row] = 15.0
    ratio, (near, ring) = targets.joint_speed_ratio(dist, chain)
    assert ratio == pytest.approx(1.0) and near == ring == 15.0
    in_ring = (dist[:, 0] >= 2 * s) & (dist[:, 0] < 6 * s)
    assert near > 2 * np.percentile(chain[in_ring], 95)


def test_kirchhoff_reference_jet_contracts_to_pi_over_pi_plus_2_and_is_done_accelerating_past_one_slot(targets):
    """The ideal jet the Torricelli scene's window is chosen by: its free streamline leaves the
    lip (0, 1) and ends at half-width π/(π + 2) (Kirchhoff's contraction coefficient 0.611), the
    samples tile the slot's mouth with their areas, and its fluid moves at V only once it is past
    the contraction (not yet at the mouth)."""
    import math

    z, speed, area = targets.kirchhoff_jet()
    far = (z.real > 3) & (z.real < 4)
    assert z.imag[far].max() == pytest.approx(math.pi / (math.pi + 2), abs=2e-3)
    near_lip = np.argmin(np.abs(z - 1j))
    assert abs(z.flat[near_lip] - 1j) < 1e-2 and speed.flat[near_lip] > 0.99  # the free streamline is at V
    mouth = (z.real > -1) & (z.real < 0) & (z.imag < 1)
    assert area[mouth].sum() == pytest.approx(1.0, rel=2e-3)
    assert targets.kirchhoff_jet_speed(0.0, 2 / 3) < 0.9
    assert targets.kirchhoff_jet_speed(2.0, 4.0) > 0.999


@pytest.mark.parametrize("backend", BACKENDS)
def test_after_a_dam_break_no_column_of_water_stands_on_the_walls_but_columns_do_with_the_spiky_kernel(targets, backend):
    """Water cannot stand in a column one particle wide against a frictionless wall: nothing
    holds it up sideways. After the dam break's impact, PBF's defaults leave at most a particle
    of spray standing on the side walls on average over 3–8 s; the spiky density kernel without
    the walls' density, whose one-particle line 0.7 spacings apart has the rest lattice's density,
    leaves columns standing (the control that the count sees them)."""
    assert targets.wall_columns("pbf", backend)[0] <= 1.0
    targets.OVERRIDES.update(pbf_kernel="spiky", wall_density=False)
    try:
        assert targets.wall_columns("pbf", backend)[0] > 5.0
    finally:
        targets.OVERRIDES.pop("pbf_kernel")
        targets.OVERRIDES.pop("wall_density")
