"""Per-kind surface tension: a fluid kind's cohesion and curvature forces, for every solver.

After Akinci, Akinci & Teschner 2013, "Versatile surface tension and adhesion for SPH fluids"
(eq. 1–6), in two dimensions, with particle volumes in place of masses. Each substep every pair
of particles closer than h whose kinds both have a tension γ > 0 exchanges a force made of two
parts:

    cohesion   a_ij^coh  = −γ_ij V C(r) r̂_ij                              (eq. 1)
    curvature  a_ij^curv = −γ_ij β (n_i − n_j)                            (eq. 4)
    a_i ← a_i + K_ij (a_ij^coh + a_ij^curv) / h²,  a_j ← a_j − the same   (eq. 6)
    Δv = a Δt

with r̂_ij = (x_i − x_j)/r, V = m/ρ0 a particle's rest volume (units²), K_ij = 2ρ0/(ρ_i + ρ_j)
(it makes up for the neighbours a surface particle lacks), and γ_ij = min(γ_i, γ_j): a tensile
kind does not cling to a kind without tension (to water it is immiscible), and wall particles
take part only when their own kind has a tension. The cohesion spline (eq. 2)

    C(r) = c (h − r)³ r³               h/2 < r ≤ h
    C(r) = c (2 (h − r)³ r³ − h⁶/64)   0 < r ≤ h/2

attracts at the surface's range and repels below r ≈ 0.23 h; c = 1/(2π h⁸ I), I = ∫₀¹ q f(q) dq,
makes ∫ C dA = 1 over the plane (units⁻²; eq. 2's 32/(π h⁹) is the 3D constant). The normals are
h times the gradient of the colour field (eq. 5), which points into the fluid, over the tensile
neighbours only:

    n_i = h Σ_j (m/ρ_j) ∇W_spiky(x_i − x_j)     (dimensionless; ≈ 0 inside, ~1 at the surface)

The paper weighs the two terms in SI units of water, where cohesion (m_j C ~ ρ0) outweighs
curvature (dimensionless) about twentyfold; here both are dimensionless and the curvature term
carries β = ``CURVATURE_WEIGHT`` = 0.1. Measured on a 120 px square in zero gravity at
γ = 10⁶ (PBF): β = 0 (cohesion alone) rounds it slowly (circularity 0.949 at 2 s), 0.05–0.2 reach
0.95–0.98 within 0.33 s and stay there, 0.5 lets the curvature term's outward push at the surface
hold it at 0.86–0.92, and the opposite sign of the normals blows the blob apart.

Units: γ (``FluidKind.tension``) is in px³/s², the units of a 2D surface tension per unit rest
density (σ/ρ0); the acceleration scale at the particle size is γ/h² (px/s²). The surface tension
it makes is measured from a free drop's mode-2 oscillation (Rayleigh, 2D: ω² = 6σ/(ρR³)),
kicked with the mode's own flow (``benchmarks/tension_calibration.py``): σ ≈ 0.12 ρ0 γ
(0.10–0.15 for γ from 3·10⁵ to 5·10⁶ and R from 30 to 60 px, PBF defaults), and σ measured at
one radius predicts the frequency at another by ω ∝ R^(−3/2) within 3–11 %. Both terms are pair forces, equal and
opposite: total momentum is conserved to rounding and the centre of mass of a free blob does not
move. With kinds of different density (``FluidKind.density``, w_i = m0/m_i) each pair's velocity
change is split by inverse mass, Δv_i = 2 w_i/(w_i + w_j) a_ij Δt and Δv_j = −2 w_j/(w_i + w_j)
a_ij Δt: the momenta m_i Δv_i and m_j Δv_j are equal and opposite and the pair's relative velocity
changes as between equal masses (so γ stays σ/ρ of the kind, whatever its density; ``pbf``'s XSPH
splits its exchange the same way).

Where: PBF applies it as an external force, on the predicted velocity and position before the
density solve (``pipeline.predicted_tension``), SPH and DFSPH on the velocity the substep ends
with (``pipeline.kind_tension``).

Stability: the step is explicit, once per substep. A disc at rest stays bounded while the
stiffness number γ Δt²/h³ is ≤ 0.1 and blows apart by 0.2 (PBF at the default spacing; with the
force after the solve, spacings 4 and 6 px and 4 and 8 substeps agreed, growth from 0.15–0.17), so
each substep uses min(γ, ``MAX_STIFFNESS`` h³/Δt²) with ``MAX_STIFFNESS`` = 0.05: 5·10⁶ px³/s² at
the default spacing and 1/60 s frames of 4 substeps, the top of ``TENSION``'s range (at spacing 4
that range's top is held at 0.05 and a disc stays at 20 px/s). A resting drop keeps a little motion
of its own, the force and the density solve trading a little each substep (rms, default spacing):
PBF 3 px/s at γ = 10⁵, 11 at 10⁶, 24 at 5·10⁶; SPH 3 and 15.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numpy.polynomial import polynomial as P

from liquidplay.fluid.scatter import pair_difference, sum_at

__all__ = ["CURVATURE_WEIGHT", "KindTension", "MAX_STIFFNESS", "cohesion", "cohesion_scale", "tension_forces",
           "tension_forces_loop"]

CURVATURE_WEIGHT = 0.1
"""β, the curvature term's weight against cohesion (dimensionless; module docstring)."""

