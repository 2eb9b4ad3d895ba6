"""The paper authors' robot evaluation, replayed exactly.

The D* Lite rows of the paper's Table I were produced by the notebook
``virtual_robot_framework.ipynb`` and the D* Lite port in ``d_star/`` of
avgaydashenko/cuddly-robot-part-2 (commit
7feede486bb31e380a1a8568c16fcc0e94c4b938); its output ``src/results.npy``
holds, for each of the 975 episodes of ``src/gen_paths.npy``, the steps taken
and the collisions of seven robots (:data:`ROWS`).  This module is crowdnav's
own implementation of that protocol, written from its behaviour, so that
every one of those 14 x 975 numbers is regenerated (:func:`replay`) and new
runs of the same protocol can be made (:func:`replay_robot`).

What the protocol is, in brief (the places where it departs from the
paper's text are marked *):

* Pedestrians are the raw annotated points of the 12,273 files with at
  least 10 points, without gap filling*; a point at ``(x, y, frame)`` is in
  cell ``(int(y / 30), int(x / 30))`` at step ``frame // 20``.
* Static obstacles are the authors' own 36x64 grid (:func:`obstacle_grid`).
* The planner is their D* Lite (:class:`AuthorsDStar`): an unbounded grid*,
  octile heuristic, a cap on expansions per replan, and a tie-breaking path
  extraction.
* Each robot blocks cells of its own 8-neighbourhood only*, one step
  ahead* (:func:`bully_obstacles`, :func:`dummy_obstacles`); the "Perfect
  prediction (0.0)" row is the *cuddly* robot (bully with ``p = 1``), the
  "Baseline" row the *dummy* robot, and the "RFR" and "Behavior-CNN" rows are
  bully robots, noisy oracles that keep each next-step obstacle with
  probability ``p``* (no predictor is in the planning loop).
* Unblocked cells get cost 0, not 1*; a collision is counted once per step,
  at the top of the step, when the robot's cell is occupied* (no SR / SP /
  MRP split; :func:`replay` adds the split by crowdnav's rule).

Delay is ``sum(steps) / sum(optimal) - 1`` with ``optimal`` the Chebyshev
distance of ``gen_paths.npy`` (paper, section V-B, eq. for D).
"""

from __future__ import annotations

import functools
import heapq
import math
import time
from importlib import resources

import numpy as np
import pandas as pd

from crowdnav import grid

__all__ = [
    "ROWS",
    "AuthorsDStar",
    "authors_cells",
    "Crowd",
    "PathCycleError",
    "bully_obstacles",
    "delay",
    "derive_obstacle_grid",
    "dummy_obstacles",
    "episodes",
    "generator_candidates",
    "load_crowd",
    "obstacle_grid",
    "published",
    "replay",
    "replay_robot",
    "ring",
    "run_episode",
    "summary",
]

ROWS = ("cuddly", "dummy", "bully 0.2", "bully 0.4", "bully 0.8", "bully 0.9", "bully 0.99")
"""The seven robots of ``results.npy``, in its row order (rows ``2k, 2k+1`` =
steps, collisions of robot ``k``)."""

PAPER_ROWS = {
    "Perfect prediction": ("cuddly", 1.0),
    "Baseline": ("dummy", None),
    "RFR": ("bully", 0.7322),
    "Behavior-CNN": ("bully", 0.98),
}
"""The paper's D* Lite rows of Table I as the authors' robots: the oracles
keep a next-step obstacle with probability ``1 -`` the predictor's error
score (the random forest's next-cell hit rate 0.7322 for "RFR (0.27)",
``1 - 0.02`` for "Behavior-CNN (0.02)")."""

STEP_PX = 30
FRAME_STEP = 20
SQRT2 = math.sqrt(2)
INF = math.inf

# Successor order of the authors' planner (row, col offsets); it decides
# which of several equally short paths is taken.
_NEIGHBOURS = ((1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1))


# --------------------------------------------------------------------------
# inputs


def obstacle_grid() -> np.ndarray:
    """The authors' static obstacle grid, ``(36, 64)`` bool, True = blocked.

    Their notebook blocks a cell when more than half of its 30x30 pixels are
    obstacle in ``src/Images/obstacles.png``, a file absent from their
    repository.  The grid shipped here (``crowdnav/authors_obstacles.txt``,
    ``#`` blocked, row 0 at the top) was recovered by
    ``scripts/derive_authors_grid.py`` from ``draw_grid.ipynb`` and its saved
    painting ``src/Images/frame.jpg`` (commit 7feede48), which paint exactly
    the blocked cells grey, against the unpainted frame of commit eab9f361.
    """
    text = resources.files("crowdnav").joinpath("authors_obstacles.txt").read_text()
    rows = [line for line in text.splitlines() if line and not line.startswith(";")]
    return np.array([[ch == "#" for ch in line] for line in rows], dtype=bool)


