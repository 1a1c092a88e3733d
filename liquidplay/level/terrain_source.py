"""Terrain sources beside ASCII rows: painted ``shapes`` and a PNG ``image`` mask.

A level's terrain grid is composed at load in a fixed order:

1. the base: ``rows`` of characters, or an ``image`` (one PNG pixel per cell, colour → material
   through the image's legend), or an all-empty grid when neither is given;
2. ``shapes`` painted on top in list order. A shape is a filled primitive with a material (``box``,
   ``circle``, ``polygon`` — convex or concave, even-odd fill — or ``polyline`` with a ``width``,
   a capsule when it has two points); ``"empty"`` erases. A cell takes the shape's material when
   the cell's centre lies inside the primitive, the same rule :meth:`Terrain.dig` uses.

The image is untrusted input: its path is relative to the level file and may not leave the level's
folder (no absolute path, no ``..``, no symlink pointing out), the file is size-capped before it is
read, must be a PNG whose header declares exactly the grid's size, and every pixel colour must be in
the legend. Each failure is a :class:`LevelError` naming the JSON path and the value.
"""

from __future__ import annotations

import io
import math
import os
import re
import stat
from pathlib import Path
from typing import Any, Sequence, Tuple

import numpy as np

from liquidplay.files import FileRefused, read_small_file
from liquidplay.level.elements import DEFAULT_LEGEND, MATERIAL_CODE, MATERIALS, TerrainDef, TerrainShapeDef
from liquidplay.level.reader import key_path
from liquidplay.level.safe_json import MAX_GRID_CELLS, Note
from liquidplay.ranges import range_of
from liquidplay.terrain import capsules_dist2

__all__ = ["parse_terrain", "paint_shapes", "shape_mask", "safe_level_path", "MAX_SHAPES",
           "MAX_SHAPE_POINTS", "MAX_TOTAL_POINTS", "MAX_IMAGE_BYTES", "SHAPE_KINDS"]

MAX_SHAPES = 4096
"""Most terrain shapes in one level."""
MAX_SHAPE_POINTS = 1024
"""Most vertices of one polygon or points of one polyline."""
MAX_TOTAL_POINTS = 65_536
"""Most vertices and points of all shapes together (bounds the painting work)."""
MAX_IMAGE_BYTES = 4 * 1024 * 1024
"""Largest terrain image file, in bytes, checked before reading."""
SHAPE_KINDS = ("box", "circle", "polygon", "polyline")
"""The primitive a shape object names by its key."""

_COLOR_RE = re.compile(r"#[0-9a-fA-F]{6}\Z")


# --------------------------------------------------------------------------------------------
# Painting (pure numpy on the grid; used at load and by the editor)
# --------------------------------------------------------------------------------------------


def _window(shape: TerrainShapeDef, cell: float, n_rows: int, n_cols: int):
    """Cells ``[r0:r1, c0:c1]`` whose centres can lie inside the shape, and those centres (px)."""
    pts = np.asarray(shape.points, dtype=np.float64).reshape(-1, 2)
    grow = shape.size if shape.kind == "circle" else 0.5 * shape.size if shape.kind == "polyline" else 0.0
    x0, y0 = pts.min(axis=0) - grow
    x1, y1 = pts.max(axis=0) + grow
    c0 = max(int(math.floor(x0 / cell - 0.5)), 0)
    c1 = min(int(math.ceil(x1 / cell + 0.5)), n_cols)
    r0 = max(int(math.floor(y0 / cell - 0.5)), 0)
    r1 = min(int(math.ceil(y1 / cell + 0.5)), n_rows)
    cx = (np.arange(c0, max(c1, c0)) + 0.5) * cell
    cy = (np.arange(r0, max(r1, r0)) + 0.5) * cell
    return r0, r1, c0, c1, cx, cy


