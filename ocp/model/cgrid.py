"""The per-sample grid search for the global minimum over d2 (c/headscan_grid.c), compiled once
with ``clib.compile_cached`` and loaded through ctypes. Not part of the C library: the analysis
(ocp.analysis.optimum) calls it for the lower bound and the certificate; `headscan points`, a
few samples, keeps the NumPy search."""

from __future__ import annotations

import ctypes
from functools import cache

import numpy as np

from ocp.model import clib
from symbolic.generated import BOUND_NAMES, RESIDUAL_GROUPS

SOURCES = ((clib.HANDWRITTEN, "headscan_grid.c"),)
#: headscan_grid.c includes the generated model whole; these are hashed into the build's key.
HEADERS = ((clib.GENERATED, "headscan_model.c"), (clib.GENERATED, "headscan_model.h"))
#: -fno-math-errno lets the compiler drop the parts of an inlined model function whose results
#: are not read (libm's values are unchanged); no contraction into FMAs, so no value changes;
#: -fno-semantic-interposition and the inline limit let it inline the generated functions.
CFLAGS = (*clib.CFLAGS, "-O3", "-fno-math-errno", "-ffp-contract=off",
          "-fno-semantic-interposition", "-finline-limit=10000", "-shared")
#: Rows of the generated path_residuals.
NRESIDUAL = max(end for _, end in RESIDUAL_GROUPS.values())

_D = ctypes.POINTER(ctypes.c_double)
_I = ctypes.POINTER(ctypes.c_int)


@cache
def library() -> ctypes.CDLL:
    """headscan_grid.c built (cached by content) and its one function declared."""
    path = clib.compile_cached(SOURCES, HEADERS, CFLAGS, "libheadscan_grid.so",
                               "the grid search")
    lib = ctypes.CDLL(str(path))
    fn = lib.headscan_grid_minimum
    fn.restype = ctypes.c_int
    fn.argtypes = [ctypes.c_int, _D, _D, ctypes.c_double, ctypes.c_double, _D, _D, _I,
                   ctypes.c_int, ctypes.c_double, ctypes.c_double, ctypes.c_int, _D,
                   ctypes.c_int, _D, ctypes.c_char_p, _D, _D]
    return lib


def grid_minimum(X: np.ndarray, F: np.ndarray, signs: tuple[float, float], p: np.ndarray,
                 b: np.ndarray, rows: np.ndarray, path: bool, stroke: tuple[float, float],
                 grid: np.ndarray, steps: int, ratings: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """headscan_grid_minimum: (d2 [m], cost) per sample for X (N, 4), F (N, 3) on the branch of
    ``signs`` (si, sj); rows (NRESIDUAL,) flags the residual rows that count, ``path`` reads
    path_residuals instead of pose_residuals, ``grid`` is the ascending d2 grid [m], ``steps``
    the golden-section steps; ratings None: the criterion [N^2 m^2], else max |tau_i| / r_i."""
    X, F = np.ascontiguousarray(X, float), np.ascontiguousarray(F, float)
    n = X.shape[0]
    if X.shape != (n, 4) or F.shape != (n, 3):
        raise ValueError(f"X {X.shape} and F {F.shape} are not (n, 4) and (n, 3)")
    b = np.ascontiguousarray(b, float)
    flags = np.ascontiguousarray(rows, dtype=np.intc)
    if b.shape != (len(BOUND_NAMES),) or flags.shape != (NRESIDUAL,):
        raise ValueError(f"b {b.shape} or rows {flags.shape} do not fit the generated model")
    g = np.ascontiguousarray(grid, float)
    r = None if ratings is None else np.ascontiguousarray(ratings, float)
    d2, cost = np.empty(n), np.empty(n)
    scratch = ctypes.create_string_buffer(max(g.size, 1))
    status = library().headscan_grid_minimum(
        n, clib.ptr(X), clib.ptr(F), signs[0], signs[1],
        clib.ptr(np.ascontiguousarray(p, float)), clib.ptr(b), flags.ctypes.data_as(_I),
        int(path), stroke[0], stroke[1], g.size, clib.ptr(g), int(steps),
        None if r is None else clib.ptr(r), scratch, clib.ptr(d2), clib.ptr(cost))
    if status:
        raise ValueError(f"headscan_grid_minimum refused its arguments (signs {signs}, "
                         f"{g.size} grid points, {steps} steps)")
    return d2, cost
