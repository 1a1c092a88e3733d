"""The genetic algorithm behind ``liquidplay solve``."""

import numpy as np

from liquidplay.level import parse_level
from liquidplay.solve import GAConfig, evolve, solve_level
from tests.test_game import small_level


def _peak(genes):
    # A narrow peak at (0.3, 0.7, 0.5, 0.2): the optimum value is 0.
    target = np.array([0.3, 0.7, 0.5, 0.2])
    return -float(np.sum((genes - target) ** 2))


def test_ga_finds_a_narrow_peak_better_than_random_search_with_the_same_budget():
    config = GAConfig(population=20, generations=15, seed=1)
    result = evolve(_peak, 4, config)
    assert result.best_fitness > -1e-3
    rng = np.random.default_rng(1)
    random_best = max(_peak(rng.random(4)) for _ in range(result.evaluations))
    assert result.best_fitness > random_best
    # Elitism: the best fitness never gets worse from one generation to the next.
    assert all(b >= a for a, b in zip(result.history, result.history[1:]))


def test_ga_is_deterministic_for_a_seed():
    a = evolve(_peak, 4, GAConfig(population=8, generations=4, seed=3))
    b = evolve(_peak, 4, GAConfig(population=8, generations=4, seed=3))
    assert a.best_genes.tobytes() == b.best_genes.tobytes() and a.history == b.history


def test_solve_level_returns_a_replayable_solution():
    level = parse_level(small_level())
    report = solve_level(level, GAConfig(population=4, generations=2, seed=0), seconds=2.0)
    assert report["rollouts"] == 4 + 2
    again = parse_level(dict(small_level(), solution=report["solution"]))
    assert len(again.solution) == 1 and len(again.solution[0].points) == 4
    assert report == solve_level(level, GAConfig(population=4, generations=2, seed=0), seconds=2.0)


def test_robustness_of_an_unjittered_winning_solution_is_one():
    from liquidplay.solve import robustness

    level = parse_level(small_level())
    assert robustness(level, level.solution, trials=1, jitter=0.0) == 1.0
