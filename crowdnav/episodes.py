"""Episode sets: the navigation tasks a robot is evaluated on (docs/design.md, "Episodes").

An :class:`EpisodeSet` holds episodes as arrays with where they came from: a
seed and a window of start steps for generated sets, or the paper authors'
975 episodes (``paper-episodes/gen_paths.npy`` of avgaydashenko/cuddly-robot-part-2,
commit 7feede48), read by :func:`gen_paths`, the one loader of that file.
Sets are saved as CSV with their provenance and checked row by row on load.
"""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np
from tqdm.auto import tqdm

from crowdnav import grid
from crowdnav.cache import atomic_write
from crowdnav.data import DataError, get_data_home
from crowdnav.planning.reference import distances_to

__all__ = ["EPISODE_COLUMNS", "Episode", "EpisodeSet", "gen_paths", "paper_array", "paper_path"]


class SceneLike(Protocol):
    """What an episode set reads of the scene it is generated in or checked against.

    :class:`crowdnav.sim.Scene` is one; written here as an interface so that this
    module, which ``crowdnav.sim`` imports, does not import it back.
    """

    n_steps: int
    walkable: np.ndarray

    def occupied(self, t: int) -> np.ndarray: ...

    def optimal_steps(self, start, goal, walkable=None) -> float: ...


_QUIET_BELOW = 2000
"""Episodes :meth:`EpisodeSet.generate` draws without a progress bar (a few seconds)."""
_FETCH = "run `crowdnav fetch --force paper-episodes` for the pinned file"


def paper_path(name: str, data_home=None) -> Path:
    """Where the authors' file ``name`` lies in the data home."""
    return get_data_home(data_home) / "paper-episodes" / name


def paper_array(name: str, data_home=None) -> np.ndarray:
    """One of the authors' int64 arrays (``gen_paths.npy``, ``results.npy``), checked.

    Raises
    ------
    crowdnav.data.DataError
        Naming the file: missing, not a NumPy file, or not int64 (NaN in a
        float array would become INT64_MIN; a narrower type may have wrapped).
    """
    path = paper_path(name, data_home)
    try:
        array = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise DataError(f"{path} is missing; run `crowdnav fetch paper-episodes` or set "
                        "CROWDNAV_DATA to a data home that has it.", path) from None
    except Exception as err:  # noqa: BLE001 -- NumPy's header parser raises SyntaxError too
        raise DataError(f"{path}: not a NumPy array file ({type(err).__name__}); {_FETCH}",
                        path) from None
    if not isinstance(array, np.ndarray) or array.dtype != np.int64:
        raise DataError(f"{path}: expected integer rows (int64), got "
                        f"{getattr(array, 'dtype', type(array))}; {_FETCH}", path)
    return array


def gen_paths(data_home=None) -> np.ndarray:
    """The authors' 975 episodes, int64 rows ``[start_step, start_row, start_col,
    goal_row, goal_col, optimal_steps]`` (``paper-episodes/gen_paths.npy``)."""
    rows = paper_array("gen_paths.npy", data_home)
    if rows.ndim != 2 or rows.shape[1] != 6 or not len(rows):
        path = paper_path("gen_paths.npy", data_home)
        raise DataError(f"{path}: expected rows of 6 integers, got shape {rows.shape}", path)
    return rows


@dataclass(frozen=True)
class Episode:
    """A navigation task: leave ``start`` at ``start_step``, reach ``goal``."""

    start_step: int
    start: tuple[int, int]
    goal: tuple[int, int]
    optimal_steps: int


