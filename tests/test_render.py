"""Behaviour of the pygame drawing layer, headless (SDL_VIDEODRIVER=dummy)."""

import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import numpy as np  # noqa: E402
import pygame  # noqa: E402
import pymunk  # noqa: E402
import pytest  # noqa: E402

from liquidplay.render import (  # noqa: E402
    FLUID_COLORS, SPRITE_NAMES, TERRAIN_PALETTE, GifWriter, TerrainCache, View, draw_agents,
    draw_fluid, draw_hud, draw_space, draw_sprite, draw_terrain, load_sprite, save_png)
from liquidplay.render.sprites import make_sprite  # noqa: E402

BG = (0, 0, 0)
SIZE = (320, 240)


@pytest.fixture(scope="module", autouse=True)
def _pygame():
    pygame.display.init()
    yield


def blank(size=SIZE, color=BG):
    s = pygame.Surface(size)
    s.fill(color)
    return s


def rgb(surface, x, y):
    return tuple(surface.get_at((int(x), int(y))))[:3]


def particle_block(x0, y0, x1, y1, radius):
    """Particles on a square lattice of spacing 2 × radius filling [x0, x1] × [y0, y1]."""
    s = 2 * radius
    xs, ys = np.meshgrid(np.arange(x0 + radius, x1, s), np.arange(y0 + radius, y1, s))
    return np.c_[xs.ravel(), ys.ravel()]


# --- View -------------------------------------------------------------------------------------

def test_view_round_trip_returns_the_world_point():
    view = View(world_size=(500.0, 300.0), screen_size=(1024, 768), margin=8)
    pts = np.random.default_rng(0).uniform((0, 0), (500, 300), (200, 2))
    back = view.to_world(view.to_screen_float(pts))
    np.testing.assert_allclose(back, pts, atol=1e-9)
    # Rounded pixels come back within half a pixel, i.e. half a pixel / scale in world units.
    assert np.abs(view.to_world(view.to_screen(pts)) - pts).max() <= 0.5 / view.scale + 1e-12


def test_view_letterboxes_with_equal_bars_and_keeps_aspect():
    view = View(world_size=(200.0, 100.0), screen_size=(400, 400))
    assert view.scale == 2.0
    x, y, w, h = view.world_rect()
    assert (x, w) == (0, 400) and h == 200 and y == 100  # 100 px bars above and below
    corners = view.to_screen([[0, 0], [200, 100]])
    assert corners.tolist() == [[0, 100], [400, 300]]


# --- fluid ------------------------------------------------------------------------------------

def test_water_block_colours_the_inside_and_leaves_far_pixels_untouched():
    view = View(world_size=SIZE, screen_size=SIZE)
    surf = blank()
    pos = particle_block(60, 100, 200, 200, radius=4.0)
    draw_fluid(surf, view, pos, np.zeros(len(pos), int), particle_radius=4.0)
    arr = pygame.surfarray.array3d(surf).astype(int)  # (x, y, 3)
    inside = arr[80:180, 120:190].reshape(-1, 3)
    # Water-like: blue dominates everywhere inside the block.
    assert (inside[:, 2] > inside[:, 0] + 60).all() and (inside[:, 2] > 120).all()
    # Far from the block (beyond the blur reach) the background is untouched.
    assert (arr[:, :60] == 0).all() and (arr[260:, :] == 0).all()
    assert (arr[:30, :] == 0).all()


def test_water_surface_lies_at_the_block_edge_with_a_lighter_rim():
    view = View(world_size=SIZE, screen_size=SIZE)
    surf = blank()
    pos = particle_block(40, 120, 280, 220, radius=4.0)
    draw_fluid(surf, view, pos, None, particle_radius=4.0)
    col = pygame.surfarray.array3d(surf)[160].astype(int)  # the column x = 160, indexed by y
    lit = np.flatnonzero(col.sum(axis=1) > 0)
    # The drawn surface is within a particle spacing of the block's top (y = 120).
    assert abs(lit[0] - 120) <= 8
    # Just below the surface is lighter than deep inside: the surface edge band.
    rim = col[lit[0]:lit[0] + 4].sum(axis=1).max()
    deep = col[170].sum()
    assert rim > deep + 60


