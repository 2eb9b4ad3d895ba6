"""RL robots that see what the planner sees (not in the paper).

D* Lite + a predictor plans on the predictor's occupancy forecasts for
``t+1 .. t+5``; the ego-grid robot (:mod:`crowdnav.policies.ego_grid`) sees
only the occupancy at ``t`` and ``t-1``.  A verdict "the planner beats
learning" is fair only when the learner sees the same forecasts.  Two
robots here do:

* :class:`ForecastEgoPolicy`: the ego-grid window (its four channels) plus
  five more, the predictor's forecast occupancy at ``t+1 .. t+5`` in the
  same window; the same network and path prior as the ego-grid robot.
* :class:`ResidualPolicy`: a residual policy over D* Lite + the same
  predictor (Silver et al., "Residual policy learning", 2018; Johannink et
  al., ICRA 2019).  A tenth channel marks the cell D* Lite would move to, and
  the prior adds :data:`DSTAR_BONUS` to that move's logit.  With the policy
  head starting at zero, the untrained robot *is* D* Lite + the predictor,
  move for move (a test compares their records), and PPO learns only the
  corrections: "can learning improve on the planner?" becomes a sharp
  question.

Both ask their predictor for nothing but the occupancy forecast of the
current step (``asks_occupancy_only``), so an evaluation hands them a table of
forecasts, as it does D* Lite (:func:`crowdnav.evaluate.forecasts_once`); in
training they read the out-of-fold tables of
:mod:`crowdnav.training.forecasts`.  Any
:class:`~crowdnav.predictors.base.Forecaster` can be seen.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from crowdnav import cache, grid
from crowdnav.features import N_FUTURE
from crowdnav.policies.dstar_lite import DStarLitePolicy
from crowdnav.policies.ego_grid import (
    CHANNELS,
    PATH_PRIOR,
    RADIUS,
    SIDE,
    EgoGridNetwork,
    EgoGridPolicy,
    MovePrior,
)
from crowdnav.predictors.base import check_occupancy

__all__ = ["DSTAR_BONUS", "POLICIES", "ForecastEgoPolicy", "ResidualPolicy", "load_policy",
           "predictor_name", "saved_metadata"]

MODEL_FORMAT = 1
FORECAST_CHANNELS = CHANNELS + N_FUTURE
"""The ego window's four channels and the forecasts of ``t+1 .. t+5``."""
DSTAR_CHANNEL = FORECAST_CHANNELS
RESIDUAL_CHANNELS = FORECAST_CHANNELS + 1
DSTAR_BONUS = 4.0
"""Logit bonus of D* Lite's move.  Untrained, that move has probability
``e^4 / (e^4 + 8)``, 87%: PPO explores the others from the start."""
DSTAR_PRIOR = MovePrior(channel=DSTAR_CHANNEL, scale=DSTAR_BONUS)

_MOVES = np.asarray(grid.MOVES)


class ForecastEgoPolicy(EgoGridPolicy):
    """The ego-grid robot with the predictor's forecasts as five more channels.

    Parameters
    ----------
    predictor : crowdnav.predictors.base.Forecaster
        Fitted; or a table of its forecasts
        (:class:`~crowdnav.predictors.precomputed.Precomputed`).
    network : EgoGridNetwork, optional
        Of :data:`FORECAST_CHANNELS` channels; default untrained (the path prior).
    """

    kind = "ego-forecast"
    asks_occupancy_only = True
    channels, prior = FORECAST_CHANNELS, PATH_PRIOR

    def __init__(self, predictor, network: EgoGridNetwork | None = None):
        network = network or EgoGridNetwork(channels=self.channels, prior=self.prior)
        if network.channels != self.channels:
            raise ValueError(f"{type(self).__name__} needs a network of {self.channels} "
                             f"channels, got {network.channels}")
        super().__init__(network)
        self.predictor = predictor

    @property
    def name(self) -> str:
        return f"Ego-grid PPO + {predictor_name(self.predictor)}"

    def reset(self, scene, episode, walkable, rng=None) -> None:
        super().reset(scene, episode, walkable, rng)
        self._forecasts = {}

    def _forecast(self, t: int) -> np.ndarray:
        """The padded ``(5, 36 + 2R, 64 + 2R)`` forecast made at step ``t``."""
        if t not in self._forecasts:
            if len(self._forecasts) > 2:
                self._forecasts.clear()
            predictor = self.predictor
            if getattr(predictor, "uses_history", True):
                ids, past = self.scene.history(t)
            else:
                ids = past = None
            occupied = check_occupancy(predictor, t,
                                       predictor.occupancy(past, ped_id=ids, step=t))
            self._forecasts[t] = np.pad(occupied, ((0, 0), (RADIUS, RADIUS), (RADIUS, RADIUS)))
        return self._forecasts[t]

    def _observe_into(self, state, out) -> None:
        super()._observe_into(state, out)
        r, c = state.robot
        out[CHANNELS:FORECAST_CHANNELS] = self._forecast(state.t)[:, r:r + SIDE, c:c + SIDE]

    def save(self, path) -> Path:
        return cache.save_torch({"metadata": {**self.metadata, "format": MODEL_FORMAT,
                                              "kind": self.kind,
                                              "predictor": predictor_name(self.predictor)},
                                 "state_dict": self.network.state_dict()}, path)

    @classmethod
    def load(cls, path, predictor=None):
        """Weights saved by :meth:`save`, seeing ``predictor`` (:func:`load_policy`)."""
        return load_policy(path, predictor, expect=cls)


