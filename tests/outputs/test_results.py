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
