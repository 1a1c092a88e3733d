"""Sums over particle pairs, scattered back to the particles (the numpy reference's gather/scatter).

``np.bincount`` with weights returns float64, except when the index is empty: then it returns
int64 zeros, and an in-place ``+= float`` on the result fails. A frame in which no two particles
are neighbours is ordinary (a spray of drops, the first frame of a spout), so every pair sum of
the numpy backend goes through these functions, which always return float64.
"""

from __future__ import annotations

import numpy as np

__all__ = ["sum_at", "pair_difference", "pair_total"]


def sum_at(index: np.ndarray, weights: np.ndarray, n: int) -> np.ndarray:
    """(n,) float64: ``out[k] = Σ weights[m]`` over the m with ``index[m] == k``."""
    return np.bincount(index, weights=weights, minlength=n).astype(np.float64, copy=False)


def pair_difference(i: np.ndarray, j: np.ndarray, weights: np.ndarray, n: int) -> np.ndarray:
    """Antisymmetric pair sum: each pair adds ``w`` to particle i and −``w`` to particle j
    (equal and opposite, as forces and position corrections are)."""
    return sum_at(i, weights, n) - sum_at(j, weights, n)


def pair_total(i: np.ndarray, j: np.ndarray, weights: np.ndarray, n: int) -> np.ndarray:
    """Symmetric pair sum: each pair adds ``w`` to both of its particles (densities, weights)."""
    return sum_at(i, weights, n) + sum_at(j, weights, n)
