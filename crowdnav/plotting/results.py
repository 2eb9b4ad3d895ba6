"""Charts of results tables (:func:`crowdnav.results.table`, the ladder, the
prediction-quality sweep), with their intervals and the paper's values."""

from __future__ import annotations

import numpy as np
from matplotlib.lines import Line2D
from matplotlib.ticker import FormatStrFormatter, LogLocator, NullFormatter

from crowdnav.plotting.style import STYLE, label

__all__ = [
    "horizon_lines",
    "ladder_lines",
    "quality_vs_navigation",
    "results_bars",
    "selection_bars",
]


def _error_bars(results, stat):
    values = results[stat].to_numpy(float)
    low = results[f"{stat} low"].to_numpy(float)
    high = results[f"{stat} high"].to_numpy(float)
    return values, np.vstack([values - low, high - values])


def results_bars(axes, results, title: str = ""):
    """Delay and collisions per method, from :func:`crowdnav.results.table`.

    ``axes``: two axes.  Left, the delay with its 95% interval and the paper's delay as
    a hollow diamond, on a log axis: the delays run from about 1% to some 200%, and on a
    linear axis the largest squeezes the others flat.  Right, SR, SP and MRP side by side
    with their intervals, on an axis linear up to 1 and logarithmic above (they span four
    orders of magnitude, and 0 must stay visible: the paper's zeros are diamonds at 0,
    left of the axis' start, not on its edge).  A point and its whisker, not a bar, so
    that neither axis needs a base.  Rows without paper values get no diamond.  The
    diamonds are hollow and drawn under crowdnav's points, so that a value of crowdnav's
    equal to the paper's (both 0) shows both.
    """
    paper_marker = {"marker": "D", "color": "black", "mfc": "none", "mew": 1.2,
                    "linestyle": "none", "zorder": 3}
    ours = {"zorder": 4}  # on top of the paper's diamond
    names = [label(name) for name in results.index]
    y = np.arange(len(names))
    ax = axes[0]
    values, err = _error_bars(results, "delay (%)")
    ax.errorbar(values, y, xerr=err, fmt="o", color="#4C72B0", ms=5, capsize=2, **ours)
    ax.plot(results["delay (%) (paper)"].to_numpy(float), y, ms=6, label="paper",
            **paper_marker)
    if np.nanmin(values - err[0]) > 0:
        ax.set_xscale("log")
        # Ticks at 1, 2, 5 of each decade, as plain numbers: a block whose delays all lie
        # within one decade still shows a scale.
        ax.xaxis.set_major_locator(LogLocator(subs=(1, 2, 5)))
        ax.xaxis.set_major_formatter(FormatStrFormatter("%g"))
        scale = "log axis"
    else:  # a zero delay (or interval) cannot sit on a log axis
        ax.set_xscale("symlog", linthresh=1)
        scale = "linear to 1, then log"
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_yticks(y, names)
    _row_bands(ax, y)
    ax.invert_yaxis()
    # The paper's marker is named in the right panel's legend: a legend here sits on the data.
    ax.set(xlabel=f"delay (%), {scale}; hollow diamond: the paper's", title=title)
    ax.grid(axis="x", alpha=0.3)
    ax = axes[1]
    kinds = [("SR", "#55A868"), ("SP", "#C44E52"), ("MRP", "#8172B2")]
    width = 0.27
    for i, (kind, color) in enumerate(kinds):
        offset = (i - 1) * width
        values, err = _error_bars(results, kind)
        ax.errorbar(values, y + offset, xerr=err, fmt="s", color=color, ms=4, capsize=1.5,
                    label=kind, **ours)
        # Larger than the value's marker and hollow: a value of 0 inside a paper's 0 shows.
        ax.plot(results[f"{kind} (paper)"].to_numpy(float), y + offset, ms=7,
                label="paper" if i == 0 else None, **paper_marker)
    ax.set_xscale("symlog", linthresh=1)
    ax.set_xlim(left=-0.6)
    ax.set_yticks(y, [""] * len(names))
    _row_bands(ax, y)
    ax.invert_yaxis()
    ax.set(xlabel="SR, SP, MRP (linear to 1, then log)")
    ax.grid(axis="x", alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8, frameon=False)
    return axes


