"""Locate, parse and validate the data sets; the :class:`Trajectories` container.

The Grand Central annotations (Yi, Li, Wang, CVPR 2015; the paper's section
III) are 12,684 text files, one per pedestrian, each a whitespace-separated
list of ``x y frame`` triplets in pixels of the 1920x1080 frame.  Frames run
0..120000 in steps of 20 video frames; one step of crowdnav is one annotated
frame (0.8 s).

Where the data lives
--------------------
:func:`data_home` names the folder: an explicit argument, else the
``CROWDNAV_DATA`` environment variable, else ``data/`` in the checkout.
``crowdnav fetch`` (:mod:`crowdnav.fetch`) downloads the pinned sources into
it.  The parsed annotations are cached in :func:`cache_dir` under a name
that contains the annotation digest, so a changed file is never served from
a stale cache.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import time
import warnings
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import NamedTuple

import numpy as np

from crowdnav import grid
from crowdnav.cache import load_or_rebuild, save_npz, write_text

__all__ = [
    "DataError",
    "Snapshot",
    "Trajectories",
    "Trajectory",
    "annotation_digest",
    "annotation_dir",
    "cache_dir",
    "get_data_home",
    "load_grand_central",
    "load_homography",
    "models_dir",
]

FRAME_STEP = 20
"""Video frames between two annotated frames; one simulation step."""

CACHE_FORMAT = 1
"""Bump when the layout of the cached arrays changes."""

GAP_FILLS = ("linear", "none")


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


# --------------------------------------------------------------------------
# where things live


def checkout_root() -> Path:
    """The source checkout this package runs from, else the working folder."""
    root = Path(__file__).resolve().parents[1]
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
    import pooch  # only for its platform-aware cache location

    return Path(pooch.os_cache("crowdnav"))


def models_dir() -> Path:
    """Where trained models are kept: ``$CROWDNAV_MODELS``, else ``models/``
    under :func:`cache_dir`.  Every saved model carries the metadata it was
    trained with, so a stale one is recognised and retrained."""
    env = os.environ.get("CROWDNAV_MODELS")
    return Path(env).expanduser().absolute() if env else cache_dir() / "models"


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


def _annotation_files(folder: Path) -> list[Path]:
    return sorted(folder.glob("*.txt"), key=lambda p: p.name)


def _digest_of(named_contents) -> str:
    """sha256 over (base name, bytes) pairs, in the order given."""
    h = hashlib.sha256()
    for name, content in named_contents:
        h.update(name.encode("utf-8"))
        h.update(content)
    return h.hexdigest()


def annotation_digest(folder: os.PathLike | str) -> str:
    """The annotation digest of docs/design.md: sha256 over the ``.txt`` files
    sorted by name, feeding each file's base name (UTF-8) then its bytes."""
    files = _annotation_files(Path(folder))
    return _digest_of((p.name, p.read_bytes()) for p in files)


# --------------------------------------------------------------------------
# parsing and validation


def _token_position(text: bytes, index: int) -> tuple[int, int]:
    """1-based (line, column) of the index-th whitespace-separated token."""
    for i, match in enumerate(re.finditer(rb"\S+", text)):
        if i == index:
            line = text.count(b"\n", 0, match.start()) + 1
            column = match.start() - (text.rfind(b"\n", 0, match.start()) + 1) + 1
            return line, column
    raise IndexError(index)  # pragma: no cover - callers pass a valid index


def _where(path: Path, text: bytes, token_index: int) -> str:
    line, column = _token_position(text, token_index)
    return f"{path}, line {line}, column {column}"


def _parse_annotation(path: Path, text: bytes) -> np.ndarray:
    """One annotation file as an ``(k, 3)`` array of ``x, y, frame``.

    Raises
    ------
    DataError
        Naming the file and the line and column of the first bad value.
    """
    tokens = text.split()
    if not tokens:
        raise DataError(f"{path}: the file is empty (expected `x y frame` triplets).", path)
    try:
        values = np.array(tokens, dtype=np.float64)
    except ValueError:
        bad = next(i for i, t in enumerate(tokens) if not _is_number(t))
        raise DataError(
            f"{_where(path, text, bad)}: {tokens[bad].decode(errors='replace')!r} "
            "is not a number.",
            path,
        ) from None
    if not np.isfinite(values).all():
        bad = int(np.flatnonzero(~np.isfinite(values))[0])
        raise DataError(f"{_where(path, text, bad)}: {values[bad]} is not a finite number.", path)
    if len(values) % 3:
        raise DataError(
            f"{path}: {len(values)} numbers, which is not a multiple of 3 "
            "(each point is an `x y frame` triplet).",
            path,
        )
    points = values.reshape(-1, 3)
    _check_points(path, text, points)
    return points


