"""One frame of a :class:`~liquidplay.game.Game` drawn onto a pygame surface.

Layers, back to front (why this order: water must sit in front of the drain it fills and behind
the ducks it fills; bodies float in the water, so they are drawn over it):

1. the still background, cached per level and view: sky gradient, dark soil under the ground
   line, goal zones (drains), switch trigger regions;
2. flow hints of fields (fans, winds, vortices);
3. the terrain image (cached, patched in place after a dig);
4. spouts, switch and fan sprites;
5. the fluid surface, each kind in the level's own colour;
6. bodies and gates (filled pymunk shapes with outlines), agents (fish, birds);
7. ducks with their fill state, the HUD, then overlays (brush, pause, win/lose, debug).

Nothing here changes the game: drawing reads the session only, so a frame can be drawn any number
of times (or never) without touching the state hash.
"""

from __future__ import annotations

import math

import numpy as np
import pygame

from liquidplay.fields import flow_support, flow_velocity
from liquidplay.render.bodies import draw_shape
from liquidplay.game import TAP_RADIUS
from liquidplay.render.hud import draw_hud, font
from liquidplay.render.sprites import draw_agents, draw_sprite, load_sprite
from liquidplay.render.terrain_draw import TerrainCache, draw_terrain
from liquidplay.render.view import View
from liquidplay.render.fluid_looks import look_for
from liquidplay.render.water import colors_for, draw_fluid

__all__ = [
    "SKY_TOP", "SKY_BOTTOM", "DUG_COLOR", "GATE_COLOR", "FLOW_HINT_SPACING",
    "fluid_palette", "flow_hint_points", "SceneRenderer",
    "draw_brush", "draw_result", "draw_pause", "draw_debug",
]

SKY_TOP = (186, 220, 244)
"""Background colour at the top of the world, RGB."""
SKY_BOTTOM = (232, 224, 204)
"""Background colour at the bottom of the world, RGB."""
GATE_COLOR = (120, 136, 160)
"""Fill colour of gates (kinematic bodies on a path), RGB: steel, unlike wooden bodies."""
FLOW_HINT_SPACING = 40.0
"""Distance between flow-hint streaks, Space units (20–80)."""
FLOW_HINT_PERIOD = 1.2
"""Seconds for a flow-hint streak to travel one spacing (animation only)."""
DUG_COLOR = (72, 50, 34)
"""Colour behind dug-out ground (cells solid at the start, empty now), RGB."""
_KEY = (255, 0, 255)  # colour key of the backdrop: no soil colour is magenta
_ZONE_COLOR = (40, 170, 90)
_SWITCH_ZONE_COLOR = (230, 170, 40)


def fluid_palette(level) -> tuple[list[tuple[int, int, int]], list[int]]:
    """Colours (the level's ``fluids[k].color``) and opacities (by fluid name, or the kind's
    ``Look``) per fluid kind.

    The fluid's kind codes follow ``level.fluids`` (see :func:`liquidplay.build.build_scene`).
    """
    names = [k.name for k in level.fluids]
    _, alphas = colors_for(names)
    # A kind with a look of its own (jelly, oil) is drawn at the look's opacity.
    alphas = [look_for(n).alpha if look_for(n).alpha is not None else a for n, a in zip(names, alphas)]
    return [tuple(int(c) for c in k.color) for k in level.fluids], alphas


def flow_hint_points(flow, world_size, spacing: float = FLOW_HINT_SPACING):
    """Lattice points (n, 2) where ``flow`` acts and its velocity there (n, 2), px and px/s.

    Computed once per level: a flow's shape does not change while it plays, only its on/off.
    """
    w, h = world_size
    xs = np.arange(0.5 * spacing, w, spacing)
    ys = np.arange(0.5 * spacing, h, spacing)
    gx, gy = np.meshgrid(xs, ys)
    pts = np.stack((gx.ravel(), gy.ravel()), axis=1)
    keep = np.flatnonzero(flow_support(flow, pts))
    pts = pts[keep]
    vel = flow_velocity(flow, pts) if len(pts) else np.zeros((0, 2))
    moving = np.flatnonzero(np.hypot(vel[:, 0], vel[:, 1]) > 1.0)
    return pts[moving], vel[moving]


