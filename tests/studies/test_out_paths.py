"""Every command that writes refuses an --out it cannot write before any work, in one line
with exit 2, and leaves nothing behind (ocp.base.files.check_out_dir, check_out_file); a
symlinked --out is written through; the system refusing a write midway is one line too."""

from __future__ import annotations

import errno
import json
import os
import socket
import time
from pathlib import Path

import pytest
from conftest import SHORT

from ocp import cli
from ocp.base import files
from ocp.base.errors import UserError

#: [s] a refusal comes before the work: well under one solve of the default scenario.
BEFORE_WORK_S = 5.0


def command(name: str, root: Path, out: str) -> list[str]:
    env = str(root / "environment.toml")
    sets = [x for s in SHORT for x in ("--set", s)]
    return {
        "solve": ["solve", env, "--out", out, "--quiet", "--no-figures", *sets],
        "view": ["view", env, "--out", out, "--quiet", *sets],
        "sweep": ["sweep", env, "--out", out, "--quiet", "--no-pointwise",
                  "--param", "robot.L1=1.2,1.3", *sets],
        "bench": ["bench", env, "--quick", "--quiet", "--out", out],
        "codegen": ["codegen", env, "--out", out],
        "derive": ["derive", "--out", out],
    }[name]


#: Commands whose --out is a folder, and the one whose --out is a file.
FOLDERS = ("solve", "view", "sweep", "codegen", "derive")


@pytest.fixture
def a_file(tmp_path) -> Path:
    path = tmp_path / "afile"
    path.write_text("mine")
    return path


@pytest.mark.parametrize("name", [*FOLDERS, "bench"])
@pytest.mark.parametrize("where", ["under a file", "in /proc", "a folder for a file"])
def test_an_unwritable_out_is_one_line_before_any_work(root, tmp_path, a_file, capsys, name,
                                                       where):
    out = {"under a file": str(a_file / "sub"), "in /proc": "/proc/headscan-out",
           "a folder for a file": str(tmp_path)}[where]
    if where == "a folder for a file" and name != "bench":
        out = str(a_file)  # a folder command given a file
    before = sorted(p.name for p in tmp_path.iterdir())
    t = time.perf_counter()
    assert cli.main(command(name, root, out)) == 2
    assert time.perf_counter() - t < BEFORE_WORK_S
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("headscan: error: --out "), err
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    assert a_file.read_text() == "mine"


def test_the_current_folder_is_refused_where_a_run_replaces_its_folder(root, tmp_path, capsys,
                                                                       monkeypatch):
    monkeypatch.chdir(tmp_path)
    for out in (".", str(tmp_path.parent)):
        assert cli.main(command("solve", root, out)) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "current directory" in err[0], err
    assert not any(tmp_path.iterdir())


def test_a_symlinked_out_is_written_through(root, tmp_path, capsys):
    real, link = tmp_path / "real", tmp_path / "link"
    assert cli.main([*command("solve", root, str(real)), "--method", "intuitive"]) == 0
    link.symlink_to(real)
    args = [*command("solve", root, str(link)), "--method", "intuitive",
            "--set", "robot.payload_mass=2"]
    assert cli.main(args) == 0
    assert link.is_symlink() and link.resolve() == real
    assert json.loads((real / "summary.json").read_text())["case"] == "payload 2 kg"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link", "real"]


def test_the_out_checks_resolve_and_probe(tmp_path, a_file):
    assert files.check_out_dir(tmp_path / "new" / "deeper") == tmp_path / "new" / "deeper"
    assert not (tmp_path / "new").exists()          # checked, not made
    link = tmp_path / "l"
    link.symlink_to(tmp_path / "new")
    assert files.check_out_dir(link) == tmp_path / "new"
    assert files.check_out_file(tmp_path / "x" / "b.json") == tmp_path / "x" / "b.json"
    for bad in (a_file, a_file / "sub"):
        with pytest.raises(UserError, match="not a directory"):
            files.check_out_dir(bad)
    with pytest.raises(UserError, match="is a directory"):
        files.check_out_file(tmp_path)
    assert files.check_out_dir(Path("."), whole=False) == Path(".").resolve()
    assert not list(tmp_path.glob(".headscan-probe-*"))