def test_fluid_kinds_get_distinguishable_colours():
    view = View(world_size=SIZE, screen_size=SIZE)
    surf = blank()
    blocks = [particle_block(10 + 78 * k, 60, 80 + 78 * k, 200, radius=4.0) for k in range(4)]
    pos = np.concatenate(blocks)
    kinds = np.concatenate([np.full(len(b), k) for k, b in enumerate(blocks)])
    draw_fluid(surf, view, pos, kinds, FLUID_COLORS, particle_radius=4.0)
    centres = [np.array(rgb(surf, 45 + 78 * k, 130)) for k in range(4)]
    for i in range(4):
        assert centres[i].sum() > 0
        for j in range(i + 1, 4):
            assert np.abs(centres[i] - centres[j]).sum() > 80, (i, j, centres[i], centres[j])
    water, poison, ooze, steam = centres
    assert water[2] > water[0] + 60               # blue
    assert poison[0] > poison[1] and poison[2] > poison[1]  # purple
    assert ooze[1] > ooze[0] and ooze[1] > ooze[2]  # green
    assert steam.min() > 40 and steam.max() - steam.min() < 40  # a pale grey veil


def test_fluid_drawing_is_deterministic_and_clips_offscreen_particles():
    view = View(world_size=SIZE, screen_size=SIZE)
    rng = np.random.default_rng(5)
    pos = rng.uniform((-100, -100), (420, 340), (1500, 2))
    a, b = blank(), blank()
    draw_fluid(a, view, pos, rng.integers(0, 4, 1500), particle_radius=3.0)
    rng = np.random.default_rng(5)
    pos = rng.uniform((-100, -100), (420, 340), (1500, 2))
    draw_fluid(b, view, pos, rng.integers(0, 4, 1500), particle_radius=3.0)
    assert pygame.image.tobytes(a, "RGB") == pygame.image.tobytes(b, "RGB")


def test_fluid_rejects_kinds_without_a_colour():
    with pytest.raises(ValueError, match="kinds"):
        draw_fluid(blank(), View(SIZE, SIZE), [[10.0, 10.0]], [7], FLUID_COLORS)


# --- terrain ----------------------------------------------------------------------------------

def test_terrain_colours_cells_by_material_at_cell_centres():
    grid = np.zeros((12, 16), np.uint8)
    grid[6:, :8] = 1      # dirt
    grid[6:, 8:] = 2      # rock
    grid[2, 2] = 3        # algae
    grid[2, 5] = 4        # hot
    grid[2, 9] = 5        # cold
    view = View(world_size=(160.0, 120.0), screen_size=SIZE)  # 2 px per unit, 20 px cells
    surf = blank(color=(255, 0, 255))
    draw_terrain(surf, view, grid, 10.0, cache=TerrainCache())

    def centre(r, c):
        return np.array(rgb(surf, *view.to_screen(((c + 0.5) * 10, (r + 0.5) * 10))))

    dirt, rock = centre(9, 3), centre(9, 12)
    assert dirt[0] > dirt[1] > dirt[2] and 60 < dirt[0] < 200          # brown
    assert np.ptp(rock) < 25 and 70 < rock.mean() < 180                 # grey
    algae, hot, cold = centre(2, 2), centre(2, 5), centre(2, 9)
    assert algae[1] > algae[0] + 40 and algae[1] > algae[2] + 40        # green
    assert hot[0] > 180 and hot[0] > hot[2] + 100                       # glowing red/orange
    assert cold[2] > 200 and cold[2] > cold[0]                          # icy blue
    assert centre(0, 14).tolist() == [255, 0, 255]                      # empty: untouched
    # Each material's centre is textured, not flat: dirt pixels vary around the centre.
    cx, cy = view.to_screen((35.0, 95.0))
    patch = pygame.surfarray.array3d(surf)[cx - 8:cx + 8, cy - 8:cy + 8].astype(int)
    assert patch[..., 0].std() > 3


def test_dug_dirt_has_a_darker_edge_than_its_inside():
    grid = np.ones((10, 10), np.uint8)
    grid[:, :5] = 0  # dug away on the left
    view = View(world_size=(100.0, 100.0), screen_size=(200, 200))
    surf = blank()
    draw_terrain(surf, view, grid, 10.0, cache=TerrainCache())
    arr = pygame.surfarray.array3d(surf).astype(float)
    edge = arr[101:104, 20:180].mean()   # the first solid pixel columns
    inside = arr[150:190, 20:180].mean()
    assert edge < 0.75 * inside


