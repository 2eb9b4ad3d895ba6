"""SocialGRU's occupancy threshold ``tau`` chosen by what it does to D* Lite on
validation episodes (never on the held-out ones).

:class:`~crowdnav.predictors.social_gru.SocialGRU` with ``tau`` set marks a cell
when its chance of being occupied is at least ``tau``.  A low ``tau`` marks
more cells: fewer misses, more false alarms, longer detours.  Which trade is
best is a question about the planner, not about the forecast alone (notebook
05's noisy-oracle sweep: false alarms cost D* Lite about as much as misses),
so the threshold is chosen by running D* Lite (Koenig & Likhachev, 2002) with
it on the validation episodes and reading the collisions and the delay.

The validation episodes are the dense validation set of
:mod:`crowdnav.training.validation` -- the time split's validation window with
a time-shifted copy of its own crowd laid over it, to the test window's mean
density -- with episodes that start early enough to end inside the window at
D* Lite's step cap.  The rule (:class:`ThresholdRule`): of a small grid of
``tau``, the one of fewest MRP collisions among those whose delay, as a point
value (no interval), is at most D* Lite + RandomForest's on the same episodes
(ties: the larger ``tau``,
which marks fewer cells).  The whole table -- per ``tau`` the occupancy hit
rate and false alarms at ``t+1`` and D* Lite's MRP, SP, SR and delay, beside
D* Lite with the forest and with constant velocity -- is a
:class:`TauChoice`, cached in the model cache and committed in
``models/tuning/social_gru_tau.csv`` (:func:`chosen_tau` reads it back).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from crowdnav import cache, data, experiment, findings, provenance, results, sim
from crowdnav.evaluate import evaluate, summarise
from crowdnav.policies import DStarLitePolicy
from crowdnav.predictors import ConstantVelocity, Perfect, RandomForest
from crowdnav.predictors.base import PACKED_BYTES, pack
from crowdnav.predictors.precomputed import Precomputed, precompute, steps_for
from crowdnav.training import manifest
from crowdnav.training.social_gru import pinned_social_gru
from crowdnav.training.validation import DenseValidation, dense_validation

__all__ = ["RECORD", "TARGET", "TAUS", "TauChoice", "ThresholdRule", "bought", "check_tau",
           "choose", "chosen_tau", "load_choices", "save_choices", "seeds_compared", "target_met",
           "thresholded_tables", "validation_sweep"]

TAUS = (0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.6, 0.7)
"""The thresholds tried: from one that marks a third more cells than are occupied to
one that marks two thirds as many (the held-out sweep of the pinned seed 0)."""

RECORD = "social_gru_tau"
"""The committed record's name in ``models/tuning/`` (``.csv`` table, ``.json`` choices)."""

COLUMNS = ("hit rate", "false alarms", "marked per step", "MRP", "SP", "SR", "held",
           "delay (%)", "success rate", "timeouts")


def check_tau(tau) -> float:
    """``tau`` as a float in (0, 1]; ``ValueError`` naming it otherwise."""
    try:
        value = float(tau)
    except (TypeError, ValueError):
        raise ValueError(f"tau must be a number in (0, 1], got {tau!r}") from None
    if isinstance(tau, bool) or not (math.isfinite(value) and 0 < value <= 1):
        raise ValueError(f"tau must be a number in (0, 1], got {tau!r}")
    return value


@dataclass(frozen=True)
class ThresholdRule:
    """How ``tau`` is chosen, as data (also the key of the cached sweep).

    Attributes
    ----------
    taus : tuple of float
        The grid tried, each in (0, 1].
    objective : str
        The statistic minimised (a :func:`~crowdnav.evaluate.summarise` total).
    budget : str
        The statistic that may not exceed the reference's.
    reference : str
        The predictor whose D* Lite ``budget`` bounds the choice, on the same episodes.
    horizon : int
        D* Lite's steps of prediction (Table I's held-out rows use 5).
    validation : DenseValidation
        The validation episodes; their step cap is D* Lite's, so every episode, even
        one that times out, ends inside the validation window.
    """

    taus: tuple = TAUS
    objective: str = "MRP"
    budget: str = "delay (%)"
    reference: str = "RandomForest"
    horizon: int = 5
    validation: DenseValidation = field(
        default_factory=lambda: DenseValidation(step_cap=sim.DEFAULT_STEP_CAP))

    def __post_init__(self):
        if not self.taus:
            raise ValueError("taus must not be empty")
        object.__setattr__(self, "taus", tuple(check_tau(t) for t in self.taus))
        if len(set(self.taus)) != len(self.taus):
            raise ValueError(f"taus must be distinct, got {self.taus}")
        if not 1 <= int(self.horizon) <= 5:
            raise ValueError(f"horizon must be 1..5, got {self.horizon!r}")

    def key(self) -> dict:
        return json.loads(json.dumps(dataclasses.asdict(self)))


