"""Perfect prediction: the recorded future (paper, Table I, "Perfect prediction")."""

from __future__ import annotations

import numpy as np

from crowdnav import grid
from crowdnav.features import N_FUTURE, check_past
from crowdnav.predictors.base import PACKED_BYTES, Predictor, occupancy_from_paths


class Perfect(Predictor):
    """Look the future up in the recording.

    ``fit`` takes the trajectories being replayed (gap-filled); ``predict``
    needs ``ped_id`` and ``step``.  A pedestrian who leaves the scene before
    ``t+5`` gets NaN for the steps after it left, so its occupancy stops
    there too.

    :meth:`occupancy` knows the whole recorded future: it also marks the
    people who *enter* the scene within the horizon, whom no history-based
    predictor can see coming.  That is what makes it the upper bound of
    Table I: with it, D* Lite never steps into a cell that will be occupied.
    """

    name = "Perfect"
    may_vanish = True  # NaN after a pedestrian leaves: it is no longer anywhere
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
        past = check_past(past)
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

    def occupancy_table(self, scene, steps) -> np.ndarray | None:
        """:meth:`occupancy` of every step of ``steps`` in one pass over the recording.

        Layer ``k`` of the forecast at ``t`` marks what happens between steps
        ``t+k-1`` and ``t+k``: each pedestrian present at both marks the
        segment it walks (without the cell it left, unless it stays), each
        one who first appears at ``t+k`` its cell.  That depends on ``t+k``
        alone, so every transition of the recording is rasterised once and
        the forecast at ``t`` is the transitions ``t+1 .. t+5`` side by side.
        The future is the fitted recording's: ``scene`` lends its table of taken
        cells when it replays that recording.
        """
        if type(self).occupancy is not Perfect.occupancy:
            return None  # a subclass forecasts otherwise
        self._check_fitted()
        steps = np.asarray(steps, dtype=np.int64)
        if len(steps) == 0:
            return np.zeros((0, PACKED_BYTES), dtype=np.uint8)
        t = self._trajectories
        lo, hi = int(steps[0]) + 1, int(steps[-1]) + N_FUTURE + 1  # transitions lo .. hi-1
        n_cells = grid.N_ROWS * grid.N_COLS
        # Every pedestrian marks its own cell at each step: an arrival its first
        # cell, a walk the cell its segment ends in (someone who stays, a segment
        # of one cell, that cell too).  That is the scene's table of taken cells
        # when the scene replays the fitted recording (the simulator builds it
        # anyway).  Only a jump of two cells or more marks more: the cells in
        # between.
        marks = np.zeros((hi - lo, n_cells), dtype=bool)
        if scene is not None and getattr(scene, "trajectories", None) is t:
            marks[:max(0, min(hi, t.n_steps) - lo)] = scene._taken[lo:hi]
        else:
            rows = np.flatnonzero((t.step >= lo) & (t.step < hi))
            marks[t.step[rows] - lo, t.cells[rows, 0] * grid.N_COLS + t.cells[rows, 1]] = True
        cells = t.cells
        # Gap-filled (fit checks it): the row before a non-first row is the same
        # pedestrian one step earlier.
        moved = np.maximum(np.abs(np.diff(cells[:, 0])), np.abs(np.diff(cells[:, 1])))
        jumps = 1 + np.flatnonzero((moved > 1) & (t.row_trajectory[1:] == t.row_trajectory[:-1]))
        jumps = jumps[(t.step[jumps] >= lo) & (t.step[jumps] < hi)]
        seg, path = grid.rasterise_segments(cells[jumps - 1], cells[jumps])
        if len(seg):
            inside = np.r_[False, seg[1:] == seg[:-1]]  # not the cell left (the end is marked)
            marks[t.step[jumps][seg[inside]] - lo, path[inside, 0] * grid.N_COLS
                  + path[inside, 1]] = True
        packed = np.packbits(marks, axis=1)  # 288 bytes a layer
        layers = (steps - steps[0])[:, None] + np.arange(N_FUTURE)
        return packed[layers].reshape(len(steps), PACKED_BYTES)

    def occupancy(self, past, ped_id=None, step=None) -> np.ndarray:
        """Every recorded pedestrian's cells at ``step+1 .. step+5``, arrivals included."""
        self._check_fitted()
        check_past(past)
        if step is None:
            raise ValueError("Perfect.occupancy needs the step to look the future up")
        t = self._trajectories
        rows = t.rows_at(int(step))
        arrivals = [t.rows_at(int(step) + k) for k in range(1, N_FUTURE + 1)]
        new = np.concatenate(arrivals)
        new = new[t.step[new] == t.first_step[t.row_trajectory[new]]]  # first appearance
        owners = np.unique(np.concatenate([t.row_trajectory[rows], t.row_trajectory[new]]))
        if len(owners) == 0:
            return np.zeros((N_FUTURE, *grid.SHAPE), dtype=bool)
        target = int(step) + np.arange(0, N_FUTURE + 1)
        first, last = t.first_step[owners, None], t.last_step[owners, None]
        present = (target >= first) & (target <= last)
        index = t.offsets[owners, None] + np.clip(target - first, 0, None)
        xy = t.xy[np.where(present, index, 0)]
        xy[~present] = np.nan
        return occupancy_from_paths(xy[:, 0], xy[:, 1:])
