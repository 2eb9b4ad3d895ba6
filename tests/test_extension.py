"""The documented extension path: a predictor of your own in one class, in the evaluator."""

import os
import sys

import numpy as np
import pandas as pd
import pytest

from crowdnav import experiment, results
from crowdnav.evaluate import evaluate, summarise
from crowdnav.features import N_FUTURE
from crowdnav.policies import DStarLitePolicy
from crowdnav.predictors import ConstantVelocity, Predictor, precompute
from crowdnav.predictors.precomputed import steps_for
from crowdnav.sim import DEFAULT_STEP_CAP


class HalfSpeed(Predictor):
    """A toy: everyone keeps their last step's direction at half the speed."""

    name = "HalfSpeed"

    def predict(self, past, ped_id=None, step=None):
        velocity = 0.5 * (past[:, -1] - past[:, -2])
        return past[:, -1:, :] + np.arange(1, N_FUTURE + 1)[None, :, None] * velocity[:, None]


def test_a_toy_predictor_runs_in_the_evaluator(real_data_home):
    scene = experiment.load_scene(real_data_home)
    episodes = experiment.held_out_episodes(scene, 5, seed=3, data_home=real_data_home)
    policy = DStarLitePolicy(HalfSpeed())
    records = evaluate(policy, scene, episodes, n_jobs=1)
    summary = summarise(records)
    assert policy.name == "D* Lite + HalfSpeed"
    assert summary["episodes"] == 5 and summary["success rate"] > 0
    assert len(policy.expansions_per_step) > 0


# The README's one-file extension: a module beside you, named as module:ClassName.
YOUR_FILE = '''
import numpy as np

from crowdnav.features import N_FUTURE
from crowdnav.policies import Policy
from crowdnav.predictors import Predictor


class Drift(Predictor):
    name = "Drift"

    def predict(self, past, ped_id=None, step=None):
        velocity = past[:, -1] - past[:, -2]
        return past[:, -1:, :] + np.arange(1, N_FUTURE + 1)[None, :, None] * velocity[:, None]


class StandStill(Policy):
    name = "StandStill"

    def act(self, state):
        return 0
'''


@pytest.fixture
def your_module(tmp_path, monkeypatch):
    (tmp_path / "your_extension.py").write_text(YOUR_FILE)
    monkeypatch.chdir(tmp_path)
    yield "your_extension"
    sys.modules.pop("your_extension", None)


def test_your_predictor_and_policy_appear_in_the_results_table(real_data_home, your_module,
                                                               monkeypatch):
    monkeypatch.setattr("crowdnav.parallel.IN_PROCESS_BELOW", 0)  # your classes in workers
    scene = experiment.load_scene(real_data_home)
    episodes = experiment.held_out_episodes(scene, 6, seed=4, data_home=real_data_home)
    predictor = experiment.load_extension(f"{your_module}:Drift")
    policy = experiment.load_extension(f"{your_module}:StandStill")
    forecasts = precompute(predictor, scene, steps_for(episodes, scene, DEFAULT_STEP_CAP))
    runs = results.run({"D* Lite + Drift": DStarLitePolicy(forecasts), policy.name: policy,
                        "D* Lite + ConstantVelocity": DStarLitePolicy(ConstantVelocity())},
                       scene, episodes, n_jobs=2)
    table = results.table(runs, n_resamples=100)
    # An extension's label is its module:ClassName, never a built-in's.
    assert list(table.index) == ["D* Lite + Drift", f"{your_module}:StandStill",
                                 "D* Lite + ConstantVelocity"]
    # Drift is constant velocity under another name: the same rows.
    pd.testing.assert_frame_equal(runs["D* Lite + Drift"], runs["D* Lite + ConstantVelocity"])
    assert table.loc[f"{your_module}:StandStill", "success rate"] == 0  # it never moves


def test_cli_evaluates_your_predictor(real_data_home, your_module, capsys):
    from crowdnav import cli

    code = cli.main(["--data-home", str(real_data_home), "evaluate", "--predictor",
                     f"{your_module}:Drift", "--n", "3", "--quiet"])
    assert code == 0
    assert f"D* Lite + {your_module}:Drift" in capsys.readouterr().out


@pytest.mark.parametrize("spec, message", [
    ("no_colon", "module:ClassName"),
    ("surely_not_a_module:X", "cannot import"),
    ("your_extension:Missing", "has no 'Missing'"),
    ("your_extension:np", "neither"),
])
def test_a_bad_extension_is_named(your_module, spec, message):
    with pytest.raises(ValueError, match=message):
        experiment.load_extension(spec)


def test_a_stochastic_predictor_is_not_precomputed(real_data_home):
    from crowdnav.predictors import NoisyOracle, Perfect

    scene = experiment.load_scene(real_data_home)
    with pytest.raises(ValueError, match="cannot be precomputed"):
        precompute(NoisyOracle(Perfect().fit(scene.trajectories), 0.5), scene, range(5, 7))


def test_reproduce_hands_your_classes_to_the_notebooks(real_data_home, your_module, tmp_path,
                                                       monkeypatch):
    """``crowdnav reproduce --extra module:Class``: the notebook gets the list and, run in
    another folder, still imports your module from where you are."""
    for name in ("PYTHONPATH", "CROWDNAV_DATA", "CROWDNAV_FIGURES"):  # run() sets them
        if name in os.environ:
            monkeypatch.setenv(name, os.environ[name])
        else:
            monkeypatch.delenv(name, raising=False)
    import nbformat
    from nbformat.v4 import new_code_cell, new_notebook

    from crowdnav import cli

    folder = tmp_path / "nbs"
    folder.mkdir()
    nb = new_notebook(cells=[
        new_code_cell("smoke = False\nextra = []", metadata={"tags": ["parameters"]}),
        new_code_cell("from pathlib import Path\nfrom crowdnav import experiment\n"
                      "names = [experiment.load_extension(s).name for s in extra]\n"
                      "Path('loaded.txt').write_text(','.join(names))"),
    ], metadata={"kernelspec": {"name": "python3", "display_name": "Python 3",
                                "language": "python"}})
    nbformat.write(nb, folder / "05_toy.ipynb")
    from crowdnav import reproduce

    reproduce.run(notebooks=folder, extra=[f"{your_module}:Drift", f"{your_module}:StandStill"],
                  output_dir=tmp_path / "out", figures_dir=tmp_path / "fig",
                  data_home=real_data_home, fetch_missing=False, log=lambda *a: None)
    assert (folder / "loaded.txt").read_text() == (f"{your_module}:Drift,"
                                                   f"{your_module}:StandStill")
    assert cli.build_parser().parse_args(
        ["reproduce", "--extra", "a:B", "c:D"]).extra == ["a:B", "c:D"]
