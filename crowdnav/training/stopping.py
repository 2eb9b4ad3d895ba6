"""A paired stopping rule for the RL trainer, on per-episode validation costs.

Every validation scores the greedy policy on the same fixed episodes
(:mod:`crowdnav.training.validation`), so two checkpoints can be compared
episode by episode: the hard episodes are hard for both, and what is left of
the difference is what the policies do differently.  Per episode ``i`` a
checkpoint has

* ``caused_i``: the collisions it caused (SP + MRP + swaps), and
* ``lost_i``: the steps it took beyond the optimal path (a timeout at its
  cap), the time the crowd cost it,

and a *cost* ``J_i = caused_i + lost_i / exchange``, in caused collisions:
``exchange`` is the steps of delay the reward prices like one caused
collision (``|w_caused / w_step|``, 50 for the default weights), so the best
checkpoint is the one with the best validation return the reward defines.

The rule (:func:`decide`), at an evaluation after ``n`` training steps:

1. the *reference* is the best checkpoint (lowest total cost) among the
   evaluations at no more than ``0.75 n`` steps, a quarter of training ago;
2. the *further improvement* of the current checkpoint over it, on caused
   collisions and on delay, is each component's saving as a fraction of the
   reference's total cost: ``(sum caused_ref - sum caused_cur) / sum J_ref``
   and ``(sum lost_ref - sum lost_cur) / (exchange * sum J_ref)``;
3. their one-sided 95% upper bounds come from a paired bootstrap over
   episodes (the same resampled episodes for both checkpoints);
4. training stops when, at each of the last ``confirm`` evaluations, both
   upper bounds are below ``threshold`` (3%), and never before ``min_steps``.

The best checkpoint over all evaluations is the one kept.  ``docs/training.md``
gives the rule's power.  Paired comparison of policies on common random
numbers: Law and Kelton, *Simulation Modeling and Analysis*, ch. 10; the
bootstrap: Efron and Tibshirani, *An Introduction to the Bootstrap*, 1993.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

__all__ = ["Decision", "Evaluation", "PairedStop", "Tracker", "decide", "episode_costs",
           "further_improvement"]

COMPONENTS = ("caused", "delay")
"""The two components of further improvement the rule bounds."""


@dataclass(frozen=True)
class PairedStop:
    """The stopping rule's settings (module docstring).

    Attributes
    ----------
    min_steps : int
        Environment steps before which the rule may not fire.
    threshold : float
        The further improvement, as a fraction of the reference's cost, below
        whose upper bound training stops.
    level : float
        One-sided coverage of the upper bound.
    confirm : int
        Evaluations in a row at which the bounds must be below ``threshold``.
    lookback : float
        The reference is the best checkpoint at no more than
        ``(1 - lookback) * n`` steps.
    exchange : float
        Steps of delay worth one caused collision (``|w_caused / w_step|``).
    n_resamples, seed
        The paired bootstrap's resamples and seed.
    """

    min_steps: int = 2_000_000
    threshold: float = 0.03
    level: float = 0.95
    confirm: int = 2
    lookback: float = 0.25
    exchange: float = 50.0
    n_resamples: int = 2000
    seed: int = 0

    def __post_init__(self):
        if not 0 < self.level < 1 or not 0 < self.lookback < 1:
            raise ValueError("level and lookback must be in (0, 1)")
        if self.confirm < 1 or self.n_resamples < 100 or self.exchange <= 0:
            raise ValueError("confirm must be >= 1, n_resamples >= 100, exchange > 0")

    @classmethod
    def for_reward(cls, reward: dict, **settings) -> PairedStop:
        """The rule with ``exchange`` read off a reward's weights."""
        return cls(exchange=abs(reward["caused"] / reward["step"]), **settings)


@dataclass(frozen=True)
class Evaluation:
    """One validation of one checkpoint: its training steps and per-episode costs."""

    steps: int
    caused: np.ndarray
    lost: np.ndarray

    def cost(self, exchange: float) -> float:
        """Total cost ``sum J_i``, in caused collisions."""
        return float(self.caused.sum() + self.lost.sum() / exchange)


def episode_costs(records: pd.DataFrame, steps: int) -> Evaluation:
    """An :class:`Evaluation` from :func:`crowdnav.evaluate.evaluate`'s records.

    ``lost`` counts the steps beyond the optimal path of every episode, a
    timeout's at its cap: unlike the paper's delay (reached episodes only),
    a policy cannot look faster by timing out.
    """
    caused = (records["SP"] + records["MRP"] + records["swaps"]).to_numpy(np.int64)
    lost = (records["steps"] - records["optimal_steps"]).clip(lower=0).to_numpy(np.float64)
    return Evaluation(int(steps), caused, lost)


