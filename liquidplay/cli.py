"""The ``liquidplay`` command: ``bench``, ``check``, ``render``, ``play``.

Exit codes: 0 success, 1 a check failed, 2 usage or unreadable input.
"""

from __future__ import annotations

import argparse
import sys

__all__ = ["main"]


def _cmd_bench(args) -> int:
    from liquidplay import bench

    try:
        bench.run(args.suite or None, json_path=args.json, quick=args.quick)
    except KeyError as exc:
        print(f"liquidplay bench: {exc.args[0]}", file=sys.stderr)
        return 2
    return 0


def _cmd_check(args) -> int:
    from liquidplay import check

    if args.jobs < 1:
        print("liquidplay check: --jobs must be at least 1", file=sys.stderr)
        return 2
    return check.main(args.paths, jobs=args.jobs, as_json=args.json, soak_seconds=args.soak)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="liquidplay",
        description="2D game physics on pymunk: particle fluid, boids, wind fields and "
        "Where's-My-Water-style levels.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    bench = sub.add_parser("bench", help="time the fixed benchmark scenes on this machine")
    bench.add_argument("--suite", action="append", help="run only this suite (repeatable)")
    bench.add_argument("--json", metavar="PATH", help="also write the results as JSON")
    bench.add_argument("--quick", action="store_true", help="fewer and smaller scenes")
    bench.set_defaults(func=_cmd_bench)

    check = sub.add_parser("check", help="validate levels headlessly: schema, no-input run, "
                           "solution replay, soak, determinism")
    check.add_argument("paths", nargs="*", help="level files or folders (default: the shipped levels)")
    check.add_argument("--json", action="store_true", help="print the report as JSON")
    check.add_argument("--jobs", type=int, default=1, help="check levels in N parallel processes")
    check.add_argument("--soak", type=float, default=60.0, metavar="SECONDS",
                       help="simulated seconds of the soak run (default 60)")
    check.set_defaults(func=_cmd_check)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
