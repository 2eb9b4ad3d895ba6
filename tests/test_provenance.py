"""Saved records state what made them (crowdnav.provenance), and are taken back only for
that: records copied over another robot's, made by another model file, by other code or
without any provenance are evaluated again, with one line saying why."""

import shutil

import pandas as pd
import pytest

from crowdnav import cache, experiment, pinned, prerun, provenance
from crowdnav.evaluate import evaluate, saved_records
from crowdnav.policies import DStarLitePolicy
from crowdnav.predictors import Baseline, Perfect, precompute
from crowdnav.predictors.precomputed import steps_for
from crowdnav.prerun import run_reusing
from crowdnav.sim import DEFAULT_STEP_CAP
from crowdnav.training import manifest


@pytest.fixture(scope="module")
def setting(real_data_home):
    scene = experiment.load_scene(real_data_home)
    episodes = experiment.held_out_episodes(scene, 4, seed=2, data_home=real_data_home)
    return scene, episodes


def refuse(*args, **kwargs):
    raise AssertionError("evaluated although its saved records are current")


def test_swapped_records_of_two_robots_are_recomputed_not_mislabelled(setting, tmp_path,
                                                                      monkeypatch, capsys):
    """The probe: one robot's records copied over another's, then notebook 05's reader."""
    scene, episodes = setting
    perfect = Perfect().fit(scene.trajectories)
    robots = {"D* Lite + Perfect": DStarLitePolicy(perfect), "D* Lite": DStarLitePolicy(None)}
    own = {name: evaluate(policy, scene, episodes) for name, policy in robots.items()}
    assert not own["D* Lite + Perfect"].equals(own["D* Lite"])  # the swap would show
    paths = {name: tmp_path / f"04_records_{i}.csv" for i, name in enumerate(robots)}
    for name, policy in robots.items():
        provenance.save_records(own[name], paths[name], policy, scene, episodes)
    # Taken back as saved while they are current: the policies are never run.
    with monkeypatch.context() as patch:
        patch.setattr(prerun, "evaluate", refuse)
        kept = run_reusing(robots, scene, episodes, paths)
    for name in robots:
        pd.testing.assert_frame_equal(kept[name], own[name])
    assert capsys.readouterr().err == ""
    shutil.copy(paths["D* Lite"], paths["D* Lite + Perfect"])
    got = run_reusing(robots, scene, episodes, paths)
    pd.testing.assert_frame_equal(got["D* Lite + Perfect"], own["D* Lite + Perfect"])
    pd.testing.assert_frame_equal(got["D* Lite"], own["D* Lite"])
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("crowdnav: evaluating D* Lite + Perfect again:")
    assert "made by crowdnav.policies.dstar_lite.DStarLitePolicy(predictor=None" in lines[0]


def test_the_model_file_decides_between_seeds_of_one_robot(setting, tmp_path, capsys):
    """Two Grid-SA-CADRL seeds: the same class and settings, other weights."""
    scene, episodes = setting
    episodes = episodes.head(2)
    grid = pinned.pinned_robots("grid-sacadrl", snapshots=False)
    (name0, seed0), (name1, seed1) = list(grid.policies.items())[:2]
    assert provenance.describe(seed0) == provenance.describe(seed1)
    for policy, file in ((seed0, "grid_sacadrl_seed0"), (seed1, "grid_sacadrl_seed1")):
        assert policy.model_sha256 == provenance.file_sha256(manifest.verify_file(file))
    records = evaluate(seed1, scene, episodes)
    path = tmp_path / "records.csv"
    provenance.save_records(records, path, seed1, scene, episodes)
    expected = provenance.of(seed0, scene, episodes)
    assert saved_records(path, episodes, expected, what=name0) is None
    err = capsys.readouterr().err
    assert f"evaluating {name0} again" in err and "made with another model file" in err
    assert saved_records(path, episodes, provenance.of(seed1, scene, episodes)) is not None


