"""Bodies never end inside terrain: a light and a heavy body on 1-cell rock floors under strong
jets for 60 s, with a control run without the guard that shows them pushed through."""

from __future__ import annotations

import json

import numpy as np
import pytest

from liquidplay.game import Game
from liquidplay.level import load_level

FLOOR_TOP = 60.0  # px: row 3 of 20 px cells
BODIES = {"raft": 10.0, "block": 15.0}  # half-heights, px


def _level(tmp_path):
    rows = ["RRRRRRRR", "R......R", "R......R", "RRRRRRRR", "R......R", "RRRRRRRR"]
    level = {
        "format": 1, "name": "jets on thin floors", "world": {"size": [160, 120], "spacing": 8, "seed": 3},
        "terrain": {"cell_size": 20, "rows": rows},
        "spouts": [{"id": "s1", "position": [50, 24], "fluid": "water", "rate": 120, "speed": 1500,
                    "spread": 4},
                   {"id": "s2", "position": [112, 24], "fluid": "water", "rate": 120, "speed": 1500,
                    "spread": 4}],
        "drains": [{"id": "d", "box": [22, 22, 138, 32], "accepts": ["water"], "amount": 20000}],
        "bodies": [{"id": "raft", "type": "dynamic", "shape": {"box": [40, 20]}, "position": [50, 49],
                    "density": 0.3},
                   {"id": "block", "type": "dynamic", "shape": {"box": [30, 30]}, "position": [112, 44],
                    "density": 5}],
    }
    path = tmp_path / "jets.json"
    path.write_text(json.dumps(level))
    return load_level(path)


def _penetrations(game, frames) -> int:
    """Frames in which a body's centre sank more than half its half-height into the floor (or
    left the room it started in)."""
    bad = 0
    for _ in range(frames):
        game.step()
        for name, half in BODIES.items():
            x, y = game.scene.bodies[name].position
            if not (20 <= x <= 140 and 20 <= y <= FLOOR_TOP - 0.5 * half):
                bad += 1
                break
    return bad


def test_bodies_are_never_pushed_into_thin_rock_floors(tmp_path):
    game = Game(_level(tmp_path), stop_when_done=False)
    assert _penetrations(game, 3600) == 0
    assert game._guard.restored > 0  # the jets did push: the guard acted


def test_without_the_guard_the_jets_push_bodies_through(tmp_path):
    game = Game(_level(tmp_path), stop_when_done=False)
    game._guard.bodies = []  # the control: the old behaviour
    assert _penetrations(game, 600) > 0
