"""The game session: rules, reactions, digging, events and determinism, on small inline levels."""

import json
import subprocess
import sys

import numpy as np
import pytest

from liquidplay.game import FRAME, Game, Replay
from liquidplay.level import parse_level
from liquidplay.terrain import Material
from tests.conftest import BACKENDS

ROWS = [
    "R..................R",
    "R..................R",
    "R.RR.......RR......R",
    "R.R.........R......R",
    "R.RRRR##RRRRR######R",
    "R###########.######R",
    "R###########.######R",
    "R##################R",
    "R##################R",
    "R#########.........R",
    "R#########.........R",
    "R#########.........R",
    "R#########.........R",
    "R#########RRRRRRRRRR",
    "RRRRRRRRRRRRRRRRRRRR",
]
SOLUTION = [{"frame": 20, "dig": {"points": [[140, 90], [150, 115], [200, 115], [250, 125], [260, 205]], "radius": 12}}]


def small_level(**changes) -> dict:
    """The small level of docs/levels.md: a pool in a rock cup, a dirt plug, a duck, a drain chamber."""
    level = {
        "format": 1,
        "name": "Small first dig",
        "world": {"size": [400, 300], "gravity": [0, 980], "spacing": 6, "seed": 7, "par_time": 15,
                  "time_limit": 30},
        "terrain": {"cell_size": 20, "rows": list(ROWS)},
        "pools": [{"fluid": "water", "box": [64, 44, 236, 78]}],
        "drains": [{"id": "drain", "box": [220, 200, 370, 258], "accepts": ["water"], "amount": 40}],
        "ducks": [{"id": "duck1", "position": [250, 160], "radius": 10, "amount": 5}],
        "solution": SOLUTION,
    }
    level.update(changes)
    return level


def game_of(**changes) -> Game:
    return Game(parse_level(small_level(**changes)))


def test_recorded_solution_wins_and_collects_the_duck():
    game = game_of()
    game.run(game.level.solution)
    assert game.status == "won", game.reason
    assert game.stars == 1
    assert game.delivered["drain"][0] >= 40
    assert any(e.type == "duck_filled" for e in game.history)


def test_replay_queues_each_action_once_at_its_frame():
    dig = SOLUTION[0]["dig"]
    level = parse_level(small_level(solution=[
        {"frame": 5, "tap": [100, 100]},
        {"frame": 20, "dig": dig},
        {"frame": 20, "dig": {"points": [[260, 205]], "radius": 8}},
    ]))
    game = Game(level, stop_when_done=False)
    replay = Replay(reversed(level.solution))  # given out of order: sorted by frame
    queued = []
    for _ in range(30):
        queued.append(replay.queue_due(game))
        game.step()
    assert [f for f, n in enumerate(queued) if n] == [5, 20] and sum(queued) == 3
    assert replay.remaining == 0
    assert [(a.frame, type(a).__name__) for a in game.input_log] == \
        [(5, "TapAction"), (20, "DigAction"), (20, "DigAction")]
    # Game.run is the same loop: the same state after the same frames.
    other = Game(level, stop_when_done=False)
    other.run(level.solution, frames=30, until_done=False)
    assert other.state_hash() == game.state_hash()


def test_a_late_replay_queues_the_missed_actions_first():
    level = parse_level(small_level())
    game = Game(level, stop_when_done=False)
    for _ in range(25):
        game.step()
    replay = Replay(level.solution)
    assert replay.queue_due(game) == 1 and replay.queue_due(game) == 0


def test_no_input_does_not_win_and_water_stays_in_the_cup():
    game = game_of()
    game.run((), frames=300)
    assert game.status == "playing"
    assert game.delivered["drain"].sum() == 0
    assert game.particle_balance() == 0


def test_dig_is_seen_by_the_terrain_in_the_same_frame():
    game = game_of()
    cell = game.scene.terrain.cell_size
    assert game.scene.terrain.material_at([[130, 90]])[0] == Material.DIRT
    shapes_before = len(game.scene.space.shapes)
    game.dig([(120, 90), (150, 90)], 12)
    game.step()
    assert game.scene.terrain.material_at([[130, 90]])[0] == Material.EMPTY
    assert len(game.scene.space.shapes) != shapes_before
    assert game.input_log[0].frame == 0 and cell == 20


def test_no_digging_rule_ignores_dig_strokes():
    game = game_of(rules={"allow_digging": False})
    game.dig([(120, 90), (150, 90)], 12)
    game.step()
    assert game.scene.terrain.material_at([[130, 90]])[0] == Material.DIRT


