"""The fluid's substep as a named pipeline of passes over one particle state.

As in LiquidFun's ``b2ParticleSystem::Solve``, a substep is a fixed list of passes, each a
function ``pass_(fluid, s)`` that reads and writes the ``Substep`` state ``s`` (and the fluid's
particle arrays); ``Fluid.step`` runs the list of its solver once per substep. Each pass does one
thing and delegates its arithmetic to the module that holds that pass's numpy reference and its
compiled twin side by side (resolved once by the fluid's backend):

=====================  ===========================================  ==========================
pass                   what                                         arithmetic in
=====================  ===========================================  ==========================
predict                v* = v + g·dt (speed cap), p = x + v*·dt     here
move_bodies            the bodies' colliders at the substep's end   ``coupling``
collide_predicted      p out of walls and bounds (tunnel-proof)     ``boundary``, ``collide``
sort_by_prediction     all particle arrays into p's cell order      ``neighbors``
find_neighbours        unique pairs closer than h                   ``neighbors``
predicted_tension      each kind's surface tension (Akinci's        ``tension``
                       cohesion and curvature) on v* and p, before
                       the density solve
list_walls             the static walls' contact list of the        ``wall_list``
                       substep (``walls_each_iteration``,
                       ``wall_density``; else nothing)
solve_density          PBF density constraint, Jacobi + Chebyshev   ``pbf``
                       iterations (grains: contacts with Coulomb    ``granular``
                       friction instead, and on walls), a fixed     ``boundary``, ``coupling``
                       count or to ``density_tolerance``; walls     and ``collide``,
                       and bodies after the last (static walls      ``wall_list``
                       after each from the list:
                       ``walls_each_iteration``; the walls'
                       density inside each: ``wall_density``,
                       and near a body always)
respond_to_contacts    v = (p − x)/dt, friction, restitution,       ``response``
                       impulses to walls and bodies
project_compression    the velocities' compression rate removed     ``divergence``
                       (Jacobi steps of a DFSPH-style projection)
viscosity              XSPH velocity smoothing (a share of it at    ``pbf``
                       the free surface: ``xsph_surface``)
confine_vorticity      vorticity confinement: each particle pushed  ``vorticity``
                       around the nearest concentration of the
                       velocity's curl (``FluidDef.vorticity``;
                       else nothing)
kind_tension           SPH, DFSPH: the same on the velocity the     ``tension``
                       substep ends with
hold_wall_particles    wall particles back on their anchors, v = 0  ``behaviours``
kind_viscosity         each kind's own ν: pair sweeps, no slip at   ``viscosity``
                       static walls
credit_bounds          the bounds clamp's push to walls on them     here
sort                   all particle arrays into x's cell order      ``neighbors``
sph_forces             pressure + viscosity accelerations, ρ        ``sph``
integrate              symplectic Euler v += a·dt, p = x + v·dt     here
sph_compression        SPH: the new velocity's compression rate     ``divergence``
                       removed inside the water, then p again
                       (``sph_velocity_iterations``; else nothing)
collide                p out of bodies, walls and bounds            ``boundary``, ``coupling``
                                                                    and ``collide``
respond_to_pushes      a pushed particle leaves with its move's     ``response``
                       velocity, then friction and restitution
commit                 positions, velocities, densities, contacts   here
share_with_bodies      bodies and touching particles share the      ``coupling``
                       contacts' impulses (contact-mass solve)
sort_with_stiffness    ``sort``; DFSPH's warm-start stiffness       ``dfsph``
                       follows the particles
dfsph_pressure         the divergence-free and constant-density      ``dfsph``
                       solves on the velocities (walls and bounds
                       inside them), then p = x + v·dt
report_held            a particle a wall held in the solves          here
                       touches it (contacts, ``touching``)
=====================  ===========================================  ==========================

``PBF``, ``SPH`` and ``DFSPH`` name the three solvers' lists. The spouts before the substeps and
the groups, colour mixing, lifetimes, drains and contact report after them are the step's own
(``Fluid.step``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from liquidplay.fluid import dfsph, divergence, granular, pbf, sph, vorticity
from liquidplay.fluid.backend import NUMPY
from liquidplay.fluid.body_rows import Frames
from liquidplay.fluid.boundary import Colliders
from liquidplay.fluid.neighbors import CellIndex, cell_keys, cell_order
from liquidplay.fluid.pbf import chebyshev_weight
from liquidplay.fluid.response import contact_velocity_loop, fix_impulses, merge_first_contacts, wall_velocity
from liquidplay.fluid.wall_list import WALL_SLACK, WallList, bound_cover, wall_tables

__all__ = ["DFSPH", "PBF", "PIPELINES", "SPH", "Substep", "passes_for"]


@dataclass
class Substep:
    """The state the passes of one substep share. Positions and velocities are complex px and
    px/s; contacts are (normal, mu, vw, owner) per particle (``Fluid._collide``)."""

    dt: float
    """The substep's duration (s)."""
    walls: Colliders
    """The static walls, built once per step."""
    coupled: bool
    """Whether any body's shape takes part (then ``bodies`` holds their swept colliders)."""
    bodies: Colliders | None = None
    x: np.ndarray | None = None
    """Positions at the substep's start."""
    v: np.ndarray | None = None
    """The predicted velocity (before the contacts' response)."""
    p: np.ndarray | None = None
    """Predicted, then projected positions."""
    keys: np.ndarray | None = None
    """Sorted cell keys of ``p`` (from ``sort_by_prediction``) and the grid's row width."""
    ncols: int = 0
    i: np.ndarray | None = None
    j: np.ndarray | None = None
    """The substep's pairs (i < j, closer than h); they may be views of the backend's search work
    arrays (``pairs(scratch=True)``), valid until the next substep's search."""
    index: CellIndex | None = None
    """The particles' cell index (coupled PBF only: bodies find their candidates in it)."""
    rho: np.ndarray | None = None
    first: tuple | None = None
    """Contacts of the predicted positions."""
    last: tuple | None = None
    """Contacts of the final projection."""
    acc: np.ndarray | None = None
    """SPH: the pair accelerations (complex px/s²)."""
    clamped: np.ndarray | None = None
    """PBF: each particle's move by the bounds clamp between iterations (complex px), or None."""
    v_new: np.ndarray | None = None
    """The velocity the substep ends with."""
    clip: object = None
    """DFSPH: the walls' and bounds' constraints inside its solves (``dfsph.WallClip``)."""
    inv_mass: np.ndarray | None = None
    """m0/m_i per particle in the sorted order, or None while every kind has m0
    (``FluidKind.density``; set by ``find_neighbours``)."""
    ratio: np.ndarray | None = None
    """m_i/m0 per particle in the sorted order, or None (the impulses' factor)."""
    grains: Grains | None = None
    """PBF: the substep's grains and the pairs split between them and the liquid (``granular``);
    None without grains."""
    near_walls: WallList | None = None
    """PBF: the static walls' contact list (``list_walls``), or None when no pass uses it."""


