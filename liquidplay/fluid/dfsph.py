"""Divergence-free SPH (DFSPH): incompressible water at a few substeps per 1/60 s frame.

Sources:

- J. Bender, D. Koschier, "Divergence-free smoothed particle hydrodynamics", ACM SIGGRAPH /
  Eurographics Symposium on Computer Animation (SCA) 2015 [BK15];
- J. Bender, D. Koschier, "Divergence-free SPH for incompressible and viscous fluids", IEEE
  Transactions on Visualization and Computer Graphics 23(3), 2017 [BK17];
- D. Koschier, J. Bender, B. Solenthaler, M. Teschner, "Smoothed particle hydrodynamics techniques
  for the physics based simulation of fluids and solids", Eurographics 2019 tutorial (the 2D cubic
  spline and its constant);
- P. A. Thomas, H. M. P. Couchman, "Simulating the formation of a cluster of galaxies", MNRAS 257,
  1992 (the kernel gradient held at its peak inside the inflection point, against pairing);
- P. W. Cleary, "Modelling confined multi-material heat and mass flows using SPH", Applied
  Mathematical Modelling 22, 1998 (the viscosity, as in ``sph.py``).

Pressure acts on velocities only. Each substep of length Δt (``Fluid._step_dfsph``):

1. neighbour search, densities and the per-particle factor (BK17 eq. 11; here divided by ρ_i, so
   that the stiffness below is κ_i/ρ_i of the paper); Ψ_i is the walls' share (below)::

       ρ_i = Σ_j m W_ij + Ψ_i                     (self term included)
       α_i = 1 / ( |Σ_j m ∇W_ij + ∇Ψ_i|² + Σ_j |m ∇W_ij|² )

2. the non-pressure accelerations: gravity and Cleary's central viscosity (it conserves angular
   momentum and leaves rigid rotation alone)::

       a_i = g + Σ_j 8μ/(ρ_i ρ_j) (v_ij·x_ij)/(|x_ij|² + 0.01h²) m ∇W_ij

   and, with ``FluidDef.dfsph_wall_viscosity`` μ_w > 0, the same term against the walls' rows
   at rest (``WallDensity.drag``), on the tangential velocity and implicit in Δt: the walls
   no-slip rather than free-slip (``WallClip.drag``);

3. the divergence-free solve (BK17 Algorithm 2), until the mean |Dρ/Dt|·Δt/ρ0 over the particles
   it constrains (``active_mean``) is below ``divergence_tolerance``::

       Dρ_i/Dt = Σ_j m (v_i − v_j)·∇W_ij + v_i·∇Ψ_i          (BK17 eq. 9)
       v_i    ← v_i − Δt Σ_j m (κ^v_i + κ^v_j) ∇W_ij − Δt κ^v_i ∇Ψ_i

   In the bulk (``BULK``) both signs of Dρ/Dt are corrected; elsewhere only compression, and
   only at particles with a full neighbourhood or a wall (free-surface particles would
   otherwise be held back from falling away: SPlisHSPlasH's rule, 20 neighbours in 3D, here
   0.8 of the rest lattice's count);
4. the constant-density solve (BK17 Algorithm 3), until the mean max(ρ* − ρ0, 0)/ρ0 over the
   compressed particles (``active_mean``) is below ``density_tolerance``, with the same kick
   (``DRIFT`` < 1: see there)::

       ρ*_i = ρ_i + Δt Dρ_i/Dt                              (BK17 eq. 12)

5. x ← x + Δt v; walls and bodies are then the fluid's ``Colliders`` projection, as for the other
   solvers (tunnel-proof), and the next substep's search starts from there.

Where the papers find κ by Jacobi iterations (κ_i = error_i·α_i/Δt², α the exact diagonal of the
system), here each solve runs conjugate gradients, preconditioned by that diagonal, on the
particles with an error (``DFSPHSolver._solve``). Two measurements decided it: in 2D, with ~8
neighbours within h, the largest eigenvalue of D⁻¹A is 2.25 on the rest lattice and 2.5–3.0
once the particles are disordered (a 16 × 16 patch), so plain Jacobi diverges and needs an
under-relaxation ω < 2/3; and relaxed Jacobi (ω = 0.5) carries pressure down a column about one
particle per iteration, so a tank 30 particles deep took 25–50 iterations a substep and still
boiled at 1 substep a frame. The constant-density solve starts from the stiffness it found one
substep earlier (stored as κΔt², which does not depend on Δt; the papers warm-start the same
way); the divergence solve starts from zero.

Walls (``WallClip``, ``WallDensity``): a column resting on a floor that the solve does not see is
"divergence-free" while it falls as a whole; only the projection after the move would stop its
bottom row. So the walls and world bounds within reach of a particle take part in both solves:
each adds the density of the fluid rows it stands in for, Ψ(d) at distance d from its surface
(Akinci et al. 2012's boundary particles, continuous along the wall), whose gradient carries
the wall's share of the pressure, and each keeps its particle from moving into it by more than
the gap left (n·v ≥ −gap/Δt, with Coulomb friction). Both give the wall the impulse it takes.
Moving bodies are met by the projection only. The substep is the CFL bound, but never fewer
than ``FluidDef.substeps`` per frame: at 1 substep a frame the walls' treatment above made a
still tank boil (vrms 200 px/s), at 4–8 it is stable.

Every pair update is equal and opposite, so momentum is conserved to rounding.

Kernel: the 2D cubic spline of support h, σ = 40/(7π h²) (``kernels.cubic_spline``,
``kernels.cubic_slope``; SPH uses the same)::

    W(q)    = σ (6q³ − 6q² + 1)         q ≤ 1/2,      2σ (1 − q)³      1/2 < q < 1
    dW/dr   = (6σ/h)(3q² − 2q)          1/3 ≤ q ≤ 1/2, −(6σ/h)(1 − q)²  1/2 < q < 1
            = −2σ/h                     q < 1/3       (Thomas & Couchman: never weaker closer in)

The particle mass of the solver is the one that puts the fluid's rest lattice at exactly ρ0 with
this kernel (``rest_mass``: ``kernels.cubic_rest_mass``). Positions and velocities are complex numbers (x + iy). Each pass has
a numpy reference (``factors``, ``density_change``, ``kick``, ``viscosity``, ``response``) and a loop for numba
beside it (``*_loop``, compiled lazily through the fluid backend's ``kernel``); ``ops_for``
picks one set, the solve itself is shared.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from liquidplay.fluid.kernels import cubic_rest_mass as rest_mass
from liquidplay.fluid.kernels import cubic_slope, cubic_spline
from liquidplay.fluid.pbf import _unit
from liquidplay.fluid.scatter import pair_total, vector_pair_difference

__all__ = ["DFSPHSolver", "SolveReport", "cubic_spline", "cubic_slope", "cfl_substep", "rest_mass",
           "factors", "density_change", "kick", "viscosity"]

GOLDEN = 2.399963229728653
"""Golden angle (rad): the direction of coincident pairs, by particle index (as ``pbf._unit``)."""


def cfl_substep(h: float, v_max: float, courant: float) -> float:
    """Largest substep (s) with dt ≤ λ h / v_max: no particle crosses more than λ of a kernel radius.

    Incompressibility comes from the solves, not from a sound speed, so only the flow speed limits
    the step (BK17 §4.4 use 0.4 particle diameters per step; here λ h with h = 2 spacings).
    """
    return courant * h / max(v_max, 1e-9)


# -- pass 1: densities, gradient sums and the pair gradients ----------------------------------
def factors(z: np.ndarray, i: np.ndarray, j: np.ndarray, h: float, mass: float):
    """Densities ρ (n,), gradient sums Σ_j m∇W_ij (complex, n), Σ_j |m∇W_ij|² (n), the pair
    gradients m ∇_i W(x_i − x_j) (complex, per pair) and neighbour counts (n,) of positions ``z``.
    ``alpha`` turns the sums (with the walls' share) into the factor α."""
    n = len(z)
    dz = z.take(i) - z.take(j)
    r = np.abs(dz)
    q = r / h
    rho = pair_total(i, j, cubic_spline(q, h), n)
    rho += 40.0 / (7.0 * math.pi * h * h)
    rho *= mass
    g = mass * cubic_slope(q, h)
    grad = g * _unit(dz, r, i)
    sum_grad = vector_pair_difference(i, j, grad, n)
    count = np.bincount(i, minlength=n) + np.bincount(j, minlength=n)
    return rho, sum_grad, pair_total(i, j, g * g, n), grad, count


def alpha(sum_grad: np.ndarray, sum_sq: np.ndarray, h: float, mass: float) -> np.ndarray:
    """α_i = 1/(|Σ m∇W|² + Σ |m∇W|²) (BK17 eq. 11 over ρ_i), 0 where the sums fall below
    1e-6 of one neighbour's peak square (a lone particle)."""
    denom = sum_grad.real * sum_grad.real + sum_grad.imag * sum_grad.imag + sum_sq
    peak = mass * 2.0 * 40.0 / (7.0 * math.pi * h * h * h)
    return np.where(denom > 1e-6 * peak * peak, 1.0 / np.where(denom > 0, denom, 1.0), 0.0)


def factors_loop(z, pi, pj, h, mass):
    """``factors`` as one pass over the pairs, for numba."""
    n = z.shape[0]
    s = 40.0 / (7.0 * math.pi * h * h)
    c = 6.0 * s / h
    rho = np.full(n, s)
    sum_grad = np.zeros(n, dtype=np.complex128)
    sq = np.zeros(n)
    count = np.zeros(n, dtype=np.intp)
    grad = np.empty(pi.shape[0], dtype=np.complex128)
    for m in range(pi.shape[0]):
        a = pi[m]
        b = pj[m]
        d = z[a] - z[b]
        r = math.sqrt(d.real * d.real + d.imag * d.imag)
        q = r / h
        t = max(1.0 - q, 0.0)
        if q <= 0.5:
            w = s * (6.0 * q * q * q - 6.0 * q * q + 1.0)
        else:
            w = 2.0 * s * t * t * t
        if q < 1.0 / 3.0:
            slope = -c / 3.0
        elif q <= 0.5:
            slope = c * (3.0 * q * q - 2.0 * q)
        else:
            slope = -c * t * t
        if r < 1e-9:
            unit = complex(math.cos(GOLDEN * a), math.sin(GOLDEN * a))
        else:
            unit = d / r
        g = mass * slope
        gv = g * unit
        grad[m] = gv
        rho[a] += w
        rho[b] += w
        sum_grad[a] += gv
        sum_grad[b] -= gv
        sq[a] += g * g
        sq[b] += g * g
        count[a] += 1
        count[b] += 1
    for k in range(n):
        rho[k] *= mass
    return rho, sum_grad, sq, grad, count


class WallDensity:
    """The density a wall adds to a particle at distance d (units) from its surface: the rows of
    fluid particles the wall stands in for (Akinci et al. 2012's boundary particles, here
    continuous along the wall), rows of line density m/s at depths d + s/2 + k·s::

        Ψ(d) = c · Σ_k (m/s) ∫ W(√(x² + (d + s/2 + k s)²)) dx

    with c set so that the rest lattice's first row against a flat wall sits at exactly ρ0.
    Its gradient, Ψ'(d)·n (n the wall's normal into the fluid), is the wall's share of the
    pressure gradient. Tabulated on 256 distances over [0, h].
    """

    def __init__(self, spacing: float, h: float, mass: float, rho0: float) -> None:
        self.h = h
        d = np.linspace(0.0, h, 257)
        x = np.linspace(-h, h, 801)
        dx = x[1] - x[0]
        table = np.zeros_like(d)
        for k in range(int(np.ceil(h / spacing)) + 1):
            y = d[:, None] + 0.5 * spacing + k * spacing
            table += cubic_spline(np.hypot(x[None, :], y) / h, h).sum(axis=1) * dx
        table *= mass / spacing
        reach = int(np.ceil(h / spacing)) + 1
        g = np.arange(-reach, reach + 1) * spacing
        gx, gy = np.meshgrid(g, g)
        upper = gy.ravel() >= 0
        own = mass * float(cubic_spline(np.hypot(gx.ravel()[upper], gy.ravel()[upper]) / h, h).sum())
        at_rest = np.interp(0.5 * spacing, d, table)
        self.d = d
        scale = (rho0 - own) / at_rest if at_rest > 0 else 0.0
        self.psi = table * scale
        self.slope = np.gradient(self.psi, d)
        # The same rows at rest, seen by Cleary's viscosity (``viscosity``): against a wall row
        # at depth y the pair term's tangential part sums to v_t·∫ x² W'(r)/(r(r² + 0.01h²)) dx
        # (the normal part cancels by symmetry, and the constraints hold the normal velocity).
        drag = np.zeros_like(d)
        for k in range(int(np.ceil(h / spacing)) + 1):
            y = d[:, None] + 0.5 * spacing + k * spacing
            r = np.hypot(x[None, :], y)
            drag -= (x[None, :] ** 2 * cubic_slope(r / h, h) / (r * (r * r + 0.01 * h * h))).sum(axis=1) * dx
        self.drag_table = drag * (mass / spacing) * scale

    def at(self, distance: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ψ and dΨ/dd at ``distance`` (0 beyond h)."""
        return np.interp(distance, self.d, self.psi, right=0.0), np.interp(distance, self.d, self.slope, right=0.0)

    def drag(self, distance: np.ndarray) -> np.ndarray:
        """D(d) = −Σ_rows (m/s) ∫ x² W'(r)/(r(r² + 0.01h²)) dx (mass/unit⁴, ≥ 0; 0 beyond h), scaled
        as Ψ: Cleary's viscosity against the wall's rows at rest slows a particle's tangential
        velocity at dv_t/dt = −8μ D(d)/(ρ_i ρ0) · v_t."""
        return np.interp(distance, self.d, self.drag_table, right=0.0)


# -- pass 2: the rate of density change --------------------------------------------------------
def density_change(v: np.ndarray, i: np.ndarray, j: np.ndarray, grad: np.ndarray, n: int) -> np.ndarray:
    """Dρ_i/Dt = Σ_j m (v_i − v_j)·∇W_ij (mass/unit²/s) from the pair gradients of ``factors``."""
    dv = v.take(i) - v.take(j)
    # dv·∇W as the products of the interleaved parts, then their sums (the same values as
    # dv.real·g.real + dv.imag·g.imag, in two passes over contiguous memory instead of three).
    prod = np.multiply(dv.view(np.float64), np.ascontiguousarray(grad).view(np.float64), out=dv.view(np.float64))
    return pair_total(i, j, np.add(prod[0::2], prod[1::2]), n)


def density_change_loop(v, pi, pj, grad, n):
    """``density_change`` for numba."""
    out = np.zeros(n)
    for m in range(pi.shape[0]):
        a = pi[m]
        b = pj[m]
        dv = v[a] - v[b]
        g = grad[m]
        s = dv.real * g.real + dv.imag * g.imag
        out[a] += s
        out[b] += s
    return out


# -- pass 3: the pressure kick -----------------------------------------------------------------
def kick(v: np.ndarray, kappa: np.ndarray, i: np.ndarray, j: np.ndarray, grad: np.ndarray, dt: float) -> np.ndarray:
    """v_i − Δt Σ_j m (κ_i + κ_j) ∇W_ij: the velocities after a pressure impulse of stiffness
    ``kappa`` (units²/s² per mass/unit², i.e. κ/ρ of BK17), equal and opposite per pair."""
    n = len(v)
    c = (dt * (kappa.take(i) + kappa.take(j))) * grad
    return v - vector_pair_difference(i, j, c, n)


def kick_loop(v, kappa, pi, pj, grad, dt):
    """``kick`` for numba (returns a new array)."""
    out = v.copy()
    for m in range(pi.shape[0]):
        a = pi[m]
        b = pj[m]
        c = dt * (kappa[a] + kappa[b]) * grad[m]
        out[a] -= c
        out[b] += c
    return out


# -- the solve's matrix -----------------------------------------------------------------------
def response(kappa, active, i, j, grad, wall_grad, dt: float) -> np.ndarray:
    """A·κ of the solves (mass/unit²): −Δt times the change of Dρ_i/Dt that a kick of stiffness
    ``kappa`` gives to particles at rest, on the ``active`` particles (0 elsewhere). One CG
    iteration's product."""
    n = len(kappa)
    dv = kick(np.zeros(n, dtype=complex), kappa, i, j, grad, dt) - (dt * kappa) * wall_grad
    rate = density_change(dv, i, j, grad, n) + (dv.real * wall_grad.real + dv.imag * wall_grad.imag)
    return np.where(active, -dt * rate, 0.0)


def response_loop(kappa, active, pi, pj, grad, wall_grad, dt):
    """``response`` for numba, without its temporaries."""
    n = kappa.shape[0]
    dv = np.empty(n, dtype=np.complex128)
    for k in range(n):
        dv[k] = -dt * kappa[k] * wall_grad[k]
    for m in range(pi.shape[0]):
        a = pi[m]
        b = pj[m]
        c = dt * (kappa[a] + kappa[b]) * grad[m]
        dv[a] -= c
        dv[b] += c
    out = np.empty(n)
    for k in range(n):
        w = wall_grad[k]
        out[k] = dv[k].real * w.real + dv[k].imag * w.imag
    for m in range(pi.shape[0]):
        a = pi[m]
        b = pj[m]
        d = dv[a] - dv[b]
        g = grad[m]
        s = d.real * g.real + d.imag * g.imag
        out[a] += s
        out[b] += s
    for k in range(n):
        out[k] = -dt * out[k] if active[k] else 0.0
    return out


# -- the non-pressure acceleration -------------------------------------------------------------
def viscosity(z, v, rho, i, j, grad, h: float, mu: float) -> np.ndarray:
    """Cleary's viscous acceleration Σ_j 8μ/(ρ_i ρ_j) (v_ij·x_ij)/(r² + 0.01h²) m∇W_ij
    (complex, units/s²); ``mu`` in mass/(unit·s)."""
    n = len(z)
    dz = z.take(i) - z.take(j)
    dv = v.take(i) - v.take(j)
    r2 = dz.real * dz.real + dz.imag * dz.imag
    f = (8.0 * mu) * (dv.real * dz.real + dv.imag * dz.imag) / (
        (rho.take(i) * rho.take(j)) * (r2 + 0.01 * h * h))
    a = f * grad
    return vector_pair_difference(i, j, a, n)


def viscosity_loop(z, v, rho, pi, pj, grad, h, mu):
    """``viscosity`` for numba."""
    n = z.shape[0]
    out = np.zeros(n, dtype=np.complex128)
    eta = 0.01 * h * h
    for m in range(pi.shape[0]):
        a = pi[m]
        b = pj[m]
        d = z[a] - z[b]
        dv = v[a] - v[b]
        f = 8.0 * mu * (dv.real * d.real + dv.imag * d.imag) / (
            rho[a] * rho[b] * (d.real * d.real + d.imag * d.imag + eta))
        acc = f * grad[m]
        out[a] += acc
        out[b] -= acc
    return out

@dataclass
class WallClip:
    """The walls inside the solves: each contact (a particle within reach of a wall or bound)
    keeps the particle from moving into it by more than the gap left, n·v ≥ −gap/Δt, with
    Coulomb friction μ on the tangential velocity. Without it a column resting on a floor is
    "divergence-free" while falling as a whole (nothing in the solve holds it), and only the
    projection after the move would stop the bottom row.

    Contacts come sorted by particle, ``rank`` numbering each particle's contacts: a particle
    in a corner, or on a bound with a wall segment lying on it, meets its constraints one after
    the other (Gauss–Seidel), so two equal constraints do not correct twice.
    """

    particles: np.ndarray
    """(k,) intp particle of each contact."""
    normal: np.ndarray
    """(k,) complex unit normal out of the wall."""
    limit: np.ndarray
    """(k,) −gap/Δt: the least normal velocity (units/s)."""
    mu: np.ndarray
    """(k,) Coulomb friction coefficient."""
    owner: np.ndarray
    """(k,) intp wall collider index, −1 for a world bound."""
    rank: np.ndarray
    """(k,) intp order of the contact among its particle's."""
    dv: np.ndarray
    """(k,) complex velocity change each contact gave, summed over the solves (for the impulses)."""
    distance: np.ndarray
    """(k,) distance from the particle's centre to the wall's surface (units)."""
    wall_rho: np.ndarray = None
    """(n,) the walls' density at each particle (``wall_terms``)."""
    grad: np.ndarray = None
    """(k,) complex gradient of each contact's wall density, dΨ/dd·n (0 for a repeated wall)."""
    repeat: np.ndarray = None
    """(k,) bool: the contact's normal repeats an earlier one of its particle's (``wall_terms``)."""
    dt: float = 0.0
    """The substep (s)."""

    @classmethod
    def build(cls, z, walls, wall_mu, bounds, bounds_mu: float, radius: float, reach: float, dt: float):
        """Contacts of particles ``z`` within ``reach`` (units) of touching the ``walls``
        (``Colliders``, per-collider friction ``wall_mu``) or the world ``bounds``."""
        parts, normals, gaps, mus, owners = [], [], [], [], []
        if walls.count and len(z):
            c = walls.project(z.copy(), z, radius + reach, passes=1)
            if len(c.particles):
                n_per = np.bincount(c.particles, minlength=len(z)).take(c.particles)
                parts.append(c.particles)
                normals.append(c.normal)
                gaps.append(np.maximum(reach - np.abs(c.displacement) * n_per, 0.0))
                mus.append(wall_mu.take(c.collider))
                owners.append(c.collider)
        x0, y0, x1, y1 = bounds
        for coord, edge, sign, normal in ((z.real, x0, 1.0, 1.0), (z.real, x1, -1.0, -1.0),
                                         (z.imag, y0, 1.0, 1j), (z.imag, y1, -1.0, -1j)):
            gap = sign * (coord - edge) - radius
            near = np.flatnonzero(gap < reach)
            parts.append(near)
            normals.append(np.full(len(near), normal, dtype=complex))
            gaps.append(np.maximum(gap.take(near), 0.0))
            mus.append(np.full(len(near), bounds_mu))
            owners.append(np.full(len(near), -1, dtype=np.intp))
        p = np.concatenate(parts)
        order = np.argsort(p, kind="stable")
        p = p.take(order)
        first = np.searchsorted(p, p, side="left")
        gap = np.concatenate(gaps).take(order)
        return cls(p, np.concatenate(normals).take(order), -gap / dt, np.concatenate(mus).take(order),
                   np.concatenate(owners).take(order), np.arange(len(p)) - first,
                   np.zeros(len(p), dtype=complex), gap + radius, dt=dt)

    def wall_terms(self, walls: "WallDensity", n: int) -> np.ndarray:
        """Fill ``wall_rho`` and ``grad`` from the contacts' distances; returns the (n,) complex
        sum of the wall-density gradients at each particle. A contact whose normal repeats an
        earlier one of the same particle (a wall segment lying on a bound) adds nothing."""
        psi, slope = walls.at(self.distance)
        repeat = np.zeros(len(self.particles), dtype=bool)
        for r in range(1, int(self.rank.max()) + 1 if len(self.rank) else 0):
            at = np.flatnonzero(self.rank == r)
            for back in range(1, r + 1):
                earlier = at - back
                same = (self.normal.take(at) * np.conj(self.normal.take(earlier))).real > 0.9
                repeat[at[same]] = True
        psi[repeat] = 0.0
        slope[repeat] = 0.0
        self.repeat = repeat
        self.grad = slope * self.normal
        self.wall_rho = np.bincount(self.particles, weights=psi, minlength=n).astype(float)
        gx = np.bincount(self.particles, weights=self.grad.real, minlength=n)
        gy = np.bincount(self.particles, weights=self.grad.imag, minlength=n)
        return (gx + 1j * gy).astype(complex)

    def drag(self, v: np.ndarray, rho: np.ndarray, walls: "WallDensity", mu: float, rho0: float,
             dt: float) -> np.ndarray:
        """``v`` with the walls' viscous drag applied (a new array when there are contacts): the
        walls' rows at rest (``WallDensity.drag``) in Cleary's viscosity of ``mu``
        (mass/(unit·s), ``FluidDef.dfsph_wall_viscosity``; at the water's own μ a wall is
        no-slip to it rather than free-slip). Integrated implicitly, v_t ← v_t / (1 + Δt·8μD/(ρ_i ρ0)), so the drag
        never reverses a particle's sliding; contacts of one particle one after the other, as in
        ``apply``; the change is booked on the contacts (for the walls' impulses). Needs
        ``wall_terms`` first (a wall lying on a bound drags once)."""
        if len(self.particles) == 0 or mu <= 0.0:
            return v
        rate = (8.0 * mu * dt / rho0) * walls.drag(self.distance)
        rate[self.repeat] = 0.0
        v = v.copy()
        for r in range(int(self.rank.max()) + 1):
            at = np.flatnonzero((self.rank == r) & (rate > 0.0))
            if len(at) == 0:
                continue
            k = self.particles.take(at)
            n = self.normal.take(at)
            vk = v.take(k)
            vt = vk - (vk.real * n.real + vk.imag * n.imag) * n
            change = -vt * (1.0 - 1.0 / (1.0 + rate.take(at) / rho.take(k)))
            self.dv[at] += change
            v[k] = vk + change
        return v

    def apply(self, v: np.ndarray, kappa: np.ndarray | None = None) -> np.ndarray:
        """``v`` with every contact's constraint met (a new array when any acted). ``kappa``: the
        stiffness of the pressure kick just given, whose wall share is booked on the contacts."""
        if len(self.particles) == 0:
            return v
        if kappa is not None:
            self.dv -= (self.dt * kappa.take(self.particles)) * self.grad
        v = v.copy()
        for r in range(int(self.rank.max()) + 1):
            at = np.flatnonzero(self.rank == r)
            k = self.particles.take(at)
            n = self.normal.take(at)
            vk = v.take(k)
            vn = vk.real * n.real + vk.imag * n.imag
            push = np.maximum(self.limit.take(at) - vn, 0.0)
            act = np.flatnonzero(push > 0.0)
            if len(act) == 0:
                continue
            at, k, n, vk, push = at.take(act), k.take(act), n.take(act), vk.take(act), push.take(act)
            vt = vk - (vk.real * n.real + vk.imag * n.imag) * n
            speed_t = np.abs(vt)
            keep = np.maximum(0.0, 1.0 - self.mu.take(at) * push / np.where(speed_t > 0, speed_t, 1.0))
            new = vk + push * n - (1.0 - keep) * vt
            self.dv[at] += new - vk
            v[k] = new
        return v


BULK = 1.0
"""A particle with a full neighbourhood (or a wall) and more than this share of ρ0 (by more than
``ROUNDING``) is in the bulk: the divergence solve corrects its expansion as well as its
compression (κ^v may pull). Only the free surface may spread. Measured on a disc squeezed
inward at 100 px/s in zero gravity: its largest one-frame rise of kinetic energy is 0.015 of
its start energy, against 0.18 correcting compression only (0 disables)."""

ROUNDING = 1e-9
"""Relative share of ρ0 below which a density difference is rounding, not a state, dimensionless.
The rest lattice is calibrated to ρ0 exactly, so a particle at rest sits on the two thresholds of
the solves (ρ ≥ ``BULK``·ρ0 for the bulk, an error > 0 for the active set) and its last bit
decided its side: the two backends, whose sums round differently (~1e-16), then solved different
systems, and a column falling onto a wall came off it 2 px/s apart in its first substep there,
70 px/s a frame later. Within this share of the thresholds a particle counts as at rest: not in
the bulk, not active. Counted in the bulk, the lattice's particles at ρ0 would have their
expansion corrected too and hold together as a solid does: a 2 ρ0 box then rests on two rows of
them (1.96 spacings, ``benchmarks/fluid_targets.py --solver dfsph --only body``; 0.99 out of the
bulk), a still pool's joints move at 2.0× the water around (1.58) and a slosh keeps 0.76 a
period (0.79)."""

DRIFT = 0.5
"""Share of the present compression max(ρ − ρ0, 0) the constant-density solve removes in one
substep (Baumgarte's stabilisation; the papers remove all of it). Removing all of it turns the
drift into velocity at 1/Δt, which the squeezed disc above gave back as a rebound (+1.5 % of its
energy in a frame); at 0.5 the rise is 0.2 % and a still tank 30 deep settles 0.12 % / 2.4 %
compressed (mean / max), against 0.07 % / 1.9 % at 1 (0.05: 1 % / 6 %)."""

OUTER = 3
"""Rounds of (CG solve on the active set, kick, walls) per solve."""
WARM = 1.0
"""Share of the last constant-density solve's stiffness the next one starts from. The
hydrostatic pressure of deep water is most of it, and CG refines a full start."""
WARM_V = 0.0
"""The same for the divergence solve: its stiffness answers the last substep's transients, and
starting from it made a still tank boil (measured: 0.5 raised the velocity noise)."""

def active_mean(error: np.ndarray, active: np.ndarray, members: np.ndarray | None = None) -> float:
    """Mean |error| over the ``active`` particles (those a solve constrains: the compressed ones,
    and in the divergence solve the bulk), 0 when none is: the solves' stopping measure.

    Not the mean over all particles: a column at rest on its lattice is compressed only in the
    rows the floor stops, and the mean over the whole column puts those under any tolerance (the
    deeper the water, the more), so its first frame gets no pressure (the two bottom rows of a
    column 40 or 90 rows deep fall at 0.49 g·Δt in it; 0.0–0.11 g·Δt on the active set's mean,
    ``benchmarks/dfsph_first_frame.py``). A deep column is still not carried in its first
    frame: the pressure climbs it as the rows it compresses join the active set.

    ``members``: ``np.flatnonzero(active)`` when the caller has it (the CG iterations ask with one
    active set each time: gathering its members costs less than masking every particle; the
    same values in the same order, so the same sum)."""
    if members is None:
        members = np.flatnonzero(active)
    k = len(members)
    return float(np.abs(error.take(members)).sum()) / k if k else 0.0


@dataclass(frozen=True)
class Ops:
    """One backend's passes (numpy reference or compiled)."""

    factors: object
    density_change: object
    kick: object
    viscosity: object
    response: object


NUMPY_OPS = Ops(factors, density_change, kick, viscosity, response)


_OPS: dict = {}


def ops_for(backend) -> Ops:
    """The passes ``backend`` runs: its compiled twins of the five loops when it has them all
    (resolved once per backend kind), else the numpy references."""
    if backend.name not in _OPS:
        loops = [backend.kernel(f) for f in (factors_loop, density_change_loop, kick_loop, viscosity_loop,
                                             response_loop)]
        _OPS[backend.name] = NUMPY_OPS if any(f is None for f in loops) else Ops(*loops)
    return _OPS[backend.name]


@dataclass
class SolveReport:
    """What the last substep's two solves did (diagnostics, ``Fluid.dfsph_report``)."""

    density_iterations: int = 0
    density_error: float = 0.0
    """Mean max(ρ* − ρ0, 0)/ρ0 over the compressed particles when the constant-density solve
    stopped."""
    divergence_iterations: int = 0
    divergence_error: float = 0.0
    """Mean |Dρ/Dt|·Δt/ρ0 over the particles the divergence solve constrains (the bulk, and the
    compressing ones with a full neighbourhood) when it stopped."""


class DFSPHSolver:
    """The DFSPH passes of one fluid, with the stiffness each solve found (for the warm start).

    The warm-start arrays follow the particles: ``permute`` with every reorder of a step, and
    ``begin``/``end`` around a step match them to the particles' ids (particles added since get
    none, removed ones drop out).
    """

    def __init__(self, spacing: float, h: float, rho0: float, backend) -> None:
        self.h = h
        self.rho0 = rho0
        self.mass, lattice_neighbours = rest_mass(spacing, h, rho0)
        self.walls = WallDensity(spacing, h, self.mass, rho0)
        self.full_neighbours = math.ceil(0.8 * lattice_neighbours)
        """Neighbours a particle needs to take part in the divergence solve (SPlisHSPlasH skips
        particles with fewer than 20 of the ~30 a 3D particle has)."""
        self.backend_name = backend.name
        self.ops = ops_for(backend)
        self.report = SolveReport()
        self._ids = np.zeros(0, dtype=np.int64)
        self._kappa = np.zeros(0)
        self._kappa_v = np.zeros(0)

    def use_backend(self, backend) -> None:
        """Run the passes on ``backend`` from now on (the stored stiffness is kept)."""
        if backend.name != self.backend_name:
            self.backend_name = backend.name
            self.ops = ops_for(backend)

    def begin(self, ids: np.ndarray) -> None:
        """Match the stored stiffness to the particles ``ids`` of this step."""
        if len(ids) == len(self._ids) and np.array_equal(ids, self._ids):
            return
        kappa = np.zeros(len(ids))
        kappa_v = np.zeros(len(ids))
        if len(self._ids):
            order = np.argsort(self._ids, kind="stable")
            known = self._ids.take(order)
            at = np.minimum(np.searchsorted(known, ids), len(known) - 1)
            hit = np.flatnonzero(known.take(at) == ids)
            kappa[hit] = self._kappa.take(order.take(at.take(hit)))
            kappa_v[hit] = self._kappa_v.take(order.take(at.take(hit)))
        self._kappa, self._kappa_v = kappa, kappa_v

    def permute(self, order: np.ndarray) -> None:
        """The particles were reordered by ``order`` (``Fluid._keep``)."""
        self._kappa = self._kappa.take(order)
        self._kappa_v = self._kappa_v.take(order)

    def end(self, ids: np.ndarray) -> None:
        """Remember which particles the stored stiffness belongs to."""
        self._ids = ids.copy()

    def substep(self, z, v, i, j, gravity, dt: float, viscosity_mu: float, density_tolerance: float,
                divergence_tolerance: float, max_iterations: int, clip: WallClip, wall_viscosity: float = 0.0):
        """Steps 1–4 of the module docstring for particles ``z`` (cell order, pairs ``i, j``) moving
        at ``v`` (complex units/s) under ``gravity`` (complex units/s², per particle or one),
        the walls' constraints ``clip`` held after every change, and the walls' viscous drag of
        ``wall_viscosity`` (``WallClip.drag``; 0: free-slip): returns the velocities to
        advect with and the densities (mass/unit²)."""
        self._clip = clip
        ops = self.ops
        rho, sum_grad, sum_sq, grad, count = ops.factors(z, i, j, self.h, self.mass)
        wall_grad = clip.wall_terms(self.walls, len(z))
        rho = rho + clip.wall_rho
        factor = alpha(sum_grad + wall_grad, sum_sq, self.h, self.mass)
        full = (count >= self.full_neighbours) | (clip.wall_rho > 0)
        bulk = full & (rho >= (BULK + ROUNDING) * self.rho0) if BULK > 0 else np.zeros(len(z), dtype=bool)
        report = self.report
        acc = gravity
        if viscosity_mu > 0.0 and len(i):
            acc = acc + ops.viscosity(z, v, rho, i, j, grad, self.h, viscosity_mu)
        v = clip.apply(clip.drag(v + acc * dt, rho, self.walls, wall_viscosity, self.rho0, dt))
        v, self._kappa_v, report.divergence_iterations, report.divergence_error = self._solve(
            v, i, j, grad, wall_grad, factor, dt, divergence_tolerance, max_iterations, self._kappa_v,
            lambda d: np.where(bulk, d, np.where(full, np.maximum(d, 0.0), 0.0)) * dt, WARM_V, bulk)
        v, self._kappa, report.density_iterations, report.density_error = self._solve(
            v, i, j, grad, wall_grad, factor, dt, density_tolerance, max_iterations, self._kappa,
            lambda d: np.maximum(DRIFT * (rho - self.rho0) + dt * d, 0.0), WARM, None)
        return v, rho

    def _solve(self, v, i, j, grad, wall_grad, factor, dt, tolerance, max_iterations, warm, error_of, share, signed):
        """One of the two solves: ``error_of(Dρ/Dt)`` is each particle's density error (mass/unit²;
        ≥ 0 but where ``signed``, a bool mask or None). The particles with an error, and the
        ``signed`` ones, form the active set; on it the linear system
        Δt·D(Dρ/Dt)[κ] = −error is solved by conjugate gradients preconditioned with α/Δt² (the
        exact diagonal), from ``share`` × ``warm`` (κΔt² of the last solve); κ is then clipped at
        0 (pressure only pushes) except where ``signed``, the kick given, the walls' constraints applied, and the error
        measured again: up to ``OUTER`` rounds, ``max_iterations`` CG iterations in all. Returns
        the velocities, κΔt² to store, the iterations and the mean error over the active set
        relative to ρ0 (``active_mean``: the CG iterations stop at half the tolerance on it)."""
        ops = self.ops
        clip = self._clip
        n = len(v)

        def rate(v):
            return ops.density_change(v, i, j, grad, n) + (v.real * wall_grad.real + v.imag * wall_grad.imag)

        def push(v, k):
            return clip.apply(ops.kick(v, k, i, j, grad, dt) - (dt * k) * wall_grad, k)

        def active_of(error):
            # An error of rounding's size is none (``ROUNDING``): it would join the active set
            # and dilute the stopping mean.
            return error > tiny if signed is None else (error > tiny) | signed

        tiny = ROUNDING * self.rho0
        total = np.zeros(n)
        iterations = 0
        error = error_of(rate(v))
        active = active_of(error)
        mean = active_mean(error, active) / self.rho0
        for _outer in range(OUTER):
            if mean <= tolerance or iterations >= max_iterations:
                break
            kappa = np.zeros(n)
            if len(warm) == n and share > 0:
                kappa = np.where(active, share * warm / (dt * dt), 0.0)

            def apply_m(k):
                return ops.response(k, active, i, j, grad, wall_grad, dt)

            r = np.where(active, error, 0.0) - (apply_m(kappa) if np.any(kappa) else 0.0)
            pre = factor / (dt * dt)
            z = pre * r
            pdir = z.copy()
            rz = float(r @ z)
            members = np.flatnonzero(active)
            while iterations < max_iterations:
                if active_mean(r, active, members) / self.rho0 <= 0.5 * tolerance or rz <= 0:
                    break
                ap = apply_m(pdir)
                pap = float(pdir @ ap)
                if pap <= 0:
                    break
                a = rz / pap
                kappa += a * pdir
                r -= a * ap
                z = pre * r
                rz_new = float(r @ z)
                pdir = z + (rz_new / rz) * pdir
                rz = rz_new
                iterations += 1
            kappa = np.maximum(kappa, 0.0) if signed is None else np.where(signed, kappa, np.maximum(kappa, 0.0))
            v = push(v, kappa)
            total += kappa
            error = error_of(rate(v))
            active = active_of(error)
            mean = active_mean(error, active) / self.rho0
        return v, total * (dt * dt), iterations, mean
