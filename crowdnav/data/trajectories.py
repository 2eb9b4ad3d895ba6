"""The :class:`Trajectories` container: every pedestrian's steps and px
positions stored flat, and the linear filling of the steps an annotation skips.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import numpy as np
import pandas as pd

from crowdnav import grid
from crowdnav.data.annotations import RawAnnotations

__all__ = ["Snapshot", "Trajectories", "Trajectory", "interpolate_gaps"]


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


def interpolate_gaps(raw: RawAnnotations, keep: np.ndarray) -> tuple[np.ndarray, ...]:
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
