"""The evaluator's fast path: forecasts computed once per step, in one
vectorised pass where the predictor has one, give the very records and
forecasts of asking the predictor at every step of every episode."""

import numpy as np
import pandas as pd
import pytest

from crowdnav import experiment, grid
from crowdnav.evaluate import evaluate, forecasts_once
from crowdnav.features import N_FUTURE
from crowdnav.policies import DStarLitePolicy
from crowdnav.predictors import (
    Baseline,
    ConstantVelocity,
    NoisyOracle,
    Perfect,
    Precomputed,
    Predictor,
    occupancy_from_paths,
    precompute,
)
from crowdnav.predictors.base import occupancy_from_paths_of_steps
from crowdnav.predictors.precomputed import episode_steps
from crowdnav.sim import EpisodeSet


class Drift(Predictor):
    """A row-wise predictor of one's own: the default vectorised table serves it."""

    name = "Drift"
    rowwise = True

    def predict(self, past, ped_id=None, step=None):
        velocity = 0.7 * (past[:, -1] - past[:, -2]) + np.array([3.0, -2.0])
        return past[:, -1:, :] + np.arange(1, N_FUTURE + 1)[None, :, None] * velocity[:, None]


class FasterThanConstant(ConstantVelocity):
    """Redefines ``predict`` without saying it is row-wise: asked step by step."""

    def predict(self, past, ped_id=None, step=None):
        future = super().predict(past)
        return future + (future - past[:, -1:, :])


class Counting(Predictor):
    """Not precomputable: it counts how often it is asked."""

    name = "Counting"
    precomputable = False

    def __init__(self):
        self.calls = 0

    def predict(self, past, ped_id=None, step=None):
        self.calls += 1
        return np.repeat(past[:, -1:], N_FUTURE, axis=1)


@pytest.fixture(scope="module")
def setting(real_data_home):
    scene = experiment.load_scene(real_data_home)
    perfect = Perfect().fit(scene.trajectories)
    held_out = experiment.held_out_episodes(scene, 200, seed=0, data_home=real_data_home)
    authors = EpisodeSet.from_authors(real_data_home, scene)
    return scene, perfect, held_out, authors


def per_step(predictor, scene, t):
    ids, past = scene.history(int(t))
    return predictor.occupancy(past, ped_id=ids, step=int(t))


def sample_steps(scene, n=60, seed=0):
    rng = np.random.default_rng(seed)
    # Both ends of the recording (people entering, the future running out) and the middle.
    ends = [0, 1, 2, scene.n_steps - 6, scene.n_steps - 3, scene.n_steps - 1]
    return np.unique(np.r_[ends, rng.integers(0, scene.n_steps, n)])


@pytest.mark.parametrize("name", ["Perfect", "Baseline", "Baseline r0", "Baseline r2 grow",
                                  "ConstantVelocity", "Drift"])
def test_a_vectorised_table_is_the_predictor_asked_at_each_step(setting, name):
    scene, perfect = setting[:2]
    predictor = {"Perfect": perfect, "Baseline": Baseline(), "Baseline r0": Baseline(0),
                 "Baseline r2 grow": Baseline(2, grow=True),
                 "ConstantVelocity": ConstantVelocity(), "Drift": Drift()}[name]
    steps = sample_steps(scene)
    assert predictor.occupancy_table(scene, steps) is not None  # the one-pass path is taken
    table = precompute(predictor, scene, steps)
    for t in steps:
        np.testing.assert_array_equal(table.occupancy(step=t), per_step(predictor, scene, t),
                                      err_msg=f"{name} at step {t}")
    # Some steps were forecast at all: the comparison is not of empty grids.
    assert sum(table.occupancy(step=t).sum() for t in steps) > 1000


def test_perfect_table_borrowing_the_scenes_taken_cells_is_its_own_pass(setting):
    scene, perfect = setting[:2]
    # The scene replays the fitted recording, so its table of taken cells is lent;
    # without the scene the rows are rasterised by the table itself.
    for steps in (sample_steps(scene), np.arange(scene.n_steps)):
        np.testing.assert_array_equal(perfect.occupancy_table(scene, steps),
                                      perfect.occupancy_table(None, steps))


def test_a_subclass_that_redefines_predict_is_asked_step_by_step(setting):
    scene = setting[0]
    faster = FasterThanConstant()
    steps = np.arange(3000, 3020)
    assert faster.occupancy_table(scene, steps) is None
    table = precompute(faster, scene, steps)
    for t in steps:
        np.testing.assert_array_equal(table.occupancy(step=t), per_step(faster, scene, t))
    # ... and it is its own forecast, not constant velocity's.
    assert any((table.occupancy(step=t) != per_step(ConstantVelocity(), scene, t)).any()
               for t in steps)


def rasterised_one_by_one(current, future):
    """The occupancy rule written plainly: pedestrian by pedestrian, step by step."""
    out = np.zeros((N_FUTURE, *grid.SHAPE), dtype=bool)
    for now, ahead in zip(current, future):
        points = [now, *ahead]
        for k in range(1, N_FUTURE + 1):
            a, b = points[k - 1], points[k]
            if not np.isfinite(b).all():
                continue
            if not np.isfinite(a).all():  # (re)appears: its cell alone
                out[k - 1][tuple(grid.px_to_cell(b))] = True
                continue
            chain = grid.rasterise_segment(grid.px_to_cell(a), grid.px_to_cell(b))
            for cell in chain if len(chain) == 1 else chain[1:]:  # not the cell it left
                out[k - 1][tuple(cell)] = True
    return out


