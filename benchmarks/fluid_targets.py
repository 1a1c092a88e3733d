"""The fluid's validation targets, measured on scenes of this script's own at 6 px spacing.

Run ``python benchmarks/fluid_targets.py [--solver pbf|sph|dfsph|all] [--only NAME] [--backend
numpy|numba]``; it prints one table row per target and solver: what is measured, the required
value, the measured value and pass/fail ("report" rows have no target). The figures are
numbers, never assertions (``tests/test_fluid_targets_smoke.py`` asserts the few that hold).
Every scene uses FluidDef's defaults except the spacing (6 px), 1/60 s frames and gravity
g = 980 px/s² (y down); lengths are px, densities mass/px², ρ0 = 1.

Densities are measured independently of the solver: ρ_i = m Σ_j W_poly6(|x_i − x_j|, h)
(self term included, 2D poly6 4/(π h⁸)(h² − r²)³, h = the fluid's kernel support) from this
script's own cell search, with m chosen so that the rest lattice of spacing s sits at exactly ρ0.
Compression is max(ρ/ρ0 − 1, 0) over all particles. Wall forces are the impulses
``Fluid.contacts`` reports for each wall segment, summed over the averaging frames and divided by
their duration.

Scenes (``--only`` names; all but ``speed`` run by default, in this order):

- ``slosh`` — a tank L = 360 px long (world bounds) holding water h = 180 px deep (depth/length
  0.5), started with the mode-1 free surface η = A cos(πx/L), A = 5 % of h, at rest. The mode's
  amplitude is read every frame as a(t) = (2/L)·s²·Σ cos(π x_i/L) over the particles, which for
  water filling its columns is exactly (2/L)∫η cos(πx/L) dx, i.e. the height at the left wall
  carried by mode 1. (Counting particles in a wall strip moves in whole particles and with the
  density next to the wall: tried, it is noise once the amplitude falls under ~2 px, after two
  periods.) Over 9 s (about 4 periods): period = twice the mean time between successive
  zero crossings of a(t) against linear theory 2π/ω, ω² = g k tanh(k h), k = π/L; amplitude
  kept per period = exp(slope·T), the slope of log max|a| between crossings against time
  (target ≥ 0.85). ``slosh3`` (only when named) runs it at A = 4, 5 and 6 % of h;
  ``slosh_modes`` (only when named) in modes 1, 2 and 3 (η = A cos(mπx/L), k = mπ/L), a(t) less
  its mean over the second half (rows packed against the walls put an even mode's a(t) off zero).
  Why every solver's period is short of the theory (the particle water holds shear, a modulus
  that adds to gravity's restoring force): ``benchmarks/slosh_solid.py``.
- ``torricelli`` — a tank 300 px wide filled 60 particles (360 px) deep; its right wall has a slot
  6 particles (36 px) tall whose centre is 48 px above the floor (static segments of radius 2 px
  with rounded ends, the opening between them exactly 36 px); the jet falls into open space and
  is drained below and beyond. From 0.5 s to 1.5 s: the jet speed = median over the particles
  one to two slot widths a past the wall's outer face (the vena contracta: Kirchhoff's ideal jet
  from a slot is done contracting there, its fluid at 0.9998 of the final speed, against 0.975 at
  a/3–2a/3, ``kirchhoff_jet_speed``) of |v| / √(2g(y − surface)), y the particle's own height (the
  jet falls) and the surface that of the moment it left the slot (the tank drains); the surface
  as a gauge reads it: the median top particle of the columns more than 5 spacings from either
  wall, less half a spacing (the particle count over the width overstates it wherever the water
  is denser than ρ0; the difference is reported); Cd = Q/(a√(2gh)) with Q = s² × the particles
  leaving the tank per second (0.2 s windows) and h = slot centre − surface. Reported beside: the
  same jet speed of the particles that 0.3 s before were in the row against the slot's wall or
  the floor (centres within a spacing of its face) and of the others, with their shares.
- ``tank`` — a still tank 40 particles wide (240 px), filled 90 (and 45) particles deep, walled by
  frictionless static segments of radius 0: a floor and two side walls, each side wall split into
  segments 10 spacings (60 px) long. Variant "on bounds": the segments lie exactly on the world
  bounds; "inside": the world bounds lie 30 px outside them. Settled 8 s, then averaged over
  2.4 s (SPH's deep water still pulses, with a period of ~1.2 s). Measured: mean and max
  compression (each averaged over 12 snapshots 0.2 s apart); hydrostatic slope dp/dd from the side
  wall segments' force per length against their mid depth (fully submerged segments, clear of the
  floor's corner), vs ρ0·g. The water rests on a wall in rows 4–6 px apart and a row at a joint
  pushes the one segment it lies on, so a 60 px segment's force per length reads up to a row's
  share (±7 %) high or low with where the rows fall against its joints (at 45 deep PBF's water
  under ``FluidDef.fast()`` reads 0.979–1.077 as every joint moves by 0–10 px, its total force
  unchanged). So while the
  forces are averaged the joints take 12 placements 1 px apart in turn, frame by frame (the
  same lines of wall), and the slope is the mean of the placements' slopes; their lowest and
  highest are reported. PBF's water on the bounds does not feel where the joints are (one
  segment a side or segments 6 px long: floor force within 0.04 %, compression within 0.02 %),
  SPH's hardly (floor force within 0.12 %, mean compression 0.82–0.92 %); DFSPH's does (floor
  force 0.988–1.015 of the weight, mean compression 0.10–0.22 %; its solves hold a particle by a
  contact with each segment within reach, not followed further), so its figures here are of
  water whose joints move.
  Reported too: the side walls' whole force against ½ρ0·g·d² each (d = N s²/L): at 90 deep 0.99
  for PBF at its defaults; 0.92 for SPH and for PBF under ``FluidDef.fast()`` (DFSPH 0.97) at 45
  and at 90 deep, where row by row the wall pressure rises at 1.01–1.02 ρ0·g but reaches zero
  11 and 26 px below that surface (the compressed column's own surface lies 2 and 7.5 px lower,
  and the top two rows press on no wall). Floor force vs the water's weight N·m·g (ρ0·g·d·L
  with d = N·m/(ρ0·L); a rest area of s² per particle would overstate it by 1.5 %: the poly6
  lattice sum makes m = 0.986 ρ0·s²);
  for SPH also the slope of its own pressure c²(ρ − ρ0) (densities the solver reports) in the
  bulk, more than 3 spacings from walls, floor and surface, vs ρ0·g (averaged as compression).
- ``dambreak`` — Martin & Moyce's column, a = 120 px wide and 2a tall, in a closed box 16a long
  and 2.5a tall (world bounds): the front Z = (max x + radius)/a against T = t·√(2g/a), max
  relative error over the table's T (0.83–9.24). Wall climbing, in a second box 4a long (the
  bench's): the highest water (particles whose measured density is ≥ 0.5 ρ0) within two spacings
  of the far wall, from the impact until 4 s, as a fraction of the column height 2a; and at 4 s
  the water's height at that wall minus its height at mid-tank, same unit (a single instant: the
  slosh that follows the impact moves it too); and, from 3 s to 8 s, the particles standing in
  columns one particle wide on the side walls: on a wall's line (within half a pixel of where the
  bounds hold a particle), no particle off that line and off the floor's line within 1.5
  spacings, and slower than 30 px/s (standing, not sliding down), counted every frame (mean and
  most). ``dambreak_gate`` (only when
  named): the front's error at each T, released at rest as above and after the column settled
  1 s behind a frictionless gate segment on its face (removed at T = 0).
- ``freeflight`` — zero gravity, world bounds far away. "squeeze": a disc of radius 60 px on the
  rest lattice moving inward, v = −(100 px/s)·r/R (it compresses itself): max rise of the kinetic
  energy over one frame as a fraction of the start energy E0 (target ≤ 0: never rises), and the
  largest energy reached after its first minimum, / E0 (report); for SPH also the max one-frame
  rise of its kinetic plus internal energy Σ m (½v² + u(ρ)), u the equation of state's
  c²(ln(ρ/ρ0) + ρ0/ρ − 1) above ρ0, of its own (cubic-spline) density (target ≤ 0: weakly
  compressible water gives a squeeze back as kinetic energy, but its total energy only falls).
  "spin": the same disc moving at
  (20, −10) px/s and spinning at 0.8 rad/s, for 10 s: momentum drift max|P − P0| / Σ m|v0|
  (target 1e-9), and angular momentum about the centre of mass, L(10 s)/L(0) (target ≥ 0.98).
  PBF water has no cohesion (its constraint only pushes apart), so the spinning disc spreads
  into free particles within the first seconds; SPH's pulls together and stays a disc.
- ``corners`` — a pool in a tank of frictionless segments lying 30 px inside the world bounds:
  vertical walls 240 px apart and a flat floor (square corners), or a V floor (two segments
  meeting 60 px below their wall ends); water 30 spacings above the floor's ends. Settled 3 s,
  then watched for 1 s: in every frame and at each of the three segment joints, the fastest
  particle within two spacings of the joint against the fastest 2–6 spacings from it; pass if
  the largest ratio is at most 2 (a particle driven into a corner, as SPH's were at the speed
  cap before its contact response gave a pushed particle its move's velocity, reads 12–370).
  Reported beside: the largest speed within two spacings of any joint over the second against
  the flow around (the 95th percentile within 2–6 spacings of all three joints, median over the
  frames). That pair compares one frame with the others' median and misses what moves in a few
  lines: in PBF's V pool under ``FluidDef.fast()`` at 3.30 s the particle by the left joint
  moves at 14.8 px/s, twice the pair's 5.3, as the slowest of a chain in the row next to the walls' rows sliding down the wall
  and along the slope (its neighbours 2–4 spacings out at 15.4–19.4 px/s), while the pool still
  settles (rms speed 8.6 px/s at 3–4 s) and the chain is under 5 % of the ring. Also the
  substeps per frame (SPH's CFL count) and the mean compression at the end.
- ``body`` — a box 48 × 24 px of density 2 ρ0 released, centred, 2 spacings under the surface of
  water 20 spacings deep in a tank 360 px wide (static frictionless segments on the world
  bounds), run with ``World`` (fluid, then ``space.step``) for 5 s: the gap between the box's
  lowest point and the floor, in spacings, averaged over the last second (target ≤ 1).
  ``bodies`` (only with ``--only bodies``): the same with the floor the bound alone or the tank
  30 px inside the bounds, a ball of radius 18 px, densities 1.5–4 ρ0, water 10 and 40 deep.
- ``layers`` — two-layer Archimedes: a box 72 × 36 px of density 0.9 ρ0 in a tank 240 px wide
  (world bounds) holding water 72 px deep under an oil layer (``FluidKind`` density 0.8) 48 px
  thick, released with its bottom on the interface (its body in the oil), run with ``World`` for
  8 s: the depth of its bottom below the interface, averaged over the last 4 s, against the
  two-layer Archimedes depth (0.9 − 0.8)/(1 − 0.8) · 36 = 18 px (the oil covers its top);
  target within one spacing. The interface is the height that best splits the particles of the
  two end strips 50 px wide (34 px clear of the box) into oil above and water below. The target
  is PBF's (only PBF counts the bodies in its density, ``fluid/body_rows.py``); SPH's figure is
  reported; DFSPH takes kinds of density 1 only.
- ``speed`` — the bench's dam break (a column a × 2a at 10k, 20k, 40k particles in a 4a × 2.5a
  box): median frame time of frames 5–45 (the collapse) as this thread's CPU time (wall time
  beside it), the exponent of t ∝ nᵖ fitted over the three, and the numpy backend's frame time
  at 10k over the compiled one. CPU time is what a busy shared machine disturbs least; even so
  the figures wander by ±10 %.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pymunk

from liquidplay import Fluid, FluidDef, FluidKind, World

G = 980.0
"""Gravity, px/s² (y down)."""
DT = 1 / 60
"""Frame, s."""
S = 6.0
"""Particle spacing, px."""

MARTIN_MOYCE_T = np.array([0.832, 1.219, 1.997, 2.547, 3.345, 4.034, 4.418, 5.091, 5.685, 6.306,
                           7.439, 9.237])
MARTIN_MOYCE_Z = np.array([1.217, 1.474, 2.292, 2.995, 4.134, 4.944, 5.881, 6.980, 7.945, 8.966,
                           10.963, 13.970])


@dataclass
class Row:
    """One line of the table: ``passed`` is None for a reported figure without a target."""

    scene: str
    target: str
    required: str
    measured: str
    passed: bool | None = None


# -- independent measures ----------------------------------------------------------------------
def poly6(r2: np.ndarray, h: float) -> np.ndarray:
    """2D poly6 kernel 4/(π h⁸)(h² − r²)³ (px⁻²) of squared distances ``r2``, zero outside h."""
    q = np.maximum(h * h - r2, 0.0)
    return 4.0 / (math.pi * h ** 8) * q ** 3


def neighbour_pairs(pos: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All ordered pairs (i, j), self included, closer than ``h``, and their squared distances,
    from a cell grid of size h (searchsorted over the sorted cell keys of the 3×3 cells)."""
    n = len(pos)
    cell = np.floor(pos / h).astype(np.int64)
    cell -= cell.min(axis=0)
    ny = int(cell[:, 1].max()) + 3
    key = (cell[:, 0] + 1) * ny + (cell[:, 1] + 1)
    order = np.argsort(key, kind="stable")
    sorted_key = key[order]
    ii, jj = [], []
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            k = key + dx * ny + dy
            lo = np.searchsorted(sorted_key, k, "left")
            cnt = np.searchsorted(sorted_key, k, "right") - lo
            total = int(cnt.sum())
            i = np.repeat(np.arange(n), cnt)
            j = order[np.arange(total) - np.repeat(np.cumsum(cnt) - cnt, cnt) + np.repeat(lo, cnt)]
            ii.append(i)
            jj.append(j)
    i, j = np.concatenate(ii), np.concatenate(jj)
    r2 = ((pos[i] - pos[j]) ** 2).sum(axis=1)
    near = r2 < h * h
    return i[near], j[near], r2[near]


