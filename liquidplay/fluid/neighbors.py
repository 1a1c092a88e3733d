"""Vectorised neighbour search: all unique pairs closer than a radius, in pure numpy.

Particles are binned into cells ``radius/2`` wide and ``radius`` tall, keyed in row-major order
and sorted by key. Two points closer than ``radius`` are then at most 2 columns and 1 row apart,
so every pair is found exactly once from two contiguous ranges of the sorted array:

* the rest of the particle's own row, columns c … c+2, after the particle itself;
* the next row, columns c−2 … c+2.

Each range is capped at ``MAX_CANDIDATES`` points (``cap_ranges``), so the search holds at most
``2 · MAX_CANDIDATES`` candidates per particle however densely the points are packed: a start
with thousands of particles on one spot degrades (each sees only its nearest run of neighbours
in cell order) instead of allocating memory quadratic in the count. Water near rest density
never reaches the cap (about 6 and 10 candidates per range at the default smoothing ratio 2,
about 24 and 40 at the largest, 4).

No Python loop runs per particle or per cell. Callers that keep their arrays in the returned cell
order (the fluid does, re-sorting at each rebuild) get cache-friendly gathers, and the sort runs on
nearly sorted keys.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from liquidplay.fluid.scratch import FRESH

__all__ = ["CellIndex", "MAX_CANDIDATES", "cell_keys", "cell_keys_loop", "cell_order", "candidate_ranges",
           "cap_ranges", "ranges_from_keys", "pairs_sorted", "find_pairs", "keyed_copy_loop"]

MAX_CANDIDATES = 64
"""Most candidates a point takes from each of its two ranges (see the module docstring)."""

_CHUNK = 1 << 15
"""Candidates the numpy search tests per block (about 1 MB of temporaries). Small blocks reuse the
same memory block after block and stay in cache; blocks of 2M candidates made every search
page-fault its temporaries in afresh (about 1.5× slower at 10k particles)."""


def cell_keys(x: np.ndarray, y: np.ndarray, radius: float, backend=None) -> tuple[np.ndarray, int]:
    """Row-major cell key of each point (cells radius/2 wide, radius tall) and the row width.
    ``backend``: a fluid backend whose compiled twin (``cell_keys_loop``) computes them, if any."""
    if radius <= 0 or not np.isfinite(radius):
        raise ValueError(f"neighbour radius must be a positive finite number, got {radius!r}")
    inv_w = 2.0 / radius
    inv_h = 1.0 / radius
    loop = backend.kernel(cell_keys_loop) if backend is not None and len(x) else None
    if loop is not None:
        return loop(x, y, inv_w, inv_h)
    cx = ((x - x.min()) * inv_w).astype(np.intp)
    cy = ((y - y.min()) * inv_h).astype(np.intp)
    # Two spare columns on the right so that c + 2 never wraps into the next row.
    ncols = int(cx.max()) + 3
    return cy * ncols + cx, ncols


@dataclass(frozen=True)
class CellIndex:
    """Points in row-major cell order, with the grid that ordered them: lets a query find every
    point inside a box by scanning a few contiguous key ranges, without touching the others.

    The points may have moved since they were keyed (the fluid's density iterations move them a
    little); a query widens its box by the largest such move, so it stays exact.
    """

    keys: np.ndarray
    """(n,) intp sorted cell keys, from ``cell_keys`` of ``keyed``."""
    ncols: int
    """Row width of the key grid (``cell_keys``' second result)."""
    origin: complex
    """Grid origin (the keyed points' minimal x and y), Space units."""
    radius: float
    """The radius ``cell_keys`` was given: cells are radius/2 wide and radius tall, Space units."""
    keyed: np.ndarray
    """(n,) complex positions the keys were computed from (a copy: later moves do not alter it)."""

    @classmethod
    def of_sorted(cls, z: np.ndarray, keys: np.ndarray, ncols: int, radius: float, backend=None) -> "CellIndex":
        """The index of points ``z`` (complex, already in cell order) and their sorted ``keys``.
        ``backend``: a fluid backend whose compiled twin (``keyed_copy_loop``) takes the copy and
        the origin in one pass."""
        loop = backend.kernel(keyed_copy_loop) if backend is not None and len(z) else None
        if loop is not None:
            keyed, x0, y0 = loop(z)
            return cls(keys, int(ncols), complex(x0, y0), float(radius), keyed)
        origin = complex(float(z.real.min()), float(z.imag.min())) if len(z) else 0j
        return cls(keys, int(ncols), origin, float(radius), z.copy())


def cell_order(x: np.ndarray, y: np.ndarray, radius: float) -> np.ndarray:
    """Permutation that sorts points into row-major cell order for ``pairs_sorted``."""
    if len(x) == 0:
        return np.zeros(0, dtype=np.intp)
    keys, _ = cell_keys(x, y, radius)
    return np.argsort(keys, kind="stable")


def candidate_ranges(x: np.ndarray, y: np.ndarray, radius: float):
    """For points in cell order: the two candidate index ranges of each point.

    Returns ``(own_end, lo, hi)``: point ``k`` may pair with ``k+1 … own_end[k]−1`` (its own row)
    and ``lo[k] … hi[k]−1`` (the next row). Raises ValueError if the points are not sorted.
    """
    keys, ncols = cell_keys(x, y, radius)
    if np.any(keys[1:] < keys[:-1]):
        raise ValueError("pairs_sorted needs points in cell order (see cell_order)")
    return cap_ranges(*ranges_from_keys(keys, ncols))


def cap_ranges(own_end: np.ndarray, lo: np.ndarray, hi: np.ndarray):
    """The candidate ranges cut to ``MAX_CANDIDATES`` points each (in place; returns them)."""
    n = len(own_end)
    np.minimum(own_end, np.arange(MAX_CANDIDATES + 1, n + MAX_CANDIDATES + 1, dtype=np.intp), out=own_end)
    np.minimum(hi, lo + MAX_CANDIDATES, out=hi)
    return own_end, lo, hi


def ranges_from_keys(keys: np.ndarray, ncols: int):
    """``candidate_ranges`` from already sorted cell keys (saves recomputing them).

    Where the grid has at most 8 cells per point, a table of where each cell's run starts gives
    the three bounds by lookups (as the compiled twin does); a sparser grid (points spread far
    apart) is searched with ``np.searchsorted``. Both give the same ranges.
    """
    n = len(keys)
    col = keys % ncols
    next_row = keys - col + ncols
    cells = int(keys[-1]) + ncols + 4 if n else 0
    if n and cells <= 8 * n + 1024:
        start = np.zeros(cells + 1, dtype=np.intp)
        np.cumsum(np.bincount(keys, minlength=cells), out=start[1:])
        return (start.take(keys + 3), start.take(next_row + np.maximum(col - 2, 0)),
                start.take(next_row + col + 3))
    own_end = np.searchsorted(keys, keys + 2, side="right")
    lo = np.searchsorted(keys, next_row + np.maximum(col - 2, 0), side="left")
    hi = np.searchsorted(keys, next_row + col + 2, side="right")
    return own_end, lo, hi


def pairs_sorted(x: np.ndarray, y: np.ndarray, radius: float, keys: np.ndarray | None = None,
                 ncols: int | None = None, work=FRESH) -> tuple[np.ndarray, np.ndarray]:
    """Unique pairs ``(i, j)``, ``i < j``, with distance < ``radius``, for points in cell order.

    The points must already be sorted by ``cell_order`` (computed with the same radius on the
    same positions); unsorted input raises ValueError. ``keys``/``ncols``: the sorted cell keys
    of that sort (``cell_keys``), if the caller has them. Returns two intp arrays of equal
    length: the pairs of every point's own row, by (i, j), then those of the next row, by (i, j).
    ``work``: a ``scratch.Scratch`` for the search's temporaries and its two results (which are
    then views of its arrays, valid until its next search), or fresh arrays.
    """
    n = len(x)
    if n < 2:
        empty = np.zeros(0, dtype=np.intp)
        return empty, empty
    if keys is None:
        keys, ncols = cell_keys(x, y, radius)
        if np.any(keys[1:] < keys[:-1]):
            raise ValueError("pairs_sorted needs points in cell order (see cell_order)")
    own_end, lo, hi = cap_ranges(*ranges_from_keys(keys, ncols))
    x = np.ascontiguousarray(x, dtype=float)
    y = np.ascontiguousarray(y, dtype=float)
    # Padded so that every candidate a table may hold (up to MAX_CANDIDATES past a point, or past
    # the start of its range) lies inside the arrays; the padding lies past every point's count.
    pad = MAX_CANDIDATES + 1
    xp = np.concatenate((x, np.zeros(pad)))
    yp = np.concatenate((y, np.zeros(pad)))
    first = np.arange(1, n + 1, dtype=np.intp)
    own_count = own_end - first
    next_count = hi - lo
    # Every pair found is one of the candidates: the results are written straight into arrays
    # that could hold them all (views of ``work``'s, or trimmed copies for fresh arrays).
    most = int(own_count.sum()) + int(next_count.sum())
    out_i = work("pairs_i", most, np.intp)
    out_j = work("pairs_j", most, np.intp)
    m = _pairs_in_band(x, y, xp, yp, first, own_count, radius, work, out_i, out_j, 0, following=True)
    m = _pairs_in_band(x, y, xp, yp, lo, next_count, radius, work, out_i, out_j, m)
    if work is FRESH:
        return out_i[:m].copy(), out_j[:m].copy()
    return out_i[:m], out_j[:m]


_OFFSETS = np.arange(MAX_CANDIDATES + 1, dtype=np.intp)[:, None]
"""d of a table's row d, as a column (``_pairs_in_band``'s index table)."""


def _pairs_in_band(x: np.ndarray, y: np.ndarray, xp: np.ndarray, yp: np.ndarray, first: np.ndarray,
                   count: np.ndarray, radius: float, work, out_i: np.ndarray, out_j: np.ndarray, m: int,
                   following: bool = False) -> int:
    """Writes into ``out_i``/``out_j`` from position ``m`` on the pairs (k, first[k] + d),
    0 ≤ d < count[k], closer than ``radius``, by (k, d); returns the position after the last.
    ``xp``/``yp``: the coordinates padded by ``MAX_CANDIDATES + 1``.

    Candidates are laid out as a (width, points) table: row d holds
    every point's d-th candidate, so each arithmetic step is one long vectorised pass without index
    arrays per candidate (building those with ``np.repeat`` cost more than the distance test
    itself). Points go in blocks of about ``_CHUNK`` table cells, which bounds the temporaries;
    each block's table is as wide as its own largest count (a few crowded points elsewhere do
    not widen it: a fifth fewer cells to test in a dam break). The tables live in ``work``
    (``scratch``), the same memory block after block and search after search. ``following``:
    first[k] = k + 1 (the rest of a point's own row), so row d of the table is the points
    shifted by d + 1, a strided view of the coordinates read without a gather.
    """
    n = len(x)
    width = int(count.max()) if n else 0
    if width <= 0:
        return m
    if following:
        # shifted_x[d, k] = xp[k + d]: the candidates of the own row without an index table.
        step = xp.strides[0]
        shifted_x = np.lib.stride_tricks.as_strided(xp, (width, n + 1), (step, step), writeable=False)
        shifted_y = np.lib.stride_tricks.as_strided(yp, (width, n + 1), (step, step), writeable=False)
    r2max = radius * radius
    block = max(1, _CHUNK // width)
    starts = np.arange(0, n, block)
    widths = np.maximum.reduceat(count, starts).tolist()
    end = first + count  # one past each point's last candidate
    for a, w in zip(starts.tolist(), widths):
        if w <= 0:
            continue
        b = min(n, a + block)
        size = w * (b - a)
        dx = work("band_dx", size).reshape(w, b - a)
        dy = work("band_dy", size).reshape(w, b - a)
        if following:
            np.subtract(shifted_x[:w, a + 1:b + 1], x[a:b], out=dx)
            np.subtract(shifted_y[:w, a + 1:b + 1], y[a:b], out=dy)
        else:
            q = np.add(first[a:b], _OFFSETS[:w], out=work("band_q", size, np.intp).reshape(w, b - a))
            np.take(xp, q, out=dx, mode="clip")
            dx -= x[a:b]
            np.take(yp, q, out=dy, mode="clip")
            dy -= y[a:b]
        dx *= dx
        dy *= dy
        dx += dy
        keep = np.less(dx, r2max, out=work("band_keep", size, np.bool_).reshape(w, b - a))
        # flat = k·w + d over the block's points k (from a) and their candidates d; the
        # candidate's index first[a + k] + d is flat + base[k].
        flat = np.flatnonzero(keep.T)
        k = np.floor_divide(flat, w)
        base = np.arange(0, -w * (b - a), -w, dtype=np.intp)
        base += first[a:b]
        j = np.add(flat, base.take(k), out=flat)
        k += a
        # The table's cells past a point's count (its block is as wide as its widest point) are
        # dropped among the close ones only: a test per pair found, not a mask over every cell.
        inside = np.less(j, end.take(k))
        if not inside.all():
            kept = np.flatnonzero(inside)
            k, j = k.take(kept), j.take(kept)
        found = len(k)
        out_i[m:m + found] = k
        out_j[m:m + found] = j
        m += found
    return m


def find_pairs(points: np.ndarray, radius: float, backend=None) -> tuple[np.ndarray, np.ndarray]:
    """Unique pairs ``(i, j)``, ``i < j``, of rows of ``points`` (n, 2) closer than ``radius``.

    Indices refer to the caller's order. Coincident points are pairs (distance 0 < radius).
    ``backend``: a fluid backend whose ``pairs`` runs the search (the compiled one is faster);
    by default the numpy ``pairs_sorted``.
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"points must have shape (n, 2), got {pts.shape}")
    x = np.ascontiguousarray(pts[:, 0])
    y = np.ascontiguousarray(pts[:, 1])
    if len(x) < 2:
        empty = np.zeros(0, dtype=np.intp)
        return empty, empty
    keys, ncols = cell_keys(x, y, radius, backend)
    order = np.argsort(keys, kind="stable")
    if backend is None:
        i, j = pairs_sorted(x[order], y[order], radius)
    else:
        i, j = backend.pairs((x + 1j * y).take(order), radius, keys.take(order), ncols)
    a, b = order.take(i), order.take(j)
    return np.minimum(a, b), np.maximum(a, b)

# -- compiled twins (numba, the ``fast`` extra; compiled lazily by ``backend.compiled_loop``) ----


def ranges_from_keys_loop(keys, ncols):
    """The compiled twin of ``ranges_from_keys``: a dense table of where each cell's run starts (three
    branch-free lookups per particle), or by a linear merge when the grid is too sparse for a
    table (more than 8 cells per particle)."""
    n = keys.shape[0]
    own_end = np.empty(n, dtype=np.intp)
    lo = np.empty(n, dtype=np.intp)
    hi = np.empty(n, dtype=np.intp)
    if n == 0:
        return own_end, lo, hi
    # The lookups reach two columns right and one row down: keys up to last + ncols + 3.
    cells = keys[n - 1] + ncols + 4
    if cells <= 8 * n + 1024:
        start = np.empty(cells + 1, dtype=np.intp)
        k = 0
        for cell in range(cells + 1):
            while k < n and keys[k] < cell:
                k += 1
            start[cell] = k
        for k in range(n):
            key = keys[k]
            col = key % ncols
            row_next = key - col + ncols
            own_end[k] = max(start[key + 3], k + 1)
            lo[k] = start[row_next + max(col - 2, 0)]
            hi[k] = start[row_next + col + 3]
        return own_end, lo, hi
    a = 0
    b = 0
    c = 0
    for k in range(n):
        key = keys[k]
        col = key % ncols
        t_own = key + 2
        t_lo = key - col + ncols + max(col - 2, 0)
        t_hi = key - col + ncols + col + 2
        if a < k + 1:
            a = k + 1
        while a < n and keys[a] <= t_own:
            a += 1
        while b < n and keys[b] < t_lo:
            b += 1
        if c < b:
            c = b
        while c < n and keys[c] <= t_hi:
            c += 1
        own_end[k] = a
        lo[k] = b
        hi[k] = c
    return own_end, lo, hi


def pairs_from_ranges_loop(x, y, own_end, lo, hi, radius, cap, pi, pj):
    """The compiled twin of ``pairs_sorted``: unique pairs closer than ``radius`` from the candidate
    ranges of ``ranges_from_keys_loop``, each cut to ``cap`` points (``cap_ranges``' rule), in the
    same order. The pairs are written into ``pi`` and ``pj`` (the caller's work arrays, reused
    from search to search: fresh arrays of every candidate were page-faulted in afresh at each
    search, half its time), which must hold every candidate; returns the pair count m (the pairs
    are ``pi[:m]``, ``pj[:m]``), or −(the candidate count) without writing when they are shorter."""
    n = x.shape[0]
    total = 0
    for k in range(n):
        total += min(own_end[k], k + 1 + cap) - k - 1 + min(hi[k], lo[k] + cap) - lo[k]
    if total > pi.shape[0] or total > pj.shape[0]:
        return -total
    r2max = radius * radius
    m = 0
    for k in range(n):
        xk = x[k]
        yk = y[k]
        # Branch-free compaction: write every candidate, keep it by advancing m. In moving water
        # the distance test is a coin flip the branch predictor cannot learn.
        for q in range(k + 1, min(own_end[k], k + 1 + cap)):
            dx = xk - x[q]
            dy = yk - y[q]
            pi[m] = k
            pj[m] = q
            m += dx * dx + dy * dy < r2max
        start = lo[k]
        for q in range(start, min(hi[k], start + cap)):
            dx = xk - x[q]
            dy = yk - y[q]
            pi[m] = k
            pj[m] = q
            m += dx * dx + dy * dy < r2max
    return m


def cell_keys_loop(x, y, inv_w, inv_h):
    """The compiled twin of ``cell_keys`` (same arithmetic: the keys and the row width), without
    its eight temporaries; for at least one point."""
    n = x.shape[0]
    x0 = x[0]
    y0 = y[0]
    for k in range(1, n):
        x0 = min(x0, x[k])
        y0 = min(y0, y[k])
    cx = np.empty(n, dtype=np.intp)
    keys = np.empty(n, dtype=np.intp)
    widest = 0
    for k in range(n):
        c = int((x[k] - x0) * inv_w)
        cx[k] = c
        widest = max(widest, c)
    ncols = widest + 3
    for k in range(n):
        keys[k] = int((y[k] - y0) * inv_h) * ncols + cx[k]
    return keys, ncols


def keyed_copy_loop(z):
    """The compiled twin of ``CellIndex.of_sorted``'s copy of ``z`` and its smallest x and y (the
    index's origin), in one pass instead of three; for at least one point."""
    n = z.shape[0]
    keyed = np.empty(n, dtype=np.complex128)
    x0 = z[0].real
    y0 = z[0].imag
    for k in range(n):
        p = z[k]
        keyed[k] = p
        x0 = min(x0, p.real)
        y0 = min(y0, p.imag)
    return keyed, x0, y0
