"""Granular kinds (sand, powder): grains that touch and rub instead of flowing under pressure.

A grain is a PBF particle whose kind has a Coulomb friction coefficient μ > 0
(``FluidKind.grain_friction``). As in Macklin et al. 2014 ("Unified particle physics for
real-time applications", §5 and §6), grains take no part in the fluid's density constraint (its
smooth, isotropic pressure is what makes a heap flow level); every pair with a grain in it is a
contact instead, of diameter d_ij = (d_i + d_j)/2, projected with Coulomb friction in ``SWEEPS``
Jacobi sweeps after each of the solver's iterations (LiquidFun's ``b2_powderParticle`` keeps only
the overlap push):

    r = |p_i − p_j|,   n = (p_i − p_j)/r,   target = min(r_x + ``SLACK``·d_ij, d_ij)
    δ_n = s_ij (target − r)    if r < target                      the normal push
    Δx_t = [(p_i − x_i) − (p_j − x_j)]_⊥n                         relative slide since the substep's start
    δ_t = min(s_ij |Δx_t|, μ Σδ_n − Σδ_t)                         friction from the pair's Coulomb budget
    p_i += (δ_n n − δ_t t̂)/2,   p_j −= (δ_n n − δ_t t̂)/2,   s_ij = min(ω / max(n_i, n_j), 1)

r_x is the pair's distance at the substep's start x and n_i the number of contacts of particle i.
The averaging (Macklin 2014 §4.2, over-relaxed by ω = ``SOR``) moves each pair's two grains by
equal and opposite amounts, so momentum is conserved exactly. With kinds of different density
(``FluidKind.density``, w_i = m0/m_i) the move is split by inverse mass instead of in halves,
p_i += w_i/(w_i + w_j)·(δ_n n − δ_t t̂) and p_j −= w_j/(w_i + w_j)·(the same) (Macklin 2014 §4.2's
mass-weighted distance constraint): the pair's moves m_i Δp_i are equal and opposite, the
relative move is the same, and a heavy grain is pushed less than a light one. Σδ_n and Σδ_t are the pair's
normal push and friction so far in the substep: the friction is static (the whole relative slide
is cancelled) while the slide is within μ times the normal correction, and kinetic (it removes μ
times the normal correction) beyond, which is Coulomb's law on the substep's contact impulse.

Contacts are inelastic (restitution 0): an iteration only stops an approach (``target`` is at
most the start distance plus a hair), it never pushes a pair apart. What overlap a substep starts
with is removed first by the pre-stabilisation (Macklin 2014 §5.1): ``PRESTABILIZE`` sweeps of the
same contacts on the start positions, at most ``MAX_PUSH``·d_ij a pair per sweep, applied to x and
p alike, so an overlap (a spout's stream landing on a heap, a grain pressed in) is resolved over a
few substeps and gives no speed. A full projection inside the iterations launched such grains at
d/Δt (≈ 500 px/s for a third of a spacing) and the heap exploded.

Three more rules make a heap, each checked by ``tests/test_fluid_sand.py``:

* **Friction on walls.** A grain that a static wall (segment, polygon, terrain, the bounds)
  pushes rubs on it by the same law, its Coulomb budget μ times the wall's normal correction (the
  grains above pressing it in) plus its own approach. Grains resting on a wall are held by it
  after every iteration, not only after the last: else a pile's bottom row, pushed into the floor
  by the rows above, gives way and the rows above sink into it. Without wall friction the bottom
  layer slides out from under any heap (the contact response's friction budget is one grain's
  approach speed).
* **Unequal grains.** A grain's diameter is the spacing times 1 ± ``SIZE_SPREAD``/2, fixed by its
  id: equal discs crystallise into a lattice whose rows slide as blocks (a mound with a flat top).
* **No viscosity.** Grain pairs are left out of XSPH (grains carry no viscosity: a heap smoothed by
  it slumps to 12° at μ 0.5); a kind's own ``viscosity`` still acts if one is set.

Measured (``benchmarks/sand_figures.py``: the test's 300 grains poured 150 px onto a floor of
friction 0.5, mean of 6 seeds): the angle of repose rises with μ, 11° at μ 0.1, 19° at 0.2, 27° at
0.3, 30° at 0.35, 32° at 0.4 and 37° at 0.5; beyond, it rises no more (36–39° up to μ 2) and
scatters more from heap to heap (28–50° at μ 0.5–2): the grains lock in their pockets (they
cannot roll) and the slope fails by avalanches, not by sliding. A pair rubs at the smaller of its two kinds' μ, so a grain and a water particle only
keep apart: water pushes sand and seeps past it. Grains do not spin (PBD particles have no
orientation), so there is no rolling to resist, and there is no cohesion (dry sand). Bodies push
grains as they push water (the contact response's friction).
"""

