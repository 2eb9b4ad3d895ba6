"""The paper's baseline prediction (section IV-A-1)."""

from __future__ import annotations

import numpy as np

from crowdnav import grid
from crowdnav.features import N_FUTURE, _check_past
from crowdnav.predictors.base import Predictor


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
        self._params = {"radius": self.radius, "grow": self.grow}

    def predict(self, past, ped_id=None, step=None) -> np.ndarray:
        past = _check_past(past)
        return np.repeat(past[:, -1:], N_FUTURE, axis=1)

    def occupancy(self, past, ped_id=None, step=None) -> np.ndarray:
        past = _check_past(past)
        cells = grid.px_to_cell(past[:, -1])
        occupied = np.zeros((N_FUTURE, *grid.SHAPE), dtype=bool)
        for k in range(N_FUTURE):
            r = self.radius * (k + 1) if self.grow else self.radius
            marks = np.zeros(grid.SHAPE, dtype=bool)
            marks[cells[:, 0], cells[:, 1]] = True
            if r:
                from scipy import ndimage

                marks = ndimage.binary_dilation(marks, structure=np.ones((3, 3)), iterations=r)
            occupied[k] = marks
        return occupied
