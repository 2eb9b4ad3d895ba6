"""Grid-SA-CADRL: the GA3C-CADRL body with a 9-move grid head, trained by PPO
(paper, section IV-B-2, Fig. 6).

The LSTM(64) and the three 256-unit layers start from the cadrl_ros
checkpoint; the value head is the checkpoint's; a new policy head maps the
256 features to the 9 grid moves of :data:`crowdnav.grid.MOVES` (the paper:
"a move into one of the 8 neighbouring grid squares or standing still", so
the robot can also move backwards).  Training is stable-baselines3's PPO
(Schulman et al. 2017) over a vectorised :class:`~crowdnav.env.CrowdNavEnv`,
on episodes that start in the training window of the time split only, with
a fixed validation set scored as it goes (:func:`train_grid_sacadrl`).

Reward, in the spirit of GA3C-CADRL (Everett et al. 2018):
:data:`crowdnav.env.REWARD_WEIGHTS` -- ``+1`` for reaching the goal,
``-0.5`` per collision the robot causes (SP, MRP, swap), ``-0.1`` per
collision it suffers standing (SR, held), ``-0.01`` per step, plus a
potential-based progress term (:class:`GoalRelativeEnv`).
"""

from __future__ import annotations

import copy
import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
import pandas as pd
import torch
from torch import nn
from tqdm.auto import tqdm

from crowdnav import cache, grid
from crowdnav.env import REWARD_WEIGHTS, Shaping
from crowdnav.evaluate import evaluate, summarise
from crowdnav.policies import sb3
from crowdnav.policies.base import Policy, action_towards
from crowdnav.policies.cadrl import (
    INPUT_SIZE,
    PEDESTRIAN_RADIUS,
    ROBOT_RADIUS,
    GA3CNetwork,
    NumpyForward,
    SACADRLPolicy,
    load_ga3c_network,
)

__all__ = ["GoalRelativeEnv", "GridNetwork", "GridSACADRLPolicy", "PPOSettings", "make_ppo",
           "snapshot_path", "train_grid_sacadrl", "validate"]

MODEL_FORMAT = 3
"""Saved weights' format; 3: trained on the observation with cadrl_ros's radii."""


# Which of the checkpoint's 11 actions each grid action starts from: stay ->
# (0, 0); straight at the goal -> (1, 0); 45 degrees either side -> (1, +-pi/6),
# the nearest turns it has; the rest (sideways and back, which the
# checkpoint cannot do) start from its slowest turning actions, made unlikely.
_INIT_FROM = [9, 2, 4, 7, 7, 7, 5, 5, 0]
_INIT_PENALTY = [0.0, 0.0, 0.0, -2.0, -3.0, -4.0, -3.0, -2.0, 0.0]

DIRECTIONS = [(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1)]
"""King moves as (dx, dy) at 0, 45, ..., 315 degrees."""


class GridNetwork(nn.Module):
    """GA3C-CADRL's body and value head with a 9-way grid policy head.

    Grid action 0 stays; action ``k = 1..8`` moves towards the direction
    ``(k - 1) * 45`` degrees from the (sub)goal, snapped to the nearest king
    move.  The actions are relative to the goal because the observation is:
    cadrl_ros describes the world in a frame that points at the goal, so a
    network fed with it cannot choose absolute compass directions.  The head
    starts as a copy of the checkpoint's rows for the nearest continuous
    actions (``_INIT_FROM``), so training starts from the checkpoint's
    behaviour rather than from a random walk.
    """

    def __init__(self, body: GA3CNetwork, seed: int = 0):
        super().__init__()
        self.base = copy.deepcopy(body)
        self.grid_head = nn.Linear(256, len(grid.MOVES))
        with torch.no_grad():
            self.grid_head.weight.copy_(self.base.logits_p.weight[_INIT_FROM])
            self.grid_head.bias.copy_(self.base.logits_p.bias[_INIT_FROM]
                                      + torch.tensor(_INIT_PENALTY))

    def forward(self, x):
        """Log-probabilities of the 9 moves ``(n, 9)`` and the value ``(n,)``."""
        features = self.base.body(x)
        return torch.log_softmax(self.grid_head(features), dim=1), \
            self.base.logits_v(features).squeeze(1)


