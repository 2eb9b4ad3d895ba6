"""The RL trainer's paired stopping rule on synthetic learning curves."""

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from crowdnav.training.stopping import (
    Evaluation,
    PairedStop,
    decide,
    episode_costs,
    further_improvement,
)

N_EPISODES = 1000
EVERY = 100_000
SHARED = 0.9
"""The synthetic checkpoints behave alike on 90% of the episodes: each episode's
outcome comes from one uniform draw shared by every checkpoint, redrawn with
probability 0.1 per checkpoint (docs/training.md: the measured pairing)."""


def _curve(multiplier, n_evaluations=30, seed=0):
    """Evaluations every EVERY steps whose expected costs scale with ``multiplier(steps)``."""
    rng = np.random.default_rng(seed)
    caused_rate = rng.gamma(1.0, 2.0, N_EPISODES)  # episodes differ: dense ones are hard
    lost_rate = rng.gamma(1.0, 3.0, N_EPISODES)
    shared = rng.random((2, N_EPISODES))
    history = []
    for k in range(1, n_evaluations + 1):
        steps = k * EVERY
        own = rng.random((2, N_EPISODES))
        u = np.where(rng.random((2, N_EPISODES)) < SHARED, shared, own)
        m = multiplier(steps)
        history.append(Evaluation(steps, stats.poisson.ppf(u[0], caused_rate * m).astype(int),
                                  stats.poisson.ppf(u[1], lost_rate * m)))
    return history


def _first_stop(history, rule=None, start=1):
    rule = rule or PairedStop()
    for k in range(start, len(history) + 1):
        if decide(history[:k], rule).stop:
            return history[k - 1].steps
    return None


# Falling 5% per quarter at every point: m(n) / m(0.75 n) = 0.95.
FALLING = np.log(0.95) / np.log(4 / 3)


@pytest.mark.parametrize("seed", range(4))
def test_the_rule_does_not_fire_on_a_curve_still_falling_five_percent_a_quarter(seed):
    history = _curve(lambda n: (n / EVERY) ** FALLING, seed=seed)
    assert _first_stop(history, start=20) is None  # from 2 M steps, where it may fire
    # It sees the fall: over the evaluations from 2 M steps on, the estimated
    # further improvement averages the true 5% (each one is noisy).
    estimates = [decide(history[:k]).bounds["caused"][0] for k in range(20, len(history) + 1)]
    assert 0.035 < np.mean(estimates) < 0.065


@pytest.mark.parametrize("seed", range(3))
def test_the_rule_fires_on_a_flat_curve_but_not_before_two_million_steps(seed):
    # Falling fast to 1 M steps, flat after: the rule fires soon after 2 M.
    history = _curve(lambda n: max(1.0, 3.0 - 2.0 * n / 1e6), seed=seed)
    stopped = _first_stop(history, start=20)
    assert stopped is not None and 2_000_000 <= stopped <= 2_500_000
    flat = _curve(lambda n: 1.0, seed=seed)
    assert _first_stop(flat) == 2_000_000
    lax = PairedStop(min_steps=0)
    assert _first_stop(flat, lax) < 2_000_000


def test_the_best_checkpoint_is_kept_and_the_improvement_is_paired():
    a = Evaluation(100, np.array([2, 0, 4, 1]), np.array([10.0, 0.0, 20.0, 5.0]))
    b = Evaluation(200, np.array([1, 0, 4, 1]), np.array([10.0, 0.0, 10.0, 5.0]))
    rule = PairedStop(exchange=10.0, min_steps=0, confirm=1)
    cost = 7 + 35 / 10
    improvement = further_improvement(a, b, rule)
    assert improvement["caused"][0] == pytest.approx(1 / cost)
    assert improvement["delay"][0] == pytest.approx(1.0 / cost)
    assert improvement["caused"][1] >= improvement["caused"][0]
    # The same checkpoint against itself: nothing to gain, in every resample.
    assert further_improvement(a, a, rule) == {"caused": (0.0, 0.0), "delay": (0.0, 0.0)}
    worse = Evaluation(400, a.caused + 3, a.lost)
    decision = decide([a, b, worse], rule)
    assert decision.best == 1 and decision.reference == 1 and decision.stop
    assert decision.row()["best evaluation"] == 1
    with pytest.raises(ValueError, match="same episodes"):
        further_improvement(a, Evaluation(1, a.caused[:2], a.lost[:2]), rule)


def test_episode_costs_count_caused_collisions_and_a_timeout_at_its_cap():
    records = pd.DataFrame({"SP": [1, 0], "MRP": [2, 0], "swaps": [1, 0], "SR": [5, 5],
                            "steps": [30, 100], "optimal_steps": [20, 40]})
    e = episode_costs(records, steps=7)
    assert e.steps == 7 and e.caused.tolist() == [4, 0] and e.lost.tolist() == [10.0, 60.0]
    assert PairedStop.for_reward({"caused": -0.5, "step": -0.01}).exchange == pytest.approx(50)
