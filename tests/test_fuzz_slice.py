"""A fixed-seed slice of the structure-aware level fuzzer (tools/fuzz_levels.py): every mutant of
the shipped levels is refused cleanly or loads and runs; none gives a traceback, hangs or crashes.
The full run (10,000 mutants) is ``python tools/fuzz_levels.py --mutants 10000``."""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

TOOLS = Path(__file__).resolve().parents[1] / "tools"


def _fuzzer():
    # Imported by name from tools/ (the worker processes are spawned and re-import it; they
    # inherit this sys.path).
    if str(TOOLS) not in sys.path:
        sys.path.insert(0, str(TOOLS))
    return importlib.import_module("fuzz_levels")


def test_fuzz_slice_has_no_traceback_hang_or_crash():
    result = _fuzzer().run(mutants=60, jobs=1, seed=20261217, frames=5, limit=60.0, keep=None, quiet=True)
    c = result["counts"]
    assert c["tried"] == 60
    assert c["traceback"] + c["hang"] + c["crash"] == 0, result["failures"][:3]
    assert c["rejected"] > 0 and c["ran"] > 0  # the slice reaches both outcomes