@dataclass(frozen=True, eq=False)
class EpisodeSet:
    """Episodes as arrays, with where they came from.

    Attributes
    ----------
    start_step : ndarray of int, shape (n,)
    start, goal : ndarray of int, shape (n, 2)
        ``(row, col)`` cells.
    optimal_steps : ndarray of int, shape (n,)
    seed : int or None
        The seed they were generated from (None for the authors' set).
    window : (int, int) or None
        ``[first, stop)`` steps the start steps were drawn from.
    open_grid : bool
        Replay them with every cell walkable (the authors' protocol, whose
        optimal steps ignore walls).
    source : str
    """

    start_step: np.ndarray
    start: np.ndarray
    goal: np.ndarray
    optimal_steps: np.ndarray
    seed: int | None = None
    window: tuple[int, int] | None = None
    open_grid: bool = False
    source: str = "generated"
    notes: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.start_step)

    def __getitem__(self, i: int) -> Episode:
        return Episode(int(self.start_step[i]), tuple(int(v) for v in self.start[i]),
                       tuple(int(v) for v in self.goal[i]), int(self.optimal_steps[i]))

    def __iter__(self):
        return (self[i] for i in range(len(self)))

    def __repr__(self) -> str:
        return (f"EpisodeSet({len(self)} episodes, source={self.source!r}, seed={self.seed}, "
                f"window={self.window}, open_grid={self.open_grid})")

    def walkable_for(self, scene: SceneLike) -> np.ndarray:
        return np.ones(grid.SHAPE, bool) if self.open_grid else scene.walkable

    def head(self, n: int) -> EpisodeSet:
        """The first ``n`` episodes."""
        return EpisodeSet(self.start_step[:n], self.start[:n], self.goal[:n],
                          self.optimal_steps[:n], self.seed, self.window, self.open_grid,
                          self.source, self.notes)

    @classmethod
    def generate(cls, scene: SceneLike, n: int, seed: int, window: tuple[int, int],
                 min_distance: int = 10, progress: bool = False) -> EpisodeSet:
        """Draw ``n`` episodes from a seed (docs/design.md, "Episodes").

        Start steps are uniform in ``window``; start and goal are uniform
        over walkable cells with nobody in them at the start step, at least
        ``min_distance`` king moves apart.  ``progress`` shows a bar when
        there are more than :data:`_QUIET_BELOW` to draw (some 3 ms each).
        """
        first, stop = (int(v) for v in window)
        if not 0 <= first < stop <= scene.n_steps - 1:
            raise ValueError(f"window {window} must lie inside 0..{scene.n_steps - 1}")
        if n < 0:
            raise ValueError("n must be non-negative")
        rng = np.random.default_rng(np.random.SeedSequence(seed))
        walk = np.argwhere(scene.walkable)
        out = []
        bar = None
        if progress and n > _QUIET_BELOW:
            bar = tqdm(total=n, desc="drawing episodes")
        while len(out) < n:
            t = int(rng.integers(first, stop))
            free = walk[~scene.occupied(t)[walk[:, 0], walk[:, 1]]]
            a, b = free[rng.integers(len(free), size=2)]
            if grid.chebyshev(a, b) < min_distance:
                continue
            optimal = scene.optimal_steps(a, b)
            if np.isfinite(optimal):
                out.append((t, *a, *b, int(optimal)))
                if bar is not None:
                    bar.update()
        if bar is not None:
            bar.close()
        rows = np.array(out, dtype=np.int64).reshape(-1, 6)
        return cls(rows[:, 0], rows[:, 1:3], rows[:, 3:5], rows[:, 5], int(seed),
                   (first, stop), False, "generated", {"min_distance": min_distance})

    @classmethod
    def from_authors(cls, data_home=None, scene: SceneLike | None = None) -> EpisodeSet:
        """The paper authors' 975 episodes (``paper-episodes/gen_paths.npy``).

        Their optimal steps equal the Chebyshev distance for every episode:
        the authors planned on the open grid, with no walls.  The set is
        therefore replayed on the open grid (``open_grid=True``).  With a
        ``scene``, ``notes`` records how many endpoints fall on cells its
        walkable mask rejects and how many optimal paths would be longer with
        walls.
        """
        path = paper_path("gen_paths.npy", data_home)
        rows = gen_paths(data_home)
        where = "row {i} (0-based)"
        _check_rows(rows, path, where, scene)
        if scene is not None:
            _check_paths(rows, path, where, scene, open_grid=True)
        notes = {}
        if scene is not None:
            w = scene.walkable
            off = ~w[rows[:, 1], rows[:, 2]] | ~w[rows[:, 3], rows[:, 4]]
            notes["endpoints off the walkable mask"] = int(off.sum())
            notes["optimal steps = Chebyshev distance"] = int(
                (grid.chebyshev(rows[:, 1:3], rows[:, 3:5]) == rows[:, 5]).sum())
        at_goal = (rows[:, 1:3] == rows[:, 3:5]).all(axis=1)
        notes["episodes that start at their goal"] = int(at_goal.sum())
        return cls(rows[:, 0], rows[:, 1:3], rows[:, 3:5], rows[:, 5], None, None, True,
                   "authors (gen_paths.npy)", notes)

    def save(self, path: os.PathLike | str) -> Path:
        """CSV with a header line that records seed, window, source and the number of
        episodes (so that a file cut short at a line boundary is recognised)."""
        path = Path(path)
        with atomic_write(path) as tmp, open(tmp, "w", newline="", encoding="utf-8") as f:
            window = "" if self.window is None else f"{self.window[0]}:{self.window[1]}"
            seed = "" if self.seed is None else self.seed
            f.write(f"# crowdnav episodes; seed={seed}; window={window}; "
                    f"open_grid={int(self.open_grid)}; source={self.source}; "
                    f"episodes={len(self)}\n")
            w = csv.writer(f)
            w.writerow(EPISODE_COLUMNS)
            w.writerows(np.column_stack([self.start_step, self.start, self.goal,
                                         self.optimal_steps]).tolist())
        return path

    @classmethod
    def load(cls, path: os.PathLike | str, scene: SceneLike | None = None) -> EpisodeSet:
        """Read an episode file written by :meth:`save`.

        The two header lines are required (a file without its column line
        would otherwise lose its first episode), and so is at least one
        episode.  Every row is checked (six whole numbers, cells on the 36x64
        grid, optimal steps no fewer than the king moves from start to goal);
        with a ``scene`` also a start step inside its recording, start and
        goal walkable on the grid the episode is replayed on, and optimal
        steps no more than the shortest path there, so that a delay can never
        come out negative.  Anything else raises
        :class:`crowdnav.data.DataError` naming the file and the line.
        """
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError as err:
            raise DataError(f"{path}: not a crowdnav episode file (not UTF-8 text: {err.reason} "
                            f"at byte {err.start})", path) from None
        except IsADirectoryError:
            raise DataError(f"{path} is a folder, not an episode file", path) from None
        lines = text.splitlines()
        if not lines or not lines[0].startswith("# crowdnav episodes"):
            raise DataError(f"{path}, line 1: not a crowdnav episode file (expected the header "
                            "line '# crowdnav episodes; seed=...', which EpisodeSet.save writes)",
                            path)
        meta = _episode_meta(path, lines[0])
        if len(lines) < 2 or lines[1].strip() != ",".join(EPISODE_COLUMNS):
            got = lines[1] if len(lines) > 1 else "nothing"
            raise DataError(f"{path}, line 2: expected the column line "
                            f"'{','.join(EPISODE_COLUMNS)}', got {got[:80]!r}", path)
        values = []
        for line, row in enumerate(csv.reader(lines[2:]), start=3):
            if not row:
                continue  # a blank line (a trailing newline too many)
            try:
                values.append([int(v) for v in row])
            except ValueError:
                raise DataError(f"{path}, line {line}: expected whole numbers, got "
                                f"{','.join(row)[:80]!r}", path) from None
            if len(row) != 6:
                raise DataError(f"{path}, line {line}: expected 6 values (start_step, "
                                f"start_row, start_col, goal_row, goal_col, optimal_steps), "
                                f"got {len(row)}", path)
        if not values:
            raise DataError(f"{path}: no episodes (the file has its header lines only)", path)
        if meta["episodes"] is not None and meta["episodes"] != len(values):
            raise DataError(f"{path}: the header line says {meta['episodes']} episodes, the file "
                            f"holds {len(values)} (cut short, or rows added by hand?)", path)
        try:
            rows = np.array(values, dtype=np.int64).reshape(-1, 6)
        except OverflowError:
            raise DataError(f"{path}: a value does not fit a 64-bit integer", path) from None
        lines_of = [i + 3 for i, row in enumerate(csv.reader(lines[2:])) if row]
        _check_rows(rows, path, "line {line}", scene, lines=lines_of)
        if meta["window"] is not None:
            first, stop = meta["window"]
            outside = np.flatnonzero((rows[:, 0] < first) | (rows[:, 0] >= stop))
            if len(outside):
                raise DataError(f"{path}, line {lines_of[outside[0]]}: start step "
                                f"{rows[outside[0], 0]} lies outside the header's window "
                                f"{first}:{stop}", path)
        open_grid = meta.get("open_grid") == "1"
        if scene is not None:
            _check_paths(rows, path, "line {line}", scene, open_grid, lines=lines_of)
        return cls(rows[:, 0], rows[:, 1:3], rows[:, 3:5], rows[:, 5], meta.get("seed"),
                   meta.get("window"), open_grid, meta.get("source", "generated"),
                   {"file": str(path)})


