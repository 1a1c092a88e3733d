"""PBF's substep does not depend on the frame rate: ``FluidDef.substeps`` counts per 1/60 s.

The speed cap (half a kernel radius per substep), the constraint iterations and XSPH all act
once a substep, so a fixed count per ``step`` call would make the water's physics follow the
game's frame rate: at 1/30 s frames free fall would stop at 720 px/s, at 1/120 s a slosh's
period would be 5.5 % long and a still pool by a V floor's joints would keep moving at 60 px/s
(``benchmarks/RESULTS.md``, "The targets at other geometries").
"""

import importlib.util

import numpy as np
import pymunk
import pytest

from liquidplay import Fluid, FluidDef

BACKENDS = ["numpy", pytest.param("numba", marks=pytest.mark.skipif(
    importlib.util.find_spec("numba") is None, reason="numba (the fast extra) is not installed"))]
G = 980.0


def _tank(backend: str, solver: str = "pbf") -> Fluid:
    space = pymunk.Space()
    space.gravity = (0.0, G)
    fluid = Fluid(space, FluidDef(spacing=6.0, solver=solver, backend=backend), bounds=(0.0, 0.0, 240.0, 200.0))
    fluid.add_box((0.0, 80.0, 90.0, 200.0))  # a column that collapses: every pass has work
    return fluid


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_tank_at_1_30_s_frames_is_the_same_tank_at_1_60_s_bit_for_bit(backend):
    slow, fast = _tank(backend), _tank(backend)
    for _ in range(12):
        slow.step(1 / 30)
        fast.step(1 / 60)
        fast.step(1 / 60)
    assert slow.last_substeps == 8 and fast.last_substeps == 4
    np.testing.assert_array_equal(slow.positions, fast.positions)
    np.testing.assert_array_equal(slow.velocities, fast.velocities)


@pytest.mark.parametrize("backend", BACKENDS)
def test_two_1_120_s_frames_are_one_1_60_s_frame_bit_for_bit(backend):
    quick, plain = _tank(backend), _tank(backend)
    for _ in range(10):
        quick.step(1 / 120)
        quick.step(1 / 120)
        plain.step(1 / 60)
    assert quick.last_substeps == 2
    np.testing.assert_array_equal(quick.positions, plain.positions)
    np.testing.assert_array_equal(quick.velocities, plain.velocities)


@pytest.mark.parametrize("backend", BACKENDS)
def test_water_falls_freely_past_the_1_60_s_speed_cap_at_1_30_s_frames(backend):
    """A blob in free fall for 1 s reaches g·t = 980 px/s (Galileo), more than the 720 px/s that
    half a kernel radius per substep allows at 4 substeps of a 1/30 s frame."""
    space = pymunk.Space()
    space.gravity = (0.0, G)
    fluid = Fluid(space, FluidDef(spacing=6.0, backend=backend), bounds=(0.0, 0.0, 200.0, 700.0))
    fluid.add_box((70.0, 10.0, 130.0, 70.0))
    for _ in range(30):
        fluid.step(1 / 30)
    assert not fluid.wall_contacts.any()
    vy = fluid.velocities[:, 1]
    assert vy.mean() == pytest.approx(G * 1.0, rel=1e-3)


def test_the_substeps_follow_the_frame():
    fluid = Fluid(pymunk.Space(), FluidDef(substeps=4))
    assert [fluid.substeps_for(dt) for dt in (1 / 60, 1 / 30, 1 / 120, 1 / 240, 1 / 1000, 1 / 61, 1 / 45)] == \
        [4, 8, 2, 1, 1, 4, 5]
    assert Fluid(pymunk.Space(), FluidDef(substeps=3)).substeps_for(1 / 30) == 6
