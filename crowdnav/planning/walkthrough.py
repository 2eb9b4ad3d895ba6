"""D* Lite step by step on a small grid, for reading (notebook 04).

Runs crowdnav's own :class:`crowdnav.planning.DStarLite` (no second copy of
the algorithm) through the main loop of Koenig & Likhachev (AAAI 2002,
Fig. 4): a first search; the robot takes a step, so that ``k_m`` grows by
the heuristic distance it moved; the gap it was heading for is closed, so
that its path gets longer; the repair, one expansion at a time
(:meth:`DStarLite.compute` with ``max_expansions=1``).  The repair is kept as
a table, one row per pop, with ``g`` and ``rhs`` before and after, so that
every sentence the notebook says about it can be checked against the values.

:data:`PSEUDOCODE` is the optimised D* Lite of Koenig & Likhachev's Fig. 4,
in their procedure names, each line beside the lines of
``crowdnav/planning/dstar_lite.py`` that do it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from crowdnav.planning.dstar_lite import DStarLite

__all__ = ["PSEUDOCODE", "Scenario", "pop_table", "pseudocode_table", "queue_table", "story",
           "walkthrough"]

INF = float("inf")


@dataclass(frozen=True)
class Scenario:
    """The small grid of the walk-through: a wall with a gap below it.

    The first path runs below the wall through the gap ``block``; after the
    robot's ``moves`` steps along it, the gap closes (a pedestrian stands in
    it) and the only way left is over the wall, one step longer.
    """

    shape: tuple[int, int] = (6, 7)
    wall: tuple[tuple[int, int], ...] = ((1, 3), (2, 3), (3, 3))
    start: tuple[int, int] = (4, 0)
    goal: tuple[int, int] = (1, 6)
    moves: int = 1
    block: tuple[tuple[int, int], ...] = ((4, 3), (5, 3))

    def walkable(self) -> np.ndarray:
        mask = np.ones(self.shape, bool)
        for cell in self.wall:
            mask[cell] = False
        return mask


def _key(state: dict, cell, start) -> tuple[float, float]:
    """CalculateKey of Koenig & Likhachev: ``(min(g, rhs) + h(start, s) + k_m, min(g, rhs))``
    with the Chebyshev distance as ``h``."""
    m = min(state["g"][cell], state["rhs"][cell])
    h = max(abs(cell[0] - start[0]), abs(cell[1] - start[1]))
    return (m + h + state["km"], m)


def _stop_test(state: dict, start) -> dict:
    """The optimised stopping test at ``state``: the smallest queued key against the
    start's, and whether the start is underconsistent (``rhs > g``)."""
    top = min(state["queue"].values()) if state["queue"] else None
    start_key = _key(state, start, start)
    return {"top key": top, "start key": start_key, "g(start)": state["g"][start],
            "rhs(start)": state["rhs"][start],
            "keys below the start's": top is not None and top < start_key,
            "start underconsistent": state["rhs"][start] > state["g"][start]}


def _cells(mask) -> list[tuple[int, int]]:
    return [tuple(int(v) for v in c) for c in np.argwhere(mask)]


