"""Level definitions: frozen dataclasses with complete defaults, no pymunk objects yet.

A :class:`Level` is what :func:`liquidplay.level.load_level` returns after validation; the game
builds a pymunk scene from it. Every field states its unit (or "dimensionless") and the range the
loader accepts. Units: lengths in Space units (px at zoom 1), **y grows downward**, time in
seconds, angles in degrees measured from +x towards +y (so 90° points straight down on screen),
densities in mass per px² (pymunk convention).

Sequences are tuples and mappings are tuples of pairs, so every definition is hashable and compares
by value; two loads of the same file give equal Levels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional, Tuple, Union

import numpy as np

from liquidplay.fluid.sources import SpoutDef
from liquidplay.level.safe_json import MAX_AGENTS
from liquidplay.ranges import (
    COLOR_MIXING,
    DENSITY_RATIO,
    GROUP_DAMPING,
    GROUP_STIFFNESS,
    GRAVITY_SCALE,
    LIFETIME,
    SEED,
    SPACING,
    SPOUT_ANGLE,
    SPOUT_COUNT,
    SPOUT_RATE,
    SPOUT_SPEED,
    SPOUT_SPREAD,
    TENSION,
    GRAIN_FRICTION,
    VISCOSITY,
    Range,
    bounded,
)

__all__ = [
    "MATERIALS",
    "MATERIAL_CODE",
    "DEFAULT_LEGEND",
    "DEFAULT_FLUIDS",
    "DEFAULT_REACTIONS",
    "Vec2",
    "Box",
    "WorldDef",
    "TerrainDef",
    "TerrainShapeDef",
    "FluidKindDef",
    "ReactionDef",
    "PoolDef",
    "LevelSpout",
    "DrainDef",
    "DuckDef",
    "FluidTrigger",
    "BodyTrigger",
    "SwitchAction",
    "SwitchDef",
    "ShapeDef",
    "BodyDef",
    "GateDef",
    "LevelFlock",
    "FieldDef",
    "RulesDef",
    "DigAction",
    "TapAction",
    "Level",
]

WORLD_SIZE = Range(64, 8192, "px")
"""Each side of the world rectangle."""
LEVEL_SECONDS = Range(0, 3600, "s", lo_open=True)
"""A level's time limit and par time."""
GOAL_AMOUNT = Range(1, 20000, "particles", integer=True)
"""Particles a drain or a fluid trigger needs."""
ACTION_FRAME = Range(0, 1_000_000, "frames", integer=True)
"""Frame index of a recorded player action."""

Vec2 = Tuple[float, float]
"""A point or vector ``(x, y)`` in px (y down)."""

Box = Tuple[float, float, float, float]
"""An axis-aligned region ``(x0, y0, x1, y1)`` in px with ``x0 < x1`` and ``y0 < y1``."""

MATERIALS: Tuple[str, ...] = ("empty", "dirt", "rock", "algae", "hot", "cold")
"""Terrain materials; the index of a name is its code in :meth:`TerrainDef.grid`."""

MATERIAL_CODE = {name: code for code, name in enumerate(MATERIALS)}
"""Material name -> integer code (0 = empty … 5 = cold)."""

DEFAULT_LEGEND: Tuple[Tuple[str, str], ...] = (
    (".", "empty"),
    ("#", "dirt"),
    ("R", "rock"),
    ("A", "algae"),
    ("H", "hot"),
    ("C", "cold"),
)
"""Terrain characters understood without a ``legend`` entry."""


@dataclass(frozen=True)
class WorldDef:
    """The simulated rectangle and its global constants."""

    size: Vec2 = bounded((800.0, 600.0), WORLD_SIZE)
    """Width and height in px; each in [64, 8192]. The world spans [0, w] × [0, h]."""
    gravity: Vec2 = bounded((0.0, 980.0), Range(-10000, 10000, "px/s²"))
    """Gravity in px/s² (y down); each component in [-10000, 10000]."""
    spacing: float = bounded(6.0, SPACING)
    """Rest distance between fluid particles in px; [2, 40] (``FluidDef.spacing``). Sets the
    particle budget."""
    seed: int = bounded(0, SEED)
    """Seed for ``numpy.random.default_rng``; [0, 9223372036854775807]."""
    time_limit: Optional[float] = bounded(None, LEVEL_SECONDS)
    """Seconds until the level is lost; None = no limit; (0, 3600]."""
    par_time: float = bounded(20.0, LEVEL_SECONDS)
    """Seconds for the full time bonus; (0, 3600]."""