class GridSACADRLPolicy(Policy):
    """Drive the robot with a :class:`GridNetwork`: the most likely move
    (``sample=True`` draws from the policy instead, as in training).

    The observation is cadrl_ros's (see
    :class:`~crowdnav.policies.cadrl.SACADRLPolicy`), with the robot at its
    cell centre and its heading the direction of its last move.
    """

    name = "Grid-SA-CADRL"

    def __init__(self, network: GridNetwork, sample: bool = False, **observation):
        self.network = network
        self.sample = sample
        self._observer = SACADRLPolicy(network=network.base, **observation)
        self.metadata: dict = {}

    def reset(self, scene, episode, walkable, rng=None) -> None:
        super().reset(scene, episode, walkable, rng)
        self._observer.reset(scene, episode, walkable, rng)
        self._forward = NumpyForward(self.network.base, self.network.grid_head)

    def observe(self, state) -> np.ndarray:
        """cadrl_ros's observation with the robot at its cell centre, facing its (sub)goal."""
        obs = self._observer
        obs.cell = tuple(state.robot)
        obs.position = np.array([state.robot[1] + 0.5, state.robot[0] + 0.5])
        d = obs.subgoal(state.robot) - obs.position
        self._goal_angle = float(np.arctan2(d[1], d[0])) if d.any() else 0.0
        obs.heading = self._goal_angle
        return obs.observation(state)

    def steps_to_goal(self, cell) -> float:
        """Shortest walkable path from ``cell`` to the episode's goal, in steps."""
        return self._observer.steps_to_goal(cell)

    def move(self, robot, action: int) -> int:
        """The simulator action (index into ``grid.MOVES``) of a goal-relative grid action.

        The direction is snapped to the nearest king move; when that move is
        blocked (a wall, or off the grid) the other king move beside the exact
        direction is taken.  Without that fallback the greedy policy asks again
        and again for the move the simulator refuses, and deadlocks against
        walls while its sub-goal is in plain sight.
        """
        if action == 0:
            return 0
        exact = (self._goal_angle + (action - 1) * np.pi / 4) / (np.pi / 4)
        nearest = int(np.round(exact))
        other = int(np.floor(exact)) if nearest != int(np.floor(exact)) else nearest + 1
        for k in (nearest, other):
            dx, dy = DIRECTIONS[k % 8]
            cell = (robot[0] + dy, robot[1] + dx)
            if self._free(cell):
                return action_towards(robot, cell)
        dx, dy = DIRECTIONS[nearest % 8]
        return action_towards(robot, (robot[0] + dy, robot[1] + dx))

    def _free(self, cell) -> bool:
        walkable = getattr(self, "walkable", None)
        if not (0 <= cell[0] < grid.N_ROWS and 0 <= cell[1] < grid.N_COLS):
            return False
        return walkable is None or bool(walkable[cell])

    def logits(self, observation) -> np.ndarray:
        """The grid head's logits of an observation (after :meth:`reset`)."""
        return self._forward.logits(observation)

    def act(self, state) -> int:
        logits = self.logits(self.observe(state))
        if self.sample:
            p = np.exp(logits - logits.max())
            action = int(self.rng.choice(len(p), p=p / p.sum()))
        else:
            action = int(np.argmax(logits))
        return self.move(state.robot, action)

    # ------------------------------------------------------------------ saving
    def save(self, path) -> Path:
        return cache.save_model(path, self.metadata, torch.save,
                                state_dict=self.network.state_dict())

    @classmethod
    def load(cls, path, expect: dict | None = None):
        """Weights written by :meth:`save`; ``expect`` lists metadata that must match
        (else ``ValueError``, so stale weights are retrained, not reused).  Weights
        of another format load into today's network but are not the policy this
        name reports: refused too."""
        saved, meta = cache.load_model(path, cache.load_torch,
                                       {"format": MODEL_FORMAT, **(expect or {})})
        network = GridNetwork(GA3CNetwork())
        network.load_state_dict(saved["state_dict"])
        policy = cls(network.eval())
        policy.metadata = meta
        return policy


