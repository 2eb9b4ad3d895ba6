"""Every file of the repository that the code, the notebooks and the documents
cite exists: a reader who follows a reference finds it."""

import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TOP = sorted(p.name for p in ROOT.iterdir() if p.is_dir() and not p.name.startswith("."))
# A path inside the repository ("docs/design.md", "crowdnav/sim.py") or a
# document named bare ("DESIGN.md", "README.md").
PLACEHOLDERS = {"NAME", "NN", "X", "ROBOT_learning_rates"}
# Figures and tables too ("figures/fig8_collision_types.png"): renamed files leave no
# stale reference behind.
CITATION = re.compile(
    r"(?<![\w/.-])((?:[\w.-]+/)*[\w.-]+\.(?:md|py|ipynb|cfg|toml|lock|sh|png|csv))\b")


def _texts():
    for path in sorted(ROOT.glob("*.md")) + sorted((ROOT / "docs").rglob("*.md")):
        yield path, path.read_text()
    for folder in ("crowdnav", "scripts", "benchmarks", "tests"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            yield path, path.read_text()
    for path in sorted((ROOT / "notebooks").glob("*.ipynb")):
        cells = json.loads(path.read_text())["cells"]
        yield path, "\n".join("".join(c["source"]) for c in cells)


def cited_but_missing(text: str) -> list[str]:
    """The repository files ``text`` cites that do not exist."""
    missing = []
    for name in CITATION.findall(text):
        name = re.sub(r"^(\.\./)+", "", name)  # a document's relative link into the repository
        if Path(name).stem in PLACEHOLDERS:
            continue  # "figures/NAME.md": a pattern, not a file
        if "/" in name:
            if name.split("/")[0] not in TOP or "*" in name:
                continue  # not a path into this repository (the authors', a URL's, ...)
            exists = (ROOT / name).exists()
        elif name.endswith(".md"):
            exists = (ROOT / name).exists() or (ROOT / "docs" / name).exists()
        else:
            continue  # a bare module or script name: too often the reader's own file
        if not exists:
            missing.append(name)
    return missing


def test_the_check_catches_a_missing_document():
    assert cited_but_missing("see DESIGN.md and docs/nothing.md") == ["DESIGN.md",
                                                                     "docs/nothing.md"]
    assert cited_but_missing("see docs/design.md, README.md and crowdnav/sim.py") == []
    assert cited_but_missing("their d_star/d_star.py; your my_methods.py") == []
    assert cited_but_missing("![Fig. 8](../figures/fig7_collision_types.png)") == [
        "figures/fig7_collision_types.png"]  # the name before the figures took the paper's
    assert cited_but_missing("![Fig. 8](../figures/fig8_collision_types.png)") == []


@pytest.mark.parametrize("path, text", list(_texts()), ids=lambda v: getattr(v, "name", ""))
def test_every_cited_repository_file_exists(path, text):
    if path.name == "test_docs.py":
        return  # its own examples of missing files
    assert not cited_but_missing(text), (
        f"{path.relative_to(ROOT)} cites {cited_but_missing(text)}, not in the repository")
