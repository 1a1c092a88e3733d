"""PBF's compression-rate projection: velocities that do not close in where the water is full.

PBF makes each substep's velocity from the position change, v = (p − x)/Δt, and its density
constraint acts only on compression, so particles with few neighbours — the free surface — may
approach and overlap until the constraint shoves them apart again: the surface layer becomes a
gas of particles bouncing off each other, and a wave's energy leaks into it. XSPH smoothing
(``FluidDef.xsph``) damps that gas, and the wave with it: a sloshing tank keeps 0.70 of its
amplitude per period at c = 0.05 and 0.68 with XSPH on the sparse particles alone.

This pass (``FluidDef.velocity_iterations`` Jacobi steps per substep, off at 0) removes the
closing-in instead: the velocity field's compression rate, as the divergence-free solve of DFSPH
does (Bender & Koschier 2015, §4: Dρ/Dt = 0 through a pressure-like multiplier per particle),
written with PBF's own constraint gradients (Macklin & Müller 2013, eq. 8–12) one time level up,
on velocities instead of positions:

    C_i  = (1/ρ0) Σ_j m (v_i − v_j)·∇W_spiky(p_i − p_j)           (= Dρ_i/Dt / ρ0, 1/s)
    λ_i  = −max(C_i, 0) / (Σ_k |∇_k C_i|² + ε)                     (as PBF's eq. 11)
    Δv_i = (m/ρ0) Σ_j (λ_i + λ_j) ∇W_spiky(p_i − p_j)              (as PBF's eq. 12)

Only compression is corrected (C clamped at 0): particles may always move apart, so a splash is
never held back. Each pair exchanges equal and opposite velocity changes along the line between
its particles, so linear and angular momentum are conserved exactly, a rigid motion (C = 0) is
left alone, and kinetic energy only falls. Kinds of different density (``FluidKind.density``,
w_i = m0/m_i) are weighted as in ``pbf``'s density solve (Macklin et al. 2014, §7.1), C_i staying
the number density's rate:

    λ_i  = −max(C_i, 0) / (w_i |∇_i C_i|² + Σ_j w_j |∇_j C_i|² + ε)
    Δv_i = w_i (m/ρ0) Σ_j (λ_i + λ_j) ∇W_spiky(p_i − p_j)

so the pair's momenta m_i Δv_i stay equal and opposite and a light particle gives way more than a
heavy one. ε is PBF's relaxation; the
gradients are taken at the substep's projected positions.

A particle whose neighbours lie almost on one line (the spread ratio below under ``SPREAD``) is
left out: correcting it would stand a one-particle-wide stack of particles up a vertical wall as
a rigid pillar. With one step and XSPH 0.01 the slosh keeps 0.76–0.81 per period at 4–6 % of
the depth (the defaults 0.65–0.71; ``benchmarks/RESULTS.md``), its period 2.6–4.2 % short;
the price is a livelier surface and one to three more pair passes a substep. With XSPH smoothing
the bulk harder and the surface hardly (``FluidDef.xsph=0.1, xsph_surface=0.05``) still water is
stiller than at the defaults and the slosh keeps 0.80–0.81, but its period is 4 % short.

SPH uses the same projection on its new velocity before it moves the particles
(``FluidDef.sph_velocity_iterations``, ``pipeline.sph_compression``): weakly compressible water
stores a squeeze's kinetic energy in its equation of state and gives it back, and the projection
dissipates it instead. There it corrects only particles inside the water (``inside``: the free
surface is left to the equation of state), under-relaxed (``omega``), and repeats its steps only
while the compression rate left is above a tolerance (``limit``): calm water takes one step, an
impact up to the cap.
"""

from __future__ import annotations

import math

import numpy as np

from liquidplay.fluid.scatter import pair_difference, pair_total, squared_length, sum_at

__all__ = ["SPREAD", "project_compression", "project_compression_loop", "spread_ratio"]

SPREAD = 0.35
"""The smallest ratio of the two eigenvalues (small/large) of a particle's neighbourhood moment
Σ_j W_poly6(r_ij) r_ij r_ijᵀ at which the projection acts on it, dimensionless: 1 for neighbours
all round (the bulk), ≈ 0.3–0.6 at a free surface, ≈ 0 for a line of particles. Measured on a
dam break in a 4a box (``benchmarks/fluid_targets.py``'s wall-climb scene): at 0 the water
stands 0.6–0.9 of the column height higher at the walls than mid-tank for seconds; at 0.2–0.35
the walls are level with the rest of the slosh."""


