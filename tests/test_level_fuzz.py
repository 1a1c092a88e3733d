"""Fuzzing the level loader: hostile input yields a Level or a LevelError, never another exception.

Three strategies, 2,100 examples in all: arbitrary JSON values (as dicts and as text, NaN and
Infinity included), arbitrary bytes, and mutations of the shipped example level and of a richer variant with every element kind (replace a subtree,
delete a key or item, change a type, duplicate an item). Derandomised so CI runs are reproducible.
"""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from liquidplay.level import Level, LevelError, parse_level

# A level written with terrain rows (the shipped levels use images): the mutations edit its rows.
EXAMPLE = Path(__file__).resolve().parent / "data" / "rows_level.json"
BASE = json.loads(EXAMPLE.read_text("utf-8"))
# The example plus one of every element kind, so mutations reach every section of the loader.
RICH = dict(copy.deepcopy(BASE), **{
    "fluids": [{"name": "lava", "gravity_scale": 1.2, "color": [255, 80, 0]}],
    "reactions": [{"when": ["lava", "water"], "result": {"first": "keep", "second": "steam"}, "chance": 0.5},
                  {"when": ["lava", "dirt"], "result": "destroy_second"}],
    "spouts": [{"id": "tap1", "position": [400, 20], "fluid": "water", "rate": 10, "speed": 100,
                "angle": 90, "spread": 5, "count": 200, "enabled": False, "tap_to_release": True}],
    "bodies": [{"id": "crate", "type": "dynamic", "shape": {"box": [30, 30]}, "position": [400, 40],
                "density": 0.2, "friction": 0.5, "elasticity": 0.2, "angle": 10},
               {"id": "wheel", "type": "dynamic", "shape": {"circle": 20}, "position": [300, 40],
                "pinned": True, "motor_rate": 2.0},
               {"id": "wedge", "shape": {"poly": [[0, 0], [40, 0], [0, 30]]}, "position": [500, 40]},
               {"id": "rail", "shape": {"segment": [[0, 0], [60, 10]], "radius": 3}, "position": [600, 40]}],
    "gates": [{"id": "door", "body": {"shape": {"box": [10, 60]}, "friction": 0.3},
               "path": [[600, 480], [600, 420]], "speed": 80, "open": False}],
    "flocks": [{"id": "fish", "kind": "fish", "count": 12, "region": [100, 80, 200, 160],
                "goal": [620, 460, 760, 560], "must_survive": True}],
    "fields": [{"id": "fan1", "type": "fan", "position": [700, 30], "direction": 180, "speed": 200,
                "spread": 30, "range": 300, "falloff": 1, "enabled": False},
               {"id": "whirl", "type": "vortex", "position": [400, 300], "strength": -30000,
                "core_radius": 15, "region": [300, 200, 500, 400]}],
    "switches": [{"id": "s1", "trigger": {"fluid": {"region": [620, 460, 760, 560], "fluids": ["water"],
                                                    "amount": 10}},
                  "mode": "momentary", "actions": [{"open_gate": "door"}, {"toggle_field": "fan1"}]},
                 {"id": "s2", "trigger": {"body": {"region": [380, 20, 420, 60], "body": "crate"}},
                  "actions": [{"toggle_spout": "tap1"}]},
                 {"id": "s3", "trigger": {"fluid": {"shape": "wedge"}}, "actions": [{"close_gate": "door"}]}],
    "rules": {"win_requires": "any_drain", "min_ducks": 2, "wins_without_input": False, "allow_digging": True},
    "solution": [{"frame": 1, "tap": [400, 20]}, {"frame": 5, "dig": {"points": [[150, 190], [300, 300]],
                                                                      "radius": 12}}],
})



