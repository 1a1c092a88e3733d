"""The bodies' share of the PBF density: the rest lattice's rows inside each body shape.

A particle next to a body misses the neighbours whose place the body takes, so its density is
low and PBF's constraint (which corrects only compression) gives it no pressure. Without the
rows, water packs against a body tighter than the lattice (15 particles in a row under a floating
box 60 px wide where the lattice holds 10), a film under a heavy body is squeezed in from the
sides and carries the body like a solid, and light particles against a body's sides are held
there by the water's pressure: oil creeps down a floating body's sides, and a body of 0.9 ρ0
under an oil layer sinks until its bottom is 35 px below the interface where two-layer
Archimedes gives 18 (with the rows: 18.3, ``benchmarks/fluid_targets.py --only layers``).

So each body shape counts, in the density of every particle near its surface (within
h − spacing/2: farther out no row lies within h), the rows of the rest lattice that would fill
it, as the world bounds do (``pbf.bound_rows``; Akinci et al. 2012, "Versatile rigid-fluid
coupling for incompressible SPH", give a body's boundary particles the same role, and Macklin
et al. 2014, "Unified particle physics", §7.1, count solid particles in the fluid's density).
A circle's or a segment's surface is taken as flat at the particle's nearest point: at
distance d along the outward normal n̂ the rows add Ψ(d) to the particle's density sum and
G(d) n̂ to its constraint gradient, so its λ is that of a particle in the bulk. Only rows inside
the shape count: a row at depth spacing/2 + b·spacing belongs to a shape thicker than that.

A polygon's rows belong to its faces, and each face's rows end at its corners, as the walls'
density ends at each edge's end points (``wall_list``): the polygon's inside splits along the
bisectors of its corners into one region per face (``face_cuts``), and across it between
opposite faces (``row_share``), and each face holds the lattice's rows behind it in its region,
each row averaged along the face (a line of 1/spacing particles per unit length,
``wall_list.line_tables``), read at the row's signed distance from the particle. The rows of all
faces then fill the polygon once. A flat face through the nearest point instead reaches past a
corner into the water beside the face: a particle just outside a box's corner counted the rows
of a half plane through that corner, 0.12 of the lattice's sum where the lattice inside the box
holds 0.04, and the particles under a face's ends counted rows beyond the face's end. Between
those phantom rows a heavy box resting on one row leaned on a corner (7–10° tilts), and a film
of three rows stayed under a box of 1.5 ρ0 (``benchmarks/fluid_targets.py --only bodies``).
Against the lattice inside a 48 × 24 px box, over the particles around one corner, the faces'
rows are off by 0.95 % of the bulk lattice's sum on average (3.4 % at most; the flat face 2.9 %
and 25 %). Far from the corners a face's averaged row gives a particle of the rest lattice a
radius from it 0.9988 ρ0 (the lattice's rows summed in line with the particle: ρ0).

The rows move nobody: a particle pushed towards a body by its neighbours' λ reaches the body's
surface and the contact projection puts it back, and that projection is what gives the body its
impulse (``coupling``), so momentum stays exact and friction acts on every particle the water
presses against a body. Mirroring the particle's λ onto the rows instead (Akinci's pressure
mirroring, a push 2 λ G n̂ with its reaction on the body) pushes too hard at a face: in a column
λ grows with depth, and the mirror gives the rows inside the body the λ of the row below them.
Measured with a box held at a fixed depth in still water, the water's force on it was then
6.7 % steeper with depth than ρ0·g, and floating boxes rode 2 px high (0.9 ρ0 under oil: 10 px
high).

A particle's frames are found once per substep (``frames``); during the iterations a flat
surface's distance follows the particle's own move along n̂, and a polygon's faces are measured
from the particle's position.

The same search lists the particles within h of a body (``film_reach``): those of them near a
static wall or a bound also count the walls' rows (``wall_list``, ``pipeline._walls_by_bodies``).
Between a heavy body and a floor that counts nothing, the film's row on the floor is under-dense
and has no pressure, packs tighter than the lattice along the floor (9 particles where 6 fit
under a box 48 px wide) and carries the row above it, and the body rests on two rows. With the
floor's rows counted too, a 2 ρ0 box 48 × 24 px in water 20 spacings deep rests flat on one row,
1.01–1.03 spacings above the floor: the row's diameter and the fraction of a pixel the contact
projection holds it above the row (``benchmarks/fluid_targets.py --only body``; two rows
without the floor's rows).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from liquidplay.fluid.boundary import Colliders, edge_frames
from liquidplay.fluid.neighbors import CellIndex
from liquidplay.fluid.kernels import density_share, gradient_share
from liquidplay.fluid.pbf import lattice_beyond_wall
from liquidplay.fluid.wall_list import _lookup, line_tables

__all__ = ["BodyRows", "Faces", "Frames", "face_cuts", "face_shapes", "faces_of", "row_share", "rows_inside", "row_tables"]


def row_tables(spacing: float, h: float, samples: int = 64, kernel=None):
    """The rest lattice's rows beyond a flat surface, seen from a particle at distance d in
    [0, h] from it, for shapes holding 0, 1, 2, … rows: (step, Ψ, G) with Ψ[b, k] and G[b, k]
    the sums of (h² − r²)³ and (h − r)² (d_⊥/r) over the lattice points (columns a·spacing, rows
    spacing/2 + c·spacing for c < b, ``pbf.lattice_beyond_wall``) at d = k·step, as
    ``pbf.bound_rows`` sums all of them (another ``kernels.PbfKernel``'s density and gradient
    shares in their place: ``pbf.density_share``, ``pbf.gradient_share``)."""
    step, dy, r, q, s = lattice_beyond_wall(spacing, h, samples)
    per_row_psi = density_share(q, s, kernel).sum(axis=2)  # (samples + 1, rows)
    per_row_g = (gradient_share(r, s, kernel) * dy / r).sum(axis=2)
    psi = np.zeros((dy.shape[1] + 1, samples + 1))
    g = np.zeros((dy.shape[1] + 1, samples + 1))
    psi[1:] = np.cumsum(per_row_psi, axis=1).T
    g[1:] = np.cumsum(per_row_g, axis=1).T
    return step, psi, g


def rows_inside(local: np.ndarray, counts: np.ndarray, radii: np.ndarray, spacing: float, most: int) -> np.ndarray:
    """Per shape (padded core vertices ``local`` (m, K) complex, ``counts`` real vertices,
    ``radii``): how many lattice rows lie inside it, those at depth spacing/2 + b·spacing below
    its thickness T (the narrowest width of a polygon's core plus 2 r; 2 r for a segment or a
    circle), at most ``most``."""
    m = len(counts)
    thickness = 2.0 * np.asarray(radii, dtype=float)
    for c in range(m):  # once per shape when the bodies are selected, not per particle
        k = int(counts[c])
        if k < 3:
            continue
        v = local[c, :k]
        e = np.roll(v, -1) - v
        n = -1j * e / np.where(np.abs(e) > 0, np.abs(e), 1.0)
        widths = np.abs(((v[None, :] - v[:, None]) * np.conj(n)[:, None]).real).max(axis=1)
        thickness[c] += float(widths[np.abs(e) > 0].min()) if np.any(np.abs(e) > 0) else 0.0
    return np.clip(np.floor((thickness - 0.5 * spacing) / spacing).astype(np.intp) + 1, 0, most)


@dataclass
class Faces:
    """The bodies' polygon faces for their rows, per shape (m) and edge (K, padded as
    ``boundary.edge_frames`` pads): each face's rows lie behind it and end where its corners'
    bisectors cross them (``face_cuts``)."""

    start: np.ndarray
    """(m, K) complex start vertex of each edge of the core."""
    tangent: np.ndarray
    """(m, K) complex unit tangent (start to end)."""
    normal: np.ndarray
    """(m, K) complex outward unit normal."""
    length: np.ndarray
    """(m, K) length (units), 0 for padding (a shape that is no polygon is not read)."""
    cut_start: np.ndarray
    cut_end: np.ndarray
    """(m, K) tan(θ/2) at the edge's start and end vertex, θ the turn between the two edges
    meeting there (1 at a square corner): a row at depth e behind the core's edge runs from
    e·cut_start to length − e·cut_end along it."""
    half: np.ndarray
    """(m, K) half the shape's width across each edge, from its surface (units): the rows of
    an edge fill the shape to its middle, the opposite edge's the rest (``row_share``)."""
    radius: np.ndarray
    """(m,) the shape's radius (units)."""
    polygon: np.ndarray
    """(m,) bool: a polygon (3 vertices or more); the others' rows are flat (``row_tables``)."""


