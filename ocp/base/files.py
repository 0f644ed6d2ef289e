"""Writing files so that a reader never sees half of one: the one home of atomic output.

A single file is written next to its destination and renamed over it. A run's output folder is
built aside and swapped in whole (``Staging``), so it always holds exactly one run: a kill
leaves either the old folder or the new one, and the staging folders that killed runs leave
behind are removed by the next run.
"""

from __future__ import annotations

import contextlib
import ctypes
import fnmatch
import json
import math
import os
import shutil
import tempfile
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from ocp.base.errors import UserError

#: Marks a folder as a headscan output folder, so a swap never replaces anything else; it lists
#: the names the run wrote, so that a file put there since is never swapped away with the run.
MARKER = ".headscan-output"
MARKER_TEXT = "written by headscan; the folder is replaced whole\n"
#: What a folder written before the marker listed its names may hold (a summary.json, the
#: trajectories and figures of `headscan solve`): anything else there is the user's.
UNLISTED_OUTPUTS = (MARKER, "summary.json", "trajectory_*.csv", "*.png")
#: What a file browser leaves in a folder it showed, no user's work: a run's folder holding
#: one stays a run's folder.
BROWSER_LEFTOVERS = (".DS_Store", "Thumbs.db", "desktop.ini")


def jsonable(obj: Any) -> Any:
    """Plain, strict JSON types: keys starting with '_' (internal arrays) are dropped and
    non-finite floats become None."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items() if not str(k).startswith("_")}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, bool | np.bool_):
        return bool(obj)
    if isinstance(obj, int | np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        return float(obj) if math.isfinite(obj) else None
    return obj


def json_text(data: Any) -> str:
    """data as strict JSON (no NaN or Infinity), indented, with a final newline."""
    return json.dumps(jsonable(data), indent=2, allow_nan=False) + "\n"


@contextlib.contextmanager
def atomic_path(path: Path, mode: int = 0o644) -> Iterator[Path]:
    """A temporary path next to ``path``; renamed over ``path`` when the block succeeds and
    removed when it fails."""
    path = Path(path)
    if path.is_symlink():  # written through to the link's target, the link kept
        path = path.resolve()
    if _special(path):  # a rename would replace a device, FIFO, socket or folder
        raise UserError(f"{path}: exists and is not a regular file; not replaced")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}-", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_text(path: Path, text: str | bytes) -> None:
    """Write text (or bytes) to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(text.encode() if isinstance(text, str) else text)


def write_json(path: Path, data: Any) -> None:
    """Write data as strict JSON to ``path`` atomically."""
    write_text(path, json_text(data))


def _nearest_existing(path: Path) -> Path:
    parent = path
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    return parent


def _probe_writable(folder: Path, flag: str, path: Path) -> None:
    """UserError unless a file can be made in ``folder`` (made and removed at once: /proc,
    a read-only mount or a full disk refuse it here, before any work)."""
    try:
        fd, tmp = tempfile.mkstemp(prefix=".headscan-probe-", dir=folder)
        os.close(fd)
        os.unlink(tmp)
    except OSError as exc:
        raise UserError(f"{flag} {path}: cannot write in {folder}: {exc.strerror}") from None


def check_out_dir(out: Path, flag: str = "--out", whole: bool = True) -> Path:
    """Before any work: ``out`` can become (or is) an output directory. Not a file, nor under
    one; where a run replaces it whole, not the current directory or one above it; its
    nearest existing folder writable. Returns out with any symlink resolved: a run writes
    through a link to its target."""
    out = Path(out)
    if out.is_symlink() or out.exists():
        out = _resolved(out, flag)
    if out.exists() and not out.is_dir():
        raise UserError(f"{flag} {out}: exists and is not a directory")
    here = Path.cwd().resolve()
    if whole and out.exists() and (out == here or out in here.parents):
        raise UserError(f"{flag} {out}: is the current directory or one above it, which a "
                        f"run would replace whole; name a folder inside it")
    parent = _nearest_existing(out)
    if not parent.is_dir():
        raise UserError(f"{flag} {out}: {parent} is not a directory")
    # A run that replaces the folder writes beside it, not in it: the probe leaves an existing
    # folder (perhaps one a later check refuses) untouched.
    _probe_writable(_nearest_existing(out.parent) if whole else parent, flag, out)
    return out


