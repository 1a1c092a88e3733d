"""The static walls' contact list of one PBF substep, and the walls' density (Akinci et al. 2012).

Between the density iterations of a substep the particles move by a small fraction of a spacing,
so which wall each particle may touch, or sit close enough to for the wall's density to reach
it, is decided once per substep (``WallList.build``, after the prediction's collision pass and
the sort, from the walls' own broadphase), with a slack that covers the iterations' moves. Each
iteration then works over that list only:

* ``project``: the particles of the list's contact pairs (those within reach + slack of a
  wall's core) projected out of the walls, sides decided against the substep's start as in
  ``boundary`` (one pass: the last iteration still runs the full tunnel-proof collision pass);
  the walls' entries of the contact report get each push's impulse −m·Δz/dt;
* ``density``: the walls' density Ψ_i and its gradient, which the density constraint adds to each
  particle's own sums (``pbf.project_density``'s ``wall``: the walls do not move, so the particle
  alone takes the step λ_i ∇Ψ_i);
* ``credit``: each wall's share of that step, through the Chebyshev extrapolation, as the impulse
  it gave (so a tank's floor still reports the water's weight).

The walls' density is Akinci et al. 2012, "Versatile rigid-fluid coupling for incompressible
SPH", with the boundary particles replaced by the rest lattice continued behind each wall: rows
at depths s/2 + b·s behind the wall's surface (s the spacing; a particle resting a radius from
the wall then sees the rest lattice), averaged along the wall (a column density of 1/s per
unit length). For a wall edge whose core line lies at distance d + r_c from the particle (r_c the
shape's radius) and whose end points lie at t_a < t_b along it, measured from the particle's
foot on the line,

    Ψ(d, t_a, t_b) = F(d, t_b) − F(d, t_a),   F(d, u) = (1/s) Σ_b ∫_{−∞}^{u} (h² − t² − y_b²)³₊ dt,

y_b = d + s/2 + b·s (poly6's sum without its constant, as ``project_density`` carries its pairs),
and the gradient with respect to the particle Σ (h − r)² (p − q)/r (the spiky gradient) in two
parts: G_n along the wall's normal and G_t along the wall, from the same integrals. The three
are tabulated once per spacing and kernel radius (``WallTables``) and read bilinearly. Edges that
meet end to end (a terrain outline) sum to a straight wall exactly, so joints read no denser
than the wall between them. The world bounds are walls too (the full, unbounded table), except
along the stretches a segment or polygon edge lies on them (a tank drawn on the bounds): there the
shape is the wall. Circles carry no wall density (their projection is unchanged). Concave
corners miss the quadrant behind both walls and convex ones count it twice: the rest lattice
is continued behind each wall alone.

``build``, ``project``, ``density`` and ``credit`` are the numpy references; ``build_loop``,
``project_loop``, ``density_loop`` and ``credit_loop`` are their compiled twins (numba,
``backend.kernel``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from liquidplay.fluid.boundary import Colliders, _Grid, candidates_loop, resolve_pairs_loop
from liquidplay.fluid.kernels import density_share, gradient_share

__all__ = ["WALL_INSET", "WALL_SLACK", "WallList", "WallTables", "bound_cover", "line_tables", "wall_tables"]

WALL_INSET = 0.2
"""With the walls' density on, how much closer than its radius, in spacings, the hard projection
out of the static walls and the bounds lets a particle come (``Fluid.wall_radius``); bodies keep
the radius. At the radius, the row resting on a floor is held exactly on the rest lattice's
first row by the projection at every substep, and a sloshing tank kept 0.75 of its amplitude per
period (Wendland's kernel at h = 2.3 spacings, no XSPH; 0.85 without the walls' density). With
the projection 0.2 spacings inside, the pressed floor row settles lower and looser, 0.30–0.35
spacings above the floor with 16–18 particles where the lattice has 20, carried by the density
and the projection together, and the slosh keeps 0.83 (0.4 spacings: the same). Why the clamped
row took so much more of the slosh is not established (``benchmarks/RESULTS.md``)."""

WALL_SLACK = 0.5
"""How far, in spacings, the iterations of one substep may move a particle towards a wall and
still find it in the list (they move it by far less; the last iteration's full collision pass
catches any that moved further)."""

_D_STEPS = 32
_U_STEPS = 64
_FINE = 64
"""Table resolution: d in [0, h] in 64 steps, the along coordinate u in [−h, h] in 128 (each
integrated from 32 finer samples per step)."""


@dataclass(frozen=True)
class WallTables:
    """The walls' density integrals F, G_n, G_t (module docstring) on a grid of distance d from
    the wall's surface, [0, h] in ``step_d`` steps, and along coordinate u, [−h, h] in ``step_u``
    steps (units of ``pbf.project_density``'s pair sums: (h² − r²)³ and (h − r)²)."""

    h: float
    step_d: float
    step_u: float
    table: np.ndarray
    """(_D_STEPS + 1, _U_STEPS + 1, 3): F, G_n, G_t side by side (one bilinear read gets all three)."""


_TABLES: dict = {}


def wall_tables(spacing: float, h: float, kernel=None) -> WallTables:
    """``WallTables`` of the rest lattice of ``spacing`` behind a flat wall, kernel radius ``h``
    (cached per set of values); ``kernel``: the ``kernels.PbfKernel`` whose density and gradient
    are summed (None: poly6's density and the spiky gradient; ``pbf.density_share``)."""
    key = (float(spacing), float(h), kernel)
    if key not in _TABLES:
        d = np.linspace(0.0, h, _D_STEPS + 1)
        rows = np.arange(int(math.ceil(h / spacing)) + 1)
        _TABLES[key] = _integrals(d[:, None, None] + spacing * (0.5 + rows[None, :, None]), spacing, h, kernel)
    return _TABLES[key]


def line_tables(spacing: float, h: float, kernel=None) -> WallTables:
    """``WallTables`` of one row of the rest lattice (a line of column density 1/``spacing``) at
    distance d in [0, h] from the particle, in place of the rows behind a wall at d + s/2 + b·s:
    the integrals F, G_n, G_t of a single row, for rows that end where a wall's do not (the
    bodies' rows at a polygon's corners, ``body_rows``). Cached per set of values."""
    key = ("line", float(spacing), float(h), kernel)
    if key not in _TABLES:
        d = np.linspace(0.0, h, _D_STEPS + 1)
        _TABLES[key] = _integrals(d[:, None, None], spacing, h, kernel)
    return _TABLES[key]


def _integrals(y: np.ndarray, spacing: float, h: float, kernel) -> WallTables:
    """The tables of rows at distances ``y`` (_D_STEPS + 1, rows, 1) from the particle, summed
    over the rows: F, G_n, G_t of the module docstring on the (d, u) grid."""
    t = np.linspace(-h, h, _U_STEPS * _FINE + 1)
    r = np.hypot(t[None, None, :], y)
    inside = r < h
    q = np.where(inside, h * h - r * r, 0.0)
    s = np.where(inside, h - r, 0.0)
    rr = np.where(r > 0, r, 1.0)
    slope = gradient_share(r, s, kernel)
    parts = [density_share(q, s, kernel).sum(axis=1), (slope * y / rr).sum(axis=1),
             (slope * (-t[None, None, :]) / rr).sum(axis=1)]
    dt = t[1] - t[0]
    out = []
    for g in parts:
        cum = np.concatenate((np.zeros((y.shape[0], 1)), np.cumsum(0.5 * (g[:, 1:] + g[:, :-1]) * dt, axis=1)), axis=1)
        out.append(cum[:, ::_FINE] / spacing)
    return WallTables(float(h), h / _D_STEPS, 2.0 * h / _U_STEPS, np.ascontiguousarray(np.stack(out, axis=2)))


def _lookup(table: np.ndarray, fd: np.ndarray, fu: np.ndarray) -> np.ndarray:
    """Bilinear reads of the (…, 3) ``table`` at fractional grid coordinates (fd in
    [0, _D_STEPS), fu in [0, _U_STEPS]): (m, 3); the numpy reference of ``_lookup_loop``."""
    k = np.minimum(fd.astype(np.intp), _D_STEPS - 1)
    a = (fd - k)[:, None]
    l = np.minimum(fu.astype(np.intp), _U_STEPS - 1)
    b = (fu - l)[:, None]
    lo = table[k, l] + b * (table[k, l + 1] - table[k, l])
    hi = table[k + 1, l] + b * (table[k + 1, l + 1] - table[k + 1, l])
    return lo + a * (hi - lo)


def _lookup_loop(table, fd, fu):
    """One bilinear read of F, G_n, G_t (``_lookup`` for numba)."""
    k = min(int(fd), _D_STEPS - 1)
    a = fd - k
    l = min(int(fu), _U_STEPS - 1)
    b = fu - l
    lo = table[k, l, 0] + b * (table[k, l + 1, 0] - table[k, l, 0])
    hi = table[k + 1, l, 0] + b * (table[k + 1, l + 1, 0] - table[k + 1, l, 0])
    f = lo + a * (hi - lo)
    lo = table[k, l, 1] + b * (table[k, l + 1, 1] - table[k, l, 1])
    hi = table[k + 1, l, 1] + b * (table[k + 1, l + 1, 1] - table[k + 1, l, 1])
    gn = lo + a * (hi - lo)
    lo = table[k, l, 2] + b * (table[k, l + 1, 2] - table[k, l, 2])
    hi = table[k + 1, l, 2] + b * (table[k + 1, l + 1, 2] - table[k + 1, l, 2])
    return f, gn, lo + a * (hi - lo)


def bound_cover(walls: Colliders, box, spacing: float):
    """Where static shapes lie on the world bounds: (4, m) intervals lo, hi (units along each
    side, y for the left and right sides, x for the top and bottom; padded with empty ones,
    lo > hi) of the edges parallel to a side whose surface lies within a spacing of it. ``box``
    = (x0, y0, x1, y1); the sides are ordered left, right, top, bottom. Along such stretches the
    shape, not the bound, is the wall (its density counts once)."""
    x0, y0, x1, y1 = box
    m = walls.count
    if m == 0:
        return np.zeros((4, 0)), np.zeros((4, 0))
    k = walls.edge_a.shape[1]
    a = walls.edge_a.ravel()
    b = walls.edge_b.ravel()
    e = b - a
    real = (np.arange(k)[None, :] < walls.vertex_counts[:, None]) & (walls.vertex_counts[:, None] >= 2)
    r = walls.radii.repeat(k)
    length = np.abs(e)
    ok = real.ravel() & (length > 0)
    horizontal = np.abs(e.real) >= 0.999 * length  # on the top or bottom
    vertical = np.abs(e.imag) >= 0.999 * length
    sides = []
    for along_a, along_b, across, bound, parallel in ((a.imag, b.imag, a.real, x0, vertical),
                                                       (a.imag, b.imag, a.real, x1, vertical),
                                                       (a.real, b.real, a.imag, y0, horizontal),
                                                       (a.real, b.real, a.imag, y1, horizontal)):
        on = np.flatnonzero(ok & parallel & (np.abs(across - bound) <= r + spacing))
        sides.append((np.minimum(along_a, along_b).take(on) - r.take(on),
                      np.maximum(along_a, along_b).take(on) + r.take(on)))
    width = max(len(lo_) for lo_, _ in sides)
    lo = np.full((4, width), np.inf)
    hi = np.full((4, width), -np.inf)
    for side, (lo_, hi_) in enumerate(sides):
        lo[side, :len(lo_)] = lo_
        hi[side, :len(hi_)] = hi_
    return lo, hi


def _on_bounds(start: np.ndarray, tangent: np.ndarray, radius: np.ndarray, box, spacing: float) -> np.ndarray:
    """Per edge (start point, unit tangent, the shape's radius): whether it lies on a side of
    ``box`` = (x0, y0, x1, y1), parallel to it with its surface within a spacing of it (the rule of
    ``bound_cover``)."""
    x0, y0, x1, y1 = box
    reach = radius + spacing
    horizontal = np.abs(tangent.real) >= 0.999
    vertical = np.abs(tangent.imag) >= 0.999
    return ((horizontal & ((np.abs(start.imag - y0) <= reach) | (np.abs(start.imag - y1) <= reach)))
            | (vertical & ((np.abs(start.real - x0) <= reach) | (np.abs(start.real - x1) <= reach))))


@dataclass
class WallList:
    """One substep's contact list (module docstring), indices in the substep's particle order."""

    pi: np.ndarray
    ci: np.ndarray
    """Contact pairs: particle and collider (within reach + slack of the core at the build)."""
    tp: np.ndarray
    tc: np.ndarray
    """Density triples: particle and collider, for every wall edge whose surface lies within
    h + slack of the particle (a segment's one edge, each of a polygon's edges facing it)."""
    ta: np.ndarray
    tt: np.ndarray
    tn: np.ndarray
    tl: np.ndarray
    tr: np.ndarray
    """Each triple's edge: start point, unit tangent and unit normal towards the particle
    (complex), length and the shape's radius (units)."""
    near: np.ndarray
    """Particles within h + slack of a bound."""
    psi: np.ndarray
    grad: np.ndarray
    scale: np.ndarray
    """(n,) the walls' density sums, gradient (complex) and the factor of the walls' step
    (``pbf.project_density``'s ``wall``): ``density``'s and the iteration's output buffers."""
    tg: np.ndarray
    """Each triple's share of its particle's gradient (complex), for ``credit``."""
    carry: np.ndarray
    """Each triple's share of its particle's last move (complex), through the Chebyshev steps."""
    cover: tuple = None
    """``bound_cover``'s intervals, where a shape lies on a bound (set when ``near`` is not empty)."""

    def __post_init__(self) -> None:
        self._density_args = None
        """The compiled ``density``'s arguments after the positions, bound at its first call
        (the list, its tables and buffers do not change between the iterations)."""

    @classmethod
    def build(cls, walls: Colliders, p: np.ndarray, box, reach: float, particle_radius: float, slack: float,
              backend) -> "WallList":
        """The list for positions ``p`` (complex, the predicted and projected positions), the
        static ``walls`` and the bounds ``box`` (x0, y0, x1, y1); ``reach``: how far from a
        wall's surface its density reaches (h − s/2: the rows behind it lie s/2 deeper). The
        candidates come from the walls' own broadphase (``Colliders.candidates``: boxes grown by
        a radius and half a kernel radius, which is h − s/2 at the default h = 2 s, so no second
        grid is built; at a larger h the walls' density is cut off there)."""
        return cls._of_parts(_parts(walls, p, box, reach, particle_radius, slack, backend), len(p))

    @classmethod
    def _of_parts(cls, parts, n: int) -> "WallList":
        """The list of ``_parts``' arrays, its buffers for ``n`` particles."""
        m = len(parts[2])
        return cls(*parts, np.zeros(n), np.zeros(n, dtype=complex), np.zeros(n), np.zeros(m, dtype=complex),
                   np.zeros(m, dtype=complex), _NO_COVER)

    @classmethod
    def build_for(cls, walls: Colliders, p: np.ndarray, particles: np.ndarray, box, reach: float,
                  particle_radius: float, slack: float, backend, bounds: bool = True) -> "WallList":
        """``build`` for the particles ``particles`` (sorted indices into ``p``) only, its indices
        those of ``p`` and its buffers the length of ``p``; ``bounds`` False leaves the bounds out,
        and the edges lying on them (``bound_cover``'s rule), when the bounds already count
        through ``pbf.bound_rows``."""
        pi, ci, tp, tc, ta, tt, tn, tl, tr, near = _parts(walls, p.take(particles), box, reach, particle_radius,
                                                          slack, backend)
        if not bounds:
            near = near[:0]
            if len(tp):
                keep = np.flatnonzero(~_on_bounds(ta, tt, tr, box, 2.0 * particle_radius))
                tp, tc, ta, tt, tn, tl, tr = (a.take(keep) for a in (tp, tc, ta, tt, tn, tl, tr))
        elif len(near):
            near = particles.take(near)
        if len(pi):
            pi = particles.take(pi)
        if len(tp):
            tp = particles.take(tp)
        return cls._of_parts((pi, ci, tp, tc, ta, tt, tn, tl, tr, near), len(p))

    def restricted(self, rows: np.ndarray) -> "WallList":
        """The density part of this list for the particles ``rows`` (sorted indices) alone,
        renumbered as positions in ``rows``, with buffers of ``len(rows)`` and no contacts: the
        walls' density of a few particles (``pipeline.settle_placed``) without the pass over
        every particle near a wall. Each particle keeps its triples in their order, so its sums
        are the ones ``density`` gives it in the whole list, to the bit."""
        def local(particles):
            at = np.minimum(np.searchsorted(rows, particles), max(len(rows) - 1, 0))
            keep = np.flatnonzero(rows.take(at) == particles) if len(rows) else np.zeros(0, dtype=np.intp)
            return keep, at.take(keep)

        kept, tp = local(self.tp)
        near = local(self.near)[1]
        triples = (a.take(kept) for a in (self.tc, self.ta, self.tt, self.tn, self.tl, self.tr))
        none = np.zeros(0, dtype=np.intp)
        out = WallList._of_parts((none, none, tp, *triples, near), len(rows))
        out.cover = self.cover
        return out

    def project(self, z: np.ndarray, x: np.ndarray, walls: Colliders, particle_radius: float,
                wall_impulse: np.ndarray, per_dt: float, ratio: np.ndarray | None, previous: np.ndarray | None,
                backend) -> None:
        """One projection pass of the list's particles out of the walls (``z`` in place, sides
        from the substep's start ``x``); each push −``per_dt``·Δz (times the particle's mass
        ratio ``ratio``, or None) into ``wall_impulse``; ``previous`` (the Chebyshev iterate,
        or None) moves with the particles."""
        if len(self.pi) == 0:
            return
        loop = backend.kernel(project_loop, (resolve_pairs_loop,))
        if loop is not None:
            loop(z, x, self.pi, self.ci, walls.edge_a, walls.edge_b, walls.edge_n, walls.vertex_counts, walls.radii,
                 walls.solid, float(particle_radius), wall_impulse, float(per_dt),
                 _NO_REAL if ratio is None else ratio, _NO_COMPLEX if previous is None else previous)
            return
        moved, _, hit = walls._resolve(z, x, self.pi, self.ci, particle_radius)
        if len(hit) == 0:
            return
        ph = self.pi.take(hit)
        touched, slot, n_per = np.unique(ph, return_inverse=True, return_counts=True)
        delta = np.zeros(len(touched), dtype=complex)
        np.add.at(delta, slot, moved)
        delta /= n_per
        z[touched] += delta
        if previous is not None:
            previous[touched] += delta
        push = -per_dt * (moved / n_per.take(slot))
        if ratio is not None:
            push *= ratio.take(ph)
        np.add.at(wall_impulse, self.ci.take(hit), push)

    def density(self, z: np.ndarray, tables: WallTables, box, backend):
        """The walls' density sums Ψ_i and gradient Σ (G_n n̂ + G_t t̂) (complex) per particle
        at ``z``, in the list's buffers ``psi``, ``grad`` (zero away from walls); returns
        (``psi``, ``grad``, ``scale``), ``pbf.project_density``'s ``wall``."""
        cover = self.cover
        loop = backend.kernel(density_loop, (_lookup_loop,))
        if loop is not None:
            args = self._density_args
            if args is None or args[0] is not tables:
                self._density_args = args = (tables, self.tp, self.ta, self.tt, self.tn, self.tl, self.tr,
                                             tables.table, tables.h, tables.step_d, tables.step_u, self.near,
                                             np.asarray(box, dtype=float), cover[0], cover[1], self.psi, self.grad,
                                             self.tg)
            loop(z, *args[1:])
            return self.psi, self.grad, self.scale
        psi, grad = self.psi, self.grad
        psi[self.tp] = 0.0
        grad[self.tp] = 0.0
        psi[self.near] = 0.0
        grad[self.near] = 0.0
        if len(self.tp):
            rel = z.take(self.tp) - self.ta
            d = (rel * np.conj(self.tn)).real - self.tr
            u = (rel * np.conj(self.tt)).real
            fd = np.maximum(d, 0.0) / tables.step_d
            fa = (np.clip(-u, -tables.h, tables.h) + tables.h) / tables.step_u
            fb = (np.clip(self.tl - u, -tables.h, tables.h) + tables.h) / tables.step_u
            fd_in = np.minimum(fd, float(_D_STEPS))
            terms = _lookup(tables.table, fd_in, fb) - _lookup(tables.table, fd_in, fa)
            live = fd < _D_STEPS
            ps = np.where(live, terms[:, 0], 0.0)
            g = np.where(live, terms[:, 1] * self.tn + terms[:, 2] * self.tt, 0.0)
            self.tg[:] = g
            np.add.at(psi, self.tp, ps)
            np.add.at(grad, self.tp, g)
        if len(self.near):
            x0, y0, x1, y1 = box
            p = z.take(self.near)
            for side, (d, along, normal) in enumerate(((p.real - x0, p.imag, 1.0), (x1 - p.real, p.imag, -1.0),
                                                      (p.imag - y0, p.real, 1j), (y1 - p.imag, p.real, -1j))):
                # Only the particles within the bound's reach and off its covered stretches read
                # the table (most of the list lies near one bound): the others would add zeros.
                fd = np.maximum(d, 0.0) / tables.step_d
                k = np.flatnonzero(fd < _D_STEPS)
                if len(k) and cover[0].shape[1]:
                    at = along.take(k)[:, None]
                    covered = np.any((cover[0][side][None, :] <= at) & (at <= cover[1][side][None, :]), axis=1)
                    k = k[~covered]
                if len(k) == 0:
                    continue
                terms = _lookup(tables.table, fd.take(k), np.full(len(k), float(_U_STEPS)))
                at = self.near.take(k)
                psi[at] += terms[:, 0]
                grad[at] += terms[:, 1] * normal
        return psi, grad, self.scale

    def credit(self, wall_impulse: np.ndarray, per_dt: float, ratio: np.ndarray | None, weight: float,
               backend) -> None:
        """Give each wall the impulse of its density's push in the iteration just run: a
        particle's walls moved its Jacobi step by c_i Σ_r G_r (``scale``, ``tg``), and the
        Chebyshev step of ``weight`` ω moves it by ω times that plus (ω − 1) times its last move
        (``pbf.chebyshev_weight``), so wall r's share of the move is
        δ_r = ω c_i G_r + (ω − 1) δ_r(last) and its impulse −``per_dt``·δ_r (times the
        particle's mass ratio, or None). The bounds' share goes nowhere, as the bounds clamp's
        does."""
        if len(self.tp) == 0:
            return
        loop = backend.kernel(credit_loop)
        if loop is not None:
            loop(self.tp, self.tc, self.tg, self.scale, self.carry, float(weight), wall_impulse, float(per_dt),
                 _NO_REAL if ratio is None else ratio)
            return
        move = (weight * self.scale.take(self.tp)) * self.tg
        if weight != 1.0:
            move += (weight - 1.0) * self.carry
        self.carry = move
        push = -per_dt * move
        if ratio is not None:
            push *= ratio.take(self.tp)
        np.add.at(wall_impulse, self.tc, push)


def _parts(walls: Colliders, p: np.ndarray, box, reach: float, particle_radius: float, slack: float, backend):
    """``WallList.build``'s arrays: contact pairs, density triples and the particles near a bound
    (``build_loop`` on numba, else ``_build``)."""
    n = len(p)
    loop = backend.kernel(build_loop, (candidates_loop,))
    bounds = np.asarray(box, dtype=float)
    grid = walls._grid() if walls.count and n else None
    if loop is None or n == 0:
        return _build(walls, p, reach, particle_radius, slack, bounds)
    x = np.ascontiguousarray(p.real)
    y = np.ascontiguousarray(p.imag)
    g = grid if grid is not None else _NO_GRID
    x0, x1, y0, y1 = walls._box if grid is not None else g.box
    return loop(p, x, y, g.ox, g.oy, g.cell, g.ncols, g.nrows, g.cell_start, g.cell_items, x0, x1, y0, y1,
                walls.edge_a, walls.edge_b, walls.edge_n, walls.edge_len, walls.vertex_counts, walls.radii,
                particle_radius + slack, reach + slack, bounds)


_NO_REAL = np.zeros(0)
_NO_COMPLEX = np.zeros(0, dtype=complex)
_NO_COVER = (np.zeros((4, 0)), np.zeros((4, 0)))
_NO_GRID = _Grid(1.0, 0.0, 0.0, 0, 0, np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.intp),
                 np.zeros(1, dtype=np.intp), (_NO_REAL,) * 4)
