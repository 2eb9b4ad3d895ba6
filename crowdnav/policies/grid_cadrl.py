"""Grid-SA-CADRL: the GA3C-CADRL body with a 9-move grid head, trained by actor-critic
(paper, section IV-B-2, Fig. 5's variant).

The LSTM(64) and the three 256-unit layers start from the cadrl_ros
checkpoint; the value head is the checkpoint's; a new policy head maps the
256 features to the 9 grid moves of :data:`crowdnav.grid.MOVES` (the paper:
"a move into one of the 8 neighbouring grid squares or standing still", so
the robot can also move backwards).  Training is advantage actor-critic on
whole episodes (returns with generalised advantage estimation), on episodes
that start in the training window of the time split only.

Reward, in the spirit of GA3C-CADRL (Everett et al. 2018):
:data:`crowdnav.env.REWARD_WEIGHTS` -- ``+1`` for reaching the goal,
``-0.25`` per collision the robot causes (SP, MRP, swap), ``-0.1`` per
collision it suffers standing (SR, held), ``-0.01`` per step.
"""

from __future__ import annotations

import copy
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn

from crowdnav import grid
from crowdnav.env import REWARD_WEIGHTS, reward
from crowdnav.policies.base import Policy, action_towards
from crowdnav.policies.cadrl import GA3CNetwork, SACADRLPolicy, load_ga3c_network

__all__ = ["GridNetwork", "GridSACADRLPolicy", "train_grid_sacadrl"]

