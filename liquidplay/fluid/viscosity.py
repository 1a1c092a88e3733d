"""Per-kind viscosity: a fluid kind's own kinematic viscosity ν, for both solvers.

Each substep, after the solver has made the velocities, the velocity of every particle of a
viscous kind diffuses with its neighbours' (LiquidFun's ``b2_viscousParticle`` made a physical
viscosity):

    Δv_i = Σ_j f_ij (v_j − v_i),   f_ij = ν_ij Δt c w_ij,   w_ij = 1 − r_ij/h,
    c = 4 / Σ_lattice w r²

This is the pair form of the Laplacian (Brookshaw 1985, as in Monaghan 2005 §5.2): a Taylor
expansion of v_j − v_i over neighbours spread evenly about i gives Σ_j w_ij (v_j − v_i) ≈
¼ Σ_j w_ij r_ij² ∇²v, so with ``c`` taken on the rest lattice the update is Δv = ν ∇²v Δt, the
viscous term of the Navier–Stokes equations with ν in Space units²/s. A pair shears at the larger
of its two kinds' viscosities (``ν_ij = max(ν_i, ν_j)``): a viscous kind drags whatever it
touches, and a wall particle (ν = 0) brakes it as a no-slip wall does.

Static walls (segments, polygons, terrain, the bounds) hold a viscous kind as a row of wall
particles would: a particle touching one misses the neighbours the wall's side of the lattice
would hold, Σ w over them = ``WALL_WEIGHT`` (the row half a spacing beyond the surface; the next
row is out of reach), so its velocity along the wall relaxes as v_t ← v_t / (1 + ν Δt c W_wall)
(implicit, stable at any ν). No-slip therefore holds half a spacing inside the wall surface for
both kinds of wall. Moving bodies keep their Coulomb friction only.

Every pair exchanges equal and opposite momentum, so total momentum is conserved exactly, and the
sweep is explicit Jacobi: where a particle's weights Σ_j f_ij would exceed ½ the substep is split
into as many equal sweeps as keep every one at or under ½, which makes each sweep a convex blend
(kinetic energy never rises, at any ν and Δt). With kinds of different density
(``FluidKind.density``, w_i = m0/m_i) the pair's exchange is split by inverse mass, as XSPH's:
particle i takes 2 w_i/(w_i + w_j) f_ij (v_j − v_i) and j the opposite momentum, so the relative
velocity relaxes as between equal masses and a light particle takes more of it than a heavy one;
the weights a particle's sweep count is set by are those shares. Kinetic energy still never
rises: a sweep is v ← v − M⁻¹Lv with L the pairs' symmetric Laplacian of weights 2 m0 f_ij/(w_i +
w_j), and KE falls while the eigenvalues of M⁻¹L stay under 2, which Gershgorin's bound of twice
the largest share sum (≤ 1) keeps. The wall hold is a particle's own (a wall has no mass to share). The effective viscosity of a flowing
fluid differs from ν by the solver's own (XSPH, the lattice's disorder): ``tests`` calibrate it on
a shear wave and then predict plane Poiseuille flow from it.
"""

from __future__ import annotations

import math

import numpy as np

from liquidplay.fluid.complex_product import fused_multiply_add, numpy_rounding
from liquidplay.fluid.scatter import pair_difference, sum_at

__all__ = ["KindViscosity", "lattice_laplacian_scale", "wall_weight", "viscous_sweeps", "viscous_sweeps_loop",
           "kind_viscosity_loop", "MAX_SWEEPS"]

MAX_SWEEPS = 64
"""Most sweeps of one substep (the viscosity range keeps it far below this at the default spacing)."""

def wall_weight(spacing: float, h: float) -> float:
    """Σ (1 − r/h) from a lattice point half a spacing from a flat wall to the lattice points of
    the rows behind the wall within h (dimensionless): the neighbours a wall takes the place of."""
    n = int(math.ceil(h / spacing)) + 1
    dx = np.arange(-n, n + 1) * spacing
    dy = (np.arange(1, n + 1) * spacing)[:, None]
    r = np.hypot(dx[None, :], dy).ravel()
    r = r[r < h]
    return float((1.0 - r / h).sum())


_MAX_WEIGHT = 0.5
"""Largest Σ_j f_ij of a particle in one sweep: keeps the explicit sweep a convex blend."""


