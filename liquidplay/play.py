"""The pygame game loop: level select, digging with the mouse, pause, restart, win and lose screens,
and headless rendering of a level to PNG or GIF.

Controls in a level: drag the left mouse button to dig (the wheel or [ ] change the brush), click
a glowing spout to release it, Esc/P pause, R restart, N next level after a win, L (when paused)
or Esc (after a win or loss) back to the level select, F3 FPS and particle overlay.

The loop never feeds clock deltas into the physics: real time is accumulated and the game advances
in whole fixed frames of ``FRAME`` seconds, at most ``MAX_STEPS_PER_TICK`` per displayed frame (a
slow machine plays in slow motion rather than spiralling). Input is read only from
``pygame.event.get()`` — positions from the mouse events themselves, not ``mouse.get_pos()`` —
so a test can post events and call :meth:`PlayApp.tick` or :meth:`PlayApp.run` headless
(``SDL_VIDEODRIVER=dummy``).
"""

from __future__ import annotations

import importlib.util

import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import pygame

from liquidplay.game import FRAME, TAP_RADIUS, Game, Replay
from liquidplay.level import LevelError, load_level
from liquidplay.render.export import GifWriter, save_png
from liquidplay.render.hud import font
from liquidplay.progress import Progress
from liquidplay.render.scene import SceneRenderer, draw_brush, draw_debug, draw_pause, draw_result
from liquidplay.render.sprites import load_sprite
from liquidplay.render.view import View

__all__ = ["MAX_STEPS_PER_TICK", "DEFAULT_BRUSH", "MAX_WINDOW", "LevelEntry", "PlayApp",
           "find_levels", "fit_window", "render_level", "measure_frame", "main"]

MAX_STEPS_PER_TICK = 3
"""At most this many physics frames per displayed frame (bounds the catch-up after a stall)."""
DEFAULT_BRUSH = 16.0
"""Dig brush radius, Space units (the shipped solutions use 16); the wheel changes it, 6–40."""
BRUSH_RANGE = (6.0, 40.0)
MAX_WINDOW = (1280, 800)
"""The largest window a level opens with, px; bigger worlds are scaled down to fit."""
SELECT_SIZE = (960, 640)
"""Window size of the level select, px."""


@dataclass
class LevelEntry:
    """One level file of the select screen: its parsed Level, or why it could not be parsed."""

    path: Path
    level: object | None = None
    error: str = ""

    @property
    def key(self) -> str:
        """The progress key: the file name."""
        return self.path.name

    @property
    def title(self) -> str:
        return self.level.name if self.level is not None and self.level.name else self.path.stem


def find_levels(target: str | Path | None = None) -> list[Path]:
    """Level files: ``target`` itself, the ``*.json`` of a folder (sorted), or the shipped ones."""
    if target is None:
        from liquidplay.level import default_levels_dir

        target = default_levels_dir()
    p = Path(target)
    if p.is_dir():
        return sorted(p.glob("*.json"))
    return [p]


def fit_window(world_size, max_size=MAX_WINDOW) -> tuple[int, int]:
    """The window size (px) showing the whole world at zoom ≤ 1 within ``max_size``."""
    w, h = world_size
    s = min(1.0, max_size[0] / w, max_size[1] / h)
    return (max(64, int(round(w * s))), max(64, int(round(h * s))))


