"""What the torch predictors share: one-thread inference, their model files, and
the resumable, early-stopped training loop of Behavior-CNN and SocialGRU.

The loop: epochs in a random order of training units (scenes, windows) drawn
from the run's ``numpy`` generator, a validation loss after every epoch, and
the stopping rule of Prechelt, "Early stopping - but when?" (Neural Networks:
Tricks of the Trade, 1998): stop once the validation loss has not beaten the
best so far by a margin for ``patience`` epochs in a row (*converged*), or at
a cap on epochs or processor time (*not converged*); keep the best epoch's
weights.  The state is saved after every epoch, so a resumed run ends with the
weights of one never interrupted.  What differs between the two networks (the
batches, the margin, the learning-rate schedule) is passed in as data.
"""

from __future__ import annotations

import contextlib
import copy
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import torch
from tqdm.auto import tqdm

from crowdnav import cache
from crowdnav.predictors.base import Predictor

__all__ = ["MARGINS", "Epochs", "Halving", "Plateau", "TorchPredictor", "fit_epochs",
           "one_thread", "start_fit"]


@contextlib.contextmanager
def one_thread():
    """Torch on one thread for the ``with`` block.

    On these small networks a second thread buys little and, beside other
    work on the machine, costs a lot; and one thread gives the same numbers
    wherever it runs.
    """
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(threads)


MARGINS = {
    "relative": lambda loss, best, margin: loss < best * (1 - margin),
    "absolute": lambda loss, best, margin: loss < best - margin,
}
"""Whether a validation loss beats the best by the margin ``min_delta``: as a
fraction of the best, or in the loss's own units (a log-likelihood)."""


@dataclass
class Plateau:
    """An optional :class:`torch.optim.lr_scheduler.ReduceLROnPlateau` stepped
    on each validation loss; the log gains a last ``learning rate`` column
    when there is one, and the checkpoint its state."""

    scheduler: object = None

    def start_epoch(self, state, optimiser) -> None:
        """Nothing: the scheduler holds the rate."""

    def row(self, state, optimiser, epoch, train_loss, val_loss, seconds, cpu) -> dict:
        row = {"epoch": epoch, "train loss": train_loss, "validation loss": val_loss,
               "seconds": seconds, "processor seconds": cpu}
        if self.scheduler is not None:
            row["learning rate"] = optimiser.param_groups[0]["lr"]
        return row

    def validated(self, state, val_loss, improved: bool) -> None:
        if self.scheduler is not None:
            self.scheduler.step(val_loss)

    def initial_state(self, p) -> dict:
        return {}

    def saved(self) -> dict:
        return {"scheduler": None if self.scheduler is None else self.scheduler.state_dict()}

    def restore(self, saved) -> None:
        if self.scheduler is not None:
            self.scheduler.load_state_dict(saved["scheduler"])


@dataclass
class Halving:
    """The rate kept in the training state, halved after every epoch whose
    validation loss does not beat the best by the margin; the log's second
    column."""

    def start_epoch(self, state, optimiser) -> None:
        for group in optimiser.param_groups:
            group["lr"] = state["lr"]

    def row(self, state, optimiser, epoch, train_loss, val_loss, seconds, cpu) -> dict:
        return {"epoch": epoch, "learning rate": state["lr"], "train loss": train_loss,
                "validation loss": val_loss, "seconds": seconds, "processor seconds": cpu}

    def validated(self, state, val_loss, improved: bool) -> None:
        if not improved:
            state["lr"] /= 2

    def initial_state(self, p) -> dict:
        return {"lr": p["lr"]}

    def saved(self) -> dict:
        return {}

    def restore(self, saved) -> None:
        """Nothing: the rate is part of the state."""


