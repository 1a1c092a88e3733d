"""Position Based Fluids (Macklin & Müller 2013), the default game solver.

Each substep predicts positions under gravity, then projects the density constraint
C_i = ρ_i/ρ0 − 1 (eq. 1) a few Jacobi iterations:

    λ_i  = −C_i / (Σ_k |∇_k C_i|² + ε)                      (eq. 11)
    Δp_i = (1/ρ0) Σ_j m (λ_i + λ_j + s_corr) ∇W_spiky(p_i − p_j)  (eq. 12, 14)
    s_corr = −k (W_poly6(r) / W_poly6(Δq))ⁿ                  (eq. 13)

Only compression is corrected (C clamped at 0): the free surface is not pulled together, which is
the instability the paper's s_corr addresses and which the clamp removes for games. Velocities come
from the position change, then XSPH viscosity smooths them (eq. 17) in its central form: each pair
exchanges only the part of its velocity difference along the line between the two particles, as
Monaghan's (1992) artificial viscosity and Cleary's (1998) SPH viscosity do. The paper's form
exchanges the whole difference, which brakes a rigidly spinning blob as if it were sheared (a
disc kept 0.90 of its angular momentum over 10 s); a central pair impulse vanishes for rigid
motion and has no torque, so angular momentum is conserved like linear momentum.

Kinds of different density (``FluidKind.density``, a mass ratio r_i = m_i/m0) follow Macklin et
al. 2014, "Unified particle physics for real-time applications", §7.1, with the number density
of Solenthaler & Pajarola 2008, "Density contrast SPH interfaces": the constraint is on the number
density, C_i = δ_i/δ0 − 1 with δ_i = Σ_j W_ij (so ρ_i = m_i δ_i and each phase rests at its own
ρ0_i = r_i ρ0, with no spurious tension at the interface), and the corrections are mass-weighted
with w_i = 1/r_i:

    λ_i  = −C_i / (w_i |∇_i C_i|² + Σ_j w_j |∇_j C_i|² + ε)
    Δp_i = w_i Σ_j (λ_i + λ_j + s_corr) ∇W_spiky(p_i − p_j)

Each pair then moves its particles by corrections whose momenta m_i Δp_i are equal and opposite,
so the constraint's "pressure force" on a particle does not depend on its mass while gravity's
does: a light kind rises, a heavy one sinks (buoyancy). XSPH exchanges the reduced-mass share
2 w_i/(w_i + w_j) of the equal-mass exchange, so momentum stays exact and the relative velocity
damps as before. At r = 1 everywhere both reduce to the equations above (``inv_mass`` None: the
same arithmetic as without it).

With kinds of different density the world bounds also carry the pressure: a particle within h of
a bound counts the rest lattice's rows beyond it, Ψ(d) = Σ W_poly6 over them, in its number
density, and their spiky gradient G(d) n̂ in ∇_i C_i (``bound_rows``). The rows do not move and
mirror the particle's own λ (pressure mirroring, Akinci et al. 2012, "Versatile rigid-fluid
coupling for incompressible SPH"): Δp_i gains w_i 2 λ_i G n̂. Without them a particle touching a bound is under-dense, feels no
pressure, and a light one pressed against the floor by the water above never rises (a row of oil
stayed on the tank's floor for 30 s, columns of water stuck up the side walls).

Positions and velocities are complex numbers (x + iy): one gather per vector instead of two.
All functions are pure over arrays; ``i, j`` are the unique neighbour pairs (i < j).
"""

from __future__ import annotations

import math

import numpy as np

from liquidplay.fluid.kernels import GOLDEN
from liquidplay.fluid.kernels import (POLY6, WENDLAND, PbfKernel, density_share, gradient_constant, gradient_share,
                                     poly6_r2, rest_lattice_distances, spiky_gradient_factor)
from liquidplay.fluid.scratch import FRESH
from liquidplay.fluid.scatter import pair_total, squared_length, sum_at, vector_difference, vector_total

__all__ = ["FULL", "pair_geometry", "pair_separation", "density", "project_density", "chebyshev_weight",
           "xsph_viscosity", "rest_lattice_sums"]

FULL = 0.95
"""The density, as a fraction of ρ0, from which a particle counts as inside the water for XSPH's
surface share (``FluidDef.xsph_surface``), dimensionless: a particle of the free surface or of
the spray has neighbours on one side only and stays below it (its density ρ_i = m0 δ_i, the
number density in water's mass, so every kind is judged alike)."""


def pair_geometry(z: np.ndarray, i: np.ndarray, j: np.ndarray):
    """Separation ``dz = z_i − z_j`` (complex), squared distance and distance for each pair.

    Coincident particles (r = 0) get a tiny deterministic separation direction so that pressure
    can push them apart; without it they would stay stacked forever.
    """
    dz = z.take(i) - z.take(j)
    r2 = dz.real * dz.real + dz.imag * dz.imag
    r = np.sqrt(r2)
    return dz, r2, r