def _row_bands(ax, y):
    """Every other row shaded, so that the markers offset around a row (SR, SP, MRP) are
    read as that row's, however tall the panel."""
    for row in y[::2]:
        ax.axhspan(row - 0.5, row + 0.5, color="0.93", zorder=0, lw=0)
    ax.set_ylim(-0.5, len(y) - 0.5)


PREDICTOR_MARKERS = ("s", "D", "o", "v", "P")
"""One marker shape per real predictor: their points lie close together."""

CURVE_COLOURS = ("#5e3c99", "#8c510a")
"""Dark, so that the thresholds written beside a swept curve can be read."""


def quality_vs_navigation(axes, sweep, predictors, stats=("MRP", "delay (%)"), curves=None):
    """Navigation against prediction quality: the noisy oracle as a curve with
    its 95% band, the real predictors as labelled points, and a thresholded
    predictor's sweep as a dashed curve with each threshold written beside it.

    Parameters
    ----------
    axes : sequence of matplotlib axes, one per statistic
    sweep, predictors : pandas.DataFrame
        :func:`crowdnav.results.table` rows with a ``hit rate`` column: the
        oracle at each ``p``, and the real predictors.
    curves : dict of str to pandas.DataFrame, optional
        Label to rows of the same kind with a ``tau`` column (one per threshold).
    """
    sweep = sweep.sort_values("hit rate")
    for ax, stat in zip(axes, stats):
        ax.fill_between(sweep["hit rate"].astype(float), sweep[f"{stat} low"].astype(float),
                        sweep[f"{stat} high"].astype(float), color="0.8", label="95% interval")
        ax.plot(sweep["hit rate"], sweep[stat], "-o", color="0.3", ms=4,
                label="noisy oracle (p = hit rate)")
        for j, (name, curve) in enumerate((curves or {}).items()):
            curve = curve.sort_values("hit rate")
            line, = ax.plot(curve["hit rate"], curve[stat], "--^", ms=4, zorder=2,
                            color=CURVE_COLOURS[j % len(CURVE_COLOURS)],
                            label=f"{name} (τ: right panel)")
            # The thresholds written once, in the delay panel, where the curve spreads them
            # out (on the log MRP axis they crowd together).
            for _, row in (curve.iterrows() if stat == "delay (%)" else ()):
                ax.annotate(f"τ={row['tau']:g}", (row["hit rate"], row[stat]), fontsize=6.5,
                            xytext=(5, -9), textcoords="offset points", color=line.get_color())
        # The real predictors lie close together: each named at the end of a leader line,
        # fanned out to the left, so that neither the markers nor their names overlap.
        for i, (name, row) in enumerate(predictors.iterrows()):
            color = f"C{i}"
            ax.errorbar(row["hit rate"], row[stat],
                        yerr=[[row[stat] - row[f"{stat} low"]], [row[f"{stat} high"] - row[stat]]],
                        fmt=PREDICTOR_MARKERS[i % len(PREDICTOR_MARKERS)], color=color, ms=6,
                        mec="white", mew=0.8, capsize=2, label=name, zorder=4)
            ax.annotate(label(name).removeprefix("D* Lite + "), (row["hit rate"], row[stat]),
                        xytext=(-95, 34 - 15 * i) if stat == "delay (%)" else
                        (-110, -40 - 14 * i), textcoords="offset points", fontsize=7,
                        color=color, arrowprops={"arrowstyle": "-", "color": color, "lw": 0.6})
        ax.set(xlabel="occupancy hit rate (share of next-step occupied cells marked)", ylabel=stat)
        if stat != "delay (%)":
            ax.set_yscale("symlog", linthresh=10)
    axes[0].legend(fontsize=8)
    return axes


def horizon_lines(ax, results, stat: str):
    """A statistic against the horizon, one line per predictor.

    ``results``: :func:`crowdnav.results.table` rows with ``predictor`` and
    ``horizon`` columns.
    """
    for name, rows in results.groupby("predictor", sort=False):
        rows = rows.sort_values("horizon")
        h = rows["horizon"].astype(int)
        ax.errorbar(h, rows[stat].astype(float),
                    yerr=[rows[stat] - rows[f"{stat} low"], rows[f"{stat} high"] - rows[stat]],
                    fmt="-o", capsize=3, label=name)
    ax.set(xlabel="horizon (steps of prediction used)", ylabel=stat, xticks=[1, 2, 3, 4, 5])
    ax.legend(fontsize=8)
    return ax


