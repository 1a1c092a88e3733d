"""The diggable material grid drawn as a cached, textured image (vectorised numpy).

Materials: 0 empty, 1 dirt, 2 rock, 3 algae, 4 hot, 5 cold. The image is built once per grid
state at roughly screen resolution — per-material base colour, a deterministic value-noise
texture, a darker rim where a solid cell meets empty space (for dirt this is the visible dug
edge) — and kept in a :class:`TerrainCache` until the grid changes. Empty cells are transparent.
"""

from __future__ import annotations

import hashlib
from typing import Sequence

import numpy as np
import pygame

from liquidplay.render.view import View

__all__ = ["TERRAIN_PALETTE", "EMPTY", "DIRT", "ROCK", "ALGAE", "HOT", "COLD",
           "terrain_rgba", "TerrainCache", "draw_terrain"]

EMPTY, DIRT, ROCK, ALGAE, HOT, COLD = 0, 1, 2, 3, 4, 5

# Base colour per material code (index = code). Empty is never drawn.
TERRAIN_PALETTE: tuple[tuple[int, int, int], ...] = (
    (0, 0, 0),        # empty
    (134, 92, 56),    # dirt: soil brown
    (122, 124, 130),  # rock: cool grey
    (64, 150, 62),    # algae: green
    (226, 84, 30),    # hot: glowing red-orange
    (168, 216, 240),  # cold: icy blue
)
# How much each material's brightness follows the coarse / fine noise (dimensionless, 0–0.5).
_COARSE = np.array([0.0, 0.22, 0.30, 0.20, 0.35, 0.10], dtype=np.float32)
_FINE = np.array([0.0, 0.22, 0.10, 0.18, 0.10, 0.06], dtype=np.float32)
# Brightness factor at the rim where a solid meets empty (dirt's dug edge is darkest).
_RIM = np.array([1.0, 0.42, 0.62, 0.65, 1.25, 1.15], dtype=np.float32)


