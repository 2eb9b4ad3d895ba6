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

from crowdnav import frontier, paper
from crowdnav.authors.robots import PAPER_ROBOTS
from crowdnav.plotting import format_number, style

__all__ = ["error_by_horizon", "forest_subset", "grid_claim", "horizon", "learning_curve",
           "prediction_errors", "quality_vs_navigation", "readable", "residual_goal",
           "residual_seeds",
           "rl_goal", "seed_learning_curves", "stopping_rules"]


def _n(value, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return "n/a"
    return str(format_number(float(value), digits))


def plural(n: int, noun: str = "episode") -> str:
    """``1 episode``, ``2 episodes``: a count with its noun in agreement."""
    n = int(n)
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"


def labelled(frame: pd.DataFrame) -> pd.DataFrame:
    """``frame`` with its row labels (every index level) as :func:`label` shows them."""
    return frame.rename(index=LABELS)


LABELS = style.LABELS
label = style.label  # the row labels a reader sees, shared with the figures

SMOKE = "too few episodes to tell (a smoke run)"
"""What a generated sentence says instead of a verdict when its episodes are fewer than
the paper's (:func:`is_paper_scale`)."""


def _tell(what: str = "") -> str:
    """:data:`SMOKE`, with what cannot be told: ``too few episodes to tell whether ...
    (a smoke run)``."""
    return f"too few episodes to tell{' ' + what if what else ''} (a smoke run)"


def _few(n) -> bool:
    """Whether ``n`` episodes are too few for a verdict (a smoke run); unknown: not."""
    try:
        return n is not None and np.isfinite(float(n)) and not is_paper_scale(int(n))
    except (TypeError, ValueError):
        return False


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


def forest_subset(table: pd.DataFrame, paired: dict | None = None) -> str:
    """Notebook 03: the validation error of the forest fitted on every
    training window against the one fitted on the tuning subset.

    ``table``: index ``"all training windows"``, ``"tuning subset only"``,
    one column of NMSE values.  ``paired``: :func:`crowdnav.stats.compare_samples` of
    the subset forest's per-window NMSE (``a``) against the full one's (``b``) on the
    same validation windows; a change is stated only where its interval excludes zero,
    and without it none is.
    """
    column = table.columns[0]
    full, subset = (float(table.loc[k, column]) for k in ("all training windows",
                                                            "tuning subset only"))
    numbers = f"{_n(subset)} with the subset, {_n(full)} with every window"
    if paired is None:
        return (f"The validation NMSE is {numbers}; without a paired test on the same "
                "windows the two are not compared here.")
    interval = (f"difference {_signed(paired['difference'])} [{_signed(paired['low'])}, "
                f"{_signed(paired['high'])}], paired over the same validation windows")
    if not paired["differs"]:
        return (f"Fitting on every training window instead of the tuning subset: the "
                f"validation NMSE cannot be told apart ({numbers}; {interval}).")
    verb = "lowers" if paired["difference"] < 0 else "raises"
    return (f"Fitting on every training window instead of the tuning subset {verb} the "
            f"validation NMSE ({numbers}; {interval}).")


ORDER_KEY = ("* \"<\": the NMSE on its left is lower, paired over the same test windows "
             "(the 95% interval of the difference excludes zero); \"≈\": the two cannot be "
             "told apart by that test.")
"""What the signs of a ranking of :func:`prediction_errors` mean."""

UNPAIRED_ORDER = ("* The order above compares the point values only: without a paired test "
                  "on the same windows it says no NMSE is lower beyond chance.")


def _of(name: str) -> str:
    """``name``'s, or ``that of name`` for a label that ends in parentheses (``that of
    Baseline (constant position)``, not ``Baseline (constant position)'s``)."""
    return f"that of {name}" if name.endswith(")") else f"{name}'s"


def _ordered(values: pd.Series, paired: dict | None = None) -> tuple[str, bool]:
    """``values`` (predictor -> error) from the smallest to the largest, each neighbour
    joined by "<" where ``paired[(lower, higher)]`` (:func:`crowdnav.stats.compare_samples`)
    excludes zero, "≈" where it does not and "," where no test was run; and whether every
    neighbour was tested."""
    ranked = values.sort_values()
    names = list(ranked.index)
    said, tested = f"{label(names[0])} {_n(ranked.iloc[0])}", True
    for lower, higher in zip(names, names[1:]):
        test = (paired or {}).get((lower, higher)) or (paired or {}).get((higher, lower))
        tested &= test is not None
        sign = ", " if test is None else " < " if test["differs"] else " ≈ "
        said += f"{sign}{label(higher)} {_n(ranked[higher])}"
    return said, tested


def prediction_errors(errors: pd.DataFrame, smoke: bool = False,
                      paired: dict | None = None) -> str:
    """Notebook 03, section V-A of the paper: the predictors ranked on each
    protocol, the forest beside the paper's "0.27" and the authors' skill score.

    ``errors``: columns ``protocol``, ``predictor``, ``NMSE (paper formula)``,
    ``skill score``, as :func:`crowdnav.metrics.evaluate_predictors` makes them.
    ``smoke``: a smoke run's few windows and small forests are not compared with the
    paper's or the authors' numbers; the sentence says so instead.  ``paired``:
    protocol -> ``{(a, b): compare_samples}`` of neighbours in the ranking
    (:func:`crowdnav.stats.neighbours`); an order is stated ("<") only where that test
    excludes zero, and without it the ranking says it compares point values only.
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
        said = ' and '.join(_n(s) for s in skills)
        lines.append(
            f"* **The forest** scores {by_formula} by the paper's formula; its skill score is "
            f"{said}. A smoke run (few windows, small forests): not compared with the paper's "
            "0.27 or the authors' skill score." if smoke else
            f"* **The forest** scores {by_formula} by the paper's formula, against the "
            f"paper's 0.27; its skill score ({said}) is {side} the authors' {authors}.")
    every_pair = True
    for p in protocols:
        order, tested = _ordered(nmse[p].drop(index="Perfect", errors="ignore"),
                                 (paired or {}).get(p))
        every_pair &= tested
        lines.append(f"* **{p[0].upper()}{p[1:]}**, from the smallest NMSE to the largest: "
                     f"{order}.")
    lines.append(UNPAIRED_ORDER if not paired else ORDER_KEY if every_pair else
                 ORDER_KEY[:-1] + "; \",\": no paired test, the point values only.")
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


def sweep_pairs(quality: pd.DataFrame, left_out=("D* Lite + Baseline",)) -> list:
    """The prediction sweep's paired comparisons (notebook 05): each noisy oracle against
    the next larger ``p``, and each real predictor (but ``left_out``) against the oracle
    whose hit rate is nearest its own: the same episodes, so
    :func:`crowdnav.stats.compare_pairs` pairs them."""
    p = pd.Series({name: _oracle_p(name) for name in quality.index}).dropna().sort_values()
    pairs = list(zip(p.index[:-1], p.index[1:]))
    hits = quality.loc[p.index, "hit rate"].astype(float)
    for name in quality.index.difference(p.index, sort=False):
        if name in left_out or not np.isfinite(float(quality.loc[name, "hit rate"])):
            continue
        nearest = (hits - float(quality.loc[name, "hit rate"])).abs().idxmin()
        pairs.append((nearest, name))
    return pairs


def quality_vs_navigation(quality: pd.DataFrame, n_episodes: int,
                          left_out=("D* Lite + Baseline",), paper_scale: bool = True,
                          paired: pd.DataFrame | None = None) -> str:
    """Notebook 05: the noisy oracle's collisions and delay against its hit
    rate, and where the real predictors fall on the same axis.

    ``quality``: one row per method (index), rows ``noisy oracle p=...`` and
    ``D* Lite + ...``, with ``hit rate``, ``false alarms``, ``delay (%)`` and
    ``MRP`` columns.  ``n_episodes``: how many episodes the counts are over;
    the paper's counts are over 1000 (Table I), so the oracle's are scaled to
    1000 episodes before they are compared.  ``paper_scale``: False at smoke
    scale, where a few episodes are not comparable with the paper's and the
    comparison is left out.  ``paired``: :func:`crowdnav.stats.compare_pairs` of
    :func:`sweep_pairs`; with it, the oracle's MRP is said to fall between two ``p`` only
    where the paired interval excludes zero, and each real predictor is compared with the
    oracle nearest its hit rate.
    """
    p = pd.Series({name: _oracle_p(name) for name in quality.index}).dropna()
    oracle = quality.loc[p.index].assign(p=p).sort_values("p")
    real = quality.drop(index=p.index)
    shown = real.drop(index=[n for n in left_out if n in real.index])
    mrp = oracle["MRP"].astype(float).to_numpy()
    delay = oracle["delay (%)"].astype(float).to_numpy()
    steady = "at every step of p" if (np.diff(mrp) <= 0).all() else "overall, not at every step"
    if paired is not None and len(paired):
        steps = paired[paired["a"].isin(oracle.index) & paired["b"].isin(oracle.index)
                       & (paired["statistic"] == "MRP")]
        fell = int((steps["differs"].astype(bool) & (steps["difference"] < 0)).sum())
        few = len(steps) and _few(steps["episodes"].iloc[0])
        steady = (f"overall; on {plural(steps['episodes'].iloc[0])}, a smoke run, too few "
                  "episodes to tell by the paired test at which steps of p" if few else
                  f"beyond chance at every one of the {len(steps)} steps of p, by the paired "
                  "test" if fell == len(steps) else
                  f"overall, but at no step of p beyond chance by the paired test "
                  f"({len(steps)} steps)" if fell == 0 else
                  f"beyond chance at {fell} of the {len(steps)} steps of p, by the paired test; "
                  "at the others the neighbouring p cannot be told apart")
    lines = [f"The oracle's MRP goes from {_n(mrp[0])} at p = {_n(oracle['p'].iloc[0])} to "
             f"{_n(mrp[-1])} at p = {_n(oracle['p'].iloc[-1])} "
             f"({'falling ' + steady if mrp[-1] < mrp[0] else 'not falling'}), while its "
             f"delay stays within {_span(delay)}%."]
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
    if paired is not None and len(paired):
        against = paired[paired["a"].isin(oracle.index) & ~paired["b"].isin(oracle.index)]
        if len(against) and _few(against["episodes"].min()):
            lines.append(f"Each real predictor paired with the oracle nearest its hit rate, on "
                         f"{plural(against['episodes'].min())}: {_tell()}; the intervals are "
                         "in figures/05_prediction_sweep_paired.csv.")
            against = against.iloc[:0]
        for _, rows in against.groupby(["a", "b"], sort=False):
            lines.append("Paired with the oracle nearest its hit rate: "
                         + "; ".join(compared(r) for _, r in rows.iterrows()) + ".")
    needs = []
    if not paper_scale:
        lines.append("The paper's rows are not compared at this scale: a few episodes are not "
                     "comparable with its 1000.")
    per_1000 = oracle["MRP"].astype(float) * 1000 / n_episodes
    # The paper's RFR and Behavior-CNN rows were noisy oracles themselves (the
    # authors' bully robots), run under the authors' protocol, not this one.
    bullies = {r.paper_row: r.keep for r in PAPER_ROBOTS.values() if r.kind == "bully"}
    for row, keep in bullies.items():
        paper_mrp = paper.TABLE_I[row]["MRP"]
        enough = oracle[per_1000 <= paper_mrp]
        needs.append((f"p = {_n(enough['p'].iloc[0])}" if len(enough) else "more than any p "
                      "of the sweep") + f" to cause no more than the paper's {row} row (MRP "
                     f"{paper_mrp}, the authors' oracle of p = {_n(keep)})")
    scaled = "" if n_episodes == 1000 else (f"; the oracle's counts over {plural(n_episodes)} "
                                            "scaled to 1000")
    if paper_scale:
        lines.append(f"The paper's {' and '.join(bullies)} rows are noisy oracles too, run under "
                     "the authors' protocol (their 975 episodes, obstacles in the robot's "
                     "8-neighbourhood one step ahead, their collision count). Under this "
                     "notebook's (the held-out episodes, horizon 5, crowdnav's collision rule; "
                     f"MRP over 1000 episodes{scaled}) the oracle needs {' and '.join(needs)}.")
    for name in left_out:
        if name in real.index:
            r = real.loc[name]
            lines.append(f"{_short(name)} is left out of the figure: it warns "
                         f"about {_pct(float(r['hit rate']))} of the occupied cells, but "
                         f"{_pct(float(r['false alarms']))} of the cells it marks are empty "
                         f"(delay {_n(r['delay (%)'])}%, MRP {_n(r['MRP'])}; its row is in "
                         "the table).")
    return "\n\n".join(lines)


def _paired_trend(before, after, row, unit: str = "") -> str:
    """:func:`_trend`, said only when the paired interval (a row of
    :func:`crowdnav.stats.compare`) excludes zero."""
    if row is None:
        return _trend(before, after, unit)
    if not (np.isfinite(before) and np.isfinite(after)):
        return _trend(before, after, unit)
    points = " points" if unit == "%" else ""  # a difference of percentages
    # A count's bounds are whole numbers (a percentile falls between two counts).
    bound = _signed if unit else (lambda v: _whole(v) if np.isfinite(v) else "n/a")
    # The point difference beside its interval (paired: over the episodes both finished).
    point = bound(row["difference"]) if "difference" in row else None
    interval = (f"{point}{points} [{bound(row['low'])}, {bound(row['high'])}]" if point
                else f"[{bound(row['low'])}, {bound(row['high'])}]{points}")
    if _few(row.get("episodes")):  # no verdict: the caller says why, once
        return f"goes from {_n(before)}{unit} to {_n(after)}{unit} (difference {interval})"
    if not bool(row["differs"]):
        return (f"cannot be told apart ({_n(before)}{unit} and {_n(after)}{unit}, "
                f"difference {interval})")
    return f"{_trend(before, after, unit)} (difference {interval})"


def horizon(table: pd.DataFrame, changes: dict | None = None) -> str:
    """Notebook 05: what the horizon of the prediction changes, per predictor,
    from the shortest horizon to the longest.

    ``table``: columns ``predictor``, ``horizon``, ``delay (%)``, ``MRP``, ``held``.
    ``changes``: predictor -> :func:`crowdnav.stats.compare` of its shortest horizon's
    records against its longest's (the same episodes, paired); a change is stated only
    where that interval excludes zero.  Without it the values are compared as they are.
    """
    lines = []
    for name, rows in table.groupby("predictor", sort=False):
        rows = rows.sort_values("horizon")
        first, last = rows.iloc[0], rows.iloc[-1]
        paired = (changes or {}).get(name)
        said = {stat: _paired_trend(float(first[stat]), float(last[stat]),
                                    paired.loc[stat] if paired is not None
                                    and stat in paired.index else None, unit)
                for stat, unit in (("delay (%)", "%"), ("MRP", ""), ("held", ""))}
        h = f"horizon {int(first['horizon'])} to {int(last['horizon'])}"
        lines.append(f"* **{name}**, from {h}: the delay {said['delay (%)']}, MRP "
                     f"{said['MRP']}, and held (steps of a collision going on, the robot "
                     f"waiting among people) {said['held']}.")
    few = [int(c["episodes"].iloc[0]) for c in (changes or {}).values()
           if "episodes" in c and _few(c["episodes"].iloc[0])]
    if few:
        lines.append(f"* On {plural(min(few))}: {_tell('which of these changes is beyond chance')}"
                     "; the paired intervals are given.")
    elif changes:
        lines.append("* Each change is stated only where the paired bootstrap interval of the "
                     "difference (the same episodes at both horizons) excludes zero.")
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
    verdict = (f"{len(settled)} of {len(stopped)} seeds met their stopping rule"
               if stopped else "no seed was trained")
    rules = stopping_rules(stopped)
    return (f"{verdict}: {where}. Over the seeds, " + "; ".join(parts) + "."
            + (f" {rules}" if rules else ""))


def stopping_rules(stopped: dict) -> str:
    """Which rule each seed was trained under, in a sentence (a run stopped by its cap
    says the rule it was trained to): ``stopped``'s ``"trained under"``
    (:func:`crowdnav.pinned.stopping_rule`, read from ``models/MANIFEST``); empty
    when no seed says (a retrained run, stopped by this run's budget)."""
    by = {}
    for seed, where in stopped.items():
        if "trained under" in where:
            by.setdefault(where["trained under"], []).append(seed)
    return " ".join(f"S{_seed_list(seeds)[1:]} {'was' if len(seeds) == 1 else 'were'} "
                    f"trained under {rule}." for rule, seeds in by.items())


def _seed_list(seeds) -> str:
    """``"seed 0"``, ``"seeds 0 and 1"``, ``"seeds 0, 1 and 2"``."""
    names = [str(s) for s in seeds]
    if len(names) == 1:
        return f"seed {names[0]}"
    return f"seeds {', '.join(names[:-1])} and {names[-1]}"


def _training(labels) -> str:
    """The training the seeds' rows rest on, read from their labels
    (:func:`crowdnav.pinned.pinned_robots`: ``"<robot>, <training>, seed <k>"``):
    ``", converged at 9001-15001 episodes"``, ``", 2 of 3 converged"``, or the
    label's own words (the paper's budget, a retrained run); empty when the labels
    do not say."""
    parts = [lab.split(", ") for lab in labels]
    middles = [", ".join(p[1:-1]) for p in parts if len(p) > 2 and p[-1].startswith("seed ")]
    if len(middles) != len(labels):
        return ""
    converged = [re.fullmatch(r"converged at (\d+) episodes", m) for m in middles]
    if all(converged):
        episodes = [float(m[1]) for m in converged]
        return f", converged at {_span(episodes, lambda v: f'{v:.0f}')} episodes"
    if any(m.startswith(("converged", "NOT converged")) for m in middles):
        return f", {sum(m is not None for m in converged)} of {len(middles)} converged"
    return ", " + "; ".join(dict.fromkeys(middles))


def _against_forest(table: pd.DataFrame, labels, forest: pd.Series, max_delay: float):
    """Seed rows with fewer MRP than ``forest`` at no more than ``max_delay``
    percent delay: the verdict in words, and the seeds' MRP and delay spans."""
    labels = list(labels)
    held = [lab for lab in labels if table.loc[lab, "MRP"] < forest["MRP"]
            and table.loc[lab, "delay (%)"] <= max_delay]
    verdict = ("every seed" if len(held) == len(labels) else "no seed" if not held
               else f"{len(held)} of {len(labels)} seeds")
    seeds = f"{len(labels)} seed{'s' if len(labels) > 1 else ''}{_training(labels)}"
    return (verdict, seeds, _span(table.loc[labels, "MRP"].astype(float)),
            _span(table.loc[labels, "delay (%)"].astype(float)))


def grid_claim(rl: pd.DataFrame, labels, forest: pd.Series, max_delay: float = 5.0) -> str:
    """Notebook 04 and 05: does Grid-SA-CADRL make fewer MRP collisions than
    D* Lite + RandomForest at no more than ``max_delay`` percent delay (the
    paper's claim), seed by seed?

    ``rl``: summaries by policy label; ``labels``: the seeds' rows to judge;
    ``forest``: D* Lite + RandomForest's summary on the same episodes.
    """
    _, seeds, mrp, delay = _against_forest(rl, labels, forest, max_delay)
    return (f"Grid-SA-CADRL ({seeds}): MRP {mrp} at {delay}% delay; D* Lite + RandomForest: "
            f"MRP {_n(forest['MRP'])} at {_n(forest['delay (%)'])}% delay. The paper's claim "
            f"(fewer MRP collisions than the forest; crowdnav's bound: at most "
            f"{_n(max_delay)}% delay) needs crowdnav's paired test on the same episodes; "
            "without one it is not judged here.")


def rl_goal(table: pd.DataFrame, labels, forest: pd.Series, name: str = "Ego-grid PPO") -> str:
    """Notebook 06: does an RL robot beyond the paper make fewer MRP collisions than
    D* Lite + RandomForest at no more delay, seed by seed?

    ``table``: summaries by policy label; ``labels``: its seeds' rows;
    ``forest``: D* Lite + RandomForest's summary on the same episodes.
    """
    _, seeds, mrp, delay = _against_forest(table, labels, forest, float(forest["delay (%)"]))
    return (f"{name} ({seeds}): MRP {mrp} at {delay}% delay, against D* Lite + RandomForest's "
            f"MRP {_n(forest['MRP'])} at {_n(forest['delay (%)'])}% delay. Whether it reaches "
            "its goal (fewer MRP collisions at no more delay) is judged by the paired test "
            "under \"What we found\".")


def rl_goal_paired(comparisons: pd.DataFrame, labels, table: pd.DataFrame,
                   name: str = "Ego-grid PPO", forest: str = "D* Lite + RandomForest") -> str:
    """Notebook 06: :func:`rl_goal` by the paired test: a seed reaches the goal when its
    MRP lies below the forest's and its delay not above it, each by the paired interval
    of the difference on the same episodes.

    ``comparisons``: :func:`crowdnav.stats.compare_pairs` rows (``a`` the forest, ``b``
    each seed's row) with ``MRP`` and ``delay (%)``; ``table``: MRP and delay by method
    (the forest's row named ``forest``).
    """
    labels = list(labels)
    seeds = f"{plural(len(labels), 'seed')}{_training(labels)}"
    mrp = _span(table.loc[labels, "MRP"].astype(float))
    delay = _span(table.loc[labels, "delay (%)"].astype(float))
    f = table.loc[forest]
    head = (f"{name} ({seeds}): MRP {mrp} at {delay}% delay, against {forest}'s MRP "
            f"{_n(f['MRP'])} at {_n(f['delay (%)'])}% delay.")
    rows = comparisons[(comparisons["a"] == forest) & comparisons["b"].isin(labels)]
    n = rows["episodes"].min() if "episodes" in rows and len(rows) else None
    if _few(n):
        return f"{head} On {plural(n)}: {_tell('whether it reaches its goal')}."
    reached, why = [], {"more": 0, "apart": 0, "slower": 0, "untold": 0}
    for lab in labels:
        mine = rows[rows["b"] == lab].set_index("statistic")
        m, d = mine.loc["MRP"], mine.loc["delay (%)"]
        if not bool(m["differs"]):
            why["apart"] += 1
        elif m["difference"] > 0:
            why["more"] += 1
        elif d["low"] > 0:
            why["slower"] += 1
        elif d["high"] > 0:  # the interval holds zero: not shown to be no more
            why["untold"] += 1
        else:
            reached.append(lab)
    verdict = ("every seed" if len(reached) == len(labels) else "no seed" if not reached
               else f"{len(reached)} of {len(labels)} seeds")
    said = [f"{k} {text}" for k, text in (
        (why["more"], "with more MRP than the forest"),
        (why["apart"], "whose MRP cannot be told apart from the forest's"),
        (why["slower"], "with fewer MRP but more delay"),
        (why["untold"], "with fewer MRP and a delay that cannot be told apart")) if k]
    return (f"{head} By the paired test on the same episodes, the goal (fewer MRP, and no more "
            f"delay: the paired interval of the delay difference at or below 0) is reached by "
            f"{verdict}" + (f" ({'; '.join(said)})" if said else "") + ".")


# --------------------------------------------------------------------------
# The frame of every notebook: its scale at the top, its findings at the end.

PAPER_EPISODES = 1000
"""Table I's episode count (paper, section V-B), against which a run's scale
is judged."""


AUTHORS_EPISODES = 975
"""The episodes of the authors' own evaluation (``gen_paths.npy``: their 1000 less the
25 they removed by hand), on which the paper's Table I was computed."""


def is_paper_scale(n_episodes: int) -> bool:
    """Whether a run of ``n_episodes`` is at the paper's scale, so that its counts can
    stand beside Table I's: as many episodes as the authors' own evaluation ran."""
    return int(n_episodes) >= AUTHORS_EPISODES


def _in_words(value) -> str:
    """A banner's value as a reader writes it: ``[1, 5, 20]`` as ``1, 5 or 20``,
    ``{"filters": 64}`` as ``filters 64``."""
    if isinstance(value, dict):
        return ", ".join(f"{k} {_in_words(v)}" for k, v in value.items())
    if isinstance(value, (list, tuple)):
        words = [_in_words(v) for v in value]
        return " or ".join([", ".join(words[:-1]), words[-1]] if len(words) > 1 else words)
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return _n(value, 6)
    return str(value)


def scale_banner(smoke: bool, sizes: dict | None = None, scaled: bool = True) -> str:
    """The line an executed notebook opens with: which scale it ran at.

    Parameters
    ----------
    smoke : bool
        The notebook's ``smoke`` parameter.
    sizes : dict, optional
        ``{what: how many}`` this run used (episodes, windows, resamples, ...);
        a list reads as its choices (``20 or 40``), a dict as ``name value``
        pairs (a search grid), so that no Python repr reaches the reader.
    scaled : bool, default True
        False for a notebook that nothing of ``smoke`` changes (no model trained, no
        episode run): its smoke copy has the full run's numbers and says so.
    """
    used = "; ".join(f"{k}: {_in_words(v)}" for k, v in (sizes or {}).items())
    used = f" This run: {used}." if used else ""
    if smoke and not scaled:
        return ("> **Smoke run.** This copy was executed with `smoke=True`, but this notebook "
                "trains no model and runs no episode: nothing in it is scaled down, and its "
                f"numbers are a full run's.{used}")
    if smoke:
        return ("> **Smoke run.** This copy was executed at smoke scale (`smoke=True`), the "
                "fast configuration that checks the code end to end: where a notebook trains "
                "models or runs episodes, it uses few of them. Its numbers are not at the "
                "paper's scale: they are not comparable with the paper's and are not compared "
                f"with them here.{used}")
    return f"> **Full run** at the scale of the paper.{used}"


def budget_label(name: str, n_episodes: int, paper_budget: int = PAPER_EPISODES) -> str:
    """A trained model's row label from its configuration: ``name, N episodes``,
    with "(the paper's budget)" only when ``N`` is the paper's."""
    label = f"{name}, {int(n_episodes)} episodes"
    return label + " (the paper's budget)" if int(n_episodes) == paper_budget else label


def bullets(lines) -> str:
    """Markdown bullets, one per finding."""
    return "\n".join(f"* {line}" for line in lines)


def data(counts: pd.DataFrame, sweep: pd.DataFrame, splits: pd.DataFrame,
         min_visitors: int = 5) -> str:
    """Notebook 01, "What we found": the counts beside the paper, the walkable
    mask and the splits.

    ``counts``: :func:`crowdnav.stats.dataset_counts`; ``sweep``:
    :func:`crowdnav.stats.walkable_sweep`; ``splits``: the split sizes table
    (rows ``train, val, test``; a ``time split (steps)`` column of ``a-b``).
    """
    c = counts.set_index("quantity")
    kept = c.loc["kept with >= 10 points"]
    step_x, step_y = (c.loc[f"mean step {a} (px)"] for a in ("dx", "dy"))
    sweep = sweep.set_index("min_visitors")
    cells = sweep["walkable cells"].astype(float)
    chosen = sweep.loc[min_visitors]
    first, last = (int(v) for v in str(splits.loc["test", "time split (steps)"]).split("-"))
    lines = [
        f"{_n(c.loc['trajectories', 'crowdnav'], 6)} trajectories, "
        f"{_n(kept['crowdnav'], 6)} with at least 10 points (the paper: "
        f"{_n(kept['paper'], 6)}).",
        f"A pedestrian moves {_n(step_x['crowdnav'])} px across and "
        f"{_n(step_y['crowdnav'])} px up or down per step on average (the paper: "
        f"{_n(step_x['paper'])} by {_n(step_y['paper'])}), "
        "along each image axis apart: each under one 30 px cell, and smaller still far from "
        "the camera. The step's length, both axes at once, is longer: notebook 02 measures it.",
        f"With `min_visitors` = {min_visitors}, {_n(chosen['walkable cells'], 6)} cells "
        f"({_n(chosen['walkable (%)'], 3)}% of the grid) are walkable; over the sweep the count "
        f"ranges {_n(cells.min(), 6)}-{_n(cells.max(), 6)} cells.",
        f"The time split's test part, where every navigation episode starts, covers steps "
        f"{first}-{last} ({(last - first) * 0.8 / 60:.1f} minutes) with "
        f"{_n(splits.loc['test', 'time split (trajectories)'], 6)} trajectories.",
    ]
    return bullets(lines)


def gaps_found(gaps_all: pd.DataFrame, gaps_kept: pd.DataFrame, n_interpolated: int,
               min_length: int = 10) -> str:
    """Notebook 01: why the interpolated steps are fewer than the gap table's missing
    steps.

    ``gaps_all``, ``gaps_kept``: :func:`crowdnav.stats.gap_table` of every annotated
    trajectory and of those with at least ``min_length`` points; ``n_interpolated``: the
    rows :func:`crowdnav.data.load_grand_central` filled (``interpolated.sum()``), which
    fills the gaps of the kept trajectories only.
    """
    every, kept = (int(g.set_index("gap (steps)").loc["all", "missing steps"])
                   for g in (gaps_all, gaps_kept))
    dropped = every - kept
    gaps = (int(gaps_all.set_index("gap (steps)").loc["all", "gaps"])
            - int(gaps_kept.set_index("gap (steps)").loc["all", "gaps"]))
    why = (f"the other {plural(dropped, 'missing step')} ({plural(gaps, 'gap')}) lie in "
           f"trajectories of fewer than {min_length} points, which are dropped, so nothing "
           "fills them" if dropped else "every gap lies in a kept trajectory")
    if n_interpolated == kept:
        return (f"The table counts the gaps of every annotated trajectory: {every} missing "
                f"steps. The {n_interpolated} interpolated steps are those of the "
                f"trajectories with at least {min_length} points; {why}.")
    return (f"The table counts {every} missing steps, {kept} of them in trajectories with at "
            f"least {min_length} points, and {n_interpolated} steps are interpolated.")


def split_left_out(counts: dict, n_trajectories: int) -> str:
    """Notebook 01: why the time split's parts do not add up to every trajectory.

    ``counts``: :func:`crowdnav.stats.time_split_parts` (trajectories per part, and those
    that cross a boundary between parts or run past the span's end);
    ``n_trajectories``: every trajectory the split was applied to.
    """
    in_parts = sum(counts[p] for p in ("train", "val", "test"))
    return (f"The three parts of the time split hold {in_parts} of the {n_trajectories} "
            f"trajectories. A trajectory belongs to a part only when it lies wholly inside "
            f"its window: the {counts['cross a boundary']} that cross a boundary between two "
            f"parts and the {counts['past the span']} that run past the end of the densely "
            f"annotated span (steps 0-{counts['span end'] - 1}) belong to none. They are still "
            "replayed as pedestrians in the simulator, but no model learns from them.")


def features_found(n_trajectories: int, windows_per_ped: float, n_windows: int,
                   summary: pd.DataFrame) -> str:
    """Notebook 02, "What we found", from its window counts and its feature
    summary (``DataFrame.describe().T`` of the 31 features, indexed by name)."""
    speed = summary.loc["s_mean"]
    median = float(speed["50%"])
    typical = ("about one cell per step" if 0.75 <= median <= 1.25 else
               "well under a cell per step" if median < 0.75 else "more than a cell per step")
    lines = [
        f"{_n(n_windows, 7)} windows from the {_n(n_trajectories, 6)} trajectories that yield "
        f"at least one, a median of "
        f"{_n(windows_per_ped, 4)} per pedestrian.",
        f"The mean step length is {_n(speed['mean'])} cells per step and the median "
        f"{_n(median)}: a typical window moves {typical} (the paper sized its grid by the "
        "mean step). A step shorter than a cell can still cross into the next one: "
        "how often a pedestrian stays in their cell is notebook 01's table of cells moved, not "
        "this one.",
        f"A quarter of the windows move less than {_n(speed['25%'])} cells per step and a "
        f"quarter more than {_n(speed['75%'])}: the {len(summary)} features see walkers and "
        "people standing alike, from the same five past positions.",
    ]
    return bullets(lines)


def _seeded_places(table: pd.DataFrame, best: str, best_nmse: float, protocol: str,
                   pairs: dict) -> list[str]:
    """Where each model with seeds (rows of :func:`crowdnav.training.social_gru.across_seeds`
    with ``seeds`` >= 2) stands against ``best`` (the reference, NMSE ``best_nmse``): by
    the paired test of each seed where ``pairs[model]`` holds them (``best`` as ``a``), by
    the spread of the seeds otherwise."""
    stat, lines = "NMSE (paper formula)", []
    for model, row in table.iterrows():
        if int(row["seeds"]) < 2 or model == best:
            continue
        low, high, seeds = row[f"{stat} min"], row[f"{stat} max"], int(row["seeds"])
        numbers = (f"{label(model)}, {seeds} seeds (mean [lowest, highest]): NMSE "
                   f"{_n(row[stat], 4)} [{_n(low, 4)}, {_n(high, 4)}] against "
                   f"{_of(label(best))} {_n(best_nmse, 4)}")
        tests = pairs.get(model)
        if tests:
            lower = sum(t["differs"] and t["difference"] < 0 for t in tests)
            higher = sum(t["differs"] and t["difference"] > 0 for t in tests)
            apart = len(tests) - lower - higher
            parts = [f"{what} on {k}" for what, k in (("lower", lower), ("higher", higher),
                                                       ("cannot be told apart", apart)) if k]
            where = ("lower on every seed" if lower == len(tests) else
                     "higher on every seed" if higher == len(tests) else
                     ", ".join(parts) + f" of its {plural(len(tests), 'seed')}")
            lines.append(f"{numbers}: {where}, each seed paired with it over the "
                         f"{_n(tests[0].get('windows', np.nan), 6)} test windows of the "
                         f"{protocol}.")
        else:
            where = ("every seed below it" if high < best_nmse else "every seed above it"
                     if low > best_nmse else "the seeds on both sides of it, so the two "
                     "cannot be told apart")
            lines.append(f"{numbers}: {where} (the seeds' spread; no paired test).")
    return lines


SEED_ERRORS = ("NMSE (paper formula)", "ADE (px)", "FDE (px)")
"""The errors notebook 03 gives across seeds (those of
:data:`crowdnav.training.social_gru.ERRORS`)."""


def seeds_found(table: pd.DataFrame, reference: str = "RandomForest") -> list:
    """Notebook 03: one sentence per protocol and model with seeds of an across-seeds
    table (:func:`crowdnav.training.social_gru.across_seeds`): its NMSE, ADE and FDE as
    mean [lowest, highest] over the seeds against ``reference``'s, and whether every
    seed, no seed or only some are below it, said as point values (the seeds' spread,
    not a paired test) with a pointer to the paired verdict."""
    out = []
    for protocol in table.index.get_level_values("protocol").unique():
        part = table.loc[protocol]
        if reference not in part.index:
            continue
        ref = part.loc[reference]
        for model, row in part.iterrows():
            if int(row["seeds"]) < 2:
                continue
            said = []
            for stat in SEED_ERRORS:
                d = 5 if stat.startswith("NMSE") else 1
                low, high = row[f"{stat} min"], row[f"{stat} max"]
                side = ("every seed's value below it" if high < ref[stat] else
                        "every seed's value above it" if low > ref[stat] else
                        "the seeds' values on both sides of it")
                said.append(f"{stat.split(' (')[0]} {row[stat]:.{d}f} [{low:.{d}f}, "
                            f"{high:.{d}f}] against {ref[stat]:.{d}f}, {side}")
            # Point values side by side are no test: the verdict is the paired one.
            out.append(f"**{label(model)}, {protocol}** ({int(row['seeds'])} seeds, mean "
                       f"[lowest, highest]) against {label(reference)}: "
                       + "; ".join(said) + ". These are point values, not a verdict: "
                       f"whether a seed's NMSE differs from {_of(label(reference))} is "
                       "the paired test's answer under \"What we found\" (ADE and FDE "
                       "have no paired test).")
    return out


def predictions_found(errors: pd.DataFrame, paired: dict | None = None,
                      seeded: pd.DataFrame | None = None,
                      seed_pairs: dict | None = None, reference: str = "RandomForest") -> str:
    """Notebook 03, "What we found": the best predictor of each protocol by
    the paper's formula, where the predictors with seeds stand against it, the forest
    beside constant velocity, and the paper's "0.27" as a skill score.

    ``errors``: as in :func:`prediction_errors`.  ``paired``: protocol ->
    :func:`crowdnav.stats.compare_samples` of constant velocity's per-window NMSE
    (``a``) against the forest's (``b``) on the same test windows, with ``windows``;
    the forest is said to beat constant velocity only where that interval lies below
    zero.  Without it the two are not compared.  ``seeded``: the table of the models
    with seeds, indexed ``(protocol, predictor)``
    (:func:`crowdnav.training.social_gru.across_seeds`); ``seed_pairs``: protocol ->
    model -> one :func:`~crowdnav.stats.compare_samples` per seed of ``reference``'s
    per-window NMSE (``a``) against the seed's (``b``), with ``windows``.  Without them a
    model with seeds is placed against ``reference`` by the spread of its seeds.
    """
    nmse = errors.pivot(index="predictor", columns="protocol", values="NMSE (paper formula)")
    skill = errors.pivot(index="predictor", columns="protocol", values="skill score")
    lines = []
    for p in dict.fromkeys(errors["protocol"]):
        ranked = nmse[p].drop(index="Perfect", errors="ignore").sort_values()
        lines.append(f"On the {p}, among the predictors of the error table (the paper's and "
                     f"those that learn nothing), the smallest NMSE is "
                     f"{_of(label(ranked.index[0]))}, {_n(ranked.iloc[0])}, and the largest "
                     f"{_of(label(ranked.index[-1]))}, {_n(ranked.iloc[-1])}.")
        if (seeded is not None and reference in ranked.index
                and p in seeded.index.get_level_values("protocol")):
            lines += _seeded_places(seeded.loc[p], reference, float(ranked[reference]), p,
                                    (seed_pairs or {}).get(p, {}))
    if {"RandomForest", "ConstantVelocity"} <= set(nmse.index):
        p = nmse.columns[0]
        for protocol, c in (paired or {}).items():
            interval = (f"difference {_signed(c['difference'])} [{_signed(c['low'])}, "
                        f"{_signed(c['high'])}], paired over the {_n(c['windows'], 6)} test "
                        "windows")
            numbers = f"{_n(c['b'])} against {_n(c['a'])} on the {protocol}, {interval}"
            verdict = ("beats" if c["differs"] and c["difference"] < 0 else
                       "does worse than" if c["differs"] else "cannot be told apart from")
            lines.append(f"The random forest {verdict} constant velocity, which learns nothing, "
                         f"by NMSE ({numbers}).")
        lines.append(f"The forest's skill score is {_n(skill.loc['RandomForest', p])}; the "
                     "paper's \"0.27\" is a skill score too (the authors' code), not the "
                     "formula it names.")
    return bullets(lines)


def planning_found(held_out: pd.DataFrame, replanning: pd.DataFrame) -> str:
    """Notebook 04, "What we found": the D* Lite rows on the held-out episodes
    and the cost of replanning.

    ``held_out``: :func:`crowdnav.evaluate.summarise` rows by predictor;
    ``replanning``: mean expansions per step, rows ``D* Lite (incremental)``
    and ``A* (from scratch)``.
    """
    blind = [n for n in held_out.index if n.startswith("none")]
    rows = held_out.drop(index=blind).astype(float)
    caused = (rows["SP"] + rows["MRP"]).sort_values()
    delay = rows["delay (%)"].sort_values()
    mean = replanning["mean expansions per step"].astype(float)
    ratio = mean.loc["A* (from scratch)"] / max(mean.loc["D* Lite (incremental)"], 1e-9)
    n = int(rows["episodes"].iloc[0])
    lines = [
        f"Over {plural(n)}, among the predictors, the fewest collisions the robot causes "
        f"(SP + MRP; swaps are counted apart) come with {label(caused.index[0])} "
        f"({_n(caused.iloc[0])}), the most with {label(caused.index[-1])} ({_n(caused.iloc[-1])}).",
        f"The delay ranges from {_n(delay.iloc[0])}% ({label(delay.index[0])}) to "
        f"{_n(delay.iloc[-1])}% ({label(delay.index[-1])}).",
        *[_blind_line(held_out.loc[name].astype(float)) for name in blind],
        _perfect_leaves(rows),
        f"A* from scratch expands {_n(ratio, 2)} times as many cells per step as D* Lite, for "
        "the same path costs.",
    ]
    return bullets(lines)


def replanning_found(trace: pd.DataFrame) -> str:
    """Notebook 04: what the expansions per step of D* Lite and A* mean, the median of
    D* Lite's zero included.

    ``trace``: :func:`crowdnav.policies.dstar_lite.replanning_trace` rows, one per step, with
    ``dstar_expansions`` and ``astar_expansions``.
    """
    dstar, astar = (trace[c].astype(float) for c in ("dstar_expansions", "astar_expansions"))
    idle = float((dstar == 0).mean())
    return (f"On {_pct(idle)} of the {len(trace)} steps D\\* Lite expands no cell at all: "
            "nothing its path depends on changed, so the path of the step before still holds"
            + (", which is why its median is 0" if dstar.median() == 0 else "")
            + f". A\\* from scratch searches again every step (median {_n(astar.median())} "
            f"cells), and D\\* Lite's mean ({_n(dstar.mean())}) is carried by the few steps "
            "that repair, the first step's full search above all.")


def empty_scene_found(table: pd.DataFrame, grid: list, ga3c: str,
                      floor: str = "geometric floor of the continuous mapping") -> str:
    """Notebook 04, nobody on the floor: whether the grid policies reach every goal in
    their optimal steps, and GA3C-CADRL's delay beside its geometric floor.

    ``table``: :func:`crowdnav.evaluate.summarise` rows by policy (``delay (%)``,
    ``success rate``, ``timeouts``) and the ``floor`` row's delay; ``grid``: the rows of
    the grid policies; ``ga3c``: the continuous robot's row.
    """
    rows = table.loc[grid]
    short = [name for name, r in rows.iterrows()
             if r["success rate"] < 1 or r["timeouts"] > 0 or r["delay (%)"] > 1]
    said = (f"All {len(grid)} grid policies reach every goal, with no timeout and at most 1% "
            "delay" if not short else
            f"{len(grid) - len(short)} of {len(grid)} grid policies reach every goal with no "
            f"timeout and at most 1% delay; not: {', '.join(label(n) for n in short)}")
    row, low = table.loc[ga3c], float(table.loc[floor, "delay (%)"])
    return (f"{said}. GA3C-CADRL has {_n(row['delay (%)'])}% delay against its geometric "
            f"floor of {_n(low)}% (what moving one cell-unit per step costs on the diagonals), "
            f"{_n(row['delay (%)'] - low, 2)} points above it, and reaches "
            f"{_pct(row['success rate'])} of its goals.")


def paper_rule_note(paper_row: dict) -> str:
    """Notebook 04: why the paper's Baseline numbers stand beside no row of the authors'
    episodes (``paper_row``: :data:`crowdnav.paper.TABLE_I`'s ``"Baseline"``)."""
    return (f"Table I's Baseline numbers (delay {_n(paper_row['delay (%)'])}%, MRP "
            f"{_n(paper_row['MRP'])}, SR {_n(paper_row['SR'])}) were made by the authors' code, "
            "whose Baseline blocks only the pedestrians within two cells of the robot (the "
            "two-cell rule), not the 3x3 block of the paper's text, so they are left empty "
            "beside the 3x3 block; notebook 05 sets them beside the two-cell rule, replayed by "
            "the authors' code.")


def _blind_line(row: pd.Series) -> str:
    return (f"Ignoring the pedestrians, the robot has {_n(row['delay (%)'])}% delay "
            f"and causes {_n(row['SP'] + row['MRP'])} "
            "collisions, the count that blocking the predicted cells is meant to bring "
            "down.")


def _perfect_leaves(rows: pd.DataFrame) -> str:
    perfect = rows.loc["Perfect"] if "Perfect" in rows.index else None
    if perfect is None:
        return "No Perfect row: the ceiling of prediction is not measured here."
    left = {k: perfect[k] for k in ("SR", "swaps") if perfect[k] > 0}
    if not left:
        return "With perfect prediction the robot has no SR and no swaps in these episodes."
    parts = " and ".join(f"{_n(v)} {k}" for k, v in left.items())
    how = {"SR": "walking into a waiting robot", "swaps": "trading places with it"}
    return (f"Even perfect prediction leaves {parts}: blocking the cells people will occupy "
            f"does not stop them {', or '.join(how[k] for k in left)}.")


PAIRS = (("D* Lite + ConstantVelocity", "D* Lite + RandomForest"),
         ("D* Lite + ConstantVelocity", "D* Lite + BehaviorCNN"),
         ("D* Lite + RandomForest", "D* Lite + BehaviorCNN"),
         ("D* Lite + Perfect", "D* Lite + RandomForest"),
         ("D* Lite + RandomForest", "GA3C-CADRL"))
"""Table I's rows compared two by two, paired on the same episodes (notebook 05): the
learned predictors against the one that learns nothing and against each other, perfect
prediction's lead, and the deep-RL robots against D* Lite + RandomForest (with every
Grid-SA-CADRL and ego-grid row, :func:`table_one_pairs`)."""

RL_PREFIXES = ("Grid-SA-CADRL", "Ego-grid")


def table_one_pairs(methods) -> list:
    """:data:`PAIRS`, then D* Lite + RandomForest against each RL row of ``methods``."""
    methods = list(methods)
    rl = [m for m in methods if m.startswith(RL_PREFIXES)]
    pairs = [p for p in PAIRS if set(p) <= set(methods)]
    return pairs + [("D* Lite + RandomForest", m) for m in rl
                    if "D* Lite + RandomForest" in methods]


_WHAT = {"caused": "caused collisions (SP + MRP)", "MRP": "MRP", "delay (%)": "delay",
         "success rate": "success rate"}


def _short(method: str) -> str:
    return label(method).removeprefix("D* Lite + ")


def _signed(value, digits: int = 3) -> str:
    return "n/a" if not np.isfinite(value) else (("+" if value > 0 else "") + _n(value, digits))


COUNTED = {"caused", "MRP", "SR", "SP", "held", "swaps", "timeouts"}
"""Statistics that count events: "fewer MRP", never "less MRP"."""

PAIRED_DELAY = ("A paired delay is over the episodes both robots finished, so it can differ a "
                "little from the table's, where each robot's delay is over its own finished "
                "episodes.")
"""The one sentence that says why a paired delay differs from a table's (notebook 04)."""


def compared(row) -> str:
    """One paired comparison (a row of :func:`crowdnav.stats.compare_pairs`) in words:
    a difference only when its interval excludes zero, "cannot be told apart" otherwise.

    A difference of two delays is in percentage points; a count's interval bounds are
    whole counts (a percentile of resampled counts can fall between two)."""
    delay = row["statistic"] == "delay (%)"
    unit, points = ("%", " points") if delay else ("", "")
    bound = _whole if row["statistic"] in COUNTED else _signed
    a, b, what = _short(row["a"]), _short(row["b"]), _WHAT.get(row["statistic"],
                                                               row["statistic"])
    numbers = (f"{_n(row['value b'])}{unit} against {_n(row['value a'])}{unit}, difference "
               f"{_signed(row['difference'])}{points} [{bound(row['low'])}, "
               f"{bound(row['high'])}]")
    if _few(row.get("episodes")):
        return f"{b} against {a}, {what}: {numbers}; on {plural(row['episodes'])}, {SMOKE}"
    if not bool(row["differs"]):
        return f"{b} and {a} cannot be told apart by {what} ({numbers})"
    more = ("more" if row["difference"] > 0 else
            "fewer" if row["statistic"] in COUNTED else "less")
    if row["statistic"] == "success rate":
        more = "a higher" if row["difference"] > 0 else "a lower"
    return f"{b} has {more} {what} than {a} ({numbers})"


def pairs_found(comparisons: pd.DataFrame, statistics=("caused", "delay (%)"),
                rl: bool = False) -> list:
    """Table I's paired comparisons (:func:`crowdnav.stats.compare_pairs`), one line per
    pair: the D* Lite rows (``rl`` False) or the RL rows against the forest (True)."""
    lines = []
    chosen = comparisons[comparisons["b"].str.startswith(RL_PREFIXES) == rl]
    if len(chosen) and _few(chosen.get("episodes", pd.Series(dtype=float)).min()):
        # A smoke run's few episodes: the numbers and intervals, and why no verdict, once.
        parts = [f"{_short(r['b'])} against {_short(r['a'])}, {_WHAT.get(r['statistic'])}: "
                 f"{_n(r['value b'])} against {_n(r['value a'])} [{_signed(r['low'])}, "
                 f"{_signed(r['high'])}]" for _, r in chosen.iterrows()
                 if r["statistic"] in statistics]
        return [f"On {plural(chosen['episodes'].min())}, {_tell()}: " + "; ".join(parts) + "."]
    for _, rows in chosen.groupby(["a", "b"], sort=False):
        parts = [compared(row) for _, row in rows.iterrows() if row["statistic"] in statistics]
        lines.append("; ".join(parts) + ".")
    return lines


def results_found(table_one: pd.DataFrame, changes: pd.DataFrame,
                  comparisons: pd.DataFrame | None = None) -> str:
    """Notebook 05, "What we found": Table I's held-out block, its paired comparisons and
    the ladder.

    ``table_one``: :func:`crowdnav.results.table` rows indexed by ``(episode set,
    method)``; ``changes``: :func:`crowdnav.ladder.steps`; ``comparisons``:
    :func:`crowdnav.stats.compare_pairs` of the held-out block, with an ``episode set``
    column when it holds several.
    """
    held = table_one.loc["held-out"].astype(float, errors="ignore")
    caused = (held["SP"].astype(float) + held["MRP"].astype(float)).sort_values()
    delay = held["delay (%)"].astype(float).sort_values()
    lines = [
        f"On the held-out episodes the robot causes the fewest collisions (SP + MRP) with "
        f"{_family(caused, 0)}; {_highest(caused, _of_set(comparisons, 'held-out'))}; "
        "the delay ranges "
        f"from {_n(delay.iloc[0])}% ({label(delay.index[0])}) to {_n(delay.iloc[-1])}% "
        f"({label(delay.index[-1])}).",
    ]
    held_pairs = _of_set(comparisons, "held-out")
    if held_pairs is not None:
        # The learned predictors, two by two (the rest is under Table I and in the claims).
        learned = set(PAIRS[:3])
        found = pairs_found(held_pairs[[(a, b) in learned for a, b in
                                        held_pairs[["a", "b"]].to_numpy()]], ("caused",))
        if found:
            said = " ".join(found)
            lines.append("Paired on the held-out episodes" + (
                f", o{said[1:]}" if said.startswith("On ") else f": {said}"))
    rungs = sorted(set(changes["rung"]))
    moved = sorted(set(changes.loc[changes["differs"].astype(bool), "rung"].astype(int)))
    n = held["episodes"].astype(float).min() if "episodes" in held else None
    if rungs and _few(n):
        lines.append(f"On the ladder's {len(rungs)} changes: {_tell()}; their intervals are "
                     "in figures/05_ladder_steps.csv.")
    elif rungs:
        named = ", ".join(str(r) for r in moved)
        lines.append(f"On the ladder, {len(moved)} of {len(rungs)} changes move some robot's "
                     "delay or collisions by more than chance (the interval on the difference "
                     "from the rung before excludes zero)"
                     + (f": rungs {named}." if moved else ".") + " "
                     + _by_chance(*_live(changes)))
    return bullets(lines + _grid_claims(table_one, comparisons))


def _family(values: pd.Series, at: int) -> str:
    """The row at position ``at`` of sorted ``values``, named as a family: a robot
    trained on several seeds is one method, so an extreme is the family's, with its
    seeds' span, never one seed picked by its point value (seeds are not compared)."""
    name = label(values.index[at])
    family = re.sub(r", seed \d+$", "", name)
    if family == name:
        return f"{name} ({_n(values.iloc[at])})"
    seeds = values[[re.sub(r", seed \d+$", "", label(m)) == family for m in values.index]]
    return f"{family}, its {len(seeds)} seeds {_span(seeds.astype(float))}"


def _family_of(name: str) -> str:
    return re.sub(r", seed \d+$", "", label(name))


def _highest(caused: pd.Series, pairs: pd.DataFrame | None) -> str:
    """The two families of sorted ``caused`` with the highest counts, said as point
    values, and whether a paired test of ``pairs`` compares them: the larger of two
    point values is no verdict (cf. Efron & Tibshirani 1993, ch. 16, on paired
    bootstrap tests)."""
    families = list(dict.fromkeys(_family_of(m) for m in caused.index[::-1]))
    if len(families) < 2:
        return f"the highest count is {_family(caused, -1)}'s"
    second = max(i for i, m in enumerate(caused.index) if _family_of(m) == families[1])
    tested = pairs is not None and any(
        {_family_of(a), _family_of(b)} == set(families[:2])
        for a, b in pairs[["a", "b"]].to_numpy())
    return (f"the highest counts, as point values, come with {_family(caused, -1)} and "
            f"{_family(caused, second)}"
            + ("" if tested else ", which no paired test here compares with each other"))


def _of_set(comparisons, set_name):
    if comparisons is None or comparisons.empty:
        return None
    if "episode set" not in comparisons:
        return comparisons
    part = comparisons[comparisons["episode set"] == set_name]
    return part if len(part) else None


_IN_SAMPLE = {"authors' 975": " (in-sample: they lie in the models' training window)"}


def _grid_claims(table_one: pd.DataFrame, comparisons=None) -> list[str]:
    """:func:`grid_claim` on each episode set of Table I that has Grid-SA-CADRL
    and D* Lite + RandomForest rows, judged on the seeds trained longest (paired,
    :func:`grid_claim_paired`, when ``comparisons`` has them)."""
    lines = []
    for set_name in dict.fromkeys(table_one.index.get_level_values(0)):
        block = table_one.loc[set_name]
        grid = [m for m in block.index if m.startswith("Grid-SA-CADRL")]
        if not grid or "D* Lite + RandomForest" not in block.index:
            continue
        numbers = block[[c for c in ("MRP", "delay (%)", "episodes") if c in block]].astype(float)
        # The longest-trained rows decide; the paper's budget's rows stand in Table I.
        labels = [m for m in grid if "the paper's budget" not in m] or grid
        pairs = _of_set(comparisons, set_name)
        if pairs is not None and set(labels) <= set(pairs["b"]):
            claim = grid_claim_paired(pairs, labels, numbers)
        else:
            claim = grid_claim(numbers, labels, numbers.loc["D* Lite + RandomForest"])
        n = numbers["episodes"].min() if "episodes" in numbers else None
        name = (f"first {int(n)} of the authors' 975" if set_name == "authors' 975"
                and _few(n) else set_name)  # a smoke run's share of them
        lines.append(f"On the {name} episodes{_IN_SAMPLE.get(set_name, '')}: {claim}")
    return lines


def grid_claim_paired(comparisons: pd.DataFrame, labels, table: pd.DataFrame,
                      max_delay: float = 5.0, forest: str = "D* Lite + RandomForest") -> str:
    """Notebooks 04 and 05: the paper's claim (Grid-SA-CADRL makes fewer MRP collisions than
    D* Lite + RandomForest; section VI), seed by seed, with fewer MRP only where the
    paired interval of the difference lies below zero (crowdnav's test) and a delay of
    at most ``max_delay`` percent (crowdnav's bound, on the seed's point value; the paper
    says only that the methods' speeds are comparable).

    ``comparisons``: :func:`crowdnav.stats.compare_pairs` rows (``a`` the forest, ``b``
    each seed's row); ``labels``: the seeds' rows to judge; ``table``: MRP and delay by
    method, for the numbers quoted.
    """
    held, apart, more, slow = [], [], [], []
    for label in labels:
        row = comparisons[(comparisons["a"] == forest) & (comparisons["b"] == label)
                          & (comparisons["statistic"] == "MRP")].iloc[0]
        if not bool(row["differs"]):
            apart.append(label)
        elif row["difference"] > 0:
            more.append(label)
        elif float(table.loc[label, "delay (%)"]) > max_delay:
            slow.append(label)
        else:
            held.append(label)
    verdict = ("every seed" if len(held) == len(labels) else "no seed" if not held
               else f"{len(held)} of {len(labels)} seeds")
    seeds = f"{len(labels)} seed{'s' if len(labels) > 1 else ''}{_training(labels)}"
    mrp = _span(table.loc[list(labels), "MRP"].astype(float))
    delay = _span(table.loc[list(labels), "delay (%)"].astype(float))
    f = table.loc[forest]
    n = table.loc[list(labels), "episodes"].min() if "episodes" in table else \
        comparisons.get("episodes", pd.Series(dtype=float)).min()
    if _few(n):
        return (f"Grid-SA-CADRL ({seeds}): MRP {mrp} at {delay}% delay; D* Lite + "
                f"RandomForest: MRP {_n(f['MRP'])} at {_n(f['delay (%)'])}% delay. On "
                f"{plural(n)}: "
                + _tell(f"whether the paper's claim (fewer MRP collisions; crowdnav's bound: "
                        f"at most {_n(max_delay)}% delay) holds") + ".")
    why = [f"{len(group)} {text}" for group, text in (
        (more, "with more MRP than the forest"),
        (apart, "whose MRP cannot be told apart from the forest's"),
        (slow, f"with fewer MRP but more than {_n(max_delay)}% delay")) if group]
    return (f"Grid-SA-CADRL ({seeds}): MRP {mrp} at {delay}% delay; D* Lite + RandomForest: "
            f"MRP {_n(f['MRP'])} at {_n(f['delay (%)'])}% delay. The paper's claim, fewer MRP "
            f"collisions than the forest, judged by crowdnav's paired test and crowdnav's "
            f"bound of at most {_n(max_delay)}% delay (the seed's value), holds for {verdict} "
            "here" + (f" ({'; '.join(why)})" if why else "") + ".")


AUTHORS_ROWS = {"D* Lite + Baseline": ("Baseline", "the authors' Baseline (two-cell rule)")}
"""Methods whose paper row belongs to another robot: crowdnav's 3x3 block is the Baseline as
the paper describes it, but the paper's numbers (and the authors' protocol) are those of the
authors' dummy robot, which blocks only the pedestrians within two cells. Method ->
(paper row, the label of the row of its own that carries them)."""


def headline(table_one: pd.DataFrame, paper_rows: dict, their_counts=None,
             authors_rows: dict | None = None) -> pd.DataFrame:
    """Table I in three readings, one line per method: the paper's delay and
    MRP beside crowdnav's on the held-out episodes, on the authors' 975
    episodes, and by the authors' own protocol (point values; the intervals
    are in the full table).

    Parameters
    ----------
    table_one : pandas.DataFrame
        :func:`crowdnav.results.table` rows indexed by ``(episode set,
        method)``, with the blocks ``held-out``, ``authors' 975`` and
        ``authors' protocol`` (whose method names end in ``(paper row)``).
    paper_rows : dict
        Method name -> its row of :data:`crowdnav.paper.TABLE_I` (or None).
    their_counts : pandas.Series, optional
        The authors' own collision count per method of the ``authors'
        protocol`` block (:func:`crowdnav.ladder.authors_block`'s
        ``collisions``): the number the paper printed as MRP.  Without it
        that block shows crowdnav's MRP split of their count.
    authors_rows : dict, optional
        Method -> (paper row, label), as :data:`AUTHORS_ROWS`: the paper's columns and
        the authors' protocol of that paper row go to a row of their own, named by the
        label, right under the method's (which keeps crowdnav's readings only).

    Returns
    -------
    pandas.DataFrame
        One row per method; empty cells where a reading has no such method.
    """
    collisions = "authors' protocol: their count" if their_counts is not None else \
        "authors' protocol: MRP"
    sets = list(dict.fromkeys(table_one.index.get_level_values(0)))
    simulated = [s for s in sets if s != "authors' protocol"]
    protocol = table_one.loc["authors' protocol"] if "authors' protocol" in sets else None
    authors_rows = authors_rows or {}

    def paper_and_protocol(row_name):
        reference = paper.TABLE_I.get(row_name, {})
        row = {"paper delay (%)": reference.get("delay (%)", np.nan),
               "paper MRP": reference.get("MRP", np.nan)}
        match = [m for m in protocol.index if m.endswith(f"({row_name})")] \
            if protocol is not None and row_name else []
        if match:
            row["authors' protocol: delay (%)"] = float(protocol.loc[match[0], "delay (%)"])
            row[collisions] = float(protocol.loc[match[0], "MRP"] if their_counts is None
                                    else their_counts[match[0]])
        return row

    rows = []
    for method in table_one.loc[simulated[0]].index:
        own = authors_rows.get(method)
        row = {"method": method, **paper_and_protocol(None if own else paper_rows.get(method))}
        for s in simulated:
            block = table_one.loc[s]
            if method in block.index:
                row[f"{s}: delay (%)"] = float(block.loc[method, "delay (%)"])
                row[f"{s}: MRP"] = float(block.loc[method, "MRP"])
        rows.append(row)
        if own:  # the paper's numbers are another robot's: a row of its own
            rows.append({"method": own[1], **paper_and_protocol(own[0])})
    out = pd.DataFrame(rows)
    return out.astype(object).where(out.notna(), "")


def authors_counts(block: pd.DataFrame, row: str = "Baseline") -> str:
    """Notebook 05: the authors' collision count of one robot reconciled with crowdnav's
    split of it and with the paper's printed number, in one sentence.

    ``block``: :func:`crowdnav.ladder.authors_block` (``collisions``: their count; ``SR,
    SP, MRP, held``: crowdnav's split of it; ``at start``; ``MRP (paper)``); ``row``: the
    paper row whose method is named ``... (row)``.
    """
    name = next(m for m in block.index if m.endswith(f"({row})"))
    r = block.loc[name]
    split = [f"{_n(r[k])} {k}" for k in ("MRP", "SR", "SP", "held") if float(r[k]) > 0]
    total = float(r["collisions"])
    printed = float(r.get("MRP (paper)", np.nan))
    gap = total - printed
    paper_says = ("" if not np.isfinite(printed) else
                  "; the paper printed the same number" if gap == 0 else
                  f"; and the paper printed {_n(printed)}, {_n(abs(gap))} "
                  f"{'fewer' if gap > 0 else 'more'} than its own code counts")
    episodes = f" on {plural(int(r['episodes']))}" if "episodes" in r else ""
    return (f"**One count, three numbers.** For the authors' {row} robot "
            f"({name.split(' (')[0]}, the two-cell rule), their code counts "
            f"{plural(total, 'collision')}{episodes} (their "
            "count, the README's headline); "
            f"crowdnav's rule splits {'it' if total == 1 else 'them'} into "
            f"{' and '.join(split) or 'none'} and "
            f"{_n(r['at start'])} at the start (the robot placed on an occupied cell before "
            f"any move): the {_n(r['MRP'])} is this block's MRP column{paper_says}.")


def formatted_comparisons(comparisons: pd.DataFrame) -> pd.DataFrame:
    """:func:`crowdnav.stats.compare_pairs` for reading: one line per pair and statistic,
    ``b - a`` as ``difference [low, high]`` and the verdict in words."""
    out = pd.DataFrame({
        **({"episode set": comparisons["episode set"]} if "episode set" in comparisons
           else {}),
        "a": comparisons["a"].map(_short), "b": comparisons["b"].map(_short),
        "statistic": comparisons["statistic"],
        "a's value": comparisons["value a"].map(_n), "b's value": comparisons["value b"].map(_n),
        "b - a [95% interval]": [_difference(r, r["statistic"])
                                 for _, r in comparisons.iterrows()],
        "verdict": [f"too few episodes ({n})" if _few(n) else "differs" if d else
                    "cannot be told apart" for d, n in zip(
                        comparisons["differs"],
                        comparisons.get("episodes", pd.Series(np.nan, comparisons.index)))],
    })
    return out.reset_index(drop=True)


COUNT_STATISTICS = ("caused", "MRP", "SR", "SP", "held", "swaps", "their count")
"""Statistics that are counts: their differences and interval bounds are whole numbers."""


def _difference(row, statistic: str) -> str:
    """``difference [low, high]`` of a comparison row, counts as whole numbers."""
    if statistic in COUNT_STATISTICS:
        return _int_interval(float(row["difference"]), float(row["low"]), float(row["high"]))
    return f"{_signed(row['difference'])} [{_signed(row['low'])}, {_signed(row['high'])}]"


def draws_found(draws: pd.DataFrame, n_episodes: int | None = None) -> str:
    """Notebook 05: how far the headline rows move between two draws of held-out
    episodes, from :func:`crowdnav.stats.between_draws`; ``n_episodes`` per draw, when
    known: fewer than the paper's and no row is said to move beyond chance."""
    first, second = (c.removesuffix(" value") for c in draws.columns[2:4])
    few = _few(n_episodes)
    lines = []
    for stat, rows in draws.groupby("statistic", sort=False):
        unit, points = ("%", " points") if stat == "delay (%)" else ("", "")
        moved = rows[rows["differs"].astype(bool)]
        biggest = rows.loc[rows["difference"].abs().astype(float).idxmax()]
        lines.append(
            f"{_WHAT.get(stat, stat)[0].upper()}{_WHAT.get(stat, stat)[1:]}: the largest move "
            f"between the two draws is {_of(_short(biggest['method']))}, "
            f"{_n(biggest[f'{first} value'])}{unit} to {_n(biggest[f'{second} value'])}{unit} "
            f"({_difference(biggest, stat)}{points}); "
            + (f"on {plural(n_episodes)} a draw, {SMOKE}" if few else
               f"{len(moved)} of {len(rows)} rows {'differs' if len(moved) == 1 else 'differ'} "
               f"between the draws beyond chance "
               f"({', '.join(_short(m) for m in moved['method'])})" if len(moved) else
               f"no row's two draws can be told apart ({len(rows)} rows)") + ".")
    if not few and len(draws):
        lines.append(_by_chance(*_live(draws)))
    return bullets(lines)


CHANCE = 0.05
"""The share of 95% intervals that exclude zero when nothing differs: what chance alone
gives when many intervals are read one at a time."""


def _live(rows: pd.DataFrame) -> tuple[int, int]:
    """How many of ``rows``' intervals exclude zero, and how many could: an interval of
    one point (a robot with the same count on every episode, e.g. 0) cannot by chance."""
    if {"low", "high"} <= set(rows.columns):
        low, high = rows["low"].astype(float), rows["high"].astype(float)
        rows = rows[low.notna() & high.notna() & (low != high)]  # NaN: a row not compared
    return int(rows["differs"].astype(bool).sum()), len(rows)


def _by_chance(excluding: int, intervals: int) -> str:
    """How many of ``intervals`` 95% intervals exclude zero, beside the number chance
    alone would give, so that a count read interval by interval is not taken for a
    finding (the multiple-comparisons caveat)."""
    return (f"Of the {plural(intervals, 'interval')} read here, {excluding} "
            f"{'excludes' if excluding == 1 else 'exclude'} zero; with nothing changed, "
            f"chance alone would make about {_n(CHANCE * intervals, 2)} of them do so "
            f"({_n(100 * CHANCE)}% of 95% intervals).")


def formatted_draws(draws: pd.DataFrame) -> pd.DataFrame:
    """:func:`crowdnav.stats.between_draws` for reading: one row per method, one column per
    statistic, each cell ``first → second, difference [low, high]``."""
    first, second = [c for c in draws.columns if c.endswith(" value")][:2]
    cells = {}
    for _, r in draws.iterrows():
        cells.setdefault(_short(r["method"]), {})[r["statistic"]] = (
            f"{_n(r[first])} → {_n(r[second])}, {_difference(r, r['statistic'])}")
    out = pd.DataFrame(cells).T
    out.columns = ["delay (%) (difference in points)" if c == "delay (%)" else
                   _WHAT.get(c, c).replace(" collisions", "") for c in out.columns]
    return out.rename_axis(f"{first.removesuffix(' value')} → {second.removesuffix(' value')}, "
                           "difference [its 95% interval]")


SHORT_COLUMNS = {"paper delay (%)": "paper delay (%)", "paper MRP": "paper MRP",
                 "held-out: delay (%)": "held-out delay (%)", "held-out: MRP": "held-out MRP",
                 "authors' protocol: delay (%)": "authors' code: delay (%)",
                 "authors' protocol: their count": "authors' code: their count"}
"""The README's short Table I: the paper, the held-out reading, the authors' code."""

SHORT_LABELS = (
    (r"^D\* Lite \+ Baseline$", "D* Lite + Baseline (3x3 block)"),
    (r" \(not in the paper\)", ""),
    (r"^(.*?), converged at \d+ episodes, seed \d+$", r"\1, trained to its stopping rule"),
    (r"^(.*?), NOT converged at \d+ episodes, seed \d+$", r"\1, stopped by its cap"),
    (r"^(.*?), (\d+) episodes \(the paper's budget\), seed \d+$", r"\1, \2 episodes"),
)
"""Table I's method names as the README's short rows: the seeds of one training merged.
(What is not in the paper says so by its empty paper columns.)"""

def short_headline(headline: pd.DataFrame) -> pd.DataFrame:
    """:func:`headline` for the README: short labels, the seeds of one training in one
    row (``low-high`` over the seeds, and how many), the authors' 975 reading left to the
    full table."""
    labels = headline["method"].astype(str)
    for pattern, short in SHORT_LABELS:
        labels = labels.str.replace(pattern, short, regex=True)
    own = {label(method): name for method, (_, name) in AUTHORS_ROWS.items()}
    rows = []
    for label_, part in headline.groupby(labels.to_numpy(), sort=False):
        row = {"method": label_ + (f" ({len(part)} seeds)" if len(part) > 1 else "")}
        for column, short in SHORT_COLUMNS.items():
            values = pd.to_numeric(part.get(column, pd.Series(dtype=float)), errors="coerce")
            row[short] = _span(values.to_numpy(float)) if values.notna().any() else ""
        rows.append(row)
        if label_ in own and own[label_] not in set(labels):
            # A headline written before :data:`AUTHORS_ROWS` (the paper's and the authors'
            # columns on crowdnav's row): they go to the authors' robot's row all the same.
            moved = [c for c in SHORT_COLUMNS.values() if not c.startswith("held-out")]
            rows.append({"method": own[label_], **{c: "" for c in SHORT_COLUMNS.values()},
                         **{c: row[c] for c in moved}})
            row.update(dict.fromkeys(moved, ""))
    return pd.DataFrame(rows)


def rl_summary(comparisons: pd.DataFrame, forest: str = "D* Lite + RandomForest",
               statistic: str = "MRP") -> str:
    """The deep-RL rows against ``forest`` in one sentence (the README's verdicts): for
    each robot, trained to its stopping rule, on how many seeds its ``statistic`` is
    above, below or not told apart from the forest's by the paired test.

    ``comparisons``: :func:`crowdnav.stats.compare_pairs` rows with ``a`` = ``forest``.
    """
    rows = comparisons[(comparisons["a"] == forest) & (comparisons["statistic"] == statistic)
                       & comparisons["b"].str.startswith((*RL_PREFIXES, "GA3C-CADRL"))
                       & ~comparisons["b"].str.contains("the paper's budget")]
    if rows.empty:
        return ""
    labels = rows["b"].astype(str)
    for pattern, short in SHORT_LABELS:
        labels = labels.str.replace(pattern, short, regex=True)
    parts = []
    for label, part in rows.groupby(labels.to_numpy(), sort=False):
        differs = part["differs"].astype(bool)
        counts = {"more": int((differs & (part["difference"] > 0)).sum()),
                  "fewer": int((differs & (part["difference"] < 0)).sum()),
                  "cannot be told apart": int((~differs).sum())}
        n = len(part)
        values = _span(part["value b"].astype(float))
        name = label + (f" ({n} seeds)" if n > 1 else "")
        whole = [k for k, v in counts.items() if v == n]
        if whole and whole[0] == "cannot be told apart":
            parts.append(f"{name} cannot be told apart from it ({values})")
        elif whole:
            parts.append(f"{name} makes {whole[0]} {statistic} ({values})")
        else:
            split = ", ".join(f"{k} on {v}" for k, v in counts.items() if v)
            parts.append(f"{name}: {statistic} {split} ({values})")
    value = _n(float(rows["value a"].iloc[0]))
    return (f"Against {forest} ({statistic} {value}), by the paired test: "
            + "; ".join(parts) + ".")


def _seed_label(name: str) -> str:
    """``seed S``, the end of a residual robot's long label (notebook 06's first tables give
    it whole)."""
    return name.rsplit(", ", 1)[-1]


def _whole(value) -> str:
    """A signed whole number (``+3``, ``-2``, ``0``)."""
    return "0" if round(value) == 0 else f"{value:+.0f}"


def _int_interval(d, low, high) -> str:
    return f"{_whole(d)} [{_whole(low)}, {_whole(high)}]"


def residual_seeds(table: pd.DataFrame) -> pd.DataFrame:
    """Notebook 06's table of the residual robot against its planner on each draw
    (:func:`crowdnav.frontier.against_planner` rows indexed by ``(draw, policy)``), for
    reading: counts as integers, each difference with its paired 95% interval, the
    delay over the episodes both finished, short row labels and the verdict in words."""
    rows = {}
    for (draw, name), r in table.iterrows():
        rows[(draw, _seed_label(name))] = {
            "MRP": f"{float(r['MRP']):.0f}", "planner MRP": f"{float(r['planner MRP']):.0f}",
            "MRP difference [95% interval]": _int_interval(
                float(r["MRP difference"]), float(r["MRP low"]), float(r["MRP high"])),
            "delay (%), both finished": f"{float(r['delay (%)']):.2f}",
            "planner delay (%)": f"{float(r['planner delay (%)']):.2f}",
            "delay difference, points [95% interval]": (
                f"{float(r['delay difference']):+.2f} [{float(r['delay low']):+.2f}, "
                f"{float(r['delay high']):+.2f}]"),
            "verdict": frontier.verdict(r)}
    out = pd.DataFrame(rows).T
    out.index.names = ["draw", "robot"]
    return out


def residual_goal(table: pd.DataFrame) -> str:
    """Whether the residual robot met its goal -- fewer MRP at no more delay, on every
    seed and on both draws -- from :func:`crowdnav.frontier.against_planner` rows indexed
    by ``(draw, policy)``: how many seeds meet it, how many have fewer MRP, and with what
    delay.  "No more delay" counts only where the paired interval shows it."""
    draws = list(dict.fromkeys(table.index.get_level_values(0)))
    seeds = list(dict.fromkeys(table.index.get_level_values(1)))
    n_episodes = table["episodes"].astype(float).min()
    if _few(n_episodes):
        return (f"On {plural(n_episodes)} a draw, {_tell('whether the goal is met')}; the paired "
                "intervals are in the table.")

    def on_every_draw(column) -> list:
        return [_seed_label(s) for s in seeds
                if all(bool(table.loc[(d, s), column]) for d in draws if (d, s) in table.index)]

    met, fewer = on_every_draw("goal met"), on_every_draw("fewer MRP")
    slower = [_seed_label(s) for s in seeds if any(
        bool(table.loc[(d, s), "more delay shown"]) for d in draws if (d, s) in table.index)]
    untold = [s for s in fewer if s not in slower and s not in met]
    n = len(seeds)

    def named(names) -> str:
        return f" ({', '.join(names)})" if names else ""

    verdict = "is met" if len(met) == n else "is not met"
    slow_fewer = [s for s in fewer if s in slower]
    parts = [f"{plural(len(untold), 'seed')}{named(untold)} with a delay that cannot be told "
             "apart from the planner's, so not shown to be no more"] if untold else []
    if slow_fewer:
        parts.append(f"{plural(len(slow_fewer), 'seed')}{named(slow_fewer)} with more delay "
                     "on at least one draw")
    of_these = f" Of these: {'; '.join(parts)}." if parts else ""
    return (f"The goal: fewer MRP than D* Lite + RandomForest, and no more delay, both shown "
            f"by the paired intervals (that of the MRP difference below 0, that of the delay "
            f"difference at most 0), on every seed and on both draws. It {verdict}: "
            f"{len(met)} of {n} seeds show both on both draws{named(met)}. "
            f"{len(fewer)} of {n} have fewer MRP on both draws{named(fewer)}." + of_these)


def readable(frame: pd.DataFrame, counts=(), digits: int = 2, yes_no=()) -> pd.DataFrame:
    """A table for reading: the ``counts`` columns as whole numbers, the other number
    columns rounded to ``digits`` decimals, the ``yes_no`` columns (booleans) as "yes" /
    "no", and a missing value as an empty cell (never ``NaN``, ``.0`` or ``True``)."""
    out = frame.copy()
    for column in out.columns:
        values = out[column]
        if column in yes_no:
            out[column] = values.map(lambda v: "" if pd.isna(v) else "yes" if bool(v) else "no")
        elif column in counts:
            out[column] = pd.to_numeric(values).map(
                lambda v: "" if pd.isna(v) else f"{round(float(v)):d}")
        elif pd.api.types.is_numeric_dtype(values) and not pd.api.types.is_bool_dtype(values):
            out[column] = values.map(lambda v: "" if pd.isna(v) else f"{float(v):.{digits}f}")
    return out


def ablation_found(table: pd.DataFrame, changes: int) -> str:
    """Notebook 04's appendix: which of GA3C-CADRL's control-loop changes lowers the
    delay most, with the delay and MRP before and after it, as point values.

    ``table``: one row per control loop, in order, with ``delay (%)``, ``MRP`` and
    ``episodes`` or not; its first ``changes`` rows each add one change to the row above
    (:data:`crowdnav.policies.cadrl.ABLATION`), the rest are variants of the defaults.
    """
    rows = table.iloc[:changes].astype(float, errors="ignore")
    if len(rows) < 2:
        return "One control loop only: no change to read."
    delay, mrp = rows["delay (%)"].astype(float), rows["MRP"].astype(float)
    drops = -delay.diff().iloc[1:]
    at = rows.index.get_loc(drops.idxmax())
    total = delay.iloc[0] - delay.iloc[-1]
    # A share only where the changes, taken together, lower the delay at least as much.
    share = drops.max() / total if 0 < drops.max() <= total else np.nan
    whole = (f", {_n(100 * share, 2)}% of the whole drop from {_n(delay.iloc[0])}% to "
             f"{_n(delay.iloc[-1])}%" if np.isfinite(share) else "")
    return (f"By point values, the change that lowers the delay most is "
            f"\"{rows.index[at]}\": delay {_n(delay.iloc[at - 1])}% -> {_n(delay.iloc[at])}%"
            f"{whole}; MRP {_n(mrp.iloc[at - 1])} -> {_n(mrp.iloc[at])}.")
