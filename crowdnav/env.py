"""The replay simulator as a :class:`gymnasium.Env`, for learning policies.

Observation (a :class:`gymnasium.spaces.Dict`):

* ``robot``, ``goal``: ``(row, col)`` cells;
* ``pedestrians``: the ``n_observed`` nearest pedestrians' last 5 positions,
  ``(n_observed, 5, 2)`` as ``(x, y)`` in cells relative to the robot's
  cell centre, nearest first, zero-padded;
* ``mask``: which of those rows hold a pedestrian.

Actions are ``Discrete(9)``, the indices of :data:`crowdnav.grid.MOVES`.

Reward (in the spirit of GA3C-CADRL, Everett et al. 2018): ``+1`` on
reaching the goal, ``-0.5`` per collision the robot causes (SP, MRP, swap),
``-0.1`` per collision it suffers standing still (SR, held), and ``-0.01``
per step; the weights are parameters.  A caused collision costs as much as
fifty steps of delay, so stepping aside or waiting a step or two to avoid
it always pays; with ``-0.25`` against a progress bonus (the earlier
weights) a trained robot learned to stop waiting, not to avoid people.
``terminated`` is reaching the goal; ``truncated`` is the end of the
recording or the step cap.

The RL robots' wrappers add a progress term, :class:`Shaping`: potential-based
shaping (Ng, Harada, Russell, ICML 1999, theorem 1) with the potential
``Phi(s) = -weight * d(s)``, ``d`` the shortest walkable path to the goal in
steps.
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from crowdnav import grid
from crowdnav.sim import DEFAULT_STEP_CAP, Simulator

__all__ = ["CrowdNavEnv", "REWARD_WEIGHTS", "SHAPING_FORMS", "Shaping", "reward"]

REWARD_WEIGHTS = {"goal": 1.0, "caused": -0.5, "suffered": -0.1, "step": -0.01}
"""Default reward weights (module docstring)."""


def reward(hits, reached: bool, weights=None) -> float:
    """The step reward for a step's :class:`~crowdnav.sim.Collisions`."""
    w = {**REWARD_WEIGHTS, **(weights or {})}
    return float(w["step"] + w["caused"] * (hits.SP + hits.MRP + hits.swaps)
                 + w["suffered"] * (hits.SR + hits.held) + w["goal"] * bool(reached))


SHAPING_FORMS = {
    "potential": "gamma * Phi(s') - Phi(s): Ng, Harada and Russell's form, policy-invariant",
    "undiscounted": "Phi(s') - Phi(s) = weight * (d(s) - d(s')): the form the models pinned "
                    "before it were trained with; with a discount below 1 it is not "
                    "policy-invariant and charges (1 - gamma) * weight * d per step of waiting",
}
"""The progress term's forms (:class:`Shaping`), by name."""


@dataclass(frozen=True)
class Shaping:
    """The progress term added to the step reward, ``F(s, s')``.

    With ``form="potential"``, ``F = gamma * Phi(s') - Phi(s)`` and
    ``Phi(s) = -weight * d(s)``: along any trajectory the discounted sum
    ``sum_t gamma^t F_t`` telescopes to ``gamma^T Phi(s_T) - Phi(s_0)``, so
    the term changes no policy's ranking (Ng, Harada, Russell 1999,
    theorem 1; ``Phi`` is 0 at the goal, the absorbing state).  A step of
    waiting earns ``(1 - gamma) * weight * d``, which is what the discount
    takes from the progress still to come.  ``form="undiscounted"`` drops
    the ``gamma`` (:data:`SHAPING_FORMS`).

    Attributes
    ----------
    weight : float
        Reward per step of progress along the shortest walkable path.
    gamma : float
        The learner's discount per step.
    form : str
        One of :data:`SHAPING_FORMS`.
    """

    weight: float = 0.05
    gamma: float = 0.97
    form: str = "potential"

    def __post_init__(self):
        if self.form not in SHAPING_FORMS:
            raise ValueError(f"shaping form must be one of {sorted(SHAPING_FORMS)}, "
                             f"got {self.form!r}")
        if not 0 < self.gamma <= 1:
            raise ValueError(f"gamma must be in (0, 1], got {self.gamma!r}")

    def potential(self, d: float) -> float:
        """``Phi`` of a state ``d`` steps from the goal."""
        return -self.weight * float(d)

    def __call__(self, d_before: float, d_after: float) -> float:
        """The term for a step from ``d_before`` to ``d_after`` steps from the goal."""
        discount = self.gamma if self.form == "potential" else 1.0
        return discount * self.potential(d_after) - self.potential(d_before)