from __future__ import annotations

import math

import numpy as np

from liquidplay.fluid.scatter import pair_difference, sum_at

__all__ = ["KindGrains", "grain_contacts", "grain_contacts_loop", "grain_diameters", "MAX_PUSH"]

PRESTABILIZE = 4
"""Sweeps of the pre-stabilisation per substep."""

SIZE_SPREAD = 0.3
"""Grains differ in diameter by up to this fraction of the spacing: equal discs crystallise into
a lattice whose rows slide as blocks (a mound with a flat top), which a heap of sand does not."""

SOR = 2.0
"""Over-relaxation ω of the Jacobi average (Macklin 2014 §4.2 uses 1–2): each pair moves by
min(ω/max(n_i, n_j), 1) of its correction (never more than its own, so a lone pair does not
overshoot). At 1 a heap's contacts stay soft: a 45° pile slumped to 20° in 2 s whatever μ (while
the walls held grains after the last iteration only; 26–34° at 2)."""

SLACK = 0.02
"""How far past its start distance (a fraction of d_ij) an iteration may push an overlapping pair
apart: the rest of an overlap is left to the pre-stabilisation, which gives no speed. At 0 a
resting pile keeps sinking (its contacts never recover what the last substep left); each unit of
slack can launch a grain at SLACK·d_ij per substep (≤ 29 px/s at the defaults)."""

SWEEPS = 6
"""Contact sweeps per PBF iteration (24 a substep at the defaults): a pile's weight reaches its
bottom through the Jacobi sweeps, one contact per sweep (at 3, a poured heap at μ 2 stood at
24°; at 6, 30°)."""

NEAR = 1.25
"""The grain pairs a substep's contacts take: closer than this many contact distances at the
predicted positions (within the kernel radius h = 2 spacings there are twice as many; a pair
this far apart does not touch before the next substep's search)."""

MAX_PUSH = 0.2
"""Largest normal push of one grain pair in one pre-stabilisation sweep, a fraction of d_ij
(before the Jacobi share): a deep overlap is resolved over a few substeps, not in one jump."""


def grain_contacts(p: np.ndarray, x: np.ndarray, i: np.ndarray, j: np.ndarray, mu: np.ndarray,
                   target: np.ndarray, d0: np.ndarray, pushed: np.ndarray, rubbed: np.ndarray,
                   max_push: float, inv_mass: np.ndarray | None = None) -> np.ndarray:
    """One Jacobi sweep of the grain contacts and their friction (module docstring); returns the
    new positions. ``p`` current and ``x`` start positions (complex units); ``i, j`` the pairs
    with a grain in them; ``mu``, ``target``, ``d0`` (pairs,) their μ, the distance a pair closer
    than it is pushed back to, and its contact distance (units); ``pushed``, ``rubbed`` (pairs,)
    the normal push and the friction each pair gave so far this substep (units), updated in
    place; ``max_push``: the largest push of a pair, a fraction of its d0 (``np.inf`` in the
    iterations, ``MAX_PUSH`` in the pre-stabilisation); ``inv_mass`` (n,) w = m0/m, or None (every
    particle m0): the moves are then split by inverse mass. The numpy reference of
    ``grain_contacts_loop``."""
    n = len(p)
    if len(i) == 0:
        return p
    dz = p.take(i) - p.take(j)
    r = np.sqrt(dz.real * dz.real + dz.imag * dz.imag)
    k = np.flatnonzero((r > 1e-9) & (r < target))
    if len(k) == 0:
        return p
    i, j, mu, dz, r = i.take(k), j.take(k), mu.take(k), dz.take(k), r.take(k)
    unit = dz / r
    depth = np.minimum(target.take(k) - r, max_push * d0.take(k))
    count = sum_at(i, np.ones(len(i)), n) + sum_at(j, np.ones(len(j)), n)
    share = np.minimum(SOR / np.maximum(count.take(i), count.take(j)), 1.0)
    push = share * depth
    pushed[k] += push
    rel = (p.take(i) - x.take(i)) - (p.take(j) - x.take(j))
    tangent = rel - (rel.real * unit.real + rel.imag * unit.imag) * unit
    slide = np.sqrt(tangent.real * tangent.real + tangent.imag * tangent.imag)
    budget = np.maximum(mu * pushed.take(k) - rubbed.take(k), 0.0)
    rub = np.minimum(share * slide, budget)
    rubbed[k] += rub
    along = rub / np.where(slide > 0.0, slide, 1.0)
    move = 0.5 * (push * unit - along * tangent)
    if inv_mass is not None:
        move *= 2.0 / (inv_mass.take(i) + inv_mass.take(j))
        return p + inv_mass * (pair_difference(i, j, move.real, n) + 1j * pair_difference(i, j, move.imag, n))
    return p + (pair_difference(i, j, move.real, n) + 1j * pair_difference(i, j, move.imag, n))


