"""A bucket you move with the mouse, scooping water out of a tank — liquidplay inside your own
pymunk + pygame program.

What it shows: your own ``pymunk.Space`` with your own bodies (a static tank, a kinematic U-shaped
bucket made of three segments), a ``liquidplay.Fluid`` living beside it, one
``liquidplay.world.World.step(FRAME)`` per frame at a fixed step, and the liquidplay drawing
functions (``View``, ``draw_fluid``, ``draw_space``) used in your own render loop. The bucket is
kinematic: it is driven by its velocity (set toward the mouse every frame), which is how the
fluid's two-way coupling sees it move, so it carries the water it holds.

Controls: move the mouse to move the bucket; the mouse wheel tilts it; Esc quits.
``--frames N`` runs N frames headless with a scripted bucket path and exits; ``--out PNG``
saves the last frame.
"""

from __future__ import annotations

import argparse
import math
import os

import numpy as np

WORLD = (800.0, 600.0)  # Space units (px at zoom 1)
GRAVITY = 980.0  # px/s², y down
FRAME = 1.0 / 60.0  # s, fixed step: never feed clock deltas into physics
SPACING = 7.0  # particle spacing, px
TANK = (420.0, 330.0, 780.0, 580.0)  # the water tank's inner box, px
BUCKET_SIZE = (120.0, 90.0)  # inner width and depth of the bucket, px
BUCKET_WALL = 4.0  # segment radius, px
MAX_BUCKET_SPEED = 900.0  # px/s: the bucket follows the mouse no faster than this
BACKGROUND = (214, 232, 244)


def build():
    """The user's own Space (tank + bucket) and a fluid beside it, stepped by a World."""
    import pymunk

    from liquidplay.fluid import Fluid, FluidDef
    from liquidplay.world import World

    space = pymunk.Space()
    space.gravity = (0.0, GRAVITY)
    x0, y0, x1, y1 = TANK
    static = space.static_body
    walls = [pymunk.Segment(static, a, b, 6.0) for a, b in
             (((x0, y0 - 60), (x0, y1)), ((x0, y1), (x1, y1)), ((x1, y1), (x1, y0 - 60)))]
    for w in walls:
        w.friction = 0.6
    space.add(*walls)

    bucket = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
    bucket.position = (220.0, 200.0)
    w, h = BUCKET_SIZE
    corners = [(-w / 2, -h / 2), (-w / 2, h / 2), (w / 2, h / 2), (w / 2, -h / 2)]
    sides = [pymunk.Segment(bucket, corners[i], corners[i + 1], BUCKET_WALL) for i in range(3)]
    for s in sides:
        s.friction = 0.6
        s.color = (120, 150, 190)
    space.add(bucket, *sides)

    fluid = Fluid(space, FluidDef(spacing=SPACING, seed=1), bounds=(0.0, 0.0, *WORLD))
    fluid.add_box((x0 + 8, y0 - 20, x1 - 8, y1 - 8))
    return space, bucket, fluid, World(space, fluid)


def drive_bucket(bucket, target, tilt: float) -> None:
    """Set the kinematic bucket's velocities so it reaches ``target`` (px) and ``tilt`` (rad)
    in one frame, speed-limited (a teleported body would fling the water)."""
    d = np.subtract(target, tuple(bucket.position))
    v = d / FRAME
    speed = float(np.hypot(*v))
    if speed > MAX_BUCKET_SPEED:
        v *= MAX_BUCKET_SPEED / speed
    bucket.velocity = (float(v[0]), float(v[1]))
    bucket.angular_velocity = max(-3.0, min(3.0, (tilt - bucket.angle) / FRAME))


def water_in_bucket(bucket, positions: np.ndarray) -> int:
    """Particles inside the bucket's inner box, counted in the bucket's own frame (vectorised)."""
    if len(positions) == 0:
        return 0
    c, s = math.cos(bucket.angle), math.sin(bucket.angle)
    p = positions - np.asarray(tuple(bucket.position))
    local_x = p[:, 0] * c + p[:, 1] * s
    local_y = -p[:, 0] * s + p[:, 1] * c
    w, h = BUCKET_SIZE
    return int(np.count_nonzero((np.abs(local_x) < w / 2) & (np.abs(local_y) < h / 2)))


def scripted_target(frame: int) -> tuple[tuple[float, float], float]:
    """The headless bucket path: over the tank, down into the water, up and away."""
    t = frame * FRAME
    x = 220.0 + min(1.0, t / 0.8) * 380.0
    y = 200.0 + 220.0 * math.sin(min(math.pi, max(0.0, t - 0.8) * 1.5))
    return (x, y), 0.0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, help="run N frames headless, then exit")
    parser.add_argument("--out", help="save the last frame to this PNG")
    args = parser.parse_args(argv)
    if args.frames is not None:
        os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    import pygame

    from liquidplay.render import View, draw_fluid, draw_space, save_png
    from liquidplay.render.hud import font

    pygame.display.init()
    pygame.font.init()
    screen = pygame.display.set_mode((int(WORLD[0]), int(WORLD[1])), pygame.RESIZABLE)
    pygame.display.set_caption("liquidplay example: bucket")
    view = View(world_size=WORLD, screen_size=screen.get_size())
    space, bucket, fluid, world = build()
    target, tilt = tuple(bucket.position), 0.0
    clock = pygame.time.Clock()
    frame = 0
    running = True
    while running and (args.frames is None or frame < args.frames):
        for event in pygame.event.get():
            if event.type == pygame.QUIT or (event.type == pygame.KEYDOWN and event.key == pygame.K_ESCAPE):
                running = False
            elif event.type == pygame.MOUSEMOTION:
                w = view.to_world(event.pos)
                target = (float(w[0]), float(w[1]))
            elif event.type == pygame.MOUSEWHEEL:
                tilt = max(-1.2, min(1.2, tilt + 0.1 * event.y))
            elif event.type == pygame.VIDEORESIZE:
                screen = pygame.display.set_mode(event.size, pygame.RESIZABLE)
                view = view.resized(screen.get_size())
        if args.frames is not None:
            target, tilt = scripted_target(frame)
        drive_bucket(bucket, target, tilt)
        world.step(FRAME)
        screen.fill(BACKGROUND)
        draw_fluid(screen, view, fluid.positions, fluid.kinds, particle_radius=fluid.radius)
        draw_space(screen, view, space, draw_static=True)
        text = f"in the bucket: {water_in_bucket(bucket, fluid.positions)} of {fluid.count} particles"
        screen.blit(font(26).render(text, True, (30, 40, 60)), (12, 10))
        pygame.display.flip()
        frame += 1
        if args.frames is None:
            clock.tick(60)  # only waits: the physics always steps FRAME
    if args.frames is not None and frame:
        print(f"{frame} frames: {text}")  # a headless run's outcome: the last frame's status line
    if args.out:
        save_png(screen, args.out)
    pygame.quit()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
