"""pygame drawing for liquidplay: liquid surface, terrain, bodies, sprites, HUD, PNG/GIF export.

The only part of liquidplay (with ``play.py`` and ``examples/``) that imports pygame. Everything
here draws from plain data — particle arrays, the material grid, a pymunk Space — through a
:class:`View`, the one place where Space units become screen pixels. Headless use: set
``SDL_VIDEODRIVER=dummy`` before importing pygame.
"""

from liquidplay.render.bodies import draw_shape, draw_space
from liquidplay.render.export import GifWriter, save_png
from liquidplay.render.hud import draw_hud
from liquidplay.render.sprites import SPRITE_NAMES, draw_agents, draw_sprite, load_sprite
from liquidplay.render.terrain_draw import TERRAIN_PALETTE, TerrainCache, draw_terrain
from liquidplay.render.view import View
from liquidplay.render.water import FLUID_COLORS, FluidStyle, draw_fluid

__all__ = [
    "View",
    "draw_fluid", "FluidStyle", "FLUID_COLORS",
    "draw_terrain", "TerrainCache", "TERRAIN_PALETTE",
    "draw_space", "draw_shape",
    "load_sprite", "draw_sprite", "draw_agents", "SPRITE_NAMES",
    "draw_hud",
    "save_png", "GifWriter",
]
