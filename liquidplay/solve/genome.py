"""The solver's genome: what a player can do in a level, as a variable-length list of actions.

A :class:`Genome` is a tuple of genes in no particular order (they are sorted by frame when
played): :class:`DigGene` (a polyline of 2–8 points in px, a brush radius in px and a start frame)
and :class:`TapGene` (the index of a tappable spout and a frame). :class:`SearchSpace` holds what
a level allows: the world, the brush range, the latest start frame, the tappable positions, and
the level's geometry (terrain grid, where fluid starts, where it should go) for the routes of
:mod:`.routes`. Genes are plain frozen tuples of Python numbers, so genomes pickle small, compare
exactly and hash (the GA skips re-evaluating a genome it has seen).

Two samplers draw genomes:

- :func:`random_genome`, the **plain uniform sampler** of the genome space: 1 to ``max_actions``
  actions, each a dig or a tap with equal chance (when both are allowed), 2–8 points each
  uniform over the world, radius uniform in the brush range, frame uniform in
  ``[0, max_frame]``, tap target uniform. Random search (the difficulty baseline) uses it, and so
  does part of the GA's first generation and its restarts: both search the same space.
- :func:`planned_genome`, informed by the level's geometry: strokes along the cheapest routes
  through diggable ground (:class:`~liquidplay.solve.routes.Routes`) from a fluid source through
  a random choice of ducks to a drain or a fluid-switch region, early in the level.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple, Union

import numpy as np

__all__ = ["BRUSH_RANGE", "MAX_POINTS", "MIN_POINTS", "DigGene", "TapGene", "Genome", "SearchSpace",
           "random_genome", "random_gene", "random_dig", "random_tap", "planned_genome", "planned_route",
           "strokes_along", "early_frame", "any_frame", "start_frames", "to_actions", "to_solution", "dig_length"]

BRUSH_RANGE = (6.0, 40.0)
"""Brush radius range, px: what the play screen's wheel allows a player."""

MIN_POINTS, MAX_POINTS = 2, 8
"""Control points of one dig stroke."""

LATEST_START = 2 / 3
"""Latest start frame of an action as a share of the rollout horizon (dimensionless): at the
default horizon (1.5 × the par time) that is the par time. A player may wait for one flow to end
before starting the next (level 04 digs the water's way once the ooze has run over the algae,
18–23 s in), and the last third of the horizon leaves the fluid time to reach the drain."""

EARLY_START = 1 / 6
"""Share of the rollout horizon in which planned strokes start (dimensionless, skewed toward 0):
most levels want the first dig soon, and an early action keeps the rollout short."""


def start_frames(horizon: int) -> tuple[int, int]:
    """``(latest, early)`` start frames for a rollout horizon of ``horizon`` frames: the latest
    start of any action (:data:`LATEST_START`) and of a planned stroke's early start
    (:data:`EARLY_START`)."""
    # floor, with a hair of slack: 1800 × (1/6) is 299.99999999999997 in floating point
    return math.floor(horizon * LATEST_START + 1e-9), math.floor(horizon * EARLY_START + 1e-9)


class DigGene(NamedTuple):
    """A dig stroke: ``points`` (px, inside the world), brush ``radius`` (px), start ``frame``."""

    frame: int
    radius: float
    points: tuple[tuple[float, float], ...]


class TapGene(NamedTuple):
    """A tap on tappable element ``target`` (index into :attr:`SearchSpace.taps`) at ``frame``."""

    frame: int
    target: int


Gene = Union[DigGene, TapGene]
Genome = tuple  # tuple[Gene, ...], 1 to SearchSpace.max_actions genes


Box = tuple  # (x0, y0, x1, y1), px


def _centre(box) -> tuple[float, float]:
    return ((box[0] + box[2]) / 2, (box[1] + box[3]) / 2)


