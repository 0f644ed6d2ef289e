"""`headscan sweep`: design studies over scenario keys, solved on Dask.

Every case is one independent task: plan, the OCP and (for comparison) the pointwise method.
A LocalCluster with one single-threaded worker process per core runs them by default, or an
existing cluster (--scheduler tcp://host:port), which must answer within SCHEDULER_TIMEOUT. The
model's compiled functions are cached per worker process (ocp.model.functions, ocp.model.clib), so
each worker builds them once. Finished cases are appended to DIR/sweep.jsonl as they arrive, each
with the SHA-256 of everything that defines it (the case's whole effective scenario and whether
the pointwise method runs); --resume skips them, and refuses a journal whose rows were made from
other inputs. sweep.csv and sweep.png are written (atomically) when the sweep ends.
"""

from __future__ import annotations

import asyncio
import contextlib
import csv
import hashlib
import io
import itertools
import json
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ocp.base import parallel
from ocp.base.errors import UserError
from ocp.base.files import atomic_path, check_destinations, check_out_dir
from ocp.base.progress import Progress
from ocp.base.scenario import (
    KEYS,
    Scenario,
    ScenarioError,
    apply_override,
    from_dict,
    override_parts,
    parse_value,
    read_raw,
)
from ocp.outputs.figures import DPI, fixed_layout, pyplot, write_png
from ocp.task.planner import PlanningError, schedule

FIELDS = ("case", "status", "ok", "objective", "peak_tau3", "peak_tau4", "peak_tau5",
          "within_ratings", "min_clearance_m", "d2_min", "d2_max", "branch", "pointwise_status",
          "pointwise_objective", "wall_s")
#: Journal field: the SHA-256 of what defines the row's case (case_digest).
DIGEST = "case_sha256"
#: What a sweep writes in its --out: the journal (appended row by row), the table, the figure.
OUTPUTS = ("sweep.jsonl", "sweep.csv", "sweep.png")
#: [s] an existing scheduler must answer (and show a worker) within this time.
SCHEDULER_TIMEOUT = 4.0
#: Dask settings for the LocalCluster a sweep starts: its workers' statistical profiler (for a
#: dashboard, which this cluster has none of) off, and their event loop's tick and system
#: monitor every second instead of every 20 and 500 ms. Each wake-up takes the GIL from the
#: case's thread, between its many short C calls. The memory monitor, which enforces the
#: workers' memory limit, keeps its 100 ms. `headscan bench` measures the sweep with these
#: settings against Dask's defaults (sweep.dask_defaults in results/benchmark.json).
QUIET = {"distributed.worker.profile.enabled": False, "distributed.admin.tick.interval": "1s",
         "distributed.admin.system-monitor.interval": "1s"}
#: The most cases a sweep takes: every one is validated before the first is solved (about a
#: millisecond each), and solved in about 0.15 s of a core.
MAX_CASES = 10_000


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
        if not (math.isfinite(start) and math.isfinite(stop)):
            raise UserError(f"--param {text}: start and stop must be finite numbers")
        if count < 1:
            raise UserError(f"--param {text}: empty range (count {count})")
        if count > MAX_CASES:
            raise UserError(f"--param {text}: {count} values; a sweep takes at most "
                            f"{MAX_CASES} cases")
        # Rounded so that 1.0:1.4:9 gives 1.05, not 1.0499999999999998, in the table.
        values = tuple(round(float(v), 12) for v in np.linspace(start, stop, count))
        if _integer(parts[0]) and _integer(parts[1]):
            # 10:20:3 of an integer key: 10, 15, 20 (10:20:4 gives 13.333, which it refuses)
            values = tuple(int(v) if v == int(v) else v for v in values)
    else:
        items = [v.strip() for v in list_items(spec)]
        if not any(items):
            raise UserError(f"--param {text}: empty list")
        if not all(items):
            raise UserError(f"--param {text}: an empty value in the list (a comma too many?)")
        values = tuple(parse_value(v) for v in items)
    seen: set[str] = set()
    for v in values:
        # the same case twice (1.0 and 1 too): its rows could not be told apart
        same = _toml(float(v)) if isinstance(v, int | float) and not isinstance(v, bool) \
            else _toml(v)
        if same in seen:
            raise UserError(f"--param {text}: the value {_toml(v)} twice; give each value once")
        seen.add(same)
    return Param(key, values)


