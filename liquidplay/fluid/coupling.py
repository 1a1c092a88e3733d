"""Two-way coupling between the fluid and the dynamic and kinematic bodies of a pymunk Space.

Within one ``Fluid.step`` the bodies are advanced *inside the fluid* at their current velocities,
substep by substep (a kinematic paddle is where its velocity takes it; a dynamic body also feels
the water's impulses at once). At each substep:

1. ``colliders()`` builds the bodies' shapes at the substep's end pose as rounded convex polygons (vectorised,
   from shape outlines cached in body frames) with the *start transform* of the previous pose, so
   that the projection decides sides in each body's own frame and is tunnel-proof for fast movers
   (LiquidFun's SolveCollision does the same with ``m_xf0``);
2. ``collide`` projects the particles out of them and records every contact's displacement;
   the fluid's friction/restitution fix adds its velocity change. Both become the impulse m·Δv
   each particle received, whose opposite, with its angular part r × J, is summed per body
   (Newton's third law: momentum leaves the fluid exactly as it enters the body). The
   candidates come from the fluid's own ``CellIndex`` (the sorted cell keys of its pair
   search): each body scans the key ranges its box covers, so 50 bodies in 5,000 particles
   cost what their ~1,500 candidate pairs cost, not a pass over every particle;
3. ``end_substep`` applies the summed impulse to the bodies' velocities at once, solving a small
   contact-mass system per body so that the touching particles share the velocity change along
   their normals (an inelastic contact: a body lighter than its wet layer stays stable), and the
   next substep sees the body moving away.

Each step sweeps from the bodies' actual poses at its start (pymunk's, after the last
``space.step``). With numba (the fluid's backend) the per-substep work runs as the compiled
loops of this module and of ``boundary``; the numpy code beside them is the reference, and a test
checks that both give the same step.

``end_step`` writes the velocities back to pymunk once; ``space.step`` (after the fluid, see
``liquidplay.world``) then moves the bodies along them. Buoyancy, drag, being carried by a
current and torque are not modelled separately: they are these impulses.

Which shapes take part is pymunk's own rule: ``shape.filter`` against ``FluidDef.filter``
(``filters_collide``), sensors detect particles without pushing them.
"""

from __future__ import annotations

import math

import numpy as np
import pymunk

try:
    import pymunk.batch as _batch
except ImportError:  # pymunk without the batch module: read the bodies one by one
    _batch = None
try:  # the Chipmunk functions pymunk's own properties call (a property costs 2-4x the call)
    from pymunk._chipmunk_cffi import lib as _chipmunk
except ImportError:
    _chipmunk = None

from liquidplay.fluid.backend import NUMPY
from liquidplay.fluid.body_rows import BodyRows, face_shapes, rows_inside
from liquidplay.fluid.boundary import Colliders, edge_frames, shape_outline

__all__ = ["BodyCoupling", "FluidContacts", "filters_collide"]


def filters_collide(a: pymunk.ShapeFilter, b: pymunk.ShapeFilter) -> bool:
    """pymunk's rule for whether shapes with filters ``a`` and ``b`` collide.

    >>> filters_collide(pymunk.ShapeFilter(), pymunk.ShapeFilter())
    True
    >>> filters_collide(pymunk.ShapeFilter(categories=0b01), pymunk.ShapeFilter(mask=0b10))
    False
    >>> filters_collide(pymunk.ShapeFilter(group=3), pymunk.ShapeFilter(group=3))
    False
    """
    if a.group != 0 and a.group == b.group:
        return False
    return (a.categories & b.mask) != 0 and (b.categories & a.mask) != 0


