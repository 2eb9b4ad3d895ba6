"""The authors' inputs: their crowd table, static grid, episodes and results.

What their evaluation (``virtual_robot_framework.ipynb`` of
avgaydashenko/cuddly-robot-part-2, commit 7feede48) reads:

* pedestrians: the raw annotated points of the 12,273 Grand Central files
  with at least 10 points, without gap filling; a point at ``(x, y, frame)``
  is in cell ``(int(y / 30), int(x / 30))`` at step ``frame // 20``
  (:class:`Crowd`, :func:`load_crowd`);
* their static obstacle grid (:func:`obstacle_grid`);
* their 975 episodes (``gen_paths.npy``, :func:`episodes`), the candidates of
  their episode generator (:func:`generator_candidates`), and their
  per-episode results (``results.npy``, :func:`published`).
"""

from __future__ import annotations

import functools
import hashlib
from importlib import resources

import numpy as np
import pandas as pd

from crowdnav import grid
from crowdnav.data import DataError, get_data_home, load_grand_central
from crowdnav.episodes import EPISODE_COLUMNS, gen_paths, paper_array

__all__ = ["EPISODE_COLUMNS", "GENERATOR_TRIALS", "ROWS", "Crowd", "authors_cells",
           "data_digest", "derive_obstacle_grid", "episodes", "generator_candidates",
           "load_crowd", "obstacle_grid", "published", "static_cells"]

ROWS = ("cuddly", "dummy", "bully 0.2", "bully 0.4", "bully 0.8", "bully 0.9", "bully 0.99")
"""The seven robots of ``results.npy``, in its row order (rows ``2k, 2k+1`` =
steps, collisions of robot ``k``)."""

STEP_PX = 30


def obstacle_grid() -> np.ndarray:
    """The authors' static obstacle grid, ``(36, 64)`` bool, True = blocked.

    Their notebook blocks a cell when more than half of its 30x30 pixels are
    obstacle in ``src/Images/obstacles.png``, a file absent from their
    repository.  The grid shipped here (``crowdnav/authors_obstacles.txt``,
    ``#`` blocked, row 0 at the top) was recovered by
    ``scripts/derive_authors_grid.py`` from ``draw_grid.ipynb`` and its saved
    painting ``src/Images/frame.jpg`` (commit 7feede48), which paint exactly
    the blocked cells grey, against the unpainted frame of commit eab9f361.
    """
    text = resources.files("crowdnav").joinpath("authors_obstacles.txt").read_text()
    rows = [line for line in text.splitlines() if line and not line.startswith(";")]
    return np.array([[ch == "#" for ch in line] for line in rows], dtype=bool)


def derive_obstacle_grid(painted, original, threshold: float = 0.6) -> np.ndarray:
    """Recover the authors' obstacle grid from their painting of it.

    ``draw_grid.ipynb`` painted every blocked cell flat grey (128) on the
    station frame.  Inside a painted cell the grey level sits at 128, so its
    mean distance from 128 collapses against the unpainted frame's; elsewhere
    it does not change.  On the authors' frames the ratio is below 0.3 in
    every blocked cell and above 0.98 in every free one.

    Parameters
    ----------
    painted, original : ndarray, shape (1080, 1920) or (1080, 1920, 3)
        The painted frame (``src/Images/frame.jpg`` at commit 7feede48) and
        the unpainted one (the same path at commit eab9f361).
    threshold : float, default 0.6

    Returns
    -------
    ndarray of bool, shape (36, 64)
    """
    def grey_cells(image):
        image = np.asarray(image, dtype=float)
        if image.ndim == 3:  # ITU-R 601 luma, as PIL's "L" mode
            image = image[..., :3] @ np.array([0.299, 0.587, 0.114])
        rows, cols = image.shape[0] // STEP_PX, image.shape[1] // STEP_PX
        # The cells' borders carry JPEG ringing from the painted edges.
        cells = image.reshape(rows, STEP_PX, cols, STEP_PX)[:, 3:-3, :, 3:-3]
        return np.abs(cells - 128).mean(axis=(1, 3))

    ratio = grey_cells(painted) / np.maximum(grey_cells(original), 1e-9)
    return ratio < threshold


