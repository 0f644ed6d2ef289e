"""`headscan urdf`: the manipulator as URDF, for ROS/RViz, MoveIt, Pinocchio or MuJoCo users.

The chain is Table 1 of the report (standard DH, T_i^{i-1} = Rz(theta_i) Tz(d_i) Tx(a_i)
Rx(alpha_i)). URDF moves a child about an axis through the joint origin, so the DH product is
split at the joint motion:

- link ``i``'s URDF frame J_i is F_{i-1} followed by the constant part *before* the motion
  (Tz(d_i) for a revolute joint, Rz(theta_i) for the prismatic one) and the motion itself; its z
  axis is the joint axis z_{i-1};
- the DH frame F_i is J_i followed by the constant part *after* the motion, Tx(a_i) Rx(alpha_i).

So joint i's ``<origin>`` is (after_{i-1}) (before_i) and its ``<axis>`` is z. The CoM and inertia
of a link, given in F_i (Table 2), are moved into J_i with after_i: c_J = a_i x + Rx(alpha_i) c and
I_J = Rx(alpha_i) I Rx(alpha_i)^T. A fixed ``probe_tip`` link sits at O5 with the axes of F5
(x: the probe axis). The payload is part of link 5 as a point mass at O5
(``Robot.link5_with_payload``), as in the toolkit's model.

Links 1 and 2 (table, carriage with column) are massless, as in the model (README, departure 8):
they get an ``<inertial>`` with zero mass and inertia, which Pinocchio and KDL accept. Simulators
that need a positive mass on every moving body (MuJoCo, Gazebo) must be given one by the user;
the joint torques of the IGUS joints do not depend on it.

Limits: the stroke and speed of the linear axis and the joint ranges come from ``[limits]``;
theta1 and theta3..5 without a range are ``continuous``. Efforts are ``tau3_max``.. when given.
Values the scenario does not have are placeholders (PLACEHOLDER_EFFORT, PLACEHOLDER_SPEED), marked
as such in a comment in the file.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from ocp.base.errors import UserError
from ocp.base.files import check_out_file, write_text
from ocp.base.scenario import Link, Range, Scenario, load
from ocp.model.functions import evaluate
from symbolic.generated import JOINT_TYPES

ROBOT_NAME = "headscan_vver1000_ndt"
#: Effort limit written where the scenario gives no rating [N m for revolute, N for prismatic].
PLACEHOLDER_EFFORT = 1000.0
#: Speed limit written for the revolute joints, which the scenario does not limit [rad/s].
PLACEHOLDER_SPEED = 1.0

LINK_NAMES = ("base_link", "table", "carriage", "link3", "link4", "link5")


def _rx(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rz(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _transform(R: np.ndarray | None = None, t: tuple[float, float, float] = (0.0, 0.0, 0.0)
               ) -> np.ndarray:
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    T[:3, 3] = t
    return T


def rpy(R: np.ndarray) -> tuple[float, float, float]:
    """URDF roll, pitch, yaw of a rotation matrix: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    pitch = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    if math.hypot(R[0, 0], R[1, 0]) < 1e-12:  # gimbal lock: put everything in yaw
        return (0.0, pitch, math.atan2(-R[0, 1], R[1, 1]))
    return (math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0]))


def dh_rows(scenario: Scenario) -> list[tuple[str, float, float, float, float]]:
    """Table 1: (joint type, d_i, theta_i, a_i, alpha_i) at Q = 0 (the variable entry is 0)."""
    table = evaluate("dh_table", np.zeros(5), scenario.robot.params()).reshape(5, 4)
    return [(kind, *map(float, row)) for kind, row in zip(JOINT_TYPES, table, strict=True)]


def split_dh(kind: str, d: float, theta: float, a: float, alpha: float
             ) -> tuple[np.ndarray, np.ndarray]:
    """(before, after) with T_i^{i-1} = before * motion(q_i) * after, both constant 4x4."""
    before = _transform(t=(0.0, 0.0, d)) if kind == "revolute" else _transform(_rz(theta))
    after = _transform(_rx(alpha), (a, 0.0, 0.0))
    return before, after


def _num(x: float) -> str:
    """Full precision (repr round-trips), no '-0'."""
    x = float(x)
    return "0" if x == 0.0 else repr(x)


def _vec(v) -> str:
    return " ".join(_num(x) for x in v)


def _origin(T: np.ndarray) -> str:
    return f'<origin xyz="{_vec(T[:3, 3])}" rpy="{_vec(rpy(T[:3, :3]))}"/>'


