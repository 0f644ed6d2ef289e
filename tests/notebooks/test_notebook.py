"""The exploration notebook runs top to bottom, headless, and matches its paired script."""

from __future__ import annotations

import jupytext
import nbformat
import pytest
from nbclient import NotebookClient


@pytest.mark.slow
def test_notebook_executes(root):
    nb = nbformat.read(root / "notebooks" / "explore.ipynb", as_version=4)
    NotebookClient(nb, timeout=300, kernel_name="python3",
                   resources={"metadata": {"path": str(root / "notebooks")}}).execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if o.get("output_type") == "error"]
    assert not errors


def test_committed_notebook_is_the_script_without_outputs(root):
    nb = nbformat.read(root / "notebooks" / "explore.ipynb", as_version=4)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code")
    script = jupytext.read(root / "notebooks" / "explore.py")
    assert [c.source for c in nb.cells] == [c.source for c in script.cells]
