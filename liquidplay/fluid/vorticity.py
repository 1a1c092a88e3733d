"""Vorticity confinement for PBF: the particle-scale spin that smoothing takes, put back.

Macklin & Müller 2013, "Position Based Fluids", §5 (eq. 15–16), after Fedkiw, Stam & Jensen
2001, "Visual simulation of smoke": the velocity's curl is measured at every particle, and a force
pushes each particle around the nearest concentration of it, so that eddies a coarse or damped
solver would smear out keep turning. In 2D the vorticity is a scalar (the curl's z-component),

    ω_i = s Σ_j V_j ∇_i W_ij × (v_j − v_i),        a × b = a_x b_y − a_y b_x      (eq. 15)
    η_i = Σ_j V_j (|ω_j| − |ω_i|) ∇_i W_ij           (the gradient of |ω|, difference form)
    N_i = η_i / max(|η_i|, NOISE |ω_i| / h)
    f_i = ε N_i × (ω_i ẑ) = ε ω_i (N_y, −N_x),      v_i += Δt f_i                     (eq. 16)

with V_j = m/ρ_j (ρ_j the solver's last density, the number density in water's mass for kinds of
other density, so V_j is each particle's volume whatever its kind) and ∇_i W_ij the spiky
kernel's gradient −30/(π h⁵) (h − r)² r̂_ij, r̂_ij = (x_i − x_j)/r, the gradient PBF's density
constraint steps along (``pbf``; both of its density kernels use that shape). The sign is the
curl's: Σ_j V_j (v_j − v_i)_b ∂_a W_ij estimates ∂_a v_b, so the sum above is ∂_x v_y − ∂_y v_x,
as in the paper's v_ij × ∇_j W with v_ij = v_j − v_i and ∇_j = −∇_i. (The cross product with
the factors the other way round is −ω; the force would then brake every vortex.) ``s`` is the
rest lattice's gradient moment inverted (``curl_scale``): poly6's mass with the spiky gradient
reads a linear velocity field's gradient at 0.874 of its size on the rest lattice, and ``s``
makes a rigid rotation Ω of full water read exactly ω = 2Ω there, so ω is the curl in 1/s and
ε means what it says. y grows downward as everywhere in liquidplay: the formulas hold as written
(ω > 0 turns from +x towards +y, clockwise on the screen), and the force spins each vortex its own
way round.

N points from low |ω| to high; where |ω| is uniform (a rigid rotation, still water) η is zero
up to rounding, and the floor ``NOISE`` |ω_i|/h keeps rounding from choosing a direction (the
"small positive number" of Fedkiw et al. in η/(|η| + δ), here relative to the particle's own ω):
a gradient of |ω| smaller than 10⁻⁶ of |ω| over a kernel radius gives a proportionally smaller
force instead of a unit-strength one in a random direction.

Units and scale: ω in 1/s, ε (``FluidDef.vorticity``) in px/s, f in px/s². At a vortex of
radius ~h turning at ω, the speed is ~ωh/2 and one substep adds Δt ε ω of it: a relative gain
of 2 ε Δt/h per substep, 1 % at ε ≈ 14 px/s with h = 12 px (6 px spacing) and Δt = 1/240 s (4
substeps of a 1/60 s frame). ε of a few px/s to a few tens is the range where it acts without
running away; at ε ≳ h/(2Δt) ≈ 1,400 px/s a vortex would double in one substep (in practice
the water boils from ~300). A slosh is a potential flow, so what the pass finds and spins up
in it is the particle-scale jitter's curl: it keeps no more of the wave (``benchmarks/RESULTS.md``,
"Vorticity confinement", with every target's figures at ε = 3–100).

What it does to the invariants. The force is an external one per particle (each particle's
own ω and N; no partner takes an opposite share): it is not pairwise antisymmetric, so the
total momentum Σ m f changes wherever the flow's vortices are not symmetric, and the angular
momentum with it (it spins eddies up by design); kinetic energy rises wherever f·v > 0, which is
the point of it (f lies along the flow at a vortex's rim). Linear and angular momentum are
therefore kept only where the force vanishes (ε = 0, or uniform |ω|), and a free-flying blob's
momentum drifts by the unbalanced share of its forces (``benchmarks/fluid_targets.py --only
freeflight`` prints it; ``benchmarks/RESULTS.md``, "Vorticity confinement"). A force made
pairwise (each particle's f_i taken back from its neighbours in proportion to W_ij) keeps Σ m v,
but it is then f less its neighbourhood's mean, a high-pass filter of a force field that is
smooth over h: at a Lamb–Oseen vortex of core radius 8 spacings (the test's) it kept 2 % of the
force and 1.2 % of its power along the flow. So the paper's form is the one built.

Positions and velocities are complex numbers (x + iy); ``i, j`` are the unique pairs (i < j) of
the substep, and pairs that moved apart to h or more during the solve contribute nothing.
"""

