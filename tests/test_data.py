import numpy as np
import pytest

from crowdnav import data
from crowdnav.data import DataError, load_grand_central

GOOD = "100 200 0\n130 200 20\n160 210 40\n"


def load(home):
    return load_grand_central(home, min_length=1, cache=False)


def test_counts_match_the_facts_of_design(real_data_home):
    everyone = load_grand_central(real_data_home, min_length=1, fill_gaps="none")
    kept = load_grand_central(real_data_home, fill_gaps="none")
    assert len(everyone) == 12684
    assert len(kept) == 12273
    assert kept.lengths.mean() == pytest.approx(36.95, abs=0.005)
    assert everyone.n_steps == 6001
    assert everyone.first_step.min() == 0
    counts = everyone.count_per_step()
    assert counts.max() == 289
    assert counts[counts > 0].mean() == pytest.approx(79.5, abs=0.05)
    same = everyone.row_trajectory[1:] == everyone.row_trajectory[:-1]
    gaps = same & (np.diff(everyone.step) > 1)
    assert gaps.sum() == 6824
    assert len(np.unique(everyone.row_trajectory[1:][gaps])) == 1774
    assert kept.digest == "c15e262c365471d1c3d49b146eb82966669cdf838753ae52f3a7d42998b8f8d8"


def test_gap_filling_covers_every_step_and_flags_it(grand_central, real_data_home):
    t = grand_central
    same = t.row_trajectory[1:] == t.row_trajectory[:-1]
    assert (np.diff(t.step)[same] == 1).all()
    raw = load_grand_central(real_data_home, min_length=1, fill_gaps="none")
    assert (~t.interpolated).sum() == len(raw.step)
    np.testing.assert_array_equal(t.xy[~t.interpolated], raw.xy)


def test_linear_fill_interpolates_between_neighbours(write_annotations):
    home = write_annotations({"000001.txt": "0 0 0\n30 60 60\n", "000002.txt": GOOD})
    t = load(home)
    first = t[0]
    np.testing.assert_array_equal(first.step, [0, 1, 2, 3])
    np.testing.assert_allclose(first.xy, [[0, 0], [10, 20], [20, 40], [30, 60]])
    np.testing.assert_array_equal(first.interpolated, [False, True, True, False])
    raw = load_grand_central(home, min_length=1, fill_gaps="none", cache=False)
    np.testing.assert_array_equal(raw[0].step, [0, 3])


def test_at_step_finds_who_is_where(write_annotations):
    home = write_annotations({"000001.txt": GOOD, "000007.txt": "5 5 40\n6 6 60\n"})
    t = load(home)
    snap = t.at_step(2)
    assert sorted(snap.ped_id.tolist()) == [1, 7]
    assert {tuple(p) for p in snap.xy.tolist()} == {(160.0, 210.0), (5.0, 5.0)}
    assert t.at_step(3).ped_id.tolist() == [7]
    assert len(t.at_step(99).ped_id) == 0
    np.testing.assert_array_equal(t.count_per_step(), [1, 1, 2, 1])


def test_min_length_filters_on_annotated_points(write_annotations):
    home = write_annotations({"000001.txt": GOOD, "000002.txt": "1 1 0\n2 2 100\n"})
    assert len(load_grand_central(home, min_length=3, cache=False)) == 1
    assert load_grand_central(home, min_length=3, cache=False).ped_id.tolist() == [1]
    with pytest.raises(ValueError, match="min_length"):
        load_grand_central(home, min_length=0)


def test_cache_is_keyed_by_digest(write_annotations, tmp_path, monkeypatch):
    monkeypatch.setenv("CROWDNAV_CACHE", str(tmp_path / "cache"))
    home = write_annotations({"000001.txt": GOOD})
    first = load_grand_central(home, min_length=1)
    assert len(list((tmp_path / "cache").glob("grand-central-*.npz"))) == 1
    (home / "grand-central" / "Annotation" / "000001.txt").write_text("1 2 0\n3 4 20\n")
    second = load_grand_central(home, min_length=1)
    assert first.digest != second.digest
    np.testing.assert_array_equal(second.xy, [[1, 2], [3, 4]])
    assert len(list((tmp_path / "cache").glob("grand-central-*.npz"))) == 2


def test_annotation_digest_definition(write_annotations):
    import hashlib

    home = write_annotations({"000002.txt": "b", "000001.txt": "a"})
    expected = hashlib.sha256(b"000001.txta000002.txtb").hexdigest()
    assert data.annotation_digest(home / "grand-central" / "Annotation") == expected


@pytest.mark.parametrize(
    "text, message",
    [
        ("100 200 0\n130 abc 20\n", r"000003.txt, line 2, column 5: 'abc' is not a number"),
        ("100 200 0\n130 200\n", r"000003.txt: 5 numbers, which is not a multiple of 3"),
        ("100 200 0\n1921 200 20\n", r"000003.txt, line 2, column 1: x = 1921 is outside"),
        ("100 -3 0\n", r"000003.txt, line 1, column 5: y = -3 is outside"),
        ("100 200 0\n130 200 30\n", r"line 2, column 9: frame 30 is not a non-negative multiple"),
        ("100 200 40\n130 200 20\n", r"line 2, column 9: frame 20 does not increase"),
        ("100 200 0\n130 200 0\n", r"line 2, column 9: frame 0 does not increase"),
        ("  \n", r"000003.txt: the file is empty"),
        ("", r"000003.txt: the file is empty"),
    ],
)
def test_bad_input_names_file_and_position(write_annotations, text, message):
    home = write_annotations({"000001.txt": GOOD, "000003.txt": text})
    with pytest.raises(DataError, match=message) as err:
        load(home)
    assert err.value.path.name == "000003.txt"


def test_file_name_must_be_a_number(write_annotations):
    home = write_annotations({"abc.txt": GOOD})
    with pytest.raises(DataError, match="abc.txt.*not a number"):
        load(home)


def test_missing_folder_says_how_to_fetch(tmp_path):
    with pytest.raises(DataError, match="crowdnav fetch grand-central.*CROWDNAV_DATA"):
        load_grand_central(tmp_path / "nowhere")


def test_data_home_resolution(monkeypatch, tmp_path):
    monkeypatch.setenv("CROWDNAV_DATA", str(tmp_path / "env"))
    assert data.get_data_home() == tmp_path / "env"
    assert data.get_data_home(tmp_path / "arg") == tmp_path / "arg"
    monkeypatch.delenv("CROWDNAV_DATA")
    assert data.get_data_home().name == "data"


def test_subset_and_frame(write_annotations):
    home = write_annotations({"000001.txt": GOOD, "000002.txt": "1 1 0\n2 2 20\n"})
    t = load(home)
    s = t.subset([1])
    assert s.ped_id.tolist() == [2] and s[0].xy.tolist() == [[1, 1], [2, 2]]
    assert t.select([1]).ped_id.tolist() == [1]
    frame = t.to_frame()
    assert list(frame.columns) == ["ped_id", "step", "x", "y", "interpolated"]
    assert len(frame) == 5


def test_the_checkout_is_found_from_inside_the_data_package(tmp_path, monkeypatch):
    """data/, figures/ and notebooks/ default to the checkout's, wherever the command runs."""
    monkeypatch.chdir(tmp_path)
    root = data.checkout_root()
    assert (root / "pyproject.toml").is_file() and (root / "crowdnav" / "data").is_dir()