def pair_separation(z: np.ndarray, i: np.ndarray, j: np.ndarray, h: float, work=FRESH):
    """Per pair: ``dz = z_i − z_j`` (complex), r² and q = max(h² − r², 0) (poly6's base), in the
    ``work`` arrays "dz", "r2" and "q" (``scratch``) when given one; "zj" holds z_j, then the
    squares of dz's parts (free for the caller afterwards)."""
    m = len(i)
    dz = np.take(z, i, out=work("dz", m, complex), mode="clip")
    zj = np.take(z, j, out=work("zj", m, complex), mode="clip")
    dz -= zj
    r2 = squared_length(dz, work("r2", m), zj.view(np.float64))
    q = np.subtract(h * h, r2, out=work("q", m))
    np.maximum(q, 0.0, out=q)
    return dz, r2, q


def _unit(dz: np.ndarray, r: np.ndarray, i: np.ndarray) -> np.ndarray:
    tiny = r < 1e-9
    out = dz / np.where(tiny, 1.0, r)
    if np.any(tiny):
        # Golden-angle directions by particle index: deterministic and never all alike.
        out[tiny] = np.exp(1j * GOLDEN * i[tiny])
    return out


def density(n: int, i: np.ndarray, j: np.ndarray, r2: np.ndarray, h: float, mass: float,
            kernel: PbfKernel | None = None) -> np.ndarray:
    """SPH density ρ_i = Σ_j m W_poly6(r_ij), self term included (mass per unit²); with a
    ``kernel`` other than poly6, PBF's density under it, W = 4/(π h⁸) · ``kernel.terms``
    (``project_density``)."""
    if kernel is None or kernel.code == POLY6:
        w = poly6_r2(r2, h)
        rho = pair_total(i, j, w, n)
        rho += poly6_r2(0.0, h)
        rho *= mass
        return rho
    c = 4.0 / (math.pi * h**8)
    r = np.sqrt(r2)
    s = np.maximum(h - r, 0.0)
    rho = pair_total(i, j, c * kernel.terms(np.maximum(h * h - r2, 0.0), s), n)
    rho += c * float(kernel.terms(np.float64(0.0), np.float64(h)))
    rho *= mass
    return rho


def rest_lattice_sums(spacing: float, h: float) -> tuple[float, float]:
    """Σ W_poly6 and Σ |∇W_spiky|² over a square lattice of ``spacing`` around one particle.

    The fluid calibrates its particle mass so that this lattice is exactly at rest density, and
    scales the PBF relaxation and s_corr by the lattice's constraint-gradient sum, so that the
    tuning values stay dimensionless whatever the spacing.
    """
    r = rest_lattice_distances(spacing, h)
    w_sum = float(poly6_r2(r * r, h).sum())
    others = r[r > 0]
    grad = spiky_gradient_factor(others, h)
    return w_sum, float((grad * grad).sum())


