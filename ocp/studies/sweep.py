"""`headscan sweep`: design studies over scenario keys, solved on Dask.

Every case is one independent task: plan, the OCP and (for comparison) the pointwise method.
A LocalCluster with one single-threaded worker process per core runs them by default, or an
existing cluster (--scheduler tcp://host:port). The model's compiled functions are cached per
worker process (symbolic.functions, symbolic.clib), so each worker builds them once. Finished
cases are appended to DIR/sweep.jsonl as they arrive; --resume skips them. sweep.csv and
sweep.png are written (atomically) when the sweep ends.
"""

from __future__ import annotations

import csv
import io
import itertools
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ocp.base.errors import UserError
from ocp.base.files import atomic_path, write_text
from ocp.base.progress import Progress
from ocp.base.scenario import ScenarioError, apply_override, from_dict, parse_value, read_raw

FIELDS = ("case", "status", "ok", "objective", "peak_tau3", "peak_tau4", "peak_tau5",
          "within_ratings", "d2_min", "d2_max", "branch", "pointwise_status",
          "pointwise_objective", "wall_s")


@dataclass(frozen=True)
class Param:
    """One swept scenario key and its values."""

    key: str
    values: tuple[Any, ...]


def parse_param(text: str) -> Param:
    """'table.key=start:stop:count' (inclusive linspace) or 'table.key=v1,v2,...'."""
    if "=" not in text:
        raise UserError(f"--param {text}: expected table.key=start:stop:count or =v1,v2,...")
    key, spec = (s.strip() for s in text.split("=", 1))
    if not spec:
        raise UserError(f"--param {text}: no values")
    if ":" in spec:
        parts = spec.split(":")
        if len(parts) != 3:
            raise UserError(f"--param {text}: a range is start:stop:count")
        try:
            start, stop, count = float(parts[0]), float(parts[1]), int(parts[2])
        except ValueError:
            raise UserError(f"--param {text}: start and stop must be numbers, count an "
                            f"integer") from None
        if count < 1:
            raise UserError(f"--param {text}: empty range (count {count})")
        # Rounded so that 1.0:1.4:9 gives 1.05, not 1.0499999999999998, in the table.
        values = tuple(round(float(v), 12) for v in np.linspace(start, stop, count))
    else:
        values = tuple(parse_value(v.strip()) for v in spec.split(",") if v.strip())
        if not values:
            raise UserError(f"--param {text}: empty list")
    return Param(key, values)


def _toml(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    return repr(value)


def cases(params: list[Param]) -> list[tuple[str, ...]]:
    """The grid: one tuple of 'table.key=value' overrides per case (cartesian product)."""
    return [tuple(f"{p.key}={_toml(v)}" for p, v in zip(params, combo, strict=True))
            for combo in itertools.product(*(p.values for p in params))]


def case_id(overrides: tuple[str, ...]) -> str:
    return ";".join(overrides)


def check_cases(env: str, base: tuple[str, ...], grid: list[tuple[str, ...]]) -> None:
    """Validate every case's scenario before anything runs (bad key or type: exit 2)."""
    raw0 = read_raw(env)
    for overrides in grid:
        raw = json.loads(json.dumps(raw0))
        try:
            for a in (*base, *overrides):
                apply_override(raw, a)
            from_dict(raw, env)
        except ScenarioError as exc:
            raise UserError(f"--param: {exc}") from None


def solve_case(env: str, base: tuple[str, ...], overrides: tuple[str, ...],
               with_pointwise: bool = True) -> dict[str, Any]:
    """One case as a row; any failure is the row's status, never an exception."""
    from ocp.base.scenario import load
    from ocp.methods import optimal, pointwise
    from ocp.methods.solution import measures
    from ocp.task.planner import plan

    start = time.perf_counter()
    row: dict[str, Any] = {"case": case_id(overrides), "status": "", "ok": False}
    for a in overrides:
        k, v = a.split("=", 1)
        row[k] = parse_value(v)
    try:
        sc = load(env, (*base, *overrides))
        traj = plan(sc)
        sol = optimal.solve(traj, sc)
        row["status"], row["ok"], row["branch"] = sol.status, sol.ok, list(sol.branch)
        if sol.ok:
            m = measures(sol, traj, sc)
            row["objective"] = m["objective"]
            row["peak_tau3"], row["peak_tau4"], row["peak_tau5"] = m["peak_abs_tau"]
            row["d2_min"], row["d2_max"] = m["d2_min"], m["d2_max"]
            ratings = (sc.limits.tau3_max, sc.limits.tau4_max, sc.limits.tau5_max)
            if any(r is not None for r in ratings):
                row["within_ratings"] = all(r is None or peak <= r for r, peak in
                                            zip(ratings, m["peak_abs_tau"], strict=True))
    except Exception as exc:  # a failing case is a row, not a crashed sweep
        row["status"] = f"error: {type(exc).__name__}: {exc}"
        row["ok"] = False
        traj = None
    if with_pointwise and traj is not None:
        try:
            pw = pointwise.solve(traj, sc)
            row["pointwise_status"] = pw.status
            if pw.ok:
                row["pointwise_objective"] = measures(pw, traj, sc)["objective"]
        except Exception as exc:  # the comparison method failing does not fail the case
            row["pointwise_status"] = f"error: {type(exc).__name__}: {exc}"
    row["wall_s"] = time.perf_counter() - start
    return row


def read_journal(path: Path) -> dict[str, dict[str, Any]]:
    """Finished rows by case id; a torn last line (killed mid-write) is ignored."""
    done: dict[str, dict[str, Any]] = {}
    if not path.exists():
        return done
    for line in path.read_text().splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue
        done[row["case"]] = row
    return done


def append_journal(path: Path, row: dict[str, Any]) -> None:
    with path.open("a") as fh:
        fh.write(json.dumps(row) + "\n")
        fh.flush()
        os.fsync(fh.fileno())


def write_csv(path: Path, rows: list[dict[str, Any]], keys: list[str]) -> None:
    cols = [*keys, *FIELDS]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, extrasaction="ignore")
    w.writeheader()
    for r in rows:
        w.writerow({c: r.get(c, "") for c in cols})
    write_text(path, buf.getvalue())


