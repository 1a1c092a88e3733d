"""The fluid's backend: one object that resolves every pass to its numpy reference or its
compiled twin (numba, the ``fast`` extra).

``get_backend(FluidDef.backend)`` builds it once per fluid; ``"auto"`` picks numba when it is
installed. Each pass module keeps its numpy reference and its compiled twin side by side (the
``*_loop`` functions: ``neighbors``, ``pbf``, ``sph``, ``boundary``, ``coupling``, and the flock's
rules); ``backend.kernel(loop)`` gives the compiled twin on the numba backend and None on numpy,
so the caller takes its numpy path. The wall and body colliders and the body coupling carry the
fluid's backend, and so does the flock. The solver's four pair passes (``pairs``,
``pbf_iteration``, ``xsph``, ``sph_accelerations``) are methods here. Results agree to rounding
(summation order differs); each backend alone is bit-deterministic.
"""

from __future__ import annotations

import numpy as np

from liquidplay.fluid import neighbors, pbf, sph
from liquidplay.fluid.complex_product import fma_intrinsic, fused_multiply_add
from liquidplay.fluid.neighbors import MAX_CANDIDATES, cell_keys, pairs_sorted
from liquidplay.fluid.kernels import POLY6
from liquidplay.fluid.scratch import FRESH, Scratch

__all__ = ["NUMPY", "NumpyBackend", "NumbaBackend", "compiled_loop", "get_backend", "njit_cached", "numba_available"]


def numba_available() -> bool:
    try:
        import numba  # noqa: F401
    except Exception:
        return False
    return True


_COMPILED: dict = {}
_BY_LOOP: dict = {}
"""``compiled_loop``'s answers by the very function object asked for: a pass asks for its loop
every substep (~60 times a frame), and the lookup by name cost ~0.7 us of attribute reads."""


def njit_cached(func):
    """``func`` compiled by numba with its disk cache where one can be written.

    numba caches next to the source or in the user's cache folder; with neither writable (a
    system-wide install run by another user, no home) ``cache=True`` raises at decoration. Then
    the cache goes to a per-user folder under the system temp dir, and failing that the function
    is compiled without a cache (each process compiles again, a few seconds, but it works).
    """
    import numba

    try:
        return numba.njit(cache=True, error_model="numpy")(func)
    except RuntimeError as exc:
        if "cannot cache" not in str(exc):
            raise
    if not numba.config.CACHE_DIR:
        import os
        import tempfile

        user = os.getuid() if hasattr(os, "getuid") else os.getpid()
        folder = os.path.join(tempfile.gettempdir(), f"liquidplay-numba-{user}")
        try:
            os.makedirs(folder, mode=0o700, exist_ok=True)
            info = os.lstat(folder)
            # numba's cache holds pickles: load them only from a folder no one else can write.
            if hasattr(os, "getuid") and (info.st_uid != os.getuid() or info.st_mode & 0o022):
                raise OSError(f"{folder} is not private to this user")
            numba.config.CACHE_DIR = folder
            return numba.njit(cache=True, error_model="numpy")(func)
        except (OSError, RuntimeError):
            numba.config.CACHE_DIR = ""
    return numba.njit(cache=False, error_model="numpy")(func)
_NO_CLAMP = np.zeros(0)
_NO_CLAMPED = np.zeros(0, dtype=complex)
_NO_FULL = np.zeros(0, dtype=np.bool_)
_NO_BOUNDS = (np.zeros(0), 1.0, np.zeros(0), np.zeros(0))
_NO_BODY = (np.zeros(0, dtype=np.intp), np.zeros(0), np.zeros(0, dtype=complex))


