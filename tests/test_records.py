"""The evaluator gives the records the notebooks committed, episode for episode.

A deterministic sample of episodes is replayed through
:func:`crowdnav.evaluate.evaluate` and compared with the per-episode records
notebooks 04 and 05 wrote into ``figures/`` (the D* Lite rows: every column
but the episode number, which counts within the sample).  The noisy oracle,
horizon 3 and the deep-RL control loops (GA3C-CADRL, and Grid-SA-CADRL as its
training starts, which needs no training run) have no committed records of
this sample; their sample was frozen
in ``tests/data/frozen_records.csv`` by ``tests/data/freeze_records.py`` from
the evaluator before it was made faster, so any change of behaviour shows up
here too.  The learned predictors need the models notebook 03 trains; without
them their cases skip and say so.
"""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from crowdnav import experiment, sim
from crowdnav.evaluate import evaluate
from crowdnav.policies import DStarLitePolicy
from crowdnav.predictors import Baseline, ConstantVelocity, NoisyOracle, Perfect, precompute
from crowdnav.predictors.precomputed import steps_for

ROOT = Path(__file__).resolve().parents[1]
FIGURES = ROOT / "figures"
FROZEN = Path(__file__).parent / "data" / "frozen_records.csv"
HELD_OUT_SAMPLE = np.arange(3, 1000, 40)  # 25 of notebook 04's 1000 held-out episodes
AUTHORS_SAMPLE = np.arange(5, 975, 39)  # 25 of the authors' 975
LEARNED = 4  # episodes of the sample replayed with a learned predictor
COMPARED = ["start_step", "steps", "optimal_steps", "reached", "timeout", "end_of_recording",
            "SR", "SP", "MRP", "held", "swaps", "refused_moves"]


def subset(episodes: sim.EpisodeSet, indices) -> sim.EpisodeSet:
    return sim.EpisodeSet(episodes.start_step[indices], episodes.start[indices],
                          episodes.goal[indices], episodes.optimal_steps[indices],
                          episodes.seed, episodes.window, episodes.open_grid, episodes.source)


@pytest.fixture(scope="module")
def setting(real_data_home):
    scene = experiment.load_scene(real_data_home)
    held_out = sim.EpisodeSet.load(FIGURES / "04_held_out_episodes.csv")
    authors = experiment.episodes_by_name("authors", scene, 0, 0, real_data_home)
    sets = {"held-out": subset(held_out, HELD_OUT_SAMPLE),
            "authors' 975": subset(authors, AUTHORS_SAMPLE)}
    samples = {"held-out": HELD_OUT_SAMPLE, "authors' 975": AUTHORS_SAMPLE}
    perfect = Perfect().fit(scene.trajectories)
    steps = {name: steps_for(e, scene, sim.DEFAULT_STEP_CAP) for name, e in sets.items()}
    return scene, sets, samples, perfect, steps


def learned(name):
    from crowdnav.predictors import BehaviorCNN, RandomForest

    path = (experiment.forest_path("time split") if name == "RandomForest"
            else experiment.cnn_path("time split"))
    # The tests run with a scratch cache; the models of a full run are in the
    # default one.
    found = [p for p in (path, Path.home() / ".cache" / "crowdnav" / "models" / path.name)
             if p.exists()]
    if not found:
        pytest.skip(f"no trained {name} at {path} (notebook 03 trains it)")
    model = (RandomForest if name == "RandomForest" else BehaviorCNN).load(found[0])
    model.slow = True
    return model


def predictor(name, perfect):
    if name in ("RandomForest", "BehaviorCNN"):
        return learned(name)
    return {"Perfect": perfect, "Baseline": Baseline(), "ConstantVelocity": ConstantVelocity(),
            "none": None}[name]


def replay(setting, set_name, predictor, horizon, precomputed):
    scene, sets, _, _, steps = setting
    episodes = sets[set_name]
    if getattr(predictor, "slow", False):
        # A learned model asked at every step of the whole window would take
        # minutes; asked in a few episodes, it gives the same records
        # (test_predictors checks that precomputing changes nothing).
        episodes, precomputed = episodes.head(LEARNED), False
    if predictor is not None and precomputed:
        predictor = tabled(setting, set_name, predictor)
    records = evaluate(DStarLitePolicy(predictor, horizon), scene, episodes, seed=0)
    return records[COMPARED].reset_index(drop=True)


