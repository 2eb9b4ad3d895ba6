"""``crowdnav train``: the stopping rules, resuming after an interrupt, the MANIFEST."""

import json

import pandas as pd
import pytest
import torch

from crowdnav import cache, features, pinned, splits
from crowdnav.predictors import BehaviorCNN
from crowdnav.training import manifest
from crowdnav.training.ppo import PPOTraining, train_seed
from tests.helpers import tiny_grid_settings


@pytest.fixture(scope="module")
def small_windows(grand_central):
    # Some 60 steps of training scenes and 30 of validation scenes.
    split = splits.TimeSplit.from_fractions(grand_central.n_steps, (0.01, 0.005, 0.985))
    return tuple(features.make_windows(split.select(grand_central, part))
                 for part in ("train", "val"))


def _fit(windows, checkpoint=None, on_epoch=None, **params):
    params = {"filters": 2, "epochs": 3, "batch_size": 8, "seed": 3, **params}
    return BehaviorCNN(**params).fit_windows(*windows, digest="d", checkpoint=checkpoint,
                                             on_epoch=on_epoch)


def test_behavior_cnn_resumes_to_the_same_weights(small_windows, tmp_path):
    straight = _fit(small_windows)
    checkpoint = tmp_path / "cnn.pt"

    def interrupt(row):
        if row["epoch"] == 1:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        _fit(small_windows, checkpoint, interrupt)
    assert checkpoint.exists()
    resumed = _fit(small_windows, checkpoint)
    assert resumed.metadata["resumed"] == 1 and resumed.metadata["epochs_run"] == 3
    for name, value in straight.network.state_dict().items():
        assert torch.equal(value, resumed.network.state_dict()[name]), name
    pd.testing.assert_series_equal(straight.history["validation loss"],
                                   resumed.history["validation loss"])


def test_behavior_cnn_stopping_rule(small_windows, tmp_path):
    # A learning rate of zero never improves on the first epoch: patience stops it.
    stuck = _fit(small_windows, lr=0.0, patience=2, epochs=10)
    assert stuck.metadata["stopped"] == "patience" and stuck.metadata["converged"]
    assert stuck.metadata["epochs_run"] == 3 and stuck.metadata["best_epoch"] == 1
    capped = _fit(small_windows, epochs=2)
    assert capped.metadata["stopped"] == "max epochs" and not capped.metadata["converged"]
    # A margin no epoch can beat counts every epoch as stale.
    strict = _fit(small_windows, min_delta=0.99, patience=1, epochs=10)
    assert strict.metadata["epochs_run"] == 2  # the first sets the best, the second is stale


def test_a_corrupt_checkpoint_is_rebuilt(small_windows, tmp_path):
    checkpoint = tmp_path / "cnn.pt"
    checkpoint.write_bytes(b"not a checkpoint")
    with pytest.warns(UserWarning, match="unreadable checkpoint"):
        model = _fit(small_windows, checkpoint, epochs=1)
    assert model.metadata["epochs_run"] == 1 and model.metadata["resumed"] == 0


@pytest.fixture(scope="module")
def tiny_grid(real_data_home):
    return tiny_grid_settings()


def test_grid_sacadrl_resumes_to_the_same_weights(tiny_grid, real_data_home, tmp_path,
                                                  monkeypatch):
    monkeypatch.setenv("CROWDNAV_MODELS", str(tmp_path / "cache-a"))
    straight = train_seed(PPOTraining(max_episodes=12, **tiny_grid),
                                       real_data_home, tmp_path / "a", progress=False)
    monkeypatch.setenv("CROWDNAV_MODELS", str(tmp_path / "cache-b"))
    train_seed(PPOTraining(max_episodes=8, **tiny_grid), real_data_home,
                            tmp_path / "b", progress=False)
    resumed = train_seed(PPOTraining(max_episodes=12, **tiny_grid),
                                      real_data_home, tmp_path / "b", progress=False)
    assert resumed["grid_sacadrl_seed1"]["resumed"] == 1
    a = cache.load_torch(tmp_path / "a" / "grid_sacadrl_seed1.pt")
    b = cache.load_torch(tmp_path / "b" / "grid_sacadrl_seed1.pt")
    for name, value in a["state_dict"].items():
        assert torch.equal(value, b["state_dict"][name]), name
    assert straight["grid_sacadrl_seed1"]["check"] == resumed["grid_sacadrl_seed1"]["check"]
    # The paper-budget snapshot, the log and the MANIFEST entries are written beside it.
    log = pd.read_csv(tmp_path / "b" / "grid_sacadrl_seed1.csv")
    assert list(log["episodes"][:2]) == [0, 4] and log["episodes"].iloc[-1] >= 12
    entries = manifest.read_manifest(tmp_path / "b")
    assert set(entries) == {"grid_sacadrl_seed1", "grid_sacadrl_seed1_4"}
    stopped = entries["grid_sacadrl_seed1"]["stopped"]
    assert stopped["reason"] in ("converged", "max episodes")
    # The best checkpoint is kept: the one the rule's last row names.
    best = int(log["best evaluation"].iloc[-1])
    assert stopped["best at steps"] == log["timesteps"].iloc[best]
    assert stopped["episodes"] == log["episodes"].iloc[best]
    assert stopped["stopped at episodes"] == log["episodes"].iloc[-1]
    # Reproduction reads them back, checked, labelled by where they stopped.
    models = pinned.pinned_robots("grid-sacadrl", tmp_path / "b")
    assert list(models.groups) == [
        "Grid-SA-CADRL, trained to its stopping rule (1 seed)",
        "Grid-SA-CADRL, 4 episodes, the paper's budget (1 seed)"]
    assert models.logs[1]["episodes"].iloc[-1] == log["episodes"].iloc[-1]
    (tmp_path / "b" / "grid_sacadrl_seed1_4.pt").write_bytes(b"tampered")
    with pytest.raises(manifest.ModelFileError, match="grid_sacadrl_seed1_4.pt: sha256"):
        pinned.pinned_robots("grid-sacadrl", tmp_path / "b")


