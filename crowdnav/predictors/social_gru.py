"""A sequence predictor that sees the crowd: a GRU over each pedestrian's past
with an occupancy pooling grid of its neighbourhood (not in the paper).

The model follows the O-LSTM of Alahi et al., "Social LSTM: Human trajectory
prediction in crowded spaces", CVPR 2016 (section 3.1, "Occupancy map
LSTM"): at every past step the recurrent unit reads the pedestrian's own
move and a grid of how many others stand around it; here a GRU (Cho et al.
2014) in place of the LSTM, and the planner's own 30 px cells as the pooling
grid's bins.  Like Social LSTM it outputs a Gaussian per future step
(diagonal here), trained by its negative log-likelihood: its mean is the
point forecast, and the probability mass it puts on each cell is the
calibrated occupancy forecast of :class:`SocialGRU` with ``tau`` set.

Inputs
------
For a pedestrian at step ``t``, :data:`HISTORY` steps ``t-7 .. t``: its
positions (from the recording it was given by :meth:`SocialGRU.observe`,
padded at the front by repeating the earliest, as
:func:`crowdnav.features.scene_history` pads), and at each of those steps
the :data:`POOL` x :data:`POOL` cells centred on its own cell, each holding
the number of *other* pedestrians in it (at most :data:`POOL_CAP`).  Only
steps up to ``t`` are read: nothing of the future.

The occupancy forecast
----------------------
A cell's chance at ``t+k`` is, by default, the chance that someone's path
marks it as the truth is marked (:func:`path_probabilities`: the segment from
``t+k-1`` to ``t+k``, so a jump of two cells marks the cell in between),
from fixed draws of the Gaussians; :func:`cell_probabilities` is the
chance that someone stands in it at ``t+k``.

Pedestrians that share a cell
-----------------------------
Each pedestrian is its own sequence, so two in one cell are both forecast
(Behavior-CNN's displacement volume keeps one of them, see
:mod:`crowdnav.predictors.behavior_cnn`); each sees the other as a count of
one in the centre bin of its pooling grid, and the occupancy forecast of a
cell is the chance that *anyone* is in it, ``1 - prod(1 - p_i)``.
"""

from __future__ import annotations

import numpy as np
import torch
from scipy.special import ndtr
from torch import nn

from crowdnav import grid
from crowdnav.features import N_FUTURE, N_PAST, check_past, make_windows
from crowdnav.predictors.base import (
    PACKED_BYTES,
    TABLE_BLOCK,
    Predictor,
    histories_of_steps,
    pack,
)
from crowdnav.predictors.torch_fit import (
    Epochs,
    Halving,
    TorchPredictor,
    fit_epochs,
    one_thread,
    start_fit,
)

__all__ = ["CHANCES", "HISTORY", "POOL", "Recording", "SocialGRU", "SocialGRUNetwork",
           "cell_probabilities", "gaussian_nll", "path_probabilities", "shares_cell"]

MODEL_FORMAT = 1
HISTORY = 8
"""Past steps read, ``t-7 .. t`` (three more than the paper's predictors see)."""
POOL = 9
"""Cells a side of the pooling grid (four around the pedestrian's own: 120 px,
some four steps' walk)."""
POOL_CAP = 4
"""Counts above this are read as this (a crowded cell is crowded)."""
REACH = 4
"""Cells either side of a forecast mean whose probability is computed (the
forecast spread is a fraction of a cell to a few cells)."""
SCALE = np.array([grid.WIDTH_PX, grid.HEIGHT_PX], dtype=np.float64)
MIN_SIGMA = 0.05
"""Smallest forecast spread, in cells, so that the likelihood stays finite."""


