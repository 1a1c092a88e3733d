"""Cost of each particle behaviour and query on the 5,000-particle dam break.

Run ``python benchmarks/bench_behaviours.py``; ``run()`` returns the rows. Every scene is the
``liquidplay bench`` dam break (a column a wide and 2a tall released in a 4a × 2.5a tank) with
about 5,000 particles, differing only in what its particles do:

* water: the reference;
* declared, unused: the fluid's kinds have a lifetime, colour mixing, a viscosity, a surface
  tension, grains, wall particles and a density of 0.8, but every particle is plain water (the cost of a behaviour
  nobody uses; the target is ≤ 2 %);
* lifetime: every particle mortal (long lifetimes: none dies while timed);
* colour mixing: every particle mixes, half red and half blue;
* viscosity: every particle is ooze (ν = 1,500 px²/s, the level default);
* surface tension: every particle of a kind with γ = 10⁶ px³/s² (drops bead);
* sand: every particle a grain (``grain_friction`` 0.5: contacts with friction instead of the
  density solve, ``liquidplay.fluid.granular``);
* wall particles: the tank's floor is three rows of wall particles under the same column;
* density ratio: the column's upper half is oil (``density`` 0.8), the lower half water (the
  mass-weighted passes and the bounds' rows on every particle; the oil rises through the water);
* rigid / elastic groups: the column is 100 groups of 50 particles.

Times are medians over frames stepped in turn with the water scene (so a burst of load on a
shared machine slows both alike); the extra cost is the median of the frame-by-frame ratios.
The query rows time one call on the water scene after its frames: after a step (the call builds
the cell index of the new positions) and again (the index reused). Numbers, never assertions.
"""

from __future__ import annotations

import time

import numpy as np
import pymunk

from liquidplay.bench import dam_break_scene
from liquidplay.fluid import FluidDef, FluidKind

DT = 1 / 60
PARTICLES = 5_000
WARMUP = 5
FRAMES = 60
WATER = FluidKind("water")
STEAM = FluidKind("steam", -0.3, lifetime=30.0)
RED = FluidKind("red", color=(255, 0, 0, 255), color_mixing=5.0)
BLUE = FluidKind("blue", color=(0, 0, 255, 255), color_mixing=5.0)
OOZE = FluidKind("ooze", viscosity=1500.0)
WALL = FluidKind("wall", wall=True)
TENSE = FluidKind("mercury", tension=1e6)
SAND = FluidKind("sand", grain_friction=0.5)
OIL = FluidKind("oil", density=0.8)


def _grouped(flags: str):
    """The dam break's column built as 100 groups of 5 × 10 particles."""
    fluid = dam_break_scene(PARTICLES, FluidDef())
    s = fluid.definition.spacing
    x0, y0 = fluid.positions.min(axis=0) - 0.5 * s
    cols = int(round((fluid.positions[:, 0].max() - x0) / s + 0.5))
    rows = int(round((fluid.positions[:, 1].max() - y0) / s + 0.5))
    fluid.remove(np.arange(fluid.count))
    for gy in range(0, rows, 10):
        for gx in range(0, cols, 5):
            box = (x0 + gx * s, y0 + gy * s, x0 + min(gx + 5, cols) * s, y0 + min(gy + 10, rows) * s)
            fluid.create_group(box=box, flags=flags, stiffness=0.5, damping=0.1)
    return fluid


def _walled() -> object:
    """The dam break with three rows of wall particles along its floor (in place of the column's
    bottom rows)."""
    fluid = dam_break_scene(PARTICLES, FluidDef(kinds=(WATER, WALL)))
    s = fluid.definition.spacing
    x0, _, x1, y1 = fluid.bounds
    fluid.remove(np.flatnonzero(fluid.positions[:, 1] > y1 - 3 * s))
    fluid.add_box((x0, y1 - 3 * s, x1, y1), kind=1)
    return fluid


