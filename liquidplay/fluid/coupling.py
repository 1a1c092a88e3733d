"""Two-way coupling between the fluid and the dynamic and kinematic bodies of a pymunk Space.

Within one ``Fluid.step`` the bodies are advanced *inside the fluid* at their current velocities,
substep by substep (a kinematic paddle is where its velocity takes it; a dynamic body also feels
the water's impulses at once). At each substep:

1. ``colliders()`` builds the bodies' shapes at the substep's end pose as rounded convex polygons (vectorised,
   from shape outlines cached in body frames) with the *start transform* of the previous pose, so
   that the projection decides sides in each body's own frame and is tunnel-proof for fast movers
   (LiquidFun's SolveCollision does the same with ``m_xf0``);
2. the fluid projects particles out of them and reports every contact's displacement and the
   velocity fix (friction, restitution) it made; ``add_particle_impulses`` turns those into the
   impulse m·Δv each particle received and sums the opposite, with its angular part r × J, per
   body (Newton's third law: momentum leaves the fluid exactly as it enters the body);
3. ``end_substep`` applies the summed impulse to the bodies' velocities at once, solving a small
   contact-mass system per body so that the touching particles share the velocity change along
   their normals (an inelastic contact: a body lighter than its wet layer stays stable), and the
   next substep sees the body moving away.

Each step sweeps from the bodies' actual poses at its start (pymunk's, after the last
``space.step``); the compiled loops of ``boundary`` are used when numba is installed.

``end_step`` writes the velocities back to pymunk once; ``space.step`` (after the fluid, see
``liquidplay.world``) then moves the bodies along them. Buoyancy, drag, being carried by a
current and torque are not modelled separately: they are these impulses.

Which shapes take part is pymunk's own rule: ``shape.filter`` against ``FluidDef.filter``
(``filters_collide``), sensors detect particles without pushing them.
"""

from __future__ import annotations

from dataclasses import dataclass

import math

import numpy as np
import pymunk

try:
    import pymunk.batch as _batch
except ImportError:  # pymunk without the batch module: read the bodies one by one
    _batch = None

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


@dataclass(frozen=True)
class FluidContacts:
    """What the particles touched during the last ``Fluid.step``: data, not callbacks.

    ``shapes`` lists every shape the fluid interacts with (static walls, the shapes of dynamic and
    kinematic bodies, sensors of any body), in that order. Row ``s`` of ``counts`` and
    ``impulses`` belongs to ``shapes[s]``.
    """

    shapes: tuple
    """The shapes (pymunk.Shape) the rows refer to."""
    counts: np.ndarray
    """(n_shapes, n_kinds) int64: particles of each kind touching the shape at the end of the
    step (a particle counts once among solid shapes, and once more for each sensor it is in)."""
    impulses: np.ndarray
    """(n_shapes, 2) float64: total impulse the particles gave the shape during the step,
    mass·unit/s (zero for sensors). Divided by dt it is the mean force of the water."""
    touching: np.ndarray
    """(n,) intp per particle: index into ``shapes`` of the shape it touched (a solid shape at the
    last substep, else a sensor it is in), −1 for none. Valid until the particles are reordered
    (the next step or ``remove``); ``Fluid.touching`` is the live array."""

    def index(self, shape) -> int:
        """Row of ``shape`` in ``shapes`` (identity), or −1 if the fluid does not see it."""
        for k, s in enumerate(self.shapes):
            if s is shape:
                return k
        return -1

    def count_of(self, shape, kind: int | None = None) -> int:
        """Particles (of ``kind``, or of all kinds) touching ``shape``."""
        k = self.index(shape)
        if k < 0:
            return 0
        row = self.counts[k]
        return int(row.sum() if kind is None else row[kind])

    def impulse_of(self, shape) -> np.ndarray:
        """Impulse (2,) the particles gave ``shape`` in the last step, mass·unit/s."""
        k = self.index(shape)
        return np.zeros(2) if k < 0 else self.impulses[k].copy()


def _rotation(body: pymunk.Body) -> complex:
    r = body.rotation_vector
    return complex(r.x, r.y)


