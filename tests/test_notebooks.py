"""The committed notebooks show their figures on a code host: every notebook
in notebooks/ holds at least one image output (`make notebooks` executes them
in place with the inline backend).  nbval-lax runs them in `make test`."""

import json
import pathlib

import pytest

NOTEBOOKS = sorted((pathlib.Path(__file__).parents[1] / "notebooks").glob("*.ipynb"))


def _images(notebook: pathlib.Path) -> int:
    cells = json.loads(notebook.read_text(encoding="utf-8"))["cells"]
    return sum("image/png" in output.get("data", {})
               for cell in cells if cell["cell_type"] == "code"
               for output in cell.get("outputs", []))


def test_there_are_notebooks():
    assert len(NOTEBOOKS) >= 12


@pytest.mark.parametrize("notebook", NOTEBOOKS, ids=[n.stem for n in NOTEBOOKS])
def test_notebook_has_committed_figures(notebook):
    assert _images(notebook) >= 1, f"{notebook.name}: no image output (run make notebooks)"
