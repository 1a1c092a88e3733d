"""Rendering benchmark: one 960×640 frame of 4,000 fluid particles + terrain + a few bodies.

Target: ≤ 6 ms per frame for the drawing. Prints the median ms per frame of each layer
and of the whole frame, and the cost of rebuilding the terrain image after a dig (which happens
only on frames where the grid changed). Run as ``python benchmarks/bench_render.py``; headless.
"""

from __future__ import annotations

import os
import time

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

import numpy as np  # noqa: E402
import pygame  # noqa: E402
import pymunk  # noqa: E402

from liquidplay.render import (TerrainCache, View, draw_agents, draw_fluid, draw_hud,  # noqa: E402
                               draw_space, draw_terrain)

SCREEN = (960, 640)
WORLD = (960.0, 640.0)
N_PARTICLES = 4000
RADIUS = 3.0  # px: a 6 px rest spacing, the fluid's default
CELL = 10.0   # px
FINE_CELL = 2.0  # px: the shipped levels' cells
N_FRAMES = 60
SEED = 1


def make_scene(seed: int = SEED):
    rng = np.random.default_rng(seed)
    # A pool 480 px wide at 6 px spacing holds 80 columns; 45 rows make 3,600, plus a splash.
    xs, ys = np.meshgrid(np.arange(400.0, 880.0, 2 * RADIUS), np.arange(350.0, 620.0, 2 * RADIUS))
    pool = np.c_[xs.ravel(), ys.ravel()][: N_PARTICLES - 400]
    splash = rng.normal((600.0, 220.0), (50.0, 40.0), (400, 2))
    pos = np.concatenate([pool, splash]) + rng.normal(0, 0.7, (N_PARTICLES, 2))
    # Drift every frame so no cache can hold the fluid image.
    vel = rng.normal(0, 30.0, (N_PARTICLES, 2))
    kinds = np.zeros(N_PARTICLES, np.int64)
    kinds[-200:] = 1
    rows, cols = int(WORLD[1] / CELL), int(WORLD[0] / CELL)
    grid = np.zeros((rows, cols), np.uint8)
    grid[30:, :38] = 1
    grid[62:, :] = 2
    grid[20:, 38:40] = 2
    grid[20:, 88:] = 2
    grid[45:50, 5:30] = 0
    space = pymunk.Space()
    for k in range(6):
        b = pymunk.Body(1.0, 10.0)
        b.position = (450.0 + 70 * k, 330.0)
        b.angle = 0.2 * k
        space.add(b, pymunk.Poly.create_box(b, (40.0, 30.0)) if k % 2 else pymunk.Circle(b, 16.0))
    return pos, vel, kinds, grid, space


def _median_ms(samples) -> float:
    return float(np.median(samples) * 1e3)


def run(n_frames: int = N_FRAMES) -> list[dict]:
    """Time each drawing layer and the whole frame; returns one dict per measurement."""
    pygame.display.init()
    pos, vel, kinds, grid, space = make_scene()
    view = View(world_size=WORLD, screen_size=SCREEN)
    screen = pygame.Surface(SCREEN)
    cache = TerrainCache()
    fish = np.random.default_rng(SEED).normal((650.0, 500.0), (60.0, 30.0), (12, 2))
    fish_v = np.random.default_rng(SEED + 1).normal(0, 1, (12, 2))
    layers = {"clear": [], "terrain (cached)": [], "fluid": [], "bodies": [], "agents": [],
              "hud": [], "frame": []}
    draw_terrain(screen, view, grid, CELL, cache=cache)  # the first build is not a frame cost
    for f in range(n_frames + 3):
        p = pos + vel * (f / 60.0)
        t = [time.perf_counter()]
        screen.fill((200, 225, 240))
        t.append(time.perf_counter())
        draw_terrain(screen, view, grid, CELL, version=0, cache=cache)
        t.append(time.perf_counter())
        draw_fluid(screen, view, p, kinds, particle_radius=RADIUS)
        t.append(time.perf_counter())
        draw_space(screen, view, space)
        t.append(time.perf_counter())
        draw_agents(screen, view, "fish", fish, fish_v)
        t.append(time.perf_counter())
        draw_hud(screen, 0.5, 1, 3, f / 60.0)
        t.append(time.perf_counter())
        if f < 3:
            continue  # warm-up: lookup tables, fonts, rotated sprites
        for name, a, b in zip(list(layers)[:-1], t[:-1], t[1:]):
            layers[name].append(b - a)
        layers["frame"].append(t[-1] - t[0])

    # A dig changes the grid: the frame that sees it rebuilds the terrain image.
    rebuild = []
    rng = np.random.default_rng(SEED)
    for k in range(10):
        g = grid.copy()
        r, c = rng.integers(31, 60), rng.integers(2, 36)
        g[r - 1:r + 2, c - 1:c + 2] = 0
        t0 = time.perf_counter()
        draw_terrain(screen, view, g, CELL, version=k + 1, cache=cache)
        rebuild.append(time.perf_counter() - t0)

    # The shipped levels' terrain: 2 px cells; a 20 px brush dig patches only its region.
    fine = np.repeat(np.repeat(grid, int(CELL / FINE_CELL), axis=0), int(CELL / FINE_CELL), axis=1)
    fine_cache = TerrainCache()
    draw_terrain(screen, view, fine, FINE_CELL, version=0, cache=fine_cache)
    patch = []
    yy, xx = np.mgrid[0:fine.shape[0], 0:fine.shape[1]] * FINE_CELL
    for k in range(10):
        cx, cy = rng.uniform(60, 360), rng.uniform(320, 440)
        fine = fine.copy()
        fine[((xx - cx) ** 2 + (yy - cy) ** 2 < 100.0) & (fine == 1)] = 0
        t0 = time.perf_counter()
        draw_terrain(screen, view, fine, FINE_CELL, version=k + 1, cache=fine_cache)
        patch.append(time.perf_counter() - t0)

    results = [{"name": f"render {name}", "ms": round(_median_ms(v), 3),
                "particles": N_PARTICLES, "screen": f"{SCREEN[0]}x{SCREEN[1]}"}
               for name, v in layers.items()]
    results.append({"name": "render terrain rebuild after a dig", "ms": round(_median_ms(rebuild), 3),
                    "screen": f"{SCREEN[0]}x{SCREEN[1]}"})
    results[-2]["target_ms"] = 6.0
    results.append({"name": "render terrain patch after a 20 px dig, 2 px cells",
                    "ms": round(_median_ms(patch), 3), "screen": f"{SCREEN[0]}x{SCREEN[1]}",
                    "patches": fine_cache.patches, "rebuilds": fine_cache.rebuilds})
    return results


def main() -> None:
    for row in run():
        extra = f"  (target ≤ {row['target_ms']} ms)" if "target_ms" in row else ""
        print(f"{row['name']:<40s} {row['ms']:8.3f} ms{extra}")


if __name__ == "__main__":
    main()