def project_density(
    z: np.ndarray,
    i: np.ndarray,
    j: np.ndarray,
    h: float,
    mass: float,
    rho0: float,
    relaxation: float,
    scorr_k: float,
    scorr_dq: float,
    scorr_n: int,
    grad_ref: float,
    omega: float = 1.0,
    work=FRESH,
    inv_mass: np.ndarray | None = None,
    bounds: tuple | None = None,
    body: tuple | None = None,
    wall: tuple | None = None,
    kernel: PbfKernel | None = None,
) -> np.ndarray:
    """One Jacobi iteration of the PBF density constraint; returns the densities it saw.

    ``z`` is moved in place. ``relaxation`` (ε) and ``scorr_k`` are dimensionless: they are
    multiplied by ``grad_ref``, the constraint-gradient sum of a particle in the rest lattice.
    ``work``: a ``scratch.Scratch`` for the pair temporaries (the iterations of a substep reuse
    them), or fresh arrays. ``inv_mass``: (n,) w_i = m0/m_i for kinds of different density (the
    mass-weighted corrections of the module docstring), or None when every particle has m0; the
    densities returned are then m0 δ_i (the number density in water's mass). ``bounds``: with
    ``inv_mass``, ((x0, y0, x1, y1), rows) where ``rows`` is ``bound_rows``: the bounds' rows
    of the module docstring take part. ``body``: (particle, Ψ, G n̂) per frame of the bodies'
    rows (``body_rows``, in these sums' units), whatever the masses: they count in the density
    and in the constraint's gradient, but move nobody (the contact projection takes that part).
    ``wall``: (Ψ (n,), gradient (n,) complex), the walls' density sums and their gradient (``wall_list.WallList.density``, in the pair sums' units),
    added to each particle's own sums; the walls do not move, so the particle alone takes the
    step λ_i w_i ∇Ψ_i along their gradient (no mirrored λ: with it the step overshot twice and
    water resting by the walls shimmered at 40–60 px/s); and a (n,) array that receives each
    particle's factor c_i of that step c_i·gradient (what the walls pushed it by: their
    impulse); or None. With ``bounds`` too (the walls near a body, ``pipeline._walls_by_bodies``,
    in a fluid whose bounds carry rows) the bounds keep their mirrored step. ``kernel``
    (``kernels.PbfKernel``, ``FluidDef.pbf_kernel``): None or poly6 sums the density with poly6
    and takes the constraint's gradient from the spiky kernel (Macklin & Müller 2013); the spiky
    and Wendland kernels sum it so that the gradient is the density's own. The tables of
    ``bounds``, ``body`` and ``wall`` must be summed with the same kernel.

    The kernels' constants are taken out of the pair sums (the pairs carry (h² − r²)³ and
    (h − r)² r̂ only) and put back on the per-particle sums; the density and the squared
    gradient norm share one complex scatter, so an iteration scatters three complex arrays.
    """
    n = len(z)
    m = len(i)
    dz, r2, q = pair_separation(z, i, j, h, work)
    # Per pair: real (h² − r²)³ for ρ (eq. 1), imag (h − r)⁴ for Σ|∇_j C_i|² (eq. 11), in the
    # memory of z_j's gather (done with): an iteration streams through four arrays of pairs.
    sums = work("zj", m, complex)
    code = POLY6 if kernel is None else kernel.code
    if code == POLY6:
        np.multiply(q, q, out=sums.real)
        sums.real *= q
    r = np.sqrt(r2, out=r2)
    s = np.subtract(h, r, out=q)
    np.maximum(s, 0.0, out=s)
    if code != POLY6:
        # The kernel's own density, whose gradient is the one the step takes.
        sums.real[:] = kernel.terms(None, s)
    if code == WENDLAND:
        # Wendland's slope s³ r: the step below divides it by r again (s² for the others).
        s = np.multiply(s * s * s, r, out=s)
        # It vanishes at r = 0, so coincident particles would stay stacked: such a pair steps
        # along its golden-angle direction with the slope's peak, at r = h/4 (``coincident_slope``).
        s[r < 1e-9] = coincident_slope(h)
    else:
        s *= s
    np.multiply(s, s, out=sums.imag)
    # ∇W(p_i − p_j) = cs · slope · r̂: the pair's unit-free gradient slope · (p_i − p_j)/r.
    grad = _spiky_direction(dz, r, s, i)
    per_particle = vector_total(i, j, sums, n)
    rho = per_particle.real + (h**6 if code == POLY6 else float(kernel.terms(None, np.float64(h))))
    wall_grad = bound_grad = None
    if inv_mass is not None and bounds is not None:
        psi, bound_grad = bound_density(z, *bounds)
        rho += psi
        wall_grad = bound_grad
    if body is not None:
        body_k, body_psi, body_g = body
        rho += sum_at(body_k, body_psi, n)
        body_grad = np.zeros(n, dtype=complex)
        np.add.at(body_grad, body_k, body_g)
    if wall is not None:
        rho += wall[0]
        wall_grad = wall[1] if wall_grad is None else wall_grad + wall[1]
    rho *= (4.0 / (math.pi * h**8)) * mass
    c = np.divide(rho, rho0, out=work("lam", n))
    c -= 1.0
    np.maximum(c, 0.0, out=c)
    # ∇_{p_i} C_i = k Σ_j grad_ij with k = (m/ρ0) cs; λ_i (eq. 11) scaled by k so that the
    # position step is Σ (λ_i + λ_j) grad_ij (eq. 12) with no constant per pair.
    k = (mass / rho0) * gradient_constant(code, h, 1.0 if kernel is None else kernel.scale)
    ref = grad_ref * (mass / rho0) ** 2
    if code != POLY6:
        ref *= kernel.ref_ratio
    gsum = vector_difference(i, j, grad, n)
    if wall_grad is not None:
        gsum += wall_grad
    if body is not None:
        gsum += body_grad
    # gsum is done with: its parts are squared in place.
    denom = squared_length(gsum, work("denom", n), gsum.view(np.float64))
    if inv_mass is not None:
        # w_i |∇_i C_i|² + Σ_j w_j |∇_j C_i|²: each neighbour's share carries its own w.
        denom *= inv_mass
        s4 = sums.imag.copy()
        denom += sum_at(i, s4 * inv_mass.take(j), n)
        denom += sum_at(j, s4 * inv_mass.take(i), n)
    else:
        denom += per_particle.imag
    denom *= k
    denom += relaxation * ref / k
    lam = np.divide(c, denom, out=c)
    lam *= -omega
    coef = np.take(lam, i, out=r, mode="clip")
    coef += np.take(lam, j, out=s, mode="clip")  # s (s2/r) is done with
    if scorr_k > 0.0:
        # Artificial pressure pushes close pairs apart (anti-clumping). Dividing by the lattice
        # gradient sum makes k the constraint violation it is equivalent to.
        ratio = sums.real / density_share(h * h - scorr_dq * scorr_dq, np.float64(h - scorr_dq), kernel)
        coef -= (omega * scorr_k * k / ref) * ratio**scorr_n
    grad *= coef
    if inv_mass is not None:
        step = vector_difference(i, j, grad, n)
        if bound_grad is not None:
            step += 2.0 * lam * bound_grad
        z += inv_mass * step
        if wall is not None:
            np.multiply(lam, inv_mass, out=wall[2])
            z += wall[2] * wall[1]
        return rho
    z += vector_difference(i, j, grad, n)
    if wall is not None:
        wall[2][:] = lam
        z += wall[2] * wall_grad
    return rho