@dataclass(frozen=True)
class TauChoice:
    """One seed's validation sweep and the ``tau`` the rule picked from it.

    Attributes
    ----------
    tau : float
    met : bool
        Whether some ``tau`` kept the budget; if none did, ``tau`` is the one of
        least ``budget`` instead.
    table : pandas.DataFrame
        One row per ``tau`` (``predictor`` "SocialGRU") and per reference
        predictor (``tau`` NaN): :data:`COLUMNS`, and ``chosen``.
    """

    tau: float
    met: bool
    table: pd.DataFrame


def choose(table: pd.DataFrame, rule: ThresholdRule = ThresholdRule()) -> TauChoice:
    """Apply ``rule`` to a sweep ``table`` (rows ``SocialGRU`` at each ``tau`` and a
    row of ``rule.reference``); returns the choice, the table with ``chosen``."""
    gru = table[table["predictor"] == "SocialGRU"]
    reference = table[table["predictor"] == rule.reference]
    if gru.empty or len(reference) != 1:
        raise ValueError(f"the sweep needs SocialGRU rows and one {rule.reference} row")
    bound = float(reference[rule.budget].iloc[0])
    within = gru[gru[rule.budget] <= bound]
    met = not within.empty
    if met:  # fewest objective; ties to the larger tau (fewer cells marked)
        best = within.sort_values([rule.objective, "tau"], ascending=[True, False]).iloc[0]
    else:
        best = gru.sort_values([rule.budget, "tau"], ascending=[True, False]).iloc[0]
    tau = float(best["tau"])
    out = table.assign(chosen=(table["predictor"] == "SocialGRU") & np.isclose(
        table["tau"].astype(float), tau))
    return TauChoice(tau, met, out.reset_index(drop=True))


def thresholded_tables(model, scene, steps, taus) -> dict:
    """``{tau: Precomputed}``: ``model``'s chances over ``steps`` (one pass of
    :meth:`~crowdnav.predictors.social_gru.SocialGRU.probability_table`) marked
    at each ``tau``, the very tables ``precompute`` of the model at that ``tau`` gives."""
    asked = np.arange(steps.start, steps.stop) if isinstance(steps, range) else np.asarray(steps)
    packed = {t: np.zeros((len(asked), PACKED_BYTES), np.uint8) for t in taus}
    if model._recording is None:
        model.observe(scene.trajectories)
    for lo, chances in model.probability_table(scene, asked):
        for t in taus:
            packed[t][lo:lo + len(chances)] = pack(chances >= t)
    return {t: Precomputed(packed[t], int(asked[0]) if len(asked) else 0,
                           f"SocialGRU tau={t:g}") for t in taus}


def _row(name, tau, table, truth, steps, scene, episodes, horizon) -> dict:
    records = evaluate(DStarLitePolicy(table, horizon=horizon), scene, episodes, n_jobs=1,
                       seed=0)
    summary = summarise(records)
    agreement = results.occupancy_agreement(table, truth, steps)
    return {"predictor": name, "tau": tau, **{k: float({**agreement, **summary}[k])
                                              for k in COLUMNS}}


def _cache_path(sha256: str) -> Path:
    return data.models_dir() / "tau" / f"social_gru-{sha256[:16]}.json"


def validation_sweep(model, model_sha256: str, references: dict,
                     rule: ThresholdRule = ThresholdRule(), scene=None,
                     data_home=None) -> TauChoice:
    """Run D* Lite with ``model`` at each ``rule.taus`` and with each of
    ``references`` (name to fitted predictor, ``rule.reference`` among them) on the
    validation episodes; choose by ``rule``.

    The table is cached in the model cache under the model's sha256, with the rule
    and the references' descriptions as key; a cache written for another key, or
    unreadable, is computed again.
    """
    if rule.reference not in references:
        raise ValueError(f"the references must include {rule.reference!r}")
    key = {"rule": rule.key(), "model": model_sha256,
           "references": {k: provenance.describe(p) for k, p in references.items()}}
    path = _cache_path(model_sha256)
    try:
        saved = json.loads(path.read_text())
        if saved["key"] == key:
            return choose(pd.DataFrame(saved["table"]), rule)
    except (OSError, ValueError, KeyError, TypeError):
        pass  # absent or corrupt: computed again below
    scene = scene or sim.load_scene(data_home)
    dense, episodes, _ = dense_validation(scene, rule.validation, data_home)
    steps = steps_for(episodes, dense, sim.DEFAULT_STEP_CAP)
    truth = precompute(Perfect().fit(dense.trajectories), dense, steps)
    model.observe(dense.trajectories)
    rows = [_row(name, np.nan, precompute(p, dense, steps), truth, steps, dense, episodes,
                 rule.horizon) for name, p in references.items()]
    for tau, table in thresholded_tables(model, dense, steps, rule.taus).items():
        rows.append(_row("SocialGRU", tau, table, truth, steps, dense, episodes, rule.horizon))
    model.observe(scene.trajectories)  # back to the recording it is used with
    frame = pd.DataFrame(rows)
    cache.write_text(path, json.dumps({"key": key, "table": frame.to_dict("list")},
                                      default=float))
    return choose(frame, rule)


