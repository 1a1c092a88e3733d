"""``liquidplay check``: is a level valid, stable and solvable? Headless, for CI.

For each level file:

1. **parse** — schema and meaning (``LevelError`` with file, JSON path, value, hint);
2. **no input** — played with no action for ``NO_INPUT_SECONDS`` (or its time limit): it must not
   win by itself unless its rules say ``wins_without_input``;
3. **solution** — the recorded solution replayed must win; reports time to win, stars, delivered
   amount and margin (usable fluid left over, as a fraction of what the goals need);
4. **soak** — the solution replayed for at least ``SOAK_SECONDS`` without stopping at the win:
   every value finite, no particle outside the world or inside solid terrain, no body flung far
   out of it, and the particle count equal to initial + emitted − drained − consumed − expired, checked
   every second;
5. **determinism** — the soak run passes the win frame with the same ``state_hash`` as step 3.

``quick`` (``check --quick``, for a designer's edit-check loop) runs steps 1-3 with a
``QUICK_NO_INPUT_SECONDS`` no-input run; CI keeps the full check. When a recorded solution does
not win, the report says why (``explain_failure``). Progress (stage and seconds per level) goes to
a stream the caller gives, never into the table or the JSON.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["LevelReport", "check_level", "check_paths", "main"]

NO_INPUT_SECONDS = 20.0
SOAK_SECONDS = 60.0
QUICK_NO_INPUT_SECONDS = 5.0
STILL_SPEED = 5.0
"""px/s: water slower than this everywhere has stopped moving (for the failure explanation)."""


@dataclass
class LevelReport:
    """The outcome of checking one level file."""

    path: str
    name: str = ""
    ok: bool = False
    problems: list[str] = field(default_factory=list)
    no_input: str = ""  # status after the no-input run
    solved: bool = False
    time_to_win: float | None = None  # s
    stars: int = 0
    ducks: int = 0
    delivered: int = 0
    margin: float | None = None  # spare usable fluid / needed
    particles: int = 0  # at the start
    soak_seconds: float = 0.0
    hash_equal: bool = False
    seconds: float = 0.0  # wall time of the check
    loaded: bool = False  # False: the file was refused (its LevelError is the only problem)


def _usable_total(game) -> float:
    total = 0.0
    for d in game.level.drains:
        total += game.usable_fluid(d.id)
    return total


def check_level(path: str, soak_seconds: float = SOAK_SECONDS,
                no_input_seconds: float = NO_INPUT_SECONDS, quick: bool = False, stage=None) -> LevelReport:
    """Run every check on one level file; never raises for a bad level.

    ``quick``: no soak and no determinism replay, a ``QUICK_NO_INPUT_SECONDS`` no-input run.
    ``stage(name)``: called as each stage starts ("load", "no input", "solution", "soak")."""
    from liquidplay.game import FRAME, Game, Replay
    from liquidplay.level import LevelError, load_level

    stage = stage or (lambda name: None)
    t0 = time.perf_counter()
    report = LevelReport(path=str(path))
    stage("load")
    try:
        level = load_level(path)
    except LevelError as exc:
        report.problems.append(str(exc))
        report.seconds = time.perf_counter() - t0
        return report
    report.loaded = True
    report.name = level.name
    report.ducks = len(level.ducks)
    if quick:
        soak_seconds, no_input_seconds = None, min(no_input_seconds, QUICK_NO_INPUT_SECONDS)
    try:
        _run_checks(level, report, FRAME, Game, Replay, soak_seconds, no_input_seconds, stage)
    except Exception as exc:  # a crash is a failed check, reported, not a traceback
        if _interrupted(exc):
            raise KeyboardInterrupt from None
        report.problems.append(f"crashed: {type(exc).__name__}: {exc}")
    report.ok = not report.problems
    report.seconds = time.perf_counter() - t0
    return report


def _interrupted(exc: BaseException) -> bool:
    """Whether ``exc`` carries a Ctrl-C: a KeyboardInterrupt raised while a C function was
    returning (numpy, numba, pymunk's cffi) comes back as a SystemError caused by it."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


def _run_checks(level, report, frame_dt, Game, Replay, soak_seconds, no_input_seconds, stage) -> None:
    # 2. No input.
    stage("no input")
    game = Game(level)
    report.particles = game.scene.fluid.count
    limit = level.world.time_limit or no_input_seconds
    game.run((), frames=int(round(min(limit, no_input_seconds) / frame_dt)))
    report.no_input = game.status if game.status != "playing" else "still playing"
    if game.status == "won" and not level.rules.wins_without_input:
        report.problems.append("wins with no input (set rules.wins_without_input if intended)")

    # 3. The recorded solution.
    if not level.solution:
        report.problems.append("no recorded solution: add \"solution\" (inline actions) or "
                               "\"solution_file\" to the level, e.g. from "
                               "liquidplay solve LEVEL --write-solution")
        return
    stage("solution")
    game = Game(level)
    watch = _Watch()
    _run_watched(game, level.solution, watch)
    report.solved = game.status == "won"
    report.stars = game.stars
    if not report.solved:
        report.problems.append("solution does not win: " + explain_failure(game, watch))
        return
    win_frame = game.frame
    win_hash = game.state_hash()
    report.time_to_win = round(game.time, 3)
    report.delivered = int(sum(game.goal_fill(d.id) for d in level.drains))
    need = sum(d.amount for d in level.drains)
    if need:
        spare = _usable_total(game)
        report.margin = None if math.isinf(spare) else round(spare / need, 3)

    if soak_seconds is None:  # quick: no soak, no determinism replay
        report.hash_equal = True
        return
    # 4-5. Soak the same replay past the win, checking invariants; compare the hash at the win.
    stage("soak")
    soak = Game(level, stop_when_done=False)
    frames = int(round(max(soak_seconds, game.time) / frame_dt))
    replay = Replay(level.solution)
    w, h = level.world.size
    per_second = int(round(1.0 / frame_dt))
    while soak.frame < frames:
        replay.queue_due(soak)
        soak.step()
        if soak.frame == win_frame:
            report.hash_equal = soak.state_hash() == win_hash
            if not report.hash_equal:
                report.problems.append("replay is not deterministic: state hashes differ at the win")
        if soak.frame % per_second == 0:
            problem = _invariants(soak, w, h)
            if problem:
                report.problems.append(f"soak at {soak.time:.1f} s: {problem}")
                break
    report.soak_seconds = round(soak.time, 2)


class _Watch:
    """What the solution run did over time, for ``explain_failure``: the last frame the usable
    fluid went down (water lost), and the last frame any water moved faster than STILL_SPEED."""

    def __init__(self) -> None:
        self.usable = None
        self.lost_frame = None
        self.moving_frame = 0


def _run_watched(game, actions, watch: _Watch) -> None:
    """``game.run(actions)`` frame by frame (the same frames and inputs), noting what ``_Watch``
    keeps."""
    from liquidplay.game import FRAME, Replay

    replay = Replay(actions)
    limit = int(game._time_limit() / FRAME) + 1
    while game.frame < limit and game.status == "playing":
        replay.queue_due(game)
        game.step()
        usable = sum(game.usable_fluid(d.id) + game.goal_fill(d.id) for d in game.level.drains)
        if watch.usable is not None and usable < watch.usable:
            watch.lost_frame = game.frame
        watch.usable = usable
        v = game.scene.fluid.velocities
        if len(v) and float(np.max(np.abs(v))) > STILL_SPEED:
            watch.moving_frame = game.frame


def explain_failure(game, watch: _Watch | None = None) -> str:
    """Why a run did not win, in one line: the status and reason, delivered against needed per
    drain, ducks filled, and (with ``watch``) the frame the last usable water was lost and the
    frame after which no water moved."""
    parts = [f"{game.status} ({game.reason or 'time up'}) at {game.time:.1f} s"]
    drains = [f"{d.id} {game.goal_fill(d.id)}/{d.amount}" for d in game.level.drains]
    if drains:
        parts.append("delivered " + ", ".join(drains))
    if game.level.ducks:
        parts.append(f"ducks {game.stars}/{len(game.level.ducks)} (need {game.level.rules.min_ducks})")
    if watch is not None:
        if watch.lost_frame is not None:
            parts.append(f"usable water last lost at frame {watch.lost_frame}")
        if watch.moving_frame < game.frame:
            parts.append(f"no water moved after frame {watch.moving_frame}")
    return "; ".join(parts)


def _invariants(game, w: float, h: float) -> str:
    f = game.scene.fluid
    p, v = f.positions, f.velocities
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(v))):
        return "non-finite particle state"
    for body in game.scene.space.bodies:
        if not all(math.isfinite(c) for c in (*body.position, body.angle, *body.velocity)):
            return "non-finite body state"
    if len(p) and (p[:, 0].min() < 0 or p[:, 1].min() < 0 or p[:, 0].max() > w or p[:, 1].max() > h):
        return "particles outside the world"
    for bid, body in game.scene.bodies.items():
        x, y = body.position
        if not (-w <= x <= 2 * w and -h <= y <= 2 * h):
            return f"body {bid!r} left the world (at {x:.0f}, {y:.0f})"
    inside = int(game.scene.terrain.solid_at(p).sum()) if len(p) else 0
    if inside:
        return f"{inside} particles inside solid terrain"
    balance = game.particle_balance()
    if balance != 0:
        return f"particle count off by {balance} (initial + emitted − drained − consumed − expired ≠ present)"
    return ""


