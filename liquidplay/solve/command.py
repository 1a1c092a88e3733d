"""The ``solve`` subcommand (its arguments are in ``liquidplay.cli``): argument checks, the run,
the report, ``--write-solution``."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

__all__ = ["run"]


def _usage_error(args) -> str:
    """The first problem with the arguments, or ''."""
    checks = [
        (args.population >= 2, f"--population must be at least 2, got {args.population}"),
        (args.generations >= 1, f"--generations must be at least 1, got {args.generations}"),
        (args.budget >= 1, f"--budget must be at least 1, got {args.budget}"),
        (args.seed >= 0, f"--seed must be >= 0, got {args.seed}"),
        (args.seconds is None or (math.isfinite(args.seconds) and args.seconds > 0),
         f"--seconds must be a finite number > 0, got {args.seconds}"),
        (args.jobs is None or args.jobs >= 1, f"--jobs must be at least 1, got {args.jobs}"),
        (1 <= args.max_actions <= 16, f"--max-actions must be 1-16, got {args.max_actions}"),
        (args.max_frame is None or args.max_frame >= 0, f"--max-frame must be >= 0, got {args.max_frame}"),
        (args.robustness >= 0, f"--robustness must be >= 0, got {args.robustness}"),
        (args.trim >= 0, f"--trim must be >= 0, got {args.trim}"),
        (math.isfinite(args.jitter) and args.jitter >= 0, f"--jitter must be a finite number >= 0, got {args.jitter}"),
        (args.jitter_frames >= 0, f"--jitter-frames must be >= 0, got {args.jitter_frames}"),
        (args.scheduler is None or args.jobs is None, "--jobs and --scheduler exclude each other"),
    ]
    for ok, message in checks:
        if not ok:
            return message
    if args.out and not Path(args.out).parent.is_dir():
        return f"--out: no such folder: {str(Path(args.out).parent)!r}"
    return ""


def run(args) -> int:
    """Run ``solve``; returns the exit code: 0 solved, 1 not solved, 2 usage or unreadable input."""
    from liquidplay.level import LevelError
    from liquidplay.executors import SchedulerError, default_jobs
    from liquidplay.solve.report import ProgressBar, SolveOptions, format_report, solve_level, write_solution
    from liquidplay.solve.search import GAConfig

    problem = _usage_error(args)
    if problem:
        print(f"liquidplay solve: {problem}", file=sys.stderr)
        return 2
    options = SolveOptions(
        ga=GAConfig(population=args.population, generations=args.generations, budget=args.budget,
                    seed=args.seed, tournament=min(3, args.population), elite=min(2, args.population - 1)),
        seconds=args.seconds, max_frame=args.max_frame, taps=args.taps, max_actions=args.max_actions,
        jobs=args.jobs or default_jobs(), scheduler=args.scheduler,
        robustness_trials=args.robustness, jitter_px=args.jitter, jitter_frames=args.jitter_frames,
        difficulty=not args.no_difficulty, trim_rollouts=args.trim)
    bar = ProgressBar(args.budget, enabled=False if args.quiet else None)
    try:
        report = solve_level(args.level, options, bar)
    except (LevelError, ValueError, SchedulerError, OSError) as exc:
        bar.finish()
        print(f"liquidplay solve: {exc}", file=sys.stderr)
        return 2
    if args.write_solution and report["solved"]:
        try:
            report["written_to"] = str(write_solution(args.level, report["solution"]))
        except (LevelError, OSError) as exc:
            print(f"liquidplay solve: cannot write the solution: {exc}", file=sys.stderr)
            return 2
    text = json.dumps(report, indent=2)
    print(text if args.json else format_report(report))
    if args.write_solution and not report["solved"]:
        print("liquidplay solve: not solved, nothing written", file=sys.stderr)
    if args.out:
        try:
            with open(args.out, "w", encoding="utf-8") as fh:
                fh.write(text + "\n")
        except OSError as exc:
            print(f"liquidplay solve: cannot write {args.out}: {exc}", file=sys.stderr)
            return 2
    return 0 if report["solved"] else 1
