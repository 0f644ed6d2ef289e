"""``headscan codegen``: the generated C library, copied out for a user's own build.

The library is the generated expressions (symbolic/generated/headscan_model.c/h), the
hand-written API, Makefile, example program and README (ocp/model/c/), plus ``example_data.h``:
the example's numbers (model parameters, the first penetration's task, the intuitive d2 and the
contact force) written from a scenario with full precision.
"""

from __future__ import annotations

import math
import shutil
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ocp.base.errors import UserError
from ocp.base.files import Staging, check_destinations, check_names_ours
from ocp.model.clib import HANDWRITTEN, HEADERS, SOURCES
from symbolic.generated import PARAM_NAMES

if TYPE_CHECKING:
    import argparse

    from ocp.base.scenario import Scenario

EXAMPLE_DATA = "example_data.h"
#: What ``headscan codegen`` writes: the sources from their two homes, the build files, and the
#: example's data from the scenario.
LIBRARY_FILES = (*SOURCES, *HEADERS, *((HANDWRITTEN, n) for n in ("Makefile", "example.c",
                                                                  "README.md")),
                 (None, EXAMPLE_DATA))
LIBRARY_NAMES = tuple(name for _, name in LIBRARY_FILES)
#: Marks a folder that codegen wrote: its library files may be replaced by the next run.
MARKER = ".headscan-codegen"

_UNITS = {"L": "m", "m": "kg", "c": "m", "M": "kg"}


def _c_double(x: float) -> str:
    """x as a C double literal that reads back exactly (%.17g)."""
    x = float(x)
    if not math.isfinite(x):
        raise ValueError(f"cannot write the non-finite value {x} into example_data.h")
    return f"{x:.17g}"


def _array(name: str, size: str, values: Sequence[float], comments: Sequence[str]) -> list[str]:
    lines = [f"static const double {name}[{size}] = {{"]
    for v, c in zip(values, comments, strict=True):
        lines.append(f"    {_c_double(v) + ',':<26} /* {c} */")
    return [*lines, "};"]


def example_inputs(scenario: Scenario) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
    """example.c's p, X of penetration 0, its intuitive d2 (eq. 29) and F (eq. 16)."""
    from ocp.methods.intuitive import intuitive_d2
    from ocp.task.head import contact_force, penetrations

    pen = penetrations(scenario)[0]
    return (scenario.robot.params(), pen.X, float(intuitive_d2(pen.X)),
            contact_force(scenario.task.force, pen.axis))


def example_unreachable(scenario: Scenario) -> str | None:
    """Why example.c would exit 1 with this scenario (its pose unreachable on branch [1, 1],
    or its torques not finite), or None where it prints the torques."""
    from ocp.model.poses import poses, torques

    p, X, d2, F = example_inputs(scenario)
    Q, c4 = poses(np.asarray(X, float), np.asarray(d2), (1, 1), p)
    if not abs(float(c4)) <= 1.0 or not np.isfinite(Q).all():
        return (f"penetration 0 is not reachable at its intuitive d2 = {d2:.4g} m on branch "
                f"[1, 1] (|c4| = {abs(float(c4)):.3g} > 1)")
    if not np.isfinite(torques(Q[:, None], np.asarray(F, float)[:, None], p)).all():
        return "the torques at penetration 0 are not finite"
    return None


def example_header(scenario: Scenario, overrides: Sequence[str] = ()) -> str:
    """example_data.h: p, X of penetration 0, the intuitive d2 (eq. 29) and F, for example.c."""
    p, X, d2, F = example_inputs(scenario)
    source = Path(scenario.source).name
    if overrides:
        source += " with " + ", ".join(f"--set {o}" for o in overrides)
    out = [
        "/* Written by `headscan codegen` from a scenario; do not edit.",
        f" * The numbers of example.c, from {source}:",
        " * the first penetration, its intuitive d2 = sqrt(x^2 + y^2) (report eq. 29) and the",
        " * contact force F = -f_reac v ON the end effector BY the head, in F0 (eq. 16). */",
        "#ifndef HEADSCAN_EXAMPLE_DATA_H",
        "#define HEADSCAN_EXAMPLE_DATA_H",
        "",
        '#include "headscan.h"',
        "",
        "/* Model parameters, in the order of headscan.h. */",
        *_array("headscan_example_p", "HEADSCAN_NPARAM", p,
                [f"{n} [{_UNITS[n[0]]}]" for n in PARAM_NAMES]),
        "",
        "/* Physical task of penetration 0: probe tip in F0, alpha from z0 towards the outward",
        " * radial direction. */",
        *_array("headscan_example_X", "4", X, ["x [m]", "y [m]", "z [m]", "alpha [rad]"]),
        "",
        "/* Intuitive d2 = sqrt(x^2 + y^2) [m]. */",
        f"static const double headscan_example_d2 = {_c_double(d2)};",
        "",
        f"/* Contact force ON the end effector BY the head, in F0 (f_reac = "
        f"{_c_double(scenario.task.force)} N). */",
        *_array("headscan_example_F", "3", F, ["Fx [N]", "Fy [N]", "Fz [N]"]),
        "",
        "#endif /* HEADSCAN_EXAMPLE_DATA_H */",
        "",
    ]
    return "\n".join(out)


def export(out: Path, scenario: Scenario, overrides: Sequence[str] = ()) -> list[Path]:
    """Copy the library into out and write example_data.h there; returns the paths written.

    Everything is staged next to out first and moved in at the end, so a failure leaves out as
    it was; files of out that are not the library's are kept, and the library's are replaced
    only in a folder that codegen wrote before (MARKER).
    """
    check_names_ours(out, LIBRARY_NAMES, MARKER, "codegen")
    check_destinations(out, [*LIBRARY_NAMES, MARKER])
    header = example_header(scenario, overrides)
    with Staging(out, merge=True) as stage:
        for home, name in LIBRARY_FILES:
            if name == EXAMPLE_DATA:
                stage.path(name).write_text(header)
            else:
                shutil.copyfile(home / name, stage.path(name))
        stage.path(MARKER).write_text("written by headscan codegen, which replaces the "
                                      "library's files here when run again\n")
        return stage.commit()


def main(args: argparse.Namespace) -> int:
    """``headscan codegen [ENV] --out DIR``: print the paths written."""
    from ocp.base.scenario import load

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out}: exists and is not a directory")
    overrides = tuple(args.set or ())
    scenario = load(args.env, overrides)
    try:
        written = export(out, scenario, overrides)
    except OSError as exc:  # the system refusing a write: out is as it was
        raise UserError(f"--out {out}: cannot write: {exc.strerror or exc}", 1) from None
    except ValueError as exc:
        raise UserError(f"codegen: {exc}") from None
    for path in written:
        print(path)
    why = example_unreachable(scenario)
    if why:  # the library is whole; its example program has nothing to show here
        print(f"headscan: note: example.c will exit 1 with this scenario: {why}",
              file=sys.stderr)
    return 0