def derive_obstacle_grid(painted, original, threshold: float = 0.6) -> np.ndarray:
    """Recover the authors' obstacle grid from their painting of it.

    ``draw_grid.ipynb`` painted every blocked cell flat grey (128) on the
    station frame.  Inside a painted cell the grey level sits at 128, so its
    mean distance from 128 collapses against the unpainted frame's; elsewhere
    it does not change.  On the authors' frames the ratio is below 0.3 in
    every blocked cell and above 0.98 in every free one.

    Parameters
    ----------
    painted, original : ndarray, shape (1080, 1920) or (1080, 1920, 3)
        The painted frame (``src/Images/frame.jpg`` at commit 7feede48) and
        the unpainted one (the same path at commit eab9f361).
    threshold : float, default 0.6

    Returns
    -------
    ndarray of bool, shape (36, 64)
    """
    def grey_cells(image):
        image = np.asarray(image, dtype=float)
        if image.ndim == 3:  # ITU-R 601 luma, as PIL's "L" mode
            image = image[..., :3] @ np.array([0.299, 0.587, 0.114])
        rows, cols = image.shape[0] // STEP_PX, image.shape[1] // STEP_PX
        # The cells' borders carry JPEG ringing from the painted edges.
        cells = image.reshape(rows, STEP_PX, cols, STEP_PX)[:, 3:-3, :, 3:-3]
        return np.abs(cells - 128).mean(axis=(1, 3))

    ratio = grey_cells(painted) / np.maximum(grey_cells(original), 1e-9)
    return ratio < threshold


class Crowd:
    """The authors' pedestrian table: who is in which cell at which step.

    Parameters
    ----------
    steps, rows, cols, ped : ndarray of int
        One entry per annotated point.
    """

    def __init__(self, steps, rows, cols, ped):
        steps, rows, cols, ped = (np.asarray(a, dtype=np.int64) for a in (steps, rows, cols, ped))
        self.n_steps = int(steps.max()) + 1 if len(steps) else 0
        self._occupied = [set() for _ in range(self.n_steps)]
        self._where = [{} for _ in range(self.n_steps)]
        for t, r, c, p in zip(steps.tolist(), rows.tolist(), cols.tolist(), ped.tolist()):
            self._occupied[t].add((r, c))
            self._where[t][p] = (r, c)
        self._empty = frozenset()

    def occupied(self, t: int):
        """The set of ``(row, col)`` cells holding a point at step ``t``
        (empty outside the recording)."""
        return self._occupied[t] if 0 <= t < self.n_steps else self._empty

    def where(self, t: int) -> dict:
        """Pedestrian id -> cell at step ``t``."""
        return self._where[t] if 0 <= t < self.n_steps else {}

    @classmethod
    def from_trajectories(cls, trajectories, cells) -> Crowd:
        """From :class:`crowdnav.data.Trajectories` and the ``(row, col)``
        cell of each of their points; pedestrian ids are the trajectory index."""
        ped = np.repeat(np.arange(len(trajectories)), trajectories.lengths)
        return cls(trajectories.step, cells[:, 0], cells[:, 1], ped)

    @classmethod
    def from_points(cls, points) -> Crowd:
        """From ``(step, row, col[, ped])`` rows (tests build tiny scenes so)."""
        points = np.asarray(points, dtype=np.int64)
        points = points.reshape(len(points), -1) if len(points) else np.zeros((0, 3), np.int64)
        ped = points[:, 3] if points.shape[1] > 3 else np.arange(len(points))
        return cls(points[:, 0], points[:, 1], points[:, 2], ped)


@functools.lru_cache(maxsize=2)
def _load_crowd(home: str) -> Crowd:
    from crowdnav.data import load_grand_central

    # Raw annotated points only: the authors' table has no interpolated gaps.
    trajectories = load_grand_central(home, min_length=10, fill_gaps="none")
    return Crowd.from_trajectories(trajectories, authors_cells(trajectories))


def authors_cells(trajectories) -> np.ndarray:
    """``(row, col)`` of every point by the authors' mapping,
    ``(int(y / 30), int(x / 30))``."""
    return (trajectories.xy[:, ::-1] / STEP_PX).astype(np.int64)


def load_crowd(data_home=None) -> Crowd:
    """The authors' pedestrian table from the Grand Central annotations.

    Every annotated point of the files with at least 10 points, in cell
    ``(int(y / 30), int(x / 30))`` at step ``frame // 20``; no interpolation
    (x = 1920 falls in column 64, off the grid, as in their table).
    """
    from crowdnav.data import get_data_home as locate

    return _load_crowd(str(locate(data_home)))


def _paper_file(name: str, data_home=None) -> np.ndarray:
    from crowdnav.data import DataError
    from crowdnav.data import get_data_home as locate

    path = locate(data_home) / "paper-episodes" / name
    try:
        array = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise DataError(f"{path} is missing; run `crowdnav fetch paper-episodes` or set "
                        "CROWDNAV_DATA to a data home that has it.", path) from None
    except Exception as err:  # noqa: BLE001 -- NumPy's header parser raises SyntaxError too
        raise DataError(f"{path}: not a NumPy array file ({type(err).__name__}); run "
                        "`crowdnav fetch --force paper-episodes` for the pinned file",
                        path) from None
    if not isinstance(array, np.ndarray) or array.dtype != np.int64:
        # NaN in a float array would become INT64_MIN; a narrower type may have wrapped.
        raise DataError(f"{path}: expected int64, got {getattr(array, 'dtype', type(array))}; "
                        "run `crowdnav fetch --force paper-episodes` for the pinned file", path)
    return array


