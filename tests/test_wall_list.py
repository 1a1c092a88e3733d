"""The walls' contact list and density (``liquidplay.fluid.wall_list``) and the adaptive
iteration count (``FluidDef.density_tolerance``)."""

import numpy as np
import pymunk
import pytest

from liquidplay import Fluid, FluidDef
from liquidplay.fluid.pipeline import Substep
from tests.conftest import BACKENDS

DT = 1 / 60
S = 6.0


def _first_row_density(floor: str, backend: str, kernel: str = "wendland") -> np.ndarray:
    """The solver's density (walls' density on) of the bottom row of a rest lattice 8 rows deep,
    resting a radius above a floor: one segment, a chain of short segments, or the bounds; ``kernel``:
    the PBF kernel (each at its own default support)."""
    space = pymunk.Space()
    y_floor = 200.0
    if floor == "segment":
        space.add(pymunk.Segment(space.static_body, (-50, y_floor), (450, y_floor), 0.0))
    elif floor == "chain":
        xs = np.linspace(-50, 450, 60)  # joints every ~8.5 px, at no fixed phase to the lattice
        space.add(*[pymunk.Segment(space.static_body, (a, y_floor), (b, y_floor), 0.0) for a, b in zip(xs, xs[1:])])
    bottom = y_floor if floor != "bounds" else 200.0
    fluid = Fluid(space, FluidDef(spacing=S, wall_density=True, backend=backend, pbf_kernel=kernel),
                  bounds=(-100, -100, 500, bottom if floor == "bounds" else 300))
    xs = np.arange(100, 300, S) + 0.5 * S
    ys = bottom - 0.5 * S - S * np.arange(8)
    x, y = np.meshgrid(xs, ys)
    fluid.add_particles(np.stack((x.ravel(), y.ravel()), 1))
    fluid._sort()
    walls, _ = fluid._begin_step()
    s = Substep(DT, walls, False)
    s.x = s.p = fluid._z.copy()
    s.keys = None
    from liquidplay.fluid import pipeline
    pipeline.find_neighbours(fluid, s)
    pipeline.list_walls(fluid, s)
    wall = s.near_walls.density(s.p, fluid._wall_tables, fluid.bounds, fluid.backend)
    d = fluid.definition
    rho = fluid.backend.pbf_iteration(s.p.copy(), s.i, s.j, fluid.h, fluid.mass, d.rest_density, d.relaxation,
                                      0.0, 0.2 * fluid.h, 4, fluid._grad_ref, d.omega, wall=wall,
                                      kernel=fluid._kernel)
    z = fluid._z
    row = np.flatnonzero((np.abs(z.imag - ys[0]) < 1e-6) & (z.real > 130) & (z.real < 270))
    return rho[row] / d.rest_density


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("floor", ["segment", "chain", "bounds"])
@pytest.mark.parametrize("kernel", ["wendland", "poly6"])
def test_the_rest_lattice_resting_on_a_wall_is_at_rest_density_with_the_walls_density(kernel, floor, backend):
    """The rest lattice is at ρ0 by construction of the particle mass; its bottom row, a radius
    above a wall, counts the lattice continued behind the wall, so it reads ρ0 too (within the
    along-the-wall average: 1 %), whether the wall is one segment, a chain of short segments
    joined end to end (the joints read no denser) or a world bound, with either kernel."""
    rho = _first_row_density(floor, backend, kernel)
    assert len(rho) > 20
    np.testing.assert_allclose(rho, 1.0, atol=0.01)


