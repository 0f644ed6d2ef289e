"""A run's folder is replaced whole only where it holds that run alone: never a user's file."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ocp.base import files
from ocp.base.errors import UserError
from ocp.base.files import MARKER, MARKER_TEXT, Staging, check_replaceable

RUN = ["summary.json", "trajectory_ocp.csv", "ocp_d2.png"]
names = st.sets(st.sampled_from(["thesis.tex", "my.toml", "notes", "trajectory_x.csv",
                                 "view.png", "Makefile", "summary.json.bak", ".hidden"]),
                max_size=4)


def run_folder(out, written=RUN):
    with Staging(out) as stage:
        for n in written:
            stage.path(n).write_text(n)
        stage.commit()
    return out


def snapshot(folder):
    return {p.name: p.read_text() if p.is_file() else None for p in folder.iterdir()}


@settings(max_examples=30, deadline=None)
@given(extra=names, subset=st.sets(st.sampled_from(RUN)))
def test_a_run_folder_is_replaced_only_with_no_file_put_there_since(tmp_path_factory, extra,
                                                                      subset):
    """Whatever the run wrote, and whatever was put beside it since: refused, and untouched,
    exactly where something the run did not write is there (a folder counts too)."""
    out = run_folder(tmp_path_factory.mktemp("f") / "out")
    for n in subset:
        (out / n).unlink()
    for n in extra:
        if n == "notes":
            (out / n).mkdir()
        else:
            (out / n).write_text("mine")
    before = snapshot(out)
    if extra:
        with pytest.raises(UserError, match="which no headscan run wrote there"):
            Staging(out)
        assert snapshot(out) == before
    else:
        run_folder(out, ["summary.json"])
        assert sorted(p.name for p in out.iterdir()) == [MARKER, "summary.json"]


@pytest.mark.parametrize("legacy", ["marker", "summary"])
def test_a_folder_from_before_the_list_may_hold_a_runs_outputs_alone(tmp_path, legacy):
    """A folder whose marker lists no names (or a summary.json without a marker, from before
    the marker) is replaced where it holds only what a solve writes, refused otherwise."""
    out = tmp_path / "old"
    out.mkdir()
    (out / "summary.json").write_text("{}")
    (out / "trajectory_ocp.csv").write_text("t")
    (out / "ocp_d2.png").write_text("png")
    if legacy == "marker":
        (out / MARKER).write_text(MARKER_TEXT)
    check_replaceable(out)
    (out / "thesis.tex").write_text("mine")
    with pytest.raises(UserError, match=r"holds thesis\.tex"):
        check_replaceable(out)
    (out / "thesis.tex").unlink()
    (out / "figs").mkdir()
    with pytest.raises(UserError, match="holds figs"):
        check_replaceable(out)


def test_a_folder_no_run_wrote_is_refused(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    with pytest.raises(UserError, match="is not a headscan output folder"):
        check_replaceable(out)
    (out / "notes.txt").unlink()
    check_replaceable(out)  # empty


def test_a_folder_without_write_permission_is_refused_untouched(tmp_path, monkeypatch):
    """Made read-only by its owner: the swap (which needs only the parent) would replace it.
    Root may write anywhere, so the permission is what os.access reports, as for any user."""
    out = run_folder(tmp_path / "out")
    before = snapshot(out), out.stat().st_ino
    monkeypatch.setattr(files.os, "access", lambda path, mode: path != out)
    with pytest.raises(UserError, match="Permission denied"):
        Staging(out)
    assert (snapshot(out), out.stat().st_ino) == before
    monkeypatch.undo()
    run_folder(out)


def test_a_file_put_in_the_folder_while_the_run_works_is_kept(tmp_path):
    """Checked again as the run commits: refused, the staged run discarded, the file kept."""
    out = run_folder(tmp_path / "out")
    with Staging(out) as stage:
        stage.path("summary.json").write_text("{}")
        (out / "thesis.tex").write_text("mine")
        with pytest.raises(UserError, match=r"holds thesis\.tex"):
            stage.commit()
    assert (out / "thesis.tex").read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no staging folder left


def test_a_file_browsers_leftovers_do_not_make_a_run_folder_the_users(tmp_path):
    out = run_folder(tmp_path / "out")
    (out / ".DS_Store").write_bytes(b"\0")
    (out / "Thumbs.db").write_bytes(b"\0")
    check_replaceable(out)
    run_folder(out)
    assert not (out / ".DS_Store").exists()


def test_a_merge_writes_through_a_symlinked_file_and_keeps_the_link(tmp_path):
    """As a single file's write does (atomic_path): the link's target gets the new text."""
    elsewhere = tmp_path / "elsewhere.txt"
    elsewhere.write_text("old")
    out = tmp_path / "shared"
    out.mkdir()
    (out / "view.png").symlink_to(elsewhere)
    with Staging(out, merge=True) as stage:
        stage.path("view.png").write_text("new")
        stage.path("view.png")  # named twice: listed once
        assert stage.commit() == [out / "view.png"]
    assert (out / "view.png").is_symlink() and elsewhere.read_text() == "new"