class CrowdNavEnv(gym.Env):
    """Navigate one episode of an :class:`~crowdnav.sim.EpisodeSet` per reset.

    Parameters
    ----------
    scene : crowdnav.sim.Scene
    episodes : crowdnav.sim.EpisodeSet
    n_observed : int, default 10
    step_cap : int
    reward_goal, reward_caused, reward_suffered, reward_step : float
    """

    metadata = {"render_modes": []}

    def __init__(self, scene, episodes, n_observed: int = 10, step_cap: int = DEFAULT_STEP_CAP,
                 reward_goal: float = 1.0, reward_caused: float = -0.5,
                 reward_suffered: float = -0.1, reward_step: float = -0.01):
        if len(episodes) == 0:
            raise ValueError("the episode set is empty")
        self.scene, self.episodes = scene, episodes
        self.n_observed, self.step_cap = int(n_observed), int(step_cap)
        self.weights = (reward_goal, reward_caused, reward_suffered, reward_step)
        cell = spaces.Box(low=np.zeros(2, np.int64),
                          high=np.array([grid.N_ROWS - 1, grid.N_COLS - 1], np.int64),
                          dtype=np.int64)
        span = float(max(grid.N_ROWS, grid.N_COLS))
        self.observation_space = spaces.Dict({
            "robot": cell,
            "goal": cell,
            "pedestrians": spaces.Box(-span, span, (self.n_observed, 5, 2), np.float32),
            "mask": spaces.MultiBinary(self.n_observed),
        })
        self.action_space = spaces.Discrete(len(grid.MOVES))
        self.sim: Simulator | None = None

    def reset(self, *, seed=None, options=None):
        """Start an episode: ``options={"episode": i}`` picks one, else one is drawn."""
        super().reset(seed=seed)
        options = options or {}
        i = options.get("episode")
        if i is None:
            i = int(self.np_random.integers(len(self.episodes)))
        if not 0 <= int(i) < len(self.episodes):
            raise ValueError(f"episode {i} is not in 0..{len(self.episodes) - 1}")
        self.episode_index = int(i)
        self.sim = Simulator(self.scene, self.episodes[self.episode_index],
                             self.episodes.walkable_for(self.scene), self.step_cap)
        return self._observation(), self._info()

    def step(self, action):
        if self.sim is None:
            raise RuntimeError("call reset() before step()")
        hits = self.sim.step(int(action))
        goal, caused, suffered, step = self.weights
        r = reward(hits, self.sim.reached,
                   {"goal": goal, "caused": caused, "suffered": suffered, "step": step})
        terminated = bool(self.sim.reached)
        truncated = bool(self.sim.done and not self.sim.reached)
        return self._observation(), r, terminated, truncated, self._info(hits)

    def _observation(self):
        sim = self.sim
        ids, past = self.scene.history(sim.t)
        centre = grid.cell_center_px(sim.robot)
        rel = (past - centre) / grid.CELL_PX
        order = np.argsort(np.linalg.norm(rel[:, -1], axis=1), kind="stable")[: self.n_observed]
        peds = np.zeros((self.n_observed, 5, 2), np.float32)
        span = float(max(grid.N_ROWS, grid.N_COLS))
        peds[: len(order)] = np.clip(rel[order], -span, span)
        mask = np.zeros(self.n_observed, np.int8)
        mask[: len(order)] = 1
        return {
            "robot": np.array(sim.robot, np.int64),
            "goal": np.array(sim.episode.goal, np.int64),
            "pedestrians": peds,
            "mask": mask,
        }

    def _info(self, hits=None):
        info = {"t": self.sim.t, "episode": self.episode_index,
                "collisions": self.sim.collisions._asdict()}
        if hits is not None:
            info["step_collisions"] = hits._asdict()
        return info