@dataclass(frozen=True)
class SearchSpace:
    """What a level lets a player do, and the bounds every operator keeps genes inside."""

    size: tuple[float, float]
    """World width and height, px."""
    grid: np.ndarray
    """The level's terrain material grid (rows, cols) of ``cell``-px cells: routes run through it."""
    cell: float
    """Terrain cell size, px."""
    max_frame: int
    """Latest start frame of an action (1/60 s frames)."""
    early_frames: int | None = None
    """Latest start frame of a planned stroke's early start (:func:`early_frame`); None: ``max_frame``."""
    taps: tuple[tuple[float, float], ...] = ()
    """Positions (px) of the tappable elements (tap-to-release spouts)."""
    source_boxes: tuple[Box, ...] = ()
    """Where fluid starts: pool boxes and small boxes round spout nozzles (px)."""
    source_useful: tuple[bool, ...] = ()
    """Per source: does it hold a fluid some drain accepts (else poison, ooze, …: routes from
    other sources keep away from it)."""
    goal_boxes: tuple[Box, ...] = ()
    """Where fluid must go to win: the drains (px)."""
    stop_boxes: tuple[Box, ...] = ()
    """Optional waypoints of a planned route (px): fluid-switch regions and the space over hot
    terrain (which boils water into steam)."""
    duck_boxes: tuple[Box, ...] = ()
    """Boxes round the ducks (px): optional waypoints of a planned route (stars)."""
    digging: bool = True
    """False when the level forbids digging: genomes are taps only."""
    radius_range: tuple[float, float] = BRUSH_RANGE
    max_actions: int = 6
    """Most genes in a genome."""

    @classmethod
    def from_level(cls, level, max_frame: int, taps: bool | None = None, max_actions: int = 6,
                   early_frames: int | None = None) -> "SearchSpace":
        """The search space of ``level``. ``taps``: None = use taps if the level has tappable
        elements, True = require them (ValueError if there are none), False = digs only.
        ``early_frames``: see the attribute (at most ``max_frame``)."""
        from liquidplay.level import MATERIAL_CODE

        tappable = tuple(tuple(map(float, s.position)) for s in level.spouts if s.tap_to_release)
        if taps and not tappable:
            raise ValueError(f"level {level.name!r} has no tappable element (no spout with tap_to_release)")
        if taps is False:
            tappable = ()
        grid = np.asarray(level.terrain.grid())
        digging = bool(level.rules.allow_digging) and bool(np.any(grid == MATERIAL_CODE["dirt"]))
        if not digging and not tappable:
            raise ValueError(f"level {level.name!r} offers no action to search: no diggable dirt "
                             "(or digging is off) and no tappable element")
        accepted = {f for d in level.drains for f in d.accepts}
        sources = [(p.box if p.box is not None else
                    (p.circle[0] - p.circle[2], p.circle[1] - p.circle[2], p.circle[0] + p.circle[2], p.circle[1] + p.circle[2]),
                    p.fluid in accepted) for p in level.pools]
        sources += [((s.position[0] - 4, s.position[1] - 4, s.position[0] + 4, s.position[1] + 4), s.fluid in accepted)
                    for s in level.spouts]
        goals = [d.box for d in level.drains]
        stops = [s.trigger.region for s in level.switches if getattr(s.trigger, "fluids", None) and s.trigger.region]
        cell = float(level.terrain.cell_size)
        rows, cols = np.nonzero(grid == MATERIAL_CODE["hot"])
        if len(rows):
            stops.append((cols.min() * cell, rows.min() * cell - 24.0, (cols.max() + 1) * cell, rows.min() * cell))
        ducks = [(d.position[0] - d.radius, d.position[1] - d.radius, d.position[0] + d.radius, d.position[1] + d.radius)
                 for d in level.ducks]

        def boxes(items):
            return tuple(tuple(float(v) for v in b) for b in items)

        return cls(size=tuple(map(float, level.world.size)), grid=grid, cell=cell,
                   max_frame=int(max_frame),
                   early_frames=None if early_frames is None else min(int(early_frames), int(max_frame)),
                   taps=tappable, source_boxes=boxes(b for b, _ in sources),
                   source_useful=tuple(bool(u) for _, u in sources), goal_boxes=boxes(goals),
                   stop_boxes=boxes(stops), duck_boxes=boxes(ducks), digging=digging,
                   max_actions=int(max_actions))

    @cached_property
    def routes(self):
        """The level's :class:`~liquidplay.solve.routes.Routes` (built on first use, then cached)."""
        from liquidplay.solve.routes import Routes

        avoid = [b for b, useful in zip(self.source_boxes, self.source_useful) if not useful]
        return Routes(self.grid, self.cell, avoid=avoid)

    def clip_point(self, x: float, y: float) -> tuple[float, float]:
        """A point moved inside the world (a level file refuses points outside it), rounded to 0.1 px."""
        w, h = self.size
        return (round(min(max(float(x), 0.0), w), 1), round(min(max(float(y), 0.0), h), 1))

    def clip_radius(self, r: float) -> float:
        lo, hi = self.radius_range
        return round(min(max(float(r), lo), hi), 1)

    def clip_frame(self, f: float) -> int:
        return int(min(max(round(float(f)), 0), self.max_frame))


