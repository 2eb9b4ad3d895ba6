"""Statistics: of the recording, for notebook 01 (paper, section III), the
one bootstrap over episodes that every table's intervals come from, and the
comparison of two robots by the difference of a statistic (:func:`compare`):
paired when they ran the same episodes, unpaired when they did not.

Each descriptive function takes :class:`crowdnav.data.Trajectories` loaded with
``fill_gaps="none"`` where the annotated points alone matter, and returns a
:class:`pandas.DataFrame` ready to show or save.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import pandas as pd

from crowdnav import grid, paper

__all__ = [
    "DIFFERENCES",
    "Difference",
    "bootstrap",
    "compare",
    "between_draws",
    "compare_pairs",
    "compare_samples",
    "differs",
    "neighbours",
    "time_split_parts",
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
    # A column holds counts and means: each count prints as a count (12684, not 12684.00).
    for column in ("crowdnav", "difference"):
        df[column] = pd.Series([int(v) if float(v).is_integer() else round(float(v), 2)
                                for v in df[column]], index=df.index, dtype=object)
    return df


def time_split_parts(split, trajectories) -> dict:
    """How many of ``trajectories`` each part of the time ``split``
    (:class:`crowdnav.splits.TimeSplit`) holds, and why the others belong to none.

    A trajectory belongs to a part when it lies wholly inside the part's window; the
    others either cross a boundary between two parts (``cross a boundary``) or, inside
    one part's window at its start, run past the end of the split's span (``past the
    span``; ``span end`` is the span's first step after it).
    """
    first, last = np.asarray(trajectories.first_step), np.asarray(trajectories.last_step)
    out = {part: int(split.mask(trajectories, part).sum())
           for part in ("train", "val", "test")}
    boundaries = (split.val_start, split.test_start)
    crosses = np.zeros(len(first), dtype=bool)
    for boundary in boundaries:
        crosses |= (first < boundary) & (last >= boundary)
    out["cross a boundary"] = int(crosses.sum())
    out["past the span"] = int((~crosses & (last >= split.n_steps)).sum())
    out["span end"] = int(split.n_steps)
    return out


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
    drawn in each resample of ``n`` draws with replacement.

    Read-only, and kept for the last few ``(n, n_resamples, seed)``: every table of a
    notebook resamples the same episode count with the same seed, and drawing the
    matrix costs more than using it."""
    return _weights(int(n), int(n_resamples), int(seed))


@functools.lru_cache(maxsize=4)
def _weights(n: int, n_resamples: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    out = rng.multinomial(n, np.full(n, 1 / n), size=n_resamples).astype(float)
    out.flags.writeable = False
    return out


def resampled(records, weights, statistics) -> dict:
    """Each of ``statistics`` for every row of episode ``weights``, at once.

    ``delay (%)`` is the paper's ratio of sums over the reached episodes;
    ``mean delay per episode (%)`` the mean over reached episodes with a
    non-zero optimum; ``success rate`` the reached share; ``collisions``
    :func:`collisions_of` summed; ``caused`` SP + MRP summed; ``timeouts`` and
    any other name the total of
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
            elif name == "caused":  # the collisions the robot causes: SP + MRP
                out[name] = weights @ records[["SP", "MRP"]].to_numpy(float).sum(axis=1)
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


# --------------------------------------------------------------------------
# two robots compared: an interval on the difference of a statistic


@dataclass(frozen=True)
class Difference:
    """How one statistic of a comparison is computed from per-episode records.

    A statistic is ``sum(numerator) / sum(denominator)`` over the drawn
    episodes, minus ``offset``, times ``scale``; without a denominator it is
    the plain sum.  ``numerator`` and ``denominator`` take the records of the
    robot and a mask of the episodes that count (all of them, or those both
    robots reached, ``both_reached``) and return one value per episode.
    """

    name: str
    numerator: object
    denominator: object = None
    offset: float = 0.0
    scale: float = 1.0
    both_reached: bool = False
    text: str = ""


def _count(*columns):
    def per_episode(records, counted):
        return records[list(columns)].to_numpy(float).sum(axis=1) * counted
    return per_episode


def _column(name):
    return lambda records, counted: records[name].to_numpy(float) * counted


def _ones(records, counted):
    return counted.astype(float)


DIFFERENCES = {d.name: d for d in (
    Difference("MRP", _count("MRP"), text="MRP collisions, summed over the episodes"),
    Difference("caused", _count("SP", "MRP"),
               text="collisions the robot causes, SP + MRP, summed over the episodes"),
    Difference("SR", _count("SR")), Difference("SP", _count("SP")),
    Difference("held", _count("held")), Difference("swaps", _count("swaps")),
    Difference("their count", _column("collisions"),
               text="the authors' one collision count (their loop), summed"),
    Difference("delay (%)", _column("steps"), _column("optimal_steps"), 1.0, 100.0,
               both_reached=True,
               text="the paper's delay, sum of steps / sum of optimal steps - 1, over the "
                    "episodes BOTH robots reached"),
    Difference("success rate", _column("reached"), _ones,
               text="the share of episodes that reached the goal"),
)}
"""The statistics :func:`compare` knows, by name."""


def _episode_ids(records) -> np.ndarray:
    return (records["episode"] if "episode" in records else records.index).to_numpy()


def _check_same_episodes(a, b, paired: bool) -> None:
    if not paired:
        return
    if len(a) != len(b) or not np.array_equal(_episode_ids(a), _episode_ids(b)):
        raise ValueError(f"a paired comparison needs the same episodes in the same order: "
                         f"got {len(a)} and {len(b)} episodes with different ids; compare "
                         "them with paired=False")
    # Not the optimal steps: a protocol may measure the same episode's optimum anew
    # (the ladder's rung 1).
    if "start_step" in a and "start_step" in b and not np.array_equal(
            a["start_step"].to_numpy(), b["start_step"].to_numpy()):
        raise ValueError("a paired comparison needs the same episodes: their 'start_step' "
                         "differ; compare them with paired=False")


def _statistic(d: Difference, records, counted, weights) -> np.ndarray:
    """``d`` of ``records`` under each row of episode ``weights`` (one row: the point)."""
    top = weights @ d.numerator(records, counted)
    if d.denominator is None:
        return top * d.scale
    with np.errstate(invalid="ignore", divide="ignore"):
        return (top / (weights @ d.denominator(records, counted)) - d.offset) * d.scale


def _masks(d: Difference, a, b, paired: bool):
    reached_a, reached_b = (r["reached"].to_numpy(bool) for r in (a, b))
    if not d.both_reached:
        return np.ones(len(a), bool), np.ones(len(b), bool)
    if paired:
        both = reached_a & reached_b
        return both, both
    return reached_a, reached_b


def compare(a, b, statistics=("caused", "MRP", "delay (%)"), paired: bool = True,
            n_resamples: int = 2000, level: float = 0.95, seed: int = 0) -> pd.DataFrame:
    """Percentile bootstrap interval of ``b - a`` for each statistic: two robots,
    compared episode by episode.

    **Paired** (the same episodes on both sides, the ladder's rungs and Table I's
    rows): each resample draws the episodes once, with replacement, and both robots'
    statistics are recomputed on that one draw, so that what the two share (a crowded
    episode is hard for either) cancels in the difference (Efron and Tibshirani, *An
    Introduction to the Bootstrap*, 1993, ch. 6-7).  **Unpaired** (``paired=False``,
    different episode sets such as two generator seeds): each side is drawn on its own.

    Delay is the paper's ratio of sums (``docs/design.md``, "Delay"), taken in a
    paired comparison over the episodes **both** robots reached, so that an episode
    one robot failed neither lengthens nor shortens the other's delay; how many
    episodes that leaves out is ``left out``, and the failures are compared by
    ``success rate``.  Unpaired, each robot's delay is over its own reached episodes.

    Parameters
    ----------
    a, b : pandas.DataFrame
        Per-episode records (crowdnav's simulator or the authors' loop).  Paired,
        the same episodes in the same order (``episode`` and ``start_step``
        checked): ``ValueError`` otherwise.
    statistics : sequence of str
        Names of :data:`DIFFERENCES`.
    paired : bool
    n_resamples, level, seed
        Resamples, coverage in ``(0, 1)``; the same seed gives the same interval
        bit for bit.

    Returns
    -------
    pandas.DataFrame
        Indexed by statistic: ``a``, ``b`` and ``difference`` (``b - a``) on the
        episodes the statistic is taken over (all of them, but for delay: paired,
        those both robots reached; unpaired, each robot's own), ``low`` and ``high``
        of the difference, ``differs`` (the interval excludes zero), ``episodes`` and
        ``left out`` (the episodes, of either side, that the statistic did not use).
    """
    if not 0 < level < 1:
        raise ValueError(f"level must be in (0, 1), got {level}")
    if len(a) == 0 or len(b) == 0:
        raise ValueError("no records to compare")
    unknown = [s for s in statistics if s not in DIFFERENCES]
    if unknown:
        raise ValueError(f"unknown statistics {unknown}: known are {sorted(DIFFERENCES)}")
    _check_same_episodes(a, b, paired)
    seeds = np.random.SeedSequence(seed).generate_state(2)
    w_a = resample_weights(len(a), n_resamples, int(seeds[0]))
    w_b = w_a if paired else resample_weights(len(b), n_resamples, int(seeds[1]))
    tail = (1 - level) / 2 * 100
    rows = {}
    for name in statistics:
        d = DIFFERENCES[name]
        m_a, m_b = _masks(d, a, b, paired)
        point_a = _statistic(d, a, m_a, np.ones((1, len(a))))[0]
        point_b = _statistic(d, b, m_b, np.ones((1, len(b))))[0]
        spread = _statistic(d, b, m_b, w_b) - _statistic(d, a, m_a, w_a)
        low, high = (np.nanpercentile(spread, [tail, 100 - tail]) if np.isfinite(spread).any()
                     else (np.nan, np.nan))
        rows[name] = {"a": point_a, "b": point_b, "difference": point_b - point_a,
                      "low": float(low), "high": float(high),
                      "differs": bool(low > 0 or high < 0),
                      "episodes": len(a) if paired else len(a) + len(b),
                      "left out": int((~m_a).sum()) if paired
                      else int((~m_a).sum() + (~m_b).sum())}
    return pd.DataFrame(rows).T.rename_axis("statistic")


def differs(comparison: pd.DataFrame, statistic: str) -> bool:
    """Whether ``statistic``'s interval in a :func:`compare` table excludes zero."""
    return bool(comparison.loc[statistic, "differs"])


def compare_pairs(records: dict, pairs, statistics=("caused", "MRP", "delay (%)",
                                                    "success rate"),
                  n_resamples: int = 2000, seed: int = 0) -> pd.DataFrame:
    """:func:`compare` (paired) of each ``(a, b)`` of ``pairs`` whose two methods are both
    in ``records``: one row per pair and statistic, ``a``, ``b`` the methods' names.

    Parameters
    ----------
    records : dict of str to pandas.DataFrame
        Per-episode records by method, all on the same episodes (Table I's block).
    pairs : iterable of (str, str)
    """
    rows = []
    for a, b in pairs:
        if a in records and b in records:
            out = compare(records[a], records[b], statistics, n_resamples=n_resamples,
                          seed=seed)
            rows.append(out.rename(columns={"a": "value a", "b": "value b"})
                        .reset_index().assign(a=a, b=b))
    columns = ["a", "b", "statistic", "value a", "value b", "difference", "low", "high",
               "differs", "episodes", "left out"]
    if not rows:
        return pd.DataFrame(columns=columns)
    return pd.concat(rows, ignore_index=True)[columns]


def compare_samples(a, b, n_resamples: int = 2000, level: float = 0.95,
                    seed: int = 0) -> dict:
    """Paired percentile bootstrap of ``mean(b) - mean(a)`` over samples that both
    sides share (notebook 03: two predictors' errors on the same test windows).

    Each resample draws the samples once, with replacement (:func:`resample_weights`),
    and takes both means on that one draw, as :func:`compare` does for episodes.

    Parameters
    ----------
    a, b : array-like of float
        One value per sample, the same samples in the same order: ``ValueError``
        when their lengths differ or a value is not finite.
    n_resamples, level, seed

    Returns
    -------
    dict
        ``a, b`` (the means), ``difference`` (``b - a``), ``low, high`` (the interval)
        and ``differs`` (the interval excludes zero).
    """
    a, b = (np.asarray(x, dtype=float).ravel() for x in (a, b))
    if len(a) != len(b) or not len(a):
        raise ValueError(f"compare_samples: a has {len(a)} samples and b {len(b)}; "
                         "expected the same samples on both sides")
    if not (np.isfinite(a).all() and np.isfinite(b).all()):
        raise ValueError("compare_samples: a value is not finite")
    if not 0 < level < 1:
        raise ValueError(f"level must be in (0, 1), got {level}")
    weights = resample_weights(len(a), n_resamples, seed)
    spread = weights @ (b - a) / len(a)
    tail = (1 - level) / 2 * 100
    low, high = np.percentile(spread, [tail, 100 - tail])
    return {"a": float(a.mean()), "b": float(b.mean()), "difference": float((b - a).mean()),
            "low": float(low), "high": float(high), "differs": bool(low > 0 or high < 0)}


def neighbours(samples: dict, n_resamples: int = 2000, level: float = 0.95,
               seed: int = 0) -> dict:
    """:func:`compare_samples` of each method against the next in the order of their
    means, the lower one as ``a``: what a ranking may claim (notebook 03 ranks the
    predictors by NMSE on the same test windows, and states an order only where this
    interval excludes zero).

    ``samples``: method -> one value per sample, the same samples for every method.
    Returns ``{(lower, higher): compare_samples(...)}`` for each neighbouring pair.
    """
    order = sorted(samples, key=lambda name: float(np.mean(samples[name])))
    return {(lower, higher): compare_samples(samples[lower], samples[higher], n_resamples,
                                             level, seed)
            for lower, higher in zip(order, order[1:])}


def between_draws(first: dict, second: dict, statistics=("caused", "MRP", "delay (%)"),
                  names=("draw 1", "draw 2"), n_resamples: int = 2000,
                  seed: int = 0) -> pd.DataFrame:
    """How far each method's statistics move between two draws of episodes (two
    generator seeds): :func:`compare`, unpaired, for each method in both ``first`` and
    ``second``.

    Returns
    -------
    pandas.DataFrame
        One row per method and statistic: ``method, statistic, <names[0]> value,
        <names[1]> value, difference, low, high, differs``.
    """
    rows = []
    for method in [m for m in first if m in second]:
        out = compare(first[method], second[method], statistics, paired=False,
                      n_resamples=n_resamples, seed=seed)
        for stat, r in out.iterrows():
            rows.append({"method": method, "statistic": stat, f"{names[0]} value": r["a"],
                         f"{names[1]} value": r["b"], "difference": r["difference"],
                         "low": r["low"], "high": r["high"], "differs": r["differs"]})
    return pd.DataFrame(rows)
