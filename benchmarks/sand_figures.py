"""The sand figures of ``tests/test_fluid_sand.py`` at more seeds and friction coefficients.

Run ``python benchmarks/sand_figures.py [--backend numba|numpy] [--seeds N] [--mu 0.1,0.3,...]``.
It pours the test's heap (300 grains, 150 px onto a floor of friction 0.5) for each μ and seed and
prints its height and angle of repose (the test's fit: a line through the surface between 20 %
and 80 % of the height on each side, the two sides' mean), then the dam-break fronts
Z = front / a at T = 2 of water and sand, and the grains outside a closed box and a box with a
hole. Numbers, never assertions (the test asserts the issue's bounds at two μ and two seeds).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from liquidplay.fluid import FluidKind  # noqa: E402
from tests.test_fluid_sand import FLOOR, SPACING, boxed_sand, dam_break_front, heap_angle, poured_heap, sand  # noqa: E402


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--backend", default="numba", choices=("numba", "numpy"))
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--mu", default="0.1,0.2,0.3,0.35,0.4,0.5,0.8,1.0,2.0")
    args = parser.parse_args(argv)
    print(f"angle of repose, {args.backend}, seeds 0..{args.seeds - 1}")
    print("| μ | height px (each seed) | angle ° (each seed) | mean angle ° |")
    print("|---|---|---|---|")
    for mu in (float(m) for m in args.mu.split(",")):
        runs = [heap_angle(poured_heap(mu, args.backend, seed).positions, FLOOR - 0.5 * SPACING)
                for seed in range(args.seeds)]
        heights = ", ".join(f"{h:.0f}" for h, _ in runs)
        angles = ", ".join(f"{a:.1f}" for _, a in runs)
        print(f"| {mu:g} | {heights} | {angles} | {np.mean([a for _, a in runs]):.1f} |", flush=True)
    water = dam_break_front(FluidKind(), args.backend)
    for mu in (0.5, 1.0):
        grains = dam_break_front(sand(mu), args.backend)
        print(f"dam break at T = 2: water Z = {water:.3f}, sand (μ {mu:g}) Z = {grains:.3f}: "
              f"{100 * (1 - grains / water):.0f} % behind")
    for gap in (False, True):
        outside, count = boxed_sand(gap, args.backend)
        print(f"box {'with a 30 px hole' if gap else 'closed'}: {outside} of {count} grains outside after 2 s")


if __name__ == "__main__":
    main()
