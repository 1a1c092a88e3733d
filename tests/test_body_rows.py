"""The bodies' rows in the PBF density (``liquidplay.fluid.body_rows``) against the rest lattice."""

import numpy as np
import pymunk
import pytest

from liquidplay.fluid.backend import get_backend
from liquidplay.fluid.body_rows import BodyRows, Frames, face_cuts, row_share, rows_inside
from liquidplay.fluid.boundary import Colliders, indexed_candidates, surface_distances
from liquidplay.fluid.neighbors import CellIndex, cell_keys
from liquidplay.fluid.pbf import rest_lattice_sums
from tests.conftest import needs_numba

SPACING, H = 6.0, 12.0


def _box_colliders(center, size):
    body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
    body.position = center
    shape = pymunk.Poly.create_box(body, size)
    pymunk.Space().add(body, shape)
    return Colliders.from_shapes([shape], margin=SPACING / 2), shape


def _tilted_colliders(makers):
    """Colliders of kinematic bodies at (position, shape maker) each, turned by 0.3 rad."""
    space = pymunk.Space()
    shapes = []
    for pos, make in makers:
        body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        body.position = pos
        body.angle = 0.3
        shape = make(body)
        space.add(body, shape)
        shapes.append(shape)
    return Colliders.from_shapes(shapes, margin=SPACING / 2)


def _index(z):
    order = np.argsort(cell_keys(z.real, z.imag, H)[0], kind="stable")
    z = z[order]
    keys, ncols = cell_keys(z.real, z.imag, H)
    return z, CellIndex.of_sorted(z, keys, ncols, H)


def _circle_colliders(center, radius):
    body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
    body.position = center
    shape = pymunk.Circle(body, radius)
    pymunk.Space().add(body, shape)
    return Colliders.from_shapes([shape], margin=SPACING / 2), shape


def _lattice_sum():
    return rest_lattice_sums(SPACING, H)[0] / (4.0 / (np.pi * H ** 8))


@pytest.mark.parametrize("shape, tolerance", [("circle", 1e-12), ("box", 1.5e-3)])
def test_a_particle_of_the_rest_lattice_a_radius_from_a_body_has_the_lattices_density(shape, tolerance):
    """Under a body, the lattice's own neighbours on the water side plus the body's rows sum to
    the full lattice's Σ (h² − r²)³ (poly6 without its constant): the water next to a body is at
    rest density when it sits on the lattice, as in the bulk. A circle's rows are the lattice's
    points in line with the particle (exact); a box face's rows are averaged along the face, as
    the walls' density is (``wall_list``), which leaves that particle at 0.9988 ρ0."""
    if shape == "circle":
        bodies, _ = _circle_colliders((0.0, -1000.0), 1000.0)  # its bottom at y = 0
    else:
        bodies, _ = _box_colliders((0.0, -50.0), (200.0, 100.0))  # its bottom face at y = 0
    rows = BodyRows(SPACING, H)
    particle = 0.5 * SPACING * 1j  # a radius below the face
    z, index = _index(np.array([particle]))
    frames, _ = rows.frames(bodies, np.array([4]), z, index)
    psi, g = rows.sums(frames, z)
    # The water side of the lattice, counted here directly: points a·s, s/2 + b·s (b ≥ 0).
    a, b = np.meshgrid(np.arange(-3, 4) * SPACING, 0.5 * SPACING + np.arange(0, 4) * SPACING)
    r2 = a ** 2 + (b - particle.imag) ** 2
    water = float((np.maximum(H * H - r2, 0.0) ** 3).sum())
    assert water + psi.sum() == pytest.approx(_lattice_sum(), rel=tolerance)
    # The rows' gradient points out of the face.
    assert g[0].imag > 0 and abs(g[0].real) <= 1e-9 * g[0].imag


def _inside_box_lattice(size):
    """The rest lattice inside a box of ``size`` centred at 0: points s/2 + a·s from its faces."""
    w, t = size
    xs = -w / 2 + SPACING / 2 + np.arange(int(w / SPACING)) * SPACING
    ys = -t / 2 + SPACING / 2 + np.arange(int(t / SPACING)) * SPACING
    return (xs[None, :] + 1j * ys[:, None]).ravel()


