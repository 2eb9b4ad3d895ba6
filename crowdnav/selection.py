"""Rung 0 without the planner filter: the authors' episode selection measured.

The 975 published episodes are the candidates of the authors' episode
generator (:func:`crowdnav.authors.generator_candidates`) on which their
Baseline robot finished within 5 s of wall clock, less 25 removed by hand.
:func:`unfiltered_records` runs each robot of the paper's D* Lite rows over
all the candidates in the authors' loop; :func:`selection_table` sets the
published episodes beside all of them, and :func:`describe_selection` says
in sentences what the selection does to the numbers.
"""

from __future__ import annotations

import time

import numpy as np
import pandas as pd

from crowdnav import authors, parallel
from crowdnav.authors import PAPER_ROBOTS, paper_values
from crowdnav.data import get_data_home
from crowdnav.stats import interval, resample_weights

__all__ = ["DRAW_FREE", "OUTCOMES", "ROBOTS", "SELECTION_SETS", "UNFILTERED_STEP_CAP",
           "describe_selection", "robot_unfiltered", "selection_table", "unfiltered_records"]

ROBOTS = tuple(PAPER_ROBOTS)
"""The paper's D* Lite rows as the ladder runs them."""

DRAW_FREE = tuple(name for name, robot in PAPER_ROBOTS.items() if robot.kind == "dummy")
"""The robots that draw no random numbers (the authors' dummy robot): their
episodes are independent of one another."""


UNFILTERED_STEP_CAP = 200
"""Steps after which an unfiltered run is stopped (``"capped"``).

The authors' loop has no such limit; their generator killed a Baseline run
after 5 s of wall clock instead.  Measured on all 2,772 candidates (with a
cap of 5000 for the Perfect and Baseline robots, of 200 for all four), every
run either finishes within 63 steps (at most 12 beyond its optimum) or ends
in a path-extraction cycle; none reaches the cap.  200 steps -- crowdnav's
simulator cap, three times the slowest finish -- thus changes no result here
and only guards against a run that would never end, by counting steps, so
that a capped run would be the same on every machine."""

OUTCOMES = ("finished", "cycle", "capped")
"""How an unfiltered run ends: at the goal, in the authors' path extraction
revisiting a cell (their code would loop for ever), or at the step cap."""

SELECTION_SETS = ("published", "all candidates")  # the count is in the candidates column

PUBLISHED = 975
"""The authors' published episodes: fewer finished (a smoke run's few) and no difference
between the sets is stated."""


def robot_unfiltered(robot: str, data_home, n=None, seed: int = 0,
                     step_cap: int | None = UNFILTERED_STEP_CAP, part=(0, 1)) -> pd.DataFrame:
    """One robot over the generator's candidates (one worker's job of
    :func:`unfiltered_records`).

    ``part = (k, m)`` runs only every ``m``-th candidate from the ``k``-th:
    a share of the work for a robot that draws no random numbers (whose
    episodes do not depend on the ones run before them)."""
    clock = time.process_time()
    candidates = authors.generator_candidates(data_home)
    if n is not None:
        candidates = candidates.iloc[:int(n)]
    k, m = part
    if m > 1 and robot not in DRAW_FREE:
        raise ValueError(f"{robot} draws from one stream through the candidates; "
                         "it cannot be split")
    candidates = candidates.iloc[k::m]
    paper = PAPER_ROBOTS[robot]
    obstacles = authors.obstacle_rule(paper.kind, paper.keep or 1.0)
    crowd, static = authors.load_crowd(data_home), authors.static_cells()
    rs = np.random.RandomState(seed)
    rows = []
    for e in candidates.itertuples():
        row = {"steps": pd.NA, "collisions": pd.NA, "outcome": "cycle"}
        try:
            result = authors.run_episode(crowd, static, e.start_step, (e.start_row, e.start_col),
                                         (e.goal_row, e.goal_col), obstacles, rs,
                                         step_cap=step_cap)
        except authors.PathCycleError:
            pass  # the draws made before it stay drawn: the stream goes on from there
        else:
            row = {"steps": result["steps"], "collisions": result["collisions"],
                   "outcome": "capped" if result["timeout"] else "finished"}
        rows.append(row)
    out = pd.DataFrame(rows, index=pd.Index(candidates.index, name="candidate"))
    out = out.astype({"steps": "Int64", "collisions": "Int64"})
    out["optimal_steps"] = candidates["optimal_steps"].to_numpy(np.int64)
    out["published"] = candidates["published"].to_numpy(np.int64)
    out["reached"] = out["outcome"] == "finished"
    out["timeout"] = out["outcome"] == "capped"
    out.attrs["cpu seconds"] = time.process_time() - clock
    return out


