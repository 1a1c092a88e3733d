"""Genetic operators over :mod:`~liquidplay.solve.genome` genomes; each keeps every invariant.

Invariants (tests check them on many random draws): a genome has 1 to ``space.max_actions``
genes; a dig has 2–8 points inside the world and a radius inside the brush range; every frame is
in ``[0, space.max_frame]``; a tap names an existing tappable element; a genome of a level that
forbids digging holds taps only. All randomness comes from the ``rng`` passed in, so a seed fixes
the whole search.

Besides Gaussian moves, two operators use the level's geometry (:mod:`.routes`): **extension**
continues a stroke from its end along the cheapest route through diggable ground toward a goal
(a stroke that stops short of the drain is the commonest near miss), and **insertion** adds
either a uniform random action or a stroke along a planned route. **Retiming** moves one action
to any start frame: a flow that must wait for another (water after ooze) needs a wait of
seconds, which Gaussian steps do not make. ``scale`` multiplies every Gaussian step: the GA
raises it while the search stagnates and lowers it after progress.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from liquidplay.solve.genome import (MAX_POINTS, MIN_POINTS, DigGene, Genome, SearchSpace, TapGene,
                                     any_frame, early_frame, planned_route, random_gene, strokes_along)

__all__ = ["MutationRates", "EXPLOIT_RATES", "mutate", "crossover", "tournament", "shorten", "shorter_digs",
           "retime"]


@dataclass(frozen=True)
class MutationRates:
    """Probabilities (dimensionless, per gene or per genome) and Gaussian scales of mutation."""

    gene: float = 0.5
    """Chance that a gene is perturbed (points, radius and frame each with this chance)."""
    point_sigma: float = 12.0
    """Standard deviation of a point move, px."""
    radius_sigma: float = 3.0
    """Standard deviation of a radius change, px."""
    frame_sigma: float = 20.0
    """Standard deviation of a start-frame change, frames."""
    add_point: float = 0.15
    """Chance per dig of inserting a control point (midway, then moved) or deleting one."""
    insert: float = 0.15
    """Chance per genome of inserting a new random action."""
    delete: float = 0.15
    """Chance per genome of deleting one action (never the last one)."""
    extend: float = 0.2
    """Chance per genome of extending one dig along a route toward a goal (:func:`extend`)."""
    planned_insert: float = 0.5
    """Share of inserted actions that are strokes along a planned route (the rest uniform)."""
    late_insert: float = 0.5
    """Share of inserted planned strokes that start at any frame up to the latest start (the rest
    early): a second flow may have to wait for the first (water after the ooze)."""
    retime: float = 0.1
    """Chance per genome of moving one action to a start frame uniform in ``[0, max_frame]``: a
    wait of seconds, which steps of ``frame_sigma`` frames do not cross."""
    shorten: float = 0.0
    """Chance per genome of shortening one dig (:func:`shorten`): players like short solutions.
    Off until a win is found: before that, a stroke that stops short of the drain is the
    commonest near miss, and shortening only makes more of them."""


EXPLOIT_RATES = MutationRates(insert=0.05, extend=0.05, shorten=0.3)
"""The rates the GA mutates winners with (see :func:`~liquidplay.solve.search.evolve`): few new
or extended actions (a winner needs no more digging, and a stray stroke can drain the water the
wrong way), more shortening."""


def _mutate_dig(rng, g: DigGene, space: SearchSpace, r: MutationRates, scale: float) -> DigGene:
    pts = [tuple(p) for p in g.points]
    if rng.random() < r.add_point:
        if len(pts) < MAX_POINTS and (len(pts) == MIN_POINTS or rng.random() < 0.5):
            k = int(rng.integers(len(pts) - 1))
            mid = ((pts[k][0] + pts[k + 1][0]) / 2, (pts[k][1] + pts[k + 1][1]) / 2)
            pts.insert(k + 1, space.clip_point(*mid))
        elif len(pts) > MIN_POINTS:
            del pts[int(rng.integers(len(pts)))]
    if rng.random() < r.gene:
        # Move each point with this chance; at least one moves.
        moved = rng.random(len(pts)) < 0.5
        moved[int(rng.integers(len(pts)))] = True
        delta = rng.normal(0.0, r.point_sigma * scale, (len(pts), 2))
        pts = [space.clip_point(x + dx, y + dy) if m else (x, y)
               for (x, y), (dx, dy), m in zip(pts, delta, moved)]
    radius = g.radius
    if rng.random() < r.gene:
        radius = space.clip_radius(radius + rng.normal(0.0, r.radius_sigma * scale))
    frame = g.frame
    if rng.random() < r.gene:
        frame = space.clip_frame(frame + rng.normal(0.0, r.frame_sigma * scale))
    return DigGene(frame, radius, tuple(pts))


def _mutate_tap(rng, g: TapGene, space: SearchSpace, r: MutationRates, scale: float) -> TapGene:
    frame, target = g.frame, g.target
    if rng.random() < r.gene:
        frame = space.clip_frame(frame + rng.normal(0.0, r.frame_sigma * scale))
    if len(space.taps) > 1 and rng.random() < r.gene / 4:
        target = int(rng.integers(len(space.taps)))
    return TapGene(frame, target)


EXTEND_PX = (40.0, 160.0)
"""Range (px, along the route) by which :func:`extend` lengthens a stroke."""


def extend(rng: np.random.Generator, genome: Genome, space: SearchSpace) -> Genome:
    """One dig continued from its last point along a planned route toward a random goal, by a
    random 40–160 px of route; points beyond the stroke's 8 become a new stroke at the same frame
    and radius (if the genome has room). Unchanged when it has no dig or no route leads on."""
    digs = [i for i, g in enumerate(genome) if isinstance(g, DigGene)]
    if not digs:
        return genome
    i = digs[int(rng.integers(len(digs)))]
    g = genome[i]
    x, y = g.points[-1]
    h = space.cell
    route = planned_route(rng, space, start_box=(x - h, y - h, x + h, y + h))
    if route is None or len(route) < 2:
        return genome
    steps = np.hypot(*np.diff(route, axis=0).T)
    n = int(np.searchsorted(np.cumsum(steps), rng.uniform(*EXTEND_PX))) + 2
    (more,) = strokes_along(rng, space, np.vstack([[g.points[-1]], route[1:n]]), g.frame, g.radius)[:1] or [None]
    if more is None:
        return genome
    pts = g.points + more.points[1:]
    genes = list(genome)
    genes[i] = DigGene(g.frame, g.radius, pts[:MAX_POINTS])
    if len(pts) > MAX_POINTS and len(genes) < space.max_actions:
        genes.insert(i + 1, DigGene(g.frame, g.radius, pts[MAX_POINTS - 1:]))
    return tuple(genes)


def shorter_digs(g: DigGene) -> list[DigGene]:
    """The stroke with its first or its last point dropped (3+ points), or, for a 2-point stroke,
    with its start or its end pulled halfway to the other end: each variant shortens the dig."""
    pts = g.points
    if len(pts) > MIN_POINTS:
        variants = [pts[1:], pts[:-1]]
    else:
        (x0, y0), (x1, y1) = pts
        mid = (round((x0 + x1) / 2, 1), round((y0 + y1) / 2, 1))
        variants = [(mid, pts[1]), (pts[0], mid)]
    return [DigGene(g.frame, g.radius, v) for v in variants if v[0] != v[-1]]


def shorten(rng: np.random.Generator, genome: Genome) -> Genome:
    """One dig, chosen at random, replaced by a random one of :func:`shorter_digs`."""
    digs = [i for i, g in enumerate(genome) if isinstance(g, DigGene)]
    if not digs:
        return genome
    i = digs[int(rng.integers(len(digs)))]
    variants = shorter_digs(genome[i])
    if not variants:
        return genome
    return genome[:i] + (variants[int(rng.integers(len(variants)))],) + genome[i + 1:]


def _new_gene(rng, space: SearchSpace, r: MutationRates):
    """An inserted action: a stroke along a planned route (share ``planned_insert``; early or, with
    chance ``late_insert``, at any frame), else uniform."""
    if space.digging and rng.random() < r.planned_insert:
        route = planned_route(rng, space)
        if route is not None:
            frame = any_frame(rng, space) if rng.random() < r.late_insert else early_frame(rng, space)
            return strokes_along(rng, space, route, frame)[0]
    return random_gene(rng, space)


def retime(rng: np.random.Generator, genome: Genome, space: SearchSpace) -> Genome:
    """One action, chosen at random, moved to a start frame uniform in ``[0, space.max_frame]``."""
    i = int(rng.integers(len(genome)))
    return genome[:i] + (genome[i]._replace(frame=any_frame(rng, space)),) + genome[i + 1:]


def mutate(rng: np.random.Generator, genome: Genome, space: SearchSpace,
           rates: MutationRates = MutationRates(), scale: float = 1.0) -> Genome:
    """Gaussian moves of points, radius and timing (steps × ``scale``); point insert/delete;
    stroke extension along a route; retiming an action; stroke shortening; action insert/delete."""
    genes = [(_mutate_dig if isinstance(g, DigGene) else _mutate_tap)(rng, g, space, rates, scale) for g in genome]
    if space.digging and rng.random() < rates.extend:
        genes = list(extend(rng, tuple(genes), space))
    if rng.random() < rates.retime:
        genes = list(retime(rng, tuple(genes), space))
    if rates.shorten and rng.random() < rates.shorten:
        genes = list(shorten(rng, tuple(genes)))
    if len(genes) < space.max_actions and rng.random() < rates.insert:
        genes.insert(int(rng.integers(len(genes) + 1)), _new_gene(rng, space, rates))
    if len(genes) > 1 and rng.random() < rates.delete:
        del genes[int(rng.integers(len(genes)))]
    return tuple(genes)


def crossover(rng: np.random.Generator, a: Genome, b: Genome, space: SearchSpace) -> Genome:
    """Recombine at action boundaries: one-point (a cut in each parent) or uniform over actions,
    each with probability 1/2. The child has 1 to ``space.max_actions`` actions."""
    if rng.random() < 0.5:
        i = int(rng.integers(len(a) + 1))
        j = int(rng.integers(len(b) + 1))
        child = list(a[:i]) + list(b[j:])
    else:
        child = [g for g in a if rng.random() < 0.5] + [g for g in b if rng.random() < 0.5]
    if not child:
        child = [a[int(rng.integers(len(a)))]]
    if len(child) > space.max_actions:
        keep = np.sort(rng.choice(len(child), space.max_actions, replace=False))
        child = [child[k] for k in keep]
    return tuple(child)


def tournament(rng: np.random.Generator, scores: np.ndarray, k: int) -> int:
    """Index of the best of ``k`` distinct individuals drawn at random (ties: the first drawn)."""
    pick = rng.choice(len(scores), size=min(k, len(scores)), replace=False)
    return int(pick[np.argmax(scores[pick])])