def test_paths_of_many_steps_are_rasterised_as_each_step_alone():
    rng = np.random.default_rng(4)
    n, groups = 400, 7
    current = rng.uniform([0, 0], [grid.WIDTH_PX, grid.HEIGHT_PX], size=(n, 2))
    future = current[:, None] + np.cumsum(rng.normal(0, 40, size=(n, N_FUTURE, 2)), axis=1)
    future[rng.random((n, N_FUTURE)) < 0.1] = np.nan  # gone, and some back again
    current[rng.random(n) < 0.05] = np.nan
    group = rng.integers(0, groups, n)
    many = occupancy_from_paths_of_steps(current, future, group, groups)
    for g in range(groups):
        want = rasterised_one_by_one(current[group == g], future[group == g])
        np.testing.assert_array_equal(many[g], want)
        np.testing.assert_array_equal(occupancy_from_paths(current[group == g],
                                                           future[group == g]), want)


def test_the_steps_of_episodes_are_the_union_of_their_reach(setting):
    scene, _, held_out, authors = setting
    for episodes, cap in [(held_out.head(30), 200), (authors.head(50), 7)]:
        want = set()
        for start in episodes.start_step:
            want.update(range(start, min(start + cap, scene.n_steps - 1) + 1))
        assert episode_steps(episodes, scene, cap).tolist() == sorted(want)


def subset(episodes, indices):
    return EpisodeSet(episodes.start_step[indices], episodes.start[indices],
                      episodes.goal[indices], episodes.optimal_steps[indices], episodes.seed,
                      episodes.window, episodes.open_grid, episodes.source)


@pytest.mark.parametrize("name,horizon", [("Perfect", 1), ("Perfect", 5), ("Baseline", 5),
                                          ("ConstantVelocity", 3), ("noisy oracle", 5),
                                          ("Drift", 2)])
def test_the_fast_path_gives_the_records_of_asking_at_every_step(setting, name, horizon):
    scene, perfect, held_out, authors = setting
    predictor = {"Perfect": perfect, "Baseline": Baseline(),
                 "ConstantVelocity": ConstantVelocity(), "Drift": Drift(),
                 "noisy oracle": NoisyOracle(perfect, 0.6)}[name]
    for episodes in (subset(held_out, np.arange(1, 200, 25)),
                     subset(authors, np.arange(7, 975, 121))):
        policy = DStarLitePolicy(predictor, horizon)
        fast = evaluate(policy, scene, episodes, seed=5)
        assert policy.predictor is predictor  # the caller's policy has its predictor back
        slow = evaluate(policy, scene, episodes, seed=5, precompute=False)
        pd.testing.assert_frame_equal(fast, slow)
        assert fast["steps"].sum() > len(episodes)  # episodes ran, not a trivial table


def test_evaluate_hands_the_policy_tables_of_the_episodes_steps(setting):
    scene, perfect, held_out, _ = setting
    episodes = held_out.head(5)
    policy = DStarLitePolicy(NoisyOracle(perfect, 0.5))
    with forecasts_once(policy, scene, episodes) as asked:
        assert isinstance(asked.oracle, Precomputed)  # the oracle's draws stay per episode
        assert policy.predictor is asked and asked.p == 0.5
        table = asked.oracle
        held = (np.arange(len(table.packed)) if table.known is None
                else np.flatnonzero(table.known)) + table.first_step
        np.testing.assert_array_equal(held, episode_steps(episodes, scene, 200))
    assert policy.predictor.oracle is perfect


def test_a_predictor_that_is_not_precomputable_is_asked_at_every_step(setting):
    scene, _, held_out, _ = setting
    episodes = held_out.head(3)
    counting = Counting()
    records = evaluate(DStarLitePolicy(counting, 1), scene, episodes)
    assert counting.calls == records["steps"].sum()


def test_behavior_cnn_predicts_on_one_thread_what_two_threads_compute(setting):
    import torch

    from crowdnav.features import make_windows
    from crowdnav.predictors import BehaviorCNN
    from crowdnav.predictors.behavior_cnn import decode, encode, scene_windows

    scene = setting[0]
    windows = make_windows(scene.trajectories)
    cnn = BehaviorCNN(filters=8, epochs=1, seed=0).fit_windows(windows.sample(40, 0))
    test = windows.sample(40, 1)
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        want = np.empty((len(test), N_FUTURE, 2))
        with torch.no_grad():  # the forward passes on the caller's two threads
            for group in scene_windows(test.step):
                volume, _, _ = encode(test.past[group])
                output = cnn.network(torch.tensor(volume[None]))[0].numpy()
                want[group] = decode(output, test.past[group])
        got = cnn.predict(test.past, ped_id=test.ped_id, step=test.step)
        assert torch.get_num_threads() == 2  # the caller's setting is back
    finally:
        torch.set_num_threads(before)
    np.testing.assert_array_equal(got, want)
