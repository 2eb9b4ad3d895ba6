"""Evaluations kept in the model cache (crowdnav.prerun): taken back only when they
were made of the same episodes, scene and seed."""

import pandas as pd

from crowdnav import experiment, prerun
from crowdnav.evaluate import evaluate
from crowdnav.policies import DStarLitePolicy
from crowdnav.predictors import Baseline
from crowdnav.predictors.precomputed import steps_for


def test_a_kept_record_is_the_evaluation_and_is_taken_back(real_data_home):
    scene = experiment.load_scene(real_data_home)
    episodes = experiment.held_out_episodes(scene, 3, seed=0, data_home=real_data_home)
    policy = DStarLitePolicy(None)
    first = prerun.records("test", "D* Lite", policy, scene, episodes, smoke=True)
    pd.testing.assert_frame_equal(first, evaluate(policy, scene, episodes))
    path = prerun._path("test", "D* Lite", True)
    saved = path.stat().st_mtime_ns
    again = prerun.records("test", "D* Lite", policy, scene, episodes, smoke=True)
    pd.testing.assert_frame_equal(again, first)
    assert path.stat().st_mtime_ns == saved  # taken back, not evaluated again
    prerun.records("test", "D* Lite", policy, scene, episodes.head(2), smoke=True)
    assert path.stat().st_mtime_ns != saved  # other episodes: evaluated again
    empty = prerun.records("test", "D* Lite", policy, scene.without_pedestrians(),
                           episodes.head(2), smoke=True)
    pd.testing.assert_frame_equal(empty, evaluate(policy, scene.without_pedestrians(),
                                                  episodes.head(2)))


def test_a_kept_forecast_table_is_the_predictors(real_data_home):
    scene = experiment.load_scene(real_data_home)
    episodes = experiment.held_out_episodes(scene, 2, seed=0, data_home=real_data_home)
    steps = steps_for(episodes, scene, 50)
    kept = prerun.forecasts("test Baseline", Baseline(), scene, steps, smoke=True)
    again = prerun.forecasts("test Baseline", Baseline(), scene, steps, smoke=True)
    assert (kept.packed == again.packed).all() and kept.first_step == steps.start
