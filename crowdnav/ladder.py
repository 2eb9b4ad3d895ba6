"""From the authors' protocol to crowdnav's, one change at a time.

The paper's D* Lite rows (Table I) were produced by the authors' code
(:mod:`crowdnav.authors`, regenerated exactly); crowdnav's Table I uses its
own simulator.  The two differ in many ways at once, so a difference in a
number says little until each change is measured on its own.  The ladder
starts from the authors' numbers (rung 0, exact) and changes ONE thing per
rung, for the four robots of the paper's D* Lite rows:

* ``Perfect``: the authors' cuddly robot, then crowdnav's ``Perfect``;
* ``Baseline``: the authors' dummy robot, then crowdnav's ``Baseline``;
* ``oracle 0.732`` and ``oracle 0.98``: noisy oracles keeping each truly
  occupied next-step cell with that probability -- what the authors ran as
  "RFR (0.27)" and "Behavior-CNN (0.02)" -- and on the last rung the real
  random forest and Behavior-CNN in their place.

Rungs 0-6 run the authors' episode loop (a collision counted at the top of a
step when the robot's cell is occupied, once per step) with the parts
changed one by one (:func:`run_loop`); rungs 7-10 run crowdnav's simulator and
:class:`crowdnav.policies.DStarLitePolicy` through
:func:`crowdnav.results.run`.  :data:`RUNGS` names them.
"""

from __future__ import annotations

import functools
import warnings
from dataclasses import dataclass

import numpy as np
import pandas as pd

from crowdnav import authors

__all__ = ["ROBOTS", "RUNGS", "RUNG_MARKS", "Rung", "authors_block", "describe_selection",
           "interval", "method_name",
           "robot_rungs", "loop_records", "paper_values", "run_loop", "selection_table",
           "simulator_policies", "simulator_records", "summarise", "table",
           "unfiltered_records"]

ROBOTS = ("Perfect", "Baseline", "oracle 0.732", "oracle 0.98")
"""The paper's D* Lite rows as the ladder runs them."""

_KEEP = {"Perfect": 1.0, "Baseline": None, "oracle 0.732": 0.7322, "oracle 0.98": 0.98}

DRAW_FREE = ("Baseline",)
"""The robots that draw no random numbers (the authors' dummy robot): their
episodes are independent of one another."""


@dataclass(frozen=True)
class Rung:
    """One rung: what it changes from the previous one."""

    number: int
    name: str
    change: str


RUNGS = (
    Rung(0, "authors' protocol", "their code, regenerated exactly: their D* Lite and grid, raw "
         "annotations, obstacles in the robot's 8-neighbourhood now and next step, a collision "
         "when the robot's cell is occupied at the top of a step; optimal = Chebyshev distance"),
    Rung(1, "optimal on their grid", "optimal steps = shortest path around their static "
         "obstacles instead of the Chebyshev distance (delay only)"),
    Rung(2, "crowdnav's D* Lite", "crowdnav's planner on their grid (bounded, unit costs, "
         "unblocked cells free again instead of cost 0, no expansion cap)"),
    Rung(3, "gaps filled", "skipped steps of a trajectory filled by linear interpolation"),
    Rung(4, "everyone", "also the 411 pedestrians with fewer than 10 points: crowdnav's "
         "crowd (and its cell mapping, x = 1920 in column 63)"),
    Rung(5, "open grid", "no static obstacles, as crowdnav replays the authors' episodes "
         "(their endpoints are not all on crowdnav's walkable mask); optimal = Chebyshev"),
    Rung(6, "crowdnav's obstacle rule", "block the neighbours forecast occupied at the next "
         "step only (not those occupied now); Baseline = the 3x3 block of every pedestrian"),
    Rung(7, "crowdnav's simulator", "crowdnav's simulator and DStarLitePolicy (horizon 1): "
         "collisions counted after each move, per pedestrian, split into SR / SP / MRP / "
         "held; an occupied start not counted; 200-step cap; forecasts rasterised"),
    Rung(8, "horizon 5", "a cell at distance k is blocked when forecast occupied k steps "
         "ahead, k = 1..5"),
    Rung(9, "held-out evening", "1000 episodes generated in the held-out last 20% of the "
         "recording (the densest crowd) on crowdnav's walkable mask"),
    Rung(10, "real predictors", "the random forest and Behavior-CNN in place of the oracles "
         "of p = 0.732 and 0.98"),
)
RUNG_MARKS = {7: "the collision rule changes here", 9: "the episode set changes here"}
"""Where the ladder changes what it counts (rung 7: crowdnav's simulator and its
collision types) and what it counts over (rung 9: the held-out episodes), so
that a jump there is not read as the effect of a planner or predictor."""

