"""The one place where numba compilation options are set for every kernel.

``error_model="numpy"`` makes a float division by zero give inf/nan instead of raising.
That matters for speed, not only semantics: a function that may raise keeps numba from
eliding the reference counting of its array arguments, which made a call of a helper
taking arrays cost ~80 ns (measured, 2026-12). Helpers called inside loops therefore
take scalars only; kernels validate their inputs at the Python boundary.

numba's on-disk cache is keyed on each kernel's own source file: after changing the options
here, delete the ``*.nbi``/``*.nbc`` files under ``src/diskpile/__pycache__``.

Room: numba's compilation options and the exact FMA, for every kernel. Imports nothing of
diskpile.
"""

from __future__ import annotations

import math
import os
import types as pytypes
from fractions import Fraction

import numba
from numba import njit, types
from numba.core.compiler import CompilerBase, DefaultPassBuilder
from numba.extending import intrinsic

#: numba's threading layers, best first for these loops (a few parallel regions of tens of
#: microseconds per time step): OpenMP. TBB, which numba prefers whenever libtbb is on the
#: system (YADE's Debian package brings it), was measured 58x slower on the 495-disk pile
#: with 2 threads (1.6 s against 28 ms for 2,000 steps) and numba's workqueue 28x. A
#: NUMBA_THREADING_LAYER set by the user still wins.
if "NUMBA_THREADING_LAYER" not in os.environ:
    # numba.config's options are set at import from the environment: not declared
    numba.config.THREADING_LAYER_PRIORITY = ["omp", "workqueue", "tbb"]  # type: ignore[attr-defined]

#: LLVM fast-math flags: none. Even fused multiply-add contraction alone is applied
#: differently to the serial and the multithreaded loops and breaks their bit-identical
#: results (measured: 1e-14 relative differences), for a ~10 % gain.
FASTMATH = False


class _NoAlias(CompilerBase):
    """numba's nopython pipeline with its ``noalias`` flag set: the data pointers of the
    array arguments are marked ``noalias`` for LLVM, which can then vectorize loops that
    gather from some arrays and store to others (the pair loop of the step: 4-wide with
    gathers, against scalar without the flag). The flag is a promise that no two array
    arguments of a call overlap in memory; numba sets it itself for the bodies of
    ``prange`` loops whose arrays it proved distinct."""

    def define_pipelines(self):
        self.state.flags.noalias = True
        return [DefaultPassBuilder.define_nopython_pipeline(self.state)]


def jit(parallel: bool = False, noalias: bool = False):
    """``numba.njit`` with the project's options (cached, NumPy error model); with
    ``noalias``, the caller promises that no two array arguments overlap (see
    :class:`_NoAlias`)."""
    # mypy matches the **dict's value type (the pipeline class) against every keyword
    return njit(cache=True, error_model="numpy", parallel=parallel, fastmath=FASTMATH,  # type: ignore[call-overload]
                **({"pipeline_class": _NoAlias} if noalias else {}))


def variant(fn, name: str):
    """A copy of the plain function ``fn`` under another name, to compile it with other jit
    options (serial and multithreaded). numba's on-disk cache names its files after a
    function's qualified name and line and does not tell jit options apart, so two
    variants compiled from one function would load each other's machine code (seen: the
    "serial" loop running multithreaded and the threaded one serially)."""
    copy = pytypes.FunctionType(fn.__code__, fn.__globals__, name, fn.__defaults__,
                                fn.__closure__)
    copy.__qualname__ = name
    copy.__doc__ = fn.__doc__
    return copy


@intrinsic
def _fma(typingctx, a, b, c):
    """``a * b + c`` rounded once (LLVM's ``llvm.fma``, one FMA instruction), inside numba
    kernels only. Explicit rather than left to fast-math contraction, so every compiled
    variant of a loop rounds the same way (and one instruction replaces two)."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        return builder.fma(*args)

    return sig, codegen


def _fma_python(a: float, b: float, c: float) -> float:
    """The twin of :func:`_fma` for ``NUMBA_DISABLE_JIT=1`` runs (coverage, debugging):
    ``a * b + c`` computed exactly in rationals and rounded once, as the FMA instruction
    rounds it (Python 3.13's ``math.fma``); non-finite operands as IEEE arithmetic."""
    if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c)):
        return a * b + c
    return float(Fraction(a) * Fraction(b) + Fraction(c))


#: ``a * b + c`` rounded once: the intrinsic in compiled kernels, its exact Python twin when
#: numba's JIT is disabled (the intrinsic cannot run as Python)
fma = _fma_python if numba.config.DISABLE_JIT else _fma  # type: ignore[attr-defined]  # (as above)
