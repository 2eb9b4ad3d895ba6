"""Learning curves: Behavior-CNN's losses by epoch, the RL seeds' validation
statistics by training episode."""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = ["cnn_learning_curves", "frontier", "relative_curves", "seed_learning_curves"]


def cnn_learning_curves(ax, histories: dict, kept: dict | None = None):
    """Behavior-CNN's training and validation loss per epoch, one colour per
    protocol, with the kept (best) epoch marked by a star.

    ``histories``: protocol -> history (``epoch, train loss, validation loss``);
    ``kept``: protocol -> the epoch whose weights were kept.
    """
    for i, (name, h) in enumerate(histories.items()):
        colour = f"C{i}"
        ax.plot(h["epoch"], h["train loss"], "o-", ms=3, color=colour, label=f"{name}, train")
        ax.plot(h["epoch"], h["validation loss"], "s--", ms=3, color=colour,
                label=f"{name}, validation")
        best = (kept or {}).get(name)
        if best is not None and best in set(h["epoch"]):
            value = float(h.loc[h["epoch"] == best, "validation loss"].iloc[0])
            ax.plot([best], [value], "*", ms=12, color=colour, mec="k",
                    label=f"{name}, kept (epoch {best})")
    ax.set(xlabel="epoch", ylabel="masked squared error", yscale="log")
    ax.legend(fontsize=7)


def seed_learning_curves(axes, logs: dict, paper_budget: int | None = None,
                         stopped: dict | None = None, stats=("MRP", "SP", "delay (%)")):
    """Validation statistics of several seeds' trainings: each seed thin, and
    while every seed is still training, the mean over seeds (black) and the
    band from the lowest to the highest seed; the paper's budget (dotted) and
    each seed's stopping point (a cross) marked.

    ``logs``: seed -> training log (``episodes`` and the statistics), one row
    per validation; the k-th validations of the seeds are compared with each
    other (their episode counts can differ by the few episodes that end at
    once in the parallel environments).  ``stopped``: seed -> ``{"episodes": ...}``.
    """
    logs = {seed: log.reset_index(drop=True) for seed, log in logs.items()}
    shared = min(len(log) for log in logs.values())  # validations every seed has
    x = pd.concat({s: log["episodes"][:shared] for s, log in logs.items()}, axis=1).mean(axis=1)
    for ax, stat in zip(axes, stats):
        for seed, log in logs.items():
            ax.plot(log["episodes"], log[stat].astype(float), lw=0.8, alpha=0.7,
                    label=f"seed {seed}")
            stop = (stopped or {}).get(seed)
            if stop is not None and stop["episodes"] in set(log["episodes"]):
                ax.plot([stop["episodes"]],
                        [float(log.loc[log["episodes"] == stop["episodes"], stat].iloc[-1])],
                        "x", ms=8, color="k")
        joined = pd.concat({s: log[stat][:shared].astype(float) for s, log in logs.items()},
                           axis=1)
        if joined.shape[1] > 1:
            ax.fill_between(x, joined.min(axis=1), joined.max(axis=1), color="0.5", alpha=0.2,
                            lw=0, label="lowest to highest seed")
            ax.plot(x, joined.mean(axis=1), "k-", lw=1.6, label="mean over seeds")
        if paper_budget:
            ax.axvline(paper_budget, color="0.4", ls=":", lw=1, label="the paper's budget")
        ax.set(xlabel="training episodes", ylabel=f"{stat} (validation)")
    axes[0].plot([], [], "x", color="k", label="where a seed stopped")
    axes[0].legend(fontsize=7)


SEED_MARKERS = ("X", "P", "v", "D", "*")
"""One marker per seed of an RL design, so that its seeds are told apart."""


def frontier(ax, planner: pd.DataFrame, robots: pd.DataFrame | None = None):
    """MRP against delay: D* Lite's points joined per predictor (horizons 1..5,
    labelled ``h1`` .. ``h5``, each where it is clearest of the other points and labels,
    so that two points close together (h4 and h5) keep their labels apart), and the RL
    robots' points, one marker per seed (:mod:`crowdnav.frontier`).

    A planner point without a horizon (ignoring pedestrians) far above the others is
    written at the top edge with its value instead of stretching the axis: drawn to
    scale it squeezes the curves into a strip."""
    curves = planner[planner["horizon"].notna()]
    rest = planner[planner["horizon"].isna()]
    drawn = []
    for name, rows in curves.groupby("predictor", sort=False):
        rows = rows.sort_values("horizon")
        line, = ax.plot(rows["delay (%)"], rows["MRP"], marker="o", ms=4,
                        label=f"D* Lite + {name} (h: horizon)")
        drawn.append((rows, line.get_color()))
    points = [curves[["delay (%)", "MRP"]]]
    if robots is not None and len(robots):
        points.append(robots[["delay (%)", "MRP"]])
        for design, rows in robots.groupby("design", sort=False):
            for k, (_, row) in enumerate(rows.iterrows()):
                seed = row.get("seed")
                seed = f"seed {int(seed)}" if pd.notna(seed) else f"run {k}"
                ax.scatter([row["delay (%)"]], [row["MRP"]], s=45, color=f"C{2 + k}",
                           marker=SEED_MARKERS[k % len(SEED_MARKERS)], label=f"{design}, {seed}")
    shown = pd.concat(points)
    low, high = float(shown["MRP"].min()), float(shown["MRP"].max())
    pad = 0.12 * max(high - low, 1.0)
    top = high + 2 * pad
    ax.set_ylim(low - pad, top)
    for _, row in rest.iterrows():
        if float(row["MRP"]) > top:
            ax.plot([row["delay (%)"]], [top], "^", ms=7, color="0.3", clip_on=False)
            ax.annotate(f"D* Lite, {row['predictor']}: MRP {row['MRP']:.0f} (off the axis)",
                        (row["delay (%)"], top), textcoords="offset points", xytext=(6, -10),
                        fontsize=7, color="0.3")
        else:
            ax.scatter([row["delay (%)"]], [row["MRP"]], marker="^", color="0.3",
                       label=f"D* Lite, {row['predictor']}")
    ax.set_xlim(left=min(0.0, float(planner["delay (%)"].min())) - 0.5)
    # The limits are set: place the labels on the screen, clear of every point drawn.
    _horizon_labels(ax, drawn, shown[["delay (%)", "MRP"]].to_numpy(float))
    ax.set_xlabel("delay (%)")
    ax.set_ylabel("MRP collisions")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    return ax


