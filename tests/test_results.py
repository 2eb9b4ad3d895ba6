"""Notebook 05's machinery: precomputed forecasts, the noisy oracle, bootstrap
intervals, the results table, and the Dask backend."""

import numpy as np
import pandas as pd
import pytest

from crowdnav import experiment, paper, parallel, results
from crowdnav.evaluate import bootstrap, evaluate, summarise
from crowdnav.policies import DStarLitePolicy
from crowdnav.predictors import Baseline, ConstantVelocity, NoisyOracle, Perfect, precompute
from crowdnav.predictors.precomputed import steps_for


@pytest.fixture(scope="module")
def setting(real_data_home):
    scene = experiment.load_scene(real_data_home)
    episodes = experiment.held_out_episodes(scene, 16, seed=5, data_home=real_data_home)
    perfect = Perfect().fit(scene.trajectories)
    return scene, episodes, perfect


# ------------------------------------------------------------------ precomputed forecasts

@pytest.mark.parametrize("make", [ConstantVelocity, Baseline, "perfect"])
def test_precomputed_forecasts_are_the_predictors_own(setting, make):
    scene, episodes, perfect = setting
    predictor = perfect if make == "perfect" else make()
    table = precompute(predictor, scene, range(4100, 4130))
    for t in (4100, 4117, 4129):
        ids, past = scene.history(t)
        np.testing.assert_array_equal(table.occupancy(past, ped_id=ids, step=t),
                                      predictor.occupancy(past, ped_id=ids, step=t))
    assert table.name == predictor.name


def test_precomputed_forecasts_give_the_same_records(setting):
    scene, episodes, _ = setting
    predictor = ConstantVelocity()
    table = precompute(predictor, scene, steps_for(episodes, scene, step_cap=200))
    direct = evaluate(DStarLitePolicy(predictor), scene, episodes)
    looked_up = evaluate(DStarLitePolicy(table), scene, episodes, n_jobs=2)
    pd.testing.assert_frame_equal(direct, looked_up)


def test_a_step_outside_the_table_is_refused_by_name(setting):
    scene, _, _ = setting
    table = precompute(ConstantVelocity(), scene, range(10, 12))
    with pytest.raises(KeyError, match="step 12 was not precomputed for ConstantVelocity"):
        table.occupancy(step=12)


# ------------------------------------------------------------------ the noisy oracle

def test_noisy_oracle_keeps_a_share_p_of_the_occupied_cells(setting):
    scene, _, perfect = setting
    ids, past = scene.history(4200)
    truth = perfect.occupancy(past, ped_id=ids, step=4200)
    oracle = NoisyOracle(perfect, 0.6)
    oracle.reset(np.random.default_rng(1))
    kept = np.mean([(oracle.occupancy(past, ids, 4200) & truth).sum() / truth.sum()
                    for _ in range(50)])
    assert abs(kept - 0.6) < 0.02
    assert not (oracle.occupancy(past, ids, 4200) & ~truth).any()  # never invents a cell
    np.testing.assert_array_equal(NoisyOracle(perfect, 1.0).occupancy(past, ids, 4200), truth)
    assert not NoisyOracle(perfect, 0.0).occupancy(past, ids, 4200).any()


def test_noisy_oracle_records_depend_on_the_seed_only(setting):
    scene, episodes, perfect = setting
    table = precompute(perfect, scene, steps_for(episodes, scene, step_cap=200))
    policy = DStarLitePolicy(NoisyOracle(table, 0.4))
    one = evaluate(policy, scene, episodes, n_jobs=1, seed=7)
    two = evaluate(policy, scene, episodes, n_jobs=2, seed=7)
    pd.testing.assert_frame_equal(one, two)
    other = evaluate(policy, scene, episodes, n_jobs=1, seed=8)
    assert not one.equals(other)
    # Forgetting people costs collisions that perfect prediction never has.
    assert summarise(one)["MRP"] + summarise(one)["SP"] > 0


def test_noisy_oracle_validates_p(setting):
    with pytest.raises(ValueError, match="probability"):
        NoisyOracle(setting[2], 1.5)


def test_occupancy_agreement_measures_the_oracles_p(setting):
    scene, _, perfect = setting
    steps = range(4100, 4160)
    truth = precompute(perfect, scene, steps)
    oracle = NoisyOracle(truth, 0.73)
    agreement = results.occupancy_agreement(oracle, truth, steps)
    assert abs(agreement["hit rate"] - 0.73) < 0.02
    assert agreement["false alarms"] == 0
    baseline = results.occupancy_agreement(precompute(Baseline(), scene, steps), truth, steps)
    assert baseline["marked per step"] > 3 * baseline["occupied per step"]


# ------------------------------------------------------------------ bootstrap and the table