def _polygon_mask(vertices: np.ndarray, cx: np.ndarray, cy: np.ndarray) -> np.ndarray:
    """Even-odd inside test of every (cy[i], cx[j]) against a closed polygon, one scanline at a time."""
    a = vertices
    b = np.roll(vertices, -1, axis=0)
    out = np.zeros((cy.size, cx.size), dtype=bool)
    for i, y in enumerate(cy):
        # Half-open rule: an edge counts when y lies in [min y, max y), so a vertex is crossed once.
        crosses = (a[:, 1] <= y) != (b[:, 1] <= y)
        if not crosses.any():
            continue
        ea, eb = a[crosses], b[crosses]
        xs = np.sort(ea[:, 0] + (y - ea[:, 1]) * (eb[:, 0] - ea[:, 0]) / (eb[:, 1] - ea[:, 1]))
        out[i] = (np.searchsorted(xs, cx, side="right") % 2) == 1
    return out


def shape_mask(shape: TerrainShapeDef, cell: float, n_rows: int, n_cols: int):
    """``(r0, c0, mask)``: the cells whose centre lies inside ``shape``, as a window of the grid."""
    r0, r1, c0, c1, cx, cy = _window(shape, cell, n_rows, n_cols)
    if r1 <= r0 or c1 <= c0:
        return r0, c0, np.zeros((0, 0), dtype=bool)
    if shape.kind == "box":
        (x0, y0), (x1, y1) = shape.points
        mask = ((cy >= y0) & (cy < y1))[:, None] & ((cx >= x0) & (cx < x1))[None, :]
    elif shape.kind == "circle":
        (x, y), = shape.points
        mask = (cx[None, :] - x) ** 2 + (cy[:, None] - y) ** 2 <= shape.size ** 2
    elif shape.kind == "polygon":
        mask = _polygon_mask(np.asarray(shape.points, dtype=np.float64), cx, cy)
    else:
        half = 0.5 * shape.size
        mask = capsules_dist2(cx, cy, np.asarray(shape.points, dtype=np.float64)) <= half * half
    return r0, c0, mask


def paint_shapes(grid: np.ndarray, shapes: Sequence[TerrainShapeDef], cell: float) -> np.ndarray:
    """Paint ``shapes`` in order onto the uint8 ``grid`` (in place) and return it."""
    n_rows, n_cols = grid.shape
    for shape in shapes:
        r0, c0, mask = shape_mask(shape, cell, n_rows, n_cols)
        if mask.size:
            view = grid[r0:r0 + mask.shape[0], c0:c0 + mask.shape[1]]
            view[mask] = MATERIAL_CODE[shape.material]
    return grid


# --------------------------------------------------------------------------------------------
# Parsing
# --------------------------------------------------------------------------------------------


