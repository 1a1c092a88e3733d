"""The player's progress (stars, best times, unlocked levels) as a small JSON file.

Where: ``$LIQUIDPLAY_DATA_DIR/progress.json`` if that variable is set (tests point it at a
temporary folder), else ``$XDG_DATA_HOME/liquidplay/progress.json``, else
``~/.local/share/liquidplay/progress.json``. A missing file is an empty progress; a corrupt one
is moved aside to ``progress.json.corrupt`` and the game starts afresh — never fatal. Saving
writes a temporary file and renames it over the old one, so a crash mid-write cannot leave a
half-written file behind.

This module imports neither pygame nor pymunk: it is plain data.

>>> p = Progress(path=None)
>>> p.record("01_first_dig.json", stars=2, time=9.5)
True
>>> p.stars("01_first_dig.json"), p.unlocked(["01_first_dig.json", "02.json", "03.json"])
(2, [True, True, False])
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

__all__ = ["PROGRESS_FORMAT", "data_dir", "progress_path", "LevelRecord", "Progress"]

PROGRESS_FORMAT = 1
"""Version of the progress file's layout."""


def data_dir() -> Path:
    """The folder for liquidplay's user data (see the module docstring for the order)."""
    env = os.environ.get("LIQUIDPLAY_DATA_DIR")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_DATA_HOME")
    base = Path(xdg) if xdg else Path.home() / ".local" / "share"
    return base / "liquidplay"


def progress_path() -> Path:
    """Where the progress file lives."""
    return data_dir() / "progress.json"


@dataclass
class LevelRecord:
    """What the player achieved in one level."""

    stars: int = 0
    """Most ducks collected in a won run, 0–3 (dimensionless)."""
    best_time: float | None = None
    """Fastest win, s (> 0), or None if never won."""
    completed: bool = False
    """The level has been won at least once (unlocks the next one)."""


def _parse_record(raw) -> LevelRecord | None:
    """A record from its JSON object, or None if it is not a well-formed one."""
    if not isinstance(raw, dict):
        return None
    stars, best, done = raw.get("stars", 0), raw.get("best_time"), raw.get("completed", False)
    if not isinstance(stars, int) or isinstance(stars, bool) or not 0 <= stars <= 99:
        return None
    if best is not None and (not isinstance(best, (int, float)) or isinstance(best, bool)
                             or not math.isfinite(best) or best < 0):
        return None
    if not isinstance(done, bool):
        return None
    return LevelRecord(stars, None if best is None else float(best), done)


class Progress:
    """Stars and best times per level key (the level's file name), loaded from and saved to JSON."""

    def __init__(self, path: Path | str | None = None) -> None:
        """An empty progress that will be saved to ``path`` (None: kept in memory only)."""
        self.path = None if path is None else Path(path)
        self.levels: dict[str, LevelRecord] = {}
        self.recovered: str = ""
        """Why the file could not be read, if it could not (empty when it loaded or was missing)."""

    @classmethod
    def load(cls, path: Path | str | None = None) -> "Progress":
        """Read the progress file (default :func:`progress_path`), recovering from any damage."""
        progress = cls(progress_path() if path is None else path)
        p = progress.path
        try:
            text = p.read_text(encoding="utf-8")
        except FileNotFoundError:
            return progress
        except (OSError, UnicodeDecodeError) as exc:
            progress.recovered = f"unreadable: {exc}"
            progress._set_aside()
            return progress
        try:
            data = json.loads(text)
            if not isinstance(data, dict) or not isinstance(data.get("levels", {}), dict):
                raise ValueError("not a progress object")
        except ValueError as exc:  # json.JSONDecodeError is a ValueError
            progress.recovered = f"corrupt: {exc}"
            progress._set_aside()
            return progress
        # Keep every well-formed entry; drop only the broken ones.
        for key in sorted(data.get("levels", {})):
            record = _parse_record(data["levels"][key])
            if record is not None and isinstance(key, str):
                progress.levels[key] = record
        return progress

    def _set_aside(self) -> None:
        """Move a damaged file out of the way so that the next save does not lose it silently."""
        try:
            os.replace(self.path, self.path.with_name(self.path.name + ".corrupt"))
        except OSError:
            pass  # cannot move it: the next save overwrites it

    # -- queries ---------------------------------------------------------------------------
    def stars(self, key: str) -> int:
        """Best stars earned in level ``key`` (0 if never won)."""
        r = self.levels.get(key)
        return r.stars if r is not None else 0

    def best_time(self, key: str) -> float | None:
        """Fastest win in level ``key``, s, or None."""
        r = self.levels.get(key)
        return r.best_time if r is not None else None

    def completed(self, key: str) -> bool:
        """Has level ``key`` been won?"""
        r = self.levels.get(key)
        return bool(r is not None and r.completed)

    def unlocked(self, keys: list[str]) -> list[bool]:
        """Which levels of the ordered list ``keys`` may be played: the first one, every won one,
        and the one after a won one."""
        out = []
        for i, key in enumerate(keys):
            out.append(i == 0 or self.completed(key) or self.completed(keys[i - 1]))
        return out

    # -- updates ---------------------------------------------------------------------------
    def record(self, key: str, stars: int, time: float) -> bool:
        """Note a win of level ``key`` with ``stars`` ducks in ``time`` s; True if it improved."""
        r = self.levels.setdefault(key, LevelRecord())
        improved = not r.completed
        if stars > r.stars:
            r.stars, improved = int(stars), True
        if r.best_time is None or time < r.best_time:
            r.best_time, improved = float(time), True
        r.completed = True
        return improved

    def to_json(self) -> dict:
        """The JSON object written to the file."""
        return {"format": PROGRESS_FORMAT,
                "levels": {k: {"stars": r.stars, "best_time": r.best_time, "completed": r.completed}
                           for k, r in sorted(self.levels.items())}}

    def save(self) -> Path | None:
        """Write the file atomically; returns its path, or None if there is no path or the
        folder is not writable (progress then lives on in memory only)."""
        if self.path is None:
            return None
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            tmp = self.path.with_name(self.path.name + ".tmp")
            tmp.write_text(json.dumps(self.to_json(), indent=2, sort_keys=True) + "\n",
                           encoding="utf-8")
            os.replace(tmp, self.path)
        except OSError:
            return None
        return self.path
