"""Behaviour of the diggable terrain grid: parsing, digging, queries and chunked pymunk geometry."""

from __future__ import annotations

import math

import numpy as np
import pymunk
import pytest

from liquidplay.terrain import DEFAULT_LEGEND, Material, Terrain
from tests.conftest import BACKENDS, needs_numba

CELL = 4.0


def random_grid(rng, rows, cols, p_empty=0.45):
    """Random materials, with about ``p_empty`` of the cells empty."""
    grid = rng.integers(1, len(Material), size=(rows, cols)).astype(np.uint8)
    grid[rng.random((rows, cols)) < p_empty] = Material.EMPTY
    return grid


def boundary_edges_reference(grid):
    """Every solid/empty cell edge by a plain loop: {(x0, y0, x1, y1) in cell units: material}."""
    rows, cols = grid.shape

    def mat(r, c):
        return int(grid[r, c]) if 0 <= r < rows and 0 <= c < cols else 0

    edges = {}
    for r in range(rows + 1):
        for c in range(cols + 1):
            here = mat(r, c)
            up, left = mat(r - 1, c), mat(r, c - 1)
            if c < cols and (here != 0) != (up != 0):  # top edge of (r, c)
                edges[(c, r, c + 1, r)] = here or up
            if r < rows and (here != 0) != (left != 0):  # left edge of (r, c)
                edges[(c, r, c, r + 1)] = here or left
    return edges


def unit_edges_of_segments(a, b, m, cell):
    """Split segments back into unit cell edges: {(x0, y0, x1, y1) in cell units: material}."""
    out = {}
    for (ax, ay), (bx, by), mat in zip(a / cell, b / cell, m):
        ax, ay, bx, by = (int(round(v)) for v in (ax, ay, bx, by))
        assert ax == bx or ay == by, "segments must be axis-aligned cell edges"
        n = max(abs(bx - ax), abs(by - ay))
        sx, sy = (bx - ax) // n, (by - ay) // n
        for k in range(n):
            key = (ax + k * sx, ay + k * sy, ax + (k + 1) * sx, ay + (k + 1) * sy)
            assert key not in out, f"edge {key} traced twice"
            out[key] = int(mat)
    return out


def shape_endpoints(terrain):
    """Sorted endpoint tuples of the terrain's shapes currently in its space."""
    return sorted((tuple(s.a), tuple(s.b), int(terrain.shape_material(s))) for s in terrain.shapes())


# ---------------------------------------------------------------------------------- parsing
def test_from_rows_round_trips_through_to_rows():
    rows = ["....R", ".##A.", "HC#.#", "RRRRR"]
    t = Terrain.from_rows(rows, DEFAULT_LEGEND, cell_size=8.0)
    assert t.to_rows(DEFAULT_LEGEND) == rows
    assert t.grid.shape == (4, 5)
    assert t.grid[2, 0] == Material.HOT and t.grid[1, 3] == Material.ALGAE
    assert (t.width, t.height) == (40.0, 32.0)


def test_legend_is_data_any_characters_map_to_materials():
    legend = {" ": Material.EMPTY, "d": Material.DIRT, "x": Material.ROCK, "~": Material.COLD}
    t = Terrain.from_rows(["d x", "~~d"], legend, cell_size=2.0)
    assert t.grid.tolist() == [[1, 0, 2], [5, 5, 1]]
    assert t.to_rows(legend) == ["d x", "~~d"]


def test_unknown_character_error_names_row_column_and_character():
    with pytest.raises(ValueError, match=r"row 1, column 2: character 'Z'"):
        Terrain.from_rows(["....", "..Z.", "####"], DEFAULT_LEGEND, cell_size=8.0)


def test_ragged_rows_error_names_the_row():
    with pytest.raises(ValueError, match=r"row 2 has 3 characters, expected 4"):
        Terrain.from_rows(["....", "####", "###"], DEFAULT_LEGEND, cell_size=8.0)


def test_legend_value_that_is_not_a_material_is_rejected():
    with pytest.raises(ValueError, match=r"'#' to 9"):
        Terrain.from_rows(["#"], {"#": 9}, cell_size=8.0)
    with pytest.raises(ValueError, match="single characters"):
        Terrain.from_rows(["#"], {"##": Material.DIRT}, cell_size=8.0)


