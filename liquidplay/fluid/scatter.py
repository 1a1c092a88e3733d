"""Sums over particle pairs, scattered back to the particles (the numpy reference's gather/scatter).

Every pair sum of the numpy backend goes through these functions, which always return float64
(or complex128): a frame in which no two particles are neighbours is ordinary (a spray of drops,
the first frame of a spout). Each side is summed with ``np.add.at``, one addition after another
in pair order: the same sums as ``np.bincount``'s (which returns int64 zeros for an empty index,
on which an in-place ``+= float`` fails), and faster, most of all for strided weights such as a
complex array's ``.real``, which ``bincount`` copies first (10k dam break: 1.15 against 1.24 ns a
pair contiguous, 1.17 against 1.69 strided).

Vectors (complex x + iy) go through ``vector_difference`` / ``vector_total`` /
``vector_pair_difference``: one ``np.add.at`` of complex weights per side costs about what one
float scatter does (numpy ≥ 1.25 has a fast path for 1-D ``add.at``), so a vector sum is half
the scatters of summing its parts.
"""

from __future__ import annotations

import numpy as np

__all__ = ["sum_at", "pair_difference", "pair_total", "vector_difference", "vector_pair_difference", "vector_total",
           "squared_length"]


def sum_at(index: np.ndarray, weights: np.ndarray, n: int) -> np.ndarray:
    """(n,) float64: ``out[k] = Σ weights[m]`` over the m with ``index[m] == k``, added in order
    from 0 (``index`` holds particles 0 … n − 1)."""
    out = np.zeros(n)
    np.add.at(out, index, weights)
    return out


def pair_difference(i: np.ndarray, j: np.ndarray, weights: np.ndarray, n: int) -> np.ndarray:
    """Antisymmetric pair sum: each pair adds ``w`` to particle i and −``w`` to particle j
    (equal and opposite, as forces and position corrections are)."""
    return sum_at(i, weights, n) - sum_at(j, weights, n)


def pair_total(i: np.ndarray, j: np.ndarray, weights: np.ndarray, n: int) -> np.ndarray:
    """Symmetric pair sum: each pair adds ``w`` to both of its particles (densities, weights)."""
    return sum_at(i, weights, n) + sum_at(j, weights, n)


def vector_difference(i: np.ndarray, j: np.ndarray, w: np.ndarray, n: int) -> np.ndarray:
    """``pair_difference`` of complex weights (vectors): (n,) complex, ``+w`` at i, ``−w`` at j,
    summed in pair order."""
    out = np.zeros(n, dtype=complex)
    np.add.at(out, i, w)
    np.subtract.at(out, j, w)
    return out


def vector_pair_difference(i: np.ndarray, j: np.ndarray, w: np.ndarray, n: int) -> np.ndarray:
    """``pair_difference`` of complex weights: (n,) complex, the i side and the j side each summed
    apart in pair order, then subtracted. Its parts are bit for bit ``pair_difference`` of the
    real and of the imaginary parts (with two complex scatters instead of four float ones);
    ``vector_difference`` instead subtracts the j side from the i side's running sum (another
    rounding, one accumulator)."""
    plus = np.zeros(n, dtype=complex)
    np.add.at(plus, i, w)
    minus = np.zeros(n, dtype=complex)
    np.add.at(minus, j, w)
    plus -= minus
    return plus


def vector_total(i: np.ndarray, j: np.ndarray, w: np.ndarray, n: int) -> np.ndarray:
    """``pair_total`` of complex weights: (n,) complex, ``w`` at both i and j. Two float sums over
    the same pairs ride in one call as real and imaginary parts."""
    out = np.zeros(n, dtype=complex)
    np.add.at(out, i, w)
    np.add.at(out, j, w)
    return out


def squared_length(z: np.ndarray, out: np.ndarray | None = None, work: np.ndarray | None = None) -> np.ndarray:
    """|z|² of complex ``z`` (float64, into ``out`` if given): the real and imaginary parts squared
    in one pass over the interleaved pairs, then added (half the passes of ``z.real**2 +
    z.imag**2``, and the same rounding). ``work``: a float array of 2·len(z) for the squares."""
    sq = np.square(np.ascontiguousarray(z, dtype=complex).view(np.float64), out=work)
    return np.add(sq[0::2], sq[1::2], out=out)