def compiled_loop(loop, uses=()):
    """``loop`` (a plain Python function written for numba) compiled once per process and cached
    on disk, or None without numba (the optional ``fast`` extra): callers then take their numpy
    path. Compiling lazily keeps numba out of a pure-numpy session.

    A loop that calls other such functions names them in ``uses``: they are compiled first and
    bound under their names in the loop's module, so numba compiles the calls (the compiled
    functions stay callable from Python). Call them once per loop, not per element: each call
    passes and reference-counts every array argument. Keep a loop and its callees in one file:
    numba's disk cache notices edits to the loop's own file only. ``complex_product``'s
    ``fused_multiply_add`` in ``uses`` binds LLVM's fma instead (inlined, fine per element).
    """
    known = _BY_LOOP.get(loop)
    if known is not None:
        return known
    func = getattr(loop, "py_func", loop)
    key = (func.__module__, func.__qualname__)
    if key not in _COMPILED:
        if numba_available():
            for callee in uses:
                # ``fused_multiply_add`` compiles to LLVM's fma (see ``complex_product``).
                twin = fma_intrinsic() if callee is fused_multiply_add else compiled_loop(callee)
                func.__globals__[getattr(callee, "py_func", callee).__name__] = twin
            _COMPILED[key] = njit_cached(func)
        else:
            _COMPILED[key] = None
    compiled = _COMPILED[key]
    if compiled is not None:
        _BY_LOOP[loop] = compiled
    return compiled


class NumpyBackend:
    """The numpy reference of every pass: ``kernel`` resolves no compiled loop, so each pass takes
    its numpy path."""

    name = "numpy"

    def __init__(self) -> None:
        self._scratch = Scratch()
        """The pair passes' work arrays (``scratch``): one fluid's, reused from call to call."""

    def kernel(self, loop, uses=()):
        """The compiled twin of ``loop`` on this backend, or None: run the numpy reference."""
        return None

    def pairs(self, z, h, keys=None, ncols=None, scratch=False):
        """Unique pairs closer than ``h`` of positions ``z`` in cell order.

        ``keys``/``ncols`` are the sorted cell keys of the sort that put them in order, if known.
        ``scratch``: the pairs may be views of this backend's work arrays, valid only until its
        next search (the fluid's substep, which searches again in the next one); else they are
        the caller's own arrays.
        """
        return pairs_sorted(z.real, z.imag, h, keys, ncols, self._scratch if scratch else FRESH)

    def pbf_iteration(self, z, i, j, h, mass, rho0, relaxation, scorr_k, scorr_dq, scorr_n, grad_ref, omega,
                      clamp=None, clamped=None, clamped_previous=None, previous=None, weight=1.0, inv_mass=None,
                      bounds=None, body=None, wall=None, kernel=None):
        """One PBF density iteration in place on ``z``; returns the densities. ``clamp``:
        (x_lo, y_lo, x_hi, y_hi) box the moved particles are then clipped to, or None;
        ``clamped`` (complex (n,), or None) accumulates each particle's move by that clip.
        ``previous`` (complex (n,), or None): the iterate before ``z``, for the Chebyshev step
        z ← previous + weight·(ẑ − previous); it is then overwritten with ``z``'s old value. The
        clamp's share goes through the same step (``clamped_previous``: its value one iterate back).
        ``inv_mass``: (n,) m0/m_i of kinds of different density (mass-weighted corrections), or None;
        ``bounds``: with it, (box, ``pbf.bound_rows``): the bounds' rows carry pressure.
        ``body``: (``body_rows.Frames``, ``body_rows.BodyRows``): the bodies' rows take part, or None;
        ``wall``: (Ψ, gradient, step factor) of the walls' density (``wall_list``), or None.
        ``kernel``: the ``kernels.PbfKernel`` (None: poly6's density, ``pbf.project_density``)."""
        old = None
        if previous is not None:
            old = self._scratch("old_z", len(z), complex)
            np.copyto(old, z)
        if body is not None:
            frames, rows = body
            body = (frames.particle, *rows.sums(frames, z, self))
        rho = pbf.project_density(z, i, j, h, mass, rho0, relaxation, scorr_k, scorr_dq, scorr_n, grad_ref, omega,
                                  self._scratch, inv_mass, bounds, body, wall, kernel)
        # In place, in the same order as previous + weight·(z − previous): no temporaries.
        if previous is not None:
            if weight != 1.0:
                z -= previous
                z *= weight
                z += previous
            np.copyto(previous, old)
            if clamped_previous is not None:
                now = clamped.copy()
                clamped -= clamped_previous
                clamped *= weight
                clamped += clamped_previous
                clamped_previous[:] = now
        if clamp is not None:
            x_lo, y_lo, x_hi, y_hi = clamp
            free = z.copy() if clamped is not None else None
            np.clip(z.real, x_lo, x_hi, out=z.real)
            np.clip(z.imag, y_lo, y_hi, out=z.imag)
            if clamped is not None:
                clamped += np.subtract(z, free, out=free)
        return rho

    def xsph(self, v, z, i, j, rho, h, mass, strength, inv_mass=None, full=None, surface=1.0):
        """Central XSPH (``pbf.xsph_viscosity``); ``full`` (n,) bool or None and ``surface``: the
        share of a pair with a particle that is not full."""
        if strength <= 0.0 or len(i) == 0:
            return v
        dz, r2, q = pbf.pair_separation(z, i, j, h, self._scratch)
        return pbf.xsph_viscosity(v, i, j, dz, r2, q, rho, h, mass, strength, self._scratch, inv_mass, full,
                                  surface)

    def sph_accelerations(self, z, v, i, j, h, mass, rho0, stiffness, viscosity, surface_tension, threshold,
                          pressure_form="monaghan", viscosity_form="central", inv_mass=None):
        """Pair accelerations and densities (``sph.accelerations``); ``inv_mass`` (n,) m0/m_i of
        kinds of different density, or None (``sph.density_contrast``)."""
        acc, rho = sph.accelerations(z, v, i, j, h, mass, rho0, stiffness, viscosity, surface_tension, threshold,
                                     True, pressure_form, viscosity_form, self._scratch)
        return sph.density_contrast(acc, inv_mass), rho


