"""The level being edited: its JSON data, undo/redo, element operations, validation and saving.

The document is the level's JSON object itself (what ``load_level`` reads), so whatever the editor
does is expressible in the format and nothing is lost on save. Every change goes through
:meth:`LevelDocument.change`, which snapshots the data for undo. Property edits are tried on a
copy and parsed with the loader: a value outside the range docs/levels.md gives is refused with
the loader's own message, so the ranges are enforced by the one place that defines them.

No pygame here: the document is tested and used headlessly.
"""

from __future__ import annotations

import copy
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Optional

import numpy as np

from liquidplay.editor.jsonfmt import format_level
from liquidplay.level import LevelError, load_level, parse_level

__all__ = ["LevelDocument", "Problem", "ELEMENT_SECTIONS", "new_level", "element_anchor", "snap", "MAX_UNDO"]

MAX_UNDO = 200
"""Snapshots kept for undo."""

ELEMENT_SECTIONS = ("pools", "spouts", "drains", "ducks", "switches", "gates", "bodies", "flocks", "fields")
"""Level sections whose items the editor places, moves, rotates, deletes and edits."""


def new_level(size=(800, 600), cell_size: float = 2) -> dict:
    """An empty world: sky only, no elements (not loadable until it has a goal and fluid)."""
    return {
        "format": 1, "name": "New level", "description": "",
        "world": {"size": [size[0], size[1]], "gravity": [0, 980], "spacing": 6, "seed": 1,
                  "time_limit": 60, "par_time": 20},
        "terrain": {"cell_size": cell_size, "shapes": []},
    }


def _templates(x: float, y: float, ids: Callable[[str], str]) -> dict:
    """A valid new element of each section centred at (x, y) px."""
    return {
        "pools": {"fluid": "water", "box": [x - 40, y - 30, x + 40, y + 30]},
        "spouts": {"id": ids("spout"), "position": [x, y], "fluid": "water", "rate": 8, "speed": 150,
                   "angle": 90, "spread": 10, "count": 200},
        "drains": {"id": ids("drain"), "box": [x - 40, y - 25, x + 40, y + 25], "accepts": ["water"],
                   "amount": 50},
        "ducks": {"id": ids("duck"), "position": [x, y], "radius": 16},
        "switches": {"id": ids("switch"),
                     "trigger": {"fluid": {"region": [x - 20, y - 20, x + 20, y + 20], "amount": 5}},
                     "actions": []},
        "gates": {"id": ids("gate"), "body": {"shape": {"box": [80, 12]}},
                  "path": [[x, y], [x, y - 60]], "speed": 60},
        "bodies": {"id": ids("body"), "type": "dynamic", "shape": {"box": [30, 30]}, "position": [x, y],
                   "density": 0.5},
        "flocks": {"id": ids("flock"), "kind": "fish", "count": 10,
                   "region": [x - 40, y - 30, x + 40, y + 30]},
        "fields": {"id": ids("field"), "type": "fan", "position": [x, y], "direction": 0, "speed": 300,
                   "spread": 40, "range": 300},
    }


_ANGLE_KEY = {"bodies": "angle", "spouts": "angle", "gates": "angle", "fields": "direction"}


@dataclass
class Problem:
    """One validation problem: the JSON path, the message and where to show it (px, or None)."""

    json_path: str
    message: str
    position: Optional[tuple[float, float]]


def _points_of(value: Any, key: str = "") -> list:
    """The point-like lists inside an element: ``[x, y]`` points and ``[x0, y0, x1, y1]`` boxes."""
    out = []
    if isinstance(value, dict):
        for k, v in value.items():
            if k not in ("shape", "body"):  # shapes are relative to their body: never moved
                out += _points_of(v, k)
    elif isinstance(value, list):
        nums = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
        if nums and key in ("position", "box", "region", "goal", "circle") and len(value) in (2, 3, 4):
            out.append((key, value))
        elif key == "path":
            out += [("position", p) for p in value if isinstance(p, list) and len(p) == 2]
        else:
            for v in value:
                out += _points_of(v, key)
    return out


def element_anchor(item: dict) -> Optional[tuple[float, float]]:
    """Where an element sits on the map (px): its position, or its box / region / path centre."""
    pts = _points_of(item)
    for key, v in pts:
        if key == "position":
            return (float(v[0]), float(v[1]))
    for key, v in pts:
        if len(v) == 4:
            return ((v[0] + v[2]) / 2.0, (v[1] + v[3]) / 2.0)
        if key == "circle":
            return (float(v[0]), float(v[1]))
    return None


def _resolve(data: Any, json_path: str) -> list:
    """The chain of values along ``$.a.b[2]``-style path (as far as it resolves)."""
    import re

    chain = [data]
    for name, index in re.findall(r"\.([A-Za-z_][A-Za-z0-9_]*)|\[(\d+)\]", json_path):
        cur = chain[-1]
        try:
            cur = cur[name] if name else cur[int(index)]
        except (KeyError, IndexError, TypeError):
            break
        chain.append(cur)
    return chain