def lattice_beyond_wall(spacing: float, h: float, samples: int = 64):
    """The rest lattice continued beyond a flat wall, seen from a particle at distance
    d = k·step (k = 0 … ``samples``, step = h/samples) in front of it: (step, dy, r, q, s), each
    of shape (samples + 1, rows, columns) over the lattice points (columns a·spacing, rows
    spacing/2 + b·spacing beyond the wall): dy their distance along the normal, r their distance,
    q = max(h² − r², 0) and s = max(h − r, 0). ``bound_rows`` and ``body_rows.row_tables`` sum
    poly6's and the spiky gradient's terms over them."""
    step = h / samples
    d = np.arange(samples + 1) * step
    reach = int(np.ceil(h / spacing)) + 1
    cols = np.arange(-reach, reach + 1) * spacing
    rows = spacing / 2 + np.arange(reach + 1) * spacing
    dy = d[:, None, None] + rows[None, :, None]
    r = np.hypot(cols[None, None, :], dy)
    q = np.maximum(h * h - r * r, 0.0)
    s = np.maximum(h - r, 0.0)
    return step, dy, r, q, s


def bound_rows(spacing: float, h: float, samples: int = 64, kernel: PbfKernel | None = None):
    """The rest lattice's rows beyond a flat wall, seen from a particle at distance d in [0, h]
    from it: (step, Ψ, G) with Ψ[k] = Σ (h² − r²)³ and G[k] = Σ (h − r)² (d_⊥/r) over the lattice
    points of ``lattice_beyond_wall`` at d = k·step (poly6's and the spiky gradient's sums
    without their constants, as ``project_density`` carries its pairs; another ``kernel``'s
    ``terms`` and ``slope`` in their place). A particle at rest a radius from the wall then has
    the rest lattice's density."""
    step, dy, r, q, s = lattice_beyond_wall(spacing, h, samples)
    psi = density_share(q, s, kernel).sum(axis=(1, 2))
    g = (gradient_share(r, s, kernel) * dy / r).sum(axis=(1, 2))
    return step, psi, g


def bound_density(z: np.ndarray, box, rows):
    """Per particle at ``z`` (complex): the bound rows' Ψ (as ``project_density``'s density sums)
    and their gradient Σ G(d) n̂ (complex, n̂ pointing from each bound into the box) for the four
    sides of ``box`` = (x0, y0, x1, y1); ``rows`` from ``bound_rows``."""
    step, psi_table, g_table = rows
    x0, y0, x1, y1 = box
    samples = np.arange(len(psi_table)) * step
    psi = np.zeros(len(z))
    grad = np.zeros(len(z), dtype=complex)
    for d, normal in ((z.real - x0, 1.0), (x1 - z.real, -1.0), (z.imag - y0, 1j), (y1 - z.imag, -1j)):
        psi += np.interp(d, samples, psi_table, right=0.0)
        grad += np.interp(d, samples, g_table, right=0.0) * normal
    return psi, grad


def coincident_slope(h: float) -> float:
    """Wendland's slope s³ r at its peak, r = h/4: (3h/4)³ · h/4 = 0.10546875 h⁴ (units⁴), the
    slope a coincident pair (r < 1e-9) steps with along its golden-angle direction. The kernel's
    own slope there is 0, and a stack of particles at one point (a corner clamps them there)
    would never come apart."""
    return 0.10546875 * h ** 4


