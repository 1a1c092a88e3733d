"""Particle queries on a cell grid: the particles in a box, touching a pymunk shape, hit by a ray.

The grid is the neighbour search's (``neighbors.cell_keys``: cells h/2 wide and h tall, keys in
row-major order), built over the positions the query sees. A box covers a few rows, and in each
row one contiguous run of sorted keys, so a query reads only the particles of the cells it
overlaps: two binary searches per row, then exact tests on the candidates. No Python loop runs
per particle, per cell or per row.

Conventions, as LiquidFun's ``QueryAABB`` / ``RayCast`` but exact:

* ``query_box``: particles whose *centre* lies in the closed box;
* ``query_shape``: particles whose disc (the particle radius) touches the shape: the centre's
  distance to the shape (its radius included) is at most the particle radius;
* ``raycast``: the segment a→b hits a particle where it *enters* the particle's disc; a particle
  whose disc holds ``a`` is not hit (the ray starts inside it), as in LiquidFun.

Results are stable particle ids (``Fluid.ids``), sorted, so they stay valid across the fluid's
reordering and are the same every run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pymunk

from liquidplay.fluid.boundary import shape_outline
from liquidplay.fluid.neighbors import cell_keys

__all__ = ["QueryIndex", "RayHit", "RayHits", "box_of", "shape_distance"]


class RayHit(NamedTuple):
    """The first particle a ray hits."""

    id: int
    """Stable particle id."""
    point: tuple[float, float]
    """Where the ray enters the particle's disc (Space units)."""
    normal: tuple[float, float]
    """Unit outward normal of the disc at ``point``."""
    fraction: float
    """Position of ``point`` along a→b, dimensionless in [0, 1]."""


@dataclass(frozen=True)
class RayHits:
    """Every particle a ray hits, nearest first (ties by id)."""

    ids: np.ndarray
    """(k,) int64 stable particle ids."""
    points: np.ndarray
    """(k, 2) entry points (Space units)."""
    normals: np.ndarray
    """(k, 2) unit outward normals at the entry points."""
    fractions: np.ndarray
    """(k,) positions of the entry points along a→b, in [0, 1]."""

    def __len__(self) -> int:
        return len(self.ids)


def corners_of(box, what: str) -> tuple[float, float, float, float]:
    """``(x0, y0, x1, y1)`` of a fill's box given in either corner order, sorted; ValueError
    naming ``what`` unless it is four finite numbers (a NaN is refused before min/max, which
    would pass it in one order and drop it in the other)."""
    try:
        x0, y0, x1, y1 = (float(b) for b in box)
    except (TypeError, ValueError):
        raise ValueError(f"{what}: box must be four numbers (x0, y0, x1, y1), got {box!r}") from None
    if not all(math.isfinite(v) for v in (x0, y0, x1, y1)):
        raise ValueError(f"{what}: box coordinates must be finite, got {box!r}")
    return min(x0, x1), min(y0, y1), max(x0, x1), max(y0, y1)


def box_of(aabb) -> tuple[float, float, float, float]:
    """``(x0, y0, x1, y1)`` of a 4-sequence or a ``pymunk.BB``; ValueError unless finite and
    ordered (x0 ≤ x1, y0 ≤ y1)."""
    if isinstance(aabb, pymunk.BB):
        aabb = (aabb.left, aabb.bottom, aabb.right, aabb.top)
    try:
        x0, y0, x1, y1 = (float(v) for v in aabb)
    except (TypeError, ValueError):
        raise ValueError(f"aabb: expected (x0, y0, x1, y1) or a pymunk.BB, got {aabb!r}") from None
    if not all(math.isfinite(v) for v in (x0, y0, x1, y1)) or x0 > x1 or y0 > y1:
        raise ValueError(f"aabb: expected finite (x0, y0, x1, y1) with x0 <= x1 and y0 <= y1, "
                         f"got {(x0, y0, x1, y1)!r}")
    return x0, y0, x1, y1