def lattice_mass(spacing: float, h: float, rho0: float) -> float:
    """Particle mass that puts the square lattice of ``spacing`` at exactly ``rho0`` (poly6)."""
    k = int(math.ceil(h / spacing)) + 1
    g = np.arange(-k, k + 1) * spacing
    gx, gy = np.meshgrid(g, g)
    return rho0 / float(poly6((gx ** 2 + gy ** 2).ravel(), h).sum())


def measured_density(fluid: Fluid) -> np.ndarray:
    """(n,) poly6 density of every particle, independent of the solver's own."""
    d = fluid.definition
    pos = np.array(fluid.positions)
    if len(pos) == 0:
        return np.zeros(0)
    i, _, r2 = neighbour_pairs(pos, fluid.h)
    m = lattice_mass(d.spacing, fluid.h, d.rest_density)
    return m * np.bincount(i, weights=poly6(r2, fluid.h), minlength=len(pos))


def compression(fluid: Fluid) -> tuple[float, float]:
    """Mean and max of max(ρ/ρ0 − 1, 0), ρ the measured poly6 density."""
    c = np.maximum(measured_density(fluid) / fluid.definition.rest_density - 1.0, 0.0)
    return float(c.mean()), float(c.max())


OVERRIDES: dict = {}
"""FluidDef fields every scene sets (``--set name=value``), on top of the defaults."""


@contextmanager
def geometry(spacing: float = 6.0, dt: float = 1 / 60):
    """Run the scenes inside the ``with`` block at particle spacing ``spacing`` (px) and frames of
    ``dt`` (s) instead of 6 px and 1/60 s; restored on leaving. Every scene measures its lengths in
    spacings except the dam break's column ``a``, the free-flight disc's radius, the drains beyond
    the slot tank and the margins outside the walls (px), and steps ``dt`` per frame (the solvers
    keep their own substeps per frame)."""
    global S, DT, SLOT_TANK
    if not (isinstance(spacing, (int, float)) and math.isfinite(spacing) and spacing > 0):
        raise ValueError(f"geometry: spacing must be a positive number of px, got {spacing!r}")
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and 0 < dt <= 0.1):
        raise ValueError(f"geometry: dt must be a frame in (0, 0.1] s, got {dt!r}")
    saved = S, DT, SLOT_TANK
    S, DT, SLOT_TANK = float(spacing), float(dt), slot_tank_geometry(float(spacing))
    try:
        yield
    finally:
        S, DT, SLOT_TANK = saved


def make_fluid(solver: str, backend: str, bounds, gravity: float = G) -> Fluid:
    space = pymunk.Space()
    space.gravity = (0.0, gravity)
    return Fluid(space, FluidDef(spacing=S, solver=solver, backend=backend, **OVERRIDES), bounds=bounds)


