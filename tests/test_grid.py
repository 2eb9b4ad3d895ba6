import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from crowdnav import grid

cells = st.tuples(st.integers(0, grid.N_ROWS - 1), st.integers(0, grid.N_COLS - 1))


def test_px_to_cell_and_back():
    xy = np.array([[0, 0], [29.9, 30], [1919, 1079], [1920, 1080], [45, 75]])
    np.testing.assert_array_equal(
        grid.px_to_cell(xy), [[0, 0], [1, 0], [35, 63], [35, 63], [2, 1]]
    )
    np.testing.assert_array_equal(grid.cell_center_px([[2, 1]]), [[45, 75]])
    assert grid.SHAPE == (36, 64)


def test_moves_are_the_nine_king_moves():
    assert len(grid.MOVES) == 9 and tuple(grid.MOVES[0]) == (0, 0)
    assert len({tuple(m) for m in grid.MOVES}) == 9
    assert (np.abs(grid.MOVES) <= 1).all()


def test_chebyshev():
    assert grid.chebyshev((0, 0), (3, -5)) == 5
    np.testing.assert_array_equal(grid.chebyshev([[0, 0], [1, 1]], [2, 1]), [2, 1])


def test_neighbours_respect_bounds_and_mask():
    assert len(grid.neighbours((0, 0))) == 3
    assert len(grid.neighbours((5, 5))) == 8
    mask = np.ones(grid.SHAPE, bool)
    mask[4, 4] = False
    assert (4, 4) not in {tuple(c) for c in grid.neighbours((5, 5), mask)}


def test_a_two_cell_jump_marks_the_cell_between():
    np.testing.assert_array_equal(grid.rasterise_segment((0, 0), (0, 2)), [[0, 0], [0, 1], [0, 2]])
    np.testing.assert_array_equal(grid.rasterise_segment((3, 3), (3, 3)), [[3, 3]])


@given(cells, cells)
def test_rasterised_segment_is_an_8_connected_chain(a, b):
    path = grid.rasterise_segment(a, b)
    assert len(path) == grid.chebyshev(a, b) + 1
    assert tuple(path[0]) == a and tuple(path[-1]) == b
    if len(path) > 1:
        assert (grid.chebyshev(path[1:], path[:-1]) == 1).all()


def test_rasterise_segments_batches_match_singles():
    starts = np.array([[0, 0], [5, 5], [10, 2]])
    ends = np.array([[2, 3], [5, 5], [7, 9]])
    seg, cells_ = grid.rasterise_segments(starts, ends)
    for i in range(3):
        np.testing.assert_array_equal(cells_[seg == i], grid.rasterise_segment(starts[i], ends[i]))


class FakeTrajectories:
    """Just what visit_counts needs: cells, owners, offsets, lengths."""

    def __init__(self, paths):
        self.cells = np.concatenate([np.array(p) for p in paths])
        self.lengths = np.array([len(p) for p in paths])
        self.offsets = np.concatenate([[0], np.cumsum(self.lengths)])
        self.row_trajectory = np.repeat(np.arange(len(paths)), self.lengths)


def test_visit_counts_count_distinct_pedestrians_along_paths():
    walker = [(0, 0), (0, 2)]  # jumps over (0, 1)
    stander = [(5, 5)] * 50
    lone = [(9, 9)]
    counts = grid.visit_counts(FakeTrajectories([walker, walker, stander, lone]))
    assert counts[0, 1] == 2 and counts[0, 0] == 2
    assert counts[5, 5] == 1
    assert counts[9, 9] == 1
    assert counts.sum() == 3 + 3 + 1 + 1
    samples = grid.visit_counts(FakeTrajectories([stander]), distinct=False)
    assert samples[5, 5] == 49  # one per step-to-step move spent in the cell


def test_walkable_mask_threshold_and_largest_component():
    main = [(r, c) for r in range(3) for c in range(3)]
    island = [(20, 40)]
    paths = [main] * 5 + [island] * 5 + [[(30, 60)]] * 4
    mask = grid.walkable_mask(FakeTrajectories(paths), min_visitors=5)
    assert mask[1, 1] and not mask[20, 40] and not mask[30, 60]
    keep_all = grid.walkable_mask(FakeTrajectories(paths), min_visitors=5, largest_component=False)
    assert keep_all[20, 40] and not keep_all[30, 60]
    with pytest.raises(ValueError):
        grid.walkable_mask(FakeTrajectories(paths), min_visitors=0)


def test_walkable_sweep_counts_once_and_agrees_with_each_mask(grand_central, monkeypatch):
    from crowdnav import stats

    thresholds = (1, 5, 50)
    masks = {k: grid.walkable_mask(grand_central, k) for k in thresholds}
    calls = []
    counted = grid.visit_counts
    monkeypatch.setattr(grid, "visit_counts", lambda t: calls.append(1) or counted(t))
    sweep = stats.walkable_sweep(grand_central, thresholds).set_index("min_visitors")
    assert len(calls) == 1
    for k, mask in masks.items():
        assert sweep.loc[k, "walkable cells"] == mask.sum()


def test_real_walkable_mask_is_connected_and_holds_most_positions(grand_central):
    from scipy import ndimage

    mask = grid.walkable_mask(grand_central)
    assert ndimage.label(mask, structure=np.ones((3, 3)))[1] == 1
    cells_ = grand_central.cells
    assert mask[cells_[:, 0], cells_[:, 1]].mean() > 0.98
    assert 1500 < mask.sum() < 2000