def _spiky_direction(dz: np.ndarray, r: np.ndarray, s2: np.ndarray, i: np.ndarray) -> np.ndarray:
    """s2 · dz / r per pair (complex): the spiky gradient without its constant, for s2 = (h − r)².
    Coincident pairs (r < 1e-9) point along the golden-angle direction of their first particle
    (as ``_unit``); particles clamped into one corner make them common. Overwrites ``dz`` with
    the result and ``s2`` with s2 / r (``r`` is left as it was)."""
    if not len(r) or float(r.min()) >= 1e-9:
        np.divide(s2, r, out=s2)
        return np.multiply(dz, s2, out=dz)
    tiny = np.flatnonzero(r < 1e-9)
    held = r.take(tiny)
    r[tiny] = 1.0
    np.divide(s2, r, out=s2)
    r[tiny] = held
    out = np.multiply(dz, s2, out=dz)
    out[tiny] = s2.take(tiny) * np.exp(1j * GOLDEN * i.take(tiny))
    return out


def chebyshev_weight(iteration: int, rho: float, previous_weight: float) -> float:
    """Weight ω_k of the Chebyshev semi-iterative method for iteration ``iteration`` (from 0):
    ω_0 = 1, ω_1 = 2/(2 − ρ²), ω_k = 4/(4 − ρ² ω_{k−1}) (Wang 2015, eq. 12); each iterate is
    then x_k = x_{k−1} + ω_k (x̂_k − x_{k−1}), where x̂_k is the plain Jacobi result.

    ``rho`` is an estimate of the Jacobi iteration's spectral radius: too small and little is
    gained, too large and the extrapolation overshoots and diverges.
    """
    if iteration == 0:
        return 1.0
    if iteration == 1:
        return 2.0 / (2.0 - rho * rho)
    return 4.0 / (4.0 - rho * rho * previous_weight)


def xsph_viscosity(
    v: np.ndarray,
    i: np.ndarray,
    j: np.ndarray,
    dz: np.ndarray,
    r2: np.ndarray,
    q: np.ndarray,
    rho: np.ndarray,
    h: float,
    mass: float,
    strength: float,
    work=FRESH,
    inv_mass: np.ndarray | None = None,
    full: np.ndarray | None = None,
    surface: float = 1.0,
) -> np.ndarray:
    """Central XSPH velocity smoothing (Schechter & Bridson 2012, projected on the pair axis):

        v_i += c Σ_j (2m/(ρ_i + ρ_j)) W_ij ((v_j − v_i)·r̂_ij) r̂_ij

    The pair weight uses the mean density of the pair, so each pair exchanges equal and opposite
    momentum (total momentum is conserved exactly), and the exchange lies along r_ij, so it has no
    torque (angular momentum is conserved) and leaves rigid rotation alone. ``dz``, ``r2`` and
    ``q`` are ``pair_separation``'s: the pairs' separations z_i − z_j, their squares and
    max(h² − r², 0). Returns the new velocity array. ``work``: a ``scratch.Scratch`` for the pair
    temporaries, or fresh arrays (``q`` is overwritten). The temporaries are the density
    iteration's own ("zj" besides ``pair_separation``'s) and one more: the pass runs on memory
    the iterations have just used, not on six arrays of its own that they had pushed out of
    the caches. ``inv_mass`` (n,) w = m0/m, or None:
    particle i then takes 2 w_i/(w_i + w_j) of the pair's exchange and j 2 w_j/(w_i + w_j)
    (momenta equal and opposite, the relative velocity damped as between equal masses).
    ``full`` (n,) bool, or None: a pair with a particle that is not full (below ``FULL`` ρ0: the
    free surface, spray) exchanges only ``surface`` times as much (``FluidDef.xsph_surface``).

    The constant 2·c·m·(4/(π h⁸)) of W_poly6 goes on the per-particle sums, not on the pairs.
    """
    if strength <= 0.0 or len(i) == 0:
        return v
    m = len(i)
    # Two complex work arrays besides dz, r2 and q, each reused as soon as it is done with.
    zj = work("zj", m, complex)
    lj = work("lj", m, complex)
    w = np.multiply(np.multiply(q, q, out=lj.view(np.float64)[:m]), q, out=q)  # (q·q)·q, in q
    # ((v_j − v_i)·r_ij)/(r² (ρ_i + ρ_j)): the velocity difference's part along the pair axis
    # over the pair's density, 0 where r = 0.
    dv = np.take(v, j, out=zj, mode="clip")
    dv -= np.take(v, i, out=lj, mode="clip")
    prod = np.multiply(dv.view(np.float64), np.ascontiguousarray(dz).view(np.float64), out=lj.view(np.float64))
    w *= np.add(prod[0::2], prod[1::2], out=zj.view(np.float64)[:m])
    den = np.take(rho, i, out=lj.view(np.float64)[:m], mode="clip")
    den += np.take(rho, j, out=zj.view(np.float64)[:m], mode="clip")
    den *= r2
    if float(r2.min()) <= 0.0:
        den[r2 <= 0.0] = np.inf
    w /= den
    if full is not None:
        w *= np.where(full.take(i) & full.take(j), 1.0, surface)
    share = np.multiply(dz, w, out=zj)
    if inv_mass is not None:
        share *= 2.0 / (inv_mass.take(i) + inv_mass.take(j))
    dv_total = vector_difference(i, j, share, len(v))
    dv_total *= 2.0 * (4.0 / (math.pi * h**8)) * strength * mass
    if inv_mass is not None:
        dv_total *= inv_mass
    return v + dv_total