def walkthrough(scenario: Scenario | None = None, block=None) -> dict:
    """Plan, move, close the gap, repair pop by pop; return what the reader needs.

    Parameters
    ----------
    scenario : Scenario, optional
        The grid and the change (default :class:`Scenario`).
    block : iterable of (int, int), optional
        Cells to close instead of ``scenario.block`` (exercise 04.3).

    Returns
    -------
    dict
        ``walkable``, ``start`` (where the robot began), ``robot`` (where it
        stands when the gap closes), ``goal``, ``block``; ``states``:
        ``{"planned", "changed", "repaired"}`` -> :meth:`DStarLite.state`
        (after the first search; after the move and the change, before the
        repair; after it); ``paths`` and ``costs`` for ``"planned"`` (from
        the start), ``"before the change"`` (the rest of the first path, from
        the robot) and ``"repaired"`` (from the robot); ``km``: its value at
        each of the three states; ``expansions``: ``{"first search",
        "repair"}``; ``pops``: one dict per expansion of the repair (see
        :func:`pop_table`); ``stop``: the stopping test when the repair
        ended; ``repaired``: cells whose ``g`` changed in the repair;
        ``lazy``: queued cells with a finite ``rhs`` left at ``g = inf``.
    """
    scenario = scenario or Scenario()
    walkable = scenario.walkable()
    block = tuple(tuple(int(v) for v in c) for c in (scenario.block if block is None else block))
    planner = DStarLite(walkable, scenario.start, scenario.goal)
    planner.compute()
    states = {"planned": planner.state()}
    first = planner.expansions
    planned = planner.path()
    if len(planned) <= scenario.moves:
        raise ValueError(f"the path {planned} is too short for {scenario.moves} moves")
    for cell in planned[1:scenario.moves + 1]:
        planner.move_start(cell)
    robot = planned[scenario.moves]
    if any(c in (robot, tuple(scenario.goal)) or not walkable[c] for c in block):
        raise ValueError(f"block {block} must be walkable cells other than {robot} and the goal")
    planner.set_blocked(block, True)
    states["changed"] = planner.state()
    pops = []
    while True:
        before = planner.state()
        done = planner.expansions
        planner.compute(max_expansions=1)
        if planner.expansions == done:
            break
        pops.append(_pop(before, planner.state(), planner.last_expanded, robot))
    states["repaired"] = planner.state()
    g0, g1 = states["planned"]["g"], states["repaired"]["g"]
    changed = ~((g0 == g1) | (np.isinf(g0) & np.isinf(g1)))
    final = states["repaired"]
    lazy = [c for c in final["queue"] if np.isinf(final["g"][c]) and np.isfinite(final["rhs"][c])]
    return {"walkable": walkable, "start": tuple(scenario.start), "robot": robot,
            "goal": tuple(scenario.goal), "block": block, "states": states,
            "paths": {"planned": planned, "before the change": planned[scenario.moves:],
                      "repaired": planner.path()},
            "costs": {"planned": states["planned"]["rhs"][tuple(scenario.start)],
                      "before the change": states["planned"]["rhs"][robot],
                      "repaired": planner.cost()},
            "km": {k: s["km"] for k, s in states.items()},
            "expansions": {"first search": first, "repair": planner.expansions - first},
            "pops": pops, "stop": _stop_test(final, robot), "repaired": _cells(changed),
            "lazy": sorted(lazy)}


def _pop(before: dict, after: dict, cell, start) -> dict:
    """One expansion: the cell, its key, its g and rhs before and after, the
    neighbours whose rhs it changed, and the cells re-keyed lazily on the way."""
    g0, g1 = before["g"][cell], after["g"][cell]
    rhs_changed = _cells(~((before["rhs"] == after["rhs"])
                           | (np.isinf(before["rhs"]) & np.isinf(after["rhs"]))))
    rekeyed = sorted(c for c, k in before["queue"].items()
                     if c != cell and c in after["queue"] and after["queue"][c] != k
                     and before["g"][c] == after["g"][c]
                     and before["rhs"][c] == after["rhs"][c])
    return {"cell": cell, "key": _key(before, cell, start),
            "kind": "overconsistent: g lowered to rhs" if g0 > before["rhs"][cell]
            else "underconsistent: g raised to inf",
            "g before": g0, "g after": g1, "rhs": before["rhs"][cell],
            "rhs changed": [c for c in rhs_changed if c != cell],
            "re-keyed": rekeyed, "queued after": len(after["queue"])}


def pop_table(pops: list[dict]) -> pd.DataFrame:
    """The repair as a table, one row per pop (the cells as ``(row, col)``)."""
    table = pd.DataFrame(pops)
    if table.empty:
        return table
    table["key"] = [f"({k1:g}, {k2:g})" for k1, k2 in table["key"]]
    table["rhs changed"] = [", ".join(map(str, c)) for c in table["rhs changed"]]
    table["re-keyed"] = [", ".join(map(str, c)) for c in table["re-keyed"]]
    table.index = pd.RangeIndex(1, len(table) + 1, name="pop")
    return table


def queue_table(state: dict) -> pd.DataFrame:
    """The queue of a :meth:`DStarLite.state`, smallest key first: cell, g,
    rhs and the key ``(k1, k2)``."""
    rows = [{"cell": cell, "g": state["g"][cell], "rhs": state["rhs"][cell], "k1": key[0],
             "k2": key[1]} for cell, key in state["queue"].items()]
    table = pd.DataFrame(rows, columns=["cell", "g", "rhs", "k1", "k2"])
    return table.sort_values(["k1", "k2"], kind="stable").reset_index(drop=True)


