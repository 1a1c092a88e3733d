"""Per-particle behaviours beside the solver: lifetimes, colours and their mixing, group membership,
wall particles' anchors.

Their arrays live here, parallel to the fluid's, and are allocated at first use: a fluid whose
particles use none of them carries none, reorders none and runs no pass for them (a behaviour no
particle uses costs nothing). ``Fluid`` keeps them in step with its own arrays (``append``,
``keep``) and runs ``after_solve`` once per ``step``, after the solver's substeps and before the
drains, in this order:

1. groups hold their shape (``liquidplay.fluid.groups``): they act on the solver's result;
2. colours mix between touching particles, on the positions the groups settled;
3. particles whose lifetime is up are removed, in one batch (so the drains and the contact report
   see only the living, and ``ids`` and ``touching`` stay parallel).

Wall particles (a kind with ``wall``) are held inside the solver instead: ``pin`` puts them back on
their anchors after every constraint iteration and at every substep's end, with velocity 0, so the
others collide with them and shear against them as against a wall that does not move.

Lifetimes follow LiquidFun's ``SetParticleLifetime`` (there in whole steps of a granularity; here
in seconds of fluid time): a particle dies at the end of the step that brings its age to its
lifetime, to within ``LIFETIME_TOLERANCE`` (fluid time is a float sum of the steps).

Colour mixing is LiquidFun's ``b2_colorMixingParticle`` pair exchange made a rate: every pair
closer than the kernel radius h trades colour, Δc = f_ij (c_j − c_i) to one and the opposite to
the other, so the total "colour mass" Σ c is conserved to rounding. The weight
f_ij = min(k·dt, ½) · w_ij / max(W_i, W_j, W₀) with w_ij = 1 − r/h, W_i = Σ_j w_ij and W₀ the
sum at rest spacing; each particle's weights then sum to at most ½, so a colour is a convex blend of
its neighbours' (channels stay in [0, 255]), and at rest density dc_i/dt ≈ k (c̄_neighbours − c_i).
"""

from __future__ import annotations

import math

import numpy as np

from liquidplay.fluid.neighbors import find_pairs

__all__ = ["LIFETIME_TOLERANCE", "ParticleExtras", "mix_colors", "rest_pair_weight"]

LIFETIME_TOLERANCE = 1e-9
"""Seconds by which a particle's death may precede the step end (float sums of 1/60 s)."""

_MAX_MIX_PER_STEP = 0.5
"""Largest share of its colour a particle may trade in one step: keeps the explicit blend a
convex combination (stable at any rate and step)."""


def rest_pair_weight(spacing: float, h: float) -> float:
    """W₀: Σ (1 − r/h) over the neighbours closer than h of a point of the square lattice of
    ``spacing`` that ``Fluid.add_box`` fills (dimensionless)."""
    n = int(math.ceil(h / spacing))
    k = np.arange(-n, n + 1)
    gx, gy = np.meshgrid(k, k)
    r = np.hypot(gx, gy).ravel() * spacing
    r = r[(r > 0) & (r < h)]
    return float((1.0 - r / h).sum())


def mix_colors(colors: np.ndarray, z: np.ndarray, rate: np.ndarray, i: np.ndarray, j: np.ndarray,
               h: float, w_rest: float, dt: float) -> np.ndarray:
    """One step of pair colour exchange (module docstring); returns the new (n, 4) colours.

    ``z``: complex positions; ``rate``: (n,) mixing rate of each particle (1/s); ``i, j``: the
    pairs closer than ``h``."""
    n = len(colors)
    if len(i) == 0:
        return colors
    w = 1.0 - np.abs(z.take(i) - z.take(j)) / h
    total = np.bincount(i, w, minlength=n) + np.bincount(j, w, minlength=n)
    k = np.minimum(np.minimum(rate.take(i), rate.take(j)) * dt, _MAX_MIX_PER_STEP)
    f = k * w / np.maximum(np.maximum(total.take(i), total.take(j)), w_rest)
    out = colors.copy()
    # A channel every particle shares (alpha, mostly) has nothing to trade.
    for c in np.flatnonzero(colors.max(axis=0) > colors.min(axis=0)):
        d = f * (colors[:, c].take(j) - colors[:, c].take(i))
        out[:, c] += np.bincount(i, d, minlength=n) - np.bincount(j, d, minlength=n)
    return out