def face_cuts(tangent: np.ndarray, length: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per edge of padded convex polygons ((m, K) unit tangents, lengths, real vertex
    ``counts``): tan(θ/2) at its start and end vertex, θ the angle the outline turns there.

    A convex polygon's interior splits into one region per edge along the bisectors of its
    corners (the points nearer that edge than any other): the rest lattice's row at depth e
    behind an edge belongs to it between the two bisectors, from e·tan(θ_a/2) after its start
    to e·tan(θ_b/2) before its end. The rows of all edges then fill the polygon once, as the
    lattice does, and no row reaches past a corner into the water beside the face."""
    m, k = tangent.shape
    idx = np.arange(k)[None, :]
    cnt = np.maximum(counts, 1)[:, None]
    prev = tangent[np.arange(m)[:, None], (idx - 1) % cnt]
    nxt = tangent[np.arange(m)[:, None], (idx + 1) % cnt]

    def half_turn(t0, t1):
        cross = np.abs((np.conj(t0) * t1).imag)
        dot = (np.conj(t0) * t1).real
        return np.where(1.0 + dot > 1e-9, cross / np.maximum(1.0 + dot, 1e-9), 1e9)

    real = (idx < counts[:, None]) & (length > 0)
    return np.where(real, half_turn(prev, tangent), 0.0), np.where(real, half_turn(tangent, nxt), 0.0)


def face_shapes(verts: np.ndarray, counts: np.ndarray, radii: np.ndarray):
    """What a pose does not change of each polygon's faces (padded core vertices ``verts`` (m, K)
    complex in any frame, real vertex ``counts``, ``radii``): the corners' cuts at each edge's
    start and end (``face_cuts``), half the shape's width across each edge from its surface (the
    farthest vertex behind the edge's line), each edge's tangent as a turn of its outward normal
    (±i; 0 for padding) and whether the shape is a polygon. Once per set of shapes
    (``BodyCoupling``)."""
    a, b, n, length = edge_frames(verts, counts)
    tangent = (b - a) / np.where(length > 0, length, 1.0)
    cut_start, cut_end = face_cuts(tangent, length, counts)
    depth = ((a[:, :, None] - verts[:, None, :]) * np.conj(n)[:, :, None]).real
    half = 0.5 * depth.max(axis=2) + np.asarray(radii, dtype=float)[:, None]
    return cut_start, cut_end, half, tangent * np.conj(n), counts >= 3


def faces_of(bodies: Colliders, shapes=None) -> Faces:
    """The ``Faces`` of the bodies' colliders at their poses now; ``shapes``: their
    ``face_shapes`` (computed here when None)."""
    radius = np.asarray(bodies.radii, dtype=float)
    cut_start, cut_end, half, turn, polygon = (face_shapes(bodies.verts, bodies.vertex_counts, radius)
                                               if shapes is None else shapes)
    return Faces(bodies.edge_a, bodies.edge_n * turn, bodies.edge_n, bodies.edge_len, cut_start, cut_end, half,
                 radius, polygon)


def row_share(half, depth, spacing):
    """The share (0 to 1) of the rest lattice's row at ``depth`` behind a face (units) that the
    face holds when it holds the lattice to ``half`` deep: the row stands for the lattice within
    spacing/2 of it, so a shape of any thickness holds its own mass (a plank 8 px thick 8/6 of a
    row: two thirds of a row from each face)."""
    return np.clip((half - depth) / spacing + 0.5, 0.0, 1.0)


@dataclass
class Frames:
    """The (particle, body shape) pairs of one substep within ``BodyRows.reach`` of the shape's
    surface."""

    particle: np.ndarray
    """(m,) intp particle index."""
    collider: np.ndarray
    """(m,) intp index of the shape in the bodies' ``Colliders``."""
    rows: np.ndarray
    """(m,) intp the shape's rows inside it (``rows_inside``)."""
    distance: np.ndarray
    """(m,) distance (units) of the particle from the surface when found, negative inside."""
    normal: np.ndarray
    """(m,) complex outward unit normal of the surface at the particle's nearest point."""
    anchor: np.ndarray
    """(m,) complex the particle's position when found."""
    faces: Faces | None = None
    """The shapes' faces (polygons' rows end at their corners), or None: every shape's rows flat
    at the particle's nearest point."""


