"""The solver on every shipped level, with its recorded solution removed: the table of
benchmarks/RESULTS.md (solved, stars, rollouts, wall time, robustness, random search's hit rate).

Run with liquidplay importable (two cores: keep --jobs at 2; the whole run takes a while):

    nice python benchmarks/solve_levels.py --budget 2000 --jobs 2 --out /tmp/solve.jsonl

Each level's report (``liquidplay solve --json``: the GA, then trimming the witness, its replay,
robustness and, unless ``--no-difficulty``, random search with the GA's rollout count) is appended to ``--out`` as one JSON line as
soon as it is done, so a long run can be read while it goes on; the table is printed at the end
(or from an existing file with ``--table-only``). The GA stops at its first win with every star.

``--compare BUDGET`` instead runs, on each level, the GA for exactly BUDGET rollouts (not stopping
at a perfect win) and random search — the plain uniform sampler over the same genome space —
for the same BUDGET (``--searches`` picks one or both; each run is one JSON line, so the two can
run at different times), and prints their win counts with 95 % intervals (the GA ÷ random table).
The hit rate is the share of rollouts that win; "after batch 1" leaves out the GA's first
generation, which is mostly planned routes, so it shows what the evolution itself adds.

``--recorded TRIALS`` instead replays each level's recorded solution and TRIALS copies of it
jittered as ``liquidplay solve --robustness`` jitters its witness (every dig point ±5 px, every
action ±5 frames; ``--seed`` picks the copies) and prints how many win and at which frames:
the robustness of the solution a level ships with.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from liquidplay.solve.report import level_text


def table(reports: list[dict]) -> str:
    rows = ["| level | solved | stars | rollouts | wall s | rollouts/s | robustness | dig px (found → trimmed, "
            "trim rollouts) | random hits | GA ÷ random |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for r in reports:
        rb = r.get("robustness")
        d = r.get("difficulty") or {}
        ratio = d.get("ga_over_random")
        ratio_text = (f"{ratio:g}" if ratio is not None else
                      (f"≥ {d['ga_over_random_at_least']:g}" if d.get("ga_over_random_at_least") else "-"))
        dig = (f"{r['dig_px_untrimmed']:.0f} → {r['dig_px']:.0f} ({r['trim_rollouts']})"
               if r.get("dig_px_untrimmed") is not None else "-")
        rows.append(
            f"| {Path(r['level']).stem} | {'yes' if r['solved'] else 'no'} | {r['stars']}/{r['ducks']} | "
            f"{r['rollouts']} | {r['wall_seconds']:.0f} | {r['rollouts_per_second'] or 0:.2f} | "
            + (f"{100 * rb['success_rate']:.0f}% (±{rb['jitter_px']:g} px, ±{rb['jitter_frames']} f, "
               f"{rb['trials']} trials)" if rb else "-")
            + f" | {dig} | {d.get('random_wins', '-')}/{d.get('random_rollouts', '-')} | {ratio_text} |")
    solved = sum(r["solved"] for r in reports)
    perfect = sum(r["solved"] and r["stars"] == r["ducks"] for r in reports)
    rows.append(f"\n{solved} of {len(reports)} solved, {perfect} with every star; "
                f"{sum(r['rollouts'] for r in reports)} GA rollouts in all.")
    return "\n".join(rows)


def _random_baseline(source: Path, out: Path, jobs: int, seed: int) -> None:
    """Random search with each solved level's GA rollout count, added to its record."""
    from liquidplay.solve import Evaluator, SearchSpace, random_search
    from liquidplay.solve.report import difficulty

    for line in source.read_text(encoding="utf-8").splitlines():
        r = json.loads(line)
        if r["solved"] and "difficulty" not in r:
            level, _, text = level_text(r["level"])
            horizon = int(round(r["horizon_seconds"] * 60))
            space = SearchSpace.from_level(level, r["max_start_frame"], early_frames=r.get("early_start_frame"))
            with Evaluator(text, r["max_start_frame"], None, horizon, jobs) as ev:
                rnd = random_search(ev, space, r["rollouts"], seed)
            r["difficulty"] = difficulty(r["wins"], r["rollouts"], rnd)
            print(f"{Path(r['level']).stem}: random {rnd.wins}/{rnd.rollouts}, GA {r['wins']}/{r['rollouts']}",
                  flush=True)
        with open(out, "a", encoding="utf-8") as fh:
            fh.write(json.dumps(r) + "\n")


def _commit() -> str:
    import subprocess

    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              cwd=Path(__file__).parent, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "?"


