"""The authors' ``results.npy``, regenerated: their robots on their 975 episodes.

:func:`replay` regenerates each of the seven rows (:data:`ROWS`) exactly, the
random stream positioned as the authors' notebook runs had it;
:func:`replay_robot` runs any of their robots over their episodes in their
protocol (their loop, :func:`crowdnav.authors.run_episode`), with crowdnav's
split of the collisions added.  Delay is ``sum(steps) / sum(optimal) - 1``
with ``optimal`` the Chebyshev distance of ``gen_paths.npy`` (paper, section
V-B, eq. for D).
"""

from __future__ import annotations

import functools

import numpy as np
import pandas as pd
from tqdm.auto import tqdm

from crowdnav.authors.inputs import ROWS, load_crowd, static_cells
from crowdnav.authors.inputs import episodes as load_episodes
from crowdnav.authors.loop import SPLIT, run_episode, split_collisions
from crowdnav.authors.robots import obstacle_rule
from crowdnav.data import get_data_home

__all__ = ["delay", "replay", "replay_robot", "summary"]


def replay_robot(kind: str, p: float = 1.0, seed: int = 0, episodes=None, data_home=None,
                 max_expansions: int = 8000, skip: int = 0, rs=None,
                 split: bool = True, progress: bool = False, planner=None) -> pd.DataFrame:
    """Run one of the authors' robots over their episodes, in their protocol.

    Parameters
    ----------
    kind : {"cuddly", "dummy", "bully"}
    p : float, default 1.0
        Keep probability of a bully's next-step obstacles.
    seed : int, default 0
        ``np.random.RandomState(seed)`` drives the draws, one stream through
        the episodes in order (the authors seeded once per notebook run).
    episodes : sequence of int, optional
        Indices into :func:`episodes` (default all 975), run in this order
        on one stream.
    data_home : path-like, optional
    max_expansions : int, default 8000
        See :class:`AuthorsDStar`.
    skip : int, default 0
        Draws discarded after seeding (a stream position).
    rs : numpy.random.RandomState, optional
        Use (and advance) this stream instead of ``seed`` and ``skip``.
    split : bool, default True
        Add the SR / SP / MRP / held / "at start" split and swaps.
    progress : bool, default False
    planner : class, optional
        Their D* Lite: compiled by default, or
        :class:`~crowdnav.authors.dstar.AuthorsDStar`, the readable one (the
        same records, as plain Python; ``benchmarks/planning.py`` times it).

    Returns
    -------
    pandas.DataFrame
        Index ``episode``; ``steps``, ``collisions``, ``optimal_steps``, the
        split, and ``reached`` / ``timeout`` / ``end_of_recording`` so that
        :func:`crowdnav.evaluate.summarise` and ``bootstrap`` accept it.
    """
    if not (isinstance(p, (int, float, np.integer, np.floating)) and 0 <= p <= 1):
        raise ValueError(f"p is a keep probability, 0..1; got {p!r}")
    if int(max_expansions) != max_expansions or max_expansions < 1:
        raise ValueError(f"max_expansions must be a whole number, 1 or more; got "
                         f"{max_expansions!r}")
    if int(skip) != skip or skip < 0:
        raise ValueError(f"skip must be a whole number, 0 or more; got {skip!r}")
    obstacles = obstacle_rule(kind, p)
    table = load_episodes(data_home)
    index = range(len(table)) if episodes is None else _episode_indices(episodes, len(table))
    if rs is None:
        rs = np.random.RandomState(seed)
        if skip:
            rs.random_sample(int(skip))
    crowd = load_crowd(data_home)
    static = static_cells()
    rows = {}
    for i in tqdm(index, desc=f"{kind} {p:g}", leave=False, disable=not progress):
        e = table.iloc[i]
        result = run_episode(crowd, static, int(e.start_step), (e.start_row, e.start_col),
                             (e.goal_row, e.goal_col), obstacles, rs, max_expansions,
                             planner=planner)
        row = {"steps": result["steps"], "collisions": result["collisions"],
               "optimal_steps": int(e.optimal_steps)}
        if split:
            row.update(split_collisions(crowd, int(e.start_step), result["trajectory"]))
        rows[i] = row
    out = pd.DataFrame.from_dict(rows, orient="index")
    out.index.name = "episode"
    out["reached"], out["timeout"], out["end_of_recording"] = True, False, False
    return out


