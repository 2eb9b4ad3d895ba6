"""The replay crowd simulator (docs/design.md, "The simulation contract"; paper, section V-B).

The recorded pedestrians replay step by step and never react to the robot.
The robot occupies one cell of the 64x36 grid and takes one of the nine
:data:`crowdnav.grid.MOVES` per step.  Within a step: observe the state at
``t`` -> choose an action -> robot and pedestrians move to ``t+1`` -> the
collisions at ``t+1`` are classified:

* **SR**: the robot did not change cell, the pedestrian did (walked into it);
* **SP**: the robot changed cell, the pedestrian did not (robot walked into
  a standing person);
* **MRP**: both changed cell;
* **held**: neither changed cell -- an earlier collision going on;
* **swap**: robot and pedestrian exchanged cells within the step, which
  cell coincidence alone misses.

A pedestrian who appears at ``t+1`` counts as moving.  An episode ends when
the robot reaches its goal, when the recording ends, or at the step cap (a
timeout, a failure that is reported, never dropped).
"""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import NamedTuple

import numpy as np

from crowdnav import grid
from crowdnav.cache import atomic_write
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
    "run_episode",
]

COLLISION_TYPES = ("SR", "SP", "MRP", "held")
_MOVES = tuple(tuple(int(v) for v in move) for move in grid.MOVES)  # ints, not numpy scalars
_QUIET_BELOW = 2000
"""Episodes :meth:`EpisodeSet.generate` draws without a progress bar (a few seconds)."""
DEFAULT_STEP_CAP = 200
"""Steps before an episode times out: 160 s, over three times the longest
optimal path on the grid (63 steps)."""


class Collisions(NamedTuple):
    """Collision counts of one step (or summed over an episode)."""

    SR: int = 0
    SP: int = 0
    MRP: int = 0
    held: int = 0
    swaps: int = 0

    def __add__(self, other):  # element-wise, not tuple concatenation
        return Collisions(*(a + b for a, b in zip(self, other)))


