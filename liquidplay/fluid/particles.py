"""The fluid's particle storage: parallel arrays, one row per particle, and the four operations
that keep them parallel (append, keep, reorder, sort).

Positions and velocities are complex numbers x + iy (px, px/s): one gather per vector instead of
two. The rows are re-sorted into spatial cell order at every neighbour search, so a row index is
valid only until the next step; ``ids`` follow a particle. The optional arrays of the behaviours
(colour, lifetime, group; ``behaviours.ParticleExtras``) are kept parallel by the same
operations.
"""

from __future__ import annotations

import numpy as np

from liquidplay.fluid.neighbors import cell_order

__all__ = ["Particles"]


class Particles:
    """The particle state every pass reads and writes."""

    def __init__(self, extras) -> None:
        self.z = np.zeros(0, dtype=complex)
        """(n,) positions, complex px."""
        self.v = np.zeros(0, dtype=complex)
        """(n,) velocities, complex px/s."""
        self.kind = np.zeros(0, dtype=np.int16)
        """(n,) index of each particle's ``FluidKind``."""
        self.ids = np.zeros(0, dtype=np.int64)
        """(n,) stable ids, in the order particles were added."""
        self.rho = np.zeros(0, dtype=float)
        """(n,) densities from the last solver pass (mass/px²)."""
        self.wall_contacts = np.zeros(0, dtype=bool)
        """(n,) whether a wall, body or bound pushed the particle in the last substep."""
        self.touching = np.zeros(0, dtype=np.intp)
        """(n,) index in the contact report of the shape the particle touched, −1 for none."""
        self.extras = extras
        """The behaviours' optional arrays (``behaviours.ParticleExtras``)."""
        self.next_id = 0

    @property
    def count(self) -> int:
        return len(self.z)

    def append(self, z: np.ndarray, v: np.ndarray, kind: int, rest_density: float, now: float) -> np.ndarray:
        """Append particles at ``z`` with velocities ``v`` (complex), of ``kind``, at rest density,
        joining at fluid time ``now`` (s); returns their ids."""
        n = len(z)
        ids = np.arange(self.next_id, self.next_id + n, dtype=np.int64)
        self.next_id += n
        self.extras.append(self.kind, n, int(kind), now, z)
        self.z = np.concatenate((self.z, z))
        self.v = np.concatenate((self.v, v))
        self.kind = np.concatenate((self.kind, np.full(n, kind, dtype=np.int16)))
        self.ids = np.concatenate((self.ids, ids))
        self.rho = np.concatenate((self.rho, np.full(n, rest_density)))
        self.wall_contacts = np.concatenate((self.wall_contacts, np.zeros(n, dtype=bool)))
        self.touching = np.concatenate((self.touching, np.full(n, -1, dtype=np.intp)))
        return ids

    def keep(self, rows: np.ndarray) -> None:
        """Keep the rows ``rows`` (indices, in their order) of every array: removes the others
        and reorders the kept ones alike."""
        self.z = self.z.take(rows)
        self.v = self.v.take(rows)
        self.kind = self.kind.take(rows)
        self.ids = self.ids.take(rows)
        self.rho = self.rho.take(rows)
        self.wall_contacts = self.wall_contacts.take(rows)
        self.touching = self.touching.take(rows)
        self.extras.keep(rows)

    def remove(self, rows) -> int:
        """Remove the particles at ``rows``; returns how many were removed."""
        idx = np.unique(np.asarray(rows, dtype=np.intp))
        if len(idx) == 0:
            return 0
        keep = np.ones(self.count, dtype=bool)
        keep[idx] = False
        self.keep(np.flatnonzero(keep))
        return len(idx)

    def sort(self, h: float) -> None:
        """Reorder every array into the cell order of the positions for support ``h`` (fast
        gathers, valid pair search)."""
        self.keep(cell_order(self.z.real, self.z.imag, h))
