"""Task geometry: penetrations lifted onto the head (eq. 12-13), probe axes and X_i (eq. 14-15).

The head's inner surface is the cap z = d + b sqrt(1 - r^2/a^2) of an ellipsoid of revolution.
Eq. 14 builds its direction from [1, 0, dz/dr]: the meridian's tangent, not the normal its text
speaks of. ``probe_axis = "normal"`` (default) uses the outward unit normal, along which a probe
pressed on the head from inside must point; "tangent" reproduces eq. 14 as printed. alpha is the
angle of the probe axis from z0 towards the outward radial direction, arccos(v[3]) (eq. 14).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ocp.base.scenario import Head, Scenario


@dataclass(frozen=True)
class Penetration:
    """One inspection point: index in visiting order, C on the surface, probe axis v, alpha."""

    index: int
    C: np.ndarray
    normal: np.ndarray
    axis: np.ndarray
    alpha: float

    @property
    def X(self) -> np.ndarray:
        """X_i = [C_i, alpha_i] (eq. 15)."""
        return np.array([*self.C, self.alpha])


def surface_height(head: Head, r: np.ndarray) -> np.ndarray:
    """z of the head at radius r (eq. 13) [m]."""
    return head.d + head.b * np.sqrt(1.0 - (np.asarray(r) / head.a) ** 2)


def lift(head: Head, cx: np.ndarray, cy: np.ndarray) -> np.ndarray:
    """Surface points C_i^0 (N, 3) above camera points (eq. 12-13)."""
    cx, cy = np.asarray(cx, float), np.asarray(cy, float)
    return np.column_stack([cx, cy, surface_height(head, np.hypot(cx, cy))])


def _radial(C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    r = np.hypot(C[:, 0], C[:, 1])
    safe = np.where(r > 0, r, 1.0)
    rho = np.column_stack([C[:, 0] / safe, C[:, 1] / safe, np.zeros_like(r)])
    rho[r == 0] = (1.0, 0.0, 0.0)  # on the axis any meridian will do
    return r, rho


def outward_normal(head: Head, C: np.ndarray) -> np.ndarray:
    """Outward unit normal (N, 3): the gradient of r^2/a^2 + (z-d)^2/b^2."""
    r, rho = _radial(C)
    n = rho * (r / head.a**2)[:, None]
    n[:, 2] = (C[:, 2] - head.d) / head.b**2
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def meridian_tangent(head: Head, C: np.ndarray) -> np.ndarray:
    """Unit [1, 0, dz/dr] rotated into the meridian (eq. 14 as printed)."""
    r, rho = _radial(C)
    dzdr = -head.b * r / (head.a**2 * np.sqrt(1.0 - (r / head.a) ** 2))
    v = rho.copy()
    v[:, 2] = dzdr
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def probe_alpha(v: np.ndarray) -> np.ndarray:
    """alpha = arccos(v[3]) (eq. 14), towards the outward radial direction [rad]."""
    return np.arccos(np.clip(v[:, 2], -1.0, 1.0))


def sector_points(scenario: Scenario) -> np.ndarray:
    """Camera points (N, 2) in visiting order: the sector, or the whole head by symmetry."""
    pen = scenario.penetrations
    base = np.column_stack([pen.cx, pen.cy])
    if not pen.full_head:
        return base
    points: list[np.ndarray] = []
    for k in range(pen.sectors):
        a = 2 * np.pi * k / pen.sectors
        R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        for p in base @ R.T:
            # Points on a sector border coincide with a neighbour's copy; keep the first.
            if not any(np.linalg.norm(p - o) < 1e-6 for o in points):
                points.append(p)
    return np.array(points)


def penetrations(scenario: Scenario) -> list[Penetration]:
    """Every penetration in visiting order with its surface point, normal, probe axis, alpha."""
    xy = sector_points(scenario)
    C = lift(scenario.head, xy[:, 0], xy[:, 1])
    n = outward_normal(scenario.head, C)
    v = n if scenario.task.probe_axis == "normal" else meridian_tangent(scenario.head, C)
    alpha = probe_alpha(v)
    return [Penetration(k, C[k], n[k], v[k], float(alpha[k])) for k in range(len(C))]


def contact_force(force: float, axis: np.ndarray) -> np.ndarray:
    """F = -f_reac v (eq. 16): the force ON the end effector BY the head while the probe is
    pressed along ``axis`` with ``force`` [N], in F0."""
    return -force * np.asarray(axis)