class Crowd:
    """The authors' pedestrian table: who is in which cell at which step.

    Parameters
    ----------
    steps, rows, cols, ped : ndarray of int
        One entry per annotated point.
    """

    def __init__(self, steps, rows, cols, ped):
        steps, rows, cols, ped = (np.asarray(a, dtype=np.int64) for a in (steps, rows, cols, ped))
        self.n_steps = int(steps.max()) + 1 if len(steps) else 0
        self._occupied = [set() for _ in range(self.n_steps)]
        self._where = [{} for _ in range(self.n_steps)]
        for t, r, c, p in zip(steps.tolist(), rows.tolist(), cols.tolist(), ped.tolist()):
            self._occupied[t].add((r, c))
            self._where[t][p] = (r, c)
        self._empty = frozenset()
        self._arrays = {}

    def occupied(self, t: int):
        """The set of ``(row, col)`` cells holding a point at step ``t``
        (empty outside the recording)."""
        return self._occupied[t] if 0 <= t < self.n_steps else self._empty

    def where(self, t: int) -> dict:
        """Pedestrian id -> cell at step ``t``."""
        return self._where[t] if 0 <= t < self.n_steps else {}

    def pedestrians(self, t: int) -> tuple[np.ndarray, np.ndarray]:
        """Ids (sorted) and ``(row, col)`` cells of :meth:`where` at step ``t``, as
        :meth:`crowdnav.sim.Scene.pedestrians` gives them (for the collision rule)."""
        found = self._arrays.get(t)
        if found is None:
            where = self.where(t)
            ids = np.array(sorted(where), dtype=np.int64)
            cells = np.array([where[p] for p in ids.tolist()], dtype=np.int64).reshape(-1, 2)
            found = self._arrays[t] = (ids, cells)
        return found

    @classmethod
    def from_trajectories(cls, trajectories, cells) -> Crowd:
        """From :class:`crowdnav.data.Trajectories` and the ``(row, col)``
        cell of each of their points; pedestrian ids are the trajectory index."""
        ped = np.repeat(np.arange(len(trajectories)), trajectories.lengths)
        return cls(trajectories.step, cells[:, 0], cells[:, 1], ped)

    @classmethod
    def from_points(cls, points) -> Crowd:
        """From ``(step, row, col[, ped])`` rows (tests build tiny scenes so)."""
        points = np.asarray(points, dtype=np.int64)
        points = points.reshape(len(points), -1) if len(points) else np.zeros((0, 3), np.int64)
        ped = points[:, 3] if points.shape[1] > 3 else np.arange(len(points))
        return cls(points[:, 0], points[:, 1], points[:, 2], ped)


@functools.lru_cache(maxsize=2)
def _load_crowd(home: str) -> Crowd:
    # Raw annotated points only: the authors' table has no interpolated gaps.
    trajectories = load_grand_central(home, min_length=10, fill_gaps="none")
    return Crowd.from_trajectories(trajectories, authors_cells(trajectories))


def authors_cells(trajectories) -> np.ndarray:
    """``(row, col)`` of every point by the authors' mapping,
    ``(int(y / 30), int(x / 30))``."""
    return (trajectories.xy[:, ::-1] / STEP_PX).astype(np.int64)


def load_crowd(data_home=None) -> Crowd:
    """The authors' pedestrian table from the Grand Central annotations.

    Every annotated point of the files with at least 10 points, in cell
    ``(int(y / 30), int(x / 30))`` at step ``frame // 20``; no interpolation
    (x = 1920 falls in column 64, off the grid, as in their table).
    """
    return _load_crowd(str(get_data_home(data_home)))


def episodes(data_home=None) -> pd.DataFrame:
    """The authors' 975 episodes (``gen_paths.npy``), one row each:
    ``start_step, start_row, start_col, goal_row, goal_col, optimal_steps``."""
    return pd.DataFrame(gen_paths(data_home), columns=EPISODE_COLUMNS)


