"""From the authors' protocol to crowdnav's, one change at a time.

The paper's D* Lite rows (Table I) were produced by the authors' code
(:mod:`crowdnav.authors`, regenerated exactly); crowdnav's Table I uses its
own simulator.  The two differ in many ways at once, so a difference in a
number says little until each change is measured on its own.  Each protocol
is a :class:`crowdnav.protocol.Protocol`; the ladder starts from
``Protocol.authors()`` (rung 0, exact) and changes ONE field per rung
(:data:`CHANGES`) until it reaches ``Protocol.crowdnav()``, for the four
robots of the paper's D* Lite rows (:data:`crowdnav.authors.PAPER_ROBOTS`):

* ``Perfect``: the authors' cuddly robot, then crowdnav's ``Perfect``;
* ``Baseline``: the authors' dummy robot, then crowdnav's ``Baseline``;
* ``oracle 0.732`` and ``oracle 0.98``: noisy oracles keeping each truly
  occupied next-step cell with that probability -- what the authors ran as
  "RFR (0.27)" and "Behavior-CNN (0.02)" -- and, once ``predictors`` is
  ``"real"``, the real random forest and Behavior-CNN in their place.

What a rung runs is read from its protocol's fields, never from its number:
a protocol that counts collisions per step runs the authors' loop
(:func:`run_loop`, :func:`crowdnav.authors.drive`), one that counts them per
pedestrian runs crowdnav's simulator and
:class:`crowdnav.policies.DStarLitePolicy` (:func:`simulator_records`).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import pandas as pd

from crowdnav import authors, cache, parallel, results
from crowdnav.authors import PAPER_ROBOTS, paper_values
from crowdnav.data import get_data_home, load_grand_central
from crowdnav.models import model_path
from crowdnav.planning.reference import distances_to
from crowdnav.policies import DStarLitePolicy
from crowdnav.predictors import NoisyOracle
from crowdnav.protocol import Protocol
from crowdnav.selection import (
    DRAW_FREE,
    OUTCOMES,
    ROBOTS,
    SELECTION_SETS,
    UNFILTERED_STEP_CAP,
    describe_selection,
    robot_unfiltered,
    selection_table,
    unfiltered_records,
)
from crowdnav.stats import bootstrap, collisions_of, compare, interval

__all__ = ["AUTHORS_LOOPS_FORMAT", "AUTHORS_LOOP_GUARD", "AUTHORS_LOOP_SIZES", "CHANGES", "COUNTS",
           "DRAW_FREE", "LOOP_RUNGS", "OUTCOMES", "ROBOTS", "RUNGS", "RUNG_MARKS",
           "SELECTION_SETS", "SIMULATOR_RUNGS", "UNFILTERED_STEP_CAP", "Rung", "authors_block",
           "authors_loops", "collisions_of", "describe", "describe_selection", "interval",
           "loop_records", "method_name", "paper_values", "robot_rungs", "robot_unfiltered",
           "run_loop", "selection_table", "simulator_policies", "simulator_records",
           "steps", "summarise", "table", "unfiltered_records"]

CHANGES = (
    ("authors' protocol", {}, "their code, regenerated exactly: their D* Lite and grid, raw "
     "annotations, obstacles in the robot's 8-neighbourhood now and next step, a collision "
     "when the robot's cell is occupied at the top of a step; optimal = Chebyshev distance"),
    ("optimal on their grid", {"optimal": "shortest"}, "optimal steps = shortest path around "
     "their static obstacles instead of the Chebyshev distance (delay only)"),
    ("crowdnav's D* Lite", {"planner": "crowdnav"}, "crowdnav's planner on their grid "
     "(bounded, unit costs, unblocked cells free again instead of cost 0, no expansion cap)"),
    ("gaps filled", {"crowd": "filled"}, "skipped steps of a trajectory filled by linear "
     "interpolation"),
    ("everyone", {"crowd": "everyone"}, "also the 411 pedestrians with fewer than 10 points: "
     "crowdnav's crowd (and its cell mapping, x = 1920 in column 63)"),
    ("open grid", {"walls": "episodes"}, "no static obstacles, as crowdnav replays the "
     "authors' episodes (their endpoints are not all on crowdnav's walkable mask); optimal = "
     "Chebyshev"),
    ("crowdnav's obstacle rule", {"obstacles": "forecast"}, "block the neighbours forecast "
     "occupied at the next step only (not those occupied now); Baseline = the 3x3 block of "
     "every pedestrian"),
    ("crowdnav's simulator", {"collisions": "pedestrian"}, "crowdnav's simulator and "
     "its D* Lite robot (horizon 1): collisions counted after each move, per pedestrian, split "
     "into SR / SP / MRP / held; an occupied start not counted; 200-step cap; forecasts "
     "rasterised"),
    ("horizon 5", {"horizon": 5}, "a cell at distance k is blocked when forecast occupied k "
     "steps ahead, k = 1..5"),
    ("held-out evening", {"episodes": "held-out"}, "1000 episodes generated in the held-out "
     "last 20% of the recording (the densest crowd) on crowdnav's walkable mask"),
    ("real predictors", {"predictors": "real"}, "the random forest and Behavior-CNN in place "
     "of the oracles of p = 0.732 and 0.98"),
)
"""The rungs as data: a name, the one :class:`~crowdnav.protocol.Protocol`
field it changes from the rung before (none for rung 0), and what that means."""


@dataclass(frozen=True)
class Rung:
    """One rung: its protocol, and what it changes from the previous one."""

    number: int
    name: str
    change: str
    protocol: Protocol
    field: str | None = None


def _rungs(changes) -> tuple:
    protocol, out = Protocol.authors(), []
    for number, (name, change, text) in enumerate(changes):
        if len(change) > (number > 0) or len(change) < (number > 0):
            raise ValueError(f"rung {number} ({name}) must change exactly one field")
        protocol = protocol.replace(**change)
        out.append(Rung(number, name, text, protocol, next(iter(change), None)))
    return tuple(out)


RUNGS = _rungs(CHANGES)

_MARKS = {"collisions": "the collision rule changes here",
          "episodes": "the episode set changes here"}
RUNG_MARKS = {r.number: _MARKS[r.field] for r in RUNGS if r.field in _MARKS}
"""Where the ladder changes what it counts (crowdnav's simulator and its
collision types) and what it counts over (the held-out episodes), so that a
jump there is not read as the effect of a planner or predictor."""

LOOP_RUNGS = tuple(r.number for r in RUNGS if r.protocol.collisions == "step")
"""The rungs run in the authors' episode loop (:func:`run_loop`)."""
SIMULATOR_RUNGS = tuple(r.number for r in RUNGS if r.protocol.collisions == "pedestrian")
"""The rungs run in crowdnav's simulator (:func:`simulator_records`)."""

