"""What a new user types: every bad input refused with one clear line naming the
file or the option (exit status 2), and ``crowdnav reproduce`` as it prints."""

import os
import re
import types

import nbformat
import numpy as np
import pytest
from nbformat.v4 import new_code_cell, new_notebook

from crowdnav import cli, grid, reproduce
from crowdnav.data import DataError
from crowdnav.sim import EpisodeSet
from tests.helpers import refused

HEADER = "# crowdnav episodes; seed=0; window=0:100; open_grid=0; source=generated\n"
COLUMNS = "start_step,start_row,start_col,goal_row,goal_col,optimal_steps\n"



# ---------------------------------------------------------------- options

def test_negative_n_is_refused(capsys):
    line = refused(["evaluate", "--episodes", "authors", "--n", "-5"], capsys)
    assert "--n" in line and "0 or more" in line


def test_n_zero_is_refused_for_held_out_episodes(capsys):
    line = refused(["evaluate", "--episodes", "held-out", "--n", "0"], capsys)
    assert "--n must be at least 1" in line


@pytest.mark.parametrize("extra", [["--predictor", "perfect"], ["--horizon", "3"],
                                   ["--radius", "2"]])
def test_a_dstar_option_with_another_policy_is_refused(extra, capsys):
    line = refused(["evaluate", "--policy", "sacadrl", *extra], capsys)
    assert extra[0] in line and "--policy sacadrl" in line


def test_horizon_outside_one_to_five_is_refused(capsys):
    assert "--horizon must be 1..5" in refused(["evaluate", "--horizon", "7"], capsys)


@pytest.mark.parametrize("command", [["fetch", "--check"], ["reproduce"], ["evaluate"]])
def test_data_home_is_accepted_before_and_after_every_subcommand(command):
    parser = cli.build_parser()
    assert parser.parse_args([*command, "--data-home", "X"]).data_home == "X"
    assert parser.parse_args(["--data-home", "Y", *command]).data_home == "Y"
    assert parser.parse_args(command).data_home is None


def test_an_unknown_extension_is_refused_before_the_first_notebook(tmp_path, kernel_env,
                                                                   capsys):
    line = refused(["reproduce", "--extra", "nosuch:X", "--no-fetch",
                    "--output", str(tmp_path / "out")], capsys)
    assert "nosuch" in line and "cannot import" in line
    assert not (tmp_path / "out").exists()  # no notebook was started


def test_a_data_home_that_does_not_verify_names_no_fetch(tmp_path, kernel_env, capsys):
    home = tmp_path / "home"
    for name in ("grand-central", "cadrl_ros", "paper-episodes"):
        (home / name).mkdir(parents=True)  # present but empty: not the pinned data
    line = refused(["reproduce", "--data-home", str(home), "--output", str(tmp_path / "out")],
                   capsys)
    assert "does not verify" in line and str(home) in line
    assert "--no-fetch" in line and "risk" in line


# ---------------------------------------------------------------- episode files

def episode_file(tmp_path, *rows):
    path = tmp_path / "episodes.csv"
    path.write_text(HEADER + COLUMNS + "".join(",".join(map(str, r)) + "\n" for r in rows))
    return path


GOOD = (10, 5, 5, 5, 20, 15)


def test_a_good_episode_file_loads(tmp_path):
    episodes = EpisodeSet.load(episode_file(tmp_path, GOOD, GOOD))
    assert len(episodes) == 2 and episodes[0].goal == (5, 20)


