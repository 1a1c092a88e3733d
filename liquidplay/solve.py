"""``liquidplay solve``: search for a dig stroke that wins a level, with a genetic algorithm.

The genome is one dig stroke: ``points`` control points in [0, 1]² mapped onto the world, dug
with a fixed brush at a fixed frame. A rollout rebuilds the level (replays must rebuild: a copied
pymunk Space is not deterministic), applies the stroke and plays until the level is won or lost
or the rollout budget runs out. Fitness rewards a win most, then stars, then the fraction of the
goals filled, then an early finish.

The GA is the textbook one, seeded and deterministic: tournament selection (k = 3), BLX-α
crossover (α = 0.3), Gaussian mutation, elitism. ``robustness`` replays a solution with its
control points jittered, the check a level designer wants before shipping a recorded solution.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

__all__ = ["GAConfig", "GAResult", "evolve", "solve_level", "robustness", "stroke_from_genes"]


@dataclass(frozen=True)
class GAConfig:
    """Genetic-algorithm settings (all dimensionless unless stated)."""

    population: int = 16  # individuals per generation, 4–200
    generations: int = 10  # 1–1000
    tournament: int = 3  # tournament size, 2–population
    blx_alpha: float = 0.3  # BLX-α crossover spread
    mutation_sigma: float = 0.08  # Gaussian mutation, in gene units ([0, 1] genes)
    mutation_rate: float = 0.3  # probability that a gene mutates
    elite: int = 2  # best individuals copied unchanged
    seed: int = 0


@dataclass
class GAResult:
    best_genes: np.ndarray
    best_fitness: float
    history: list[float]  # best fitness per generation
    evaluations: int


def evolve(fitness, n_genes: int, config: GAConfig = GAConfig()) -> GAResult:
    """Maximise ``fitness(genes) -> float`` over genes in [0, 1]^n_genes."""
    rng = np.random.default_rng(config.seed)
    pop = rng.random((config.population, n_genes))
    scores = np.array([fitness(g) for g in pop])
    evaluations = len(pop)
    history = [float(scores.max())]
    for _ in range(config.generations - 1):
        order = np.argsort(-scores, kind="stable")
        children = [pop[k].copy() for k in order[: config.elite]]
        while len(children) < config.population:
            a = pop[_tournament(rng, scores, config.tournament)]
            b = pop[_tournament(rng, scores, config.tournament)]
            lo, hi = np.minimum(a, b), np.maximum(a, b)
            span = hi - lo
            child = rng.uniform(lo - config.blx_alpha * span, hi + config.blx_alpha * span)
            mutate = rng.random(n_genes) < config.mutation_rate
            child = child + mutate * rng.normal(0.0, config.mutation_sigma, n_genes)
            children.append(np.clip(child, 0.0, 1.0))
        pop = np.array(children)
        # Elites keep their scores: rollouts are deterministic, no need to rerun them.
        elite_scores = scores[order[: config.elite]]
        scores = np.concatenate((elite_scores, [fitness(g) for g in pop[config.elite:]]))
        evaluations += len(pop) - config.elite
        history.append(float(scores.max()))
    best = int(np.argmax(scores))
    return GAResult(pop[best], float(scores[best]), history, evaluations)


def _tournament(rng, scores, k) -> int:
    pick = rng.choice(len(scores), size=min(k, len(scores)), replace=False)
    return int(pick[np.argmax(scores[pick])])


def stroke_from_genes(genes: np.ndarray, world_size) -> list[tuple[float, float]]:
    """Control points (px) of the stroke a genome describes."""
    w, h = world_size
    pts = np.asarray(genes, dtype=float).reshape(-1, 2) * np.array([w, h])
    return [(round(float(x), 1), round(float(y), 1)) for x, y in pts]


def _rollout(level, points, radius, frame, seconds):
    from liquidplay.game import FRAME, Game
    from liquidplay.level import DigAction

    game = Game(level)
    game.run([DigAction(frame, tuple(points), radius)], frames=int(seconds / FRAME))
    return game


def _score(game, seconds) -> float:
    won = game.status == "won"
    return (10.0 * won + game.stars + game.goal_fraction()
            + (0.5 * (1.0 - game.time / seconds) if won else 0.0) - 2.0 * (game.status == "lost"))


def solve_level(level, config: GAConfig = GAConfig(), points: int = 4, radius: float = 14.0,
                frame: int = 10, seconds: float = 30.0) -> dict:
    """Evolve a one-stroke solution; returns a report with the solution in level-file form."""
    def fitness(genes):
        return _score(_rollout(level, stroke_from_genes(genes, level.world.size), radius, frame, seconds),
                      seconds)

    result = evolve(fitness, 2 * points, config)
    stroke = stroke_from_genes(result.best_genes, level.world.size)
    game = _rollout(level, stroke, radius, frame, seconds)
    return {
        "solved": game.status == "won",
        "status": game.status,
        "time_to_win": round(game.time, 3) if game.status == "won" else None,
        "stars": game.stars,
        "fitness": round(result.best_fitness, 4),
        "history": [round(v, 4) for v in result.history],
        "rollouts": result.evaluations,
        "solution": [{"frame": frame, "dig": {"points": [list(p) for p in stroke], "radius": radius}}],
    }


def robustness(level, solution, trials: int = 10, jitter: float = 3.0, seed: int = 0,
               seconds: float = 30.0) -> float:
    """Fraction of ``trials`` that still win with every stroke point moved by up to ``jitter`` px."""
    from liquidplay.game import FRAME, Game
    from liquidplay.level import DigAction

    rng = np.random.default_rng(seed)
    wins = 0
    for _ in range(trials):
        actions = []
        for a in solution:
            if isinstance(a, DigAction):
                pts = np.asarray(a.points) + rng.uniform(-jitter, jitter, (len(a.points), 2))
                actions.append(DigAction(a.frame, tuple(map(tuple, pts)), a.radius))
            else:
                actions.append(a)
        game = Game(level)
        game.run(actions, frames=int(seconds / FRAME))
        wins += game.status == "won"
    return wins / trials


def main(path: str, config: GAConfig, out: str | None, seconds: float) -> int:
    """The ``solve`` subcommand."""
    from liquidplay.level import LevelError, load_level

    try:
        level = load_level(path)
    except LevelError as exc:
        print(f"liquidplay solve: {exc}")
        return 2
    report = solve_level(level, config, seconds=seconds)
    text = json.dumps(report, indent=2)
    print(text)
    if out:
        with open(out, "w", encoding="utf-8") as fh:
            fh.write(text)
    return 0 if report["solved"] else 1
