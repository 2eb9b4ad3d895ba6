"""The comparison of two robots: crowdnav.stats.compare (paired and unpaired bootstrap
of a difference), on records made to have known differences."""

import numpy as np
import pandas as pd
import pytest

from crowdnav import stats


def records(rng, n=400, mrp=None, sp=None, steps=None, optimal=None, reached=None):
    """Simulator-shaped records; what is not given is drawn from ``rng``."""
    optimal = rng.integers(5, 40, n) if optimal is None else optimal
    return pd.DataFrame({
        "episode": np.arange(n), "start_step": np.arange(n) * 3,
        "steps": optimal + rng.integers(0, 5, n) if steps is None else steps,
        "optimal_steps": optimal,
        "reached": np.ones(n, bool) if reached is None else reached,
        "SR": rng.poisson(0.1, n), "SP": rng.poisson(0.2, n) if sp is None else sp,
        "MRP": rng.poisson(0.5, n) if mrp is None else mrp, "held": np.zeros(n, int),
        "swaps": np.zeros(n, int),
    })


def correlated_pair(seed=1, n=400, shift=0.0):
    """Two robots on the same episodes: a hard episode is hard for both (a shared
    per-episode rate), ``b`` makes ``shift`` more MRP per episode on average."""
    rng = np.random.default_rng(seed)
    hardness = rng.gamma(0.5, 4.0, n)
    optimal = rng.integers(5, 40, n)
    a = records(rng, n, mrp=rng.poisson(hardness), optimal=optimal)
    b = records(rng, n, mrp=rng.poisson(hardness + shift), optimal=optimal)
    return a, b


def test_a_known_difference_is_detected_and_covered():
    rng = np.random.default_rng(0)
    n = 500
    a = records(rng, n)
    b = a.assign(MRP=a["MRP"] + rng.binomial(1, 0.4, n))  # about 200 more MRP
    out = stats.compare(a, b, ("MRP", "caused"), n_resamples=1000)
    true = float(b["MRP"].sum() - a["MRP"].sum())
    assert out.loc["MRP", "difference"] == true
    assert out.loc["MRP", "low"] > 0 and out.loc["MRP", "differs"]
    assert out.loc["MRP", "low"] <= true <= out.loc["MRP", "high"]
    assert out.loc["caused", "difference"] == true  # SP is the same on both sides


def test_identical_robots_cannot_be_told_apart():
    a, _ = correlated_pair()
    out = stats.compare(a, a.copy(), ("MRP", "caused", "delay (%)", "success rate"))
    assert (out["low"] == 0).all() and (out["high"] == 0).all()
    assert not out["differs"].any()


def test_two_robots_alike_in_distribution_give_an_interval_around_zero():
    a, b = correlated_pair(seed=3, shift=0.0)
    out = stats.compare(a, b, ("MRP",))
    assert out.loc["MRP", "low"] < 0 < out.loc["MRP", "high"]
    assert not stats.differs(out, "MRP")


def test_paired_is_tighter_than_unpaired_on_correlated_episodes():
    a, b = correlated_pair(seed=5, shift=0.3)
    paired = stats.compare(a, b, ("MRP",))
    unpaired = stats.compare(a, b, ("MRP",), paired=False)
    width = {name: float(t.loc["MRP", "high"] - t.loc["MRP", "low"])
             for name, t in (("paired", paired), ("unpaired", unpaired))}
    assert width["paired"] < 0.6 * width["unpaired"]
    # The same shift: the paired test sees it, the unpaired one need not.
    assert paired.loc["MRP", "differs"]


def test_the_same_seed_gives_the_same_interval_bit_for_bit():
    a, b = correlated_pair(shift=0.1)
    first = stats.compare(a, b, ("MRP", "delay (%)"), seed=7)
    pd.testing.assert_frame_equal(first, stats.compare(a, b, ("MRP", "delay (%)"), seed=7))
    other = stats.compare(a, b, ("MRP", "delay (%)"), seed=8)
    assert not first[["low", "high"]].equals(other[["low", "high"]])


def test_paired_delay_counts_only_the_episodes_both_robots_reached():
    rng = np.random.default_rng(2)
    n = 200
    optimal = np.full(n, 10)
    a = records(rng, n, steps=np.full(n, 11), optimal=optimal)  # 10% delay
    steps_b = np.full(n, 12)  # 20% delay where it reaches
    reached_b = np.ones(n, bool)
    reached_b[:20] = False
    steps_b[:20] = 200  # the failures' steps must not count
    b = records(rng, n, steps=steps_b, optimal=optimal, reached=reached_b)
    a.loc[:19, "steps"] = 30  # a's own delay on the 20 that b failed: not counted either
    out = stats.compare(a, b, ("delay (%)", "success rate"))
    assert out.loc["delay (%)", "a"] == pytest.approx(10.0)
    assert out.loc["delay (%)", "b"] == pytest.approx(20.0)
    assert out.loc["delay (%)", "left out"] == 20
    assert out.loc["success rate", "difference"] == pytest.approx(-0.1)
    assert out.loc["success rate", "differs"]