def test_poison_turns_touching_water_into_poison_and_conserves_particles():
    game = game_of(pools=[{"fluid": "water", "box": [64, 44, 150, 78]},
                          {"fluid": "poison", "box": [156, 44, 236, 78]}])
    kinds = game.scene.fluid.kinds
    water0 = int(np.sum(kinds == game.kind_names.index("water")))
    game.run((), frames=120)
    kinds = game.scene.fluid.kinds
    assert int(np.sum(kinds == game.kind_names.index("water"))) < water0
    assert game.particle_balance() == 0
    assert game.scene.fluid.count == game.counters.initial


def test_ooze_and_water_destroy_each_other_in_equal_numbers():
    game = game_of(pools=[{"fluid": "water", "box": [64, 44, 150, 78]},
                          {"fluid": "ooze", "box": [156, 44, 236, 78]}])
    f = game.scene.fluid
    w, o = game.kind_names.index("water"), game.kind_names.index("ooze")
    before = np.bincount(f.kinds, minlength=4)
    game.run((), frames=90)
    after = np.bincount(f.kinds, minlength=4)
    lost_w, lost_o = before[w] - after[w], before[o] - after[o]
    assert lost_w > 0 and lost_w == lost_o
    assert game.counters.consumed == lost_w + lost_o
    assert game.particle_balance() == 0


@pytest.mark.parametrize("backend", BACKENDS)
def test_two_fluids_apart_skip_the_pair_search_and_touching_ones_always_meet(backend):
    from liquidplay.fluid.backend import get_backend
    from liquidplay.reactions import _MAX_MEET_CELLS, kinds_meet, kinds_meet_loop

    loop = get_backend(backend).kernel(kinds_meet_loop)

    def meet(pos, kinds, a, b):
        if loop is None:
            return kinds_meet(pos, kinds, a, b, 7.2)
        return loop(pos[:, 0], pos[:, 1], kinds, a, b, 7.2, _MAX_MEET_CELLS)

    rng = np.random.default_rng(3)
    touching = apart = 0
    for trial in range(300):
        a = rng.uniform(0, 60, (40, 2))
        b = rng.uniform(0, 60, (40, 2)) + rng.uniform(-80, 80, 2)
        pos = np.concatenate((a, b, rng.uniform(-500, 500, (10, 2))))  # and a third kind anywhere
        kinds = np.repeat(np.array([0, 1, 2], dtype=np.int16), [40, 40, 10])
        gap = np.hypot(*(a[:, None, :] - b[None, :, :]).transpose(2, 0, 1)).min()
        if gap < 7.2:  # a touching pair: the cells must say the kinds meet
            touching += 1
            assert meet(pos, kinds, 0, 1) and meet(pos, kinds, 1, 0)
        elif gap > 2 * 7.2 * 1.5:  # two cells' diagonal apart: they cannot share neighbouring cells
            apart += 1
            assert not meet(pos, kinds, 0, 1)
    assert touching > 20 and apart > 20
    nan = np.array([[0.0, 0.0], [np.nan, 5.0]])
    assert meet(nan, np.array([0, 1], dtype=np.int16), 0, 1)  # unknown: the search decides
    # In a level: ooze kept apart from water never runs the pair search.
    game = game_of(pools=[{"fluid": "water", "box": [44, 44, 80, 78]}, {"fluid": "ooze", "box": [264, 44, 356, 78]}])
    game.scene.fluid.use_backend(backend)
    calls = []
    search = game.scene.fluid.pairs_within
    game.scene.fluid.pairs_within = lambda r: calls.append(r) or search(r)
    game.run((), frames=20)
    assert calls == []


def test_hot_cells_boil_water_into_steam_that_rises():
    rows = list(ROWS)
    rows[3] = "R.RHHHHHHHHHR......R"  # the cup's floor is hot
    game = game_of(terrain={"cell_size": 20, "rows": rows})
    game.run((), frames=240)
    f = game.scene.fluid
    steam = f.kinds == game.kind_names.index("steam")
    assert steam.sum() > 0.5 * f.count
    # Steam rises: its mean height is above the cup (y smaller on screen).
    assert f.positions[steam, 1].mean() < 60


def test_algae_absorbs_water_and_grows():
    rows = list(ROWS)
    rows[3] = "R.RAAAA.....R......R"
    game = game_of(terrain={"cell_size": 20, "rows": rows})
    algae0 = int(np.sum(game.scene.terrain.grid == Material.ALGAE))
    game.run((), frames=120)
    assert int(np.sum(game.scene.terrain.grid == Material.ALGAE)) > algae0
    assert game.counters.consumed > 0
    assert game.particle_balance() == 0


