"""Copy generated tables, sentences and numbers into README.md and docs/*.md.

Three kinds of block, each replaced by what ``figures/`` (written by the notebooks)
holds now, so that no document carries a typed result:

* ``<!-- begin figures/NAME.md -->`` ... ``<!-- end -->``: the table ``figures/NAME.md``;
* ``<!-- begin generated:NAME -->`` ... ``<!-- end -->``: sentences that
  :data:`GENERATED` builds from ``figures/`` (the README's verdicts);
* ``<!-- value FILE | COLUMN=VALUE | ... | COLUMN [| digits=N] -->`` ... ``<!-- /value -->``:
  one number, the cell of ``figures/FILE`` (a CSV) in the one row whose columns equal
  the given values, written with ``N`` significant digits (3 unless told).

Run after ``crowdnav reproduce``::

    python scripts/update_readme.py

``tests/test_readme.py`` fails when a block is out of date, when a selector names no
row or several, and when a result number of the documents stands outside a block.
"""

import json
import re
import sys
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from crowdnav import findings  # noqa: E402  (the checkout's crowdnav, not an installed one)
from crowdnav.plotting import format_number  # noqa: E402

BLOCK = re.compile(r"(<!-- begin (figures/[\w.-]+\.md) -->\n)(.*?)(<!-- end -->)", re.S)
GENERATED_BLOCK = re.compile(r"(<!-- begin generated:([\w-]+) -->\n)(.*?)(<!-- end -->)", re.S)
VALUE = re.compile(r"(<!-- value (.+?) -->)(.*?)(<!-- /value -->)", re.S)

DOCUMENTS = ("README.md", "docs/results.md", "docs/running.md", "docs/training.md",
             "docs/glossary.md", "docs/exercises.md", "docs/design.md")
"""The documents whose tables, sentences and numbers are copied from figures/."""


def _figures(root: Path = ROOT) -> Path:
    return root / "figures"


def _read_csv(name: str, root: Path = ROOT) -> pd.DataFrame:
    path = _figures(root) / name
    if path.suffix != ".csv" or not path.is_file():
        raise ValueError(f"a value names {name!r}: no such CSV in figures/")
    return pd.read_csv(path, keep_default_na=False, na_values=[""])


def value(selector: str, root: Path = ROOT) -> str:
    """The text of one ``<!-- value ... -->`` block: ``FILE | COL=VAL | ... | COLUMN``
    with an optional last ``digits=N``."""
    parts = [p.strip() for p in selector.split("|")]
    digits = 3
    if parts and parts[-1].startswith("digits="):
        digits = int(parts.pop()[len("digits="):])
    if len(parts) < 2:
        raise ValueError(f"value {selector!r}: expected 'FILE | COL=VAL ... | COLUMN'")
    name, *filters, column = parts
    table = _read_csv(name, root)
    rows = table
    for f in filters:
        key, _, wanted = f.partition("=")
        if key not in table:
            raise ValueError(f"value {selector!r}: figures/{name} has no column {key!r}")
        rows = rows[rows[key].astype(str) == wanted]
    if len(rows) != 1:
        raise ValueError(f"value {selector!r}: {len(rows)} rows of figures/{name} match, "
                         "expected exactly one")
    if column not in rows:
        raise ValueError(f"value {selector!r}: figures/{name} has no column {column!r}")
    cell = rows[column].iloc[0]
    try:
        return str(format_number(float(cell), digits))
    except (TypeError, ValueError):
        return str(cell)


def _verdicts(root: Path) -> str:
    """The README's verdicts, on the held-out episodes: D* Lite's learned predictors paired
    against constant velocity, and the deep-RL robots against D* Lite + RandomForest."""
    pairs = _read_csv("05_paired.csv", root)
    held = pairs[pairs["episode set"] == "held-out"]
    lines = findings.pairs_found(held[held["a"] == "D* Lite + ConstantVelocity"], ("caused",))
    lines.append(findings.rl_summary(held))
    return findings.bullets(line for line in lines if line) + "\n"


def _grid_claim(root: Path) -> str:
    """The paper's Grid-SA-CADRL claim on the held-out episodes, by the paired test."""
    table = _read_csv("05_table_one_numbers.csv", root).set_index(["episode set", "method"])
    pairs = _read_csv("05_paired.csv", root)
    held = table.loc[["held-out"]]
    lines = findings._grid_claims(held, pairs)
    return findings.bullets(line.split(": ", 1)[1] for line in lines) + "\n"


def _draws(root: Path) -> str:
    """How far the headline rows move between two draws of held-out episodes."""
    return findings.draws_found(_read_csv("05_episode_draws.csv", root)) + "\n"


def _short_table(root: Path) -> str:
    """The README's short Table I, from the full headline table
    (:func:`crowdnav.findings.short_headline`)."""
    headline = _read_csv("05_table_one_headline.csv", root)
    short = findings.short_headline(headline).map(lambda v: format_number(v, 3))
    return short.to_markdown(index=False, disable_numparse=True) + "\n"


