"""Shared fixtures.  Tests that need the real data reach it through
``$CROWDNAV_DATA``; without it they skip, unless ``CROWDNAV_REQUIRE_DATA=1``
(as in CI) turns the skip into a failure."""

import os
import tempfile
from pathlib import Path

import pytest


def pytest_configure(config):
    # Absolute paths: nbval starts its kernels in the notebook's folder.
    if os.environ.get("CROWDNAV_DATA"):
        os.environ["CROWDNAV_DATA"] = str(Path(os.environ["CROWDNAV_DATA"]).absolute())
    scratch = Path(tempfile.mkdtemp(prefix="crowdnav-tests-"))
    os.environ.setdefault("CROWDNAV_CACHE", str(scratch / "cache"))
    os.environ["CROWDNAV_FIGURES"] = str(scratch / "figures")


@pytest.fixture(scope="session")
def real_data_home() -> Path:
    """The full data home (``$CROWDNAV_DATA``)."""
    home = os.environ.get("CROWDNAV_DATA")
    if home and (Path(home) / "grand-central" / "Annotation").is_dir():
        return Path(home)
    message = "set CROWDNAV_DATA to a full data home (e.g. ../shared/data) to run this test"
    if os.environ.get("CROWDNAV_REQUIRE_DATA") == "1":
        pytest.fail(message)
    pytest.skip(message)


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
