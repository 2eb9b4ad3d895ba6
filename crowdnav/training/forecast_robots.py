"""The trainer's interface for the robots that see forecasts
(:mod:`crowdnav.policies.forecast_grid`), bound to their forecasts.

:func:`crowdnav.training.ppo.train_seed` asks a robot for ``make_ppo``,
``greedy_from_sb3``, ``policy_from_state``, ``model_metadata`` and ``POLICY``;
for these robots they depend on which forecasts the robot sees, so
:func:`trainee` binds them: the out-of-fold training forecasts in the
environments, the test-time predictor in the greedy policies that are
validated (tabled over the dense validation episodes on the dense scene) and
in those that are saved (tabled over the MANIFEST check's episodes on the
recording).  Imported by
name when such a robot is trained (``crowdnav.training.ppo.Robot.code``).
"""

from __future__ import annotations

import dataclasses

import torch

from crowdnav.policies import sb3
from crowdnav.policies.dstar_lite import DStarLitePolicy
from crowdnav.policies.ego_grid import (
    RADIUS,
    EgoGridNetwork,
    _sb3_policy_class,
    network_from_sb3,
    network_into_sb3,
)
from crowdnav.policies.ego_vec import EgoVecEnv
from crowdnav.policies.forecast_grid import (
    DSTAR_BONUS,
    MODEL_FORMAT,
    POLICIES,
    ResidualPolicy,
    predictor_name,
)
from crowdnav.predictors.precomputed import episode_steps, precompute, steps_for
from crowdnav.training import forecasts
from crowdnav.training.imitation import Cloning, behaviour_clone, demonstrations

__all__ = ["Trainee", "trainee"]


def trainee(robot, scene, pool, dense_scene, dense, check, step_cap: int,
            data_home=None) -> Trainee:
    """The :class:`Trainee` of ``robot`` (a :class:`crowdnav.training.ppo.Robot`
    naming a ``kind`` and a ``forecast``).

    The test-time predictor is tabled twice: over the dense validation episodes
    on ``dense_scene`` (the crowd the greedy policies are validated in,
    :mod:`crowdnav.training.validation`) and over the ``check`` episodes on
    ``scene`` (the crowd of the saved model's MANIFEST check)."""
    training = forecasts.training_table(robot.forecast, scene, steps_for(pool, scene, step_cap),
                                        data_home)
    predictor = forecasts.test_forecaster(robot.forecast, data_home)
    test = precompute(predictor, dense_scene, episode_steps(dense, dense_scene, step_cap))
    checked = precompute(predictor, scene, episode_steps(check, scene, step_cap))
    return Trainee(robot.kind, training, test, checked=checked)


class Trainee:
    """The trainer's interface (:class:`crowdnav.training.ppo.Robot`) for one of
    these robots, bound to its forecasts: ``training`` in the environments
    (out of fold), ``test`` in the greedy policies that are validated and saved.

    Parameters
    ----------
    kind : str
        ``"ego-forecast"`` or ``"residual"``.
    training, test : crowdnav.predictors.base.Forecaster
    checked : crowdnav.predictors.base.Forecaster, optional
        The test-time forecasts of the crowd the saved policies
        (:meth:`policy_from_state`) are checked in; default ``test``.
    """

    def __init__(self, kind: str, training, test, horizon: int = 5, checked=None):
        if kind not in POLICIES:
            raise ValueError(f"kind must be one of {sorted(POLICIES)}, got {kind!r}")
        self.POLICY = POLICIES[kind]
        self.training, self.test, self.horizon = training, test, int(horizon)
        self.checked = test if checked is None else checked

    def _network(self) -> EgoGridNetwork:
        return EgoGridNetwork(channels=self.POLICY.channels, prior=self.POLICY.prior)

    def make_ppo(self, scene, episodes, checkpoint_prefix, settings, seed: int):
        """PPO over ``settings.n_envs`` robots stepped together
        (:class:`~crowdnav.policies.ego_vec.EgoVecEnv`, the transitions of
        :class:`~crowdnav.policies.ego_grid.EgoGridEnv` with this robot's
        policy observing), seeing the training forecasts; each residual robot
        has its own planner.  ``checkpoint_prefix`` is unused (the robot
        starts from its prior)."""
        planners = None
        if self.POLICY is ResidualPolicy:
            def planners():
                return DStarLitePolicy(self.training, self.horizon)

        vec = EgoVecEnv(scene, episodes, settings.n_envs, settings.step_cap,
                        dict(settings.reward), settings.progress_term(),
                        forecasts=self.training, planners=planners, seed=seed)
        return sb3.make_model(_sb3_policy_class(self.POLICY.channels, self.POLICY.prior),
                              vec, settings, seed)

    def imitate(self, scene, pool, settings, model, seed: int = 0) -> tuple[dict, list[dict]]:
        """Warm-start ``model`` by behaviour cloning of D* Lite on the training
        forecasts (:mod:`crowdnav.training.imitation`); returns the cloning's
        settings and log."""
        cloning = Cloning(seed=seed)
        windows, moves = demonstrations(scene, pool, self.training, settings, cloning,
                                        self.POLICY.channels, self.horizon)
        network = self._network()
        torch.manual_seed(cloning.seed)
        log = behaviour_clone(network, windows, moves, cloning)
        network_into_sb3(network, model)
        return dataclasses.asdict(cloning), log

    def greedy_from_sb3(self, model):
        return self.POLICY(self.test, network_from_sb3(model, self._network()))

    def policy_from_state(self, state_dict):
        """The policy that is saved: it sees the forecasts of the crowd its
        MANIFEST check is run in (``checked``)."""
        network = self._network()
        network.load_state_dict(state_dict)
        return self.POLICY(self.checked, network)

    def model_metadata(self) -> dict:
        meta = {"format": MODEL_FORMAT, "kind": self.POLICY.kind, "window radius": RADIUS,
                "channels": self.POLICY.channels, "predictor": predictor_name(self.test)}
        if self.POLICY is ResidualPolicy:
            meta["dstar bonus"] = DSTAR_BONUS
        return meta