def lattice_laplacian_scale(spacing: float, h: float) -> float:
    """c = 4 / Σ (1 − r/h) r² over the neighbours closer than h of a point of the square lattice
    of ``spacing`` (units⁻²): the scale that makes the pair sum a Laplacian at rest spacing."""
    n = int(math.ceil(h / spacing))
    k = np.arange(-n, n + 1)
    gx, gy = np.meshgrid(k, k)
    r = np.hypot(gx, gy).ravel() * spacing
    r = r[(r > 0) & (r < h)]
    return 4.0 / float(((1.0 - r / h) * r * r).sum())


def viscous_sweeps(v: np.ndarray, z: np.ndarray, i: np.ndarray, j: np.ndarray, nu: np.ndarray, h: float,
                   scale: float, dt: float, inv_mass: np.ndarray | None = None) -> np.ndarray:
    """Δt of viscous diffusion (module docstring) on velocities ``v`` (complex units/s) of
    particles at ``z`` (complex units); ``i, j``: unique pairs, ``nu`` (n,) each particle's
    kinematic viscosity (units²/s), ``scale``: ``lattice_laplacian_scale``, ``inv_mass`` (n,)
    w = m0/m or None (every particle m0): the exchanges are then split by inverse mass. Returns
    new velocities; the numpy reference of ``viscous_sweeps_loop``."""
    n = len(v)
    if len(i) == 0:
        return v
    w = np.maximum(1.0 - np.abs(z.take(i) - z.take(j)) / h, 0.0)
    f = np.maximum(nu.take(i), nu.take(j)) * (dt * scale) * w
    if inv_mass is not None:
        f *= 2.0 / (inv_mass.take(i) + inv_mass.take(j))
        load = float((inv_mass * (sum_at(i, f, n) + sum_at(j, f, n))).max())
    else:
        load = float((sum_at(i, f, n) + sum_at(j, f, n)).max())
    sweeps = min(MAX_SWEEPS, max(1, math.ceil(load / _MAX_WEIGHT - 1e-12)))
    f = f / sweeps
    for _ in range(sweeps):
        d = f * (v.take(j) - v.take(i))
        dv = pair_difference(i, j, d.real, n) + 1j * pair_difference(i, j, d.imag, n)
        v = v + (dv if inv_mass is None else inv_mass * dv)
    return v


def viscous_sweeps_loop(v, z, i, j, nu, h, scale, dt, max_sweeps, inv_mass):
    """``viscous_sweeps`` as loops over the pairs, for numba (one pass for the weights, one per
    sweep; no temporaries); ``inv_mass`` (n,) w = m0/m, or None (numba then compiles the loops
    without the split by inverse mass). Returns new velocities (complex)."""
    n = v.shape[0]
    m_pairs = i.shape[0]
    out = v.copy()
    if m_pairs == 0:
        return out
    f = np.empty(m_pairs)
    load = np.zeros(n)
    for m in range(m_pairs):
        a = i[m]
        b = j[m]
        d = z[a] - z[b]
        w = 1.0 - math.sqrt(d.real * d.real + d.imag * d.imag) / h
        if w < 0.0:
            w = 0.0
        nu_ab = nu[a] if nu[a] > nu[b] else nu[b]
        fm = nu_ab * (dt * scale) * w
        if inv_mass is not None:
            fm *= 2.0 / (inv_mass[a] + inv_mass[b])
        f[m] = fm
        load[a] += fm
        load[b] += fm
    if inv_mass is not None:
        for k in range(n):
            load[k] *= inv_mass[k]
    peak = 0.0
    for k in range(n):
        if load[k] > peak:
            peak = load[k]
    sweeps = int(math.ceil(peak / 0.5 - 1e-12))
    if sweeps < 1:
        sweeps = 1
    if sweeps > max_sweeps:
        sweeps = max_sweeps
    for m in range(m_pairs):
        f[m] = f[m] / sweeps  # each sweep's share, the same quotient every sweep used to take
    dv = np.zeros(n, dtype=np.complex128)
    for sweep in range(sweeps):
        if sweep:
            for k in range(n):
                dv[k] = 0j
        for m in range(m_pairs):
            a = i[m]
            b = j[m]
            d = f[m] * (out[b] - out[a])
            dv[a] += d
            dv[b] -= d
        if inv_mass is not None:
            for k in range(n):
                out[k] += inv_mass[k] * dv[k]
        else:
            for k in range(n):
                out[k] += dv[k]
    return out


