"""The per-sample grid search for the global minimum over d2 (c/headscan_grid.c), compiled once
with ``clib.compile_cached`` and loaded through ctypes. Not part of the C library: the analysis
(ocp.analysis.optimum) calls it for the lower bound and the certificate; `headscan points`, a
few samples, keeps the NumPy search."""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from functools import cache
from pathlib import Path

import numpy as np

from ocp.base import parallel
from ocp.model import clib
from symbolic.generated import BOUND_NAMES, PARAM_NAMES, RESIDUAL_GROUPS

SOURCES = ((clib.HANDWRITTEN, "headscan_grid.c"),)
#: headscan_grid.c includes the generated model whole; these are hashed into the build's key.
HEADERS = ((clib.GENERATED, "headscan_model.c"), (clib.GENERATED, "headscan_model.h"),
           (clib.HANDWRITTEN, "headscan_clearance.h"), (clib.HANDWRITTEN, "headscan_joints.h"),
           (clib.HANDWRITTEN, "headscan_ocp_dp.h"), (clib.HANDWRITTEN, "headscan_ratings.h"),
           (clib.HANDWRITTEN, "headscan_samples.h"))
#: -fno-math-errno lets the compiler drop the parts of an inlined model function whose results
#: are not read (libm's values are unchanged); no contraction into FMAs, so no value changes;
#: -fno-semantic-interposition and the inline limit let it inline the generated functions.
CFLAGS = (*clib.CFLAGS, "-O3", "-fno-math-errno", "-ffp-contract=off",
          "-fno-semantic-interposition", "-finline-limit=10000", "-shared")
#: Rows of the generated path_residuals.
NRESIDUAL = max(end for _, end in RESIDUAL_GROUPS.values())
#: Rows of the generated pose_residuals, the first of path_residuals': the rows that need the
#: pose alone (reach, theta1 range, joint ranges).
NPOSE_RESIDUAL = RESIDUAL_GROUPS["joint ranges"][1]

_D = ctypes.POINTER(ctypes.c_double)
_I = ctypes.POINTER(ctypes.c_int)


_INT, _DBL = ctypes.c_int, ctypes.c_double
#: The arguments both functions share: n, X, F, si, sj, p, b, rows, path, lo, hi, grid, g.
_COMMON = [_INT, _D, _D, _DBL, _DBL, _D, _D, _I, _INT, _DBL, _DBL, _INT, _D]


@cache
def library() -> ctypes.CDLL:
    """headscan_grid.c built (cached by content) and loaded."""
    return load_library(clib.compile_cached(SOURCES, HEADERS, CFLAGS, "libheadscan_grid.so",
                                            "the grid search"))


def load_library(path: Path) -> ctypes.CDLL:
    """A build of headscan_grid.c loaded, its functions declared."""
    lib = ctypes.CDLL(str(path))
    lib.headscan_grid_minimum.restype = _INT
    lib.headscan_grid_minimum.argtypes = [*_COMMON, _INT, _DBL, _D, _D, _D]
    lib.headscan_grid_costs.restype = _INT
    lib.headscan_grid_costs.argtypes = [*_COMMON, _D, _D]
    lib.headscan_grid_path.restype = _INT
    lib.headscan_grid_path.argtypes = [*_COMMON, _D, _INT, _INT, _D, _I, _I, _I]
    lib.headscan_grid_first_valid.restype = _INT
    lib.headscan_grid_first_valid.argtypes = [*_COMMON[:11], _INT, _D, _I]
    lib.headscan_grid_path_residuals.restype = _INT
    lib.headscan_grid_path_residuals.argtypes = [_INT, _D, _D, _DBL, _DBL, _D, _D, _D, _D]
    lib.headscan_grid_poses.restype = _INT
    lib.headscan_grid_poses.argtypes = [_INT, _D, _INT, _D, _DBL, _DBL, _D, _D, _INT, _D]
    lib.headscan_grid_torques.restype = _INT
    lib.headscan_grid_torques.argtypes = [_INT, _D, _INT, _D, _INT, _D, _D, _INT]
    lib.headscan_grid_draws.restype = _INT
    lib.headscan_grid_draws.argtypes = [_INT, _INT, _D, _D, _DBL, _DBL, _D, _D, _D, _D]
    lib.headscan_grid_check_residuals.restype = _INT
    lib.headscan_grid_check_residuals.argtypes = [_INT, _D, _D, _DBL, _DBL, _D, _D, _D, _D,
                                                  _INT, _DBL, _D, _INT]
    return lib


