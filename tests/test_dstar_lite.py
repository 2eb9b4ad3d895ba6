"""D* Lite's cost equals a from-scratch search after every change."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from crowdnav import grid
from crowdnav.planning import DStarLite, astar, distances_to


def check(planner, walkable, blocked, start, goal):
    planner.compute()
    passable = walkable & ~blocked
    expected = distances_to(passable, goal)[start]
    assert planner.cost() == expected
    assert astar(passable, start, goal)[0] == expected
    path = planner.path()
    if math.isinf(expected):
        assert path == []
        return
    assert path[0] == start and path[-1] == goal and len(path) == expected + 1
    cells = np.array(path)
    assert passable[cells[:, 0], cells[:, 1]].all()
    if len(path) > 1:
        assert (grid.chebyshev(cells[1:], cells[:-1]) == 1).all()


@st.composite
def scenarios(draw):
    rows = draw(st.integers(3, 12))
    cols = draw(st.integers(3, 12))
    walkable = np.array(draw(st.lists(st.booleans(), min_size=rows * cols,
                                      max_size=rows * cols)), bool).reshape(rows, cols)
    cells = st.tuples(st.integers(0, rows - 1), st.integers(0, cols - 1))
    start, goal = draw(cells), draw(cells)
    walkable[start] = walkable[goal] = True
    ops = draw(st.lists(st.one_of(
        st.tuples(st.just("block"), st.lists(cells, max_size=6), st.booleans()),
        st.tuples(st.just("move"), st.integers(0, 7), st.none()),
    ), max_size=25))
    return walkable, start, goal, ops


@settings(max_examples=300, deadline=None)
@given(scenarios())
def test_cost_equals_reference_after_every_change(scenario):
    walkable, start, goal, ops = scenario
    planner = DStarLite(walkable, start, goal)
    blocked = np.zeros_like(walkable)
    check(planner, walkable, blocked, start, goal)
    for kind, arg, flag in ops:
        if kind == "block":
            planner.set_blocked(arg, flag)
            for cell in arg:
                blocked[cell] = flag and walkable[cell]
        else:
            # Move along the current path (as a robot would), or to a free neighbour.
            path = planner.path()
            options = [c for c in map(tuple, grid.neighbours(start, walkable & ~blocked))]
            if len(path) > 1:
                start = path[1]
            elif options:
                start = options[arg % len(options)]
            else:
                continue
            planner.move_start(start)
        check(planner, walkable, blocked, start, goal)


def test_unreachable_goal_gives_infinite_cost_and_returns():
    free = np.ones((5, 5), bool)
    planner = DStarLite(free, (0, 0), (4, 4))
    planner.set_blocked([(3, 3), (3, 4), (4, 3)], True)
    planner.compute()
    assert planner.cost() == math.inf and planner.path() == [] and planner.next_cell() is None
    planner.set_blocked([(3, 4)], False)  # now round by (2, 3) -> (3, 4)
    planner.compute()
    assert planner.cost() == 5


def test_incremental_repair_expands_less_than_the_first_search():
    free = np.ones(grid.SHAPE, bool)
    planner = DStarLite(free, (18, 2), (18, 60))
    planner.compute()
    first = planner.expansions
    planner.set_blocked([(18, 30)], True)
    planner.compute()
    assert planner.cost() == 58 and planner.expansions - first < first


def test_deterministic_path():
    free = np.ones((6, 6), bool)
    a, b = DStarLite(free, (0, 0), (5, 3)), DStarLite(free, (0, 0), (5, 3))
    a.compute()
    b.compute()
    assert a.path() == b.path()


def test_bad_arguments():
    free = np.ones((4, 4), bool)
    free[0, 0] = False
    with pytest.raises(ValueError, match="not walkable"):
        DStarLite(free, (0, 0), (3, 3))
    with pytest.raises(ValueError, match="off the"):
        DStarLite(free, (1, 1), (9, 9))
    with pytest.raises(ValueError, match="2-D"):
        DStarLite(np.ones(4, bool), (0,), (1,))


@settings(max_examples=100, deadline=None)
@given(scenarios())
def test_wavefront_distances_equal_astar_from_every_cell(scenario):
    """``distances_to`` (the ground truth above) against the independent A*."""
    walkable, _, goal, _ = scenario
    dist = distances_to(walkable, goal)
    for start in zip(*np.nonzero(walkable)):
        assert dist[start] == astar(walkable, tuple(int(v) for v in start), goal)[0]
    assert np.isinf(dist[~walkable]).all()