def _found(path: Path) -> int:
    """The bullets of an executed notebook's "What we found" (the output of the code cell
    after that heading)."""
    cells = json.loads(path.read_text())["cells"]
    heading = next(i for i, c in enumerate(cells) if c["cell_type"] == "markdown"
                   and "".join(c["source"]).startswith("## What we found"))
    cell = next(c for c in cells[heading + 1:] if c["cell_type"] == "code")
    text = "".join("".join(o.get("data", {}).get("text/markdown", ""))
                   for o in cell.get("outputs", []))
    return sum(line.startswith("* ") for line in text.splitlines())


def _findings_count(root: Path) -> str:
    """How many findings the published notebooks close with, and how many exercises."""
    published = sorted((root / "docs" / "notebooks").glob("[0-9][0-9]_*.ipynb"))
    if not published:
        raise ValueError("no executed notebooks in docs/notebooks/ to count findings in")
    found = [_found(p) for p in published]
    exercises = []
    for path in sorted((root / "notebooks").glob("[0-9][0-9]_*.ipynb")):
        cells = json.loads(path.read_text())["cells"]
        listed = [c for c in cells if "".join(c["source"]).startswith("## Exercises")]
        exercises.append(sum(bool(re.match(r"\d+\. \*\*\d\d\.\d", line))
                             for c in listed for line in "".join(c["source"]).splitlines()))
    def span(v):
        return f"{min(v)}" if min(v) == max(v) else f"{min(v)} to {max(v)}"
    return (f"closes with \"What we found\" ({span(found)} bullets computed from its own "
            f"tables) and {span(exercises)} exercises, whose solutions a test runs.\n")


def _stopped_by(stopped: dict) -> str:
    """Why a pinned model's training ended, from its MANIFEST ``stopped`` entry."""
    reason = stopped.get("reason", "")
    if reason in ("patience", "converged"):
        return "stopping rule"
    if "rule" in stopped:  # a cap reached while the paired rule still saw improvement
        return f"{reason}, not converged ({stopped['rule']})"
    return reason if stopped.get("converged", False) else f"{reason}, not converged"


def _stopped_at(stopped: dict) -> str:
    if "epoch" in stopped:
        return f"epoch {stopped['epoch']} (kept {stopped.get('best_epoch', stopped['epoch'])})"
    if "stopped at steps" in stopped:  # the paired rule: it stops, then keeps its best
        at = (f"{stopped['stopped at steps']:,} steps ({stopped['stopped at episodes']:,} "
              "episodes)")
        kept = stopped.get("best at steps", stopped["stopped at steps"])
        return at if kept == stopped["stopped at steps"] else f"{at}, kept {kept:,} steps"
    return f"{stopped['episodes']:,} episodes"


def _validation(entry: dict) -> str:
    """The validation a model was kept on, as its MANIFEST records it."""
    v = entry.get("validation", {})
    if "loss" in v:
        return f"loss {v['loss']:.4g} on {v.get('n_windows', 0):,} windows"
    if "MRP" in v:
        # The paired rule's runs validate on the dense set; the entries written before
        # that was recorded name the fixed set's size, which they did not use.
        dense = entry.get("settings", {}).get("dense")
        n, where = (dense["n"], " dense") if dense else (entry.get("n_validation", 0), "")
        return f"MRP {v['MRP']:.0f}, delay {v['delay (%)']:.2f}% on {n}{where} episodes"
    return ""


def _models_stopped(root: Path) -> str:
    """Where each pinned model stopped, why, and its processor time: ``models/MANIFEST``."""
    models = json.loads((root / "models" / "MANIFEST").read_text())["models"]
    rows = ["| model | stopped at | by | processor min | processor | validation |",
            "|---|---|---|---:|---|---|"]
    for name, entry in sorted(models.items()):
        stopped = entry.get("stopped", {})
        rows.append(f"| `{name}` | {_stopped_at(stopped)} | {_stopped_by(stopped)} | "
                    f"{entry.get('processor_seconds', float('nan')) / 60:.1f} | "
                    f"{entry.get('processor', '')} | {_validation(entry)} |")
    return "\n".join(rows) + "\n"


GENERATED = {"verdicts": _verdicts, "grid-claim": _grid_claim, "draws": _draws,
             "short-table": _short_table, "findings-count": _findings_count,
             "models-stopped": _models_stopped}
"""Sentences built from figures/ by name (``<!-- begin generated:NAME -->``)."""


def render(text: str, root: Path = ROOT) -> str:
    def table(match):
        return f"{match.group(1)}{(root / match.group(2)).read_text()}{match.group(4)}"

    def generated(match):
        if match.group(2) not in GENERATED:
            raise ValueError(f"no generated block {match.group(2)!r}: known are "
                             f"{sorted(GENERATED)}")
        return f"{match.group(1)}{GENERATED[match.group(2)](root)}{match.group(4)}"

    def number(match):
        return f"{match.group(1)}{value(match.group(2), root)}{match.group(4)}"

    text = BLOCK.sub(table, text)
    text = GENERATED_BLOCK.sub(generated, text)
    return VALUE.sub(number, text)


def main() -> int:
    for name in DOCUMENTS:
        path = ROOT / name
        text = path.read_text()
        new = render(text)
        if new != text:
            # Atomic: a temporary file beside the document, then a rename.
            tmp = path.with_name(f".{path.name}.tmp")
            tmp.write_text(new)
            tmp.replace(path)
            print(f"{name} updated")
        else:
            print(f"{name} already up to date")
    return 0


if __name__ == "__main__":
    sys.exit(main())
