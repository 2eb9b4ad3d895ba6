"""The batched environment gives the transitions of the one-episode environments."""

import numpy as np
import pytest

from crowdnav.env import CrowdNavEnv, Shaping
from crowdnav.policies import DStarLitePolicy
from crowdnav.policies.ego_grid import EgoGridEnv, EgoGridPolicy
from crowdnav.policies.ego_vec import EgoVecEnv
from crowdnav.policies.forecast_grid import ForecastEgoPolicy, ResidualPolicy
from crowdnav.predictors import ConstantVelocity
from crowdnav.predictors.precomputed import precompute, steps_for
from crowdnav.sim import EpisodeSet, Scene

N_ENVS, CAP = 4, 30


@pytest.fixture(scope="module")
def scene(grand_central):
    return Scene(grand_central)


@pytest.fixture(scope="module")
def episodes(scene):
    return EpisodeSet.generate(scene, 40, seed=3, window=(3000, 3400))


@pytest.mark.parametrize("robot", ["ego", "forecast", "residual"])
def test_same_transitions_as_crowdnav_env(scene, episodes, robot):
    table = precompute(ConstantVelocity(), scene, steps_for(episodes, scene, CAP))
    make = {"ego": EgoGridPolicy, "forecast": lambda: ForecastEgoPolicy(table),
            "residual": lambda: ResidualPolicy(table)}[robot]
    shaping = Shaping(0.05, 0.97)
    reward = {"caused": -0.5, "goal": 1.0, "step": -0.01, "suffered": -0.1}
    singles = [EgoGridEnv(CrowdNavEnv(scene, episodes, n_observed=1, step_cap=CAP,
                                      reward_caused=-0.5, reward_suffered=-0.1),
                          shaping, policy=make()) for _ in range(N_ENVS)]
    batch = EgoVecEnv(scene, episodes, N_ENVS, CAP, reward, shaping,
                      forecasts=None if robot == "ego" else table,
                      planners=(lambda: DStarLitePolicy(table)) if robot == "residual" else None)
    rng = np.random.default_rng(0)
    sequences = [rng.permutation(len(episodes)).tolist() * 3 for _ in range(N_ENVS)]
    order = [iter(s) for s in sequences]
    draws = [iter(s) for s in sequences]
    batch.draw = lambda i: next(draws[i])
    obs = batch.reset()
    single = np.stack([env.reset(options={"episode": next(order[i])})[0]
                       for i, env in enumerate(singles)])
    np.testing.assert_array_equal(obs, single)
    finished = collided = 0
    for _ in range(150):
        # At random: long episodes, collisions and refused moves all occur.
        actions = rng.integers(0, 9, N_ENVS)
        obs, rewards, dones, infos = batch.step(actions)
        for i, env in enumerate(singles):
            o, r, terminated, truncated, info = env.step(int(actions[i]))
            assert dones[i] == (terminated or truncated)
            assert rewards[i] == pytest.approx(r, abs=1e-6)
            assert infos[i]["step_collisions"] == info["step_collisions"]
            assert infos[i]["TimeLimit.truncated"] == (truncated and not terminated)
            if dones[i]:
                np.testing.assert_array_equal(infos[i]["terminal_observation"], o)
                o, _ = env.reset(options={"episode": next(order[i])})
                finished += 1
            collided += sum(info["step_collisions"].values())
            np.testing.assert_array_equal(obs[i], o)
    assert finished > 5 and collided > 0
