"""Collision outlines of a window of the material grid: exact cell edges or a smoothed contour.

Both functions take the grid, the window ``[r0, r1) × [c0, c1)`` of one chunk and whether it is the
last chunk row / column, and return ``(a, b, material)``: segment endpoints ``(m, 2)`` float64 in
px and the uint8 material of the solid side. Each chunk owns a disjoint part of the outline, and
the parts of neighbouring chunks end on the same seam coordinates (no gaps).

``cell_edges`` traces every edge between a solid and an empty cell, merged into straight runs
(what ``pymunk.autogeometry.march_hard`` would give, ~5× faster).

``smooth_contour`` is marching squares on the solid/empty field sampled at cell centres (the
contour through the midpoints between a solid and an empty centre, what
``pymunk.autogeometry.march_soft`` gives at threshold 0.5), vectorised with a case table, then
chained into polylines and simplified by Douglas–Peucker (``pymunk.autogeometry.simplify_curves``)
to within ``tolerance`` px. Saddle squares keep their two solid corners joined, so no outline
opens a gap between two diagonal solid cells. Compared with the cell edges, the contour cuts each
convex corner of a solid cell by at most ``0.354 · cell_size`` (+ ``tolerance``): a particle whose
centre stays its radius away from the outline is outside every solid cell while
``radius > 0.354 · cell_size + tolerance``.
"""

from __future__ import annotations

import numpy as np
import pymunk.autogeometry

__all__ = ["cell_edges", "contour_pieces", "contour_pieces_loop", "smooth_contour"]

# Offset added to a run label when the solid cell lies below/right of the edge: keeps edges whose
# solid side differs in separate segments, so each segment has one outward normal and one material.
_SIDE = 16

# Marching squares. A square's corners are four cell centres: TL, TR, BR, BL (case bits 8, 4, 2,
# 1 when solid). Its edges are 0 top, 1 right, 2 bottom, 3 left; a contour point sits at an
# edge's midpoint. Each case lists its segments as (edge, edge, a solid corner beside the segment).
_TL, _TR, _BR, _BL = 0, 1, 2, 3
_CASES = {
    1: [(3, 2, _BL)], 2: [(2, 1, _BR)], 4: [(1, 0, _TR)], 8: [(0, 3, _TL)],
    14: [(3, 2, _TL)], 13: [(2, 1, _BL)], 11: [(1, 0, _TL)], 7: [(0, 3, _BR)],
    3: [(3, 1, _BL)], 12: [(3, 1, _TL)], 6: [(0, 2, _TR)], 9: [(0, 2, _TL)],
    # Saddles: the solid diagonal stays connected, the two empty corners are cut off.
    5: [(0, 3, _TR), (2, 1, _TR)], 10: [(0, 1, _TL), (3, 2, _TL)],
}
_EDGE_UV = np.array([[1, 0], [2, 1], [1, 2], [0, 1]], dtype=np.int64)  # half-cell units from TL
_CORNER_UV = np.array([[0, 0], [2, 0], [2, 2], [0, 2]], dtype=np.int64)


def _case_table():
    n = np.zeros(16, dtype=np.int64)
    tab = np.zeros((16, 2, 3), dtype=np.int64)
    for case, segs in _CASES.items():
        n[case] = len(segs)
        for k, seg in enumerate(segs):
            tab[case, k] = seg
    return n, tab


_N_SEG, _SEG = _case_table()


def _window(grid: np.ndarray, r0: int, r1: int, c0: int, c1: int) -> np.ndarray:
    """``grid[r0:r1, c0:c1]`` as int16, with EMPTY wherever the window leaves the grid."""
    rows, cols = grid.shape
    out = np.zeros((r1 - r0, c1 - c0), dtype=np.int16)
    a0, a1, b0, b1 = max(r0, 0), min(r1, rows), max(c0, 0), min(c1, cols)
    if a0 < a1 and b0 < b1:
        out[a0 - r0:a1 - r0, b0 - c0:b1 - c0] = grid[a0:a1, b0:b1]
    return out


def _runs(labels: np.ndarray):
    """Maximal runs of equal non-zero labels along axis 1: ``(line, start, stop)``."""
    n_lines, width = labels.shape
    padded = np.zeros((n_lines, width + 2), dtype=labels.dtype)
    padded[:, 1:-1] = labels
    inner = padded[:, 1:-1]
    nonzero = inner != 0
    starts = nonzero & (inner != padded[:, :-2])
    stops = nonzero & (inner != padded[:, 2:])
    # np.nonzero walks row-major, so the k-th start and the k-th stop belong to the same run.
    line, start = np.nonzero(starts)
    _, last = np.nonzero(stops)
    return line, start, last + 1


