"""Heads-up display: the goal's fill bar, collected ducks, elapsed time and a status line.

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


def draw_hud(surface: pygame.Surface, fill_fraction: float, ducks: int, total_ducks: int,
             time_s: float, status_text: str | None = None) -> None:
    """Draw the HUD along the top edge of ``surface``.

    ``fill_fraction`` is the goal's fill, 0–1 (clipped); ``ducks`` of ``total_ducks`` have been
    collected; ``time_s`` is the level time in seconds; ``status_text`` (optional) is centred
    in large type, e.g. "Paused" or "Level complete!".
    """
    sw, sh = surface.get_size()
    u = max(0.6, sh / 640.0)  # layout unit: 1 at 640 px tall
    pad = int(10 * u)
    frac = min(1.0, max(0.0, float(fill_fraction)))

    # Goal bar: a rounded frame, blue fill, and the percentage on it.
    bw, bh = int(200 * u), int(22 * u)
    frame = pygame.Rect(pad, pad, bw, bh)
    pygame.draw.rect(surface, (25, 30, 40), frame.inflate(4, 4), border_radius=bh // 2)
    pygame.draw.rect(surface, (70, 80, 95), frame, border_radius=bh // 2)
    if frac > 0:
        fill = pygame.Rect(frame.x, frame.y, max(bh, int(bw * frac)), bh)
        pygame.draw.rect(surface, (50, 140, 235), fill, border_radius=bh // 2)
        pygame.draw.rect(surface, (150, 205, 255),
                         pygame.Rect(fill.x + bh // 3, fill.y + 3, fill.w - 2 * (bh // 3), 3),
                         border_radius=2)
    _text(surface, f"{int(round(frac * 100))}%", frame.center, int(20 * u), anchor="center")

    # Duck icons: filled for each collected duck.
    icon = int(28 * u)
    x = frame.right + pad * 2
    for i in range(int(total_ducks)):
        img = load_sprite("duck_filled" if i < ducks else "duck_empty")
        img = pygame.transform.smoothscale(img, (icon, icon))
        if i >= ducks:
            img = img.copy()
            img.set_alpha(130)
        surface.blit(img, (x + i * (icon + 4), pad - int(3 * u)))

    # Time, top right, as m:ss.t.
    t = max(0.0, float(time_s))
    _text(surface, f"{int(t // 60)}:{t % 60:04.1f}", (sw - pad, pad), int(26 * u),
          anchor="topright")

    if status_text:
        _text(surface, status_text, (sw // 2, sh // 2), int(56 * u), (255, 240, 170),
              anchor="center")
