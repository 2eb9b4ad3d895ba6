import numpy as np
import pytest

from crowdnav import splits


class Fake:
    def __init__(self, first, last):
        self.first_step = np.array(first)
        self.last_step = np.array(last)
        self.ped_id = np.arange(1, len(first) + 1)

    def count_per_step(self):
        counts = np.zeros(self.last_step.max() + 1, int)
        for f, last in zip(self.first_step, self.last_step):
            counts[f : last + 1] += 1
        return counts


def test_random_split_is_seeded_disjoint_and_complete():
    t = Fake(np.zeros(1000, int), np.ones(1000, int))
    a = splits.RandomSplit.from_trajectories(t, seed=3)
    b = splits.RandomSplit.from_trajectories(t, seed=3)
    c = splits.RandomSplit.from_trajectories(t, seed=4)
    assert a == b and a != c
    assert a.sizes() == {"train": 800, "val": 100, "test": 100}
    parts = [set(a.ids(p)) for p in splits.PARTS]
    assert set.union(*parts) == set(t.ped_id)
    assert sum(len(p) for p in parts) == 1000


def test_time_split_assigns_whole_trajectories_to_windows():
    s = splits.TimeSplit.from_fractions(100)
    assert (s.val_start, s.test_start) == (70, 80)
    t = Fake([0, 60, 70, 75, 80, 90], [69, 75, 79, 85, 99, 95])
    assert s.ids(t, "train").tolist() == [1]
    assert s.ids(t, "val").tolist() == [3]
    assert s.ids(t, "test").tolist() == [5, 6]  # 2 and 4 straddle a boundary
    assert s.window("test") == (80, 100)


def test_dense_span_stops_where_annotation_thins_out():
    t = Fake([0] * 10 + [0], [49] * 10 + [99])
    assert splits.dense_span(t) == 50
    assert splits.TimeSplit.from_recording(t).n_steps == 50


def test_real_time_split_test_window_holds_a_crowd(real_data_home):
    from crowdnav.data import load_grand_central

    annotated = load_grand_central(real_data_home, min_length=1, fill_gaps="none")
    s = splits.TimeSplit.from_recording(annotated)
    assert 5000 < s.n_steps < 5100
    first, stop = s.window("test")
    assert annotated.count_per_step()[first:stop].mean() > 100


def test_the_authors_episodes_lie_in_the_time_splits_training_window(real_data_home):
    # Notebook 05 calls the learned rows of its "authors' 975" block in-sample for this.
    from crowdnav import authors

    first, stop = splits.time_split(real_data_home).window("train")
    steps = authors.episodes(real_data_home)["start_step"]
    assert first <= steps.min() and steps.max() < stop
    assert (steps.min(), steps.max(), first, stop) == (2, 1998, 0, 3526)  # as notebook 05 says


def test_save_and_load_round_trip(tmp_path):
    t = Fake(np.zeros(20, int), np.ones(20, int))
    r = splits.RandomSplit.from_trajectories(t, seed=1)
    s = splits.TimeSplit.from_fractions(500)
    assert splits.load_split(r.save(tmp_path / "r.json")) == r
    assert splits.load_split(s.save(tmp_path / "s.json")) == s


def test_bad_parameters_are_refused():
    t = Fake([0], [1])
    with pytest.raises(ValueError, match="summing to 1"):
        splits.RandomSplit.from_trajectories(t, fractions=(0.5, 0.5, 0.5))
    with pytest.raises(ValueError, match="part must be one of"):
        splits.TimeSplit.from_fractions(10).window("holdout")
    with pytest.raises(ValueError):
        splits.TimeSplit(10, 8, 5)