def spread_ratio(mxx: np.ndarray, myy: np.ndarray, mxy: np.ndarray) -> np.ndarray:
    """Small over large eigenvalue of the symmetric 2×2 moments (mxx, mxy; mxy, myy); 0 where
    both vanish (a particle without neighbours)."""
    half = 0.5 * (mxx + myy)
    disc = np.sqrt(np.maximum(half * half - (mxx * myy - mxy * mxy), 0.0))
    hi = half + disc
    return np.divide(half - disc, hi, out=np.zeros_like(hi), where=hi > 0.0)


def project_compression(v: np.ndarray, z: np.ndarray, i: np.ndarray, j: np.ndarray, h: float, mass: float,
                        rho0: float, relaxation: float, grad_ref: float, iterations: int,
                        inv_mass: np.ndarray | None = None, limit: float = 0.0, inside: np.ndarray | None = None,
                        omega: float = 1.0) -> np.ndarray:
    """``iterations`` Jacobi steps of the compression-rate projection (module docstring) of the
    velocities ``v`` (complex px/s) at positions ``z`` (complex px) over the pairs ``i < j``;
    ``relaxation`` (ε) is dimensionless, scaled by ``grad_ref`` as PBF's is; ``inv_mass`` (n,)
    w = m0/m, or None (every particle m0): the mass-weighted steps. ``limit`` (1/s, > 0): after
    the first step, stop before any step at which the compression rate to correct, Σ max(C_i, 0)
    over the particles it acts on, is at most ``limit`` · n; 0 runs every step. ``inside`` (n,)
    bool: only those particles are corrected (None: all but the line-like ones). ``omega``
    (dimensionless, (0, 1]) scales each step's multipliers (under-relaxed Jacobi). Returns new
    velocities (``v`` is not modified). The scatters are real sums (``scatter.sum_at``), one per
    component."""
    n = len(v)
    if iterations <= 0 or len(i) == 0:
        return v
    dz = z.take(i) - z.take(j)
    dx, dy = dz.real, dz.imag
    r2 = squared_length(dz)
    r = np.sqrt(r2)
    s = np.maximum(h - r, 0.0)
    s *= s
    # The pair's spiky gradient without its constant, (h − r)² (p_i − p_j)/r; none where r = 0
    # (coincident particles: the density solve has already parted them).
    f = np.divide(s, r, out=np.zeros_like(r), where=r > 0.0)
    gx, gy = dx * f, dy * f
    k = (mass / rho0) * (-30.0 / (math.pi * h**5))
    ref = grad_ref * (mass / rho0) ** 2
    sx, sy = pair_difference(i, j, gx, n), pair_difference(i, j, gy, n)
    if inv_mass is None:
        denom = sx * sx + sy * sy + pair_total(i, j, s * s, n)
    else:
        # w_i |∇_i C_i|² + Σ_j w_j |∇_j C_i|²: each neighbour's share carries its own w.
        s4 = s * s
        denom = (sx * sx + sy * sy) * inv_mass + sum_at(i, s4 * inv_mass.take(j), n) + sum_at(j, s4 * inv_mass.take(i), n)
    denom *= k
    denom += relaxation * ref / k
    w = np.maximum(h * h - r2, 0.0) ** 3
    spread = spread_ratio(pair_total(i, j, w * dx * dx, n), pair_total(i, j, w * dy * dy, n),
                          pair_total(i, j, w * dx * dy, n))
    acts = spread >= SPREAD
    if inside is not None:
        acts &= inside
    vx, vy = v.real.copy(), v.imag.copy()
    for step in range(iterations):
        rate = pair_total(i, j, (vx.take(i) - vx.take(j)) * gx + (vy.take(i) - vy.take(j)) * gy, n)
        rate *= k
        lam = np.maximum(rate, 0.0)
        lam *= acts
        if step > 0 and limit > 0.0 and lam.sum() <= limit * n:
            break
        lam /= denom
        if omega != 1.0:
            lam *= omega
        f = lam.take(i) + lam.take(j)
        f = -f
        if inv_mass is None:
            vx += pair_difference(i, j, f * gx, n)
            vy += pair_difference(i, j, f * gy, n)
        else:
            vx += inv_mass * pair_difference(i, j, f * gx, n)
            vy += inv_mass * pair_difference(i, j, f * gy, n)
    return vx + 1j * vy


