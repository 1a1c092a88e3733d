"""The embedding API under random use: hypothesis drives a ``Fluid`` beside a user's pymunk Space
(README, "Embedding the fluid", "Bodies, agents and wind", "Behaviours, groups and queries")
through random sequences of calls, on both backends and every solver.

The calls: fills (boxes and discs over or beside water, clipped by the bounds), particles (none,
one, a thousand on one point, outside the bounds, on a wall), removals (by row, by mask, by stable
id, inside a shape), velocity kicks, steps of the fluid alone or of a ``World`` with a ``Flock``
and ``Fields``, changes of gravity, dynamic and kinematic bodies and static shapes added to and
removed from the Space between steps (a zero-area polygon, a zero-length segment, a body taken
out of the Space with its shape left in), kinds changed and set per particle, groups made,
joined, split and destroyed, spouts and drains, queries checked against brute force, and the
backend switched mid-run. Bad calls are among them: each must raise the documented ValueError
naming its argument and leave the state as it was.

After every call, whatever it was: the particle arrays agree in length with ``count``, the ids
are unique, positions, velocities and densities are finite and the positions inside the bounds.
At the end of each sequence it is replayed on a fresh scene: the same calls give the same
outcomes and bit-identical ``positions.tobytes()`` (and velocities, ids, kinds, bodies, agents).
With numba installed, the same sequences also run on both backends side by side, compared after
every call (``Twin``). The budget is small (``EXAMPLES``; ``LIQUIDPLAY_API_FUZZ`` multiplies it
for a longer hunt) and the search is derandomised, so CI runs the same sequences every time.
"""

from __future__ import annotations

import math
import os
import re

import numpy as np
import pymunk
import pytest
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, invariant, rule

from liquidplay import (FanFlow, Fields, Flock, FlockDef, Fluid, FluidDef, FluidKind, SpoutDef, VortexFlow,
                        World)
from liquidplay.fluid.backend import numba_available

BOUNDS = (0.0, 0.0, 160.0, 120.0)
SPACING = 8.0
MAX_PARTICLES = 700
BOUNDS_TOLERANCE = 1e-9
"""px: a position may lie this far outside the bounds (none does: they are clamped onto them)."""

WATER = FluidKind()
STEAM = FluidKind("steam", gravity_scale=-0.3, lifetime=0.25, color=(230, 230, 230, 160), color_mixing=2.0)
OIL = FluidKind("oil", density=0.8, tension=2e4)
GOO = FluidKind("goo", viscosity=400.0)
SAND = FluidKind("sand", grain_friction=0.6)
KINDS = {"pbf": (WATER, STEAM, OIL, GOO, SAND), "sph": (WATER, STEAM, OIL, GOO), "dfsph": (WATER, STEAM, GOO)}
"""Each solver's kinds: every behaviour it offers (lifetimes, colour mixing, density, tension,
viscosity, grains), so every optional pass runs somewhere."""

SCALE = max(1, int(os.environ.get("LIQUIDPLAY_API_FUZZ", "1")))
EXAMPLES = 12 * SCALE
STEPS = 30


def _settings(examples: int):
    return settings(max_examples=examples, stateful_step_count=STEPS, deadline=None, derandomize=True,
                    database=None, suppress_health_check=list(HealthCheck), print_blob=True)


class Refused(Exception):
    """A call that raised the error it was expected to (the outcome recorded, not a failure)."""


