"""The generated C library, compiled once per source version with the system's cc and loaded
through ctypes. The build goes to $HEADSCAN_CACHE (default ~/.cache/headscan), keyed by a hash of
the sources and flags, and is renamed into place atomically so parallel processes can share it."""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from functools import cache
from pathlib import Path

import numpy as np

from .codegen import GENERATED

SOURCES = ("headscan.c", "headscan_model.c")
HEADERS = ("headscan.h", "headscan_model.h")
CFLAGS = ("-O2", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-fPIC")


class CompilerError(RuntimeError):
    """No C compiler, or the generated sources failed to build."""


def compiler() -> str:
    """The C compiler: $CC, else cc or gcc on the PATH."""
    for cand in (os.environ.get("CC"), "cc", "gcc"):
        if cand and shutil.which(cand):
            return cand
    raise CompilerError("no C compiler found (set CC or install gcc)")


def cache_root() -> Path:
    """Where compiled libraries are kept: $HEADSCAN_CACHE or ~/.cache/headscan."""
    return Path(os.environ.get("HEADSCAN_CACHE", Path.home() / ".cache" / "headscan"))


def build(source_dir: Path = GENERATED, out: Path | None = None,
          extra_flags: tuple[str, ...] = (), sources: tuple[str, ...] = SOURCES,
          headers: tuple[str, ...] = HEADERS, cflags: tuple[str, ...] = CFLAGS,
          name: str = "libheadscan.so") -> Path:
    """Compile a shared library from source_dir; returns its path (cached by content)."""
    h = hashlib.sha256()
    for src in sources + headers:
        h.update((source_dir / src).read_bytes())
    h.update(" ".join(cflags + extra_flags).encode())
    target = out or cache_root() / h.hexdigest()[:16] / name
    if target.exists():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(suffix=".so", dir=target.parent)
    os.close(fd)
    cmd = [compiler(), *cflags, *extra_flags, "-shared",
           *(str(source_dir / s) for s in sources), "-lm", "-o", tmp]
    result = subprocess.run(cmd, capture_output=True, text=True)
    if result.returncode != 0:
        os.unlink(tmp)
        raise CompilerError(f"building the C library failed: {result.stderr.strip()[:2000]}")
    os.replace(tmp, target)
    return target


_D = ctypes.POINTER(ctypes.c_double)
_I = ctypes.POINTER(ctypes.c_int)
_SIGNATURES = {
    "headscan_dgm": (None, [_D, _D, _D]),
    "headscan_jacobian": (None, [_D, _D, _D]),
    "headscan_igm": (ctypes.c_int, [_D, ctypes.c_double, ctypes.c_int, ctypes.c_int, _D, _D]),
    "headscan_static_torques": (None, [_D, _D, _D, _D]),
    "headscan_criterion_gradient": (None, [_D, _D, _D, _D]),
    "headscan_pointwise_step": (ctypes.c_int, [_D, _D, _D, _D, ctypes.c_double, ctypes.c_double,
                                               _D]),
    "headscan_valid_intervals": (
        None,
        [ctypes.c_int, _D, _D, ctypes.c_int, ctypes.c_int, _D, _D, ctypes.c_double,
         ctypes.c_double, ctypes.c_double, ctypes.c_double, ctypes.c_double, _D, _D, _I],
    ),
    "headscan_pointwise_trajectory": (
        ctypes.c_int,
        [ctypes.c_int, _D, ctypes.c_int, _D, _D, _D, ctypes.c_double, ctypes.c_double,
         ctypes.c_double, ctypes.c_int, _D, _I],
    ),
}


def load_library(path: Path) -> ctypes.CDLL:
    """Load a built library and declare the public signatures."""
    lib = ctypes.CDLL(str(path))
    for name, (res, args) in _SIGNATURES.items():
        fn = getattr(lib, name)
        fn.restype, fn.argtypes = res, args
    return lib


@cache
def library() -> ctypes.CDLL:
    """The committed generated library, built on first use."""
    return load_library(build())


@cache
def ocp_stage_library() -> Path:
    """The CasADi-generated OCP stage functions (headscan_ocp.c), compiled, for ca.external."""
    return build(sources=("headscan_ocp.c", "headscan_ocp_batch.c"), headers=(),
                 cflags=("-O2", "-fPIC"), name="libheadscan_ocp.so")


@cache
def ocp_stage_batch() -> ctypes.CDLL:
    """headscan_ocp_batch from the OCP stage library, declared for ctypes."""
    lib = ctypes.CDLL(str(ocp_stage_library()))
    fn = lib.headscan_ocp_batch
    fn.restype = ctypes.c_int
    fn.argtypes = [ctypes.c_int, ctypes.c_int, _D, _D, _D, _D, ctypes.c_double, ctypes.c_double,
                   _D, _D]
    return lib


def stage_batch(kind: int, d2: np.ndarray, X: np.ndarray, F: np.ndarray, p: np.ndarray,
                si: float, sj: float) -> tuple[np.ndarray, np.ndarray]:
    """Criterion and d/dd2 (kind 0) or d2/dd2^2 (kind 1) at n samples; X (n, 4), F (n, 3)."""
    d2 = np.ascontiguousarray(d2, float)
    n = d2.size
    out0, out1 = np.empty(n), np.empty(n)
    rc = ocp_stage_batch().headscan_ocp_batch(kind, n, ptr(d2), ptr(X), ptr(F), ptr(p), si, sj,
                                              ptr(out0), ptr(out1))
    if rc:
        raise RuntimeError(f"headscan_ocp_batch failed with {rc}")
    return out0, out1


def ptr(a: np.ndarray) -> ctypes._Pointer:
    """ctypes pointer to a C-contiguous float64 array."""
    assert a.dtype == np.float64 and a.flags.c_contiguous
    return a.ctypes.data_as(_D)


def pointwise_trajectory(X: np.ndarray, branch_i: int, F: np.ndarray, p: np.ndarray,
                         q0: np.ndarray, K: float, k0: float, tol: float, max_iter: int
                         ) -> tuple[int, np.ndarray, np.ndarray]:
    """Run headscan_pointwise_trajectory: (status, Q (N, 5), iterations (N,))."""
    X = np.ascontiguousarray(X, float)
    F = np.ascontiguousarray(F, float)
    n = X.shape[0]
    Q = np.zeros((n, 5))
    its = np.zeros(n, dtype=np.intc)
    status = library().headscan_pointwise_trajectory(
        n, ptr(X), branch_i, ptr(F), ptr(np.ascontiguousarray(p, float)),
        ptr(np.ascontiguousarray(q0, float)), K, k0, tol, max_iter, ptr(Q),
        its.ctypes.data_as(_I),
    )
    return status, Q, its


def valid_intervals(X: np.ndarray, d2: np.ndarray, branch: tuple[int, int], p: np.ndarray,
                    ranges: np.ndarray, c4_max: float, stroke: tuple[float, float],
                    step: float = 0.01, tol: float = 1e-9
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """headscan_valid_intervals: (lo, hi, ok) per sample for X (N, 4) and d2 (N,)."""
    X = np.ascontiguousarray(X, float)
    d2 = np.ascontiguousarray(d2, float)
    n = d2.size
    lo, hi = np.full(n, np.nan), np.full(n, np.nan)
    ok = np.zeros(n, dtype=np.intc)
    library().headscan_valid_intervals(
        n, ptr(X), ptr(d2), branch[0], branch[1], ptr(np.ascontiguousarray(p, float)),
        ptr(np.ascontiguousarray(ranges, float)), c4_max, stroke[0], stroke[1], step, tol,
        ptr(lo), ptr(hi), ok.ctypes.data_as(_I))
    return lo, hi, ok.astype(bool)
