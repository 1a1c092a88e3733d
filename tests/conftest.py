"""Shared test parameters: every fluid test runs on both backends, numba's skipped (with the
reason shown by ``-rs``) where numba is not installed."""

import contextlib
import importlib.util
import sys
from pathlib import Path

import pytest

from liquidplay.fluid.backend import numba_available

needs_numba = pytest.mark.skipif(not numba_available(), reason="numba is not installed (the 'fast' extra)")

BACKENDS = [pytest.param("numpy", id="numpy"), pytest.param("numba", id="numba", marks=needs_numba)]
"""``@pytest.mark.parametrize("backend", BACKENDS)``: the numpy reference and the compiled loops."""


@contextlib.contextmanager
def fluid_targets(name: str):
    """``benchmarks/fluid_targets.py`` loaded as module ``name`` for the ``with`` block, its own
    ``OVERRIDES`` included. It is registered in ``sys.modules`` meanwhile (its dataclasses resolve
    their module by name) and taken out afterwards."""
    path = Path(__file__).resolve().parent.parent / "benchmarks" / "fluid_targets.py"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
        yield module
    finally:
        sys.modules.pop(name, None)


def water_column(kinds, frames: int = 20):
    """A numpy-backend fluid of ``kinds`` (all particles of kind 0) after ``frames`` 1/60 s frames
    of a 60 × 120 px column slumping in a 300 × 200 px box: the scene in which a behaviour that
    no particle uses must change nothing."""
    import pymunk

    from liquidplay.fluid import Fluid, FluidDef

    space = pymunk.Space()
    space.gravity = (0, 980)
    fluid = Fluid(space, FluidDef(kinds=kinds, backend="numpy", bounds=(0, 0, 300, 200)))
    fluid.add_box((0, 80, 60, 200))
    for _ in range(frames):
        fluid.step(1 / 60)
    return fluid


def assert_unused_kind_runs_no_pass(kinds, present):
    """A fluid declaring ``kinds`` (water first) with no particle of the others steps bit for bit as
    plain water does (``water_column``), and its behaviour's pass is off (``present(fluid)`` False);
    it turns on once particles take kind 1 and off again when none is left."""
    import numpy as np

    from liquidplay.fluid import FluidKind

    plain, declared = water_column((FluidKind(),)), water_column(kinds)
    np.testing.assert_array_equal(plain.positions, declared.positions)
    np.testing.assert_array_equal(plain.velocities, declared.velocities)
    assert not present(declared)
    declared.set_kinds([0, 1], 1)
    declared.step(1 / 60)
    assert present(declared)
    declared.set_kinds([0, 1], 0)
    declared.step(1 / 60)
    assert not present(declared)


def oil_and_heavy_inverse_masses(n: int, seed: int = 6):
    """(n,) w = m0/m of a random mix of oil (density 0.8) and a heavy kind (2.0), about half each:
    the ``inv_mass`` of the mass-weighted pair passes' unit tests."""
    import numpy as np

    return np.where(np.random.default_rng(seed).random(n) < 0.5, 1 / 0.8, 1 / 2.0)
