"""Behavior-CNN (Yi, Li, Wang, ECCV 2016; paper, section IV-A-3), in PyTorch.

The encoding, the network, its masked loss and the :class:`BehaviorCNN`
predictor (training with Adam and early stopping on validation scenes) are
here; its rows in notebook 03 come with the rest of the Behavior-CNN issue.

Encoding
--------
A scene at step ``t`` becomes a *displacement volume* of shape ``(10, 36,
64)``: at each pedestrian's current cell, the 10 values ``1 + (l_5 - l_t)``
for ``t = 1..5`` with ``l = (x / 1920, y / 1080)`` (the paper's equation 1,
``x`` then ``y`` for each ``t``); zeros elsewhere.  The target has the same
layout with ``1 + (l_{5+k} - l_5)`` for ``k = 1..5``, so decoding reads a
pedestrian's future straight off its cell.

Resolution: the 64x36 grid itself.  The paper works at the frame's
resolution; at 30 px per cell a pedestrian moves about one cell per step,
which a 3x3 convolution sees, and the volumes stay small enough to train on
two CPU cores.

Two pedestrians in one cell (about 5% of pedestrians at 64x36) collide in
this encoding.  The rule: the cell holds the pedestrian whose current
position is nearest the cell centre (ties by pedestrian order); the others
are left out of that volume and are predicted, at decoding, with their
cell's values.  :func:`encode` reports how many collided.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from crowdnav import grid
from crowdnav.features import N_FUTURE, N_PAST, check_past, make_windows
from crowdnav.predictors.torch_fit import (
    Epochs,
    Plateau,
    TorchPredictor,
    fit_epochs,
    one_thread,
    start_fit,
)

__all__ = ["SCHEDULES", "BehaviorCNN", "BehaviorCNNNetwork", "decode", "encode", "masked_loss",
           "scene_windows"]

MODEL_FORMAT = 2
"""Saved weights' format; 2: trained on one thread, channels-last."""

SCALE = np.array([grid.WIDTH_PX, grid.HEIGHT_PX], dtype=np.float64)
CHANNELS = 2 * N_PAST


def _owners(current) -> tuple[np.ndarray, np.ndarray]:
    """For each pedestrian its cell, and whether it owns that cell (see the module docstring)."""
    cells = grid.px_to_cell(current)
    flat = cells[:, 0] * grid.N_COLS + cells[:, 1]
    offset = np.linalg.norm(current - grid.cell_center_px(cells), axis=1)
    order = np.lexsort((np.arange(len(flat)), offset, flat))
    first = np.ones(len(order), dtype=bool)
    first[1:] = flat[order][1:] != flat[order][:-1]
    owner = np.zeros(len(flat), dtype=bool)
    owner[order[first]] = True
    return cells, owner


def encode(past, future=None):
    """Displacement volumes of one scene.

    Parameters
    ----------
    past : ndarray, shape (n, 5, 2)
        px positions at ``t-4 .. t`` of the pedestrians present.
    future : ndarray, shape (n, 5, 2), optional
        px positions at ``t+1 .. t+5`` (for a training target).

    Returns
    -------
    volume : ndarray of float32, shape (10, 36, 64)
    target : ndarray of float32, shape (10, 36, 64), or None
    collisions : int
        Pedestrians left out because another owned their cell.
    """
    past = np.asarray(past, dtype=np.float64)
    current = past[:, -1]
    cells, owner = _owners(current)
    volume = np.zeros((CHANNELS, *grid.SHAPE), dtype=np.float32)
    r, c = cells[owner, 0], cells[owner, 1]
    volume[:, r, c] = (1 + (current[owner, None] - past[owner]) / SCALE).reshape(
        -1, CHANNELS).T
    target = None
    if future is not None:
        future = np.asarray(future, dtype=np.float64)
        target = np.zeros_like(volume)
        target[:, r, c] = (1 + (future[owner] - current[owner, None]) / SCALE).reshape(
            -1, CHANNELS).T
    return volume, target, int((~owner).sum())


def decode(output, past) -> np.ndarray:
    """Future px positions ``(n, 5, 2)`` read off each pedestrian's current cell."""
    output = np.asarray(output, dtype=np.float64)
    current = np.asarray(past, dtype=np.float64)[:, -1]
    cells = grid.px_to_cell(current)
    values = output[:, cells[:, 0], cells[:, 1]].T.reshape(-1, N_FUTURE, 2)
    return current[:, None] + (values - 1) * SCALE


OUTPUT_SCALE = 0.02
"""The output layer predicts ``(value - 1) / OUTPUT_SCALE``: per-step moves are
about 0.01 of the frame, so the paper's ``1 + offset`` targets are learned as
offsets of order one (a reparametrisation; the volumes keep the paper's form)."""