def episodes(data_home=None) -> pd.DataFrame:
    """The authors' 975 episodes (``gen_paths.npy``), one row each:
    ``start_step, start_row, start_col, goal_row, goal_col, optimal_steps``."""
    from crowdnav.data import DataError

    rows = _paper_file("gen_paths.npy", data_home)
    if rows.ndim != 2 or rows.shape[1] != 6 or not len(rows):
        raise DataError(f"gen_paths.npy: expected rows of 6 integers, got shape {rows.shape}")
    return pd.DataFrame(rows, columns=["start_step", "start_row", "start_col", "goal_row",
                                       "goal_col", "optimal_steps"])


GENERATOR_TRIALS = 2772
"""Candidates the authors' episode generator ran with the Baseline robot
before it had accepted its 1000 episodes."""


def generator_candidates(data_home=None, n: int = GENERATOR_TRIALS) -> pd.DataFrame:
    """The authors' episode generator, replayed up to its planner filter.

    Their generator (``virtual_robot_framework.ipynb`` at commit 6d143ff8 of
    avgaydashenko/cuddly-robot-part-2) seeds the legacy generator with 0 and,
    per candidate, draws start row, start column, goal row, goal column
    (``randint(0, 36)``, ``randint(0, 64)``, twice) and then the start step
    (``randint(0, 2000)``).  It rejects a candidate whose start or goal is a
    static obstacle, or -- a bug, the intended check was the start cell --
    when a pedestrian stands in cell ``(start row, goal row)`` at the start
    step.  Each survivor was then run with the Baseline robot in a
    subprocess killed after 5 s, and only those that finished were kept: the
    975 of :func:`episodes` are a subsequence of these candidates, in order
    (a test checks it).  Their optimal steps are the Chebyshev distance.

    Parameters
    ----------
    data_home : path-like, optional
    n : int, default :data:`GENERATOR_TRIALS`
        How many surviving candidates to return.

    Returns
    -------
    pandas.DataFrame
        The columns of :func:`episodes`, plus ``published``: the index of
        the row in :func:`episodes`, or -1 for a candidate the planner
        filter (or the authors' later removals) dropped.
    """
    crowd, static = load_crowd(data_home), obstacle_grid()
    rs = np.random.RandomState(0)
    rows = []
    while len(rows) < n:
        start_row, start_col, goal_row, goal_col = (rs.randint(0, 36), rs.randint(0, 64),
                                                    rs.randint(0, 36), rs.randint(0, 64))
        step = rs.randint(0, 2000)
        if static[start_row, start_col] or static[goal_row, goal_col]:
            continue
        if (start_row, goal_row) in crowd.occupied(step):  # the authors' check, as written
            continue
        optimal = int(grid.chebyshev((start_row, start_col), (goal_row, goal_col)))
        rows.append((step, start_row, start_col, goal_row, goal_col, optimal))
    out = pd.DataFrame(rows, columns=["start_step", "start_row", "start_col", "goal_row",
                                      "goal_col", "optimal_steps"])
    published_rows = {tuple(r): i for i, r in enumerate(episodes(data_home).to_numpy().tolist())}
    out["published"] = [published_rows.get(tuple(r), -1) for r in out.to_numpy().tolist()]
    return out


def published(data_home=None) -> pd.DataFrame:
    """The authors' ``results.npy``: steps and collisions per robot and episode.

    Returns
    -------
    pandas.DataFrame
        Index ``episode`` (0..974), columns ``(row label, "steps" |
        "collisions")`` for the labels of :data:`ROWS`.
    """
    from crowdnav.data import DataError

    results = _paper_file("results.npy", data_home)
    if results.shape != (2 * len(ROWS), 975):
        raise DataError(f"results.npy: expected shape {(2 * len(ROWS), 975)}, "
                        f"got {results.shape}")
    if (results < 0).any():
        raise DataError("results.npy: negative steps or collisions; run `crowdnav fetch "
                        "--force paper-episodes` for the pinned file")
    columns = pd.MultiIndex.from_product([ROWS, ["steps", "collisions"]])
    out = pd.DataFrame(results.T.astype(np.int64), columns=columns)
    out.index.name = "episode"
    return out


# --------------------------------------------------------------------------
# the planner


class PathCycleError(RuntimeError):
    """The authors' path extraction revisited a cell: it would loop forever
    (the reason their episode generator killed 1,772 candidates after 5 s)."""