@dataclass(frozen=True)
class QueryIndex:
    """Positions sorted into the neighbour search's cells, with their ids, for box lookups."""

    source: np.ndarray
    """The complex positions array the index was built from (held, so its identity tells a
    caller whether the index is still current)."""
    z: np.ndarray
    """(n,) complex positions in key order (a copy)."""
    ids: np.ndarray
    """(n,) int64 particle ids in key order."""
    keys: np.ndarray
    """(n,) sorted cell keys."""
    ncols: int
    origin: complex
    """Lowest x and y of the positions: the grid's origin (Space units)."""
    cell: float
    """The radius the keys were made with: cells cell/2 wide and cell tall (Space units)."""

    @classmethod
    def build(cls, z: np.ndarray, ids: np.ndarray, cell: float) -> "QueryIndex":
        if len(z) == 0:
            return cls(z, z.copy(), ids.copy(), np.zeros(0, dtype=np.intp), 1, 0j, cell)
        keys, ncols = cell_keys(z.real, z.imag, cell)
        # The fluid keeps its arrays in cell order of a nearby state: the sort runs on nearly
        # sorted keys.
        order = np.argsort(keys, kind="stable")
        origin = complex(float(z.real.min()), float(z.imag.min()))
        return cls(z, z.take(order), ids.take(order), keys.take(order), ncols, origin, cell)

    def candidates(self, boxes: np.ndarray) -> np.ndarray:
        """Sorted positions (indices into ``z``) of the particles in the cells the boxes
        (m, 4: x0, y0, x1, y1) overlap: a superset of those inside, each once."""
        n = len(self.keys)
        boxes = np.asarray(boxes, dtype=float).reshape(-1, 4)
        if n == 0 or len(boxes) == 0:
            return np.zeros(0, dtype=np.intp)
        # The same arithmetic as cell_keys: monotone, so a point inside a box keys inside the
        # box's cell range.
        inv_w, inv_h = 2.0 / self.cell, 1.0 / self.cell
        ox, oy = self.origin.real, self.origin.imag
        nrows = int(self.keys[-1]) // self.ncols + 1
        last_col = self.ncols - 3
        cx0 = np.clip(np.floor((boxes[:, 0] - ox) * inv_w), 0, last_col + 1).astype(np.intp)
        cx1 = np.clip(np.floor((boxes[:, 2] - ox) * inv_w), -1, last_col).astype(np.intp)
        ry0 = np.clip(np.floor((boxes[:, 1] - oy) * inv_h), 0, nrows).astype(np.intp)
        ry1 = np.clip(np.floor((boxes[:, 3] - oy) * inv_h), -1, nrows - 1).astype(np.intp)
        rows_per = np.where(cx1 >= cx0, np.maximum(ry1 - ry0 + 1, 0), 0)
        total_rows = int(rows_per.sum())
        if total_rows == 0:
            return np.zeros(0, dtype=np.intp)
        owner = np.repeat(np.arange(len(boxes)), rows_per)
        row = np.repeat(ry0, rows_per) + (np.arange(total_rows) - np.repeat(np.cumsum(rows_per) - rows_per, rows_per))
        lo = np.searchsorted(self.keys, row * self.ncols + cx0.take(owner), side="left")
        hi = np.searchsorted(self.keys, row * self.ncols + cx1.take(owner), side="right")
        count = hi - lo
        total = int(count.sum())
        if total == 0:
            return np.zeros(0, dtype=np.intp)
        found = np.repeat(lo - (np.cumsum(count) - count), count) + np.arange(total, dtype=np.intp)
        return np.unique(found) if len(boxes) > 1 else found

    # -- the queries ---------------------------------------------------------------------------
    def in_box(self, box: tuple[float, float, float, float]) -> np.ndarray:
        """Sorted ids of the particles whose centre is in the closed box ``(x0, y0, x1, y1)``."""
        x0, y0, x1, y1 = box
        s = self.candidates(np.array([box]))
        z = self.z.take(s)
        inside = (z.real >= x0) & (z.real <= x1) & (z.imag >= y0) & (z.imag <= y1)
        return np.sort(self.ids.take(s[inside]))

    def touching_shape(self, shape: pymunk.Shape, radius: float) -> np.ndarray:
        """Sorted ids of the particles of ``radius`` whose disc touches ``shape``."""
        world = _world_outline(shape)
        if world is None:
            raise ValueError(f"query_shape: shape must be a pymunk Circle, Segment or Poly, got {shape!r}")
        verts, shape_r = world
        reach = shape_r + radius
        box = (verts.real.min() - reach, verts.imag.min() - reach, verts.real.max() + reach,
               verts.imag.max() + reach)
        s = self.candidates(np.array([box]))
        d = shape_distance(self.z.take(s), verts, shape_r)
        return np.sort(self.ids.take(s[d <= radius]))

    def ray(self, a: complex, b: complex, radius: float) -> RayHits:
        """Every particle of ``radius`` the segment a→b enters, nearest first. The segment is
        first clipped to the particles' extent grown by the radius, so that a ray of any finite
        length (its squared length may overflow a float) is cast over the part that can hit;
        fractions stay along the whole a→b. ValueError for an end point beyond ``RAY_REACH``."""
        if max(abs(a.real), abs(a.imag), abs(b.real), abs(b.imag)) > RAY_REACH:
            raise ValueError(f"raycast: the segment's end points must lie within ±{RAY_REACH:g} px, got "
                             f"({a.real:g}, {a.imag:g}) → ({b.real:g}, {b.imag:g})")
        if len(self.keys) == 0 or a == b:
            return _no_hits()
        d = b - a
        t0, t1 = _clip(a, d, self.z.real.min() - radius, self.z.imag.min() - radius,
                       self.z.real.max() + radius, self.z.imag.max() + radius)
        if t0 > t1:
            return _no_hits()
        if (t0, t1) != (0.0, 1.0):
            hits = self._ray(a + t0 * d, a + t1 * d, radius)
            frac = t0 + hits.fractions * (t1 - t0)
            return RayHits(hits.ids, hits.points, hits.normals, frac)
        return self._ray(a, b, radius)

    def _ray(self, a: complex, b: complex, radius: float) -> RayHits:
        """``ray`` on a segment that lies within the particles' reach."""
        d = b - a
        length = abs(d)
        if length == 0.0:
            return _no_hits()
        # The segment cut into pieces about half a cell row long, each piece's box grown by the
        # radius: the candidates hug the ray instead of filling its bounding box.
        pieces = max(1, min(int(math.ceil(length / (0.5 * self.cell))), 1 << 16))
        t = np.linspace(0.0, 1.0, pieces + 1)
        p = a + t * d
        lo, hi = p[:-1], p[1:]
        boxes = np.stack((np.minimum(lo.real, hi.real) - radius, np.minimum(lo.imag, hi.imag) - radius,
                          np.maximum(lo.real, hi.real) + radius, np.maximum(lo.imag, hi.imag) + radius), axis=1)
        s = self.candidates(boxes)
        c = self.z.take(s)
        # |a + t·d − c|² = r²: the entering root t = (−B − √D)/A.
        m = a - c
        A = length * length
        B = (m * np.conj(d)).real
        C = (m * np.conj(m)).real - radius * radius
        disc = B * B - A * C
        ok = disc >= 0
        t_in = np.where(ok, (-B - np.sqrt(np.where(ok, disc, 0.0))) / A, -1.0)
        hit = np.flatnonzero(ok & (t_in >= 0.0) & (t_in <= 1.0))
        if len(hit) == 0:
            return _no_hits()
        frac = t_in.take(hit)
        ids = self.ids.take(s.take(hit))
        order = np.lexsort((ids, frac))
        frac, ids = frac.take(order), ids.take(order)
        point = a + frac * d
        normal = (point - c.take(hit).take(order)) / radius
        return RayHits(ids, _pairs(point), _pairs(normal), frac)


