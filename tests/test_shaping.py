"""The RL robots' progress term: potential-based shaping (Ng, Harada, Russell 1999)."""

import json

import numpy as np
import pytest

from crowdnav import grid
from crowdnav.env import CrowdNavEnv, Shaping, reward
from crowdnav.policies.grid_cadrl import PPOSettings
from crowdnav.sim import Collisions, EpisodeSet
from crowdnav.training import manifest
from tests.test_env import small_scene

GAMMA = 0.97


def _discounted(terms, gamma=GAMMA):
    return float(sum(gamma**t * f for t, f in enumerate(terms)))


@pytest.mark.parametrize("seed", range(5))
def test_discounted_shaping_telescopes_along_any_trajectory(seed):
    # Any sequence of distances, waits and detours included: the discounted sum
    # of the potential form is gamma^T Phi(s_T) - Phi(s_0), whatever the path.
    rng = np.random.default_rng(seed)
    d = np.maximum(0, 40 + np.cumsum(rng.integers(-1, 2, size=80)))
    term = Shaping(0.05, GAMMA)
    total = _discounted([term(a, b) for a, b in zip(d[:-1], d[1:])])
    T = len(d) - 1
    assert np.isclose(total, GAMMA**T * term.potential(d[-1]) - term.potential(d[0]))
    # The undiscounted form does not telescope under the discount.
    old = Shaping(0.05, GAMMA, "undiscounted")
    old_total = _discounted([old(a, b) for a, b in zip(d[:-1], d[1:])])
    assert not np.isclose(old_total, GAMMA**T * old.potential(d[-1]) - old.potential(d[0]))


def test_waiting_is_no_longer_charged():
    # Two robots 30 steps from the goal: one walks straight there, one waits 5
    # steps first.  Both reach the goal (Phi = 0 there), so the potential form
    # gives both the same discounted shaping, weight * d_0; the undiscounted
    # form charges the wait about (1 - gamma) * weight * d per step.
    d0, wait = 30, 5
    straight = list(range(d0, -1, -1))
    waiting = [d0] * wait + straight
    for form, charged in (("potential", False), ("undiscounted", True)):
        term = Shaping(0.05, GAMMA, form)
        go = _discounted([term(a, b) for a, b in zip(straight[:-1], straight[1:])])
        late = _discounted([term(a, b) for a, b in zip(waiting[:-1], waiting[1:])])
        if charged:
            assert go - late > 0.5 * wait * (1 - GAMMA) * 0.05 * d0
        else:
            assert np.isclose(go, 0.05 * d0) and np.isclose(late, go)
    # One step of waiting at d earns back what the discount takes: (1 - gamma) w d.
    assert np.isclose(Shaping(0.05, GAMMA)(20, 20), (1 - GAMMA) * 0.05 * 20)
    assert Shaping(0.05, GAMMA, "undiscounted")(20, 20) == 0.0


def test_shaping_refuses_an_unknown_form_or_discount():
    with pytest.raises(ValueError, match="shaping form"):
        Shaping(form="discounted")
    with pytest.raises(ValueError, match="gamma"):
        Shaping(gamma=1.5)


def _wrapped_rewards(env, steps_to_goal, actions):
    """Shaping terms of ``env`` (the wrapper's reward less the base reward) and distances."""
    env.reset(seed=0)
    sim = env.env.unwrapped.sim
    d, terms = [steps_to_goal(sim.robot)], []
    for action in actions:
        _, r, terminated, truncated, info = env.step(action)
        hits = Collisions(**info["step_collisions"])
        terms.append(r - reward(hits, terminated))
        d.append(steps_to_goal(sim.robot))
        if terminated or truncated:
            break
    return terms, d


@pytest.mark.parametrize("robot", ["ego-grid", "grid-sacadrl"])
def test_the_robots_environments_use_the_settings_potential_form(robot, write_annotations):
    from crowdnav.policies.cadrl import GA3CNetwork
    from crowdnav.policies.ego_grid import EgoGridEnv
    from crowdnav.policies.grid_cadrl import GoalRelativeEnv, GridNetwork, GridSACADRLPolicy

    scene = small_scene(write_annotations).without_pedestrians()
    episodes = EpisodeSet.generate(scene, 4, seed=0, window=(0, 30))
    settings = PPOSettings(gamma=0.9)
    term = settings.progress_term()
    assert term == Shaping(0.05, 0.9, "potential")
    if robot == "ego-grid":
        env = EgoGridEnv(CrowdNavEnv(scene, episodes), term)
    else:
        env = GoalRelativeEnv(CrowdNavEnv(scene, episodes),
                              GridSACADRLPolicy(GridNetwork(GA3CNetwork())), term)
    actions = np.random.default_rng(1).integers(len(grid.MOVES), size=40)
    terms, d = _wrapped_rewards(env, env.policy.steps_to_goal, actions)
    assert len(terms) > 5
    T = len(terms)
    assert np.isclose(_discounted(terms, 0.9),
                      0.9**T * term.potential(d[-1]) - term.potential(d[0]))


def test_settings_record_their_shaping_form_and_pinned_ones_read_as_undiscounted():
    settings = PPOSettings(n_envs=8, gamma=0.99).with_reward(caused=-1.0)
    assert settings.metadata()["shaping_form"] == "potential"
    assert PPOSettings.from_metadata(settings.metadata()) == settings
    entries = json.loads((manifest.default_models_dir() / "MANIFEST").read_text())["models"]
    rl = {name: item for name, item in entries.items()
          if item.get("kind") in ("ego-grid", "grid-sacadrl")}
    assert rl
    for name, item in rl.items():
        old = PPOSettings.from_metadata(item["settings"]["ppo"])
        assert old.shaping_form == "undiscounted", name
        assert old.progress_term() == Shaping(old.shaping, old.gamma, "undiscounted")
