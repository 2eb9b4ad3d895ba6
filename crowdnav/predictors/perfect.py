"""Perfect prediction: the recorded future (paper, Table I, "Perfect prediction")."""

from __future__ import annotations

import numpy as np

from crowdnav.features import N_FUTURE, _check_past
from crowdnav.predictors.base import Predictor


class Perfect(Predictor):
    """Look the future up in the recording.

    ``fit`` takes the trajectories being replayed (gap-filled); ``predict``
    needs ``ped_id`` and ``step``.  A pedestrian who leaves the scene before
    ``t+5`` gets NaN for the steps after it left, so its occupancy stops
    there too.
    """

    name = "Perfect"
    needs_fit = True

    def fit(self, trajectories) -> Perfect:
        order = np.argsort(trajectories.ped_id, kind="stable")
        if len(order) > 1 and (np.diff(trajectories.ped_id[order]) == 0).any():
            raise ValueError("Perfect.fit needs one trajectory per pedestrian id")
        same = trajectories.row_trajectory[1:] == trajectories.row_trajectory[:-1]
        if not (np.diff(trajectories.step)[same] == 1).all():
            raise ValueError("Perfect.fit needs gap-filled trajectories (fill_gaps='linear')")
        self._trajectories = trajectories
        self._order = order
        self._sorted_ids = trajectories.ped_id[order]
        self._fitted = True
        return self

    def predict(self, past, ped_id=None, step=None) -> np.ndarray:
        self._check_fitted()
        past = _check_past(past)
        if ped_id is None or step is None:
            raise ValueError("Perfect.predict needs ped_id and step to look the future up")
        ped_id = np.asarray(ped_id, dtype=np.int64).reshape(-1)
        steps = np.broadcast_to(np.asarray(step, dtype=np.int64), ped_id.shape)
        if len(ped_id) != len(past):
            raise ValueError(f"{len(ped_id)} ped_id for {len(past)} histories")
        t = self._trajectories
        where = np.searchsorted(self._sorted_ids, ped_id)
        known = (where < len(self._sorted_ids)) & (
            self._sorted_ids[np.minimum(where, len(self._sorted_ids) - 1)] == ped_id
        )
        if not known.all():
            raise ValueError(f"pedestrians {ped_id[~known][:5].tolist()} are not in the recording")
        index = self._order[where]
        target = steps[:, None] + np.arange(1, N_FUTURE + 1)
        present = (target >= t.first_step[index, None]) & (target <= t.last_step[index, None])
        rows = t.offsets[index, None] + (target - t.first_step[index, None])
        rows = np.where(present, rows, 0)
        out = t.xy[rows]
        out[~present] = np.nan
        return out
