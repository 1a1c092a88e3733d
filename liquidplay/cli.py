"""The ``liquidplay`` command: ``bench``, ``check``, ``edit``, ``play``, ``render``, ``solve``.

Exit codes: 0 success, 1 a check failed, 2 usage or unreadable input, 130 interrupted (Ctrl-C),
141 stdout closed.
A closed output pipe (``liquidplay check | head -1``) ends the command quietly, as Unix tools do.
Long jobs (``check``, ``render``, ``bench``) report progress on stderr when stderr is a terminal
or with ``--progress``; ``--json`` output on stdout never carries it.
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
import threading

__all__ = ["main"]

BROKEN_PIPE = 141
"""Exit code when the reader of stdout went away: 128 + SIGPIPE, what a shell reports for a Unix
tool that a closed pipe stopped."""

BENCH_SUITES = ("fluid", "level", "play", "coupling", "behaviours", "flock", "terrain", "render", "solve")
"""The names of ``liquidplay.bench.SUITES``, for ``bench --help`` without importing the fluid."""

MAX_JOBS = 256
"""Largest ``--jobs``: more worker processes than this only exhaust the machine."""


class UsageError(Exception):
    """A bad argument value: printed as one line, exit code 2."""


def _progress_stream(args):
    """stderr when progress was asked for (``--progress``) or stderr is a terminal, else None."""
    if getattr(args, "progress", False) or (sys.stderr.isatty() and not getattr(args, "json", False)):
        return sys.stderr
    return None


def _finite(text: str) -> float:
    """argparse type: a finite number (``nan`` and ``inf`` are usage errors)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def _output_path(command: str, out: str) -> None:
    """Refuse an output whose folder is missing, or that is already something other than a
    regular file (writing into a FIFO would block until a reader comes)."""
    folder = os.path.dirname(os.path.abspath(out))
    if not os.path.isdir(folder):
        raise UsageError(f"liquidplay {command}: --out: no such folder: {folder}")
    if os.path.exists(out) and not os.path.isfile(out):
        raise UsageError(f"liquidplay {command}: --out: not a regular file: {out}")


def _cmd_bench(args) -> int:
    from liquidplay import bench

    if args.json:
        _output_path("bench", args.json)
    try:
        bench.run(args.suite or None, json_path=args.json, quick=args.quick, progress=_progress_stream(args))
    except KeyError as exc:
        print(f"liquidplay bench: {exc.args[0]}", file=sys.stderr)
        return 2
    return 0


def _cmd_check(args) -> int:
    from liquidplay import check

    if not 1 <= args.jobs <= MAX_JOBS:
        raise UsageError(f"liquidplay check: --jobs must be 1..{MAX_JOBS}, got {args.jobs}")
    if args.soak < 0:
        raise UsageError(f"liquidplay check: --soak must be >= 0 seconds, got {args.soak}")
    return check.main(args.paths, jobs=args.jobs, as_json=args.json, soak_seconds=args.soak,
                      scheduler=args.scheduler, quick=args.quick, progress=_progress_stream(args))


def _cmd_solve(args) -> int:
    from liquidplay.solve.command import run

    return run(args)


HEADLESS_DRIVERS = ("offscreen", "dummy")
"""SDL video drivers that draw into memory only: a window opened with them is never seen."""


def _video_driver() -> str:
    """The SDL video driver pygame picks here (``pygame.error`` when none works). SDL's own
    complaints while it probes (``XDG_RUNTIME_DIR is invalid``) are kept off the terminal: the
    caller reports the outcome in one line."""
    import pygame

    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError):  # no stderr to quieten (a windowed interpreter)
        saved = None
    try:
        if saved is not None:
            with open(os.devnull, "w") as devnull:
                os.dup2(devnull.fileno(), 2)
        pygame.display.init()
    finally:
        if saved is not None:
            os.dup2(saved, 2)
            os.close(saved)
    return pygame.display.get_driver()


