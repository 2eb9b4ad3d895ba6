"""Behavior-CNN (Yi, Li, Wang, ECCV 2016; paper, section IV-A-3), in PyTorch.

Work in progress: the encoding, the network and its masked loss are here
and tested; training on the splits and the predictor wrapper come with the
rest of the Behavior-CNN issue.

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
from crowdnav.features import N_FUTURE, N_PAST

__all__ = ["BehaviorCNNNetwork", "decode", "encode", "masked_loss"]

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


class BehaviorCNNNetwork(nn.Module):
    """conv1-conv3 (64 filters, 3x3, zero padding, ReLU), 2x2 max-pooling, a learned
    location bias map added to every channel, conv4-conv6, and a transposed
    convolution back to the input resolution with 10 output channels."""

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
        h = self.encoder(volume) + self.location_bias
        return self.upsample(self.decoder(h))


def masked_loss(prediction, target) -> torch.Tensor:
    """Squared error over the cells where the target is non-zero (occupied cells)."""
    mask = (target != 0).any(dim=1, keepdim=True).to(prediction.dtype)
    cells = mask.sum().clamp(min=1)
    return (((prediction - target) ** 2) * mask).sum() / (cells * prediction.shape[1])
