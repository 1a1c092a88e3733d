"""Diggable material grid: digging, vectorised point queries and chunked pymunk collision geometry.

The terrain is a ``uint8`` grid of :class:`Material` values, ``rows × cols`` cells of ``cell_size``
Space units each. Cell ``(r, c)`` covers ``x ∈ [c·s, (c+1)·s)`` and ``y ∈ [r·s, (r+1)·s)``: the
origin is the grid's top-left corner and y grows downward, as everywhere in liquidplay. Every
material except ``EMPTY`` is solid; everything outside the grid counts as ``EMPTY``.

Collision geometry for rigid bodies and the fluid is a set of static ``pymunk.Segment`` shapes on
``space.static_body`` along the boundary between solid and empty cells: for fine cells (≤ 4 px) a
smoothed marching-squares contour, for coarse cells the exact cell edges (see
:mod:`liquidplay.terrain_outline`). The grid is cut into square chunks; each chunk owns a fixed
part of the outline, so a change rebuilds only the chunks next to a changed cell, and the
outlines of neighbouring chunks end on the same seam coordinates (no gaps). A 20 px brush dig on
an 800×600 level of 2 px cells, chunk rebuild and space update included, takes a median under
1 ms (``benchmarks/bench_terrain.py``; figures in ``benchmarks/RESULTS.md``).

The fluid's guarantee "no particle ends inside rock" comes from :meth:`Terrain.push_out`, an exact
nearest-empty-cell search around each stuck point; it needs no per-dig precomputation. Contact
queries (:meth:`Terrain.touches`) widen their discs by :attr:`Terrain.contact_slack`, how much
further from the cells the smooth outline can hold a particle, and first look each point's cell up
in the material's halo (cells within reach of the material, patched at every change), so only
points near the material read their window of cells (:meth:`Terrain.may_touch` is that lookup).
The window test is :func:`liquidplay.terrain_touch.touch_pairs`, or its compiled twin on the numba
backend (:meth:`Terrain.use_backend`; a level's scene uses the level's backend).

Example::

    >>> t = Terrain.from_rows(["....", ".##.", ".#R."], DEFAULT_LEGEND, cell_size=8.0)
    >>> t.material_at(np.array([[12.0, 12.0], [20.0, 20.0], [-1.0, 0.0]])).tolist()
    [1, 2, 0]
    >>> t.dig([(12.0, 12.0)], radius=3.0)
    1
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from enum import IntEnum

import numpy as np
import pymunk

from liquidplay.fluid.backend import get_backend
from liquidplay.terrain_cells import dilated, dilated_loop, material_at, material_at_loop
from liquidplay.terrain_outline import cell_edges, contour_pieces_loop, smooth_contour
from liquidplay.terrain_touch import (halo_at, halo_hits, halo_hits_loop, touch_pairs, touch_pairs_loop,
                                     touching_points_loop, window_touches)

__all__ = ["Material", "DEFAULT_LEGEND", "Terrain", "SMOOTH_MAX_CELL"]


class Material(IntEnum):
    """What a terrain cell is made of. Everything except ``EMPTY`` is solid."""

    EMPTY = 0
    DIRT = 1  # the only diggable material
    ROCK = 2
    ALGAE = 3
    HOT = 4
    COLD = 5


DEFAULT_LEGEND: Mapping[str, Material] = {
    ".": Material.EMPTY,
    "#": Material.DIRT,
    "R": Material.ROCK,
    "A": Material.ALGAE,
    "H": Material.HOT,
    "C": Material.COLD,
}

_N_MATERIALS = len(Material)

SMOOTH_MAX_CELL = 4.0
"""Largest cell size (px) that ``outline="auto"`` traces with the smooth contour."""
def _query(points, radius, material) -> tuple[np.ndarray, float, int]:
    """A contact query's arguments checked: points as (n, 2) float64, ``radius`` a finite number
    ≥ 0 px, ``material`` a ``Material`` code; ``ValueError`` otherwise."""
    radius = float(radius)
    if not (math.isfinite(radius) and radius >= 0.0):
        raise ValueError(f"radius must be a finite number >= 0 px, got {radius!r}")
    return _as_points(points), radius, int(Material(material))


def _as_points(points) -> np.ndarray:
    """Points as a float64 (n, 2) array (copy only when needed)."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim == 1 and p.size == 2:
        p = p.reshape(1, 2)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"points must have shape (n, 2), got {p.shape}")
    return p