class _Entry:
    """An open-list entry: a cell with its key, ordered as the authors' State.

    The first key is compared with a tolerance of 1e-6, the second exactly;
    the order decides which of several tied cells is expanded first, so it
    must be theirs for the replay to be exact.
    """

    __slots__ = ("k1", "k2", "cell")

    def __init__(self, k1, k2, cell):
        self.k1, self.k2, self.cell = k1, k2, cell

    def __lt__(self, other):
        if self.k1 + 1e-6 < other.k1:
            return True
        if self.k1 - 1e-6 > other.k1:
            return False
        return self.k2 < other.k2


def _close(x, y) -> bool:
    return (x == INF and y == INF) or abs(x - y) < 1e-5


_DIAGONAL_EXTRA = SQRT2 - 1
# Each move with its length, in the successor order.
_STEPS = tuple((move, SQRT2 if move[0] and move[1] else 1) for move in _NEIGHBOURS)


def _heuristic(a, b) -> float:
    """Octile distance, ``(sqrt(2) - 1) * min(dr, dc) + max(dr, dc)``."""
    dr, dc = a[0] - b[0], a[1] - b[1]
    dr, dc = (-dr if dr < 0 else dr), (-dc if dc < 0 else dc)
    # Written out rather than with abs/min/max: this runs millions of times.
    return _DIAGONAL_EXTRA * dc + dr if dr > dc else _DIAGONAL_EXTRA * dr + dc


