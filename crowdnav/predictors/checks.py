"""The predictor contract as one check, in the manner of scikit-learn's ``check_estimator``.

:func:`check_forecaster` asks a forecaster (a predictor of your own, or one
of crowdnav's) everything the evaluator and the policies rely on, and raises
an ``AssertionError`` saying which promise is broken.  The tests run it on
every predictor; run it on yours before you evaluate it.
"""

from __future__ import annotations

import numpy as np

from crowdnav import grid
from crowdnav.features import N_FUTURE, scene_history
from crowdnav.predictors.base import (
    ExtensionError,
    Forecaster,
    ForecastError,
    Predictor,
    ask,
    check_forecast,
    check_occupancy,
    clone,
)

__all__ = ["check_forecaster", "check_params"]


def _same(a, b) -> bool:
    if a is b:
        return True
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.array_equal(a, b)
    return type(a) is type(b) and a == b


def check_params(forecaster: Forecaster) -> None:
    """``__init__``'s parameters, read by ``get_params``, come back unchanged from
    ``set_params`` and from :func:`~crowdnav.predictors.clone`."""
    who = type(forecaster).__name__
    params = forecaster.get_params()
    copy = clone(forecaster)
    assert type(copy) is type(forecaster) and copy is not forecaster, f"clone of {who}"
    for name, value in copy.get_params().items():
        assert _same(value, params[name]), (
            f"{who}(**get_params()) changes {name}: {params[name]!r} -> {value!r}; keep each "
            "parameter as the attribute of the same name, as given")
    assert forecaster.set_params(**params) is forecaster, f"{who}.set_params must return self"
    for name, value in forecaster.get_params().items():
        assert _same(value, params[name]), f"{who}.set_params(**get_params()) changes {name}"
    assert repr(forecaster).startswith(f"{who}("), f"repr of {who}: {forecaster!r}"


def check_forecaster(forecaster: Forecaster, trajectories, step: int | None = None) -> None:
    """Check ``forecaster`` against the contract of
    :class:`~crowdnav.predictors.base.Forecaster` (and of
    :class:`~crowdnav.predictors.Predictor`, when it is one).

    Parameters
    ----------
    forecaster : Forecaster
        Fitted or not; it is fitted on ``trajectories`` here when it
        ``needs_fit``.
    trajectories : crowdnav.data.Trajectories
        A small recording: the forecaster is fitted on it and asked about
        ``step``.
    step : int, optional
        A step with pedestrians present; the middle of the recording by default.

    Raises
    ------
    AssertionError
        Naming the forecaster and the promise it breaks: among them, a
        forecast whose first step lies far from the pedestrians for most of
        them (wrong units, off the frame:
        :func:`~crowdnav.predictors.base.check_first_step`), an input array
        changed in place (they are handed read-only), ``sys.exit`` or an
        exception at the call.
    """
    who = type(forecaster).__name__
    assert isinstance(forecaster, Forecaster), f"{who} is not a crowdnav Forecaster"
    check_params(forecaster)
    assert isinstance(forecaster.name, str) and forecaster.name, f"{who}.name"
    assert isinstance(forecaster.uses_history, bool), f"{who}.uses_history must be a bool"
    if forecaster.needs_fit:
        assert forecaster.fit(trajectories) is forecaster, f"{who}.fit must return self"
    for rng in (np.random.default_rng(0), None):
        assert forecaster.reset(rng) is None, f"{who}.reset(rng) returns nothing"
    if step is None:
        step = int(np.median(trajectories.step))
    ids, past = scene_history(trajectories, step)
    assert len(ids), f"no pedestrian at step {step} to ask {who} about"
    current = past[:, -1].copy()
    if not forecaster.uses_history:
        ids = past = None
    try:  # asked as the evaluation asks: read-only arrays, its sys.exit reported
        occupied = check_occupancy(forecaster, step, ask(forecaster, "occupancy", past, ids,
                                                         step))
        assert occupied.shape == (N_FUTURE, *grid.SHAPE)
        if isinstance(forecaster, Predictor):
            future = check_forecast(forecaster, step, ask(forecaster, "predict", past, ids, step),
                                    len(ids), current=current)
            assert np.isfinite(future[:, 0]).all() or forecaster.may_vanish, (
                f"{who}.predict gives NaN for someone present at t+1")
            empty = ask(forecaster, "predict", np.empty((0, 5, 2)), np.empty(0, np.int64), step)
            assert np.shape(empty) == (0, N_FUTURE, 2), (
                f"{who}.predict of nobody: {np.shape(empty)}")
    except (ForecastError, ExtensionError) as err:
        raise AssertionError(f"{who}: {err}") from err
