"""The collision rule, written once for both episode loops (docs/design.md, "Collisions").

A collision is a robot and a pedestrian in the same cell at the end of a
move, from ``t`` to ``t + 1``.  Its type says who moved into whom:

* **SR**: the robot did not change cell, the pedestrian did (walked into it);
* **SP**: the robot changed cell, the pedestrian did not (the robot walked
  into a standing person);
* **MRP**: both changed cell;
* **held**: neither changed cell -- an earlier collision going on;
* **swap**: robot and pedestrian exchanged cells within the step, which cell
  coincidence alone misses (counted apart, never a collision type).

A pedestrian who appears at ``t + 1`` counts as moving.

Two counts exist, and :func:`classify` gives either with ``per``:

* ``per="pedestrian"``: crowdnav's simulator (:class:`crowdnav.sim.Simulator`)
  counts every pedestrian in the robot's cell after the move;
* ``per="step"``: the authors' loop (:mod:`crowdnav.authors`, their
  ``Robot.get_path``) counts one collision per step when the robot's cell is
  occupied at the top of the step -- the end of the previous move --, whoever
  and however many are in it.  Its type is then MRP (or SP) when the robot
  moved and any (or no) pedestrian in the cell moved, SR (or held) when the
  robot stayed.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["COLLISION_TYPES", "PER", "Collisions", "classify"]

COLLISION_TYPES = ("SR", "SP", "MRP", "held")
PER = ("pedestrian", "step")
"""The two counts of :func:`classify`."""


class Collisions(NamedTuple):
    """Collision counts of one step (or summed over an episode)."""

    SR: int = 0
    SP: int = 0
    MRP: int = 0
    held: int = 0
    swaps: int = 0

    def __add__(self, other):  # element-wise, not tuple concatenation
        return Collisions(*(a + b for a, b in zip(self, other)))


def classify(robot_before, robot_after, ids_before, cells_before, ids_after, cells_after,
             per: str = "pedestrian") -> Collisions:
    """Classify the collisions of one move (see the module docstring).

    Parameters
    ----------
    robot_before, robot_after : (int, int)
        Robot cells at ``t`` and ``t+1``.
    ids_before, ids_after : ndarray of int
        Pedestrians present at ``t`` and ``t+1``, sorted.
    cells_before, cells_after : ndarray of int, shape (n, 2)
        Their cells.
    per : {"pedestrian", "step"}
        Count every pedestrian in the robot's cell, or the step once.

    Returns
    -------
    Collisions
    """
    if per not in PER:
        raise ValueError(f"per must be one of {PER}, got {per!r}")
    robot_before = np.asarray(robot_before)
    robot_after = np.asarray(robot_after)
    robot_moved = bool((robot_before != robot_after).any())
    ids_before = np.asarray(ids_before)
    where = np.searchsorted(ids_before, ids_after)
    present = where < len(ids_before)
    present[present] = ids_before[where[present]] == ids_after[present]
    before = np.zeros_like(cells_after)
    before[present] = cells_before[where[present]]
    ped_moved = ~present | (before != cells_after).any(axis=1)
    hit = (cells_after == robot_after).all(axis=1)
    moving, standing = int((hit & ped_moved).sum()), int((hit & ~ped_moved).sum())
    if per == "step" and (moving or standing):
        moving, standing = (1, 0) if moving else (0, 1)
    swaps = 0
    if robot_moved:
        swaps = int((present & (before == robot_after).all(axis=1)
                     & (cells_after == robot_before).all(axis=1)).sum())
        return Collisions(0, standing, moving, 0, swaps)
    return Collisions(moving, 0, 0, standing, swaps)