def _value_noise(rng: np.random.Generator, shape: tuple[int, int], period: int) -> np.ndarray:
    """Smooth value noise in [0, 1]: a coarse random lattice bilinearly interpolated."""
    h, w = shape
    lat = rng.random((h // period + 2, w // period + 2), dtype=np.float32)
    y = np.arange(h, dtype=np.float32) / period
    x = np.arange(w, dtype=np.float32) / period
    y0 = y.astype(np.intp)
    x0 = x.astype(np.intp)
    fy = (y - y0)[:, None]
    fx = (x - x0)[None, :]
    # Smoothstep weights hide the lattice's diamond pattern.
    fy = fy * fy * (3 - 2 * fy)
    fx = fx * fx * (3 - 2 * fx)
    a = lat[np.ix_(y0, x0)]
    b = lat[np.ix_(y0, x0 + 1)]
    c = lat[np.ix_(y0 + 1, x0)]
    d = lat[np.ix_(y0 + 1, x0 + 1)]
    return (a * (1 - fx) + b * fx) * (1 - fy) + (c * (1 - fx) + d * fx) * fy


def _material_textures(
    shape: tuple[int, int], p: int, palette: tuple, seed: int
) -> np.ndarray:
    """Every material's texture over the whole image: uint8 ``(n_materials, h, w, 3)``.

    Independent of the grid, so it is built once per image size and reused on every dig.
    """
    h, w = shape
    n = len(palette)
    rng = np.random.default_rng(seed)
    coarse = _value_noise(rng, (h, w), max(4, 3 * p)) - 0.5
    fine = rng.random((h, w), dtype=np.float32) - 0.5
    grains = rng.random((h, w), dtype=np.float32)
    yy, xx = np.mgrid[0:h, 0:w]
    tex = np.empty((n, h, w, 3), dtype=np.uint8)
    for m in range(n):
        k = min(m, len(_COARSE) - 1)
        shade = 1.0 + _COARSE[k] * coarse + _FINE[k] * fine
        rgb = np.asarray(palette[m], dtype=np.float32) * shade[..., None]
        if m == DIRT:
            # Pebbles in the soil: sparse light and dark grains.
            rgb[grains > 0.985] = (176, 142, 104)
            rgb[grains < 0.012] = (82, 54, 32)
        elif m == COLD:
            # Diagonal frost streaks.
            streak = np.sin((xx + yy) * (2 * np.pi / max(6, 2 * p))) > 0.85
            rgb[streak] = rgb[streak] * 0.5 + 127
        elif m == HOT:
            # Brighter embers where the coarse noise peaks.
            ember = coarse > 0.2
            rgb[ember] = rgb[ember] * 0.6 + np.float32([255, 200, 80]) * 0.4
        np.clip(rgb, 0, 255, out=rgb)
        tex[m] = rgb
    return tex


_TEXTURES: dict[tuple, np.ndarray] = {}


def _textures_for(shape, p, palette, seed) -> np.ndarray:
    key = (shape, p, palette, seed)
    tex = _TEXTURES.get(key)
    if tex is None:
        # One entry is enough: a level uses one grid size; drop any other to bound memory.
        _TEXTURES.clear()
        tex = _TEXTURES[key] = _material_textures(shape, p, palette, seed)
    return tex


def terrain_rgba(
    grid: np.ndarray,
    px_per_cell: int,
    palette: Sequence[Sequence[int]] = TERRAIN_PALETTE,
    seed: int = 7,
) -> np.ndarray:
    """The terrain image as uint8 ``(rows * p, cols * p, 4)`` RGBA, ``p = px_per_cell`` pixels.

    Deterministic for a given grid, ``p`` and ``seed``; empty cells have alpha 0. Solid pixels
    within about a third of a cell of empty space are darkened (the dug edge), darkest at the
    boundary.
    """
    grid = np.asarray(grid, dtype=np.uint8)
    if grid.ndim != 2:
        raise ValueError(f"terrain grid must be 2-D (rows, cols), got shape {grid.shape}")
    palette = tuple(tuple(int(c) for c in col) for col in palette)
    if grid.size and int(grid.max()) >= len(palette):
        raise ValueError(f"terrain material {int(grid.max())} has no palette entry")
    p = max(1, int(px_per_cell))
    mat = np.repeat(np.repeat(grid, p, axis=0), p, axis=1)
    h, w = mat.shape
    tex = _textures_for((h, w), p, palette, seed).reshape(-1, 3)
    flat = mat.ravel().astype(np.intp) * (h * w) + np.arange(h * w)
    out = np.empty((h * w, 4), dtype=np.uint8)
    out[:, :3] = tex.take(flat, axis=0)

    # Rim: distance (chessboard, in pixels) from the nearest empty pixel, up to r.
    empty = mat == EMPTY
    r = max(1, int(round(p * 0.5)))
    dist = np.where(empty, 0, r + 1).astype(np.int8)
    reach = empty.copy()
    for d in range(1, r + 1):
        grown = reach.copy()
        grown[1:, :] |= reach[:-1, :]
        grown[:-1, :] |= reach[1:, :]
        grown[:, 1:] |= reach[:, :-1]
        grown[:, :-1] |= reach[:, 1:]
        dist[grown & ~reach] = d
        reach = grown
    rim = np.flatnonzero((dist.ravel() <= r) & ~empty.ravel())
    if len(rim):
        m = np.minimum(mat.ravel()[rim], len(_RIM) - 1)
        # Full rim factor at the boundary, fading linearly to none at distance r + 1.
        t = (dist.ravel()[rim].astype(np.float32) - 1) / r
        f = _RIM[m] + (1 - _RIM[m]) * t
        out[rim, :3] = np.clip(out[rim, :3] * f[:, None], 0, 255)
    out[:, 3] = np.where(empty.ravel(), 0, 255)
    return out.reshape(h, w, 4)


class TerrainCache:
    """Keeps the last drawn terrain image; rebuilt only when the grid, view or palette change."""

    def __init__(self) -> None:
        self._key: tuple | None = None
        self._image: pygame.Surface | None = None
        self.rebuilds = 0
        """How many times the image was rebuilt (for tests and profiling)."""

    def image(self, key: tuple, build) -> pygame.Surface:
        if key != self._key or self._image is None:
            self._image = build()
            self._key = key
            self.rebuilds += 1
        return self._image


_DEFAULT_CACHE = TerrainCache()


def _rgba_surface(rgba: np.ndarray) -> pygame.Surface:
    h, w = rgba.shape[:2]
    surf = pygame.Surface((w, h), pygame.SRCALPHA, 32)
    # surfarray is indexed (x, y): transpose rows/cols.
    pix = pygame.surfarray.pixels3d(surf)
    pix[...] = rgba[..., :3].transpose(1, 0, 2)
    del pix
    alpha = pygame.surfarray.pixels_alpha(surf)
    alpha[...] = rgba[..., 3].T
    del alpha
    return surf


def draw_terrain(
    surface: pygame.Surface,
    view: View,
    grid: np.ndarray,
    cell_size: float,
    palette: Sequence[Sequence[int]] = TERRAIN_PALETTE,
    origin: tuple[float, float] = (0.0, 0.0),
    version: int | None = None,
    cache: TerrainCache | None = None,
) -> None:
    """Draw the material grid ``(rows, cols)`` uint8 onto ``surface``.

    ``cell_size`` is the side of one cell in Space units, ``origin`` the world position of the
    grid's top-left corner (Space units). The image is cached: pass ``version`` (a counter the
    terrain bumps on every change) to skip hashing the grid, else its bytes are hashed.
    """
    grid = np.asarray(grid)
    cache = _DEFAULT_CACHE if cache is None else cache
    stamp = ("v", int(version)) if version is not None else (
        "h", hashlib.blake2b(np.ascontiguousarray(grid).tobytes(), digest_size=16).digest())
    rows, cols = grid.shape
    scr0 = view.to_screen_float(origin)
    scr1 = view.to_screen_float((origin[0] + cols * cell_size, origin[1] + rows * cell_size))
    x0, y0 = int(round(scr0[0])), int(round(scr0[1]))
    size = (int(round(scr1[0])) - x0, int(round(scr1[1])) - y0)
    if size[0] <= 0 or size[1] <= 0:
        return
    key = (stamp, grid.shape, float(cell_size), size,
           tuple(tuple(int(c) for c in col) for col in palette))

    def build() -> pygame.Surface:
        # Texture at about one texel per screen pixel, then resampled once to the exact size.
        p = max(1, int(round(cell_size * view.scale)))
        img = _rgba_surface(terrain_rgba(grid, p, palette))
        if img.get_size() != size:
            img = pygame.transform.smoothscale(img, size)
        return img

    surface.blit(cache.image(key, build), (x0, y0))
