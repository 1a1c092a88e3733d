"""Particle groups: particles followed by stable id that may hold a shape (rigid or elastic).

A group is created by filling a box, a disc or a pymunk shape at rest spacing
(``Fluid.create_group``); it remembers each member's *rest offset* q_i from the group's rest
centre. Flags, as LiquidFun's ``b2ParticleGroupFlag``:

* none: a plain group, a named set of particles (``particles``, ``destroy``, ``join``, ``split``);
* ``"rigid"``: the group moves as one rigid body;
* ``"elastic"``: the group is pulled back towards its rest shape, as jelly.

Both shapes come from meshless shape matching, Müller, Heidelberger, Teschner & Gross 2005,
"Meshless deformations based on shape matching" (SIGGRAPH), §3.2–3.3: after the solver has moved
the particles x_i, each group's best rigid fit of its rest shape is centre c = mean(x_i) and the
rotation R that minimises Σ |R q_i − (x_i − c)|² (their eq. 6). In 2D, R is the unit complex
number of the argument of A = Σ (x_i − c)·conj(q_i), the 2×2 A_pq of their eq. 7 whose polar
decomposition is then a single atan2. The goals are g_i = c + R q_i (eq. 4), and

* rigid: x_i ← g_i, v_i ← v_c + ω × R q_i, with v_c and ω from the group's linear and angular
  momentum (the rigid motion carrying both);
* elastic: x_i ← x_i + α (g_i − x_i), v_i ← v_i + α (g_i − x_i)/dt (their eq. 2, α the
  ``stiffness``), then the velocities relative to the group's rigid motion are scaled by
  (1 − ``damping``) (Müller et al. 2007, "Position based dynamics", §3.5).

Every sum is a ``np.bincount`` over all grouped particles at once, whatever the number of groups:
no Python loop per particle or per group. The pulls sum to zero force and zero torque on each
group (c and R are the optimal fit), so a group alone conserves momentum and angular momentum.
``stiffness`` and ``damping`` are per 1/60 s: α_dt = 1 − (1 − α)^(60·dt), so the same jelly
wobbles the same at any step.

The pass runs once per ``Fluid.step``, after the solver's substeps, so within a step the
particles of a group move as fluid (they feel pressure, walls and bodies) and at each step's end
a rigid group is exactly rigid again.
"""

from __future__ import annotations

import math

import numpy as np

from liquidplay.fluid.neighbors import find_pairs
from liquidplay.fluid.queries import _world_outline, corners_of, shape_distance
from liquidplay.ranges import GROUP_DAMPING, GROUP_STIFFNESS, Range

__all__ = ["FLAGS", "Group", "GroupTable", "create_group", "fill_points", "shape_fit"]

FLAGS = ("rigid", "elastic")
"""Accepted group flags (none: a plain group)."""

_PLAIN, _RIGID, _ELASTIC = 0, 1, 2
_LINK = 1.5
"""Rest distance, in spacings, that links two members for ``split`` (lattice diagonals are 1.41)."""


def shape_fit(z: np.ndarray, q: np.ndarray, g: np.ndarray, n_groups: int):
    """Best rigid fit of each group's rest offsets to its positions (module docstring).

    ``z``, ``q``: complex positions and rest offsets of the grouped particles; ``g``: their group
    (0 … n_groups−1). Returns (centre (G,), rotation (G,) unit complex, rest offsets centred per
    group (n,), particle counts (G,))."""
    count = np.bincount(g, minlength=n_groups)
    safe = np.maximum(count, 1)

    def gsum(a):
        return np.bincount(g, a.real, n_groups) + 1j * np.bincount(g, a.imag, n_groups)

    c = gsum(z) / safe
    q = q - (gsum(q) / safe).take(g)
    a = gsum((z - c.take(g)) * np.conj(q))
    size = np.abs(a)
    rot = np.where(size > 0, a / np.where(size > 0, size, 1.0), 1.0 + 0j)
    return c, rot, q, count


def rigid_velocity(v: np.ndarray, arm: np.ndarray, new_arm: np.ndarray, g: np.ndarray, n_groups: int,
                   count: np.ndarray) -> np.ndarray:
    """Each particle's velocity in its group's rigid motion with the group's momenta, placed at
    ``new_arm`` from the centre: v_c + ω × new_arm, with v_c the mean velocity and
    ω = Σ arm × (v − v_c) / Σ |new_arm|², ``arm`` being where the particles are now. Taking the
    angular momentum at the present arms keeps it exact when the arms change (a rotation
    integrated along straight lines drifts outwards by (ω·dt)²/2 a step; snapping back with the
    old arms would lose that share of the spin every step)."""
    safe = np.maximum(count, 1)
    vc = (np.bincount(g, v.real, n_groups) + 1j * np.bincount(g, v.imag, n_groups)) / safe
    rel = v - vc.take(g)
    inertia = np.bincount(g, (new_arm * np.conj(new_arm)).real, n_groups)
    spin = np.bincount(g, (np.conj(arm) * rel).imag, n_groups)
    omega = spin / np.where(inertia > 0, inertia, 1.0)
    return vc.take(g) + 1j * omega.take(g) * new_arm