def test_records_without_provenance_or_of_other_code_are_not_current(setting, tmp_path,
                                                                     monkeypatch, capsys):
    scene, episodes = setting
    policy = DStarLitePolicy(Baseline())
    records = evaluate(policy, scene, episodes)
    expected = provenance.of(policy, scene, episodes)
    plain = tmp_path / "plain.csv"
    records.to_csv(plain, index=False)  # as records were saved before they stated provenance
    assert saved_records(plain, episodes, expected) is None
    assert "plain.csv it states no provenance" in capsys.readouterr().err
    stale = tmp_path / "stale.csv"
    monkeypatch.setattr(cache, "source_digest", lambda: "0" * 64)
    provenance.save_records(records, stale, policy, scene, episodes)
    monkeypatch.undo()
    assert saved_records(stale, episodes, expected) is None
    assert "made with other code" in capsys.readouterr().err
    seeded = tmp_path / "seeded.csv"
    provenance.save_records(records, seeded, policy, scene, episodes, seed=1)
    assert saved_records(seeded, episodes, expected) is None
    assert "made with another seed" in capsys.readouterr().err
    # The file is the records with one provenance line above them.
    text = (tmp_path / "stale.csv").read_text().splitlines()
    assert text[0].startswith(provenance.HEADER) and text[1].startswith("episode,")
    pd.testing.assert_frame_equal(pd.read_csv(stale, comment="#"), records)


def test_a_table_describes_itself_as_its_predictor(setting):
    """D* Lite with a table of forecasts and with the predictor give the same records,
    and state the same provenance (notebook 04 asks the predictor, 05 a table)."""
    scene, episodes = setting
    perfect = Perfect().fit(scene.trajectories)
    table = precompute(perfect, scene, steps_for(episodes, scene, DEFAULT_STEP_CAP))
    assert provenance.of(DStarLitePolicy(table, 1), scene, episodes) == provenance.of(
        DStarLitePolicy(perfect, 1), scene, episodes)
    assert provenance.describe(DStarLitePolicy(table, 1)) != provenance.describe(
        DStarLitePolicy(table, 5))
    assert provenance.describe(Baseline(radius=2)) != provenance.describe(Baseline())


def test_a_kept_record_of_another_policy_is_evaluated_again(setting, capsys):
    """The background jobs' records (crowdnav.prerun) state and check the same."""
    scene, episodes = setting
    episodes = episodes.head(2)
    prerun.records("test provenance", "robot", DStarLitePolicy(None), scene, episodes,
                           smoke=True)
    key = cache.load_pickle(prerun._path("test provenance", "robot", True))["key"]
    assert key["policy"].startswith("crowdnav.policies.dstar_lite.DStarLitePolicy(")
    assert {"model_sha256", "code", "episodes", "scene", "seed", "step_cap"} <= set(key)
    capsys.readouterr()
    perfect = DStarLitePolicy(Perfect().fit(scene.trajectories))
    again = prerun.records("test provenance", "robot", perfect, scene, episodes, smoke=True)
    pd.testing.assert_frame_equal(again, evaluate(perfect, scene, episodes))
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "evaluating test provenance / robot again" in err[0]


def test_a_kept_record_of_older_code_is_made_again_without_a_word(setting, monkeypatch,
                                                                  capsys):
    """Every change of crowdnav's code remakes the kept records: routine, so silent
    (the notebooks' golden outputs stay the same on a warm cache)."""
    scene, episodes = setting
    episodes = episodes.head(2)
    policy = DStarLitePolicy(None)
    with monkeypatch.context() as patch:
        patch.setattr(cache, "source_digest", lambda: "0" * 64)
        prerun.records("test provenance", "older code", policy, scene, episodes, smoke=True)
    path = prerun._path("test provenance", "older code", True)
    made = path.stat().st_mtime_ns
    capsys.readouterr()
    prerun.records("test provenance", "older code", policy, scene, episodes, smoke=True)
    assert path.stat().st_mtime_ns != made and capsys.readouterr().err == ""
    assert cache.load_pickle(path)["key"]["code"] == cache.source_digest()


@pytest.mark.parametrize("content", [b"\xff\xfe\x00 not text\n1,2\n",
                                     provenance.HEADER.encode() + b"{not json\n"])
def test_a_records_file_that_is_not_one_is_named_in_one_line(content, tmp_path):
    path = tmp_path / "records.csv"
    path.write_bytes(content)
    with pytest.raises(ValueError, match=r"records\.csv: ") as err:
        provenance.read_records(path)
    assert len(str(err.value).splitlines()) == 1