def test_the_system_refusing_a_write_is_one_line(root, tmp_path, capsys, monkeypatch):
    def full(*_a, **_k):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(files.Staging, "commit", full)
    assert cli.main([*command("solve", root, str(tmp_path / "o")), "--method",
                     "intuitive"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"headscan: error: --out {tmp_path / 'o'}: No space left on device"]
    assert not (tmp_path / "o").exists()
    assert not list(tmp_path.glob(".o.*"))


@pytest.mark.parametrize("kind", ["fifo", "socket"])
def test_a_special_file_as_out_is_refused_and_kept(root, tmp_path, capsys, kind):
    """A FIFO or a socket (as a device, which a test must not risk) named as an output file
    (urdf, bench) is refused in one line and left as it is: a rename over it would replace it
    with a regular file."""
    target = tmp_path / kind
    if kind == "fifo":
        os.mkfifo(target)
    else:
        sock = socket.socket(socket.AF_UNIX)
        sock.bind(str(target))
        sock.close()
    for args in (["urdf", str(root / "environment.toml")], command("bench", root, "")[:-2]):
        assert cli.main([*args, "--out", str(target)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "not a regular file" in err[0], err
        assert target.exists() and not target.is_file()
    with pytest.raises(UserError, match="not a regular file"):
        files.write_text(target, "x")
    assert target.exists() and not target.is_file()


#: A command's marker, where it writes its names only into a folder it wrote before.
MARKERS = {"codegen": ".headscan-codegen", "derive": ".headscan-derive"}


@pytest.mark.parametrize("name", ["view", "sweep", "codegen", "derive"])
@pytest.mark.parametrize("kind", ["folder", "fifo"])
def test_an_output_name_taken_by_a_folder_is_refused_before_any_work(root, tmp_path, capsys,
                                                                     name, kind):
    """In a folder that a command writes into (view, sweep, codegen, derive), one of its file
    names being a folder or a FIFO (which a write would wait on for ever) is refused in one
    line before any work, and the folder is left as it was."""
    out = tmp_path / "o"
    out.mkdir()
    taken = {"view": "view.png", "sweep": "sweep.csv", "codegen": "Makefile",
             "derive": "headscan_model.h"}[name]
    if kind == "folder":
        (out / taken).mkdir()
    else:
        os.mkfifo(out / taken)
    marker = MARKERS.get(name)
    if marker:
        (out / marker).write_text("")
    t = time.perf_counter()
    assert cli.main(command(name, root, str(out))) == 2
    assert time.perf_counter() - t < BEFORE_WORK_S
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"headscan: error: --out {out}: "), err
    assert str(out / taken) in err[0]
    assert ("is a directory" if kind == "folder" else "not a regular file") in err[0]
    assert sorted(p.name for p in out.iterdir()) == sorted([taken, *([marker] if marker
                                                                     else [])])
    assert [p.name for p in tmp_path.iterdir()] == ["o"]


@pytest.mark.parametrize("name", ["codegen", "derive"])
def test_a_users_own_file_of_a_generated_name_is_refused_and_kept(root, tmp_path, capsys, name):
    """A folder codegen (derive) never wrote that holds a file of one of its names (a
    project's own Makefile, model.py): refused in one line before any work, the file kept."""
    out = tmp_path / "proj"
    out.mkdir()
    own = {"codegen": "Makefile", "derive": "model.py"}[name]
    (out / own).write_text("mine")
    t = time.perf_counter()
    assert cli.main(command(name, root, str(out))) == 2
    assert time.perf_counter() - t < BEFORE_WORK_S
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"holds {own}, not written by headscan {name}" in err[0], err
    assert [p.name for p in out.iterdir()] == [own] and (out / own).read_text() == "mine"


def test_symlinked_files_and_loops(tmp_path, capsys):
    """A symlinked output file is written through (files.atomic_path), the link kept; a
    symlink loop as --out is one line."""
    target, link = tmp_path / "real.json", tmp_path / "link.json"
    target.write_text("old")
    link.symlink_to(target)
    files.write_text(files.check_out_file(link), "new")
    assert link.is_symlink() and target.read_text() == "new"
    loop = tmp_path / "loop"
    loop.symlink_to(loop)
    for check in (files.check_out_dir, files.check_out_file):
        with pytest.raises(UserError, match="symlink loop"):
            check(loop)


def test_an_empty_out_is_one_line(root, capsys):
    for name in ("solve", "view", "sweep"):
        assert cli.main(command(name, root, "")) == 2
        assert capsys.readouterr().err.strip() == (
            "headscan: error: --out is empty: name the folder or file to write")


def test_an_existing_folder_is_not_touched_by_the_probe(root, tmp_path, capsys):
    """The writability probe of a run that replaces its folder goes beside it: a folder it
    then refuses keeps its modification time."""
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep me")
    os.utime(mine, (1_000_000_000, 1_000_000_000))
    assert cli.main(command("solve", root, str(mine))) == 2
    assert "not a headscan output folder" in capsys.readouterr().err
    assert mine.stat().st_mtime == 1_000_000_000


def test_derive_writes_its_files_and_its_marker_and_may_write_there_again(tmp_path, capsys,
                                                                          monkeypatch):
    """The writing of `headscan derive --out` (the derivation itself stubbed by the committed
    files, which tests/symbolic/test_generated.py holds to a fresh derivation)."""
    from symbolic import codegen

    committed = {n: (codegen.GENERATED / n).read_text() for n in codegen.GENERATED_NAMES}
    monkeypatch.setattr(codegen, "derive", lambda: dict(committed))
    out = tmp_path / "gen"
    for _ in range(2):
        assert cli.main(["derive", "--out", str(out)]) == 0
        printed = capsys.readouterr().out.split()
        assert sorted(Path(p).name for p in printed) == sorted([*committed, MARKERS["derive"]])
        assert {n: (out / n).read_text() for n in committed} == committed
    assert [p.name for p in tmp_path.iterdir()] == ["gen"]  # no staging folder left
    # a generated file linked elsewhere is written through, the link kept
    elsewhere = tmp_path / "model_elsewhere.py"
    elsewhere.write_text("old")
    (out / "model.py").unlink()
    (out / "model.py").symlink_to(elsewhere)
    assert cli.main(["derive", "--out", str(out)]) == 0
    assert (out / "model.py").is_symlink() and elsewhere.read_text() == committed["model.py"]


@pytest.mark.parametrize("extra", [[], ["--json"]])
def test_a_reader_that_went_away_ends_the_command_as_sigpipe_would(root, extra):
    """`headscan points | true`: the pipe closed before the table is printed ends the command
    with status 141 (128 + SIGPIPE), as a shell tool, and no traceback; the short table
    (buffered until the exit where stdout is not unbuffered) and the long one alike."""
    import signal
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
    proc = subprocess.Popen([sys.executable, "-m", "ocp.cli", "points", *extra], cwd=root,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    proc.stdout.close()  # the reader is gone before the first line
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 128 + signal.SIGPIPE, err
    assert "Traceback" not in err and "Exception ignored" not in err, err