_TABLES = {}


def tabled(setting, set_name, predictor):
    """``precompute`` of a deterministic predictor, made once per test session."""
    scene, _, _, _, steps = setting
    key = (set_name, predictor.name, id(scene))
    if key not in _TABLES:
        _TABLES[key] = precompute(predictor, scene, steps[set_name])
    return _TABLES[key]


def committed(path, sample, **where):
    table = pd.read_csv(path, comment="#")  # the records, without their provenance line
    for column, value in where.items():
        table = table[table[column] == value]
    table = table.set_index("episode").loc[sample]
    return table[COMPARED].reset_index(drop=True)


def compare(got, want):
    pd.testing.assert_frame_equal(got, want.head(len(got)), check_dtype=False)


@pytest.mark.parametrize("name", ["Perfect", "Baseline", "ConstantVelocity", "none",
                                  "RandomForest"])
def test_notebook_04_held_out_records(setting, name):
    """Notebook 04: horizon 5, forecasts precomputed."""
    got = replay(setting, "held-out", predictor(name, setting[3]), 5, precomputed=True)
    want = committed(FIGURES / f"04_records_{name}.csv", HELD_OUT_SAMPLE)
    compare(got, want)


@pytest.mark.parametrize("set_name,horizon", [("held-out", 5), ("authors' 975", 1)])
@pytest.mark.parametrize("name", ["Perfect", "Baseline", "ConstantVelocity", "RandomForest",
                                  "BehaviorCNN"])
def test_notebook_05_table_one_records(setting, name, set_name, horizon):
    """Notebook 05's D* Lite rows, forecasts precomputed."""
    got = replay(setting, set_name, predictor(name, setting[3]), horizon, precomputed=True)
    want = committed(FIGURES / "05_records.csv", setting[2][set_name],
                     **{"episode set": set_name, "method": f"D* Lite + {name}"})
    compare(got, want)


@pytest.mark.parametrize("name", ["Perfect", "Baseline"])
def test_asking_the_predictor_every_step_gives_the_same_records(setting, name):
    """Notebook 04's authors' rows ask the predictor itself, not a table."""
    got = replay(setting, "authors' 975", predictor(name, setting[3]), 1, precomputed=False)
    want = committed(FIGURES / "05_records.csv", AUTHORS_SAMPLE,
                     **{"episode set": "authors' 975", "method": f"D* Lite + {name}"})
    pd.testing.assert_frame_equal(got, want, check_dtype=False)


FROZEN_CASES = [  # (case, episode set, predictor, horizon)
    ("noisy oracle p=0.4", "held-out", 0.4, 5),
    ("noisy oracle p=0.9", "held-out", 0.9, 5),
    ("noisy oracle p=0.73", "authors' 975", 0.73, 1),
    ("Perfect h3", "held-out", "Perfect", 3),
    ("ConstantVelocity h3", "held-out", "ConstantVelocity", 3),
    ("Baseline h1", "held-out", "Baseline", 1),
    ("GA3C-CADRL", "held-out", "GA3C-CADRL", None),
    ("GA3C-CADRL", "authors' 975", "GA3C-CADRL", None),
    ("Grid-SA-CADRL untrained", "held-out", "Grid-SA-CADRL untrained", None),
]


RL_EPISODES = 6  # of the sample: GA3C-CADRL costs a few tenths of a second an episode


def rl_policy(which, data_home):
    from crowdnav.policies.cadrl import SACADRLPolicy, load_ga3c_network
    from crowdnav.policies.grid_cadrl import GridNetwork, GridSACADRLPolicy

    if which == "GA3C-CADRL":
        return SACADRLPolicy(data_home=data_home)
    # Grid-SA-CADRL as its training starts: no training run needed, and the
    # same sub-goal and observation code as the trained one.
    network = GridNetwork(load_ga3c_network(data_home / "cadrl_ros" / "network_01900000"))
    return GridSACADRLPolicy(network.eval())