LOOP_RUNGS = range(7)
"""The rungs run in the authors' episode loop (:func:`run_loop`)."""

REAL_PREDICTOR = {"oracle 0.732": "RandomForest", "oracle 0.98": "BehaviorCNN"}
"""The predictor each oracle stands for (paper, Table I: "RFR (0.27)",
"Behavior-CNN (0.02)")."""


# --------------------------------------------------------------------------
# the authors' loop, with crowdnav's planner


def _own_planner_episode(crowd, walkable, start_step, start, goal, obstacles, rs,
                         step_cap: int = 1000) -> dict:
    """The authors' episode loop with crowdnav's D* Lite.

    Each step: count a collision when the robot's cell is occupied; block
    this step's obstacles (freeing last step's); move to the first cell of
    the path, or stay when there is none.  ``step_cap`` only guards against
    an endless wait (the authors' loop had none); a capped episode is
    reported as a timeout.
    """
    from crowdnav.planning import DStarLite

    rows, cols = walkable.shape
    cell, goal, t = tuple(start), tuple(goal), int(start_step)
    planner = DStarLite(walkable, cell, goal)
    blocked, collisions, trajectory = set(), 0, [cell]
    while cell != goal and t - start_step < step_cap:
        if cell in crowd.occupied(t):
            collisions += 1
        planner.move_start(cell)
        wanted = {c for c in obstacles(crowd, cell, t, rs=rs)
                  if 0 <= c[0] < rows and 0 <= c[1] < cols and c != cell and c != goal}
        planner.set_blocked(sorted(blocked - wanted), False)
        planner.set_blocked(sorted(wanted - blocked), True)
        blocked = wanted
        planner.compute()
        step = planner.next_cell()
        if step is not None:
            cell = tuple(step)
        t += 1
        trajectory.append(cell)
    return {"steps": t - int(start_step), "collisions": collisions, "trajectory": trajectory,
            "timeout": cell != goal}


def _forecast_obstacles(crowd, cell, t, p, rs):
    """crowdnav's horizon-1 rule for the oracle: a neighbour is blocked when
    it is occupied at ``t + 1`` (kept with probability ``p``)."""
    then = crowd.occupied(t + 1)
    around = authors.ring(cell, 1)
    draws = rs.random_sample(len(around)).tolist()
    return [c for c, d in zip(around, draws) if d <= p and c in then]


def _baseline_obstacles(crowd, cell, t, rs=None):
    """crowdnav's ``Baseline`` at horizon 1: a neighbour is blocked when a
    pedestrian stands in its 3x3 block now (it may step there)."""
    now = crowd.occupied(t)
    return [c for c in authors.ring(cell, 1)
            if c in now or any(d in now for d in authors.ring(c, 1))]


def _obstacle_rule(robot: str, rung: int):
    p = _KEEP[robot]
    if rung < 6:
        return authors._obstacles_for("dummy" if p is None else "bully", p or 1.0)
    if p is None:
        return _baseline_obstacles
    return functools.partial(_forecast_obstacles, p=p)


@functools.lru_cache(maxsize=2)
def _crowds(home: str):
    from crowdnav.data import load_grand_central

    filled = load_grand_central(home, min_length=10)
    # Everyone the replay simulator shows (experiment.load_scene's trajectories),
    # read here directly: the ladder sits below experiment.
    everyone = load_grand_central(home, min_length=1)
    return {"raw": authors.load_crowd(home),
            # The authors' cell mapping, so that this rung changes the gaps only.
            "filled": authors.Crowd.from_trajectories(filled, authors.authors_cells(filled)),
            "everyone": authors.Crowd.from_trajectories(everyone, everyone.cells)}