AUTHORS_LOOP_GUARD = 1000
"""Steps after which the authors' loop with crowdnav's planner stops an
episode (a timeout).  The authors' loop had no cap: this only guards against
an endless wait, far above any finish of their planner (63 steps)."""

EPISODE_SETS = {"authors": "authors' 975", "held-out": "held-out"}
"""The names notebook 05 gives the episode sets of :attr:`Protocol.episodes`."""


# --------------------------------------------------------------------------
# the authors' loop, its parts chosen by the protocol


@functools.lru_cache(maxsize=2)
def _crowds(home: str):
    filled = load_grand_central(home, min_length=10)
    # Everyone the replay simulator shows (the trajectories of its scene).
    everyone = load_grand_central(home, min_length=1)
    return {"raw": authors.load_crowd(home),
            # The authors' cell mapping, so that this rung changes the gaps only.
            "filled": authors.Crowd.from_trajectories(filled, authors.authors_cells(filled)),
            "everyone": authors.Crowd.from_trajectories(everyone, everyone.cells)}


@functools.lru_cache(maxsize=2)
def _optimal_on_their_grid(home: str) -> np.ndarray:
    """Shortest paths around the authors' static obstacles, per episode (the
    Chebyshev distance where an endpoint lies on one of them)."""
    rows = authors.episodes(home).to_numpy()
    walkable = ~authors.obstacle_grid()
    out = []
    for r in rows:
        free = walkable.copy()
        free[r[1], r[2]] = True  # their start, even where their grid has a wall
        d = distances_to(free, (r[3], r[4]))[r[1], r[2]]
        out.append(d if np.isfinite(d) else r[5])
    return np.array(out, dtype=np.int64)