def list_items(spec: str) -> list[str]:
    """'v1,v2,...' split at the commas outside brackets and quotes, so that a list-valued key
    sweeps whole lists ('[0, 1.2],[0, 1.5]') and a quoted string may hold a comma."""
    items, depth, quote, start, escaped = [], 0, "", 0, False
    for i, ch in enumerate(spec):
        if quote:
            # TOML's basic strings escape a quote with a backslash; its literal strings do not
            if ch == quote and not escaped:
                quote = ""
            escaped = quote == '"' and ch == "\\" and not escaped
        elif ch in "\"'":
            quote = ch
        elif ch == "[":
            depth += 1
        elif ch == "]":
            depth -= 1
        elif ch == "," and depth == 0:
            items.append(spec[start:i])
            start = i + 1
    if quote or depth:  # unbalanced (an apostrophe in a bare word): the commas alone
        return spec.split(",")
    return [*items, spec[start:]]


def _integer(text: str) -> bool:
    try:
        int(text.strip())
    except ValueError:
        return False
    return True


def _toml(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    return repr(value)


def check_keys(base: tuple[str, ...], params: list[Param]) -> None:
    """UserError where a key is swept twice, or is also given by --set: one of the two would
    be dropped without a word."""
    seen: set[str] = set()
    fixed = {parts[0]: a for a in base if (parts := override_parts(a))}
    for p in params:
        if p.key in seen:
            raise UserError(f"--param {p.key}: given twice; give all its values in one --param")
        if p.key in fixed:
            raise UserError(f"--param {p.key}: also given by --set {fixed[p.key]}; a swept key "
                            f"takes its values from --param alone")
        seen.add(p.key)


def cases(params: list[Param]) -> list[tuple[str, ...]]:
    """The grid: one tuple of 'table.key=value' overrides per case (cartesian product);
    UserError beyond MAX_CASES."""
    size = int(np.prod([len(p.values) for p in params], dtype=float))
    if size > MAX_CASES:
        raise UserError(f"--param: {' x '.join(str(len(p.values)) for p in params)} = {size} "
                        f"cases; a sweep takes at most {MAX_CASES}")
    return [tuple(f"{p.key}={_toml(v)}" for p, v in zip(params, combo, strict=True))
            for combo in itertools.product(*(p.values for p in params))]


def case_id(overrides: tuple[str, ...]) -> str:
    return ";".join(overrides)


def case_digest(scenario: Scenario, with_pointwise: bool) -> str:
    """SHA-256 of what defines a case's row: its whole scenario and the methods run."""
    return hashlib.sha256(f"{scenario.digest()} pointwise={with_pointwise}".encode()).hexdigest()


def check_cases(env: str, base: tuple[str, ...], grid: list[tuple[str, ...]],
                with_pointwise: bool = True) -> dict[str, str]:
    """Validate and size every case's scenario before anything runs (bad key, type, range or
    size: exit 2); returns each case's digest by case id."""
    raw0 = read_raw(env)
    digests = {}
    for overrides in grid:
        raw = json.loads(json.dumps(raw0))
        origins = {}
        try:
            for flag, items in (("--set", base), ("--param", overrides)):
                for a in items:
                    origins[apply_override(raw, a, flag)] = f"{flag} {a}"
            sc = from_dict(raw, env, origins)
            schedule(sc)
        except (ScenarioError, PlanningError) as exc:
            raise UserError(str(exc)) from None
        digests[case_id(overrides)] = case_digest(sc, with_pointwise)
    return digests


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
        row[DIGEST] = case_digest(sc, with_pointwise)
        traj = plan(sc)
        sol = optimal.solve(traj, sc)
        row["status"], row["ok"], row["branch"] = sol.status, sol.ok, list(sol.branch)
        if sol.ok:
            m = measures(sol, traj, sc)
            row["objective"] = m["objective"]
            row["peak_tau3"], row["peak_tau4"], row["peak_tau5"] = m["peak_torque_Nm"]
            row["d2_min"], row["d2_max"] = m["d2_min"], m["d2_max"]
            row["min_clearance_m"] = m["min_clearance_m"]
            ratings = (sc.limits.tau3_max, sc.limits.tau4_max, sc.limits.tau5_max)
            if any(r is not None for r in ratings):
                row["within_ratings"] = all(r is None or peak <= r for r, peak in
                                            zip(ratings, m["peak_torque_Nm"], strict=True))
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
    """Finished rows by case id; a torn line (killed mid-write) is ignored."""
    done: dict[str, dict[str, Any]] = {}
    if not path.exists():
        return done
    for line in path.read_bytes().decode("utf-8", errors="replace").splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(row, dict) and isinstance(row.get("case"), str):
            done[row["case"]] = row
    return done


def drop_torn_line(path: Path) -> None:
    """Cut a last line without its newline (a kill mid-write) off the journal, so the next row
    is not glued to it."""
    if not path.exists():
        return
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        os.truncate(path, data.rfind(b"\n") + 1)


def append_journal(path: Path, row: dict[str, Any]) -> None:
    """Append one row as one line, on a line of its own, and flush it to disk."""
    with path.open("a+b") as fh:
        fresh = fh.tell() == 0 or (fh.seek(-1, os.SEEK_END), fh.read(1))[1] == b"\n"
        fh.write((b"" if fresh else b"\n") + json.dumps(row).encode() + b"\n")
        fh.flush()
        os.fsync(fh.fileno())


def check_resume(journal: Path, done: dict[str, dict[str, Any]], digests: dict[str, str]
                 ) -> None:
    """UserError unless every journal row of this grid was made from the same inputs."""
    for case, digest in digests.items():
        row = done.get(case)
        if row is not None and row.get(DIGEST) != digest:
            raise UserError(
                f"--resume: {journal} holds case {case} from other inputs (the "
                f"scenario file, --set or --no-pointwise changed); rerun with the same ones or "
                f"choose another --out")


def write_csv(path: Path, rows: list[dict[str, Any]], keys: list[str]) -> None:
    """The table of rows at path (the caller makes the write atomic: run_sweep)."""
    cols = [*keys, *FIELDS]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, extrasaction="ignore")
    w.writeheader()
    for r in rows:
        w.writerow({c: r.get(c, "") for c in cols})
    path.write_text(buf.getvalue())


