"""``crowdnav train behavior-cnn``: Behavior-CNN trained to its stopping rule.

Notebook 03's two protocols (the random 80/10/10 split of the trajectories
and the time split of the recording), every training window, early stopping
on every validation window.  The run is resumable: its state is saved in the
model cache after every epoch, and the same command continues from there.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from crowdnav import data, features, metrics, splits
from crowdnav.training import manifest
from crowdnav.training.torch_runs import check_caps, checkpoint_path, epoch_log, install_trained

__all__ = ["PROTOCOLS", "BehaviorCNNTraining", "check_numbers", "protocol_windows",
           "test_nmse", "train_behavior_cnn"]

PROTOCOLS = ("random split", "time split")


@dataclass(frozen=True)
class BehaviorCNNTraining:
    """Everything that decides a Behavior-CNN training run (also its cache key).

    Attributes
    ----------
    protocol : str
        ``"random split"`` or ``"time split"`` (notebook 03).
    filters, batch_size, lr, weight_decay, schedule, seed
        As :class:`~crowdnav.predictors.BehaviorCNN` (the paper's network);
        ``seed`` draws the initial weights and the order of the scenes.  The
        learning rate is the best of a sweep over 3e-4, 1e-3 and 3e-3 at ten
        epochs on the time split (``docs/training.md``); the weight decay is
        AdamW's usual 1e-2, not swept.
    split_seed : int
        The random split's seed (the time split has none): the same split
        for every ``seed``, so the seeds are compared on the same test windows.
    patience, min_delta
        The stopping rule: stop when the validation loss has not beaten the
        best so far by more than ``min_delta`` (relative) for ``patience``
        epochs in a row; keep the best epoch.  The models pinned before
        these settings had a patience of 3 at 1%, Adam at a constant 1e-3.
    max_epochs, max_hours
        The caps: a run stopped by either is reported as not converged.
        ``max_hours`` is processor time (one thread), over resumptions.
    """

    protocol: str = "time split"
    filters: int = 64
    batch_size: int = 16
    lr: float = 1e-3
    weight_decay: float = 1e-2
    schedule: str = "plateau"
    patience: int = 5
    min_delta: float = 0.005
    max_epochs: int = 60
    max_hours: float = 2.0
    seed: int = 0
    split_seed: int = 0

    def __post_init__(self):
        if self.protocol not in PROTOCOLS:
            raise ValueError(f"protocol must be one of {PROTOCOLS}, got {self.protocol!r}")
        check_caps(self.patience, self.max_epochs, self.max_hours)

    @property
    def name(self) -> str:
        """The model's name in ``models/``: one per protocol and seed (the
        pinned ``behavior_cnn_<protocol>`` models came from the earlier settings)."""
        return "behavior_cnn_" + self.protocol.replace(" ", "_") + f"_seed{self.seed}"

    def model_params(self) -> dict:
        return {"filters": self.filters, "epochs": self.max_epochs,
                "batch_size": self.batch_size, "lr": self.lr, "patience": self.patience,
                "min_delta": self.min_delta, "seed": self.seed,
                "weight_decay": self.weight_decay, "schedule": self.schedule}


def protocol_windows(protocol: str, data_home=None, seed: int = 0,
                     parts=("train", "val")) -> tuple:
    """The windows of ``parts`` of one of notebook 03's protocols, then the
    annotations' digest."""
    trajectories = data.load_grand_central(data_home)
    if protocol == "random split":
        split = splits.RandomSplit.from_trajectories(trajectories, seed=seed)
    else:
        annotated = data.load_grand_central(data_home, min_length=1, fill_gaps="none")
        split = splits.TimeSplit.from_recording(annotated)
    return (*(features.make_windows(split.select(trajectories, part)) for part in parts),
            trajectories.digest)


CHECK_SCENES = 8
"""Validation scenes (the first steps) whose loss the MANIFEST records as a check."""


def check_numbers(model, val) -> dict:
    """The masked loss of ``model`` on the first :data:`CHECK_SCENES` validation scenes."""
    from crowdnav.predictors.behavior_cnn import scene_windows  # torch: seconds to import

    scenes = scene_windows(val.step)[:CHECK_SCENES]
    steps = [int(val.step[s[0]]) for s in scenes]
    return {"validation_steps": steps, "loss": float(model._loss(val, scenes))}


def test_nmse(model, protocol: str, data_home=None, split_seed: int = 0) -> float:
    """The paper's NMSE (:func:`crowdnav.metrics.nmse`) of ``model`` on the
    protocol's test windows, as notebook 03 scores it."""
    test, _ = protocol_windows(protocol, data_home, split_seed, parts=("test",))
    return metrics.nmse(test.future, model.predict(test.past, step=test.step))


def train_behavior_cnn(config: BehaviorCNNTraining, data_home=None, out_dir=None,
                       progress: bool = True, force: bool = False) -> dict:
    """Train (or resume) one Behavior-CNN to its stopping rule; write it to ``out_dir``
    (default :func:`~crowdnav.training.manifest.trained_dir`, in the model cache).

    The weights, log and MANIFEST entry go in as one step
    (:func:`~crowdnav.training.manifest.install`); a converged model there is
    replaced by one that is not only with ``force``.

    Returns
    -------
    dict
        Its MANIFEST entry.
    """
    from crowdnav.predictors.behavior_cnn import BehaviorCNN  # torch: seconds to import

    out_dir = Path(out_dir or manifest.trained_dir())
    train, val, digest = protocol_windows(config.protocol, data_home, config.split_seed)
    checkpoint = checkpoint_path(config, digest)
    started = time.perf_counter()
    commit = manifest.current_commit()  # the code that trains, not the code at the end
    model = BehaviorCNN(**config.model_params()).fit_windows(
        train, val, digest=digest, progress=progress, checkpoint=checkpoint,
        max_seconds=config.max_hours * 3600, on_epoch=epoch_log(checkpoint.with_suffix(".csv")))
    return install_trained(
        model, config, out_dir, val=val, digest=digest, commit=commit, checkpoint=checkpoint,
        started=started, command=f"crowdnav train behavior-cnn --protocol '{config.protocol}' "
        f"--seed {config.seed}", check=check_numbers(model, val), kind="behavior-cnn",
        force=force)
