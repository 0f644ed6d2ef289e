"""Run-time model: CasADi Functions built from the generated ``model.py`` (no SymPy here).

Every Function takes column vectors in the order of the generated code: q (5), dq (5), ddq (5),
X (4), d2, si, sj (scalars, si/sj = +1 / -1 for branch i/j = 1 / 2), F (3, force ON the end
effector in F0 [N]), p (17, in the order of ``symbolic.generated.PARAM_NAMES``), I (18, inertias),
b (the bounds of path_residuals, ``symbolic.generated.BOUND_NAMES``), h (3, the head [a, b, d]).
Matrix outputs are returned as CasADi matrices of the documented shape.
"""

from __future__ import annotations

import math
from functools import cache
from types import SimpleNamespace

import casadi as ca
import numpy as np

from symbolic.generated import BOUND_NAMES, PARAM_NAMES, model

NPARAM = len(PARAM_NAMES)
NINERTIA = 18
SIZES = {"q": 5, "dq": 5, "ddq": 5, "X": 4, "d2": 1, "si": 1, "sj": 1, "F": 3, "p": NPARAM,
         "I": NINERTIA, "b": len(BOUND_NAMES), "c4v": 1, "h": 3}
ARGS = {
    "dgm": ("q", "p"),
    "jacobian": ("q", "p"),
    "jacobian_derivative": ("q", "dq", "p"),
    "igm": ("X", "d2", "si", "sj", "p"),
    "path_residuals": ("X", "F", "d2", "si", "sj", "p", "b"),
    "pose_residuals": ("q", "c4v", "b"),
    "dh_table": ("q", "p"),
    "static_torques": ("q", "F", "p"),
    "static_torques_recursion": ("q", "F", "p"),
    "k_coefficients": ("q", "F", "p"),
    "criterion": ("q", "F", "p"),
    "criterion_gradient": ("q", "F", "p"),
    "pointwise_terms": ("q", "F", "p"),
    "inverse_dynamics": ("q", "dq", "ddq", "F", "p", "I"),
    "frame_origins": ("q", "p"),
    "joint_centres": ("q", "p"),
    "pose_centres": ("X", "d2", "si", "sj", "p"),
    "joint_arguments": ("X", "d2", "si", "sj", "p"),
    "pose_criterion": ("X", "F", "d2", "si", "sj", "p"),
    "pose_screen": ("X", "F", "d2", "si", "sj", "p"),
    "frame_axes": ("q", "p"),
    "clearances": ("q", "p", "h"),
    "probe_axis": ("q", "p"),
}

#: Math namespace that makes the generated code build CasADi SX graphs.
CASADI_MATH = SimpleNamespace(
    sin=ca.sin, cos=ca.cos, sqrt=ca.sqrt, atan2=ca.atan2, fmax=ca.fmax, fmin=ca.fmin,
    abs=ca.fabs, floor=ca.floor, where=ca.if_else, skip=lambda cond: False, pi=math.pi
)
#: Math namespace that makes the generated code evaluate NumPy arrays elementwise.
NUMPY_MATH = SimpleNamespace(
    sin=np.sin, cos=np.cos, sqrt=np.sqrt, atan2=np.arctan2, fmax=np.fmax, fmin=np.fmin,
    abs=np.abs, floor=np.floor, where=np.where, skip=lambda cond: bool(np.all(cond)), pi=math.pi
)


def symbols(name: str) -> list[ca.SX]:
    """Fresh SX input symbols for the generated function ``name``."""
    return [ca.SX.sym(a, SIZES[a]) for a in ARGS[name]]


def expression(name: str, *args: ca.SX) -> ca.SX:
    """The generated function ``name`` applied to SX arguments, reshaped to its matrix shape."""
    rows, cols = model.SHAPES[name]
    flat = ca.vertcat(*getattr(model, name)(*args, CASADI_MATH))
    return ca.reshape(flat, cols, rows).T if cols > 1 else flat


@cache
def function(name: str) -> ca.Function:
    """CasADi Function for the generated model function ``name`` (built once per process)."""
    args = symbols(name)
    return ca.Function(name, args, [expression(name, *args)], list(ARGS[name]), [name])


def evaluate(name: str, *args: np.ndarray) -> np.ndarray:
    """Evaluate ``name`` on NumPy columns: each arg of shape (n,) or (n, N) for N samples."""
    flat = getattr(model, name)(*[np.asarray(a, dtype=float) for a in args], NUMPY_MATH)
    return np.stack(np.broadcast_arrays(*flat))