def label(key: str, value: Any = None) -> str:
    """'robot.L1 [m]' or 'robot.payload_mass = 3 kg', the unit from the scenario's schema."""
    unit = KEYS[key].unit if key in KEYS else ""
    if value is None:
        return f"{key} [{unit}]" if unit else key
    return f"{key} = {value:g} {unit}".rstrip() if isinstance(value, int | float) else \
        f"{key} = {value}"


def plot(path: Path, rows: list[dict[str, Any]], params: list[Param]) -> None:
    """OCP objective and peak torque against the first parameter, one line per value of the
    others; parameter values without a feasible solution are marked along the bottom (written
    at path as it is: the caller makes the write atomic)."""
    plt = pyplot()
    first, rest = params[0], params[1:]
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(12, 4.8))
    # a number on its axis; any other value (a list, a string, a boolean) at its place in the
    # --param list, named by its tick
    numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in first.values)
    place = {_toml(v): i for i, v in enumerate(first.values)}

    def at(r: dict[str, Any]) -> Any:
        return r[first.key] if numeric else place[_toml(r[first.key])]

    groups: dict[str, tuple[tuple, list[dict[str, Any]]]] = {}
    for r in rows:  # by the values' TOML: a list value is no dict key
        values = tuple(r.get(p.key) for p in rest)
        groups.setdefault(" ".join(map(_toml, values)), (values, []))[1].append(r)
    for n, (_, (key, grp)) in enumerate(sorted(groups.items())):
        grp = sorted(grp, key=at)
        ok = [r for r in grp if r["ok"]]
        name = ", ".join(label(p.key, v) for p, v in zip(rest, key, strict=True)) or "OCP"
        x = [at(r) for r in ok]
        ax.plot(x, [r["objective"] for r in ok], "o-", color=f"C{n}", label=name)
        ax2.plot(x, [max(r[f"peak_tau{i}"] for i in (3, 4, 5)) for r in ok], "o-",
                 color=f"C{n}", label=name)
        bad = [at(r) for r in grp if not r["ok"]]
        for a in (ax, ax2):
            a.plot(bad, [0.03 + 0.04 * n] * len(bad), "x", color=f"C{n}", ms=8,
                   transform=a.get_xaxis_transform(), clip_on=False,
                   label=f"{name}: no OCP solution" if bad and a is ax else None)
    ax.set_ylabel("OCP objective ∫ tau3²+tau4²+tau5² dt [N² m² s]")
    ax2.set_ylabel("largest |tau3|, |tau4|, |tau5| [N m]")
    # y given: no search for the top ticks' labels to clear (none here; the same pixels),
    # which took 0.1 s of the figure's 0.28; and so no offset above the y ticks either, which
    # the title would then overlap (values close together far from zero: full numbers)
    ax.set_title("Criterion over the whole inspection (OCP)", y=1.0)
    ax2.set_title("Peak IGUS joint torque (OCP)", y=1.0)
    for a in (ax, ax2):
        a.set_xlabel(label(first.key))
        if not numeric:
            a.set_xticks(range(len(first.values)), [_toml(v) for v in first.values])
        a.ticklabel_format(axis="y", useOffset=False)
        _at_least_a_percent(a)
        a.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax2.legend(fontsize=8)
    fixed_layout(fig, columns=2)
    write_png(fig, path, DPI)
    plt.close(fig)


