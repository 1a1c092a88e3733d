"""Every shipped level renders headless, with its fluids where its pools are; the render command
writes PNG and GIF files."""

import os
from pathlib import Path

os.environ["SDL_VIDEODRIVER"] = "dummy"
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import numpy as np  # noqa: E402
import pygame  # noqa: E402
import pytest  # noqa: E402

from liquidplay.cli import main as cli_main  # noqa: E402
from liquidplay.game import Game  # noqa: E402
from liquidplay.level import load_level  # noqa: E402
from liquidplay.play import fit_window  # noqa: E402
from liquidplay.render import View  # noqa: E402
from liquidplay.render.fluid_looks import grain_shades, look_for  # noqa: E402
from liquidplay.render.scene import SceneRenderer, fluid_palette  # noqa: E402

LEVELS = sorted((Path(__file__).resolve().parents[1] / "levels").glob("*.json"))


@pytest.fixture(scope="module", autouse=True)
def _pygame():
    pygame.display.init()
    yield


def pixels(surface) -> np.ndarray:
    """(h, w, 3) uint8 copy of the surface."""
    return pygame.surfarray.array3d(surface).transpose(1, 0, 2)


def test_there_are_shipped_levels():
    assert LEVELS, "no level files in levels/"


@pytest.mark.parametrize("path", LEVELS, ids=[p.stem for p in LEVELS])
def test_level_render_shows_its_fluids_where_its_pools_are(path):
    level = load_level(path)
    game = Game(level)
    size = fit_window(level.world.size)
    view = View(world_size=level.world.size, screen_size=size)
    renderer = SceneRenderer()
    with_fluid, without = pygame.Surface(size), pygame.Surface(size)
    renderer.draw(with_fluid, view, game)
    renderer.draw(without, view, game, fluid=False)
    img, ref = pixels(with_fluid).astype(int), pixels(without).astype(int)
    # Non-empty: a real picture, not a blank or single-colour frame.
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 100
    colors, alphas = fluid_palette(level)
    names = [k.name for k in level.fluids]
    fluid = game.scene.fluid
    for pool in level.pools:
        kind = names.index(pool.fluid)
        if pool.box is not None:
            x0, y0, x1, y1 = pool.box
        else:
            cx, cy, r = pool.circle
            x0, y0, x1, y1 = cx - r, cy - r, cx + r, cy + r
        pos = fluid.positions
        mine = (fluid.kinds == kind) & (pos[:, 0] > x0) & (pos[:, 0] < x1) \
            & (pos[:, 1] > y0) & (pos[:, 1] < y1)
        assert mine.any(), f"pool of {pool.fluid} at {pool.box or pool.circle} has no particles"
        # Sample the pool's interior (a spacing away from its outline, where the rim is lighter).
        s = level.world.spacing
        inner = mine & (pos[:, 0] > x0 + 2 * s) & (pos[:, 0] < x1 - 2 * s) \
            & (pos[:, 1] > y0 + 2 * s) & (pos[:, 1] < y1 - 2 * s)
        chosen = np.flatnonzero(inner if inner.any() else mine)
        sample = pos[chosen]
        # Leave out what is drawn in front of the water: ducks, agents and bodies (each with
        # a reach a little larger than its sprite or shape, in px).
        front = [(*d.position, 1.4 * d.radius) for d in level.ducks]
        if game.scene.flock is not None:
            front += [(x, y, 16.0) for x, y in game.scene.flock.positions]
        for shapes in game.scene.shapes.values():
            front += [((sh.bb.left + sh.bb.right) / 2, (sh.bb.bottom + sh.bb.top) / 2,
                       0.75 * max(sh.bb.right - sh.bb.left, sh.bb.top - sh.bb.bottom) + 4.0)
                      for sh in shapes]
        if front:
            f = np.asarray(front, dtype=float)
            gap = np.hypot(sample[:, None, 0] - f[None, :, 0], sample[:, None, 1] - f[None, :, 1])
            clear = np.all(gap > f[None, :, 2], axis=1)
            sample, chosen = sample[clear], chosen[clear]
        assert len(sample) >= 5
        pts = view.to_screen(sample)
        px = img[pts[:, 1], pts[:, 0]]
        under = ref[pts[:, 1], pts[:, 0]]
        # Independent number: the fluid's colour alpha-blended over what is behind it, or for a
        # grainy kind (sand) each grain's own opaque shade at its centre.
        if look_for(pool.fluid).grains:
            expected = grain_shades(fluid.ids[chosen], colors[kind])
        else:
            a = alphas[kind] / 255.0
            expected = under * (1 - a) + np.asarray(colors[kind]) * a
        err = np.abs(px - expected).max(axis=1)
        # (Measured: median error below 1 level; the surface rim and depth shading stay under 8.)
        assert np.median(err) < 8, (pool.fluid, np.median(err))
        # And the pixels did change where the pool is (the fluid is not drawn invisibly).
        assert np.mean(np.abs(px - under).max(axis=1) > 20) > 0.9


def test_render_command_writes_png_and_gif(tmp_path, capsys):
    level = LEVELS[0]
    png = tmp_path / "shot.png"
    assert cli_main(["render", str(level), "--out", str(png), "--size", "400x300"]) == 0
    img = pygame.image.load(str(png))
    assert img.get_size() == (400, 300)
    gif = tmp_path / "run.gif"
    assert cli_main(["render", str(level), "--out", str(gif), "--time", "0.2", "--every", "3",
                     "--size", "200x150"]) == 0
    from PIL import Image

    with Image.open(gif) as im:
        # 0.2 s = 12 frames, every 3rd from frame 0 to 12 inclusive: 5 images.
        assert im.format == "GIF" and im.size == (200, 150) and im.n_frames == 5
    assert cli_main(["render", str(level), "--out", str(tmp_path / "x.bmp")]) == 2
    assert "png or .gif" in capsys.readouterr().err
