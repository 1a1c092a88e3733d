"""Boids: Reynolds flocking and steering behaviours in a pymunk world, plus the Vicsek model.

Agents are parallel numpy arrays (``positions``, ``velocities`` (n, 2) float64, ``kinds`` (n,)).
One :meth:`Flock.step` is a fixed pipeline of named passes:

1. ``_begin_step`` — **sync** agents attached to pymunk bodies (their position is the body's) and
   sample the **media**: the fluid on a grid (wet / dry, local current, direction to water);
2. the **urgent** steering requests, in this order: ``_avoid_obstacles`` (shapes of the Space),
   ``_seek_medium`` (fish back to water, birds off it), ``_contain`` (the bounds), ``_flee``
   (``flee_point`` and predators). Steering follows Reynolds, "Steering Behaviors For Autonomous
   Characters" (GDC 1999): every behaviour asks for ``desired − velocity`` truncated to
   ``max_force``;
3. ``_flocking_request`` — the weighted sum of separation, alignment and cohesion over the
   **neighbours** within each rule's radius (``liquidplay.fluid.neighbors``) that an agent sees
   (a blind cone behind it), plus leader, goal and wander;
4. ``allocate`` — the urgent requests are served first from the ``max_force`` budget and the
   flocking sum gets what is left (Reynolds 1987, *prioritized acceleration allocation*: a flock
   must not push an agent through a wall); attached agents push their bodies instead;
5. ``_integrate`` — ``v += a dt``, speed clamped to ``[min_speed, max_speed]``,
   ``x += (v + current + wind) dt``;
6. ``_constrain`` — water agents cannot leave the water and air agents cannot enter it under
   their own steering; bounds are hard walls; moves that cross or enter a shape are rejected and
   agents closer to a shape than ``agent_radius`` are pushed out;
7. ``_track_media`` — time out of water, *stranded* / *rescued* events in ``flock.events``.

In a :class:`~liquidplay.world.World` the flock steps after the fluid and before ``space.step``
(the World's module docstring gives the frame order and why).

Units: px, s, px/s, px/s²; y grows downward. Obstacle geometry is in :mod:`liquidplay.obstacles`;
the Vicsek model in :mod:`liquidplay.vicsek`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from liquidplay.fluid.backend import get_backend
from liquidplay.fluid.neighbors import cell_keys, find_pairs
from liquidplay.flock_media import FluidGrid
from liquidplay.ranges import SEED, Range, bounded, check_ranges, time_step
from liquidplay.readonly import read_only
from liquidplay.steering import SEEK_ALL, allocate, seek, steer_rows
from liquidplay.obstacles import (
    _crosses_edges,
    _edge_prefix,
    _merge_edges,
    _near_edges,
    _ShapeList,
    distance_to_edges,
    periodic_images,
    shape_edges,
    shape_edges_empty,
)
from liquidplay.vicsek import order_parameter, periodic_pairs, run_vicsek, vicsek_step


__all__ = [
    "AgentKind",
    "FlockDef",
    "FlockEvent",
    "Flock",
    "order_parameter",
    "vicsek_step",
    "run_vicsek",
    "shape_edges",
    "distance_to_edges",
]


MEDIA = ("air", "water", "any")


@dataclass(frozen=True)
class AgentKind:
    """A kind of agent and the medium it lives in."""

    name: str = "bird"
    """Key for ``Flock.add(kind=...)``."""
    medium: str = "air"
    """"air" (avoids water), "water" (stays in water) or "any"."""
    stranded_time: float = bounded(2.0, Range(0.1, 30, "s"))
    """Seconds out of water before a water agent is stranded. [0.1, 30]."""
    carried_by_fluid: bool = True
    """In water, add the local fluid velocity to the agent's motion."""

    def __post_init__(self):
        check_ranges(self)
        if self.medium not in MEDIA:
            raise ValueError(f"AgentKind {self.name!r}: medium must be one of {MEDIA}, got {self.medium!r}")


_WEIGHT = Range(0, 5, "dimensionless")
"""Every rule weight: 0 switches the rule off."""