from __future__ import annotations

import math

import numpy as np

from liquidplay.fluid.kernels import poly6_r2, rest_lattice_distances
from liquidplay.fluid.scatter import squared_length, sum_at

__all__ = ["NOISE", "confine", "confine_loop", "curl_scale", "vorticity"]

NOISE = 1e-6
"""The floor of |η_i| relative to |ω_i|/h below which N_i shrinks instead of being a unit
vector, dimensionless (module docstring): far above rounding (10⁻¹⁵), far below any gradient of
|ω| a flow has."""


def curl_scale(spacing: float, h: float) -> float:
    """s = 1 / (−Σ_j V x_j ∂W_spiky/∂x_j) over the rest lattice of ``spacing`` around one
    particle, with V = m/ρ0 = 1/Σ W_poly6 (the fluid's mass calibration), dimensionless: the
    factor that makes the SPH curl of a rigid rotation of the rest lattice read 2Ω exactly
    (the moment is 0.874 at h = 2 spacings; the continuum's is 1)."""
    r = rest_lattice_distances(spacing, h)
    volume = 1.0 / float(poly6_r2(r * r, h).sum())
    reach = int(np.ceil(h / spacing)) + 1
    g = np.arange(-reach, reach + 1) * spacing
    x, y = np.meshgrid(g, g)
    x, y = x.ravel(), y.ravel()
    d = np.hypot(x, y)
    keep = (d > 0) & (d < h)
    x, d = x[keep], d[keep]
    slope = (30.0 / (math.pi * h**5)) * (h - d) ** 2  # −∂W/∂r of the spiky kernel
    return 1.0 / (volume * float((x * x / d * slope).sum()))


