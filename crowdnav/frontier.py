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

from crowdnav.evaluate import evaluate, summarise
from crowdnav.policies import DStarLitePolicy

__all__ = ["COLLISION_WEIGHTS", "HORIZONS", "planner_points", "point"]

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
                   step_cap: int = 200) -> pd.DataFrame:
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
                               n_jobs=n_jobs, step_cap=step_cap)
            rows.append(point(records, robot="D* Lite", predictor=name,
                              horizon=horizon if predictor is not None else None))
    return pd.DataFrame(rows)
