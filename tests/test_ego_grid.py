"""The ego-grid robot: its window, its NumPy forward, and its path prior."""

import numpy as np
import pytest
import torch

from crowdnav import grid, sim
from crowdnav.evaluate import evaluate
from crowdnav.policies import DStarLitePolicy
from crowdnav.policies.ego_grid import (
    RADIUS,
    EgoGridNetwork,
    EgoGridPolicy,
    NumpyForward,
)
from crowdnav.sim import EpisodeSet, Scene


@pytest.fixture(scope="module")
def scene(grand_central):
    return Scene(grand_central)


def test_untrained_robot_follows_its_shortest_path(scene):
    # The policy head starts at zero: the prior alone, which walks the shortest
    # path through the crowd as D* Lite does with no predictor.
    episodes = EpisodeSet.generate(scene, 6, seed=4, window=(4000, 4500))
    ego = evaluate(EgoGridPolicy(), scene, episodes, n_jobs=1)
    blind = evaluate(DStarLitePolicy(None), scene, episodes, n_jobs=1)
    assert (ego["steps"] == blind["steps"]).all() and (ego["steps"] == ego["optimal_steps"]).all()


def test_window_channels(scene):
    episodes = EpisodeSet.generate(scene, 1, seed=5, window=(4000, 4500))
    policy = EgoGridPolicy()
    episode = episodes[0]
    policy.reset(scene, episode, scene.walkable)
    t = episode.start_step + 1
    window = policy.observe(sim.State(t, episode.start, episode.goal, 0))
    r, c = episode.start
    assert window.shape == (4, 2 * RADIUS + 1, 2 * RADIUS + 1)
    assert window[3, RADIUS, RADIUS] == 0  # the robot's own cell
    padded = np.pad(scene.occupied(t), RADIUS)
    np.testing.assert_array_equal(window[0], padded[r:r + 2 * RADIUS + 1, c:c + 2 * RADIUS + 1])
    # Some neighbour is one step closer to the goal.
    rows, cols = RADIUS + np.asarray(grid.MOVES)[:, 0], RADIUS + np.asarray(grid.MOVES)[:, 1]
    assert window[3, rows, cols].min() == pytest.approx(-1 / RADIUS)


def test_numpy_forward_matches_torch():
    torch.manual_seed(0)
    network = EgoGridNetwork()
    for p in network.policy_head.parameters():
        torch.nn.init.normal_(p, std=0.5)
    window = np.random.default_rng(0).uniform(-1, 1, (4, 11, 11)).astype(np.float32)
    with torch.no_grad():
        expected = network(torch.from_numpy(window[None]))[0][0].numpy()
    np.testing.assert_allclose(NumpyForward(network).logits(window), expected, atol=1e-5)


def test_weights_round_trip(tmp_path):
    policy = EgoGridPolicy()
    policy.metadata = {"seed": 3}
    again = EgoGridPolicy.load(policy.save(tmp_path / "ego.pt"))
    assert again.metadata["seed"] == 3
    (tmp_path / "other.pt").write_bytes(b"")
    with pytest.raises(ValueError, match="other.pt: cannot read"):
        EgoGridPolicy.load(tmp_path / "other.pt")
