"""``World``: one ``step(dt)`` that advances a user's pymunk Space with its fluid, flock and fields.

The World orders calls; it re-implements none of them. One frame of ``dt`` seconds runs:

1. **fields** — flow primitives push the particles (``fields.apply_to_particles`` → a velocity
   change given to ``fluid.add_velocity``) and put their forces on the dynamic bodies
   (``fields.apply_to_bodies``, forces that the coming ``space.step`` integrates);
2. **fluid** — ``fluid.step(dt)``: its substeps, each with the two-way coupling to the dynamic and
   kinematic bodies (the bodies advance inside the fluid at their velocities, the particles are
   projected out of them, the opposite impulses change the bodies' velocities at once);
3. **flock** — ``flock.step(dt, fluid, fields)``: agents read the water as it is after step 2;
4. **space** — ``space.step(dt / space_substeps)`` ``space_substeps`` times: the bodies move along
   the velocities the water gave them, and collide with each other and the walls.

Why this order: the fluid runs before the Space so that the velocities the water gives a body
are the ones the Space integrates (semi-implicit: a floating body is carried and stopped in the
same frame), and it advanced the bodies exactly as ``space.step`` then will, so the poses the
particles saw and the poses the bodies reach agree. Fields come first because they are the
frame's external input; the flock comes after the fluid because fish swim in this frame's water.
Keep ``dt`` fixed: a varying step adds energy.
"""

from __future__ import annotations

import math

import pymunk

from liquidplay.ranges import time_step

__all__ = ["World"]


class World:
    """A pymunk Space (still the user's) with an optional Fluid, Flock and Fields beside it.

    ``space_substeps`` (1–16, dimensionless): ``space.step`` calls per frame; 2 at 1/60 s keeps
    stacked bodies and joints stiff without costing much (200 boxes step in ~0.25 ms).
    ``field_relaxation`` (s, 0.05–1): how fast fields pull particles toward the flow.
    """

    def __init__(self, space: pymunk.Space, fluid=None, flock=None, fields=None,
                 space_substeps: int = 2, field_relaxation: float = 0.2) -> None:
        if not 1 <= int(space_substeps) <= 16:
            raise ValueError(f"space_substeps must be 1..16, got {space_substeps!r}")
        if not field_relaxation > 0:
            raise ValueError(f"field_relaxation must be positive, got {field_relaxation!r}")
        for part, name in ((fluid, "fluid"), (flock, "flock")):
            if part is not None and getattr(part, "space", space) not in (space, None):
                raise ValueError(f"the {name} belongs to another Space")
        self.space = space
        self.fluid = fluid
        self.flock = flock
        self.fields = fields
        self.space_substeps = int(space_substeps)
        self.field_relaxation = float(field_relaxation)
        self.time = 0.0
        self.frame = 0

    def _check_bodies(self) -> None:
        """A dynamic body with no mass or no moment (one whose shapes were all removed, or that
        never had any and was given none by hand) makes pymunk's ``space.step`` fail an assertion
        after the fluid and the flock have moved: refuse the frame first, naming the body."""
        import pymunk

        for body in self.space.bodies:
            if body.body_type == pymunk.Body.DYNAMIC and not (body.mass > 0.0 and body.moment > 0.0):
                raise ValueError(f"World.step: dynamic body {body!r} has mass {body.mass} and moment "
                                 f"{body.moment}: give it shapes with a density, or a mass and a moment, "
                                 "or remove it from the Space")

    def step(self, dt: float) -> None:
        """Advance everything by ``dt`` seconds in the order of the module docstring. A
        ``ValueError`` the fluid raises for the Space (``Fluid.check_step``) comes before
        anything moves."""
        dt = time_step(dt)
        fluid, fields = self.fluid, self.fields
        if fluid is not None:
            fluid.check_step()  # a frame the fluid refuses must not have run its fields first
        self._check_bodies()
        if fields is not None:
            if fluid is not None and fluid.count:
                dv = fields.apply_to_particles(fluid.positions, fluid.velocities, dt, self.field_relaxation)
                fluid.add_velocity(dv)
            fields.apply_to_bodies(self.space)
        if fluid is not None:
            fluid.step(dt)
        if self.flock is not None:
            self.flock.step(dt, fluid=fluid, fields=fields)
        h = dt / self.space_substeps
        for _ in range(self.space_substeps):
            self.space.step(h)
        self.time += dt
        self.frame += 1
