"""Statistics: of the recording, for notebook 01 (paper, section III), and the
one bootstrap over episodes that every table's intervals come from.

Each descriptive function takes :class:`crowdnav.data.Trajectories` loaded with
``fill_gaps="none"`` where the annotated points alone matter, and returns a
:class:`pandas.DataFrame` ready to show or save.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from crowdnav import grid, paper

__all__ = [
    "bootstrap",
    "collisions_of",
    "interval",
    "resample_weights",
    "resampled",
    "cell_moves",
    "dataset_counts",
    "displacement_by_band",
    "gap_table",
    "one_step_pairs",
    "walkable_sweep",
]


def one_step_pairs(trajectories) -> np.ndarray:
    """Rows ``i`` such that rows ``i`` and ``i + 1`` are one pedestrian on
    consecutive steps: the per-step moves of the recording."""
    same = trajectories.row_trajectory[1:] == trajectories.row_trajectory[:-1]
    return np.flatnonzero(same & (np.diff(trajectories.step) == 1))


def dataset_counts(annotated_all, annotated_kept) -> pd.DataFrame:
    """The counts of section III, the paper's and ours side by side.

    Parameters
    ----------
    annotated_all : Trajectories
        Every file, ``min_length=1, fill_gaps="none"``.
    annotated_kept : Trajectories
        The paper's filter, ``min_length=10, fill_gaps="none"``.
    """
    pairs = one_step_pairs(annotated_all)
    mean_dx, mean_dy = np.abs(np.diff(annotated_all.xy, axis=0)[pairs]).mean(axis=0)
    rows = [
        ("trajectories", paper.DATASET["trajectories"], len(annotated_all)),
        ("kept with >= 10 points", paper.DATASET["kept with >= 10 points"], len(annotated_kept)),
        ("mean length (points)", paper.DATASET["mean length (points)"],
         round(float(annotated_kept.lengths.mean()), 2)),
        ("frames", paper.DATASET["frames"], annotated_all.n_steps),
        ("mean step dx (px)", paper.DATASET["mean step dx (px)"], round(float(mean_dx), 1)),
        ("mean step dy (px)", paper.DATASET["mean step dy (px)"], round(float(mean_dy), 1)),
    ]
    df = pd.DataFrame(rows, columns=["quantity", "paper", "crowdnav"])
    df["difference"] = df["crowdnav"] - df["paper"]
    return df


def gap_table(annotated, bins=(2, 6, 11, 26, 101)) -> pd.DataFrame:
    """Where trajectories skip steps: how many gaps of each length, and how
    far the pedestrian moved across them.

    A gap of ``g`` steps means two annotated points ``g`` steps apart.
    """
    same = annotated.row_trajectory[1:] == annotated.row_trajectory[:-1]
    gaps = np.diff(annotated.step)
    rows = np.flatnonzero(same & (gaps > 1))
    g = gaps[rows]
    jump = np.linalg.norm(annotated.xy[rows + 1] - annotated.xy[rows], axis=1)
    edges = [*bins, int(g.max()) + 1 if len(g) else bins[-1] + 1]
    out = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        m = (g >= lo) & (g < hi)
        out.append({
            "gap (steps)": f"{lo}-{hi - 1}",
            "gaps": int(m.sum()),
            "trajectories": int(len(np.unique(annotated.row_trajectory[rows[m]]))),
            "missing steps": int((g[m] - 1).sum()),
            "median move across gap (px)": float(np.median(jump[m])) if m.any() else np.nan,
            "median move per step (px)": float(np.median(jump[m] / g[m])) if m.any() else np.nan,
        })
    total = {
        "gap (steps)": "all", "gaps": len(g),
        "trajectories": int(len(np.unique(annotated.row_trajectory[rows]))),
        "missing steps": int((g - 1).sum()),
        "median move across gap (px)": float(np.median(jump)) if len(g) else np.nan,
        "median move per step (px)": float(np.median(jump / g)) if len(g) else np.nan,
    }
    return pd.DataFrame([*out, total])


def displacement_by_band(annotated, band_px: int = 120) -> pd.DataFrame:
    """Mean per-step |dx| and |dy| by horizontal image band (the perspective
    effect: people near the camera, at large y, cover more pixels)."""
    pairs = one_step_pairs(annotated)
    d = np.abs(annotated.xy[pairs + 1] - annotated.xy[pairs])
    band = np.minimum(annotated.xy[pairs, 1] // band_px, grid.HEIGHT_PX // band_px - 1).astype(int)
    df = pd.DataFrame({"band": band, "dx": d[:, 0], "dy": d[:, 1]})
    out = df.groupby("band").agg(
        mean_dx=("dx", "mean"), mean_dy=("dy", "mean"), moves=("dx", "size")
    )
    out.insert(0, "y (px)", [f"{b * band_px}-{(b + 1) * band_px}" for b in out.index])
    return out.reset_index(drop=True)


def cell_moves(annotated) -> pd.DataFrame:
    """Share of per-step moves that cross 0, 1, 2 or 3+ cells (Chebyshev)."""
    pairs = one_step_pairs(annotated)
    cells = annotated.cells
    k = np.minimum(grid.chebyshev(cells[pairs + 1], cells[pairs]), 3)
    counts = np.bincount(k, minlength=4)
    return pd.DataFrame({
        "cells moved": ["0", "1", "2", "3+"],
        "moves": counts,
        "share (%)": 100 * counts / counts.sum(),
    })


def walkable_sweep(trajectories, thresholds=(1, 2, 3, 5, 10, 20, 50, 100)) -> pd.DataFrame:
    """Walkable cells for each ``min_visitors`` threshold, and how many
    recorded pedestrian positions would fall on non-walkable cells."""
    counts = grid.visit_counts(trajectories)
    cells = trajectories.cells
    rows = []
    for k in thresholds:
        mask = grid.mask_from_counts(counts, k)
        outside = ~mask[cells[:, 0], cells[:, 1]]
        rows.append({
            "min_visitors": k,
            "walkable cells": int(mask.sum()),
            "walkable (%)": 100 * mask.mean(),
            "cells with >= k visitors": int((counts >= k).sum()),
            "positions off the mask (%)": 100 * outside.mean(),
        })
    return pd.DataFrame(rows)


# --------------------------------------------------------------------------
# the bootstrap over episodes, for every record schema


def collisions_of(records) -> pd.Series:
    """Collisions per episode: the authors' count where the records have it
    (their loop), else crowdnav's SR + SP + MRP + held (its simulator)."""
    if "collisions" in records:
        return records["collisions"]
    return records[["SR", "SP", "MRP", "held"]].sum(axis=1)


