"""A fish tank: a school of fish swimming in liquidplay water, stirred by a fan — a Flock and
Fields in your own pymunk + pygame program.

What it shows: a static glass tank (your own pymunk segments) full of ``liquidplay.Fluid`` water;
a ``liquidplay.flock.Flock`` of fish that steer as boids (separation, alignment, cohesion), stay
in the water (the "water" medium) and avoid the glass and a rock; a ``liquidplay.fields.FanFlow``
pump in the tank's corner that drives a current through the water (and the fish riding it);
``World.step`` runs them all in its documented order. Drawn with ``draw_fluid``, ``draw_agents``
and ``draw_sprite`` (the fan, with streaks that show its flow).

Controls: F switches the pump on and off; click to scare the fish away from that point;
Esc quits. ``--frames N`` runs N frames headless and exits; ``--out PNG`` saves the last frame.
"""

from __future__ import annotations

import argparse
import math
import os

import numpy as np

WORLD = (800.0, 600.0)  # Space units (px at zoom 1)
GRAVITY = 980.0  # px/s², y down
FRAME = 1.0 / 60.0  # s, fixed step
SPACING = 8.0  # particle spacing, px: a coarse fluid keeps this example light
TANK = (60.0, 140.0, 740.0, 560.0)  # inner box of the glass, px
WATER_TOP = 230.0  # px: the water surface at rest
FISH = 40  # agents
PUMP_POSITION = (110.0, 500.0)  # px, bottom left of the tank
PUMP_DIRECTION = math.atan2(-0.25, 1.0)  # radians: blows right and a little up
PUMP_SPEED = 220.0  # px/s at the nozzle
PUMP_RANGE = 520.0  # px
SCARE_SECONDS = 1.5  # how long a click scares the fish, s
SEED = 4
BACKGROUND = (40, 52, 66)


def build():
    """The tank (user's Space), water, fish and a pump, all stepped by one World."""
    import pymunk

    from liquidplay.fields import FanFlow, Fields
    from liquidplay.flock import AgentKind, Flock, FlockDef
    from liquidplay.fluid import Fluid, FluidDef
    from liquidplay.world import World

    space = pymunk.Space()
    space.gravity = (0.0, GRAVITY)
    x0, y0, x1, y1 = TANK
    glass = [pymunk.Segment(space.static_body, a, b, 6.0) for a, b in
             (((x0, y0), (x0, y1)), ((x0, y1), (x1, y1)), ((x1, y1), (x1, y0)))]
    rock = pymunk.Poly(space.static_body, [(420, y1), (470, y1 - 70), (540, y1 - 90), (600, y1)])
    for s in glass:
        s.color = (170, 200, 215)
    rock.color = (110, 112, 120)
    space.add(*glass, rock)

    fluid = Fluid(space, FluidDef(spacing=SPACING, seed=SEED), bounds=(0.0, 0.0, *WORLD))
    fluid.add_box((x0 + 6, WATER_TOP, x1 - 6, y1 - 6))

    flock = Flock(space, FlockDef(kinds=(AgentKind("fish", "water"),), max_speed=90.0, min_speed=30.0),
                  bounds=TANK, seed=SEED)
    rng = np.random.default_rng(SEED)
    pts = np.stack((rng.uniform(x0 + 60, x1 - 60, FISH), rng.uniform(WATER_TOP + 40, y1 - 120, FISH)), 1)
    ang = rng.uniform(0, 2 * math.pi, FISH)
    flock.add(pts, 40.0 * np.stack((np.cos(ang), np.sin(ang)), 1), kind="fish")

    fields = Fields([FanFlow(PUMP_POSITION, PUMP_DIRECTION, PUMP_SPEED, math.radians(36.0), PUMP_RANGE, name="pump")])
    return space, fluid, flock, fields, World(space, fluid, flock, fields)


def flow_streaks(fields, spacing: float = 40.0):
    """Lattice points where the pump blows and its velocity there: where to draw flow hints."""
    from liquidplay.fields import flow_support, flow_velocity

    xs, ys = np.meshgrid(np.arange(20.0, WORLD[0], spacing), np.arange(20.0, WORLD[1], spacing))
    pts = np.stack((xs.ravel(), ys.ravel()), 1)
    flow = fields.flows[0]
    pts = pts[flow_support(flow, pts)]
    return pts, flow_velocity(flow, pts)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, help="run N frames headless, then exit")
    parser.add_argument("--out", help="save the last frame to this PNG")
    args = parser.parse_args(argv)
    if args.frames is not None:
        os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    import pygame

    from liquidplay.render import View, draw_agents, draw_fluid, draw_space, draw_sprite, save_png
    from liquidplay.render.hud import font

    pygame.display.init()
    pygame.font.init()
    screen = pygame.display.set_mode((int(WORLD[0]), int(WORLD[1])), pygame.RESIZABLE)
    pygame.display.set_caption("liquidplay example: fish tank")
    view = View(world_size=WORLD, screen_size=screen.get_size())
    space, fluid, flock, fields, world = build()
    streak_pts, streak_vel = flow_streaks(fields)
    streak_dir = streak_vel / np.maximum(1e-9, np.hypot(*streak_vel.T))[:, None]
    scare_until = -1.0
    clock = pygame.time.Clock()
    frame = 0
    running = True
    while running and (args.frames is None or frame < args.frames):
        for event in pygame.event.get():
            if event.type == pygame.QUIT or (event.type == pygame.KEYDOWN and event.key == pygame.K_ESCAPE):
                running = False
            elif event.type == pygame.KEYDOWN and event.key == pygame.K_f:
                fields.set_enabled("pump", not fields.enabled[0])
            elif event.type == pygame.MOUSEBUTTONDOWN and event.button == 1:
                w = view.to_world(event.pos)
                flock.flee_point = (float(w[0]), float(w[1]))
                scare_until = world.time + SCARE_SECONDS
            elif event.type == pygame.VIDEORESIZE:
                screen = pygame.display.set_mode(event.size, pygame.RESIZABLE)
                view = view.resized(screen.get_size())
        if flock.flee_point is not None and world.time >= scare_until:
            flock.flee_point = None
        world.step(FRAME)

        screen.fill(BACKGROUND)
        pump_on = fields.enabled[0]
        if pump_on:
            # Streaks drift along the flow: a hint of where the pump pushes.
            phase = (world.time / 1.2) % 1.0
            a = view.to_screen(streak_pts + streak_dir * (phase - 0.5) * 40.0).tolist()
            b = view.to_screen(streak_pts + streak_dir * ((phase - 0.5) * 40.0 + 14.0)).tolist()
            for p, q in zip(a, b):
                pygame.draw.line(screen, (120, 160, 190), p, q, 2)
        draw_fluid(screen, view, fluid.positions, fluid.kinds, particle_radius=fluid.radius)
        draw_agents(screen, view, "fish", flock.positions, flock.velocities, scale=0.7)
        draw_space(screen, view, space, draw_static=True)
        draw_sprite(screen, view, "fan", PUMP_POSITION, angle=world.time * 12.0 if pump_on else 0.0)
        wet = int(np.count_nonzero(flock.in_water)) if len(flock.in_water) else flock.count
        text = (f"{flock.count} fish ({wet} in water)   {fluid.count} particles   "
                f"pump {'on' if pump_on else 'off'} (F)")
        screen.blit(font(24).render(text, True, (230, 236, 245)), (12, 10))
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
