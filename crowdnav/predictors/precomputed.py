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
import copy
import sys

import numpy as np

from crowdnav import grid, provenance
from crowdnav.features import N_FUTURE
from crowdnav.predictors.base import PACKED_BYTES, Forecaster, Predictor, ask, check_occupancy
from crowdnav.predictors.noisy_oracle import NoisyOracle

__all__ = ["Precomputed", "episode_steps", "precompute", "steps_for", "tabled"]

_CELLS = N_FUTURE * grid.N_ROWS * grid.N_COLS


def steps_for(episodes, scene, step_cap: int) -> range:
    """Every step at which an episode of ``episodes`` can ask for a forecast."""
    if len(episodes) == 0:
        return range(0)
    first = int(np.min(episodes.start_step))
    last = min(int(np.max(episodes.start_step)) + step_cap, scene.n_steps - 1)
    return range(first, last + 1)


def episode_steps(episodes, scene, step_cap: int) -> np.ndarray:
    """The steps at which some episode of ``episodes`` can ask for a forecast.

    The union of each episode's ``start_step .. start_step + step_cap``
    (within the recording), sorted: a subset of :func:`steps_for`, and far
    fewer steps than that for a few episodes spread over the recording.
    """
    if len(episodes) == 0:
        return np.empty(0, dtype=np.int64)
    start = np.asarray(episodes.start_step, dtype=np.int64)
    stop = np.minimum(start + int(step_cap), scene.n_steps - 1) + 1
    cover = np.zeros(scene.n_steps + 1, dtype=np.int64)
    np.add.at(cover, start, 1)
    np.add.at(cover, stop, -1)
    return np.flatnonzero(np.cumsum(cover)[:-1] > 0)


class Precomputed(Forecaster):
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
    known : ndarray of bool, shape (n_steps,), optional
        Which rows hold a forecast, when not all do (the steps of some
        episodes, not a whole range); asking another step is an error.
    """

    uses_history = False
    """The policies need not build the pedestrians' histories to ask it."""
    source: str | None = None
    """The predictor it was made of (:func:`crowdnav.provenance.describe`), set by
    :func:`precompute`: what saved records made with the table state."""

    def __init__(self, packed, first_step: int, name: str, known=None):
        self.packed = np.asarray(packed, dtype=np.uint8)
        self.first_step = int(first_step)
        self.name = name
        self.known = None if known is None else np.asarray(known, dtype=bool)
        if self.known is not None and self.known.shape != (len(self.packed),):
            raise ValueError(f"known must have one flag per packed step ({len(self.packed)}), "
                             f"got shape {self.known.shape}")

    @property
    def steps(self) -> range:
        """The range of steps the table spans (see ``known`` for gaps)."""
        return range(self.first_step, self.first_step + len(self.packed))

    def occupancy(self, past=None, ped_id=None, step=None) -> np.ndarray:
        i = -1 if step is None else int(step) - self.first_step
        if not (0 <= i < len(self.packed) and (self.known is None or self.known[i])):
            raise KeyError(
                f"step {step} was not precomputed for {self.name} (steps {self.steps.start}.."
                f"{self.steps.stop - 1}); precompute the steps of these episodes"
            )
        bits = np.unpackbits(self.packed[i], count=_CELLS)
        return bits.view(bool).reshape(N_FUTURE, *grid.SHAPE)  # 0/1 bytes: no copy needed

    def __repr__(self) -> str:
        return f"Precomputed({self.name}, steps {self.steps.start}..{self.steps.stop - 1})"


def _as_steps(steps) -> np.ndarray:
    if isinstance(steps, range):
        if steps.step != 1:
            raise TypeError("steps must be a range of consecutive steps or an array of steps")
        return np.arange(steps.start, steps.stop, dtype=np.int64)
    array = np.asarray(steps)
    if array.ndim != 1 or (len(array) and not np.issubdtype(array.dtype, np.integer)):
        raise TypeError("steps must be a range of consecutive steps or a 1-D array of "
                        f"whole steps, got {type(steps).__name__} of shape {array.shape}")
    return np.unique(array.astype(np.int64))