class Scene:
    """One Fluid, its Space, a Flock and Fields in a World; every public call goes through
    ``do``, which records it (for the replay), checks its outcome and the state after it."""

    def __init__(self, backend: str, solver: str) -> None:
        self.backend, self.solver = backend, solver
        self.space = space = pymunk.Space()
        space.gravity = (0.0, 900.0)
        self.fluid = Fluid(space, FluidDef(spacing=SPACING, solver=solver, backend=backend, kinds=KINDS[solver],
                                           bounds=BOUNDS, max_particles=MAX_PARTICLES, seed=7))
        self.flock = Flock(space, FlockDef(bounds=BOUNDS, backend=backend, seed=5))
        self.fields = Fields([FanFlow(position=(0.0, 60.0), direction=0.0, speed=150.0, name="fan"),
                              VortexFlow(center=(80.0, 60.0), circulation=2e4, name="swirl", enabled=False)])
        self.world = World(space, fluid=self.fluid, flock=self.flock, fields=self.fields)
        self.bodies: list[tuple[pymunk.Body, list[pymunk.Shape]]] = []
        self.statics: list[pymunk.Shape] = []
        self.log: list[tuple[str, dict]] = []
        self.outcomes: list[str] = []
        self.failed = False

    # -- bookkeeping -------------------------------------------------------------------------
    def snapshot(self) -> tuple:
        """Everything the calls may change, as bytes: equal snapshots are bit-identical states."""
        f = self.fluid
        bodies = [(tuple(b.position), b.angle, tuple(b.velocity), b.angular_velocity) for b, _ in self.bodies]
        return (f.positions.tobytes(), f.velocities.tobytes(), f.ids.tobytes(), f.kinds.tobytes(),
                f.colors.tobytes(), f.lifetimes.tobytes(), f.time, f.frame, self.flock.positions.tobytes(),
                self.flock.velocities.tobytes(), repr(bodies), tuple(self.space.gravity),
                len(self.space.shapes), len(f.groups))

    def do(self, action: str, **kw):
        """Run ``action`` with ``kw``: record it, run it, check the state after it."""
        name = action
        self.log.append((name, kw))
        before = self.snapshot()
        self.failed = True  # until the call and its checks pass (``APIMachine.teardown``)
        try:
            result = getattr(self, "_" + name)(**kw)
        except Refused as why:
            assert self.snapshot() == before, f"{name}{kw}: refused ({why}) but the state changed"
            self.outcomes.append(f"{name}: refused: {why}")
            self.check()
            self.failed = False
            return None
        self.outcomes.append(f"{name}: {result!r}")
        self.check()
        self.failed = False
        return result

    @staticmethod
    def expect(pattern: str, call):
        """Run ``call``, which must raise ValueError whose message matches ``pattern``."""
        try:
            call()
        except ValueError as e:
            assert re.search(pattern, str(e)), f"the error {e!r} does not name {pattern!r}"
            raise Refused(str(e)) from None
        raise AssertionError(f"expected a ValueError naming {pattern!r}; the call went through")

    @staticmethod
    def maybe(pattern: str, call):
        """Run ``call``; a ValueError is allowed only if it matches ``pattern``."""
        try:
            return call()
        except ValueError as e:
            assert re.search(pattern, str(e)), f"unexpected error {e!r}"
            raise Refused(str(e)) from None

    def check(self) -> None:
        """The invariants of the module docstring."""
        f = self.fluid
        n = f.count
        assert f.positions.shape == (n, 2) and f.velocities.shape == (n, 2)
        for arr in (f.ids, f.kinds, f.densities, f.lifetimes, f.touching, f.masses):
            assert arr.shape == (n,)
        assert f.colors.shape == (n, 4)
        assert len(np.unique(f.ids)) == n, "duplicate ids"
        assert np.all(np.isfinite(f.positions)) and np.all(np.isfinite(f.velocities)), "non-finite particles"
        assert np.all(np.isfinite(f.densities)) and np.all(f.densities >= 0)
        assert np.all((f.kinds >= 0) & (f.kinds < len(f.definition.kinds)))
        x0, y0, x1, y1 = BOUNDS
        if n:
            lo, hi = f.positions.min(axis=0), f.positions.max(axis=0)
            assert lo[0] >= x0 - BOUNDS_TOLERANCE and lo[1] >= y0 - BOUNDS_TOLERANCE, f"outside the bounds: {lo}"
            assert hi[0] <= x1 + BOUNDS_TOLERANCE and hi[1] <= y1 + BOUNDS_TOLERANCE, f"outside the bounds: {hi}"
        assert np.all(np.isfinite(f.colors)) and np.all((f.colors >= 0) & (f.colors <= 255))
        assert len(f.contacts.touching) == n
        assert self.flock.positions.shape == (self.flock.count, 2)
        assert np.all(np.isfinite(self.flock.positions)) and np.all(np.isfinite(self.flock.velocities))
        for g in f.groups:
            idx = g.indices()
            assert g.count == len(idx) and np.all((idx >= 0) & (idx < n))
        for body, _ in self.bodies:
            assert all(math.isfinite(v) for v in (*body.position, body.angle, *body.velocity, body.angular_velocity))

    def kind(self, k: int) -> int:
        """Kind ``k`` of the drawn range, folded onto this solver's kinds."""
        return k % len(self.fluid.definition.kinds)

    def _rows(self, share: float, seed: int) -> np.ndarray:
        """A reproducible selection of about ``share`` of the rows."""
        return np.flatnonzero(np.random.default_rng(seed).random(self.fluid.count) < share)

    # -- filling -------------------------------------------------------------------------------
    def _add_box(self, box, kind, velocity):
        return len(self.maybe("max_particles", lambda: self.fluid.add_box(box, self.kind(kind), velocity)))

    def _add_circle(self, center, radius, kind):
        return len(self.maybe("max_particles", lambda: self.fluid.add_circle(center, radius, self.kind(kind))))

    def _add_particles(self, pattern, k, kind, velocity):
        x0, y0, x1, y1 = BOUNDS
        rng = np.random.default_rng(k)
        points = {
            "empty": np.zeros((0, 2)),
            "one": np.array([[x0 + 40.0, y0 + 30.0]]),
            "one point": np.full((k, 2), 70.0),
            "outside": np.stack((rng.uniform(-300, 500, k), rng.uniform(-300, 500, k)), axis=1),
            "on a bound": np.stack((np.full(k, x1), rng.uniform(y0, y1, k)), axis=1),
            "on a wall": np.array([s.a for s in self.statics if isinstance(s, pymunk.Segment)] or [[x0, y1]] * 1),
            "cloud": np.stack((rng.uniform(x0, x1, k), rng.uniform(y0, y1, k)), axis=1),
        }[pattern]
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        kind = self.kind(kind)
        if self.fluid.count + len(pts) > MAX_PARTICLES:
            self.expect("max_particles", lambda: self.fluid.add_particles(pts, velocity, kind))
        ids = self.fluid.add_particles(pts, velocity, kind)
        assert len(ids) == len(pts)
        return len(ids)

    def _bad_particles(self, which):
        f = self.fluid
        call, name = {
            "nan position": (lambda: f.add_particles([[10.0, math.nan]]), "add_particles"),
            "inf velocity": (lambda: f.add_particles([[10.0, 10.0]], velocities=[[math.inf, 0]]), "velocities"),
            "shape": (lambda: f.add_particles(np.zeros((3, 3))), "add_particles: positions"),
            "kind": (lambda: f.add_particles([[10.0, 10.0]], kind=len(f.definition.kinds)), "add_particles: kind"),
            "float kind": (lambda: f.add_particles([[10.0, 10.0]], kind=0.5), "add_particles: kind"),
            "box": (lambda: f.add_box((0, 0, math.nan, 5)), "add_box"),
            "circle": (lambda: f.add_circle((5, 5), -1), "add_circle"),
        }[which]
        self.expect(name, call)

    # -- removing ------------------------------------------------------------------------------
    def _remove_rows(self, share, seed, as_mask):
        rows = self._rows(share, seed)
        gone = set(self.fluid.ids[rows].tolist())
        kept = set(self.fluid.ids.tolist()) - gone
        arg = np.isin(np.arange(self.fluid.count), rows) if as_mask else rows
        assert self.fluid.remove(arg) == len(rows)
        assert set(self.fluid.ids.tolist()) == kept
        return len(rows)

    def _remove_bad_rows(self, which):
        n = self.fluid.count
        arg = {"past the end": [n], "negative": [-1], "float": [0.5], "short mask": np.ones(n + 1, dtype=bool)}[which]
        self.expect("remove", lambda: self.fluid.remove(arg))

    def _remove_ids(self, share, seed):
        ids = self.fluid.ids[self._rows(share, seed)].copy()
        removed = self.fluid.remove(np.isin(self.fluid.ids, ids))
        assert removed == len(ids) and not np.isin(ids, self.fluid.ids).any()
        return removed

    def _shape(self, spec):
        """A pymunk shape on a static body placed at the spec's position (not in the Space)."""
        kind, x, y, size = spec
        body = pymunk.Body(body_type=pymunk.Body.STATIC)
        body.position = (x, y)
        self.probe = body  # a shape holds its body weakly: without this, it may be collected
        if kind == "circle":
            return pymunk.Circle(body, size)
        if kind == "segment":
            return pymunk.Segment(body, (-size, 0), (size, size / 2), 1.0)
        if kind == "point":
            return pymunk.Segment(body, (0, 0), (0, 0), 0.0)
        return pymunk.Poly(body, [(-size, -size), (size, -size / 2), (0, size)])

    def _remove_in_shape(self, spec):
        shape = self._shape(spec)
        touching = self.fluid.query_shape(shape)
        removed = self.fluid.remove_in_shape(shape)
        assert removed == len(touching) and not np.isin(touching, self.fluid.ids).any()
        return removed

    # -- per-particle state ----------------------------------------------------------------------
    def _add_velocity(self, vx, vy):
        n = self.fluid.count
        dv = np.tile([vx, vy], (n, 1)) * np.linspace(0.0, 1.0, n)[:, None]
        before = self.fluid.velocities.copy()
        self.fluid.add_velocity(dv)
        assert np.array_equal(self.fluid.velocities, before + dv)
        return n

    def _bad_velocity(self, which):
        n = self.fluid.count
        dv = {"rows": np.zeros((n + 1, 2)), "nan": np.full((n, 2), math.nan)}[which]
        if which == "nan" and n == 0:
            self.fluid.add_velocity(dv)  # nothing to make non-finite
            return 0
        self.expect("add_velocity|dv has", lambda: self.fluid.add_velocity(dv))

    def _set_kinds(self, share, seed, kind):
        rows = self._rows(share, seed)
        kind = self.kind(kind)
        self.fluid.set_kinds(rows, kind)
        assert np.all(self.fluid.kinds[rows] == kind)
        return len(rows)

    def _set_positions(self, share, seed, x, y):
        rows = self._rows(share, seed)
        self.fluid.set_positions(rows, np.tile([x, y], (len(rows), 1)))
        return len(rows)

    def _set_colors(self, share, seed, grey):
        rows = self._rows(share, seed)
        self.fluid.set_colors(rows, (grey, grey, grey, 255))
        return len(rows)

    def _set_lifetimes(self, share, seed, seconds):
        rows = self._rows(share, seed)
        self.fluid.set_lifetimes(rows, seconds)
        return len(rows)

    def _bad_rows_call(self, which):
        f = self.fluid
        n = f.count
        call, name = {
            "set_kinds": (lambda: f.set_kinds([n], 0), "set_kinds"),
            "set_positions": (lambda: f.set_positions([0] if n else [], [[math.nan, 1.0]]), "set_positions"),
            "set_colors": (lambda: f.set_colors([-1], (0, 0, 0, 0)), "set_colors"),
            "set_lifetimes": (lambda: f.set_lifetimes([n + 3], 1.0), "set_lifetimes"),
            "set_kind": (lambda: f.set_kinds([], len(f.definition.kinds)), "set_kinds: kind"),
        }[which]
        self.expect(name, call)

    # -- time --------------------------------------------------------------------------------------
    def _step(self, dt, via_world):
        t = self.fluid.time
        (self.world.step if via_world else self.fluid.step)(dt)
        assert self.fluid.time == t + dt
        return self.fluid.count

    def _bad_step(self, dt, via_world):
        self.expect("dt must be a positive finite number", lambda: (self.world.step if via_world else self.fluid.step)(dt))

    def _gravity(self, gx, gy):
        self.space.gravity = (gx, gy)

    def _bad_gravity(self, which):
        g = self.space.gravity
        self.space.gravity = {"nan": (0.0, math.nan), "inf": (math.inf, 0.0)}[which]
        try:
            self.expect("space.gravity", lambda: self.fluid.step(1 / 60))
        finally:
            self.space.gravity = g

    # -- the Space ---------------------------------------------------------------------------------
    def _add_body(self, shape, kinematic, mass, x, y, vx, vy, w, clear_water):
        body = pymunk.Body(body_type=pymunk.Body.KINEMATIC) if kinematic else pymunk.Body()
        body.position = (x, y)
        shapes = {
            "box": lambda: [pymunk.Poly.create_box(body, (16, 10))],
            "ball": lambda: [pymunk.Circle(body, 6)],
            "plank": lambda: [pymunk.Segment(body, (-12, 0), (12, 0), 2)],
            "wedge": lambda: [pymunk.Poly(body, [(-8, 4), (8, 4), (0, -8)]), pymunk.Circle(body, 3, (0, 6))],
            "dot": lambda: [pymunk.Segment(body, (0, 0), (0, 0), 0), pymunk.Circle(body, 5)],
        }[shape]()
        for s in shapes:
            s.density = mass
            s.friction = 0.5
        self.space.add(body, *shapes)
        body.velocity = (vx, vy)
        body.angular_velocity = w
        removed = sum(self.fluid.remove_in_shape(s) for s in shapes) if clear_water else 0
        self.bodies.append((body, shapes))
        return removed

    def _bad_body(self, which, via_world):
        """A body the water cannot push: the step must name it, then it is taken out again."""
        body = pymunk.Body()
        body.position = (80.0, 60.0)
        if which == "no area":
            shape = pymunk.Poly(body, [(0, 0), (10, 0), (20, 0)])  # collinear: mass 0 from its density
        elif which == "nan velocity":
            shape = pymunk.Poly.create_box(body, (10, 10))
        else:
            shape = pymunk.Circle(body, 5)
        shape.density = 1e-300 if which == "too light" else 1.0
        self.space.add(body, shape)
        if which == "nan velocity":
            body.velocity = (math.nan, 0.0)
        try:
            self.expect("too light|non-finite state", lambda: (self.world.step if via_world else self.fluid.step)(1 / 60))
        finally:
            self.space.remove(body, shape)

    def _remove_body(self, index, how):
        if not self.bodies:
            return None
        body, shapes = self.bodies[index % len(self.bodies)]
        if how == "all":
            self.space.remove(*([body] if body.space is not None else []), *[s for s in shapes if s.space is not None])
            self.bodies.remove((body, shapes))
        elif how == "body" and body.space is not None:
            self.space.remove(body)  # its shapes stay in the Space, their body out of it
        elif how == "shapes":
            # A dynamic body in the Space keeps the mass of its shapes' density only while it has
            # them (pymunk refuses to step one without): it goes with them.
            alone = body.space is not None and body.body_type == pymunk.Body.DYNAMIC
            self.space.remove(*([body] if alone else []), *[s for s in shapes if s.space is not None])
            if alone:
                self.bodies.remove((body, shapes))
        return how

    def _add_static(self, kind, x, y, size):
        sb = self.space.static_body
        shape = {
            "segment": lambda: pymunk.Segment(sb, (x - size, y), (x + size, y + size / 3), 2),
            "zero-length segment": lambda: pymunk.Segment(sb, (x, y), (x, y), 0),
            "poly": lambda: pymunk.Poly(sb, [(x - size, y), (x + size, y), (x, y + size)]),
            "flat poly": lambda: pymunk.Poly(sb, [(x - size, y), (x, y), (x + size, y)]),
            "point circle": lambda: pymunk.Circle(sb, 0, (x, y)),
            "circle": lambda: pymunk.Circle(sb, size / 2, (x, y)),
        }[kind]()
        shape.friction = 0.4
        self.space.add(shape)
        self.statics.append(shape)
        if len(self.statics) % 3 == 0:
            self.fluid.walls_changed()  # rebuilds what the cache would have kept

    def _remove_static(self, index):
        if not self.statics:
            return None
        shape = self.statics.pop(index % len(self.statics))
        self.space.remove(shape)
        return len(self.statics)

    # -- behaviours, groups, queries ------------------------------------------------------------
    def _create_group(self, box, flags):
        group = self.maybe("region holds no particles|max_particles",
                           lambda: self.fluid.create_group(box=box, flags=flags, kind=0))
        return group.count

    def _group_op(self, index, op):
        groups = self.fluid.groups
        if not groups:
            return None
        g = groups[index % len(groups)]
        if op == "destroy":
            g.destroy(remove_particles=index % 2 == 0)
        elif op == "join" and len(groups) > 1:
            other = groups[(index + 1) % len(groups)]
            joined = g.join(other)
            assert joined.alive
        elif op == "split":
            parts = g.split()
            assert all(p.alive for p in parts)
        elif op == "pose" and g.count:
            (cx, cy), angle = g.pose()
            assert all(math.isfinite(v) for v in (cx, cy, angle))
        return op

    def _query(self, box, a, b):
        f = self.fluid
        x0, y0, x1, y1 = box
        got = f.query_box(box)
        p = f.positions
        inside = (p[:, 0] >= x0) & (p[:, 0] <= x1) & (p[:, 1] >= y0) & (p[:, 1] <= y1)
        assert np.array_equal(got, np.sort(f.ids[inside]))
        hits = f.raycast_all(a, b)
        assert np.all(np.diff(hits.fractions) >= 0) and np.all((hits.fractions >= 0) & (hits.fractions <= 1))
        assert np.isin(hits.ids, f.ids).all() and len(np.unique(hits.ids)) == len(hits)
        first = f.raycast(a, b)
        assert (first is None) == (len(hits) == 0) and (first is None or first.id == hits.ids[0])
        shape = self._shape(("poly", 0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.25 * (x1 - x0) + 1.0))
        near = f.query_shape(shape)
        shape.cache_bb()  # pymunk's world vertices of a shape outside a Space
        d = np.array([shape.point_query(tuple(q)).distance for q in p]) if len(p) else np.zeros(0)
        sure = np.abs(d - f.radius) > 1e-9  # pymunk's and the query's rounding may differ on the edge
        assert np.array_equal(np.isin(f.ids, near)[sure], (d <= f.radius)[sure])
        return len(got), len(hits), len(near)

    def _bad_query(self, which):
        f = self.fluid
        call, name = {"box": (lambda: f.query_box((5, 5, 0, 0)), "aabb"),
                      "ray": (lambda: f.raycast((0, math.nan), (1, 1)), "raycast"),
                      "shape": (lambda: f.query_shape("circle"), "query_shape")}[which]
        self.expect(name, call)

    def _spout(self, x, y, angle, rate, count, kind):
        self.fluid.add_spout(SpoutDef(position=(x, y), angle=angle, speed=150.0, rate=rate, count=count,
                                        kind=self.kind(kind)))

    def _drain(self, box):
        self.fluid.add_drain(box)

    def _agents(self, x, y, k, kind):
        self.flock.add(np.tile([x, y], (k, 1)) + np.arange(k)[:, None], kind=kind)
        return self.flock.count

    def _field(self, name, on):
        self.fields.set_enabled(name, on)

    def _switch_backend(self, name):
        self.fluid.use_backend(name)

    def _walls_changed(self):
        self.fluid.walls_changed()