@dataclass
class Grains:
    """The grains of one PBF substep: the pairs split by ``granular.KindGrains.split`` into two
    liquid particles (the density constraint, XSPH) or a grain in them (contacts with friction),
    and what the contacts carry from one iteration to the next."""

    li: np.ndarray
    lj: np.ndarray
    gi: np.ndarray
    gj: np.ndarray
    mu: np.ndarray
    """Each grain pair's μ."""
    mu_particle: np.ndarray
    """Each particle's μ (0 for a liquid one)."""
    d0: np.ndarray
    """Each grain pair's contact distance (units)."""
    grain: np.ndarray | None = None
    """The grains' indices."""
    resting: np.ndarray | None = None
    """The grains the prediction found on a static wall or bound."""
    target: np.ndarray | None = None
    """Each grain pair's distance the iterations push it back to (``KindGrains.targets``)."""
    pushed: np.ndarray | None = None
    rubbed: np.ndarray | None = None
    """Each grain pair's normal push and friction so far in the substep (units)."""


# -- PBF ----------------------------------------------------------------------------------------
def predict(fluid, s: Substep) -> None:
    s.x = fluid._z
    loop = fluid.backend.kernel(predict_loop)
    if loop is None:
        s.v = fluid._cap_speed(fluid._v + fluid._gravity() * s.dt, s.dt)
        s.p = s.x + s.v * s.dt
        return
    g = fluid._gravity_vector()
    vmax = fluid._max_travel(s.dt) / s.dt
    s.v, s.p, near = loop(s.x, fluid._v, fluid._kind, fluid._gravity_scale, g.real, g.imag, s.dt, vmax)
    if len(near):
        # The few particles near the speed cap get the numpy reference's own |v| and scaling.
        v = s.v.take(near)
        speed = np.abs(v)
        fast = np.flatnonzero(speed > vmax)
        if len(fast):
            k = near.take(fast)
            s.v[k] = v.take(fast) * (vmax / speed.take(fast))
            s.p[k] = s.x.take(k) + s.v.take(k) * s.dt


def predict_loop(x, v, kind, gravity_scale, gx, gy, dt, vmax):
    """``predict``'s v* = v + g·dt and p = x + v*·dt for numba, in numpy's arithmetic (a real
    factor times a complex number is a complex product with a zero imaginary part, signed zeros
    included). The speed cap is left to the caller: numpy's |v| is not C's hypot, so this returns
    the particles whose |v*| may reach ``vmax`` (|v*|² ≥ vmax²·(1 − 10⁻¹²): far outside
    rounding) for it to cap. Returns (v*, p, those indices)."""
    n = x.shape[0]
    v_out = np.empty(n, dtype=np.complex128)
    p = np.empty(n, dtype=np.complex128)
    near = np.empty(n, dtype=np.intp)
    n_near = 0
    limit = vmax * vmax * (1.0 - 1e-12)
    for k in range(n):
        s = gravity_scale[kind[k]]
        ax = gx * s - gy * 0.0
        ay = gx * 0.0 + gy * s
        vk = v[k] + complex(ax * dt - ay * 0.0, ax * 0.0 + ay * dt)
        v_out[k] = vk
        p[k] = x[k] + complex(vk.real * dt - vk.imag * 0.0, vk.real * 0.0 + vk.imag * dt)
        if vk.real * vk.real + vk.imag * vk.imag >= limit:
            near[n_near] = k
            n_near += 1
    return v_out, p, near[:n_near].copy()


def move_bodies(fluid, s: Substep) -> None:
    """The bodies' colliders at their poses at the end of this substep, swept from the previous
    ones (``BodyCoupling.colliders``); none when no body takes part."""
    if s.coupled:
        s.bodies = fluid._coupling.colliders()


def collide_predicted(fluid, s: Substep) -> None:
    s.first = fluid._collide(s.p, s.x, s.walls, None, s.dt)


def sort_by_prediction(fluid, s: Substep) -> None:
    """Sort by the predicted positions: the pair search and every later gather use them."""
    keys, s.ncols = cell_keys(s.p.real, s.p.imag, fluid.h, fluid.backend)
    order = np.argsort(keys, kind="stable")
    fluid._keep(order)
    s.x, s.v, s.p = fluid._z, s.v.take(order), s.p.take(order)
    normal0, mu0, vw0, own0 = s.first
    normal0, mu0 = normal0.take(order), mu0.take(order)
    if own0 is not fluid._no_owner_cache:
        own0 = own0.take(order)
    if vw0 is not None:
        vw0 = vw0.take(order)
    s.first = (normal0, mu0, vw0, own0)
    s.keys = keys.take(order)


def find_neighbours(fluid, s: Substep) -> None:
    """The pairs, and each particle's mass ratio in the order the later passes see."""
    s.inv_mass, s.ratio = fluid._inverse_masses(), fluid._step_ratios()
    if s.keys is not None:
        s.i, s.j = fluid.backend.pairs(s.p, fluid.h, s.keys, s.ncols, scratch=True)
        s.index = CellIndex.of_sorted(s.p, s.keys, s.ncols, fluid.h, fluid.backend) if s.coupled else None
    else:
        s.i, s.j = fluid.backend.pairs(s.x, fluid.h, scratch=True)


def list_walls(fluid, s: Substep) -> None:
    """The static walls' contact list of the substep (``wall_list``): the broad phase once, for
    the iterations' wall projections (``walls_each_iteration``) and the walls' density
    (``wall_density``); nothing when neither is on."""
    d = fluid.definition
    if not (d.walls_each_iteration or d.wall_density):
        return
    walls = s.walls
    s.near_walls = near = WallList.build(walls, s.p, fluid.bounds, fluid.h - fluid.radius, fluid.wall_radius,
                                         WALL_SLACK * d.spacing, fluid.backend)
    if d.wall_density and len(near.near):
        near.cover = _bound_cover(fluid, walls)


