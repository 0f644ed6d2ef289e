"""`headscan sweep` input and resume contract, without a cluster: --workers, an unreachable
--scheduler, a journal from other inputs, a torn journal line."""

from __future__ import annotations

import json
import shutil
import socket
import threading
import time

import pytest
from conftest import SHORT

from ocp import cli
from ocp.studies.sweep import (
    DIGEST,
    MAX_CASES,
    Param,
    append_journal,
    case_id,
    cases,
    check_cases,
    drop_torn_line,
    parse_param,
    read_journal,
    solve_case,
)

BASE = tuple(SHORT)
PARAM = "robot.L1=1.2,1.3"


def sweep(root, out, *extra: str, env: str | None = None) -> list[str]:
    args = ["sweep", env or str(root / "environment.toml"), "--out", str(out), "--quiet",
            "--no-pointwise", "--param", PARAM]
    for s in BASE:
        args += ["--set", s]
    return [*args, *extra]


def one_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("headscan: error: "), err
    return err[0]


@pytest.mark.parametrize("workers", ["-2", "0", "100000"])
def test_workers_must_be_a_positive_integer(root, tmp_path, capsys, workers):
    out = tmp_path / "o"
    assert cli.main(sweep(root, out, "--workers", workers)) == 2
    line = one_line(capsys)
    assert f"--workers {workers}: " in line
    assert ("positive integer" if int(workers) < 1 else "at most") in line
    assert not out.exists()


@pytest.mark.parametrize("args", [["--workers", "abc"], ["--no-such-option"]])
def test_a_malformed_command_line_is_one_line(root, tmp_path, capsys, args):
    out = tmp_path / "o"
    with pytest.raises(SystemExit) as exc:
        cli.main(sweep(root, out, *args))
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    # argparse names the sweep subcommand where it can, the whole program for an unknown option
    assert len(err) == 1 and err[0].startswith("headscan"), err
    assert ": error: " in err[0] and args[-1] in err[0]
    assert not out.exists()


@pytest.fixture
def silent_listener():
    """A TCP port that accepts connections and never answers, like a wrong service."""
    server = socket.create_server(("127.0.0.1", 0))
    conns = []

    def accept():
        try:
            while True:
                conns.append(server.accept()[0])
        except OSError:
            pass

    threading.Thread(target=accept, daemon=True).start()
    yield f"tcp://127.0.0.1:{server.getsockname()[1]}"
    server.close()
    for c in conns:
        c.close()


def _closed_port() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp://127.0.0.1:{s.getsockname()[1]}"


@pytest.mark.parametrize("address", ["closed", "silent", "no-port"])
def test_unreachable_scheduler_is_one_line_within_seconds(root, tmp_path, capsys,
                                                          silent_listener, address):
    address = {"closed": _closed_port(), "silent": silent_listener, "no-port": "localhost"
               }.get(address, address)
    out = tmp_path / "o"
    start = time.perf_counter()
    assert cli.main(sweep(root, out, "--scheduler", address)) == 2
    assert time.perf_counter() - start < 8.0
    assert f"--scheduler {address}: " in one_line(capsys)
    assert not out.exists()


@pytest.fixture(scope="module")
def journal_rows(root):
    """Real rows of the two cases, solved in this process (OCP only)."""
    env = str(root / "environment.toml")
    return [solve_case(env, BASE, c, with_pointwise=False) for c in cases(
        [Param("robot.L1", (1.2, 1.3))])]


def _journal(out, rows) -> None:
    out.mkdir(parents=True)
    for row in rows:
        append_journal(out / "sweep.jsonl", row)


def test_rows_carry_the_digest_of_their_inputs(root, journal_rows):
    grid = cases([Param("robot.L1", (1.2, 1.3))])
    digests = check_cases(str(root / "environment.toml"), BASE, grid, with_pointwise=False)
    assert [r[DIGEST] for r in journal_rows] == [digests[case_id(c)] for c in grid]
    assert len(set(digests.values())) == 2


def test_resume_with_the_same_inputs_reuses_the_journal(root, tmp_path, journal_rows):
    out = tmp_path / "o"
    _journal(out, journal_rows)
    assert cli.main(sweep(root, out, "--resume")) == 0  # nothing to solve: no cluster started
    assert len((out / "sweep.csv").read_text().splitlines()) == 3


@pytest.mark.parametrize("change", ["--set", "file", "--no-pointwise"])
def test_resume_refuses_a_journal_of_other_inputs(root, tmp_path, capsys, journal_rows,
                                                  change):
    out = tmp_path / "o"
    _journal(out, journal_rows)
    before = (out / "sweep.jsonl").read_bytes()
    if change == "--set":
        args = sweep(root, out, "--resume", "--set", "robot.payload_mass=3")
    elif change == "file":
        env = tmp_path / "env.toml"
        shutil.copy(root / "environment.toml", env)
        env.write_text(env.read_text().replace("force = 20.0 ", "force = 25.0 "))
        args = sweep(root, out, "--resume", env=str(env))
    else:
        args = [a for a in sweep(root, out, "--resume") if a != "--no-pointwise"]
    assert cli.main(args) == 2
    line = one_line(capsys)
    assert "--resume: " in line and "from other inputs" in line, line
    assert (out / "sweep.jsonl").read_bytes() == before
    assert not (out / "sweep.csv").exists()