PSEUDOCODE = (
    ("CalculateKey(s)", "return [min(g(s), rhs(s)) + h(s_start, s) + k_m; min(g(s), rhs(s))]",
     "DStarLite._calculate_key (inlined in compute)"),
    ("Initialize()", "U = empty; k_m = 0; g = rhs = inf everywhere; rhs(s_goal) = 0; "
     "insert s_goal with [h(s_start, s_goal); 0]", "DStarLite.__init__"),
    ("UpdateVertex(u)", "if g(u) != rhs(u): insert or update u in U with CalculateKey(u); "
     "else remove u from U", "DStarLite._update_vertex"),
    ("ComputeShortestPath()", "while U.TopKey() < CalculateKey(s_start) or "
     "rhs(s_start) > g(s_start):", "compute: the stopping test"),
    ("", "u = U.Top(); k_old = U.TopKey(); k_new = CalculateKey(u)",
     "compute: the best live entry, k_new"),
    ("", "if k_old < k_new: U.Update(u, k_new)  (a key made stale by k_m)",
     "compute: re-push with k_new, continue"),
    ("", "else if g(u) > rhs(u): g(u) = rhs(u); remove u; for s in Pred(u), s != s_goal: "
     "rhs(s) = min(rhs(s), c(s, u) + g(u)); UpdateVertex(s)",
     "compute: the overconsistent branch"),
    ("", "else: g_old = g(u); g(u) = inf; for s in Pred(u) and u: if rhs(s) = c(s, u) + g_old "
     "and s != s_goal: rhs(s) = min over Succ(s) of c(s, s') + g(s'); UpdateVertex(s)",
     "compute: the underconsistent branch (DStarLite._best_rhs)"),
    ("Main()", "s_last = s_start; Initialize(); ComputeShortestPath()",
     "DStarLitePolicy: the first step"),
    ("", "while s_start != s_goal: s_start = argmin over Succ(s_start) of c + g(s'); move there",
     "DStarLite.next_cell / path"),
    ("", "if edge costs changed: k_m = k_m + h(s_last, s_start); s_last = s_start",
     "DStarLite.move_start (k_m grows at every move)"),
    ("", "for each changed edge (u, v): cost fell: rhs(u) = min(rhs(u), c(u, v) + g(v)); "
     "cost rose and rhs(u) = c_old + g(v): rhs(u) = min over Succ(u); UpdateVertex(u)",
     "DStarLite.set_blocked -> _edges_changed"),
    ("", "ComputeShortestPath()", "DStarLite.compute"),
)
"""Koenig & Likhachev's optimised D* Lite (their Fig. 4), one row per step:
procedure, what it does, and where crowdnav does it."""


def pseudocode_table() -> pd.DataFrame:
    """:data:`PSEUDOCODE` as a table: the paper's step beside crowdnav's code."""
    return pd.DataFrame(PSEUDOCODE, columns=["procedure", "Koenig & Likhachev, Fig. 4",
                                             "crowdnav.planning.dstar_lite"])


def _fmt(v) -> str:
    return "∞" if not np.isfinite(v) else f"{float(v):g}"


def story(w: dict) -> dict[str, str]:
    """The walk-through's sentences, computed from :func:`walkthrough`'s values.

    Returns
    -------
    dict
        ``"change"``: what changed and what it did to the path and ``k_m``;
        ``"stop"``: the optimised stopping test at the end of the repair;
        ``"lazy"``: the cells the repair left for later.
    """
    costs, km, stop = w["costs"], w["km"], w["stop"]
    lengths = (costs["planned"], w["paths"]["planned"].index(w["robot"]) + costs["repaired"])
    change = (
        f"The first search expands {w['expansions']['first search']} cells and finds a path "
        f"of {_fmt(costs['planned'])} steps from the robot's first cell {w['start']} through "
        f"the gap. The robot takes "
        f"its first step to {w['robot']}, so `k_m` grows from {_fmt(km['planned'])} to "
        f"{_fmt(km['changed'])}: the heuristic distance it moved. Then a pedestrian closes the "
        f"gap ({', '.join(map(str, w['block']))}). The repair expands "
        f"{w['expansions']['repair']} cells, and the path from the robot grows from "
        f"{_fmt(costs['before the change'])} to {_fmt(costs['repaired'])} steps: "
        f"the whole trip takes {_fmt(lengths[1])} steps instead of {_fmt(lengths[0])}.")
    top = stop["top key"]
    stop_text = (
        f"When the repair stops, the smallest key in the queue is "
        f"({_fmt(top[0])}, {_fmt(top[1])}), not below the robot's cell's "
        f"({_fmt(stop['start key'][0])}, {_fmt(stop['start key'][1])}), and that cell "
        f"has g = {_fmt(stop['g(start)'])}, rhs = {_fmt(stop['rhs(start)'])}: "
        + ("not underconsistent, so the search ends with the robot's cell still queued."
           if w["robot"] in w["states"]["repaired"]["queue"]
           else "consistent, so the search ends."))
    lazy = (f"{len(w['lazy'])} cells are left in the queue at g = ∞ with a finite rhs "
            f"(for example {', '.join(map(str, w['lazy'][:3]))}): each could reach the goal, "
            "but no key of theirs came below the robot's cell's.")
    return {"change": change, "stop": stop_text, "lazy": lazy}
