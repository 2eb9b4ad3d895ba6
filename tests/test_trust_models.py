"""Model files, checkpoints and cache entries: nothing from elsewhere runs code as it
loads, damage is caught by a digest, and ``models/`` is written only on purpose.

Every loader is handed a planted payload -- a pickle whose unpickling creates a
marker file -- and no marker may appear.  The same payload loaded where the user
trusts it (``--trust-model``) does create the marker, which shows the payload is real.
"""

import json
import os
import shutil
from pathlib import Path

import joblib
import numpy as np
import pandas as pd
import pytest
import torch

from crowdnav import cache, data, pinned, reproduce
from crowdnav.cli import main
from crowdnav.training import manifest
from tests.helpers import fake_grid_sacadrl_training, tiny_grid_settings

PINNED = manifest.default_models_dir()


class Payload:
    """Unpickling this creates ``marker`` (``open(marker, "w")``): code ran."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


@pytest.fixture
def marker(tmp_path):
    return tmp_path / "payload-ran"


@pytest.fixture
def own_cache(tmp_path, monkeypatch):
    """A fresh cache (and so a fresh record of what this machine wrote)."""
    monkeypatch.setenv("CROWDNAV_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv("CROWDNAV_MODELS", raising=False)
    monkeypatch.setattr(cache, "_TRUSTED", set())
    return tmp_path / "cache"


def evil_torch(path, marker):
    torch.save({"metadata": Payload(marker), "state_dict": {}}, path)
    return path


def evil_joblib(path, marker):
    path.parent.mkdir(parents=True, exist_ok=True)
    joblib.dump({"metadata": {"format": 1}, "model": Payload(marker)}, path)
    return path


# ----------------------------------------------------------------- no code runs

@pytest.mark.parametrize("how", [["--predictor", "behavior-cnn"], ["--policy", "grid-sacadrl"],
                                 ["--policy", "ego-grid"], ["--policy", "residual-rf"]])
def test_evaluate_model_runs_no_code_in_a_torch_file(how, tmp_path, marker, own_cache, capsys,
                                                     real_data_home):
    evil = evil_torch(tmp_path / "evil.pt", marker)
    code = main(["evaluate", *how, "--model", str(evil), "--n", "1", "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and not marker.exists()
    assert str(evil) in err and "not loaded" in err and len(err.strip().splitlines()) == 1


def test_evaluate_refuses_a_forest_from_elsewhere_unless_trusted(tmp_path, marker, own_cache,
                                                                 capsys, real_data_home):
    evil = evil_joblib(tmp_path / "evil.joblib", marker)
    args = ["evaluate", "--predictor", "random-forest", "--model", str(evil), "--n", "1",
            "--quiet"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert not marker.exists()
    assert "--trust-model" in err and str(evil) in err and len(err.strip().splitlines()) == 1
    # Trusted by the user, the same file does run its code: the payload is real.
    main([*args, "--trust-model"])
    assert marker.exists()


def test_a_joblib_file_this_machine_wrote_loads_and_one_from_elsewhere_does_not(
        tmp_path, own_cache, monkeypatch):
    path = cache.save_model(tmp_path / "f.joblib", {"format": 1}, joblib.dump, model=[1, 2])
    saved, meta = cache.load_model(path, cache.load_joblib)
    assert saved["model"] == [1, 2] and meta == {"format": 1}
    monkeypatch.setenv("CROWDNAV_CACHE", str(tmp_path / "another-machine"))
    with pytest.raises(cache.UntrustedFile, match="--trust-model"):
        cache.load_joblib(path)
    cache.trust_file(path)
    assert cache.load_joblib(path)["model"] == [1, 2]


def test_a_planted_forest_in_the_model_cache_is_rebuilt_unread(tmp_path, marker, own_cache):
    from crowdnav.predictors import RandomForest

    path = evil_joblib(data.models_dir() / "random_forest_time_split.joblib", marker)
    with pytest.warns(cache.CacheWarning, match="neither one crowdnav wrote"):
        got = cache.cached(path, RandomForest.load, lambda: "rebuilt")
    assert got == "rebuilt" and not marker.exists()


def test_a_planted_checkpoint_is_not_resumed(tmp_path, marker, own_cache):
    evil = evil_torch(tmp_path / "checkpoint.pt", marker)
    with pytest.warns(cache.CacheWarning, match="unreadable checkpoint.*not loaded"):
        assert cache.load_checkpoint(evil, {}) is None
    assert not marker.exists()


def test_a_planted_checkpoint_is_not_resumed_by_training(tmp_path, marker, own_cache,
                                                         small_windows):
    from crowdnav.predictors import BehaviorCNN

    evil = evil_torch(tmp_path / "cnn.pt", marker)
    with pytest.warns(cache.CacheWarning, match="unreadable checkpoint"):
        model = BehaviorCNN(filters=2, epochs=1, batch_size=8).fit_windows(
            *small_windows, digest="d", checkpoint=evil)
    assert model.metadata["resumed"] == 0 and not marker.exists()


def test_a_planted_pickle_in_the_cache_is_rebuilt_unread(tmp_path, marker, own_cache):
    import hashlib
    import pickle

    # A well-formed entry (its digest matches), written elsewhere.
    payload = pickle.dumps({"key": 1, "value": Payload(marker)})
    path = tmp_path / "records.pkl"
    path.write_bytes(b"crowdnav pickle sha256 " + hashlib.sha256(payload).hexdigest().encode()
                     + b"\n" + payload)
    with pytest.warns(cache.CacheWarning, match="not unpickled"):
        got = cache.cached(path, cache.load_pickle, lambda: "rebuilt")
    assert got == "rebuilt" and not marker.exists()
    # What this machine saves, it reads back.
    cache.save_pickle({"x": 1}, path)
    assert cache.load_pickle(path) == {"x": 1}


def test_manifest_upgrade_never_unpickles_a_file_the_manifest_does_not_list(tmp_path, marker):
    folder = tmp_path / "models"
    folder.mkdir()
    weights = folder / "m.pt"
    torch.save({"metadata": {"format": 1}, "state_dict": {"w": torch.ones(2)}}, weights)
    item = _entry(weights, converged=True)
    manifest.record("m", item, folder)
    evil_torch(weights, marker)  # swapped in after the MANIFEST was written
    with pytest.raises(manifest.ModelFileError, match="sha256"):
        manifest.upgrade(folder)
    assert not marker.exists()


# ------------------------------------------------------------ digests on load

def test_a_flipped_byte_in_the_middle_of_a_checkpoint_is_caught(tmp_path):
    path = tmp_path / "checkpoint.pt"
    weights = {"w": torch.arange(20000, dtype=torch.float32)}
    cache.save_checkpoint({"key": {"a": 1}, "network": weights}, path)
    assert torch.equal(cache.load_checkpoint(path, {"key": {"a": 1}})["network"]["w"],
                       weights["w"])
    blob = bytearray(path.read_bytes())
    blob[len(blob) // 2] ^= 0x01
    path.write_bytes(bytes(blob))
    with pytest.warns(cache.CacheWarning, match="do not match their digest"):
        assert cache.load_checkpoint(path, {"key": {"a": 1}}) is None
    with pytest.raises(cache.CorruptEntry):
        cache.load_torch(path)


def test_a_checkpoint_of_other_code_starts_afresh_unless_resume_anyway(tmp_path, monkeypatch):
    path = tmp_path / "checkpoint.pt"
    cache.save_checkpoint({"key": 1, "episodes": 7}, path)
    assert cache.load_checkpoint(path, {"key": 1})["episodes"] == 7
    monkeypatch.setattr(cache, "source_digest", lambda: "f" * 64)  # the code moved on
    monkeypatch.delenv(cache.RESUME_ANYWAY, raising=False)
    with pytest.warns(cache.CacheWarning, match="written by other code.*starts afresh") as seen:
        assert cache.load_checkpoint(path, {"key": 1}) is None
    assert len(seen) == 1
    with pytest.warns(cache.CacheWarning, match="resumed all the same"):
        assert cache.load_checkpoint(path, {"key": 1}, resume_anyway=True)["episodes"] == 7
    monkeypatch.setenv(cache.RESUME_ANYWAY, "1")  # what `crowdnav train --resume-anyway` sets
    with pytest.warns(cache.CacheWarning, match="resumed all the same"):
        assert cache.load_checkpoint(path, {"key": 1})["episodes"] == 7


def test_training_resumed_under_other_code_says_so_and_starts_afresh(tmp_path, monkeypatch,
                                                                     small_windows):
    from crowdnav.predictors import BehaviorCNN

    def fit(checkpoint, epochs):
        return BehaviorCNN(filters=2, epochs=epochs, batch_size=8, seed=3).fit_windows(
            *small_windows, digest="d", checkpoint=checkpoint)

    checkpoint = tmp_path / "cnn.pt"
    fit(checkpoint, 1)
    assert fit(checkpoint, 2).metadata["resumed"] == 1  # same code: resumed
    monkeypatch.setattr(cache, "source_digest", lambda: "0" * 64)
    monkeypatch.delenv(cache.RESUME_ANYWAY, raising=False)
    with pytest.warns(cache.CacheWarning, match="written by other code"):
        fresh = fit(checkpoint, 3)
    assert fresh.metadata["resumed"] == 0 and fresh.metadata["epochs_run"] == 3


def test_checkpoints_carry_the_commits_they_were_trained_under(tmp_path, monkeypatch):
    path = tmp_path / "checkpoint.pt"
    monkeypatch.setattr(cache, "_COMMIT", ["aaa"])
    assert cache.load_checkpoint(path, {}) is None  # afresh
    cache.save_checkpoint({"n": 1}, path)
    monkeypatch.setattr(cache, "_COMMIT", ["bbb"])  # a later session, resuming
    assert cache.load_checkpoint(path, {})["n"] == 1
    assert cache.checkpoint_commits(path) == ["aaa", "bbb"]
    cache.save_checkpoint({"n": 2}, path)
    assert cache.load_torch(path)["commits"] == ["aaa", "bbb"]
    monkeypatch.setattr(cache, "_COMMIT", ["ccc"])
    assert cache.load_checkpoint(path.with_name("other.pt"), {}) is None
    assert cache.checkpoint_commits(path.with_name("other.pt")) == ["ccc"]  # afresh


def test_the_annotation_cache_swapped_for_another_valid_file_is_rebuilt(write_annotations,
                                                                        own_cache):
    from crowdnav.data import grand_central, load_grand_central

    a_home = write_annotations({"000001.txt": "100 200 0\n130 200 20\n160 200 40\n"})
    a = load_grand_central(a_home, min_length=1)
    b_home = a_home.parent / "b"
    shutil.copytree(a_home, b_home)
    (b_home / "grand-central" / "Annotation" / "000001.txt").write_text(
        "500 600 0\n530 600 20\n560 600 40\n")
    b = load_grand_central(b_home, min_length=1)
    entry = lambda t: own_cache / (f"grand-central-{t.digest[:20]}-v"  # noqa: E731
                                   f"{grand_central.CACHE_FORMAT}.npz")
    shutil.copyfile(entry(a), entry(b))  # a valid entry, of other files
    with pytest.warns(cache.CacheWarning, match="parsed from other annotations"):
        again = load_grand_central(b_home, min_length=1)
    np.testing.assert_array_equal(again.xy, b.xy)
    # A flipped byte inside the arrays is caught by their digest (or the zip's CRC).
    blob = bytearray(entry(b).read_bytes())
    blob[len(blob) // 2] ^= 0x01
    entry(b).write_bytes(bytes(blob))
    with pytest.warns(cache.CacheWarning):
        np.testing.assert_array_equal(load_grand_central(b_home, min_length=1).xy, b.xy)


def test_a_retrained_policys_log_altered_in_the_cache_is_caught(grand_central, real_data_home,
                                                                tmp_path, monkeypatch):
    from crowdnav import models
    from crowdnav.sim import Scene

    monkeypatch.setenv("CROWDNAV_MODELS", str(tmp_path / "models"))
    trained = fake_grid_sacadrl_training(monkeypatch, {"MRP": [12]})
    scene = Scene(grand_central)
    pinned.retrained_grid_sacadrl(scene, smoke=True, data_home=real_data_home)
    log = models.grid_policy_path(smoke=True).with_suffix(".csv")
    log.write_text(log.read_text().replace(",12", ",0"))  # another valid log
    with pytest.warns(cache.CacheWarning, match="does not match the digest its weights carry"):
        _, again, _ = pinned.retrained_grid_sacadrl(scene, smoke=True, data_home=real_data_home)
    assert list(again["MRP"]) == [12] and len(trained) == 2


def test_evaluate_loads_a_model_of_ours_given_by_path(real_data_home, capsys):
    code = main(["evaluate", "--policy", "grid-sacadrl", "--model",
                 str(PINNED / "grid_sacadrl_seed0.pt"), "--n", "1", "--quiet"])
    assert code == 0, capsys.readouterr().err


# ------------------------------------------------- models/ written on purpose

def _entry(path, converged, episodes=100, log=None, commits=None):
    return manifest.entry(
        path, command="crowdnav train x", seed=0, data_digest="d", settings={},
        wall_seconds=1, processor_seconds=1, commits=commits,
        stopped={"episodes": episodes, "reason": "converged" if converged else "time cap",
                 "converged": converged}, validation={}, check={}, log=log, kind="x")


def test_a_converged_model_is_not_replaced_by_a_worse_one_without_force(tmp_path):
    folder, scratch = tmp_path / "models", tmp_path / "scratch"
    scratch.mkdir()
    good = scratch / "m.pt"
    good.write_bytes(b"trained 8000 episodes")
    manifest.install({"m": _entry(good, True, 8000)}, {"m.pt": good}, folder)
    worse = scratch / "m.pt"
    worse.write_bytes(b"trained 0 episodes")
    with pytest.raises(manifest.ModelFileError,
                       match=r"m\.pt is converged, 8000 episodes; the new m is not converged "
                             r"\(time cap\), 0 episodes: replacing it would lose.*--force"):
        manifest.install({"m": _entry(worse, False, 0)}, {"m.pt": worse}, folder)
    assert (folder / "m.pt").read_bytes() == b"trained 8000 episodes"
    assert manifest.read_manifest(folder)["m"]["stopped"]["episodes"] == 8000
    manifest.install({"m": _entry(worse, False, 0)}, {"m.pt": worse}, folder, force=True)
    assert manifest.verify_file("m", folder).read_bytes() == b"trained 0 episodes"


def _interrupt_at(monkeypatch, where: str):
    """Raise KeyboardInterrupt where ``install`` writes the MANIFEST, or at its first
    rename after the MANIFEST is written."""
    real_write, real_replace, written = manifest._write, os.replace, []

    def write(*args):
        if where == "before the MANIFEST":
            raise KeyboardInterrupt
        real_write(*args)
        written.append(True)

    def replace(*args):
        if written:
            raise KeyboardInterrupt
        return real_replace(*args)

    monkeypatch.setattr(manifest, "_write", write)
    monkeypatch.setattr(manifest.os, "replace", replace)


@pytest.mark.parametrize("where", ["before the MANIFEST", "after the MANIFEST"])
def test_an_interrupted_install_leaves_a_matching_pair(where, tmp_path, monkeypatch):
    folder, scratch = tmp_path / "models", tmp_path / "scratch"
    scratch.mkdir()
    for n, text in ((1, "old"), (2, "new")):
        (scratch / "m.pt").write_bytes(f"{text} weights".encode())
        (scratch / "m.csv").write_text(f"episodes,MRP\n{n * 100},1\n")
        item = _entry(scratch / "m.pt", True, n * 100, log="m.csv")
        if n == 1:
            manifest.install({"m": item}, {"m.pt": scratch / "m.pt", "m.csv": scratch / "m.csv"},
                             folder)
    with monkeypatch.context() as m:
        _interrupt_at(m, where)
        with pytest.raises(KeyboardInterrupt):
            manifest.install({"m": item}, {"m.pt": scratch / "m.pt",
                                           "m.csv": scratch / "m.csv"}, folder)
    logs = manifest.verify_all(folder)  # weights and log agree with the MANIFEST
    text = manifest.verify_file("m", folder).read_bytes()
    episodes = manifest.read_manifest(folder)["m"]["stopped"]["episodes"]
    assert (text, episodes) == ((b"old weights", 100) if where == "before the MANIFEST"
                                else (b"new weights", 200))
    assert logs["m"]["episodes"].iloc[-1] == episodes


def test_the_model_cache_may_not_be_the_pinned_models(monkeypatch, capsys):
    monkeypatch.setenv("CROWDNAV_MODELS", str(PINNED / "."))
    with pytest.raises(data.DataError, match="is the checkout's pinned models/"):
        data.models_dir()
    assert main(["train", "ego-grid", "--seeds", "1", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "pinned models/" in err and len(err.strip().splitlines()) == 1


def test_train_writes_into_the_model_cache_by_default(tiny_grid, real_data_home, own_cache,
                                                       tmp_path):
    from crowdnav.training.ppo import PPOTraining, train_seed

    before = (PINNED / manifest.MANIFEST).read_bytes()
    items = train_seed(PPOTraining(max_episodes=4, max_hours=0.0001, **tiny_grid),
                       real_data_home, progress=False)
    assert (PINNED / manifest.MANIFEST).read_bytes() == before
    trained = manifest.trained_dir()
    assert trained.is_relative_to(data.models_dir())
    assert set(manifest.read_manifest(trained)) == set(items)
    manifest.verify_all(trained)
    # --pin copies them, checked, into a models/ folder (here a copy).
    target = tmp_path / "pinned"
    manifest.pin(list(items), trained, target)
    assert manifest.verify_all(target).keys() == items.keys()


# ------------------------------------------------- the pinned set checked whole

@pytest.fixture
def pinned_copy(tmp_path, monkeypatch):
    folder = tmp_path / "models"
    shutil.copytree(PINNED, folder, ignore=shutil.ignore_patterns("tuning", ".*"))
    monkeypatch.setattr(manifest, "default_models_dir", lambda: folder)
    return folder


def test_the_committed_manifest_is_of_the_current_format_and_agrees_with_its_logs():
    text = json.loads((PINNED / manifest.MANIFEST).read_text())
    assert text["format"] == manifest.FORMAT
    logs = manifest.verify_all()  # every weights file and log of its sha256
    for name, item in text["models"].items():
        assert item["commits"] and item["crowdnav_commit"] in item["commits"], name
        assert item["log_sha256"] == manifest.file_digest(PINNED / item["log"]), name
        assert cache.is_bundle(PINNED / item["file"]), name  # loads with weights_only=True
        shown = manifest.log_stop(item, logs[name])
        assert {k: item["stopped"][k] for k in shown} == shown, name


def test_a_deleted_pinned_file_stops_the_run_before_any_notebook(pinned_copy):
    (pinned_copy / "ego_grid_seed1.pt").unlink()
    with pytest.raises(manifest.ModelFileError, match=r"ego_grid_seed1\.pt: missing"):
        reproduce._check_pinned([Path("01_data.ipynb")])


def test_an_edited_log_stops_the_run(pinned_copy):
    log = pinned_copy / "grid_sacadrl_seed0.csv"
    frame = pd.read_csv(log)
    frame.loc[frame.index[-1], "MRP"] = 0
    frame.to_csv(log, index=False)
    with pytest.raises(manifest.ModelFileError, match=r"grid_sacadrl_seed0\.csv: sha256"):
        reproduce._check_pinned([Path("04_planning.ipynb")])


@pytest.mark.parametrize("field", ["stopped.episodes", "validation.MRP"])
def test_an_edited_manifest_entry_is_refused_against_its_log(field, pinned_copy):
    path = pinned_copy / manifest.MANIFEST
    text = json.loads(path.read_text())
    part, key = field.split(".")
    text["models"]["grid_sacadrl_seed0"][part][key] = 99999
    path.write_text(json.dumps(text))
    with pytest.raises(manifest.ModelFileError, match=f"grid_sacadrl_seed0's {part}.*its log"):
        manifest.verify_all()
    with pytest.raises(manifest.ModelFileError):
        pinned.pinned_robots("grid-sacadrl")


@pytest.mark.parametrize("key", ["stopped at episodes", "episodes"])
def test_a_run_that_kept_its_best_checkpoint_is_checked_where_it_stopped_and_what_it_kept(
        key, pinned_copy):
    # residual_rf_rule_seed2 stopped at its log's last validation and kept an earlier one.
    path = pinned_copy / manifest.MANIFEST
    text = json.loads(path.read_text())
    stopped = text["models"]["residual_rf_rule_seed2"]["stopped"]
    assert stopped["episodes"] != stopped["stopped at episodes"]
    manifest.verify_all()
    stopped[key] = 12345  # not the log's last validation, nor any of its rows
    path.write_text(json.dumps(text))
    with pytest.raises(manifest.ModelFileError,
                       match=f"residual_rf_rule_seed2's stopped.{key} is 12345"):
        manifest.verify_all()


def test_table_labels_come_from_the_logs(real_data_home):
    robots = pinned.pinned_robots("grid-sacadrl")
    entries = manifest.read_manifest()
    for seed in robots.logs:
        episodes = int(pd.read_csv(PINNED / entries[f"grid_sacadrl_seed{seed}"]["log"])
                       ["episodes"].iloc[-1])
        assert robots.stopped[seed]["episodes"] == episodes
        assert any(f"at {episodes} episodes, seed {seed}" in label for label in robots.policies)
    for protocol in ("random split", "time split"):
        log = pd.read_csv(PINNED / f"behavior_cnn_{protocol.replace(' ', '_')}.csv")
        best = int(log["epoch"][log["validation loss"].idxmin()])
        label = pinned.pinned_behavior_cnn(protocol).metadata["training"]
        assert label == f"converged, epoch {best} of {int(log['epoch'].max())}"


def test_upgrade_resaves_old_weights_with_the_same_tensors_and_is_idempotent(tmp_path):
    folder = tmp_path / "models"
    folder.mkdir()
    weights = folder / "m.pt"
    tensors = {"w": torch.randn(3, 4), "b": torch.zeros(4, dtype=torch.float64)}
    # The old layout: metadata with numpy numbers, which weights_only refuses.
    torch.save({"metadata": {"format": 1, "loss": np.float64(0.5)}, "state_dict": tensors},
               weights)
    (folder / "m.csv").write_text("episodes,MRP\n0,5\n100,4\n")
    item = _entry(weights, True, 100, log="m.csv")
    for key in ("commits", "log_sha256", "log_bytes"):  # a format-1 entry
        item.pop(key)
    (folder / manifest.MANIFEST).write_text(json.dumps({"models": {"m": item}}))
    with pytest.raises(manifest.ModelFileError, match="format 1"):
        manifest.verify_all(folder)
    changes = manifest.upgrade(folder)
    assert any("re-saved" in c for c in changes) and any("commits" in c for c in changes)
    new = manifest.read_manifest(folder)["m"]
    assert new["resaved_from"] == [item["sha256"]] and new["sha256"] != item["sha256"]
    assert new["commits"] == [item["crowdnav_commit"]]
    saved = torch.load(weights, weights_only=True)  # no pickled objects any more
    assert saved["format"] == cache._BUNDLE
    loaded = cache.load_torch(weights)
    assert loaded["metadata"] == {"format": 1, "loss": 0.5}
    for name, value in tensors.items():
        assert torch.equal(loaded["state_dict"][name], value)
        assert loaded["state_dict"][name].dtype == value.dtype
    manifest.verify_all(folder)
    before = (folder / manifest.MANIFEST).read_bytes(), weights.read_bytes()
    assert manifest.upgrade(folder) == []
    assert ((folder / manifest.MANIFEST).read_bytes(), weights.read_bytes()) == before


# ------------------------------------------------------------------ fixtures

@pytest.fixture(scope="module")
def small_windows(grand_central):
    from crowdnav import features, splits

    split = splits.TimeSplit.from_fractions(grand_central.n_steps, (0.01, 0.005, 0.985))
    return tuple(features.make_windows(split.select(grand_central, part))
                 for part in ("train", "val"))


@pytest.fixture(scope="module")
def tiny_grid(real_data_home):
    return tiny_grid_settings()


def test_merge_takes_another_branchs_new_models_and_upgrade_resaves_them(tmp_path):
    folder = tmp_path / "models"
    shutil.copytree(PINNED, folder, ignore=shutil.ignore_patterns("tuning", ".*"))
    # Another branch trained a model with older code: pickled weights, a format-1 entry.
    other = tmp_path / "other"
    other.mkdir()
    torch.save({"metadata": {"format": 1, "n": np.int64(3)}, "state_dict": {"w": torch.ones(3)}},
               other / "new_seed0.pt")
    (other / "new_seed0.csv").write_text("episodes,MRP\n0,9\n100,7\n")
    item = _entry(other / "new_seed0.pt", True, 100, log="new_seed0.csv")
    for key in ("commits", "log_sha256", "log_bytes"):
        item.pop(key)
    theirs = {**json.loads((PINNED / manifest.MANIFEST).read_text())["models"],
              "new_seed0": item}
    for file in ("new_seed0.pt", "new_seed0.csv"):  # what the merge brought
        shutil.copyfile(other / file, folder / file)
    taken = manifest.merge(theirs, folder)
    assert taken == [f"new_seed0: taken (new_seed0.pt, sha256 {item['sha256'][:12]}...)"]
    assert any("new_seed0.pt re-saved" in line for line in manifest.upgrade(folder))
    assert manifest.verify_all(folder).keys() == theirs.keys()
    assert cache.is_bundle(folder / "new_seed0.pt")
    assert manifest.merge(theirs, folder) == [] and manifest.upgrade(folder) == []