def _require_display(command: str) -> None:
    """Refuse to open a window nobody can see. Without a display SDL falls back to a headless
    driver and the game would run invisibly until killed. A driver the user chose in
    ``SDL_VIDEODRIVER`` is taken as meant."""
    if os.environ.get("SDL_VIDEODRIVER"):
        return
    import pygame

    try:
        driver = _video_driver()
    except pygame.error as exc:
        driver, why = None, str(exc)
    if driver is None or driver in HEADLESS_DRIVERS:
        found = f"SDL found no display ({why})" if driver is None else \
            f"SDL found no display (only its {driver!r} driver, which shows nothing)"
        headless = ("--frames N runs N frames headless; " if command == "play" else "") + \
            "liquidplay render LEVEL --out x.png draws a level to a file"
        raise UsageError(f"liquidplay {command}: needs a window, but {found}: run it on a desktop "
                         f"(DISPLAY or WAYLAND_DISPLAY set); {headless}")


def _cmd_play(args) -> int:
    if args.frames is not None:
        # A fixed number of frames is the headless mode (CI, smoke tests): no window needed.
        os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    if args.frames is not None and args.frames < 0:
        raise UsageError(f"liquidplay play: --frames must be >= 0, got {args.frames}")
    if args.target is not None and not os.path.exists(args.target):
        raise UsageError(f"liquidplay play: no such file or folder: {args.target}")
    if args.frames is None:
        _require_display("play")
    from liquidplay import play

    return play.main(args.target, frames=args.frames)


def _cmd_edit(args) -> int:
    from liquidplay.level import LevelError, load_level

    if args.level is not None:
        if os.path.isdir(args.level):
            raise UsageError(f"liquidplay edit: {args.level} is a folder: expected a level file "
                             "(an existing one, or a new name to save to)")
        if os.path.exists(args.level):
            try:
                load_level(args.level)
            except LevelError as exc:
                raise UsageError(f"liquidplay edit: {exc} (the editor opens only a level that "
                                 "loads)") from None
        else:
            folder = os.path.dirname(os.path.abspath(args.level))
            if not os.path.isdir(folder):
                raise UsageError(f"liquidplay edit: no such folder: {folder} (a new level is saved "
                                 "there, so the folder must exist)")
    _require_display("edit")
    from liquidplay.editor import app

    return app.main(args.level)


def _parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must look like 960x640, got {text!r}") from None
    if not (16 <= w <= 8192 and 16 <= h <= 8192):
        raise argparse.ArgumentTypeError(f"size {text!r} out of range 16..8192")
    return (w, h)