def _override(text: str) -> tuple[str, object]:
    """``name=value`` for ``--set``: a FluidDef field and a number (int if it reads as one), a
    truth value for a bool field (true/false, 1/0) or a word."""
    name, sep, value = text.partition("=")
    names = {f.name for f in dataclasses.fields(FluidDef)}
    if not sep or name not in names:
        raise argparse.ArgumentTypeError(f"expected FIELD=VALUE with a FluidDef field, got {text!r}")
    if isinstance(getattr(FluidDef(), name), bool):
        if value.lower() not in ("true", "false", "1", "0"):
            raise argparse.ArgumentTypeError(f"{name} is true or false, got {value!r}")
        return name, value.lower() in ("true", "1")
    for cast in (int, float):
        try:
            return name, cast(value)
        except ValueError:
            pass
    return name, value


def static_segment(fluid: Fluid, a, b) -> pymunk.Segment:
    """A frictionless static segment of radius 0 added to the fluid's Space."""
    seg = pymunk.Segment(fluid.space.static_body, a, b, 0.0)
    seg.friction = 0.0
    fluid.space.add(seg)
    return seg


def wall_force(fluid: Fluid, segments, frames: int, sample=None, every: int = 12) -> np.ndarray:
    """Step ``frames`` frames; (len(segments), 2) mean force the water put on each segment.
    ``sample()``, if given, is called after every ``every``-th frame (time averages of
    snapshot measures: SPH water still pulses after settling)."""
    total = np.zeros((len(segments), 2))
    for f in range(frames):
        fluid.step(DT)
        c = fluid.contacts
        total += np.array([c.impulse_of(s) for s in segments])
        if sample is not None and f % every == every - 1:
            sample()
    return total / (frames * DT)


def _pct(x: float) -> str:
    return f"{100 * x:.2f} %"


