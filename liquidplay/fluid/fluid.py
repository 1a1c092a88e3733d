"""The ``Fluid``: particles as parallel numpy arrays beside a user's ``pymunk.Space``.

One call, ``fluid.step(dt)``, advances the particles by ``dt`` seconds in a fixed order:

1. spouts emit (new particles join before the solver sees the frame);
2. substeps of the chosen solver ("pbf" by default, "sph" for Müller 2003 weakly compressible SPH,
   "dfsph" for divergence-free SPH),
   each a named pipeline of passes over the particle state (``liquidplay.fluid.pipeline``;
   ``fluid.passes`` lists them): for PBF predict → walls → sort → neighbours → density solve →
   contact response → viscosity; every pass runs on the backend ``FluidDef.backend`` names;
3. groups, colour mixing and lifetimes (``liquidplay.fluid.behaviours``);
4. drains remove the particles inside them and count them by kind; the contact report is built.

Walls are the static shapes of the Space (Segment, Poly, Circle, each with its radius) plus the
world bounds. The shapes of dynamic and kinematic bodies push the particles and are pushed back
(``liquidplay.fluid.coupling``): inside each substep the bodies move at their velocities, the
particles are projected out of them (tunnel-proof against the bodies' previous poses), and every
impulse a particle receives goes, opposite, to the body at the contact point. ``shape.filter``
against ``FluidDef.filter`` decides which shapes take part; sensors only report. After each step
``fluid.contacts`` says which shapes the particles touched and the impulses they gave.
The particle arrays are re-sorted into spatial cell order at every neighbour search,
so an index is valid only until the next ``step``: follow a particle by its entry in ``ids``.
"""

from __future__ import annotations

import cmath
import dataclasses
import math
from dataclasses import dataclass, fields

import numpy as np
import pymunk

from liquidplay.fluid import dfsph, pbf, pipeline, sph
from liquidplay.fluid.backend import get_backend
from liquidplay.fluid.behaviours import ParticleExtras
from liquidplay.fluid.body_rows import BodyRows
from liquidplay.fluid.boundary import TOUCH_TOLERANCE, Colliders
from liquidplay.fluid.collide import settle_contacts, settle_contacts_loop
from liquidplay.fluid.contacts import FluidContacts
from liquidplay.fluid.coupling import BodyCoupling, filters_collide
from liquidplay.fluid.granular import KindGrains
from liquidplay.fluid.groups import Group, create_group
from liquidplay.fluid.kernels import pbf_kernel
from liquidplay.fluid.neighbors import CellIndex, cell_order, find_pairs, pairs_sorted
from liquidplay.fluid.particles import Particles
from liquidplay.fluid.queries import QueryIndex, RayHit, RayHits, box_of, corners_of
from liquidplay.fluid.sources import Drain, Spout, SpoutDef
from liquidplay.fluid.tension import KindTension
from liquidplay.fluid.viscosity import KindViscosity
from liquidplay.fluid.vorticity import curl_scale
from liquidplay.fluid.wall_list import WALL_INSET, wall_tables
from liquidplay.ranges import (COLOR_MIXING, DENSITY_RATIO, GRAIN_FRICTION, GRAVITY_SCALE, LIFETIME, SEED, SPACING, TENSION,
                               VISCOSITY, Range, bounded, check_ranges, time_step)
from liquidplay.readonly import read_only

__all__ = ["FAST", "Fluid", "FluidContacts", "FluidDef", "FluidKind"]


@dataclass(frozen=True)
class FluidKind:
    """A kind of fluid sharing the solver with the others (water, poison, steam, …)."""

    name: str = "water"
    gravity_scale: float = bounded(1.0, GRAVITY_SCALE)
    """Multiplier on the Space's gravity, dimensionless; negative rises (steam ≈ −0.3). [-2, 2]."""
    lifetime: float = bounded(0.0, LIFETIME)
    """Seconds a particle of this kind lives (from its creation, or from turning into this kind);
    0 is forever. [0, 3600]."""
    color: tuple[float, float, float, float] = (60.0, 140.0, 255.0, 255.0)
    """RGBA a new particle of this kind starts with, each channel in [0, 255] (``Fluid.colors``)."""
    color_mixing: float = bounded(0.0, COLOR_MIXING)
    """Rate at which touching particles' colours blend, 1/s; 0 keeps colours. A pair blends at the
    smaller of its two kinds' rates. [0, 60]."""
    viscosity: float = bounded(0.0, VISCOSITY)
    """The kind's own kinematic viscosity ν, px²/s, on top of the solver's (XSPH or SPH μ): its
    velocity diffuses as ν∇²v (``liquidplay.fluid.viscosity``). A pair shears at the larger of its
    two kinds' ν. [0, 10000]; ooze ≈ 1,000–2,000, honey-slow from ~5,000."""
    wall: bool = False
    """Wall particles (LiquidFun's ``b2_wallParticle``): they never move (no gravity, no solver
    push, velocity 0) and the others collide with them and shear against them (no slip)."""
    tension: float = bounded(0.0, TENSION)
    """The kind's surface tension γ, px³/s² (the units of σ/ρ0; a strength, not a calibrated σ):
    Akinci's cohesion and curvature forces between its particles (``liquidplay.fluid.tension``),
    so drops bead and a free blob rounds. A pair pulls at the smaller of its two kinds' γ (a kind
    without tension does not cling to it). [0, 5000000] (the explicit force's stable bound at the default
    spacing, ``tension``'s docstring); a resting PBF drop keeps rms motion of about 11 px/s at 10⁶."""
    grain_friction: float = bounded(0.0, GRAIN_FRICTION)
    """Coulomb friction coefficient μ of this kind's grains, dimensionless: > 0 makes a granular
    kind (sand, powder) whose particles touch and rub instead of flowing under pressure, and heap
    (``liquidplay.fluid.granular``; the PBF solver only). A pair rubs at the smaller of its two
    kinds' μ, so grains slip past water; grains rub on static walls with their own μ. 0 is a
    liquid. [0, 2]; sand ≈ 0.5–1."""
    density: float = bounded(1.0, DENSITY_RATIO)
    """The kind's density relative to ``FluidDef.rest_density``, dimensionless: its particles
    carry m = density · m0 (m0 puts the rest lattice at ρ0), so a kind below 1 floats on one at 1
    (oil ≈ 0.8) and one above sinks through it. Gravity still accelerates every kind alike; the
    buoyancy comes from the pressure, which pushes a light particle further (``fluid.pbf``:
    Macklin et al. 2014 §7.1; ``fluid.sph``: Solenthaler & Pajarola 2008). Bodies feel each
    particle's own mass (Archimedes with layers). [0.25, 4] (measured stable); PBF and SPH only
    (DFSPH raises). Every pair pass (tension, viscosity, XSPH, the compression-rate
    projection, grain contacts) splits its exchange by inverse mass, so Σ m v is kept."""

    def __post_init__(self) -> None:
        if not isinstance(self.wall, bool):
            raise ValueError(f"FluidKind.wall must be True or False, got {self.wall!r}")
        if not (isinstance(self.gravity_scale, (int, float)) and math.isfinite(self.gravity_scale)):
            raise ValueError(f"FluidKind.gravity_scale must be a finite number, got {self.gravity_scale!r}")
        try:
            color = tuple(float(c) for c in self.color)
        except (TypeError, ValueError):
            color = ()
        if len(color) != 4 or not all(0.0 <= c <= 255.0 for c in color):
            raise ValueError(f"FluidKind.color: got {self.color!r}, expected 4 numbers (r, g, b, a) "
                             "in [0, 255]")
        object.__setattr__(self, "color", color)
        check_ranges(self)


FAST = {"pbf_kernel": "poly6", "xsph": 0.05, "wall_density": False, "iterations": 4}
"""The fields of ``FluidDef.fast``: poly6 over 2 spacings, XSPH 0.05, no walls' density and 4
iterations, 0.63× the default frame at the price of a more damped, more
compressible water."""


