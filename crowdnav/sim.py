"""The replay crowd simulator (docs/design.md, "The simulation contract"; paper, section V-B).

The recorded pedestrians replay step by step and never react to the robot.
The robot occupies one cell of the 64x36 grid and takes one of the nine
:data:`crowdnav.grid.MOVES` per step.  Within a step: observe the state at
``t`` -> choose an action -> robot and pedestrians move to ``t+1`` -> the
collisions at ``t+1`` are classified per pedestrian into SR / SP / MRP / held,
swaps apart, by :func:`crowdnav.collisions.classify` (the one collision rule,
which the authors' loop uses per step).  Episode sets are :mod:`crowdnav.episodes`.

An episode ends when
the robot reaches its goal, when the recording ends, or at the step cap (a
timeout, a failure that is reported, never dropped).
"""

from __future__ import annotations

from functools import cached_property
from typing import NamedTuple

import numpy as np

from crowdnav import grid
from crowdnav.collisions import COLLISION_TYPES, Collisions, classify
from crowdnav.data import Trajectories, load_grand_central
from crowdnav.episodes import Episode, EpisodeSet
from crowdnav.features import scene_history
from crowdnav.planning.reference import distances_to

__all__ = [
    "COLLISION_TYPES",
    "ActionError",
    "Collisions",
    "Episode",
    "EpisodeSet",
    "Scene",
    "Simulator",
    "State",
    "check_action",
    "classify_collisions",
    "load_scene",
    "run_episode",
]

_MOVES = tuple(tuple(int(v) for v in move) for move in grid.MOVES)  # ints, not numpy scalars
DEFAULT_STEP_CAP = 200
"""Steps before an episode times out: 160 s, over three times the longest
optimal path on the grid (63 steps)."""


class Scene:
    """The recorded crowd on the grid, with fast per-step lookups.

    Parameters
    ----------
    trajectories : crowdnav.data.Trajectories
        Everyone to replay: ``load_grand_central(min_length=1)``, gap-filled.
    walkable : ndarray of bool, shape (36, 64), optional
        Where the robot may go; default :func:`crowdnav.grid.walkable_mask`.
    """

    def __init__(self, trajectories, walkable=None):
        self.trajectories = trajectories
        self.walkable = (grid.walkable_mask(trajectories) if walkable is None
                         else np.asarray(walkable, dtype=bool))
        if self.walkable.shape != grid.SHAPE:
            raise ValueError(f"walkable must have shape {grid.SHAPE}, got {self.walkable.shape}")
        self.n_steps = trajectories.n_steps
        self._cells = trajectories.cells

    @cached_property
    def _by_step(self):
        """Everyone's rows ordered by (step, pedestrian id), indexed once.

        Returns ``bounds`` (step ``t`` is ``bounds[t]:bounds[t + 1]``), the
        ids, the ``(row, col)`` cells and the flat cell numbers, read-only:
        a step's pedestrians are then slices, with no sorting per step.
        Pickled with the scene: joblib hands the arrays to its workers as
        memory maps, cheaper than rebuilding them in every chunk (measured).
        """
        t = self.trajectories
        ids = t.ped_id[t.row_trajectory]
        if len(t.ped_id) < 2 or (np.diff(t.ped_id) > 0).all():
            # Rows come trajectory by trajectory, ids increasing: a stable sort by
            # step alone orders them by (step, id), and on 16 bits numpy sorts by
            # radix (a tenth of lexsort's time here).
            key = t.step.astype(np.uint16) if self.n_steps <= 1 << 16 else t.step
            order = np.argsort(key, kind="stable")
        else:
            order = np.lexsort((ids, t.step))
        bounds = np.searchsorted(t.step[order], np.arange(self.n_steps + 1))
        cells = np.take(self._cells, order, axis=0)  # a third of indexing's time for rows
        flat = cells[:, 0] * grid.N_COLS + cells[:, 1]
        tables = (bounds, np.ascontiguousarray(ids[order]), cells, flat)
        for table in tables:
            table.setflags(write=False)
        return tables

    @cached_property
    def _taken(self) -> np.ndarray:
        """``(n_steps, 36 * 64)`` booleans: which cells hold someone at each step.

        The simulator asks one cell of it per step (is anyone where the robot
        lands, or was anyone there before?), a lookup instead of a
        comparison with everyone present.
        """
        bounds, _, _, flat = self._by_step
        taken = np.zeros((self.n_steps, grid.N_ROWS * grid.N_COLS), dtype=bool)
        taken[np.repeat(np.arange(self.n_steps), np.diff(bounds[:self.n_steps + 1])), flat] = True
        taken.setflags(write=False)
        return taken

    def pedestrians(self, t: int) -> tuple[np.ndarray, np.ndarray]:
        """Ids (sorted) and cells of the pedestrians present at step ``t``
        (read-only views)."""
        bounds, ids, cells, _ = self._by_step
        if not 0 <= t < self.n_steps:
            return ids[:0], cells[:0]
        lo, hi = bounds[t], bounds[t + 1]
        return ids[lo:hi], cells[lo:hi]

    def flat_cells(self, t: int) -> np.ndarray:
        """``row * 64 + col`` of each pedestrian of :meth:`pedestrians` at ``t``."""
        bounds, _, _, flat = self._by_step
        if not 0 <= t < self.n_steps:
            return flat[:0]
        return flat[bounds[t]:bounds[t + 1]]

    def occupied(self, t: int) -> np.ndarray:
        """Cells holding at least one pedestrian at step ``t``, ``(36, 64)``."""
        out = np.zeros(grid.N_ROWS * grid.N_COLS, dtype=bool)
        out[self.flat_cells(t)] = True
        return out.reshape(grid.SHAPE)

    def history(self, t: int) -> tuple[np.ndarray, np.ndarray]:
        """Ids and padded ``(n, 5, 2)`` px histories of the pedestrians at step ``t``."""
        return scene_history(self.trajectories, t)

    def optimal_steps(self, start, goal, walkable=None) -> float:
        """Shortest path on the walkable grid with no pedestrians."""
        walkable = self.walkable if walkable is None else walkable
        return float(distances_to(walkable, goal)[tuple(start)])

    def without_pedestrians(self) -> Scene:
        """The same hall, walkable mask and length with nobody on the floor.

        An empty scene separates what a policy loses to its own control loop
        (sub-goals, wall handling, the continuous-to-grid mapping of the
        paper's Fig. 7) from what it loses to the crowd: every policy should
        reach every goal, and the grid policies in the optimal steps.
        """
        nobody = Trajectories(
            ped_id=np.empty(0, np.int64), offsets=np.zeros(1, np.int64),
            step=np.empty(0, np.int64), xy=np.empty((0, 2), np.float64),
            interpolated=np.empty(0, bool), n_steps=self.n_steps,
            digest=self.trajectories.digest)
        return Scene(nobody, self.walkable)


