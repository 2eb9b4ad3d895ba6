"""The D* Lite walk-through of notebook 04 shows crowdnav's own planner's
state (DStarLite.state), and that state obeys D* Lite's definitions."""

import numpy as np

from crowdnav.planning import DStarLite, astar
from crowdnav.planning.walkthrough import queue_table, walkthrough


def _lookahead(g, walkable, blocked, cell, goal):
    """rhs by its definition: 0 at the goal, else 1 + the least g of the open neighbours."""
    if cell == goal:
        return 0.0
    if not walkable[cell] or cell in blocked:
        return np.inf
    rows, cols = walkable.shape
    best = np.inf
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            r, c = cell[0] + dr, cell[1] + dc
            if (dr or dc) and 0 <= r < rows and 0 <= c < cols and walkable[r, c] \
                    and (r, c) not in blocked:
                best = min(best, 1 + g[r, c])
    return best


def test_every_cell_outside_the_queue_is_consistent_and_rhs_is_its_lookahead():
    w = walkthrough(start=(6, 1), goal=(1, 6), block=(0, 4))
    for moment, blocked in (("planned", set()), ("repaired", {w["block"]})):
        state = w["states"][moment]
        for cell in zip(*np.nonzero(w["walkable"])):
            cell = tuple(int(v) for v in cell)
            expected = _lookahead(state["g"], w["walkable"], blocked, cell, (1, 6))
            assert state["rhs"][cell] == expected, (moment, cell)
            if cell not in state["queue"]:
                assert state["g"][cell] == state["rhs"][cell], (moment, cell)


def test_blocking_puts_the_affected_cells_in_the_queue_and_the_repair_is_optimal():
    w = walkthrough(start=(6, 1), goal=(1, 6), block=(0, 4))
    before, after = w["states"]["planned"]["queue"], w["states"]["blocked"]["queue"]
    assert set(after) - set(before), "blocking a cell of the path queues no cell"
    assert (0, 4) in w["repaired"]
    free = w["walkable"].copy()
    free[0, 4] = False
    assert w["costs"]["repaired"] == astar(free, (6, 1), (1, 6))[0]
    assert w["expansions"]["repair"] < w["expansions"]["first search"]
    table = queue_table(w["states"]["blocked"])
    assert list(table.columns) == ["cell", "g", "rhs", "k1", "k2"]
    assert (table[["k1", "k2"]].apply(tuple, axis=1).tolist()
            == sorted(table[["k1", "k2"]].apply(tuple, axis=1).tolist()))


def test_state_is_a_copy_that_leaves_the_planner_alone():
    planner = DStarLite(np.ones((4, 4), bool), (0, 0), (3, 3))
    planner.compute()
    state = planner.state()
    queued = dict(state["queue"])
    state["g"][:] = 0
    state["queue"].clear()
    assert planner.cost() == 3.0
    assert planner.state()["rhs"][0, 0] == 3.0 and planner.state()["g"][3, 3] == 0.0
    assert planner.state()["queue"] == queued
