"""D* Lite with pedestrian prediction (paper, section IV-A-4; docs/design.md, "Policies")."""

from __future__ import annotations

import time

import numpy as np

from crowdnav import grid
from crowdnav.planning import DStarLite
from crowdnav.policies.base import Policy, action_towards
from crowdnav.predictors.base import check_occupancy

__all__ = ["DStarLitePolicy", "replanning_trace"]

_CELLS = grid.N_ROWS * grid.N_COLS
# Chebyshev distance from the centre of a grid twice the size: the rings
# around any robot cell are one slice of it, with no arithmetic per step.
_RING = np.maximum(*np.abs(np.indices((2 * grid.N_ROWS - 1, 2 * grid.N_COLS - 1))
                            - np.array([grid.N_ROWS - 1, grid.N_COLS - 1])[:, None, None]))
# Per cell of the big grid: where to read its occupancy in a flattened
# (5, 36, 64) forecast (the layer of its ring), before adding the cell number.
_LAYER = (np.clip(_RING, 1, 5) - 1) * _CELLS
_FLAT = np.arange(_CELLS).reshape(grid.SHAPE)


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
    predictor : crowdnav.predictors.Predictor or None
        Fitted.  None plans on the empty grid (ignores pedestrians).
    horizon : int, default 5
        1..5.
    """

    def __init__(self, predictor=None, horizon: int = 5, record: bool = False):
        if not 1 <= int(horizon) <= 5:
            raise ValueError(
                f"horizon must be 1..5 (the predictors look 5 steps ahead), got {horizon}"
            )
        self.predictor = predictor
        self.horizon = int(horizon)
        self.record = bool(record)
        self.name = f"D* Lite + {getattr(predictor, 'name', 'no prediction')}"

    def reset(self, scene, episode, walkable, rng=None) -> None:
        super().reset(scene, episode, walkable, rng)
        if hasattr(self.predictor, "reset"):  # a stochastic predictor draws from this episode
            self.predictor.reset(self.rng)
        self.planner = DStarLite(self.walkable, episode.start, episode.goal)
        self._blocked = np.zeros(grid.SHAPE, dtype=bool)
        self._at = tuple(int(v) for v in episode.start)
        self.expansions_per_step: list[int] = []
        self.plan_seconds_per_step: list[float] = []
        self.blocked_history: list[np.ndarray] = []  # filled when record=True

    @property
    def blocked(self) -> np.ndarray:
        """The obstacles D* Lite is planning around now, ``(36, 64)``."""
        return self._blocked

    def blocked_cells(self, state) -> np.ndarray:
        """The cells this policy treats as obstacles at ``state``, ``(36, 64)``."""
        if self.predictor is None:
            return np.zeros(grid.SHAPE, dtype=bool)
        if getattr(self.predictor, "uses_history", True):
            ids, past = self.scene.history(state.t)
        else:  # a table of forecasts by step: building the histories would be wasted
            ids = past = None
        occupied = check_occupancy(self.predictor, state.t,
                                   self.predictor.occupancy(past, ped_id=ids, step=state.t))
        r, c = state.robot
        window = (slice(grid.N_ROWS - 1 - r, 2 * grid.N_ROWS - 1 - r),
                  slice(grid.N_COLS - 1 - c, 2 * grid.N_COLS - 1 - c))
        ring = _RING[window]
        # Each cell reads the forecast k = ring steps ahead; 1 <= k <= horizon.
        blocked = occupied.reshape(-1)[_LAYER[window] + _FLAT]
        blocked &= (ring >= 1) & (ring <= self.horizon)
        return blocked & self.walkable

    def act(self, state) -> int:
        if tuple(state.robot) != self._at:
            self.planner.move_start(state.robot)
            self._at = tuple(state.robot)
        blocked = self.blocked_cells(state)
        changed = blocked != self._blocked
        self._blocked = blocked
        if self.record:
            self.blocked_history.append(blocked)
        before, started = self.planner.expansions, time.perf_counter()
        if changed.any():
            # Freed cells first, then the newly blocked (the order D* Lite was fed in).
            flat = np.flatnonzero(changed)
            now = blocked.reshape(-1)[flat]
            self.planner.set_blocked_flat(flat[~now].tolist(), False)
            self.planner.set_blocked_flat(flat[now].tolist(), True)
        self.planner.compute()
        self.plan_seconds_per_step.append(time.perf_counter() - started)
        self.expansions_per_step.append(self.planner.expansions - before)
        nxt = self.planner.next_cell()
        if nxt is None or nxt == tuple(state.robot):
            return 0
        return action_towards(state.robot, nxt)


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
    import pandas as pd

    from crowdnav.planning import astar
    from crowdnav.sim import Simulator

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