class ParticleExtras:
    """The optional per-particle arrays (each None until a particle needs it), in the fluid's
    particle order, and the per-kind tables of the behaviours."""

    def __init__(self, kinds, spacing: float, h: float) -> None:
        self.kind_lifetime = np.array([k.lifetime for k in kinds], dtype=float)
        self.kind_color = np.array([k.color for k in kinds], dtype=float).reshape(-1, 4)
        self.kind_mixing = np.array([k.color_mixing for k in kinds], dtype=float)
        self.kind_wall = np.array([k.wall for k in kinds], dtype=bool)
        self.w_rest = rest_pair_weight(spacing, h)
        self.expire: np.ndarray | None = None
        """(n,) fluid time (s) at which each particle dies; inf never."""
        self.color: np.ndarray | None = None
        """(n, 4) RGBA of each particle, channels in [0, 255]."""
        self.group: np.ndarray | None = None
        """(n,) int32 slot of each particle's group (−1 none), see ``groups``."""
        self.rest: np.ndarray | None = None
        """(n,) complex rest offset of each grouped particle from its group's rest centre."""
        self.groups = None  # liquidplay.fluid.groups.GroupTable, created with the first group
        self.anchor: np.ndarray | None = None
        """(n,) complex position each wall particle is held at; NaN for the others."""

    # -- keeping the arrays parallel to the fluid's ----------------------------------------------
    def append(self, kinds: np.ndarray, n: int, kind: int, now: float, z: np.ndarray | None = None) -> None:
        """``n`` particles of ``kind`` at complex positions ``z`` join those there were (of
        ``kinds``), at fluid time ``now``."""
        count = len(kinds)
        if self.kind_wall[kind] and self.anchor is None:
            self.anchor = np.full(count, np.nan, dtype=complex)
        if self.anchor is not None:
            self.anchor = np.concatenate((self.anchor, z if self.kind_wall[kind] else np.full(n, np.nan, complex)))
        life = self.kind_lifetime[kind]
        if life > 0 and self.expire is None:
            self.expire = np.full(count, math.inf)
        if self.expire is not None:
            self.expire = np.concatenate((self.expire, np.full(n, now + life if life > 0 else math.inf)))
        if self.kind_mixing[kind] > 0 and self.color is None:
            self.color = self.colors_of_kinds(kinds)
        if self.color is not None:
            self.color = np.concatenate((self.color, np.repeat(self.kind_color[kind:kind + 1], n, axis=0)))
        if self.group is not None:
            self.group = np.concatenate((self.group, np.full(n, -1, dtype=np.int32)))
            self.rest = np.concatenate((self.rest, np.zeros(n, dtype=complex)))

    def keep(self, keep: np.ndarray) -> None:
        """Keep (and order) the rows ``keep``, as ``Fluid._keep`` does with its own arrays."""
        if self.anchor is not None:
            self.anchor = self.anchor.take(keep)
        if self.expire is not None:
            self.expire = self.expire.take(keep)
        if self.color is not None:
            self.color = self.color.take(keep, axis=0)
        if self.group is not None:
            self.group = self.group.take(keep)
            self.rest = self.rest.take(keep)

    def colors_of_kinds(self, kinds: np.ndarray) -> np.ndarray:
        """(n, 4) colours of particles of ``kinds`` that never mixed: their kinds' colours."""
        return self.kind_color.take(kinds.astype(np.intp), axis=0)

    def kind_changed(self, idx: np.ndarray, kind: int, kinds: np.ndarray, now: float, z: np.ndarray) -> None:
        """Particles ``idx`` (of ``kinds`` before the change, at complex positions ``z``) turn
        into ``kind``: their clock restarts with its lifetime and they take its colour (a reaction
        makes a new substance); turned into a wall kind they are held where they are."""
        if self.kind_wall[kind] and self.anchor is None:
            self.anchor = np.full(len(kinds), np.nan, dtype=complex)
        if self.anchor is not None:
            self.anchor[idx] = z.take(idx) if self.kind_wall[kind] else np.nan
        life = self.kind_lifetime[kind]
        if life > 0 and self.expire is None:
            self.expire = np.full(len(kinds), math.inf)
        if self.expire is not None:
            self.expire[idx] = now + life if life > 0 else math.inf
        if self.kind_mixing[kind] > 0 and self.color is None:
            self.color = self.colors_of_kinds(kinds)
        if self.color is not None:
            self.color[idx] = self.kind_color[kind]

    def set_lifetimes(self, idx: np.ndarray, seconds: np.ndarray, count: int, now: float) -> None:
        if self.expire is None:
            self.expire = np.full(count, math.inf)
        self.expire[idx] = np.where(seconds > 0, now + seconds, math.inf)

    def ensure_colors(self, kinds: np.ndarray) -> np.ndarray:
        if self.color is None:
            self.color = self.colors_of_kinds(kinds)
        return self.color

    def pin(self, z: np.ndarray, v: np.ndarray | None = None) -> np.ndarray | None:
        """Put the wall particles of ``z`` (complex, in place) back on their anchors; returns
        ``v`` with theirs set to 0 (a copy; ``v`` itself when there are none)."""
        if self.anchor is None:
            return v
        held = np.flatnonzero(~np.isnan(self.anchor.real))
        if len(held):
            z[held] = self.anchor.take(held)
            if v is not None:
                v = v.copy()
                v[held] = 0
        return v

    def pin_rows(self, z: np.ndarray, rows: np.ndarray) -> None:
        """``pin`` for a few particles: ``z`` (complex, in place) holds the positions of the
        particles ``rows``; the wall particles among them go back on their anchors."""
        if self.anchor is None:
            return
        anchor = self.anchor.take(rows)
        held = np.flatnonzero(~np.isnan(anchor.real))
        if len(held):
            z[held] = anchor.take(held)

    # -- the pass after the solver ---------------------------------------------------------------
    def after_solve(self, fluid, dt: float) -> None:
        """Groups, colour mixing and lifetimes, in that order (module docstring)."""
        if self.groups is not None and self.groups.active:
            self.groups.hold_shapes(fluid, dt)
        if self.color is not None and fluid.count > 1:
            rate = self.kind_mixing.take(fluid._kind.astype(np.intp))
            mixing = np.flatnonzero(rate > 0)
            if len(mixing) > 1:
                z = fluid._z.take(mixing)
                i, j = find_pairs(np.stack((z.real, z.imag), axis=1), fluid.h, fluid.backend)
                self.color[mixing] = mix_colors(self.color.take(mixing, axis=0), z, rate.take(mixing), i, j,
                                                fluid.h, self.w_rest, dt)
        if self.expire is not None and fluid.count:
            dead = np.flatnonzero(self.expire <= fluid.time + dt + LIFETIME_TOLERANCE)
            if len(dead):
                fluid.expired += np.bincount(fluid._kind.take(dead), minlength=len(fluid.expired))
                fluid.remove(dead)