RAY_REACH = 1e15
"""Largest |coordinate| of a ray's end points, px: a float there resolves 0.125 px, and a fraction
along a segment that long resolves ~0.2 px; beyond it the ray's line is not defined to a
particle's size."""


def _clip(a: complex, d: complex, x0: float, y0: float, x1: float, y1: float) -> tuple[float, float]:
    """The part [t0, t1] of the segment a + t·d, t ∈ [0, 1], inside the box (Liang–Barsky);
    t0 > t1 when it misses the box."""
    t0, t1 = 0.0, 1.0
    for start, step, lo, hi in ((a.real, d.real, x0, x1), (a.imag, d.imag, y0, y1)):
        if step == 0.0:
            if not lo <= start <= hi:
                return 1.0, 0.0
            continue
        u, v = (lo - start) / step, (hi - start) / step
        if u > v:
            u, v = v, u
        t0, t1 = max(t0, u), min(t1, v)
    return t0, t1


def _no_hits() -> RayHits:
    return RayHits(np.zeros(0, dtype=np.int64), np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0))


def _pairs(z: np.ndarray) -> np.ndarray:
    return np.stack((z.real, z.imag), axis=1)


def _world_outline(shape) -> tuple[np.ndarray, float] | None:
    """Core vertices of ``shape`` in world coordinates (complex) and its radius."""
    outline = shape_outline(shape) if isinstance(shape, pymunk.Shape) else None
    if outline is None:
        return None
    verts, r = outline
    body = shape.body
    if body is not None:
        rot = complex(body.rotation_vector.x, body.rotation_vector.y)
        verts = complex(body.position.x, body.position.y) + rot * verts
    return verts, r


def shape_distance(z: np.ndarray, verts: np.ndarray, shape_radius: float) -> np.ndarray:
    """Signed distance (negative inside) from points ``z`` (complex) to a rounded convex
    polygon: core vertices ``verts`` (K complex, either winding; K = 1 a circle, 2 a segment)
    inflated by ``shape_radius``. Space units, as ``pymunk.Shape.point_query``'s ``distance``."""
    z = np.asarray(z, dtype=complex)
    k = len(verts)
    if k == 1:
        return np.abs(z - verts[0]) - shape_radius
    a = verts if k > 2 else verts[:1]
    b = np.roll(verts, -1) if k > 2 else verts[1:]
    e = b - a
    rel = z[:, None] - a[None, :]
    t = np.clip((rel * np.conj(e)).real / np.maximum((e * np.conj(e)).real, 1e-300), 0.0, 1.0)
    edge_d = np.abs(rel - t * e).min(axis=1)
    if k > 2:
        cross = (np.conj(e)[None, :] * rel).imag
        inside = np.all(cross >= 0, axis=1) | np.all(cross <= 0, axis=1)
        edge_d = np.where(inside, -edge_d, edge_d)
    return edge_d - shape_radius
