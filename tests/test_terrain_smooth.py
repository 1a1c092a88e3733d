"""The smoothed terrain outline: closed, correctly oriented, close to the cells, smooth on curves,
and still a wall that fluid flowing fast along a curve and a rolling ball cannot get through."""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
import pymunk
import pytest

from liquidplay import Fluid, FluidDef
from liquidplay.terrain import Material, Terrain
from liquidplay.terrain_outline import contour_pieces
from tests.conftest import needs_numba

CELL = 2.0  # the shipped levels' cell size
DT = 1 / 60


def dist_to_segments(points, a, b):
    """Distance from each point (n, 2) to the nearest of the segments a→b (m, 2)."""
    p = points[:, None, :]
    e = (b - a)[None]
    t = np.clip(((p - a[None]) * e).sum(-1) / np.maximum((e * e).sum(-1), 1e-12), 0, 1)
    q = a[None] + t[..., None] * e
    return np.sqrt(((p - q) ** 2).sum(-1)).min(axis=1)


def inside_outline(points, a, b):
    """Even-odd test of each point against the closed outline a→b (a ray towards +x)."""
    px, py = points[:, 0:1], points[:, 1:2]
    ax, ay, bx, by = a[None, :, 0], a[None, :, 1], b[None, :, 0], b[None, :, 1]
    crosses = (ay <= py) != (by <= py)
    x_at = ax + (py - ay) * (bx - ax) / np.where(by != ay, by - ay, 1.0)
    return ((crosses & (x_at > px)).sum(axis=1) % 2) == 1


def random_blobs(rng, rows, cols, n=12):
    yy, xx = np.mgrid[0:rows, 0:cols]
    grid = np.zeros((rows, cols), np.uint8)
    for _ in range(n):
        cy, cx, r = rng.uniform(0, rows), rng.uniform(0, cols), rng.uniform(2, 9)
        grid[(yy - cy) ** 2 + (xx - cx) ** 2 < r * r] = rng.integers(1, 3)
    grid[rng.random((rows, cols)) < 0.03] = Material.ROCK  # lone cells and diagonal touches
    return grid


def test_chunked_contour_is_the_contour_of_the_whole_grid_and_closes_across_seams():
    rng = np.random.default_rng(4)
    grid = random_blobs(rng, 45, 53)
    t = Terrain(grid, cell_size=CELL, chunk_cells=8)
    pieces = []
    for i in range(t.chunk_rows):
        for j in range(t.chunk_cols):
            r0, c0 = 8 * i, 8 * j
            a, b, _ = contour_pieces(grid, r0, min(r0 + 8, 45), c0, min(c0 + 8, 53))
            pieces += [tuple(v) for v in np.hstack([a, b]).tolist()]
    a, b, _ = contour_pieces(grid, 0, 45, 0, 53)
    whole = [tuple(v) for v in np.hstack([a, b]).tolist()]
    assert sorted(pieces) == sorted(whole) and len(whole) > 200
    # After simplification every endpoint still has one segment arriving per segment leaving:
    # the outline is a set of closed curves, even where chunks meet.
    a, b, _ = t.segments()
    assert Counter(map(tuple, a.tolist())) == Counter(map(tuple, b.tolist()))


def test_outline_has_solid_on_its_right_and_covers_every_solid_cell_within_its_bound():
    rng = np.random.default_rng(8)
    grid = random_blobs(rng, 40, 50)
    t = Terrain(grid, cell_size=CELL, chunk_cells=16)
    # The raw contour: of the four cell centres around each piece, those to its right (screen,
    # y down) are solid and those to its left empty; the piece's material is a solid one's.
    a, b, m = contour_pieces(grid, 0, 40, 0, 50)
    a, b = a * 0.5 * CELL, b * 0.5 * CELL
    d = b - a
    mid = 0.5 * (a + b)
    tl = np.floor(mid / CELL - 0.5)  # (col, row) of the square's top-left cell
    centres = [(tl + [dc, dr] + 0.5) * CELL for dc, dr in ((0, 0), (1, 0), (1, 1), (0, 1))]
    solid = np.stack([t.solid_at(c) for c in centres])
    saddle = (solid[0] == solid[2]) & (solid[1] == solid[3]) & (solid[0] != solid[1])
    assert saddle.any() and (~saddle).sum() > 300
    for c, sol in zip(centres, solid):
        e = c - a
        right = d[:, 0] * e[:, 1] - d[:, 1] * e[:, 0] > 0
        assert np.array_equal(sol[~saddle], right[~saddle])
    mats = np.stack([t.material_at(c) for c in centres])
    assert np.all((mats == m).any(axis=0))
    # The simplified outline: every point of a solid cell is inside it or within the stated bound.
    a, b, m = t.segments()
    pts = rng.uniform(0, [t.width, t.height], size=(20000, 2))
    pts = pts[t.solid_at(pts)]
    bound = 0.3536 * CELL + t.tolerance + 1e-9
    outside = ~inside_outline(pts, a, b)
    assert outside.any()  # the corners the contour cuts
    assert dist_to_segments(pts[outside], a, b).max() <= bound


