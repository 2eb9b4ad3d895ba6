"""Many episodes of the replay stepped in one NumPy call, seen through the ego window.

The recorded pedestrians never react to the robot, so the crowd at a step is
a table lookup: which cells are taken at each step (``Scene._taken``), and,
for the robots that see forecasts, the forecast made at each step.  A batch
of ``n`` robots therefore steps as arrays: their moves, the walls they are
refused by, whether anyone stands where they land (the rare steps where
someone does are classified by :func:`crowdnav.collisions.classify`, the one
collision rule), the reward, the ends of their episodes, and their ego
windows (:mod:`crowdnav.policies.ego_grid`, :mod:`crowdnav.policies.forecast_grid`),
all by fancy indexing.  Only the residual robot's planner, D* Lite, still
steps robot by robot.

:class:`EgoVecEnv` is a stable-baselines3 ``VecEnv`` that gives the same
transitions as ``DummyVecEnv`` over :class:`~crowdnav.policies.ego_grid.EgoGridEnv`
copies of :class:`~crowdnav.env.CrowdNavEnv` (a test steps both through the
same episodes and actions and compares every observation, reward, end and
collision), several times faster (``benchmarks/vec_env.py``).
"""

from __future__ import annotations

import numpy as np

from crowdnav import grid
from crowdnav.collisions import Collisions, classify
from crowdnav.env import REWARD_WEIGHTS, Shaping
from crowdnav.planning.reference import distances_to
from crowdnav.policies.ego_grid import CHANNELS, RADIUS, SIDE
from crowdnav.sim import State

__all__ = ["EgoVecEnv"]

_MOVES = np.asarray(grid.MOVES, dtype=np.int64)
_SPAN = np.arange(SIDE)
_PADDED = (grid.N_ROWS + 2 * RADIUS, grid.N_COLS + 2 * RADIUS)
_NO_HIT = Collisions()._asdict()


def _vec_env_base():
    # stable-baselines3 imports torch (seconds): only for training.
    from stable_baselines3.common.vec_env import VecEnv

    return VecEnv


