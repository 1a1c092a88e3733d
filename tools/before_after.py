"""Compose a before/after picture: two renders side by side, each with a 2× crop below.

Usage: ``python tools/before_after.py BEFORE.png AFTER.png OUT.png [x0 y0 x1 y1]`` (crop box in
the renders' pixels; default the first dig of level 1).
"""

from __future__ import annotations

import sys

from PIL import Image, ImageDraw


def compose(before: str, after: str, out: str, box=(130, 150, 330, 300)) -> None:
    a, b = Image.open(before).convert("RGB"), Image.open(after).convert("RGB")
    w, h = a.size
    half = (w // 2, h // 2)
    cw, ch = box[2] - box[0], box[3] - box[1]
    zoom = (min(half[0], 2 * cw), min(half[1], 2 * ch))
    sheet = Image.new("RGB", (2 * half[0] + 12, half[1] + zoom[1] + 48), (24, 26, 32))
    draw = ImageDraw.Draw(sheet)
    for k, (img, label) in enumerate(((a, "before: 20 px cells"), (b, "after: 2 px cells, smooth outline"))):
        x = k * (half[0] + 12)
        sheet.paste(img.resize(half, Image.LANCZOS), (x, 22))
        sheet.paste(img.crop(box).resize(zoom, Image.NEAREST), (x, half[1] + 44))
        draw.text((x + 4, 4), label, fill=(235, 235, 235))
        draw.text((x + 4, half[1] + 26), "2x crop", fill=(200, 200, 200))
    sheet.save(out, optimize=True)


if __name__ == "__main__":
    args = sys.argv[1:]
    compose(args[0], args[1], args[2], tuple(int(v) for v in args[3:7]) if len(args) >= 7 else (130, 150, 330, 300))
