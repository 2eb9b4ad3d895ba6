"""Prediction errors (paper, section V-A) on windows of true and predicted futures.

All functions take ``true`` and ``pred`` of shape ``(n, 5, 2)`` in px (the
positions at ``t+1 .. t+5``).

* :func:`nmse`: the paper's formula,
  ``mean_i sqrt(((x_i - x̂_i) / 1920)^2 + ((y_i - ŷ_i) / 1080)^2)`` over
  every window and step -- despite its name a mean normalised *distance*.
* :func:`skill_score`: ``1 - SSE(model) / SSE(constant position)``, what
  the authors' published code reports (0.246 / 0.259 / 0.265 for 20 / 30 /
  40 trees): the paper's "RFR 0.27" is this number, not the formula.
* :func:`ade`, :func:`fde`: average and final displacement in px, cells or
  (approximate) metres.
* :func:`next_cell_hit_rate`: how often the predicted cell at ``t+1`` is the
  true one, the quantity a one-step planner lives on.
"""

from __future__ import annotations

import time

import numpy as np
import pandas as pd

from crowdnav import grid

__all__ = [
    "ade",
    "evaluate_predictors",
    "error_by_horizon",
    "error_table",
    "fde",
    "next_cell_hit_rate",
    "nmse",
    "nmse_per_window",
    "px_to_world",
    "skill_score",
]

UNITS = ("px", "cells", "m")


def _pair(true, pred) -> tuple[np.ndarray, np.ndarray]:
    true = np.asarray(true, dtype=np.float64)
    pred = np.asarray(pred, dtype=np.float64)
    if true.shape != pred.shape or true.ndim != 3 or true.shape[2] != 2:
        raise ValueError(
            f"true and pred must both be (n, steps, 2), got {true.shape}, {pred.shape}"
        )
    return true, pred


def nmse(true, pred) -> float:
    """The paper's "NMSE" (section V-A): mean normalised Euclidean error."""
    true, pred = _pair(true, pred)
    d = (true - pred) / np.array([grid.WIDTH_PX, grid.HEIGHT_PX])
    return float(np.sqrt((d**2).sum(axis=-1)).mean())


def nmse_per_window(true, pred) -> np.ndarray:
    """:func:`nmse` of each window apart (its five steps averaged): the samples a paired
    comparison of two predictors on the same windows resamples
    (:func:`crowdnav.stats.compare_samples`)."""
    true, pred = _pair(true, pred)
    d = (true - pred) / np.array([grid.WIDTH_PX, grid.HEIGHT_PX])
    return np.sqrt((d**2).sum(axis=-1)).reshape(len(true), -1).mean(axis=1)


def skill_score(true, pred, current) -> float:
    """``1 - SSE(pred) / SSE(constant position)``; 0 for standing still, 1 perfect."""
    true, pred = _pair(true, pred)
    still = np.repeat(np.asarray(current, dtype=np.float64)[:, None], true.shape[1], axis=1)
    reference = ((true - still) ** 2).sum()
    if reference == 0:
        raise ValueError("every pedestrian stands still: the skill score is undefined")
    return float(1 - ((true - pred) ** 2).sum() / reference)


def px_to_world(xy, homography) -> np.ndarray:
    """px ``(..., 2)`` as ``(x, y)`` to approximate metres with the scene homography.

    ``H.json`` takes pixels in ``(y, x)`` order, and OpenTraj's loader scales
    its output by 0.8; both are followed here, so the metres are only as
    good as that calibration.
    """
    xy = np.asarray(xy, dtype=np.float64)
    h = np.asarray(homography, dtype=np.float64)
    flat = xy.reshape(-1, 2)
    p = np.column_stack([flat[:, 1], flat[:, 0], np.ones(len(flat))]) @ h.T
    return (0.8 * p[:, :2] / p[:, 2:3]).reshape(xy.shape)


def _distances(true, pred, units: str, homography) -> np.ndarray:
    true, pred = _pair(true, pred)
    if units == "px":
        return np.linalg.norm(true - pred, axis=-1)
    if units == "cells":
        return np.linalg.norm(true - pred, axis=-1) / grid.CELL_PX
    if units == "m":
        if homography is None:
            raise ValueError("units='m' needs the homography (crowdnav.data.load_homography())")
        world = px_to_world(true, homography) - px_to_world(pred, homography)
        return np.linalg.norm(world, axis=-1)
    raise ValueError(f"units must be one of {UNITS}, got {units!r}")


def ade(true, pred, units: str = "px", homography=None) -> float:
    """Average displacement error over every window and step."""
    return float(_distances(true, pred, units, homography).mean())


def fde(true, pred, units: str = "px", homography=None) -> float:
    """Final displacement error, at the last step of the horizon."""
    return float(_distances(true, pred, units, homography)[:, -1].mean())


def error_by_horizon(true, pred, units: str = "px", homography=None) -> np.ndarray:
    """Mean displacement error at each step ahead, shape ``(steps,)``."""
    return _distances(true, pred, units, homography).mean(axis=0)


def next_cell_hit_rate(true, pred) -> float:
    """Share of windows whose predicted cell at ``t+1`` is the true cell."""
    true, pred = _pair(true, pred)
    return float((grid.px_to_cell(true[:, 0]) == grid.px_to_cell(pred[:, 0])).all(axis=1).mean())


def error_table(windows, predictions: dict, homography=None):
    """Every metric for every predictor on the same windows.

    Parameters
    ----------
    windows : crowdnav.features.Windows
    predictions : dict of str to ndarray (n, 5, 2)
    homography : array_like, optional
        Adds the metre columns.

    Returns
    -------
    pandas.DataFrame
        One row per predictor.
    """
    rows = []
    for name, pred in predictions.items():
        row = {
            "predictor": name,
            "NMSE (paper formula)": nmse(windows.future, pred),
            "skill score": skill_score(windows.future, pred, windows.current),
            "ADE (px)": ade(windows.future, pred),
            "FDE (px)": fde(windows.future, pred),
            "ADE (cells)": ade(windows.future, pred, "cells"),
            "FDE (cells)": fde(windows.future, pred, "cells"),
        }
        if homography is not None:
            row["ADE (m)"] = ade(windows.future, pred, "m", homography)
            row["FDE (m)"] = fde(windows.future, pred, "m", homography)
        row["next-cell hit rate"] = next_cell_hit_rate(windows.future, pred)
        rows.append(row)
    return pd.DataFrame(rows)


def evaluate_predictors(windows, predictors: dict, homography=None):
    """Run each predictor on the windows and tabulate every metric.

    Parameters
    ----------
    windows : crowdnav.features.Windows
    predictors : dict of str to crowdnav.predictors.Predictor
        Fitted predictors; each is called with the windows' ``ped_id`` and
        ``step`` too, so :class:`~crowdnav.predictors.Perfect` can look up.

    Returns
    -------
    table : pandas.DataFrame
        As :func:`error_table`, plus the seconds each predictor took.
    predictions : dict of str to ndarray (n, 5, 2)
    """
    predictions, seconds = {}, {}
    for name, predictor in predictors.items():
        start = time.perf_counter()
        predictions[name] = predictor.predict(windows.past, ped_id=windows.ped_id,
                                              step=windows.step)
        seconds[name] = time.perf_counter() - start
    table = error_table(windows, predictions, homography)
    table["predict seconds"] = table["predictor"].map(seconds)
    return table, predictions
