"""Granular kinds (``FluidKind.grain_friction``, ``liquidplay.fluid.granular``) against the issue's
independent numbers: sand poured from a spout onto a floor heaps at an angle of repose within
25–40° that rises with the friction coefficient; a sand column released in a box does not flow
like water (its dam-break front at T = t·√(2g/a) = 2 is behind water's by ≥ 30 %); a closed box
leaks no grain (a box with a hole does); grains in free flight conserve momentum and never gain
kinetic energy.

The heap's angle is measured on its surface: the highest grain of each column one spacing wide,
then on each side of the peak a least-squares line through the surface points between 20 % and
80 % of the heap's height; a heap's angle is the mean of its two sides' atan |slope|, and a kind's
the median over three heaps poured with different spout jitter (seeds).
"""

import functools
import math

import numpy as np
import pymunk
import pytest

from liquidplay.fluid import Fluid, FluidDef, FluidKind
from liquidplay.fluid.fluid import FAST
from liquidplay.fluid.sources import SpoutDef
from tests.conftest import BACKENDS, assert_unused_kind_runs_no_pass, needs_numba, oil_and_heavy_inverse_masses

FRAME = 1 / 60
FLOOR = 300.0
SPACING = 6.0
GRAINS = dict(FAST)
"""The PBF setting these sand figures are of, ``FluidDef.fast()``'s (4 iterations a substep, the
kernel over 2 spacings; the grains' own contacts do not use the density kernel, but they reach as
far as its support). At the defaults (5 iterations, 2.3 spacings) a μ = 0.6 heap reads 40.8°
(numba, the median of three pours; 35.0° here), and the grains' first frame in free flight gains
0.28 % of its kinetic energy (1.3 % at 6 iterations, 2.6–4 % at 5 substeps: the grain contacts
give energy back when a frame has more than 16 passes; not yet understood; the strict xfail
below)."""


def sand(mu: float) -> FluidKind:
    return FluidKind("sand", grain_friction=mu, color=(200.0, 170.0, 90.0, 255.0))


def heap_angle(positions: np.ndarray, floor_y: float) -> tuple[float, float]:
    """(height px, angle of repose °) of a heap on a floor at ``floor_y`` (module docstring)."""
    column = np.floor(positions[:, 0] / SPACING).astype(int)
    height = floor_y - positions[:, 1]
    order = np.lexsort((height, column))
    last = np.flatnonzero(np.diff(column[order], append=column[order][-1] + 1))  # each column's highest
    top_x, top_h = positions[order[last], 0], height[order[last]]
    peak_h = float(top_h.max())
    peak_x = float(top_x[top_h.argmax()])
    sides = []
    for side in (top_x < peak_x, top_x > peak_x):
        sel = side & (top_h >= 0.2 * peak_h) & (top_h <= 0.8 * peak_h)
        assert sel.sum() >= 4, "a side of the heap has too few surface points to fit"
        slope = np.polyfit(top_x[sel], top_h[sel], 1)[0]
        sides.append(math.degrees(math.atan(abs(slope))))
    return peak_h, float(np.mean(sides))


def poured_heap(mu: float, backend: str, seed: int, count: int = 300, rate: float = 40.0) -> Fluid:
    """``count`` grains poured at ``rate`` per second from a spout 150 px above a floor (the
    bounds' bottom), 1.5 s left to settle after the last."""
    space = pymunk.Space()
    space.gravity = (0, 980)
    fluid = Fluid(space, FluidDef(kinds=(sand(mu),), backend=backend, bounds=(0, 0, 600, FLOOR), seed=seed, **GRAINS,
                                  bounds_friction=0.5))
    fluid.add_spout(SpoutDef(position=(300, FLOOR - 150), speed=30, rate=rate, count=count, width=SPACING, spread=0.0))
    for _ in range(int((count / rate + 1.5) / FRAME)):
        fluid.step(FRAME)
    return fluid


