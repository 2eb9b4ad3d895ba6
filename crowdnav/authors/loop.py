"""The authors' episode loop (their ``Robot.get_path``), with either planner.

One loop, :func:`drive`, runs an episode the authors' way: each step, count a
collision when the robot's cell is occupied (once per step, at the top of
the step), ask the planner for the next cell given this step's obstacles,
move there or stay.  The planner is an adapter:

* :class:`TheirPlanner`: the authors' D* Lite (:mod:`crowdnav.authors.dstar`,
  run compiled by :mod:`crowdnav.authors.dstar_compiled`) as their code drives
  it -- previous obstacles set to cost 0, a fresh planner when a replan fails;
  with it the loop regenerates ``results.npy``;
* :class:`OwnPlanner`: crowdnav's :class:`crowdnav.planning.DStarLite` on a
  bounded grid, unblocked cells free again.

crowdnav's simulator (:class:`crowdnav.sim.Simulator`) is the other loop; the
two share the collision rule (:func:`crowdnav.collisions.classify`, per step
here through :func:`split_collisions`).  docs/design.md, "Two episode
loops", says why they stay two.
"""

from __future__ import annotations

import math

import numpy as np

from crowdnav.authors.inputs import Crowd
from crowdnav.collisions import classify
from crowdnav.planning import DStarLite

__all__ = ["SPLIT", "OwnPlanner", "TheirPlanner", "drive", "run_episode", "split_collisions"]

SPLIT = ("at start", "SR", "SP", "MRP", "held")
"""The types :func:`split_collisions` splits the authors' count into."""


class TheirPlanner:
    """The authors' D* Lite as their loop drives it.

    Made at the episode's start: a planner with the static obstacles blocked
    (in their order) and this step's obstacles, searched once.  Each step
    after: last step's obstacles get cost 0, not 1 (a cell once blocked
    becomes free of cost, a static obstacle among them unblocked, as in
    their code), the start moves to the robot, this step's obstacles are
    blocked, and a replan that fails is retried on a fresh planner.

    ``planner``: the planner class, :class:`~crowdnav.authors.dstar_compiled.CompiledAuthorsDStar`
    by default; :class:`~crowdnav.authors.dstar.AuthorsDStar` (the readable one, the
    same results) runs their loop as plain Python.
    """

    def __init__(self, crowd: Crowd, static, obstacles, rs, start, goal, t: int,
                 max_expansions: int = 8000, planner=None):
        self.crowd, self.static, self.obstacles, self.rs = crowd, static, obstacles, rs
        self.goal, self.max_expansions = tuple(goal), int(max_expansions)
        self.make = _compiled_planner() if planner is None else planner
        self.planner, self.previous, _ = self._fresh(tuple(start), t)

    def _fresh(self, cell, t: int):
        planner = self.make(cell, self.goal, self.max_expansions)
        planner.block_new(self.static)
        blocked = self.obstacles(self.crowd, cell, t, rs=self.rs)
        for c in blocked:
            planner.update_cell(c, -1)
        return planner, blocked, planner.replan()

    def next_cell(self, cell, t: int):
        """The path's second cell from ``cell`` at step ``t``, or None (no path)."""
        planner = self.planner
        for c in self.previous:
            planner.update_cell(c, 0)
        planner.update_start(cell)
        self.previous = self.obstacles(self.crowd, cell, t, rs=self.rs)
        for c in self.previous:
            planner.update_cell(c, -1)
        found = planner.replan()
        if not found:
            self.planner, self.previous, found = self._fresh(cell, t)
        return self.planner.path[1] if found else None


def _compiled_planner():
    # numba: about 1.5 s to import and to load the compiled search, paid only by a
    # process that runs the authors' planner.
    from crowdnav.authors.dstar_compiled import CompiledAuthorsDStar

    return CompiledAuthorsDStar


class OwnPlanner:
    """crowdnav's D* Lite in the authors' loop: this step's obstacles (on the
    grid, not the robot's cell or the goal) blocked, last step's freed."""

    def __init__(self, crowd: Crowd, walkable, obstacles, rs, start, goal):
        self.crowd, self.obstacles, self.rs = crowd, obstacles, rs
        self.shape, self.goal = walkable.shape, tuple(goal)
        self.planner = DStarLite(walkable, tuple(start), self.goal)
        self.blocked = set()

    def next_cell(self, cell, t: int):
        """The first cell of the path from ``cell`` at step ``t``, or None."""
        rows, cols = self.shape
        self.planner.move_start(cell)
        wanted = {c for c in self.obstacles(self.crowd, cell, t, rs=self.rs)
                  if 0 <= c[0] < rows and 0 <= c[1] < cols and c != cell and c != self.goal}
        self.planner.set_blocked(sorted(self.blocked - wanted), False)
        self.planner.set_blocked(sorted(wanted - self.blocked), True)
        self.blocked = wanted
        self.planner.compute()
        step = self.planner.next_cell()
        return None if step is None else tuple(step)