@dataclass
class Epochs:
    """One network's part of :func:`fit_epochs`.

    Attributes
    ----------
    optimiser : torch.optim.Optimizer
    n_units : int
        Training units (scenes or windows) an epoch permutes.
    batch_loss : callable
        ``batch_loss(units)``: the loss (a tensor) of a batch of unit indices,
        the next ``batch_size`` of the epoch's order; each is one update.
    validate : callable or None
        The validation loss; None when there is no validation (fixed epochs).
    schedule : Plateau or Halving
    margin : str
        A key of :data:`MARGINS`.
    desc : str
        The progress bar's label.
    """

    optimiser: torch.optim.Optimizer
    n_units: int
    batch_loss: Callable
    validate: Callable | None
    schedule: object = field(default_factory=Plateau)
    margin: str = "relative"
    desc: str = "training"


def start_fit(p: dict, train, val, digest: str) -> tuple[dict, np.random.Generator]:
    """Seed torch with ``p["seed"]`` (before the network is built: its initial
    weights) and return the checkpoint's key and the epochs' generator.

    The key is what a checkpoint must have been written for to be resumed: the
    parameters but the cap on epochs (a capped run resumed with a larger cap
    goes on where it stopped), the numbers of windows and the annotations'
    ``digest``.
    """
    key = {"params": {k: v for k, v in p.items() if k != "epochs"}, "n_windows": len(train),
           "n_val": 0 if val is None else len(val), "annotation_digest": digest}
    torch.manual_seed(p["seed"])
    return key, np.random.default_rng(p["seed"])


def fit_epochs(network, epochs: Epochs, p: dict, key: dict, rng, checkpoint=None,
               max_seconds: float | None = None, on_epoch=None, progress: bool = False) -> dict:
    """Train ``network`` to the stopping rule (module docstring); returns the final state.

    Parameters
    ----------
    network : torch.nn.Module
        Trained in place; left with the best epoch's weights, in eval mode.
    epochs : Epochs
    p : dict
        The model's parameters: ``epochs`` (the cap), ``batch_size``,
        ``patience``, ``min_delta`` and what ``epochs.schedule`` reads.
    key, rng
        From :func:`start_fit`: what the checkpoint must have been written
        for, and the epochs' order (its state is checkpointed).
    checkpoint : path-like, optional
        Where the state is saved after every epoch (atomically) and resumed from.
    max_seconds : float, optional
        Cap on processor time, summed over resumptions.
    on_epoch : callable, optional
        Called with each epoch's log row after its checkpoint is saved.
    progress : bool
        A progress bar over the epochs.
    """
    optimiser, schedule = epochs.optimiser, epochs.schedule
    beats = MARGINS[epochs.margin]
    state = {"best": np.inf, "best_state": None, "stale": 0, "rows": [], "epoch": 0,
             "cpu_seconds": 0.0, "wall_seconds": 0.0, "resumed": 0, "stopped": None,
             **schedule.initial_state(p)}
    saved = cache.load_checkpoint(checkpoint, key)
    if saved is not None:
        network.load_state_dict(saved["network"])
        optimiser.load_state_dict(saved["optimiser"])
        schedule.restore(saved)
        rng.bit_generator.state = saved["rng"]
        torch.set_rng_state(saved["torch_rng"])
        state = {k: saved[k] for k in state}
        state["resumed"] += 1
        if state["stopped"] != "patience":
            state["stopped"] = None
    cpu0 = time.process_time() - state["cpu_seconds"]
    wall0 = time.perf_counter() - state["wall_seconds"]
    bar = tqdm(total=p["epochs"], initial=state["epoch"], desc=epochs.desc,
               disable=not progress)
    previous = torch.are_deterministic_algorithms_enabled()
    torch.use_deterministic_algorithms(True)
    try:
        while state["stopped"] is None:
            if state["epoch"] >= p["epochs"]:
                state["stopped"] = "max epochs"
                break
            if max_seconds is not None and time.process_time() - cpu0 >= max_seconds:
                state["stopped"] = "time cap"
                break
            schedule.start_epoch(state, optimiser)
            network.train()
            order = rng.permutation(epochs.n_units)
            losses = []
            for k in range(0, len(order), p["batch_size"]):
                loss = epochs.batch_loss(order[k : k + p["batch_size"]])
                optimiser.zero_grad()
                loss.backward()
                optimiser.step()
                losses.append(loss.item())
            val_loss = epochs.validate() if epochs.validate is not None else np.nan
            state["epoch"] += 1
            state["cpu_seconds"] = time.process_time() - cpu0
            state["wall_seconds"] = time.perf_counter() - wall0
            row = schedule.row(state, optimiser, state["epoch"], float(np.mean(losses)),
                               val_loss, state["wall_seconds"], state["cpu_seconds"])
            state["rows"].append(row)
            if epochs.validate is not None:
                improved = beats(val_loss, state["best"], p["min_delta"])
                state["stale"] = 0 if improved else state["stale"] + 1
                schedule.validated(state, val_loss, improved)
                if val_loss < state["best"]:
                    state["best"] = val_loss
                    state["best_state"] = copy.deepcopy(network.state_dict())
                if state["stale"] >= p["patience"]:
                    state["stopped"] = "patience"
            if checkpoint is not None:
                cache.save_checkpoint({
                    **key, **state, "network": network.state_dict(),
                    "optimiser": optimiser.state_dict(), "rng": rng.bit_generator.state,
                    **schedule.saved(), "torch_rng": torch.get_rng_state()}, checkpoint)
            bar.update(1)
            bar.set_postfix(val=f"{val_loss:.4g}", stale=state["stale"])
            if on_epoch is not None:
                on_epoch(row)
    finally:
        bar.close()
        torch.use_deterministic_algorithms(previous)
    return state


