"""The collision/delay trade-off as a frontier, not one point per method.

D* Lite + a predictor trades caused collisions for delay through its horizon
(how far ahead forecast pedestrians block cells); an RL robot trades them
through the weight of a caused collision in its reward.  Comparing one point
of each says little: a method that waits more collides less.  So the
comparison draws every point, MRP against delay: D* Lite for each predictor
at horizons 1..5, and each RL design at several collision weights
(:data:`COLLISION_WEIGHTS`), every seed.  A design beats the planner when its
points lie below the planner's curve at no more delay.
"""

from __future__ import annotations

import pandas as pd

from crowdnav import stats
from crowdnav.evaluate import evaluate, summarise
from crowdnav.plotting.style import short_label
from crowdnav.policies import DStarLitePolicy

__all__ = ["COLLISION_WEIGHTS", "HORIZONS", "against_planner", "csv_rows", "goal_found",
           "planner_points", "point", "verdict"]

HORIZONS = (1, 2, 3, 4, 5)
COLLISION_WEIGHTS = (-0.25, -0.5, -1.0, -2.0)
"""The caused-collision weights of the RL frontier (-0.5 is the default reward's)."""


def point(records, **labels) -> dict:
    """One frontier point of :func:`crowdnav.evaluate.evaluate`'s records: MRP,
    all caused collisions (SP + MRP + swaps) and the paper's delay."""
    s = summarise(records)
    return {**labels, "episodes": s["episodes"], "MRP": s["MRP"],
            "caused": s["SP"] + s["MRP"] + s["swaps"], "delay (%)": s["delay (%)"],
            "success rate": s["success rate"]}


def planner_points(scene, episodes, predictors: dict, horizons=HORIZONS, n_jobs: int = 1,
                   step_cap: int = 200, seed: int = 0) -> pd.DataFrame:
    """D* Lite's frontier: one point per predictor and horizon.

    Parameters
    ----------
    predictors : dict
        ``{name: fitted forecaster}`` (None for the robot that ignores
        pedestrians: one point, its horizon is moot).
    """
    rows = []
    for name, predictor in predictors.items():
        for horizon in (horizons if predictor is not None else horizons[:1]):
            records = evaluate(DStarLitePolicy(predictor, horizon), scene, episodes,
                               n_jobs=n_jobs, step_cap=step_cap, seed=seed)
            rows.append(point(records, robot="D* Lite", predictor=name,
                              horizon=horizon if predictor is not None else None))
    return pd.DataFrame(rows)


def against_planner(robots: dict, planner, n_resamples: int = 2000,
                    seed: int = 0) -> pd.DataFrame:
    """Each robot against the planner, paired on the same episodes
    (:func:`crowdnav.stats.compare`): its MRP and delay, the planner's, and the
    95% interval of the difference (robot minus planner).

    The goal, *fewer MRP at no more delay*, is judged by the paired intervals:
    ``fewer MRP`` when the MRP interval lies below zero, ``more delay shown`` when
    the delay interval lies above zero, ``no more delay shown`` when it lies at or
    below zero.  ``goal met`` needs both halves shown: fewer MRP and no more delay.
    A delay interval across zero says only that the two delays cannot be told
    apart, not that the robot's is no more (absence of evidence is not evidence);
    ``delay not told apart`` marks it.

    Parameters
    ----------
    robots : dict of str to pandas.DataFrame
        Per-episode records by robot (a seed each).
    planner : pandas.DataFrame
        The planner's records on the same episodes.
    """
    rows = {}
    for name, records in robots.items():
        c = stats.compare(planner, records, ("MRP", "delay (%)"), n_resamples=n_resamples,
                          seed=seed)
        mrp, delay = c.loc["MRP"], c.loc["delay (%)"]
        rows[name] = {"MRP": mrp["b"], "planner MRP": mrp["a"],
                      "MRP difference": mrp["difference"], "MRP low": mrp["low"],
                      "MRP high": mrp["high"], "delay (%)": delay["b"],
                      "planner delay (%)": delay["a"],
                      "delay difference": delay["difference"], "delay low": delay["low"],
                      "delay high": delay["high"], "episodes": int(mrp["episodes"]),
                      "fewer MRP": bool(mrp["high"] < 0),
                      "more delay shown": bool(delay["low"] > 0),
                      "no more delay shown": bool(delay["high"] <= 0)}
    table = pd.DataFrame(rows).T
    flags = table[["fewer MRP", "more delay shown", "no more delay shown"]].astype(bool)
    table["delay not told apart"] = ~flags["more delay shown"] & ~flags["no more delay shown"]
    table["goal met"] = flags["fewer MRP"] & flags["no more delay shown"]
    return table