@functools.lru_cache(maxsize=2)
def _optimal_on_their_grid(home: str) -> np.ndarray:
    """Shortest paths around the authors' static obstacles, per episode (the
    Chebyshev distance where an endpoint lies on one of them)."""
    from crowdnav.planning.reference import distances_to

    rows = authors.episodes(home).to_numpy()
    walkable = ~authors.obstacle_grid()
    out = []
    for r in rows:
        free = walkable.copy()
        free[r[1], r[2]] = True  # their start, even where their grid has a wall
        d = distances_to(free, (r[3], r[4]))[r[1], r[2]]
        out.append(d if np.isfinite(d) else r[5])
    return np.array(out, dtype=np.int64)


def run_loop(robot: str, rung: int, data_home=None, episodes=None, seed: int = 0,
             progress: bool = False) -> pd.DataFrame:
    """One robot on the authors' episodes at a rung of the authors' loop (0-5).

    Parameters
    ----------
    robot : one of :data:`ROBOTS`
    rung : int, 0..6
    data_home : path-like, optional
    episodes : sequence of int, optional
        Indices into :func:`crowdnav.authors.episodes`; all 975 by default.
    seed : int, default 0
        ``RandomState(seed)``, one stream through the episodes, as the
        authors ran each robot.

    Returns
    -------
    pandas.DataFrame
        Per episode ``steps, optimal_steps, collisions, timeout, reached``.
    """
    from crowdnav.data import get_data_home as locate

    if rung not in LOOP_RUNGS:
        raise ValueError(f"rungs 0-6 run the authors' loop, got {rung}")
    home = str(locate(data_home))
    table = authors.episodes(home)
    index = list(range(len(table))) if episodes is None else [int(i) for i in episodes]
    rows = table.to_numpy()[index]
    p = _KEEP[robot]
    if rung == 0:
        kind = "dummy" if p is None else ("cuddly" if p == 1 else "bully")
        # With crowdnav's split of the collisions, for Table I's third block.
        return authors.replay_robot(kind, p or 1.0, seed, index, home, progress=progress)
    crowd = _crowds(home)["raw" if rung < 3 else "filled" if rung == 3 else "everyone"]
    walls = authors.obstacle_grid() if rung < 5 else np.zeros((36, 64), bool)
    walkable = ~walls
    obstacles = _obstacle_rule(robot, rung)
    rs = np.random.RandomState(seed)
    records = []
    for r in rows:
        if rung == 1:
            result = authors.run_episode(crowd, authors._static_cells(), int(r[0]),
                                         (r[1], r[2]), (r[3], r[4]), obstacles, rs)
            result["timeout"] = False
        else:
            free = walkable.copy()
            free[r[1], r[2]] = free[r[3], r[4]] = True  # their endpoints, even on a wall
            result = _own_planner_episode(crowd, free, int(r[0]), (r[1], r[2]), (r[3], r[4]),
                                          obstacles, rs)
        records.append({"steps": result["steps"], "collisions": result["collisions"],
                        "timeout": result["timeout"]})
    out = pd.DataFrame(records, index=pd.Index(index, name="episode"))
    optimal = rows[:, 5] if rung >= 5 else _optimal_on_their_grid(home)[index]
    out["optimal_steps"] = optimal.astype(np.int64)
    out["reached"] = ~out["timeout"]
    return out


IN_PROCESS_BELOW = 100
"""Fewer episodes per robot than this run in the calling process whatever
``n_jobs`` says: each worker builds the crowds once (several seconds), which
a few episodes do not repay (the records are the same)."""


def robot_rungs(robot: str, rungs, data_home, episodes=None) -> dict:
    """:func:`run_loop` for one robot at several rungs (one worker's job:
    the crowds are loaded once per process)."""
    return {(rung, robot): run_loop(robot, rung, data_home, episodes) for rung in rungs}


def loop_records(rungs=LOOP_RUNGS, robots=ROBOTS, data_home=None, episodes=None,
                 n_jobs: int = 1) -> dict:
    """:func:`run_loop` for every (rung, robot), the robots in parallel over
    ``n_jobs`` processes; rung 1 reuses rung 0's runs (it changes only the
    optimal steps).  Returns ``{(rung, robot): records}``."""
    from crowdnav.data import get_data_home as locate

    home = str(locate(data_home))
    run = [r for r in rungs if r != 1] + ([0] if 1 in rungs and 0 not in rungs else [])
    if episodes is not None and len(episodes) < IN_PROCESS_BELOW:
        n_jobs = 1
    parts = _per_robot(robot_rungs, robots, n_jobs, run, home, episodes)
    out = {key: value for part in parts for key, value in part.items()}
    if 1 in rungs:
        optimal = _optimal_on_their_grid(home)
        for robot in robots:
            base = out[(0, robot)].copy()
            base["optimal_steps"] = optimal[base.index.to_numpy()]
            out[(1, robot)] = base
    return {key: out[key] for key in sorted(out) if key[0] in rungs}