@dataclass(frozen=True)
class FluidDef:
    """Everything that defines a fluid; complete defaults suit a game at 1/60 s frames.

    Every numeric field's unit and range are given once, in its :func:`~liquidplay.ranges.bounded`
    metadata; the docstrings repeat the interval and construction checks it.
    """

    spacing: float = bounded(6.0, SPACING)
    """Rest distance between neighbouring particles (Space units); also the particle diameter. [2, 40]."""
    smoothing_ratio: float | None = bounded(None, Range(1.8, 2.6, "dimensionless"))
    """Kernel support h as a multiple of ``spacing``, dimensionless. [1.8, 2.6]. None (the default)
    takes the solver's own (``support_ratio``): 2.3 for PBF on Wendland's kernel (which does not
    pair particles at that reach, and keeps a slosh's amplitude with it), 2 otherwise."""
    rest_density: float = bounded(1.0, Range(0.01, 100, "mass/px²"))
    """ρ0, mass per Space unit² (pymunk's shape density convention: water next to a body of
    density 0.5 makes it float half submerged). [0.01, 100]."""
    solver: str = "pbf"
    """"pbf" (Position Based Fluids, default, stable at 1/60 s with ≤ 4 substeps), "sph"
    (Müller 2003 weakly compressible SPH, substeps from the CFL bound) or "dfsph" (Bender &
    Koschier's divergence-free SPH, ``liquidplay.fluid.dfsph``; experimental)."""
    substeps: int = bounded(4, Range(1, 16, "dimensionless", integer=True))
    """PBF substeps per 1/60 s of ``step``; DFSPH's fewest (more when its CFL bound asks). [1, 16].
    A ``step(dt)`` runs round(substeps · 60 · dt) of them, at least 1 (``Fluid.substeps_for``): 8
    at 1/30 s frames, 2 at 1/120 s, so the substep, and with it everything PBF does once a substep
    (the speed cap of half a kernel radius per substep, the constraint iterations, XSPH's
    smoothing), is the same at any frame rate, and a tank stepped at 1/30 s is bit-identical to
    the same tank stepped twice as often at 1/60 s. With a fixed count per frame, 1/30 s frames
    would cap the water at 720 px/s at the default spacing (the speed of a 264 px fall) and 1/120 s
    frames lengthen a slosh's period by 6 % (``benchmarks/fluid_geometries.py``)."""
    iterations: int = bounded(5, Range(1, 10, "dimensionless", integer=True))
    """PBF constraint iterations per substep, at most (``density_tolerance`` stops them earlier
    once the water is within it; with the tolerance at 0, exactly this many). [1, 10]. At 4 a
    squeezed blob's kinetic energy rises again by ~1e-5 of its start in a frame (a compression
    left over springs back) and 90-deep water's mean compression is 0.9 % (0.63 % at 5)."""
    chebyshev: float = bounded(0.8, Range(0, 0.92, "dimensionless"))
    """PBF: spectral-radius estimate ρ of the Chebyshev acceleration of the constraint
    iterations (Wang 2015), dimensionless; 0 disables it. [0, 0.92]. At 0.8 and 4 fixed iterations
    (without the walls' density) a tank 90 particles deep settles at 1.4 % mean / 6.7 % max
    compression (2.0 / 10.1 % without), at no extra cost, and the residual compression no longer
    springs back (a squeezed blob's kinetic energy never rises). From 0.85 the extrapolation overshoots where water rests against wall
    joints (a still pool there shimmers at 20–40 px/s instead of 3) and above ~0.93 it diverges."""
    walls_each_iteration: bool = False
    """PBF: project the static walls after every constraint iteration (Macklin & Müller's order),
    not only after the prediction and the last one (which still project walls, bodies and bounds
    with the full tunnel-proof pass). The iterations project over the substep's contact list
    (``liquidplay.fluid.wall_list``: the walls' broad phase runs once a substep), one pass each.
    Without it the last iteration pushes the floor row into segment walls lying inside the bounds
    and the projection puts it back: a tank 90 particles deep with its segments inside settled at
    1.80 / 15 % mean / max compression against 1.39 / 6.9 % with it (4 iterations, no walls'
    density)."""
    wall_density: bool = True
    """PBF (on by default): the static walls and the bounds carry density (Akinci et al. 2012, with the rest
    lattice continued behind each wall instead of boundary particles; ``liquidplay.fluid.wall_list``):
    a particle near a wall counts the lattice rows behind it in its density and their gradient
    in its constraint, so the rows next to a wall are not under-dense and the floor row and the
    corners do not pack tighter than the bulk; each wall is credited the impulse of its push
    (``contacts``). Segments, polygon edges and the bounds (except where a shape lies on them);
    not circles. The hard projection out of the walls and the bounds then sits
    ``wall_list.WALL_INSET`` spacings inside the radius (``Fluid.wall_radius``: at the radius it
    pinned the floor row and damped a slosh). With ``walls_each_iteration`` a tank 90 particles
    deep (4 fixed iterations) settled at 1.29 / 3.1 % mean / max compression, 6 iterations at
    0.80 / 2.0 % (the projection at the radius; inset, without ``walls_each_iteration``: 1.29 /
    3.5 %). Off, the
    particles within h of a body near a wall count it all the same (``body_rows``: the film under
    a heavy body drains)."""
    density_tolerance: float = bounded(0.0, Range(0, 0.05, "dimensionless"))
    """PBF: stop the constraint iterations of a substep once the mean compression
    max(ρ_i/ρ0 − 1, 0) the solver sees is at most this (dimensionless; the IISPH/DFSPH rule),
    between ``min_iterations`` and ``iterations``; 0 always runs ``iterations``. [0, 0.05]. The
    solver's mean counts the walls' density and the free surface (which reads 0), so shallow
    level water stops after 1–3 iterations (``Fluid.last_iterations``) and a tank 90 particles
    deep runs to the cap. The count depends only on the state: the same inputs give the same
    iterations."""
    min_iterations: int = bounded(1, Range(1, 10, "dimensionless", integer=True))
    """PBF with ``density_tolerance``: the fewest constraint iterations per substep, at most
    ``iterations``. [1, 10]."""
    omega: float = bounded(0.75, Range(0.3, 1, "dimensionless"))
    """PBF under-relaxation of each Jacobi iteration's correction, dimensionless. [0.3, 1]. Below 1
    it damps the checkerboard mode that makes deep water jitter when iterations are many."""
    relaxation: float = bounded(0.05, Range(0.001, 1, "dimensionless"))
    """PBF constraint relaxation ε, dimensionless (relative to a rest particle's gradient sum).
    Larger is softer. [0.001, 1]."""
    scorr_k: float = bounded(0.0, Range(0, 0.05, "dimensionless"))
    """PBF artificial-pressure strength s_corr, dimensionless (a constraint violation). [0, 0.05].
    Off by default: with compression-only constraints nothing clumps, and s_corr is a repulsion
    that adds kinetic energy (about +0.09 % per frame in a spinning blob)."""
    scorr_dq: float = bounded(0.2, Range(0.1, 0.3, "dimensionless"))
    """PBF artificial-pressure reference distance Δq as a fraction of h. [0.1, 0.3]."""
    pbf_kernel: str = "wendland"
    """PBF: the kernel the density constraint is summed with (``kernels.PbfKernel``). "poly6":
    poly6's density with the spiky kernel's gradient as the constraint's gradient, as
    Macklin & Müller 2013 do; the step then does not follow the density's own gradient. "spiky":
    density and gradient from the spiky kernel, W = κ (h − r)³ (``kernels.spiky_density_scale``),
    so each iteration projects along the true gradient of its constraint and no close pair goes
    unseen (poly6 flattens out as r → 0). It keeps more of a slosh (0.77–0.80 per period against
    0.65–0.71) and settles deep water less compressed, but a one-particle column stands on the
    walls after a dam break. "wendland": Wendland's C² function and its own gradient, which
    vanishes as r → 0 and does not pair particles, so its support reaches 2.3 spacings (the
    default ``smoothing_ratio`` for it): the default. With ``xsph=0`` and the walls' density (the
    defaults) a slosh keeps 0.83 of its amplitude per period (poly6's setting ``FAST``:
    0.65–0.71) with its period within 3 % of linear theory, water 90 particles deep settles at
    0.6 % mean / 3.3–3.8 % max compression (1.4–1.8 / 6.8–15 %) and a tank's jet reaches
    0.92 √(2gh) (0.87), for 1.6× ``FAST``'s frame with its 5 iterations
    (``benchmarks/RESULTS.md``, "PBF's defaults")."""
    xsph: float = bounded(0.0, Range(0, 0.5, "dimensionless"))
    """PBF: XSPH viscosity c, dimensionless. [0, 0.5]. Off by default: Wendland's kernel settles
    still water without it, and at 0.05 it takes ~0.1 of a slosh's amplitude per period."""
    xsph_surface: float = bounded(1.0, Range(0, 1, "dimensionless"))
    """PBF: the share of ``xsph`` a pair takes when one of its particles is not inside the water
    (density below ``pbf.FULL`` = 0.95 ρ0: the free surface, spray), dimensionless; 1 smooths
    every pair alike. [0, 1]. Still water's particle-scale jitter lives in the bulk, while the
    slosh leaks its energy through XSPH at the sparse surface: with ``xsph=0.1``,
    ``xsph_surface=0.05`` and ``velocity_iterations=1`` a pool by wall joints rests at 2–3 px/s
    (95th percentile) and a slosh keeps ~0.79 of its amplitude per period (the defaults: 4.5–5.3
    px/s, 0.68–0.71; ``benchmarks/RESULTS.md``)."""
    velocity_iterations: int = bounded(0, Range(0, 10, "dimensionless", integer=True))
    """PBF: Jacobi steps per substep of the projection that removes the velocities' compression
    rate after the density solve (``liquidplay.fluid.divergence``); 0 disables it. [0, 10]."""
    vorticity: float = bounded(0.0, Range(0, 200, "px/s"))
    """PBF: vorticity confinement ε, px/s (Macklin & Müller 2013 §5; ``liquidplay.fluid.vorticity``):
    after XSPH each particle is pushed around the nearest concentration of the velocity's curl
    with the acceleration ε·|ω| (ω in 1/s), so eddies that smoothing would smear out keep
    turning; 0 (the default) skips the pass. [0, 200]. One substep gives a vortex of radius h
    a relative gain of about 2εΔt/h (1 % at ε ≈ 14 px/s at the default spacing and substeps);
    still water by wall joints moves at 6 px/s at ε = 10, 14 at 30, 52 at 100 (the defaults'
    4.5–5.3), and from ~300 it boils. It keeps no more of a slosh (0.68–0.72 per period at
    ε = 10–30), and as an external force per particle it adds energy and does not keep a free
    blob's momentum (``benchmarks/RESULTS.md``, "Vorticity confinement")."""
    sound_speed: float = bounded(3400.0, Range(100, 20000, "px/s"))
    """SPH only: speed of sound c (units/s); stiffness k = c². [100, 20000]. Water at rest is
    compressed by g·depth/c² (Monaghan's pressure term): at the default a tank 90 particles deep
    settles 1.9 % compressed on average, 45 deep 0.9 %; the CFL substeps grow in proportion to
    c (3,400 is the fastest that still water runs at 12 a frame)."""
    viscosity: float = bounded(250.0, Range(0, 5000, "mass/(px·s)"))
    """SPH only: dynamic viscosity μ, mass/(unit·s). [0, 5000]. What it holds at the default:
    the dam-break front to Martin & Moyce on frictionless floors (8.7 % off at 250, 9.2 % at
    200, 10–11 % at 150–100) and still pools by wall joints; each halving keeps more of a slosh
    (0.73 per period at 250, 0.78 at 100). With the density and the pressure on one kernel
    (``liquidplay.fluid.sph``) nothing needs it to damp the pressure's own noise: poly6's
    density with the spiky gradient needed 800 for that (at 250 a pool over a V floor moved at
    24 px/s by its joints, 2.3× the water around). With the compression-rate projection
    (``sph_velocity_iterations``) μ = 200 goes with it (``benchmarks/RESULTS.md``)."""
    viscosity_form: str = "central"
    """SPH only: "central" — Cleary's pair force along the line between the particles, which
    conserves angular momentum — or "muller" — Müller 2003's Laplacian kernel along the velocity
    difference, which also brakes rigid rotation."""
    pressure_form: str = "monaghan"
    """SPH only: "monaghan" — p_i/ρ_i² + p_j/ρ_j², which carries the full pressure gradient, so
    water at rest settles at p = ρ0·g·d — or "muller" — Müller 2003's (p_i + p_j)/(2ρ_j), which
    carries half of it in the bulk and settles twice as compressed (p = 2ρ0·g·d)."""
    sph_velocity_iterations: int = bounded(0, Range(0, 10, "dimensionless", integer=True))
    """SPH only: the most Jacobi steps per substep of the projection that removes the compression
    rate from the new velocity before it moves the particles (``liquidplay.fluid.divergence``,
    ``pipeline.sph_compression``); 0 (the default) disables it. [0, 10]. Weakly compressible
    water stores a squeeze's kinetic energy in its equation of state and returns it (a disc
    squeezed in zero gravity rebounds with 0.86 of its energy at the defaults); with 10 steps and
    ``viscosity=200`` the projection dissipates it (0.002 comes back) and kinetic energy never
    rises in free flight, the slosh keeps 0.75 per period instead of 0.73 and the jet 0.90 of
    √(2gh) instead of 0.89; but by a V floor's joints still water then moves at 3× the water
    around (7.0 against 2.3 px/s; the defaults 8.3 against 7.3) and the side-wall pressure of a
    tank 45 deep reads 1.07 ρ0·g (``benchmarks/RESULTS.md``). Off by default for its
    cost: SPH's frame at 10,000 particles takes 1.5–1.8× as long with numba, and the numpy
    backend's frame goes from 2.8× numba's to 3.6–4× (over the 3× bound), and for strong
    colour-field tension (``surface_tension``), which rounds a blob later with it. Calm water runs
    one step (``sph_velocity_tolerance``)."""
    sph_velocity_tolerance: float = bounded(2e-4, Range(0, 0.01, "dimensionless"))
    """SPH only: after the first step, the projection stops once the compression its particles'
    velocities would cause over the substep, mean max(Dρ_i/Dt, 0)·Δt/ρ0, is at most this,
    dimensionless; 0 always runs ``sph_velocity_iterations``. [0, 0.01]. At 2·10⁻⁴ a squeeze
    takes the cap in its first four substeps and one step after, the bench's 10k dam break 1.2
    a substep on average (the first 45 frames: 81 % one step, 18 % two)."""
    surface_tension: float = bounded(0.0, Range(0, 50000, "mass·px/s²"))
    """SPH only: Müller colour-field surface tension σ, mass·unit/s². 0 disables. [0, 50000]
    (at the default spacing, ~5,000 visibly rounds a free blob within a second, with
    ``sph_velocity_iterations`` at 0: with the projection on, a square blob's inside keeps its
    lattice for about a second and rounds later, and at 20,000 its fastest particles speed up to
    ~60 px/s over 4 s; without it the blob is not steady above ~15,000 either —
    ``benchmarks/RESULTS.md``)."""
    courant: float = bounded(0.4, Range(0.1, 0.5, "dimensionless"))
    """SPH and DFSPH: CFL number λ in dt ≤ λ h / (c + v_max) (DFSPH: c = 0, its pressure solves
    need no sound speed). [0.1, 0.5]."""
    max_sph_substeps: int = bounded(200, Range(1, 10000, "dimensionless", integer=True))
    """SPH and DFSPH: cap on substeps per ``step`` call (a bound on the frame cost). [1, 10000]."""
    dfsph_density_error: float = bounded(0.001, Range(1e-5, 0.05, "dimensionless"))
    """DFSPH only: the constant-density solve iterates until the mean predicted compression
    max(ρ*/ρ0 − 1, 0) over the compressed particles is below this, dimensionless (over them
    only, so that water at rest elsewhere does not dilute it). [1e-05, 0.05]."""
    dfsph_divergence_error: float = bounded(0.001, Range(1e-5, 0.1, "dimensionless"))
    """DFSPH only: the divergence-free solve iterates until the mean compression rate
    |Dρ/Dt|·Δt/ρ0 per substep over the particles it constrains is below this, dimensionless.
    [1e-05, 0.1]."""
    dfsph_max_iterations: int = bounded(50, Range(1, 1000, "dimensionless", integer=True))
    """DFSPH only: cap on the conjugate-gradient iterations of each of its two solves per
    substep (a bound on the frame cost). [1, 1000]."""
    dfsph_viscosity: float = bounded(50.0, Range(0, 5000, "mass/(px·s)"))
    """DFSPH only: dynamic viscosity μ of Cleary's central form, mass/(unit·s). [0, 5000]. It
    damps the particle-scale jitter the solves leave (still water by the pool's joints,
    ``benchmarks/fluid_targets.py --only corners``: 95th-percentile speed 24 / 31 px/s at 0,
    16 / 19 at 50, 15 / 18 at 100); the slosh mode it barely touches (ν k² ≈ 0.01/s). At 100 a
    2 ρ0 box comes to rest on two rows of water and stays there (2.0 spacings over 3–12 s); at
    50 it sinks to one (0.99), and the slosh keeps 0.82 per period instead of 0.78."""
    dfsph_wall_viscosity: float = bounded(0.0, Range(0, 5000, "mass/(px·s)"))
    """DFSPH only: viscosity μ_w between the water and the walls and bounds, mass/(unit·s),
    Cleary's form against the walls' rows at rest (``dfsph.WallClip.drag``). [0, 5000]. 0 (the
    default): the walls are free-slip (Coulomb friction apart); equal to ``dfsph_viscosity``:
    no-slip to the water's own viscosity (a slab sliding on the floor loses the momentum of
    Stokes' first problem). At the water's 50 the dam break's front keeps within −8 to +12 % of
    Martin & Moyce from T = 2 on (free-slip +7 to +15 %), but not its first points (+13 and
    +16 % at T = 0.83 and 1.22; ``benchmarks/RESULTS.md``)."""
    friction: float = bounded(1.0, Range(0, 2, "dimensionless"))
    """Multiplies each wall shape's ``friction`` (pymunk convention: contact friction is the
    product; a pymunk shape's own default is 0). Coulomb μ, dimensionless. [0, 2]."""
    bounds_friction: float = bounded(0.0, Range(0, 2, "dimensionless"))
    """Coulomb friction μ of the world bounds, dimensionless. [0, 2]. 0 by default, like a pymunk
    shape's: water slips along a wall at this scale (with μ = 1 on the floor a dam-break front
    runs 30 % short of Martin & Moyce's by T = 9)."""
    restitution: float = bounded(0.0, Range(0, 1, "dimensionless"))
    """Normal bounce of particles off walls, dimensionless. [0, 1]."""
    max_speed: float = bounded(0.0, Range(0, 1e6, "px/s"))
    """Speed cap (units/s); 0 picks the largest safe value, half a kernel radius per substep. [0, 1000000]."""
    kinds: tuple[FluidKind, ...] = (FluidKind(),)
    """The fluid kinds; a particle's ``kind`` indexes this tuple."""
    max_particles: int = bounded(200_000, Range(1, 10_000_000, "particles", integer=True))
    """Hard cap on the particle count; adding past it raises ``ValueError``. [1, 1e7]."""
    seed: int = bounded(0, SEED)
    """Seed for spout jitter, the only randomness in the fluid. [0, 9223372036854775807]."""
    bounds: tuple[float, float, float, float] = (0.0, 0.0, 800.0, 600.0)
    """(x0, y0, x1, y1) in Space units: the box the particles may occupy (a wall on all four
    sides); larger than one ``spacing`` each way."""
    backend: str = "auto"
    """Pair loops: "numpy" (reference), "numba" (compiled, the ``fast`` extra) or "auto"."""
    filter: pymunk.ShapeFilter = pymunk.ShapeFilter()
    """The fluid's collision filter: a shape touches the particles iff pymunk's rule says the two
    filters collide (same non-zero group: never; else categories against masks both ways)."""

    def __post_init__(self) -> None:
        # Every number must be finite before any range test: NaN compares False both ways, and an
        # infinite or NaN parameter only shows up steps later, deep in the pair search.
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, (int, float)) and not isinstance(value, bool) and not math.isfinite(value):
                raise ValueError(f"FluidDef.{f.name}: must be a finite number, got {value!r}")
        check_ranges(self, optional=("smoothing_ratio",))
        checks = [
            ("solver", self.solver in ("pbf", "sph", "dfsph")),
            ("pbf_kernel", self.pbf_kernel in ("poly6", "spiky", "wendland")),
            ("kinds", len(self.kinds) >= 1 and all(isinstance(k, FluidKind) for k in self.kinds)),
            ("backend", self.backend in ("auto", "numpy", "numba")),
            ("pressure_form", self.pressure_form in ("muller", "monaghan")),
            ("viscosity_form", self.viscosity_form in ("central", "muller")),
            ("filter", isinstance(self.filter, pymunk.ShapeFilter)),
            ("walls_each_iteration", isinstance(self.walls_each_iteration, bool)),
            ("wall_density", isinstance(self.wall_density, bool)),
        ]
        for name, ok in checks:
            if not ok:
                raise ValueError(f"FluidDef.{name}: invalid value {getattr(self, name)!r}")
        if self.min_iterations > self.iterations:
            raise ValueError(f"FluidDef.min_iterations {self.min_iterations} must be at most iterations "
                             f"({self.iterations})")
        grains = [k.name for k in self.kinds if k.grain_friction > 0]
        if grains and self.solver != "pbf":
            raise ValueError(f"FluidDef.kinds: {', '.join(grains)} set grain_friction (granular kinds), which "
                             f"only the pbf solver has; solver={self.solver!r} cannot make grains")
        if self.solver == "dfsph" and any(k.density != 1.0 for k in self.kinds):
            # Its implicit solves assume one particle mass (their diagonal would change).
            raise ValueError("FluidDef.solver 'dfsph' takes kinds of density 1 only; "
                             "use 'pbf' or 'sph' for kinds of other density")
        x0, y0, x1, y1 = bounds = tuple(float(v) for v in self.bounds)
        if not (all(math.isfinite(v) for v in bounds) and x1 - x0 > self.spacing and y1 - y0 > self.spacing):
            raise ValueError(f"FluidDef.bounds {self.bounds!r} must be (x0, y0, x1, y1), larger than one "
                             "particle spacing each way")
        object.__setattr__(self, "bounds", bounds)

    @property
    def support_ratio(self) -> float:
        """h / spacing, dimensionless: ``smoothing_ratio``, or when it is None the solver's own,
        2.3 for PBF on Wendland's kernel and 2 otherwise."""
        if self.smoothing_ratio is not None:
            return self.smoothing_ratio
        return 2.3 if self.solver == "pbf" and self.pbf_kernel == "wendland" else 2.0

    @property
    def h(self) -> float:
        """Kernel support radius (Space units)."""
        return self.spacing * self.support_ratio

    @classmethod
    def fast(cls, **fields) -> "FluidDef":
        """PBF at 0.63× the default frame: poly6 over 2 spacings with XSPH 0.05, no walls'
        density and 4 iterations (``FAST``); ``fields`` set any other field or override these. The price
        (``benchmarks/RESULTS.md``, "PBF's defaults"): a slosh keeps 0.65–0.71 of its amplitude
        per period (0.83), a jet 0.87 √(2gh), water 90 particles deep settles 1.4–1.8 % mean
        / 6.8–15 % max compressed and a heavy body rests on a film a spacing thick; its dam-break
        front runs closer to Martin & Moyce's (7.7 % against 16 %)."""
        return cls(**{**FAST, **fields})


