"""``liquidplay solve``: a genetic algorithm that searches for player actions that win a level,
and says how robust the witness is and how hard the level is.

A solution is what a player can do (:mod:`.genome`): a variable-length list of dig strokes
(polylines of 2–8 points, a brush radius in the play brush's range, a start frame) and taps on
the level's tappable elements (at a frame). The operators (:mod:`.operators`) respect that
structure: Gaussian moves of points, radius and timing, point and action insertion and deletion,
crossover at action boundaries; selection is by tournament, with elitism (:mod:`.search`).
Fitness (:mod:`.fitness`) comes from a rollout in the headless Game, stopped as soon as the
outcome is decided. Rollouts run through a ``concurrent.futures.Executor`` (:mod:`.evaluate`):
in-process, a process pool, or a Dask cluster, always with the same result for the same seed.

Why our own numpy GA and not DEAP, PyGAD or pymoo: those libraries evolve fixed-length vectors
of numbers, and this genome is a variable-length list of two kinds of actions, each with its own
bounds; their operators would have to be replaced by ours anyway. DEAP's loop also has no real
elitism (its HallOfFame only archives), and the determinism across processes we need comes from
drawing every random number in the calling process, which a hand-written loop of ~40 lines makes
plain. The level itself is what costs: a rollout is ~0.3–4 s, the GA's bookkeeping microseconds.
"""

from __future__ import annotations

from liquidplay.executors import SchedulerError, default_jobs
from liquidplay.solve.evaluate import Evaluator
from liquidplay.solve.fitness import Outcome, rollout
from liquidplay.solve.genome import DigGene, SearchSpace, TapGene, random_genome, to_actions, to_solution
from liquidplay.solve.operators import MutationRates, crossover, mutate, tournament
from liquidplay.solve.report import SolveOptions, format_report, replay_wins, solve_level, write_solution
from liquidplay.solve.search import GAConfig, SearchResult, evolve, jitter, random_search, robustness

__all__ = [
    "DigGene", "TapGene", "SearchSpace", "random_genome", "to_actions", "to_solution",
    "MutationRates", "mutate", "crossover", "tournament",
    "Outcome", "rollout", "Evaluator", "SchedulerError", "default_jobs",
    "GAConfig", "SearchResult", "evolve", "random_search", "jitter", "robustness",
    "SolveOptions", "solve_level", "write_solution", "format_report", "replay_wins",
]
