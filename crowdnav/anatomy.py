"""What lies behind a row's collision counts: one row per collision of a
traced episode, with how far the pedestrian moved, and the robot's stays.

The counts of Table I say how many collisions of each type (paper, section
V-B, Fig. 8) a robot had, not why.  A collision at ``t+1`` in cell ``c`` with
the 3x3-block predictor can only be with a pedestrian who was two or more
cells (Chebyshev distance) from ``c`` at ``t``, or who was not there at all:
every cell next to a pedestrian is blocked.  :func:`collision_rows` lets a
reader check such statements on the replayed episodes.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from crowdnav import collisions

__all__ = ["collision_rows", "stay_share"]

COLUMNS = ["episode", "step", "type", "pedestrian move (cells)"]


def collision_rows(scene, start_step: int, robot_cells, episode=0) -> pd.DataFrame:
    """Every collision of one traced episode, classified as the simulator does.

    Parameters
    ----------
    scene : crowdnav.sim.Scene
    start_step : int
        The episode's first step.
    robot_cells : sequence of (int, int)
        ``record["robot_cells"]`` of :func:`crowdnav.sim.run_episode` with ``trace=True``.
    episode : int or str
        A label for the rows.

    Returns
    -------
    DataFrame
        ``episode, step, type, pedestrian move (cells)``: one row per
        (step, pedestrian) collision of type SR, SP, MRP or held; the move is
        the pedestrian's Chebyshev displacement over that step, ``NaN`` for
        one who appeared at ``t+1``.
    """
    cells = np.asarray(robot_cells, int)
    if cells.ndim != 2 or cells.shape[1] != 2:
        raise ValueError(f"robot_cells must be a sequence of (row, col), got shape {cells.shape}")
    rows = []
    for k in range(len(cells) - 1):
        t = start_step + k
        ids0, cells0 = scene.pedestrians(t)
        ids1, cells1 = scene.pedestrians(t + 1)
        here = (cells1 == cells[k + 1]).all(axis=1)
        if not here.any():
            continue
        for pid, cell in zip(ids1[here], cells1[here]):
            i = np.searchsorted(ids0, pid)
            seen = i < len(ids0) and ids0[i] == pid
            move = float(np.abs(cell - cells0[i]).max()) if seen else np.nan
            kind = collisions.classify(cells[k], cells[k + 1], ids0, cells0, np.array([pid]),
                                       cell[None])
            found = [name for name, n in kind._asdict().items() if n and name != "swaps"]
            rows.extend({"episode": episode, "step": t, "type": name,
                         "pedestrian move (cells)": move} for name in found)
    return pd.DataFrame(rows, columns=COLUMNS)


def stay_share(robot_cells) -> float:
    """Share of an episode's steps that end in the cell they started from."""
    cells = np.asarray(robot_cells, int)
    if len(cells) < 2:
        return 0.0
    return float((cells[1:] == cells[:-1]).all(axis=1).mean())