def _obstacle_rule(robot: str, protocol: Protocol):
    paper = PAPER_ROBOTS[robot]
    if protocol.obstacles == "authors":
        return authors.obstacle_rule(paper.kind, paper.keep or 1.0)
    if paper.keep is None:
        return authors.baseline_obstacles
    return functools.partial(authors.forecast_obstacles, p=paper.keep)


def _loop_protocol(rung: int) -> Protocol:
    if not 0 <= rung < len(RUNGS) or RUNGS[rung].protocol.collisions != "step":
        raise ValueError(f"rungs {LOOP_RUNGS[0]}-{LOOP_RUNGS[-1]} run the authors' loop, "
                         f"got {rung}")
    protocol = RUNGS[rung].protocol
    if protocol.episodes != "authors" or protocol.horizon != 1:
        raise ValueError(f"rung {rung}: the authors' loop runs their episodes at horizon 1")
    return protocol


def _their_run(robot: str, protocol: Protocol, index, home: str, seed: int, progress: bool):
    """Their planner on their inputs: :func:`crowdnav.authors.replay_robot`, with
    crowdnav's split of the collisions (for Table I's third block)."""
    if (protocol.crowd, protocol.walls, protocol.obstacles) != ("raw", "authors", "authors"):
        raise ValueError("the authors' planner runs on their crowd, grid and obstacle rule")
    paper = PAPER_ROBOTS[robot]
    return authors.replay_robot(paper.kind, paper.keep or 1.0, seed, index, home,
                                progress=progress)


def _own_run(robot: str, protocol: Protocol, index, home: str, seed: int) -> pd.DataFrame:
    """crowdnav's planner in the authors' loop, on one stream through the episodes."""
    rows = authors.episodes(home).to_numpy()[index]
    crowd = _crowds(home)[protocol.crowd]
    # The authors' episodes replay on the open grid ("episodes") or on their walls.
    walls = authors.obstacle_grid() if protocol.walls == "authors" else np.zeros((36, 64), bool)
    obstacles = _obstacle_rule(robot, protocol)
    rs = np.random.RandomState(seed)
    records = []
    for r in rows:
        free = ~walls
        free[r[1], r[2]] = free[r[3], r[4]] = True  # their endpoints, even on a wall
        start, goal = (r[1], r[2]), (r[3], r[4])
        planner = authors.OwnPlanner(crowd, free, obstacles, rs, start, goal)
        result = authors.drive(crowd, planner, int(r[0]), start, goal, AUTHORS_LOOP_GUARD)
        records.append({"steps": result["steps"], "collisions": result["collisions"],
                        "timeout": result["timeout"]})
    out = pd.DataFrame(records, index=pd.Index(index, name="episode"))
    out["optimal_steps"] = rows[:, 5]
    out["reached"] = ~out["timeout"]
    return out


def _optimal(protocol: Protocol, home: str, index) -> np.ndarray:
    """The optimal steps of the authors' episodes under ``protocol``: the
    Chebyshev distance of ``gen_paths.npy``, or the shortest path around the
    walls in force (on the open grid, the Chebyshev distance again)."""
    if protocol.optimal == "shortest" and protocol.walls == "authors":
        return _optimal_on_their_grid(home)[index]
    return authors.episodes(home)["optimal_steps"].to_numpy()[index]


def run_loop(robot: str, rung: int, data_home=None, episodes=None, seed: int = 0,
             progress: bool = False) -> pd.DataFrame:
    """One robot on the authors' episodes at a rung of the authors' loop.

    Parameters
    ----------
    robot : one of :data:`ROBOTS`
    rung : int, one of :data:`LOOP_RUNGS`
    data_home : path-like, optional
    episodes : sequence of int, optional
        Indices into :func:`crowdnav.authors.episodes`; all 975 by default.
    seed : int, default 0
        ``RandomState(seed)``, one stream through the episodes, as the
        authors ran each robot.

    Returns
    -------
    pandas.DataFrame
        Per episode ``steps, optimal_steps, collisions, timeout, reached``
        (with their planner also crowdnav's split of the collisions).
    """
    protocol = _loop_protocol(rung)
    home = str(get_data_home(data_home))
    n = len(authors.episodes(home))
    index = list(range(n)) if episodes is None else [int(i) for i in episodes]
    if protocol.planner == "authors":
        out = _their_run(robot, protocol, index, home, seed, progress)
    else:
        out = _own_run(robot, protocol, index, home, seed)
    out["optimal_steps"] = _optimal(protocol, home, index).astype(np.int64)
    return out


