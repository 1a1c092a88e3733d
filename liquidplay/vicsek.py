"""The Vicsek model (Vicsek et al., PRL 75:1226, 1995): self-propelled particles at constant
speed that align with their neighbours up to a noise η, in a periodic box.

θᵢ ← arg Σ_{|rᵢⱼ|<r} e^{iθⱼ} + η·U(−½, ½); its order parameter φ = |Σ vᵢ| / Σ |vᵢ| is near 1 at low
noise and falls to the random baseline ~1/√N at η = 2π. Dimensionless units of its own box.
"""

from __future__ import annotations

import math

import numpy as np

from liquidplay.fluid.neighbors import find_pairs

__all__ = ["order_parameter", "vicsek_step", "run_vicsek", "periodic_pairs"]


def order_parameter(velocities: np.ndarray) -> float:
    """Vicsek polarisation φ = |Σ vᵢ| / Σ |vᵢ| (dimensionless, 0 disordered … 1 aligned)."""
    v = np.asarray(velocities, dtype=float).reshape(-1, 2)
    total = float(np.hypot(v[:, 0], v[:, 1]).sum())
    if total == 0.0:
        return 0.0
    return float(np.hypot(v[:, 0].sum(), v[:, 1].sum()) / total)


def periodic_pairs(pos: np.ndarray, radius: float, size: tuple[float, float],
                    origin: tuple[float, float] = (0.0, 0.0)):
    """Unique pairs ``(i, j, dx, dy)``, i < j, closer than ``radius`` in a periodic rectangle
    ``origin + [0, size)``; (dx, dy) is the shortest (minimum-image) offset x_j − x_i.

    Ghost copies of the points within ``radius`` of a side, shifted by a period, turn the
    periodic neighbours into ordinary ones for ``find_pairs``. Needs sides > 2 radius.
    """
    n = len(pos)
    w, h = size
    lx = pos[:, 0] - origin[0]
    ly = pos[:, 1] - origin[1]
    pts = [np.stack((lx, ly), axis=1)]
    ids = [np.arange(n)]
    for sx in (-1, 0, 1):
        for sy in (-1, 0, 1):
            if sx == 0 and sy == 0:
                continue
            m = np.ones(n, dtype=bool)
            if sx == 1:
                m &= lx < radius
            elif sx == -1:
                m &= lx > w - radius
            if sy == 1:
                m &= ly < radius
            elif sy == -1:
                m &= ly > h - radius
            k = np.flatnonzero(m)
            pts.append(np.stack((lx[k] + sx * w, ly[k] + sy * h), axis=1))
            ids.append(k)
    allp = np.concatenate(pts)
    allid = np.concatenate(ids)
    i, j = find_pairs(allp, radius)
    # Real points come first in allp and find_pairs gives i < j, so every pair with a real
    # member has it as i; ghost–ghost pairs repeat pairs found elsewhere.
    a = allid.take(i)
    b = allid.take(j)
    keep = np.flatnonzero((i < n) & (a != b))
    a, b = a.take(keep), b.take(keep)
    dx = allp[j.take(keep), 0] - allp[i.take(keep), 0]
    dy = allp[j.take(keep), 1] - allp[i.take(keep), 1]
    flip = a > b
    a2 = np.where(flip, b, a)
    b2 = np.where(flip, a, b)
    dx = np.where(flip, -dx, dx)
    dy = np.where(flip, -dy, dy)
    # With sides > 2 radius each neighbour pair has one minimum image; duplicates come only from
    # the mirrored ghost pair, which has the same key: keep the first of each key.
    key = a2 * n + b2
    _, first = np.unique(key, return_index=True)
    return a2.take(first), b2.take(first), dx.take(first), dy.take(first)


def vicsek_step(positions: np.ndarray, angles: np.ndarray, speed: float, radius: float,
                eta: float, box: float, rng: np.random.Generator):
    """One Vicsek update: each agent takes the mean heading of all agents within ``radius``
    (itself included), plus uniform noise in ``[−η/2, η/2]``, then moves ``speed`` along it in a
    periodic box of side ``box``. Returns new ``(positions (n, 2), angles (n,))``."""
    n = len(angles)
    i, j, _, _ = periodic_pairs(positions, radius, (box, box))
    c = np.cos(angles)
    s = np.sin(angles)
    sc = c + np.bincount(i, weights=c.take(j), minlength=n) + np.bincount(j, weights=c.take(i), minlength=n)
    ss = s + np.bincount(i, weights=s.take(j), minlength=n) + np.bincount(j, weights=s.take(i), minlength=n)
    new_angles = np.arctan2(ss, sc) + eta * rng.uniform(-0.5, 0.5, n)
    new_pos = positions + speed * np.stack((np.cos(new_angles), np.sin(new_angles)), axis=1)
    return np.mod(new_pos, box), new_angles


def run_vicsek(n: int = 300, eta: float = 0.5, steps: int = 500, density: float = 4.0,
               speed: float = 0.03, radius: float = 1.0, seed: int = 0,
               average_last: int = 100) -> tuple[float, np.ndarray, np.ndarray]:
    """Run the Vicsek model from random positions and headings.

    ``density`` agents per radius² sets the box side ``sqrt(n/density)``; ``speed`` is the step
    length per update (radius units). Returns ``(φ averaged over the last `average_last` steps,
    positions, angles)``.
    """
    rng = np.random.default_rng(seed)
    box = math.sqrt(n / density)
    pos = rng.uniform(0.0, box, size=(n, 2))
    ang = rng.uniform(-math.pi, math.pi, n)
    phis = []
    for k in range(steps):
        pos, ang = vicsek_step(pos, ang, speed, radius, eta, box, rng)
        if k >= steps - average_last:
            phis.append(order_parameter(np.stack((np.cos(ang), np.sin(ang)), axis=1)))
    return float(np.mean(phis)), pos, ang