class TorchPredictor(Predictor):
    """A predictor whose model is one torch network, ``self.network``: the end of
    its training (:meth:`_finish_fit`) and its model file (:meth:`save`,
    :meth:`_from_file`).  Subclasses set :attr:`model_format`."""

    model_format: int = 0
    """The saved weights' format; a file of another is refused and retrained."""

    def _finish_fit(self, state: dict, p: dict, validated: bool, n_windows: int, digest: str,
                    **extra) -> None:
        """Keep the best epoch, the log (``history``) and the metadata of a training
        :func:`fit_epochs` ended in ``state``; ``extra`` items follow ``n_windows``."""
        if state["best_state"] is not None:
            self.network.load_state_dict(state["best_state"])
        self.network.eval()
        rows = state["rows"]
        self.history = pd.DataFrame(rows)
        self._fitted = True
        best_epoch = (int(np.nanargmin([r["validation loss"] for r in rows])) + 1
                      if validated and rows else len(rows))
        self.metadata = {"format": self.model_format, "params": dict(p),
                         "torch": str(torch.__version__), "n_windows": n_windows, **extra,
                         "annotation_digest": digest,
                         "fit_seconds": state["wall_seconds"],
                         "processor_seconds": state["cpu_seconds"],
                         "epochs_run": len(rows), "best_epoch": best_epoch,
                         "best_validation_loss": float(state["best"]),
                         "stopped": state["stopped"],
                         "converged": state["stopped"] == "patience",
                         "resumed": state["resumed"]}

    def _saved_history(self):
        """The log as the model file keeps it (plain values)."""
        return None if self.history is None else self.history.to_dict("list")

    def save(self, path) -> Path:
        """Tensors and plain values only, so that ``torch.load(weights_only=True)``
        reads it back."""
        self._check_fitted()
        return cache.save_model(path, self.metadata, torch.save,
                                state_dict=self.network.state_dict(),
                                history=self._saved_history())

    @classmethod
    def _from_file(cls, path, expect: dict | None = None, **runtime):
        """The model :meth:`save` wrote at ``path`` (read with ``weights_only=True``),
        built with the ``runtime`` parameters; refused (``ValueError``) when its
        format or any ``expect``-ed metadata differ, so that it is retrained."""
        saved, meta = cache.load_model(path, cache.load_torch)
        if meta.get("format") != cls.model_format:
            raise ValueError(f"{path}: model format {meta.get('format')!r}, expected "
                             f"{cls.model_format}; retrain it")
        cache.check_metadata(path, meta, expect)
        model = cls(**meta["params"], **runtime)
        model.network.load_state_dict(saved["state_dict"])
        model.network.eval()
        model.metadata, model._fitted = meta, True
        model.history = pd.DataFrame(saved["history"]) if saved.get("history") else None
        return model