def compare(paths, budget: int, population: int, jobs: int, seed: int, out: Path, searches) -> None:
    """``budget`` rollouts of each search in ``searches`` ("ga": the GA, not stopping at a perfect
    win; "random": random search) on each level; one JSON line per level and search."""
    from liquidplay.solve import Evaluator, GAConfig, SearchSpace, evolve, random_search
    from liquidplay.solve.genome import dig_length, start_frames
    from liquidplay.solve.report import _horizon_frames

    for path in paths:
        level, _, text = level_text(path)
        horizon = _horizon_frames(level, None)
        latest, early = start_frames(horizon)  # the defaults of `liquidplay solve`
        space = SearchSpace.from_level(level, latest, early_frames=early)
        for search in searches:
            with Evaluator(text, space.max_frame, None, horizon, jobs) as ev:
                if search == "ga":
                    result = evolve(ev, space, GAConfig(population=population, budget=budget, seed=seed,
                                                        stop_when_perfect=False), ducks=len(level.ducks))
                else:
                    result = random_search(ev, space, budget, seed, batch=population)
            row = {"level": str(path), "search": search, "budget": budget, "seed": seed, "commit": _commit(),
                   "max_start_frame": space.max_frame, "early_start_frame": space.early_frames,
                   "rollouts": result.rollouts, "wins": result.wins,
                   "first_batch_rollouts": result.batch_rollouts[0], "first_batch_wins": result.batch_wins[0],
                   "batch_wins": result.batch_wins, "seconds": round(result.seconds, 1),
                   "best_fitness": round(result.best_outcome.fitness, 1), "best_won": result.best_outcome.won,
                   "best_stars": result.best_outcome.stars, "best_dig_px": round(dig_length(result.best))}
            with open(out, "a", encoding="utf-8") as fh:
                fh.write(json.dumps(row) + "\n")
            print(json.dumps(row), flush=True)