def _is_number(token: bytes) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def _check_points(path: Path, text: bytes, points: np.ndarray) -> None:
    x, y, frame = points.T
    for column, values, limit in ((0, x, grid.WIDTH_PX), (1, y, grid.HEIGHT_PX)):
        outside = (values < 0) | (values > limit)
        if outside.any():
            k = int(np.flatnonzero(outside)[0])
            axis = "xy"[column]
            raise DataError(
                f"{_where(path, text, 3 * k + column)}: {axis} = {values[k]:g} is outside "
                f"the {grid.WIDTH_PX}x{grid.HEIGHT_PX} frame (0..{limit}).",
                path,
            )
    bad_frame = (frame < 0) | (frame % FRAME_STEP != 0)
    if bad_frame.any():
        k = int(np.flatnonzero(bad_frame)[0])
        raise DataError(
            f"{_where(path, text, 3 * k + 2)}: frame {frame[k]:g} is not a non-negative "
            f"multiple of {FRAME_STEP}.",
            path,
        )
    not_increasing = np.diff(frame) <= 0
    if not_increasing.any():
        k = int(np.flatnonzero(not_increasing)[0]) + 1
        raise DataError(
            f"{_where(path, text, 3 * k + 2)}: frame {frame[k]:g} does not increase "
            f"(the previous point has frame {frame[k - 1]:g}).",
            path,
        )


def _ped_id(path: Path) -> int:
    if not path.stem.isdigit():
        raise DataError(
            f"{path}: annotation files are named by their pedestrian number "
            "(NNNNNN.txt); this name is not a number.",
            path,
        )
    return int(path.stem)


@dataclass(frozen=True)
class _Raw:
    """All annotated points, file by file, before filtering and gap filling."""

    ped_id: np.ndarray  # (n,) int64
    offsets: np.ndarray  # (n + 1,) int64
    step: np.ndarray  # (N,) int64
    xy: np.ndarray  # (N, 2) float64

    def save(self, path: Path) -> None:
        # Beside the target and renamed, so a crash never leaves a truncated
        # cache that a later load would trust.
        save_npz(path, ped_id=self.ped_id, offsets=self.offsets, step=self.step, xy=self.xy)

    @classmethod
    def load(cls, path: Path) -> _Raw:
        """Read a cache entry written by :meth:`save`, checked for consistency.

        Raises
        ------
        ValueError
            When the arrays are not what :meth:`save` writes (a file edited
            or damaged since; the zip's checksums catch most damage first).
        """
        # Our own handle: np.load leaks its file on a damaged zip.
        with open(path, "rb") as handle, np.load(handle, allow_pickle=False) as f:
            raw = cls(f["ped_id"], f["offsets"], f["step"], f["xy"])
        n, total = len(raw.ped_id), len(raw.step)
        if not (raw.ped_id.dtype == raw.offsets.dtype == raw.step.dtype == np.int64
                and raw.xy.dtype == np.float64 and raw.ped_id.ndim == raw.step.ndim == 1
                and raw.xy.shape == (total, 2) and raw.offsets.shape == (n + 1,)
                and n and raw.offsets[0] == 0 and raw.offsets[-1] == total
                and (np.diff(raw.offsets) > 0).all() and (raw.step >= 0).all()
                and np.isfinite(raw.xy).all()):
            raise ValueError("the cached arrays are inconsistent")
        return raw


