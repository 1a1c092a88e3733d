"""The searches: a genetic algorithm, random search with the same budget, and jitter robustness.

All randomness is drawn here, in the calling process, from one ``numpy.random.Generator`` seeded
by the caller; workers only run deterministic rollouts. So a seed gives the same populations, the
same best genome and the same report on 1 process, 2 processes or a Dask cluster.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from liquidplay.solve.genome import DigGene, SearchSpace, TapGene, planned_genome, random_genome
from liquidplay.solve.operators import EXPLOIT_RATES, MutationRates, crossover, mutate, tournament

__all__ = ["GAConfig", "SearchResult", "evolve", "random_search", "jitter", "robustness"]


@dataclass(frozen=True)
class GAConfig:
    """Genetic-algorithm settings (dimensionless counts and probabilities)."""

    population: int = 24
    """Individuals per generation, ≥ 2."""
    generations: int = 100
    """Most generations (the first, random one included), ≥ 1."""
    budget: int = 2000
    """Most rollouts in all, ≥ 1; the search stops when it is spent."""
    tournament: int = 3
    """Tournament size, 2–population."""
    elite: int = 2
    """Best individuals copied unchanged into the next generation, 0–population−1."""
    crossover: float = 0.6
    """Chance that a child is a crossover of two parents (otherwise a copy of one), then mutated."""
    seed: int = 0
    stop_when_perfect: bool = True
    """Stop as soon as a win with every duck (all stars) is found."""
    planned: float = 0.75
    """Share of a fresh generation (the first one, and after a restart) drawn by
    :func:`~liquidplay.solve.genome.planned_genome`; the rest by the uniform sampler."""
    max_seconds: float | None = None
    """Stop at the first generation boundary after this much wall time (s); None: no limit. A
    limit makes the result depend on the machine's speed (the rollout budget does not)."""
    restart_after: int = 6
    """Generations without a better best after which all but the elites are redrawn fresh."""
    rates: MutationRates = field(default_factory=MutationRates)
    """Mutation rates while no rollout has won."""
    exploit_rates: MutationRates = EXPLOIT_RATES
    """Mutation rates once a win is found, when parents are drawn from the winners."""

    def __post_init__(self) -> None:
        checks = [(self.population >= 2, "population must be at least 2"),
                  (self.generations >= 1, "generations must be at least 1"),
                  (self.budget >= 1, "budget must be at least 1"),
                  (self.tournament >= 1, "tournament must be at least 1"),
                  (0 <= self.elite < self.population, "elite must be 0 to population - 1"),
                  (0.0 <= self.crossover <= 1.0, "crossover must be a probability, 0 to 1"),
                  (0.0 <= self.planned <= 1.0, "planned must be a share, 0 to 1"),
                  (self.restart_after >= 1, "restart_after must be at least 1"),
                  (self.max_seconds is None or self.max_seconds > 0, "max_seconds must be > 0 or None")]
        for ok, message in checks:
            if not ok:
                raise ValueError(f"GAConfig: {message}, got {self}")


@dataclass
class SearchResult:
    """Best genome found and what the search cost."""

    best: tuple
    best_outcome: object
    rollouts: int
    wins: int
    """Rollouts that won (the hit rate is wins / rollouts)."""
    history: list = field(default_factory=list)
    """Best fitness after each generation (GA) or batch (random search)."""
    seconds: float = 0.0
    """Wall time, s."""
    batch_rollouts: list = field(default_factory=list)
    """Rollouts run in each generation (GA; genomes seen before are not rerun) or batch."""
    batch_wins: list = field(default_factory=list)
    """Of those, how many won: the GA's hit rate generation by generation."""

    @property
    def hit_rate(self) -> float:
        return self.wins / self.rollouts if self.rollouts else 0.0


def _perfect(outcome, space_ducks: int) -> bool:
    return outcome.won and outcome.stars >= space_ducks