class BodyRows:
    """The rows of the bodies' shapes for a PBF fluid of ``spacing`` and kernel support ``h``."""

    def __init__(self, spacing: float, h: float, kernel=None) -> None:
        self.spacing = float(spacing)
        self.h = float(h)
        self.step, self.psi, self.g = row_tables(self.spacing, self.h, kernel=kernel)
        self.line = line_tables(self.spacing, self.h, kernel)
        """One row's integrals (``wall_list.line_tables``): a polygon face's rows, each ending at
        the face's corners."""
        self.reach = self.h - 0.5 * self.spacing
        """How far from a surface its rows count (units): the nearest row lies spacing/2 inside it,
        so a particle farther than h − spacing/2 has none within h."""
        self.most = self.psi.shape[0] - 1
        self.film_reach = self.h
        """How far from a surface a particle counts as near the body (units): a particle between a
        body and a wall within h of both is in the film the body rests on, and it counts the walls'
        density as well as the body's rows (``film``)."""

    def frames(self, bodies: Colliders, rows: np.ndarray, z: np.ndarray, index: CellIndex,
               film: np.ndarray | None = None, shapes=None) -> tuple[Frames | None, np.ndarray]:
        """The frames of particles ``z`` (complex, in ``index``'s order) within ``reach`` of a shape
        of ``bodies`` holding rows (``rows`` per shape), or None when there are none; and, from the
        same search, the particles within ``film_reach`` of a shape holding rows that ``film``
        flags ((m,) bool, or None for none; sorted indices): those that count the walls' density
        (``pipeline._walls_by_bodies``). ``shapes``: the shapes' ``face_shapes``, or None to
        compute them."""
        none = np.zeros(0, dtype=np.intp)
        if bodies is None or bodies.count == 0 or len(z) == 0:
            return None, none
        pi, ci, distance, normal, listed = bodies.surface_frames(z, index, self.reach, rows, film, self.film_reach)
        if len(pi) == 0:
            return None, listed
        return Frames(pi, ci, rows.take(ci), distance, normal, z.take(pi), faces_of(bodies, shapes)), listed

    def sums(self, f: Frames, z: np.ndarray, backend=None) -> tuple[np.ndarray, np.ndarray]:
        """Per frame at the particles' positions ``z`` now: the rows' Ψ and their gradient
        (complex), the sums ``pbf.project_density`` carries without their kernel constants. A
        circle's or segment's rows are flat at the particle's nearest point (``row_tables``,
        the distance following the particle's move along the normal); a polygon's are each
        face's rows, ending at its corners (``Faces``, ``face_sums``). On the numba backend one
        compiled call (``sums_loop``)."""
        faces = f.faces
        loop = None if backend is None or faces is None else backend.kernel(sums_loop, (_bilinear,))
        if loop is not None:
            return loop(z, f.particle, f.collider, f.rows, f.distance, f.normal, f.anchor, self.step, self.psi,
                        self.g, faces.polygon, faces.start, faces.tangent, faces.normal, faces.length,
                        faces.cut_start, faces.cut_end, faces.half, faces.radius, self.line.table, self.h, self.line.step_d,
                        self.line.step_u, self.spacing)
        d = f.distance + ((z.take(f.particle) - f.anchor) * np.conj(f.normal)).real
        t = np.clip(d / self.step, 0.0, None)
        last = self.psi.shape[1] - 1
        e = np.minimum(t.astype(np.intp), last - 1)
        frac = np.minimum(t - e, 1.0)
        b = f.rows
        psi = self.psi[b, e] + frac * (self.psi[b, e + 1] - self.psi[b, e])
        g = self.g[b, e] + frac * (self.g[b, e + 1] - self.g[b, e])
        beyond = t >= last
        if np.any(beyond):
            psi[beyond] = 0.0
            g[beyond] = 0.0
        g = g * f.normal
        if faces is not None:
            poly = np.flatnonzero(faces.polygon.take(f.collider))
            if len(poly):
                psi[poly], g[poly] = self.face_sums(faces, z.take(f.particle.take(poly)), f.collider.take(poly),
                                                    f.rows.take(poly))
        return psi, g

    def face_sums(self, faces: Faces, p: np.ndarray, c: np.ndarray, rows: np.ndarray):
        """Ψ and gradient (complex) at points ``p`` of the rows of polygons ``c`` (``rows`` each,
        at depths s/2 + b·s behind each face and ending at its corners' bisectors): per face and
        row, the line integrals of ``wall_list.line_tables`` between the row's two ends, at the
        row's signed distance y from the point (the gradient G_n along the face's normal turns
        with the sign of y, G_t along its tangent does not), each row weighted by its share
        (``row_share``)."""
        tables = self.line
        table, h = tables.table, tables.h
        a = faces.start[c]
        rel = p[:, None] - a
        d = (rel * np.conj(faces.normal[c])).real - faces.radius.take(c)[:, None]
        u = (rel * np.conj(faces.tangent[c])).real
        length = faces.length[c]
        psi = np.zeros(len(p))
        grad = np.zeros(len(p), dtype=complex)
        k = a.shape[1]
        for b in range(self.most):
            depth = self.spacing * (0.5 + b)
            e = np.maximum(depth - faces.radius.take(c), 0.0)[:, None]
            lo = e * faces.cut_start[c]
            hi = length - e * faces.cut_end[c]
            y = d + depth
            share = row_share(faces.half[c], depth, self.spacing)
            live = np.flatnonzero(((rows > b)[:, None] & (length > 0) & (hi > lo) & (np.abs(y) < h)
                                   & (share > 0.0)).ravel())
            if len(live) == 0:
                continue
            yl = np.abs(y.ravel().take(live))
            ul = u.ravel().take(live)
            fd = yl / tables.step_d
            fa = (np.clip(lo.ravel().take(live) - ul, -h, h) + h) / tables.step_u
            fb = (np.clip(hi.ravel().take(live) - ul, -h, h) + h) / tables.step_u
            terms = _lookup(table, fd, fb) - _lookup(table, fd, fa)
            terms *= share.ravel().take(live)[:, None]
            side = np.sign(y.ravel().take(live))
            g = side * terms[:, 1] * faces.normal[c].ravel().take(live) + terms[:, 2] * faces.tangent[c].ravel().take(live)
            frame = live // k
            psi += np.bincount(frame, terms[:, 0], len(p))
            np.add.at(grad, frame, g)
        return psi, grad


