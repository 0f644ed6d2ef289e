"""Instantaneous kinematics: the 4x5 Jacobian J = dX/dQ (eq. 17) and dJ/dt (eq. 18)."""

from __future__ import annotations

import sympy as sp

from .geometry import dgm
from .parameters import joint_coordinates, joint_velocities


def jacobian() -> sp.Matrix:
    """J(Q) = d DGM / dQ, 4x5 (eq. 17: Xdot = J Qdot)."""
    return dgm().jacobian(joint_coordinates())


def jacobian_derivative() -> sp.Matrix:
    """dJ/dt = sum_k dJ/dq_k qdot_k, 4x5 (eq. 18: Xddot = J Qddot + dJ/dt Qdot)."""
    J = jacobian()
    return sum(
        (J.diff(qk) * vk for qk, vk in zip(joint_coordinates(), joint_velocities(), strict=True)),
        sp.zeros(*J.shape),
    )
