"""Position Based Fluids (Macklin & Müller 2013), the default game solver.

Each substep predicts positions under gravity, then projects the density constraint
C_i = ρ_i/ρ0 − 1 (eq. 1) a few Jacobi iterations:

    λ_i  = −C_i / (Σ_k |∇_k C_i|² + ε)                      (eq. 11)
    Δp_i = (1/ρ0) Σ_j m (λ_i + λ_j + s_corr) ∇W_spiky(p_i − p_j)  (eq. 12, 14)
    s_corr = −k (W_poly6(r) / W_poly6(Δq))ⁿ                  (eq. 13)

Only compression is corrected (C clamped at 0): the free surface is not pulled together, which is
the instability the paper's s_corr addresses and which the clamp removes for games. Velocities come
from the position change, then XSPH viscosity smooths them (eq. 17).

Positions and velocities are complex numbers (x + iy): one gather per vector instead of two.
All functions are pure over arrays; ``i, j`` are the unique neighbour pairs (i < j).
"""

from __future__ import annotations

import numpy as np

from liquidplay.fluid.kernels import poly6_r2, spiky_gradient_factor
from liquidplay.fluid.scatter import pair_difference, pair_total

__all__ = ["pair_geometry", "density", "project_density", "chebyshev_weight", "xsph_viscosity",
           "rest_lattice_sums"]


def pair_geometry(z: np.ndarray, i: np.ndarray, j: np.ndarray):
    """Separation ``dz = z_i − z_j`` (complex), squared distance and distance for each pair.

    Coincident particles (r = 0) get a tiny deterministic separation direction so that pressure
    can push them apart; without it they would stay stacked forever.
    """
    dz = z.take(i) - z.take(j)
    r2 = dz.real * dz.real + dz.imag * dz.imag
    r = np.sqrt(r2)
    return dz, r2, r


def _unit(dz: np.ndarray, r: np.ndarray, i: np.ndarray) -> np.ndarray:
    tiny = r < 1e-9
    out = dz / np.where(tiny, 1.0, r)
    if np.any(tiny):
        # Golden-angle directions by particle index: deterministic and never all alike.
        out[tiny] = np.exp(1j * 2.399963229728653 * i[tiny])
    return out


def density(n: int, i: np.ndarray, j: np.ndarray, r2: np.ndarray, h: float, mass: float) -> np.ndarray:
    """SPH density ρ_i = Σ_j m W_poly6(r_ij), self term included (mass per unit²)."""
    w = poly6_r2(r2, h)
    rho = pair_total(i, j, w, n)
    rho += poly6_r2(0.0, h)
    rho *= mass
    return rho


def rest_lattice_sums(spacing: float, h: float) -> tuple[float, float]:
    """Σ W_poly6 and Σ |∇W_spiky|² over a square lattice of ``spacing`` around one particle.

    The fluid calibrates its particle mass so that this lattice is exactly at rest density, and
    scales the PBF relaxation and s_corr by the lattice's constraint-gradient sum, so that the
    tuning values stay dimensionless whatever the spacing.
    """
    reach = int(np.ceil(h / spacing)) + 1
    g = np.arange(-reach, reach + 1) * spacing
    x, y = np.meshgrid(g, g)
    r = np.hypot(x, y).ravel()
    r = r[r < h]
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
) -> np.ndarray:
    """One Jacobi iteration of the PBF density constraint; returns the densities it saw.

    ``z`` is moved in place. ``relaxation`` (ε) and ``scorr_k`` are dimensionless: they are
    multiplied by ``grad_ref``, the constraint-gradient sum of a particle in the rest lattice.
    """
    n = len(z)
    dz, r2, r = pair_geometry(z, i, j)
    rho = density(n, i, j, r2, h, mass)
    c = np.maximum(rho / rho0 - 1.0, 0.0)
    unit = _unit(dz, r, i)
    # ∇_{p_i} C_i contribution from pair (i, j): (m/ρ0) ∇W_spiky(p_i − p_j).
    g = (mass / rho0) * spiky_gradient_factor(r, h)
    gvec = g * unit
    grad_x = pair_difference(i, j, gvec.real, n)
    grad_y = pair_difference(i, j, gvec.imag, n)
    g2 = g * g
    denom = grad_x * grad_x + grad_y * grad_y
    denom += pair_total(i, j, g2, n)
    ref = grad_ref * (mass / rho0) ** 2
    lam = -c / (denom + relaxation * ref)
    coef = lam.take(i) + lam.take(j)
    if scorr_k > 0.0:
        w_dq = poly6_r2(scorr_dq * scorr_dq, h)
        ratio = poly6_r2(r2, h) / w_dq
        # Artificial pressure pushes close pairs apart (anti-clumping). Dividing by the lattice
        # gradient sum makes k the constraint violation it is equivalent to.
        coef -= scorr_k * ratio**scorr_n / ref
    step = (omega * coef) * gvec
    dx = pair_difference(i, j, step.real, n)
    dy = pair_difference(i, j, step.imag, n)
    z += dx + 1j * dy
    return rho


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
    r2: np.ndarray,
    rho: np.ndarray,
    h: float,
    mass: float,
    strength: float,
) -> np.ndarray:
    """XSPH velocity smoothing v_i += c Σ_j (m/ρ_j)(v_j − v_i) W_ij (Schechter & Bridson 2012).

    The pair weight uses the mean density of the pair, so each pair exchanges equal and opposite
    momentum: total momentum is conserved exactly. Returns the new velocity array.
    """
    if strength <= 0.0 or len(i) == 0:
        return v
    n = len(v)
    w = poly6_r2(r2, h) * (strength * mass)
    dv = v.take(j) - v.take(i)
    share = (2.0 * w / (rho.take(i) + rho.take(j))) * dv
    ax = pair_difference(i, j, share.real, n)
    ay = pair_difference(i, j, share.imag, n)
    return v + (ax + 1j * ay)
