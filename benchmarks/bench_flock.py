"""Flock benchmark: one ``Flock.step`` with all rules, at 1,000 and 5,000 agents.

"All rules": separation, alignment, cohesion with a 270° view angle, wander, goal seeking, flee
from a point, follow a leader, containment in the bounds, obstacle avoidance against a pymunk
Space with static walls, static boxes and spinning dynamic bodies, and media (a fish school in a
pool of 2,000 stand-in fluid particles, carried by its current). The box is sized for ~800 px² per
agent (about 10 neighbours within 50 px once the flock has gathered).

Targets: 1,000 agents ≤ 2 ms per step, 5,000 ≤ 10 ms. Run as
``python benchmarks/bench_flock.py [--json out.json]``.
"""

from __future__ import annotations

import json
import math
import sys
import time

import numpy as np
import pymunk

from liquidplay.flock import Flock, FlockDef

DT = 1.0 / 60.0  # s
AREA_PER_AGENT = 800.0  # px²
WARMUP_STEPS = 120  # let the flock gather before timing (pair counts grow as it does)
TIMED_STEPS = 60
REPEATS = 3
SEED = 7
TARGETS_MS = {1000: 2.0, 5000: 10.0}


class _Pool:
    """Stand-in fluid: particles on a grid in a rectangle, flowing uniformly."""

    def __init__(self, x0, y0, x1, y1, n, velocity):
        side = math.sqrt((x1 - x0) * (y1 - y0) / n)
        xs = np.arange(x0 + side / 2, x1, side)
        ys = np.arange(y0 + side / 2, y1, side)
        gx, gy = np.meshgrid(xs, ys)
        self.positions = np.stack((gx.ravel(), gy.ravel()), axis=1)
        self.velocities = np.tile(np.asarray(velocity, dtype=float), (len(self.positions), 1))
        self.count = len(self.positions)
        self.h = 2.0 * side


def make_scene(n: int, seed: int = SEED):
    """A square world for ``n`` agents: walls, boxes, spinning bodies, a pool with fish."""
    side = math.sqrt(n * AREA_PER_AGENT)
    space = pymunk.Space()
    sb = space.static_body
    for a, b in [((0, 0), (side, 0)), ((side, 0), (side, side)), ((side, side), (0, side)), ((0, side), (0, 0)),
                 ((0.3 * side, 0.2 * side), (0.3 * side, 0.45 * side))]:
        space.add(pymunk.Segment(sb, a, b, 3.0))
    for cx, cy in [(0.7 * side, 0.3 * side), (0.5 * side, 0.7 * side)]:
        space.add(pymunk.Poly(sb, [(cx - 30, cy - 20), (cx + 30, cy - 20), (cx + 30, cy + 20), (cx - 30, cy + 20)]))
    for k, (px, py) in enumerate([(0.2 * side, 0.75 * side), (0.8 * side, 0.6 * side)]):
        body = pymunk.Body()
        body.position = (px, py)
        body.angular_velocity = 1.0
        shape = pymunk.Poly.create_box(body, (60, 16)) if k == 0 else pymunk.Circle(body, 20, (8, 0))
        shape.density = 0.01
        space.add(body, shape, pymunk.PivotJoint(sb, body, (px, py)))
    pool = _Pool(0.05 * side, 0.85 * side, 0.45 * side, 0.98 * side, 2000, (20.0, 0.0))
    flock = Flock(space, FlockDef(), bounds=(0.0, 0.0, side, side), seed=seed)
    rng = np.random.default_rng(seed)
    n_fish = n // 10
    flock.add(rng.uniform((0.1 * side, 0.88 * side), (0.4 * side, 0.96 * side), (n_fish, 2)), kind="fish")
    birds = rng.uniform((0.05 * side, 0.05 * side), (0.95 * side, 0.75 * side), (4 * n, 2))
    from liquidplay.obstacles import distance_to_edges

    clear, _ = distance_to_edges(birds, flock._edges())
    flock.add(birds[clear > 10.0][: n - n_fish], kind="bird")
    flock.goal = (0.9 * side, 0.1 * side)
    flock.flee_point = (0.5 * side, 0.4 * side)
    flock.leader = n_fish
    return space, pool, flock


def bench_step(n: int) -> dict:
    medians = []
    for rep in range(REPEATS):
        space, pool, flock = make_scene(n, SEED + rep)
        for _ in range(WARMUP_STEPS):
            space.step(DT)
            flock.step(DT, fluid=pool)
        samples = []
        for _ in range(TIMED_STEPS):
            space.step(DT)
            t0 = time.perf_counter()
            flock.step(DT, fluid=pool)
            samples.append(time.perf_counter() - t0)
        medians.append(float(np.median(samples)))
    owner, _, _, _ = flock.neighbours()
    return {
        "name": f"Flock.step, all rules, {n} agents",
        "agents": n,
        "median_ms": float(np.median(medians) * 1e3),
        "best_repeat_ms": float(min(medians) * 1e3),
        "worst_repeat_ms": float(max(medians) * 1e3),
        "neighbours_per_agent": float(len(owner) / n),
        "edges": int(len(flock._edges()[0])),
        "target_ms": TARGETS_MS.get(n),
    }


def run(json_out: str | None = None) -> list[dict]:
    """Time the flock at 1,000 and 5,000 agents; print a table; optionally write JSON."""
    results = [bench_step(n) for n in (1000, 5000)]
    print(f"{'benchmark':<40} {'median ms':>10} {'target':>8} {'nbrs/agent':>11}")
    for r in results:
        ok = "ok" if r["target_ms"] is not None and r["median_ms"] <= r["target_ms"] else "OVER"
        print(f"{r['name']:<40} {r['median_ms']:>10.2f} {r['target_ms']:>7.1f}  {r['neighbours_per_agent']:>10.1f}  {ok}")
    if json_out:
        with open(json_out, "w", encoding="utf-8") as fh:
            json.dump(results, fh, indent=2)
    return results


if __name__ == "__main__":
    out = sys.argv[sys.argv.index("--json") + 1] if "--json" in sys.argv else None
    run(out)
