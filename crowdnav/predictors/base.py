"""The shared predictor interface and the default occupancy forecast."""

from __future__ import annotations

import numpy as np
from sklearn.exceptions import NotFittedError as _SklearnNotFitted

from crowdnav import grid
from crowdnav.features import N_FUTURE, _check_past

__all__ = ["NotFittedError", "Predictor", "occupancy_from_paths"]


class NotFittedError(_SklearnNotFitted):
    """``predict`` was called on a predictor that needs ``fit`` first."""


def occupancy_from_paths(current, future) -> np.ndarray:
    """Rasterise predicted paths into a ``(5, 36, 64)`` occupancy forecast.

    Step ``k`` marks the cells of the segment from the position at ``k - 1``
    (the current one for ``k = 1``) to the position at ``k``, without its
    start cell unless the pedestrian stays in it: a jump of two cells marks
    the cell in between and the one it lands in, not the one it left.
    Positions that are NaN (a pedestrian gone from the scene) mark nothing.

    Parameters
    ----------
    current : array_like, shape (n, 2)
        px positions now.
    future : array_like, shape (n, 5, 2)
        px positions at ``t+1 .. t+5``.
    """
    current = np.asarray(current, dtype=np.float64).reshape(-1, 2)
    future = np.asarray(future, dtype=np.float64).reshape(-1, N_FUTURE, 2)
    occupied = np.zeros((N_FUTURE, *grid.SHAPE), dtype=bool)
    points = np.concatenate([current[:, None], future], axis=1)  # (n, 6, 2)
    valid = np.isfinite(points).all(axis=2)
    cells = grid.px_to_cell(np.where(valid[..., None], points, 0.0))
    for k in range(1, N_FUTURE + 1):
        ok = valid[:, k] & valid[:, k - 1]
        seg, path = grid.rasterise_segments(cells[ok, k - 1], cells[ok, k])
        first = np.r_[True, seg[1:] != seg[:-1]]
        single = np.bincount(seg, minlength=int(ok.sum())) == 1
        keep = ~first | single[seg]
        occupied[k - 1, path[keep, 0], path[keep, 1]] = True
        # A pedestrian who (re)appears at k without a position at k-1 still occupies its cell.
        fresh = valid[:, k] & ~valid[:, k - 1]
        occupied[k - 1, cells[fresh, k, 0], cells[fresh, k, 1]] = True
    return occupied


class Predictor:
    """Base class: forecast the next 5 positions of the pedestrians in a scene.

    Subclasses implement :meth:`predict`; :meth:`fit` defaults to learning
    nothing and :meth:`occupancy` to rasterising the predicted paths.

    All methods take the pedestrians present at one step ``t``:

    past : array_like, shape (n, 5, 2)
        px positions at ``t-4 .. t``, oldest first, padded at the front by
        repeating the earliest for pedestrians seen less than 5 steps
        (:func:`crowdnav.features.scene_history` builds it).
    ped_id : array_like of int, shape (n,), optional
        Who they are (only :class:`~crowdnav.predictors.Perfect` needs it).
    step : int, optional
        The current step ``t`` (likewise).
    """

    name = "predictor"
    needs_fit = False

    def fit(self, trajectories) -> Predictor:
        """Learn from :class:`crowdnav.data.Trajectories`; returns ``self``."""
        self._fitted = True
        return self

    def _check_fitted(self) -> None:
        if self.needs_fit and not getattr(self, "_fitted", False):
            raise NotFittedError(
                f"{type(self).__name__} is not fitted yet; call fit(trajectories) first"
            )

    def reset(self, rng=None) -> None:
        """Called by a policy at the start of every episode with that episode's
        :class:`numpy.random.Generator`; a stochastic predictor draws from it.
        The default does nothing."""

    def predict(self, past, ped_id=None, step=None) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def occupancy(self, past, ped_id=None, step=None) -> np.ndarray:
        """Cells predicted occupied at ``t+1 .. t+5``, shape ``(5, 36, 64)``."""
        past = _check_past(past)
        return occupancy_from_paths(past[:, -1], self.predict(past, ped_id=ped_id, step=step))

    def __repr__(self) -> str:
        params = getattr(self, "_params", {})
        return f"{type(self).__name__}({', '.join(f'{k}={v!r}' for k, v in params.items())})"
