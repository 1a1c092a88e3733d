"""Reynolds steering on x/y component arrays: seek, batched rows with arrival, truncation, and
the prioritised allocation of a force budget.

Reynolds, "Steering Behaviors For Autonomous Characters" (GDC 1999): a behaviour asks for
``desired velocity − velocity`` (px/s) truncated to a limit, used as an acceleration (px/s²).
Reynolds 1987's *prioritized acceleration allocation* serves the requests in order of urgency
from one budget (``FlockDef.max_force``). Pure functions over arrays; the Flock orchestrates.
"""

from __future__ import annotations

import numpy as np

__all__ = ["SEEK_ALL", "allocate", "seek", "steer_rows", "truncate"]


def truncate(x: np.ndarray, y: np.ndarray, limit: float):
    """The vectors (x, y) shortened to at most ``limit``."""
    m2 = x * x + y * y
    scale = np.where(m2 > limit * limit, limit / np.sqrt(np.maximum(m2, 1e-300)), 1.0)
    return x * scale, y * scale


def seek(dx, dy, vx, vy, speed: float, limit: float):
    """Steering toward direction (dx, dy) at ``speed``: truncate(desired − v, limit)."""
    m = np.sqrt(dx * dx + dy * dy)
    inv = np.where(m > 1e-12, speed / np.maximum(m, 1e-12), 0.0)
    sx = dx * inv - vx
    sy = dy * inv - vy
    sx = np.where(m > 1e-12, sx, 0.0)
    sy = np.where(m > 1e-12, sy, 0.0)
    return truncate(sx, sy, limit)


def steer_rows(dx, dy, vx, vy, speed: float, limit: float, inv_radius):
    """Batched Reynolds steering for rows (k, n) of desired directions.

    Row r wants to move along (dx, dy) at ``speed`` (px/s), slowing linearly within
    ``1/inv_radius[r]`` px of the target (arrival; a huge ``inv_radius`` never slows). Returns
    ``truncate(desired − v, limit)`` per row; rows with no direction give zero steering.
    """
    m = np.sqrt(dx * dx + dy * dy)
    ok = m > 1e-12
    f = np.where(ok, speed * np.minimum(m * inv_radius, 1.0) / np.maximum(m, 1e-12), 0.0)
    sx = dx * f - vx * ok
    sy = dy * f - vy * ok
    m2 = sx * sx + sy * sy
    scale = np.minimum(1.0, limit / np.sqrt(np.maximum(m2, 1e-300)))
    return sx * scale, sy * scale


SEEK_ALL = 1e30
"""Inverse arrival radius that means "always full speed" in :func:`steer_rows`."""


def allocate(requests, max_force: float, n: int | None = None):
    """Prioritised allocation of the ``max_force`` budget (Reynolds 1987): request k gets what
    requests 0…k−1 left of it, all at once via a running sum down the rows. ``requests`` is a
    list of (ax, ay) arrays, one value per agent, most urgent first; returns the summed (ax, ay).
    The list may be empty (every rule switched off asks for nothing): then ``n``, the number of
    agents, gives the length of the zero accelerations returned."""
    if not requests:
        return np.zeros(n), np.zeros(n)
    rx = np.array([r[0] for r in requests])
    ry = np.array([r[1] for r in requests])
    m = np.sqrt(rx * rx + ry * ry)
    before = np.cumsum(m, axis=0) - m
    take = np.clip(max_force - before, 0.0, m)
    f = np.where(m > 1e-12, take / np.maximum(m, 1e-12), 0.0)
    return (rx * f).sum(axis=0), (ry * f).sum(axis=0)
