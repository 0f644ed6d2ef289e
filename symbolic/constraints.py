"""Per-sample constraints of the d2 problem, as residuals r(d2) <= 0 of one sample.

At a sample the task X and the contact force F are fixed, so every per-sample limit of the
problem is a function of d2 alone through the IGM (eq. 7-10). Each limit here is one or two
residual rows, in its own unit, feasible where the row is <= 0; an absent limit is an infinite
bound (or, for theta1, a range at least 2 pi wide), which makes its rows -inf or <= 0. The run
time finds the valid d2 interval of a sample (the C march and edge search), the DP guess's
valid grid points and the check after a solve from this one function.

The bound vector b, in order (BOUND_NAMES):
  c4_max                                         reach: |c4| <= c4_max (1 - reach margin)
  theta1_min, theta1_max                         table angle, modulo 2 pi
  theta3_min, theta3_max ... theta5_min, _max    IGUS joint ranges [rad]
  tau3_max, tau4_max, tau5_max                   IGUS torque ratings [N m]
  clearance_min                                  head clearance of joints 3-5 [m] (-inf: none)
  head_a, head_b, head_d                         the head's cap (environment.toml [head]) [m]
"""

from __future__ import annotations

import sympy as sp

from .clearance import Steps, clearances
from .geometry import igm
from .parameters import joint_coordinates
from .statics import holding_torques

BOUND_NAMES: tuple[str, ...] = (
    "c4_max", "theta1_min", "theta1_max", "theta3_min", "theta3_max", "theta4_min",
    "theta4_max", "theta5_min", "theta5_max", "tau3_max", "tau4_max", "tau5_max",
    "clearance_min", "head_a", "head_b", "head_d",
)
#: The groups of residual rows: name -> (first row, end row).
GROUPS: dict[str, tuple[int, int]] = {
    "reach": (0, 1), "theta1 range": (1, 3), "joint ranges": (3, 9), "torque ratings": (9, 12),
    "head clearance": (12, 15),
}


def bounds() -> sp.Matrix:
    """The bound vector b (BOUND_NAMES)."""
    return sp.Matrix(sp.symbols(BOUND_NAMES, real=True))


def wrapped(theta: sp.Expr, lo: sp.Expr) -> sp.Expr:
    """theta shifted by a multiple of 2 pi into [lo, lo + 2 pi)."""
    return lo + (theta - lo) - 2 * sp.pi * sp.floor((theta - lo) / (2 * sp.pi))


def skipped_rows() -> tuple[tuple[sp.Basic, tuple[int, ...], sp.Expr], ...]:
    """(condition, rows, value) per group the generated code skips: without torque ratings
    (every tau_max infinite) the torque rows are -inf, and so are the head clearance rows without
    a clearance limit; the code then computes neither the torques nor the clearances."""
    b = dict(zip(BOUND_NAMES, bounds(), strict=True))
    unrated = sp.Eq(sp.Min(*(b[f"tau{j}_max"] for j in (3, 4, 5))), sp.oo, evaluate=False)
    unlimited = sp.Eq(b["clearance_min"], -sp.oo, evaluate=False)
    return tuple((cond, tuple(range(*GROUPS[name])), -sp.oo)
                 for cond, name in ((unrated, "torque ratings"), (unlimited, "head clearance")))


def pose_rows(Q: sp.Matrix, c4: sp.Expr) -> list[sp.Expr]:
    """The rows that need the pose alone (reach, theta1 range, joint ranges) at Q and c4."""
    b = dict(zip(BOUND_NAMES, bounds(), strict=True))
    th1 = wrapped(Q[0], b["theta1_min"])
    rows = [sp.Abs(c4) - b["c4_max"], b["theta1_min"] - th1, th1 - b["theta1_max"]]
    for k, j in enumerate((3, 4, 5)):
        rows += [b[f"theta{j}_min"] - Q[2 + k], Q[2 + k] - b[f"theta{j}_max"]]
    return rows


def path_residuals() -> tuple[sp.Matrix, Steps, tuple[sp.Symbol, sp.Symbol, sp.Symbol]]:
    """Residual rows (GROUPS) at the IGM pose of d2: (r, steps the rows use, (d2, si, sj))."""
    Q, c4, syms = igm()
    b = dict(zip(BOUND_NAMES, bounds(), strict=True))
    # The torque ratings and the head clearance (symbolic/clearance.py) from theta3 and theta4
    # of the pose as steps of their own, theta5 = alpha_arm - theta3 - theta4 (eq. 10): the
    # torques in static_torques' form at the IGM pose (to 1e-12 N m, tests/symbolic/
    # test_generated.py), one sincos per angle where the substituted sin(atan2(..)) forms took
    # two more atan2, a pow and two sqrt (the DP guess's stage costs with the clearance and
    # ratings of ocp.studies.bench.CONSTRAINED: 10.7 -> 8.3 ms). Each group has steps of its
    # own, so that its sincos stay inside its skip block (shared, they would be computed where
    # neither group is).
    alpha_arm = Q[2] + Q[3] + Q[4]

    def at(theta3: sp.Symbol, theta4: sp.Symbol) -> sp.Matrix:
        return sp.Matrix([Q[0], Q[1], theta3, theta4, alpha_arm - theta3 - theta4])

    rated = sp.symbols("rated_theta3 rated_theta4", real=True)
    tau = holding_torques().subs(dict(zip(joint_coordinates(), at(*rated), strict=True)),
                                 simultaneous=True)
    rows = pose_rows(Q, c4)
    rows += [sp.Abs(tau[k]) - b[f"tau{j}_max"] for k, j in enumerate((3, 4, 5))]
    pose = sp.symbols("pose_theta3 pose_theta4", real=True)
    steps, clearance = clearances(at(*pose))
    rows += [b["clearance_min"] - c for c in clearance]
    return sp.Matrix(rows), [(rated[0], Q[2]), (rated[1], Q[3]), (pose[0], Q[2]),
                             (pose[1], Q[3]), *steps], syms