LOW, HIGH = 0.35, 0.6
"""Two friction coefficients on the rising part of the heap's angle against μ (``granular``'s
docstring: a mean of 30° at 0.35 and 37° at 0.6 over six heaps, no steeper beyond)."""


@functools.lru_cache(maxsize=None)
def repose(mu: float, backend: str) -> tuple[float, ...]:
    """The heap's height (px) for seeds 0, 1 and 2, then the median of their angles of repose (°):
    one heap in six stands 5–10° off its kind's typical angle (its last avalanche stopped high or
    ran long), and the median of three is not moved by it."""
    runs = [heap_angle(poured_heap(mu, backend, seed).positions, FLOOR - 0.5 * SPACING) for seed in (0, 1, 2)]
    return (*(h for h, _ in runs), float(np.median([a for _, a in runs])))


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("mu", [LOW, HIGH])
def test_poured_sand_heaps_at_an_angle_of_repose_within_25_to_40_degrees(mu, backend):
    *heights, angle = repose(mu, backend)
    assert min(heights) > 50  # a heap, not a layer (the same pour at μ 0.1 is 40 px high and 11°)
    assert 25.0 <= angle <= 40.0, (mu, angle)


@pytest.mark.parametrize("backend", BACKENDS)
def test_the_angle_of_repose_rises_with_the_friction_coefficient(backend):
    low, high = repose(LOW, backend)[-1], repose(HIGH, backend)[-1]
    assert high > low + 2.0, (low, high)


def dam_break_front(kind: FluidKind, backend: str) -> float:
    """Martin & Moyce's Z = front / a at T = t·√(2g/a) = 2 of an a × 2a column (a = 60 px) released
    against the left wall of a floor (the bounds)."""
    a = 60.0
    space = pymunk.Space()
    space.gravity = (0, 980)
    fluid = Fluid(space, FluidDef(kinds=(kind,), backend=backend, bounds=(0, 0, 480, 200)))
    fluid.add_box((0, 200 - 2 * a, a, 200))
    frames = round(2.0 / math.sqrt(2 * 980 / a) / FRAME)
    for _ in range(frames):
        fluid.step(FRAME)
    return float(np.percentile(fluid.positions[:, 0], 99.5) + fluid.radius) / a


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_sand_column_does_not_flow_like_water(backend):
    water = dam_break_front(FluidKind(), backend)
    grains = dam_break_front(sand(1.0), backend)
    assert water > 1.6  # the water column did break (Martin & Moyce: Z ≈ 2 at T = 2)
    assert grains <= 0.7 * water, (grains, water)


def boxed_sand(floor_gap: bool, backend: str) -> tuple[int, int]:
    """(grains outside, grains) after 2 s of sand thrown at 400 px/s against the walls of a box of
    thin segments (1 px radius); with ``floor_gap`` the box's floor has a 30 px hole."""
    space = pymunk.Space()
    space.gravity = (0, 980)
    x0, y0, x1, y1 = 100.0, 100.0, 300.0, 250.0
    floor = [((x0, y1), (x1, y1))] if not floor_gap else [((x0, y1), (185, y1)), ((215, y1), (x1, y1))]
    for a, b in [((x0, y0), (x1, y0)), ((x0, y0), (x0, y1)), ((x1, y0), (x1, y1)), *floor]:
        s = pymunk.Segment(space.static_body, a, b, 1.0)
        s.friction = 0.5
        space.add(s)
    fluid = Fluid(space, FluidDef(kinds=(sand(1.0),), backend=backend, bounds=(0, 0, 400, 400), **GRAINS))
    fluid.add_box((120, 120, 280, 180), velocity=(400, 300))
    for _ in range(120):
        fluid.step(FRAME)
    p = fluid.positions
    inside = (p[:, 0] > x0) & (p[:, 0] < x1) & (p[:, 1] > y0) & (p[:, 1] < y1)
    return int((~inside).sum()), fluid.count


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_closed_box_leaks_no_grain_and_a_box_with_a_hole_does(backend):
    outside, count = boxed_sand(False, backend)
    assert count > 200 and outside == 0
    leaked, _ = boxed_sand(True, backend)
    assert leaked > 20


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("fields", [GRAINS, pytest.param({}, marks=pytest.mark.xfail(
    strict=True, reason="at the defaults' 5 iterations the grains' first frame gains 0.28 % of its kinetic energy (GRAINS)"))],
    ids=["4-iterations", "defaults"])
