import numpy as np
from gymnasium.utils.env_checker import check_env

from crowdnav import grid
from crowdnav.data import load_grand_central
from crowdnav.env import CrowdNavEnv
from crowdnav.sim import EpisodeSet, Scene


def small_scene(write_annotations):
    files = {f"{i:06d}.txt": "".join(f"{100 + 30 * i + 20 * t} {300 + 10 * i} {20 * t}\n"
                                     for t in range(40)) for i in range(1, 15)}
    t = load_grand_central(write_annotations(files), min_length=1, cache=False)
    return Scene(t, np.ones(grid.SHAPE, bool))


def test_check_env_passes(write_annotations):
    scene = small_scene(write_annotations)
    env = CrowdNavEnv(scene, EpisodeSet.generate(scene, 8, seed=0, window=(0, 30)))
    check_env(env, skip_render_check=True)


def test_reset_with_seed_is_reproducible_and_steps_follow_gymnasium(write_annotations):
    scene = small_scene(write_annotations)
    env = CrowdNavEnv(scene, EpisodeSet.generate(scene, 8, seed=0, window=(0, 30)), n_observed=3)
    obs_a, info_a = env.reset(seed=5)
    obs_b, info_b = env.reset(seed=5)
    assert info_a["episode"] == info_b["episode"]
    np.testing.assert_array_equal(obs_a["pedestrians"], obs_b["pedestrians"])
    assert obs_a["mask"].sum() == 3 and env.observation_space.contains(obs_a)
    obs, reward, terminated, truncated, info = env.step(0)
    assert isinstance(reward, float) and not terminated and "collisions" in info
    obs, info = env.reset(options={"episode": 2})
    assert info["episode"] == 2


def test_goal_relative_env_follows_gymnasium_and_rewards_progress(write_annotations):
    from crowdnav.env import REWARD_WEIGHTS
    from crowdnav.policies.cadrl import GA3CNetwork
    from crowdnav.policies.grid_cadrl import GoalRelativeEnv, GridNetwork, GridSACADRLPolicy

    scene = small_scene(write_annotations).without_pedestrians()
    episodes = EpisodeSet.generate(scene, 8, seed=0, window=(0, 30))
    env = GoalRelativeEnv(CrowdNavEnv(scene, episodes),
                          GridSACADRLPolicy(GridNetwork(GA3CNetwork())), shaping=0.05)
    check_env(env, skip_render_check=True)
    obs, info = env.reset(seed=1)
    assert obs.shape == (75,) and "episode_index" in info and "episode" not in info
    d = env.policy.steps_to_goal(env.unwrapped.sim.robot)
    _, r, *_ = env.step(1)  # straight at the goal, nobody in the way: one step closer
    assert np.isclose(r, REWARD_WEIGHTS["step"] + 0.05 * (d - 0.97 * (d - 1)))
    _, r, *_ = env.step(0)  # standing still: the step cost, less what the discount takes
    assert np.isclose(r, REWARD_WEIGHTS["step"] + 0.05 * (1 - 0.97) * (d - 1))