def robot_rungs(robot: str, rungs, data_home, episodes=None) -> dict:
    """:func:`run_loop` for one robot at several rungs (one worker's job:
    the crowds are loaded once per process)."""
    return {(rung, robot): run_loop(robot, rung, data_home, episodes) for rung in rungs}


def _run_key(rung: int) -> Protocol:
    """What a run depends on: the protocol less its optimal steps, which only
    relabel the runs' records."""
    return RUNGS[rung].protocol.replace(optimal=Protocol.authors().optimal)


def loop_records(rungs=LOOP_RUNGS, robots=ROBOTS, data_home=None, episodes=None,
                 n_jobs: int = 1) -> dict:
    """:func:`run_loop` for every (rung, robot), the robots in parallel over
    ``n_jobs`` processes; rungs that differ only in their optimal steps share
    one run.  Returns ``{(rung, robot): records}``."""
    home = str(get_data_home(data_home))
    first = {}
    for rung in sorted(rungs):
        first.setdefault(_run_key(rung), rung)
    if episodes is not None:
        n_jobs = parallel.jobs_for(len(episodes), n_jobs)
    jobs = [(robot, {}) for robot in robots]
    parts = parallel.map_jobs(robot_rungs, jobs, n_jobs, sorted(first.values()), home, episodes)
    ran = {key: value for part in parts for key, value in part.items()}
    out = {}
    for rung in sorted(rungs):
        for robot in robots:
            records = ran[(first[_run_key(rung)], robot)]
            if (rung, robot) not in ran:
                records = records.copy()
                records["optimal_steps"] = _optimal(RUNGS[rung].protocol, home,
                                                    records.index.to_numpy())
            out[(rung, robot)] = records
    return {key: out[key] for key in sorted(out)}


# --------------------------------------------------------------------------
# crowdnav's simulator


def simulator_policies(forecasts: dict, horizon: int, real: bool = False) -> dict:
    """The four robots as crowdnav policies (the simulator's rungs).

    Parameters
    ----------
    forecasts : dict of str to crowdnav.predictors.Predictor
        At least ``"Perfect"`` and ``"Baseline"`` (precomputed tables serve),
        and with ``real`` the predictors the robots name
        (:attr:`crowdnav.authors.PaperRobot.predictor`).
    horizon : int
    real : bool, default False
        The real predictors in place of the oracles.

    Returns
    -------
    dict of str to DStarLitePolicy
        Keyed by :data:`ROBOTS`.
    """
    out = {}
    for name, robot in PAPER_ROBOTS.items():
        if robot.keep is None or robot.keep == 1:
            predictor = forecasts[name]
        elif real:
            if robot.predictor not in forecasts:
                continue  # that model was not given: the rung has no such row
            predictor = forecasts[robot.predictor]
        else:
            predictor = NoisyOracle(forecasts["Perfect"], robot.keep)
        out[name] = DStarLitePolicy(predictor, horizon=horizon)
    return out


REUSABLE_HORIZON = {"authors' 975": 1, "held-out": 5}
"""The horizon of the runs :func:`simulator_records` may be given (Table I's)."""


