"""The inspection scenario: environment.toml parsed once into a validated, immutable object.

``SCHEMA`` is the one home of what a scenario may hold: every key with its table, kind, valid
range, unit, default and meaning. The ranges are physically plausible and sized so that a run
fits a 2-core, 24 GB machine; the sizes that follow from several keys together (samples, NLP
variables) are bounded by the planner with the limits below. Every problem with the file raises
``ScenarioError`` with one line naming the table, the key, the value and what is allowed, and
saying when the value came from --set; the command line prints it and exits with status 2.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np


class ScenarioError(ValueError):
    """A scenario file that cannot be used, with a one-line reason."""


Range = tuple[float, float]
Branch = tuple[int, int]
BRANCHES: tuple[Branch, ...] = ((1, 1), (1, 2), (2, 1), (2, 2))

# --- sizes a run is allowed to reach --------------------------------------------------------

#: Samples of one trajectory. A solve measured 2.9 GB peak at 93.7k samples (dt = 1 ms), about
#: 30 kB per sample, so 250k samples stay near 8 GB: a solve fits 24 GB, two sweep workers too.
MAX_SAMPLES = 250_000
#: Decision variables of the OCP's NLP (spline coefficients, or samples with "samples").
MAX_NLP_VARIABLES = 250_000
#: ocp.solver's choices (ocp.methods.optimal.solvers).
SOLVERS = ("auto", "interior", "ipopt")
#: Penetrations of one inspection (the sector, or every sector with full_head); the planner
#: and the sector deduplication grow with them.
MAX_PENETRATIONS = 500
#: Samples a dwell must hold at least (dwell >= 3 dt), so every penetration is inspected.
MIN_DWELL_SAMPLES = 3
#: Shortest d2 stroke [m]: a shorter one is no linear axis, and a zero one leaves no redundancy.
MIN_STROKE = 0.01
#: Largest file read as a scenario [bytes]; the default is 4 kB, so this is no scenario.
MAX_FILE_BYTES = 1 << 20


# --- the schema ----------------------------------------------------------------------------


class _Required:
    def __repr__(self) -> str:
        return "required"


#: Default of a key that the file must give.
REQUIRED: Any = _Required()
#: [rad] a joint range's bound: two turns each way, 4 pi, as printed (12.5664, just above 4 pi),
#: so that the bound the key table shows is accepted.
TWO_TURNS = 12.5664


@dataclass(frozen=True)
class Key:
    """One scenario key: its table, kind, valid range [lo, hi], unit, default and meaning.

    kind: number, integer, boolean, choice, numbers (a list), interval ([min, max]), vector (3),
    matrix (3 x 3), branch ([i, j]) or branch_or_auto. default: REQUIRED (the file must give
    it), None (optional, absent means not set) or the value in TOML form.
    """

    table: str
    name: str
    kind: str
    lo: float | None = None
    hi: float | None = None
    unit: str = ""
    default: Any = REQUIRED
    doc: str = ""
    options: tuple[str, ...] = ()
    length: tuple[int, int] | None = None  # (min, max) entries of a "numbers" list

    @property
    def path(self) -> str:
        """'table.key' as --set spells it."""
        return f"{self.table}.{self.name}"

    def span(self) -> str:
        """The numeric range as printed: '[0.1, 10] m'."""
        return f"[{_fmt(self.lo)}, {_fmt(self.hi)}] {self.unit}".rstrip()

    def allowed(self) -> str:
        """The valid values in words, for messages and the documentation."""
        if self.kind in ("number", "integer"):
            return self.span()
        if self.kind == "numbers":
            lo, hi = self.length or (0, 0)
            return f"{lo} to {hi} numbers, each in {self.span()}"
        if self.kind == "interval":
            return f"[min, max], min <= max, each in {self.span()}"
        if self.kind in ("vector", "matrix"):
            return f"{'3' if self.kind == 'vector' else '3 x 3'} numbers, each in {self.span()}"
        if self.kind == "boolean":
            return "true or false"
        if self.kind == "choice":
            return " or ".join(f'"{o}"' for o in self.options)
        if self.kind == "branch":
            return "[i, j], i, j in {1, 2}"
        return '"auto" or [i, j], i, j in {1, 2}'


def _fmt(x: float) -> str:
    """A range bound as written in the file: 0.001, 1e-9, 1e6, 12.5664."""
    text = f"{x:.6g}"
    if "e" in text:
        mantissa, exponent = text.split("e")
        text = f"{mantissa}e{int(exponent)}"
    return text


def _link_keys(i: int) -> tuple[Key, ...]:
    t = f"robot.link{i}"
    return (
        Key(t, "mass", "number", 0.0, 50.0, "kg", doc=f"mass of link {i}"),
        Key(t, "com", "vector", -2.0, 2.0, "m", doc=f"centre of mass of link {i} in F{i}"),
        Key(t, "inertia", "matrix", -100.0, 100.0, "kg m^2",
            doc=f"inertia of link {i} at its CoM in F{i}: symmetric, positive definite"),
    )


SCHEMA: tuple[Key, ...] = (
    Key("head", "a", "number", 0.1, 10.0, "m", doc="horizontal semi-axis of the cap"),
    Key("head", "b", "number", 0.1, 10.0, "m", doc="vertical semi-axis of the cap"),
    Key("head", "d", "number", -10.0, 10.0, "m", doc="height of the ellipse centre above F0"),
    Key("penetrations", "cx", "numbers", -10.0, 10.0, "m", length=(1, MAX_PENETRATIONS),
        doc="x of the penetration centres in visiting order, inside the head (r < a)"),
    Key("penetrations", "cy", "numbers", -10.0, 10.0, "m", length=(1, MAX_PENETRATIONS),
        doc="y of the penetration centres, as many as cx"),
    Key("penetrations", "full_head", "boolean",
        doc="repeat the sector `sectors` times about z0"),
    Key("penetrations", "sectors", "integer", 1, 36,
        doc=f"copies of the sector in the whole head; with full_head at most "
            f"{MAX_PENETRATIONS} penetrations in all"),
    Key("robot", "L1", "number", 0.01, 5.0, "m", doc="column height, F0 to joint 3"),
    Key("robot", "L2", "number", 0.01, 5.0, "m", doc="IGUS link 3"),
    Key("robot", "L3", "number", 0.01, 5.0, "m", doc="IGUS link 4"),
    Key("robot", "L4", "number", 0.01, 5.0, "m", doc="IGUS link 5 to the probe tip"),
    Key("robot", "payload_mass", "number", 0.0, 50.0, "kg", doc="probe as a point mass at the tip"),
    *_link_keys(3), *_link_keys(4), *_link_keys(5),
    Key("task", "probe_axis", "choice", options=("normal", "tangent"),
        doc='"normal": outward surface normal; "tangent": eq. 14 as printed'),
    Key("task", "force", "number", 0.1, 1000.0, "N",
        doc="contact force pressing the probe on the head"),
    Key("task", "v_max", "number", 1e-3, 10.0, "m/s", doc="end-effector speed limit"),
    Key("task", "a_max", "number", 1e-3, 100.0, "m/s^2", doc="end-effector acceleration limit"),
    Key("task", "dwell", "number", 1e-3, 600.0, "s",
        doc=f"stop in contact at each penetration; at least {MIN_DWELL_SAMPLES} dt"),
    Key("task", "dt", "number", 1e-4, 10.0, "s",
        doc=f"sampling period; at most dwell / {MIN_DWELL_SAMPLES}, and at most "
            f"{MAX_SAMPLES} samples over the inspection"),
    Key("limits", "d2", "interval", -10.0, 10.0, "m",
        doc=f"linear-axis stroke, at least {MIN_STROKE} m long"),
    Key("limits", "d2_speed", "number", 1e-4, 100.0, "m/s", doc="linear-axis speed limit"),
    Key("limits", "d2_accel", "number", 1e-4, 1e6, "m/s^2", doc="linear-axis acceleration limit"),
    *(Key("limits", f"theta{i}", "interval", -TWO_TURNS, TWO_TURNS, "rad", default=None,
          doc=f"range of joint {i} (optional; none: unlimited)") for i in (1, 3, 4, 5)),
    *(Key("limits", f"tau{i}_max", "number", 1e-3, 1e4, "N m", default=None,
          doc=f"torque rating of joint {i} (optional; where given, |tau{i}| stays below it)")
      for i in (3, 4, 5)),
    Key("limits", "head_clearance", "number", 0.0, 1.0, "m", default=None,
        doc="least distance of joints 3-5 from the head's inner surface (optional; where "
            "given, every sample keeps it; always reported)"),
    Key("pointwise", "K", "number", 1e-6, 1e3, default=1.0,
        doc="task-error gain of eq. 26 (0 < K < 2 contracts; larger diverges)"),
    Key("pointwise", "k0", "number", 1e-9, 1.0, default=0.001, doc="gradient gain per step"),
    Key("pointwise", "tolerance", "number", 1e-14, 1e-2, "m, rad", default=1e-9,
        doc="stopping rule |dQ| < tolerance"),
    Key("pointwise", "max_iter", "integer", 1, 10_000, default=2000,
        doc="iterations per sample before giving up (about 0.3 us each, so at most 0.3 us x "
            "max_iter x samples for the method)"),
    Key("pointwise", "branch", "branch", default=[1, 1], doc="IGM branch of the start sample"),
    Key("ocp", "smoothness", "number", 0.0, 1e6, "(N m)^2 s^4 / m^2", default=1.0,
        doc="weight of the integral of d2ddot^2"),
    Key("ocp", "reach_margin", "number", 0.0, 0.5, default=0.02,
        doc="keep |c4| <= 1 - reach_margin everywhere"),
    Key("ocp", "branch", "branch_or_auto", default="auto",
        doc='"auto": every branch, keep the best feasible'),
    Key("ocp", "transcription", "choice", options=("spline", "samples"), default="spline",
        doc='"spline": d2 a cubic B-spline; "samples": one d2 per sample'),
    Key("ocp", "objective", "choice", options=("integral", "peak"), default="integral",
        doc='"integral": of tau3^2 + tau4^2 + tau5^2; "peak": the largest |tau_i| / tau_i_max'),
    Key("ocp", "solver", "choice", options=SOLVERS, default="auto",
        doc='"interior": the banded interior point (spline transcription, integral objective); '
            '"ipopt": IPOPT, the reference; "auto": interior where it applies, else IPOPT'),
    Key("ocp", "knot_spacing", "number", 1e-3, 10.0, "s", default=0.1,
        doc=f"time between spline knots, rounded to a whole number of samples (below dt: a "
            f"knot per sample; summary.json gives knot_stride_samples); at most "
            f"{MAX_NLP_VARIABLES} NLP variables"),
)

KEYS: dict[str, Key] = {k.path: k for k in SCHEMA}
TABLES: tuple[str, ...] = tuple(dict.fromkeys(k.table for k in SCHEMA))
#: Tables a scenario may leave out: every key in them has a default.
OPTIONAL_TABLES = ("pointwise", "ocp")


def key_table() -> str:
    """Every key with its valid range, unit, default and meaning as a Markdown table, and the
    limits on what several keys make together."""
    rows = ["| key | valid values | default | meaning |", "|---|---|---|---|"]
    for k in SCHEMA:
        default = ("required" if k.default is REQUIRED else "not set" if k.default is None
                   else _fmt(k.default) if isinstance(k.default, float)
                   else json.dumps(k.default))
        cells = (f"`{k.path}`", k.allowed(), default, k.doc)
        rows.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    rows += ["", f"Checked together: every penetration inside the head (r < a); cx and cy of "
             f"equal length; with full_head at most {MAX_PENETRATIONS} penetrations; "
             f"task.dwell >= {MIN_DWELL_SAMPLES} task.dt; a stroke of at least {MIN_STROKE} m; "
             f"with task.probe_axis = \"normal\", limits.head_clearance at most robot.L4 - "
             f"{CLEARANCE_BELOW_L4:g} m. "
             f"After planning: task.dt below the duration, at most {MAX_SAMPLES} samples, at "
             f"most {MAX_NLP_VARIABLES} OCP variables, and every penetration in contact for "
             f"its whole dwell. The tables [pointwise] and [ocp] may be left out; every other "
             f"table is required, and an unknown table or key is refused."]
    return "\n".join(rows) + "\n"


# --- the scenario --------------------------------------------------------------------------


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
        """Link 5 with the payload as a point mass at O5: mass, CoM and inertia at the new CoM
        (both massless: link 5's own CoM, which then weighs nothing either way)."""
        m, M = self.link5.mass, self.payload_mass
        c = np.array(self.link5.com)
        total = m + M
        com = m * c / total if total > 0 else c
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
    head_clearance: float | None = None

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
    objective: str = "integral"    # "integral" or "peak"
    solver: str = "auto"           # "auto", "interior" or "ipopt"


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
    #: ('table.key', where the value came from, e.g. '--set task.dt=3') for overridden keys.
    origins: tuple[tuple[str, str], ...] = field(default=(), compare=False)

    def with_changes(self, **tables: Any) -> Scenario:
        """A copy with whole tables replaced, every value checked again as the file's are
        (from_dict of to_raw): ScenarioError names the first that is not valid, a changed
        key as coming from Scenario.with_changes."""
        new = replace(self, **tables)
        before, after = _values(self), _values(new)
        origins = {p: o for p, o in self.origins if before.get(p) == after.get(p)}
        origins.update({p: "Scenario.with_changes" for p in before.keys() | after.keys()
                        if before.get(p) != after.get(p)})
        return from_dict(to_raw(new), self.source, origins)

    def origin(self, *paths: str) -> str:
        """' (from --set task.dt=3)' for those of the keys that were overridden, else ''."""
        return _origin(dict(self.origins), paths)

    def digest(self) -> str:
        """SHA-256 of every value (defaults included, not where they came from): equal digests,
        equal problems."""
        data = dataclasses.asdict(self)
        del data["source"], data["origins"]
        return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()


def _origin(origins: Mapping[str, str], paths: Sequence[str]) -> str:
    found = [o if len(o) <= 80 else o[:77] + "..." for p in paths if (o := origins.get(p))]
    return f" (from {', '.join(found)})" if found else ""


# --- reading -------------------------------------------------------------------------------


def _show(v: Any) -> str:
    """A value as quoted in a message: its repr, shortened so the message stays readable."""
    text = repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


class _Table:
    """A TOML table being read: every key taken is checked, leftovers are reported."""

    def __init__(self, raw: Any, name: str, where: str, origins: Mapping[str, str]):
        if not isinstance(raw, dict):
            raise ScenarioError(f"{where}: [{name}] must be a table, got {type(raw).__name__} "
                                f"{_show(raw)}{_origin(origins, (name,))}")
        self.raw, self.name, self.where, self.origins = raw, name, where, origins
        self.seen: set[str] = set()

    def fail(self, key: str, problem: str, *others: str) -> ScenarioError:
        """'file: [table] key: problem (from --set ...)', naming others' origins too."""
        paths = (f"{self.name}.{key}", *others)
        return ScenarioError(f"{self.where}: [{self.name}] {key}: {problem}"
                             f"{_origin(self.origins, paths)}")

    def table(self, name: str, optional: bool = False) -> _Table:
        """The sub-table ``name``; an empty one if it is optional and absent."""
        self.seen.add(name)
        full = f"{self.name}.{name}" if self.name else name
        if name not in self.raw:
            if not optional:
                raise ScenarioError(f"{self.where}: [{full}] missing")
            return _Table({}, full, self.where, self.origins)
        return _Table(self.raw[name], full, self.where, self.origins)

    def values(self) -> dict[str, Any]:
        """Every schema key of this table, read and checked, by name."""
        return {k.name: self.read(k) for k in SCHEMA if k.table == self.name}

    def read(self, key: Key) -> Any:
        """One key's checked value: its default when absent, if it has one."""
        self.seen.add(key.name)
        if key.name not in self.raw:
            if key.default is REQUIRED:
                raise self.fail(key.name, "missing")
            if key.default is None:
                return None
            v = key.default
        else:
            v = self.raw[key.name]
        return getattr(self, f"_{key.kind}")(key, v)

    def _scalar(self, key: Key, v: Any, entry: str = "") -> float:
        if not _is_number(v):
            raise self.fail(key.name, f"{entry}expected a number, got {type(v).__name__} "
                                      f"{_show(v)}")
        if isinstance(v, float) and not math.isfinite(v):
            raise self.fail(key.name, f"{entry}must be finite, got {v}")
        # Compared before any conversion: an integer too large for a float is refused here.
        if not key.lo <= v <= key.hi:
            raise self.fail(key.name, f"{entry}{_show(v)} is outside the allowed range "
                                      f"{key.span()}")
        return float(v)

    def _number(self, key: Key, v: Any) -> float:
        return self._scalar(key, v)

    def _integer(self, key: Key, v: Any) -> int:
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.fail(key.name, f"expected an integer, got {type(v).__name__} {_show(v)}")
        if not key.lo <= v <= key.hi:
            raise self.fail(key.name, f"{v} is outside the allowed range {key.span()}")
        return v

    def _boolean(self, key: Key, v: Any) -> bool:
        if not isinstance(v, bool):
            raise self.fail(key.name, f"expected true or false, got {type(v).__name__} "
                                      f"{_show(v)}")
        return v

    def _choice(self, key: Key, v: Any) -> str:
        if not isinstance(v, str) or v not in key.options:
            raise self.fail(key.name, f"expected {key.allowed()}, got {_show(v)}")
        return v

    def _list(self, key: Key, v: Any, length: tuple[int, int]) -> tuple[float, ...]:
        if not isinstance(v, list):
            raise self.fail(key.name, f"expected a list of numbers, got {type(v).__name__} "
                                      f"{_show(v)}")
        lo, hi = length
        if not lo <= len(v) <= hi:
            want = f"{lo}" if lo == hi else f"{lo} to {hi}"
            raise self.fail(key.name, f"expected {want} numbers, got {len(v)}")
        return tuple(self._scalar(key, x, f"entry {i}: ") for i, x in enumerate(v))

    def _numbers(self, key: Key, v: Any) -> tuple[float, ...]:
        return self._list(key, v, key.length or (1, MAX_PENETRATIONS))

    def _vector(self, key: Key, v: Any) -> tuple[float, ...]:
        return self._list(key, v, (3, 3))

    def _interval(self, key: Key, v: Any) -> Range:
        lo, hi = self._list(key, v, (2, 2))
        if lo > hi:
            raise self.fail(key.name, f"min {lo} > max {hi}")
        return (lo, hi)

    def _matrix(self, key: Key, v: Any) -> tuple[tuple[float, ...], ...]:
        if not isinstance(v, list) or len(v) != 3 or any(
                not isinstance(r, list) or len(r) != 3 for r in v):
            raise self.fail(key.name, f"expected a 3x3 list of lists, got {_show(v)}")
        return tuple(self._list(key, r, (3, 3)) for r in v)

    def _branch(self, key: Key, v: Any) -> Branch | None:
        if key.kind == "branch_or_auto" and v == "auto":
            return None
        if not isinstance(v, list) or len(v) != 2 or any(
                isinstance(x, bool) or not isinstance(x, int) or x not in (1, 2) for x in v):
            raise self.fail(key.name, f"expected {key.allowed()}, got {_show(v)}")
        return (int(v[0]), int(v[1]))

    _branch_or_auto = _branch

    def done(self) -> None:
        """Refuse a key the schema does not know."""
        extra = sorted(set(self.raw) - self.seen)
        if extra and not self.name:
            raise ScenarioError(f"{self.where}: {extra[0]}: unknown table")
        if extra:
            raise self.fail(extra[0], "unknown key")


def _link(t: _Table) -> Link:
    v = t.values()
    inertia = np.array(v["inertia"], dtype=float)
    if not np.allclose(inertia, inertia.T, rtol=0, atol=1e-12):
        raise t.fail("inertia", "not symmetric")
    eig = np.linalg.eigvalsh(inertia)
    if eig.min() <= 0:
        raise t.fail("inertia", f"not positive definite (smallest eigenvalue {eig.min():.3g})")
    if 2 * eig.max() > eig.sum() * (1 + 1e-9):
        raise t.fail("inertia", "principal moments violate the triangle inequality")
    t.done()
    return Link(v["mass"], v["com"], tuple(tuple(r) for r in inertia.tolist()))


def _toml(v: Any) -> Any:
    """A value as the file writes it: tuples (and NumPy arrays) as lists, NumPy scalars as
    Python's."""
    if isinstance(v, np.ndarray):
        v = v.tolist()
    if isinstance(v, tuple | list):
        return [_toml(x) for x in v]
    return v.item() if isinstance(v, np.generic) else v


def _values(s: Scenario) -> dict[str, Any]:
    """Every key of the schema that has a value, by its path, as the file writes it (an
    optional one not set is left out)."""
    out: dict[str, Any] = {}
    for key in SCHEMA:
        obj: Any = s
        for part in key.table.split("."):
            obj = getattr(obj, part)
        v = getattr(obj, key.name)
        if v is None and key.kind == "branch_or_auto":
            v = "auto"
        if v is not None:
            out[key.path] = _toml(v)
    return out


def to_raw(s: Scenario) -> dict[str, Any]:
    """The scenario's tables as from_dict reads them."""
    raw: dict[str, Any] = {}
    for path, v in _values(s).items():
        *tables, name = path.split(".")
        table = raw
        for part in tables:
            table = table.setdefault(part, {})
        table[name] = v
    return raw


def from_dict(raw: dict[str, Any], where: str = "environment.toml",
              origins: Mapping[str, str] | None = None) -> Scenario:
    """Build and validate a Scenario from the parsed TOML tables; ``origins`` maps 'table.key'
    to where an overridden value came from ('--set task.dt=3'), for the messages."""
    origins = dict(origins or {})
    top = _Table(raw, "", where, origins)

    t = top.table("head")
    head = Head(**t.values())
    t.done()

    t = top.table("penetrations")
    v = t.values()
    if len(v["cx"]) != len(v["cy"]):
        raise t.fail("cy", f"has {len(v['cy'])} entries but cx has {len(v['cx'])}",
                     "penetrations.cx")
    if v["full_head"] and len(v["cx"]) * v["sectors"] > MAX_PENETRATIONS:
        raise t.fail("sectors", f"{v['sectors']} sectors of {len(v['cx'])} penetrations are "
                                f"{len(v['cx']) * v['sectors']}, above the {MAX_PENETRATIONS} "
                                f"a run is sized for", "penetrations.cx",
                     "penetrations.full_head")
    pen = Penetrations(**v)
    t.done()

    t = top.table("robot")
    v = t.values()
    robot = Robot(**v, **{f"link{i}": _link(t.table(f"link{i}")) for i in (3, 4, 5)})
    t.done()

    t = top.table("task")
    task = Task(**t.values())
    if task.dwell < MIN_DWELL_SAMPLES * task.dt * (1 - 1e-9):
        raise t.fail("dt", f"{task.dt:g} s cannot hold the dwell of {task.dwell:g} s for "
                           f"{MIN_DWELL_SAMPLES} samples: needs task.dwell >= "
                           f"{MIN_DWELL_SAMPLES} dt, i.e. task.dt <= "
                           f"{task.dwell / MIN_DWELL_SAMPLES:.4g} s", "task.dwell")
    t.done()

    t = top.table("limits")
    limits = Limits(**t.values())
    if limits.d2[1] - limits.d2[0] < MIN_STROKE * (1 - 1e-12):  # [0.4, 0.41] is 0.01 m long
        raise t.fail("d2", f"stroke {list(limits.d2)} is shorter than {MIN_STROKE} m")
    t.done()

    t = top.table("pointwise", optional=True)
    pointwise = PointwiseSettings(**t.values())
    t.done()

    t = top.table("ocp", optional=True)
    ocp = OcpSettings(**t.values())
    t.done()
    top.done()

    return validate(Scenario(head, pen, robot, task, limits, pointwise, ocp, where,
                             tuple(origins.items())))


#: [m] how far below robot.L4 limits.head_clearance must stay with the probe along the normal.
CLEARANCE_BELOW_L4 = 1e-6


def validate(s: Scenario) -> Scenario:
    """Checks that span keys: every penetration inside the head (r < a); the interior solver
    only on the banded NLP; with the probe along the normal, a head clearance below L4 (in
    contact the wrist centre, joint 5, is L4 from the surface whatever d2 is: a limit of L4
    left its row at 0 give or take rounding, the valid set split into hundreds of slivers)."""
    h = s.limits.head_clearance
    if (s.task.probe_axis == "normal" and h is not None
            and h > s.robot.L4 - CLEARANCE_BELOW_L4):
        raise ScenarioError(
            f"{s.source}: [limits] head_clearance: {h:g} m is not below robot.L4 = "
            f"{s.robot.L4:g} m: in contact the wrist centre (joint 5) is L4 from the surface "
            f"whatever d2 is; give at most L4 - {CLEARANCE_BELOW_L4:g} m"
            f"{s.origin('limits.head_clearance', 'robot.L4', 'task.probe_axis')}")
    if s.ocp.solver == "interior" and (s.ocp.transcription, s.ocp.objective) != ("spline",
                                                                                "integral"):
        raise ScenarioError(
            f"{s.source}: [ocp] solver: \"interior\" needs transcription = \"spline\" and "
            f"objective = \"integral\" (the banded NLP); use \"ipopt\" or \"auto\""
            f"{s.origin('ocp.solver', 'ocp.transcription', 'ocp.objective')}")
    r = np.hypot(s.penetrations.cx, s.penetrations.cy)
    outside = np.flatnonzero(r >= s.head.a)
    if outside.size:
        k = int(outside[0])
        raise ScenarioError(
            f"{s.source}: [penetrations] cx/cy: penetration {k} at r = {r[k]:.4g} m is outside "
            f"the head (r >= a = {s.head.a:g} m)"
            f"{s.origin('penetrations.cx', 'penetrations.cy', 'head.a')}"
        )
    return s


def parse_value(text: str) -> Any:
    """A TOML value from a command-line string (numbers, booleans, lists, quoted strings)."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except (tomllib.TOMLDecodeError, RecursionError):
        return text


def override_parts(assignment: str) -> tuple[str, str] | None:
    """(key, value text) of 'table.key=value', each stripped; None without '=' or a key."""
    if "=" not in assignment:
        return None
    key, text = (s.strip() for s in assignment.split("=", 1))
    return (key, text) if key else None


def check_once(assignments: Sequence[str], flag: str = "--set") -> None:
    """ScenarioError where the user sets a key twice: the last would win without a word (the
    toolkit's own cases, such as the bench's, set a key over the user's on purpose)."""
    seen: dict[str, str] = {}
    for a in assignments:
        parts = override_parts(a)
        if parts is None:
            continue  # apply_override says what is wrong with it
        key = parts[0]
        if key in seen:
            raise ScenarioError(f"{flag} {key}: given twice ({seen[key]}, {a}); give it once")
        seen[key] = a


def apply_override(raw: dict[str, Any], assignment: str, flag: str = "--set") -> str:
    """Set a dotted key in the raw tables from 'table.key=value', in place; returns the key.

    Any key the schema knows can be set, also one the file leaves out (an optional key, or a
    whole optional table)."""
    parts = override_parts(assignment)
    if parts is None:
        raise ScenarioError(f"{flag} {assignment}: " + (
            "no key before '=' (expected table.key=value)" if "=" in assignment
            else "expected table.key=value"))
    path, text = parts
    if path not in KEYS:
        raise ScenarioError(f"{flag} {assignment}: unknown key {path}")
    *tables, key = path.split(".")
    node = raw
    for k in tables:
        node = node.setdefault(k, {})
        if not isinstance(node, dict):
            raise ScenarioError(f"{flag} {assignment}: no table [{'.'.join(tables)}]")
    node[key] = parse_value(text)
    return path


def read_raw(path: str | Path) -> dict[str, Any]:
    """The TOML tables of a scenario file, unvalidated."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            data = fh.read(MAX_FILE_BYTES + 1)
    except FileNotFoundError:
        raise ScenarioError(f"{path}: no such scenario file") from None
    except IsADirectoryError:
        raise ScenarioError(f"{path}: is a directory, expected a scenario file") from None
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if len(data) > MAX_FILE_BYTES:
        raise ScenarioError(f"{path}: larger than {MAX_FILE_BYTES} bytes, not a scenario file")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{path}: not UTF-8 text (byte {exc.start} is "
                            f"0x{data[exc.start]:02x})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    except RecursionError:
        raise ScenarioError(f"{path}: not valid TOML: nested too deeply") from None


def load(path: str | Path = "environment.toml", overrides: Sequence[str] = ()) -> Scenario:
    """Read, override ('table.key=value') and validate a scenario file."""
    if isinstance(overrides, str):  # iterated, it would be one override per character
        raise TypeError(f"overrides: a sequence of 'table.key=value' strings, got the string "
                        f"{overrides!r}; pass [{overrides!r}]")
    if not isinstance(path, str | Path):
        raise TypeError(f"path: a scenario file's path, got {type(path).__name__} (a dict of "
                        f"tables: from_dict)")
    raw = read_raw(path)
    origins = {}
    for assignment in overrides:
        origins[apply_override(raw, assignment)] = f"--set {assignment.strip()}"
    return from_dict(raw, str(path), origins)
