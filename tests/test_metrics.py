import numpy as np
import pytest

from crowdnav import metrics


def windows(true, pred):
    return np.array(true, float)[None], np.array(pred, float)[None]


def test_nmse_is_the_paper_formula():
    true, pred = windows([(0, 0), (0, 0)], [(192, 0), (0, 108)])
    assert metrics.nmse(true, pred) == pytest.approx(0.1)
    true, pred = windows([(0, 0)], [(192 * 3, 108 * 4)])
    assert metrics.nmse(true, pred) == pytest.approx(0.5)  # sqrt(0.3^2 + 0.4^2)


def test_skill_score_against_constant_position():
    true = np.array([[(10, 0), (20, 0)]], float)
    current = np.array([(0, 0)], float)
    assert metrics.skill_score(true, true, current) == 1
    assert metrics.skill_score(true, np.zeros_like(true), current) == 0
    # errors 5 and 10 against 10 and 20: 1 - (25 + 100) / (100 + 400)
    assert metrics.skill_score(true, np.array([[(5, 0), (10, 0)]], float), current) == 0.75
    with pytest.raises(ValueError, match="undefined"):
        metrics.skill_score(np.zeros((1, 2, 2)), np.zeros((1, 2, 2)), np.zeros((1, 2)))


def test_ade_fde_in_px_and_cells():
    true, pred = windows([(0, 0), (0, 0)], [(30, 40), (60, 80)])
    assert metrics.ade(true, pred) == 75 and metrics.fde(true, pred) == 100
    assert metrics.ade(true, pred, "cells") == 2.5
    np.testing.assert_array_equal(metrics.error_by_horizon(true, pred), [50, 100])
    with pytest.raises(ValueError, match="units"):
        metrics.ade(true, pred, "feet")
    with pytest.raises(ValueError, match="homography"):
        metrics.ade(true, pred, "m")


def test_metres_use_y_x_order_and_the_opentraj_scale():
    h = np.diag([2.0, 3.0, 1.0])  # world = (2 y, 3 x) before the 0.8 scale
    np.testing.assert_allclose(metrics.px_to_world([[10.0, 1.0]], h), [[0.8 * 2, 0.8 * 30]])
    true, pred = windows([(0, 0)], [(10, 0)])
    assert metrics.ade(true, pred, "m", h) == pytest.approx(24.0)


def test_next_cell_hit_rate():
    true = np.array([[(15, 15)], [(15, 15)]], float)
    pred = np.array([[(29, 1)], [(31, 15)]], float)
    assert metrics.next_cell_hit_rate(true, pred) == 0.5


def test_shapes_are_checked():
    with pytest.raises(ValueError, match="both be"):
        metrics.nmse(np.zeros((1, 5, 2)), np.zeros((1, 4, 2)))


def test_nmse_per_window_averages_to_the_papers_nmse():
    rng = np.random.default_rng(3)
    true, pred = rng.normal(500, 100, (40, 5, 2)), rng.normal(500, 100, (40, 5, 2))
    per_window = metrics.nmse_per_window(true, pred)
    assert per_window.shape == (40,)
    assert per_window.mean() == pytest.approx(metrics.nmse(true, pred))
    assert metrics.nmse_per_window(true, true).max() == 0
