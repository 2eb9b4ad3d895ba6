"""Load the Grand Central trajectories, through a cache of the parsed files
keyed by the annotation digest (a changed file is never served from a stale
cache), and the scene's homography.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import time
import warnings
from pathlib import Path

import numpy as np

# The module, not its names: crowdnav.cache imports crowdnav.data.home in turn (and
# ``cache`` is load_grand_central's switch).
from crowdnav import cache as cache_files
from crowdnav.data.annotations import (
    RawAnnotations,
    annotation_files,
    digest_of,
    parse_all,
    read_annotation,
)
from crowdnav.data.home import DataError, annotation_dir, cache_dir, get_data_home
from crowdnav.data.trajectories import Trajectories, interpolate_gaps

__all__ = ["CACHE_FORMAT", "GAP_FILLS", "load_grand_central", "load_homography"]


CACHE_FORMAT = 2
"""Bump when the layout of the cached arrays changes (2: with their source's digest
and their own)."""

GAP_FILLS = ("linear", "none")


def load_grand_central(
    data_home: os.PathLike | str | None = None,
    min_length: int = 10,
    fill_gaps: str = "linear",
    cache: bool = True,
    progress: bool = False,
) -> Trajectories:
    """Load the Grand Central trajectories (paper, section III).

    Parameters
    ----------
    data_home : path-like, optional
        See :func:`~crowdnav.data.get_data_home`.
    min_length : int, default 10
        Keep pedestrians with at least this many annotated points (the
        paper's filter).  ``1`` keeps everyone, which is what a replay of the
        whole crowd wants.
    fill_gaps : {"linear", "none"}, default "linear"
        1,774 trajectories skip 1 to 4 steps somewhere.  ``"linear"``
        interpolates the missing steps (flagged in ``interpolated``) so a
        pedestrian is present on every step between its first and last, as
        the simulation contract requires; ``"none"`` keeps the annotated
        points only.
    cache : bool, default True
        Reuse (and write) a parsed copy in :func:`cache_dir`, keyed by the
        annotation digest.
    progress : bool, default False
        Show a progress bar while parsing.

    Returns
    -------
    Trajectories

    Raises
    ------
    DataError
        When the folder is missing (with how to fetch it) or a file is
        malformed (naming the file, line and column).
    """
    if int(min_length) != min_length or min_length < 1:
        raise ValueError(f"min_length must be a positive integer, got {min_length!r}")
    if fill_gaps not in GAP_FILLS:
        raise ValueError(f"fill_gaps must be one of {GAP_FILLS}, got {fill_gaps!r}")

    folder = annotation_dir(data_home)
    files = annotation_files(folder)
    contents = []  # read once, and only when needed

    def read():
        if not contents:
            contents.extend((p, read_annotation(p)) for p in files)
        return contents

    stats = _stat_key(files) if cache else None
    digest = _known_digest(folder, stats) if stats else None
    if digest is None:
        digest = digest_of((p.name, text) for p, text in read())
        if stats:
            _remember_digest(folder, stats, digest)
    raw = _load_raw(read, digest, cache, progress)

    keep = np.flatnonzero(np.diff(raw.offsets) >= min_length)
    n_steps = int(raw.step.max()) + 1
    if fill_gaps == "linear" and len(keep):
        offsets, step, xy, interpolated = interpolate_gaps(raw, keep)
        return Trajectories(raw.ped_id[keep], offsets, step, xy, interpolated, n_steps, digest)
    full = Trajectories(
        raw.ped_id, raw.offsets, raw.step, raw.xy, np.zeros(len(raw.step), bool), n_steps, digest
    )
    return full.subset(keep)


_SETTLED_NS = 2_000_000_000
"""Files modified less than this long ago are hashed every time: a file system
keeps modification times to a few milliseconds, so two writes of the same size
in quick succession could leave the same time (the "racy" case)."""


def _stat_key(files) -> str | None:
    """sha256 over every file's name, size and modification time; None while a
    file was modified within :data:`_SETTLED_NS`."""
    h = hashlib.sha256()
    newest = 0
    for p in files:
        try:
            st = p.stat()
        except OSError:  # unreadable: hashed (and named) by read_annotation
            return None
        newest = max(newest, st.st_mtime_ns)
        h.update(f"{p.name}\0{st.st_size}\0{st.st_mtime_ns}\n".encode())
    return h.hexdigest() if time.time_ns() - newest > _SETTLED_NS else None


def _digest_entry(folder: Path) -> Path:
    name = hashlib.sha256(str(folder.resolve()).encode()).hexdigest()[:16]
    return cache_dir() / f"annotation-digest-{name}.json"


def _known_digest(folder: Path, stats: str) -> str | None:
    """The annotation digest computed before for these files, if none of them has
    changed size or modification time since (then they are hashed again).

    Reading 12,684 files to hash them costs more than the parsed cache saves
    (0.6 s against 0.2 s for their sizes and times, measured); the digest is
    what ``crowdnav evaluate`` checks against the pinned one at every run.
    """
    try:
        saved = json.loads(_digest_entry(folder).read_text())
    except (OSError, ValueError):
        return None  # none yet, or unreadable: hashed again and rewritten
    digest = saved.get("digest") if isinstance(saved, dict) else None
    if (saved.get("stats") if isinstance(saved, dict) else None) != stats or not (
            isinstance(digest, str) and re.fullmatch(r"[0-9a-f]{64}", digest)):
        return None
    return digest


def _remember_digest(folder: Path, stats: str, digest: str) -> None:
    try:
        cache_files.write_text(_digest_entry(folder), json.dumps(
            {"folder": str(folder), "stats": stats, "digest": digest}))
    except OSError:
        pass  # a read-only cache: hashed again next time


def _load_raw(read, digest: str, cache: bool, progress: bool) -> RawAnnotations:
    """The parsed annotations of ``digest``, from the cache or parsed from
    ``read()`` (the ``(path, bytes)`` of every file)."""
    path = cache_dir() / f"grand-central-{digest[:20]}-v{CACHE_FORMAT}.npz"

    def parse():
        raw = parse_all(read(), progress)
        if cache:
            try:
                raw.save(path, digest)
            except OSError as err:
                warnings.warn(f"could not cache the parsed annotations in {path}: {err}",
                              stacklevel=4)
        return raw

    if not cache:
        return parse()
    # An unreadable entry (zero bytes, cut short, edited) is parsed again and
    # replaced, with one warning naming it: it never fails every later run.
    return cache_files.load_or_rebuild(path, lambda p: RawAnnotations.load(p, digest), parse)


def load_homography(data_home: os.PathLike | str | None = None) -> np.ndarray:
    """The image-to-world homography of the scene, ``(3, 3)`` (``grand-central/H.json``).

    It takes pixels in ``(y, x)`` order; see :func:`crowdnav.metrics.px_to_world`.
    """
    path = get_data_home(data_home) / "grand-central" / "H.json"
    try:
        h = np.asarray(json.loads(path.read_text())["homog"], dtype=np.float64)
    except FileNotFoundError:
        raise DataError(
            f"{path} is missing; run `crowdnav fetch grand-central` or set CROWDNAV_DATA.", path
        ) from None
    except (ValueError, KeyError, TypeError) as err:
        raise DataError(f"{path}: not a homography file ({err})", path) from None
    if h.shape != (3, 3):
        raise DataError(f"{path}: the homography is {h.shape}, expected (3, 3)", path)
    return h