class EgoVecEnv(_vec_env_base()):
    """``n_envs`` robots on episodes of ``episodes``, stepped together.

    Parameters
    ----------
    scene : crowdnav.sim.Scene
    episodes : crowdnav.sim.EpisodeSet
        Walled (the scene's mask); each reset draws one at random.
    n_envs : int
    step_cap : int
    reward : dict, optional
        :data:`crowdnav.env.REWARD_WEIGHTS`-style weights.
    shaping : crowdnav.env.Shaping or float
        The progress term, as :class:`~crowdnav.policies.ego_grid.EgoGridEnv` adds it.
    forecasts : crowdnav.predictors.precomputed.Precomputed, optional
        The forecasts of every step the episodes reach: five more channels.
    planners : callable, optional
        ``planners()`` makes one residual robot's planner
        (:class:`~crowdnav.policies.DStarLitePolicy`); with it a tenth channel
        marks each planner's next cell.
    seed : int
    """

    render_mode = None

    def __init__(self, scene, episodes, n_envs: int, step_cap: int, reward=None,
                 shaping: Shaping | float = 0.05, forecasts=None, planners=None, seed: int = 0):
        import gymnasium as gym

        walkable = episodes.walkable_for(scene)
        if walkable is not scene.walkable:
            raise ValueError("train on walled episodes (open_grid=False)")
        channels = CHANNELS + (0 if forecasts is None else 5) + (0 if planners is None else 1)
        if planners is not None and forecasts is None:
            raise ValueError("the residual robot's channels need the forecasts")
        super().__init__(int(n_envs),
                         gym.spaces.Box(-1.0, 1.0, (channels, SIDE, SIDE), np.float32),
                         gym.spaces.Discrete(len(grid.MOVES)))
        self.scene, self.episodes, self.step_cap = scene, episodes, int(step_cap)
        self.walkable = walkable
        w = {**REWARD_WEIGHTS, **(reward or {})}
        self.w_goal, self.w_caused = float(w["goal"]), float(w["caused"])
        self.w_suffered, self.w_step = float(w["suffered"]), float(w["step"])
        self.shaping = shaping if isinstance(shaping, Shaping) else Shaping(float(shaping))
        self.channels = channels
        self._taken = scene._taken
        self._occupied = np.pad(self._taken.reshape(-1, *grid.SHAPE),
                                ((0, 0), (RADIUS, RADIUS), (RADIUS, RADIUS))).astype(np.float32)
        self._blocked = np.pad(~walkable, RADIUS, constant_values=True).astype(np.float32)
        self._forecasts = None if forecasts is None else self._padded_forecasts(forecasts)
        self._first_forecast = None if forecasts is None else forecasts.first_step
        self._planners = None if planners is None else [planners() for _ in range(self.num_envs)]
        self._distances: dict = {}
        n = self.num_envs
        self.t = np.zeros(n, np.int64)
        self.robot = np.zeros((n, 2), np.int64)
        self.goal = np.zeros((n, 2), np.int64)
        self.steps = np.zeros(n, np.int64)
        self.episode_index = np.zeros(n, np.int64)
        self.totals = np.zeros((n, len(Collisions._fields)), np.int64)
        self._to_goal = np.zeros((n, *_PADDED), np.float64)
        self._actions = None
        self.rng = np.random.default_rng(seed)
        self.draw = None
        """Optional ``draw(env_index) -> episode index``; default a random episode."""

    @staticmethod
    def _padded_forecasts(table) -> np.ndarray:
        cells = 5 * grid.N_ROWS * grid.N_COLS
        bits = np.unpackbits(table.packed, axis=1, count=cells).reshape(-1, 5, *grid.SHAPE)
        return np.pad(bits, ((0, 0), (0, 0), (RADIUS, RADIUS), (RADIUS, RADIUS)))

    # --- episodes ---------------------------------------------------------------

    def _distances_to(self, goal) -> np.ndarray:
        goal = (int(goal[0]), int(goal[1]))
        if goal not in self._distances:
            if len(self._distances) > 512:
                self._distances.clear()
            d = distances_to(self.walkable, goal)
            self._distances[goal] = np.pad(np.where(np.isfinite(d), d, np.inf), RADIUS,
                                           constant_values=np.inf)
        return self._distances[goal]

    def _start(self, i: int) -> None:
        k = int(self.rng.integers(len(self.episodes))) if self.draw is None else int(self.draw(i))
        episode = self.episodes[k]
        self.episode_index[i] = k
        self.t[i] = episode.start_step
        self.robot[i] = episode.start
        self.goal[i] = episode.goal
        self.steps[i] = 0
        self.totals[i] = 0
        self._to_goal[i] = self._distances_to(episode.goal)
        if self._planners is not None:
            self._planners[i].reset(self.scene, episode, self.walkable)

    def _steps_to_goal(self, cells) -> np.ndarray:
        return self._to_goal[np.arange(self.num_envs), cells[:, 0] + RADIUS, cells[:, 1] + RADIUS]

    # --- observation ------------------------------------------------------------

    def _observe(self, envs=None) -> np.ndarray:
        """The windows of robots ``envs`` (default all), ``(len(envs), channels, SIDE, SIDE)``."""
        envs = np.arange(self.num_envs) if envs is None else np.asarray(envs)
        robot = self.robot[envs]
        rows = robot[:, 0, None, None] + _SPAN[None, :, None]
        cols = robot[:, 1, None, None] + _SPAN[None, None, :]
        t = self.t[envs][:, None, None]
        out = np.empty((len(envs), self.channels, SIDE, SIDE), np.float32)
        out[:, 0] = self._occupied[t, rows, cols]
        out[:, 1] = self._occupied[np.maximum(t - 1, 0), rows, cols]  # t - 1, or t at 0
        out[:, 2] = self._blocked[rows, cols]
        window = self._to_goal[envs[:, None, None], rows, cols]
        here = self._to_goal[envs, robot[:, 0] + RADIUS, robot[:, 1] + RADIUS][:, None, None]
        delta = np.clip(window - here, -RADIUS, RADIUS) / RADIUS
        out[:, 3] = np.where(np.isfinite(window), delta, 1.0)
        if self._forecasts is not None:
            k = (self.t[envs] - self._first_forecast)[:, None, None, None]
            layer = np.arange(5)[None, :, None, None]
            out[:, CHANNELS:CHANNELS + 5] = self._forecasts[k, layer, rows[:, None],
                                                            cols[:, None]]
        if self._planners is not None:
            out[:, -1] = 0.0
            for j, i in enumerate(envs):
                state = State(int(self.t[i]), (int(self.robot[i, 0]), int(self.robot[i, 1])),
                              (int(self.goal[i, 0]), int(self.goal[i, 1])), int(self.steps[i]))
                dr, dc = _MOVES[self._planners[i].act(state)]
                out[j, -1, RADIUS + dr, RADIUS + dc] = 1.0
        return out

    # --- VecEnv -----------------------------------------------------------------

    def seed(self, seed=None):
        """Reseed the episode draws (stable-baselines3 calls this before a run)."""
        self.rng = np.random.default_rng(seed)
        return [seed] * self.num_envs

    def reset(self):
        for i in range(self.num_envs):
            self._start(i)
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return self._observe()

    def step_async(self, actions) -> None:
        self._actions = np.asarray(actions, dtype=np.int64).reshape(self.num_envs)

    def step_wait(self):
        actions, n = self._actions, self.num_envs
        if actions is None or ((actions < 0) | (actions >= len(grid.MOVES))).any():
            raise ValueError("actions must be 0..8, one per environment")
        before, t = self.robot.copy(), self.t.copy()
        target = before + _MOVES[actions]
        inside = ((target[:, 0] >= 0) & (target[:, 0] < grid.N_ROWS)
                  & (target[:, 1] >= 0) & (target[:, 1] < grid.N_COLS))
        clipped = np.where(inside[:, None], target, 0)
        ok = inside & self.walkable[clipped[:, 0], clipped[:, 1]]
        after = np.where(ok[:, None], target, before)
        now = t + 1
        flat = after[:, 0] * grid.N_COLS + after[:, 1]
        moved = (after != before).any(axis=1)
        in_recording = now < len(self._taken)
        hit = (in_recording & self._taken[np.minimum(now, len(self._taken) - 1), flat]) | (
            moved & self._taken[t, flat])
        step_hits = np.zeros((n, len(Collisions._fields)), np.int64)
        for i in np.flatnonzero(hit):
            step_hits[i] = classify(tuple(before[i]), tuple(after[i]),
                                    *self.scene.pedestrians(int(t[i])),
                                    *self.scene.pedestrians(int(now[i])))
        self.totals += step_hits
        d_before = self._steps_to_goal(before)
        self.robot, self.t, self.steps = after, now, self.steps + 1
        d_after = self._steps_to_goal(after)
        reached = (after == self.goal).all(axis=1)
        end = ~reached & (now >= self.scene.n_steps - 1)
        timeout = ~reached & ~end & (self.steps >= self.step_cap)
        done = reached | end | timeout
        sr, sp, mrp, held, swaps = step_hits.T
        rewards = (self.w_step + self.w_caused * (sp + mrp + swaps)
                   + self.w_suffered * (sr + held) + self.w_goal * reached)
        rewards = rewards + np.array([self.shaping(a, b) for a, b in zip(d_before, d_after)])
        infos = []
        for i in range(n):
            info = {"t": int(now[i]), "episode_index": int(self.episode_index[i]),
                    "collisions": dict(zip(Collisions._fields, self.totals[i].tolist())),
                    "step_collisions": (dict(zip(Collisions._fields, step_hits[i].tolist()))
                                        if hit[i] else dict(_NO_HIT)),
                    "TimeLimit.truncated": bool(done[i] and not reached[i])}
            infos.append(info)
        finished = np.flatnonzero(done)
        if len(finished):
            terminal = self._observe(finished)
            for j, i in enumerate(finished):
                infos[i]["terminal_observation"] = terminal[j]
                self._start(int(i))
        return self._observe(), rewards.astype(np.float32), done, infos

    def close(self) -> None:
        pass

    def get_attr(self, attr_name, indices=None):
        return [getattr(self, attr_name)] * len(list(self._get_indices(indices)))

    def set_attr(self, attr_name, value, indices=None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name, *method_args, indices=None, **method_kwargs):
        raise NotImplementedError("EgoVecEnv steps its robots as arrays: no per-robot envs")

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False] * len(list(self._get_indices(indices)))
