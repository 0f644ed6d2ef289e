"""The ``headscan`` command line."""

from __future__ import annotations

import argparse
import errno
import gc
import json
import os
import signal
import sys
from collections.abc import Callable
from pathlib import Path

from ocp.base import parallel
from ocp.base.errors import UserError
from ocp.base.files import Staging, check_destinations, check_names_ours, check_out_dir
from ocp.base.scenario import Scenario, ScenarioError, check_once, load
from ocp.task.planner import PlanningError


def _scenario(args: argparse.Namespace) -> Scenario:
    return load(args.env, tuple(args.set or ()))


def cmd_points(args: argparse.Namespace) -> int:
    from ocp.analysis.points import format_table, penetration_report

    report = penetration_report(_scenario(args))
    print(json.dumps(report, indent=2) if args.json else format_table(report))
    return 0


def cmd_derive(args: argparse.Namespace) -> int:
    from symbolic.codegen import DERIVE_MARKER, GENERATED, GENERATED_NAMES, derive

    out = check_out_dir(Path(args.out), whole=False) if args.out else GENERATED
    ours = out.resolve() == GENERATED.resolve()
    if not ours:
        check_names_ours(out, GENERATED_NAMES, DERIVE_MARKER, "derive")
    check_destinations(out, [*GENERATED_NAMES, DERIVE_MARKER],
                       "--out" if args.out else "headscan derive into")
    files = derive()
    # staged beside out and moved in one by one: a kill never leaves a file half-written
    with Staging(out, merge=True) as stage:
        for name, text in files.items():
            stage.path(name).write_text(text)
        if not ours:
            stage.path(DERIVE_MARKER).write_text("written by headscan derive, which replaces "
                                                 "the generated files here when run again\n")
        for path in stage.commit():
            print(path)
    return 0


def cmd_solve(args: argparse.Namespace) -> int:
    from ocp.outputs import drawing

    # Forked before the imports below, so that the drawers' import of matplotlib overlaps them.
    drawers = None if args.no_figures else drawing.start()
    try:
        from ocp.studies.solve import METHODS, comparison_table, run

        methods = []
        for item in args.method or list(METHODS):
            for name in item.split(","):
                if name not in METHODS:
                    raise UserError(f"--method {name}: unknown, choose from "
                                    f"{', '.join(METHODS)}")
                methods.append(name)
        scenario = _scenario(args)
        summary, failures = run(scenario, Path(args.out), methods, quiet=args.quiet,
                                make_figures=drawers is not None, drawers=drawers)
    except BaseException:
        if drawers is not None:
            drawers.stop()
        raise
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


ENV = "env"          # the scenario file and --set overrides
QUIET = ("--quiet", {"action": "store_true", "help": "no progress on stderr"})


def _out(default: str | None, what: str) -> tuple[str, dict]:
    if default is None:
        return "--out", {"required": True, "help": what}
    return "--out", {"default": default, "help": f"{what} (default: {default})"}


#: Every subcommand: help, its arguments (ENV adds the scenario and --set), what runs it.
COMMANDS: dict[str, tuple[str, list, Callable[[argparse.Namespace], int]]] = {
    "points": ("penetrations: surface points, reachability, optimum d2", [
        ENV, ("--json", {"action": "store_true", "help": "print JSON instead of a table"}),
    ], cmd_points),
    "solve": ("plan the inspection and solve the d2 trajectory", [
        ENV, _out("out", "output directory"),
        ("--method", {"action": "append",
                      "help": "method(s), comma-separated or repeated (default: all)"}),
        QUIET, ("--no-figures", {"action": "store_true", "help": "skip the PNG figures"}),
    ], cmd_solve),
    "bench": ("benchmarks; writes results/benchmark.json", [
        ENV, ("--out", {"help": "output JSON file (default: results/benchmark.json; with "
                                "--quick, benchmark-quick.json)"}),
        ("--quick", {"action": "store_true", "help": "fewer repetitions and sizes"}), QUIET,
    ], _delegate("ocp.studies.bench")),
    "codegen": ("copy the generated C library for your own build", [
        ENV, _out(None, "directory to write the library into"),
    ], _delegate("ocp.outputs.export")),
    "view": ("3D pictures (and an animation) of the inspection", [
        ENV, _out("view", "output directory"),
        ("--times", {"help": "comma-separated instants [s] to draw (default: a few)"}),
        ("--animate", {"action": "store_true", "help": "also write an animation"}), QUIET,
    ], _delegate("ocp.outputs.view")),
    "urdf": ("write the manipulator as URDF", [
        ENV, _out(None, "URDF file to write"),
    ], _delegate("ocp.outputs.urdf")),
    "sweep": ("design study: solve a grid of scenario variants on Dask", [
        ENV, ("--param", {"action": "append", "metavar": "TABLE.KEY=START:STOP:COUNT|V1,V2,...",
                          "help": "a swept key (repeat for a grid)"}),
        _out("sweep", "output directory"),
        ("--scheduler", {"help": "address of an existing Dask scheduler (tcp://host:port)"}),
        ("--workers", {"type": int, "help": "local workers (default: one per core)"}),
        ("--resume", {"action": "store_true", "help": "continue an interrupted sweep"}),
        ("--no-pointwise", {"action": "store_true", "help": "skip the pointwise comparison"}),
        QUIET,
    ], _delegate("ocp.studies.sweep")),
    "derive": ("derive the model in SymPy and regenerate symbolic/generated", [
        ("--out", {"help": "write into this directory instead of symbolic/generated"}),
    ], cmd_derive),
}


class OneLineParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line naming what is wrong (exit 2), not the usage."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand of COMMANDS."""
    ap = OneLineParser(prog="headscan", description=__doc__)
    sub = ap.add_subparsers(dest="command", required=True)
    for name, (text, arguments, run) in COMMANDS.items():
        p = sub.add_parser(name, help=text)
        for arg in arguments:
            if arg == ENV:
                p.add_argument("env", nargs="?", default="environment.toml",
                               help="scenario file (default: ./environment.toml)")
                p.add_argument("--set", action="append", metavar="TABLE.KEY=VALUE",
                               help="override one scenario value, e.g. "
                                    "--set robot.payload_mass=3")
            else:
                p.add_argument(arg[0], **arg[1])
        p.set_defaults(run=run)
    return ap


#: The system refusing a write midway (a full disk, a quota, a read-only mount, permissions
#: changed under the run): one line, exit 1; the output folder is left as it was.
REFUSED_WRITES = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM,
                            errno.EFBIG, errno.EIO})


def main(argv: list[str] | None = None) -> int:
    """Entry point: run one subcommand; user errors print one line and exit non-zero."""
    args = parser().parse_args(argv)
    run: Callable[[argparse.Namespace], int] = args.run
    try:
        parallel.threads()  # a bad $HEADSCAN_THREADS is refused before any work
        check_once(getattr(args, "set", None) or ())
        if getattr(args, "out", None) == "":
            raise UserError("--out is empty: name the folder or file to write")
        return run(args)
    except (ScenarioError, PlanningError) as exc:
        print(f"headscan: error: {exc}", file=sys.stderr)
        return 2
    except UserError as exc:
        print(f"headscan: error: {exc}", file=sys.stderr)
        return exc.code
    except OSError as exc:
        if exc.errno not in REFUSED_WRITES:  # not the user's system refusing: a defect, traced
            raise
        # a failed write() names no file: the output it was for, then
        out = getattr(args, "out", None)
        where = f"{exc.filename}: " if exc.filename else (f"--out {out}: " if out else "")
        print(f"headscan: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("headscan: interrupted", file=sys.stderr)
        return 130


def entry() -> None:
    """The `headscan` executable: main, with the objects of the imports so far left out of
    the collector's work (gc.freeze: `headscan solve` collected for 82 ms, 60 ms so), and an
    exit without a last collection of the process's objects, which took 0.13-0.16 s of each
    run. Not in main, which a long-lived process (tests, a notebook) may call: there the
    frozen garbage would stay. A reader of the output that went away (`| head`) ends the
    command as SIGPIPE ends a shell tool, status 141, without a traceback: what it wrote to
    files is whole (atomic), only the printed rest is lost."""
    gc.freeze()
    try:
        code = main()
        sys.stdout.flush()  # here, not at the exit: a short output is still in the buffer
    except BrokenPipeError:
        # stdout to /dev/null, so that the interpreter's last flush does not fail again
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        code = 128 + signal.SIGPIPE
    gc.freeze()
    sys.exit(code)


if __name__ == "__main__":
    entry()