def _pair_gradients(z: np.ndarray, i: np.ndarray, j: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """∇_i W_spiky of each pair as its x and y parts (units⁻³): −30/(π h⁵) (h − r)² (z_i − z_j)/r,
    0 at r = 0 (coincident particles carry no direction) and from r = h."""
    dz = z.take(i) - z.take(j)
    r = np.sqrt(squared_length(dz))
    s = np.maximum(h - r, 0.0)
    s *= s
    f = np.divide(s, r, out=np.zeros_like(r), where=r > 0.0)
    f *= -30.0 / (math.pi * h**5)
    return dz.real * f, dz.imag * f


def vorticity(v: np.ndarray, z: np.ndarray, i: np.ndarray, j: np.ndarray, rho: np.ndarray, h: float,
              mass: float, scale: float, gradients: tuple | None = None) -> np.ndarray:
    """ω_i (1/s, (n,)) of velocities ``v`` (complex px/s) at positions ``z`` (complex px) over the
    pairs ``i < j`` (eq. 15, module docstring); ``rho`` (n,) the densities (mass/px²) that give
    each particle's volume m/ρ, ``scale``: ``curl_scale``. ``gradients``: the pairs' ∇_i W
    (``_pair_gradients``) if already computed."""
    n = len(v)
    gx, gy = _pair_gradients(z, i, j, h) if gradients is None else gradients
    volume = mass / rho
    dv = v.take(j) - v.take(i)
    # ∇_i W_ij × (v_j − v_i); the pair's j sees −∇W and −Δv: the same product.
    c = gx * dv.imag - gy * dv.real
    omega = sum_at(i, c * volume.take(j), n) + sum_at(j, c * volume.take(i), n)
    omega *= scale
    return omega


def confine(v: np.ndarray, z: np.ndarray, i: np.ndarray, j: np.ndarray, rho: np.ndarray, h: float, mass: float,
            scale: float, strength: float, dt: float) -> np.ndarray:
    """Δt = ``dt`` of vorticity confinement of strength ε = ``strength`` (px/s) on the velocities
    ``v`` (module docstring); returns the new velocities (``v`` itself when ε = 0 or there are no
    pairs). The numpy reference of ``confine_loop``; its scatters are real sums
    (``scatter.sum_at``), one per component."""
    if strength <= 0.0 or len(i) == 0:
        return v
    n = len(v)
    gx, gy = _pair_gradients(z, i, j, h)
    omega = vorticity(v, z, i, j, rho, h, mass, scale, (gx, gy))
    size = np.abs(omega)
    volume = mass / rho
    d = size.take(j) - size.take(i)
    wi = d * volume.take(j)
    wj = d * volume.take(i)
    ex = sum_at(i, wi * gx, n) + sum_at(j, wj * gx, n)
    ey = sum_at(i, wi * gy, n) + sum_at(j, wj * gy, n)
    floor = np.maximum(np.sqrt(ex * ex + ey * ey), (NOISE / h) * size)
    w = np.divide((dt * strength) * omega, floor, out=np.zeros(n), where=floor > 0.0)
    # ε ω (N_y, −N_x) Δt.
    return v + (w * ey - 1j * (w * ex))


def confine_loop(v, z, pi, pj, rho, h, mass, scale, strength, dt):
    """The compiled twin of ``confine``: the same sums in pair order; returns new velocities."""
    n = v.shape[0]
    npairs = pi.shape[0]
    out = v.copy()
    if strength <= 0.0 or npairs == 0:
        return out
    c = -30.0 / (math.pi * h**5)
    gx = np.empty(npairs)
    gy = np.empty(npairs)
    omega = np.zeros(n)
    for m in range(npairs):
        a = pi[m]
        b = pj[m]
        dx = z[a].real - z[b].real
        dy = z[a].imag - z[b].imag
        r = math.sqrt(dx * dx + dy * dy)
        s = h - r
        if s < 0.0:
            s = 0.0
        f = c * (s * s / r) if r > 0.0 else 0.0
        gx[m] = dx * f
        gy[m] = dy * f
        cross = gx[m] * (v[b].imag - v[a].imag) - gy[m] * (v[b].real - v[a].real)
        omega[a] += cross * (mass / rho[b])
        omega[b] += cross * (mass / rho[a])
    for a in range(n):
        omega[a] *= scale
    ex = np.zeros(n)
    ey = np.zeros(n)
    for m in range(npairs):
        a = pi[m]
        b = pj[m]
        d = abs(omega[b]) - abs(omega[a])
        wa = d * (mass / rho[b])
        wb = d * (mass / rho[a])
        ex[a] += wa * gx[m]
        ey[a] += wa * gy[m]
        ex[b] += wb * gx[m]
        ey[b] += wb * gy[m]
    k = dt * strength
    for a in range(n):
        size = math.sqrt(ex[a] * ex[a] + ey[a] * ey[a])
        floor = (NOISE / h) * abs(omega[a])
        if floor > size:
            size = floor
        if size > 0.0:
            w = k * omega[a] / size
            out[a] += complex(w * ey[a], -w * ex[a])
    return out