def _bilinear(table, i0, wd, fu, nu):
    """The table's (F, G_n, G_t) at row ``i0`` + ``wd`` and column ``fu`` (in [0, nu]), read
    bilinearly (``wall_list._lookup_loop``'s arithmetic), for ``sums_loop``. Its own copy, in the
    loop's file: numba's disk cache notices edits to the loop's own file only
    (``backend.compiled_loop``)."""
    j = min(int(fu), nu - 1)
    w = fu - j
    lo = table[i0, j, 0] + w * (table[i0, j + 1, 0] - table[i0, j, 0])
    hi = table[i0 + 1, j, 0] + w * (table[i0 + 1, j + 1, 0] - table[i0 + 1, j, 0])
    f = lo + wd * (hi - lo)
    lo = table[i0, j, 1] + w * (table[i0, j + 1, 1] - table[i0, j, 1])
    hi = table[i0 + 1, j, 1] + w * (table[i0 + 1, j + 1, 1] - table[i0 + 1, j, 1])
    gn = lo + wd * (hi - lo)
    lo = table[i0, j, 2] + w * (table[i0, j + 1, 2] - table[i0, j, 2])
    hi = table[i0 + 1, j, 2] + w * (table[i0 + 1, j + 1, 2] - table[i0 + 1, j, 2])
    return f, gn, lo + wd * (hi - lo)