def parse_terrain(r, path: str, value: Any, world) -> TerrainDef:
    """Validate ``$.terrain`` (rows, image, shapes, legend) and return its :class:`TerrainDef`.

    ``r`` is the loader's reader (``obj``, ``number``, ``list``, ``point``, ``choice``, ``fail``
    and ``base_dir``), so errors carry the file and JSON path like every other section.
    """
    d = r.obj(path, value, ["cell_size"], ["rows", "legend", "image", "shapes"], "terrain")
    cell = r.setting(f"{path}.cell_size", d["cell_size"], range_of(TerrainDef, "cell_size"))
    w, h = world.size
    if not float(w / cell).is_integer():
        r.fail(f"{path}.cell_size", d["cell_size"], f"a cell size dividing the world width {w:g}")
    if not float(h / cell).is_integer():
        r.fail(f"{path}.cell_size", d["cell_size"], f"a cell size dividing the world height {h:g}")
    n_cols, n_rows = int(w / cell), int(h / cell)
    if n_cols * n_rows > MAX_GRID_CELLS:
        # Checked from the world size, before any row is read: the rows may be huge.
        where = "rows" if "rows" in d else "cell_size"
        r.fail(f"{path}.{where}", Note(f"<{n_cols} × {n_rows} cells>"), f"at most {MAX_GRID_CELLS} grid cells",
               f"the world {w:g} × {h:g} px at this cell size has {n_cols} × {n_rows} cells; use a larger cell_size")
    if not any(k in d for k in ("rows", "image", "shapes")):
        r.fail(f"{path}.rows", Note("<missing>"), "terrain 'rows', an 'image' or 'shapes'")
    if "rows" in d and "image" in d:
        r.fail(f"{path}.image", d["image"], "either 'rows' or 'image' as the base, not both")
    legend = _legend(r, path, d)
    rows: Tuple[str, ...] = ()
    if "rows" in d:
        rows = _rows(r, f"{path}.rows", d["rows"], legend, n_rows, n_cols, w, h, cell)
    image = None
    image_legend: Tuple[Tuple[str, str], ...] = ()
    image_cells = b""
    if "image" in d:
        image, image_legend, image_cells = _image(r, f"{path}.image", d["image"], n_rows, n_cols)
    shapes: Tuple[TerrainShapeDef, ...] = ()
    if "shapes" in d:
        shapes = _shapes(r, f"{path}.shapes", d["shapes"])
    return TerrainDef(cell, rows, tuple(sorted(legend.items())), shapes=shapes, image=image,
                      image_legend=image_legend, image_cells=image_cells, size=(n_rows, n_cols))




def _legend(r, path: str, d: dict) -> dict:
    legend = dict(DEFAULT_LEGEND)
    if "legend" in d:
        lp = f"{path}.legend"
        entries = d["legend"]
        if not isinstance(entries, dict):
            r.fail(lp, entries, "an object (legend): character → material")
        if len(entries) > 64:
            r.fail(lp, Note(f"<{len(entries)} entries>"), "at most 64 legend entries")
        for char, material in entries.items():
            kp = key_path(lp, char)
            if len(char) != 1 or not char.isprintable() or char in ' "\\':
                r.fail(kp, char, "a single printable character (not space, quote or backslash)")
            legend[char] = r.choice(kp, material, MATERIALS, "a material")
    return legend


def _rows(r, rp: str, rows_value: Any, legend: dict, n_rows: int, n_cols: int, w, h, cell) -> Tuple[str, ...]:
    # Cap before touching the rows: len() of a list is free, the rows may be huge.
    rows = r.list(rp, rows_value, "rows (strings)", 1, 4096)
    if len(rows) != n_rows:
        r.fail(rp, Note(f"<{len(rows)} rows>"), f"{n_rows:g} rows (world height {h:g} / cell_size {cell:g})",
               "rows × cell_size must equal the world size")
    known = set(legend)
    for i, row in enumerate(rows):
        ip = f"{rp}[{i}]"
        if not isinstance(row, str):
            r.fail(ip, row, "a string of terrain characters")
        if len(row) != n_cols:
            r.fail(ip, row, f"{n_cols} characters (world width {w:g} / cell_size {cell:g})",
                   f"row 0 sets the width; this row has {len(row)}")
        unknown = set(row) - known
        if unknown:
            char = min(unknown)
            r.fail(ip, row, f"characters from the legend ({''.join(sorted(known))})",
                   f"{char!r} at column {row.index(char)} is not in the legend")
    return tuple(rows)


