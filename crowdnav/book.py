"""``crowdnav book``: the executed notebooks, the glossary and the exercises
as one navigable, searchable site that opens offline.

It is a Jupyter Book 1 (Sphinx with myst-nb) assembled in a scratch folder
that mirrors the repository (``notebooks/``, ``docs/``, ``figures/``), so
that the documents' relative links and images work unchanged.  The
notebooks are not executed again: the book shows the executed copies, the
full run's in ``docs/notebooks/`` when they are committed, else the folder
given (e.g. a smoke run's ``build/smoke/notebooks`` or ``tests/notebooks``,
which open with their smoke banner).  The exercises become sphinx-exercise
directives, each solution folded away under its exercise.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from crowdnav import outputs
from crowdnav.cache import check_writable_dir

__all__ = ["PAGES", "build", "exercises_myst"]

ROOT = Path(__file__).resolve().parents[1]
PAGES = ("docs/glossary.md", "docs/exercises.md", "docs/results.md", "docs/running.md",
         "docs/design.md")
"""The documents of the book, after the notebooks, in this order."""

_CONFIG = """\
title: crowdnav
author: the crowdnav companion
only_build_toc_files: true
execute:
  execute_notebooks: "off"
sphinx:
  extra_extensions:
    - sphinx_exercise
  config:
    html_show_copyright: false
    # Offline: no widget or require.js scripts from a CDN; no launch buttons.
    nb_ipywidgets_js: {}
    html_js_files: []
    suppress_warnings: ["myst.header", "myst.xref_missing", "misc.highlighting_failure"]
    # A mode from the start: with none, the theme logs an error on a first visit.
    html_context:
      default_mode: light
html:
  use_repository_button: false
  use_issues_button: false
  use_edit_page_button: false
launch_buttons:
  notebook_interface: none
  binderhub_url: ""
  thebe: false
"""

_SOLUTION = re.compile(r"^### (\d\d\.\d)\n(.*?)(```python\n.*?```\n)(.*?)(?=^### |^## |\Z)",
                       re.S | re.M)


def exercises_myst(text: str) -> str:
    """docs/exercises.md with each exercise as a sphinx-exercise ``exercise``
    directive and its solution (code and explanation) as a folded
    ``solution`` under it."""
    def directive(match):
        name, question, code, after = match.groups()
        label = "ex-" + name.replace(".", "-")
        return (f"### {name}\n\n::::{{exercise}}\n:label: {label}\n\n{question.strip()}\n"
                f"::::\n\n::::{{solution}} {label}\n:class: dropdown\n\n{code}\n"
                f"{after.strip()}\n::::\n\n")
    return _SOLUTION.sub(directive, text)


# matplotlib's animation player links Font Awesome 4 from a CDN; the theme ships
# Font Awesome itself, which draws the same icon classes, so the link goes.
_CDN_STYLESHEET = re.compile(r'<link rel="stylesheet"\s+href="https?://[^"]+"\s*/?>')


# sphinx-thebe adds its inline configuration script twice to every page under
# Jupyter Book 1 (the theme sets it up again), and the second `const` is a
# SyntaxError in the browser's console; the first copy is kept.
_THEBE_CONFIG = re.compile(r'[ \t]*<script>const THEBE_JS_URL = [^<]*</script>\n?')


def _one_thebe_config(text: str) -> str:
    """A built page with sphinx-thebe's configuration script once."""
    seen = []
    def keep_first(match):
        seen.append(match)
        return match.group(0) if len(seen) == 1 else ""
    return _THEBE_CONFIG.sub(keep_first, text)


def _offline(text: str) -> str:
    """A notebook (JSON text) without stylesheet links to the network in its
    HTML outputs."""
    nb = json.loads(text)
    for cell in nb["cells"]:
        for output in cell.get("outputs", []):
            html = output.get("data", {}).get("text/html")
            if html is not None:
                joined = "".join(html) if isinstance(html, list) else html
                output["data"]["text/html"] = _CDN_STYLESHEET.sub("", joined)
    return json.dumps(nb, indent=1, ensure_ascii=False)


def _index(notebooks) -> str:
    lines = ["# crowdnav, the companion as a book", "",
             "The reproducible companion of Gaydashenko, Kudenko and Shpilman, *A comparative "
             "evaluation of machine learning methods for robot navigation through human "
             "crowds*: the executed notebooks in order, then the glossary, the exercises with "
             "their solutions, the results and the design. Use the search box for any term.", ""]
    scale = ("the full run" if all(not _smoke(p) for p in notebooks)
             else "a smoke run (each notebook says so at its top)")
    lines += [f"The notebooks shown are those of {scale}.", ""]
    return "\n".join(lines) + "\n"


def _smoke(path: Path) -> bool:
    nb = json.loads(Path(path).read_text())
    return bool(nb.get("metadata", {}).get("papermill", {}).get("parameters", {})
                .get("smoke", False))


def _toc(notebooks) -> str:
    out = ["format: jb-book", "root: index", "parts:", "  - caption: Notebooks", "    chapters:"]
    out += [f"      - file: notebooks/{Path(p).stem}" for p in notebooks]
    out += ["  - caption: Reference", "    chapters:"]
    out += [f"      - file: {Path(p).with_suffix('')}" for p in PAGES]
    return "\n".join(out) + "\n"