LADDER_COUNTS = ("their count", "caused")
"""The ladder's two collision counts (:data:`crowdnav.ladder.COUNTS`): drawn in one panel,
solid and dashed, never joined across the rung where the rule changes."""


def _moved(changes, robot: str, stat: str, compared_only: bool = False) -> set:
    """The rungs where ``robot``'s ``stat`` differs from the rung before (paired test);
    ``compared_only``: the rungs where it was compared at all (not the first rung, nor
    the first of a count, where there is nothing of the same kind before)."""
    if changes is None:
        return set()
    rows = changes[(changes["robot"] == robot) & (changes["statistic"] == stat)]
    if "compared" in rows:
        rows = rows[rows["compared"].astype(bool)]
    if not compared_only:
        rows = rows[rows["differs"].astype(bool)]
    return set(rows["rung"].astype(int))


def _ladder_label(robot: str, rows) -> str:
    """A ladder robot's legend entry: the robot, and what it is where the ladder renames
    it (a real predictor for an oracle at the last rung; the Baseline's blocking rule)."""
    column = rows["method"] if "method" in rows else rows["robot"]
    spans = []
    for method in dict.fromkeys(column):
        if method == robot:
            continue
        rungs = rows.loc[column == method, "rung"].astype(int)
        name = (method.split(" (for ")[0] if " (for " in method
                else method.removeprefix(robot).strip(" ()"))
        at = (f"rung {rungs.min()}" if rungs.min() == rungs.max()
              else f"rungs {rungs.min()}-{rungs.max()}")
        spans.append(f"{name} at {at}" if name else at)
    return f"{robot} ({'; '.join(spans)})" if spans else robot


def ladder_lines(axes, ladder, paper: dict | None = None, marks: dict | None = None,
                 changes=None):
    """The ladder from the authors' protocol to crowdnav's: delay (left) and collisions
    (right) per rung, one colour per robot, with each value's bootstrap interval.

    Parameters
    ----------
    axes : sequence of two matplotlib Axes
    ladder : pandas.DataFrame
        :func:`crowdnav.ladder.summarise` rows (``rung, name, robot``, ``delay (%)`` and
        the two counts of :data:`LADDER_COUNTS`, each with ``low`` / ``high``).
    paper : dict, optional
        Robot -> {``delay (%)``, ``collisions``: the paper's value}, drawn as a dotted
        line in the robot's colour (the paper's count is the authors' count).
    marks : dict, optional
        ``{rung: text}``: a dashed line just before each such rung, its text above the
        panel (:data:`crowdnav.ladder.RUNG_MARKS`).
    changes : pandas.DataFrame, optional
        :func:`crowdnav.ladder.steps`: a filled marker where a value differs from the
        rung before by the paired test, a hollow one where the two cannot be told apart.
    """
    names = ladder.drop_duplicates("rung").set_index("rung")["name"]
    panels = (("delay (%)", ("delay (%)",)), ("collisions", LADDER_COUNTS))
    for ax, (title, columns) in zip(axes, panels):
        for i, (robot, rows) in enumerate(ladder.groupby("robot", sort=False)):
            rows = rows.sort_values("rung")
            color = f"C{i}"
            label = _ladder_label(robot, rows)
            for k, stat in enumerate(columns):
                part = rows[rows[stat].notna()]
                if part.empty:
                    continue
                x = part["rung"].astype(int).to_numpy() + (i - 1.5) * 0.08  # side by side
                y = part[stat].astype(float).to_numpy()
                ax.errorbar(x, y, yerr=[y - part[f"{stat} low"].astype(float),
                                        part[f"{stat} high"].astype(float) - y],
                            fmt="none", ecolor=color, capsize=2, lw=0.9)
                ax.plot(x, y, ls="-" if k == 0 else "--", color=color, lw=1.2,
                        label=label if k == 0 else None)
                rung = part["rung"].astype(int)
                moved = np.isin(rung, sorted(_moved(changes, robot, stat)))
                compared = np.isin(rung, sorted(_moved(changes, robot, stat, True)))
                ax.plot(x[moved], y[moved], "o", color=color, ms=5)
                ax.plot(x[compared & ~moved], y[compared & ~moved], "o", mfc="white", mec=color,
                        ms=5)
                ax.plot(x[~compared], y[~compared], "s", mfc="white", mec=color, ms=4)
            if paper and title in ("delay (%)", "collisions") and robot in paper:
                key = "delay (%)" if title == "delay (%)" else "collisions"
                if key in paper[robot]:
                    ax.axhline(paper[robot][key], ls=":", lw=1, color=color)
        for k, (rung, text) in enumerate((marks or {}).items()):
            if rung in names.index:
                ax.axvline(rung - 0.5, color="0.4", ls="--", lw=0.9)
                # Alternately left and right of their line: two marks two rungs apart
                # would run into each other if centred.
                ax.text(rung - 0.5, 1.01, text.replace(" changes here", "\nchanges"),
                        transform=ax.get_xaxis_transform(), fontsize=7, va="bottom",
                        ha="right" if k % 2 == 0 else "left", color="0.3")
        ax.set_xticks(names.index, [str(r) for r in names.index])
        ax.set_xlabel("rung (the table above names each)")
        lowest = float(np.nanmin(ladder[[f"{c} low" for c in columns]].to_numpy(float)))
        if title == "delay (%)" and lowest > 0:
            ax.set_yscale("log")
            ax.set_ylabel("delay (%), log scale")
        else:
            # Perfect prediction causes no collision at crowdnav's rungs: a log axis
            # cannot show 0, so the axis is linear up to 10 and says so.
            step = 1 if title == "delay (%)" else 10
            ax.set_yscale("symlog", linthresh=step)
            ax.set_ylim(bottom=0)
            ax.set_ylabel(f"{title} (linear below {step}, log above)")
        ax.grid(axis="y", alpha=0.3)
    axes[0].legend(fontsize=8, loc="upper left", bbox_to_anchor=(0.0, -0.16), ncol=1,
                   frameon=False, title="dotted line: the paper's value", title_fontsize=8)
    styles = [Line2D([], [], color="0.3", ls="-", label="their count (the authors' loop)"),
              Line2D([], [], color="0.3", ls="--", label="caused, SP + MRP (crowdnav's "
                     "simulator)"),
              Line2D([], [], color="0.3", ls="none", marker="o", label="differs from the "
                     "rung before (paired bootstrap)"),
              Line2D([], [], color="0.3", ls="none", marker="o", mfc="white",
                     label="cannot be told apart from it"),
              Line2D([], [], color="0.3", ls="none", marker="s", mfc="white", ms=4,
                     label="not compared (nothing of its kind before)")]
    axes[1].legend(handles=styles, fontsize=8, loc="upper left", bbox_to_anchor=(0.0, -0.16),
                   ncol=1, frameon=False)
    return axes


