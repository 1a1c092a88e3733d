"""Oil that floats and burns: a hot cell sets oil alight into fire, which rises, spreads along the
oil it touches, dies after its lifetime and is put out by water; water never burns."""

import numpy as np
import pytest

from liquidplay.game import Game
from liquidplay.level import parse_level
from tests.conftest import BACKENDS
from tests.test_game import ROWS, small_level

HOT_CUP = list(ROWS)
HOT_CUP[3] = "R.RHHHHHHHHHR......R"  # the cup's floor is hot


def _burning(backend, pools, frames):
    """Play the small level with a hot cup floor and ``pools`` for ``frames`` frames; per frame
    the counts of oil, fire and the fire expired so far."""
    level = parse_level(small_level(terrain={"cell_size": 20, "rows": HOT_CUP}, pools=pools, ducks=[]))
    game = Game(level, backend=backend, stop_when_done=False)
    names = game.kind_names
    oil, fire = names.index("oil"), names.index("fire")
    f = game.scene.fluid
    counts = [(np.count_nonzero(f.kinds == oil), 0, 0)]
    for _ in range(frames):
        game.step()
        counts.append((np.count_nonzero(f.kinds == oil), np.count_nonzero(f.kinds == fire), int(f.expired[fire])))
    return game, np.array(counts)


@pytest.mark.parametrize("backend", BACKENDS)
def test_oil_on_a_hot_cell_burns_away_and_the_fire_dies_after_its_lifetime(backend):
    game, counts = _burning(backend, [{"fluid": "oil", "box": [64, 44, 236, 78]}], 300)
    oil, fire, expired = counts.T
    lifetime = game.level.fluid("fire").lifetime
    assert lifetime == 1.0 and game.level.fluid("fire").gravity_scale < 0 and game.level.fluid("oil").density == 0.8
    # The pool caught fire and burnt away: 5 s later most of it is gone, none of it drained.
    assert oil[0] > 40 and oil[-1] < 0.2 * oil[0]
    # Oil becomes fire only (no water to put it out): every particle of oil lost is fire now or
    # expired fire, frame by frame.
    np.testing.assert_array_equal(oil[0] - oil, fire + expired)
    # The count follows the lifetime: what expired by frame t is exactly what caught fire by
    # frame t − 60 (1 s at 60 frames a second).
    lag = int(round(lifetime * 60))
    ignited = oil[0] - oil
    np.testing.assert_array_equal(expired[lag:], ignited[:-lag])
    assert expired[-1] > 0.5 * oil[0]


@pytest.mark.parametrize("backend", BACKENDS)
def test_water_beside_burning_oil_does_not_burn(backend):
    # Water and oil side by side on the hot floor: the water boils (steam), the oil burns; no
    # water ever becomes fire.
    pools = [{"fluid": "water", "box": [64, 44, 140, 78]}, {"fluid": "oil", "box": [150, 44, 236, 78]}]
    game, counts = _burning(backend, pools, 240)
    f = game.scene.fluid
    names = game.kind_names
    water, steam = (np.count_nonzero(f.kinds == names.index(k)) for k in ("water", "steam"))
    start = Game(game.level, backend=backend, stop_when_done=False).scene.fluid
    water0 = np.count_nonzero(start.kinds == names.index("water"))
    # Water only boils: water + steam is all the water there was (steam has no lifetime here).
    assert water + steam == water0 and steam > 0
    oil, fire, expired = counts.T
    burnt = oil[0] - oil[-1]
    assert burnt > 0
    # The fire came from the oil alone (what is missing met water and went out).
    assert fire[-1] + expired[-1] <= burnt


def test_fire_that_touches_water_goes_out():
    # A pool of fire under a layer of water: the flames rise into the water and go out sooner
    # than their lifetime.
    level = parse_level(small_level(pools=[{"fluid": "water", "box": [64, 44, 236, 58]},
                                           {"fluid": "fire", "box": [64, 58, 236, 78]}], ducks=[]))
    game = Game(level, backend="auto", stop_when_done=False)
    f = game.scene.fluid
    fire = game.kind_names.index("fire")
    water = game.kind_names.index("water")
    fire0, water0 = (np.count_nonzero(f.kinds == k) for k in (fire, water))
    for _ in range(30):
        game.step()
    assert np.count_nonzero(f.kinds == fire) < 0.8 * fire0 and f.expired[fire] == 0  # put out, not expired
    assert np.count_nonzero(f.kinds == water) == water0


def test_a_water_pool_on_a_hot_cell_makes_steam_and_no_fire():
    game, counts = _burning("auto", [{"fluid": "water", "box": [64, 44, 236, 78]}], 120)
    assert counts[:, 1].max() == 0 and counts[:, 2].max() == 0
    assert np.count_nonzero(game.scene.fluid.kinds == game.kind_names.index("steam")) > 0
