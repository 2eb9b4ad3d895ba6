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


def test_long_names_that_share_their_start_keep_apart():
    # The residual robot's labels differ only after 120 characters (", seed 0" and ", seed 1").
    name = ("Residual PPO over D* Lite + RandomForest (not in the paper), NOT converged: stopped "
            "at 2.00 M steps, kept its 2.00 M checkpoint, seed {}")
    paths = {prerun._path("04 held-out", name.format(s), True) for s in range(3)}
    assert len(paths) == 3 and all(len(p.stem) <= 126 for p in paths)
    assert prerun._path("04 held-out", "D* Lite", True).stem == "04_held_out_D_Lite_smoke"