def _resolved(path: Path, flag: str) -> Path:
    try:
        return path.resolve()
    except (RuntimeError, OSError):  # a symlink loop (RuntimeError on Python 3.11)
        raise UserError(f"{flag} {path}: a symlink loop") from None


def check_out_file(path: Path, flag: str = "--out") -> Path:
    """Before any work: ``path`` can be written as a file (not a directory, its folder existing
    or creatable, and writable)."""
    path = Path(path)
    if path.is_symlink():
        path = _resolved(path, flag)
    kind = _special(path)
    if kind == "a directory":
        raise UserError(f"{flag} {path}: is a directory, expected a file name")
    if kind:
        raise UserError(f"{flag} {path}: exists and is not a regular file (a device, FIFO or "
                        f"socket), which a write would replace")
    parent = _nearest_existing(path.parent)
    if not parent.is_dir():
        raise UserError(f"{flag} {path}: {parent} is not a directory")
    _probe_writable(parent, flag, path)
    return path


def _special(path: Path) -> str | None:
    """What ``path`` (a link followed) is where it exists and is not a regular file: "a
    directory" or "not a regular file" (a device, FIFO or socket); None otherwise."""
    if not path.exists() or path.is_file():
        return None
    return "a directory" if path.is_dir() else "not a regular file"


def check_destinations(folder: Path, names: Iterable[str], flag: str = "--out") -> None:
    """Before any work: every name in ``folder`` is absent or a regular file (or a link to one).
    A folder, device, FIFO or socket there would be replaced, or stop the run midway."""
    for name in names:
        path = folder / name
        if path.is_symlink():
            path = _resolved(path, flag)
        kind = _special(path)
        if kind:
            raise UserError(f"{flag} {folder}: {path} is {kind}; remove it or choose another "
                            f"folder")


