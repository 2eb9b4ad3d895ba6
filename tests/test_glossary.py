"""Every term of docs/glossary.md is defined where the notebooks first use it.

The notebooks are read in order, 01 onwards, as one text: their markdown
cells and the string literals of their code cells (a table's column names
are strings there, and the reader sees them).  A term is *defined* where a
bold span (``**...**``) of a markdown cell contains it, and *used* wherever
its pattern matches; the test fails when the first use comes before the
first definition.
"""

import ast
import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
GLOSSARY = ROOT / "docs" / "glossary.md"
NOTEBOOKS = sorted((ROOT / "notebooks").glob("[0-9][0-9]_*.ipynb"))
HEADING = re.compile(r"^### (.+?)\n(.*?)(?=^##|\Z)", re.S | re.M)
USES = re.compile(r"<!-- uses: (.+?) -->")
BOLD = re.compile(r"\*\*(.+?)\*\*", re.S)


def glossary_terms(text: str) -> dict[str, re.Pattern]:
    """``{term: the pattern of its uses}`` from the glossary's ``###`` headings.

    Without a ``uses:`` comment a term matches as a whole word, ignoring case
    unless it is written in capitals only (``SR``, ``GA3C-CADRL``).
    """
    terms = {}
    for name, body in HEADING.findall(text):
        name = name.strip()
        flags = re.I if re.search("[a-z]", name) else 0
        custom = USES.search(body)
        pattern = custom.group(1) if custom else rf"(?<![\w-]){re.escape(name)}(?![\w-])"
        terms[name] = re.compile(pattern, flags)
    return terms


def _strings(source: str) -> str:
    try:
        tree = ast.parse(source)
    except SyntaxError:
        return ""
    return "\n".join(node.value for node in ast.walk(tree)
                     if isinstance(node, ast.Constant) and isinstance(node.value, str))


def book_text(paths) -> list[tuple[str, str, str]]:
    """The reader's text in order: ``(where, kind, text)`` per cell."""
    out = []
    for path in paths:
        for i, cell in enumerate(json.loads(path.read_text())["cells"]):
            source = "".join(cell["source"])
            kind = cell["cell_type"]
            out.append((f"{path.name} cell {i}", kind,
                        source if kind == "markdown" else _strings(source)))
    return out


def first_use_before_definition(term: re.Pattern, cells) -> str | None:
    """Where ``term`` is used before it is defined; None when it is not."""
    for where, kind, text in cells:
        defined = [m.start() for m in BOLD.finditer(text) if term.search(m.group(1))] \
            if kind == "markdown" else []
        used = term.search(text)
        if defined and (used is None or used.start() >= defined[0]):
            return None
        if used:
            return f"{where}: ...{text[max(0, used.start() - 40):used.end() + 40]}..."
    return None


def test_the_glossary_lists_the_terms_of_the_issue():
    terms = glossary_terms(GLOSSARY.read_text())
    for name in ("SR", "SP", "MRP", "held", "swap", "delay", "ADE", "FDE", "skill score",
                 "cuddly", "dummy", "bully", "noisy oracle", "g", "rhs", "key"):
        assert name in terms, f"docs/glossary.md has no entry '### {name}'"


def test_the_check_catches_a_use_before_the_definition():
    terms = glossary_terms("### SR\nStationary robot.\n\n### held\nx\n<!-- uses: "
                           r"\bheld\b(?![- ]out)" " -->\n")
    early = [("a", "markdown", "We count SR."), ("b", "markdown", "**SR**: stationary robot.")]
    late = [("a", "markdown", "held-out episodes"), ("b", "markdown", "**SR** (robot) is SR"),
            ("c", "code", "SR")]
    assert first_use_before_definition(terms["SR"], early).startswith("a:")
    assert first_use_before_definition(terms["SR"], late) is None
    assert first_use_before_definition(terms["held"], late) is None  # "held-out" is no use
    assert first_use_before_definition(terms["held"], [("a", "code", "held")]) is not None


@pytest.mark.parametrize("name, term", list(glossary_terms(GLOSSARY.read_text()).items()),
                         ids=lambda v: v if isinstance(v, str) else "")
def test_no_term_is_used_before_it_is_defined(name, term):
    problem = first_use_before_definition(term, book_text(NOTEBOOKS))
    assert problem is None, (f"'{name}' (docs/glossary.md) is used before a notebook defines it "
                             f"in bold: {problem}")
