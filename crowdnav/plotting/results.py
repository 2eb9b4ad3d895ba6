"""Charts of results tables (:func:`crowdnav.results.table`, the ladder, the
prediction-quality sweep), with their intervals and the paper's values."""

from __future__ import annotations

import numpy as np

from crowdnav.plotting.style import STYLE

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

    ``axes``: two axes.  Left, the delay with its 95% interval and the paper's
    delay as a white diamond; right, SR, SP and MRP side by side with their
    intervals, on a log scale (they span four orders of magnitude), with the
    paper's counts as white diamonds (a marker, not a whisker, so that it is
    not read as an error bar).  Rows without paper values get no diamond.
    """
    paper_marker = {"marker": "D", "color": "black", "mfc": "white", "mew": 1.2,
                    "linestyle": "none", "zorder": 3}
    names = list(results.index)
    y = np.arange(len(names))
    ax = axes[0]
    values, err = _error_bars(results, "delay (%)")
    ax.barh(y, values, xerr=err, color="#4C72B0", alpha=0.85, capsize=2)
    ax.plot(results["delay (%) (paper)"].to_numpy(float), y, ms=6, label="paper",
            **paper_marker)
    ax.set_yticks(y, names)
    ax.invert_yaxis()
    ax.set(xlabel="delay (%)", title=title)
    ax.legend(loc="lower right")
    ax = axes[1]
    kinds = [("SR", "#55A868"), ("SP", "#C44E52"), ("MRP", "#8172B2")]
    width = 0.27
    for i, (kind, color) in enumerate(kinds):
        offset = (i - 1) * width
        values, err = _error_bars(results, kind)
        ax.barh(y + offset, values + 1, xerr=err, height=width, color=color, label=kind,
                capsize=1.5)
        ax.plot(results[f"{kind} (paper)"].to_numpy(float) + 1, y + offset, ms=4,
                label="paper" if i == 0 else None, **paper_marker)
    ax.set_xscale("log")
    ax.set_yticks(y, [""] * len(names))
    ax.invert_yaxis()
    ax.set(xlabel="collisions + 1 (white diamonds: the paper)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8, frameon=False)
    return axes


def quality_vs_navigation(axes, sweep, predictors, stats=("MRP", "delay (%)")):
    """Navigation against prediction quality: the noisy oracle as a curve with
    its 95% band, the real predictors as labelled points.

    Parameters
    ----------
    axes : sequence of matplotlib axes, one per statistic
    sweep, predictors : pandas.DataFrame
        :func:`crowdnav.results.table` rows with a ``hit rate`` column: the
        oracle at each ``p``, and the real predictors.
    """
    sweep = sweep.sort_values("hit rate")
    for ax, stat in zip(axes, stats):
        ax.fill_between(sweep["hit rate"].astype(float), sweep[f"{stat} low"].astype(float),
                        sweep[f"{stat} high"].astype(float), color="0.8", label="95% interval")
        ax.plot(sweep["hit rate"], sweep[stat], "-o", color="0.3", ms=4,
                label="noisy oracle (p = hit rate)")
        for i, (name, row) in enumerate(predictors.iterrows()):
            color = f"C{i}"
            ax.errorbar(row["hit rate"], row[stat],
                        yerr=[[row[stat] - row[f"{stat} low"]], [row[f"{stat} high"] - row[stat]]],
                        fmt="s", color=color, ms=6, capsize=2, label=name)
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


def ladder_lines(axes, ladder, paper: dict | None = None, stats=("delay (%)", "collisions"),
                 marks: dict | None = None):
    """The ladder from the authors' protocol to crowdnav's: each statistic
    per rung, one line per robot, with its bootstrap interval.

    Parameters
    ----------
    axes : sequence of matplotlib Axes
        One per statistic.
    ladder : pandas.DataFrame
        :func:`crowdnav.ladder.summarise` rows (``rung, name, robot`` and
        each statistic with ``low`` / ``high``).
    paper : dict, optional
        Robot -> {statistic: the paper's value}, drawn as a dotted line in
        the robot's colour.
    marks : dict, optional
        ``{rung: text}``: a dashed line just before each such rung, with its
        text (:data:`crowdnav.ladder.RUNG_MARKS`).
    """
    names = ladder.drop_duplicates("rung").set_index("rung")["name"]
    for ax, stat in zip(axes, stats):
        for i, (robot, rows) in enumerate(ladder.groupby("robot", sort=False)):
            rows = rows.sort_values("rung")
            # A robot whose last rung runs a real predictor says so in the legend.
            others = [m for m in dict.fromkeys(rows.get("method", rows["robot"])) if m != robot]
            label = robot + (f" (rung {int(rows['rung'].max())}: {others[-1].split(' (')[0]})"
                             if others else "")
            x = rows["rung"].astype(int) + (i - 1.5) * 0.08  # side by side, not on top
            line = ax.errorbar(x, rows[stat].astype(float),
                               yerr=[rows[stat] - rows[f"{stat} low"],
                                     rows[f"{stat} high"] - rows[stat]],
                               fmt="-o", ms=4, capsize=2, label=label)
            if paper and stat in paper.get(robot, {}):
                ax.axhline(paper[robot][stat], ls=":", lw=1, color=line[0].get_color())
        for rung, text in (marks or {}).items():
            if rung in names.index:
                ax.axvline(rung - 0.5, color="0.4", ls="--", lw=0.9)
                ax.text(rung - 0.45, 1.0, text, transform=ax.get_xaxis_transform(), fontsize=7,
                        va="top", ha="left", rotation=90, color="0.3")
        ax.set_xticks(names.index, [f"{r} {n}" for r, n in names.items()], rotation=40,
                      ha="right", fontsize=8)
        ax.set_ylabel(stat)
        ax.set_yscale("symlog", linthresh=10 if stat != "delay (%)" else 2)
        ax.set_ylim(bottom=min(0.0, float(ladder[f"{stat} low"].min())))
        ax.grid(axis="y", alpha=0.3)
    axes[0].legend(fontsize=8, title="dotted: the paper", title_fontsize=8)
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
