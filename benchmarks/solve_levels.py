"""The solver on every shipped level, with its recorded solution removed: the table of
benchmarks/RESULTS.md (solved, stars, rollouts, wall time, robustness, random search's hit rate).

Run with liquidplay importable (two cores: keep --jobs at 2; the whole run takes a while):

    nice python benchmarks/solve_levels.py --budget 2000 --jobs 2 --out /tmp/solve.jsonl

Each level's report (``liquidplay solve --json``) is appended to ``--out`` as one JSON line as
soon as it is done, so a long run can be read while it goes on; the table is printed at the end
(or from an existing file with ``--table-only``). The GA stops at its first win with every star.

``--compare BUDGET`` instead runs, on each level, the GA for exactly BUDGET rollouts (not stopping
at a perfect win) and random search — the plain uniform sampler over the same genome space —
for the same BUDGET, and prints their win counts (the GA ÷ random table).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from liquidplay.solve.report import level_text


def table(reports: list[dict]) -> str:
    rows = ["| level | solved | stars | rollouts | wall s | rollouts/s | robustness | random hits | GA ÷ random |",
            "|---|---|---|---|---|---|---|---|---|"]
    for r in reports:
        rb = r.get("robustness")
        d = r.get("difficulty") or {}
        ratio = d.get("ga_over_random")
        ratio_text = (f"{ratio:g}" if ratio is not None else
                      (f"≥ {d['ga_over_random_at_least']:g}" if d.get("ga_over_random_at_least") else "-"))
        rows.append(
            f"| {Path(r['level']).stem} | {'yes' if r['solved'] else 'no'} | {r['stars']}/{r['ducks']} | "
            f"{r['rollouts']} | {r['wall_seconds']:.0f} | {r['rollouts_per_second'] or 0:.2f} | "
            + (f"{100 * rb['success_rate']:.0f}% (±{rb['jitter_px']:g} px, ±{rb['jitter_frames']} f, "
               f"{rb['trials']} trials)" if rb else "-")
            + f" | {d.get('random_wins', '-')}/{d.get('random_rollouts', '-')} | {ratio_text} |")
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
            space = SearchSpace.from_level(level, r["max_start_frame"])
            with Evaluator(text, r["max_start_frame"], None, horizon, jobs) as ev:
                rnd = random_search(ev, space, r["rollouts"], seed)
            r["difficulty"] = difficulty(r["wins"], r["rollouts"], rnd)
            print(f"{Path(r['level']).stem}: random {rnd.wins}/{rnd.rollouts}, GA {r['wins']}/{r['rollouts']}",
                  flush=True)
        with open(out, "a", encoding="utf-8") as fh:
            fh.write(json.dumps(r) + "\n")


def compare(paths, budget: int, population: int, jobs: int, seed: int, out: Path) -> None:
    """GA and random search, ``budget`` rollouts each, on each level; one JSON line per level."""
    from liquidplay.solve import Evaluator, GAConfig, SearchSpace, evolve, random_search
    from liquidplay.solve.report import _horizon_frames

    for path in paths:
        level, _, text = level_text(path)
        horizon = _horizon_frames(level, None)
        space = SearchSpace.from_level(level, horizon // 6)
        with Evaluator(text, space.max_frame, None, horizon, jobs) as ev:
            ga = evolve(ev, space, GAConfig(population=population, budget=budget, seed=seed,
                                            stop_when_perfect=False), ducks=len(level.ducks))
            rnd = random_search(ev, space, budget, seed)
        row = {"level": str(path), "budget": budget, "ga_rollouts": ga.rollouts, "ga_wins": ga.wins,
               "ga_seconds": round(ga.seconds, 1), "random_rollouts": rnd.rollouts, "random_wins": rnd.wins,
               "random_seconds": round(rnd.seconds, 1), "ga_best": round(ga.best_outcome.fitness, 1),
               "random_best": round(rnd.best_outcome.fitness, 1)}
        with open(out, "a", encoding="utf-8") as fh:
            fh.write(json.dumps(row) + "\n")
        print(json.dumps(row), flush=True)


def compare_table(rows: list[dict]) -> str:
    lines = ["| level | rollouts each | GA wins | random wins | GA ÷ random |", "|---|---|---|---|---|"]
    for r in rows:
        ga, rnd = r["ga_wins"] / r["ga_rollouts"], r["random_wins"] / r["random_rollouts"]
        ratio = (f"{ga / rnd:.1f}" if r["random_wins"] else
                 (f"≥ {ga * r['random_rollouts']:.0f} (random never won)" if r["ga_wins"] else "-"))
        lines.append(f"| {Path(r['level']).stem} | {r['budget']} | {r['ga_wins']} | {r['random_wins']} | {ratio} |")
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
    p.add_argument("--max-seconds", type=float, help="stop each level's GA after this wall time (s)")
    p.add_argument("--out", default="solve_levels.jsonl")
    p.add_argument("--no-difficulty", action="store_true", help="skip the random-search baseline")
    p.add_argument("--random-from", metavar="JSONL",
                   help="only the baseline: random search on each level of this earlier run that the GA "
                   "solved, with the GA's rollout count; its difficulty is added to the records in --out")
    p.add_argument("--table-only", action="store_true")
    p.add_argument("--compare", type=int, metavar="BUDGET",
                   help="GA and random search with BUDGET rollouts each (see the module docstring)")
    args = p.parse_args(argv)
    out = Path(args.out)
    paths = args.levels or sorted(str(q) for q in default_levels_dir().glob("*.json"))
    if args.compare:
        if not args.table_only:
            compare(paths, args.compare, args.population, args.jobs, args.seed, out)
        print(compare_table([json.loads(x) for x in out.read_text(encoding="utf-8").splitlines() if x.strip()]))
        return 0
    if args.random_from:
        _random_baseline(Path(args.random_from), out, args.jobs, args.seed)
    elif not args.table_only:
        options = SolveOptions(ga=GAConfig(population=args.population, budget=args.budget, seed=args.seed,
                                           max_seconds=args.max_seconds),
                               jobs=args.jobs, robustness_trials=args.robustness,
                               difficulty=not args.no_difficulty)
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
