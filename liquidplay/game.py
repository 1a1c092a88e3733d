"""A game session: a Level built into live objects, player actions, rules, events and replay.

>>> game = Game(load_level("levels/01_first_dig.json"))        # doctest: +SKIP
>>> game.dig([(150, 190), (260, 290)], radius=16)               # doctest: +SKIP
>>> while game.status == "playing": game.step()                  # doctest: +SKIP

One ``step()`` is one fixed frame of ``FRAME`` seconds, in this order (why in comments below):

1. the frame's queued player actions (dig strokes, taps) — everything this frame sees them;
2. switches read last frame's state and fire their actions (gates, spouts, fields);
3. gates drive toward their target;
4. ``World.step``: fields, the fluid coupled to the bodies (spouts, substeps, drains), agents,
   then ``space.step``;
5. particles left inside solid terrain are pushed out; reactions; ducks absorb;
6. goals and rules decide the status.

The session is deterministic: the same Level and the same input log give the same
``state_hash()`` in every run and process. Replays rebuild from the Level.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np

from liquidplay.body_guard import TerrainGuard
from liquidplay.build import build_scene
from liquidplay.level import DigAction, TapAction
from liquidplay.reactions import ReactionEngine
from liquidplay.world import World

__all__ = ["Game", "GameEvent", "Replay", "FRAME"]

FRAME = 1.0 / 60.0
"""The fixed frame, s. Never feed variable clock deltas into the physics."""

SPACE_SUBSTEPS = 2
"""pymunk steps per frame: bodies resting in water are steadier at 1/120 s."""

TAP_RADIUS = 30.0
"""How close (px) a tap must be to a tappable spout."""


@dataclass(frozen=True)
class GameEvent:
    """Something the rules noticed during a frame."""

    frame: int
    type: str  # "duck_filled", "duck_ruined", "switch_on", "switch_off", "delivered", "won", "lost", …
    target: str = ""
    detail: str = ""


@dataclass
class DuckState:
    filled: int = 0
    collected: bool = False
    ruined: bool = False


@dataclass
class SwitchState:
    on: bool = False
    fired: bool = False


@dataclass
class Counters:
    """Particle bookkeeping: present = initial + emitted − drained − consumed − expired."""

    initial: int = 0
    consumed: int = 0  # absorbed by ducks and destroyed by reactions


class Game:
    """A playable session of ``level``; headless, no pygame."""

    def __init__(self, level, backend: str = "auto", stop_when_done: bool = True) -> None:
        """``stop_when_done=False`` keeps simulating after a win or loss (soak tests, menus)."""
        self.level = level
        self.stop_when_done = stop_when_done
        self.scene = build_scene(level, backend)
        self.world = World(self.scene.space, self.scene.fluid, self.scene.flock, self.scene.fields,
                           space_substeps=SPACE_SUBSTEPS)
        fluid = self.scene.fluid
        self.kind_names = [k.name for k in fluid.definition.kinds]
        self.reactions = ReactionEngine(level.reactions, self.kind_names,
                                        touch_distance=1.2 * level.world.spacing, seed=level.world.seed)
        self.frame = 0
        self.status = "playing"
        self.reason = ""
        self.events: list[GameEvent] = []
        self.history: list[GameEvent] = []
        self.input_log: list[DigAction | TapAction] = []
        self._queued: list[DigAction | TapAction] = []
        self.ducks = {d.id: DuckState() for d in level.ducks}
        self.switches = {s.id: SwitchState() for s in level.switches}
        self.delivered = {d.id: np.zeros(len(self.kind_names), dtype=np.int64) for d in level.drains}
        self._drains = {d.id: fluid.add_drain(d.box) for d in level.drains}
        self.counters = Counters(initial=fluid.count)
        self._accepted = {d.id: [self.kind_names.index(f) for f in d.accepts] for d in level.drains}
        self._forbidden = {d.id: [self.kind_names.index(f) for f in d.forbidden] for d in level.drains}
        # The rules are fixed for the session: which kinds can still become a drain's fluid.
        self._usable_kinds = {d.id: np.array(sorted(self.reactions.converts_to(set(self._accepted[d.id]))),
                                          dtype=np.intp)
                              for d in level.drains}
        # Per kind, whether a duck takes it / is ruined by it: one lookup per particle near the
        # duck (``np.isin`` cost ~10 us a call, two a duck a frame).
        self._duck_kinds = {d.id: (self._kind_table(d.accepts), self._kind_table(d.ruined_by))
                            for d in level.ducks}
        self._guard = TerrainGuard(self.scene.terrain, self.scene.bodies.values())
        self.stranded = 0
        self.flock_goal_reached = {f.id: False for f in level.flocks}

    def _kind_table(self, names) -> np.ndarray:
        """(number of kinds,) bool: True at the index of each fluid kind in ``names``."""
        table = np.zeros(len(self.kind_names), dtype=bool)
        table[[self.kind_names.index(f) for f in names]] = True
        return table

    # -- player actions --------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Simulated time, s."""
        return self.frame * FRAME

    def dig(self, points, radius: float) -> None:
        """Queue a dig stroke (polyline, px) with a brush ``radius`` (px) for the next frame."""
        pts = tuple((float(x), float(y)) for x, y in points)
        self._queued.append(DigAction(self.frame, pts, float(radius)))

    def tap(self, position) -> None:
        """Queue a tap at ``position`` (px) for the next frame (releases tap-to-release spouts)."""
        self._queued.append(TapAction(self.frame, (float(position[0]), float(position[1]))))

    def queue(self, action) -> None:
        """Queue a recorded :class:`DigAction` or :class:`TapAction` for the next frame."""
        if isinstance(action, DigAction):
            self.dig(action.points, action.radius)
        elif isinstance(action, TapAction):
            self.tap(action.position)
        else:
            raise TypeError(f"not a DigAction or TapAction: {action!r}")

    def _perform(self, action) -> None:
        if isinstance(action, DigAction):
            if self.level.rules.allow_digging and len(action.points) > 0:
                self.scene.terrain.dig(action.points, action.radius)
        else:
            for sid, spout in self.scene.tap_spouts.items():
                sx, sy = spout.definition.position
                if np.hypot(action.position[0] - sx, action.position[1] - sy) <= TAP_RADIUS:
                    spout.enabled = not spout.enabled
                    self._event("spout_tapped", sid, "on" if spout.enabled else "off")

    # -- the frame ---------------------------------------------------------------------------
    def step(self) -> str:
        """Advance one fixed frame; returns the status ("playing", "won" or "lost")."""
        self.events = []
        if self.status != "playing" and self.stop_when_done:
            return self.status
        sc = self.scene
        fluid = sc.fluid
        # 1. Player input first, so particles and bodies see new terrain in this very frame.
        for action in self._queued:
            self._perform(action)
            self.input_log.append(action)
        self._queued = []
        # 2-3. Switches act on what last frame left; gates then move toward their targets.
        self._update_switches()
        for gate in sc.gates.values():
            gate.drive(FRAME)
        # 4. Fields, fluid (coupled to the bodies), agents, then the Space: World's fixed order.
        # The guard puts back a body the frame pushed into or through the rock.
        self._guard.remember()
        self.world.step(FRAME)
        self._guard.enforce()
        # 5. Terrain changed by digs or reactions must not hold particles inside it.
        self._push_out_of_terrain()
        result = self.reactions.step(fluid, sc.terrain)
        self.counters.consumed += int(result.destroyed.sum())
        self._update_ducks()
        self._update_drains()
        self._update_flocks()
        self.frame += 1
        self._update_status()
        return self.status

    def run(self, actions=(), frames: int | None = None, until_done: bool = True) -> str:
        """Play ``actions`` (DigAction/TapAction with frames) for ``frames`` frames or until done."""
        replay = Replay(actions)
        limit = frames if frames is not None else int(self._time_limit() / FRAME) + 1
        while self.frame < limit:
            replay.queue_due(self)
            self.step()
            if until_done and self.status != "playing":
                break
        return self.status

    def _time_limit(self) -> float:
        return self.level.world.time_limit or 120.0

    # -- rules -------------------------------------------------------------------------------
    def _event(self, type_: str, target: str = "", detail: str = "") -> None:
        e = GameEvent(self.frame, type_, target, detail)
        self.events.append(e)
        self.history.append(e)

    def _push_out_of_terrain(self) -> None:
        fluid = self.scene.fluid
        if fluid.count == 0:
            return
        pos = fluid.positions
        stuck = np.flatnonzero(self.scene.terrain.solid_at(pos))
        if len(stuck):
            fluid.set_positions(stuck, self.scene.terrain.push_out(pos[stuck]))

    def _update_ducks(self) -> None:
        fluid = self.scene.fluid
        if fluid.count == 0:
            return
        pos = fluid.positions
        kinds = fluid.kinds
        absorbed = []
        for d in self.level.ducks:
            state = self.ducks[d.id]
            if state.collected or state.ruined:
                continue
            near = np.flatnonzero(np.hypot(pos[:, 0] - d.position[0], pos[:, 1] - d.position[1])
                                  <= d.radius + fluid.radius)
            if len(near) == 0:
                continue
            accepts, ruins = self._duck_kinds[d.id]
            near_kinds = kinds.take(near)
            if ruins.take(near_kinds).any():
                state.ruined = True
                self._event("duck_ruined", d.id)
                continue
            take = near[accepts.take(near_kinds)]
            take = take[: max(0, d.amount - state.filled)]
            state.filled += len(take)
            absorbed.append(take)
            if state.filled >= d.amount:
                state.collected = True
                self._event("duck_filled", d.id)
        if absorbed:
            gone = np.unique(np.concatenate(absorbed))
            if len(gone):
                self.counters.consumed += fluid.remove(gone)

    def _update_drains(self) -> None:
        for d in self.level.drains:
            got = self._drains[d.id].last
            self.delivered[d.id] += got
            bad = [self.kind_names[k] for k in self._forbidden[d.id] if got[k] > 0]
            if bad:
                self._lose(f"{bad[0]} reached the drain {d.id!r}")
            if got.sum():
                self._event("delivered", d.id, str(int(got.sum())))

    def _update_flocks(self) -> None:
        flock = self.scene.flock
        if flock is None:
            return
        for e in flock.events:
            if e.type == "stranded":
                self.stranded += 1
                self._event("agent_stranded", e.kind, str(e.index))
        for fdef in self.level.flocks:
            idx = self.scene.flock_groups[fdef.id]
            if fdef.must_survive and np.any(flock.stranded[idx]):
                self._lose(f"an agent of flock {fdef.id!r} was stranded")
            if fdef.goal is not None and not self.flock_goal_reached[fdef.id]:
                x0, y0, x1, y1 = fdef.goal
                p = flock.positions[idx]
                inside = (p[:, 0] >= x0) & (p[:, 0] <= x1) & (p[:, 1] >= y0) & (p[:, 1] <= y1)
                if inside.mean() >= 0.5:
                    self.flock_goal_reached[fdef.id] = True
                    self._event("flock_goal", fdef.id)

    def _switch_condition(self, sdef) -> bool:
        trig = sdef.trigger
        sc = self.scene
        if hasattr(trig, "body"):  # BodyTrigger
            body = sc.bodies[trig.body]
            x, y = body.position
            x0, y0, x1, y1 = trig.region
            return x0 <= x <= x1 and y0 <= y <= y1
        fluid = sc.fluid
        if fluid.count == 0:
            return False
        kinds = [self.kind_names.index(f) for f in trig.fluids]
        mask = np.isin(fluid.kinds, kinds)
        pos = fluid.positions
        if trig.region is not None:
            x0, y0, x1, y1 = trig.region
            inside = mask & (pos[:, 0] >= x0) & (pos[:, 0] <= x1) & (pos[:, 1] >= y0) & (pos[:, 1] <= y1)
            return int(inside.sum()) >= trig.amount
        # Touching a shape: the fluid's contacts of the last step, counted by kind.
        contacts = fluid.contacts
        count = 0
        for shape in sc.shapes[trig.shape]:
            if contacts.index(shape) >= 0:
                count += sum(contacts.count_of(shape, k) for k in kinds)
        return count >= trig.amount

    def _update_switches(self) -> None:
        for sdef in self.level.switches:
            state = self.switches[sdef.id]
            cond = self._switch_condition(sdef)
            if sdef.mode == "latching":
                if cond and not state.fired:
                    state.fired = state.on = True
                    self._event("switch_on", sdef.id)
                    self._act(sdef.actions, forward=True)
            else:
                if cond != state.on:
                    state.on = cond
                    self._event("switch_on" if cond else "switch_off", sdef.id)
                    self._act(sdef.actions, forward=cond)

    def _act(self, actions, forward: bool) -> None:
        sc = self.scene
        for a in actions:
            if a.kind in ("open_gate", "close_gate", "toggle_gate"):
                gate = sc.gates[a.target]
                if a.kind == "toggle_gate":
                    gate.open = not gate.open
                else:
                    want = a.kind == "open_gate"
                    gate.open = want if forward else not want
            elif a.kind == "toggle_spout":
                spout = sc.spouts[a.target]
                spout.enabled = not spout.enabled
            elif a.kind == "toggle_field" and sc.fields is not None:
                k = sc.field_index[a.target]
                sc.fields.set_enabled(k, not sc.fields.enabled[k])

    def _lose(self, reason: str) -> None:
        if self.status == "playing":
            self.status = "lost"
            self.reason = reason
            self._event("lost", detail=reason)

    def required_fish_out_of_water(self) -> int:
        """Agents of ``must_survive`` water flocks out of water this frame.

        A fish is in water when the fluid around it holds at least the flock's ``wet_count``
        particles per h×h cell (h: the fluid's kernel radius; ``Flock.in_water``). One out of
        water for its ``stranded_time`` (2 s) is stranded and the level is lost; before that the
        level cannot be won: a win waits until every required fish is back in water."""
        flock = self.scene.flock
        if flock is None or not len(flock.in_water):
            return 0
        dry = 0
        for fdef in self.level.flocks:
            if fdef.must_survive and fdef.kind == "fish":
                dry += int(np.count_nonzero(~flock.in_water[self.scene.flock_groups[fdef.id]]))
        return dry

    def goal_fill(self, drain_id: str) -> int:
        """Accepted particles delivered to drain ``drain_id`` so far."""
        return int(self.delivered[drain_id][self._accepted[drain_id]].sum())

    def _update_status(self) -> None:
        if self.status != "playing":
            return
        rules = self.level.rules
        drains = self.level.drains
        full = [self.goal_fill(d.id) >= d.amount for d in drains]
        goals_ok = (all(full) if rules.win_requires == "all_goals" else any(full)) if drains else True
        if rules.win_requires == "all_goals":
            goals_ok = goals_ok and all(self.flock_goal_reached[f.id] for f in self.level.flocks
                                        if f.goal is not None)
        if goals_ok and self.stars >= rules.min_ducks and not self.required_fish_out_of_water():
            self.status = "won"
            self.reason = "every goal is full" if drains else "the flock reached its goal"
            self._event("won", detail=self.reason)
            return
        # Too little usable fluid left to win?
        for d in drains:
            need = d.amount - self.goal_fill(d.id)
            if need > 0 and self.usable_fluid(d.id) < need:
                self._lose(f"not enough fluid left to fill {d.id!r}")
                return
        limit = self.level.world.time_limit
        if limit is not None and self.time >= limit:
            self._lose("time is up")

    def usable_fluid(self, drain_id: str) -> float:
        """Particles that could still reach the drain: present, convertible, or yet to be emitted."""
        usable = self._usable_kinds[drain_id]
        fluid = self.scene.fluid
        present = int(np.bincount(fluid.kinds, minlength=len(self.kind_names)).take(usable).sum()) if fluid.count else 0
        future = 0.0
        for spout in self.scene.spouts.values():
            if np.isin(spout.definition.kind, usable):
                if spout.definition.count is None:
                    return float("inf")
                future += spout.definition.count - spout.emitted
        return present + future

    # -- read-outs ---------------------------------------------------------------------------
    @property
    def stars(self) -> int:
        """Ducks collected (0–3)."""
        return sum(1 for s in self.ducks.values() if s.collected)

    def goal_fraction(self) -> float:
        """Mean fill of the drains, 0–1 (for the HUD)."""
        if not self.level.drains:
            return 0.0
        return float(np.mean([min(1.0, self.goal_fill(d.id) / d.amount) for d in self.level.drains]))

    def particle_balance(self) -> int:
        """initial + emitted − drained − consumed − expired − present: zero when no particle is
        lost (expired: removed at the end of their kind's lifetime)."""
        f = self.scene.fluid
        return int(self.counters.initial + f.emitted.sum() - f.drained.sum()
                   - self.counters.consumed - f.expired.sum() - f.count)

    def state_hash(self) -> str:
        """SHA-256 of every piece of simulation state, in a fixed order."""
        sc = self.scene
        f = sc.fluid
        h = hashlib.sha256()
        h.update(np.int64(self.frame).tobytes())
        order = np.argsort(f.ids, kind="stable")
        for arr in (f.ids[order], f.positions[order], f.velocities[order], f.kinds[order]):
            h.update(np.ascontiguousarray(arr).tobytes())
        h.update(sc.terrain.grid.tobytes())
        for bid in sorted(sc.bodies):
            b = sc.bodies[bid]
            h.update(np.array([*b.position, b.angle, *b.velocity, b.angular_velocity]).tobytes())
        if sc.flock is not None:
            h.update(sc.flock.positions.tobytes())
            h.update(sc.flock.velocities.tobytes())
        for did in sorted(self.ducks):
            s = self.ducks[did]
            h.update(f"{did}:{s.filled}:{s.collected}:{s.ruined};".encode())
        for did in sorted(self.delivered):
            h.update(self.delivered[did].tobytes())
        h.update(f"{self.status}:{self.reason}".encode())
        return h.hexdigest()


class Replay:
    """Recorded actions fed to a Game at their frames: the one "perform the actions due" loop.

    Call :meth:`queue_due` before each ``game.step()``; every action whose ``frame`` has come
    (``action.frame <= game.frame``) is queued once, in frame order, so the game performs it in
    the coming step. Actions of frames already passed are queued at the first call (a replay
    started late catches up rather than dropping them).
    """

    def __init__(self, actions) -> None:
        self._todo = sorted(actions, key=lambda a: a.frame)
        self._next = 0

    @property
    def remaining(self) -> int:
        """Actions not yet queued."""
        return len(self._todo) - self._next

    def queue_due(self, game: Game) -> int:
        """Queue on ``game`` the actions due at its current frame; returns how many."""
        start = self._next
        while self._next < len(self._todo) and self._todo[self._next].frame <= game.frame:
            game.queue(self._todo[self._next])
            self._next += 1
        return self._next - start
