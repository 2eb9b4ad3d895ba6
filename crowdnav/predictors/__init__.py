"""Pedestrian predictors behind one interface (docs/design.md, "Predictors").

Every predictor has ``fit(trajectories)``, ``predict(past, ped_id=, step=)``
returning ``(n, 5, 2)`` future px positions for ``t+1 .. t+5`` and
``occupancy(...)`` returning ``(5, 36, 64)`` booleans; see
:class:`~crowdnav.predictors.base.Predictor`.  To add your own, subclass it
in one file and implement ``predict`` (and ``fit`` if it learns).  A
forecaster of occupied cells alone (no positions) subclasses
:class:`~crowdnav.predictors.base.Forecaster` and implements ``occupancy``.
"""

from crowdnav.predictors.base import (
    Forecaster,
    NotFittedError,
    Predictor,
    clone,
    occupancy_from_paths,
)
from crowdnav.predictors.baseline import Baseline
from crowdnav.predictors.constant_velocity import ConstantVelocity
from crowdnav.predictors.noisy_oracle import NoisyOracle
from crowdnav.predictors.perfect import Perfect
from crowdnav.predictors.precomputed import Precomputed, precompute
from crowdnav.predictors.random_forest import RandomForest

__all__ = [
    "Baseline",
    "BehaviorCNN",
    "ConstantVelocity",
    "Forecaster",
    "NoisyOracle",
    "NotFittedError",
    "Perfect",
    "Precomputed",
    "Predictor",
    "RandomForest",
    "clone",
    "occupancy_from_paths",
    "precompute",
]


def __getattr__(name):
    # Behavior-CNN needs torch, whose import takes seconds; it is imported
    # when first asked for, so that the rest of the package (and the
    # evaluator, which imports it) starts without it.
    if name == "BehaviorCNN":
        from crowdnav.predictors.behavior_cnn import BehaviorCNN

        return BehaviorCNN
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