def _edge_labels(first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """0 when both or neither cell is solid, else the solid cell's material (+ _SIDE if second)."""
    solid1 = first != 0
    solid2 = second != 0
    lab = np.where(solid1 & ~solid2, first, 0)
    lab = np.where(solid2 & ~solid1, second + _SIDE, lab)
    return lab.astype(np.int16)


def _empty():
    z = np.zeros((0, 2))
    return z, z.copy(), np.zeros(0, np.uint8)


def cell_edges(grid: np.ndarray, r0: int, r1: int, c0: int, c1: int, cell: float):
    """Solid/empty cell edges owned by the chunk ``[r0, r1) × [c0, c1)``, merged into runs.

    The chunk owns the horizontal edges on its rows' top lines and the vertical edges on its
    columns' left lines, plus the grid's bottom / right border when it is the last chunk there.
    """
    rows, cols = grid.shape
    h1 = r1 + 1 if r1 == rows else r1
    v1 = c1 + 1 if c1 == cols else c1
    pad = _window(grid, r0 - 1, r1 + 1, c0 - 1, c1 + 1)
    a_parts, b_parts, m_parts = [], [], []
    # Horizontal edges: line i separates cell rows i-1 (above) and i (below).
    lab = _edge_labels(pad[0:h1 - r0, 1:c1 - c0 + 1], pad[1:h1 - r0 + 1, 1:c1 - c0 + 1])
    line, start, stop = _runs(lab)
    if line.size:
        y = (line + r0) * cell
        a_parts.append(np.column_stack([(start + c0) * cell, y]))
        b_parts.append(np.column_stack([(stop + c0) * cell, y]))
        m_parts.append(lab[line, start] % _SIDE)
    # Vertical edges: line j separates cell columns j-1 (left) and j (right); runs go down.
    lab = _edge_labels(pad[1:r1 - r0 + 1, 0:v1 - c0], pad[1:r1 - r0 + 1, 1:v1 - c0 + 1]).T.copy()
    line, start, stop = _runs(lab)
    if line.size:
        x = (line + c0) * cell
        a_parts.append(np.column_stack([x, (start + r0) * cell]))
        b_parts.append(np.column_stack([x, (stop + r0) * cell]))
        m_parts.append(lab[line, start] % _SIDE)
    if not a_parts:
        return _empty()
    return (np.concatenate(a_parts).astype(np.float64), np.concatenate(b_parts).astype(np.float64),
            np.concatenate(m_parts).astype(np.uint8))


def contour_pieces(grid: np.ndarray, r0: int, r1: int, c0: int, c1: int):
    """Unsimplified marching-squares segments owned by the chunk, in half-cell integer units.

    The chunk owns the squares whose top-left corner is a cell centre of rows ``[r0 - 1, r1 - 1)``
    and columns ``[c0 - 1, c1 - 1)`` (through the grid's last row / column for the last chunk).
    Returns ``(a, b, material)``: ``a, b`` int64 ``(m, 2)`` as ``(2·x/cell, 2·y/cell)``, oriented so
    the solid lies to the right of ``a → b`` on screen (y down), i.e. the outward normal is the
    direction turned a quarter anticlockwise on screen.
    """
    rows, cols = grid.shape
    i1 = r1 if r1 == rows else r1 - 1
    j1 = c1 if c1 == cols else c1 - 1
    i0, j0 = r0 - 1, c0 - 1
    mat = _window(grid, i0, i1 + 1, j0, j1 + 1)
    solid = (mat != 0).astype(np.int64)
    case = 8 * solid[:-1, :-1] + 4 * solid[:-1, 1:] + 2 * solid[1:, 1:] + solid[1:, :-1]
    n = _N_SEG[case]
    si, sj = np.nonzero(n)
    if si.size == 0:
        z = np.zeros((0, 2), np.int64)
        return z, z.copy(), np.zeros(0, np.uint8)
    c = case[si, sj]
    two = n[si, sj] == 2
    # Slot 0 of every square with a segment, slot 1 of the saddles.
    si = np.concatenate([si, si[two]])
    sj = np.concatenate([sj, sj[two]])
    seg = np.concatenate([_SEG[c, 0], _SEG[c[two], 1]])
    origin = np.column_stack([2 * (sj + j0) + 1, 2 * (si + i0) + 1])  # TL centre, half cells
    a = origin + _EDGE_UV[seg[:, 0]]
    b = origin + _EDGE_UV[seg[:, 1]]
    ref = origin + _CORNER_UV[seg[:, 2]]
    # Put the solid corner on the right of a → b (screen, y down): cross(b - a, ref - a) > 0.
    d = b - a
    e = ref - a
    flip = d[:, 0] * e[:, 1] - d[:, 1] * e[:, 0] < 0
    a2 = np.where(flip[:, None], b, a)
    b2 = np.where(flip[:, None], a, b)
    corner = _CORNER_UV[seg[:, 2]] // 2
    m = mat[si + corner[:, 1], sj + corner[:, 0]].astype(np.uint8)
    return a2, b2, m


def contour_pieces_loop(grid, r0, r1, c0, c1, n_seg, seg_table, edge_uv, corner_uv):
    """``contour_pieces`` as loops over the chunk's squares, for numba (the case tables passed
    in): the same segments in the same order (slot 0 of every square with a segment in row-major
    order, then slot 1 of the saddles), the same orientation and materials."""
    rows, cols = grid.shape
    i1 = r1 if r1 == rows else r1 - 1
    j1 = c1 if c1 == cols else c1 - 1
    i0, j0 = r0 - 1, c0 - 1
    h = i1 + 1 - i0
    w = j1 + 1 - j0
    mat = np.zeros((h, w), dtype=np.int16)
    for i in range(max(i0, 0), min(i1 + 1, rows)):
        for j in range(max(j0, 0), min(j1 + 1, cols)):
            mat[i - i0, j - j0] = grid[i, j]
    cases = np.empty((h - 1) * (w - 1), dtype=np.int64)
    total = 0
    for i in range(h - 1):
        for j in range(w - 1):
            c = (8 * (mat[i, j] != 0) + 4 * (mat[i, j + 1] != 0) + 2 * (mat[i + 1, j + 1] != 0)
                 + (mat[i + 1, j] != 0))
            cases[i * (w - 1) + j] = c
            total += n_seg[c]
    a2 = np.empty((total, 2), dtype=np.int64)
    b2 = np.empty((total, 2), dtype=np.int64)
    m = np.empty(total, dtype=np.uint8)
    t = 0
    for slot in range(2):
        for i in range(h - 1):
            for j in range(w - 1):
                c = cases[i * (w - 1) + j]
                if n_seg[c] <= slot:
                    continue
                ox = 2 * (j + j0) + 1
                oy = 2 * (i + i0) + 1
                e0 = seg_table[c, slot, 0]
                e1 = seg_table[c, slot, 1]
                k = seg_table[c, slot, 2]
                ax = ox + edge_uv[e0, 0]
                ay = oy + edge_uv[e0, 1]
                bx = ox + edge_uv[e1, 0]
                by = oy + edge_uv[e1, 1]
                # Put the solid corner on the right of a -> b (screen, y down).
                dx = bx - ax
                dy = by - ay
                ex = ox + corner_uv[k, 0] - ax
                ey = oy + corner_uv[k, 1] - ay
                if dx * ey - dy * ex < 0:
                    ax, ay, bx, by = bx, by, ax, ay
                a2[t, 0] = ax
                a2[t, 1] = ay
                b2[t, 0] = bx
                b2[t, 1] = by
                m[t] = mat[i + corner_uv[k, 1] // 2, j + corner_uv[k, 0] // 2]
                t += 1
    return a2, b2, m


def _chains(a: np.ndarray, b: np.ndarray, m: np.ndarray):
    """Link oriented segments head to tail into polylines of one material each.

    Returns ``(points, material)`` per polyline, points in half-cell units. Each contour point has
    at most one segment arriving and one leaving, so following "next" walks a polyline; a chain
    ends at the chunk's border or where the material changes, and a loop ends on its start.
    """
    width = int(max(a[:, 0].max(), b[:, 0].max())) + 2
    ka = (a[:, 1] * width + a[:, 0]).tolist()
    kb = (b[:, 1] * width + b[:, 0]).tolist()
    mats = m.tolist()
    leaving = {k: i for i, k in enumerate(ka)}
    arriving = {k: i for i, k in enumerate(kb)}
    used = [False] * len(ka)
    chains = []

    def walk(i):
        path = [ka[i]]
        mat = mats[i]
        while True:
            used[i] = True
            path.append(kb[i])
            j = leaving.get(kb[i])
            if j is None or used[j] or mats[j] != mat:
                return [(k % width, k // width) for k in path], mat
            i = j

    # Open chains first (nothing of the same material arrives at their start), then the loops.
    for i, k in enumerate(ka):
        j = arriving.get(k)
        if j is None or mats[j] != mats[i]:
            chains.append(walk(i))
    for i in range(len(ka)):
        if not used[i]:
            chains.append(walk(i))
    return chains


def smooth_contour(grid: np.ndarray, r0: int, r1: int, c0: int, c1: int, cell: float, tolerance: float,
                   pieces=None):
    """The chunk's marching-squares contour, simplified to within ``tolerance`` px.

    Segments are oriented like :func:`contour_pieces` (solid on the right of ``a → b``).
    ``pieces``: the compiled ``contour_pieces_loop`` to use instead of the numpy reference.
    """
    if pieces is not None:
        a, b, m = pieces(grid, r0, r1, c0, c1, _N_SEG, _SEG, _EDGE_UV, _CORNER_UV)
    else:
        a, b, m = contour_pieces(grid, r0, r1, c0, c1)
    if a.shape[0] == 0:
        return _empty()
    half = 0.5 * cell
    out_a, out_b, out_m = [], [], []
    tol = tolerance / half  # simplify in half-cell units
    for pts, mat in _chains(a, b, m):
        if len(pts) > 2:
            pts = [(p.x, p.y) for p in pymunk.autogeometry.simplify_curves(pts, tol)]
        out_a.extend(pts[:-1])
        out_b.extend(pts[1:])
        out_m.extend([mat] * (len(pts) - 1))
    return (np.asarray(out_a, dtype=np.float64) * half, np.asarray(out_b, dtype=np.float64) * half,
            np.asarray(out_m, dtype=np.uint8))
