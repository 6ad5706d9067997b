"""The tutorial notebooks (docs/tutorials/*.py, jupytext percent format) run from top to
bottom without an error and draw their figures, so they cannot rot (the docs site renders
them, ``make docs``)."""

from __future__ import annotations

from pathlib import Path

import pytest

TUTORIALS = sorted((Path(__file__).resolve().parents[1] / "docs" / "tutorials").glob("*.py"))
#: tutorial -> number of figures it must draw
FIGURES = {"analyze_a_slope": 1, "controlled_run": 2, "own_urdf": 0}


def test_every_tutorial_is_listed():
    assert sorted(p.stem for p in TUTORIALS) == sorted(FIGURES)


@pytest.mark.parametrize("path", TUTORIALS, ids=lambda p: p.stem)
def test_tutorial_runs_and_draws_its_figures(path):
    jupytext = pytest.importorskip("jupytext")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    notebook = jupytext.read(path)
    client = nbclient.NotebookClient(
        notebook,
        timeout=300,
        kernel_name="python3",
        resources={"metadata": {"path": str(path.parent)}},
    )
    client.execute()  # raises CellExecutionError, naming the cell, on any error
    outputs = [o for cell in notebook.cells if cell.cell_type == "code" for o in cell.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    images = [o for o in outputs if "image/png" in o.get("data", {})]
    assert len(images) == FIGURES[path.stem]
    text = "".join(o.get("text", "") for o in outputs if o.output_type == "stream")
    assert "nan" not in text.lower().split(), text  # no NaN printed as a result
