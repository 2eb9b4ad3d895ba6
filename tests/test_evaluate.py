import pandas as pd
import pytest

from crowdnav import splits
from crowdnav.data import load_grand_central
from crowdnav.evaluate import evaluate, summarise
from crowdnav.policies import DStarLitePolicy
from crowdnav.predictors import Baseline, ConstantVelocity, Perfect
from crowdnav.sim import EpisodeSet, Scene


@pytest.fixture(scope="module")
def held_out(real_data_home):
    everyone = load_grand_central(real_data_home, min_length=1)
    annotated = load_grand_central(real_data_home, min_length=1, fill_gaps="none")
    scene = Scene(everyone)
    window = splits.TimeSplit.from_recording(annotated).window("test")
    return everyone, scene, EpisodeSet.generate(scene, 24, seed=1, window=window)


def test_same_records_with_one_and_two_workers(held_out, monkeypatch):
    monkeypatch.setattr("crowdnav.parallel.IN_PROCESS_BELOW", 0)  # a real pool, however few
    everyone, scene, episodes = held_out
    policy = DStarLitePolicy(ConstantVelocity())
    one = evaluate(policy, scene, episodes, n_jobs=1, seed=3)
    two = evaluate(policy, scene, episodes, n_jobs=2, seed=3)
    pd.testing.assert_frame_equal(one, two)
    assert one["episode"].tolist() == list(range(len(episodes)))


def test_perfect_prediction_never_walks_into_an_occupied_cell(held_out):
    everyone, scene, episodes = held_out
    records = evaluate(DStarLitePolicy(Perfect().fit(everyone)), scene, episodes)
    s = summarise(records)
    assert s["SP"] == 0 and s["MRP"] == 0
    assert s["success rate"] == 1.0 and 0 <= s["delay (%)"] < 50


def test_ignoring_pedestrians_is_fastest_and_collides(held_out):
    everyone, scene, episodes = held_out
    s = summarise(evaluate(DStarLitePolicy(None), scene, episodes))
    assert s["delay (%)"] == 0 and s["SP"] + s["MRP"] > 0


def test_horizon_is_validated():
    with pytest.raises(ValueError, match="horizon"):
        DStarLitePolicy(Baseline(), horizon=6)


def test_cli_evaluate_prints_the_summary_and_writes_records(real_data_home, tmp_path, capsys):
    from crowdnav import cli

    out = tmp_path / "records.csv"
    code = cli.main(["--data-home", str(real_data_home), "evaluate", "--predictor",
                     "constant-velocity", "--episodes", "authors", "--n", "5", "--horizon", "1",
                     "--quiet", "--out", str(out)])
    text = capsys.readouterr().out
    assert code == 0 and "D* Lite + ConstantVelocity (horizon 1)" in text and "MRP=" in text
    records = pd.read_csv(out)
    assert len(records) == 5 and {"SR", "SP", "MRP", "swaps", "reached"} <= set(records.columns)


def test_cli_evaluate_without_a_trained_forest_says_what_to_run(real_data_home, tmp_path,
                                                                monkeypatch, capsys):
    from crowdnav import cli

    monkeypatch.setenv("CROWDNAV_MODELS", str(tmp_path / "no-models"))
    code = cli.main(["--data-home", str(real_data_home), "evaluate", "--predictor",
                     "random-forest", "--episodes", "authors", "--n", "2", "--quiet"])
    assert code == 2 and "crowdnav reproduce --only 03" in capsys.readouterr().err


def test_a_few_episodes_run_in_process_with_the_same_records(held_out, monkeypatch):
    import joblib

    everyone, scene, episodes = held_out
    policy = DStarLitePolicy(ConstantVelocity())
    pooled = []
    real = joblib.Parallel

    class Watched(real):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            pooled.append(self.n_jobs)

    monkeypatch.setattr(joblib, "Parallel", Watched)
    few = evaluate(policy, scene, episodes.head(4), n_jobs=2, seed=3)
    assert pooled == [1]
    monkeypatch.setattr("crowdnav.parallel.IN_PROCESS_BELOW", 0)
    pd.testing.assert_frame_equal(few, evaluate(policy, scene, episodes.head(4), n_jobs=2,
                                                seed=3))
    assert pooled == [1, 2]