SCALE_RANGE = (0.25, 4.0)
"""Range of the mutation step multiplier."""
SCALE_UP, SCALE_DOWN = 1.25, 1.5
"""Step multiplier × SCALE_UP after a generation without a better best, ÷ SCALE_DOWN after one with."""


def _fresh(rng, space: SearchSpace, n: int, planned: float) -> list:
    """``n`` new genomes: a share ``planned`` from the geometry, the rest uniform."""
    k = int(round(n * planned))
    return [planned_genome(rng, space) for _ in range(k)] + [random_genome(rng, space) for _ in range(n - k)]


def _winners(seen: dict, n: int) -> list:
    """The ``n`` fittest distinct winning genomes of ``seen`` (genome -> Outcome), best first;
    ties keep the order in which they were found (a stable sort: the same on every run)."""
    won = [g for g, o in seen.items() if o.won]
    won.sort(key=lambda g: -seen[g].fitness)
    return won[:n]


def evolve(evaluator, space: SearchSpace, config: GAConfig = GAConfig(), ducks: int = 0,
           progress=None) -> SearchResult:
    """Maximise rollout fitness with tournament selection, crossover at action boundaries,
    structure-respecting mutation and elitism, in two phases.

    **Explore** (no win yet): the first generation is mostly planned routes (``config.planned``);
    parents come from the last generation. The mutation step adapts: it grows while the best
    stagnates and shrinks after an improvement; after ``config.restart_after`` generations
    without improvement every individual but the elites is redrawn fresh.

    **Exploit** (from the first win on): parents come from the fittest winners found so far (up
    to a population of them, whatever generation found them) and there are no restarts. While no
    winner has every star they breed with the exploring rates and adaptive steps (reaching another
    duck takes new actions); from the first win with every star on, with ``config.exploit_rates``
    (few new actions, shortening on) and steps of at most 1× (stagnation does not widen them). So once the search holds a win it keeps
    producing winners — shorter, faster or with more stars — instead of wandering off again.

    Genomes already evaluated are not rerun (rollouts are deterministic).
    ``progress(generation, best_fitness, rollouts)`` is called per generation."""
    t0 = time.perf_counter()
    rng = np.random.default_rng(config.seed)
    seen: dict = {}
    batch_rollouts, batch_wins = [], []

    def evaluate(genomes):
        new = list(dict.fromkeys(g for g in genomes if g not in seen))
        new = new[: max(0, config.budget - evaluator.rollouts + start)]
        outcomes = evaluator.map(new)
        seen.update(zip(new, outcomes))
        batch_rollouts.append(len(new))
        batch_wins.append(sum(o.won for o in outcomes))
        kept = [g for g in genomes if g in seen]
        return kept, np.array([seen[g].fitness for g in kept])

    start = evaluator.rollouts
    pop, scores = evaluate(_fresh(rng, space, config.population, config.planned))
    history = [float(scores.max())]
    if progress:
        progress(1, history[-1], evaluator.rollouts - start)
    generation, scale, stale = 1, 1.0, 0
    while (generation < config.generations and evaluator.rollouts - start < config.budget
           and (config.max_seconds is None or time.perf_counter() - t0 < config.max_seconds)
           and not (config.stop_when_perfect and _perfect(seen[pop[int(np.argmax(scores))]], ducks))):
        order = np.argsort(-scores, kind="stable")
        children = [pop[k] for k in order[: config.elite]]
        winners = _winners(seen, config.population)
        # The fittest winner has the most stars: until it has them all, winners still need new
        # actions (a stroke to the next duck), so they breed with the exploring rates and steps.
        perfect = bool(winners) and _perfect(seen[winners[0]], ducks)
        if winners:
            parents, parent_scores = winners, np.array([seen[g].fitness for g in winners])
            rates = config.exploit_rates if perfect else config.rates
            if perfect:
                scale = min(scale, 1.0)
        else:
            parents, parent_scores, rates = pop, scores, config.rates
            if stale >= config.restart_after:
                children += _fresh(rng, space, config.population - len(children), config.planned)
                scale, stale = 1.0, 0
        while len(children) < config.population:
            a = parents[tournament(rng, parent_scores, config.tournament)]
            if rng.random() < config.crossover:
                b = parents[tournament(rng, parent_scores, config.tournament)]
                if not (winners and b == a):  # a winner crossed with itself would only
                    a = crossover(rng, a, b, space)  # duplicate or drop its actions
            children.append(mutate(rng, a, space, rates, scale))
        pop, scores = evaluate(children)
        generation += 1
        best = float(max(scores.max(), history[-1]))
        if best > history[-1]:
            scale, stale = max(SCALE_RANGE[0], scale / SCALE_DOWN), 0
        else:
            scale, stale = min(1.0 if perfect else SCALE_RANGE[1], scale * SCALE_UP), stale + 1
        history.append(float(scores.max()))
        if progress:
            progress(generation, history[-1], evaluator.rollouts - start)
    best = pop[int(np.argmax(scores))]
    return SearchResult(best, seen[best], evaluator.rollouts - start, sum(batch_wins), history,
                        time.perf_counter() - t0, batch_rollouts, batch_wins)


