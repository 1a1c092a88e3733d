"""The player's progress (stars, best times, unlocked levels) as a small JSON file.

Where: ``$LIQUIDPLAY_DATA_DIR/progress.json`` if that variable is set (tests point it at a
temporary folder), else ``$XDG_DATA_HOME/liquidplay/progress.json``, else
``~/.local/share/liquidplay/progress.json``. A missing file is an empty progress. Damage never
loses a player's stars and is never fatal:

* every well-formed entry is kept, and of a damaged entry every well-formed field (a NaN or
  1e400 ``best_time`` drops only the time, not the stars);
* a file that could not be read whole (not JSON, nested too deep for the decoder, over
  ``MAX_BYTES``, not a regular file) or had a damaged entry is first copied aside to a numbered
  backup, ``progress.json.corrupt``, ``.corrupt.1``, …, never overwriting an older one;
* the file is opened without blocking and checked (regular file, at most ``MAX_BYTES``) before
  it is read, so a FIFO or /dev/zero in its place neither hangs nor exhausts memory.

Saving writes a temporary file and renames it over the old one, so a crash mid-write cannot leave
a half-written file behind.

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
import shutil
from dataclasses import dataclass
from pathlib import Path

from liquidplay.files import read_small_file

__all__ = ["PROGRESS_FORMAT", "data_dir", "progress_path", "LevelRecord", "Progress"]

PROGRESS_FORMAT = 1
"""Version of the progress file's layout."""

MAX_BYTES = 1 << 20
"""Largest progress file read, bytes (1 MiB holds ~10,000 levels' records)."""

MAX_BACKUPS = 100
"""Most numbered backups kept beside the file; past it the oldest damaged copy is not replaced
and the new one is not kept (the game still starts)."""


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


def _parse_record(raw) -> tuple[LevelRecord | None, bool]:
    """A record from its JSON object, keeping every well-formed field, and whether any field was
    damaged; (None, True) if nothing of it is usable."""
    if not isinstance(raw, dict):
        return None, True
    stars, best, done = raw.get("stars", 0), raw.get("best_time"), raw.get("completed", False)
    damaged = False
    if not isinstance(stars, int) or isinstance(stars, bool) or not 0 <= stars <= 99:
        stars, damaged = 0, True
    if best is not None and (not isinstance(best, (int, float)) or isinstance(best, bool)
                             or not math.isfinite(best) or best < 0):
        best, damaged = None, True
    if not isinstance(done, bool):
        done, damaged = stars > 0 or best is not None, True
    if stars == 0 and best is None and not done:
        return None, damaged  # nothing of it was worth keeping
    return LevelRecord(stars, None if best is None else float(best), done), damaged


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
            raw = read_small_file(p, MAX_BYTES)
        except FileNotFoundError:
            return progress
        except OSError as exc:  # FileRefused too: a FIFO, a device, a huge file
            progress.recovered = f"unreadable: {exc.strerror or exc}"
            progress._set_aside(move=True)
            return progress
        try:
            data = json.loads(raw.decode("utf-8"))
            if not isinstance(data, dict) or not isinstance(data.get("levels", {}), dict):
                raise ValueError("not a progress object")
        except (ValueError, RecursionError) as exc:  # JSONDecodeError, UnicodeDecodeError; deep nesting
            progress.recovered = f"corrupt: {exc}"
            progress._set_aside(move=True)
            return progress
        # Keep every well-formed entry, and the well-formed fields of a damaged one.
        damaged = []
        for key in sorted(data.get("levels", {})):
            record, bad = _parse_record(data["levels"][key])
            if bad:
                damaged.append(key)
            if record is not None:
                progress.levels[key] = record
        if damaged:
            progress.recovered = f"damaged entries kept in part: {', '.join(damaged[:5])}"
            progress._set_aside(move=False)
        return progress

    def backups(self) -> list[Path]:
        """The numbered backups of damaged files beside the progress file, oldest first."""
        if self.path is None:
            return []
        first = self.path.with_name(self.path.name + ".corrupt")
        return [q for q in [first] + [first.with_name(f"{first.name}.{k}") for k in range(1, MAX_BACKUPS)]
                if os.path.lexists(q)]

    def _set_aside(self, move: bool) -> None:
        """Keep the damaged file under the first free numbered backup name (moved when it cannot
        be used at all, copied when its good entries were read), so no save loses it."""
        first = self.path.with_name(self.path.name + ".corrupt")
        for k in range(MAX_BACKUPS):
            target = first if k == 0 else first.with_name(f"{first.name}.{k}")
            if os.path.lexists(target):
                continue
            try:
                if move:
                    os.rename(self.path, target)
                else:
                    shutil.copyfile(self.path, target, follow_symlinks=False)
            except OSError:
                pass  # cannot keep it: the game still starts
            return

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
