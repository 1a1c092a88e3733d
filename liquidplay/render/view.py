"""The world → screen transform: the only place where Space units become screen pixels.

World coordinates are pymunk Space units with y growing downward, exactly like screen pixels, so
the transform is a uniform scale plus an offset (no flip). The world rectangle
``[0, w] × [0, h]`` is fitted into the screen with its aspect ratio kept (letterboxed: equal
bars on the two sides that are too long).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["View"]


@dataclass(frozen=True)
class View:
    """A letterboxed uniform-scale mapping from world (Space units) to screen (pixels).

    >>> v = View(world_size=(100.0, 50.0), screen_size=(400, 400))
    >>> v.scale, v.offset
    (4.0, (0.0, 100.0))
    >>> v.to_screen([[50.0, 25.0]]).tolist()
    [[200, 200]]
    """

    world_size: tuple[float, float] = (960.0, 640.0)
    """Width and height of the drawn world rectangle, Space units (> 0)."""
    screen_size: tuple[int, int] = (960, 640)
    """Width and height of the target surface, pixels (> 0)."""
    margin: int = 0
    """Pixels kept free on every side of the screen before fitting the world, px (>= 0)."""
    scale: float = field(init=False)
    """Screen pixels per Space unit (derived, > 0)."""
    offset: tuple[float, float] = field(init=False)
    """Screen position of the world origin, pixels (derived)."""

    def __post_init__(self) -> None:
        w, h = (float(v) for v in self.world_size)
        sw, sh = (int(v) for v in self.screen_size)
        if w <= 0 or h <= 0:
            raise ValueError(f"world_size must be positive, got {self.world_size!r}")
        if sw <= 0 or sh <= 0:
            raise ValueError(f"screen_size must be positive, got {self.screen_size!r}")
        if self.margin < 0 or 2 * self.margin >= min(sw, sh):
            raise ValueError(f"margin {self.margin!r} leaves no room on a {sw}x{sh} screen")
        avail_w, avail_h = sw - 2 * self.margin, sh - 2 * self.margin
        scale = min(avail_w / w, avail_h / h)
        # Centre the world in the free space: the two letterbox bars are equal.
        ox = self.margin + (avail_w - w * scale) / 2.0
        oy = self.margin + (avail_h - h * scale) / 2.0
        object.__setattr__(self, "world_size", (w, h))
        object.__setattr__(self, "screen_size", (sw, sh))
        object.__setattr__(self, "scale", scale)
        object.__setattr__(self, "offset", (ox, oy))

    def to_screen_float(self, points) -> np.ndarray:
        """World points ``(n, 2)`` (or one ``(2,)``) in Space units → screen pixels, float64."""
        p = np.asarray(points, dtype=np.float64)
        return p * self.scale + np.asarray(self.offset)

    def to_screen(self, points) -> np.ndarray:
        """World points ``(n, 2)`` (or one ``(2,)``) in Space units → screen pixels, rounded int64."""
        return np.rint(self.to_screen_float(points)).astype(np.int64)

    def to_world(self, points) -> np.ndarray:
        """Screen points ``(n, 2)`` (or one ``(2,)``) in pixels → world, Space units, float64."""
        p = np.asarray(points, dtype=np.float64)
        return (p - np.asarray(self.offset)) / self.scale

    def length_to_screen(self, length: float) -> float:
        """A world length in Space units → screen pixels."""
        return float(length) * self.scale

    def world_rect(self) -> tuple[int, int, int, int]:
        """The screen rectangle ``(x, y, width, height)`` in pixels covered by the world."""
        x0, y0 = self.offset
        w, h = self.world_size
        x, y = int(round(x0)), int(round(y0))
        return (x, y, int(round(x0 + w * self.scale)) - x, int(round(y0 + h * self.scale)) - y)

    def resized(self, screen_size: tuple[int, int]) -> "View":
        """The same world fitted to a new screen size (for a resized window)."""
        return View(world_size=self.world_size, screen_size=screen_size, margin=self.margin)