def _bound_cover(fluid, walls: Colliders):
    """``wall_list.bound_cover`` of the static ``walls``, kept while they are the same."""
    cached = fluid._wall_cover
    if cached is None or cached[0] is not walls:
        fluid._wall_cover = cached = (walls, bound_cover(walls, fluid.bounds, fluid.definition.spacing))
    return cached[1]


def cap_travel(p: np.ndarray, x: np.ndarray, travel: float) -> int:
    """Shorten in place every move from ``x`` to ``p`` (complex px) longer than ``travel`` px to
    that length. The walls' broad phase finds a particle's colliders within the largest travel of
    a substep (``boundary``), which the speed cap keeps true of the prediction; the density solve
    can move a particle further when it starts deeply overlapped (particles put down on others:
    without this, 46 of 600 put down at random against a thin segment crossed it in one frame),
    and such a particle would pass a wall unseen. Returns how many moves it shortened."""
    move = p - x
    far = np.flatnonzero(np.abs(move) > travel)
    if len(far):
        step = move.take(far)
        p[far] = x.take(far) + step * (travel / np.abs(step))
    return len(far)


PLACED_COMPRESSION = 0.001
"""Compression of a particle just put down that ``settle_placed`` leaves to the water, by the
particles' own density: 1 + this times ρ0 (the rest lattice sums to ρ0 within rounding, a random
fill at ρ0 reads 1.5–2 ρ0 in its clumps). What is left above it becomes speed at 1/Δt: settled
to 1.02 ρ0 instead, a random fill at rest in zero gravity still left at 95–115 px/s."""

WALL_PLACED_COMPRESSION = 0.04
"""The same by the density with the walls' share in it (a fill on the rest lattice reads
1.03 ρ0 in the corners of a tank under the walls' density, which is no placement's doing)."""

OVERLAP = 0.75
"""Closest a particle just put down may come to another, in spacings, before ``settle_placed``
takes the placement for an overlap (settled water's nearest neighbours lie 0.96–1 spacing apart,
``add_box`` merges into water from 0.85)."""

SETTLE_ITERATIONS = (12, 4)
"""Most PBF iterations of each round of ``settle_placed``: against the particles' own density,
then with the walls'. A random fill at ρ0 in zero gravity then leaves at 22 px/s (95th
percentile; 6 px/s after 30 and 8, but a spout pouring into a pool under its surface, whose
neighbours stay hydrostatically compressed, then cost 17 ms more a frame at 3,220 particles).
A stage stops once the particles it judges are within its limit."""

SETTLE_ROUNDS = 8
"""Most rounds of ``settle_placed`` in one substep. A round moves no particle further than the
substep's largest travel (``Fluid._max_travel``, the walls' broad phase reach) and is then
projected out of the walls; another round follows only while the travel cut a move short and
the placement is not yet settled. A random fill's clumps need up to about two spacings, a
hundred particles put at one point several rounds (with two, what was left came apart in the
compiled solve, whose last bits differ from numpy's, and the backends ended a frame up to
19 px apart)."""


def settle_placed(fluid, s: Substep) -> None:
    """Pre-stabilisation of particles just put down (Macklin et al. 2014 §5.1).

    PBF turns an overlap into speed at 1/Δt: a fill put down at random positions at ρ0 left at
    the speed cap (1,656 px/s at the default spacing), and particles added or moved onto others
    (``add_particles``, ``set_positions``: a spout, a rule, the game's push-out of water from
    rock) kicked their neighbours. In the first substep after such a placement, the placed
    particles' compression is projected away on the start and the predicted positions alike,
    so it moves them and the particles they overlap but gives nobody speed: a placement's
    overlap is no compression the water built, and its energy is not the water's to keep.

    Only a placement that comes closer to another particle than ``OVERLAP`` spacings is settled
    (a spout's rows, a fill on the lattice and water merged into a pool are not, and cost one
    distance test over their pairs). The projection is the density iteration itself, over the
    pairs with a placed particle or one within its reach in them (each of those judged by its whole
    density), against a rest density raised by ``PLACED_COMPRESSION`` (compression-only: a
    particle at most that dense does not move), then with the walls' density to
    ``WALL_PLACED_COMPRESSION``; in rounds that each move a particle at most the substep's
    largest travel, their start positions then projected out of walls and bodies against where
    they were, so nothing is carried through a wall. What ``SETTLE_ROUNDS`` leave goes on in the
    next substep, and what the frame leaves to the solver. The iterations are the numpy
    reference's on either backend: a degenerate placement (a hundred particles put at one point)
    comes apart chaotically, and over its iterations the backends' last-bit differences grew to
    2·10⁻⁶ px; with one arithmetic the settled state is the same on both. Grains keep their own
    pre-stabilisation (``granular``), a group's particles the shape the group gives them
    (``groups``)."""
    if not fluid._placed:
        return
    placed = np.isin(fluid._ids, np.concatenate(fluid._placed), kind="table")
    fluid._placed = []
    carried, fluid._settling = fluid._settling, False  # a settling carried over from the last substep
    if fluid._grains.present:
        placed &= fluid._grains.kind_mu.take(fluid._kind) == 0.0
    if fluid._extras.group is not None:
        placed &= fluid._extras.group < 0  # a group's particles keep the shape it gives them
    touching = np.flatnonzero(placed.take(s.i) | placed.take(s.j))
    if len(touching) == 0:
        return
    pi, pj = s.i.take(touching), s.j.take(touching)
    if not carried:
        # Only a placement closer to another particle than OVERLAP spacings is settled: a
        # spout's rows, a fill on the lattice and water merged into a pool are not.
        if not np.any(np.abs(s.x.take(pi) - s.x.take(pj)) < OVERLAP * fluid.definition.spacing):
            return
    # The placed particles and every particle within their reach are judged, each by its whole
    # density: the pairs with one of them in it. The iterations run on those pairs' particles
    # alone (``local``, sorted), renumbered: per-particle arrays of a few dozen, not of the fluid.
    near = placed.copy()
    near[pi] = True
    near[pj] = True
    touching = np.flatnonzero(near.take(s.i) | near.take(s.j))
    i, j = s.i.take(touching), s.j.take(touching)
    local = np.unique(np.concatenate((i, j)))
    i, j = np.searchsorted(local, i), np.searchsorted(local, j)
    judged = np.flatnonzero(near.take(local))
    inv_mass = None if s.inv_mass is None else s.inv_mass.take(local)
    d = fluid.definition
    walls_nearby = s.near_walls.restricted(local) if d.wall_density and s.near_walls is not None else None
    limits = ((1.0 + PLACED_COMPRESSION) * d.rest_density, (1.0 + WALL_PLACED_COMPRESSION) * d.rest_density)
    travel = fluid._max_travel(s.dt)
    moved_any = False
    start = s.x.take(local)
    for _ in range(SETTLE_ROUNDS):
        # The compression of the start positions: the prediction adds the substep's own (gravity
        # pressing water into the floor is no placement). The pairs are the prediction's.
        z = start.copy()
        settled = True
        for walls, limit, count in zip((False, True), limits, SETTLE_ITERATIONS):
            wall = None
            within = False
            for _ in range(count):
                if walls and walls_nearby is not None:  # PBF's walls' density
                    wall = walls_nearby.density(z, fluid._wall_tables, fluid.bounds, NUMPY)
                rho = NUMPY.pbf_iteration(
                    z, i, j, fluid.h, fluid.mass, limit, d.relaxation, 0.0, 0.0, 4, fluid._grad_ref, d.omega,
                    inv_mass=inv_mass, bounds=fluid._bound_rows if walls and wall is None else None, wall=wall,
                    kernel=fluid._kernel)
                fluid._extras.pin_rows(z, local)  # wall particles yield nothing
                within = not np.any(rho.take(judged) > limit)
                if within:
                    break
            settled = settled and within
        changed = np.flatnonzero(z != start)
        if len(changed) == 0:
            break
        rows = local.take(changed)
        was = start.take(changed)
        moved = z.take(changed)
        shortened = cap_travel(moved, was, travel)
        # The start positions must stay on their side of every wall and body: projected out of
        # them against where they were, as a prediction is (no impulse: nothing struck them).
        fluid._collide(moved, was, s.walls, s.bodies, s.dt, count_displacement=False, particles=rows)
        if s.p is not None:  # PBF's prediction moves with its start
            s.p[rows] += moved - was
        s.x[rows] = moved
        start[changed] = moved
        moved_any = True
        if settled or not shortened:
            break  # another round only helps a move the travel cut short
    if moved_any and s.near_walls is not None:
        list_walls(fluid, s)  # the walls near the moved predictions
    if not settled:
        fluid._placed = [fluid._ids.take(np.flatnonzero(placed))]  # the rest in the next substep
        fluid._settling = True


