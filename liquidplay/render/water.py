"""Fluid particles drawn as a smooth liquid surface (a metaball look), vectorised.

Pipeline per fluid kind, every step a whole-array operation:

1. splat the particles bilinearly into a density grid at ¼ screen resolution (``np.bincount``);
2. blur it with a separable Gaussian (numpy slices), so the particle lattice disappears;
3. upsample ×2 with ``pygame.transform.smoothscale`` (C, bilinear) to ½ resolution;
4. map the 8-bit field through a per-kind RGBA lookup table: transparent below the threshold,
   a short alpha ramp (anti-aliasing), a lighter band just above it (the surface edge), then the
   body colour, a little deeper where the field is denser;
5. upsample ×2 again with ``smoothscale`` and alpha-blit onto the target.

Only the bounding box of each kind's particles is processed, so a small puddle costs little.
The field is normalised by the density of a filled region, assuming the rest spacing of the
particles is ``2 × particle_radius``: the threshold at half that density puts the drawn surface
where a block of particles ends (half a spacing beyond the outermost centres).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
import pygame

from liquidplay.render.fluid_looks import (Look, draw_glow, draw_grains, draw_highlight, grain_shades,
                                           highlight_code, multiply_colors)
from liquidplay.render.view import View

__all__ = [
    "FLUID_COLORS",
    "FLUID_ALPHA",
    "FLUID_COLORS_BY_NAME",
    "colors_for",
    "FluidStyle",
    "splat_density",
    "blur_field",
    "fluid_lut",
    "draw_fluid",
]

# Body colours per fluid kind, indexed like the fluid's kind codes: water, poison, ooze, steam.
FLUID_COLORS: tuple[tuple[int, int, int], ...] = (
    (40, 120, 230),   # water: clear blue
    (150, 60, 200),   # poison: green-purple (purple body, green edge, see _EDGE_TINTS)
    (50, 110, 30),    # ooze: dark green
    (215, 220, 228),  # steam: pale grey
)
# Opacity of each kind's body, 0–255: steam is a thin veil, ooze nearly opaque.
FLUID_ALPHA: tuple[int, ...] = (200, 215, 235, 120)
# The same colours by fluid name, for kinds listed by name (``FluidKind.name``).
FLUID_COLORS_BY_NAME: dict[str, tuple[int, int, int]] = {
    "water": FLUID_COLORS[0],
    "poison": FLUID_COLORS[1],
    "ooze": FLUID_COLORS[2],
    "steam": FLUID_COLORS[3],
}


def colors_for(names: Sequence[str]) -> tuple[tuple[tuple[int, int, int], ...], tuple[int, ...]]:
    """Colours and opacities for kinds given by name, in that order (unknown names: water's).

    >>> colors_for(["steam", "water"])[1]
    (120, 200)
    """
    order = ("water", "poison", "ooze", "steam")
    idx = [order.index(n) if n in order else 0 for n in names]
    return tuple(FLUID_COLORS[i] for i in idx), tuple(FLUID_ALPHA[i] for i in idx)


# The surface edge colour is the body colour mixed towards this tint (poison gets a green rim).
_EDGE_TINTS: tuple[tuple[int, int, int], ...] = (
    (200, 235, 255),
    (150, 255, 120),
    (140, 200, 60),
    (255, 255, 255),
)

# Field encoding: value 255 is FIELD_FULL_U8 / 255 … times the rest density; 0.5 × rest density is
# the threshold. Chosen so a filled region (1.0) maps to 160 and the threshold to 80, leaving
# head-room for compressed regions before saturation.
_FIELD_FULL_U8 = 160.0


@dataclass(frozen=True)
class FluidStyle:
    """How the liquid surface is drawn; all fields have working defaults."""

    downsample: int = 4
    """Screen pixels per density cell (2 or 4; 4 is the fast default), px."""
    threshold: float = 0.5
    """Surface level as a fraction of the rest density, dimensionless (0.2–0.8)."""
    edge_width: float = 0.3
    """Width of the lighter surface band above the threshold, in rest densities (0–1)."""
    blur: float = 0.8
    """Gaussian sigma of the blur in particle spacings, dimensionless (0.4–1.5)."""
    depth_shade: float = 0.18
    """How much darker the densest parts are than the body colour, dimensionless (0–0.5)."""


def splat_density(
    screen_xy: np.ndarray, kinds: np.ndarray, n_kinds: int, grid_w: int, grid_h: int, cell: float,
    weights: np.ndarray | None = None,
) -> np.ndarray:
    """Bilinear splat of particles into per-kind density grids.

    ``screen_xy`` ``(n, 2)`` pixels relative to the grid origin, ``kinds`` ``(n,)`` ints in
    ``[0, n_kinds)``, ``cell`` pixels per grid cell. Returns float32 ``(n_kinds, grid_h, grid_w)``:
    particles per cell, so each particle adds exactly 1 (if it is inside the grid), or its
    ``weights`` entry ((n,), e.g. one colour channel) when given.
    """
    n_cells = grid_w * grid_h
    if len(screen_xy) == 0:
        return np.zeros((n_kinds, grid_h, grid_w), dtype=np.float32)
    # Cell centres sit at (i + 0.5) * cell: shift so the bilinear weights are centred.
    g = screen_xy / cell - 0.5
    g0 = np.floor(g)
    f = g - g0
    ix = g0[:, 0].astype(np.intp)
    iy = g0[:, 1].astype(np.intp)
    fx, fy = f[:, 0], f[:, 1]
    base = kinds.astype(np.intp) * n_cells
    idx = []
    wts = []
    for dx, dy, w in (
        (0, 0, (1 - fx) * (1 - fy)),
        (1, 0, fx * (1 - fy)),
        (0, 1, (1 - fx) * fy),
        (1, 1, fx * fy),
    ):
        x = ix + dx
        y = iy + dy
        ok = (x >= 0) & (x < grid_w) & (y >= 0) & (y < grid_h)
        # Out-of-grid corners get weight 0 at a valid index instead of a boolean compaction.
        idx.append(base + np.where(ok, y * grid_w + x, 0))
        wts.append(np.where(ok, w if weights is None else w * weights, 0.0))
    counts = np.bincount(
        np.concatenate(idx), weights=np.concatenate(wts), minlength=n_kinds * n_cells
    )
    return counts.astype(np.float32).reshape(n_kinds, grid_h, grid_w)


def _gaussian_taps(sigma: float) -> np.ndarray:
    radius = max(1, int(np.ceil(2.5 * sigma)))
    x = np.arange(-radius, radius + 1, dtype=np.float64)
    k = np.exp(-0.5 * (x / max(sigma, 1e-6)) ** 2)
    return (k / k.sum()).astype(np.float32)


def blur_field(field: np.ndarray, sigma: float) -> np.ndarray:
    """Separable Gaussian blur of a 2-D grid, ``sigma`` in cells; zero outside the grid.

    The kernel sums to 1, so the total mass inside the grid is kept except what spills out.
    """
    taps = _gaussian_taps(sigma)
    r = len(taps) // 2
    h, w = field.shape
    # One padded buffer per axis (cheaper than np.pad); the zero border is "no fluid".
    p = np.zeros((h, w + 2 * r), dtype=np.float32)
    p[:, r:r + w] = field
    acc = taps[0] * p[:, 0:w]
    for i in range(1, len(taps)):
        acc += taps[i] * p[:, i:i + w]
    q = np.zeros((h + 2 * r, w), dtype=np.float32)
    q[r:r + h] = acc
    out = taps[0] * q[0:h]
    for i in range(1, len(taps)):
        out += taps[i] * q[i:i + h]
    return out


def _mix(a, b, t):
    return tuple(int(round(x + (y - x) * t)) for x, y in zip(a, b))


def fluid_lut(
    color: Sequence[int], edge_tint: Sequence[int], alpha: int, style: FluidStyle = FluidStyle()
) -> np.ndarray:
    """The 256-entry lookup table from 8-bit field value to an ``(r, g, b, a)`` uint8 colour.

    Field value ``v`` encodes ``v / 160`` rest densities (saturating at 255).
    """
    v = np.arange(256, dtype=np.float64) / _FIELD_FULL_U8  # rest densities
    t = style.threshold
    lut = np.zeros((256, 4), dtype=np.float64)
    body = np.asarray(color, dtype=np.float64)
    edge = np.asarray(_mix(color, edge_tint, 0.85), dtype=np.float64)
    deep = body * (1.0 - style.depth_shade)
    # Edge band: lighter at the very rim, fading into the body colour.
    e = np.clip((v - t) / max(style.edge_width, 1e-6), 0.0, 1.0)[:, None]
    # Solid rim colour for the outer 40 % of the band, then a smoothstep into the body colour.
    u = np.clip((e - 0.4) / 0.6, 0.0, 1.0)
    u = u * u * (3 - 2 * u)
    rgb = edge * (1 - u) + body * u
    # Deeper (denser) water a little darker, saturating at twice the rest density.
    d = np.clip((v - 1.0) / 1.0, 0.0, 1.0)[:, None]
    rgb = rgb * (1 - d) + deep * d
    # Anti-aliasing ramp of ±0.04 rest densities around the threshold, and a slightly more
    # opaque rim so the surface reads as a line.
    ramp = np.clip((v - (t - 0.04)) / 0.08, 0.0, 1.0)
    rim = 1.0 + 0.3 * (1 - u[:, 0])
    a = np.clip(alpha * ramp * rim, 0, 255)
    lut[:, :3] = rgb
    lut[:, 3] = a
    # Transparent entries keep the rim colour: smoothscale interpolates RGB and alpha without
    # premultiplying, so transparent black would leave a dark fringe around the liquid.
    lut[ramp == 0, 3] = 0
    return np.rint(lut).astype(np.uint8)


def _lut_u32(lut_rgba: np.ndarray, surf: pygame.Surface) -> np.ndarray:
    """Pack an RGBA lookup table into the pixel format of ``surf`` (uint32 per entry)."""
    return np.array([surf.map_rgb(tuple(int(c) for c in row)) & 0xFFFFFFFF for row in lut_rgba], dtype=np.uint32)


class _LutCache:
    """Packed lookup tables, keyed by colour, alpha and style (a handful of entries)."""

    def __init__(self) -> None:
        self._tables: dict[tuple, np.ndarray] = {}

    def get(self, color, tint, alpha, style, surf) -> np.ndarray:
        key = (tuple(color), tuple(tint), int(alpha), style, surf.get_masks())
        table = self._tables.get(key)
        if table is None:
            table = _lut_u32(fluid_lut(color, tint, alpha, style), surf)
            self._tables[key] = table
        return table


_LUTS = _LutCache()


def draw_fluid(
    surface: pygame.Surface,
    view: View,
    positions: np.ndarray,
    kinds: np.ndarray | None,
    colors: Sequence[Sequence[int]] = FLUID_COLORS,
    particle_radius: float = 4.0,
    alphas: Sequence[int] | None = None,
    style: FluidStyle = FluidStyle(),
    looks: Sequence[Look] | None = None,
    particle_colors: np.ndarray | None = None,
    mixing: Sequence[bool] | None = None,
    particle_ids: np.ndarray | None = None,
) -> None:
    """Draw fluid particles as a smooth, translucent liquid surface onto ``surface``.

    ``positions`` ``(n, 2)`` in Space units, ``kinds`` ``(n,)`` ints indexing ``colors`` (RGB per
    kind; ``None`` means all kind 0), ``particle_radius`` in Space units (half the rest spacing),
    ``alphas`` opacity per kind 0–255 (defaults to :data:`FLUID_ALPHA`, else 200). ``looks``:
    a :class:`~liquidplay.render.fluid_looks.Look` per kind (gloss, sheen, translucency).
    ``particle_colors`` ``(n, 3)`` RGB 0–255 of each particle: the kinds ``mixing`` marks (one
    bool per kind) are drawn in the blurred mean colour of their particles instead of their own.
    A kind whose look has ``grains`` is drawn as separate grains, shaded by ``particle_ids``
    ``(n,)`` (each particle's stable id; the index when None).
    """
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    n = len(positions)
    if n == 0:
        return
    kinds = np.zeros(n, dtype=np.intp) if kinds is None else np.asarray(kinds, dtype=np.intp)
    n_kinds = len(colors)
    if kinds.min() < 0 or kinds.max() >= n_kinds:
        raise ValueError(f"fluid kinds must lie in [0, {n_kinds}), got {kinds.min()}..{kinds.max()}")
    ds = int(style.downsample)
    if ds not in (2, 4):
        raise ValueError(f"FluidStyle.downsample must be 2 or 4, got {ds}")
    sw, sh = surface.get_size()
    xy = view.to_screen_float(positions)
    spacing_px = 2.0 * particle_radius * view.scale
    sigma_cells = max(0.75, style.blur * spacing_px / ds)
    pad_px = int(np.ceil((3.0 * sigma_cells + 2) * ds))

    for k in range(n_kinds):
        sel = np.flatnonzero(kinds == k)
        if len(sel) == 0:
            continue
        pk = xy.take(sel, axis=0)
        look = looks[k] if looks is not None else Look()
        if look.grains:
            ids = sel if particle_ids is None else np.asarray(particle_ids).take(sel)
            draw_grains(surface, pk, grain_shades(ids, colors[k]), particle_radius * view.scale)
            continue
        # A glow reaches twice the blur: its box grows as far.
        pad = pad_px if look.glow <= 0 else 2 * pad_px
        # Bounding box of this kind, grown by the blur reach, clipped to the surface and
        # aligned to the downsample grid so the two ×2 upsamples land on whole pixels.
        x0 = max(0, int(np.floor(pk[:, 0].min())) - pad) // ds * ds
        y0 = max(0, int(np.floor(pk[:, 1].min())) - pad) // ds * ds
        x1 = min(sw, int(np.ceil(pk[:, 0].max())) + pad)
        y1 = min(sh, int(np.ceil(pk[:, 1].max())) + pad)
        if x1 <= x0 or y1 <= y0:
            continue
        gw = -(-(x1 - x0) // ds)
        gh = -(-(y1 - y0) // ds)
        pk -= (x0, y0)
        rest = (ds / spacing_px) ** 2  # particles per cell in a filled region
        field = splat_density(pk, np.zeros(len(pk), np.intp), 1, gw, gh, float(ds))[0]
        field = blur_field(field, sigma_cells)
        code = np.clip(field * (_FIELD_FULL_U8 / rest), 0, 255).astype(np.uint8)
        if not code.any():
            continue
        color = tuple(int(c) for c in colors[k][:3])
        # Known fluid colours keep their own rim tint and opacity whatever their kind index.
        known = FLUID_COLORS.index(color) if color in FLUID_COLORS else None
        tint = _EDGE_TINTS[known] if known is not None else (255, 255, 255)
        alpha = (alphas[k] if alphas is not None else
                 FLUID_ALPHA[known] if known is not None else 200)
        tint = look.edge_tint or tint
        alpha = look.alpha if look.alpha is not None else alpha
        rgb = None
        if particle_colors is not None and mixing is not None and mixing[k]:
            # Mean colour per cell, blurred like the density so it follows the same surface.
            pc = np.asarray(particle_colors, dtype=np.float64).take(sel, axis=0)
            zero = np.zeros(len(pk), np.intp)
            chans = [blur_field(splat_density(pk, zero, 1, gw, gh, float(ds), pc[:, c])[0], sigma_cells)
                     for c in range(3)]
            rgb = np.stack(chans, axis=-1) / np.maximum(field, 1e-6)[..., None]
            color = (255, 255, 255)  # the body is drawn grey, then multiplied by ``rgb``
        if look.glow > 0:
            # Under the body: the flame's light spreads twice the blur beyond its surface.
            halo = blur_field(field, 2.0 * sigma_cells)
            draw_glow(surface, np.clip(halo * (_FIELD_FULL_U8 / rest), 0, 255).astype(np.uint8), (x0, y0), ds,
                      look.glow_color, look.glow)
        _draw_code(surface, code, (x0, y0), ds, color, tint, alpha, style, rgb)
        if look.highlight > 0:
            shift = max(1, int(round(spacing_px / ds)))
            light = highlight_code(code, shift, int(style.threshold * _FIELD_FULL_U8), look.highlight)
            draw_highlight(surface, light, (x0, y0), ds, look.highlight_color)


def _draw_code(surface, code, origin, ds, color, tint, alpha, style, rgb=None) -> None:
    """Upsample an 8-bit field grid and blit it through the kind's lookup table (its RGB then
    multiplied by the colour grid ``rgb`` (h, w, 3), if given)."""
    gh, gw = code.shape
    low = pygame.Surface((gw, gh), 0, 32)
    # surfarray views are indexed (x, y): transpose the (row, col) grid.
    red = pygame.surfarray.pixels_red(low)
    red[...] = code.T
    del red  # release the surface lock before scaling
    hw, hh = gw * ds // 2, gh * ds // 2
    if ds == 4:
        half = pygame.transform.smoothscale(low, (hw, hh))
    else:
        half = low
        hw, hh = gw, gh
    shaded = pygame.Surface((hw, hh), pygame.SRCALPHA, 32)
    table = _LUTS.get(color, tint, alpha, style, shaded)
    src = pygame.surfarray.pixels_red(half)
    dst = pygame.surfarray.pixels2d(shaded)
    # mode='clip' lets numpy write straight into the locked pixels (no buffered copy);
    # uint8 indices cannot leave the 256-entry table anyway.
    np.take(table, src, out=dst, mode="clip")
    del src, dst
    if rgb is not None:
        multiply_colors(shaded, rgb)
    full = pygame.transform.smoothscale(shaded, (hw * 2, hh * 2))
    surface.blit(full, origin)
