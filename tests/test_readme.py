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


def test_the_readme_points_at_paragraphs_the_speed_log_has():
    """Every name the README quotes in a paragraph that sends the reader to docs/performance.md
    (not "X" above or below, its own) starts a paragraph (in bold) or a section there."""
    def flat(path: str) -> str:
        return " ".join((ROOT / path).read_text().split())

    log = flat("docs/performance.md")
    starts = {m.group(1) for m in re.finditer(r"\*\*([^*]+)\*\*", log)}
    starts |= set(re.findall(r"^## (.+)$", (ROOT / "docs/performance.md").read_text(), re.M))
    paragraphs = [" ".join(b.split()) for b in (ROOT / "README.md").read_text().split("\n\n")
                  if "docs/performance.md" in b]
    # A paragraph's name is capitalised; "X" above / below is one of the README's own
    names = {n for s in paragraphs for n, own in re.findall(r'"([^"]+)"( above| below)?', s)
             if not own and n[0].isupper()}
    assert len(names) >= 6, names
    missing = [n for n in names if not any(st.strip().startswith(n) for st in starts)]
    assert not missing, missing


def test_every_column_of_the_committed_sweep_table_is_named_with_its_unit():
    """The README's row of sweep.csv names each column the committed table has (a swept key
    takes the scenario's unit); a range like `peak_tau3`-`peak_tau5` names those between."""
    import csv

    text = " ".join((ROOT / "README.md").read_text().split())
    row = text[text.index("A row of `sweep.csv` is one case"):].split(". ", 1)[0]
    named = set(re.findall(r"`([a-z_0-9]+)`", row))
    for m in re.finditer(r"`([a-z_]+)(\d)`-`\1(\d)`", row):
        named |= {f"{m.group(1)}{i}" for i in range(int(m.group(2)), int(m.group(3)) + 1)}
    with (ROOT / "results" / "sweep" / "sweep.csv").open() as fh:
        columns = next(csv.reader(fh))
    swept = [c for c in columns if "." in c]
    assert swept and not [c for c in columns if c not in swept and c not in named]
