"""The inspection scenario: environment.toml parsed once into a validated, immutable object.

Every problem with the file raises ``ScenarioError`` with one line naming the table, the key and
what is wrong; the command line prints it and exits with status 2.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np


class ScenarioError(ValueError):
    """A scenario file that cannot be used, with a one-line reason."""


Range = tuple[float, float]
Branch = tuple[int, int]
BRANCHES: tuple[Branch, ...] = ((1, 1), (1, 2), (2, 1), (2, 2))


@dataclass(frozen=True)
class Head:
    """Ellipsoidal cap z = d + b sqrt(1 - r^2/a^2) (eq. 13) [m]."""

    a: float
    b: float
    d: float


@dataclass(frozen=True)
class Penetrations:
    """Penetration centres on the x0-y0 plane in visiting order [m] and the head's symmetry."""

    cx: tuple[float, ...]
    cy: tuple[float, ...]
    full_head: bool
    sectors: int


@dataclass(frozen=True)
class Link:
    """Mass [kg], CoM in F_i [m] and inertia at the CoM in F_i [kg m^2] of one link (Table 2)."""

    mass: float
    com: tuple[float, float, float]
    inertia: tuple[tuple[float, float, float], ...]

    def inertia_entries(self) -> tuple[float, ...]:
        """xx, xy, xz, yy, yz, zz."""
        (xx, xy, xz), (_, yy, yz), (_, _, zz) = self.inertia
        return (xx, xy, xz, yy, yz, zz)


@dataclass(frozen=True)
class Robot:
    """Lengths L1..L4 [m] (eq. 3), links 3-5 (Table 2) and the payload at the tip [kg]."""

    L1: float
    L2: float
    L3: float
    L4: float
    payload_mass: float
    link3: Link
    link4: Link
    link5: Link

    def params(self) -> np.ndarray:
        """p (17): L1..L4, (mass, com) of links 3, 4, 5 without payload, payload mass."""
        values = [self.L1, self.L2, self.L3, self.L4]
        for link in (self.link3, self.link4, self.link5):
            values += [link.mass, *link.com]
        values.append(self.payload_mass)
        return np.array(values, dtype=float)

    def inertia_params(self) -> np.ndarray:
        """Inertia entries (18) of links 3, 4, 5 at their CoM, link 5 without the payload."""
        return np.array(
            [v for link in (self.link3, self.link4, self.link5) for v in link.inertia_entries()]
        )

    def link5_with_payload(self) -> Link:
        """Link 5 with the payload as a point mass at O5: mass, CoM and inertia at the new CoM."""
        m, M = self.link5.mass, self.payload_mass
        c = np.array(self.link5.com)
        total = m + M
        com = m * c / total
        shift = lambda r: np.dot(r, r) * np.eye(3) - np.outer(r, r)  # noqa: E731
        inertia = np.array(self.link5.inertia) + m * shift(c - com) + M * shift(-com)
        return Link(total, tuple(com.tolist()), tuple(tuple(r) for r in inertia.tolist()))


@dataclass(frozen=True)
class Task:
    """Probe axis choice, contact force [N], planner limits [m/s, m/s^2], dwell and dt [s]."""

    probe_axis: str
    force: float
    v_max: float
    a_max: float
    dwell: float
    dt: float


@dataclass(frozen=True)
class Limits:
    """Stroke [m], axis speed [m/s] and acceleration [m/s^2], joint ranges [rad], ratings [N m]."""

    d2: Range
    d2_speed: float
    d2_accel: float
    theta1: Range | None = None
    theta3: Range | None = None
    theta4: Range | None = None
    theta5: Range | None = None
    tau3_max: float | None = None
    tau4_max: float | None = None
    tau5_max: float | None = None

    def joint_ranges(self) -> dict[int, Range]:
        """Given ranges of the revolute joints, keyed by joint index 1, 3, 4, 5."""
        ranges = {1: self.theta1, 3: self.theta3, 4: self.theta4, 5: self.theta5}
        return {k: v for k, v in ranges.items() if v is not None}


@dataclass(frozen=True)
class PointwiseSettings:
    """Gains and stopping rule of the report's iteration (eq. 26)."""

    K: float
    k0: float
    tolerance: float
    max_iter: int
    branch: Branch


@dataclass(frozen=True)
class OcpSettings:
    """Smoothness weight, reachability margin on |c4| and branch choice of the OCP."""

    smoothness: float
    reach_margin: float
    branch: Branch | None  # None: "auto"
    transcription: str = "spline"  # "spline" or "samples"
    knot_spacing: float = 0.1      # [s] between spline knots


@dataclass(frozen=True)
class Scenario:
    """The whole scenario, as read from one environment.toml."""

    head: Head
    penetrations: Penetrations
    robot: Robot
    task: Task
    limits: Limits
    pointwise: PointwiseSettings
    ocp: OcpSettings
    source: str = field(default="environment.toml", compare=False)

    def with_changes(self, **tables: Any) -> Scenario:
        """A copy with whole tables replaced (values are re-validated)."""
        return validate(replace(self, **tables))


