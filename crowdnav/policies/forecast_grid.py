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
import torch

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

__all__ = ["DSTAR_BONUS", "ForecastEgoPolicy", "ResidualPolicy", "Trainee", "load_policy"]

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
        return f"Ego-grid PPO + {_name(self.predictor)}"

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
                                              "predictor": _name(self.predictor)},
                                 "state_dict": self.network.state_dict()}, path)

    @classmethod
    def load(cls, path, predictor=None):
        """Weights saved by :meth:`save`, seeing ``predictor`` (by default the
        test-time forecaster of the predictor they were trained with,
        :func:`crowdnav.training.forecasts.test_forecaster`)."""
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
        return f"Residual PPO over D* Lite + {_name(self.predictor)}"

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


def _name(predictor) -> str:
    name = getattr(predictor, "name", type(predictor).__name__)
    # A table of forecasts shows the name of the predictor it holds; the
    # training tables say "(out of fold)", which is not another predictor.
    return name.replace(" (out of fold)", "")


def load_policy(path, predictor=None, expect=None):
    """A :class:`ForecastEgoPolicy` or :class:`ResidualPolicy` saved by ``save``.

    Raises
    ------
    ValueError
        Naming ``path`` when it is not such weights (or not of ``expect``'s kind).
    """
    try:
        saved = torch.load(path, weights_only=False)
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
        from crowdnav.training.forecasts import test_forecaster  # fits or loads a forest

        predictor = test_forecaster(meta["predictor"])
    network = EgoGridNetwork(channels=cls.channels, prior=cls.prior)
    network.load_state_dict(saved["state_dict"])
    policy = cls(predictor, network)
    policy.metadata = meta
    return policy


class Trainee:
    """The trainer's interface (:class:`crowdnav.training.ppo.Robot`) for one of
    these robots, bound to its forecasts: ``training`` in the environments
    (out of fold), ``test`` in the greedy policies that are validated and saved.

    Parameters
    ----------
    kind : str
        ``"ego-forecast"`` or ``"residual"``.
    training, test : crowdnav.predictors.base.Forecaster
    """

    def __init__(self, kind: str, training, test, horizon: int = 5):
        if kind not in POLICIES:
            raise ValueError(f"kind must be one of {sorted(POLICIES)}, got {kind!r}")
        self.POLICY = POLICIES[kind]
        self.training, self.test, self.horizon = training, test, int(horizon)

    def _network(self) -> EgoGridNetwork:
        return EgoGridNetwork(channels=self.POLICY.channels, prior=self.POLICY.prior)

    def make_ppo(self, scene, episodes, checkpoint_prefix, settings, seed: int):
        """PPO over ``settings.n_envs`` robots stepped together
        (:class:`~crowdnav.policies.ego_vec.EgoVecEnv`, the transitions of
        :class:`~crowdnav.policies.ego_grid.EgoGridEnv` with this robot's
        policy observing), seeing the training forecasts; each residual robot
        has its own planner.  ``checkpoint_prefix`` is unused (the robot
        starts from its prior)."""
        from crowdnav.policies import ego_grid, sb3
        from crowdnav.policies.ego_vec import EgoVecEnv

        planners = None
        if self.POLICY is ResidualPolicy:
            def planners():
                return DStarLitePolicy(self.training, self.horizon)

        vec = EgoVecEnv(scene, episodes, settings.n_envs, settings.step_cap,
                        dict(settings.reward), settings.progress_term(),
                        forecasts=self.training, planners=planners, seed=seed)
        return sb3.make_model(ego_grid._sb3_policy_class(self.POLICY.channels, self.POLICY.prior),
                              vec, settings, seed)

    def imitate(self, scene, pool, settings, model, cloning) -> list[dict]:
        """Warm-start ``model`` by behaviour cloning of D* Lite on the training
        forecasts (:mod:`crowdnav.training.imitation`); returns the cloning log."""
        from crowdnav.policies.ego_grid import network_into_sb3
        from crowdnav.training.imitation import behaviour_clone, demonstrations

        windows, moves = demonstrations(scene, pool, self.training, settings, cloning,
                                        self.POLICY.channels, self.horizon)
        network = self._network()
        torch.manual_seed(cloning.seed)
        log = behaviour_clone(network, windows, moves, cloning)
        network_into_sb3(network, model)
        return log

    def greedy_from_sb3(self, model):
        from crowdnav.policies.ego_grid import network_from_sb3

        return self.POLICY(self.test, network_from_sb3(model, self._network()))

    def policy_from_state(self, state_dict):
        network = self._network()
        network.load_state_dict(state_dict)
        return self.POLICY(self.test, network)

    def model_metadata(self) -> dict:
        meta = {"format": MODEL_FORMAT, "kind": self.POLICY.kind, "window radius": RADIUS,
                "channels": self.POLICY.channels, "predictor": _name(self.test)}
        if self.POLICY is ResidualPolicy:
            meta["dstar bonus"] = DSTAR_BONUS
        return meta