def kind_viscosity_loop(v, z, kinds, kind_nu, i, j, h, scale, dt, max_sweeps, normal, own, n_walls, wall_c,
                        blend, inv_mass):
    """``KindViscosity.run`` in one compiled call, for numba: each particle's ν from its kind,
    the pairs with a viscous end (in their order), ``viscous_sweeps_loop`` over them, and the
    particles ``hold_at_walls`` holds with their factor 1 / (1 + ν·``wall_c``), ``wall_c`` =
    Δt·c·W_wall. The same arithmetic in the same order as ``apply``, without its numpy
    temporaries (at a level's thousand particles they cost more than the sweeps). ``blend``: 1
    or 0 blends the held velocities here with numpy's complex products rounded fused or plain
    (``complex_product.numpy_rounding``), −1 leaves the blend to the caller; ``inv_mass``: (n,)
    m0/m or None (``viscous_sweeps_loop``). Returns (new
    velocities, number of viscous particles, held indices, their factors); with no viscous
    particle the velocities are ``v``'s values unchanged and nothing is held."""
    n = v.shape[0]
    nu = np.empty(n)
    n_viscous = 0
    for k in range(n):
        nu[k] = kind_nu[kinds[k]]
        if nu[k] > 0:
            n_viscous += 1
    held = np.empty(0, dtype=np.intp)
    factor = np.empty(0)
    if n_viscous == 0:
        return v.copy(), n_viscous, held, factor
    if i.shape[0] == 0:
        out = v.copy()
    elif n_viscous == n:
        out = viscous_sweeps_loop(v, z, i, j, nu, h, scale, dt, max_sweeps, inv_mass)
    else:
        # One pass keeps the pairs with a viscous end, in their order (most pairs of a level
        # have none: the filter reads every pair, the sweeps only the kept).
        ik = np.empty(i.shape[0], dtype=i.dtype)
        jk = np.empty(i.shape[0], dtype=j.dtype)
        m_kept = 0
        for m in range(i.shape[0]):
            a = i[m]
            b = j[m]
            if nu[a] > 0 or nu[b] > 0:
                ik[m_kept] = a
                jk[m_kept] = b
                m_kept += 1
        out = viscous_sweeps_loop(v, z, ik[:m_kept], jk[:m_kept], nu, h, scale, dt, max_sweeps, inv_mass)
    held = np.empty(n, dtype=np.intp)
    n_held = 0
    for k in range(n):
        if normal[k] != 0 and nu[k] > 0 and own[k] < n_walls:
            held[n_held] = k
            n_held += 1
    held = held[:n_held].copy()
    factor = np.empty(n_held)
    for r in range(n_held):
        factor[r] = 1.0 / (1.0 + nu[held[r]] * wall_c)
    if blend >= 0:
        for r in range(n_held):
            k = held[r]
            out[k] = _held_blend(out[k], normal[k], factor[r], blend == 1)
        held = held[:0]
        factor = factor[:0]
    return out, n_viscous, held, factor


def _held_blend(vk, n, keep, fused):
    """``hold_at_walls``' vn + (vk − vn)·keep, vn = Re(vk·n̄)·n, for numba, with each of its
    complex products rounded as numpy's (``fused``: from one fma per part); the real factors
    are complex products with a zero imaginary part, as numpy computes them."""
    if fused:
        s = fused_multiply_add(vk.real, n.real, -(vk.imag * -n.imag))
        vn_re = fused_multiply_add(s, n.real, -(0.0 * n.imag))
        vn_im = fused_multiply_add(s, n.imag, 0.0 * n.real)
        d_re = vk.real - vn_re
        d_im = vk.imag - vn_im
        w_re = fused_multiply_add(d_re, keep, -(d_im * 0.0))
        w_im = fused_multiply_add(d_re, 0.0, d_im * keep)
    else:
        s = vk.real * n.real - vk.imag * -n.imag
        vn_re = s * n.real - 0.0 * n.imag
        vn_im = s * n.imag + 0.0 * n.real
        d_re = vk.real - vn_re
        d_im = vk.imag - vn_im
        w_re = d_re * keep - d_im * 0.0
        w_im = d_re * 0.0 + d_im * keep
    return complex(vn_re + w_re, vn_im + w_im)


_BLEND = {"fused": 1, "plain": 0, None: -1}
"""``kind_viscosity_loop``'s ``blend`` for each ``numpy_rounding``."""


