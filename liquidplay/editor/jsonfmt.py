"""Level JSON as the shipped levels write it: two-space indent, short lists of numbers on one line."""

from __future__ import annotations

import json
import re

__all__ = ["format_level"]

# A list holding only numbers, strings of one token, booleans or null: written on one line.
_FLAT_LIST = re.compile(r"\[\s*((?:-?[\d.eE+-]+|true|false|null|\"[^\"\n]*\")(?:,\s*(?:-?[\d.eE+-]+|true|false|null|\"[^\"\n]*\"))*)\s*\]")


def format_level(data: dict) -> str:
    """``data`` as level JSON text ending in a newline (UTF-8, no ASCII escaping)."""
    text = json.dumps(data, indent=2, ensure_ascii=False)
    text = _FLAT_LIST.sub(lambda m: "[" + ", ".join(p.strip() for p in m.group(1).split(",")) + "]", text)
    return text + "\n"
