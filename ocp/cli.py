"""The ``headscan`` command line."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path

from ocp.base.errors import UserError
from ocp.base.scenario import Scenario, ScenarioError, load
from ocp.task.planner import PlanningError


def _scenario(args: argparse.Namespace) -> Scenario:
    return load(args.env, tuple(args.set or ()))


def cmd_points(args: argparse.Namespace) -> int:
    from ocp.analysis.points import format_table, penetration_report

    report = penetration_report(_scenario(args))
    print(json.dumps(report, indent=2) if args.json else format_table(report))
    return 0


def cmd_derive(args: argparse.Namespace) -> int:
    from symbolic.codegen import GENERATED, derive

    out = Path(args.out) if args.out else GENERATED
    for path in derive(out):
        print(path)
    return 0


def cmd_solve(args: argparse.Namespace) -> int:
    from ocp.methods.solution import UnreachableError
    from ocp.studies.solve import METHODS, comparison_table, run

    methods = []
    for item in args.method or list(METHODS):
        for name in item.split(","):
            if name not in METHODS:
                raise UserError(f"--method {name}: unknown, choose from {', '.join(METHODS)}")
            methods.append(name)
    scenario = _scenario(args)
    try:
        summary, failures = run(scenario, Path(args.out), methods, quiet=args.quiet,
                                make_figures=not args.no_figures)
    except UnreachableError as exc:
        raise UserError(f"unreachable: {exc}", code=1) from None
    print(comparison_table(summary, scenario))
    if not args.quiet:
        print(f"wrote {args.out}/summary.json", file=sys.stderr)
    if failures:
        raise UserError("; ".join(failures), code=1)
    return 0


def _delegate(module: str) -> Callable[[argparse.Namespace], int]:
    """A subcommand whose implementation is ``main(args)`` of another module (imported late)."""

    def run(args: argparse.Namespace) -> int:
        import importlib

        return importlib.import_module(module).main(args)

    return run


def _add_env(p: argparse.ArgumentParser) -> None:
    p.add_argument("env", nargs="?", default="environment.toml",
                   help="scenario file (default: ./environment.toml)")
    p.add_argument("--set", action="append", metavar="TABLE.KEY=VALUE",
                   help="override one scenario value, e.g. --set robot.payload_mass=3")


def parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand."""
    ap = argparse.ArgumentParser(prog="headscan", description=__doc__)
    sub = ap.add_subparsers(dest="command", required=True)

    p = sub.add_parser("points", help="penetrations: surface points, reachability, optimum d2")
    _add_env(p)
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(run=cmd_points)

    p = sub.add_parser("solve", help="plan the inspection and solve the d2 trajectory")
    _add_env(p)
    p.add_argument("--out", default="out", help="output directory (default: out)")
    p.add_argument("--method", action="append",
                   help="method(s), comma-separated or repeated (default: all)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.set_defaults(run=cmd_solve)

    p = sub.add_parser("bench", help="benchmarks; writes results/benchmark.json")
    _add_env(p)
    p.add_argument("--out", default="results/benchmark.json", help="output JSON file")
    p.add_argument("--quick", action="store_true", help="fewer repetitions and sizes")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(run=_delegate("ocp.studies.bench"))

    p = sub.add_parser("codegen", help="copy the generated C library for your own build")
    _add_env(p)
    p.add_argument("--out", required=True, help="directory to write the library into")
    p.set_defaults(run=_delegate("ocp.outputs.export"))

    p = sub.add_parser("view", help="3D pictures (and an animation) of the inspection")
    _add_env(p)
    p.add_argument("--out", default="results", help="output directory (default: results)")
    p.add_argument("--times", help="comma-separated instants [s] to draw (default: a few)")
    p.add_argument("--animate", action="store_true", help="also write an animation")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(run=_delegate("ocp.outputs.view"))

    p = sub.add_parser("urdf", help="write the manipulator as URDF")
    _add_env(p)
    p.add_argument("--out", required=True, help="URDF file to write")
    p.set_defaults(run=_delegate("ocp.outputs.urdf"))

    p = sub.add_parser("sweep", help="design study: solve a grid of scenario variants on Dask")
    _add_env(p)
    p.add_argument("--param", action="append", metavar="TABLE.KEY=START:STOP:COUNT|V1,V2,...",
                   help="a swept key (repeat for a grid)")
    p.add_argument("--out", default="sweep", help="output directory (default: sweep)")
    p.add_argument("--scheduler", help="address of an existing Dask scheduler (tcp://host:port)")
    p.add_argument("--workers", type=int, help="local workers (default: one per core)")
    p.add_argument("--resume", action="store_true", help="continue an interrupted sweep")
    p.add_argument("--no-pointwise", action="store_true", help="skip the pointwise comparison")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(run=_delegate("ocp.studies.sweep"))

    p = sub.add_parser("derive", help="derive the model in SymPy and regenerate symbolic/generated")
    p.add_argument("--out", help="write into this directory instead of symbolic/generated")
    p.set_defaults(run=cmd_derive)
    return ap


def main(argv: list[str] | None = None) -> int:
    """Entry point: run one subcommand; user errors print one line and exit non-zero."""
    args = parser().parse_args(argv)
    run: Callable[[argparse.Namespace], int] = args.run
    try:
        return run(args)
    except (ScenarioError, PlanningError) as exc:
        print(f"headscan: error: {exc}", file=sys.stderr)
        return 2
    except UserError as exc:
        print(f"headscan: error: {exc}", file=sys.stderr)
        return exc.code
    except KeyboardInterrupt:
        print("headscan: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