class Recording:
    """Who was where, looked up by pedestrian and step: the histories and the
    per-step cell counts the model reads.

    Parameters
    ----------
    trajectories : crowdnav.data.Trajectories
        Gap-filled (consecutive rows are consecutive steps).
    """

    def __init__(self, trajectories):
        self.trajectories = trajectories
        self._order = np.argsort(trajectories.ped_id, kind="stable")
        self._ids = trajectories.ped_id[self._order]
        cells = trajectories.cells
        flat = (trajectories.step * grid.N_ROWS + cells[:, 0]) * grid.N_COLS + cells[:, 1]
        counts = np.bincount(flat, minlength=trajectories.n_steps * grid.N_ROWS * grid.N_COLS)
        counts = np.minimum(counts, 255).astype(np.uint8).reshape(
            trajectories.n_steps, *grid.SHAPE)
        self.padded = pad_counts(counts)

    def find(self, ped_id) -> tuple[np.ndarray, np.ndarray]:
        """Each id's trajectory index and whether the recording has it."""
        ped_id = np.asarray(ped_id, dtype=np.int64).reshape(-1)
        where = np.minimum(np.searchsorted(self._ids, ped_id), max(len(self._ids) - 1, 0))
        known = (self._ids[where] == ped_id) if len(self._ids) else np.zeros(len(ped_id), bool)
        return self._order[where], known

    def history(self, index, step) -> tuple[np.ndarray, np.ndarray]:
        """Positions at ``step-7 .. step`` of trajectories ``index``, padded at
        the front; and where the pedestrian really was present."""
        t = self.trajectories
        back = np.asarray(step)[:, None] - np.arange(HISTORY - 1, -1, -1)[None, :]
        present = back >= t.first_step[index, None]
        since = np.clip(back - t.first_step[index, None], 0, None)
        return t.xy[t.offsets[index, None] + since], present


def shares_cell(recording: Recording, windows) -> np.ndarray:
    """Whether each window's pedestrian shares its current cell with someone else
    (the recording's count of that cell at that step is two or more)."""
    cells = np.clip(grid.px_to_cell(windows.current), 0, np.array(grid.SHAPE) - 1)
    half = POOL // 2  # the counts are padded by this much a side
    return recording.padded[windows.step, cells[:, 0] + half, cells[:, 1] + half] >= 2


def pad_counts(counts) -> np.ndarray:
    """Per-step cell counts ``(m, 36, 64)`` padded with empty cells, ``POOL // 2`` a side."""
    half = POOL // 2
    return np.pad(counts, ((0, 0), (half, half), (half, half)))


