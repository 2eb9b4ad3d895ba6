"""D* Lite with pedestrian prediction (paper, section IV-A-4; docs/design.md, "Policies")."""

from __future__ import annotations

import functools
import time

import numpy as np
import pandas as pd

from crowdnav import grid
from crowdnav.planning import DStarLite, astar
from crowdnav.policies.base import Policy, action_towards
from crowdnav.predictors.base import check_occupancy
from crowdnav.sim import Simulator

__all__ = ["DStarLitePolicy", "replanning_trace"]

_CELLS = grid.N_ROWS * grid.N_COLS
_OFF_GRID = _CELLS
"""The cell number that pads :func:`_reach_table`'s rows: one past the grid, never
walkable (the policy's walkable table carries a False there)."""


class DStarLitePolicy(Policy):
    """Plan around the cells a predictor expects to be occupied.

    Each step, from the robot's cell ``s``, a cell ``c`` is blocked when the
    predictor marks it occupied at step ``k = chebyshev(s, c)`` ahead, for
    ``1 <= k <= horizon``: the robot could first be there in ``k`` steps, so
    that is when its occupancy matters.  Cells farther away are free (the
    freespace assumption).  The cells whose state changed since the last
    step are fed to D* Lite incrementally; the robot takes the first move
    of the path and stays when no path exists.

    ``horizon=1`` is the authors' protocol: only the next step's predicted
    pedestrians are obstacles.

    Parameters
    ----------
    predictor : crowdnav.predictors.base.Forecaster or None
        Fitted: a :class:`~crowdnav.predictors.Predictor`, or any forecaster
        of occupied cells.  None plans on the empty grid (ignores
        pedestrians).
    horizon : int, default 5
        1..5.
    """

    asks_occupancy_only = True  # see Policy: the evaluator may hand it a table of forecasts

    def __init__(self, predictor=None, horizon: int = 5, record: bool = False):
        if not 1 <= int(horizon) <= 5:
            raise ValueError(
                f"horizon must be 1..5 (the predictors look 5 steps ahead), got {horizon}"
            )
        self.predictor = predictor
        self.horizon = int(horizon)
        self.record = bool(record)
        self.name = f"D* Lite + {'no prediction' if predictor is None else predictor.name}"

    def reset(self, scene, episode, walkable, rng=None) -> None:
        super().reset(scene, episode, walkable, rng)
        if self.predictor is not None:  # a stochastic predictor draws from this episode
            self.predictor.reset(self.rng)
        self.planner = DStarLite(self.walkable, episode.start, episode.goal)
        # One False past the grid: the padding of _reach_table's rows reads it.
        self._walkable_flat = np.append(self.walkable.reshape(-1), False)
        self._reach_cells, self._reach_read = _reach_table(self.horizon)
        self._blocked_flat: list[int] = []  # sorted flat cell numbers
        self._at = tuple(int(v) for v in episode.start)
        self.expansions_per_step: list[int] = []
        self.plan_seconds_per_step: list[float] = []
        self.blocked_history: list[np.ndarray] = []  # filled when record=True

    @property
    def blocked(self) -> np.ndarray:
        """The obstacles D* Lite is planning around now, ``(36, 64)``."""
        out = np.zeros(_CELLS, dtype=bool)
        out[self._blocked_flat] = True
        return out.reshape(grid.SHAPE)

    def blocked_cells(self, state) -> np.ndarray:
        """The cells this policy treats as obstacles at ``state``, ``(36, 64)``."""
        out = np.zeros(_CELLS, dtype=bool)
        out[self._blocked_now(state)] = True
        return out.reshape(grid.SHAPE)

    def _blocked_now(self, state) -> np.ndarray:
        """:meth:`blocked_cells` as sorted flat cell numbers.

        Only the cells within ``horizon`` king moves of the robot can be
        blocked, at most 120 of the 2,304, so only they are read.
        """
        if self.predictor is None:
            return _NONE
        if self.predictor.uses_history:
            ids, past = self.scene.history(state.t)
        else:  # a table of forecasts by step: building the histories would be wasted
            ids = past = None
        occupied = check_occupancy(self.predictor, state.t,
                                   self.predictor.occupancy(past, ped_id=ids, step=state.t))
        robot = state.robot[0] * grid.N_COLS + state.robot[1]
        cells, read = self._reach_cells[robot], self._reach_read[robot]
        # Each cell reads the forecast k = (its king moves from the robot) steps ahead.
        return cells[occupied.reshape(-1)[read] & self._walkable_flat[cells]]

    def act(self, state) -> int:
        if tuple(state.robot) != self._at:
            self.planner.move_start(state.robot)
            self._at = tuple(state.robot)
        now = self._blocked_now(state).tolist()
        before = self._blocked_flat
        self._blocked_flat = now
        if self.record:
            self.blocked_history.append(self.blocked)
        expanded, started = self.planner.expansions, time.perf_counter()
        if now != before:
            # Freed cells first, then the newly blocked, each in cell order
            # (the order D* Lite was fed in when whole grids were compared).
            kept = set(now).intersection(before)
            self.planner.set_blocked_flat([v for v in before if v not in kept], False)
            self.planner.set_blocked_flat([v for v in now if v not in kept], True)
        self.planner.compute()
        self.plan_seconds_per_step.append(time.perf_counter() - started)
        self.expansions_per_step.append(self.planner.expansions - expanded)
        nxt = self.planner.next_cell()
        if nxt is None or nxt == tuple(state.robot):
            return 0
        return action_towards(state.robot, nxt)


