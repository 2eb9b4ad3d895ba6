"""From-scratch planners on the 8-connected unit-cost grid, the references for D* Lite.

:func:`astar` is what "replanning from scratch" means in the benchmarks (same
heuristic, same tie-breaking, an expansion counter); :func:`distances_to`
is a breadth-first search giving every cell's exact number of steps to a
goal, the ground truth of the property tests and the optimal episode length.
"""

from __future__ import annotations

import heapq
import math

import numpy as np

from crowdnav import grid

__all__ = ["astar", "distances_to"]


def distances_to(passable, goal) -> np.ndarray:
    """Steps from every cell to ``goal`` over passable cells (``inf`` where unreachable).

    A breadth-first search run as a wavefront over the whole grid: the cells
    first reached at ``d`` steps are the passable, unreached king-move
    neighbours of those reached at ``d - 1``.  On a unit-cost grid that is
    exactly the queue-based search, a few array operations per distance
    instead of Python work per cell.

    Parameters
    ----------
    passable : ndarray of bool, shape (rows, cols)
    goal : (int, int)
    """
    passable = np.asarray(passable, dtype=bool)
    rows, cols = passable.shape
    dist = np.full(passable.shape, math.inf)
    goal = tuple(int(v) for v in goal)
    if not passable[goal]:
        return dist
    dist[goal] = 0
    unreached = passable.copy()
    unreached[goal] = False
    front = np.zeros((rows + 2, cols + 2), bool)  # a border so shifts need no bounds checks
    front[goal[0] + 1, goal[1] + 1] = True
    d = 0
    while True:
        grown = np.zeros((rows, cols), bool)
        for dr in (0, 1, 2):
            for dc in (0, 1, 2):
                grown |= front[dr : dr + rows, dc : dc + cols]
        grown &= unreached
        if not grown.any():
            return dist
        d += 1
        dist[grown] = d
        unreached &= ~grown
        front[1:-1, 1:-1] = grown


def astar(passable, start, goal):
    """A* from scratch with the Chebyshev heuristic.

    Returns
    -------
    cost : float
        Steps, ``math.inf`` when unreachable.
    path : list of (int, int)
        Cells from start to goal (empty when unreachable).
    expansions : int
        Cells taken off the open list.
    """
    passable = np.asarray(passable, dtype=bool)
    rows, cols = passable.shape
    start = tuple(int(v) for v in start)
    goal = tuple(int(v) for v in goal)
    if not (passable[start] and passable[goal]):
        return math.inf, [], 0

    def h(cell):
        return max(abs(cell[0] - goal[0]), abs(cell[1] - goal[1]))

    g = {start: 0}
    parent = {start: None}
    open_list = [(h(start), 0, start[0] * cols + start[1], start)]
    closed = set()
    expansions = 0
    moves = [tuple(int(v) for v in m) for m in grid.MOVES[1:]]
    while open_list:
        _, cost, _, cell = heapq.heappop(open_list)
        if cell in closed:
            continue
        closed.add(cell)
        expansions += 1
        if cell == goal:
            path = []
            while cell is not None:
                path.append(cell)
                cell = parent[cell]
            return float(cost), path[::-1], expansions
        for dr, dc in moves:
            nxt = (cell[0] + dr, cell[1] + dc)
            if not (0 <= nxt[0] < rows and 0 <= nxt[1] < cols) or not passable[nxt]:
                continue
            if cost + 1 < g.get(nxt, math.inf):
                g[nxt] = cost + 1
                parent[nxt] = cell
                entry = (cost + 1 + h(nxt), cost + 1, nxt[0] * cols + nxt[1], nxt)
                heapq.heappush(open_list, entry)
    return math.inf, [], expansions