@dataclass(frozen=True)
class FlockDef:
    """Everything that defines a flock: its kinds, rule parameters, bounds and seed.

    Lengths in px, speeds in px/s, angles in radians (like every angle of the Python API);
    weights are dimensionless, in [0, 5], and 0 switches a rule off.
    """

    kinds: tuple[AgentKind, ...] = (AgentKind("bird", "air"), AgentKind("fish", "water"))
    """The agent kinds; an agent's ``kind`` indexes this tuple."""
    bounds: tuple[float, float, float, float] | None = None
    """(x0, y0, x1, y1) in px: walls the agents turn back from (or, with ``wrap``, a periodic
    world); None: unbounded."""
    wrap: bool = False
    """Periodic bounds (a torus, as in the Vicsek model) instead of containment walls; an agent
    leaving one side enters at the other and sees neighbours across the seam."""
    seed: int = bounded(0, SEED)
    """Seed of the flock's random numbers (wander, spawn jitter). [0, 9223372036854775807]."""
    backend: str = "auto"
    """Pair search and rule sums: "numpy" (reference), "numba" (compiled, the ``fast`` extra) or
    "auto" — the same backend objects as the fluid's (``liquidplay.fluid.backend``)."""
    separation_radius: float = bounded(25.0, Range(5, 100, "px"))
    """Neighbours closer than this push an agent away, px. [5, 100]."""
    separation_weight: float = bounded(2.0, _WEIGHT)
    """Separation weight. [0, 5]."""
    alignment_radius: float = bounded(50.0, Range(10, 200, "px"))
    """Neighbours within this turn an agent to their heading, px. [10, 200]."""
    alignment_weight: float = bounded(1.0, _WEIGHT)
    """Alignment weight. [0, 5]."""
    cohesion_radius: float = bounded(50.0, Range(10, 200, "px"))
    """Neighbours within this pull an agent to their centre, px. [10, 200]."""
    cohesion_weight: float = bounded(0.5, _WEIGHT)
    """Cohesion weight; below alignment, since strong centring makes mills. [0, 5]."""
    view_angle: float = bounded(math.radians(270.0), Range(0, 2 * math.pi, "rad", lo_open=True))
    """Full field of view, radians; 2π sees all round. (0, 6.28319]."""
    min_speed: float = bounded(40.0, Range(0, 1000, "px/s"))
    """Slowest an agent swims or flies, px/s; below ``max_speed``. [0, 1000]."""
    max_speed: float = bounded(120.0, Range(1, 2000, "px/s"))
    """Fastest an agent swims or flies, px/s. [1, 2000]."""
    max_force: float = bounded(400.0, Range(1, 20000, "px/s²"))
    """Largest steering acceleration, px/s² (about 1–10 × max_speed per second). [1, 20000]."""
    agent_radius: float = bounded(3.0, Range(0, 20, "px"))
    """Body radius kept clear of shapes, px. [0, 20]."""
    avoid_distance: float = bounded(40.0, Range(5, 200, "px"))
    """Start steering away from shapes this far out, px. [5, 200]."""
    avoid_weight: float = bounded(3.0, _WEIGHT)
    """Obstacle avoidance weight (urgent). [0, 5]."""
    containment_margin: float = bounded(40.0, Range(0, 500, "px"))
    """Start turning back this far inside the bounds, px. [0, 500]."""
    containment_weight: float = bounded(3.0, _WEIGHT)
    """Containment weight (urgent). [0, 5]."""
    goal_weight: float = bounded(1.0, _WEIGHT)
    """Goal seeking weight (used when ``flock.goal`` is set). [0, 5]."""
    arrival_radius: float = bounded(60.0, Range(1, 1000, "px"))
    """Slow down inside this distance of a goal or leader, px. [1, 1000]."""
    flee_radius: float = bounded(120.0, Range(1, 1000, "px"))
    """Flee predators or ``flock.flee_point`` closer than this, px. [1, 1000]."""
    flee_weight: float = bounded(3.0, _WEIGHT)
    """Flee weight (urgent). [0, 5]."""
    wander_weight: float = bounded(0.1, _WEIGHT)
    """Wander weight. [0, 5]."""
    wander_rate: float = bounded(3.0, Range(0, 10, "rad/√s"))
    """Random-walk rate of the wander angle, rad/√s. [0, 10]."""
    leader_weight: float = bounded(1.5, _WEIGHT)
    """Leader following weight (used when ``flock.leader`` is set). [0, 5]."""
    leader_distance: float = bounded(30.0, Range(0, 500, "px"))
    """Followers aim this far behind the leader, px. [0, 500]."""
    medium_weight: float = bounded(4.0, _WEIGHT)
    """Medium weight (urgent): fish back to water, birds off it. [0, 5]."""
    medium_lookahead: float = bounded(40.0, Range(0, 500, "px"))
    """Probe distance ahead for the edge of the water, px. [0, 500]."""
    wet_count: float = bounded(1.0, Range(0.2, 4, "particles"))
    """Fluid particles per h×h cell that count as water. [0.2, 4]."""
    wind_response: float = bounded(1.0, Range(0, 1, "dimensionless"))
    """Fraction of the ``fields`` flow added to dry agents. [0, 1]."""

    def __post_init__(self):
        check_ranges(self)
        if self.backend not in ("auto", "numpy", "numba"):
            raise ValueError(f"FlockDef.backend must be 'auto', 'numpy' or 'numba', got {self.backend!r}")
        if not self.kinds or not all(isinstance(k, AgentKind) for k in self.kinds):
            raise ValueError("FlockDef.kinds needs at least one AgentKind")
        if not self.min_speed < self.max_speed:
            raise ValueError(f"FlockDef needs min_speed < max_speed (px/s), got {self.min_speed!r} "
                             f"and {self.max_speed!r}")
        if self.bounds is not None:
            object.__setattr__(self, "bounds", tuple(float(v) for v in self.bounds))
        b = self.bounds
        if b is not None and not (len(b) == 4 and all(math.isfinite(v) for v in b)
                                  and b[0] < b[2] and b[1] < b[3]):
            raise ValueError(f"FlockDef.bounds must be (x0, y0, x1, y1) with x0 < x1, y0 < y1, got {b!r}")
        if self.wrap:
            if b is None:
                raise ValueError("FlockDef.wrap needs bounds")
            reach = 2.0 * max(self.separation_radius, self.alignment_radius, self.cohesion_radius)
            if min(b[2] - b[0], b[3] - b[1]) <= reach:
                raise ValueError("wrapped bounds must be wider than twice the largest rule radius")


@dataclass(frozen=True)
class FlockEvent:
    """Something that happened to an agent during the last step."""

    type: str  #: "stranded" or "rescued"
    index: int  #: agent index
    kind: str  #: the agent's kind name
    time: float  #: flock time at the end of the step, s


def rule_sums_loop(n, pi, pj, dz, d2, heading, cos_half, sv, r2_sep, r2_ali, r2_coh):
    """The separation, alignment and cohesion sums of ``Flock.step`` as one loop over the
    undirected pairs, for numba: each agent collects from the neighbours it sees within a rule's
    radius Σ −d/|d|² (separation), Σ v_other (alignment) and Σ d (cohesion), d = z_other − z_self.
    Agent i sees j when ĥᵢ·d ≥ |d| cos(FOV/2) (``heading`` ĥ: unit or zero, complex; ``cos_half``
    below −1 for a full turn, as in ``Flock._visible_pairs``). A radius² of ``inf`` means every
    pair. Complex (x + iy) sums, in the pairs' (sorted) order of agents."""
    sep = np.zeros(n, dtype=np.complex128)
    ali = np.zeros(n, dtype=np.complex128)
    coh = np.zeros(n, dtype=np.complex128)
    for m in range(pi.shape[0]):
        a = pi[m]
        b = pj[m]
        d = dz[m]
        r2 = d2[m]
        lim = math.sqrt(r2) * cos_half
        ha = heading[a]
        hb = heading[b]
        # Weights 1.0 or 0.0 instead of branches: who sees whom is a coin flip to the CPU.
        wa = 1.0 if ha.real * d.real + ha.imag * d.imag >= lim else 0.0
        wb = 1.0 if hb.real * d.real + hb.imag * d.imag <= -lim else 0.0
        q = d / max(r2, 1e-12)
        w = 1.0 if r2 < r2_sep else 0.0
        sep[a] -= q * (wa * w)
        sep[b] += q * (wb * w)
        w = 1.0 if r2 < r2_ali else 0.0
        ali[a] += sv[b] * (wa * w)
        ali[b] += sv[a] * (wb * w)
        w = 1.0 if r2 < r2_coh else 0.0
        coh[a] += d * (wa * w)
        coh[b] -= d * (wb * w)
    return sep, ali, coh


# --------------------------------------------------------------------------------------------
# Neighbours.