"""A grid of no walls (the compiled build then lists the bounds only)."""


def _core_distance2(walls: Colliders, p: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Squared distance of each point ``p`` to its collider ``c``'s core (numpy)."""
    a = walls.edge_a[c]
    e = walls.edge_b[c] - a
    ee = (e * np.conj(e)).real
    rel = p[:, None] - a
    t = np.clip((rel * np.conj(e)).real / np.where(ee > 0, ee, 1.0), 0.0, 1.0)
    d = rel - t * e
    return (d * np.conj(d)).real.min(axis=1)


def _near_bounds(p: np.ndarray, bounds: np.ndarray, reach: float) -> np.ndarray:
    x0, y0, x1, y1 = bounds
    return np.flatnonzero((p.real - x0 < reach) | (x1 - p.real < reach) | (p.imag - y0 < reach)
                          | (y1 - p.imag < reach))


def _build(walls: Colliders, p: np.ndarray, h: float, particle_radius: float, slack: float, bounds: np.ndarray):
    """The numpy reference of ``build_loop``: the walls' candidates, then the pairs and triples
    (``h`` here is the density's reach)."""
    empty = np.zeros(0, dtype=np.intp)
    none = np.zeros(0, dtype=complex)
    near = _near_bounds(p, bounds, h + slack)
    pi, ci = walls.candidates(p)
    if len(pi) == 0:
        return empty, empty, empty, empty, none, none, none, np.zeros(0), np.zeros(0), near
    dist = np.sqrt(_core_distance2(walls, p.take(pi), ci))
    radii = walls.radii.take(ci)
    keep = np.flatnonzero(dist < radii + particle_radius + slack)
    band = np.flatnonzero((dist < radii + h + slack) & (walls.vertex_counts.take(ci) >= 2))
    bp, bc = pi.take(band), ci.take(band)
    counts = walls.vertex_counts.take(bc)
    kmax = walls.edge_a.shape[1]
    parts = []
    for e in range(kmax):
        real = np.flatnonzero((e == 0) | ((counts >= 3) & (e < counts)))
        if len(real) == 0:
            continue
        pp, cc = bp.take(real), bc.take(real)
        a = walls.edge_a[cc, e]
        n = walls.edge_n[cc, e]
        r = walls.radii.take(cc)
        side = ((p.take(pp) - a) * np.conj(n)).real
        solid = counts.take(real) >= 3
        # A polygon's edge faces outward only; a segment faces the particle's side. An edge of no
        # length (a segment from a point to itself) has no face to carry density.
        ok = np.flatnonzero(~(solid & (side <= -r)) & (np.abs(side) < r + h + slack)
                            & (walls.edge_len[cc, e] > 0))
        nn = np.where(solid | (side >= 0), n, -n).take(ok)
        along = walls.edge_b[cc, e].take(ok) - a.take(ok)
        length = walls.edge_len[cc, e].take(ok)
        rank = real.take(ok) * kmax + e  # the compiled build's order: by pair, then edge
        parts.append((rank, pp.take(ok), cc.take(ok), a.take(ok), along / length, nn, length, r.take(ok)))
    if not parts:
        return pi.take(keep), ci.take(keep), empty, empty, none, none, none, np.zeros(0), np.zeros(0), near
    cols = [np.concatenate(c) for c in zip(*parts)]
    order = np.argsort(cols[0], kind="stable")
    return (pi.take(keep), ci.take(keep), *(c.take(order) for c in cols[1:]), near)


# -- compiled twins (numba, through ``backend.kernel``) -----------------------------------------


def build_loop(p, x, y, ox, oy, cell, ncols, nrows, cell_start, cell_items, bx0, bx1, by0, by1, edge_a, edge_b,
               edge_n, edge_len, counts, radii, contact_reach, band, bounds):
    """``WallList.build``'s pairs, triples and bound particles, for numba: the grid's candidates
    (grouped by particle), kept as a contact pair within ``contact_reach`` + r_c of the core and
    as density triples for each edge within ``band`` + r_c (``_build``'s rules, the same order)."""
    n = p.shape[0]
    if ncols > 0:
        pi, ci = candidates_loop(x, y, ox, oy, cell, ncols, nrows, cell_start, cell_items, bx0, bx1, by0, by1)
    else:
        pi = np.zeros(0, dtype=np.intp)
        ci = np.zeros(0, dtype=np.intp)
    m = pi.shape[0]
    kmax = edge_a.shape[1]
    out_p = np.empty(m, dtype=np.intp)
    out_c = np.empty(m, dtype=np.intp)
    tp = np.empty(m * kmax, dtype=np.intp)
    tc = np.empty(m * kmax, dtype=np.intp)
    ta = np.empty(m * kmax, dtype=np.complex128)
    tt = np.empty(m * kmax, dtype=np.complex128)
    tn = np.empty(m * kmax, dtype=np.complex128)
    tl = np.empty(m * kmax)
    tr = np.empty(m * kmax)
    k = 0
    t = 0
    for r in range(m):
        c = ci[r]
        q = p[pi[r]]
        best = np.inf
        # A segment's second edge is its first reversed: the same distance.
        for e in range(kmax if counts[c] != 2 else 1):
            a = edge_a[c, e]
            ev = edge_b[c, e] - a
            ee = ev.real * ev.real + ev.imag * ev.imag
            rel = q - a
            s = (rel.real * ev.real + rel.imag * ev.imag) / (ee if ee > 0 else 1.0)
            s = min(max(s, 0.0), 1.0)
            dx = rel.real - s * ev.real
            dy = rel.imag - s * ev.imag
            best = min(best, dx * dx + dy * dy)
        dist = math.sqrt(best)
        if dist < radii[c] + contact_reach:
            out_p[k] = pi[r]
            out_c[k] = c
            k += 1
        if dist >= radii[c] + band or counts[c] < 2:
            continue
        solid = counts[c] >= 3
        last = counts[c] if solid else 1
        for e in range(last):
            a = edge_a[c, e]
            nv = edge_n[c, e]
            side = (q.real - a.real) * nv.real + (q.imag - a.imag) * nv.imag
            if solid and side <= -radii[c]:
                continue
            if abs(side) >= radii[c] + band or edge_len[c, e] <= 0.0:
                continue  # out of reach, or an edge of no length (no face)
            tp[t] = pi[r]
            tc[t] = c
            ta[t] = a
            tt[t] = (edge_b[c, e] - a) / edge_len[c, e]
            tn[t] = nv if (solid or side >= 0) else -nv
            tl[t] = edge_len[c, e]
            tr[t] = radii[c]
            t += 1
    near = np.empty(n, dtype=np.intp)
    b = 0
    for i in range(n):
        if x[i] - bounds[0] < band or bounds[2] - x[i] < band or y[i] - bounds[1] < band or bounds[3] - y[i] < band:
            near[b] = i
            b += 1
    return out_p[:k], out_c[:k], tp[:t], tc[:t], ta[:t], tt[:t], tn[:t], tl[:t], tr[:t], near[:b]


def project_loop(z, x, pi, ci, edge_a, edge_b, edge_n, counts, radii, solid, particle_radius, wall_impulse, per_dt,
                 ratio, previous):
    """``WallList.project`` for numba: ``resolve_pairs_loop`` over the list, then per particle
    (its pairs are contiguous: the list is grouped by particle) the mean correction, the
    impulses; ``ratio`` and ``previous`` empty for None."""
    m = pi.shape[0]
    p0 = np.empty(m, dtype=np.complex128)
    for r in range(m):
        p0[r] = x[pi[r]]
    corr, nrm, contact = resolve_pairs_loop(z, p0, pi, ci, edge_a, edge_b, edge_n, counts, radii, solid,
                                            particle_radius)
    track = previous.shape[0] == z.shape[0]
    weighted = ratio.shape[0] == z.shape[0]
    r = 0
    while r < m:
        k = pi[r]
        end = r
        hits = 0
        total = 0j
        while end < m and pi[end] == k:
            if contact[end]:
                hits += 1
                total += corr[end]
            end += 1
        if hits:
            for u in range(r, end):
                if contact[u]:
                    share = corr[u] / hits
                    if weighted:
                        wall_impulse[ci[u]] += ((-per_dt) * share) * ratio[k]
                    else:
                        wall_impulse[ci[u]] += (-per_dt) * share
            move = total / hits
            z[k] += move
            if track:
                previous[k] += move
        r = end


def credit_loop(tp, tc, tg, scale, carry, weight, wall_impulse, per_dt, ratio):
    """``WallList.credit`` for numba (``ratio`` empty for None; ``carry`` in place)."""
    weighted = ratio.shape[0] == scale.shape[0]
    for r in range(tp.shape[0]):
        k = tp[r]
        move = (weight * scale[k]) * tg[r]
        if weight != 1.0:
            move += (weight - 1.0) * carry[r]
        carry[r] = move
        push = (-per_dt) * move
        if weighted:
            push = push * ratio[k]
        wall_impulse[tc[r]] += push


def density_loop(z, tp, ta, tt, tn, tl, tr, table, h, step_d, step_u, near, box, cover_lo, cover_hi, psi, grad,
                 tg):
    """``WallList.density`` for numba: the same sums in the same order, into ``psi``, ``grad``
    (and each triple's gradient into ``tg``)."""
    for r in range(tp.shape[0]):
        psi[tp[r]] = 0.0
        grad[tp[r]] = 0.0
    for r in range(near.shape[0]):
        psi[near[r]] = 0.0
        grad[near[r]] = 0.0
    nd = table.shape[0] - 1
    nu = table.shape[1] - 1
    for r in range(tp.shape[0]):
        k = tp[r]
        rel = z[k] - ta[r]
        n = tn[r]
        t = tt[r]
        d = rel.real * n.real + rel.imag * n.imag - tr[r]
        fd = max(d, 0.0) / step_d
        if fd >= nd:
            tg[r] = 0.0
            continue
        u = rel.real * t.real + rel.imag * t.imag
        fa = (min(max(-u, -h), h) + h) / step_u
        fb = (min(max(tl[r] - u, -h), h) + h) / step_u
        # Bilinear reads of F, G_n, G_t at (fd, fb) minus those at (fd, fa) (``_lookup``).
        i0 = min(int(fd), nd - 1)
        wd = fd - i0
        ja = min(int(fa), nu - 1)
        wa = fa - ja
        jb = min(int(fb), nu - 1)
        wb = fb - jb
        out0 = 0.0
        out1 = 0.0
        out2 = 0.0
        for c in range(3):
            lo = table[i0, jb, c] + wb * (table[i0, jb + 1, c] - table[i0, jb, c])
            hi = table[i0 + 1, jb, c] + wb * (table[i0 + 1, jb + 1, c] - table[i0 + 1, jb, c])
            v = lo + wd * (hi - lo)
            lo = table[i0, ja, c] + wa * (table[i0, ja + 1, c] - table[i0, ja, c])
            hi = table[i0 + 1, ja, c] + wa * (table[i0 + 1, ja + 1, c] - table[i0 + 1, ja, c])
            v -= lo + wd * (hi - lo)
            if c == 0:
                out0 = v
            elif c == 1:
                out1 = v
            else:
                out2 = v
        psi[k] += out0
        g = out1 * n + out2 * t
        tg[r] = g
        grad[k] += g
    full = table.shape[1] - 1.0
    for r in range(near.shape[0]):
        k = near[r]
        q = z[k]
        for side in range(4):
            if side == 0:
                d = q.real - box[0]
                along = q.imag
                normal = 1.0 + 0.0j
            elif side == 1:
                d = box[2] - q.real
                along = q.imag
                normal = -1.0 + 0.0j
            elif side == 2:
                d = q.imag - box[1]
                along = q.real
                normal = 1.0j
            else:
                d = box[3] - q.imag
                along = q.real
                normal = -1.0j
            fd = max(d, 0.0) / step_d
            if fd >= nd:
                continue
            covered = False
            for m in range(cover_lo.shape[1]):
                if cover_lo[side, m] <= along <= cover_hi[side, m]:
                    covered = True
                    break
            if covered:
                continue
            f1, n1, _ = _lookup_loop(table, fd, full)
            psi[k] += f1
            grad[k] += n1 * normal