EPISODE_COLUMNS = ("start_step", "start_row", "start_col", "goal_row", "goal_col",
                   "optimal_steps")


def _episode_meta(path, header: str) -> dict:
    """The ``key=value`` fields of an episode file's first line, checked."""
    meta = {}
    for part in header[1:].split(";")[1:]:
        key, eq, value = part.strip().partition("=")
        if not eq:
            raise DataError(f"{path}, line 1: expected key=value fields after "
                            f"'# crowdnav episodes;', got {part.strip()[:40]!r}", path)
        meta[key] = value
    try:
        meta["seed"] = int(meta["seed"]) if meta.get("seed") else None
        # Files written before the count was recorded have no episodes= field.
        meta["episodes"] = int(meta["episodes"]) if meta.get("episodes") else None
        if meta.get("window"):
            first, stop = (int(v) for v in meta["window"].split(":"))
            meta["window"] = (first, stop)
        else:
            meta["window"] = None
    except ValueError:
        raise DataError(f"{path}, line 1: seed and episodes must be whole numbers and window "
                        "'first:stop' (whole numbers)", path) from None
    if meta["seed"] is not None and meta["seed"] < 0:
        raise DataError(f"{path}, line 1: seed={meta['seed']}; a seed is 0 or more", path)
    if meta["episodes"] is not None and meta["episodes"] < 1:
        raise DataError(f"{path}, line 1: episodes={meta['episodes']}; a file holds 1 or more",
                        path)
    if meta["window"] is not None and not 0 <= meta["window"][0] < meta["window"][1]:
        # EpisodeSet.generate draws start steps from first .. stop - 1.
        raise DataError(f"{path}, line 1: window={meta['window'][0]}:{meta['window'][1]} is "
                        "empty or ends before it starts (expected first:stop, "
                        "0 <= first < stop)", path)
    return meta


