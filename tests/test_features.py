import numpy as np
import pytest

from crowdnav import features
from crowdnav.data import load_grand_central

CELL = 30.0


def past_cells(points):
    return np.array(points, dtype=float)[None] * CELL


def row(f, name):
    return f[0, features.FEATURE_NAMES.index(name)]


def test_there_are_31_named_features():
    assert len(features.FEATURE_NAMES) == 31 == len(set(features.FEATURE_NAMES))
    assert features.features(np.zeros((3, 5, 2))).shape == (3, 31)


def test_straight_line_at_constant_speed():
    f = features.features(past_cells([(0, 0), (1, 0), (2, 0), (3, 0), (4, 0)]))
    assert [row(f, f"x{i}") for i in range(1, 6)] == [0, 1, 2, 3, 4]
    assert all(row(f, f"dx{j}") == 1 and row(f, f"dy{j}") == 0 for j in range(1, 5))
    assert all(row(f, f"s{j}") == 1 for j in range(1, 5)) and row(f, "s_mean") == 1
    assert all(row(f, f"a{k}") == 0 for k in range(1, 4)) and row(f, "a_mean") == 0
    assert all(row(f, f"th{j}") == 0 for j in range(1, 5))


def test_a_turn():
    # +x, +x, then (+1, +1), then (0, +2): y grows down the image
    f = features.features(past_cells([(0, 0), (1, 0), (2, 0), (3, 1), (3, 3)]))
    assert [row(f, f"s{j}") for j in range(1, 5)] == pytest.approx([1, 1, np.sqrt(2), 2])
    assert row(f, "s_mean") == pytest.approx((4 + np.sqrt(2)) / 4)
    assert [row(f, f"a{k}") for k in range(1, 4)] == pytest.approx([0, np.sqrt(2) - 1,
                                                                     2 - np.sqrt(2)])
    assert row(f, "a_mean") == pytest.approx(1 / 3)
    assert [row(f, f"th{j}") for j in range(1, 5)] == pytest.approx([0, 0, np.pi / 4, np.pi / 2])


def test_a_stop():
    f = features.features(past_cells([(5, 5), (6, 5), (6, 5), (6, 5), (6, 5)]))
    assert [row(f, f"s{j}") for j in range(1, 5)] == [1, 0, 0, 0]
    assert [row(f, f"a{k}") for k in range(1, 4)] == [-1, 0, 0]
    assert [row(f, f"th{j}") for j in range(1, 5)] == [0, 0, 0, 0]


def test_features_refuse_bad_shapes():
    with pytest.raises(ValueError, match=r"shape \(n, 5, 2\)"):
        features.features(np.zeros((2, 4, 2)))
    with pytest.raises(ValueError, match="NaN"):
        features.features(np.full((1, 5, 2), np.nan))


def test_pad_history_repeats_the_earliest():
    padded = features.pad_history([[(1, 1)], [(0, 0), (1, 0), (2, 0), (3, 0), (4, 0), (5, 0)]])
    np.testing.assert_array_equal(padded[0], np.ones((5, 2)))
    np.testing.assert_array_equal(padded[1, :, 0], [1, 2, 3, 4, 5])
    with pytest.raises(ValueError, match="empty"):
        features.pad_history([[]])


def test_windows_and_scene_history_on_a_written_scene(write_annotations):
    lines = "".join(f"{30 * i} 100 {20 * i}\n" for i in range(12))
    home = write_annotations({"000001.txt": lines, "000002.txt": "500 500 60\n530 500 80\n"})
    t = load_grand_central(home, min_length=1, cache=False)
    w = features.make_windows(t)
    assert len(w) == 12 - 9 and w.step.tolist() == [4, 5, 6]
    np.testing.assert_array_equal(w.past[0, :, 0], [0, 30, 60, 90, 120])
    np.testing.assert_array_equal(w.future[0, :, 0], [150, 180, 210, 240, 270])
    ids, past = features.scene_history(t, 4)
    assert sorted(ids.tolist()) == [1, 2]
    second = past[ids.tolist().index(2)]
    np.testing.assert_array_equal(second[:, 0], [500, 500, 500, 500, 530])


def test_windows_skip_interpolated_rows_unless_asked(write_annotations):
    lines = "".join(f"{30 * i} 100 {20 * i}\n" for i in range(12) if i != 6)
    t = load_grand_central(write_annotations({"000001.txt": lines}), min_length=1, cache=False)
    assert len(features.make_windows(t, include_interpolated=True)) == 3
    assert len(features.make_windows(t)) == 0


def test_real_windows(real_data_home):
    w = features.make_windows(load_grand_central(real_data_home))
    assert len(w) > 300_000
    assert np.isfinite(features.features(w.past[:1000])).all()


def test_sample_scenes_takes_whole_steps():
    from crowdnav.features import Windows

    step = np.repeat(np.arange(10), 5)
    w = Windows(np.zeros((50, 5, 2)), np.zeros((50, 5, 2)), np.arange(50), step)
    sample = w.sample_scenes(12, 0)
    assert 12 <= len(sample) <= 15  # three whole steps
    kept = np.unique(sample.step)
    assert all((sample.step == s).sum() == 5 for s in kept)
    assert len(w.sample_scenes(12, 0)) == len(sample)  # seeded
    assert len(w.sample_scenes(100, 0)) == 50