class Terrain:
    """A material grid with digging, point queries and chunked pymunk segments.

    Parameters
    ----------
    grid:
        ``(rows, cols)`` array of :class:`Material` values (copied, stored as ``uint8``).
    cell_size:
        Edge length of one square cell in Space units (px); typical 2–16, must be > 0.
    chunk_cells:
        Edge length of one collision chunk in cells (dimensionless, typical 8–32). A dig rebuilds
        only the chunks it touches, so smaller chunks make digs cheaper and the space fuller.
    outline:
        ``"smooth"`` traces the marching-squares contour (curves, 45° and any other slope become
        straight or gently bending segments), ``"cells"`` the exact cell edges, ``"auto"`` (the
        default) smooth for cells of at most :data:`SMOOTH_MAX_CELL` px and cells above.
    tolerance:
        How far (px) the simplified smooth outline may stray from the raw contour; default
        0.75 cell (at 2 px cells a particle of radius > 2.2 px then never reaches a solid cell).
    """

    def __init__(self, grid, cell_size: float, chunk_cells: int = 16, outline: str = "auto",
                 tolerance: float | None = None) -> None:
        g = np.asarray(grid)
        if g.ndim != 2 or g.shape[0] < 1 or g.shape[1] < 1:
            raise ValueError(f"terrain grid must be a non-empty 2-D array, got shape {g.shape}")
        if not np.issubdtype(g.dtype, np.integer):
            raise ValueError(f"terrain grid must hold integer materials, got dtype {g.dtype}")
        bad = (g < 0) | (g >= _N_MATERIALS)
        if bad.any():
            r, c = (int(v) for v in np.argwhere(bad)[0])
            raise ValueError(
                f"terrain grid holds {int(g[r, c])} at row {r}, column {c}; "
                f"materials are 0..{_N_MATERIALS - 1} ({', '.join(m.name for m in Material)})"
            )
        cell_size = float(cell_size)
        if not (math.isfinite(cell_size) and cell_size > 0.0):
            raise ValueError(f"cell_size must be a finite number > 0 px, got {cell_size!r}")
        if int(chunk_cells) != chunk_cells or chunk_cells < 1:
            raise ValueError(f"chunk_cells must be a positive integer, got {chunk_cells!r}")
        if outline not in ("auto", "smooth", "cells"):
            raise ValueError(f"outline must be 'auto', 'smooth' or 'cells', got {outline!r}")
        if outline == "auto":
            # Fine cells stand for curves (a brush's round cut, a rounded rock); coarse cells are
            # blocks whose corners are part of the design.
            outline = "smooth" if cell_size <= SMOOTH_MAX_CELL else "cells"
        tolerance = 0.75 * cell_size if tolerance is None else float(tolerance)
        if not (math.isfinite(tolerance) and 0.0 <= tolerance <= cell_size):
            raise ValueError(f"tolerance must be in [0, cell_size] px, got {tolerance!r}")
        #: ``"smooth"`` (marching-squares contour) or ``"cells"`` (exact cell edges).
        self.outline = outline
        #: Largest distance (px) the simplified smooth outline strays from the raw contour.
        self.tolerance = tolerance
        #: How much further (px) from the cells a body resting on the outline can be than one
        #: resting on exact cell edges: the contour cuts cell corners by up to 0.354 cell and the
        #: simplification strays by up to ``tolerance``. Contact queries (:meth:`touches`,
        #: :meth:`cells_touching`) widen their discs by it, so fluid lying on hot rock or algae
        #: still counts as touching it.
        self.contact_slack = 0.0 if outline == "cells" else 0.3536 * cell_size + tolerance
        self._grid = np.ascontiguousarray(g, dtype=np.uint8).copy()
        self.cell_size = cell_size
        self.chunk_cells = int(chunk_cells)
        self.rows, self.cols = self._grid.shape
        self.chunk_rows = -(-self.rows // self.chunk_cells)
        self.chunk_cols = -(-self.cols // self.chunk_cells)
        #: Incremented on every change of the grid, so users can cache derived data.
        self.version = 0
        #: Chunks ``(chunk_row, chunk_col)`` the last change touched, sorted (their segments were
        #: rebuilt where the outline changed).
        self.last_rebuilt_chunks: tuple[tuple[int, int], ...] = ()
        self._space: pymunk.Space | None = None
        self._friction = 0.7
        self._radius = 0.0
        self._elasticity = 0.0
        self._chunk_shapes: dict[tuple[int, int], list[pymunk.Segment]] = {}
        self._chunk_outline: dict[tuple[int, int], tuple] = {}  # (a, b, material) of each chunk's shapes
        self._shape_material: dict[pymunk.Shape, Material] = {}
        self._pad_cache: tuple | None = None
        self._counts = np.bincount(self._grid.ravel(), minlength=_N_MATERIALS)  # cells per material
        #: Halos ``(material, d) -> mask`` (see ``_halo``), patched by every change.
        self._halos: dict[tuple[int, int], np.ndarray] = {}
        self._backend = None  # None: "auto", resolved at the first contact query

    @property
    def backend(self):
        """The backend object the contact queries run on (``liquidplay.fluid.backend``: numba's
        compiled twin or the numpy reference; the same answers either way). Set with
        :meth:`use_backend`."""
        if self._backend is None:
            self._backend = get_backend("auto")
        return self._backend

    def use_backend(self, name: str) -> None:
        """Contact queries on ``"numpy"``, ``"numba"`` or ``"auto"`` (numba when installed, the
        default), like the fluid's backend."""
        self._backend = get_backend(name)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_rows(
        cls,
        rows: Sequence[str],
        legend: Mapping[str, Material] = DEFAULT_LEGEND,
        cell_size: float = 8.0,
        chunk_cells: int = 16,
        outline: str = "auto",
    ) -> Terrain:
        """Build a terrain from rows of characters, each mapped to a material by ``legend``.

        Raises ``ValueError`` naming the row, column and character of the first unknown
        character, or the row whose length differs from the first row's.
        """
        if isinstance(rows, str) or len(rows) == 0:
            raise ValueError("terrain rows must be a non-empty list of strings")
        lut = np.full(256, 255, dtype=np.int16)  # Latin-1 lookup table; wider characters use `wide`
        wide: dict[str, int] = {}
        for key, value in legend.items():
            if not isinstance(key, str) or len(key) != 1:
                raise ValueError(f"legend keys must be single characters, got {key!r}")
            try:
                mat = Material(value)
            except ValueError:
                raise ValueError(
                    f"legend maps {key!r} to {value!r}, which is not a Material "
                    f"({', '.join(f'{m.name}={m.value}' for m in Material)})"
                ) from None
            if ord(key) < 256:
                lut[ord(key)] = int(mat)
            else:
                wide[key] = int(mat)
        width = None
        grid_rows = []
        for r, row in enumerate(rows):
            if not isinstance(row, str):
                raise ValueError(f"terrain row {r} must be a string, got {type(row).__name__}")
            if width is None:
                width = len(row)
                if width == 0:
                    raise ValueError("terrain row 0 is empty")
            elif len(row) != width:
                raise ValueError(f"terrain row {r} has {len(row)} characters, expected {width} like row 0")
            codes = np.frombuffer(row.encode("utf-32-le"), dtype=np.uint32).astype(np.int64)
            vals = np.where(codes < 256, lut[np.minimum(codes, 255)], 255).astype(np.int16)
            if wide:
                for c in np.flatnonzero(codes >= 256):
                    vals[c] = wide.get(row[c], 255)
            unknown = np.flatnonzero(vals == 255)
            if unknown.size:
                c = int(unknown[0])
                raise ValueError(
                    f"terrain row {r}, column {c}: character {row[c]!r} is not in the legend "
                    f"(known: {''.join(sorted(legend))!r})"
                )
            grid_rows.append(vals)
        return cls(np.stack(grid_rows).astype(np.uint8), cell_size, chunk_cells, outline)

    def to_rows(self, legend: Mapping[str, Material] = DEFAULT_LEGEND) -> list[str]:
        """The grid as rows of characters (inverse of :meth:`from_rows` for the same legend)."""
        inverse: dict[int, str] = {}
        for key, value in legend.items():
            inverse.setdefault(int(value), key)
        present = np.unique(self._grid)
        missing = [Material(int(v)).name for v in present if int(v) not in inverse]
        if missing:
            raise ValueError(f"legend has no character for {', '.join(missing)}")
        chars = np.array([inverse.get(i, "?") for i in range(_N_MATERIALS)])
        return ["".join(line) for line in chars[self._grid]]

    # ------------------------------------------------------------------ properties
    @property
    def grid(self) -> np.ndarray:
        """Read-only view of the ``(rows, cols)`` uint8 material grid; change it via dig/set_cells."""
        view = self._grid.view()
        view.flags.writeable = False
        return view

    @property
    def width(self) -> float:
        """Width of the grid in Space units (px)."""
        return self.cols * self.cell_size

    @property
    def height(self) -> float:
        """Height of the grid in Space units (px)."""
        return self.rows * self.cell_size

    @property
    def space(self) -> pymunk.Space | None:
        """The space the collision segments live in, or None when detached."""
        return self._space

    # ------------------------------------------------------------------ point queries
    def _cells_of(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Row and column of each point's cell (clamped to the grid) and an inside-the-grid mask."""
        inv = 1.0 / self.cell_size
        fx = p[:, 0] * inv
        fy = p[:, 1] * inv
        # Comparisons are False for NaN, so NaN points count as outside.
        inside = (fx >= 0.0) & (fx < self.cols) & (fy >= 0.0) & (fy < self.rows)
        col = np.floor(np.where(inside, fx, 0.0)).astype(np.intp)
        row = np.floor(np.where(inside, fy, 0.0)).astype(np.intp)
        # fx < cols can still floor to cols after rounding when x is a hair below the edge.
        np.minimum(col, self.cols - 1, out=col)
        np.minimum(row, self.rows - 1, out=row)
        return row, col, inside

    def material_at(self, points) -> np.ndarray:
        """Material (uint8) of the cell under each of the ``(n, 2)`` points; EMPTY outside the grid."""
        p = _as_points(points)
        return (self.backend.kernel(material_at_loop) or material_at)(self._grid, self.cell_size, p)

    def solid_at(self, points) -> np.ndarray:
        """True for each of the ``(n, 2)`` points that lies in a solid (non-EMPTY) cell."""
        return self.material_at(points) != Material.EMPTY

    def push_out(self, points, margin: float = 1e-6) -> np.ndarray:
        """Move every point inside a solid cell to the nearest point of the nearest empty cell.

        ``points`` is ``(n, 2)`` in px; a new array is returned, points already in empty cells (or
        outside the grid) are unchanged. The target is the nearest point of the nearest in-grid
        empty cell, moved ``margin`` px (clamped to under half a cell) into that cell so that it is
        strictly inside. Exact: a window of ``R`` cells around the point is searched first
        (R = 1, then 4, 16, … for the rare deeper points), and a hit at distance ≤ R cells is final
        because every cell outside the window is farther than that. No point is left inside a
        solid cell unless the grid has no empty cell at all.
        """
        p = _as_points(points)
        out = p.copy()
        row, col, inside = self._cells_of(p)
        flat = row * self.cols + col
        g = self._grid.ravel()
        stuck = np.flatnonzero(inside & (g.take(flat) != Material.EMPTY))
        if stuck.size == 0:
            return out
        empty = g == Material.EMPTY
        if not empty.any():
            return out
        margin = min(max(float(margin), 0.0), 0.49 * self.cell_size)
        limit = max(self.rows, self.cols)
        reach = 1
        while stuck.size:
            final = reach >= limit
            dist2, target = self._nearest_empty(p[stuck], row[stuck], col[stuck], reach, margin, empty)
            bound = reach * self.cell_size
            done = dist2 <= bound * bound if not final else np.isfinite(dist2)
            out[stuck[done]] = target[done]
            stuck = stuck[~done]
            if final:
                break
            reach = min(reach * 4, limit)
        return out

    def _nearest_empty(self, p, row, col, reach, margin, empty):
        """Nearest point of the nearest empty cell within ``reach`` cells (Chebyshev) of each point.

        Returns ``(dist2, target)``: the squared distance (px², inf when the window has no empty
        cell) and the target point; works in batches so the (points × window) arrays stay small.
        """
        s = self.cell_size
        d = np.arange(-reach, reach + 1, dtype=np.intp)
        dr = np.repeat(d, d.size)
        dc = np.tile(d, d.size)
        window = dr.size
        batch = max(1, 2_000_000 // window)
        best_d2 = np.empty(len(p))
        target = np.empty_like(p)
        for lo in range(0, len(p), batch):
            sl = slice(lo, lo + batch)
            rr = row[sl, None] + dr[None, :]
            cc = col[sl, None] + dc[None, :]
            valid = (rr >= 0) & (rr < self.rows) & (cc >= 0) & (cc < self.cols)
            valid &= empty[np.where(valid, rr * self.cols + cc, 0)]
            px = p[sl, 0:1]
            py = p[sl, 1:2]
            # Distance from the point to each candidate cell's box, per axis (0 inside the slab).
            gx = np.maximum(np.maximum(cc * s - px, px - (cc + 1) * s), 0.0)
            gy = np.maximum(np.maximum(rr * s - py, py - (rr + 1) * s), 0.0)
            dist2 = np.where(valid, gx * gx + gy * gy, np.inf)
            best = np.argmin(dist2, axis=1)  # first minimum: a fixed, deterministic tie-break
            k = np.arange(len(best))
            br = rr[k, best]
            bc = cc[k, best]
            best_d2[sl] = dist2[k, best]
            target[sl, 0] = np.clip(px[:, 0], bc * s + margin, (bc + 1) * s - margin)
            target[sl, 1] = np.clip(py[:, 0], br * s + margin, (br + 1) * s - margin)
        return best_d2, target

    def _padded(self, pad: int) -> np.ndarray:
        """The grid with ``pad`` EMPTY cells on every side (cached until the grid changes)."""
        key = (self.version, pad)
        if self._pad_cache is None or self._pad_cache[0] != key:
            padded = np.zeros((self.rows + 2 * pad, self.cols + 2 * pad), np.uint8)
            padded[pad : pad + self.rows, pad : pad + self.cols] = self._grid
            self._pad_cache = (key, padded)
        return self._pad_cache[1]

    def count(self, material) -> int:
        """Cells of ``material`` in the grid (kept up to date by every change)."""
        return int(self._counts[int(Material(material))])

    def _halo(self, material: int, d: int) -> np.ndarray:
        """Which cells have a cell of ``material`` within ``d`` cells (Chebyshev), on the grid
        padded by ``d + 1`` cells (the outer ring, farther than ``d`` from every cell, is False).

        A point's disc of radius ≤ ``d`` cells overlaps only cells within ``d`` of its own cell,
        so a point whose cell is not in the halo touches no cell of the material. Built at the
        first query, then patched around every change (algae grows a few cells a frame).
        """
        key = (material, d)
        halo = self._halos.get(key)
        if halo is None:
            p = d + 1
            halo = np.zeros((self.rows + 2 * p, self.cols + 2 * p), dtype=bool)
            halo[1:-1, 1:-1] = self._dilated(material, d, -d, self.rows + d, -d, self.cols + d)
            self._halos[key] = halo
        return halo

    def _dilated(self, material: int, d: int, r0: int, r1: int, c0: int, c1: int) -> np.ndarray:
        """For the cells ``[r0, r1) × [c0, c1)`` (may leave the grid): whether a cell of
        ``material`` lies within ``d`` cells (``terrain_cells.dilated``)."""
        return (self.backend.kernel(dilated_loop) or dilated)(self._grid, material, d, r0, r1, c0, c1)

    def _patch_halos(self, rows: np.ndarray, cols: np.ndarray, materials: set[int]) -> None:
        """Recompute the cached halos of ``materials`` (the changed cells' old and new ones: no
        other material's cells moved) over the changed cells' bounding box grown by ``d``."""
        if not self._halos:
            return
        rmin, rmax = int(rows.min()), int(rows.max())
        cmin, cmax = int(cols.min()), int(cols.max())
        for (material, d), halo in self._halos.items():
            if material not in materials:
                continue
            p = d + 1
            r0, r1 = rmin - d, rmax + d + 1
            c0, c1 = cmin - d, cmax + d + 1
            halo[r0 + p:r1 + p, c0 + p:c1 + p] = self._dilated(material, d, r0, r1, c0, c1)

    def _in_halo(self, p: np.ndarray, radius: float, material: int) -> np.ndarray:
        """Per point: whether its cell lies in the material's halo for a disc of ``radius`` px
        (slack included). The halo reaches one cell further than the disc can, so that rounding
        at a cell border never drops a touching point."""
        s = self.cell_size
        reach = int(math.ceil(radius / s)) + 1
        halo = self._halo(material, reach)
        # Each point's halo cell, shifted by the ring; NaN and far points land on the ring, which
        # is False.
        return (self.backend.kernel(halo_hits_loop, uses=(halo_at,)) or halo_hits)(halo, s, reach + 1, p)

    def may_touch(self, points, radius: float, material) -> np.ndarray:
        """True for each point whose disc of ``radius`` px (+ :attr:`contact_slack`) may overlap a
        cell of ``material``: a superset of :meth:`touches` from one lookup per point (a halo
        of the material's cells, patched at every change). Callers that query several subsets of
        the same points against one material filter them with it first."""
        p, radius, material = _query(points, radius, material)
        if self.count(material) == 0:
            return np.zeros(p.shape[0], dtype=bool)
        return self._in_halo(p, radius + self.contact_slack, material)

    def _touch_pairs(self, p: np.ndarray, radius: float, material):
        """``(point index, flat cell index)`` of every cell of ``material`` a disc of ``radius`` overlaps."""
        radius = float(radius)
        if not (math.isfinite(radius) and radius >= 0.0):
            raise ValueError(f"radius must be a finite number >= 0 px, got {radius!r}")
        radius += self.contact_slack
        material = int(Material(material))
        if self.count(material) == 0:
            # Rules test every particle against hot, cold and algae each frame; most levels have
            # none of some of them.
            return np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.int64)
        s = self.cell_size
        # Only the points whose own cell lies in the material's halo look at their cells (most
        # points are far from algae, hot or cold).
        near = np.flatnonzero(self._in_halo(p, radius, material))
        if len(near) == 0:
            return near, np.zeros(0, dtype=np.int64)
        span = int(math.floor(2.0 * radius / s)) + 2  # cells the disc's bounding box can cover
        pad = span + 1
        query = self.backend.kernel(touch_pairs_loop, uses=(window_touches,))
        pi, cells = (query or touch_pairs)(self._padded(pad), pad, self.rows, self.cols, s, p[near], radius,
                                           material)
        return near[pi], cells

    def cells_touching(self, points, radius: float, material) -> tuple[np.ndarray, np.ndarray]:
        """Cells of ``material`` that discs of ``radius`` px (+ :attr:`contact_slack`) around the
        points overlap.

        Returns ``(cells, counts)``: sorted flat cell indices (``row * cols + col``, int64) and, for
        each, how many of the points touch it. Use ``np.unravel_index(cells, terrain.grid.shape)``
        for rows and columns.
        """
        p = _as_points(points)
        _, cells = self._touch_pairs(p, radius, material)
        cells, counts = np.unique(cells, return_counts=True)
        return cells.astype(np.int64), counts.astype(np.int64)

    def points_touching(self, points, radius: float, material, among, near: dict | None = None) -> np.ndarray:
        """Indices (ascending, intp) of the points with ``among`` (bool, one per point) set whose
        disc of ``radius`` px (+ :attr:`contact_slack`) overlaps a cell of ``material``: what
        ``np.flatnonzero(among & touches(points, radius, material))`` gives, from one compiled
        query on numba (``terrain_touch.touching_points_loop``). ``near``: a dict in which the
        numpy path keeps each material's :meth:`may_touch` of these points at this radius, so
        that calls for several subsets of the same points share it."""
        p, radius, material = _query(points, radius, material)
        among = np.asarray(among, dtype=bool)
        if among.shape != (p.shape[0],):
            raise ValueError(f"among must hold one flag per point ({p.shape[0]}), got shape {among.shape}")
        if self.count(material) == 0:
            return np.zeros(0, dtype=np.intp)
        query = self.backend.kernel(touching_points_loop, uses=(halo_at, window_touches))
        if query is None:
            in_halo = None if near is None else near.get(material)
            if in_halo is None:
                in_halo = self.may_touch(p, radius, material)
                if near is not None:
                    near[material] = in_halo
            cand = np.flatnonzero(among & in_halo)
            if len(cand) == 0:
                return cand
            return cand[self.touches(p[cand], radius, material)]
        r = radius + self.contact_slack
        s = self.cell_size
        reach = int(math.ceil(r / s)) + 1  # as _in_halo
        span = int(math.floor(2.0 * r / s)) + 2  # as _touch_pairs
        return query(self._padded(span + 1), span + 1, self.rows, self.cols, s, p, r, material, among,
                     self._halo(material, reach), reach + 1)

    def touches(self, points, radius: float, material) -> np.ndarray:
        """True for each point whose disc of ``radius`` px (+ :attr:`contact_slack`) overlaps a cell
        of ``material``."""
        p = _as_points(points)
        hit = np.zeros(p.shape[0], dtype=bool)
        pi, _ = self._touch_pairs(p, radius, material)
        hit[pi] = True
        return hit

    # ------------------------------------------------------------------ changes
    def dig(self, points, radius: float) -> int:
        """Carve a capsule stroke out of DIRT; returns the number of cells that became EMPTY.

        ``points`` is a polyline ``(k, 2)`` in px (one point digs a disc); ``radius`` is the brush
        radius in px. A cell is carved when its centre lies within ``radius`` of the polyline and
        it holds DIRT; rock, algae, hot and cold are not diggable. The attached space's segments are
        rebuilt for the touched chunks whose outline changed before this returns (see
        :attr:`last_rebuilt_chunks`: every touched chunk), so
        call it between ``space.step`` calls, not from a collision callback (pymunk forbids
        adding or removing shapes during a step).
        """
        p = _as_points(points)
        radius = float(radius)
        if not (math.isfinite(radius) and radius >= 0.0):
            raise ValueError(f"dig radius must be a finite number >= 0 px, got {radius!r}")
        if p.shape[0] == 0:
            raise ValueError("dig needs at least one point")
        if not np.isfinite(p).all():
            raise ValueError("dig points must be finite")
        s = self.cell_size
        # Cells whose centre can be within radius: the stroke's bounding box grown by radius.
        c0 = max(int(math.floor((p[:, 0].min() - radius) / s - 0.5)), 0)
        c1 = min(int(math.ceil((p[:, 0].max() + radius) / s + 0.5)), self.cols)
        r0 = max(int(math.floor((p[:, 1].min() - radius) / s - 0.5)), 0)
        r1 = min(int(math.ceil((p[:, 1].max() + radius) / s + 0.5)), self.rows)
        self.last_rebuilt_chunks = ()
        if c0 >= c1 or r0 >= r1:
            return 0
        block = self._grid[r0:r1, c0:c1]
        cx = (np.arange(c0, c1) + 0.5) * s
        cy = (np.arange(r0, r1) + 0.5) * s
        dist2 = capsules_dist2(cx, cy, p)
        carve = (dist2 <= radius * radius) & (block == Material.DIRT)
        n = int(np.count_nonzero(carve))
        if n == 0:
            return 0
        block[carve] = Material.EMPTY
        rr, cc = np.nonzero(carve)
        rr += r0
        cc += c0
        self._recount(np.full(n, Material.DIRT, np.uint8), Material.EMPTY)
        self._changed(rr, cc, {int(Material.DIRT), int(Material.EMPTY)})
        return n

    def set_cells(self, cells, material) -> int:
        """Set cells to ``material`` (for rules: algae growing, ooze turning algae to rock).

        ``cells`` is a boolean ``(rows, cols)`` mask, a 1-D array of flat indices
        (``row * cols + col``) or a ``(k, 2)`` integer array of ``(row, col)`` pairs. Returns the
        number of cells whose material changed; their chunks are rebuilt in the attached space
        where the outline changed (a chunk whose outline and materials along it stay keeps its
        shapes, and the fluid its walls).
        """
        mat = Material(material)
        a = np.asarray(cells)
        if a.dtype == bool:
            if a.shape != self._grid.shape:
                raise ValueError(f"cell mask must have shape {self._grid.shape}, got {a.shape}")
            flat = np.flatnonzero(a)
        elif a.size == 0:
            flat = np.zeros(0, np.intp)
        elif np.issubdtype(a.dtype, np.integer):
            if a.ndim == 2 and a.shape[1] == 2:
                r, c = a[:, 0].astype(np.intp), a[:, 1].astype(np.intp)
                if ((r < 0) | (r >= self.rows) | (c < 0) | (c >= self.cols)).any():
                    raise ValueError("cell (row, col) pairs must lie inside the grid")
                flat = r * self.cols + c
            elif a.ndim == 1:
                flat = a.astype(np.intp)
                if ((flat < 0) | (flat >= self._grid.size)).any():
                    raise ValueError(f"flat cell indices must lie in 0..{self._grid.size - 1}")
            else:
                raise ValueError(f"cell indices must be 1-D or (k, 2), got shape {a.shape}")
        else:
            raise ValueError(f"cells must be a boolean mask or integer indices, got dtype {a.dtype}")
        g = self._grid.ravel()
        flat = np.unique(flat)
        flat = flat[g[flat] != mat]
        self.last_rebuilt_chunks = ()
        if flat.size == 0:
            return 0
        rows, cols = flat // self.cols, flat % self.cols
        old = g[flat]
        self._recount(old, mat)
        g[flat] = mat
        self._changed(rows, cols, {int(mat), *old.tolist()})
        return int(flat.size)

    def _recount(self, old: np.ndarray, new: int) -> None:
        """Move the changed cells' counts from their ``old`` materials to ``new``."""
        np.subtract.at(self._counts, old.astype(np.intp), 1)
        self._counts[int(new)] += len(old)

    def _changed(self, rows: np.ndarray, cols: np.ndarray, materials: set[int]) -> None:
        """Bookkeeping after cells changed (from or to ``materials``): bump the version, patch
        the halos and rebuild the affected chunks."""
        self.version += 1
        self._patch_halos(rows, cols, materials)
        k = self.chunk_cells
        # A cell's outline is owned by its own chunk and, when it sits on a seam, by the chunks
        # below, to the right and diagonally below-right (its bottom/right edges, and the
        # marching squares whose top-left corner it is).
        down = np.minimum(rows + 1, self.rows - 1)
        right = np.minimum(cols + 1, self.cols - 1)
        cr = np.concatenate([rows, down, rows, down]) // k
        cc = np.concatenate([cols, cols, right, right]) // k
        keys = np.unique(cr * self.chunk_cols + cc)
        chunks = tuple((int(v // self.chunk_cols), int(v % self.chunk_cols)) for v in keys)
        self.last_rebuilt_chunks = chunks
        if self._space is not None:
            self._rebuild(chunks)

    # ------------------------------------------------------------------ geometry
    def chunk_segments(self, chunk_row: int, chunk_col: int):
        """Outline segments owned by one chunk: ``(a, b, material)``.

        ``a`` and ``b`` are ``(m, 2)`` float64 endpoints in px and ``material`` the uint8 material of
        the solid side of each segment. With ``outline="cells"`` they are the exact solid/empty
        cell edges merged into runs; with ``"smooth"`` the simplified marching-squares contour,
        oriented with the solid on the right of ``a → b`` (see :mod:`liquidplay.terrain_outline`).
        Every piece of outline has exactly one owning chunk.
        """
        k = self.chunk_cells
        r0, c0 = chunk_row * k, chunk_col * k
        r1, c1 = min(r0 + k, self.rows), min(c0 + k, self.cols)
        if self.outline == "cells":
            return cell_edges(self._grid, r0, r1, c0, c1, self.cell_size)
        return smooth_contour(self._grid, r0, r1, c0, c1, self.cell_size, self.tolerance,
                              self.backend.kernel(contour_pieces_loop))

    def segments(self):
        """All boundary segments ``(a, b, material)`` of the grid, chunk by chunk in row-major order."""
        parts = [self.chunk_segments(i, j) for i in range(self.chunk_rows) for j in range(self.chunk_cols)]
        return tuple(np.concatenate([q[n] for q in parts]) for n in range(3))

    def attach(
        self,
        space: pymunk.Space,
        friction: float = 0.7,
        radius: float = 0.0,
        elasticity: float = 0.0,
    ) -> None:
        """Add static segments tracing the solid cells to ``space.static_body``.

        ``friction`` and ``elasticity`` are pymunk's dimensionless coefficients (typical 0–1),
        ``radius`` the segments' thickness radius in px (0–2; a thicker segment keeps fast small
        bodies from tunnelling but reaches that far into empty cells). Collision types and filters
        stay at pymunk defaults. A terrain lives in one space at a time: attaching again detaches
        first.
        """
        for name, v in (("friction", friction), ("radius", radius), ("elasticity", elasticity)):
            if not (math.isfinite(float(v)) and float(v) >= 0.0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        self.detach()
        self._space = space
        self._friction = float(friction)
        self._radius = float(radius)
        self._elasticity = float(elasticity)
        self._rebuild(tuple((i, j) for i in range(self.chunk_rows) for j in range(self.chunk_cols)))

    def detach(self) -> None:
        """Remove every terrain segment from the attached space (no-op when detached)."""
        if self._space is not None:
            shapes = [sh for lst in self._chunk_shapes.values() for sh in lst]
            if shapes:
                self._space.remove(*shapes)
        self._chunk_shapes = {}
        self._chunk_outline = {}
        self._shape_material = {}
        self._space = None

    def shapes(self) -> list[pymunk.Segment]:
        """Every terrain segment currently in the attached space, chunk by chunk (row-major)."""
        return [sh for key in sorted(self._chunk_shapes) for sh in self._chunk_shapes[key]]

    def chunk_shapes(self, chunk_row: int, chunk_col: int) -> list[pymunk.Segment]:
        """The segments currently in the space for one chunk (a copy of the list)."""
        return list(self._chunk_shapes.get((chunk_row, chunk_col), ()))

    def shape_material(self, shape: pymunk.Shape) -> Material | None:
        """The material of the solid cells a terrain segment borders; None for any other shape."""
        return self._shape_material.get(shape)

    def _rebuild(self, chunks) -> None:
        space = self._space
        body = space.static_body
        removed: list[pymunk.Segment] = []
        added: list[pymunk.Segment] = []
        materials = tuple(Material)
        for key in chunks:
            a, b, mat = self.chunk_segments(*key)
            kept = self._chunk_outline.get(key)
            if kept is not None and all(np.array_equal(x, y) for x, y in zip(kept, (a, b, mat))):
                # The change left this chunk's outline as it was (a cell inside the solid, or one
                # solid material turned into another away from the surface): its shapes stay, and
                # so do the fluid's walls made from them.
                continue
            self._chunk_outline[key] = (a, b, mat)
            old = self._chunk_shapes.pop(key, None)
            if old:
                removed.extend(old)
                for sh in old:
                    del self._shape_material[sh]
            new = []
            # One Python call per segment is unavoidable: pymunk creates shapes one by one.
            for (ax, ay), (bx, by), m in zip(a.tolist(), b.tolist(), mat.tolist()):
                sh = pymunk.Segment(body, (ax, ay), (bx, by), self._radius)
                sh.friction = self._friction
                sh.elasticity = self._elasticity
                self._shape_material[sh] = materials[m]
                new.append(sh)
            if new:
                self._chunk_shapes[key] = new
                added.extend(new)
        if removed:
            space.remove(*removed)
        if added:
            space.add(*added)


def capsules_dist2(cx: np.ndarray, cy: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Squared distance from each grid point (cy[i], cx[j]) to a polyline (union of its segments).

    Returns a ``(len(cy), len(cx))`` array. A one-point polyline is a point (a disc when
    thresholded).
    """
    px = cx[None, :, None]
    py = cy[:, None, None]
    if poly.shape[0] == 1:
        return ((px - poly[0, 0]) ** 2 + (py - poly[0, 1]) ** 2)[:, :, 0]
    ax, ay = poly[:-1, 0], poly[:-1, 1]
    ex, ey = poly[1:, 0] - ax, poly[1:, 1] - ay
    len2 = ex * ex + ey * ey
    safe = np.where(len2 > 0.0, len2, 1.0)
    # Project onto each segment and clamp to its ends (a zero-length segment projects to its start).
    t = np.clip(((px - ax) * ex + (py - ay) * ey) / safe, 0.0, 1.0)
    t = np.where(len2 > 0.0, t, 0.0)
    dx = px - (ax + t * ex)
    dy = py - (ay + t * ey)
    return (dx * dx + dy * dy).min(axis=2)
