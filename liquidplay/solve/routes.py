"""Routes through diggable ground: where a dig stroke from the fluid to a goal can go, and how far
fluid is from a goal along such routes.

The terrain grid (2 px cells in the shipped levels) is coarsened to square blocks of about
``BLOCK_PX`` px. A player can carve dirt and fluid flows through empty space, but rock, algae, hot
and cold cells stay; so:

- for **planning** a stroke, a block is *open* when it holds no such solid cell; blocks touching a
  closed block cost extra (a brush channel rubbing a wall is narrower), and climbing can cost
  extra (water runs down);
- for **distances** (the fitness's closest approach), a block counts as open when at most a
  quarter of it is solid, and a particle in a closed block takes the nearest open neighbour's
  distance — so fluid hugging a rock wall still reads a finite distance.

Both are Dijkstra searches over the 8-connected block graph, run backwards from a goal so one
search serves every start (a heap over a few thousand blocks: tens of milliseconds, cached per
goal and cost; never per particle or per frame). The solver
uses them to seed and extend strokes (:mod:`.genome`, :mod:`.operators`) and to measure how
close fluid came to each goal (:mod:`.fitness`).
"""

from __future__ import annotations

import heapq
import math

import numpy as np

__all__ = ["BLOCK_PX", "Routes", "simplify"]

BLOCK_PX = 8.0
"""Side of a planning block, px (rounded to a whole number of terrain cells)."""

AVOID_MARGIN = 24.0
"""How far (px) a route that avoids a box keeps from it (a brush radius and a little)."""

WALL_COST = 3.0
"""Extra cost factor of a step into a block next to a closed one (dimensionless)."""

_STEPS = [(-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1)]


