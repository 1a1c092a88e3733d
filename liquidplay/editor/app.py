"""``liquidplay edit [LEVEL]``: a pygame level editor that only saves levels ``load_level`` accepts.

Controls (the message line under the map lists the main keys until the first action):

* tools: ``1`` dirt brush, ``2`` rock brush, ``3`` algae, ``4`` hot, ``5`` cold, ``E`` eraser;
  ``[`` / ``]`` or the wheel change the brush radius (any size, 1–200 px); a drag paints a
  round-brush stroke stored as a terrain ``polyline`` shape;
  ``B`` box, ``O`` circle (drag), ``P`` polygon (click vertices, Enter closes) in the brush's
  material, stored as terrain ``shapes``;
* elements: ``A`` cycles the kind to place (pool, spout, drain, duck, switch, gate, body, flock,
  field) and a click places it; ``S`` select: click picks the nearest element, a drag moves it,
  ``R`` / ``Shift+R`` rotates by ±15°, ``Delete`` removes it; ``Tab`` steps through its
  properties, ``Enter`` types a new value (JSON: ``12``, ``true``, ``"water"``, ``[1, 2]``) that is
  refused with the loader's message when out of range; ``L`` links the selected switch to the
  next gate, spout or field clicked (a ``toggle_…`` action);
* ``Ctrl+Z`` undo, ``Ctrl+Y`` / ``Ctrl+Shift+Z`` redo, ``G`` grid snap (10 px), wheel with
  ``Ctrl`` zooms, arrows or a right-button drag pan;
* ``V`` validates: the loader's error, marked on the map at its element with its JSON path, then
  the runs of ``liquidplay check`` (no input, the recorded solution, determinism) with a 5 s soak
  instead of 60 s; a run's problem is marked at the first drain;
* ``F5`` play-tests the level in place (digs with the mouse, taps on tap spouts) and ``F5`` again
  returns; ``F6`` returns and keeps what was played as the level's solution;
* ``Ctrl+S`` saves atomically (temp file, then rename) — only a level that loads is written.

Headless: construct :class:`Editor` under ``SDL_VIDEODRIVER=dummy``, feed it pygame events with
:meth:`Editor.handle`, advance play-tests with :meth:`Editor.tick`.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np
import pygame

from liquidplay.editor.document import ELEMENT_SECTIONS, LevelDocument, Problem, element_anchor, snap
from liquidplay.level import LevelError, parse_level
from liquidplay.render.hud import font
from liquidplay.render.scene import SceneRenderer, draw_brush
from liquidplay.render.terrain_draw import TerrainCache, draw_terrain
from liquidplay.render.view import View

__all__ = ["Editor", "main", "BRUSH_RANGE", "SNAP_STEP", "WINDOW"]

WINDOW = (1000, 720)
"""Default window size, px."""
BRUSH_RANGE = (1.0, 200.0)
"""Smallest and largest brush radius, px."""
SNAP_STEP = 10.0
"""Grid snap step, px."""
ROTATE_STEP = 15.0
"""Degrees per rotate key press."""
STATUS_HEIGHT = 40
"""Height of the status lines under the map, px."""
KEYS_HINT = ("keys: 1-5 brush, E erase, B/O/P shapes, A place, S select, Tab/Enter edit, "
             "V validate, F5 play-test, F6 keep as solution, Ctrl+Z undo, Ctrl+S save")
"""The message line's text until the first action replaces it: the keys a new user needs."""
PICK_RADIUS = 30.0
"""How near (px, world) a click must be to pick an element."""
_TOOL_KEYS = {pygame.K_1: "dirt", pygame.K_2: "rock", pygame.K_3: "algae", pygame.K_4: "hot",
              pygame.K_5: "cold", pygame.K_e: "empty"}
_ELEMENT_COLOR = {"pools": (60, 140, 255), "spouts": (40, 90, 220), "drains": (70, 200, 90),
                  "ducks": (250, 210, 40), "switches": (250, 120, 200), "gates": (150, 110, 70),
                  "bodies": (210, 170, 110), "flocks": (255, 150, 60), "fields": (170, 230, 255)}


