"""A water wheel turned by a spout, driving a small mechanism — liquidplay's fluid pushing your
own pymunk bodies.

What it shows: a dynamic wheel (a hub and six paddles on one body) pinned to the world with a
``PivotJoint``; a ``liquidplay`` spout pours water onto the paddles on one side, and the
two-way coupling of the fluid turns the wheel — there is no scripted torque. A ``GearJoint``
links the wheel to a small cog that spins three times faster with a crank on it: the
mechanism. A drain under the wheel removes the water that fell through, so the scene runs
forever at a steady particle count.

Controls: Space turns the spout on and off; Up/Down change its rate; Esc quits.
``--frames N`` runs N frames headless and exits; ``--out PNG`` saves the last frame.
"""

from __future__ import annotations

import argparse
import math
import os

WORLD = (800.0, 600.0)  # Space units (px at zoom 1)
GRAVITY = 980.0  # px/s², y down
FRAME = 1.0 / 60.0  # s, fixed step
SPACING = 6.0  # particle spacing, px
WHEEL_CENTER = (360.0, 330.0)  # px
WHEEL_RADIUS = 120.0  # paddle tip radius, px
HUB_RADIUS = 28.0  # px
PADDLES = 6
WHEEL_DENSITY = 1.5  # mass per px² (water is 1.0): a heavy oak wheel, steady under the jet
SPOUT_POSITION = (250.0, 120.0)  # px: above the left paddles, so the wheel turns anticlockwise
SPOUT_RATE = 600.0  # particles/s
SPOUT_SPEED = 600.0  # px/s: rate × spacing² / width, so the stream leaves at the water's rest density
# (slower, the spout's rows come out closer than a spacing and the stream bursts apart at once)
COG_CENTER = (620.0, 240.0)  # px
COG_RADIUS = 40.0  # px
GEAR_RATIO = 3.0  # the cog turns this many times per wheel turn
DRAIN = (0.0, 540.0, 800.0, 600.0)  # px: the basin floor swallows the water
BACKGROUND = (226, 236, 226)


def build():
    """The user's Space (wheel, pivot, gear, cog) and a fluid with a spout and a drain."""
    import pymunk

    from liquidplay.fluid import Fluid, FluidDef
    from liquidplay.fluid.sources import SpoutDef
    from liquidplay.world import World

    space = pymunk.Space()
    space.gravity = (0.0, GRAVITY)
    wheel = pymunk.Body()
    wheel.position = WHEEL_CENTER
    shapes = [pymunk.Circle(wheel, HUB_RADIUS)]
    for k in range(PADDLES):
        a = 2 * math.pi * k / PADDLES
        tip = (WHEEL_RADIUS * math.cos(a), WHEEL_RADIUS * math.sin(a))
        shapes.append(pymunk.Segment(wheel, (0.0, 0.0), tip, 5.0))
    for s in shapes:
        s.density = WHEEL_DENSITY
        s.friction = 0.8
        s.color = (196, 138, 70)
    space.add(wheel, *shapes)
    space.add(pymunk.PivotJoint(space.static_body, wheel, WHEEL_CENTER))

    cog = pymunk.Body()
    cog.position = COG_CENTER
    cog_shape = pymunk.Circle(cog, COG_RADIUS)
    crank = pymunk.Segment(cog, (0.0, 0.0), (COG_RADIUS * 0.9, 0.0), 4.0)
    for s in (cog_shape, crank):
        s.density = 0.05
        s.color = (150, 160, 175)
    # The cog is out of the water's way; the filter keeps it from touching the wheel's paddles.
    cog_shape.filter = crank.filter = pymunk.ShapeFilter(group=1)
    space.add(cog, cog_shape, crank)
    space.add(pymunk.PivotJoint(space.static_body, cog, COG_CENTER))
    # A gear joint keeps cog angle = wheel angle / ratio (pymunk's convention), so the ratio
    # -1/GEAR_RATIO makes the cog turn GEAR_RATIO times faster the other way, as meshing gears do.
    space.add(pymunk.GearJoint(wheel, cog, 0.0, -1.0 / GEAR_RATIO))

    fluid = Fluid(space, FluidDef(spacing=SPACING, seed=2), bounds=(0.0, 0.0, *WORLD))
    spout = fluid.add_spout(SpoutDef(position=SPOUT_POSITION, angle=math.pi / 2, speed=SPOUT_SPEED,
                                     rate=SPOUT_RATE, spread=math.radians(2.0), width=36.0))
    fluid.add_drain(DRAIN)
    return space, wheel, cog, fluid, spout, World(space, fluid)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, help="run N frames headless, then exit")
    parser.add_argument("--out", help="save the last frame to this PNG")
    args = parser.parse_args(argv)
    if args.frames is not None:
        os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    import pygame

    from liquidplay.render import View, draw_fluid, draw_space, draw_sprite, save_png
    from liquidplay.render.hud import font

    pygame.display.init()
    pygame.font.init()
    screen = pygame.display.set_mode((int(WORLD[0]), int(WORLD[1])), pygame.RESIZABLE)
    pygame.display.set_caption("liquidplay example: water wheel")
    view = View(world_size=WORLD, screen_size=screen.get_size())
    space, wheel, cog, fluid, spout, world = build()
    clock = pygame.time.Clock()
    frame = 0
    running = True
    while running and (args.frames is None or frame < args.frames):
        for event in pygame.event.get():
            if event.type == pygame.QUIT or (event.type == pygame.KEYDOWN and event.key == pygame.K_ESCAPE):
                running = False
            elif event.type == pygame.KEYDOWN and event.key == pygame.K_SPACE:
                spout.enabled = not spout.enabled
            elif event.type == pygame.KEYDOWN and event.key in (pygame.K_UP, pygame.K_DOWN):
                from dataclasses import replace

                rate = spout.definition.rate * (1.25 if event.key == pygame.K_UP else 0.8)
                spout.definition = replace(spout.definition, rate=max(20.0, min(1000.0, rate)))
            elif event.type == pygame.VIDEORESIZE:
                screen = pygame.display.set_mode(event.size, pygame.RESIZABLE)
                view = view.resized(screen.get_size())
        world.step(FRAME)
        screen.fill(BACKGROUND)
        draw_sprite(screen, view, "spout", (SPOUT_POSITION[0], SPOUT_POSITION[1] - 16.0),
                    angle=math.pi / 2)
        draw_fluid(screen, view, fluid.positions, fluid.kinds, particle_radius=fluid.radius)
        draw_space(screen, view, space)
        rpm = wheel.angular_velocity * 60.0 / (2 * math.pi)
        text = (f"wheel {rpm:+6.1f} rpm   cog {cog.angular_velocity * 60 / (2 * math.pi):+6.1f} rpm"
                f"   {fluid.count} particles   spout {'on' if spout.enabled else 'off'}")
        screen.blit(font(24).render(text, True, (30, 40, 40)), (12, 10))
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