def _film(backend: str, **fields):
    """A film two particles thick resting against a frictionless vertical wall, released."""
    space = pymunk.Space()
    space.gravity = (0, 980)
    wall = pymunk.Segment(space.static_body, (100, 0), (100, 1000), 0.0)
    wall.friction = 0.0
    space.add(wall)
    fluid = Fluid(space, FluidDef(spacing=S, backend=backend, **fields), bounds=(0, 0, 400, 1200))
    ys = 100 + S * np.arange(30)
    for col in range(2):
        fluid.add_particles(np.stack((np.full(len(ys), 100 + (col + 0.5) * S), ys), 1))
    return fluid


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_thin_film_on_a_frictionless_wall_falls_freely_with_the_walls_density(backend):
    """The walls' density only pushes (the constraint corrects compression only): a film two
    particles thick against a frictionless wall falls as in free fall, g·t after t = 0.25 s
    (within 3 %), and does not climb or cling to the wall."""
    fluid = _film(backend, walls_each_iteration=True, wall_density=True)
    frames = 15
    for _ in range(frames):
        fluid.step(DT)
    vy = fluid.velocities[:, 1]
    assert np.mean(vy) == pytest.approx(980 * frames * DT, rel=0.03)
    assert fluid.positions[:, 0].min() >= 100.0 + 0.5 * S - 1e-6  # never into the wall


def _pool(depth_rows: int, backend: str = "numba", **fields):
    space = pymunk.Space()
    space.gravity = (0, 980)
    fluid = Fluid(space, FluidDef(spacing=S, backend=backend, **fields), bounds=(0, 0, 240, depth_rows * S + 60))
    fluid.add_box((0, 60, 240, depth_rows * S + 60))
    return fluid


@pytest.mark.parametrize("backend", BACKENDS)
def test_the_adaptive_iteration_count_stops_early_in_shallow_water_and_iterates_in_deep(backend):
    """With ``density_tolerance`` the iterations of a substep stop once the mean compression the
    solver sees is within it: a settled pool 6 rows deep needs fewer than a pool 40 rows deep,
    which iterates to the cap; the same start gives the same iterations and the same state."""
    fields = dict(iterations=8, density_tolerance=0.003, min_iterations=1)
    counts = {}
    for rows in (6, 40):
        runs = []
        for _ in range(2):
            fluid = _pool(rows, backend, **fields)
            its = []
            for frame in range(60):
                fluid.step(DT)
                if frame >= 40:
                    its += fluid.last_iterations
            runs.append((its, fluid.positions.tobytes()))
        assert runs[0] == runs[1]
        counts[rows] = np.mean(runs[0][0])
    assert counts[6] < 3.0
    assert counts[40] > counts[6] + 2.0


def test_a_fixed_iteration_count_runs_every_iteration():
    fluid = _pool(6, "numpy")
    fluid.step(DT)
    assert fluid.last_iterations == [FluidDef().iterations] * FluidDef().substeps


@pytest.mark.parametrize("fields, message", [
    (dict(iterations=3, min_iterations=4), "min_iterations 4 must be at most iterations"),
    (dict(wall_density="yes"), "wall_density"),
    (dict(density_tolerance=0.5), "density_tolerance"),
])
def test_bad_iteration_and_wall_fields_raise_a_clear_error(fields, message):
    with pytest.raises(ValueError, match=message):
        FluidDef(**fields)


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_list_for_some_particles_holds_their_walls_and_leaves_the_bounds_out_on_request(backend):
    """``WallList.build_for``: the list of a subset of the particles is the full list's entries of
    those particles (indices into all of them); without the bounds it drops the bounds' particles
    and the edges lying on a bound (the bounds' own rows count there), keeping the others."""
    from liquidplay.fluid.backend import get_backend
    from liquidplay.fluid.boundary import Colliders
    from liquidplay.fluid.wall_list import WallList

    be = get_backend(backend)
    space = pymunk.Space()
    on_bound = pymunk.Segment(space.static_body, (0, 200), (200, 200), 0.0)  # the bottom bound
    inside = pymunk.Segment(space.static_body, (100, 0), (100, 150), 0.0)
    space.add(on_bound, inside)
    walls = Colliders.from_shapes([on_bound, inside], margin=S / 2)
    walls.backend = be
    box = (0.0, 0.0, 200.0, 200.0)
    p = np.array([50 + 197j, 97 + 100j, 150 + 100j, 103 + 198j])
    args = (box, 2 * S - S / 2, S / 2, S / 2, be)
    full = WallList.build(walls, p, *args)
    some = np.array([0, 1, 3])
    part = WallList.build_for(walls, p, some, *args)
    keep = np.isin(full.tp, some)
    assert part.tp.tolist() == full.tp[keep].tolist() and part.tc.tolist() == full.tc[keep].tolist()
    assert part.near.tolist() == [k for k in full.near.tolist() if k in some]
    assert len(part.psi) == len(p)
    off = WallList.build_for(walls, p, some, *args, bounds=False)
    assert len(off.near) == 0
    assert 3 in part.tp.tolist() and 3 in part.near.tolist()  # on the floor segment and the bound
    assert off.tc.tolist() == [1] and off.tp.tolist() == [1]  # only the inside segment's triple


