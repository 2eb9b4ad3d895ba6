"""The authors' D* Lite, behaviour for behaviour.

The planner of the paper's D* Lite rows: the Python port in ``d_star/`` of
avgaydashenko/cuddly-robot-part-2 (commit 7feede486bb31e380a1a8568c16fcc0e94c4b938,
``d_star/d_star_lite.py`` and ``d_star/state.py``), which follows a C++ port of
Koenig & Likhachev, "D* Lite", AAAI 2002.  Written here from its behaviour, so
that :func:`crowdnav.authors.replay` regenerates their ``results.npy`` exactly:

* an unbounded grid: a cell without a stored cost is free with cost 1;
* the octile heuristic, ``(sqrt(2) - 1) * min(dr, dc) + max(dr, dc)``;
* open-list keys compared with a tolerance of 1e-6 on the first key;
* a cap on expansions per replan (8000, or 1000 in their later commits);
* a path extraction that breaks ties by the Euclidean distances to the goal
  and from the start, and that may cycle (:class:`PathCycleError`).

This is the version to read.  The authors' loop runs the same search compiled
(:class:`crowdnav.authors.dstar_compiled.CompiledAuthorsDStar`, a fifth of the
processor time or less); a test drives both through random changes and compares
every result.  crowdnav's own D* Lite (bounded, unit costs, no cap) is
:class:`crowdnav.planning.DStarLite`.
"""

from __future__ import annotations

import heapq
import math

__all__ = ["AuthorsDStar", "PathCycleError", "heuristic"]

SQRT2 = math.sqrt(2)
INF = math.inf

# Successor order of the authors' planner (row, col offsets); it decides
# which of several equally short paths is taken.
_NEIGHBOURS = ((1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1))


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


def heuristic(a, b) -> float:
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
            h = heuristic(u, self.goal)
            self.info[u] = [h, h, 1.0]

    def g(self, u) -> float:
        info = self.info.get(u)
        return info[0] if info is not None else heuristic(u, self.goal)

    def rhs(self, u) -> float:
        if u == self.goal:
            return 0.0
        info = self.info.get(u)
        return info[1] if info is not None else heuristic(u, self.goal)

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
        return _Entry(val + heuristic(u, self.start) + self.k_m, val, u)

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
                    value = (there[0] if there is not None else heuristic(s, goal)) \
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
            h = heuristic(u, goal)
            info[u] = [h, INF, -1]
            entry = _Entry(h + heuristic(u, start) + k_m, h, u)
            open_hash[u] = entry.k1 + 1193 * entry.k2
            heapq.heappush(heap, entry)

    def update_start(self, cell):
        """Move the start (the robot) to ``cell``."""
        cell = tuple(cell)
        if not self._last_is_start:
            self.k_m += heuristic(self._last, cell)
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
