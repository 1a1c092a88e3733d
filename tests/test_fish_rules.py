"""A level with a must_survive flock cannot be won while one of its fish is out of water: the win
waits for the fish, and a fish out of water for its stranded time loses the level."""

from __future__ import annotations

import json

from liquidplay.game import Game
from liquidplay.level import load_level


def _level(tmp_path, fish_region):
    # Three sealed rooms: a pool (left), a dry room (middle), a spout over its drain (right).
    rows = ["RRRRRRRRRR"] + ["R..R..R..R"] * 4 + ["RRRRRRRRRR"]
    level = {
        "format": 1, "name": "fish and a quick drain", "world": {"size": [200, 120], "spacing": 6, "seed": 2},
        "terrain": {"cell_size": 20, "rows": rows},
        "pools": [{"fluid": "water", "box": [20, 40, 60, 100]}],
        "spouts": [{"id": "s", "position": [160, 30], "fluid": "water", "rate": 60, "speed": 100}],
        "drains": [{"id": "d", "box": [140, 80, 180, 100], "accepts": ["water"], "amount": 5}],
        "flocks": [{"id": "fish", "kind": "fish", "count": 3, "region": fish_region, "must_survive": True}],
        "rules": {"min_ducks": 0},
    }
    path = tmp_path / "fish.json"
    path.write_text(json.dumps(level))
    return load_level(path)


def test_level_is_not_won_while_a_required_fish_is_dry(tmp_path):
    game = Game(_level(tmp_path, [85, 60, 115, 95]))  # fish start in the dry room
    while game.status == "playing" and game.frame < 600:
        game.step()
        assert not (game.status == "won" and game.required_fish_out_of_water())
    assert game.status == "lost"
    assert "stranded" in game.reason
    assert game.goal_fill("d") >= 5  # the drain alone would have won long before


def test_level_with_its_fish_in_water_can_be_won(tmp_path):
    game = Game(_level(tmp_path, [25, 70, 55, 95]))  # fish start in the pool
    game.run(frames=600)
    assert game.status == "won", game.reason
