"""The authors' robots: which cells each blocks at a step, and which paper row it is.

In the authors' protocol no predictor is in the planning loop: each robot
blocks cells of its own 8-neighbourhood only, one step ahead (their
``virtual_robot_framework.ipynb``, commit 7feede48 of
avgaydashenko/cuddly-robot-part-2):

* *cuddly* (the paper's "Perfect prediction"): the neighbours occupied now
  and at the next step;
* *bully* with ``p``: the same, each next-step obstacle kept with
  probability ``p`` -- a noisy oracle; the paper's "RFR" and "Behavior-CNN"
  rows were bully robots;
* *dummy* (the paper's "Baseline"): occupied neighbours and the cells around
  them.

:data:`PAPER_ROBOTS` is the one table from a robot to its paper row.
:func:`forecast_obstacles` and :func:`baseline_obstacles` are crowdnav's
horizon-1 rules in the same form, for the ladder's rung that swaps the rule.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from crowdnav import paper
from crowdnav.authors.inputs import Crowd

__all__ = ["KINDS", "PAPER_ROBOTS", "PaperRobot", "baseline_obstacles", "bully_obstacles",
           "dummy_obstacles", "forecast_obstacles", "obstacle_rule", "paper_values", "ring"]

KINDS = ("cuddly", "dummy", "bully")


@dataclass(frozen=True)
class PaperRobot:
    """One D* Lite row of the paper's Table I as the authors ran it and crowdnav names it.

    Attributes
    ----------
    paper_row : str
        The row of Table I (``crowdnav.paper.TABLE_I``).
    kind : {"cuddly", "dummy", "bully"}
        The authors' robot that made the row.
    keep : float or None
        A bully's keep probability: ``1 -`` the predictor's error score (the
        random forest's next-cell hit rate 0.7322 for "RFR (0.27)", ``1 - 0.02``
        for "Behavior-CNN (0.02)"); 1 for cuddly, None for dummy.
    label : str
        The row's name in Table I's "authors' protocol" block.
    predictor : str or None
        The predictor crowdnav runs in the oracle's place (on the last rung)
        or beside it: a :mod:`crowdnav.predictors` class name.
    """

    paper_row: str
    kind: str
    keep: float | None
    label: str
    predictor: str | None = None


PAPER_ROBOTS = {
    "Perfect": PaperRobot("Perfect prediction", "cuddly", 1.0, "cuddly (Perfect prediction)"),
    "Baseline": PaperRobot("Baseline", "dummy", None, "dummy (Baseline)"),
    "oracle 0.732": PaperRobot("RFR", "bully", 0.7322, "bully p=0.732 (RFR)", "RandomForest"),
    "oracle 0.98": PaperRobot("Behavior-CNN", "bully", 0.98, "bully p=0.98 (Behavior-CNN)",
                              "BehaviorCNN"),
}
"""The paper's D* Lite rows (Table I), keyed by the names crowdnav's ladder gives them."""


def ring(cell, r: int) -> list:
    """The cells at Chebyshev distance ``r`` of ``cell``, in the authors' order:
    the left column top to bottom, the right column top to bottom, then the
    top row and the bottom row without their corners."""
    i, j = cell
    out = [(x, j - r) for x in range(i - r, i + r + 1)]
    out += [(x, j + r) for x in range(i - r, i + r + 1)]
    out += [(i - r, y) for y in range(j - r + 1, j + r)]
    out += [(i + r, y) for y in range(j - r + 1, j + r)]
    return out


def bully_obstacles(crowd: Crowd, cell, t: int, p: float, rs: np.random.RandomState) -> list:
    """The cells a *bully* robot blocks at step ``t`` (cuddly: ``p = 1``).

    Its 8 neighbours occupied now, then those occupied at ``t + 1``, each of
    the latter kept with probability ``p``.  Eight numbers are drawn from
    ``rs`` every call, kept or not, as the authors' one ``np.random.rand()``
    per neighbour did: the stream position decides later draws.
    """
    around = ring(cell, 1)
    now, then = crowd.occupied(t), crowd.occupied(t + 1)
    out = [c for c in around if c in now]
    draws = rs.random_sample(len(around))
    out += [c for c, d in zip(around, draws.tolist()) if d <= p and c in then]
    return out


def dummy_obstacles(crowd: Crowd, cell, t: int, rs=None) -> list:
    """The cells the *dummy* robot (the paper's "Baseline") blocks at step ``t``.

    Every occupied neighbour and its own 8 neighbours (a pedestrian may step
    anywhere around it); then every neighbour of the robot that is next to a
    pedestrian two cells away.  Pedestrians farther away are ignored.  No
    random draws.
    """
    now = crowd.occupied(t)
    around = ring(cell, 1)
    out = []
    for c in around:
        if c in now:
            out.append(c)
            out += ring(c, 1)
    near = set(around)
    for c2 in ring(cell, 2):
        if c2 in now:
            out += [c for c in ring(c2, 1) if c in near]
    return out


def obstacle_rule(kind: str, p: float = 1.0):
    """The authors' obstacle rule of a robot kind, as
    ``rule(crowd, cell, t, rs=rs) -> list of cells``."""
    if kind in ("bully", "cuddly"):
        p = 1.0 if kind == "cuddly" else float(p)
        return functools.partial(bully_obstacles, p=p)
    if kind == "dummy":
        return dummy_obstacles
    raise ValueError(f"unknown robot kind {kind!r}; expected one of {KINDS}")


def forecast_obstacles(crowd: Crowd, cell, t: int, p: float, rs) -> list:
    """crowdnav's horizon-1 rule for an oracle: a neighbour is blocked when it
    is occupied at ``t + 1`` (kept with probability ``p``; eight draws a call)."""
    then = crowd.occupied(t + 1)
    around = ring(cell, 1)
    draws = rs.random_sample(len(around)).tolist()
    return [c for c, d in zip(around, draws) if d <= p and c in then]


def baseline_obstacles(crowd: Crowd, cell, t: int, rs=None) -> list:
    """crowdnav's ``Baseline`` at horizon 1: a neighbour is blocked when a
    pedestrian stands in its 3x3 block now (it may step there)."""
    now = crowd.occupied(t)
    return [c for c in ring(cell, 1) if c in now or any(d in now for d in ring(c, 1))]


def paper_values() -> dict:
    """The paper's Table I delay and collisions (SR + SP + MRP) for each of
    :data:`PAPER_ROBOTS`."""
    return {name: {"delay (%)": paper.TABLE_I[robot.paper_row]["delay (%)"],
                   "collisions": sum(paper.TABLE_I[robot.paper_row][k]
                                     for k in ("SR", "SP", "MRP"))}
            for name, robot in PAPER_ROBOTS.items()}