def test_the_authors_count_is_compared_like_the_others():
    rng = np.random.default_rng(4)
    n = 300
    a = pd.DataFrame({"steps": np.full(n, 12), "optimal_steps": np.full(n, 10),
                      "reached": True, "collisions": rng.poisson(0.2, n)},
                     index=pd.Index(np.arange(n), name="episode"))
    b = a.assign(collisions=a["collisions"] + 1)
    out = stats.compare(a, b, ("their count",))
    assert out.loc["their count", "difference"] == n
    assert out.loc["their count", "low"] == out.loc["their count", "high"] == n


def test_a_paired_comparison_of_different_episodes_is_refused():
    a, b = correlated_pair()
    with pytest.raises(ValueError, match="same episodes"):
        stats.compare(a, b.iloc[::-1].reset_index(drop=True).assign(episode=b["episode"][::-1]
                                                                     .to_numpy()))
    with pytest.raises(ValueError, match="start_step"):
        stats.compare(a, b.assign(start_step=b["start_step"] + 1))
    with pytest.raises(ValueError, match="same episodes"):
        stats.compare(a, b.head(100))
    # Unpaired, different sets are what it is for.
    assert len(stats.compare(a, b.head(100), ("MRP",), paired=False)) == 1


def test_unknown_statistics_and_levels_are_refused():
    a, b = correlated_pair()
    with pytest.raises(ValueError, match="unknown statistics"):
        stats.compare(a, b, ("collisions per metre",))
    with pytest.raises(ValueError, match="level"):
        stats.compare(a, b, level=1.5)


def test_compare_samples_is_paired_over_the_shared_samples():
    rng = np.random.default_rng(0)
    shared = rng.gamma(2.0, 1.0, 400)  # what both predictors find hard
    a, b = shared + 0.1, shared + 0.1 - 0.05
    out = stats.compare_samples(a, b, n_resamples=500, seed=1)
    assert out["difference"] == pytest.approx(-0.05)
    # The shared part cancels: the interval is the width of the (constant) gap, not of the
    # samples' spread, and excludes zero.
    assert out["differs"] and out["high"] < 0
    noisy = stats.compare_samples(shared, shared + rng.normal(0, 0.5, 400), n_resamples=500,
                                  seed=1)
    assert noisy["low"] < 0 < noisy["high"] and not noisy["differs"]
    assert stats.compare_samples(a, b, n_resamples=500, seed=1) == out
    with pytest.raises(ValueError, match="same samples"):
        stats.compare_samples(a, b[:-1])


def test_unpaired_delay_counts_each_robots_failures_as_left_out():
    rng = np.random.default_rng(3)
    optimal = np.full(100, 10)
    reached_a = np.ones(100, bool)
    reached_a[:7] = False
    reached_b = np.ones(120, bool)
    reached_b[:5] = False
    a = records(rng, 100, steps=np.full(100, 11), optimal=optimal, reached=reached_a)
    b = records(rng, 120, steps=np.full(120, 12), optimal=np.full(120, 10), reached=reached_b)
    out = stats.compare(a, b, ("delay (%)", "MRP"), paired=False)
    assert out.loc["delay (%)", "left out"] == 12
    assert out.loc["MRP", "left out"] == 0
    assert out.loc["delay (%)", "episodes"] == 220


def test_neighbours_pairs_each_method_with_the_next_in_the_order_of_means():
    rng = np.random.default_rng(0)
    base = rng.normal(1.0, 0.1, 400)
    samples = {"c": base + 0.5, "a": base, "b": base + 0.0001 * rng.normal(size=400),
               "d": base + 0.5 + 0.02}
    pairs = stats.neighbours(samples, n_resamples=200)
    assert list(pairs) == [("a", "b"), ("b", "c"), ("c", "d")] or \
        list(pairs) == [("b", "a"), ("a", "c"), ("c", "d")]
    lower, higher = list(pairs)[0]
    assert not pairs[(lower, higher)]["differs"]  # a gap far inside the noise
    assert pairs[("c", "d")]["differs"] and pairs[("c", "d")]["difference"] > 0