def classify_collisions(robot_before, robot_after, ids_before, cells_before, ids_after,
                        cells_after) -> Collisions:
    """Classify the collisions of one step (see the module docstring).

    Parameters
    ----------
    robot_before, robot_after : (int, int)
        Robot cells at ``t`` and ``t+1``.
    ids_before, ids_after : ndarray of int
        Pedestrians present at ``t`` and ``t+1``, sorted.
    cells_before, cells_after : ndarray of int, shape (n, 2)
        Their cells.
    """
    robot_before = np.asarray(robot_before)
    robot_after = np.asarray(robot_after)
    robot_moved = bool((robot_before != robot_after).any())
    ids_before = np.asarray(ids_before)
    where = np.searchsorted(ids_before, ids_after)
    present = where < len(ids_before)
    present[present] = ids_before[where[present]] == ids_after[present]
    before = np.zeros_like(cells_after)
    before[present] = cells_before[where[present]]
    ped_moved = ~present | (before != cells_after).any(axis=1)
    hit = (cells_after == robot_after).all(axis=1)
    sr = int((hit & ped_moved).sum()) if not robot_moved else 0
    sp = int((hit & ~ped_moved).sum()) if robot_moved else 0
    mrp = int((hit & ped_moved).sum()) if robot_moved else 0
    held = int((hit & ~ped_moved).sum()) if not robot_moved else 0
    swaps = 0
    if robot_moved:
        swaps = int((present & (before == robot_after).all(axis=1)
                     & (cells_after == robot_before).all(axis=1)).sum())
    return Collisions(sr, sp, mrp, held, swaps)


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
        paper's Fig. 6) from what it loses to the crowd: every policy should
        reach every goal, and the grid policies in the optimal steps.
        """
        from crowdnav.data import Trajectories

        nobody = Trajectories(
            ped_id=np.empty(0, np.int64), offsets=np.zeros(1, np.int64),
            step=np.empty(0, np.int64), xy=np.empty((0, 2), np.float64),
            interpolated=np.empty(0, bool), n_steps=self.n_steps,
            digest=self.trajectories.digest)
        return Scene(nobody, self.walkable)


@dataclass(frozen=True)
class Episode:
    """A navigation task: leave ``start`` at ``start_step``, reach ``goal``."""

    start_step: int
    start: tuple[int, int]
    goal: tuple[int, int]
    optimal_steps: int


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
            hits = classify_collisions(self.robot, after, *self.scene.pedestrians(before),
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


# ---------------------------------------------------------------------- episode sets

@dataclass(frozen=True, eq=False)
class EpisodeSet:
    """Episodes as arrays, with where they came from.

    Attributes
    ----------
    start_step : ndarray of int, shape (n,)
    start, goal : ndarray of int, shape (n, 2)
        ``(row, col)`` cells.
    optimal_steps : ndarray of int, shape (n,)
    seed : int or None
        The seed they were generated from (None for the authors' set).
    window : (int, int) or None
        ``[first, stop)`` steps the start steps were drawn from.
    open_grid : bool
        Replay them with every cell walkable (the authors' protocol, whose
        optimal steps ignore walls).
    source : str
    """

    start_step: np.ndarray
    start: np.ndarray
    goal: np.ndarray
    optimal_steps: np.ndarray
    seed: int | None = None
    window: tuple[int, int] | None = None
    open_grid: bool = False
    source: str = "generated"
    notes: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.start_step)

    def __getitem__(self, i: int) -> Episode:
        return Episode(int(self.start_step[i]), tuple(int(v) for v in self.start[i]),
                       tuple(int(v) for v in self.goal[i]), int(self.optimal_steps[i]))

    def __iter__(self):
        return (self[i] for i in range(len(self)))

    def __repr__(self) -> str:
        return (f"EpisodeSet({len(self)} episodes, source={self.source!r}, seed={self.seed}, "
                f"window={self.window}, open_grid={self.open_grid})")

    def walkable_for(self, scene: Scene) -> np.ndarray:
        return np.ones(grid.SHAPE, bool) if self.open_grid else scene.walkable

    def head(self, n: int) -> EpisodeSet:
        """The first ``n`` episodes."""
        return EpisodeSet(self.start_step[:n], self.start[:n], self.goal[:n],
                          self.optimal_steps[:n], self.seed, self.window, self.open_grid,
                          self.source, self.notes)

    @classmethod
    def generate(cls, scene: Scene, n: int, seed: int, window: tuple[int, int],
                 min_distance: int = 10, progress: bool = False) -> EpisodeSet:
        """Draw ``n`` episodes from a seed (docs/design.md, "Episodes").

        Start steps are uniform in ``window``; start and goal are uniform
        over walkable cells with nobody in them at the start step, at least
        ``min_distance`` king moves apart.  ``progress`` shows a bar when
        there are more than :data:`_QUIET_BELOW` to draw (some 3 ms each).
        """
        first, stop = (int(v) for v in window)
        if not 0 <= first < stop <= scene.n_steps - 1:
            raise ValueError(f"window {window} must lie inside 0..{scene.n_steps - 1}")
        if n < 0:
            raise ValueError("n must be non-negative")
        rng = np.random.default_rng(np.random.SeedSequence(seed))
        walk = np.argwhere(scene.walkable)
        out = []
        bar = None
        if progress and n > _QUIET_BELOW:
            from tqdm.auto import tqdm  # only when asked for

            bar = tqdm(total=n, desc="drawing episodes")
        while len(out) < n:
            t = int(rng.integers(first, stop))
            free = walk[~scene.occupied(t)[walk[:, 0], walk[:, 1]]]
            a, b = free[rng.integers(len(free), size=2)]
            if grid.chebyshev(a, b) < min_distance:
                continue
            optimal = scene.optimal_steps(a, b)
            if np.isfinite(optimal):
                out.append((t, *a, *b, int(optimal)))
                if bar is not None:
                    bar.update()
        if bar is not None:
            bar.close()
        rows = np.array(out, dtype=np.int64).reshape(-1, 6)
        return cls(rows[:, 0], rows[:, 1:3], rows[:, 3:5], rows[:, 5], int(seed),
                   (first, stop), False, "generated", {"min_distance": min_distance})

    @classmethod
    def from_authors(cls, data_home=None, scene: Scene | None = None) -> EpisodeSet:
        """The paper authors' 975 episodes (``paper-episodes/gen_paths.npy``).

        Their optimal steps equal the Chebyshev distance for every episode:
        the authors planned on the open grid, with no walls.  The set is
        therefore replayed on the open grid (``open_grid=True``).  With a
        ``scene``, ``notes`` records how many endpoints fall on cells its
        walkable mask rejects and how many optimal paths would be longer with
        walls.
        """
        from crowdnav.data import DataError
        from crowdnav.data import get_data_home as locate

        path = locate(data_home) / "paper-episodes" / "gen_paths.npy"
        where = "row {i} (0-based)"
        try:
            rows = np.load(path, allow_pickle=False)
        except FileNotFoundError:
            raise DataError(f"{path} is missing; run `crowdnav fetch paper-episodes` or set "
                            "CROWDNAV_DATA.", path) from None
        except Exception as err:  # noqa: BLE001 -- NumPy's header parser raises SyntaxError too
            raise DataError(f"{path}: not a NumPy array file ({type(err).__name__}); run "
                            "`crowdnav fetch --force paper-episodes` for the pinned file",
                            path) from None
        if rows.ndim != 2 or rows.shape[1] != 6 or len(rows) == 0:
            raise DataError(f"{path}: expected rows of 6 integers, got shape {rows.shape}", path)
        if rows.dtype != np.int64:
            # Floats would run, and a NaN optimal step would report "delay nan";
            # narrower integers wrap (uint8 holds no -1, int8 no start step 200).
            raise DataError(f"{path}: expected integer rows (int64), got {rows.dtype}; "
                            "run `crowdnav fetch --force paper-episodes` for the pinned file",
                            path)
        _check_rows(rows, path, where, scene)
        if scene is not None:
            _check_paths(rows, path, where, scene, open_grid=True)
        notes = {}
        if scene is not None:
            w = scene.walkable
            off = ~w[rows[:, 1], rows[:, 2]] | ~w[rows[:, 3], rows[:, 4]]
            notes["endpoints off the walkable mask"] = int(off.sum())
            notes["optimal steps = Chebyshev distance"] = int(
                (grid.chebyshev(rows[:, 1:3], rows[:, 3:5]) == rows[:, 5]).sum())
        at_goal = (rows[:, 1:3] == rows[:, 3:5]).all(axis=1)
        notes["episodes that start at their goal"] = int(at_goal.sum())
        return cls(rows[:, 0], rows[:, 1:3], rows[:, 3:5], rows[:, 5], None, None, True,
                   "authors (gen_paths.npy)", notes)

    def save(self, path: os.PathLike | str) -> Path:
        """CSV with a header line that records seed, window, source and the number of
        episodes (so that a file cut short at a line boundary is recognised)."""
        path = Path(path)
        with atomic_write(path) as tmp, open(tmp, "w", newline="", encoding="utf-8") as f:
            window = "" if self.window is None else f"{self.window[0]}:{self.window[1]}"
            seed = "" if self.seed is None else self.seed
            f.write(f"# crowdnav episodes; seed={seed}; window={window}; "
                    f"open_grid={int(self.open_grid)}; source={self.source}; "
                    f"episodes={len(self)}\n")
            w = csv.writer(f)
            w.writerow(_EPISODE_COLUMNS)
            w.writerows(np.column_stack([self.start_step, self.start, self.goal,
                                         self.optimal_steps]).tolist())
        return path

    @classmethod
    def load(cls, path: os.PathLike | str, scene: Scene | None = None) -> EpisodeSet:
        """Read an episode file written by :meth:`save`.

        The two header lines are required (a file without its column line
        would otherwise lose its first episode), and so is at least one
        episode.  Every row is checked (six whole numbers, cells on the 36x64
        grid, optimal steps no fewer than the king moves from start to goal);
        with a ``scene`` also a start step inside its recording, start and
        goal walkable on the grid the episode is replayed on, and optimal
        steps no more than the shortest path there, so that a delay can never
        come out negative.  Anything else raises
        :class:`crowdnav.data.DataError` naming the file and the line.
        """
        from crowdnav.data import DataError

        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError as err:
            raise DataError(f"{path}: not a crowdnav episode file (not UTF-8 text: {err.reason} "
                            f"at byte {err.start})", path) from None
        except IsADirectoryError:
            raise DataError(f"{path} is a folder, not an episode file", path) from None
        lines = text.splitlines()
        if not lines or not lines[0].startswith("# crowdnav episodes"):
            raise DataError(f"{path}, line 1: not a crowdnav episode file (expected the header "
                            "line '# crowdnav episodes; seed=...', which EpisodeSet.save writes)",
                            path)
        meta = _episode_meta(path, lines[0])
        if len(lines) < 2 or lines[1].strip() != ",".join(_EPISODE_COLUMNS):
            got = lines[1] if len(lines) > 1 else "nothing"
            raise DataError(f"{path}, line 2: expected the column line "
                            f"'{','.join(_EPISODE_COLUMNS)}', got {got[:80]!r}", path)
        values = []
        for line, row in enumerate(csv.reader(lines[2:]), start=3):
            if not row:
                continue  # a blank line (a trailing newline too many)
            try:
                values.append([int(v) for v in row])
            except ValueError:
                raise DataError(f"{path}, line {line}: expected whole numbers, got "
                                f"{','.join(row)[:80]!r}", path) from None
            if len(row) != 6:
                raise DataError(f"{path}, line {line}: expected 6 values (start_step, "
                                f"start_row, start_col, goal_row, goal_col, optimal_steps), "
                                f"got {len(row)}", path)
        if not values:
            raise DataError(f"{path}: no episodes (the file has its header lines only)", path)
        if meta["episodes"] is not None and meta["episodes"] != len(values):
            raise DataError(f"{path}: the header line says {meta['episodes']} episodes, the file "
                            f"holds {len(values)} (cut short, or rows added by hand?)", path)
        try:
            rows = np.array(values, dtype=np.int64).reshape(-1, 6)
        except OverflowError:
            raise DataError(f"{path}: a value does not fit a 64-bit integer", path) from None
        lines_of = [i + 3 for i, row in enumerate(csv.reader(lines[2:])) if row]
        _check_rows(rows, path, "line {line}", scene, lines=lines_of)
        open_grid = meta.get("open_grid") == "1"
        if scene is not None:
            _check_paths(rows, path, "line {line}", scene, open_grid, lines=lines_of)
        return cls(rows[:, 0], rows[:, 1:3], rows[:, 3:5], rows[:, 5], meta.get("seed"),
                   meta.get("window"), open_grid, meta.get("source", "generated"),
                   {"file": str(path)})


_EPISODE_COLUMNS = ("start_step", "start_row", "start_col", "goal_row", "goal_col",
                    "optimal_steps")


def _episode_meta(path, header: str) -> dict:
    """The ``key=value`` fields of an episode file's first line, checked."""
    from crowdnav.data import DataError

    meta = {}
    for part in header[1:].split(";")[1:]:
        key, eq, value = part.strip().partition("=")
        if not eq:
            raise DataError(f"{path}, line 1: expected key=value fields after "
                            f"'# crowdnav episodes;', got {part.strip()[:40]!r}", path)
        meta[key] = value
    try:
        meta["seed"] = int(meta["seed"]) if meta.get("seed") else None
        # Files written before the count was recorded have no episodes= field.
        meta["episodes"] = int(meta["episodes"]) if meta.get("episodes") else None
        if meta.get("window"):
            first, stop = (int(v) for v in meta["window"].split(":"))
            meta["window"] = (first, stop)
        else:
            meta["window"] = None
    except ValueError:
        raise DataError(f"{path}, line 1: seed and episodes must be whole numbers and window "
                        "'first:stop' (whole numbers)", path) from None
    return meta


def _check_paths(rows, path, where: str, scene, open_grid: bool, lines=None, first_line=0):
    """Refuse episodes whose start or goal is not walkable on the grid they are
    replayed on, or whose optimal steps exceed the shortest path there (the
    delay would come out negative)."""
    from crowdnav.data import DataError

    def refuse(i, what):
        at = where.format(i=i, line=lines[i] if lines is not None else first_line + i)
        raise DataError(f"{path}, {at}: {what} (row {rows[i].tolist()})", path)

    walkable = np.ones(grid.SHAPE, bool) if open_grid else np.asarray(scene.walkable, bool)
    grid_name = "the open grid" if open_grid else "the scene's walkable grid"
    for i, (start, goal) in enumerate(zip(rows[:, 1:3], rows[:, 3:5])):
        for name, cell in (("start", start), ("goal", goal)):
            if not walkable[tuple(cell)]:
                refuse(i, f"the {name} cell {tuple(int(v) for v in cell)} is not walkable")
    if open_grid:
        shortest = grid.chebyshev(rows[:, 1:3], rows[:, 3:5]).astype(float)
    else:
        shortest = np.empty(len(rows))
        goals, which = np.unique(rows[:, 3:5], axis=0, return_inverse=True)
        for g, goal in enumerate(goals):
            mine = np.flatnonzero(which.reshape(-1) == g)
            dist = distances_to(walkable, goal)
            shortest[mine] = dist[rows[mine, 1], rows[mine, 2]]
    unreachable = np.flatnonzero(~np.isfinite(shortest))
    if len(unreachable):
        refuse(unreachable[0], f"the goal cannot be reached from the start on {grid_name}")
    longer = np.flatnonzero(rows[:, 5] > shortest)
    if len(longer):
        i = longer[0]
        refuse(i, f"optimal steps {rows[i, 5]}, more than the shortest path "
               f"({int(shortest[i])} steps) on {grid_name}; the delay would come out too low")


def _check_rows(rows, path, where: str, scene: Scene | None = None, first_line: int = 0,
                lines=None):
    """Refuse episode rows the simulator cannot run, naming the file and row
    (``where`` is formatted with ``i``, the row index, and ``line``: the
    ``lines[i]`` given, else ``first_line + i``)."""
    from crowdnav.data import DataError

    def refuse(i, what):
        at = where.format(i=i, line=lines[i] if lines is not None else first_line + i)
        raise DataError(f"{path}, {at}: {what} (row {rows[i].tolist()})", path)

    cells = np.concatenate([rows[:, 1:3], rows[:, 3:5]], axis=1)
    limits = np.array([grid.N_ROWS, grid.N_COLS] * 2)
    off = np.flatnonzero(((cells < 0) | (cells >= limits)).any(axis=1))
    if len(off):
        refuse(off[0], f"a cell off the {grid.N_ROWS}x{grid.N_COLS} grid (rows 0.."
               f"{grid.N_ROWS - 1}, columns 0..{grid.N_COLS - 1})")
    # No path is shorter than the king moves between start and goal; 0 is
    # right only for an episode that starts at its goal (the authors' set has one).
    least = grid.chebyshev(rows[:, 1:3], rows[:, 3:5])
    short = np.flatnonzero(rows[:, 5] < least)
    if len(short):
        i = short[0]
        refuse(i, f"optimal steps {rows[i, 5]}, fewer than the {least[i]} king moves from "
               "start to goal")
    last = (scene.n_steps - 2) if scene is not None else None
    outside = np.flatnonzero((rows[:, 0] < 0) | ((rows[:, 0] > last) if last is not None
                                                  else False))
    if len(outside):
        bound = f"0..{last}" if last is not None else "0 or more"
        refuse(outside[0], f"start step {rows[outside[0], 0]} is outside the recording "
               f"(steps {bound} can start an episode)")
