"""SocialGRU: the sequence predictor with an occupancy pooling grid, and its
calibrated occupancy forecast."""

import dataclasses

import numpy as np
import pandas as pd
import pytest
import torch

from crowdnav import grid
from crowdnav.data import load_grand_central
from crowdnav.features import make_windows, scene_history
from crowdnav.predictors.base import histories_of_steps, occupancy_from_paths, pack
from crowdnav.predictors.checks import check_forecaster
from crowdnav.predictors.social_gru import (
    HISTORY,
    POOL,
    Recording,
    SocialGRU,
    cell_probabilities,
    inputs_from_past,
    inputs_from_recording,
    path_probabilities,
)
from crowdnav.sim import Scene
from crowdnav.training import manifest
from crowdnav.training.behavior_cnn import protocol_windows
from crowdnav.training.social_gru import SocialGRUTraining, TauRule, tau_sweep


def _write(folder, walkers):
    folder.mkdir(parents=True)
    for i, points in enumerate(walkers, 1):
        (folder / f"{i:06d}.txt").write_text("".join(f"{x} {y} {20 * s}\n" for x, y, s in points))
    return load_grand_central(folder.parents[1], min_length=1, cache=False)


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """A walker, one standing still, one who shares the stander's cell from
    step 12, and one arriving late."""
    folder = tmp_path_factory.mktemp("home") / "grand-central" / "Annotation"
    return _write(folder, [
        [(100 + 30 * i, 300, i) for i in range(40)],
        [(900, 600, i) for i in range(40)],
        [(1500 - 25 * i, 200 + 20 * i, 10 + i) for i in range(25)],
        [(905 if i >= 12 else 800 + 9 * i, 605, i) for i in range(40)],
    ])


def small(**kw):
    return SocialGRU(hidden=8, pool_embed=4, epochs=1, batch_size=16, **kw)


def test_keeps_the_contract(recording):
    check_forecaster(small(), recording, step=20)
    check_forecaster(small(tau=0.3), recording, step=20)


def test_reads_eight_steps_back_and_nothing_after(recording):
    model = small().fit(recording)
    ids, past = scene_history(recording, 20)
    base = model.predict(past, ped_id=ids, step=20)
    walker = int(np.flatnonzero(ids == recording.ped_id[0])[0])
    for row, changes in ((20 - HISTORY + 1, True), (20 - HISTORY, False), (25, False)):
        moved = dataclasses.replace(recording, xy=recording.xy.copy())
        moved.xy[row] += (60.0, 30.0)  # the walker's row at that step (it starts at step 0)
        other = model.observe(moved).predict(past, ped_id=ids, step=20)
        assert (not np.allclose(other[walker], base[walker])) == changes, row
    model.observe(recording)
    # Without the recording (no ids) it reads the 5 steps of the contract alone.
    alone = model.predict(past)
    assert alone.shape == base.shape and not np.allclose(alone[walker], base[walker])


def test_the_pooling_grid_counts_the_others_sharing_a_cell_too(recording):
    rec = Recording(recording)
    ids, past = scene_history(recording, 20)
    xy, pools, known = inputs_from_recording(rec, ids, np.full(len(ids), 20))
    assert known.all() and pools.shape == (len(ids), HISTORY, POOL * POOL)
    np.testing.assert_array_equal(xy[:, -5:], past)
    centre = (POOL * POOL) // 2
    stander = int(np.flatnonzero(ids == recording.ped_id[1])[0])
    sharer = int(np.flatnonzero(ids == recording.ped_id[3])[0])
    assert pools[stander, -1, centre] == 1 and pools[sharer, -1, centre] == 1
    assert pools[stander, -1].sum() == 1  # nobody else within four cells
    walker = int(np.flatnonzero(ids == recording.ped_id[0])[0])
    assert pools[walker, -1].sum() == 0
    # From the histories alone the same grids at the 5 steps the contract gives.
    xy5, pools5 = inputs_from_past(past, np.full(len(ids), 20))
    np.testing.assert_array_equal(pools5[:, -5:], pools[:, -5:])


def test_cell_probabilities_sum_up_and_join_pedestrians():
    current = np.array([[915.0, 495.0]])
    mean = np.zeros((1, 5, 2))
    p = cell_probabilities(current, mean, np.full((1, 5, 2), 0.01), [0], 1)[0]
    assert p.shape == (5, *grid.SHAPE)
    assert p[0, 16, 30] == pytest.approx(1.0) and p[0].sum() == pytest.approx(1.0)
    wide = cell_probabilities(current, mean, np.full((1, 5, 2), 0.8), [0], 1)[0]
    assert wide[2].sum() == pytest.approx(1.0, abs=1e-4) and wide[2, 16, 30] < 0.5
    two = cell_probabilities(np.repeat(current, 2, 0), np.zeros((2, 5, 2)),
                             np.full((2, 5, 2), 0.8), [0, 0], 1)[0]
    np.testing.assert_allclose(two, 1 - (1 - wide) ** 2, atol=1e-12)


