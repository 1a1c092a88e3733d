"""Which cells of one material discs around points overlap: the terrain's contact query.

A disc of radius ``R`` px around a point overlaps cell ``(r, c)`` of a grid of ``s`` px cells when
the distance from the point to the cell's box ``[c·s, (c+1)·s) × [r·s, (r+1)·s)`` is at most
``R``: with ``gx = max(c·s − x, x − (c+1)·s, 0)`` and ``gy`` alike, ``gx² + gy² ≤ R²``. Each point
reads the ``span × span`` window of cells its disc's bounding box can cover, ``span =
⌊2R/s⌋ + 2``, on the grid padded by ``pad = span + 1`` EMPTY cells (so no window leaves it).

``touch_pairs`` is the numpy reference; ``touch_pairs_loop`` its compiled twin (numba, resolved by
the terrain's backend), the same pairs in the same order (point by point, each window row by
row) from one pass instead of arrays of ``points × span²`` candidates: at 2 px cells a reaction
rule's query reads ~50 cells per point near algae, hot or cold rock. ``touching_points_loop``
answers a rule's whole question in one call: which of the points it asks about (a mask) touch a
cell of the material, the halo filter (``terrain_cells.halo_hits``) and the windows together
(the numpy path chains ``may_touch`` and ``touches``: a dozen array calls a rule a frame).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["touch_pairs", "touch_pairs_loop", "touching_points_loop"]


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


def touch_pairs_loop(padded, pad, rows, cols, cell, q, radius, material):
    """``touch_pairs`` as one loop over the points and their windows, for numba: the same
    floors, the same box distances, the same order."""
    s = cell
    span = int(math.floor(2.0 * radius / s)) + 2
    n = q.shape[0]
    out_p = np.empty(n * span * span, dtype=np.intp)
    out_c = np.empty(n * span * span, dtype=np.int64)
    r2 = radius * radius
    t = 0
    for i in range(n):
        px = q[i, 0]
        py = q[i, 1]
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
    return out_p[:t], out_c[:t]



def touching_points_loop(padded, pad, rows, cols, cell, p, radius, material, among, halo, ring):
    """Indices (ascending, intp) of the points ``p`` (n, 2) px with ``among`` set whose disc of
    ``radius`` px overlaps a cell of ``material``, for numba: a point whose cell lies outside
    ``halo`` (``halo_hits_loop``'s lookup, ``ring`` cells of padding) is out at once, the others
    scan their window as ``touch_pairs_loop`` does and stop at the first touched cell."""
    s = cell
    span = int(math.floor(2.0 * radius / s)) + 2
    n = p.shape[0]
    h_rows, h_cols = halo.shape
    ex = float(h_cols - 1)
    ey = float(h_rows - 1)
    inv = 1.0 / s
    ring_f = float(ring)
    r2 = radius * radius
    out = np.empty(n, dtype=np.intp)
    t = 0
    for i in range(n):
        if not among[i]:
            continue
        px = p[i, 0]
        py = p[i, 1]
        hx = px * inv + ring_f
        hy = py * inv + ring_f
        if not hx >= 0.0:
            hx = 0.0
        if not hy >= 0.0:
            hy = 0.0
        if hx > ex:
            hx = ex
        if hy > ey:
            hy = ey
        if not halo[int(hy), int(hx)]:
            continue
        r0 = int(min(max(math.floor((py - radius) / s), -pad), rows))
        c0 = int(min(max(math.floor((px - radius) / s), -pad), cols))
        touched = False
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
                    touched = True
                    break
            if touched:
                break
        if touched:
            out[t] = i
            t += 1
    return out[:t].copy()