# -- the plain uniform sampler ------------------------------------------------------------------

def random_dig(rng: np.random.Generator, space: SearchSpace) -> DigGene:
    """A stroke uniform over the genome space: 2–8 points, each uniform over the world; radius
    uniform in the brush range; frame uniform in ``[0, max_frame]``."""
    n = int(rng.integers(MIN_POINTS, MAX_POINTS + 1))
    w, h = space.size
    pts = tuple(space.clip_point(x, y) for x, y in rng.uniform((0.0, 0.0), (w, h), (n, 2)))
    lo, hi = space.radius_range
    return DigGene(any_frame(rng, space), space.clip_radius(rng.uniform(lo, hi)), pts)


def random_tap(rng: np.random.Generator, space: SearchSpace) -> TapGene:
    """A tap on a uniformly chosen tappable element at a uniform frame."""
    return TapGene(any_frame(rng, space), int(rng.integers(len(space.taps))))


def random_gene(rng: np.random.Generator, space: SearchSpace):
    """A dig or a tap with equal chance (only the kinds the level allows), uniform as above."""
    if space.digging and (not space.taps or rng.random() < 0.5):
        return random_dig(rng, space)
    return random_tap(rng, space)


def random_genome(rng: np.random.Generator, space: SearchSpace) -> Genome:
    """The plain uniform sampler: 1 to ``max_actions`` actions (count uniform), each from
    :func:`random_gene`. Random search draws from it; it has no knowledge of the level's layout."""
    return tuple(random_gene(rng, space) for _ in range(int(rng.integers(1, space.max_actions + 1))))


# -- the geometry-informed sampler ----------------------------------------------------------------

def early_frame(rng: np.random.Generator, space: SearchSpace) -> int:
    """A start frame in ``[0, space.early_frames]``, early more often than late (u³ skew): most
    levels want the first dig soon, and an early action keeps the rollout short."""
    early = space.max_frame if space.early_frames is None else space.early_frames
    return space.clip_frame(early * rng.random() ** 3)


def any_frame(rng: np.random.Generator, space: SearchSpace) -> int:
    """A start frame uniform in ``[0, space.max_frame]``."""
    return int(rng.integers(space.max_frame + 1))


UPHILL_COSTS = (0.0, 2.0, 8.0)
"""Extra route cost per px climbed (dimensionless) a planned route draws from: 0 lets a route
climb freely (pressure, fans, steam), 8 keeps it running down."""


USEFUL_SOURCE = 0.85
"""Chance that a planned route starts at a source of a fluid the drains accept (when the level
has both kinds): a poison pool is rarely where a route should start, but ooze can be."""