def simulator_records(scene, episode_sets: dict, forecasts: dict, records: dict | None = None,
                      n_jobs: int = 1, seed: int = 0) -> dict:
    """The simulator's rungs through :func:`crowdnav.results.run`, reusing runs already made.

    Parameters
    ----------
    scene : crowdnav.sim.Scene
    episode_sets : dict
        ``"authors' 975"`` and ``"held-out"`` episode sets.
    forecasts : dict
        Per episode set, predictors by name (``Perfect``, ``Baseline``,
        ``RandomForest``, ``BehaviorCNN``), as notebook 05 precomputes them.
    records : dict, optional
        Per episode set, records by method name (``"D* Lite + Perfect"``, ...)
        of runs already made with the same policies at the horizon of
        :data:`REUSABLE_HORIZON` (Table I's runs).  A robot found there is not
        run again.
    n_jobs, seed : int

    Returns
    -------
    dict
        ``{(rung, robot): records}``.
    """
    records = records or {}
    out = {}
    for rung in SIMULATOR_RUNGS:
        protocol = RUNGS[rung].protocol
        set_name, real = EPISODE_SETS[protocol.episodes], protocol.predictors == "real"
        if real and not {r.predictor for r in PAPER_ROBOTS.values()} & set(forecasts[set_name]):
            continue  # no real predictor given: no such rung
        policies = simulator_policies(forecasts[set_name], protocol.horizon, real)
        done = records.get(set_name, {}) if REUSABLE_HORIZON[set_name] == protocol.horizon \
            else {}
        # A robot without a real predictor runs the same policy as on the rung
        # before when only the predictors change.
        same_as_before = RUNGS[rung].field == "predictors"
        for robot, policy in policies.items():
            name = f"D* Lite + {policy.predictor.name}"
            if name in done:
                out[(rung, robot)] = done[name]
            elif (same_as_before and (rung - 1, robot) in out
                  and PAPER_ROBOTS[robot].predictor is None):
                out[(rung, robot)] = out[(rung - 1, robot)]
        todo = {robot: p for robot, p in policies.items() if (rung, robot) not in out}
        ran = results.run(todo, scene, episode_sets[set_name], n_jobs=n_jobs, seed=seed,
                          step_cap=protocol.step_cap)
        out.update({(rung, robot): recs for robot, recs in ran.items()})
    return out


# --------------------------------------------------------------------------
# the ladder's table and its sentences


def authors_block(loop: dict, n_resamples: int = 2000, seed: int = 0) -> pd.DataFrame:
    """Table I's "authors' protocol" block: rung 0's runs as
    :func:`crowdnav.results.table` rows beside the paper's, plus the authors'
    own collision count (``collisions``) and its ``at start`` part."""
    runs = {PAPER_ROBOTS[robot].label: loop[(0, robot)] for robot in ROBOTS}
    out = results.table(runs, {r.label: r.paper_row for r in PAPER_ROBOTS.values()},
                        n_resamples, seed)
    out["collisions"] = [int(r["collisions"].sum()) for r in runs.values()]
    out["at start"] = [int(r["at start"].sum()) for r in runs.values()]
    return out


COUNTS = {"step": "their count", "pedestrian": "caused"}
"""The ladder's collision count, by the collision rule of a rung's protocol: the authors'
one count (the robot's cell occupied at the top of a step) where their loop runs, and the
collisions the robot causes (SP + MRP, crowdnav's rule, the count of Table I's findings)
where crowdnav's simulator runs.  Two named columns, never one that changes meaning."""


def _count_of(rung: int) -> str:
    return COUNTS[RUNGS[rung].protocol.collisions]


def _row(recs, rung: int, n_resamples: int, seed: int) -> dict:
    """A ladder row: delay and the rung's count with their intervals, and the split."""
    values = interval(recs, n_resamples, seed=seed)
    out = {k: values[k] for k in ("delay (%)", "delay (%) low", "delay (%) high")}
    for count in COUNTS.values():
        out.update({count: np.nan, f"{count} low": np.nan, f"{count} high": np.nan})
    count = _count_of(rung)
    if count == "their count":
        out.update({count: values["collisions"], f"{count} low": values["collisions low"],
                    f"{count} high": values["collisions high"]})
    else:
        low, high = bootstrap(recs, ("caused",), n_resamples, seed=seed,
                              omit_nan=False)["caused"]
        out.update({count: float(recs[["SP", "MRP"]].to_numpy().sum()),
                    f"{count} low": low, f"{count} high": high})
    out.update({"episodes": values["episodes"], "timeouts": values["timeouts"]})
    # crowdnav's split only where crowdnav's rule counts (Table I's third block splits
    # the authors' count itself, authors_block).
    for key in ("SR", "SP", "MRP", "held"):
        out[key] = values[key] if count == "caused" else np.nan
    return out