def _interval(row, name: str, unit: str = "") -> str:
    return (f"{row[f'{name} difference']:+.3g}{unit} [{row[f'{name} low']:+.3g}, "
            f"{row[f'{name} high']:+.3g}]")


def verdict(row) -> str:
    """One robot's two halves of the goal in words, from a row of :func:`against_planner`."""
    mrp = "fewer MRP" if row["fewer MRP"] else (
        "more MRP" if row["MRP low"] > 0 else "MRP that cannot be told apart")
    delay = ("more delay" if row["more delay shown"] else "no more delay"
             if row["no more delay shown"] else "delay that cannot be told apart")
    return f"{mrp}, {delay}"


def goal_found(table: pd.DataFrame, planner: str = "D* Lite + RandomForest") -> str:
    """The goal's verdict over :func:`against_planner`'s rows, robot by robot, in words:
    each robot's intervals, then, by name, which have fewer MRP, with what delay, and
    which show both halves of the goal (fewer MRP, and no more delay)."""
    if table.empty:
        return f"No robot was compared with {planner}."
    lines = [f"{short_label(name)}: MRP {_interval(row, 'MRP')}, "
             f"delay {_interval(row, 'delay', ' points')} ({verdict(row)})"
             for name, row in table.iterrows()]
    return (f"Against {planner}, paired on the same {int(table['episodes'].iloc[0])} episodes "
            f"(robot minus planner, 95% intervals of the difference): " + "; ".join(lines)
            + ". " + _goal_sentence(table))


def _named(labels) -> str:
    """``"seed 0"``, ``"seeds 0 and 1"``: the seeds at the end of the robots' labels
    (``"..., seed <k>"``), else the short labels."""
    names = [lab.rsplit("seed ", 1)[-1] if lab.rsplit(", ", 1)[-1].startswith("seed ")
             else short_label(lab) for lab in labels]
    if all(n.isdigit() for n in names):
        head = "seed" if len(names) == 1 else "seeds"
        return f"{head} " + (names[0] if len(names) == 1
                             else f"{', '.join(names[:-1])} and {names[-1]}")
    return ", ".join(names)


def _goal_sentence(table: pd.DataFrame) -> str:
    """The goal's verdict naming the robots: which have fewer MRP, with what delay, and
    which show both halves (fewer MRP, and no more delay by the paired interval)."""
    fewer = table[table["fewer MRP"].astype(bool)]
    met = list(table.index[table["goal met"].astype(bool)])
    if fewer.empty:
        return "No robot has fewer MRP (by the paired interval), so none meets the goal."
    have = "has" if len(fewer) == 1 else "have"
    delays = [f"{_named(list(fewer.index[fewer[column].astype(bool)]))} {words}"
              for column, words in (("more delay shown", "with more delay"),
                                    ("delay not told apart",
                                     "with a delay that cannot be told apart"),
                                    ("no more delay shown", "with no more delay"))
              if fewer[column].astype(bool).any()]
    goal = ("every one shows both, so the goal is met" if len(met) == len(table)
            else f"only {_named(met)} shows both, so the goal is not met on every one" if met
            else "none shows both fewer MRP and no more delay, so the goal is not met")
    named = _named(list(fewer.index))
    return (f"{named[0].upper()}{named[1:]} {have} fewer MRP; "
            + ", ".join(delays) + f": {goal}.")


def csv_rows(frame: pd.DataFrame, stopped: dict) -> pd.DataFrame:
    """``frame`` (a ``policy`` column of full labels) as a figures/ CSV saves it: the
    short label the notebook shows (:func:`crowdnav.plotting.short_label`), and where
    each robot's training stopped in columns of its own (``stopped``: label -> the
    robot's :attr:`crowdnav.pinned.GridModels.stopped` entry); rows of no robot (the
    planner) leave them empty."""
    detail = pd.DataFrame({label: {"stopped at steps": where["steps"],
                                   "kept at steps": where["kept at steps"],
                                   "stopping reason": where["reason"],
                                   "trained under": where.get("trained under", "")}
                           for label, where in stopped.items()}).T
    rows = frame.join(detail, on="policy")
    rows["policy"] = rows["policy"].map(short_label)
    return rows

