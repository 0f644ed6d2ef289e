"""Angles carried by their cosine and sine, for the OCP's stage function (codegen.ocp_stage_source).

The IGM (eq. 7-10) gives theta3 and theta4 as atan2 of d2-dependent quantities, and the criterion
(eq. 24) reads only sines and cosines of theta1, theta3, theta3 + theta4 and theta3 + theta4 +
theta5 = alpha. An ``Angle`` is a sum of base angles with integer coefficients, each base with its
cosine and sine: atan2(y, x) is the base (x / r, y / r), r = sqrt(x^2 + y^2), where it depends on
d2, and sin and cos of a sum follow from the addition formulas. So theta3 + theta4 + theta5
cancels to alpha exactly and the stage function evaluates no atan2, sin or cos at an NLP point;
the values are the same functions, rounded differently (tests/methods/test_spline.py).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from types import SimpleNamespace
from typing import Any

import casadi as ca

#: One base angle: (key, coefficient, cosine, sine).
Term = tuple[Any, int, Any, Any]


@dataclass(frozen=True)
class Angle:
    """sum_k coefficient_k * base_k, in the order the bases first appeared."""

    terms: tuple[Term, ...]

    @staticmethod
    def of(value: Any) -> Angle:
        """value as an angle; a plain expression is its own base, with libm's cos and sin."""
        if isinstance(value, Angle):
            return value
        return Angle(((("value", str(value)), 1, ca.cos(value), ca.sin(value)),))

    def _plus(self, other: Any, sign: int) -> Angle:
        coeff: dict[Any, list[Any]] = {}
        for key, k, c, s in (*self.terms, *((key, sign * k, c, s)
                                             for key, k, c, s in Angle.of(other).terms)):
            coeff.setdefault(key, [0, c, s])[0] += k
        return Angle(tuple((key, k, c, s) for key, (k, c, s) in coeff.items() if k))

    def __add__(self, other: Any) -> Angle:
        return self._plus(other, 1)

    __radd__ = __add__

    def __sub__(self, other: Any) -> Angle:
        return self._plus(other, -1)

    def __rsub__(self, other: Any) -> Angle:
        return Angle.of(other)._plus(self, -1)

    def __neg__(self) -> Angle:
        return Angle(tuple((key, -k, c, s) for key, k, c, s in self.terms))

    @cached_property
    def cos_sin(self) -> tuple[Any, Any]:
        """(cos, sin) of the sum, by the addition formulas; built once per angle, so that its
        sin and cos share the products."""
        cs: tuple[Any, Any] | None = None
        for _, k, c, s in self.terms:
            for _ in range(abs(k)):
                s_k = s if k > 0 else -s
                cs = (c, s_k) if cs is None else (cs[0] * c - cs[1] * s_k,
                                                  cs[1] * c + cs[0] * s_k)
        return (1.0, 0.0) if cs is None else cs


def atan2_angle(varying: ca.SX) -> Callable[[Any, Any], Any]:
    """atan2 for the IGM: an Angle of cosine x / r and sine y / r where (y, x) depend on
    ``varying``; elsewhere libm's atan2 (computed once per sample, and finite at x = y = 0)."""

    def atan2(y: Any, x: Any) -> Any:
        if not ca.depends_on(ca.vertcat(y, x), varying):
            return ca.atan2(y, x)
        r = ca.sqrt(x * x + y * y)
        return Angle(((("atan2", str(y), str(x)), 1, x / r, y / r),))

    return atan2


def trig(base: SimpleNamespace, varying: ca.SX) -> SimpleNamespace:
    """base (a model.py math namespace on CasADi) with atan2, sin and cos on Angles."""
    return SimpleNamespace(**{**vars(base), "atan2": atan2_angle(varying),
                              "sin": lambda a: Angle.of(a).cos_sin[1],
                              "cos": lambda a: Angle.of(a).cos_sin[0]})