def _check_paths(rows, path, where: str, scene, open_grid: bool, lines=None, first_line=0):
    """Refuse episodes whose start or goal is not walkable on the grid they are
    replayed on, or whose optimal steps exceed the shortest path there (the
    delay would come out negative)."""
    def refuse(i, what):
        at = where.format(i=i, line=lines[i] if lines is not None else first_line + i)
        raise DataError(f"{path}, {at}: {what} (row {rows[i].tolist()})", path)

    walkable = np.ones(grid.SHAPE, bool) if open_grid else np.asarray(scene.walkable, bool)
    grid_name = "the open grid" if open_grid else "the scene's walkable grid"
    for i, (start, goal) in enumerate(zip(rows[:, 1:3], rows[:, 3:5])):
        for name, cell in (("start", start), ("goal", goal)):
            if not walkable[tuple(cell)]:
                refuse(i, f"the {name} cell {tuple(int(v) for v in cell)} is not walkable")
    if open_grid:
        shortest = grid.chebyshev(rows[:, 1:3], rows[:, 3:5]).astype(float)
    else:
        shortest = np.empty(len(rows))
        goals, which = np.unique(rows[:, 3:5], axis=0, return_inverse=True)
        for g, goal in enumerate(goals):
            mine = np.flatnonzero(which.reshape(-1) == g)
            dist = distances_to(walkable, goal)
            shortest[mine] = dist[rows[mine, 1], rows[mine, 2]]
    unreachable = np.flatnonzero(~np.isfinite(shortest))
    if len(unreachable):
        refuse(unreachable[0], f"the goal cannot be reached from the start on {grid_name}")
    longer = np.flatnonzero(rows[:, 5] > shortest)
    if len(longer):
        i = longer[0]
        refuse(i, f"optimal steps {rows[i, 5]}, more than the shortest path "
               f"({int(shortest[i])} steps) on {grid_name}; the delay would come out too low")


def _check_rows(rows, path, where: str, scene: SceneLike | None = None, first_line: int = 0,
                lines=None):
    """Refuse episode rows the simulator cannot run, naming the file and row
    (``where`` is formatted with ``i``, the row index, and ``line``: the
    ``lines[i]`` given, else ``first_line + i``)."""
    def refuse(i, what):
        at = where.format(i=i, line=lines[i] if lines is not None else first_line + i)
        raise DataError(f"{path}, {at}: {what} (row {rows[i].tolist()})", path)

    cells = np.concatenate([rows[:, 1:3], rows[:, 3:5]], axis=1)
    limits = np.array([grid.N_ROWS, grid.N_COLS] * 2)
    off = np.flatnonzero(((cells < 0) | (cells >= limits)).any(axis=1))
    if len(off):
        refuse(off[0], f"a cell off the {grid.N_ROWS}x{grid.N_COLS} grid (rows 0.."
               f"{grid.N_ROWS - 1}, columns 0..{grid.N_COLS - 1})")
    # No path is shorter than the king moves between start and goal; 0 is
    # right only for an episode that starts at its goal (the authors' set has one).
    least = grid.chebyshev(rows[:, 1:3], rows[:, 3:5])
    short = np.flatnonzero(rows[:, 5] < least)
    if len(short):
        i = short[0]
        refuse(i, f"optimal steps {rows[i, 5]}, fewer than the {least[i]} king moves from "
               "start to goal")
    last = (scene.n_steps - 2) if scene is not None else None
    outside = np.flatnonzero((rows[:, 0] < 0) | ((rows[:, 0] > last) if last is not None
                                                  else False))
    if len(outside):
        bound = f"0..{last}" if last is not None else "0 or more"
        refuse(outside[0], f"start step {rows[outside[0], 0]} is outside the recording "
               f"(steps {bound} can start an episode)")