def body_poses_loop(pos, rot, cog_local, vel, w, dt, owner, local, edge_a, edge_b, edge_n, reach, radii,
                    margin):
    """``BodyCoupling.colliders``' geometry as loops, for numba: advance each body (pose ``pos``,
    ``rot``) about its centre of gravity by ``dt``, then place every shape's cached local outline
    and edge frames at the new pose, with its start transform, sweep and inflated box.
    The same formulas as the numpy path of ``colliders``."""
    nb = pos.shape[0]
    m, kmax = local.shape
    pos1 = np.empty(nb, dtype=np.complex128)
    rot1 = np.empty(nb, dtype=np.complex128)
    cog_world = np.empty(nb, dtype=np.complex128)
    for b in range(nb):
        cog0 = pos[b] + rot[b] * cog_local[b]
        rot1[b] = rot[b] * np.exp(1j * w[b] * dt)
        pos1[b] = cog0 + vel[b] * dt - rot1[b] * cog_local[b]
        cog_world[b] = pos1[b] + rot1[b] * cog_local[b]
    start_rot = np.empty(m, dtype=np.complex128)
    start_shift = np.empty(m, dtype=np.complex128)
    sweep = np.empty(m)
    verts = np.empty((m, kmax), dtype=np.complex128)
    ea = np.empty((m, kmax), dtype=np.complex128)
    eb = np.empty((m, kmax), dtype=np.complex128)
    en = np.empty((m, kmax), dtype=np.complex128)
    x0 = np.empty(m)
    x1 = np.empty(m)
    y0 = np.empty(m)
    y1 = np.empty(m)
    for c in range(m):
        b = owner[c]
        r = rot1[b]
        p = pos1[b]
        rel = r / rot[b]
        start_rot[c] = rel
        start_shift[c] = p - rel * pos[b]
        sweep[c] = abs(p - pos[b]) + abs(r - rot[b]) * reach[c]
        lo_x = np.inf
        hi_x = -np.inf
        lo_y = np.inf
        hi_y = -np.inf
        for k in range(kmax):
            v = local[c, k] * r + p
            verts[c, k] = v
            ea[c, k] = edge_a[c, k] * r + p
            eb[c, k] = edge_b[c, k] * r + p
            en[c, k] = edge_n[c, k] * r
            lo_x = min(lo_x, v.real)
            hi_x = max(hi_x, v.real)
            lo_y = min(lo_y, v.imag)
            hi_y = max(hi_y, v.imag)
        pad = radii[c] + margin + sweep[c]
        x0[c] = lo_x - pad
        x1[c] = hi_x + pad
        y0[c] = lo_y - pad
        y1[c] = hi_y + pad
    return pos1, rot1, cog_world, start_rot, start_shift, sweep, verts, ea, eb, en, (x0, x1, y0, y1)


def particle_impulses_loop(collider, impulse, point, owner_of, cog_world, impulses, j, tau):
    """``BodyCoupling.add_particle_impulses`` as one loop, for numba (same sums, in order)."""
    for k in range(collider.shape[0]):
        c = collider[k]
        b = owner_of[c]
        jb = -impulse[k]
        arm = point[k] - cog_world[b]
        impulses[c] += jb
        j[b] += jb
        tau[b] += arm.real * jb.imag - arm.imag * jb.real


def contact_share_loop(touching, first, owner, points, normals, cog_world, inv_m, inv_i, j, tau, m,
                       velocities, impulses, vel, w, ratio):
    """``BodyCoupling.end_substep`` as loops over the touching particles and the bodies, for
    numba: the same contact-mass system per body, solved by Gaussian elimination (it is symmetric
    positive definite). Each particle's mass is ``m`` times its ``ratio`` unless that is empty.
    Updates ``velocities``, ``impulses``, ``vel`` and ``w`` in place."""
    nb = inv_m.shape[0]
    n = touching.shape[0]
    weighted = ratio.shape[0] == n
    a = np.zeros((nb, 3, 3))
    for p in range(n):
        t = touching[p]
        if t < first:
            continue
        b = owner[t - first]
        nx = normals[p].real
        ny = normals[p].imag
        r = points[p] - cog_world[b]
        g = (nx, ny, r.real * ny - r.imag * nx)
        mp = m * ratio[p] if weighted else m
        for row in range(3):
            for col in range(3):
                a[b, row, col] += mp * g[row] * g[col]
    u = np.zeros((nb, 3))
    for b in range(nb):
        if inv_m[b] <= 0.0:
            continue  # kinematic (or massless) bodies are not moved by the water
        spins = inv_i[b] > 0.0
        a[b, 0, 0] += 1.0 / inv_m[b]
        a[b, 1, 1] += 1.0 / inv_m[b]
        rhs = np.array((j[b].real, j[b].imag, tau[b] if spins else 0.0))
        if spins:
            a[b, 2, 2] += 1.0 / inv_i[b]
        else:
            for k in range(3):
                a[b, 2, k] = 0.0
                a[b, k, 2] = 0.0
            a[b, 2, 2] = 1.0
        mat = a[b].copy()
        for k in range(3):  # forward elimination
            for row in range(k + 1, 3):
                f = mat[row, k] / mat[k, k]
                for col in range(k, 3):
                    mat[row, col] -= f * mat[k, col]
                rhs[row] -= f * rhs[k]
        for k in range(2, -1, -1):  # back substitution
            acc = rhs[k]
            for col in range(k + 1, 3):
                acc -= mat[k, col] * u[b, col]
            u[b, k] = acc / mat[k, k]
        vel[b] += complex(u[b, 0], u[b, 1])
        w[b] += u[b, 2]
    for p in range(n):
        t = touching[p]
        if t < first:
            continue
        b = owner[t - first]
        nrm = normals[p]
        r = points[p] - cog_world[b]
        along = nrm.real * u[b, 0] + nrm.imag * u[b, 1] + (r.real * nrm.imag - r.imag * nrm.real) * u[b, 2]
        share = along * nrm
        velocities[p] += share
        impulses[t - first] -= (m * ratio[p] if weighted else m) * share


