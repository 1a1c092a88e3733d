"""The level loader accepts the shipped format and rejects everything else with an exact LevelError."""

from __future__ import annotations

import copy
import json
import pickle
import re
from pathlib import Path

import jsonschema  # test-only dependency: the loader itself never uses it
import numpy as np
import pytest

from liquidplay.level import (
    DEFAULT_REACTIONS,
    MATERIALS,
    DigAction,
    Level,
    LevelError,
    ReactionDef,
    TapAction,
    load_level,
    parse_level,
    schema,
)
from liquidplay.level import load as load_module
from liquidplay import files
from liquidplay.level import safe_json

ROOT = Path(__file__).resolve().parents[1]
# A level written with terrain rows (the shipped levels use images): the mutations edit its rows.
EXAMPLE = ROOT / "tests" / "data" / "rows_level.json"
DOC = ROOT / "docs" / "levels.md"


@pytest.fixture(scope="module")
def example() -> dict:
    return json.loads(EXAMPLE.read_text("utf-8"))


def _error(data, **kwargs) -> LevelError:
    with pytest.raises(LevelError) as info:
        parse_level(data, **kwargs)
    return info.value


# ---------------------------------------------------------------------------------------------
# The shipped example and the documentation
# ---------------------------------------------------------------------------------------------


def test_example_level_loads_with_its_values():
    level = load_level(EXAMPLE)
    assert isinstance(level, Level)
    assert level.world.size == (800.0, 600.0)
    assert level.world.gravity == (0.0, 980.0)
    assert level.terrain.shape == (30, 40)
    assert level.terrain.shape[0] * level.terrain.cell_size == level.world.size[1]
    assert [d.id for d in level.drains] == ["drain"]
    assert len(level.ducks) == 3
    assert isinstance(level.solution[0], DigAction)
    assert level.source == str(EXAMPLE)
    # 172 × 112 px² of water at 6 px spacing
    assert level.pool_particle_estimate() == int(172 * 112 / 36)


def test_loading_twice_gives_equal_hashable_levels():
    a, b = load_level(EXAMPLE), load_level(EXAMPLE)
    assert a == b and hash(a) == hash(b)


def test_terrain_grid_codes_follow_the_rows():
    level = load_level(EXAMPLE)
    grid = level.terrain.grid()
    assert grid.shape == (30, 40) and grid.dtype == np.uint8
    legend = dict(level.terrain.legend)
    for i in (0, 9, 13, 29):
        expected = [MATERIALS.index(legend[c]) for c in level.terrain.rows[i]]
        assert grid[i].tolist() == expected


def test_example_level_validates_against_the_shipped_schema(example):
    validator = jsonschema.Draft202012Validator(schema())
    jsonschema.Draft202012Validator.check_schema(schema())
    assert list(validator.iter_errors(example)) == []


def _doc_level() -> dict:
    text = DOC.read_text("utf-8")
    blocks = re.findall(r"```json\n(.*?)```", text, re.S)
    complete = [json.loads(b) for b in blocks if '"format"' in b]
    assert complete, "docs/levels.md shows no complete level"
    return complete[0]


def test_documented_level_loads_and_matches_the_schema():
    data = _doc_level()
    level = parse_level(data)
    assert level.drains and level.solution
    assert list(jsonschema.Draft202012Validator(schema()).iter_errors(data)) == []


def test_documentation_names_every_top_level_key():
    text = DOC.read_text("utf-8")
    for key in schema()["properties"]:
        assert f"`{key}`" in text, key


# ---------------------------------------------------------------------------------------------
# Defaults and data-driven reactions
# ---------------------------------------------------------------------------------------------


def test_default_fluids_and_reactions_apply_when_the_level_gives_none(example):
    level = parse_level(example)
    assert [k.name for k in level.fluids] == ["water", "poison", "ooze", "steam", "sand", "oil", "fire"]
    assert level.fluid("steam").gravity_scale < 0
    assert level.fluid("sand").grain_friction > 0 and level.fluid("water").grain_friction == 0
    assert level.fluid("oil").density == 0.8 and level.fluid("fire").lifetime == 1.0
    assert level.reactions == DEFAULT_REACTIONS


