"""The solver on every shipped level, with its recorded solution removed: the table of
benchmarks/RESULTS.md (solved, stars, rollouts, wall time, robustness, random search's hit rate).

Run with liquidplay importable (two cores: keep --jobs at 2; the whole run takes a while):

    nice python benchmarks/solve_levels.py --budget 2000 --jobs 2 --out /tmp/solve.jsonl

Each level's report (``liquidplay solve --json``) is appended to ``--out`` as one JSON line as
soon as it is done, so a long run can be read while it goes on; the table is printed at the end
(or from an existing file with ``--table-only``).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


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
    from liquidplay.solve.report import difficulty, level_text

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
    p.add_argument("--out", default="solve_levels.jsonl")
    p.add_argument("--no-difficulty", action="store_true", help="skip the random-search baseline")
    p.add_argument("--random-from", metavar="JSONL",
                   help="only the baseline: random search on each level of this earlier run that the GA "
                   "solved, with the GA's rollout count; its difficulty is added to the records in --out")
    p.add_argument("--table-only", action="store_true")
    args = p.parse_args(argv)
    out = Path(args.out)
    if args.random_from:
        _random_baseline(Path(args.random_from), out, args.jobs, args.seed)
    elif not args.table_only:
        paths = args.levels or sorted(str(q) for q in default_levels_dir().glob("*.json"))
        options = SolveOptions(ga=GAConfig(population=args.population, budget=args.budget, seed=args.seed),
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