def solve_density(fluid, s: Substep) -> None:
    """The PBF iterations. Between them only the bounds are enforced (inside the iteration's own
    pass); walls and bodies are projected after the prediction and after the last iteration:
    sides are decided against the substep's start, so that stays tunnel-proof, and an iteration
    moves a particle by far less than a radius. ``FluidDef.walls_each_iteration`` also projects
    the static walls after every iteration (Macklin & Müller's order), over the substep's contact
    list (``list_walls``): water resting on segment walls inside the bounds then settles as it
    does on the bounds. ``FluidDef.wall_density`` adds the walls' density to each iteration's
    constraint and credits the walls its push. ``FluidDef.density_tolerance`` ends the
    iterations early once the solver's own mean compression is within it: the last one run is
    then an extrapolated (Chebyshev) iterate, followed by the full collision pass as always."""
    d = fluid.definition
    # Grains leave the density constraint to contacts with friction (``granular``), swept after
    # each iteration; the Chebyshev step does not extrapolate their moves.
    g = s.grains = _begin_grains(fluid, s)
    li, lj = (s.i, s.j) if g is None else (g.li, g.lj)
    p = s.p
    x0, y0, x1, y1 = fluid.bounds
    r = fluid.wall_radius
    inside_bounds = (x0 + r, y0 + r, x1 - r, y1 - r)
    # What the bounds clamp between iterations pushes, a wall lying on the bound must report
    # (else the floor of a tank drawn on the bounds carries a quarter of the water).
    s.clamped = np.zeros(len(p), dtype=complex) if s.walls.count else None
    # Chebyshev semi-iterative acceleration of the Jacobi iterations (Wang 2015): each
    # iteration's result is extrapolated from the one before it by a weight that grows with the
    # iteration count towards 2/(1 + √(1 − ρ²)). The last iteration is plain Jacobi, so the
    # walls and bodies see an ordinary projection.
    accelerate = d.chebyshev > 0.0 and d.iterations > 2
    previous = p.copy() if accelerate else None
    clamped_previous = np.zeros(len(p), dtype=complex) if accelerate and s.clamped is not None else None
    weight = 1.0
    rho = fluid._rho
    frames, by_bodies = _body_frames(fluid, s, g)
    body = None if frames is None else (frames, fluid._body_rows)
    near = s.near_walls
    # The walls' density: everywhere (``wall_density``) or for the particles near a body.
    dense = near if d.wall_density else _walls_by_bodies(fluid, s, by_bodies)
    wall = None
    bound_rows = None if d.wall_density else fluid._bound_rows  # the walls' density has the bounds
    per_dt = fluid.mass / s.dt
    # An adaptive count stops after the iteration whose own density error (of the positions it
    # started from) is within ``density_tolerance``, once ``min_iterations`` have run.
    adaptive = d.density_tolerance > 0.0
    limit = (1.0 + d.density_tolerance) * d.rest_density * len(p)
    for it in range(d.iterations):
        last = it == d.iterations - 1
        if accelerate:
            weight = chebyshev_weight(it, d.chebyshev, weight) if not last else 1.0
            if g is not None:
                previous[g.grain] = p.take(g.grain)
        if dense is not None:
            wall = dense.density(p, fluid._wall_tables, fluid.bounds, fluid.backend)
        rho = fluid.backend.pbf_iteration(p, li, lj, fluid.h, fluid.mass, d.rest_density, d.relaxation,
                                          d.scorr_k, d.scorr_dq * fluid.h, 4, fluid._grad_ref, d.omega,
                                          clamp=None if last else inside_bounds, clamped=s.clamped,
                                          clamped_previous=clamped_previous, previous=previous, weight=weight,
                                          inv_mass=s.inv_mass, bounds=bound_rows, body=body, wall=wall,
                                          kernel=fluid._kernel)
        if wall is not None:
            dense.credit(fluid._wall_impulse, per_dt, s.ratio, weight, fluid.backend)
        if adaptive and not last and it + 1 >= d.min_iterations:
            # mean max(ρ/ρ0 − 1, 0) ≤ tolerance, as Σ max(ρ, ρ0) ≤ (1 + tolerance) ρ0 n.
            last = float(np.maximum(rho, d.rest_density).sum()) <= limit
        if g is not None:
            _sweep_grains(fluid, s, g, last)
        if last:
            cap_travel(p, s.x, fluid._max_travel(s.dt))
            before = p.copy() if g is not None else None
            s.last = fluid._collide(p, s.x, s.walls, s.bodies, s.dt, index=s.index)
            if g is not None:
                fluid._grains.rub_on_walls(p, s.x, s.v, before, s.dt, s.last, g.mu_particle, fluid._n_walls)
        elif d.walls_each_iteration:
            # The static walls of the substep's list; the next Chebyshev step extrapolates from
            # the projected iterate (``previous`` moves with it): the walls' push enters once,
            # as the impulse they were credited with, not amplified.
            near.project(p, s.x, s.walls, fluid.wall_radius, fluid._wall_impulse, per_dt, s.ratio, previous,
                         fluid.backend)
        fluid._extras.pin(p)  # wall particles yield nothing to an iteration
        if last:
            break
    fluid.last_iterations.append(it + 1)
    if g is not None:  # every particle's density, the grains' neighbours included
        _, r2, _ = pbf.pair_geometry(p, s.i, s.j)
        rho = pbf.density(len(p), s.i, s.j, r2, fluid.h, fluid.mass, fluid._kernel)
    s.rho = rho