def _at_least_a_percent(ax: Any) -> None:
    """The y axis at least 2 % of its values wide: values equal but for rounding (a key the
    objective does not depend on) drawn flat, not over twelve-digit ticks wider than the
    margin for them; [0, 1] where no case solved (the marks of those are not data)."""
    ys = [float(y) for line in ax.get_lines() if line.get_transform() == ax.transData
          for y in line.get_ydata() if math.isfinite(float(y))]
    if not ys:
        ax.set_ylim(0.0, 1.0)
        return
    lo, hi = min(ys), max(ys)
    mid = 0.5 * (lo + hi)
    half = 0.01 * abs(mid) or 1.0
    if hi - lo < 2 * half:
        ax.set_ylim(mid - half, mid + half)


def max_workers() -> int:
    """Most local workers allowed: each is a process holding its own model and case."""
    return 4 * (os.cpu_count() or 1)


def check_workers(workers: int | None) -> None:
    """UserError unless --workers is absent or a positive integer within max_workers()."""
    if workers is None:
        return
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise UserError(f"--workers {workers}: must be a positive integer")
    if workers > max_workers():
        raise UserError(f"--workers {workers}: at most {max_workers()} on this machine "
                        f"({os.cpu_count()} cores)")


async def _identity(address: str, timeout: float) -> dict[str, Any]:
    from distributed.core import rpc

    remote = rpc(address, timeout=timeout)
    try:
        # Bounded here: a listener that is not a Dask scheduler never answers the handshake.
        return await asyncio.wait_for(remote.identity(), timeout)
    finally:
        await remote.close_rpc()


def check_scheduler(address: str, timeout: float = SCHEDULER_TIMEOUT) -> None:
    """UserError unless a Dask scheduler answers at ``address`` within ``timeout`` seconds."""
    try:
        info = asyncio.run(_identity(address, timeout))
    except TimeoutError:
        raise UserError(f"--scheduler {address}: no Dask scheduler answered within "
                        f"{timeout:g} s") from None
    except Exception as exc:  # any failure to reach it is the user's address or network
        reason = " ".join(str(exc).split()) or type(exc).__name__
        raise UserError(f"--scheduler {address}: cannot reach a Dask scheduler: {reason}"
                        ) from None
    if not isinstance(info, dict) or info.get("type") != "Scheduler":
        raise UserError(f"--scheduler {address}: answers, but is not a Dask scheduler")


def client_for(scheduler: str | None, workers: int | None, dask_defaults: bool = False):
    """A Dask client: an existing scheduler (UserError if it does not answer or has no worker
    within SCHEDULER_TIMEOUT), or a LocalCluster (one process per core) with QUIET's settings,
    or (dask_defaults) without them."""
    import dask
    from distributed import Client, LocalCluster

    if scheduler:
        check_scheduler(scheduler)
        try:
            client = Client(scheduler, timeout=SCHEDULER_TIMEOUT)
        except Exception as exc:  # it answered the probe a moment ago: say what changed
            raise UserError(f"--scheduler {scheduler}: cannot connect: "
                            f"{' '.join(str(exc).split()) or type(exc).__name__}") from None
        try:
            client.wait_for_workers(1, timeout=SCHEDULER_TIMEOUT)
        except TimeoutError:
            client.close()
            raise UserError(f"--scheduler {scheduler}: no worker joined within "
                            f"{SCHEDULER_TIMEOUT:g} s") from None
        return client, None
    check_workers(workers)
    n = workers or os.cpu_count() or 1
    # Forked workers start with this process's imports and loaded libraries: on the bench's 32
    # cases (2 cores) one A/B run measured 1.52x against 1.32x for spawned ones, which import
    # the toolkit again; results/benchmark.json has the committed run's speed-up.
    # Linux only: fork is unsafe on macOS, where Python's default is spawn for that reason.
    method = "fork" if sys.platform.startswith("linux") else "spawn"
    settings = {} if dask_defaults else QUIET
    with dask.config.set({"distributed.worker.multiprocessing-method": method, **settings}), \
            _workers_ignore_ctrl_c() as pressed:
        # One thread per worker, and one per case (parallel.ENV): the workers take the cores.
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               dashboard_address=None, env={parallel.ENV: "1"})
    if pressed:  # Ctrl-C while they started: taken now, with the workers stopped
        cluster.close()
        raise KeyboardInterrupt
    return Client(cluster), cluster