class AuthorsDStar:
    """The authors' D* Lite (Koenig & Likhachev 2002, in the incremental form
    of the C++ port their ``d_star/`` follows), behaviour for behaviour.

    Cells are ``(row, col)`` on an unbounded grid: any cell without a stored
    cost is free with cost 1.  A cell is blocked when its cost is negative;
    edges cost 1 or sqrt(2) times the cost of the cell they leave.
    :meth:`update_cell` ignores the start and the goal.

    Parameters
    ----------
    start, goal : (int, int)
    max_expansions : int
        :meth:`replan` fails after this many expansions (8000 when the first
        five rows of ``results.npy`` were made, 1000 for the last two).
    """

    def __init__(self, start, goal, max_expansions: int = 8000):
        self.start, self.goal = tuple(start), tuple(goal)
        self.max_expansions = int(max_expansions)
        self.info = {}  # cell -> [g, rhs, cost]
        self.open_hash = {}
        self.heap = []
        self.k_m = 0.0
        self.path = []
        self._new_cell(self.goal)
        self._new_cell(self.start)
        # In the authors' code the "last start" is at first the very object
        # that holds the start; moving the start then moves it too, so k_m
        # grows only after a search has replaced that object.
        self._last, self._last_is_start = self.start, True

    # ---- cell store
    def _new_cell(self, u):
        if u not in self.info:
            h = _heuristic(u, self.goal)
            self.info[u] = [h, h, 1.0]

    def g(self, u) -> float:
        info = self.info.get(u)
        return info[0] if info is not None else _heuristic(u, self.goal)

    def rhs(self, u) -> float:
        if u == self.goal:
            return 0.0
        info = self.info.get(u)
        return info[1] if info is not None else _heuristic(u, self.goal)

    def _blocked(self, u) -> bool:
        info = self.info.get(u)
        return info is not None and info[2] < 0

    def _cost(self, a, b) -> float:
        scale = SQRT2 if abs(a[0] - b[0]) + abs(a[1] - b[1]) > 1 else 1
        info = self.info.get(a)
        return scale * info[2] if info is not None else scale

    def _successors(self, u):
        if self._blocked(u):
            return []
        r, c = u
        return [(r + dr, c + dc) for dr, dc in _NEIGHBOURS]

    def _predecessors(self, u):
        r, c = u
        cells = ((r + dr, c + dc) for dr, dc in _NEIGHBOURS)
        return [v for v in cells if not self._blocked(v)]

    # ---- D* Lite
    def _key(self, u):
        val = min(self.rhs(u), self.g(u))
        return _Entry(val + _heuristic(u, self.start) + self.k_m, val, u)

    def _insert(self, u):
        entry = self._key(u)
        self.open_hash[u] = entry.k1 + 1193 * entry.k2
        heapq.heappush(self.heap, entry)

    def _valid(self, entry) -> bool:
        stored = self.open_hash.get(entry.cell)
        return stored is not None and _close(entry.k1 + 1193 * entry.k2, stored)

    def _update_vertex(self, u):
        info, goal = self.info, self.goal
        if u != goal:
            best = INF
            here = info.get(u)
            if here is None or here[2] >= 0:  # a blocked cell has no successors
                r, c = u
                cost = 1 if here is None else here[2]
                for (dr, dc), length in _STEPS:
                    s = (r + dr, c + dc)
                    there = info.get(s)
                    value = (there[0] if there is not None else _heuristic(s, goal)) \
                        + length * cost
                    if value < best:
                        best = value
            if not _close(self.rhs(u), best):
                self._new_cell(u)
                info[u][1] = best
        if not _close(self.g(u), self.rhs(u)):
            self._insert(u)

    def update_cell(self, cell, cost: float):
        """Set a cell's cost (negative = blocked); start and goal are ignored."""
        u = tuple(cell)
        if u == self.start or u == self.goal:
            return
        self._new_cell(u)
        self.info[u][2] = cost
        self._update_vertex(u)

    def block_new(self, cells):
        """:meth:`update_cell` ``(c, -1)`` for cells not yet known to the
        planner (the static grid on a fresh planner), in order, without the
        general bookkeeping: each becomes blocked with rhs = inf and enters
        the open list, exactly as the general path would leave it."""
        info, heap, open_hash = self.info, self.heap, self.open_hash
        start, goal, k_m = self.start, self.goal, self.k_m
        for u in cells:
            if u == start or u == goal:
                continue
            if u in info:
                self.update_cell(u, -1)
                continue
            h = _heuristic(u, goal)
            info[u] = [h, INF, -1]
            entry = _Entry(h + _heuristic(u, start) + k_m, h, u)
            open_hash[u] = entry.k1 + 1193 * entry.k2
            heapq.heappush(heap, entry)

    def update_start(self, cell):
        """Move the start (the robot) to ``cell``."""
        cell = tuple(cell)
        if not self._last_is_start:
            self.k_m += _heuristic(self._last, cell)
        self.start = self._last = cell
        self._last_is_start = True

    def _set_g(self, u, value):
        self._new_cell(u)
        self.info[u][0] = value

    def compute_shortest_path(self) -> int:
        """Expand cells until the start is consistent.

        Returns
        -------
        int
            ``-1`` when the expansion cap was hit (the replan fails), else
            ``0``, ``1`` or ``2`` (done, open list empty, early stop), as the
            authors' code returns them.
        """
        if not self.heap:
            return 1
        self._last_is_start = False
        start = self.start
        start_key = self._key(start)
        k = 0
        heap, heappop = self.heap, heapq.heappop
        while (heap and heap[0] < start_key) or self.rhs(start) != self.g(start):
            if k > self.max_expansions:
                return -1
            k += 1
            inconsistent = self.rhs(start) != self.g(start)
            while True:
                if not heap:
                    return 1
                entry = heappop(heap)
                if not self._valid(entry):
                    continue
                if not entry < start_key and not inconsistent:
                    return 2
                break
            u = entry.cell
            del self.open_hash[u]
            if entry < self._key(u):
                self._insert(u)
            elif self.g(u) > self.rhs(u):
                self._set_g(u, self.rhs(u))
                for v in self._predecessors(u):
                    self._update_vertex(v)
            else:
                self._set_g(u, INF)
                for v in self._predecessors(u):
                    self._update_vertex(v)
                self._update_vertex(u)
            start_key = self._key(start)
        return 0

    def replan(self) -> bool:
        """Search, then extract the path into :attr:`path`.

        The path follows, from the start, the successor minimising edge cost
        plus g; ties (within 1e-5) go to the smaller sum of Euclidean
        distances to the goal and from the start.

        Returns
        -------
        bool
            False when the search hit its cap, the start is unreachable or
            the path runs into a blocked cell.

        Raises
        ------
        PathCycleError
            When the extraction comes back to a cell it has passed (the
            authors' code would loop forever).
        """
        self.path = []
        if self.compute_shortest_path() < 0:
            return False
        if self.g(self.start) == INF:
            return False
        start, goal = self.start, self.goal
        cur, seen, chosen = start, set(), None
        while cur != goal:
            if cur in seen:
                raise PathCycleError(f"path extraction from {start} to {goal} cycles at {cur}")
            seen.add(cur)
            self.path.append(cur)
            successors = self._successors(cur)
            if not successors:
                return False
            c_min, t_min = INF, 0.0
            for s in successors:
                tie = (math.hypot(s[0] - goal[0], s[1] - goal[1])
                       + math.hypot(start[0] - s[0], start[1] - s[1]))
                value = self._cost(cur, s) + self.g(s)
                if (_close(value, c_min) and t_min > tie) or value < c_min:
                    t_min, c_min, chosen = tie, value, s
            if chosen is None:
                raise PathCycleError(f"no successor of {cur} has a finite cost")
            cur = chosen
        self.path.append(goal)
        return True


# --------------------------------------------------------------------------
# the robots


def ring(cell, r: int) -> list:
    """The cells at Chebyshev distance ``r`` of ``cell``, in the authors' order:
    the left column top to bottom, the right column top to bottom, then the
    top row and the bottom row without their corners."""
    i, j = cell
    out = [(x, j - r) for x in range(i - r, i + r + 1)]
    out += [(x, j + r) for x in range(i - r, i + r + 1)]
    out += [(i - r, y) for y in range(j - r + 1, j + r)]
    out += [(i + r, y) for y in range(j - r + 1, j + r)]
    return out


