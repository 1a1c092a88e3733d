"""Hostile level files: each is refused with a clean LevelError naming where, never another
exception, never a hang, and never a start state the solver cannot handle."""

from __future__ import annotations

import json
import os
import threading
from pathlib import Path

import pytest

from liquidplay.fluid.neighbors import find_pairs
from liquidplay.game import Game
from liquidplay.level import LevelError, load_level, parse_level

ROWS_LEVEL = Path(__file__).resolve().parent / "data" / "rows_level.json"  # level 1 drawn in rows


def _base() -> dict:
    d = json.loads(ROWS_LEVEL.read_text("utf-8"))
    d.pop("solution_file", None)
    d.pop("solution", None)
    return d


def _within(seconds: float, func):
    """Run ``func`` in a thread; fail (instead of hanging the suite) if it takes longer."""
    out: dict = {}

    def target():
        try:
            out["value"] = func()
        except BaseException as exc:  # noqa: BLE001 - handed back to the test
            out["error"] = exc

    t = threading.Thread(target=target, daemon=True)
    t.start()
    t.join(seconds)
    assert not t.is_alive(), f"still running after {seconds} s"
    if "error" in out:
        raise out["error"]
    return out.get("value")


def _write(tmp_path, level: dict, name="level.json") -> Path:
    path = tmp_path / name
    path.write_text(json.dumps(level))
    return path


def test_solution_file_symlink_loop_is_a_level_error(tmp_path):
    os.symlink("b.json", tmp_path / "a.json")
    os.symlink("a.json", tmp_path / "b.json")
    level = dict(_base(), solution_file="a.json")
    with pytest.raises(LevelError, match=r"\$\.solution_file"):
        load_level(_write(tmp_path, level))


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs os.mkfifo")
def test_fifo_in_place_of_a_file_is_refused_without_blocking(tmp_path):
    os.mkfifo(tmp_path / "fifo.json")
    with pytest.raises(LevelError, match="regular file"):
        _within(5, lambda: load_level(tmp_path / "fifo.json"))
    level = dict(_base(), solution_file="fifo.json")
    with pytest.raises(LevelError):
        _within(5, lambda: load_level(_write(tmp_path, level)))


def test_symlink_to_a_device_is_refused(tmp_path):
    os.symlink("/dev/zero", tmp_path / "zero.json")
    with pytest.raises(LevelError, match="regular file"):
        _within(5, lambda: load_level(tmp_path / "zero.json"))


@pytest.mark.parametrize("shape", [{"circle": 1e-300}, {"box": [1e-9, 30]}, {"circle": 0.2},
                                   {"poly": [[0, 0], [1e-6, 0], [0, 1e-6]]},
                                   {"segment": [[0, 0], [1e-9, 0]]}])
def test_body_too_small_for_a_mass_is_a_level_error(shape):
    level = dict(_base(), bodies=[{"id": "b", "type": "dynamic", "shape": shape, "position": [150, 40]}])
    with pytest.raises(LevelError, match=r"\$\.bodies\[0\]\.shape"):
        parse_level(json.dumps(level))


def test_smallest_allowed_body_builds_and_steps():
    level = dict(_base(), bodies=[{"id": "b", "type": "dynamic", "shape": {"circle": 0.25},
                                   "position": [150, 120]}])
    game = Game(parse_level(json.dumps(level)), backend="numpy")
    game.run(frames=5)


def test_overlapping_pools_merge_without_coincident_particles():
    level = _base()
    level["pools"] = [{"fluid": "water", "box": [64, 64, 100, 100]}] * 63 + \
        [{"fluid": "water", "box": [70, 70, 130, 110]}]
    game = Game(parse_level(json.dumps(level)), backend="numpy")
    p = game.scene.fluid.positions
    i, _ = find_pairs(p, 0.5 * level["world"].get("spacing", 6))
    assert len(i) == 0
    single = _base()
    single["pools"] = [{"fluid": "water", "box": [64, 64, 100, 100]}]
    # The first pool is filled exactly as alone; the later ones only add where there was room.
    alone = Game(parse_level(json.dumps(single)), backend="numpy").scene.fluid.count
    assert alone < len(p) < 2 * alone + 100


@pytest.mark.parametrize("text, path, line", [
    ('{\n  "format": 1,\n  "world": {"size": [800, NaN]}\n}', r"\$\.world\.size\[1\]", 3),
    ('{"format": 1,\n "world": {"gravity": [0, Infinity]}}', r"\$\.world\.gravity\[1\]", 2),
    ('{"format": 1, "world": {"seed": 1, "seed": 2}}', r"\$\.world\.seed", 1),
    ('{"format": 1, "pools": [{"box": [1, 2, 3, 4]},\n\n {"box": [1, 1e999, 3, 4]}]}', r"\$\.pools\[1\]\.box\[1\]", 3),
])
def test_nan_infinity_and_duplicate_keys_name_path_line_and_column(text, path, line):
    with pytest.raises(LevelError, match=path) as info:
        parse_level(text)
    assert f"line {line} column " in str(info.value)