def test_the_rows_beside_a_box_corner_sum_what_the_lattice_inside_the_box_sums():
    """Particles around a box's corner (outside it, within a kernel radius) count the box's rows:
    against Σ (h² − r²)³ over the rest lattice inside the box, counted point by point, the faces'
    rows (ending at the corners' bisectors) are within 1.5 % of the bulk lattice's sum on average
    and 5 % at worst. A flat face through each particle's nearest point (the rows of a circle or
    a segment) misses by 2.9 % on average and 25 % at worst: beside the corner it counts a half
    plane partly outside the box. The corner's particle, diagonal to it a radius from each face,
    sees the one lattice point in the corner (0.04 of the bulk sum); the flat face gives 0.12."""
    size = (48.0, 24.0)
    bodies, _ = _box_colliders((0.0, 0.0), size)
    rows = BodyRows(SPACING, H)
    corner = complex(size[0] / 2, size[1] / 2)
    grid = np.arange(-12.0, 9.01, 1.5)
    points = [corner + complex(dx, dy) for dx in grid for dy in grid if dx >= 0 or dy >= 0]
    z, index = _index(np.array(points))
    frames, _ = rows.frames(bodies, np.array([rows.most]), z, index)
    p = z.take(frames.particle)
    d = p[:, None] - _inside_box_lattice(size)[None, :]
    lattice = (np.maximum(H * H - (d * np.conj(d)).real, 0.0) ** 3).sum(axis=1)
    flat = Frames(frames.particle, frames.collider, frames.rows, frames.distance, frames.normal, frames.anchor)
    full = _lattice_sum()
    faces = (rows.sums(frames, z)[0] - lattice) / full
    flat_error = (rows.sums(flat, z)[0] - lattice) / full
    assert len(p) > 100
    assert np.abs(faces).mean() < 0.015 and np.abs(faces).max() < 0.05
    assert np.abs(flat_error).mean() > 0.02 and np.abs(flat_error).max() > 0.2  # the control discriminates
    diagonal = np.flatnonzero(np.abs(p - (corner + 3 + 3j)) < 1e-9)[0]
    assert lattice[diagonal] / full == pytest.approx(0.039, abs=0.001)
    assert abs(faces[diagonal]) < 0.03 < flat_error[diagonal]


@pytest.mark.parametrize("thickness", [8.0, 12.0, 20.0, 24.0, 30.0])
def test_the_rows_of_two_opposite_faces_hold_the_mass_of_the_shape_between_them(thickness):
    """Each face holds the lattice to the shape's middle (``row_share``): the two faces' rows
    carry thickness/spacing rows in all, the rest lattice's mass per unit length of the shape,
    whether or not the thickness is a whole number of spacings."""
    depths = SPACING * (0.5 + np.arange(10))
    total = 2.0 * row_share(0.5 * thickness, depths, SPACING).sum()
    assert total == pytest.approx(thickness / SPACING, rel=1e-12)


def test_a_faces_rows_end_at_its_corners_bisectors():
    """tan(θ/2) of the outline's turn θ at each vertex: 1 at a square's corners, √3 at an
    equilateral triangle's, tan 30° at a regular hexagon's; padding edges get 0."""
    for k, want in ((4, 1.0), (3, np.sqrt(3.0)), (6, np.tan(np.pi / 6))):
        v = np.exp(2j * np.pi * np.arange(k) / k)
        e = np.roll(v, -1) - v
        tangent = np.zeros((1, 8), dtype=complex)
        length = np.zeros((1, 8))
        tangent[0, :k] = e / np.abs(e)
        length[0, :k] = np.abs(e)
        start, end = face_cuts(tangent, length, np.array([k]))
        np.testing.assert_allclose(start[0, :k], want, rtol=1e-12)
        np.testing.assert_allclose(end[0, :k], want, rtol=1e-12)
        assert not start[0, k:].any() and not end[0, k:].any()


