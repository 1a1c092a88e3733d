"""Particles put down on others (``add_particles``, ``set_positions``) settle without speed,
with every solver.

PBF turns an overlap into velocity at 1/Δt. ``pipeline.settle_placed`` projects a placement's
compression away on the start and the predicted positions alike (Macklin et al. 2014 §5.1's
pre-stabilisation), so the overlap moves particles but gives them no kinetic energy: a cloud put
down at random keeps the speed it was given (here none, in zero gravity, or the fall's own in
gravity), and its momentum stays what it was.
"""

from __future__ import annotations

import numpy as np
import pymunk
import pytest

from liquidplay.fluid import Fluid, FluidDef
from tests.conftest import BACKENDS

FRAME = 1 / 60
G = 980.0


def random_cloud(backend: str, gravity: float, fill: float = 1.0, **fields) -> Fluid:
    """A 120 × 120 px square of particles at uniform random positions, ``fill`` times the rest
    lattice's count (Poisson clumps reach 1.5–2 ρ0), at rest, in a 400 px box."""
    space = pymunk.Space()
    space.gravity = (0, gravity)
    fluid = Fluid(space, FluidDef(bounds=(0, 0, 400, 400), backend=backend, **fields))
    n = int(fill * 120 * 120 / fluid.definition.spacing ** 2)
    fluid.add_particles(np.random.default_rng(3).uniform(140, 260, (n, 2)))
    return fluid


SOLVERS = ["pbf", "sph", "dfsph"]


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("fill", [0.5, 1.0])
def test_a_cloud_put_down_at_random_in_zero_gravity_stays_nearly_at_rest(backend, solver, fill):
    # Without the settling the same cloud leaves at 850–1,700 px/s (PBF, 95th percentile; the
    # speed cap 1,656; SPH 1,664, DFSPH 757 at ρ0) and PBF's momentum is the cap's: 10⁴ mass·px/s
    # where it started at 0.
    fluid = random_cloud(backend, 0.0, fill, solver=solver)
    fluid.step(FRAME)
    speed = np.hypot(*fluid.velocities.T)
    assert np.percentile(speed, 95) < 25.0, np.percentile(speed, 95)  # measured 1.5 and 11.7 px/s
    # The settling moves pairs by equal and opposite amounts and gives no velocity: the momentum
    # stays zero to rounding, against Σ m |v| of the frame's own motion.
    scale = fluid.mass * speed.sum()
    assert np.abs(fluid.momentum()).max() <= 1e-9 * scale + 1e-9


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("solver", SOLVERS)
def test_a_cloud_put_down_at_random_in_gravity_falls_at_the_speed_of_the_fall(backend, solver):
    fluid = random_cloud(backend, G, solver=solver)
    for _ in range(3):
        fluid.step(FRAME)
    speed = np.hypot(*fluid.velocities.T)
    fall = G * 3 * FRAME  # 49 px/s after three frames
    # Measured: PBF 61 (what the settling's rounds leave comes apart in the solver), SPH and
    # DFSPH 49; without the settling 1,656.
    assert np.percentile(speed, 90) < 1.5 * fall, (np.percentile(speed, 90), fall)
    assert speed.max() < 3 * fall, speed.max()  # without the settling: 1,656 (PBF's cap), 2,690 (SPH)


@pytest.mark.parametrize("backend", BACKENDS)
def test_particles_moved_onto_a_pool_do_not_kick_it(backend):
    space = pymunk.Space()
    space.gravity = (0, G)
    fluid = Fluid(space, FluidDef(bounds=(0, 0, 240, 200), backend=backend))
    fluid.add_box((0, 110, 240, 200))
    for _ in range(60):
        fluid.step(FRAME)
    calm = np.percentile(np.hypot(*fluid.velocities.T), 99)
    # Twenty surface particles put half a spacing into the pool: a rule or a terrain push-out
    # moving particles without regard to the water around them.
    top = np.argsort(fluid.positions[:, 1])[:20]
    shift = 0.5 * fluid.definition.spacing
    fluid.set_positions(top, fluid.positions[top] + (0.0, shift))
    fluid.step(FRAME)
    kicked = np.hypot(*fluid.velocities.T).max()
    # Undone within one substep, the overlap is a speed of shift / Δt = 720 px/s (measured
    # without the settling: 734). What the settling leaves is the walls' share up to
    # WALL_PLACED_COMPRESSION, at a corner of the tank (measured 151 px/s; 28 away from walls).
    substep = FRAME / fluid.substeps_for(FRAME)
    assert kicked < (shift / substep) / 3, (kicked, calm)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("solver", SOLVERS)
def test_settling_a_placement_never_carries_a_particle_through_a_wall(backend, solver):
    # A dense random cloud against a thin static segment (1 px radius): the settling moves the
    # start positions by up to two spacings, and the walls must still hold every particle on the
    # side it was put down on.
    space = pymunk.Space()
    space.gravity = (0, 0)
    wall = pymunk.Segment(space.static_body, (200, 0), (200, 400), 1.0)
    space.add(wall)
    fluid = Fluid(space, FluidDef(bounds=(0, 0, 400, 400), backend=backend, solver=solver))
    pts = np.random.default_rng(5).uniform((140, 140), (196, 260), (600, 2))
    fluid.add_particles(pts)
    for _ in range(10):
        fluid.step(FRAME)
    assert fluid.positions[:, 0].max() < 200.0, fluid.positions[:, 0].max()


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_fill_on_the_rest_lattice_is_not_moved_by_the_settling(backend):
    # add_box puts particles on the rest lattice, which sums to ρ0: nothing to settle, so the
    # frame is the solver's alone, the same as a fluid whose fill was not flagged as placed.
    def tank(flagged: bool) -> Fluid:
        space = pymunk.Space()
        space.gravity = (0, G)
        fluid = Fluid(space, FluidDef(bounds=(0, 0, 240, 200), backend=backend))
        fluid.add_box((0, 80, 240, 200))
        if not flagged:
            fluid._placed = []
        for _ in range(5):
            fluid.step(FRAME)
        return fluid

    assert np.array_equal(tank(True).positions, tank(False).positions)