def selection_bars(axes, table, stats=("delay (%)", "collisions per 1000")):
    """The authors' 975 published episodes against all their generator's
    candidates: per robot, the two episode sets side by side with their
    bootstrap intervals, and the paper's value as a white diamond.

    Parameters
    ----------
    axes : sequence of matplotlib Axes
        One per statistic.
    table : pandas.DataFrame
        :func:`crowdnav.ladder.selection_table` rows.
    stats : sequence of str
        Columns of ``table`` with ``low`` / ``high`` (and ``(paper)``).
    """
    robots = list(dict.fromkeys(table["robot"]))
    sets = list(dict.fromkeys(table["episodes"]))
    x = np.arange(len(robots))
    width = 0.8 / len(sets)
    colors = STYLE["axes.prop_cycle"].by_key()["color"]
    for ax, stat in zip(axes, stats):
        for i, name in enumerate(sets):
            rows = table[table["episodes"] == name].set_index("robot").loc[robots]
            values, err = _error_bars(rows, stat)
            offset = (i - (len(sets) - 1) / 2) * width
            ax.bar(x + offset, values, width, yerr=err, capsize=3, color=colors[i],
                   alpha=0.85, label=name)
            paper = f"{stat} (paper)"
            if paper in rows and rows[paper].notna().any():
                ax.plot(x + offset, rows[paper].to_numpy(float), "D", color="black",
                        mfc="white", ms=6, mew=1.5, linestyle="none", zorder=3,
                        label="paper" if i == 0 else None)
        ax.set_xticks(x, robots)
        ax.set_ylabel(stat if stat != "collisions per 1000" else "collisions per 1000 finished")
        ax.grid(axis="y", alpha=0.3)
    axes[0].legend(fontsize=8)
    return axes
