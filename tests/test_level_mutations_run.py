"""Untrusted levels that still pass the loader must build and run without an exception.

The mutations are the loader fuzz test's (replace a subtree, delete a key, change a type,
duplicate, scale); whatever survives validation is built into a Game and run for 60 frames.
"""

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from liquidplay.game import Game
from liquidplay.level import LevelError, parse_level
from tests.test_level_fuzz import BASES, _mutations, apply_mutations, fuzz


def _run_60_frames(level) -> Game:
    game = Game(level, stop_when_done=False)
    for _ in range(60):
        game.step()
    f = game.scene.fluid
    assert np.all(np.isfinite(f.positions)) and np.all(np.isfinite(f.velocities))
    for body in game.scene.space.bodies:
        assert all(math.isfinite(v) for v in (*body.position, body.angle))
    assert game.particle_balance() == 0
    return game


def test_both_fuzz_bases_build_and_run():
    for base in BASES:
        _run_60_frames(parse_level(base))


@fuzz(40)
@given(st.sampled_from(range(len(BASES))).flatmap(_mutations))
def test_valid_mutated_levels_build_and_run_60_frames(case):
    try:
        level = parse_level(apply_mutations(case))
    except LevelError:
        return
    _run_60_frames(level)
