"""Statics: holding torques of joints 3-5 from the recursion (eq. 21-22) and the k-form (eq. 23).

Convention, everywhere in the toolkit: F is the force applied ON the end effector BY the head,
in F0 [N]; in contact F = -f_reac v (eq. 16), v the outward normal. In eq. 21 f_{i+1} is the force
link i exerts on link i+1, so the end effector exerts f_{n+1} = -F on the head. The report writes
f_{n+1} = F_reac; its own k-form (eq. 23) is what the recursion gives with f_{n+1} = -F, which is
the sign kept here. The payload M is a point mass at the tip (origin of F5): it adds -M g0 to
f_{n+1} and M to m5 with no first moment about O5. Torques are projections on the joint axes
z_{i-1} (the report's eq. 22 writes z_i).
"""

from __future__ import annotations

import sympy as sp

from .geometry import frames
from .parameters import GRAVITY, PARAM_NAMES, contact_force, joint_coordinates, named, parameters


def gravity() -> sp.Matrix:
    """g0 = [0, 0, -9.81] in F0 (eq. 21)."""
    return sp.Matrix([0, 0, -GRAVITY])


def link_mass_com(i: int) -> tuple[sp.Symbol, sp.Matrix]:
    """Mass m_i and CoM r_{i,Ci}^i of link i in F_i (Table 2; link 5 without the payload)."""
    P = named(PARAM_NAMES, parameters())
    return P[f"m{i}"], sp.Matrix([P[f"c{i}{a}"] for a in "xyz"])


def holding_torques_recursion() -> sp.Matrix:
    """[tau3, tau4, tau5] from the force/moment recursion (eq. 21) projected on z_{i-1} (eq. 22)."""
    T = frames()
    g0 = gravity()
    M = named(PARAM_NAMES, parameters())["M"]
    f_next = -contact_force() - M * g0
    mu_next = sp.zeros(3, 1)
    tau = {}
    for i in (5, 4, 3):
        m, c = link_mass_com(i)
        r_i_ci = T[i][:3, :3] * c
        r_im1_ci = T[i][:3, 3] - T[i - 1][:3, 3] + r_i_ci
        f = f_next - m * g0
        mu = mu_next - f.cross(r_im1_ci) + f_next.cross(r_i_ci)
        tau[i] = (T[i - 1][:3, 2].T * mu)[0]
        f_next, mu_next = f, mu
    return sp.Matrix([tau[3], tau[4], tau[5]])


def contact_force_in_f2() -> sp.Matrix:
    """F2 = (R_2^0)^T F (eq. 23)."""
    return frames()[2][:3, :3].T * contact_force()


def k_coefficients() -> sp.Matrix:
    """k1..k6 of eq. 23, with F the force on the end effector and the payload in link 5."""
    P = named(PARAM_NAMES, parameters())
    F2 = contact_force_in_f2()
    g = gravity()[2]
    L2, L3, L4 = P["L2"], P["L3"], P["L4"]
    m3, m4, m5 = P["m3"], P["m4"], P["m5"] + P["M"]
    # First moments m_i r_i[1], m_i r_i[2]; the payload sits at O5 and adds none.
    h3x, h3y = P["m3"] * P["c3x"], P["m3"] * P["c3y"]
    h4x, h4y = P["m4"] * P["c4x"], P["m4"] * P["c4y"]
    h5x, h5y = P["m5"] * P["c5x"], P["m5"] * P["c5y"]
    return sp.Matrix(
        [
            F2[0] * L4 + m5 * g * L4 + g * h5x,
            F2[0] * L3 + (m5 + m4) * g * L3 + g * h4x,
            F2[0] * L2 + (m5 + m4 + m3) * g * L2 + g * h3x,
            g * h5y - F2[1] * L4,
            g * h4y - F2[1] * L3,
            g * h3y - F2[1] * L2,
        ]
    )


def holding_torques() -> sp.Matrix:
    """[tau3, tau4, tau5] in the k-form of eq. 23 (with k3 s3, not the report's "k3 sin s3")."""
    _, _, th3, th4, th5 = joint_coordinates()
    k1, k2, k3, k4, k5, k6 = k_coefficients()
    s345, c345 = sp.sin(th3 + th4 + th5), sp.cos(th3 + th4 + th5)
    s34, c34 = sp.sin(th3 + th4), sp.cos(th3 + th4)
    s3, c3 = sp.sin(th3), sp.cos(th3)
    tau5 = k1 * s345 + k4 * c345
    tau4 = tau5 + k2 * s34 + k5 * c34
    tau3 = tau4 + k3 * s3 + k6 * c3
    return sp.Matrix([tau3, tau4, tau5])


def criterion(tau: sp.Matrix) -> sp.Expr:
    """-w(Q) = tau3^2 + tau4^2 + tau5^2 (eq. 24), the quantity minimised [N^2 m^2]."""
    return sum(t**2 for t in tau)


def criterion_gradient(tau: sp.Matrix) -> sp.Matrix:
    """d(tau3^2 + tau4^2 + tau5^2)/dQ as a column (5); dw/dQ of eq. 26 is its negative."""
    return sp.Matrix([criterion(tau)]).jacobian(joint_coordinates()).T