def project_compression_loop(v, z, pi, pj, h, mass, rho0, relaxation, grad_ref, iterations, inv_mass, limit=0.0,
                             inside=None, omega=1.0):
    """The compiled twin of ``project_compression``: the same sums in pair order (``inv_mass`` or
    ``inside`` None: numba compiles it without them)."""
    n = v.shape[0]
    npairs = pi.shape[0]
    out = v.copy()
    if iterations <= 0 or npairs == 0:
        return out
    k = (mass / rho0) * (-30.0 / (math.pi * h**5))
    ref = grad_ref * (mass / rho0) ** 2
    h2 = h * h
    gx = np.empty(npairs)
    gy = np.empty(npairs)
    sumx = np.zeros(n)
    sumy = np.zeros(n)
    g4 = np.zeros(n)
    mxx = np.zeros(n)
    myy = np.zeros(n)
    mxy = np.zeros(n)
    rate = np.zeros(n)  # the first step's rate, summed in this pass (it needs only the gradients)
    for m in range(npairs):
        a = pi[m]
        b = pj[m]
        dx = z[a].real - z[b].real
        dy = z[a].imag - z[b].imag
        r2 = dx * dx + dy * dy
        q = h2 - r2
        if q > 0.0:
            w = q * q * q
            mxx[a] += w * dx * dx
            mxx[b] += w * dx * dx
            myy[a] += w * dy * dy
            myy[b] += w * dy * dy
            mxy[a] += w * dx * dy
            mxy[b] += w * dx * dy
        r = math.sqrt(r2)
        s = h - r
        if s < 0.0:
            s = 0.0
        s *= s
        f = s / r if r > 0.0 else 0.0
        gx[m] = dx * f
        gy[m] = dy * f
        c = (v[a].real - v[b].real) * gx[m] + (v[a].imag - v[b].imag) * gy[m]
        rate[a] += c
        rate[b] += c
        sumx[a] += gx[m]
        sumy[a] += gy[m]
        sumx[b] -= gx[m]
        sumy[b] -= gy[m]
        if inv_mass is not None:
            g4[a] += s * s * inv_mass[b]
            g4[b] += s * s * inv_mass[a]
        else:
            g4[a] += s * s
            g4[b] += s * s
    denom = np.empty(n)
    acts = np.empty(n, dtype=np.bool_)
    for a in range(n):
        own = sumx[a] * sumx[a] + sumy[a] * sumy[a]
        if inv_mass is not None:
            own *= inv_mass[a]
        denom[a] = (own + g4[a]) * k + relaxation * ref / k
        half = 0.5 * (mxx[a] + myy[a])
        disc = math.sqrt(max(half * half - (mxx[a] * myy[a] - mxy[a] * mxy[a]), 0.0))
        hi = half + disc
        acts[a] = hi > 0.0 and (half - disc) / hi >= SPREAD and (inside is None or inside[a])
    vx = np.empty(n)
    vy = np.empty(n)
    for a in range(n):
        vx[a] = out[a].real
        vy[a] = out[a].imag
    lam = np.empty(n)
    for step in range(iterations):
        if step > 0:
            rate[:] = 0.0
            for m in range(npairs):
                a = pi[m]
                b = pj[m]
                c = (vx[a] - vx[b]) * gx[m] + (vy[a] - vy[b]) * gy[m]
                rate[a] += c
                rate[b] += c
        total = 0.0
        for a in range(n):
            c = rate[a] * k
            if c > 0.0 and acts[a]:
                lam[a] = c / denom[a]
                total += c
            else:
                lam[a] = 0.0
        if step > 0 and limit > 0.0 and total <= limit * n:
            break
        if omega != 1.0:
            for a in range(n):
                lam[a] *= omega
        for m in range(npairs):
            a = pi[m]
            b = pj[m]
            f = -(lam[a] + lam[b])
            if inv_mass is not None:
                fa = f * inv_mass[a]
                fb = f * inv_mass[b]
                vx[a] += fa * gx[m]
                vy[a] += fa * gy[m]
                vx[b] -= fb * gx[m]
                vy[b] -= fb * gy[m]
            else:
                vx[a] += f * gx[m]
                vy[a] += f * gy[m]
                vx[b] -= f * gx[m]
                vy[b] -= f * gy[m]
    for a in range(n):
        out[a] = complex(vx[a], vy[a])
    return out
