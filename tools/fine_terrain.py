"""Convert a level's coarse ``rows`` terrain into a fine PNG ``image`` terrain with rounded corners.

Each material's cells are upsampled to the fine cell size, blurred with a disc-shaped kernel of
``--round`` px and every fine cell takes the material with the largest blurred share: straight
walls stay where they were, corners become arcs of about that radius. The PNG is written beside
the level (one pixel per cell) and the level's ``terrain`` is replaced by ``{"cell_size": …,
"image": {"file": …, "legend": …}}``; everything else in the file is kept.

Usage: ``python tools/fine_terrain.py levels/01_first_dig.json [--cell 2] [--round 8]``
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from PIL import Image

from liquidplay.editor.jsonfmt import format_level
from liquidplay.level import load_level
from liquidplay.level.elements import MATERIALS

IMAGE_LEGEND = {
    "#000000": "empty", "#8a5a34": "dirt", "#7a7c82": "rock",
    "#40963e": "algae", "#e2541e": "hot", "#a8d8f0": "cold",
}
"""The colours the shipped levels' terrain images use (index = material code)."""

_COLOR_OF = {m: int(c[1:], 16) for c, m in IMAGE_LEGEND.items()}


def _disc_blur(mask: np.ndarray, radius: int) -> np.ndarray:
    """Sum of ``mask`` over a disc of ``radius`` cells around every cell (edges padded by copy)."""
    pad = np.pad(mask.astype(np.float32), radius, mode="edge")
    out = np.zeros(mask.shape, np.float32)
    h, w = mask.shape
    for dy in range(-radius, radius + 1):
        for dx in range(-radius, radius + 1):
            if dx * dx + dy * dy <= radius * radius:
                out += pad[radius + dy:radius + dy + h, radius + dx:radius + dx + w]
    return out


def fine_grid(coarse: np.ndarray, factor: int, round_cells: int) -> np.ndarray:
    """The coarse material grid upsampled ``factor``× with corners rounded over ``round_cells``."""
    up = np.repeat(np.repeat(coarse, factor, axis=0), factor, axis=1)
    if round_cells <= 0:
        return up
    shares = np.stack([_disc_blur(up == m, round_cells) for m in range(len(MATERIALS))])
    # Ties keep the upsampled material: a small bias towards the original cell.
    shares[up, np.arange(up.shape[0])[:, None], np.arange(up.shape[1])[None, :]] += 0.5
    return shares.argmax(axis=0).astype(np.uint8)


def write_image(grid: np.ndarray, path: Path) -> None:
    """Save the grid as an RGB PNG in :data:`IMAGE_LEGEND` colours."""
    lut = np.array([[(_COLOR_OF[m] >> s) & 255 for s in (16, 8, 0)] for m in MATERIALS], np.uint8)
    Image.fromarray(lut[grid], "RGB").save(path, optimize=True)


def convert(level_path: Path, cell: float, round_px: float) -> Path:
    """Rewrite ``level_path`` to a fine image terrain; returns the PNG's path."""
    level = load_level(level_path)
    coarse = level.terrain.grid()
    factor = level.terrain.cell_size / cell
    if not float(factor).is_integer():
        raise SystemExit(f"{level_path}: cell size {level.terrain.cell_size} is not a multiple of {cell}")
    grid = fine_grid(coarse, int(factor), int(round(round_px / cell)))
    png = level_path.with_suffix(".png")
    write_image(grid, png)
    data = json.loads(level_path.read_text(encoding="utf-8"))
    data["terrain"] = {"cell_size": int(cell) if float(cell).is_integer() else cell, "image": {"file": png.name, "legend": IMAGE_LEGEND}}
    level_path.write_text(format_level(data), encoding="utf-8")
    load_level(level_path)  # the rewritten level must still load
    return png


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("levels", nargs="+", type=Path)
    ap.add_argument("--cell", type=float, default=2.0, help="fine cell size in px")
    ap.add_argument("--round", type=float, default=8.0, help="corner rounding radius in px")
    args = ap.parse_args()
    for p in args.levels:
        print(convert(p, args.cell, args.round))


if __name__ == "__main__":
    main()
