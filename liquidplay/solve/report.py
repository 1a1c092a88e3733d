"""``solve_level``: the whole solver run on one level file, as a JSON-ready report; writing the
witness back into the level; the progress bar.

The report answers a level designer's questions: is it solvable (and the witness, replayed the
way ``liquidplay check`` replays a recorded solution), how well (stars, time to win), at what cost
(rollouts, wall time, rollouts per second), how fragile the witness is (robustness under input
jitter) and how hard the level is (random search's hit rate with the same number of rollouts,
and the GA's hit rate divided by it).
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from liquidplay.solve.search import GAConfig

__all__ = ["SolveOptions", "level_text", "solve_level", "difficulty", "write_solution", "format_report",
           "ProgressBar", "replay_wins"]


@dataclass(frozen=True)
class SolveOptions:
    """Everything a solver run needs besides the level."""

    ga: GAConfig = field(default_factory=GAConfig)
    seconds: float | None = None
    """Rollout horizon, simulated s; None: 1.5 × the level's par time, within its time limit."""
    max_frame: int | None = None
    """Latest start frame of an action; None: two thirds of the horizon, the par time at the
    default horizon (:func:`~liquidplay.solve.genome.start_frames`). Planned strokes start in the
    first sixth of the horizon either way."""
    taps: bool | None = None
    """None: tap the level's tappable elements if it has any; True: require them; False: digs only."""
    max_actions: int = 6
    jobs: int = 1
    scheduler: str | None = None
    robustness_trials: int = 20
    jitter_px: float = 5.0
    jitter_frames: int = 5
    difficulty: bool = True
    """Also run random search with the GA's rollout count (doubles the cost)."""
    trim_rollouts: int = 48
    """Most rollouts spent shortening a winning witness (:func:`~liquidplay.solve.trim.trim`); 0: none."""


ROW_CHARS = ".#RAHC"
"""The default legend's character of each material code (empty, dirt, rock, algae, hot, cold)."""


def level_text(path) -> tuple[object, dict, str]:
    """``(level, raw JSON dict, self-contained text without its solution)`` of a level file;
    raises LevelError. The text refers to no other file: the terrain (image mask and shapes
    painted over it) is written out as the grid's ``rows``, so workers on other machines can
    parse it; the rows give the very same grid."""
    from liquidplay.level import LevelError, load_level, parse_level

    level = load_level(path)  # validates, the recorded solution included
    with open(path, "rb") as fh:
        raw = json.loads(fh.read().decode("utf-8"))
    bare = {k: v for k, v in raw.items() if k not in ("solution", "solution_file")}
    grid = np.asarray(level.terrain.grid())
    chars = np.array(list(ROW_CHARS))[grid]
    terrain = {k: v for k, v in raw["terrain"].items() if k not in ("rows", "legend", "image", "shapes")}
    terrain["rows"] = ["".join(row) for row in chars]
    bare["terrain"] = terrain
    text = json.dumps(bare)
    if not np.array_equal(parse_level(text, source=str(path)).terrain.grid(), grid):
        raise LevelError(f"{path}: the terrain does not survive conversion to rows")
    return level, raw, text


def replay_wins(text: str, solution: list[dict]):
    """Replay ``solution`` the way ``liquidplay check`` does (a level parsed with it, then
    ``Game.run(level.solution)`` to the end, no early stop); returns the finished Game."""
    from liquidplay.game import Game
    from liquidplay.level import parse_level

    level = parse_level(dict(json.loads(text), solution=solution), source="<witness>")
    game = Game(level)
    game.run(level.solution)
    return game


class ProgressBar:
    """One self-rewriting line on ``stream``: phase, generation, best fitness, rollouts/s, ETA."""

    def __init__(self, total: int, stream=None, enabled: bool | None = None, width: int = 24) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = self.stream.isatty() if enabled is None else enabled
        self.total, self.width = max(1, total), width
        self.t0 = time.perf_counter()
        self.phase = ""

    def start(self, phase: str, total: int) -> None:
        self.phase, self.total, self.t0 = phase, max(1, total), time.perf_counter()

    def __call__(self, generation: int, best: float, rollouts: int) -> None:
        if not self.enabled:
            return
        dt = time.perf_counter() - self.t0
        rate = rollouts / dt if dt > 0 else 0.0
        left = max(0, self.total - rollouts)
        eta = f"{left / rate:.0f} s" if rate > 0 else "?"
        done = min(1.0, rollouts / self.total)
        bar = "#" * int(done * self.width) + "." * (self.width - int(done * self.width))
        self.stream.write(f"\r{self.phase} gen {generation:3d}  best {best:8.1f}  [{bar}] "
                          f"{rollouts}/{self.total}  {rate:.2f} rollouts/s  ETA {eta}   ")
        self.stream.flush()

    def finish(self) -> None:
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()


