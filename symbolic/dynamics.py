"""Dynamics: recursive Newton-Euler inverse dynamics of the whole chain (Table 2 inertias).

Vectors are in F0. Gravity enters as the base acceleration -g0, so with Qdot = Qddot = 0 the
result is the static recursion of eq. 21. The table and the linear-axis carriage (links 1, 2)
have no data in the report and are massless here: they carry no load on joints 3-5. The payload
M is a point mass at O5; the contact force F acts ON the end effector at O5 (see ``statics``).
"""

from __future__ import annotations

import sympy as sp

from .geometry import frames
from .parameters import (
    INERTIA_NAMES,
    PARAM_NAMES,
    contact_force,
    inertias,
    joint_accelerations,
    joint_velocities,
    named,
    parameters,
)
from .statics import gravity, link_mass_com

PRISMATIC = (2,)


def link_inertia(i: int) -> sp.Matrix:
    """I_i at the CoM in F_i, symmetric, from the six entries xx xy xz yy yz zz (Table 2)."""
    P = named(INERTIA_NAMES, inertias())
    xx, xy, xz, yy, yz, zz = (P[f"I{i}{c}"] for c in ("xx", "xy", "xz", "yy", "yz", "zz"))
    return sp.Matrix([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def inverse_dynamics() -> sp.Matrix:
    """tau(Q, Qdot, Qddot, F) of all five joints [N m, N for d2]: RNEA."""
    T = frames()
    qd, qdd = joint_velocities(), joint_accelerations()
    omega, domega, acc = sp.zeros(3, 1), sp.zeros(3, 1), -gravity()
    kin = {}
    for i in range(1, 6):
        z = T[i - 1][:3, 2]
        r = T[i][:3, 3] - T[i - 1][:3, 3]
        if i in PRISMATIC:
            acc = acc + qdd[i - 1] * z + 2 * qd[i - 1] * omega.cross(z)
        else:
            domega = domega + qdd[i - 1] * z + qd[i - 1] * omega.cross(z)
            omega = omega + qd[i - 1] * z
        acc = acc + domega.cross(r) + omega.cross(omega.cross(r))
        kin[i] = (omega, domega, acc)

    M = named(PARAM_NAMES, parameters())["M"]
    f_next = -contact_force() + M * kin[5][2]
    mu_next = sp.zeros(3, 1)
    tau = [sp.S.Zero] * 5
    for i in range(5, 0, -1):
        omega, domega, acc = kin[i]
        R = T[i][:3, :3]
        if i >= 3:
            m, c = link_mass_com(i)
            r_i_ci = R * c
            I0 = R * link_inertia(i) * R.T
            a_c = acc + domega.cross(r_i_ci) + omega.cross(omega.cross(r_i_ci))
            f = f_next + m * a_c
            r_im1_ci = T[i][:3, 3] - T[i - 1][:3, 3] + r_i_ci
            mu = (
                mu_next - f.cross(r_im1_ci) + f_next.cross(r_i_ci)
                + I0 * domega + omega.cross(I0 * omega)
            )
        else:
            r = T[i][:3, 3] - T[i - 1][:3, 3]
            f, mu = f_next, mu_next - f_next.cross(r)
        z = T[i - 1][:3, 2]
        tau[i - 1] = (z.T * (f if i in PRISMATIC else mu))[0]
        f_next, mu_next = f, mu
    return sp.Matrix(tau)
