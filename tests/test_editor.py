"""``liquidplay edit`` driven headless with injected pygame events: a level built from an empty
world, play-tested, its solution recorded, saved atomically, and passed by ``liquidplay check``."""

from __future__ import annotations

import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

pygame = pytest.importorskip("pygame", reason="the editor is the pygame front end (play extra)")

from liquidplay.check import check_level  # noqa: E402
from liquidplay.editor.app import Editor  # noqa: E402
from liquidplay.editor.document import LevelDocument, new_level  # noqa: E402
from liquidplay.level import LevelError, load_level  # noqa: E402
from liquidplay.level.elements import MATERIAL_CODE  # noqa: E402


class Driver:
    """Sends pygame events to an editor, in world coordinates."""

    def __init__(self, editor: Editor) -> None:
        self.ed = editor

    def scr(self, p):
        return tuple(int(round(v)) for v in self.ed.view.to_screen(p))

    def key(self, key, mod=0, text=""):
        self.ed.handle(pygame.event.Event(pygame.KEYDOWN, key=key, mod=mod, unicode=text))

    def type(self, text):
        for ch in text:
            self.ed.handle(pygame.event.Event(pygame.KEYDOWN, key=0, mod=0, unicode=ch))
        self.key(pygame.K_RETURN)

    def drag(self, *points, button=1):
        ev = pygame.event.Event
        self.ed.handle(ev(pygame.MOUSEBUTTONDOWN, pos=self.scr(points[0]), button=button))
        for p in points[1:]:
            self.ed.handle(ev(pygame.MOUSEMOTION, pos=self.scr(p), rel=(0, 0), buttons=(1, 0, 0)))
        self.ed.handle(ev(pygame.MOUSEBUTTONUP, pos=self.scr(points[-1]), button=button))

    def click(self, p):
        self.drag(p)


@pytest.fixture
def editor(tmp_path):
    doc = LevelDocument(new_level((320, 240), cell_size=4), tmp_path / "made.json")
    return Editor(document=doc, window_size=(640, 520))


def test_build_a_level_from_an_empty_world_play_it_record_save_and_check_passes(editor, tmp_path):
    d = Driver(editor)
    assert editor.validate()[0].json_path == "$.drains"  # the empty world has no goal yet
    # Terrain: a dirt box for the ground, a rock shelf, a cavity cut with a big round eraser.
    d.key(pygame.K_1)
    d.key(pygame.K_b)
    d.drag((0, 100), (320, 240))
    d.key(pygame.K_2)
    d.key(pygame.K_o)
    d.drag((160, 100), (160, 108))  # a rock circle, radius 8, on the surface
    d.key(pygame.K_e)
    for _ in range(8):
        d.key(pygame.K_RIGHTBRACKET)  # brush radius 12 → 28 px
    d.drag((250, 200), (280, 200))
    shapes = editor.doc.data["terrain"]["shapes"]
    assert [next(k for k in s if k != "material") for s in shapes] == ["box", "circle", "polyline"]
    assert shapes[2] == {"polyline": [[250.0, 200.0], [280.0, 200.0]], "width": 56.0, "material": "empty"}
    grid = editor.grid()
    assert grid[int(200 / 4), int(265 / 4)] == MATERIAL_CODE["empty"]
    assert grid[int(104 / 4), int(160 / 4)] == MATERIAL_CODE["rock"]
    assert grid[int(150 / 4), int(40 / 4)] == MATERIAL_CODE["dirt"]

    # Elements: a pool above the ground, a drain in the cavity; its amount typed, range enforced.
    d.key(pygame.K_a)  # place: pools
    d.click((60, 60))
    for _ in range(3):
        d.key(pygame.K_a)  # back to placing pools, then → spouts → drains
    d.click((265, 200))
    assert editor.selected == ("drains", 0)
    while editor.current_property() != "amount":
        d.key(pygame.K_TAB)
    d.key(pygame.K_RETURN)
    d.type("-5")
    assert editor.doc.data["drains"][0]["amount"] == 50 and "refused" in editor.message
    assert "$.drains[0].amount" in editor.message and "[1, 20000]" in editor.message
    d.key(pygame.K_RETURN)
    d.type("30")
    assert editor.doc.data["drains"][0]["amount"] == 30

    # A spout placed, rotated, then deleted; undo brings it back, redo removes it again.
    for _ in range(9):
        d.key(pygame.K_a)  # back to placing drains, then eight steps round to spouts
    assert editor.place_kind == "spouts"
    d.click((200, 40))
    d.key(pygame.K_r)
    assert editor.doc.data["spouts"][0]["angle"] == 105.0
    d.key(pygame.K_DELETE)
    assert "spouts" not in editor.doc.data
    d.key(pygame.K_z, pygame.KMOD_CTRL)
    assert editor.doc.data["spouts"][0]["angle"] == 105.0
    d.key(pygame.K_z, pygame.KMOD_CTRL | pygame.KMOD_SHIFT)
    assert "spouts" not in editor.doc.data
    # Move the pool with the select tool, snapped to the 10 px grid.
    d.key(pygame.K_s)
    d.key(pygame.K_g)
    d.drag((60, 60), (70, 50))
    assert editor.doc.data["pools"][0]["box"] == [30.0, 20.0, 110.0, 80.0]
    assert editor.validate() == []

    # Play-test: dig a tunnel from under the pool down to the cavity, keep it as the solution.
    d.key(pygame.K_F5)
    assert editor.play is not None
    d.drag((70, 96), (120, 130), (180, 160), (240, 190))
    for _ in range(600):
        editor.tick()
        if editor.play.game.status != "playing":
            break
    assert editor.play.game.status == "won"
    editor.draw()
    d.key(pygame.K_F6)
    assert editor.play is None and editor.doc.data["solution"][0]["frame"] == 0

    # Save (atomically) and check the file as `liquidplay check` does.
    d.key(pygame.K_s, pygame.KMOD_CTRL)
    path = tmp_path / "made.json"
    assert editor.message.startswith("saved") and path.is_file()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temp files left
    level = load_level(path)
    assert len(level.terrain.shapes) == 3 and len(level.solution) >= 1
    report = check_level(str(path), soak_seconds=2.0, no_input_seconds=5.0)
    assert report.ok, report.problems


