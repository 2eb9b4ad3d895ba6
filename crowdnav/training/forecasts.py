"""The forecasts an RL robot sees: out of fold in training, the time split's at test time.

A robot that plans on a predictor's forecasts (D* Lite + RandomForest) is
compared fairly with a learned robot only when the learned one sees the same
forecasts.  But a forest asked about the steps it was fitted on forecasts
better than it ever will on new steps, and a policy trained on such
forecasts learns to trust them too much.  So, in training, each step's
forecast comes from a forest that never saw that step: the training window
is cut into :data:`N_BLOCKS` time blocks, and the steps of each block are
forecast by a forest fitted on the trajectories of the other blocks (the
out-of-fold predictions of stacking, Wolpert 1992).  Steps past the training
window (an episode that starts near its end runs on into validation) are
forecast by the time split's forest, which was fitted on the training window
alone and so has not seen them either.  At validation and test time the
robot sees the time split's forest, as D* Lite + RandomForest does.

Constant velocity is causal and fitted on nothing: its forecasts are the
same in training and at test time.

Any :class:`~crowdnav.predictors.base.Forecaster` plugs in through
:data:`FORECASTS`: a name, a builder of the test-time forecaster, and one of
the training table.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from crowdnav import cache, data, features, forests, splits
from crowdnav.policies.forecast_grid import load_policy, saved_metadata
from crowdnav.predictors import ConstantVelocity, RandomForest
from crowdnav.predictors.precomputed import Precomputed, precompute
from crowdnav.training.manifest import text_digest

__all__ = ["FORECASTS", "N_BLOCKS", "Forecast", "load_robot", "out_of_fold_table",
           "outside_block", "test_forecaster", "training_table"]

N_BLOCKS = 3
"""Time blocks of the training window for the out-of-fold forests."""


def _forest_params(digest: str) -> dict:
    """The recorded search's best forest parameters (notebook 03's)."""
    table = forests._recorded(False, 0, digest)
    if table is None:
        raise ValueError("no recorded random-forest search for these data: run "
                         "crowdnav.forests.record_tuning() first")
    return forests.best_params(table, forests.SCALES[False]["grid"])


def _time_split_forest(data_home=None):
    """The time split's forest, as notebooks 03-05 fit it (loaded from the model
    cache when it is there)."""
    trajectories = data.load_grand_central(data_home)
    annotated = data.load_grand_central(data_home, min_length=1, fill_gaps="none")
    split = forests.split_protocols(trajectories, annotated)["time split"]
    train = forests.windows_of(trajectories, split, "train", None)
    return forests.fitted_forest("time split", train, _forest_params(trajectories.digest),
                                 digest=trajectories.digest)


def _constant_velocity(data_home=None):
    return ConstantVelocity()


def _cv_table(scene, steps, data_home=None):
    return precompute(ConstantVelocity(), scene, steps)


def out_of_fold_table(scene, steps, data_home=None, n_blocks: int = N_BLOCKS,
                      seed: int = 0) -> Precomputed:
    """Random-forest forecasts of ``steps``, each by a forest that never saw its step.

    Parameters
    ----------
    scene : crowdnav.sim.Scene
    steps : range
        Consecutive steps (e.g. those the training episodes can reach).
    n_blocks : int
        Equal time blocks of the training window; the trajectories of a block
        are those wholly inside it (those crossing a block's edge train no
        forest, as those crossing the split's edges train none).
    seed : int
        The forests' seed.

    Returns
    -------
    Precomputed
        Named ``RandomForest (out of fold)``; cached in the model cache.
    """
    trajectories = data.load_grand_central(data_home)
    annotated = data.load_grand_central(data_home, min_length=1, fill_gaps="none")
    split = splits.TimeSplit.from_recording(annotated)
    edges = np.linspace(0, split.val_start, n_blocks + 1).round().astype(int)
    params = _forest_params(trajectories.digest)
    key = {"digest": trajectories.digest, "params": params, "edges": edges.tolist(),
           "steps": [steps.start, steps.stop], "seed": int(seed), "format": 1}
    path = data.models_dir() / "forecasts" / f"random_forest_oof-{text_digest(repr(key))[:16]}.npz"

    def load(p):
        with np.load(p) as saved:
            if str(saved["key"]) != repr(key):
                raise ValueError("stale out-of-fold table")
            return Precomputed(saved["packed"], int(saved["first"]), "RandomForest (out of fold)")

    def build():
        first, stop = steps.start, steps.stop
        packed = None
        train = split.select(trajectories, "train")
        for lo, hi in zip(edges[:-1], edges[1:]):
            forest = RandomForest(seed=seed, **params).fit_windows(
                features.make_windows(train.subset(np.flatnonzero(outside_block(train, lo, hi)))),
                digest=trajectories.digest)
            block = range(max(first, lo), min(stop, hi))
            packed = _put(packed, precompute(forest, scene, block), first, stop)
        rest = range(max(first, int(edges[-1])), stop)
        if len(rest):
            packed = _put(packed, precompute(_time_split_forest(data_home), scene, rest),
                          first, stop)
        cache.save_npz(path, packed=packed, first=np.int64(first), key=np.array(repr(key)))
        return Precomputed(packed, first, "RandomForest (out of fold)")

    return cache.cached(path, load, build)


def outside_block(trajectories, lo: int, hi: int) -> np.ndarray:
    """Which trajectories have no step in the block ``[lo, hi)``: those a forest
    that forecasts the block's steps may be fitted on."""
    return (trajectories.last_step < lo) | (trajectories.first_step >= hi)


def _put(packed, table: Precomputed, first: int, stop: int) -> np.ndarray:
    if packed is None:
        packed = np.zeros((stop - first, table.packed.shape[1]), np.uint8)
    if len(table.steps):
        packed[table.steps.start - first:table.steps.stop - first] = table.packed
    return packed


@dataclass(frozen=True)
class Forecast:
    """A predictor an RL robot sees: what it is at test time, and in training."""

    name: str
    test: Callable
    """``test(data_home)``: the fitted forecaster of validation and test."""
    training: Callable
    """``training(scene, steps, data_home)``: a :class:`Precomputed` table of
    the training steps' forecasts (out of fold where the predictor is fitted)."""


FORECASTS = {
    "ConstantVelocity": Forecast("ConstantVelocity", _constant_velocity, _cv_table),
    "RandomForest": Forecast("RandomForest", _time_split_forest, out_of_fold_table),
}
"""The forecasts the robots of :mod:`crowdnav.policies.forecast_grid` can see."""


def test_forecaster(name: str, data_home=None):
    """The named predictor as validation and test use it."""
    return _forecast(name).test(data_home)


def training_table(name: str, scene, steps, data_home=None) -> Precomputed:
    """The named predictor's training forecasts of ``steps``."""
    return _forecast(name).training(scene, steps, data_home)


def _forecast(name: str) -> Forecast:
    if name not in FORECASTS:
        raise ValueError(f"forecast must be one of {sorted(FORECASTS)}, got {name!r}")
    return FORECASTS[name]


def load_robot(path, data_home=None):
    """A forecast robot's saved weights, seeing the test-time forecaster of the
    predictor it was trained with (:func:`test_forecaster`)."""
    return load_policy(path, test_forecaster(saved_metadata(path)["predictor"], data_home))