def grain_contacts_loop(p, x, i, j, mu, target, d0, pushed, rubbed, max_push, sor, inv_mass):
    """The compiled twin of ``grain_contacts`` (``sor`` = ``SOR``; ``inv_mass`` None: numba compiles
    it without the mass weights); returns the new positions."""
    n = p.shape[0]
    m_pairs = i.shape[0]
    count = np.zeros(n)
    r = np.empty(m_pairs)
    for m in range(m_pairs):
        d = p[i[m]] - p[j[m]]
        r[m] = math.sqrt(d.real * d.real + d.imag * d.imag)
        if r[m] > 1e-9 and r[m] < target[m]:
            count[i[m]] += 1.0
            count[j[m]] += 1.0
    moved = np.zeros(n)
    moved_y = np.zeros(n)
    for m in range(m_pairs):
        if not (r[m] > 1e-9 and r[m] < target[m]):
            continue
        a = i[m]
        b = j[m]
        u = (p[a] - p[b]) / r[m]
        depth = min(target[m] - r[m], max_push * d0[m])
        share = min(sor / max(count[a], count[b]), 1.0)
        push = share * depth
        pushed[m] += push
        rel = (p[a] - x[a]) - (p[b] - x[b])
        tangent = rel - (rel.real * u.real + rel.imag * u.imag) * u
        slide = math.sqrt(tangent.real * tangent.real + tangent.imag * tangent.imag)
        budget = max(mu[m] * pushed[m] - rubbed[m], 0.0)
        rub = min(share * slide, budget)
        rubbed[m] += rub
        along = rub / (slide if slide > 0.0 else 1.0)
        mx = 0.5 * (push * u.real - along * tangent.real)
        my = 0.5 * (push * u.imag - along * tangent.imag)
        if inv_mass is not None:
            split = 2.0 / (inv_mass[a] + inv_mass[b])
            mx *= split
            my *= split
        moved[a] += mx
        moved[b] -= mx
        moved_y[a] += my
        moved_y[b] -= my
    out = np.empty(n, dtype=np.complex128)
    if inv_mass is not None:
        for k in range(n):
            out[k] = p[k] + complex(inv_mass[k] * moved[k], inv_mass[k] * moved_y[k])
        return out
    for k in range(n):
        out[k] = p[k] + complex(moved[k], moved_y[k])
    return out


def grain_diameters(ids: np.ndarray, grain: np.ndarray, spacing: float) -> np.ndarray:
    """Each particle's contact diameter (units): a grain's is the spacing times 1 ± SIZE_SPREAD/2,
    spread evenly by its id (the golden-ratio sequence: fixed for a particle's life, the same on
    every run); a liquid particle's is the spacing."""
    u = np.modf(ids.astype(float) * 0.6180339887498949)[0]
    return spacing * (1.0 + SIZE_SPREAD * (u - 0.5) * grain)


