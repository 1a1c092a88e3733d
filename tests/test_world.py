"""World.step runs one frame in the documented order: fields, fluid, flock, then the Space."""

from __future__ import annotations

import numpy as np
import pymunk
import pytest

from liquidplay import Fields, Flock, FlockDef, Fluid, FluidDef, UniformFlow, World


def test_world_steps_fields_fluid_flock_then_space(monkeypatch):
    space = pymunk.Space()
    space.gravity = (0, 980)
    fluid = Fluid(space, FluidDef(bounds=(0, 0, 300, 300)))
    fluid.add_box((50, 50, 120, 120))
    flock = Flock(space, FlockDef(bounds=(0, 0, 300, 300)))
    flock.add(np.array([[200.0, 200.0], [220.0, 200.0]]))
    fields = Fields([UniformFlow(velocity=(10.0, 0.0))])
    calls = []

    def spy(owner, name):
        real = getattr(owner, name)

        def wrapper(*args, **kwargs):
            calls.append(f"{type(owner).__name__}.{name}")
            return real(*args, **kwargs)

        monkeypatch.setattr(owner, name, wrapper)

    for owner, name in ((fields, "apply_to_particles"), (fields, "apply_to_bodies"), (fluid, "step"),
                        (flock, "step"), (space, "step")):
        spy(owner, name)
    World(space, fluid=fluid, flock=flock, fields=fields, space_substeps=2).step(1 / 60)
    assert calls == ["Fields.apply_to_particles", "Fields.apply_to_bodies", "Fluid.step", "Flock.step",
                     "Space.step", "Space.step"]


def test_flock_state_is_read_only_like_the_fluids():
    space = pymunk.Space()
    fluid = Fluid(space, FluidDef(bounds=(0, 0, 300, 300)))
    fluid.add_box((20, 200, 280, 290))
    flock = Flock(space, FlockDef(bounds=(0, 0, 300, 300)))
    flock.add(np.array([[150.0, 250.0], [150.0, 50.0]]), kind="fish")
    World(space, fluid=fluid, flock=flock).step(1 / 60)
    assert flock.in_water.tolist() == [True, False]
    for view in (flock.positions, flock.velocities, flock.kinds, flock.in_water, flock.stranded,
                 flock.dry_time, fluid.positions):
        with pytest.raises(ValueError):
            view[0] = view[0]
    flock.set_velocities(1, (0.0, 50.0))
    assert flock.velocities[1].tolist() == [0.0, 50.0]


def test_a_dynamic_body_without_mass_is_refused_before_anything_moves():
    """A dynamic body whose only shape was removed has mass and moment 0: pymunk would step it
    to a NaN position without a word. World.step refuses the frame first, naming the body; a
    shapeless body given a mass and a moment by hand steps as pymunk has it."""
    space = pymunk.Space()
    space.gravity = (0.0, 980.0)
    body = pymunk.Body()
    body.position = (100.0, 100.0)
    ball = pymunk.Circle(body, 5.0)
    ball.density = 1.0
    space.add(body, ball)
    fluid = Fluid(space, FluidDef(bounds=(0, 0, 300, 300)))
    fluid.add_box((20, 200, 280, 290))
    world = World(space, fluid=fluid)
    world.step(1 / 60)
    space.remove(ball)
    positions = fluid.positions.copy()
    with pytest.raises(ValueError, match="dynamic body .* mass 0.0"):
        world.step(1 / 60)
    np.testing.assert_array_equal(fluid.positions, positions)
    assert world.frame == 1 and np.isfinite(tuple(body.position)).all()
    body.mass, body.moment = 2.0, 50.0
    world.step(1 / 60)
    assert world.frame == 2 and body.velocity.y > 0.0
