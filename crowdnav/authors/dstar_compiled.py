"""The authors' D* Lite compiled with numba: :class:`crowdnav.authors.dstar.AuthorsDStar`,
step for step, at a fifth of its processor time or less.

Their planner is most of the processor time of a full ``crowdnav reproduce``: the authors'
loop runs it on the 975 episodes at seven rungs and on the 2,772 candidates of their episode
generator, where the Baseline robot's searches hit the expansion cap again and again.  This
module runs the very same search: the same cell store (a cell without a stored cost is free,
with ``g = rhs =`` the octile heuristic), the same open-list order (first keys within 1e-6
compared by the second, CPython's ``heapq`` push and pop written out so that every
comparison falls as it does there), the same path extraction and tie-break.  The readable
version, and the one to read, is :mod:`crowdnav.authors.dstar`; a test drives both through
random changes and compares every search and path, and the replay of ``results.npy`` runs on
this one.

Cells are ``(row, col)`` on an unbounded grid, kept as one integer each.  The Euclidean
distances of the tie-break come from a table made with :func:`math.hypot` (a compiled hypot
may round differently), grown when a path leaves it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types
from numba.typed import Dict, List

from crowdnav.authors.dstar import INF, PathCycleError, heuristic

__all__ = ["CompiledAuthorsDStar"]

_OFFSET = 1 << 20  # cells are encoded as (row + _OFFSET) << 21 | (col + _OFFSET)
_MASK = (1 << 21) - 1
_DIAGONAL_EXTRA = math.sqrt(2) - 1
_SQRT2 = math.sqrt(2)
# The authors' successor order (crowdnav.authors.dstar._NEIGHBOURS) and each move's length.
_DR = np.array([1, 1, 0, -1, -1, -1, 0, 1], dtype=np.int64)
_DC = np.array([0, 1, 1, 1, 0, -1, -1, -1], dtype=np.int64)
_LENGTH = np.array([1.0, _SQRT2, 1.0, _SQRT2, 1.0, _SQRT2, 1.0, _SQRT2])

_CELL = types.UniTuple(types.float64, 3)  # g, rhs, cost

# Status codes of the compiled path extraction.
_FOUND, _NOT_FOUND, _CYCLE, _NO_FINITE, _OFF_TABLE = 0, 1, 2, 3, 4
_GROW = 3  # of the compiled search: its open list needs more room


def _key(cell) -> int:
    r, c = int(cell[0]), int(cell[1])
    if not (-_OFFSET <= r < _OFFSET and -_OFFSET <= c < _OFFSET):
        raise ValueError(f"cell {tuple(cell)} is too far off the grid for the planner")
    return ((r + _OFFSET) << 21) | (c + _OFFSET)


@njit(cache=True)
def _rc(key):
    return (key >> 21) - _OFFSET, (key & _MASK) - _OFFSET


_cell = _rc.py_func  # the same decoding in Python, without a dispatch per cell


@njit(cache=True)
def _h(ar, ac, br, bc):
    dr, dc = ar - br, ac - bc
    if dr < 0:
        dr = -dr
    if dc < 0:
        dc = -dc
    if dr > dc:
        return _DIAGONAL_EXTRA * dc + dr
    return _DIAGONAL_EXTRA * dr + dc


@njit(cache=True)
def _lt(a1, a2, b1, b2):
    """The authors' State order (crowdnav.authors.dstar._Entry.__lt__) of keys (a1, a2)
    and (b1, b2)."""
    if a1 + 1e-6 < b1:
        return True
    if a1 - 1e-6 > b1:
        return False
    return a2 < b2


# The open list: CPython's heapq on arrays -- ``keys`` (k1, k2) and ``cells`` by position,
# ``state[0]`` the size (``state[1]`` counts a search's expansions across a regrowth).
@njit(cache=True)
def _siftdown(heap, startpos, pos):
    keys, cells = heap[0], heap[1]
    n1, n2, nc = keys[pos, 0], keys[pos, 1], cells[pos]
    while pos > startpos:
        parentpos = (pos - 1) >> 1
        if _lt(n1, n2, keys[parentpos, 0], keys[parentpos, 1]):
            keys[pos, 0], keys[pos, 1] = keys[parentpos, 0], keys[parentpos, 1]
            cells[pos] = cells[parentpos]
            pos = parentpos
            continue
        break
    keys[pos, 0], keys[pos, 1], cells[pos] = n1, n2, nc


@njit(cache=True)
def _siftup(heap, pos):
    keys, cells = heap[0], heap[1]
    endpos = heap[2][0]
    startpos = pos
    n1, n2, nc = keys[pos, 0], keys[pos, 1], cells[pos]
    childpos = 2 * pos + 1
    while childpos < endpos:
        rightpos = childpos + 1
        if rightpos < endpos and not _lt(keys[childpos, 0], keys[childpos, 1],
                                         keys[rightpos, 0], keys[rightpos, 1]):
            childpos = rightpos
        keys[pos, 0], keys[pos, 1] = keys[childpos, 0], keys[childpos, 1]
        cells[pos] = cells[childpos]
        pos = childpos
        childpos = 2 * pos + 1
    keys[pos, 0], keys[pos, 1], cells[pos] = n1, n2, nc
    _siftdown(heap, startpos, pos)


@njit(cache=True)
def _push(heap, k1, k2, cell):
    keys, cells, state = heap
    n = state[0]
    keys[n, 0], keys[n, 1], cells[n] = k1, k2, cell
    state[0] = n + 1
    _siftdown(heap, 0, n)


@njit(cache=True)
def _pop(heap):
    keys, cells, state = heap
    n = state[0] - 1
    state[0] = n
    l1, l2, lc = keys[n, 0], keys[n, 1], cells[n]
    if n > 0:
        o1, o2, oc = keys[0, 0], keys[0, 1], cells[0]
        keys[0, 0], keys[0, 1], cells[0] = l1, l2, lc
        _siftup(heap, 0)
        return o1, o2, oc
    return l1, l2, lc


_ROOM = 16
"""Free places the open list keeps before a step that may push: at most nine pushes
each (a cell's eight neighbours and itself), and one re-insertion."""


# The cell store: a window of the grid with a wide margin held in arrays (a NaN cost: a
# cell the store does not hold; costs are 1, 0 or -1), and a dict for the cells beyond it.
_MARGIN = 96
_ROWS, _COLS = 36 + 2 * _MARGIN, 64 + 2 * _MARGIN


@njit(cache=True)
def _slot(r, c):
    r, c = r + _MARGIN, c + _MARGIN
    if 0 <= r < _ROWS and 0 <= c < _COLS:
        return r * _COLS + c
    return -1


@njit(cache=True)
def _get(store, r, c):
    """``(g, rhs, cost)`` of a cell, NaNs when the store does not hold it."""
    vals, extra = store[0], store[1]
    i = _slot(r, c)
    if i >= 0:
        return vals[i, 0], vals[i, 1], vals[i, 2]
    g, rhs, cost = extra.get(((r + _OFFSET) << 21) | (c + _OFFSET), (np.nan, np.nan, np.nan))
    return g, rhs, cost


@njit(cache=True)
def _put(store, r, c, g, rhs, cost):
    vals, extra = store[0], store[1]
    i = _slot(r, c)
    if i >= 0:
        vals[i, 0], vals[i, 1], vals[i, 2] = g, rhs, cost
    else:
        extra[((r + _OFFSET) << 21) | (c + _OFFSET)] = (g, rhs, cost)


@njit(cache=True)
def _open_get(store, r, c):
    """The open list's record of a cell (``k1 + 1193 k2``), NaN when it has none."""
    opens, extra = store[2], store[3]
    i = _slot(r, c)
    if i >= 0:
        return opens[i]
    return extra.get(((r + _OFFSET) << 21) | (c + _OFFSET), np.nan)


@njit(cache=True)
def _open_set(store, r, c, value):
    opens, extra = store[2], store[3]
    i = _slot(r, c)
    if i >= 0:
        opens[i] = value
    elif np.isnan(value):
        del extra[((r + _OFFSET) << 21) | (c + _OFFSET)]
    else:
        extra[((r + _OFFSET) << 21) | (c + _OFFSET)] = value


@njit(cache=True)
def _insert(store, heap, u, k1, k2):
    ur, uc = _rc(u)
    _open_set(store, ur, uc, k1 + 1193 * k2)
    _push(heap, k1, k2, u)


@njit(cache=True)
def _update_vertex(store, heap, u, goal, start, k_m):
    ur, uc = _rc(u)
    gr, gc = _rc(goal)
    g, rhs, cost = _get(store, ur, uc)
    here = not np.isnan(cost)
    if u != goal:
        best = INF
        if not here or cost >= 0:  # a blocked cell has no successors
            if not here:
                cost = 1.0
            for k in range(8):
                sr, sc = ur + _DR[k], uc + _DC[k]
                g_s, _, cost_s = _get(store, sr, sc)
                if not np.isnan(cost_s):
                    value = g_s + _LENGTH[k] * cost
                else:
                    value = _h(sr, sc, gr, gc) + _LENGTH[k] * cost
                if value < best:
                    best = value
        if not here:
            g = rhs = _h(ur, uc, gr, gc)
        if not ((rhs == INF and best == INF) or abs(rhs - best) < 1e-5):
            rhs = best
            _put(store, ur, uc, g, rhs, cost if here else 1.0)
            here = True
    else:
        rhs = 0.0
    if not here:
        g = _h(ur, uc, gr, gc)
    if not ((g == INF and rhs == INF) or abs(g - rhs) < 1e-5):
        val = g if g < rhs else rhs  # min(rhs, g)
        sr, sc = _rc(start)
        _insert(store, heap, u, val + _h(ur, uc, sr, sc) + k_m, val)


@njit(cache=True)
def _update_cell_entry(vals, extra, opens, extra_open, keys, cells, state, u, cost, goal, start,
                       k_m):
    _update_cell((vals, extra, opens, extra_open), (keys, cells, state), u, cost, goal, start,
                 k_m)


@njit(cache=True)
def _update_cell(store, heap, u, cost, goal, start, k_m):
    if u == start or u == goal:
        return
    ur, uc = _rc(u)
    g, rhs, old = _get(store, ur, uc)
    if np.isnan(old):
        gr, gc = _rc(goal)
        g = rhs = _h(ur, uc, gr, gc)
    _put(store, ur, uc, g, rhs, cost)
    _update_vertex(store, heap, u, goal, start, k_m)


@njit(cache=True)
def _block_new(vals, extra, opens, extra_open, keys, heap_cells, state, cells, goal, start,
               k_m):
    store = (vals, extra, opens, extra_open)
    heap = (keys, heap_cells, state)
    gr, gc = _rc(goal)
    sr, sc = _rc(start)
    for u in cells:
        if u == start or u == goal:
            continue
        ur, uc = _rc(u)
        if not np.isnan(_get(store, ur, uc)[2]):
            _update_cell(store, heap, u, -1.0, goal, start, k_m)
            continue
        h = _h(ur, uc, gr, gc)
        _put(store, ur, uc, h, INF, -1.0)
        _insert(store, heap, u, h + _h(ur, uc, sr, sc) + k_m, h)


@njit(cache=True)
def _compute(vals, extra, opens, extra_open, keys, cells, state, start, goal, k_m,
             max_expansions):
    """ComputeShortestPath: 0, 1, 2 or -1 as the authors' code returns them, or
    ``_GROW`` when the open list needs more room (call again after growing it: the
    search goes on where it stopped, ``state[1]`` keeping its expansions)."""
    store = (vals, extra, opens, extra_open)
    heap = (keys, cells, state)
    sr, sc = _rc(start)
    gr, gc = _rc(goal)
    start_h = _h(sr, sc, sr, sc)
    while True:
        if state[0] + _ROOM > len(cells):
            return _GROW
        k = state[1]
        g_start, rhs_start, cost = _get(store, sr, sc)
        if np.isnan(cost):
            g_start = rhs_start = _h(sr, sc, gr, gc)
        if start == goal:
            rhs_start = 0.0
        val = g_start if g_start < rhs_start else rhs_start
        s1, s2 = val + start_h + k_m, val  # the start's key
        inconsistent = rhs_start != g_start
        if not ((state[0] > 0 and _lt(keys[0, 0], keys[0, 1], s1, s2)) or inconsistent):
            return 0
        if k > max_expansions:
            return -1
        state[1] = k + 1
        while True:
            if state[0] == 0:
                return 1
            e1, e2, u = _pop(heap)
            er, ec = _rc(u)
            stored = _open_get(store, er, ec)
            if np.isnan(stored):
                continue
            x = e1 + 1193 * e2
            if not ((x == INF and stored == INF) or abs(x - stored) < 1e-5):
                continue
            if not _lt(e1, e2, s1, s2) and not inconsistent:
                return 2
            break
        ur, uc = _rc(u)
        _open_set(store, ur, uc, np.nan)
        g_u, rhs_stored, cost = _get(store, ur, uc)
        if np.isnan(cost):  # unknown: free, g = rhs = the heuristic
            g_u = rhs_stored = _h(ur, uc, gr, gc)
            cost = 1.0
        rhs_u = 0.0 if u == goal else rhs_stored
        val = g_u if g_u < rhs_u else rhs_u
        k1 = val + _h(ur, uc, sr, sc) + k_m
        if _lt(e1, e2, k1, val):
            _insert(store, heap, u, k1, val)
            continue
        expanded = g_u > rhs_u
        _put(store, ur, uc, rhs_u if expanded else INF, rhs_stored, cost)
        for n in range(8):
            vr, vc = ur + _DR[n], uc + _DC[n]
            if not _get(store, vr, vc)[2] < 0:  # not blocked (or unknown): a predecessor
                _update_vertex(store, heap, ((vr + _OFFSET) << 21) | (vc + _OFFSET), goal,
                               start, k_m)
        if not expanded:
            _update_vertex(store, heap, u, goal, start, k_m)


@njit(cache=True)
def _extract(vals, extra, start, goal, hypot, reach, path):
    """The authors' path extraction into ``path``; a status code and the cell it stopped at."""
    store = (vals, extra)
    sr, sc = _rc(start)
    gr, gc = _rc(goal)
    seen = Dict.empty(key_type=types.int64, value_type=types.boolean)
    cur = start
    chosen = -1
    while cur != goal:
        if cur in seen:
            return _CYCLE, cur
        seen[cur] = True
        path.append(cur)
        cr, cc = _rc(cur)
        cost = _get(store, cr, cc)[2]
        if cost < 0:  # blocked: no successors
            return _NOT_FOUND, cur
        for k in range(8):
            s_r, s_c = cr + _DR[k], cc + _DC[k]
            a_r, a_c = s_r - gr, s_c - gc
            b_r, b_c = sr - s_r, sc - s_c
            if max(abs(a_r), abs(a_c), abs(b_r), abs(b_c)) > reach:
                return _OFF_TABLE, cur
        c_min, t_min = INF, 0.0
        for k in range(8):
            s_r, s_c = cr + _DR[k], cc + _DC[k]
            tie = (hypot[s_r - gr + reach, s_c - gc + reach]
                   + hypot[sr - s_r + reach, sc - s_c + reach])
            scale = _SQRT2 if abs(cr - s_r) + abs(cc - s_c) > 1 else 1.0
            step = scale if np.isnan(cost) else scale * cost
            g, _, cost_s = _get(store, s_r, s_c)
            if np.isnan(cost_s):
                g = _h(s_r, s_c, gr, gc)
            value = step + g
            if (((value == INF and c_min == INF) or abs(value - c_min) < 1e-5)
                    and t_min > tie) or value < c_min:
                t_min, c_min, chosen = tie, value, ((s_r + _OFFSET) << 21) | (s_c + _OFFSET)
        if chosen < 0:
            return _NO_FINITE, cur
        cur = chosen
    path.append(goal)
    return _FOUND, goal


@njit(cache=True)
def _cell_values(vals, extra, r, c):
    return _get((vals, extra), r, c)


@njit(cache=True)
def _set_values(vals, extra, r, c, g, rhs, cost):
    _put((vals, extra), r, c, g, rhs, cost)


_HYPOT = {"reach": -1, "table": None}


def _hypot_table(reach: int) -> np.ndarray:
    """``math.hypot(dr, dc)`` for ``|dr|, |dc| <= reach`` (CPython's rounding)."""
    if _HYPOT["reach"] < reach:
        span = range(-reach, reach + 1)
        _HYPOT["table"] = np.array([[math.hypot(dr, dc) for dc in span] for dr in span])
        _HYPOT["reach"] = reach
    return _HYPOT["table"]


class CompiledAuthorsDStar:
    """:class:`crowdnav.authors.dstar.AuthorsDStar` compiled: the same constructor,
    :meth:`update_cell`, :meth:`block_new`, :meth:`update_start`, :meth:`replan`,
    :meth:`compute_shortest_path`, :attr:`path`, :meth:`g` and :meth:`rhs`, with
    the same results."""

    def __init__(self, start, goal, max_expansions: int = 8000):
        self.start, self.goal = tuple(start), tuple(goal)
        self.max_expansions = int(max_expansions)
        self._start, self._goal = _key(self.start), _key(self.goal)
        # The cell store and the open list's records, each a window and a dict beyond it.
        self._store = (np.full((_ROWS * _COLS, 3), np.nan),
                       Dict.empty(key_type=types.int64, value_type=_CELL),
                       np.full(_ROWS * _COLS, np.nan),
                       Dict.empty(key_type=types.int64, value_type=types.float64))
        self._heap = (np.empty((1024, 2)), np.empty(1024, np.int64), np.zeros(2, np.int64))
        self.k_m = 0.0
        self.path = []
        for cell in (self.goal, self.start):
            if np.isnan(self._values(cell)[2]):
                h = heuristic(cell, self.goal)
                _set_values(*self._store[:2], int(cell[0]), int(cell[1]), h, h, 1.0)
        self._last, self._last_is_start = self.start, True

    def _values(self, u):
        _key(u)  # in range
        return _cell_values(*self._store[:2], int(u[0]), int(u[1]))

    def g(self, u) -> float:
        g, _, cost = self._values(u)
        return heuristic(u, self.goal) if np.isnan(cost) else g

    def rhs(self, u) -> float:
        if tuple(u) == self.goal:
            return 0.0
        _, rhs, cost = self._values(u)
        return heuristic(u, self.goal) if np.isnan(cost) else rhs

    def update_cell(self, cell, cost: float):
        """Set a cell's cost (negative = blocked); start and goal are ignored."""
        self._room(_ROOM)
        _update_cell_entry(*self._store, *self._heap, _key(cell), float(cost), self._goal,
                           self._start, self.k_m)

    def block_new(self, cells):
        """Block cells (the static grid on a fresh planner), in order."""
        keys = np.array([_key(c) for c in cells], dtype=np.int64)
        self._room(len(keys) + _ROOM)
        _block_new(*self._store, *self._heap, keys, self._goal, self._start, self.k_m)

    def update_start(self, cell):
        """Move the start (the robot) to ``cell``."""
        cell = tuple(cell)
        if not self._last_is_start:
            self.k_m += heuristic(self._last, cell)
        self.start = self._last = cell
        self._start = _key(cell)
        self._last_is_start = True

    def compute_shortest_path(self) -> int:
        """As :meth:`crowdnav.authors.dstar.AuthorsDStar.compute_shortest_path`."""
        if self._heap[2][0] == 0:
            return 1
        self._last_is_start = False
        self._heap[2][1] = 0  # expansions of this search
        while True:
            code = _compute(*self._store, *self._heap, self._start, self._goal, self.k_m,
                            self.max_expansions)
            if code != _GROW:
                return code
            self._room(len(self._heap[1]))  # twice the room, and the search goes on

    def _room(self, more: int) -> None:
        """At least ``more`` free places in the open list (its arrays regrown)."""
        keys, cells, state = self._heap
        if state[0] + more > len(cells):
            size = max(2 * len(cells), int(state[0]) + more)
            grown = (np.empty((size, 2)), np.empty(size, np.int64), state)
            grown[0][:state[0]], grown[1][:state[0]] = keys[:state[0]], cells[:state[0]]
            self._heap = grown

    def replan(self) -> bool:
        """As :meth:`crowdnav.authors.dstar.AuthorsDStar.replan`."""
        self.path = []
        if self.compute_shortest_path() < 0:
            return False
        if self.g(self.start) == INF:
            return False
        reach = max(64, _HYPOT["reach"])
        while True:
            path = List.empty_list(types.int64)
            status, at = _extract(*self._store[:2], self._start, self._goal,
                                  _hypot_table(reach), reach, path)
            if status != _OFF_TABLE:
                break
            reach *= 2  # the path left the table: a larger one, and the same extraction again
        self.path = [_cell(k) for k in path]
        if status == _CYCLE:
            raise PathCycleError(f"path extraction from {self.start} to {self.goal} cycles at "
                                 f"{_cell(at)}")
        if status == _NO_FINITE:
            raise PathCycleError(f"no successor of {_cell(at)} has a finite cost")
        return status == _FOUND
