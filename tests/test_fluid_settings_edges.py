"""Every ``FluidDef`` and ``FluidKind`` setting at the edges of its range, drawn at random: a scene
with a static segment, a dynamic body, a fill and particles put down at random, stepped through
removals, a kick and frames of 1/30 to 1/120 s, ends every frame with finite positions and
velocities inside the bounds, and raises nothing.

The ranges (``liquidplay.ranges``) promise that any value inside them is safe; this holds each
solver to it at the values least tried: the ends of each interval. A draw is seeded by its case
number, so a failure names the settings that caused it and repeats.
"""

from __future__ import annotations

import numpy as np
import pymunk
import pytest

from liquidplay import Fluid, FluidDef
from liquidplay.fluid import FluidKind
from liquidplay.ranges import ranged_fields
from liquidplay.world import World
from tests.conftest import BACKENDS

LEFT_AT_DEFAULT = {"spacing", "max_particles", "seed", "max_sph_substeps", "rest_density", "dfsph_max_iterations",
                   "max_speed"}
"""Fields the draw leaves alone: the scene fixes the spacing; the caps and the seed do not make a
setting harder to step, and the rest density only rescales the masses."""

BOUNDS = (0.0, 0.0, 300.0, 220.0)
CASES = 9
FRAMES = 15


def _edge(rng: np.random.Generator, rng_range):
    """One end of the range, or a value inside it (ranges wider than 10⁴ are cut there)."""
    lo, hi = rng_range.lo, min(rng_range.hi, 1e4)
    u = rng.random()
    value = lo if u < 0.35 else hi if u < 0.7 else lo + (hi - lo) * rng.random()
    return int(round(value)) if rng_range.integer else value


def settings(case: int, backend: str) -> FluidDef:
    """The case's draw: about a third of the ranged fields at an end of their range, a second
    kind with some of its own fields drawn too, and a random PBF kernel."""
    rng = np.random.default_rng(case)
    solver = ("pbf", "sph", "dfsph")[case % 3]
    fields = {name: _edge(rng, r) for name, r in ranged_fields(FluidDef).items()
              if name not in LEFT_AT_DEFAULT and rng.random() < 0.35}
    fields["min_iterations"] = min(fields.get("min_iterations", 1), fields.get("iterations", 5))
    kind = {name: _edge(rng, r) for name, r in ranged_fields(FluidKind).items() if rng.random() < 0.4}
    if solver != "pbf":
        kind.pop("grain_friction", None)  # grains are PBF's
    if solver == "dfsph":
        kind.pop("density", None)  # DFSPH takes kinds of density 1 only
    return FluidDef(spacing=float(rng.choice([6.0, 10.0])), solver=solver, backend=backend, bounds=BOUNDS,
                    pbf_kernel=("poly6", "spiky", "wendland")[rng.integers(3)],
                    wall_density=bool(rng.random() < 0.7), walls_each_iteration=bool(rng.random() < 0.2),
                    kinds=(FluidKind(), FluidKind(name="other", **kind)), **fields)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("case", range(CASES))
def test_settings_at_their_range_edges_step_a_busy_scene_safely(case, backend):
    d = settings(case, backend)
    rng = np.random.default_rng(1000 + case)
    space = pymunk.Space()
    space.gravity = (float(rng.uniform(-300, 300)), float(rng.choice([0.0, 980.0, 2000.0])))
    ramp = pymunk.Segment(space.static_body, (30, 200), (270, 160), float(rng.choice([0.0, 1.0, 5.0])))
    ramp.friction = float(rng.random())
    body = pymunk.Body()
    body.position = (150, 90)
    shape = pymunk.Poly.create_box(body, (36, 18)) if case % 2 else pymunk.Circle(body, 10)
    shape.density = float(rng.choice([0.3, 1.0, 3.0]))
    space.add(ramp, body, shape)
    fluid = Fluid(space, d)
    fluid.add_box((20, 50, 130, 150), kind=int(rng.integers(2)))
    fluid.add_particles(rng.uniform((0, 0), BOUNDS[2:], (int(rng.integers(1, 120)), 2)), kind=1)
    world = World(space, fluid=fluid)
    x0, y0, x1, y1 = BOUNDS
    for frame in range(FRAMES):
        if frame == 5:
            fluid.remove(np.arange(fluid.count) % 7 == 0)
        if frame == 8:
            fluid.add_velocity(np.tile([float(rng.uniform(-500, 500)), 0.0], (fluid.count, 1)))
        world.step((1 / 30, 1 / 60, 1 / 120)[frame % 3])
        p, v = fluid.positions, fluid.velocities
        assert np.isfinite(p).all() and np.isfinite(v).all(), f"frame {frame}: {d}"
        assert (p[:, 0] >= x0).all() and (p[:, 0] <= x1).all() and (p[:, 1] >= y0).all() and (p[:, 1] <= y1).all(), \
            f"frame {frame}: a particle left the bounds under {d}"
        assert np.isfinite(body.position.x) and np.isfinite(body.position.y), f"frame {frame}: {d}"
    assert fluid.count > 0