class ResidualPolicy(ForecastEgoPolicy):
    """PPO's corrections to D* Lite + ``predictor`` (module docstring).

    Parameters
    ----------
    predictor : crowdnav.predictors.base.Forecaster
        What both D* Lite and the network see.
    network : EgoGridNetwork, optional
        Of :data:`RESIDUAL_CHANNELS` channels with :data:`DSTAR_PRIOR`;
        default untrained (D* Lite's moves).
    horizon : int, default 5
        D* Lite's (:class:`~crowdnav.policies.DStarLitePolicy`).
    """

    kind = "residual"
    channels, prior = RESIDUAL_CHANNELS, DSTAR_PRIOR

    def __init__(self, predictor, network: EgoGridNetwork | None = None, horizon: int = 5):
        self.planner = DStarLitePolicy(predictor, horizon)
        super().__init__(predictor, network)

    @property
    def predictor(self):
        return self.planner.predictor

    @predictor.setter
    def predictor(self, value) -> None:
        # The evaluator swaps in a table of forecasts: the planner must see it too.
        self.planner.predictor = value

    @property
    def name(self) -> str:
        return f"Residual PPO over D* Lite + {predictor_name(self.predictor)}"

    def reset(self, scene, episode, walkable, rng=None) -> None:
        super().reset(scene, episode, walkable, rng)
        self.planner.reset(scene, episode, walkable, self.rng)

    def planner_move(self, state) -> int:
        """D* Lite's action at ``state`` (its planner follows the robot's cell)."""
        return self.planner.act(state)

    def _observe_into(self, state, out) -> None:
        super()._observe_into(state, out)
        out[DSTAR_CHANNEL] = 0.0
        dr, dc = _MOVES[self.planner_move(state)]
        out[DSTAR_CHANNEL, RADIUS + dr, RADIUS + dc] = 1.0


POLICIES = {cls.kind: cls for cls in (ForecastEgoPolicy, ResidualPolicy)}


def predictor_name(predictor) -> str:
    """The name of the predictor a robot sees, as its own name shows it."""
    name = getattr(predictor, "name", type(predictor).__name__)
    # A table of forecasts shows the name of the predictor it holds; the
    # training tables say "(out of fold)", which is not another predictor.
    return name.replace(" (out of fold)", "")


def saved_metadata(path) -> dict:
    """The metadata of weights saved by ``save`` (which predictor they saw)."""
    try:
        saved = cache.load_torch(path)
    except Exception as err:  # noqa: BLE001 - any unreadable file, named
        raise ValueError(f"{path}: cannot read forecast-robot weights "
                         f"({err.__class__.__name__}: {err})") from None
    return saved.get("metadata", {}) if isinstance(saved, dict) else {}


def load_policy(path, predictor=None, expect=None):
    """A :class:`ForecastEgoPolicy` or :class:`ResidualPolicy` saved by ``save``,
    seeing ``predictor`` (:func:`crowdnav.training.forecasts.load_robot` gives
    it the test-time forecaster of the predictor it was trained with).

    Raises
    ------
    ValueError
        Naming ``path`` when it is not such weights (or not of ``expect``'s kind).
    """
    try:
        saved = cache.load_torch(path)
    except Exception as err:  # noqa: BLE001 - any unreadable file, named
        raise ValueError(f"{path}: cannot read forecast-robot weights "
                         f"({err.__class__.__name__}: {err})") from None
    meta = saved.get("metadata", {}) if isinstance(saved, dict) else {}
    cls = POLICIES.get(meta.get("kind"))
    if meta.get("format") != MODEL_FORMAT or cls is None:
        raise ValueError(f"{path}: not forecast-robot weights of format {MODEL_FORMAT}")
    if expect is not None and not issubclass(cls, expect):
        raise ValueError(f"{path}: holds a {cls.__name__}, not a {expect.__name__}")
    if predictor is None:
        raise ValueError(f"{path}: say which forecasts the robot sees (it was trained "
                         f"with {meta.get('predictor')!r}; crowdnav.training.forecasts."
                         "load_robot loads it with that predictor)")
    network = EgoGridNetwork(channels=cls.channels, prior=cls.prior)
    network.load_state_dict(saved["state_dict"])
    policy = cls(predictor, network)
    policy.metadata = meta
    return policy

