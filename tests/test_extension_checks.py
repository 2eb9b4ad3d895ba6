"""Extensions checked where they enter: forecasts that make no sense, inputs changed in
place, ``sys.exit`` and exceptions at import or call, and labels that pass for a built-in."""

import sys

import numpy as np
import pandas as pd
import pytest

from crowdnav import cli, experiment
from crowdnav.evaluate import evaluate
from crowdnav.features import N_FUTURE
from crowdnav.policies import DStarLitePolicy, Policy
from crowdnav.predictors import ConstantVelocity, Perfect, Predictor, precompute
from crowdnav.predictors.base import (
    FAR_SHARE,
    FIRST_STEP_PX,
    ExtensionError,
    ForecastError,
    histories_of_steps,
)
from crowdnav.predictors.checks import check_forecaster


@pytest.fixture(scope="module")
def scene(real_data_home):
    return experiment.load_scene(real_data_home)


@pytest.fixture(scope="module")
def episodes(scene, real_data_home):
    return experiment.held_out_episodes(scene, 3, seed=5, data_home=real_data_home)


class Metres(Predictor):
    """Stays put, but answers in metres (about 0.027 m per px at the camera)."""

    name = "Metres"

    def predict(self, past, ped_id=None, step=None):
        return np.repeat(past[:, -1:, :] * 0.027, N_FUTURE, axis=1)


class FarOff(Predictor):
    """Answers 1e12 px off the frame."""

    name = "FarOff"

    def predict(self, past, ped_id=None, step=None):
        return np.repeat(past[:, -1:, :] + 1e12, N_FUTURE, axis=1)


class Zeroes(Predictor):
    """Zeroes its input in place, then stays put."""

    name = "Zeroes"

    def predict(self, past, ped_id=None, step=None):
        future = np.repeat(past[:, -1:, :], N_FUTURE, axis=1)
        past[:] = 0.0
        return future


class Exits(Predictor):
    name = "Exits"

    def predict(self, past, ped_id=None, step=None):
        sys.exit(4)


class Divides(Predictor):
    name = "Divides"
    precomputable = False  # asked in the episodes, so that the episode is known

    def predict(self, past, ped_id=None, step=None):
        return 1 // 0


class Trips(Policy):
    """Walks east and fails two steps into every episode."""

    name = "Trips"

    def reset(self, scene, episode, walkable, rng=None):
        super().reset(scene, episode, walkable, rng)
        self.start = episode.start_step

    def act(self, state):
        if state.t == self.start + 2:
            return {}["no such key"]
        return 0


@pytest.mark.parametrize("cls", [Metres, FarOff])
def test_forecasts_in_metres_or_off_the_frame_are_refused_in_the_evaluation(scene, episodes,
                                                                             cls):
    for precomputed in (True, False):
        with pytest.raises(ForecastError) as err:
            evaluate(DStarLitePolicy(cls()), scene, episodes, precompute=precomputed)
        message = str(err.value)
        assert "\n" not in message and f"predictor {cls.name!r}" in message
        assert f"more than {FIRST_STEP_PX:g} px" in message
        share = float(message.split(" px from the pedestrian's last position for ")[1]
                      .split("%")[0])
        assert share > 100 * FAR_SHARE  # the fraction that fails, stated


@pytest.mark.parametrize("cls", [Metres, FarOff])
def test_check_forecaster_refuses_them_too(scene, cls):
    with pytest.raises(AssertionError, match=rf"{cls.__name__}: .*more than 150 px"):
        check_forecaster(cls(), scene.trajectories, step=4020)


def test_constant_velocity_and_perfect_stay_legal_at_every_step_of_the_recording(scene):
    """The bound's other side: the glitches ConstantVelocity extrapolates are rare."""
    t = scene.trajectories
    steps = np.arange(t.n_steps)
    for predictor in (ConstantVelocity(), Perfect().fit(t)):
        table = precompute(predictor, scene, steps)  # refused at any step would raise
        assert len(table.steps) == t.n_steps
        index, ids, past = histories_of_steps(t, steps)
        first = predictor.predict(past, ped_id=ids, step=steps[index])[:, 0]
        seen = np.isfinite(first).all(axis=1)
        far = np.hypot(*(first - past[:, -1]).T) > FIRST_STEP_PX
        share = (np.bincount(index[seen], far[seen], len(steps))
                 / np.maximum(np.bincount(index[seen], minlength=len(steps)), 1))
        assert 0 < far[seen].mean() < 0.001 and share.max() < FAR_SHARE


def test_an_input_changed_in_place_raises_saying_so(scene, episodes):
    with pytest.raises(ForecastError, match="tried to change its input in place; the arrays "
                                            "it is handed are read-only"):
        evaluate(DStarLitePolicy(Zeroes()), scene, episodes)
    with pytest.raises(AssertionError, match="Zeroes: .*read-only"):
        check_forecaster(Zeroes(), scene.trajectories, step=4020)
    ids, past = scene.history(4020)
    ConstantVelocity().occupancy(past, ped_id=ids, step=4020)
    assert past.flags.writeable and ids.flags.writeable  # the caller's own arrays stay so


