"""Trajectory planner (report section 3): straight moves between the X_i with a trapezoidal speed
profile, alpha in step with the line, a dwell in contact at each penetration (eq. 15-16)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ocp.base.scenario import MAX_NLP_VARIABLES, MAX_SAMPLES, MIN_DWELL_SAMPLES, Scenario, Task
from ocp.task.head import Penetration, contact_force, penetrations

AXIS_CLEARANCE = 0.01  # [m] a move must keep the tip this far from z0, where alpha's meaning flips


class PlanningError(ValueError):
    """A task the planner cannot turn into a trajectory."""


@dataclass(frozen=True)
class Profile:
    """Trapezoidal (or triangular) speed profile over a line of length L [m]."""

    L: float
    t_acc: float   # [s] accelerating (and decelerating) phase
    t_flat: float  # [s] constant-speed phase
    v_peak: float  # [m/s]
    a: float       # [m/s^2]

    @property
    def duration(self) -> float:
        return 2 * self.t_acc + self.t_flat

    def sample(self, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Arc length s, speed and acceleration at local times tau in [0, duration]."""
        tau = np.clip(tau, 0.0, self.duration)
        t1, t2 = self.t_acc, self.t_acc + self.t_flat
        s_acc = 0.5 * self.a * self.t_acc**2
        up, flat = tau < t1, (tau >= t1) & (tau < t2)
        td = tau - t2
        s = np.where(up, 0.5 * self.a * tau**2,
                     np.where(flat, s_acc + self.v_peak * (tau - t1),
                              s_acc + self.v_peak * self.t_flat + self.v_peak * td
                              - 0.5 * self.a * td**2))
        v = np.where(up, self.a * tau, np.where(flat, self.v_peak, self.v_peak - self.a * td))
        acc = np.where(up, self.a, np.where(flat, 0.0, -self.a))
        return np.minimum(s, self.L), np.maximum(v, 0.0), acc


def trapezoid(L: float, v_max: float, a_max: float) -> Profile:
    """Fastest rest-to-rest profile over L within v_max and a_max (triangular if L < v^2/a)."""
    if L <= 0:
        return Profile(0.0, 0.0, 0.0, 0.0, a_max)
    if L >= v_max**2 / a_max:
        t_acc = v_max / a_max
        return Profile(L, t_acc, (L - v_max**2 / a_max) / v_max, v_max, a_max)
    t_acc = np.sqrt(L / a_max)
    return Profile(L, float(t_acc), 0.0, float(a_max * t_acc), a_max)


@dataclass(frozen=True)
class Trajectory:
    """Sampled task trajectory. Arrays over time are (rows, N); X is the physical task."""

    t: np.ndarray          # (N,) [s]
    X: np.ndarray          # (4, N) [m, m, m, rad]
    Xdot: np.ndarray       # (4, N)
    Xddot: np.ndarray      # (4, N)
    F: np.ndarray          # (3, N) force ON the end effector BY the head, F0 [N]
    contact: np.ndarray    # (N,) bool, probe pressed on the head
    penetration: np.ndarray  # (N,) index of the penetration dwelt at or moved towards
    dwells: tuple[tuple[float, float, int], ...]  # (t_on, t_off, penetration index)
    points: tuple[Penetration, ...]

    @property
    def samples(self) -> int:
        return self.t.size

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0]) if self.t.size > 1 else 0.0

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def describe(self, k: int) -> str:
        """'t = ... s, penetration i (in contact | moving)' for sample k."""
        state = "in contact" if self.contact[k] else "moving towards it"
        return f"t = {self.t[k]:.3f} s, penetration {int(self.penetration[k])} ({state})"


def _check_line(a: np.ndarray, b: np.ndarray, k: int, scenario: Scenario) -> None:
    d = b[:2] - a[:2]
    n2 = float(d @ d)
    s = 0.0 if n2 == 0 else float(np.clip(-(a[:2] @ d) / n2, 0.0, 1.0))
    closest = np.linalg.norm(a[:2] + s * d)
    if closest < AXIS_CLEARANCE:
        keys = ("penetrations.cx", "penetrations.cy", "penetrations.full_head",
                "penetrations.sectors")
        raise PlanningError(
            f"{scenario.source}: [penetrations] cx, cy: the move from penetration {k} to "
            f"{k + 1} passes {closest:.3g} m from the head's axis (closer than "
            f"{AXIS_CLEARANCE} m), where alpha is undefined; move a penetration off that line"
            f"{scenario.origin(*keys)}")


Phase = tuple[float, str, int, Profile | None]  # (start time, "dwell" or "move", index, profile)


def schedule(scenario: Scenario, pens: list[Penetration] | None = None
             ) -> tuple[list[Phase], float]:
    """The phases (dwell at k, move k -> k+1) and the total duration [s], before sampling;
    PlanningError if the sampled trajectory or its NLP would not fit (check_sizes)."""
    task: Task = scenario.task
    pens = pens if pens is not None else penetrations(scenario)
    phases: list[Phase] = []
    t = 0.0
    for k, pen in enumerate(pens):
        phases.append((t, "dwell", k, None))
        t += task.dwell
        if k + 1 < len(pens):
            _check_line(pen.C, pens[k + 1].C, k, scenario)
            prof = trapezoid(float(np.linalg.norm(pens[k + 1].C - pen.C)), task.v_max, task.a_max)
            phases.append((t, "move", k, prof))
            t += prof.duration
    check_sizes(scenario, t)
    return phases, t


