"""Warm start by imitation: behaviour cloning of D* Lite + the robot's own predictor.

PPO from scratch spends its first million steps discovering what a planner
already knows.  The field starts from demonstrations: SARL (Chen et al.,
ICRA 2019, vita-epfl/CrowdNav) imitates 3000 episodes of an expert before
RL; GA3C-CADRL (Everett et al. 2018) starts from a supervised regression.
Here the expert is D* Lite planning on the *same* forecasts the robot sees
(the out-of-fold training forecasts): a fair expert, with no information the
robot lacks.  Demonstrations are rolled out by the expert itself in the
batched training environment (:class:`~crowdnav.policies.ego_vec.EgoVecEnv`,
the residual robot's window, whose last channel is the expert's move), and
the network -- the path prior included in its logits -- is fitted by
cross-entropy to the expert's moves (Pomerleau 1991; Ross, Gordon, Bagnell
2011 for why the expert's own state distribution is only a start).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from crowdnav.policies.dstar_lite import DStarLitePolicy
from crowdnav.policies.ego_grid import _NEIGHBOURS, EgoGridNetwork
from crowdnav.policies.ego_vec import EgoVecEnv

__all__ = ["Cloning", "behaviour_clone", "demonstrations"]


@dataclass(frozen=True)
class Cloning:
    """How the warm start is made."""

    n_steps: int = 200_000
    """Expert steps of demonstration."""
    n_envs: int = 16
    epochs: int = 4
    batch_size: int = 512
    lr: float = 1e-3
    seed: int = 0


def demonstrations(scene, pool, table, settings, cloning: Cloning, channels: int,
                   horizon: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """The expert's windows (their first ``channels``) and moves over
    ``cloning.n_steps`` steps of the training episodes.

    Parameters
    ----------
    scene, pool
        The scene and the training episodes.
    table : crowdnav.predictors.precomputed.Precomputed
        The training forecasts (both the expert and the robot see them).
    settings : crowdnav.policies.grid_cadrl.PPOSettings
        The step cap, reward and progress term of training.
    """
    env = EgoVecEnv(scene, pool, cloning.n_envs, settings.step_cap, dict(settings.reward),
                    settings.progress_term(), forecasts=table,
                    planners=lambda: DStarLitePolicy(table, horizon), seed=cloning.seed)
    obs = env.reset()
    n = -(-cloning.n_steps // cloning.n_envs)
    windows = np.empty((n * cloning.n_envs, channels, *obs.shape[2:]), np.float32)
    moves = np.empty(n * cloning.n_envs, np.int64)
    for k in range(n):
        # The expert's move is the one cell its channel marks among the nine.
        action = obs[:, -1, _NEIGHBOURS[0], _NEIGHBOURS[1]].argmax(axis=1)
        rows = slice(k * cloning.n_envs, (k + 1) * cloning.n_envs)
        windows[rows], moves[rows] = obs[:, :channels], action
        obs, _, _, _ = env.step(action)
    return windows, moves


def behaviour_clone(network: EgoGridNetwork, windows, moves, cloning: Cloning) -> list[dict]:
    """Fit ``network``'s move logits to the expert's ``moves`` (cross-entropy), in place.

    Returns
    -------
    list of dict
        Per epoch: the mean loss and the share of moves the network's argmax agrees on.
    """
    generator = torch.Generator().manual_seed(cloning.seed)
    x, y = torch.from_numpy(windows), torch.from_numpy(moves)
    optimiser = torch.optim.Adam(network.parameters(), lr=cloning.lr)
    loss_fn = nn.CrossEntropyLoss()
    log = []
    network.train()
    for epoch in range(cloning.epochs):
        order = torch.randperm(len(x), generator=generator)
        total = agree = 0.0
        for start in range(0, len(x), cloning.batch_size):
            batch = order[start:start + cloning.batch_size]
            logits, _ = network(x[batch])
            loss = loss_fn(logits, y[batch])
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            total += loss.item() * len(batch)
            agree += float((logits.argmax(1) == y[batch]).sum())
        log.append({"epoch": epoch + 1, "loss": total / len(x), "agreement": agree / len(x)})
    network.eval()
    return log