def _parse_all(contents: list[tuple[Path, bytes]], progress: bool) -> _Raw:
    items = contents
    if progress:
        from tqdm.auto import tqdm

        items = tqdm(contents, desc="parsing annotations", leave=False)
    arrays = [_parse_annotation(path, text) for path, text in items]
    lengths = np.array([len(a) for a in arrays], dtype=np.int64)
    points = np.concatenate(arrays)
    return _Raw(
        ped_id=np.array([_ped_id(p) for p, _ in contents], dtype=np.int64),
        offsets=np.concatenate([[0], np.cumsum(lengths)]),
        step=(points[:, 2] // FRAME_STEP).astype(np.int64),
        xy=np.ascontiguousarray(points[:, :2]),
    )


# --------------------------------------------------------------------------
# the container


class Trajectory(NamedTuple):
    """One pedestrian: its steps and px positions (views into the container)."""

    ped_id: int
    step: np.ndarray
    xy: np.ndarray
    interpolated: np.ndarray


class Snapshot(NamedTuple):
    """The pedestrians present at one step."""

    index: np.ndarray  # trajectory indices into the container
    ped_id: np.ndarray
    xy: np.ndarray  # (n, 2) px


@dataclass(frozen=True, eq=False)
class Trajectories:
    """Pedestrian trajectories stored flat, one row per (pedestrian, step).

    Rows of trajectory ``i`` are ``offsets[i]:offsets[i + 1]``, in increasing
    step order.  After linear gap filling every trajectory covers each step
    from its first to its last, and ``interpolated`` flags the filled rows.

    Attributes
    ----------
    ped_id : ndarray of int, shape (n,)
        The annotation file number of each trajectory.
    offsets : ndarray of int, shape (n + 1,)
    step : ndarray of int, shape (N,)
    xy : ndarray of float, shape (N, 2)
        Pixel positions, ``x`` then ``y``.
    interpolated : ndarray of bool, shape (N,)
    n_steps : int
        Steps in the recording (6,001 for Grand Central), whether or not any
        kept trajectory reaches the last one.
    digest : str
        The annotation digest of the files they came from.
    """

    ped_id: np.ndarray
    offsets: np.ndarray
    step: np.ndarray
    xy: np.ndarray
    interpolated: np.ndarray
    n_steps: int
    digest: str = ""

    def __len__(self) -> int:
        return len(self.ped_id)

    def __getitem__(self, i: int) -> Trajectory:
        if not -len(self) <= i < len(self):
            raise IndexError(f"trajectory index {i} out of range for {len(self)} trajectories")
        i = i % len(self)
        rows = slice(self.offsets[i], self.offsets[i + 1])
        return Trajectory(
            int(self.ped_id[i]), self.step[rows], self.xy[rows], self.interpolated[rows]
        )

    def __iter__(self):
        return (self[i] for i in range(len(self)))

    def __repr__(self) -> str:
        return (
            f"Trajectories({len(self)} pedestrians, {len(self.step)} points, "
            f"{self.n_steps} steps, {int(self.interpolated.sum())} interpolated)"
        )

    @property
    def lengths(self) -> np.ndarray:
        """Rows per trajectory (annotated and interpolated)."""
        return np.diff(self.offsets)

    @cached_property
    def n_annotated(self) -> np.ndarray:
        """Annotated (not interpolated) points per trajectory."""
        return np.add.reduceat(~self.interpolated, self.offsets[:-1]) if len(self) else self.lengths

    @cached_property
    def first_step(self) -> np.ndarray:
        return self.step[self.offsets[:-1]]

    @cached_property
    def last_step(self) -> np.ndarray:
        return self.step[self.offsets[1:] - 1]

    @cached_property
    def row_trajectory(self) -> np.ndarray:
        """For every row, the index of its trajectory."""
        return np.repeat(np.arange(len(self)), self.lengths)

    @cached_property
    def cells(self) -> np.ndarray:
        """Every row's grid cell, ``(N, 2)`` as ``(row, col)``."""
        return grid.px_to_cell(self.xy)

    @cached_property
    def _by_step(self) -> tuple[np.ndarray, np.ndarray]:
        order = np.argsort(self.step, kind="stable")
        bounds = np.searchsorted(self.step[order], np.arange(self.n_steps + 1))
        return order, bounds

    def rows_at(self, t: int) -> np.ndarray:
        """Row numbers of every pedestrian present at step ``t``."""
        if not 0 <= t < self.n_steps:
            return np.empty(0, dtype=np.int64)
        order, bounds = self._by_step
        return order[bounds[t] : bounds[t + 1]]

    def at_step(self, t: int) -> Snapshot:
        """Who is where at step ``t``, in O(pedestrians present)."""
        rows = self.rows_at(t)
        index = self.row_trajectory[rows]
        return Snapshot(index, self.ped_id[index], self.xy[rows])

    def count_per_step(self) -> np.ndarray:
        """Pedestrians present at each step, shape ``(n_steps,)``."""
        return np.diff(self._by_step[1])

    def subset(self, indices) -> Trajectories:
        """The trajectories at ``indices`` (ints or a boolean mask), in that order."""
        indices = np.arange(len(self))[np.asarray(indices)]
        lengths = self.lengths[indices]
        rows = _ranges(self.offsets[indices], lengths)
        return Trajectories(
            ped_id=self.ped_id[indices],
            offsets=np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64),
            step=self.step[rows],
            xy=self.xy[rows],
            interpolated=self.interpolated[rows],
            n_steps=self.n_steps,
            digest=self.digest,
        )

    def select(self, ped_ids) -> Trajectories:
        """The trajectories of the given pedestrian ids (ids not kept are ignored)."""
        return self.subset(np.flatnonzero(np.isin(self.ped_id, np.asarray(ped_ids))))

    def to_frame(self):
        """A long :class:`pandas.DataFrame`: ``ped_id, step, x, y, interpolated``."""
        import pandas as pd

        return pd.DataFrame(
            {
                "ped_id": self.ped_id[self.row_trajectory],
                "step": self.step,
                "x": self.xy[:, 0],
                "y": self.xy[:, 1],
                "interpolated": self.interpolated,
            }
        )