@dataclass(frozen=True)
class TerrainShapeDef:
    """One filled primitive painted onto the terrain grid at load (see ``terrain.shapes``)."""

    kind: str = "box"
    """``box`` (points = two corners), ``circle`` (points = centre), ``polygon`` (its vertices,
    convex or concave, even-odd fill) or ``polyline`` (its points; a capsule chain)."""
    material: str = "dirt"
    """A name from :data:`MATERIALS`; ``empty`` erases."""
    points: Tuple[Vec2, ...] = ((0.0, 0.0), (1.0, 1.0))
    """Points in px (y down), as ``kind`` says."""
    size: float = 0.0
    """Circle radius or polyline width in px; 0 for boxes and polygons."""


@dataclass(frozen=True)
class TerrainDef:
    """A material grid: a base (rows of characters or a PNG mask) with shapes painted on top."""

    cell_size: float = bounded(10.0, Range(2, 100, "px"))
    """Edge of one square cell in px; [2, 100]. The grid has world size / cell_size cells."""
    rows: Tuple[str, ...] = ()
    """Grid rows from top (y = 0) to bottom, all the same length; one character per cell; may be
    empty when an image or shapes describe the terrain."""
    legend: Tuple[Tuple[str, str], ...] = DEFAULT_LEGEND
    """(character, material) pairs; the level's entries extend/override :data:`DEFAULT_LEGEND`."""
    shapes: Tuple[TerrainShapeDef, ...] = ()
    """Primitives painted in order over the base."""
    image: Optional[str] = None
    """The PNG mask's path relative to the level file, or None."""
    image_legend: Tuple[Tuple[str, str], ...] = ()
    """(``#rrggbb``, material) pairs of the image."""
    image_cells: bytes = b""
    """The decoded image: one material code per cell, row-major (empty without an image)."""
    size: Tuple[int, int] = (0, 0)
    """(rows, columns) of the grid; (0, 0) means "as many as ``rows`` has"."""

    @property
    def shape(self) -> Tuple[int, int]:
        """(rows, columns) of the grid (dimensionless counts)."""
        if self.size != (0, 0):
            return self.size
        return (len(self.rows), len(self.rows[0]) if self.rows else 0)

    def grid(self) -> np.ndarray:
        """Material codes as a ``(rows, columns)`` uint8 array (index = :data:`MATERIALS`).

        Row 0 is the top of the world; cell (i, j) covers x in [j, j+1)·cell_size and y in
        [i, i+1)·cell_size. The base comes from ``rows`` or ``image_cells``, then ``shapes`` are
        painted in order.
        """
        n_rows, n_cols = self.shape
        if n_rows == 0:
            return np.zeros((0, 0), dtype=np.uint8)
        out = np.zeros((n_rows, n_cols), dtype=np.uint8)
        if self.rows:
            # One lookup table over code points: vectorised, no per-cell Python work.
            chars = np.array([list(row) for row in self.rows], dtype="<U1").reshape(n_rows, n_cols)
            for char, material in self.legend:
                out[chars == char] = MATERIAL_CODE[material]
        elif self.image_cells:
            out[...] = np.frombuffer(self.image_cells, dtype=np.uint8).reshape(n_rows, n_cols)
        if self.shapes:
            from liquidplay.level.terrain_source import paint_shapes

            paint_shapes(out, self.shapes, self.cell_size)
        return out


