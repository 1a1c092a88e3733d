"""The diggable material grid drawn as a cached, textured, anti-aliased image (vectorised numpy).

Materials: 0 empty, 1 dirt, 2 rock, 3 algae, 4 hot, 5 cold. The image is built once per grid
state at roughly screen resolution and kept in a :class:`TerrainCache` until the grid changes;
after a dig only the changed region is re-rendered and written into the cached image.

Per pixel:

* **coverage** (alpha) comes from the solid field sampled at cell centres and interpolated
  bilinearly, thresholded at 0.5 with a one-pixel ramp: the same curve the smooth collision outline
  follows (marching squares on that field), so the drawn edge is where the water stops, and a dug
  disc shows as a clean round cut instead of a staircase of cells;
* **colour** is the material's deterministic value-noise texture (pebbles in dirt, frost streaks
  in ice, embers in hot rock); pixels of the anti-aliased fringe that fall in an empty cell take
  the material of the nearest solid cell;
* **rim**: a box-blurred solid field tells how deep inside the solid a pixel is; dirt darkens
  towards the edge (the dug edge of the game), the other materials get a bevel (light from the
  top-left, shade to the bottom-right) and rock a dark rounded outline, also where it meets dirt.

Every term has a support of at most ``_REACH`` cells, so a window rendered alone is
pixel-identical to the same part of the whole image.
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
_RIM = np.array([1.0, 0.34, 0.62, 0.65, 1.25, 1.15], dtype=np.float32)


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
    # The blotches keep about the same size on screen whatever the cell size (px).
    coarse = _value_noise(rng, (h, w), max(24, 3 * p)) - 0.5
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
            streak = np.sin((xx + yy) * (2 * np.pi / max(16, 2 * p))) > 0.85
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


_RIM_CELLS = 4
"""Box-blur radius (cells) of the depth field behind the rim and the bevel."""
_REACH = _RIM_CELLS + 2
"""Cells around a window whose contents change the window's pixels (blur + interpolation)."""
# How strongly each material shows the bevel (dimensionless, 0–1) and its rim outline darkness.
_BEVEL = np.array([0.0, 0.0, 0.55, 0.35, 0.25, 0.45], dtype=np.float32)
_OUTLINE = np.array([0.0, 0.0, 0.45, 0.25, 0.0, 0.2], dtype=np.float32)


def _box_blur(a: np.ndarray, r: int) -> np.ndarray:
    """Mean of ``a`` over a (2r+1)² box around each cell, edges padded by copy (separable)."""
    if r <= 0:
        return a
    k = 2 * r + 1
    p = np.pad(a, r, mode="edge")
    c = np.cumsum(np.pad(p, ((1, 0), (0, 0))), axis=0)
    p = (c[k:] - c[:-k]) / k
    c = np.cumsum(np.pad(p, ((0, 0), (1, 0))), axis=1)
    return ((c[:, k:] - c[:, :-k]) / k).astype(np.float32)


def _bilinear(field: np.ndarray, ys: np.ndarray, xs: np.ndarray, origin: tuple[int, int]) -> np.ndarray:
    """``field`` (values at cell centres) sampled at pixel positions ``ys``, ``xs`` (in cells from
    the grid's corner); ``origin`` is the (row, col) of ``field[0, 0]``. Separable: along x for
    every cell row, then along y."""
    fy = ys - 0.5 - origin[0]
    fx = xs - 0.5 - origin[1]
    y0 = np.clip(np.floor(fy).astype(np.intp), 0, field.shape[0] - 2)
    x0 = np.clip(np.floor(fx).astype(np.intp), 0, field.shape[1] - 2)
    ty = np.clip(fy - y0, 0.0, 1.0).astype(np.float32)[:, None]
    tx = np.clip(fx - x0, 0.0, 1.0).astype(np.float32)[None, :]
    left = field[:, x0]
    along_x = left + (field[:, x0 + 1] - left) * tx
    top = along_x[y0]
    return top + (along_x[y0 + 1] - top) * ty