MAX_ZOOM = 3.0
"""Largest zoom (the terrain image is built at screen resolution: 3× an 800×600 world is 2400×1800)."""


@dataclass(frozen=True)
class ZoomedView(View):
    """The fitted view, zoomed by ``zoom`` and shifted by ``pan`` (world px)."""

    zoom: float = 1.0
    pan: tuple = (0.0, 0.0)

    def __post_init__(self) -> None:
        super().__post_init__()
        s = self.scale * float(self.zoom)
        ox, oy = self.offset
        object.__setattr__(self, "scale", s)
        object.__setattr__(self, "offset", (ox - float(self.pan[0]) * s, oy - float(self.pan[1]) * s))


class Editor:
    """The editor's state: a :class:`LevelDocument`, the tool, the view and a play-test."""

    def __init__(self, path=None, window_size=WINDOW, document: Optional[LevelDocument] = None) -> None:
        pygame.display.init()
        pygame.font.init()
        self.doc = document if document is not None else (
            LevelDocument.open(path) if path is not None else LevelDocument())
        self.screen = pygame.display.set_mode(window_size)
        pygame.display.set_caption("liquidplay edit")
        self.running = True
        self.tool = "brush"  # brush | box | circle | polygon | place | select
        self.material = "dirt"
        self.brush_radius = 12.0
        self.place_kind = "pools"
        self.snap = False
        self.zoom = 1.0
        self.pan = [0.0, 0.0]  # world px at the window's top-left, before zoom
        self.selected: Optional[tuple[str, int]] = None
        self.prop_index = 0
        self.typing: Optional[str] = None
        self.message = KEYS_HINT
        self.problems: list[Problem] = []
        self.linking = False
        self._stroke: list[tuple[float, float]] = []
        self._drag_start: Optional[tuple[float, float]] = None
        self._drag_last: Optional[tuple[float, float]] = None
        self._panning = False
        self._polygon: list[tuple[float, float]] = []
        self._mouse = (0.0, 0.0)
        self._grid_cache: tuple[int, np.ndarray] | None = None
        self._terrain_cache = TerrainCache()
        self.play: Optional[_PlayTest] = None

    # -- view ------------------------------------------------------------------------------------
    @property
    def view(self) -> View:
        w, h = self.doc.data["world"]["size"]
        sw, sh = self.screen.get_size()
        return ZoomedView(world_size=(w, h), screen_size=(sw, max(64, sh - STATUS_HEIGHT)), zoom=self.zoom,
                          pan=(self.pan[0], self.pan[1]))

    def world_point(self, pos) -> tuple[float, float]:
        x, y = self.view.to_world(pos)
        if self.snap:
            x, y = snap(x, SNAP_STEP), snap(y, SNAP_STEP)
        return (round(float(x), 2), round(float(y), 2))

    def grid(self) -> np.ndarray:
        """The composed terrain grid (cached per document version; the last good one on errors)."""
        if self._grid_cache is None or self._grid_cache[0] != self.doc.version:
            try:
                g = self.doc.terrain_grid()
            except LevelError as exc:
                self.message = str(exc)
                g = self._grid_cache[1] if self._grid_cache is not None else np.zeros((1, 1), np.uint8)
            self._grid_cache = (self.doc.version, g)
        return self._grid_cache[1]

    # -- events ----------------------------------------------------------------------------------
    def handle(self, event) -> None:
        """React to one pygame event."""
        if event.type == pygame.QUIT:
            self.running = False
            return
        if self.play is not None:
            self._handle_play(event)
            return
        if event.type == pygame.KEYDOWN:
            self._key(event)
        elif event.type == pygame.MOUSEBUTTONDOWN:
            self._mouse_down(event)
        elif event.type == pygame.MOUSEMOTION:
            self._mouse_move(event)
        elif event.type == pygame.MOUSEBUTTONUP:
            self._mouse_up(event)
        elif event.type == pygame.MOUSEWHEEL:
            mods = pygame.key.get_mods()
            if mods & pygame.KMOD_CTRL:
                self.zoom = min(MAX_ZOOM, max(0.5, self.zoom * (1.25 if event.y > 0 else 0.8)))
            else:
                self._resize_brush(2.0 * event.y)

    def _key(self, event) -> None:
        key, mods = event.key, event.mod
        ctrl = bool(mods & pygame.KMOD_CTRL)
        shift = bool(mods & pygame.KMOD_SHIFT)
        if self.typing is not None:
            self._type(event)
            return
        if ctrl and key == pygame.K_z:
            self.message = "redo" if shift and self.doc.redo() else (
                "undo" if not shift and self.doc.undo() else "nothing to undo/redo")
            self._forget_selection_if_gone()
        elif ctrl and key == pygame.K_y:
            self.message = "redo" if self.doc.redo() else "nothing to redo"
            self._forget_selection_if_gone()
        elif ctrl and key == pygame.K_s:
            self.save()
        elif key in _TOOL_KEYS:
            self.tool, self.material = "brush", _TOOL_KEYS[key]
        elif key == pygame.K_b:
            self.tool = "box"
        elif key == pygame.K_o:
            self.tool = "circle"
        elif key == pygame.K_p:
            self.tool, self._polygon = "polygon", []
        elif key == pygame.K_a:
            if self.tool == "place":
                i = ELEMENT_SECTIONS.index(self.place_kind)
                self.place_kind = ELEMENT_SECTIONS[(i + 1) % len(ELEMENT_SECTIONS)]
            self.tool = "place"
            self.message = f"click to place: {self.place_kind}"
        elif key == pygame.K_s:
            self.tool = "select"
        elif key == pygame.K_g:
            self.snap = not self.snap
        elif key == pygame.K_LEFTBRACKET:
            self._resize_brush(-2.0)
        elif key == pygame.K_RIGHTBRACKET:
            self._resize_brush(2.0)
        elif key in (pygame.K_LEFT, pygame.K_RIGHT, pygame.K_UP, pygame.K_DOWN):
            step = 40.0 / self.zoom
            self.pan[0] += {pygame.K_LEFT: -step, pygame.K_RIGHT: step}.get(key, 0.0)
            self.pan[1] += {pygame.K_UP: -step, pygame.K_DOWN: step}.get(key, 0.0)
        elif key in (pygame.K_RETURN, pygame.K_KP_ENTER) and self.tool == "polygon":
            self._close_polygon()
        elif key in (pygame.K_RETURN, pygame.K_KP_ENTER) and self.selected is not None:
            self.typing = ""
        elif key == pygame.K_TAB and self.selected is not None:
            self.prop_index += -1 if shift else 1
        elif key == pygame.K_r and self.selected is not None:
            if not self.doc.rotate_element(*self.selected, -ROTATE_STEP if shift else ROTATE_STEP):
                self.message = f"{self.selected[0]} have no direction to rotate"
        elif key in (pygame.K_DELETE, pygame.K_BACKSPACE) and self.selected is not None:
            self.doc.delete_element(*self.selected)
            self.selected = None
        elif key == pygame.K_l and self.selected is not None and self.selected[0] == "switches":
            self.linking = True
            self.message = "click a gate, spout or field to link"
        elif key == pygame.K_v:
            self.validate(run=True)
        elif key == pygame.K_F5:
            self.start_play()
        elif key == pygame.K_ESCAPE:
            self.selected, self._polygon, self.linking = None, [], False

    def _type(self, event) -> None:
        if event.key == pygame.K_ESCAPE:
            self.typing = None
        elif event.key in (pygame.K_RETURN, pygame.K_KP_ENTER):
            text, self.typing = self.typing, None
            self.set_selected_property(text)
        elif event.key == pygame.K_BACKSPACE:
            self.typing = self.typing[:-1]
        elif event.unicode and event.unicode.isprintable():
            self.typing += event.unicode

    def _mouse_down(self, event) -> None:
        p = self.world_point(event.pos)
        self._mouse = p
        if event.button == 3:
            self._panning = True
            return
        if event.button != 1:
            return
        if self.linking:
            self._link(p)
            return
        if self.tool == "brush":
            self._stroke = [p]
        elif self.tool in ("box", "circle"):
            self._drag_start = p
        elif self.tool == "polygon":
            self._polygon.append(p)
        elif self.tool == "place":
            try:
                index = self.doc.add_element(self.place_kind, p)
            except ValueError as exc:
                self.message = str(exc)
                return
            self.selected, self.prop_index = (self.place_kind, index), 0
            self.tool = "select"
        elif self.tool == "select":
            self.selected = self.pick(p)
            self.prop_index = 0
            self._drag_last = p if self.selected is not None else None

    def _mouse_move(self, event) -> None:
        p = self.world_point(event.pos)
        self._mouse = p
        if self._panning:
            s = self.view.scale
            self.pan[0] -= event.rel[0] / s
            self.pan[1] -= event.rel[1] / s
        elif self._stroke and p != self._stroke[-1]:
            self._stroke.append(p)

    def _mouse_up(self, event) -> None:
        p = self.world_point(event.pos)
        if event.button == 3:
            self._panning = False
            return
        if event.button != 1:
            return
        if self._stroke:
            pts = [list(q) for q in self._stroke]
            self.doc.add_terrain_shape({"polyline": pts, "width": round(2 * self.brush_radius, 2),
                                        "material": self.material})
            self._stroke = []
        elif self._drag_start is not None:
            a, self._drag_start = self._drag_start, None
            if self.tool == "box" and a[0] != p[0] and a[1] != p[1]:
                box = [min(a[0], p[0]), min(a[1], p[1]), max(a[0], p[0]), max(a[1], p[1])]
                self.doc.add_terrain_shape({"box": box, "material": self.material})
            elif self.tool == "circle" and p != a:
                r = round(math.hypot(p[0] - a[0], p[1] - a[1]), 2)
                self.doc.add_terrain_shape({"circle": list(a), "radius": r, "material": self.material})
        elif self._drag_last is not None and self.selected is not None:
            dx, dy = p[0] - self._drag_last[0], p[1] - self._drag_last[1]
            if dx or dy:
                self.doc.move_element(*self.selected, dx, dy)
            self._drag_last = None

    def _close_polygon(self) -> None:
        if len(self._polygon) >= 3:
            self.doc.add_terrain_shape({"polygon": [list(q) for q in self._polygon], "material": self.material})
        self._polygon = []

    def _resize_brush(self, delta: float) -> None:
        lo, hi = BRUSH_RANGE
        self.brush_radius = min(hi, max(lo, self.brush_radius + delta))

    def _forget_selection_if_gone(self) -> None:
        if self.selected is not None:
            section, i = self.selected
            if i >= len(self.doc.data.get(section, [])):
                self.selected = None

    # -- element helpers -------------------------------------------------------------------------
    def pick(self, p) -> Optional[tuple[str, int]]:
        """The element whose anchor is nearest to ``p`` (px) within :data:`PICK_RADIUS`."""
        best, best_d = None, PICK_RADIUS
        for section, i, item in self.doc.items():
            a = element_anchor(item)
            if a is not None and math.hypot(a[0] - p[0], a[1] - p[1]) <= best_d:
                best, best_d = (section, i), math.hypot(a[0] - p[0], a[1] - p[1])
        return best

    def properties(self) -> list[str]:
        """The keys of the selected element, in file order (each value is typed as JSON)."""
        if self.selected is None:
            return []
        section, i = self.selected
        return list(self.doc.data[section][i])

    def current_property(self) -> Optional[str]:
        props = self.properties()
        return props[self.prop_index % len(props)] if props else None

    def set_selected_property(self, text: str) -> bool:
        """Parse ``text`` as JSON and set it on the selected element's current property."""
        key = self.current_property()
        if key is None:
            return False
        try:
            value = json.loads(text)
        except ValueError:
            value = text  # a bare word: a string (fluid names, kinds)
        err = self.doc.set_property(*self.selected, key, value)
        self.message = f"refused: {err}" if err else f"{key} = {json.dumps(value)}"
        return err is None

    def _link(self, p) -> None:
        self.linking = False
        target = self.pick(p)
        action = {"gates": "toggle_gate", "spouts": "toggle_spout", "fields": "toggle_field"}.get(
            target[0] if target else "")
        if action is None:
            self.message = "not linked: click a gate, spout or field"
            return
        section, i = self.selected
        target_id = self.doc.data[target[0]][target[1]]["id"]
        actions = list(self.doc.data[section][i].get("actions", [])) + [{action: target_id}]
        err = self.doc.set_property(section, i, "actions", actions)
        self.message = f"refused: {err}" if err else f"{action} {target_id}"

    # -- validation, saving ----------------------------------------------------------------------
    def validate(self, run: bool = False) -> list[Problem]:
        self.problems = self.doc.validate(run=run)
        self.message = "valid" if not self.problems else f"{len(self.problems)} problem(s)"
        return self.problems

    def save(self, path=None) -> bool:
        try:
            target = self.doc.save(path)
        except (LevelError, ValueError, OSError) as exc:
            self.message = f"not saved: {exc}"
            self.problems = self.doc.validate()
            return False
        self.message = f"saved {target}"
        return True

    # -- play-test -------------------------------------------------------------------------------
    def start_play(self) -> bool:
        """Build the current level into a game and play it in place; False if it does not load."""
        try:
            level = parse_level(self.doc.data, source=self.doc._source(), base_dir=self.doc.base_dir)
        except LevelError as exc:
            self.problems = self.doc.validate()
            self.message = f"cannot play: {exc}"
            return False
        self.play = _PlayTest(level, self.brush_radius)
        self.message = "play-test: F5 back, F6 back and keep as solution"
        return True

    def stop_play(self, keep: bool) -> None:
        if self.play is None:
            return
        if keep:
            self.doc.set_solution(self.play.recorded)
            self.message = f"solution kept: {len(self.play.recorded)} action(s)"
        self.play = None

    def _handle_play(self, event) -> None:
        if event.type == pygame.KEYDOWN and event.key in (pygame.K_F5, pygame.K_ESCAPE):
            self.stop_play(keep=False)
        elif event.type == pygame.KEYDOWN and event.key == pygame.K_F6:
            self.stop_play(keep=True)
        elif event.type in (pygame.MOUSEBUTTONDOWN, pygame.MOUSEMOTION, pygame.MOUSEBUTTONUP):
            p = self.view.to_world(event.pos)
            self.play.pointer(event.type, getattr(event, "button", 1), (float(p[0]), float(p[1])))

    def tick(self, frames: int = 1) -> None:
        """Advance a running play-test by ``frames`` fixed frames (no-op while editing)."""
        if self.play is not None:
            for _ in range(frames):
                self.play.step()

    # -- drawing ---------------------------------------------------------------------------------
    def draw(self, surface: Optional[pygame.Surface] = None) -> pygame.Surface:
        surface = self.screen if surface is None else surface
        view = self.view
        if self.play is not None:
            self.play.renderer.draw(surface, view, self.play.game)
            self._status(surface, f"PLAY {self.play.game.status}  t={self.play.game.time:.1f}s  "
                                  f"recorded {len(self.play.recorded)}  — F5 back, F6 keep as solution")
            return surface
        surface.fill((186, 220, 244))
        x, y, w, h = view.world_rect()
        pygame.draw.rect(surface, (60, 64, 72), (x, y, w, h), 1)
        cell = float(self.doc.data["terrain"]["cell_size"])
        draw_terrain(surface, view, self.grid(), cell, version=self.doc.version, cache=self._terrain_cache)
        for section, i, item in self.doc.items():
            self._draw_element(surface, view, section, i, item)
        self._draw_pending(surface, view)
        for prob in self.problems:
            if prob.position is not None:
                sx, sy = view.to_screen(prob.position)
                pygame.draw.circle(surface, (230, 40, 40), (int(sx), int(sy)), 12, 3)
                surface.blit(font(13).render(f"{prob.json_path}: {prob.message[:70]}", True, (160, 0, 0)),
                             (int(sx) + 14, int(sy) - 8))
        prop = self.current_property()
        line = f"{self.tool}:{self.material if self.tool in ('brush', 'box', 'circle', 'polygon') else ''}" \
               f" r={self.brush_radius:g} snap={'on' if self.snap else 'off'} place={self.place_kind}"
        if self.selected is not None:
            item = self.doc.data[self.selected[0]][self.selected[1]]
            line += f" | {self.selected[0]}[{self.selected[1]}] {prop}="
            line += (self.typing + "_") if self.typing is not None else json.dumps(item.get(prop))[:40]
        self._status(surface, line + ("  *" if self.doc.dirty else ""))
        return surface

    def _status(self, surface, line: str) -> None:
        h = surface.get_height()
        pygame.draw.rect(surface, (24, 26, 32), (0, h - STATUS_HEIGHT, surface.get_width(), STATUS_HEIGHT))
        surface.blit(font(14).render(line, True, (235, 235, 235)), (8, h - 38))
        surface.blit(font(13).render(self.message[:150], True, (250, 210, 120)), (8, h - 20))

    def _draw_element(self, surface, view, section, i, item) -> None:
        color = _ELEMENT_COLOR[section]
        selected = self.selected == (section, i)
        width = 3 if selected else 1
        for key in ("box", "region", "goal"):
            box = item.get(key)
            if key == "region" and isinstance(item.get("trigger"), dict):
                box = item["trigger"].get("fluid", {}).get("region")
            if isinstance(box, list) and len(box) == 4:
                a, b = view.to_screen(box[:2]), view.to_screen(box[2:])
                pygame.draw.rect(surface, color, (a[0], a[1], b[0] - a[0], b[1] - a[1]), width)
        if "circle" in item and isinstance(item["circle"], list) and len(item["circle"]) == 3:
            cx, cy, r = item["circle"]
            pygame.draw.circle(surface, color, view.to_screen((cx, cy)), max(2, int(r * view.scale)), width)
        path = item.get("path")
        if isinstance(path, list) and len(path) >= 2:
            pygame.draw.lines(surface, color, False, [view.to_screen(q) for q in path], width)
        self._draw_body_shape(surface, view, section, item, color, width)
        anchor = element_anchor(item)
        if anchor is not None:
            sx, sy = view.to_screen(anchor)
            pygame.draw.circle(surface, color, (int(sx), int(sy)), 7 if selected else 5)
            angle = item.get("angle", item.get("direction"))
            if isinstance(angle, (int, float)) and section in ("spouts", "fields", "bodies"):
                t = math.radians(angle)
                pygame.draw.line(surface, color, (sx, sy), (sx + 20 * math.cos(t), sy + 20 * math.sin(t)), 2)
            label = str(item.get("id", section[:-1]))
            surface.blit(font(12).render(label, True, (20, 20, 20)), (int(sx) + 8, int(sy) - 6))

    @staticmethod
    def _draw_body_shape(surface, view, section, item, color, width) -> None:
        """The outline of a body's or gate's shape at its position (gates: their path's start)."""
        if section == "bodies":
            shape, pos, angle = item.get("shape"), item.get("position"), item.get("angle", 0)
        elif section == "gates":
            body = item.get("body") if isinstance(item.get("body"), dict) else {}
            path = item.get("path") or [None]
            shape, pos, angle = body.get("shape"), path[0], body.get("angle", 0)
        else:
            return
        if not (isinstance(shape, dict) and isinstance(pos, list) and len(pos) == 2):
            return
        try:
            t = math.radians(float(angle))
            if "circle" in shape:
                r = max(2, int(float(shape["circle"]) * view.scale))
                pygame.draw.circle(surface, color, view.to_screen(pos), r, width)
                return
            if "box" in shape:
                w, h = (float(v) / 2.0 for v in shape["box"])
                local = [(-w, -h), (w, -h), (w, h), (-w, h)]
            elif "poly" in shape:
                local = [(float(x), float(y)) for x, y in shape["poly"]]
            elif "segment" in shape:
                local = [(float(x), float(y)) for x, y in shape["segment"]]
            else:
                return
        except (TypeError, ValueError):
            return  # a value being typed in: the validation says what is wrong
        c, s = math.cos(t), math.sin(t)
        pts = [view.to_screen((pos[0] + x * c - y * s, pos[1] + x * s + y * c)) for x, y in local]
        pygame.draw.lines(surface, color, len(pts) > 2, pts, width)

    def _draw_pending(self, surface, view) -> None:
        if self._stroke:
            pts = [view.to_screen(q) for q in self._stroke]
            w = max(1, int(2 * self.brush_radius * view.scale))
            if len(pts) > 1:
                pygame.draw.lines(surface, (80, 50, 30), False, pts, w)
        if self._polygon:
            pts = [view.to_screen(q) for q in self._polygon + [self._mouse]]
            pygame.draw.lines(surface, (40, 40, 40), False, pts, 2)
        if self._drag_start is not None:
            a, b = view.to_screen(self._drag_start), view.to_screen(self._mouse)
            if self.tool == "box":
                pygame.draw.rect(surface, (40, 40, 40), pygame.Rect(a, (b[0] - a[0], b[1] - a[1])).normalize(), 2)
            else:
                pygame.draw.circle(surface, (40, 40, 40), a, int(math.hypot(b[0] - a[0], b[1] - a[1])), 2)
        if self.tool == "brush":
            draw_brush(surface, view, self._mouse, self.brush_radius)

    # -- the loop --------------------------------------------------------------------------------
    def run(self) -> None:
        clock = pygame.time.Clock()
        while self.running:
            for event in pygame.event.get():
                self.handle(event)
            self.tick()
            self.draw()
            pygame.display.flip()
            clock.tick(60)