class KindViscosity:
    """The per-kind viscosity table of a fluid and its pass (``run``); free when no particle of
    a viscous kind exists (``present`` is then False: the fluid sets it when it adds or converts
    particles of a viscous kind, and the pass clears it when it finds none)."""

    def __init__(self, kinds, spacing: float, h: float) -> None:
        self.kind_nu = np.array([k.viscosity for k in kinds], dtype=float)
        self.present = False
        self.scale = lattice_laplacian_scale(spacing, h)
        self.wall_weight = wall_weight(spacing, h)
        self.h = h

    def note_kind(self, kind: int) -> None:
        """Particles of ``kind`` were added or made: the pass runs if that kind is viscous."""
        if self.kind_nu[kind] > 0:
            self.present = True

    def run(self, v: np.ndarray, z: np.ndarray, kinds: np.ndarray, i: np.ndarray, j: np.ndarray,
            normal: np.ndarray, own: np.ndarray, n_walls: int, dt: float, backend,
            inv_mass: np.ndarray | None = None) -> np.ndarray:
        """The pass: ``apply``, then ``hold_at_walls``; ``v`` itself while no particle is
        viscous; ``inv_mass`` (n,) m0/m of each particle, or None while all have m0. On numba one compiled call (``kind_viscosity_loop``) does the sweeps, finds the
        held particles and blends their velocities with numpy's roundings (``complex_product``);
        where those are unknown it returns the held particles for this method to blend in numpy
        exactly as ``hold_at_walls`` does."""
        if not self.present:
            return v
        loop = backend.kernel(kind_viscosity_loop, uses=(fused_multiply_add, viscous_sweeps_loop, _held_blend))
        if loop is None:
            return self.hold_at_walls(self.apply(v, z, kinds, i, j, dt, inv_mass), kinds, normal, own, n_walls, dt)
        blend = _BLEND[numpy_rounding()]
        out, n_viscous, k, keep = loop(v, z, kinds, self.kind_nu, i, j, self.h, self.scale, dt, MAX_SWEEPS,
                                       normal, own, n_walls, dt * self.scale * self.wall_weight, blend, inv_mass)
        if n_viscous == 0:
            self.present = False
            return v
        if len(k):
            n = normal.take(k)
            vk = out.take(k)
            vn = (vk * np.conj(n)).real * n
            out[k] = vn + (vk - vn) * keep
        return out

    def apply(self, v: np.ndarray, z: np.ndarray, kinds: np.ndarray, i: np.ndarray, j: np.ndarray,
              dt: float, inv_mass: np.ndarray | None = None) -> np.ndarray:
        """The velocities after Δt = ``dt`` of each kind's viscosity (``v`` unchanged when no
        particle is viscous). ``i, j``: the substep's pairs closer than h, in the order of ``z``.
        The numpy reference of ``run``'s sweeps."""
        if not self.present or len(i) == 0:
            return v
        nu = self.kind_nu.take(kinds)
        viscous = np.flatnonzero(nu)
        if len(viscous) == 0:
            self.present = False
            return v
        if len(viscous) < len(nu):
            # Only pairs with a viscous end shear; the rest are dropped before the sweeps.
            keep = np.flatnonzero((nu.take(i) > 0) | (nu.take(j) > 0))
            i, j = i.take(keep), j.take(keep)
        return viscous_sweeps(v, z, i, j, nu, self.h, self.scale, dt, inv_mass)

    def hold_at_walls(self, v: np.ndarray, kinds: np.ndarray, normal: np.ndarray, own: np.ndarray, n_walls: int,
                      dt: float) -> np.ndarray:
        """No slip at static walls (module docstring) for the viscous particles whose contact
        ``normal`` (complex unit, 0 none) is with a static wall (``own`` < ``n_walls``, −1 the
        bounds); returns the velocities (``v`` itself when none)."""
        if not self.present:
            return v
        touching = np.flatnonzero(normal)
        if len(touching) == 0:
            return v
        nu = self.kind_nu.take(kinds.take(touching))
        held = np.flatnonzero((nu > 0) & (own.take(touching) < n_walls))
        if len(held) == 0:
            return v
        k = touching.take(held)
        n = normal.take(k)
        vk = v.take(k)
        vn = (vk * np.conj(n)).real * n
        keep = 1.0 / (1.0 + nu.take(held) * (dt * self.scale * self.wall_weight))
        v = v.copy()
        v[k] = vn + (vk - vn) * keep
        return v