class Walls(Policy):
    """Stays, after walling in every cell of the mask it is handed."""

    name = "Walls"

    def reset(self, scene, episode, walkable, rng=None):
        walkable[:] = False

    def act(self, state):
        return 0


def test_a_policy_changing_the_walkable_mask_in_place_raises_saying_so(scene, episodes):
    with pytest.raises(ExtensionError, match=r"^policy 'Walls', episode 0, step \d+: tried to "
                                             "change an array it is handed in place; they are "
                                             "read-only"):
        evaluate(Walls(), scene, episodes)
    assert scene.walkable.any()


def test_sys_exit_at_call_is_reported_naming_the_extension(scene, episodes):
    with pytest.raises(ExtensionError, match=r"predictor 'Exits' at step \d+.*sys.exit\(4\)"):
        evaluate(DStarLitePolicy(Exits()), scene, episodes)
    with pytest.raises(AssertionError, match=r"Exits: .*sys.exit\(4\)"):
        check_forecaster(Exits(), scene.trajectories, step=4020)


def test_an_extensions_exception_is_one_line_naming_episode_and_step(scene, episodes):
    with pytest.raises(ExtensionError) as err:
        evaluate(Trips(), scene, episodes)
    start = int(episodes.start_step[0])
    assert str(err.value) == (f"policy 'Trips', episode 0, step {start + 2}: "
                              "KeyError: 'no such key'")
    assert isinstance(err.value.__cause__, KeyError)  # the whole stack, for --traceback
    with pytest.raises(ExtensionError) as err:
        evaluate(DStarLitePolicy(Divides()), scene, episodes)
    assert str(err.value) == (f"episode 0: predictor 'Divides' at step {start}: predict() "
                              "raised ZeroDivisionError: integer division or modulo by zero")


EXTENSIONS = '''
import sys

import numpy as np

from crowdnav.predictors import Predictor


class DupName(Predictor):
    """Stays put, under a built-in's name."""

    name = "Perfect"

    def predict(self, past, ped_id=None, step=None):
        return np.repeat(past[:, -1:, :], 5, axis=1)


class Divides(Predictor):
    name = "Divides"

    def predict(self, past, ped_id=None, step=None):
        return 1 // 0


class ExitsWhenMade(Predictor):
    def __init__(self):
        sys.exit(5)
'''


@pytest.fixture
def mod(tmp_path, monkeypatch):
    (tmp_path / "mod.py").write_text(EXTENSIONS)
    (tmp_path / "exits_at_import.py").write_text("import sys\nsys.exit(3)\n")
    (tmp_path / "interrupts.py").write_text("raise KeyboardInterrupt\n")
    monkeypatch.chdir(tmp_path)
    yield "mod"
    for name in ("mod", "exits_at_import", "interrupts"):
        sys.modules.pop(name, None)


def test_an_extension_named_like_a_built_in_gets_its_own_row(mod, scene, episodes):
    (dup,) = experiment.load_extensions(["mod:DupName"], taken=["Perfect", "Baseline"])
    assert dup.name == "mod:DupName"
    assert DStarLitePolicy(dup).name == "D* Lite + mod:DupName" != DStarLitePolicy(
        Perfect()).name
    for specs, taken in ((["mod:DupName", "mod:DupName"], ()), (["mod:DupName"],
                                                                ["mod:DupName"])):
        with pytest.raises(ValueError, match="^mod:DupName: a row of that name is already") \
                as err:
            experiment.load_extensions(specs, taken)
        assert "\n" not in str(err.value)


def test_sys_exit_and_interrupts_at_import_or_construction_are_reported(mod, capsys):
    with pytest.raises(ValueError, match=r"importing it called sys.exit\(3\)"):
        experiment.extension_class("exits_at_import:X")
    with pytest.raises(ValueError, match=r"mod:ExitsWhenMade\(\) called sys.exit\(5\)"):
        experiment.load_extension("mod:ExitsWhenMade")
    with pytest.raises(KeyboardInterrupt):  # reported, and not swallowed
        experiment.extension_class("interrupts:X")
    assert "interrupted while importing 'interrupts'" in capsys.readouterr().err


def test_the_command_line_says_one_line_or_with_traceback_the_stack(mod, real_data_home,
                                                                    capsys):
    argv = ["--data-home", str(real_data_home), "evaluate", "--predictor", "mod:Divides",
            "--n", "2", "--quiet"]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("crowdnav evaluate: predictor 'mod:Divides' at step ")
    assert "ZeroDivisionError" in err and len(err.splitlines()) == 1
    with pytest.raises(ExtensionError) as raised:
        cli.main([*argv, "--traceback"])
    assert isinstance(raised.value.__cause__, ZeroDivisionError)


def test_records_are_as_before_for_crowdnavs_own_predictors(scene, episodes):
    """The checks change no record: asked at every step or from a table, the same."""
    policy = DStarLitePolicy(ConstantVelocity())
    pd.testing.assert_frame_equal(evaluate(policy, scene, episodes),
                                  evaluate(policy, scene, episodes, precompute=False))
