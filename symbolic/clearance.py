"""Head clearance: signed distance from a point to the surface of the head K.

The inside of the head is K = {r <= a, z <= d + b sqrt(1 - r^2/a^2)} in F0, r = sqrt(x^2 + y^2):
the ellipsoidal cap above the vessel's cylindrical wall r = a. K is a solid of revolution, so
the nearest surface point of any point lies in its meridian half-plane (u = r >= 0, v = z - d).
There the surface is the quarter-ellipse arc A = (a cos phi, b sin phi), phi in [0, pi/2], and
the wall W = {u = a, v <= 0}; they meet at the corner (a, 0). The clearance is
min(dist(A), dist(W)), positive where the point is in K and negative outside. dist(W) is
sqrt((u - a)^2 + max(v, 0)^2). Every point of the upper half-ellipse (a c, b s), s >= 0, also
lies on the surface: for c < 0 it is the point on the far side of the axis. So the distance
to any such point is an upper bound, and the minimum is exact as soon as one candidate is the
nearest point. The arc candidate only has to be exact where the arc is nearer than the wall.

The arc (Eberly, "Distance from a point to an ellipse, an ellipsoid, or a hyperellipsoid").
Take the canonical axes e0 = max(a, b) >= e1 = min(a, b) and the point y = (y0, y1) in them.
A stationary point of the distance is x_i = e_i^2 y_i / (t + e_i^2) on the ellipse. With
z_i = y_i / e_i, ratio = (e0/e1)^2 and sigma = 1 + t / e1^2 (0 at the pole of the minor term)
this is w = (w0, w1) = (ratio z0 / (sigma + ratio - 1), z1 / sigma) = (cos phi, sin phi) with
|w| = 1. So sigma is a root of G(sigma) = 1/|w| - 1. 1/|w| is the power mean of order -2 of
sigma / z1 and (sigma + ratio - 1) / (ratio z0), both linear in sigma, so G is concave. Newton
from a point where G <= 0 therefore converges monotonically, with no overshoot. Every root has
w0 <= 1, that is sigma >= delta = 1 - ratio + ratio z0; the iterates are clamped there.
  Case A, y1 >= 0 (at or above z = d; mirrored in v where a <= b, where then nothing below d is
  nearer than the wall). The root is unique on sigma > 0 and G increases. Start at the largest
  lower bound: w1 <= 1 gives z1, w0 <= 1 gives delta, 1 - w0^2 <= 2 (sigma - delta) /
  (ratio z0) gives sigma^2 (sigma - delta) >= kappa = ratio z0 z1^2 / 2, and one Newton step
  from sigma = 1 (where w = (z0, z1)) lands at or below the root, G being concave. The third
  puts the start near the root close to the evolute's cusp, the fourth near the surface.
  Case B, y1 < 0 (below z = d, a > b). The arc's only interior minimum is the larger root of G
  on (1 - ratio, 0), right of the maximum of G. Newton starts at the upper bound
  min(z1, -sqrt(kappa / -delta)) and moves left. Where G has no root the iterates stop at delta;
  then the corner, and so the wall, is nearer.
NEWTON_STEPS steps give the clearance to 2e-15 m for the default head and to 5e-12 m for any
a / b from 1/100 to 100 (against the converged iteration; tests/symbolic/test_clearance.py
checks 1e-9 m against a brute-force search). The candidate is w normalised, a point exactly on
the ellipse, so an error along the tangent changes the distance only to second order.
|z1| <= FLAT (a point on the major axis, to rounding) takes c = min(1, ratio z0 / (ratio - 1)),
s = sqrt(1 - c^2), Eberly's closed form for z1 = 0: a point of the ellipse whose distance is
within |z1| e1 <= 1e-16 e1 of the nearest one's. The iteration needs it: exactly at the
evolute's cusp with 0 < z1 < 1e-27, where delta rounds to either side of 0 and the start lies
orders of magnitude from the root, its four steps left the distance 2e-5 m off for a = 1 m,
b = 1.001 m (a property test drew this in CI). A point on the rotation axis and the centre need no
special case. Each quantity of an iteration is a symbol of its own (a step): as one expression
the iteration would be a tree exponential in NEWTON_STEPS. An iteration costs 2 divisions and
1 square root.
"""

from __future__ import annotations

from collections.abc import Callable

import sympy as sp

from .geometry import frames

