"""Symbols of the model: joint coordinates Q (eq. 2), task X (eq. 1), the parameter vector p."""

from __future__ import annotations

import sympy as sp

#: Gravitational acceleration [m/s^2]; the report's g0 = [0, 0, -9.81] (eq. 21).
GRAVITY = sp.Float("9.81")

#: Names of the static parameter vector p, in order (the C header's HEADSCAN_NPARAM table).
PARAM_NAMES: tuple[str, ...] = (
    "L1", "L2", "L3", "L4",
    "m3", "c3x", "c3y", "c3z",
    "m4", "c4x", "c4y", "c4z",
    "m5", "c5x", "c5y", "c5z",
    "M",
)
#: Names of the inertia vector (at each link's CoM, in F_i; link 5 without the payload).
INERTIA_NAMES: tuple[str, ...] = tuple(
    f"I{i}{c}" for i in (3, 4, 5) for c in ("xx", "xy", "xz", "yy", "yz", "zz")
)


def _vector(names: str | tuple[str, ...]) -> sp.Matrix:
    return sp.Matrix(sp.symbols(names, real=True))


def joint_coordinates() -> sp.Matrix:
    """Q = [theta1, d2, theta3, theta4, theta5] (eq. 2)."""
    return _vector("theta1 d2 theta3 theta4 theta5")


def joint_velocities() -> sp.Matrix:
    """dQ/dt."""
    return _vector("dtheta1 dd2 dtheta3 dtheta4 dtheta5")


def joint_accelerations() -> sp.Matrix:
    """d2Q/dt2."""
    return _vector("ddtheta1 ddd2 ddtheta3 ddtheta4 ddtheta5")


def task_coordinates() -> sp.Matrix:
    """X = [x, y, z, alpha] (eq. 1)."""
    return _vector("x y z alpha")


def contact_force() -> sp.Matrix:
    """F: force ON the end effector BY the head, in F0 [N]."""
    return _vector("Fx Fy Fz")


def parameters() -> sp.Matrix:
    """p: lengths L1..L4 (eq. 3), mass and CoM of links 3-5 in F_i, payload mass M."""
    return _vector(PARAM_NAMES)


def inertias() -> sp.Matrix:
    """Inertia tensors of links 3-5 at their CoM in F_i (Table 2), six entries each."""
    return _vector(INERTIA_NAMES)


def named(names: tuple[str, ...], vector: sp.Matrix) -> dict[str, sp.Symbol]:
    """Map names to the entries of a symbol vector."""
    return dict(zip(names, vector, strict=True))
