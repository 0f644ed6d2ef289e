"""Independent references for the tests: a Pinocchio model built from the DH table, and
finite differences. Nothing here uses the generated code."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ocp.base.scenario import Robot

G = 9.81


def _dh(d: float, theta: float, a: float, alpha: float) -> pin.SE3:
    """Rz(theta) Tz(d) Tx(a) Rx(alpha) as an SE3."""
    Rz = pin.utils.rotate("z", theta)
    Rx = pin.utils.rotate("x", alpha)
    return pin.SE3(Rz, np.array([0, 0, d])) * pin.SE3(np.eye(3), np.array([a, 0, 0])) * pin.SE3(
        Rx, np.zeros(3)
    )


def pinocchio_model(robot: Robot, with_payload: bool = True) -> tuple[pin.Model, list[pin.SE3]]:
    """Chain of Table 1 in Pinocchio: joint i turns/slides about z_{i-1}; returns the model and,
    per joint, the constant transform from the joint frame to DH frame F_i."""
    model = pin.Model()
    model.gravity = pin.Motion(np.array([0, 0, -G]), np.zeros(3))
    L1, L2, L3, L4 = robot.L1, robot.L2, robot.L3, robot.L4
    # (joint type, constant part before the motion, constant part after the motion up to F_i)
    rows = [
        (pin.JointModelRZ(), pin.SE3.Identity(), _dh(0, 0, 0, np.pi / 2)),
        (pin.JointModelPZ(), _dh(0, np.pi / 2, 0, 0), _dh(0, 0, L1, np.pi / 2)),
        (pin.JointModelRZ(), pin.SE3.Identity(), _dh(0, 0, L2, 0)),
        (pin.JointModelRZ(), pin.SE3.Identity(), _dh(0, 0, L3, 0)),
        (pin.JointModelRZ(), pin.SE3.Identity(), _dh(0, 0, L4, 0)),
    ]
    links = {3: robot.link3, 4: robot.link4, 5: robot.link5_with_payload() if with_payload
             else robot.link5}
    parent, prev_after = 0, pin.SE3.Identity()
    to_frame = []
    for i, (joint, before, after) in enumerate(rows, start=1):
        jid = model.addJoint(parent, joint, prev_after * before, f"joint{i}")
        if i in links:
            link = links[i]
            body = pin.Inertia(link.mass, np.array(link.com), np.array(link.inertia))
            model.appendBodyToJoint(jid, after.act(body), pin.SE3.Identity())
        to_frame.append(after)
        parent, prev_after = jid, after
    return model, to_frame


def tip_force(model: pin.Model, data: pin.Data, to_frame: list[pin.SE3], F0: np.ndarray
              ) -> list[pin.Force]:
    """fext for rnea: force F0 (in F0, ON the end effector) applied at O5, in joint-5's frame."""
    fext = [pin.Force.Zero() for _ in range(model.njoints)]
    oMj = data.oMi[model.njoints - 1]
    jMtip = to_frame[-1]
    f_tip = pin.Force(jMtip.rotation.T @ oMj.rotation.T @ F0, np.zeros(3))
    fext[-1] = jMtip.act(f_tip)
    return fext


def rnea(robot: Robot, q: np.ndarray, v: np.ndarray, a: np.ndarray, F0: np.ndarray,
         with_payload: bool = True) -> np.ndarray:
    """Joint torques [N m; N] from Pinocchio's RNEA with the tip force F0 ON the end effector."""
    model, to_frame = pinocchio_model(robot, with_payload)
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    return pin.rnea(model, data, q, v, a, tip_force(model, data, to_frame, F0))


def tip_pose(robot: Robot, q: np.ndarray) -> pin.SE3:
    """F5 in F0 from Pinocchio's forward kinematics."""
    model, to_frame = pinocchio_model(robot)
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    return data.oMi[model.njoints - 1] * to_frame[-1]


def central_difference(f, x: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """d f / d x by central differences; f maps (n,) to (m,) or (m, k); result (m, ..., n)."""
    cols = []
    for k in range(len(x)):
        e = np.zeros_like(x)
        e[k] = h
        cols.append((np.asarray(f(x + e)) - np.asarray(f(x - e))) / (2 * h))
    return np.stack(cols, axis=-1)



def valid_pose(X: np.ndarray, d2: np.ndarray, branch: tuple[int, int], p: np.ndarray, limits,
               c4_max: float) -> tuple[np.ndarray, np.ndarray]:
    """(Q, ok) written out here, not from the generated residuals: the IGM pose exists with
    |c4| <= c4_max, d2 is in limits.d2 and theta1 (modulo 2 pi), theta3..5 in their ranges."""
    from ocp.model.poses import poses

    Q, c4 = poses(X, d2, branch, p)
    lo, hi = limits.d2
    ok = (np.abs(c4) <= c4_max) & (Q[1] >= lo) & (Q[1] <= hi)
    for j in (1, 3, 4, 5):
        rng = getattr(limits, f"theta{j}")
        if rng is None:
            continue
        th = Q[j - 1]
        if j == 1:
            shifted = rng[0] + np.mod(th - rng[0], 2 * np.pi)
            th = np.where(shifted <= rng[1], shifted, th)
        ok &= (th >= rng[0]) & (th <= rng[1])
    return Q, ok


# The head's clearance by brute-force search (no root finding shared with the toolkit).

def _refined_minimum(f, lo: float, hi: float, samples: int = 4001) -> float:
    """min of f on [lo, hi]: dense samples, then each local minimum zoomed in 12 times."""
    t = np.linspace(lo, hi, samples)
    y = f(t)
    left = np.r_[np.inf, y[:-1]]
    right = np.r_[y[1:], np.inf]
    best = float(y.min())
    for k in np.flatnonzero((y <= left) & (y <= right)):
        a, b = t[max(k - 1, 0)], t[min(k + 1, samples - 1)]
        for _ in range(12):
            tt = np.linspace(a, b, 41)
            yy = f(tt)
            j = int(np.argmin(yy))
            best = min(best, float(yy[j]))
            a, b = tt[max(j - 1, 0)], tt[min(j + 1, 40)]
    return best


def brute_force(r: float, z: float, head: tuple[float, float, float]) -> float:
    """Signed distance of the point (radius r, height z) from the surface of K, by search."""
    a, b, d = head
    u, v = r, z - d
    arc = _refined_minimum(lambda t: np.hypot(u - a * np.cos(t), v - b * np.sin(t)),
                           0.0, np.pi / 2)
    depth = 2.0 * (abs(v) + abs(u - a) + 1.0)  # the wall sampled well below the point
    wall = _refined_minimum(lambda t: np.hypot(u - a, v + t), 0.0, depth)
    distance = min(arc, wall)
    inside = r <= a and z <= d + b * np.sqrt(max(0.0, 1.0 - (r / a) ** 2))
    return distance if inside else -distance