def test_level_reaction_replaces_the_default_for_the_same_pair_and_adds_new_ones(example):
    data = copy.deepcopy(example)
    data["fluids"] = [{"name": "lava", "gravity_scale": 1.5}]
    data["reactions"] = [
        {"when": ["ooze", "water"], "result": "destroy_first"},
        {"when": ["lava", "water"], "result": {"second": "steam"}, "chance": 0.5},
        {"when": ["lava", "dirt"], "result": {"second": "rock"}},
    ]
    level = parse_level(data)
    rules = {(r.a, r.b): r for r in level.reactions}
    assert rules[("ooze", "water")] == ReactionDef("ooze", "water", "destroy", "keep")
    assert rules[("lava", "water")] == ReactionDef("lava", "water", "keep", "steam", 0.5)
    assert rules[("lava", "dirt")].b_becomes == "rock"
    assert len(level.reactions) == len(DEFAULT_REACTIONS) + 2
    assert level.fluids[-1].name == "lava"


def test_default_reactions_false_keeps_only_the_levels_rules(example):
    data = copy.deepcopy(example)
    data["default_reactions"] = False
    data["reactions"] = [{"when": ["poison", "water"], "result": "poison"}]
    level = parse_level(data)
    assert level.reactions == (ReactionDef("poison", "water", "keep", "poison"),)


def test_every_element_kind_parses(example):
    data = copy.deepcopy(example)
    data.update({
        "spouts": [{"id": "tap1", "position": [400, 20], "fluid": "water", "count": None,
                    "tap_to_release": True}],
        "bodies": [{"id": "crate", "type": "dynamic", "shape": {"box": [30, 30]}, "position": [400, 40]},
                   {"id": "wheel", "type": "dynamic", "shape": {"circle": 20}, "position": [300, 40],
                    "pinned": True, "motor_rate": 2.0},
                   {"id": "wedge", "shape": {"poly": [[0, 0], [40, 0], [0, 30]]}, "position": [500, 40]},
                   {"id": "rail", "shape": {"segment": [[0, 0], [60, 10]], "radius": 3}, "position": [600, 40]}],
        "gates": [{"id": "door", "body": {"shape": {"box": [10, 60]}}, "path": [[600, 480], [600, 420]]}],
        "flocks": [{"id": "fish", "kind": "fish", "count": 12, "region": [100, 80, 200, 160],
                    "must_survive": True}],
        "fields": [{"id": "fan1", "type": "fan", "position": [700, 30], "direction": 180, "enabled": False},
                   {"id": "wind", "type": "uniform", "speed": 50}],
        "switches": [{"id": "s1", "trigger": {"fluid": {"region": [620, 460, 760, 560], "amount": 10}},
                      "mode": "momentary", "actions": [{"open_gate": "door"}, {"toggle_field": "fan1"}]},
                     {"id": "s2", "trigger": {"body": {"region": [380, 20, 420, 60], "body": "crate"}},
                      "actions": [{"toggle_spout": "tap1"}]}],
        "solution": [{"frame": 1, "tap": [400, 20]}, {"frame": 5, "dig": {"points": [[150, 190]]}}],
    })
    level = parse_level(data)
    assert level.gates[0].body.type == "kinematic"
    assert level.gates[0].body.position == (600.0, 480.0)
    assert level.bodies[1].motor_rate == 2.0
    assert level.switches[0].actions[1].kind == "toggle_field"
    assert level.switches[1].trigger.body == "crate"
    assert isinstance(level.solution[0], TapAction)
    assert level.spouts[0].count is None and level.spouts[0].rate == 8.0
    assert list(jsonschema.Draft202012Validator(schema()).iter_errors(data)) == []