def _solid_fraction(grid: np.ndarray, k: int) -> np.ndarray:
    """Fraction (0–1) of each k×k block's cells that are solid and not diggable."""
    from liquidplay.level import MATERIAL_CODE

    solid = (grid != MATERIAL_CODE["empty"]) & (grid != MATERIAL_CODE["dirt"])
    rows, cols = solid.shape
    br, bc = -(-rows // k), -(-cols // k)
    pad = np.ones((br * k, bc * k), dtype=bool)  # outside the world is solid
    pad[:rows, :cols] = solid
    return pad.reshape(br, k, bc, k).mean(axis=(1, 3))


def _dijkstra(open_: np.ndarray, goals: np.ndarray, step_cost: np.ndarray, block: float,
              uphill: float) -> tuple[np.ndarray, np.ndarray]:
    """Cheapest cost from every open block *to* the ``goals`` blocks (flat indices), and each
    block's next block on that route (−1: a goal or unreached). A step from block u to a
    neighbour v costs its length (px) × ``step_cost[v]`` + ``uphill`` × the height climbed (px);
    the search runs backwards from the goals, so one search serves every start."""
    br, bc = open_.shape
    dist = np.full(br * bc, np.inf)
    nxt = np.full(br * bc, -1, dtype=np.int64)
    flat_open = open_.ravel()
    cost = step_cost.ravel()
    heap = []
    for s in goals:
        if flat_open[s] and dist[s] > 0:
            dist[s] = 0.0
            heap.append((0.0, int(s)))
    heapq.heapify(heap)
    # Backwards: from v we reach u = v + (dr, dc); the forward step u -> v climbs when dr > 0.
    steps = [(dr, dc, block * math.hypot(dr, dc), uphill * block * max(0, dr)) for dr, dc in _STEPS]
    while heap:
        d, v = heapq.heappop(heap)
        if d > dist[v]:
            continue
        r, c = divmod(v, bc)
        into = cost[v]
        for dr, dc, length, climb in steps:
            rr, cc = r + dr, c + dc
            if 0 <= rr < br and 0 <= cc < bc:
                u = rr * bc + cc
                if flat_open[u]:
                    nd = d + length * into + climb
                    if nd < dist[u]:
                        dist[u] = nd
                        nxt[u] = v
                        heapq.heappush(heap, (nd, u))
    return dist, nxt


def simplify(points: np.ndarray, tolerance: float) -> np.ndarray:
    """Ramer–Douglas–Peucker: the polyline ``points`` (n, 2) with every point dropped whose removal
    moves the line by at most ``tolerance`` px (ends kept)."""
    if len(points) <= 2:
        return points
    keep = np.zeros(len(points), dtype=bool)
    keep[[0, -1]] = True
    stack = [(0, len(points) - 1)]
    while stack:
        i, j = stack.pop()
        if j <= i + 1:
            continue
        a, b = points[i], points[j]
        ab = b - a
        n = math.hypot(*ab)
        seg = points[i + 1:j] - a
        d = np.abs(ab[0] * seg[:, 1] - ab[1] * seg[:, 0]) / n if n > 0 else np.hypot(*seg.T)
        k = int(np.argmax(d))
        if d[k] > tolerance:
            keep[i + 1 + k] = True
            stack += [(i, i + 1 + k), (i + 1 + k, j)]
    return points[keep]


class Routes:
    """The block graph of one level's terrain, with cached searches (see the module docstring)."""

    def __init__(self, grid: np.ndarray, cell: float, block_px: float = BLOCK_PX, avoid=(),
                 avoid_margin: float = AVOID_MARGIN) -> None:
        """``avoid``: boxes (px) that routes asked to keep away keep ``avoid_margin`` px from."""
        self.k = max(1, int(round(block_px / cell)))
        self.block = self.k * float(cell)
        solid = _solid_fraction(np.asarray(grid), self.k)
        self.shape = solid.shape
        self.plan_open = solid == 0.0
        near_wall = np.zeros_like(self.plan_open)
        closed = ~self.plan_open
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                near_wall |= np.roll(np.roll(closed, dr, axis=0), dc, axis=1)
        self.plan_cost = np.where(near_wall, WALL_COST, 1.0)
        self.plan_clear = self.plan_open.copy()
        for x0, y0, x1, y1 in avoid:
            m = avoid_margin
            self.plan_clear &= ~self._box_mask((x0 - m, y0 - m, x1 + m, y1 + m))
        self.dist_open = solid <= 0.25
        self._plans: dict = {}
        self._fields: dict = {}

    # -- blocks -------------------------------------------------------------------------------
    def blocks_of(self, positions) -> np.ndarray:
        """Flat block index of each position (n, 2) px, clipped into the world."""
        p = np.asarray(positions, dtype=float).reshape(-1, 2)
        br, bc = self.shape
        r = np.clip((p[:, 1] // self.block).astype(np.int64), 0, br - 1)
        c = np.clip((p[:, 0] // self.block).astype(np.int64), 0, bc - 1)
        return r * bc + c

    def _box_mask(self, box) -> np.ndarray:
        """Blocks whose centres lie in ``box`` (x0, y0, x1, y1) px."""
        x0, y0, x1, y1 = box
        br, bc = self.shape
        cy = (np.arange(br) + 0.5) * self.block
        cx = (np.arange(bc) + 0.5) * self.block
        return ((cy >= y0) & (cy <= y1))[:, None] & ((cx >= x0) & (cx <= x1))[None, :]

    def blocks_in(self, box, open_: np.ndarray) -> np.ndarray:
        """Open blocks whose centres lie in ``box`` (x0, y0, x1, y1) px; if none, the open block
        nearest the box's centre."""
        x0, y0, x1, y1 = box
        br, bc = self.shape
        cy = (np.arange(br) + 0.5) * self.block
        cx = (np.arange(bc) + 0.5) * self.block
        flat = np.flatnonzero(self._box_mask(box) & open_)
        if len(flat):
            return flat
        rows, cols = np.nonzero(open_)
        if len(rows) == 0:
            return np.zeros(0, dtype=np.int64)
        d = np.hypot(cx[cols] - (x0 + x1) / 2, cy[rows] - (y0 + y1) / 2)
        k = int(np.argmin(d))
        return np.array([rows[k] * bc + cols[k]])

    def centre(self, flat: int) -> tuple[float, float]:
        r, c = divmod(int(flat), self.shape[1])
        return ((c + 0.5) * self.block, (r + 0.5) * self.block)

    # -- planning -----------------------------------------------------------------------------
    def toward(self, goal_box, uphill: float, avoid: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Costs to ``goal_box`` and next blocks of the cheapest routes from every block (cached
        per goal, climbing cost and avoidance)."""
        key = (tuple(map(float, goal_box)), float(uphill), bool(avoid))
        if key not in self._plans:
            open_ = self.plan_clear if avoid else self.plan_open
            goals = self.blocks_in(goal_box, open_)
            self._plans[key] = _dijkstra(open_, goals, self.plan_cost, self.block, uphill)
        return self._plans[key]

    def route(self, start_box, goal_box, uphill: float = 0.0, avoid: bool = False) -> np.ndarray | None:
        """Block centres (m, 2) px of the cheapest route from ``start_box`` to ``goal_box``
        (keeping away from the ``avoid`` boxes if asked), or None when no open route joins them.
        It starts from the start box's block nearest the goal (a stroke need not cross the pool
        it starts from)."""
        dist, nxt = self.toward(goal_box, uphill, avoid)
        starts = self.blocks_in(start_box, self.plan_clear if avoid else self.plan_open)
        if len(starts) == 0:
            return None
        here = int(starts[np.argmin(dist[starts])])
        if not np.isfinite(dist[here]):
            return None
        path = [here]
        while nxt[path[-1]] >= 0:
            path.append(int(nxt[path[-1]]))
        return np.array([self.centre(b) for b in path])

    # -- distances ----------------------------------------------------------------------------
    def field(self, box) -> np.ndarray:
        """Distance (px) from every block to ``box`` along open ground (flat, cached); closed
        blocks take their nearest open neighbour's distance plus one step; inf: unreachable."""
        key = tuple(map(float, box))
        if key not in self._fields:
            goals = self.blocks_in(box, self.dist_open)
            dist, _ = _dijkstra(self.dist_open, goals, np.ones(self.shape), self.block, 0.0)
            grid = dist.reshape(self.shape)
            best = grid.copy()
            pad = np.pad(grid, 1, constant_values=np.inf)
            for dr in (0, 1, 2):
                for dc in (0, 1, 2):
                    best = np.minimum(best, pad[dr:dr + self.shape[0], dc:dc + self.shape[1]] + self.block)
            self._fields[key] = np.where(self.dist_open, grid, best).ravel()
        return self._fields[key]

    def distance(self, positions, box) -> float:
        """Smallest distance (px) to ``box`` along open ground of any of ``positions``."""
        if len(positions) == 0:
            return math.inf
        return float(self.field(box)[self.blocks_of(positions)].min())
