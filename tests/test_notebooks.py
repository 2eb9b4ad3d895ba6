"""The notebooks: committed without outputs, and golden smoke copies for
nbval beside these tests (regenerate them with the command in the README)."""

import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SOURCES = sorted((ROOT / "notebooks").glob("[0-9][0-9]_*.ipynb"))
GOLDEN = ROOT / "tests" / "notebooks"


def test_there_are_notebooks():
    assert [p.name for p in SOURCES][:1] == ["01_data.ipynb"]


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: p.name)
def test_source_notebook_carries_no_outputs(path):
    nb = json.loads(path.read_text())
    dirty = [i for i, c in enumerate(nb["cells"]) if c["cell_type"] == "code"
             and (c.get("outputs") or c.get("execution_count") is not None)]
    assert not dirty, f"{path.name}: code cells {dirty} carry outputs; clear them before committing"


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: p.name)
def test_source_notebook_has_one_parameters_cell(path):
    nb = json.loads(path.read_text())
    tagged = [c for c in nb["cells"] if "parameters" in c.get("metadata", {}).get("tags", [])]
    assert len(tagged) == 1
    assert "smoke" in "".join(tagged[0]["source"])


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: p.name)
def test_every_source_notebook_has_a_golden_copy_of_the_same_code(path):
    golden = GOLDEN / path.name
    assert golden.is_file(), f"no golden copy {golden}; regenerate it (README, 'Tests')"
    source_code = [c["source"] for c in json.loads(path.read_text())["cells"]
                   if c["cell_type"] == "code"]
    golden_cells = json.loads(golden.read_text())["cells"]
    golden_code = [c["source"] for c in golden_cells if c["cell_type"] == "code"
                   and "injected-parameters" not in c.get("metadata", {}).get("tags", [])]
    normalise = lambda cells: ["".join(s) if isinstance(s, list) else s for s in cells]  # noqa: E731
    assert normalise(golden_code) == normalise(source_code), (
        f"{golden} is stale: its code differs from {path}; regenerate it"
    )
