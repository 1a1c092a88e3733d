"""Fluid looks drawn headless: mixed colours visible, jelly glossy and translucent, oil dark
with a sheen (``liquidplay.render.fluid_looks``)."""

import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import numpy as np  # noqa: E402
import pygame  # noqa: E402
import pytest  # noqa: E402

from liquidplay.render import View, draw_fluid  # noqa: E402
from liquidplay.render.fluid_looks import Look, look_for  # noqa: E402

SIZE = (320, 240)
GREY = (128, 128, 128)
RADIUS = 3.0


@pytest.fixture(scope="module", autouse=True)
def _pygame():
    pygame.display.init()
    yield


def _block(x0, y0, x1, y1):
    s = 2 * RADIUS
    xs, ys = np.meshgrid(np.arange(x0 + RADIUS, x1, s), np.arange(y0 + RADIUS, y1, s))
    return np.stack((xs.ravel(), ys.ravel()), axis=1)


def _draw(positions, kinds, colors, **kw) -> np.ndarray:
    surface = pygame.Surface(SIZE)
    surface.fill(GREY)
    draw_fluid(surface, View(world_size=SIZE, screen_size=SIZE), positions, kinds, colors=colors,
               particle_radius=RADIUS, **kw)
    return pygame.surfarray.array3d(surface).transpose(1, 0, 2).astype(float)  # (h, w, 3)


def test_mixed_colours_are_drawn_where_the_particles_blended():
    pts = _block(40, 60, 280, 180)
    kinds = (pts[:, 0] > 160).astype(int)  # left half kind 0 (blue), right half kind 1 (red)
    colors = [(0, 0, 255), (255, 0, 0)]
    blended = np.where(kinds[:, None] == 0, (0, 0, 255), (255, 0, 0)).astype(float)
    blended[np.abs(pts[:, 0] - 100) < 30] = (128, 0, 128)  # a purple band inside the blue half
    plain = _draw(pts, kinds, colors, mixing=[True, True])  # no particle colours: kind colours
    mixed = _draw(pts, kinds, colors, particle_colors=blended, mixing=[True, True])
    band, blue = mixed[120, 100], mixed[120, 60]
    assert band[0] > 80 and band[2] > 80  # purple where they blended...
    assert blue[2] > 150 and blue[0] < 40  # ...blue where they did not
    assert plain[120, 100][0] < 40  # a kind drawn without particle colours keeps its own


def test_jelly_is_translucent_and_glossy_on_its_upper_left_rim():
    pts = _block(100, 80, 220, 180)
    kinds = np.zeros(len(pts), int)
    green = [(60, 200, 90)]
    plain = _draw(pts, kinds, green, looks=[Look()])
    jelly = _draw(pts, kinds, green, looks=[look_for("jelly")])
    # Translucent: the grey behind shows through more than through a plain body.
    centre = (130, 160)
    assert np.abs(jelly[centre] - GREY).sum() < np.abs(plain[centre] - GREY).sum()
    # Glossy: just inside the upper-left rim it is brighter than inside the lower-right one.
    upper_left = jelly[86:92, 106:150].mean()
    lower_right = jelly[168:174, 170:214].mean()
    assert upper_left > lower_right + 30


def test_oil_is_dark_with_a_blue_violet_sheen_along_its_top():
    pts = _block(60, 100, 260, 170)
    kinds = np.zeros(len(pts), int)
    oil = _draw(pts, kinds, [(38, 30, 24)], looks=[look_for("oil")])
    body = oil[140:160, 100:220].reshape(-1, 3)
    assert body.mean() < 60  # dark
    top = oil[102:108, 100:220].reshape(-1, 3).mean(axis=0)
    assert top[2] > top[0] + 20 and top.mean() > body.mean() + 30  # a bright blue-violet sheen


def test_sand_is_drawn_as_separate_grains_each_its_own_shade():
    from liquidplay.render.fluid_looks import grain_shades

    pts = _block(60, 80, 260, 180)
    kinds = np.zeros(len(pts), int)
    tan = [(214, 178, 108)]
    ids = np.arange(len(pts)) + 1000
    sand = _draw(pts, kinds, tan, looks=[look_for("sand")], particle_ids=ids)
    smooth = _draw(pts, kinds, tan, looks=[Look()])
    inner = (slice(100, 160), slice(80, 240))
    # Grainy: the body's brightness varies from grain to grain, a smooth surface's hardly at all.
    assert sand[inner].mean(axis=2).std() > 3 * smooth[inner].mean(axis=2).std() + 5
    # Each grain's centre pixel carries its own shade (lit from the upper left: a little darker at the centre).
    shades = grain_shades(ids, tan[0])
    centre = np.rint(pts).astype(int)
    drawn = sand[centre[:, 1], centre[:, 0]]
    np.testing.assert_allclose(drawn, shades, atol=4.0)
    assert shades.std(axis=0).min() > 5
    # No surface beyond the grains: a grain alone is a disc of its radius, nothing around it.
    alone = _draw(np.array([[100.0, 100.0]]), np.zeros(1, int), tan, looks=[look_for("sand")], particle_ids=[7])
    assert np.abs(alone[100, 100] - grain_shades([7], tan[0])[0]).max() <= 4
    assert (alone[100, 100 + int(RADIUS) + 2] == GREY).all() and (alone[100 - int(RADIUS) - 2, 100] == GREY).all()


def test_fire_is_bright_orange_and_glows_beyond_its_body():
    pts = _block(120, 90, 200, 150)
    kinds = np.zeros(len(pts), int)
    orange = [(255, 150, 40)]
    plain = _draw(pts, kinds, orange, looks=[Look()])
    fire = _draw(pts, kinds, orange, looks=[look_for("fire")])
    body = fire[120, 160]
    assert body[0] > 240 and body[1] > 130 and body[2] < 120  # bright orange inside
    # Around it the grey background is lit (light added, red most), where the plain look leaves
    # it grey: 6 px beyond the body's right edge (measured +32 red, +3 blue; gone by 30 px).
    halo, bare = fire[120, 206], plain[120, 206]
    assert np.allclose(bare, GREY, atol=2)
    assert halo[0] > bare[0] + 20 and halo[0] - halo[2] > 15
    assert np.allclose(fire[120, 240], GREY, atol=2)