def per_step(per_frame: np.ndarray, dt: float) -> np.ndarray:
    """A fraction per 1/60 s as the fraction per ``dt``: 1 − (1 − f)^(60·dt)."""
    return 1.0 - np.power(1.0 - per_frame, 60.0 * dt)


def fill_points(fluid, box=None, circle=None, shape=None, exclude=None) -> np.ndarray:
    """Rest-lattice points (n, 2) of the region (exactly one of a box (x0, y0, x1, y1), a circle
    ((cx, cy), r) or a pymunk Circle/Segment/Poly where its body is), outside walls and bodies,
    away from water already there and not marked by ``exclude(points (n, 2)) -> bool (n,)`` (as
    in ``Fluid.add_box``)."""
    given = [name for name, v in (("box", box), ("circle", circle), ("shape", shape)) if v is not None]
    if len(given) != 1:
        raise ValueError(f"create_group: give exactly one of box, circle, shape (got {given or 'none'})")
    if box is not None:
        pts = fluid._lattice(*corners_of(box, "create_group"), "create_group")
    elif circle is not None:
        try:
            (cx, cy), radius = circle
            cx, cy, radius = float(cx), float(cy), float(radius)
        except (TypeError, ValueError):
            raise ValueError(f"create_group: circle must be ((cx, cy), radius), got {circle!r}") from None
        if not (math.isfinite(radius) and radius >= 0):
            raise ValueError(f"create_group: circle radius must be a finite number >= 0, got {radius!r}")
        pts = fluid._lattice(cx - radius, cy - radius, cx + radius, cy + radius, "create_group")
        pts = pts[np.hypot(pts[:, 0] - cx, pts[:, 1] - cy) <= radius]
    else:
        world = _world_outline(shape)
        if world is None:
            raise ValueError(f"create_group: shape must be a pymunk Circle, Segment or Poly, got {shape!r}")
        verts, r = world
        pts = fluid._lattice(verts.real.min() - r, verts.imag.min() - r, verts.real.max() + r,
                             verts.imag.max() + r, "create_group")
        pts = pts[shape_distance(pts[:, 0] + 1j * pts[:, 1], verts, r) <= 0]
    if exclude is not None and len(pts):
        from liquidplay.fluid.fluid import excluded  # fluid imports this module

        pts = pts[~excluded(exclude, pts)]
    return fluid._outside_water(fluid._outside_walls(pts))


def parse_flags(flags) -> int:
    """The mode of a flags argument: a name, or an iterable of names from ``FLAGS``."""
    names = (flags,) if isinstance(flags, str) else tuple(flags)
    unknown = [f for f in names if f not in FLAGS]
    if unknown:
        raise ValueError(f"create_group: flags: unknown {unknown!r}; accepted: {list(FLAGS)} (or none)")
    if "rigid" in names and "elastic" in names:
        raise ValueError("create_group: flags: 'rigid' and 'elastic' exclude each other")
    return _RIGID if "rigid" in names else _ELASTIC if "elastic" in names else _PLAIN


def check_fraction(name: str, value, rng: Range) -> float:
    if not rng.contains(value):
        raise ValueError(f"create_group: {name}: got {value!r}, expected a number in {rng.interval()} "
                         "(per 1/60 s)")
    return float(value)