def test_poison_in_the_drain_loses_with_a_reason():
    # An endless water spout onto the dirt keeps "not enough water" from deciding first.
    game = game_of(pools=[{"fluid": "poison", "box": [64, 44, 236, 78]}],
                   spouts=[{"id": "tap", "position": [340, 30], "fluid": "water", "rate": 2, "speed": 10}])
    game.run(game.level.solution)
    assert game.status == "lost"
    assert "poison" in game.reason


def test_poison_ruins_a_water_duck():
    game = game_of(pools=[{"fluid": "poison", "box": [64, 44, 236, 78]}],
                   drains=[{"id": "drain", "box": [220, 200, 370, 258], "accepts": ["poison"], "amount": 60,
                            "forbidden": []}])
    game.run(game.level.solution)
    assert game.ducks["duck1"].ruined and game.stars == 0


def test_time_limit_loses():
    game = game_of(world={"size": [400, 300], "spacing": 6, "seed": 7, "time_limit": 2})
    game.run(())
    assert game.status == "lost" and game.reason == "time is up"
    assert game.time == pytest.approx(2.0, abs=2 * FRAME)


DRY_DUCK = {"id": "dry", "position": [330, 40], "radius": 10, "amount": 5}
"""A duck in the open air above the drain chamber, where no water of the small level goes."""
DRY_DRAIN = {"id": "dry", "box": [300, 20, 370, 60], "accepts": ["water"], "amount": 5}
"""A drain there: it never fills."""


def test_min_ducks_holds_the_win_until_that_many_ducks_are_filled():
    # The solution fills the drain by frame 634 and the duck on the way; the dry duck stays empty.
    ducks = [small_level()["ducks"][0], DRY_DUCK]
    strict = game_of(ducks=ducks, rules={"min_ducks": 2})
    strict.run(strict.level.solution, frames=700)
    assert strict.goal_fill("drain") >= 40 and strict.stars == 1
    assert strict.status == "playing"
    one = game_of(ducks=ducks, rules={"min_ducks": 1})
    one.run(one.level.solution)
    assert one.status == "won" and one.stars == 1


def test_any_drain_wins_with_one_full_drain_and_all_goals_waits_for_every_one():
    drains = [small_level()["drains"][0], DRY_DRAIN]
    anyone = game_of(drains=drains, rules={"win_requires": "any_drain"})
    anyone.run(anyone.level.solution)
    assert anyone.status == "won" and anyone.goal_fill("drain") >= 40 and anyone.goal_fill("dry") == 0
    every = game_of(drains=drains)
    every.run(every.level.solution, frames=700)
    assert every.goal_fill("drain") >= 40 and every.goal_fill("dry") == 0
    assert every.status == "playing"


def test_too_little_water_left_loses():
    game = game_of(drains=[{"id": "drain", "box": [220, 200, 370, 258], "accepts": ["water"],
                            "amount": 20000}])
    game.step()
    assert game.status == "lost" and "not enough" in game.reason


def test_switch_opens_a_gate_when_water_reaches_it():
    level = small_level(
        switches=[{"id": "s", "trigger": {"fluid": {"region": [40, 20, 260, 90], "fluids": ["water"],
                                                    "amount": 10}},
                   "actions": [{"open_gate": "g"}]}],
        gates=[{"id": "g", "body": {"shape": {"box": [60, 10]}}, "path": [[300, 60], [300, 20]], "speed": 120}],
    )
    game = Game(parse_level(level))
    y0 = game.scene.gates["g"].body.position.y
    game.run((), frames=60)
    assert game.switches["s"].on
    assert game.scene.gates["g"].body.position.y == pytest.approx(20, abs=1.0) and y0 == pytest.approx(60)


def _hash_after(level: dict, frames: int) -> str:
    game = Game(parse_level(level))
    game.run(parse_level(level).solution, frames=frames, until_done=False)
    return game.state_hash()


def test_same_level_and_inputs_give_the_same_hash_in_another_process():
    level = small_level()
    here = _hash_after(level, 90)
    assert here == _hash_after(level, 90)
    code = (
        "import json, sys\n"
        "from tests.test_game import _hash_after\n"
        f"print(_hash_after(json.loads({json.dumps(json.dumps(level))}), 90))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=str(__import__("pathlib").Path(__file__).resolve().parent.parent))
    assert out.stdout.strip() == here


def test_different_inputs_give_different_hashes():
    a = small_level()
    b = small_level(solution=[{"frame": 21, "dig": SOLUTION[0]["dig"]}])
    assert _hash_after(a, 60) != _hash_after(b, 60)