def _per_robot(func, robots, n_jobs: int, *args) -> list:
    """``[func(robot, *args) for robot in robots]``, over ``n_jobs`` processes."""
    return _per_job(func, [(robot, {}) for robot in robots], n_jobs, *args)


def _per_job(func, jobs, n_jobs: int, *args) -> list:
    """``[func(robot, *args, **kwargs) for robot, kwargs in jobs]``, over
    ``n_jobs`` processes."""
    if n_jobs <= 1:
        return [func(robot, *args, **kwargs) for robot, kwargs in jobs]
    from joblib import Parallel, delayed

    with warnings.catch_warnings():
        # loky says so when it replaces an idle worker of its reused pool;
        # the results are unaffected, and the notice would make the
        # notebook's output differ from run to run.
        warnings.filterwarnings("ignore", message="A worker stopped while some jobs")
        return Parallel(n_jobs=n_jobs)(delayed(func)(robot, *args, **kwargs)
                                       for robot, kwargs in jobs)


def paper_values() -> dict:
    """The paper's Table I delay and collisions (SR + SP + MRP) for :data:`ROBOTS`."""
    from crowdnav import paper

    rows = dict(zip(ROBOTS, ("Perfect prediction", "Baseline", "RFR", "Behavior-CNN")))
    return {robot: {"delay (%)": paper.TABLE_I[row]["delay (%)"],
                    "collisions": sum(paper.TABLE_I[row][k] for k in ("SR", "SP", "MRP"))}
            for robot, row in rows.items()}


def authors_block(loop: dict, n_resamples: int = 2000, seed: int = 0) -> pd.DataFrame:
    """Table I's "authors' protocol" block: rung 0's runs as
    :func:`crowdnav.results.table` rows beside the paper's, plus the authors'
    own collision count (``collisions``) and its ``at start`` part."""
    from crowdnav import results

    names = {"Perfect": ("cuddly (Perfect prediction)", "Perfect prediction"),
             "Baseline": ("dummy (Baseline)", "Baseline"),
             "oracle 0.732": ("bully p=0.732 (RFR)", "RFR"),
             "oracle 0.98": ("bully p=0.98 (Behavior-CNN)", "Behavior-CNN")}
    runs = {names[robot][0]: loop[(0, robot)] for robot in ROBOTS}
    out = results.table(runs, {v[0]: v[1] for v in names.values()}, n_resamples, seed)
    out["collisions"] = [int(r["collisions"].sum()) for r in runs.values()]
    out["at start"] = [int(r["at start"].sum()) for r in runs.values()]
    return out


def simulator_policies(forecasts: dict, horizon: int, real: bool = False) -> dict:
    """The four robots as crowdnav policies (rungs 7-10).

    Parameters
    ----------
    forecasts : dict of str to crowdnav.predictors.Predictor
        At least ``"Perfect"`` and ``"Baseline"`` (precomputed tables serve),
        and with ``real`` the predictors of :data:`REAL_PREDICTOR`.
    horizon : int
    real : bool, default False
        The real predictors in place of the oracles (rung 10).

    Returns
    -------
    dict of str to DStarLitePolicy
        Keyed by :data:`ROBOTS`.
    """
    from crowdnav.policies import DStarLitePolicy
    from crowdnav.predictors import NoisyOracle

    out = {}
    for robot in ROBOTS:
        p = _KEEP[robot]
        if p is None or p == 1:
            predictor = forecasts[robot]
        elif real:
            if REAL_PREDICTOR[robot] not in forecasts:
                continue  # that model was not given: the rung has no such row
            predictor = forecasts[REAL_PREDICTOR[robot]]
        else:
            predictor = NoisyOracle(forecasts["Perfect"], p)
        out[robot] = DStarLitePolicy(predictor, horizon=horizon)
    return out