def link_in_joint_frame(link: Link, after: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """CoM and inertia (at the CoM) of a link given in F_i, expressed in J_i (F_i = J_i after)."""
    R, t = after[:3, :3], after[:3, 3]
    com = t + R @ np.array(link.com)
    inertia = R @ np.array(link.inertia) @ R.T
    return com, inertia


def _inertial(mass: float, com: np.ndarray, inertia: np.ndarray, indent: str) -> list[str]:
    J = inertia
    return [
        f"{indent}<inertial>",
        f'{indent}  <origin xyz="{_vec(com)}" rpy="0 0 0"/>',
        f'{indent}  <mass value="{_num(mass)}"/>',
        f'{indent}  <inertia ixx="{_num(J[0, 0])}" ixy="{_num(J[0, 1])}" ixz="{_num(J[0, 2])}" '
        f'iyy="{_num(J[1, 1])}" iyz="{_num(J[1, 2])}" izz="{_num(J[2, 2])}"/>',
        f"{indent}</inertial>",
    ]


def _limit(kind: str, rng: Range | None, effort: float | None, speed: float
           ) -> tuple[str, str, list[str]]:
    """(URDF joint type, <limit .../>, notes on placeholders)."""
    notes = []
    if effort is None:
        effort = PLACEHOLDER_EFFORT
        notes.append("effort is a placeholder (no rating in the scenario)")
    attrs = f'effort="{_num(effort)}" velocity="{_num(speed)}"'
    if rng is None:
        return "continuous", f"<limit {attrs}/>", notes
    return kind, f'<limit lower="{_num(rng[0])}" upper="{_num(rng[1])}" {attrs}/>', notes


def _in_comment(text: str) -> str:
    """text as it may stand in an XML comment, which must hold no "--" (a path "a--b" or
    "x-->y" made the file not well-formed) nor end in "-"."""
    while "--" in text:
        text = text.replace("--", "- -")
    return text + " " if text.endswith("-") else text


def urdf_text(scenario: Scenario) -> str:
    """The URDF document of the manipulator described by ``scenario``."""
    robot, lim = scenario.robot, scenario.limits
    links: dict[int, Link] = {3: robot.link3, 4: robot.link4, 5: robot.link5_with_payload()}
    ranges = {1: lim.theta1, 2: lim.d2, 3: lim.theta3, 4: lim.theta4, 5: lim.theta5}
    efforts = {1: None, 2: None, 3: lim.tau3_max, 4: lim.tau4_max, 5: lim.tau5_max}
    speeds = {1: PLACEHOLDER_SPEED, 2: lim.d2_speed, 3: PLACEHOLDER_SPEED,
              4: PLACEHOLDER_SPEED, 5: PLACEHOLDER_SPEED}
    descriptions = {
        1: "rotary table theta1 about z0 [rad]",
        2: "horizontal linear axis d2 along z1 [m]",
        3: "IGUS shoulder theta3 about z2 [rad]",
        4: "IGUS elbow theta4 about z3 [rad]",
        5: "IGUS wrist theta5 about z4 [rad]",
    }
    out = [
        '<?xml version="1.0"?>',
        f"<!-- Generated by `headscan urdf` from {_in_comment(str(scenario.source))}; do not "
        "edit. Units: m, kg,",
        "     s, rad; N m (revolute) and N (prismatic) for efforts. Link i's frame has its z axis",
        "     on joint i's axis (DH z_{i-1}); DH frame F_i = link frame * Tx(a_i) Rx(alpha_i).",
        f"     Payload {_num(robot.payload_mass)} kg as a point mass at the probe tip, in link5."
        " -->",
        f"<robot name={quoteattr(ROBOT_NAME)}>",
        '  <link name="base_link"/>',
    ]
    prev_after = np.eye(4)
    for i, (kind, d, theta, a, alpha) in enumerate(dh_rows(scenario), start=1):
        before, after = split_dh(kind, d, theta, a, alpha)
        name = LINK_NAMES[i]
        jtype, limit, notes = _limit(kind, ranges[i], efforts[i], speeds[i])
        if i != 2 and speeds[i] == PLACEHOLDER_SPEED:
            notes.append("velocity is a placeholder (not limited in the scenario)")
        out.append(f"  <!-- joint {i}: {descriptions[i]}"
                   + (f"; {'; '.join(notes)}" if notes else "") + " -->")
        out += [
            f'  <joint name="joint{i}" type="{jtype}">',
            f'    <parent link="{LINK_NAMES[i - 1]}"/>',
            f'    <child link="{name}"/>',
            f"    {_origin(prev_after @ before)}",
            '    <axis xyz="0 0 1"/>',
            f"    {limit}",
            "  </joint>",
        ]
        out.append(f'  <link name="{name}">')
        if i in links:
            com, inertia = link_in_joint_frame(links[i], after)
            out += _inertial(links[i].mass, com, inertia, "    ")
        else:
            out.append("    <!-- massless in the model (no inertial data in the report) -->")
            out += _inertial(0.0, np.zeros(3), np.zeros((3, 3)), "    ")
        out.append("  </link>")
        prev_after = after
    out += [
        "  <!-- probe tip: O5 with the axes of F5; x is the probe axis -->",
        '  <joint name="probe_tip_joint" type="fixed">',
        '    <parent link="link5"/>',
        '    <child link="probe_tip"/>',
        f"    {_origin(prev_after)}",
        "  </joint>",
        '  <link name="probe_tip"/>',
        "</robot>",
    ]
    return "\n".join(out) + "\n"


def write_atomic(path: Path, text: str | bytes) -> None:
    """Write ``text`` to a temporary file next to ``path`` and move it into place."""
    path = Path(path)
    if path.parent.exists() and not path.parent.is_dir():
        raise UserError(f"--out {path}: {path.parent} is not a directory", 2)
    if not path.parent.is_dir():
        raise UserError(f"--out {path}: directory {path.parent} does not exist", 2)
    check_out_file(path)
    try:
        write_text(path, text)
    except OSError as exc:
        raise UserError(f"--out {path}: cannot write: {exc.strerror}", 2) from None


def main(args: argparse.Namespace) -> int:
    sc = load(args.env, tuple(args.set or ()))
    write_atomic(Path(args.out), urdf_text(sc))
    print(f"wrote {args.out}", file=sys.stderr)
    return 0