def _horizon_frames(level, seconds: float | None) -> int:
    from liquidplay.game import FRAME

    limit = level.world.time_limit or 120.0
    s = min(limit, 1.5 * level.world.par_time) if seconds is None else min(limit, seconds)
    return max(1, int(round(s / FRAME)))


def solve_level(path, options: SolveOptions = SolveOptions(), progress: ProgressBar | None = None) -> dict:
    """Run the solver on the level file at ``path``; returns the report (see the module docstring).

    Raises LevelError (the level does not load), ValueError (no action to search, or taps
    required and none), SchedulerError (the Dask scheduler cannot be reached).
    """
    from liquidplay.game import FRAME
    from liquidplay.solve.evaluate import Evaluator
    from liquidplay.solve.genome import SearchSpace, dig_length, start_frames, to_solution
    from liquidplay.solve.search import evolve, random_search, robustness
    from liquidplay.solve.trim import trim

    level, _, text = level_text(path)
    horizon = _horizon_frames(level, options.seconds)
    latest, early = start_frames(horizon)
    max_frame = options.max_frame if options.max_frame is not None else latest
    space = SearchSpace.from_level(level, max_frame, options.taps, options.max_actions, early_frames=early)
    ducks = len(level.ducks)
    bar = progress or ProgressBar(options.ga.budget, enabled=False)
    t0 = time.perf_counter()
    with Evaluator(text, max_frame, options.taps, horizon, options.jobs, options.scheduler) as ev:
        bar.start("GA    ", options.ga.budget)
        ga = evolve(ev, space, options.ga, ducks, progress=bar)
        bar.finish()
        witness, best = ga.best, ga.best_outcome
        trimmed = None
        if best.won and options.trim_rollouts > 0:
            trimmed = trim(ev, witness, best, options.trim_rollouts, options.ga.population)
            witness, best = trimmed.best, trimmed.best_outcome
        solution = to_solution(witness, space)
        report = {
            "level": str(path), "name": level.name, "solved": False, "stars": 0, "ducks": ducks,
            "time_to_win": None, "fitness": round(best.fitness, 2), "best_outcome": asdict(best),
            "rollouts": ga.rollouts, "wins": ga.wins, "ga_hit_rate": round(ga.hit_rate, 4),
            "generations": len(ga.history), "history": [round(v, 2) for v in ga.history],
            "search_seconds": round(ga.seconds, 2),
            "rollouts_per_second": round(ga.rollouts / ga.seconds, 3) if ga.seconds > 0 else None,
            "seed": options.ga.seed, "budget": options.ga.budget, "population": options.ga.population,
            "horizon_seconds": round(horizon * FRAME, 3), "max_start_frame": max_frame,
            "early_start_frame": space.early_frames,
            "jobs": None if options.scheduler else options.jobs, "scheduler": options.scheduler,
            "dig_px": round(dig_length(witness), 1),
            "dig_px_untrimmed": round(trimmed.dig_before, 1) if trimmed else None,
            "trim_rollouts": trimmed.rollouts if trimmed else 0,
            "solution": solution,
        }
        if best.won:
            # The witness as `check` replays it: parsed into the level, run to the end, no early stop.
            game = replay_wins(text, solution)
            report["solved"] = game.status == "won"
            report["stars"] = game.stars
            report["time_to_win"] = round(game.time, 3) if report["solved"] else None
            if options.robustness_trials > 0 and report["solved"]:
                rate = robustness(ev, witness, space, options.robustness_trials, options.jitter_px,
                                  options.jitter_frames, options.ga.seed)
                report["robustness"] = {"success_rate": round(rate, 3), "trials": options.robustness_trials,
                                        "jitter_px": options.jitter_px, "jitter_frames": options.jitter_frames}
        if options.difficulty:
            bar.start("random", ga.rollouts)
            rnd = random_search(ev, space, ga.rollouts, options.ga.seed, progress=bar)
            bar.finish()
            report["difficulty"] = difficulty(ga.wins, ga.rollouts, rnd)
    report["wall_seconds"] = round(time.perf_counter() - t0, 2)
    return report