def test_manifest_records_and_verifies(tmp_path):
    weights = tmp_path / "m.pt"
    weights.write_bytes(b"weights")
    item = manifest.entry(weights, command="crowdnav train x", seed=0, data_digest="d",
                          settings={}, wall_seconds=1, processor_seconds=1,
                          stopped={"epoch": 1, "reason": "patience", "converged": True},
                          validation={}, check={})
    manifest.record("m", item, tmp_path)
    assert json.loads((tmp_path / "MANIFEST").read_text())["models"]["m"]["bytes"] == 7
    assert manifest.verify_file("m", tmp_path) == weights
    weights.write_bytes(b"changed")
    with pytest.raises(manifest.ModelFileError, match=r"m\.pt: sha256 .* --retrain"):
        manifest.verify_file("m", tmp_path)
    with pytest.raises(manifest.ModelFileError, match="no entry 'other'"):
        manifest.verify_file("other", tmp_path)


def test_seeds_in_worker_processes_write_the_same_models(tiny_grid, real_data_home, tmp_path,
                                                         monkeypatch):
    from crowdnav.training.ppo import train_seeds

    settings = {k: v for k, v in tiny_grid.items() if k != "seed"}
    monkeypatch.setenv("CROWDNAV_MODELS", str(tmp_path / "cache-here"))
    here = train_seeds([1], real_data_home, tmp_path / "here", progress=False, max_episodes=8,
                       **settings)
    monkeypatch.setenv("CROWDNAV_MODELS", str(tmp_path / "cache-there"))
    there = train_seeds([1], real_data_home, tmp_path / "there", n_jobs=2, progress=False,
                        max_episodes=8, **settings)
    assert here.keys() == there.keys()
    for name in here:
        assert here[name]["sha256"] != "" and (tmp_path / "there" / f"{name}.pt").exists()
        assert here[name]["check"] == there[name]["check"]
    assert manifest.read_manifest(tmp_path / "there").keys() == here.keys()


def test_train_refuses_options_that_do_not_apply(capsys):
    from crowdnav.cli import main

    assert main(["train", "behavior-cnn", "--seeds", "1", "2"]) == 2
    assert "--seeds applies to the RL robots only" in capsys.readouterr().err



def test_behavior_cnn_schedule_and_weight_decay_resume_to_the_same_weights(small_windows,
                                                                           tmp_path):
    # A rate no epoch can improve with: the plateau schedule halves it after
    # three stale epochs, and a run interrupted after the halving resumes
    # with the halved rate and the same weights.
    params = dict(lr=1e-3, weight_decay=1e-2, schedule="plateau", min_delta=0.99,
                  patience=10, epochs=5)
    straight = _fit(small_windows, **params)
    rates = straight.history["learning rate"].tolist()
    assert rates == [1e-3] * 4 + [5e-4]
    checkpoint = tmp_path / "cnn.pt"

    def interrupt(row):
        if row["epoch"] == 4:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        _fit(small_windows, checkpoint, interrupt, **params)
    resumed = _fit(small_windows, checkpoint, **params)
    assert resumed.history["learning rate"].tolist() == rates
    for name, value in straight.network.state_dict().items():
        assert torch.equal(value, resumed.network.state_dict()[name]), name
    # Weight decay changes the weights; an unknown schedule is refused.
    plain = _fit(small_windows, **{**params, "weight_decay": 0.0})
    assert not torch.equal(plain.network.state_dict()["upsample.weight"],
                           straight.network.state_dict()["upsample.weight"])
    with pytest.raises(ValueError, match="schedule"):
        BehaviorCNN(schedule="cosine")
