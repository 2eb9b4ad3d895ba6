"""One conformance test for every predictor, then each one's own property."""

import numpy as np
import pytest

from crowdnav import cache, grid
from crowdnav.data import load_grand_central
from crowdnav.features import features, make_windows, scene_history
from crowdnav.policies import DStarLitePolicy
from crowdnav.predictors import (
    Baseline,
    ConstantVelocity,
    Forecaster,
    NoisyOracle,
    NotFittedError,
    Perfect,
    Predictor,
    RandomForest,
    clone,
    occupancy_from_paths,
)
from crowdnav.predictors.behavior_cnn import BehaviorCNN
from crowdnav.predictors.checks import check_forecaster
from crowdnav.predictors.random_forest import RandomForest as RF
from crowdnav.sim import Episode, Scene, run_episode


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    """Three walkers: a straight line, one standing, one who appears late."""
    folder = tmp_path_factory.mktemp("home") / "grand-central" / "Annotation"
    folder.mkdir(parents=True)
    (folder / "000001.txt").write_text("".join(f"{100 + 30 * i} 300 {20 * i}\n" for i in range(40)))
    (folder / "000002.txt").write_text("".join(f"900 600 {20 * i}\n" for i in range(40)))
    (folder / "000003.txt").write_text("".join(f"{1500 - 25 * i} {200 + 20 * i} {20 * (10 + i)}\n"
                                               for i in range(25)))
    return load_grand_central(folder.parents[1], min_length=1, cache=False)


def make(name, scene):
    if name == "Perfect":
        return Perfect().fit(scene)
    if name == "RandomForest":
        return RandomForest(n_estimators=3, min_samples_leaf=2).fit(scene)
    if name == "BehaviorCNN":
        return BehaviorCNN(filters=4, epochs=1).fit(scene)
    return {"Baseline": Baseline(), "ConstantVelocity": ConstantVelocity()}[name]


ALL = ["Perfect", "Baseline", "ConstantVelocity", "RandomForest", "BehaviorCNN"]


@pytest.mark.parametrize("name", ALL)
def test_interface_conformance(name, scene):
    p = make(name, scene)
    assert isinstance(p, Predictor)
    ids, past = scene_history(scene, 10)  # pedestrian 3 has one point of history
    assert len(ids) == 3
    pred = p.predict(past, ped_id=ids, step=10)
    assert pred.shape == (3, 5, 2) and pred.dtype == np.float64
    assert np.isfinite(pred[:, 0]).all()
    occ = p.occupancy(past, ped_id=ids, step=10)
    assert occ.shape == (5, *grid.SHAPE) and occ.dtype == bool and occ[0].any()
    # No pedestrians present (step 200 is after the recording, for Perfect's look-up).
    empty = np.empty((0, 5, 2))
    assert p.predict(empty, ped_id=np.empty(0, int), step=200).shape == (0, 5, 2)
    assert not p.occupancy(empty, ped_id=np.empty(0, int), step=200).any()
    with pytest.raises(ValueError, match=r"shape \(n, 5, 2\)"):
        p.predict(past[:, :3], ped_id=ids, step=10)


@pytest.mark.parametrize("cls", [Perfect, RandomForest, BehaviorCNN])
def test_predict_before_fit_is_refused(cls):
    with pytest.raises(NotFittedError, match="call fit"):
        cls().predict(np.zeros((1, 5, 2)), ped_id=[1], step=0)


def test_perfect_is_the_recording_and_stops_when_people_leave(scene):
    p = Perfect().fit(scene)
    ids, past = scene_history(scene, 36)
    pred = p.predict(past, ped_id=ids, step=36)
    walker = ids.tolist().index(1)
    np.testing.assert_array_equal(pred[walker, :3, 0], [100 + 30 * k for k in (37, 38, 39)])
    assert np.isnan(pred[walker, 3:]).all()  # gone after step 39
    w = make_windows(scene)
    assert np.array_equal(p.predict(w.past, ped_id=w.ped_id, step=w.step), w.future)
    with pytest.raises(ValueError, match="needs ped_id and step"):
        p.predict(past)
    with pytest.raises(ValueError, match="not in the recording"):
        p.predict(past[:1], ped_id=[99], step=36)


def test_constant_velocity_is_exact_on_a_straight_line():
    past = np.array([[(0, 0), (10, 5), (20, 10), (30, 15), (40, 20)]], float)
    pred = ConstantVelocity().predict(past)
    np.testing.assert_allclose(pred[0], [(50, 25), (60, 30), (70, 35), (80, 40), (90, 45)])