class Group:
    """A handle on a group of a fluid's particles (``Fluid.create_group``)."""

    def __init__(self, table: "GroupTable", slot: int) -> None:
        self._table = table
        self._slot = slot

    @property
    def alive(self) -> bool:
        """False once destroyed or joined into another group."""
        return self._table.groups[self._slot] is self

    def _check(self) -> None:
        if not self.alive:
            raise ValueError("this group was destroyed (or joined into another)")

    @property
    def flags(self) -> frozenset:
        """The group's flags: a subset of ``FLAGS``."""
        mode = self._table.mode[self._slot]
        return frozenset({_RIGID: ("rigid",), _ELASTIC: ("elastic",)}.get(mode, ()))

    @property
    def stiffness(self) -> float:
        """Elastic groups: share of the way to the rest shape per 1/60 s, in (0, 1]."""
        return self._table.stiffness[self._slot]

    @property
    def damping(self) -> float:
        """Elastic groups: share of the motion relative to the rigid fit removed per 1/60 s, [0, 1]."""
        return self._table.damping[self._slot]

    def indices(self) -> np.ndarray:
        """Current indices of the members (valid until the next step)."""
        self._check()
        return np.flatnonzero(self._table.extras.group == self._slot)

    @property
    def particles(self) -> np.ndarray:
        """Sorted stable ids of the members."""
        return np.sort(self._table.fluid.ids.take(self.indices()))

    @property
    def count(self) -> int:
        return len(self.indices())

    def pose(self) -> tuple[tuple[float, float], float]:
        """((x, y), angle): the centre of the members and the rotation (radians) of the best fit
        of the rest shape to them; ((nan, nan), nan) for an empty group."""
        idx = self.indices()
        if len(idx) == 0:
            return (math.nan, math.nan), math.nan
        ex = self._table.extras
        c, rot, _, _ = shape_fit(self._table.fluid._z.take(idx), ex.rest.take(idx), np.zeros(len(idx), np.intp), 1)
        return (float(c[0].real), float(c[0].imag)), float(np.angle(rot[0]))

    def destroy(self, remove_particles: bool = True) -> None:
        """End the group; its particles are removed, or with ``remove_particles=False`` they
        stay as free fluid."""
        idx = self.indices()
        t = self._table
        t.groups[self._slot] = None
        t.mode[self._slot] = _PLAIN
        if remove_particles:
            t.fluid.remove(idx)
        else:
            t.extras.group[idx] = -1

    def join(self, other: "Group") -> "Group":
        """Take ``other``'s particles into this group (``other`` ends; this group keeps its flags).
        The joint rest shape is each part's best rigid fit where it is now, so two rigid groups
        join as one rigid body in their present placement."""
        self._check()
        other._check()
        if other is self:
            raise ValueError("join: a group cannot join itself")
        if other._table is not self._table:
            raise ValueError("join: the groups belong to different fluids")
        t = self._table
        ex = t.extras
        mine, theirs = self.indices(), other.indices()
        idx = np.concatenate((mine, theirs))
        g = np.concatenate((np.zeros(len(mine), np.intp), np.ones(len(theirs), np.intp)))
        z = t.fluid._z.take(idx)
        c, rot, q, _ = shape_fit(z, ex.rest.take(idx), g, 2)
        goal = c.take(g) + rot.take(g) * q
        ex.rest[idx] = goal - goal.mean() if len(goal) else goal
        ex.group[theirs] = self._slot
        t.groups[other._slot] = None
        t.mode[other._slot] = _PLAIN
        return self

    def split(self) -> list["Group"]:
        """Split into connected parts (members linked when their rest offsets are closer than
        1.5 spacings); returns the parts, largest first (ties: lowest id). This handle becomes the
        first; the others are new groups with the same flags. A group in one piece returns
        ``[self]``."""
        idx = self.indices()
        t = self._table
        ex = t.extras
        if len(idx) < 2:
            return [self]
        q = ex.rest.take(idx)
        i, j = find_pairs(np.stack((q.real, q.imag), axis=1), _LINK * t.fluid.definition.spacing)
        label = connected_labels(len(idx), i, j)
        roots, part = np.unique(label, return_inverse=True)
        if len(roots) == 1:
            return [self]
        size = np.bincount(part)
        first_id = np.full(len(roots), np.iinfo(np.int64).max)
        np.minimum.at(first_id, part, t.fluid.ids.take(idx))
        order = np.lexsort((first_id, -size))
        out = [self]
        for rank, p in enumerate(order):
            members = idx[part == p]
            if rank > 0:
                out.append(t.new_slot(t.mode[self._slot], self.stiffness, self.damping))
                ex.group[members] = out[-1]._slot
            ex.rest[members] = ex.rest[members] - ex.rest[members].mean()
        return out

    def __repr__(self) -> str:
        state = f"{self.count} particles" if self.alive else "destroyed"
        return f"Group({sorted(self.flags) or 'plain'}, {state})"