# --- reading -------------------------------------------------------------------------------


class _Table:
    """A TOML table being read: every key taken is checked, leftovers are reported."""

    def __init__(self, raw: dict[str, Any], name: str, where: str):
        if not isinstance(raw, dict):
            raise ScenarioError(f"{where}: [{name}] must be a table")
        self.raw, self.name, self.where, self.seen = raw, name, where, set()

    def fail(self, key: str, problem: str) -> ScenarioError:
        return ScenarioError(f"{self.where}: [{self.name}] {key}: {problem}")

    def get(self, key: str, optional: bool = False) -> Any:
        self.seen.add(key)
        if key not in self.raw:
            if optional:
                return None
            raise self.fail(key, "missing")
        return self.raw[key]

    def number(self, key: str, positive: bool = False, nonneg: bool = False,
               optional: bool = False) -> float | None:
        v = self.get(key, optional)
        if v is None:
            return None
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise self.fail(key, f"expected a number, got {type(v).__name__} {v!r}")
        if not math.isfinite(v):
            raise self.fail(key, f"must be finite, got {v}")
        if positive and v <= 0:
            raise self.fail(key, f"must be positive, got {v}")
        if nonneg and v < 0:
            raise self.fail(key, f"must not be negative, got {v}")
        return float(v)

    def integer(self, key: str, minimum: int) -> int:
        v = self.get(key)
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.fail(key, f"expected an integer, got {type(v).__name__} {v!r}")
        if v < minimum:
            raise self.fail(key, f"must be at least {minimum}, got {v}")
        return v

    def boolean(self, key: str) -> bool:
        v = self.get(key)
        if not isinstance(v, bool):
            raise self.fail(key, f"expected true or false, got {type(v).__name__} {v!r}")
        return v

    def numbers(self, key: str, length: int | None = None, optional: bool = False
                ) -> tuple[float, ...] | None:
        v = self.get(key, optional)
        if v is None:
            return None
        if not isinstance(v, list):
            raise self.fail(key, f"expected a list of numbers, got {type(v).__name__} {v!r}")
        for x in v:
            if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x):
                raise self.fail(key, f"expected finite numbers, got {x!r}")
        if length is not None and len(v) != length:
            raise self.fail(key, f"expected {length} numbers, got {len(v)}")
        return tuple(float(x) for x in v)

    def interval(self, key: str, optional: bool = False) -> Range | None:
        v = self.numbers(key, 2, optional)
        if v is None:
            return None
        if v[0] > v[1]:
            raise self.fail(key, f"min {v[0]} > max {v[1]}")
        return (v[0], v[1])

    def choice(self, key: str, options: tuple[str, ...]) -> str:
        v = self.get(key)
        if v not in options:
            allowed = " or ".join(f'"{o}"' for o in options)
            raise self.fail(key, f"expected {allowed}, got {v!r}")
        return v

    def branch(self, key: str, allow_auto: bool = False) -> Branch | None:
        v = self.get(key)
        if allow_auto and v == "auto":
            return None
        if (not isinstance(v, list) or len(v) != 2
                or any(isinstance(x, bool) or x not in (1, 2) for x in v)):
            allowed = '"auto" or [i, j]' if allow_auto else "[i, j]"
            raise self.fail(key, f"expected {allowed} with i, j in {{1, 2}}, got {v!r}")
        return (int(v[0]), int(v[1]))

    def sub(self, key: str) -> _Table:
        self.seen.add(key)
        if key not in self.raw:
            raise ScenarioError(f"{self.where}: [{self.name}.{key}] missing")
        return _Table(self.raw[key], f"{self.name}.{key}", self.where)

    def done(self) -> None:
        extra = sorted(set(self.raw) - self.seen)
        if extra:
            raise self.fail(extra[0], "unknown key")


def _link(t: _Table) -> Link:
    mass = t.number("mass", nonneg=True)
    com = t.numbers("com", 3)
    rows = t.get("inertia")
    if (not isinstance(rows, list) or len(rows) != 3
            or any(not isinstance(r, list) or len(r) != 3 for r in rows)):
        raise t.fail("inertia", "expected a 3x3 list of lists")
    if any(isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x)
           for r in rows for x in r):
        raise t.fail("inertia", "expected finite numbers")
    inertia = np.array(rows, dtype=float)
    if not np.allclose(inertia, inertia.T, rtol=0, atol=1e-12):
        raise t.fail("inertia", "not symmetric")
    eig = np.linalg.eigvalsh(inertia)
    if eig.min() <= 0:
        raise t.fail("inertia", f"not positive definite (smallest eigenvalue {eig.min():.3g})")
    if 2 * eig.max() > eig.sum() * (1 + 1e-9):
        raise t.fail("inertia", "principal moments violate the triangle inequality")
    t.done()
    return Link(mass, com, tuple(tuple(r) for r in inertia.tolist()))