def test_baseline_blocks_the_paper_3x3_and_can_grow():
    past = np.full((1, 5, 2), 15.0 + 30 * 10)  # cell (10, 10)
    occ = Baseline().occupancy(past)
    assert occ[0].sum() == 9 and occ[0, 9:12, 9:12].all() and occ[4].sum() == 9
    grown = Baseline(radius=1, grow=True).occupancy(past)
    assert grown[1].sum() == 25 and grown[4].sum() == 121
    assert Baseline(radius=0).occupancy(past)[0].sum() == 1
    np.testing.assert_array_equal(Baseline().predict(past), past)
    with pytest.raises(ValueError):
        Baseline(radius=-1)


def test_occupancy_marks_the_cell_between_a_two_cell_jump():
    current = np.array([[15.0, 15.0]])  # cell (0, 0)
    future = np.array([[[75.0, 15.0], [75.0, 15.0], [np.nan, np.nan], [15.0, 15.0],
                        [15.0, 15.0]]])
    occ = occupancy_from_paths(current, future)
    assert {tuple(c) for c in np.argwhere(occ[0])} == {(0, 1), (0, 2)}
    assert {tuple(c) for c in np.argwhere(occ[1])} == {(0, 2)}  # stays
    assert not occ[2].any()  # gone
    assert {tuple(c) for c in np.argwhere(occ[3])} == {(0, 0)}  # back
    assert {tuple(c) for c in np.argwhere(occ[4])} == {(0, 0)}


def test_random_forest_round_trip_and_version_check(scene, tmp_path):
    model = RandomForest(n_estimators=3).fit(scene)
    path = model.save(tmp_path / "rf.joblib")
    again = RF.load(path)
    _, past = scene_history(scene, 20)
    np.testing.assert_array_equal(again.predict(past), model.predict(past))
    assert again.metadata["n_windows"] == model.metadata["n_windows"] > 0
    same = {"n_windows": model.metadata["n_windows"], "params": model.metadata["params"]}
    assert RF.load(path, expect=same).metadata == model.metadata
    with pytest.raises(ValueError, match="n_windows is"):
        RF.load(path, expect={"n_windows": model.metadata["n_windows"] + 1})
    with pytest.raises(FileNotFoundError, match="notebook 03"):
        RF.load(tmp_path / "missing.joblib")
    import joblib

    saved = joblib.load(path)
    saved["metadata"]["sklearn"] = "0.0.1"
    joblib.dump(saved, tmp_path / "old.joblib")
    cache.trust_file(tmp_path / "old.joblib")  # written here, by hand
    with pytest.raises(ValueError, match="scikit-learn 0.0.1"):
        RF.load(tmp_path / "old.joblib")
    saved["metadata"]["format"] = 0
    joblib.dump(saved, tmp_path / "older.joblib")
    cache.trust_file(tmp_path / "older.joblib")
    with pytest.raises(ValueError, match="model format 0"):
        RF.load(tmp_path / "older.joblib")
    (tmp_path / "junk.joblib").write_bytes(b"junk")
    with pytest.raises(cache.UntrustedFile, match="not loaded"):  # from elsewhere: unread
        RF.load(tmp_path / "junk.joblib")
    cache.trust_file(tmp_path / "junk.joblib")
    with pytest.raises(ValueError, match="not a readable crowdnav model"):
        RF.load(tmp_path / "junk.joblib")


def test_random_forest_beats_constant_position_on_validation(real_data_home):
    from crowdnav import metrics, splits

    t = load_grand_central(real_data_home)
    split = splits.RandomSplit.from_trajectories(t, seed=0)
    train = make_windows(split.select(t, "train")).sample(5000, 0)
    val = make_windows(split.select(t, "val")).sample(5000, 1)
    model = RandomForest(n_estimators=10, n_jobs=2).fit_windows(train)
    assert metrics.skill_score(val.future, model.predict(val.past), val.current) > 0.5


def test_random_forest_predictions_are_the_one_thread_ones_for_any_n_jobs(scene):
    # scikit-learn's threaded predict adds the trees in the order their threads
    # finish, which moved the last digit of a committed error table between runs.
    model = RandomForest(n_estimators=7, min_samples_leaf=2).fit(scene)
    _, past = scene_history(scene, 20)
    one = model.predict(past)
    model._model.n_jobs = 1
    sklearn_one = past[:, -1:, :] + model._model.predict(features(past)).reshape(one.shape)
    assert np.array_equal(one, sklearn_one)
    for n_jobs in (2, 3, 16):
        model.n_jobs = n_jobs
        assert np.array_equal(model.predict(past), one), n_jobs