def _gradient(size: tuple[int, int], top, bottom) -> pygame.Surface:
    w, h = size
    t = np.linspace(0.0, 1.0, max(1, h))[:, None]
    col = (np.asarray(top, float) * (1 - t) + np.asarray(bottom, float) * t).astype(np.uint8)
    strip = pygame.Surface((1, max(1, h)))
    pix = pygame.surfarray.pixels3d(strip)
    pix[0] = col
    del pix
    return pygame.transform.scale(strip, (max(1, w), max(1, h)))


def _dashed_rect(surface, color, rect: pygame.Rect, dash: int = 8, width: int = 2) -> None:
    x0, y0, x1, y1 = rect.left, rect.top, rect.right, rect.bottom
    for x in range(x0, x1, 2 * dash):
        e = min(x + dash, x1)
        pygame.draw.line(surface, color, (x, y0), (e, y0), width)
        pygame.draw.line(surface, color, (x, y1 - 1), (e, y1 - 1), width)
    for y in range(y0, y1, 2 * dash):
        e = min(y + dash, y1)
        pygame.draw.line(surface, color, (x0, y), (x0, e), width)
        pygame.draw.line(surface, color, (x1 - 1, y), (x1 - 1, e), width)


def _box_rect(view: View, box) -> pygame.Rect:
    a = view.to_screen((box[0], box[1]))
    b = view.to_screen((box[2], box[3]))
    return pygame.Rect(int(a[0]), int(a[1]), max(1, int(b[0] - a[0])), max(1, int(b[1] - a[1])))