@dataclass(frozen=True)
class FluidKindDef:
    """One kind of fluid particle."""

    name: str = "water"
    """Identifier used by pools, spouts, goals and reactions; not a material name."""
    gravity_scale: float = bounded(1.0, GRAVITY_SCALE)
    """Multiplier on world gravity (dimensionless); [-2, 2]; negative rises (steam -0.3)."""
    color: Tuple[int, int, int] = bounded((60, 140, 255), Range(0, 255, "8-bit", integer=True))
    """Display colour as 8-bit RGB, each in [0, 255] (renderers only)."""
    lifetime: float = bounded(0.0, LIFETIME)
    """Seconds a particle lives from its creation or from turning into this kind; 0 is forever.
    [0, 3600]."""
    color_mixing: float = bounded(0.0, COLOR_MIXING)
    """Rate at which touching particles blend colours, 1/s; 0 keeps them. [0, 60]."""
    viscosity: float = bounded(0.0, VISCOSITY)
    """The kind's own kinematic viscosity, px²/s; 0 flows like water. [0, 10000]."""
    tension: float = bounded(0.0, TENSION)
    """The kind's surface tension γ (in the units of σ/ρ0), px³/s²; 0 has none, drops bead from ~10⁶.
    [0, 5000000]."""
    density: float = bounded(1.0, DENSITY_RATIO)
    """Density relative to water's (the particles' mass ratio), dimensionless; below 1 floats on
    water (oil 0.8), above sinks through it. [0.25, 4]."""
    wall: bool = False
    """Wall particles: they never move, and the other fluids collide with them (a pool of them
    is a fixed barrier)."""
    grain_friction: float = bounded(0.0, GRAIN_FRICTION)
    """Coulomb friction μ of a granular kind's grains (dimensionless); > 0 makes sand or powder
    that heaps (angle of repose ≈ 27° at 0.3, 37° at 0.5, no steeper beyond); 0 is a liquid. [0, 2]."""


DEFAULT_FLUIDS: Tuple[FluidKindDef, ...] = (
    FluidKindDef("water", 1.0, (60, 140, 255)),
    FluidKindDef("poison", 1.0, (150, 60, 200)),
    FluidKindDef("ooze", 1.0, (90, 200, 60), viscosity=1500.0),
    FluidKindDef("steam", -0.3, (220, 220, 230)),
    FluidKindDef("sand", 1.0, (214, 178, 108), grain_friction=0.5),
    # Oil floats on water (density 0.8) and burns: a hot cell sets it alight into fire, a
    # short-lived flame that rises and spreads along the oil it touches (DEFAULT_REACTIONS).
    FluidKindDef("oil", 1.0, (45, 38, 28), density=0.8),
    FluidKindDef("fire", -0.6, (255, 150, 40), lifetime=1.0),
)
"""Fluids every level has; a level's ``fluids`` entry with the same name overrides one."""


@dataclass(frozen=True)
class ReactionDef:
    """What happens when a particle of fluid ``a`` touches ``b`` (a fluid or a material).

    Outcomes: ``"keep"``; ``"destroy"`` (the particle is removed; a material cell becomes empty);
    a fluid name (the particle turns into it); for a material ``b`` also a material name (the
    cell turns into it) or ``"grow"`` (the material spreads into a neighbouring empty cell).
    """

    a: str = "poison"
    """The fluid that touches."""
    b: str = "water"
    """The fluid or material touched."""
    a_becomes: str = "keep"
    """Outcome for the ``a`` particle."""
    b_becomes: str = "poison"
    """Outcome for the ``b`` particle or cell."""
    chance: float = bounded(1.0, Range(0, 1, "dimensionless", lo_open=True))
    """Probability per contact per frame (dimensionless); (0, 1]."""


