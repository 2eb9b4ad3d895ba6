"""``SocialGRU`` trained to its stopping rule, and its occupancy threshold chosen.

The sequence predictor of :mod:`crowdnav.predictors.social_gru` on notebook
03's protocols: every training window, the validation windows for early
stopping, the histories and pooling grids read off the whole annotated
recording (up to each window's current step only).  Resumable as
:mod:`crowdnav.training.behavior_cnn` is: the state is saved in the model
cache after every epoch and the same call continues from there.

The occupancy threshold ``tau`` of the pinned models is chosen by D* Lite on
validation episodes (:mod:`crowdnav.training.occupancy_threshold`);
:func:`choose_tau` is the quicker screen by the cells it gets wrong on the
validation window.  Neither sees the held-out test window.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from crowdnav import cache, data, metrics, results, sim, splits
from crowdnav.predictors import Perfect
from crowdnav.training import manifest
from crowdnav.training.behavior_cnn import PROTOCOLS, protocol_windows
from crowdnav.training.torch_runs import check_caps, checkpoint_path, epoch_log, install_trained

__all__ = ["ERRORS", "TAUS", "SocialGRUTraining", "TauRule", "across_seeds", "choose_tau",
           "pinned_seeds", "pinned_social_gru", "recording", "seed_predictions",
           "sharing_errors", "tau_sweep", "train_social_gru"]


@dataclass(frozen=True)
class SocialGRUTraining:
    """Everything that decides a SocialGRU training run (also its cache key).

    Attributes
    ----------
    protocol : str
        ``"random split"`` or ``"time split"`` (notebook 03).
    hidden, pool_embed, batch_size, lr, seed
        As :class:`~crowdnav.predictors.social_gru.SocialGRU`.
    patience, min_delta
        The stopping rule: the learning rate halves after every epoch whose
        validation loss does not beat the best by ``min_delta``; ``patience``
        such epochs in a row stop the run; the best epoch is kept.
    max_epochs, max_hours
        The caps (processor time, one thread, over resumptions): a run
        stopped by either is not converged.
    """

    protocol: str = "time split"
    hidden: int = 64
    pool_embed: int = 32
    batch_size: int = 256
    lr: float = 2e-3
    patience: int = 3
    min_delta: float = 0.002
    max_epochs: int = 30
    max_hours: float = 1.0
    seed: int = 0

    def __post_init__(self):
        if self.protocol not in PROTOCOLS:
            raise ValueError(f"protocol must be one of {PROTOCOLS}, got {self.protocol!r}")
        check_caps(self.patience, self.max_epochs, self.max_hours)

    @property
    def name(self) -> str:
        """The model's name in ``models/``."""
        return f"social_gru_{self.protocol.replace(' ', '_')}_seed{self.seed}"

    def model_params(self) -> dict:
        return {"hidden": self.hidden, "pool_embed": self.pool_embed, "epochs": self.max_epochs,
                "batch_size": self.batch_size, "lr": self.lr, "patience": self.patience,
                "min_delta": self.min_delta, "seed": self.seed}


def recording(data_home=None):
    """What the histories are read from: every annotated trajectory, gap-filled
    (the replayed scene's pedestrians, :func:`crowdnav.sim.load_scene`)."""
    return data.load_grand_central(data_home, min_length=1)


SPLIT_SEED = 0
"""The random split's seed: notebook 03's."""

CHECK_WINDOWS = 2048
"""Validation windows (the first) whose loss the MANIFEST records as a check."""


def check_numbers(model, val, rec) -> dict:
    """The loss of ``model`` on the first :data:`CHECK_WINDOWS` validation windows."""
    from crowdnav.predictors.social_gru import Recording

    part = val.subset(np.arange(min(CHECK_WINDOWS, len(val))))
    return {"n_windows": len(part), "loss": float(model._loss(model._arrays(part, Recording(rec)
                                                                            )))}