def save_choices(choices: dict, rule: ThresholdRule, models: dict, folder=None) -> Path:
    """Write ``models/tuning/social_gru_tau.csv`` (every seed's table) and ``.json`` (the
    rule, and per seed the chosen ``tau``, whether the budget was kept, and the
    model file's sha256 ``models``)."""
    folder = Path(folder or manifest.default_models_dir() / "tuning")
    table = pd.concat([c.table.assign(seed=int(seed)) for seed, c in choices.items()],
                      ignore_index=True)
    cache.write_text(folder / f"{RECORD}.csv", table.to_csv(index=False))
    meta = {"rule": rule.key(), "seeds": {str(seed): {
        "tau": c.tau, "met": bool(c.met), "model_sha256": models[seed]}
        for seed, c in choices.items()}}
    return cache.write_text(folder / f"{RECORD}.json", json.dumps(meta, indent=1) + "\n")


def load_choices(folder=None) -> tuple[pd.DataFrame, dict]:
    """The committed table and choices (:func:`save_choices`)."""
    folder = Path(folder or manifest.default_models_dir() / "tuning")
    try:
        return (pd.read_csv(folder / f"{RECORD}.csv"),
                json.loads((folder / f"{RECORD}.json").read_text()))
    except (OSError, ValueError) as err:
        raise ValueError(f"{folder / RECORD}: the threshold record is missing or unreadable "
                         f"({err}); run python -m crowdnav.training.occupancy_threshold") from None


def chosen_tau(seed: int = 0, models_dir=None) -> float:
    """The ``tau`` chosen on validation for the pinned SocialGRU of ``seed``
    (time split), refused when the record was made for other weights."""
    folder = Path(models_dir or manifest.default_models_dir())
    _, meta = load_choices(folder / "tuning")
    choice = meta["seeds"].get(str(seed))
    item = manifest.read_manifest(folder).get(f"social_gru_time_split_seed{seed}")
    if choice is None or item is None or choice["model_sha256"] != item["sha256"]:
        raise ValueError(f"{folder / 'tuning' / RECORD}.json: no tau chosen for the pinned "
                         f"social_gru_time_split_seed{seed}; run python -m "
                         "crowdnav.training.occupancy_threshold")
    return check_tau(choice["tau"])


TARGET = {"hit rate": 0.80, "false alarms": 0.15}
"""The occupancy forecast aimed for: at least this hit rate at no more than these
false alarms (between the forest, 0.78 and 0.20, and the noisy oracle at p = 0.8, 0.80 and 0)."""


def target_met(row) -> bool:
    """Whether a row with ``hit rate`` and ``false alarms`` reaches :data:`TARGET`."""
    return bool(row["hit rate"] >= TARGET["hit rate"]
                and row["false alarms"] <= TARGET["false alarms"])