def test_terrain_image_is_cached_until_the_grid_changes():
    grid = np.ones((8, 8), np.uint8)
    view = View(world_size=(80.0, 80.0), screen_size=(80, 80))
    cache = TerrainCache()
    for _ in range(3):
        draw_terrain(blank((80, 80)), view, grid, 10.0, cache=cache)
    assert (cache.rebuilds, cache.patches) == (1, 0)
    grid[0, 0] = 0
    surf = blank((80, 80), (255, 0, 255))
    draw_terrain(surf, view, grid, 10.0, cache=cache)
    assert (cache.rebuilds, cache.patches) == (1, 1) and rgb(surf, 5, 5) == (255, 0, 255)
    draw_terrain(surf, view, grid, 10.0, version=4, cache=cache)
    draw_terrain(surf, view, grid, 10.0, version=4, cache=cache)
    assert (cache.rebuilds, cache.patches) == (1, 1)  # a new version, but no cell changed
    draw_terrain(surf, View((80.0, 80.0), (160, 160)), grid, 10.0, version=4, cache=cache)
    assert cache.rebuilds == 2  # a new view size rebuilds


def test_a_dig_patched_into_the_cached_terrain_matches_a_full_rebuild():
    rng = np.random.default_rng(2)
    grid = rng.integers(1, 6, (24, 32)).astype(np.uint8)
    view = View(world_size=(320.0, 240.0), screen_size=SIZE)
    cache = TerrainCache()
    draw_terrain(blank(), view, grid, 10.0, version=0, cache=cache)
    for k in range(1, 4):  # three digs, including one at the grid's edge
        r, c = [(5, 7), (12, 20), (23, 0)][k - 1]
        grid[max(0, r - 1):r + 2, max(0, c - 1):c + 2] = 0
        patched = blank()
        draw_terrain(patched, view, grid, 10.0, version=k, cache=cache)
        fresh = blank()
        draw_terrain(fresh, view, grid, 10.0, cache=TerrainCache())
        assert pygame.image.tobytes(patched, "RGB") == pygame.image.tobytes(fresh, "RGB")
    assert (cache.rebuilds, cache.patches) == (1, 3)


# --- bodies and sprites -----------------------------------------------------------------------

def test_draw_space_draws_a_box_where_its_body_is_and_skips_static_shapes():
    space = pymunk.Space()
    box = pymunk.Body(1.0, 10.0)
    box.position = (100.0, 60.0)
    space.add(box, pymunk.Poly.create_box(box, (40.0, 20.0)))
    ball = pymunk.Body(1.0, 10.0)
    ball.position = (200.0, 150.0)
    space.add(ball, pymunk.Circle(ball, 15.0))
    space.add(pymunk.Segment(space.static_body, (0, 230), (320, 230), 4.0))
    view = View(world_size=SIZE, screen_size=SIZE)
    surf = blank()
    draw_space(surf, view, space)
    assert rgb(surf, 100, 60) != BG and rgb(surf, 200, 150) != BG
    assert rgb(surf, 100, 100) == BG and rgb(surf, 150, 60) == BG
    assert rgb(surf, 160, 230) == BG  # static ground not drawn by default
    # The outline is darker than the fill.
    assert sum(rgb(surf, 81, 60)) < sum(rgb(surf, 100, 60))
    draw_space(surf, view, space, draw_static=True)
    assert rgb(surf, 160, 230) != BG


def test_every_sprite_is_generated_deterministically_and_loads_from_assets(tmp_path):
    for name in SPRITE_NAMES:
        a, b = make_sprite(name), make_sprite(name)
        assert pygame.image.tobytes(a, "RGBA") == pygame.image.tobytes(b, "RGBA")
        alpha = pygame.surfarray.array_alpha(a)
        assert 0.1 < (alpha > 0).mean() < 0.95  # a shape on a transparent background
    img = load_sprite("duck_filled", tmp_path)  # missing: generated and written
    assert (tmp_path / "duck_filled.png").exists() and img.get_size() == (40, 40)


def test_fish_sprites_face_their_velocity():
    view = View(world_size=SIZE, screen_size=SIZE)
    right, left = blank(), blank()
    draw_agents(right, view, "fish", [[160.0, 120.0]], [[5.0, 0.0]])
    draw_agents(left, view, "fish", [[160.0, 120.0]], [[-5.0, 0.0]])
    a = pygame.surfarray.array3d(right).sum(axis=2) > 0
    b = pygame.surfarray.array3d(left).sum(axis=2) > 0
    # The right-facing fish mirrored left-right is the left-facing one (up to a pixel shift),
    # and the tail (tall at its end, unlike the rounded head) trails behind.
    mirrored = min((a != np.roll(b[::-1, :], (dx, dy), axis=(0, 1))).sum()
                   for dx in (-1, 0, 1) for dy in (-1, 0, 1))
    assert mirrored < 0.08 * a.sum()
    xs = np.flatnonzero(a.any(axis=1))
    tail_height, head_height = a[xs[0]].sum(), a[xs[-1]].sum()
    assert tail_height > 2 * head_height
    ls = np.flatnonzero(b.any(axis=1))
    assert b[ls[-1]].sum() > 2 * b[ls[0]].sum()  # heading left: the tail is on the right
    # Heading down: the sprite is taller than wide.
    down = blank()
    draw_agents(down, view, "fish", [[160.0, 120.0]], [[0.0, 5.0]])
    ys, xs = np.nonzero(pygame.surfarray.array3d(down).sum(axis=2).T)
    assert np.ptp(ys) > np.ptp(xs)


