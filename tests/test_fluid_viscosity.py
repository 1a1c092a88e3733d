"""A fluid kind's own viscosity (``FluidKind.viscosity``) and wall particles (``FluidKind.wall``).

The viscosity is checked as the issue's table asks: its effective kinematic viscosity ν is
calibrated on a shear wave (a stress-free slab whose mode u = U cos(πy/H) decays as
exp(−ν π² t / H²)), then plane Poiseuille flow between two walls of wall particles under a body
force g is predicted from that ν alone: u(y) = g y (L − y) / (2ν), peak g L² / (8ν).
"""

import numpy as np
import pymunk
import pytest

from liquidplay.fluid import Fluid, FluidDef, FluidKind
from liquidplay.fluid.fluid import FAST
from liquidplay.fluid.viscosity import viscous_sweeps, viscous_sweeps_loop
from tests.conftest import BACKENDS, needs_numba, assert_unused_kind_runs_no_pass, oil_and_heavy_inverse_masses

FRAME = 1 / 60
S = 6.0  # the default spacing
OOZE = FluidKind("ooze", viscosity=1000.0)
WALL = FluidKind("wall", wall=True)
CASES = [pytest.param("pbf", "numpy", id="pbf-numpy"),
         pytest.param("pbf", "numba", id="pbf-numba", marks=needs_numba),
         pytest.param("sph", "numba", id="sph-numba", marks=needs_numba)]


def _rows(points: np.ndarray) -> np.ndarray:
    """The points in a canonical order (the fluid reorders its particles)."""
    return points[np.lexsort((points[:, 1], points[:, 0]))]


def shear_wave_viscosity(solver: str, backend: str, kind: FluidKind = OOZE, rows: int = 20) -> float:
    """ν (px²/s) from the decay of the slowest shear mode of a free slab in zero gravity."""
    space = pymunk.Space()
    fluid = Fluid(space, FluidDef(kinds=(kind,), solver=solver, backend=backend, bounds=(0, 0, 600, 400)))
    depth, top = rows * S, 140.0
    fluid.add_box((60, top, 540, top + depth))
    vx = 30.0 * np.cos(np.pi * (fluid.positions[:, 1] - top) / depth)
    fluid.add_velocity(np.stack((vx, 0 * vx), axis=1))
    times, amplitudes = [], []
    for _ in range(50):
        fluid.step(FRAME)
        z, v = fluid.positions, fluid.velocities
        mid = np.flatnonzero((z[:, 0] > 180) & (z[:, 0] < 420))  # far from the slab's ends
        c = np.cos(np.pi * (z[mid, 1] - top) / depth)
        times.append(fluid.time)
        amplitudes.append((v[mid, 0] * c).sum() / (c * c).sum())
    rate = -np.polyfit(times[4:], np.log(amplitudes[4:]), 1)[0]
    return rate * depth * depth / np.pi**2