def test_grid_with_unknown_material_or_bad_cell_size_is_rejected():
    with pytest.raises(ValueError, match=r"holds 7 at row 0, column 1"):
        Terrain(np.array([[0, 7]]), cell_size=4.0)
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="cell_size"):
            Terrain(np.zeros((2, 2), np.uint8), cell_size=bad)


def test_grid_view_is_read_only():
    t = Terrain(np.zeros((2, 2), np.uint8), cell_size=4.0)
    with pytest.raises(ValueError):
        t.grid[0, 0] = 1


# ---------------------------------------------------------------------------------- geometry
def test_segments_trace_exactly_the_solid_empty_cell_edges():
    rng = np.random.default_rng(11)
    grid = random_grid(rng, 37, 45)  # not a multiple of the chunk size: partial chunks too
    t = Terrain(grid, cell_size=CELL, chunk_cells=8, outline="cells")
    a, b, m = t.segments()
    got = unit_edges_of_segments(a, b, m, CELL)
    want = boundary_edges_reference(grid)
    assert got == want
    # Runs are merged: fewer segments than unit edges on a grid with long straight walls.
    assert len(a) < len(want)


def test_point_query_next_to_wall_hits_a_terrain_segment():
    rng = np.random.default_rng(5)
    grid = random_grid(rng, 20, 24)
    t = Terrain(grid, cell_size=CELL, chunk_cells=8, outline="cells")
    space = pymunk.Space()
    t.attach(space, friction=0.5, radius=0.0)
    empty = grid == 0
    solid = ~empty
    padded = np.zeros((22, 26), bool)
    padded[1:-1, 1:-1] = solid
    next_to_wall = empty & (padded[:-2, 1:-1] | padded[2:, 1:-1] | padded[1:-1, :-2] | padded[1:-1, 2:])
    rows, cols = np.nonzero(next_to_wall)
    assert rows.size > 50
    for r, c in zip(rows.tolist(), cols.tolist()):
        centre = ((c + 0.5) * CELL, (r + 0.5) * CELL)
        hit = space.point_query_nearest(centre, 0.5 * CELL + 1e-6, pymunk.ShapeFilter())
        assert hit is not None and t.shape_material(hit.shape) is not None
        assert hit.distance == pytest.approx(0.5 * CELL, abs=1e-9)


def test_shape_material_reports_the_bordering_solid_material():
    t = Terrain.from_rows([".....", ".H.C.", "....."], DEFAULT_LEGEND, cell_size=8.0, outline="cells")
    space = pymunk.Space()
    t.attach(space)
    hot = [s for s in t.shapes() if s.bb.left < 16.5]
    cold = [s for s in t.shapes() if s.bb.left > 23.5]
    assert len(hot) == 4 and len(cold) == 4
    assert {t.shape_material(s) for s in hot} == {Material.HOT}
    assert {t.shape_material(s) for s in cold} == {Material.COLD}
    other = pymunk.Circle(space.static_body, 1.0)
    assert t.shape_material(other) is None


def test_attach_twice_and_detach_leave_no_stale_shapes():
    t = Terrain.from_rows(["....", ".##.", "...."], DEFAULT_LEGEND, cell_size=8.0, outline="cells")
    space = pymunk.Space()
    t.attach(space)
    n = len(space.shapes)
    t.attach(space, friction=0.2)
    assert len(space.shapes) == n == 4
    assert all(s.friction == 0.2 for s in space.shapes)
    t.detach()
    assert len(space.shapes) == 0


# ---------------------------------------------------------------------------------- chunk seams
def seam_level(outline="smooth"):
    """A 2×2-chunk level (chunk 8 cells): a dirt floor and a rock wall both crossing seams."""
    grid = np.zeros((16, 16), np.uint8)
    grid[10:, :] = Material.DIRT  # floor: its top edge crosses the vertical seam at x = 8 cells
    grid[:, 12] = Material.ROCK  # wall: its left edge crosses the horizontal seam at y = 8 cells
    return Terrain(grid, cell_size=CELL, chunk_cells=8, outline=outline)