@pytest.mark.parametrize("tau, chance", [(None, "paths"), (0.2, "paths"), (0.2, "cells")])
def test_the_table_in_blocks_is_the_step_by_step_answer(recording, tau, chance, monkeypatch):
    monkeypatch.setattr("crowdnav.predictors.social_gru.TABLE_BLOCK", 7)
    model = small(tau=tau, chance=chance).fit(recording)
    scene = Scene(recording, walkable=np.ones(grid.SHAPE, bool))
    steps = np.arange(5, 30)
    table = model.occupancy_table(scene, steps)
    for i, t in enumerate(steps):
        ids, past = scene_history(recording, int(t))
        expected = model.occupancy(past, ped_id=ids, step=int(t))
        np.testing.assert_array_equal(table[i], pack(expected[None])[0])


def test_saved_as_tensors_and_read_with_weights_only(recording, tmp_path):
    model = small().fit(recording)
    path = model.save(tmp_path / "m.pt")
    raw = torch.load(path, weights_only=True)  # tensors and plain values: no code runs
    assert set(raw) >= {"tensors", "json", "sha256"}
    back = SocialGRU.load(path, tau=0.4).observe(recording)
    assert back.tau == 0.4 and back.model_params() == model.model_params()
    ids, past = scene_history(recording, 20)
    np.testing.assert_array_equal(back.predict(past, ids, 20), model.predict(past, ids, 20))


def test_training_resumes_to_the_same_weights(recording, tmp_path):
    windows = make_windows(recording)
    rec = Recording(recording)
    half = windows.subset(np.arange(0, len(windows), 2))
    rest = windows.subset(np.arange(1, len(windows), 2))
    whole = SocialGRU(hidden=8, pool_embed=4, epochs=3, batch_size=8).fit_windows(half, rest, rec)
    cut = SocialGRU(hidden=8, pool_embed=4, epochs=2, batch_size=8).fit_windows(
        half, rest, rec, checkpoint=tmp_path / "c.pt")
    assert cut.metadata["stopped"] == "max epochs"
    resumed = SocialGRU(hidden=8, pool_embed=4, epochs=3, batch_size=8).fit_windows(
        half, rest, rec, checkpoint=tmp_path / "c.pt")
    assert resumed.metadata["resumed"] == 1 and resumed.metadata["epochs_run"] == 3
    for a, b in zip(whole.network.state_dict().values(), resumed.network.state_dict().values()):
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    # The schedule: the learning rate halves after each epoch that does not beat the best.
    lrs = whole.history["learning rate"].to_numpy()
    assert lrs[0] == whole.lr and (np.diff(lrs) <= 0).all()


def test_tau_rule_and_sweep(recording):
    # 100 occupied cells a step; misses 10, 30, 60 and false alarms 40, 12, 4.
    sweep = pd.DataFrame({"tau": [0.1, 0.3, 0.5], "hit rate": [0.9, 0.7, 0.4],
                          "marked per step": [130.0, 82.0, 44.0], "occupied per step": 100.0})
    np.testing.assert_allclose(TauRule().cost(sweep), [50, 42, 64])
    assert TauRule().choose(sweep) == 0.3 and TauRule(false_alarm=0.1).choose(sweep) == 0.1
    assert TauRule(miss=0.1).choose(sweep) == 0.5
    model = small().fit(recording)
    scene = Scene(recording, walkable=np.ones(grid.SHAPE, bool))
    out = tau_sweep(model, scene, np.arange(5, 30), taus=(0.05, 0.5, 0.95))
    assert (np.diff(out["hit rate"]) <= 0).all() and (np.diff(out["marked per step"]) <= 0).all()
    with pytest.raises(ValueError, match="protocol"):
        SocialGRUTraining(protocol="by eye")
    with pytest.raises(ValueError, match="tau"):
        SocialGRU(tau=1.5)


def test_histories_of_steps_feed_the_same_inputs(recording):
    index, ids, past = histories_of_steps(recording, np.array([20]))
    xy, _, known = inputs_from_recording(Recording(recording), ids, np.full(len(ids), 20))
    np.testing.assert_array_equal(xy[:, -5:], past)


@pytest.mark.parametrize("hours", [float("nan"), float("inf"), 0.0, -1.0])
def test_training_refuses_a_time_cap_that_never_stops(hours):
    # cpu >= nan is never true: a nan cap would train without one.
    with pytest.raises(ValueError, match="max_hours"):
        SocialGRUTraining(max_hours=hours)