class Twin:
    """The same calls on a numpy and a numba scene side by side: after each, the same outcome
    (result, or refused), the same particles by id with the same kinds, and positions and
    velocities of particles, agents and bodies equal to rounding (``AGREE``). Then the numba
    scene takes the numpy scene's particles, bodies and agents bit for bit (``sync``), so every
    call is compared from one state: rounding is not left to grow through the chaos of a long
    run (a hundred particles put on one point come apart 1e-8 px differently in a frame, and
    1e-5 px three frames on), while a backend that computes something else shows at once (the
    DFSPH solves' rounding threshold did: 2 px/s in one substep).

    DFSPH's solves stop at a tolerance, and the iterate they stop at carries the rounding of
    every conjugate-gradient step, amplified by the system's condition: a third of a pool put on
    one point comes out 3e-6 px apart after one frame with both solves converged, and a backend
    that stops one iteration earlier ends a call pixels away (3.2 px after one step of a spout
    into a pool). DFSPH is compared by what each call did (outcomes, counts, ids, kinds) only;
    its backends' numbers are compared on fixed scenes in ``tests/test_dfsph.py`` and
    ``tests/test_passes.py``."""

    AGREE = 1e-6
    """px (and px/s, relative to the largest speed plus 1) after one call from the same state."""

    def __init__(self, solver: str) -> None:
        self.scenes = (Scene("numpy", solver), Scene("numba", solver))
        self.failed = False

    def do(self, action: str, **kw):
        if action == "switch_backend":
            return None  # each scene keeps its own backend
        self.failed = True
        for scene in self.scenes:
            scene.do(action, **kw)
        a, b = self.scenes
        said = [s.outcomes[-1].split(": refused:")[0] for s in self.scenes]
        assert said[0] == said[1], f"{action}{kw}: numpy gave {a.outcomes[-1]!r}, numba {b.outcomes[-1]!r}"
        self.compare()
        self.sync()
        self.failed = False
        return None

    def sync(self) -> None:
        """The numba scene's particles, bodies and agents set to the numpy scene's, bit for bit
        (rows matched by id; new arrays, as the passes make them)."""
        fa, fb = (s.fluid for s in self.scenes)
        oa, ob = np.argsort(fa.ids), np.argsort(fb.ids)
        for name in ("_z", "_v", "_rho"):
            mine = getattr(fb, name).copy()
            mine[ob] = getattr(fa, name)[oa]
            setattr(fb, name, mine)
        for (ba, _), (bb, _) in zip(*(s.bodies for s in self.scenes)):
            bb.position, bb.angle = ba.position, ba.angle
            bb.velocity, bb.angular_velocity = ba.velocity, ba.angular_velocity
        ga, gb = (s.flock for s in self.scenes)
        gb._pos[:], gb._vel[:] = ga._pos, ga._vel

    def compare(self) -> None:
        fa, fb = (s.fluid for s in self.scenes)
        assert fa.count == fb.count
        oa, ob = np.argsort(fa.ids), np.argsort(fb.ids)
        assert np.array_equal(fa.ids[oa], fb.ids[ob]) and np.array_equal(fa.kinds[oa], fb.kinds[ob])
        if fa.definition.solver == "dfsph":
            # DFSPH's solves stop at a tolerance, and a backend that stops one iteration
            # earlier ends the call elsewhere: from one synced state the two backends' pools
            # were seen 3.2 px apart after one step (a spout into a pool) and 2 px/s after an
            # add_velocity. Which examples hypothesis draws moves with the constants of the
            # code it imports, so a bound on that is a lottery; DFSPH's backends are compared
            # on fixed scenes in tests/test_dfsph.py and tests/test_passes.py, and here on
            # what each call did (outcomes, counts, ids, kinds).
            return
        tol = self.AGREE
        tol_p = tol_v = tol
        if fa.count:
            assert np.abs(fa.positions[oa] - fb.positions[ob]).max() <= tol_p, "positions differ between backends"
            vscale = 1.0 + np.abs(fa.velocities).max()
            assert np.abs(fa.velocities[oa] - fb.velocities[ob]).max() <= tol_v * vscale, "velocities differ"
        ga, gb = (s.flock for s in self.scenes)
        assert ga.count == gb.count
        if ga.count:
            assert np.abs(ga.positions - gb.positions).max() <= tol_p, "agents differ between backends"
        for (ba, _), (bb, _) in zip(*(s.bodies for s in self.scenes)):
            assert abs(ba.position - bb.position) <= tol_p
            assert abs(ba.velocity - bb.velocity) <= tol_v * (1 + abs(ba.velocity))

    def check(self) -> None:
        for scene in self.scenes:
            scene.check()


