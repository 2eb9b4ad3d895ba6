"""Table I and the studies around it (paper, section VI; notebook 05).

The navigation results as tables: every method on an episode set, each
statistic with a bootstrap 95% interval over episodes and the paper's number
beside ours; the noisy-oracle sweep that ties prediction quality to
navigation; and how well a predictor's occupancy forecast covers the cells
that really are occupied next step.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from crowdnav import paper
from crowdnav.evaluate import bootstrap, check_arguments, evaluate, summarise
from crowdnav.plotting import format_number
from crowdnav.sim import DEFAULT_STEP_CAP

__all__ = ["PAPER_STATS", "STATS", "formatted", "occupancy_agreement", "run", "table"]

STATS = ("delay (%)", "SR", "SP", "MRP", "held", "swaps", "success rate", "timeouts",
         "mean delay per episode (%)")
"""The columns of the results table, in order: the paper's four, then crowdnav's."""

PAPER_STATS = ("delay (%)", "SR", "SP", "MRP")
"""The statistics Table I reports."""


def run(policies: dict, scene, episodes, n_jobs: int = 1, seed: int = 0,
        step_cap: int = DEFAULT_STEP_CAP, progress: bool = False) -> dict:
    """:func:`crowdnav.evaluate.evaluate` for each policy on the same episodes.

    Returns
    -------
    dict of str to pandas.DataFrame
        The per-episode records of each policy, in the order given.
    """
    check_arguments(n_jobs=n_jobs, step_cap=step_cap, seed=seed)  # before the first policy runs
    return {name: evaluate(policy, scene, episodes, n_jobs=n_jobs, step_cap=step_cap,
                           seed=seed, progress=progress)
            for name, policy in policies.items()}


def table(records: dict, paper_rows: dict | None = None, n_resamples: int = 2000,
          seed: int = 0) -> pd.DataFrame:
    """One row per method: every statistic, its 95% interval and the paper's value.

    Parameters
    ----------
    records : dict of str to pandas.DataFrame
        Per-episode records by method (:func:`run`).
    paper_rows : dict of str to str, optional
        Method name to its row in :data:`crowdnav.paper.TABLE_I`; methods
        without one get no paper values.
    n_resamples, seed : int
        Of the bootstrap (:func:`crowdnav.evaluate.bootstrap`).

    Returns
    -------
    pandas.DataFrame
        Indexed by method; for each statistic ``s`` of :data:`STATS` the
        columns ``s``, ``s low``, ``s high``, then ``s (paper)`` for the
        statistics of :data:`PAPER_STATS`, and ``episodes``.
    """
    paper_rows = paper_rows or {}
    unknown = {v for v in paper_rows.values() if v is not None} - set(paper.TABLE_I)
    if unknown:
        raise ValueError(f"no such rows in paper.TABLE_I: {sorted(unknown)}")
    rows = {}
    for name, rec in records.items():
        summary = summarise(rec)
        ci = bootstrap(rec, n_resamples=n_resamples, seed=seed)
        row = {"episodes": summary["episodes"]}
        for stat in STATS:
            row[stat] = summary[stat]
            row[f"{stat} low"], row[f"{stat} high"] = ci.loc[stat, "low"], ci.loc[stat, "high"]
        reference = paper.TABLE_I.get(paper_rows.get(name), {})
        for stat in PAPER_STATS:
            row[f"{stat} (paper)"] = reference.get(stat, np.nan)
        rows[name] = row
    return pd.DataFrame(rows).T.rename_axis("method")


INTEGER_STATS = ("SR", "SP", "MRP", "held", "swaps", "timeouts")
"""The counts of :data:`STATS`: their interval bounds are shown as whole numbers (a
percentile of resampled counts falls between two of them)."""


def _with_interval(value, low, high, digits: int, integer: bool = False) -> str:
    if not np.isfinite(value):
        return ""
    if integer:
        low, high = (round(float(x)) if np.isfinite(x) else x for x in (low, high))
    low, high = format_number(low, digits), format_number(high, digits)
    return f"{format_number(value, digits)} [{low}, {high}]"


def formatted(results: pd.DataFrame, digits: int = 3) -> pd.DataFrame:
    """:func:`table` for reading: ``value [low, high]`` cells, the paper's value
    right after each of its statistics."""
    out = {}
    for stat in STATS:
        out[stat] = [_with_interval(*results.loc[m, [stat, f"{stat} low", f"{stat} high"]],
                                    digits, stat in INTEGER_STATS) for m in results.index]
        if stat in PAPER_STATS:
            out[f"{stat} (paper)"] = ["" if not np.isfinite(v) else f"{v:g}"
                                      for v in results[f"{stat} (paper)"]]
    return pd.DataFrame(out, index=results.index)


def occupancy_agreement(forecast, truth, steps, ahead: int = 1) -> dict:
    """How well one occupancy forecast covers what really is occupied.

    Parameters
    ----------
    forecast, truth : crowdnav.predictors.Predictor
        Anything with ``occupancy(step=t)``, typically
        :class:`~crowdnav.predictors.precomputed.Precomputed` tables of a
        predictor and of :class:`~crowdnav.predictors.Perfect`.
    steps : iterable of int
    ahead : int
        Which step of the horizon, 1..5.

    Returns
    -------
    dict
        ``hit rate``: the share of truly occupied cells ``ahead`` steps on
        that the forecast marks (the noisy oracle's ``p`` by construction);
        ``false alarms``: the share of marked cells that are empty;
        ``marked per step`` and ``occupied per step``.
    """
    hits = marked = occupied = n = 0
    for t in steps:
        f = forecast.occupancy(step=t)[ahead - 1]
        o = truth.occupancy(step=t)[ahead - 1]
        hits += int((f & o).sum())
        marked += int(f.sum())
        occupied += int(o.sum())
        n += 1
    return {
        "hit rate": hits / occupied if occupied else np.nan,
        "false alarms": (marked - hits) / marked if marked else np.nan,
        "marked per step": marked / n if n else np.nan,
        "occupied per step": occupied / n if n else np.nan,
    }


def across_seeds(summaries: pd.DataFrame, groups: dict,
                 stats=("delay (%)", "SR", "SP", "MRP", "held", "swaps", "success rate",
                        "timeouts")) -> pd.DataFrame:
    """Each group of seeds' statistics as mean, min and max over its seeds.

    Parameters
    ----------
    summaries : pandas.DataFrame
        One row per policy (index: its label), the :func:`crowdnav.evaluate.summarise`
        statistics as columns.
    groups : dict
        Group label -> the labels of its seeds' rows.

    Returns
    -------
    pandas.DataFrame
        Index: group label; for each statistic ``s`` the columns ``s``
        (the mean), ``s min`` and ``s max``, and ``seeds``.
    """
    rows = {}
    for group, labels in groups.items():
        part = summaries.loc[list(labels), list(stats)].astype(float)
        row = {"seeds": len(labels)}
        for stat in stats:
            row.update({stat: part[stat].mean(), f"{stat} min": part[stat].min(),
                        f"{stat} max": part[stat].max()})
        rows[group] = row
    return pd.DataFrame(rows).T


ACROSS_SEEDS_CAPTION = "mean [lowest seed, highest seed]"
"""What a cell of :func:`formatted_across_seeds` is, shown as the name of its columns."""


def formatted_across_seeds(table: pd.DataFrame, digits: int = 3) -> pd.DataFrame:
    """:func:`across_seeds` as ``mean [min, max]`` strings, one column per statistic; a
    row of one seed (a model fitted once) as its one value, since its lowest and highest
    are that value.  The columns' name says what a cell is (:data:`ACROSS_SEEDS_CAPTION`)."""
    stats = [c for c in table.columns if c != "seeds" and not c.endswith((" min", " max"))]

    def cell(r, stat):
        if int(r["seeds"]) == 1 and np.isfinite(r[stat]):
            return str(format_number(r[stat], digits))
        return _with_interval(r[stat], r[f"{stat} min"], r[f"{stat} max"], digits)

    out = pd.DataFrame({stat: [cell(r, stat) for _, r in table.iterrows()] for stat in stats},
                       index=table.index)
    out.insert(0, "seeds", table["seeds"].astype(int))
    out.columns.name = ACROSS_SEEDS_CAPTION
    return out