def _records(reached, steps, optimal, mrp):
    n = len(reached)
    return pd.DataFrame({"episode": range(n), "start_step": 0, "steps": steps,
                         "optimal_steps": optimal, "reached": reached,
                         "timeout": ~np.array(reached), "end_of_recording": False, "SR": 0,
                         "SP": 0, "MRP": mrp, "held": 0, "swaps": 0, "refused_moves": 0})


def test_bootstrap_intervals_hold_the_estimate_and_shrink_with_more_episodes():
    rng = np.random.default_rng(0)

    def records(n):
        optimal = rng.integers(10, 40, n)
        return _records(np.ones(n, bool), optimal + rng.integers(0, 6, n), optimal,
                        rng.poisson(0.5, n))

    small, large = records(50), records(2000)
    for rec in (small, large):
        ci, s = bootstrap(rec, n_resamples=500), summarise(rec)
        for stat in ("delay (%)", "MRP", "mean delay per episode (%)"):
            assert ci.loc[stat, "low"] <= s[stat] <= ci.loc[stat, "high"]
    width = {k: bootstrap(r, 500).loc["delay (%)"].diff().iloc[-1]
             for k, r in [("small", small), ("large", large)]}
    assert width["large"] < width["small"] / 3
    pd.testing.assert_frame_equal(bootstrap(small, 300, seed=4), bootstrap(small, 300, seed=4))


def test_resampling_all_episodes_once_gives_the_summary():
    # bootstrap() recomputes summarise()'s statistics by weights; the two must not drift.
    from crowdnav.evaluate import BOOTSTRAPPED
    from crowdnav.stats import resampled

    rec = _records(np.array([True, True, False, True]), [12, 11, 200, 9], [10, 10, 30, 9],
                   [1, 0, 2, 5])
    once = resampled(rec, np.ones((1, len(rec))), BOOTSTRAPPED)
    expected = summarise(rec)
    for stat, values in once.items():
        assert values[0] == pytest.approx(expected[stat]), stat


def test_bootstrap_of_a_constant_is_a_point():
    rec = _records(np.ones(20, bool), np.full(20, 12), np.full(20, 10), np.full(20, 2))
    ci = bootstrap(rec, 200)
    assert ci.loc["delay (%)", "low"] == ci.loc["delay (%)", "high"] == pytest.approx(20.0)
    assert ci.loc["MRP", "low"] == ci.loc["MRP", "high"] == 40


def test_table_puts_the_papers_numbers_beside_ours():
    rec = _records(np.array([True, True, False]), [12, 11, 200], [10, 10, 30], [1, 0, 2])
    table = results.table({"mine": rec, "other": rec}, {"mine": "Baseline"}, n_resamples=100)
    assert table.loc["mine", "delay (%) (paper)"] == paper.TABLE_I["Baseline"]["delay (%)"]
    assert np.isnan(table.loc["other", "MRP (paper)"])
    assert table.loc["mine", "delay (%)"] == pytest.approx(15.0)
    assert table.loc["mine", "MRP"] == 3
    assert table.loc["mine", "success rate"] == pytest.approx(2 / 3)
    shown = results.formatted(table)
    assert shown.loc["mine", "MRP (paper)"] == "143"
    assert shown.loc["mine", "delay (%)"].startswith("15 [")
    with pytest.raises(ValueError, match="TABLE_I"):
        results.table({"mine": rec}, {"mine": "no such row"})


# ------------------------------------------------------------------ Dask

def test_dask_backend_gives_the_records_of_the_local_run(setting, monkeypatch):
    monkeypatch.setattr("crowdnav.parallel.IN_PROCESS_BELOW", 0)  # a local pool, however few
    distributed = pytest.importorskip("distributed")
    scene, episodes, perfect = setting
    table = precompute(perfect, scene, steps_for(episodes, scene, step_cap=200))
    policy = DStarLitePolicy(NoisyOracle(table, 0.8))
    local = evaluate(policy, scene, episodes, n_jobs=2, seed=2)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        with parallel.use("dask", cluster.scheduler_address):
            on_dask = evaluate(policy, scene, episodes, n_jobs=-1, seed=2)
    pd.testing.assert_frame_equal(local, on_dask)


def test_backend_arguments_are_checked():
    with pytest.raises(ValueError, match="scheduler address"):
        parallel.use("dask")
    with pytest.raises(ValueError, match="one of"):
        parallel.use("spark")
    with pytest.raises(ValueError, match="only meaningful"):
        parallel.use("loky", "tcp://somewhere:8786")


def test_an_unreachable_scheduler_is_named():
    pytest.importorskip("distributed")
    with pytest.raises(ConnectionError, match="tcp://127.0.0.1:9"):
        parallel.use("dask", "tcp://127.0.0.1:9")
