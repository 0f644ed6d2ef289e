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

from collections.abc import Callable

import sympy as sp

from .clearance import Steps, clearances, joint_centres
from .geometry import igm
from .parameters import joint_coordinates
from .statics import criterion, holding_torques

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
    a clearance limit, and the joint-range rows with every range open (the joint certificate's
    call, ocp/model/c/headscan_joints.h); the code then computes neither the torques, nor the
    clearances, nor the joint angles' two atan2."""
    b = dict(zip(BOUND_NAMES, bounds(), strict=True))
    unrated = sp.Eq(sp.Min(*(b[f"tau{j}_max"] for j in (3, 4, 5))), sp.oo, evaluate=False)
    unlimited = sp.Eq(b["clearance_min"], -sp.oo, evaluate=False)
    open_ranges = sp.Eq(sp.Min(*(b[f"theta{j}_max"] for j in (3, 4, 5)),
                               *(-b[f"theta{j}_min"] for j in (3, 4, 5))), sp.oo, evaluate=False)
    return tuple((cond, tuple(range(*GROUPS[name])), -sp.oo)
                 for cond, name in ((open_ranges, "joint ranges"), (unrated, "torque ratings"),
                                    (unlimited, "head clearance")))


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
    # The torque ratings and the head clearance (symbolic/clearance.py) need the sines and
    # cosines of theta3 and theta3 + theta4 alone (theta3 + theta4 + theta5 = alpha_arm needs
    # the sample alone, eq. 10): from the IGM's own s3, c3, s4, c4 (eq. 9), normalised, by the
    # angle sum. Through the angles (sincos(atan2(..))) they cost two sincos a probe in each
    # group. The torques are static_torques' at the IGM pose to 1e-12 N m (tests/symbolic/
    # test_generated.py). Each group has steps of its own, so that its products stay inside
    # its skip block (shared, they would be computed where neither group is).
    rows = pose_rows(Q, c4)
    rated_at, rated = at_pose(Q, "rated")
    tau = rated_at(holding_torques())
    rows += [sp.Abs(tau[k]) - b[f"tau{j}_max"] for k, j in enumerate((3, 4, 5))]
    posed_at, posed = at_pose(Q, "pose")
    steps, clearance = clearances(posed_at)
    rows += [b["clearance_min"] - c for c in clearance]
    return sp.Matrix(rows), [*rated, *posed, *steps], syms


def at_pose(Q: sp.Matrix, tag: str) -> tuple[Callable[[sp.Expr], sp.Expr], Steps]:
    """A map of expressions in the joint coordinates to the IGM pose Q, where sin and cos of
    theta3 and of theta3 + theta4 are the symbols tag_s3, tag_c3, tag_s34, tag_c34; and their
    steps, from theta3 = atan2(s3, c3) and theta4 = atan2(s4, c4) of igm. The map raises
    ValueError where an expression needs theta3 or theta4 otherwise."""
    (s3, c3), (s4, c4) = Q[2].args, Q[3].args
    U3, V3, R3, S3, C3, U4, V4, R4, S4, C4, S34, C34 = sp.symbols(
        " ".join(f"{tag}_{n}" for n in "u3 v3 r3 s3 c3 u4 v4 r4 s4 c4 s34 c34".split()),
        real=True)
    th3, th4 = sp.symbols(f"{tag}_theta3 {tag}_theta4", real=True)
    alpha_arm = Q[2] + Q[3] + Q[4]
    pose = dict(zip(joint_coordinates(), [Q[0], Q[1], th3, th4, alpha_arm - th3 - th4],
                    strict=True))
    trig = {sp.sin(th3): S3, sp.cos(th3): C3, sp.sin(th3 + th4): S34, sp.cos(th3 + th4): C34}

    def rewrite(expr: sp.Expr) -> sp.Expr:
        out = expr.subs(pose, simultaneous=True).xreplace(trig)
        if out.free_symbols & {th3, th4}:
            raise ValueError(f"{expr} needs theta3 or theta4 beyond the sines and cosines of "
                             f"theta3 and theta3 + theta4")
        return out

    # Normalised: beyond the reach (|c4| > 1, s4 clamped to 0) the pairs are not of unit
    # length, and the rows there are the clamped pose's, as through the angles, which the edge
    # search's interpolation reads. Two square roots and divisions against two sincos. s3, c3,
    # s4, c4 are steps of their own, so that SymPy does not expand their squares.
    return rewrite, [(U3, s3), (V3, c3), (R3, 1 / sp.sqrt(U3**2 + V3**2)), (S3, U3 * R3),
                     (C3, V3 * R3), (U4, s4), (V4, c4), (R4, 1 / sp.sqrt(U4**2 + V4**2)),
                     (S4, U4 * R4), (C4, V4 * R4), (S34, S3 * C4 + C3 * S4),
                     (C34, C3 * C4 - S3 * S4)]


def pose_centres() -> tuple[sp.Matrix, Steps, tuple[sp.Symbol, sp.Symbol, sp.Symbol]]:
    """(r, z) [m] of the joint centres O2, O3, O4 at the IGM pose of d2 (3x2), as the head
    clearance rows see them (at_pose: no atan2, no sincos): (centres, steps, (d2, si, sj)).
    The clearance's certificate reads them where joint_centres of the IGM's pose cost two
    atan2 and two sincos."""
    Q, _, syms = igm()
    rewrite, steps = at_pose(Q, "pose")
    return sp.Matrix([[rewrite(r), rewrite(z)] for r, z in joint_centres()]), steps, syms


def pose_screen() -> tuple[sp.Matrix, Steps, tuple[sp.Symbol, sp.Symbol, sp.Symbol]]:
    """[tau3, tau4, tau5 [N m], s3, c3, s4, c4, alpha_arm, then (r, z) [m] of O2, O3, O4] at
    the IGM pose of d2, from one pose (at_pose): the inputs of the ratings', joints' and
    clearance's certificates in one evaluation, where path_residuals, joint_arguments and
    pose_centres each make the pose: (rows, steps, (d2, si, sj))."""
    Q, _, syms = igm()
    rewrite, steps = at_pose(Q, "scr")
    s3, c3, s4, c4 = (steps[k][0] for k in (3, 4, 8, 9))
    centres = [rewrite(e) for rz in joint_centres() for e in rz]
    return (sp.Matrix([*rewrite(holding_torques()), s3, c3, s4, c4, Q[2] + Q[3] + Q[4],
                       *centres]), steps, syms)


def pose_criterion() -> tuple[sp.Matrix, Steps, tuple[sp.Symbol, sp.Symbol, sp.Symbol]]:
    """[criterion (eq. 24) [N^2 m^2], c4] at the IGM pose of d2 (at_pose: no atan2, no sincos):
    (rows, steps, (d2, si, sj)). The grid searches read it at every reachable grid point, where
    the criterion of igm's pose costs two atan2 and three sincos."""
    Q, c4, syms = igm()
    rewrite, steps = at_pose(Q, "crit")
    return sp.Matrix([criterion(rewrite(holding_torques())), c4]), steps, syms
