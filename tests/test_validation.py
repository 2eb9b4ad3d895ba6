"""The dense validation set: a time-shifted copy of the validation window's crowd laid over it."""

import numpy as np
import pytest

from crowdnav.data import load_grand_central
from crowdnav.sim import Scene
from crowdnav.splits import time_split
from crowdnav.training.validation import (
    DenseValidation,
    dense_validation,
    overlaid_trajectories,
    present_per_step,
)


@pytest.fixture(scope="module")
def crowd(real_data_home):
    return load_grand_central(real_data_home, min_length=1)


def _positions(trajectories, t):
    rows = trajectories.step == t
    return sorted(map(tuple, trajectories.xy[rows].round(6)))


def test_the_copy_shows_the_crowd_half_a_window_later(crowd):
    window = (3526, 4030)
    dense = overlaid_trajectories(crowd, window)
    first, stop = window
    half = (stop - first) // 2
    for t in (first, first + 100, stop - 1):
        source = first + (t - first + half) % (stop - first)
        assert _positions(dense, t) == sorted(_positions(crowd, t) + _positions(crowd, source))
    # Outside the window nothing changes, and the container stays well formed:
    # ids increasing, each trajectory's steps consecutive (gap-filled).
    counts, original = present_per_step(dense), present_per_step(crowd)
    assert (counts[:first] == original[:first]).all() and (counts[stop:] == original[stop:]).all()
    assert (counts[first:stop] == original[first:stop] + np.roll(original[first:stop], -half)).all()
    assert (np.diff(dense.ped_id) > 0).all()
    for i in range(len(crowd), len(dense)):
        steps = dense.step[dense.offsets[i]:dense.offsets[i + 1]]
        assert (np.diff(steps) == 1).all()
    assert dense.digest != crowd.digest
    Scene(dense, np.ones((36, 64), bool)).history(first + 10)  # the simulator reads it


def test_a_kept_fraction_thins_the_copy_by_trajectory(crowd):
    window = (3526, 4030)
    none = overlaid_trajectories(crowd, window, keep=0.0)
    assert (present_per_step(none) == present_per_step(crowd)).all()
    some = overlaid_trajectories(crowd, window, keep=0.5, seed=3)
    extra = present_per_step(some, window).sum() - present_per_step(crowd, window).sum()
    assert 0.35 < extra / present_per_step(crowd, window).sum() < 0.65
    with pytest.raises(ValueError, match="keep"):
        overlaid_trajectories(crowd, window, keep=1.5)


def test_dense_validation_matches_the_test_windows_mean_density(real_data_home, crowd):
    scene = Scene(crowd)
    dense_scene, episodes, density = dense_validation(scene, DenseValidation(n=50),
                                                      data_home=real_data_home)
    assert density["dense validation mean"] == pytest.approx(density["test mean"], rel=0.03)
    assert density["validation mean"] < 0.7 * density["test mean"]
    val = time_split(real_data_home).window("val")
    # Every episode ends inside the validation window, even at its step cap.
    assert len(episodes) == 50
    assert episodes.start_step.min() >= val[0]
    assert episodes.start_step.max() + DenseValidation().step_cap <= val[1]
    assert dense_scene.walkable is scene.walkable


def test_the_dense_set_uses_the_rl_trainers_step_cap():
    from crowdnav.policies.grid_cadrl import PPOSettings

    assert DenseValidation().step_cap == PPOSettings().step_cap
    assert DenseValidation().n >= 1000