LABEL_DIRECTIONS = np.array([(np.cos(a), np.sin(a)) for a in np.linspace(0, 2 * np.pi, 8,
                                                                         endpoint=False)])
"""The eight directions a horizon label may take from its point."""


def _horizon_labels(ax, curves, others, distance: float = 8.0):
    """``h1`` .. ``h5`` beside each curve's points (``curves``: (rows, colour) pairs),
    each in the one of :data:`LABEL_DIRECTIONS` whose label lies farthest (on the
    screen) from every point (``others`` and the curves') and every label placed before
    it: two close points (h4 and h5) get their labels on opposite sides."""
    points = ax.transData.transform(others)
    placed = []
    for rows, color in curves:
        values = rows[["delay (%)", "MRP"]].to_numpy(float)
        for (x, y), horizon in zip(values, rows["horizon"].astype(int)):
            at = ax.transData.transform([(x, y)])[0]
            # A label's centre sits about 1.6 x ``distance`` out (its text's size, in pixels).
            scale = 1.6 * distance * ax.figure.dpi / 72
            blocked = np.vstack([points, *placed]) if placed else points
            clear = [np.min(np.hypot(*(blocked - (at + scale * d)).T)) for d in
                     LABEL_DIRECTIONS]
            d = LABEL_DIRECTIONS[int(np.argmax(clear))]
            placed.append((at + scale * d)[None, :])
            ax.annotate(f"h{horizon}", (x, y), textcoords="offset points",
                        xytext=tuple(distance * d),
                        ha="left" if d[0] > 0.3 else "right" if d[0] < -0.3 else "center",
                        va="bottom" if d[1] > 0.3 else "top" if d[1] < -0.3 else "center",
                        fontsize=7, color=color)


RELATIVE_STATS = {"MRP": ("ratio", "MRP / untrained robot's"),
                  "SP": ("ratio", "SP / untrained robot's"),
                  "delay (%)": ("difference", "delay − untrained's (points)")}
"""How :func:`relative_curves` sets each statistic against the first validation:
a count as a ratio, the delay as a difference."""


def relative_curves(axes, logs: dict, stopped: dict, floor: int | None = None,
                    stats=tuple(RELATIVE_STATS)):
    """Validation statistics of several seeds' trainings against each seed's own
    first validation (the untrained robot's), by environment step.

    Set against the untrained robot, seeds validated on different episode sets
    (the dense set of :mod:`crowdnav.training.validation`, or an older one) share
    the axes: for the residual robot the untrained robot *is* D* Lite + its
    predictor, so a ratio below 1 is fewer collisions than the planner.  Each
    seed's stop (a cross), the checkpoint it kept (a circle) and the stopping
    rule's floor of steps (dotted) are marked.

    ``logs``: seed -> training log (``timesteps`` and the statistics, one row per
    validation, the first at 0 steps); ``stopped``: seed -> ``{"steps", "kept at
    steps"}`` (:func:`crowdnav.pinned.residual_robots`).
    """
    for ax, stat in zip(axes, stats):
        how, label = RELATIVE_STATS[stat]
        for i, (seed, log) in enumerate(logs.items()):
            values = log[stat].astype(float)
            first = values.iloc[0]
            y = values / first if how == "ratio" else values - first
            x = log["timesteps"] / 1e6
            ax.plot(x, y, lw=0.9, color=f"C{i}", label=f"seed {seed}")
            stop = stopped.get(seed, {})
            for key, marker in (("steps", "x"), ("kept at steps", "o")):
                at = log["timesteps"] == stop.get(key)
                if at.any():
                    ax.plot(x[at].iloc[-1:], y[at].iloc[-1:], marker, ms=7, color=f"C{i}",
                            mfc="none" if marker == "o" else None)
        ax.axhline(1.0 if how == "ratio" else 0.0, color="0.5", lw=0.8)
        if floor:
            ax.axvline(floor / 1e6, color="0.4", ls=":", lw=1, label="the rule's floor")
        ax.set(xlabel="environment steps (millions)", ylabel=label)
    axes[0].plot([], [], "x", color="k", label="where a seed stopped")
    axes[0].plot([], [], "o", color="k", mfc="none", label="the checkpoint kept")
    axes[0].legend(fontsize=7)
