"""D* Lite on the 8-connected grid (Koenig & Likhachev, AAAI 2002; paper, section IV-A-4).

This is the optimised version of the algorithm (Fig. 4 of Koenig &
Likhachev): it searches backwards from the goal, keeps for every cell its
cost-to-goal estimate ``g`` and one-step lookahead ``rhs``, and after the
robot moves or cells become blocked or free it repairs only the part of the
search that changed, with the key modifier ``km`` keeping the queue valid
as the start moves.

Every move, straight or diagonal, costs one step: the delay metric counts
steps.  The heuristic is the Chebyshev distance, which is the exact cost on
an empty 8-connected grid and therefore consistent.  Ties are broken
deterministically: the queue orders equal keys by cell index, and
:meth:`DStarLite.path` takes the first best neighbour in
:data:`crowdnav.grid.MOVES` order.

Example
-------
>>> import numpy as np
>>> from crowdnav.planning import DStarLite
>>> free = np.ones((36, 64), bool)
>>> planner = DStarLite(free, start=(0, 0), goal=(0, 5))
>>> planner.compute(); planner.cost()
5.0
>>> planner.set_blocked([(0, 1), (1, 1)], True); planner.compute(); planner.cost()
6.0
"""

from __future__ import annotations

import functools
import heapq
import math

import numpy as np

from crowdnav import grid

__all__ = ["DStarLite"]

INF = math.inf