MODEL_FORMAT = 1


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

    def observe(self, state) -> np.ndarray:
        """cadrl_ros's observation with the robot at its cell centre, facing its (sub)goal."""
        obs = self._observer
        obs.position = np.array([state.robot[1] + 0.5, state.robot[0] + 0.5])
        d = obs.subgoal(state.robot) - obs.position
        self._goal_angle = float(np.arctan2(d[1], d[0])) if d.any() else 0.0
        obs.heading = self._goal_angle
        return obs.observation(state)

    def steps_to_goal(self, cell) -> float:
        """Shortest walkable path from ``cell`` to the episode's goal, in steps."""
        return self._observer.steps_to_goal(cell)

    def move(self, robot, action: int) -> int:
        """The simulator action (index into ``grid.MOVES``) of a goal-relative grid action."""
        if action == 0:
            return 0
        k = int(np.round((self._goal_angle + (action - 1) * np.pi / 4) / (np.pi / 4))) % 8
        dx, dy = DIRECTIONS[k]
        return action_towards(robot, (robot[0] + dy, robot[1] + dx))

    def act(self, state) -> int:
        x = self.observe(state)
        with torch.no_grad():
            log_p, _ = self.network(x[None])
        p = log_p[0].exp().numpy().astype(np.float64)
        action = int(self.rng.choice(len(p), p=p / p.sum())) if self.sample else int(p.argmax())
        return self.move(state.robot, action)

    # ------------------------------------------------------------------ saving
    def save(self, path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        torch.save({"metadata": self.metadata, "state_dict": self.network.state_dict()}, path)
        return path

    @classmethod
    def load(cls, path, expect: dict | None = None):
        """Weights written by :meth:`save`; ``expect`` lists metadata that must match
        (else ``ValueError``, so stale weights are retrained, not reused)."""
        saved = torch.load(path, weights_only=False)
        meta = saved.get("metadata", {})
        for key, value in (expect or {}).items():
            if meta.get(key) != value:
                raise ValueError(f"{path}: {key} is {meta.get(key)!r}, expected {value!r}")
        network = GridNetwork(GA3CNetwork())
        network.load_state_dict(saved["state_dict"])
        policy = cls(network.eval())
        policy.metadata = meta
        return policy


def train_grid_sacadrl(scene, episodes, checkpoint_prefix, n_episodes: int = 1000,
                       seed: int = 0, lr: float = 3e-4, gamma: float = 0.97, lam: float = 0.95,
                       entropy: float = 0.01, shaping: float = 0.05, step_cap: int = 100,
                       progress: bool = False):
    """Train Grid-SA-CADRL by advantage actor-critic, one episode per update.

    Parameters
    ----------
    scene : crowdnav.sim.Scene
    episodes : crowdnav.sim.EpisodeSet
        Training episodes (the time split's training window); episode ``i``
        of training is ``episodes[i % len(episodes)]``.
    checkpoint_prefix : path-like
        The cadrl_ros checkpoint the body starts from.
    shaping : float, default 0.05
        Weight of the potential-based shaping term ``shaping * (d(s) -
        d(s'))``, with ``d`` the shortest walkable path to the goal in steps:
        it rewards progress without changing which policies are optimal (Ng,
        Harada, Russell, ICML 1999), and lets a fresh grid head learn from the
        first episodes instead of waiting for a random walk to hit the goal.
    n_episodes, seed, lr, gamma, lam, entropy, step_cap
        The schedule; the same seed gives the same weights on the CPU.

    Returns
    -------
    policy : GridSACADRLPolicy
        Trained, greedy, with ``metadata``.
    history : pandas.DataFrame
        Per training episode: ``return, steps, reached, caused, suffered``.
    """
    import pandas as pd

    from crowdnav.sim import Simulator

    torch.manual_seed(seed)
    previous = torch.are_deterministic_algorithms_enabled()
    torch.use_deterministic_algorithms(True)
    start = time.perf_counter()
    try:
        network = GridNetwork(load_ga3c_network(checkpoint_prefix), seed=seed).train()
        optimiser = torch.optim.Adam(network.parameters(), lr=lr)
        policy = GridSACADRLPolicy(network, sample=True)
        seeds = np.random.SeedSequence(seed).spawn(n_episodes)
        walkable = episodes.walkable_for(scene)
        rows = []
        iterator = range(n_episodes)
        if progress:
            from tqdm.auto import tqdm

            iterator = tqdm(iterator, desc="training Grid-SA-CADRL")
        for i in iterator:
            episode = episodes[i % len(episodes)]
            sim = Simulator(scene, episode, walkable, step_cap)
            policy.reset(scene, episode, walkable, np.random.default_rng(seeds[i]))
            observations, actions, rewards = [], [], []
            caused = suffered = 0
            while not sim.done:
                state = sim.state()
                observations.append(policy.observe(state))
                with torch.no_grad():
                    log_p, _ = network(observations[-1][None])
                p = log_p[0].exp().numpy().astype(np.float64)
                action = int(policy.rng.choice(len(p), p=p / p.sum()))
                hits = sim.step(policy.move(state.robot, action))
                actions.append(action)
                progress_made = policy.steps_to_goal(state.robot) - policy.steps_to_goal(sim.robot)
                rewards.append(reward(hits, sim.reached) + shaping * progress_made)
                caused += hits.SP + hits.MRP + hits.swaps
                suffered += hits.SR + hits.held
            if observations:
                _update(network, optimiser, observations, actions, rewards, sim.reached,
                        gamma, lam, entropy)
            rows.append({"episode": i, "return": float(sum(rewards)), "steps": sim.steps,
                         "reached": sim.reached, "caused": caused, "suffered": suffered})
    finally:
        torch.use_deterministic_algorithms(previous)
    network.eval()
    trained = GridSACADRLPolicy(network)
    trained.metadata = {"format": MODEL_FORMAT, "n_episodes": n_episodes, "seed": seed,
                        "lr": lr, "gamma": gamma, "lam": lam, "entropy": entropy,
                        "shaping": shaping,
                        "step_cap": step_cap, "episodes_seed": episodes.seed,
                        "episodes_window": list(episodes.window or ()),
                        "reward": dict(REWARD_WEIGHTS),
                        "train_seconds": time.perf_counter() - start}
    return trained, pd.DataFrame(rows)


def _update(network, optimiser, observations, actions, rewards, reached, gamma, lam, entropy):
    x = torch.tensor(np.array(observations), dtype=torch.float32)
    log_p, values = network(x)
    with torch.no_grad():
        v = values.numpy()
        # Bootstrap from the last value unless the episode really ended at the goal.
        nxt = np.append(v[1:], 0.0 if reached else v[-1])
        deltas = np.asarray(rewards) + gamma * nxt - v
        advantages = np.zeros_like(deltas)
        running = 0.0
        for t in range(len(deltas) - 1, -1, -1):
            running = deltas[t] + gamma * lam * running
            advantages[t] = running
        returns = torch.tensor(advantages + v, dtype=torch.float32)
        adv = torch.tensor(advantages, dtype=torch.float32)
    chosen = log_p[torch.arange(len(actions)), torch.tensor(actions)]
    policy_loss = -(chosen * adv).mean()
    value_loss = 0.5 * ((returns - values) ** 2).mean()
    entropy_bonus = -(log_p.exp() * log_p).sum(dim=1).mean()
    loss = policy_loss + value_loss - entropy * entropy_bonus
    optimiser.zero_grad()
    loss.backward()
    nn.utils.clip_grad_norm_(network.parameters(), 1.0)
    optimiser.step()
