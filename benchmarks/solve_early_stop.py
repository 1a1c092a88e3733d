"""The settled stop of solver rollouts, measured: the same genomes rolled out with it and
without it (only the 2 s stall), on each level given; prints frames simulated, how many stopped
as settled, and whether every outcome (status and fitness) is the same both ways.

    nice python benchmarks/solve_early_stop.py 4 01_first_dig 12_finale 07_switches_and_gates

Each level gets 2 × N genomes (seed 7): N planned along routes, N from the uniform sampler.
Frames, not seconds, are the figure: they do not depend on the machine's load.
"""

from __future__ import annotations

import sys


def main(argv=None) -> int:
    import numpy as np

    import liquidplay.solve.fitness as fitness
    from liquidplay.level import default_levels_dir
    from liquidplay.solve.genome import SearchSpace, dig_length, planned_genome, random_genome, to_actions
    from liquidplay.solve.report import _horizon_frames, level_text

    argv = sys.argv[1:] if argv is None else argv
    n, names = int(argv[0]), argv[1:]
    settle = fitness.SETTLE_SECONDS
    for name in names:
        level, _, _ = level_text(default_levels_dir() / f"{name}.json")
        horizon = _horizon_frames(level, None)
        space = SearchSpace.from_level(level, horizon // 6)
        rng = np.random.default_rng(7)
        genomes = [planned_genome(rng, space) for _ in range(n)] + [random_genome(rng, space) for _ in range(n)]
        runs = {}
        for mode, seconds in (("with", settle), ("without", 1e9)):
            fitness.SETTLE_SECONDS = seconds
            try:
                runs[mode] = [fitness.rollout(level, to_actions(g, space), horizon, dig_length(g), routes=space.routes)
                              for g in genomes]
            finally:
                fitness.SETTLE_SECONDS = settle
        a, b = runs["with"], runs["without"]
        same = all(x.status == y.status and x.fitness == y.fitness for x, y in zip(a, b))
        print(f"{name}: {len(genomes)} rollouts, frames {sum(x.frames for x in a)} with the settled stop, "
              f"{sum(x.frames for x in b)} without; {sum(x.stop == 'settled' for x in a)} settled; "
              f"same status and fitness in all: {same}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
