"""Parse and validate level files into :class:`~liquidplay.level.elements.Level` definitions.

Levels come from strangers, so the loader treats its input as hostile: sizes are capped before
anything is allocated (file bytes, nesting depth, grid cells, particles, agents, list and string
lengths), NaN / Infinity / overflowing numbers are refused, unknown keys are refused with the
closest valid key as a hint, and the only file it opens besides the level is a solution file that
must sit inside the level's folder. There is no eval, no pickle and no import driven by data.

Every rejection is a :class:`LevelError` naming the file, the JSON path of the offending value
(``$.switches[2].trigger.fluid.region``), the value (shortened), what was expected and a hint.
The work is split three ways: :mod:`~liquidplay.level.safe_json` decodes untrusted text,
:mod:`~liquidplay.level.reader` checks single values, :mod:`~liquidplay.level.sections` reads
each section into its definition.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Dict, Union

from liquidplay.level.elements import Level
from liquidplay.level.reader import Reader
from liquidplay.level.safe_json import (
    FORMAT_VERSION,
    MAX_AGENTS,
    MAX_DEPTH,
    MAX_FILE_BYTES,
    MAX_GRID_CELLS,
    MAX_POOL_PARTICLES,
    LevelError,
    Note,
    decode,
    max_depth_of_value,
    read_capped,
)
from liquidplay.level.sections import read_level

__all__ = [
    "LevelError",
    "load_level",
    "parse_level",
    "FORMAT_VERSION",
    "MAX_FILE_BYTES",
    "MAX_DEPTH",
    "MAX_GRID_CELLS",
    "MAX_POOL_PARTICLES",
    "MAX_AGENTS",
]


def parse_level(text_or_dict: Union[str, bytes, Dict[str, Any]], source: str = "<string>",
                base_dir: Union[str, os.PathLike, None] = None) -> Level:
    """Validate a level given as JSON text (str or bytes) or as an already-parsed dict.

    ``source`` names the input in error messages; ``base_dir`` is the folder a
    ``solution_file`` is looked up in (None: solution files are refused). Raises
    :class:`LevelError` for every invalid input and never anything else.
    """
    base = Path(base_dir) if base_dir is not None else None
    if isinstance(text_or_dict, (str, bytes)):
        raw = text_or_dict.encode("utf-8", "surrogatepass") if isinstance(text_or_dict, str) else text_or_dict
        if isinstance(text_or_dict, str) and len(text_or_dict) > MAX_FILE_BYTES:
            raise LevelError(source, "$", Note(f"<{len(text_or_dict)} characters>"),
                             f"at most {MAX_FILE_BYTES} bytes")
        data = decode(raw, source)
    else:
        data = text_or_dict
        if max_depth_of_value(data, MAX_DEPTH) > MAX_DEPTH:
            raise LevelError(source, "$", Note("<deeply nested value>"), f"nesting depth at most {MAX_DEPTH}")
    try:
        return read_level(Reader(source, base), data)
    except RecursionError:
        raise LevelError(source, "$", Note("<deeply nested value>"), f"nesting depth at most {MAX_DEPTH}") from None


def load_level(path: Union[str, os.PathLike]) -> Level:
    """Read, parse and validate the level file at ``path`` (size-capped before reading)."""
    p = Path(path)
    file = str(path)
    raw = read_capped(p, file)
    return parse_level(raw, source=file, base_dir=p.parent)
