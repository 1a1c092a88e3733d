"""Where each ranged setting of the level format sits in ``schema.json``, and the schema rewritten from it.

The ranges themselves live on the element fields (:func:`liquidplay.ranges.bounded`); this
table says which schema property states each one. :func:`sync_schema` writes the ranges into
the schema (``python -m liquidplay.level.settings`` rewrites ``schema.json``), and
``tests/test_ranges.py`` fails when the shipped schema or ``docs/levels.md`` disagree with a range.

A schema location is a tuple of steps from the schema root: a property name, ``"[]"`` (the
items of an array), or ``"type=fan"`` (the ``oneOf`` branch whose ``type`` is the constant
``fan``). ``$ref`` links, a nullable ``oneOf`` and an array of numbers (each item in range) are
followed automatically.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Iterator, Tuple

from liquidplay.level.elements import (
    BodyDef,
    DigAction,
    DrainDef,
    DuckDef,
    FieldDef,
    FluidKindDef,
    FluidTrigger,
    GateDef,
    LevelFlock,
    LevelSpout,
    PoolDef,
    ReactionDef,
    TerrainDef,
    WorldDef,
)
from liquidplay.ranges import Range, range_of

__all__ = ["LEVEL_SETTINGS", "schema_nodes", "sync_schema", "setting_range"]

_P = "properties"

LEVEL_SETTINGS: Tuple[Tuple[Tuple[str, ...], type, str], ...] = (
    (("world", "size"), WorldDef, "size"),
    (("world", "gravity"), WorldDef, "gravity"),
    (("world", "spacing"), WorldDef, "spacing"),
    (("world", "seed"), WorldDef, "seed"),
    (("world", "time_limit"), WorldDef, "time_limit"),
    (("world", "par_time"), WorldDef, "par_time"),
    (("terrain", "cell_size"), TerrainDef, "cell_size"),
    (("fluids", "[]", "gravity_scale"), FluidKindDef, "gravity_scale"),
    (("fluids", "[]", "color"), FluidKindDef, "color"),
    (("fluids", "[]", "lifetime"), FluidKindDef, "lifetime"),
    (("fluids", "[]", "color_mixing"), FluidKindDef, "color_mixing"),
    (("fluids", "[]", "viscosity"), FluidKindDef, "viscosity"),
    (("fluids", "[]", "tension"), FluidKindDef, "tension"),
    (("fluids", "[]", "grain_friction"), FluidKindDef, "grain_friction"),
    (("fluids", "[]", "density"), FluidKindDef, "density"),
    (("pools", "[]", "stiffness"), PoolDef, "stiffness"),
    (("pools", "[]", "damping"), PoolDef, "damping"),
    (("reactions", "[]", "chance"), ReactionDef, "chance"),
    (("spouts", "[]", "rate"), LevelSpout, "rate"),
    (("spouts", "[]", "speed"), LevelSpout, "speed"),
    (("spouts", "[]", "angle"), LevelSpout, "angle"),
    (("spouts", "[]", "spread"), LevelSpout, "spread"),
    (("spouts", "[]", "count"), LevelSpout, "count"),
    (("drains", "[]", "amount"), DrainDef, "amount"),
    (("ducks", "[]", "radius"), DuckDef, "radius"),
    (("ducks", "[]", "amount"), DuckDef, "amount"),
    (("bodies", "[]", "angle"), BodyDef, "angle"),
    (("bodies", "[]", "density"), BodyDef, "density"),
    (("bodies", "[]", "friction"), BodyDef, "friction"),
    (("bodies", "[]", "elasticity"), BodyDef, "elasticity"),
    (("bodies", "[]", "motor_rate"), BodyDef, "motor_rate"),
    (("gates", "[]", "body", "angle"), BodyDef, "angle"),
    (("gates", "[]", "body", "friction"), BodyDef, "friction"),
    (("gates", "[]", "body", "elasticity"), BodyDef, "elasticity"),
    (("gates", "[]", "speed"), GateDef, "speed"),
    (("flocks", "[]", "count"), LevelFlock, "count"),
    (("fields", "[]", "type=uniform", "speed"), FieldDef, "speed"),
    (("fields", "[]", "type=uniform", "direction"), FieldDef, "direction"),
    (("fields", "[]", "type=vortex", "strength"), FieldDef, "strength"),
    (("fields", "[]", "type=source", "core_radius"), FieldDef, "core_radius"),
    (("fields", "[]", "type=sink", "core_radius"), FieldDef, "core_radius"),
    (("fields", "[]", "type=vortex", "core_radius"), FieldDef, "core_radius"),
    (("fields", "[]", "type=fan", "speed"), FieldDef, "speed"),
    (("fields", "[]", "type=fan", "direction"), FieldDef, "direction"),
    (("fields", "[]", "type=fan", "spread"), FieldDef, "spread"),
    (("fields", "[]", "type=fan", "range"), FieldDef, "range"),
    (("fields", "[]", "type=fan", "falloff"), FieldDef, "falloff"),
    (("switches", "[]", "trigger", "#0", "fluid", "amount"), FluidTrigger, "amount"),
    (("solution", "[]", "#0", "frame"), DigAction, "frame"),
    (("solution", "[]", "#0", "dig", "radius"), DigAction, "radius"),
    (("solution", "[]", "#1", "frame"), DigAction, "frame"),
)
"""(schema location, element class, field name) for every ranged setting a level file has."""


def setting_range(cls: type, name: str) -> Range:
    """The Range of a level setting: the element field's, in the level file's units."""
    return range_of(cls, name)


def _deref(schema: dict, node: dict) -> dict:
    while "$ref" in node:
        ref = node["$ref"]
        if not ref.startswith("#/"):
            raise ValueError(f"only local $ref links are followed, got {ref!r}")
        target: Any = schema
        for part in ref[2:].split("/"):
            target = target[part]
        node = target
    return node


def _leaf(schema: dict, node: dict) -> dict:
    """The node that carries the numeric keywords: through refs, nullable oneOf and number arrays."""
    node = _deref(schema, node)
    if "oneOf" in node:
        branches = [b for b in node["oneOf"] if _deref(schema, b).get("type") != "null"]
        if len(branches) == 1:
            node = _deref(schema, branches[0])
    if node.get("type") == "array" and "items" in node:
        node = _deref(schema, node["items"])
    return node


def _step(schema: dict, node: dict, step: str) -> dict:
    node = _deref(schema, node)
    if step == "[]":
        return _deref(schema, node["items"])
    if step.startswith("#"):
        return _deref(schema, node["oneOf"][int(step[1:])])
    if step.startswith("type="):
        want = step[5:]
        for branch in node["oneOf"]:
            branch = _deref(schema, branch)
            if branch.get(_P, {}).get("type", {}).get("const") == want:
                return branch
        raise KeyError(step)
    return _deref(schema, node[_P][step])


def schema_nodes(schema: dict) -> Iterator[Tuple[Tuple[str, ...], dict, Range]]:
    """(location, schema node with the numeric keywords, the setting's Range) for each setting."""
    for where, cls, name in LEVEL_SETTINGS:
        node = schema
        for step in where:
            node = _step(schema, node, step)
        yield where, _leaf(schema, node), setting_range(cls, name)


_RANGE_KEYS = ("minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum")


def sync_schema(schema: dict) -> dict:
    """Write every setting's Range into ``schema`` in place (and return it)."""
    for _, node, rng in schema_nodes(schema):
        wanted = rng.json_schema()
        for key in _RANGE_KEYS:
            if key not in wanted:
                node.pop(key, None)
        node.update(wanted)  # keys already present keep their place: a small diff
    return schema


if __name__ == "__main__":
    path = Path(__file__).with_name("schema.json")
    data = sync_schema(json.loads(path.read_text("utf-8")))
    path.write_text(json.dumps(data, indent=1, ensure_ascii=False) + "\n", "utf-8")
    print(f"wrote the ranges of {len(LEVEL_SETTINGS)} settings into {path}")
