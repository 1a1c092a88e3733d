"""2D SPH smoothing kernels (Müller, Charypar & Gross 2003), normalised for two dimensions.

Every kernel has support radius ``h`` (Space units) and vanishes for ``r >= h``. The constants are
the 2D ones: the 3D constants 315/(64 π h⁹) and 45/(π h⁶) that many "2D" codes ship do not
integrate to one over a disc.

=========================  =====================================
poly6        W(r)          4/(π h⁸) (h² − r²)³
spiky        W(r)          10/(π h⁵) (h − r)³
spiky        ∇W(r)         −30/(π h⁵) (h − r)² r̂
viscosity    ∇²W(r)        40/(π h⁵) (h − r)
poly6        ∇W(r)         −24/(π h⁸) (h² − r²)² r
Wendland C²  W(r)          κ · 4/(π h⁸) (h − r)⁴ (h + 4r) (PBF's ``PbfKernel``, κ per lattice)
cubic spline W(q), q = r/h σ (6q³ − 6q² + 1) for q ≤ ½, 2σ (1 − q)³ for ½ < q < 1
cubic spline dW/dr         (6σ/h)(3q² − 2q) for ⅓ ≤ q ≤ ½, −(6σ/h)(1 − q)² for q > ½,
                           held at its peak −2σ/h for q < ⅓
=========================  =====================================

with σ = 40/(7π h²) (Koschier et al. 2019, "Smoothed particle hydrodynamics techniques for the
physics based simulation of fluids and solids", Eurographics tutorial). The cubic spline's slope
is held at its peak inside the inflection point (Thomas & Couchman 1992, MNRAS 257), so that a
pair never pushes apart more weakly the closer it is (no pairing); on the rest lattice at
h = 2 spacings no neighbour lies that close, so there the slope is the spline's exact
derivative. DFSPH (``dfsph``) and SPH (``sph``) sum their densities and take their pressure
gradients with it; its rest-lattice sum is within 0.1 % of the continuum's 1/spacing² and the
lattice's gradient moment −Σ_j (m/ρ0) x_j ∂W/∂x_j is 1.012 (poly6's density with the spiky
gradient: 0.874), so a pressure gradient is read at its size.

The functions are pure and vectorised: they take arrays of distances ``r`` (or squared distances)
and return arrays of the same shape. Values outside the support are zero.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "GOLDEN",
    "cubic_rest_mass",
    "cubic_slope",
    "cubic_spline",
    "poly6",
    "poly6_r2",
    "poly6_gradient_factor",
    "spiky",
    "spiky_density_scale",
    "PbfKernel",
    "density_share",
    "gradient_share",
    "pbf_kernel",
    "rest_lattice_distances",
    "spiky_gradient_factor",
    "viscosity_laplacian",
]

GOLDEN = 2.399963229728653
"""The golden angle (rad): the direction 2.4·i given to coincident particles i, deterministic and
never alike for neighbours, so pressure can push a stacked pair apart."""


def poly6_r2(r2: np.ndarray, h: float) -> np.ndarray:
    """Poly6 kernel W(r) = 4/(π h⁸)(h² − r²)³ from the squared distance ``r2`` (units⁻²)."""
    q = np.maximum(h * h - np.asarray(r2, dtype=float), 0.0)
    return (4.0 / (math.pi * h**8)) * q * q * q


def poly6(r: np.ndarray, h: float) -> np.ndarray:
    """Poly6 kernel W(r) = 4/(π h⁸)(h² − r²)³ for distances ``r`` (units⁻²); Müller 2003 eq. 20."""
    r = np.asarray(r, dtype=float)
    return poly6_r2(r * r, h)


def poly6_gradient_factor(r: np.ndarray, h: float) -> np.ndarray:
    """Scalar ``g`` with ∇W_poly6(r⃗) = g · r⃗, i.e. g = −24/(π h⁸)(h² − r²)² (units⁻⁴).

    Used for the colour-field normal of Müller's surface tension.
    """
    r = np.asarray(r, dtype=float)
    q = np.maximum(h * h - r * r, 0.0)
    return (-24.0 / (math.pi * h**8)) * q * q


def spiky(r: np.ndarray, h: float) -> np.ndarray:
    """Spiky kernel W(r) = 10/(π h⁵)(h − r)³ (units⁻²); Müller 2003 eq. 21, 2D constant."""
    q = np.maximum(h - np.asarray(r, dtype=float), 0.0)
    return (10.0 / (math.pi * h**5)) * q * q * q


def spiky_gradient_factor(r: np.ndarray, h: float) -> np.ndarray:
    """Scalar ``g`` with ∇W_spiky(r⃗) = g · r̂, i.e. g = −30/(π h⁵)(h − r)² (units⁻³).

    Multiply by the unit vector r̂ = r⃗/r from the neighbour to the particle.
    """
    q = np.maximum(h - np.asarray(r, dtype=float), 0.0)
    return (-30.0 / (math.pi * h**5)) * q * q


def viscosity_laplacian(r: np.ndarray, h: float) -> np.ndarray:
    """Viscosity kernel Laplacian ∇²W(r) = 40/(π h⁵)(h − r) (units⁻⁴); Müller 2003 eq. 22, 2D."""
    q = np.maximum(h - np.asarray(r, dtype=float), 0.0)
    return (40.0 / (math.pi * h**5)) * q


def rest_lattice_distances(spacing: float, h: float) -> np.ndarray:
    """Distances (units) from one particle of a square lattice of ``spacing`` to the lattice's
    points within ``h``, itself (0) included: the rest state the kernels' sums are calibrated on."""
    reach = int(np.ceil(h / spacing)) + 1
    g = np.arange(-reach, reach + 1) * spacing
    x, y = np.meshgrid(g, g)
    r = np.hypot(x, y).ravel()
    return r[r < h]


