"""Where a fluid frame's time goes, pass by pass, on each backend.

Run ``python benchmarks/fluid_passes.py [--solver pbf|sph|dfsph] [--backend numpy,numba]
[--particles N] [--frames N] [--set FIELD=VALUE ...]``: the speed bench's dam break (a column a × 2a in a 4a × 2.5a box,
``fluid_targets.dam_break_frame_ms``' scene), 5 frames to start the collapse, then the mean CPU
time (this thread's) per frame of each pass of the solver's pipeline
(``liquidplay.fluid.pipeline``) and of the backend's pair methods inside them, over the next
frames. Each pass is timed by wrapping it, which adds ~1 µs per call; the sum of the passes
falls short of the frame by the step's own work (spouts, behaviours, drains, contact report).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import fluid_targets as ft  # noqa: E402

from liquidplay.fluid import pipeline  # noqa: E402

PAIR_METHODS = ("pairs", "pbf_iteration", "xsph", "sph_accelerations")
"""The backend's pair passes, timed inside the pipeline passes that call them."""


def _timed(func, name: str, totals: dict):
    def run(*args, **kwargs):
        t0 = time.thread_time()
        try:
            return func(*args, **kwargs)
        finally:
            totals[name] += time.thread_time() - t0
    run.__name__ = getattr(func, "__name__", name)
    return run


def pass_times(solver: str, backend: str, n: int, frames: int) -> tuple[float, dict, int]:
    """Mean ms per frame of the whole step and of each pass (and pair method), and the count."""
    if backend == "numba":
        ft.dam_break_frame_ms(solver, "numba", 2000, warmup=2, frames=2)  # compile outside the timing
    a = ft.S * math.sqrt(n / 2)
    fluid = ft.make_fluid(solver, backend, (0.0, 0.0, 4 * a, 2.5 * a))
    fluid.add_box((0.0, 0.5 * a, a, 2.5 * a))
    for _ in range(5):
        fluid.step(ft.DT)
    totals: dict = defaultdict(float)
    original = pipeline.PIPELINES[solver]
    pipeline.PIPELINES[solver] = tuple(_timed(p, p.__name__, totals) for p in original)
    for name in PAIR_METHODS:
        setattr(fluid.backend, name, _timed(getattr(fluid.backend, name), f"  backend.{name}", totals))
    try:
        t0 = time.thread_time()
        for _ in range(frames):
            fluid.step(ft.DT)
        whole = time.thread_time() - t0
    finally:
        pipeline.PIPELINES[solver] = original
    return 1e3 * whole / frames, {k: 1e3 * v / frames for k, v in totals.items()}, fluid.count


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--solver", choices=sorted(pipeline.PIPELINES), default="pbf")
    parser.add_argument("--backend", default="numpy,numba", help="comma-separated: numpy, numba")
    parser.add_argument("--particles", type=int, default=10_000)
    parser.add_argument("--frames", type=int, default=20)
    parser.add_argument("--set", type=ft._override, action="append", default=[], metavar="FIELD=VALUE",
                        help="override a FluidDef field (repeatable), e.g. --set wall_density=true")
    args = parser.parse_args(argv)
    ft.OVERRIDES.update(dict(args.set))
    backends = args.backend.split(",")
    results = {b: pass_times(args.solver, b, args.particles, args.frames) for b in backends}
    names = list(dict.fromkeys(k for _, passes, _ in results.values() for k in passes))
    print(f"| {args.solver}, ms per frame | " + " | ".join(backends) + " |")
    print("|---|" + "---|" * len(backends))
    print("| whole frame | " + " | ".join(f"{results[b][0]:.2f}" for b in backends) + " |")
    for name in sorted(names, key=lambda k: -max(results[b][1].get(k, 0.0) for b in backends)):
        print(f"| {name} | " + " | ".join(f"{results[b][1].get(name, 0.0):.2f}" for b in backends) + " |")
    count = next(iter(results.values()))[2]
    print(f"\n{count} particles, frames 5–{5 + args.frames}, thread CPU time")
    return 0


if __name__ == "__main__":
    sys.exit(main())
