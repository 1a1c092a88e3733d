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
