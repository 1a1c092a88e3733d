"""The pygame game loop driven headless through posted events (SDL_VIDEODRIVER=dummy).

Posted events reach ``pygame.event.get()`` but do not move ``mouse.get_pos()``: the loop reads
positions from the events themselves, which is what lets these tests play the game.
"""

import json
import os
import shutil
from pathlib import Path

os.environ["SDL_VIDEODRIVER"] = "dummy"
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import numpy as np  # noqa: E402
import pygame  # noqa: E402
import pytest  # noqa: E402

from liquidplay.game import FRAME, Game  # noqa: E402
from liquidplay.level import DigAction, TapAction, load_level  # noqa: E402
from liquidplay.play import MAX_STEPS_PER_TICK, PlayApp, find_levels, fit_window  # noqa: E402
from liquidplay.progress import Progress, data_dir, progress_path  # noqa: E402

LEVELS = Path(__file__).resolve().parents[1] / "levels"
FIRST = LEVELS / "01_first_dig.json"
FIRST_IMAGE = FIRST.with_suffix(".png")  # its terrain image: copies of the level need it beside them


@pytest.fixture(autouse=True)
def _data_dir(tmp_path, monkeypatch):
    """Every test keeps its progress in its own folder, never in the user's."""
    monkeypatch.setenv("LIQUIDPLAY_DATA_DIR", str(tmp_path / "data"))
    yield
    if pygame.display.get_init():
        pygame.event.clear()  # no event of this test may reach the next one


def post(type_, **attrs):
    pygame.event.post(pygame.event.Event(type_, **attrs))


def key(k):
    post(pygame.KEYDOWN, key=k, mod=0, unicode="", scancode=0)


def screen_pos(app, world_point):
    x, y = app.view.to_screen(world_point)
    return (int(x), int(y))


def post_stroke(app, points):
    """A left-button drag through world ``points``: down, motions, up."""
    p0 = screen_pos(app, points[0])
    post(pygame.MOUSEBUTTONDOWN, pos=p0, button=1)
    prev = p0
    for p in points[1:]:
        q = screen_pos(app, p)
        post(pygame.MOUSEMOTION, pos=q, rel=(q[0] - prev[0], q[1] - prev[1]), buttons=(1, 0, 0))
        prev = q
    post(pygame.MOUSEBUTTONUP, pos=prev, button=1)


def first_app(**kw):
    return PlayApp([FIRST], start=0, **kw)


def test_window_fits_the_level_at_zoom_one():
    app = first_app()
    level = load_level(FIRST)
    assert app.screen.get_size() == (800, 600) == fit_window(level.world.size)
    assert app.view.scale == 1.0
    # A world larger than the largest window is scaled down, keeping its aspect ratio.
    assert fit_window((2560, 1600)) == (1280, 800)