class GoalRelativeEnv(gym.Wrapper):
    """A :class:`~crowdnav.env.CrowdNavEnv` seen and driven as Grid-SA-CADRL sees and drives it.

    Observations are cadrl_ros's 75 values (:meth:`GridSACADRLPolicy.observe`),
    actions the 9 goal-relative grid actions (:meth:`GridSACADRLPolicy.move`),
    and the reward gains the potential-based progress term
    :class:`~crowdnav.env.Shaping` (a float is its weight), with ``d`` the
    shortest walkable path to the goal in steps: it rewards progress without
    changing which policies are optimal (Ng, Harada, Russell, ICML 1999), so
    a fresh grid head learns from the first episodes instead of waiting for
    a random walk to hit the goal.
    """

    def __init__(self, env, policy: GridSACADRLPolicy, shaping: Shaping | float = 0.05):
        super().__init__(env)
        self.policy = policy
        self.shaping = shaping if isinstance(shaping, Shaping) else Shaping(float(shaping))
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (INPUT_SIZE,), np.float32)
        self.action_space = gym.spaces.Discrete(len(grid.MOVES))

    def reset(self, *, seed=None, options=None):
        _, info = self.env.reset(seed=seed, options=options)
        sim = self.env.unwrapped.sim
        self.policy.reset(sim.scene, sim.episode, sim.walkable)
        return self._observe(), sb3.renamed(info)

    def _observe(self):
        return self.policy.observe(self.env.unwrapped.sim.state()).astype(np.float32)

    def step(self, action):
        sim = self.env.unwrapped.sim
        before = sim.robot
        _, r, terminated, truncated, info = self.env.step(self.policy.move(before, int(action)))
        d = self.policy.steps_to_goal
        r += self.shaping(d(before), d(sim.robot))
        return self._observe(), float(r), terminated, truncated, sb3.renamed(info)


def _sb3_policy_class():
    """stable-baselines3's actor-critic with GA3C-CADRL's LSTM + FC body as the
    shared features extractor and no further hidden layers, so its action and
    value nets are the 256 -> 9 grid head and the 256 -> 1 value head."""
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

    class Body(BaseFeaturesExtractor):
        def __init__(self, observation_space):
            super().__init__(observation_space, features_dim=256)
            self.net = GA3CNetwork()

        def forward(self, x):
            # SB3 batches float32 observations; the count must stay integral.
            return self.net.body(x)

    class Policy(ActorCriticPolicy):
        def __init__(self, *args, **kwargs):
            # Orthogonal re-initialisation would erase the checkpoint's body.
            super().__init__(*args, features_extractor_class=Body,
                             net_arch=dict(pi=[], vf=[]), ortho_init=False, **kwargs)

    return Policy


def _load_into_sb3(model, network: GridNetwork) -> None:
    with torch.no_grad():
        model.policy.features_extractor.net.load_state_dict(network.base.state_dict())
        model.policy.action_net.load_state_dict(network.grid_head.state_dict())
        model.policy.value_net.load_state_dict(network.base.logits_v.state_dict())


def _from_sb3(model) -> GridNetwork:
    network = GridNetwork(GA3CNetwork())
    with torch.no_grad():
        network.base.load_state_dict(model.policy.features_extractor.net.state_dict())
        network.grid_head.load_state_dict(model.policy.action_net.state_dict())
        network.base.logits_v.load_state_dict(model.policy.value_net.state_dict())
    return network.eval()


