"""Geometry: the DH table (Table 1), frame transforms (eq. 4), DGM (eq. 5) and IGM (eq. 7-10).

alpha in the DGM is the report's theta3 + theta4 + theta5: the angle of x5 about z2, measured
from x2 (vertical, up) towards y2 (the linear-axis direction z1). It is an angle in the arm's
plane, so it depends on which way that plane faces. The task is physical (tip at C, probe axis
along v), and the toolkit states the task's alpha towards the tip's outward radial direction.
Branch i = 1 faces the arm's plane at the tip (alpha_arm = alpha); branch i = 2 turns the table
by pi and faces it away, so the same probe axis needs alpha_arm = -alpha. The report's eq. 7-10
keep alpha on branch 2 and so point the probe at the mirror image of v: see ``igm``.
"""

from __future__ import annotations

from functools import cache

import sympy as sp

from .parameters import PARAM_NAMES, joint_coordinates, named, parameters, task_coordinates


def dh_transform(d: sp.Expr, theta: sp.Expr, a: sp.Expr, alpha: sp.Expr) -> sp.Matrix:
    """T_i^{i-1} = Rz(theta) Tz(d) Tx(a) Rx(alpha) (eq. 4)."""
    ct, st, ca, sa = sp.cos(theta), sp.sin(theta), sp.cos(alpha), sp.sin(alpha)
    return sp.Matrix(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0, sa, ca, d],
            [0, 0, 0, 1],
        ]
    )


def dh_table() -> list[tuple[sp.Expr, sp.Expr, sp.Expr, sp.Expr]]:
    """Rows (d_i, theta_i, a_i, alpha_i) of Table 1."""
    th1, d2, th3, th4, th5 = joint_coordinates()
    P = named(PARAM_NAMES, parameters())
    half_pi = sp.pi / 2
    return [
        (0, th1, 0, half_pi),
        (d2, half_pi, P["L1"], half_pi),
        (0, th3, P["L2"], 0),
        (0, th4, P["L3"], 0),
        (0, th5, P["L4"], 0),
    ]


@cache
def frames() -> tuple[sp.Matrix, ...]:
    """T_i^0 for i = 0..5: the pose of every DH frame in F0."""
    out = [sp.eye(4)]
    for row in dh_table():
        out.append(out[-1] * dh_transform(*row))
    return tuple(T.applyfunc(sp.trigsimp) for T in out)


def arm_angle() -> sp.Expr:
    """alpha_arm = theta3 + theta4 + theta5, the last link's angle in the arm's plane (eq. 5)."""
    _, _, th3, th4, th5 = joint_coordinates()
    return th3 + th4 + th5


def dgm() -> sp.Matrix:
    """X = [O_5^0; alpha_arm] (eq. 5)."""
    T = frames()[-1]
    return sp.Matrix([T[0, 3], T[1, 3], T[2, 3], arm_angle()])


def probe_axis() -> sp.Matrix:
    """x5 in F0: the direction of the last link, from joint 5 to the tip."""
    return frames()[-1][:3, 0]


def _branch_symbols() -> tuple[sp.Symbol, sp.Symbol, sp.Symbol]:
    """d2 and the branch signs si, sj of the IGM (eq. 7-8)."""
    return sp.Symbol("d2", real=True), *sp.symbols("si sj", real=True)


def _wrist_in_arm_plane(d2: sp.Symbol, si: sp.Symbol) -> tuple[sp.Expr, sp.Expr, sp.Expr]:
    """(alpha_arm, u, w): the arm's angle and joint 5's centre relative to joint 3's in the
    arm's plane, u along the linear axis, w up (eq. 9's inputs)."""
    x, y, z, alpha = task_coordinates()
    P = named(PARAM_NAMES, parameters())
    L1, L4 = P["L1"], P["L4"]
    alpha_arm = si * alpha
    # s1 x - c1 y = si * r for theta1 of eq. 7; written so to avoid sin(atan2(..)) in the code.
    u = si * sp.sqrt(x**2 + y**2) - L4 * sp.sin(alpha_arm) - d2
    w = z - L4 * sp.cos(alpha_arm) - L1
    return alpha_arm, u, w


def igm_angle_arguments() -> tuple[sp.Matrix, tuple[sp.Symbol, sp.Symbol, sp.Symbol]]:
    """[u3, v3, u4, v4, alpha_arm] at the IGM pose of d2 without a division: positive multiples
    of igm's (s3, c3) and (s4, c4) (eq. 9), so that theta3 = atan2(u3, v3), theta4 =
    atan2(u4, v4) and theta5 = alpha_arm - theta3 - theta4 (eq. 10): with k = 2 L2 L3, u4 = k s4
    and v4 = k c4, and (u3, v3) = 2 L2 (u^2 + w^2) (s3, c3). The joint certificate's inputs
    (ocp/model/c/headscan_joints.h): (rows, (d2, si, sj))."""
    d2, si, sj = _branch_symbols()
    P = named(PARAM_NAMES, parameters())
    L2, L3 = P["L2"], P["L3"]
    alpha_arm, u, w = _wrist_in_arm_plane(d2, si)
    v4 = u**2 + w**2 - L2**2 - L3**2
    u4 = sj * sp.sqrt(sp.Max(0, (2 * L2 * L3) ** 2 - v4**2))
    u3 = u * v4 - w * u4 + 2 * L2**2 * u
    v3 = w * v4 + u * u4 + 2 * L2**2 * w
    return sp.Matrix([u3, v3, u4, v4, alpha_arm]), (d2, si, sj)


def igm() -> tuple[sp.Matrix, sp.Expr, tuple[sp.Symbol, sp.Symbol, sp.Symbol]]:
    """Closed-form IGM (eq. 7-10) parametrised by d2, realising the physical task.

    Returns (Q, c4, (d2, si, sj)): si = +1 / -1 selects branch i = 1 / 2 (eq. 7), sj = +1 / -1
    selects j = 1 / 2 (eq. 8). The task's alpha is towards the tip's outward radial direction; on
    branch i = 2 the arm's plane is reversed, so alpha_arm = si * alpha. The pose exists only if
    |c4| <= 1; s4 is clamped so the expression stays finite, and callers test c4.
    """
    x, y = task_coordinates()[:2]
    d2, si, sj = _branch_symbols()
    P = named(PARAM_NAMES, parameters())
    L2, L3 = P["L2"], P["L3"]
    th1 = sp.atan2(x, -y) + (1 - si) * sp.pi / 2
    alpha_arm, u, w = _wrist_in_arm_plane(d2, si)
    c4 = (w**2 + u**2 - L2**2 - L3**2) / (2 * L2 * L3)
    s4 = sj * sp.sqrt(sp.Max(0, 1 - c4**2))
    # u = A s3 + B c3, w = A c3 - B s3 with A = L2 + L3 c4, B = L3 s4 (eq. 9 as the report
    # prints it; the English brief's transcription flips the sign of the s4 term in s3).
    den = L3**2 + 2 * L2 * L3 * c4 + L2**2
    s3 = (L3 * u * c4 - L3 * w * s4 + L2 * u) / den
    c3 = (L3 * w * c4 + L3 * u * s4 + L2 * w) / den
    th3 = sp.atan2(s3, c3)
    th4 = sp.atan2(s4, c4)
    th5 = alpha_arm - th3 - th4
    return sp.Matrix([th1, d2, th3, th4, th5]), c4, (d2, si, sj)
