"""Forecasts computed once per step, shared by every episode that passes that step.

The recorded pedestrians never react to the robot, so what a predictor
forecasts at step ``t`` depends on ``t`` alone, not on where the robot is.
A thousand episodes in the same window ask about the same few hundred steps
many times over; :func:`precompute` asks each step once and
:class:`Precomputed` answers from that table.  The answers are the
predictor's own, bit for bit (a test checks it), so an evaluation gives the
same records with or without it, only faster, and a worker process receives
a few megabytes of packed bits instead of a trained model.
"""

from __future__ import annotations

import contextlib
import sys

import numpy as np

from crowdnav import grid
from crowdnav.features import N_FUTURE
from crowdnav.predictors.base import Predictor, check_forecast, check_occupancy

__all__ = ["Precomputed", "precompute", "steps_for"]

_CELLS = N_FUTURE * grid.N_ROWS * grid.N_COLS


def steps_for(episodes, scene, step_cap: int) -> range:
    """Every step at which an episode of ``episodes`` can ask for a forecast."""
    if len(episodes) == 0:
        return range(0)
    first = int(np.min(episodes.start_step))
    last = min(int(np.max(episodes.start_step)) + step_cap, scene.n_steps - 1)
    return range(first, last + 1)


class Precomputed(Predictor):
    """A predictor's occupancy forecasts for a range of steps, looked up by step.

    Built by :func:`precompute`.  Only :meth:`occupancy` is available: the
    point forecasts are not kept.

    Parameters
    ----------
    packed : ndarray of uint8, shape (n_steps, 5 * 36 * 64 / 8)
        ``np.packbits`` of each step's ``(5, 36, 64)`` forecast.
    first_step : int
        The step of ``packed[0]``.
    name : str
        Shown in tables: the wrapped predictor's name.
    """

    uses_history = False
    """The policies need not build the pedestrians' histories to ask it."""

    def __init__(self, packed, first_step: int, name: str):
        self.packed = np.asarray(packed, dtype=np.uint8)
        self.first_step = int(first_step)
        self.name = name

    @property
    def steps(self) -> range:
        return range(self.first_step, self.first_step + len(self.packed))

    def predict(self, past, ped_id=None, step=None):
        raise NotImplementedError(
            "a Precomputed predictor keeps occupancy forecasts only; call the wrapped "
            "predictor for positions"
        )

    def occupancy(self, past=None, ped_id=None, step=None) -> np.ndarray:
        if step is None or int(step) not in self.steps:
            raise KeyError(
                f"step {step} was not precomputed for {self.name} (steps {self.steps.start}.."
                f"{self.steps.stop - 1}); precompute the steps of these episodes"
            )
        bits = np.unpackbits(self.packed[int(step) - self.first_step], count=_CELLS)
        return bits.view(bool).reshape(N_FUTURE, *grid.SHAPE)  # 0/1 bytes: no copy needed

    def __repr__(self) -> str:
        return f"Precomputed({self.name}, steps {self.steps.start}..{self.steps.stop - 1})"


def precompute(predictor, scene, steps, progress: bool = False) -> Precomputed:
    """Ask ``predictor`` for its forecast at every step of ``steps``, once.

    Parameters
    ----------
    predictor : crowdnav.predictors.Predictor
        Fitted; called as the policies call it,
        ``occupancy(past, ped_id=ids, step=t)`` with ``scene.history(t)``.
    scene : crowdnav.sim.Scene
    steps : range
        Consecutive steps, e.g. :func:`steps_for` of an episode set.
    progress : bool
        A progress bar over the steps.

    Returns
    -------
    Precomputed

    Raises
    ------
    ValueError
        For a predictor that draws anew in every episode (it overrides
        ``reset``, as :class:`~crowdnav.predictors.NoisyOracle` does): one
        table would freeze a single draw for all of them.
    """
    if type(predictor).reset is not Predictor.reset:
        raise ValueError(f"{getattr(predictor, 'name', predictor)} draws anew in every episode "
                         "(it overrides reset); its forecasts cannot be precomputed")
    if not isinstance(steps, range) or steps.step != 1:
        raise TypeError("steps must be a range of consecutive steps")
    packed = np.zeros((len(steps), (_CELLS + 7) // 8), dtype=np.uint8)
    batched = (getattr(predictor, "rowwise", False)
               and type(predictor).occupancy is Predictor.occupancy)
    size = _BLOCK if batched else 1
    blocks = [steps[i:i + size] for i in range(0, len(steps), size)]
    if progress:
        from tqdm.auto import tqdm

        blocks = tqdm(blocks, desc=f"forecasts of {getattr(predictor, 'name', 'predictor')}")
    i = 0
    with _one_torch_thread():
        for block in blocks:
            for occupied in (_batched(predictor, scene, block) if batched else
                             [predictor.occupancy(past, ped_id=ids, step=t)
                              for t in block for ids, past in [scene.history(t)]]):
                packed[i] = np.packbits(check_occupancy(predictor, steps[i], occupied).ravel())
                i += 1
    return Precomputed(packed, steps.start, getattr(predictor, "name", type(predictor).__name__))


@contextlib.contextmanager
def _one_torch_thread():
    """Run a torch predictor (Behavior-CNN) on one thread while precomputing.

    Each step is one small forward pass; splitting it over threads costs more
    in synchronisation than it saves, and on a busy machine a descheduled
    thread stalls every layer: one thread took 2.2 s where two took 20.4 s
    over the same 50 steps of a 64-filter network, with identical forecasts
    (a forward pass splits no sum over threads; tests check the equality).
    The caller's setting is restored afterwards.  Torch is not imported here.
    """
    torch = sys.modules.get("torch")
    if torch is None:
        yield
        return
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)


_BLOCK = 64
"""Steps per call of a row-wise predictor in :func:`precompute`."""


def _batched(predictor, scene, block):
    """The default occupancy of each step of ``block``, from one ``predict`` call.

    For a predictor whose forecast of a pedestrian depends on that
    pedestrian's history alone (``rowwise = True``, e.g. the random forest),
    predicting many steps' pedestrians at once gives each the very numbers of
    predicting its step alone, and pays the model's fixed cost per call once
    per block instead of once per step.
    """
    from crowdnav.features import _check_past
    from crowdnav.predictors.base import occupancy_from_paths

    histories = [scene.history(t) for t in block]
    counts = [len(past) for _, past in histories]
    ids = np.concatenate([h[0] for h in histories])
    past = _check_past(np.concatenate([h[1] for h in histories]).reshape(-1, 5, 2))
    when = np.repeat(np.asarray(block), counts)
    future = check_forecast(predictor, when, predictor.predict(past, ped_id=ids, step=when),
                            len(past))
    bounds = np.cumsum([0, *counts])
    return [occupancy_from_paths(past[lo:hi, -1], future[lo:hi])
            for lo, hi in zip(bounds[:-1], bounds[1:])]