def excluded(exclude, pts: np.ndarray) -> np.ndarray:
    """The (n,) bool mask ``exclude(pts)`` returns for a fill's points ``pts`` (n, 2); ValueError
    naming ``exclude`` unless it is one truth value per point."""
    mask = np.asarray(exclude(pts))
    if mask.shape != (len(pts),):
        raise ValueError(f"exclude must return one bool per point ({len(pts)}), got shape {mask.shape}")
    return mask.astype(bool)


def _particle_array(name: str) -> property:
    """A read-write property for ``self.particles.<name>``."""

    def get(self):
        return getattr(self.particles, name)

    def put(self, value):
        setattr(self.particles, name, value)

    return property(get, put, doc=f"``self.particles.{name}``.")


class Fluid:
    """A particle fluid living beside ``space``; the Space stays the user's.

    The definition holds the whole setup, ``bounds`` included; the ``bounds`` argument is a
    shorthand that replaces the definition's (``fluid.definition`` then holds it). Gravity is
    read from ``space.gravity`` at every step. The fluid adds nothing to the Space.
    """

    def __init__(self, space: pymunk.Space, definition: FluidDef | None = None,
                 bounds: tuple[float, float, float, float] | None = None) -> None:
        self.space = space
        d = definition or FluidDef()
        if bounds is not None:
            d = dataclasses.replace(d, bounds=bounds)
        self.definition = d
        self.bounds = d.bounds
        self.h = d.h
        self.radius = 0.5 * d.spacing
        self.wall_radius = self.radius - (WALL_INSET * d.spacing if d.wall_density and d.solver == "pbf" else 0.0)
        """How close a particle's centre may come to a static wall or a bound (units): the radius,
        less ``wall_list.WALL_INSET`` spacings when PBF's walls carry density (``wall_density``:
        a projection at the radius pinned the floor row to the rest lattice and damped the
        slosh). Bodies keep the radius."""
        lattice_w, self._grad_ref = pbf.rest_lattice_sums(d.spacing, self.h)
        self._kernel = pbf_kernel(d.pbf_kernel, d.spacing, self.h)
        """PBF's density kernel (``FluidDef.pbf_kernel``, ``kernels.PbfKernel``)."""
        self._curl_scale = curl_scale(d.spacing, self.h)
        """The vorticity's lattice factor (``vorticity.curl_scale``, ``FluidDef.vorticity``)."""
        # Mass calibrated so that particles on the rest lattice are exactly at rest density.
        self.mass = d.rest_density / lattice_w
        self._sph_mass = sph.rest_mass(d.spacing, self.h, d.rest_density)
        """The particle mass of SPH's own pair sums (its cubic-spline density and pressure force)."""
        # Wall particles feel no gravity (they are pinned anyway; this keeps the prediction still).
        self._gravity_scale = np.array([0.0 if k.wall else k.gravity_scale for k in d.kinds], dtype=float)
        # Mass ratios m_i/m0 by kind; None while every kind has m0 (the equal-mass passes, unchanged).
        ratios = np.array([k.density for k in d.kinds], dtype=float)
        self._density_ratio = ratios if np.any(ratios != 1.0) else None
        self._bound_rows = None
        self._weighted = False
        """Whether a particle of a kind of other density exists this step (``_begin_step``)."""
        if self._density_ratio is not None:
            # The bounds carry pressure for PBF's buoyancy (``pbf.bound_rows``).
            self._bound_rows = (self.bounds, pbf.bound_rows(d.spacing, self.h, kernel=self._kernel))
        self._wall_tables = wall_tables(d.spacing, self.h, self._kernel) if d.wall_density else None
        self._wall_cover = None
        """(walls, ``wall_list.bound_cover``) of the walls' density (``pipeline.list_walls``)."""
        self._rng = np.random.default_rng(d.seed)
        self.particles = Particles(ParticleExtras(d.kinds, d.spacing, self.h))
        """The particle arrays every pass reads and writes (``liquidplay.fluid.particles``)."""
        self._viscosity = KindViscosity(d.kinds, d.spacing, self.h)
        self._tension = KindTension(d.kinds, self.h, self.mass, d.rest_density)
        self._grains = KindGrains(d.kinds)
        self._placed: list[np.ndarray] = []  # ids put down since the last step (``pipeline.settle_placed``)
        self._settling = False  # a settling of overlapping placements under way (``pipeline.settle_placed``)
        self._walls: Colliders | None = None
        self._split = None
        self._split_key: list = []  # the Space's shapes the cached split was made from
        self._split_class: tuple | None = None  # ({id: class} per shape, the shapes)
        self._walls_source = None
        self._walls_key: tuple = ()
        self.spouts: list[Spout] = []
        self.drains: list[Drain] = []
        self.time = 0.0
        self.frame = 0
        self.last_substeps = 0
        self.last_iterations: list[int] = []
        """PBF: the constraint iterations each substep of the last step ran (``iterations``, or
        fewer with ``density_tolerance``)."""
        self.emitted = np.zeros(len(d.kinds), dtype=np.int64)
        self.drained = np.zeros(len(d.kinds), dtype=np.int64)
        self.removed = np.zeros(len(d.kinds), dtype=np.int64)
        self.expired = np.zeros(len(d.kinds), dtype=np.int64)
        """Particles removed at the end of their lifetime, by kind."""
        self._no_owner_cache: np.ndarray | None = None
        # PBF counts the bodies' rows in its density (``body_rows``); the SPH solvers do not.
        self._body_rows = BodyRows(d.spacing, self.h, self._kernel) if d.solver == "pbf" else None
        self._coupling = BodyCoupling(self.radius + 0.5 * self.h, self.mass, self._body_rows)
        self._dfsph: dfsph.DFSPHSolver | None = None
        """DFSPH's passes and warm-start stiffness (built at its first substep)."""
        self.use_backend(d.backend)
        self._no_vector = np.zeros(0, dtype=complex)
        self._no_scalar = np.zeros(0)
        self._no_index = np.zeros(0, dtype=np.intp)
        self._n_walls = 0
        self._sensors: list[pymunk.Shape] = []
        self._wall_impulse = np.zeros(0, dtype=complex)
        self._contacts = FluidContacts((), np.zeros((0, len(d.kinds)), np.int64), np.zeros((0, 2)),
                                       self._touching)
        self._contacts_key: tuple | None = None  # (wall, body, sensor shape lists) of _contacts
        self._query_index: QueryIndex | None = None

    # -- the particle arrays (``self.particles``) by the short names the passes use -----------
    _z = _particle_array("z")
    _v = _particle_array("v")
    _kind = _particle_array("kind")
    _ids = _particle_array("ids")
    _rho = _particle_array("rho")
    _touching = _particle_array("touching")
    wall_contacts = _particle_array("wall_contacts")
    """(n,) bool: whether a wall, body or bound pushed each particle in the last substep."""

    @property
    def _extras(self):
        return self.particles.extras

    # -- read-only views ------------------------------------------------------------------
    _frozen = staticmethod(read_only)

    @property
    def count(self) -> int:
        """Number of particles."""
        return len(self._z)

    @property
    def positions(self) -> np.ndarray:
        """(n, 2) float64 positions (Space units), read-only view."""
        return self._frozen(self._z.view(np.float64).reshape(-1, 2))

    @property
    def velocities(self) -> np.ndarray:
        """(n, 2) float64 velocities (Space units/s), read-only view."""
        return self._frozen(self._v.view(np.float64).reshape(-1, 2))

    @property
    def kinds(self) -> np.ndarray:
        """(n,) int16 kind index into ``definition.kinds``, read-only view."""
        return self._frozen(self._kind)

    @property
    def ids(self) -> np.ndarray:
        """(n,) int64 stable particle ids (unique over the fluid's life), read-only view."""
        return self._frozen(self._ids)

    @property
    def densities(self) -> np.ndarray:
        """(n,) densities from the last solver pass (mass/unit²), read-only view. A kind of
        relative ``density`` r rests at r·ρ0 (ρ_i = m_i δ_i, δ the number density)."""
        if self._density_ratio is None:
            return self._frozen(self._rho)
        return self._frozen(self._rho * self._density_ratio.take(self._kind))

    @property
    def masses(self) -> np.ndarray:
        """(n,) each particle's mass (mass units): m0 · its kind's ``density``."""
        ratio = self._mass_ratios()
        return np.full(self.count, self.mass) if ratio is None else self.mass * ratio

    def _mass_ratios(self) -> np.ndarray | None:
        """(n,) m_i/m0 in the current particle order, or None when every kind has m0."""
        if self._density_ratio is None:
            return None
        return self._density_ratio.take(self._kind)

    def _step_ratios(self) -> np.ndarray | None:
        """``_mass_ratios`` for the passes: None unless a particle of other density exists this
        step, so a fluid that only declares such a kind runs the equal-mass passes, bit for bit."""
        return self._density_ratio.take(self._kind) if self._weighted else None

    def _inverse_masses(self) -> np.ndarray | None:
        """(n,) m0/m_i (the mass-weighted corrections' w) for the passes, or None (``_step_ratios``)."""
        return 1.0 / self._density_ratio.take(self._kind) if self._weighted else None

    @property
    def touching(self) -> np.ndarray:
        """(n,) intp index into ``contacts.shapes`` of the shape each particle touched in the last
        step (−1 none), reordered with the particles; read-only view."""
        return self._frozen(self._touching)

    @property
    def contacts(self) -> FluidContacts:
        """Contacts of the last step: shapes, counts per kind, impulses, per-particle touching."""
        c = self._contacts
        if len(c.touching) != self.count or c.touching.base is not self._touching:
            c = FluidContacts(c.shapes, c.counts, c.impulses, self.touching, c._rows)
        return c

    def use_backend(self, name: str) -> None:
        """Run every pass from now on with backend ``name`` ("numpy", "numba" or "auto"): the
        solver's pair loops, the wall and body collision loops and the contact loops alike. The
        particle state is kept, so one state can be stepped by either backend (tests compare them).
        """
        self.backend = get_backend(name)
        self._coupling.backend = self.backend
        self._walls = None  # rebuilt at the next step, with the new backend's collision loop

    def kind_index(self, name: str) -> int:
        """Index of the fluid kind called ``name``."""
        for k, kind in enumerate(self.definition.kinds):
            if kind.name == name:
                return k
        raise KeyError(f"no fluid kind {name!r}; kinds are {[k.name for k in self.definition.kinds]}")

    # -- adding and removing ---------------------------------------------------------------
    def add_particles(self, positions, velocities=None, kind: int | str = 0) -> np.ndarray:
        """Append particles; returns their ids. ``positions`` (n, 2) in Space units (n may be 0;
        one (x, y) is one particle; a point outside the bounds is moved onto them, a particle
        radius in), ``velocities`` one (vx, vy) or one per particle (Space units/s), ``kind`` an
        index into ``FluidDef.kinds`` or a kind's name."""
        try:
            pts = np.asarray(positions, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"add_particles: positions must be numbers (n, 2), got {positions!r:.80}") from None
        if pts.ndim > 2 or (pts.ndim == 2 and pts.shape[1] != 2) or (pts.ndim < 2 and pts.size not in (0, 2)):
            raise ValueError(f"add_particles: positions must have shape (n, 2), got shape {pts.shape}")
        pts = pts.reshape(-1, 2)
        n = len(pts)
        if not np.all(np.isfinite(pts)):
            raise ValueError("add_particles: particle positions must be finite")
        kind = self._kind_arg(kind, "add_particles")
        if self.count + n > self.definition.max_particles:
            raise ValueError(
                f"adding {n} particles would exceed max_particles={self.definition.max_particles}"
            )
        try:
            vel = np.zeros((n, 2)) if velocities is None else np.broadcast_to(
                np.asarray(velocities, dtype=float), (n, 2))
        except (TypeError, ValueError):
            raise ValueError(f"velocities must be one (vx, vy) or one per particle ({n}), "
                             f"got shape {np.shape(velocities)}") from None
        if not np.all(np.isfinite(vel)):
            raise ValueError("particle velocities must be finite")
        z = pts[:, 0] + 1j * pts[:, 1]
        x0, y0, x1, y1 = self.bounds
        r = self.radius
        z = np.clip(z.real, x0 + r, x1 - r) + 1j * np.clip(z.imag, y0 + r, y1 - r)
        self._viscosity.note_kind(int(kind))
        self._tension.note_kind(int(kind))
        self._grains.note_kind(int(kind))
        ids = self.particles.append(z, vel[:, 0] + 1j * vel[:, 1], int(kind), self.definition.rest_density,
                                    self.time)
        self._placed.append(ids)
        return ids

    def _kind_arg(self, kind, what: str) -> int:
        """``kind`` as an index into ``definition.kinds``: an integer in range or a kind's name.
        ValueError naming ``what`` otherwise (a float or a bool is refused, not truncated)."""
        kinds = self.definition.kinds
        if isinstance(kind, str):
            for k, spec in enumerate(kinds):
                if spec.name == kind:
                    return k
            raise ValueError(f"{what}: no fluid kind named {kind!r}; kinds are {[k.name for k in kinds]}")
        if isinstance(kind, (bool, np.bool_)) or not isinstance(kind, (int, np.integer)) \
                or not 0 <= kind < len(kinds):
            raise ValueError(f"{what}: kind must be an integer in [0, {len(kinds) - 1}] or a kind's name "
                             f"{[k.name for k in kinds]}, got {kind!r}")
        return int(kind)

    def _rows(self, indices, what: str) -> np.ndarray:
        """``indices`` as (k,) intp rows of the current particle order: integers in
        [0, count) or a boolean mask with one entry per particle. Negative indices are refused
        rather than counted from the end: rows are re-sorted at every step, so "the last
        particle" names no particle in particular. ValueError naming ``what`` otherwise."""
        a = np.asarray(indices)
        n = self.count
        if a.dtype == bool:
            if a.shape != (n,):
                raise ValueError(f"{what}: a boolean mask needs one entry per particle ({n}), got shape {a.shape}")
            return np.flatnonzero(a)
        if a.size == 0:
            return np.zeros(0, dtype=np.intp)
        if not np.issubdtype(a.dtype, np.integer):
            raise ValueError(f"{what}: indices must be integer rows or a boolean mask, got {a.dtype} values")
        a = a.reshape(-1)
        bad = a[(a < 0) | (a >= n)]
        if len(bad):
            raise ValueError(f"{what}: index {int(bad[0])} out of range [0, {n - 1}] ({n} particles)")
        return a.astype(np.intp, copy=False)

    def _lattice(self, x0, y0, x1, y1, what: str) -> np.ndarray:
        """Rest-lattice points of the box inside the bounds (clipped first: a box far larger than
        the world costs nothing), refused before allocating when they alone would pass
        max_particles. (Whether the points a fill keeps fit beside the particles already there is
        ``add_particles``' check, after the fill has skipped walls and water.)"""
        for value in (x0, y0, x1, y1):
            if not math.isfinite(value):
                raise ValueError(f"{what}: coordinates must be finite, got {(x0, y0, x1, y1)!r}")
        s = self.definition.spacing
        bx0, by0, bx1, by1 = self.bounds
        # Whole spacings only, so the points inside the bounds stay where they were.
        x0 += max(0, math.floor((bx0 - x0) / s)) * s
        y0 += max(0, math.floor((by0 - y0) / s)) * s
        x1, y1 = min(x1, bx1 + s), min(y1, by1 + s)
        nx = max(0, math.ceil((x1 - 0.75 * s - x0) / s))
        ny = max(0, math.ceil((y1 - 0.75 * s - y0) / s))
        if nx * ny > self.definition.max_particles:
            raise ValueError(f"{what}: {nx * ny} lattice points would exceed max_particles="
                             f"{self.definition.max_particles}")
        xs = np.arange(x0 + 0.5 * s, x1 - 0.25 * s, s)
        ys = np.arange(y0 + 0.5 * s, y1 - 0.25 * s, s)
        # Points outside the bounds would be clamped onto the edge, on top of the first row in.
        xs = xs[(xs >= bx0) & (xs <= bx1)]
        ys = ys[(ys >= by0) & (ys <= by1)]
        gx, gy = np.meshgrid(xs, ys)
        return np.stack((gx.ravel(), gy.ravel()), axis=1)

    def _outside_walls(self, pts: np.ndarray) -> np.ndarray:
        """Rows of ``pts`` not within reach of any wall or body (fills never start inside one)."""
        wall_shapes, moving, _ = self._split_shapes()
        walls = self._current_walls(wall_shapes)
        if len(pts) == 0:
            return pts
        z = pts[:, 0] + 1j * pts[:, 1]
        moved = z.copy()
        for colliders in (walls, Colliders.from_shapes(moving, margin=self.radius)):
            if colliders.count:
                colliders.project(moved, z.copy(), self.radius * 0.999, passes=1)
        return pts[np.abs(moved - z) < 1e-9]

    MERGE_REACH = 0.85
    """A fill skips the lattice points closer than this many spacings to a particle already
    there, dimensionless: more than the farthest any point inside a rest lattice lies from its
    nearest particle (1/√2), so a fill over water adds nothing inside it; and far enough that a
    fill's first row does not overlap a settled surface's top row: a row 0.75–0.85 spacings over
    it is pushed out at ~900 px/s in its first frame (Wendland's kernel without XSPH), where the
    fall's own speed is 360 px/s."""

    def _outside_water(self, pts: np.ndarray) -> np.ndarray:
        """Rows of ``pts`` not within ``MERGE_REACH`` spacings of a particle already in the fluid:
        a fill merges into water already there instead of packing it twice over. (Doubled water
        cannot stay: the step pushes it apart at once, and the same box added twice over,
        unmerged, throws the water at ~5,000 px/s to the top of its tank.)"""
        if len(pts) == 0 or self.count == 0:
            return pts
        existing = self.positions
        i, j = find_pairs(np.concatenate((existing, pts)), self.MERGE_REACH * self.definition.spacing)
        n = len(existing)
        crossing = (i < n) & (j >= n)
        keep = np.ones(len(pts), dtype=bool)
        keep[j[crossing] - n] = False
        return pts[keep]

    def _fill(self, pts: np.ndarray, kind: int, velocity, exclude) -> np.ndarray:
        if exclude is not None and len(pts):
            pts = pts[~excluded(exclude, pts)]
        return self.add_particles(self._outside_water(self._outside_walls(pts)), velocity, kind)

    def add_box(self, box, kind: int | str = 0, velocity=(0.0, 0.0), exclude=None) -> np.ndarray:
        """Fill the box (x0, y0, x1, y1) at rest spacing, skipping points inside walls and
        bodies and where water already is (``MERGE_REACH``); returns the new ids. ``exclude(points (n, 2)) -> bool (n,)`` drops more points
        (a terrain's ``solid_at``: cells deep inside a solid are far from its outline)."""
        x0, y0, x1, y1 = corners_of(box, "add_box")
        kind = self._kind_arg(kind, "add_box")
        pts = self._lattice(x0, y0, x1, y1, "add_box")
        return self._fill(pts, kind, velocity, exclude)

    def add_circle(self, center, radius: float, kind: int | str = 0, velocity=(0.0, 0.0),
                   exclude=None) -> np.ndarray:
        """Fill a disc at rest spacing, skipping points inside walls and bodies, where water
        already is, and those ``exclude`` marks, as in ``add_box``; returns the new ids."""
        try:
            cx, cy = (float(c) for c in center)
        except (TypeError, ValueError):
            raise ValueError(f"add_circle: center must be two numbers (x, y), got {center!r}") from None
        try:
            radius = float(radius)
        except (TypeError, ValueError):
            radius = math.nan
        if not (math.isfinite(radius) and radius >= 0):
            raise ValueError(f"add_circle: radius must be a finite number >= 0, got {radius!r}")
        kind = self._kind_arg(kind, "add_circle")
        pts = self._lattice(cx - radius, cy - radius, cx + radius, cy + radius, "add_circle")
        pts = pts[np.hypot(pts[:, 0] - cx, pts[:, 1] - cy) <= radius]
        return self._fill(pts, kind, velocity, exclude)

    def remove(self, indices) -> int:
        """Remove particles by current row (integers in [0, count), or a boolean mask with one
        entry per particle; ``_rows``); returns how many were removed (a row given twice counts
        once). Rows are valid until the next ``step``; to remove by id use
        ``np.isin(fluid.ids, ids)`` as the mask."""
        return self.particles.remove(self._rows(indices, "remove"))

    def remove_in_shape(self, shape: pymunk.Shape) -> int:
        """Remove the particles whose disc touches ``shape`` (a Circle, Segment or Poly, where its
        body now is; ``query_shape``'s rule) and return how many were removed: LiquidFun's
        ``DestroyParticlesInShape``. Call it when a body is placed into water. The step pushes
        water out of a body within one substep, and water that overlaps a body when it appears
        has nowhere to go in that time: pushed out at once it packs against the body at several
        times its rest density, and the density solve spreads it at up to a spacing a substep.
        A 40 px box of half the water's density placed half into a still pool splashes the water
        round it at ~1,400 px/s and is thrown out of the pool; with the water it covers removed
        first (28 particles) the water moves at under 200 px/s and the box floats half
        submerged, as Archimedes has it."""
        ids = self.query_shape(shape)
        if len(ids) == 0:
            return 0
        return self.remove(np.flatnonzero(np.isin(self.ids, ids)))

    def set_kinds(self, indices, kind: int | str) -> None:
        """Change the kind of the particles at ``indices`` (rows or a mask, as ``remove``) to
        ``kind`` (an index or a kind's name; reactions: water → poison, …)."""
        kind = self._kind_arg(kind, "set_kinds")
        idx = self._rows(indices, "set_kinds")
        self._extras.kind_changed(idx[self._kind[idx] != kind], int(kind), self._kind, self.time, self._z)
        self._viscosity.note_kind(int(kind))
        self._tension.note_kind(int(kind))
        self._grains.note_kind(int(kind))
        self._kind[idx] = kind

    def set_positions(self, indices, positions) -> None:
        """Move the particles at ``indices`` (rows or a mask, as ``remove``) to ``positions``
        (k, 2) px (rules, terrain push-out).

        Velocities are kept; the next step starts its walls test from the new positions. A
        position outside the bounds is moved onto them, a particle radius in, as ``add_particles``
        does: the particles are always inside the bounds.
        """
        idx = self._rows(indices, "set_positions")
        try:
            pts = np.asarray(positions, dtype=float).reshape(-1, 2)
        except (TypeError, ValueError):
            pts = None
        if pts is None or len(idx) != len(pts) or not np.all(np.isfinite(pts)):
            raise ValueError(f"set_positions needs one finite (x, y) per index ({len(idx)}), "
                             f"got {np.shape(positions)}")
        x0, y0, x1, y1 = self.bounds
        r = self.radius
        self._z[idx] = np.clip(pts[:, 0], x0 + r, x1 - r) + 1j * np.clip(pts[:, 1], y0 + r, y1 - r)
        anchor = self._extras.anchor
        if anchor is not None:
            held = ~np.isnan(anchor.real.take(idx))
            anchor[idx[held]] = self._z.take(idx[held])  # a wall particle moved is held there
        self._query_index = None
        self._placed.append(self._ids.take(idx))

    def add_velocity(self, dv) -> None:
        """Add ``dv`` (n, 2) units/s to every particle's velocity (fields, explosions, …)."""
        d = np.asarray(dv, dtype=float).reshape(-1, 2)
        if len(d) != self.count:
            raise ValueError(f"dv has {len(d)} rows for {self.count} particles")
        if not np.all(np.isfinite(d)):
            raise ValueError("add_velocity: dv must be finite")
        self._v += d[:, 0] + 1j * d[:, 1]

    def add_spout(self, spout: SpoutDef) -> Spout:
        """Attach a spout that emits particles during ``step``; returns its live state.
        ValueError for a spout whose ``kind`` this fluid does not have."""
        if not isinstance(spout, SpoutDef):
            raise ValueError(f"add_spout: expected a SpoutDef, got {spout!r}")
        self._kind_arg(spout.kind, "add_spout: SpoutDef.kind")
        s = Spout(spout)
        self.spouts.append(s)
        return s

    def add_drain(self, box) -> Drain:
        """A region (x0, y0, x1, y1) that removes the particles entering it, counted by kind
        (corners in either order); ValueError unless four finite numbers."""
        try:
            corners = tuple(float(b) for b in box)
        except (TypeError, ValueError):
            corners = ()
        if len(corners) != 4 or not all(math.isfinite(c) for c in corners):
            raise ValueError(f"add_drain: box must be four finite numbers (x0, y0, x1, y1), got {box!r}")
        d = Drain(corners, len(self.definition.kinds))
        self.drains.append(d)
        return d

    # -- walls -------------------------------------------------------------------------------
    def _max_travel(self, dt_sub: float) -> float:
        d = self.definition
        travel = 0.5 * self.h
        if d.max_speed > 0:
            travel = min(travel, d.max_speed * dt_sub)
        return travel

    def _split_shapes(self) -> tuple[list, list, list]:
        """The Space's shapes the fluid sees: (static walls, shapes of moving bodies, sensors).

        Cached on the Space's shapes in their order: re-sorting ~200 shapes by type and filter
        every frame cost ~0.4 ms. Two lists of shapes compare equal only when they hold the same
        objects in the same order (a shape equals only itself), which costs a third of building
        the tuple of their ids. After changing a shape's filter, sensor flag or body type, call
        ``walls_changed``.
        """
        shapes = list(self.space.shapes)
        if self._split is not None and shapes == self._split_key:
            return self._split
        self._split = self._split_uncached(shapes)
        self._split_key = shapes
        return self._split

    def _split_uncached(self, shapes: list) -> tuple[list, list, list]:
        # Each shape's class (wall 0, moving 1, sensor 2, ignored 3) is kept by identity with the
        # shape list it was found for: a terrain change swaps a few dozen of ~200 shapes, and
        # reading a shape's filter, sensor flag and body type from pymunk costs ~5 us. One pass
        # of dict lookups costs less than the array calls of an identity index at this size.
        known = self._split_class[0] if self._split_class is not None else {}
        classes: dict[int, int] = {}
        split: tuple[list, list, list, list] = ([], [], [], [])
        f = self.definition.filter
        static = pymunk.Body.STATIC
        for s in shapes:
            k = known.get(id(s))
            if k is None:
                body = s.body
                if body is None or not filters_collide(f, s.filter):
                    k = 3
                elif s.sensor:
                    k = 2
                else:
                    k = 0 if body.body_type == static else 1
            classes[id(s)] = k
            split[k].append(s)
        # The list holds the shapes, so no id in ``classes`` can be reused while it is kept.
        self._split_class = (classes, shapes)
        return split[0], split[1], split[2]

    def _wall_shapes(self) -> list[pymunk.Shape]:
        return self._split_shapes()[0]

    def _current_walls(self, shapes: list[pymunk.Shape] | None = None) -> Colliders:
        if shapes is None:
            shapes = self._wall_shapes()
        # The cached split hands back the very same list while the Space's shapes are unchanged;
        # a new list with the same shapes (another shape was added) keeps the colliders too.
        if self._walls is None or shapes is not self._walls_source:
            ids = tuple(map(id, shapes))
            if self._walls is None or ids != self._walls_key:
                # Static shapes do not move (see walls_changed), so the rows of the shapes the
                # current colliders hold are copied: a terrain change rebuilds only its chunks.
                previous = self._walls
                self._walls = Colliders.from_shapes(shapes, margin=self.radius + 0.5 * self.h, previous=previous)
                self._walls.backend = self.backend
                self._walls_friction = self._walls.per_shape(lambda s: s.friction, None if previous is None
                                                             else self._walls_friction)
                self._walls_key = ids
            self._walls_source = shapes
        return self._walls

    def walls_changed(self) -> None:
        """Force the wall colliders to be rebuilt at the next step (after moving static shapes
        or changing a shape's filter, sensor flag or body type)."""
        self._walls = None
        self._split = None
        self._split_class = None

    def _collide(self, z: np.ndarray, z_start: np.ndarray, walls: Colliders, bodies: Colliders | None = None,
                 dt_sub: float = 1.0, count_displacement: bool = True, index: CellIndex | None = None,
                 particles: np.ndarray | None = None):
        """Project ``z`` out of bodies, walls and bounds, in that order (static walls have the
        last word); returns per-particle contact normal, μ, wall velocity (complex, or None when
        no moving body was touched) and the touched shape's index in ``contacts.shapes`` (−1).
        ``index``: the particles' ``CellIndex`` if ``z`` is in cell order (finds body candidates
        without a pass over every particle). ``particles``: the indices of the particles ``z``
        holds when it is not all of them (their masses weigh the impulses).

        The impulse each contact gave its particle, m·Δz/dt, goes opposite to the body (and into
        the walls' contact report).
        """
        n = len(z)
        normal = np.zeros(n, dtype=complex)
        mu = np.zeros(n, dtype=float)
        owner = None  # allocated at the first shape contact: most collides in open water have none
        vw = None
        per_dt = self.mass / dt_sub if count_displacement else 0.0
        ratio = self._step_ratios()
        if ratio is not None and particles is not None:
            ratio = ratio.take(particles)  # ``z`` holds only these particles
        if bodies is not None:
            owner, vw = self._coupling.collide(bodies, z, z_start, self.radius, per_dt, normal, mu,
                                               self.definition.friction, self._n_walls, index, ratio)
        contacts = walls.project(z, z_start, self.wall_radius)
        x0, y0, x1, y1 = self.bounds
        r = self.wall_radius
        box = (x0 + r, y0 + r, x1 - r, y1 - r)
        d = self.definition
        loop = self.backend.kernel(settle_contacts_loop)
        if loop is None:
            owner = settle_contacts(z, normal, mu, owner, vw, contacts, self._walls_friction, d.friction,
                                    self._wall_impulse, per_dt, box, d.bounds_friction, ratio)
        else:
            if owner is None and len(contacts.particles):
                owner = np.full(n, -1, dtype=np.intp)
            loop(z, normal, mu, self._no_index if owner is None else owner, self._no_vector if vw is None else vw,
                 contacts.particles, contacts.collider, contacts.normal, contacts.displacement,
                 self._walls_friction, d.friction, self._wall_impulse, per_dt, *box, d.bounds_friction,
                 TOUCH_TOLERANCE, self._no_scalar if ratio is None else ratio)
        if owner is None:
            owner = self._no_owner(n)
        return normal, mu, vw, owner

    def _no_owner(self, n: int) -> np.ndarray:
        """A shared read-only (n,) array of −1: no particle touched a shape."""
        cached = self._no_owner_cache
        if cached is None or len(cached) != n:
            cached = np.full(n, -1, dtype=np.intp)
            cached.flags.writeable = False
            self._no_owner_cache = cached
        return cached

    # -- stepping ----------------------------------------------------------------------------
    def step(self, dt: float) -> None:
        """Advance the fluid by ``dt`` seconds, a positive finite number (keep dt fixed: a
        varying step adds energy); ValueError otherwise, with the fluid left as it was."""
        dt = time_step(dt)
        bodies = self._check_step()
        for spout in self.spouts:
            spout.emit(self, dt, self._rng)
        walls, sensors = self._begin_step()
        if self.count:
            self._substeps(dt, walls, bodies)
        self._placed, self._settling = [], False  # what a frame did not settle the solver takes as it is

        # Groups, colour mixing, lifetimes (liquidplay.fluid.behaviours): after the solver, before
        # the drains and the contact report, which then see only the living.
        self._extras.after_solve(self, dt)
        for drain in self.drains:
            drain.collect(self)
        self._report_contacts(walls, sensors)
        self.time += dt
        self.frame += 1

    def _report_contacts(self, walls: Colliders, sensors: list[pymunk.Shape]) -> None:
        """Build ``contacts`` from the last substep's solid contacts and a sensor pass."""
        nk = len(self.definition.kinds)
        cp = self._coupling
        n_solid = len(walls.shapes) + len(cp.shapes)
        touching = self._touching
        kind = self._kind.astype(np.intp)
        sel = np.flatnonzero(touching >= 0)
        counts = np.bincount(touching.take(sel) * nk + kind.take(sel), minlength=n_solid * nk)
        counts = counts[: n_solid * nk].reshape(n_solid, nk)
        impulses = np.concatenate((self._wall_impulse, cp.impulses))
        detector = None
        if sensors:
            detector = Colliders.from_shapes(sensors, margin=self.radius)
            detector.backend = self.backend
            ns = detector.count
            sensor_counts = np.zeros((ns, nk), dtype=np.int64)
            if ns and self.count:
                # Sensors detect without pushing: project a throwaway copy, keep only who touched.
                c = detector.project(self._z.copy(), self._z.copy(), self.radius, passes=1)
                sensor_counts = np.bincount(c.collider * nk + kind.take(c.particles),
                                            minlength=ns * nk)[: ns * nk].reshape(ns, nk)
                free = c.particles[touching.take(c.particles) < 0]
                free_c = c.collider[touching.take(c.particles) < 0]
                touching[free] = n_solid + free_c
            counts = np.concatenate((counts, sensor_counts))
            impulses = np.concatenate((impulses, np.zeros(ns, dtype=complex)))
        # (m, 2) float64 of the real and imaginary parts: the fresh complex array seen as pairs.
        imp = impulses.view(np.float64).reshape(-1, 2)
        counts = counts.astype(np.int64, copy=False)
        # The same walls, body shapes and sensors as last step give the same shapes tuple: share
        # it and its row index (a dict over hundreds of terrain segments costs ~50 us a frame).
        key = (walls.shapes, cp.shapes, sensors)
        last = self._contacts
        if self._contacts_key is not None and all(a is b for a, b in zip(key, self._contacts_key)):
            self._contacts = FluidContacts(last.shapes, counts, imp, self.touching, last._rows)
        else:
            shapes = list(walls.shapes) + list(cp.shapes) + (list(detector.shapes) if detector is not None else [])
            self._contacts = FluidContacts(tuple(shapes), counts, imp, self.touching)
            self._contacts_key = key

    def _sort(self) -> None:
        """Re-sort all particle arrays into cell order (fast gathers, valid pair search)."""
        self.particles.sort(self.h)

    def _keep(self, rows: np.ndarray) -> None:
        self.particles.keep(rows)

    def _gravity_vector(self) -> complex:
        """The Space's gravity (complex px/s²), checked finite."""
        g = complex(self.space.gravity.x, self.space.gravity.y)
        if not cmath.isfinite(g):
            raise ValueError(f"space.gravity must be finite, got {tuple(self.space.gravity)!r}")
        return g

    def _gravity(self) -> np.ndarray:
        """Each particle's gravity (complex px/s²): the Space's times its kind's scale."""
        return self._gravity_vector() * self._gravity_scale.take(self._kind)

    def _cap_speed(self, v: np.ndarray, dt_sub: float) -> np.ndarray:
        vmax = self._max_travel(dt_sub) / dt_sub
        speed = np.abs(v)
        fast = speed > vmax
        if np.any(fast):
            v = np.where(fast, v * (vmax / np.where(fast, speed, 1.0)), v)
        return v

    def check_step(self) -> None:
        """Raise now the ValueError the next ``step`` would raise for the Space: non-finite
        ``space.gravity``, a static shape with non-finite geometry, a body the water cannot push
        (non-finite state, too light). ``World.step`` calls it before the fields act, so a
        refused frame changes nothing."""
        self._check_step()

    def _check_step(self) -> tuple | None:
        """Everything a step reads from the Space, checked before it changes anything (spouts
        emit first): ``space.gravity``, the static walls' geometry and the bodies' state, each a
        ValueError naming it. Returns the bodies' state for the coupling (``BodyCoupling.check``)."""
        self._gravity_vector()
        wall_shapes, moving, _ = self._split_shapes()
        self._current_walls(wall_shapes)
        self._coupling.select(moving)
        return self._coupling.check()

    def _begin_step(self) -> tuple[Colliders, list[pymunk.Shape]]:
        """The step's walls (colliders) and sensors; the bodies' shapes selected for coupling,
        the contacts and the wall impulses cleared."""
        self._weighted = self._density_ratio is not None and bool(
            np.any(self._density_ratio.take(self._kind) != 1.0))
        wall_shapes, moving, sensors = self._split_shapes()
        walls = self._current_walls(wall_shapes)
        self._n_walls = walls.count
        self._wall_impulse = np.zeros(walls.count, dtype=complex)
        self._coupling.select(moving)
        self._touching = np.full(self.count, -1, dtype=np.intp)
        return walls, sensors

    def _substeps(self, dt: float, walls: Colliders, bodies: tuple | None = None) -> None:
        """Run the solver's pipeline of passes (``liquidplay.fluid.pipeline``) once per substep:
        ``FluidDef.substeps`` for PBF, as many as the CFL bound asks for SPH. ``bodies``: the
        bodies' state ``_check_step`` read (None: read it now)."""
        d = self.definition
        passes = pipeline.passes_for(d.solver)
        if d.solver == "pbf":
            n_sub = self.substeps_for(dt)
        elif d.solver == "dfsph":
            # At least ``substeps`` per 1/60 s: at 1 substep a 1/60 s frame the walls inside the
            # solves made a still tank boil (see dfsph's docstring).
            v_max = float(np.abs(self._v).max()) if self.count else 0.0
            n_sub = min(max(self.substeps_for(dt), math.ceil(dt / dfsph.cfl_substep(self.h, v_max, d.courant))),
                        d.max_sph_substeps)
        else:
            v_max = float(np.abs(self._v).max()) if self.count else 0.0
            dt_cfl = sph.cfl_substep(self.h, d.sound_speed, v_max, d.courant)
            n_sub = min(max(1, math.ceil(dt / dt_cfl)), d.max_sph_substeps)
        dt_sub = dt / n_sub
        cp = self._coupling
        coupled = cp.count > 0
        if coupled:
            cp.begin_step(dt_sub, bodies)
        self.last_iterations = []
        for _ in range(n_sub):
            state = pipeline.Substep(dt_sub, walls, coupled)
            for run in passes:
                run(self, state)
        if coupled:
            cp.end_step(self._max_travel(dt_sub) / dt_sub)
        self.last_substeps = n_sub

    def substeps_for(self, dt: float) -> int:
        """PBF's substeps in a ``step(dt)`` (DFSPH's fewest): ``FluidDef.substeps`` per 1/60 s,
        round(substeps · 60 · dt) and at least 1, so that the substep does not depend on the
        frame rate (``dt`` in s)."""
        return max(1, int(math.floor(self.definition.substeps * (dt * 60.0) + 0.5)))

    @property
    def passes(self) -> tuple[str, ...]:
        """The names of the passes one substep of this fluid's solver runs, in order."""
        return tuple(run.__name__ for run in pipeline.passes_for(self.definition.solver))

    def pairs_within(self, radius: float) -> tuple[np.ndarray, np.ndarray]:
        """Unique pairs ``(i, j)``, i < j, of particles closer than ``radius`` (Space units), in
        the current particle order, from the fluid's own (compiled when available) pair search."""
        return find_pairs(self.positions, radius, self.backend)

    # -- behaviours (liquidplay.fluid.behaviours) -------------------------------------------------
    @property
    def colors(self) -> np.ndarray:
        """(n, 4) float64 RGBA of each particle, channels in [0, 255] (its kind's ``color`` until
        it mixes or is set), read-only view."""
        c = self._extras.color
        return self._frozen(c if c is not None else self._extras.colors_of_kinds(self._kind))

    def set_colors(self, indices, colors) -> None:
        """Set the RGBA (one (r, g, b, a), or one per index; channels in [0, 255]) of the
        particles at ``indices`` (rows or a mask, as ``remove``)."""
        idx = self._rows(indices, "set_colors")
        try:
            c = np.broadcast_to(np.asarray(colors, dtype=float), (len(idx), 4))
        except ValueError:
            raise ValueError(f"set_colors: colors must be one (r, g, b, a) or one per index ({len(idx)}), "
                             f"got shape {np.shape(colors)}") from None
        if not np.all((c >= 0) & (c <= 255)):
            raise ValueError("set_colors: each channel must be a number in [0, 255]")
        self._extras.ensure_colors(self._kind)[idx] = c

    @property
    def lifetimes(self) -> np.ndarray:
        """(n,) seconds each particle has left to live (inf: forever), read-only."""
        e = self._extras.expire
        if e is None:
            return self._frozen(np.full(self.count, math.inf))
        return self._frozen(e - self.time)

    def set_lifetimes(self, indices, seconds) -> None:
        """The particles at ``indices`` die ``seconds`` (one, or one per index, ≥ 0; 0 is forever)
        of fluid time from now, at the end of the step that reaches it; ``indices`` are rows or
        a mask, as ``remove``."""
        idx = self._rows(indices, "set_lifetimes")
        try:
            t = np.broadcast_to(np.asarray(seconds, dtype=float), idx.shape)
        except ValueError:
            raise ValueError(f"set_lifetimes: seconds must be one number or one per index ({len(idx)})") from None
        if not np.all(np.isfinite(t) & (t >= 0)):
            raise ValueError("set_lifetimes: seconds must be finite numbers >= 0 (0: forever)")
        self._extras.set_lifetimes(idx, t, self.count, self.time)

    # -- groups (liquidplay.fluid.groups) ---------------------------------------------------------
    def create_group(self, box=None, circle=None, shape=None, kind: int = 0, flags=(),
                     stiffness: float = 0.5, damping: float = 0.1, velocity=(0.0, 0.0), exclude=None) -> Group:
        """Fill exactly one of ``box`` (x0, y0, x1, y1), ``circle`` ((cx, cy), r) or ``shape`` (a
        pymunk Circle, Segment or Poly where its body is) at rest spacing with particles of
        ``kind`` moving at ``velocity``, and gather them into a group; returns its handle.

        ``flags``: none (a plain group), "rigid" or "elastic" (``groups.FLAGS``). Elastic groups
        move ``stiffness`` (0, 1] of the way back to their rest shape and lose ``damping`` [0, 1]
        of their motion relative to the rigid fit per 1/60 s. ``exclude`` drops points, as in
        ``add_box``. ValueError, with nothing added, for bad values or a region that holds no
        particle."""
        return create_group(self, box, circle, shape, kind, flags, stiffness, damping, velocity, exclude)

    @property
    def groups(self) -> tuple[Group, ...]:
        """The live groups, in creation order."""
        table = self._extras.groups
        return tuple(g for g in table.groups if g is not None) if table is not None else ()

    # -- queries (liquidplay.fluid.queries) -----------------------------------------------------
    def _queries(self) -> QueryIndex:
        """The cell index of the current positions, rebuilt when they changed."""
        q = self._query_index
        if q is None or q.source is not self._z:
            q = self._query_index = QueryIndex.build(self._z, self._ids, self.h)
        return q

    def query_box(self, aabb) -> np.ndarray:
        """Sorted ids of the particles whose centre is in ``aabb``: (x0, y0, x1, y1) in Space
        units, or a ``pymunk.BB``."""
        return self._queries().in_box(box_of(aabb))

    def query_shape(self, shape: pymunk.Shape) -> np.ndarray:
        """Sorted ids of the particles touching ``shape`` (a Circle, Segment or Poly, where its
        body now is): the centre within the particle radius of the shape. A shape without a
        body is taken in world coordinates; pymunk holds a shape's body weakly, so keep a
        reference to a body made only for a query, or the shape may lose it."""
        return self._queries().touching_shape(shape, self.radius)

    def raycast_all(self, a, b) -> RayHits:
        """Every particle the segment a→b (Space units) enters, nearest first."""
        za, zb = (self._point(p, "raycast") for p in (a, b))
        return self._queries().ray(za, zb, self.radius)

    def raycast(self, a, b) -> RayHit | None:
        """The first particle the segment a→b enters (id, point, normal, fraction), or None."""
        hits = self.raycast_all(a, b)
        if len(hits) == 0:
            return None
        return RayHit(int(hits.ids[0]), tuple(map(float, hits.points[0])), tuple(map(float, hits.normals[0])),
                      float(hits.fractions[0]))

    @staticmethod
    def _point(p, what: str) -> complex:
        try:
            x, y = (float(v) for v in p)
        except (TypeError, ValueError):
            raise ValueError(f"{what}: a point must be (x, y), got {p!r}") from None
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError(f"{what}: a point must be finite, got {p!r}")
        return complex(x, y)

    # -- diagnostics ---------------------------------------------------------------------------
    def compute_densities(self) -> np.ndarray:
        """Densities recomputed at the current positions, in the current particle order."""
        if self.count == 0:
            return np.zeros(0)
        order = cell_order(self._z.real, self._z.imag, self.h)
        z = self._z.take(order)
        i, j = pairs_sorted(z.real, z.imag, self.h)
        _, r2, _ = pbf.pair_geometry(z, i, j)
        rho_sorted = pbf.density(len(z), i, j, r2, self.h, self.mass,
                                 self._kernel if self.definition.solver == "pbf" else None)
        rho = np.empty_like(rho_sorted)
        rho[order] = rho_sorted
        return rho

    def kinetic_energy(self) -> float:
        """Total kinetic energy ½ Σ m_i |v_i|² (mass·unit²/s²)."""
        ratio = self._mass_ratios()
        speed2 = self._v.real ** 2 + self._v.imag ** 2
        return 0.5 * self.mass * float((speed2 if ratio is None else ratio * speed2).sum())

    def momentum(self) -> np.ndarray:
        """Total momentum Σ m_i v_i as (px, py)."""
        ratio = self._mass_ratios()
        p = self.mass * (self._v if ratio is None else ratio * self._v).sum()
        return np.array([p.real, p.imag])
