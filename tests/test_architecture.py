"""The architecture holds: imports run in one direction, and the run time never loads SymPy."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

from conftest import SHORT

ROOT = Path(__file__).resolve().parents[1]
#: Layers from the bottom; a package may import its own layer's package and any lower layer.
LAYERS = {
    "ocp.base": 0,
    "symbolic.generated": 0,
    "ocp.model": 1,
    "ocp.task": 1,
    "ocp.methods": 2,
    "ocp.analysis": 3,
    "ocp.outputs": 4,
    "ocp.studies": 5,
    "ocp.cli": 6,
}
#: The one arrow into the derivation: `headscan derive` runs it.
DERIVE = ("ocp.cli", "symbolic.codegen")


def package_of(module: str) -> str:
    """The layer package a module belongs to ('symbolic' for the derivation)."""
    for pkg in sorted(LAYERS, key=len, reverse=True):
        if module == pkg or module.startswith(pkg + "."):
            return pkg
    return "symbolic" if module.split(".")[0] == "symbolic" else module.split(".")[0]


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path: Path) -> list[tuple[int, str]]:
    """(line, imported module) of every import in the file, in functions too."""
    tree = ast.parse(path.read_text())
    me = module_name(path).split(".")
    is_pkg = path.name == "__init__.py"
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = me if is_pkg else me[:-1]
                base = base[: len(base) - node.level + 1]
                mod = ".".join([*base, node.module] if node.module else base)
            else:
                mod = node.module or ""
            out.append((node.lineno, mod))
            out += [(node.lineno, f"{mod}.{a.name}") for a in node.names
                    if (ROOT / Path(*f"{mod}.{a.name}".split("."))).with_suffix(".py").exists()]
    return out


def sources() -> list[Path]:
    files = [*ROOT.glob("ocp/**/*.py"), *ROOT.glob("symbolic/**/*.py")]
    return [f for f in files if "generated" not in f.parts]


def arrows_against_the_direction() -> list[str]:
    bad = []
    for path in sources():
        src = package_of(module_name(path))
        for line, target in imports(path):
            dst = package_of(target)
            if dst not in LAYERS and dst != "symbolic":
                continue  # a library
            where = f"{path.relative_to(ROOT)}:{line} imports {target}"
            if src == "symbolic":
                if dst != "symbolic" and dst != "symbolic.generated":
                    bad.append(f"{where} (symbolic/ derives and generates only)")
            elif dst == "symbolic":
                if (src, target) != DERIVE:
                    bad.append(f"{where} (the run time uses symbolic/generated only)")
            elif LAYERS[dst] > LAYERS[src] or (LAYERS[dst] == LAYERS[src] and dst != src):
                bad.append(f"{where} ({src} is below {dst})")
    return bad


def test_imports_run_in_one_direction():
    assert arrows_against_the_direction() == []


def test_the_check_sees_an_arrow_against_the_direction(tmp_path, monkeypatch):
    """The walk is not vacuous: an outputs import in the model layer is reported."""
    fake = ROOT / "ocp" / "model" / "_arrow_probe.py"
    fake.write_text("from ocp.outputs import figures\n")
    try:
        found = arrows_against_the_direction()
    finally:
        fake.unlink()
    assert any("_arrow_probe.py:1 imports ocp.outputs" in b for b in found)


def test_solve_never_imports_sympy(tmp_path):
    """`headscan solve` as a process: neither SymPy nor symbolic/ beyond generated is loaded."""
    code = (
        "import json, sys\n"
        "from ocp.cli import main\n"
        f"rc = main(['solve', {str(ROOT / 'environment.toml')!r}, '--out', "
        f"{str(tmp_path / 'out')!r}, '--quiet', "
        + "".join(f"'--set', {s!r}, " for s in SHORT)
        + "])\n"
        "mods = [m for m in sys.modules if m == 'sympy' or m.startswith('sympy.')\n"
        "        or (m.startswith('symbolic') and not m.startswith('symbolic.generated')\n"
        "            and m != 'symbolic')]\n"
        "print(json.dumps({'rc': rc, 'modules': mods}))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=tmp_path, timeout=300)
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result == {"rc": 0, "modules": []}
