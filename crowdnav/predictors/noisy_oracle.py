"""The noisy oracle: perfect prediction with each occupied cell kept with probability p.

A dial on prediction quality.  At ``p = 1`` it is :class:`Perfect`; below
that, every cell the recording says will be occupied is forgotten with
probability ``1 - p``, independently at every step of the horizon and at
every call, so a planner meets people it was not warned about at the rate
of a predictor that misses ``1 - p`` of the next cells.  It is what the
authors' navigation code ran in place of a learned predictor (their "bully"
robot in ``virtual_robot_framework.ipynb`` of avgaydashenko/cuddly-robot-part-2,
commit 7feede48, replayed by :mod:`crowdnav.authors`); notebook 05 sweeps ``p``
and places the real predictors on the same axis by their occupancy hit rate.

It forecasts cells, not positions, so it is a
:class:`~crowdnav.predictors.base.Forecaster` and not a
:class:`~crowdnav.predictors.Predictor`: it has no ``predict``.

Its randomness comes from the generator the policy is reset with (one per
episode, spawned by :func:`crowdnav.evaluate.evaluate`), so the records are
the same for a seed whatever the number of workers.
"""

from __future__ import annotations

import numpy as np

from crowdnav.predictors.base import Forecaster

__all__ = ["NoisyOracle"]


class NoisyOracle(Forecaster):
    """Keep each truly occupied cell with probability ``p``.

    Parameters
    ----------
    oracle : crowdnav.predictors.base.Forecaster
        A fitted :class:`~crowdnav.predictors.Perfect` (or its
        :func:`~crowdnav.predictors.precomputed.precompute` table).
    p : float
        In ``[0, 1]``.
    """

    def __init__(self, oracle, p: float):
        p = float(p)
        if not 0.0 <= p <= 1.0:
            raise ValueError(f"p must be a probability in [0, 1], got {p}")
        self.oracle = oracle
        self.p = p
        self.rng = np.random.default_rng(0)

    @property
    def name(self) -> str:
        """Shown in tables: ``noisy oracle p=0.9``."""
        return f"noisy oracle p={self.p:g}"

    @property
    def uses_history(self) -> bool:
        """Whether its oracle needs the pedestrians' histories (a precomputed table does not)."""
        return self.oracle.uses_history

    def reset(self, rng=None) -> None:
        """Draw from ``rng`` from now on (the policy calls this at every episode)."""
        self.rng = np.random.default_rng(rng)

    def occupancy(self, past=None, ped_id=None, step=None) -> np.ndarray:
        truth = self.oracle.occupancy(past, ped_id=ped_id, step=step)
        if self.p == 1.0:
            return truth
        return truth & (self.rng.random(truth.shape) < self.p)
