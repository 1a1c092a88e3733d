"""``liquidplay bench``: fixed scenes timed on this machine, printed as a table (or JSON).

Fluid scenes are dam breaks in a closed tank (a column twice as tall as wide, released at t = 0),
stepped at a fixed 1/60 s frame. Each scene is warmed up first (numba compiles on first use), then
the median wall time of the measured frames is reported with the substeps, the mean and max
compression (ρ/ρ0 − 1, clipped at 0) at the end, and the peak memory the scene allocated
(tracemalloc, in a separate short run so that tracing does not slow the timed frames).

Other subsystems add their scenes through ``SUITES`` (flock, terrain, render, coupling, solve), each a
function returning rows of dicts with at least ``name`` and ``ms``.
"""

from __future__ import annotations

import importlib.util
import json
import statistics
import time
import tracemalloc
from dataclasses import replace
from pathlib import Path

import numpy as np
import pymunk

from liquidplay.fluid import Fluid, FluidDef

__all__ = ["dam_break_scene", "bench_fluid", "benchmarks_dir", "run", "SUITES"]

FRAME = 1 / 60
GRAVITY = 980.0


def dam_break_scene(n: int, definition: FluidDef) -> Fluid:
    """A column of about ``n`` particles (width a, height 2a) at the left of a 4a × 2.5a tank."""
    s = definition.spacing
    cols = max(2, int(round(np.sqrt(n / 2))))
    a = cols * s
    space = pymunk.Space()
    space.gravity = (0, GRAVITY)
    fluid = Fluid(space, definition, bounds=(0, 0, 4 * a, 2.5 * a))
    fluid.add_box((0, 0.5 * a, a, 2.5 * a))
    return fluid


def _compression(fluid: Fluid) -> tuple[float, float]:
    c = np.maximum(fluid.compute_densities() / fluid.definition.rest_density - 1.0, 0.0)
    return float(c.mean()), float(c.max())


def bench_fluid(n: int, definition: FluidDef, frames: int = 40, warmup: int = 5) -> dict:
    """Time one dam-break scene; returns a result row."""
    fluid = dam_break_scene(n, definition)
    for _ in range(warmup):
        fluid.step(FRAME)
    times = []
    substeps = []
    for _ in range(frames):
        t0 = time.perf_counter()
        fluid.step(FRAME)
        times.append((time.perf_counter() - t0) * 1e3)
        substeps.append(fluid.last_substeps)
    mean_c, max_c = _compression(fluid)

    traced = dam_break_scene(n, definition)
    traced.step(FRAME)
    tracemalloc.start()
    for _ in range(3):
        traced.step(FRAME)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return {
        "suite": "fluid",
        "name": f"dam break {definition.solver}/{fluid.backend.name}",
        "particles": fluid.count,
        "ms": statistics.median(times),
        "ms_p90": float(np.percentile(times, 90)),
        "substeps": int(statistics.median(substeps)),
        "mean_compression": mean_c,
        "max_compression": max_c,
        "peak_mb": peak / 2**20,
    }


def fluid_suite(quick: bool = False) -> list[dict]:
    pbf = FluidDef()
    sizes = [1000, 5000] if quick else [1000, 5000, 10000, 20000]
    rows = [bench_fluid(n, pbf) for n in sizes]
    rows.append(bench_fluid(5000, replace(pbf, backend="numpy"), frames=10))
    for n in ([1000] if quick else [1000, 5000]):
        rows.append(bench_fluid(n, FluidDef(solver="sph"), frames=10, warmup=3))
    targets = {5000: 8.0, 10000: 16.7}
    for row in rows:
        if row["name"].startswith("dam break pbf/numba"):
            for size, target in targets.items():
                if abs(row["particles"] - size) <= 0.05 * size:
                    row["target_ms"] = target
    return rows


def _big_tank_level(particles: int = 4000) -> dict:
    """A level-shaped scene with about ``particles`` of water resting on a dirt floor, crates
    floating in it, and a drain in the air above (the water stays; the frame cost is the point)."""
    cols, rows = 40, 30
    grid = ["R" + "." * (cols - 2) + "R" for _ in range(rows - 1)] + ["R" * cols]
    for r in range(18, 22):
        grid[r] = "R" + "#" * (cols - 2) + "R"
    s = 6.0
    depth = particles * s * s / 760.0
    return {
        "format": 1, "name": "bench tank",
        "world": {"size": [800, 600], "spacing": s, "seed": 1, "time_limit": 60},
        "terrain": {"cell_size": 20, "rows": grid},
        "pools": [{"fluid": "water", "box": [20, 360 - depth, 780, 360]}],
        "drains": [{"id": "drain", "box": [700, 20, 760, 40], "accepts": ["water"], "amount": 100}],
        "bodies": [{"id": f"crate{k}", "type": "dynamic", "shape": {"box": [30, 20]},
                    "position": [80 + 70 * k, 340 - depth], "density": 0.5} for k in range(6)],
    }