#: Names of the head parameters h = [a, b, d] [m] (environment.toml [head]).
HEAD_NAMES: tuple[str, ...] = ("head_a", "head_b", "head_d")
#: DH frames whose origins are the joint centres of joints 3, 4 and 5 (O2, O3, O4).
JOINT_CENTRE_FRAMES: tuple[int, ...] = (2, 3, 4)
#: Newton steps on G (the module docstring).
NEWTON_STEPS = 4
#: Guard against zero denominators: far below any length that matters, and its cube is normal.
TINY = sp.Float("1e-100")
#: |z1| (in units of the minor semi-axis) at or below which a point is on the major axis.
FLAT = sp.Float("1e-16")

#: Assignments (symbol, expression) to evaluate in order, each using the symbols before it.
Steps = list[tuple[sp.Symbol, sp.Expr]]


def head() -> sp.Matrix:
    """h = [a, b, d]: semi-axes of the cap and height of its centre above F0 [m]."""
    return sp.Matrix(sp.symbols(HEAD_NAMES, real=True))


def where(cond: sp.Basic, yes: sp.Expr, no: sp.Expr) -> sp.Expr:
    """yes where cond holds, else no (generated as m.where in Python, a ternary in C)."""
    return sp.Piecewise((yes, cond), (no, True), evaluate=False)


# max and min of finite values, printed as m.fmax / m.fmin in Python and as ternaries in C,
# which compile to inline maxsd / minsd where libm's fmax and fmin are calls.
class Larger(sp.Function):
    """max(x, y) of two finite values."""

    nargs = 2


class Smaller(sp.Function):
    """min(x, y) of two finite values."""

    nargs = 2


def _max(*args: sp.Expr) -> sp.Expr:
    out, *rest = args
    for x in rest:
        out = Larger(out, x)
    return out


def _min(*args: sp.Expr) -> sp.Expr:
    out, *rest = args
    for x in rest:
        out = Smaller(out, x)
    return out


# Relations left unevaluated: SymPy's simplification of them walks whole trees.
def _lt(x: sp.Expr, y: sp.Expr) -> sp.Basic:
    return sp.Lt(x, y, evaluate=False)


def _le(x: sp.Expr, y: sp.Expr) -> sp.Basic:
    return sp.Le(x, y, evaluate=False)


def _assigner(steps: Steps, tag: str) -> Callable[[str, sp.Expr], sp.Symbol]:
    def assign(name: str, expr: sp.Expr) -> sp.Symbol:
        sym = sp.Symbol(f"{tag}_{name}", real=True)
        steps.append((sym, expr))
        return sym
    return assign


