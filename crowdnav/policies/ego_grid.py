"""Ego-grid: a robot that sees the crowd as the grid does, trained by PPO (not in the paper).

The paper's deep-RL robots read the pedestrians one by one, as cadrl_ros
does in continuous space.  On a 64x36 grid the natural observation is the
grid itself: this robot sees an egocentric window of ``2R+1`` cells a side
(:data:`RADIUS` ``R = 5``: eleven cells, about ten metres of the hall) with
four channels,

0. the cells holding a pedestrian at step ``t``;
1. the cells holding one at ``t - 1`` (with channel 0, which way people move);
2. the cells the robot may not enter (walls, the booth, off the grid);
3. the shortest walkable path to the goal from each cell, minus the robot's
   own, clipped to ``[-R, R]`` and divided by ``R`` (unreachable cells: 1),

and chooses one of the nine moves of :data:`crowdnav.grid.MOVES`.  A small
convolutional network maps the window to move logits and a value (PPO,
Schulman et al. 2017, stable-baselines3).  The logits are the network's plus
a fixed *path prior*: ``PRIOR`` times how much a move shortens the path to
the goal (channel 3 at the move's cell).  With the policy head starting at
zero the untrained robot follows its shortest path like D* Lite with no
predictor, and training has only to learn when to wait or step aside: a
residual policy over a planner (Silver et al., "Residual policy learning",
2018; Johannink et al., ICRA 2019).  The robot knows nothing of the future
but what the last two steps show, like the GA3C-CADRL robots.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from crowdnav import cache, grid
from crowdnav.env import Shaping
from crowdnav.planning.reference import distances_to
from crowdnav.policies import sb3
from crowdnav.policies.base import Policy

__all__ = ["EgoGridEnv", "EgoGridNetwork", "EgoGridPolicy", "RADIUS", "ego_prior", "make_ppo"]

MODEL_FORMAT = 1
RADIUS = 5
SIDE = 2 * RADIUS + 1
CHANNELS = 4
PRIOR = 2.0
"""Logit bonus per step a move shortens the path to the goal."""

_MOVES = np.asarray(grid.MOVES)
_NEIGHBOURS = (RADIUS + _MOVES[:, 0], RADIUS + _MOVES[:, 1])
"""Each move's cell in the window: where the path prior reads channel 3."""


@dataclass(frozen=True)
class MovePrior:
    """A fixed logit bonus per move read from one channel of the window:
    ``scale`` times the channel at each move's cell.

    The ego-grid robot's is the path prior (:data:`PATH_PRIOR`); the residual
    robot over D* Lite (:mod:`crowdnav.policies.forecast_grid`) reads the
    planner's next cell instead.
    """

    channel: int
    scale: float

    def torch(self, window: torch.Tensor) -> torch.Tensor:
        """The bonus ``(n, 9)`` of windows ``(n, channels, SIDE, SIDE)``."""
        rows, cols = (torch.as_tensor(i) for i in _NEIGHBOURS)
        return self.scale * window[:, self.channel, rows, cols]

    def numpy(self, window: np.ndarray) -> np.ndarray:
        """The bonus ``(9,)`` of one window ``(channels, SIDE, SIDE)``."""
        return self.scale * window[self.channel, _NEIGHBOURS[0], _NEIGHBOURS[1]]


PATH_PRIOR = MovePrior(channel=3, scale=-PRIOR * RADIUS)
"""``-PRIOR * R *`` channel 3 at each move's cell: 0 for staying, ``+PRIOR`` a step closer."""


def ego_prior(window: torch.Tensor) -> torch.Tensor:
    """The path prior ``(n, 9)`` of windows ``(n, 4, SIDE, SIDE)`` (:data:`PATH_PRIOR`)."""
    return PATH_PRIOR.torch(window)


