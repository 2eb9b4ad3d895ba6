"""Prediction windows and the 31 hand-made features of the paper (section IV-A-2).

A *window* is one pedestrian at one step ``t``: its 5 past positions
``t-4 .. t`` (the last is the current one) and its 5 future positions
``t+1 .. t+5``.  :func:`make_windows` cuts every window out of a set of
trajectories at once, without a Python loop per window.

:func:`features` turns the past of each window into the paper's 31 numbers,
computed on grid coordinates ``(x / 30, y / 30)`` -- the paper's "five
previous grid positions", kept continuous (rounding to whole cells would
throw away what the camera measured):

=========  =====  ==========================================================
columns    count  formula (``i`` = 1..5 oldest to current, ``j`` = 1..4)
=========  =====  ==========================================================
x1..y5     10     absolute coordinates ``x_i, y_i``
dx1..dy4   8      steps ``dx_j = x_{j+1} - x_j``, ``dy_j = y_{j+1} - y_j``
s1..s4     4      step lengths ``s_j = hypot(dx_j, dy_j)``
s_mean     1      mean of ``s_j``
a1..a3     3      changes of step length ``a_k = s_{k+1} - s_k``
a_mean     1      mean of ``a_k``
th1..th4   4      movement angle ``atan2(dy_j, dx_j)`` in radians (0 for a stop)
=========  =====  ==========================================================
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crowdnav import grid

__all__ = ["FEATURE_NAMES", "N_FUTURE", "N_PAST", "Windows", "features", "make_windows",
           "pad_history", "scene_history"]

N_PAST = 5
N_FUTURE = 5

FEATURE_NAMES = (
    [f"{a}{i}" for i in range(1, 6) for a in ("x", "y")]
    + [f"{a}{j}" for j in range(1, 5) for a in ("dx", "dy")]
    + [f"s{j}" for j in range(1, 5)] + ["s_mean"]
    + [f"a{k}" for k in range(1, 4)] + ["a_mean"]
    + [f"th{j}" for j in range(1, 5)]
)
"""Names of the 31 feature columns, in order."""


@dataclass(frozen=True)
class Windows:
    """Past and future positions of many (pedestrian, step) pairs.

    Attributes
    ----------
    past : ndarray, shape (n, 5, 2)
        px positions at ``t-4 .. t``; ``past[:, -1]`` is the current one.
    future : ndarray, shape (n, 5, 2)
        px positions at ``t+1 .. t+5``.
    ped_id : ndarray of int, shape (n,)
    step : ndarray of int, shape (n,)
        The current step ``t``.
    """

    past: np.ndarray
    future: np.ndarray
    ped_id: np.ndarray
    step: np.ndarray

    def __len__(self) -> int:
        return len(self.ped_id)

    def __repr__(self) -> str:
        return f"Windows({len(self)} windows of {len(np.unique(self.ped_id))} pedestrians)"

    @property
    def current(self) -> np.ndarray:
        return self.past[:, -1]

    def subset(self, index) -> Windows:
        return Windows(self.past[index], self.future[index], self.ped_id[index], self.step[index])

    def sample(self, n: int, rng) -> Windows:
        """``n`` windows drawn without replacement (all of them if fewer)."""
        rng = np.random.default_rng(rng)
        if n >= len(self):
            return self
        return self.subset(np.sort(rng.choice(len(self), size=n, replace=False)))

    def sample_scenes(self, n: int, rng) -> Windows:
        """Every window of whole steps drawn at random until at least ``n`` windows
        (all of them if fewer): a smaller sample of *scenes*, for predictors that
        read a step's pedestrians all at once (Behavior-CNN runs once per step)."""
        rng = np.random.default_rng(rng)
        if n >= len(self):
            return self
        steps, counts = np.unique(self.step, return_counts=True)
        order = rng.permutation(len(steps))
        chosen = steps[order[: int(np.searchsorted(np.cumsum(counts[order]), n)) + 1]]
        return self.subset(np.flatnonzero(np.isin(self.step, chosen)))