def _scenes() -> dict:
    kinds = (WATER, STEAM, RED, BLUE, OOZE, WALL, TENSE, SAND, OIL)
    declared = dam_break_scene(PARTICLES, FluidDef(kinds=kinds))
    mortal = dam_break_scene(PARTICLES, FluidDef(kinds=kinds))
    mortal.set_lifetimes(np.arange(mortal.count), 60.0)
    mixing = dam_break_scene(PARTICLES, FluidDef(kinds=kinds))
    half = np.flatnonzero(mixing.positions[:, 0] > np.median(mixing.positions[:, 0]))
    mixing.set_kinds(np.arange(mixing.count), 2)
    mixing.set_kinds(half, 3)
    viscous = dam_break_scene(PARTICLES, FluidDef(kinds=kinds))
    viscous.set_kinds(np.arange(viscous.count), 4)
    tense = dam_break_scene(PARTICLES, FluidDef(kinds=kinds))
    tense.set_kinds(np.arange(tense.count), 6)
    grains = dam_break_scene(PARTICLES, FluidDef(kinds=kinds))
    grains.set_kinds(np.arange(grains.count), 7)
    oily = dam_break_scene(PARTICLES, FluidDef(kinds=kinds))
    oily.set_kinds(np.flatnonzero(oily.positions[:, 1] < np.median(oily.positions[:, 1])), 8)
    return {"water": dam_break_scene(PARTICLES, FluidDef()), "declared, unused": declared,
            "lifetime": mortal, "colour mixing": mixing, "viscosity": viscous, "surface tension": tense, "sand": grains,
            "wall particles": _walled(), "density ratio": oily,
            "rigid groups": _grouped("rigid"),
            "elastic groups": _grouped("elastic")}


def _frames(scenes: dict) -> dict:
    for _ in range(WARMUP):
        for fluid in scenes.values():
            fluid.step(DT)
    times = {name: np.zeros(FRAMES) for name in scenes}
    for f in range(FRAMES):
        for name, fluid in scenes.items():
            t0 = time.perf_counter()
            fluid.step(DT)
            times[name][f] = time.perf_counter() - t0
    return times


def _per_call(fluid, call, fresh: bool, repeats: int = 30) -> float:
    """Median µs of ``call()``; ``fresh``: each after a step (a new cell index to build)."""
    out = []
    for _ in range(repeats):
        if fresh:
            fluid.step(DT)
        t0 = time.perf_counter()
        call()
        out.append(time.perf_counter() - t0)
    return 1e6 * float(np.median(out))


def run() -> list[dict]:
    scenes = _scenes()
    times = _frames(scenes)
    base = times["water"]
    rows = []
    for name, t in times.items():
        row = {"scene": name, "particles": scenes[name].count, "ms_per_frame": 1e3 * float(np.median(t))}
        if name != "water":
            row["extra_percent"] = 100.0 * (float(np.median(t / base)) - 1.0)
        rows.append(row)
    water = scenes["water"]
    x0, y0, x1, y1 = water.bounds
    circle = pymunk.Circle(None, 30.0, (0.25 * (x0 + x1), y1 - 40.0))
    queries = {
        "query_box 60 × 60 px": lambda: water.query_box((x0 + 40, y1 - 100, x0 + 100, y1 - 40)),
        "query_shape circle r = 30 px": lambda: water.query_shape(circle),
        "raycast across the tank": lambda: water.raycast((x0, y1 - 30), (x1, y1 - 60)),
    }
    for name, call in queries.items():
        rows.append({"scene": name, "particles": water.count,
                     "us_first_call": _per_call(water, call, fresh=True),
                     "us_repeat_call": _per_call(water, call, fresh=False)})
    return rows


if __name__ == "__main__":
    for row in run():
        print(", ".join(f"{k}={v:.2f}" if isinstance(v, float) else f"{k}={v}" for k, v in row.items()))