def terrain_rgba(
    grid: np.ndarray,
    px_per_cell: int,
    palette: Sequence[Sequence[int]] = TERRAIN_PALETTE,
    seed: int = 7,
    window: tuple[int, int, int, int] | None = None,
) -> np.ndarray:
    """The terrain image as uint8 ``(rows * p, cols * p, 4)`` RGBA, ``p = px_per_cell`` pixels.

    Deterministic for a given grid, ``p`` and ``seed``; empty space has alpha 0 and the edge an
    anti-aliased alpha ramp one pixel wide. The world's border continues the edge cells outwards
    (no rim along the screen's edge). ``window = (r0, r1, c0, c1)`` renders only cells
    ``[r0:r1, c0:c1]``, pixel-identical to the same part of the whole image (used to patch the
    cached image after a dig).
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
    m = _REACH
    # The window grown by the reach, with the grid's edge cells repeated beyond its border.
    ri = np.clip(np.arange(r0 - m, r1 + m), 0, rows - 1)
    ci = np.clip(np.arange(c0 - m, c1 + m), 0, cols - 1)
    g = grid[np.ix_(ri, ci)]
    solid = (g != EMPTY).astype(np.float32)
    rock = (g == ROCK).astype(np.float32)
    depth = _box_blur(solid, _RIM_CELLS)
    # Cell-level slope of the depth: interpolated like the rest, so windows match the whole image.
    grad_y, grad_x = np.gradient(depth)
    # Material of the nearest solid cell, for fringe pixels over empty cells (3×3 neighbourhood).
    fill = g.copy()
    for dr, dc in ((0, 1), (0, -1), (1, 0), (-1, 0), (1, 1), (1, -1), (-1, 1), (-1, -1)):
        shifted = np.roll(np.roll(g, dr, axis=0), dc, axis=1)
        fill = np.where(fill == EMPTY, shifted, fill)
    origin = (r0 - m, c0 - m)
    ys = (np.arange(r0 * p, r1 * p) + 0.5) / p
    xs = (np.arange(c0 * p, c1 * p) + 0.5) / p
    cover = _bilinear(solid, ys, xs, origin)
    deep = _bilinear(depth, ys, xs, origin)
    rock_f = _bilinear(rock, ys, xs, origin)
    slope = _bilinear(grad_x + grad_y, ys, xs, origin)
    alpha = np.clip((cover - 0.5) * p + 0.5, 0.0, 1.0)
    # Nearest cell of each pixel, in the grown window.
    pr = (np.arange(r0 * p, r1 * p) // p - origin[0])[:, None]
    pc = (np.arange(c0 * p, c1 * p) // p - origin[1])[None, :]
    mat = fill[pr, pc]
    tex = _textures_for((rows * p, cols * p), p, palette, seed)
    rgb = tex[mat, np.arange(r0 * p, r1 * p)[:, None], np.arange(c0 * p, c1 * p)[None, :]].astype(np.float32)
    k = np.minimum(mat, len(_RIM) - 1)
    # Depth 0.5 at the edge of a straight wall, 1 deep inside: t = 0 at the edge, 1 at ~3 cells.
    t = np.clip((deep - 0.5) / 0.35, 0.0, 1.0) ** 1.6
    shade = _RIM[k] + (1.0 - _RIM[k]) * t
    # Bevel: brighten where the depth rises away from the top-left light, darken the other way.
    bevel = np.clip(slope * 6.0, -1.0, 1.0) * _BEVEL[k] * (1.0 - t)
    soft = 1.0 + (shade - 1.0) * 0.5
    shade = np.where(k == DIRT, shade, soft * (1.0 + bevel))
    # Rock's rounded outline: dark where its own field crosses one half (against dirt or air).
    line = np.exp(-(((rock_f - 0.5) * 2.0 * p) ** 2)) * _OUTLINE[k]
    shade = shade * (1.0 - line)
    rgb *= shade[..., None]
    out = np.empty(alpha.shape + (4,), dtype=np.uint8)
    out[..., :3] = np.clip(rgb, 0, 255)
    out[..., 3] = np.round(alpha * 255)
    return out


class TerrainCache:
    """Keeps the last drawn terrain image and the grid it shows.

    When only the grid changed (same size, view and palette), the cells that differ, grown by the
    renderer's reach, are re-rendered and written into the image in place (scaled to the screen
    when the texture is not at screen size) — a dig patches a small region instead of rebuilding
    the whole screen-sized image.
    """

    def __init__(self) -> None:
        self._base: tuple | None = None
        self._stamp: tuple | None = None
        self._grid: np.ndarray | None = None
        self._image: pygame.Surface | None = None
        self.rebuilds = 0
        """Full rebuilds of the image so far (for tests and profiling)."""
        self.patches = 0
        """In-place patches of the image after a grid change (for tests and profiling)."""
        self.last_patch: tuple[int, int, int, int] | None = None
        """Cells ``(r0, r1, c0, c1)`` the last patch re-rendered."""

    def image(self, base: tuple, stamp: tuple, grid: np.ndarray, build, patch) -> pygame.Surface:
        """The cached image, rebuilt by ``build(grid)`` or updated by ``patch(image, window)``."""
        if self._image is not None and base == self._base:
            if stamp == self._stamp:
                return self._image
            if self._grid.shape == grid.shape:
                changed = grid != self._grid
                rows = np.flatnonzero(changed.any(axis=1))
                if len(rows) == 0:
                    self._stamp = stamp
                    return self._image
                cols = np.flatnonzero(changed.any(axis=0))
                # A changed cell changes the pixels up to the reach around it.
                n_rows, n_cols = grid.shape
                window = (max(0, int(rows[0]) - _REACH), min(n_rows, int(rows[-1]) + 1 + _REACH),
                          max(0, int(cols[0]) - _REACH), min(n_cols, int(cols[-1]) + 1 + _REACH))
                patch(self._image, window)
                self.last_patch = window
                self._grid = grid.copy()
                self._stamp = stamp
                self.patches += 1
                return self._image
        self._image = build(grid)
        self._base, self._stamp, self._grid = base, stamp, grid.copy()
        self.rebuilds += 1
        return self._image


_DEFAULT_CACHE = TerrainCache()


def _rgba_surface(rgba: np.ndarray) -> pygame.Surface:
    """A per-pixel-alpha surface holding ``rgba`` (rows, cols, 4), in the display's pixel format
    when a display exists (its alpha blit is the fast path)."""
    h, w = rgba.shape[:2]
    surf = pygame.image.frombuffer(np.ascontiguousarray(rgba).tobytes(), (w, h), "RGBA")
    if pygame.display.get_init() and pygame.display.get_surface() is not None:
        return surf.convert_alpha()
    return surf.copy()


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
    # Texture at about one texel per screen pixel, then resampled to the exact size.
    p = max(1, int(round(cell_size * view.scale)))
    tex_size = (cols * p, rows * p)

    def build(g: np.ndarray) -> pygame.Surface:
        img = _rgba_surface(terrain_rgba(g, p, palette))
        if img.get_size() != size:
            img = pygame.transform.smoothscale(img, size)
        return img

    def patch(img: pygame.Surface, window: tuple[int, int, int, int]) -> None:
        r0, r1, c0, c1 = window
        piece = _rgba_surface(terrain_rgba(grid, p, palette, window=window))
        fx, fy = size[0] / tex_size[0], size[1] / tex_size[1]
        # The screen pixels the window covers (rounded outwards when the texture is scaled).
        dx0, dy0 = int(c0 * p * fx), int(r0 * p * fy)
        dx1, dy1 = min(size[0], -int(-c1 * p * fx // 1)), min(size[1], -int(-r1 * p * fy // 1))
        if (dx1 - dx0, dy1 - dy0) != piece.get_size():
            piece = pygame.transform.smoothscale(piece, (dx1 - dx0, dy1 - dy0))
        rect = pygame.Rect(dx0, dy0, dx1 - dx0, dy1 - dy0)
        img.fill((0, 0, 0, 0), rect)
        img.blit(piece, rect.topleft, special_flags=pygame.BLEND_RGBA_ADD)

    surface.blit(cache.image(base, stamp, np.asarray(grid, dtype=np.uint8), build, patch),
                 (x0, y0))