def _body_frames(fluid, s: Substep, g: Grains | None):
    """The frames of the bodies' rows (``body_rows``) for this substep's density solve: the
    particles near a body shape (``BodyRows.reach``), but grains (no pressure) and wall particles
    (pinned); None without any. And, from the same search, the particles within
    ``BodyRows.film_reach`` of a body shape that may lie close enough to a static wall or a bound
    for both to reach them (``_shapes_near_walls``), the same ones left out; None without any."""
    if fluid._body_rows is None or not s.coupled or s.bodies is None or s.index is None:
        return None, None
    f, by_bodies = fluid._body_rows.frames(s.bodies, fluid._coupling.shape_rows, s.p, s.index,
                                           _shapes_near_walls(fluid, s), fluid._coupling.shape_faces)
    if len(by_bodies) == 0:
        by_bodies = None
    anchor = fluid._extras.anchor
    held = None if anchor is None else ~np.isnan(anchor.real)
    if g is not None:
        held = (g.mu_particle > 0) if held is None else held | (g.mu_particle > 0)
    if held is not None and by_bodies is not None:
        by_bodies = by_bodies.take(np.flatnonzero(~held.take(by_bodies)))
    if f is None:
        return None, by_bodies
    if held is not None:
        keep = np.flatnonzero(~held.take(f.particle))
        if len(keep) == 0:
            return None, by_bodies
        f = Frames(*(a.take(keep) for a in (f.particle, f.collider, f.rows, f.distance, f.normal, f.anchor)),
                   f.faces)
    return f, by_bodies


_PAIR_TEST_LIMIT = 50_000
"""Bodies × walls above which ``_shapes_near_walls`` takes every shape as near (its box test is a
dense matrix of that size)."""


def _shapes_near_walls(fluid, s: Substep) -> np.ndarray | None:
    """Per body shape: whether its inflated box lies within the film's reach (``BodyRows.film_reach``
    plus the walls' density reach and ``WALL_SLACK``) of a bound or of a static wall's inflated
    box; None when none does, so the film search (``BodyRows.frames``) lists the particles of
    those only. Flagging a shape that is not near changes nothing but the search's cost: the
    particles it adds lie out of every wall's reach (``WallList.build_for`` lists none of them)."""
    b = s.bodies
    reach = fluid._body_rows.film_reach + fluid.h - fluid.radius + WALL_SLACK * fluid.definition.spacing
    w = s.walls
    loop = fluid.backend.kernel(shapes_near_walls_loop)
    if loop is not None:
        near = loop(*b._box, np.asarray(fluid.bounds, dtype=float), *(w._box if w.count else _NO_BOXES), reach)
        return near if len(near) else None
    bx0, bx1, by0, by1 = b._box
    x0, y0, x1, y1 = fluid.bounds
    near = (bx0 - x0 < reach) | (x1 - bx1 < reach) | (by0 - y0 < reach) | (y1 - by1 < reach)
    if w.count and b.count * w.count > _PAIR_TEST_LIMIT:
        near[:] = True
    elif w.count:
        wx0, wx1, wy0, wy1 = w._box
        near |= ((bx0[:, None] < wx1[None, :] + reach) & (bx1[:, None] > wx0[None, :] - reach)
                 & (by0[:, None] < wy1[None, :] + reach) & (by1[:, None] > wy0[None, :] - reach)).any(axis=1)
    return near if near.any() else None


_NO_BOXES = (np.zeros(0),) * 4


def shapes_near_walls_loop(bx0, bx1, by0, by1, bounds, wx0, wx1, wy0, wy1, reach):
    """``_shapes_near_walls``' test for numba, every shape against every wall (no dense matrix):
    the near flags, or an empty array when no shape is near."""
    m = bx0.shape[0]
    near = np.zeros(m, dtype=np.bool_)
    x0, y0, x1, y1 = bounds[0], bounds[1], bounds[2], bounds[3]
    any_near = False
    for c in range(m):
        hit = bx0[c] - x0 < reach or x1 - bx1[c] < reach or by0[c] - y0 < reach or y1 - by1[c] < reach
        k = 0
        while not hit and k < wx0.shape[0]:
            hit = (bx0[c] < wx1[k] + reach and bx1[c] > wx0[k] - reach and by0[c] < wy1[k] + reach
                   and by1[c] > wy0[k] - reach)
            k += 1
        near[c] = hit
        any_near = any_near or hit
    return near if any_near else near[:0]


