"""The executed full-run notebooks, committed for reading (``docs/notebooks/``).

A reader who opens the repository should see every figure and the real
numbers without running anything.  :func:`publish` copies the notebooks a
full ``crowdnav reproduce`` executed into ``docs/notebooks/``, stripping only
what changes from run to run (papermill's and Jupyter's timestamps and
durations, the local paths of the run, and the text of the cells that print
wall-clock times), and records the sha256 of every file of ``figures/`` that
each notebook writes.  :func:`check` then says whether the published copies
still agree with ``figures/`` and with the source notebooks, so that a new
run of the figures without a new publication is caught by the tests.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from pathlib import Path

__all__ = ["check", "publish", "written_files"]

ROOT = Path(__file__).resolve().parents[1]
SOURCES = ROOT / "notebooks"
PUBLISHED = ROOT / "docs" / "notebooks"
FIGURES = ROOT / "figures"

_SAVEFIG = re.compile(r"savefig\(\s*\w+\s*,\s*\"([\w.-]+)\"")
_SAVE_TABLE = re.compile(r"save_table\((?:[^()]|\([^()]*\))*?,\s*\"([\w.-]+)\"")
_VOLATILE_CELL = ("execution", "papermill")
_VOLATILE_RUN = ("start_time", "end_time", "duration", "input_path", "output_path")


def _source(cell) -> str:
    return "".join(cell["source"]) if isinstance(cell["source"], list) else cell["source"]


def written_files(notebook: dict) -> list[str]:
    """The files of ``figures/`` a notebook's code writes under a literal
    name: ``NAME.png`` for each ``savefig(fig, "NAME")``, ``NAME.csv`` and
    ``NAME.md`` for each ``save_table(..., "NAME")``."""
    out = []
    for cell in notebook["cells"]:
        if cell["cell_type"] != "code":
            continue
        code = _source(cell)
        out += [f"{n}.png" for n in _SAVEFIG.findall(code)]
        out += [f"{n}{s}" for n in _SAVE_TABLE.findall(code) for s in (".csv", ".md")]
    return sorted(set(out))


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _timing_only(cell) -> bool:
    # A cell nbval ignores and that shows only text is a wall-clock print; one
    # that shows an image or HTML (an animation) is kept.
    if "NBVAL_IGNORE_OUTPUT" not in _source(cell):
        return False
    return all(o.get("output_type") == "stream" or set(o.get("data", {})) <= {"text/plain"}
               for o in cell.get("outputs", []))


def _smoke(notebook: dict) -> bool:
    return bool(notebook.get("metadata", {}).get("papermill", {}).get("parameters", {})
                .get("smoke", False))


def publish(executed, out=PUBLISHED, figures=FIGURES) -> list[Path]:
    """Copy a full run's executed notebooks into ``out``, ready to commit.

    Parameters
    ----------
    executed : path
        The folder ``crowdnav reproduce`` executed the notebooks into
        (``build/notebooks/``).
    out, figures : path
        Where to publish, and the figures the run wrote.

    Returns
    -------
    list of pathlib.Path
        The notebooks written.

    Raises
    ------
    ValueError
        For a smoke run's notebook, or one of the figures it names missing.
    """
    executed, out, figures = Path(executed), Path(out), Path(figures)
    paths = sorted(executed.glob("[0-9][0-9]_*.ipynb"))
    if not paths:
        raise ValueError(f"{executed}: no executed notebooks (NN_name.ipynb); run "
                         "`crowdnav reproduce` first")
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for path in paths:
        nb = json.loads(path.read_text())
        if _smoke(nb):
            raise ValueError(f"{path}: a smoke run (smoke=True); publish a full run only")
        for key in _VOLATILE_RUN:
            nb.get("metadata", {}).get("papermill", {}).pop(key, None)
        for cell in nb["cells"]:
            for key in _VOLATILE_CELL:
                cell.get("metadata", {}).pop(key, None)
            if cell["cell_type"] == "code" and _timing_only(cell):
                cell["outputs"] = []
        digests = {}
        for name in written_files(nb):
            target = figures / name
            if not target.is_file():
                raise ValueError(f"{path.name} writes {name}, but {target} does not exist")
            digests[name] = _sha256(target)
        nb["metadata"]["crowdnav"] = {"figures": digests}
        target = out / path.name
        tmp = target.with_name(f".{target.name}.tmp")
        tmp.write_text(json.dumps(nb, indent=1, ensure_ascii=False) + "\n")
        os.replace(tmp, target)
        written.append(target)
    return written


def check(published=PUBLISHED, figures=FIGURES, sources=SOURCES) -> list[str]:
    """What keeps the published notebooks from agreeing with ``figures/``
    and the source notebooks; an empty list when they agree."""
    problems = []
    for path in sorted(Path(published).glob("[0-9][0-9]_*.ipynb")):
        nb = json.loads(path.read_text())
        if _smoke(nb):
            problems.append(f"{path.name}: executed at smoke scale")
        recorded = nb.get("metadata", {}).get("crowdnav", {}).get("figures")
        if recorded is None:
            problems.append(f"{path.name}: no figure digests; publish it with "
                            "scripts/publish_notebooks.py")
            continue
        if sorted(recorded) != written_files(nb):
            problems.append(f"{path.name}: its digests do not cover the files it writes")
        for name, digest in recorded.items():
            target = Path(figures) / name
            if not target.is_file() or _sha256(target) != digest:
                problems.append(f"{path.name}: figures/{name} differs from the run published")
        source = Path(sources) / path.name
        code = lambda n: [_source(c) for c in n["cells"] if c["cell_type"] == "code"  # noqa: E731
                          and "injected-parameters" not in c.get("metadata", {}).get("tags", [])]
        if not source.is_file() or code(nb) != code(json.loads(source.read_text())):
            problems.append(f"{path.name}: its code differs from notebooks/{path.name}")
    return problems