def train_social_gru(config: SocialGRUTraining, data_home=None, out_dir=None,
                     progress: bool = True, force: bool = False) -> dict:
    """Train (or resume) one SocialGRU to its stopping rule; write it to ``out_dir``
    (default :func:`~crowdnav.training.manifest.trained_dir`, in the model cache),
    the weights, log and MANIFEST entry as one step; a converged model there is
    replaced by one that is not only with ``force``.

    Returns
    -------
    dict
        Its MANIFEST entry.
    """
    from crowdnav.predictors.social_gru import Recording, SocialGRU  # torch: seconds

    out_dir = Path(out_dir or manifest.trained_dir())
    cache.check_writable_dir(out_dir, "the output folder")  # now, not after the training
    # Notebook 03's split (seed 0) for every seed: the seeds differ in the network's
    # start and the order of the batches, and are tested on the same windows.
    train, val, digest = protocol_windows(config.protocol, data_home, SPLIT_SEED)
    rec = recording(data_home)
    checkpoint = checkpoint_path(config, digest)
    started = time.perf_counter()
    commit = manifest.current_commit()
    model = SocialGRU(**config.model_params()).fit_windows(
        train, val, Recording(rec), digest=digest, progress=progress, checkpoint=checkpoint,
        max_seconds=config.max_hours * 3600, on_epoch=epoch_log(checkpoint.with_suffix(".csv")))
    return install_trained(
        model, config, out_dir, val=val, digest=digest, commit=commit, checkpoint=checkpoint,
        started=started, command=f"python -m crowdnav.training.social_gru --protocol "
        f"'{config.protocol}' --seed {config.seed}", check=check_numbers(model, val, rec),
        kind="social-gru", force=force)


TAUS = tuple(np.round(np.arange(0.05, 0.96, 0.05), 2))
"""The thresholds swept."""


@dataclass(frozen=True)
class TauRule:
    """How ``tau`` is chosen on validation: the threshold of the least cost of
    the cells it gets wrong at ``t+1``, ``miss`` for each occupied cell left
    unmarked and ``false_alarm`` for each empty cell marked.

    Equal costs (the default) follow notebook 05's noisy-oracle sweep, where
    false alarms cost D* Lite about as much as misses; for calibrated chances
    their least cost lies at ``tau = 0.5``.
    """

    miss: float = 1.0
    false_alarm: float = 1.0

    def cost(self, sweep: pd.DataFrame) -> pd.Series:
        hits = sweep["hit rate"] * sweep["occupied per step"]
        return (self.miss * (sweep["occupied per step"] - hits)
                + self.false_alarm * (sweep["marked per step"] - hits))

    def choose(self, sweep: pd.DataFrame) -> float:
        return float(sweep["tau"].iloc[int(np.argmin(self.cost(sweep).to_numpy()))])


def tau_sweep(model, scene, steps, taus=TAUS, ahead: int = 1) -> pd.DataFrame:
    """Hit rate and false alarms at ``t+ahead`` of ``model`` thresholded at each
    of ``taus``, against :class:`~crowdnav.predictors.Perfect`'s occupancy, over
    ``steps``: the measure of :func:`crowdnav.results.occupancy_agreement`."""
    truth = np.unpackbits(Perfect().fit(scene.trajectories).occupancy_table(scene, steps),
                          axis=1).reshape(len(steps), 5, -1)[:, ahead - 1].astype(bool)
    taus = np.asarray(taus, dtype=np.float64)
    hits = np.zeros(len(taus))
    marked = np.zeros(len(taus))
    for lo, p in model.probability_table(scene, steps):
        layer = p[:, ahead - 1].reshape(len(p), -1)
        o = truth[lo:lo + len(p)]
        for i, tau in enumerate(taus):
            f = layer >= tau
            hits[i] += (f & o).sum()
            marked[i] += f.sum()
    occupied = truth.sum()
    return pd.DataFrame({"tau": taus, "hit rate": hits / occupied,
                         "false alarms": np.where(marked > 0, (marked - hits) / np.maximum(
                             marked, 1), np.nan),
                         "marked per step": marked / len(steps),
                         "occupied per step": occupied / len(steps)})


def validation_steps(data_home=None) -> np.ndarray:
    """The time split's validation window, as steps."""
    window = splits.time_split(data_home).window("val")
    return np.arange(window[0], window[1])


def choose_tau(model, scene=None, data_home=None, rule: TauRule = TauRule()) -> tuple:
    """``tau`` by ``rule`` on the validation window; returns it and the sweep."""
    scene = scene or sim.load_scene(data_home)
    if model._recording is None:
        model.observe(scene.trajectories)
    sweep = tau_sweep(model, scene, validation_steps(data_home))
    return rule.choose(sweep), sweep