def _shapes(r, sp: str, value: Any) -> Tuple[TerrainShapeDef, ...]:
    items = r.list(sp, value, "terrain shapes", 0, MAX_SHAPES)
    out = []
    total = 0
    for i, item in enumerate(items):
        ip = f"{sp}[{i}]"
        if not isinstance(item, dict):
            r.fail(ip, item, "a shape object with one of " + ", ".join(SHAPE_KINDS) + " and a material")
        kinds = [k for k in SHAPE_KINDS if k in item]
        if len(kinds) != 1:
            r.fail(ip, item, "exactly one of " + ", ".join(SHAPE_KINDS),
                   'e.g. {"circle": [400, 300], "radius": 40, "material": "rock"}')
        kind = kinds[0]
        optional = {"circle": ["radius"], "polyline": ["width"]}.get(kind, [])
        d = r.obj(ip, item, [kind, "material"] + optional, [], f"{kind} shape")
        material = r.choice(f"{ip}.material", d["material"], MATERIALS, "a material")
        kp = f"{ip}.{kind}"
        size = 0.0
        if kind == "box":
            points = _box_corners(r, kp, d["box"])
        elif kind == "circle":
            points = (r.point(kp, d["circle"]),)
            size = r.number(f"{ip}.radius", d["radius"], 0, 4096, lo_open=True, what="a radius in px")
        else:
            lo = 3 if kind == "polygon" else 1
            pts = r.list(kp, d[kind], "points [x, y]", lo, MAX_SHAPE_POINTS)
            points = tuple(r.point(f"{kp}[{j}]", p) for j, p in enumerate(pts))
            if kind == "polyline":
                size = r.number(f"{ip}.width", d["width"], 0, 2048, lo_open=True, what="a width in px")
            elif _area2(points) == 0.0:
                r.fail(kp, d[kind], "a polygon enclosing some area", "its vertices are collinear")
        total += len(points)
        if total > MAX_TOTAL_POINTS:
            r.fail(kp, Note(f"<{total} points so far>"), f"at most {MAX_TOTAL_POINTS} shape points in all")
        out.append(TerrainShapeDef(kind, material, points, size))
    return tuple(out)


def _box_corners(r, path: str, value: Any):
    x0, y0, x1, y1 = r.box(path, value)
    return ((x0, y0), (x1, y1))


def _area2(points) -> float:
    p = np.asarray(points, dtype=np.float64)
    q = np.roll(p, -1, axis=0)
    return float(abs(np.sum(p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1])))


# --------------------------------------------------------------------------------------------
# The PNG mask
# --------------------------------------------------------------------------------------------


def _image(r, ip: str, value: Any, n_rows: int, n_cols: int):
    d = r.obj(ip, value, ["file", "legend"], [], "terrain image")
    name = d["file"]
    fp = f"{ip}.file"
    lp = f"{ip}.legend"
    entries = d["legend"]
    if not isinstance(entries, dict) or not entries:
        r.fail(lp, entries, 'an object colour → material, e.g. {"#000000": "empty", "#8a5a34": "dirt"}')
    if len(entries) > 64:
        r.fail(lp, Note(f"<{len(entries)} entries>"), "at most 64 legend entries")
    colors = {}
    for color, material in entries.items():
        kp = key_path(lp, color)
        if not _COLOR_RE.match(color):
            r.fail(kp, color, "a colour written #rrggbb (hex)")
        key = int(color[1:], 16)
        if key in colors:
            r.fail(kp, color, "each colour once", "colours are compared case-insensitively")
        colors[key] = MATERIAL_CODE[r.choice(kp, material, MATERIALS, "a material")]
    target = safe_level_path(r, fp, name)
    rgb = _read_png(r, fp, name, target, n_rows, n_cols)
    packed = (rgb[..., 0].astype(np.uint32) << 16) | (rgb[..., 1].astype(np.uint32) << 8) | rgb[..., 2]
    keys = np.array(sorted(colors), dtype=np.uint32)
    codes = np.array([colors[int(k)] for k in keys], dtype=np.uint8)
    pos = np.clip(np.searchsorted(keys, packed), 0, len(keys) - 1)
    known = keys[pos] == packed
    if not known.all():
        row, col = (int(v) for v in np.argwhere(~known)[0])
        r.fail(fp, name, "pixels whose colours are all in the legend",
               f"pixel (x {col}, y {row}) is #{int(packed[row, col]):06x}, which the legend does not name")
    cells = codes[pos]
    legend = tuple(sorted((f"#{int(k):06x}", MATERIALS[int(c)]) for k, c in zip(keys, codes)))
    return name, legend, cells.tobytes()