def sums_loop(z, particle, collider, rows, distance, normal, anchor, step, flat_psi, flat_g, polygon, start, tangent,
              face_normal, length, cut_start, cut_end, half, radius, table, h, step_d, step_u, spacing):
    """``BodyRows.sums`` for numba: per frame the flat rows of a circle or segment, or each face's
    rows of a polygon (``BodyRows.face_sums``), in the same arithmetic. Returns (Ψ, gradient)."""
    m = particle.shape[0]
    psi = np.zeros(m)
    grad = np.zeros(m, dtype=np.complex128)
    last = flat_psi.shape[1] - 1
    kmax = start.shape[1]
    nd = table.shape[0] - 1
    nu = table.shape[1] - 1
    most = flat_psi.shape[0] - 1
    for r in range(m):
        c = collider[r]
        p = z[particle[r]]
        b_rows = rows[r]
        if not polygon[c]:
            nr = normal[r]
            dz = p - anchor[r]
            t = (distance[r] + (dz.real * nr.real + dz.imag * nr.imag)) / step
            if t < 0.0:
                t = 0.0
            if t >= last:
                continue
            e = min(int(t), last - 1)
            f = min(t - e, 1.0)
            psi[r] = flat_psi[b_rows, e] + f * (flat_psi[b_rows, e + 1] - flat_psi[b_rows, e])
            gs = flat_g[b_rows, e] + f * (flat_g[b_rows, e + 1] - flat_g[b_rows, e])
            grad[r] = complex(gs * nr.real, gs * nr.imag)
            continue
        for k in range(kmax):
            ln = length[c, k]
            if ln <= 0.0:
                continue
            rel = p - start[c, k]
            n = face_normal[c, k]
            tg = tangent[c, k]
            d = rel.real * n.real + rel.imag * n.imag - radius[c]
            if d >= h - 0.5 * spacing or d + half[c, k] + 0.5 * spacing <= -h:
                continue  # no row of this face within h
            u = rel.real * tg.real + rel.imag * tg.imag
            for b in range(min(b_rows, most)):
                depth = spacing * (0.5 + b)
                y = d + depth
                share = min(max((half[c, k] - depth) / spacing + 0.5, 0.0), 1.0)
                if abs(y) >= h or share <= 0.0:
                    continue
                e = max(depth - radius[c], 0.0)
                wa = e * cut_start[c, k] - u
                wb = ln - e * cut_end[c, k] - u
                if wb <= wa or wb <= -h or wa >= h:
                    continue  # the row is empty or lies out of reach along the face
                fd = abs(y) / step_d
                i0 = min(int(fd), nd - 1)
                wd = fd - i0
                # The integrals from the row's start to its end (``face_sums``): at an end beyond
                # h along the face the table's edge (0 before the particle, the whole row after).
                if wb >= h:
                    f = table[i0, nu, 0] + wd * (table[i0 + 1, nu, 0] - table[i0, nu, 0])
                    gn = table[i0, nu, 1] + wd * (table[i0 + 1, nu, 1] - table[i0, nu, 1])
                    gt = table[i0, nu, 2] + wd * (table[i0 + 1, nu, 2] - table[i0, nu, 2])
                else:
                    f, gn, gt = _bilinear(table, i0, wd, (wb + h) / step_u, nu)
                if wa > -h:
                    fa, gna, gta = _bilinear(table, i0, wd, (wa + h) / step_u, nu)
                    f -= fa
                    gn -= gna
                    gt -= gta
                side = 1.0 if y > 0 else (-1.0 if y < 0 else 0.0)
                psi[r] += share * f
                grad[r] += (side * (share * gn)) * n + (share * gt) * tg
    return psi, grad
