"""The d2 problem, stated once: named objective terms and named constraint groups.

    minimise over d2(t):  ∫ (tau3² + tau4² + tau5²) dt  +  rho ∫ d2ddot² dt      terms
    subject to            Q(t) = IGM(X(t), d2(t), branch)       the task, exactly (eq. 11)
                          d2_min <= d2(t) <= d2_max              stroke
                          |d2dot| <= d2_speed, |d2ddot| <= d2_accel           rates
                          r_g(d2(t); X(t), F(t)) <= 0            per-sample groups g

tau are the static holding torques with the contact force (eq. 23). The per-sample groups are
rows of the generated ``path_residuals`` (symbolic/constraints.py): reach (|c4| <= 1 - margin),
the theta1 range, the IGUS joint ranges and torque ratings, and the head clearance of joints
3-5 (symbolic/clearance.py). A group whose bounds are all absent cannot bind and is left out.
Every method's answer is judged by ``check`` on this statement; the DP guess searches its valid
set; each transcription (ocp.methods.optimal) turns it into an NLP. A new per-sample limit is a
row in symbolic/constraints.py and a group here.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields, replace

import numpy as np

from ocp.base.scenario import BRANCHES, Branch, Limits, Range, Scenario
from ocp.model import cgrid, clib
from ocp.model.functions import evaluate
from ocp.model.poses import branch_signs, poses, torques
from ocp.task.planner import Trajectory
from symbolic.generated import BOUND_NAMES, RESIDUAL_GROUPS

#: Slack when judging a solution: stroke and residual rows absolute [their unit], rates relative.
CHECK_TOL = 1e-9
#: A theta1 range at least 2 pi wide cannot bind (the angle is taken modulo 2 pi).
NO_THETA1_RANGE = (-2 * np.pi, 2 * np.pi)


#: March step of the valid-interval search [m] (then the edge refined to 1e-9 m).
INTERVAL_STEP = 0.02
#: Interval bounds are moved this far inside [m]: IPOPT relaxes bounds by about 1e-8.
BOUND_INSET = 1e-7


class InfeasibleError(RuntimeError):
    """No valid d2 at some sample on the branch, before any solver runs: a claim about the
    problem (at the resolution its message names). dead: the DP stage without a valid grid
    point, where that was the reason."""

    def __init__(self, message: str, dead: int | None = None):
        super().__init__(message)
        self.dead = dead


class GuessError(RuntimeError):
    """An initial guess that could not be made valid: a claim about the guess, not about the
    problem (the OCP reports its branch as not solved). samples: where no valid d2 was found
    near it, if known."""

    def __init__(self, message: str, samples: np.ndarray | None = None):
        super().__init__(message)
        self.samples = np.empty(0, np.int64) if samples is None else np.asarray(samples)


@dataclass(frozen=True)
class Term:
    """One objective term: ``weight`` times its integral over the trajectory."""

    name: str      # "criterion": ∫ tau3² + tau4² + tau5² dt [N² m² s]; "peak": the largest
    weight: float  # |tau_i| / tau_i_max (a max, not an integral); "smoothness": rho ∫ d2ddot² dt


@dataclass(frozen=True)
class Rate:
    """|d^order d2 / dt^order| <= bound, measured on the samples by differences."""

    name: str
    order: int
    bound: float
    unit: str

    def measure(self, d2: np.ndarray, dt: float) -> np.ndarray:
        """Forward (order 1) or central second (order 2) differences of d2 on the samples."""
        return np.diff(d2, self.order) / dt**self.order


@dataclass(frozen=True)
class SampleGroup:
    """Per-sample constraint rows first..end of the generated path residuals, feasible <= 0."""

    name: str
    rows: tuple[int, int]
    unit: str


@dataclass(frozen=True)
class Violation:
    """The worst excess of one constraint group, in its unit, and where (sample index)."""

    group: str
    excess: float
    unit: str
    sample: int


@dataclass(frozen=True)
class SampleConstraints:
    """Where the pose of one sample may be, on one branch: the stroke and the per-sample
    groups. A function of d2 alone once the sample's X and F are given."""

    branch: Branch
    params: np.ndarray
    stroke: Range
    bounds: np.ndarray          # b of path_residuals (symbolic.generated.BOUND_NAMES)
    groups: tuple[SampleGroup, ...]

    def __post_init__(self) -> None:
        # a branch the C searches would refuse much later, with its arguments in a row
        if tuple(self.branch) not in BRANCHES or any(isinstance(x, bool) for x in self.branch):
            raise ValueError(f"branch {self.branch!r}: expected one of {list(BRANCHES)}")

    def row_flags(self) -> np.ndarray:
        """True at the residual rows of the groups (the rows that decide validity)."""
        rows = np.zeros(max(end for _, end in RESIDUAL_GROUPS.values()), bool)
        for g in self.groups:
            rows[g.rows[0]:g.rows[1]] = True
        return rows

    def pose_only(self) -> bool:
        """True where no group beyond the pose rows (reach, theta1, joint ranges) binds."""
        return max(g.rows[1] for g in self.groups) <= cgrid.NPOSE_RESIDUAL

    def residuals(self, X: np.ndarray, F: np.ndarray, d2: np.ndarray,
                  pose: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
        """Path residual rows (R, ...) at tasks X (4, ...), forces F (3, ...) and d2 (...). Where
        no group needs the torques or the clearances, only the pose rows, from the IGM pose
        (Q, c4) if the caller has it."""
        if self.pose_only():
            Q, c4 = pose if pose is not None else poses(X, d2, self.branch, self.params)
            return evaluate("pose_residuals", Q, np.asarray(c4)[None], self.bounds)
        si, sj = branch_signs(self.branch)
        return evaluate("path_residuals", X, F, np.asarray(d2, float)[None], np.array([si]),
                        np.array([sj]), self.params, self.bounds)

    def check_rows(self, X: np.ndarray, F: np.ndarray, d2: np.ndarray,
                   pose: tuple[np.ndarray, np.ndarray] | None = None,
                   tol: float = CHECK_TOL) -> np.ndarray:
        """The residual rows (R, N) a check at ``tol`` reads at one d2 per sample (X (4, N),
        F (3, N), d2 (N,)): the pose rows in NumPy (from the IGM pose (Q, c4) if the caller
        has it), the path rows from the generated C (ocp.model.cgrid.check_residuals, on
        parallel.threads()), where a sample's clearance rows are -inf if the clearance's
        certificate shows them at most tol: a group that exceeds tol has its worst rows exact
        (tests/methods/test_grid.py). On the bench's constrained case the check's rows and
        group maxima took 2.6 ms, against 4.8 ms with every clearance row exact (and 18 ms in
        NumPy); the pose rows 1.2 ms in NumPy against 2 in C."""
        if self.pose_only():
            return self.residuals(X, F, d2, pose)
        return cgrid.check_residuals(X.T, F.T, branch_signs(self.branch), self.params,
                                     self.bounds, d2, tol, None if pose is None else pose[0])

    def valid(self, X: np.ndarray, F: np.ndarray, d2: np.ndarray,
              pose: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
        """True where d2 is in the stroke and every group's rows are <= 0."""
        lo, hi = self.stroke
        ok = (d2 >= lo) & (d2 <= hi)
        r = self.residuals(X, F, d2, pose)
        for g in self.groups:
            ok &= (r[g.rows[0]:g.rows[1]] <= 0).all(axis=0)
        return ok

    def first_valid(self, X: np.ndarray, F: np.ndarray, d2: np.ndarray) -> np.ndarray:
        """Per sample of X (4, N), F (3, N), the index of the first valid value in its row of
        d2 (N, m), -1 where none is: valid's test in C (ocp.model.cgrid.first_valid)."""
        return cgrid.first_valid(X.T, F.T, branch_signs(self.branch), self.params, self.bounds,
                                 self.row_flags(), not self.pose_only(), self.stroke, d2)

    def intervals_around(self, X: np.ndarray, F: np.ndarray, d2: np.ndarray,
                         step: float = INTERVAL_STEP) -> tuple[np.ndarray, np.ndarray,
                                                               np.ndarray]:
        """(lo, hi, ok) per sample: the valid interval containing d2, found in C by marching
        in ``step`` and refining the edges to 1e-9 m; X (4, N), F (3, N), d2 (N,)."""
        return clib.valid_intervals(X.T, F.T, d2, self.branch, self.params, self.bounds,
                                    self.stroke, step)

    def intervals(self, X: np.ndarray, F: np.ndarray, grid: int = 1501
                  ) -> list[tuple[float, float]]:
        """Every maximal valid d2 interval of one sample (X (4,), F (3,)) in the stroke; a gap
        narrower than the grid spacing can be missed."""
        lo, hi = self.stroke
        d2 = np.linspace(lo, hi, grid)
        ok = self.valid(X[:, None], F[:, None], d2)
        starts = np.flatnonzero(ok & ~np.r_[False, ok[:-1]])
        if not starts.size:
            return []
        n = starts.size
        step = (hi - lo) / max(grid - 1, 1) or INTERVAL_STEP
        a, b, _ = self.intervals_around(np.repeat(X[:, None], n, 1), np.repeat(F[:, None], n, 1),
                                        d2[starts], step)
        return [(float(x), float(y)) for x, y in zip(a, b, strict=True)]


@dataclass(frozen=True)
class Problem:
    """The statement on one trajectory and IGM branch (see the module docstring)."""

    traj: Trajectory
    per_sample: SampleConstraints
    terms: tuple[Term, ...]
    rates: tuple[Rate, ...]

    @property
    def branch(self) -> Branch:
        return self.per_sample.branch

    @property
    def params(self) -> np.ndarray:
        return self.per_sample.params

    @property
    def stroke(self) -> Range:
        return self.per_sample.stroke

    def weight(self, term: str) -> float:
        """The weight of a term, 0 where the statement has none."""
        return sum(t.weight for t in self.terms if t.name == term)

    def ratings(self) -> np.ndarray:
        """tau3..5_max [N m] of the bounds, 1 where a joint has none (the peak term's scale)."""
        named = dict(zip(BOUND_NAMES, self.per_sample.bounds, strict=True))
        r = np.array([named[f"tau{j}_max"] for j in (3, 4, 5)])
        return np.where(np.isfinite(r), r, 1.0)

    def value(self, d2: np.ndarray, Q: np.ndarray | None = None) -> float:
        """The objective's leading term at d2: the criterion's integral [N² m² s], or with a
        "peak" term the largest |tau_i| / r_i; Q: d2's IGM poses if the caller has them."""
        traj = self.traj
        if Q is None:
            Q, _ = poses(traj.X, d2, self.branch, self.params)
        tau = torques(Q, traj.F, self.params)
        if self.weight("peak"):
            return float(np.abs(tau / self.ratings()[:, None]).max())
        return float(np.trapezoid(np.sum(tau**2, axis=0), traj.t))

    def valid(self, X: np.ndarray, F: np.ndarray, d2: np.ndarray,
              pose: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
        """SampleConstraints.valid of the statement."""
        return self.per_sample.valid(X, F, d2, pose)

    def check(self, d2: np.ndarray, pose: tuple[np.ndarray, np.ndarray] | None = None
              ) -> list[Violation]:
        """Every constraint of the statement on every sample; the groups that fail (pose: d2's
        IGM pose (Q, c4) if the caller has it)."""
        traj = self.traj
        # "not <=": a NaN fails (max and argmax take the first NaN as the largest)
        out = []
        lo, hi = self.stroke
        excess = np.maximum(lo - d2, d2 - hi)
        if not excess.max() <= CHECK_TOL:
            out.append(Violation("stroke", float(excess.max()), "m", int(np.argmax(excess))))
        for rate in self.rates:
            v = np.abs(rate.measure(d2, traj.dt))
            if v.size and not v.max() <= rate.bound * (1 + CHECK_TOL):
                out.append(Violation(rate.name, float(v.max() - rate.bound), rate.unit,
                                     int(np.argmax(v))))
        r = self.per_sample.check_rows(traj.X, traj.F, d2, pose, CHECK_TOL)
        for g in self.per_sample.groups:
            worst = r[g.rows[0]:g.rows[1]].max(axis=0)
            if not worst.max() <= CHECK_TOL:
                out.append(Violation(g.name, float(worst.max()), g.unit, int(np.argmax(worst))))
        return out

    def valid_intervals(self, d2_guess: np.ndarray, repair: Repair | None = None
                        ) -> Intervals:
        """The valid d2 interval around the guess per sample, searched lazily (Intervals):
        GuessError where the guess is not valid, after ``repair`` where given."""
        return Intervals(self, d2_guess, repair)

    def describe(self, v: Violation) -> str:
        """'joint ranges exceeded by 0.012 rad at t = ... (penetration ...)'."""
        return (f"{v.group} exceeded by {v.excess:.3g} {v.unit} at "
                f"{self.traj.describe(min(v.sample, self.traj.samples - 1))}".replace("  ", " "))


#: A guess's repair (optimal.guess.Guess.repaired): (guess [m], the samples found not valid)
#: -> valid d2 [m] at those samples; GuessError where it finds none.
Repair = Callable[[np.ndarray, np.ndarray], np.ndarray]


class Intervals:
    """Per sample, the valid d2 interval containing the guess, moved BOUND_INSET inside.

    First only a window of +-NEAR_EDGE around the guess is searched (a few evaluations per
    sample); the whole interval is searched only where asked (``bounds``), which a transcription
    needs where the guess is near an edge or a solve went outside the window. The C search
    marches in INTERVAL_STEP and refines an edge to 1e-9 m.
    """

    #: [m] half-width of the first search.
    NEAR_EDGE = 0.05

    def __init__(self, prob: Problem, d2_guess: np.ndarray, repair: Repair | None = None):
        self.prob, self.guess = prob, np.asarray(d2_guess, float)
        traj, per = prob.traj, prob.per_sample
        lo, hi = per.stroke
        outside = np.flatnonzero(~((self.guess >= lo) & (self.guess <= hi)))  # NaN too
        if outside.size:
            k = int(outside[0])
            raise GuessError(f"the initial guess d2 = {self.guess[k]:.4f} m is outside the "
                                  f"stroke {list(per.stroke)} m at {traj.describe(k)}")
        a, b, ok = self._windows(slice(None))
        if repair is not None and not ok.all():
            # The search's test at the guess is the statement's validity, first_valid's (the
            # same answer, or stricter by the last bit at an edge, where both then refuse:
            # tests/methods/test_grid.py), so the samples it rejects are the ones to move;
            # searched again there alone, one sample's answer depending only on its inputs.
            bad = np.flatnonzero(~ok)
            moved = np.asarray(repair(self.guess, bad), float)
            if moved.shape != bad.shape:
                raise ValueError(f"repair gave {moved.shape} values for {bad.size} samples")
            self.guess = self.guess.copy()
            self.guess[bad] = moved
            a[bad], b[bad], ok[bad] = self._windows(bad)
        self.wlo, self.whi = self._window(slice(None))
        if not ok.all():
            k = int(np.flatnonzero(~ok)[0])
            raise GuessError(f"the initial guess d2 = {self.guess[k]:.4f} m is not valid "
                                  f"at {traj.describe(k)} on branch {list(per.branch)}")
        #: Samples with an edge of their interval inside the window.
        self.edged = (a > self.wlo) | (b < self.whi)
        # The window's interval, inset like the whole one; a side whose edge lies beyond the
        # window is open.
        mid = 0.5 * (a + b)
        self.win_lo = np.where(a > self.wlo, np.minimum(a + BOUND_INSET, mid), -np.inf)
        self.win_hi = np.where(b < self.whi, np.maximum(b - BOUND_INSET, mid), np.inf)
        self.lo, self.hi = np.full(a.size, np.nan), np.full(a.size, np.nan)

    def _window(self, k: np.ndarray | slice) -> tuple[np.ndarray, np.ndarray]:
        """The first search's window at the samples k: +-NEAR_EDGE around the guess, within
        the stroke."""
        lo, hi = self.prob.per_sample.stroke
        g = self.guess[k]
        return np.maximum(g - self.NEAR_EDGE, lo), np.minimum(g + self.NEAR_EDGE, hi)

    def _windows(self, k: np.ndarray | slice) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The window's search at the samples k: (a, b, ok) of clib.windowed_intervals."""
        traj, per = self.prob.traj, self.prob.per_sample
        return clib.windowed_intervals(traj.X[:, k].T, traj.F[:, k].T, self.guess[k],
                                       per.branch, per.params, per.bounds, self._window(k),
                                       INTERVAL_STEP)

    def near(self, distance: float) -> np.ndarray:
        """The samples whose guess is closer than distance (<= NEAR_EDGE) to an edge: an
        edge inside the window, which the first search found exactly."""
        if not 0 <= distance <= self.NEAR_EDGE:
            raise ValueError(f"distance {distance} m is beyond the first search's "
                             f"{self.NEAR_EDGE} m")
        k = np.flatnonzero(self.edged)
        g = self.guess[k]
        return k[np.minimum(g - self.win_lo[k], self.win_hi[k] - g) < distance]

    def row_bounds(self, k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Bounds for NLP rows at the samples k: the whole interval where it was searched,
        else the window's with its far sides open. Either holds the solution inside the valid
        set while it stays in the window, and ``outside`` finds it where it leaves."""
        k = np.asarray(k, dtype=np.int64)
        whole = ~np.isnan(self.lo[k])
        return (np.where(whole, self.lo[k], self.win_lo[k]),
                np.where(whole, self.hi[k], self.win_hi[k]))

    def bounds(self, k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) of the whole interval at the samples k (searched once, then kept)."""
        k = np.asarray(k, dtype=np.int64)
        todo = k[np.isnan(self.lo[k])]
        if todo.size:
            traj = self.prob.traj
            lo, hi, _ = self.prob.per_sample.intervals_around(traj.X[:, todo], traj.F[:, todo],
                                                              self.guess[todo])
            mid = 0.5 * (lo + hi)
            self.lo[todo] = np.minimum(lo + BOUND_INSET, mid)
            self.hi[todo] = np.maximum(hi - BOUND_INSET, mid)
        return self.lo[k], self.hi[k]

    def every(self) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) at every sample."""
        return self.bounds(np.arange(self.guess.size))

    def outside(self, d2: np.ndarray) -> np.ndarray:
        """The samples where d2 is not in its interval: outside the window, against the whole
        interval; inside it, against the window's (exact there)."""
        d2 = np.asarray(d2, float)
        left = (d2 < self.wlo) | (d2 > self.whi)
        k = np.flatnonzero(left)
        lo, hi = self.bounds(k)
        out = k[(d2[k] < lo) | (d2[k] > hi)]
        inside = np.flatnonzero(~left & self.edged)
        bad = inside[(d2[inside] < self.win_lo[inside]) | (d2[inside] > self.win_hi[inside])]
        return np.union1d(out, bad)


def bound_vector(scenario: Scenario, reach_margin: float | None = None) -> np.ndarray:
    """b of path_residuals from the scenario's limits, reach margin and head (absent: no bound)."""
    lim = scenario.limits
    margin = scenario.ocp.reach_margin if reach_margin is None else reach_margin
    given = {
        "c4_max": 1.0 - margin,
        **dict(zip(("theta1_min", "theta1_max"), lim.theta1 or NO_THETA1_RANGE, strict=True)),
    }
    for j in (3, 4, 5):
        rng = getattr(lim, f"theta{j}") or (-np.inf, np.inf)
        given |= {f"theta{j}_min": rng[0], f"theta{j}_max": rng[1]}
        given[f"tau{j}_max"] = getattr(lim, f"tau{j}_max") or np.inf
    clearance = getattr(lim, "head_clearance", None)
    given["clearance_min"] = -np.inf if clearance is None else clearance
    head = scenario.head
    given |= {"head_a": head.a, "head_b": head.b, "head_d": head.d}
    return np.array([given[name] for name in BOUND_NAMES], float)


def sample_groups(b: np.ndarray) -> tuple[SampleGroup, ...]:
    """The groups of path residual rows that can bind under the bounds b."""
    named = dict(zip(BOUND_NAMES, b, strict=True))
    can_bind = {
        "reach": True,
        "theta1 range": named["theta1_max"] - named["theta1_min"] < 2 * np.pi,
        "joint ranges": any(np.isfinite(named[f"theta{j}_{s}"]) for j in (3, 4, 5)
                            for s in ("min", "max")),
        "torque ratings": any(np.isfinite(named[f"tau{j}_max"]) for j in (3, 4, 5)),
        "head clearance": bool(np.isfinite(named["clearance_min"])),
    }
    units = {"reach": "", "theta1 range": "rad", "joint ranges": "rad", "torque ratings": "N m",
             "head clearance": "m"}
    return tuple(SampleGroup(name, rows, units[name]) for name, rows in RESIDUAL_GROUPS.items()
                 if can_bind[name])


def sample_constraints(scenario: Scenario, branch: Branch, reach_margin: float | None = None,
                       stroke: Range | None = None) -> SampleConstraints:
    """The per-sample constraints of ``scenario`` on ``branch`` (reach margin and stroke of the
    scenario unless given)."""
    b = bound_vector(scenario, reach_margin)
    return SampleConstraints(branch, scenario.robot.params(), stroke or scenario.limits.d2, b,
                             sample_groups(b))


def reach_constraints(scenario: Scenario, branch: Branch, stroke: Range | None = None
                      ) -> SampleConstraints:
    """Reachability |c4| <= 1 alone on ``branch``, over the stroke (the scenario's unless
    given): the feasible set the pointwise iteration sees, which knows no other limit."""
    # Every optional limit dropped, not a list of them: a list had missed the head clearance,
    # so the certificate's "global minimum" of a clearance scenario was above the iteration's.
    free = replace(scenario.limits, **{f.name: None for f in fields(Limits) if f.default is None})
    return sample_constraints(replace(scenario, limits=free), branch, 0.0, stroke)


def statement(traj: Trajectory, scenario: Scenario, branch: Branch) -> Problem:
    """The d2 problem of ``scenario`` along ``traj`` on one IGM branch."""
    lim = scenario.limits
    leading = "peak" if getattr(scenario.ocp, "objective", "integral") == "peak" else "criterion"
    return Problem(
        traj=traj, per_sample=sample_constraints(scenario, branch),
        terms=(Term(leading, 1.0), Term("smoothness", scenario.ocp.smoothness)),
        rates=(Rate("d2_speed", 1, lim.d2_speed, "m/s"),
               Rate("d2_accel", 2, lim.d2_accel, "m/s^2")),
    )