def safe_level_path(r, path: str, name: Any) -> Path:
    """The file ``name`` beside the level, refusing paths that leave the level's folder.

    Absolute paths, ``..`` components and symlinks resolving outside the folder are errors, and so
    is anything that is not a regular file (a FIFO or a device would block or never end).
    """
    if not isinstance(name, str) or not name or len(name) > 255 or "\x00" in name:
        r.fail(path, name, "a file name beside the level, e.g. \"01_first_dig.png\"")
    if r.base_dir is None:
        r.fail(path, name, "terrain rows or shapes", "an image works only with load_level(path)")
    if os.path.isabs(name) or name.startswith(("/", "\\")) or re.match(r"[A-Za-z]:", name):
        r.fail(path, name, "a path relative to the level's folder", "no absolute paths")
    if ".." in re.split(r"[\\/]", name):
        r.fail(path, name, "a path inside the level's folder", "no '..' components")
    base = Path(r.base_dir).resolve()
    target = (base / name).resolve()
    if target != base and base not in target.parents:
        r.fail(path, name, "a path inside the level's folder", "it is a symlink that points outside the folder")
    try:
        st = os.stat(target)
    except OSError:
        r.fail(path, name, "an existing file beside the level")
    if not stat.S_ISREG(st.st_mode):
        r.fail(path, name, "a regular file", "not a directory, FIFO or device")
    if st.st_size > MAX_IMAGE_BYTES:
        r.fail(path, Note(f"<{st.st_size} bytes>"), f"an image of at most {MAX_IMAGE_BYTES} bytes")
    return target


def _read_png(r, fp: str, name: str, target: Path, n_rows: int, n_cols: int) -> np.ndarray:
    """The image's pixels as uint8 ``(rows, cols, 3)``; pixels with alpha < 128 read as black."""
    try:
        # The path is resolved and checked (safe_level_path): no link may replace it since.
        raw = read_small_file(target, MAX_IMAGE_BYTES, follow_symlinks=False)
    except FileRefused as exc:
        if "regular" in exc.reason:
            r.fail(fp, name, "a regular file", exc.reason)
        r.fail(fp, Note(f"<{exc.reason}>"), f"an image of at most {MAX_IMAGE_BYTES} bytes")
    except OSError as exc:
        r.fail(fp, name, "a readable file", exc.strerror or str(exc))
    if not raw.startswith(b"\x89PNG\r\n\x1a\n"):
        r.fail(fp, name, "a PNG file", "the file does not start with the PNG signature")
    if len(raw) < 24 or raw[12:16] != b"IHDR":
        r.fail(fp, name, "a PNG file", "no IHDR header")
    # Read the declared size from the header before decoding: a small file can declare a huge image.
    width = int.from_bytes(raw[16:20], "big")
    height = int.from_bytes(raw[20:24], "big")
    if (width, height) != (n_cols, n_rows):
        r.fail(fp, Note(f"<{width} × {height} px>"), f"an image of {n_cols} × {n_rows} px",
               "one pixel per terrain cell: world size / cell_size")
    try:
        from PIL import Image
    except ImportError:
        r.fail(fp, name, "Pillow installed to read terrain images", "pip install Pillow")
    try:
        with Image.open(io.BytesIO(raw), formats=["PNG"]) as im:
            im.load()
            rgba = np.asarray(im.convert("RGBA"), dtype=np.uint8)
    except Exception as exc:  # Pillow raises many types for broken files; all mean "not a PNG we read"
        r.fail(fp, name, "a readable PNG file", f"{type(exc).__name__}: {str(exc)[:80]}")
    if rgba.shape[:2] != (n_rows, n_cols):
        r.fail(fp, Note(f"<{rgba.shape[1]} × {rgba.shape[0]} px>"), f"an image of {n_cols} × {n_rows} px")
    rgb = rgba[..., :3].copy()
    rgb[rgba[..., 3] < 128] = 0
    return rgb