class SceneRenderer:
    """Draws frames of one game after another; keeps the caches that make that cheap.

    >>> # renderer = SceneRenderer()
    >>> # renderer.draw(screen, view, game)      # every frame
    """

    def __init__(self) -> None:
        self.terrain_cache = TerrainCache()
        self._background: tuple[tuple, pygame.Surface] | None = None
        self._hints: tuple[int, list] | None = None

    # -- cached layers ---------------------------------------------------------------------
    def background(self, game, view: View) -> pygame.Surface:
        """The still part of the picture, one opaque surface the size of ``surface``: letterbox
        bars, sky, dark soil under the ground line, goal zones, switch regions, drains.

        Built once per level and view: one opaque blit a frame instead of a dozen alpha blits.
        """
        level = game.level
        key = (id(level), view.screen_size, view.scale, view.offset)
        if self._background is not None and self._background[0] == key:
            return self._background[1]
        bg = pygame.Surface(view.screen_size, 0, 32)
        bg.fill((30, 34, 42))  # letterbox bars
        x, y, w, h = view.world_rect()
        bg.blit(_gradient((w, h), SKY_TOP, SKY_BOTTOM), (x, y))
        # Dark soil behind every cell under the ground line (below the first cell that starts
        # solid in its column): a dug tunnel or a buried pocket reads as a hole in the ground,
        # not as sky, and the water in it stands out.
        terrain = game.scene.terrain
        start = level.terrain.grid()
        rows, cols = start.shape
        small = pygame.Surface((cols, rows), 0, 32)
        small.fill(_KEY)
        pix = pygame.surfarray.pixels3d(small)
        pix[(np.cumsum(start != 0, axis=0) > 0).T] = DUG_COLOR
        del pix
        a = view.to_screen((0.0, 0.0))
        b = view.to_screen((cols * terrain.cell_size, rows * terrain.cell_size))
        big = pygame.transform.scale(small, (max(1, int(b[0] - a[0])), max(1, int(b[1] - a[1]))))
        big.set_colorkey(_KEY)
        bg.blit(big, (int(a[0]), int(a[1])))
        for d in level.drains:
            r = _box_rect(view, d.box)
            zone = pygame.Surface(r.size, pygame.SRCALPHA, 32)
            zone.fill((*_ZONE_COLOR, 60))
            _dashed_rect(zone, (*_ZONE_COLOR, 200), zone.get_rect())
            bg.blit(zone, r)
            x0, y0, x1, y1 = d.box
            # The drain's funnel sits at the bottom of its goal zone.
            draw_sprite(bg, view, "drain", ((x0 + x1) / 2, y1 - 16.0),
                        scale=min(2.0, max(0.6, (x1 - x0) / 72.0)))
        for sw in level.switches:
            region = getattr(sw.trigger, "region", None)
            if region is not None:
                r = _box_rect(view, region)
                zone = pygame.Surface(r.size, pygame.SRCALPHA, 32)
                zone.fill((*_SWITCH_ZONE_COLOR, 45))
                _dashed_rect(zone, (*_SWITCH_ZONE_COLOR, 190), zone.get_rect(), dash=6)
                bg.blit(zone, r)
        self._background = (key, bg)
        return bg

    def _flow_hints(self, game) -> list:
        key = id(game.level)
        if self._hints is None or self._hints[0] != key:
            hints = []
            fields = game.scene.fields
            if fields is not None:
                for k, flow in enumerate(fields.flows):
                    hints.append((k, *flow_hint_points(flow, game.level.world.size)))
            self._hints = (key, hints)
        return self._hints[1]

    # -- the frame -------------------------------------------------------------------------
    def draw(self, surface: pygame.Surface, view: View, game, hud: bool = True,
             status_text: str | None = None, fluid: bool = True) -> None:
        """Draw the whole world of ``game`` through ``view`` onto ``surface`` (plus the HUD;
        ``fluid=False`` leaves the liquid out, e.g. to compare with and without it)."""
        level = game.level
        scene = game.scene
        surface.blit(self.background(game, view), (0, 0))
        x, y, w, h = view.world_rect()
        clip = surface.get_clip()
        surface.set_clip(pygame.Rect(x, y, w, h))
        self._draw_flow_hints(surface, view, game)
        terrain = scene.terrain
        draw_terrain(surface, view, terrain.grid, terrain.cell_size, version=terrain.version,
                     cache=self.terrain_cache)
        self._draw_devices(surface, view, game)
        particles = scene.fluid
        if fluid and particles.count:
            colors, alphas = fluid_palette(level)
            kinds = particles.definition.kinds
            mixing = [k.color_mixing > 0 for k in kinds]
            draw_fluid(surface, view, particles.positions, particles.kinds, colors=colors,
                       particle_radius=particles.radius, alphas=alphas,
                       looks=[look_for(k.name) for k in kinds],
                       particle_colors=particles.colors[:, :3] if any(mixing) else None, mixing=mixing,
                       particle_ids=particles.ids)
        for bid in sorted(scene.shapes):
            color = GATE_COLOR if bid in scene.gates else None
            for shape in scene.shapes[bid]:
                draw_shape(surface, view, shape, color=color)
        flock = scene.flock
        if flock is not None and flock.count:
            names = [k.name for k in flock.definition.kinds]
            for k, name in enumerate(names):
                sel = np.flatnonzero(flock.kinds == k)
                if len(sel):
                    sprite = "bird" if name == "bird" else "fish"
                    draw_agents(surface, view, sprite, flock.positions[sel],
                                flock.velocities[sel], scale=0.7)
        self._draw_ducks(surface, view, game)
        surface.set_clip(clip)
        if hud:
            draw_hud(surface, game.goal_fraction(), game.stars, len(level.ducks), game.time,
                     status_text, avoid=self._tappable_rects(view, game))
        self._draw_tap_hints(surface, view, game)

    @staticmethod
    def _tappable_rects(view, game) -> list[pygame.Rect]:
        """Screen rectangles of what the player taps (tap-to-release spouts, with the tap
        radius): the HUD keeps clear of them."""
        rects = []
        for sdef in game.level.spouts:
            if sdef.tap_to_release:
                x, y = view.to_screen(sdef.position).tolist()
                r = max(4, int(round(TAP_RADIUS * view.scale)))
                rects.append(pygame.Rect(x - r, y - r, 2 * r, 2 * r))
        return rects

    @staticmethod
    def _draw_tap_hints(surface, view, game) -> None:
        """Every spout still waiting for a tap, again, with a pulsing ring; over the HUD, because
        a spout near the top edge must stay findable."""
        pulse = 0.5 + 0.5 * math.sin(game.time * 2 * math.pi)
        for sdef in game.level.spouts:
            spout = game.scene.spouts.get(sdef.id)
            if sdef.tap_to_release and spout is not None and not spout.enabled:
                a = math.radians(sdef.angle)
                back = (sdef.position[0] - 16.0 * math.cos(a), sdef.position[1] - 16.0 * math.sin(a))
                draw_sprite(surface, view, "spout", back, angle=a)
                c = view.to_screen(sdef.position)
                r = int(view.length_to_screen(22 + 6 * pulse))
                centre = (int(c[0]), int(c[1]))
                width = max(2, int(view.scale * 3))
                pygame.draw.circle(surface, (40, 30, 20), centre, r + 1, width + 2)
                pygame.draw.circle(surface, (255, 250, 200), centre, r, width)

    def _draw_flow_hints(self, surface, view, game) -> None:
        """Short streaks that drift along each enabled flow: where the air (or water) moves."""
        fields = game.scene.fields
        if fields is None:
            return
        phase = (game.time / FLOW_HINT_PERIOD) % 1.0
        for k, pts, vel in self._flow_hints(game):
            if not fields.enabled[k] or len(pts) == 0:
                continue
            speed = np.hypot(vel[:, 0], vel[:, 1])
            u = vel / speed[:, None]
            # Streaks advance a fraction of the spacing with time; length grows with speed.
            length = np.clip(speed / 300.0, 0.3, 1.0) * 0.45 * FLOW_HINT_SPACING
            start = pts + u * ((phase - 0.5) * FLOW_HINT_SPACING)
            end = start + u * length[:, None]
            a = view.to_screen(start).tolist()
            b = view.to_screen(end).tolist()
            width = max(1, int(round(view.scale * 2)))
            for p, q in zip(a, b):
                pygame.draw.line(surface, (250, 252, 255), p, q, width)

    def _draw_devices(self, surface, view, game) -> None:
        level = game.level
        scene = game.scene
        for sdef in level.spouts:
            a = math.radians(sdef.angle)
            # The sprite's nozzle is at its right edge (+x): put it where the fluid comes out.
            back = (sdef.position[0] - 16.0 * math.cos(a), sdef.position[1] - 16.0 * math.sin(a))
            draw_sprite(surface, view, "spout", back, angle=a)
        for sdef in level.switches:
            on = game.switches[sdef.id].on
            pos = self._switch_position(sdef, scene)
            if pos is not None:
                draw_sprite(surface, view, "switch_on" if on else "switch_off", pos)
        fields = scene.fields
        for fdef in level.fields:
            if fdef.position is None or fdef.type != "fan":
                continue
            k = scene.field_index.get(fdef.id)
            on = fields is not None and k is not None and fields.enabled[k]
            # A running fan turns; one switched off stands still.
            spin = game.time * 12.0 if on else 0.0
            draw_sprite(surface, view, "fan", fdef.position, angle=spin)

    @staticmethod
    def _switch_position(sdef, scene):
        region = getattr(sdef.trigger, "region", None)
        if region is not None:
            x0, y0, x1, y1 = region
            return ((x0 + x1) / 2, y0 - 16.0)
        shape_id = getattr(sdef.trigger, "shape", None)
        if shape_id is not None and shape_id in scene.bodies:
            p = scene.bodies[shape_id].position
            return (p[0], p[1] - 30.0)
        return None

    def _draw_ducks(self, surface, view, game) -> None:
        for d in game.level.ducks:
            state = game.ducks[d.id]
            name = "duck_filled" if state.collected else "duck_empty"
            scale = 2.0 * d.radius / 40.0 * 1.3
            if state.ruined:
                img = load_sprite("duck_empty")
                size = max(1, int(round(40 * scale * view.scale)))
                img = pygame.transform.smoothscale(img, (size, size))
                grey = img.copy()
                grey.fill((110, 60, 140, 255), special_flags=pygame.BLEND_RGBA_MULT)
                c = view.to_screen(d.position)
                surface.blit(grey, grey.get_rect(center=(int(c[0]), int(c[1]))))
                continue
            draw_sprite(surface, view, name, d.position, scale=scale)
            if not state.collected and state.filled > 0:
                # A ring around the duck fills up as it drinks.
                c = view.to_screen(d.position)
                r = int(view.length_to_screen(d.radius * 1.5))
                rect = pygame.Rect(int(c[0]) - r, int(c[1]) - r, 2 * r, 2 * r)
                frac = min(1.0, state.filled / max(1, d.amount))
                pygame.draw.arc(surface, (60, 140, 235), rect, math.pi / 2,
                                math.pi / 2 + 2 * math.pi * frac, max(2, int(3 * view.scale)))