def level_suite(quick: bool = False) -> list[dict]:
    """Headless Game frames: the shipped levels with their solutions, and a 4,000-particle tank.

    ``realtime`` is simulated seconds per wall second (1/60 s frames over the median frame time).
    """
    from liquidplay.game import Game, Replay
    from liquidplay.level import default_levels_dir, load_level, parse_level

    rows = []
    paths = sorted(default_levels_dir().glob("*.json"))
    levels = [(p.name, load_level(p)) for p in (paths[:3] if quick else paths)]
    levels.append(("4,000-particle tank", parse_level(_big_tank_level())))
    for name, level in levels:
        game = Game(level, stop_when_done=False)
        replay = Replay(level.solution)
        for _ in range(60):  # warm-up: compiling, caches, the first actions
            replay.queue_due(game)
            game.step()
        times = []
        for _ in range(60 if quick else 180):
            replay.queue_due(game)
            t0 = time.perf_counter()
            game.step()
            times.append((time.perf_counter() - t0) * 1e3)
        ms = statistics.median(times)
        rows.append({"suite": "level", "name": name, "particles": game.scene.fluid.count, "ms": ms,
                     "realtime": round(FRAME * 1e3 / ms, 2), "target_realtime": 3.0})
    return rows


def play_suite(quick: bool = False) -> list[dict]:
    """The pygame play loop (physics + drawing per displayed frame) on the first shipped level."""
    import os

    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    from liquidplay.level import default_levels_dir
    from liquidplay.play import measure_frame

    path = sorted(default_levels_dir().glob("*.json"))[0]
    r = measure_frame(path, frames=120 if quick else 240)
    return [{"suite": "play", "name": r["level"], "particles": r["particles"],
             "physics_ms": r["physics_ms"][0], "draw_ms": r["draw_ms"][0], "ms": r["tick_ms"][0],
             "ms_p95": r["tick_ms"][1], "target_ms": 16.7}]


def benchmarks_dir() -> Path:
    """The benchmark scripts: ``benchmarks/`` at the top of a checkout, or
    ``liquidplay/benchmarks/`` when installed (pyproject ships them inside the package)."""
    package = Path(__file__).resolve().parent
    for candidate in (package.parent / "benchmarks", package / "benchmarks"):
        if candidate.is_dir():
            return candidate
    return package / "benchmarks"


def _script_suite(name: str):
    """A suite from ``bench_<name>.py`` in :func:`benchmarks_dir`, loaded by path only when run
    (each script also runs alone: ``python benchmarks/bench_<name>.py``)."""

    def run_suite(quick: bool = False) -> list[dict]:
        path = benchmarks_dir() / f"bench_{name}.py"
        if not path.is_file():
            raise FileNotFoundError(f"bench suite {name!r}: {path} is missing from this installation")
        spec = importlib.util.spec_from_file_location(f"liquidplay_bench_{name}", path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        rows = module.run()
        for row in rows:
            row.setdefault("suite", name)
        return rows

    return run_suite


SUITES = {
    "fluid": fluid_suite,
    "level": level_suite,
    "play": play_suite,
    "coupling": _script_suite("coupling"),
    "behaviours": _script_suite("behaviours"),
    "flock": _script_suite("flock"),
    "terrain": _script_suite("terrain"),
    "render": _script_suite("render"),
    "solve": _script_suite("solve"),
}


def _cell(v) -> str:
    if isinstance(v, float):
        return f"{v:.4f}" if 0 < abs(v) < 0.1 else f"{v:.2f}"
    return "" if v is None else str(v)


def _format(rows: list[dict]) -> str:
    """One aligned table per suite, with the columns that suite's rows use."""
    first = ["name", "particles", "agents", "ms", "median_ms", "target_ms", "substeps",
             "mean_compression", "max_compression", "peak_mb"]
    blocks = []
    for suite in dict.fromkeys(r.get("suite", "") for r in rows):
        mine = [r for r in rows if r.get("suite", "") == suite]
        used = {k for r in mine for k in r} - {"suite"}
        header = [k for k in first if k in used] + sorted(used - set(first))
        table = [header] + [[_cell(r.get(k)) for k in header] for r in mine]
        widths = [max(len(row[c]) for row in table) for c in range(len(header))]
        lines = ["  ".join(v.ljust(w) for v, w in zip(row, widths)).rstrip() for row in table]
        lines.insert(1, "  ".join("-" * w for w in widths))
        blocks.append(f"[{suite}]\n" + "\n".join(lines))
    return "\n\n".join(blocks)


def run(suites: list[str] | None = None, json_path: str | None = None, quick: bool = False,
        progress=None) -> list[dict]:
    """Run the named suites (all by default), print a table, optionally write JSON.
    ``progress``: a text stream told each suite as it starts and how long it took."""
    names = suites or list(SUITES)
    for name in names:
        if name not in SUITES:
            raise KeyError(f"unknown bench suite {name!r}; choose from {sorted(SUITES)}")
    rows: list[dict] = []
    for k, name in enumerate(names, 1):
        t0 = time.perf_counter()
        if progress is not None:
            print(f"bench {k}/{len(names)}: {name} ...", file=progress, flush=True)
        rows.extend(SUITES[name](quick=quick))
        if progress is not None:
            print(f"bench {k}/{len(names)}: {name} done ({time.perf_counter() - t0:.1f} s)",
                  file=progress, flush=True)
    print(_format(rows))
    if json_path:
        with open(json_path, "w", encoding="utf-8") as fh:
            json.dump(rows, fh, indent=2)
    return rows
