"""How a fluid kind looks beyond its colour: translucency, a glossy highlight, a sheen, and the
per-particle colours of mixing kinds (pygame only).

``water.draw_fluid`` draws every kind as a smooth surface from its density field; a ``Look``
adds two layers to that surface, both whole-grid operations on the kind's 8-bit field at ¼
resolution:

* a highlight where the surface faces up and to the left (the light of the scene): the field
  minus the same field shifted from above-left is positive only inside a surface that faces the
  light, so a thin bright crescent follows every up-left rim. Jelly gets a white one (glossy),
  oil a violet one (its sheen);
* for kinds whose particles mix colours, the body is drawn in grey and multiplied by the blurred
  mean colour of the particles in each cell, so blends show where they happened;
* a glow (fire): the kind's field blurred twice as wide, added (``BLEND_RGB_ADD``) in the glow
  colour over what lies around it, so a flame lights the water and rock it rises past.

A grainy look (sand) draws no surface at all: each particle is a small disc of the kind's colour,
its shade jittered by the particle's id (``grain_shades``) and lit from the upper left
(``draw_grains``), so a heap reads as loose grains rather than a liquid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pygame

__all__ = ["Look", "LOOKS_BY_NAME", "look_for", "highlight_code", "draw_highlight",
           "multiply_colors", "grain_shades", "draw_grains", "draw_glow"]


@dataclass(frozen=True)
class Look:
    """Extra drawing of one fluid kind; the defaults draw nothing extra."""

    alpha: int | None = None
    """Opacity of the body, 0–255 (None: the kind's default)."""
    edge_tint: tuple[int, int, int] | None = None
    """Colour the surface rim is mixed toward, RGB (None: the kind's default)."""
    highlight: float = 0.0
    """Strength of the up-left highlight, dimensionless (0 none, ~1 glossy)."""
    highlight_color: tuple[int, int, int] = (255, 255, 255)
    """Colour of the highlight, RGB (white gloss; a tint reads as a sheen)."""
    grains: bool = False
    """Draw each particle as a grain (``draw_grains``) instead of a smooth surface."""
    glow: float = 0.0
    """Strength of an additive glow around the body, dimensionless (0 none, 1 a flame's)."""
    glow_color: tuple[int, int, int] = (255, 140, 40)
    """Colour the glow adds, RGB."""


LOOKS_BY_NAME: dict[str, Look] = {
    # Jelly: see-through, a white rim and a strong gloss.
    "jelly": Look(alpha=150, edge_tint=(255, 255, 255), highlight=1.6),
    # Oil: nearly opaque and dark, a violet-blue sheen along the top.
    "oil": Look(alpha=240, edge_tint=(120, 100, 140), highlight=0.8, highlight_color=(170, 150, 235)),
    # Sand: loose grains, each its own shade.
    "sand": Look(grains=True),
    # Fire: a bright yellow rim on orange, glowing (added light, so it brightens what it crosses).
    "fire": Look(alpha=235, edge_tint=(255, 240, 140), glow=1.0, glow_color=(255, 120, 20)),
}
"""Looks of the kinds that have one, by fluid name."""


def look_for(name: str) -> Look:
    """The look of the fluid kind called ``name`` (plain ``Look()`` when it has none)."""
    return LOOKS_BY_NAME.get(name, Look())


def highlight_code(code: np.ndarray, shift: int, threshold: int, strength: float) -> np.ndarray:
    """uint8 (h, w) alpha of the highlight of an 8-bit field grid ``code`` (module docstring):
    ``strength`` × 3 × (field − the field ``shift`` cells up and left), inside the surface
    (``code`` ≥ ``threshold``) only."""
    c = code.astype(np.float32)
    above = np.zeros_like(c)
    above[shift:, shift:] = c[:-shift, :-shift]
    light = np.clip(c - above, 0.0, None) * (3.0 * strength)
    light[code < threshold] = 0.0
    return np.clip(light, 0, 255).astype(np.uint8)


def draw_highlight(surface: pygame.Surface, light: np.ndarray, origin, ds: int, color) -> None:
    """Blit the highlight alpha grid ``light`` (h, w) in ``color``, upsampled ``ds``×, at
    ``origin`` (px)."""
    gh, gw = light.shape
    low = pygame.Surface((gw, gh), pygame.SRCALPHA, 32)
    low.fill((*color, 0))
    alpha = pygame.surfarray.pixels_alpha(low)
    alpha[...] = light.T
    del alpha
    surface.blit(pygame.transform.smoothscale(low, (gw * ds, gh * ds)), origin)


def draw_glow(surface: pygame.Surface, code: np.ndarray, origin, ds: int, color, strength: float) -> None:
    """Add the glow of an 8-bit field grid ``code`` (h, w; already blurred as wide as the glow
    should reach) in ``color`` × ``strength`` × field/255, upsampled ``ds``×, at ``origin`` (px)."""
    gh, gw = code.shape
    light = code.astype(np.float32) * (strength / 255.0)
    rgb = np.clip(light[..., None] * np.asarray(color, dtype=np.float32), 0, 255).astype(np.uint8)
    low = pygame.Surface((gw, gh), 0, 32)
    pygame.surfarray.blit_array(low, rgb.transpose(1, 0, 2))
    surface.blit(pygame.transform.smoothscale(low, (gw * ds, gh * ds)), origin, special_flags=pygame.BLEND_RGB_ADD)


def multiply_colors(shaded: pygame.Surface, rgb_grid: np.ndarray) -> None:
    """Multiply the RGB of ``shaded`` (alpha kept) by the colour grid ``rgb_grid`` (h, w, 3),
    0–255, upsampled to the surface's size."""
    gh, gw, _ = rgb_grid.shape
    tint = pygame.Surface((gw, gh), 0, 32)
    pygame.surfarray.blit_array(tint, np.clip(rgb_grid, 0, 255).astype(np.uint8).transpose(1, 0, 2))
    tint = pygame.transform.smoothscale(tint, shaded.get_size())
    shaded.blit(tint, (0, 0), special_flags=pygame.BLEND_RGB_MULT)


GRAIN_JITTER = 0.35
"""Spread of the grains' brightness, a fraction of the kind's colour (0.825–1.175×)."""


def grain_shades(ids: np.ndarray, color) -> np.ndarray:
    """(n, 3) float RGB 0–255 of grains with particle ``ids``: ``color`` (RGB) scaled in
    brightness by 1 ± ``GRAIN_JITTER``/2 and warmed or cooled a little, both from the id through
    the golden-ratio sequence (a grain keeps its shade for life; neighbours differ)."""
    ids = np.asarray(ids, dtype=np.float64)
    bright = 1.0 + GRAIN_JITTER * (np.modf(ids * 0.6180339887498949)[0] - 0.5)
    warm = 0.12 * (np.modf(ids * 0.7548776662466927)[0] - 0.5)
    rgb = np.asarray(color, dtype=np.float64)[None, :3] * bright[:, None]
    rgb[:, 0] *= 1.0 + warm
    rgb[:, 2] *= 1.0 - warm
    return np.clip(rgb, 0.0, 255.0)


def draw_grains(surface: pygame.Surface, screen_xy: np.ndarray, shades: np.ndarray, radius_px: float) -> None:
    """Draw grains as discs of ``radius_px`` at ``screen_xy`` (n, 2, pixels) in ``shades``
    (n, 3 RGB), lit from the upper left (brighter there, darker at the lower right), straight into
    ``surface``'s pixels in one vector pass (later grains cover earlier ones)."""
    r = max(1.0, float(radius_px))
    reach = int(np.ceil(r))
    dx, dy = np.meshgrid(np.arange(-reach, reach + 1), np.arange(-reach, reach + 1))
    inside = dx * dx + dy * dy <= r * r + 0.25
    dx, dy = dx[inside], dy[inside]
    light = 1.0 - 0.18 * (dx + dy) / (2.0 * r)  # (k,) brighter up-left
    centre = np.rint(np.asarray(screen_xy, dtype=np.float64)).astype(np.int64)
    px = centre[:, 0:1] + dx[None, :]
    py = centre[:, 1:2] + dy[None, :]
    w, h = surface.get_size()
    ok = (px >= 0) & (px < w) & (py >= 0) & (py < h)
    rgb = np.clip(shades[:, None, :] * light[None, :, None], 0, 255).astype(np.uint8)
    pixels = pygame.surfarray.pixels3d(surface)
    pixels[px[ok], py[ok]] = rgb[ok]
    del pixels