def simulator_records(scene, episode_sets: dict, forecasts: dict, records: dict | None = None,
                      n_jobs: int = 1, seed: int = 0) -> dict:
    """Rungs 7-10 through :func:`crowdnav.results.run`, reusing runs already made.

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
        of runs already made with the same policies: the authors' set at
        horizon 1, the held-out set at horizon 5 (Table I's runs).  A robot
        found there is not run again.
    n_jobs, seed : int

    Returns
    -------
    dict
        ``{(rung, robot): records}``.
    """
    from crowdnav import results

    records = records or {}
    plan = {7: ("authors' 975", 1, False), 8: ("authors' 975", 5, False),
            9: ("held-out", 5, False), 10: ("held-out", 5, True)}
    reusable = {(7, "authors' 975"): 1, (9, "held-out"): 5, (10, "held-out"): 5}
    out = {}
    for rung, (set_name, horizon, real) in plan.items():
        if real and not set(REAL_PREDICTOR.values()) & set(forecasts[set_name]):
            continue  # no real predictor given: no rung 10
        policies = simulator_policies(forecasts[set_name], horizon, real)
        done = records.get(set_name, {}) if (rung, set_name) in reusable else {}
        for robot, policy in policies.items():
            name = f"D* Lite + {policy.predictor.name}"
            if name in done:
                out[(rung, robot)] = done[name]
            elif rung == 10 and (9, robot) in out and robot not in REAL_PREDICTOR:
                out[(rung, robot)] = out[(9, robot)]
        todo = {robot: p for robot, p in policies.items() if (rung, robot) not in out}
        ran = results.run(todo, scene, episode_sets[set_name], n_jobs=n_jobs, seed=seed)
        out.update({(rung, robot): recs for robot, recs in ran.items()})
    return out


# --------------------------------------------------------------------------
# statistics


def collisions_of(records) -> pd.Series:
    """Collisions per episode: the authors' count where the records have it,
    else crowdnav's SR + SP + MRP + held."""
    if "collisions" in records:
        return records["collisions"]
    return records[["SR", "SP", "MRP", "held"]].sum(axis=1)


def interval(records, n_resamples: int = 2000, level: float = 0.95, seed: int = 0) -> dict:
    """Delay and collisions with percentile bootstrap intervals over episodes.

    The same method as :func:`crowdnav.evaluate.bootstrap` (multinomial
    resamples of the episodes, the delay as a ratio of sums over the reached
    episodes, collisions as totals), for the authors' collision count too.
    """
    rng = np.random.default_rng(seed)
    n = len(records)
    weights = rng.multinomial(n, np.full(n, 1 / n), size=int(n_resamples)).astype(float)
    reached = records["reached"].to_numpy(bool)
    steps = records["steps"].to_numpy(float) * reached
    optimal = records["optimal_steps"].to_numpy(float) * reached
    collisions = collisions_of(records).to_numpy(float)
    tail = (1 - level) / 2 * 100
    delays = (weights @ steps / (weights @ optimal) - 1) * 100
    totals = weights @ collisions
    out = {"delay (%)": (steps.sum() / optimal.sum() - 1) * 100,
           "collisions": collisions.sum()}
    for key, values in (("delay (%)", delays), ("collisions", totals)):
        out[f"{key} low"], out[f"{key} high"] = np.percentile(values, [tail, 100 - tail])
    out["episodes"] = n
    out["timeouts"] = int((~reached).sum())
    for key in ("SR", "SP", "MRP", "held"):
        out[key] = int(records[key].sum()) if key in records else np.nan
    return out


def summarise(records: dict, n_resamples: int = 2000, seed: int = 0) -> pd.DataFrame:
    """The ladder table from ``{(rung, robot): records}``.

    Returns
    -------
    pandas.DataFrame
        One row per rung and robot: ``rung, name, robot``, delay and
        collisions with their intervals, ``episodes, timeouts`` and the
        SR / SP / MRP / held split where the rung has it.
    """
    names = {r.number: r.name for r in RUNGS}
    rows = []
    for (rung, robot), recs in records.items():
        rows.append({"rung": rung, "name": names[rung], "robot": robot,
                     **interval(recs, n_resamples, seed=seed)})
    out = pd.DataFrame(rows).sort_values(["rung", "robot"], key=_robot_order,
                                         kind="stable").reset_index(drop=True)
    out.insert(3, "method", [method_name(r, robot) for r, robot in zip(out["rung"], out["robot"])])
    return out


