"""Shortening a witness: players like short solutions, and the GA, which stops at its first win
with every star, hands back strokes planned along whole routes — often far more dig than the
level needs.

:func:`trim` is a greedy descent over deterministic shortenings of the witness (drop an action;
drop any one point of a stroke; pull a stroke's end in by a quarter, or a 2-point stroke's by
half): each round rolls out the untried shortenings, most saving first (at most a batch), and
moves to the shortest one that still wins with as many stars. No random numbers are drawn, so a witness gives the same trimmed witness on
1 process, N processes or a Dask cluster.
"""

from __future__ import annotations

from dataclasses import dataclass

from liquidplay.solve.genome import DigGene, Genome, dig_length
from liquidplay.solve.operators import shorter_digs

__all__ = ["TrimResult", "shortenings", "trim"]


def _finer(g: DigGene) -> list[DigGene]:
    """Shortenings of one stroke finer than :func:`~liquidplay.solve.operators.shorter_digs`: any
    one point dropped (3+ points; an inner one straightens the line), or an end pulled in by a
    quarter of its segment."""
    pts = g.points
    out = [pts[:k] + pts[k + 1:] for k in range(len(pts))] if len(pts) > 2 else []
    for end, nxt, put in ((0, 1, lambda q: (q,) + pts[1:]), (-1, -2, lambda q: pts[:-1] + (q,))):
        (x0, y0), (x1, y1) = pts[end], pts[nxt]
        out.append(put((round(x0 + (x1 - x0) / 4, 1), round(y0 + (y1 - y0) / 4, 1))))
    return [DigGene(g.frame, g.radius, v) for v in out if v[0] != v[-1]]


def shortenings(genome: Genome) -> list[Genome]:
    """Every genome one shortening away from ``genome`` — an action dropped, or one dig replaced by
    one of :func:`~liquidplay.solve.operators.shorter_digs` or a finer shortening (any one point
    dropped, an end pulled in by a quarter) — least dig first (stable order)."""
    out = [genome[:i] + genome[i + 1:] for i in range(len(genome))] if len(genome) > 1 else []
    for i, g in enumerate(genome):
        if isinstance(g, DigGene):
            out += [genome[:i] + (v,) + genome[i + 1:] for v in shorter_digs(g) + _finer(g)]
    return sorted(dict.fromkeys(out), key=dig_length)


@dataclass
class TrimResult:
    """The trimmed witness and what trimming it cost."""

    best: Genome
    best_outcome: object
    rollouts: int
    dig_before: float
    """Dig length of the witness before trimming, px."""

    @property
    def dig_after(self) -> float:
        """Dig length of the trimmed witness, px."""
        return dig_length(self.best)


def trim(evaluator, genome: Genome, outcome, budget: int, batch: int = 24) -> TrimResult:
    """Shorten the winning ``genome`` (whose rollout gave ``outcome``) with at most ``budget``
    rollouts, ``batch`` at a time; the result wins with at least ``outcome.stars`` stars (or is
    ``genome`` itself). A candidate counts when its rollout wins with that many stars and it has
    less dig or fewer actions."""
    best, best_outcome, used = genome, outcome, 0
    tried: set = set()
    while used < budget:
        todo = [c for c in shortenings(best) if c not in tried
                and (dig_length(c) < dig_length(best) or len(c) < len(best))]
        if not todo:
            break
        todo = todo[: min(batch, budget - used)]
        tried.update(todo)
        outcomes = evaluator.map(todo)
        used += len(todo)
        wins = [(c, o) for c, o in zip(todo, outcomes) if o.won and o.stars >= outcome.stars]
        if wins:
            best, best_outcome = wins[0]  # the list runs least dig first
    return TrimResult(best, best_outcome, used, dig_length(genome))