def test_draw_sprite_centres_the_sprite_on_its_position():
    view = View(world_size=SIZE, screen_size=SIZE)
    surf = blank()
    draw_sprite(surf, view, "switch_on", (100.0, 80.0))
    ys, xs = np.nonzero(pygame.surfarray.array3d(surf).sum(axis=2).T > 0)
    assert abs((xs.min() + xs.max()) / 2 - 100) <= 3 and abs((ys.min() + ys.max()) / 2 - 80) <= 3


def test_hud_draws_the_fill_bar_in_proportion():
    empty, full = blank((640, 480)), blank((640, 480))
    draw_hud(empty, 0.0, 0, 3, 0.0)
    draw_hud(full, 1.0, 3, 3, 75.5, "Level complete!")
    blue = lambda s: ((pygame.surfarray.array3d(s)[:, :40].astype(int) @ [-1, 0, 1]) > 100).sum()
    assert blue(full) > blue(empty) + 1000
    # The status text is drawn in the middle of the screen.
    assert pygame.surfarray.array3d(full)[200:440, 220:260].sum() > 0
    assert pygame.surfarray.array3d(empty)[200:440, 220:260].sum() == 0


# --- export -----------------------------------------------------------------------------------

def test_gif_writer_writes_an_animated_gif(tmp_path):
    from PIL import Image

    path = tmp_path / "run.gif"
    with GifWriter(path, fps=20) as gif:
        for k in range(5):
            s = blank((64, 48))
            pygame.draw.circle(s, (40, 120, 230), (10 + 10 * k, 24), 8)
            gif.add(s)
    data = path.read_bytes()
    assert data[:6] == b"GIF89a"
    with Image.open(path) as im:
        assert im.n_frames == 5 and im.size == (64, 48)
        assert im.info["duration"] == 50 and im.info["loop"] == 0
        im.seek(4)
        r, g, b = im.convert("RGB").getpixel((50, 24))
        assert b > 180 and r < 90


def test_gif_writer_refuses_other_extensions_and_png_is_a_real_png(tmp_path):
    with pytest.raises(ValueError, match=".gif"):
        GifWriter(tmp_path / "run.tga")
    with pytest.raises(ValueError, match=".png"):
        save_png(blank(), tmp_path / "shot.gif")
    p = save_png(blank(), tmp_path / "shot.png")
    assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_demo_scene_renders_water_terrain_and_bodies(tmp_path):
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location(
        "render_demo", Path(__file__).resolve().parents[1] / "tools" / "render_demo.py")
    demo = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(demo)
    screen = demo.render()
    assert screen.get_size() == (960, 640)
    tank = np.array(rgb(screen, 750, 420))
    assert tank[2] > tank[0] + 60                     # water in the tank
    dirt = np.array(rgb(screen, 300, 500))
    assert dirt[0] > dirt[2] + 30                     # soil below the hill
    assert TERRAIN_PALETTE[2] != TERRAIN_PALETTE[1]


def test_hud_keeps_clear_of_a_tappable_spout_in_the_corner(tmp_path):
    import json as _json
    from pathlib import Path

    from liquidplay.play import render_level

    level = _json.loads((Path(__file__).resolve().parent / "data" / "rows_level.json").read_text())
    level["spouts"] = [{"id": "tl", "position": [120, 12], "fluid": "water", "rate": 20,
                        "tap_to_release": True, "enabled": False}]
    path = tmp_path / "corner.json"
    path.write_text(_json.dumps(level))
    with_hud, without = tmp_path / "hud.png", tmp_path / "bare.png"
    render_level(path, with_hud, hud=True)
    render_level(path, without, hud=False)
    a = pygame.surfarray.array3d(pygame.image.load(str(with_hud)))
    b = pygame.surfarray.array3d(pygame.image.load(str(without)))
    assert a.shape == b.shape == (800, 600, 3)
    # The spout's tap area (TAP_RADIUS around (120, 12) at zoom 1) looks the same with the HUD.
    assert (a[90:150, 0:40] == b[90:150, 0:40]).all()
    assert (a != b).any()  # the HUD is drawn somewhere
