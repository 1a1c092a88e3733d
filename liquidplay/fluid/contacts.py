"""``FluidContacts``: what the particles touched in the last ``Fluid.step``, as plain data."""

from __future__ import annotations

from dataclasses import InitVar, dataclass, field

import numpy as np

__all__ = ["FluidContacts"]


@dataclass(frozen=True)
class FluidContacts:
    """What the particles touched during the last ``Fluid.step``: data, not callbacks.

    ``shapes`` lists every shape the fluid interacts with (static walls, the shapes of dynamic and
    kinematic bodies, sensors of any body), in that order. Row ``s`` of ``counts`` and
    ``impulses`` belongs to ``shapes[s]``; ``index(shape)`` finds it in constant time.
    """

    shapes: tuple
    """The shapes (pymunk.Shape) the rows refer to."""
    counts: np.ndarray
    """(n_shapes, n_kinds) int64: particles of each kind touching the shape at the end of the
    step (a particle counts once among solid shapes, and once more for each sensor it is in)."""
    impulses: np.ndarray
    """(n_shapes, 2) float64: total impulse the particles gave the shape during the step,
    mass·unit/s (zero for sensors). Divided by dt it is the mean force of the water."""
    touching: np.ndarray
    """(n,) intp per particle: index into ``shapes`` of the shape it touched (a solid shape at the
    last substep, else a sensor it is in), −1 for none. Valid until the particles are reordered
    (the next step or ``remove``); ``Fluid.touching`` is the live array."""
    rows_of: InitVar[dict | None] = None
    """The row index of an earlier ``FluidContacts`` with the very same ``shapes`` tuple, to
    share instead of rebuilding (the fluid passes it while its shapes are unchanged)."""
    _rows: dict | None = field(init=False, repr=False, compare=False)

    def __post_init__(self, rows_of: dict | None) -> None:
        # Row by shape identity (shapes hash by identity), built at the first ``index``: a level
        # asks for a few shapes by name every frame, among hundreds of terrain segments, and
        # most levels ask for none (building it costs ~70 us each time the terrain changes).
        object.__setattr__(self, "_rows", rows_of)

    def _row_index(self) -> dict:
        rows = self._rows
        if rows is None:
            rows = {}
            for k, s in enumerate(self.shapes):
                rows.setdefault(id(s), k)
            object.__setattr__(self, "_rows", rows)
        return rows

    def index(self, shape) -> int:
        """Row of ``shape`` in ``shapes`` (identity), or −1 if the fluid does not see it."""
        k = self._row_index().get(id(shape), -1)
        # The tuple holds the shapes, so an id in it cannot belong to another live object.
        return k if k >= 0 and self.shapes[k] is shape else -1

    def count_of(self, shape, kind: int | None = None) -> int:
        """Particles (of ``kind``, or of all kinds) touching ``shape``."""
        k = self.index(shape)
        if k < 0:
            return 0
        row = self.counts[k]
        return int(row.sum() if kind is None else row[kind])

    def impulse_of(self, shape) -> np.ndarray:
        """Impulse (2,) the particles gave ``shape`` in the last step, mass·unit/s."""
        k = self.index(shape)
        return np.zeros(2) if k < 0 else self.impulses[k].copy()
