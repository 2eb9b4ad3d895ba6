"""Arguments refused once, at the library's entry points as at the command line: in one
line, before any work, never as a KeyError from deep inside."""

import re

import numpy as np
import pandas as pd
import pytest

from crowdnav import cli, experiment, prerun, reproduce, results
from crowdnav.data import DataError
from crowdnav.episodes import EpisodeSet
from crowdnav.evaluate import COLUMNS, SEEDS, evaluate, summarise
from crowdnav.policies import DStarLitePolicy


@pytest.fixture(scope="module")
def setting(real_data_home):
    scene = experiment.load_scene(real_data_home)
    return scene, experiment.held_out_episodes(scene, 2, seed=1, data_home=real_data_home)


@pytest.mark.parametrize("kwargs, message", [
    ({"n_jobs": 0}, "n_jobs must be 1 or more, or -1 for every core; got 0"),
    ({"n_jobs": 1.5}, "n_jobs must be a whole number, got 1.5"),
    ({"step_cap": 0}, "step_cap must be 1 or more steps per episode, got 0"),
    ({"step_cap": -5}, "step_cap must be 1 or more steps per episode, got -5"),
    ({"seed": -1}, "seed must be 0 or more, got -1"),
])
def test_impossible_evaluation_arguments_are_refused_at_every_entry_point(setting, kwargs,
                                                                          message):
    scene, episodes = setting
    policy = DStarLitePolicy(None)
    calls = [lambda: evaluate(policy, scene, episodes, **kwargs),
             lambda: results.run({"D* Lite": policy}, scene, episodes, **kwargs),
             lambda: prerun.records("test arguments", "D* Lite", policy, scene, episodes,
                                    smoke=True, **kwargs),
             lambda: prerun.run_reusing({"D* Lite": policy}, scene, episodes, **kwargs)]
    for call in calls:
        with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
            call()


def test_a_step_cap_of_one_is_taken(setting):
    scene, episodes = setting
    records = evaluate(DStarLitePolicy(None), scene, episodes, step_cap=1)
    assert (records["steps"] <= 1).all() and records["timeout"].any()


def test_reproduce_refuses_a_seed_the_authors_random_state_cannot_take(tmp_path):
    with pytest.raises(ValueError, match=r"seed must be 0\.\.4294967295 .*got 4294967296"):
        reproduce.run(seed=2**32, notebooks=tmp_path, output_dir=tmp_path / "out")
    assert SEEDS == (0, 2**32 - 1)
    np.random.RandomState(SEEDS[1])  # the largest is taken
    assert not (tmp_path / "out").exists()  # refused before any work


def test_the_command_line_refuses_it_in_one_line(real_data_home, tmp_path, capsys):
    code = cli.main(["--data-home", str(real_data_home), "reproduce", "--smoke", "--seed",
                     str(2**32), "--output", str(tmp_path / "nb")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "4294967296" in err


def test_a_radius_for_a_predictor_without_one_is_refused(setting, real_data_home, capsys):
    scene, _ = setting
    with pytest.raises(ValueError, match="a radius applies only to the baseline predictor; "
                                         "'perfect' has none"):
        experiment.make_predictor("perfect", scene, radius=3)
    assert experiment.make_predictor("baseline", scene, radius=3).radius == 3
    assert experiment.make_predictor("baseline", scene).radius == 1
    code = cli.main(["--data-home", str(real_data_home), "evaluate", "--predictor", "perfect",
                     "--radius", "3", "--n", "1", "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.splitlines() == [
        "crowdnav evaluate: a radius applies only to the baseline predictor; 'perfect' has "
        "none (leave --radius out)"]


HEADER = "# crowdnav episodes; seed=0; window={}; open_grid=0; source=generated; episodes=1\n"
ROWS = "start_step,start_row,start_col,goal_row,goal_col,optimal_steps\n4500,10,10,10,30,20\n"


@pytest.mark.parametrize("window, message", [
    ("5000:4000", "window=5000:4000 is empty or ends before it starts"),
    ("4000:4000", "window=4000:4000 is empty or ends before it starts"),
    ("-3:4000", "window=-3:4000 is empty"),
    ("4600:5000", "line 3: start step 4500 lies outside the header's window 4600:5000"),
])
def test_an_episode_file_with_an_impossible_window_is_refused(tmp_path, window, message):
    path = tmp_path / "episodes.csv"
    path.write_text(HEADER.format(window) + ROWS)
    with pytest.raises(DataError, match=message):
        EpisodeSet.load(path)
    path.write_text(HEADER.format("4000:5000") + ROWS)
    assert EpisodeSet.load(path).window == (4000, 5000)


def test_the_summary_of_no_records_is_the_empty_summary():
    for none in (pd.DataFrame(columns=list(COLUMNS)), pd.DataFrame()):
        summary = summarise(none)
        assert summary["episodes"] == 0 and summary["MRP"] == 0 and summary["timeouts"] == 0
        assert np.isnan(summary["delay (%)"]) and np.isnan(summary["success rate"])
    one = pd.DataFrame([dict.fromkeys(COLUMNS, 0) | {"reached": True, "steps": 12,
                                                     "optimal_steps": 10}])
    assert list(summarise(one)) == list(summarise(pd.DataFrame()))  # the same keys
    with pytest.raises(ValueError, match="no column reached"):
        summarise(pd.DataFrame({"steps": [3], "optimal_steps": [3]}))


@pytest.mark.parametrize("hours", [float("nan"), float("inf"), 0.0, -1.0])
def test_training_caps_are_finite_and_positive_in_the_library_too(hours):
    from crowdnav.training.behavior_cnn import BehaviorCNNTraining
    from crowdnav.training.ppo import PPOTraining

    with pytest.raises(ValueError, match="max_hours"):
        BehaviorCNNTraining(max_hours=hours)
    with pytest.raises(ValueError, match="max_hours"):
        PPOTraining(robot="ego-grid", max_hours=hours)