def summarise(records: dict, n_resamples: int = 2000, seed: int = 0) -> pd.DataFrame:
    """The ladder table from ``{(rung, robot): records}``.

    Returns
    -------
    pandas.DataFrame
        One row per rung and robot: ``rung, name, robot, method``, delay with its
        interval, the two counts of :data:`COUNTS` with theirs (each only at the rungs
        whose rule it is), ``episodes, timeouts``, and the SR / SP / MRP / held split
        at the rungs of crowdnav's rule.
    """
    names = {r.number: r.name for r in RUNGS}
    rows = []
    for (rung, robot), recs in records.items():
        rows.append({"rung": rung, "name": names[rung], "robot": robot,
                     **_row(recs, rung, n_resamples, seed)})
    out = pd.DataFrame(rows).sort_values(["rung", "robot"], key=_robot_order,
                                         kind="stable").reset_index(drop=True)
    out.insert(3, "method", [method_name(r, robot) for r, robot in zip(out["rung"], out["robot"])])
    return out


def steps(records: dict, n_resamples: int = 2000, seed: int = 0) -> pd.DataFrame:
    """What each rung changes, robot by robot: the difference from the rung before, with
    its bootstrap interval (:func:`crowdnav.stats.compare`).

    Paired, on the same episodes, except where the episode set changes (rung
    :data:`RUNG_MARKS` "episodes"): there the two sides are different episodes, drawn
    on their own (unpaired).  Where the collision rule changes, the two counts are
    different quantities and are not compared (``compared`` says so); the delay is.

    Returns
    -------
    pandas.DataFrame
        One row per rung (from the second on), robot and statistic (``delay (%)`` and
        the rung's count): ``rung, robot, statistic, before, after, difference, low,
        high, differs, paired, compared, left out``.  A paired delay is over the
        episodes both rungs finished, so its ``before`` and ``after`` can differ from
        :func:`summarise`'s (each rung's own finished episodes); ``left out`` counts the
        episodes that leaves out.
    """
    rows = []
    rungs = sorted({rung for rung, _ in records})
    for before, after in zip(rungs, rungs[1:]):
        paired = RUNGS[after].field != "episodes"
        for robot in ROBOTS:
            if (before, robot) not in records or (after, robot) not in records:
                continue
            a, b = records[(before, robot)], records[(after, robot)]
            same_count = _count_of(before) == _count_of(after)
            for stat in ("delay (%)", _count_of(after)):
                row = {"rung": after, "robot": robot, "statistic": stat, "paired": paired,
                       "compared": stat == "delay (%)" or same_count}
                if row["compared"]:
                    out = compare(a, b, (stat,), paired=paired, n_resamples=n_resamples,
                                  seed=seed).loc[stat]
                    row.update(before=out["a"], after=out["b"], difference=out["difference"],
                               low=out["low"], high=out["high"], differs=bool(out["differs"]),
                               **{"left out": int(out["left out"])})
                else:
                    row.update(before=np.nan, after=np.nan, difference=np.nan, low=np.nan,
                               high=np.nan, differs=False, **{"left out": 0})
                rows.append(row)
    columns = ["rung", "robot", "statistic", "before", "after", "difference", "low", "high",
               "differs", "paired", "compared", "left out"]
    return pd.DataFrame(rows, columns=columns)


BASELINE_RULES = {"authors": "two-cell rule", "forecast": "3x3 block"}
"""What the Baseline robot blocks under each obstacle rule of :class:`Protocol`: the
authors' dummy robot inflates the people within two cells of it; crowdnav's Baseline
blocks the 3x3 block around every pedestrian (rung 6 on)."""


def method_name(rung: int, robot: str) -> str:
    """What a ladder row ran: the robot, the Baseline with the rule it blocks by
    (:data:`BASELINE_RULES`), and where the real predictor takes the oracle's place,
    the predictor."""
    protocol = RUNGS[rung].protocol
    predictor = PAPER_ROBOTS[robot].predictor
    if protocol.predictors == "real" and predictor:
        return f"{predictor} (for {robot})"
    if PAPER_ROBOTS[robot].kind == "dummy":
        return f"{robot} ({BASELINE_RULES[protocol.obstacles]})"
    return robot


