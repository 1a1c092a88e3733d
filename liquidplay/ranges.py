"""Units and stable ranges of every numeric setting, kept once and read by everything that checks.

A definition's numeric field is declared with :func:`bounded`, which stores a :class:`Range` in
the dataclass field's metadata. From that one place:

- the definition's ``__post_init__`` checks its values (:func:`check_ranges`);
- the level loader checks the same setting in a level file (in the file's units: angles there
  are degrees, :meth:`Range.in_degrees`);
- ``liquidplay/level/schema.json`` and the tables of ``docs/levels.md`` state it, and
  ``tests/test_ranges.py`` fails when either disagrees with the Range;
- the field's docstring states the interval as :meth:`Range.interval` prints it (tested too).

Settings shared by the Python API and the level format (particle spacing, a spout's rate and
speed, a fluid's gravity scale) are named constants here, so the two cannot drift apart.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass
from typing import Any

__all__ = [
    "Range",
    "bounded",
    "range_of",
    "ranged_fields",
    "check_ranges",
    "time_step",
    "SPACING",
    "GRAVITY_SCALE",
    "DENSITY_RATIO",
    "SPOUT_RATE",
    "SPOUT_SPEED",
    "SPOUT_ANGLE",
    "SPOUT_SPREAD",
    "SPOUT_COUNT",
    "SEED",
    "LIFETIME",
    "COLOR_MIXING",
    "VISCOSITY",
    "TENSION",
    "GRAIN_FRICTION",
    "GROUP_STIFFNESS",
    "GROUP_DAMPING",
]


@dataclass(frozen=True)
class Range:
    """A closed, half-open or open interval of allowed values, with the unit they are in."""

    lo: float
    hi: float
    unit: str
    """The unit ("px", "px/s", "rad", "s", "dimensionless", …)."""
    lo_open: bool = False
    hi_open: bool = False
    integer: bool = False
    """Only integers (bools refused)."""

    def contains(self, value: Any) -> bool:
        """True when ``value`` is a finite number (an int if ``integer``) inside the interval."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return False
        if self.integer and not isinstance(value, int):
            return False
        if not self.integer and not math.isfinite(value):
            return False
        if value < self.lo or (self.lo_open and value == self.lo):
            return False
        return not (value > self.hi or (self.hi_open and value == self.hi))

    def interval(self) -> str:
        """The interval as the docs write it: ``[2, 40]``, ``(0, 200]``."""
        return (f"{'(' if self.lo_open else '['}{_num(self.lo)}, "
                f"{_num(self.hi)}{')' if self.hi_open else ']'}")

    def in_degrees(self) -> "Range":
        """The same interval for an angle in radians, expressed in degrees (level files)."""
        if self.unit != "rad":
            raise ValueError(f"in_degrees: the range is in {self.unit!r}, not radians")
        return dataclasses.replace(self, lo=round(math.degrees(self.lo), 9),
                                   hi=round(math.degrees(self.hi), 9), unit="degrees")

    def json_schema(self) -> dict:
        """The JSON Schema keywords of this interval (``minimum`` / ``exclusiveMaximum`` …)."""
        out: dict = {"type": "integer" if self.integer else "number"}
        out["exclusiveMinimum" if self.lo_open else "minimum"] = _plain(self.lo)
        out["exclusiveMaximum" if self.hi_open else "maximum"] = _plain(self.hi)
        return out


def _plain(x: float):
    return int(x) if float(x).is_integer() and abs(x) < 2**63 else x


def _num(x: float) -> str:
    if float(x).is_integer():
        i = int(x)
        digits = str(abs(i))
        if abs(i) >= 10**7 and digits.rstrip("0") == "1":
            return f"{'-' if i < 0 else ''}1e{len(digits) - 1}"
        return str(i)
    return f"{x:g}"


def bounded(default: Any, rng: Range) -> Any:
    """A dataclass field with ``default`` whose allowed values are ``rng``."""
    return dataclasses.field(default=default, metadata={"range": rng})


