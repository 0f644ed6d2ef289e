"""The committed results: the page is the rendering of the committed JSON/CSV, the figures it
shows exist, and the headline claims hold in the committed numbers."""

from __future__ import annotations

import json
import re

import pytest

from ocp.outputs.report import render


@pytest.fixture(scope="module")
def results(root):
    path = root / "results"
    if not (path / "README.md").exists():
        pytest.skip("results/ not generated yet (make results)")
    return path


def test_page_is_rendered_from_the_committed_files(results):
    assert (results / "README.md").read_text() == render(results)


def test_every_linked_file_exists(results):
    text = (results / "README.md").read_text()
    links = re.findall(r"\]\(([^)]+)\)", text)
    assert links
    for link in links:
        assert (results / link).exists(), link


@pytest.mark.parametrize("case", ["noload", "payload3kg"])
def test_committed_solutions(results, case):
    s = json.loads((results / case / "summary.json").read_text())
    ocp, pw = s["methods"]["ocp"], s["methods"]["pointwise"]
    assert ocp["ok"] and ocp["within_limits"]
    assert pw["ok"] and pw["max_task_error"] < 1e-8
    assert s["validation"]["perturbation"]["samples_beaten"] == 0
    assert s["lower_bound"]["objective"] <= ocp["objective"]


@pytest.mark.parametrize("case", ["noload", "payload3kg", "clearance", "clearance_peak"])
def test_committed_bounds_hold_for_what_they_bound(results, case):
    """The lower bound is below every method within its limits (the others are named as
    outside them), the certificate's minimum over what the iteration sees is not above the
    iteration's answer, and the peak bound is below the peak of every method within the
    per-sample limits."""
    s = json.loads((results / case / "summary.json").read_text())
    lb, methods = s["lower_bound"], s["methods"]
    assert set(lb["outside_limits"]) <= set(methods)
    for name, m in methods.items():
        if name not in lb["outside_limits"]:
            assert m["objective"] >= lb["objective"] * (1 - 1e-12), name
    cert = s["validation"]["certificate"]["same_branch"]
    assert cert["objective_global"] <= methods["pointwise"]["objective"] * (1 + 1e-12)
    if "peak_lower_bound" in s:
        within = [m for name, m in methods.items() if name not in lb["outside_limits"]]
        assert within
        for m in within:
            assert m["peak_over_rating"] >= s["peak_lower_bound"]["peak_over_rating"] * (1 - 1e-9)


def test_the_pages_typed_facts_are_their_sources(root):
    """What the page states in words rather than from the committed files: the sweep's command
    is the Makefile's (which made results/sweep), and the documented defaults are
    environment.toml's."""
    from ocp.base.scenario import load
    from ocp.outputs import report

    sweep = re.search(r"^SWEEP := (.+)$", (root / "Makefile").read_text(), re.MULTILINE)
    assert sweep is not None
    page = "\n".join(report._sweep_section(root / "results")) or pytest.skip("no sweep")
    assert f"headscan sweep environment.toml {sweep.group(1).strip()} --out results/sweep" in page
    lim = load(root / "environment.toml").limits
    defaults = dict((q, a) for q, a, _ in report.REPORT_POINTS)[
        "Joint ranges, stroke, axis speed and acceleration are not given"]
    assert f"stroke [{lim.d2[0]:g}, {lim.d2[1]:g}] m" in defaults
    assert f"{lim.d2_speed:g} m/s, {lim.d2_accel:g} m/s^2" in defaults
    ranges = "/".join(f"+-{getattr(lim, f'theta{j}')[1]:g}" for j in (3, 4, 5))
    assert all(getattr(lim, f"theta{j}")[0] == -getattr(lim, f"theta{j}")[1] for j in (3, 4, 5))
    assert f"IGUS ranges {ranges} rad" in defaults