def load_scene(data_home=None) -> Scene:
    """Everyone in the Grand Central recording, gap-filled, on the default walkable mask."""
    return Scene(load_grand_central(data_home, min_length=1))


class State(NamedTuple):
    """What a policy sees at step ``t``."""

    t: int
    robot: tuple[int, int]
    goal: tuple[int, int]
    steps_taken: int


class Simulator:
    """One episode of the replay.

    Parameters
    ----------
    scene : Scene
    episode : Episode
    walkable : ndarray of bool, optional
        Overrides the scene's mask (e.g. the open grid of the authors' episodes).
    step_cap : int, default :data:`DEFAULT_STEP_CAP`
    """

    def __init__(self, scene: Scene, episode: Episode, walkable=None,
                 step_cap: int = DEFAULT_STEP_CAP):
        self.scene = scene
        self.episode = episode
        self.walkable = scene.walkable if walkable is None else np.asarray(walkable, bool)
        for name in ("start", "goal"):
            cell = tuple(getattr(episode, name))
            if not (grid.in_bounds(cell) and self.walkable[cell]):
                raise ValueError(f"episode {name} {cell} is not a walkable cell")
        if not 0 <= episode.start_step < scene.n_steps - 1:
            raise ValueError(f"start_step {episode.start_step} is outside the recording")
        self.step_cap = int(step_cap)
        self.reset()

    def reset(self) -> State:
        self.t = self.episode.start_step
        self.robot = tuple(int(v) for v in self.episode.start)
        self._goal = tuple(int(v) for v in self.episode.goal)
        self.steps = 0
        self.collisions = Collisions()
        self.done = self.robot == self._goal
        self.reached = self.done
        self.timeout = False
        self.refused_moves = 0
        self._taken = self.scene._taken
        return self.state()

    def state(self) -> State:
        return State(self.t, self.robot, self._goal, self.steps)

    def target(self, action: int) -> tuple[int, int]:
        """The cell an action leads to; the robot's own cell when the move
        would leave the grid or enter a non-walkable cell."""
        if not 0 <= int(action) < len(grid.MOVES):
            raise ValueError(f"action must be 0..8, got {action!r}")
        dr, dc = _MOVES[int(action)]
        r, c = self.robot[0] + dr, self.robot[1] + dc
        if 0 <= r < grid.N_ROWS and 0 <= c < grid.N_COLS and self.walkable[r, c]:
            return (r, c)
        return self.robot

    def step(self, action: int) -> Collisions:
        """Advance one step with a grid action; returns the step's collisions."""
        if self.done:
            raise RuntimeError("the episode is over; call reset()")
        after = self.target(action)
        self.refused_moves += int(int(action) != 0 and after == self.robot)
        return self._advance(after)

    def move_to(self, cell) -> Collisions:
        """Advance one step to ``cell`` (a continuous move already mapped to its
        cell); it must be at most one king move away and walkable."""
        cell = tuple(int(v) for v in cell)
        if grid.chebyshev(cell, self.robot) > 1:
            raise ValueError(f"{cell} is more than one move from {self.robot}")
        for action, move in enumerate(grid.MOVES):
            if tuple(np.add(self.robot, move)) == cell:
                return self.step(action)
        raise AssertionError("unreachable")  # pragma: no cover

    def _advance(self, after) -> Collisions:
        before = self.t
        self.t = now = before + 1
        self.steps += 1
        # Most steps collide with nobody: nobody ends in the robot's new cell
        # and (for a swap) nobody stood in it before.  Only the rest are
        # classified in full.
        target = after[0] * grid.N_COLS + after[1]
        moved = after != self.robot
        taken = self._taken
        if (now < len(taken) and taken[now, target]) or (moved and taken[before, target]):
            hits = classify(self.robot, after, *self.scene.pedestrians(before),
                                       *self.scene.pedestrians(now))
            self.collisions = self.collisions + hits
        else:
            hits = _NO_COLLISION
        self.robot = after
        if after == self._goal:
            self.done = self.reached = True
        elif self.t >= self.scene.n_steps - 1:
            self.done = True
        elif self.steps >= self.step_cap:
            self.done = self.timeout = True
        return hits