def _ranges(starts: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """The concatenation of ``arange(s, s + n)`` for every start and length."""
    total = int(lengths.sum())
    bases = np.repeat(starts - np.concatenate([[0], np.cumsum(lengths)[:-1]]), lengths)
    return (bases + np.arange(total)).astype(np.int64)


def _fill_gaps(raw: _Raw, keep: np.ndarray) -> tuple[np.ndarray, ...]:
    """Place the kept trajectories' points on every step from first to last,
    filling skipped steps by linear interpolation between their neighbours."""
    starts, ends = raw.offsets[:-1][keep], raw.offsets[1:][keep]
    first, last = raw.step[starts], raw.step[ends - 1]
    out_lengths = last - first + 1
    out_offsets = np.concatenate([[0], np.cumsum(out_lengths)]).astype(np.int64)
    n_out = int(out_offsets[-1])

    src_rows = _ranges(starts, ends - starts)
    src_traj = np.repeat(np.arange(len(starts)), ends - starts)
    dest = out_offsets[src_traj] + raw.step[src_rows] - first[src_traj]

    step = np.repeat(first - out_offsets[:-1], out_lengths) + np.arange(n_out)
    xy = np.empty((n_out, 2))
    known = np.zeros(n_out, dtype=bool)
    xy[dest], known[dest] = raw.xy[src_rows], True

    # Each hole lies strictly inside one trajectory (first and last steps
    # are annotated), so its nearest known rows before and after are its
    # trajectory's neighbours on either side of the gap.
    position = np.arange(n_out)
    before = np.maximum.accumulate(np.where(known, position, -1))
    after = np.minimum.accumulate(np.where(known, position, n_out)[::-1])[::-1]
    holes = np.flatnonzero(~known)
    lo, hi = before[holes], after[holes]
    w = ((step[holes] - step[lo]) / (step[hi] - step[lo]))[:, None]
    xy[holes] = xy[lo] + w * (xy[hi] - xy[lo])
    return out_offsets, step, xy, ~known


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
        See :func:`data_home`.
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
    files = _annotation_files(folder)
    contents = []  # read once, and only when needed

    def read():
        if not contents:
            contents.extend((p, p.read_bytes()) for p in files)
        return contents

    stats = _stat_key(files) if cache else None
    digest = _known_digest(folder, stats) if stats else None
    if digest is None:
        digest = _digest_of((p.name, text) for p, text in read())
        if stats:
            _remember_digest(folder, stats, digest)
    raw = _load_raw(read, digest, cache, progress)

    keep = np.flatnonzero(np.diff(raw.offsets) >= min_length)
    n_steps = int(raw.step.max()) + 1
    if fill_gaps == "linear" and len(keep):
        offsets, step, xy, interpolated = _fill_gaps(raw, keep)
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
        st = p.stat()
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
        write_text(_digest_entry(folder), json.dumps({"folder": str(folder), "stats": stats,
                                                      "digest": digest}))
    except OSError:
        pass  # a read-only cache: hashed again next time


def _load_raw(read, digest: str, cache: bool, progress: bool) -> _Raw:
    """The parsed annotations of ``digest``, from the cache or parsed from
    ``read()`` (the ``(path, bytes)`` of every file)."""
    path = cache_dir() / f"grand-central-{digest[:20]}-v{CACHE_FORMAT}.npz"

    def parse():
        raw = _parse_all(read(), progress)
        if cache:
            try:
                raw.save(path)
            except OSError as err:
                warnings.warn(f"could not cache the parsed annotations in {path}: {err}",
                              stacklevel=4)
        return raw

    if not cache:
        return parse()
    # An unreadable entry (zero bytes, cut short, edited) is parsed again and
    # replaced, with one warning naming it: it never fails every later run.
    return load_or_rebuild(path, _Raw.load, parse)


def load_homography(data_home: os.PathLike | str | None = None) -> np.ndarray:
    """The image-to-world homography of the scene, ``(3, 3)`` (``grand-central/H.json``).

    It takes pixels in ``(y, x)`` order; see :func:`crowdnav.metrics.px_to_world`.
    """
    import json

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