@contextlib.contextmanager
def _workers_ignore_ctrl_c() -> Iterator[list[int]]:
    """Ctrl-C reaches the whole process group, and each worker printed the tracebacks of its
    interrupted event loop: while the workers are forked, SIGINT only adds to the list this
    yields, and they keep that handler, so they ignore it; the caller takes a Ctrl-C of that
    time once they are up. (Spawned workers, off Linux, start with Python's own handler.) Only
    where Python takes signals, the main thread."""
    pressed: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield pressed
        return
    before = signal.signal(signal.SIGINT, lambda signum, frame: pressed.append(signum))
    try:
        yield pressed
    finally:
        signal.signal(signal.SIGINT, before)


def run_sweep(env: str, base: tuple[str, ...], params: list[Param], out: Path,
              scheduler: str | None = None, workers: int | None = None, resume: bool = False,
              quiet: bool = False, with_pointwise: bool = True, serial: bool = False,
              dask_defaults: bool = False) -> list[dict[str, Any]]:
    """Solve every case not yet in the journal; returns all rows in grid order. Every input
    is checked, and the scheduler reached, before anything is written. serial: the cases one
    after another in this process, without a cluster (the bench's baseline: the same work and
    outputs); dask_defaults: a LocalCluster without QUIET (the bench's comparison)."""
    check_workers(workers)
    out = check_out_dir(out, whole=False)
    check_destinations(out, OUTPUTS)
    check_keys(base, params)
    grid = cases(params)
    digests = check_cases(env, base, grid, with_pointwise)
    journal, table, figure = (out / name for name in OUTPUTS)
    if journal.exists() and not resume:
        raise UserError(f"{journal} exists: pass --resume to continue it, or choose another "
                        f"--out")
    if not journal.exists() and (table.exists() or figure.exists()):
        raise UserError(f"--out {out}: holds {table.name} or {figure.name} but no "
                        f"{journal.name}, so not this sweep's; remove them or choose another "
                        f"folder")
    done = {c: r for c, r in read_journal(journal).items() if c in digests}
    check_resume(journal, done, digests)
    todo = [c for c in grid if case_id(c) not in done]
    prog = Progress("sweep", len(grid), unit="cases", quiet=quiet)
    failures = sum(1 for r in done.values() if not r.get("ok"))
    prog.update(len(done), f", {failures} failed")
    if todo:
        env_abs = str(Path(env).resolve())
        with _solved(env_abs, base, todo, with_pointwise, scheduler, workers, serial,
                     dask_defaults) as rows:
            out.mkdir(parents=True, exist_ok=True)
            # The table and figure of the journal as it was: gone until this run writes its
            # own, so that a run stopped midway leaves none that looks like its answer.
            for stale in (table, figure):  # a link's target: the link is written through
                stale.resolve().unlink(missing_ok=True)
            drop_torn_line(journal)
            for row in rows:
                # The digest of the inputs checked here, unless the worker's own reading of the
                # file (changed meanwhile) differs: then a resume will refuse the row.
                row.setdefault(DIGEST, digests[row["case"]])
                append_journal(journal, row)
                done[row["case"]] = row
                failures += 0 if row.get("ok") else 1
                prog.update(len(done), f", {failures} failed")
    rows = [done[case_id(c)] for c in grid]
    keys = [p.key for p in params]
    # the table and its figure replace the old ones together, or neither does
    with atomic_path(table) as csv_tmp, atomic_path(figure) as png_tmp:
        write_csv(csv_tmp, rows, keys)
        plot(png_tmp, rows, params)
    return rows


@contextlib.contextmanager
def _solved(env: str, base: tuple[str, ...], todo: list[tuple[str, ...]], with_pointwise: bool,
            scheduler: str | None, workers: int | None, serial: bool,
            dask_defaults: bool = False) -> Iterator[Iterator[dict[str, Any]]]:
    """The rows of the cases in ``todo`` as they finish: on the cluster (client_for), closed
    on leaving, or (serial) solved here one after another."""
    if serial:
        yield (solve_case(env, base, c, with_pointwise) for c in todo)
        return
    from distributed import as_completed

    client, cluster = client_for(scheduler, workers, dask_defaults)
    try:
        futures = [client.submit(solve_case, env, base, c, with_pointwise, pure=False,
                                 key=f"case-{i}-{abs(hash(case_id(c)))}")
                   for i, c in enumerate(todo)]
        yield (fut.result() for fut in as_completed(futures))
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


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