# -- scene: sloshing tank ------------------------------------------------------------------------
def slosh(solver: str, backend: str, depth_rows: int = 30, seconds: float = 9.0,
          amplitude: float = 0.05, mode: int = 1, centre: bool = False, aspect: float = 0.5) -> dict:
    """Sloshing in mode ``mode`` (η = A cos(mode·πx/L)) of water ``depth_rows`` spacings deep in a
    tank L = depth / ``aspect`` long; returns period, theory period and amplitude kept per period.
    ``centre``: a(t) less its mean over the second half of the run (water packed against the
    walls moves a(t) of an even mode off zero at rest)."""
    if not (isinstance(aspect, (int, float)) and math.isfinite(aspect) and aspect > 0):
        raise ValueError(f"slosh: aspect (depth/length) must be a positive number, got {aspect!r}")
    depth = depth_rows * S
    length = depth / aspect
    k = mode * math.pi / length
    height = depth + 10 * S
    fluid = make_fluid(solver, backend, (0.0, 0.0, length, height))
    a0 = amplitude * depth

    def above_surface(p):
        return p[:, 1] < height - depth - a0 * np.cos(k * p[:, 0])

    fluid.add_box((0.0, height - depth - a0 - S, length, height), exclude=above_surface)
    t, amp = [0.0], [(2 / length) * S * S * float(np.cos(k * fluid.positions[:, 0]).sum())]
    for _ in range(int(round(seconds / DT))):
        fluid.step(DT)
        t.append(fluid.time)
        amp.append((2 / length) * S * S * float(np.cos(k * fluid.positions[:, 0]).sum()))
    t, amp = np.array(t), np.array(amp)
    if centre:
        amp = amp - amp[len(amp) // 2:].mean()
    # Half periods from the zero crossings of a(t) (linear interpolation); one peak, max |a|, in
    # each interval between crossings (the sound waves of SPH ripple the extrema themselves).
    cross = np.flatnonzero(np.sign(amp[:-1]) * np.sign(amp[1:]) < 0)
    zeros = t[cross] + DT * amp[cross] / (amp[cross] - amp[cross + 1])
    times, peaks = [], []
    for c0, c1 in zip(cross[:-1], cross[1:]):
        k_peak = c0 + 1 + int(np.argmax(np.abs(amp[c0 + 1:c1 + 1])))
        times.append(t[k_peak])
        peaks.append(abs(amp[k_peak]))
    omega = math.sqrt(G * k * math.tanh(k * depth))
    theory = 2 * math.pi / omega
    if len(peaks) < 2:
        return {"period": float("nan"), "theory": theory, "kept": float("nan"), "extrema": len(peaks)}
    half = float(np.diff(zeros).mean())
    slope = float(np.polyfit(times, np.log(peaks), 1)[0])
    return {"period": 2 * half, "theory": theory, "kept": math.exp(slope * 2 * half),
            "extrema": len(peaks)}


def slosh_rows(solver: str, backend: str, amplitude: float = 0.05) -> list[Row]:
    m = slosh(solver, backend, amplitude=amplitude)
    err = m["period"] / m["theory"] - 1
    name = f"sloshing h/L = 0.5, L = 360 px, A = {100 * amplitude:.0f} % h"
    return [
        Row(name, f"period vs linear theory {m['theory']:.3f} s", "within 3 %",
            f"{m['period']:.3f} s ({100 * err:+.1f} %)", abs(err) <= 0.03),
        Row(name, "amplitude kept per period", "≥ 0.85", f"{m['kept']:.3f} ({m['extrema']} extrema)",
            m["kept"] >= 0.85),
    ]


def slosh_mode_rows(solver: str, backend: str) -> list[Row]:
    """``slosh`` in modes 1–3 (kh = π/2, π, 3π/2), a(t) centred: how a period's error depends
    on the wave."""
    rows = []
    for mode in (1, 2, 3):
        m = slosh(solver, backend, mode=mode, centre=True)
        err = m["period"] / m["theory"] - 1
        rows.append(Row(f"sloshing h/L = 0.5, L = 360 px, A = 5 % h, mode {mode}",
                        f"period vs linear theory {m['theory']:.3f} s", "within 3 %",
                        f"{m['period']:.3f} s ({100 * err:+.1f} %), kept {m['kept']:.3f}", abs(err) <= 0.03))
    return rows


def slosh_amplitude_rows(solver: str, backend: str) -> list[Row]:
    """``slosh`` started at A = 4, 5 and 6 % of h: one amplitude's figure scatters by a few
    hundredths of the kept share from setting to setting, three show whether a change holds."""
    return [r for a in (0.04, 0.05, 0.06) for r in slosh_rows(solver, backend, a)]


# -- scene: Torricelli ----------------------------------------------------------------------------
def kirchhoff_jet(n: int = 500) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Kirchhoff's free-streamline jet from a sharp slot of half-width 1 in an infinite wall
    (e.g. Milne-Thomson, *Theoretical Hydrodynamics* §11.40), sampled: with ζ = (u − iv)/V on the
    quarter disc, z(ζ) = −L (1/ζ + log((ζ − 1)/(ζ + 1))) + 2iδ, δ = π/(π + 2) the jet's final
    half-width (contraction Cc = δ), L = 2δ/π; the wall is x = 0, the jet runs along +x. Returns
    the upper half of the flow sampled on an n × n polar grid of ζ, graded towards the jet's far
    end ζ = 1 (1 − r and θ log-spaced down to 10⁻⁷): positions z, speeds |ζ| (/ V) and each
    sample's area |dz/dζ|² r dr dθ."""
    delta = math.pi / (math.pi + 2)
    scale = 2 * delta / math.pi
    r1 = 1.0 - np.logspace(0, -7, n)[1:]
    th1 = 0.5 * math.pi * np.logspace(-7, 0, n)[:-1]
    r, th = np.meshgrid(r1, th1)
    dr, dth = np.meshgrid(np.gradient(r1), np.gradient(th1))
    zeta = r * np.exp(1j * th)
    z = -scale * (1 / zeta + np.log((zeta - 1) / (zeta + 1))) + 2j * delta
    area = np.abs(scale * (1 / zeta ** 2 - 2 / (zeta ** 2 - 1))) ** 2 * r * dr * dth
    return z, r, area


def kirchhoff_jet_speed(x0: float, x1: float) -> float:
    """Median speed / V of the ideal jet's fluid (``kirchhoff_jet``) between x0 and x1 slot
    half-widths past the slot, by area: how far past the slot a measured speed is the jet's own
    (0.84 over the first 2/3 of a half-width, 0.975 at 0.78–1.44, 0.9998 at 2–4)."""
    z, speed, area = kirchhoff_jet()
    inside = (z.real >= x0) & (z.real < x1)
    speed, weight = speed[inside], area[inside]
    order = np.argsort(speed)
    cum = np.cumsum(weight[order])
    return float(speed[order][np.searchsorted(cum, 0.5 * cum[-1])])


def slot_tank_geometry(spacing: float) -> dict:
    """The Torricelli scene's geometry at ``spacing`` (px), in px: the tank's inner wall x = width
    (50 spacings), its floor y = floor, filled ``fill`` (60 spacings) deep; the slot ``slot`` (6
    spacings) tall centred at y = centre (8 spacings above the floor) between the rounded ends of
    segments of radius ``rw`` (2 px)."""
    return {"width": 50 * spacing, "fill": 60 * spacing, "floor": 66 * spacing, "slot": 6 * spacing,
            "centre": 58 * spacing, "rw": 2.0}


SLOT_TANK = slot_tank_geometry(S)
"""The Torricelli scene's geometry at the spacing ``S`` (``slot_tank_geometry``)."""


def slot_tank(solver: str, backend: str) -> Fluid:
    """The Torricelli scene (``SLOT_TANK``) at rest: the tank, the slot, the drains beyond."""
    width, fill, floor, slot, centre, rw = (SLOT_TANK[k] for k in ("width", "fill", "floor", "slot", "centre", "rw"))
    fluid = make_fluid(solver, backend, (0.0, 0.0, width + 480.0, floor + 150.0))
    for a, b in (((0.0, floor), (width, floor)),
                 ((width, 0.0), (width, centre - 0.5 * slot - rw)),
                 ((width, centre + 0.5 * slot + rw), (width, floor))):
        seg = pymunk.Segment(fluid.space.static_body, a, b, rw)
        seg.friction = 0.0
        fluid.space.add(seg)
    fluid.add_drain((width + 2 * rw, floor + 60.0, width + 480.0, floor + 150.0))
    fluid.add_drain((width + 420.0, 0.0, width + 480.0, floor + 150.0))
    fluid.add_box((0.0, floor - fill, width - rw, floor))
    return fluid


def gauge_surface(pos: np.ndarray) -> float:
    """The slot tank's free surface (y, px) as a gauge reads it: the median over the columns more
    than 5 spacings from either wall of the highest particle, less half a spacing (where a rest
    lattice's top row puts its volume's edge)."""
    width = SLOT_TANK["width"]
    columns = int(math.ceil(width / S))
    in_tank = pos[:, 0] < width
    top = np.full(columns, np.inf)
    np.minimum.at(top, (pos[in_tank, 0] // S).astype(int), pos[in_tank, 1])
    gauge = top[5:columns - 5]
    return float(np.median(gauge[np.isfinite(gauge)])) - 0.5 * S


def torricelli(solver: str, backend: str, start: float = 0.5, stop: float = 1.5) -> dict:
    """A tank emptying through a side slot; returns jet speed / √(2gh) and Cd (means over the
    window), the head range, the head the particle count would give instead, and the jet speed
    and share of the particles from the walls' rows and from the interior."""
    width, floor, slot, centre, rw = (SLOT_TANK[k] for k in ("width", "floor", "slot", "centre", "rw"))
    fluid = slot_tank(solver, backend)
    inner_width = width - rw
    outer = width + rw
    window = int(round(0.2 / DT))
    times, counts, surfaces, counted = [], [], [], []
    jets, frames = [], []
    for _ in range(int(round(stop / DT))):
        fluid.step(DT)
        pos, vel = fluid.positions, fluid.velocities
        in_tank = pos[:, 0] < width
        # The particle count over the width reads the surface only for water at ρ0 everywhere:
        # PBF's is 1 % denser at depth and packs its row along the floor and each side wall at 2/3
        # of a spacing, which put that surface 10 px above the gauge's.
        surface = gauge_surface(pos)
        times.append(fluid.time)
        counts.append(int(in_tank.sum()))
        surfaces.append(surface)
        counted.append(floor - in_tank.sum() * S * S / inner_width)
        # Each frame's particles by id, to tell the jet's particles by where they came from.
        frames.append((np.array(fluid.ids), pos))
        if fluid.time >= start - 1e-9:
            jets.append((len(frames) - 1, fluid.time, pos, vel))
    times, counts, surfaces = np.array(times), np.array(counts), np.array(surfaces)
    ratios = []
    by_origin: dict[str, list] = {"interior": [], "wall layers": []}
    back = int(round(0.3 / DT))
    for k, t, pos, vel in jets:
        # Past the contraction: from one to two slot widths beyond the wall's outer face an ideal
        # jet moves at 0.9998 of its final speed (``kirchhoff_jet_speed``; at a/3–2a/3, where this
        # scene read it before, 0.975). Bernoulli from the surface along each particle's path,
        # with its own height (the jet falls) and the head of when it left the slot (the tank
        # drains meanwhile).
        jet = ((pos[:, 0] > outer + slot) & (pos[:, 0] < outer + 2 * slot)
               & (np.abs(pos[:, 1] - centre) < slot))
        if jet.sum() >= 3:
            left = t - (pos[jet, 0] - width) / np.maximum(vel[jet, 0], 1.0)
            fall = pos[jet, 1] - np.interp(left, times, surfaces)
            ratio = np.hypot(*vel[jet].T) / np.sqrt(2 * G * fall)
            ratios.append(float(np.median(ratio)))
            # Where they were 0.3 s before: in the row against the slot's wall or the floor (their
            # centres within a spacing of its face), or inside the water.
            ids0, pos0 = frames[k - back]
            order = np.argsort(ids0)
            found = np.searchsorted(ids0, frames[k][0][jet], sorter=order)
            then = pos0[order[np.minimum(found, len(order) - 1)]]
            layer = (then[:, 0] > width - rw - S) | (then[:, 1] > floor - rw - S)
            by_origin["wall layers"].append((ratio[layer], int(layer.sum())))
            by_origin["interior"].append((ratio[~layer], int((~layer).sum())))
    heads = centre - surfaces
    first = int(round(start / DT)) - 1
    cds = []
    for k0 in range(first, len(counts) - window, window):
        q = (counts[k0] - counts[k0 + window]) * S * S / (window * DT)
        h = 0.5 * (heads[k0] + heads[k0 + window])
        cds.append(q / (slot * math.sqrt(2 * G * h)))
    return {"speed": float(np.mean(ratios)) if ratios else float("nan"), "cd": float(np.mean(cds)),
            "head": (float(heads[first]), float(heads[-1])),
            "count_head": float(np.mean(centre - np.array(counted[first:])) - np.mean(heads[first:])),
            "origin": {name: (float(np.median(np.concatenate([r for r, _ in got]))),
                              sum(n for _, n in got) / max(1, sum(n for g in by_origin.values() for _, n in g)))
                       for name, got in by_origin.items()}}


def torricelli_rows(solver: str, backend: str) -> list[Row]:
    m = torricelli(solver, backend)
    name = "Torricelli, slot 36 px"
    return [
        Row(name, "jet speed / √(2gh), a–2a past the slot", "≥ 0.92",
            f"{m['speed']:.3f} (head {m['head'][0]:.0f}→{m['head'][1]:.0f} px)", m["speed"] >= 0.92),
        Row(name, "discharge coefficient Cd", "0.55–0.67", f"{m['cd']:.3f}", 0.55 <= m["cd"] <= 0.67),
        Row(name, "head from the particle count − gauge head, px", "", f"{m['count_head']:+.1f}"),
        *(Row(name, f"jet speed of the particles from {origin} (0.3 s before), share", "",
              f"{speed:.3f}, {share:.2f}") for origin, (speed, share) in m["origin"].items()),
    ]


# -- scene: still tank ------------------------------------------------------------------------
JOINT_PLACEMENTS = 12
"""The still tank's side-wall joints take this many placements a sixth of a spacing (1 px at 6 px)
apart while its forces are averaged (``tank_scene``): two spacings span two or three of the rows
resting on the wall."""


def tank_scene(solver: str, backend: str, rows_deep: int, inside: bool, settle_s: float = 8.0,
               average_s: float = 2.4, columns: int = 40, panel_rows: int = 10,
               placements: int = JOINT_PLACEMENTS) -> dict:
    """A settled tank; returns its measures (see the module docstring, ``tank``). The side walls
    are segments ``panel_rows`` spacings long; while the forces are averaged every joint moves up
    a sixth of a spacing (1 px at 6 px) at a time through ``placements`` placements, an equal share
    of the frames each (the lowest and the top segment that much shorter: the same two lines of
    wall)."""
    width = columns * S
    depth = rows_deep * S
    top = 12 * S  # air above the water
    height = depth + top
    margin = 30.0 if inside else 0.0
    fluid = make_fluid(solver, backend, (-margin, -margin, width + margin, height + margin))
    floor = static_segment(fluid, (0.0, height), (width, height))
    panel = panel_rows * S

    def side_walls(shift: float) -> list:
        """(segment, mid height, length, +1 left / −1 right) of both walls' segments."""
        sides, y = [], height
        while y > 1e-9:
            y_top = max(y - panel + (shift if y == height else 0.0), 0.0)
            for x, sign in ((0.0, +1), (width, -1)):
                sides.append((static_segment(fluid, (x, y_top), (x, y)), 0.5 * (y + y_top), y - y_top, sign))
            y = y_top
        return sides

    sides = side_walls(0.0)
    fluid.add_box((0.0, height - depth, width, height))
    for _ in range(int(round(settle_s / DT))):
        fluid.step(DT)
    d = fluid.definition
    rest_depth = fluid.count * S * S / width
    surface = height - rest_depth
    snapshots = []

    def sample():
        mean_c, max_c = compression(fluid)
        eos = float("nan")
        if solver == "sph":
            p = d.sound_speed ** 2 * (np.array(fluid.densities) - d.rest_density)
            pos = fluid.positions
            dd = pos[:, 1] - surface
            bulk = ((dd > 3 * S) & (dd < rest_depth - 3 * S) & (pos[:, 0] > 3 * S)
                    & (pos[:, 0] < width - 3 * S))
            eos = float(np.polyfit(dd[bulk], p[bulk], 1)[0]) / (d.rest_density * G)
        snapshots.append((mean_c, max_c, eos))

    # The water rests on a wall in rows 4–6 px apart and a row at a joint pushes the one segment
    # it lies on, so a segment's force is its rows' and its force per length is off by up to a
    # row's share, high or low with where the rows fall against the joints: the placements
    # average that out. They take turns frame by frame, so each one's forces are averaged over
    # the whole window (deep water still breathes: PBF's side force swings ±14 % with a ~0.47 s
    # period at 90 deep). Side panels fully below the surface and clear of the floor's corner
    # give the slope: pressure = normal force / length at mid depth.
    frames = int(round(average_s / DT))
    floor_force, side_force = 0.0, 0.0
    placed = {}  # placement → [geometry (mid, length) per segment, summed forces, frames]
    for f in range(frames):
        k = f % placements
        if f and placements > 1:
            fluid.space.remove(*(seg for seg, *_ in sides))
            sides = side_walls(k * S / 6.0)  # 1 px apart at 6 px
            fluid.walls_changed()
        force = wall_force(fluid, [floor] + [seg for seg, *_ in sides], 1)
        if f % 12 == 11:
            sample()
        floor_force += force[0, 1]
        side_force += np.abs(force[1:, 0]).sum()
        entry = placed.setdefault(k, [[(mid, length) for _, mid, length, _ in sides], 0.0, 0])
        entry[1] = entry[1] + np.abs(force[1:, 0])
        entry[2] += 1
    slopes = []
    for geometry, summed, n in placed.values():
        mids, press = [], []
        for (mid, length), f in zip(geometry, summed / n):
            if mid - 0.5 * length >= surface + S and mid + 0.5 * length < height - 0.5 * S:
                mids.append(mid - surface)
                press.append(f / length)
        slopes.append(float(np.polyfit(mids, press, 1)[0]) / (d.rest_density * G) if len(mids) >= 2 else float("nan"))
    mean_c, max_c, eos = np.mean(snapshots, axis=0)
    # Newton: the floor carries the water's weight, its mass times g.
    floor_ratio = floor_force / frames / (fluid.count * fluid.mass * G)
    # Both side walls' whole force against ½ρ0·g·d² each.
    side_total = side_force / frames / (d.rest_density * G * rest_depth ** 2)
    out = {"mean": float(mean_c), "max": float(max_c), "wall_slope": float(np.mean(slopes)),
           "placement_slopes": (min(slopes), max(slopes)), "floor": floor_ratio, "side_total": side_total,
           "substeps": fluid.last_substeps}
    if solver == "sph":
        out["eos_slope"] = float(eos)
    return out


def tank_rows(solver: str, backend: str) -> list[Row]:
    rows = []
    for deep in (90, 45):
        for inside in (False, True):
            where = "inside" if inside else "on bounds"
            m = tank_scene(solver, backend, deep, inside)
            name = f"tank {deep} deep, walls {where}"
            rows += [
                Row(name, "mean compression", "≤ 1 %", _pct(m["mean"]), m["mean"] <= 0.01),
                Row(name, "max compression", "≤ 5 %", _pct(m["max"]), m["max"] <= 0.05),
                Row(name, "side-wall pressure slope / ρ0·g", "1 ± 0.05", f"{m['wall_slope']:.3f}",
                    abs(m["wall_slope"] - 1) <= 0.05),
                Row(name, "the same at one joint placement: lowest–highest of the placements", "",
                    "{:.3f}–{:.3f}".format(*m["placement_slopes"])),
                Row(name, "side walls' whole force / ½ρ0·g·d² each", "", f"{m['side_total']:.3f}"),
                Row(name, "floor force / weight N·m·g", "1 ± 0.05", f"{m['floor']:.3f}",
                    abs(m["floor"] - 1) <= 0.05),
            ]
            if "eos_slope" in m:
                rows.append(Row(name, "SPH pressure c²(ρ−ρ0) slope / ρ0·g", "1 ± 0.05",
                                f"{m['eos_slope']:.3f}", abs(m["eos_slope"] - 1) <= 0.05))
            rows.append(Row(name, "substeps in the last frame", "", str(m["substeps"])))
    return rows


# -- scene: dam break ---------------------------------------------------------------------------
def dam_break_front(solver: str, backend: str, a: float = 120.0, gate: float = 0.0) -> np.ndarray:
    """(k, 3) samples (T, Z, Z₅) of the front in a box 16a long, until T passes the table's end:
    Z from the furthest particle, Z₅ from the fifth furthest (a lone particle skidding ahead
    along the floor is spray, not the surge's front). ``gate`` > 0: the column first settles for
    that many seconds behind a frictionless static segment on its face (x = a), which is then
    removed; T counts from the removal (the column starts with its hydrostatic pressure, as the
    experiment's did, instead of from the lattice at rest without any)."""
    fluid = make_fluid(solver, backend, (0.0, 0.0, 16 * a, 2.5 * a))
    fluid.add_box((0.0, 0.5 * a, a, 2.5 * a))
    if gate > 0:
        wall = static_segment(fluid, (a, 0.0), (a, 2.5 * a))
        for _ in range(int(round(gate / DT))):
            fluid.step(DT)
        fluid.space.remove(wall)
        fluid.walls_changed()
    start = fluid.time
    scale = math.sqrt(2 * G / a)
    samples = []
    while (fluid.time - start) * scale < MARTIN_MOYCE_T[-1] + 0.3:
        fluid.step(DT)
        x = fluid.positions[:, 0]
        fifth = np.partition(x, len(x) - 5)[len(x) - 5] if len(x) >= 5 else x.min()
        samples.append(((fluid.time - start) * scale, (x.max() + fluid.radius) / a, (fifth + fluid.radius) / a))
    return np.array(samples)


def wall_climb(solver: str, backend: str, a: float = 120.0, seconds: float = 4.0) -> tuple[float, float]:
    """Highest water at the far wall of a 4a box after the impact, and the wall bump at the end,
    both / 2a."""
    length, height = 4 * a, 2.5 * a
    fluid = make_fluid(solver, backend, (0.0, 0.0, length, height))
    fluid.add_box((0.0, height - 2 * a, a, height))
    peak = 0.0
    bump = float("nan")
    for _ in range(int(round(seconds / DT))):
        fluid.step(DT)
        pos = fluid.positions
        if pos[:, 0].max() < length - 2 * S:
            continue  # the front has not reached the wall yet
        water = measured_density(fluid) >= 0.5 * fluid.definition.rest_density
        at_wall = water & (pos[:, 0] > length - 2 * S)
        if at_wall.any():
            peak = max(peak, height - pos[at_wall, 1].min() + fluid.radius)
    pos = fluid.positions
    water = measured_density(fluid) >= 0.5 * fluid.definition.rest_density
    at_wall = water & (pos[:, 0] > length - 2 * S)
    mid = water & (np.abs(pos[:, 0] - 0.5 * length) < S)
    if at_wall.any() and mid.any():
        bump = (pos[mid, 1].min() - pos[at_wall, 1].min()) / (2 * a)
    return peak / (2 * a), bump


STANDING = 30.0
"""px/s: a particle slower than this stands (one that fell a spacing moves at √(2gS) = 108 px/s)."""


def wall_columns(solver: str, backend: str, a: float = 120.0, start: float = 3.0,
                 stop: float = 8.0) -> tuple[float, int]:
    """Particles in columns one particle wide on the side walls of the 4a box after the dam
    break's impact, counted every frame from ``start`` to ``stop`` s: (mean, most). A particle
    counts when it lies on a side wall's line, no particle off the walls' and the floor's lines
    is within 1.5 spacings of it (water running up a wall is thicker than that) and it moves
    slower than ``STANDING`` (a sheet of spray sliding down the wall falls faster)."""
    length, height = 4 * a, 2.5 * a
    fluid = make_fluid(solver, backend, (0.0, 0.0, length, height))
    fluid.add_box((0.0, height - 2 * a, a, height))
    counts = []
    for _ in range(int(round(stop / DT))):
        fluid.step(DT)
        if fluid.time < start:
            continue
        pos = fluid.positions
        lo, hi = fluid.radius + 0.5, length - fluid.radius - 0.5
        floor_line = pos[:, 1] >= height - fluid.radius - 0.5
        on = ((pos[:, 0] < lo) | (pos[:, 0] > hi)) & ~floor_line
        off = ~on & ~floor_line
        if not on.any() or not off.any():
            counts.append(0)
            continue
        gap = np.hypot(pos[on, None, 0] - pos[None, off, 0], pos[on, None, 1] - pos[None, off, 1]).min(axis=1)
        still = np.hypot(*fluid.velocities[on].T) < STANDING
        counts.append(int(np.count_nonzero((gap > 1.5 * S) & still)))
    return float(np.mean(counts)), int(np.max(counts))


def dambreak_rows(solver: str, backend: str) -> list[Row]:
    samples = dam_break_front(solver, backend)
    z = np.interp(MARTIN_MOYCE_T, samples[:, 0], samples[:, 1])
    err = np.abs(z / MARTIN_MOYCE_Z - 1)
    worst = int(np.argmax(err))
    err5 = np.abs(np.interp(MARTIN_MOYCE_T, samples[:, 0], samples[:, 2]) / MARTIN_MOYCE_Z - 1)
    worst5 = int(np.argmax(err5))
    peak, bump = wall_climb(solver, backend)
    columns, most = wall_columns(solver, backend)
    return [
        Row("dam break a = 120 px", "max relative error of Z, T 0.83–9.24", "≤ 10 %",
            f"{_pct(err[worst])} at T = {MARTIN_MOYCE_T[worst]}", bool(err[worst] <= 0.10)),
        Row("dam break a = 120 px", "max relative error of Z, T 0.83–3.35", "",
            _pct(float(err[MARTIN_MOYCE_T <= 3.4].max()))),
        Row("dam break a = 120 px", "the same, Z from the 5th furthest particle", "",
            f"{_pct(err5[worst5])} at T = {MARTIN_MOYCE_T[worst5]}"),
        Row("dam break a = 120 px", "Z at T = 0.83 / 3.35 / 9.24 (MM 1.22 / 4.13 / 13.97)", "",
            f"{z[0]:.2f} / {z[4]:.2f} / {z[-1]:.2f}"),
        Row("dam break, 4a box", "highest water at the far wall / 2a", "", f"{peak:.2f}"),
        Row("dam break, 4a box", "at 4 s: wall height − mid height, / 2a", "≈ 0 (no climbing)",
            f"{bump:+.3f}"),
        Row("dam break, 4a box", "particles standing in one-wide columns on the side walls, 3–8 s: mean (most)",
            "mean ≤ 1 (no climbing)", f"{columns:.1f} ({most})", columns <= 1.0),
    ]


def dambreak_gate_rows(solver: str, backend: str) -> list[Row]:
    """``dambreak`` from the lattice at rest and from a column settled 1 s behind a gate: the
    relative error of Z at each of Martin & Moyce's T."""
    rows = []
    for gate in (0.0, 1.0):
        samples = dam_break_front(solver, backend, gate=gate)
        err = np.interp(MARTIN_MOYCE_T, samples[:, 0], samples[:, 1]) / MARTIN_MOYCE_Z - 1
        worst = int(np.argmax(np.abs(err)))
        start = "released at rest" if gate == 0 else f"settled {gate:.0f} s behind a gate"
        rows.append(Row(f"dam break a = 120 px, {start}", "max relative error of Z, T 0.83–9.24", "≤ 10 %",
                        f"{_pct(abs(err[worst]))} at T = {MARTIN_MOYCE_T[worst]}", bool(abs(err[worst]) <= 0.10)))
        rows.append(Row(f"dam break a = 120 px, {start}", "error of Z at each T, %", "",
                        " ".join(f"{100 * e:+.0f}" for e in err)))
    return rows


# -- scene: SPH corners --------------------------------------------------------------------------
def joint_speed_ratio(to_joint: np.ndarray, speed: np.ndarray) -> tuple[float, tuple[float, float]]:
    """The largest, over the joints, of the fastest particle's speed within 2 spacings of a joint
    over the fastest 2–6 spacings from it, in one frame: ``to_joint`` (n, joints) distances (px),
    ``speed`` (n,) px/s. Returns the ratio and its (near, ring) speeds; 0 where no joint has
    particles on both sides of 2 spacings."""
    ratio, worst = 0.0, (0.0, 0.0)
    for d in to_joint.T:
        by_joint, ring = speed[d < 2 * S], speed[(d >= 2 * S) & (d < 6 * S)]
        if len(by_joint) and len(ring) and by_joint.max() > ratio * ring.max():
            ratio, worst = float(by_joint.max() / ring.max()), (float(by_joint.max()), float(ring.max()))
    return ratio, worst


def corners(solver: str, backend: str, vee: float, settle_s: float = 3.0, watch_s: float = 1.0) -> dict:
    """A still pool in a tank of frictionless segments whose floor is a V ``vee`` px deep (0: a
    flat floor, square corners); returns the joints' largest speed ratio (``joint_speed_ratio``,
    over the frames) with its speeds, the corner and surrounding speeds, the substeps and the
    final mean compression."""
    width, margin = 40 * S, 30.0
    rows = 30
    floor = rows * S + vee + 6 * S  # the V's lowest point
    fluid = make_fluid(solver, backend, (-margin, -margin, width + margin, floor + margin))
    ends = floor - vee
    joints = np.array([[0.0, ends], [0.5 * width, floor], [width, ends]])
    for a, b in (((0.0, 0.0), (0.0, ends)), ((0.0, ends), (0.5 * width, floor)),
                 ((0.5 * width, floor), (width, ends)), ((width, ends), (width, 0.0))):
        static_segment(fluid, a, b)

    def below_floor(p):
        return p[:, 1] > ends + vee * (1 - np.abs(p[:, 0] - 0.5 * width) / (0.5 * width)) - 0.9 * fluid.radius

    fluid.add_box((0.0, ends - rows * S, width, floor), exclude=below_floor)
    for _ in range(int(round(settle_s / DT))):
        fluid.step(DT)
    corner_max, around = 0.0, []
    ratio, worst = 0.0, (0.0, 0.0)
    substeps = []
    for _ in range(int(round(watch_s / DT))):
        fluid.step(DT)
        substeps.append(fluid.last_substeps)
        pos = fluid.positions
        speed = np.hypot(*fluid.velocities.T)
        to_joint = np.hypot(pos[:, None, 0] - joints[None, :, 0], pos[:, None, 1] - joints[None, :, 1])
        dist = np.min(to_joint, axis=1)
        near = dist < 2 * S
        if near.any():
            corner_max = max(corner_max, float(speed[near].max()))
        ring = (dist >= 2 * S) & (dist < 6 * S)
        around.append(float(np.percentile(speed[ring], 95)))
        now, fastest = joint_speed_ratio(to_joint, speed)
        if now > ratio:
            ratio, worst = now, fastest
    mean_c, _ = compression(fluid)
    return {"corner": corner_max, "around": float(np.median(around)), "joint_ratio": ratio, "joint_worst": worst,
            "substeps": (min(substeps), max(substeps)), "mean": mean_c}


def corner_rows(solver: str, backend: str) -> list[Row]:
    rows = []
    for vee, name in ((0.0, "pool, square segment corners"), (60.0, "pool over a V floor, joints")):
        rows += _corner_rows(corners(solver, backend, vee), solver, name)
    return rows


def _corner_rows(m: dict, solver: str, name: str) -> list[Row]:
    lo, hi = m["substeps"]
    near, ring = m["joint_worst"]
    rows = [
        Row(name, "fastest within 2 s of a joint / fastest 2–6 s from it, same joint and frame (max)", "≤ 2",
            f"{m['joint_ratio']:.2f} ({near:.1f} / {ring:.1f} px/s)", m["joint_ratio"] <= 2),
        Row(name, "max speed within 2 s of a joint over the 1 s, px/s", "", f"{m['corner']:.1f}"),
        Row(name, "flow around: 95th pct speed 2–6 s from a joint, px/s (median over the 1 s)", "",
            f"{m['around']:.1f}"),
        Row(name, "substeps per frame (min–max over 1 s)", "", f"{lo}–{hi}"),
    ]
    if solver == "sph":
        rows.append(Row(name, "SPH defaults: mean compression settled", "≤ 3 %", _pct(m["mean"]),
                        m["mean"] <= 0.03))
    return rows


# -- scene: a heavy body on the floor --------------------------------------------------------------
def body_gap(solver: str, backend: str, seconds: float = 5.0, floor: str = "segments", shape: str = "box",
             density: float = 2.0, depth_spacings: int = 20) -> dict:
    """A body of ``density`` ρ0 released in a tank; returns its gap to the floor in spacings over
    the last second: mean and (min, max), and the box's mean tilt there (degrees; 0 for the
    ball): a box resting on one corner reads the gap under that corner. ``floor``: "segments" (the scene of the table: floor
    and side walls static segments on the world bounds), "bound" (the side walls only: the floor
    is the bound alone) or "inside" (the segments with the world bounds 30 px outside them);
    ``shape``: the box 48 × 24 px or a ball of radius 18 px; water ``depth_spacings`` deep."""
    width, depth = 60 * S, depth_spacings * S
    height = depth + 10 * S
    off = 30.0 if floor == "inside" else 0.0
    fluid = make_fluid(solver, backend, (-off, -off, width + off, height + off))
    walls = [((0.0, height), (width, height))] if floor != "bound" else []
    walls += [((0.0, 0.0), (0.0, height)), ((width, 0.0), (width, height))]
    for a, b in walls:
        static_segment(fluid, a, b)
    body = pymunk.Body()
    body.position = (0.5 * width, height - depth + 4 * S)
    if shape == "box":
        piece = pymunk.Poly.create_box(body, (8 * S, 4 * S))
    else:
        piece = pymunk.Circle(body, 3 * S)
    piece.density = density * fluid.definition.rest_density
    fluid.space.add(body, piece)
    fluid.add_box((0.0, height - depth, width, height))
    world = World(fluid.space, fluid=fluid)
    frames = int(round(seconds / DT))
    gaps, tilts = [], []
    for f in range(frames):
        world.step(DT)
        if f >= frames - int(round(1.0 / DT)):
            gaps.append((height - piece.cache_bb().top) / S)  # bb.top is the largest y: the bottom
            # The box's tilt from flat: its angle to the nearest quarter turn.
            tilts.append(abs(math.remainder(body.angle, 0.5 * math.pi)) if shape == "box" else 0.0)
    return {"gap": float(np.mean(gaps)), "range": (float(np.min(gaps)), float(np.max(gaps))),
            "tilt": math.degrees(float(np.mean(tilts)))}


REST_GAP = (-0.5, 1.0)
"""The rest gaps, in spacings, of a body resting within a spacing of the floor: on the particles'
film (up to 1) or on the floor itself, overlapping its collision skin by less than half a
spacing (a ball on a segment reads −0.03 to −0.06). A body that fell through the floor reads
hundreds of spacings below it, and fails."""


def _rests(gap: float) -> bool:
    return REST_GAP[0] <= gap <= REST_GAP[1]


def body_rows(solver: str, backend: str) -> list[Row]:
    m = body_gap(solver, backend)
    lo, hi = m["range"]
    return [Row("box 48 × 24 px, 2 ρ0, in water 20 s deep", "rest gap above the floor, spacings",
                "−0.5 … 1", f"{m['gap']:.2f} (last 1 s: {lo:.2f}–{hi:.2f}; tilt {m['tilt']:.1f}°)",
                _rests(m["gap"]))]


BODY_VARIANTS = (
    ("box 2 ρ0, the floor only the world bound", dict(floor="bound")),
    ("box 2 ρ0, tank 30 px inside the bounds", dict(floor="inside")),
    ("ball r = 18 px, 2 ρ0", dict(shape="ball")),
    ("ball r = 18 px, 2 ρ0, the floor only the world bound", dict(shape="ball", floor="bound")),
    ("box 1.5 ρ0", dict(density=1.5)),
    ("box 3 ρ0", dict(density=3.0)),
    ("box 4 ρ0", dict(density=4.0)),
    ("ball r = 18 px, 1.5 ρ0", dict(shape="ball", density=1.5)),
    ("box 2 ρ0, water 10 s deep", dict(depth_spacings=10)),
    ("box 2 ρ0, water 40 s deep", dict(depth_spacings=40)),
)
"""The ``bodies`` scene: the ``body`` scene with another floor, shape, density or depth."""


def body_variant_rows(solver: str, backend: str) -> list[Row]:
    rows = []
    for name, kw in BODY_VARIANTS:
        m = body_gap(solver, backend, **kw)
        lo, hi = m["range"]
        tilt = f"; tilt {m['tilt']:.1f}°" if kw.get("shape") != "ball" else ""
        rows.append(Row(name, "rest gap above the floor, spacings", "−0.5 … 1",
                        f"{m['gap']:.2f} (last 1 s: {lo:.2f}–{hi:.2f}{tilt})", _rests(m["gap"])))
    return rows


# -- scene: a body floating in water under oil -----------------------------------------------------
def interface_height(fluid: Fluid, light: int, heavy: int, strips) -> float:
    """The height (y) that best splits the particles of kinds ``light`` and ``heavy`` in the x
    ranges ``strips`` into ``light`` above and ``heavy`` below (most particles on their side)."""
    p, k = fluid.positions, fluid.kinds
    sel = np.zeros(len(p), dtype=bool)
    for lo, hi in strips:
        sel |= (p[:, 0] >= lo) & (p[:, 0] < hi)
    sel &= (k == light) | (k == heavy)
    order = np.argsort(p[sel, 1])
    y, up = p[sel, 1][order], (k[sel] == light)[order]
    # Splitting after the m-th highest particle: light ones above plus heavy ones below.
    right = np.concatenate(([0], np.cumsum(up))) + np.concatenate(([0], np.cumsum((~up)[::-1])))[::-1]
    m = int(np.argmax(right))
    return float(y[m - 1] if m == len(y) else (y[m] if m == 0 else 0.5 * (y[m - 1] + y[m])))


def body_in_layers(solver: str, backend: str, seconds: float = 8.0) -> dict:
    """A 0.9 ρ0 box in water under oil (module docstring): its bottom's depth below the interface
    (px) averaged over the second half of the run, (min, max), and the two-layer Archimedes depth."""
    width, height, water, oil = 240.0, 180.0, 72.0, 48.0
    box_w, box_h, rho_body, rho_oil = 72.0, 36.0, 0.9, 0.8
    space = pymunk.Space()
    space.gravity = (0.0, G)
    kinds = (FluidKind("water"), FluidKind("oil", density=rho_oil))
    fluid = Fluid(space, FluidDef(spacing=S, solver=solver, backend=backend, kinds=kinds, **OVERRIDES),
                  bounds=(0.0, 0.0, width, height))
    interface0 = height - water
    body = pymunk.Body()
    body.position = (0.5 * width, interface0 - 0.5 * box_h)
    box = pymunk.Poly.create_box(body, (box_w, box_h))
    box.density = rho_body * fluid.definition.rest_density
    box.friction = 0.5
    space.add(body, box)
    fluid.add_box((0.0, interface0, width, height), kind=0)
    fluid.add_box((0.0, interface0 - oil, width, interface0), kind=1)
    world = World(space, fluid=fluid)
    frames = int(round(seconds / DT))
    depths = []
    for f in range(frames):
        world.step(DT)
        if f >= frames // 2:
            level = interface_height(fluid, 1, 0, ((0.0, 50.0), (width - 50.0, width)))
            depths.append(body.position.y + 0.5 * box_h - level)
    theory = (rho_body - rho_oil) / (1.0 - rho_oil) * box_h
    return {"depth": float(np.mean(depths)), "range": (float(np.min(depths)), float(np.max(depths))),
            "theory": theory}


def layers_rows(solver: str, backend: str) -> list[Row]:
    scene = "box 72 × 36 px, 0.9 ρ0, in water under oil (0.8)"
    target = "bottom below the interface, px (two-layer Archimedes 18)"
    if solver == "dfsph":
        return [Row(scene, target, "within 1 spacing", "— (DFSPH takes kinds of density 1 only)")]
    m = body_in_layers(solver, backend)
    lo, hi = m["range"]
    error = (m["depth"] - m["theory"]) / S
    return [Row(scene, target, "within 1 spacing",
                f"{m['depth']:.1f} ({error:+.2f} spacings; last 4 s: {lo:.1f}–{hi:.1f})",
                abs(error) <= 1.0 if solver == "pbf" else None)]


# -- scene: speed -----------------------------------------------------------------------------------
def dam_break_frame_ms(solver: str, backend: str, n: int, warmup: int = 5,
                       frames: int = 40) -> tuple[float, float, int]:
    """Median ms per frame of frames ``warmup``…``warmup + frames`` of a dam break of ~n
    particles: this thread's CPU time (what other processes on a shared machine disturb least)
    and wall time; and the particle count."""
    a = S * math.sqrt(n / 2)
    fluid = make_fluid(solver, backend, (0.0, 0.0, 4 * a, 2.5 * a))
    fluid.add_box((0.0, 0.5 * a, a, 2.5 * a))
    for _ in range(warmup):
        fluid.step(DT)
    cpu, wall = [], []
    for _ in range(frames):
        c0, t0 = time.thread_time(), time.perf_counter()
        fluid.step(DT)
        cpu.append(time.thread_time() - c0)
        wall.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(cpu)), 1e3 * float(np.median(wall)), fluid.count


def speed_rows(solver: str, backend: str) -> list[Row]:
    dam_break_frame_ms(solver, "numba", 2000, warmup=2, frames=2)  # compile outside the timing
    sizes, ms = [], []
    rows = []
    limits = {10_000: 8.0, 20_000: 16.7}
    for n in (10_000, 20_000, 40_000):
        t, wall, count = dam_break_frame_ms(solver, "numba", n)
        sizes.append(count)
        ms.append(t)
        limit = limits.get(n)
        rows.append(Row(f"dam break {count} particles, numba", "CPU ms per frame (median, frames 5–45)",
                        f"≤ {limit}" if limit else "", f"{t:.1f} (wall {wall:.1f})",
                        t <= limit if limit else None))
    exponent = float(np.polyfit(np.log(sizes), np.log(ms), 1)[0])
    rows.append(Row("dam break 10k–40k, numba", "scaling exponent p, t ∝ nᵖ", "", f"{exponent:.2f}"))
    t_np, wall, count = dam_break_frame_ms(solver, "numpy", 10_000)
    ratio = t_np / ms[0]
    rows.append(Row(f"dam break {count} particles, numpy", "CPU ms per frame / numba's", "≤ 3",
                    f"{t_np:.1f} ms (wall {wall:.1f}), × {ratio:.2f}", ratio <= 3.0))
    return rows


# -- scene: free flight -------------------------------------------------------------------------
def _disc(solver: str, backend: str, radius: float = 60.0) -> tuple[Fluid, np.ndarray]:
    fluid = make_fluid(solver, backend, (0.0, 0.0, 2000.0, 2000.0), gravity=0.0)
    fluid.add_circle((1000.0, 1000.0), radius)
    return fluid, np.array(fluid.positions) - np.array([1000.0, 1000.0])


def squeeze(solver: str, backend: str, seconds: float = 3.0, inward: float = 100.0,
            radius: float = 60.0) -> tuple[float, float, float | None]:
    """Max one-frame kinetic energy rise / E0, the largest energy after the first minimum / E0,
    and for SPH the max one-frame rise of its kinetic plus internal energy / their start
    (``tests/test_sph_energy.total_energy``; None for the other solvers)."""
    fluid, rel = _disc(solver, backend, radius)
    fluid.add_velocity(-inward * rel / radius)
    total_energy = None
    if solver == "sph":
        sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
        from tests.test_sph_energy import total_energy
    e0 = fluid.kinetic_energy()
    energies = [e0]
    totals = [total_energy(fluid)] if total_energy else []
    for _ in range(int(round(seconds / DT))):
        fluid.step(DT)
        energies.append(fluid.kinetic_energy())
        if total_energy:
            totals.append(total_energy(fluid))
    e = np.array(energies) / e0
    first_min = int(np.argmax(np.diff(e) > 0)) if np.any(np.diff(e) > 0) else len(e) - 1
    total_rise = float(np.diff(np.array(totals) / totals[0]).max()) if totals else None
    return float(np.diff(e).max()), float(e[first_min:].max()), total_rise


def spin(solver: str, backend: str, seconds: float = 10.0, omega: float = 0.8) -> tuple[float, float, bool]:
    """Momentum drift / Σ m|v0|, L(end)/L(0) about the centre of mass, and whether any particle
    touched a wall (which would void both)."""
    fluid, rel = _disc(solver, backend)
    v = np.array([20.0, -10.0]) + omega * np.stack((-rel[:, 1], rel[:, 0]), axis=1)
    fluid.add_velocity(v)

    def angular() -> float:
        p = fluid.positions - fluid.positions.mean(axis=0)
        u = fluid.velocities - fluid.velocities.mean(axis=0)
        return fluid.mass * float((p[:, 0] * u[:, 1] - p[:, 1] * u[:, 0]).sum())

    p0 = fluid.momentum()
    scale = fluid.mass * float(np.hypot(*fluid.velocities.T).sum())
    l0 = angular()
    drift = 0.0
    touched = False
    for _ in range(int(round(seconds / DT))):
        fluid.step(DT)
        drift = max(drift, float(np.abs(fluid.momentum() - p0).max()) / scale)
        touched |= bool(fluid.wall_contacts.any())
    return drift, angular() / l0, touched


def freeflight_rows(solver: str, backend: str) -> list[Row]:
    rise, rebound, total_rise = squeeze(solver, backend)
    drift, kept, touched = spin(solver, backend)
    note = " (touched a wall!)" if touched else ""
    sph_rows = [] if total_rise is None else [
        Row("squeezed disc, v = −100·r/R px/s", "SPH: max one-frame rise of kinetic + internal energy / E",
            "≤ 0", f"{total_rise:+.2e}", total_rise <= 1e-12)]
    return [
        Row("squeezed disc, v = −100·r/R px/s", "max one-frame KE rise / E0", "≤ 0",
            f"{rise:+.2e}", rise <= 1e-12),
        Row("squeezed disc, v = −100·r/R px/s", "largest KE after its first minimum / E0", "",
            f"{rebound:.3f}"),
        *sph_rows,
        Row("spinning disc, 10 s", "momentum drift / Σ m·speed0", "≤ 1e-9", f"{drift:.1e}{note}",
            drift <= 1e-9 and not touched),
        Row("spinning disc, 10 s", "angular momentum kept L(10 s)/L(0)", "≥ 0.98",
            f"{kept:.3f}{note}", kept >= 0.98 and not touched),
    ]


SCENES = {
    "slosh": slosh_rows,
    "torricelli": torricelli_rows,
    "tank": tank_rows,
    "dambreak": dambreak_rows,
    "freeflight": freeflight_rows,
    "corners": corner_rows,
    "body": body_rows,
    "layers": layers_rows,
}
"""Scenes run by default, in table order."""
EXTRA = {"speed": speed_rows, "slosh3": slosh_amplitude_rows, "slosh_modes": slosh_mode_rows,
         "bodies": body_variant_rows,
         "dambreak_gate": dambreak_gate_rows}
"""Scenes run only when named with ``--only`` (timings want a quiet machine; ``slosh3`` is
``slosh`` at three amplitudes; ``bodies`` is ``body`` in ten variants)."""


def format_table(rows: list[tuple[str, Row]]) -> str:
    """A markdown table: one line per (scene, target), one column per solver holding the
    measured value and pass / FAIL / report."""
    solvers = list(dict.fromkeys(solver for solver, _ in rows))
    lines: dict[tuple[str, str, str], dict[str, str]] = {}
    for solver, r in rows:
        verdict = "report" if r.passed is None else ("pass" if r.passed else "**FAIL**")
        lines.setdefault((r.scene, r.target, r.required), {})[solver] = f"{r.measured} {verdict}"
    head = ("scene", "target", "required", *solvers)
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for key, cells in lines.items():
        out.append("| " + " | ".join((*key, *(cells.get(s, "—") for s in solvers))) + " |")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--solver", choices=("pbf", "sph", "dfsph", "all"), default="all")
    parser.add_argument("--only", choices=sorted(SCENES | EXTRA), help="run one scene")
    parser.add_argument("--backend", choices=("numpy", "numba"), default="numba")
    parser.add_argument("--set", type=_override, action="append", default=[], metavar="FIELD=VALUE",
                        help="override a FluidDef field in every scene (repeatable), e.g. --set iterations=6")
    args = parser.parse_args(argv)
    OVERRIDES.update(dict(args.set))
    solvers = ("pbf", "sph", "dfsph") if args.solver == "all" else (args.solver,)
    names = [args.only] if args.only else list(SCENES)
    rows = []
    for name in names:
        for solver in solvers:
            t0 = time.perf_counter()
            got = (SCENES | EXTRA)[name](solver, args.backend)
            print(f"# {name} / {solver}: {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)
            rows += [(solver, r) for r in got]
    print(format_table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
