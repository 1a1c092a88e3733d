"""Shared test parameters: every fluid test runs on both backends, numba's skipped (with the
reason shown by ``-rs``) where numba is not installed."""

import pytest

from liquidplay.fluid.backend import numba_available

needs_numba = pytest.mark.skipif(not numba_available(), reason="numba is not installed (the 'fast' extra)")

BACKENDS = [pytest.param("numpy", id="numpy"), pytest.param("numba", id="numba", marks=needs_numba)]
"""``@pytest.mark.parametrize("backend", BACKENDS)``: the numpy reference and the compiled loops."""
