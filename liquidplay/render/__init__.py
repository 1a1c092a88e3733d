"""pygame drawing for liquidplay: liquid surface, terrain, bodies, sprites, HUD, PNG/GIF export.

The only part of liquidplay (with ``play.py`` and ``examples/``) that imports pygame. Everything
here draws from plain data — particle arrays, the material grid, a pymunk Space — through a
:class:`View`, the one place where Space units become screen pixels. Headless use: set
``SDL_VIDEODRIVER=dummy`` before importing pygame.

The names below are imported on first use, so ``liquidplay.render.view`` (the world↔screen
mapping, numpy only) can be imported where pygame is not installed; touching a drawing function
imports pygame.
"""

from __future__ import annotations

import importlib

_SOURCES = {
    "View": "view",
    "draw_fluid": "water", "FluidStyle": "water", "FLUID_COLORS": "water",
    "draw_terrain": "terrain_draw", "TerrainCache": "terrain_draw", "TERRAIN_PALETTE": "terrain_draw",
    "draw_space": "bodies", "draw_shape": "bodies",
    "load_sprite": "sprites", "draw_sprite": "sprites", "draw_agents": "sprites", "SPRITE_NAMES": "sprites",
    "draw_hud": "hud",
    "save_png": "export", "GifWriter": "export",
}

__all__ = list(_SOURCES)


def __getattr__(name: str):
    module = _SOURCES.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