def method_name(rung: int, robot: str) -> str:
    """What a ladder row ran: the robot, except on the last rung, where the
    real predictor takes the oracle's place and names the row."""
    if rung == RUNGS[-1].number and robot in REAL_PREDICTOR:
        return f"{REAL_PREDICTOR[robot]} (for {robot})"
    return robot


def _robot_order(column):
    return column.map({r: i for i, r in enumerate(ROBOTS)}) if column.name == "robot" \
        else column


def table() -> pd.DataFrame:
    """:data:`RUNGS` as a table (number, name, what changes, and the
    :data:`RUNG_MARKS`)."""
    out = pd.DataFrame([vars(r) for r in RUNGS]).rename(columns={"number": "rung"})
    out["marks"] = out["rung"].map(RUNG_MARKS).fillna("")
    return out


def describe(ladder: pd.DataFrame, paper: bool = True) -> str:
    """The ladder in sentences (Markdown), built from its table: rung 0 beside
    the paper, then, rung by rung, only the changes that lie outside the
    previous rung's bootstrap interval (in bold); the rungs where nothing
    moved are named together in one line.  Rows of the last rung are named
    after the predictor that ran (:func:`method_name`).  ``paper``: quote the
    paper's values beside rung 0 (False at smoke scale, where a few episodes
    are not comparable with them)."""
    reference = paper_values() if paper else {}
    rungs = sorted(set(ladder["rung"]))
    names = {r.number: r.name for r in RUNGS}

    lines = []
    first = rungs[0]
    parts = []
    for robot in ROBOTS:
        row = ladder[(ladder.rung == first) & (ladder.robot == robot)]
        if len(row):
            row = row.iloc[0]
            beside = (f" (paper {reference[robot]['delay (%)']:.2f}% / "
                      f"{reference[robot]['collisions']:.0f})" if robot in reference else "")
            parts.append(f"{robot} {row['delay (%)']:.2f}% / {row['collisions']:.0f}{beside}")
    lines.append(f"* **Rung {first}, {names[first]}** (delay / collisions): " + "; ".join(parts)
                 + ".")
    quiet = []
    for before, after in zip(rungs, rungs[1:]):
        parts = []
        for robot in ROBOTS:
            a = ladder[(ladder.rung == before) & (ladder.robot == robot)]
            b = ladder[(ladder.rung == after) & (ladder.robot == robot)]
            if a.empty or b.empty:
                continue
            a, b = a.iloc[0], b.iloc[0]
            bits = []
            for stat, unit, digits in (("delay (%)", "%", 2), ("collisions", "", 0)):
                if not a[f"{stat} low"] <= b[stat] <= a[f"{stat} high"]:
                    bits.append(f"**{stat.split()[0]} {a[stat]:.{digits}f}{unit} → "
                                f"{b[stat]:.{digits}f}{unit}**")
            if bits:
                parts.append(f"{method_name(after, robot)}: " + ", ".join(bits))
        mark = f" ({RUNG_MARKS[after]})" if after in RUNG_MARKS else ""
        if parts:
            lines.append(f"* **Rung {after}, {names[after]}**{mark}: " + "; ".join(parts) + ".")
        else:
            quiet.append(f"{after} ({names[after]}"
                         + (f"; {RUNG_MARKS[after]})" if after in RUNG_MARKS else ")"))
    if quiet:
        lines.append("* No value moves beyond the previous rung's interval at rung"
                     f"{'s' if len(quiet) > 1 else ''} " + ", ".join(quiet) + ".")
    return "\n".join(lines)


# --------------------------------------------------------------------------
# rung 0 without the planner filter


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

SELECTION_SETS = ("975 published", "all candidates")


