"""Where the data lives, and the error that names a bad file.

:func:`get_data_home` names the data home: an explicit argument, else the
``CROWDNAV_DATA`` environment variable, else ``data/`` in the checkout.
``crowdnav fetch`` (:mod:`crowdnav.fetch`) downloads the pinned sources into
it.  Derived files go to :func:`cache_dir`, trained models to :func:`models_dir`.
"""

from __future__ import annotations

import os
from pathlib import Path

import pooch

__all__ = [
    "DataError",
    "annotation_dir",
    "cache_dir",
    "checkout_root",
    "get_data_home",
    "models_dir",
]


class DataError(ValueError):
    """A data file is missing, corrupt or not what the contract describes.

    The message names the file (and the position inside it, where there is
    one) and says how to fix it.

    Attributes
    ----------
    path : pathlib.Path or None
        The offending file or folder.
    """

    def __init__(self, message: str, path: os.PathLike | str | None = None):
        super().__init__(message)
        self.path = Path(path) if path is not None else None




def checkout_root() -> Path:
    """The source checkout this package runs from, else the working folder."""
    root = Path(__file__).resolve().parents[2]  # crowdnav/data/home.py -> the checkout
    if (root / "pyproject.toml").is_file():
        return root
    return Path.cwd()


def get_data_home(data_home: os.PathLike | str | None = None) -> Path:
    """The folder that holds (or will hold) the downloaded data sets.

    Parameters
    ----------
    data_home : path-like, optional
        Used as given when not None.  Otherwise ``$CROWDNAV_DATA``, else
        ``data/`` in the checkout.

    Returns
    -------
    pathlib.Path
        An absolute path; it need not exist yet.
    """
    if data_home is None:
        data_home = os.environ.get("CROWDNAV_DATA") or checkout_root() / "data"
    return Path(os.path.abspath(Path(data_home).expanduser()))


def cache_dir() -> Path:
    """Where derived files (the parsed annotations) are cached.

    ``$CROWDNAV_CACHE`` when set, else the user cache folder.  The cache is
    kept out of the data home on purpose: a shared data home may be
    read-only, and its contents should stay exactly what was downloaded.
    """
    env = os.environ.get("CROWDNAV_CACHE")
    if env:
        return Path(env).expanduser().absolute()
    return Path(pooch.os_cache("crowdnav"))


def models_dir() -> Path:
    """Where trained models are kept: ``$CROWDNAV_MODELS``, else ``models/``
    under :func:`cache_dir`.  Every saved model carries the metadata it was
    trained with, so a stale one is recognised and retrained.

    Raises
    ------
    DataError
        When it resolves to the checkout's ``models/``, whose pinned files the
        cache would replace.
    """
    env = os.environ.get("CROWDNAV_MODELS")
    folder = Path(env).expanduser().absolute() if env else cache_dir() / "models"
    # The cache's files are replaced at will (a retrain, a stale entry); the
    # pinned models are written only on purpose (``crowdnav train --out``).
    pinned = checkout_root() / "models"
    if folder.resolve() == pinned.resolve():
        raise DataError(f"CROWDNAV_MODELS={env} is the checkout's pinned models/ ({pinned}); "
                        "the model cache must be another folder", folder)
    return folder


def annotation_dir(data_home: os.PathLike | str | None = None) -> Path:
    """The ``grand-central/Annotation`` folder, checked to exist.

    Raises
    ------
    DataError
        When the folder is missing or holds no ``.txt`` file, with the
        command that fetches it.
    """
    home = get_data_home(data_home)
    folder = home / "grand-central" / "Annotation"
    if not folder.is_dir() or not any(folder.glob("*.txt")):
        raise DataError(
            f"The Grand Central annotations are not in {folder}. "
            f"Run `crowdnav fetch grand-central` to download them into {home}, "
            "or set CROWDNAV_DATA to a data home that has them.",
            folder,
        )
    return folder