def _robot_order(column):
    return column.map({r: i for i, r in enumerate(ROBOTS)}) if column.name == "robot" \
        else column


def table() -> pd.DataFrame:
    """:data:`RUNGS` as a table (number, name, what changes, and the
    :data:`RUNG_MARKS`)."""
    out = pd.DataFrame([{"rung": r.number, "name": r.name, "change": r.change} for r in RUNGS])
    out["marks"] = out["rung"].map(RUNG_MARKS).fillna("")
    return out


def _change(row, shown=None) -> str:
    """One change in words: the values compared and the interval of their difference
    (a delay difference in points).  In bold the pair the difference is of: the ladder
    table's values (``shown``: before, after), or, where the paired delay leaves out
    episodes one rung did not finish and so its values differ from the table's, its own
    values over the episodes both rungs finished, with the table's beside them."""
    delay = row["statistic"] == "delay (%)"
    unit, digits, diff_unit = ("%", 2, " points") if delay else ("", 0, "")
    name = "delay" if delay else row["statistic"]
    before, after = shown if shown is not None else (row["before"], row["after"])
    moved = (round(float(before), digits), round(float(after), digits)) != (
        round(float(row["before"]), digits), round(float(row["after"]), digits))
    interval = (f"{row['difference']:+.{digits}f}{diff_unit} [{row['low']:+.{digits}f}, "
                f"{row['high']:+.{digits}f}]")
    if delay and moved:
        left = int(row.get("left out", 0) or 0)
        return (f"**delay {row['before']:.{digits}f}% → {row['after']:.{digits}f}% over the "
                f"episodes both rungs finished** ({interval}; {left} left out; the table's "
                f"{before:.{digits}f}% → {after:.{digits}f}%, each rung over its own)")
    return (f"**{name} {before:.{digits}f}{unit} → {after:.{digits}f}{unit}** ({interval})")


def _shown(ladder: pd.DataFrame, before: int, rung: int, robot: str, statistic: str):
    """The ladder table's values of ``statistic`` at rung ``before`` and at ``rung``."""
    values = []
    for r in (before, rung):
        row = ladder[(ladder.rung == r) & (ladder.robot == robot)]
        if row.empty or statistic not in row:
            return None
        values.append(float(row[statistic].iloc[0]))
    return tuple(values)


def describe(ladder: pd.DataFrame, changes: pd.DataFrame, paper: bool = True) -> str:
    """The ladder in sentences (Markdown), built from its tables: rung 0 beside the
    paper, then, rung by rung, only the changes whose interval on the difference
    excludes zero (:func:`steps`: paired on the same episodes, unpaired where the
    episode set changes), in bold; the rungs where nothing can be told apart from
    chance are named together in one line.  Rows of the last rung are named after the
    predictor that ran (:func:`method_name`).  ``paper``: quote the paper's values
    beside rung 0 (False at smoke scale, where a few episodes are not comparable)."""
    reference = paper_values() if paper else {}
    rungs = sorted(set(ladder["rung"]))
    names = {r.number: r.name for r in RUNGS}
    first = rungs[0]
    parts = []
    for robot in ROBOTS:
        row = ladder[(ladder.rung == first) & (ladder.robot == robot)]
        if len(row):
            row = row.iloc[0]
            count = _count_of(first)
            beside = (f" (paper {reference[robot]['delay (%)']:.2f}% / "
                      f"{reference[robot]['collisions']:.0f})" if robot in reference else "")
            parts.append(f"{method_name(first, robot)} {row['delay (%)']:.2f}% / "
                         f"{row[count]:.0f}{beside}")
    lines = [f"* **Rung {first}, {names[first]}** (delay / {_count_of(first)}): "
             + "; ".join(parts) + "."]
    fewest = int(ladder["episodes"].min()) if "episodes" in ladder and len(ladder) else None
    if fewest is not None and fewest < 975:  # fewer than the authors' 975: a smoke run's
        lines.append(f"* Rungs {rungs[1]}-{rungs[-1]}: on as few as {fewest} episodes a rung, "
                     "too few episodes to tell which change moves a robot beyond chance (a "
                     "smoke run); every change with its interval is in the table.")
        return "\n".join(lines)
    quiet = []
    for previous, rung in zip(rungs, rungs[1:]):
        here = changes[changes["rung"] == rung]
        parts = []
        for robot in ROBOTS:
            moved = here[(here["robot"] == robot) & here["differs"].astype(bool)]
            if len(moved):
                parts.append(f"{method_name(rung, robot)}: " + ", ".join(
                    _change(r, _shown(ladder, previous, rung, robot, r["statistic"]))
                    for _, r in moved.iterrows()))
        how = [RUNG_MARKS[rung]] if rung in RUNG_MARKS else []
        if len(here) and not here["paired"].all():
            how.append("different episodes on the two sides: compared unpaired")
        if len(here) and not here["compared"].all():
            how.append(f"{_count_of(rung - 1)} and {_count_of(rung)} are different counts: "
                       "only the delay is compared")
        mark = f" ({'; '.join(how)})" if how else ""
        if parts:
            lines.append(f"* **Rung {rung}, {names[rung]}**{mark}: " + "; ".join(parts) + ".")
        else:
            quiet.append(f"{rung} ({names[rung]}{'; ' + '; '.join(how) if how else ''})")
    if quiet:
        lines.append("* No robot's delay or count can be told apart from the rung before at "
                     f"rung{'s' if len(quiet) > 1 else ''} " + ", ".join(quiet) + ".")
    return "\n".join(lines)


