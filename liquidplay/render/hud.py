"""Heads-up display: the goal's fill bar, collected ducks, elapsed time and a status line.

Translucent, and placed in corners clear of the level's tappable elements (a spout at the top
left stays visible and tappable).

Text uses pygame's default font (``pygame.font.Font(None, size)``, bundled with pygame and
pygame-ce), so it works headless. Everything is laid out in screen pixels, scaled with the
surface height so the HUD stays readable in a resized window.
"""

from __future__ import annotations

import pygame

from liquidplay.render.sprites import load_sprite

__all__ = ["draw_hud", "font"]

_FONTS: dict[int, pygame.font.Font] = {}


def font(size: int) -> pygame.font.Font:
    """The default font at ``size`` pixels, initialising ``pygame.font`` if needed."""
    if not pygame.font.get_init():
        pygame.font.init()
    f = _FONTS.get(size)
    if f is None:
        f = _FONTS[size] = pygame.font.Font(None, size)
    return f


def _text(surface, text, pos, size, color=(255, 255, 255), anchor="topleft"):
    f = font(size)
    shadow = f.render(text, True, (20, 24, 30))
    img = f.render(text, True, color)
    rect = img.get_rect(**{anchor: pos})
    surface.blit(shadow, rect.move(1, 1))
    surface.blit(img, rect)
    return rect


HUD_ALPHA = 200
"""Opacity of the HUD, 0–255: translucent, so a level's corner under it stays visible."""


def _free_spot(candidates: list[pygame.Rect], avoid) -> pygame.Rect:
    """The first candidate that overlaps none of ``avoid``, else the one overlapping least."""
    def overlap(r: pygame.Rect) -> int:
        return sum(r.clip(a).w * r.clip(a).h for a in avoid)

    for r in candidates:
        if overlap(r) == 0:
            return r
    return min(candidates, key=overlap)


def draw_hud(surface: pygame.Surface, fill_fraction: float, ducks: int, total_ducks: int,
             time_s: float, status_text: str | None = None, avoid=()) -> None:
    """Draw the HUD, translucent (``HUD_ALPHA``), in corners of ``surface`` clear of ``avoid``.

    ``fill_fraction`` is the goal's fill, 0–1 (clipped); ``ducks`` of ``total_ducks`` have been
    collected; ``time_s`` is the level time in seconds; ``status_text`` (optional) is centred
    in large type, e.g. "Paused" or "Level complete!". ``avoid``: screen rectangles the HUD must
    not cover (the level's tappable elements): the goal bar and ducks go top left, else bottom
    left, else top or bottom middle; the time top right, else bottom right.
    """
    sw, sh = surface.get_size()
    u = max(0.6, sh / 640.0)  # layout unit: 1 at 640 px tall
    pad = int(10 * u)
    frac = min(1.0, max(0.0, float(fill_fraction)))
    avoid = [pygame.Rect(a) for a in avoid]
    layer = pygame.Surface((sw, sh), pygame.SRCALPHA)

    # Where the left group (bar and ducks) and the time go.
    bw, bh = int(200 * u), int(22 * u)
    icon = int(28 * u)
    group_w = bw + pad * 2 + int(total_ducks) * (icon + 4)
    group_h = max(bh, icon)
    group = _free_spot([pygame.Rect(pad, pad, group_w, group_h),
                        pygame.Rect(pad, sh - pad - group_h, group_w, group_h),
                        pygame.Rect((sw - group_w) // 2, pad, group_w, group_h),
                        pygame.Rect((sw - group_w) // 2, sh - pad - group_h, group_w, group_h)], avoid)
    t = max(0.0, float(time_s))
    clock = f"{int(t // 60)}:{t % 60:04.1f}"
    cw, ch = font(int(26 * u)).size(clock)
    clock_rect = _free_spot([pygame.Rect(sw - pad - cw, pad, cw, ch),
                             pygame.Rect(sw - pad - cw, sh - pad - ch, cw, ch)], avoid + [group])

    # Goal bar: a rounded frame, blue fill, and the percentage on it.
    frame = pygame.Rect(group.x, group.y, bw, bh)
    pygame.draw.rect(layer, (25, 30, 40), frame.inflate(4, 4), border_radius=bh // 2)
    pygame.draw.rect(layer, (70, 80, 95), frame, border_radius=bh // 2)
    if frac > 0:
        fill = pygame.Rect(frame.x, frame.y, max(bh, int(bw * frac)), bh)
        pygame.draw.rect(layer, (50, 140, 235), fill, border_radius=bh // 2)
        pygame.draw.rect(layer, (150, 205, 255),
                         pygame.Rect(fill.x + bh // 3, fill.y + 3, fill.w - 2 * (bh // 3), 3),
                         border_radius=2)
    _text(layer, f"{int(round(frac * 100))}%", frame.center, int(20 * u), anchor="center")

    # Duck icons: filled for each collected duck.
    x = frame.right + pad * 2
    for i in range(int(total_ducks)):
        img = load_sprite("duck_filled" if i < ducks else "duck_empty")
        img = pygame.transform.smoothscale(img, (icon, icon))
        if i >= ducks:
            img = img.copy()
            img.set_alpha(130)
        layer.blit(img, (x + i * (icon + 4), group.y - int(3 * u)))

    # Time as m:ss.t.
    _text(layer, clock, clock_rect.topleft, int(26 * u))
    layer.set_alpha(HUD_ALPHA)
    surface.blit(layer, (0, 0))

    if status_text:
        _text(surface, status_text, (sw // 2, sh // 2), int(56 * u), (255, 240, 170),
              anchor="center")
