"""Decoding untrusted level JSON: size and depth caps, finite numbers, unique keys, LevelError.

Levels come from strangers, so nothing here trusts its input: the file size is checked before
reading, bracket nesting is measured on the raw bytes before parsing, NaN / Infinity / overflowing
numbers and duplicate keys are refused by the decoder's hooks, and every rejection is a
:class:`LevelError` naming the file, the JSON path, the (shortened) value, what was expected and a
hint. There is no eval, no pickle and no import driven by data.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any, Dict, Iterable, List, Tuple

import numpy as np

from liquidplay.files import FileRefused, read_small_file

from liquidplay.ranges import SPOUT_COUNT

__all__ = [
    "FORMAT_VERSION",
    "MAX_FILE_BYTES",
    "MAX_DEPTH",
    "MAX_GRID_CELLS",
    "MAX_POOL_PARTICLES",
    "MAX_AGENTS",
    "MAX_SPOUT_COUNT",
    "MAX_STRING",
    "MISSING",
    "LevelError",
    "Note",
    "decode",
    "max_depth_of_value",
    "read_capped",
    "shorten",
]

FORMAT_VERSION = 1
MAX_FILE_BYTES = 2 * 1024 * 1024
"""Largest level or solution file, in bytes, checked before reading."""
MAX_DEPTH = 24
"""Deepest nesting of arrays/objects; the format itself needs 6."""
MAX_GRID_CELLS = 200_000
"""Largest terrain grid (rows × columns)."""
MAX_POOL_PARTICLES = 20_000
"""Largest particle count implied by all pools together (area / spacing²)."""
MAX_AGENTS = 2_000
"""Largest number of flock agents in a level."""
MAX_SPOUT_COUNT = int(SPOUT_COUNT.hi)
"""Largest finite particle count of one spout."""
MAX_STRING = 1000
"""Longest free-text string (description); names and ids are shorter."""

_VALUE_CHARS = 60
MISSING = object()


class Note(str):
    """A pre-rendered description of a value (``<3 MB>``) that LevelError shows as is."""


class LevelError(ValueError):
    """A level was rejected.

    Attributes: ``file`` (path or ``"<string>"``), ``json_path`` (``$.a.b[2]``), ``value`` (the
    offending value, shortened to ~60 characters), ``expected`` and ``hint`` (may be empty).
    """

    def __init__(self, file: str, json_path: str, value: Any, expected: str, hint: str = ""):
        self.file = str(file)
        self.json_path = json_path
        self.value = str(value) if isinstance(value, Note) else shorten(value)
        self.expected = expected
        self.hint = hint
        message = f"{self.file}: {json_path}: got {self.value}: expected {expected}"
        if hint:
            message += f" — hint: {hint}"
        super().__init__(message)

    def __reduce__(self):
        # Rebuild from the five fields so the error survives multiprocessing (check --jobs N).
        return (_rebuild_error, (self.file, self.json_path, self.value, self.expected, self.hint))


def _rebuild_error(file, json_path, value, expected, hint):
    err = LevelError.__new__(LevelError)
    err.file, err.json_path, err.value, err.expected, err.hint = file, json_path, value, expected, hint
    message = f"{file}: {json_path}: got {value}: expected {expected}"
    if hint:
        message += f" — hint: {hint}"
    ValueError.__init__(err, message)
    return err


def shorten(value: Any, limit: int = _VALUE_CHARS) -> str:
    """A JSON-like rendering of ``value`` cut to about ``limit`` characters.

    Walks at most a few levels and items, so a hostile 2 MB or deeply nested value costs little.
    """
    if value is MISSING:
        return "<missing>"
    parts: List[str] = []
    budget = [limit + 1]

    def emit(text: str) -> bool:
        parts.append(text)
        budget[0] -= len(text)
        return budget[0] > 0

    def walk(v: Any, depth: int) -> bool:
        if isinstance(v, bool) or v is None:
            return emit(json.dumps(v))
        if isinstance(v, (int, float)):
            if isinstance(v, int) and abs(v) > 10**30:
                return emit("<huge int>")
            return emit(repr(v) if isinstance(v, float) else str(v))
        if isinstance(v, str):
            return emit(json.dumps(v[: limit + 1]))
        if isinstance(v, (list, tuple)):
            if depth > 3:
                return emit("[...]")
            if not emit("["):
                return False
            for i, item in enumerate(v):
                if i and not emit(", "):
                    return False
                if not walk(item, depth + 1):
                    return False
            return emit("]")
        if isinstance(v, dict):
            if depth > 3:
                return emit("{...}")
            if not emit("{"):
                return False
            for i, (k, item) in enumerate(v.items()):
                if i and not emit(", "):
                    return False
                if not emit(json.dumps(str(k)[:limit]) + ": ") or not walk(item, depth + 1):
                    return False
            return emit("}")
        return emit(f"<{type(v).__name__}>")

    walk(value, 0)
    text = "".join(parts)
    if len(text) > limit:
        text = text[: limit - 1] + "…"
    return text


class _Reject(Exception):
    """Raised inside json hooks; turned into a LevelError at ``$`` by the caller."""

    def __init__(self, value: str, expected: str, hint: str):
        super().__init__(value)
        self.value, self.expected, self.hint = value, expected, hint


def _reject_constant(name: str):
    raise _Reject(name, "a finite number", "JSON has no NaN or Infinity; write a number")


def _parse_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise _Reject(text[:40], "a finite number", "the number overflows a 64-bit float")
    return value


def _parse_int(text: str) -> int:
    if len(text.lstrip("-")) > 19:
        raise _Reject(text[:40], "an integer of at most 19 digits", "use a smaller number")
    return int(text)


def _unique_keys(pairs: List[Tuple[str, Any]]) -> Dict[str, Any]:
    out: Dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise _Reject(json.dumps(key[:40]), "each key once per object", "remove the duplicate key")
        out[key] = value
    return out


# Unrolled "normal* (special normal*)*" form: one regex step per run of plain characters, not
# one alternation per character, so a 2 MB string literal costs milliseconds.
_STRING_RE = re.compile(rb'"[^"\\]*(?:\\.[^"\\]*)*"', re.S)


def _max_depth_of_text(raw: bytes) -> int:
    """Deepest bracket nesting outside string literals, without recursion (vectorised)."""
    stripped = _STRING_RE.sub(b'""', raw)
    codes = np.frombuffer(stripped, dtype=np.uint8)
    step = np.zeros(codes.shape, dtype=np.int32)
    step[(codes == ord("[")) | (codes == ord("{"))] = 1
    step[(codes == ord("]")) | (codes == ord("}"))] = -1
    if step.size == 0:
        return 0
    return int(np.cumsum(step).max(initial=0))


def max_depth_of_value(value: Any, cap: int) -> int:
    """Nesting depth of a Python JSON value, stopping once ``cap`` is exceeded (no recursion).

    Works on cyclic structures too: a cycle is infinitely deep, so the walk stops at the cap.
    """
    deepest = 0
    stack = [(value, 1)]
    while stack:
        v, depth = stack.pop()
        if isinstance(v, dict):
            children: Iterable[Any] = v.values()
        elif isinstance(v, (list, tuple)):
            children = v
        else:
            continue
        deepest = max(deepest, depth)
        if deepest > cap:
            return deepest
        stack.extend((child, depth + 1) for child in children)
    return deepest


_TOKEN_RE = re.compile(r'"(?:[^"\\]|\\.)*"|-?Infinity|NaN|-?(?:\d+)(?:\.\d+)?(?:[eE][-+]?\d+)?|true|false|null|[\[\]{}:,]',
                       re.S)


def _locate(text: str, reject: "_Reject") -> Tuple[str, int, int]:
    """JSON path, line and column of the token a decoder hook refused (the first NaN/Infinity,
    overflowing number or repeated key), found by a second, path-tracking scan of the text.

    Only runs on the error path. Iterative (no recursion), one regex step per token."""
    stack: List[list] = []  # [kind, key or index, seen keys, expecting a key]
    path: List[Any] = []

    def where() -> str:
        out = "$"
        for p in path:
            out += f"[{p}]" if isinstance(p, int) else (f".{p}" if re.fullmatch(r"[A-Za-z_]\w*", p) else
                                                        f"[{json.dumps(p)}]")
        return out

    def position(offset: int) -> Tuple[int, int]:
        line = text.count("\n", 0, offset) + 1
        return line, offset - (text.rfind("\n", 0, offset) + 1) + 1

    for m in _TOKEN_RE.finditer(text):
        tok = m.group(0)
        top = stack[-1] if stack else None
        if tok in "[{":
            if top is not None and top[0] == "list":
                path.append(top[1])
            stack.append(["list", 0, None, False] if tok == "[" else ["dict", None, set(), True])
        elif tok in "]}":
            stack.pop()
            if stack and (stack[-1][0] == "list" or stack[-1][1] is not None):
                if path:
                    path.pop()
        elif tok == ",":
            if top is not None and top[0] == "list":
                top[1] += 1
            elif top is not None:
                top[3] = True
        elif tok == ":":
            pass
        elif top is not None and top[0] == "dict" and top[3]:
            key = json.loads(tok) if tok.startswith('"') else tok
            if key in top[2]:
                return where() + (f".{key}" if re.fullmatch(r"[A-Za-z_]\w*", str(key)) else
                                  f"[{json.dumps(key)}]"), *position(m.start())
            top[2].add(key)
            top[1], top[3] = key, False
            path.append(key)
        else:
            bad = tok in ("NaN", "Infinity", "-Infinity")
            if not bad and tok[0] in "-0123456789":
                if any(c in tok for c in ".eE"):
                    bad = not math.isfinite(float(tok))
                else:
                    bad = len(tok.lstrip("-")) > 19
            if bad:
                if top is not None and top[0] == "list":
                    path.append(top[1])
                return where(), *position(m.start())
            if top is not None and top[0] == "dict":
                path.pop()
    return "$", 1, 1


def decode(raw: bytes, file: str) -> Any:
    if len(raw) > MAX_FILE_BYTES:
        raise LevelError(file, "$", Note(f"<{len(raw)} bytes>"), f"at most {MAX_FILE_BYTES} bytes",
                         "levels are small; describe terrain with rows of characters")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise LevelError(file, "$", Note(f"<byte 0x{raw[exc.start]:02x} at offset {exc.start}>"),
                         "UTF-8 text", "save the file as UTF-8") from None
    depth = _max_depth_of_text(raw)
    if depth > MAX_DEPTH:
        raise LevelError(file, "$", Note(f"<nesting depth {depth}>"), f"nesting depth at most {MAX_DEPTH}",
                         "the level format needs only a few levels of nesting")
    try:
        return json.loads(text, parse_constant=_reject_constant, parse_float=_parse_float,
                          parse_int=_parse_int, object_pairs_hook=_unique_keys)
    except _Reject as exc:
        where, line, col = _locate(text, exc)
        raise LevelError(file, where, Note(f"<{exc.value}> at line {line} column {col}"), exc.expected,
                         exc.hint) from None
    except json.JSONDecodeError as exc:
        raise LevelError(file, "$", Note(f"<line {exc.lineno} column {exc.colno}>"), "valid JSON",
                         _syntax_hint(exc)) from None
    except (RecursionError, ValueError) as exc:
        # The text pre-scan bounds depth, but keep the guarantee even if it were bypassed.
        raise LevelError(file, "$", Note("<unparsable>"), "valid JSON", type(exc).__name__) from None


def _syntax_hint(exc: json.JSONDecodeError) -> str:
    """json's own message, made to stand alone (``Unterminated string starting at`` names no
    place), and the text around the column with ``^`` at it, so that a missing comma or quote
    is found without counting columns."""
    if not exc.doc.strip():
        return "the file is empty"
    msg = exc.msg
    if msg.endswith(" starting at"):
        msg = msg[: -len(" starting at")] + " that starts at ^"
    elif msg.endswith(" at"):
        msg += " ^"
    lines = exc.doc.splitlines()
    line = lines[exc.lineno - 1] if exc.lineno <= len(lines) else ""
    col = exc.colno - 1
    lo, hi = max(0, col - 30), col + 30
    excerpt = ("…" if lo else "") + line[lo:col] + "^" + line[col:hi] + ("…" if len(line) > hi else "")
    if not line[:col].strip() and exc.lineno > 1:
        # At the start of a line the fault is often the end of the one before (a missing comma).
        prev = lines[exc.lineno - 2].rstrip()
        excerpt = ("…" if len(prev) > 30 else "") + prev[-30:].lstrip() + " ⏎ " + excerpt.strip()
    return f"{msg}: {excerpt.strip()}"


def read_capped(path: Path, file: str, limit: int = MAX_FILE_BYTES) -> bytes:
    """The bytes of the regular file at ``path``, refused (LevelError) past ``limit`` bytes, or
    when it is a FIFO, a device or a folder (``liquidplay.files.read_small_file``: checked before
    reading, without blocking)."""
    try:
        return read_small_file(path, limit)
    except FileRefused as exc:
        if "regular" in exc.reason:
            raise LevelError(file, "$", Note("<not a regular file>"), "a regular file", exc.reason) from None
        raise LevelError(file, "$", Note(f"<{exc.reason}>"), f"at most {limit} bytes",
                         "levels are small; describe terrain with rows of characters") from None
    except OSError as exc:
        raise LevelError(file, "$", Note("<unreadable>"), "a readable file", exc.strerror or str(exc)) from None