def pinned_social_gru(protocol: str = "time split", seed: int = 0, scene=None,
                      tau: float | None = None, models_dir=None):
    """The pinned SocialGRU of ``models/`` (sha256 checked), observing ``scene``'s
    recording when one is given."""
    from crowdnav.predictors.social_gru import SocialGRU

    name = SocialGRUTraining(protocol=protocol, seed=seed).name
    model = SocialGRU.load(manifest.verify_file(name, models_dir), tau=tau)
    model.metadata["training"] = (
        f"{'converged' if model.metadata['converged'] else 'not converged'}, epoch "
        f"{model.metadata['best_epoch']} of {model.metadata['epochs_run']}")
    return model.observe(None if scene is None else scene.trajectories)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="Train SocialGRU to its stopping rule.")
    parser.add_argument("--protocol", default="time split", choices=PROTOCOLS)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--max-hours", type=float, default=1.0)
    parser.add_argument("--max-epochs", type=int, default=30)
    parser.add_argument("--hidden", type=int, default=64)
    parser.add_argument("--out", default=None,
                        help="folder for the model (default: trained/ in the model cache; "
                        "models/ only when named)")
    parser.add_argument("--force", action="store_true",
                        help="replace a converged model there with one that is not")
    args = parser.parse_args(argv)
    try:
        config = SocialGRUTraining(protocol=args.protocol, seed=args.seed, hidden=args.hidden,
                                   max_hours=args.max_hours, max_epochs=args.max_epochs)
        item = train_social_gru(config, out_dir=args.out, progress=False, force=args.force)
    except ValueError as err:  # bad settings, an unwritable --out, a refused install
        parser.exit(2, f"{parser.prog}: error: {err}\n")
    print(config.name, item["stopped"], f"{item['processor_seconds'] / 60:.1f} processor-min")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())


ERRORS = ("NMSE (paper formula)", "ADE (px)", "FDE (px)")
"""The errors notebook 03 gives across seeds."""


def pinned_seeds(kind: str, protocol: str, models_dir=None) -> dict:
    """The pinned seeds of ``kind`` ("social-gru" or "behavior-cnn") for
    ``protocol``: seed to MANIFEST name, those ``models/`` holds."""
    prefix = f"{kind.replace('-', '_')}_{protocol.replace(' ', '_')}_seed"
    found = {}
    for name in manifest.read_manifest(models_dir):
        if name.startswith(prefix) and name[len(prefix):].isdigit():
            found[int(name[len(prefix):])] = name
    return dict(sorted(found.items()))


def seed_predictions(test, protocol: str, seen, models_dir=None) -> dict:
    """Every pinned SocialGRU and Behavior-CNN seed's forecasts of ``test``'s windows
    (label ``"<model> seed<S>"``); ``seen`` is the recording SocialGRU reads its
    histories from (:func:`recording`)."""
    from crowdnav.predictors.behavior_cnn import BehaviorCNN

    preds = {}
    for seed in pinned_seeds("social-gru", protocol, models_dir):
        model = pinned_social_gru(protocol, seed, models_dir=models_dir).observe(seen)
        preds[f"SocialGRU seed{seed}"] = model.predict(test.past, ped_id=test.ped_id,
                                                       step=test.step)
    for seed, name in pinned_seeds("behavior-cnn", protocol, models_dir).items():
        cnn = BehaviorCNN.load(manifest.verify_file(name, models_dir))
        preds[f"BehaviorCNN seed{seed}"] = cnn.predict(test.past, ped_id=test.ped_id,
                                                       step=test.step)
    return preds


def across_seeds(errors: pd.DataFrame) -> pd.DataFrame:
    """Notebook 03's error rows (``protocol``, ``predictor``, :data:`ERRORS`) of
    models with seeds (``"<model> seed<S>"``) as mean, lowest and highest over the
    seeds, the others as they are (one seed); columns as
    :func:`crowdnav.results.across_seeds`."""

    frame = errors.assign(model=errors["predictor"].str.replace(r" seed\d+$", "", regex=True))
    frame.index = frame["protocol"] + " | " + frame["predictor"]
    groups = {(protocol, model): list(part.index)
              for (protocol, model), part in frame.groupby(["protocol", "model"], sort=False)}
    table = results.across_seeds(frame, {f"{p} | {m}": labels
                                         for (p, m), labels in groups.items()}, ERRORS)
    table.index = pd.MultiIndex.from_tuples(list(groups), names=["protocol", "predictor"])
    return table


def sharing_errors(test, predictions: dict, shared) -> pd.DataFrame:
    """ADE and FDE of each predictor over the windows whose pedestrian shares its
    current cell (``shared``) and over the others."""

    rows = []
    for name, pred in predictions.items():
        for label, mask in (("shares its cell", shared), ("alone in its cell", ~shared)):
            rows.append({"predictor": name, "windows": label, "n": int(mask.sum()),
                         "ADE (px)": metrics.ade(test.future[mask], pred[mask]),
                         "FDE (px)": metrics.fde(test.future[mask], pred[mask])})
    return pd.DataFrame(rows)
