"""Where particles come from and where they go: spouts (emitters) and drains (sinks)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from liquidplay.ranges import (
    SPOUT_ANGLE,
    SPOUT_COUNT,
    SPOUT_RATE,
    SPOUT_SPEED,
    SPOUT_SPREAD,
    Range,
    bounded,
    check_ranges,
)

__all__ = ["SpoutDef", "Spout", "Drain"]


@dataclass(frozen=True)
class SpoutDef:
    """A nozzle that emits particles at a rate, with a speed, a direction and a spread.

    Angles are radians, like every angle of the Python API (level files write degrees).
    """

    position: tuple[float, float] = (0.0, 0.0)
    """Nozzle centre (Space units)."""
    angle: float = bounded(math.pi / 2, SPOUT_ANGLE)
    """Emission direction in radians from +x toward +y (y down: π/2 points down the screen).
    [-6.28319, 6.28319]."""
    speed: float = bounded(200.0, SPOUT_SPEED)
    """Exit speed (units/s). [0, 5000]."""
    rate: float = bounded(30.0, SPOUT_RATE)
    """Particles per second. (0, 2000]."""
    spread: float = bounded(math.radians(5.0), SPOUT_SPREAD)
    """Full cone angle of the random direction jitter, radians. [0, 3.14159]."""
    width: float = bounded(0.0, Range(0, 1000, "px"))
    """Nozzle width across the direction (units); 0 uses one particle spacing. [0, 1000]."""
    kind: int = bounded(0, Range(0, 255, "dimensionless", integer=True))
    """Fluid kind index of the emitted particles. [0, 255]."""
    count: int | None = bounded(None, SPOUT_COUNT)
    """Total particles to emit; None emits without end. [1, 20000]."""
    enabled: bool = True
    """Whether the spout starts open."""

    def __post_init__(self) -> None:
        try:
            x, y = (float(v) for v in self.position)
        except (TypeError, ValueError):
            x = y = math.nan
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError(f"SpoutDef.position: expected two finite numbers (x, y), got {self.position!r}")
        check_ranges(self, optional=("count",))


class Spout:
    """A spout's live state: how much it has emitted, whether it is on."""

    def __init__(self, definition: SpoutDef) -> None:
        self.definition = definition
        self.enabled = definition.enabled
        self.emitted = 0
        self._carry = 0.0
        self._clock = 0.0
        """Seconds the spout has been emitting: row k of the jet leaves at k · slots / rate."""

    @property
    def exhausted(self) -> bool:
        """True when a finite spout has emitted its whole count."""
        c = self.definition.count
        return c is not None and self.emitted >= c

    def emit(self, fluid, dt: float, rng: np.random.Generator) -> int:
        """Emit this frame's particles into ``fluid``; returns how many."""
        d = self.definition
        if not self.enabled or self.exhausted or d.rate <= 0:
            return 0
        self._carry += d.rate * dt
        self._clock += dt
        n = int(self._carry)
        if d.count is not None:
            n = min(n, d.count - self.emitted)
        n = min(n, fluid.definition.max_particles - fluid.count)
        if n <= 0:
            return 0
        self._carry -= n
        base = d.angle
        angles = base + d.spread * (rng.random(n) - 0.5)
        direction = np.exp(1j * angles)
        width = d.width if d.width > 0 else fluid.definition.spacing
        slots = max(1, round(width / fluid.definition.spacing))
        if slots == 1:
            # A single file: each particle at a random place across the nozzle, the frame's
            # particles at even times in it: a row of one cannot crowd itself (the poured sand
            # heaps of ``tests/test_fluid_sand.py`` were measured with this scatter; in one exact
            # file they read other angles).
            across = 1j * np.exp(1j * base) * width * (rng.random(n) - 0.5)
            age = (np.arange(n) + 0.5) / n * dt
        else:
            # Wider, the jet leaves in rows, one particle at the middle of each of the nozzle's
            # slots a spacing wide, row k at k · slots / rate seconds: a jet whose rate matches
            # its speed and width leaves on the rest lattice (only ``spread`` is random). Points
            # at random places and times would put pairs far closer than a spacing, which the
            # density solve throws apart (a 36 px jet reaches the speed cap within four frames);
            # even a tenth of a slot of jitter across speeds a free 600 px/s jet up to 800 px/s
            # in four frames. ``age``: how long ago its row left (a row may be split between
            # frames), at most a frame and a row for a spout held back (``max_particles``).
            index = self.emitted + np.arange(n)
            across = 1j * np.exp(1j * base) * width * ((index % slots + 0.5) / slots - 0.5)
            age = np.clip(self._clock - (index // slots) * (slots / d.rate), 0.0, dt + slots / d.rate)
        z = complex(*d.position) + across + direction * d.speed * age
        v = direction * d.speed
        fluid.add_particles(np.stack((z.real, z.imag), 1), np.stack((v.real, v.imag), 1), d.kind)
        fluid.emitted[d.kind] += n
        self.emitted += n
        return n


class Drain:
    """A box that removes the particles inside it at the end of each step, counting them."""

    def __init__(self, box: tuple[float, float, float, float], n_kinds: int) -> None:
        x0, y0, x1, y1 = box
        self.box = (min(x0, x1), min(y0, y1), max(x0, x1), max(y0, y1))
        self.counts = np.zeros(n_kinds, dtype=np.int64)
        """Particles removed so far, per kind."""
        self.last = np.zeros(n_kinds, dtype=np.int64)
        """Particles removed in the last step, per kind."""
        self.enabled = True

    @property
    def total(self) -> int:
        return int(self.counts.sum())

    def collect(self, fluid) -> int:
        self.last[:] = 0
        if not self.enabled or fluid.count == 0:
            return 0
        x0, y0, x1, y1 = self.box
        p = fluid.positions
        inside = np.flatnonzero((p[:, 0] >= x0) & (p[:, 0] <= x1) & (p[:, 1] >= y0) & (p[:, 1] <= y1))
        if len(inside) == 0:
            return 0
        got = np.bincount(fluid.kinds.take(inside), minlength=len(self.counts))
        self.last += got
        self.counts += got
        fluid.drained += got
        fluid.remove(inside)
        return len(inside)