def _walls_by_bodies(fluid, s: Substep, particles: np.ndarray | None) -> WallList | None:
    """The walls' density (``wall_list``) for the ``particles`` near a body, or None when none of
    them lies within its reach of a static wall or a bound.

    Water squeezed between a heavy body and a wall that counts nothing stays a film two rows thick
    that carries the body: its row on the wall is under-dense (the rows beyond the wall are
    missing), so it has no pressure to flow out sideways, packs tighter than the lattice along
    the wall and holds up the row the body presses on. With the wall's rows counted that row
    carries pressure too and the film drains to one row (``body_rows``). Elsewhere the walls
    count nothing unless ``FluidDef.wall_density`` is on (off by default: the dam-break front
    then runs 12.8 % ahead of Martin & Moyce). Where the bounds already carry pressure
    (``pbf.bound_rows``, kinds of other density) only the static walls are added."""
    if particles is None or len(particles) == 0:
        return None
    d = fluid.definition
    bounds = s.inv_mass is None or fluid._bound_rows is None
    dense = WallList.build_for(s.walls, s.p, particles, fluid.bounds, fluid.h - fluid.radius, fluid.radius,
                               WALL_SLACK * d.spacing, fluid.backend, bounds)
    if len(dense.tp) == 0 and len(dense.near) == 0:
        return None
    if fluid._wall_tables is None:
        fluid._wall_tables = wall_tables(d.spacing, fluid.h, fluid._kernel)
    if len(dense.near):
        dense.cover = _bound_cover(fluid, s.walls)
    return dense


def _begin_grains(fluid, s: Substep) -> Grains | None:
    """The substep's grains (None without any), after the pre-stabilisation (Macklin 2014 §5.1):
    the overlaps the substep starts with are resolved on x and p alike, so they move the grains
    apart without giving them speed, and kept out of the walls from the side each grain started
    on (no impulse: nothing hit them). ``s.x`` becomes the moved start positions."""
    split = fluid._grains.split(fluid._kind, fluid._ids, s.p, s.i, s.j, fluid.definition.spacing)
    if split is None:
        return None
    g = Grains(*split)
    g.grain = grain = np.flatnonzero(g.mu_particle > 0)
    g.pushed, g.rubbed = np.zeros(len(g.gi)), np.zeros(len(g.gi))
    moved = fluid._grains.prestabilize(s.x, g.gi, g.gj, g.mu, g.d0, fluid.backend, s.inv_mass)
    moved[grain] = _grains_on_walls(fluid, s, moved.take(grain), s.x.take(grain), grain, g, False)
    normal0, _, _, own0 = s.first
    g.resting = grain.take(np.flatnonzero((normal0.take(grain) != 0) & (own0.take(grain) < fluid._n_walls)))
    s.p += moved - s.x
    s.x = moved
    g.target = fluid._grains.targets(moved, g.gi, g.gj, g.d0)
    return g


def _sweep_grains(fluid, s: Substep, g: Grains, last: bool) -> None:
    """One iteration's ``granular.SWEEPS`` sweeps of the grain contacts on ``s.p``; then (but
    after the last iteration, which projects every particle) the walls hold the grains resting on
    them: a pile's bottom row pushed into the floor by the rows above would otherwise give way
    until the last iteration, and the rows above sink into it."""
    for _ in range(granular.SWEEPS):
        fluid._grains.project(s.p, s.x, g.gi, g.gj, g.mu, g.target, g.d0, g.pushed, g.rubbed, fluid.backend,
                              s.inv_mass)
    if not last and len(g.resting):
        k = g.resting
        s.p[k] = _grains_on_walls(fluid, s, s.p.take(k), s.x.take(k), k, g, True)


def _grains_on_walls(fluid, s: Substep, z: np.ndarray, start: np.ndarray, grain: np.ndarray, g: Grains,
                     count: bool) -> np.ndarray:
    """The grains' positions ``z`` (complex, ``grain`` their indices) projected out of the static
    walls and bounds from their sides at ``start``, then rubbed on them (``KindGrains.rub_on_walls``,
    with no approach of their own); ``count``: the pushes go into the walls' impulses. Returns
    the new positions."""
    before = z.copy()
    contacts = fluid._collide(z, start, s.walls, None, s.dt, count_displacement=count, particles=grain)
    fluid._grains.rub_on_walls(z, start, np.zeros(len(z), dtype=complex), before, s.dt, contacts,
                               g.mu_particle.take(grain), fluid._n_walls)
    return z


def respond_to_contacts(fluid, s: Substep) -> None:
    """A particle that touched a wall at any point of the substep feels its friction; the last
    projection alone misses those already resting exactly on the surface."""
    d = fluid.definition
    cp = fluid._coupling
    kernel = fluid.backend.kernel(contact_velocity_loop)
    normal, mu, vw, own = s.last
    if kernel is not None:
        none = fluid._no_vector
        normal0, mu0, vw0, own0 = s.first
        s.v_new, normal, own = kernel(
            s.p, s.x, s.v, s.dt, normal, mu, none if vw is None else vw, own, normal0, mu0,
            none if vw0 is None else vw0, own0, d.restitution, fluid.mass, fluid.radius, fluid._n_walls,
            *cp.impulse_targets(), fluid._wall_impulse, fluid._no_scalar if s.ratio is None else s.ratio)
    else:
        normal, mu, vw, own = merge_first_contacts(s.last, s.first)
        v_new, hit, dv = wall_velocity((s.p - s.x) / s.dt, s.v, normal, mu, d.restitution, vw)
        fix_impulses(hit, dv, own, s.p, normal, fluid.mass, fluid.radius, fluid._n_walls, cp, fluid._wall_impulse,
                     s.ratio)
        s.v_new = v_new
    s.last = (normal, mu, vw, own)


def project_compression(fluid, s: Substep) -> None:
    """The velocities' compression rate removed (``divergence``), ``FluidDef.velocity_iterations``
    Jacobi steps; nothing at 0."""
    d = fluid.definition
    if d.velocity_iterations <= 0:
        return
    i, j = (s.i, s.j) if s.grains is None else (s.grains.li, s.grains.lj)  # grains have no pressure
    args = (s.v_new, s.p, i, j, fluid.h, fluid.mass, d.rest_density, d.relaxation, fluid._grad_ref,
            d.velocity_iterations, s.inv_mass)
    loop = fluid.backend.kernel(divergence.project_compression_loop)
    s.v_new = divergence.project_compression(*args) if loop is None else loop(*args)