def test_a_built_scene_carries_the_levels_values_with_angles_in_radians(example):
    """The level's numbers reach the live objects: a body's angle (degrees in the file, radians in
    pymunk), density, friction and elasticity; a uniform flow's direction and a fan's direction
    and cone; a spout's angle and spread; each fluid kind's gravity scale."""
    import math

    from liquidplay.build import build_scene
    from liquidplay.fields import flow_velocity

    data = copy.deepcopy(example)
    data.update({
        "bodies": [{"id": "crate", "type": "dynamic", "shape": {"box": [30, 30]}, "position": [400, 40],
                    "angle": 30, "density": 2.5, "friction": 0.3, "elasticity": 0.6}],
        "fields": [{"id": "fan", "type": "fan", "position": [700, 30], "direction": 180, "spread": 40,
                    "speed": 100, "range": 200},
                   {"id": "wind", "type": "uniform", "speed": 50, "direction": 90}],
        "spouts": [{"id": "tap", "position": [400, 20], "fluid": "water", "angle": 45, "spread": 20}],
    })
    level = parse_level(data)
    scene = build_scene(level, backend="numpy")
    crate = scene.bodies["crate"]
    (shape,) = scene.shapes["crate"]
    assert crate.angle == pytest.approx(math.radians(30))
    assert shape.density == 2.5 and shape.friction == 0.3 and shape.elasticity == 0.6
    assert crate.mass == pytest.approx(2.5 * 30 * 30)
    fan, wind = (scene.fields.flows[scene.field_index[k]] for k in ("fan", "wind"))
    assert flow_velocity(wind, np.array([[0.0, 0.0]]))[0] == pytest.approx([0.0, 50.0], abs=1e-12)
    # The fan blows toward −x in a 40° cone: 19° off its axis is inside, 21° outside.
    ahead = np.array([[700 - 100 * math.cos(math.radians(a)), 30 + 100 * math.sin(math.radians(a))]
                      for a in (0, 19, 21)])
    u = flow_velocity(fan, ahead)
    assert u[0] == pytest.approx([-50.0, 0.0]) and np.hypot(*u[1]) > 0 and np.all(u[2] == 0)
    spout = scene.spouts["tap"].definition
    assert spout.angle == pytest.approx(math.radians(45)) and spout.spread == pytest.approx(math.radians(20))
    kinds = scene.fluid.definition.kinds
    assert [k.gravity_scale for k in kinds] == [f.gravity_scale for f in level.fluids]
    assert len({k.gravity_scale for k in kinds}) > 1  # the defaults do differ (steam and fire rise)


# ---------------------------------------------------------------------------------------------
# The error table: each mutation of the example gives a LevelError at the right JSON path
# ---------------------------------------------------------------------------------------------


def _set(path, value):
    def mutate(d):
        target = d
        for key in path[:-1]:
            target = target[key]
        target[path[-1]] = value
    return mutate


def _delete(path):
    def mutate(d):
        target = d
        for key in path[:-1]:
            target = target[key]
        del target[path[-1]]
    return mutate


def _add(key, value):
    def mutate(d):
        d[key] = value
    return mutate


GATE = {"id": "door", "body": {"shape": {"box": [10, 60]}}, "path": [[600, 480], [600, 420]]}
SPOUT = {"id": "tap1", "position": [400, 20], "fluid": "water"}

