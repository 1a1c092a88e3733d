"""``liquidplay check``: is a level valid, stable and solvable? Headless, for CI.

For each level file:

1. **parse** — schema and meaning (``LevelError`` with file, JSON path, value, hint);
2. **no input** — played with no action for ``NO_INPUT_SECONDS`` (or its time limit): it must not
   win by itself unless its rules say ``wins_without_input``;
3. **solution** — the recorded solution replayed must win; reports time to win, stars, delivered
   amount and margin (usable fluid left over, as a fraction of what the goals need);
4. **soak** — the solution replayed for at least ``SOAK_SECONDS`` without stopping at the win:
   every value finite, no particle outside the world or inside solid terrain, no body flung far
   out of it, and the particle count equal to initial + emitted − drained − consumed, checked
   every second;
5. **determinism** — the soak run passes the win frame with the same ``state_hash`` as step 3.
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


def _usable_total(game) -> float:
    total = 0.0
    for d in game.level.drains:
        total += game.usable_fluid(d.id)
    return total


def check_level(path: str, soak_seconds: float = SOAK_SECONDS,
                no_input_seconds: float = NO_INPUT_SECONDS) -> LevelReport:
    """Run every check on one level file; never raises for a bad level."""
    from liquidplay.game import FRAME, Game, Replay
    from liquidplay.level import LevelError, load_level

    t0 = time.perf_counter()
    report = LevelReport(path=str(path))
    try:
        level = load_level(path)
    except LevelError as exc:
        report.problems.append(str(exc))
        report.seconds = time.perf_counter() - t0
        return report
    report.name = level.name
    report.ducks = len(level.ducks)
    try:
        _run_checks(level, report, FRAME, Game, Replay, soak_seconds, no_input_seconds)
    except Exception as exc:  # a crash is a failed check, reported, not a traceback
        report.problems.append(f"crashed: {type(exc).__name__}: {exc}")
    report.ok = not report.problems
    report.seconds = time.perf_counter() - t0
    return report


def _run_checks(level, report, frame_dt, Game, Replay, soak_seconds, no_input_seconds) -> None:
    # 2. No input.
    game = Game(level)
    report.particles = game.scene.fluid.count
    limit = level.world.time_limit or no_input_seconds
    game.run((), frames=int(round(min(limit, no_input_seconds) / frame_dt)))
    report.no_input = game.status if game.status != "playing" else "still playing"
    if game.status == "won" and not level.rules.wins_without_input:
        report.problems.append("wins with no input (set rules.wins_without_input if intended)")

    # 3. The recorded solution.
    if not level.solution:
        report.problems.append("no recorded solution")
        return
    game = Game(level)
    game.run(level.solution)
    report.solved = game.status == "won"
    report.stars = game.stars
    if not report.solved:
        report.problems.append(f"solution does not win: {game.status} ({game.reason or 'time up'})")
        return
    win_frame = game.frame
    win_hash = game.state_hash()
    report.time_to_win = round(game.time, 3)
    report.delivered = int(sum(game.goal_fill(d.id) for d in level.drains))
    need = sum(d.amount for d in level.drains)
    if need:
        spare = _usable_total(game)
        report.margin = None if math.isinf(spare) else round(spare / need, 3)

    # 4-5. Soak the same replay past the win, checking invariants; compare the hash at the win.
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
        return f"particle count off by {balance} (initial + emitted − drained − consumed ≠ present)"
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


def check_paths(paths: list[str], jobs: int = 1, soak_seconds: float = SOAK_SECONDS,
                scheduler: str | None = None) -> list[LevelReport]:
    """Check every level file in ``paths`` (files or folders), ``jobs`` in parallel, or on the
    Dask cluster at ``scheduler`` (its workers must see the same files; SchedulerError if it
    cannot be reached)."""
    files = [str(f) for f in _expand(paths)]
    if scheduler:
        from liquidplay.executors import dask_executor

        client, executor = dask_executor(scheduler)
        try:
            return list(executor.map(check_level, files, [soak_seconds] * len(files)))
        finally:
            client.close()
    if jobs <= 1 or len(files) <= 1:
        return [check_level(f, soak_seconds) for f in files]
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        return list(pool.map(check_level, files, [soak_seconds] * len(files)))


def _table(reports: list[LevelReport]) -> str:
    rows = [["level", "result", "no input", "win at", "stars", "delivered", "margin", "particles", "soak", "time"]]
    for r in reports:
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
    widths = [max(len(row[c]) for row in rows) for c in range(len(rows[0]))]
    out = ["  ".join(v.ljust(w) for v, w in zip(row, widths)) for row in rows]
    out.insert(1, "  ".join("-" * w for w in widths))
    for r in reports:
        for problem in r.problems:
            out.append(f"{Path(r.path).name}: {problem}")
    return "\n".join(out)


def main(paths: list[str], jobs: int = 1, as_json: bool = False, soak_seconds: float = SOAK_SECONDS,
         scheduler: str | None = None) -> int:
    """The ``check`` subcommand; returns the exit code."""
    from liquidplay.executors import SchedulerError
    from liquidplay.level import default_levels_dir

    t0 = time.perf_counter()
    try:
        reports = check_paths(paths or [str(default_levels_dir())], jobs, soak_seconds, scheduler)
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
        print(f"\n{passed} of {len(reports)} levels pass; checked in {total:.1f} s {where}")
    return 0 if all(r.ok for r in reports) else 1