def spiky_density_scale(spacing: float, h: float) -> float:
    """κ = Σ (h² − r²)³ / Σ (h − r)³ over a square lattice of ``spacing`` around one particle
    (self included), units². PBF's consistent kernel (``FluidDef.pbf_kernel = "spiky"``) sums
    its density as κ (h − r)³ a pair in place of poly6's (h² − r²)³: the rest lattice then has
    the same sum, so the particle mass calibrated on poly6 puts it at ρ0 under either kernel."""
    r = rest_lattice_distances(spacing, h)
    q = h * h - r * r
    s = h - r
    return float((q * q * q).sum() / (s * s * s).sum())


POLY6, SPIKY, WENDLAND = 0, 1, 2
"""``PbfKernel.code``: the compiled loops' switch between PBF's density kernels."""


@dataclass(frozen=True)
class PbfKernel:
    """PBF's density kernel (``FluidDef.pbf_kernel``) as the pair loops carry it: a pair's density
    share without the constant 4/(π h⁸) (``terms``) and its gradient's radial factor without its
    constant (``slope``: ∇W = ``gradient_constant`` · slope · r̂).

    - ``POLY6`` (Macklin & Müller 2013): density (h² − r²)³, gradient the spiky kernel's
      −30/(π h⁵) (h − r)² r̂, which is not the density's own.
    - ``SPIKY``: density κ (h − r)³ (``spiky_density_scale``) and its own gradient.
    - ``WENDLAND``: Wendland's C² function (Wendland 1995; Dehnen & Aly 2012, MNRAS 425),
      W ∝ (1 − q)⁴ (1 + 4q) with q = r/h, written κ s⁴ (5h − 4s) with s = h − r; its own gradient
      is −20 κ s³ r r̂, so ∇W = −20 κ · 4/(π h⁸) · s³ (p_i − p_j) needs no division by r. Its
      gradient vanishes as r → 0, and its Fourier transform is positive, which keeps SPH
      particles from pairing at any neighbour count (Dehnen & Aly). A line of particles one wide
      sums to the rest lattice's density at 0.72 spacings apart (0.63 at h = 2.3 spacings; spiky
      0.70, poly6 0.57), so, as under the spiky kernel, the constraint can hold a column up on a
      wall (``benchmarks/RESULTS.md``, "PBF on Wendland's kernel").

    ``scale`` κ (units² for spiky, units for Wendland; 1 for poly6) gives the rest lattice the
    sum of poly6's, so the particle mass calibrated on poly6 puts it at ρ0 under every kernel.
    ``ref_ratio`` is the rest lattice's Σ|∇W|² over the spiky gradient's: PBF's relaxation ε is
    relative to the kernel's own gradient sum.
    """

    code: int
    h: float
    scale: float
    ref_ratio: float

    def terms(self, q: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Density shares without 4/(π h⁸), from q = max(h² − r², 0) and s = max(h − r, 0)."""
        if self.code == POLY6:
            return q * q * q
        if self.code == SPIKY:
            return self.scale * s * s * s
        return self.scale * (s * s) * (s * s) * (5.0 * self.h - 4.0 * s)

    def slope(self, r: np.ndarray, s: np.ndarray) -> np.ndarray:
        """The gradient's radial factor without ``gradient_constant``: s² (poly6's step, spiky), s³ r (Wendland)."""
        if self.code == WENDLAND:
            return s * s * s * r
        return s * s

    @property
    def gradient_constant(self) -> float:
        """The constant c of a pair's gradient c · slope · r̂, in the density sum's units."""
        return gradient_constant(self.code, self.h, self.scale)


def gradient_constant(code: int, h: float, scale: float) -> float:
    """``PbfKernel.gradient_constant`` from its parts: −30/(π h⁵) for poly6's step, the density's
    own −3κ · 4/(π h⁸) (spiky) and −20κ · 4/(π h⁸) (Wendland)."""
    if code == POLY6:
        return -30.0 / (math.pi * h**5)
    if code == SPIKY:
        return -3.0 * scale * 4.0 / (math.pi * h**8)
    return -20.0 * scale * 4.0 / (math.pi * h**8)


def pbf_kernel(name: str, spacing: float, h: float) -> PbfKernel:
    """The ``PbfKernel`` called ``name`` ("poly6", "spiky", "wendland") for a rest lattice of
    ``spacing`` and support ``h``."""
    code = ("poly6", "spiky", "wendland").index(name)
    if code == POLY6:
        return PbfKernel(POLY6, h, 1.0, 1.0)
    if code == SPIKY:
        scale = spiky_density_scale(spacing, h)
        return PbfKernel(SPIKY, h, scale, (gradient_constant(SPIKY, h, scale) * math.pi * h**5 / 30.0) ** 2)
    r = rest_lattice_distances(spacing, h)
    q, s = h * h - r * r, h - r
    scale = float((q * q * q).sum() / (s**4 * (5.0 * h - 4.0 * s)).sum())
    kernel = PbfKernel(WENDLAND, h, scale, 1.0)
    others = r[r > 0]
    own = (kernel.gradient_constant * kernel.slope(others, h - others)) ** 2
    spiky_sum = (spiky_gradient_factor(others, h)) ** 2
    return PbfKernel(WENDLAND, h, scale, float(own.sum() / spiky_sum.sum()))


def density_share(q: np.ndarray, s: np.ndarray, kernel: PbfKernel | None) -> np.ndarray:
    """A pair's (or a lattice point's) share of PBF's density sum without 4/(π h⁸): (h² − r²)³
    from ``q`` for poly6 (``kernel`` None), else ``kernel.terms``."""
    return q * q * q if kernel is None or kernel.code == POLY6 else kernel.terms(q, s)


def gradient_share(r: np.ndarray, s: np.ndarray, kernel: PbfKernel | None) -> np.ndarray:
    """The radial factor of a pair's constraint gradient without its constant: (h − r)² for
    poly6's step (``kernel`` None), else ``kernel.slope``."""
    return s * s if kernel is None or kernel.code == POLY6 else kernel.slope(r, s)