def poiseuille_profile(solver: str, backend: str, g: float = 100.0, rows: int = 10):
    """(y of each fluid row from the channel's lower wall row, mean u_x of the row) after 2.5 s
    of flow along a channel between two walls three wall particles thick."""
    space = pymunk.Space()
    space.gravity = (g, 0)
    fluid = Fluid(space, FluidDef(kinds=(OOZE, WALL), solver=solver, backend=backend, bounds=(0, 0, 700, 260)))
    top = 100.0
    fluid.add_box((0, top - 3 * S, 700, top), kind=1)
    fluid.add_box((0, top + rows * S, 700, top + (rows + 3) * S), kind=1)
    fluid.add_box((30, top, 390, top + rows * S))
    walls = fluid.positions[fluid.kinds == 1].copy()
    for _ in range(150):
        fluid.step(FRAME)
    np.testing.assert_array_equal(_rows(fluid.positions[fluid.kinds == 1]), _rows(walls))
    z, v = fluid.positions, fluid.velocities
    sel = np.flatnonzero((fluid.kinds == 0) & (z[:, 0] > 250) & (z[:, 0] < 370))
    row = np.clip(((z[sel, 1] - top) // S).astype(int), 0, rows - 1)
    u = np.array([v[sel[row == r], 0].mean() for r in range(rows)])
    # The wall particles hold u = 0 at their centres: the lower no-slip plane is the centre line of
    # the first wall row, half a spacing below the first fluid row.
    y = (np.arange(rows) + 1.0) * S
    return y, u, (rows + 1) * S


@pytest.mark.parametrize("solver, backend", CASES)
def test_poiseuille_flow_peaks_where_the_shear_calibrated_viscosity_predicts(solver, backend):
    nu = shear_wave_viscosity(solver, backend)
    g = 100.0
    y, u, width = poiseuille_profile(solver, backend, g)
    a, b, c = np.polyfit(y, u, 2)
    fit = np.polyval((a, b, c), y)
    assert np.sqrt(np.mean((u - fit) ** 2)) < 0.02 * u.max()  # parabolic
    # Its zeros are the no-slip planes: the centre lines of the first wall rows, 0 and width.
    np.testing.assert_allclose(np.sort(np.roots((a, b, c)).real), [0.0, width], atol=0.15 * S)
    peak = c - b * b / (4 * a)
    assert peak == pytest.approx(g * width**2 / (8 * nu), rel=0.10)


def test_the_shear_wave_decays_at_the_kinds_viscosity_plus_the_solvers_own():
    water = shear_wave_viscosity("pbf", "numpy", FluidKind())
    ooze = shear_wave_viscosity("pbf", "numpy", OOZE)
    assert abs(water) < 150  # the solver's own: none without XSPH (its default), some from the lattice's disorder
    assert ooze - water == pytest.approx(OOZE.viscosity, rel=0.10)


def _slump_front(kind: FluidKind, backend: str, floor: str = "segment", frames: int = 36, **fields) -> float:
    """The front of a column 60 wide and 120 tall after ``frames`` frames on a static segment
    floor, or on a floor of wall particles (``floor="particles"``)."""
    space = pymunk.Space()
    space.gravity = (0, 980)
    fluid = Fluid(space, FluidDef(kinds=(kind, WALL), backend=backend, bounds=(0, 0, 500, 200), **fields))
    if floor == "particles":
        fluid.add_box((0, 188, 500, 200), kind=1)
    else:
        space.add(pymunk.Segment(space.static_body, (-10, 191), (510, 191), 0))
    fluid.add_box((0, 68, 60, 188))
    for _ in range(frames):
        fluid.step(FRAME)
    return float(fluid.positions[fluid.kinds == 0, 0].max())


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_viscous_column_slumps_measurably_slower_than_water(backend):
    water = _slump_front(FluidKind(), backend)
    ooze = _slump_front(FluidKind("ooze", viscosity=2000.0), backend)
    assert water > 200  # water has run well out across the floor by 0.6 s
    assert ooze - 60 < 0.6 * (water - 60)


@pytest.mark.parametrize("fields", [
    FAST,
    pytest.param({}, marks=pytest.mark.xfail(strict=True, reason=(
        "with the walls' density (the default) a viscous column slumps 1.3x as far on a static segment as on "
        "wall particles (163 against 131 px in 0.8 s): its floor row rests on the walls' density up to a radius "
        "off, where the no-slip hold, which acts on the projection's contacts, misses most of it")))],
    ids=["fast", "defaults"])
def test_a_viscous_kind_holds_to_a_static_wall_as_to_a_wall_of_wall_particles(fields):
    ooze = FluidKind("ooze", viscosity=2000.0)
    on_segment = _slump_front(ooze, "numpy", "segment", 48, **fields)
    on_particles = _slump_front(ooze, "numpy", "particles", 48, **fields)
    assert on_segment - 60 == pytest.approx(on_particles - 60, rel=0.05)


def _random_pairs(n=300, seed=3):
    rng = np.random.default_rng(seed)
    z = rng.uniform(0, 60, n) + 1j * rng.uniform(0, 60, n)
    i, j = np.triu_indices(n, 1)
    close = np.abs(z[i] - z[j]) < 12.0
    v = rng.normal(0, 50, n) + 1j * rng.normal(0, 50, n)
    nu = np.where(rng.random(n) < 0.7, rng.uniform(0, 8000, n), 0.0)
    return v, z, i[close].astype(np.intp), j[close].astype(np.intp), nu


@pytest.mark.parametrize("weighted", [False, True], ids=["equal-masses", "oil-and-heavy"])
def test_the_viscous_sweeps_conserve_momentum_and_never_add_kinetic_energy(weighted):
    v, z, i, j, nu = _random_pairs()
    w = oil_and_heavy_inverse_masses(len(v)) if weighted else None
    m = 1.0 if w is None else 1.0 / w
    out = viscous_sweeps(v, z, i, j, nu, 12.0, 0.0256, 1 / 60, w)  # several sweeps at this ν·Δt
    assert abs((m * out).sum() - (m * v).sum()) < 1e-9 * (m * np.abs(v)).sum()
    assert (m * np.abs(out) ** 2).sum() < (m * np.abs(v) ** 2).sum()
    assert np.abs(out - v).max() > 1.0  # it did act
    # A pair where neither particle is viscous exchanges nothing.
    still = nu == 0
    lonely = still & ~np.isin(np.arange(len(v)), np.concatenate((i[nu[j] > 0], j[nu[i] > 0])))
    np.testing.assert_array_equal(out[lonely], v[lonely])


@needs_numba
@pytest.mark.parametrize("weighted", [False, True], ids=["equal-masses", "oil-and-heavy"])
def test_the_compiled_viscous_sweeps_match_the_numpy_reference(weighted):
    from liquidplay.fluid.backend import compiled_loop

    v, z, i, j, nu = _random_pairs()
    w = oil_and_heavy_inverse_masses(len(v)) if weighted else None
    loop = compiled_loop(viscous_sweeps_loop)
    np.testing.assert_allclose(loop(v, z, i, j, nu, 12.0, 0.0256, 1 / 60, 64, w),
                               viscous_sweeps(v, z, i, j, nu, 12.0, 0.0256, 1 / 60, w), rtol=0, atol=1e-9)


def test_a_light_particle_takes_more_of_a_viscous_exchange_than_a_heavy_one():
    """One pair, oil (0.8) against a heavy kind (2.0): the relative velocity relaxes as between
    equal masses, and each takes its inverse-mass share, 2.0/2.8 and 0.8/2.8 of it."""
    v = np.array([100.0 + 0j, 0j])
    z = np.array([0j, 6.0 + 0j])
    i, j = np.array([0], dtype=np.intp), np.array([1], dtype=np.intp)
    nu = np.array([1000.0, 1000.0])
    equal = viscous_sweeps(v, z, i, j, nu, 12.0, 0.0256, 1 / 240)
    mixed = viscous_sweeps(v, z, i, j, nu, 12.0, 0.0256, 1 / 240, np.array([1 / 0.8, 1 / 2.0]))
    assert (mixed[0] - mixed[1]).real == pytest.approx((equal[0] - equal[1]).real, rel=1e-12)
    assert 0.8 * mixed[0] + 2.0 * mixed[1] == pytest.approx(0.8 * 100.0, rel=1e-12)
    assert (v[0] - mixed[0]).real / (100.0 - (equal[0] - equal[1]).real) == pytest.approx(2.0 / 2.8, rel=1e-12)


@needs_numba
def test_the_compiled_pass_equals_the_numpy_reference_bit_for_bit_with_mixed_held_and_no_viscous_kinds():
    from liquidplay.fluid.backend import NUMPY, compiled_loop, get_backend
    from liquidplay.fluid.viscosity import KindViscosity

    v, z, i, j, _ = _random_pairs()
    n = len(v)
    rng = np.random.default_rng(8)
    kinds = (np.arange(n) % 3).astype(np.int16)  # water, ooze, syrup
    normal = np.where(rng.random(n) < 0.3, np.exp(1j * rng.uniform(0, 6.3, n)), 0)  # touching something
    own = rng.integers(-1, 6, n).astype(np.intp)  # walls 0..3, bodies 4 and 5, the bounds −1
    table = (FluidKind(), FluidKind("ooze", viscosity=5000.0), FluidKind("syrup", viscosity=800.0))
    numba = get_backend("numba")
    for kinds_now in (kinds, np.zeros_like(kinds)):
        ref, fast = KindViscosity(table, S, 12.0), KindViscosity(table, S, 12.0)
        ref.present = fast.present = True
        expected = ref.run(v, z, kinds_now, i, j, normal, own, 4, 1 / 60, NUMPY)
        got = fast.run(v, z, kinds_now, i, j, normal, own, 4, 1 / 60, numba)
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9)  # the sweeps sum in another order
        assert fast.present == ref.present == bool(kinds_now.any())
        assert (np.abs(expected - v).max() > 1.0) == bool(kinds_now.any())  # acts only with a viscous kind
    # Byte for byte: the compiled sweeps over the pairs with a viscous end, then the numpy hold.
    fast.present = True
    nu = fast.kind_nu.take(kinds)
    keep = (nu.take(i) > 0) | (nu.take(j) > 0)
    sheared = compiled_loop(viscous_sweeps_loop)(v, z, i[keep], j[keep], nu, 12.0, fast.scale, 1 / 60, 64, None)
    held = fast.hold_at_walls(sheared, kinds, normal, own, 4, 1 / 60)
    assert held.tobytes() == fast.run(v, z, kinds, i, j, normal, own, 4, 1 / 60, numba).tobytes()
    assert (held != sheared).sum() > 10  # the walls held some viscous particles


@pytest.mark.parametrize("backend", BACKENDS)
def test_wall_particles_hold_still_and_a_wall_three_particles_thick_holds_water(backend):
    """Water thrown on a floor of wall particles three thick stays above its lower edge; without
    the floor (the control) it falls through to the bounds. (One particle thick lets ~15 % through:
    the density constraint is soft, so wall particles are no barrier yet.)"""
    for with_wall in (True, False):
        space = pymunk.Space()
        space.gravity = (0, 980)
        fluid = Fluid(space, FluidDef(kinds=(FluidKind(), WALL), backend=backend, bounds=(0, 0, 240, 300)))
        if with_wall:
            fluid.add_box((0, 150, 240, 168), kind=1)
        fluid.add_box((30, 60, 210, 144), velocity=(0, 200))
        anchors = fluid.positions[fluid.kinds == 1].copy()
        for _ in range(90):
            fluid.step(FRAME)
        water = fluid.positions[fluid.kinds == 0]
        below = int((water[:, 1] > 168).sum())
        if with_wall:
            assert below == 0
            np.testing.assert_array_equal(_rows(fluid.positions[fluid.kinds == 1]), _rows(anchors))
            assert np.all(fluid.velocities[fluid.kinds == 1] == 0)
        else:
            assert below > 0.9 * len(water)


def test_bad_viscosity_or_wall_values_name_the_field_and_range():
    with pytest.raises(ValueError, match=r"FluidKind\.viscosity: got -1.*\[0, 10000\] px²/s"):
        FluidKind("ooze", viscosity=-1.0)
    with pytest.raises(ValueError, match=r"FluidKind\.viscosity"):
        FluidKind("ooze", viscosity=float("nan"))
    with pytest.raises(ValueError, match=r"FluidKind\.wall must be True or False"):
        FluidKind("wall", wall=1)


def _rows_level() -> dict:
    import json
    from pathlib import Path

    return json.loads((Path(__file__).parent / "data" / "rows_level.json").read_text("utf-8"))


def test_a_level_gives_its_kinds_viscosity_and_ooze_is_viscous_by_default():
    from liquidplay.build import build_scene
    from liquidplay.level import parse_level

    data = _rows_level()
    data["fluids"] = [{"name": "syrup", "color": [200, 140, 40], "viscosity": 800}]
    kinds = {k.name: k for k in build_scene(parse_level(data), backend="numpy").fluid.definition.kinds}
    assert kinds["syrup"].viscosity == 800 and kinds["ooze"].viscosity == 1500 and kinds["water"].viscosity == 0


@pytest.mark.parametrize("value", [-1, 10001, "thick", True])
def test_a_level_with_a_bad_viscosity_is_refused_with_its_path_and_range(value):
    from liquidplay.level import LevelError, parse_level

    data = _rows_level()
    data["fluids"] = [{"name": "water"}, {"name": "ooze", "viscosity": value}]
    with pytest.raises(LevelError, match=r"fluids\[1\]\.viscosity.*\[0, 10000\]"):
        parse_level(data)


def test_a_declared_viscosity_no_particle_uses_changes_nothing_and_runs_no_pass():
    # The wall kind is declared too: no anchors are kept while no particle is a wall particle.
    assert_unused_kind_runs_no_pass((FluidKind(), OOZE, WALL),
                                    lambda fluid: fluid._viscosity.present or fluid._extras.anchor is not None)


@needs_numba
def test_the_compiled_fma_rounds_once_and_numpys_complex_product_is_reproduced():
    """``fused_multiply_add`` compiles to one rounding of x·y + z (the exact reference), and the
    rounding ``numpy_rounding`` reports gives numpy's complex products bit for bit."""
    import numba

    from liquidplay.fluid.complex_product import fma_intrinsic, fused_multiply_add, numpy_rounding

    fma = fma_intrinsic()

    @numba.njit
    def fused(x, y, z):
        out = np.empty(x.shape[0])
        for k in range(x.shape[0]):
            out[k] = fma(x[k], y[k], z[k])
        return out

    rng = np.random.default_rng(21)
    x, y, z = rng.normal(size=(3, 500))
    x[:3], y[:3], z[:3] = (1 + 2.0**-30, 1 - 2.0**-30, -1.0), (1 + 2.0**-30, 1 + 2.0**-30, 0.0), (-1.0, -1.0, 0.0)
    ref = np.array([fused_multiply_add(a, b, c) for a, b, c in zip(x.tolist(), y.tolist(), z.tolist())])
    assert fused(x, y, z).tobytes() == ref.tobytes()
    assert (ref != x * y + z).any()  # the single rounding shows
    a = rng.normal(size=300) + 1j * rng.normal(size=300)
    b = rng.normal(size=300) + 1j * rng.normal(size=300)
    mode = numpy_rounding()
    if mode is None:
        pytest.skip("this numpy rounds complex products neither fused nor plain")
    if mode == "fused":
        re = [fused_multiply_add(p.real, q.real, -(p.imag * q.imag)) for p, q in zip(a, b)]
        im = [fused_multiply_add(p.real, q.imag, p.imag * q.real) for p, q in zip(a, b)]
    else:
        re = [p.real * q.real - p.imag * q.imag for p, q in zip(a, b)]
        im = [p.real * q.imag + p.imag * q.real for p, q in zip(a, b)]
    expected = np.empty(len(a), dtype=complex)
    expected.real, expected.imag = re, im
    assert (a * b).tobytes() == expected.tobytes()


@needs_numba
def test_the_pass_blends_in_numpy_where_numpys_complex_rounding_is_unknown(monkeypatch):
    """With the rounding unknown (``numpy_rounding`` None) the compiled pass leaves the held
    particles' blend to numpy: the same bytes as the compiled blend where numpy fuses, and the
    held particles are really blended."""
    from liquidplay.fluid import viscosity
    from liquidplay.fluid.backend import get_backend
    from liquidplay.fluid.viscosity import KindViscosity

    v, z, i, j, _ = _random_pairs()
    n = len(v)
    rng = np.random.default_rng(11)
    kinds = (np.arange(n) % 3).astype(np.int16)
    normal = np.where(rng.random(n) < 0.3, np.exp(1j * rng.uniform(0, 6.3, n)), 0)
    own = rng.integers(-1, 6, n).astype(np.intp)
    table = (FluidKind(), FluidKind("ooze", viscosity=5000.0), FluidKind("syrup", viscosity=800.0))
    numba = get_backend("numba")
    measured = viscosity.numpy_rounding()
    runs = []
    for rounding in (measured, None):
        monkeypatch.setattr(viscosity, "numpy_rounding", lambda r=rounding: r)
        kv = KindViscosity(table, S, 12.0)
        kv.present = True
        runs.append(kv.run(v, z, kinds, i, j, normal, own, 4, 1 / 60, numba))
    compiled, in_numpy = runs
    if measured is not None:
        assert compiled.tobytes() == in_numpy.tobytes()
    held = (normal != 0) & (kv.kind_nu.take(kinds) > 0) & (own < 4)
    sheared = kv.apply(v, z, kinds, i, j, 1 / 60)
    assert held.sum() > 10
    assert np.abs(in_numpy[held] - sheared[held]).max() > 1.0  # the walls slowed them