def _episode_indices(episodes, n: int) -> list[int]:
    """``episodes`` as indices into the ``n`` episodes, checked: whole numbers
    ``0..n-1`` (a negative or fractional index would run another episode
    than the one it labels)."""
    if isinstance(episodes, (str, bytes)) or not hasattr(episodes, "__iter__"):
        raise ValueError(f"episodes must be a sequence of episode indices, got {episodes!r}")
    out = []
    for i in episodes:
        if isinstance(i, (bool, np.bool_)) or not isinstance(i, (int, np.integer)):
            raise ValueError(f"episodes: {i!r} is not a whole number (episode indices are "
                             f"0..{n - 1})")
        if not 0 <= i < n:
            raise ValueError(f"episodes: {int(i)} is outside 0..{n - 1}")
        out.append(int(i))
    return out


# How each row of results.npy was run: (kind, p, max_expansions, stream).  A
# stream is a list of (episodes, how the stream is positioned): "seed" is a
# fresh RandomState(0) advanced by n draws; "after" continues the stream left
# by replaying the named rows in order from a fresh seed(0).
_RUNS = {
    "cuddly": ("cuddly", 1.0, 8000, [(slice(0, 975), ("after", ()))]),
    "dummy": ("dummy", 1.0, 8000, [(slice(0, 975), ("after", ("cuddly",)))]),
    "bully 0.2": ("bully", 0.2, 8000, [(slice(0, 975), ("after", ("cuddly", "dummy")))]),
    "bully 0.4": ("bully", 0.4, 8000,
                  [(slice(0, 975), ("after", ("cuddly", "dummy", "bully 0.2")))]),
    "bully 0.8": ("bully", 0.8, 8000, [(slice(0, 975), ("seed", 0))]),
    "bully 0.9": ("bully", 0.9, 1000, [(slice(0, 372), ("seed", 126_472)),
                                       (slice(372, 975), ("seed", 48_704))]),
    "bully 0.99": ("bully", 0.99, 1000, [(slice(0, 975), ("seed", 78_440))]),
}


@functools.lru_cache(maxsize=16)
def _replayed(row: str, home: str):
    kind, p, cap, parts = _RUNS[row]
    frames, stream = [], None
    for part, (how, arg) in parts:
        if how == "seed":
            stream = np.random.RandomState(0)
            if arg:
                stream.random_sample(arg)
        elif arg:
            stream = _copy_stream(_replayed(arg[-1], home)[1])
        else:
            stream = np.random.RandomState(0)
        frames.append(replay_robot(kind, p, episodes=range(975)[part], data_home=home,
                                   max_expansions=cap, rs=stream))
    return pd.concat(frames), _copy_stream(stream)


def _copy_stream(rs: np.random.RandomState) -> np.random.RandomState:
    out = np.random.RandomState()
    out.set_state(rs.get_state())
    return out


def replay(row: str, data_home=None) -> pd.DataFrame:
    """One row of the authors' ``results.npy``, regenerated.

    The random stream is positioned as the authors' notebook runs had it:
    ``cuddly, dummy, bully 0.2, bully 0.4`` ran one after another on one
    stream seeded with ``np.random.seed(0)``; ``bully 0.8`` after a fresh
    seed.  For ``bully 0.9`` and ``bully 0.99`` the position was *recovered*
    (the published rows match on every episode at these positions and at no
    nearby one): ``bully 0.99`` = seed 0 with 78,440 draws discarded;
    ``bully 0.9`` ran in two parts, episodes 0-371 after 126,472 draws and
    372-974 after 48,704.  The first five rows were made with an expansion
    cap of 8000, the last two with 1000 (the planner's default changed
    between the authors' commits).

    Parameters
    ----------
    row : str
        One of :data:`ROWS`.
    data_home : path-like, optional

    Returns
    -------
    pandas.DataFrame
        As :func:`replay_robot`.
    """
    if row not in _RUNS:
        raise ValueError(f"unknown row {row!r}; expected one of {ROWS}")
    return _replayed(row, str(get_data_home(data_home)))[0].copy()


def delay(records) -> float:
    """The paper's delay in percent: ``sum(steps) / sum(optimal) - 1``."""
    return float((records["steps"].sum() / records["optimal_steps"].sum() - 1) * 100)


def summary(records) -> dict:
    """Delay and collision totals of a replay."""
    out = {"delay (%)": delay(records), "collisions": int(records["collisions"].sum())}
    out.update({k: int(records[k].sum()) for k in (*SPLIT, "swaps") if k in records})
    return out