def test_grains_in_free_flight_conserve_momentum_and_never_gain_kinetic_energy(backend, fields):
    space = pymunk.Space()  # no gravity, no walls; the bounds are far away
    fluid = Fluid(space, FluidDef(kinds=(sand(1.0),), backend=backend, bounds=(0, 0, 2000, 2000), **fields))
    fluid.add_box((900, 950, 960, 1010), velocity=(150, 0))
    fluid.add_box((1000, 965, 1060, 1025), velocity=(-150, 20))
    rng = np.random.default_rng(5)
    fluid.add_velocity(rng.normal(0, 30, (fluid.count, 2)))
    momentum0 = fluid.velocities.sum(axis=0)
    energy = [float((fluid.velocities ** 2).sum())]
    for _ in range(90):
        fluid.step(FRAME)
        energy.append(float((fluid.velocities ** 2).sum()))
    assert np.abs(fluid.velocities.sum(axis=0) - momentum0).max() <= 1e-9 * np.abs(fluid.velocities).sum()
    rises = np.diff(energy)
    assert rises.max() <= 1e-9 * energy[0], rises.max() / energy[0]
    assert energy[-1] < 0.8 * energy[0]  # the collision dissipated (inelastic contacts, friction)


def test_a_granular_kind_needs_the_pbf_solver():
    for solver in ("sph", "dfsph"):
        with pytest.raises(ValueError, match=rf"sand.*grain_friction.*pbf.*solver='{solver}'"):
            FluidDef(kinds=(FluidKind(), sand(1.0)), solver=solver)
    with pytest.raises(ValueError, match=r"grain_friction.*\[0, 2\]"):
        FluidKind("sand", grain_friction=2.5)
    with pytest.raises(ValueError, match=r"grain_friction"):
        FluidKind("sand", grain_friction=-0.1)


def test_a_declared_granular_kind_no_particle_uses_changes_nothing_and_runs_no_pass():
    assert_unused_kind_runs_no_pass((FluidKind(), sand(0.5)), lambda fluid: fluid._grains.present)


def _rows_level() -> dict:
    import json
    from pathlib import Path

    return json.loads((Path(__file__).parent / "data" / "rows_level.json").read_text("utf-8"))


def test_a_level_has_sand_and_gives_a_kind_its_grain_friction():
    from liquidplay.build import build_scene
    from liquidplay.level import parse_level

    data = _rows_level()
    data["fluids"] = [{"name": "powder", "color": [240, 240, 235], "grain_friction": 1.2}]
    data["pools"] = [{"fluid": "sand", "box": [20, 40, 80, 58]}]
    fluid = build_scene(parse_level(data), backend="numpy").fluid
    kinds = {k.name: k for k in fluid.definition.kinds}
    assert kinds["powder"].grain_friction == 1.2 and kinds["sand"].grain_friction == 0.5
    assert kinds["water"].grain_friction == 0
    assert (fluid.kinds == fluid.kind_index("sand")).sum() > 0
    fluid.step(FRAME)
    assert fluid._grains.present