def test_perfect_occupancy_includes_people_who_enter_within_the_horizon(scene):
    ids, past = scene_history(scene, 8)  # pedestrian 3 enters at step 10
    assert 3 not in ids.tolist()
    occ = Perfect().fit(scene).occupancy(past, ped_id=ids, step=8)
    entering = grid.px_to_cell([1500, 200])
    assert occ[1, entering[0], entering[1]] and not occ[0, entering[0], entering[1]]


def test_behavior_cnn_round_trip_and_format_check(scene, tmp_path):
    model = BehaviorCNN(filters=4, epochs=2).fit(scene)
    path = model.save(tmp_path / "bcnn.pt")
    again = BehaviorCNN.load(path, expect={"n_windows": model.metadata["n_windows"]})
    _, past = scene_history(scene, 20)
    np.testing.assert_array_equal(again.predict(past, step=20), model.predict(past, step=20))
    assert len(again.history) == 2
    with pytest.raises(ValueError, match="n_windows is"):
        BehaviorCNN.load(path, expect={"n_windows": -1})


def test_a_grown_forest_is_the_fresh_fit_and_tuning_returns_it(scene):
    from crowdnav import metrics
    from crowdnav.predictors.random_forest import tune

    windows = make_windows(scene)
    _, past = scene_history(scene, 20)
    small = RandomForest(n_estimators=2, min_samples_leaf=2).fit_windows(windows)
    grown = small.grown(5, windows)
    fresh = RandomForest(n_estimators=5, min_samples_leaf=2).fit_windows(windows)
    np.testing.assert_array_equal(grown.predict(past), fresh.predict(past))
    assert len(small._model.estimators_) == 2  # left as it was
    with pytest.raises(ValueError, match="cannot grow"):
        grown.grown(3, windows)
    grid = {"n_estimators": [2, 5], "min_samples_leaf": [1, 2]}
    table, best = tune(windows, windows, grid, return_best=True)
    assert len(table) == 4 and list(table.columns[:2]) == ["n_estimators", "min_samples_leaf"]
    top = table.iloc[0]
    again = RandomForest(n_estimators=int(top["n_estimators"]),
                         min_samples_leaf=int(top["min_samples_leaf"])).fit_windows(windows)
    np.testing.assert_array_equal(best.predict(past), again.predict(past))
    for _, row in table.iterrows():
        forest = RandomForest(n_estimators=int(row["n_estimators"]),
                              min_samples_leaf=int(row["min_samples_leaf"])).fit_windows(windows)
        assert row["nmse"] == metrics.nmse(windows.future, forest.predict(windows.past))


def test_behavior_cnns_trained_in_the_background_are_those_trained_here(scene, tmp_path,
                                                                         monkeypatch):
    from crowdnav import models, pinned

    monkeypatch.setenv("CROWDNAV_MODELS", str(tmp_path / "models"))
    windows = make_windows(scene)
    parts = {"a": {"train": windows, "val": windows}, "b": {"train": windows, "val": windows}}
    params = {"filters": 4, "epochs": 1}
    training = pinned.start_behavior_cnns(parts, params, seed=1, n_jobs=2)
    here = BehaviorCNN(seed=1, **params).fit_windows(windows, windows)
    got = training.result()
    assert list(got) == ["a", "b"]
    _, past = scene_history(scene, 20)
    for model in got.values():
        np.testing.assert_array_equal(model.predict(past, step=20), here.predict(past, step=20))
    assert models.cnn_path("a").exists()  # saved, so the next run loads them
    again = pinned.start_behavior_cnns(parts, params, seed=1, n_jobs=2).result()
    assert again["b"].metadata == got["b"].metadata


class HalfSpeed(Predictor):
    """The extension of docs/running.md: one class with a ``predict``."""

    name = "HalfSpeed"

    def predict(self, past, ped_id=None, step=None):
        velocity = 0.5 * (past[:, -1] - past[:, -2])
        return past[:, -1:] + np.arange(1, 6)[None, :, None] * velocity[:, None]


class Ahead(Predictor):
    """An extension with a parameter of its own, kept as scikit-learn keeps them."""

    name = "Ahead"

    def __init__(self, steps: int = 1, scale: float = 1.0):
        self.steps = steps
        self.scale = scale

    def predict(self, past, ped_id=None, step=None):
        velocity = self.scale * (past[:, -1] - past[:, -2])
        return past[:, -1:] + self.steps * np.arange(1, 6)[None, :, None] * velocity[:, None]