class EgoGridNetwork(nn.Module):
    """Two 3x3 convolutions (16, 32 filters, the second of stride 2), a 128-unit
    layer, and the policy (9, plus the path prior) and value heads; the policy
    head starts at zero, so the untrained policy is the prior.

    ``channels`` and ``prior`` default to the ego-grid robot's window and path
    prior; the robots that also see forecasts take more channels and, over
    D* Lite, another prior (:mod:`crowdnav.policies.forecast_grid`).
    """

    def __init__(self, hidden: int = 128, channels: int = CHANNELS,
                 prior: MovePrior = PATH_PRIOR):
        super().__init__()
        self.channels, self.prior = int(channels), prior
        self.body = nn.Sequential(
            nn.Conv2d(self.channels, 16, 3, padding=1), nn.ReLU(),
            nn.Conv2d(16, 32, 3, stride=2, padding=1), nn.ReLU(), nn.Flatten(),
            nn.Linear(32 * ((SIDE + 1) // 2) ** 2, hidden), nn.ReLU())
        self.policy_head = nn.Linear(hidden, len(grid.MOVES))
        self.value_head = nn.Linear(hidden, 1)
        nn.init.zeros_(self.policy_head.weight)
        nn.init.zeros_(self.policy_head.bias)

    def forward(self, window):
        """Move logits ``(n, 9)`` (prior included) and values ``(n,)``."""
        h = self.body(window)
        return self.policy_head(h) + self.prior.torch(window), self.value_head(h).squeeze(1)


class NumpyForward:
    """:class:`EgoGridNetwork`'s logits in NumPy, for one window at a time.

    A torch call costs about 0.4 ms on one thread (and far more when torch
    spreads it over busy cores); these few small matrix products take a
    tenth of that, with the same results to float32 rounding.
    """

    def __init__(self, network: EgoGridNetwork):
        sd = {k: v.detach().numpy().astype(np.float32) for k, v in network.state_dict().items()}
        self.prior = network.prior
        self.w1, self.b1 = sd["body.0.weight"].reshape(16, -1).T, sd["body.0.bias"]
        self.w2, self.b2 = sd["body.2.weight"].reshape(32, -1).T, sd["body.2.bias"]
        self.w3, self.b3 = sd["body.5.weight"].T, sd["body.5.bias"]
        self.wp, self.bp = sd["policy_head.weight"].T, sd["policy_head.bias"]

    @staticmethod
    def _columns(x, stride: int) -> np.ndarray:
        padded = np.pad(x, ((0, 0), (1, 1), (1, 1)))
        win = np.lib.stride_tricks.sliding_window_view(padded, (3, 3), axis=(1, 2))
        win = win[:, ::stride, ::stride]  # (channels, rows, cols, 3, 3)
        rows, cols = win.shape[1:3]
        return win.transpose(1, 2, 0, 3, 4).reshape(rows * cols, -1), rows, cols

    def logits(self, window) -> np.ndarray:
        cols, n, m = self._columns(window, 1)
        h = np.maximum(cols @ self.w1 + self.b1, 0).T.reshape(16, n, m)
        cols, n, m = self._columns(h, 2)
        h = np.maximum(cols @ self.w2 + self.b2, 0).T.reshape(-1)  # (32, 6, 6) flattened
        h = np.maximum(h @ self.w3 + self.b3, 0)
        return h @ self.wp + self.bp + self.prior.numpy(window)


class EgoGridPolicy(Policy):
    """Drive the robot with an :class:`EgoGridNetwork`: its most likely move."""

    name = "Ego-grid PPO"

    def __init__(self, network: EgoGridNetwork | None = None):
        self.network = (network or EgoGridNetwork()).eval()
        self.metadata: dict = {}
        self._forward = None

    def reset(self, scene, episode, walkable, rng=None) -> None:
        super().reset(scene, episode, walkable, rng)
        to_goal = distances_to(self.walkable, episode.goal)
        pad = RADIUS
        self._blocked = np.pad(~self.walkable, pad, constant_values=True)
        self._to_goal = np.pad(np.where(np.isfinite(to_goal), to_goal, np.inf), pad,
                               constant_values=np.inf)
        self._occupied = {}

    def _occupancy(self, t: int) -> np.ndarray:
        if t not in self._occupied:
            if len(self._occupied) > 4:
                self._occupied.clear()
            self._occupied[t] = np.pad(self.scene.occupied(max(t, 0)), RADIUS)
        return self._occupied[t]

    def steps_to_goal(self, cell) -> float:
        """Shortest walkable path from ``cell`` to the goal, in steps (no pedestrians)."""
        return float(self._to_goal[cell[0] + RADIUS, cell[1] + RADIUS])

    def observe(self, state) -> np.ndarray:
        """The ``(4, SIDE, SIDE)`` window around the robot at ``state.t`` (module docstring)."""
        out = np.empty((self.network.channels, SIDE, SIDE), np.float32)
        self._observe_into(state, out)
        return out

    def _observe_into(self, state, out) -> None:
        """Fill ``out[:4]``, the four channels of the module docstring (subclasses
        that see more fill the rest)."""
        r, c = state.robot
        box = (slice(r, r + SIDE), slice(c, c + SIDE))
        out[0] = self._occupancy(state.t)[box]
        out[1] = self._occupancy(state.t - 1 if state.t > 0 else state.t)[box]
        out[2] = self._blocked[box]
        here = self._to_goal[r + RADIUS, c + RADIUS]
        delta = np.clip(self._to_goal[box] - here, -RADIUS, RADIUS) / RADIUS
        out[3] = np.where(np.isfinite(self._to_goal[box]), delta, 1.0)

    def logits(self, window) -> np.ndarray:
        """The move logits (path prior included) of an observed window."""
        if self._forward is None:
            self._forward = NumpyForward(self.network)
        return self._forward.logits(window)

    def act(self, state) -> int:
        return int(np.argmax(self.logits(self.observe(state))))

    def save(self, path) -> Path:
        return cache.save_torch({"metadata": {**self.metadata, "format": MODEL_FORMAT},
                                 "state_dict": self.network.state_dict()}, path)

    @classmethod
    def load(cls, path) -> EgoGridPolicy:
        try:
            saved = cache.load_torch(path)
        except Exception as err:  # noqa: BLE001 - any unreadable file, named
            raise ValueError(f"{path}: cannot read Ego-grid weights "
                             f"({err.__class__.__name__}: {err})") from None
        meta = saved.get("metadata", {}) if isinstance(saved, dict) else {}
        if meta.get("format") != MODEL_FORMAT:
            raise ValueError(f"{path}: not Ego-grid weights of format {MODEL_FORMAT}")
        network = EgoGridNetwork()
        network.load_state_dict(saved["state_dict"])
        policy = cls(network)
        policy.metadata = meta
        return policy


class EgoGridEnv(gym.Wrapper):
    """A :class:`~crowdnav.env.CrowdNavEnv` seen through the ego window, with the
    same potential-based progress term as Grid-SA-CADRL's environment.

    ``policy`` is what observes (default an untrained :class:`EgoGridPolicy`);
    the robots that see forecasts pass theirs, with the forecasts of training.
    """

    def __init__(self, env, shaping: Shaping | float = 0.05,
                 policy: EgoGridPolicy | None = None):
        super().__init__(env)
        self.policy = policy or EgoGridPolicy()
        self.shaping = shaping if isinstance(shaping, Shaping) else Shaping(float(shaping))
        channels = self.policy.network.channels
        self.observation_space = gym.spaces.Box(-1.0, 1.0, (channels, SIDE, SIDE), np.float32)
        self.action_space = gym.spaces.Discrete(len(grid.MOVES))

    def reset(self, *, seed=None, options=None):
        _, info = self.env.reset(seed=seed, options=options)
        sim = self.env.unwrapped.sim
        self.policy.reset(sim.scene, sim.episode, sim.walkable)
        return self.policy.observe(sim.state()), sb3.renamed(info)

    def step(self, action):
        sim = self.env.unwrapped.sim
        before = sim.robot
        _, r, terminated, truncated, info = self.env.step(int(action))
        d = self.policy.steps_to_goal
        r += self.shaping(d(before), d(sim.robot))
        return self.policy.observe(sim.state()), float(r), terminated, truncated, sb3.renamed(info)


def _sb3_policy_class(channels: int = CHANNELS, prior: MovePrior = PATH_PRIOR):
    """stable-baselines3's actor-critic around :class:`EgoGridNetwork`: its body as
    the features extractor, its heads as the action and value nets, and the
    prior (default the path prior) added to the action logits."""
    # stable-baselines3 imports torch (seconds): only for training.
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

    class Body(BaseFeaturesExtractor):
        def __init__(self, observation_space):
            super().__init__(observation_space, features_dim=128)
            self.net = EgoGridNetwork(channels=channels, prior=prior).body

        def forward(self, x):
            return self.net(x)

    class PriorPolicy(ActorCriticPolicy):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, features_extractor_class=Body,
                             net_arch=dict(pi=[], vf=[]), **kwargs)
            nn.init.zeros_(self.action_net.weight)
            nn.init.zeros_(self.action_net.bias)

        def forward(self, obs, deterministic=False):
            self._prior = prior.torch(obs)
            return super().forward(obs, deterministic)

        def evaluate_actions(self, obs, actions):
            self._prior = prior.torch(obs)
            return super().evaluate_actions(obs, actions)

        def get_distribution(self, obs):
            self._prior = prior.torch(obs)
            return super().get_distribution(obs)

        def _get_action_dist_from_latent(self, latent_pi):
            logits = self.action_net(latent_pi) + self._prior
            return self.action_dist.proba_distribution(action_logits=logits)

    return PriorPolicy


def make_ppo(scene, episodes, checkpoint_prefix, settings, seed: int):
    """PPO over ``settings.n_envs`` :class:`EgoGridEnv` copies of ``CrowdNavEnv``
    (``checkpoint_prefix`` is unused: this robot starts from its prior, not from
    cadrl_ros)."""
    vec = sb3.make_vec_env(scene, episodes, settings,
                           lambda env: EgoGridEnv(env, settings.progress_term()), seed)
    return sb3.make_model(_sb3_policy_class(), vec, settings, seed)


# The trainer's interface (crowdnav.training.ppo.Robot).
POLICY = EgoGridPolicy


def policy_from_state(state_dict) -> EgoGridPolicy:
    """A policy from an :class:`EgoGridNetwork` state dict."""
    network = EgoGridNetwork()
    network.load_state_dict(state_dict)
    return EgoGridPolicy(network)


def model_metadata() -> dict:
    """What saved weights record of the code that reads them."""
    return {"format": MODEL_FORMAT, "window radius": RADIUS, "prior": PRIOR}


def network_from_sb3(model, network: EgoGridNetwork) -> EgoGridNetwork:
    """``network`` with the weights of a PPO model's actor-critic
    (:func:`_sb3_policy_class`) copied in."""
    with torch.no_grad():
        network.body.load_state_dict(model.policy.features_extractor.net.state_dict())
        network.policy_head.load_state_dict(model.policy.action_net.state_dict())
        network.value_head.load_state_dict(model.policy.value_net.state_dict())
    return network


def network_into_sb3(network: EgoGridNetwork, model) -> None:
    """Copy ``network``'s weights into a PPO model's actor-critic (a warm start)."""
    with torch.no_grad():
        model.policy.features_extractor.net.load_state_dict(network.body.state_dict())
        model.policy.action_net.load_state_dict(network.policy_head.state_dict())
        model.policy.value_net.load_state_dict(network.value_head.state_dict())


def greedy_from_sb3(model) -> EgoGridPolicy:
    """The greedy :class:`EgoGridPolicy` of a PPO model built by :func:`make_ppo`."""
    return EgoGridPolicy(network_from_sb3(model, EgoGridNetwork()))
