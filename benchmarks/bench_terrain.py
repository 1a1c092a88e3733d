"""Terrain benchmark: one 20 px brush dig (with chunk rebuild and space update) on an 800×600 level.

Target: ≤ 1 ms per dig segment. Also times the point queries the fluid and the reaction rules
call each frame, compares the numpy boundary extraction with ``pymunk.autogeometry`` on one chunk,
and times the fluid's wall colliders after a dig (patched against rebuilt).
Run as ``python benchmarks/bench_terrain.py``. Each dig reports its wall time and the digging
thread's CPU time (``time.thread_time``, which a loaded machine does not inflate).
"""

from __future__ import annotations

import time

import numpy as np
import pymunk
import pymunk.autogeometry

from liquidplay.terrain import Material, Terrain

WORLD_W, WORLD_H = 800.0, 600.0  # px
BRUSH_RADIUS = 10.0  # px: a 20 px wide brush
STROKE_LENGTH = 20.0  # px: one mouse segment per frame
N_DIGS = 200
N_POINTS = 5000  # particles in the query timings
SEED = 1


def make_level(cell_size: float, seed: int = SEED, outline: str = "auto") -> Terrain:
    """An 800×600 level: open sky over dirt, with rock lumps and a rock border."""
    rng = np.random.default_rng(seed)
    rows, cols = int(WORLD_H / cell_size), int(WORLD_W / cell_size)
    grid = np.full((rows, cols), Material.DIRT, np.uint8)
    grid[: rows // 3] = Material.EMPTY
    yy, xx = np.mgrid[0:rows, 0:cols] * cell_size
    for cx, cy, r in zip(rng.uniform(0, WORLD_W, 12), rng.uniform(WORLD_H / 3, WORLD_H, 12), rng.uniform(20, 50, 12)):
        grid[(xx - cx) ** 2 + (yy - cy) ** 2 < r * r] = Material.ROCK
    grid[:, 0] = grid[:, -1] = grid[-1, :] = Material.ROCK
    return Terrain(grid, cell_size=cell_size, chunk_cells=16, outline=outline)


def _median_ms(samples) -> float:
    return float(np.median(samples) * 1e3)


def bench_dig(cell_size: float, outline: str = "auto") -> dict:
    terrain = make_level(cell_size, outline=outline)
    space = pymunk.Space()
    t0 = time.perf_counter()
    terrain.attach(space, friction=0.7, radius=0.5)
    attach_ms = (time.perf_counter() - t0) * 1e3
    n_shapes = len(space.shapes)
    rng = np.random.default_rng(SEED + 1)
    times, cpu, cells, chunks = [], [], [], []
    for _ in range(N_DIGS):
        start = rng.uniform([40.0, WORLD_H / 3 + 20.0], [WORLD_W - 60.0, WORLD_H - 40.0])
        angle = rng.uniform(0.0, 2.0 * np.pi)
        stroke = np.array([start, start + STROKE_LENGTH * np.array([np.cos(angle), np.sin(angle)])])
        t0, c0 = time.perf_counter(), time.thread_time()
        changed = terrain.dig(stroke, BRUSH_RADIUS)
        dt, dc = time.perf_counter() - t0, time.thread_time() - c0
        if changed:  # a stroke on already-dug ground does no work worth timing
            times.append(dt)
            cpu.append(dc)
            cells.append(changed)
            chunks.append(len(terrain.last_rebuilt_chunks))
    space.step(1.0 / 60.0)  # the space accepts the rebuilt geometry
    return {
        "name": f"dig 20px brush segment, {terrain.cols}x{terrain.rows} cells of {cell_size:g} px, "
                f"{terrain.outline} outline",
        "median_ms": _median_ms(times),
        # CPU time of the digging thread: on a shared machine the wall time also counts the
        # time other processes held the core.
        "cpu_median_ms": _median_ms(cpu),
        "p95_ms": float(np.percentile(times, 95) * 1e3),
        "max_ms": float(np.max(times) * 1e3),
        "digs": len(times),
        "mean_cells_changed": float(np.mean(cells)),
        "mean_chunks_rebuilt": float(np.mean(chunks)),
        "attach_ms": attach_ms,
        "shapes_at_start": n_shapes,
        "target_ms": 1.0,
    }


def _pymunk_march_chunk(terrain: Terrain, chunk_row: int, chunk_col: int, soft: bool) -> int:
    """Segments of the chunk's boundary from pymunk's marching squares, sampled at cell centres
    with one cell of overlap each side: ``march_hard`` (cell edges), or ``march_soft`` followed by
    ``simplify_curves`` (the smooth contour)."""
    k, s = terrain.chunk_cells, terrain.cell_size
    r0, c0 = chunk_row * k - 1, chunk_col * k - 1
    n = k + 2
    grid = terrain.grid

    def sample(p):
        c, r = int(p[0] // s), int(p[1] // s)
        inside = 0 <= r < terrain.rows and 0 <= c < terrain.cols
        return 1.0 if inside and grid[r, c] != 0 else 0.0

    bb = pymunk.BB((c0 + 0.5) * s, (r0 + 0.5) * s, (c0 + n - 0.5) * s, (r0 + n - 0.5) * s)
    if not soft:
        return sum(len(line) - 1 for line in pymunk.autogeometry.march_hard(bb, n, n, 0.5, sample))
    lines = pymunk.autogeometry.march_soft(bb, n, n, 0.5, sample)
    return sum(len(pymunk.autogeometry.simplify_curves(line, terrain.tolerance)) - 1 for line in lines)


def bench_extraction(cell_size: float, repeats: int = 50) -> dict:
    terrain = make_level(cell_size)
    terrain.dig([(400.0, 380.0), (440.0, 420.0)], 30.0)  # give the chunk some boundary
    span = terrain.chunk_cells * cell_size
    key = (int(380.0 // span), int(400.0 // span))  # the chunk holding the dig's upper edge
    t_np, t_mh, t_ms = [], [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        a, _, _ = terrain.chunk_segments(*key)
        t_np.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        n_mh = _pymunk_march_chunk(terrain, *key, soft=False)
        t_mh.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        n_ms = _pymunk_march_chunk(terrain, *key, soft=True)
        t_ms.append(time.perf_counter() - t0)
    return {
        "name": f"outline of one 16x16 chunk, {cell_size:g} px cells, {terrain.outline}",
        "numpy_ms": _median_ms(t_np),
        "numpy_segments": len(a),
        "march_hard_ms": _median_ms(t_mh),
        "march_hard_segments": n_mh,
        "march_soft_simplify_ms": _median_ms(t_ms),
        "march_soft_segments": n_ms,
    }


def bench_queries(cell_size: float, repeats: int = 30) -> dict:
    terrain = make_level(cell_size)
    rng = np.random.default_rng(SEED + 2)
    pts = rng.uniform([0.0, 0.0], [WORLD_W, WORLD_H / 3 + 8.0], size=(N_POINTS, 2))
    # Hot patches, as a level has a few: most points are far from them.
    terrain.set_cells(np.array([[terrain.rows // 3 + dr, c + dc] for c in (40, 200, 330) for dr in range(3)
                                for dc in range(6)]), Material.HOT)
    terrain.cells_touching(pts[:1], 3.0, Material.HOT)  # the first query builds the material's halo
    result = {"name": f"queries on {N_POINTS} points, {cell_size:g} px cells (CPU ms)"}
    for label, fn in (
        ("material_at_ms", lambda: terrain.material_at(pts)),
        ("push_out_ms", lambda: terrain.push_out(pts)),
        ("cells_touching_dirt_ms", lambda: terrain.cells_touching(pts, 3.0, Material.DIRT)),
        ("touches_hot_patches_ms", lambda: terrain.touches(pts, 3.0, Material.HOT)),
    ):
        samples = []
        for _ in range(repeats):
            t0 = time.thread_time()
            fn()
            samples.append(time.thread_time() - t0)
        result[label] = _median_ms(samples)
    result["points_inside_solid"] = int(terrain.solid_at(pts).sum())
    return result


def bench_walls(cell_size: float, repeats: int = 40) -> dict:
    """The fluid's wall colliders after one dig: patched from the previous colliders (rows of the
    unchanged segments copied) against a full read of every segment, broadphase grid included."""
    from liquidplay.fluid.boundary import Colliders

    terrain = make_level(cell_size)
    space = pymunk.Space()
    terrain.attach(space, friction=0.7, radius=0.5)
    margin = 9.0  # px: particle radius 3 + half a 12 px kernel, as in the shipped levels
    rng = np.random.default_rng(SEED + 3)
    patched, full, new_rows = [], [], []
    for _ in range(repeats):
        before = Colliders.from_shapes(list(space.shapes), margin)
        x, y = rng.uniform([40.0, WORLD_H / 3 + 20.0], [WORLD_W - 60.0, WORLD_H - 40.0])
        terrain.dig([(x, y), (x + STROKE_LENGTH, y)], BRUSH_RADIUS)
        shapes = list(space.shapes)
        c0 = time.thread_time()
        Colliders.from_shapes(shapes, margin, previous=before)._grid()
        c1 = time.thread_time()
        Colliders.from_shapes(shapes, margin)._grid()
        c2 = time.thread_time()
        patched.append(c1 - c0)
        full.append(c2 - c1)
        new_rows.append(sum(len(terrain.chunk_shapes(*k)) for k in terrain.last_rebuilt_chunks))
    return {
        "name": f"fluid wall colliders after a dig, {cell_size:g} px cells, {len(space.shapes)} segments",
        "patched_cpu_ms": _median_ms(patched),
        "full_cpu_ms": _median_ms(full),
        "mean_new_segments": float(np.mean(new_rows)),
    }


def run() -> list[dict]:
    """Run every terrain benchmark, print one line each and return the figures."""
    results = [bench_dig(2.0), bench_dig(4.0), bench_dig(4.0, "cells"), bench_dig(8.0),
               bench_extraction(2.0), bench_queries(2.0), bench_walls(2.0)]
    for r in results:
        print(r["name"] + ": " + ", ".join(f"{k}={v:.3f}" if isinstance(v, float) else f"{k}={v}"
                                           for k, v in r.items() if k != "name"))
    return results


if __name__ == "__main__":
    run()
