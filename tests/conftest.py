"""Shared fixtures.  Tests that need the real data find it in the data home
(``$CROWDNAV_DATA``, else ``data/``); without it they skip, unless
``CROWDNAV_REQUIRE_DATA=1`` (as in CI) turns the skip into a failure."""

import os
import shutil
import tempfile
from pathlib import Path

import pytest
from hypothesis.configuration import set_hypothesis_home_dir

_scratch: Path | None = None


def pytest_configure(config):
    global _scratch
    # Absolute paths: nbval starts its kernels in the notebook's folder.
    if os.environ.get("CROWDNAV_DATA"):
        os.environ["CROWDNAV_DATA"] = str(Path(os.environ["CROWDNAV_DATA"]).absolute())
    _scratch = Path(tempfile.mkdtemp(prefix="crowdnav-tests-"))
    os.environ.setdefault("CROWDNAV_CACHE", str(_scratch / "cache"))
    os.environ["CROWDNAV_FIGURES"] = str(_scratch / "figures")
    # Hypothesis keeps what it learns in .hypothesis/ of the working folder (the
    # checkout): the tests write only into temporary folders.
    set_hypothesis_home_dir(_scratch / "hypothesis")


def pytest_collection_modifyitems(config, items):
    # One xdist group per test module, and one for all the notebooks: nbval runs a
    # notebook's cells in order in one kernel, and notebook 04 loads the forest that
    # notebook 03 saved, so the notebooks must share a worker and run in file order.
    for item in items:
        module = item.nodeid.split("::")[0]
        group = "notebooks" if module.endswith(".ipynb") else module
        item.add_marker(pytest.mark.xdist_group(group))


def pytest_unconfigure(config):
    # The figures and caches of a run (some 16 MB) are of no use after it.
    if _scratch is not None:
        shutil.rmtree(_scratch, ignore_errors=True)


@pytest.fixture(scope="session")
def real_data_home() -> Path:
    """The full data home: ``$CROWDNAV_DATA``, else ``data/`` in the checkout."""
    from crowdnav.data import get_data_home

    home = get_data_home()
    if (home / "grand-central" / "Annotation").is_dir():
        return home
    message = f"no data in {home}: run `crowdnav fetch` or set CROWDNAV_DATA to a data home"
    if os.environ.get("CROWDNAV_REQUIRE_DATA") == "1":
        pytest.fail(message)
    pytest.skip(message)


@pytest.fixture
def kernel_env(monkeypatch):
    """``reproduce.run`` sets these for its kernels; restore them afterwards."""
    for name in ("PYTHONPATH", "CROWDNAV_DATA", "CROWDNAV_FIGURES"):
        if name in os.environ:
            monkeypatch.setenv(name, os.environ[name])
        else:
            monkeypatch.delenv(name, raising=False)


@pytest.fixture(scope="session")
def grand_central(real_data_home):
    from crowdnav.data import load_grand_central

    return load_grand_central(real_data_home, min_length=1)


@pytest.fixture
def write_annotations(tmp_path):
    """Write annotation files into a fresh data home; returns the home."""

    def write(files: dict[str, str]) -> Path:
        folder = tmp_path / "home" / "grand-central" / "Annotation"
        folder.mkdir(parents=True, exist_ok=True)
        for name, text in files.items():
            (folder / name).write_text(text)
        return tmp_path / "home"

    return write