MUTATIONS = [
    ("format version", _set(["format"], 2), "$.format"),
    ("missing world", _delete(["world"]), "$.world"),
    ("unknown top-level key", _add("drians", []), "$.drians"),
    ("world size not a pair", _set(["world", "size"], [800]), "$.world.size"),
    ("spacing out of range", _set(["world", "spacing"], 1), "$.world.spacing"),
    ("spacing as a string", _set(["world", "spacing"], "6"), "$.world.spacing"),
    ("negative time limit", _set(["world", "time_limit"], -5), "$.world.time_limit"),
    ("seed as a float", _set(["world", "seed"], 1.5), "$.world.seed"),
    ("gravity with a bool", _set(["world", "gravity"], [0, True]), "$.world.gravity"),
    ("row too short", lambda d: d["terrain"]["rows"].__setitem__(4, "R#R"), "$.terrain.rows[4]"),
    ("unknown legend char", lambda d: d["terrain"]["rows"].__setitem__(5, "Z" * 40), "$.terrain.rows[5]"),
    ("too few rows", lambda d: d["terrain"]["rows"].pop(), "$.terrain.rows"),
    ("cell size mismatch", _set(["terrain", "cell_size"], 25), "$.terrain.rows"),
    ("legend to unknown material", _set(["terrain", "legend"], {"L": "lava"}), "$.terrain.legend.L"),
    ("legend key of two chars", _set(["terrain", "legend"], {"LL": "rock"}), "$.terrain.legend.LL"),
    ("pool of unknown fluid", _set(["pools", 0, "fluid"], "honey"), "$.pools[0].fluid"),
    ("pool with box and circle", _set(["pools", 0, "circle"], [100, 100, 10]), "$.pools[0]"),
    ("pool outside world", _set(["pools", 0, "box"], [700, 500, 900, 590]), "$.pools[0].box"),
    ("pool box upside down", _set(["pools", 0, "box"], [64, 176, 236, 64]), "$.pools[0].box"),
    ("pool box with a string", _set(["pools", 0, "box"], [1, 2, "a", 4]), "$.pools[0].box"),
    ("drain accepts unknown fluid", _set(["drains", 0, "accepts"], ["juice"]), "$.drains[0].accepts[0]"),
    ("drain accepts and forbids water", _set(["drains", 0, "forbidden"], ["water"]), "$.drains[0].forbidden"),
    ("drain amount zero", _set(["drains", 0, "amount"], 0), "$.drains[0].amount"),
    ("drain without id", _delete(["drains", 0, "id"]), "$.drains[0].id"),
    ("no drain at all", _set(["drains"], []), "$.drains"),
    ("duplicate duck id", _set(["ducks", 1, "id"], "duck1"), "$.ducks[1].id"),
    ("id shared across kinds", _set(["ducks", 0, "id"], "drain"), "$.ducks[0].id"),
    ("bad id characters", _set(["ducks", 0, "id"], "duck one"), "$.ducks[0].id"),
    ("four ducks", lambda d: d["ducks"].append({"id": "duck4", "position": [10, 10]}), "$.ducks"),
    ("duck outside world", _set(["ducks", 2, "position"], [900, 100]), "$.ducks[2].position"),
    ("duck ruined by accepted fluid", _set(["ducks", 0, "ruined_by"], ["water"]), "$.ducks[0].ruined_by"),
    ("typo in duck key", _set(["ducks", 0, "raduis"], 3), "$.ducks[0].raduis"),
    ("min ducks above duck count", _set(["rules", "min_ducks"], 3.5), "$.rules.min_ducks"),
    ("unknown win rule", _set(["rules", "win_requires"], "everything"), "$.rules.win_requires"),
    ("dig point outside world", _set(["solution", 0, "dig", "points", 1], [200, -1]),
     "$.solution[0].dig.points[1]"),
    ("dig radius zero", _set(["solution", 0, "dig", "radius"], 0), "$.solution[0].dig.radius"),
    ("frames out of order", lambda d: d["solution"].append({"frame": 3, "tap": [10, 10]}), "$.solution[1].frame"),
    ("solution inline and file", _add("solution_file", "x.solution.json"), "$.solution_file"),
    ("solution_file without a folder", lambda d: (d.pop("solution"), d.update(solution_file="x.json")),
     "$.solution_file"),
    ("spout of unknown fluid", _add("spouts", [dict(SPOUT, fluid="lava")]), "$.spouts[0].fluid"),
    ("spout rate zero", _add("spouts", [dict(SPOUT, rate=0)]), "$.spouts[0].rate"),
    ("spout count too big", _add("spouts", [dict(SPOUT, count=10**6)]), "$.spouts[0].count"),
    ("switch opens missing gate",
     _add("switches", [{"id": "s", "trigger": {"fluid": {"region": [0, 0, 10, 10]}},
                        "actions": [{"open_gate": "door"}]}]), "$.switches[0].actions[0].open_gate"),
    ("switch region with a string",
     lambda d: d.update(gates=[GATE], switches=[
         {"id": "s", "trigger": {"fluid": {"region": [0, 0, 10, 10]}}, "actions": [{"open_gate": "door"}]},
         {"id": "t", "trigger": {"fluid": {"region": [1, 2, "a"]}}, "actions": [{"open_gate": "door"}]}]),
     "$.switches[1].trigger.fluid.region"),
    ("switch action of unknown kind",
     lambda d: d.update(gates=[GATE], switches=[
         {"id": "s", "trigger": {"fluid": {"region": [0, 0, 10, 10]}}, "actions": [{"opn_gate": "door"}]}]),
     "$.switches[0].actions[0].opn_gate"),
    ("toggle_spout names a gate",
     lambda d: d.update(gates=[GATE], switches=[
         {"id": "s", "trigger": {"fluid": {"region": [0, 0, 10, 10]}}, "actions": [{"toggle_spout": "door"}]}]),
     "$.switches[0].actions[0].toggle_spout"),
    ("body trigger on unknown body",
     lambda d: d.update(gates=[GATE], switches=[
         {"id": "s", "trigger": {"body": {"region": [0, 0, 10, 10], "body": "crate"}},
          "actions": [{"open_gate": "door"}]}]), "$.switches[0].trigger.body.body"),
    ("gate with one path point", _add("gates", [dict(GATE, path=[[600, 480]])]), "$.gates[0].path"),
    ("gate body with a type", _add("gates", [dict(GATE, body={"shape": {"box": [1, 1]}, "type": "static"})]),
     "$.gates[0].body.type"),
    ("concave polygon body",
     _add("bodies", [{"id": "b", "shape": {"poly": [[0, 0], [40, 0], [10, 10], [0, 40]]}, "position": [50, 50]}]),
     "$.bodies[0].shape.poly"),
    ("body with two shapes",
     _add("bodies", [{"id": "b", "shape": {"box": [1, 1], "circle": 2}, "position": [50, 50]}]),
     "$.bodies[0].shape"),
    ("pinned static body",
     _add("bodies", [{"id": "b", "shape": {"circle": 5}, "position": [50, 50], "pinned": True}]),
     "$.bodies[0].pinned"),
    ("motor without pin",
     _add("bodies", [{"id": "b", "type": "dynamic", "shape": {"circle": 5}, "position": [50, 50],
                      "motor_rate": 1}]), "$.bodies[0].motor_rate"),
    ("negative density",
     _add("bodies", [{"id": "b", "shape": {"circle": 5}, "position": [50, 50], "density": -1}]),
     "$.bodies[0].density"),
    ("flock too large", _add("flocks", [{"id": "f", "kind": "fish", "count": 2001, "region": [0, 0, 10, 10]}]),
     "$.flocks[0].count"),
    ("flocks together too large",
     _add("flocks", [{"id": "f", "kind": "fish", "count": 1500, "region": [0, 0, 10, 10]},
                     {"id": "g", "kind": "bird", "count": 600, "region": [0, 0, 10, 10]}]), "$.flocks[1].count"),
    ("unknown flock kind", _add("flocks", [{"id": "f", "kind": "cat", "count": 1, "region": [0, 0, 10, 10]}]),
     "$.flocks[0].kind"),
    ("fan without position", _add("fields", [{"id": "f", "type": "fan"}]), "$.fields[0].position"),
    ("uniform field with a position",
     _add("fields", [{"id": "f", "type": "uniform", "position": [1, 1]}]), "$.fields[0].position"),
    ("unknown field type", _add("fields", [{"id": "f", "type": "tornado"}]), "$.fields[0].type"),
    ("reaction with unknown fluid", _add("reactions", [{"when": ["lava", "water"], "result": "steam"}]),
     "$.reactions[0].when[0]"),
    ("reaction growing a fluid", _add("reactions", [{"when": ["water", "steam"], "result": {"second": "grow"}}]),
     "$.reactions[0].result.second"),
    ("reaction twice for one pair",
     _add("reactions", [{"when": ["water", "hot"], "result": "steam"}, {"when": ["water", "hot"], "result": "steam"}]),
     "$.reactions[1].when"),
    ("fluid named like a material", _add("fluids", [{"name": "rock"}]), "$.fluids[0].name"),
    ("pools beyond the particle budget",
     lambda d: (d["world"].update(spacing=3), d["pools"].extend(
         [{"fluid": "water", "box": [0, 0, 800, 600]}])), "$.pools[1]"),
    ("name too long", _add("name", "x" * 81), "$.name"),
]


