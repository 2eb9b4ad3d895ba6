"""The notebooks' findings as sentences, built from the tables they compute.

A notebook's prose must hold for the run it sits in: the full run and the
smoke run (tiny data, a few episodes) give different numbers, sometimes a
different order.  So the sentences that quote a number, or compare two, are
written here from the computed table and shown with
``IPython.display.Markdown``; the notebooks' own text stays qualitative.
Each function states in its docstring which table it reads.
"""

from __future__ import annotations

import re

import numpy as np
import pandas as pd

from crowdnav import paper
from crowdnav.plotting import format_number

__all__ = ["error_by_horizon", "forest_subset", "grid_claim", "horizon", "learning_curve",
           "prediction_errors", "quality_vs_navigation", "rl_goal", "seed_learning_curves"]


def _n(value, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return "n/a"
    return str(format_number(float(value), digits))


def plural(n: int) -> str:
    return f"{n} episode" if n == 1 else f"{n} episodes"


def _pct(share) -> str:
    return "n/a" if not np.isfinite(share) else f"{100 * share:.0f}%"


def _span(values, fmt=_n) -> str:
    values = [v for v in values if np.isfinite(v)]
    if not values:
        return "n/a"
    low, high = fmt(min(values)), fmt(max(values))
    return low if low == high else f"{low}-{high}"


def _trend(before, after, unit: str = "") -> str:
    if not (np.isfinite(before) and np.isfinite(after)):
        return "cannot be compared (no episode reached its goal)"
    if after == before:
        return f"stays at {_n(before)}{unit}"
    verb = "falls" if after < before else "grows"
    return f"{verb} from {_n(before)}{unit} to {_n(after)}{unit}"


def forest_subset(table: pd.DataFrame) -> str:
    """Notebook 03: the validation error of the forest fitted on every
    training window against the one fitted on the tuning subset.

    ``table``: index ``"all training windows"``, ``"tuning subset only"``,
    one column of NMSE values.
    """
    column = table.columns[0]
    full, subset = (float(table.loc[k, column]) for k in ("all training windows",
                                                            "tuning subset only"))
    verb = ("lowers" if full < subset else "raises" if full > subset else "leaves")
    return (f"Fitting on every training window instead of the tuning subset {verb} the "
            f"validation NMSE ({_n(subset)} with the subset, {_n(full)} with every window).")


def prediction_errors(errors: pd.DataFrame) -> str:
    """Notebook 03, section V-A of the paper: the predictors ranked on each
    protocol, the forest beside the paper's "0.27" and the authors' skill score.

    ``errors``: columns ``protocol``, ``predictor``, ``NMSE (paper formula)``,
    ``skill score``, as :func:`crowdnav.metrics.evaluate_predictors` makes them.
    """
    nmse = errors.pivot(index="predictor", columns="protocol", values="NMSE (paper formula)")
    skill = errors.pivot(index="predictor", columns="protocol", values="skill score")
    protocols = list(dict.fromkeys(errors["protocol"]))
    lines = []
    if "RandomForest" in nmse.index:
        by_formula = " and ".join(f"{_n(nmse.loc['RandomForest', p])} on the {p}"
                                  for p in protocols)
        skills = [float(skill.loc["RandomForest", p]) for p in protocols]
        authors = paper.AUTHORS_CODE_RFR_SKILL[40]
        side = ("above" if min(skills) > authors else "below" if max(skills) < authors
                else "on both sides of")
        lines.append(f"* **The forest** scores {by_formula} by the paper's formula, against the "
                     f"paper's 0.27; its skill score ({' and '.join(_n(s) for s in skills)}) "
                     f"is {side} the authors' {authors}.")
    for p in protocols:
        ranked = nmse[p].drop(index="Perfect", errors="ignore").sort_values()
        order = ", ".join(f"{name} ({_n(v)})" for name, v in ranked.items())
        lines.append(f"* **{p[0].upper()}{p[1:]}**, from the smallest NMSE to the largest: "
                     f"{order}.")
    if len(protocols) == 2 and {"RandomForest", "ConstantVelocity"} <= set(nmse.index):
        first, second = protocols
        change = {name: nmse.loc[name, second] / nmse.loc[name, first] - 1
                  for name in ("RandomForest", "ConstantVelocity")}
        lines.append(f"* From the {first} to the {second}, the forest's NMSE changes by "
                     f"{100 * change['RandomForest']:+.0f}% and constant velocity's, which "
                     f"learns nothing, by {100 * change['ConstantVelocity']:+.0f}%.")
    return "\n".join(lines)


def error_by_horizon(errors: dict, first: str = "ConstantVelocity",
                     second: str = "RandomForest") -> str:
    """Notebook 03: two predictors' mean displacement error one and five
    steps ahead.

    ``errors``: ``{protocol: {predictor: array of 5 errors in cells}}``.
    """
    lines = []
    for protocol, curves in errors.items():
        if first not in curves or second not in curves:
            continue
        a, b = np.asarray(curves[first]), np.asarray(curves[second])
        lead = a - b
        lines.append(f"* {protocol[0].upper()}{protocol[1:]}: {second} misses by "
                     f"{_n(b[0])} cells one step ahead and {_n(b[-1])} five steps ahead; "
                     f"{first} by {_n(a[0])} and {_n(a[-1])}. {second}'s lead is "
                     f"{'largest' if np.argmax(lead) == len(lead) - 1 else 'not largest'} "
                     f"five steps out ({_n(lead[-1])} cells).")
    return "\n".join(lines)


def _oracle_p(name: str) -> float | None:
    match = re.search(r"p=([0-9.]+)", name)
    return float(match.group(1)) if match else None


def quality_vs_navigation(quality: pd.DataFrame, n_episodes: int,
                          left_out=("D* Lite + Baseline",)) -> str:
    """Notebook 05: the noisy oracle's collisions and delay against its hit
    rate, and where the real predictors fall on the same axis.

    ``quality``: one row per method (index), rows ``noisy oracle p=...`` and
    ``D* Lite + ...``, with ``hit rate``, ``false alarms``, ``delay (%)`` and
    ``MRP`` columns.  ``n_episodes``: how many episodes the counts are over;
    the paper's counts are over 1000 (Table I), so the oracle's are scaled to
    1000 episodes before they are compared.
    """
    p = pd.Series({name: _oracle_p(name) for name in quality.index}).dropna()
    oracle = quality.loc[p.index].assign(p=p).sort_values("p")
    real = quality.drop(index=p.index)
    shown = real.drop(index=[n for n in left_out if n in real.index])
    mrp = oracle["MRP"].astype(float).to_numpy()
    delay = oracle["delay (%)"].astype(float).to_numpy()
    steady = "at every step of p" if (np.diff(mrp) <= 0).all() else "overall, not at every step"
    lines = [f"The oracle's MRP goes from {_n(mrp[0])} at p = {_n(oracle['p'].iloc[0])} to "
             f"{_n(mrp[-1])} at p = {_n(oracle['p'].iloc[-1])} "
             f"({'falling ' + steady if mrp[-1] < mrp[0] else 'not falling'}), while its delay "
             f"stays within {_span(delay)}%."]
    if len(shown):
        hits = shown["hit rate"].astype(float)
        order = np.argsort(oracle["hit rate"].astype(float).to_numpy())
        curve_hit = oracle["hit rate"].astype(float).to_numpy()[order]
        at_mrp = np.interp(hits, curve_hit, mrp[order])
        at_delay = np.interp(hits, curve_hit, delay[order])
        ratio = shown["delay (%)"].astype(float).to_numpy() / at_delay
        lines.append(
            f"The real predictors warn about {_span(hits, _pct)} of the next-step cells, where "
            f"the oracle causes about {_span(at_mrp)} MRP; they cause "
            f"{_span(shown['MRP'].astype(float))}, with {_span(ratio, lambda r: _n(r, 2))} "
            f"times its delay there, and {_span(shown['false alarms'].astype(float), _pct)} of "
            "the cells they mark are empty (false alarms, which the oracle never raises).")
    needs = []
    per_1000 = oracle["MRP"].astype(float) * 1000 / n_episodes
    for row in ("RFR", "Behavior-CNN"):
        paper_mrp = paper.TABLE_I[row]["MRP"]
        enough = oracle[per_1000 <= paper_mrp]
        needs.append((f"p = {_n(enough['p'].iloc[0])}" if len(enough) else "more than any p "
                      "of the sweep") + f" for the paper's {row} row (MRP {paper_mrp})")
    scaled = "" if n_episodes == 1000 else (f"; the oracle's counts over {plural(n_episodes)} "
                                            "scaled to 1000")
    lines.append(f"To collide as rarely as the paper's learned rows (MRP over 1000 episodes"
                 f"{scaled}), the oracle needs {' and '.join(needs)}.")
    for name in left_out:
        if name in real.index:
            r = real.loc[name]
            lines.append(f"{name.removeprefix('D* Lite + ')} is left out of the figure: it warns "
                         f"about {_pct(float(r['hit rate']))} of the occupied cells, but "
                         f"{_pct(float(r['false alarms']))} of the cells it marks are empty "
                         f"(delay {_n(r['delay (%)'])}%, MRP {_n(r['MRP'])}; its row is in "
                         "the table).")
    return "\n\n".join(lines)


def horizon(table: pd.DataFrame) -> str:
    """Notebook 05: what the horizon of the prediction changes, per predictor,
    from the shortest horizon to the longest.

    ``table``: columns ``predictor``, ``horizon``, ``delay (%)``, ``MRP``, ``held``.
    """
    lines = []
    for name, rows in table.groupby("predictor", sort=False):
        rows = rows.sort_values("horizon")
        first, last = rows.iloc[0], rows.iloc[-1]
        h = f"horizon {int(first['horizon'])} to {int(last['horizon'])}"
        d = _trend(float(first["delay (%)"]), float(last["delay (%)"]), "%")
        m = _trend(float(first["MRP"]), float(last["MRP"]))
        w = _trend(float(first["held"]), float(last["held"]))
        lines.append(f"* **{name}**, from {h}: the delay {d}, MRP {m}, and held (steps of a "
                     f"collision going on, the robot waiting among people) {w}.")
    return "\n".join(lines)


def learning_curve(log: pd.DataFrame, snapshot: int, stats=("SP", "MRP", "delay (%)")) -> str:
    """Notebook 04: what the longer Grid-SA-CADRL training bought on the validation set.

    ``log``: the training log (``episodes`` and the validation columns), one
    row per validation; ``snapshot``: the paper's budget.  For each statistic,
    its value at the snapshot and at the end, and the range over the second
    half of the run: a range as wide as the change says the curve has not
    settled.
    """
    log = log.sort_values("episodes")
    at = log[log["episodes"] >= snapshot].iloc[0]
    end = log.iloc[-1]
    late = log[log["episodes"] >= log["episodes"].max() / 2]
    parts = []
    for stat in stats:
        unit = "%" if "%" in stat else ""
        name = stat.split(" ")[0]
        values = late[stat].astype(float).to_numpy()
        spread = float(values.max() - values.min())
        change = abs(float(end[stat]) - float(at[stat]))
        settled = "levels off" if spread < max(change, 1e-9) else "has not settled"
        parts.append(f"validation {name} {_trend(float(at[stat]), float(end[stat]), unit)} "
                     f"(from {_n(log['episodes'].max() / 2, 4)} episodes on it ranges "
                     f"{_span(values)}{unit}: it {settled})")
    return (f"From {_n(at['episodes'], 4)} training episodes to {_n(end['episodes'], 4)}, "
            + "; ".join(parts) + ".")


def seed_learning_curves(logs: dict, stopped: dict, paper_budget: int,
                         stats=("MRP", "delay (%)")) -> str:
    """Notebook 04: where each seed's Grid-SA-CADRL training stopped, and what
    training beyond the paper's budget changed on the validation set.

    ``logs``: seed -> training log (``episodes`` and the validation columns);
    ``stopped``: seed -> ``{"episodes", "reason", "converged"}``.
    """
    settled = [s for s, v in stopped.items() if v["converged"]]
    where = ", ".join(f"seed {s} at {_n(v['episodes'], 5)} episodes ({v['reason']})"
                      for s, v in stopped.items())
    parts = []
    for stat in stats:
        at, end = [], []
        for log in logs.values():
            log = log.sort_values("episodes")
            at.append(float(log[log["episodes"] >= paper_budget].iloc[0][stat]))
            end.append(float(log.iloc[-1][stat]))
        unit = "%" if "%" in stat else ""
        parts.append(f"validation {stat.split(' ')[0]} {_span(at)}{unit} at the paper's "
                     f"budget against {_span(end)}{unit} where training stopped")
    verdict = (f"{len(settled)} of {len(stopped)} seeds met the stopping rule"
               if stopped else "no seed was trained")
    return f"{verdict}: {where}. Over the seeds, " + "; ".join(parts) + "."


def grid_claim(rl: pd.DataFrame, labels, forest: pd.Series, max_delay: float = 5.0) -> str:
    """Notebook 04 and 05: does Grid-SA-CADRL make fewer MRP collisions than
    D* Lite + RandomForest at no more than ``max_delay`` percent delay (the
    paper's claim), seed by seed?

    ``rl``: summaries by policy label; ``labels``: the seeds' rows to judge;
    ``forest``: D* Lite + RandomForest's summary on the same episodes.
    """
    labels = list(labels)
    held = [lab for lab in labels if rl.loc[lab, "MRP"] < forest["MRP"]
            and rl.loc[lab, "delay (%)"] <= max_delay]
    mrp = _span(rl.loc[labels, "MRP"].astype(float))
    delay = _span(rl.loc[labels, "delay (%)"].astype(float))
    verdict = ("holds for every seed" if len(held) == len(labels) else
               "holds for no seed" if not held else
               f"holds for {len(held)} of {len(labels)} seeds")
    return (f"Grid-SA-CADRL ({len(labels)} seeds): MRP {mrp} at {delay}% delay; D* Lite + "
            f"RandomForest: MRP {_n(forest['MRP'])} at {_n(forest['delay (%)'])}% delay. The "
            f"paper's claim (fewer MRP collisions at no more than {_n(max_delay)}% delay) "
            f"{verdict} here.")


def rl_goal(table: pd.DataFrame, labels, forest: pd.Series, name: str = "Ego-grid PPO") -> str:
    """Notebook 04: does an RL robot beyond the paper make fewer MRP collisions than
    D* Lite + RandomForest at no more delay, seed by seed?

    ``table``: summaries by policy label; ``labels``: its seeds' rows;
    ``forest``: D* Lite + RandomForest's summary on the same episodes.
    """
    labels = list(labels)
    reached = [lab for lab in labels if table.loc[lab, "MRP"] < forest["MRP"]
               and table.loc[lab, "delay (%)"] <= forest["delay (%)"]]
    verdict = ("reached by every seed" if len(reached) == len(labels) else
               "reached by no seed" if not reached else
               f"reached by {len(reached)} of {len(labels)} seeds")
    return (f"{name} ({len(labels)} seed{'s' if len(labels) > 1 else ''}): MRP "
            f"{_span(table.loc[labels, 'MRP'].astype(float))} at "
            f"{_span(table.loc[labels, 'delay (%)'].astype(float))}% delay, against D* Lite + "
            f"RandomForest's MRP {_n(forest['MRP'])} at {_n(forest['delay (%)'])}% delay. The "
            f"goal (fewer MRP collisions at no more delay) is {verdict}.")