def test_a_staircase_diagonal_becomes_one_straight_segment_and_a_disc_has_no_steps():
    n = 40
    rr, cc = np.mgrid[0:n, 0:n]
    stair = Terrain((rr > cc).astype(np.uint8), cell_size=CELL, chunk_cells=64)
    a, b, _ = stair.segments()
    d = b - a
    longest = int(np.argmax(np.hypot(d[:, 0], d[:, 1])))
    angle = math.degrees(math.atan2(abs(d[longest, 1]), abs(d[longest, 0])))
    assert angle == pytest.approx(45.0, abs=1.0) and abs(d[longest, 0]) > 0.9 * n * CELL
    assert len(a) <= 6
    # The cells outline of the same stairs is 2·40 unit steps.
    cells = Terrain(stair.grid, cell_size=CELL, chunk_cells=64, outline="cells")
    assert len(cells.segments()[0]) >= 2 * n - 2

    # A round hole of radius 60 px: every turn between consecutive outline segments is gentle
    # (a staircase turns by 90° at every cell), and the outline follows the circle.
    grid = np.full((128, 128), Material.DIRT, np.uint8)
    t = Terrain(grid, cell_size=CELL, chunk_cells=64)
    t.dig([(128.0, 128.0)], radius=60.0)
    a, b, _ = t.segments()
    inner = np.hypot(a[:, 0] - 128, a[:, 1] - 128) < 100  # the hole, not the grid's border
    a, b = a[inner], b[inner]
    r = np.hypot(a[:, 0] - 128, a[:, 1] - 128)
    assert np.abs(r - 60.0).max() < 0.5 * CELL + t.tolerance
    head = {tuple(p): i for i, p in enumerate(a.tolist())}
    turns = []
    for i, q in enumerate(b.tolist()):
        j = head[tuple(q)]
        u, v = b[i] - a[i], b[j] - a[j]
        turns.append(abs(math.degrees(math.atan2(u[0] * v[1] - u[1] * v[0], u @ v))))
    assert len(turns) >= 16 and max(turns) < 25.0


def roll_ball(outline, cell=2.0):
    """Roll a ball down a 20° ramp of 2 px cells; return its speed after the ramp and the drop."""
    rows, cols = int(400 / cell), int(800 / cell)
    rr, cc = np.mgrid[0:rows, 0:cols]
    slope = math.tan(math.radians(20.0))
    grid = ((rr + 0.5) * cell > 60 + slope * (cc + 0.5) * cell).astype(np.uint8)
    t = Terrain(grid, cell_size=cell, chunk_cells=16, outline=outline)
    space = pymunk.Space()
    space.gravity = (0, 980)
    t.attach(space, friction=1.0)
    radius = 12.0
    body = pymunk.Body(1.0, pymunk.moment_for_circle(1.0, 0, radius))
    x0 = 40.0
    n = np.array([math.sin(math.radians(20)), -math.cos(math.radians(20))])  # out of the ramp
    body.position = tuple(np.array([x0, 60 + slope * x0]) + (radius + 0.5) * n)
    ball = pymunk.Circle(body, radius)
    ball.friction = 1.0
    space.add(body, ball)
    y0 = body.position.y
    for _ in range(300):
        for _ in range(4):
            space.step(DT / 4)
        if body.position.x > 600:
            break
    return body.velocity.length, body.position.y - y0


def test_ball_rolls_down_a_smooth_ramp_at_the_rolling_speed_and_steps_brake_it():
    speed, drop = roll_ball("smooth")
    # Rolling without slipping, solid disc: v = sqrt(10/7 · g · h).
    expected = math.sqrt(10.0 / 7.0 * 980.0 * drop)
    assert drop > 150 and speed == pytest.approx(expected, rel=0.10)
    # Control: the same ramp as cell steps loses a quarter of the speed or more on the steps.
    step_speed, step_drop = roll_ball("cells")
    assert step_speed < 0.8 * math.sqrt(10.0 / 7.0 * 980.0 * step_drop)


