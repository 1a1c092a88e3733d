"""The typed value reader the level parsers share: objects, lists, numbers, ids, points, regions.

A :class:`Reader` holds the validation state of one level (its file name, the world size, the ids
seen so far, the fluid names) and checks one JSON value at a time: each method takes the value's
JSON path and the value, and returns a clean Python value or raises a :class:`LevelError` with
that path, what was expected and, where one is close, the valid name as a hint.
"""

from __future__ import annotations

import difflib
import json
import math
import re
from pathlib import Path
from typing import Any, Dict, Optional, Sequence, Tuple

from liquidplay.level.elements import DEFAULT_FLUIDS
from liquidplay.level.safe_json import MISSING, LevelError, Note
from liquidplay.ranges import Range

__all__ = ["ID_RE", "Reader", "as_float", "key_path"]

ID_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_\-]{0,39}\Z")
"""An id or fluid name: a letter or _, then up to 39 letters, digits, _ or -."""


def key_path(path: str, key: str) -> str:
    if re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", key):
        return f"{path}.{key}"
    return f"{path}[{json.dumps(key[:40])}]"


def as_float(value: Any) -> Optional[float]:
    """``value`` as a finite float, or None (bools, non-numbers, NaN, inf and huge ints)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    try:
        v = float(value)
    except OverflowError:
        return None
    return v if math.isfinite(v) else None



class Reader:
    """Validation state for one level: the file name, the world bounds, the ids seen."""

    def __init__(self, file: str, base_dir: Optional[Path]):
        self.file = file
        self.base_dir = base_dir
        self.world_size: Tuple[float, float] = (8192.0, 8192.0)
        self.ids: Dict[str, str] = {}
        self.fluid_names: Tuple[str, ...] = tuple(k.name for k in DEFAULT_FLUIDS)

    def fail(self, path: str, value: Any, expected: str, hint: str = ""):
        raise LevelError(self.file, path, value, expected, hint)

    # -- structure ----------------------------------------------------------------------------
    def obj(self, path: str, value: Any, required: Sequence[str], optional: Sequence[str],
            what: str) -> Dict[str, Any]:
        if not isinstance(value, dict):
            self.fail(path, value, f"an object ({what})")
        allowed = list(required) + list(optional)
        for key in value:
            if not isinstance(key, str):
                self.fail(path, key, "string keys")
            if key not in allowed:
                close = difflib.get_close_matches(key, allowed, n=1, cutoff=0.6)
                hint = f"did you mean {close[0]!r}?" if close else f"valid keys: {', '.join(allowed)}"
                self.fail(key_path(path, key), key, f"a key of {what}", hint)
        for key in required:
            if key not in value:
                self.fail(key_path(path, key), MISSING, f"the required key {key!r} of {what}")
        return value

    def list(self, path: str, value: Any, what: str, lo: int = 0, hi: int = 64) -> list:
        if not isinstance(value, list):
            self.fail(path, value, f"a list of {what}")
        if not lo <= len(value) <= hi:
            self.fail(path, Note(f"<list of {len(value)}>"), f"{lo} to {hi} {what}")
        return value

    # -- scalars ------------------------------------------------------------------------------
    def number(self, path: str, value: Any, lo: float, hi: float, *, lo_open: bool = False,
               what: str = "a number", hint: str = "") -> float:
        v = as_float(value)
        if v is None or v > hi or v < lo or (lo_open and v == lo):
            self.fail(path, value, f"{what} in {'(' if lo_open else '['}{lo:g}, {hi:g}]", hint)
        return v

    def setting(self, path: str, value: Any, rng: Range, hint: str = "") -> float:
        """A number inside ``rng`` (an integer if the range says so); the message gives the unit."""
        if rng.integer:
            return self.integer(path, value, int(rng.lo), int(rng.hi), hint)
        v = as_float(value)
        if v is None or not rng.contains(v):
            self.fail(path, value, f"{rng.unit} in {rng.interval()}", hint)
        return v

    def integer(self, path: str, value: Any, lo: int, hi: int, hint: str = "") -> int:
        if isinstance(value, float) and value.is_integer() and abs(value) < 2**53:
            value = int(value)
        if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
            self.fail(path, value, f"an integer in [{lo}, {hi}]", hint)
        return int(value)

    def boolean(self, path: str, value: Any) -> bool:
        if not isinstance(value, bool):
            self.fail(path, value, "true or false")
        return value

    def string(self, path: str, value: Any, max_len: int = 80) -> str:
        if not isinstance(value, str):
            self.fail(path, value, f"a string of at most {max_len} characters")
        if len(value) > max_len:
            self.fail(path, value, f"a string of at most {max_len} characters")
        return value

    def choice(self, path: str, value: Any, options: Sequence[str], what: str) -> str:
        if not isinstance(value, str) or value not in options:
            close = difflib.get_close_matches(value, options, n=1) if isinstance(value, str) else []
            hint = f"did you mean {close[0]!r}?" if close else ""
            self.fail(path, value, f"{what}: one of {', '.join(options)}", hint)
        return value

    def new_id(self, path: str, value: Any, kind: str) -> str:
        if not isinstance(value, str) or not ID_RE.match(value):
            self.fail(path, value, "an id: a letter or _, then letters, digits, _ or -, ≤ 40 chars")
        if value in self.ids:
            self.fail(path, value, "an id not used before",
                      f"{value!r} is already the id of a {self.ids[value]}")
        self.ids[value] = kind
        return value

    def ref(self, path: str, value: Any, kinds: Sequence[str], what: str) -> str:
        if not isinstance(value, str):
            self.fail(path, value, f"the id of a {what}")
        if self.ids.get(value) not in kinds:
            known = sorted(k for k, v in self.ids.items() if v in kinds)
            close = difflib.get_close_matches(value, known, n=1)
            if close:
                hint = f"did you mean {close[0]!r}?"
            else:
                hint = f"known {what} ids: {', '.join(known[:8])}" if known else f"the level has no {what}"
            self.fail(path, value, f"the id of a {what}", hint)
        return value

    def fluid(self, path: str, value: Any) -> str:
        return self.choice(path, value, self.fluid_names, "a fluid")

    def fluids(self, path: str, value: Any, lo: int = 1) -> Tuple[str, ...]:
        items = self.list(path, value, "fluid names", lo, 16)
        out = tuple(self.fluid(f"{path}[{i}]", v) for i, v in enumerate(items))
        if len(set(out)) != len(out):
            self.fail(path, value, "each fluid once")
        return out

    # -- geometry -----------------------------------------------------------------------------
    def vec2(self, path: str, value: Any, lo: float = -1e5, hi: float = 1e5,
             what: str = "2 numbers [x, y]") -> Tuple[float, float]:
        if not isinstance(value, list) or len(value) != 2 or any(as_float(v) is None for v in value):
            self.fail(path, value, what)
        x = self.number(f"{path}[0]", value[0], lo, hi)
        y = self.number(f"{path}[1]", value[1], lo, hi)
        return (x, y)

    def point(self, path: str, value: Any) -> Tuple[float, float]:
        """A point that must lie inside the world rectangle."""
        x, y = self.vec2(path, value)
        w, h = self.world_size
        if not (0.0 <= x <= w and 0.0 <= y <= h):
            self.fail(path, value, f"a point inside the world [0, {w:g}] × [0, {h:g}]")
        return (x, y)

    def box(self, path: str, value: Any) -> Tuple[float, float, float, float]:
        """A region ``[x0, y0, x1, y1]`` inside the world with x0 < x1, y0 < y1."""
        if (not isinstance(value, list) or len(value) != 4
                or any(as_float(v) is None for v in value)):
            self.fail(path, value, "4 numbers [x0, y0, x1, y1]",
                      "a region is its top-left and bottom-right corners in px")
        x0, y0, x1, y1 = (float(v) for v in value)
        if not (x0 < x1 and y0 < y1):
            self.fail(path, value, "x0 < x1 and y0 < y1", "y grows downward: y0 is the top edge")
        w, h = self.world_size
        if x0 < 0 or y0 < 0 or x1 > w or y1 > h:
            self.fail(path, value, f"a region inside the world [0, {w:g}] × [0, {h:g}]")
        return (x0, y0, x1, y1)