def drive(crowd: Crowd, planner, start_step: int, start, goal,
          step_cap: int | None = None) -> dict:
    """One episode of the authors' loop with ``planner`` (an adapter above).

    Parameters
    ----------
    crowd : Crowd
    planner : TheirPlanner or OwnPlanner
        ``planner.next_cell(cell, t)`` -> the next cell, or None to stay.
    start_step : int
    start, goal : (int, int)
    step_cap : int, optional
        Stop after this many steps, the robot short of its goal (a timeout).
        None runs until the goal, as the authors' loop did.  It counts steps,
        never wall clock, so a capped run is the same on every machine.

    Returns
    -------
    dict
        ``steps``, ``collisions``, ``trajectory`` (the robot's cell at each
        step from ``start_step``), ``timeout`` and ``no_path``: the longest
        run of consecutive steps without a path (the robot stayed).
    """
    cell, goal, t = tuple(start), tuple(goal), int(start_step)
    collisions, trajectory = 0, [cell]
    end = math.inf if step_cap is None else t + int(step_cap)
    no_path = longest = 0
    while cell != goal and t < end:
        if cell in crowd.occupied(t):
            collisions += 1
        step = planner.next_cell(cell, t)
        if step is not None:
            cell, no_path = step, 0
        else:
            no_path += 1
            longest = max(longest, no_path)
        t += 1
        trajectory.append(cell)
    return {"steps": t - int(start_step), "collisions": collisions, "trajectory": trajectory,
            "timeout": cell != goal, "no_path": longest}


def run_episode(crowd: Crowd, static, start_step: int, start, goal, obstacles,
                rs: np.random.RandomState, max_expansions: int = 8000,
                step_cap: int | None = None, planner=None) -> dict:
    """One episode of the authors' loop with their planner (:func:`drive` with
    :class:`TheirPlanner`).

    Parameters
    ----------
    crowd : Crowd
    static : list of (int, int)
        Static obstacle cells, blocked in this order when a planner is made
        (:func:`crowdnav.authors.static_cells`).
    start_step : int
    start, goal : (int, int)
    obstacles : callable
        ``obstacles(crowd, cell, t, rs=rs) -> list of cells``
        (:func:`crowdnav.authors.obstacle_rule`).
    rs : numpy.random.RandomState
        The legacy stream the robot draws from (advanced in place).
    max_expansions : int
    step_cap : int, optional
        See :func:`drive`.  A guard for candidates their generator discarded,
        where the robot may wait for ever; on their 975 episodes the goal is
        always reached.
    planner : class, optional
        See :class:`TheirPlanner`.

    Returns
    -------
    dict
        As :func:`drive`.

    Notes
    -----
    On the 2,772 candidates of the authors' episode generator
    (:func:`crowdnav.authors.generator_candidates`) with the four robots of
    the paper's D* Lite rows (:data:`crowdnav.authors.PAPER_ROBOTS`), the
    longest ``no_path`` of a finishing episode is 3 steps (Baseline) or 1
    (the others), and of any episode 9 (Baseline, in a run that ends in a
    :class:`crowdnav.authors.PathCycleError`).  The Baseline's 526 steps
    without a path are spread over 279 candidates, a few per candidate: its
    slow runs (each such step is two searches that hit the expansion cap) are
    not long waits, and a guard stopping a robot after a wide margin above 3
    such steps would stop none of them.
    """
    adapter = TheirPlanner(crowd, static, obstacles, rs, start, goal, start_step,
                           max_expansions, planner)
    return drive(crowd, adapter, start_step, start, goal, step_cap)


def split_collisions(crowd: Crowd, start_step: int, trajectory) -> dict:
    """The authors' collisions by crowdnav's types, and the swaps.

    The authors count a step when the robot's cell is occupied at its top,
    which is the end of the previous move: :func:`crowdnav.collisions.classify`
    with ``per="step"`` of that move.  The first step's collisions, where the
    robot was placed on an occupied start, are ``at start`` (none for an
    episode that starts at its goal: the loop makes no step).
    """
    out = dict.fromkeys((*SPLIT, "swaps"), 0)
    if len(trajectory) < 2:
        return out  # started at its goal: no step, so nothing was counted
    out["at start"] = int(trajectory[0] in crowd.where(start_step).values())
    for k in range(1, len(trajectory) - 1):
        t, before, cell = start_step + k, trajectory[k - 1], trajectory[k]
        # Most steps touch nobody: nobody in the robot's cell now, nor (for a
        # swap) before it moved there.
        if cell not in crowd.occupied(t) and (before == cell
                                              or cell not in crowd.occupied(t - 1)):
            continue
        hits = classify(before, cell, *crowd.pedestrians(t - 1), *crowd.pedestrians(t),
                        per="step")
        for key, value in hits._asdict().items():
            out[key] += value
    return out