UNITS = {"robot.L1": "m", "robot.L2": "m", "robot.L3": "m", "robot.L4": "m",
         "robot.payload_mass": "kg", "task.force": "N", "task.v_max": "m/s", "task.a_max": "m/s²",
         "task.dwell": "s", "limits.d2_speed": "m/s", "limits.d2_accel": "m/s²"}


def label(key: str, value: Any = None) -> str:
    """'robot.L1 [m]' or 'robot.payload_mass = 3 kg'."""
    unit = UNITS.get(key, "")
    if value is None:
        return f"{key} [{unit}]" if unit else key
    return f"{key} = {value:g} {unit}".rstrip() if isinstance(value, int | float) else \
        f"{key} = {value}"


def plot(path: Path, rows: list[dict[str, Any]], params: list[Param]) -> None:
    """OCP objective and peak torque against the first parameter, one line per value of the
    others; parameter values without a feasible solution are marked along the bottom."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    first, rest = params[0], params[1:]
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(12, 4.8))
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault(tuple(r.get(p.key) for p in rest), []).append(r)
    for n, (key, grp) in enumerate(sorted(groups.items(), key=lambda kv: str(kv[0]))):
        grp = sorted(grp, key=lambda r: r[first.key])
        ok = [r for r in grp if r["ok"]]
        name = ", ".join(label(p.key, v) for p, v in zip(rest, key, strict=True)) or "OCP"
        x = [r[first.key] for r in ok]
        ax.plot(x, [r["objective"] for r in ok], "o-", color=f"C{n}", label=name)
        ax2.plot(x, [max(r[f"peak_tau{i}"] for i in (3, 4, 5)) for r in ok], "o-",
                 color=f"C{n}", label=name)
        bad = [r[first.key] for r in grp if not r["ok"]]
        for a in (ax, ax2):
            a.plot(bad, [0.03 + 0.04 * n] * len(bad), "x", color=f"C{n}", ms=8,
                   transform=a.get_xaxis_transform(), clip_on=False,
                   label=f"{name}: no feasible solution" if bad and a is ax else None)
    ax.set_ylabel("OCP objective ∫ tau3²+tau4²+tau5² dt [N² m² s]")
    ax2.set_ylabel("largest |tau3|, |tau4|, |tau5| [N m]")
    ax.set_title("Criterion over the whole inspection (OCP)")
    ax2.set_title("Peak IGUS joint torque (OCP)")
    for a in (ax, ax2):
        a.set_xlabel(label(first.key))
        a.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax2.legend(fontsize=8)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)


def client_for(scheduler: str | None, workers: int | None):
    """A Dask client: an existing scheduler, or a LocalCluster (one process per core)."""
    from distributed import Client, LocalCluster

    if scheduler:
        return Client(scheduler), None
    n = workers or os.cpu_count() or 1
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                           dashboard_address=None)
    return Client(cluster), cluster


def run_sweep(env: str, base: tuple[str, ...], params: list[Param], out: Path,
              scheduler: str | None = None, workers: int | None = None, resume: bool = False,
              quiet: bool = False, with_pointwise: bool = True) -> list[dict[str, Any]]:
    """Solve every case not yet in the journal; returns all rows in grid order."""
    grid = cases(params)
    check_cases(env, base, grid)
    out.mkdir(parents=True, exist_ok=True)
    journal = out / "sweep.jsonl"
    if journal.exists() and not resume:
        raise UserError(f"{journal} exists: pass --resume to continue it, or choose another "
                        f"--out")
    done = read_journal(journal)
    todo = [c for c in grid if case_id(c) not in done]
    prog = Progress("sweep", len(grid), unit="cases", quiet=quiet)
    failures = sum(1 for r in done.values() if not r.get("ok"))
    prog.update(len(done), f", {failures} failed")
    if todo:
        from distributed import as_completed

        client, cluster = client_for(scheduler, workers)
        try:
            env_abs = str(Path(env).resolve())
            futures = [client.submit(solve_case, env_abs, base, c, with_pointwise, pure=False,
                                     key=f"case-{i}-{abs(hash(case_id(c)))}")
                       for i, c in enumerate(todo)]
            for fut in as_completed(futures):
                row = fut.result()
                append_journal(journal, row)
                done[row["case"]] = row
                failures += 0 if row.get("ok") else 1
                prog.update(len(done), f", {failures} failed")
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    rows = [done[case_id(c)] for c in grid]
    keys = [p.key for p in params]
    write_csv(out / "sweep.csv", rows, keys)
    plot(out / "sweep.png", rows, params)
    return rows


def main(args) -> int:
    params = [parse_param(p) for p in (args.param or [])]
    if not params:
        raise UserError("sweep: give at least one --param table.key=values")
    rows = run_sweep(args.env, tuple(args.set or ()), params, Path(args.out),
                     scheduler=args.scheduler, workers=args.workers, resume=args.resume,
                     quiet=args.quiet, with_pointwise=not args.no_pointwise)
    ok = sum(1 for r in rows if r.get("ok"))
    print(f"{len(rows)} cases, {ok} solved, {len(rows) - ok} without a feasible OCP solution; "
          f"wrote {args.out}/sweep.csv and sweep.png")
    return 0
