"""Which cells of one material discs around points overlap: the terrain's contact query.

A disc of radius ``R`` px around a point overlaps cell ``(r, c)`` of a grid of ``s`` px cells when
the distance from the point to the cell's box ``[c·s, (c+1)·s) × [r·s, (r+1)·s)`` is at most
``R``: with ``gx = max(c·s − x, x − (c+1)·s, 0)`` and ``gy`` alike, ``gx² + gy² ≤ R²``. Each point
reads the ``span × span`` window of cells its disc's bounding box can cover, ``span =
⌊2R/s⌋ + 2``, on the grid padded by ``pad = span + 1`` EMPTY cells (so no window leaves it).
First, each point's cell is looked up in the material's halo (``halo_hits``: the cells within
the disc's reach of the material, kept by the terrain), so only points near the material read a
window.

``touch_pairs`` and ``halo_hits`` are the numpy references; the ``*_loop`` functions their
compiled twins (numba, resolved by the terrain's backend), the same pairs in the same order
(point by point, each window row by row) from one pass instead of arrays of ``points × span²``
candidates: at 2 px cells a reaction rule's query reads ~50 cells per point near algae, hot or
cold rock. ``touching_points_loop`` answers a rule's whole question in one call: which of the
points it asks about (a mask) touch a cell of the material, the halo lookup and the windows
together (the numpy path chains ``may_touch`` and ``touches``: a dozen array calls a rule a
frame).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["halo_hits", "halo_hits_loop", "touch_pairs", "touch_pairs_loop", "touching_points_loop"]


def touch_pairs(padded: np.ndarray, pad: int, rows: int, cols: int, cell: float, q: np.ndarray,
                radius: float, material: int):
    """``(point, flat cell)`` of every cell of ``material`` the discs of ``radius`` px around the
    points ``q`` (n, 2) overlap, on ``padded`` (the ``rows × cols`` grid with ``pad`` EMPTY cells
    on every side). Points are indices into ``q`` (intp), cells ``row · cols + col`` (int64)."""
    s = cell
    span = int(math.floor(2.0 * radius / s)) + 2  # cells the disc's bounding box can cover
    pw = padded.shape[1]
    d = np.arange(span, dtype=np.intp)
    offsets = (d[:, None] * pw + d[None, :]).ravel()
    # Windows starting beyond the padding are moved onto it: the cells they gain are outside
    # the disc (the exact test below drops them), the ones they lose are outside the grid.
    r0 = np.minimum(np.maximum(np.floor((q[:, 1] - radius) / s), -pad), rows).astype(np.intp)
    c0 = np.minimum(np.maximum(np.floor((q[:, 0] - radius) / s), -pad), cols).astype(np.intp)
    base = (r0 + pad) * pw + (c0 + pad)
    # Cheap material test on every candidate first, exact disc-box test only on the matches.
    pi, k = np.nonzero(padded.ravel().take(base[:, None] + offsets[None, :]) == material)
    rr = r0[pi] + k // span
    cc = c0[pi] + k % span
    px = q[pi, 0]
    py = q[pi, 1]
    gx = np.maximum(np.maximum(cc * s - px, px - (cc + 1) * s), 0.0)
    gy = np.maximum(np.maximum(rr * s - py, py - (rr + 1) * s), 0.0)
    hit = np.flatnonzero(gx * gx + gy * gy <= radius * radius)
    return pi[hit].astype(np.intp), (rr[hit] * cols + cc[hit]).astype(np.int64)


def window_touches(padded, pad, rows, cols, s, px, py, radius, span, material, i, out_p, out_c, t, first):
    """The cells of ``material`` the disc of ``radius`` px around (px, py) overlaps, written as
    (``i``, flat cell) at ``out_p[t:]``, ``out_c[t:]`` window row by row, for numba; returns the
    new end. ``first``: stop at the first such cell."""
    r2 = radius * radius
    r0 = int(min(max(math.floor((py - radius) / s), -pad), rows))
    c0 = int(min(max(math.floor((px - radius) / s), -pad), cols))
    for dr in range(span):
        rr = r0 + dr
        line = padded[rr + pad]
        for dc in range(span):
            cc = c0 + dc
            if line[cc + pad] != material:
                continue
            gx = max(max(cc * s - px, px - (cc + 1) * s), 0.0)
            gy = max(max(rr * s - py, py - (rr + 1) * s), 0.0)
            if gx * gx + gy * gy <= r2:
                out_p[t] = i
                out_c[t] = rr * cols + cc
                t += 1
                if first:
                    return t
    return t


def touch_pairs_loop(padded, pad, rows, cols, cell, q, radius, material):
    """``touch_pairs`` as one loop over the points and their windows, for numba: the same
    floors, the same box distances, the same order."""
    span = int(math.floor(2.0 * radius / cell)) + 2
    n = q.shape[0]
    out_p = np.empty(n * span * span, dtype=np.intp)
    out_c = np.empty(n * span * span, dtype=np.int64)
    t = 0
    for i in range(n):
        t = window_touches(padded, pad, rows, cols, cell, q[i, 0], q[i, 1], radius, span, material, i, out_p,
                           out_c, t, False)
    return out_p[:t], out_c[:t]


def halo_hits(halo: np.ndarray, cell: float, ring: int, p: np.ndarray) -> np.ndarray:
    """Per point of ``p`` (n, 2) px: ``halo`` at the point's cell, ``halo`` being a boolean grid
    of ``cell`` px cells padded by ``ring`` cells on every side; far and NaN points read the
    outermost cells (``Terrain._halo`` keeps them False)."""
    edge = np.array([halo.shape[1] - 1, halo.shape[0] - 1], dtype=float)
    h = p * (1.0 / cell)
    h += ring
    # fmax/fmin send NaN and far points onto the ring (np.clip costs ~10x as much).
    np.fmax(h, 0.0, out=h)
    np.fmin(h, edge, out=h)
    idx = h.astype(np.intp)
    return halo.ravel().take(idx[:, 1] * halo.shape[1] + idx[:, 0])


def halo_at(halo, inv, ring, px, py):
    """``halo`` at the cell of (px, py) as ``halo_hits`` finds it (``inv`` = 1 / cell, ``ring``
    a float), for numba: NaN goes to 0 as ``np.fmax`` sends it, values past the last cell to it
    as ``np.fmin`` does, then truncation as ``astype``."""
    hx = px * inv + ring
    hy = py * inv + ring
    if not hx >= 0.0:
        hx = 0.0
    if not hy >= 0.0:
        hy = 0.0
    hx = min(hx, float(halo.shape[1] - 1))
    hy = min(hy, float(halo.shape[0] - 1))
    return halo[int(hy), int(hx)]


def halo_hits_loop(halo, cell, ring, p):
    """``halo_hits`` as one loop over the points, for numba."""
    n = p.shape[0]
    inv = 1.0 / cell
    out = np.empty(n, dtype=np.bool_)
    for k in range(n):
        out[k] = halo_at(halo, inv, float(ring), p[k, 0], p[k, 1])
    return out


def touching_points_loop(padded, pad, rows, cols, cell, p, radius, material, among, halo, ring):
    """Indices (ascending, intp) of the points ``p`` (n, 2) px with ``among`` set whose disc of
    ``radius`` px overlaps a cell of ``material``, for numba: a point whose cell lies outside
    ``halo`` (``ring`` cells of padding) is out at once, the others scan their window as
    ``touch_pairs_loop`` does and stop at the first touched cell."""
    span = int(math.floor(2.0 * radius / cell)) + 2
    n = p.shape[0]
    inv = 1.0 / cell
    out = np.empty(n, dtype=np.intp)
    found_p = np.empty(1, dtype=np.intp)
    found_c = np.empty(1, dtype=np.int64)
    t = 0
    for i in range(n):
        if not among[i] or not halo_at(halo, inv, float(ring), p[i, 0], p[i, 1]):
            continue
        if window_touches(padded, pad, rows, cols, cell, p[i, 0], p[i, 1], radius, span, material, i, found_p,
                          found_c, 0, True):
            out[t] = i
            t += 1
    return out[:t].copy()