def test_a_list_restricted_to_some_particles_gives_them_the_whole_lists_density_to_the_bit():
    """``WallList.restricted``: the walls' and bounds' density of a few particles, renumbered,
    equals what the whole list gives them (``pipeline.settle_placed`` settles a placement on
    the few particles it touches with it); particles near no wall read zero."""
    from liquidplay.fluid.backend import NUMPY
    from liquidplay.fluid.boundary import Colliders
    from liquidplay.fluid.wall_list import WallList, bound_cover, wall_tables

    space = pymunk.Space()
    floor = pymunk.Segment(space.static_body, (0, 200), (200, 200), 0.0)  # on the bottom bound
    post = pymunk.Segment(space.static_body, (100, 60), (100, 150), 1.0)
    box = pymunk.Poly(space.static_body, [(30, 40), (60, 40), (60, 70), (30, 70)])
    space.add(floor, post, box)
    walls = Colliders.from_shapes([floor, post, box], margin=S / 2)
    walls.backend = NUMPY
    bounds = (0.0, 0.0, 200.0, 200.0)
    h = 2.3 * S
    rng = np.random.default_rng(3)
    p = rng.uniform(S / 2, 200 - S / 2, 300) + 1j * rng.uniform(S / 2, 200 - S / 2, 300)
    whole = WallList.build(walls, p, bounds, h - S / 2, S / 2, S / 2, NUMPY)
    whole.cover = bound_cover(walls, bounds, S)
    tables = wall_tables(S, h)
    psi, grad, _ = whole.density(p, tables, bounds, NUMPY)
    rows = np.unique(np.concatenate((whole.tp[::3], whole.near[::2], [0, 1, 2])))
    part = whole.restricted(rows)
    assert len(part.psi) == len(rows) and len(part.pi) == 0
    psi_part, grad_part, _ = part.density(p.take(rows), tables, bounds, NUMPY)
    assert np.any(psi_part > 0) and np.any(psi_part == 0)
    assert psi_part.tolist() == psi.take(rows).tolist()
    assert grad_part.tolist() == grad.take(rows).tolist()


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_segment_of_no_length_next_to_water_neither_crashes_nor_spoils_it(backend):
    """A segment from a point to itself (a level or a caller may make one) has no face: it carries
    no density (there is no direction to continue the lattice in) but still holds particles off
    like a point of its radius; the water stays finite and in the box."""
    space = pymunk.Space()
    space.gravity = (0, 980)
    space.add(pymunk.Segment(space.static_body, (100, 100), (100, 100), 0.0),
              pymunk.Segment(space.static_body, (60, 150), (60, 150), 2.0))
    fluid = Fluid(space, FluidDef(spacing=S, wall_density=True, backend=backend), bounds=(0, 0, 200, 200))
    fluid.add_box((40, 60, 160, 190))
    n = fluid.count
    for _ in range(30):
        fluid.step(DT)
    p = fluid.positions
    assert fluid.count == n and np.isfinite(p).all() and np.isfinite(fluid.velocities).all()
    assert np.hypot(p[:, 0] - 60, p[:, 1] - 150).min() >= 2.0 + fluid.wall_radius - 1e-6
