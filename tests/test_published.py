"""The executed full-run notebooks in docs/notebooks/ agree with figures/ and
with the source notebooks (crowdnav.publish)."""

import json
from pathlib import Path

import pytest

from crowdnav import publish

ROOT = Path(__file__).resolve().parents[1]


def _executed(tmp_path, smoke=False, timing="fit 12.3 s"):
    """One executed notebook as papermill leaves it, and the figures it wrote."""
    figures = tmp_path / "figures"
    figures.mkdir()
    (figures / "fig1.png").write_bytes(b"png bytes")
    for suffix in (".csv", ".md"):
        (figures / f"X{suffix}").write_text("a,b\n1,2\n")
    run = {"start_time": "2026-12-16T06:10:30", "end_time": "2026-12-16T06:10:40",
           "duration": 9.5, "parameters": {"smoke": smoke}}
    cells = [
        {"cell_type": "code", "source": "smoke = False", "outputs": [],
         "metadata": {"tags": ["parameters"], "papermill": {"duration": 0.1},
                      "execution": {"iopub.status.busy": "2026-12-16T06:10:31"}}},
        {"cell_type": "code", "metadata": {},
         "source": 'plotting.save_table(counts.reset_index(names="q"), "X")\n'
                   'plotting.savefig(fig, "fig1")',
         "outputs": [{"output_type": "display_data", "data": {"image/png": "AAAA"}}]},
        {"cell_type": "code", "metadata": {}, "source": "# NBVAL_IGNORE_OUTPUT\nprint(t)",
         "outputs": [{"output_type": "stream", "name": "stdout", "text": timing}]},
    ]
    executed = tmp_path / "executed"
    executed.mkdir()
    nb = {"cells": cells, "metadata": {"papermill": run}, "nbformat": 4, "nbformat_minor": 5}
    (executed / "01_data.ipynb").write_text(json.dumps(nb))
    sources = tmp_path / "sources"
    sources.mkdir()
    source = {**nb, "cells": [{**c, "outputs": []} for c in cells]}
    (sources / "01_data.ipynb").write_text(json.dumps(source))
    return executed, figures, sources


def test_publish_strips_what_changes_between_runs_and_keeps_the_outputs(tmp_path):
    executed, figures, sources = _executed(tmp_path)
    out = tmp_path / "docs"
    [path] = publish.publish(executed, out, figures)
    nb = json.loads(path.read_text())
    assert "start_time" not in nb["metadata"]["papermill"]
    assert nb["metadata"]["papermill"]["parameters"] == {"smoke": False}
    assert all("execution" not in c["metadata"] and "papermill" not in c["metadata"]
               for c in nb["cells"])
    assert nb["cells"][1]["outputs"][0]["data"]["image/png"] == "AAAA"  # the figure stays
    assert nb["cells"][2]["outputs"] == []  # the wall-clock print goes
    assert sorted(nb["metadata"]["crowdnav"]["figures"]) == ["X.csv", "X.md",
                                                              "fig1.png"]
    # Two runs that differ only in their timings publish the same bytes.
    again = tmp_path / "again"
    again.mkdir()
    executed2, figures2, _ = _executed(again, timing="fit 99.9 s")
    [path2] = publish.publish(executed2, again / "docs", figures2)
    assert path2.read_bytes() == path.read_bytes()
    assert publish.check(out, figures, sources) == []


def test_check_catches_figures_rerun_without_publishing_and_stale_code(tmp_path):
    executed, figures, sources = _executed(tmp_path)
    out = tmp_path / "docs"
    publish.publish(executed, out, figures)
    (figures / "X.csv").write_text("a,b\n1,3\n")
    assert publish.check(out, figures, sources) == [
        "01_data.ipynb: figures/X.csv differs from the run published"]
    nb = json.loads((sources / "01_data.ipynb").read_text())
    nb["cells"][1]["source"] += "\nmore = 1"
    (sources / "01_data.ipynb").write_text(json.dumps(nb))
    assert any("code differs" in p for p in publish.check(out, figures, sources))


def test_a_smoke_run_is_not_published(tmp_path):
    executed, figures, _ = _executed(tmp_path, smoke=True)
    with pytest.raises(ValueError, match="smoke run"):
        publish.publish(executed, tmp_path / "docs", figures)


def test_the_written_files_are_read_from_the_real_notebooks():
    nb = json.loads((ROOT / "notebooks" / "04_planning.ipynb").read_text())
    files = publish.written_files(nb)
    assert "fig8_collision_types.png" in files and "04_held_out_summary.csv" in files


def test_the_published_notebooks_agree_with_figures():
    published = sorted(publish.PUBLISHED.glob("[0-9][0-9]_*.ipynb"))
    if not published:
        pytest.skip("docs/notebooks/ holds no executed full-run notebooks yet: run "
                    "`crowdnav reproduce`, then `python scripts/publish_notebooks.py "
                    "build/notebooks`")
    assert [p.name for p in published] == [p.name for p in
                                           sorted(publish.SOURCES.glob("[0-9][0-9]_*.ipynb"))]
    assert publish.check() == []
