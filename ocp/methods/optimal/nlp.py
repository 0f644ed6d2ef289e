"""What every transcription shares: the NLP handed to IPOPT, sparse rows, and the interface.

A transcription turns the statement (ocp.methods.problem) into an NLP, maps the NLP's solution
back to d2 on the samples, maps a violated row back to a sample, and may refine itself (an
active set) after a solve. The derivatives are assembled by hand from the compiled per-sample
functions, not by AD of a mapped graph, which measured 10x slower (README, "The
optimal-control problem").
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import casadi as ca
import numpy as np

from ocp.methods.problem import Problem

#: Relative tightening of the rate limits in the NLP, so IPOPT's constraint tolerance cannot
#: take a solution past the limit that the check on the samples then enforces.
RATE_TIGHTENING = 1e-6


@dataclass(frozen=True)
class NLP:
    """An NLP ready for nlpsol, with hand-assembled derivative functions for IPOPT."""

    x: ca.MX
    p: ca.MX
    f: ca.MX
    g: ca.MX
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    p_value: np.ndarray
    groups: tuple[tuple[str, int, int], ...]  # (name, first row, end row) of g
    derivatives: dict[str, ca.Function] = field(default_factory=dict)
    keep: tuple = ()  # Python callbacks the solver calls; they must outlive it


@dataclass(frozen=True)
class Outcome:
    """What an NLP solver returned, before judging it."""

    x: np.ndarray
    solver: str
    status: str
    success: bool
    iterations: int
    objective: float
    build_s: float
    solve_s: float
    worst: tuple[str, int, float]  # constraint group, row in it, violation
    evaluations_s: dict[str, float]  # wall time per NLP function (nlp_f, ...)


class Transcription(Protocol):
    """One way of turning a Problem into an NLP (see the module docstring)."""

    name: str
    options: dict[str, Any]   # IPOPT options measured best for it
    nlp: NLP

    def banded(self) -> Any:
        """The NLP as an interior.BandedNLP, or None if it has no banded form."""

    def x0(self) -> np.ndarray:
        """The NLP's initial point from the guess."""

    def samples(self, x: np.ndarray) -> np.ndarray:
        """d2 at every sample for the NLP's x."""

    def sample_of(self, group: str, row: int) -> int:
        """The sample of row ``row`` of constraint group ``group`` ("bounds": of x)."""

    def refine(self, d2: np.ndarray) -> bool:
        """After a successful solve: True if the NLP was changed and must be solved again."""


def sparse(rows: np.ndarray, cols: np.ndarray, vals: np.ndarray, nrow: int, ncol: int
           ) -> ca.DM:
    """A CasADi DM from triplets (duplicates summed), built in NumPy: CasADi wants the nonzeros
    in column-major order, and Python lists of millions of entries are slow to hand over."""
    rows, cols = np.asarray(rows, np.int64).ravel(), np.asarray(cols, np.int64).ravel()
    vals = np.asarray(vals, float).ravel()
    key = cols * nrow + rows
    uniq, inv = np.unique(key, return_inverse=True)
    summed = np.bincount(inv, weights=vals, minlength=uniq.size)
    ucol, urow = uniq // nrow, uniq % nrow
    colind = np.searchsorted(ucol, np.arange(ncol + 1))
    sp = ca.Sparsity(nrow, ncol, colind.tolist(), urow.tolist())
    return ca.DM(sp, summed)


Triplets = tuple[np.ndarray, np.ndarray, np.ndarray, int]  # rows, cols, values, row count


def difference_triplets(n: int, order: int) -> Triplets:
    """The (n - order) x n matrix of forward (1) or second (2) differences as triplets."""
    coeffs = {1: (-1.0, 1.0), 2: (1.0, -2.0, 1.0)}[order]
    m = n - order
    rows = np.repeat(np.arange(m), len(coeffs))
    cols = (np.arange(m)[:, None] + np.arange(len(coeffs))[None, :]).ravel()
    return rows, cols, np.tile(coeffs, m), m


def difference_matrix(n: int, order: int) -> ca.DM:
    """Sparse (n - order) x n matrix of forward (1) or second (2) differences."""
    rows, cols, vals, m = difference_triplets(n, order)
    return sparse(rows, cols, vals, m, n)


def rate_triplets(prob: Problem, n: int, h: float) -> tuple[list[Triplets], list[np.ndarray],
                                                             list[tuple[str, int]]]:
    """The statement's rate groups as rows on n equally spaced values h apart: triplets,
    bounds (tightened by RATE_TIGHTENING) and (name, row count)."""
    trips, bounds, names = [], [], []
    for rate in prob.rates:
        rows, cols, vals, m = difference_triplets(n, rate.order)
        trips.append((rows, cols, vals / h**rate.order, m))
        bounds.append(np.full(m, rate.bound * (1 - RATE_TIGHTENING)))
        names.append((rate.name, m))
    return trips, bounds, names


def rate_rows(prob: Problem, n: int, h: float) -> tuple[list[ca.DM], list[np.ndarray],
                                                         list[tuple[str, int]]]:
    """rate_triplets as sparse matrices."""
    trips, bounds, names = rate_triplets(prob, n, h)
    return [sparse(r, c, v, m, n) for r, c, v, m in trips], bounds, names


def group_row(groups: tuple[tuple[str, int, int], ...], k: int, default: str
              ) -> tuple[str, int]:
    """The group of row k and the row's index in it; (default, k) outside every group."""
    for name, a, b in groups:
        if a <= k < b:
            return name, k - a
    return default, k


def row_groups(sizes: list[tuple[str, int]]) -> tuple[tuple[str, int, int], ...]:
    """(name, first row, end row) for consecutive groups of rows."""
    out, start = [], 0
    for name, size in sizes:
        out.append((name, start, start + size))
        start += size
    return tuple(out)


def trapezoid_weights(t: np.ndarray) -> np.ndarray:
    """w with sum(w f) = np.trapezoid(f, t)."""
    w = np.zeros_like(t)
    d = np.diff(t)
    w[:-1] += d / 2
    w[1:] += d / 2
    return w


class NumpyCallback(ca.Callback):
    """A CasADi Function evaluated by a Python function of NumPy arrays (and an optional
    Jacobian Function), so an MX graph can call the C batch evaluator directly."""

    def __init__(self, name: str, sp_in: list[ca.Sparsity], sp_out: list[ca.Sparsity],
                 fn, jacobian=None):
        ca.Callback.__init__(self)
        self._sp_in, self._sp_out, self._fn, self._jacobian = sp_in, sp_out, fn, jacobian
        self._keep: list = []
        self.construct(name, {"enable_fd": False})

    def get_n_in(self) -> int:
        return len(self._sp_in)

    def get_n_out(self) -> int:
        return len(self._sp_out)

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return self._sp_in[i]

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return self._sp_out[i]

    def eval(self, arg):
        return self._fn(*[np.array(a.nonzeros()) for a in arg])

    def has_jacobian(self) -> bool:
        return self._jacobian is not None

    def get_jacobian(self, name, inames, onames, opts):
        jac = self._jacobian(name)
        self._keep.append(jac)
        return jac