def from_dict(raw: dict[str, Any], where: str = "environment.toml") -> Scenario:
    """Build and validate a Scenario from the parsed TOML tables."""
    top = _Table(raw, "", where)

    def table(name: str) -> _Table:
        top.seen.add(name)
        if name not in raw:
            raise ScenarioError(f"{where}: [{name}] missing")
        return _Table(raw[name], name, where)

    t = table("head")
    head = Head(t.number("a", positive=True), t.number("b", positive=True), t.number("d"))
    t.done()

    t = table("penetrations")
    cx, cy = t.numbers("cx"), t.numbers("cy")
    if len(cx) != len(cy):
        raise t.fail("cy", f"has {len(cy)} entries but cx has {len(cx)}")
    if not cx:
        raise t.fail("cx", "no penetrations")
    pen = Penetrations(cx, cy, t.boolean("full_head"), t.integer("sectors", 1))
    t.done()

    t = table("robot")
    robot = Robot(
        *(t.number(k, positive=True) for k in ("L1", "L2", "L3", "L4")),
        t.number("payload_mass", nonneg=True),
        *(_link(t.sub(f"link{i}")) for i in (3, 4, 5)),
    )
    t.done()

    t = table("task")
    task = Task(
        t.choice("probe_axis", ("normal", "tangent")), t.number("force", nonneg=True),
        t.number("v_max", positive=True), t.number("a_max", positive=True),
        t.number("dwell", nonneg=True),
        t.number("dt", positive=True),
    )
    t.done()

    t = table("limits")
    limits = Limits(
        t.interval("d2"), t.number("d2_speed", positive=True), t.number("d2_accel", positive=True),
        *(t.interval(f"theta{i}", optional=True) for i in (1, 3, 4, 5)),
        *(t.number(f"tau{i}_max", positive=True, optional=True) for i in (3, 4, 5)),
    )
    t.done()

    t = table("pointwise")
    pointwise = PointwiseSettings(
        t.number("K", positive=True), t.number("k0", positive=True),
        t.number("tolerance", positive=True), t.integer("max_iter", 1), t.branch("branch"),
    )
    t.done()

    t = table("ocp")
    ocp = OcpSettings(
        t.number("smoothness", nonneg=True), t.number("reach_margin", nonneg=True),
        t.branch("branch", allow_auto=True), t.choice("transcription", ("spline", "samples")),
        t.number("knot_spacing", positive=True),
    )
    if ocp.reach_margin >= 1:
        raise t.fail("reach_margin", f"must be below 1, got {ocp.reach_margin}")
    t.done()
    top.done()

    return validate(Scenario(head, pen, robot, task, limits, pointwise, ocp, where))


def validate(s: Scenario) -> Scenario:
    """Checks that span tables: every penetration inside the head (r < a)."""
    r = np.hypot(s.penetrations.cx, s.penetrations.cy)
    outside = np.flatnonzero(r >= s.head.a)
    if outside.size:
        k = int(outside[0])
        raise ScenarioError(
            f"{s.source}: [penetrations] cx/cy: penetration {k} at r = {r[k]:.4g} m is outside "
            f"the head (r >= a = {s.head.a:g} m)"
        )
    return s


def parse_value(text: str) -> Any:
    """A TOML value from a command-line string (numbers, booleans, lists, quoted strings)."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_override(raw: dict[str, Any], assignment: str) -> None:
    """Set a dotted key in the raw tables from 'table.key=value', in place."""
    if "=" not in assignment:
        raise ScenarioError(f"--set {assignment}: expected table.key=value")
    path, text = assignment.split("=", 1)
    keys = path.strip().split(".")
    node = raw
    for k in keys[:-1]:
        if not isinstance(node.get(k), dict):
            raise ScenarioError(f"--set {assignment}: no table [{'.'.join(keys[:-1])}]")
        node = node[k]
    if len(keys) < 2 or keys[-1] not in node:
        raise ScenarioError(f"--set {assignment}: unknown key {path.strip()}")
    node[keys[-1]] = parse_value(text.strip())


def read_raw(path: str | Path) -> dict[str, Any]:
    """The TOML tables of a scenario file, unvalidated."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ScenarioError(f"{path}: no such scenario file") from None
    except IsADirectoryError:
        raise ScenarioError(f"{path}: is a directory, expected a scenario file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None


def load(path: str | Path = "environment.toml", overrides: list[str] | tuple[str, ...] = ()
         ) -> Scenario:
    """Read, override ('table.key=value') and validate a scenario file."""
    raw = read_raw(path)
    for assignment in overrides:
        apply_override(raw, assignment)
    return from_dict(raw, str(path))