def cubic_spline(q: np.ndarray, h: float) -> np.ndarray:
    """2D cubic spline W(q), q = r/h (units⁻²); zero from q = 1."""
    q = np.asarray(q, dtype=float)
    s = 40.0 / (7.0 * math.pi * h * h)
    inner = s * (6.0 * q * q * q - 6.0 * q * q + 1.0)
    t = np.maximum(1.0 - q, 0.0)
    return np.where(q <= 0.5, inner, 2.0 * s * t * t * t)


def cubic_slope(q: np.ndarray, h: float) -> np.ndarray:
    """dW/dr of the 2D cubic spline (units⁻³), held at its peak −2σ/h for q < 1/3."""
    q = np.asarray(q, dtype=float)
    c = 6.0 * 40.0 / (7.0 * math.pi * h * h * h)
    t = np.maximum(1.0 - q, 0.0)
    outer = -c * t * t
    inner = c * (3.0 * q * q - 2.0 * q)
    return np.where(q < 1.0 / 3.0, -c / 3.0, np.where(q <= 0.5, inner, outer))


def cubic_rest_mass(spacing: float, h: float, rho0: float) -> tuple[float, int]:
    """Mass that puts a square lattice of ``spacing`` at exactly ``rho0`` under the cubic spline,
    and the number of neighbours a lattice particle has within h."""
    r = rest_lattice_distances(spacing, h)
    return rho0 / float(cubic_spline(r / h, h).sum()), int((r > 0).sum())