def snapshot_path(path, n_episodes: int) -> Path:
    """Where the weights after ``n_episodes`` training episodes sit beside ``path``."""
    path = Path(path)
    return path.with_name(f"{path.stem}_{int(n_episodes)}{path.suffix}")


def validate(policy, scene, episodes, step_cap: int = 100) -> dict:
    """The greedy policy's summary (:func:`crowdnav.evaluate.summarise`) on ``episodes``."""
    return summarise(evaluate(policy, scene, episodes, n_jobs=1, step_cap=step_cap))


@dataclass(frozen=True)
class PPOSettings:
    """Grid-SA-CADRL's PPO schedule, reward and environment, declared once.

    Frozen and hashable (``reward`` is a tuple of pairs), so the settings
    serve as a cache key; :meth:`metadata` is what saved weights record of
    them.  :meth:`with_reward` overrides some of the reward's weights.
    """

    n_envs: int = 4
    """Copies of the environment stepped side by side in one process."""
    n_steps: int = 256
    """PPO's rollout length, per environment."""
    lr: float = 1e-4
    gamma: float = 0.97
    """Discount per step."""
    lam: float = 0.95
    """GAE's lambda."""
    entropy: float = 0.01
    """Weight of the entropy bonus."""
    clip: float = 0.1
    n_epochs: int = 4
    """Passes over each rollout."""
    batch_size: int = 256
    """Mini-batch size (at most the rollout: :attr:`rollout_batch`)."""
    shaping: float = 0.05
    """Weight of the progress term (:class:`GoalRelativeEnv`)."""
    shaping_form: str = "potential"
    """The progress term's form (:data:`crowdnav.env.SHAPING_FORMS`).  Settings
    recorded without it (the models pinned before it) were trained with
    ``"undiscounted"`` (:meth:`from_metadata`)."""
    step_cap: int = 100
    """Steps before an episode times out."""
    reward: tuple = tuple(sorted(REWARD_WEIGHTS.items()))
    """:data:`crowdnav.env.REWARD_WEIGHTS`-style ``(name, weight)`` pairs."""
    lr_decay_steps: int = 0
    """Environment steps over which the learning rate falls linearly from
    :attr:`lr` to :attr:`lr_final` (then stays there); 0 keeps it constant."""
    lr_final: float = 0.0

    _SINCE = ("lr_decay_steps", "lr_final")
    """Settings added after robots were pinned: recorded only when they differ
    from their defaults, so the pinned robots' keys and records stay as they were."""

    def learning_rate(self, timesteps: int) -> float:
        """The learning rate after ``timesteps`` environment steps."""
        if not self.lr_decay_steps:
            return float(self.lr)
        done = min(float(timesteps) / float(self.lr_decay_steps), 1.0)
        return float(self.lr + (self.lr_final - self.lr) * done)

    @property
    def rollout_batch(self) -> int:
        # A mini-batch cannot exceed the rollout (short smoke rollouts would make
        # PPO warn and truncate every batch); full-scale rollouts are larger.
        return min(int(self.batch_size), int(self.n_envs) * int(self.n_steps))

    def metadata(self) -> dict:
        """The settings as saved weights record them: the mini-batch actually
        used, the reward as a dict."""
        meta = dataclasses.asdict(self)
        for name in self._SINCE:
            if meta[name] == getattr(type(self), name):
                meta.pop(name)
        meta["reward"] = dict(self.reward)
        meta["batch_size"] = self.rollout_batch
        return meta

    def progress_term(self) -> Shaping:
        """The progress term these settings train with, at their discount."""
        return Shaping(self.shaping, self.gamma, self.shaping_form)

    @classmethod
    def from_metadata(cls, meta: dict) -> PPOSettings:
        """The settings that :meth:`metadata` recorded (a MANIFEST entry's
        ``settings["ppo"]``); a record without ``shaping_form`` predates it
        and names the undiscounted form its model was trained with."""
        meta = {"shaping_form": "undiscounted", **meta}
        meta["reward"] = tuple(sorted(dict(meta["reward"]).items()))
        return cls(**meta)

    def with_reward(self, **weights) -> PPOSettings:
        """These settings with some of the reward's weights replaced."""
        unknown = set(weights) - set(dict(self.reward))
        if unknown:
            raise ValueError(f"unknown reward terms {sorted(unknown)}; known: "
                             f"{sorted(dict(self.reward))}")
        return dataclasses.replace(
            self, reward=tuple(sorted({**dict(self.reward), **weights}.items())))


