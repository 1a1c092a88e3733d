"""Obstacles for agents: distances from many points to the shapes of a pymunk Space.

Every shape becomes straight edges in world coordinates (polygon sides, segment capsules as two
offset sides and caps, circles as polygons), held as parallel arrays, so that one vectorised call
gives each point its signed distance to the nearest shape and the outward normal there. The
flock steers away before touching, rejects moves that cross an edge, and pushes agents out.
Units: px; y grows downward.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["shape_edges", "shape_edges_empty", "distance_to_edges"]


def shape_edges(space, exclude_bodies=()) -> tuple[np.ndarray, ...]:
    """Edges of the non-sensor shapes of ``space`` in world coordinates.

    Returns ``(a, b, radius, poly, poly_start)``: edge endpoints (m, 2) px, the rounding radius
    (m,) px (segment radius, poly radius, circle radius; a circle is a zero-length edge), the
    polygon index (m,) of each polygon edge (-1 for segments and circles), and the first edge of
    each polygon (p,) (polygon edges are contiguous). Shapes of ``exclude_bodies`` are skipped.
    """
    import pymunk

    excluded = [id(b) for b in exclude_bodies]
    a_parts, b_parts, r_parts, p_parts, starts = [], [], [], [], []
    m = 0
    for shape in space.shapes:
        body = shape.body
        if shape.sensor or body is None or id(body) in excluded:
            continue
        c, s = math.cos(body.angle), math.sin(body.angle)
        px, py = body.position
        if isinstance(shape, pymunk.Poly):
            v = np.array([tuple(p) for p in shape.get_vertices()], dtype=float)
            w = np.empty_like(v)
            w[:, 0] = px + c * v[:, 0] - s * v[:, 1]
            w[:, 1] = py + s * v[:, 0] + c * v[:, 1]
            k = len(w)
            a_parts.append(w)
            b_parts.append(np.roll(w, -1, axis=0))
            r_parts.append(np.full(k, shape.radius))
            p_parts.append(np.full(k, len(starts)))
            starts.append(m)
            m += k
        elif isinstance(shape, pymunk.Segment):
            ends = np.array([tuple(shape.a), tuple(shape.b)], dtype=float)
            w = np.empty_like(ends)
            w[:, 0] = px + c * ends[:, 0] - s * ends[:, 1]
            w[:, 1] = py + s * ends[:, 0] + c * ends[:, 1]
            a_parts.append(w[:1])
            b_parts.append(w[1:])
            r_parts.append(np.array([shape.radius]))
            p_parts.append(np.array([-1]))
            m += 1
        elif isinstance(shape, pymunk.Circle):
            ox, oy = shape.offset
            w = np.array([[px + c * ox - s * oy, py + s * ox + c * oy]])
            a_parts.append(w)
            b_parts.append(w.copy())
            r_parts.append(np.array([shape.radius]))
            p_parts.append(np.array([-1]))
            m += 1
    if m == 0:
        z2 = np.zeros((0, 2))
        zi = np.zeros(0, dtype=np.intp)
        return z2, z2, np.zeros(0), zi, zi
    return (
        np.concatenate(a_parts),
        np.concatenate(b_parts),
        np.concatenate(r_parts),
        np.concatenate(p_parts).astype(np.intp),
        np.array(starts, dtype=np.intp),
    )


# Inside-polygon offset: larger than any distance in a scene, small enough to keep precision.


_FAR = 1e7


def distance_to_edges(points: np.ndarray, edges) -> tuple[np.ndarray, np.ndarray]:
    """Signed distance (n,) px from ``points`` (n, 2) to the nearest shape surface, and its
    outward unit normal (n, 2). Negative inside a shape. ``edges`` from :func:`shape_edges`.

    Works on the (n, m) point–edge table at once; ``inf`` distance when there are no shapes.
    """
    a, b, rad, poly, poly_start = edges
    n, m = len(points), len(a)
    normal = np.zeros((n, 2))
    if m == 0 or n == 0:
        return np.full(n, np.inf), normal
    px = points[:, 0:1]
    py = points[:, 1:2]
    ex = b[:, 0] - a[:, 0]
    ey = b[:, 1] - a[:, 1]
    ll = ex * ex + ey * ey
    inv_ll = np.where(ll > 0.0, 1.0 / np.where(ll > 0.0, ll, 1.0), 0.0)
    rx = px - a[:, 0]
    ry = py - a[:, 1]
    t = np.clip((rx * ex + ry * ey) * inv_ll, 0.0, 1.0)
    qx = rx - t * ex  # point minus its closest point on the edge
    qy = ry - t * ey
    dist = np.sqrt(qx * qx + qy * qy)
    val = dist - rad
    inside_edge = None
    if len(poly_start):
        # Inside a convex polygon: on the inner side of all its edges (positive area winding,
        # outward normal (e_y, −e_x)).
        side = rx * ey - ry * ex
        # Edges of each polygon are contiguous; reduce over them.
        cols = np.flatnonzero(poly >= 0)
        starts = np.searchsorted(cols, poly_start)
        inside = np.maximum.reduceat(side[:, cols], starts, axis=1) < 0.0  # (n, p)
        inside_edge = np.zeros((n, m), dtype=bool)
        inside_edge[:, cols] = inside[:, poly[cols]]
        # Inside a polygon its nearest edge must win over every outside distance.
        val = np.where(inside_edge, dist - _FAR, val)
    k = np.argmin(val, axis=1)
    rows = np.arange(n)
    d = dist[rows, k]
    r = rad[k]
    sx = qx[rows, k]
    sy = qy[rows, k]
    if inside_edge is not None:
        inn = inside_edge[rows, k]
        sd = np.where(inn, -d - r, d - r)
        sign = np.where(inn, -1.0, 1.0)
    else:
        sd = d - r
        sign = np.ones(n)
    ok = d > 1e-9
    inv_d = np.where(ok, 1.0 / np.where(ok, d, 1.0), 0.0)
    normal[:, 0] = sign * sx * inv_d
    normal[:, 1] = sign * sy * inv_d
    # On the centre line of a segment: use the edge normal.
    bad = np.flatnonzero(~ok)
    if len(bad):
        kb = k[bad]
        nx, ny = ey[kb], -ex[kb]
        ln = np.hypot(nx, ny)
        ln = np.where(ln > 0.0, ln, 1.0)
        normal[bad, 0] = np.where(ln > 0.0, nx / ln, 1.0)
        normal[bad, 1] = ny / ln
    return sd, normal


def _near_edges(x: np.ndarray, y: np.ndarray, edges, margin: float) -> np.ndarray:
    """Indices of points that may lie within ``margin`` of some edge's rounded surface.

    Each edge's bounding box, grown by its radius + ``margin``, is painted onto a coarse grid of
    cells ``margin`` wide over the points (a 2D difference array, so no loop over edges or
    cells), and every point looks up its cell: O(n + m + cells) instead of an (n, m) table.
    """
    n = len(x)
    a, b, rad = edges[0], edges[1], edges[2]
    if n == 0 or len(a) == 0:
        return np.zeros(0, dtype=np.intp)
    x0, x1 = float(x.min()), float(x.max())
    y0, y1 = float(y.min()), float(y.max())
    c = float(margin)
    gw = int((x1 - x0) / c) + 1
    gh = int((y1 - y0) / c) + 1
    g = rad + margin
    lo_x = np.minimum(a[:, 0], b[:, 0]) - g
    hi_x = np.maximum(a[:, 0], b[:, 0]) + g
    lo_y = np.minimum(a[:, 1], b[:, 1]) - g
    hi_y = np.maximum(a[:, 1], b[:, 1]) + g
    if gw * gh > 4 * n + 4096:
        # Points spread far apart: the grid would be mostly empty; test the boxes directly.
        inx = (x[:, None] >= lo_x) & (x[:, None] <= hi_x)
        inside = inx & (y[:, None] >= lo_y) & (y[:, None] <= hi_y)
        return np.flatnonzero(inside.any(axis=1))
    # Cell ranges each box covers, clipped to the grid; empty ranges drop out.
    cx0 = np.clip(np.floor((lo_x - x0) / c), 0, gw).astype(np.intp)
    cx1 = np.clip(np.floor((hi_x - x0) / c) + 1, 0, gw).astype(np.intp)
    cy0 = np.clip(np.floor((lo_y - y0) / c), 0, gh).astype(np.intp)
    cy1 = np.clip(np.floor((hi_y - y0) / c) + 1, 0, gh).astype(np.intp)
    ok = (cx1 > cx0) & (cy1 > cy0)
    cx0, cx1, cy0, cy1 = cx0[ok], cx1[ok], cy0[ok], cy1[ok]
    diff = np.zeros((gh + 1, gw + 1), dtype=np.intp)
    np.add.at(diff, (cy0, cx0), 1)
    np.add.at(diff, (cy0, cx1), -1)
    np.add.at(diff, (cy1, cx0), -1)
    np.add.at(diff, (cy1, cx1), 1)
    covered = np.cumsum(np.cumsum(diff, axis=0), axis=1)[:gh, :gw] > 0
    ix = ((x - x0) / c).astype(np.intp)
    iy = ((y - y0) / c).astype(np.intp)
    np.minimum(ix, gw - 1, out=ix)
    np.minimum(iy, gh - 1, out=iy)
    return np.flatnonzero(covered.ravel().take(iy * gw + ix))


def _crosses_edges(p0: np.ndarray, p1: np.ndarray, edges) -> np.ndarray:
    """Mask (n,) of moves p0→p1 that properly cross some edge's centre line."""
    a, b = edges[0], edges[1]
    n = len(p0)
    if n == 0 or len(a) == 0:
        return np.zeros(n, dtype=bool)
    ex = b[:, 0] - a[:, 0]
    ey = b[:, 1] - a[:, 1]
    mx = (p1[:, 0] - p0[:, 0])[:, None]
    my = (p1[:, 1] - p0[:, 1])[:, None]
    # Orientation signs of the move's ends against the edge, and of the edge's ends against
    # the move: a proper crossing has both pairs on opposite sides.
    o0 = (p0[:, 0:1] - a[:, 0]) * ey - (p0[:, 1:2] - a[:, 1]) * ex
    o1 = (p1[:, 0:1] - a[:, 0]) * ey - (p1[:, 1:2] - a[:, 1]) * ex
    q0 = (a[:, 0] - p0[:, 0:1]) * my - (a[:, 1] - p0[:, 1:2]) * mx
    q1 = (b[:, 0] - p0[:, 0:1]) * my - (b[:, 1] - p0[:, 1:2]) * mx
    hit = (o0 * o1 <= 0.0) & (q0 * q1 <= 0.0) & ((ex * ex + ey * ey) > 0.0) & (o0 != o1)
    return hit.any(axis=1)


