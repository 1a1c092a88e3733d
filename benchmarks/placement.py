"""Particles put down on others: the speed they leave with, and whether a wall holds them.

PBF turns an overlap into speed at 1/Δt unless the placement is settled first
(``liquidplay.fluid.pipeline.settle_placed``). Scenes, PBF at the defaults unless ``--fast``
(``FluidDef.fast()``), 6 px spacing, 1/60 s frames:

- ``cloud``: a 120 × 120 px square of particles at uniform random positions, at rest, 0.5 and
  1 times the rest lattice's count; in zero gravity after one frame the 95th-percentile and
  largest speed (px/s; a fill on the lattice: 0) and |momentum| (mass·px/s; it started at 0);
  in gravity, the 90th-percentile speed after 1 and 3 frames (the fall's own: 16 and 49 px/s).
- ``pool``: a pool 240 px wide settled 1 s, its 20 highest particles then moved half a spacing
  down into it; the fastest particle after the next frame (undone in one substep the overlap is
  3 px / (1/240 s) = 720 px/s), against the calm pool's 99th percentile before.
- ``wall``: 600 particles at random in a 56 × 120 px strip against a thin static segment (1 px
  radius), zero gravity; how many are beyond it after 10 frames (the walls' guarantee: none).
- ``spout``: the frame's cost where the settling runs every frame: a spout 24 px wide pouring
  240 particles a second at 200 px/s (rows 3.3 px apart, closer than the rest lattice) from
  above a pool 600 px wide and 150 deep, and the same spout 80 px under its surface; thread CPU
  ms, median of 150 frames after 30.

    python benchmarks/placement.py [--backend numba|numpy] [--fast]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import pymunk

from liquidplay.fluid import Fluid, FluidDef
from liquidplay.fluid.sources import SpoutDef

FRAME = 1 / 60
G = 980.0


def make(gravity: float, bounds, backend: str, fast: bool, space: pymunk.Space | None = None) -> Fluid:
    space = space or pymunk.Space()
    space.gravity = (0, gravity)
    d = FluidDef.fast(bounds=bounds, backend=backend) if fast else FluidDef(bounds=bounds, backend=backend)
    return Fluid(space, d)


def cloud(backend: str, fast: bool) -> None:
    for fill in (0.5, 1.0):
        fluid = make(0.0, (0, 0, 400, 400), backend, fast)
        n = int(fill * 120 * 120 / 36)
        fluid.add_particles(np.random.default_rng(3).uniform(140, 260, (n, 2)))
        fluid.step(FRAME)
        speed = np.hypot(*fluid.velocities.T)
        print(f"cloud {fill:.1f} ρ0 ({n}), zero gravity, 1 frame: p95 {np.percentile(speed, 95):.1f} px/s, "
              f"max {speed.max():.1f}, |momentum| {np.hypot(*fluid.momentum()):.3g}")
        fluid = make(G, (0, 0, 300, 300), backend, fast)
        fluid.add_particles(np.random.default_rng(1).uniform((50, 50), (150, 200), (int(fill * 100 * 150 / 36), 2)))
        p90 = []
        for _ in range(3):
            fluid.step(FRAME)
            p90.append(np.percentile(np.hypot(*fluid.velocities.T), 90))
        print(f"cloud {fill:.1f} ρ0, gravity: p90 after 1 / 3 frames {p90[0]:.0f} / {p90[2]:.0f} px/s "
              f"(the fall: 16 / 49)")


def pool(backend: str, fast: bool) -> None:
    fluid = make(G, (0, 0, 240, 200), backend, fast)
    fluid.add_box((0, 110, 240, 200))
    for _ in range(60):
        fluid.step(FRAME)
    calm = np.percentile(np.hypot(*fluid.velocities.T), 99)
    top = np.argsort(fluid.positions[:, 1])[:20]
    fluid.set_positions(top, fluid.positions[top] + (0.0, 3.0))
    fluid.step(FRAME)
    print(f"pool: 20 surface particles moved 3 px in: fastest after a frame "
          f"{np.hypot(*fluid.velocities.T).max():.0f} px/s (calm p99 {calm:.0f}; 720 if undone in a substep)")


def wall(backend: str, fast: bool) -> None:
    space = pymunk.Space()
    space.add(pymunk.Segment(space.static_body, (200, 0), (200, 400), 1.0))
    fluid = make(0.0, (0, 0, 400, 400), backend, fast, space)
    fluid.add_particles(np.random.default_rng(5).uniform((140, 140), (196, 260), (600, 2)))
    for _ in range(10):
        fluid.step(FRAME)
    print(f"wall: particles beyond a thin segment after 10 frames: {int((fluid.positions[:, 0] > 200).sum())} of 600")


def spout(backend: str, fast: bool) -> None:
    for where, y in (("above the pool", 100.0), ("in the pool", 330.0)):
        fluid = make(G, (0, 0, 600, 400), backend, fast)
        fluid.add_box((0, 250, 600, 400))
        fluid.add_spout(SpoutDef(position=(300, y), speed=200, rate=240, count=20000, width=24.0))
        for _ in range(30):
            fluid.step(FRAME)
        times = []
        for _ in range(150):
            t0 = time.thread_time()
            fluid.step(FRAME)
            times.append(time.thread_time() - t0)
        print(f"spout {where}: {1000 * np.median(times):.2f} ms a frame at {fluid.count} particles")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--backend", default="auto")
    ap.add_argument("--fast", action="store_true", help="FluidDef.fast() instead of the defaults")
    a = ap.parse_args()
    for scene in (cloud, pool, wall, spout):
        scene(a.backend, a.fast)


if __name__ == "__main__":
    main()