def precompute(predictor, scene, steps, progress: bool = False) -> Precomputed:
    """Ask ``predictor`` for its forecast at every step of ``steps``, once.

    A predictor with a vectorised :meth:`~crowdnav.predictors.Predictor.occupancy_table`
    (:class:`~crowdnav.predictors.Perfect`, :class:`~crowdnav.predictors.Baseline`,
    the row-wise :class:`~crowdnav.predictors.ConstantVelocity` and
    :class:`~crowdnav.predictors.RandomForest`, and
    :class:`~crowdnav.predictors.BehaviorCNN`, asked about 512 steps per
    call) builds the whole table in few passes; any other is asked step by
    step, as the policies call it, ``occupancy(past, ped_id=ids, step=t)``
    with ``scene.history(t)``.
    Either way the forecasts are the predictor's own, bit for bit.

    Parameters
    ----------
    predictor : crowdnav.predictors.Predictor
        Fitted.
    scene : crowdnav.sim.Scene
    steps : range or array_like of int
        Consecutive steps (e.g. :func:`steps_for` of an episode set), or any
        steps (:func:`episode_steps`).
    progress : bool
        A progress bar over the steps asked one by one.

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
    wanted = _as_steps(steps)
    first = int(wanted[0]) if len(wanted) else (steps.start if isinstance(steps, range) else 0)
    span = int(wanted[-1]) - first + 1 if len(wanted) else 0
    packed = np.zeros((span, PACKED_BYTES), dtype=np.uint8)
    with _one_torch_thread():
        table = (predictor.occupancy_table(scene, wanted)
                 if hasattr(predictor, "occupancy_table") else None)
        if table is None:
            asked = wanted
            if progress:
                from tqdm.auto import tqdm

                asked = tqdm(asked, desc=f"forecasts of {getattr(predictor, 'name', 'predictor')}")
            table = np.zeros((len(wanted), PACKED_BYTES), dtype=np.uint8)
            for i, t in enumerate(asked):
                ids, past = scene.history(int(t))
                occupied = ask(predictor, "occupancy", past, ids, int(t))
                table[i] = np.packbits(check_occupancy(predictor, int(t), occupied).ravel())
    packed[wanted - first] = table
    known = None
    if len(wanted) != span:
        known = np.zeros(span, dtype=bool)
        known[wanted - first] = True
    out = Precomputed(packed, first, getattr(predictor, "name", type(predictor).__name__), known)
    # Records made with the table are those of the predictor: say which (crowdnav.provenance).
    out.source = provenance.describe(predictor)
    out.model_sha256 = provenance.model_sha256(predictor)
    return out


def tabled(predictor, scene, steps):
    """``predictor`` answering from tables of ``steps``, where it can.

    What :func:`crowdnav.evaluate.evaluate` asks in place of a policy's
    predictor: a :class:`Precomputed` table of a deterministic predictor
    (its forecast for a step depends on that step alone); a
    :class:`~crowdnav.predictors.NoisyOracle` drawing, episode by episode,
    from a table of its oracle; the predictor itself when it is already a
    table, draws anew in every episode, or says it is not ``precomputable``.
    """
    if predictor is None or isinstance(predictor, Precomputed):
        return predictor
    if isinstance(predictor, NoisyOracle):
        oracle = tabled(predictor.oracle, scene, steps)
        if oracle is predictor.oracle:
            return predictor
        out = copy.copy(predictor)  # same p, name and draws; only the oracle is a table
        out.oracle = oracle
        return out
    if not (isinstance(predictor, Predictor) and predictor.precomputable
            and type(predictor).reset is Predictor.reset):
        return predictor
    return precompute(predictor, scene, steps)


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
