"""The README's tables are the notebooks' own output, never typed."""

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_readme_tables_match_the_generated_figures():
    spec = importlib.util.spec_from_file_location("update_readme",
                                                  ROOT / "scripts" / "update_readme.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    text = (ROOT / "README.md").read_text()
    assert module.BLOCK.search(text), "README has no generated table block"
    assert module.render(text) == text, "README tables are stale: run scripts/update_readme.py"