def resample_weights(n: int, n_resamples: int = 2000, seed: int = 0) -> np.ndarray:
    """``(n_resamples, n)`` multinomial counts: how often each of ``n`` episodes is
    drawn in each resample of ``n`` draws with replacement."""
    rng = np.random.default_rng(seed)
    return rng.multinomial(n, np.full(n, 1 / n), size=int(n_resamples)).astype(float)


def resampled(records, weights, statistics) -> dict:
    """Each of ``statistics`` for every row of episode ``weights``, at once.

    ``delay (%)`` is the paper's ratio of sums over the reached episodes;
    ``mean delay per episode (%)`` the mean over reached episodes with a
    non-zero optimum; ``success rate`` the reached share; ``collisions``
    :func:`collisions_of` summed; ``timeouts`` and any other name the total of
    that column (``timeout``, ``SR``, ...).
    """
    reached = records["reached"].to_numpy(bool)
    out = {}
    with np.errstate(invalid="ignore", divide="ignore"):
        for name in statistics:
            if name == "delay (%)":
                steps = records["steps"].to_numpy(float) * reached
                optimal = records["optimal_steps"].to_numpy(float) * reached
                out[name] = (weights @ steps / (weights @ optimal) - 1) * 100
            elif name == "mean delay per episode (%)":
                positive = reached & (records["optimal_steps"].to_numpy() > 0)
                ratio = np.zeros(len(records))
                ratio[positive] = (records["steps"].to_numpy(float)[positive]
                                   / records["optimal_steps"].to_numpy(float)[positive] - 1) * 100
                out[name] = weights @ ratio / (weights @ positive)
            elif name == "success rate":
                out[name] = weights @ reached / weights.sum(axis=1)
            elif name == "collisions":
                out[name] = weights @ collisions_of(records).to_numpy(float)
            else:
                column = "timeout" if name == "timeouts" else name
                out[name] = weights @ records[column].to_numpy(float)
    return out


def bootstrap(records, statistics, n_resamples: int = 2000, level: float = 0.95,
              seed: int = 0, omit_nan: bool = True) -> dict:
    """Percentile bootstrap intervals of ``statistics`` over episodes.

    Each resample draws as many episodes as there are, with replacement
    (:func:`resample_weights`), and recomputes each statistic from the drawn
    records (:func:`resampled`), so an interval says how much a statistic
    would move on another set of episodes from the same distribution.

    Parameters
    ----------
    records : pandas.DataFrame
        Per episode, from crowdnav's simulator or the authors' loop.
    statistics : sequence of str
        Names :func:`resampled` knows.
    n_resamples, level, seed
    omit_nan : bool, default True
        Resamples where a statistic is undefined (no reached episode) are
        left out of its percentiles (``numpy.nanpercentile``; all undefined:
        NaN); False keeps them (``numpy.percentile``: NaN when any is).

    Returns
    -------
    dict of str to (float, float)
        ``(low, high)`` per statistic.
    """
    if not 0 < level < 1:
        raise ValueError(f"level must be in (0, 1), got {level}")
    weights = resample_weights(len(records), n_resamples, seed)
    tail = (1 - level) / 2 * 100
    out = {}
    for name, values in resampled(records, weights, statistics).items():
        if not omit_nan:
            out[name] = tuple(np.percentile(values, [tail, 100 - tail]))
        elif np.isfinite(values).any():
            out[name] = tuple(np.nanpercentile(values, [tail, 100 - tail]))
        else:
            out[name] = (np.nan, np.nan)
    return out


def interval(records, n_resamples: int = 2000, level: float = 0.95, seed: int = 0) -> dict:
    """Delay and collisions with percentile bootstrap intervals over episodes
    (:func:`bootstrap`), for the authors' collision count too: a ladder row.

    A resample without a defined delay makes its interval NaN
    (``omit_nan=False``), rather than an interval of the others.

    Returns
    -------
    dict
        ``delay (%)``, ``collisions`` and each's ``low`` / ``high``;
        ``episodes``, ``timeouts``, and the totals of ``SR, SP, MRP, held``
        (NaN where the records have no such column).
    """
    reached = records["reached"].to_numpy(bool)
    steps = records["steps"].to_numpy(float) * reached
    optimal = records["optimal_steps"].to_numpy(float) * reached
    out = {"delay (%)": (steps.sum() / optimal.sum() - 1) * 100,
           "collisions": collisions_of(records).to_numpy(float).sum()}
    intervals = bootstrap(records, ("delay (%)", "collisions"), n_resamples, level, seed,
                          omit_nan=False)
    for key, (low, high) in intervals.items():
        out[f"{key} low"], out[f"{key} high"] = low, high
    out["episodes"] = len(records)
    out["timeouts"] = int((~reached).sum())
    for key in ("SR", "SP", "MRP", "held"):
        out[key] = int(records[key].sum()) if key in records else np.nan
    return out