def bought(comparisons: pd.DataFrame, quality, curve: pd.DataFrame, tau: float,
           name: str = "D* Lite + SocialGRU", others=("RandomForest", "ConstantVelocity"),
           scope: str = "") -> list:
    """Notebook 05's sentences on what SocialGRU's better prediction bought D* Lite.

    Parameters
    ----------
    comparisons : pandas.DataFrame
        :func:`crowdnav.stats.compare_pairs` rows with ``a`` each of
        ``D* Lite + <other>`` and ``b`` ``name`` (held-out episodes).
    quality : pandas.DataFrame
        Indexed by method, with ``hit rate`` and ``false alarms`` (notebook 05's).
    curve : pandas.DataFrame
        The held-out sweep, one row per ``tau``, ``hit rate`` and ``false alarms``.
    tau : float
        The threshold chosen on validation.
    scope : str
        Said in the closing sentence after "So" (e.g. ", for seed 0,").
    """
    row = quality.loc[name]
    reach = "reaches" if target_met(row) else "does not reach"
    lines = [f"At the threshold chosen on the validation episodes (tau = {tau:g}) SocialGRU "
             f"marks {row['hit rate']:.3f} of the next step's occupied cells with "
             f"{row['false alarms']:.3f} false alarms: it {reach} crowdnav's own target (the "
             f"paper sets none; `occupancy_threshold.TARGET`, set between the forest's "
             f"forecast and the noisy oracle's) of a hit rate of at least "
             f"{TARGET['hit rate']:g} at false alarms of at most {TARGET['false alarms']:g}."]
    met = curve[[target_met(r) for _, r in curve.iterrows()]]
    high = curve[curve["hit rate"] >= TARGET["hit rate"]]
    if len(met):
        lines.append(f"On its held-out sweep the target is reached at tau = "
                     f"{', '.join(f'{t:g}' for t in met['tau'])}.")
    elif len(high):
        lines.append(f"No tau of its held-out sweep reaches it: where the hit rate is at least "
                     f"{TARGET['hit rate']:g} (tau <= {high['tau'].max():g}) the false alarms are "
                     f"{high['false alarms'].min():.3f} or more.")
    else:
        lines.append(f"No tau of its held-out sweep reaches a hit rate of {TARGET['hit rate']:g}.")
    mine = comparisons[comparisons["b"] == name]
    fewer, no_slower, caused = [], [], []
    for other in others:
        rows = mine[mine["a"] == f"D* Lite + {other}"].set_index("statistic")
        if rows.empty:
            continue
        said = [findings.compared({**r.to_dict(), "statistic": s})
                for s, r in rows.iterrows() if s in ("MRP", "delay (%)")]
        lines.append("; ".join(said) + ".")
        fewer.append(bool(rows.loc["MRP", "differs"]) and rows.loc["MRP", "difference"] < 0)
        no_slower.append(not (bool(rows.loc["delay (%)", "differs"])
                              and rows.loc["delay (%)", "difference"] > 0))
        if "caused" in rows.index:
            caused.append(bool(rows.loc["caused", "differs"]))
    # Not "at no more delay": an interval across zero does not show that; and not "a better
    # forecast": its hit rate is not shown to be higher than the others'.
    tied = (" By caused collisions (SP + MRP) it cannot be told apart from "
            + ("either" if len(caused) > 1 else "it") + "." if caused and not any(caused) else "")
    if len(mine) and findings._few(mine["episodes"].min() if "episodes" in mine else None):
        lines.append(f"On {findings.plural(mine['episodes'].min())}: {findings.SMOKE}.")
    elif fewer and all(fewer) and all(no_slower):
        lines.append(f"So{scope} D* Lite + SocialGRU had fewer MRP collisions than both, by the "
                     "paired test, with delay that cannot be told apart from theirs." + tied)
    elif fewer:
        lines.append(f"So{scope} D* Lite + SocialGRU did not have fewer MRP collisions than both "
                     "the forest and constant velocity, by the paired test, without more delay; "
                     "the differences the paired test supports are the ones above." + tied)
    return lines


def seeds_compared(comparisons: pd.DataFrame) -> list:
    """One line per seed of paired comparisons (:func:`crowdnav.stats.compare_pairs`
    rows with a ``seed`` column), in the words of :func:`crowdnav.findings.compared`."""
    return [f"Seed {seed}: " + "; ".join(findings.compared(row) for _, row in rows.iterrows())
            + "." for seed, rows in comparisons.groupby("seed")]


def main(argv=None) -> int:
    import torch

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--n", type=int, default=DenseValidation.n,
                        help="validation episodes (default %(default)s)")
    parser.add_argument("--out", default=None, help="folder of the record (models/tuning/)")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    rule = ThresholdRule(validation=DenseValidation(n=args.n, step_cap=sim.DEFAULT_STEP_CAP))
    scene = experiment.load_scene()
    references = {"RandomForest": RandomForest.load(experiment.forest_path("time split")),
                  "ConstantVelocity": ConstantVelocity()}
    choices, shas = {}, {}
    for seed in args.seeds:
        name = f"social_gru_time_split_seed{seed}"
        shas[seed] = manifest.read_manifest()[name]["sha256"]
        model = pinned_social_gru("time split", seed, scene)
        choices[seed] = validation_sweep(model, shas[seed], references, rule, scene)
        print(f"seed {seed}: tau {choices[seed].tau:g} (budget kept: {choices[seed].met})")
        print(choices[seed].table.round(4).to_string(), flush=True)
    save_choices(choices, rule, shas, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