@pytest.mark.parametrize("mutate,path", [(m, p) for _, m, p in MUTATIONS], ids=[n for n, _, _ in MUTATIONS])
def test_each_invalid_level_raises_level_error_at_its_json_path(example, mutate, path):
    data = copy.deepcopy(example)
    mutate(data)
    err = _error(data, source="levels/x.json")
    assert err.json_path == path, str(err)
    assert str(err).startswith(f"levels/x.json: {path}: got ")
    assert err.file == "levels/x.json"
    assert err.expected


# Structural errors the schema can see too: both must reject them.
SCHEMA_VISIBLE = [
    "format version", "missing world", "unknown top-level key", "world size not a pair",
    "spacing out of range", "spacing as a string", "negative time limit", "seed as a float",
    "legend to unknown material", "legend key of two chars", "pool with box and circle",
    "pool box with a string", "drain amount zero", "drain without id", "bad id characters", "four ducks",
    "typo in duck key", "unknown win rule", "dig radius zero", "solution inline and file",
    "spout rate zero", "spout count too big", "switch region with a string", "switch action of unknown kind",
    "gate with one path point", "gate body with a type", "body with two shapes", "negative density",
    "flock too large", "unknown flock kind", "fan without position", "uniform field with a position",
    "unknown field type", "fluid named like a material", "name too long",
]


