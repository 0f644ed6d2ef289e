"""Per-sample constraints of the d2 problem, as residuals r(d2) <= 0 of one sample.

At a sample the task X and the contact force F are fixed, so every per-sample limit of the
problem is a function of d2 alone through the IGM (eq. 7-10). Each limit here is one or two
residual rows, in its own unit, feasible where the row is <= 0; an absent limit is an infinite
bound (or, for theta1, a range at least 2 pi wide), which makes its rows -inf or <= 0. The run
time finds the valid d2 interval of a sample (C bisection), the DP guess's valid grid points
and the check after a solve from this one function.

The bound vector b, in order (BOUND_NAMES):
  c4_max                                         reach: |c4| <= c4_max (1 - reach margin)
  theta1_min, theta1_max                         table angle, modulo 2 pi
  theta3_min, theta3_max ... theta5_min, _max    IGUS joint ranges [rad]
  tau3_max, tau4_max, tau5_max                   IGUS torque ratings [N m]
"""

from __future__ import annotations

import sympy as sp

from .geometry import igm
from .parameters import joint_coordinates
from .statics import holding_torques

BOUND_NAMES: tuple[str, ...] = (
    "c4_max", "theta1_min", "theta1_max", "theta3_min", "theta3_max", "theta4_min",
    "theta4_max", "theta5_min", "theta5_max", "tau3_max", "tau4_max", "tau5_max",
)
#: The groups of residual rows: name -> (first row, end row).
GROUPS: dict[str, tuple[int, int]] = {
    "reach": (0, 1), "theta1 range": (1, 3), "joint ranges": (3, 9), "torque ratings": (9, 12),
}


def bounds() -> sp.Matrix:
    """The bound vector b (BOUND_NAMES)."""
    return sp.Matrix(sp.symbols(BOUND_NAMES, real=True))


def wrapped(theta: sp.Expr, lo: sp.Expr) -> sp.Expr:
    """theta shifted by a multiple of 2 pi into [lo, lo + 2 pi)."""
    return lo + (theta - lo) - 2 * sp.pi * sp.floor((theta - lo) / (2 * sp.pi))


def path_residuals() -> tuple[sp.Matrix, tuple[sp.Symbol, sp.Symbol, sp.Symbol]]:
    """Residual rows (GROUPS) at the IGM pose of d2; returns (r, (d2, si, sj))."""
    Q, c4, syms = igm()
    b = dict(zip(BOUND_NAMES, bounds(), strict=True))
    tau = holding_torques().subs(dict(zip(joint_coordinates(), Q, strict=True)),
                                 simultaneous=True)
    th1 = wrapped(Q[0], b["theta1_min"])
    rows = [sp.Abs(c4) - b["c4_max"], b["theta1_min"] - th1, th1 - b["theta1_max"]]
    for k, j in enumerate((3, 4, 5)):
        rows += [b[f"theta{j}_min"] - Q[2 + k], Q[2 + k] - b[f"theta{j}_max"]]
    rows += [sp.Abs(tau[k]) - b[f"tau{j}_max"] for k, j in enumerate((3, 4, 5))]
    return sp.Matrix(rows), syms
