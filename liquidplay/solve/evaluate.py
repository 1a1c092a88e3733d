"""Rollouts of many genomes through a ``concurrent.futures.Executor``: in-process, a process
pool (``jobs``) or a Dask cluster (``scheduler``), with the same results in the same order.

The task sent to a worker is ``(level JSON text, latest start frame, taps, horizon, genome)``: plain data that pickles
small, so the same function runs in a local process pool and on remote Dask workers that share no
files with the caller. Each worker parses a level once and keeps it (keyed by the text's SHA-256),
so a generation costs rollouts, not level loads. Rollouts are deterministic, so the order in
which workers finish changes nothing: results are collected in submission order.
"""

from __future__ import annotations

import hashlib
from concurrent.futures import Executor, ProcessPoolExecutor

from liquidplay.executors import dask_executor

__all__ = ["Evaluator"]

_LEVELS: dict = {}  # per worker process: text digest -> (Level, SearchSpace)


def _level_and_space(text: str, max_frame: int, taps):
    from liquidplay.level import parse_level
    from liquidplay.solve.genome import SearchSpace

    key = (hashlib.sha256(text.encode("utf-8")).hexdigest(), max_frame, taps)
    if key not in _LEVELS:
        level = parse_level(text, source="<solver level>")
        _LEVELS[key] = (level, SearchSpace.from_level(level, max_frame, taps))
    return _LEVELS[key]


def run_genome(task):
    """Worker entry point: ``task = (text, max_frame, taps, horizon, genome)`` → Outcome."""
    from liquidplay.solve.fitness import rollout
    from liquidplay.solve.genome import dig_length, to_actions

    text, max_frame, taps, horizon, genome = task
    level, space = _level_and_space(text, max_frame, taps)
    return rollout(level, to_actions(genome, space), horizon, dig_length(genome), routes=space.routes)


class Evaluator:
    """Evaluates genomes of one level; a context manager that owns its pool or client.

    ``jobs == 1`` and no ``scheduler``: rollouts run in this process (no pool to start).
    """

    def __init__(self, text: str, max_frame: int, taps, horizon: int, jobs: int = 1,
                 scheduler: str | None = None) -> None:
        self.text, self.max_frame, self.taps, self.horizon = text, max_frame, taps, horizon
        self.client = None
        self.executor: Executor | None = None
        if scheduler:
            self.client, self.executor = dask_executor(scheduler)
        elif jobs > 1:
            self.executor = ProcessPoolExecutor(max_workers=jobs)
        self.rollouts = 0

    def map(self, genomes) -> list:
        """Outcomes of ``genomes``, in order."""
        tasks = [(self.text, self.max_frame, self.taps, self.horizon, g) for g in genomes]
        self.rollouts += len(tasks)
        if self.executor is None:
            return [run_genome(t) for t in tasks]
        return list(self.executor.map(run_genome, tasks))

    def close(self) -> None:
        if self.client is not None:
            self.client.close()
        elif self.executor is not None:
            self.executor.shutdown(cancel_futures=True)
        self.executor = self.client = None

    def __enter__(self) -> "Evaluator":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
