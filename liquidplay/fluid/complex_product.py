"""numpy's complex product, reproduced bit for bit inside compiled loops.

Where numpy vectorises the complex product (x86-64 with FMA3, aarch64) it rounds each part once
after a fused multiply-add: ``re = fma(a.re, b.re, −(a.im·b.im))``, ``im = fma(a.re, b.im,
a.im·b.re)``; numba's ``a * b`` rounds every product (LLVM does not fuse without fast-math), so a
loop that wants numpy's bits calls ``fused_multiply_add`` (bound to LLVM's ``llvm.fma`` by
``backend.compiled_loop`` when the loop lists it in ``uses``). Which of the two roundings this
numpy uses is measured once (``numpy_rounding``); a product of a real array with a complex one is
the complex product with a zero imaginary part.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np

__all__ = ["fma_intrinsic", "fused_multiply_add", "numpy_rounding"]


def fused_multiply_add(x: float, y: float, z: float) -> float:
    """x·y + z rounded once (IEEE 754 fusedMultiplyAdd) for finite arguments: the reference of
    the compiled ``llvm.fma`` that ``compiled_loop`` binds under this name."""
    return float(Fraction(x) * Fraction(y) + Fraction(z))


_ROUNDING: list = []


def numpy_rounding() -> str | None:
    """How this numpy rounds a complex product: ``"fused"`` (each part from one fma, as above),
    ``"plain"`` (every product rounded) or None (neither, or not the same way for every array
    length: compiled loops must then leave such products to numpy). Measured once, on arrays of
    1 to 17 and 64 products (a vectorised loop may treat its tail apart) where the two roundings
    differ."""
    if not _ROUNDING:
        rng = np.random.default_rng(13)
        seen = set()
        for n in (*range(1, 18), 64):
            a = rng.normal(size=n) + 1j * rng.normal(size=n)
            b = rng.normal(size=n) + 1j * rng.normal(size=n)
            got = (a * b).tolist()
            pairs = list(zip(a.tolist(), b.tolist()))
            fused = [complex(fused_multiply_add(x.real, y.real, -(x.imag * y.imag)),
                             fused_multiply_add(x.real, y.imag, x.imag * y.real)) for x, y in pairs]
            plain = [complex(x.real * y.real - x.imag * y.imag, x.real * y.imag + x.imag * y.real) for x, y in pairs]
            # Where both roundings agree on every product, the length tells nothing.
            if fused != plain:
                seen.add("fused" if got == fused else "plain" if got == plain else None)
        _ROUNDING.append(seen.pop() if len(seen) == 1 else None)
    return _ROUNDING[0]


_INTRINSIC: list = []


def fma_intrinsic():
    """``llvm.fma.f64`` as a numba intrinsic of three float64 (numba needed; built once)."""
    if not _INTRINSIC:
        from llvmlite import ir
        from numba import types
        from numba.core.extending import intrinsic

        @intrinsic
        def fused_multiply_add(typingctx, x, y, z):
            sig = types.float64(types.float64, types.float64, types.float64)

            def codegen(context, builder, signature, args):
                d = ir.DoubleType()
                fma = builder.module.declare_intrinsic("llvm.fma", [d], ir.FunctionType(d, [d, d, d]))
                return builder.call(fma, args)

            return sig, codegen

        _INTRINSIC.append(fused_multiply_add)
    return _INTRINSIC[0]
