"""Levels that pass the loader must build and run without an exception.

The mutants are valid by construction: each changes the fuzz bases' ranged settings (every one
the level format has, from :data:`liquidplay.level.settings.LEVEL_SETTINGS`) to values drawn
inside their ranges, drops optional settings (their defaults apply) and shuffles element lists.
Every mutant must load — a LevelError fails the test — and run 60 frames with finite state and
a balanced particle count. How many ran is asserted, so the test cannot pass by skipping.
"""

import copy
import math

import numpy as np

from liquidplay.game import Game
from liquidplay.level import parse_level
from liquidplay.level.settings import LEVEL_SETTINGS
from liquidplay.ranges import range_of
from tests.test_level_fuzz import BASES

MUTANTS = 12

# Settings a mutant leaves alone: they must agree with the terrain rows (size, cell size), or
# they set the particle budget (spacing, drawn narrower below so 60 frames stay cheap), or they
# must stay in frame order (the solution's frames).
FIXED = {("world", "size"), ("terrain", "cell_size"), ("world", "spacing")}
SPACING = (5.0, 10.0)


def _run_60_frames(level) -> Game:
    game = Game(level, stop_when_done=False)
    for _ in range(60):
        game.step()
    f = game.scene.fluid
    assert np.all(np.isfinite(f.positions)) and np.all(np.isfinite(f.velocities))
    for body in game.scene.space.bodies:
        assert all(math.isfinite(v) for v in (*body.position, body.angle))
    assert game.particle_balance() == 0
    return game


def _draw(rng: np.random.Generator, r, current):
    lo = r.lo
    hi = r.hi
    if r.integer:
        lo, hi = int(lo), int(min(hi, 10**6))
        value = int(rng.integers(lo, hi + 1))
    else:
        value = float(rng.uniform(lo, hi))
        if (r.lo_open and value == lo) or (r.hi_open and value == hi):
            value = 0.5 * (lo + hi)
    if isinstance(current, list):  # a vector: each component in range
        return [_draw(rng, r, c) for c in current]
    return value


def _nodes(data, steps):
    """The JSON values a settings location's steps lead to in ``data`` (every list item)."""
    nodes = [data]
    for step in steps:
        out = []
        for node in nodes:
            if step == "[]" and isinstance(node, list):
                out += node
            elif step.startswith("type="):
                out += [node] if isinstance(node, dict) and node.get("type") == step[5:] else []
            elif isinstance(node, dict) and step in node:
                out.append(node[step])
        nodes = out
    return nodes


def mutant(seed: int) -> tuple[dict, int]:
    """A valid level from base ``seed % 2`` and how many settings it redrew or dropped."""
    rng = np.random.default_rng(seed)
    data = copy.deepcopy(BASES[seed % len(BASES)])
    data["world"]["spacing"] = float(rng.uniform(*SPACING))
    changes = 1
    for where, cls, name in LEVEL_SETTINGS:
        if where[:2] in FIXED or where[0] in ("solution", "switches"):
            continue
        key = where[-1]
        for parent in _nodes(data, where[:-1]):
            if not isinstance(parent, dict) or key not in parent:
                continue
            choice = rng.random()
            if choice < 0.5:
                parent[key] = _draw(rng, range_of(cls, name), parent[key])
                changes += 1
            elif choice < 0.65 and key != "count" and where[0] != "world":
                del parent[key]  # the default applies
                changes += 1
    for section in ("spouts", "drains", "bodies", "fields", "pools"):
        if len(data.get(section, ())) > 1:
            data[section] = [data[section][i] for i in rng.permutation(len(data[section]))]
    return data, changes


def test_both_fuzz_bases_build_and_run():
    for base in BASES:
        _run_60_frames(parse_level(base))


def test_valid_mutants_of_every_ranged_setting_load_build_and_run_60_frames():
    ran, changes, distinct = 0, [], set()
    for seed in range(MUTANTS):
        data, n = mutant(seed)
        level = parse_level(data, source=f"<mutant {seed}>")  # valid by construction: must load
        _run_60_frames(level)
        ran += 1
        changes.append(n)
        distinct.add(repr(level))
    assert ran == MUTANTS and len(distinct) == MUTANTS
    assert min(changes) >= 3 and sum(changes) >= 10 * MUTANTS, changes
