"""Grid-SA-CADRL: goal-relative grid actions, seeded deterministic training, saved weights."""

import tempfile

import numpy as np
import pytest
import torch

from crowdnav import grid
from crowdnav.policies.cadrl import load_ga3c_network
from crowdnav.policies.grid_cadrl import (
    GridNetwork,
    GridSACADRLPolicy,
    PPOSettings,
    train_grid_sacadrl,
)
from crowdnav.sim import EpisodeSet, Scene


@pytest.fixture(scope="module")
def small(real_data_home, grand_central):
    scene = Scene(grand_central)
    episodes = EpisodeSet.generate(scene, 4, seed=2, window=(100, 400))
    return scene, episodes, real_data_home / "cadrl_ros" / "network_01900000"


def test_actions_are_relative_to_the_goal(small):
    scene, _, prefix = small
    policy = GridSACADRLPolicy(GridNetwork(load_ga3c_network(prefix)))
    for goal, forward in [((10, 40), (0, 1)), ((10, 10), (0, -1)), ((30, 25), (1, 0))]:
        policy._goal_angle = float(np.arctan2(goal[0] - 10, goal[1] - 25))
        assert tuple(grid.MOVES[policy.move((10, 25), 1)]) == forward
        assert tuple(grid.MOVES[policy.move((10, 25), 5)]) == (-forward[0], -forward[1])
        assert policy.move((10, 25), 0) == 0


def test_the_head_starts_from_the_checkpoint(small):
    _, _, prefix = small
    base = load_ga3c_network(prefix)
    net = GridNetwork(base)
    torch.testing.assert_close(net.grid_head.weight[1], base.logits_p.weight[2])  # straight on
    torch.testing.assert_close(net.grid_head.weight[0], base.logits_p.weight[9])  # stay


def test_blocked_direction_falls_back_to_the_other_neighbour(small):
    scene, _, prefix = small
    policy = GridSACADRLPolicy(GridNetwork(load_ga3c_network(prefix)))
    walkable = np.ones(grid.SHAPE, bool)
    walkable[9, 26] = False  # the diagonal up-right is a wall
    policy.walkable = walkable
    policy._goal_angle = float(np.arctan2(-1.0, 1.2))  # nearest king move: up-right
    move = tuple(grid.MOVES[policy.move((10, 25), 1)])
    assert move == (0, 1)  # the other king move beside the exact direction: right
    walkable[9, 26] = True
    assert tuple(grid.MOVES[policy.move((10, 25), 1)]) == (-1, 1)


def test_ppo_training_is_seeded_logged_and_saved(small, tmp_path):
    scene, episodes, prefix = small
    settings = PPOSettings(n_envs=2, n_steps=16, batch_size=16, n_epochs=1, step_cap=12)
    kwargs = dict(settings=settings, n_episodes=4, validation=episodes.head(2), snapshots=[2],
                  validate_every=2, seed=5)
    a, log = train_grid_sacadrl(scene, episodes, prefix, **kwargs)
    b, _ = train_grid_sacadrl(scene, episodes, prefix, **kwargs)
    assert sorted(a) == [2, 4]
    for (name, x), (_, y) in zip(a[4].network.state_dict().items(),
                                 b[4].network.state_dict().items()):
        assert torch.equal(x, y), name
    assert list(log["episodes"])[0] == 0 and log["episodes"].iloc[-1] >= 4
    assert {"delay (%)", "MRP", "SP", "success rate", "caused per episode"} <= set(log.columns)
    before = GridNetwork(load_ga3c_network(prefix)).state_dict()["grid_head.weight"]
    assert not torch.equal(before, a[4].network.state_dict()["grid_head.weight"])
    path = a[4].save(tmp_path / "grid.pt")
    again = GridSACADRLPolicy.load(path, expect={"n_episodes": 4, "seed": 5})
    torch.testing.assert_close(again.network.grid_head.weight, a[4].network.grid_head.weight)
    with pytest.raises(ValueError, match="seed is 5, expected 6"):
        GridSACADRLPolicy.load(path, expect={"seed": 6})


def test_training_leaves_no_log_folder_behind(small, tmp_path, monkeypatch):
    scene, episodes, prefix = small
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))  # where SB3 would put SB3-<time>
    train_grid_sacadrl(scene, episodes, prefix, PPOSettings(n_envs=2, n_steps=8, batch_size=8,
                                                            n_epochs=1, step_cap=8),
                       n_episodes=2, seed=1)
    assert list(scratch.iterdir()) == []