def _cmd_render(args) -> int:
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    from liquidplay.level import LevelError
    from liquidplay.play import render_level

    if args.time is not None and not 0 <= args.time <= 3600:
        raise UsageError(f"liquidplay render: --time must be 0..3600 seconds, got {args.time}")
    if args.every < 1:
        raise UsageError("liquidplay render: --every must be at least 1")
    if not os.path.exists(args.level):
        raise UsageError(f"liquidplay render: no such file: {args.level}")
    _output_path("render", args.out)
    try:
        info = render_level(args.level, args.out, seconds=args.time, solution=args.solution,
                            size=args.size, every=args.every, hud=not args.no_hud,
                            progress=_progress_stream(args))
    except (LevelError, OSError, ValueError, ImportError) as exc:
        print(f"liquidplay render: {exc}", file=sys.stderr)
        return 2
    print(f"{info['path']}: {info['frames']} frames, {info['time']:.2f} s, {info['status']}, "
          f"{info['stars']} ducks")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="liquidplay",
        description="2D game physics on pymunk: particle fluid, boids, wind fields and "
        "Where's-My-Water-style levels.",
    )
    from liquidplay import __version__

    parser.add_argument("--version", action="version", version=f"liquidplay {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    bench = sub.add_parser("bench", help="time the fixed benchmark scenes on this machine")
    bench.add_argument("--suite", action="append", help="run only this suite (repeatable): " + ", ".join(BENCH_SUITES))
    bench.add_argument("--json", metavar="PATH", help="also write the results as JSON")
    bench.add_argument("--quick", action="store_true", help="fewer and smaller scenes")
    bench.add_argument("--progress", action="store_true", help="report each scene on stderr "
                       "(default: only when stderr is a terminal)")
    bench.set_defaults(func=_cmd_bench)

    check = sub.add_parser(
        "check", help="validate levels headlessly: schema, no-input run, solution replay, soak, determinism",
        description="Validate levels headlessly: schema and meaning, a run with no input (must not win), "
        "the recorded solution (must win), a soak past the win (finite values, no leaks, particle count "
        "conserved) and a determinism replay.",
        epilog="Table columns: 'margin' is the usable fluid left when the solution wins, as a fraction of "
        "what the goals need (0.5: half as much again to spare; a small margin means a fragile level); "
        "'particles' is the fluid present at the start; 'soak' the simulated seconds soaked; 'time' "
        "the wall time of the check.")
    check.add_argument("paths", nargs="*", help="level files or folders (default: the shipped levels)")
    check.add_argument("--json", action="store_true", help="print the report as JSON")
    check.add_argument("--jobs", type=int, default=1, help="check levels in N parallel processes")
    check.add_argument("--soak", type=_finite, default=60.0, metavar="SECONDS",
                       help="simulated seconds of the soak run (default 60)")
    check.add_argument("--scheduler", metavar="ADDRESS",
                       help="check on this Dask scheduler (tcp://host:8786); its workers must see the files")
    check.add_argument("--quick", action="store_true", help="for an edit-check loop: a 5 s no-input "
                       "run and the solution replay, no soak or determinism replay (CI keeps the full check)")
    check.add_argument("--progress", action="store_true", help="report each level's stage on stderr "
                       "(default: only when stderr is a terminal)")
    check.set_defaults(func=_cmd_check)

    play = sub.add_parser("play", help="play the levels in a window (pygame)")
    play.add_argument("target", nargs="?", help="a level file or a folder of levels "
                      "(default: the shipped levels, with a level select)")
    play.add_argument("--frames", type=int, metavar="N",
                      help="run N frames headless and exit (smoke test)")
    play.set_defaults(func=_cmd_play)

    edit = sub.add_parser("edit", help="edit a level in a window (pygame): terrain, elements, "
                          "play-test, solution, atomic save")
    edit.add_argument("level", nargs="?", help="the level file (created on save if it does not exist)")
    edit.set_defaults(func=_cmd_edit)

    render = sub.add_parser("render", help="render a level headless to PNG or animated GIF")
    render.add_argument("level", help="the level file")
    render.add_argument("--out", required=True, help="output file, .png or .gif")
    render.add_argument("--time", type=_finite, metavar="SECONDS",
                        help="simulated time to render (default: the solution's win + 1 s with "
                        "--solution, else 0 for PNG and 5 s for GIF)")
    render.add_argument("--solution", action="store_true", help="play the recorded solution")
    render.add_argument("--size", type=_parse_size, metavar="WxH", help="image size in pixels")
    render.add_argument("--every", type=int, default=3, metavar="N",
                        help="GIF: keep every N-th frame (default 3: 20 fps)")
    render.add_argument("--no-hud", action="store_true", help="leave out the HUD")
    render.add_argument("--progress", action="store_true", help="report frames on stderr "
                        "(default: only when stderr is a terminal)")
    render.set_defaults(func=_cmd_render)

    solve = sub.add_parser("solve", help="search for winning player actions with a genetic algorithm; "
                           "report robustness and difficulty")
    solve.add_argument("level", help="the level file")
    solve.add_argument("--budget", type=int, default=2000, help="most rollouts of the GA (default 2000)")
    solve.add_argument("--population", type=int, default=24, help="individuals per generation (default 24)")
    solve.add_argument("--generations", type=int, default=100, help="most generations (default 100)")
    solve.add_argument("--seed", type=int, default=0, help="random seed: the same seed, the same result")
    solve.add_argument("--seconds", type=float, metavar="S",
                       help="simulated seconds per rollout (default 1.5 × par time, within the time limit)")
    solve.add_argument("--jobs", type=int, help="worker processes (default: the number of cores)")
    solve.add_argument("--scheduler", metavar="ADDRESS",
                       help="evaluate on this Dask scheduler (tcp://host:8786) instead of local processes")
    solve.add_argument("--taps", action=argparse.BooleanOptionalAction, default=None,
                       help="--taps requires tappable elements, --no-taps digs only (default: taps if the level has any)")
    solve.add_argument("--max-actions", type=int, default=6, help="most actions in a solution (default 6)")
    solve.add_argument("--max-frame", type=int, metavar="F",
                       help="latest start frame of an action (default: two thirds of the rollout horizon)")
    solve.add_argument("--robustness", type=int, default=20, metavar="TRIALS",
                       help="jittered replays of the witness (default 20, 0 = skip)")
    solve.add_argument("--jitter", type=float, default=5.0, metavar="PX", help="point jitter, ± px (default 5)")
    solve.add_argument("--jitter-frames", type=int, default=5, metavar="K", help="timing jitter, ± frames (default 5)")
    solve.add_argument("--trim", type=int, default=48, metavar="ROLLOUTS",
                       help="most rollouts spent shortening a winning witness (default 48, 0 = keep it as found)")
    solve.add_argument("--no-difficulty", action="store_true",
                       help="skip the random-search baseline (it costs as many rollouts as the GA)")
    solve.add_argument("--json", action="store_true", help="print the report as JSON")
    solve.add_argument("--out", metavar="PATH", help="also write the JSON report to PATH")
    solve.add_argument("--write-solution", action="store_true",
                       help="record the witness in the level (or its solution_file) when solved")
    solve.add_argument("--quiet", action="store_true", help="no progress bar")
    solve.set_defaults(func=_cmd_solve)
    return parser


def main(argv: list[str] | None = None) -> int:
    # pygame prints a banner on stdout when imported: it would land in front of render's summary
    # and any output a script reads.
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except UsageError as exc:
        print(exc, file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"liquidplay {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        _quiet_broken_pipe()
        return BROKEN_PIPE


def _quiet_broken_pipe() -> None:
    """The reader of stdout went away (``| head``): point stdout at /dev/null so that the
    interpreter's final flush does not print a second BrokenPipeError."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


_PYMUNK_DIR = os.sep + "pymunk" + os.sep


def _interrupt(signum, frame) -> None:
    """SIGINT handler: KeyboardInterrupt, except inside pymunk's Python code. pymunk's queries
    call back into Python through cffi, and cffi prints an exception raised in a callback and
    swallows it: a Ctrl-C landing there would print a traceback and be lost (``check`` carried on
    with the level). There the signal is sent again a moment later, outside the callback."""
    while frame is not None:
        if _PYMUNK_DIR in frame.f_code.co_filename:
            retry = threading.Timer(0.02, os.kill, (os.getpid(), signal.SIGINT))
            retry.daemon = True
            retry.start()
            return
        frame = frame.f_back
    raise KeyboardInterrupt


def run() -> None:
    """The console script and ``python -m liquidplay``: ``main`` with Ctrl-C and a closed pipe
    handled even while modules are still importing."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, _interrupt)
    try:
        code = main()
    except KeyboardInterrupt:
        print("liquidplay: interrupted", file=sys.stderr)
        code = 130
    except BrokenPipeError:
        _quiet_broken_pipe()
        code = BROKEN_PIPE
    if code == 130:
        # Interrupted: skip the interpreter's teardown (finalising numba and pygame took up to
        # half a second on a busy machine); nothing is left to write but the streams.
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):
                pass
        os._exit(130)
    sys.exit(code)


if __name__ == "__main__":
    run()