def test_save_refuses_a_level_that_does_not_load_and_keeps_the_old_file(editor, tmp_path):
    d = Driver(editor)
    path = tmp_path / "made.json"
    path.write_text("old contents\n")
    d.key(pygame.K_s, pygame.KMOD_CTRL)  # an empty world: no drain, no fluid
    assert editor.message.startswith("not saved") and path.read_text() == "old contents\n"
    assert editor.problems and editor.problems[0].json_path == "$.drains"
    assert not [p for p in tmp_path.iterdir() if p.name != "made.json"]


def test_validation_marks_each_problem_at_its_place_with_its_json_path(editor):
    doc = editor.doc
    doc.add_element("pools", (60, 60))
    doc.add_element("drains", (200, 200))
    doc.add_element("ducks", (120, 150))
    doc.data["ducks"][0]["radius"] = 500  # as if typed into the file by hand
    problems = editor.validate()
    assert [p.json_path for p in problems] == ["$.ducks[0].radius"]
    assert problems[0].position == (120.0, 150.0)
    editor.draw()  # the marker and its label are drawn without error
    with pytest.raises(LevelError):
        doc.save()


def test_every_element_kind_can_be_placed_and_keeps_the_level_loadable(editor):
    doc = editor.doc
    doc.add_element("pools", (60, 60))
    doc.add_element("drains", (200, 200))
    from liquidplay.editor.document import ELEMENT_SECTIONS

    with pytest.raises(ValueError, match="gate, spout or field first"):
        doc.add_element("switches", (150, 120))
    for section in [s for s in ELEMENT_SECTIONS if s != "switches"] + ["switches"]:
        doc.add_element(section, (150, 120))
        assert editor.validate() == [], section
    gate = doc.data["gates"][0]["id"]
    assert doc.data["switches"][0]["actions"] == [{"open_gate": gate}]
    assert doc.set_property("switches", 0, "actions", [{"close_gate": gate}]) is None
    assert doc.rotate_element("fields", 0, 30) and doc.data["fields"][0]["direction"] == 30.0
    assert doc.rotate_element("gates", 0, -15) and doc.data["gates"][0]["body"]["angle"] == -15.0
    assert not doc.rotate_element("ducks", 0, 15)
    doc.move_element("gates", 0, 10, 5)
    assert doc.data["gates"][0]["path"][0] == [160.0, 125.0]
    assert editor.validate() == []
    # Out-of-range values are refused with the loader's message; the data is unchanged.
    assert "spread" in doc.set_property("fields", 0, "spread", 500)
    assert "count" in doc.set_property("flocks", 0, "count", 0)