DEFAULT_REACTIONS: Tuple[ReactionDef, ...] = (
    ReactionDef("poison", "water", "keep", "poison"),
    ReactionDef("ooze", "water", "destroy", "destroy"),
    ReactionDef("water", "hot", "steam", "keep"),
    ReactionDef("steam", "cold", "water", "keep"),
    ReactionDef("ooze", "algae", "keep", "rock"),
    ReactionDef("water", "algae", "destroy", "grow", 0.05),
    ReactionDef("poison", "algae", "keep", "empty"),
    ReactionDef("oil", "hot", "fire", "keep"),
    ReactionDef("fire", "oil", "keep", "fire"),
    ReactionDef("fire", "water", "destroy", "keep"),
)
"""Rules every level has unless it sets ``"default_reactions": false``; a level rule for the same
(a, b) pair replaces the default one."""


@dataclass(frozen=True)
class PoolDef:
    """A block of fluid present at the start: exactly one of ``box`` and ``circle`` is set."""

    fluid: str = "water"
    """Fluid name."""
    box: Optional[Box] = None
    """Region (x0, y0, x1, y1) in px, filled at the world spacing."""
    circle: Optional[Tuple[float, float, float]] = None
    """Disc (cx, cy, r) in px, filled at the world spacing."""
    group: Optional[str] = None
    """None: loose fluid; "rigid" or "elastic": the pool is one particle group of that kind
    (``Fluid.create_group``)."""
    stiffness: float = bounded(0.5, GROUP_STIFFNESS)
    """Elastic pool: share of the way back to its rest shape per 1/60 s, dimensionless. (0, 1]."""
    damping: float = bounded(0.1, GROUP_DAMPING)
    """Elastic pool: share of its motion relative to its rigid fit removed per 1/60 s,
    dimensionless. [0, 1]."""

    @property
    def area(self) -> float:
        """Covered area in px²."""
        if self.box is not None:
            x0, y0, x1, y1 = self.box
            return (x1 - x0) * (y1 - y0)
        if self.circle is not None:
            return float(np.pi) * self.circle[2] ** 2
        return 0.0


@dataclass(frozen=True)
class LevelSpout:
    """A spout of a level: an id, a fluid name and the nozzle settings in the level's units.

    :meth:`spout_def` makes the fluid's :class:`~liquidplay.fluid.sources.SpoutDef` from it
    (angles in radians); the ranges are the same :mod:`liquidplay.ranges` settings.
    """

    id: str = "spout"
    """Unique identifier (letters, digits, ``_``, ``-``; ≤ 40 chars)."""
    position: Vec2 = (0.0, 0.0)
    """Nozzle in px, inside the world."""
    fluid: str = "water"
    """Fluid name."""
    rate: float = bounded(8.0, SPOUT_RATE)
    """Particles per second; (0, 2000]."""
    speed: float = bounded(150.0, SPOUT_SPEED)
    """Exit speed in px/s; [0, 5000]."""
    angle: float = bounded(90.0, SPOUT_ANGLE.in_degrees())
    """Direction in degrees from +x towards +y (90 = down); [-360, 360]."""
    spread: float = bounded(10.0, SPOUT_SPREAD.in_degrees())
    """Full cone width in degrees; [0, 180]."""
    count: Optional[int] = bounded(None, SPOUT_COUNT)
    """Particles in total, [1, 20000]; None = endless."""
    enabled: bool = True
    """Emitting at the start."""
    tap_to_release: bool = False
    """Emits only while enabled by a player tap on the nozzle (taps toggle it)."""

    def spout_def(self, kind: int) -> SpoutDef:
        """The fluid's spout definition, emitting fluid kind ``kind`` (an index), angles in rad.

        A tap-to-release spout starts closed whatever ``enabled`` says: the player opens it.
        """
        return SpoutDef(position=tuple(self.position), angle=math.radians(self.angle), speed=self.speed,
                        rate=self.rate, spread=math.radians(self.spread), kind=kind, count=self.count,
                        enabled=self.enabled and not self.tap_to_release)


@dataclass(frozen=True)
class DrainDef:
    """A goal region that swallows fluid."""

    id: str = "drain"
    """Unique identifier."""
    box: Box = (0.0, 0.0, 10.0, 10.0)
    """Region (x0, y0, x1, y1) in px, inside the world."""
    accepts: Tuple[str, ...] = ("water",)
    """Fluids that count towards ``amount``; at least one."""
    amount: int = bounded(50, GOAL_AMOUNT)
    """Accepted particles needed to fill it; [1, 20000]."""
    forbidden: Tuple[str, ...] = ("poison", "ooze")
    """Fluids whose arrival loses the level; disjoint from ``accepts``."""