def test_structural_errors_are_rejected_by_both_schema_and_loader(example):
    validator = jsonschema.Draft202012Validator(schema())
    table = {name: mutate for name, mutate, _ in MUTATIONS}
    for name in SCHEMA_VISIBLE:
        data = copy.deepcopy(example)
        table[name](data)
        assert not validator.is_valid(data), name
        _error(data)


# ---------------------------------------------------------------------------------------------
# Messages
# ---------------------------------------------------------------------------------------------


def test_message_names_file_path_value_expectation_and_hint(example):
    data = copy.deepcopy(example)
    data["drains"][0]["box"] = [1, 2, "a"]
    err = _error(data, source="levels/x.json")
    assert str(err) == ('levels/x.json: $.drains[0].box: got [1, 2, "a"]: expected 4 numbers '
                        '[x0, y0, x1, y1] — hint: a region is its top-left and bottom-right corners in px')
    assert err.value == '[1, 2, "a"]'


def test_unknown_key_hint_names_the_closest_valid_key(example):
    data = copy.deepcopy(example)
    data["world"]["spaceing"] = 6
    err = _error(data)
    assert err.json_path == "$.world.spaceing"
    assert "did you mean 'spacing'?" in err.hint


def test_long_values_are_shortened_in_the_message(example):
    data = copy.deepcopy(example)
    data["name"] = "y" * 5000
    err = _error(data)
    assert len(err.value) <= 62
    assert len(str(err)) < 300


def test_level_error_survives_pickling_for_worker_processes(example):
    data = copy.deepcopy(example)
    data["world"]["spacing"] = 99
    err = _error(data, source="a.json")
    back = pickle.loads(pickle.dumps(err))
    assert (back.file, back.json_path, back.value, back.expected, back.hint) == \
        (err.file, err.json_path, err.value, err.expected, err.hint)
    assert str(back) == str(err)


# ---------------------------------------------------------------------------------------------
# Untrusted text
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity", "1e400", "-1e400"])
def test_non_finite_numbers_are_rejected(literal):
    text = EXAMPLE.read_text("utf-8").replace('"spacing": 6', f'"spacing": {literal}')
    assert literal in text
    err = _error(text)
    # The decoder's hook names no place; the loader finds it: path, line and column.
    assert err.json_path == "$.world.spacing"
    assert "finite" in err.expected
    assert "at line 8 column 16" in err.value


def test_huge_integer_literals_are_rejected():
    text = EXAMPLE.read_text("utf-8").replace('"seed": 1', '"seed": ' + "9" * 5000)
    assert _error(text).json_path == "$.world.seed"


def test_huge_file_is_rejected_before_reading(tmp_path, monkeypatch):
    big = tmp_path / "big.json"
    with open(big, "wb") as handle:
        handle.truncate(load_module.MAX_FILE_BYTES + 1)  # sparse: no 2 MB written

    def no_open(*args, **kwargs):
        raise AssertionError("the loader read a file over the size cap")

    # The file is opened (without blocking) and checked with fstat; only reading goes through
    # fdopen, which must not happen.
    monkeypatch.setattr(files.os, "fdopen", no_open)
    with pytest.raises(LevelError) as info:
        load_level(big)
    assert "bytes" in info.value.expected


def test_huge_text_is_rejected():
    assert _error(" " * (load_module.MAX_FILE_BYTES + 1)).json_path == "$"


@pytest.mark.parametrize("depth", [25, 1000, 200_000])
def test_deep_nesting_is_rejected_without_recursion_error(depth):
    err = _error('{"format": 1, "world": ' + "[" * depth + "]" * depth + "}")
    assert "nesting depth" in err.expected


