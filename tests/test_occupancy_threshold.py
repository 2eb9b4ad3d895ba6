"""SocialGRU's threshold chosen by D* Lite on validation episodes
(crowdnav.training.occupancy_threshold)."""

import json

import numpy as np
import pandas as pd
import pytest

from crowdnav import grid
from crowdnav.predictors import precompute
from crowdnav.predictors.social_gru import SocialGRU
from crowdnav.sim import Scene
from crowdnav.training import occupancy_threshold as threshold
from crowdnav.training.occupancy_threshold import (
    ThresholdRule,
    check_tau,
    choose,
    chosen_tau,
    save_choices,
    thresholded_tables,
)
from tests.test_social_gru import recording  # noqa: F401 - the fixture


def sweep(delays, mrp, reference_delay=8.0, taus=(0.3, 0.4, 0.5, 0.6)):
    rows = [{"predictor": "RandomForest", "tau": np.nan, "MRP": 100.0,
             "delay (%)": reference_delay},
            {"predictor": "ConstantVelocity", "tau": np.nan, "MRP": 1.0, "delay (%)": 0.0}]
    rows += [{"predictor": "SocialGRU", "tau": t, "MRP": m, "delay (%)": d}
             for t, d, m in zip(taus, delays, mrp)]
    return pd.DataFrame(rows)


def test_fewest_mrp_within_the_forests_delay():
    # tau 0.3 has the fewest MRP but more delay than the forest: not allowed.
    choice = choose(sweep(delays=[12.0, 8.0, 6.0, 4.0], mrp=[50, 70, 90, 120]))
    assert choice.tau == 0.4 and choice.met
    assert choice.table.loc[choice.table["chosen"], "tau"].tolist() == [0.4]
    # Equal MRP: the larger tau (fewer cells marked); constant velocity is no reference.
    assert choose(sweep(delays=[9.0, 7.0, 6.0, 5.0], mrp=[50, 70, 70, 90])).tau == 0.5
    # Another budget statistic and reference are data too.
    assert choose(sweep(delays=[12.0, 8.0, 6.0, 4.0], mrp=[50, 70, 90, 120]),
                  ThresholdRule(reference="ConstantVelocity", objective="delay (%)",
                                budget="MRP")).tau == 0.3


def test_when_no_tau_keeps_the_budget_the_least_delay_is_taken_and_said():
    choice = choose(sweep(delays=[12.0, 11.0, 10.0, 9.0], mrp=[50, 70, 90, 120]))
    assert choice.tau == 0.6 and not choice.met


@pytest.mark.parametrize("bad", [0, -0.1, 1.5, float("nan"), float("inf"), "high", None, True])
def test_bad_tau_refused_in_one_line(bad):
    with pytest.raises(ValueError, match="tau must be a number in \\(0, 1\\]") as err:
        ThresholdRule(taus=(0.4, bad))
    assert "\n" not in str(err.value)
    with pytest.raises(ValueError, match="tau"):
        check_tau(bad)
    with pytest.raises(ValueError, match="distinct"):
        ThresholdRule(taus=(0.4, 0.4))


def test_the_tables_of_one_pass_are_the_models_own_at_each_tau(recording):  # noqa: F811
    model = SocialGRU(hidden=8, pool_embed=4, epochs=1, batch_size=16).fit(recording)
    scene = Scene(recording, walkable=np.ones(grid.SHAPE, bool))
    steps = range(5, 30)
    tables = thresholded_tables(model, scene, steps, (0.2, 0.6))
    for tau, table in tables.items():
        alone = SocialGRU(**model.model_params(), tau=tau)
        alone.network, alone._fitted = model.network, True
        own = precompute(alone.observe(recording), scene, steps)
        np.testing.assert_array_equal(table.packed, own.packed)
    assert tables[0.2].packed.sum() >= tables[0.6].packed.sum()


def test_the_record_is_refused_for_other_weights(tmp_path):
    (tmp_path / "tuning").mkdir()
    (tmp_path / "MANIFEST").write_text(json.dumps({"format": 2, "models": {
        "social_gru_time_split_seed0": {"sha256": "a" * 64, "file": "x.pt"}}}))
    choice = choose(sweep(delays=[12.0, 8.0, 6.0, 4.0], mrp=[50, 70, 90, 120]))
    save_choices({0: choice}, ThresholdRule(), {0: "a" * 64}, tmp_path / "tuning")
    assert chosen_tau(0, tmp_path) == 0.4
    table, meta = threshold.load_choices(tmp_path / "tuning")
    assert meta["seeds"]["0"]["met"] and table["seed"].eq(0).all()
    save_choices({0: choice}, ThresholdRule(), {0: "b" * 64}, tmp_path / "tuning")
    with pytest.raises(ValueError, match="no tau chosen for the pinned"):
        chosen_tau(0, tmp_path)
    (tmp_path / "tuning" / "social_gru_tau.json").write_text("{not json")
    with pytest.raises(ValueError, match="missing or unreadable"):
        chosen_tau(0, tmp_path)


