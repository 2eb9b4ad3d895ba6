"""Bad input never yields a plausible wrong number, nothing finished is lost, and
stopping a run stops all of it: one test (or a few) per probe of an adversarial
new user, each asserting the clear error or the recovery."""

import os
import pathlib
import signal
import subprocess
import sys
import textwrap
import time
import types
import warnings

import nbformat
import numpy as np
import pytest
from nbformat.v4 import new_code_cell, new_notebook

from crowdnav import authors, cache, cli, experiment, fetch, grid, models, pinned, reproduce
from crowdnav.data import DataError, Trajectories, load_grand_central
from crowdnav.predictors import Baseline, Perfect, Predictor
from crowdnav.predictors.base import ForecastError, check_forecast, check_occupancy
from crowdnav.predictors.precomputed import precompute
from crowdnav.sim import ActionError, Episode, EpisodeSet, Scene, check_action, run_episode
from tests.helpers import fake_grid_sacadrl_training, refused

HEADER = "# crowdnav episodes; seed=0; window=0:100; open_grid=0; source=generated\n"
COLUMNS = "start_step,start_row,start_col,goal_row,goal_col,optimal_steps\n"
GOOD = (10, 5, 5, 5, 20, 15)



def empty_scene(n_steps=100):
    """A hall with nobody in it and every cell walkable: runs episodes in milliseconds."""
    nobody = Trajectories(
        ped_id=np.empty(0, np.int64), offsets=np.zeros(1, np.int64),
        step=np.empty(0, np.int64), xy=np.empty((0, 2), np.float64),
        interpolated=np.empty(0, bool), n_steps=n_steps)
    return Scene(nobody, np.ones(grid.SHAPE, bool))


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    """The working folder is ``tmp_path`` (extensions are imported from it); the
    modules written there are forgotten afterwards."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    before = set(sys.modules)
    yield tmp_path
    for name in set(sys.modules) - before:
        if name.startswith("robust_ext"):
            del sys.modules[name]


def module(folder, name, code):
    (folder / f"{name}.py").write_text(textwrap.dedent(code))
    return name


# ---------------------------------------------------------------- 1. broken predictors

class Returning(Predictor):
    """A predictor that answers whatever it was given."""

    name = "Returning"

    def __init__(self, make):
        self.make = make

    def predict(self, past, ped_id=None, step=None):
        return self.make(len(past))


PAST = np.tile(np.array([[100.0, 200.0]]), (3, 5, 1))


@pytest.mark.parametrize("make, message", [
    (lambda n: np.full((n, 5, 2), np.nan), "NaN positions"),
    (lambda n: np.full((n, 5, 2), np.inf), "infinite"),
    (lambda n: np.zeros((n, 2, 5)), r"shape \(3, 2, 5\), expected \(3, 5, 2\)"),
    (lambda n: np.zeros((n * 5 * 2,)), r"shape \(30,\)"),
    (lambda n: None, r"shape \(\)"),
    (lambda n: "oops", "returned str"),
])
def test_a_broken_forecast_is_refused_naming_predictor_and_step(make, message):
    with pytest.raises(ForecastError, match=message) as err:
        Returning(make).occupancy(PAST, step=42)
    assert "predictor 'Returning' at step 42" in str(err.value)


def test_a_forecast_is_checked_in_precompute_too():
    scene = empty_scene()
    bad = Returning(lambda n: np.zeros((n, 2, 5)))
    bad.rowwise = True  # the batched path, one predict() per block of steps
    t = Trajectories(ped_id=np.array([7]), offsets=np.array([0, 50]), step=np.arange(50),
                     xy=np.tile([[100.0, 200.0]], (50, 1)), interpolated=np.zeros(50, bool),
                     n_steps=100)
    scene = Scene(t, np.ones(grid.SHAPE, bool))
    with pytest.raises(ForecastError, match=r"predictor 'Returning' at step 0(\.\.9)?: .*shape"):
        precompute(bad, scene, range(10))


def test_perfect_may_say_nan_for_a_pedestrian_who_left_but_not_for_one_coordinate():
    assert Perfect.may_vanish and not Baseline.may_vanish
    future = np.zeros((2, 5, 2))
    future[0, 3:] = np.nan  # left after t+3
    assert check_forecast(Perfect(), 5, future, 2) is not None
    future[1, 0, 0] = np.nan
    with pytest.raises(ForecastError, match="one coordinate"):
        check_forecast(Perfect(), 5, future, 2)


def test_an_occupancy_must_be_booleans_of_the_grid():
    ok = np.zeros((5, *grid.SHAPE), np.int64)
    ok[0, 1, 1] = 1
    assert check_occupancy(Baseline(), 3, ok).dtype == bool
    with pytest.raises(ForecastError, match="values other than 0 and 1"):
        check_occupancy(Baseline(), 3, ok * 0.5)
    with pytest.raises(ForecastError, match=r"shape \(36, 64\)"):
        check_occupancy(Baseline(), 3, np.zeros(grid.SHAPE, bool))


class Acting:
    """A policy that always answers ``action``."""

    name = "Acting"

    def __init__(self, action):
        self.action = action

    def reset(self, *args, **kwargs):
        pass

    def act(self, state):
        return self.action


@pytest.mark.parametrize("action, message", [
    (2.7, "returned 2.7"), (2.0, "returned 2.0"), (None, "returned None"),
    (np.array([1, 2]), r"an array of shape \(2,\)"), (True, "returned True"),
    (9, "returned 9"), (-1, "returned -1"), ("1", "returned '1'"),
])
def test_a_policy_action_that_is_not_a_grid_move_is_refused(action, message):
    episode = Episode(10, (5, 5), (5, 20), 15)
    with pytest.raises(ActionError, match=message) as err:
        run_episode(Acting(action), empty_scene(), episode)
    assert "policy 'Acting' at step 10" in str(err.value)


def test_whole_number_actions_of_any_integer_type_are_taken():
    for action in (3, np.int64(3), np.int8(3), np.array(3)):
        assert check_action(Acting(action), action) == 3
    record = run_episode(Acting(np.int32(3)), empty_scene(), Episode(10, (5, 5), (5, 20), 15))
    assert record["reached"] and record["steps"] == 15  # action 3 moves east, 15 columns


def test_cli_refuses_a_nan_predictor_naming_it(real_data_home, in_tmp, capsys):
    name = module(in_tmp, "robust_ext_nan", """
        import numpy as np
        from crowdnav.predictors import Predictor

        class NaNs(Predictor):
            name = "NaNs"

            def predict(self, past, ped_id=None, step=None):
                return np.full((len(past), 5, 2), np.nan)
        """)
    line = refused(["evaluate", "--data-home", str(real_data_home), "--predictor",
                    f"{name}:NaNs", "--n", "2", "--quiet", "--no-verify"], capsys)
    assert f"predictor '{name}:NaNs' at step" in line and "NaN" in line


# ---------------------------------------------------------------- 2. finished work kept

def test_evaluate_out_under_a_file_is_refused_before_any_work(tmp_path, monkeypatch, capsys):
    (tmp_path / "afile").write_text("x")
    monkeypatch.setattr(experiment, "load_scene", lambda *a: pytest.fail("work started"))
    line = refused(["evaluate", "--out", str(tmp_path / "afile" / "records.csv")], capsys)
    assert "--out" in line and "lies under the file" in line and "afile" in line
    line = refused(["evaluate", "--out", str(tmp_path)], capsys)
    assert "--out" in line and "is a folder" in line


@pytest.mark.skipif(os.geteuid() == 0 if hasattr(os, "geteuid") else True,
                    reason="root writes into read-only folders")
def test_evaluate_out_in_a_read_only_folder_is_refused(tmp_path, monkeypatch, capsys):
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o500)
    monkeypatch.setattr(experiment, "load_scene", lambda *a: pytest.fail("work started"))
    try:
        line = refused(["evaluate", "--out", str(folder / "r.csv")], capsys)
    finally:
        folder.chmod(0o700)
    assert "--out" in line and "cannot write" in line


@pytest.mark.parametrize("option", ["--html", "--figures", "--output"])
def test_reproduce_refuses_an_unwritable_folder_before_the_first_notebook(
        option, tmp_path, kernel_env, capsys):
    (tmp_path / "afile").write_text("x")
    argv = ["reproduce", "--no-fetch", "--output", str(tmp_path / "out"),
            "--figures", str(tmp_path / "fig"), "--html", str(tmp_path / "html")]
    argv[argv.index(option) + 1] = str(tmp_path / "afile" / "sub")
    line = refused(argv, capsys)
    assert option in line and "lies under the file" in line
    assert not any((tmp_path / d).exists() for d in ("out", "fig", "html"))  # nothing ran


def test_an_interrupted_atomic_write_leaves_the_old_file_and_no_debris(tmp_path):
    target = tmp_path / "records.csv"
    target.write_text("old")
    with pytest.raises(KeyboardInterrupt), cache.atomic_write(target) as tmp:
        tmp.write_text("half")
        raise KeyboardInterrupt
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["records.csv"]
    cache.save_npz(tmp_path / "a.npz", x=np.arange(3))
    with np.load(tmp_path / "a.npz") as f:
        assert f["x"].tolist() == [0, 1, 2]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.npz", "records.csv"]


# ---------------------------------------------------------------- 3. corrupt caches

ANNOTATIONS = {"000001.txt": "10 20 0\n12 22 20\n14 24 40\n",
               "000002.txt": "500 300 20\n510 305 40\n"}


@pytest.mark.parametrize("damage", ["empty", "truncated", "garbage"])
def test_a_corrupt_annotation_cache_is_rebuilt_with_one_warning(damage, write_annotations,
                                                                tmp_path, monkeypatch):
    monkeypatch.setenv("CROWDNAV_CACHE", str(tmp_path / "cache"))
    home = write_annotations(ANNOTATIONS)
    first = load_grand_central(home, min_length=1)
    (entry,) = (tmp_path / "cache").glob("grand-central-*.npz")
    data = entry.read_bytes()
    entry.write_bytes({"empty": b"", "truncated": data[: len(data) // 2],
                       "garbage": b"PK\x03\x04" + bytes(100)}[damage])
    with pytest.warns(cache.CacheWarning, match=f"{entry.name} is unreadable") as caught:
        again = load_grand_central(home, min_length=1)
    assert len([w for w in caught if w.category is cache.CacheWarning]) == 1
    assert np.array_equal(again.xy, first.xy) and np.array_equal(again.step, first.step)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # rebuilt: the next load is silent
        load_grand_central(home, min_length=1)


def test_a_corrupt_model_is_rebuilt_with_one_warning_naming_it(tmp_path):
    from crowdnav.policies.grid_cadrl import GridSACADRLPolicy

    path = tmp_path / "grid_sacadrl_8.pt"
    path.write_bytes(b"")
    with pytest.warns(cache.CacheWarning, match="grid_sacadrl_8.pt is unreadable"):
        got = cache.load_or_rebuild(path, GridSACADRLPolicy.load, lambda: "retrained",
                                    expected=(FileNotFoundError, ValueError))
    assert got == "retrained" and not path.exists()
    # Missing or stale: rebuilt without a word.
    assert cache.load_or_rebuild(tmp_path / "none.pt", GridSACADRLPolicy.load,
                                 lambda: "trained") == "trained"


@pytest.mark.parametrize("predictor", ["behavior-cnn", "random-forest"])
def test_cli_names_a_zero_byte_or_folder_model(predictor, real_data_home, tmp_path, capsys):
    empty = tmp_path / "model.bin"
    empty.write_bytes(b"")
    base = ["evaluate", "--data-home", str(real_data_home), "--predictor", predictor,
            "--n", "1", "--quiet", "--no-verify"]
    line = refused([*base, "--model", str(empty)], capsys)
    assert str(empty) in line and f"not a usable {predictor} model" in line
    line = refused([*base, "--model", str(tmp_path)], capsys)
    assert "--model" in line and "is a folder" in line


def test_grid_sacadrl_weights_of_an_older_format_are_refused(real_data_home, tmp_path, capsys):
    from crowdnav.policies.cadrl import GA3CNetwork
    from crowdnav.policies.grid_cadrl import MODEL_FORMAT, GridNetwork, GridSACADRLPolicy

    old = GridSACADRLPolicy(GridNetwork(GA3CNetwork()))
    old.metadata = {"format": MODEL_FORMAT - 1}
    old.save(tmp_path / "old.pt")
    line = refused(["evaluate", "--data-home", str(real_data_home), "--policy", "grid-sacadrl",
                    "--model", str(tmp_path / "old.pt"), "--n", "1", "--quiet", "--no-verify"],
                   capsys)
    assert "old.pt" in line and f"format is {MODEL_FORMAT - 1}" in line


def test_notebook_04s_grid_sacadrl_retrains_a_zero_byte_snapshot_once(
        grand_central, real_data_home, tmp_path, monkeypatch):
    """``pinned.retrained_grid_sacadrl`` (notebook 04's path) with a zero-byte snapshot in
    the model cache: one warning naming it, one training, then loads."""
    from crowdnav.policies import grid_cadrl  # torch: imported only by the tests that need it

    monkeypatch.setenv("CROWDNAV_MODELS", str(tmp_path / "models"))
    trained = fake_grid_sacadrl_training(monkeypatch, {"success": [0.5]})
    scene = Scene(grand_central)
    pinned.retrained_grid_sacadrl(scene, smoke=True, data_home=real_data_home)
    weights = models.grid_policy_path(smoke=True)
    snapshot = grid_cadrl.snapshot_path(weights, 8)
    snapshot.write_bytes(b"")  # a save cut short by an older version
    with pytest.warns(cache.CacheWarning, match=f"{snapshot.name} is unreadable"):
        policies, log, _ = pinned.retrained_grid_sacadrl(scene, smoke=True,
                                                         data_home=real_data_home)
    assert trained == [8, 8] and sorted(policies) == [4, 8]
    with warnings.catch_warnings():
        warnings.simplefilter("error", cache.CacheWarning)
        pinned.retrained_grid_sacadrl(scene, smoke=True, data_home=real_data_home)
    assert trained == [8, 8]  # loaded, not trained again
    assert not [p for p in (tmp_path / "models").iterdir() if ".tmp" in p.name]


# ---------------------------------------------------------------- 4. stopping

def test_ctrl_c_ends_a_command_with_one_line_and_exit_130(monkeypatch, capsys):
    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "_evaluate", interrupted)
    assert refused(["evaluate"], capsys, status=130) == "crowdnav evaluate: interrupted"


def test_sigterm_ends_a_command_with_one_line_and_its_finally_blocks(monkeypatch, capsys):
    ran = []

    def terminated(args):
        try:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(5)
        finally:
            ran.append("cleaned up")

    monkeypatch.setattr(cli, "_evaluate", terminated)
    before = signal.getsignal(signal.SIGTERM)
    line = refused(["evaluate"], capsys, status=128 + signal.SIGTERM)
    assert line == "crowdnav evaluate: stopped (SIGTERM)" and ran == ["cleaned up"]
    assert signal.getsignal(signal.SIGTERM) == before


@pytest.mark.skipif(not hasattr(os, "killpg"), reason="no process groups here")
def test_a_background_job_stopped_inside_a_policy_ends_as_stopped_not_failed(tmp_path):
    # The run ends the job while it is inside a policy's act(), whose guard reports
    # a SystemExit there as the extension's own sys.exit (crowdnav.evaluate).
    code = ("import time\n"
            f"open({str(tmp_path / 'started')!r}, 'w').write('yes')\n"
            "try:\n"
            "    time.sleep(120)\n"
            "except SystemExit as err:\n"
            "    raise RuntimeError(f'policy called sys.exit({err.code})') from err\n")
    job = reproduce._start_background(code, tmp_path / "job.log", "redone")
    deadline = time.time() + 30
    while not (tmp_path / "started").exists():
        assert time.time() < deadline, (tmp_path / "job.log").read_text()
        time.sleep(0.05)
    said = []
    reproduce._finish_background(job, said.append)
    assert job[0].returncode == 128 + signal.SIGTERM and said == []
    assert "sys.exit" not in (tmp_path / "job.log").read_text()


@pytest.mark.skipif(not hasattr(os, "killpg"), reason="no process groups here")
def test_a_background_job_ends_with_its_workers(tmp_path):
    # The job starts a worker of its own, as loky does, then waits.
    code = ("import subprocess, sys, time\n"
            "w = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(120)'])\n"
            f"open({str(tmp_path / 'worker')!r}, 'w').write(str(w.pid))\n"
            "time.sleep(120)\n")
    job = reproduce._start_background(code, tmp_path / "job.log", "redone")
    deadline = time.time() + 30
    while not (tmp_path / "worker").exists() or not (tmp_path / "worker").read_text():
        assert time.time() < deadline, (tmp_path / "job.log").read_text()
        time.sleep(0.05)
    worker = int((tmp_path / "worker").read_text())
    said = []
    reproduce._finish_background(job, said.append)
    assert job[0].poll() is not None and said == []
    deadline = time.time() + 10
    while _alive(worker):
        assert time.time() < deadline, "the worker outlived its job"
        time.sleep(0.05)


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(") ")[-1][0] != "Z"  # a zombie has ended
    except FileNotFoundError:
        return False


# ---------------------------------------------------------------- 5. episode files

def episode_text(tmp_path, text, name="episodes.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_an_episode_file_without_its_column_line_is_refused(tmp_path):
    path = episode_text(tmp_path, HEADER + "10,5,5,5,20,15\n10,6,6,6,21,15\n")
    with pytest.raises(DataError, match=f"{path}, line 2: expected the column line"):
        EpisodeSet.load(path)


def test_an_episode_file_without_episodes_is_refused(tmp_path):
    path = episode_text(tmp_path, HEADER + COLUMNS)
    with pytest.raises(DataError, match=f"{path}: no episodes"):
        EpisodeSet.load(path)


def test_optimal_steps_longer_than_the_shortest_path_are_refused(tmp_path):
    scene = types.SimpleNamespace(n_steps=6001, walkable=np.ones(grid.SHAPE, bool))
    path = episode_text(tmp_path, HEADER + COLUMNS + "10,5,5,5,20,15\n10,5,5,5,20,9999\n")
    with pytest.raises(DataError, match=r"line 4: optimal steps 9999, more than the shortest "
                       r"path \(15 steps\)"):
        EpisodeSet.load(path, scene)
    assert len(EpisodeSet.load(path)) == 2  # without a scene there is no grid to check against


def test_optimal_steps_are_checked_on_the_walkable_grid_with_walls(tmp_path):
    walkable = np.ones(grid.SHAPE, bool)
    walkable[:30, 12] = False  # a wall the path must go round
    scene = types.SimpleNamespace(n_steps=6001, walkable=walkable)
    shortest = int(Scene(empty_scene().trajectories, walkable).optimal_steps((5, 5), (5, 20)))
    assert shortest > 15
    ok = episode_text(tmp_path, HEADER + COLUMNS + f"10,5,5,5,20,{shortest}\n", "ok.csv")
    assert EpisodeSet.load(ok, scene).optimal_steps.tolist() == [shortest]
    bad = episode_text(tmp_path, HEADER + COLUMNS + "10,5,5,5,12,7\n", "bad.csv")
    with pytest.raises(DataError, match="goal cell .* is not walkable"):
        EpisodeSet.load(bad, scene)


def test_an_episode_file_cut_short_at_a_line_boundary_is_refused(tmp_path):
    rows = np.array([GOOD, (20, 1, 1, 30, 60, 59), (30, 2, 2, 3, 3, 1)], dtype=np.int64)
    saved = EpisodeSet(rows[:, 0], rows[:, 1:3], rows[:, 3:5], rows[:, 5], 7, (0, 100))
    path = saved.save(tmp_path / "e.csv")
    assert path.read_text().splitlines()[0].endswith("; episodes=3")
    lines = path.read_text().splitlines(keepends=True)
    path.write_text("".join(lines[:-1]))  # the last episode lost, every line still whole
    with pytest.raises(DataError, match=f"{path}: the header line says 3 episodes, the file "
                       "holds 2"):
        EpisodeSet.load(path)


def test_an_episode_file_without_a_count_still_loads(tmp_path):
    # Files written before the header recorded the count.
    path = episode_text(tmp_path, HEADER + COLUMNS + "10,5,5,5,20,15\n")
    assert len(EpisodeSet.load(path)) == 1


def test_an_episode_file_that_is_not_utf8_names_the_file(tmp_path):
    path = tmp_path / "episodes.csv"
    path.write_bytes(HEADER.encode() + b"\xff\xfe" + COLUMNS.encode())
    with pytest.raises(DataError, match=f"{path}: not a crowdnav episode file .*UTF-8"):
        EpisodeSet.load(path)


def test_an_episode_header_with_a_bad_field_names_the_file(tmp_path):
    path = episode_text(tmp_path, "# crowdnav episodes; seed=x; window=0:1\n" + COLUMNS
                        + "10,5,5,5,20,15\n")
    with pytest.raises(DataError, match=f"{path}, line 1: seed and episodes must be whole"):
        EpisodeSet.load(path)


def test_saved_episodes_load_back_identical(tmp_path):
    rows = np.array([GOOD, (20, 1, 1, 30, 60, 59)], dtype=np.int64)
    episodes = EpisodeSet(rows[:, 0], rows[:, 1:3], rows[:, 3:5], rows[:, 5], 7, (0, 100))
    again = EpisodeSet.load(episodes.save(tmp_path / "e.csv"), empty_scene(200))
    assert np.array_equal(np.column_stack([again.start_step, again.start, again.goal,
                                           again.optimal_steps]), rows)
    assert (again.seed, again.window) == (7, (0, 100))


def paper_home(tmp_path, **arrays):
    folder = tmp_path / "home" / "paper-episodes"
    folder.mkdir(parents=True, exist_ok=True)
    for name, array in arrays.items():
        np.save(folder / f"{name}.npy", array)
    return tmp_path / "home"


@pytest.mark.parametrize("dtype", [np.uint8, np.int32, np.float64])
def test_gen_paths_of_another_dtype_is_refused(dtype, tmp_path):
    home = paper_home(tmp_path, gen_paths=np.array([GOOD], dtype=dtype))
    with pytest.raises(DataError, match=f"gen_paths.npy: expected integer rows .*{dtype.__name__}"):
        EpisodeSet.from_authors(home)
    with pytest.raises(DataError,
                       match=f"gen_paths.npy: expected integer rows .int64., got {dtype.__name__}"):
        authors.episodes(home)


def test_results_holding_nan_are_refused(tmp_path):
    results = np.ones((14, 975))
    results[3, 7] = np.nan
    with pytest.raises(DataError, match="results.npy: expected integer rows .int64., got float64"):
        authors.published(paper_home(tmp_path, results=results))
    results = np.ones((14, 975), np.int64)
    results[3, 7] = -5
    with pytest.raises(DataError, match="results.npy: negative"):
        authors.published(paper_home(tmp_path, results=results))


# ---------------------------------------------------------------- 6. data checked where used

def test_verify_used_names_a_changed_annotation_set_and_a_missing_file(real_data_home,
                                                                       tmp_path):
    fetch.verify_used(["paper-episodes"], real_data_home,
                      annotations=fetch.DATASETS["grand-central"].annotation_digest)
    with pytest.raises(DataError, match="have digest 0000000000000000.*not the pinned"):
        fetch.verify_used([], real_data_home, annotations="0" * 64)
    with pytest.raises(DataError, match="paper-episodes/gen_paths.npy is missing .and 1 more.*"
                       "--no-verify"):
        fetch.verify_used(["paper-episodes"], tmp_path)


def test_the_annotation_digest_is_reused_until_a_file_changes(write_annotations, tmp_path,
                                                               monkeypatch):
    from crowdnav import data

    monkeypatch.setenv("CROWDNAV_CACHE", str(tmp_path / "cache"))
    home = write_annotations(ANNOTATIONS)
    folder = home / "grand-central" / "Annotation"
    settled = time.time() - 60
    for path in folder.iterdir():
        os.utime(path, (settled, settled))
    first = load_grand_central(home, min_length=1).digest
    assert first == data.annotation_digest(folder)
    (entry,) = (tmp_path / "cache").glob("annotation-digest-*.json")
    reads = []
    monkeypatch.setattr(pathlib.Path, "read_bytes",
                        lambda self: reads.append(self.name) or open(self, "rb").read())
    assert load_grand_central(home, min_length=1).digest == first
    assert not [r for r in reads if r.endswith(".txt")]  # no annotation file read again
    # Same size, another time: hashed again, a new digest.
    (folder / "000002.txt").write_text(ANNOTATIONS["000002.txt"].replace("510", "511"))
    assert load_grand_central(home, min_length=1).digest == data.annotation_digest(folder) != first
    entry.write_text("{not json")  # a damaged entry: hashed again, not fatal
    assert load_grand_central(home, min_length=1).digest == data.annotation_digest(folder)


def test_evaluate_refuses_a_data_home_with_an_annotation_deleted(real_data_home, tmp_path,
                                                                  capsys):
    home = tmp_path / "home"
    (home / "grand-central" / "Annotation").mkdir(parents=True)
    source = real_data_home / "grand-central" / "Annotation"
    files = sorted(source.glob("*.txt"))
    for path in files[1:]:
        (home / "grand-central" / "Annotation" / path.name).symlink_to(path)
    line = refused(["evaluate", "--data-home", str(home), "--n", "1", "--quiet"], capsys)
    assert "Annotation have digest" in line and "not the pinned" in line


# ---------------------------------------------------------------- 7. silent oddities

def test_fetch_check_of_an_unknown_data_set_is_an_error(capsys):
    line = refused(["fetch", "--check", "grand_central"], capsys)
    assert "unknown data set" in line and "grand_central" in line


@pytest.mark.parametrize("only", ["0", "", "1"])
def test_only_values_that_name_no_one_notebook_are_refused(only, tmp_path, kernel_env, capsys):
    line = refused(["reproduce", "--no-fetch", "--only", only, "--output", str(tmp_path / "o")],
                   capsys)
    assert "--only takes notebook numbers" in line
    assert not (tmp_path / "o").exists()


def test_model_with_a_predictor_that_takes_none_is_said(monkeypatch, capsys):
    def stop(*args):
        raise DataError("stop here")

    monkeypatch.setattr(experiment, "load_scene", stop)
    cli.main(["evaluate", "--predictor", "baseline", "--model", "x.joblib"])
    err = capsys.readouterr().err
    assert "note: --model is ignored: --predictor baseline loads no model" in err


def toy_notebooks(folder):
    folder.mkdir()
    nb = new_notebook(cells=[new_code_cell("smoke = False", metadata={"tags": ["parameters"]}),
                             new_code_cell("x = 1")],
                      metadata={"kernelspec": {"name": "python3", "display_name": "Python 3",
                                               "language": "python"}})
    nbformat.write(nb, folder / "01_toy.ipynb")
    return folder


def test_extra_with_notebooks_that_take_none_is_said_and_html_stays_in_the_output(
        in_tmp, kernel_env, monkeypatch):
    name = module(in_tmp, "robust_ext_pred", """
        from crowdnav.predictors import Predictor

        class Mine(Predictor):
            pass
        """)
    monkeypatch.setattr(reproduce, "notebooks_dir", lambda: toy_notebooks(in_tmp / "nbs"))
    said = []
    build = reproduce.checkout_root() / "build" / "html" / "01_toy.html"
    existed = build.exists()
    results = reproduce.run(fetch_missing=False, output_dir=in_tmp / "out",
                            figures_dir=in_tmp / "fig", extra=[f"{name}:Mine"], log=said.append)
    assert any("--extra is ignored: none of 01_toy takes extensions" in s for s in said)
    assert results[0].html == in_tmp / "out" / "html" / "01_toy.html"
    assert build.exists() == existed  # nothing written into the checkout


def test_generating_many_episodes_shows_progress(monkeypatch, capsys):
    from crowdnav import episodes

    monkeypatch.setattr(episodes, "_QUIET_BELOW", 3)
    EpisodeSet.generate(empty_scene(), 5, seed=0, window=(0, 50), progress=True)
    assert "drawing episodes" in capsys.readouterr().err
    EpisodeSet.generate(empty_scene(), 2, seed=0, window=(0, 50), progress=True)
    assert "drawing episodes" not in capsys.readouterr().err


@pytest.mark.parametrize("kwargs, message", [
    ({"p": 1.5}, "p is a keep probability"), ({"p": -0.1}, "p is a keep probability"),
    ({"p": float("nan")}, "p is a keep probability"),
    ({"episodes": [-1]}, r"-1 is outside 0..974"), ({"episodes": [1.5]}, "1.5 is not a whole"),
    ({"episodes": [99999]}, r"99999 is outside 0..974"), ({"episodes": 3}, "a sequence"),
])
def test_replay_robot_refuses_bad_arguments(kwargs, message, real_data_home):
    with pytest.raises(ValueError, match=message):
        authors.replay_robot("bully", **{"p": 0.5, **kwargs}, data_home=real_data_home)


# ---------------------------------------------------------------- 8. one line, not a traceback

@pytest.mark.parametrize("code, message", [
    ("class Mine:\n    def __init__(self):\n        raise RuntimeError('no model')\n", None),
    ("raise RuntimeError('broken at import')\n", "importing it raised RuntimeError: broken"),
    ("def oops(:\n", "a syntax error in"),
])
def test_a_failing_extension_is_one_clear_error(code, message, in_tmp):
    if message is None:  # fails in __init__: a real Predictor subclass
        code = ("from crowdnav.predictors import Predictor\n"
                + code.replace("class Mine:", "class Mine(Predictor):"))
        message = r"robust_ext_bad:Mine\(\) failed: RuntimeError: no model"
    module(in_tmp, "robust_ext_bad", code)
    with pytest.raises(ValueError, match=message):
        experiment.load_extension("robust_ext_bad:Mine")


def test_fetch_with_a_file_as_data_home_is_refused(tmp_path, capsys):
    (tmp_path / "afile").write_text("x")
    line = refused(["fetch", "--data-home", str(tmp_path / "afile"), "--quiet"], capsys)
    assert "--data-home" in line and "is a file" in line


@pytest.mark.parametrize("option", ["--seed", "--n-jobs"])
def test_negative_seed_and_zero_jobs_name_the_option(option, capsys):
    value = "-1" if option == "--seed" else "0"
    line = refused(["evaluate", option, value], capsys)
    assert f"argument {option}" in line


@pytest.mark.parametrize("signum, status, said", [
    (signal.SIGTERM, 128 + signal.SIGTERM, "stopped (SIGTERM)"),
    (signal.SIGINT, 130, "interrupted"),
    (signal.SIGHUP, 128 + signal.SIGHUP, "stopped (SIGHUP)"),  # a closed terminal
])
def test_a_signal_stops_the_cli_process_with_one_line(signum, status, said):
    """The real command in its own process, stopped while it works: its clean-up runs."""
    code = ("import signal, sys, time\nfrom crowdnav import cli\n"
            # As in a terminal (a test runner's workers may ignore SIGINT and SIGHUP).
            "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
            "signal.signal(signal.SIGHUP, signal.SIG_DFL)\n"
            "cli._evaluate = lambda args: (print('working', flush=True), time.sleep(60))\n"
            "sys.exit(cli.main(['evaluate']))\n")
    process = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    # Signal once the command is at work (its handlers are installed), however slowly a
    # busy machine imports crowdnav.
    assert process.stdout.readline().strip() == "working"
    process.send_signal(signum)
    _, err = process.communicate(timeout=30)
    assert process.returncode == status
    assert err.strip() == f"crowdnav evaluate: {said}"