def test_segment_queries_across_chunk_seams_hit_the_terrain():
    t = seam_level("cells")
    space = pymunk.Space()
    t.attach(space, radius=0.0)
    seam = 8 * CELL
    # Straight down exactly on the vertical seam, where the floor's two segments meet end to end.
    hit = space.segment_query_first((seam, 1.0), (seam, 60.0), 0.0, pymunk.ShapeFilter())
    assert hit is not None and hit.point.y == pytest.approx(10 * CELL)
    # Sideways exactly on the horizontal seam, where the wall's two segments meet.
    hit = space.segment_query_first((1.0, seam), (60.0, seam), 0.0, pymunk.ShapeFilter())
    assert hit is not None and hit.point.x == pytest.approx(12 * CELL)
    # Both seams are real: the floor and the wall are each split between two chunks.
    owners = {key for key in [(0, 0), (0, 1), (1, 0), (1, 1)] if t.chunk_shapes(*key)}
    assert owners == {(0, 1), (1, 0), (1, 1)}


def drop_ball_on_seam(terrain):
    """Drop a small fast ball onto the floor exactly at the vertical seam; return its final y."""
    space = pymunk.Space()
    space.gravity = (0.0, 980.0)
    if terrain is not None:
        terrain.attach(space, radius=0.0)
    body = pymunk.Body(1.0, pymunk.moment_for_circle(1.0, 0, 1.0))
    body.position = (8 * CELL, 5.0)
    body.velocity = (0.0, 300.0)
    ball = pymunk.Circle(body, 1.0)
    space.add(body, ball)
    for _ in range(120):
        space.step(1.0 / 240.0)
    return body.position.y


def test_ball_rests_on_floor_at_chunk_seam_and_falls_without_terrain():
    floor = 10 * CELL
    assert drop_ball_on_seam(seam_level()) == pytest.approx(floor - 1.0, abs=0.5)
    # Control: the same drop with no terrain must fall far past the floor line.
    assert drop_ball_on_seam(None) > floor + 50.0


# ---------------------------------------------------------------------------------- digging
def capsule_reference(grid, cell, points, radius):
    """Cells a capsule stroke carves, by a per-cell loop: dirt with centre within radius."""
    rows, cols = grid.shape
    out = grid.copy()
    for r in range(rows):
        for c in range(cols):
            x, y = (c + 0.5) * cell, (r + 0.5) * cell
            best = math.inf
            segs = list(zip(points[:-1], points[1:])) or [(points[0], points[0])]
            for (ax, ay), (bx, by) in segs:
                ex, ey = bx - ax, by - ay
                l2 = ex * ex + ey * ey
                t = 0.0 if l2 == 0 else min(max(((x - ax) * ex + (y - ay) * ey) / l2, 0.0), 1.0)
                best = min(best, math.hypot(x - ax - t * ex, y - ay - t * ey))
            if best <= radius and grid[r, c] == Material.DIRT:
                out[r, c] = Material.EMPTY
    return out


def test_dig_removes_dirt_in_the_capsule_and_leaves_rock():
    rng = np.random.default_rng(3)
    grid = np.full((30, 40), Material.DIRT, np.uint8)
    grid[rng.random(grid.shape) < 0.25] = Material.ROCK
    grid[rng.random(grid.shape) < 0.05] = Material.ALGAE
    t = Terrain(grid, cell_size=CELL)
    stroke = [(10.0, 20.0), (60.0, 35.0), (70.0, 90.0), (70.0, 90.0), (130.0, 100.0)]
    changed = t.dig(stroke, radius=9.0)
    want = capsule_reference(grid, CELL, stroke, 9.0)
    assert np.array_equal(t.grid, want)
    assert changed == int(np.count_nonzero(grid != want)) > 50
    kept = grid != Material.DIRT
    assert np.array_equal(t.grid[kept], grid[kept])


def test_single_point_dig_carves_a_disc_and_dig_off_grid_changes_nothing():
    grid = np.full((20, 20), Material.DIRT, np.uint8)
    t = Terrain(grid, cell_size=CELL)
    assert t.dig([(40.0, 40.0)], radius=6.0) == int(
        np.count_nonzero(capsule_reference(grid, CELL, [(40.0, 40.0)], 6.0) != grid)
    )
    before = t.grid.copy()
    assert t.dig([(-100.0, -100.0), (-50.0, -80.0)], radius=10.0) == 0
    assert np.array_equal(t.grid, before)
    with pytest.raises(ValueError):
        t.dig([(1.0, 1.0)], radius=-1.0)
    with pytest.raises(ValueError):
        t.dig([(float("nan"), 1.0)], radius=1.0)