def further_improvement(reference: Evaluation, current: Evaluation,
                        rule: PairedStop = PairedStop()) -> dict:
    """The current checkpoint's saving over the reference, per component.

    Returns
    -------
    dict
        For ``caused`` and ``delay``: ``(estimate, upper bound)`` as fractions
        of the reference's total cost (module docstring); the bound is the
        one-sided ``rule.level`` percentile of a paired bootstrap over episodes.
    """
    if len(reference.caused) != len(current.caused):
        raise ValueError(f"paired evaluations need the same episodes: "
                         f"{len(reference.caused)} against {len(current.caused)}")
    n = len(current.caused)
    saved = {"caused": reference.caused - current.caused.astype(np.float64),
             "delay": (reference.lost - current.lost) / rule.exchange}
    cost = reference.caused + reference.lost / rule.exchange
    rng = np.random.default_rng(rule.seed)
    picks = rng.integers(n, size=(rule.n_resamples, n))
    totals = cost[picks].sum(axis=1)
    out = {}
    for name in COMPONENTS:
        whole = cost.sum()
        estimate = saved[name].sum() / whole if whole > 0 else 0.0
        resampled = np.divide(saved[name][picks].sum(axis=1), totals,
                              out=np.zeros(rule.n_resamples), where=totals > 0)
        out[name] = (float(estimate), float(np.quantile(resampled, rule.level)))
    return out


@dataclass(frozen=True)
class Decision:
    """The rule's verdict after the last evaluation of a history."""

    stop: bool
    best: int
    """Index of the best evaluation so far (lowest total cost): the checkpoint kept."""
    reference: int | None
    """Index of the last evaluation's reference (None before a quarter has passed)."""
    bounds: dict
    """The last evaluation's :func:`further_improvement` (empty without a reference)."""
    reason: str

    def row(self) -> dict:
        """The decision as columns of a training log."""
        out = {"best evaluation": self.best, "reference evaluation": self.reference,
               "stop": self.stop, "rule": self.reason}
        for name in COMPONENTS:
            estimate, upper = self.bounds.get(name, (np.nan, np.nan))
            out[f"further improvement ({name})"] = estimate
            out[f"further improvement upper bound ({name})"] = upper
        return out


def _reference(history, k: int, rule: PairedStop) -> int | None:
    limit = (1 - rule.lookback) * history[k].steps
    earlier = [j for j in range(k) if history[j].steps <= limit]
    if not earlier:
        return None
    return min(earlier, key=lambda j: history[j].cost(rule.exchange))


def decide(history, rule: PairedStop = PairedStop()) -> Decision:
    """The stopping rule on a list of :class:`Evaluation`, in training order (module docstring)."""
    if not history:
        raise ValueError("no evaluations to decide on")
    best = min(range(len(history)), key=lambda j: history[j].cost(rule.exchange))
    last = len(history) - 1
    settled, bounds, reference = [], {}, None
    for k in range(max(0, last - rule.confirm + 1), last + 1):
        ref = _reference(history, k, rule)
        if ref is None:
            settled.append(False)
            continue
        b = further_improvement(history[ref], history[k], rule)
        if k == last:
            bounds, reference = b, ref
        settled.append(all(b[name][1] < rule.threshold for name in COMPONENTS))
    flat = len(settled) == rule.confirm and all(settled)
    if history[last].steps < rule.min_steps:
        return Decision(False, best, reference, bounds,
                        f"below the floor of {rule.min_steps} steps")
    if flat:
        return Decision(True, best, reference, bounds,
                        f"converged: at the last {rule.confirm} evaluations the {rule.level:.0%} "
                        f"upper bounds of further improvement are below {rule.threshold:.0%}")
    falling = [name for name in COMPONENTS if bounds and bounds[name][0] >= rule.threshold]
    if falling:
        return Decision(False, best, reference, bounds,
                        f"still falling: {' and '.join(falling)} improved by at least "
                        f"{rule.threshold:.0%} of the cost over the last quarter")
    return Decision(False, best, reference, bounds,
                    f"not shown flat: an upper bound of further improvement is at least "
                    f"{rule.threshold:.0%}" if bounds else "no reference a quarter back yet")


class Tracker:
    """The rule's memory across a training run: every evaluation's per-episode
    costs and the best checkpoint's weights, saved in the trainer's checkpoint
    (:meth:`state`, :meth:`restore`) so a resumed run decides as an
    uninterrupted one."""

    def __init__(self, rule: PairedStop = PairedStop()):
        self.rule = rule
        self.history: list[Evaluation] = []
        self.best_weights = None
        self.best_row: dict | None = None

    def update(self, records: pd.DataFrame, steps: int, weights, row: dict) -> Decision:
        """Add one evaluation (``records`` of the checkpoint after ``steps``
        environment steps, its ``weights`` and its log ``row``); keep it if it
        is the best so far."""
        self.history.append(episode_costs(records, steps))
        decision = decide(self.history, self.rule)
        if decision.best == len(self.history) - 1:
            self.best_weights, self.best_row = weights, dict(row)
        return decision

    def state(self) -> dict:
        return {"history": [(e.steps, e.caused, e.lost) for e in self.history],
                "best_weights": self.best_weights, "best_row": self.best_row}

    def restore(self, state: dict) -> Tracker:
        self.history = [Evaluation(s, c, lost) for s, c, lost in state["history"]]
        self.best_weights, self.best_row = state["best_weights"], state["best_row"]
        return self