_NO_COLLISION = Collisions()


class ActionError(ValueError):
    """A policy returned something that is not a grid action; names the policy."""


def check_action(policy, action, step=None) -> int:
    """``act``'s answer, checked where it enters the simulator: a whole number
    ``0..8`` (an ``int``, a NumPy integer, or a 0-d integer array).

    Floats are refused, not rounded or truncated (2.7 would silently become
    move 2), and so are booleans, None and arrays of several values.

    Raises
    ------
    ActionError
        Naming the policy, the step and the value.
    """
    at = f"policy {getattr(policy, 'name', None) or type(policy).__name__!r}"
    at += f" at step {step}" if step is not None else ""
    if isinstance(action, np.ndarray) and action.ndim == 0:
        action = action[()]
    if isinstance(action, (bool, np.bool_)) or not isinstance(action, (int, np.integer)):
        shown = repr(action) if np.ndim(action) == 0 else f"an array of shape {np.shape(action)}"
        raise ActionError(f"{at}: act() returned {shown[:60]}; an action is a whole number "
                          f"0..{len(grid.MOVES) - 1} (an index into crowdnav.grid.MOVES)")
    if not 0 <= action < len(grid.MOVES):
        raise ActionError(f"{at}: act() returned {int(action)}; an action is "
                          f"0..{len(grid.MOVES) - 1}")
    return int(action)


def run_episode(policy, scene: Scene, episode: Episode, walkable=None,
                step_cap: int = DEFAULT_STEP_CAP, rng=None, trace: bool = False) -> dict:
    """Run one episode with a policy and return its record.

    The policy is reset with ``policy.reset(scene, episode, walkable, rng)``
    and asked ``policy.act(state)`` for an action each step.

    Returns
    -------
    dict
        ``start_step, steps, optimal_steps, reached, timeout,
        end_of_recording, SR, SP, MRP, held, swaps, refused_moves`` (and
        ``robot_cells``, the path, when ``trace``).
    """
    sim = Simulator(scene, episode, walkable, step_cap)
    policy.reset(scene, episode, sim.walkable, rng)
    path = [sim.robot]
    while not sim.done:
        sim.step(check_action(policy, policy.act(sim.state()), sim.t))
        path.append(sim.robot)
    record = {
        "start_step": episode.start_step,
        "steps": sim.steps,
        "optimal_steps": episode.optimal_steps,
        "reached": sim.reached,
        "timeout": sim.timeout,
        "end_of_recording": sim.done and not sim.reached and not sim.timeout,
        **sim.collisions._asdict(),
        "refused_moves": sim.refused_moves,
    }
    if trace:
        record["robot_cells"] = path
    return record


classify_collisions = classify
"""crowdnav's collision rule, per pedestrian (:func:`crowdnav.collisions.classify`)."""