def _read(path: Path) -> dict:
    """An executed notebook, checked: one line naming it when it is not a
    notebook or when its run stopped at a failing cell."""
    try:
        nb = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as err:
        raise ValueError(f"{path}: not a notebook ({type(err).__name__}: "
                         f"{str(err).splitlines()[0][:80]})") from None
    if not isinstance(nb, dict) or not isinstance(nb.get("cells"), list):
        raise ValueError(f"{path}: not a notebook (it has no list of cells)")
    code = [c for c in nb["cells"] if isinstance(c, dict) and c.get("cell_type") == "code"]
    for i, cell in enumerate(code, start=1):
        for output in cell.get("outputs") or []:
            if isinstance(output, dict) and output.get("output_type") == "error":
                raise ValueError(f"{path}: its run stopped at code cell {i} "
                                 f"({output.get('ename', 'an error')}: "
                                 f"{str(output.get('evalue', ''))[:80]}); the book shows "
                                 "finished runs: run `crowdnav reproduce` again")
    if nb.get("metadata", {}).get("papermill", {}).get("exception"):
        raise ValueError(f"{path}: its run stopped at a failing cell (papermill says so); "
                         "the book shows finished runs: run `crowdnav reproduce` again")
    return nb


MAKER = "crowdnav book"
"""Named in the marker file of the site's folder: the next build may replace it."""


def build(notebooks=None, output=None, quiet: bool = True) -> Path:
    """Build the book; returns the folder of its HTML (open ``index.html``).

    Parameters
    ----------
    notebooks : path, optional
        A folder of executed notebooks (``NN_name.ipynb``); default
        ``docs/notebooks/``.
    output : path, optional
        Where the site goes; default ``build/book``.
    quiet : bool
        Keep Sphinx's log out of the terminal (it is in ``OUTPUT/build.log``).

    Raises
    ------
    ValueError
        When the folder holds no executed notebooks, a notebook that is not
        one or whose run stopped at an error, or the build fails; when
        ``output`` lies inside the sources (``notebooks/``, ``models/``,
        ``crowdnav/``) or is a folder that holds anything but an earlier
        build's site (it is replaced whole).  A second build into the same
        ``output`` waits for the first.
    """
    folder = Path(notebooks) if notebooks else ROOT / "docs" / "notebooks"
    found = sorted(folder.glob("[0-9][0-9]_*.ipynb"))
    if not found:
        raise ValueError(f"{folder}: no executed notebooks (NN_name.ipynb); run `crowdnav "
                         "reproduce` (or name a folder of executed ones with --notebooks)")
    unexecuted = [p.name for p in found if not any(
        c.get("outputs") for c in _read(p)["cells"] if c.get("cell_type") == "code")]
    if unexecuted:
        raise ValueError(f"{folder}: {', '.join(unexecuted)} carry no outputs; the book shows "
                         "executed notebooks (build/notebooks after `crowdnav reproduce`)")
    output = Path(output) if output else ROOT / "build" / "book"
    # Before the minute of Sphinx: where the site would go, and what it would replace.
    check_writable_dir(output.parent, "--output", named=output)
    outputs.check_not_source(output, "--output")
    outputs.check_replaceable(output, MAKER, "--output")
    output.parent.mkdir(parents=True, exist_ok=True)
    with outputs.exclusive(output, "--output"):
        _build(found, output)
    if not quiet:
        print((output / "build.log").read_text())
    return output


def _build(found, output: Path) -> None:
    """Build the site of the notebooks ``found`` and put it in place of ``output``."""
    with tempfile.TemporaryDirectory(prefix="crowdnav-book-") as scratch:
        src = Path(scratch) / "src"
        (src / "notebooks").mkdir(parents=True)
        for path in found:
            (src / "notebooks" / path.name).write_text(_offline(path.read_text()))
        shutil.copytree(ROOT / "figures", src / "figures")
        (src / "docs").mkdir()
        for page in PAGES:
            text = (ROOT / page).read_text()
            if page == "docs/exercises.md":
                text = exercises_myst(text)
            (src / page).write_text(text)
        (src / "index").with_suffix(".md").write_text(_index(found))  # the root page
        (src / "_toc.yml").write_text(_toc(found))
        (src / "_config.yml").write_text(_CONFIG)
        log = Path(scratch) / "build.log"
        with open(log, "w") as stream:
            # Jupyter Book's own command, run by this Python (its module has no __main__).
            done = subprocess.run([sys.executable, "-c",
                                   "from jupyter_book.cli.main import main; main()", "build",
                                   str(src), "--path-output", scratch, "--builder", "html"],
                                  stdout=stream, stderr=subprocess.STDOUT,
                                  env={**os.environ, "PYDEVD_DISABLE_FILE_VALIDATION": "1"})
        html = Path(scratch) / "_build" / "html"
        if done.returncode != 0 or not (html / "index.html").is_file():
            tail = log.read_text().strip().splitlines()[-15:]
            raise ValueError("the book build failed:\n" + "\n".join(tail))
        for page in html.rglob("*.html"):
            page.write_text(_one_thebe_config(page.read_text()))
        # Replace the previous site only once the new one is complete, beside it
        # (one file system, so the move is a rename).
        staged = Path(tempfile.mkdtemp(dir=output.parent, prefix=f".{output.name}.new-"))
        try:
            shutil.copytree(html, staged, dirs_exist_ok=True)
            shutil.copy2(log, staged / "build.log")
            outputs.replace_folder(staged, output, MAKER, "--output")
        finally:
            shutil.rmtree(staged, ignore_errors=True)
