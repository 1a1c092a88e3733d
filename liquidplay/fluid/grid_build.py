"""The collider broadphase grid's cell lists: which colliders' boxes reach into each grid cell.

A grid of ``ncols × nrows`` square cells of ``cell`` units from the origin ``(ox, oy)`` lists in
cell ``k`` (row-major) every collider whose box ``[x0, x1] × [y0, y1]`` overlaps it, in ascending
collider order: ``cell_items[cell_start[k]:cell_start[k + 1]]``, with ``cell_keys`` the cell of
each entry (sorted). A particle then tests only the colliders listed in its own cell.

``grid_lists`` is the numpy reference (a stable sort of every (cell, collider) entry by cell);
``grid_lists_loop`` is its compiled twin (numba, through ``backend.compiled_loop``): a counting
sort by cell, the same arrays in two passes over the entries, without the ~15 array calls that
dominate a rebuild of a few hundred terrain segments after each dig or growing cell.
``median`` is ``np.median`` for finite arrays through one partition (a third of its cost).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["grid_lists", "grid_lists_loop", "median"]


def median(values: np.ndarray) -> float:
    """``np.median(values)`` of a non-empty finite 1-D array, bit for bit (the middle value, or
    the mean of the two middle values), from one ``np.partition``."""
    m = len(values)
    k = m // 2
    if m % 2:
        return float(np.partition(values, k)[k])
    part = np.partition(values, (k - 1, k))
    return float((part[k - 1] + part[k]) / 2.0)


def grid_lists(x0, x1, y0, y1, ox: float, oy: float, cell: float):
    """Cell lists of colliders with boxes ``(x0, x1, y0, y1)`` (arrays, units) on the grid of
    ``cell`` units from ``(ox, oy)``, which must lie at or below every box's corner.

    Returns ``(ncols, nrows, cell_keys, cell_items, cell_start)``: the grid size, each entry's
    cell and collider (sorted by cell, colliders ascending within a cell) and where each cell's
    run starts (``ncols · nrows + 1`` offsets).
    """
    m = len(x0)
    cx0 = np.floor((x0 - ox) / cell).astype(np.intp)
    cx1 = np.floor((x1 - ox) / cell).astype(np.intp)
    cy0 = np.floor((y0 - oy) / cell).astype(np.intp)
    cy1 = np.floor((y1 - oy) / cell).astype(np.intp)
    ncols = int(cx1.max()) + 1
    nrows = int(cy1.max()) + 1
    wx = cx1 - cx0 + 1
    wy = cy1 - cy0 + 1
    per = wx * wy
    owner = np.repeat(np.arange(m, dtype=np.intp), per)
    local = np.arange(int(per.sum()), dtype=np.intp) - np.repeat(np.cumsum(per) - per, per)
    cx = np.repeat(cx0, per) + local % np.repeat(wx, per)
    cy = np.repeat(cy0, per) + local // np.repeat(wx, per)
    keys = cy * ncols + cx
    order = np.argsort(keys, kind="stable")
    cell_keys = keys[order]
    cell_start = np.searchsorted(cell_keys, np.arange(ncols * nrows + 1, dtype=np.intp)).astype(np.intp)
    return ncols, nrows, cell_keys, owner[order], cell_start


def grid_lists_loop(x0, x1, y0, y1, ox, oy, cell):
    """``grid_lists`` as loops, for numba: count each cell's entries, prefix-sum the counts into
    ``cell_start``, then write every collider into its cells in collider order (so each cell's
    run is ascending, as the stable sort gives). Same floors, same arrays."""
    m = x0.shape[0]
    cx0 = np.empty(m, dtype=np.intp)
    cx1 = np.empty(m, dtype=np.intp)
    cy0 = np.empty(m, dtype=np.intp)
    cy1 = np.empty(m, dtype=np.intp)
    ncols = 0
    nrows = 0
    for c in range(m):
        cx0[c] = int(math.floor((x0[c] - ox) / cell))
        cx1[c] = int(math.floor((x1[c] - ox) / cell))
        cy0[c] = int(math.floor((y0[c] - oy) / cell))
        cy1[c] = int(math.floor((y1[c] - oy) / cell))
        if c == 0 or cx1[c] + 1 > ncols:
            ncols = cx1[c] + 1
        if c == 0 or cy1[c] + 1 > nrows:
            nrows = cy1[c] + 1
    n_cells = ncols * nrows
    cell_start = np.zeros(n_cells + 1, dtype=np.intp)
    for c in range(m):
        for cy in range(cy0[c], cy1[c] + 1):
            row = cy * ncols
            for cx in range(cx0[c], cx1[c] + 1):
                cell_start[row + cx + 1] += 1
    for k in range(n_cells):
        cell_start[k + 1] += cell_start[k]
    total = cell_start[n_cells]
    cell_keys = np.empty(total, dtype=np.intp)
    cell_items = np.empty(total, dtype=np.intp)
    cursor = cell_start[:n_cells].copy()
    for c in range(m):
        for cy in range(cy0[c], cy1[c] + 1):
            row = cy * ncols
            for cx in range(cx0[c], cx1[c] + 1):
                k = row + cx
                s = cursor[k]
                cell_keys[s] = k
                cell_items[s] = c
                cursor[k] = s + 1
    return ncols, nrows, cell_keys, cell_items, cell_start
