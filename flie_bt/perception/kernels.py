"""Perception's C kernels (``kernels.c`` next to this file), compiled at first use by
:mod:`flie_bt.native` and loaded with ctypes.

Why: the depth filter's exact numpy pipeline needs ~18 passes over the frame and three scatter-adds
(~5 ms at 848x480); the kernel does it in one pass. The ORB matcher's Hamming distances are a float32
product in numpy, then three passes over the 1000 x 1000 result; the kernel counts the matches from
popcounts of the descriptors' XOR in one pass, no matrix (``python benchmarks/perception.py`` times both
against numpy).
:func:`library` is None (one warning per process) when no C compiler works; the callers then run their
numpy paths, which stay the reference the tests compare the kernels with.
"""

from __future__ import annotations

import ctypes
import functools
import logging
from pathlib import Path

from flie_bt import native

# -O3 vectorises the key loop; no FMA contraction, so every product rounds as numpy's does.
CFLAGS = ("-O3", "-fPIC", "-shared", "-ffp-contract=off", "-fno-math-errno")
SOURCE = Path(__file__).with_name("kernels.c")
NO_CLONES = "-DFLIE_NO_CLONES"
FALLBACK = native.Fallback(logging.getLogger(__name__), "perception runs its numpy paths (slower)")

_P = ctypes.c_void_p
_I = ctypes.c_int32
_F = ctypes.c_float
_D = ctypes.c_double
_SIGNATURES = {
    # depth, h, w, ax, hi, lo, by, inv_leaf, row_mode, g_row, ga, c, wx, wy, konst, nbins, block,
    # acc, occupied, key, xs, ys, zs, leaf, pack, out
    "flie_voxel_filter": (
        ctypes.c_int64,
        [
            _P,
            _I,
            _I,
            _P,
            _P,
            _F,
            _P,
            _F,
            _P,
            _P,
            _P,
            _F,
            _I,
            _I,
            _I,
            _I,
            _I,
            _P,
            _P,
            _P,
            _P,
            _P,
            _P,
            _D,
            _D,
            _P,
        ],
    ),
    # candidates, n, query, m, max_distance, ratio, colmin, dist, best, second, seen
    "flie_hamming_matches": (ctypes.c_int32, [_P, _I, _P, _I, _I, _F, _P, _P, _P, _P, _P]),
}


@functools.cache
def library(flags: tuple[str, ...] = ()) -> ctypes.CDLL | None:
    """The compiled kernels, built on the first call of the process; None without a working compiler.
    ``flags``: extra compiler flags (``(NO_CLONES,)``: the baseline code alone, which is also what a
    compiler that fails on the clones gets)."""
    src = SOURCE.read_text()
    try:
        try:
            path = native.build(src, "perception", (*CFLAGS, *flags))
        except native.BuildError:
            if NO_CLONES in flags:
                raise
            path = native.build(src, "perception", (*CFLAGS, *flags, NO_CLONES))
        lib = ctypes.CDLL(str(path))
    except (native.BuildError, OSError) as exc:
        FALLBACK.warn(str(exc))
        return None
    for name, (restype, argtypes) in _SIGNATURES.items():
        fn = getattr(lib, name)
        fn.restype, fn.argtypes = restype, argtypes
    return lib
