"""D* Lite step by step on a small grid, for reading (notebook 04).

Runs crowdnav's own :class:`crowdnav.planning.DStarLite` (no second copy of
the algorithm) on an 8x8 grid with a wall, blocks one cell of its path, and
keeps a copy of the search (:meth:`DStarLite.state`) at three moments: after
the first search, right after the cell is blocked (the cells it made
inconsistent wait in the queue with their keys), and after the repair.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from crowdnav.planning.dstar_lite import DStarLite

__all__ = ["WALL", "queue_table", "walkthrough"]

SHAPE = (8, 8)
WALL = tuple((r, 4) for r in range(1, 6))
"""A wall across the middle of the small grid, so the path has a corner."""


def walkthrough(start=(6, 1), goal=(1, 6), block=None, shape=SHAPE, wall=WALL) -> dict:
    """Plan, block one cell, repair; return what the reader needs to see.

    Parameters
    ----------
    start, goal : (int, int)
        Robot and goal cells.
    block : (int, int), optional
        The cell that becomes blocked; default the middle cell of the first
        path (never its start or goal).
    shape : (int, int)
    wall : iterable of (int, int)
        Cells off the walkable mask.

    Returns
    -------
    dict
        ``walkable``; ``block``; ``states``: ``{"planned", "blocked",
        "repaired"}`` -> :meth:`DStarLite.state`; ``paths``: ``{"planned",
        "repaired"}`` -> list of cells; ``costs``: the same two path costs;
        ``expansions``: ``{"first search", "repair"}``; ``repaired``: the
        cells whose ``g`` changed in the repair, sorted.
    """
    walkable = np.ones(shape, bool)
    for cell in wall:
        walkable[cell] = False
    planner = DStarLite(walkable, start, goal)
    planner.compute()
    states = {"planned": planner.state()}
    paths = {"planned": planner.path()}
    costs = {"planned": planner.cost()}
    first = planner.expansions
    if block is None:
        inner = paths["planned"][1:-1]
        if not inner:
            raise ValueError(f"the path from {start} to {goal} has no inner cell to block")
        block = inner[len(inner) // 2]
    block = tuple(int(v) for v in block)
    if block in (tuple(start), tuple(goal)) or not walkable[block]:
        raise ValueError(f"block {block} must be a walkable cell other than start and goal")
    planner.set_blocked([block], True)
    states["blocked"] = planner.state()
    planner.compute()
    states["repaired"] = planner.state()
    paths["repaired"] = planner.path()
    costs["repaired"] = planner.cost()
    before, after = states["planned"]["g"], states["repaired"]["g"]
    changed = ~((before == after) | (np.isinf(before) & np.isinf(after)))
    return {"walkable": walkable, "block": block, "states": states, "paths": paths,
            "costs": costs,
            "expansions": {"first search": first, "repair": planner.expansions - first},
            "repaired": [tuple(int(v) for v in c) for c in np.argwhere(changed)]}


def queue_table(state: dict) -> pd.DataFrame:
    """The queue of a :meth:`DStarLite.state`, smallest key first: cell, g,
    rhs and the key ``(k1, k2)``."""
    rows = [{"cell": cell, "g": state["g"][cell], "rhs": state["rhs"][cell], "k1": key[0],
             "k2": key[1]} for cell, key in state["queue"].items()]
    table = pd.DataFrame(rows, columns=["cell", "g", "rhs", "k1", "k2"])
    return table.sort_values(["k1", "k2"], kind="stable").reset_index(drop=True)