def ranged_fields(cls) -> dict[str, Range]:
    """Field name → Range for every :func:`bounded` field of the dataclass ``cls``."""
    return {f.name: f.metadata["range"] for f in dataclasses.fields(cls) if "range" in f.metadata}


def range_of(cls, name: str) -> Range:
    """The Range of field ``name`` of the dataclass ``cls`` (KeyError if it has none)."""
    return ranged_fields(cls)[name]


def check_ranges(obj, optional: tuple[str, ...] = ()) -> None:
    """Raise ``ValueError`` naming the first field of ``obj`` outside its Range.

    Fields listed in ``optional`` may also be None.
    """
    for name, rng in ranged_fields(type(obj)).items():
        value = getattr(obj, name)
        if value is None and name in optional:
            continue
        if not rng.contains(value):
            kind = "an integer" if rng.integer else "a number"
            raise ValueError(f"{type(obj).__name__}.{name}: got {value!r}, expected {kind} in "
                             f"{rng.interval()} {rng.unit}")


# Settings the Python API and the level format share.
SPACING = Range(2, 40, "px")
"""Rest distance between fluid particles (also their diameter)."""
GRAVITY_SCALE = Range(-2, 2, "dimensionless")
"""Multiplier on the Space's gravity for one fluid kind; negative rises."""
SPOUT_RATE = Range(0, 2000, "particles/s", lo_open=True)
"""Particles a spout emits per second (close a spout with ``enabled``)."""
SPOUT_SPEED = Range(0, 5000, "px/s")
"""Exit speed of a spout's particles."""
SPOUT_ANGLE = Range(-2 * math.pi, 2 * math.pi, "rad")
"""Emission direction from +x toward +y (y down: π/2 points down the screen)."""
SPOUT_SPREAD = Range(0, math.pi, "rad")
"""Full cone angle of a spout's random direction jitter."""
SPOUT_COUNT = Range(1, 20_000, "particles", integer=True)
"""Particles a finite spout emits in total."""
SEED = Range(0, 2**63 - 1, "dimensionless", integer=True)
"""Seed of ``numpy.random.default_rng``."""
DENSITY_RATIO = Range(0.25, 4, "dimensionless")
"""A fluid kind's particle mass relative to the fluid's rest density (oil ≈ 0.8, water 1); the
interval is the one measured stable (``liquidplay.fluid.pbf``: layers settle in order and stay
flat at both ends)."""
LIFETIME = Range(0, 3600, "s")
"""Seconds a fluid particle of a kind lives; 0 is forever."""
COLOR_MIXING = Range(0, 60, "1/s")
"""Rate at which touching fluid particles blend their colours; 0 keeps them."""
VISCOSITY = Range(0, 10_000, "px²/s")
"""A fluid kind's own kinematic viscosity ν; 0 flows as the solver alone makes it."""
TENSION = Range(0, 5_000_000, "px³/s²")
"""A fluid kind's surface tension γ (in the units of σ/ρ0; Akinci's cohesion and curvature); 0 has
none. The top is the explicit force's stable bound at the default spacing (``fluid.tension``)."""
GRAIN_FRICTION = Range(0, 2, "dimensionless")
"""A granular fluid kind's Coulomb friction coefficient μ between grains and on walls; 0 is a liquid."""
GROUP_STIFFNESS = Range(0, 1, "dimensionless", lo_open=True)
"""Share of the way an elastic particle group moves back to its rest shape per 1/60 s."""
GROUP_DAMPING = Range(0, 1, "dimensionless")
"""Share of an elastic group's motion relative to its rigid fit removed per 1/60 s."""


def time_step(dt: Any) -> float:
    """``dt`` as a float of seconds, checked to be a positive finite number (a bool or a string is
    refused, not compared); ValueError naming ``dt`` and its value otherwise. The one check of
    ``Fluid.step``, ``World.step`` and ``Flock.step``."""
    if isinstance(dt, bool) or not isinstance(dt, numbers.Real) or not (dt > 0 and math.isfinite(dt)):
        raise ValueError(f"dt must be a positive finite number of seconds, got {dt!r}")
    return float(dt)