def sample_count(duration: float, dt: float) -> int:
    """Samples of a trajectory of ``duration`` at ``dt``: t = 0, dt, ... up to the end."""
    return int(np.floor(duration / dt + 1e-9)) + 1


def nlp_variables(samples: int, scenario: Scenario) -> int:
    """Decision variables of the OCP's NLP: one per sample, or the spline's coefficients (a
    knot every knot_spacing, at least one per sample, and 3 more for the cubic's ends)."""
    if scenario.ocp.transcription == "samples":
        return samples
    stride = max(1, round(scenario.ocp.knot_spacing / scenario.task.dt))
    return max(-(-(samples - 1) // stride), 1) + 3


def check_sizes(scenario: Scenario, duration: float) -> None:
    """PlanningError unless dt is below the duration, the trajectory has at most MAX_SAMPLES
    samples and the OCP's NLP at most MAX_NLP_VARIABLES variables."""
    dt = scenario.task.dt
    if not dt < duration:
        raise PlanningError(f"{scenario.source}: [task] dt: {dt:g} s is not below the duration "
                            f"of the inspection ({duration:.4g} s){scenario.origin('task.dt')}")
    n = sample_count(duration, dt)
    if n > MAX_SAMPLES:
        raise PlanningError(
            f"{scenario.source}: [task] dt: {duration:.6g} s of inspection at dt = {dt:g} s is "
            f"{n} samples, above the {MAX_SAMPLES} a run is sized for (about 8 GB); raise "
            f"task.dt above {duration / (MAX_SAMPLES - 1):.4g} s or inspect fewer penetrations"
            f"{scenario.origin('task.dt', 'task.dwell', 'task.v_max', 'task.a_max')}")
    m = nlp_variables(n, scenario)
    if m > MAX_NLP_VARIABLES:
        raise PlanningError(
            f"{scenario.source}: [ocp] knot_spacing: the OCP would have {m} variables over "
            f"{duration:.6g} s, above the {MAX_NLP_VARIABLES} a run is sized for; raise "
            f"ocp.knot_spacing or task.dt"
            f"{scenario.origin('ocp.knot_spacing', 'ocp.transcription', 'task.dt')}")


def check_dwells(traj: Trajectory, scenario: Scenario) -> None:
    """PlanningError naming the first penetration that is not in contact for its whole dwell,
    within one sample at either end, and on at least MIN_DWELL_SAMPLES - 1 samples (a dwell of
    MIN_DWELL_SAMPLES dt may lose one to rounding at its ends): a sampling too coarse skips or
    shortens dwells."""
    dt = traj.dt
    slack = dt * (1 + 1e-6)
    for on, off, k in traj.dwells:
        ks = np.flatnonzero(traj.contact & (traj.penetration == k))
        whole = (ks.size >= MIN_DWELL_SAMPLES - 1 and ks[-1] - ks[0] + 1 == ks.size
                 and traj.t[ks[0]] <= on + slack
                 and traj.t[ks[-1]] >= min(off, traj.duration) - slack)
        if not whole:
            held = ks.size * dt
            raise PlanningError(
                f"{scenario.source}: [task] dt: penetration {k} is in contact for {ks.size} "
                f"samples ({held:.3g} s) of its {off - on:g} s dwell from t = {on:.3f} s; lower "
                f"task.dt"
                f"{scenario.origin('task.dt', 'task.dwell')}")


def plan(scenario: Scenario, pens: list[Penetration] | None = None) -> Trajectory:
    """The whole inspection: dwell at X_0, move to X_1, dwell, ... , dwell at the last X_i;
    PlanningError if it is too large to solve or a penetration is not inspected in full."""
    task: Task = scenario.task
    pens = pens if pens is not None else penetrations(scenario)
    phases, total = schedule(scenario, pens)
    n = sample_count(total, task.dt)
    times = np.arange(n) * task.dt
    X, Xd, Xdd = np.zeros((4, n)), np.zeros((4, n)), np.zeros((4, n))
    F = np.zeros((3, n))
    contact = np.zeros(n, bool)
    index = np.zeros(n, int)
    dwells = []
    starts = np.array([ph[0] for ph in phases])
    which = np.searchsorted(starts, times, side="right") - 1
    for m, (t0, kind, k, prof) in enumerate(phases):
        sel = which == m
        if kind == "dwell":
            X[:, sel] = pens[k].X[:, None]
            F[:, sel] = contact_force(task.force, pens[k].axis)[:, None]
            contact[sel] = task.force > 0
            index[sel] = k
            dwells.append((t0, t0 + task.dwell, k))
            continue
        a, b = pens[k].X, pens[k + 1].X
        s, v, acc = prof.sample(times[sel] - t0)
        frac = s / prof.L
        # Position along the line and alpha in step with it: X = a + (b - a) s / L.
        X[:, sel] = a[:, None] + (b - a)[:, None] * frac
        Xd[:, sel] = (b - a)[:, None] * (v / prof.L)
        Xdd[:, sel] = (b - a)[:, None] * (acc / prof.L)
        index[sel] = k + 1
    traj = Trajectory(times, X, Xd, Xdd, F, contact, index, tuple(dwells), tuple(pens))
    check_dwells(traj, scenario)
    return traj
