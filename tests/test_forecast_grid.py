"""The RL robots that see forecasts: their channels, and the residual robot's
untrained prior, which must be D* Lite + the same predictor move for move."""

import numpy as np
import pytest
import torch

from crowdnav import sim
from crowdnav.evaluate import evaluate
from crowdnav.features import make_windows
from crowdnav.policies import DStarLitePolicy
from crowdnav.policies.ego_grid import RADIUS, SIDE, EgoGridPolicy, NumpyForward
from crowdnav.policies.forecast_grid import (
    DSTAR_CHANNEL,
    ForecastEgoPolicy,
    ResidualPolicy,
    load_policy,
)
from crowdnav.predictors import ConstantVelocity, RandomForest
from crowdnav.sim import EpisodeSet, Scene
from crowdnav.training.forecasts import load_robot


@pytest.fixture(scope="module")
def scene(grand_central):
    return Scene(grand_central)


@pytest.fixture(scope="module")
def episodes(scene):
    return EpisodeSet.generate(scene, 12, seed=7, window=(4000, 4400))


@pytest.fixture(scope="module")
def forest(grand_central):
    early = grand_central.subset(np.flatnonzero(grand_central.last_step < 3000))
    return RandomForest(n_estimators=3, min_samples_leaf=5).fit_windows(
        make_windows(early).sample(3000, 0))


@pytest.mark.parametrize("which", ["cv", "forest"])
def test_untrained_residual_robot_is_dstar_lite_with_its_predictor(
        scene, episodes, forest, which):
    predictor = ConstantVelocity() if which == "cv" else forest
    residual = evaluate(ResidualPolicy(predictor), scene, episodes)
    planner = evaluate(DStarLitePolicy(predictor), scene, episodes)
    assert residual.equals(planner)
    # Not the robot that ignores pedestrians: the forecasts change some path.
    blind = evaluate(DStarLitePolicy(None), scene, episodes)
    assert not residual.equals(blind)


def test_residual_robot_follows_a_trained_head(scene, episodes):
    # A head that always prefers staying overrides the planner: the robot never moves.
    policy = ResidualPolicy(ConstantVelocity())
    with torch.no_grad():
        policy.network.policy_head.bias[0] = 100.0
    records = evaluate(policy, scene, episodes.head(3), step_cap=20)
    assert (records["timeout"]).all()


def test_forecast_channels_are_the_predictors_occupancy(scene, episodes):
    predictor = ConstantVelocity()
    policy = ForecastEgoPolicy(predictor)
    episode = episodes[0]
    policy.reset(scene, episode, scene.walkable)
    t = episode.start_step + 2
    state = sim.State(t, episode.start, episode.goal, 0)
    window = policy.observe(state)
    assert window.shape == (9, SIDE, SIDE)
    ego = EgoGridPolicy()
    ego.reset(scene, episode, scene.walkable)
    np.testing.assert_array_equal(window[:4], ego.observe(state))
    ids, past = scene.history(t)
    expected = np.pad(predictor.occupancy(past, ped_id=ids, step=t),
                      ((0, 0), (RADIUS, RADIUS), (RADIUS, RADIUS)))
    r, c = episode.start
    np.testing.assert_array_equal(window[4:], expected[:, r:r + SIDE, c:c + SIDE])
    assert window[4:].any()


def test_residual_channel_marks_the_planners_move(scene, episodes):
    policy = ResidualPolicy(ConstantVelocity())
    episode = episodes[1]
    policy.reset(scene, episode, scene.walkable)
    state = sim.State(episode.start_step, episode.start, episode.goal, 0)
    window = policy.observe(state)
    assert window[DSTAR_CHANNEL].sum() == 1
    logits = NumpyForward(policy.network).logits(window)
    planner = DStarLitePolicy(ConstantVelocity())
    planner.reset(scene, episode, scene.walkable)
    assert int(np.argmax(logits)) == planner.act(state)


def test_untrained_forecast_robot_follows_its_shortest_path(scene, episodes):
    ego = evaluate(ForecastEgoPolicy(ConstantVelocity()), scene, episodes)
    assert ego.drop(columns=[]).equals(evaluate(EgoGridPolicy(), scene, episodes))


@pytest.mark.parametrize("cls", [ForecastEgoPolicy, ResidualPolicy])
def test_weights_round_trip(tmp_path, cls, scene, episodes):
    policy = cls(ConstantVelocity())
    torch.manual_seed(0)
    for p in policy.network.policy_head.parameters():
        torch.nn.init.normal_(p, std=0.5)
    policy.metadata = {"seed": 3}
    again = load_robot(policy.save(tmp_path / "robot.pt"))
    assert again.metadata["seed"] == 3 and again.predictor.name == "ConstantVelocity"
    assert type(again) is cls
    assert evaluate(again, scene, episodes).equals(evaluate(policy, scene, episodes))
    other = ResidualPolicy if cls is ForecastEgoPolicy else ForecastEgoPolicy
    if other is ResidualPolicy:  # a residual robot is a forecast robot, not the reverse
        with pytest.raises(ValueError, match="not a ResidualPolicy"):
            ResidualPolicy.load(tmp_path / "robot.pt", ConstantVelocity())
    with pytest.raises(ValueError, match="say which forecasts"):
        cls.load(tmp_path / "robot.pt")
    (tmp_path / "bad.pt").write_bytes(b"")
    with pytest.raises(ValueError, match="bad.pt: cannot read"):
        load_policy(tmp_path / "bad.pt")