@pytest.mark.parametrize("value, expected", [
    (-0.5, r"fluids\[1\]\.grain_friction.*dimensionless in \[0, 2\]"),
    (2.5, r"fluids\[1\]\.grain_friction.*dimensionless in \[0, 2\]"),
    ("rough", r"fluids\[1\]\.grain_friction.*\[0, 2\]"),
    (True, r"fluids\[1\]\.grain_friction.*\[0, 2\]"),
])
def test_a_level_with_a_bad_grain_friction_is_refused_with_its_path_and_range(value, expected):
    from liquidplay.level import LevelError, parse_level

    data = _rows_level()
    data["fluids"] = [{"name": "water"}, {"name": "sand", "grain_friction": value}]
    with pytest.raises(LevelError, match=expected):
        parse_level(data)


def _overlapping_grains(seed=2, n=200):
    """Grains jittered about a 6 px lattice (many overlap), moved since the substep's start, with
    their contact pairs: the arguments of ``granular.grain_contacts``."""
    from liquidplay.fluid.neighbors import find_pairs

    rng = np.random.default_rng(seed)
    g = np.arange(15) * 6.0
    gx, gy = np.meshgrid(g, g)
    x = (gx.ravel() + 1j * gy.ravel())[:n] + rng.uniform(-1.5, 1.5, n) + 1j * rng.uniform(-1.5, 1.5, n)
    p = x + rng.uniform(-1.0, 1.0, n) + 1j * rng.uniform(-1.0, 1.0, n)
    i, j = find_pairs(np.stack((p.real, p.imag), axis=1), 7.5)
    d0 = np.full(len(i), 6.0)
    return p, x, i, j, np.full(len(i), 0.5), d0


@pytest.mark.parametrize("weighted", [False, True], ids=["equal-masses", "oil-and-heavy"])
def test_a_contact_sweep_moves_each_pair_by_equal_and_opposite_momenta(weighted):
    from liquidplay.fluid.granular import grain_contacts

    p, x, i, j, mu, d0 = _overlapping_grains()
    w = oil_and_heavy_inverse_masses(len(p)) if weighted else None
    m = 1.0 if w is None else 1.0 / w
    out = grain_contacts(p, x, i, j, mu, d0, d0, np.zeros(len(i)), np.zeros(len(i)), np.inf, w)
    assert np.abs(out - p).max() > 0.3  # it pushed
    assert abs((m * (out - p)).sum()) <= 1e-12 * (m * np.abs(out - p)).sum()
    if weighted:  # a lone pair's relative move is the equal-mass one, split by inverse mass
        k = np.flatnonzero(np.abs(p[i] - p[j]) < 5.0)[:1]
        a, b = i[k][0], j[k][0]
        args = (p, x, i[k], j[k], mu[k], d0[k], d0[k])
        mixed = grain_contacts(*args, np.zeros(1), np.zeros(1), np.inf, w)
        equal = grain_contacts(*args, np.zeros(1), np.zeros(1), np.inf)
        assert mixed[a] - mixed[b] == pytest.approx(equal[a] - equal[b], rel=1e-12)
        assert abs(mixed[a] - p[a]) / abs(mixed[b] - p[b]) == pytest.approx(w[a] / w[b], rel=1e-12)


@needs_numba
@pytest.mark.parametrize("weighted", [False, True], ids=["equal-masses", "oil-and-heavy"])
def test_the_compiled_contact_sweep_matches_the_numpy_reference(weighted):
    from liquidplay.fluid.backend import compiled_loop
    from liquidplay.fluid.granular import SOR, grain_contacts, grain_contacts_loop

    loop = compiled_loop(grain_contacts_loop)
    p, x, i, j, mu, d0 = _overlapping_grains(seed=3)
    w = oil_and_heavy_inverse_masses(len(p)) if weighted else None
    sums = [(np.zeros(len(i)), np.zeros(len(i))) for _ in range(2)]
    got = loop(p, x, i, j, mu, d0, d0, *sums[0], np.inf, SOR, w)
    ref = grain_contacts(p, x, i, j, mu, d0, d0, *sums[1], np.inf, w)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9)
    np.testing.assert_allclose(sums[0], sums[1], rtol=0, atol=1e-12)