# -- compiled twins (numba, the ``fast`` extra; compiled lazily by ``backend.compiled_loop``) ----


def density_loop(z, pi, pj, h, mass):
    """The compiled twin of ``density``: ρ_i = Σ_j m W_poly6(r_ij), self term included."""
    n = z.shape[0]
    c6 = 4.0 / (math.pi * h**8)
    h2 = h * h
    rho = np.full(n, c6 * h2 * h2 * h2)
    for m in range(pi.shape[0]):
        a = pi[m]
        b = pj[m]
        d = z[a] - z[b]
        q = h2 - (d.real * d.real + d.imag * d.imag)
        if q > 0.0:
            w = c6 * q * q * q
            rho[a] += w
            rho[b] += w
    for k in range(n):
        rho[k] *= mass
    return rho


def project_density_loop(z, pi, pj, h, mass, rho0, relaxation, scorr_k, scorr_dq, scorr_n, grad_ref, omega,
                  work_n, work_pairs, clamp, clamped, clamped_previous, previous, weight, inv_mass,
                  bound_box, bound_step, bound_psi, bound_g, body_k, body_psi, body_g, wall_psi, wall_grad, wall_scale,
                  kernel_code, kernel_scale, ref_ratio):
    """The compiled twin of ``project_density`` (eq. 11-14) with the Chebyshev step and the bounds
    clamp fused in: one Jacobi PBF density iteration, in place on ``z``; returns the densities it saw.

    ``work_n`` (8, n) and ``work_pairs`` (3, pairs) are scratch arrays the caller reuses across
    iterations (allocating and zeroing them every iteration cost ~10 % of the step). ``clamp``
    (x_lo, y_lo, x_hi, y_hi) keeps the moved particles in that box (np.clip's rule), or is
    empty: the fluid's bounds between iterations, without two more passes over the particles.
    ``clamped`` (complex, n, or empty) accumulates each particle's move by that clamp.
    ``previous`` (complex, n, or empty) is the iterate before ``z`` for the Chebyshev step
    z ← previous + weight·(ẑ − previous), applied before the clamp; it then holds z's old value.
    The clamp's share of each position goes through the same step (``clamped_previous`` holds
    its value one iterate back), so ``clamped`` stays the part of the position the clamp caused.
    ``inv_mass`` (n,) w_i = m0/m_i, or None: every particle has m0 (the mass-weighted
    corrections of the module docstring; numba compiles the None case without them, so equal
    masses pay nothing in the pair loops). ``bound_box`` (x0, y0, x1, y1) or empty, with
    ``bound_step``, ``bound_psi`` and ``bound_g`` (``bound_rows``): the bounds' rows take part
    (weighted only). ``body_k``, ``body_psi``, ``body_g`` (complex): per frame of the bodies'
    rows (empty for none) its particle and the rows' Ψ and gradient at its position now
    (``body_rows.BodyRows.sums``), whatever the masses, in ρ and Σ∇W only. ``wall_psi``
    (n,) and ``wall_grad`` (complex, n), or empty: the walls' density, and ``wall_scale`` (n,)
    receives each particle's factor of its walls' step (``project_density``'s ``wall``).
    ``kernel_code``, ``kernel_scale``, ``ref_ratio``: the ``kernels.PbfKernel``'s ``code``, ``scale``
    and ``ref_ratio`` (``project_density``'s ``kernel``; poly6 takes none of them).
    """
    n = z.shape[0]
    npairs = pi.shape[0]
    c6 = 4.0 / (math.pi * h**8)
    consistent = kernel_code != POLY6  # the density's own gradient (spiky, Wendland)
    wendland = kernel_code == WENDLAND
    kappa = kernel_scale
    if not consistent:
        cs = -30.0 / (math.pi * h**5)
    elif wendland:
        cs = -20.0 * kappa * 4.0 / (math.pi * h**8)
    else:
        cs = -3.0 * kappa * 4.0 / (math.pi * h**8)
    h2 = h * h
    vol = mass / rho0
    x = work_n[0]
    y = work_n[1]
    gxs = work_n[2]
    gys = work_n[3]
    g2sum = work_n[4]
    lam = work_n[5]
    dx_acc = work_n[6]
    dy_acc = work_n[7]
    gx = work_pairs[0]
    gy = work_pairs[1]
    wpair = work_pairs[2]
    if not consistent:
        w0 = c6 * h2 * h2 * h2
    elif wendland:
        w0 = c6 * kappa * h2 * h2 * h  # s⁴ (5h − 4s) at s = h
    else:
        w0 = c6 * kappa * h * h2
    rho = np.empty(n)
    for k in range(n):
        x[k] = z[k].real
        y[k] = z[k].imag
        rho[k] = w0
        gxs[k] = 0.0
        gys[k] = 0.0
        g2sum[k] = 0.0
        dx_acc[k] = 0.0
        dy_acc[k] = 0.0
    for m in range(npairs):
        a = pi[m]
        b = pj[m]
        dx = x[a] - x[b]
        dy = y[a] - y[b]
        r2 = dx * dx + dy * dy
        q = h2 - r2
        if q <= 0.0:
            gx[m] = 0.0
            gy[m] = 0.0
            wpair[m] = 0.0
            continue
        r = math.sqrt(r2)
        s = h - r
        if wendland:
            w = c6 * kappa * (s * s) * (s * s) * (5.0 * h - 4.0 * s)
        elif consistent:
            w = c6 * kappa * s * s * s
        else:
            w = c6 * q * q * q
        wpair[m] = w
        rho[a] += w
        rho[b] += w
        if r < 1e-9:
            ux = math.cos(GOLDEN * a)
            uy = math.sin(GOLDEN * a)
        else:
            inv = 1.0 / r
            ux = dx * inv
            uy = dy * inv
        if wendland:
            # −20κ s³ r r̂: no 1/r at r → 0; a coincident pair takes the peak (``coincident_slope``).
            g = vol * cs * (s * s * s * r if r >= 1e-9 else 0.10546875 * h * h * h * h)
        else:
            g = vol * cs * s * s
        vx = g * ux
        vy = g * uy
        gx[m] = vx
        gy[m] = vy
        gxs[a] += vx
        gys[a] += vy
        gxs[b] -= vx
        gys[b] -= vy
        g2 = g * g
        if inv_mass is not None:
            g2sum[a] += g2 * inv_mass[b]
            g2sum[b] += g2 * inv_mass[a]
        else:
            g2sum[a] += g2
            g2sum[b] += g2
    walls = False
    if inv_mass is not None:
        walls = bound_box.shape[0] == 4
    if walls:
        # The bounds' rows (``bound_density``): Ψ into ρ, G n̂ into Σ∇W, kept in x/y of gw.
        last = bound_psi.shape[0] - 1
        for k in range(n):
            wx = 0.0
            wy = 0.0
            for side in range(4):
                if side == 0:
                    d = x[k] - bound_box[0]
                elif side == 1:
                    d = bound_box[2] - x[k]
                elif side == 2:
                    d = y[k] - bound_box[1]
                else:
                    d = bound_box[3] - y[k]
                t = d / bound_step
                if t >= last:
                    continue
                if t <= 0.0:
                    ps = bound_psi[0]
                    gs = bound_g[0]
                else:
                    e = int(t)
                    f = t - e
                    ps = bound_psi[e] + f * (bound_psi[e + 1] - bound_psi[e])
                    gs = bound_g[e] + f * (bound_g[e + 1] - bound_g[e])
                rho[k] += c6 * ps
                g = vol * cs * gs
                if side == 0:
                    wx += g
                elif side == 1:
                    wx -= g
                elif side == 2:
                    wy += g
                else:
                    wy -= g
            gxs[k] += wx
            gys[k] += wy
            # Kept for the step below: the rows' share moves the particle by w_k 2 λ_k G n̂.
            dx_acc[k] = wx
            dy_acc[k] = wy
    for r in range(body_k.shape[0]):
        # The bodies' rows (``BodyRows.sums``): Ψ into ρ, their gradient into Σ∇W (not into the step).
        k = body_k[r]
        rho[k] += c6 * body_psi[r]
        gxs[k] += vol * cs * body_g[r].real
        gys[k] += vol * cs * body_g[r].imag
    has_wall = wall_psi.shape[0] == n
    g0 = vol * cs
    if has_wall:
        # The walls' density (``wall_list``): Ψ into ρ, its gradient into Σ∇W and the step.
        for k in range(n):
            rho[k] += c6 * wall_psi[k]
            gxs[k] += g0 * wall_grad[k].real
            gys[k] += g0 * wall_grad[k].imag
    ref = grad_ref * vol * vol
    if consistent:
        ref *= ref_ratio  # the kernel's own gradient sum on the rest lattice
    soft = relaxation * ref
    for k in range(n):
        rho[k] *= mass
        c = rho[k] / rho0 - 1.0
        if c < 0.0:
            c = 0.0
        own = gxs[k] * gxs[k] + gys[k] * gys[k]
        if inv_mass is not None:
            own *= inv_mass[k]
        lam[k] = -omega * c / (own + g2sum[k] + soft)
        if inv_mass is not None:
            if walls:
                dx_acc[k] *= 2.0 * lam[k] * inv_mass[k]
                dy_acc[k] *= 2.0 * lam[k] * inv_mass[k]
        if has_wall:
            # The walls do not move: the particle alone takes the step along their gradient.
            c = lam[k] * g0 if inv_mass is None else lam[k] * inv_mass[k] * g0
            wall_scale[k] = c
            dx_acc[k] += c * wall_grad[k].real
            dy_acc[k] += c * wall_grad[k].imag
    use_scorr = scorr_k > 0.0
    scorr_scale = 0.0
    inv_wdq = 0.0
    if use_scorr:
        qd = h2 - scorr_dq * scorr_dq
        sd = h - scorr_dq
        if wendland:
            inv_wdq = 1.0 / (c6 * kappa * (sd * sd) * (sd * sd) * (5.0 * h - 4.0 * sd))
        elif consistent:
            inv_wdq = 1.0 / (c6 * kappa * sd * sd * sd)
        else:
            inv_wdq = 1.0 / (c6 * qd * qd * qd)
        scorr_scale = omega * scorr_k / ref
    for m in range(npairs):
        a = pi[m]
        b = pj[m]
        coef = lam[a] + lam[b]
        if use_scorr:
            ratio = wpair[m] * inv_wdq
            power = 1.0
            for _ in range(scorr_n):
                power *= ratio
            coef -= scorr_scale * power
        if inv_mass is not None:
            ca = coef * inv_mass[a]
            cb = coef * inv_mass[b]
            dx_acc[a] += ca * gx[m]
            dy_acc[a] += ca * gy[m]
            dx_acc[b] -= cb * gx[m]
            dy_acc[b] -= cb * gy[m]
        else:
            dx_acc[a] += coef * gx[m]
            dy_acc[a] += coef * gy[m]
            dx_acc[b] -= coef * gx[m]
            dy_acc[b] -= coef * gy[m]
    if previous.shape[0] == n:
        for k in range(n):
            old = previous[k]
            nx = x[k] + dx_acc[k]
            ny = y[k] + dy_acc[k]
            if weight != 1.0:
                nx = old.real + weight * (nx - old.real)
                ny = old.imag + weight * (ny - old.imag)
            previous[k] = complex(x[k], y[k])
            dx_acc[k] = nx - x[k]
            dy_acc[k] = ny - y[k]
            if clamped_previous.shape[0] == n:
                c_now = clamped[k]
                c_old = clamped_previous[k]
                clamped[k] = c_old + weight * (c_now - c_old)
                clamped_previous[k] = c_now
    if clamp.shape[0] == 4:
        x_lo, y_lo, x_hi, y_hi = clamp[0], clamp[1], clamp[2], clamp[3]
        track = clamped.shape[0] == n
        for k in range(n):
            fx = x[k] + dx_acc[k]
            fy = y[k] + dy_acc[k]
            zx = min(max(fx, x_lo), x_hi)
            zy = min(max(fy, y_lo), y_hi)
            z[k] = complex(zx, zy)
            if track:
                clamped[k] += complex(zx - fx, zy - fy)
    else:
        for k in range(n):
            z[k] += complex(dx_acc[k], dy_acc[k])
    return rho


