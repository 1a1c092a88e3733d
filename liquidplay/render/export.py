"""Frames out of pygame: PNG screenshots and animated GIFs.

pygame's ``image.save`` writes PNG (and other formats) but not GIF — given a ``.gif`` name it
silently writes TGA data — so GIFs go through Pillow, imported lazily so that only GIF export
needs the ``gif`` extra (``pip install liquidplay[gif]``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import pygame

__all__ = ["save_png", "surface_rgb_bytes", "GifWriter"]


def save_png(surface: pygame.Surface, path: str | Path) -> Path:
    """Save ``surface`` as a PNG file at ``path`` (must end in ``.png``); returns the path."""
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise ValueError(f"save_png writes PNG files; {path.name!r} does not end in .png")
    path.parent.mkdir(parents=True, exist_ok=True)
    pygame.image.save(surface, str(path))
    return path


def surface_rgb_bytes(surface: pygame.Surface) -> bytes:
    """The pixels of ``surface`` as packed RGB bytes, row by row (top row first)."""
    # pygame-ce and pygame ≥ 2.1.3 call it tobytes; older pygame only has tostring.
    to_bytes = getattr(pygame.image, "tobytes", None) or pygame.image.tostring
    return to_bytes(surface, "RGB")


def _pillow():
    try:
        from PIL import Image
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(
            "writing GIFs needs Pillow: install the 'gif' extra, "
            "e.g. pip install 'liquidplay[gif]'") from exc
    return Image


class GifWriter:
    """Collects frames and writes them as one looping animated GIF.

    ``fps`` is the playback rate in frames per second (GIF delays are whole hundredths of a
    second, so 50 fps is the fastest that plays reliably). Use as a context manager or call
    :meth:`close`. Frames are quantised to a 256-colour adaptive palette per frame.

    >>> # with GifWriter("run.gif", fps=30) as gif:
    >>> #     gif.add(screen)
    """

    def __init__(self, path: str | Path, fps: float = 30.0, shared_palette: bool = False,
                 palette_sources: Sequence[pygame.Surface] = ()) -> None:
        """``shared_palette``: quantise every frame to one 255-colour palette made from the first
        frame (and the ``palette_sources`` surfaces, for colours that appear only later) and write
        unchanged pixels as transparent — a scene with a still background (a textured terrain)
        shrinks many times over."""
        self.path = Path(path)
        if self.path.suffix.lower() != ".gif":
            raise ValueError(f"GifWriter writes GIF files; {self.path.name!r} does not end in .gif")
        if not fps > 0:
            raise ValueError(f"fps must be positive, got {fps!r}")
        self.fps = float(fps)
        self._image = _pillow()  # fail at construction, not after a long render
        self._frames: list = []
        self._size: tuple[int, int] | None = None
        self._palette = None
        self.shared_palette = bool(shared_palette)
        self._sources = [self._image.frombytes("RGB", src.get_size(), surface_rgb_bytes(src))
                         for src in palette_sources]
        self.closed = False

    def add(self, surface: pygame.Surface) -> None:
        """Append a copy of ``surface`` as the next frame (all frames must share one size)."""
        if self.closed:
            raise ValueError("GifWriter is closed")
        size = surface.get_size()
        if self._size is None:
            self._size = size
        elif size != self._size:
            raise ValueError(f"frame size {size} differs from the first frame's {self._size}")
        rgb = self._image.frombytes("RGB", size, surface_rgb_bytes(surface))
        # Quantise now: a palette image is 1 byte per pixel, a third of the RGB memory.
        if self.shared_palette:
            if self._palette is None:
                sample = rgb
                if self._sources:
                    # Stack the sources under the frame: one image whose colours span them all.
                    h = size[1] + sum(src.height for src in self._sources)
                    w = max([size[0]] + [src.width for src in self._sources])
                    sample = self._image.new("RGB", (w, h))
                    sample.paste(rgb, (0, 0))
                    y = size[1]
                    for src in self._sources:
                        sample.paste(src, (0, y))
                        y += src.height
                # 255 colours: one palette index stays free for "unchanged" (transparent).
                self._palette = sample.quantize(colors=255, method=self._image.Quantize.MEDIANCUT,
                                                dither=self._image.Dither.NONE)
                self._sources = []
            self._frames.append(rgb.quantize(palette=self._palette, dither=self._image.Dither.NONE))
            return
        self._frames.append(rgb.quantize(colors=256, method=self._image.Quantize.MEDIANCUT,
                                         dither=self._image.Dither.NONE))

    def __len__(self) -> int:
        return len(self._frames)

    def close(self) -> Path:
        """Write the GIF (at least one frame is required) and return its path."""
        if self.closed:
            return self.path
        if not self._frames:
            raise ValueError("GifWriter has no frames to write")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        first, rest = self._frames[0], self._frames[1:]
        first.save(self.path, format="GIF", save_all=True, append_images=rest,
                   duration=int(round(1000.0 / self.fps)), loop=0,
                   optimize=self.shared_palette, disposal=1)
        self.closed = True
        self._frames = []
        return self.path

    def __enter__(self) -> "GifWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        # Do not write a half-finished GIF over a good one when rendering failed.
        if exc_type is None:
            self.close()