class DStarLite:
    """Incremental shortest paths from a moving start to a fixed goal.

    Parameters
    ----------
    walkable : ndarray of bool, shape (rows, cols)
        Static free space; non-walkable cells are never entered.
    start, goal : (int, int)
        ``(row, col)`` cells, both walkable.

    Attributes
    ----------
    expansions : int
        Vertices expanded (popped and made consistent or underconsistent)
        since construction; compare runs by differences.
    last_expanded : (int, int) or None
        The cell expanded last by :meth:`compute`.
    """

    def __init__(self, walkable, start, goal):
        walkable = np.asarray(walkable, dtype=bool)
        if walkable.ndim != 2:
            raise ValueError(f"walkable must be a 2-D boolean mask, got shape {walkable.shape}")
        self.shape = walkable.shape
        self._cols = walkable.shape[1]
        # Plain lists: the search reads them cell by cell, where a list index
        # is several times cheaper than a numpy scalar.
        self._walkable = walkable.ravel().tolist()
        self._blocked = [False] * walkable.size
        self._open = list(self._walkable)  # walkable and not blocked
        self._start = self._index(start, "start")
        self._goal = self._index(goal, "goal")
        self._last = self._start
        self._neighbours = _neighbour_table(self.shape)
        self._rc = _coordinates(self.shape)
        n = walkable.size
        self._g = [INF] * n
        self._rhs = [INF] * n
        self._queue: list = []
        self._key: dict[int, tuple[float, float]] = {}  # cells in the queue, with their key
        self._km = 0.0
        # The last descent (see _descent) and the search it was read from: any
        # change of g, rhs or the open cells starts a new search generation.
        self._generation = 0
        self._last_descent: tuple[int, list[int]] = (-1, [])
        self.expansions = 0
        self.last_expanded: tuple[int, int] | None = None
        self._rhs[self._goal] = 0.0
        self._push(self._goal, (self._h(self._start, self._goal), 0.0))

    # ------------------------------------------------------------------ cells
    def _index(self, cell, what: str) -> int:
        r, c = (int(v) for v in cell)
        if not (0 <= r < self.shape[0] and 0 <= c < self._cols):
            raise ValueError(f"{what} {tuple(cell)} is off the {self.shape} grid")
        i = r * self._cols + c
        if not self._walkable[i]:
            raise ValueError(f"{what} {tuple(cell)} is not walkable")
        return i

    def _cell(self, i: int) -> tuple[int, int]:
        return divmod(i, self._cols)

    def _h(self, a: int, b: int) -> float:
        ra, ca = self._rc[a]
        rb, cb = self._rc[b]
        return float(max(abs(ra - rb), abs(ca - cb)))

    def _passable(self, i: int) -> bool:
        return self._open[i]

    def _cost(self, u: int, v: int) -> float:
        return 1.0 if self._open[u] and self._open[v] else INF

    # ------------------------------------------------------------------ queue
    def _calculate_key(self, s: int) -> tuple[float, float]:
        g, rhs = self._g[s], self._rhs[s]
        m = g if g < rhs else rhs
        ra, ca = self._rc[self._start]
        rb, cb = self._rc[s]
        dr, dc = abs(ra - rb), abs(ca - cb)
        return (m + float(dr if dr > dc else dc) + self._km, m)  # _h, inlined: the hot path

    def _push(self, s: int, key) -> None:
        self._key[s] = key
        heapq.heappush(self._queue, (key[0], key[1], s))

    def _top(self):
        """The queue's best live entry, dropping stale ones; None when empty."""
        q = self._queue
        while q:
            k1, k2, s = q[0]
            if self._key.get(s) == (k1, k2):
                return (k1, k2), s
            heapq.heappop(q)
        return None

    def _update_vertex(self, u: int) -> None:
        consistent = self._g[u] == self._rhs[u]
        if not consistent:
            self._push(u, self._calculate_key(u))
        elif u in self._key:
            del self._key[u]

    def _best_rhs(self, u: int) -> float:
        if not self._open[u]:
            return INF
        best = INF
        g = self._g
        for s in self._neighbours[u]:
            if self._open[s] and g[s] + 1.0 < best:
                best = g[s] + 1.0
        return best

    # ------------------------------------------------------------------ API
    def compute(self, max_expansions: int | None = None) -> None:
        """ComputeShortestPath (Koenig & Likhachev, Fig. 4): repair the search
        until no queued key is below the start's and the start is not
        underconsistent (``rhs(start) <= g(start)``, the optimised stopping test).

        Parameters
        ----------
        max_expansions : int, optional
            Stop after this many expansions, to be resumed by the next call
            (the walk-through steps through a search one pop at a time; the
            search state lives in the planner, so stopping and resuming does
            the same pops as one call).  The last expanded cell is kept in
            :attr:`last_expanded`.

        The queue handling, the key and the vertex update are written out
        in the loop (local names, no method calls): this loop is most of an
        evaluation's time, and the inlined form does the very same steps in
        the same order as the methods it replaces (same expansions, same
        paths; the tests compare them).
        """
        g, rhs, nbrs, passable = self._g, self._rhs, self._neighbours, self._open
        queue, keys, rc = self._queue, self._key, self._rc
        push, pop = heapq.heappush, heapq.heappop
        start, goal, km = self._start, self._goal, self._km
        r0, c0 = rc[start]
        expansions = 0
        limit = INF if max_expansions is None else max_expansions
        last = -1
        while expansions < limit:
            # The best live entry; stale ones (superseded keys) are dropped.
            while queue:
                k1, k2, u = queue[0]
                if keys.get(u) == (k1, k2):
                    break
                pop(queue)
            else:
                break
            m = g[start] if g[start] < rhs[start] else rhs[start]
            start_key = (m + 0.0 + km, m)  # the start's own heuristic is 0
            if not ((k1, k2) < start_key or rhs[start] > g[start]):
                break
            gu, ru = g[u], rhs[u]
            m = gu if gu < ru else ru
            r, c = rc[u]
            dr, dc = abs(r0 - r), abs(c0 - c)
            k_new = (m + float(dr if dr > dc else dc) + km, m)
            if (k1, k2) < k_new:
                keys[u] = k_new
                push(queue, (k_new[0], k_new[1], u))
                continue
            pop(queue)
            del keys[u]
            expansions += 1
            last = u
            if gu > ru:
                g[u] = gu = ru
                if not passable[u]:
                    continue
                through = gu + 1.0
                for s in nbrs[u]:
                    if s != goal and passable[s] and through < rhs[s]:
                        rhs[s] = through
                        gs = g[s]
                        if gs != through:  # inconsistent: (re)queue with its key
                            m = gs if gs < through else through
                            r, c = rc[s]
                            dr, dc = abs(r0 - r), abs(c0 - c)
                            key = (m + float(dr if dr > dc else dc) + km, m)
                            keys[s] = key
                            push(queue, (key[0], key[1], s))
                        elif s in keys:
                            del keys[s]
            else:
                g[u] = INF
                via = gu + 1.0 if passable[u] else INF
                for s in nbrs[u]:
                    if s != goal and rhs[s] == (via if passable[s] else INF):
                        rhs[s] = self._best_rhs(s)
                    self._update_vertex(s)
                self._update_vertex(u)
        self.expansions += expansions
        if expansions:
            self._generation += 1
            self.last_expanded = self._cell(last)

    def set_blocked(self, cells, blocked: bool) -> None:
        """Mark cells blocked (or free again); edges into and out of them change."""
        for cell in cells:
            r, c = (int(v) for v in cell)
            if not (0 <= r < self.shape[0] and 0 <= c < self._cols):
                raise ValueError(f"cell {tuple(cell)} is off the {self.shape} grid")
            v = r * self._cols + c
            if self._blocked[v] == bool(blocked) or not self._walkable[v]:
                continue
            self._blocked[v] = bool(blocked)
            self._open[v] = not blocked
            self._edges_changed(v, freed=not blocked)

    def set_blocked_flat(self, cells, blocked: bool) -> None:
        """:meth:`set_blocked` for flat cell numbers ``row * cols + col``, in bounds
        (the policies' per-step updates, without converting cells back and forth)."""
        state, walkable, passable = self._blocked, self._walkable, self._open
        blocked = bool(blocked)
        for v in cells:
            if state[v] == blocked or not walkable[v]:
                continue
            state[v] = blocked
            passable[v] = not blocked
            self._edges_changed(v, freed=not blocked)

    def _edges_changed(self, v: int, freed: bool) -> None:
        self._generation += 1
        g, rhs = self._g, self._rhs
        affected = (*self._neighbours[v], v)
        if freed:
            # Costs only fell: a lookahead can only improve (the optimised update).
            for u in affected:
                if u == self._goal or not self._open[u]:
                    continue
                better = self._best_rhs(u) if u == v else g[v] + 1.0
                if better < rhs[u]:
                    rhs[u] = better
                    self._update_vertex(u)
        else:
            # Costs rose to infinity: recompute the lookahead of every cell
            # whose best successor may have used an edge that is now gone.
            for u in affected:
                if u != self._goal and (u == v or rhs[u] == g[v] + 1.0):
                    rhs[u] = self._best_rhs(u)
                self._update_vertex(u)

    def move_start(self, cell) -> None:
        """The robot moved to ``cell``: shift the heuristic by ``km`` (Koenig & Likhachev)."""
        new = self._index(cell, "start")
        self._km += self._h(self._last, new)
        self._last = new
        self._start = new

    def state(self) -> dict:
        """A read-only copy of the search, for teaching and tests.

        Returns
        -------
        dict
            ``g`` and ``rhs``: float arrays of the grid's shape (``inf`` where
            unknown); ``queue``: ``{(row, col): key}`` for the cells in the
            priority queue (the inconsistent ones, ``g != rhs``), with their
            keys ``(k1, k2)`` as last pushed; ``km``: the key modifier.
        """
        return {"g": np.array(self._g, dtype=float).reshape(self.shape),
                "rhs": np.array(self._rhs, dtype=float).reshape(self.shape),
                "queue": {self._cell(s): key for s, key in sorted(self._key.items())},
                "km": self._km}

    def cost(self) -> float:
        """Steps of the shortest path from the start (``math.inf`` when unreachable);
        valid after :meth:`compute`.

        It is ``rhs(start)``: the optimised algorithm stops as soon as the
        start is no longer underconsistent, and may leave ``g(start)`` above
        its one-step lookahead (Koenig & Likhachev use ``rhs`` the same way).
        """
        return self._rhs[self._start] if self._open[self._start] else INF

    def path(self) -> list[tuple[int, int]]:
        """Cells from the start to the goal (empty when unreachable); after :meth:`compute`."""
        return [self._cell(s) for s in list(self._descent())]

    def _descent(self) -> list[int]:
        """:meth:`path` as flat cell numbers.

        The descent from a cell depends on nothing but that cell, ``g`` and
        the open cells, so while the search is unchanged the path from a
        cell of the last one is the rest of it: a robot that walks its path
        through a step where nothing changed reads it again instead of
        walking down the grid anew.
        """
        if self.cost() == INF:
            return []
        start = self._start
        generation, last = self._last_descent
        if generation == self._generation and last:
            if last[0] == start:
                return last
            if len(last) > 1 and last[1] == start:
                out = last[1:]
                self._last_descent = (generation, out)
                return out
        s, out = start, [start]
        g, passable, nbrs, goal = self._g, self._open, self._neighbours, self._goal
        for _ in range(len(self._walkable)):
            if s == goal:
                self._last_descent = (self._generation, out)
                return out
            best, nxt = INF, -1
            for t in nbrs[s]:
                if passable[t] and g[t] + 1.0 < best:
                    best, nxt = g[t] + 1.0, t
            if nxt < 0:
                return []
            s = nxt
            out.append(s)
        raise RuntimeError("D* Lite path did not reach the goal; the search is inconsistent")

    def next_cell(self):
        """The first move of :meth:`path`, or None when there is no path."""
        p = self._descent()
        return self._cell(p[1] if len(p) > 1 else p[0]) if p else None


@functools.lru_cache(maxsize=8)
def _coordinates(shape) -> tuple[tuple[int, int], ...]:
    return tuple(divmod(i, shape[1]) for i in range(shape[0] * shape[1]))


@functools.lru_cache(maxsize=8)
def _neighbour_table(shape) -> tuple[tuple[int, ...], ...]:
    # Built once per grid shape: an episode's planner is constructed in
    # microseconds instead of rebuilding 2,304 neighbour lists (that was two
    # thirds of an evaluation).  Tuples, so the shared table cannot be mutated;
    # each in MOVES order, off-grid moves left out.
    rows, cols = shape
    r, c = np.divmod(np.arange(rows * cols), cols)
    rr = r[:, None] + grid.MOVES[None, 1:, 0]
    cc = c[:, None] + grid.MOVES[None, 1:, 1]
    inside = (rr >= 0) & (rr < rows) & (cc >= 0) & (cc < cols)
    flat = (rr * cols + cc).tolist()
    return tuple(tuple(v for v, ok in zip(cells, keep) if ok)
                 for cells, keep in zip(flat, inside.tolist()))
