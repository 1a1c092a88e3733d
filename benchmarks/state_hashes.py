"""Hash the simulation state of every shipped level and of two small tanks, per backend.

Each level is played by its recorded solution for N frames (``Game.step``, the solution's digs
and taps at their frames); each tank (PBF and SPH water with a ball of 2 ρ0 in a U of static
segments) runs alone. Printed per line: backend, scene, particle count, and the first 12 hex
digits of a SHA-256 over the particles' positions and velocities and the bodies' positions.

What it is for: a change that should not alter results (a refactor, a faster loop that does
the same arithmetic in the same order, an option that is off by default) must leave every hash
as it was; run it before and after and ``diff`` the outputs. A hash that moves names the level
or tank whose physics the change touched. The same tree run twice gives the same hashes (the
project's determinism guarantee), so any difference is the change's.

    python benchmarks/state_hashes.py [--frames N] [--backends numba,numpy]
"""

from __future__ import annotations

import argparse
import hashlib

import numpy as np
import pymunk

from liquidplay.fluid import Fluid, FluidDef
from liquidplay.game import Game
from liquidplay.level import default_levels_dir, load_level


def digest(*arrays: np.ndarray) -> str:
    """The first 12 hex digits of the SHA-256 of the arrays' bytes, in order."""
    m = hashlib.sha256()
    for a in arrays:
        m.update(np.ascontiguousarray(a).tobytes())
    return m.hexdigest()[:12]


def level_hash(path, backend: str, frames: int) -> tuple[int, str]:
    """Particle count and state hash of a level after ``frames`` frames of its recorded solution."""
    level = load_level(path)
    game = Game(level, backend=backend, stop_when_done=False)
    todo = sorted(level.solution, key=lambda a: a.frame)
    k = 0
    for _ in range(frames):
        while k < len(todo) and todo[k].frame <= game.frame:
            action = todo[k]
            k += 1
            if hasattr(action, "points"):
                game.dig(action.points, action.radius)
            else:
                game.tap(action.position)
        game.step()
    fluid = game.scene.fluid
    bodies = np.array([b.position for b in game.scene.space.bodies], dtype=float).ravel()
    return fluid.count, digest(fluid.positions, fluid.velocities, bodies)


def tank_hash(solver: str, backend: str) -> tuple[int, str]:
    """Particle count and state hash of a water column falling beside a 2 ρ0 ball in a U of
    static segments (80 frames of PBF, 40 of SPH)."""
    space = pymunk.Space()
    space.gravity = (0, 980)
    static = pymunk.Body(body_type=pymunk.Body.STATIC)
    walls = [pymunk.Segment(static, (20, 20), (20, 300), 1), pymunk.Segment(static, (20, 300), (400, 300), 1),
             pymunk.Segment(static, (400, 300), (400, 20), 1)]
    ball = pymunk.Body(2.0, pymunk.moment_for_circle(2.0, 0, 20))
    ball.position = (200, 60)
    space.add(static, *walls, ball, pymunk.Circle(ball, 20))
    fluid = Fluid(space, FluidDef(spacing=6, solver=solver, backend=backend, bounds=(0, 0, 420, 320)))
    fluid.add_box((30, 100, 150, 290))
    for _ in range(40 if solver == "sph" else 80):
        fluid.step(1 / 60)
        space.step(1 / 60)
    return fluid.count, digest(fluid.positions, fluid.velocities, np.array([ball.position, ball.velocity]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=150, help="frames each level is played (default 150)")
    parser.add_argument("--backends", default="numba,numpy", help="comma-separated backends (default numba,numpy)")
    args = parser.parse_args()
    for backend in args.backends.split(","):
        for path in sorted(default_levels_dir().glob("*.json")):
            count, h = level_hash(path, backend, args.frames)
            print(backend, path.stem, count, h, flush=True)
        for solver in ("pbf", "sph"):
            count, h = tank_hash(solver, backend)
            print(backend, solver, count, h, flush=True)


if __name__ == "__main__":
    main()