def curved_channel(attach=True):
    """A U-bend of rock and dirt with 4 px cells and a fast jet of water shot into one arm."""
    rows, cols = int(480 / CELL), int(640 / CELL)
    rr, cc = np.mgrid[0:rows, 0:cols]
    x, y = (cc + 0.5) * CELL, (rr + 0.5) * CELL
    r = np.hypot(x - 320, y - 200)
    grid = np.full((rows, cols), Material.DIRT, np.uint8)
    grid[(r > 90) & (r < 150) & (y > 200)] = Material.EMPTY  # the bend
    grid[(np.abs(x - 200) < 30) & (y <= 200)] = Material.EMPTY  # left arm
    grid[(np.abs(x - 440) < 30) & (y <= 200)] = Material.EMPTY  # right arm
    grid[(r > 150) & (r < 175) & (y > 200)] = Material.ROCK
    t = Terrain(grid, cell_size=CELL, chunk_cells=16)
    space = pymunk.Space()
    space.gravity = (0, 980)
    if attach:
        t.attach(space)
    fluid = Fluid(space, FluidDef(spacing=6.0), bounds=(0, 0, cols * CELL, rows * CELL))
    k = np.arange(240)  # 8 columns × 30 rows inside the left arm
    start = np.column_stack([178 + 6.0 * (k % 8), 16 + 6.0 * (k // 8)])
    fluid.add_particles(start, np.tile([0.0, 900.0], (len(k), 1)))
    return t, fluid


def test_fast_flow_round_a_curved_tunnel_never_enters_the_terrain_and_leaks_without_it():
    t, fluid = curved_channel()
    worst = 0
    across = 0
    for _ in range(120):
        fluid.step(DT)
        worst = max(worst, int(t.solid_at(fluid.positions).sum()))
        across = max(across, int((fluid.positions[:, 0] > 400).sum()))
    assert worst == 0
    # The water went round the bend and up the other arm (it did flow along the curve): most of
    # it at once (204 of 240 measured, after 1.2 s; it then swings back, as in a U-tube).
    assert across > fluid.count // 2
    # Control: the same jet with no terrain geometry ends up inside the solid cells.
    t2, control = curved_channel(attach=False)
    for _ in range(30):
        control.step(DT)
    assert t2.solid_at(control.positions).sum() > 100


def test_particles_left_in_solid_after_a_refill_are_pushed_out_next_to_the_smooth_outline():
    rng = np.random.default_rng(2)
    grid = np.zeros((60, 80), np.uint8)
    yy, xx = np.mgrid[0:60, 0:80]
    grid[(yy - 30) ** 2 + (xx - 40) ** 2 < 18 ** 2] = Material.ROCK  # a disc of 18 cells
    t = Terrain(grid, cell_size=CELL)
    pts = rng.uniform(0, [t.width, t.height], size=(4000, 2))
    stuck = pts[t.solid_at(pts)]
    out = t.push_out(stuck)
    assert not t.solid_at(out).any()
    # The push-out lands on the disc's edge: as far from the centre as the disc's radius.
    r = np.hypot(out[:, 0] - 40.5 * CELL, out[:, 1] - 30.5 * CELL)
    assert np.abs(r - 18 * CELL).max() < 1.5 * CELL


@needs_numba
def test_compiled_contour_pieces_equal_the_numpy_reference_and_so_do_the_outlines():
    """The compiled marching squares give the chunk's segments in the reference's order,
    orientation and materials (the chains and their simplification then match too): a terrain
    on the numba backend has the numpy backend's outline array for array."""
    from liquidplay.fluid.backend import compiled_loop
    from liquidplay.terrain_outline import _CORNER_UV, _EDGE_UV, _N_SEG, _SEG, contour_pieces_loop

    loop = compiled_loop(contour_pieces_loop)
    rng = np.random.default_rng(21)
    for trial in range(12):
        rows, cols = int(rng.integers(5, 50)), int(rng.integers(5, 50))
        grid = random_blobs(rng, rows, cols)
        k = int(rng.integers(3, 17))
        for r0 in range(0, rows, k):
            for c0 in range(0, cols, k):
                box = (r0, min(r0 + k, rows), c0, min(c0 + k, cols))
                ref = contour_pieces(grid, *box)
                got = loop(grid, *box, _N_SEG, _SEG, _EDGE_UV, _CORNER_UV)
                for x, y in zip(got, ref):
                    assert x.dtype == y.dtype and np.array_equal(x, y)
        by_backend = []
        for backend in ("numpy", "numba"):
            t = Terrain(grid, cell_size=CELL, chunk_cells=k)
            t.use_backend(backend)
            by_backend.append(t.segments())
        for x, y in zip(*by_backend):
            assert np.array_equal(x, y)
