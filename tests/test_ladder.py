"""The ladder (crowdnav.ladder): rung 0 is the authors' replay, each rung is
one change, and its statistics are the bootstrap of the records."""

import numpy as np
import pandas as pd
import pytest

from crowdnav import authors, ladder


def test_rungs_are_numbered_in_order_and_named():
    numbers = [r.number for r in ladder.RUNGS]
    assert numbers == list(range(len(ladder.RUNGS)))
    assert len({r.name for r in ladder.RUNGS}) == len(ladder.RUNGS)
    assert list(ladder.table().columns) == ["rung", "name", "change"]


def _records(steps, optimal, collisions):
    n = len(steps)
    return pd.DataFrame({"steps": steps, "optimal_steps": optimal, "collisions": collisions,
                         "reached": np.ones(n, bool), "timeout": np.zeros(n, bool)})


def test_interval_is_the_ratio_of_sums_with_a_bracketing_interval():
    recs = _records([11, 22, 30, 12], [10, 20, 30, 10], [0, 2, 1, 0])
    out = ladder.interval(recs, n_resamples=500, seed=1)
    assert out["delay (%)"] == pytest.approx((75 / 70 - 1) * 100)
    assert out["collisions"] == 3
    assert out["delay (%) low"] <= out["delay (%)"] <= out["delay (%) high"]
    assert out["collisions low"] <= 3 <= out["collisions high"]
    assert out["delay (%) low"] < out["delay (%) high"]


def test_describe_marks_a_change_outside_the_previous_interval():
    rows = []
    for rung, (delay, hits) in enumerate([(1.0, 10), (1.05, 60)]):
        for robot in ladder.ROBOTS:
            rows.append({"rung": rung, "name": ladder.RUNGS[rung].name, "robot": robot,
                         "delay (%)": delay, "delay (%) low": delay - 0.5,
                         "delay (%) high": delay + 0.5, "collisions": hits,
                         "collisions low": hits - 5, "collisions high": hits + 5})
    text = ladder.describe(pd.DataFrame(rows))
    assert "paper 1.44%" in text and "Rung 1, optimal on their grid" in text
    assert "**collisions 10 → 60**" in text and "**delay" not in text


@pytest.fixture(scope="module")
def home(real_data_home):
    return real_data_home


def test_rung_zero_is_the_authors_replay_and_rung_one_changes_only_the_optimum(home):
    episodes = range(15)
    loop = ladder.loop_records(rungs=(0, 1), robots=("Perfect", "Baseline"), data_home=home,
                               episodes=episodes)
    published = authors.published(home).iloc[:15]
    for robot, row in (("Perfect", "cuddly"), ("Baseline", "dummy")):
        np.testing.assert_array_equal(loop[(0, robot)]["steps"], published[row, "steps"])
        np.testing.assert_array_equal(loop[(0, robot)]["collisions"],
                                      published[row, "collisions"])
        zero, one = loop[(0, robot)], loop[(1, robot)]
        pd.testing.assert_series_equal(zero["steps"], one["steps"])
        assert (one["optimal_steps"] >= zero["optimal_steps"]).all()


def test_loop_rungs_run_and_keep_their_endpoints(home):
    gen = authors.episodes(home)
    for rung in (2, 5, 6):
        recs = ladder.run_loop("oracle 0.732", rung, home, episodes=range(6))
        assert len(recs) == 6 and not recs["timeout"].any()
        assert (recs["steps"] >= gen["optimal_steps"][:6].to_numpy()).all()
    with pytest.raises(ValueError, match="authors' loop"):
        ladder.run_loop("Perfect", 7, home)