def test_dig_rebuilds_only_the_chunks_it_touched():
    grid = np.full((32, 48), Material.DIRT, np.uint8)
    grid[:4] = Material.EMPTY
    grid[12:14, :] = Material.EMPTY  # a tunnel so every chunk has some geometry
    t = Terrain(grid, cell_size=CELL, chunk_cells=16)
    space = pymunk.Space()
    t.attach(space)
    before = {key: t.chunk_shapes(*key) for key in [(i, j) for i in range(2) for j in range(3)]}
    n_before = len(space.shapes)
    # A dig well inside chunk (1, 1): cells 20..27 of rows and columns.
    changed = t.dig([(22 * CELL, 24 * CELL), (26 * CELL, 24 * CELL)], radius=1.5 * CELL)
    assert changed > 0
    assert t.last_rebuilt_chunks == ((1, 1),)
    for key, shapes in before.items():
        now = t.chunk_shapes(*key)
        if key == (1, 1):
            assert not set(now) & set(shapes)  # every old shape of that chunk was replaced
            assert all(s not in space.shapes for s in shapes)
        else:
            assert now == shapes  # the very same shape objects: not rebuilt
    added = len(t.chunk_shapes(1, 1))
    assert len(space.shapes) == n_before - len(before[(1, 1)]) + added
    # A dig on the seam between chunks (1, 1) and (1, 2) rebuilds exactly those two.
    t.dig([(32 * CELL, 24 * CELL)], radius=1.2 * CELL)
    assert t.last_rebuilt_chunks == ((1, 1), (1, 2))


@pytest.mark.parametrize("outline", ["cells", "smooth"])
def test_incremental_geometry_equals_a_fresh_build_after_many_digs_and_sets(outline):
    rng = np.random.default_rng(21)
    grid = np.full((40, 56), Material.DIRT, np.uint8)
    grid[rng.random(grid.shape) < 0.15] = Material.ROCK
    t = Terrain(grid, cell_size=CELL, chunk_cells=8, outline=outline)
    space = pymunk.Space()
    t.attach(space)
    for _ in range(25):
        start = rng.uniform(0, [t.width, t.height])
        stroke = start + np.cumsum(rng.normal(0, 12, size=(3, 2)), axis=0)
        t.dig(stroke, radius=rng.uniform(2, 12))
    t.set_cells(rng.random(grid.shape) < 0.02, Material.ALGAE)
    fresh = Terrain(t.grid, cell_size=CELL, chunk_cells=8, outline=outline)
    fresh_space = pymunk.Space()
    fresh.attach(fresh_space)
    assert shape_endpoints(t) == shape_endpoints(fresh)
    assert len(space.shapes) == len(fresh_space.shapes)
    if outline == "cells":
        a, b, m = t.segments()
        assert unit_edges_of_segments(a, b, m, CELL) == boundary_edges_reference(t.grid)


def test_set_cells_accepts_masks_flat_indices_and_pairs_and_rebuilds():
    t = Terrain.from_rows(["......", ".AAA..", "......"], DEFAULT_LEGEND, cell_size=8.0, chunk_cells=2)
    space = pymunk.Space()
    t.attach(space)
    assert {t.shape_material(s) for s in t.shapes()} == {Material.ALGAE}
    mask = t.grid == Material.ALGAE
    assert t.set_cells(mask, Material.ROCK) == 3
    assert {t.shape_material(s) for s in space.shapes} == {Material.ROCK}
    assert t.touches([(4.5 * 8.0, 1.5 * 8.0)], 1.0, Material.ALGAE).tolist() == [False]
    assert t.set_cells(np.array([1 * 6 + 4]), Material.ALGAE) == 1  # algae grows to (1, 4)
    assert t.set_cells(np.array([[1, 4], [1, 1]]), Material.ALGAE) == 1  # (1, 4) already algae
    assert t.grid[1].tolist() == [0, 3, 2, 2, 3, 0]
    # Queries see the change at once (no stale cached grid).
    assert t.touches([(4.5 * 8.0, 1.5 * 8.0)], 1.0, Material.ALGAE).tolist() == [True]
    assert t.touches([(2.5 * 8.0, 1.5 * 8.0)], 1.0, Material.ALGAE).tolist() == [False]
    assert shape_endpoints(t) == shape_endpoints(_attached_copy(t))
    with pytest.raises(ValueError):
        t.set_cells(np.array([[5, 0]]), Material.ROCK)