def planned_route(rng: np.random.Generator, space: SearchSpace, start_box=None) -> np.ndarray | None:
    """Points (m, 2) px of a route through diggable ground from ``start_box`` (default: a random
    fluid source) through a random subset of the ducks and waypoints below it (each with chance
    1/2, visited top to bottom) to a random drain; None when no open route joins them. Routes
    from a useful source keep away from pools of fluids no drain accepts."""
    if not space.goal_boxes:
        return None
    avoid = True
    if start_box is None:
        if not space.source_boxes:
            return None
        useful = [b for b, u in zip(space.source_boxes, space.source_useful) if u]
        other = [b for b, u in zip(space.source_boxes, space.source_useful) if not u]
        pick = useful if useful and (not other or rng.random() < USEFUL_SOURCE) else other
        start_box = pick[int(rng.integers(len(pick)))]
        avoid = bool(useful) and pick is useful
    goal = space.goal_boxes[int(rng.integers(len(space.goal_boxes)))]
    top = _centre(start_box)[1]
    stops = [b for b in space.duck_boxes + space.stop_boxes if rng.random() < 0.5 and _centre(b)[1] > top]
    stops.sort(key=lambda b: _centre(b)[1])
    uphill = UPHILL_COSTS[int(rng.integers(len(UPHILL_COSTS)))]
    legs, here = [], start_box
    for box in stops + [goal]:
        leg = space.routes.route(here, box, uphill, avoid)
        if leg is None:
            continue  # an unreachable waypoint is skipped; the next leg starts from the last one reached
        legs.append(leg if not legs else leg[1:])
        here = box
    if not legs or here != goal:
        return None
    return np.concatenate(legs)


def strokes_along(rng: np.random.Generator, space: SearchSpace, route: np.ndarray, frame: int,
                  radius: float | None = None) -> list[DigGene]:
    """Dig strokes covering ``route``: simplified (a random tolerance of 3–10 px), then cut into
    consecutive strokes of at most 8 points that share their ends, all at ``frame``."""
    from liquidplay.solve.routes import simplify

    pts = simplify(np.asarray(route, dtype=float), float(rng.uniform(3.0, 10.0)))
    if len(pts) < MIN_POINTS:
        pts = np.vstack([pts, pts[-1:] + (0.0, space.cell)])
    if radius is None:
        radius = float(rng.uniform(10.0, 22.0))
    out = []
    for i in range(0, len(pts) - 1, MAX_POINTS - 1):
        piece = pts[i:i + MAX_POINTS]
        if len(piece) >= MIN_POINTS:
            out.append(DigGene(frame, space.clip_radius(radius), tuple(space.clip_point(x, y) for x, y in piece)))
    return out


ROUTES_PER_GENOME = (0.5, 0.35, 0.15)
"""Chances that a planned genome digs 1, 2 or 3 routes (a level may need two flows: one to trip
a switch, one to the drain)."""


def planned_genome(rng: np.random.Generator, space: SearchSpace) -> Genome:
    """A genome whose digs follow 1–3 :func:`planned_route` s, each started at its own early
    frame, and whose taps hit each tappable element early (each with chance 0.8); the uniform
    sampler when no route exists."""
    genes: list = []
    if space.digging:
        for _ in range(1 + int(rng.choice(len(ROUTES_PER_GENOME), p=ROUTES_PER_GENOME))):
            route = planned_route(rng, space)
            if route is not None:
                genes += strokes_along(rng, space, route, early_frame(rng, space))
    for k in range(len(space.taps)):
        if rng.random() < 0.8:
            genes.append(TapGene(early_frame(rng, space), k))
    if not genes:
        return random_genome(rng, space)
    return tuple(genes[: space.max_actions])


def to_actions(genome: Genome, space: SearchSpace) -> list:
    """The level's DigAction/TapAction list the genome stands for, sorted by frame (stable)."""
    from liquidplay.level import DigAction, TapAction

    out = []
    for g in genome:
        if isinstance(g, DigGene):
            out.append(DigAction(g.frame, g.points, g.radius))
        else:
            out.append(TapAction(g.frame, space.taps[g.target]))
    return sorted(out, key=lambda a: a.frame)


def to_solution(genome: Genome, space: SearchSpace) -> list[dict]:
    """The genome in level-file form (``solution`` entries), frames non-decreasing."""
    out = []
    for a in to_actions(genome, space):
        if hasattr(a, "points"):
            out.append({"frame": a.frame, "dig": {"points": [list(p) for p in a.points], "radius": a.radius}})
        else:
            out.append({"frame": a.frame, "tap": list(a.position)})
    return out


def dig_length(genome: Genome) -> float:
    """Total polyline length of the genome's dig strokes, px."""
    total = 0.0
    for g in genome:
        if isinstance(g, DigGene):
            p = np.asarray(g.points, dtype=float)
            total += float(np.hypot(*np.diff(p, axis=0).T).sum())
    return total