def arc_point(u: sp.Symbol, v: sp.Symbol, a: sp.Expr, b: sp.Expr, tag: str
              ) -> tuple[Steps, sp.Expr, sp.Expr]:
    """(steps, pu, pv): a point of the upper half-ellipse, the arc's nearest to (u, v)."""
    steps: Steps = []
    assign = _assigner(steps, tag)
    swap = _lt(a, b)
    e0, e1 = _max(a, b), _min(a, b)
    ratio = (e0 / e1) ** 2
    vv = where(_lt(b, a), v, sp.Abs(v))
    z0 = assign("z0", where(swap, vv, u) / e0)
    z1 = assign("z1", where(swap, u, vv) / e1)
    rz0 = assign("rz0", ratio * z0)
    delta = assign("delta", 1 - ratio + rz0)
    kappa = assign("kappa", rz0 * z1**2 / 2)
    below = _lt(z1, -TINY)
    sign = assign("sign", where(below, -1, 1))
    cusp = assign("cusp", sp.sqrt(kappa / _max(-2 * delta, TINY)))
    # One Newton step from sigma = 1, where w = (z0, z1): by concavity at or below the root
    # (at the centre, |z| < 1e-50, where the slope vanishes: delta instead).
    n2 = assign("n2", z0**2 + z1**2)
    slope1 = assign("slope1", z0**2 / ratio + z1**2)
    from_one = where(_lt(TINY, slope1), 1 + n2 * (sp.sqrt(n2) - 1) / _max(slope1, TINY), delta)
    start_a = _max(z1, delta, _min(sp.cbrt(kappa / 2), cusp), from_one)
    start_b = _max(_min(z1, -sp.sqrt(2) * cusp), delta)
    sigma = assign("sigma0", where(below, start_b, start_a))

    # |sigma| >= |z1| and sigma + ratio - 1 = (sigma - delta) + ratio z0 >= ratio z0 hold at
    # every root; held everywhere they keep |w0|, |w1| <= 1, also where rounding or the
    # absence of a root (case B) would not.
    floor = assign("floor", _max(sp.Abs(z1), TINY))

    def terms(k: int, s: sp.Symbol) -> tuple[sp.Symbol, sp.Symbol, sp.Symbol]:
        """|sigma|, sigma + ratio - 1 (both guarded) and 1 / their product, at iterate k."""
        m = assign(f"m{k}", _max(sign * s, floor))
        q = assign(f"q{k}", _max(_max(sign * m - delta, 0) + rz0, TINY))
        return m, q, assign(f"inv{k}", 1 / (m * q))

    for k in range(NEWTON_STEPS):
        m, q, inv = terms(k, sigma)
        w0 = assign(f"w0{k}", rz0 * m * inv)  # ratio z0 / q
        w1 = assign(f"w1{k}", z1 * q * inv)  # z1 / |sigma|
        n2 = assign(f"n2{k}", w0**2 + w1**2)
        slope = _max(inv * (sign * w0**2 * m + w1**2 * q), TINY)  # sign |w|^3 dG/dsigma
        step = sign * n2 * (sp.sqrt(n2) - 1) / slope
        sigma = assign(f"sigma{k + 1}", _max(sigma + step, delta))
    m, q, inv = terms(NEWTON_STEPS, sigma)
    w0, w1 = assign("w0", rz0 * m * inv), assign("w1", sign * z1 * q * inv)  # both in [-1, 1]
    scale = assign("scale", 1 / _max(sp.sqrt(w0**2 + w1**2), TINY))
    flat = _le(sp.Abs(z1), FLAT)
    c_flat = _min(1, rz0 / _max(ratio - 1, TINY))
    c = assign("c", where(flat, c_flat, w0 * scale))
    s = assign("s", where(flat, sp.sqrt(_max(0, 1 - c_flat**2)), w1 * scale))
    return steps, where(swap, e1 * s, e0 * c), where(swap, e0 * c, e1 * s)


def point_clearance(r: sp.Expr, z: sp.Expr, h: sp.Matrix, tag: str = "p"
                    ) -> tuple[Steps, sp.Expr]:
    """(steps to evaluate first, signed distance [m] of the point (r, z) in F0 from K's surface)."""
    a, b, d = h
    u = sp.Symbol(f"{tag}_u", nonnegative=True)
    v = sp.Symbol(f"{tag}_v", real=True)
    steps, pu, pv = arc_point(u, v, a, b, tag)
    to_arc = sp.sqrt((u - pu) ** 2 + (v - pv) ** 2)
    to_wall = sp.sqrt((u - a) ** 2 + _max(v, 0) ** 2)
    distance = _min(to_arc, to_wall)
    inside = _le(_max(u - a, _min(v, (u / a) ** 2 + (v / b) ** 2 - 1)), 0)
    return [(u, r), (v, z - d), *steps], where(inside, distance, -distance)


def joint_centres() -> list[tuple[sp.Expr, sp.Expr]]:
    """(r, z) in F0 of the joint centres of joints 3, 4, 5: the origins O2, O3, O4 of frames()."""
    out = []
    for i in JOINT_CENTRE_FRAMES:
        x, y, z = frames()[i][:3, 3]
        out.append((sp.sqrt(sp.trigsimp(x**2 + y**2)), z))
    return out


def clearances(at: Callable[[sp.Expr], sp.Expr] | None = None) -> tuple[Steps, sp.Matrix]:
    """(steps, clearances [m] of O2, O3, O4 from the head's surface) in the joint coordinates
    q, or with the centres' coordinates rewritten by ``at`` (a pose)."""
    programs, out = [], []
    for i, (r, z) in zip(JOINT_CENTRE_FRAMES, joint_centres(), strict=True):
        if at is not None:
            r, z = at(r), at(z)
        steps, c = point_clearance(r, z, head(), f"o{i}")
        programs.append(steps)
        out.append(c)
    # The three iterations interleaved, step by step: independent chains side by side, which a
    # processor overlaps (each alone is a chain of dependent divisions and square roots).
    interleaved = [a for group in zip(*programs, strict=True) for a in group]
    return interleaved, sp.Matrix(out)
