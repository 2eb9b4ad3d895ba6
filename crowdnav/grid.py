"""The 64x36 grid of 30 px cells laid over the Grand Central frame (paper, Fig. 2).

Cells are addressed ``(row, col)`` everywhere, with ``row = floor(y / 30)``
and ``col = floor(x / 30)``.  The robot moves one of the nine :data:`MOVES`
per step, so the natural distance on this grid is Chebyshev's: the number of
king moves between two cells, which is also the number of steps of the
shortest unobstructed path.

The walkable mask stands in for the walls and the information booth, which
the annotations do not contain: a cell is walkable when enough distinct
pedestrians crossed it during the recording (:func:`walkable_mask`).
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

__all__ = [
    "CELL_PX",
    "HEIGHT_PX",
    "MOVES",
    "N_COLS",
    "N_ROWS",
    "SHAPE",
    "WIDTH_PX",
    "cell_center_px",
    "chebyshev",
    "in_bounds",
    "mask_from_counts",
    "neighbours",
    "px_to_cell",
    "rasterise_segment",
    "rasterise_segments",
    "visit_counts",
    "walkable_mask",
]

WIDTH_PX, HEIGHT_PX = 1920, 1080
CELL_PX = 30
N_COLS, N_ROWS = WIDTH_PX // CELL_PX, HEIGHT_PX // CELL_PX
SHAPE = (N_ROWS, N_COLS)
"""Array shape of a grid map: ``(36, 64)``."""

MOVES = np.array(
    [(0, 0), (-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1)],
    dtype=np.int64,
)
"""The nine grid actions as ``(d_row, d_col)``: action 0 stays, then the
eight neighbours clockwise from north (up in the image)."""

DEFAULT_MIN_VISITORS = 5
"""Default walkable threshold; notebook 01 shows the trade-off behind it."""


def px_to_cell(xy) -> np.ndarray:
    """Pixel positions ``(..., 2)`` as ``(x, y)`` to cells ``(..., 2)`` as ``(row, col)``.

    Points on the far border (``x == 1920`` or ``y == 1080``, which the
    annotations contain) belong to the last row or column.
    """
    xy = np.asarray(xy, dtype=np.float64)
    col = np.clip(np.floor(xy[..., 0] / CELL_PX), 0, N_COLS - 1)
    row = np.clip(np.floor(xy[..., 1] / CELL_PX), 0, N_ROWS - 1)
    return np.stack([row, col], axis=-1).astype(np.int64)


def cell_center_px(cells) -> np.ndarray:
    """Cells ``(..., 2)`` as ``(row, col)`` to their centres ``(..., 2)`` as ``(x, y)`` px."""
    cells = np.asarray(cells)
    return np.stack(
        [(cells[..., 1] + 0.5) * CELL_PX, (cells[..., 0] + 0.5) * CELL_PX], axis=-1
    ).astype(np.float64)


def in_bounds(cells) -> np.ndarray:
    """Whether each ``(row, col)`` lies on the grid."""
    cells = np.asarray(cells)
    r, c = cells[..., 0], cells[..., 1]
    return (r >= 0) & (r < N_ROWS) & (c >= 0) & (c < N_COLS)


def chebyshev(a, b) -> np.ndarray:
    """Chebyshev (king-move) distance between cells, broadcasting."""
    d = np.abs(np.asarray(a) - np.asarray(b))
    return np.max(d, axis=-1)


def neighbours(cell, walkable: np.ndarray | None = None) -> np.ndarray:
    """The cells reachable by one non-stay move from ``cell``, in :data:`MOVES` order,
    on the grid and (if ``walkable`` is given) walkable."""
    out = np.asarray(cell) + MOVES[1:]
    rows, cols = SHAPE if walkable is None else np.shape(walkable)
    out = out[(out[:, 0] >= 0) & (out[:, 0] < rows) & (out[:, 1] >= 0) & (out[:, 1] < cols)]
    if walkable is not None:
        out = out[walkable[out[:, 0], out[:, 1]]]
    return out


def rasterise_segment(a, b) -> np.ndarray:
    """The 8-connected chain of cells from ``a`` to ``b`` inclusive.

    It has ``chebyshev(a, b) + 1`` cells, one per king move, so a pedestrian
    who jumps two cells in one step also marks the cell in between.  The
    minor coordinate is rounded half up, which makes the chain deterministic.
    """
    return rasterise_segments(np.asarray(a)[None], np.asarray(b)[None])[1]


def rasterise_segments(starts, ends) -> tuple[np.ndarray, np.ndarray]:
    """Rasterise many segments at once.

    Parameters
    ----------
    starts, ends : array_like of int, shape (n, 2)
        ``(row, col)`` end points.

    Returns
    -------
    segment : ndarray of int, shape (m,)
        For each output cell, the index of its segment.
    cells : ndarray of int, shape (m, 2)
        The cells, segment by segment, each from start to end.
    """
    starts = np.asarray(starts, dtype=np.int64).reshape(-1, 2)
    ends = np.asarray(ends, dtype=np.int64).reshape(-1, 2)
    delta = ends - starts
    n = np.max(np.abs(delta), axis=1)
    counts = n + 1
    segment = np.repeat(np.arange(len(starts)), counts)
    k = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    frac = np.divide(k, n[segment], out=np.zeros(len(k)), where=n[segment] > 0)
    cells = starts[segment] + np.floor(frac[:, None] * delta[segment] + 0.5).astype(np.int64)
    return segment, cells


def visit_counts(trajectories, distinct: bool = True) -> np.ndarray:
    """How often each cell was walked through, shape ``(36, 64)``.

    Consecutive positions of every pedestrian are joined by
    :func:`rasterise_segments`, so fast walkers leave no holes.

    Parameters
    ----------
    trajectories : crowdnav.data.Trajectories
    distinct : bool, default True
        Count distinct pedestrians per cell (robust to someone standing in
        one place for minutes).  With False every step-to-step move counts
        once in each cell it crosses, so standing still for ``n`` steps
        counts ``n - 1`` times.
    """
    cells = trajectories.cells
    owner = trajectories.row_trajectory
    same = owner[1:] == owner[:-1]
    seg, path = rasterise_segments(cells[:-1][same], cells[1:][same])
    who = owner[:-1][same][seg]
    # Single-point trajectories have no segment; count their one cell too.
    lone = np.flatnonzero(trajectories.lengths == 1)
    path = np.concatenate([path, cells[trajectories.offsets[lone]]])
    who = np.concatenate([who, lone])
    flat = path[:, 0] * N_COLS + path[:, 1]
    if distinct:
        # One count per (pedestrian, cell).  A sort and a comparison with the
        # neighbour: np.unique's hash table took 1.7 s here for 0.7 million
        # keys, the sort 0.05 s, for the same set.
        keys = np.sort(who * (N_ROWS * N_COLS) + flat)
        flat = keys[np.r_[True, keys[1:] != keys[:-1]]] % (N_ROWS * N_COLS)
    return np.bincount(flat, minlength=N_ROWS * N_COLS).reshape(SHAPE)


def walkable_mask(
    trajectories, min_visitors: int = DEFAULT_MIN_VISITORS, largest_component: bool = True
) -> np.ndarray:
    """Cells the robot may enter, shape ``(36, 64)``, bool.

    Parameters
    ----------
    trajectories : crowdnav.data.Trajectories
    min_visitors : int, default :data:`DEFAULT_MIN_VISITORS`
        A cell is walkable when at least this many distinct pedestrians
        crossed it.
    largest_component : bool, default True
        Keep only the largest 8-connected walkable region, so that every
        walkable goal can be reached from every walkable start.
    """
    return mask_from_counts(visit_counts(trajectories), min_visitors, largest_component)


def mask_from_counts(counts, min_visitors: int = DEFAULT_MIN_VISITORS,
                     largest_component: bool = True) -> np.ndarray:
    """:func:`walkable_mask` from :func:`visit_counts` already computed (a sweep
    over thresholds counts the visits once)."""
    if min_visitors < 1:
        raise ValueError(f"min_visitors must be at least 1, got {min_visitors}")
    mask = np.asarray(counts) >= min_visitors
    if largest_component and mask.any():
        labels, n = ndimage.label(mask, structure=np.ones((3, 3)))
        sizes = np.bincount(labels.ravel())[1:]
        mask = labels == (1 + int(np.argmax(sizes)))
    return mask
