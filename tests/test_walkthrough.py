"""The D* Lite walk-through of notebook 04 shows crowdnav's own planner's
state (DStarLite.state), that state obeys D* Lite's definitions, the change
it shows matters (the path gets longer, ``k_m`` grows), and the sentences the
notebook prints say what the values say."""

import re

import numpy as np

from crowdnav.planning import DStarLite, astar
from crowdnav.planning.walkthrough import (
    PSEUDOCODE,
    Scenario,
    pop_table,
    pseudocode_table,
    queue_table,
    story,
    walkthrough,
)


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
    w = walkthrough()
    for moment, blocked in (("planned", set()), ("repaired", set(w["block"]))):
        state = w["states"][moment]
        for cell in zip(*np.nonzero(w["walkable"])):
            cell = tuple(int(v) for v in cell)
            expected = _lookahead(state["g"], w["walkable"], blocked, cell, w["goal"])
            assert state["rhs"][cell] == expected, (moment, cell)
            if cell not in state["queue"]:
                assert state["g"][cell] == state["rhs"][cell], (moment, cell)


def test_the_change_matters_the_path_gets_longer_and_k_m_grows():
    w = walkthrough()
    assert w["km"]["planned"] == 0 and w["km"]["changed"] == w["km"]["repaired"] > 0
    # k_m grew by the heuristic (Chebyshev) distance the robot moved
    (r0, c0), (r1, c1) = w["start"], w["robot"]
    assert w["km"]["changed"] == max(abs(r0 - r1), abs(c0 - c1))
    assert w["costs"]["repaired"] > w["costs"]["before the change"]
    free = w["walkable"].copy()
    for cell in w["block"]:
        free[cell] = False
    assert w["costs"]["repaired"] == astar(free, w["robot"], w["goal"])[0]
    assert w["costs"]["before the change"] == astar(w["walkable"], w["robot"], w["goal"])[0]
    path = w["paths"]["repaired"]
    assert path[0] == w["robot"] and path[-1] == w["goal"] and len(path) - 1 == w["costs"][
        "repaired"]
    assert not set(path) & set(w["block"])
    assert 0 < w["expansions"]["repair"]


def test_stepping_one_pop_at_a_time_does_what_one_call_does():
    w = walkthrough()
    s = Scenario()
    planner = DStarLite(s.walkable(), s.start, s.goal)
    planner.compute()
    planner.move_start(w["robot"])
    planner.set_blocked(s.block, True)
    planner.compute()
    once = planner.state()
    stepped = w["states"]["repaired"]
    assert np.array_equal(once["g"], stepped["g"]) and np.array_equal(once["rhs"], stepped["rhs"])
    assert once["queue"] == stepped["queue"]
    assert len(w["pops"]) == w["expansions"]["repair"]


def test_each_pop_makes_its_cell_consistent_or_raises_it_and_keys_come_in_order():
    w = walkthrough()
    keys = [p["key"] for p in w["pops"]]
    assert keys == sorted(keys), "pops out of key order"
    for p in w["pops"]:
        if p["kind"].startswith("over"):
            assert p["g before"] > p["rhs"] and p["g after"] == p["rhs"]
        else:
            assert p["g before"] < p["rhs"] and np.isinf(p["g after"])
    table = pop_table(w["pops"])
    assert len(table) == len(w["pops"]) and table.index[0] == 1
    assert any(p["re-keyed"] for p in w["pops"]), "no key was recomputed with the new k_m"


def test_the_optimised_stop_and_lazy_repair_are_what_the_text_says():
    w = walkthrough()
    stop, final = w["stop"], w["states"]["repaired"]
    assert not stop["keys below the start's"] and not stop["start underconsistent"]
    # the start is overconsistent and still queued: the optimised test, not the basic one
    assert np.isinf(stop["g(start)"]) and stop["rhs(start)"] == w["costs"]["repaired"]
    assert w["robot"] in final["queue"]
    assert w["lazy"] and all(np.isinf(final["g"][c]) and np.isfinite(final["rhs"][c])
                             for c in w["lazy"])



def test_the_sentences_carry_the_computed_values():
    w = walkthrough()
    text = story(w)
    change = text["change"]
    assert f"expands {w['expansions']['first search']} cells" in change
    assert f"from {w['km']['planned']:g} to {w['km']['changed']:g}" in change
    assert (f"grows from {w['costs']['before the change']:g} to {w['costs']['repaired']:g}"
            in change)
    assert f"repair expands {w['expansions']['repair']} cells" in change
    assert f"g = ∞, rhs = {w['costs']['repaired']:g}" in text["stop"]
    assert text["lazy"].startswith(f"{len(w['lazy'])} cells")


def test_closing_one_cell_of_the_gap_changes_nothing_on_the_path():
    w = walkthrough(block=[(5, 3)])
    assert w["costs"]["repaired"] == w["costs"]["before the change"]
    assert w["expansions"]["repair"] < walkthrough()["expansions"]["repair"]


def test_the_pseudocode_names_every_procedure_of_the_paper_and_real_code():
    import crowdnav.planning.dstar_lite as module
    names = {row[0] for row in PSEUDOCODE if row[0]}
    assert names == {"CalculateKey(s)", "Initialize()", "UpdateVertex(u)",
                     "ComputeShortestPath()", "Main()"}
    for _, _, where in PSEUDOCODE:
        for name in re.findall(r"DStarLite\.(\w+)", where):
            assert hasattr(module.DStarLite, name), name
    assert "rhs(s_start) > g(s_start)" in pseudocode_table().iloc[3, 1]


def test_queue_table_is_sorted_by_key():
    w = walkthrough()
    table = queue_table(w["states"]["changed"])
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
