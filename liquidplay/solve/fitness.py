"""One rollout of a genome in the headless :class:`~liquidplay.game.Game`, stopped early, scored.

A rollout rebuilds the level (a copied pymunk Space does not replay bit-identically), plays the
genome's actions and stops as soon as the outcome is decided:

- the game is won or lost (a forbidden fluid reached a drain, too little usable fluid is left to
  fill a goal, the time limit ran out);
- the horizon (simulated seconds) is reached;
- **stalled**: every action has been played and for ``STALL_SECONDS`` nothing got better — no
  goal received fluid, no duck filled, and no fluid came closer to a goal. A level in which
  nothing improves for that long is, in practice, lost; this is what keeps a failed rollout
  cheap, and rollouts per second are the solver's speed.

Fitness, larger is better, ordered so a win beats everything: a win scores 1000 plus 100 per star
plus up to 100 for winning early; any rollout adds 400 × the goals' fill fraction (unless won)
and 200 × the closest approach (0 = no fluid got near a goal, 1 = fluid reached every goal and
uncollected duck), and loses up to 50 for forbidden fluid (poison, ooze) delivered, 30 per
ruined duck and 10 × dig length / (width + height): players like short solutions. The closest
approach gives the search a slope to climb long before the first win.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Outcome", "rollout", "score", "STALL_SECONDS", "CHECK_FRAMES"]

STALL_SECONDS = 2.0
"""A rollout with every action played stops after this long (s) without progress."""

CHECK_FRAMES = 15
"""Frames between two progress read-outs (0.25 s): cheap array reductions, not per particle."""


@dataclass(frozen=True)
class Outcome:
    """What one rollout did."""

    status: str
    """``won``, ``lost`` or ``playing`` (stopped at the horizon or stalled)."""
    stop: str
    """Why it stopped: ``won``, ``lost``, ``stalled`` or ``horizon``."""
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

    def __init__(self, game) -> None:
        level = game.level
        self.game = game
        names = game.kind_names
        self.drain_kinds = [np.array([names.index(f) for f in d.accepts]) for d in level.drains]
        self.duck_kinds = [np.array([names.index(f) for f in d.accepts]) for d in level.ducks]
        self.flock_goals = [(f.id, f.goal) for f in level.flocks if f.goal is not None]
        n = len(level.drains) + len(level.ducks) + len(self.flock_goals)
        self.best = np.zeros(n)  # per target, 0–1
        self.fill = -1
        self.stars = -1

    def _closeness(self) -> np.ndarray:
        game, level = self.game, self.game.level
        fluid = game.scene.fluid
        pos, kinds = fluid.positions, fluid.kinds
        out = []
        for d, kinds_ok in zip(level.drains, self.drain_kinds):
            out.append(self._near(pos, kinds, kinds_ok, d.box))
        for d, kinds_ok, state in zip(level.ducks, self.duck_kinds, game.ducks.values()):
            if state.collected:
                out.append(1.0)
            else:
                x, y = d.position
                out.append(self._near(pos, kinds, kinds_ok, (x - d.radius, y - d.radius, x + d.radius, y + d.radius)))
        flock = game.scene.flock
        for fid, goal in self.flock_goals:
            agents = flock.positions[game.scene.flock_groups[fid]]
            out.append(_closeness(float(np.median(_box_distance(agents, goal)))) if len(agents) else 0.0)
        return np.array(out)

    def _near(self, pos, kinds, kinds_ok, box) -> float:
        mine = np.flatnonzero(np.isin(kinds, kinds_ok)) if len(pos) else np.zeros(0, dtype=np.intp)
        if len(mine) == 0:
            return 0.0
        return _closeness(float(_box_distance(pos.take(mine, axis=0), box).min()))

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


def score(won: bool, stars: int, frames: int, horizon: int, goal_fraction: float, approach: float,
          forbidden_fraction: float, ruined: int, dig_length: float, world_size) -> float:
    """The fitness of an outcome (see the module docstring for the weights and why)."""
    w, h = world_size
    f = 100.0 * stars + 200.0 * approach - 50.0 * min(1.0, forbidden_fraction) - 30.0 * ruined
    f -= 10.0 * dig_length / (w + h)
    if won:
        f += 1000.0 + 400.0 + 100.0 * (1.0 - frames / max(horizon, 1))
    else:
        f += 400.0 * goal_fraction
    return float(f)


def rollout(level, actions, horizon: int, dig_length: float = 0.0,
            stall_seconds: float = STALL_SECONDS, backend: str = "auto") -> Outcome:
    """Play ``actions`` (DigAction/TapAction) on a fresh Game of ``level`` for at most ``horizon``
    frames, stopping early once decided (see the module docstring); returns the scored Outcome."""
    from liquidplay.game import FRAME, Game

    game = Game(level, backend=backend)
    todo = sorted(actions, key=lambda a: a.frame)
    last = todo[-1].frame if todo else 0
    progress = _Progress(game)
    stall_frames = int(round(stall_seconds / FRAME))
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