def _attached_copy(t):
    fresh = Terrain(t.grid, t.cell_size, t.chunk_cells, t.outline)
    fresh.attach(pymunk.Space())
    return fresh


def test_same_digs_give_identical_grid_and_segment_endpoints():
    def run():
        rng = np.random.default_rng(99)
        t = Terrain(np.full((75, 100), Material.DIRT, np.uint8), cell_size=8.0)
        space = pymunk.Space()
        t.attach(space)
        for _ in range(30):
            p = rng.uniform(0, 800, size=(2, 2)) * [1.0, 0.75]
            t.dig(p, radius=10.0)
        return t.grid.tobytes(), [(tuple(s.a), tuple(s.b)) for s in t.shapes()]

    g1, s1 = run()
    g2, s2 = run()
    assert g1 == g2 and s1 == s2


# ---------------------------------------------------------------------------------- queries
def test_material_at_random_points_matches_a_per_point_reference():
    rng = np.random.default_rng(7)
    grid = random_grid(rng, 23, 31)
    t = Terrain(grid, cell_size=3.5)
    pts = rng.uniform([-20, -20], [t.width + 20, t.height + 20], size=(3000, 2))
    pts[:5] = [[0, 0], [t.width, 0], [0, t.height], [float("nan"), 5], [t.width - 1e-12, 3]]
    got = t.material_at(pts)
    want = []
    for x, y in pts.tolist():
        if not (0 <= x < t.width and 0 <= y < t.height):
            want.append(0)
        else:
            want.append(int(grid[min(int(math.floor(y / 3.5)), 22), min(int(math.floor(x / 3.5)), 30)]))
    assert got.dtype == np.uint8
    assert got.tolist() == want
    assert np.array_equal(t.solid_at(pts), np.array(want) != 0)


def test_push_out_leaves_no_point_inside_solid_and_picks_the_nearest_empty_point():
    rng = np.random.default_rng(13)
    grid = random_grid(rng, 30, 30, p_empty=0.3)
    grid[5:25, 5:25] = Material.ROCK  # a block far deeper than the first search window
    t = Terrain(grid, cell_size=CELL)
    pts = rng.uniform(0, t.width, size=(2000, 2))
    pts[0] = (15.5 * CELL, 15.2 * CELL)  # the block's centre: 10 cells from any empty cell
    pts[1] = (float("nan"), 10.0)  # NaN and off-grid points are left alone
    pts[2] = (-3.0, 10.0)
    out = t.push_out(pts, margin=0.01)
    assert np.isnan(out[1, 0]) and out[1, 1] == 10.0 and tuple(out[2]) == (-3.0, 10.0)
    pts, out = pts[[0] + list(range(3, len(pts)))], out[[0] + list(range(3, len(out)))]
    assert not t.solid_at(out).any()
    was_empty = ~t.solid_at(pts)
    assert np.array_equal(out[was_empty], pts[was_empty])
    # Reference: exact distance from each stuck point to the nearest empty cell box.
    er, ec = np.nonzero(grid == 0)
    stuck = np.flatnonzero(~was_empty)
    for i in stuck[:300].tolist() + [0]:
        x, y = pts[i]
        gx = np.maximum(np.maximum(ec * CELL - x, x - (ec + 1) * CELL), 0.0)
        gy = np.maximum(np.maximum(er * CELL - y, y - (er + 1) * CELL), 0.0)
        nearest = float(np.sqrt(gx * gx + gy * gy).min())
        assert np.hypot(*(out[i] - pts[i])) == pytest.approx(nearest, abs=0.011 * math.sqrt(2))
    assert np.hypot(*(out[0] - pts[0])) > 9 * CELL