MAX_STIFFNESS = 0.05
"""Largest γ Δt² / h³ the explicit step is given (dimensionless; module docstring)."""


@lru_cache(maxsize=None)
def _cohesion_integral() -> float:
    """I = ∫₀¹ q f(q) dq of the cohesion spline's shape f(q) = C(qh)/(c h⁶) (dimensionless)."""
    outer = P.polymul(P.polypow([1.0, -1.0], 3), [0.0, 0.0, 0.0, 1.0])  # (1 − q)³ q³
    inner = P.polysub(2.0 * outer, [1.0 / 64.0])
    big = P.polyint(P.polymul(outer, [0.0, 1.0]))
    small = P.polyint(P.polymul(inner, [0.0, 1.0]))
    return float(P.polyval(1.0, big) - P.polyval(0.5, big) + P.polyval(0.5, small) - P.polyval(0.0, small))


def cohesion_scale(h: float) -> float:
    """c of the cohesion spline (units⁻⁸): ∫ C(r) dA = 1 over the plane."""
    return 1.0 / (2.0 * math.pi * h**8 * _cohesion_integral())


def cohesion(r: np.ndarray, h: float) -> np.ndarray:
    """Akinci's cohesion spline C(r) (eq. 2, 2D normalisation; units⁻²), 0 at r = 0 and r ≥ h."""
    r = np.asarray(r, dtype=float)
    q = np.clip(h - r, 0.0, None) ** 3 * r**3
    out = np.where(2.0 * r > h, q, 2.0 * q - h**6 / 64.0)
    return cohesion_scale(h) * np.where((r > 0) & (r < h), out, 0.0)


def tension_forces(v: np.ndarray, z: np.ndarray, rho: np.ndarray, i: np.ndarray, j: np.ndarray,
                   gamma: np.ndarray, h: float, mass: float, rho0: float, dt: float,
                   inv_mass: np.ndarray | None = None) -> np.ndarray:
    """Velocities ``v`` (complex units/s) after Δt = ``dt`` of the tension forces (module
    docstring) between particles at ``z`` (complex units) of densities ``rho``; ``i, j``: unique
    pairs whose particles are both tensile, ``gamma`` (n,) each particle's γ (units³/s²),
    ``inv_mass`` (n,) w = m0/m, or None (every particle m0): each pair's change is then split by
    inverse mass. The numpy reference of ``tension_forces_loop``."""
    n = len(v)
    if len(i) == 0:
        return v
    dz = z.take(i) - z.take(j)
    r = np.abs(dz)
    apart = r > 1e-9  # coincident particles have no direction: they exchange nothing
    u = np.where(apart, dz / np.where(apart, r, 1.0), 0.0)
    grad = (30.0 / (math.pi * h**5)) * np.clip(h - r, 0.0, None) ** 2 * apart
    # n_i += h V_j ∇W(x_i − x_j) = −h V_j |∇W| r̂_ij, and n_j += h V_i |∇W| r̂_ij.
    gi = (h * mass) * grad / rho.take(j) * u
    gj = (h * mass) * grad / rho.take(i) * u
    normal = _normals(i, j, gi, gj, n)
    k = (2.0 * rho0) * np.minimum(gamma.take(i), gamma.take(j)) / ((rho.take(i) + rho.take(j)) * h * h)
    f = k * ((mass / rho0) * cohesion(r, h) * u + CURVATURE_WEIGHT * (normal.take(i) - normal.take(j)))
    dv = -dt * f
    if inv_mass is not None:
        dv *= 2.0 / (inv_mass.take(i) + inv_mass.take(j))
        return v + inv_mass * (pair_difference(i, j, dv.real, n) + 1j * pair_difference(i, j, dv.imag, n))
    return v + (pair_difference(i, j, dv.real, n) + 1j * pair_difference(i, j, dv.imag, n))


def _normals(i, j, gi, gj, n):
    """n_i = Σ gj over the pairs (·, i) − Σ gi over the pairs (i, ·) (complex, dimensionless)."""
    return (sum_at(j, gj.real, n) - sum_at(i, gi.real, n)) + 1j * (sum_at(j, gj.imag, n) - sum_at(i, gi.imag, n))


