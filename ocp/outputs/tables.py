"""The trajectory CSV: one row per sample, the columns named in CSV_COLUMNS."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

CSV_COLUMNS = ("t", "x", "y", "z", "alpha", "theta1", "d2", "theta3", "theta4", "theta5",
               "tau3", "tau4", "tau5", "fx", "fy", "fz", "clearance")
#: Each column's unit (the names are the report's; summary.json's "units" repeats these).
CSV_UNITS = {"t": "s", "x": "m", "y": "m", "z": "m", "alpha": "rad", "theta1": "rad",
             "d2": "m", "theta3": "rad", "theta4": "rad", "theta5": "rad", "tau3": "N m",
             "tau4": "N m", "tau5": "N m", "fx": "N", "fy": "N", "fz": "N", "clearance": "m"}


def trajectory_table(t: np.ndarray, X: np.ndarray, Q: np.ndarray, tau: np.ndarray,
                     F: np.ndarray, clearance: np.ndarray) -> np.ndarray:
    """Rows of the trajectory CSV, columns CSV_COLUMNS (clearance: the least of joints 3-5 [m])."""
    return np.column_stack([t, X.T, Q.T, tau.T, F.T, clearance])


def format_rows(block: np.ndarray) -> list[str]:
    """Each row of block (rows, cols) as np.savetxt writes it (fmt "%.15g", comma-separated),
    without its newline: formatted in one operation rather than row by row (20 % faster)."""
    rows, cols = block.shape
    if rows == 0:
        return []
    line = ",".join(["%.15g"] * cols)
    return ((line + "\n") * rows % tuple(block.ravel().tolist())).split("\n")[:-1]


def _write_rows(path: Path, rows: list[str]) -> None:
    with open(path, "w") as out:
        out.write(",".join(CSV_COLUMNS) + "\n")
        out.write("".join(r + "\n" for r in rows))


def write_csv(path: Path, table: np.ndarray) -> None:
    """The table with its header, every value to 15 significant digits: np.savetxt's text."""
    _write_rows(path, format_rows(table))


@dataclass(frozen=True)
class SharedColumns:
    """The columns every method's trajectory CSV shares, formatted once: t and X; F."""

    task: list[str]   # t, x, y, z, alpha
    force: list[str]  # fx, fy, fz


def shared_columns(t: np.ndarray, X: np.ndarray, F: np.ndarray) -> SharedColumns:
    """The trajectory's columns of the CSV (a third of the formatting of three methods)."""
    return SharedColumns(format_rows(np.column_stack([t, X.T])), format_rows(F.T))


def write_trajectory_csv(path: Path, shared: SharedColumns, Q: np.ndarray, tau: np.ndarray,
                         clearance: np.ndarray) -> None:
    """write_csv of trajectory_table, with the shared columns already formatted."""
    joints = format_rows(np.column_stack([Q.T, tau.T]))
    least = format_rows(clearance[:, None])
    _write_rows(path, [",".join(r) for r in zip(shared.task, joints, shared.force, least,
                                                strict=True)])


def read_csv(path: Path) -> dict[str, np.ndarray]:
    """Columns of a trajectory CSV by name."""
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    header = Path(path).read_text().split("\n", 1)[0].split(",")
    return {name: data[:, k] for k, name in enumerate(header)}