@pytest.mark.parametrize("backend", BACKENDS)
def test_cells_touching_matches_a_brute_force_disc_box_test(backend):
    rng = np.random.default_rng(17)
    grid = random_grid(rng, 15, 18)
    t = Terrain(grid, cell_size=CELL)
    t.use_backend(backend)
    pts = rng.uniform(-5, [t.width + 5, t.height + 5], size=(400, 2))
    pts[0] = (float("nan"), 3.0)  # a NaN point touches nothing
    pts[1] = (1e12, -1e12)  # so does a point very far away
    radius = 5.0
    cells, counts = t.cells_touching(pts, radius, Material.ALGAE)
    # The disc is widened by the smooth outline's slack (0 for exact cell edges).
    reach = radius + t.contact_slack
    assert t.contact_slack == pytest.approx(0.3536 * CELL + t.tolerance)
    assert Terrain(grid, cell_size=CELL, outline="cells").contact_slack == 0.0
    want = {}
    touched = []
    for x, y in pts.tolist():
        hit = False
        for r, c in zip(*np.nonzero(grid == Material.ALGAE)):
            gx = max(c * CELL - x, x - (c + 1) * CELL, 0.0)
            gy = max(r * CELL - y, y - (r + 1) * CELL, 0.0)
            if gx * gx + gy * gy <= reach * reach:
                want[int(r * 18 + c)] = want.get(int(r * 18 + c), 0) + 1
                hit = True
        touched.append(hit)
    assert cells.tolist() == sorted(want)
    assert counts.tolist() == [want[k] for k in sorted(want)]
    assert t.touches(pts, radius, Material.ALGAE).tolist() == touched


def test_module_docstring_example_runs():
    import doctest

    import liquidplay.terrain

    result = doctest.testmod(liquidplay.terrain)
    assert result.attempted >= 3 and result.failed == 0


def test_material_counts_follow_digs_and_set_cells():
    grid = np.full((10, 12), Material.DIRT, np.uint8)
    grid[0, :] = Material.ROCK
    t = Terrain(grid, cell_size=8.0)
    assert t.count(Material.DIRT) == 108 and t.count(Material.ROCK) == 12 and t.count(Material.HOT) == 0
    # No hot cell: nothing touches hot, even a point in the middle of the terrain.
    assert not t.touches([[48.0, 40.0]], 4.0, Material.HOT).any()
    carved = t.dig([[48.0, 40.0]], 10.0)
    assert carved > 0 and t.count(Material.DIRT) == 108 - carved
    assert t.count(Material.EMPTY) == carved
    t.set_cells(np.array([5 * 12 + 5]), Material.HOT)
    assert t.count(Material.HOT) == 1
    assert t.touches([[5 * 8.0 + 4.0, 5 * 8.0 + 4.0]], 2.0, Material.HOT).all()


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("radius", [3.0, 2.3])
@pytest.mark.parametrize("outline", ["smooth", "cells"])
def test_touch_queries_on_sparse_material_match_brute_force_after_changes(outline, radius, backend):
    """Points outside the material's halo are skipped before their cells are read; the answers
    still equal the brute-force disc-box test after digs and cell changes patched the halo
    (the first query builds it, the later changes patch it), and every cached halo, of the
    materials a change involved or not, equals a fresh terrain's."""
    rng = np.random.default_rng(5)
    grid = np.full((40, 48), Material.DIRT, np.uint8)
    grid[rng.random(grid.shape) < 0.4] = Material.EMPTY
    t = Terrain(grid, cell_size=2.0, chunk_cells=8, outline=outline)
    t.use_backend(backend)
    t.set_cells(np.array([[3, 5], [30, 40], [31, 40], [39, 47], [20, 0], [0, 20]]), Material.ALGAE)
    assert t.touches([[11.0, 7.0]], 3.0, Material.ALGAE).all()  # builds the halo
    t.set_cells(np.array([[1, 1], [38, 2]]), Material.ROCK)
    t.set_cells(np.array([[1, 3]]), Material.HOT)
    for other in (Material.DIRT, Material.ROCK, Material.HOT):
        t.may_touch([[3.0, 3.0]], radius, other)  # cached halos of materials a change may not touch
    t.dig([(10.0, 60.0), (60.0, 62.0)], 5.0)
    t.set_cells(np.array([[31, 40]]), Material.ROCK)
    t.set_cells(np.array([[12, 30]]), Material.ALGAE)
    g = t.grid
    assert [t.count(m) for m in Material] == np.bincount(g.ravel(), minlength=len(Material)).tolist()
    pts = rng.uniform(-12, [t.width + 12, t.height + 12], size=(3000, 2))
    pts[:3] = [(float("nan"), 40.0), (41.0, float("inf")), (-1e12, 1e12)]  # touch nothing
    reach = radius + t.contact_slack
    algae = np.argwhere(g == Material.ALGAE)
    gx = np.maximum(np.maximum(algae[None, :, 1] * 2.0 - pts[:, :1], pts[:, :1] - (algae[None, :, 1] + 1) * 2.0), 0)
    gy = np.maximum(np.maximum(algae[None, :, 0] * 2.0 - pts[:, 1:], pts[:, 1:] - (algae[None, :, 0] + 1) * 2.0), 0)
    near = gx * gx + gy * gy <= reach * reach
    touched = t.touches(pts, radius, Material.ALGAE)
    assert 20 < touched.sum() < 300
    assert touched.tolist() == near.any(axis=1).tolist()
    may = t.may_touch(pts, radius, Material.ALGAE)
    assert may[touched].all() and may.sum() < len(pts) / 3  # a superset, yet a small one
    cells, counts = t.cells_touching(pts, radius, Material.ALGAE)
    flat = algae[:, 0] * 48 + algae[:, 1]
    per_cell = near.sum(axis=0)
    assert cells.tolist() == sorted(flat[per_cell > 0].tolist())
    by_cell = per_cell[np.argsort(flat)]
    assert counts.tolist() == by_cell[by_cell > 0].tolist()
    # The patched halo is the one a fresh terrain of the same grid builds.
    fresh = Terrain(g.copy(), cell_size=2.0, chunk_cells=8, outline=outline)
    for material in (Material.ALGAE, Material.DIRT, Material.ROCK, Material.HOT):
        fresh.may_touch(pts[:1], radius, material)
    assert t._halos.keys() == fresh._halos.keys()
    assert all(np.array_equal(t._halos[k], fresh._halos[k]) for k in t._halos)