_NONE = np.empty(0, dtype=np.int64)


@functools.lru_cache(maxsize=5)
def _reach_table(horizon: int) -> tuple[np.ndarray, np.ndarray]:
    """For every robot cell (a row per flat cell number): the cells ``1 .. horizon``
    king moves away, and where each reads its layer in a flattened ``(5, 36, 64)``
    forecast.

    Built for the whole grid in one vectorised pass (per robot cell, it cost a
    first evaluation 0.03 s).  Rows have one column per offset, in row-major
    order, so a row's cells are sorted; offsets that leave the grid hold
    :data:`_OFF_GRID` (and read position 0), which the policy's walkable table
    marks as not walkable.
    """
    span = np.arange(-horizon, horizon + 1)
    dr, dc = (d.reshape(-1) for d in np.meshgrid(span, span, indexing="ij"))
    ring = np.maximum(np.abs(dr), np.abs(dc))
    dr, dc, ring = dr[ring > 0], dc[ring > 0], ring[ring > 0]
    r, c = np.divmod(np.arange(_CELLS), grid.N_COLS)
    rr, cc = r[:, None] + dr, c[:, None] + dc
    inside = (rr >= 0) & (rr < grid.N_ROWS) & (cc >= 0) & (cc < grid.N_COLS)
    cells = np.where(inside, rr * grid.N_COLS + cc, _OFF_GRID)
    read = np.where(inside, (ring - 1) * _CELLS + cells, 0)
    for table in (cells, read):
        table.setflags(write=False)
    return cells, read


def replanning_trace(policy: DStarLitePolicy, scene, episodes, walkable=None):
    """D* Lite's work per step against A* replanning from scratch on the same obstacles.

    Runs ``policy`` over ``episodes``; after every step it also solves the
    same blocked grid from scratch with :func:`crowdnav.planning.astar`.

    Returns
    -------
    pandas.DataFrame
        One row per step: ``episode, step, dstar_expansions, dstar_seconds,
        astar_expansions, astar_seconds, same_cost``.
    """
    rows = []
    for i, episode in enumerate(episodes):
        sim = Simulator(scene, episode, walkable)
        policy.reset(scene, episode, sim.walkable)
        while not sim.done:
            state = sim.state()
            action = policy.act(state)
            start = time.perf_counter()
            cost, _, expansions = astar(sim.walkable & ~policy.blocked, state.robot,
                                        episode.goal)
            astar_seconds = time.perf_counter() - start
            rows.append({"episode": i, "step": sim.steps,
                         "dstar_expansions": policy.expansions_per_step[-1],
                         "dstar_seconds": policy.plan_seconds_per_step[-1],
                         "astar_expansions": expansions, "astar_seconds": astar_seconds,
                         "same_cost": cost == policy.planner.cost()})
            sim.step(action)
    return pd.DataFrame(rows)