CONTRACT = {
    "Perfect": lambda: Perfect(),
    "Baseline": lambda: Baseline(radius=2, grow=True),
    "ConstantVelocity": lambda: ConstantVelocity(),
    "RandomForest": lambda: RandomForest(n_estimators=3, min_samples_leaf=2, seed=4),
    "BehaviorCNN": lambda: BehaviorCNN(filters=4, epochs=1, lr=2e-3),
    "HalfSpeed": lambda: HalfSpeed(),
    "Ahead": lambda: Ahead(steps=2, scale=0.5),
}


@pytest.mark.parametrize("name", CONTRACT)
def test_every_predictor_keeps_the_contract(name, scene):
    check_forecaster(CONTRACT[name](), scene, step=10)


def test_the_noisy_oracle_is_a_forecaster_of_cells_not_of_positions(scene):
    oracle = NoisyOracle(Perfect().fit(scene), 0.5)
    assert isinstance(oracle, Forecaster) and not isinstance(oracle, Predictor)
    assert not hasattr(oracle, "predict")
    check_forecaster(oracle, scene, step=10)
    assert oracle.set_params(p=0.25).name == "noisy oracle p=0.25"
    with pytest.raises(ValueError, match="probability"):
        oracle.set_params(p=2)
    assert clone(oracle).oracle is oracle.oracle  # the fitted oracle is shared, not refitted


def test_parameters_come_from_init_and_are_checked_there():
    forest = RandomForest(n_estimators=7, n_jobs=2)
    assert forest.get_params() == {"n_estimators": 7, "min_samples_leaf": 5, "max_features": 1.0,
                                   "seed": 0, "n_jobs": 2}
    assert repr(Baseline()) == "Baseline(radius=1, grow=False)"
    assert forest.set_params(n_jobs=1) is forest and forest.n_jobs == 1
    with pytest.raises(ValueError, match="no parameter depth; its parameters: n_estimators"):
        forest.set_params(depth=3)
    with pytest.raises(ValueError, match="at least 1"):
        forest.set_params(n_estimators=0)
    cnn = BehaviorCNN(epochs=3.0)
    assert cnn.get_params()["epochs"] == 3 and type(cnn.get_params()["epochs"]) is int
    assert clone(cnn).get_params() == cnn.get_params()


def test_metadata_params_are_those_it_always_had(scene):
    """The cache keys: a forest's leave n_jobs out; Behavior-CNN's are all seven, in order."""
    forest = RandomForest(n_estimators=3, min_samples_leaf=2, n_jobs=1).fit(scene)
    assert forest.metadata["params"] == {"n_estimators": 3, "min_samples_leaf": 2,
                                         "max_features": 1.0, "seed": 0}
    assert forest.metadata["params"] == forest.model_params()  # the cache key of notebook 03
    assert list(BehaviorCNN().model_params()) == ["filters", "epochs", "batch_size", "lr",
                                                  "patience", "min_delta", "seed"]


def test_a_predictor_must_name_its_parameters():
    class Loose(Predictor):
        def __init__(self, **kwargs):
            self.kwargs = kwargs

    with pytest.raises(TypeError, match="names each of its parameters"):
        Loose().get_params()


class Counting(Forecaster):
    """A forecaster of cells from the step alone that counts its episodes."""

    name = "Counting"
    uses_history = False

    def __init__(self):
        self.episodes, self.asked = 0, []

    def reset(self, rng=None):
        self.episodes += 1

    def occupancy(self, past=None, ped_id=None, step=None):
        self.asked.append(past)
        return np.zeros((5, *grid.SHAPE), dtype=bool)


def test_dstar_lite_resets_its_forecaster_and_spares_it_the_histories(scene):
    """Forecaster's contract, read without probing: reset at every episode, and no
    histories for one that does not use them."""
    forecaster = Counting()
    policy = DStarLitePolicy(forecaster, horizon=1)
    replay = Scene(scene, np.ones(grid.SHAPE, bool))
    for _ in range(2):
        run_episode(policy, replay, Episode(0, (5, 5), (5, 9), 4))
    assert forecaster.episodes == 2
    assert forecaster.asked and all(past is None for past in forecaster.asked)
    assert DStarLitePolicy(None).name == "D* Lite + no prediction"
    assert run_episode(DStarLitePolicy(None), replay, Episode(0, (5, 5), (5, 9), 4))["reached"]


def test_a_parameter_not_kept_is_named():
    class Hidden(Predictor):
        def __init__(self, k: int = 1):
            self._k = k

    with pytest.raises(AttributeError, match="keeps no attribute 'k'"):
        Hidden().get_params()
    assert repr(Hidden()) == "Hidden(...)"