def tension_forces_loop(v, z, rho, i, j, gamma, h, mass, rho0, dt, c, beta, inv_mass):
    """``tension_forces`` as two loops over the pairs, for numba: the normals (keeping each pair's
    distance and direction), then the forces; ``c``: ``cohesion_scale(h)``, ``beta``:
    ``CURVATURE_WEIGHT``, ``inv_mass``: (n,) w = m0/m or None (numba then compiles the loop
    without the split by inverse mass). Returns new velocities (complex). Real arithmetic on x
    and y throughout:
    1.5× faster than complex numbers (5,000 particles, 26,600 pairs: 0.33 against 0.51 ms)."""
    n = v.shape[0]
    m_pairs = i.shape[0]
    out = v.copy()
    if m_pairs == 0:
        return out
    cg = 30.0 / (math.pi * h**5)
    h6 = h**6 / 64.0
    x = z.real.copy()
    y = z.imag.copy()
    nx = np.zeros(n)
    ny = np.zeros(n)
    ux = np.empty(m_pairs)
    uy = np.empty(m_pairs)
    rr = np.empty(m_pairs)
    for m in range(m_pairs):
        a = i[m]
        b = j[m]
        dx = x[a] - x[b]
        dy = y[a] - y[b]
        r = math.sqrt(dx * dx + dy * dy)
        rr[m] = r
        if r <= 1e-9:
            ux[m] = 0.0
            uy[m] = 0.0
            continue
        dx /= r
        dy /= r
        ux[m] = dx
        uy[m] = dy
        if r >= h:
            continue
        g = cg * (h - r) * (h - r) * (h * mass)
        ga = g / rho[b]
        gb = g / rho[a]
        nx[a] -= ga * dx
        ny[a] -= ga * dy
        nx[b] += gb * dx
        ny[b] += gb * dy
    volume = mass / rho0
    dvx = np.zeros(n)
    dvy = np.zeros(n)
    for m in range(m_pairs):
        r = rr[m]
        if r <= 1e-9:
            continue
        a = i[m]
        b = j[m]
        ga = gamma[a] if gamma[a] < gamma[b] else gamma[b]
        k = (2.0 * rho0) * ga / ((rho[a] + rho[b]) * h * h)
        coh = 0.0
        if r < h:
            q = (h - r) * (h - r) * (h - r) * r * r * r
            coh = c * (q if 2.0 * r > h else 2.0 * q - h6)
        fx = dt * k * (volume * coh * ux[m] + beta * (nx[a] - nx[b]))
        fy = dt * k * (volume * coh * uy[m] + beta * (ny[a] - ny[b]))
        if inv_mass is not None:
            split = 2.0 / (inv_mass[a] + inv_mass[b])
            fx *= split
            fy *= split
        dvx[a] -= fx
        dvy[a] -= fy
        dvx[b] += fx
        dvy[b] += fy
    if inv_mass is not None:
        for t in range(n):
            out[t] += complex(inv_mass[t] * dvx[t], inv_mass[t] * dvy[t])
        return out
    for t in range(n):
        out[t] += complex(dvx[t], dvy[t])
    return out


class KindTension:
    """The per-kind tension table of a fluid and its pass (``apply``); free when no particle of a
    tensile kind exists (``present`` is then False: the fluid sets it when it adds or converts
    particles of a tensile kind, and the pass clears it when it finds none)."""

    def __init__(self, kinds, h: float, mass: float, rho0: float) -> None:
        self.kind_gamma = np.array([k.tension for k in kinds], dtype=float)
        self.present = False
        self.h, self.mass, self.rho0 = h, mass, rho0
        self.scale = cohesion_scale(h)

    def note_kind(self, kind: int) -> None:
        """Particles of ``kind`` were added or made: the pass runs if that kind is tensile."""
        if self.kind_gamma[kind] > 0:
            self.present = True

    def apply(self, v: np.ndarray, z: np.ndarray, rho: np.ndarray, kinds: np.ndarray, i: np.ndarray,
              j: np.ndarray, dt: float, backend, inv_mass: np.ndarray | None = None) -> np.ndarray:
        """The velocities after Δt = ``dt`` of each kind's tension (``v`` unchanged when no
        particle is tensile). ``i, j``: the substep's pairs closer than h, in the order of ``z``;
        ``backend`` resolves the compiled loop (or None: the numpy reference); ``inv_mass`` (n,)
        m0/m of each particle, or None while every particle has m0."""
        if not self.present or len(i) == 0:
            return v
        gamma = self.kind_gamma.take(kinds)
        if not gamma.any():
            self.present = False
            return v
        gamma = np.minimum(gamma, MAX_STIFFNESS * self.h**3 / (dt * dt))
        if not gamma.all():
            # Only pairs of two tensile particles take part; the rest are dropped first.
            keep = np.flatnonzero((gamma.take(i) > 0) & (gamma.take(j) > 0))
            i, j = i.take(keep), j.take(keep)
        loop = backend.kernel(tension_forces_loop)
        if loop is not None:
            return loop(v, z, rho, i, j, gamma, self.h, self.mass, self.rho0, dt, self.scale,
                        CURVATURE_WEIGHT, inv_mass)
        return tension_forces(v, z, rho, i, j, gamma, self.h, self.mass, self.rho0, dt, inv_mass)