@pytest.mark.parametrize("row, message", [
    ((10, 5, 5, 36, 20, 31), "off the 36x64 grid"),
    ((10, 5, 64, 5, 20, 44), "off the 36x64 grid"),
    ((10, -1, 5, 5, 20, 15), "off the 36x64 grid"),
    ((10, 5, 5, 5, 20, 0), "optimal steps 0, fewer than the 15 king moves"),
    ((10, 5, 5, 5, 20, 14), "optimal steps 14, fewer than the 15 king moves"),
    ((-3, 5, 5, 5, 20, 15), "start step -3 is outside the recording"),
])
def test_a_bad_episode_row_is_refused_naming_file_and_line(tmp_path, row, message):
    path = episode_file(tmp_path, GOOD, row)
    with pytest.raises(DataError, match=message) as err:
        EpisodeSet.load(path)
    assert f"{path}, line 4" in str(err.value)


def test_an_episode_file_with_a_fraction_is_refused(tmp_path):
    path = episode_file(tmp_path, GOOD, (10, 5, 5.5, 5, 20, 15))
    with pytest.raises(DataError, match=f"{path}, line 4: expected whole numbers"):
        EpisodeSet.load(path)


def test_a_start_step_past_the_recording_names_the_file(tmp_path):
    scene = types.SimpleNamespace(n_steps=100, walkable=np.ones(grid.SHAPE, bool))
    path = episode_file(tmp_path, GOOD, (99, 5, 5, 5, 20, 15))
    with pytest.raises(DataError, match=r"line 4: start step 99 is outside the recording "
                       r"\(steps 0..98"):
        EpisodeSet.load(path, scene)


def test_cli_refuses_an_episode_file_off_the_grid(real_data_home, tmp_path, capsys):
    path = episode_file(tmp_path, (4100, 5, 70, 5, 20, 15))
    line = refused(["evaluate", "--data-home", str(real_data_home), "--episodes", str(path),
                    "--quiet"], capsys)
    assert str(path) in line and "off the 36x64 grid" in line


def authors_home(tmp_path, rows):
    home = tmp_path / "home"
    (home / "paper-episodes").mkdir(parents=True)
    np.save(home / "paper-episodes" / "gen_paths.npy", rows)
    return home


def test_an_episode_that_starts_at_its_goal_is_kept_and_noted(tmp_path):
    home = authors_home(tmp_path, np.array([GOOD, (10, 5, 5, 5, 5, 0)], dtype=np.int64))
    episodes = EpisodeSet.from_authors(home)
    assert len(episodes) == 2
    assert episodes.notes["episodes that start at their goal"] == 1


def test_a_float_gen_paths_is_refused(tmp_path):
    home = authors_home(tmp_path, np.array([GOOD], dtype=np.float64))
    with pytest.raises(DataError, match="gen_paths.npy: expected integer rows .* float64"):
        EpisodeSet.from_authors(home)


@pytest.mark.parametrize("row, message", [
    ((10, 5, 5, 5, 9, 0), "row 1 .*optimal steps 0, fewer than the 4 king moves"),
    ((10, 5, 5, 40, 5, 35), "row 1 .*off the 36x64 grid"),
    ((7000, 5, 5, 5, 20, 15), "row 1 .*start step 7000 is outside the recording"),
])
def test_a_bad_authors_row_is_refused_naming_the_file(tmp_path, row, message):
    home = authors_home(tmp_path, np.array([GOOD, row], dtype=np.int64))
    scene = types.SimpleNamespace(n_steps=6001, walkable=np.ones(grid.SHAPE, bool))
    with pytest.raises(DataError, match=message) as err:
        EpisodeSet.from_authors(home, scene)
    assert str(home / "paper-episodes" / "gen_paths.npy") in str(err.value)


# ---------------------------------------------------------------- reproduce

def toy_notebooks(folder):
    """One notebook with two figures, through the library's plotting."""
    folder.mkdir()
    nb = new_notebook(cells=[
        new_code_cell("smoke = False", metadata={"tags": ["parameters"]}),
        new_code_cell("from crowdnav import plotting\nplotting.use_style()"),
        new_code_cell("fig, ax = plotting.subplots()\nax.plot([1, 2])\n"
                      "plotting.savefig(fig, 'toy_first');"),
        new_code_cell("fig, ax = plotting.subplots()\nax.plot([2, 1])\n"
                      "plotting.savefig(fig, 'toy_second');"),
    ], metadata={"kernelspec": {"name": "python3", "display_name": "Python 3",
                                "language": "python"}})
    nbformat.write(nb, folder / "01_toy.ipynb")
    return folder


