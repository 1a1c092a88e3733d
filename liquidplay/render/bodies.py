"""pymunk shapes drawn filled with outlines: circles, thick segments and polygons.

The number of bodies is small (tens), so this walks ``space.shapes`` in Python; the per-shape
work is one or two pygame primitive calls. Colours come from ``shape.color`` (an RGB or RGBA
tuple a user may set, as pymunk's own debug drawing does) or from the body type.
"""

from __future__ import annotations

import math

import numpy as np
import pygame
import pymunk

from liquidplay.render.view import View

__all__ = ["BODY_COLORS", "shape_color", "draw_shape", "draw_space"]

BODY_COLORS = {
    pymunk.Body.DYNAMIC: (214, 156, 72),    # warm wood
    pymunk.Body.KINEMATIC: (110, 150, 190),  # steel blue
    pymunk.Body.STATIC: (95, 95, 100),       # dark grey
}
"""Fill colour per pymunk body type (RGB) when a shape has no ``color`` of its own."""


def _darker(c, f=0.55):
    return tuple(int(v * f) for v in c[:3])


def shape_color(shape: pymunk.Shape) -> tuple[int, int, int]:
    """The fill colour of a shape: its ``color`` attribute if set, else by body type."""
    c = getattr(shape, "color", None)
    if c is not None:
        return tuple(int(v) for v in c[:3])
    body = shape.body
    return BODY_COLORS.get(body.body_type if body is not None else pymunk.Body.STATIC,
                           BODY_COLORS[pymunk.Body.STATIC])


def draw_shape(surface: pygame.Surface, view: View, shape: pymunk.Shape,
               color: tuple[int, int, int] | None = None, outline: int = 2) -> None:
    """Draw one shape where it is in the world; ``outline`` width in pixels (0 for none)."""
    fill = shape_color(shape) if color is None else tuple(color)
    edge = _darker(fill)
    body = shape.body
    if isinstance(shape, pymunk.Circle):
        centre = body.local_to_world(shape.offset)
        c = view.to_screen(tuple(centre))
        r = max(1, int(round(view.length_to_screen(shape.radius))))
        pygame.draw.circle(surface, fill, (int(c[0]), int(c[1])), r)
        if outline:
            pygame.draw.circle(surface, edge, (int(c[0]), int(c[1])), r, outline)
        # A spoke shows the rotation.
        tip = centre + pymunk.Vec2d(shape.radius, 0).rotated(body.angle)
        t = view.to_screen(tuple(tip))
        pygame.draw.line(surface, edge, (int(c[0]), int(c[1])), (int(t[0]), int(t[1])),
                         max(1, outline))
    elif isinstance(shape, pymunk.Segment):
        a = np.array(tuple(body.local_to_world(shape.a)))
        b = np.array(tuple(body.local_to_world(shape.b)))
        r = max(0.5, view.length_to_screen(shape.radius))
        pa, pb = view.to_screen_float(a), view.to_screen_float(b)
        d = pb - pa
        length = math.hypot(d[0], d[1])
        if length > 1e-9:
            nrm = np.array([-d[1], d[0]]) / length * r
            quad = np.rint([pa + nrm, pb + nrm, pb - nrm, pa - nrm]).astype(int).tolist()
            pygame.draw.polygon(surface, fill, quad)
        for p in (pa, pb):
            pygame.draw.circle(surface, fill, (int(round(p[0])), int(round(p[1]))),
                               max(1, int(round(r))))
        if outline and r >= 2:
            if length > 1e-9:
                pygame.draw.line(surface, edge, quad[0], quad[1], outline)
                pygame.draw.line(surface, edge, quad[2], quad[3], outline)
    elif isinstance(shape, pymunk.Poly):
        verts = [tuple(body.local_to_world(v)) for v in shape.get_vertices()]
        pts = view.to_screen(np.array(verts)).tolist()
        pygame.draw.polygon(surface, fill, pts)
        if outline:
            pygame.draw.polygon(surface, edge, pts, outline)
    else:
        raise TypeError(f"cannot draw shape of type {type(shape).__name__}")


def draw_space(surface: pygame.Surface, view: View, space: pymunk.Space,
               draw_static: bool = False, outline: int = 2) -> None:
    """Draw the shapes of ``space``: dynamic and kinematic bodies, static ones if asked.

    Terrain segments are static, so they are skipped by default (the terrain image shows them).
    Shapes are drawn in the Space's own order, which pymunk keeps deterministic.
    """
    for shape in space.shapes:
        body = shape.body
        static = body is None or body.body_type == pymunk.Body.STATIC
        if static and not draw_static:
            continue
        draw_shape(surface, view, shape, outline=outline)