class NumbaBackend(NumpyBackend):
    """Every pass through its compiled twin (the loops next to each numpy reference)."""

    name = "numba"

    def __init__(self) -> None:
        super().__init__()
        self._work_n = np.empty(0)
        self._work_pairs = np.empty(0)
        self._work_views = ((-1, -1), None)  # (n, npairs) and the views ``_work`` gave for them
        self._pair_work = (np.empty(0, dtype=np.intp), np.empty(0, dtype=np.intp))
        """The search's candidate arrays (``pairs``), grown as needed."""
        self._clamp_box = (None, _NO_CLAMP)  # the last clamp tuple and its array

    def kernel(self, loop, uses=()):
        return compiled_loop(loop, uses)

    def pairs(self, z, h, keys=None, ncols=None, scratch=False):
        if len(z) < 2:
            empty = np.zeros(0, dtype=np.intp)
            return empty, empty
        x = np.ascontiguousarray(z.real)
        y = np.ascontiguousarray(z.imag)
        if keys is None:
            keys, ncols = cell_keys(x, y, h)
        own_end, lo, hi = self.kernel(neighbors.ranges_from_keys_loop)(keys, ncols)
        loop = self.kernel(neighbors.pairs_from_ranges_loop)
        pi, pj = self._pair_work
        m = loop(x, y, own_end, lo, hi, h, MAX_CANDIDATES, pi, pj)
        if m < 0:
            size = max(-m, int(1.25 * pi.size))
            self._pair_work = pi, pj = np.empty(size, dtype=np.intp), np.empty(size, dtype=np.intp)
            m = loop(x, y, own_end, lo, hi, h, MAX_CANDIDATES, pi, pj)
        if scratch:
            return pi[:m], pj[:m]
        return pi[:m].copy(), pj[:m].copy()

    def _work(self, n, npairs):
        """Scratch (8, n) and (3, npairs) for the compiled iteration, reused across calls and
        grown as needed. Each is a C-contiguous reshape of the front of a flat buffer: numba
        compiles C-contiguous arrays to tighter loops than strided views (measured in
        isolation: one iteration at 5,000 particles 0.27 → 0.22 ms). The views of the last size
        are kept: a substep's iterations ask for the same size each time."""
        key, views = self._work_views
        if key == (n, npairs):
            return views
        if self._work_n.size < 8 * n:
            self._work_n = np.empty(8 * max(n, int(1.25 * self._work_n.size / 8)))
        if self._work_pairs.size < 3 * npairs:
            self._work_pairs = np.empty(3 * max(npairs, int(1.25 * self._work_pairs.size / 3)))
        views = self._work_n[: 8 * n].reshape(8, n), self._work_pairs[: 3 * npairs].reshape(3, npairs)
        self._work_views = ((n, npairs), views)
        return views

    def pbf_iteration(self, z, i, j, h, mass, rho0, relaxation, scorr_k, scorr_dq, scorr_n, grad_ref, omega,
                      clamp=None, clamped=None, clamped_previous=None, previous=None, weight=1.0, inv_mass=None,
                      bounds=None, body=None, wall=None, kernel=None):
        work_n, work_pairs = self._work(len(z), len(i))
        if body is not None:
            frames, rows = body
            body = (frames.particle, *rows.sums(frames, z, self))
        box = _NO_CLAMP
        if clamp is not None:
            last, box = self._clamp_box
            # A substep passes one tuple to each of its iterations (a tuple cannot change).
            if clamp is not last or type(clamp) is not tuple:
                box = np.asarray(clamp, dtype=float)
                self._clamp_box = (clamp, box)
        return self.kernel(pbf.project_density_loop)(
            z, i, j, h, mass, rho0, relaxation, scorr_k, scorr_dq, scorr_n, grad_ref, omega, work_n, work_pairs,
            box, _NO_CLAMPED if clamped is None else clamped,
            _NO_CLAMPED if clamped_previous is None else clamped_previous,
            _NO_CLAMPED if previous is None else previous, float(weight),
            inv_mass,
            *(_NO_BOUNDS if bounds is None else (np.asarray(bounds[0], dtype=float), *bounds[1])),
            *(_NO_BODY if body is None else body),
            *((_NO_CLAMP, _NO_CLAMPED, _NO_CLAMP) if wall is None else wall),
            *((POLY6, 1.0, 1.0) if kernel is None else (kernel.code, kernel.scale, kernel.ref_ratio)))

    def xsph(self, v, z, i, j, rho, h, mass, strength, inv_mass=None, full=None, surface=1.0):
        if strength <= 0.0 or len(i) == 0:
            return v
        return self.kernel(pbf.xsph_loop)(v, z, i, j, rho, h, mass, strength,
                                          _NO_CLAMP if inv_mass is None else inv_mass,
                                          _NO_FULL if full is None else full, surface)

    def sph_accelerations(self, z, v, i, j, h, mass, rho0, stiffness, viscosity, surface_tension, threshold,
                          pressure_form="monaghan", viscosity_form="central", inv_mass=None):
        if surface_tension > 0.0:
            # The colour field lives in the numpy reference only.
            return super().sph_accelerations(z, v, i, j, h, mass, rho0, stiffness, viscosity,
                                             surface_tension, threshold, pressure_form, viscosity_form, inv_mass)
        rho = self.kernel(sph.density_loop)(z, i, j, h, mass)
        acc = self.kernel(sph.accelerations_loop)(z, v, i, j, rho, h, mass, rho0, stiffness, viscosity, True,
                                                 pressure_form == "monaghan", viscosity_form == "central")
        return sph.density_contrast(acc, inv_mass), rho


NUMPY = NumpyBackend()
"""The numpy backend: what resolves the loops of a collider or coupling that was given no backend
(it runs no pair pass, so its scratch stays empty)."""


def get_backend(name: str):
    """``"numpy"``, ``"numba"`` or ``"auto"`` (numba when installed)."""
    if name == "numpy":
        return NumpyBackend()
    if name == "numba":
        if not numba_available():
            raise ImportError("backend 'numba' needs numba: pip install 'liquidplay[fast]'")
        return NumbaBackend()
    if name == "auto":
        return NumbaBackend() if numba_available() else NumpyBackend()
    raise ValueError(f"unknown backend {name!r}: expected 'auto', 'numpy' or 'numba'")