def body_contacts_loop(z, pi, ci, correction, contact_normal, owner_of, friction, vel, w, cog_world, radius, per_dt,
                       mu_scale, first, normal, mu, impulses, j, tau, ratio):
    """The end of ``BodyCoupling.collide`` as loops over the contacts (particle ``pi``, collider
    ``ci``, ``correction``, ``contact_normal``), for numba: move each particle by the mean of its
    contacts' corrections, then record every contact (normal, μ, touched shape, the body's
    velocity at the contact) and give the body the opposite of the impulse its contact gave the
    particle (times its ``ratio`` m_i/m unless that is empty). Returns the per-particle owner
    (shape index in the contact list, −1) and body velocity (complex) arrays."""
    n = z.shape[0]
    weighted = ratio.shape[0] == n
    m = pi.shape[0]
    count = np.zeros(n, dtype=np.intp)
    total = np.zeros(n, dtype=np.complex128)
    for r in range(m):
        count[pi[r]] += 1
        total[pi[r]] += correction[r]
    owner = np.full(n, -1, dtype=np.intp)
    vw = np.zeros(n, dtype=np.complex128)
    for r in range(m):
        p = pi[r]
        if owner[p] == -1:  # first contact of this particle: apply its mean correction once
            z[p] += total[p] / count[p]
            owner[p] = -2  # the loop below gives every contact's particle its real owner
    for r in range(m):
        p = pi[r]
        c = ci[r]
        b = owner_of[c]
        nrm = contact_normal[r]
        # The contact point is on the shape's surface, a particle radius from the centre.
        point = z[p] - nrm * radius
        arm = point - cog_world[b]
        normal[p] = nrm
        mu[p] = friction[c] * mu_scale
        owner[p] = c + first
        vw[p] = vel[b] + 1j * w[b] * arm
        # The particle got per_dt · (its share of the move); the body gets the opposite.
        jb = -per_dt * correction[r] / count[p]
        if weighted:
            jb = jb * ratio[p]
        impulses[c] += jb
        j[b] += jb
        tau[b] += arm.real * jb.imag - arm.imag * jb.real
    return owner, vw


_NO_INDEX = np.zeros(0, dtype=np.intp)
_NO_VECTOR = np.zeros(0, dtype=complex)
_NO_SCALAR = np.zeros(0)


def _inverse(value: np.ndarray, dynamic: np.ndarray) -> np.ndarray:
    """1/value where a body is dynamic and value > 0 (1/inf = 0: it does not move or turn),
    else 0: the inverse masses and moments the coupling solves with."""
    ok = dynamic & (value > 0)
    return np.where(ok, 1.0 / np.where(ok, value, 1.0), 0.0)


def _rotation(body: pymunk.Body) -> complex:
    r = body.rotation_vector
    return complex(r.x, r.y)