@dataclass(frozen=True)
class DuckDef:
    """A collectible that fills when enough accepted fluid touches it (one star each)."""

    id: str = "duck"
    """Unique identifier."""
    position: Vec2 = (0.0, 0.0)
    """Centre in px, inside the world."""
    radius: float = bounded(16.0, Range(2, 200, "px"))
    """Touch radius in px; [2, 200]."""
    accepts: Tuple[str, ...] = ("water",)
    """Fluids that fill it; at least one."""
    amount: int = bounded(5, Range(1, 1000, "particles", integer=True))
    """Particles needed to fill it; [1, 1000]."""
    ruined_by: Tuple[str, ...] = ("poison",)
    """Fluids whose touch ruins it; disjoint from ``accepts``."""


@dataclass(frozen=True)
class FluidTrigger:
    """Fires when ``amount`` particles of ``fluids`` are in ``region`` or touch shape ``shape``.

    Exactly one of ``region`` and ``shape`` is set.
    """

    region: Optional[Box] = None
    """Region (x0, y0, x1, y1) in px."""
    shape: Optional[str] = None
    """Id of a body or gate whose shape the fluid must touch."""
    fluids: Tuple[str, ...] = ("water",)
    """Fluids that count; at least one."""
    amount: int = bounded(1, GOAL_AMOUNT)
    """Particles needed; [1, 20000]."""


@dataclass(frozen=True)
class BodyTrigger:
    """Fires while the body ``body`` overlaps ``region``."""

    region: Box = (0.0, 0.0, 10.0, 10.0)
    """Region (x0, y0, x1, y1) in px."""
    body: str = "body"
    """Id of a body."""


@dataclass(frozen=True)
class SwitchAction:
    """One effect of a switch."""

    kind: str = "open_gate"
    """One of ``open_gate``, ``close_gate``, ``toggle_gate`` (target a gate), ``toggle_spout``
    (a spout) and ``toggle_field`` (a field)."""
    target: str = "gate"
    """Id of the gate, spout or field."""


@dataclass(frozen=True)
class SwitchDef:
    """A trigger and the actions it runs."""

    id: str = "switch"
    """Unique identifier."""
    trigger: Union[FluidTrigger, BodyTrigger] = field(default_factory=FluidTrigger)
    """What fires it."""
    mode: str = "latching"
    """``latching``: fires once and stays on; ``momentary``: actions run again (undoing toggles,
    closing opened gates) when the trigger stops."""
    actions: Tuple[SwitchAction, ...] = ()
    """Effects in order; 1 to 16."""


@dataclass(frozen=True)
class ShapeDef:
    """A collision shape in its body's local frame (px)."""

    kind: str = "box"
    """``box``, ``circle``, ``poly`` or ``segment``."""
    size: Optional[Vec2] = None
    """Box width and height in px, each in (0, 8192]; box only."""
    radius: float = 0.0
    """Circle radius, or segment half-thickness, in px; circle (0, 4096], segment [0, 100]."""
    vertices: Tuple[Vec2, ...] = ()
    """Poly: 3–32 vertices of a convex polygon; segment: its 2 end points. Local px."""


