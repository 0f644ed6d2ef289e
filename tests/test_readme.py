"""The README's Python snippet runs as printed, from the repository's root, and says what its
comment says."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_readme_snippet_runs_as_printed():
    text = (ROOT / "README.md").read_text()
    block = re.search(r"\n((?:    .*\n|\n)*?    from ocp\.base\.scenario import load\n"
                      r"(?:    .*\n|\n)*?    print\(sol\.status, sol\.ok\).*\n)", text)
    assert block, "the snippet is gone from README.md"
    code = "\n".join(line[4:] for line in block.group(1).splitlines())
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["converged", "True"]
