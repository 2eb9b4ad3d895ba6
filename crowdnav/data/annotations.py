"""The Grand Central annotation files: their digest, and each file parsed and
validated, with errors that name the file, line and column.
"""

from __future__ import annotations

import hashlib
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

# The module, not its names: crowdnav.cache imports crowdnav.data.home in turn.
from crowdnav import cache, grid
from crowdnav.data.home import DataError

__all__ = [
    "FRAME_STEP",
    "RawAnnotations",
    "annotation_digest",
    "annotation_files",
    "digest_of",
    "parse_all",
    "parse_annotation",
    "read_annotation",
]


FRAME_STEP = 20
"""Video frames between two annotated frames; one simulation step."""

def annotation_files(folder: Path) -> list[Path]:
    return sorted(folder.glob("*.txt"), key=lambda p: p.name)


def read_annotation(path: Path) -> bytes:
    """The bytes of one annotation file; one line naming it when it cannot be
    read (a symbolic link that leads nowhere or loops, a folder, no permission)."""
    try:
        return path.read_bytes()
    except OSError as err:
        raise DataError(f"{path}: the annotation file cannot be read ({err.strerror})",
                        path) from None


def digest_of(named_contents) -> str:
    """sha256 over (base name, bytes) pairs, in the order given."""
    h = hashlib.sha256()
    for name, content in named_contents:
        h.update(name.encode("utf-8"))
        h.update(content)
    return h.hexdigest()


def annotation_digest(folder: os.PathLike | str) -> str:
    """The annotation digest of docs/design.md: sha256 over the ``.txt`` files
    sorted by name, feeding each file's base name (UTF-8) then its bytes."""
    files = annotation_files(Path(folder))
    return digest_of((p.name, read_annotation(p)) for p in files)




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


def parse_annotation(path: Path, text: bytes) -> np.ndarray:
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
class RawAnnotations:
    """All annotated points, file by file, before filtering and gap filling."""

    ped_id: np.ndarray  # (n,) int64
    offsets: np.ndarray  # (n + 1,) int64
    step: np.ndarray  # (N,) int64
    xy: np.ndarray  # (N, 2) float64

    def save(self, path: Path, source: str = "") -> None:
        """Write the arrays into ``path`` with ``source``, the digest of the annotation
        files they were parsed from, and the SHA-256 of their own bytes."""
        # Beside the target and renamed, so a crash never leaves a truncated
        # cache that a later load would trust.
        cache.save_npz(path, ped_id=self.ped_id, offsets=self.offsets, step=self.step, xy=self.xy,
                 source=np.array(source), sha256=np.array(self._digest()))

    def _digest(self) -> str:
        h = hashlib.sha256()
        for array in (self.ped_id, self.offsets, self.step, self.xy):
            h.update(np.ascontiguousarray(array).tobytes())
        return h.hexdigest()

    @classmethod
    def load(cls, path: Path, source: str | None = None) -> RawAnnotations:
        """Read a cache entry written by :meth:`save`, checked for consistency.

        Raises
        ------
        ValueError
            When the arrays are not what :meth:`save` writes (a file edited
            or damaged since; the zip's checksums catch most damage first),
            do not match their digest, or were parsed from other files than
            those of digest ``source`` (a valid entry swapped in).
        """
        # Our own handle: np.load leaks its file on a damaged zip.
        with open(path, "rb") as handle, np.load(handle, allow_pickle=False) as f:
            raw = cls(f["ped_id"], f["offsets"], f["step"], f["xy"])
            saved_source = str(f["source"]) if "source" in f else None
            saved_digest = str(f["sha256"]) if "sha256" in f else None
        if source is not None and saved_source != source:
            raise ValueError(f"parsed from other annotations (digest {str(saved_source)[:12]}, "
                             f"these are {source[:12]})")
        if saved_digest != raw._digest():
            raise ValueError("the arrays do not match their digest (altered or damaged)")
        n, total = len(raw.ped_id), len(raw.step)
        if not (raw.ped_id.dtype == raw.offsets.dtype == raw.step.dtype == np.int64
                and raw.xy.dtype == np.float64 and raw.ped_id.ndim == raw.step.ndim == 1
                and raw.xy.shape == (total, 2) and raw.offsets.shape == (n + 1,)
                and n and raw.offsets[0] == 0 and raw.offsets[-1] == total
                and (np.diff(raw.offsets) > 0).all() and (raw.step >= 0).all()
                and np.isfinite(raw.xy).all()):
            raise ValueError("the cached arrays are inconsistent")
        return raw


def parse_all(contents: list[tuple[Path, bytes]], progress: bool) -> RawAnnotations:
    items = contents
    if progress:
        items = tqdm(contents, desc="parsing annotations", leave=False)
    arrays = [parse_annotation(path, text) for path, text in items]
    lengths = np.array([len(a) for a in arrays], dtype=np.int64)
    points = np.concatenate(arrays)
    return RawAnnotations(
        ped_id=np.array([_ped_id(p) for p, _ in contents], dtype=np.int64),
        offsets=np.concatenate([[0], np.cumsum(lengths)]),
        step=(points[:, 2] // FRAME_STEP).astype(np.int64),
        xy=np.ascontiguousarray(points[:, :2]),
    )