@dataclass(frozen=True)
class BodyDef:
    """A rigid body with one shape."""

    id: str = "body"
    """Unique identifier."""
    type: str = "static"
    """``static``, ``dynamic`` or ``kinematic``."""
    shape: ShapeDef = field(default_factory=lambda: ShapeDef("box", (40.0, 40.0)))
    """Collision shape, local to ``position``."""
    position: Vec2 = (0.0, 0.0)
    """Body origin in px, inside the world."""
    angle: float = bounded(0.0, Range(-360, 360, "degrees"))
    """Initial rotation in degrees (towards +y, i.e. clockwise on screen); [-360, 360]."""
    density: float = bounded(0.5, Range(0.01, 100, "mass/px²"))
    """Mass per px² (dynamic bodies); [0.01, 100]. Water's rest density is 1, so 0.5 floats half
    submerged; bodies lighter than 1/100 of the water are refused (they cannot be simulated
    stably against it)."""
    friction: float = bounded(0.7, Range(0, 10, "dimensionless"))
    """Coulomb friction coefficient (dimensionless); [0, 10]."""
    elasticity: float = bounded(0.1, Range(0, 1, "dimensionless"))
    """Restitution (dimensionless); [0, 1]."""
    pinned: bool = False
    """Dynamic bodies only: a pivot joint to the static world at ``position``."""
    motor_rate: Optional[float] = bounded(None, Range(-100, 100, "rad/s"))
    """Pinned bodies only: motor angular velocity in rad/s, [-100, 100]; None = free pivot."""


@dataclass(frozen=True)
class GateDef:
    """A kinematic body that moves along a path: at ``path[0]`` closed, at ``path[-1]`` open."""

    id: str = "gate"
    """Unique identifier (also the id of its body)."""
    body: BodyDef = field(default_factory=lambda: BodyDef("gate", "kinematic"))
    """Its body: type ``kinematic``, position = ``path[0]``."""
    path: Tuple[Vec2, ...] = ((0.0, 0.0), (0.0, -40.0))
    """2–64 points in px, inside the world, visited in order when opening."""
    speed: float = bounded(60.0, Range(0, 5000, "px/s", lo_open=True))
    """Travel speed along the path in px/s; (0, 5000]."""
    open: bool = False
    """Starts open (at the end of the path)."""


@dataclass(frozen=True)
class LevelFlock:
    """A group of boids of a level (fish swim in fluid, birds fly in air).

    The game adds them to one :class:`~liquidplay.flock.Flock` whose
    :class:`~liquidplay.flock.FlockDef` holds the behaviour; this says where they start, how many
    there are and what the level asks of them.
    """

    id: str = "flock"
    """Unique identifier."""
    kind: str = "fish"
    """``fish`` or ``bird``."""
    count: int = bounded(10, Range(1, MAX_AGENTS, "agents", integer=True))
    """Agents; [1, 2000] (all flocks together ≤ 2000)."""
    region: Box = (0.0, 0.0, 100.0, 100.0)
    """Spawn region (x0, y0, x1, y1) in px."""
    goal: Optional[Box] = None
    """Region the flock must reach to win, or None."""
    must_survive: bool = False
    """The level is lost if an agent dies (e.g. a fish left without water)."""


@dataclass(frozen=True)
class FieldDef:
    """A flow primitive (see :mod:`liquidplay.fields`): a velocity field that drags particles,
    agents and bodies towards its local flow.

    Types and the keys they use: ``uniform`` (speed, direction, region), ``source`` / ``sink``
    (strength, position, core_radius, region), ``vortex`` (strength, position, core_radius,
    region) and ``fan`` (speed, position, direction, spread, range, falloff, region).
    """

    id: str = "field"
    """Unique identifier."""
    type: str = "uniform"
    """``uniform``, ``source``, ``sink``, ``vortex`` or ``fan``."""
    speed: float = bounded(300.0, Range(0, 5000, "px/s"))
    """Flow speed in px/s (uniform: everywhere; fan: at the nozzle); [0, 5000]."""
    strength: float = bounded(20000.0, Range(-1e7, 1e7, "px²/s"))
    """Source/sink: volume flux Q in px²/s, [0, 1e7] (a sink pulls in); vortex: circulation Γ in
    px²/s, [-1e7, 1e7], positive turns clockwise on the y-down screen."""
    position: Optional[Vec2] = None
    """Centre or fan nozzle in px, inside the world (required for all but uniform)."""
    direction: float = bounded(0.0, Range(-360, 360, "degrees"))
    """Flow direction in degrees from +x towards +y; [-360, 360] (uniform, fan)."""
    core_radius: float = bounded(10.0, Range(1, 4096, "px"))
    """Radius in px inside which the flow falls linearly to zero (Rankine core); [1, 4096]."""
    spread: float = bounded(40.0, Range(0, 180, "degrees", lo_open=True, hi_open=True))
    """Fan cone full opening in degrees; (0, 180)."""
    range: float = bounded(400.0, Range(0, 8192, "px", lo_open=True))
    """Fan reach in px; (0, 8192]."""
    falloff: float = bounded(1.0, Range(0, 3, "dimensionless"))
    """Fan exponent of (1 − r/range), dimensionless; [0, 3]."""
    region: Optional[Box] = None
    """Confine to this region; None = everywhere."""
    enabled: bool = True
    """Active at the start (switches toggle it)."""