def recorded(paths, trials: int, jobs: int, seed: int) -> None:
    """The recorded solution of each level and ``trials`` jittered copies of it (module docstring),
    replayed to the solver's horizon; one line per level."""
    import numpy as np

    from liquidplay.solve import Evaluator, SearchSpace
    from liquidplay.solve.genome import DigGene, TapGene, start_frames
    from liquidplay.solve.report import _horizon_frames
    from liquidplay.solve.search import jitter

    for path in paths:
        level, _, text = level_text(path)
        horizon = _horizon_frames(level, None)
        latest, early = start_frames(horizon)
        space = SearchSpace.from_level(level, latest, early_frames=early)
        taps = np.array(space.taps, dtype=float).reshape(-1, 2)
        # A recorded tap becomes a tap on the nearest tappable element (a tap hits within 30 px).
        genome = tuple(DigGene(a.frame, a.radius, tuple(map(tuple, a.points))) if hasattr(a, "points")
                       else TapGene(a.frame, int(np.argmin(np.hypot(*(taps - a.position).T))))
                       for a in level.solution)
        rng = np.random.default_rng([seed, 2])
        copies = [genome] + [jitter(rng, genome, space, 5.0, 5) for _ in range(trials)]
        with Evaluator(text, latest, None, horizon, jobs) as ev:
            out = ev.map(copies)
        wins = [o.frames for o in out[1:] if o.won]
        lost = [round(o.goal_fraction, 2) for o in out[1:] if not o.won]
        print(f"{Path(path).stem}: recorded {'won' if out[0].won else out[0].status} at frame {out[0].frames}; "
              f"jittered {len(wins)}/{trials} win (±5 px, ±5 f, seed {seed}), frames {min(wins, default='-')}–"
              f"{max(wins, default='-')}; the losses' goal fractions {lost}", flush=True)


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of a hit rate k / n."""
    if n == 0:
        return 0.0, 1.0
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def ratio_interval(a: int, n1: int, c: int, n2: int, z: float = 1.96) -> tuple[float, float]:
    """95 % interval of the ratio of two hit rates (a / n1) ÷ (c / n2): Katz's log method, with
    0.5 added to each count when one is 0 (the interval then stays finite)."""
    if a == 0 or c == 0:
        a, c, n1, n2 = a + 0.5, c + 0.5, n1 + 0.5, n2 + 0.5
    r = (a / n1) / (c / n2)
    se = math.sqrt(1 / a - 1 / n1 + 1 / c - 1 / n2)
    return r * math.exp(-z * se), r * math.exp(z * se)


def compare_table(rows: list[dict]) -> str:
    """GA against random search, paired by level, budget and seed (the latest row of each)."""
    runs = {(r["level"], r["budget"], r["seed"], r["search"]): r for r in rows}
    lines = ["| level | rollouts each | GA wins (95 % CI of rate) | GA wins after batch 1 | "
             "random wins (95 % CI) | GA ÷ random (95 % CI) |", "|---|---|---|---|---|---|"]
    for (level, budget, seed, search), ga in runs.items():
        rnd = runs.get((level, budget, seed, "random"))
        if search != "ga" or rnd is None:
            continue
        (g_lo, g_hi), (r_lo, r_hi) = wilson(ga["wins"], ga["rollouts"]), wilson(rnd["wins"], rnd["rollouts"])
        lo, hi = ratio_interval(ga["wins"], ga["rollouts"], rnd["wins"], rnd["rollouts"])
        if rnd["wins"] and ga["wins"]:
            ratio = f"{(ga['wins'] / ga['rollouts']) / (rnd['wins'] / rnd['rollouts']):.1f} ({lo:.1f}-{hi:.1f})"
        else:
            ratio = f"random never won (≥ {lo:.1f})" if ga["wins"] else "-"
        later = ga["rollouts"] - ga["first_batch_rollouts"]
        lines.append(
            f"| {Path(level).stem} | {budget} | {ga['wins']}/{ga['rollouts']} ({100 * g_lo:.0f}-{100 * g_hi:.0f} %) | "
            f"{ga['wins'] - ga['first_batch_wins']}/{later} | "
            f"{rnd['wins']}/{rnd['rollouts']} ({100 * r_lo:.0f}-{100 * r_hi:.0f} %) | {ratio} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    from liquidplay.level import default_levels_dir
    from liquidplay.solve import GAConfig, SolveOptions, solve_level

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("levels", nargs="*", help="level files (default: every shipped level)")
    p.add_argument("--budget", type=int, default=2000)
    p.add_argument("--population", type=int, default=24)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--robustness", type=int, default=20)
    p.add_argument("--trim", type=int, default=48, help="most rollouts shortening each witness")
    p.add_argument("--max-seconds", type=float, help="stop each level's GA after this wall time (s)")
    p.add_argument("--out", default="solve_levels.jsonl")
    p.add_argument("--no-difficulty", action="store_true", help="skip the random-search baseline")
    p.add_argument("--random-from", metavar="JSONL",
                   help="only the baseline: random search on each level of this earlier run that the GA "
                   "solved, with the GA's rollout count; its difficulty is added to the records in --out")
    p.add_argument("--table-only", action="store_true")
    p.add_argument("--compare", type=int, metavar="BUDGET",
                   help="GA and random search with BUDGET rollouts each (see the module docstring)")
    p.add_argument("--searches", default="ga,random",
                   help="with --compare: which searches to run, comma-separated (ga, random)")
    p.add_argument("--recorded", type=int, metavar="TRIALS",
                   help="replay each level's recorded solution and TRIALS jittered copies (module docstring)")
    args = p.parse_args(argv)
    out = Path(args.out)
    paths = args.levels or sorted(str(q) for q in default_levels_dir().glob("*.json"))
    if args.recorded:
        recorded(paths, args.recorded, args.jobs, args.seed)
        return 0
    if args.compare:
        if not args.table_only:
            compare(paths, args.compare, args.population, args.jobs, args.seed, out, args.searches.split(","))
        print(compare_table([json.loads(x) for x in out.read_text(encoding="utf-8").splitlines() if x.strip()]))
        return 0
    if args.random_from:
        _random_baseline(Path(args.random_from), out, args.jobs, args.seed)
    elif not args.table_only:
        options = SolveOptions(ga=GAConfig(population=args.population, budget=args.budget, seed=args.seed,
                                           max_seconds=args.max_seconds),
                               jobs=args.jobs, robustness_trials=args.robustness,
                               difficulty=not args.no_difficulty, trim_rollouts=args.trim)
        for path in paths:
            report = solve_level(path, options)
            with open(out, "a", encoding="utf-8") as fh:
                fh.write(json.dumps(report) + "\n")
            print(f"{Path(path).stem}: solved={report['solved']} stars={report['stars']} "
                  f"rollouts={report['rollouts']} wall={report['wall_seconds']} s", flush=True)
    reports = [json.loads(line) for line in out.read_text(encoding="utf-8").splitlines() if line.strip()]
    print(table(reports))
    return 0


if __name__ == "__main__":
    sys.exit(main())