def unfiltered_records(robots=ROBOTS, data_home=None, n=None, n_jobs: int = 1, seed: int = 0,
                       step_cap: int | None = UNFILTERED_STEP_CAP) -> dict:
    """Rung 0 on the authors' episode generator without its planner filter.

    The 975 published episodes are the candidates of the authors' generator
    (:func:`crowdnav.authors.generator_candidates`, their
    ``virtual_robot_framework.ipynb`` at commit 6d143ff8 of
    avgaydashenko/cuddly-robot-part-2) on which their Baseline robot finished
    within 5 s, less 25 removed by hand.  Here each robot runs over the
    candidates in order, in the authors' loop (:func:`crowdnav.authors.run_episode`,
    their evaluation at commit 7feede48), on one ``RandomState(seed)``
    stream as rung 0 runs it over the 975.  A run whose path extraction
    cycles is recorded, not raised.

    Parameters
    ----------
    robots : sequence of str, default :data:`ROBOTS`
    data_home : path-like, optional
    n : int, optional
        The first ``n`` candidates (default all 2,772).
    n_jobs : int, default 1
        The robots run in parallel over this many processes, the Baseline
        robot's candidates split among them (it draws no random numbers, so
        its records do not depend on the split); each other robot runs its
        candidates in order on its own stream in one process.
    seed : int, default 0
    step_cap : int or None, default :data:`UNFILTERED_STEP_CAP`
        See :data:`UNFILTERED_STEP_CAP`; None runs as the authors did.

    Returns
    -------
    dict of str to pandas.DataFrame
        Per robot, index ``candidate``: ``steps, collisions`` (missing for a
        cycle), ``outcome`` (one of :data:`OUTCOMES`), ``optimal_steps``,
        ``published`` (index into :func:`crowdnav.authors.episodes`, or -1),
        ``reached`` (finished) and ``timeout`` (capped); ``attrs["cpu
        seconds"]`` is the processor time of the run (of all its shares).

    Notes
    -----
    Processor time on all 2,772 candidates, with the compiled planner
    (:mod:`crowdnav.authors.dstar_compiled`): Baseline about 43 s, Perfect 7
    s, the oracles 7 s each (306, 19 and 16 s with the readable one).  Most
    of the Baseline's is spent in the 200 candidates that took over half a
    second each with the readable planner (181 of them end in a cycle), where
    searches hit the expansion cap of the authors' D* Lite (their grid is
    unbounded); they wait a few steps without a path each,
    none more than 9 in a row (see :func:`crowdnav.authors.run_episode`), so
    no cap on such waits would shorten them without changing a result.
    """
    home = str(get_data_home(data_home))
    if n is not None:
        n_jobs = parallel.jobs_for(n, n_jobs)
    # The Baseline's runs cost nine tenths of the processor time; it draws no
    # random numbers, so its candidates are split over the workers, in
    # interleaved shares (the slow candidates are not spread evenly).
    jobs = [(robot, {"part": (k, m)}) for robot in robots
            for m in [2 * n_jobs if n_jobs > 1 and robot in DRAW_FREE else 1]
            for k in range(m)]
    jobs.sort(key=lambda job: job[1]["part"][1] == 1)  # the shares first: the longest jobs
    done = parallel.map_jobs(robot_unfiltered, jobs, n_jobs, home, n, seed, step_cap)
    out = {}
    for robot in robots:
        shares = [records for (name, _), records in zip(jobs, done) if name == robot]
        records = pd.concat(shares).sort_index() if len(shares) > 1 else shares[0]
        records.attrs["cpu seconds"] = sum(r.attrs["cpu seconds"] for r in shares)
        out[robot] = records
    return out


