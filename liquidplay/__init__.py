"""liquidplay: a 2D game-physics layer on pymunk with a numpy particle fluid.

Units, once for the whole package: lengths are pymunk Space units (pixels at zoom 1), **y grows
downward** as on a pygame screen (so gravity is ``(0, +g)``), time is in seconds, masses follow
pymunk's convention (shape density × area), and densities are mass per Space unit². Angles are
measured from +x toward +y: in the Python API in **radians** (``SpoutDef.angle``, ``FanFlow``,
``FlockDef.view_angle``, pymunk's body angles; π/2 points down the screen), in level files in
degrees (90° points down). Every numeric setting's unit and stable range is kept once, in
:mod:`liquidplay.ranges`, and checked when a definition is made.

Nothing here imports pygame: ``liquidplay.render`` and ``liquidplay.play`` are the only modules
that do, and they are imported on their own.
"""

from liquidplay.fields import (
    BoxRegion,
    CircleRegion,
    FanFlow,
    Fields,
    SourceFlow,
    UniformFlow,
    VortexFlow,
)
from liquidplay.flock import AgentKind, Flock, FlockDef, FlockEvent, order_parameter, run_vicsek
from liquidplay.fluid import Fluid, FluidDef, FluidKind
from liquidplay.fluid.sources import Drain, Spout, SpoutDef
from liquidplay.game import FRAME, Game, GameEvent
from liquidplay.level import Level, LevelError, load_level, parse_level
from liquidplay.terrain import Material, Terrain
from liquidplay.world import World

__all__ = [
    "World",
    "Fluid", "FluidDef", "FluidKind", "SpoutDef", "Spout", "Drain",
    "Flock", "FlockDef", "AgentKind", "FlockEvent", "order_parameter", "run_vicsek",
    "Fields", "UniformFlow", "SourceFlow", "VortexFlow", "FanFlow", "BoxRegion", "CircleRegion",
    "Terrain", "Material",
    "Level", "LevelError", "load_level", "parse_level",
    "Game", "GameEvent", "FRAME",
]
__version__ = "0.1.0"
