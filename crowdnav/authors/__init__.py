"""The paper authors' robot evaluation, replayed exactly.

The D* Lite rows of the paper's Table I were produced by the notebook
``virtual_robot_framework.ipynb`` and the D* Lite port in ``d_star/`` of
avgaydashenko/cuddly-robot-part-2 (commit
7feede486bb31e380a1a8568c16fcc0e94c4b938); its output ``src/results.npy``
holds, for each of the 975 episodes of ``src/gen_paths.npy``, the steps taken
and the collisions of seven robots (:data:`ROWS`).  This package is crowdnav's
own implementation of that protocol, written from its behaviour, so that
every one of those 14 x 975 numbers is regenerated (:func:`replay`) and new
runs of the same protocol can be made (:func:`replay_robot`).

* :mod:`~crowdnav.authors.inputs`: their crowd table, grid, episodes, results;
* :mod:`~crowdnav.authors.dstar`: their D* Lite;
* :mod:`~crowdnav.authors.robots`: their robots' obstacle rules, and the
  table from a robot to its paper row (:data:`PAPER_ROBOTS`);
* :mod:`~crowdnav.authors.loop`: their episode loop, with their planner or
  crowdnav's;
* :mod:`~crowdnav.authors.replay`: the rows of ``results.npy`` regenerated.

What the protocol is, in brief (the places where it departs from the
paper's text are marked *):

* Pedestrians are the raw annotated points of the 12,273 files with at
  least 10 points, without gap filling*; a point at ``(x, y, frame)`` is in
  cell ``(int(y / 30), int(x / 30))`` at step ``frame // 20``.
* Static obstacles are the authors' own 36x64 grid (:func:`obstacle_grid`).
* The planner is their D* Lite (:class:`~crowdnav.authors.dstar.AuthorsDStar`): an unbounded grid*,
  octile heuristic, a cap on expansions per replan, and a tie-breaking path
  extraction.
* Each robot blocks cells of its own 8-neighbourhood only*, one step
  ahead* (:func:`bully_obstacles`, :func:`dummy_obstacles`); the "Perfect
  prediction (0.0)" row is the *cuddly* robot (bully with ``p = 1``), the
  "Baseline" row the *dummy* robot, and the "RFR" and "Behavior-CNN" rows are
  bully robots, noisy oracles that keep each next-step obstacle with
  probability ``p``* (no predictor is in the planning loop).
* Unblocked cells get cost 0, not 1*; a collision is counted once per step,
  at the top of the step, when the robot's cell is occupied* (no SR / SP /
  MRP split; :func:`replay` adds the split by crowdnav's rule).

Delay is ``sum(steps) / sum(optimal) - 1`` with ``optimal`` the Chebyshev
distance of ``gen_paths.npy`` (paper, section V-B, eq. for D).
"""

from crowdnav.authors.dstar import AuthorsDStar, PathCycleError
from crowdnav.authors.inputs import (
    GENERATOR_TRIALS,
    ROWS,
    Crowd,
    authors_cells,
    data_digest,
    derive_obstacle_grid,
    episodes,
    generator_candidates,
    load_crowd,
    obstacle_grid,
    published,
    static_cells,
)
from crowdnav.authors.loop import (
    SPLIT,
    OwnPlanner,
    TheirPlanner,
    drive,
    run_episode,
    split_collisions,
)
from crowdnav.authors.replay import delay, replay, replay_robot, summary
from crowdnav.authors.robots import (
    PAPER_ROBOTS,
    PaperRobot,
    baseline_obstacles,
    bully_obstacles,
    dummy_obstacles,
    forecast_obstacles,
    obstacle_rule,
    paper_values,
    ring,
)

__all__ = [
    "GENERATOR_TRIALS", "PAPER_ROBOTS", "ROWS", "SPLIT", "AuthorsDStar", "Crowd", "OwnPlanner",
    "PaperRobot", "PathCycleError", "TheirPlanner", "authors_cells", "baseline_obstacles",
    "bully_obstacles", "data_digest", "delay", "derive_obstacle_grid", "drive",
    "dummy_obstacles", "episodes", "forecast_obstacles", "generator_candidates", "load_crowd",
    "obstacle_grid", "obstacle_rule", "paper_values", "published", "replay", "replay_robot", "ring",
    "run_episode", "split_collisions", "static_cells", "summary",
]