def test_a_torn_last_line_is_dropped_not_glued(tmp_path):
    journal = tmp_path / "sweep.jsonl"
    good = {"case": "robot.L1=1.2", "ok": True}
    journal.write_text(json.dumps(good) + "\n" + '{"case": "robot.L1=1.3", "sta')
    # Appending without the repair still starts a fresh line, so the new row survives.
    append_journal(journal, {"case": "robot.L1=1.4", "ok": False})
    assert set(read_journal(journal)) == {"robot.L1=1.2", "robot.L1=1.4"}
    journal.write_text(json.dumps(good) + "\n" + '{"case": "robot.L1=1.3", "sta')
    drop_torn_line(journal)
    assert journal.read_text() == json.dumps(good) + "\n"
    append_journal(journal, {"case": "robot.L1=1.3", "ok": True})
    assert set(read_journal(journal)) == {"robot.L1=1.2", "robot.L1=1.3"}
    lines = journal.read_text().splitlines()
    assert len(lines) == 2 and all(json.loads(x) for x in lines)


def test_journal_garbage_is_ignored(tmp_path):
    journal = tmp_path / "sweep.jsonl"
    journal.write_bytes(b'1\n"x"\n{"no case": 1}\n\xff\xfe\n{"case": "a", "ok": true}\n')
    assert list(read_journal(journal)) == ["a"]


@pytest.mark.parametrize("params", [["robot.L1=1:1.4:1000000000000"],
                                    ["robot.L1=1:1.4:200", "robot.payload_mass=0:3:200"]])
def test_a_grid_beyond_the_case_limit_is_one_line_at_once(root, tmp_path, capsys, params):
    out = tmp_path / "o"
    args = ["sweep", str(root / "environment.toml"), "--out", str(out), "--quiet"]
    for p in params:
        args += ["--param", p]
    t = time.perf_counter()
    assert cli.main(args) == 2
    assert time.perf_counter() - t < 2.0
    assert f"at most {MAX_CASES}" in one_line(capsys)
    assert not out.exists()


def test_a_range_of_whole_numbers_sweeps_an_integer_key():
    assert parse_param("pointwise.max_iter=10:20:3").values == (10, 15, 20)
    assert all(isinstance(v, int) for v in parse_param("pointwise.max_iter=10:20:3").values)
    assert parse_param("robot.L1=1:2:3").values == (1, 1.5, 2)
    assert [type(v) for v in parse_param("pointwise.max_iter=10:20:4").values] == [
        int, float, float, int]
    assert parse_param("robot.L1=1.0:3.0:3").values == (1.0, 2.0, 3.0)
    assert all(isinstance(v, float) for v in parse_param("robot.L1=1.0:3.0:3").values)


@pytest.mark.parametrize("extra, message", [
    (["--param", "robot.L1=1.4,1.5"], "--param robot.L1: given twice"),
    (["--set", "robot.L1=1.25"], "--param robot.L1: also given by --set robot.L1=1.25"),
])
def test_a_key_swept_twice_or_also_set_is_one_line(root, tmp_path, capsys, extra, message):
    """Otherwise one of the two values would be dropped without a word (and the table would
    show the other under both columns)."""
    out = tmp_path / "o"
    assert cli.main(sweep(root, out, *extra)) == 2
    assert message in one_line(capsys)
    assert not out.exists()


@pytest.mark.parametrize("spec", ["0:inf:2", "-inf:1:3", "nan:1:2"])
def test_a_range_with_a_non_finite_end_is_one_line(root, tmp_path, capsys, spec):
    out = tmp_path / "o"
    args = [a if a != PARAM else f"robot.payload_mass={spec}" for a in sweep(root, out)]
    assert cli.main(args) == 2
    assert f"--param robot.payload_mass={spec}: start and stop must be finite" in \
        one_line(capsys)
    assert not out.exists()


@pytest.mark.parametrize("name", ["sweep.csv", "sweep.png"])
def test_a_table_or_figure_without_a_journal_is_kept(root, tmp_path, capsys, name):
    """Without sweep.jsonl a sweep.csv or sweep.png there is not this sweep's: refused, kept."""
    out = tmp_path / "o"
    out.mkdir()
    (out / name).write_text("mine")
    assert cli.main(sweep(root, out)) == 2
    assert "but no sweep.jsonl" in one_line(capsys)
    assert [p.name for p in out.iterdir()] == [name] and (out / name).read_text() == "mine"


