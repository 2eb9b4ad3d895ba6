"""The two splits of the data (docs/design.md, "Splits").

* :class:`RandomSplit`: the paper's protocol for prediction errors
  (section V-A): trajectories shuffled with a seed and cut 80/10/10 into
  train, validation and test.
* :class:`TimeSplit`: for navigation.  The recording is cut in time; the
  last 20% of the steps is the held-out test window where every evaluation
  episode starts, and predictors and RL are trained on trajectories that end
  before the validation window begins, so nothing they learned from
  overlaps the test window.

Both are small frozen objects holding pedestrian ids (stable whatever
``min_length`` filter was used), saved to and loaded from JSON so that every
notebook reuses the very same split.
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from crowdnav.data import load_grand_central

__all__ = ["PARTS", "RandomSplit", "TimeSplit", "dense_span", "load_split", "time_split"]

PARTS = ("train", "val", "test")


def _check_fractions(fractions) -> tuple[float, float, float]:
    fractions = tuple(float(f) for f in fractions)
    if len(fractions) != 3 or min(fractions) < 0 or not np.isclose(sum(fractions), 1.0):
        raise ValueError(
            f"fractions must be three non-negative numbers (train, val, test) summing to 1, "
            f"got {fractions}"
        )
    return fractions


def dense_span(annotated, min_share: float = 0.5) -> int:
    """The number of steps from the start during which the crowd is annotated.

    Grand Central's annotations thin out abruptly after step ~5,040 (67
    minutes, the "4000 secs" of the paper's section III): from then on only a
    handful of people are annotated, and 260 steps have nobody at all.  The
    span ends after the last step on which at least ``min_share`` times the
    median number of annotated pedestrians are present.

    Parameters
    ----------
    annotated : crowdnav.data.Trajectories
        Loaded with ``fill_gaps="none"`` (interpolation would count people
        standing in long annotation gaps).
    min_share : float, default 0.5
    """
    counts = annotated.count_per_step()
    dense = np.flatnonzero(counts >= min_share * np.median(counts))
    return int(dense[-1]) + 1


def _check_part(part: str) -> None:
    if part not in PARTS:
        raise ValueError(f"part must be one of {PARTS}, got {part!r}")


@dataclass(frozen=True)
class RandomSplit:
    """Trajectories split at random into train / val / test (paper, section V-A).

    Build it with :meth:`from_trajectories`; ``train``, ``val`` and ``test``
    hold sorted pedestrian ids.
    """

    seed: int
    fractions: tuple[float, float, float]
    train: tuple[int, ...] = field(repr=False)
    val: tuple[int, ...] = field(repr=False)
    test: tuple[int, ...] = field(repr=False)

    kind = "random"

    @classmethod
    def from_trajectories(cls, trajectories, seed: int = 0, fractions=(0.8, 0.1, 0.1)):
        """Shuffle the pedestrians with ``numpy.random.default_rng(seed)`` and cut.

        Parameters
        ----------
        trajectories : crowdnav.data.Trajectories
        seed : int
        fractions : (float, float, float), default (0.8, 0.1, 0.1)
        """
        fractions = _check_fractions(fractions)
        ids = np.sort(np.asarray(trajectories.ped_id))
        shuffled = np.random.default_rng(seed).permutation(ids)
        n_train = int(round(fractions[0] * len(ids)))
        n_val = int(round(fractions[1] * len(ids)))
        parts = np.split(shuffled, [n_train, n_train + n_val])
        return cls(int(seed), fractions, *(tuple(sorted(map(int, p))) for p in parts))

    def ids(self, part: str) -> np.ndarray:
        _check_part(part)
        return np.array(getattr(self, part), dtype=np.int64)

    def select(self, trajectories, part: str):
        """The trajectories of one part."""
        return trajectories.select(self.ids(part))

    def sizes(self) -> dict[str, int]:
        return {p: len(getattr(self, p)) for p in PARTS}

    def save(self, path: os.PathLike | str) -> Path:
        return _save(self, path)


@dataclass(frozen=True)
class TimeSplit:
    """The recording cut in time: train, validation and test windows.

    Steps ``[0, val_start)`` are the training window, ``[val_start,
    test_start)`` validation and ``[test_start, n_steps)`` the held-out test
    window; ``n_steps`` is the span the windows cover (for Grand Central the
    densely annotated span, see :meth:`from_recording`).  A trajectory
    belongs to a part when it lies wholly inside its window; those that
    straddle a boundary belong to none (they are still replayed as
    pedestrians in the simulator, they are just never learned from).
    """

    n_steps: int
    val_start: int
    test_start: int

    kind = "time"

    @classmethod
    def from_fractions(cls, n_steps: int, fractions=(0.7, 0.1, 0.2)):
        """Windows of the given fractions of the recording, in time order.

        The default keeps the last 20% as the test window (docs/design.md) and
        the 10% before it for validation.
        """
        fractions = _check_fractions(fractions)
        val_start = int(round(fractions[0] * n_steps))
        test_start = int(round((fractions[0] + fractions[1]) * n_steps))
        return cls(int(n_steps), val_start, test_start)

    @classmethod
    def from_recording(cls, annotated, fractions=(0.7, 0.1, 0.2), min_share: float = 0.5):
        """Windows over the densely annotated span of the recording
        (:func:`dense_span`), so that the test window holds a crowd rather
        than the near-empty tail of the annotations."""
        return cls.from_fractions(dense_span(annotated, min_share), fractions)

    def __post_init__(self):
        if not 0 <= self.val_start <= self.test_start <= self.n_steps:
            raise ValueError(
                f"need 0 <= val_start <= test_start <= n_steps, got {self.val_start}, "
                f"{self.test_start}, {self.n_steps}"
            )

    def window(self, part: str) -> tuple[int, int]:
        """``(first, stop)`` steps of a part's window, ``stop`` excluded."""
        _check_part(part)
        bounds = {"train": (0, self.val_start), "val": (self.val_start, self.test_start),
                  "test": (self.test_start, self.n_steps)}
        return bounds[part]

    def mask(self, trajectories, part: str) -> np.ndarray:
        """Which trajectories lie wholly inside the part's window."""
        first, stop = self.window(part)
        return (trajectories.first_step >= first) & (trajectories.last_step < stop)

    def ids(self, trajectories, part: str) -> np.ndarray:
        return np.asarray(trajectories.ped_id)[self.mask(trajectories, part)]

    def select(self, trajectories, part: str):
        return trajectories.subset(self.mask(trajectories, part))

    def sizes(self, trajectories) -> dict[str, int]:
        return {p: int(self.mask(trajectories, p).sum()) for p in PARTS}

    def save(self, path: os.PathLike | str) -> Path:
        return _save(self, path)


def _save(split, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"kind": split.kind, **asdict(split)}) + "\n")
    return path


def load_split(path: os.PathLike | str) -> RandomSplit | TimeSplit:
    """Read a split written by ``save``."""
    fields = json.loads(Path(path).read_text())
    kind = fields.pop("kind", None)
    if kind == "random":
        return RandomSplit(
            seed=fields["seed"],
            fractions=tuple(fields["fractions"]),
            **{p: tuple(fields[p]) for p in PARTS},
        )
    if kind == "time":
        return TimeSplit(**fields)
    raise ValueError(f"{path}: not a saved split (kind {kind!r})")


def time_split(data_home=None) -> TimeSplit:
    """The time split of the Grand Central recording (its annotated positions)."""
    annotated = load_grand_central(data_home, min_length=1, fill_gaps="none")
    return TimeSplit.from_recording(annotated)
