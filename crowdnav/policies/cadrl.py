"""GA3C-CADRL driving the robot on the grid (paper, section IV-B, Fig. 7).

:class:`SACADRLPolicy` runs the cadrl_ros network of
:mod:`crowdnav.policies.ga3c` (the paper's "pre-trained SA-CADRL network",
which is GA3C-CADRL, Everett et al. 2018) on crowdnav's grid: continuous
positions in cell units, sub-goals along a static shortest path, sliding
along walls.  :data:`ABLATION` lists the changes that make it drive as
cadrl_ros does, one at a time, and :func:`geometric_floor` the fewest steps a
mover at its speed could need.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from crowdnav import grid
from crowdnav.data import get_data_home
from crowdnav.planning.reference import distances_to
from crowdnav.policies.base import Policy, action_towards
from crowdnav.policies.ga3c import (
    ACTIONS,
    HOST_SIZE,
    INPUT_MEAN,
    INPUT_SIZE,
    INPUT_STD,
    N_OTHER,
    GA3CNetwork,
    NumpyForward,
    load_ga3c_network,
)

# The network's names stay importable from here, where they have always been.
__all__ = [
    "ABLATION",
    "ACTIONS",
    "GA3CNetwork",
    "INPUT_MEAN",
    "INPUT_STD",
    "NumpyForward",
    "SACADRLPolicy",
    "geometric_floor",
    "load_ga3c_network",
]

# cadrl_ros's robot and pedestrian radii (metres; here cells): cadrl_node.py of
# mit-acl/cadrl_ros, commit 1b7bf7a8, veh_data['radius'] and PED_RADIUS.
ROBOT_RADIUS = 0.5
PEDESTRIAN_RADIUS = 0.3


def _wrap(angle):
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


def _next_cells(to_goal, walkable, goal, tie_break: str = "goal"):
    """For every cell, the walkable king-move neighbour a shortest path to the goal takes.

    The neighbour of fewest steps to the goal, ties broken by the squared
    distance to the goal (``"goal"``) or by the smallest ``(row, col)``
    (``"index"``); a remaining tie keeps the first in :data:`crowdnav.grid.MOVES`
    order.  Returns ``(rows, cols)`` as nested lists, for fast lookups.
    """
    rows, cols = to_goal.shape
    r, c = np.mgrid[0:rows, 0:cols]
    best = (np.full((rows, cols), np.inf), np.full((rows, cols), np.inf))
    next_r, next_c = r.copy(), c.copy()
    for dr, dc in grid.MOVES[1:]:
        nr, nc = r + dr, c + dc
        ok = (nr >= 0) & (nr < rows) & (nc >= 0) & (nc < cols)
        nr, nc = nr.clip(0, rows - 1), nc.clip(0, cols - 1)
        ok &= walkable[nr, nc]
        steps = np.where(ok, to_goal[nr, nc], np.inf)
        if tie_break == "goal":
            tie = ((nr - goal[0]) ** 2 + (nc - goal[1]) ** 2).astype(float)
        else:
            tie = (nr * cols + nc).astype(float)
        better = ok & ((steps < best[0]) | ((steps == best[0]) & (tie < best[1])))
        best[0][better], best[1][better] = steps[better], tie[better]
        next_r[better], next_c[better] = nr[better], nc[better]
    return next_r.tolist(), next_c.tolist()


class SACADRLPolicy(Policy):
    """The cadrl_ros network driving the robot on the grid (paper, section IV-B, Fig. 7).

    The paper calls it "SA-CADRL (checkpoint)"; the checkpoint is GA3C-CADRL
    (Everett et al. 2018).  The robot keeps a continuous position and
    heading in cell units.  Each grid step is ``decisions_per_step``
    network decisions (5 by default: one every 0.16 s of the 0.8 s step; cadrl_ros
    itself decides every 0.1 s), each decision
    turning at most 30 degrees: a decision picks one of the 11 actions (a
    fraction of the preferred speed and a heading change) and moves the
    robot ``1 / decisions_per_step`` of that speed, with the pedestrians
    extrapolated along their last step within the grid step.  The step is
    mapped to the cell it ends in -- a step that stays inside the cell is a
    stationary step (Fig. 7).

    The network cannot see walls.  A decision that would end in a
    non-walkable cell slides along the wall (the move's component parallel
    to it), and only when both components are blocked does the robot stay
    and turn towards its sub-goal; turning in place was a deadlock, because
    the network would turn back into the wall.

    Units: one cell is the network's metre and one step its second, so the
    preferred speed of 1 cell per step is the paper's "preferred speed set
    to match the grid cell size".  The constants:

    * ``radius = 0.5`` and ``pedestrian_radius = 0.3`` cells: cadrl_ros's
      robot and pedestrian radii in metres (``cadrl_node.py`` of
      mit-acl/cadrl_ros, commit 1b7bf7a8: ``veh_data['radius']`` and
      ``PED_RADIUS``), a cell standing for the network's metre; the last row
      of :data:`ABLATION` measures the step from ``0.5 + 0.5``, with which
      everyone within a cell is already in contact, a state the network was
      never trained on;
    * ``sensing_horizon = 8`` cells: cadrl_ros's 8 (metres);
    * ``subgoal_distance = 8`` cells: the network was trained on goals a
      few metres away (its distance-to-goal input is scaled by 5), so a
      farther goal is replaced by a sub-goal (:meth:`subgoal`): the farthest
      of the next ``lookahead`` cells of the shortest walkable path in
      straight sight of the robot's real position, pulled in to at most
      ``subgoal_distance`` cells, which also steers it around walls.  Among
      equally short king-move paths the one towards the goal is taken
      (``tie_break="goal"``), so the sub-goals stay near the straight line.

    Observation (cadrl_ros ``agent.observe``): the host frame's x axis
    points at the (sub)goal; other agents within the horizon, at most 10,
    ordered farthest first so the closest comes last; a pedestrian's
    velocity is its last step.

    Parameters
    ----------
    network : GA3CNetwork, optional
        Default: loaded from the data home's ``cadrl_ros/network_01900000``.
    decisions_per_step : int, default 5
        Chosen from a sweep of 1, 5 and 10 (notebook 04, ``figures/04_ga3c_ablation.md``):
        on the first 300 of the authors' episodes they gave 45.5%, 26.1% and 25.0%
        delay and MRP 99, 69 and 57; ten decisions cost twice the time of five for
        little more.
    tie_break : {"goal", "index"}
        ``"index"`` is the earlier rule (smallest ``(row, col)``), kept for the ablation.
    slide : bool, default True
        ``False``: the earlier wall handling (turn in place, sight from the cell
        centre), kept for the ablation.
    lookahead : int, default 32
        Path cells searched for the farthest visible one (see :meth:`subgoal`);
        on 100 held-out episodes with nobody on the floor, 8, 16 and 32 gave
        10.8%, 9.8% and 9.1% delay against a geometric floor of 8.3%.
    """

    name = "SA-CADRL (GA3C-CADRL checkpoint)"

    def __init__(self, network=None, data_home=None, radius: float = ROBOT_RADIUS,
                 pedestrian_radius: float = PEDESTRIAN_RADIUS, pref_speed: float = 1.0,
                 sensing_horizon: float = 8.0, subgoal_distance: int = 8,
                 decisions_per_step: int = 5, tie_break: str = "goal", slide: bool = True,
                 lookahead: int = 32):
        if network is None:
            network = load_ga3c_network(get_data_home(data_home) / "cadrl_ros" / "network_01900000")
        if tie_break not in ("goal", "index"):
            raise ValueError(f"tie_break must be 'goal' or 'index', got {tie_break!r}")
        if int(decisions_per_step) < 1:
            raise ValueError("decisions_per_step must be at least 1")
        if not 0 < pref_speed <= 1:
            # More than one cell per step could jump over a cell.
            raise ValueError("pref_speed must lie in (0, 1] cells per step")
        self.network = network.eval()
        self.radius, self.pedestrian_radius = float(radius), float(pedestrian_radius)
        self.pref_speed, self.sensing_horizon = float(pref_speed), float(sensing_horizon)
        self.subgoal_distance = int(subgoal_distance)
        self.lookahead = int(lookahead)
        self.decisions_per_step = int(decisions_per_step)
        self.tie_break, self.slide = tie_break, bool(slide)

    def reset(self, scene, episode, walkable, rng=None) -> None:
        super().reset(scene, episode, walkable, rng)
        self._forward = NumpyForward(self.network)  # the weights as they are now
        self._to_goal = distances_to(self.walkable, episode.goal)
        self._paths, self._next = {}, None
        self._subgoal_key = None
        self._past_t = None  # the step whose histories _past_xy holds
        self._open = bool(self.walkable.all())
        self.cell = tuple(episode.start)
        self.position = _centre(self.cell)
        goal = self.subgoal(self.cell)
        d = goal - self.position
        self.heading = float(np.arctan2(d[1], d[0])) if d.any() else 0.0
        self.positions = [self.position.copy()]  # one per step, beside the robot's cells

    def steps_to_goal(self, cell) -> float:
        """Shortest walkable path from ``cell`` to the goal, in steps (no pedestrians)."""
        return float(self._to_goal[tuple(cell)])

    def _path(self, cell) -> list:
        """The next ``lookahead`` cells of the shortest walkable path from ``cell``."""
        cell = tuple(cell)
        if cell not in self._paths:
            if self._next is None:
                self._next = _next_cells(self._to_goal, self.walkable, self.episode.goal,
                                         self.tie_break)
            next_row, next_col = self._next
            path, (r, c) = [], cell
            for _ in range(self.lookahead):
                if not 0 < self._to_goal[r, c] < np.inf:
                    break
                r, c = next_row[r][c], next_col[r][c]
                path.append((r, c))
            self._paths[cell] = path
        return self._paths[cell]

    def _visible(self, origin, targets) -> np.ndarray:
        """For each target point, whether the segment from ``origin`` stays on walkable
        cells (sampled every quarter cell or finer)."""
        if self._open:
            return np.ones(len(targets), bool)
        n = int(np.ceil(np.abs(targets - origin).max() * 4)) + 2
        f = np.linspace(0.0, 1.0, n)[None, :, None]
        points = origin + f * (targets - origin)[:, None, :]
        cols = np.floor(points[..., 0]).astype(int)
        rows = np.floor(points[..., 1]).astype(int)
        inside = (rows >= 0) & (rows < grid.N_ROWS) & (cols >= 0) & (cols < grid.N_COLS)
        ok = self.walkable[rows.clip(0, grid.N_ROWS - 1), cols.clip(0, grid.N_COLS - 1)]
        return (inside & ok).all(axis=1)

    def subgoal(self, cell, position=None) -> np.ndarray:
        """The (sub)goal in continuous cell units ``(x, y)``.

        The farthest cell, at most ``lookahead`` steps along the shortest
        walkable path, that the robot can see in a straight line of walkable
        cells -- from ``position`` (its real position) when ``slide``, else
        from the cell centre; a target farther than ``subgoal_distance`` is
        pulled in to that distance along the line of sight, so the network
        keeps seeing goals at the few metres it was trained on while the
        direction follows the straight line past the corners of the
        king-move path.
        """
        cell = tuple(cell)
        if self.slide and position is not None:
            origin = np.asarray(position, float)
        else:
            origin = _centre(cell)
        key = (cell, None if position is None else tuple(np.round(origin, 6)))
        if self._subgoal_key == key:
            return self._subgoal_value
        best = cell
        path = self._path(cell)
        if self.slide and path:
            visible = self._visible(origin, np.array([_centre(c) for c in path]))
            blocked = np.flatnonzero(~visible)
            seen = len(path) if len(blocked) == 0 else int(blocked[0])
            # The next path cell is one king move away, which the grid always
            # allows; a sight line grazing a wall corner must not hide it, or the
            # sub-goal becomes the robot's own cell and the network stops.
            best = path[max(seen, 1) - 1]
        else:
            for step in path:
                line = grid.rasterise_segment(cell, step)
                if not self.walkable[line[:, 0], line[:, 1]].all():
                    break
                best = step
        target = _centre(best)
        d = target - origin
        far = float(np.hypot(*d))
        if far > self.subgoal_distance:
            target = origin + d * (self.subgoal_distance / far)
        self._subgoal_key, self._subgoal_value = key, target
        return target

    def observation(self, state, fraction: float = 0.0) -> np.ndarray:
        """cadrl_ros's 75-value observation of the robot and the pedestrians at ``state.t``
        (``fraction`` of a step later, pedestrians extrapolated along their last step)."""
        goal = self.subgoal(self.cell, self.position)
        to_goal = goal - self.position
        distance = float(np.hypot(*to_goal))
        parallel = to_goal / distance if distance > 1e-8 else np.array([1.0, 0.0])
        orthogonal = np.array([-parallel[1], parallel[0]])
        obs = np.zeros(INPUT_SIZE)
        obs[1:5] = (distance, _wrap(self.heading - np.arctan2(parallel[1], parallel[0])),
                    self.pref_speed, self.radius)
        past = self._past(state.t)
        if len(past):
            velocity = (past[:, -1] - past[:, -2]) / 30.0  # px -> cell units, (x, y)
            position = past[:, -1] / 30.0 + fraction * velocity
            relative = position - self.position
            centres = np.hypot(relative[:, 0], relative[:, 1])
            gap = centres - self.radius - self.pedestrian_radius
            seen = np.flatnonzero(centres <= self.sensing_horizon)
            # Farthest first, the closest last: keep the 10 closest.
            seen = seen[np.argsort(-gap[seen], kind="stable")][-N_OTHER:]
            block = np.column_stack([
                relative[seen] @ parallel, relative[seen] @ orthogonal,
                velocity[seen] @ parallel, velocity[seen] @ orthogonal,
                np.full(len(seen), self.pedestrian_radius),
                np.full(len(seen), self.radius + self.pedestrian_radius), gap[seen],
            ])
            obs[0] = len(seen)
            obs[1 + HOST_SIZE : 1 + HOST_SIZE + block.size] = block.ravel()
        return obs

    def _past(self, t: int) -> np.ndarray:
        # One history per step, however many decisions look at it.
        if self._past_t != t:
            self._past_t, self._past_xy = t, self.scene.history(t)[1]
        return self._past_xy

    def act(self, state) -> int:
        action = self._act(state)
        self.positions.append(self.position.copy())
        return action

    def _act(self, state) -> int:
        if tuple(state.robot) != self.cell:  # the simulator refused the last move
            self.cell = tuple(state.robot)
            self.position = _centre(self.cell)
        start = self.cell
        m = self.decisions_per_step
        for k in range(m):
            # The softmax is monotone: the most likely action has the largest logit.
            speed, turn = ACTIONS[int(np.argmax(self._forward.logits(self.observation(state,
                                                                                     k / m))))]
            self._decide(float(speed) * self.pref_speed / m, float(turn))
        return action_towards(start, self.cell) if self.cell != start else 0

    def _walkable_at(self, position) -> bool:
        row, col = int(np.floor(position[1])), int(np.floor(position[0]))
        return (0 <= row < grid.N_ROWS and 0 <= col < grid.N_COLS
                and bool(self.walkable[row, col]))

    def _decide(self, distance: float, turn: float) -> None:
        """Carry out one decision: turn, then move ``distance`` cells (sliding along walls)."""
        heading = float(_wrap(self.heading + turn))
        step = distance * np.array([np.cos(heading), np.sin(heading)])
        self.heading = heading
        moved = self.position + step
        if self._walkable_at(moved):
            self.position = moved
        elif self.slide:
            # The component along the wall, the longer first: sliding keeps the
            # robot moving where turning in place let the network turn back.
            along = [np.array([step[0], 0.0]), np.array([0.0, step[1]])]
            along.sort(key=lambda v: -abs(v).sum())
            for v in along:
                if abs(v).sum() > 1e-9 and self._walkable_at(self.position + v):
                    self.position = self.position + v
                    break
            else:
                self._face_subgoal()
        else:
            self._face_subgoal()
        self.cell = _cell_of(self.position)

    def _face_subgoal(self) -> None:
        d = self.subgoal(self.cell, self.position) - self.position
        if d.any():
            self.heading = float(np.arctan2(d[1], d[0]))


_BEFORE = dict(tie_break="index", decisions_per_step=1, slide=False, lookahead=8,
               subgoal_distance=12, radius=0.5, pedestrian_radius=0.5)

ABLATION = [
    ("before: smallest-index sub-goals, 1 decision per step, turn at walls, radii 0.5 + 0.5",
     _BEFORE),
    ("+ sub-goals tie-broken towards the goal", {**_BEFORE, "tie_break": "goal"}),
    ("+ 5 decisions per step", {**_BEFORE, "tie_break": "goal", "decisions_per_step": 5}),
    ("+ slide along walls, sight from the real position, 32-cell look-ahead",
     {"radius": 0.5, "pedestrian_radius": 0.5}),
    ("+ cadrl_ros's radii, robot 0.5 and pedestrians 0.3 (the default)", {}),
]
"""The changes that make :class:`SACADRLPolicy` drive as cadrl_ros does, one at a time:
``(label, constructor arguments)``, each row adding one change to the row above."""


def geometric_floor(episodes, walkable) -> np.ndarray:
    """The fewest steps a robot moving at most one cell-unit per step needs for each episode.

    The paper maps SA-CADRL's continuous moves to cells with its preferred
    speed set to one cell per step (section IV-B, Fig. 7), but measures delay
    against king-move optima, where a diagonal costs one step: a Euclidean
    mover needs at least the length of the shortest any-angle path on the
    walkable cells from the start cell's centre into the goal cell.  That
    length is taken on the graph of straight moves of up to three cells in
    each axis whose segment stays on walkable cells (within about 1% of the
    any-angle shortest path), less ``sqrt(2) / 2``, the most a path can save
    by entering the goal cell before its centre, and rounded up.

    Parameters
    ----------
    episodes : crowdnav.sim.EpisodeSet
    walkable : ndarray of bool, shape (36, 64)
        The mask they are replayed on (``episodes.walkable_for(scene)``).

    Returns
    -------
    ndarray of int, shape (n,)
        Never below the episode's optimal steps.
    """
    walkable = np.asarray(walkable, bool)
    index = np.arange(walkable.size).reshape(walkable.shape)
    rows, cols = np.nonzero(walkable)
    offsets = [(dr, dc) for dr in range(-3, 4) for dc in range(-3, 4)
               if (dr, dc) != (0, 0) and np.gcd(dr, dc) == 1]
    src, dst, length = [], [], []
    fractions = np.linspace(0.0, 1.0, 25)
    for dr, dc in offsets:
        r2, c2 = rows + dr, cols + dc
        ok = (r2 >= 0) & (r2 < grid.N_ROWS) & (c2 >= 0) & (c2 < grid.N_COLS)
        r1, c1, r2, c2 = rows[ok], cols[ok], r2[ok], c2[ok]
        # Points along the centre-to-centre segment, nudged off cell borders.
        y = r1[:, None] + 0.5 + fractions * dr + 1e-7
        x = c1[:, None] + 0.5 + fractions * dc + 1e-7
        clear = walkable[np.floor(y).astype(int).clip(0, grid.N_ROWS - 1),
                         np.floor(x).astype(int).clip(0, grid.N_COLS - 1)].all(axis=1)
        src.append(index[r1[clear], c1[clear]])
        dst.append(index[r2[clear], c2[clear]])
        length.append(np.full(clear.sum(), np.hypot(dr, dc)))
    graph = coo_matrix((np.concatenate(length), (np.concatenate(src), np.concatenate(dst))),
                       shape=(walkable.size, walkable.size)).tocsr()
    goals = index[episodes.goal[:, 0], episodes.goal[:, 1]]
    unique, which = np.unique(goals, return_inverse=True)
    distance = dijkstra(graph, directed=False, indices=unique)
    starts = index[episodes.start[:, 0], episodes.start[:, 1]]
    d = distance[which, starts]
    steps = np.ceil(np.clip(d - np.sqrt(0.5), 0.0, None) - 1e-9)
    steps = np.where(np.isfinite(steps), steps, 0).astype(np.int64)
    return np.maximum(steps, np.asarray(episodes.optimal_steps, np.int64))


def _centre(cell) -> np.ndarray:
    return np.array([cell[1] + 0.5, cell[0] + 0.5])


def _cell_of(position) -> tuple[int, int]:
    col = int(np.clip(np.floor(position[0]), 0, grid.N_COLS - 1))
    row = int(np.clip(np.floor(position[1]), 0, grid.N_ROWS - 1))
    return (row, col)

