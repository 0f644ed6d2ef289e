"""Atomic output: files are written to a staging directory, then moved into place, summary last."""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

CSV_COLUMNS = ("t", "x", "y", "z", "alpha", "theta1", "d2", "theta3", "theta4", "theta5",
               "tau3", "tau4", "tau5", "fx", "fy", "fz")


def jsonable(obj: Any) -> Any:
    """Plain JSON types; keys starting with '_' (internal arrays) are dropped."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items() if not str(k).startswith("_")}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    return obj


def trajectory_table(t: np.ndarray, X: np.ndarray, Q: np.ndarray, tau: np.ndarray,
                     F: np.ndarray) -> np.ndarray:
    """Rows of the trajectory CSV, columns CSV_COLUMNS."""
    return np.column_stack([t, X.T, Q.T, tau.T, F.T])


def write_csv(path: Path, table: np.ndarray) -> None:
    np.savetxt(path, table, delimiter=",", header=",".join(CSV_COLUMNS), comments="",
               fmt="%.15g")


def read_csv(path: Path) -> dict[str, np.ndarray]:
    """Columns of a trajectory CSV by name."""
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    header = Path(path).read_text().split("\n", 1)[0].split(",")
    return {name: data[:, k] for k, name in enumerate(header)}


class Staging:
    """Collect outputs in a hidden directory next to ``out``; ``commit`` moves them into place."""

    def __init__(self, out: Path):
        self.out = Path(out)
        self.out.parent.mkdir(parents=True, exist_ok=True)
        self.dir = Path(tempfile.mkdtemp(prefix=f".{self.out.name}-", dir=self.out.parent))
        self.names: list[str] = []

    def path(self, name: str) -> Path:
        self.names.append(name)
        return self.dir / name

    def write(self, name: str, writer: Callable[[Path], Any]) -> None:
        writer(self.path(name))

    def json(self, name: str, data: Any) -> None:
        self.path(name).write_text(json.dumps(jsonable(data), indent=2) + "\n")

    def commit(self, last: str = "summary.json") -> list[Path]:
        self.out.mkdir(parents=True, exist_ok=True)
        order = [n for n in self.names if n != last] + [n for n in self.names if n == last]
        for name in order:
            os.replace(self.dir / name, self.out / name)
        self.discard()
        return [self.out / n for n in order]

    def discard(self) -> None:
        shutil.rmtree(self.dir, ignore_errors=True)

    def __enter__(self) -> Staging:
        return self

    def __exit__(self, *exc: object) -> None:
        self.discard()