class BodyCoupling:
    """The fluid's view of the non-static bodies of its Space for one step at a time.

    Orchestration only: geometry lives in ``Colliders``, the particle side in ``Fluid``.
    """

    LIGHTEST = 1e-9
    """Lightest dynamic body the water may push, as a fraction of one particle's mass: below it
    one contact's velocity change overflows (a body of mass 1e-20 got infinite speed)."""

    def __init__(self, margin: float, particle_mass: float = 1.0, rows: BodyRows | None = None) -> None:
        self.margin = float(margin)
        self.particle_mass = float(particle_mass)
        self.rows = rows
        """The fluid's ``BodyRows`` (PBF: the shapes' rows in its density), or None."""
        self.shape_rows = np.zeros(0, dtype=np.intp)
        """Per shape: the lattice rows inside it (``body_rows.rows_inside``; 0 without ``rows``)."""
        self.shape_faces = None
        """The shapes' ``body_rows.face_shapes`` (what their faces' rows keep from pose to pose), or
        None without ``rows``."""
        self._key: tuple = ()
        self._handles = None
        self._source = None
        self.shapes: list[pymunk.Shape] = []
        self.bodies: list[pymunk.Body] = []
        self._grid: Colliders | None = None
        self.count = 0
        self._layout = None
        self._buffer = None
        self._write_buffer = None
        """(``pymunk.batch.Buffer``, its rows) for ``end_step``'s velocity write, kept between steps."""
        self._batch_ids = None
        self._batch_rows = None
        self._space_velocities = None
        self.backend = NUMPY
        """The backend whose loops run (the fluid's: ``Fluid.use_backend`` sets it)."""

    # -- once per step -------------------------------------------------------------------------
    def select(self, shapes: list[pymunk.Shape]) -> None:
        """Take the solid (non-sensor) shapes of dynamic/kinematic bodies for this step.

        ``shapes`` comes from the fluid's cached split of the Space: the same list object means
        the same shapes (a shape's body cannot change while it is in a Space)."""
        if shapes is not self._source:
            key = tuple((id(s), id(s.body)) for s in shapes)
            if key != self._key:
                self._key = key
                self._build_static_tables(shapes)
                self._grid = None
            self._source = shapes
        self.count = len(self.shapes)
        self.impulses = np.zeros(self.count, dtype=complex)

    def _build_static_tables(self, shapes) -> None:
        kept, outlines = [], []
        for s in shapes:
            outline = shape_outline(s)
            if outline is not None:
                kept.append(s)
                outlines.append(outline)
        self.shapes = kept
        bodies: list[pymunk.Body] = []
        body_of: dict[int, int] = {}
        owner = []
        for s in kept:
            b = s.body
            if id(b) not in body_of:
                body_of[id(b)] = len(bodies)
                bodies.append(b)
            owner.append(body_of[id(b)])
        self.bodies = bodies
        self._handles = None
        """The Chipmunk handles of the bodies and shapes (``_read_constants``), or None."""
        if _chipmunk is not None and all(hasattr(b, "_body") for b in bodies) and all(hasattr(s, "_shape")
                                                                                      for s in kept):
            self._handles = ([b._body for b in bodies], [s._shape for s in kept])
        self._body_ids = np.array([b.id for b in bodies], dtype=np.uintp)
        self._batch_ids = None  # the Space's body ids at the last read, and our rows among them
        self._batch_rows = None
        self.owner = np.array(owner, dtype=np.intp)
        m = len(kept)
        self.vertex_counts = np.array([len(v) for v, _ in outlines], dtype=np.intp)
        kmax = int(self.vertex_counts.max()) if m else 1
        local = np.zeros((m, kmax), dtype=complex)
        for r, (v, _) in enumerate(outlines):
            local[r, : len(v)] = v
            local[r, len(v):] = v[-1]
        self.local = local
        # Edge frames in the body frame: each substep only rotates and shifts them.
        self._edges_local = edge_frames(local, self.vertex_counts) if m else None
        self.radii = np.array([rad for _, rad in outlines], dtype=float)
        if self.rows is None or m == 0:
            self.shape_rows = np.zeros(m, dtype=np.intp)
            self.shape_faces = None
        else:
            self.shape_rows = rows_inside(local, self.vertex_counts, self.radii, self.rows.spacing, self.rows.most)
            self.shape_faces = face_shapes(local, self.vertex_counts, self.radii)
        # Farthest point of each shape from its body's origin: bounds how far a rotation moves it.
        self.reach = np.abs(local).max(axis=1) + self.radii if m else np.zeros(0)
        # Each body's reach (units, from its origin): caps its spin in ``end_step``.
        self._reach = np.ones(len(bodies))
        np.maximum.at(self._reach, self.owner, self.reach)

    def check(self) -> tuple | None:
        """Read the bodies' state and raise ValueError for one the water cannot push
        (``_check_bodies``); returns the state for ``begin_step``, None without bodies. The fluid
        calls it before its step changes anything, so a refused step leaves it as it was."""
        if not self.count:
            return None
        state = self._read_state()
        cog, inv_m, inv_i, friction, pos, rot, vel, w = state
        self._check_bodies(pos, rot, vel, w, inv_m, inv_i)
        return state

    def begin_step(self, dt_sub: float, state: tuple | None = None) -> None:
        """Take the bodies' state for this step: ``state`` from ``check``, or read now (once per
        step: a Python loop over bodies, not particles)."""
        nb = len(self.bodies)
        self.dt_sub = dt_sub
        if state is None:
            state = self.check()
        cog, inv_m, inv_i, friction, pos, rot, vel, w = state
        self.friction = friction
        # Each step sweeps from the bodies' actual poses: the fluid advances them exactly as the
        # coming space.step will (kinematic) or nearly (dynamic: contacts and joints differ), and
        # sweeping from the fluid's own end pose instead would replay that difference as a push.
        self.pos, self.rot, self.cog_local = pos, rot, cog
        self.vel, self.w, self.inv_m, self.inv_i = vel, w, inv_m, inv_i
        self._v0, self._w0 = vel.copy(), w.copy()
        self.impulses = np.zeros(len(self.shapes), dtype=complex)
        self._j = np.zeros(nb, dtype=complex)
        self._tau = np.zeros(nb)

    def _read_state(self) -> tuple:
        """(cog, 1/mass, 1/moment, friction, position, rotation, velocity, angular velocity) of
        the bodies as pymunk holds them now."""
        nb = len(self.bodies)
        cog, inv_m, inv_i, friction = self._read_constants()
        state = self._batch_state()
        if state is not None:
            pos, angle, vel, w = state
            rot = np.exp(1j * angle)
        else:
            pos = np.zeros(nb, dtype=complex)
            rot = np.ones(nb, dtype=complex)
            vel = np.zeros(nb, dtype=complex)
            w = np.zeros(nb)
            for b, body in enumerate(self.bodies):
                p = body.position
                pos[b] = complex(p.x, p.y)
                rot[b] = _rotation(body)
                v = body.velocity
                vel[b] = complex(v.x, v.y)
                w[b] = body.angular_velocity
        return cog, inv_m, inv_i, friction, pos, rot, vel, w

    def _read_constants(self):
        """Each body's centre of gravity (complex, body frame), 1/mass and 1/moment (0 for a
        body that is not dynamic, or of infinite mass or moment: it does not move or turn), and
        each shape's friction, as pymunk holds them now. Read every step (the user may set them
        at any time), through the Chipmunk calls pymunk's properties make when they are there:
        ~0.7 us a body against ~2 us through the properties."""
        handles = self._handles
        if handles is None:
            return self._read_constants_by_property()
        body_handles, shape_handles = handles
        get_cog, get_mass = _chipmunk.cpBodyGetCenterOfGravity, _chipmunk.cpBodyGetMass
        get_moment, get_type = _chipmunk.cpBodyGetMoment, _chipmunk.cpBodyGetType
        cx, cy, mass, moment, kind = [], [], [], [], []
        for h in body_handles:
            c = get_cog(h)
            cx.append(c.x)
            cy.append(c.y)
            mass.append(get_mass(h))
            moment.append(get_moment(h))
            kind.append(get_type(h))
        get_friction = _chipmunk.cpShapeGetFriction
        friction = np.array([get_friction(h) for h in shape_handles], dtype=float)
        cog = np.empty(len(body_handles), dtype=complex)
        cog.real, cog.imag = cx, cy
        dynamic = np.array(kind, dtype=np.intp) == int(_chipmunk.CP_BODY_TYPE_DYNAMIC)
        return cog, _inverse(np.array(mass, dtype=float), dynamic), _inverse(np.array(moment, dtype=float),
                                                                             dynamic), friction

    def _read_constants_by_property(self):
        """``_read_constants`` through pymunk's properties, one by one."""
        nb = len(self.bodies)
        cog = np.zeros(nb, dtype=complex)
        inv_m = np.zeros(nb)
        inv_i = np.zeros(nb)
        dynamic = pymunk.Body.DYNAMIC
        for b, body in enumerate(self.bodies):
            c = body.center_of_gravity
            cog[b] = complex(c.x, c.y)
            if body.body_type == dynamic:
                # 1/inf = 0: a body with infinite moment does not turn.
                mass, moment = body.mass, body.moment
                inv_m[b] = 1.0 / mass if mass > 0 else 0.0
                inv_i[b] = 1.0 / moment if moment > 0 else 0.0
        return cog, inv_m, inv_i, np.array([s.friction for s in self.shapes], dtype=float)

    def _check_bodies(self, pos, rot, vel, w, inv_m, inv_i) -> None:
        """Raise ValueError naming the first body the water cannot push: one with a non-finite
        position, angle or velocity (it would spread NaN through every particle it touches), or
        a dynamic body lighter than ``LIGHTEST`` particle masses, or with a moment as small."""
        finite = np.isfinite(pos) & np.isfinite(rot) & np.isfinite(vel) & np.isfinite(w)
        limit = 1.0 / (self.LIGHTEST * self.particle_mass)
        too_light = (inv_m > limit) | (inv_i > limit)
        # An inverse of 0 is a kinematic body or an infinite moment, but also a dynamic body of
        # mass or moment 0 (a shape without density): the coupling would hold that one still as
        # if infinitely heavy, and pymunk refuses to step it. Only these few bodies are read.
        dynamic = pymunk.Body.DYNAMIC
        for b in np.flatnonzero((inv_m == 0) | (inv_i == 0)).tolist():
            body = self.bodies[b]
            if body.body_type == dynamic and not (body.mass > 0 and body.moment > 0):
                too_light[b] = True
        bad = np.flatnonzero(~finite | too_light)
        if len(bad) == 0:
            return
        b = int(bad[0])
        body = self.bodies[b]
        if not finite[b]:
            raise ValueError(
                f"{body!r} has a non-finite state (position {tuple(body.position)}, angle {body.angle}, "
                f"velocity {tuple(body.velocity)}, angular velocity {body.angular_velocity}): "
                "fix or remove it before stepping the fluid")
        raise ValueError(
            f"{body!r} (mass {body.mass:g}, moment {body.moment:g}) is too light for the fluid to push: "
            f"a dynamic body touching the water needs mass and moment of at least "
            f"{self.LIGHTEST * self.particle_mass:g} (1e-9 particle masses; the moment in mass·unit²)")

    def _batch_state(self):
        """Positions, angles, velocities and angular velocities of ``self.bodies`` in one call
        (``pymunk.batch``: ~100× cheaper than reading four properties per body), or None when
        this pymunk has no batch module or a body is not in the Space."""
        self._space_velocities = None
        if _batch is None or not self.bodies:
            return None
        space = self.bodies[0].space
        if space is None:
            return None
        if self._layout is None:
            F = _batch.BodyFields
            self._flags = F.BODY_ID | F.POSITION | F.ANGLE | F.VELOCITY | F.ANGULAR_VELOCITY
            self._layout = layout = _batch.get_body_layout(self._flags)
            self._buffer = _batch.Buffer()
            self._write_layout = write = _batch.get_body_layout(F.VELOCITY | F.ANGULAR_VELOCITY)
            self._write_flags = F.VELOCITY | F.ANGULAR_VELOCITY
            self._columns = (layout[F.POSITION][0], layout[F.ANGLE][0], layout[F.VELOCITY][0],
                             layout[F.ANGULAR_VELOCITY][0], layout.float_stride)
            # The velocities as read, in the write buffer's own columns (vx, vy, ω): ``end_step``
            # changes the rows of the bodies the water moved and writes the table back as it is.
            self._write_columns = (write[F.VELOCITY][0], write[F.VELOCITY][0] + 1, write[F.ANGULAR_VELOCITY][0])
        buf = self._buffer
        buf.clear()
        _batch.get_space_bodies(space, self._flags, buf)
        ids = np.frombuffer(memoryview(buf.int_buf()).cast("B"), dtype=np.uintp)
        rows = np.frombuffer(memoryview(buf.float_buf()).cast("B"), dtype=np.float64)
        p0, a0, v0, w0, stride = self._columns
        rows = rows.reshape(-1, stride)
        # Where our bodies sit in the Space's order: recomputed only when that order changed.
        if self._batch_ids is None or not np.array_equal(ids, self._batch_ids):
            order = np.argsort(ids, kind="stable")
            want = self._body_ids
            at = np.searchsorted(ids, want, sorter=order)
            if np.any(at >= len(ids)):
                return None
            idx = order[at]
            if np.any(ids[idx] != want):
                return None
            self._batch_ids, self._batch_rows = ids.copy(), idx
        r = rows[self._batch_rows]
        # Every body's velocities as read, for ``end_step`` to write back in one batch call.
        held = self._write_buffer
        if held is None or held[1].shape[0] != len(rows):
            # The Buffer reads the rows straight from this array (it is never resized).
            out = np.empty((len(rows), self._write_layout.float_stride))
            buf = _batch.Buffer()
            buf.set_float_buf(out.reshape(-1))
            self._write_buffer = held = (buf, out)
        held[1][:, self._write_columns] = rows[:, [v0, v0 + 1, w0]]
        self._space_velocities = held[1]
        pos = r[:, p0] + 1j * r[:, p0 + 1]
        vel = r[:, v0] + 1j * r[:, v0 + 1]
        return pos, r[:, a0].copy(), vel, r[:, w0].copy()

    # -- once per substep ------------------------------------------------------------------------
    def colliders(self) -> Colliders | None:
        """The bodies' shapes at the end pose of the next substep, swept from the last pose."""
        if self.count == 0:
            return None
        dt = self.dt_sub
        la, lb, ln, ll = self._edges_local
        kernel = self.backend.kernel(body_poses_loop)
        if kernel is not None:
            pos1, rot1, cog_world, start_rot, start_shift, sweep, verts, ea, eb, en, boxes = kernel(
                self.pos, self.rot, self.cog_local, self.vel, self.w, float(dt), self.owner, self.local, la, lb, ln,
                self.reach, self.radii, self.margin)
            edges = (ea, eb, en, ll)
        else:
            # Advance about the centre of gravity: v is the velocity of the centre of gravity.
            rot0, pos0 = self.rot, self.pos
            cog0 = pos0 + rot0 * self.cog_local
            rot1 = rot0 * np.exp(1j * self.w * dt)
            pos1 = cog0 + self.vel * dt - rot1 * self.cog_local
            cog_world = pos1 + rot1 * self.cog_local
            rel = rot1 / rot0
            o = self.owner
            start_rot = rel.take(o)
            start_shift = (pos1 - rel * pos0).take(o)
            sweep = np.abs(pos1 - pos0).take(o) + np.abs(rot1 - rot0).take(o) * self.reach
            rs = rot1.take(o)[:, None]
            ps = pos1.take(o)[:, None]
            verts = self.local * rs + ps
            edges = (la * rs + ps, lb * rs + ps, ln * rs, ll)
            boxes = None
        self.pos, self.rot, self.cog_world = pos1, rot1, cog_world
        # One broadphase grid serves while every shape stays within its slack (half a kernel
        # radius, plus a few substeps of its own motion); rebuilding it costs more than the rest.
        colliders = Colliders.from_arrays(self.shapes, verts, self.vertex_counts, self.radii, self.margin,
                                          start_rot, start_shift, sweep, edges, self._grid,
                                          0.5 * self.margin + 8.0 * sweep, boxes)
        colliders.backend = self.backend
        self._grid = colliders
        return colliders

    def collide(self, bodies: Colliders, z: np.ndarray, z_start: np.ndarray, radius: float, per_dt: float,
                normal: np.ndarray, mu: np.ndarray, mu_scale: float, first: int, index=None, ratio=None):
        """Project particles ``z`` (complex, in place) out of the bodies' ``colliders()`` and
        record the contacts: ``normal`` and ``mu`` (per particle, in place) get each contact's
        push-out direction and friction (shape friction × ``mu_scale``), and each body the
        opposite of the impulse ``per_dt``·displacement its contact gave the particle.

        Returns, per particle, the touched shape's index in the fluid's contact list (bodies'
        shapes start at ``first``; −1 for none) and the body's velocity there (complex), or
        (None, None) when no particle touched a body. ``index``: the particles' ``CellIndex``.
        ``ratio``: (n,) each particle's m_i/m (its impulse's factor) when kinds differ in density.
        """
        found = bodies.indexed_contacts(z, z_start, index, radius) if index is not None else None
        kernel = self.backend.kernel(body_contacts_loop) if found is not None else None
        if kernel is not None:
            pi, ci, correction, contact_normal = found
            if len(pi) == 0:
                return None, None
            return kernel(z, pi, ci, correction, contact_normal, self.owner, self.friction, self.vel, self.w,
                          self.cog_world, float(radius), float(per_dt), float(mu_scale), int(first), normal, mu,
                          self.impulses, self._j, self._tau, _NO_SCALAR if ratio is None else ratio)
        c = bodies.project(z, z_start, radius, passes=1)
        if len(c.particles) == 0:
            return None, None
        n = len(z)
        normal[c.particles] = c.normal
        mu[c.particles] = self.friction.take(c.collider) * mu_scale
        owner = np.full(n, -1, dtype=np.intp)
        owner[c.particles] = c.collider + first
        # The contact point is on the shape's surface, a particle radius from the centre.
        point = z.take(c.particles) - c.normal * radius
        vw = np.zeros(n, dtype=complex)
        vw[c.particles] = self.point_velocity(c.collider, point)
        impulse = per_dt * c.displacement
        if ratio is not None:
            impulse *= ratio.take(c.particles)
        self.add_particle_impulses(c.collider, impulse, point)
        return owner, vw

    def impulse_targets(self):
        """``(owner, cog_world, impulses, j, tau)``: the arrays a compiled contact loop adds the
        bodies' impulses to, in place (shape → body, each body's centre of gravity, per-shape
        impulses, per-body impulse and torque sums), or empty arrays when no body takes part."""
        if self.count == 0:
            return _NO_INDEX, _NO_VECTOR, _NO_VECTOR, _NO_VECTOR, _NO_SCALAR
        return self.owner, self.cog_world, self.impulses, self._j, self._tau

    def point_velocity(self, collider: np.ndarray, points: np.ndarray) -> np.ndarray:
        """Velocity (complex) of the body of each ``collider`` at world ``points`` (complex)."""
        b = self.owner.take(collider)
        return self.vel.take(b) + 1j * self.w.take(b) * (points - self.cog_world.take(b))

    def add_particle_impulses(self, collider: np.ndarray, impulse: np.ndarray, point: np.ndarray) -> None:
        """Particles got ``impulse`` (complex, mass·unit/s) from ``collider`` at ``point``: the
        bodies get the opposite (summed now, applied in ``end_substep``)."""
        if len(collider) == 0:
            return
        kernel = self.backend.kernel(particle_impulses_loop)
        if kernel is not None:
            kernel(collider, impulse, point, self.owner, self.cog_world, self.impulses, self._j, self._tau)
            return
        nb = len(self.bodies)
        m = len(self.shapes)
        self.impulses -= np.bincount(collider, impulse.real, m) + 1j * np.bincount(collider, impulse.imag, m)
        b = self.owner.take(collider)
        r = point - self.cog_world.take(b)
        j = -impulse
        self._j += np.bincount(b, j.real, nb) + 1j * np.bincount(b, j.imag, nb)
        # 2D cross product r × J = r_x J_y − r_y J_x.
        self._tau += np.bincount(b, (np.conj(r) * j).imag, nb)

    def end_substep(self, touching: np.ndarray, points: np.ndarray, normals: np.ndarray,
                    velocities: np.ndarray, particle_mass: float, first_body_shape: int,
                    ratio: np.ndarray | None = None) -> None:
        """Apply the substep's summed impulses to the bodies, sharing them with the particles in
        contact (``velocities`` is updated in place).

        The particles were projected as if each body were infinitely heavy. A body lighter than
        the water touching it would then get more velocity than the contacts can give (a plank
        of one particle's mass under twenty particles is flung off, a pinned paddle spins up).
        So each touching particle moves with the body along its contact normal ``n`` for this
        correction, as in a perfectly inelastic contact. With u = (Δv, Δω) the body's velocity
        change and g = (n, r × n) each contact's normal direction in body coordinates, u solves
        (diag(M, M, I) + Σ m g gᵀ) u = (J, τ), and each touching particle gets (g·u) n. Linear and
        angular momentum both stay exact: what the body does not take, its wet layer does.

        ``touching`` holds, per particle, its shape's index in the fluid's contact list, in which
        the bodies' shapes start at ``first_body_shape``; ``normals`` are the contact normals.
        ``ratio``: (n,) each particle's m_i / ``particle_mass`` when kinds differ in density.
        """
        kernel = self.backend.kernel(contact_share_loop)
        if kernel is not None:
            kernel(touching, first_body_shape, self.owner, points, normals, self.cog_world, self.inv_m,
                   self.inv_i, self._j, self._tau, float(particle_mass), velocities, self.impulses,
                   self.vel, self.w, _NO_SCALAR if ratio is None else ratio)
            self._j[:] = 0
            self._tau[:] = 0
            return
        nb = len(self.bodies)
        sel = np.flatnonzero(touching >= first_body_shape)
        shape = touching.take(sel) - first_body_shape
        b = self.owner.take(shape)
        n = normals.take(sel)
        r = points.take(sel) - self.cog_world.take(b)
        m = particle_mass if ratio is None else particle_mass * ratio.take(sel)
        g = np.stack((n.real, n.imag, (np.conj(r) * n).imag), axis=1)  # (P, 3)
        a = np.zeros((nb, 3, 3))
        for row in range(3):
            for col in range(row, 3):
                if ratio is None:
                    a[:, row, col] = a[:, col, row] = m * np.bincount(b, g[:, row] * g[:, col], nb)
                else:
                    a[:, row, col] = a[:, col, row] = np.bincount(b, m * g[:, row] * g[:, col], nb)
        dynamic = self.inv_m > 0
        mass = np.where(dynamic, 1.0 / np.where(dynamic, self.inv_m, 1.0), 1.0)
        spins = self.inv_i > 0
        moment = np.where(spins, 1.0 / np.where(spins, self.inv_i, 1.0), 1.0)
        a[:, 0, 0] += mass
        a[:, 1, 1] += mass
        a[:, 2, 2] += moment
        # A body that cannot turn (infinite moment) keeps Δω = 0: drop that row and column.
        a[~spins, 2, :] = 0.0
        a[~spins, :, 2] = 0.0
        a[~spins, 2, 2] = 1.0
        rhs = np.stack((self._j.real, self._j.imag, np.where(spins, self._tau, 0.0)), axis=1)
        u = np.linalg.solve(a, rhs[:, :, None])[:, :, 0]
        u[~dynamic] = 0.0  # kinematic bodies are not moved by the water
        dv = u[:, 0] + 1j * u[:, 1]
        self.vel = self.vel + dv
        self.w = self.w + u[:, 2]
        if len(sel):
            share = np.einsum("ij,ij->i", g, u.take(b, axis=0)) * n
            velocities[sel] += share
            # What went back to the particles is not part of the net impulse the shape got.
            back = m * share
            count = len(self.shapes)
            self.impulses -= np.bincount(shape, back.real, count) + 1j * np.bincount(shape, back.imag, count)
        self._j[:] = 0
        self._tau[:] = 0

    def end_step(self, max_speed: float = math.inf) -> None:
        """Write the velocity changes back to the pymunk bodies and remember their poses.

        The water cannot make a body faster than ``max_speed`` (units/s, the particles' own speed
        cap), at its centre or at the rim of its turning. The contact solve treats bodies as free;
        a very light body held by a joint (a pinned plank of 1/1000 the water's density) would
        otherwise take velocities its joint then fights, and fly apart.
        """
        if math.isfinite(max_speed) and len(self.bodies):
            speed = np.abs(self.vel)
            fast = speed > max_speed
            if np.any(fast):
                self.vel = np.where(fast, self.vel * (max_speed / np.where(fast, speed, 1.0)), self.vel)
            w_max = max_speed / self._reach
            self.w = np.clip(self.w, -w_max, w_max)
        dv = self.vel - self._v0
        dw = self.w - self._w0
        changed = np.flatnonzero((dv != 0) | (dw != 0))
        if len(changed) == 0:
            return
        # The bodies still have the velocities read in ``begin_step`` (nothing else ran since):
        # write v0 + Δv without reading them back.
        v = self._v0.take(changed) + dv.take(changed)
        w = self._w0.take(changed) + dw.take(changed)
        space = self.bodies[0].space
        table = self._space_velocities
        if table is not None and space is not None and math.isinf(space.sleep_time_threshold):
            # One batch call sets every body of the Space: the changed ones to v0 + Δv, the others
            # to the velocities read in ``begin_step``, which they still have (writing them back
            # changes nothing while no body sleeps). With sleeping on, only the bodies the water
            # touched are written, one by one (setting a velocity wakes a sleeping body). One by
            # one costs ~7 us a body: 42 of 50 floating bodies took 0.38 ms a frame.
            rows = self._batch_rows.take(changed)
            cx, cy, cw = self._write_columns
            table[rows, cx], table[rows, cy], table[rows, cw] = v.real, v.imag, w
            _batch.set_space_bodies(space, self._write_flags, self._write_buffer[0])
            return
        for b, vx, vy, wb in zip(changed.tolist(), v.real.tolist(), v.imag.tolist(), w.tolist()):
            body = self.bodies[b]
            body.velocity = (vx, vy)
            body.angular_velocity = wb