class _PlayTest:
    """A running play of the edited level: a Game, mouse digs and taps, and their recording."""

    def __init__(self, level, brush_radius: float) -> None:
        from liquidplay.game import TAP_RADIUS, Game

        self.game = Game(level)
        self.renderer = SceneRenderer()
        self.radius = float(max(1.0, min(100.0, brush_radius)))
        self.tap_radius = TAP_RADIUS
        self.recorded: list[dict] = []
        self._stroke: list[tuple[float, float]] = []
        self._last: Optional[tuple[float, float]] = None
        self._down = False

    def pointer(self, kind, button: int, p: tuple[float, float]) -> None:
        if kind == pygame.MOUSEBUTTONDOWN and button == 1:
            for spout in self.game.scene.tap_spouts.values():
                sx, sy = spout.definition.position
                if math.hypot(p[0] - sx, p[1] - sy) <= self.tap_radius:
                    self._record_tap(p)
                    return
            self._down, self._stroke, self._last = True, [p], None
        elif kind == pygame.MOUSEMOTION and self._down:
            self._stroke.append(p)
        elif kind == pygame.MOUSEBUTTONUP and button == 1 and self._down:
            self._flush()
            self._down, self._last = False, None

    def _record_tap(self, p) -> None:
        self.game.tap(p)
        self.recorded.append({"frame": self.game.frame, "tap": [round(p[0], 2), round(p[1], 2)]})

    def _flush(self) -> None:
        """Queue the points dragged since the last frame as one dig, joined to the last one."""
        if not self._stroke:
            return
        pts = ([self._last] if self._last is not None else []) + self._stroke
        pts = [(round(x, 2), round(y, 2)) for x, y in pts][:256]
        self.game.dig(pts, self.radius)
        self.recorded.append({"frame": self.game.frame,
                              "dig": {"points": [list(q) for q in pts], "radius": self.radius}})
        self._last, self._stroke = pts[-1], []

    def step(self) -> None:
        self._flush()
        if self.game.status == "playing":
            self.game.step()


def main(path=None) -> int:
    """Open the editor window on ``path`` (a new level there if the file does not exist)."""
    Editor(Path(path) if path else None).run()
    pygame.quit()
    return 0