def fuzz(examples: int) -> settings:
    return settings(max_examples=examples, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

# Keys the format uses, so random objects often hit real code paths instead of "unknown key".
KEYS = sorted({
    "format", "world", "terrain", "size", "gravity", "spacing", "seed", "time_limit", "par_time",
    "cell_size", "rows", "legend", "fluids", "name", "gravity_scale", "color", "reactions", "when",
    "result", "first", "second", "chance", "pools", "fluid", "box", "circle", "spouts", "id",
    "position", "rate", "speed", "angle", "spread", "count", "enabled", "tap_to_release", "drains",
    "accepts", "amount", "forbidden", "ducks", "radius", "ruined_by", "switches", "trigger", "body",
    "region", "shape", "mode", "actions", "open_gate", "toggle_spout", "gates", "path", "open",
    "bodies", "type", "poly", "segment", "density", "pinned", "motor_rate", "flocks", "kind", "goal",
    "fields", "strength", "direction", "rules", "min_ducks", "solution", "frame", "dig", "points", "tap",
    "solution_file", "default_reactions",
})

scalars = (
    st.none()
    | st.booleans()
    | st.integers(min_value=-(10**25), max_value=10**25)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.sampled_from([0, 1, 2, -1, 6, 20, 800, 600, 1e308, 5e-324, "water", "dirt", "x", "", "..#R"])
    | st.text(max_size=12)
)
keys = st.sampled_from(KEYS) | st.text(max_size=8)
json_values = st.recursive(
    scalars,
    lambda children: st.lists(children, max_size=6) | st.dictionaries(keys, children, max_size=6),
    max_leaves=40,
)


def _parses_or_level_error(data, source="<fuzz>") -> None:
    try:
        result = parse_level(data, source=source)
    except LevelError as err:
        # The message is always a short, complete sentence about one place in the input.
        assert str(err).startswith(f"{source}: $")
        assert len(err.value) <= 62
        return
    assert isinstance(result, Level)
    for value in (result.world.size + result.world.gravity + (result.world.spacing,)):
        assert math.isfinite(value)


@fuzz(600)
@given(json_values)
def test_arbitrary_json_values_give_only_level_errors(value):
    _parses_or_level_error(value)
    # The same value as text: json.dumps writes NaN / Infinity literals, which must be refused too.
    _parses_or_level_error(json.dumps(value))


@fuzz(200)
@given(st.binary(max_size=200) | st.text(max_size=200))
def test_arbitrary_bytes_and_text_give_only_level_errors(blob):
    _parses_or_level_error(blob)


def _paths(value, prefix=()):
    """Every path into the example, as tuples of keys and indices (rows sampled, not all 30)."""
    out = [prefix]
    if isinstance(value, dict):
        for k, v in value.items():
            out.extend(_paths(v, prefix + (k,)))
    elif isinstance(value, list):
        for i, v in enumerate(value[:4]):
            out.extend(_paths(v, prefix + (i,)))
    return out


BASES = (BASE, RICH)
PATHS = tuple(tuple(_paths(base)[1:]) for base in BASES)


def _container(data, path):
    target = data
    for key in path[:-1]:
        if isinstance(target, dict) and key in target:
            target = target[key]
        elif isinstance(target, list) and isinstance(key, int) and key < len(target):
            target = target[key]
        else:
            return None
    last = path[-1]
    if isinstance(target, dict) and last in target:
        return target
    if isinstance(target, list) and isinstance(last, int) and last < len(target):
        return target
    return None


def _retype(value):
    """The same information in the wrong type."""
    if isinstance(value, bool):
        return int(value)
    if isinstance(value, (int, float)):
        return str(value)
    if isinstance(value, str):
        return [value]
    if isinstance(value, list):
        return {str(i): v for i, v in enumerate(value)}
    if isinstance(value, dict):
        return list(value.values())
    return 0


def _mutations(which: int):
    one = st.tuples(
        st.sampled_from(PATHS[which]),
        st.sampled_from(["replace", "delete", "retype", "duplicate", "scale"]),
        json_values,
        st.sampled_from([-1.0, 0.0, 0.5, 2.0, 1e6, float("nan")]),
    )
    return st.tuples(st.just(which), st.lists(one, min_size=1, max_size=3))


def apply_mutations(case):
    """A deep copy of the chosen base with the case's mutations applied."""
    which, mutations = case
    data = copy.deepcopy(BASES[which])
    for path, op, value, factor in mutations:
        holder = _container(data, path)
        if holder is None:
            continue
        key = path[-1]
        if op == "replace":
            holder[key] = value
        elif op == "delete":
            del holder[key]
        elif op == "retype":
            holder[key] = _retype(holder[key])
        elif op == "duplicate" and isinstance(holder, list):
            holder.insert(key, copy.deepcopy(holder[key]))
        elif op == "scale" and not isinstance(holder[key], bool) and isinstance(holder[key], (int, float)):
            holder[key] = holder[key] * factor
    return data


@fuzz(1300)
@given(st.sampled_from(range(len(BASES))).flatmap(_mutations))
def test_mutated_example_levels_load_or_raise_level_error(case):
    data = apply_mutations(case)
    _parses_or_level_error(data)
    _parses_or_level_error(json.dumps(data))


def test_unmutated_bases_pass_the_fuzz_oracle():
    # Control: both bases are valid, so mutations start from levels that reach every section.
    for base in BASES:
        assert isinstance(parse_level(copy.deepcopy(base)), Level)
