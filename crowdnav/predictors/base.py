"""The shared predictor interface and the default occupancy forecast."""

from __future__ import annotations

import numpy as np
from sklearn.exceptions import NotFittedError as _SklearnNotFitted

from crowdnav import grid
from crowdnav.features import N_FUTURE, _check_past

__all__ = ["ForecastError", "NotFittedError", "Predictor", "check_forecast", "check_occupancy",
           "occupancy_from_paths"]


class NotFittedError(_SklearnNotFitted):
    """``predict`` was called on a predictor that needs ``fit`` first."""


class ForecastError(ValueError):
    """A predictor returned a forecast that is not one (wrong shape, not
    finite).  The message names the predictor and the step."""


def _who(predictor) -> str:
    return getattr(predictor, "name", None) or type(predictor).__name__


def check_forecast(predictor, step, future, n: int) -> np.ndarray:
    """``predict``'s answer for ``n`` pedestrians at ``step``, checked where it
    enters the evaluation.

    A forecast must be ``(n, 5, 2)`` px positions, finite.  Positions off the
    frame are allowed: extrapolating a glitch in the annotations takes
    :class:`~crowdnav.predictors.ConstantVelocity` to ``y = -1230`` px at step
    4870, and such a position marks the border cell, as it always has.  NaN
    is accepted only from a predictor that declares ``may_vanish = True``
    (:class:`~crowdnav.predictors.Perfect`: a pedestrian who leaves the
    scene, or is not seen at some step), for both coordinates of a position
    at once.  Anything else would be read silently: NaN marks no cell (the
    run looks like ``--predictor none``), a transposed array reshapes into
    other positions.

    Returns
    -------
    ndarray of float64, shape (n, 5, 2)

    Raises
    ------
    ForecastError
        Naming the predictor, the step and what is wrong.
    """
    at = f"predictor {_who(predictor)!r} at step {_steps(step)}"
    try:
        future = np.asarray(future, dtype=np.float64)
    except (TypeError, ValueError):
        raise ForecastError(f"{at}: predict() returned {type(future).__name__}, not an array "
                            f"of positions ({n}, {N_FUTURE}, 2)") from None
    if future.shape != (n, N_FUTURE, 2):
        raise ForecastError(f"{at}: predict() returned shape {future.shape}, expected "
                            f"({n}, {N_FUTURE}, 2) (pedestrians, steps t+1..t+5, x y px)")
    if np.isinf(future).any():
        raise ForecastError(f"{at}: predict() returned infinite positions")
    gone = np.isnan(future)
    if gone.any():
        if not getattr(predictor, "may_vanish", False):
            raise ForecastError(f"{at}: predict() returned NaN positions; a forecast must be "
                                "finite (set may_vanish = True only for a predictor that "
                                "knows when a pedestrian leaves)")
        if (gone.any(axis=2) != gone.all(axis=2)).any():
            raise ForecastError(f"{at}: predict() returned NaN for one coordinate of a "
                                "position; NaN means the pedestrian is nowhere (both x and y)")
    return future


def check_occupancy(predictor, step, occupied) -> np.ndarray:
    """``occupancy``'s answer at ``step``, checked: ``(5, 36, 64)`` booleans
    (or 0/1 numbers).  Probabilities would be read as "occupied" wherever
    they are not zero.

    Raises
    ------
    ForecastError
        Naming the predictor and the step.
    """
    at = f"predictor {_who(predictor)!r} at step {_steps(step)}"
    shape = (N_FUTURE, *grid.SHAPE)
    if not isinstance(occupied, np.ndarray):
        try:
            occupied = np.asarray(occupied)
        except (TypeError, ValueError):
            occupied = np.asarray(None)
    if occupied.shape != shape:
        raise ForecastError(f"{at}: occupancy() returned {type(occupied).__name__} of shape "
                            f"{occupied.shape}, expected {shape} booleans (t+1..t+5, rows, "
                            "columns)")
    if occupied.dtype != bool:
        if occupied.dtype.kind not in "biuf" or not np.isin(occupied, (0, 1)).all():
            raise ForecastError(f"{at}: occupancy() returned {occupied.dtype} values other "
                                "than 0 and 1; it must be booleans (threshold probabilities "
                                "yourself)")
        occupied = occupied.astype(bool)
    return occupied


def _steps(step) -> str:
    if np.ndim(step) == 0:
        return str(step)
    step = np.asarray(step)
    return f"{step.min()}..{step.max()}" if step.size else "?"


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
    may_vanish = False
    """Whether :meth:`predict` may return NaN for a pedestrian who leaves the
    scene (see :func:`check_forecast`)."""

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
        future = check_forecast(self, step, self.predict(past, ped_id=ped_id, step=step), len(past))
        return occupancy_from_paths(past[:, -1], future)

    def __repr__(self) -> str:
        params = getattr(self, "_params", {})
        return f"{type(self).__name__}({', '.join(f'{k}={v!r}' for k, v in params.items())})"