@dataclass(frozen=True)
class RulesDef:
    """Win and lose conditions beyond the defaults."""

    win_requires: str = "all_goals"
    """``all_goals``: every drain full and every flock goal reached; ``any_drain``: one drain."""
    min_ducks: int = 0
    """Ducks that must be filled to win; [0, number of ducks]."""
    wins_without_input: bool = False
    """True if the level may be won with no player action (``check`` tests that it is not)."""
    allow_digging: bool = True
    """False for a no-dig challenge: dig actions are ignored."""


@dataclass(frozen=True)
class DigAction:
    """A dig stroke: a capsule polyline carved out of dirt at frame ``frame``."""

    frame: int = bounded(0, ACTION_FRAME)
    """Fixed frame index; [0, 1000000]."""
    points: Tuple[Vec2, ...] = ()
    """1–256 points in px, inside the world."""
    radius: float = bounded(10.0, Range(1, 100, "px"))
    """Brush radius in px; [1, 100]."""


@dataclass(frozen=True)
class TapAction:
    """A tap (releases a tap-to-release spout under it) at frame ``frame``."""

    frame: int = bounded(0, ACTION_FRAME)
    """Fixed frame index; [0, 1000000]."""
    position: Vec2 = (0.0, 0.0)
    """Tap point in px, inside the world."""


@dataclass(frozen=True)
class Level:
    """A validated level: every list is a tuple, in file order."""

    format: int = 1
    """Format version (only 1 exists)."""
    name: str = ""
    """Title shown to players; ≤ 80 chars."""
    description: str = ""
    """One-paragraph hint or story; ≤ 1000 chars."""
    world: WorldDef = field(default_factory=WorldDef)
    terrain: TerrainDef = field(default_factory=TerrainDef)
    fluids: Tuple[FluidKindDef, ...] = DEFAULT_FLUIDS
    reactions: Tuple[ReactionDef, ...] = DEFAULT_REACTIONS
    pools: Tuple[PoolDef, ...] = ()
    spouts: Tuple[LevelSpout, ...] = ()
    drains: Tuple[DrainDef, ...] = ()
    ducks: Tuple[DuckDef, ...] = ()
    switches: Tuple[SwitchDef, ...] = ()
    gates: Tuple[GateDef, ...] = ()
    bodies: Tuple[BodyDef, ...] = ()
    flocks: Tuple[LevelFlock, ...] = ()
    fields: Tuple[FieldDef, ...] = ()
    rules: RulesDef = field(default_factory=RulesDef)
    solution: Tuple[Union[DigAction, TapAction], ...] = ()
    """Recorded player actions, frames non-decreasing."""
    source: str = "<string>"
    """Where it was loaded from (file path or ``"<string>"``)."""

    def fluid(self, name: str) -> FluidKindDef:
        """The fluid kind called ``name`` (KeyError if none)."""
        for kind in self.fluids:
            if kind.name == name:
                return kind
        raise KeyError(name)

    def pool_particle_estimate(self) -> int:
        """Particles the pools imply at the world spacing (area / spacing²), dimensionless."""
        s2 = self.world.spacing**2
        return int(sum(pool.area for pool in self.pools) / s2)