# --------------------------------------------------------------------------------------------
# Fluid sampling: fluid particles binned on an h-grid, sampled bilinearly at the agents.


def _edge_prefix(edges, k: int):
    """The first ``k`` edges of an edge table (whole polygons only, as built by ``_edges``)."""
    a, b, rad, poly, starts = edges
    return a[:k], b[:k], rad[:k], poly[:k], starts[starts < k]


class _ShapeList:
    """Minimal stand-in for a Space exposing ``shapes`` (for :func:`shape_edges`)."""

    def __init__(self, shapes):
        self.shapes = shapes


def shape_edges_empty():
    """An edge table with no edges."""
    z2 = np.zeros((0, 2))
    zi = np.zeros(0, dtype=np.intp)
    return z2, z2, np.zeros(0), zi, zi


def periodic_images(edges, bounds, margin: float):
    """``edges`` plus the images of its shapes shifted by the period of a wrapped world (±W, ±H
    and both), keeping the images that come within ``margin`` px of the world box: an agent near
    one side then sees, and cannot move into, a shape just across the seam. Whole shapes are
    copied (a polygon's edges stay together), so inside tests keep working on the images."""
    a, b, rad, poly, starts = edges
    if len(a) == 0:
        return edges
    x0, y0, x1, y1 = bounds
    width, height = x1 - x0, y1 - y0
    n_poly = len(starts)
    # One id per shape: a polygon's edges share its index, a segment or circle is its own shape.
    loose = np.flatnonzero(poly < 0)
    shape_id = poly.copy()
    shape_id[loose] = n_poly + np.arange(len(loose))
    n_shapes = n_poly + len(loose)
    lo = np.full((n_shapes, 2), np.inf)
    hi = np.full((n_shapes, 2), -np.inf)
    grow = rad[:, None]
    np.minimum.at(lo, shape_id, np.minimum(a, b) - grow)
    np.maximum.at(hi, shape_id, np.maximum(a, b) + grow)
    out = edges
    for dx in (-width, 0.0, width):
        for dy in (-height, 0.0, height):
            if dx == 0.0 and dy == 0.0:
                continue
            near = ((lo[:, 0] + dx <= x1 + margin) & (hi[:, 0] + dx >= x0 - margin)
                    & (lo[:, 1] + dy <= y1 + margin) & (hi[:, 1] + dy >= y0 - margin))
            keep = np.flatnonzero(near[shape_id])
            if len(keep) == 0:
                continue
            shift = np.array([dx, dy])
            old_poly = poly[keep]
            # Renumber the kept polygons 0, 1, … in order; their first edges are the new starts.
            kept_polys, new_poly = np.unique(old_poly[old_poly >= 0], return_inverse=True)
            image_poly = np.full(len(keep), -1, dtype=np.intp)
            image_poly[old_poly >= 0] = new_poly
            first = np.flatnonzero(np.r_[True, image_poly[1:] != image_poly[:-1]] & (image_poly >= 0))
            image = (a[keep] + shift, b[keep] + shift, rad[keep], image_poly, first.astype(np.intp))
            out = _merge_edges(out, image)
    return out


def _merge_edges(e1, e2):
    a1, b1, r1, p1, s1 = e1
    a2, b2, r2, p2, s2 = e2
    if len(a2) == 0:
        return e1
    if len(a1) == 0:
        return e2
    np1 = len(s1)
    p2 = np.where(p2 >= 0, p2 + np1, -1)
    return (np.concatenate((a1, a2)), np.concatenate((b1, b2)), np.concatenate((r1, r2)),
            np.concatenate((p1, p2)), np.concatenate((s1, s2 + len(a1))))


# --------------------------------------------------------------------------------------------
# The Vicsek model (Vicsek et al., PRL 75, 1226, 1995).