class PlayApp:
    """The game: a level select and a level being played, driven one :meth:`tick` at a time.

    ``levels``: level files in play order; ``start``: index of a level to open at once (None:
    the level select); ``progress``: where stars are kept (None: the user's data folder).
    """

    def __init__(self, levels: Sequence[str | Path], start: int | None = None,
                 progress: Progress | None = None, window_size: tuple[int, int] | None = None) -> None:
        pygame.display.init()
        pygame.font.init()
        self.entries = [self._load(Path(p)) for p in levels]
        if not self.entries:
            raise ValueError("no level files to play")
        self.progress = Progress.load() if progress is None else progress
        self.renderer = SceneRenderer()
        self.running = True
        self.mode = "select"
        self.selected = 0
        self.index: int | None = None
        self.game: Game | None = None
        self.paused = False
        self.show_debug = False
        self.brush_radius = DEFAULT_BRUSH
        self.brush_pos: tuple[float, float] | None = None  # world, px
        self._dragging = False
        self._stroke: list[tuple[float, float]] = []
        self._last_dug: tuple[float, float] | None = None
        self._accumulator = 0.0
        self._last_time: float | None = None
        self._user_sized = window_size is not None
        self.fps = 0.0
        self.last_physics_ms = 0.0
        self.last_draw_ms = 0.0
        self.screen = pygame.display.set_mode(window_size or SELECT_SIZE, pygame.RESIZABLE)
        pygame.display.set_caption("liquidplay")
        self.view = View(screen_size=self.screen.get_size())
        if start is not None and self.entries[start].level is not None:
            self.open_level(start)

    @staticmethod
    def _load(path: Path) -> LevelEntry:
        try:
            return LevelEntry(path, load_level(path))
        except (LevelError, OSError, ValueError) as exc:
            # A broken level shows as such in the select screen; it never stops the game.
            return LevelEntry(path, None, str(exc).splitlines()[0] if str(exc) else type(exc).__name__)

    # -- modes ------------------------------------------------------------------------------
    def unlocked(self) -> list[bool]:
        """Which entries may be opened (see :meth:`Progress.unlocked`); broken ones never."""
        flags = self.progress.unlocked([e.key for e in self.entries])
        return [f and e.level is not None for f, e in zip(flags, self.entries)]

    def open_level(self, index: int) -> None:
        """Start level ``index`` from its initial state (a fresh Game, rebuilt from the Level)."""
        entry = self.entries[index]
        if entry.level is None:
            raise ValueError(f"level {entry.path} cannot be played: {entry.error}")
        self.index = self.selected = index
        self._drop_stroke()  # a drag in progress belongs to the old game, not the new one
        self.game = Game(entry.level)
        self.mode = "level"
        self.paused = False
        self._accumulator = 0.0
        self._recorded = False
        if not self._user_sized:
            size = fit_window(entry.level.world.size)
            if self.screen.get_size() != size:
                self.screen = pygame.display.set_mode(size, pygame.RESIZABLE)
        self._update_view()

    def restart(self) -> None:
        """Back to the initial state of the current level."""
        if self.index is not None:
            self.open_level(self.index)

    def to_select(self) -> None:
        """Leave the level for the level select."""
        self.mode = "select"
        self._drop_stroke()
        self.game = None
        self.paused = False
        if not self._user_sized and self.screen.get_size() != SELECT_SIZE:
            self.screen = pygame.display.set_mode(SELECT_SIZE, pygame.RESIZABLE)
        self._update_view()

    def has_next(self) -> bool:
        return self.index is not None and self.index + 1 < len(self.entries) \
            and self.entries[self.index + 1].level is not None

    def _update_view(self) -> None:
        world = self.game.level.world.size if self.game is not None else (960.0, 640.0)
        self.view = View(world_size=world, screen_size=self.screen.get_size())

    # -- input ------------------------------------------------------------------------------
    def world_point(self, screen_pos) -> tuple[float, float]:
        """A screen position (px) as a world point (Space units)."""
        w = self.view.to_world(screen_pos)
        return (float(w[0]), float(w[1]))

    def _drop_stroke(self) -> None:
        self._dragging = False
        self._stroke = []
        self._last_dug = None

    def _end_stroke(self) -> None:
        self._flush_stroke()
        self._dragging = False
        self._stroke = []
        self._last_dug = None

    def _flush_stroke(self) -> None:
        """Queue the points dragged since the last frame as one dig, joined to the last one."""
        if not self._stroke or self.game is None:
            self._stroke = []
            return
        pts = ([self._last_dug] if self._last_dug is not None else []) + self._stroke
        self.game.dig(pts, self.brush_radius)
        self._last_dug = self._stroke[-1]
        self._stroke = []

    def _can_act(self) -> bool:
        return self.game is not None and self.game.status == "playing" and not self.paused

    def _tappable_at(self, p) -> bool:
        for spout in self.game.scene.tap_spouts.values():
            sx, sy = spout.definition.position
            if math.hypot(p[0] - sx, p[1] - sy) <= TAP_RADIUS:
                return True
        return False

    def handle(self, event) -> None:
        """React to one pygame event."""
        if event.type == pygame.QUIT:
            self.running = False
        elif event.type == pygame.VIDEORESIZE:
            size = (max(64, event.w), max(64, event.h))
            if size != self.screen.get_size():
                # The player chose this size: keep it for the next levels too.
                self.screen = pygame.display.set_mode(size, pygame.RESIZABLE)
                self._user_sized = True
            self._update_view()
        elif event.type == pygame.KEYDOWN and event.key == pygame.K_F3:
            self.show_debug = not self.show_debug
        elif self.mode == "select":
            self._handle_select(event)
        else:
            self._handle_level(event)

    def _handle_select(self, event) -> None:
        n = len(self.entries)
        if event.type == pygame.KEYDOWN:
            cols = self._select_columns()
            moves = {pygame.K_RIGHT: 1, pygame.K_LEFT: -1, pygame.K_DOWN: cols, pygame.K_UP: -cols}
            if event.key == pygame.K_ESCAPE:
                self.running = False
            elif event.key in moves:
                self.selected = min(n - 1, max(0, self.selected + moves[event.key]))
            elif event.key in (pygame.K_RETURN, pygame.K_KP_ENTER, pygame.K_SPACE):
                if self.unlocked()[self.selected]:
                    self.open_level(self.selected)
        elif event.type == pygame.MOUSEBUTTONDOWN and event.button == 1:
            for i, rect in enumerate(self._card_rects()):
                if rect.collidepoint(event.pos):
                    self.selected = i
                    if self.unlocked()[i]:
                        self.open_level(i)
                    break
        elif event.type == pygame.MOUSEMOTION:
            for i, rect in enumerate(self._card_rects()):
                if rect.collidepoint(event.pos):
                    self.selected = i

    def _handle_level(self, event) -> None:
        game = self.game
        if event.type == pygame.KEYDOWN:
            key = event.key
            if key in (pygame.K_ESCAPE, pygame.K_p):
                if game.status != "playing":
                    if key == pygame.K_ESCAPE:
                        self.to_select()
                else:
                    self.paused = not self.paused
                    self._end_stroke()
            elif key == pygame.K_r:
                self.restart()
            elif key == pygame.K_n and game.status == "won" and self.has_next():
                self.open_level(self.index + 1)
            elif key in (pygame.K_l, pygame.K_BACKSPACE) and (self.paused or game.status != "playing"):
                self.to_select()
            elif key == pygame.K_LEFTBRACKET:
                self._resize_brush(-2.0)
            elif key == pygame.K_RIGHTBRACKET:
                self._resize_brush(2.0)
        elif event.type == pygame.MOUSEWHEEL:
            self._resize_brush(2.0 * event.y)
        elif event.type == pygame.MOUSEBUTTONDOWN and event.button == 1:
            p = self.world_point(event.pos)
            self.brush_pos = p
            if not self._can_act():
                return
            if self._tappable_at(p):
                game.tap(p)
            else:
                self._end_stroke()
                self._dragging = True
                self._stroke = [p]
        elif event.type == pygame.MOUSEMOTION:
            p = self.world_point(event.pos)
            self.brush_pos = p
            if self._dragging and self._can_act():
                last = self._stroke[-1] if self._stroke else self._last_dug
                if last is None or last != p:
                    self._stroke.append(p)
        elif event.type == pygame.MOUSEBUTTONUP and event.button == 1:
            if self._dragging:
                self._end_stroke()

    def _resize_brush(self, delta: float) -> None:
        lo, hi = BRUSH_RANGE
        self.brush_radius = min(hi, max(lo, self.brush_radius + delta))

    # -- the loop ---------------------------------------------------------------------------
    def tick(self, elapsed: float | None = None) -> bool:
        """Handle pending events, advance the physics by whole frames, draw; False once quit.

        ``elapsed`` is the real time (s) since the previous tick; None measures it. Whatever
        it is, the game only ever steps by ``FRAME``.
        """
        now = time.perf_counter()
        if elapsed is None:
            elapsed = 0.0 if self._last_time is None else now - self._last_time
        self._last_time = now
        if elapsed > 0:
            self.fps = 0.9 * self.fps + 0.1 / elapsed if self.fps else 1.0 / elapsed
        for event in pygame.event.get():
            self.handle(event)
            if not self.running:
                return False
        t0 = time.perf_counter()
        if self.mode == "level" and self.game is not None:
            self._flush_stroke()
            if self._can_act():
                self._accumulator += elapsed
                # A tiny epsilon: FRAME added 60 times must make 60 steps despite rounding.
                steps = int(self._accumulator / FRAME + 1e-6)
                if steps > MAX_STEPS_PER_TICK:
                    steps = MAX_STEPS_PER_TICK
                    self._accumulator = 0.0  # drop the backlog: slow motion, not a spiral
                else:
                    self._accumulator -= steps * FRAME
                for _ in range(steps):
                    if self.game.step() != "playing":
                        break
                if self.game.status == "won" and not self._recorded:
                    self._recorded = True
                    self.progress.record(self.entries[self.index].key, self.game.stars, self.game.time)
                    self.progress.save()
            else:
                self._accumulator = 0.0
        t1 = time.perf_counter()
        self.draw()
        t2 = time.perf_counter()
        self.last_physics_ms = (t1 - t0) * 1000.0
        self.last_draw_ms = (t2 - t1) * 1000.0
        pygame.display.flip()
        return True

    def run(self, frames: int | None = None) -> None:
        """Play until the window closes, or (``frames`` given) exactly that many ticks of one
        fixed frame each, without waiting: the headless mode for tests and ``--frames``."""
        if frames is not None:
            for _ in range(frames):
                if not self.tick(FRAME):
                    break
            return
        clock = pygame.time.Clock()
        while self.tick():
            clock.tick(60)  # only sleeps: its delta never reaches the physics

    # -- drawing ----------------------------------------------------------------------------
    def draw(self) -> None:
        """Draw the current mode onto the window surface."""
        if self.mode == "select":
            self._draw_select()
        else:
            game = self.game
            self.renderer.draw(self.screen, self.view, game)
            if self.brush_pos is not None and game.status == "playing" and not self.paused:
                draw_brush(self.screen, self.view, self.brush_pos, self.brush_radius, self._dragging)
            if self.paused:
                draw_pause(self.screen)
            elif game.status != "playing":
                draw_result(self.screen, game, self.has_next())
        if self.show_debug:
            n = self.game.scene.fluid.count if self.game is not None else 0
            draw_debug(self.screen, self.fps, n,
                       f"physics {self.last_physics_ms:.1f} ms  draw {self.last_draw_ms:.1f} ms")

    def _select_layout(self) -> tuple[int, int, int]:
        """Columns, card height and top of the grid (px) so that every card fits the window."""
        sw, sh = self.screen.get_size()
        u = max(0.6, sh / 640.0)
        gap, top, bottom = int(20 * u), int(110 * u), int(50 * u)
        n = len(self.entries)
        cols = 3 if sw >= 600 else 2
        while True:
            rows = -(-n // cols)
            ch = min(int(120 * u), (sh - top - bottom - gap * (rows - 1)) // max(1, rows))
            # Cards need room for a title and a row of ducks; else add a column.
            if ch >= int(80 * u) or cols >= 6:
                return cols, max(int(40 * u), ch), top
            cols += 1

    def _select_columns(self) -> int:
        return self._select_layout()[0]

    def _card_rects(self) -> list[pygame.Rect]:
        sw, sh = self.screen.get_size()
        u = max(0.6, sh / 640.0)
        cols, ch, top = self._select_layout()
        gap = int(20 * u)
        cw = (sw - gap * (cols + 1)) // cols
        rects = []
        for i in range(len(self.entries)):
            r, c = divmod(i, cols)
            rects.append(pygame.Rect(gap + c * (cw + gap), top + r * (ch + gap), cw, ch))
        return rects

    def _draw_select(self) -> None:
        s = self.screen
        sw, sh = s.get_size()
        u = max(0.6, sh / 640.0)
        s.fill((34, 52, 78))
        title = font(int(64 * u)).render("liquidplay", True, (200, 230, 255))
        s.blit(title, title.get_rect(midtop=(sw // 2, int(20 * u))))
        unlocked = self.unlocked()
        icon = int(30 * u)
        cols = self._select_columns()
        title_size = int(28 * u) if cols <= 3 else int(22 * u)
        for i, (entry, rect) in enumerate(zip(self.entries, self._card_rects())):
            open_ = unlocked[i]
            color = (58, 84, 120) if open_ else (48, 56, 68)
            pygame.draw.rect(s, color, rect, border_radius=int(12 * u))
            edge = (255, 226, 120) if i == self.selected else (120, 150, 190)
            pygame.draw.rect(s, edge, rect, 3 if i == self.selected else 1, border_radius=int(12 * u))
            f = font(title_size)
            s.blit(f.render(f"{i + 1}. {entry.title}", True, (240, 244, 250) if open_ else (140, 146, 156)),
                   (rect.x + int(14 * u), rect.y + int(12 * u)))
            if entry.level is None:
                msg = font(int(18 * u)).render("cannot load: " + entry.error[:60], True, (255, 150, 130))
                s.blit(msg, (rect.x + int(14 * u), rect.y + int(50 * u)))
                continue
            if not open_:
                msg = font(int(22 * u)).render("locked", True, (150, 156, 166))
                s.blit(msg, (rect.x + int(14 * u), rect.y + int(50 * u)))
                continue
            stars = self.progress.stars(entry.key)
            total = max(3, len(entry.level.ducks))
            for k in range(total):
                img = pygame.transform.smoothscale(
                    load_sprite("duck_filled" if k < stars else "duck_empty"), (icon, icon))
                if k >= stars:
                    img.set_alpha(80)
                s.blit(img, (rect.x + int(14 * u) + k * (icon + 6), rect.y + int(48 * u)))
            best = self.progress.best_time(entry.key)
            if best is not None:
                t = font(int(20 * u)).render(f"best {best:.1f} s", True, (200, 214, 230))
                s.blit(t, t.get_rect(bottomright=(rect.right - int(12 * u), rect.bottom - int(10 * u))))
        hint = font(int(22 * u)).render("click or Enter to play   arrows choose   F3 stats   Esc quit",
                                        True, (170, 190, 215))
        s.blit(hint, hint.get_rect(midbottom=(sw // 2, sh - int(14 * u))))


# -- headless rendering -------------------------------------------------------------------------
def _palette_swatch(level, size) -> pygame.Surface:
    """A surface holding the colours a GIF of ``level`` will need beyond its first frame: the
    sprites (filled ducks, switches on) large, and every fluid's colour over the sky."""
    from liquidplay.render.scene import SKY_BOTTOM, SKY_TOP, fluid_palette
    from liquidplay.render.sprites import SPRITE_NAMES

    w, h = size
    swatch = pygame.Surface((w, max(64, h // 2)))
    swatch.fill(SKY_TOP)
    colors, alphas = fluid_palette(level)
    band = max(8, w // (2 * max(1, len(colors))))
    for i, (c, a) in enumerate(zip(colors, alphas)):
        for j, back in enumerate((SKY_TOP, SKY_BOTTOM)):
            mix = tuple(int(round(back[q] + (c[q] - back[q]) * a / 255)) for q in range(3))
            swatch.fill(mix, pygame.Rect((2 * i + j) * band, 0, band, swatch.get_height() // 3))
    tile = max(16, min(w // len(SPRITE_NAMES), swatch.get_height() * 2 // 3))
    for i, name in enumerate(SPRITE_NAMES):
        img = pygame.transform.smoothscale(load_sprite(name), (tile, tile))
        swatch.blit(img, (i * tile, swatch.get_height() - tile))
    return swatch


def render_level(path: str | Path, out: str | Path, seconds: float | None = None,
                 solution: bool = False, size: tuple[int, int] | None = None,
                 every: int = 3, hud: bool = True, progress=None) -> dict:
    """Render level ``path`` headless to ``out`` (.png: the last frame; .gif: every ``every``-th
    frame, played back at 60/``every`` fps).

    ``seconds``: simulated time to render, s; default: with ``solution`` until the recorded
    solution wins plus 1 s, else 0 s for a PNG (the initial state) and 5 s for a GIF. The
    simulation keeps running after a win, so the water settles in the last second. Returns a
    summary: frames, status, stars, output path. ``progress``: a text stream for a line every
    second of simulated time (frames done of all).
    """
    out = Path(out)
    gif = out.suffix.lower() == ".gif"
    if not gif and out.suffix.lower() != ".png":
        raise ValueError(f"render writes .png or .gif files, not {out.name!r}")
    if gif and importlib.util.find_spec("PIL") is None:
        # Before simulating: a long render must not end in a missing dependency.
        raise ImportError("writing a GIF needs Pillow: pip install 'liquidplay[gif]'")
    level = load_level(path)
    if solution and not level.solution:
        # Without this the render would play no input up to the time limit and look like a run.
        raise ValueError(f"{path}: --solution: the level has no recorded solution (record one with "
                         "liquidplay solve LEVEL --write-solution, or render without --solution)")
    pygame.display.init()
    pygame.font.init()
    actions = level.solution if solution else ()
    game = Game(level, stop_when_done=False)
    if seconds is None:
        if solution:
            probe = Game(level)
            probe.run(actions)
            seconds = probe.time + 1.0
        else:
            seconds = 5.0 if gif else 0.0
    frames = int(round(seconds / FRAME))
    size = size or fit_window(level.world.size)
    surface = pygame.Surface(size)
    view = View(world_size=level.world.size, screen_size=size)
    renderer = SceneRenderer()
    writer = GifWriter(out, fps=60.0 / every, shared_palette=True,
                       palette_sources=[_palette_swatch(level, size)]) if gif else None
    replay = Replay(actions)
    for frame in range(frames + 1):
        if writer is not None and frame % every == 0:
            renderer.draw(surface, view, game, hud=hud)
            writer.add(surface)
        if frame == frames:
            break
        if progress is not None and frame % 60 == 0:
            print(f"render {out.name}: frame {frame}/{frames}", file=progress, flush=True)
        replay.queue_due(game)
        game.step()
    if writer is not None:
        writer.close()
    else:
        renderer.draw(surface, view, game, hud=hud)
        save_png(surface, out)
    return {"path": str(out), "frames": frames, "status": game.status, "stars": game.stars,
            "time": game.time}


def measure_frame(path: str | Path, frames: int = 240, size: tuple[int, int] | None = None) -> dict:
    """Benchmark: median and 95th-percentile physics, drawing and whole-tick times (ms) of the
    play loop on level ``path`` played with its solution, headless. Prints and returns them."""
    import numpy as np

    entry = Path(path)
    app = PlayApp([entry], start=0, progress=Progress(None), window_size=size)
    level = app.game.level
    replay = Replay(level.solution)
    phys, draw, whole = [], [], []
    for _ in range(frames):
        replay.queue_due(app.game)
        t = time.perf_counter()
        app.tick(FRAME)
        whole.append((time.perf_counter() - t) * 1000.0)
        phys.append(app.last_physics_ms)
        draw.append(app.last_draw_ms)
    result = {"level": entry.name, "particles": app.game.scene.fluid.count,
              "window": app.screen.get_size()}
    for name, xs in (("physics_ms", phys), ("draw_ms", draw), ("tick_ms", whole)):
        a = np.asarray(xs[10:])  # the first frames include compiling and cache building
        result[name] = (round(float(np.median(a)), 2), round(float(np.percentile(a, 95)), 2))
    print(result)
    return result


def main(target: str | Path | None = None, frames: int | None = None) -> int:
    """``liquidplay play [LEVEL | FOLDER]``: a single file opens at once, otherwise the select."""
    paths = find_levels(target)
    if not paths:
        print(f"liquidplay play: no level files in {target}", file=sys.stderr)
        return 2
    start = 0 if target is not None and Path(target).is_file() else None
    app = PlayApp(paths, start=start)
    if start is not None and app.entries[0].level is None:
        print(f"liquidplay play: {app.entries[0].error}", file=sys.stderr)
        return 2
    app.run(frames)
    pygame.quit()
    return 0