def _pairs(mrp_differs, delay_difference):
    rows = []
    for other in ("RandomForest", "ConstantVelocity"):
        rows += [{"a": f"D* Lite + {other}", "b": "D* Lite + SocialGRU", "statistic": "MRP",
                  "value a": 586.0, "value b": 530.0, "difference": -56.0,
                  "low": -100.0 if mrp_differs else -90.0, "high": -6.0 if mrp_differs else 8.0,
                  "differs": mrp_differs},
                 {"a": f"D* Lite + {other}", "b": "D* Lite + SocialGRU",
                  "statistic": "delay (%)", "value a": 8.5, "value b": 8.5 + delay_difference,
                  "difference": delay_difference, "low": delay_difference - 1,
                  "high": delay_difference + 1, "differs": abs(delay_difference) > 1}]
    return pd.DataFrame(rows)


def test_what_better_prediction_bought_is_said_as_far_as_the_paired_test_goes():
    quality = pd.DataFrame({"hit rate": [0.77], "false alarms": [0.21]},
                           index=["D* Lite + SocialGRU"])
    curve = pd.DataFrame({"tau": [0.3, 0.4, 0.5], "hit rate": [0.87, 0.82, 0.75],
                          "false alarms": [0.32, 0.25, 0.19]})
    lines = threshold.bought(_pairs(True, 0.0), quality, curve, 0.45)
    assert "does not reach crowdnav's own target (the paper sets none" in lines[0]
    assert "No tau of its held-out sweep reaches it" in lines[1] and "0.250 or more" in lines[1]
    assert "fewer MRP collisions than both, by the paired test" in lines[-1]
    # A delay interval across zero: the delays cannot be told apart, never "no more delay";
    # and no "better forecast" (its hit rate is not shown to be higher).
    assert "delay that cannot be told apart" in lines[-1]
    assert "no more delay" not in lines[-1] and "better forecast" not in lines[-1]
    # Not told apart: no claim of fewer collisions.
    lines = threshold.bought(_pairs(False, 0.0), quality, curve, 0.45)
    assert "cannot be told apart by MRP" in lines[2] and "did not have" in lines[-1]
    # Fewer collisions, but more delay by more than the interval.
    assert "did not have" in threshold.bought(_pairs(True, 3.0), quality, curve, 0.45)[-1]
    # A smoke run's dozen episodes: no closing verdict.
    few = threshold.bought(_pairs(True, 0.0).assign(episodes=12), quality, curve, 0.45)[-1]
    assert "too few episodes to tell" in few and "fewer MRP" not in few
    reached = curve.assign(**{"false alarms": [0.32, 0.14, 0.1]})
    assert "reached at tau = 0.4" in threshold.bought(_pairs(True, 0.0), quality, reached,
                                                        0.45)[1]


def test_the_sweep_is_cached_and_a_corrupt_cache_is_computed_again(tmp_path, monkeypatch,
                                                                  recording):  # noqa: F811
    monkeypatch.setenv("CROWDNAV_CACHE", str(tmp_path))
    runs = []
    monkeypatch.setattr(threshold, "dense_validation", lambda scene, settings, home: (
        scene, None, {}))
    monkeypatch.setattr(threshold, "steps_for", lambda episodes, scene, cap: range(0, 3))
    monkeypatch.setattr(threshold, "precompute", lambda predictor, scene, steps: predictor)
    monkeypatch.setattr(threshold, "thresholded_tables",
                        lambda model, scene, steps, taus: {t: t for t in taus})

    def row(name, tau, table, truth, steps, scene, episodes, horizon):
        runs.append(name)
        delay = 8.0 if name == "RandomForest" else 10 * (1 - tau) if tau == tau else 0.0
        return {"predictor": name, "tau": tau, "MRP": 100 * tau if tau == tau else 90.0,
                "delay (%)": delay}

    monkeypatch.setattr(threshold, "_row", row)

    class Model:
        def observe(self, trajectories):
            return self

    class Scene:
        trajectories = recording

    rule = ThresholdRule(taus=(0.3, 0.5))
    refs = {"RandomForest": "forest", "ConstantVelocity": "cv"}
    first = threshold.validation_sweep(Model(), "c" * 64, refs, rule, Scene())
    assert first.tau == 0.3 and len(runs) == 4  # delays 7 and 5 are both within 8
    again = threshold.validation_sweep(Model(), "c" * 64, refs, rule, Scene())
    assert again.tau == 0.3 and len(runs) == 4  # read from the cache
    threshold._cache_path("c" * 64).write_text("{truncated")
    threshold.validation_sweep(Model(), "c" * 64, refs, rule, Scene())
    assert len(runs) == 8  # rebuilt
    threshold.validation_sweep(Model(), "c" * 64, refs, ThresholdRule(taus=(0.5,)), Scene())
    assert len(runs) == 11  # another rule: another key


def test_each_seed_compared_in_one_line():
    pairs = pd.concat([_pairs(True, 0.0).assign(seed=0), _pairs(False, 3.0).assign(seed=1)])
    first, second = threshold.seeds_compared(pairs)
    assert first.startswith("Seed 0: SocialGRU has fewer MRP than RandomForest")
    assert "cannot be told apart by MRP" in second and "has more delay" in second