def bully_obstacles(crowd: Crowd, cell, t: int, p: float, rs: np.random.RandomState) -> list:
    """The cells a *bully* robot blocks at step ``t`` (cuddly: ``p = 1``).

    Its 8 neighbours occupied now, then those occupied at ``t + 1``, each of
    the latter kept with probability ``p``.  Eight numbers are drawn from
    ``rs`` every call, kept or not, as the authors' one ``np.random.rand()``
    per neighbour did: the stream position decides later draws.
    """
    around = ring(cell, 1)
    now, then = crowd.occupied(t), crowd.occupied(t + 1)
    out = [c for c in around if c in now]
    draws = rs.random_sample(len(around))
    out += [c for c, d in zip(around, draws.tolist()) if d <= p and c in then]
    return out


def dummy_obstacles(crowd: Crowd, cell, t: int, rs=None) -> list:
    """The cells the *dummy* robot (the paper's "Baseline") blocks at step ``t``.

    Every occupied neighbour and its own 8 neighbours (a pedestrian may step
    anywhere around it); then every neighbour of the robot that is next to a
    pedestrian two cells away.  Pedestrians farther away are ignored.  No
    random draws.
    """
    now = crowd.occupied(t)
    around = ring(cell, 1)
    out = []
    for c in around:
        if c in now:
            out.append(c)
            out += ring(c, 1)
    near = set(around)
    for c2 in ring(cell, 2):
        if c2 in now:
            out += [c for c in ring(c2, 1) if c in near]
    return out


def _obstacles_for(kind: str, p: float):
    if kind in ("bully", "cuddly"):
        p = 1.0 if kind == "cuddly" else float(p)
        return functools.partial(bully_obstacles, p=p)
    if kind == "dummy":
        return dummy_obstacles
    raise ValueError(f"unknown robot kind {kind!r}; expected 'cuddly', 'dummy' or 'bully'")


# --------------------------------------------------------------------------
# the episode loop


def _planner(crowd, static, obstacles, rs, cell, goal, t, max_expansions):
    planner = AuthorsDStar(cell, goal, max_expansions)
    planner.block_new(static)
    blocked = obstacles(crowd, cell, t, rs=rs)
    for c in blocked:
        planner.update_cell(c, -1)
    found = planner.replan()
    return planner, blocked, found


def run_episode(crowd: Crowd, static, start_step: int, start, goal, obstacles,
                rs: np.random.RandomState, max_expansions: int = 8000,
                step_cap: int | None = None) -> dict:
    """One episode of the authors' loop (their ``Robot.get_path``).

    Each step: count a collision when the robot's cell is occupied; give the
    previous step's obstacles cost 0; move the planner's start to the robot;
    block this step's obstacles; replan, or on failure start a fresh planner
    here; move to the path's second cell, or stay when there is no path.

    Parameters
    ----------
    crowd : Crowd
    static : list of (int, int)
        Static obstacle cells, blocked in this order when a planner is made.
    start_step : int
    start, goal : (int, int)
    obstacles : callable
        ``obstacles(crowd, cell, t, rs=rs) -> list of cells``.
    rs : numpy.random.RandomState
        The legacy stream the robot draws from (advanced in place).
    max_expansions : int
    step_cap : int, optional
        Stop after this many steps, the robot short of its goal.  None (the
        default) runs until the goal is reached, as the authors' loop did: on
        their 975 episodes it always is.  A guard for candidates their
        generator discarded, where the robot may wait for ever; it counts
        steps, never wall clock, so a capped run is deterministic.

    Returns
    -------
    dict
        ``steps``, ``collisions``, ``trajectory`` (the robot's cell at each
        step from ``start_step``), ``timeout`` (True when the cap stopped
        the episode) and ``no_path``: the longest run of consecutive steps
        without a path (the replan failed and so did the fresh planner, so
        the robot stayed).

    Notes
    -----
    On the 2,772 candidates of the authors' episode generator
    (:func:`generator_candidates`, their ``virtual_robot_framework.ipynb``)
    with the four robots of the paper's D* Lite rows
    (:data:`crowdnav.ladder.ROBOTS`), the longest ``no_path`` of a
    finishing episode is 3 steps (Baseline) or 1 (the others), and of any
    episode 9 (Baseline, in a run that ends in a :class:`PathCycleError`).
    The Baseline's 526 steps without a path are spread over 279 candidates,
    a few per candidate: its slow runs (each such step is two searches that
    hit the expansion cap) are not long waits, and a guard stopping a robot
    after a wide margin above 3 such steps would stop none of them.
    """
    cell, goal, t = tuple(start), tuple(goal), int(start_step)
    planner, previous, _ = _planner(crowd, static, obstacles, rs, cell, goal, t, max_expansions)
    collisions, trajectory = 0, [cell]
    end = INF if step_cap is None else t + int(step_cap)
    no_path = longest = 0
    while cell != goal and t < end:
        if cell in crowd.occupied(t):
            collisions += 1
        for c in previous:
            # Cost 0, not 1: a cell once blocked becomes free of cost (and a
            # static obstacle among them is unblocked), as in their code.
            planner.update_cell(c, 0)
        planner.update_start(cell)
        previous = obstacles(crowd, cell, t, rs=rs)
        for c in previous:
            planner.update_cell(c, -1)
        found = planner.replan()
        if not found:
            planner, previous, found = _planner(crowd, static, obstacles, rs, cell, goal, t,
                                                max_expansions)
        if found:
            cell, no_path = planner.path[1], 0
        else:
            no_path += 1
            longest = max(longest, no_path)
        t += 1
        trajectory.append(cell)
    return {"steps": t - int(start_step), "collisions": collisions, "trajectory": trajectory,
            "timeout": cell != goal, "no_path": longest}