class LevelDocument:
    """A level's JSON data with undo/redo, element editing, validation and atomic saving."""

    def __init__(self, data: Optional[dict] = None, path: Optional[Path] = None) -> None:
        self.data = new_level() if data is None else data
        self.path = None if path is None else Path(path)
        self._undo: list[dict] = []
        self._redo: list[dict] = []
        #: Incremented on every change (undo and redo included): views cache on it.
        self.version = 0
        #: True when the data differs from the file last loaded or saved.
        self.dirty = False

    @classmethod
    def open(cls, path) -> "LevelDocument":
        """The level file at ``path``, or a new empty world to be saved there if it does not exist."""
        import json

        p = Path(path)
        if not p.exists():
            return cls(new_level(), p)
        load_level(p)  # refuse to edit what the game would refuse to load
        return cls(json.loads(p.read_text(encoding="utf-8")), p)

    @property
    def base_dir(self) -> Optional[Path]:
        return None if self.path is None else self.path.parent

    # -- history -------------------------------------------------------------------------------
    def change(self, fn: Callable[[dict], Any]) -> Any:
        """Apply ``fn(data)`` (which edits the data in place) as one undoable step."""
        before = copy.deepcopy(self.data)
        result = fn(self.data)
        self._undo.append(before)
        del self._undo[:-MAX_UNDO]
        self._redo.clear()
        self._touch()
        return result

    def undo(self) -> bool:
        if not self._undo:
            return False
        self._redo.append(self.data)
        self.data = self._undo.pop()
        self._touch()
        return True

    def redo(self) -> bool:
        if not self._redo:
            return False
        self._undo.append(self.data)
        self.data = self._redo.pop()
        self._touch()
        return True

    def _touch(self) -> None:
        self.version += 1
        self.dirty = True

    # -- terrain -------------------------------------------------------------------------------
    def add_terrain_shape(self, shape: dict) -> None:
        """Append a terrain shape (JSON form: box / circle / polygon / polyline with a material)."""
        self.change(lambda d: d["terrain"].setdefault("shapes", []).append(shape))

    def terrain_grid(self) -> np.ndarray:
        """The composed material grid of the current terrain (rows, cols) uint8."""
        probe = {"format": 1, "world": self.data["world"], "terrain": self.data["terrain"],
                 "pools": [{"fluid": "water", "box": [0, 0, 1, 1]}],
                 "drains": [{"id": "_probe", "box": [0, 0, 1, 1]}]}
        return parse_level(probe, source=self._source(), base_dir=self.base_dir).terrain.grid()

    # -- elements ------------------------------------------------------------------------------
    def items(self):
        """Every element as ``(section, index, item)``."""
        for section in ELEMENT_SECTIONS:
            for i, item in enumerate(self.data.get(section, [])):
                yield section, i, item

    def new_id(self, stem: str) -> str:
        used = {str(item.get("id")) for _, _, item in self.items() if isinstance(item, dict)}
        k = 1
        while f"{stem}{k}" in used:
            k += 1
        return f"{stem}{k}"

    def add_element(self, section: str, at: tuple[float, float]) -> int:
        """Place a new element of ``section`` at ``at`` (px); returns its index."""
        if section not in ELEMENT_SECTIONS:
            raise ValueError(f"unknown element section {section!r}; choose from {ELEMENT_SECTIONS}")
        item = _templates(float(at[0]), float(at[1]), self.new_id)[section]
        if section == "switches":
            # A switch needs something to act on: the first gate, else spout, else field.
            for target, action in (("gates", "open_gate"), ("spouts", "toggle_spout"), ("fields", "toggle_field")):
                if self.data.get(target):
                    item["actions"] = [{action: self.data[target][0]["id"]}]
                    break
            else:
                raise ValueError("place a gate, spout or field first: a switch needs something to switch")
        self._clamp_inside(item)

        def add(d):
            d.setdefault(section, []).append(item)
            return len(d[section]) - 1

        return self.change(add)

    def delete_element(self, section: str, index: int) -> None:
        def delete(d):
            del d[section][index]
            if not d[section]:
                del d[section]

        self.change(delete)

    def move_element(self, section: str, index: int, dx: float, dy: float) -> None:
        """Translate every point, box and path of the element by (dx, dy) px."""
        def move(d):
            for key, v in _points_of(d[section][index]):
                if key == "circle":
                    v[0] += dx
                    v[1] += dy
                elif len(v) == 4:
                    v[0] += dx
                    v[1] += dy
                    v[2] += dx
                    v[3] += dy
                else:
                    v[0] += dx
                    v[1] += dy
            self._round(d[section][index])

        self.change(move)

    def rotate_element(self, section: str, index: int, degrees: float) -> bool:
        """Turn the element by ``degrees``: a body's or spout's ``angle``, a field's ``direction``,
        a gate's body angle. False (nothing changes) for elements without a direction."""
        key = _ANGLE_KEY.get(section)
        if key is None:
            return False

        def rotate(d):
            holder = d[section][index]
            if section == "gates":
                holder = holder["body"]
            a = float(holder.get(key, 0.0)) + degrees
            holder[key] = round(((a + 180.0) % 360.0) - 180.0, 3)

        self.change(rotate)
        return True

    def set_property(self, section: str, index: int, key: str, value: Any) -> Optional[str]:
        """Set ``key`` of the element to ``value`` if the level still loads; else return why not.

        Only errors at this element's own JSON path refuse the value (a level that is still
        incomplete elsewhere, e.g. without a drain yet, does not block editing).
        """
        trial = copy.deepcopy(self.data)
        trial[section][index][key] = value
        err = self._error(trial)
        if err is not None and err.json_path.startswith(f"$.{section}[{index}]"):
            return f"{err.json_path}: expected {err.expected}" + (f" — {err.hint}" if err.hint else "")
        self.change(lambda d: d[section][index].__setitem__(key, value))
        return None

    def set_solution(self, actions: list) -> None:
        """Store recorded actions (JSON form) as the level's inline solution."""
        def store(d):
            d.pop("solution_file", None)
            d["solution"] = actions

        self.change(store)

    def _clamp_inside(self, item: dict) -> None:
        w, h = self.data["world"]["size"]
        for key, v in _points_of(item):
            if len(v) == 4:
                bw, bh = v[2] - v[0], v[3] - v[1]
                v[0] = min(max(v[0], 0.0), w - bw)
                v[1] = min(max(v[1], 0.0), h - bh)
                v[2], v[3] = v[0] + bw, v[1] + bh
            else:
                v[0] = min(max(v[0], 0.0), w)
                v[1] = min(max(v[1], 0.0), h)
        self._round(item)

    @staticmethod
    def _round(item: dict) -> None:
        for _, v in _points_of(item):
            for i, c in enumerate(v):
                v[i] = round(float(c), 2)

    # -- validation and saving -----------------------------------------------------------------
    def _source(self) -> str:
        return str(self.path) if self.path is not None else "<new level>"

    def _error(self, data: dict) -> Optional[LevelError]:
        try:
            parse_level(data, source=self._source(), base_dir=self.base_dir)
        except LevelError as exc:
            return exc
        return None

    def validate(self, run: bool = False, soak_seconds: float = 5.0) -> list[Problem]:
        """Problems of the current data: the loader's error, and with ``run`` the checks of
        ``liquidplay check`` (no-input run, the recorded solution, a short soak)."""
        err = self._error(self.data)
        if err is not None:
            message = f"got {err.value}: expected {err.expected}" + (f" ({err.hint})" if err.hint else "")
            return [Problem(err.json_path, message, self._place(err.json_path))]
        if not run:
            return []
        from liquidplay.check import check_level

        # The checker reads files: a copy goes beside the level so its terrain image resolves.
        folder = self.base_dir if self.base_dir is not None and self.base_dir.is_dir() else None
        with tempfile.TemporaryDirectory() as tmp:
            fd, name = tempfile.mkstemp(prefix=".liquidplay-check-", suffix=".json", dir=folder or tmp)
            try:
                with os.fdopen(fd, "w", encoding="utf-8") as fh:
                    fh.write(format_level(self.data))
                report = check_level(name, soak_seconds=soak_seconds)
            finally:
                os.unlink(name)
        return [Problem("$.solution" if "solution" in m else "$", m, self._place_problem())
                for m in report.problems]

    def _place(self, json_path: str) -> Optional[tuple[float, float]]:
        for value in reversed(_resolve(self.data, json_path)):
            if isinstance(value, dict):
                p = element_anchor(value)
                if p is not None:
                    return p
            if isinstance(value, list) and len(value) in (2, 4) and all(
                    isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
                return (float(value[0]), float(value[1])) if len(value) == 2 else \
                    ((value[0] + value[2]) / 2.0, (value[1] + value[3]) / 2.0)
        return None

    def _place_problem(self) -> Optional[tuple[float, float]]:
        """Where a run-time problem shows: at the first drain (the goal the run is about)."""
        drains = self.data.get("drains") or []
        return element_anchor(drains[0]) if drains else None

    def save(self, path=None) -> Path:
        """Write the level atomically (temp file + rename) after ``load_level`` accepted it.

        Raises :class:`LevelError` (and writes nothing) when the level would not load; the old
        file stays intact whatever fails.
        """
        target = Path(path) if path is not None else self.path
        if target is None:
            raise ValueError("no file name to save to")
        text = format_level(self.data)
        parse_level(text, source=str(target), base_dir=target.parent)
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                fh.write(text)
                fh.flush()
                os.fsync(fh.fileno())
            load_level(tmp)  # the bytes on disk load too (same folder: same image paths)
            os.replace(tmp, target)
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise
        self.path = target
        self.dirty = False
        return target


def snap(value: float, step: float) -> float:
    """``value`` rounded to a multiple of ``step`` (no rounding when step ≤ 0)."""
    return value if step <= 0 else round(value / step) * step