def _per_thousand(stats: dict) -> dict:
    """:func:`interval`'s collision totals as collisions per 1000 episodes
    (every resample has as many episodes as the records, so the interval
    scales with the total)."""
    n = stats["episodes"]
    scale = 1000 / n if n else np.nan
    return {f"collisions per 1000{end}": stats[f"collisions{end}"] * scale
            for end in ("", " low", " high")}


SELECTION_STATS = {
    "delay (%)": lambda w, r: ((w @ r["steps"]) / (w @ r["optimal_steps"]) - 1) * 100,
    "collisions per 1000": lambda w, r: (w @ r["collisions"]) / w.sum(axis=-1) * 1000,
}
"""The selection's two statistics over finished episodes, from resample weights ``w``
and per-episode arrays ``r``: the paper's delay (a ratio of sums) and collisions per
1000 finished episodes."""


def _unpaired(published, candidates, n_resamples: int, seed: int) -> dict:
    """All candidates minus published, each statistic of :data:`SELECTION_STATS` with a
    95% bootstrap interval drawn **unpaired**: each side resampled on its own.

    The published episodes are among the candidates, so the two sides share episodes and
    are not independent; sharing makes the true spread of the difference smaller, so this
    interval is, if anything, too wide: a difference it shows is there, one it does not
    show may still be."""
    sides = [{k: r[k].to_numpy(float) for k in ("steps", "optimal_steps", "collisions")}
             for r in (published, candidates)]
    seeds = np.random.SeedSequence(seed).generate_state(2)
    out = {}
    for stat, f in SELECTION_STATS.items():
        points = [f(np.ones(len(r["steps"])), r) for r in sides]
        spread = (f(resample_weights(len(sides[1]["steps"]), n_resamples, int(seeds[1])),
                    sides[1])
                  - f(resample_weights(len(sides[0]["steps"]), n_resamples, int(seeds[0])),
                      sides[0]))
        low, high = np.percentile(spread, [2.5, 97.5])
        out.update({f"{stat} difference": points[1] - points[0],
                    f"{stat} difference low": float(low), f"{stat} difference high": float(high)})
    return out


def selection_table(loop: dict, unfiltered: dict, n_resamples: int = 2000,
                    seed: int = 0) -> pd.DataFrame:
    """The 975 published episodes against all the generator's candidates.

    Parameters
    ----------
    loop : dict
        ``{(rung, robot): records}`` with rung 0 (:func:`loop_records`).
    unfiltered : dict
        :func:`unfiltered_records`.
    n_resamples, seed : int
        Of the bootstrap (:func:`interval`).

    Returns
    -------
    pandas.DataFrame
        Two rows per robot (``episodes``: :data:`SELECTION_SETS`):
        ``candidates, finished, cycle, capped``, the delay and collisions per
        1000 finished episodes, each with its 95% bootstrap interval over the
        finished episodes, and the paper's values beside the published row; on the
        row of all candidates, each statistic's difference from the published
        (all candidates minus published) with its unpaired interval (:func:`_unpaired`).
    """
    paper = paper_values()
    rows = []
    for robot in unfiltered:
        kept = []
        for name, records in zip(SELECTION_SETS, (loop[(0, robot)], unfiltered[robot])):
            outcome = records["outcome"] if "outcome" in records else pd.Series(
                np.where(records["reached"], "finished", "capped"), index=records.index)
            finished = records[(outcome == "finished").to_numpy()]
            kept.append(finished)
            if len(finished):
                stats = interval(finished.astype({"steps": np.int64, "collisions": np.int64}),
                                 n_resamples, seed=seed)
            else:  # nothing finished: no statistic
                stats = dict.fromkeys(("delay (%)", "delay (%) low", "delay (%) high",
                                       "collisions", "collisions low", "collisions high"),
                                      np.nan, episodes=0)
            row = {"robot": robot, "episodes": name, "candidates": len(records),
                   **{k: int((outcome == k).sum()) for k in OUTCOMES},
                   **{k: stats[k] for k in ("delay (%)", "delay (%) low", "delay (%) high")},
                   **_per_thousand(stats)}
            published = name == SELECTION_SETS[0]
            row["delay (%) (paper)"] = paper[robot]["delay (%)"] if published else np.nan
            row["collisions per 1000 (paper)"] = (paper[robot]["collisions"] / 975 * 1000
                                                  if published else np.nan)
            if not published and all(len(k) for k in kept):
                row.update(_unpaired(*kept, n_resamples, seed))
            rows.append(row)
    return pd.DataFrame(rows)