def pool_windows(padded, grid_index, cells, itself) -> np.ndarray:
    """The pooling grids: the ``POOL x POOL`` cells of ``padded[grid_index]``
    centred on ``cells``, the pedestrian itself taken out where ``itself``.

    Parameters
    ----------
    padded : ndarray of uint8, shape (m, 36 + POOL - 1, 64 + POOL - 1)
        :func:`pad_counts` of the per-step counts.
    grid_index : ndarray of int, shape (n, HISTORY)
    cells : ndarray of int, shape (n, HISTORY, 2)
    itself : ndarray of bool, shape (n, HISTORY)

    Returns
    -------
    ndarray of uint8, shape (n, HISTORY, POOL * POOL)
    """
    views = np.lib.stride_tricks.sliding_window_view(padded, (POOL, POOL), axis=(1, 2))
    r = np.clip(cells[..., 0], 0, grid.N_ROWS - 1)
    c = np.clip(cells[..., 1], 0, grid.N_COLS - 1)
    out = views[grid_index, r, c].reshape(*grid_index.shape, POOL * POOL).astype(np.int16)
    out[..., (POOL * POOL) // 2] -= itself
    return np.clip(out, 0, POOL_CAP).astype(np.uint8)


def inputs_from_recording(recording: Recording, ped_id, step):
    """The model's inputs for pedestrians ``ped_id`` at ``step`` (arrays), read
    off the recording: positions ``(n, 8, 2)``, pooling grids ``(n, 8, 81)``,
    and whether the recording has each pedestrian (the others' rows are
    meaningless)."""
    index, known = recording.find(ped_id)
    step = np.asarray(step, dtype=np.int64)
    xy, present = recording.history(index, step)
    grid_index = np.clip(step[:, None] - np.arange(HISTORY - 1, -1, -1)[None, :], 0,
                         recording.trajectories.n_steps - 1)
    pools = pool_windows(recording.padded, grid_index, grid.px_to_cell(xy), present)
    return xy, pools, known


def inputs_from_past(past, step) -> tuple[np.ndarray, np.ndarray]:
    """The model's inputs from the contract's 5-step histories alone: the
    earliest position repeated back to :data:`HISTORY` steps, and the pooling
    grids counted from the histories given for the same step."""
    past = np.asarray(past, dtype=np.float64)
    step = np.asarray(step, dtype=np.int64)
    k = np.maximum(np.arange(HISTORY) - (HISTORY - N_PAST), 0)  # which of the 5 each step is
    xy = past[:, k]
    groups, group = np.unique(step, return_inverse=True)
    cells = grid.px_to_cell(past)  # (n, 5, 2)
    counts = np.zeros((len(groups) * N_PAST, *grid.SHAPE), dtype=np.int64)
    layer = (group[:, None] * N_PAST + np.arange(N_PAST)[None, :])
    inside = grid.in_bounds(cells)
    np.add.at(counts, (layer[inside], cells[..., 0][inside], cells[..., 1][inside]), 1)
    counts = np.minimum(counts, 255).astype(np.uint8)
    grid_index = group[:, None] * N_PAST + k[None, :]
    pools = pool_windows(pad_counts(counts), grid_index, grid.px_to_cell(xy), inside[:, k])
    return xy, pools


def motion_features(xy) -> np.ndarray:
    """Per past step: the move since the step before in cells (0 at the first),
    and the position scaled to [-1, 1] (the scene's perspective and its
    walls make where one walks matter)."""
    xy = np.asarray(xy, dtype=np.float64)
    moves = np.diff(xy, axis=1, prepend=xy[:, :1]) / grid.CELL_PX
    where = 2 * xy / SCALE - 1
    return np.concatenate([moves, where], axis=2).astype(np.float32)


class SocialGRUNetwork(nn.Module):
    """Embedded moves and pooling grids -> GRU -> a Gaussian per future step.

    The head predicts, in cells, the offset of each future position from
    constant velocity's extrapolation of the last move, and a log spread;
    so an untrained network starts as constant velocity with a spread of
    about a cell.
    """

    def __init__(self, hidden: int = 64, pool_embed: int = 32):
        super().__init__()
        self.pool = nn.Sequential(nn.Linear(POOL * POOL, pool_embed), nn.ReLU())
        self.embed = nn.Sequential(nn.Linear(4 + pool_embed, hidden), nn.ReLU())
        self.gru = nn.GRU(hidden, hidden, batch_first=True)
        self.head = nn.Sequential(nn.Linear(hidden, hidden), nn.ReLU(),
                                  nn.Linear(hidden, N_FUTURE * 4))

    def forward(self, motion, pools):
        """``motion`` (n, 8, 4) float, ``pools`` (n, 8, 81) counts -> mean offsets
        (n, 5, 2) from the current position and spreads (n, 5, 2), both in cells."""
        x = torch.cat([motion, self.pool(pools / POOL_CAP)], dim=2)
        _, h = self.gru(self.embed(x))
        out = self.head(h[-1]).view(-1, N_FUTURE, 4)
        k = torch.arange(1, N_FUTURE + 1, dtype=motion.dtype, device=motion.device)
        mean = motion[:, -1:, :2] * k[None, :, None] + out[..., :2]
        sigma = MIN_SIGMA + nn.functional.softplus(out[..., 2:] + 0.55)
        return mean, sigma


def gaussian_nll(mean, sigma, target) -> torch.Tensor:
    """Mean negative log-likelihood (up to a constant) of ``target`` under
    independent Gaussians, per coordinate (Alahi et al. 2016, equation 4,
    without the correlation)."""
    return (torch.log(sigma) + 0.5 * ((target - mean) / sigma) ** 2).mean()


def cell_probabilities(current, mean, sigma, step_index, n_steps: int) -> np.ndarray:
    """The chance that some pedestrian is in each cell at ``t+1 .. t+5``.

    Each pedestrian's Gaussian (px mean ``current + 30 * mean``, spread ``30 *
    sigma``) puts ``(Phi(b_x) - Phi(a_x)) (Phi(b_y) - Phi(a_y))`` on a cell
    with edges ``a, b``; cells within :data:`REACH` of the mean are summed
    up as ``1 - prod(1 - p_i)`` (pedestrians independent).

    Returns
    -------
    ndarray of float64, shape (n_steps, 5, 36, 64)
    """
    current = np.asarray(current, dtype=np.float64)
    centre = current[:, None] + grid.CELL_PX * np.asarray(mean, dtype=np.float64)  # (n, 5, 2)
    spread = grid.CELL_PX * np.asarray(sigma, dtype=np.float64)
    offsets = np.arange(-REACH, REACH + 1)
    home = np.floor(centre / grid.CELL_PX).astype(np.int64)  # (n, 5, 2): col, row
    edges = (home[..., None] + offsets) * grid.CELL_PX  # (n, 5, 2, w) left edges
    z0 = (edges - centre[..., None]) / spread[..., None]
    z1 = (edges + grid.CELL_PX - centre[..., None]) / spread[..., None]
    mass = ndtr(z1) - ndtr(z0)  # (n, 5, 2, w)
    p = mass[:, :, 1, :, None] * mass[:, :, 0, None, :]  # (n, 5, rows w, cols w)
    rows = home[:, :, 1, None, None] + offsets[None, None, :, None]
    cols = home[:, :, 0, None, None] + offsets[None, None, None, :]
    rows, cols = np.broadcast_to(rows, p.shape), np.broadcast_to(cols, p.shape)
    inside = (rows >= 0) & (rows < grid.N_ROWS) & (cols >= 0) & (cols < grid.N_COLS)
    layer = np.broadcast_to((np.asarray(step_index)[:, None] * N_FUTURE
                             + np.arange(N_FUTURE))[:, :, None, None], p.shape)
    flat = (layer * grid.N_ROWS + rows) * grid.N_COLS + cols
    # log(1 - p) summed per cell is the log of the chance that nobody is there.
    empty = np.bincount(flat[inside], weights=np.log1p(-np.minimum(p[inside], 1 - 1e-12)),
                        minlength=int(n_steps) * N_FUTURE * grid.N_ROWS * grid.N_COLS)
    return (-np.expm1(empty)).reshape(int(n_steps), N_FUTURE, *grid.SHAPE)


N_DRAWS = 32
"""Paths drawn per pedestrian by :func:`path_probabilities`."""
DRAWS = np.random.default_rng(20160627).standard_normal((N_DRAWS, 2))
"""The fixed standard normal draws behind every path probability: the same
for every pedestrian and step, so a forecast is a function of the step alone
(asked step by step or in blocks, bit for bit)."""
PEOPLE_CHUNK = 4096


def path_probabilities(current, mean, sigma, step_index, n_steps: int,
                       draws=DRAWS) -> np.ndarray:
    """The chance that some pedestrian's path marks each cell at ``t+1 .. t+5``,
    cells marked as :func:`~crowdnav.predictors.base.occupancy_from_paths` marks
    them (and as :class:`~crowdnav.predictors.Perfect`'s truth is marked).

    Each pedestrian walks ``len(draws)`` paths ``current + 30 (mean_k + z
    sigma_k)``, one fixed draw ``z`` per path for all five steps (a forecast's
    errors grow together along a path); a cell's chance for that pedestrian
    is the share of its paths whose segment ``k`` marks it (a jump of two
    cells marks the cell in between), and the pedestrians are joined as in
    :func:`cell_probabilities`.

    Returns
    -------
    ndarray of float64, shape (n_steps, 5, 36, 64)
    """
    cells_per_layer = grid.N_ROWS * grid.N_COLS
    size = int(n_steps) * N_FUTURE * cells_per_layer
    empty = np.zeros(size)
    current = np.asarray(current, dtype=np.float64)
    mean, sigma = np.asarray(mean, np.float64), np.asarray(sigma, np.float64)
    step_index = np.asarray(step_index, dtype=np.int64)
    n_draws = len(draws)
    for lo in range(0, len(current), PEOPLE_CHUNK):
        c = current[lo:lo + PEOPLE_CHUNK]
        n = len(c)
        paths = c[:, None, None] + grid.CELL_PX * (
            mean[lo:lo + n, None] + sigma[lo:lo + n, None] * draws[None, :, None, :])
        points = np.concatenate([np.broadcast_to(c[:, None, None], (n, n_draws, 1, 2)), paths],
                                axis=2)  # (n, draws, 6, 2)
        cells = grid.px_to_cell(points)
        seg, path = grid.rasterise_segments(cells[:, :, :-1].reshape(-1, 2),
                                            cells[:, :, 1:].reshape(-1, 2))
        # Not the cell a segment leaves, unless it stays there (occupancy_from_paths).
        first = np.r_[True, seg[1:] != seg[:-1]]
        single = np.bincount(seg, minlength=n * n_draws * N_FUTURE) == 1
        keep = ~first | single[seg]
        seg, path = seg[keep], path[keep]
        who, k = seg // (n_draws * N_FUTURE), seg % N_FUTURE
        layer = step_index[lo:lo + n][who] * N_FUTURE + k
        flat = layer * cells_per_layer + path[:, 0] * grid.N_COLS + path[:, 1]
        # Per pedestrian and cell: how many of its paths mark it.
        key, count = np.unique(who * size + flat, return_counts=True)
        p = np.minimum(count / n_draws, 1 - 1e-12)
        empty += np.bincount(key % size, weights=np.log1p(-p), minlength=size)
    return (-np.expm1(empty)).reshape(int(n_steps), N_FUTURE, *grid.SHAPE)


CHANCES = {"paths": path_probabilities, "cells": cell_probabilities}
"""How a cell's chance is read off the Gaussians: of being marked by the path
(as the truth is marked), or of holding the pedestrian at ``t+k``."""


class SocialGRU(TorchPredictor):
    """The O-LSTM-style sequence predictor (see the module docstring).

    ``fit`` trains on the windows of the trajectories given and observes
    them (:meth:`observe`); :meth:`fit_windows` is the trainer's entry,
    with validation and a stopping rule.  ``predict`` reads the last
    :data:`HISTORY` steps of each pedestrian from the observed recording by
    ``ped_id`` and ``step``; a pedestrian it does not have there (or a call
    without ids) is read from its 5-step ``past``, the earliest repeated.

    Parameters
    ----------
    hidden : int, default 64
        GRU width.
    pool_embed : int, default 32
        Width of the pooling grid's embedding.
    epochs : int, default 30
        Cap on epochs (a run stopped by it is not converged).
    batch_size : int, default 256
    lr : float, default 2e-3
        Adam's learning rate, halved whenever a validation loss fails to
        beat the best (the schedule).
    patience : int, default 3
        Epochs in a row without a validation loss better than the best by
        ``min_delta`` (absolute: the loss is a log-likelihood) before stopping.
    min_delta : float, default 0.002
    seed : int, default 0
    tau : float or None, default None
        None: occupancy is the mean paths rasterised, as for every point
        predictor.  A number: a cell is marked at ``t+k`` when its chance
        (see ``chance``) is at least ``tau``.
    chance : str, default "paths"
        A key of :data:`CHANCES`: :func:`path_probabilities` (someone's path
        marks the cell) or :func:`cell_probabilities` (someone is in it at ``t+k``).
    """

    name = "SocialGRU"
    model_format = MODEL_FORMAT
    needs_fit = True
    by_step = True
    """``predict`` reads each step's pedestrians together (their pooling grids),
    so the table of many steps is built in blocks of steps."""
    runtime_params = ("tau", "chance")
    """How the forecast is thresholded, not what is learned."""

    def __init__(self, hidden: int = 64, pool_embed: int = 32, epochs: int = 30,
                 batch_size: int = 256, lr: float = 2e-3, patience: int = 3,
                 min_delta: float = 0.002, seed: int = 0, tau: float | None = None,
                 chance: str = "paths"):
        self.hidden = int(hidden)
        self.pool_embed = int(pool_embed)
        self.epochs = int(epochs)
        self.batch_size = int(batch_size)
        self.lr = float(lr)
        self.patience = int(patience)
        self.min_delta = float(min_delta)
        self.seed = int(seed)
        if tau is not None and not 0 < float(tau) <= 1:
            raise ValueError(f"tau must be in (0, 1] or None, got {tau!r}")
        self.tau = None if tau is None else float(tau)
        if chance not in CHANCES:
            raise ValueError(f"chance must be one of {sorted(CHANCES)}, got {chance!r}")
        self.chance = chance
        if self.hidden < 1 or self.pool_embed < 1 or self.batch_size < 1 or self.epochs < 1:
            raise ValueError("hidden, pool_embed, batch_size and epochs must be positive")
        self.network = SocialGRUNetwork(self.hidden, self.pool_embed)
        self.metadata: dict = {}
        self.history = None
        self._recording = None

    # -- what it reads ---------------------------------------------------------

    def observe(self, trajectories) -> SocialGRU:
        """Read histories from ``trajectories`` (the recording being replayed);
        returns ``self``.  Only the steps up to the one asked about are read."""
        self._recording = None if trajectories is None else Recording(trajectories)
        return self

    def _inputs(self, past, ped_id, step):
        past = check_past(past)
        n = len(past)
        steps = np.zeros(n, np.int64) if step is None else np.broadcast_to(
            np.asarray(step, dtype=np.int64), (n,)).copy()
        xy, pools = inputs_from_past(past, steps)
        if self._recording is not None and ped_id is not None and step is not None:
            ids = np.broadcast_to(np.asarray(ped_id, dtype=np.int64), (n,))
            rec_xy, rec_pools, known = inputs_from_recording(self._recording, ids, steps)
            # Read from the recording only where it holds this very pedestrian now.
            known &= np.isclose(rec_xy[:, -1], past[:, -1]).all(axis=1)
            xy[known], pools[known] = rec_xy[known], rec_pools[known]
        return xy, pools

    def _forward(self, xy, pools) -> tuple[np.ndarray, np.ndarray]:
        """Mean offsets and spreads in cells, ``(n, 5, 2)`` each."""
        self.network.eval()
        means, sigmas = [], []
        # One thread, as it trains: the same numbers wherever it runs.
        with one_thread(), torch.no_grad():
            for lo in range(0, len(xy), 4096):
                m, s = self.network(torch.from_numpy(motion_features(xy[lo:lo + 4096])),
                                    torch.from_numpy(pools[lo:lo + 4096].astype(np.float32)))
                means.append(m.numpy())
                sigmas.append(s.numpy())
        if not means:
            return np.zeros((0, N_FUTURE, 2)), np.zeros((0, N_FUTURE, 2))
        return (np.concatenate(means).astype(np.float64),
                np.concatenate(sigmas).astype(np.float64))

    def forecast(self, past, ped_id=None, step=None) -> tuple[np.ndarray, np.ndarray]:
        """The Gaussians: px means ``(n, 5, 2)`` and px spreads ``(n, 5, 2)``."""
        self._check_fitted()
        past = check_past(past)
        mean, sigma = self._forward(*self._inputs(past, ped_id, step))
        return past[:, -1:] + grid.CELL_PX * mean, grid.CELL_PX * sigma

    def predict(self, past, ped_id=None, step=None) -> np.ndarray:
        return self.forecast(past, ped_id, step)[0]

    def probabilities(self, past, ped_id=None, step=None) -> np.ndarray:
        """The chance that each cell is occupied at ``t+1 .. t+5``, ``(5, 36, 64)``."""
        self._check_fitted()
        past = check_past(past)
        mean, sigma = self._forward(*self._inputs(past, ped_id, step))
        return CHANCES[self.chance](past[:, -1], mean, sigma, np.zeros(len(past), np.int64),
                                    1)[0]

    def occupancy(self, past, ped_id=None, step=None) -> np.ndarray:
        if self.tau is None:  # the mean paths, as every point predictor's
            return Predictor.occupancy(self, past, ped_id, step)
        return self.probabilities(past, ped_id, step) >= self.tau

    def probability_table(self, scene, steps):
        """Yield ``(lo, probabilities)`` for blocks of ``steps``: the
        ``(m, 5, 36, 64)`` chances of :meth:`probabilities` at ``steps[lo:lo+m]``."""
        self._check_fitted()
        steps = np.asarray(steps, dtype=np.int64)
        for lo in range(0, len(steps), TABLE_BLOCK):
            block = steps[lo:lo + TABLE_BLOCK]
            index, ids, past = histories_of_steps(scene.trajectories, block)
            mean, sigma = self._forward(*self._inputs(past, ids, block[index]))
            yield lo, CHANCES[self.chance](past[:, -1], mean, sigma, index, len(block))

    def occupancy_table(self, scene, steps) -> np.ndarray:
        """:meth:`occupancy` at every step of ``steps``, in blocks of
        :data:`~crowdnav.predictors.base.TABLE_BLOCK` steps, packed.  The
        histories are read from ``scene``'s recording when none was observed."""
        self._check_fitted()
        if self._recording is None:
            self.observe(scene.trajectories)
        steps = np.asarray(steps, dtype=np.int64)
        if self.tau is None:
            return self._paths_table(scene, steps)
        out = np.zeros((len(steps), PACKED_BYTES), dtype=np.uint8)
        for lo, p in self.probability_table(scene, steps):
            out[lo:lo + len(p)] = pack(p >= self.tau)
        return out

    # -- training --------------------------------------------------------------

    def fit(self, trajectories) -> SocialGRU:
        """Train on every window of ``trajectories`` for ``epochs`` epochs (no
        validation) and observe them."""
        self.observe(trajectories)
        return self.fit_windows(make_windows(trajectories), None, self._recording,
                                digest=trajectories.digest)

    def _arrays(self, windows, recording):
        xy, pools, known = inputs_from_recording(recording, windows.ped_id, windows.step)
        if not known.all():
            raise ValueError(f"{int((~known).sum())} windows' pedestrians are not in the "
                             "recording their histories are read from")
        return motion_features(xy), pools, (windows.future - windows.past[:, -1:]).astype(
            np.float32) / grid.CELL_PX

    def _loss(self, arrays) -> float:
        motion, pools, target = arrays
        self.network.eval()
        total = 0.0
        with torch.no_grad():
            for lo in range(0, len(motion), 4096):
                mean, sigma = self.network(torch.from_numpy(motion[lo:lo + 4096]),
                                           torch.from_numpy(pools[lo:lo + 4096].astype(
                                               np.float32)))
                total += gaussian_nll(mean, sigma, torch.from_numpy(
                    target[lo:lo + 4096])).item() * len(mean)
        return total / max(len(motion), 1)

    def fit_windows(self, train, val, recording, digest: str = "", progress: bool = False,
                    checkpoint=None, max_seconds: float | None = None, on_epoch=None):
        """Train on :class:`~crowdnav.features.Windows`, early-stopping on ``val``.

        The stopping rule: after every epoch the validation loss is compared
        with the best so far; when it is not lower by ``min_delta`` the
        learning rate is halved, and after ``patience`` such epochs in a row
        training stops (*converged*); ``epochs`` epochs or ``max_seconds`` of
        processor time stop it too (*not converged*).  The best epoch's
        weights are kept.  Resumable from ``checkpoint`` as
        :meth:`crowdnav.predictors.BehaviorCNN.fit_windows` is.

        Parameters
        ----------
        train, val : Windows
        recording : Recording
            Where the windows' histories and pooling grids are read.
        """
        p = self.model_params()
        key, rng = start_fit(p, train, val, digest)
        with one_thread():
            self.network = SocialGRUNetwork(p["hidden"], p["pool_embed"])
            optimiser = torch.optim.Adam(self.network.parameters(), lr=p["lr"])
            motion, pools, target = self._arrays(train, recording)
            val_arrays = self._arrays(val, recording) if val is not None and len(val) else None

            def batch_loss(chosen):
                chosen = np.sort(chosen)
                mean, sigma = self.network(torch.from_numpy(motion[chosen]),
                                           torch.from_numpy(pools[chosen].astype(np.float32)))
                return gaussian_nll(mean, sigma, torch.from_numpy(target[chosen]))

            epochs = Epochs(optimiser, len(motion), batch_loss,
                            (lambda: self._loss(val_arrays)) if val_arrays is not None else None,
                            Halving(), "absolute", "training SocialGRU")
            state = fit_epochs(self.network, epochs, p, key, rng, checkpoint, max_seconds,
                               on_epoch, progress)
        self._finish_fit(state, p, val_arrays is not None, len(train), digest)
        return self

    # -- files -----------------------------------------------------------------

    def _saved_history(self):
        return None if self.history is None else {
            k: [float(v) for v in vals] for k, vals in self.history.to_dict("list").items()}

    @classmethod
    def load(cls, path, expect: dict | None = None, tau: float | None = None,
             chance: str = "paths") -> SocialGRU:
        """Weights written by :meth:`save` (read with ``weights_only=True``);
        refused (``ValueError``) when their format or ``expect``-ed metadata differ.
        Observe a recording (:meth:`observe`) before predicting."""
        return cls._from_file(path, expect, tau=tau, chance=chance)