def _expand(paths: list[str]) -> list[Path]:
    files: list[Path] = []
    for p in paths:
        path = Path(p)
        if path.is_dir():
            files.extend(sorted(q for q in path.glob("*.json") if not q.name.endswith(".solution.json")))
        elif path.is_file():
            files.append(path)
        else:
            raise FileNotFoundError(p)
    return files


def _ignore_interrupt() -> None:
    """Worker initializer: Ctrl-C is the parent's to handle (one message, no worker tracebacks)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


def check_paths(paths: list[str], jobs: int = 1, soak_seconds: float = SOAK_SECONDS,
                scheduler: str | None = None, quick: bool = False, progress=None) -> list[LevelReport]:
    """Check every level file in ``paths`` (files or folders), ``jobs`` in parallel, or on the
    Dask cluster at ``scheduler`` (its workers must see the same files; SchedulerError if it
    cannot be reached).

    ``progress``: a text stream for one line per stage (jobs = 1) or per finished level."""
    files = [str(f) for f in _expand(paths)]
    n = len(files)

    def say(text: str) -> None:
        if progress is not None:
            print(text, file=progress, flush=True)

    if scheduler:
        from liquidplay.executors import dask_executor

        client, executor = dask_executor(scheduler)
        try:
            return list(executor.map(check_level, files, [soak_seconds] * n, [NO_INPUT_SECONDS] * n,
                                     [quick] * n))
        finally:
            client.close()
    if jobs <= 1 or n <= 1:
        reports = []
        for k, f in enumerate(files, 1):
            t0 = time.perf_counter()
            name = Path(f).name

            def stage(what, k=k, name=name, t0=t0):
                say(f"check {k}/{n} {name}: {what} ({time.perf_counter() - t0:.1f} s)")

            reports.append(check_level(f, soak_seconds, quick=quick, stage=stage))
            say(f"check {k}/{n} {name}: {'ok' if reports[-1].ok else 'FAIL'} "
                f"({reports[-1].seconds:.1f} s)")
        return reports
    from concurrent.futures import as_completed

    pool = ProcessPoolExecutor(max_workers=min(jobs, n), initializer=_ignore_interrupt)
    try:
        futures = {pool.submit(check_level, f, soak_seconds, NO_INPUT_SECONDS, quick): i
                   for i, f in enumerate(files)}
        reports: list = [None] * n
        for done, future in enumerate(as_completed(futures), 1):
            r = future.result()
            reports[futures[future]] = r
            say(f"check {done}/{n} {Path(r.path).name}: {'ok' if r.ok else 'FAIL'} ({r.seconds:.1f} s)")
        pool.shutdown()
        return reports
    except BaseException:
        # Ctrl-C (or a failure): stop the workers now instead of waiting for their levels.
        for proc in list(getattr(pool, "_processes", {}).values()):
            proc.terminate()
        pool.shutdown(wait=False, cancel_futures=True)
        raise


def _table(reports: list[LevelReport]) -> str:
    rows = [["level", "result", "no input", "win at", "stars", "delivered", "margin", "particles", "soak", "time"]]
    for r in reports:
        if not r.loaded:
            continue
        rows.append([
            Path(r.path).name,
            "ok" if r.ok else "FAIL",
            r.no_input or "-",
            f"{r.time_to_win:.1f} s" if r.time_to_win is not None else "-",
            f"{r.stars}/{r.ducks}",
            str(r.delivered),
            "∞" if r.solved and r.margin is None else (f"{r.margin:.2f}" if r.margin is not None else "-"),
            str(r.particles),
            f"{r.soak_seconds:.0f} s",
            f"{r.seconds:.1f} s",
        ])
    out = []
    if len(rows) > 1:
        widths = [max(len(row[c]) for row in rows) for c in range(len(rows[0]))]
        out = ["  ".join(v.ljust(w) for v, w in zip(row, widths)) for row in rows]
        out.insert(1, "  ".join("-" * w for w in widths))
        out.append("(margin: usable fluid left at the win / fluid the goals need; particles: fluid at "
                   "the start; soak: simulated seconds soaked; time: wall time of the check)")
    for r in reports:
        for problem in r.problems:
            # A load error names its file already.
            out.append(f"error: {problem}" if not r.loaded else f"{Path(r.path).name}: {problem}")
    return "\n".join(out)


def main(paths: list[str], jobs: int = 1, as_json: bool = False, soak_seconds: float = SOAK_SECONDS,
         scheduler: str | None = None, quick: bool = False, progress=None) -> int:
    """The ``check`` subcommand; returns the exit code. ``progress``: stream for stage lines."""
    from liquidplay.executors import SchedulerError
    from liquidplay.level import default_levels_dir

    t0 = time.perf_counter()
    try:
        reports = check_paths(paths or [str(default_levels_dir())], jobs, soak_seconds, scheduler, quick, progress)
    except FileNotFoundError as exc:
        print(f"liquidplay check: no such file or folder: {exc.args[0]}", file=sys.stderr)
        return 2
    except SchedulerError as exc:
        print(f"liquidplay check: {exc}", file=sys.stderr)
        return 2
    if not reports:
        print("liquidplay check: no level files found", file=sys.stderr)
        return 2
    total = time.perf_counter() - t0
    if as_json:
        print(json.dumps({"levels": [asdict(r) for r in reports], "seconds": round(total, 2),
                          "ok": all(r.ok for r in reports)}, indent=2))
    else:
        print(_table(reports))
        passed = sum(r.ok for r in reports)
        where = (f"on the Dask cluster at {scheduler}" if scheduler else
                 f"with {jobs} job{'s' if jobs != 1 else ''} on {os.cpu_count()} cores")
        print(f"\n{passed} of {len(reports)} levels pass{' (quick: no soak)' if quick else ''}; "
              f"checked in {total:.1f} s {where}")
    return 0 if all(r.ok for r in reports) else 1