# --------------------------------------------------------------------------
# collisions by crowdnav's rule


_SPLIT = ("at start", "SR", "SP", "MRP", "held")


def _split(crowd: Crowd, start_step: int, trajectory) -> dict:
    """The authors' collisions (robot's cell occupied at the top of a step)
    by crowdnav's types: the robot changed cell since the previous step or
    not, a pedestrian in the cell changed cell (or appeared) or not.  The
    first step's collisions, where the robot was placed on an occupied start,
    are ``at start``.  Swaps are counted as crowdnav counts them."""
    out = dict.fromkeys((*_SPLIT, "swaps"), 0)
    for k, cell in enumerate(trajectory[:-1]):
        t = start_step + k
        where = crowd.where(t)
        here = [p for p, c in where.items() if c == cell]
        if k == 0:
            out["at start"] += bool(here)
            continue
        before = crowd.where(t - 1)
        robot_moved = trajectory[k - 1] != cell
        if here:
            ped_moved = any(before.get(p) != cell for p in here)
            kind = ("MRP" if ped_moved else "SP") if robot_moved else ("SR" if ped_moved
                                                                       else "held")
            out[kind] += 1
        if robot_moved:
            out["swaps"] += sum(1 for p, c in before.items()
                                if c == cell and where.get(p) == trajectory[k - 1])
    return out


# --------------------------------------------------------------------------
# rows and runs


def _static_cells():
    return [tuple(c) for c in np.argwhere(obstacle_grid()).tolist()]


def replay_robot(kind: str, p: float = 1.0, seed: int = 0, episodes=None, data_home=None,
                 max_expansions: int = 8000, skip: int = 0, rs=None,
                 split: bool = True, progress: bool = False) -> pd.DataFrame:
    """Run one of the authors' robots over their episodes, in their protocol.

    Parameters
    ----------
    kind : {"cuddly", "dummy", "bully"}
    p : float, default 1.0
        Keep probability of a bully's next-step obstacles.
    seed : int, default 0
        ``np.random.RandomState(seed)`` drives the draws, one stream through
        the episodes in order (the authors seeded once per notebook run).
    episodes : sequence of int, optional
        Indices into :func:`episodes` (default all 975), run in this order
        on one stream.
    data_home : path-like, optional
    max_expansions : int, default 8000
        See :class:`AuthorsDStar`.
    skip : int, default 0
        Draws discarded after seeding (a stream position).
    rs : numpy.random.RandomState, optional
        Use (and advance) this stream instead of ``seed`` and ``skip``.
    split : bool, default True
        Add the SR / SP / MRP / held / "at start" split and swaps.
    progress : bool, default False

    Returns
    -------
    pandas.DataFrame
        Index ``episode``; ``steps``, ``collisions``, ``optimal_steps``, the
        split, and ``reached`` / ``timeout`` / ``end_of_recording`` so that
        :func:`crowdnav.evaluate.summarise` and ``bootstrap`` accept it.
    """
    if not (isinstance(p, (int, float, np.integer, np.floating)) and 0 <= p <= 1):
        raise ValueError(f"p is a keep probability, 0..1; got {p!r}")
    if int(max_expansions) != max_expansions or max_expansions < 1:
        raise ValueError(f"max_expansions must be a whole number, 1 or more; got "
                         f"{max_expansions!r}")
    if int(skip) != skip or skip < 0:
        raise ValueError(f"skip must be a whole number, 0 or more; got {skip!r}")
    obstacles = _obstacles_for(kind, p)
    table = globals()["episodes"](data_home)
    index = range(len(table)) if episodes is None else _episode_indices(episodes, len(table))
    if rs is None:
        rs = np.random.RandomState(seed)
        if skip:
            rs.random_sample(int(skip))
    crowd = load_crowd(data_home)
    static = _static_cells()
    rows = {}
    items = index
    if progress:
        from tqdm.auto import tqdm

        items = tqdm(index, desc=f"{kind} {p:g}", leave=False)
    for i in items:
        e = table.iloc[i]
        result = run_episode(crowd, static, int(e.start_step), (e.start_row, e.start_col),
                             (e.goal_row, e.goal_col), obstacles, rs, max_expansions)
        row = {"steps": result["steps"], "collisions": result["collisions"],
               "optimal_steps": int(e.optimal_steps)}
        if split:
            row.update(_split(crowd, int(e.start_step), result["trajectory"]))
        rows[i] = row
    out = pd.DataFrame.from_dict(rows, orient="index")
    out.index.name = "episode"
    out["reached"], out["timeout"], out["end_of_recording"] = True, False, False
    return out