def test_a_shipped_image_level_opens_draws_and_zooms(tmp_path):
    from liquidplay.level import default_levels_dir

    ed = Editor(default_levels_dir() / "01_first_dig.json", window_size=(500, 400))
    before = ed.view.scale
    ed.handle(pygame.event.Event(pygame.KEYDOWN, key=pygame.K_RIGHT, mod=0, unicode=""))
    surf = ed.draw()
    assert surf.get_size() == (500, 400) and ed.grid().shape == (300, 400)
    assert np.count_nonzero(ed.grid() == MATERIAL_CODE["rock"]) > 1000
    assert ed.view.scale == before
    # Saved elsewhere, the image beside the level would be missing: refused, nothing written.
    assert not ed.save(tmp_path / "copy.json") and "image" in ed.message
    assert not list(tmp_path.iterdir())


def test_polygon_tool_zoom_pan_and_switch_links_work_from_events(editor):
    """The controls the end-to-end test does not use: a polygon clicked vertex by vertex and
    closed with Enter becomes a terrain ``polygon`` shape; Ctrl+wheel zooms about the view and
    a right-button drag pans it (the same world point then sits elsewhere on screen); the plain
    wheel resizes the brush; ``L`` links the selected switch to the gate clicked next."""
    d = Driver(editor)
    d.key(pygame.K_2)  # rock
    d.key(pygame.K_p)
    for p in ((40, 40), (120, 40), (80, 120)):
        d.click(p)
    d.key(pygame.K_RETURN)
    shape = editor.doc.data["terrain"]["shapes"][-1]
    assert shape == {"polygon": [[40.0, 40.0], [120.0, 40.0], [80.0, 120.0]], "material": "rock"}
    grid = editor.grid()
    assert grid[int(60 / 4), int(80 / 4)] == MATERIAL_CODE["rock"]  # inside the triangle
    assert grid[int(100 / 4), int(50 / 4)] == MATERIAL_CODE["empty"]  # outside it
    d.key(pygame.K_p)
    d.click((200, 200))
    d.key(pygame.K_ESCAPE)  # a polygon left open is dropped
    d.key(pygame.K_RETURN)
    assert len(editor.doc.data["terrain"]["shapes"]) == 1

    radius = editor.brush_radius
    editor.handle(pygame.event.Event(pygame.MOUSEWHEEL, x=0, y=1))
    assert editor.brush_radius == radius + 2.0 and editor.zoom == 1.0
    before = d.scr((160, 120))
    pygame.key.set_mods(pygame.KMOD_CTRL)
    try:
        editor.handle(pygame.event.Event(pygame.MOUSEWHEEL, x=0, y=1))
    finally:
        pygame.key.set_mods(0)
    assert editor.zoom == 1.25
    zoomed = d.scr((160, 120))
    assert zoomed != before
    ev = pygame.event.Event
    editor.handle(ev(pygame.MOUSEBUTTONDOWN, pos=(300, 200), button=3))
    editor.handle(ev(pygame.MOUSEMOTION, pos=(340, 220), rel=(40, 20), buttons=(0, 0, 1)))
    editor.handle(ev(pygame.MOUSEBUTTONUP, pos=(340, 220), button=3))
    panned = d.scr((160, 120))
    assert (panned[0] - zoomed[0], panned[1] - zoomed[1]) == (40, 20)
    assert editor.doc.data["terrain"]["shapes"][-1]["material"] == "rock"  # a pan paints nothing

    editor.doc.add_element("gates", (250, 60))
    editor.doc.add_element("switches", (250, 180))
    d.key(pygame.K_s)
    d.click((250, 180))
    assert editor.selected == ("switches", 0)
    d.key(pygame.K_l)
    d.click(editor.doc.data["gates"][0]["path"][0])
    gate = editor.doc.data["gates"][0]["id"]
    assert editor.doc.data["switches"][0]["actions"][-1] == {"toggle_gate": gate}
