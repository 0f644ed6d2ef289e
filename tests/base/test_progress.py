"""Progress lines: the last one once, however often the caller reports the end."""

from __future__ import annotations

from ocp.base.progress import Progress


def test_the_last_line_is_printed_once(capsys):
    prog = Progress("pointwise (c)", 3)
    prog.update(1)        # within the first half second: not printed
    prog.update(3)
    prog.update(3)        # the driver and its caller both report the end
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("pointwise (c): 3/3 samples"), err


def test_quiet_prints_nothing(capsys):
    prog = Progress("x", 2, quiet=True)
    prog.update(2)
    prog.note("a note")
    assert capsys.readouterr().err == ""