def robot_unfiltered(robot: str, data_home, n=None, seed: int = 0,
                     step_cap: int | None = UNFILTERED_STEP_CAP, part=(0, 1)) -> pd.DataFrame:
    """One robot over the generator's candidates (one worker's job of
    :func:`unfiltered_records`).

    ``part = (k, m)`` runs only every ``m``-th candidate from the ``k``-th:
    a share of the work for a robot that draws no random numbers (whose
    episodes do not depend on the ones run before them)."""
    import time

    clock = time.process_time()
    candidates = authors.generator_candidates(data_home)
    if n is not None:
        candidates = candidates.iloc[:int(n)]
    k, m = part
    if m > 1 and robot not in DRAW_FREE:
        raise ValueError(f"{robot} draws from one stream through the candidates; "
                         "it cannot be split")
    candidates = candidates.iloc[k::m]
    p = _KEEP[robot]
    obstacles = authors._obstacles_for("dummy" if p is None else "bully", p or 1.0)
    crowd, static = authors.load_crowd(data_home), authors._static_cells()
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
    Processor time on all 2,772 candidates: Baseline about 306 s, Perfect 19
    s, the oracles 16 s each.  256 s of the Baseline's are spent in the 200
    candidates that take over half a second each (181 of them end in a
    cycle), where searches hit the expansion cap of the authors' D* Lite
    (their grid is unbounded); they wait a few steps without a path each,
    none more than 9 in a row (see :func:`crowdnav.authors.run_episode`), so
    no cap on such waits would shorten them without changing a result.
    """
    from crowdnav.data import get_data_home as locate

    home = str(locate(data_home))
    if n is not None and n < IN_PROCESS_BELOW:
        n_jobs = 1
    # The Baseline's runs cost nine tenths of the processor time; it draws no
    # random numbers, so its candidates are split over the workers, in
    # interleaved shares (the slow candidates are not spread evenly).
    jobs = [(robot, {"part": (k, m)}) for robot in robots
            for m in [2 * n_jobs if n_jobs > 1 and robot in DRAW_FREE else 1]
            for k in range(m)]
    jobs.sort(key=lambda job: job[1]["part"][1] == 1)  # the shares first: the longest jobs
    done = _per_job(robot_unfiltered, jobs, n_jobs, home, n, seed, step_cap)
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
        finished episodes, and the paper's values beside the published row.
    """
    paper = paper_values()
    rows = []
    for robot in unfiltered:
        for name, records in zip(SELECTION_SETS, (loop[(0, robot)], unfiltered[robot])):
            outcome = records["outcome"] if "outcome" in records else pd.Series(
                np.where(records["reached"], "finished", "capped"), index=records.index)
            finished = records[(outcome == "finished").to_numpy()]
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
            rows.append(row)
    return pd.DataFrame(rows)


def describe_selection(table: pd.DataFrame) -> str:
    """What the planner filter does to rung 0, in sentences (Markdown) built
    from :func:`selection_table`."""
    published, everything = SELECTION_SETS
    lines = []
    for robot, rows in table.groupby("robot", sort=False):
        sel, allc = (rows[rows.episodes == name].iloc[0] for name in (published, everything))
        bits = []
        for stat, unit, digits in (("delay (%)", "%", 2), ("collisions per 1000", "", 1)):
            change = allc[stat] - sel[stat]
            verb = "lowers" if change > 0 else "raises" if change < 0 else "changes"
            what = "delay" if unit else "collisions per 1000 finished episodes"
            size = f"{abs(change):.{digits}f}{' points' if unit else ''}"
            bits.append(f"{verb} {what} by {size} (all candidates {allc[stat]:.{digits}f}{unit} "
                        f"[{allc[f'{stat} low']:.{digits}f}, {allc[f'{stat} high']:.{digits}f}] "
                        f"→ published {sel[stat]:.{digits}f}{unit} "
                        f"[{sel[f'{stat} low']:.{digits}f}, {sel[f'{stat} high']:.{digits}f}])")
        lines.append(f"* **{robot}**: of {allc['candidates']:.0f} candidates, "
                     f"{allc['cycle']:.0f} end in a cycle of the path extraction and "
                     f"{allc['capped']:.0f} at the step cap; {allc['finished']:.0f} finish. "
                     f"The selection " + "; it ".join(bits) + ".")
    text = "\n".join(lines)
    base = table[(table.robot == "Baseline") & (table.episodes == everything)]
    filter_text = ("The filter was the Baseline robot's planner finishing: the authors kept a "
                   "candidate only when their dummy robot reached the goal within 5 s")
    if len(base):
        b = base.iloc[0]
        filter_text += (f" (here {b['finished']:.0f} of {b['candidates']:.0f} candidates finish "
                        f"for it, {b['cycle']:.0f} cycle)")
    return (text + "\n\n" + filter_text + ". The selection therefore favours episodes where the "
            "authors' planner works, and every robot is measured on them.")