class KindGrains:
    """The per-kind grain table of a fluid and its part of the PBF substep; free while no grain
    exists (``present`` is set when grains are added or made, cleared when a split finds none)."""

    def __init__(self, kinds) -> None:
        self.kind_mu = np.array([k.grain_friction for k in kinds], dtype=float)
        self.present = False

    def note_kind(self, kind: int) -> None:
        """Particles of ``kind`` were added or made: the grain passes run if that kind is granular."""
        if self.kind_mu[kind] > 0:
            self.present = True

    def split(self, kinds: np.ndarray, ids: np.ndarray, p: np.ndarray, i: np.ndarray, j: np.ndarray,
              spacing: float):
        """The substep's pairs split into (liquid i, liquid j, grain i, grain j, grain μ, each
        particle's μ, each grain pair's contact distance): the density constraint and XSPH take
        the pairs of two liquid particles, the contacts the pairs with a grain in them closer
        than ``NEAR`` contact distances at ``p`` (the predicted positions: the others cannot
        touch within the substep; ``ids``: the particles' ids, which fix the grains'
        diameters). None while there are no grains (the passes then use the pairs as they are)."""
        if not self.present:
            return None
        mu_particle = self.kind_mu.take(kinds)
        grain = mu_particle > 0
        if not grain.any():
            self.present = False
            return None
        has_grain = grain.take(i) | grain.take(j)
        liquid = np.flatnonzero(~has_grain)
        rubbing = np.flatnonzero(has_grain)
        gi, gj = i.take(rubbing), j.take(rubbing)
        size = grain_diameters(ids, grain, spacing)
        d0 = 0.5 * (size.take(gi) + size.take(gj))
        near = np.flatnonzero(np.abs(p.take(gi) - p.take(gj)) < NEAR * d0)
        gi, gj, d0 = gi.take(near), gj.take(near), d0.take(near)
        return (i.take(liquid), j.take(liquid), gi, gj, np.minimum(mu_particle.take(gi), mu_particle.take(gj)),
                mu_particle, d0)

    @staticmethod
    def targets(x: np.ndarray, i: np.ndarray, j: np.ndarray, d0: np.ndarray) -> np.ndarray:
        """Per pair, the distance the iterations push it back to: d0, or its distance at the
        start positions ``x`` plus ``SLACK``·d0 if that is less (contacts stop approaches, they
        do not push apart)."""
        return np.minimum(np.abs(x.take(i) - x.take(j)) + SLACK * d0, d0)

    @staticmethod
    def project(p: np.ndarray, x: np.ndarray, i: np.ndarray, j: np.ndarray, mu: np.ndarray, target: np.ndarray,
                d0: np.ndarray, pushed: np.ndarray, rubbed: np.ndarray, backend,
                inv_mass: np.ndarray | None = None) -> None:
        """One sweep of the contacts (``grain_contacts``) in place on ``p``, pushing pairs back
        to ``target`` (``targets``) with friction on their slide since ``x``; ``inv_mass`` (n,)
        m0/m, or None while every particle has m0."""
        loop = backend.kernel(grain_contacts_loop)
        if loop is None:
            p[:] = grain_contacts(p, x, i, j, mu, target, d0, pushed, rubbed, np.inf, inv_mass)
        else:
            p[:] = loop(p, x, i, j, mu, target, d0, pushed, rubbed, np.inf, SOR, inv_mass)

    @staticmethod
    def prestabilize(x: np.ndarray, i: np.ndarray, j: np.ndarray, mu: np.ndarray, d0: np.ndarray,
                     backend, inv_mass: np.ndarray | None = None) -> np.ndarray:
        """The start positions ``x`` with their grain overlaps pushed apart (with friction, at
        most ``MAX_PUSH``·d0 a pair a sweep), ``PRESTABILIZE`` sweeps; returns new positions
        (``inv_mass``: as ``project``'s)."""
        loop = backend.kernel(grain_contacts_loop)
        start = x
        pushed, rubbed = np.zeros(len(i)), np.zeros(len(i))
        for _ in range(PRESTABILIZE):
            if loop is None:
                x = grain_contacts(x, start, i, j, mu, d0, d0, pushed, rubbed, MAX_PUSH, inv_mass)
            else:
                x = loop(x, start, i, j, mu, d0, d0, pushed, rubbed, MAX_PUSH, SOR, inv_mass)
        return x

    @staticmethod
    def rub_on_walls(p: np.ndarray, x: np.ndarray, v_in: np.ndarray, before: np.ndarray, dt: float,
                     contacts: tuple, mu_particle: np.ndarray, n_walls: int) -> None:
        """Coulomb friction of grains on the static walls that pushed them (module docstring), in
        place on ``p`` (complex units): ``before`` the positions before that projection,
        ``contacts`` its (normal, mu, vw, owner), ``mu_particle`` each particle's μ; a grain's
        budget is μ times the wall's normal correction plus its approach (``v_in``, units/s) over
        ``dt``; its slide along the wall since ``x`` is cancelled within that budget and cut by
        it beyond. One vector pass over the touching grains (numpy on both backends: a
        per-particle pass, not a pair loop)."""
        normal, _, _, own = contacts
        k = np.flatnonzero((normal != 0) & (mu_particle > 0) & (own < n_walls))
        if len(k) == 0:
            return
        nk = normal.take(k)
        pk = p.take(k)
        push = ((pk - before.take(k)) * np.conj(nk)).real
        approach = -(v_in.take(k) * np.conj(nk)).real * dt
        budget = mu_particle.take(k) * (np.maximum(push, 0.0) + np.maximum(approach, 0.0))
        rel = pk - x.take(k)
        tangent = rel - (rel * np.conj(nk)).real * nk
        slide = np.abs(tangent)
        cut = np.minimum(slide, budget) / np.where(slide > 0.0, slide, 1.0)
        p[k] = pk - cut * tangent