def test_mouse_drag_digs_the_cells_under_the_stroke():
    app = first_app()
    before = app.game.scene.terrain.grid.copy()
    stroke = [(300.0, 300.0), (360.0, 330.0), (420.0, 330.0)]
    post_stroke(app, stroke)
    app.run(frames=1)
    after = app.game.scene.terrain.grid
    # Independent reference: the same stroke given to a headless session of the same level.
    ref = Game(load_level(FIRST))
    ref.dig(stroke, 16.0)
    ref.step()
    assert np.array_equal(after, ref.scene.terrain.grid)
    cs = app.game.scene.terrain.cell_size
    for x, y in stroke:  # the cells under the stroke were dirt and are empty now
        r, c = int(y // cs), int(x // cs)
        assert before[r, c] == 1 and after[r, c] == 0
    # Cells farther than the brush radius plus one cell diagonal from the stroke are untouched.
    rows, cols = np.indices(after.shape)
    centres = np.stack(((cols + 0.5) * cs, (rows + 0.5) * cs), axis=-1).reshape(-1, 2)
    a, b = np.array(stroke[:-1]), np.array(stroke[1:])
    d = np.full(len(centres), np.inf)
    for p, q in zip(a, b):
        t = np.clip(((centres - p) @ (q - p)) / ((q - p) @ (q - p)), 0, 1)
        d = np.minimum(d, np.hypot(*(centres - (p + t[:, None] * (q - p))).T))
    far = (d > 16.0 + cs * 0.75).reshape(after.shape)
    assert np.array_equal(after[far], before[far])
    assert app.game.input_log and isinstance(app.game.input_log[0], DigAction)


def test_a_drag_spread_over_frames_digs_one_connected_stroke():
    app = first_app()
    pts = [(300.0, 300.0), (330.0, 315.0), (360.0, 330.0)]
    post(pygame.MOUSEBUTTONDOWN, pos=screen_pos(app, pts[0]), button=1)
    app.run(frames=1)
    for p in pts[1:]:
        post(pygame.MOUSEMOTION, pos=screen_pos(app, p), rel=(0, 0), buttons=(1, 0, 0))
        app.run(frames=1)
    post(pygame.MOUSEBUTTONUP, pos=screen_pos(app, pts[-1]), button=1)
    app.run(frames=1)
    digs = [a for a in app.game.input_log if isinstance(a, DigAction)]
    # Each frame's piece starts where the previous one ended: no gap in the tunnel.
    assert [d.points for d in digs] == [(pts[0],), (pts[0], pts[1]), (pts[1], pts[2])]


def test_escape_pauses_and_the_simulation_stops():
    app = first_app()
    app.run(frames=10)
    key(pygame.K_ESCAPE)
    app.run(frames=1)
    assert app.paused
    frozen = app.game.state_hash()
    frame = app.game.frame
    post_stroke(app, [(300.0, 300.0), (400.0, 350.0)])  # no digging while paused either
    app.run(frames=30)
    assert app.game.state_hash() == frozen and app.game.frame == frame
    key(pygame.K_p)
    app.run(frames=5)
    assert not app.paused and app.game.frame == frame + 5


def test_r_restarts_to_the_initial_state_hash():
    app = first_app()
    initial = app.game.state_hash()
    post_stroke(app, [(150.0, 190.0), (260.0, 290.0)])
    app.run(frames=40)
    assert app.game.state_hash() != initial
    # Restart in the middle of a drag: the unfinished stroke must not dig into the new game.
    post(pygame.MOUSEBUTTONDOWN, pos=screen_pos(app, (400.0, 400.0)), button=1)
    post(pygame.MOUSEMOTION, pos=screen_pos(app, (450.0, 420.0)), rel=(0, 0), buttons=(1, 0, 0))
    key(pygame.K_r)
    app.tick(0.0)  # handle the events without stepping
    assert app.game.frame == 0
    assert app.game.state_hash() == initial
    app.run(frames=1)
    assert app.game.input_log == []


def test_physics_advances_in_whole_fixed_frames_capped_per_tick():
    app = first_app()
    app.tick(0.4 * FRAME)
    assert app.game.frame == 0  # not yet a whole frame
    app.tick(0.7 * FRAME)
    assert app.game.frame == 1  # 1.1 frames of real time: one step, 0.1 carried over
    app.tick(1.0)  # a one-second stall
    assert app.game.frame == 1 + MAX_STEPS_PER_TICK


def test_resized_window_maps_mouse_to_the_same_world_point():
    app = first_app()
    post(pygame.VIDEORESIZE, size=(400, 300), w=400, h=300)
    app.tick(0.0)
    assert app.screen.get_size() == (400, 300) and app.view.scale == 0.5
    post(pygame.MOUSEMOTION, pos=(150, 150), rel=(0, 0), buttons=(0, 0, 0))
    app.tick(0.0)
    assert app.brush_pos == (300.0, 300.0)


def test_f3_toggles_the_overlay():
    app = first_app()
    key(pygame.K_F3)
    app.run(frames=2)
    assert app.show_debug
    key(pygame.K_F3)
    app.run(frames=1)
    assert not app.show_debug


def test_recorded_solution_played_through_the_loop_wins_and_is_saved(tmp_path):
    folder = tmp_path / "levels"
    folder.mkdir()
    shutil.copy(FIRST, folder / "01.json")
    shutil.copy(FIRST, folder / "02.json")
    shutil.copy(FIRST_IMAGE, folder)
    app = PlayApp(find_levels(folder), start=0)
    level = app.game.level
    todo = sorted(level.solution, key=lambda a: a.frame)
    limit = int((level.world.time_limit or 60.0) / FRAME)
    k = 0
    while app.game.status == "playing" and app.game.frame < limit:
        while k < len(todo) and todo[k].frame <= app.game.frame:
            a = todo[k]
            if isinstance(a, DigAction):
                app.brush_radius = a.radius  # the player picks the recorded brush size
                post_stroke(app, a.points)
            else:
                post(pygame.MOUSEBUTTONDOWN, pos=screen_pos(app, a.position), button=1)
                post(pygame.MOUSEBUTTONUP, pos=screen_pos(app, a.position), button=1)
            k += 1
        app.run(frames=1)
    assert app.game.status == "won", app.game.reason
    # The loop reproduced the recorded actions exactly (same frame, points, radius).
    assert tuple(app.game.input_log) == tuple(todo)
    stars = app.game.stars
    saved = json.loads(progress_path().read_text())
    assert saved["levels"]["01.json"]["stars"] == stars == 3
    assert saved["levels"]["01.json"]["completed"] is True
    # N opens the next level after the win.
    key(pygame.K_n)
    app.run(frames=1)
    assert app.index == 1 and app.game.frame == 1


def test_level_select_reads_progress_and_locks_unwon_levels(tmp_path):
    folder = tmp_path / "levels"
    folder.mkdir()
    for name in ("01.json", "02.json", "03.json"):
        shutil.copy(FIRST, folder / name)
    shutil.copy(FIRST_IMAGE, folder)
    (folder / "04_broken.json").write_text("{ not json")
    progress_path().parent.mkdir(parents=True)
    progress_path().write_text(json.dumps(
        {"format": 1, "levels": {"01.json": {"stars": 2, "best_time": 9.0, "completed": True}}}))
    app = PlayApp(find_levels(folder))
    assert app.mode == "select"
    assert app.progress.stars("01.json") == 2
    assert app.unlocked() == [True, True, False, False]
    assert app.entries[3].level is None and app.entries[3].error
    cards = app._card_rects()
    post(pygame.MOUSEBUTTONDOWN, pos=cards[2].center, button=1)  # locked: stays in the select
    app.run(frames=1)
    assert app.mode == "select" and app.selected == 2
    post(pygame.MOUSEBUTTONDOWN, pos=cards[1].center, button=1)
    app.run(frames=1)
    assert app.mode == "level" and app.index == 1
    key(pygame.K_ESCAPE)  # pause …
    key(pygame.K_l)  # … and back to the levels
    app.run(frames=1)
    assert app.mode == "select" and app.game is None


def test_corrupt_progress_file_is_recovered_and_rewritten():
    path = progress_path()
    path.parent.mkdir(parents=True)
    path.write_bytes(b"\x00\xffnot json at all")
    progress = Progress.load()
    assert progress.levels == {} and progress.recovered
    assert path.with_name("progress.json.corrupt").exists()
    progress.record("01_first_dig.json", 3, 8.4)
    assert progress.save() == path
    again = Progress.load()
    assert again.stars("01_first_dig.json") == 3 and again.best_time("01_first_dig.json") == 8.4
    assert not again.recovered


def test_malformed_entries_are_dropped_and_the_good_fields_kept():
    path = progress_path()
    path.parent.mkdir(parents=True)
    path.write_text(json.dumps({"levels": {
        "a.json": {"stars": 1, "best_time": 3.0, "completed": True},
        "b.json": {"stars": "three"},
        "c.json": [1, 2],
        "d.json": {"stars": 2, "best_time": -1.0}}}))
    progress = Progress.load()
    # b and c hold nothing usable; d keeps its stars, only its negative time is dropped.
    assert sorted(progress.levels) == ["a.json", "d.json"]
    assert progress.stars("d.json") == 2 and progress.best_time("d.json") is None
    assert progress.unlocked(["a.json", "b.json", "c.json"]) == [True, True, False]


def test_progress_lives_in_the_data_dir_from_the_environment(tmp_path, monkeypatch):
    assert data_dir() == tmp_path / "data"
    monkeypatch.delenv("LIQUIDPLAY_DATA_DIR")
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    assert progress_path() == tmp_path / "xdg" / "liquidplay" / "progress.json"


def test_a_better_run_improves_the_record_a_worse_one_does_not():
    p = Progress(None)
    assert p.record("x", 1, 10.0)
    assert not p.record("x", 0, 12.0)
    assert p.record("x", 3, 11.0)
    assert (p.stars("x"), p.best_time("x")) == (3, 10.0)


def test_clicking_a_tap_spout_releases_it_instead_of_digging(tmp_path):
    data = json.loads(FIRST.read_text())
    data["spouts"] = [{"id": "tap", "position": [400, 30], "fluid": "water", "rate": 30,
                       "count": 10, "tap_to_release": True}]
    path = tmp_path / "tap.json"
    path.write_text(json.dumps(data))
    shutil.copy(FIRST_IMAGE, tmp_path)
    app = PlayApp([path], start=0)
    spout = app.game.scene.tap_spouts["tap"]
    assert not spout.enabled
    grid = app.game.scene.terrain.grid.copy()
    post(pygame.MOUSEBUTTONDOWN, pos=screen_pos(app, (405.0, 32.0)), button=1)
    post(pygame.MOUSEBUTTONUP, pos=screen_pos(app, (405.0, 32.0)), button=1)
    app.run(frames=1)
    assert spout.enabled
    assert [type(a) for a in app.game.input_log] == [TapAction]
    assert np.array_equal(app.game.scene.terrain.grid, grid)


def test_without_argument_the_shipped_levels_are_listed_in_order():
    assert find_levels() == sorted(LEVELS.glob("*.json"))
    assert find_levels(FIRST) == [FIRST]


def test_play_command_runs_headless_for_a_few_frames(tmp_path):
    import subprocess
    import sys

    env = dict(os.environ, SDL_VIDEODRIVER="dummy", SDL_AUDIODRIVER="dummy",
               LIQUIDPLAY_DATA_DIR=str(tmp_path))
    for target in (str(FIRST), str(LEVELS)):  # a level, and the level select of a folder
        proc = subprocess.run([sys.executable, "-m", "liquidplay.cli", "play", target,
                               "--frames", "3"], env=env, capture_output=True, text=True,
                              timeout=120)
        assert proc.returncode == 0, proc.stderr[-2000:]


def test_damaged_fields_lose_only_themselves_and_backups_are_numbered():
    path = progress_path()
    path.parent.mkdir(parents=True)
    text = ('{"levels": {"a.json": {"stars": 3, "best_time": NaN, "completed": true},'
            ' "b.json": {"stars": 2, "best_time": 1e400, "completed": true},'
            ' "c.json": {"stars": 1, "best_time": 7.5, "completed": true}, "d.json": 5}}')
    path.write_text(text)
    p = Progress.load()
    assert p.stars("a.json") == 3 and p.best_time("a.json") is None and p.completed("a.json")
    assert p.stars("b.json") == 2 and p.stars("c.json") == 1 and p.best_time("c.json") == 7.5
    assert p.recovered
    for k in range(3):  # three more corruptions: every one kept
        path.write_bytes(b"broken %d" % k)
        Progress.load()
    backups = Progress(path).backups()
    assert [b.name for b in backups] == ["progress.json.corrupt", "progress.json.corrupt.1",
                                         "progress.json.corrupt.2", "progress.json.corrupt.3"]
    assert backups[0].read_text() == text and backups[3].read_bytes() == b"broken 2"


def test_hostile_progress_files_never_hang_or_exhaust_memory():
    import threading

    path = progress_path()
    path.parent.mkdir(parents=True)
    cases = [lambda: path.write_bytes(b"[" * 100_000 + b"]" * 100_000),
             lambda: os.symlink("/dev/zero", path)]
    if hasattr(os, "mkfifo"):
        cases.append(lambda: os.mkfifo(path))
    with open(path, "wb") as f:  # sparse, over the size limit
        f.truncate(5 << 20)
    for make in [None] + cases:
        if make is not None:
            if os.path.lexists(path):
                os.remove(path)
            make()
        result = {}
        t = threading.Thread(target=lambda: result.setdefault("p", Progress.load()), daemon=True)
        t.start()
        t.join(10)
        assert not t.is_alive() and result["p"].levels == {} and result["p"].recovered