def test_deep_nesting_inside_strings_is_not_counted(example):
    data = copy.deepcopy(example)
    data["description"] = "[" * 500
    assert parse_level(json.dumps(data)).description == "[" * 500


def test_deeply_nested_and_cyclic_dicts_are_rejected(example):
    deep: list = []
    for _ in range(50_000):
        deep = [deep]
    data = copy.deepcopy(example)
    data["world"] = deep
    assert "nesting depth" in _error(data).expected
    cyclic = copy.deepcopy(example)
    cyclic["rules"]["self"] = cyclic
    assert "nesting depth" in _error(cyclic).expected


def test_non_utf8_bytes_are_rejected(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_bytes(EXAMPLE.read_bytes().replace(b"First dig", b"First \xff\xfe dig"))
    with pytest.raises(LevelError) as info:
        load_level(bad)
    assert info.value.expected == "UTF-8 text" and info.value.file == str(bad)


def test_duplicate_json_keys_are_rejected():
    text = EXAMPLE.read_text("utf-8").replace('"seed": 1', '"seed": 1, "seed": 2')
    err = _error(text)
    assert "each key once" in err.expected


def test_invalid_json_reports_line_and_column():
    err = _error('{"format": 1,\n "world": }')
    assert err.value == "<line 2 column 11>"


def test_missing_file_is_a_level_error(tmp_path):
    with pytest.raises(LevelError):
        load_level(tmp_path / "nope.json")


# ---------------------------------------------------------------------------------------------
# solution_file stays inside the level's folder
# ---------------------------------------------------------------------------------------------


def _level_with_solution_file(tmp_path: Path, example: dict, name: str) -> Path:
    folder = tmp_path / "levels"
    folder.mkdir(exist_ok=True)
    data = copy.deepcopy(example)
    actions = data.pop("solution")
    data["solution_file"] = name
    (tmp_path / "x.solution.json").write_text(json.dumps(actions))
    (folder / "x.solution.json").write_text(json.dumps({"format": 1, "solution": actions}))
    path = folder / "x.json"
    path.write_text(json.dumps(data))
    return path


def test_solution_file_beside_the_level_loads(tmp_path, example):
    level = load_level(_level_with_solution_file(tmp_path, example, "x.solution.json"))
    assert level.solution == load_level(EXAMPLE).solution


@pytest.mark.parametrize("name", ["../x.solution.json", "sub/../../x.solution.json", "{abs}"])
def test_solution_file_escaping_the_folder_is_rejected(tmp_path, example, name):
    name = name.replace("{abs}", str(tmp_path / "x.solution.json"))
    with pytest.raises(LevelError) as info:
        load_level(_level_with_solution_file(tmp_path, example, name))
    assert info.value.json_path == "$.solution_file"
    assert "inside the level's folder" in info.value.expected


def test_solution_file_symlink_out_of_the_folder_is_rejected(tmp_path, example):
    path = _level_with_solution_file(tmp_path, example, "link.solution.json")
    (path.parent / "link.solution.json").symlink_to(tmp_path / "x.solution.json")
    with pytest.raises(LevelError) as info:
        load_level(path)
    assert info.value.json_path == "$.solution_file"


def test_errors_inside_the_solution_file_name_that_file(tmp_path, example):
    path = _level_with_solution_file(tmp_path, example, "x.solution.json")
    (path.parent / "x.solution.json").write_text('[{"frame": -1, "tap": [1, 1]}]')
    with pytest.raises(LevelError) as info:
        load_level(path)
    assert info.value.file.endswith("x.solution.json")
    assert info.value.json_path == "$[0].frame"


# ---------------------------------------------------------------------------------------------
# Caps
# ---------------------------------------------------------------------------------------------


def test_grid_over_the_cell_cap_is_rejected_before_reading_rows():
    rows = ["." * 1000] * 1000  # one shared string: a million cells described cheaply
    data = {"format": 1, "world": {"size": [4000, 4000]}, "terrain": {"cell_size": 4, "rows": rows}}
    err = _error(data)
    assert err.json_path == "$.terrain.rows"
    assert "grid cells" in err.expected


def test_too_many_list_items_are_rejected(example):
    data = copy.deepcopy(example)
    data["solution"] = [{"frame": 0, "tap": [1, 1]}] * 10_001
    err = _error(data)
    assert err.json_path == "$.solution" and err.value == "<list of 10001>"