def random_search(evaluator, space: SearchSpace, budget: int, seed: int = 0, batch: int = 24,
                  progress=None) -> SearchResult:
    """``budget`` rollouts of genomes from the plain uniform sampler
    (:func:`~liquidplay.solve.genome.random_genome`) over the genome space the GA searches: the
    baseline a hit rate is compared with (how hard is the level for a blind player?)."""
    t0 = time.perf_counter()
    rng = np.random.default_rng([seed, 1])  # a stream of its own: not the GA's first generation
    best, best_outcome, history, done = None, None, [], 0
    batch_rollouts, batch_wins = [], []
    while done < budget:
        genomes = [random_genome(rng, space) for _ in range(min(batch, budget - done))]
        outcomes = evaluator.map(genomes)
        for g, outcome in zip(genomes, outcomes):
            if best_outcome is None or outcome.fitness > best_outcome.fitness:
                best, best_outcome = g, outcome
        done += len(genomes)
        batch_rollouts.append(len(genomes))
        batch_wins.append(sum(o.won for o in outcomes))
        history.append(best_outcome.fitness)
        if progress:
            progress(len(history), history[-1], done)
    return SearchResult(best, best_outcome, done, sum(batch_wins), history, time.perf_counter() - t0,
                        batch_rollouts, batch_wins)


def jitter(rng: np.random.Generator, genome: tuple, space: SearchSpace, px: float, frames: int) -> tuple:
    """The genome with every dig point moved by up to ±``px`` in x and y and every action's frame
    shifted by up to ±``frames`` (uniform; taps keep their target: a tap hits within 30 px)."""
    out = []
    for g in genome:
        df = int(rng.integers(-frames, frames + 1)) if frames else 0
        if isinstance(g, DigGene):
            d = rng.uniform(-px, px, (len(g.points), 2))
            pts = tuple(space.clip_point(x + dx, y + dy) for (x, y), (dx, dy) in zip(g.points, d))
            out.append(DigGene(max(0, g.frame + df), g.radius, pts))
        else:
            out.append(TapGene(max(0, g.frame + df), g.target))
    return tuple(out)


def robustness(evaluator, genome: tuple, space: SearchSpace, trials: int = 20, px: float = 5.0,
               frames: int = 5, seed: int = 0) -> float:
    """Fraction of ``trials`` jittered copies of ``genome`` (see :func:`jitter`) that still win."""
    if trials <= 0:
        return 0.0
    rng = np.random.default_rng([seed, 2])
    copies = [jitter(rng, genome, space, px, frames) for _ in range(trials)]
    return sum(o.won for o in evaluator.map(copies)) / trials
