"""What a flock knows of the water: a fluid's particles binned on a grid of cells ``h`` wide.

:class:`FluidGrid` counts particles and sums their velocities per cell once per step; agents
then read, at any points, the interpolated count (wet where it reaches ``FlockDef.wet_count``),
its gradient (the way to the water) and the mean fluid velocity (the current that carries fish).
Any object with ``positions`` (n, 2) px, ``velocities`` (n, 2) px/s, ``count`` and ``h`` (px) is
a fluid here, so tests can stand in a static pool.
"""

from __future__ import annotations

import numpy as np

__all__ = ["FluidGrid"]


class FluidGrid:
    """Particle count and mean velocity of a duck-typed fluid on cells ``h`` wide."""

    def __init__(self, fluid):
        n = int(fluid.count)
        pos = np.asarray(fluid.positions, dtype=float)[:n]
        vel = np.asarray(fluid.velocities, dtype=float)[:n]
        self.h = float(fluid.h)
        self.empty = n == 0
        if self.empty:
            return
        h = self.h
        # One spare cell round the water so that interpolation falls to zero at the edge.
        self.x0 = float(pos[:, 0].min()) - 2.0 * h
        self.y0 = float(pos[:, 1].min()) - 2.0 * h
        self.nx = int((pos[:, 0].max() - self.x0) / h) + 3
        self.ny = int((pos[:, 1].max() - self.y0) / h) + 3
        cx = ((pos[:, 0] - self.x0) / h).astype(np.intp)
        cy = ((pos[:, 1] - self.y0) / h).astype(np.intp)
        cell = cy * self.nx + cx
        size = self.nx * self.ny
        self.count = np.bincount(cell, minlength=size).astype(float)
        self.sum_vx = np.bincount(cell, weights=vel[:, 0], minlength=size)
        self.sum_vy = np.bincount(cell, weights=vel[:, 1], minlength=size)

    def sample(self, x: np.ndarray, y: np.ndarray, velocity: bool = True):
        """Interpolated count, its gradient (per px) and (if asked) the mean velocity at points;
        zeros outside the grid."""
        n = len(x)
        if self.empty or n == 0:
            z = np.zeros(n)
            return z, z, z, z, z
        # Most agents are usually far from the water: interpolate only those over the grid.
        x1 = self.x0 + self.nx * self.h
        y1 = self.y0 + self.ny * self.h
        over = np.flatnonzero((x >= self.x0) & (x < x1) & (y >= self.y0) & (y < y1))
        if len(over) < n:
            outs = [np.zeros(n) for _ in range(5)]
            if len(over):
                for out, part in zip(outs, self._sample(x[over], y[over], velocity)):
                    out[over] = part
            return tuple(outs)
        return self._sample(x, y, velocity)

    def _sample(self, x: np.ndarray, y: np.ndarray, velocity: bool):
        h = self.h
        # Cell-centred nodes: node (i, j) sits at x0 + (i + ½) h.
        fx = (x - self.x0) / h - 0.5
        fy = (y - self.y0) / h - 0.5
        ix = np.floor(fx)
        iy = np.floor(fy)
        tx = fx - ix
        ty = fy - iy
        ix = ix.astype(np.intp)
        iy = iy.astype(np.intp)
        inside = (ix >= 0) & (iy >= 0) & (ix < self.nx - 1) & (iy < self.ny - 1)
        ix = np.where(inside, ix, 0)
        iy = np.where(inside, iy, 0)
        c00 = iy * self.nx + ix
        c10 = c00 + 1
        c01 = c00 + self.nx
        c11 = c01 + 1
        w00 = (1 - tx) * (1 - ty) * inside
        w10 = tx * (1 - ty) * inside
        w01 = (1 - tx) * ty * inside
        w11 = tx * ty * inside

        def interp(g):
            return g[c00] * w00 + g[c10] * w10 + g[c01] * w01 + g[c11] * w11

        g = self.count
        count = interp(g)
        gx = ((g[c10] - g[c00]) * (1 - ty) + (g[c11] - g[c01]) * ty) * inside / h
        gy = ((g[c01] - g[c00]) * (1 - tx) + (g[c11] - g[c10]) * tx) * inside / h
        if not velocity:
            z = np.zeros(len(x))
            return count, gx, gy, z, z
        inv = np.where(count > 1e-9, 1.0 / np.maximum(count, 1e-9), 0.0)
        return count, gx, gy, interp(self.sum_vx) * inv, interp(self.sum_vy) * inv

    def wet_cells(self, wet_count: float, limit: int = 4096) -> np.ndarray:
        """Centres (k, 2) of cells holding at least ``wet_count`` particles (subsampled)."""
        if self.empty:
            return np.zeros((0, 2))
        cells = np.flatnonzero(self.count >= wet_count)
        if len(cells) > limit:
            cells = cells[:: -(-len(cells) // limit)]
        out = np.empty((len(cells), 2))
        out[:, 0] = self.x0 + (cells % self.nx + 0.5) * self.h
        out[:, 1] = self.y0 + (cells // self.nx + 0.5) * self.h
        return out
