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
    window: tuple[int, int, int, int] | None = None,
) -> np.ndarray:
    """The terrain image as uint8 ``(rows * p, cols * p, 4)`` RGBA, ``p = px_per_cell`` pixels.

    Deterministic for a given grid, ``p`` and ``seed``; empty cells have alpha 0. Solid pixels
    within half a cell of empty space are darkened (the dug edge), darkest at the boundary.
    ``window = (r0, r1, c0, c1)`` renders only cells ``[r0:r1, c0:c1]``, pixel-identical to the
    same part of the whole image (used to patch the cached image after a dig).
    """
    grid = np.asarray(grid, dtype=np.uint8)
    if grid.ndim != 2:
        raise ValueError(f"terrain grid must be 2-D (rows, cols), got shape {grid.shape}")
    palette = tuple(tuple(int(c) for c in col) for col in palette)
    if grid.size and int(grid.max()) >= len(palette):
        raise ValueError(f"terrain material {int(grid.max())} has no palette entry")
    p = max(1, int(px_per_cell))
    rows, cols = grid.shape
    r0, r1, c0, c1 = (0, rows, 0, cols) if window is None else window
    # One cell of margin: the rim (reach ≤ p/2 pixels) of a cell depends on its neighbours.
    e0, e1, f0, f1 = max(0, r0 - 1), min(rows, r1 + 1), max(0, c0 - 1), min(cols, c1 + 1)
    mat = np.repeat(np.repeat(grid[e0:e1, f0:f1], p, axis=0), p, axis=1)
    h, w = mat.shape
    tex = _textures_for((rows * p, cols * p), p, palette, seed)
    out = np.empty((h * w, 4), dtype=np.uint8)
    ys = np.arange(e0 * p, e1 * p)[:, None]
    xs = np.arange(f0 * p, f1 * p)[None, :]
    out[:, :3] = tex[mat, ys, xs].reshape(-1, 3)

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
    out = out.reshape(h, w, 4)
    return out[(r0 - e0) * p:(r1 - e0) * p, (c0 - f0) * p:(c1 - f0) * p]


class TerrainCache:
    """Keeps the last drawn terrain image and the grid it shows.

    When only the grid changed (same size, view and palette) and the image is at texture
    resolution, the cells that differ are re-rendered into the image in place — a dig patches a
    few cells instead of rebuilding the whole screen-sized image.
    """

    def __init__(self) -> None:
        self._base: tuple | None = None
        self._stamp: tuple | None = None
        self._grid: np.ndarray | None = None
        self._image: pygame.Surface | None = None
        self._patchable = False
        self.rebuilds = 0
        """Full rebuilds of the image so far (for tests and profiling)."""
        self.patches = 0
        """In-place patches of the image after a grid change (for tests and profiling)."""

    def image(self, base: tuple, stamp: tuple, grid: np.ndarray, build, patch) -> pygame.Surface:
        """The cached image, rebuilt by ``build(grid)`` or updated by ``patch(image, window)``."""
        if self._image is not None and base == self._base:
            if stamp == self._stamp:
                return self._image
            if self._patchable and self._grid.shape == grid.shape:
                changed = grid != self._grid
                rows = np.flatnonzero(changed.any(axis=1))
                if len(rows) == 0:
                    self._stamp = stamp
                    return self._image
                cols = np.flatnonzero(changed.any(axis=0))
                # Grow by one cell: a dug cell changes the dark rim of its neighbours too.
                n_rows, n_cols = grid.shape
                patch(self._image, (max(0, int(rows[0]) - 1), min(n_rows, int(rows[-1]) + 2),
                                    max(0, int(cols[0]) - 1), min(n_cols, int(cols[-1]) + 2)))
                self._grid = grid.copy()
                self._stamp = stamp
                self.patches += 1
                return self._image
        self._image, self._patchable = build(grid)
        self._base, self._stamp, self._grid = base, stamp, grid.copy()
        self.rebuilds += 1
        return self._image


_DEFAULT_CACHE = TerrainCache()


# Empty cells become this colour key. Terrain colours are earthy: none is pure magenta.
_KEY = (255, 0, 255)


def _keyed_surface(rgba: np.ndarray) -> pygame.Surface:
    """An opaque surface with empty pixels set to a colour key.

    The terrain's alpha is all-or-nothing, and a colour-keyed blit costs a fraction of a
    per-pixel-alpha blit of the same size — this layer covers the whole screen every frame.
    """
    h, w = rgba.shape[:2]
    surf = pygame.Surface((w, h), 0, 32)
    rgb = np.where(rgba[..., 3:] > 0, rgba[..., :3], np.uint8(_KEY))
    # surfarray is indexed (x, y): transpose rows/cols.
    pix = pygame.surfarray.pixels3d(surf)
    pix[...] = rgb.transpose(1, 0, 2)
    del pix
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
    base = (grid.shape, float(cell_size), size, tuple(tuple(int(c) for c in col) for col in palette))
    # Texture at about one texel per screen pixel, then resampled once to the exact size.
    p = max(1, int(round(cell_size * view.scale)))

    def build(g: np.ndarray):
        img = _keyed_surface(terrain_rgba(g, p, palette))
        exact = img.get_size() == size
        if not exact:
            # Nearest-neighbour keeps the colour key exact (smoothing would blend it in).
            img = pygame.transform.scale(img, size)
        # No RLEACCEL: writing pixels into an RLE-encoded surface (the patch) crashed pygame-ce
        # 2.5.8 here, and the plain colour-keyed blit is already ~0.3 ms at 960×640.
        img.set_colorkey(_KEY)
        return img, exact

    def patch(img: pygame.Surface, window: tuple[int, int, int, int]) -> None:
        r0, r1, c0, c1 = window
        rgba = terrain_rgba(grid, p, palette, window=window)
        rgb = np.where(rgba[..., 3:] > 0, rgba[..., :3], np.uint8(_KEY))
        pix = pygame.surfarray.pixels3d(img)
        pix[c0 * p:c1 * p, r0 * p:r1 * p] = rgb.transpose(1, 0, 2)
        del pix

    surface.blit(cache.image(base, stamp, np.asarray(grid, dtype=np.uint8), build, patch),
                 (x0, y0))
