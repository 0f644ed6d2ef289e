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


def test_the_breakdown_table_gives_the_committed_benchmarks_numbers():
    """The README's table of one solve ("Where the time goes") against the committed
    results/benchmark.json, each number as the table rounds it: a `make results` whose numbers
    the README was not brought to is caught here (the README had kept a wall time of an
    earlier run)."""
    import json

    bench = json.loads((ROOT / "results" / "benchmark.json").read_text())
    ocp, ocp3 = bench["pointwise_vs_ocp"]["ocp"], bench["pointwise_vs_ocp_payload_3kg"]["ocp"]
    ref, br, br3 = ocp["ipopt_reference"], ocp["breakdown"], ocp3["breakdown"]
    rows = {line.split("|")[1].strip(): [c.strip() for c in line.split("|")[2:5]]
            for line in (ROOT / "README.md").read_text().splitlines()
            if line.startswith("| ") and line.count("|") >= 5}

    def shown(cell: str, k: int = 0) -> float:
        return float(re.findall(r"\d+\.\d+", cell)[k])

    def near(cell: str, value: float, k: int = 0) -> bool:
        digits = len(re.findall(r"\d+\.(\d+)", cell)[k])
        return abs(shown(cell, k) - value) <= 0.5 * 10.0 ** -digits + 1e-12

    dp, dp_ref = br["dp_guess_ms_per_branch"], ref["breakdown"]["dp_guess_ms_per_branch"]
    per, per3 = br["per_iteration_ms"], br3["per_iteration_ms"]
    checks = [
        ("DP guess", 0, [dp["11"], dp["12"]]), ("DP guess", 1, [dp_ref["11"], dp_ref["12"]]),
        ("valid intervals", 0, [br["intervals_ms"]]),
        ("valid intervals", 1, [ref["breakdown"]["intervals_ms"]]),
        ("transcription", 0, [br["transcribe_and_build_ms"]]),
        ("transcription", 1, [ref["breakdown"]["transcribe_and_build_ms"]]),
        ("per iteration: evaluations", 0, [per["evaluations"], per3["evaluations"]]),
        ("per iteration: evaluations", 1, [ref["breakdown"]["per_iteration_ms"]["evaluations"]]),
        ("per iteration: Newton systems", 0, [per["newton_systems"], per3["newton_systems"]]),
        ("per iteration: the rest of the solver", 0,
         [per["solver_itself"], per3["solver_itself"]]),
        ("per iteration: the rest of the solver", 1,
         [ref["breakdown"]["per_iteration_ms"]["solver_itself"]]),
        ("whole OCP", 0, [ocp["wall_s_median"], ocp["fixed_branch_wall_s_median"],
                          ocp["one_thread"]["wall_s_median"], ocp["numpy_loop"]["wall_s_median"]]),
        ("whole OCP", 1, [ref["wall_s_median"]]),
        ("whole OCP", 2, [bench["pointwise_vs_ocp"]["pointwise"]["wall_s_median"],
                          bench["pointwise_vs_ocp"]["pointwise_tuned_k0"]["wall_s_median"]]),
    ]
    wrong = [(row, col, k, shown(rows[row][col], k), v) for row, col, values in checks
             for k, v in enumerate(values) if not near(rows[row][col], v, k)]
    assert not wrong, wrong
    assert rows["iterations"][0].startswith(f"{br['iterations']}:")
    assert rows["iterations"][1] == str(ref["breakdown"]["iterations"])
