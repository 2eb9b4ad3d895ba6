"""The documented extension path: a predictor of your own in one class, in the evaluator."""

import numpy as np

from crowdnav import experiment
from crowdnav.evaluate import evaluate, summarise
from crowdnav.features import N_FUTURE
from crowdnav.policies import DStarLitePolicy
from crowdnav.predictors import Predictor


class HalfSpeed(Predictor):
    """A toy: everyone keeps their last step's direction at half the speed."""

    name = "HalfSpeed"

    def predict(self, past, ped_id=None, step=None):
        velocity = 0.5 * (past[:, -1] - past[:, -2])
        return past[:, -1:, :] + np.arange(1, N_FUTURE + 1)[None, :, None] * velocity[:, None]


def test_a_toy_predictor_runs_in_the_evaluator(real_data_home):
    scene = experiment.load_scene(real_data_home)
    episodes = experiment.held_out_episodes(scene, 5, seed=3, data_home=real_data_home)
    policy = DStarLitePolicy(HalfSpeed())
    records = evaluate(policy, scene, episodes, n_jobs=1)
    summary = summarise(records)
    assert policy.name == "D* Lite + HalfSpeed"
    assert summary["episodes"] == 5 and summary["success rate"] > 0
    assert len(policy.expansions_per_step) > 0