def viscosity(fluid, s: Substep) -> None:
    """XSPH over the liquid's pairs (grains carry no viscosity: ``granular``); a pair reaching
    out of the water takes ``FluidDef.xsph_surface`` of it, judged by the solve's last density."""
    d = fluid.definition
    i, j = (s.i, s.j) if s.grains is None else (s.grains.li, s.grains.lj)
    full = None if d.xsph_surface == 1.0 else s.rho >= pbf.FULL * d.rest_density
    s.v_new = fluid.backend.xsph(s.v_new, s.p, i, j, s.rho, fluid.h, fluid.mass, d.xsph, s.inv_mass, full,
                                 d.xsph_surface)


def confine_vorticity(fluid, s: Substep) -> None:
    """Vorticity confinement on the smoothed velocities (``vorticity``), ε =
    ``FluidDef.vorticity`` px/s; nothing at 0. After XSPH, so that it puts back the spin the
    smoothing took; over the liquid's pairs (grains do not swirl) and the solve's last densities."""
    d = fluid.definition
    if d.vorticity <= 0.0:
        return
    i, j = (s.i, s.j) if s.grains is None else (s.grains.li, s.grains.lj)
    args = (s.v_new, s.p, i, j, s.rho, fluid.h, fluid.mass, fluid._curl_scale, d.vorticity, s.dt)
    loop = fluid.backend.kernel(vorticity.confine_loop)
    s.v_new = vorticity.confine(*args) if loop is None else loop(*args)


def credit_bounds(fluid, s: Substep) -> None:
    """Give the wall a particle rests on the impulse the bounds clamp gave it, along that wall's
    normal. Only walls lying on the bounds can hold such a particle: it sits a radius from the
    bound, at a segment's reach, so the probe reaches a hair further than a contact does."""
    if s.clamped is None:
        return
    moved = np.flatnonzero(s.clamped != 0)
    if len(moved) == 0:
        return
    z = s.p.take(moved)
    c = s.walls.project(z.copy(), z, fluid.wall_radius * (1.0 + 1e-6) + 1e-6, passes=1)
    if len(c.particles):
        k = moved.take(c.particles)
        push = s.clamped.take(k)
        along = (push * np.conj(c.normal)).real * c.normal
        if s.ratio is not None:
            along *= s.ratio.take(k)
        np.add.at(fluid._wall_impulse, c.collider, -(fluid.mass / s.dt) * along)


def hold_wall_particles(fluid, s: Substep) -> None:
    """Wall particles back on their anchors with velocity 0 (``behaviours.ParticleExtras.pin``)."""
    s.v_new = fluid._extras.pin(s.p, s.v_new)


def predicted_tension(fluid, s: Substep) -> None:
    """PBF: each kind's surface tension as an external force on the predicted velocities, before
    the density solve (``tension.KindTension``; Macklin & Müller's algorithm applies every force
    there): p moves by Δv·dt and the solve then corrects what the cohesion compresses, so the
    substep ends with the projected velocity. Applied after the solve instead, a resting drop kept
    twice the motion (rms 23 against 11 px/s at γ = 10⁶). The densities are the last substep's.
    Nothing while no particle is tensile."""
    v = fluid._tension.apply(s.v, s.p, fluid._rho, fluid._kind, s.i, s.j, s.dt, fluid.backend, s.inv_mass)
    if v is not s.v:
        s.p = s.p + (v - s.v) * s.dt
        s.v = v


def kind_tension(fluid, s: Substep) -> None:
    """SPH and DFSPH: each kind's surface tension as a velocity change over the substep's pairs,
    at the positions it ends with (``tension.KindTension``); nothing while no particle is tensile.
    Before the wall particles are held, so a wall kind given a tension pulls without moving."""
    s.v_new = fluid._tension.apply(s.v_new, s.p, s.rho, fluid._kind, s.i, s.j, s.dt, fluid.backend,
                                     s.inv_mass)


def kind_viscosity(fluid, s: Substep) -> None:
    """Each kind's own viscosity over the substep's pairs, then no slip for viscous particles
    touching static walls (``viscosity.KindViscosity``); nothing while no particle is viscous."""
    normal, _, _, own = s.last
    s.v_new = fluid._viscosity.run(s.v_new, s.p, fluid._kind, s.i, s.j, normal, own, fluid._n_walls, s.dt,
                                   fluid.backend, s.inv_mass)


# -- SPH ----------------------------------------------------------------------------------------
def sort(fluid, s: Substep) -> None:
    fluid._sort()
    s.x = fluid._z


def sph_forces(fluid, s: Substep) -> None:
    d = fluid.definition
    s.acc, s.rho = fluid.backend.sph_accelerations(s.x, fluid._v, s.i, s.j, fluid.h, fluid._sph_mass, d.rest_density,
                                                   d.sound_speed ** 2, d.viscosity, d.surface_tension, 0.0,
                                                   d.pressure_form, d.viscosity_form, s.inv_mass)


def integrate(fluid, s: Substep) -> None:
    """Symplectic Euler: velocity first, then position with the new velocity."""
    v = fluid._v + (s.acc + fluid._gravity()) * s.dt
    s.v = fluid._cap_speed(v, s.dt)
    s.p = s.x + s.v * s.dt


def sph_compression(fluid, s: Substep) -> None:
    """SPH: the compression rate removed from the new velocity before it moves the particles
    (``divergence``; ``FluidDef.sph_velocity_iterations`` steps at most, fewer once the
    compression left is within ``sph_velocity_tolerance``), then p = x + v·dt again. Only
    particles inside the water (ρ ≥ ``pbf.FULL``·ρ0 by this substep's density) are corrected,
    under-relaxed by ``sph.PROJECTION_OMEGA``: the free surface keeps its own dynamics. Nothing
    at 0 steps."""
    d = fluid.definition
    if d.sph_velocity_iterations <= 0:
        return
    inside = s.rho >= pbf.FULL * d.rest_density
    args = (s.v, s.x, s.i, s.j, fluid.h, fluid.mass, d.rest_density, d.relaxation, fluid._grad_ref,
            d.sph_velocity_iterations, s.inv_mass, d.sph_velocity_tolerance / s.dt, inside, sph.PROJECTION_OMEGA)
    loop = fluid.backend.kernel(divergence.project_compression_loop)
    v = divergence.project_compression(*args) if loop is None else loop(*args)
    s.v = fluid._cap_speed(v, s.dt)
    s.p = s.x + s.v * s.dt


