"""Which grid cell each point lies in, and which cells lie near a material: the terrain's
per-point material lookup and the dilation its halos are made of.

The material under each point (``material_at``) is asked for every particle every frame (the push
out of new terrain); a material's halo (the cells within a contact's reach of it, which the
contact query looks each point up in first: ``terrain_touch.halo_hits``) is patched around every
change of that material (``dilated``: growing algae changes a few cells a frame). Each is a dozen
or more array calls in numpy; the ``*_loop`` twins (numba, resolved by the terrain's backend) do
the same arithmetic in one pass: the same products, comparisons and floors, so the same cells.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["dilated", "dilated_loop", "material_at", "material_at_loop"]


def material_at(grid: np.ndarray, cell: float, p: np.ndarray) -> np.ndarray:
    """Material (uint8) of the cell of ``grid`` (rows × cols, cells of ``cell`` px) under each of
    the points ``p`` (n, 2) px; EMPTY (0) outside the grid and for NaN points."""
    rows, cols = grid.shape
    inv = 1.0 / cell
    fx = p[:, 0] * inv
    fy = p[:, 1] * inv
    # Comparisons are False for NaN, so NaN points count as outside.
    inside = (fx >= 0.0) & (fx < cols) & (fy >= 0.0) & (fy < rows)
    col = np.floor(np.where(inside, fx, 0.0)).astype(np.intp)
    row = np.floor(np.where(inside, fy, 0.0)).astype(np.intp)
    # fx < cols can still floor to cols after rounding when x is a hair below the edge.
    np.minimum(col, cols - 1, out=col)
    np.minimum(row, rows - 1, out=row)
    mats = grid.ravel().take(row * cols + col)
    mats[~inside] = 0
    return mats


def material_at_loop(grid, cell, p):
    """``material_at`` as one loop over the points, for numba."""
    rows, cols = grid.shape
    inv = 1.0 / cell
    n = p.shape[0]
    out = np.zeros(n, dtype=grid.dtype)
    for k in range(n):
        fx = p[k, 0] * inv
        fy = p[k, 1] * inv
        if fx >= 0.0 and fx < cols and fy >= 0.0 and fy < rows:
            c = min(int(math.floor(fx)), cols - 1)
            r = min(int(math.floor(fy)), rows - 1)
            out[k] = grid[r, c]
    return out


def dilated(grid: np.ndarray, material: int, d: int, r0: int, r1: int, c0: int, c1: int) -> np.ndarray:
    """For the cells ``[r0, r1) × [c0, c1)`` (may leave ``grid``): whether a cell of ``material``
    lies within ``d`` cells (Chebyshev), by two passes of shifted ORs (rows, then columns)."""
    rows_n, cols_n = grid.shape
    w = 2 * d
    src = np.zeros((r1 - r0 + w, c1 - c0 + w), dtype=bool)
    a0, a1 = max(r0 - d, 0), min(r1 + d, rows_n)
    b0, b1 = max(c0 - d, 0), min(c1 + d, cols_n)
    if a0 < a1 and b0 < b1:
        src[a0 - r0 + d:a1 - r0 + d, b0 - c0 + d:b1 - c0 + d] = grid[a0:a1, b0:b1] == material
    rows = src[: r1 - r0].copy()
    for k in range(1, w + 1):
        rows |= src[k:k + r1 - r0]
    out = rows[:, : c1 - c0].copy()
    for k in range(1, w + 1):
        out |= rows[:, k:k + c1 - c0]
    return out


def dilated_loop(grid, material, d, r0, r1, c0, c1):
    """``dilated`` as loops, for numba: the same two passes over the window."""
    rows_n, cols_n = grid.shape
    w = 2 * d
    h = r1 - r0
    wd = c1 - c0
    rows = np.zeros((h, wd + w), dtype=np.bool_)
    for i in range(h):
        for k in range(w + 1):
            r = r0 + i + k - d
            if r < 0 or r >= rows_n:
                continue
            for jj in range(wd + w):
                c = c0 + jj - d
                if 0 <= c < cols_n and grid[r, c] == material:
                    rows[i, jj] = True
    out = np.zeros((h, wd), dtype=np.bool_)
    for i in range(h):
        for j in range(wd):
            for k in range(w + 1):
                if rows[i, j + k]:
                    out[i, j] = True
                    break
    return out