def make_ppo(scene, episodes, checkpoint_prefix, settings: PPOSettings, seed: int):
    """stable-baselines3's PPO over ``settings.n_envs`` :class:`GoalRelativeEnv`
    copies of :class:`~crowdnav.env.CrowdNavEnv` on ``episodes``, its body and
    heads loaded from the cadrl_ros checkpoint (:class:`GridNetwork`)."""

    def wrap(env):
        net = GridNetwork(GA3CNetwork())  # only its observer is used
        return GoalRelativeEnv(env, GridSACADRLPolicy(net), settings.progress_term())

    vec = sb3.make_vec_env(scene, episodes, settings, wrap, seed)
    model = sb3.make_model(_sb3_policy_class(), vec, settings, seed)
    _load_into_sb3(model, GridNetwork(load_ga3c_network(checkpoint_prefix)))
    return model


def train_grid_sacadrl(scene, episodes, checkpoint_prefix, settings: PPOSettings = PPOSettings(),
                       n_episodes: int = 1000, validation=None, snapshots=(),
                       validate_every: int = 250, seed: int = 0, progress: bool = False):
    """Train Grid-SA-CADRL with stable-baselines3's PPO over a vectorised CrowdNavEnv.

    The paper trains its grid variant from the SA-CADRL checkpoint for 1000
    episodes (section IV-B-2).  Here the LSTM + FC body and the value head
    start from the cadrl_ros checkpoint and the grid head from the
    checkpoint's nearest actions (:class:`GridNetwork`); PPO (Schulman et
    al. 2017) updates them on ``n_envs`` copies of
    :class:`~crowdnav.env.CrowdNavEnv` stepped in one process
    (:class:`GoalRelativeEnv`), whose episodes are drawn from ``episodes``
    (the time split's training window).  The greedy policy is scored on the
    fixed ``validation`` set every ``validate_every`` episodes: that is the
    training log and the learning curve.

    Parameters
    ----------
    scene : crowdnav.sim.Scene
    episodes : crowdnav.sim.EpisodeSet
        Training episodes.
    checkpoint_prefix : path-like
        The cadrl_ros checkpoint the body starts from.
    settings : PPOSettings
        PPO's schedule, the reward and the environment; saved weights record
        them (:meth:`PPOSettings.metadata`).  The default reward makes a
        collision the robot causes cost as much as fifty steps of delay.
    n_episodes : int
        Finished training episodes (over all environments) before stopping.
    validation : crowdnav.sim.EpisodeSet, optional
        The fixed validation episodes (none: no validation rows in the log).
    snapshots : iterable of int
        Episode counts at which to keep a copy of the greedy policy too (e.g.
        1000, the paper's budget, on the way to a longer run).
    seed : int
        The same seed gives the same weights on the CPU.

    Returns
    -------
    policies : dict of int -> GridSACADRLPolicy
        The greedy policy at each snapshot and at ``n_episodes``, with ``metadata``.
    log : pandas.DataFrame
        One row per validation: ``episodes, timesteps, seconds`` and the
        validation ``delay (%), success rate, timeouts, SR, SP, MRP, held,
        swaps``, plus the training episodes' mean ``caused`` and ``suffered``
        collisions since the previous row.
    """
    # Heavy and optional: only training needs stable-baselines3.
    from stable_baselines3.common.callbacks import BaseCallback

    schedule = settings.metadata()
    reward = schedule.pop("reward")
    snapshots = sorted({int(n) for n in snapshots if 0 < int(n) < n_episodes} | {n_episodes})
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # one core: the machine is shared, and it is deterministic
    start = time.perf_counter()
    try:
        model = make_ppo(scene, episodes, checkpoint_prefix, settings, seed)
        log, policies = [], {}
        # In the order the weights have always recorded them (the pinned ones too).
        meta = {"format": MODEL_FORMAT, "algorithm": "PPO (stable-baselines3)", "seed": seed,
                **schedule,
                # The observation the weights were trained on (cadrl_ros's radii).
                "radius": ROBOT_RADIUS, "pedestrian_radius": PEDESTRIAN_RADIUS,
                "reward": reward, "episodes_seed": episodes.seed,
                "episodes_window": list(episodes.window or ()),
                "validation_seed": None if validation is None else validation.seed}

        def record(done, caused, suffered, timesteps):
            network = _from_sb3(model)
            row = {"episodes": done, "timesteps": timesteps,
                   "seconds": time.perf_counter() - start,
                   "caused per episode": caused, "suffered per episode": suffered}
            if validation is not None:
                s = validate(GridSACADRLPolicy(network), scene, validation, settings.step_cap)
                row.update({k: s[k] for k in ("delay (%)", "success rate", "timeouts", "SR",
                                              "SP", "MRP", "held", "swaps")})
            log.append(row)
            if progress:
                tqdm.write(", ".join(f"{k} {v:.4g}" for k, v in row.items()))
            return network

        class Progress(BaseCallback):
            def __init__(self):
                super().__init__()
                self.done, self.caused, self.suffered, self.finished = 0, 0, 0, 0
                self.next_log = 0
                self.bar = None
                if progress:
                    self.bar = tqdm(total=n_episodes, desc="training Grid-SA-CADRL")

            def _on_step(self) -> bool:
                for info, done in zip(self.locals["infos"], self.locals["dones"]):
                    c = info["step_collisions"]
                    self.caused += c["SP"] + c["MRP"] + c["swaps"]
                    self.suffered += c["SR"] + c["held"]
                    if done:
                        self.done += 1
                        self.finished += 1
                        if self.bar is not None:
                            self.bar.update(1)
                        if self.done in snapshots:
                            network = _from_sb3(model)
                            policy = GridSACADRLPolicy(network)
                            policy.metadata = {**meta, "n_episodes": self.done,
                                               "train_seconds": time.perf_counter() - start}
                            policies[self.done] = policy
                if self.done >= self.next_log or self.done >= n_episodes:
                    n = max(self.finished, 1)
                    record(self.done, self.caused / n, self.suffered / n, self.num_timesteps)
                    self.caused = self.suffered = self.finished = 0
                    self.next_log = (self.done // validate_every + 1) * validate_every
                return self.done < n_episodes

        callback = Progress()
        model.learn(total_timesteps=10**9, callback=callback)
        if callback.bar is not None:
            callback.bar.close()
    finally:
        torch.set_num_threads(threads)
    return policies, pd.DataFrame(log)


# The trainer's interface (crowdnav.training.ppo.Robot): every RL robot
# module has these four.
POLICY = GridSACADRLPolicy


def greedy_from_sb3(model) -> GridSACADRLPolicy:
    """The greedy policy of a PPO model built by :func:`make_ppo`."""
    return GridSACADRLPolicy(_from_sb3(model))


def policy_from_state(state_dict) -> GridSACADRLPolicy:
    """A policy from a :class:`GridNetwork` state dict."""
    network = GridNetwork(GA3CNetwork())
    network.load_state_dict(state_dict)
    return GridSACADRLPolicy(network.eval())


def model_metadata() -> dict:
    """What saved weights record of the code that reads them."""
    return {"format": MODEL_FORMAT, "radius": ROBOT_RADIUS,
            "pedestrian_radius": PEDESTRIAN_RADIUS}

