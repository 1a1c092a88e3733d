"""Solver speed: rollouts per second with 1 and 2 worker processes on the same genomes, and the
GA against random search with the same small rollout budget on a shipped level.

Run alone (``python benchmarks/bench_solve.py``) or as ``liquidplay bench --suite solve``. The
per-level table (levels solved, stars, robustness) comes from ``benchmarks/solve_levels.py``.
"""

from __future__ import annotations

import time

LEVEL_NAME = "01_first_dig.json"
"""The shipped level timed (it has no tappable spout: digs only)."""
GENOMES = 20
"""Rollouts per timing: the same planned genomes (seed 0; the GA's first generation is mostly
such genomes) for every job count."""
BUDGET = 24
"""Rollouts of the GA and of random search in the comparison."""


def _rate(text, space, horizon, jobs: int, genomes) -> tuple[float, list]:
    from liquidplay.solve import Evaluator

    with Evaluator(text, space.max_frame, None, horizon, jobs) as ev:
        ev.map(genomes[:jobs])  # start the workers and load the level in each: not timed
        t0 = time.perf_counter()
        outcomes = ev.map(genomes)
        return len(genomes) / (time.perf_counter() - t0), outcomes


def run() -> list[dict]:
    import numpy as np

    from liquidplay.level import default_levels_dir
    from liquidplay.solve import GAConfig, SearchSpace, evolve, random_search
    from liquidplay.solve.genome import planned_genome, start_frames
    from liquidplay.solve.evaluate import Evaluator
    from liquidplay.solve.report import _horizon_frames, level_text

    path = default_levels_dir() / LEVEL_NAME
    level, _, text = level_text(path)
    horizon = _horizon_frames(level, None)
    latest, early = start_frames(horizon)
    space = SearchSpace.from_level(level, latest, early_frames=early)
    rng = np.random.default_rng(0)
    genomes = [planned_genome(rng, space) for _ in range(GENOMES)]
    rows = []
    rates = {}
    for jobs in (1, 2):
        rates[jobs], outcomes = _rate(text, space, horizon, jobs, genomes)
        frames = sum(o.frames for o in outcomes)
        rows.append({"suite": "solve", "name": f"{path.stem} rollouts, jobs {jobs}",
                     "rollouts_per_s": round(rates[jobs], 3), "frames_per_rollout": round(frames / len(outcomes))})
    rows.append({"suite": "solve", "name": "jobs 2 ÷ jobs 1", "speedup": round(rates[2] / rates[1], 2),
                 "target_speedup": 1.7})
    with Evaluator(text, space.max_frame, None, horizon, 2) as ev:
        ga = evolve(ev, space, GAConfig(population=8, budget=BUDGET, seed=0, stop_when_perfect=False),
                    ducks=len(level.ducks))
        rnd = random_search(ev, space, ga.rollouts, seed=0)
    rows.append({"suite": "solve", "name": f"{path.stem} GA vs random, {ga.rollouts} rollouts each",
                 "ga_wins": ga.wins, "random_wins": rnd.wins, "ga_best": round(ga.best_outcome.fitness, 1),
                 "random_best": round(rnd.best_outcome.fitness, 1),
                 "ga_over_random": round(ga.hit_rate / rnd.hit_rate, 2) if rnd.wins else None})
    return rows


if __name__ == "__main__":
    for row in run():
        print(row)
