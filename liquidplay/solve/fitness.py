"""One rollout of a genome in the headless :class:`~liquidplay.game.Game`, stopped early, scored.

A rollout rebuilds the level (a copied pymunk Space does not replay bit-identically), plays the
genome's actions and stops as soon as the outcome is decided:

- the game is won or lost (a forbidden fluid reached a drain, too little usable fluid is left to
  fill a goal, the time limit ran out);
- the horizon (simulated seconds) is reached;
- **settled**: every action has been played, nothing got better for ``SETTLE_SECONDS``, and
  everything is at rest — the fluid's 99th-percentile speed is below ``SETTLED_SPEED``, no spout
  is still emitting and no dynamic body moves. Resting fluid in a fixed terrain stays at rest,
  so such a game has nothing left to do but run out its clock;
- **stalled**: every action has been played and for ``STALL_SECONDS`` nothing got better — no
  goal received fluid, no duck filled, and no fluid came closer to a goal (fluid still sloshing,
  a fan blowing it round in a loop). A level in which nothing improves for that long is, in
  practice, lost.

The last two keep a failed rollout cheap; rollouts per second are the solver's speed.

"Closer to a goal" is measured **along open ground** when the search space's
:class:`~liquidplay.solve.routes.Routes` are given: the distance through empty space and dirt
(which a stroke can open) to each drain, duck and fluid-switch region, so fluid pooled behind a
rock wall beside the drain is not "close". Without them it is the straight-line distance.

Fitness, larger is better, ordered so a win beats everything: a win scores 1000 plus 100 per star
plus up to 100 for winning early; any rollout adds 400 × the goals' fill fraction (unless won)
and 200 × the closest approach (0 = no fluid got near a goal, 1 = fluid reached every drain,
uncollected duck and untriggered fluid switch), and loses up to 50 for forbidden fluid (poison,
ooze) delivered, 30 per ruined duck and 10 × dig length / (width + height), and a win up to
``WIN_DIG_WEIGHT`` more for its dig length: players like short solutions. The closest approach
gives the search a slope to climb long before the first win.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Outcome", "rollout", "score", "STALL_SECONDS", "SETTLE_SECONDS", "SETTLED_SPEED", "CHECK_FRAMES"]

STALL_SECONDS = 2.0
"""A rollout with every action played stops after this long (s) without progress."""

SETTLE_SECONDS = 0.5
"""... or after this long (s) without progress once everything is at rest."""

SETTLED_SPEED = 25.0
"""Fluid whose 99th-percentile particle speed is below this (px/s) is at rest: settled water
jitters at 3–20 px/s, flowing water runs at 50–500 px/s. Dynamic bodies use the same bound."""

CHECK_FRAMES = 15
"""Frames between two progress read-outs (0.25 s): cheap array reductions, not per particle."""


@dataclass(frozen=True)
class Outcome:
    """What one rollout did."""

    status: str
    """``won``, ``lost`` or ``playing`` (stopped at the horizon or stalled)."""
    stop: str
    """Why it stopped: ``won``, ``lost``, ``settled``, ``stalled`` or ``horizon``."""
    frames: int
    """Frames simulated (the win frame when won)."""
    stars: int
    goal_fraction: float
    """Mean fill of the drains, 0–1."""
    approach: float
    """Best closest approach of usable fluid (or flock) to the goals over the rollout, 0–1."""
    forbidden: int
    """Forbidden particles that reached a drain."""
    ruined: int
    """Ruined ducks."""
    dig_length: float
    """Total stroke length, px."""
    fitness: float

    @property
    def won(self) -> bool:
        return self.status == "won"


def _box_distance(pos: np.ndarray, box) -> np.ndarray:
    x0, y0, x1, y1 = box
    dx = np.maximum(np.maximum(x0 - pos[:, 0], pos[:, 0] - x1), 0.0)
    dy = np.maximum(np.maximum(y0 - pos[:, 1], pos[:, 1] - y1), 0.0)
    return np.hypot(dx, dy)


APPROACH_SCALE = 100.0
"""Distance (px) at which the closeness of fluid to a goal is 1/2: 1 / (1 + d / scale)."""


def _closeness(d: float) -> float:
    """0–1 closeness of a distance ``d`` (px): steep near the goal, where small moves matter."""
    return 1.0 / (1.0 + d / APPROACH_SCALE)


class _Progress:
    """Read-outs of how close a game is to its goals; ``update`` says whether anything improved."""

    def __init__(self, game, routes=None) -> None:
        level = game.level
        self.game = game
        self.routes = routes
        names = game.kind_names
        # (box, fluid kinds that count, done?) per drain, duck and fluid switch.
        self.targets = [(d.box, np.array([names.index(f) for f in d.accepts]), None) for d in level.drains]
        for d, state in zip(level.ducks, game.ducks.values()):
            x, y = d.position
            box = (x - d.radius, y - d.radius, x + d.radius, y + d.radius)
            self.targets.append((box, np.array([names.index(f) for f in d.accepts]), lambda s=state: s.collected))
        for sw in level.switches:
            t = sw.trigger
            if getattr(t, "fluids", None) and t.region is not None:
                state = game.switches[sw.id]
                kinds = np.array([names.index(f) for f in t.fluids if f in names], dtype=np.int64)
                self.targets.append((t.region, kinds, lambda s=state: s.on or s.fired))
        self.flock_goals = [(f.id, f.goal) for f in level.flocks if f.goal is not None]
        self.best = np.zeros(len(self.targets) + len(self.flock_goals))  # per target, 0–1
        self.fill = -1
        self.stars = -1

    def _closeness(self) -> np.ndarray:
        game = self.game
        fluid = game.scene.fluid
        pos, kinds = fluid.positions, fluid.kinds
        out = []
        for box, kinds_ok, done in self.targets:
            out.append(1.0 if done is not None and done() else self._near(pos, kinds, kinds_ok, box))
        flock = game.scene.flock
        for fid, goal in self.flock_goals:
            agents = flock.positions[game.scene.flock_groups[fid]]
            out.append(_closeness(float(np.median(_box_distance(agents, goal)))) if len(agents) else 0.0)
        return np.array(out)

    def _near(self, pos, kinds, kinds_ok, box) -> float:
        mine = np.flatnonzero(np.isin(kinds, kinds_ok)) if len(pos) else np.zeros(0, dtype=np.intp)
        if len(mine) == 0:
            return 0.0
        near = pos.take(mine, axis=0)
        if self.routes is not None:
            return _closeness(self.routes.distance(near, box))
        return _closeness(float(_box_distance(near, box).min()))

    def update(self) -> bool:
        game = self.game
        fill = sum(game.goal_fill(d.id) for d in game.level.drains)
        stars = game.stars
        close = self._closeness()
        # A closeness gain of 0.005 (~1 px at 30 px away) counts as progress; the wobble of
        # settled water does not.
        better = bool(fill > self.fill or stars > self.stars or np.any(close > self.best + 0.005))
        self.fill = max(self.fill, fill)
        self.stars = max(self.stars, stars)
        self.best = np.maximum(self.best, close)
        return better

    @property
    def approach(self) -> float:
        return float(self.best.mean()) if len(self.best) else 0.0


def _at_rest(game) -> bool:
    """Nothing moves: the fluid's 99th-percentile speed and every dynamic body's speed are below
    SETTLED_SPEED (px/s), and no spout is still emitting."""
    import pymunk

    sc = game.scene
    if any(s.enabled and not s.exhausted for s in sc.spouts.values()):
        return False
    if any(b.body_type == pymunk.Body.DYNAMIC and b.velocity.length > SETTLED_SPEED for b in sc.bodies.values()):
        return False
    v = sc.fluid.velocities
    if len(v) == 0:
        return True
    speed = np.hypot(v[:, 0], v[:, 1])
    return bool(np.percentile(speed, 99) < SETTLED_SPEED)


WIN_DIG_WEIGHT = 40.0
"""What a win loses, on top of the general dig penalty, per (width + height) px of dig, up to
that much dig (fitness points): among winners a short solution counts about as much as winning
40 % of the horizon sooner. Before a win it does not apply: the long strokes that bring the fluid
near a goal are what the search must find first."""


def score(won: bool, stars: int, frames: int, horizon: int, goal_fraction: float, approach: float,
          forbidden_fraction: float, ruined: int, dig_length: float, world_size) -> float:
    """The fitness of an outcome (see the module docstring for the weights and why)."""
    w, h = world_size
    f = 100.0 * stars + 200.0 * approach - 50.0 * min(1.0, forbidden_fraction) - 30.0 * ruined
    f -= 10.0 * dig_length / (w + h)
    if won:
        f += 1000.0 + 400.0 + 100.0 * (1.0 - frames / max(horizon, 1))
        f -= WIN_DIG_WEIGHT * min(1.0, dig_length / (w + h))
    else:
        f += 400.0 * goal_fraction
    return float(f)


def rollout(level, actions, horizon: int, dig_length: float = 0.0,
            stall_seconds: float = STALL_SECONDS, backend: str = "auto", routes=None) -> Outcome:
    """Play ``actions`` (DigAction/TapAction) on a fresh Game of ``level`` for at most ``horizon``
    frames, stopping early once decided (see the module docstring); returns the scored Outcome.
    ``routes``: the level's :class:`~liquidplay.solve.routes.Routes`, for distances along open
    ground (None: straight lines)."""
    from liquidplay.game import FRAME, Game

    game = Game(level, backend=backend)
    todo = sorted(actions, key=lambda a: a.frame)
    last = todo[-1].frame if todo else 0
    progress = _Progress(game, routes)
    stall_frames = int(round(stall_seconds / FRAME))
    settle_frames = int(round(SETTLE_SECONDS / FRAME))
    since = 0
    stop = "horizon"
    while game.frame < horizon:
        start = game.frame
        game.run([a for a in todo if a.frame >= start], frames=min(start + CHECK_FRAMES, horizon))
        if game.status != "playing":
            stop = game.status
            break
        improved = progress.update()
        since = 0 if improved or game.frame <= last else since + game.frame - start
        if since >= stall_frames:
            stop = "stalled"
            break
        if since >= settle_frames and _at_rest(game):
            stop = "settled"
            break
    progress.update()
    need = sum(d.amount for d in level.drains) or 1
    forbidden = 0
    for d in level.drains:
        for name in d.forbidden:
            forbidden += int(game.delivered[d.id][game.kind_names.index(name)])
    ruined = sum(1 for s in game.ducks.values() if s.ruined)
    won = game.status == "won"
    fitness = score(won, game.stars, game.frame, horizon, game.goal_fraction(), progress.approach,
                    forbidden / need, ruined, dig_length, level.world.size)
    return Outcome(game.status, stop, game.frame, game.stars, round(game.goal_fraction(), 4),
                   round(progress.approach, 4), forbidden, ruined, round(dig_length, 1), fitness)