def frozen_case(setting, set_name, which, horizon):
    """The records of one frozen case (also what ``freeze_records.py`` stores)."""
    _, _, _, perfect, _ = setting
    if which in ("GA3C-CADRL", "Grid-SA-CADRL untrained"):
        from crowdnav.data import get_data_home

        scene, sets = setting[0], setting[1]
        records = evaluate(rl_policy(which, get_data_home()), scene,
                           sets[set_name].head(RL_EPISODES), seed=0)
        return records[COMPARED].reset_index(drop=True)
    if isinstance(which, float):  # notebook 05's sweep: the oracle over the Perfect table
        which = NoisyOracle(tabled(setting, set_name, perfect), which)
        return replay(setting, set_name, which, horizon, precomputed=False)
    return replay(setting, set_name, predictor(which, perfect), horizon, precomputed=True)


@pytest.mark.parametrize("case,set_name,which,horizon", FROZEN_CASES)
def test_frozen_records(setting, case, set_name, which, horizon):
    want = pd.read_csv(FROZEN)
    want = want[(want["case"] == case) & (want["set"] == set_name)][COMPARED]
    want = want.reset_index(drop=True)
    rl = horizon is None
    assert len(want) == (RL_EPISODES if rl else len(setting[2][set_name]))
    got = frozen_case(setting, set_name, which, horizon)
    pd.testing.assert_frame_equal(got, want, check_dtype=False)


def test_saved_records_are_taken_back_only_for_their_episodes(setting, tmp_path, monkeypatch):
    from crowdnav import provenance
    from crowdnav.evaluate import saved_records
    from crowdnav.prerun import run_reusing

    scene, sets, _, perfect, _ = setting
    episodes = sets["held-out"].head(4)
    policy = DStarLitePolicy(perfect)
    records = evaluate(policy, scene, episodes, seed=0)
    path = tmp_path / "records.csv"
    provenance.save_records(records, path, policy, scene, episodes)  # as notebook 04 saves them

    def expected(e):
        return provenance.of(policy, scene, e)

    pd.testing.assert_frame_equal(saved_records(path, episodes, expected(episodes)), records)
    for other in (sets["held-out"].head(3), sets["authors' 975"].head(4)):
        assert saved_records(path, other, expected(other)) is None
    assert saved_records(tmp_path / "missing.csv", episodes, expected(episodes)) is None

    def evaluated(policy, *args, **kwargs):
        assert policy.predictor is None, "ran an evaluation whose records were saved"
        return evaluate(policy, *args, **kwargs)

    monkeypatch.setattr("crowdnav.prerun.evaluate", evaluated)
    got = run_reusing({"saved": policy, "new": DStarLitePolicy(None)}, scene,
                      episodes, {"saved": path, "new": tmp_path / "missing.csv"})
    assert list(got) == ["saved", "new"]
    pd.testing.assert_frame_equal(got["saved"], records)
    pd.testing.assert_frame_equal(got["new"], evaluate(DStarLitePolicy(None), scene, episodes))


def test_a_rowwise_predictor_is_precomputed_in_blocks_with_the_same_forecasts(setting):
    from crowdnav.features import make_windows
    from crowdnav.predictors import RandomForest

    scene = setting[0]
    forest = RandomForest(n_estimators=3, seed=0).fit_windows(
        make_windows(scene.trajectories).sample(3000, 0))
    steps = range(4100, 4100 + 150)  # more than two blocks
    table = precompute(forest, scene, steps)
    for t in steps:
        ids, past = scene.history(t)
        np.testing.assert_array_equal(table.occupancy(step=t),
                                      forest.occupancy(past, ped_id=ids, step=t), err_msg=t)


def test_a_torch_predictor_is_precomputed_on_one_thread_with_the_same_forecasts(setting):
    import torch

    from crowdnav.features import make_windows
    from crowdnav.predictors import BehaviorCNN

    scene = setting[0]
    cnn = BehaviorCNN(filters=8, epochs=1, seed=0).fit_windows(
        make_windows(scene.trajectories).sample(40, 0))
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        steps = range(4300, 4340)
        table = precompute(cnn, scene, steps)
        assert torch.get_num_threads() == 2  # the caller's setting is back
        for t in steps:
            ids, past = scene.history(t)
            np.testing.assert_array_equal(table.occupancy(step=t),
                                          cnn.occupancy(past, ped_id=ids, step=t), err_msg=t)
    finally:
        torch.set_num_threads(before)