def make_windows(trajectories, include_interpolated: bool = False) -> Windows:
    """Every window of 5 past and 5 future positions.

    Parameters
    ----------
    trajectories : crowdnav.data.Trajectories
        Gap-filled (the default of the loader), so consecutive rows are
        consecutive steps.
    include_interpolated : bool, default False
        Keep windows that touch interpolated rows.  By default errors are
        measured on annotated positions only.
    """
    lengths = trajectories.lengths
    owner = trajectories.row_trajectory
    position = np.arange(len(owner)) - trajectories.offsets[owner]
    current = np.flatnonzero(
        (position >= N_PAST - 1) & (position <= lengths[owner] - 1 - N_FUTURE)
    )
    rows = current[:, None] + np.arange(-(N_PAST - 1), N_FUTURE + 1)
    if len(rows) and not (np.diff(trajectories.step[rows], axis=1) == 1).all():
        raise ValueError("make_windows needs gap-filled trajectories (fill_gaps='linear')")
    if not include_interpolated:
        clean = ~trajectories.interpolated[rows].any(axis=1)
        current, rows = current[clean], rows[clean]
    xy = trajectories.xy[rows]
    return Windows(
        past=xy[:, :N_PAST],
        future=xy[:, N_PAST:],
        ped_id=trajectories.ped_id[owner[current]],
        step=trajectories.step[current],
    )


def pad_history(xy_list) -> np.ndarray:
    """Histories of up to 5 positions as one ``(n, 5, 2)`` array, each padded
    at the front by repeating its earliest position (docs/design.md, "Predictors")."""
    out = np.empty((len(xy_list), N_PAST, 2))
    for i, xy in enumerate(xy_list):
        xy = np.asarray(xy, dtype=np.float64)[-N_PAST:]
        if len(xy) == 0:
            raise ValueError(
                f"history {i} is empty; a pedestrian needs at least its current position"
            )
        out[i, N_PAST - len(xy):] = xy
        out[i, : N_PAST - len(xy)] = xy[0]
    return out


def scene_history(trajectories, t: int):
    """The pedestrians present at step ``t`` and their padded past.

    Returns
    -------
    ped_id : ndarray of int, shape (n,)
    past : ndarray, shape (n, 5, 2)
        Positions at ``t-4 .. t`` (gap-filled trajectories), padded for
        pedestrians who appeared less than 5 steps ago.
    """
    snap = trajectories.at_step(t)
    first = trajectories.first_step[snap.index]
    row_now = trajectories.offsets[snap.index] + (t - first)
    back = np.minimum(np.arange(N_PAST - 1, -1, -1)[None, :], (t - first)[:, None])
    past = trajectories.xy[row_now[:, None] - back]
    return snap.ped_id, past


def check_past(past) -> np.ndarray:
    past = np.asarray(past, dtype=np.float64)
    if past.ndim != 3 or past.shape[1:] != (N_PAST, 2):
        raise ValueError(
            f"histories must have shape (n, {N_PAST}, 2) (px, oldest first), got {past.shape}"
        )
    if not np.isfinite(past).all():
        raise ValueError("histories contain NaN or infinite positions")
    return past


def features(past) -> np.ndarray:
    """The paper's 31 features of each history, shape ``(n, 31)``.

    Parameters
    ----------
    past : array_like, shape (n, 5, 2)
        px positions, oldest first (see :data:`FEATURE_NAMES` and the module
        docstring for the formulas).
    """
    g = check_past(past) / grid.CELL_PX
    d = np.diff(g, axis=1)  # (n, 4, 2)
    s = np.hypot(d[..., 0], d[..., 1])  # (n, 4)
    a = np.diff(s, axis=1)  # (n, 3)
    theta = np.arctan2(d[..., 1], d[..., 0])
    return np.concatenate(
        [
            g.reshape(len(g), -1),
            d.reshape(len(g), -1),
            s, s.mean(axis=1, keepdims=True),
            a, a.mean(axis=1, keepdims=True),
            theta,
        ],
        axis=1,
    )