class BehaviorCNNNetwork(nn.Module):
    """conv1-conv3 (64 filters, 3x3, zero padding, ReLU), 2x2 max-pooling, a learned
    location bias map added to every channel, conv4-conv6, and a transposed
    convolution back to the input resolution with 10 output channels
    (``1 + OUTPUT_SCALE * raw``, see :data:`OUTPUT_SCALE`; the input is
    rescaled the same way)."""

    def __init__(self, filters: int = 64, shape=grid.SHAPE):
        super().__init__()

        def conv(cin):
            return [nn.Conv2d(cin, filters, 3, padding=1), nn.ReLU()]

        self.encoder = nn.Sequential(*conv(CHANNELS), *conv(filters), *conv(filters),
                                     nn.MaxPool2d(2))
        self.location_bias = nn.Parameter(torch.zeros(1, 1, shape[0] // 2, shape[1] // 2))
        self.decoder = nn.Sequential(*conv(filters), *conv(filters), *conv(filters))
        self.upsample = nn.ConvTranspose2d(filters, CHANNELS, kernel_size=2, stride=2)

    def forward(self, volume):
        # The same reparametrisation on the way in: occupied cells carry
        # (value - 1) / OUTPUT_SCALE, so the moves are not drowned by the 1s.
        occupied = (volume != 0).any(dim=1, keepdim=True).to(volume.dtype)
        volume = (volume - occupied) / OUTPUT_SCALE
        h = self.encoder(volume) + self.location_bias
        return 1.0 + OUTPUT_SCALE * self.upsample(self.decoder(h))


def masked_loss(prediction, target) -> torch.Tensor:
    """Squared error over the cells where the target is non-zero (occupied cells)."""
    mask = (target != 0).any(dim=1, keepdim=True).to(prediction.dtype)
    cells = mask.sum().clamp(min=1)
    return (((prediction - target) ** 2) * mask).sum() / (cells * prediction.shape[1])


def scene_windows(step) -> list[np.ndarray]:
    """Indices of the windows of each step, in step order."""
    step = np.asarray(step)
    order = np.argsort(step, kind="stable")
    cuts = np.flatnonzero(np.diff(step[order])) + 1
    return np.split(order, cuts) if len(order) else []


SCHEDULES = {
    "constant": None,
    "plateau": {"factor": 0.5, "patience": 2},
}
"""The learning-rate schedules, by name: ``None`` keeps the rate; otherwise
the arguments of :class:`torch.optim.lr_scheduler.ReduceLROnPlateau` on the
validation loss (the rate halves after a third epoch in a row without a
better loss by ``min_delta``, two epochs before a patience of five stops the
run), which needs no horizon, so a capped run resumed with a larger cap
follows the same schedule."""


def _optimiser(network, p):
    # Adam when there is no decay: the optimiser the pinned models were trained with.
    kind = torch.optim.AdamW if p["weight_decay"] else torch.optim.Adam
    return kind(network.parameters(), lr=p["lr"], weight_decay=p["weight_decay"])


def _scheduler(optimiser, p):
    plateau = SCHEDULES[p["schedule"]]
    if plateau is None:
        return None
    return torch.optim.lr_scheduler.ReduceLROnPlateau(
        optimiser, mode="min", threshold=p["min_delta"], threshold_mode="rel", **plateau)


class BehaviorCNN(TorchPredictor):
    """Behavior-CNN as a predictor: one displacement volume per step, the whole scene at once.

    ``predict`` groups the histories it is given by ``step`` (all of them
    form one scene when ``step`` is a single value or None), encodes each
    scene, runs the network and decodes every pedestrian's five positions.

    Parameters
    ----------
    filters : int, default 64
    epochs : int, default 6
    batch_size : int, default 16
        Scenes per update.
    lr : float, default 1e-3
    patience : int, default 2
        Epochs in a row without a better validation loss before stopping.
    min_delta : float, default 0
        The relative margin a validation loss must beat the best by to count
        as better (0.01: one percent lower).
    seed : int, default 0
    weight_decay : float, default 0
        Decoupled weight decay (AdamW, Loshchilov and Hutter, ICLR 2019); 0 is
        plain Adam (Kingma and Ba 2015), the optimiser of the models pinned
        before it.
    schedule : str, default "constant"
        The learning rate's schedule over epochs, one of :data:`SCHEDULES`.
    """

    name = "BehaviorCNN"
    model_format = MODEL_FORMAT
    needs_fit = True
    by_step = True
    """``predict`` forecasts each step's scene apart (see above), so the
    evaluator's table of many steps is built with few calls."""

    def __init__(self, filters: int = 64, epochs: int = 6, batch_size: int = 16,
                 lr: float = 1e-3, patience: int = 2, min_delta: float = 0.0,
                 seed: int = 0, weight_decay: float = 0.0, schedule: str = "constant"):
        if schedule not in SCHEDULES:
            raise ValueError(f"schedule must be one of {sorted(SCHEDULES)}, got {schedule!r}")
        if weight_decay < 0:
            raise ValueError(f"weight_decay must be >= 0, got {weight_decay!r}")
        self.filters = int(filters)
        self.epochs = int(epochs)
        self.batch_size = int(batch_size)
        self.lr = float(lr)
        self.patience = int(patience)
        self.min_delta = float(min_delta)
        self.seed = int(seed)
        self.weight_decay = float(weight_decay)
        self.schedule = str(schedule)
        self.network = BehaviorCNNNetwork(filters)
        self.metadata: dict = {}
        self.history = None

    def fit(self, trajectories) -> BehaviorCNN:
        """Fit on every window of ``trajectories`` (no validation: fixed epochs)."""
        return self.fit_windows(make_windows(trajectories), digest=trajectories.digest)

    def _batch(self, windows, scenes):
        pairs = [encode(windows.past[i], windows.future[i])[:2] for i in scenes]
        x = torch.tensor(np.stack([p[0] for p in pairs]))
        y = torch.tensor(np.stack([p[1] for p in pairs]))
        return x, y

    def _loss(self, windows, scenes) -> float:
        self.network.eval()
        total, weight = 0.0, 0
        with torch.no_grad():
            for k in range(0, len(scenes), 32):
                chunk = scenes[k : k + 32]
                x, y = self._batch(windows, chunk)
                x = x.to(memory_format=torch.channels_last)
                total += masked_loss(self.network(x), y).item() * len(chunk)
                weight += len(chunk)
        return total / max(weight, 1)

    def fit_windows(self, train, val=None, digest: str = "", progress: bool = False,
                    checkpoint=None, max_seconds: float | None = None, on_epoch=None):
        """Train on :class:`~crowdnav.features.Windows`, early-stopping on ``val``.

        The stopping rule: training ends when the validation loss has not
        improved on the best so far by more than the relative margin
        ``min_delta`` for ``patience`` epochs in a row (the run has
        *converged*), or after ``epochs`` epochs, or once ``max_seconds`` of
        processor time are spent (both: *not converged*).  The best epoch's
        weights are kept.  ``metadata`` records which rule stopped it.

        Parameters
        ----------
        train, val : Windows
        digest : str
            The annotations' digest, kept in the metadata.
        progress : bool
            A progress bar over the epochs.
        checkpoint : path-like, optional
            Where the state is saved after every epoch (atomically).  When the
            file is there and was written for the same parameters, windows and
            digest, training resumes from it and ends with the same weights as
            a run that was never interrupted.
        max_seconds : float, optional
            Cap on this training's processor time, summed over resumptions.
        on_epoch : callable, optional
            Called with each epoch's log row after its checkpoint is saved.
        """
        p = self.model_params()
        key, rng = start_fit(p, train, val, digest)
        # One thread and channels-last tensors: on this small network a second
        # thread buys little and, beside other work on the machine, costs a lot
        # (measured: 0.52 s a 16-scene batch on one thread, 0.31 s channels-last),
        # and one thread gives the same weights wherever it runs.
        with one_thread():
            self.network = BehaviorCNNNetwork(p["filters"]).to(
                memory_format=torch.channels_last)
            optimiser = _optimiser(self.network, p)
            train_scenes = scene_windows(train.step)
            val_scenes = scene_windows(val.step) if val is not None else []

            def batch_loss(chosen):
                x, y = self._batch(train, [train_scenes[i] for i in chosen])
                return masked_loss(self.network(x.to(memory_format=torch.channels_last)), y)

            epochs = Epochs(optimiser, len(train_scenes), batch_loss,
                            (lambda: self._loss(val, val_scenes)) if val_scenes else None,
                            Plateau(_scheduler(optimiser, p)), "relative",
                            "training Behavior-CNN")
            state = fit_epochs(self.network, epochs, p, key, rng, checkpoint, max_seconds,
                               on_epoch, progress)
        self.network = self.network.to(memory_format=torch.contiguous_format)
        self._finish_fit(state, p, bool(val_scenes), len(train), digest,
                         n_scenes=len(train_scenes))
        return self

    def predict(self, past, ped_id=None, step=None) -> np.ndarray:
        self._check_fitted()
        past = check_past(past)
        out = np.empty((len(past), N_FUTURE, 2))
        steps = np.zeros(len(past), int) if step is None else np.broadcast_to(
            np.asarray(step), (len(past),))
        self.network.eval()
        # One scene is one small forward pass: on one thread, as it trains.  A
        # second thread beside other work on the machine stalls every layer
        # (300 test windows: 2.2 s on one thread, 55-80 s on two with two
        # trainings running), and the outputs are the same (a test checks it).
        with one_thread(), torch.no_grad():
            for scene in scene_windows(steps):
                volume, _, _ = encode(past[scene])
                output = self.network(torch.tensor(volume[None]))[0].numpy()
                out[scene] = decode(output, past[scene])
        return out

    @classmethod
    def load(cls, path, expect: dict | None = None) -> BehaviorCNN:
        """Weights written by :meth:`save`; refused (``ValueError``) when their
        format or any ``expect``-ed metadata differ, so they are retrained."""
        return cls._from_file(path, expect)