def _cell_pairs(x: np.ndarray, y: np.ndarray, radius: float, backend):
    """Pairs closer than ``radius`` in cell order, with their offsets.

    Returns ``(order, i, j, dz, d2)``: ``order`` sorts the points into the row-major cell order
    of ``liquidplay.fluid.neighbors``; i < j index the *sorted* points, dz = z_j − z_i (complex,
    px) and d2 = |dz|². Working in sorted order keeps the later gathers cache-friendly and reuses the
    offsets the distance test already computed.
    """
    n = len(x)
    empty = np.zeros(0, dtype=np.intp)
    if n < 2:
        return np.arange(n), empty, empty, np.zeros(0, complex), np.zeros(0)
    keys, ncols = cell_keys(x, y, radius)
    order = np.argsort(keys, kind="stable")
    keys = keys.take(order)
    # 2D vectors as complex numbers: one gather per vector instead of two.
    zs = (x + 1j * y).take(order)
    # The fluid's pair search (``backend``: the flock's) on the sorted points.
    i, j = backend.pairs(zs, radius, keys, ncols)
    dz = zs.take(j) - zs.take(i)
    d2 = dz.real * dz.real + dz.imag * dz.imag
    return order, i, j, dz, d2


class _StepState:
    """What one ``Flock.step`` samples at its start and its passes share (arrays of n agents)."""

    __slots__ = ("n", "pos", "vel", "att_idx", "x", "y", "vx", "vy", "water_kind", "air_kind",
                 "active", "grid", "cnt", "gx", "gy", "fvx", "fvy", "wet", "edges", "clear")

    def __init__(self, n: int, pos: np.ndarray, vel: np.ndarray, att_idx: np.ndarray) -> None:
        self.n, self.pos, self.vel, self.att_idx = n, pos, vel, att_idx