GENERATOR_TRIALS = 2772
"""Candidates the authors' episode generator ran with the Baseline robot
before it had accepted its 1000 episodes."""


def generator_candidates(data_home=None, n: int = GENERATOR_TRIALS) -> pd.DataFrame:
    """The authors' episode generator, replayed up to its planner filter.

    Their generator (``virtual_robot_framework.ipynb`` at commit 6d143ff8 of
    avgaydashenko/cuddly-robot-part-2) seeds the legacy generator with 0 and,
    per candidate, draws start row, start column, goal row, goal column
    (``randint(0, 36)``, ``randint(0, 64)``, twice) and then the start step
    (``randint(0, 2000)``).  It rejects a candidate whose start or goal is a
    static obstacle, or -- a bug, the intended check was the start cell --
    when a pedestrian stands in cell ``(start row, goal row)`` at the start
    step.  Each survivor was then run with the Baseline robot in a
    subprocess killed after 5 s, and only those that finished were kept: the
    975 of :func:`episodes` are a subsequence of these candidates, in order
    (a test checks it).  Their optimal steps are the Chebyshev distance.

    Parameters
    ----------
    data_home : path-like, optional
    n : int, default :data:`GENERATOR_TRIALS`
        How many surviving candidates to return.

    Returns
    -------
    pandas.DataFrame
        The columns of :func:`episodes`, plus ``published``: the index of
        the row in :func:`episodes`, or -1 for a candidate the planner
        filter (or the authors' later removals) dropped.
    """
    crowd, static = load_crowd(data_home), obstacle_grid()
    rs = np.random.RandomState(0)
    rows = []
    while len(rows) < n:
        start_row, start_col, goal_row, goal_col = (rs.randint(0, 36), rs.randint(0, 64),
                                                    rs.randint(0, 36), rs.randint(0, 64))
        step = rs.randint(0, 2000)
        if static[start_row, start_col] or static[goal_row, goal_col]:
            continue
        if (start_row, goal_row) in crowd.occupied(step):  # the authors' check, as written
            continue
        optimal = int(grid.chebyshev((start_row, start_col), (goal_row, goal_col)))
        rows.append((step, start_row, start_col, goal_row, goal_col, optimal))
    out = pd.DataFrame(rows, columns=EPISODE_COLUMNS)
    published_rows = {tuple(r): i for i, r in enumerate(episodes(data_home).to_numpy().tolist())}
    out["published"] = [published_rows.get(tuple(r), -1) for r in out.to_numpy().tolist()]
    return out


def published(data_home=None) -> pd.DataFrame:
    """The authors' ``results.npy``: steps and collisions per robot and episode.

    Returns
    -------
    pandas.DataFrame
        Index ``episode`` (0..974), columns ``(row label, "steps" |
        "collisions")`` for the labels of :data:`ROWS`.
    """
    results = paper_array("results.npy", data_home)
    if results.shape != (2 * len(ROWS), 975):
        raise DataError(f"results.npy: expected shape {(2 * len(ROWS), 975)}, "
                        f"got {results.shape}")
    if (results < 0).any():
        raise DataError("results.npy: negative steps or collisions; run `crowdnav fetch "
                        "--force paper-episodes` for the pinned file")
    columns = pd.MultiIndex.from_product([ROWS, ["steps", "collisions"]])
    out = pd.DataFrame(results.T.astype(np.int64), columns=columns)
    out.index.name = "episode"
    return out


def static_cells() -> list:
    """The blocked cells of :func:`obstacle_grid`, in row-major order: the order
    in which the authors' planner blocks them when it is made."""
    return [tuple(c) for c in np.argwhere(obstacle_grid()).tolist()]


def data_digest(data_home=None) -> str:
    """The annotations' digest and the authors' files' SHA-256: what their loop reads."""
    home = get_data_home(data_home)
    h = hashlib.sha256(load_grand_central(home, min_length=10, fill_gaps="none")
                       .digest.encode())
    for path in sorted((home / "paper-episodes").rglob("*")):
        if path.is_file():
            h.update(path.relative_to(home).as_posix().encode())
            h.update(path.read_bytes())
    return h.hexdigest()