def collide(fluid, s: Substep) -> None:
    s.last = fluid._collide(s.p, s.x, s.walls, s.bodies, s.dt)


def respond_to_pushes(fluid, s: Substep) -> None:
    """A particle a wall or body pushed leaves with the velocity of the move it really made, as
    in PBF: the push is an impulse m·Δz/dt, then friction and restitution act on top. (Removing
    only the normal velocity of the last contact left a particle wedged in a corner with its speed
    into the other wall, which pressure then kept raising.)"""
    normal, mu, vw, own = s.last
    v = s.v
    pushed = np.flatnonzero(normal != 0)
    if len(pushed):
        v = v.copy()
        v[pushed] = (s.p.take(pushed) - s.x.take(pushed)) / s.dt
    v, hit, dv = wall_velocity(v, s.v, normal, mu, fluid.definition.restitution, vw)
    fix_impulses(hit, dv, own, s.p, normal, fluid.mass, fluid.radius, fluid._n_walls, fluid._coupling,
                 fluid._wall_impulse, s.ratio)
    s.v_new = v


# -- DFSPH --------------------------------------------------------------------------------------
def sort_with_stiffness(fluid, s: Substep) -> None:
    """``sort``, with DFSPH's warm-start stiffness reordered alongside (and matched to the
    particles by id when some were added or removed since the last substep)."""
    d = fluid.definition
    solver = fluid._dfsph
    if solver is None:
        solver = fluid._dfsph = dfsph.DFSPHSolver(d.spacing, fluid.h, d.rest_density, fluid.backend)
    solver.use_backend(fluid.backend)
    solver.begin(fluid._ids)
    order = cell_order(fluid._z.real, fluid._z.imag, fluid.h)
    fluid._keep(order)
    solver.permute(order)
    solver.end(fluid._ids)
    s.x = fluid._z


def dfsph_pressure(fluid, s: Substep) -> None:
    """Gravity, viscosity and the two solves on the velocities; the walls and bounds within reach
    take part (``dfsph.WallClip``) and get the impulses they gave; then p = x + v·dt."""
    d = fluid.definition
    s.clip = clip = dfsph.WallClip.build(s.x, s.walls, fluid._walls_friction * d.friction, fluid.bounds,
                                         d.bounds_friction, fluid.radius, fluid._max_travel(s.dt), s.dt)
    v, s.rho = fluid._dfsph.substep(s.x, fluid._v, s.i, s.j, fluid._gravity(), s.dt, d.dfsph_viscosity,
                                    d.dfsph_density_error, d.dfsph_divergence_error, d.dfsph_max_iterations, clip,
                                    d.dfsph_wall_viscosity)
    on_wall = np.flatnonzero(clip.owner >= 0)
    if len(on_wall):
        np.add.at(fluid._wall_impulse, clip.owner.take(on_wall), -fluid.mass * clip.dv.take(on_wall))
    s.v = fluid._cap_speed(v, s.dt)
    s.p = s.x + s.v * s.dt


def report_held(fluid, s: Substep) -> None:
    """A particle a wall or bound held inside the solves touches it, as one the projection
    pushed does (``wall_contacts``, ``touching`` and the contact counts)."""
    c = s.clip
    # A hold below 1e-9 px/s is rounding (the two backends differ there), not a contact.
    held = np.flatnonzero(np.abs(c.dv) > 1e-9)
    if len(held) == 0:
        return
    normal, mu, vw, own = s.last
    k = c.particles.take(held)
    free = np.flatnonzero(normal.take(k) == 0)
    if len(free) == 0:
        return
    held, k = held.take(free), k.take(free)
    normal, mu = normal.copy(), mu.copy()
    own = own.copy()
    # A particle held by two walls (a corner) reports the last; both already got their impulses.
    normal[k] = c.normal.take(held)
    mu[k] = c.mu.take(held)
    own[k] = c.owner.take(held)
    s.last = (normal, mu, vw, own)


# -- both ---------------------------------------------------------------------------------------
def commit(fluid, s: Substep) -> None:
    """Commit the substep's positions, velocities, densities and contacts."""
    normal, _, _, own = s.last
    fluid._z = s.p
    fluid._v = s.v_new
    fluid._rho = s.rho
    fluid.wall_contacts = normal != 0
    fluid._touching = own.copy() if own is fluid._no_owner_cache else own


def share_with_bodies(fluid, s: Substep) -> None:
    """The bodies and the particles touching them share the contacts' impulses
    (``BodyCoupling.end_substep``: the contact-mass solve, then the bodies' velocity change)."""
    if s.coupled:
        normal, _, _, own = s.last
        fluid._coupling.end_substep(own, s.p, normal, fluid._v, fluid.mass, fluid._n_walls, s.ratio)


PBF = (predict, move_bodies, collide_predicted, sort_by_prediction, find_neighbours, predicted_tension,
       list_walls, settle_placed, solve_density, respond_to_contacts, project_compression, viscosity, confine_vorticity,
       hold_wall_particles, kind_viscosity, credit_bounds, commit,
       share_with_bodies)
"""Position Based Fluids (Macklin & Müller 2013), ``FluidDef.substeps`` times per step."""

SPH = (sort, find_neighbours, settle_placed, sph_forces, integrate, sph_compression, move_bodies, collide, respond_to_pushes,
       kind_tension, hold_wall_particles, kind_viscosity, commit, share_with_bodies)
"""Weakly compressible SPH (Müller et al. 2003), as many substeps as the CFL bound asks."""


DFSPH = (sort_with_stiffness, find_neighbours, settle_placed, dfsph_pressure, move_bodies, collide, respond_to_pushes, report_held,
         kind_tension, hold_wall_particles, kind_viscosity, commit, share_with_bodies)
"""Divergence-free SPH (Bender & Koschier 2015, 2017), the CFL bound's substeps but at least
``FluidDef.substeps``."""


PIPELINES = {"pbf": PBF, "sph": SPH, "dfsph": DFSPH}
"""Each solver's passes, by ``FluidDef.solver``."""


def passes_for(solver: str) -> tuple:
    """The passes one substep of ``solver`` runs, in order."""
    return PIPELINES[solver]