class BodyCoupling:
    """The fluid's view of the non-static bodies of its Space for one step at a time.

    Orchestration only: geometry lives in ``Colliders``, the particle side in ``Fluid``.
    """

    def __init__(self, margin: float) -> None:
        self.margin = float(margin)
        self._key: tuple = ()
        self.shapes: list[pymunk.Shape] = []
        self.bodies: list[pymunk.Body] = []
        self._grid: Colliders | None = None
        self.count = 0
        self._layout = None
        self._buffer = None

    # -- once per step -------------------------------------------------------------------------
    def select(self, shapes: list[pymunk.Shape]) -> None:
        """Take the solid (non-sensor) shapes of dynamic/kinematic bodies for this step."""
        key = tuple((id(s), id(s.body)) for s in shapes)
        if key != self._key:
            self._key = key
            self._build_static_tables(shapes)
            self._grid = None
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
        # Farthest point of each shape from its body's origin: bounds how far a rotation moves it.
        self.reach = np.abs(local).max(axis=1) + self.radii if m else np.zeros(0)

    def begin_step(self, dt_sub: float) -> None:
        """Read the bodies' state (once per step: a Python loop over bodies, not particles)."""
        nb = len(self.bodies)
        self.dt_sub = dt_sub
        pos = np.zeros(nb, dtype=complex)
        rot = np.ones(nb, dtype=complex)
        cog = np.zeros(nb, dtype=complex)
        vel = np.zeros(nb, dtype=complex)
        w = np.zeros(nb)
        inv_m = np.zeros(nb)
        inv_i = np.zeros(nb)
        friction = np.array([s.friction for s in self.shapes], dtype=float)
        state = self._batch_state()
        for b, body in enumerate(self.bodies):
            if state is None:
                p = body.position
                pos[b] = complex(p.x, p.y)
                rot[b] = _rotation(body)
                v = body.velocity
                vel[b] = complex(v.x, v.y)
                w[b] = body.angular_velocity
            c = body.center_of_gravity
            cog[b] = complex(c.x, c.y)
            if body.body_type == pymunk.Body.DYNAMIC:
                # 1/inf = 0: a body with infinite moment does not turn.
                inv_m[b] = 1.0 / body.mass if body.mass > 0 else 0.0
                inv_i[b] = 1.0 / body.moment if body.moment > 0 else 0.0
        if state is not None:
            pos, angle, vel, w = state
            rot = np.exp(1j * angle)
        self.friction = friction
        # Each body's reach (units, from its origin): caps its spin in ``end_step``.
        reach = np.ones(nb)
        np.maximum.at(reach, self.owner, self.reach)
        self._reach = reach
        # Each step sweeps from the bodies' actual poses: the fluid advances them exactly as the
        # coming space.step will (kinematic) or nearly (dynamic: contacts and joints differ), and
        # sweeping from the fluid's own end pose instead would replay that difference as a push.
        self.pos, self.rot, self.cog_local = pos.copy(), rot.copy(), cog
        self._pos_now, self._rot_now = pos, rot
        self.vel, self.w, self.inv_m, self.inv_i = vel, w, inv_m, inv_i
        self._v0, self._w0 = vel.copy(), w.copy()
        self.impulses = np.zeros(len(self.shapes), dtype=complex)
        self._j = np.zeros(nb, dtype=complex)
        self._tau = np.zeros(nb)

    def _batch_state(self):
        """Positions, angles, velocities and angular velocities of ``self.bodies`` in one call
        (``pymunk.batch``: ~100× cheaper than reading four properties per body), or None when
        this pymunk has no batch module or a body is not in the Space."""
        if _batch is None or not self.bodies:
            return None
        space = self.bodies[0].space
        if space is None:
            return None
        F = _batch.BodyFields
        flags = F.BODY_ID | F.POSITION | F.ANGLE | F.VELOCITY | F.ANGULAR_VELOCITY
        if self._layout is None:
            self._layout = _batch.get_body_layout(flags)
            self._buffer = _batch.Buffer()
        buf = self._buffer
        buf.clear()
        _batch.get_space_bodies(space, flags, buf)
        ids = np.frombuffer(memoryview(buf.int_buf()).cast("B"), dtype=np.uintp)
        rows = np.frombuffer(memoryview(buf.float_buf()).cast("B"), dtype=np.float64)
        layout = self._layout
        rows = rows.reshape(-1, layout.float_stride)
        order = np.argsort(ids, kind="stable")
        want = np.array([b.id for b in self.bodies], dtype=np.uintp)
        at = np.searchsorted(ids, want, sorter=order)
        if np.any(at >= len(ids)):
            return None
        idx = order[at]
        if np.any(ids[idx] != want):
            return None
        r = rows[idx]
        p0 = layout[F.POSITION][0]
        v0 = layout[F.VELOCITY][0]
        pos = r[:, p0] + 1j * r[:, p0 + 1]
        vel = r[:, v0] + 1j * r[:, v0 + 1]
        return pos, r[:, layout[F.ANGLE][0]].copy(), vel, r[:, layout[F.ANGULAR_VELOCITY][0]].copy()

    # -- once per substep ------------------------------------------------------------------------
    def colliders(self) -> Colliders | None:
        """The bodies' shapes at the end pose of the next substep, swept from the last pose."""
        if self.count == 0:
            return None
        dt = self.dt_sub
        # Advance about the centre of gravity: v is the velocity of the centre of gravity.
        cog0 = self._pos_now + self._rot_now * self.cog_local
        rot1 = self._rot_now * np.exp(1j * self.w * dt)
        pos1 = cog0 + self.vel * dt - rot1 * self.cog_local
        self._pos_now, self._rot_now = pos1, rot1
        rot0, pos0 = self.rot, self.pos
        rel = rot1 / rot0
        o = self.owner
        start_rot = rel.take(o)
        start_shift = (pos1 - rel * pos0).take(o)
        sweep = np.abs(pos1 - pos0).take(o) + np.abs(rot1 - rot0).take(o) * self.reach
        rs = rot1.take(o)[:, None]
        ps = pos1.take(o)[:, None]
        verts = self.local * rs + ps
        la, lb, ln, ll = self._edges_local
        edges = (la * rs + ps, lb * rs + ps, ln * rs, ll)
        self.pos, self.rot = pos1, rot1
        self.cog_world = pos1 + rot1 * self.cog_local
        # One broadphase grid serves while every shape stays within its slack (half a kernel
        # radius, plus a few substeps of its own motion); rebuilding it costs more than the rest.
        colliders = Colliders.from_arrays(self.shapes, verts, self.vertex_counts, self.radii, self.margin,
                                          start_rot, start_shift, sweep, edges, self._grid,
                                          0.5 * self.margin + 8.0 * sweep)
        self._grid = colliders
        return colliders

    def point_velocity(self, collider: np.ndarray, points: np.ndarray) -> np.ndarray:
        """Velocity (complex) of the body of each ``collider`` at world ``points`` (complex)."""
        b = self.owner.take(collider)
        return self.vel.take(b) + 1j * self.w.take(b) * (points - self.cog_world.take(b))

    def add_particle_impulses(self, collider: np.ndarray, impulse: np.ndarray, point: np.ndarray) -> None:
        """Particles got ``impulse`` (complex, mass·unit/s) from ``collider`` at ``point``: the
        bodies get the opposite (summed now, applied in ``end_substep``)."""
        if len(collider) == 0:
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
                    velocities: np.ndarray, particle_mass: float, first_body_shape: int) -> None:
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
        """
        nb = len(self.bodies)
        sel = np.flatnonzero(touching >= first_body_shape)
        shape = touching.take(sel) - first_body_shape
        b = self.owner.take(shape)
        n = normals.take(sel)
        r = points.take(sel) - self.cog_world.take(b)
        m = particle_mass
        g = np.stack((n.real, n.imag, (np.conj(r) * n).imag), axis=1)  # (P, 3)
        a = np.zeros((nb, 3, 3))
        for row in range(3):
            for col in range(row, 3):
                a[:, row, col] = a[:, col, row] = m * np.bincount(b, g[:, row] * g[:, col], nb)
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
        for b, body in enumerate(self.bodies):
            if dv[b] != 0 or dw[b] != 0:
                v = body.velocity
                body.velocity = (v.x + dv[b].real, v.y + dv[b].imag)
                body.angular_velocity = body.angular_velocity + float(dw[b])

