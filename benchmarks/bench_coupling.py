"""Coupling cost: 5,000 particles with 50 dynamic bodies of mixed shapes against the same fluid alone.

Run ``python benchmarks/bench_coupling.py``; ``run()`` returns the rows (the target: the
bodies add at most 25 % to the fluid-only frame time). Times are medians of repeated 1/60 s
frames after a settling warm-up, on whatever machine runs it: numbers, never assertions. The
overhead is the median of the per-frame ratios of the two scenes, stepped in turn, so that a
burst of load on a shared machine, which slows both frames of a pair, cancels out.
"""

from __future__ import annotations

import time

import numpy as np
import pymunk

from liquidplay.fluid import Fluid, FluidDef
from liquidplay.world import World

DT = 1 / 60
PARTICLES = 5_000
BODIES = 50
WARMUP = 30
FRAMES = 120


def _scene(with_bodies: bool, seed: int = 0) -> World:
    space = pymunk.Space()
    space.gravity = (0, 980)
    d = FluidDef()
    width = 900.0
    depth = PARTICLES * d.spacing ** 2 / width
    height = depth + 200.0
    fluid = Fluid(space, d, bounds=(0, 0, width, height))
    fluid.add_box((0, height - depth, width, height))
    if with_bodies:
        rng = np.random.default_rng(seed)
        for k in range(BODIES):
            body = pymunk.Body()
            # Two rows just above the surface, so both scenes hold the same particles.
            body.position = (40.0 + (width - 80.0) * (k // 2) / (BODIES // 2 - 1),
                             height - depth - 30.0 - 40.0 * (k % 2))
            size = float(rng.uniform(10, 24))
            kind = k % 3
            if kind == 0:
                shape = pymunk.Circle(body, size)
            elif kind == 1:
                shape = pymunk.Poly.create_box(body, (2 * size, size), radius=1.0)
            else:
                shape = pymunk.Segment(body, (-size, 0), (size, 0), 3.0)
            shape.density = float(rng.choice([0.3, 0.6, 1.5])) * d.rest_density
            space.add(body, shape)
    return World(space, fluid=fluid)


def _time_interleaved(worlds: list[World]) -> np.ndarray:
    """Seconds per frame, (len(worlds), FRAMES), stepping the worlds in turn so that a shared,
    busy CPU slows all of them alike (the overhead ratio is what matters)."""
    for _ in range(WARMUP):
        for world in worlds:
            world.step(DT)
    times = np.zeros((len(worlds), FRAMES))
    for f in range(FRAMES):
        for w, world in enumerate(worlds):
            t0 = time.perf_counter()
            world.step(DT)
            times[w, f] = time.perf_counter() - t0
    return times


def run() -> list[dict]:
    """Rows: scene, particles, bodies, median ms/frame; the coupled row has the overhead %
    (median of the frame-by-frame ratios)."""
    alone = _scene(False)
    coupled = _scene(True)
    t_alone, t_coupled = _time_interleaved([alone, coupled])
    overhead = 100.0 * (float(np.median(t_coupled / t_alone)) - 1.0)
    return [
        {"scene": "fluid alone", "particles": alone.fluid.count, "bodies": 0,
         "ms_per_frame": 1e3 * float(np.median(t_alone))},
        {"scene": "fluid + bodies", "particles": coupled.fluid.count, "bodies": BODIES,
         "ms_per_frame": 1e3 * float(np.median(t_coupled)), "overhead_percent": overhead},
    ]


if __name__ == "__main__":
    for row in run():
        print(", ".join(f"{k}={v:.2f}" if isinstance(v, float) else f"{k}={v}" for k, v in row.items()))