def _common(X: np.ndarray, F: np.ndarray, signs: tuple[float, float], p: np.ndarray,
            b: np.ndarray, rows: np.ndarray, path: bool, stroke: tuple[float, float],
            grid: np.ndarray, ratings: np.ndarray | None) -> tuple[list, list]:
    """The checked, C-contiguous shared arguments and the ratings pointer (with the arrays,
    which must outlive the call)."""
    X, F = np.ascontiguousarray(X, float), np.ascontiguousarray(F, float)
    n = X.shape[0]
    if X.shape != (n, 4) or F.shape != (n, 3):
        raise ValueError(f"X {X.shape} and F {F.shape} are not (n, 4) and (n, 3)")
    p, b = np.ascontiguousarray(p, float), np.ascontiguousarray(b, float)
    flags = np.ascontiguousarray(rows, dtype=np.intc)
    if (p.shape != (len(PARAM_NAMES),) or b.shape != (len(BOUND_NAMES),)
            or flags.shape != (NRESIDUAL,)):
        raise ValueError(f"p {p.shape}, b {b.shape} or rows {flags.shape} do not fit the "
                         f"generated model")
    if ratings is not None and np.shape(ratings) != (3,):
        raise ValueError(f"ratings {np.shape(ratings)} are not 3 values")
    g = np.ascontiguousarray(grid, float)
    r = None if ratings is None else np.ascontiguousarray(ratings, float)
    keep = [X, F, p, b, flags, g, r]
    args = [n, clib.ptr(X), clib.ptr(F), signs[0], signs[1], clib.ptr(p), clib.ptr(b),
            flags.ctypes.data_as(_I), int(path), stroke[0], stroke[1], g.size, clib.ptr(g)]
    return args, [None if r is None else clib.ptr(r), keep]