AUTHORS_LOOP_SIZES = {False: (0, 0), True: (12, 40)}
"""Notebook 05's runs of the authors' loop, full and smoke: how many of the
authors' 975 episodes and of their generator's 2,772 candidates (0: all)."""

AUTHORS_LOOPS_FORMAT = 1
"""Saved runs' format (see :func:`authors_loops`)."""


def authors_loops(smoke: bool = False, seed: int = 0, data_home=None, n_jobs: int = 1):
    """Notebook 05's runs of the authors' own loop, from the cache when they are there.

    :func:`loop_records` (rungs 0-6 on the first episodes of the authors'
    975) and :func:`unfiltered_records` (rung 0 on their generator's
    candidates), at the sizes of :data:`AUTHORS_LOOP_SIZES`.  They need
    nothing but the data and crowdnav's code, so ``crowdnav reproduce`` starts
    them in a background process at the lowest priority when the run begins:
    they take the processor time that notebooks 01-04 leave idle, and
    notebook 05 waits (a lock) for what is left, then loads them.  Runs saved
    with the same sizes, seed, data and crowdnav source are loaded; anything
    else is run again.

    Returns
    -------
    loop : dict
        ``{(rung, robot): records}``.
    unfiltered : dict
        ``{robot: records}``.
    """
    n_authors, n_candidates = AUTHORS_LOOP_SIZES[bool(smoke)]
    path = model_path("authors_loops", None, smoke, ".pkl")
    key = {"format": AUTHORS_LOOPS_FORMAT, "seed": int(seed), "n_authors": n_authors,
           "n_candidates": n_candidates, "code": cache.source_digest(),
           "data": authors.data_digest(data_home)}

    def load(p):
        saved = cache.load_pickle(p)
        if not isinstance(saved, dict) or saved.get("key") != key:
            raise ValueError("saved for other sizes, seed, data or code")
        return saved["loop"], saved["unfiltered"]

    def run():
        loop = loop_records(data_home=data_home,
                            episodes=range(n_authors) if n_authors else None, n_jobs=n_jobs)
        unfiltered = unfiltered_records(data_home=data_home, n=n_candidates or None,
                                        n_jobs=n_jobs, seed=seed)
        # Whole or not at all, behind a digest: a damaged file is never read as runs.
        cache.save_pickle({"key": key, "loop": loop, "unfiltered": unfiltered}, path)
        return loop, unfiltered

    # None yet, stale or damaged (the digest): run them; unreadable otherwise:
    # run them, with one warning.
    return cache.cached(path, load, run)