def xsph_loop(v, z, pi, pj, rho, h, mass, strength, inv_mass, full, surface):
    """The compiled twin of ``xsph_viscosity`` (eq. 17, central, the pair's mean density); returns
    the new v. ``inv_mass`` (n,) w = m0/m, or empty (every particle m0); ``full`` (n,) bool, or
    empty (every pair takes ``strength``): a pair with a particle not full takes ``surface`` ×
    ``strength``."""
    weighted = inv_mass.shape[0] == v.shape[0]
    split = full.shape[0] == v.shape[0]
    c6 = 4.0 / (math.pi * h**8)
    h2 = h * h
    out = v.copy()
    for m in range(pi.shape[0]):
        a = pi[m]
        b = pj[m]
        d = z[a] - z[b]
        r2 = d.real * d.real + d.imag * d.imag
        q = h2 - r2
        if q <= 0.0 or r2 <= 0.0:
            continue
        w = strength * mass * c6 * q * q * q * 2.0 / (rho[a] + rho[b])
        if split and not (full[a] and full[b]):
            w *= surface
        dv = v[b] - v[a]
        dv = (w * (dv.real * d.real + dv.imag * d.imag) / r2) * d
        if weighted:
            dv = dv * (2.0 / (inv_mass[a] + inv_mass[b]))
            out[a] += inv_mass[a] * dv
            out[b] -= inv_mass[b] * dv
        else:
            out[a] += dv
            out[b] -= dv
    return out