def grid_minimum(X: np.ndarray, F: np.ndarray, signs: tuple[float, float], p: np.ndarray,
                 b: np.ndarray, rows: np.ndarray, path: bool, stroke: tuple[float, float],
                 grid: np.ndarray, steps: int, xtol: float, ratings: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """headscan_grid_minimum: (d2 [m], cost) per sample for X (N, 4), F (N, 3) on the branch of
    ``signs`` (si, sj); rows (NRESIDUAL,) flags the residual rows that count, ``path`` reads
    path_residuals instead of pose_residuals, ``grid`` is the ascending d2 grid [m], ``steps``
    the most steps of Brent's method, which stop at a bracket 4 xtol wide [m]; ratings None:
    the criterion [N^2 m^2], else max |tau_i| / r_i."""
    args, (r, _keep) = _common(X, F, signs, p, b, rows, path, stroke, grid, ratings)
    n, size = args[0], args[11]
    d2, cost = np.empty(n), np.empty(n)
    status = library().headscan_grid_minimum(*args, int(steps), float(xtol), r, clib.ptr(d2),
                                             clib.ptr(cost))
    if status:
        raise ValueError(f"headscan_grid_minimum refused its arguments or found no memory "
                         f"for its scratch (signs {signs}, {size} grid points, {steps} steps, "
                         f"xtol {xtol})")
    return d2, cost


def grid_costs(X: np.ndarray, F: np.ndarray, signs: tuple[float, float], p: np.ndarray,
               b: np.ndarray, rows: np.ndarray, path: bool, stroke: tuple[float, float],
               grid: np.ndarray, ratings: np.ndarray | None = None) -> tuple[np.ndarray, int]:
    """headscan_grid_costs: the cost (N, G) of every sample at every grid d2, inf where d2 is
    not valid (arguments as for grid_minimum), and the first sample with no valid grid point
    (-1 if none), where the evaluation stops: the rows after it stay inf."""
    args, (r, keep) = _common(X, F, signs, p, b, rows, path, stroke, grid, ratings)
    n, size = args[0], args[11]
    cost = np.full((n, size), np.inf)

    def chunk(s: slice) -> int:
        dead = library().headscan_grid_costs(
            s.stop - s.start, clib.ptr(keep[0][s]), clib.ptr(keep[1][s]), *args[3:], r,
            clib.ptr(cost[s]))
        return dead if dead < 0 else s.start + dead

    # On one thread one call, which stops at the first dead row (halves one after the other
    # would not); on two the halves at once (the rows are independent: the same costs), the
    # second's rows past a dead row of the first reset. A DP stage's row is G points: 470 rows
    # of 151 took 4-9 ms on one thread.
    deads = ([chunk(slice(0, n))] if parallel.threads_here() == 1
             else parallel.map_chunks(chunk, n, cost=size))
    if min(deads) < -1:
        raise ValueError(f"headscan_grid_costs refused its arguments (signs {signs}, "
                         f"{size} grid points)")
    dead = next((d for d in deads if d >= 0), -1)
    if dead >= 0:
        cost[dead + 1:] = np.inf
    return cost, dead


def grid_path(X: np.ndarray, F: np.ndarray, signs: tuple[float, float], p: np.ndarray,
              b: np.ndarray, rows: np.ndarray, path: bool, stroke: tuple[float, float],
              grid: np.ndarray, reach: int, bottleneck: bool,
              ratings: np.ndarray | None = None) -> tuple[np.ndarray | None, np.ndarray, int, bool]:
    """headscan_grid_path: the DP's path through grid_costs' stage costs (arguments as there),
    moving at most ``reach`` grid points a stage, each stage's costs evaluated only where a path
    of the stages before reaches (guess.reached_path): the path
    clib.dp_path finds on the whole matrix. (grid index per stage, cost, -1, True), cost inf
    where not evaluated; or (None, cost, the first stage no path reaches, whether that stage
    has a valid grid point), its row evaluated whole and the rows after it inf."""
    args, (r, _keep) = _common(X, F, signs, p, b, rows, path, stroke, grid, ratings)
    n, size = args[0], args[11]
    if n < 1:
        raise ValueError("grid_path needs a stage")
    cost = np.full((n, size), np.inf)
    back = np.empty((n, size), dtype=np.intc)
    steps = np.zeros(n, dtype=np.intc)
    valid = ctypes.c_int(1)
    stuck = library().headscan_grid_path(
        *args, r, int(reach), int(bottleneck), clib.ptr(cost), back.ctypes.data_as(_I),
        steps.ctypes.data_as(_I), ctypes.byref(valid))
    if stuck < -1:
        raise ValueError(f"headscan_grid_path refused its arguments or found no memory for "
                         f"its scratch (signs {signs}, {size} grid points)")
    if stuck >= 0:
        return None, cost, stuck, bool(valid.value)
    return steps.astype(np.int64), cost, -1, True


def first_valid(X: np.ndarray, F: np.ndarray, signs: tuple[float, float], p: np.ndarray,
                b: np.ndarray, rows: np.ndarray, path: bool, stroke: tuple[float, float],
                d2: np.ndarray) -> np.ndarray:
    """headscan_grid_first_valid: per sample of X (N, 4), F (N, 3), the index of the first
    valid d2 among its row of d2 (N, m), -1 where none is (arguments as for grid_minimum)."""
    d2 = np.ascontiguousarray(d2, float)
    if d2.ndim != 2:
        raise ValueError(f"d2 {d2.shape} is not (samples, values)")
    args, (_, _keep) = _common(X, F, signs, p, b, rows, path, stroke, d2.ravel(), None)
    if d2.shape[0] != args[0]:
        raise ValueError(f"d2 {d2.shape} does not have a row per sample ({args[0]})")
    first = np.empty(d2.shape[0], dtype=np.intc)
    if library().headscan_grid_first_valid(*args[:11], d2.shape[1], clib.ptr(d2),
                                           first.ctypes.data_as(_I)):
        raise ValueError(f"headscan_grid_first_valid refused its arguments (signs {signs})")
    return first.astype(np.int64)


def _at_one_d2(X: np.ndarray, F: np.ndarray, p: np.ndarray, b: np.ndarray, d2: np.ndarray
               ) -> tuple[np.ndarray, ...]:
    """The C-contiguous, checked arguments of a batch at one d2 per sample."""
    X, F = np.ascontiguousarray(X, float), np.ascontiguousarray(F, float)
    p, b = np.ascontiguousarray(p, float), np.ascontiguousarray(b, float)
    d2 = np.ascontiguousarray(d2, float)
    if d2.shape != (d2.size,):
        raise ValueError(f"d2 {d2.shape} is not one value per sample")
    clib.check_samples(X, F, d2.size, p, b)
    return X, F, p, b, d2


def path_residuals(X: np.ndarray, F: np.ndarray, signs: tuple[float, float], p: np.ndarray,
                   b: np.ndarray, d2: np.ndarray) -> np.ndarray:
    """headscan_grid_path_residuals: the path residual rows (R, N) of samples X (N, 4),
    F (N, 3) at d2 (N,) on the branch of ``signs``, in parallel.map_chunks' chunks."""
    X, F, p, b, d2 = _at_one_d2(X, F, p, b, d2)
    n = d2.size
    out = np.empty((n, NRESIDUAL))

    def chunk(s: slice) -> int:
        return library().headscan_grid_path_residuals(
            s.stop - s.start, clib.ptr(X[s]), clib.ptr(F[s]), signs[0], signs[1], clib.ptr(p),
            clib.ptr(b), clib.ptr(d2[s]), clib.ptr(out[s]))

    _in_chunks(chunk, n, f"headscan_grid_path_residuals refused its arguments (signs {signs})")
    return out.T


def _in_chunks(chunk: Callable[[slice], int], n: int, refused: str, cost: float = 1.0) -> None:
    """chunk on parallel.map_chunks' chunks of n samples (``cost`` each); ValueError(refused)
    if a C call returned non-zero (it refused its arguments)."""
    if any(parallel.map_chunks(chunk, n, cost)):
        raise ValueError(refused)


def _column(a: np.ndarray, s: int) -> ctypes._Pointer:
    """Column s of a C-contiguous row-major (rows, n) float64 array."""
    return ctypes.cast(a.ctypes.data + 8 * s, _D)


def poses(X: np.ndarray, d2: np.ndarray, signs: tuple[float, float], p: np.ndarray
          ) -> tuple[np.ndarray, np.ndarray]:
    """headscan_grid_poses: the IGM's Q (5, N) and c4 (N,) at X (4, N) and d2 (N,) on the
    branch of ``signs``, in parallel.map_chunks' chunks (ocp.model.poses.poses' values)."""
    X, d2 = np.ascontiguousarray(X, float), np.ascontiguousarray(d2, float)
    p = np.ascontiguousarray(p, float)
    n = d2.size
    if X.shape != (4, n) or d2.shape != (n,) or p.size != len(PARAM_NAMES):
        raise ValueError(f"X {X.shape}, d2 {d2.shape} or p ({p.size}) do not fit")
    Q, c4 = np.empty((5, n)), np.empty(n)

    def chunk(s: slice) -> int:
        return library().headscan_grid_poses(
            s.stop - s.start, _column(X, s.start), n, clib.ptr(d2[s]), signs[0], signs[1],
            clib.ptr(p), _column(Q, s.start), n, clib.ptr(c4[s]))

    _in_chunks(chunk, n, f"headscan_grid_poses refused its arguments (signs {signs})")
    return Q, c4


def draws(X: np.ndarray, F: np.ndarray, d2: np.ndarray, signs: tuple[float, float],
          p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """headscan_grid_draws: the criterion [N^2 m^2] and c4, each (N, m), at m values of d2 per
    sample (d2 (N, m)) of X (4, N), F (3, N) on the branch of ``signs``, reachable or not, in
    parallel.map_chunks' chunks (the generated pose_criterion: the criterion of the IGM's pose to
    rounding, tests/methods/test_grid.py)."""
    d2, p = np.ascontiguousarray(d2, float), np.ascontiguousarray(p, float)
    n, m = d2.shape if d2.ndim == 2 else (-1, -1)
    if np.shape(X) != (4, n) or np.shape(F) != (3, n) or p.size != len(PARAM_NAMES):
        raise ValueError(f"X {np.shape(X)}, F {np.shape(F)}, d2 {d2.shape} or p ({p.size}) do "
                         f"not fit")
    Xs, Fs = (np.ascontiguousarray(np.transpose(a), float) for a in (X, F))
    cost, c4 = np.empty((n, m)), np.empty((n, m))

    def chunk(s: slice) -> int:
        return library().headscan_grid_draws(
            s.stop - s.start, m, clib.ptr(Xs[s]), clib.ptr(Fs[s]), signs[0], signs[1],
            clib.ptr(p), clib.ptr(d2[s]), clib.ptr(cost[s]), clib.ptr(c4[s]))

    _in_chunks(chunk, n, f"headscan_grid_draws refused its arguments (signs {signs})", cost=m)
    return cost, c4


def torques(Q: np.ndarray, F: np.ndarray, p: np.ndarray) -> np.ndarray:
    """headscan_grid_torques: tau3..5 (3, N) [N m] at poses Q (5, N) and forces F (3, N), in
    parallel.map_chunks' chunks (ocp.model.poses.torques' values)."""
    Q, F = np.ascontiguousarray(Q, float), np.ascontiguousarray(F, float)
    p = np.ascontiguousarray(p, float)
    n = Q.shape[-1] if Q.ndim == 2 else -1
    if Q.shape != (5, n) or F.shape != (3, n) or p.size != len(PARAM_NAMES):
        raise ValueError(f"Q {Q.shape}, F {F.shape} or p ({p.size}) do not fit")
    tau = np.empty((3, n))

    def chunk(s: slice) -> int:
        return library().headscan_grid_torques(
            s.stop - s.start, _column(Q, s.start), n, _column(F, s.start), n, clib.ptr(p),
            _column(tau, s.start), n)

    _in_chunks(chunk, n, "headscan_grid_torques refused its arguments")
    return tau


def check_residuals(X: np.ndarray, F: np.ndarray, signs: tuple[float, float], p: np.ndarray,
                    b: np.ndarray, d2: np.ndarray, tol: float, Q: np.ndarray | None = None
                    ) -> np.ndarray:
    """headscan_grid_check_residuals: path_residuals' rows (R, N) of samples X (N, 4), F (N, 3)
    at d2 (N,) as a check at ``tol`` reads them: the clearance rows of a sample -inf where the
    certificate shows them at most tol (they cannot fail it), the exact clearance elsewhere;
    Q (5, N): the poses at d2 if the caller has them. In parallel.map_chunks' chunks."""
    X, F, p, b, d2 = _at_one_d2(X, F, p, b, d2)
    n = d2.size
    if Q is not None:
        Q = np.ascontiguousarray(Q, float)
        if Q.shape != (5, n):
            raise ValueError(f"Q {Q.shape} is not (5, {n})")
    out = np.empty((NRESIDUAL, n))

    def chunk(s: slice) -> int:
        return library().headscan_grid_check_residuals(
            s.stop - s.start, clib.ptr(X[s]), clib.ptr(F[s]), signs[0], signs[1], clib.ptr(p),
            clib.ptr(b), clib.ptr(d2[s]), None if Q is None else _column(Q, s.start), n,
            float(tol), _column(out, s.start), n)

    _in_chunks(chunk, n, f"headscan_grid_check_residuals refused its arguments (signs {signs}, "
               f"tol {tol})")
    return out