def _shown(row, stat: str, unit: str, digits: int) -> str:
    """``value [low, high]`` of ``stat`` in a row of :func:`selection_table`."""
    return (f"{row[stat]:.{digits}f}{unit} [{row[f'{stat} low']:.{digits}f}, "
            f"{row[f'{stat} high']:.{digits}f}]")


def describe_selection(table: pd.DataFrame) -> str:
    """What the planner filter does to rung 0, in sentences (Markdown) built
    from :func:`selection_table`."""
    published, everything = SELECTION_SETS
    lines = []
    for robot, rows in table.groupby("robot", sort=False):
        sel, allc = (rows[rows.episodes == name].iloc[0] for name in (published, everything))
        values, verdicts = [], []
        for stat, unit, digits in (("delay (%)", "%", 2), ("collisions per 1000", "", 1)):
            what = "delay" if unit else "collisions per 1000 finished"

            values.append(f"{what} {_shown(allc, stat, unit, digits)} on all candidates, "
                          f"{_shown(sel, stat, unit, digits)} on the published")
            # The published episodes are a selection of the candidates, not the same
            # episodes run twice: an unpaired interval on the difference (_unpaired).
            d, low, high = (float(allc.get(f"{stat} difference{end}", np.nan))
                            for end in ("", " low", " high"))
            side = ("lower" if low > 0 else "higher" if high < 0 else None)
            sign = " points" if unit else ""
            interval_text = f"{-d:+.{digits}f}{sign} [{-high:+.{digits}f}, {-low:+.{digits}f}]"
            verdicts.append((what, side, interval_text) if np.isfinite(d) else None)
        verdicts = [v for v in verdicts if v]
        if sel["finished"] < PUBLISHED:  # a smoke run's few episodes decide nothing
            verdicts = [(what, None, text) for what, _, text in verdicts]
            few = True
        else:
            few = False
        apart = [f"{what} {'is' if what == 'delay' else 'are'} {side} on the published episodes "
                 f"({text})" for what, side, text in verdicts if side]
        verdict = "; ".join(apart)
        rest = [(what, text) for what, side, text in verdicts if not side]
        if rest:
            verdict += ("; " if verdict else "") + (
                f"{' and '.join(w for w, _ in rest)}: published minus all candidates "
                f"{'; '.join(t for _, t in rest)}, too few episodes to tell (a smoke run)" if few
                else f"{' and '.join(w for w, _ in rest)} cannot be told apart between the two "
                f"sets ({'; '.join(t for _, t in rest)})")
        cycle = int(allc["cycle"])
        # The authors' Baseline (their dummy robot) blocks by the two-cell rule.
        shown = f"{robot} (two-cell rule)" if robot in DRAW_FREE else robot
        lines.append(f"* **{shown}**: {allc['finished']:.0f} of {allc['candidates']:.0f} "
                     f"candidates finish ({cycle} end{'s' if cycle == 1 else ''} in a cycle of "
                     f"the path extraction, {allc['capped']:.0f} at the step cap). "
                     + "; ".join(values).capitalize() + ". "
                     + (verdict[0].upper() + verdict[1:] + "." if verdict else ""))
    text = "\n".join(lines)
    base = table[(table.robot == "Baseline") & (table.episodes == everything)]
    filter_text = ("The filter was the authors' Baseline robot's planner finishing: they kept a "
                   "candidate only when their dummy robot reached the goal within 5 s")
    if len(base):
        b = base.iloc[0]
        filter_text += (f" (here {b['finished']:.0f} of {b['candidates']:.0f} candidates finish "
                        f"for it, {b['cycle']:.0f} cycle)")
    how = ("Each difference is published minus all candidates, with its 95% bootstrap "
           "interval drawn unpaired (each set resampled on its own): the two sets are "
           "different episodes, and the published are among the candidates, so the interval "
           "is if anything too wide; a difference it shows is there.")
    return (how + "\n\n" + text + "\n\n" + filter_text + ". The selection therefore favours "
            "episodes where the authors' planner works, and every robot is measured on them.")
