"""The policy interface."""

from __future__ import annotations

import numpy as np

from crowdnav import grid, provenance
from crowdnav.sim import ActionError, check_action  # checked where actions enter the replay

__all__ = ["ActionError", "Policy", "action_towards", "check_action"]

_MOVE_INDEX = {tuple(int(v) for v in m): i for i, m in enumerate(grid.MOVES)}


def action_towards(robot, cell) -> int:
    """The action index that moves from ``robot`` to the neighbouring ``cell``."""
    delta = (int(cell[0]) - int(robot[0]), int(cell[1]) - int(robot[1]))
    if delta not in _MOVE_INDEX:
        raise ValueError(f"{tuple(cell)} is not one move from {tuple(robot)}")
    return _MOVE_INDEX[delta]


class Policy:
    """Base class of robot controllers.

    ``reset`` is called at the start of every episode with the scene being
    replayed, the episode, the walkable mask in force and a
    :class:`numpy.random.Generator` (for stochastic policies); ``act`` gets
    a :class:`crowdnav.sim.State` and returns an action ``0..8``.  The
    pedestrians a policy may know about are those of ``scene`` up to step
    ``state.t`` (``scene.history(state.t)``); looking further ahead is the
    business of a predictor, not of the policy.
    """

    name = "policy"
    predictor = None
    """The forecaster it plans with (:class:`~crowdnav.predictors.base.Forecaster`),
    or None (the default): a policy that sees only ``scene.history``."""
    asks_occupancy_only = False
    """Whether it asks its :attr:`predictor` for the occupancy forecast at the
    current step and nothing else, so that the evaluator may hand it a table
    of those forecasts (:func:`crowdnav.evaluate.forecasts_once`);
    :class:`~crowdnav.policies.DStarLitePolicy` does."""
    model_sha256: str | None = None
    """The sha256 of the model file it was loaded from (set by every subclass's
    ``load``, :func:`crowdnav.provenance.stamping`); saved records state it."""

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        provenance.wrap_load(cls)

    def reset(self, scene, episode, walkable, rng=None) -> None:
        self.scene = scene
        self.episode = episode
        self.walkable = np.asarray(walkable, dtype=bool)
        self.rng = np.random.default_rng(rng)

    def act(self, state) -> int:  # pragma: no cover
        raise NotImplementedError