def _episode_indices(episodes, n: int) -> list[int]:
    """``episodes`` as indices into the ``n`` episodes, checked: whole numbers
    ``0..n-1`` (a negative or fractional index would run another episode
    than the one it labels)."""
    if isinstance(episodes, (str, bytes)) or not hasattr(episodes, "__iter__"):
        raise ValueError(f"episodes must be a sequence of episode indices, got {episodes!r}")
    out = []
    for i in episodes:
        if isinstance(i, (bool, np.bool_)) or not isinstance(i, (int, np.integer)):
            raise ValueError(f"episodes: {i!r} is not a whole number (episode indices are "
                             f"0..{n - 1})")
        if not 0 <= i < n:
            raise ValueError(f"episodes: {int(i)} is outside 0..{n - 1}")
        out.append(int(i))
    return out


# How each row of results.npy was run: (kind, p, max_expansions, stream).  A
# stream is a list of (episodes, how the stream is positioned): "seed" is a
# fresh RandomState(0) advanced by n draws; "after" continues the stream left
# by replaying the named rows in order from a fresh seed(0).
_RUNS = {
    "cuddly": ("cuddly", 1.0, 8000, [(slice(0, 975), ("after", ()))]),
    "dummy": ("dummy", 1.0, 8000, [(slice(0, 975), ("after", ("cuddly",)))]),
    "bully 0.2": ("bully", 0.2, 8000, [(slice(0, 975), ("after", ("cuddly", "dummy")))]),
    "bully 0.4": ("bully", 0.4, 8000,
                  [(slice(0, 975), ("after", ("cuddly", "dummy", "bully 0.2")))]),
    "bully 0.8": ("bully", 0.8, 8000, [(slice(0, 975), ("seed", 0))]),
    "bully 0.9": ("bully", 0.9, 1000, [(slice(0, 372), ("seed", 126_472)),
                                       (slice(372, 975), ("seed", 48_704))]),
    "bully 0.99": ("bully", 0.99, 1000, [(slice(0, 975), ("seed", 78_440))]),
}


@functools.lru_cache(maxsize=16)
def _replayed(row: str, home: str):
    kind, p, cap, parts = _RUNS[row]
    frames, stream = [], None
    for part, (how, arg) in parts:
        if how == "seed":
            stream = np.random.RandomState(0)
            if arg:
                stream.random_sample(arg)
        elif arg:
            stream = _copy_stream(_replayed(arg[-1], home)[1])
        else:
            stream = np.random.RandomState(0)
        frames.append(replay_robot(kind, p, episodes=range(975)[part], data_home=home,
                                   max_expansions=cap, rs=stream))
    return pd.concat(frames), _copy_stream(stream)


def _copy_stream(rs: np.random.RandomState) -> np.random.RandomState:
    out = np.random.RandomState()
    out.set_state(rs.get_state())
    return out


def replay(row: str, data_home=None) -> pd.DataFrame:
    """One row of the authors' ``results.npy``, regenerated.

    The random stream is positioned as the authors' notebook runs had it:
    ``cuddly, dummy, bully 0.2, bully 0.4`` ran one after another on one
    stream seeded with ``np.random.seed(0)``; ``bully 0.8`` after a fresh
    seed.  For ``bully 0.9`` and ``bully 0.99`` the position was *recovered*
    (the published rows match on every episode at these positions and at no
    nearby one): ``bully 0.99`` = seed 0 with 78,440 draws discarded;
    ``bully 0.9`` ran in two parts, episodes 0-371 after 126,472 draws and
    372-974 after 48,704.  The first five rows were made with an expansion
    cap of 8000, the last two with 1000 (the planner's default changed
    between the authors' commits).

    Parameters
    ----------
    row : str
        One of :data:`ROWS`.
    data_home : path-like, optional

    Returns
    -------
    pandas.DataFrame
        As :func:`replay_robot`.
    """
    from crowdnav.data import get_data_home as locate

    if row not in _RUNS:
        raise ValueError(f"unknown row {row!r}; expected one of {ROWS}")
    return _replayed(row, str(locate(data_home)))[0].copy()


def delay(records) -> float:
    """The paper's delay in percent: ``sum(steps) / sum(optimal) - 1``."""
    return float((records["steps"].sum() / records["optimal_steps"].sum() - 1) * 100)


def summary(records) -> dict:
    """Delay and collision totals of a replay."""
    out = {"delay (%)": delay(records), "collisions": int(records["collisions"].sum())}
    out.update({k: int(records[k].sum()) for k in (*_SPLIT, "swaps") if k in records})
    return out


def timed_replay(row: str, data_home=None) -> tuple[pd.DataFrame, float]:
    """:func:`replay` and the seconds it took (uncached rows it depends on
    included)."""
    t0 = time.perf_counter()
    out = replay(row, data_home)
    return out, time.perf_counter() - t0
