"""A validation set at test-like density, for the RL trainer's stopping rule.

The time split's training and validation windows are quieter than its test
window: at the time split used here the validation window holds some 113
pedestrians a step on average (at most 174) and the test window some 179 (at
most 332).  A policy chosen and stopped on the quiet window is chosen for a
crowd it will not meet.  The densest steps of the validation window do not
help (they stay below the test window's mean at its busiest tenth), so the
crowd is *doubled instead*: the replay is non-reactive -- pedestrians follow
their recorded paths whatever the robot does -- so a second, time-shifted
copy of the validation window's own crowd can be laid over it, and the
result is as valid a crowd to replay as the recording.

:func:`overlaid_trajectories` lays the copy: the validation window's rows,
shifted by half the window (cyclically, so every step of the window gets a
copy from the other half; a trajectory cut by the seam becomes two), a random
fraction of the copy's trajectories kept so that the mean number present
equals the test window's mean.  No pedestrian of the training or test window
enters, and the episodes (:func:`dense_validation`) start early enough in the
window to end inside it, so they meet no one from the test window.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crowdnav.data.trajectories import Trajectories
from crowdnav.sim import EpisodeSet, Scene
from crowdnav.splits import time_split

__all__ = ["DenseValidation", "dense_validation", "overlaid_trajectories", "present_per_step"]


def present_per_step(trajectories, window=None) -> np.ndarray:
    """How many pedestrians are present at each step (of ``window``, ``(first, stop)``)."""
    counts = np.bincount(trajectories.step, minlength=trajectories.n_steps)
    return counts if window is None else counts[window[0]:window[1]]


def overlaid_trajectories(trajectories, window, keep: float = 1.0, seed: int = 0,
                          shift: int | None = None) -> Trajectories:
    """``trajectories`` with a time-shifted copy of ``window``'s crowd laid over that window.

    Parameters
    ----------
    trajectories : crowdnav.data.Trajectories
        Gap-filled (one row per step of each trajectory).
    window : (int, int)
        ``(first, stop)`` steps; the copy is taken from it and laid over it.
    keep : float
        The fraction of the copy's trajectories kept (drawn with ``seed``).
    shift : int, optional
        Steps the copy is ahead of the original (default half the window):
        at step ``t`` the copy shows the crowd of step
        ``first + (t - first + shift) mod (stop - first)``.

    Returns
    -------
    crowdnav.data.Trajectories
        The original trajectories, then the copy's, with new ids above the
        original ones (so ids stay increasing); the digest names the overlay.
    """
    first, stop = (int(v) for v in window)
    length = stop - first
    if not 0 <= first < stop <= trajectories.n_steps:
        raise ValueError(f"window {window} must lie inside 0..{trajectories.n_steps}")
    if not 0 <= keep <= 1:
        raise ValueError(f"keep must be in [0, 1], got {keep!r}")
    shift = length // 2 if shift is None else int(shift) % length
    rows = np.flatnonzero((trajectories.step >= first) & (trajectories.step < stop))
    owner = trajectories.row_trajectory[rows]
    kept = np.random.default_rng(seed).random(len(trajectories)) < keep
    rows, owner = rows[kept[owner]], owner[kept[owner]]
    moved = first + (trajectories.step[rows] - first - shift) % length
    # A trajectory that crosses the seam is two pieces: before and after the wrap.
    wrapped = (trajectories.step[rows] - first) < shift
    piece = 2 * owner + wrapped
    order = np.lexsort((moved, piece))
    rows, moved, piece = rows[order], moved[order], piece[order]
    pieces, counts = np.unique(piece, return_counts=True)
    top = int(trajectories.ped_id.max()) + 1 if len(trajectories) else 0
    return Trajectories(
        ped_id=np.concatenate([trajectories.ped_id, top + pieces]),
        offsets=np.concatenate([trajectories.offsets,
                                trajectories.offsets[-1] + np.cumsum(counts)]),
        step=np.concatenate([trajectories.step, moved]),
        xy=np.concatenate([trajectories.xy, trajectories.xy[rows]]),
        interpolated=np.concatenate([trajectories.interpolated,
                                     trajectories.interpolated[rows]]),
        n_steps=trajectories.n_steps,
        digest=f"{trajectories.digest}+overlay({first},{stop},shift={shift},"
               f"keep={keep:.6g},seed={seed})")


@dataclass(frozen=True)
class DenseValidation:
    """The dense validation set's settings (also part of a trainer's cache key).

    Attributes
    ----------
    n : int
        Episodes (at least 1000: the stopping rule's power, ``docs/training.md``).
    seed : int
        The episodes' generator seed.
    overlay_seed : int
        Which of the copy's trajectories are kept.
    step_cap : int
        The episodes' step cap, the RL trainer's
        (:attr:`crowdnav.policies.grid_cadrl.PPOSettings.step_cap`): they
        start at least this many steps before the window's end, so even a
        timeout stays inside it.
    """

    n: int = 1000
    seed: int = 2
    overlay_seed: int = 0
    step_cap: int = 100

    def __post_init__(self):
        if self.n < 1:
            raise ValueError(f"n must be positive, got {self.n!r}")


def dense_validation(scene, settings: DenseValidation = DenseValidation(),
                     data_home=None) -> tuple[Scene, EpisodeSet, dict]:
    """The dense validation scene and its fixed episodes (module docstring).

    Returns
    -------
    scene : crowdnav.sim.Scene
        The recording with the overlaid copy, on ``scene``'s walkable mask.
    episodes : crowdnav.sim.EpisodeSet
        ``settings.n`` episodes starting in the validation window, no later
        than ``settings.step_cap`` steps before its end.
    density : dict
        Mean and 90th percentile of pedestrians present per step: the
        validation window before and after the overlay, the test window, and
        the kept fraction.
    """
    split = time_split(data_home)
    val, test = split.window("val"), split.window("test")
    trajectories = scene.trajectories
    before = present_per_step(trajectories, val)
    target = present_per_step(trajectories, test)
    # The copy holds as many pedestrians as the original on average: keeping a
    # fraction (target - mean) / mean of it brings the mean to the test window's.
    keep = float(np.clip((target.mean() - before.mean()) / before.mean(), 0.0, 1.0))
    dense = overlaid_trajectories(trajectories, val, keep=keep, seed=settings.overlay_seed)
    after = present_per_step(dense, val)
    dense_scene = Scene(dense, scene.walkable)
    last = val[1] - settings.step_cap
    if last <= val[0]:
        raise ValueError(f"the validation window {val} is shorter than the step cap "
                         f"{settings.step_cap}")
    episodes = EpisodeSet.generate(dense_scene, settings.n, seed=settings.seed,
                                   window=(val[0], last))
    density = {"kept fraction": keep,
               **{f"{name} mean": float(c.mean()) for name, c in
                  (("validation", before), ("dense validation", after), ("test", target))},
               **{f"{name} p90": float(np.percentile(c, 90)) for name, c in
                  (("validation", before), ("dense validation", after), ("test", target))}}
    return dense_scene, episodes, density