# -- overlays (screen space) -----------------------------------------------------------------
def draw_brush(surface: pygame.Surface, view: View, position, radius: float,
               active: bool = False) -> None:
    """The dig brush outline at world ``position`` with ``radius`` (Space units)."""
    c = view.to_screen(position)
    r = max(2, int(round(view.length_to_screen(radius))))
    centre = (int(c[0]), int(c[1]))
    pygame.draw.circle(surface, (30, 22, 16), centre, r + 1, 3)
    pygame.draw.circle(surface, (255, 236, 170) if active else (255, 255, 255), centre, r, 2)


_SHADES: dict[tuple[int, int], pygame.Surface] = {}


def _shade(size: tuple[int, int]) -> pygame.Surface:
    """A translucent dark veil of ``size`` px, kept per size (one window, a few sizes)."""
    veil = _SHADES.get(size)
    if veil is None:
        if len(_SHADES) > 8:
            _SHADES.clear()
        veil = _SHADES[size] = pygame.Surface(size, pygame.SRCALPHA, 32)
        veil.fill((10, 14, 24, 120))
    return veil


def _panel(surface, lines, title_color, duck_row: bool = False):
    sw, sh = surface.get_size()
    u = max(0.6, sh / 640.0)
    surface.blit(_shade((sw, sh)), (0, 0))
    rendered = []
    for i, (text, size) in enumerate(lines):
        color = title_color if i == 0 else (235, 238, 245)
        rendered.append(font(int(size * u)).render(text, True, color))
    width = max(img.get_width() for img in rendered) + int(60 * u)
    height = sum(img.get_height() for img in rendered) + int(24 * u) * (len(rendered) + 1)
    if duck_row:
        height += int(48 * u)
    panel = pygame.Rect(0, 0, width, height)
    panel.center = (sw // 2, sh // 2)
    pygame.draw.rect(surface, (28, 34, 48), panel, border_radius=int(14 * u))
    pygame.draw.rect(surface, (220, 226, 240), panel, 2, border_radius=int(14 * u))
    y = panel.top + int(24 * u)
    for i, img in enumerate(rendered):
        surface.blit(img, img.get_rect(midtop=(sw // 2, y)))
        y += img.get_height() + int(24 * u)
        if i == 0 and duck_row:
            y += int(48 * u)
    return panel, u


def draw_result(surface: pygame.Surface, game, has_next: bool = True) -> None:
    """The win screen (stars and time) or the lose screen (the reason), centred on ``surface``."""
    if game.status == "won":
        hint = "N next level   R replay   Esc levels" if has_next else "R replay   Esc levels"
        lines = [("Level complete!", 60), (f"Time {game.time:.1f} s", 32), (hint, 24)]
        panel, u = _panel(surface, lines, (255, 226, 120), duck_row=True)
        total = max(3, len(game.level.ducks))
        icon = int(44 * u)
        x0 = surface.get_width() // 2 - (total * (icon + 8) - 8) // 2
        y = panel.top + int(24 * u) + font(int(60 * u)).get_height() + int(14 * u)
        for i in range(total):
            img = load_sprite("duck_filled" if i < game.stars else "duck_empty")
            img = pygame.transform.smoothscale(img, (icon, icon))
            if i >= game.stars:
                img.set_alpha(90)
            surface.blit(img, (x0 + i * (icon + 8), y))
    elif game.status == "lost":
        reason = game.reason or "the level was lost"
        lines = [("Try again", 60), (reason[0].upper() + reason[1:], 30), ("R restart   Esc levels", 24)]
        _panel(surface, lines, (255, 140, 120))


def draw_pause(surface: pygame.Surface) -> None:
    """The pause screen."""
    _panel(surface, [("Paused", 60), ("Esc/P resume   R restart   L levels", 26)],
           (200, 230, 255))


def draw_debug(surface: pygame.Surface, fps: float, particles: int, extra: str = "") -> None:
    """The F3 overlay: frames per second and particle count, bottom left."""
    sh = surface.get_height()
    f = font(max(14, int(20 * sh / 640)))
    text = f"{fps:5.1f} fps   {particles} particles" + (f"   {extra}" if extra else "")
    img = f.render(text, True, (255, 255, 255))
    box = img.get_rect(bottomleft=(8, sh - 8)).inflate(10, 6)
    back = pygame.Surface(box.size, pygame.SRCALPHA, 32)
    back.fill((0, 0, 0, 150))
    surface.blit(back, box)
    surface.blit(img, img.get_rect(center=box.center))