def connected_labels(n: int, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Connected components of the graph of ``n`` nodes and edges (i, j): each node's label is
    the smallest node of its component (min-label propagation with pointer jumping)."""
    label = np.arange(n)
    while True:
        new = label.copy()
        np.minimum.at(new, i, label.take(j))
        np.minimum.at(new, j, label.take(i))
        new = new.take(new)
        if np.array_equal(new, label):
            return label
        label = new


class GroupTable:
    """The groups of one fluid: handles by slot and their settings, and the shape pass."""

    def __init__(self, fluid, extras) -> None:
        self.fluid = fluid
        self.extras = extras
        self.groups: list[Group | None] = []
        self.mode: list[int] = []
        self.stiffness: list[float] = []
        self.damping: list[float] = []

    def new_slot(self, mode: int, stiffness: float, damping: float) -> Group:
        slot = len(self.groups)
        group = Group(self, slot)
        self.groups.append(group)
        self.mode.append(mode)
        self.stiffness.append(stiffness)
        self.damping.append(damping)
        return group

    @property
    def active(self) -> bool:
        """Some live group holds a shape."""
        return any(m != _PLAIN for m in self.mode)

    def hold_shapes(self, fluid, dt: float) -> None:
        """Shape matching of every rigid and elastic group in one vectorised pass."""
        ex = self.extras
        mode = np.asarray(self.mode, dtype=np.int8)
        group = ex.group.astype(np.intp)
        shaped = np.flatnonzero(mode.take(np.maximum(group, 0)) * (group >= 0) > 0)
        if len(shaped) == 0:
            return
        n_groups = len(mode)
        g = group.take(shaped)
        z = fluid._z.take(shaped)
        v = fluid._v.take(shaped)
        c, rot, q, count = shape_fit(z, ex.rest.take(shaped), g, n_groups)
        arm = rot.take(g) * q
        goal = c.take(g) + arm
        rigid = mode.take(g) == _RIGID
        # Elastic: the pull of Müller's eq. 2, then damping relative to the rigid motion.
        alpha = per_step(np.asarray(self.stiffness), dt).take(g)
        pull = alpha * (goal - z)
        z_new = z + pull
        v_new = v + pull / dt
        # The pull is torque-free about c where the particles were, not where it leaves them: the
        # group's rigid motion is taken from before the pull (its momenta, at the new arms), and
        # only the motion relative to it is kept from after, scaled by (1 − damping).
        here = z_new - c.take(g)
        v_fit = rigid_velocity(v_new, here, here, g, n_groups, count)
        v_keep = rigid_velocity(v, z - c.take(g), here, g, n_groups, count)
        damp = per_step(np.asarray(self.damping), dt).take(g)
        v_new = v_keep + (1.0 - damp) * (v_new - v_fit)
        # Rigid: exactly on the fit, moving with the group's momenta.
        z_new = np.where(rigid, goal, z_new)
        v_new = np.where(rigid, rigid_velocity(v, z - c.take(g), arm, g, n_groups, count), v_new)
        # The fit may put a particle past the bounds (a group pressed into a corner turns its rest
        # shape there): its centre is put back onto them. Onto the bounds themselves, not a
        # particle radius in as the collision pass does: a rigid group slid against a bound fits
        # up to 1.3 px into that margin (the next step's projection takes it back out), and
        # clamping there would bend it by 7 %.
        x0, y0, x1, y1 = fluid.bounds
        z_new = np.clip(z_new.real, x0, x1) + 1j * np.clip(z_new.imag, y0, y1)
        # New arrays, not writes into the old: the query index knows positions by their array.
        z_all = fluid._z.copy()
        z_all[shaped] = z_new
        fluid._z = z_all
        fluid._v[shaped] = v_new
        ex.rest[shaped] = q


def create_group(fluid, box=None, circle=None, shape=None, kind: int = 0, flags=(), stiffness: float = 0.5,
                 damping: float = 0.1, velocity=(0.0, 0.0), exclude=None) -> Group:
    """``Fluid.create_group``: everything is checked before the first particle is added."""
    mode = parse_flags(flags)
    stiffness = check_fraction("stiffness", stiffness, GROUP_STIFFNESS)
    damping = check_fraction("damping", damping, GROUP_DAMPING)
    kind = fluid._kind_arg(kind, "create_group")
    pts = fill_points(fluid, box, circle, shape, exclude)
    if len(pts) == 0:
        raise ValueError("create_group: the region holds no particles (a group needs at least 1): it is "
                         "smaller than one spacing, outside the bounds or inside walls")
    ex = fluid._extras
    ids = fluid.add_particles(pts, velocity, int(kind))
    if ex.group is None:
        ex.group = np.full(fluid.count, -1, dtype=np.int32)
        ex.rest = np.zeros(fluid.count, dtype=complex)
        ex.groups = GroupTable(fluid, ex)
    group = ex.groups.new_slot(mode, stiffness, damping)
    new = np.arange(fluid.count - len(ids), fluid.count)
    z = fluid._z.take(new)
    ex.group[new] = group._slot
    ex.rest[new] = z - z.mean()
    return group