class Flock:
    """A flock of agents beside a pymunk Space.

    ``Flock(space, FlockDef(bounds=(x0, y0, x1, y1), seed=0))``; ``space`` may be None (no
    obstacles). The definition holds the whole setup; the ``bounds``, ``seed`` and ``wrap``
    arguments are shorthands that replace the definition's (``flock.definition`` then holds
    them). Run-time controls (plain attributes): ``goal`` (x, y) or None, ``flee_point`` (x, y)
    or None, ``predators`` (list of other Flocks to flee), ``leader`` (agent index or None).

    Agent state is read through read-only (n, …) views (``positions``, ``velocities``, ``kinds``,
    ``in_water``, ``stranded``, ``dry_time``), as the Fluid's; change it with :meth:`add`,
    :meth:`set_velocities` and :meth:`attach`.
    """

    def __init__(self, space=None, definition: FlockDef | None = None,
                 bounds: tuple[float, float, float, float] | None = None, seed: int | None = None,
                 wrap: bool | None = None):
        self.space = space
        d = definition if definition is not None else FlockDef()
        overrides = {k: v for k, v in (("bounds", bounds), ("seed", seed), ("wrap", wrap)) if v is not None}
        if overrides:
            d = dataclasses.replace(d, **overrides)
        self.definition = d
        self.backend = get_backend(d.backend)
        self.bounds = d.bounds
        self.wrap = d.wrap
        self.rng = np.random.default_rng(d.seed)
        self._pos = np.zeros((0, 2))
        self._vel = np.zeros((0, 2))
        self._kind = np.zeros(0, dtype=np.intp)
        self._wander = np.zeros(0)
        self._dry = np.zeros(0)
        self._stranded = np.zeros(0, dtype=bool)
        self._wet = np.zeros(0, dtype=bool)
        self.events: list[FlockEvent] = []
        self.time = 0.0
        self.goal: tuple[float, float] | None = None
        self.flee_point: tuple[float, float] | None = None
        self.predators: list[Flock] = []
        self.leader: int | None = None
        self._attached: list[tuple[int, object]] = []
        self._static_key: tuple = ()
        self._static_edges = None
        self._n_static = 0
        d = self.definition
        self._medium = np.array([MEDIA.index(k.medium) for k in d.kinds], dtype=np.intp)
        self._stranded_time = np.array([k.stranded_time for k in d.kinds])
        self._carried = np.array([k.carried_by_fluid for k in d.kinds])

    # -- read-only views ------------------------------------------------------------------
    _frozen = staticmethod(read_only)

    @property
    def positions(self) -> np.ndarray:
        """(n, 2) float64 agent positions (px), read-only view."""
        return self._frozen(self._pos)

    @property
    def velocities(self) -> np.ndarray:
        """(n, 2) float64 agent velocities (px/s), read-only view."""
        return self._frozen(self._vel)

    @property
    def kinds(self) -> np.ndarray:
        """(n,) intp kind index into ``definition.kinds``, read-only view."""
        return self._frozen(self._kind)

    @property
    def in_water(self) -> np.ndarray:
        """(n,) bool: the agent was in water at the last step, read-only view."""
        return self._frozen(self._wet)

    @property
    def stranded(self) -> np.ndarray:
        """(n,) bool: a water agent that stayed dry longer than its kind's ``stranded_time``."""
        return self._frozen(self._stranded)

    @property
    def dry_time(self) -> np.ndarray:
        """(n,) float64 seconds each agent has spent out of water, read-only view."""
        return self._frozen(self._dry)

    def set_velocities(self, indices, velocities) -> None:
        """Set the velocities (px/s) of the agents ``indices`` (an index, slice, mask or array);
        ValueError for a non-finite velocity, with nothing changed."""
        v = np.asarray(velocities, dtype=float)
        if not np.all(np.isfinite(v)):
            raise ValueError("Flock.set_velocities: velocities must be finite")
        self._vel[indices] = v

    @property
    def count(self) -> int:
        """Number of agents."""
        return len(self._pos)

    def kind_index(self, kind: int | str) -> int:
        """Index into ``definition.kinds`` of a kind given by name or index."""
        if isinstance(kind, str):
            for k, spec in enumerate(self.definition.kinds):
                if spec.name == kind:
                    return k
            raise KeyError(f"no agent kind named {kind!r}")
        kinds = self.definition.kinds
        if isinstance(kind, (bool, np.bool_)) or not isinstance(kind, (int, np.integer)) \
                or not 0 <= kind < len(kinds):
            raise ValueError(f"agent kind must be an integer in [0, {len(kinds) - 1}] or a kind's name "
                             f"{[k.name for k in kinds]}, got {kind!r}")
        return int(kind)

    def add(self, positions, velocities=None, kind: int | str = 0) -> np.ndarray:
        """Add agents at ``positions`` (k, 2) px; ``velocities`` (k, 2) px/s or None for seeded
        random headings at the mean of min and max speed. Returns the new indices. ValueError,
        with nothing added, for a non-finite number, a shape other than (k, 2) or an unknown
        kind."""
        pos = np.asarray(positions, dtype=float)
        if pos.ndim > 2 or (pos.ndim == 2 and pos.shape[1] != 2) or (pos.ndim < 2 and pos.size not in (0, 2)):
            raise ValueError(f"Flock.add: positions must have shape (k, 2), got shape {pos.shape}")
        pos = pos.reshape(-1, 2)
        if not np.all(np.isfinite(pos)):
            raise ValueError("Flock.add: positions must be finite")
        k = len(pos)
        ki = self.kind_index(kind)  # before the random headings: a refused call draws nothing
        if velocities is None:
            d = self.definition
            ang = self.rng.uniform(0.0, 2.0 * math.pi, k)
            s = 0.5 * (d.min_speed + d.max_speed)
            vel = np.stack((s * np.cos(ang), s * np.sin(ang)), axis=1)
        else:
            vel = np.asarray(velocities, dtype=float).reshape(-1, 2)
            if len(vel) != k:
                raise ValueError(f"Flock.add: velocities must match positions in length ({k}), got {len(vel)}")
            if not np.all(np.isfinite(vel)):
                raise ValueError("Flock.add: velocities must be finite")
        start = self.count
        self._pos = np.concatenate((self._pos, pos))
        self._vel = np.concatenate((self._vel, vel))
        self._kind = np.concatenate((self._kind, np.full(k, ki, dtype=np.intp)))
        self._wander = np.concatenate((self._wander, self.rng.uniform(-math.pi, math.pi, k)))
        self._dry = np.concatenate((self._dry, np.zeros(k)))
        self._stranded = np.concatenate((self._stranded, np.zeros(k, dtype=bool)))
        self._wet = np.concatenate((self._wet, np.zeros(k, dtype=bool)))
        return np.arange(start, start + k)

    def attach(self, index: int, body) -> None:
        """Tie agent ``index`` to a pymunk body: the agent takes the body's position and
        velocity, and its steering acceleration is applied to the body as a force (mass × a).
        ValueError, with nothing changed, for an index that names no agent or a body whose
        position or velocity is not finite; TypeError for something that is not a pymunk Body."""
        import pymunk

        i = self._agent(index, "attach")
        if not isinstance(body, pymunk.Body):
            raise TypeError(f"Flock.attach: body must be a pymunk.Body, got {type(body).__name__}")
        if not all(math.isfinite(v) for v in (*body.position, *body.velocity)):
            raise ValueError(f"Flock.attach: the body's position {tuple(body.position)} and velocity "
                             f"{tuple(body.velocity)} must be finite")
        self.detach(i)
        self._attached.append((i, body))
        self._pos[i] = tuple(body.position)
        self._vel[i] = tuple(body.velocity)

    def detach(self, index: int) -> None:
        """Free agent ``index`` from its body (if any). ValueError for an index that names no agent."""
        i = self._agent(index, "detach")
        self._attached = [(j, b) for j, b in self._attached if j != i]

    def _agent(self, index, what: str) -> int:
        """``index`` as an agent's row: an integer in [0, count), not a bool (ValueError otherwise,
        naming the call ``what``)."""
        if isinstance(index, (bool, np.bool_)) or not isinstance(index, (int, np.integer)) \
                or not 0 <= index < self.count:
            raise ValueError(f"Flock.{what}: index must be an integer in [0, {self.count - 1}] "
                             f"(the agents added so far), got {index!r}")
        return int(index)

    # ---------------------------------------------------------------------------------------

    def _edges(self):
        """World edges of the Space's shapes; static ones cached until the static set changes."""
        if self.space is None:
            return shape_edges_empty()
        import pymunk

        shapes = self.space.shapes
        static = [s for s in shapes if s.body is not None and s.body.body_type == pymunk.Body.STATIC]
        # Static shapes do not move: their edges are rebuilt only when the set of them changes
        # (call invalidate_static() after moving a static body by hand).
        key = tuple(id(s) for s in static)
        if key != self._static_key or self._static_edges is None:
            self._static_edges = self._wrapped(shape_edges(_ShapeList(static)))
            self._static_key = key
        moving = [s for s in shapes if s.body is not None and s.body.body_type != pymunk.Body.STATIC]
        dyn = self._wrapped(shape_edges(_ShapeList(moving)))
        # Static edges first: _resolve_obstacles uses the prefix to give static walls priority.
        self._n_static = len(self._static_edges[0])
        return _merge_edges(self._static_edges, dyn)

    def _wrapped(self, edges):
        """In a wrapped world, the edges plus the shapes' images across the seams, as far out as
        an agent can feel or reach a shape within a step (avoidance reach, radius, a 1/30 s move
        at full speed)."""
        if not self.wrap:
            return edges
        d = self.definition
        margin = d.avoid_distance + 2.0 * d.agent_radius + d.max_speed / 30.0
        return periodic_images(edges, self.bounds, margin)

    def invalidate_static(self) -> None:
        """Forget the cached static geometry (after moving a static body by hand)."""
        self._static_edges = None

    def _headings(self, order: np.ndarray) -> np.ndarray:
        """Unit headings (complex, zero for a resting agent) of the agents in ``order``."""
        v = (self._vel[:, 0] + 1j * self._vel[:, 1]).take(order)
        sp = np.abs(v)
        return v * np.where(sp > 1e-12, 1.0 / np.maximum(sp, 1e-12), 0.0)

    def _visible_pairs(self, sight: bool = True):
        """Unique pairs within the largest rule radius, with who sees whom (``sight``; without
        it both are None, as for a full-turn view angle).

        Returns ``(order, i, j, dz, d2, see_ij, see_ji)``. ``order`` is a permutation of the
        agents (cell order; identity in a wrapped world) and i < j index the agents *in that
        order*; dz = z_j − z_i (complex, px), d2 = |dz|²; boolean arrays for "i sees j" and
        "j sees i" (None when the view angle is a full turn). Undirected pairs halve the
        gathers of a directed list.
        """
        d = self.definition
        radius = max(d.separation_radius, d.alignment_radius, d.cohesion_radius)
        pos = self._pos
        if self.wrap:
            x0, y0, x1, y1 = self.bounds
            i, j, dx, dy = periodic_pairs(pos, radius, (x1 - x0, y1 - y0), (x0, y0))
            dz = dx + 1j * dy
            d2 = dx * dx + dy * dy
            order = np.arange(len(pos))
        else:
            order, i, j, dz, d2 = _cell_pairs(pos[:, 0], pos[:, 1], radius, self.backend)
        if d.view_angle >= 2.0 * math.pi or not sight:
            return order, i, j, dz, d2, None, None
        h = self._headings(order)
        # j is seen by i when the angle between i's heading and d_ij is within half the view
        # angle: ĥᵢ·d ≥ |d| cos(FOV/2), with ĥ·d = Re(conj(ĥ) d). (A resting agent has ĥ = 0: it
        # sees all round when the view angle exceeds 180°, nothing otherwise.)
        lim = np.sqrt(d2) * math.cos(0.5 * d.view_angle)
        hc = h.conj()
        see_ij = (hc.take(i) * dz).real >= lim
        see_ji = (hc.take(j) * dz).real <= -lim
        return order, i, j, dz, d2, see_ij, see_ji

    def neighbours(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Directed neighbour pairs ``(owner, other, dx, dy)``: ``other`` is within the largest
        rule radius of ``owner`` and inside its field of view; (dx, dy) = x_other − x_owner, px."""
        order, i, j, dz, _, see_ij, see_ji = self._visible_pairs()
        i, j = order.take(i), order.take(j)
        dx, dy = dz.real, dz.imag
        if see_ij is None:
            a = b = np.arange(len(i))
        else:
            a = np.flatnonzero(see_ij)
            b = np.flatnonzero(see_ji)
        owner = np.concatenate((i.take(a), j.take(b)))
        other = np.concatenate((j.take(a), i.take(b)))
        return (owner, other, np.concatenate((dx.take(a), -dx.take(b))),
                np.concatenate((dy.take(a), -dy.take(b))))

    def step(self, dt: float, fluid=None, fields=None) -> None:
        """Advance the flock by ``dt`` s (fixed dt; 1/120–1/30 s).

        ``fluid``: duck-typed, read-only ``positions`` (n, 2) px, ``velocities`` (n, 2) px/s,
        ``count`` and ``h`` (smoothing radius, px), or None (everything is dry). ``fields``: a
        :class:`liquidplay.fields.Fields` whose flow is added to the motion of dry agents, or None.
        The frame order is :class:`liquidplay.world.World`'s (its module docstring gives it and
        why): after the fluid's step, so agents swim in this frame's water, and before
        ``space.step``, so agents steer around the shapes where the fluid saw them and the Space
        then integrates the pushes of attached agents in the same frame. Afterwards ``events``
        lists this step's :class:`FlockEvent` s and ``in_water`` (n,) tells who is wet.

        The passes, in order (the module docstring says what each does): sync attached agents
        and sample the media; the urgent steering requests (obstacles, medium, containment,
        flee), then the weighted flocking request; the prioritised allocation of ``max_force``;
        integration; constraints; media bookkeeping. Urgent requests come first because the
        allocation serves requests in list order.
        """
        dt = time_step(dt)
        self.events = []
        if self.count == 0:
            self.time += dt
            return
        s = self._begin_step(fluid)
        requests = [r for r in (self._avoid_obstacles(s), self._seek_medium(s), self._contain(s),
                                self._flee(s)) if r is not None]
        flocking = self._flocking_request(s, dt)
        if flocking is not None:
            requests.append(flocking)
        accx, accy = allocate(requests, self.definition.max_force, s.n)
        accx[self._stranded] = 0.0
        accy[self._stranded] = 0.0
        self._push_attached_bodies(accx, accy)
        nx_, ny_ = self._integrate(s, accx, accy, dt, fields)
        nx_, ny_ = self._constrain(s, nx_, ny_)
        self._pos = np.stack((nx_, ny_), axis=1)
        self._vel = np.stack((s.vx, s.vy), axis=1)
        self.time += dt
        self._track_media(s, dt)

    # -- the passes of step() ---------------------------------------------------------------
    def _begin_step(self, fluid) -> "_StepState":
        """Sync attached agents to their bodies and sample the fluid at every agent."""
        d = self.definition
        n = self.count
        att_idx = np.array([i for i, _ in self._attached], dtype=np.intp)
        for i, body in self._attached:
            self._pos[i] = tuple(body.position)
            self._vel[i] = tuple(body.velocity)
        s = _StepState(n=n, pos=self._pos, vel=self._vel, att_idx=att_idx)
        s.x = s.pos[:, 0].copy()
        s.y = s.pos[:, 1].copy()
        s.vx = s.vel[:, 0].copy()
        s.vy = s.vel[:, 1].copy()
        medium = self._medium[self._kind]
        s.water_kind = medium == 1
        s.air_kind = medium == 0
        s.active = ~self._stranded
        s.grid = FluidGrid(fluid) if fluid is not None and int(fluid.count) > 0 else None
        if s.grid is not None:
            s.cnt, s.gx, s.gy, s.fvx, s.fvy = s.grid.sample(s.x, s.y)
        else:
            s.cnt = s.gx = s.gy = s.fvx = s.fvy = np.zeros(n)
        s.wet = s.cnt >= d.wet_count
        self._wet = s.wet
        s.edges = self._edges() if self.space is not None else None
        s.clear = np.full(n, np.inf)
        return s

    def _avoid_obstacles(self, s: "_StepState"):
        """Urgent: steer away from the nearest surface when closing in on it (Reynolds 1999)."""
        d = self.definition
        n, x, y, vx, vy = s.n, s.x, s.y, s.vx, s.vy
        edges = s.edges
        if edges is None or not len(edges[0]) or d.avoid_weight <= 0:
            return None
        # Only agents inside some edge's box grown by the avoidance reach can feel it; the
        # rest get that reach as a lower bound of their clearance (urgency 0).
        reach = d.avoid_distance + d.agent_radius
        cand = _near_edges(x, y, edges, reach)
        s.clear = np.full(n, reach)
        if not len(cand):
            return None
        cl, normal = distance_to_edges(s.pos[cand], edges)
        s.clear[cand] = cl
        gap = cl - d.agent_radius
        urgency = np.clip(1.0 - gap / d.avoid_distance, 0.0, 1.0)
        nx, ny = normal[:, 0], normal[:, 1]
        cvx, cvy = vx[cand], vy[cand]
        vn = np.minimum(cvx * nx + cvy * ny, 0.0)
        # Desired: keep the tangential part of the motion, replace the inward part with an
        # outward one that grows as the gap closes.
        push = d.max_speed * urgency
        sx, sy = seek(cvx - vn * nx + nx * push, cvy - vn * ny + ny * push, cvx, cvy, d.max_speed,
                       d.max_force)
        w = d.avoid_weight * urgency
        # An attached agent sits inside its own body: the body's contacts handle that.
        if len(s.att_idx):
            w[np.isin(cand, s.att_idx)] = 0.0
        rx = np.zeros(n)
        ry = np.zeros(n)
        rx[cand] = sx * w
        ry[cand] = sy * w
        return rx, ry

    def _seek_medium(self, s: "_StepState"):
        """Urgent: water agents head for water, air agents away from it."""
        d = self.definition
        n, x, y, vx, vy, grid = s.n, s.x, s.y, s.vx, s.vy, s.grid
        water_kind, air_kind = s.water_kind, s.air_kind
        if d.medium_weight <= 0 or not (water_kind.any() or (air_kind.any() and grid is not None)):
            return None
        sp = np.sqrt(vx * vx + vy * vy)
        inv = np.where(sp > 1e-12, 1.0 / np.maximum(sp, 1e-12), 0.0)
        probe_x = x + vx * inv * d.medium_lookahead
        probe_y = y + vy * inv * d.medium_lookahead
        if grid is not None:
            pc, pgx, pgy, _, _ = grid.sample(probe_x, probe_y, velocity=False)
        else:
            pc = pgx = pgy = np.zeros(n)
        probe_wet = pc >= d.wet_count
        # Fish about to leave the water turn up the count gradient (into the water), birds about
        # to touch it turn down it; with no gradient to follow, they turn back.
        edge = np.flatnonzero((water_kind & s.wet & ~probe_wet) | (air_kind & probe_wet))
        lost = np.flatnonzero(water_kind & ~s.wet & s.active) if grid is not None else edge[:0]
        cells = grid.wet_cells(d.wet_count) if len(lost) else np.zeros((0, 2))
        if len(cells) == 0:
            lost = lost[:0]
        act = np.concatenate((edge, lost))
        if not len(act):
            return None
        sgn = np.where(water_kind[edge], 1.0, -1.0)
        ex_ = sgn * (s.gx[edge] + pgx[edge])
        ey_ = sgn * (s.gy[edge] + pgy[edge])
        flat = ex_ * ex_ + ey_ * ey_ < 1e-18
        mx = np.concatenate((np.where(flat, -vx[edge], ex_), np.zeros(len(lost))))
        my = np.concatenate((np.where(flat, -vy[edge], ey_), np.zeros(len(lost))))
        if len(lost):
            # Fish out of water: toward the nearest wet cell.
            ddx = cells[None, :, 0] - x[lost, None]
            ddy = cells[None, :, 1] - y[lost, None]
            k = np.argmin(ddx * ddx + ddy * ddy, axis=1)
            rows = np.arange(len(lost))
            mx[len(edge):] = ddx[rows, k]
            my[len(edge):] = ddy[rows, k]
        sx, sy = seek(mx, my, vx[act], vy[act], d.max_speed, d.max_force)
        rx = np.zeros(n)
        ry = np.zeros(n)
        rx[act] = sx * d.medium_weight
        ry[act] = sy * d.medium_weight
        return rx, ry

    def _contain(self, s: "_StepState"):
        """Urgent: turn back inside the bounds, harder the deeper into the margin."""
        d = self.definition
        if self.bounds is None or self.wrap or d.containment_weight <= 0:
            return None
        x0, y0, x1, y1 = self.bounds
        mgn = d.containment_margin
        px_ = (np.maximum(0.0, x0 + mgn - s.x) - np.maximum(0.0, s.x - (x1 - mgn))) / mgn
        py_ = (np.maximum(0.0, y0 + mgn - s.y) - np.maximum(0.0, s.y - (y1 - mgn))) / mgn
        urg = np.minimum(np.sqrt(px_ * px_ + py_ * py_), 1.0)
        sx, sy = seek(px_, py_, s.vx, s.vy, d.max_speed, d.max_force)
        w = d.containment_weight * urg
        return sx * w, sy * w

    def _flee(self, s: "_StepState"):
        """Urgent: flee from ``flee_point`` and from the agents of ``predators``."""
        d = self.definition
        if d.flee_weight <= 0 or (self.flee_point is None and not self.predators):
            return None
        n, x, y = s.n, s.x, s.y
        threats = []
        if self.flee_point is not None:
            threats.append(np.asarray(self.flee_point, dtype=float).reshape(1, 2))
        threats += [p.positions for p in self.predators if p.count]
        if not threats:
            return None
        tp = np.concatenate(threats)
        if len(tp) <= 64:
            # Few threats: the (n, k) table is cheaper than a pair search at flee_radius.
            ax_ = x[:, None] - tp[None, :, 0]
            ay_ = y[:, None] - tp[None, :, 1]
            r2 = ax_ * ax_ + ay_ * ay_
            # Weight by 1/r: the nearest threat dominates.
            wgt = np.where(r2 < d.flee_radius ** 2, 1.0 / np.maximum(r2, 1e-12), 0.0)
            fx = (ax_ * wgt).sum(axis=1)
            fy = (ay_ * wgt).sum(axis=1)
        else:
            both = np.concatenate((s.pos, tp))
            i, j = find_pairs(both, d.flee_radius)
            cross = np.flatnonzero((i < n) & (j >= n))
            i, j = i.take(cross), j.take(cross)
            ax_ = x.take(i) - both[j, 0]
            ay_ = y.take(i) - both[j, 1]
            r2 = np.maximum(ax_ * ax_ + ay_ * ay_, 1e-12)
            fx = np.bincount(i, weights=ax_ / r2, minlength=n)
            fy = np.bincount(i, weights=ay_ / r2, minlength=n)
        sx, sy = seek(fx, fy, s.vx, s.vy, d.max_speed, d.max_force)
        return sx * d.flee_weight, sy * d.flee_weight

    def _flocking_request(self, s: "_StepState", dt: float):
        """The weighted sum of the flocking rules, leader, goal and wander requests.

        Each rule gives a desired direction row; one batched steer turns them all into
        truncated steering forces (the per-call overhead of ten small passes would dominate).
        """
        d = self.definition
        n, x, y, vx, vy = s.n, s.x, s.y, s.vx, s.vy
        rows_x, rows_y, weights, inv_r = self._neighbour_rule_rows(s)
        seek_all = SEEK_ALL
        if self.leader is not None and d.leader_weight > 0 and 0 <= self.leader < n:
            L = int(self.leader)
            lv = math.hypot(vx[L], vy[L])
            hx, hy = (vx[L] / lv, vy[L] / lv) if lv > 1e-12 else (0.0, 0.0)
            lx = x[L] - hx * d.leader_distance - x
            ly = y[L] - hy * d.leader_distance - y
            lx[L] = 0.0  # the leader does not follow itself
            ly[L] = 0.0
            rows_x.append(lx), rows_y.append(ly), weights.append(d.leader_weight)
            inv_r.append(1.0 / d.arrival_radius)
        if self.goal is not None and d.goal_weight > 0:
            rows_x.append(self.goal[0] - x), rows_y.append(self.goal[1] - y)
            weights.append(d.goal_weight)
            inv_r.append(1.0 / d.arrival_radius)
        if d.wander_weight > 0:
            self._wander += self.rng.normal(0.0, d.wander_rate * math.sqrt(dt), n)
            sp = np.sqrt(vx * vx + vy * vy)
            inv = np.where(sp > 1e-12, 1.0 / np.maximum(sp, 1e-12), 0.0)
            # Reynolds' wander: a target on a circle ahead of the agent, jittered each step.
            rows_x.append(vx * inv * 1.5 + np.cos(self._wander))
            rows_y.append(vy * inv * 1.5 + np.sin(self._wander))
            weights.append(d.wander_weight)
            inv_r.append(seek_all)
        if not rows_x:
            return None
        sx, sy = steer_rows(np.array(rows_x), np.array(rows_y), vx, vy, d.max_speed, d.max_force,
                             np.array(inv_r)[:, None])
        w = np.array(weights)
        return w @ sx, w @ sy

    def _neighbour_rule_rows(self, s: "_StepState"):
        """Separation, alignment and cohesion rows over the neighbours each agent sees.

        The compiled pass (numba) and the numpy gathers give the same sums; a test checks it.
        Returns the lists (rows_x, rows_y, weights, inverse arrival radii) to extend.
        """
        d = self.definition
        n, vx, vy = s.n, s.vx, s.vy
        kernel = self.backend.kernel(rule_sums_loop)
        order, pi, pj, dz, d2, see_ij, see_ji = self._visible_pairs(sight=kernel is None)
        search2 = max(d.separation_radius, d.alignment_radius, d.cohesion_radius) ** 2
        rows_x, rows_y, weights, inv_r = [], [], [], []
        if not len(pi):
            return rows_x, rows_y, weights, inv_r

        def gather(val_i, val_j):
            """Σ over the neighbours each agent sees (complex): i collects val_i, j val_j;
            returned as (x, y) in the agents' own order."""
            acc = np.zeros(n, dtype=complex)
            # np.add.at on complex scatters both components at the cost of one bincount.
            np.add.at(acc, pi, val_i)
            np.add.at(acc, pj, val_j)
            out = np.empty(n, dtype=complex)
            out[order] = acc
            return out.real, out.imag

        def sees(radius):
            """Visibility weights (i sees j, j sees i) restricted to pairs within radius."""
            if radius * radius >= search2:
                if see_ij is None:
                    one = np.ones(len(pi))
                    return one, one
                return see_ij, see_ji
            m = d2 < radius * radius
            if see_ij is None:
                return m, m
            return see_ij & m, see_ji & m

        if kernel is not None:
            radius2 = [np.inf if r * r >= search2 else r * r
                       for r in (d.separation_radius, d.alignment_radius, d.cohesion_radius)]
            full_turn = d.view_angle >= 2.0 * math.pi
            cos_half = -2.0 if full_turn else math.cos(0.5 * d.view_angle)
            sums = kernel(n, pi, pj, dz, d2, self._headings(order), cos_half, (vx + 1j * vy).take(order),
                          *radius2)
            for total, weight in zip(sums, (d.separation_weight, d.alignment_weight, d.cohesion_weight)):
                if weight > 0:
                    out = np.empty(n, dtype=complex)
                    out[order] = total
                    rows_x.append(out.real), rows_y.append(out.imag), weights.append(weight)
                    inv_r.append(SEEK_ALL)
            return rows_x, rows_y, weights, inv_r
        if d.separation_weight > 0:
            w_i, w_j = sees(d.separation_radius)
            # Σ −d/|d|²: the nearest neighbours dominate the direction (Reynolds 1999).
            q = dz / np.maximum(d2, 1e-12)
            rx, ry = gather(-(q * w_i), q * w_j)
            rows_x.append(rx), rows_y.append(ry), weights.append(d.separation_weight)
            inv_r.append(SEEK_ALL)
        if d.alignment_weight > 0:
            w_i, w_j = sees(d.alignment_radius)
            sv = (vx + 1j * vy).take(order)
            mvx, mvy = gather(sv.take(pj) * w_i, sv.take(pi) * w_j)
            rows_x.append(mvx), rows_y.append(mvy), weights.append(d.alignment_weight)
            inv_r.append(SEEK_ALL)
        if d.cohesion_weight > 0:
            w_i, w_j = sees(d.cohesion_radius)
            # Seek the neighbours' centre (the sum of offsets points the same way).
            cx, cy = gather(dz * w_i, -(dz * w_j))
            rows_x.append(cx), rows_y.append(cy), weights.append(d.cohesion_weight)
            inv_r.append(SEEK_ALL)
        return rows_x, rows_y, weights, inv_r

    def _push_attached_bodies(self, accx: np.ndarray, accy: np.ndarray) -> None:
        """Attached agents push their bodies instead of moving themselves."""
        for i, body in self._attached:
            # Kinematic and static bodies go where their owner moves them; only dynamic ones
            # can be pushed.
            if body.body_type == body.DYNAMIC:
                body.apply_force_at_world_point(
                    (float(accx[i] * body.mass), float(accy[i] * body.mass)), body.position)

    def _integrate(self, s: "_StepState", accx, accy, dt: float, fields):
        """``v += a dt`` clamped to [min_speed, max_speed]; returns the moved positions
        ``x + (v + current + wind) dt`` (``s.vx``, ``s.vy`` updated in place)."""
        d = self.definition
        vx, vy = s.vx, s.vy
        vx += accx * dt
        vy += accy * dt
        sp = np.sqrt(vx * vx + vy * vy)
        target = np.clip(sp, d.min_speed, d.max_speed)
        scale = np.where(sp > 1e-12, target / np.maximum(sp, 1e-12), 0.0)
        vx *= scale
        vy *= scale
        # An agent with no speed at all picks its wander heading rather than stopping forever.
        still = sp <= 1e-12
        if still.any() and d.min_speed > 0:
            vx[still] = d.min_speed * np.cos(self._wander[still])
            vy[still] = d.min_speed * np.sin(self._wander[still])
        vx[self._stranded] = 0.0
        vy[self._stranded] = 0.0
        carry = s.wet & self._carried[self._kind] & s.water_kind
        mvx = vx + np.where(carry, s.fvx, 0.0)
        mvy = vy + np.where(carry, s.fvy, 0.0)
        if fields is not None and d.wind_response > 0:
            wind = fields.velocity_at(np.stack((s.x, s.y), axis=1))
            dry = ~s.wet
            mvx += np.where(dry, d.wind_response * wind[:, 0], 0.0)
            mvy += np.where(dry, d.wind_response * wind[:, 1], 0.0)
        return s.x + mvx * dt, s.y + mvy * dt

    def _constrain(self, s: "_StepState", nx_, ny_):
        """Keep the moves legal: media edges, bounds, shapes, the periodic wrap, attached agents."""
        d = self.definition
        x, y, vx, vy, grid = s.x, s.y, s.vx, s.vy, s.grid
        water_kind, air_kind = s.water_kind, s.air_kind
        if grid is not None or water_kind.any():
            if grid is not None:
                ncnt, ngx, ngy, _, _ = grid.sample(nx_, ny_, velocity=False)
            else:
                ncnt = ngx = ngy = np.zeros(s.n)
            nwet = ncnt >= d.wet_count
            # A fish does not swim out of the water, a bird does not fly into it.
            back = (water_kind & s.wet & ~nwet) | (air_kind & ~s.wet & nwet)
            b = np.flatnonzero(back & s.active)
            if len(b):
                sgn = np.where(water_kind[b], 1.0, -1.0)
                hx_ = sgn * (s.gx[b] + ngx[b])
                hy_ = sgn * (s.gy[b] + ngy[b])
                hn = np.sqrt(hx_ * hx_ + hy_ * hy_)
                ok = hn > 1e-12
                hx_ = np.where(ok, hx_ / np.where(ok, hn, 1.0), 0.0)
                hy_ = np.where(ok, hy_ / np.where(ok, hn, 1.0), 0.0)
                vdot = vx[b] * hx_ + vy[b] * hy_
                refl = ok & (vdot < 0.0)
                vx[b] = np.where(refl, vx[b] - 2.0 * vdot * hx_, np.where(ok, vx[b], -vx[b]))
                vy[b] = np.where(refl, vy[b] - 2.0 * vdot * hy_, np.where(ok, vy[b], -vy[b]))
                nx_[b] = x[b]
                ny_[b] = y[b]
        # Bounds before shapes: shapes get the last word, so a clamp cannot put an agent into a
        # wall that runs along the bounds.
        if self.bounds is not None and not self.wrap:
            x0, y0, x1, y1 = self.bounds
            r = d.agent_radius
            for p, v, lo, hi in ((nx_, vx, x0 + r, x1 - r), (ny_, vy, y0 + r, y1 - r)):
                low = p < lo
                high = p > hi
                p[low] = lo
                p[high] = hi
                v[low] = np.abs(v[low])
                v[high] = -np.abs(v[high])
        if s.edges is not None and len(s.edges[0]):
            self._resolve_obstacles(x, y, nx_, ny_, vx, vy, s.clear, s.edges, s.att_idx)
        if self.wrap:
            x0, y0, x1, y1 = self.bounds
            nx_ = x0 + np.mod(nx_ - x0, x1 - x0)
            ny_ = y0 + np.mod(ny_ - y0, y1 - y0)
        # Attached agents stay where their bodies are.
        att = s.att_idx
        if len(att):
            nx_[att] = x[att]
            ny_[att] = y[att]
            vx[att] = s.vel[att, 0]
            vy[att] = s.vel[att, 1]
        return nx_, ny_

    def _track_media(self, s: "_StepState", dt: float) -> None:
        """Time out of water, stranded and rescued events (on the state at the start of the
        step, where ``wet`` was sampled)."""
        d = self.definition
        dry_fish = s.water_kind & ~s.wet
        self._dry = np.where(dry_fish, self._dry + dt, 0.0)
        limit = self._stranded_time[self._kind]
        now_stranded = dry_fish & (self._dry >= limit)
        newly = np.flatnonzero(now_stranded & ~self._stranded)
        rescued = np.flatnonzero(self._stranded & ~dry_fish)
        names = [k.name for k in d.kinds]
        for i in newly:
            self.events.append(FlockEvent("stranded", int(i), names[self._kind[i]], self.time))
        for i in rescued:
            self.events.append(FlockEvent("rescued", int(i), names[self._kind[i]], self.time))
        self._stranded = now_stranded

    def _resolve_obstacles(self, x, y, nx_, ny_, vx, vy, clear, edges, att_idx):
        """Reject moves through shapes and push agents out to ``agent_radius`` (in place)."""
        r = self.definition.agent_radius
        step = np.sqrt((nx_ - x) ** 2 + (ny_ - y) ** 2)
        # Only agents whose move could reach a surface need the exact test: the disc of radius
        # `clear` round the start is free of shapes.
        near = np.flatnonzero(step + r >= clear - 1e-9)
        if len(att_idx) and len(near):
            near = near[~np.isin(near, att_idx)]
        if len(near) == 0:
            return
        p0 = np.stack((x[near], y[near]), axis=1)
        p1 = np.stack((nx_[near], ny_[near]), axis=1)
        cross = _crosses_edges(p0, p1, edges)
        sd1, n1 = distance_to_edges(p1, edges)
        # Landing inside a shape also counts as passing into it: stay put and bounce.
        reject = cross | (sd1 < 0.0)
        start_ok = clear[near] >= 0.0
        undo = reject & start_ok
        if undo.any():
            u = near[undo]
            p1[undo] = p0[undo]
            _, n0 = distance_to_edges(p0[undo], edges)
            vn = vx[u] * n0[:, 0] + vy[u] * n0[:, 1]
            vn = np.minimum(vn, 0.0)
            vx[u] -= 2.0 * vn * n0[:, 0]
            vy[u] -= 2.0 * vn * n0[:, 1]
        # Push out whatever is within agent_radius of a surface (including agents a moving body
        # swept over), a few passes for corners between shapes.
        for _ in range(3):
            sd1, n1 = distance_to_edges(p1, edges)
            close = sd1 < r
            if not close.any():
                break
            depth = (r - sd1[close])[:, None]
            p1[close] += n1[close] * depth
            c = near[close]
            vn = np.minimum(vx[c] * n1[close, 0] + vy[c] * n1[close, 1], 0.0)
            vx[c] -= vn * n1[close, 0]
            vy[c] -= vn * n1[close, 1]
        # Static walls have the last word: an agent pinched between a moving body and a wall
        # may be pushed toward the wall, never through it. Undo such moves and push out of the
        # static shapes alone (the agent may then overlap the body until the gap opens).
        ns = self._n_static
        if ns:
            static = _edge_prefix(edges, ns)
            bad = _crosses_edges(p0, p1, static)
            sd_s, n_s = distance_to_edges(p1, static)
            bad |= sd_s < 0.0
            if bad.any():
                sd0, _ = distance_to_edges(p0[bad], static)
                q = np.where((sd0 >= 0.0)[:, None], p0[bad], p1[bad])
                for _ in range(2):
                    sq, nq = distance_to_edges(q, static)
                    push = np.maximum(r - sq, 0.0)[:, None]
                    q += nq * push
                p1[bad] = q
        nx_[near] = p1[:, 0]
        ny_[near] = p1[:, 1]