@needs_numba
def test_compiled_touch_pairs_equal_the_numpy_reference_pair_for_pair():
    """The compiled contact query lists the same (point, cell) pairs in the same order as the
    numpy reference, on discs from under a cell to several cells wide and points off the grid."""
    from liquidplay.fluid.backend import compiled_loop
    from liquidplay.terrain_touch import touch_pairs, touch_pairs_loop, window_touches

    loop = compiled_loop(touch_pairs_loop, uses=(window_touches,))
    rng = np.random.default_rng(8)
    t = Terrain(random_grid(rng, 30, 40), cell_size=2.0)
    for radius in (0.3, 2.0, 5.2, 13.0):
        span = int(math.floor(2.0 * radius / 2.0)) + 2
        padded = t._padded(span + 1)
        q = rng.uniform(-30, [t.width + 30, t.height + 30], size=(500, 2))
        for material in (Material.DIRT, Material.ALGAE):
            ref = touch_pairs(padded, span + 1, t.rows, t.cols, 2.0, q, radius, int(material))
            got = loop(padded, span + 1, t.rows, t.cols, 2.0, q, radius, int(material))
            assert len(ref[0]) > 0
            for x, y in zip(got, ref):
                assert x.dtype == y.dtype and np.array_equal(x, y)


@needs_numba
def test_compiled_point_lookups_equal_the_numpy_reference():
    """The compiled material and halo lookups give the numpy reference's cells for points inside,
    on the edges of and far off the grid, and for NaN and infinite points; the compiled halo
    dilation gives its windows."""
    from liquidplay.fluid.backend import compiled_loop
    from liquidplay.terrain_cells import dilated, dilated_loop, material_at, material_at_loop
    from liquidplay.terrain_touch import halo_at, halo_hits, halo_hits_loop

    rng = np.random.default_rng(9)
    grid = random_grid(rng, 30, 40)
    q = rng.uniform(-30, [110, 90], size=(2000, 2))
    odd = np.array([np.nan, np.inf, -np.inf, 0.0, -0.0, 80.0, 80.0 - 1e-13, 60.0, 60.0 - 1e-13, 1e300])
    q[: len(odd) ** 2] = np.stack(np.meshgrid(odd, odd), axis=-1).reshape(-1, 2)
    got = compiled_loop(material_at_loop)(grid, 2.0, q)
    ref = material_at(grid, 2.0, q)
    assert got.dtype == ref.dtype and np.array_equal(got, ref)
    assert len(np.unique(ref)) > 2
    halo = rng.random((36, 46)) < 0.5
    for ring in (1, 3):
        got = compiled_loop(halo_hits_loop, uses=(halo_at,))(halo, 2.0, ring, q)
        ref = halo_hits(halo, 2.0, ring, q)
        assert got.dtype == ref.dtype and np.array_equal(got, ref)
        assert 0 < ref.sum() < len(ref)
    # Halo windows inside, across the edges of and wholly off the grid.
    for d, r0, r1, c0, c1 in ((1, 3, 9, 4, 12), (4, -6, 36, -6, 46), (3, 25, 40, 35, 50), (2, -9, -4, 0, 5)):
        for material in (Material.DIRT, Material.ALGAE):
            got = compiled_loop(dilated_loop)(grid, int(material), d, r0, r1, c0, c1)
            ref = dilated(grid, int(material), d, r0, r1, c0, c1)
            assert got.dtype == ref.dtype and np.array_equal(got, ref)


