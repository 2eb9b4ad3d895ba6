"""The README's tables, and those of docs/results.md, are the notebooks' own
output, never typed; the README stays a front page."""

import importlib.util
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _module():
    spec = importlib.util.spec_from_file_location("update_readme",
                                                  ROOT / "scripts" / "update_readme.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("name", ["README.md", "docs/results.md"])
def test_readme_tables_match_the_generated_figures(name):
    module = _module()
    assert name in module.DOCUMENTS
    text = (ROOT / name).read_text()
    assert module.BLOCK.search(text), f"{name} has no generated table block"
    assert module.render(text) == text, f"{name} tables are stale: run scripts/update_readme.py"


def test_readme_is_a_front_page():
    text = (ROOT / "README.md").read_text()
    prose = re.sub(r"<!-- begin .*?<!-- end -->", "", text, flags=re.S)  # the generated table
    assert len(prose.split()) <= 1500, f"README.md has {len(prose.split())} words of prose"
    for heading in ("## Three commands", "## Table I, three readings",
                    "## What is exact, and what depends on the processor",
                    "## Where to read the rest"):
        assert heading in text
    assert "figures/05_table_one_headline.md" in text