@needs_numba
def test_the_compiled_row_sums_equal_the_numpy_reference():
    """``BodyRows.sums`` on numba (``sums_loop``) against its numpy reference for particles
    scattered around a rotated rounded box, a plank, a circle and a segment."""
    bodies = _tilted_colliders((((60, 60), lambda b: pymunk.Poly.create_box(b, (40, 20), radius=1.0)),
                                ((150, 60), lambda b: pymunk.Poly.create_box(b, (50, 8))),
                                ((140, 120), lambda b: pymunk.Circle(b, 12)),
                                ((60, 120), lambda b: pymunk.Segment(b, (-30, 0), (30, 0), 4.0))))
    counts = bodies.vertex_counts
    shape_rows = rows_inside(bodies.verts, counts, bodies.radii, SPACING, 4)
    rows = BodyRows(SPACING, H)
    rng = np.random.default_rng(7)
    z, index = _index(rng.uniform(0, 200, 800) + 1j * rng.uniform(0, 160, 800))
    frames, _ = rows.frames(bodies, shape_rows, z, index)
    moved = z + rng.normal(0, 0.3, len(z)) + 1j * rng.normal(0, 0.3, len(z))  # an iteration's moves
    want = rows.sums(frames, moved)
    got = rows.sums(frames, moved, get_backend("numba"))
    assert len(set(frames.collider.tolist())) == 4 and len(frames.particle) > 100
    scale = float(np.abs(want[0]).max())
    np.testing.assert_allclose(got[0], want[0], rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(got[1], want[1], rtol=0, atol=1e-9 * float(np.abs(want[1]).max()))


def test_only_the_rows_inside_a_shape_count():
    """A row at depth s/2 + b·s belongs to a shape thicker than that: a plank 8 px thick holds one,
    a box 24 px thick the two (and more) a kernel radius reaches, a segment of radius 1 none."""
    local = np.array([[-20 - 4j, 20 - 4j, 20 + 4j, -20 + 4j], [-20 - 12j, 20 - 12j, 20 + 12j, -20 + 12j],
                      [-20 + 0j, 20 + 0j, 20 + 0j, 20 + 0j]])
    counts = np.array([4, 4, 2])
    got = rows_inside(local, counts, np.array([0.0, 0.0, 1.0]), SPACING, most=4)
    assert got.tolist() == [1, 4, 0]


def test_the_surface_distance_is_signed_and_the_normal_points_out():
    bodies, _ = _box_colliders((0.0, 0.0), (40.0, 20.0))
    p = np.array([0 + 13j, 0 - 15j, 25 + 0j, 0 + 5j, 26 + 16j])
    d, n = surface_distances(bodies, p, np.zeros(len(p), dtype=np.intp))
    np.testing.assert_allclose(d, [3.0, 5.0, 5.0, -5.0, np.hypot(6, 6)], atol=1e-12)
    np.testing.assert_allclose(n, [1j, -1j, 1, 1j, (1 + 1j) / np.sqrt(2)], atol=1e-12)


def test_the_numpy_candidate_scan_finds_exactly_the_particles_in_each_box():
    rng = np.random.default_rng(3)
    z, index = _index(rng.uniform(0, 200, 400) + 1j * rng.uniform(0, 150, 400))
    boxes = (np.array([10.0, 120.0]), np.array([60.0, 190.0]), np.array([20.0, 0.0]), np.array([70.0, 40.0]))
    moved = z + rng.normal(0, 0.5, len(z)) + 1j * rng.normal(0, 0.5, len(z))  # moved since keyed
    pi, ci = indexed_candidates(moved, index, boxes)
    got = sorted(zip(ci.tolist(), pi.tolist()))
    want = sorted((c, k) for c in range(2) for k in range(len(z))
                  if boxes[0][c] <= moved[k].real <= boxes[1][c] and boxes[2][c] <= moved[k].imag <= boxes[3][c])
    assert got == want and len(want) > 20


@needs_numba
def test_the_compiled_frame_search_finds_what_the_numpy_reference_finds():
    """Boxes, a thin plank that holds no row and a circle among scattered particles: the same
    pairs, distances and normals from ``surface_frames_loop`` as from the numpy reference."""
    bodies = _tilted_colliders((((60, 60), lambda b: pymunk.Poly.create_box(b, (40, 20), radius=1.0)),
                                ((140, 70), lambda b: pymunk.Circle(b, 12)),
                                ((100, 120), lambda b: pymunk.Segment(b, (-30, 0), (30, 0), 1.0))))
    rows = np.array([4, 4, 0])
    rng = np.random.default_rng(5)
    z, index = _index(rng.uniform(0, 200, 600) + 1j * rng.uniform(0, 150, 600))
    film = np.array([False, True, True])  # the box's film not listed, the plank holds no rows
    want = bodies.surface_frames(z, index, H - SPACING / 2, rows, film, H)
    bodies.backend = get_backend("numba")
    got = bodies.surface_frames(z, index, H - SPACING / 2, rows, film, H)
    order_w = np.lexsort((want[0], want[1]))
    order_g = np.lexsort((got[0], got[1]))
    assert len(want[0]) > 50 and not np.any(want[1] == 2)
    for a, b in zip(want[:4], got[:4]):
        np.testing.assert_allclose(a[order_w], b[order_g], rtol=0, atol=1e-12)
    # The listed particles: those within H of the circle, found by the same search.
    assert len(want[4]) > 5 and want[4].tolist() == got[4].tolist()
    circle = bodies.surface_frames(z, index, H, np.array([0, 4, 0]))[0]
    assert want[4].tolist() == np.unique(circle).tolist()
