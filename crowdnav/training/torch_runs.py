"""What the trainings of the torch predictors (Behavior-CNN, SocialGRU) share:
the caps' check, the checkpoint in the model cache, the per-epoch log beside it,
and the one-step install of the weights, log and MANIFEST entry.

The training loop itself is :func:`crowdnav.predictors.torch_fit.fit_epochs`.
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
import time
from pathlib import Path

import pandas as pd

from crowdnav import cache, data
from crowdnav.training import manifest

__all__ = ["CAPS", "check_caps", "checkpoint_path", "epoch_log", "install_trained"]

CAPS = ("max_epochs", "max_hours")
"""The settings that only cap a run: left out of its checkpoint's key, so that
a capped run resumed with a larger cap goes on where it stopped."""


def check_caps(patience: int, max_epochs: int, max_hours: float) -> None:
    """Refuse (``ValueError``, one line) a stopping rule that could never fire or
    caps that never stop: ``not x > 0`` also refuses nan, which every comparison
    lets through (``cpu >= nan`` is never true)."""
    if patience < 1 or max_epochs < 1 or not 0 < max_hours < math.inf:
        raise ValueError("patience, max_epochs and max_hours must be positive (max_hours "
                         f"finite), got {patience}, {max_epochs}, {max_hours}")


def checkpoint_path(config, digest: str) -> Path:
    """The checkpoint of the run ``config`` (a frozen dataclass with a ``name``) on
    annotations ``digest``, in the model cache: keyed by every setting but
    :data:`CAPS`."""
    fixed = {k: v for k, v in dataclasses.asdict(config).items() if k not in CAPS}
    key = manifest.text_digest(repr(fixed) + digest)[:16]
    return data.models_dir() / "checkpoints" / f"{config.name}-{key}.pt"


def epoch_log(log_path: Path):
    """A ``on_epoch`` callback that keeps the epochs' log rows in ``log_path``
    (a CSV rewritten atomically each epoch; a resumed run's epochs replace
    those it repeats, and a first epoch starts the file afresh)."""

    def log(row):
        frame = pd.read_csv(log_path) if log_path.exists() and row["epoch"] > 1 else None
        frame = pd.concat([frame, pd.DataFrame([row])]) if frame is not None else \
            pd.DataFrame([row])
        frame = frame.drop_duplicates("epoch", keep="last")
        cache.write_text(log_path, frame.to_csv(index=False))

    return log


def install_trained(model, config, out_dir: Path, *, val, digest: str, commit: str,
                    checkpoint: Path, started: float, command: str, check: dict, kind: str,
                    force: bool = False) -> dict:
    """Write the trained ``model``, its log and its MANIFEST entry into ``out_dir``
    as one step (:func:`~crowdnav.training.manifest.install`: a converged model
    there is replaced by one that is not only with ``force``); returns the entry.

    The entry records every commit the run was trained under (those of the
    checkpoint it resumed, :func:`crowdnav.cache.checkpoint_commits`), and
    ``commit``, the code that started this session's training.
    """
    meta = model.metadata
    with tempfile.TemporaryDirectory(prefix="crowdnav-train-") as scratch:
        weights = model.save(Path(scratch) / f"{config.name}.pt")
        log_file = cache.write_text(Path(scratch) / f"{config.name}.csv",
                                    model.history.to_csv(index=False))
        item = manifest.entry(
            weights, command=command, seed=config.seed, data_digest=digest,
            settings=dataclasses.asdict(config), wall_seconds=meta["fit_seconds"],
            processor_seconds=meta["processor_seconds"],
            stopped={"epoch": meta["epochs_run"], "best_epoch": meta["best_epoch"],
                     "reason": meta["stopped"], "converged": meta["converged"]},
            validation={"loss": meta["best_validation_loss"], "n_windows": len(val)},
            commit=commit, commits=cache.checkpoint_commits(checkpoint), check=check,
            log=log_file.name, kind=kind, protocol=config.protocol,
            n_windows=meta["n_windows"], resumed=meta["resumed"],
            session_seconds=round(time.perf_counter() - started, 1))
        manifest.install({config.name: item}, {p.name: p for p in (weights, log_file)},
                         out_dir, force=force)
    return item