def replay(scene: Scene, backend: str | None = None) -> Scene:
    """A fresh scene that ran ``scene``'s calls (on ``backend``, by default its own)."""
    again = Scene(backend or scene.backend, scene.solver)
    for name, kw in scene.log:
        again.do(name, **kw)
    return again


coord = st.floats(-40, 200, allow_nan=False)
inside_x = st.floats(0, 160, allow_nan=False)
inside_y = st.floats(0, 120, allow_nan=False)
share = st.sampled_from([0.0, 0.05, 0.3, 1.0])
seed = st.integers(0, 3)
speed = st.floats(-400, 400, allow_nan=False)
kind_of = st.integers(0, 4)  # folded onto each solver's kinds (``Scene.kind``)
dt_good = st.sampled_from([1 / 240, 1 / 120, 1 / 60, 1 / 30])
dt_bad = st.sampled_from([0, -1 / 60, math.nan, math.inf, "1/60", None, True])
shape_spec = st.tuples(st.sampled_from(["circle", "segment", "point", "poly"]), inside_x, inside_y,
                       st.floats(0, 40, allow_nan=False))
box = st.tuples(coord, coord, coord, coord)


after = st.sampled_from([(0, False), (0, False), (1, False), (1, True), (2, True)])
"""Frames stepped after a call, and whether by ``World.step`` (else ``Fluid.step``): most calls
are followed by steps, so that what they left is stepped on."""


