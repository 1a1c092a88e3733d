"""Structure-aware fuzzer for level files: mutants of the shipped levels, each loaded and, when it
loads, played headless for a few frames, in worker processes with a time limit per mutant.

Mutations know the format: numbers get edge values (0, negatives, 1e-300, 1e300, NaN, Infinity,
huge integers), values change type, keys are deleted, added or duplicated, list items are copied
many times (64 identical pools), boxes and positions move outside the world or shrink to nothing,
ids and references are swapped or broken, ``solution_file`` points at missing files, folders,
symlink loops, FIFOs and /dev/zero, terrain rows change length or size, and the raw text gets
NaN/Infinity literals, duplicate keys, deep nesting and truncation.

Each mutant ends in one of: **rejected** (a clean ``LevelError``), **ran** (loaded, built and
stepped), **traceback** (any other exception), **hang** (over the time limit) or **crash** (the
worker died). The last three must be 0. The limit is on the worker's CPU time (a busy machine
starves a niced worker of wall time without anything hanging), with a wall-time cap of ten
times the limit for a worker blocked without using CPU (a FIFO read).

    python tools/fuzz_levels.py --mutants 10000 --jobs 2 --seed 1 [--frames 30] [--limit 20]

prints the counts (and the first failures with their mutant files kept under --keep).
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import multiprocessing as mp
import os
import random
import shutil
import sys
import tempfile
import time
import traceback
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LEVELS = ROOT / "levels"

EDGE_NUMBERS = [0, -1, 1, 0.5, -0.5, 1e-300, -1e-300, 1e300, -1e300, 2 ** 63, -(2 ** 63), 10 ** 30,
                1e-9, 3, 7, 1000, 100000, 65, 8193, 20001, float("nan"), float("inf"), float("-inf")]
OTHER_VALUES = [None, True, False, "", "x", "water", [], {}, [0], [0, 0], [0, 0, 0, 0], {"a": 1},
                "\u0000", "é" * 50, [[0, 0]], [[0, 0], [0, 0]]]


def _paths(node, prefix=()):
    """Every (path, value) in the JSON tree, the root included."""
    yield prefix, node
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, prefix + (i,))


def _get(node, path):
    for p in path:
        node = node[p]
    return node


def _set(root, path, value):
    if not path:
        return value
    _get(root, path[:-1])[path[-1]] = value
    return root


def _ids(level):
    return [v for p, v in _paths(level) if p and p[-1] == "id" and isinstance(v, str)]


def _mutate_tree(level, rng: random.Random, world_size):
    """One structural mutation of ``level`` (a dict, changed in place); returns the new root."""
    paths = list(_paths(level))
    path, value = rng.choice(paths)
    op = rng.randrange(12)
    w, h = world_size
    if op == 0 and isinstance(value, (int, float)) and not isinstance(value, bool):
        return _set(level, path, rng.choice(EDGE_NUMBERS))
    if op == 1:
        return _set(level, path, copy.deepcopy(rng.choice(OTHER_VALUES)))
    if op == 2 and path:
        parent = _get(level, path[:-1])
        del parent[path[-1]]
        return level
    if op == 3 and isinstance(value, list) and value:
        item = rng.choice(value)
        value.extend(copy.deepcopy(item) for _ in range(rng.choice([1, 2, 16, 64, 300])))
        return level
    if op == 4 and isinstance(value, dict):
        key = rng.choice(["extra", "id", "type", "box", "position", "radius", "count", "fluid", "shape",
                          "solution_file", "amount", "size", "rows"])
        value[key] = copy.deepcopy(rng.choice(OTHER_VALUES + EDGE_NUMBERS))
        return level
    if op == 5 and isinstance(value, list) and len(value) == 4 and all(isinstance(v, (int, float)) for v in value):
        # A box: outside the world, inverted, empty, or huge.
        choice = rng.randrange(4)
        box = [[w + 10, h + 10, w + 50, h + 50], [value[2], value[3], value[0], value[1]],
               [value[0], value[1], value[0], value[1]], [-1e6, -1e6, 1e6, 1e6]][choice]
        return _set(level, path, box)
    if op == 6 and isinstance(value, list) and len(value) == 2 and all(isinstance(v, (int, float)) for v in value):
        return _set(level, path, rng.choice([[-10, -10], [w + 10, h + 10], [0, 0], [w, h], [1e-300, 1e-300],
                                              [value[0] * 0.001, value[1] * 0.001]]))
    if op == 7 and isinstance(value, dict) and ("box" in value or "circle" in value or "poly" in value):
        tiny = rng.choice([1e-300, 1e-9, 0.01, 0.2, 0])
        value.clear()
        value.update(rng.choice([{"box": [tiny, tiny]}, {"circle": tiny}, {"poly": [[0, 0], [tiny, 0], [0, tiny]]},
                                 {"segment": [[0, 0], [tiny, 0]]}]))
        return level
    if op == 8 and isinstance(value, str):
        ids = _ids(level)
        return _set(level, path, rng.choice(ids + ["missing", value + "_", ""]) if ids else "missing")
    if op == 9 and path and path[0] == "terrain" and isinstance(value, list) and value and isinstance(value[0], str):
        choice = rng.randrange(4)
        if choice == 0:
            value.append(value[-1])
        elif choice == 1:
            value[0] = value[0][:-1]
        elif choice == 2:
            value[:] = [r + r for r in value]
        else:
            value[rng.randrange(len(value))] = "?" * len(value[0])
        return level
    if op == 10:
        level.pop("solution", None)
        level["solution_file"] = rng.choice(["missing.json", "loop.json", "folder", "fifo.json", "zero.json",
                                             "../" * 40 + "etc/passwd", "/dev/zero", "big.json", "self.json"])
        return level
    if op == 11 and isinstance(value, (int, float)) and not isinstance(value, bool):
        return _set(level, path, value * rng.choice([-1, 0.001, 1000, 1e6]))
    return level


def _mutate_text(text: str, rng: random.Random) -> str:
    op = rng.randrange(6)
    if op == 0:
        return text.replace(": 6", ": NaN", 1) if ": 6" in text else text.replace("[", "[NaN, ", 1)
    if op == 1:
        return text.replace("0,", "Infinity,", 1)
    if op == 2:
        i = text.find('"name"')
        return text[:i] + '"name": "dup", ' + text[i:] if i >= 0 else text
    if op == 3:
        return '{"format": 1, "deep": ' + "[" * rng.choice([100, 1000, 100000]) + "]" * 3 + "}"
    if op == 4:
        return text[: rng.randrange(max(1, len(text)))]
    return text.replace('"', "'", 1)


def _file_links(folder: Path) -> None:
    """The files ``solution_file`` mutants point at: a loop, a folder, a FIFO, /dev/zero, a big file."""
    loop = folder / "loop.json"
    if not loop.is_symlink():
        os.symlink("loop2.json", loop)
        os.symlink("loop.json", folder / "loop2.json")
        (folder / "folder").mkdir()
        if hasattr(os, "mkfifo"):
            os.mkfifo(folder / "fifo.json")
        os.symlink("/dev/zero", folder / "zero.json")
        with open(folder / "big.json", "wb") as f:
            f.truncate(64 * 1024 * 1024)  # sparse: 64 MB of zero bytes


def make_mutant(rng: random.Random, bases: dict, folder: Path, k: int) -> Path:
    """Write mutant number ``k`` into ``folder``; returns its path."""
    name = rng.choice(sorted(bases))
    level = copy.deepcopy(bases[name])
    size = tuple(level.get("world", {}).get("size", [800, 600]))
    for _ in range(rng.choice([1, 1, 1, 2, 3, 5])):
        level = _mutate_tree(level, rng, size)
        if not isinstance(level, dict):
            break
    text = json.dumps(level, allow_nan=True)
    if rng.random() < 0.15:
        text = _mutate_text(text, rng)
    path = folder / f"m{k:06d}.json"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    if "self.json" in text:
        shutil.copy(path, folder / "self.json")
    return path


def _worker(conn, frames: int) -> None:
    """Load and play mutants sent over ``conn``; answer (outcome, detail)."""
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    from liquidplay.game import Game
    from liquidplay.level import LevelError, load_level

    # Warm up (imports, compiled loops from the cache) before the clock of the first mutant starts.
    warm = load_level(LEVELS / "01_first_dig.json")
    Game(warm).run((), frames=2)
    conn.send(("ready", ""))
    while True:
        path = conn.recv()
        if path is None:
            return
        try:
            level = load_level(path)
        except LevelError as exc:
            conn.send(("rejected", str(exc).splitlines()[0][:200]))
            continue
        except Exception:
            conn.send(("traceback", "load: " + traceback.format_exc()[-1500:]))
            continue
        try:
            game = Game(level)
            game.run(level.solution, frames=frames)
            conn.send(("ran", game.status))
        except Exception:
            conn.send(("traceback", "run: " + traceback.format_exc()[-1500:]))


class _Slot:
    def __init__(self, ctx, frames):
        self.ctx, self.frames = ctx, frames
        self.start()

    def start(self):
        self.conn, child = self.ctx.Pipe()
        self.proc = self.ctx.Process(target=_worker, args=(child, self.frames), daemon=True)
        self.proc.start()
        child.close()
        self.path = None
        self.t0 = 0.0
        self.cpu0 = 0.0
        # The worker says when it is warm: start-up on a busy machine is not a mutant's hang.
        if not self.conn.poll(600) or self.conn.recv()[0] != "ready":
            raise RuntimeError("fuzz worker did not start")

    def cpu(self) -> float:
        """CPU seconds the worker has used (Linux /proc; 0 elsewhere, leaving the wall cap)."""
        try:
            with open(f"/proc/{self.proc.pid}/stat", "rb") as f:
                fields = f.read().rsplit(b")", 1)[1].split()
            return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
        except (OSError, ValueError, IndexError):
            return 0.0

    def kill(self):
        self.proc.kill()
        self.proc.join()
        self.start()


def run(mutants: int, jobs: int, seed: int, frames: int, limit: float, keep: Path | None,
        quiet: bool = False) -> dict:
    """Fuzz ``mutants`` mutants; returns the counts and the first failures."""
    bases = {p.name: json.loads(p.read_text("utf-8")) for p in sorted(LEVELS.glob("*.json"))
             if not p.name.endswith(".solution.json")}
    rng = random.Random(seed)
    folder = Path(tempfile.mkdtemp(prefix="liquidplay-fuzz-"))
    for extra in LEVELS.iterdir():  # terrain images and solution files the levels name
        if extra.is_file() and extra.suffix != ".json" or extra.name.endswith(".solution.json"):
            shutil.copy(extra, folder / extra.name)
    _file_links(folder)
    ctx = mp.get_context("spawn")
    slots = [_Slot(ctx, frames) for _ in range(max(1, jobs))]
    counts = {"tried": 0, "rejected": 0, "ran": 0, "traceback": 0, "hang": 0, "crash": 0}
    failures: list[tuple[str, str, str]] = []
    made = 0
    t_start = time.perf_counter()

    def record(slot, outcome, detail):
        counts[outcome] += 1
        counts["tried"] += 1
        if outcome in ("traceback", "hang", "crash"):
            kept = str(slot.path)
            if keep is not None:
                keep.mkdir(parents=True, exist_ok=True)
                kept = str(keep / slot.path.name)
                shutil.copy(slot.path, kept)
            failures.append((kept, outcome, detail))
        else:
            slot.path.unlink()
        slot.path = None

    try:
        while counts["tried"] < mutants:
            for slot in slots:
                if slot.path is None and made < mutants:
                    slot.path = make_mutant(rng, bases, folder, made)
                    made += 1
                    slot.conn.send(str(slot.path))
                    slot.t0 = time.perf_counter()
                    slot.cpu0 = slot.cpu()
            for slot in slots:
                if slot.path is None:
                    continue
                if slot.conn.poll(0.01):
                    try:
                        outcome, detail = slot.conn.recv()
                    except EOFError:
                        outcome, detail = "crash", f"worker exit code {slot.proc.exitcode}"
                        slot.kill()
                    record(slot, outcome, detail)
                elif not slot.proc.is_alive():
                    record(slot, "crash", f"worker exit code {slot.proc.exitcode}")
                    slot.start()
                elif slot.cpu() - slot.cpu0 > limit or time.perf_counter() - slot.t0 > 10 * limit:
                    record(slot, "hang", f"no answer within {limit:.0f} s of CPU time "
                                         f"({time.perf_counter() - slot.t0:.0f} s wall)")
                    slot.kill()
            if not quiet and counts["tried"] and counts["tried"] % 500 == 0 and made == counts["tried"]:
                print(f"{counts['tried']} mutants, {time.perf_counter() - t_start:.0f} s: {counts}",
                      file=sys.stderr, flush=True)
    finally:
        for slot in slots:
            try:
                slot.conn.send(None)
            except (BrokenPipeError, OSError):
                pass
            slot.proc.join(timeout=2)
            if slot.proc.is_alive():
                slot.proc.kill()
        shutil.rmtree(folder, ignore_errors=True)
    return {"counts": counts, "failures": failures, "seconds": time.perf_counter() - t_start}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--mutants", type=int, default=1000)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--frames", type=int, default=30, help="frames to play each loaded mutant")
    ap.add_argument("--limit", type=float, default=20.0, help="seconds per mutant before it is a hang")
    ap.add_argument("--keep", type=Path, help="folder to keep failing mutants in")
    args = ap.parse_args(argv)
    result = run(args.mutants, args.jobs, args.seed, args.frames, args.limit, args.keep)
    c = result["counts"]
    print(f"tried {c['tried']}, rejected cleanly {c['rejected']}, loaded and ran {c['ran']}, "
          f"tracebacks {c['traceback']}, hangs {c['hang']}, crashes {c['crash']} "
          f"in {result['seconds']:.0f} s")
    for path, outcome, detail in result["failures"][:20]:
        print(f"\n{outcome}: {path}\n{detail}")
    return 0 if c["traceback"] + c["hang"] + c["crash"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