@needs_numba
def test_compiled_points_touching_equals_the_numpy_query():
    """``points_touching`` gives on numba the points (among those asked about) that the numpy
    path's halo filter and window test give, for several radii and materials."""
    rng = np.random.default_rng(10)
    grid = random_grid(rng, 30, 40)
    fast, ref = Terrain(grid.copy(), cell_size=2.0), Terrain(grid.copy(), cell_size=2.0)
    fast.use_backend("numba")
    ref.use_backend("numpy")
    q = rng.uniform(-10, [90, 70], size=(800, 2))
    among = rng.random(800) < 0.6
    near = {}
    for radius in (0.3, 3.6, 9.0):
        for material in (Material.DIRT, Material.ALGAE):
            got = fast.points_touching(q, radius, material, among)
            expected = ref.points_touching(q, radius, material, among)
            assert got.dtype == expected.dtype and np.array_equal(got, expected)
            assert np.array_equal(expected, np.flatnonzero(among & ref.touches(q, radius, material)))
            assert 0 < len(expected) < among.sum()
        # The numpy path shares one halo lookup per material between the subsets it is asked about.
        first = ref.points_touching(q, radius, Material.DIRT, among, near)
        assert np.array_equal(ref.points_touching(q, radius, Material.DIRT, ~among, near),
                              np.flatnonzero(~among & ref.touches(q, radius, Material.DIRT)))
        assert np.array_equal(first, fast.points_touching(q, radius, Material.DIRT, among))
        near.clear()


@pytest.mark.parametrize("outline", ["cells", "smooth"])
def test_a_change_that_leaves_a_chunks_outline_as_it_was_keeps_its_shapes(outline):
    grid = np.full((32, 48), Material.DIRT, np.uint8)
    grid[:4] = Material.EMPTY
    t = Terrain(grid, cell_size=CELL, chunk_cells=16, outline=outline)
    space = pymunk.Space()
    t.attach(space)
    before = list(space.shapes)
    # Deep in the dirt a cell turns to rock: the outline and the materials along it are unchanged.
    assert t.set_cells(np.array([[20, 20]]), Material.ROCK) == 1
    assert t.last_rebuilt_chunks == ((1, 1),)
    assert list(space.shapes) == before  # the very same shapes, in the same order
    # A cell on the surface does change the outline: its chunk's shapes are replaced.
    assert t.set_cells(np.array([[4, 20]]), Material.EMPTY) == 1
    assert set(t.chunk_shapes(0, 1)).isdisjoint(before) and len(space.shapes) != 0
    # Either way the shapes are what a fresh build of the grid gives.
    fresh = Terrain(t.grid.copy(), cell_size=CELL, chunk_cells=16, outline=outline)
    fresh.attach(pymunk.Space())
    ends = lambda terrain: sorted((s.a.x, s.a.y, s.b.x, s.b.y, int(terrain.shape_material(s))) for s in terrain.shapes())
    assert ends(t) == ends(fresh)