def check_names_ours(out: Path, names: Iterable[str], marker: str, command: str) -> None:
    """UserError where the folder ``out`` holds a file of one of ``names`` although
    ``command``, which writes them, never wrote there (no ``marker`` file): a user's own
    (a project's Makefile, a model.py), which a copy would replace."""
    if not out.is_dir() or (out / marker).exists():
        return
    mine = [n for n in names if (out / n).exists() or (out / n).is_symlink()]
    if mine:
        raise UserError(f"--out {out}: holds {', '.join(mine)}, not written by headscan "
                        f"{command} (no {marker}), which its files would replace; choose "
                        f"another folder or remove them")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _exchange(a: Path, b: Path) -> bool:
    """Swap two directories in one step (Linux renameat2 RENAME_EXCHANGE); False if unsupported."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    rc = renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange)
    return rc == 0


class Staging:
    """A run's output folder, built in a hidden sibling and committed whole.

    ``commit()`` swaps the staged folder in for ``out`` (one atomic exchange where the system
    has it, else two renames with a staged copy that the next run cleans up). ``merge=True``
    moves the files in one by one instead, for folders that hold other things too (results/).
    """

    def __init__(self, out: Path, merge: bool = False):
        self.out, self.merge = check_out_dir(Path(out), whole=not merge), merge
        if not merge and self.out.is_dir():
            check_replaceable(self.out)
        try:
            self.out.parent.mkdir(parents=True, exist_ok=True)
            clean_stale(self.out)
            self.dir = Path(tempfile.mkdtemp(prefix=f".{self.out.name}.staging.{os.getpid()}.",
                                             dir=self.out.parent))
        except OSError as exc:
            raise UserError(f"--out {self.out}: cannot write: {exc.strerror}") from None
        self.names: list[str] = []

    def path(self, name: str) -> Path:
        """Where to write ``name`` inside the staged folder."""
        if name not in self.names:
            self.names.append(name)
        return self.dir / name

    def write(self, name: str, writer: Callable[[Path], Any]) -> None:
        writer(self.path(name))

    def json(self, name: str, data: Any) -> None:
        self.path(name).write_text(json_text(data))

    def commit(self) -> list[Path]:
        """Put the staged files in place; returns their final paths."""
        if self.merge:
            check_destinations(self.out, self.names)  # all of them before any is moved in
            self.out.mkdir(parents=True, exist_ok=True)
            for name in self.names:
                dest = self.out / name
                if dest.is_symlink():  # written through to the link's target, the link kept
                    with atomic_path(dest) as tmp:
                        shutil.copyfile(self.dir / name, tmp)
                else:
                    os.replace(self.dir / name, dest)
            self.discard()
            return [self.out / n for n in self.names]
        if self.out.is_dir():
            # again: a file put there while the run worked is not swapped away with the folder
            check_replaceable(self.out)
        (self.dir / MARKER).write_text(MARKER_TEXT + "".join(f"{n}\n" for n in self.names))
        os.chmod(self.dir, 0o777 & ~_umask())
        if not self.out.exists():
            os.rename(self.dir, self.out)
        elif _exchange(self.dir, self.out):
            self.discard()          # self.dir now holds the previous run
        else:
            old = self.dir.with_name(self.dir.name.replace(".staging.", ".old.", 1))
            os.rename(self.out, old)
            os.rename(self.dir, self.out)
            shutil.rmtree(old, ignore_errors=True)
        return [self.out / n for n in self.names]

    def discard(self) -> None:
        shutil.rmtree(self.dir, ignore_errors=True)

    def __enter__(self) -> Staging:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.dir.exists():
            self.discard()


def foreign_entries(path: Path) -> list[str] | None:
    """The entries of the folder ``path`` that no headscan run wrote there ([] for an empty
    folder or one holding a run alone), or None where no run wrote it (no MARKER, nor a
    summary.json of a run from before the marker): what a swap of the folder would destroy."""
    names = sorted(p.name for p in path.iterdir() if p.name not in BROWSER_LEFTOVERS)
    marker = path / MARKER
    if marker.is_file():
        text = marker.read_text(errors="replace")
        listed = text[len(MARKER_TEXT):].splitlines() if text.startswith(MARKER_TEXT) else []
        if listed:
            return [n for n in names if n != MARKER and n not in listed]
    elif names and "summary.json" not in names:
        return None
    return [n for n in names if not any(fnmatch.fnmatchcase(n, g) for g in UNLISTED_OUTPUTS)
            or not (path / n).is_file()]


def check_replaceable(out: Path) -> None:
    """UserError unless the existing folder ``out`` may be replaced whole: empty or a headscan
    run's alone (foreign_entries), and writable (a folder made read-only is not replaced)."""
    foreign = foreign_entries(out)
    if foreign is None:
        raise UserError(f"--out {out}: exists and is not a headscan output folder (no "
                        f"{MARKER} or summary.json); choose a new or empty folder")
    if foreign:
        shown = ", ".join(foreign[:3]) + (f" and {len(foreign) - 3} more" if len(foreign) > 3
                                          else "")
        raise UserError(f"--out {out}: holds {shown}, which no headscan run wrote there and a "
                        f"run would replace with the folder; move them or choose another folder")
    if not os.access(out, os.W_OK | os.X_OK):
        raise UserError(f"--out {out}: cannot write in {out}: Permission denied")


def clean_stale(out: Path) -> None:
    """Remove the staging folders of ``out`` left by runs that no longer exist."""
    for kind in ("staging", "old"):
        for d in out.parent.glob(f".{out.name}.{kind}.*"):
            pid = d.name.split(".")[-2]
            if pid.isdigit() and not _alive(int(pid)):
                shutil.rmtree(d, ignore_errors=True)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