def act(**strategies):
    """``rule(**strategies)`` for a call that ``after`` frames follow."""
    def decorate(call):
        def run(self, then, **kw):
            call(self, **kw)
            frames, via_world = then
            for _ in range(frames):
                self.scene.do("step", dt=1 / 60, via_world=via_world)
        run.__name__ = call.__name__
        run.__doc__ = call.__doc__
        return rule(then=after, **strategies)(run)
    return decorate


class APIMachine(RuleBasedStateMachine):
    """Random calls into one scene (``Scene``); its backend is the subclass's ``BACKEND``."""

    BACKEND = "numpy"

    @initialize(solver=st.sampled_from(["pbf", "sph", "dfsph"]), start=st.sampled_from(["empty", "pool", "blob"]))
    def start(self, solver, start):
        self.scene = Twin(solver) if self.BACKEND == "both" else Scene(self.BACKEND, solver)
        if start == "pool":
            self.scene.do("add_box", box=(0, 70, 160, 120), kind=0, velocity=(0, 0))
        elif start == "blob":
            self.scene.do("add_circle", center=(60, 40), radius=25, kind=1)

    @act(b=box, kind=kind_of, vx=speed)
    def add_box(self, b, kind, vx):
        self.scene.do("add_box", box=b, kind=kind, velocity=(vx, 0.0))

    @act(x=coord, y=coord, r=st.floats(0, 60, allow_nan=False), kind=kind_of)
    def add_circle(self, x, y, r, kind):
        self.scene.do("add_circle", center=(x, y), radius=r, kind=kind)

    @act(pattern=st.sampled_from(["empty", "one", "one point", "outside", "on a bound", "on a wall", "cloud"]),
          k=st.sampled_from([1, 7, 60, 1000]), kind=kind_of, vx=speed, vy=speed)
    def add_particles(self, pattern, k, kind, vx, vy):
        self.scene.do("add_particles", pattern=pattern, k=k, kind=kind, velocity=(vx, vy))

    @act(which=st.sampled_from(["nan position", "inf velocity", "shape", "kind", "float kind", "box", "circle"]))
    def bad_particles(self, which):
        self.scene.do("bad_particles", which=which)

    @act(s=share, sd=seed, as_mask=st.booleans())
    def remove_rows(self, s, sd, as_mask):
        self.scene.do("remove_rows", share=s, seed=sd, as_mask=as_mask)

    @act(which=st.sampled_from(["past the end", "negative", "float", "short mask"]))
    def remove_bad_rows(self, which):
        self.scene.do("remove_bad_rows", which=which)

    @act(s=share, sd=seed)
    def remove_ids(self, s, sd):
        self.scene.do("remove_ids", share=s, seed=sd)

    @act(spec=shape_spec)
    def remove_in_shape(self, spec):
        self.scene.do("remove_in_shape", spec=spec)

    @act(vx=speed, vy=speed)
    def add_velocity(self, vx, vy):
        self.scene.do("add_velocity", vx=vx, vy=vy)

    @act(which=st.sampled_from(["rows", "nan"]))
    def bad_velocity(self, which):
        self.scene.do("bad_velocity", which=which)

    @act(s=share, sd=seed, kind=kind_of)
    def set_kinds(self, s, sd, kind):
        self.scene.do("set_kinds", share=s, seed=sd, kind=kind)

    @act(s=share, sd=seed, x=coord, y=coord)
    def set_positions(self, s, sd, x, y):
        self.scene.do("set_positions", share=s, seed=sd, x=x, y=y)

    @act(s=share, sd=seed, grey=st.floats(0, 255))
    def set_colors(self, s, sd, grey):
        self.scene.do("set_colors", share=s, seed=sd, grey=grey)

    @act(s=share, sd=seed, seconds=st.sampled_from([0.0, 0.01, 0.5]))
    def set_lifetimes(self, s, sd, seconds):
        self.scene.do("set_lifetimes", share=s, seed=sd, seconds=seconds)

    @act(which=st.sampled_from(["set_kinds", "set_positions", "set_colors", "set_lifetimes", "set_kind"]))
    def bad_rows_call(self, which):
        self.scene.do("bad_rows_call", which=which)

    @rule(dt=dt_good, via_world=st.booleans(), frames=st.integers(1, 3))
    def step(self, dt, via_world, frames):
        for _ in range(frames):
            self.scene.do("step", dt=dt, via_world=via_world)

    @rule(dt=dt_bad, via_world=st.booleans())
    def bad_step(self, dt, via_world):
        self.scene.do("bad_step", dt=dt, via_world=via_world)

    @act(gx=st.floats(-2000, 2000), gy=st.floats(-2000, 2000))
    def gravity(self, gx, gy):
        self.scene.do("gravity", gx=gx, gy=gy)

    @act(which=st.sampled_from(["nan", "inf"]))
    def bad_gravity(self, which):
        self.scene.do("bad_gravity", which=which)

    @act(shape=st.sampled_from(["box", "ball", "plank", "wedge", "dot"]), kinematic=st.booleans(),
          mass=st.sampled_from([0.05, 0.5, 1.0, 4.0]), x=inside_x, y=inside_y, vx=speed, vy=speed,
          w=st.floats(-20, 20), clear_water=st.booleans())
    def add_body(self, shape, kinematic, mass, x, y, vx, vy, w, clear_water):
        self.scene.do("add_body", shape=shape, kinematic=kinematic, mass=mass, x=x, y=y, vx=vx, vy=vy, w=w,
                      clear_water=clear_water)

    @act(which=st.sampled_from(["no area", "nan velocity", "too light"]), via_world=st.booleans())
    def bad_body(self, which, via_world):
        self.scene.do("bad_body", which=which, via_world=via_world)

    @act(index=st.integers(0, 7), how=st.sampled_from(["all", "body", "shapes"]))
    def remove_body(self, index, how):
        self.scene.do("remove_body", index=index, how=how)

    @act(kind=st.sampled_from(["segment", "zero-length segment", "poly", "flat poly", "point circle", "circle"]),
          x=inside_x, y=inside_y, size=st.floats(0, 50))
    def add_static(self, kind, x, y, size):
        self.scene.do("add_static", kind=kind, x=x, y=y, size=size)

    @act(index=st.integers(0, 7))
    def remove_static(self, index):
        self.scene.do("remove_static", index=index)

    @act(b=box, flags=st.sampled_from([(), "rigid", "elastic"]))
    def create_group(self, b, flags):
        self.scene.do("create_group", box=b, flags=flags)

    @act(index=st.integers(0, 7), op=st.sampled_from(["destroy", "join", "split", "pose"]))
    def group_op(self, index, op):
        self.scene.do("group_op", index=index, op=op)

    @act(b=box, ax=coord, ay=coord, bx=coord, by=coord)
    def query(self, b, ax, ay, bx, by):
        x0, y0, x1, y1 = b
        self.scene.do("query", box=(min(x0, x1), min(y0, y1), max(x0, x1), max(y0, y1)), a=(ax, ay), b=(bx, by))

    @act(which=st.sampled_from(["box", "ray", "shape"]))
    def bad_query(self, which):
        self.scene.do("bad_query", which=which)

    @act(x=coord, y=coord, angle=st.floats(-3, 3), rate=st.sampled_from([30.0, 600.0]),
          count=st.sampled_from([None, 5, 200]), kind=kind_of)
    def spout(self, x, y, angle, rate, count, kind):
        self.scene.do("spout", x=x, y=y, angle=angle, rate=rate, count=count, kind=kind)

    @act(b=box)
    def drain(self, b):
        self.scene.do("drain", box=b)

    @act(x=coord, y=coord, k=st.sampled_from([0, 1, 5]), kind=st.sampled_from(["fish", "bird"]))
    def agents(self, x, y, k, kind):
        self.scene.do("agents", x=x, y=y, k=k, kind=kind)

    @act(name=st.sampled_from(["fan", "swirl"]), on=st.booleans())
    def field(self, name, on):
        self.scene.do("field", name=name, on=on)

    @act(name=st.sampled_from(["numpy", "numba"] if numba_available() else ["numpy"]))
    def switch_backend(self, name):
        self.scene.do("switch_backend", name=name)

    @invariant()
    def checked(self):
        # ``Scene.do`` checks after every call; this catches a rule that bypassed it.
        if hasattr(self, "scene"):
            self.scene.check()

    def teardown(self):
        if not hasattr(self, "scene") or self.scene.failed or isinstance(self.scene, Twin):
            return  # the failure is reported (a replay would only fail again); a Twin compares as it goes
        again = replay(self.scene)
        assert again.outcomes == self.scene.outcomes
        assert again.snapshot() == self.scene.snapshot(), "the same calls gave a different state"


class NumpyMachine(APIMachine):
    BACKEND = "numpy"


class NumbaMachine(APIMachine):
    BACKEND = "numba"


class TwinMachine(APIMachine):
    BACKEND = "both"


def test_random_calls_on_the_numpy_backend():
    NumpyMachine.TestCase.settings = _settings(EXAMPLES)
    NumpyMachine.TestCase().runTest()


@pytest.mark.skipif(not numba_available(), reason="numba is not installed (the 'fast' extra)")
def test_random_calls_on_the_numba_backend():
    NumbaMachine.TestCase.settings = _settings(EXAMPLES)
    NumbaMachine.TestCase().runTest()


@pytest.mark.skipif(not numba_available(), reason="numba is not installed (the 'fast' extra)")
def test_random_calls_give_the_same_state_on_both_backends():
    TwinMachine.TestCase.settings = _settings(EXAMPLES)
    TwinMachine.TestCase().runTest()
