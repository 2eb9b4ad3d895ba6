"""Behavior-CNN's displacement volumes and network (the predictor itself is still to come)."""

import numpy as np
import torch

from crowdnav import grid
from crowdnav.predictors.behavior_cnn import BehaviorCNNNetwork, decode, encode, masked_loss


def scene():
    past = np.array([
        [(100, 100), (110, 105), (120, 110), (130, 115), (140, 120)],
        [(900, 500), (900, 500), (900, 500), (900, 500), (905, 503)],
        [(906, 504), (906, 504), (906, 504), (906, 504), (929, 509)],  # same cell as #2
    ], dtype=float)
    velocity = np.array([[12, -3], [0, 20], [-15, 0]], dtype=float)
    future = past[:, -1:] + np.arange(1, 6)[None, :, None] * velocity[:, None]
    return past, future


def test_encoding_is_equation_1_and_round_trips():
    past, future = scene()
    volume, target, collisions = encode(past, future)
    assert volume.shape == (10, *grid.SHAPE) and volume.dtype == np.float32
    assert collisions == 1
    r, c = grid.px_to_cell(past[0, -1])
    expected = 1 + (past[0, -1] - past[0]) / np.array([1920, 1080])
    np.testing.assert_allclose(volume[:, r, c], expected.ravel(), rtol=1e-6)
    assert np.count_nonzero(volume.any(axis=0)) == 2
    decoded = decode(target, past)
    np.testing.assert_allclose(decoded[:2], future[:2], atol=1e-3)  # float32 volumes
    # The pedestrian who lost its cell is predicted with its cell owner's displacement.
    np.testing.assert_allclose(decoded[2] - past[2, -1], future[1] - past[1, -1], atol=1e-3)


def test_nearest_to_the_cell_centre_owns_the_cell():
    past, _ = scene()
    volume, _, _ = encode(past)
    r, c = grid.px_to_cell(past[1, -1])
    # Pedestrians 2 and 3 share cell (16, 30), centre (915, 495): 2 is 12.8 px from it, 3 19.8.
    assert (r, c) == tuple(grid.px_to_cell(past[2, -1]))
    np.testing.assert_allclose(volume[:2, r, c], 1 + (past[1, -1] - past[1, 0]) / [1920, 1080],
                               rtol=1e-6)


def test_network_shapes_and_masked_loss():
    net = BehaviorCNNNetwork(filters=8)
    out = net(torch.zeros(2, 10, *grid.SHAPE))
    assert out.shape == (2, 10, *grid.SHAPE)
    target = torch.zeros(1, 10, *grid.SHAPE)
    target[0, :, 3, 4] = 1.5
    prediction = torch.zeros_like(target)
    prediction[0, :, 0, 0] = 100.0  # error on an empty cell does not count
    assert masked_loss(prediction, target).item() == 1.5 ** 2


def test_network_overfits_a_tiny_batch_and_is_deterministic():
    past, future = scene()
    volume, target, _ = encode(past, future)
    x = torch.tensor(volume[None])
    y = torch.tensor(target[None])

    def train(seed):
        torch.manual_seed(seed)
        net = BehaviorCNNNetwork(filters=16)
        optimiser = torch.optim.Adam(net.parameters(), lr=3e-3)
        losses = []
        for _ in range(150):
            loss = masked_loss(net(x), y)
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            losses.append(loss.item())
        return net, losses

    net_a, losses = train(0)
    net_b, _ = train(0)
    assert losses[-1] < losses[0] * 1e-3
    for (name, a), (_, b) in zip(net_a.state_dict().items(), net_b.state_dict().items()):
        assert torch.equal(a, b), name