def difficulty(ga_wins: int, ga_rollouts: int, rnd) -> dict:
    """The difficulty entry of a report: random search's hit rate against the GA's."""
    ga_rate = ga_wins / ga_rollouts if ga_rollouts else 0.0
    return {
        "random_rollouts": rnd.rollouts, "random_wins": rnd.wins,
        "random_hit_rate": round(rnd.hit_rate, 4), "ga_hit_rate": round(ga_rate, 4),
        "ga_over_random": round(ga_rate / rnd.hit_rate, 2) if rnd.wins else None,
        # With no random win, the ratio is only bounded: random's rate is below 1/rollouts.
        "ga_over_random_at_least": round(ga_rate * rnd.rollouts, 2) if not rnd.wins and ga_wins else None,
    }


def _atomic_write_json(path: Path, data) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            json.dump(data, fh, indent=2, ensure_ascii=False)
            fh.write("\n")
        try:
            os.chmod(tmp, os.stat(path).st_mode & 0o777)
        except OSError:
            pass
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_solution(path, solution: list[dict]) -> Path:
    """Record ``solution`` as the level's solution: in its ``solution_file`` if it names one, else
    inline in the level file. Each file is replaced atomically (written beside it, then renamed),
    so a crash never leaves half a level. Returns the file written."""
    from liquidplay.level import load_level

    path = Path(path)
    load_level(path)  # the solution_file (if any) is checked to lie inside the level's folder
    with open(path, "rb") as fh:
        raw = json.loads(fh.read().decode("utf-8"))
    name = raw.get("solution_file")
    if name:
        target = path.parent / name
        try:
            with open(target, "rb") as fh:
                old = json.loads(fh.read().decode("utf-8"))
        except (OSError, ValueError):
            old = None
        data = dict(old, solution=solution) if isinstance(old, dict) else solution
        _atomic_write_json(target, data)
        return target
    raw["solution"] = solution
    _atomic_write_json(path, raw)
    return path


def format_report(r: dict) -> str:
    """The report as a few human lines."""
    lines = [f"{r['level']}: " + (f"solved, {r['stars']}/{r['ducks']} stars, wins at {r['time_to_win']:.1f} s"
                                  if r["solved"] else f"not solved (best: {r['best_outcome']['status']}, "
                                  f"goals {100 * r['best_outcome']['goal_fraction']:.0f}% full)")]
    rate = r["rollouts_per_second"]
    lines.append(f"  {r['rollouts']} rollouts in {r['search_seconds']:.1f} s"
                 f" ({rate:.2f}/s)" if rate else f"  {r['rollouts']} rollouts")
    if r["solved"]:
        lines.append(f"  dig: {r['dig_px']:.0f} px" + (f" (trimmed from {r['dig_px_untrimmed']:.0f} px in "
                                                      f"{r['trim_rollouts']} rollouts)" if r["trim_rollouts"] else ""))
    if "robustness" in r:
        rb = r["robustness"]
        lines.append(f"  robustness: {100 * rb['success_rate']:.0f}% of {rb['trials']} wins under "
                     f"±{rb['jitter_px']:g} px, ±{rb['jitter_frames']} frames")
    if "difficulty" in r:
        d = r["difficulty"]
        ratio = (f"{d['ga_over_random']:g}×" if d["ga_over_random"] is not None else
                 (f"≥ {d['ga_over_random_at_least']:g}×" if d["ga_over_random_at_least"] else "-"))
        lines.append(f"  difficulty: random search won {d['random_wins']} of {d['random_rollouts']} "
                     f"({100 * d['random_hit_rate']:.1f}%), GA {100 * d['ga_hit_rate']:.1f}%: GA ÷ random {ratio}")
    return "\n".join(lines)