def test_the_table_and_figure_are_replaced_together(root, tmp_path, capsys, journal_rows,
                                                    monkeypatch):
    """A figure that cannot be written (a full disk) leaves the table as it was too."""
    import errno

    from ocp.studies import sweep as sweep_mod

    out = tmp_path / "o"
    _journal(out, journal_rows)
    assert cli.main(sweep(root, out, "--resume")) == 0
    before = {n: (out / n).read_bytes() for n in ("sweep.csv", "sweep.png")}
    (out / "sweep.csv").write_text("the old table")

    def full(*_a, **_k):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(sweep_mod, "plot", full)
    assert cli.main(sweep(root, out, "--resume")) == 1
    assert "No space left on device" in one_line(capsys)
    assert (out / "sweep.csv").read_text() == "the old table"
    assert (out / "sweep.png").read_bytes() == before["sweep.png"]
    assert sorted(p.name for p in out.iterdir()) == ["sweep.csv", "sweep.jsonl", "sweep.png"]


@pytest.mark.parametrize("spec, message", [
    ("robot.L1=1.2,1.2", "the value 1.2 twice"),
    ("robot.L1=1.0,1", "the value 1 twice"),
    ("robot.L1=1.2:1.2:3", "the value 1.2 twice"),
    ("robot.L1=1.2,", "an empty value in the list"),
    ("robot.L1=1.2,,1.3", "an empty value in the list"),
])
def test_a_value_twice_or_an_empty_one_is_one_line(root, tmp_path, capsys, spec, message):
    """Two cases of one value could not be told apart in the journal or the table; an empty
    item is a slip of the keyboard, not a value."""
    code = cli.main(["sweep", str(root / "environment.toml"), "--out", str(tmp_path / "o"),
                     "--param", spec, "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and message in err[0], err
    assert not (tmp_path / "o").exists()


def test_list_and_string_values_are_swept_whole():
    assert parse_param("limits.d2=[0, 1.2],[0,1.5]").values == ([0, 1.2], [0, 1.5])
    assert parse_param('ocp.solver="ipopt","auto"').values == ("ipopt", "auto")
    assert parse_param('ocp.solver="a,b"').values == ("a,b",)
    assert parse_param(r'ocp.solver="x\",y",z').values == ('x",y', "z")
    assert parse_param("penetrations.full_head=true,1").values == (True, 1)  # not the same
    assert cases([parse_param("limits.d2=[0, 1.2],[0,1.5]")]) == [("limits.d2=[0, 1.2]",),
                                                                   ("limits.d2=[0, 1.5]",)]


def synthetic_rows(params, ok=True, objective=lambda i: 225.129 + 1e-9 * i):
    """Rows as the journal holds them (no solve): one per case of the grid."""
    rows = []
    for i, case in enumerate(cases(params)):
        row = {"case": case_id(case), "ok": ok, "objective": objective(i),
               **{f"peak_tau{k}": 6.18 + 1e-10 * i for k in (3, 4, 5)}}
        for p, assignment in zip(params, case, strict=True):
            row[p.key] = json.loads(json.dumps(parse_param(assignment).values[0]))
        rows.append(row)
    return rows


@pytest.mark.parametrize("ok", [True, False])
def test_the_figure_takes_any_key_and_values_equal_but_for_rounding(tmp_path, ok):
    """Lists and strings along the axis or in the legend, at their places in --param with their
    TOML as ticks; values equal to 1e-9 drawn flat on an axis at least 2 % wide; with no case
    solved, [0, 1]."""
    import matplotlib.pyplot as plt

    from ocp.studies import sweep

    params = [parse_param('ocp.solver="ipopt","auto"'), parse_param("limits.d2=[0,1.2],[0,1.5]")]
    axes = []
    show = plt.Figure.savefig

    def keep(fig, *args, **kw):
        axes.extend(fig.axes)
        return show(fig, *args, **kw)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(plt.Figure, "savefig", keep)
        sweep.plot(tmp_path / "s.png", synthetic_rows(params, ok), params)
    assert (tmp_path / "s.png").read_bytes()[:4] == b"\x89PNG"
    assert len(axes) == 2
    for ax, value in zip(axes, (225.129, 6.18), strict=True):  # the criterion, the peak
        assert [t.get_text() for t in ax.get_xticklabels()] == ['"ipopt"', '"auto"']
        lo, hi = ax.get_ylim()
        if ok:
            assert lo < value < hi and hi - lo >= 0.0199 * value
        else:
            assert (lo, hi) == (0.0, 1.0)


def test_a_ctrl_c_while_the_workers_start_is_taken_once_they_are_up(monkeypatch):
    """The workers are forked with a SIGINT handler that only marks the time (so they ignore a
    Ctrl-C of the process group); the sweep's process raises it after, with the cluster
    closed, and its own handler is back."""
    import os
    import signal

    import distributed

    from ocp.studies import sweep

    closed = []

    class Starting:
        def __init__(self, **kw):
            os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C in the middle of the start

        def close(self):
            closed.append(True)

    monkeypatch.setattr(distributed, "LocalCluster", Starting)
    before = signal.getsignal(signal.SIGINT)
    with pytest.raises(KeyboardInterrupt):
        sweep.client_for(None, 1)
    assert closed == [True] and signal.getsignal(signal.SIGINT) is before
