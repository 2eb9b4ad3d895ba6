"""The paper's baseline prediction (section IV-A-1)."""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from crowdnav import grid
from crowdnav.features import N_FUTURE, check_past
from crowdnav.predictors.base import PACKED_BYTES, Predictor, pack, present_at_steps


class Baseline(Predictor):
    """"A pedestrian can move into any neighbouring grid square in a time step."

    The occupancy forecast marks the block of ``(2 radius + 1)^2`` cells
    around each pedestrian's current cell.  With ``grow=False`` (the
    default) the same block is marked at every step of the horizon, so with
    the policy's ``horizon=1`` it is exactly the paper's next-step 3x3 block;
    ``grow=True`` widens it by ``radius`` cells per step, the reachable set
    of a pedestrian walking at most ``radius`` cells a step.

    As a point forecast it predicts the constant position, the reference of
    the skill score.
    """

    name = "Baseline"

    def __init__(self, radius: int = 1, grow: bool = False):
        if int(radius) != radius or radius < 0:
            raise ValueError(f"radius must be a non-negative integer, got {radius!r}")
        self.radius = int(radius)
        self.grow = bool(grow)

    def predict(self, past, ped_id=None, step=None) -> np.ndarray:
        past = check_past(past)
        return np.repeat(past[:, -1:], N_FUTURE, axis=1)

    def occupancy_table(self, scene, steps) -> np.ndarray | None:
        """:meth:`occupancy` of every step of ``steps`` in one vectorised pass.

        The blocks are the Chebyshev dilation of each step's occupied cells,
        clipped to the grid (what ``binary_dilation`` with a 3x3 square and
        ``radius`` iterations gives): a maximum over shifted copies, one
        along the columns and one along the rows, for all steps at once.
        """
        if type(self).occupancy is not Baseline.occupancy:
            return None  # a subclass forecasts otherwise
        steps = np.asarray(steps, dtype=np.int64)
        index, _, row = present_at_steps(scene.trajectories, steps)
        current = scene.trajectories.xy[row]
        if not np.isfinite(current).all():
            raise ValueError("histories contain NaN or infinite positions")
        cells = grid.px_to_cell(current)
        now = np.zeros((len(steps), *grid.SHAPE), dtype=bool)
        now[index, cells[:, 0], cells[:, 1]] = True
        if not self.grow:
            return np.tile(pack(_dilate(now, self.radius)), N_FUTURE)
        out = np.zeros((len(steps), PACKED_BYTES), dtype=np.uint8)
        width = PACKED_BYTES // N_FUTURE
        for k in range(N_FUTURE):
            out[:, k * width:(k + 1) * width] = pack(_dilate(now, self.radius * (k + 1)))
        return out

    def occupancy(self, past, ped_id=None, step=None) -> np.ndarray:
        past = check_past(past)
        cells = grid.px_to_cell(past[:, -1])
        occupied = np.zeros((N_FUTURE, *grid.SHAPE), dtype=bool)
        for k in range(N_FUTURE):
            r = self.radius * (k + 1) if self.grow else self.radius
            marks = np.zeros(grid.SHAPE, dtype=bool)
            marks[cells[:, 0], cells[:, 1]] = True
            if r:
                marks = ndimage.binary_dilation(marks, structure=np.ones((3, 3)), iterations=r)
            occupied[k] = marks
        return occupied


def _dilate(masks, radius: int) -> np.ndarray:
    """Mark every cell within Chebyshev ``radius`` of a marked one, ``(m, 36, 64)``."""
    radius = min(int(radius), max(grid.SHAPE))
    cols = masks.copy()
    for s in range(1, radius + 1):
        cols[..., s:] |= masks[..., :-s]
        cols[..., :-s] |= masks[..., s:]
    out = cols.copy()
    for s in range(1, radius + 1):
        out[..., s:, :] |= cols[..., :-s, :]
        out[..., :-s, :] |= cols[..., s:, :]
    return out
