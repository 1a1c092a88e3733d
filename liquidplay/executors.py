"""Where headless work runs: the default worker count, and a Dask cluster as a
``concurrent.futures.Executor`` (``solve`` and ``check`` take ``--scheduler ADDRESS``).

Dask is optional (``pip install 'liquidplay[dask]'``); it is imported only when a scheduler is
named, so a user who outgrows one machine points the command at a cluster and changes nothing
else.
"""

from __future__ import annotations

import os

__all__ = ["SchedulerError", "dask_executor", "default_jobs"]


class SchedulerError(RuntimeError):
    """The Dask scheduler cannot be reached (or dask.distributed is not installed)."""


def default_jobs() -> int:
    """Worker processes by default: the cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def dask_executor(address: str, timeout: float = 5.0):
    """``(client, executor)`` for the Dask scheduler at ``address`` (e.g. ``tcp://host:8786``);
    close the client when done. Raises SchedulerError within ``timeout`` s if it is unreachable."""
    try:
        from distributed import Client
    except ImportError as exc:
        raise SchedulerError("--scheduler needs dask.distributed: pip install 'liquidplay[dask]'") from exc
    try:
        client = Client(address, timeout=timeout)
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        raise SchedulerError(f"cannot reach the Dask scheduler at {address!r}: {exc}") from None
    return client, client.get_executor()
