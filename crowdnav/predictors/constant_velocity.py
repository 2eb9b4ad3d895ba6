"""Constant velocity: not in the paper, a known strong baseline for
pedestrian prediction (e.g. Schöller et al., "What the constant velocity
model can teach us about pedestrian motion prediction", RA-L 2020)."""

from __future__ import annotations

import numpy as np

from crowdnav.features import N_FUTURE, check_past
from crowdnav.predictors.base import Predictor


class ConstantVelocity(Predictor):
    """Keep walking with the last observed step: ``x_{t+k} = x_t + k (x_t - x_{t-1})``.

    A pedestrian with one point of history (padded) has zero velocity and
    is predicted to stand still.
    """

    name = "ConstantVelocity"
    rowwise = True
    """Each forecast is its pedestrian's last step extended: the evaluator's
    table of all steps is one vectorised pass (:meth:`Predictor.occupancy_table`)."""

    def predict(self, past, ped_id=None, step=None) -> np.ndarray:
        past = check_past(past)
        velocity = past[:, -1] - past[:, -2]
        k = np.arange(1, N_FUTURE + 1)[None, :, None]
        return past[:, -1:, :] + k * velocity[:, None, :]
