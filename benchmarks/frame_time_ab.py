"""Frame time of every shipped level in two checkouts, measured in alternation.

``python benchmarks/frame_time_ab.py BEFORE_DIR [AFTER_DIR] [--rounds 2] [--frames 180] [--levels 04 10]``

Each checkout's levels are played with their recorded solutions in a fresh process that imports
that checkout's code (``PYTHONPATH``): 60 frames of warm-up, then ``--frames`` timed frames of
``Game.step``. The runs alternate before/after for ``--rounds`` rounds, so a burst of load on a
shared machine hits both sides; the figure per level is the median over frames and rounds of the
stepping thread's CPU time (``time.thread_time``, which other processes on the core do not
inflate), with the wall time beside it. Prints one row per level with the ratio after/before.
``--levels`` keeps the levels whose file names start with one of the given prefixes, so that a
few levels can be timed over more rounds.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

_CHILD = r"""
import json, sys, time
from liquidplay.game import Game
from liquidplay.level import default_levels_dir, load_level

frames = int(sys.argv[1])
only = sys.argv[2:]
out = {}
for path in sorted(default_levels_dir().glob("*.json")):
    if only and not path.name.startswith(tuple(only)):
        continue
    level = load_level(path)
    game = Game(level, stop_when_done=False)
    todo = sorted(level.solution, key=lambda a: a.frame)
    k = 0
    cpu, wall = [], []
    for f in range(60 + frames):
        while k < len(todo) and todo[k].frame <= game.frame:
            a = todo[k]
            k += 1
            game.dig(a.points, a.radius) if hasattr(a, "points") else game.tap(a.position)
        t0, c0 = time.perf_counter(), time.thread_time()
        game.step()
        if f >= 60:
            wall.append((time.perf_counter() - t0) * 1e3)
            cpu.append((time.thread_time() - c0) * 1e3)
    out[path.name] = {"cpu": cpu, "wall": wall, "particles": game.scene.fluid.count}
print(json.dumps(out))
"""


def _run(tree: Path, frames: int, levels: list[str]) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    res = subprocess.run([sys.executable, "-c", _CHILD, str(frames), *levels], env=env, cwd=tree,
                         capture_output=True, text=True, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("before", type=Path)
    ap.add_argument("after", type=Path, nargs="?", default=Path(__file__).resolve().parent.parent)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--frames", type=int, default=180)
    ap.add_argument("--levels", nargs="*", default=[], help="level file name prefixes (default: all)")
    args = ap.parse_args()
    runs = {"before": [], "after": []}
    for _ in range(args.rounds):
        for side in ("before", "after"):
            runs[side].append(_run(getattr(args, side), args.frames, args.levels))
    print(f"{'level':28s} {'cpu ms before':>13s} {'after':>7s} {'ratio':>6s}   {'wall ms before':>14s} {'after':>7s}")
    ratios = []
    for name in sorted(runs["after"][0]):
        if name not in runs["before"][0]:
            cpu = statistics.median(v for r in runs["after"] for v in r[name]["cpu"])
            wall = statistics.median(v for r in runs["after"] for v in r[name]["wall"])
            print(f"{name:28s} {'(new)':>13s} {cpu:7.2f} {'':>6s}   {'':>14s} {wall:7.2f}")
            continue
        med = {side: {key: statistics.median(v for r in runs[side] for v in r[name][key])
                      for key in ("cpu", "wall")} for side in runs}
        ratio = med["after"]["cpu"] / med["before"]["cpu"]
        ratios.append(ratio)
        print(f"{name:28s} {med['before']['cpu']:13.2f} {med['after']['cpu']:7.2f} {ratio:6.2f}   "
              f"{med['before']['wall']:14.2f} {med['after']['wall']:7.2f}")
    if ratios:
        print(f"median ratio after/before (CPU): {statistics.median(ratios):.3f}; worst {max(ratios):.3f}")


if __name__ == "__main__":
    main()
