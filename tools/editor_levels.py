"""Build levels 13–15 in the level editor by sending it the events a designer's session would.

Each level is made from an empty 800×600 world with 2 px cells: terrain painted with boxes,
circles, polygons and round brushes, elements placed and their properties typed, then
play-tested in the editor with a scripted mouse dig, kept as the solution (F6) and saved
(Ctrl+S, atomic, only if it loads). Run headless from the repository root:
``SDL_VIDEODRIVER=dummy python tools/editor_levels.py [levels/]``.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

import pygame  # noqa: E402

from liquidplay.editor.app import Editor  # noqa: E402
from liquidplay.editor.document import LevelDocument, new_level  # noqa: E402

K = pygame


class Session:
    """A designer at the editor: keys, drags and typed values, in world coordinates."""

    def __init__(self, path: Path, name: str, description: str) -> None:
        doc = LevelDocument(new_level((800, 600), cell_size=2), path)
        doc.data["name"], doc.data["description"] = name, description
        self.ed = Editor(document=doc, window_size=(1000, 760))

    def _scr(self, p):
        return tuple(int(round(v)) for v in self.ed.view.to_screen(p))

    def key(self, key, mod=0, text=""):
        self.ed.handle(pygame.event.Event(K.KEYDOWN, key=key, mod=mod, unicode=text))

    def drag(self, *points):
        ev = pygame.event.Event
        self.ed.handle(ev(K.MOUSEBUTTONDOWN, pos=self._scr(points[0]), button=1))
        for p in points[1:]:
            self.ed.handle(ev(K.MOUSEMOTION, pos=self._scr(p), rel=(0, 0), buttons=(1, 0, 0)))
        self.ed.handle(ev(K.MOUSEBUTTONUP, pos=self._scr(points[-1]), button=1))

    def material(self, name):
        self.key({"dirt": K.K_1, "rock": K.K_2, "algae": K.K_3, "hot": K.K_4, "cold": K.K_5,
                  "empty": K.K_e}[name])

    def box(self, material, a, b):
        self.material(material)
        self.key(K.K_b)
        self.drag(a, b)

    def circle(self, material, centre, radius):
        self.material(material)
        self.key(K.K_o)
        self.drag(centre, (centre[0] + radius, centre[1]))

    def polygon(self, material, points):
        self.material(material)
        self.key(K.K_p)
        for p in points:
            self.drag(p)
        self.key(K.K_RETURN)

    def brush(self, material, radius, *points):
        self.material(material)
        while self.ed.brush_radius < radius:
            self.key(K.K_RIGHTBRACKET)
        while self.ed.brush_radius > radius:
            self.key(K.K_LEFTBRACKET)
        self.drag(*points)

    def place(self, section, at, **props):
        self.key(K.K_a)
        while self.ed.place_kind != section:
            self.key(K.K_a)
        self.drag(at)
        assert self.ed.selected is not None and self.ed.selected[0] == section, self.ed.message
        for key, value in props.items():
            self.set(key, value)
        return self.ed.selected

    def set(self, key, value):
        import json

        for _ in range(len(self.ed.properties())):
            if self.ed.current_property() == key:
                break
            self.key(K.K_TAB)
        else:
            raise KeyError(key)
        self.key(K.K_RETURN)
        for ch in json.dumps(value):
            self.key(0, text=ch)
        self.key(K.K_RETURN)
        if self.ed.message.startswith("refused"):
            raise ValueError(self.ed.message)

    def play(self, strokes, frames=1800, radius=14):
        """Play-test: each stroke is (frame, points); keep the play as the solution if it wins."""
        self.ed.brush_radius = radius
        self.key(K.K_F5)
        assert self.ed.play is not None, self.ed.message
        todo = sorted(strokes)
        for _ in range(frames):
            while todo and todo[0][0] <= self.ed.play.game.frame:
                _, points = todo.pop(0)
                self.drag(*points)
            self.ed.tick()
            if self.ed.play.game.status != "playing":
                break
        status = self.ed.play.game.status
        print(f"  play-test: {status} at {self.ed.play.game.time:.1f} s, stars {self.ed.play.game.stars}")
        self.key(K.K_F6 if status == "won" else K.K_F5)
        return status

    def save(self):
        self.key(K.K_s, K.KMOD_CTRL)
        print(" ", self.ed.message)
        return self.ed.message.startswith("saved")


def border(s: Session) -> None:
    s.box("rock", (0, 0), (16, 600))
    s.box("rock", (784, 0), (800, 600))
    s.box("rock", (0, 584), (800, 600))


def boulder(path: Path) -> bool:
    s = Session(path, "Round the boulder",
                "A round boulder sits in the dirt between the water and the drain. Dig a curved "
                "tunnel over it and down the far side; the ducks mark the way.")
    s.box("dirt", (0, 120), (800, 600))
    border(s)
    s.box("empty", (40, 50), (200, 170))            # the water's cup
    s.box("rock", (36, 170), (204, 184))            # its rock floor
    s.circle("rock", (400, 380), 95)                # the boulder
    s.brush("empty", 40, (690, 500), (700, 520))    # the drain's cave, dug round
    s.place("pools", (120, 110))
    s.set("box", [44, 60, 196, 166])
    s.place("drains", (695, 520), amount=100)
    s.place("ducks", (300, 235))
    s.place("ducks", (520, 255))
    s.place("ducks", (610, 400))
    won = s.play([(10, [(205, 160), (250, 200), (300, 235), (400, 250), (520, 255), (580, 320),
                        (610, 400), (660, 470), (690, 500)])], radius=14)
    return won == "won" and s.save()


def funnel(path: Path) -> bool:
    s = Session(path, "Spout and funnel",
                "A spout pours into a rock funnel whose neck is plugged with dirt. Open the neck; "
                "the water runs on down to the drain.")
    s.box("dirt", (0, 200), (800, 600))
    border(s)
    s.polygon("rock", [(120, 200), (380, 420), (380, 440), (100, 220)])   # the funnel's left arm
    s.polygon("rock", [(680, 200), (700, 220), (420, 440), (420, 420)])   # and its right arm
    s.box("empty", (140, 200), (660, 230))
    s.polygon("empty", [(140, 230), (660, 230), (410, 430), (390, 430)])   # the funnel's bowl
    s.brush("empty", 36, (400, 520), (400, 530))                          # the drain's cave
    s.place("spouts", (400, 40), rate=20, count=400, speed=100)
    s.place("drains", (400, 530), amount=120)
    s.set("box", [350, 505, 450, 560])
    s.place("ducks", (400, 330))
    s.place("ducks", (400, 460))
    won = s.play([(60, [(400, 420), (400, 450), (400, 490)])], frames=2400, radius=12)
    return won == "won" and s.save()


def gate(path: Path) -> bool:
    s = Session(path, "Switch the gate",
                "A gate shuts the shaft to the drain. Fill the switch chamber first: its switch "
                "slides the gate open. Then lead the water on to the shaft.")
    s.box("dirt", (0, 100), (800, 600))
    border(s)
    s.box("empty", (40, 40), (220, 150))            # the water's cup
    s.box("rock", (36, 150), (224, 164))
    s.box("empty", (300, 290), (410, 365))          # the switch chamber
    s.box("rock", (296, 365), (414, 376))
    s.box("empty", (560, 440), (760, 572))          # the drain's chamber
    s.box("empty", (640, 330), (680, 440))          # the shaft down to it
    s.place("pools", (130, 95))
    s.set("box", [44, 44, 216, 146])
    s.place("drains", (660, 530), amount=80)
    s.set("box", [575, 490, 745, 570])
    s.place("gates", (660, 420))
    s.set("path", [[660, 420], [750, 420]])
    s.place("switches", (355, 345))
    s.set("trigger", {"fluid": {"region": [305, 320, 405, 362], "amount": 20}})
    s.place("ducks", (355, 320))
    won = s.play([(10, [(226, 140), (260, 220), (300, 300)]),
                  (200, [(405, 330), (520, 335), (640, 340)])], frames=2400, radius=13)
    return won == "won" and s.save()


def main(folder: str = "levels") -> int:
    out = Path(folder)
    ok = True
    for name, build in (("13_round_the_boulder.json", boulder), ("14_spout_and_funnel.json", funnel),
                        ("15_switch_the_gate.json", gate)):
        print(name)
        ok &= build(out / name)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
