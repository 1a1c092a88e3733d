"""Read-only views of internal arrays: what Fluid and Flock hand out as their state."""

from __future__ import annotations

import numpy as np

__all__ = ["read_only"]


def read_only(a: np.ndarray) -> np.ndarray:
    """A view of ``a`` that cannot be written through (the owner's array stays writable): callers
    read the state without copying it and cannot change it behind the owner's back."""
    view = a.view()
    view.flags.writeable = False
    return view
