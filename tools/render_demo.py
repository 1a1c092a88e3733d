"""Render a demo scene to PNG: a tank of water beside dirt and rock, a duck, a box, some fish.

Usage: ``python tools/render_demo.py [OUT.png]`` (default ``/tmp/liquidplay_demo.png``). Runs
headless. The water is a jittered block of particles plus a falling splash — no simulation, so
this shows the drawing alone.
"""

from __future__ import annotations

import os
import sys

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

import numpy as np  # noqa: E402
import pygame  # noqa: E402
import pymunk  # noqa: E402

from liquidplay.render import (View, draw_agents, draw_fluid, draw_hud, draw_space,  # noqa: E402
                               draw_sprite, draw_terrain, save_png)

WORLD = (960.0, 640.0)
CELL = 10.0
RADIUS = 4.0
BACKGROUND_TOP = (196, 226, 246)
BACKGROUND_BOTTOM = (236, 228, 210)


def demo_grid() -> np.ndarray:
    """A 64 × 96 material grid: a dirt hill with a dug channel, a rock shelf, algae, hot, cold."""
    rows, cols = int(WORLD[1] / CELL), int(WORLD[0] / CELL)
    g = np.zeros((rows, cols), np.uint8)
    y, x = np.mgrid[0:rows, 0:cols]
    surface = 34 + (4 * np.sin(x / 7.0)).astype(int)
    g[y >= surface] = 1
    g[(y >= 56)] = 2                                   # rock floor
    g[(x >= 52) & (x < 58) & (y >= 28)] = 2            # rock wall of the tank
    g[(x >= 58) & (y >= 18) & (y < 56)] = 0            # the tank: open above the floor
    g[(x >= 92) & (y >= 18)] = 2                       # right tank wall
    g[(x >= 8) & (x < 50) & (y >= 40) & (y < 44)] = 0  # a dug tunnel
    g[(x >= 20) & (x < 24) & (y >= 34) & (y < 40)] = 0  # and the shaft into it
    g[(x >= 30) & (x < 38) & (y >= 44) & (y < 46)] = 3  # algae under the tunnel
    g[(x >= 40) & (x < 46) & (y >= 52) & (y < 56)] = 4  # hot coals
    g[(x >= 2) & (x < 8) & (y >= 50) & (y < 56)] = 5    # ice
    return g


def demo_particles(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A tank full of water (kind 0), a poison pocket (1), a splash and a steam puff (3)."""
    xs, ys = np.meshgrid(np.arange(586.0, 916.0, 2 * RADIUS), np.arange(330.0, 556.0, 2 * RADIUS))
    tank = np.c_[xs.ravel(), ys.ravel()] + rng.normal(0, 0.8, (xs.size, 2))
    splash = rng.normal((720.0, 250.0), (30.0, 25.0), (160, 2))
    tunnel = np.c_[rng.uniform(100, 300, 200), rng.uniform(425, 437, 200)]
    steam = rng.normal((330.0, 250.0), (16.0, 10.0), (70, 2))
    pos = np.concatenate([tank, splash, tunnel, steam])
    kinds = np.concatenate([np.zeros(len(tank) + len(splash), int),
                            np.ones(len(tunnel), int), np.full(len(steam), 3)])
    return pos, kinds


def demo_space() -> pymunk.Space:
    """A wooden box floating in the tank and a ball resting on the dirt."""
    space = pymunk.Space()
    box = pymunk.Body(1.0, 100.0)
    box.position = (680.0, 318.0)
    box.angle = 0.25
    space.add(box, pymunk.Poly.create_box(box, (60.0, 40.0)))
    ball = pymunk.Body(1.0, 100.0)
    ball.position = (420.0, 310.0)
    space.add(ball, pymunk.Circle(ball, 18.0))
    plank = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
    space.add(plank, pymunk.Segment(plank, (600.0, 170.0), (760.0, 150.0), 5.0))
    return space


def background(size: tuple[int, int]) -> pygame.Surface:
    """A vertical sky-to-sand gradient, built from one column scaled across."""
    w, h = size
    t = np.linspace(0.0, 1.0, h)[:, None]
    col = (np.array(BACKGROUND_TOP) * (1 - t) + np.array(BACKGROUND_BOTTOM) * t).astype(np.uint8)
    strip = pygame.Surface((1, h))
    pygame.surfarray.pixels3d(strip)[0] = col
    return pygame.transform.scale(strip, (w, h))


def render(screen_size=(960, 640)) -> pygame.Surface:
    rng = np.random.default_rng(3)
    view = View(world_size=WORLD, screen_size=screen_size)
    screen = pygame.Surface(screen_size)
    screen.blit(background(screen_size), (0, 0))
    pos, kinds = demo_particles(rng)
    draw_terrain(screen, view, demo_grid(), CELL)
    draw_sprite(screen, view, "spout", (620.0, 120.0))
    draw_sprite(screen, view, "drain", (900.0, 160.0))
    draw_sprite(screen, view, "switch_on", (120.0, 318.0))
    draw_sprite(screen, view, "fan", (500.0, 100.0), angle=0.3)
    draw_fluid(screen, view, pos, kinds, particle_radius=RADIUS)
    draw_space(screen, view, demo_space())
    draw_sprite(screen, view, "duck_empty", (820.0, 314.0))
    draw_sprite(screen, view, "duck_filled", (220.0, 412.0))
    fish = rng.normal((760.0, 470.0), (50.0, 25.0), (6, 2))
    draw_agents(screen, view, "fish", fish, rng.normal(0, 1, (6, 2)) * (1.0, 0.3), scale=0.8)
    birds = np.array([[160.0, 90.0], [210.0, 70.0], [250.0, 110.0]])
    draw_agents(screen, view, "bird", birds, [[1.0, -0.2], [1.0, 0.1], [-1.0, 0.0]])
    draw_hud(screen, 0.42, 1, 3, 12.3)
    return screen


def main(argv: list[str]) -> None:
    out = argv[1] if len(argv) > 1 else "/tmp/liquidplay_demo.png"
    pygame.display.init()
    save_png(render(), out)
    print(out)


if __name__ == "__main__":
    main(sys.argv)
