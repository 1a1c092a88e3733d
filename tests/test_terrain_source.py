"""Terrain authored as painted ``shapes`` and as a PNG ``image`` mask, and the image's path safety."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from liquidplay.level import LevelError, load_level, parse_level
from liquidplay.level.elements import MATERIAL_CODE

PIL = pytest.importorskip("PIL.Image", reason="terrain images are read with Pillow")

W, H, CELL = 160, 120, 2


def level(terrain: dict) -> dict:
    return {
        "format": 1, "world": {"size": [W, H]},
        "terrain": dict({"cell_size": CELL}, **terrain),
        "pools": [{"fluid": "water", "box": [10, 10, 30, 30]}],
        "drains": [{"id": "d", "box": [120, 90, 150, 110], "accepts": ["water"], "amount": 5}],
    }


def centres():
    rows, cols = H // CELL, W // CELL
    yy, xx = np.mgrid[0:rows, 0:cols]
    return (xx + 0.5) * CELL, (yy + 0.5) * CELL


def test_shapes_are_painted_in_order_with_the_cell_centre_rule():
    shapes = [
        {"box": [0, 60, 160, 120], "material": "dirt"},
        {"circle": [80, 80], "radius": 20, "material": "rock"},
        {"polyline": [[20, 70], [60, 100]], "width": 10, "material": "empty"},  # a capsule
        # A concave "L": its notch stays as it was (dirt).
        {"polygon": [[100, 62], [150, 62], [150, 72], [110, 72], [110, 110], [100, 110]], "material": "hot"},
    ]
    grid = parse_level(level({"shapes": shapes})).terrain.grid()
    x, y = centres()
    want = np.zeros(grid.shape, np.uint8)
    want[y >= 60] = MATERIAL_CODE["dirt"]
    want[(x - 80) ** 2 + (y - 80) ** 2 <= 400] = MATERIAL_CODE["rock"]
    # Distance to the capsule's core segment, by projection.
    t = np.clip(((x - 20) * 40 + (y - 70) * 30) / (40 ** 2 + 30 ** 2), 0, 1)
    want[np.hypot(x - 20 - 40 * t, y - 70 - 30 * t) <= 5] = MATERIAL_CODE["empty"]
    ell = ((x >= 100) & (x < 150) & (y >= 62) & (y < 72)) | ((x >= 100) & (x < 110) & (y >= 62) & (y < 110))
    want[ell] = MATERIAL_CODE["hot"]
    assert np.array_equal(grid, want)
    assert grid[50, 70] == MATERIAL_CODE["dirt"]  # in the L's notch (x 141, y 101)


def test_shapes_paint_over_rows_and_bad_shapes_name_their_json_path():
    rows = ["#" * (W // CELL)] * (H // CELL)
    grid = parse_level(level({"rows": rows, "shapes": [{"box": [0, 0, 160, 20], "material": "empty"}]})).terrain.grid()
    assert (grid[:10] == 0).all() and (grid[10:] == 1).all()
    cases = [
        ({"shapes": [{"box": [0, 0, 10, 10]}]}, "$.terrain.shapes[0].material"),
        ({"shapes": [{"circle": [10, 10], "radius": -1, "material": "dirt"}]}, "$.terrain.shapes[0].radius"),
        ({"shapes": [{"polygon": [[0, 0], [10, 10]], "material": "dirt"}]}, "$.terrain.shapes[0].polygon"),
        ({"shapes": [{"polygon": [[0, 0], [5, 5], [10, 10]], "material": "dirt"}]}, "$.terrain.shapes[0].polygon"),
        ({"shapes": [{"polyline": [[0, 0], [500, 10]], "width": 4, "material": "dirt"}]},
         "$.terrain.shapes[0].polyline[1]"),
        ({"shapes": [{"box": [0, 0, 9, 9], "circle": [1, 1], "material": "dirt"}]}, "$.terrain.shapes[0]"),
        ({"shapes": [{"box": [0, 0, 9, 9], "material": "lava"}]}, "$.terrain.shapes[0].material"),
        ({}, "$.terrain.rows"),
    ]
    for terrain, path in cases:
        with pytest.raises(LevelError) as err:
            parse_level(level(terrain))
        assert err.value.json_path == path, str(err.value)


LEGEND = {"#000000": "empty", "#8a5a34": "dirt", "#7a7c82": "rock"}


def write_png(path, rgb):
    PIL.fromarray(np.asarray(rgb, np.uint8), "RGB").save(path)


def image_level(folder, name="terrain.png", legend=LEGEND):
    data = level({"image": {"file": name, "legend": legend}})
    p = folder / "level.json"
    p.write_text(json.dumps(data))
    return p


def test_image_mask_maps_colours_to_materials_one_pixel_per_cell(tmp_path):
    rows, cols = H // CELL, W // CELL
    rgb = np.zeros((rows, cols, 3), np.uint8)
    rgb[30:] = (0x8a, 0x5a, 0x34)
    rgb[40:50, 10:20] = (0x7a, 0x7c, 0x82)
    write_png(tmp_path / "terrain.png", rgb)
    terrain = load_level(image_level(tmp_path)).terrain
    grid = terrain.grid()
    assert grid.shape == (rows, cols)
    want = np.zeros((rows, cols), np.uint8)
    want[30:] = 1
    want[40:50, 10:20] = 2
    assert np.array_equal(grid, want)
    assert terrain.image == "terrain.png"
    # A colour the legend does not name is an error that gives the pixel.
    rgb[5, 7] = (1, 2, 3)
    write_png(tmp_path / "terrain.png", rgb)
    with pytest.raises(LevelError, match=r"pixel \(x 7, y 5\) is #010203"):
        load_level(image_level(tmp_path))


def test_image_paths_that_leave_the_level_folder_or_are_not_small_pngs_are_level_errors(tmp_path):
    rows, cols = H // CELL, W // CELL
    inner = tmp_path / "levels"
    inner.mkdir()
    outside = tmp_path / "secret.png"
    write_png(outside, np.zeros((rows, cols, 3)))
    cases = {
        str(outside): "no absolute paths",
        "../secret.png": "no '..' components",
        "sub/../../secret.png": "no '..' components",
    }
    for name, hint in cases.items():
        with pytest.raises(LevelError) as err:
            load_level(image_level(inner, name))
        assert err.value.json_path == "$.terrain.image.file" and hint in str(err.value)
    # A symlink beside the level that points out of its folder.
    os.symlink(outside, inner / "link.png")
    with pytest.raises(LevelError, match="symlink that points outside"):
        load_level(image_level(inner, "link.png"))
    # Not a PNG (a JPEG-looking header), a PNG of the wrong size, one over the byte cap.
    (inner / "fake.png").write_bytes(b"\xff\xd8\xff\xe0" + b"\0" * 100)
    with pytest.raises(LevelError, match="a PNG file"):
        load_level(image_level(inner, "fake.png"))
    write_png(inner / "big.png", np.zeros((rows * 2, cols * 2, 3)))
    with pytest.raises(LevelError, match=f"an image of {cols} × {rows} px"):
        load_level(image_level(inner, "big.png"))
    from liquidplay.level import terrain_source

    (inner / "huge.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"\0" * terrain_source.MAX_IMAGE_BYTES)
    with pytest.raises(LevelError, match="at most"):
        load_level(image_level(inner, "huge.png"))
    # A folder and a FIFO are not regular files; a missing file says so.
    (inner / "dir.png").mkdir()
    with pytest.raises(LevelError, match="a regular file"):
        load_level(image_level(inner, "dir.png"))
    if hasattr(os, "mkfifo"):
        os.mkfifo(inner / "pipe.png")
        with pytest.raises(LevelError, match="a regular file"):
            load_level(image_level(inner, "pipe.png"))
    with pytest.raises(LevelError, match="an existing file"):
        load_level(image_level(inner, "missing.png"))
    # Without a folder (a level given as text) an image cannot be read.
    with pytest.raises(LevelError, match="only with load_level"):
        parse_level(level({"image": {"file": "x.png", "legend": LEGEND}}))


def test_image_legend_must_be_hex_colours_of_materials(tmp_path):
    for legend, match in (({"red": "dirt"}, "#rrggbb"), ({"#000000": "lava"}, "a material"),
                          ({}, "colour → material")):
        with pytest.raises(LevelError, match=match):
            load_level(image_level(tmp_path, legend=legend))


@pytest.mark.skipif(not hasattr(os, "O_NOFOLLOW"), reason="needs O_NOFOLLOW")
def test_read_small_file_can_refuse_a_link_as_its_last_component(tmp_path):
    """What the image reader relies on (it reads the resolved, checked path that way): with
    follow_symlinks=False a link is refused, by default the same read follows it."""
    from liquidplay.files import read_small_file

    (tmp_path / "real.png").write_bytes(b"\x89PNG\r\n\x1a\n")
    os.symlink(tmp_path / "real.png", tmp_path / "link.png")
    assert read_small_file(tmp_path / "link.png", 100) == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(OSError):
        read_small_file(tmp_path / "link.png", 100, follow_symlinks=False)
    assert read_small_file(tmp_path / "real.png", 100, follow_symlinks=False) == b"\x89PNG\r\n\x1a\n"
