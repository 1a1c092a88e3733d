"""The liquidplay level format: definitions, a hardened loader and the shipped JSON Schema.

``load_level(path)`` and ``parse_level(text_or_dict)`` return a validated, frozen
:class:`Level`; every rejection is a :class:`LevelError` with the file, the JSON path, the value,
what was expected and a hint. ``schema.json`` (JSON Schema draft 2020-12, see :func:`schema`)
describes the same format for editors and other tools; ``docs/levels.md`` documents every field.
"""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

from liquidplay.level.elements import (
    DEFAULT_FLUIDS,
    DEFAULT_LEGEND,
    DEFAULT_REACTIONS,
    MATERIAL_CODE,
    MATERIALS,
    BodyDef,
    BodyTrigger,
    DigAction,
    DrainDef,
    DuckDef,
    FieldDef,
    LevelFlock,
    FluidKindDef,
    FluidTrigger,
    GateDef,
    Level,
    PoolDef,
    ReactionDef,
    RulesDef,
    ShapeDef,
    LevelSpout,
    SwitchAction,
    SwitchDef,
    TapAction,
    TerrainDef,
    WorldDef,
)
from liquidplay.level.load import FORMAT_VERSION, LevelError, load_level, parse_level

__all__ = [
    "FORMAT_VERSION",
    "LevelError",
    "load_level",
    "parse_level",
    "schema",
    "default_levels_dir",
    "MATERIALS",
    "MATERIAL_CODE",
    "DEFAULT_LEGEND",
    "DEFAULT_FLUIDS",
    "DEFAULT_REACTIONS",
    "Level",
    "WorldDef",
    "TerrainDef",
    "FluidKindDef",
    "ReactionDef",
    "PoolDef",
    "LevelSpout",
    "DrainDef",
    "DuckDef",
    "FluidTrigger",
    "BodyTrigger",
    "SwitchAction",
    "SwitchDef",
    "ShapeDef",
    "BodyDef",
    "GateDef",
    "LevelFlock",
    "FieldDef",
    "RulesDef",
    "DigAction",
    "TapAction",
]


def schema() -> dict:
    """The level format's JSON Schema (draft 2020-12) as a dict, read from the package."""
    return json.loads(resources.files(__package__).joinpath("schema.json").read_text("utf-8"))


def default_levels_dir() -> Path:
    """The shipped levels: ``levels/`` at the top of a checkout, or ``liquidplay/levels/`` when installed."""
    package = Path(__file__).resolve().parent.parent
    for candidate in (package.parent / "levels", package / "levels"):
        if candidate.is_dir():
            return candidate
    return package.parent / "levels"
