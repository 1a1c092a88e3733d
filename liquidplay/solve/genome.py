"""The solver's genome: what a player can do in a level, as a variable-length list of actions.

A :class:`Genome` is a tuple of genes in no particular order (they are sorted by frame when
played): :class:`DigGene` (a polyline of 2–8 points in px, a brush radius in px and a start frame)
and :class:`TapGene` (the index of a tappable spout and a frame). :class:`SearchSpace` holds what
a level allows: the world, the diggable cells strokes are drawn from, the brush range, the
latest start frame and the tappable positions. Genes are plain frozen tuples of Python numbers,
so genomes pickle small, compare exactly and hash (the GA skips re-evaluating a genome it has
seen).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Union

import numpy as np

__all__ = ["BRUSH_RANGE", "MAX_POINTS", "MIN_POINTS", "DigGene", "TapGene", "Genome", "SearchSpace",
           "random_genome", "random_dig", "random_tap", "to_actions", "to_solution", "dig_length"]

BRUSH_RANGE = (6.0, 40.0)
"""Brush radius range, px: what the play screen's wheel allows a player."""

MIN_POINTS, MAX_POINTS = 2, 8
"""Control points of one dig stroke."""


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


@dataclass(frozen=True)
class SearchSpace:
    """What a level lets a player do, and the bounds every operator keeps genes inside."""

    size: tuple[float, float]
    """World width and height, px."""
    dirt: np.ndarray
    """Centres (px, shape (n, 2)) of the diggable cells: stroke points are drawn near them."""
    cell: float
    """Terrain cell size, px (the scale of a point's Gaussian mutation is a few cells)."""
    max_frame: int
    """Latest start frame of an action (1/60 s frames)."""
    taps: tuple[tuple[float, float], ...] = ()
    """Positions (px) of the tappable elements (tap-to-release spouts)."""
    sources: tuple[tuple[float, float], ...] = ()
    """Where fluid starts (px): pool bottoms and spout nozzles; strokes often start near one."""
    targets: tuple[tuple[float, float], ...] = ()
    """Where fluid should go (px): drain centres and ducks; strokes often head for one."""
    digging: bool = True
    """False when the level forbids digging: genomes are taps only."""
    radius_range: tuple[float, float] = BRUSH_RANGE
    max_actions: int = 6
    """Most genes in a genome."""

    @classmethod
    def from_level(cls, level, max_frame: int, taps: bool | None = None, max_actions: int = 6) -> "SearchSpace":
        """The search space of ``level``. ``taps``: None = use taps if the level has tappable
        elements, True = require them (ValueError if there are none), False = digs only."""
        from liquidplay.level import MATERIAL_CODE

        tappable = tuple(tuple(map(float, s.position)) for s in level.spouts if s.tap_to_release)
        if taps and not tappable:
            raise ValueError(f"level {level.name!r} has no tappable element (no spout with tap_to_release)")
        if taps is False:
            tappable = ()
        cell = float(level.terrain.cell_size)
        rows, cols = np.nonzero(level.terrain.grid() == MATERIAL_CODE["dirt"])
        dirt = np.column_stack(((cols + 0.5) * cell, (rows + 0.5) * cell)).astype(float)
        digging = bool(level.rules.allow_digging) and len(dirt) > 0
        if not digging and not tappable:
            raise ValueError(f"level {level.name!r} offers no action to search: no diggable dirt "
                             "(or digging is off) and no tappable element")
        sources = [((p.box[0] + p.box[2]) / 2, p.box[3]) if p.box is not None
                   else (p.circle[0], p.circle[1] + p.circle[2]) for p in level.pools]
        sources += [tuple(s.position) for s in level.spouts]
        targets = [((d.box[0] + d.box[2]) / 2, (d.box[1] + d.box[3]) / 2) for d in level.drains]
        targets += [tuple(d.position) for d in level.ducks]
        targets += [((f.goal[0] + f.goal[2]) / 2, (f.goal[1] + f.goal[3]) / 2) for f in level.flocks if f.goal]
        return cls(size=tuple(map(float, level.world.size)), dirt=dirt, cell=cell,
                   max_frame=int(max_frame), taps=tappable,
                   sources=tuple((float(x), float(y)) for x, y in sources),
                   targets=tuple((float(x), float(y)) for x, y in targets),
                   digging=digging, max_actions=int(max_actions))

    def clip_point(self, x: float, y: float) -> tuple[float, float]:
        """A point moved inside the world (a level file refuses points outside it), rounded to 0.1 px."""
        w, h = self.size
        return (round(min(max(float(x), 0.0), w), 1), round(min(max(float(y), 0.0), h), 1))

    def clip_radius(self, r: float) -> float:
        lo, hi = self.radius_range
        return round(min(max(float(r), lo), hi), 1)

    def clip_frame(self, f: float) -> int:
        return int(min(max(round(float(f)), 0), self.max_frame))


def random_frame(rng: np.random.Generator, space: SearchSpace) -> int:
    """A start frame, early more often than late (u² skew): most levels want the first dig soon."""
    return space.clip_frame(space.max_frame * rng.random() ** 2)


SOURCE_START = 0.6
"""Chance that a random stroke starts at one of the diggable cells nearest a fluid source."""
TARGET_HEADING = 0.6
"""Chance that a random stroke heads for a goal or duck (else in a random direction)."""


def random_dig(rng: np.random.Generator, space: SearchSpace) -> DigGene:
    """A stroke of 2–8 points, each leg 1.5–8 cells long and turning a little, so that it stays a
    stroke a player could draw. Like a player, it often starts by the fluid (one of the 8 dirt
    cells nearest a source) and heads for a goal; otherwise it starts at any diggable cell and
    walks in a random direction."""
    n = int(rng.integers(MIN_POINTS, MAX_POINTS + 1))
    if space.sources and rng.random() < SOURCE_START:
        src = np.asarray(space.sources[int(rng.integers(len(space.sources)))])
        near = np.argsort(np.hypot(*(space.dirt - src).T), kind="stable")[:8]
        start = space.dirt[near[int(rng.integers(len(near)))]]
    else:
        start = space.dirt[int(rng.integers(len(space.dirt)))]
    start = start + rng.uniform(-0.5, 0.5, 2) * space.cell
    pts = [space.clip_point(*start)]
    if space.targets and rng.random() < TARGET_HEADING:
        tx, ty = space.targets[int(rng.integers(len(space.targets)))]
        heading, turn = math.atan2(ty - start[1], tx - start[0]), 0.4
    else:
        heading, turn = rng.uniform(0.0, 2.0 * math.pi), 0.8
    for _ in range(n - 1):
        heading += rng.normal(0.0, turn)
        step = rng.uniform(1.5, 8.0) * space.cell
        x, y = pts[-1]
        pts.append(space.clip_point(x + step * math.cos(heading), y + step * math.sin(heading)))
    lo, hi = space.radius_range
    return DigGene(random_frame(rng, space), space.clip_radius(rng.uniform(lo, hi)), tuple(pts))


def random_tap(rng: np.random.Generator, space: SearchSpace) -> TapGene:
    return TapGene(random_frame(rng, space), int(rng.integers(len(space.taps))))


def random_genome(rng: np.random.Generator, space: SearchSpace) -> Genome:
    """1–3 digs (when digging is allowed), then each tappable element tapped with probability 0.7."""
    genes: list = []
    if space.digging:
        genes += [random_dig(rng, space) for _ in range(int(rng.integers(1, 4)))]
    for k in range(len(space.taps)):
        if rng.random() < 0.7 or (not genes and k == len(space.taps) - 1):
            genes.append(TapGene(random_frame(rng, space), k))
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