def test_training_writes_the_model_cache_in_one_step_and_keeps_a_converged_model(
        recording, tmp_path, monkeypatch):
    from crowdnav.training import social_gru as training

    monkeypatch.setenv("CROWDNAV_MODELS", str(tmp_path / "cache-models"))
    windows = make_windows(recording)
    halves = (windows.subset(np.arange(0, len(windows), 2)),
              windows.subset(np.arange(1, len(windows), 2)), "digest")
    monkeypatch.setattr(training, "protocol_windows", lambda *a, **k: halves)
    monkeypatch.setattr(training, "recording", lambda *a, **k: recording)
    pinned = manifest.default_models_dir() / manifest.MANIFEST
    before = pinned.read_bytes()
    config = SocialGRUTraining(hidden=8, pool_embed=4, batch_size=16, max_epochs=1)
    item = training.train_social_gru(config, progress=False)
    assert pinned.read_bytes() == before  # models/ is written only when named
    out = manifest.trained_dir()
    assert manifest.read_manifest(out)[config.name] == item
    manifest.verify_all(out)
    assert item["commits"] and not item["stopped"]["converged"]
    # A converged model there is not replaced by this one-epoch run without force.
    converged = {**item, "stopped": {**item["stopped"], "converged": True}}
    manifest.record(config.name, converged, out)
    weights = (out / item["file"]).read_bytes()
    with pytest.raises(manifest.ModelFileError, match="--force"):
        training.train_social_gru(config, progress=False)
    assert manifest.read_manifest(out)[config.name] == converged
    assert (out / item["file"]).read_bytes() == weights
    again = training.train_social_gru(config, progress=False, force=True)
    assert manifest.read_manifest(out)[config.name] == again and again["resumed"] == 1


PINNED = sorted(n for n, e in manifest.read_manifest().items() if e["kind"] == "social-gru")


@pytest.mark.parametrize("name", PINNED)
def test_pinned_social_gru_gives_its_recorded_loss(name, real_data_home):
    from crowdnav.training import social_gru as training

    item = manifest.read_manifest()[name]
    model = training.pinned_social_gru(item["protocol"], item["seed"])
    assert model.metadata["stopped"] == item["stopped"]["reason"]
    (val,) = protocol_windows(item["protocol"], real_data_home, training.SPLIT_SEED,
                              parts=("val",))[:1]
    got = training.check_numbers(model, val, training.recording(real_data_home))
    assert got["n_windows"] == item["check"]["n_windows"]
    assert got["loss"] == pytest.approx(item["check"]["loss"], rel=1e-5)


def test_path_chances_mark_what_the_paths_mark():
    current = np.array([[915.0, 495.0], [305.0, 305.0]])
    mean = np.zeros((2, 5, 2))
    mean[0, :, 0] = 2.0 * np.arange(1, 6)  # two cells a step to the right
    sure = path_probabilities(current, mean, np.full((2, 5, 2), 1e-6), [0, 0], 1)[0]
    expected = occupancy_from_paths(current, current[:, None] + 30 * mean)
    np.testing.assert_array_equal(sure > 0.5, expected)
    assert set(np.unique(sure)) <= {0.0, 1.0} or np.allclose(sure[sure > 0], 1)
    # Wider: some paths stray, so the chances spread over more cells, each below one.
    wide = path_probabilities(current, mean, np.full((2, 5, 2), 0.7), [0, 0], 1)[0]
    assert (wide > 0).sum() > (sure > 0).sum() and wide.max() < 1
    np.testing.assert_array_equal(path_probabilities(current[:0], mean[:0], mean[:0], [], 2),
                                  np.zeros((2, 5, *grid.SHAPE)))


def test_errors_across_seeds_and_their_sentence():
    from crowdnav.findings import seeds_found
    from crowdnav.training.social_gru import across_seeds

    errors = pd.DataFrame({
        "protocol": ["time split"] * 5,
        "predictor": ["RandomForest", "SocialGRU seed0", "SocialGRU seed1", "SocialGRU seed2",
                      "BehaviorCNN seed0"],
        "NMSE (paper formula)": [0.012, 0.011, 0.013, 0.0115, 0.015],
        "ADE (px)": [20.0, 17.0, 18.0, 19.0, 25.0], "FDE (px)": [40.0, 30.0, 31.0, 35.0, 50.0]})
    table = across_seeds(errors)
    row = table.loc[("time split", "SocialGRU")]
    assert row["seeds"] == 3 and row["NMSE (paper formula) min"] == 0.011
    assert row["NMSE (paper formula) max"] == 0.013 and row["ADE (px)"] == 18.0
    assert table.loc[("time split", "BehaviorCNN"), "seeds"] == 1
    (line,) = seeds_found(table)  # one seed only: no sentence for Behavior-CNN
    assert "SocialGRU, time split" in line and "the seeds' values on both sides of it" in line
    assert "ADE 18.0 [17.0, 19.0] against 20.0, every seed's value below it" in line
    # Point values beside one another are no verdict: the sentence says so.
    assert "point values, not a verdict" in line and "paired test" in line