def test_reproduce_shows_every_figure_writes_html_and_talks_plainly(tmp_path, kernel_env,
                                                                    monkeypatch, capfd):
    monkeypatch.setattr(reproduce, "notebooks_dir", lambda: toy_notebooks(tmp_path / "nbs"))
    status = cli.main(["reproduce", "--no-fetch", "--output", str(tmp_path / "out"),
                       "--figures", str(tmp_path / "fig"), "--html", str(tmp_path / "html")])
    out, err = capfd.readouterr()  # the kernel's own stderr too
    assert status == 0, err
    assert "done: 1 notebook in" in out
    assert "wrote 2 figures and tables" in out
    assert str(tmp_path / "html") in out
    assert "without encryption" not in out + err
    # Every figure on the page, not only the first (a style context once
    # turned interactive mode off for the rest of the kernel).
    executed = nbformat.read(tmp_path / "out" / "01_toy.ipynb", as_version=4)
    saving = [c for c in executed.cells if "savefig(" in c.source]
    assert len(saving) == 2
    for cell in saving:
        assert any("image/png" in o.get("data", {}) for o in cell.outputs), cell.source
    page = (tmp_path / "html" / "01_toy.html").read_text()
    assert len(re.findall(r'<img [^>]*src="data:image/png;base64,', page)) == 2


def test_plural():
    assert reproduce.plural(1, "notebook", "notebooks") == "1 notebook"
    assert reproduce.plural(2, "notebook", "notebooks") == "2 notebooks"


def test_a_second_trainer_waits_for_the_first(tmp_path):
    """``experiment.grid_sacadrl`` trains under a lock, so notebook 04 waits for the
    training ``crowdnav reproduce`` starts in the background instead of doing it twice."""
    import subprocess
    import sys
    import time

    from crowdnav.cache import lock as _exclusive

    lock, order = tmp_path / "weights.lock", tmp_path / "order.txt"
    holder = subprocess.Popen([sys.executable, "-c", (
        "import time, pathlib; from crowdnav.cache import lock as _exclusive\n"
        f"with _exclusive(pathlib.Path({str(lock)!r})):\n"
        f"    pathlib.Path({str(order)!r}).write_text('first ')\n"
        "    time.sleep(1.5)\n"
        f"    pathlib.Path({str(order)!r}).write_text('first done ')\n")])
    while not order.exists():
        assert holder.poll() is None, "the lock holder stopped early"
        time.sleep(0.01)
    with _exclusive(lock):
        order.write_text(order.read_text() + "second")
    holder.wait()
    assert order.read_text() == "first done second"


@pytest.mark.skipif(not hasattr(os, "nice"), reason="no process priorities here")
def test_a_background_job_runs_at_the_lowest_priority_and_reports_a_failure(tmp_path):
    code = ("import os, pathlib\n"
            "group = pathlib.Path('/proc/self/autogroup')\n"
            "print(os.nice(0), group.read_text().split()[-1] if group.exists() else 19)")
    job = reproduce._start_background(code, tmp_path / "ok.log", "nothing lost", niceness=19)
    job[0].wait(timeout=60)
    said = []
    reproduce._finish_background(job, said.append)
    assert (tmp_path / "ok.log").read_text().split() == ["19", "19"] and said == []
    job = reproduce._start_background("raise SystemExit(3)", tmp_path / "bad.log", "redone here")
    job[0].wait(timeout=60)
    reproduce._finish_background(job, said.append)
    assert said == [f"a background job failed (exit 3; see {tmp_path / 'bad.log'}); redone here"]
