"""The learned models a run uses: the pinned ones of ``models/``, or retrained ones.

``crowdnav train`` trains Behavior-CNN and Grid-SA-CADRL to their stopping
rules and commits them to ``models/`` with a MANIFEST
(:mod:`crowdnav.training.manifest`).  A run of the notebooks loads those by
default, each checked against its sha256 first.  With ``retrain`` it trains
them again at the run's own budget (notebook 03's four epochs; 1000 and
4000 PPO episodes, one seed) into the model cache, never over ``models/``,
and says so in every label.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import pandas as pd

from crowdnav import experiment
from crowdnav.training import manifest

__all__ = ["GridModels", "behavior_cnns", "grid_sacadrl", "pinned_behavior_cnn"]


def pinned_behavior_cnn(protocol: str = "time split", models_dir=None):
    """The pinned Behavior-CNN of a protocol, its sha256 checked."""
    from crowdnav.predictors import BehaviorCNN  # torch

    name = "behavior_cnn_" + protocol.replace(" ", "_")
    model = BehaviorCNN.load(manifest.verify_file(name, models_dir))
    model.metadata["training"] = training_label(manifest.read_manifest(models_dir)[name])
    return model


def training_label(item: dict) -> str:
    """How a pinned model was trained, in a few words (for tables and figures)."""
    stopped = item["stopped"]
    where = (f"epoch {stopped['best_epoch']} of {stopped['epoch']}" if "epoch" in stopped
             else f"{stopped['episodes']} episodes")
    state = "converged" if stopped["converged"] else f"not converged ({stopped['reason']})"
    return f"{state}, {where}"


def behavior_cnns(windows: dict, params: dict, seed: int = 0, smoke: bool = False,
                  digest: str = "", n_jobs: int = 1, retrain: bool = False):
    """Notebook 03's Behavior-CNN per protocol: pinned, or (``retrain``) trained
    again at ``params``' budget in the background
    (:func:`crowdnav.experiment.start_behavior_cnns`).  Either way the result
    comes from ``.result()``."""
    if retrain:
        return experiment.start_behavior_cnns(windows, params, seed, smoke, digest, n_jobs)
    return _Loaded({name: pinned_behavior_cnn(name) for name in windows})


class _Loaded:
    """Pinned models, with the ``result()`` of a training in the background."""

    def __init__(self, models: dict):
        self._models = models

    def result(self) -> dict:
        return dict(self._models)


@dataclass
class GridModels:
    """The Grid-SA-CADRL policies of a run.

    Attributes
    ----------
    policies : dict
        Label -> policy: per seed, the policy trained to its stopping rule and
        the paper-budget snapshot (pinned), or the two budgets of a retrained run.
    slugs : dict
        Label -> a short file-name-safe name (for the records' CSV).
    groups : dict
        Group label -> the labels of its seeds (``converged`` and the
        paper's budget).
    logs : dict
        Seed -> its training log (one row per validation).
    stopped : dict
        Seed -> where and why its training stopped.
    paper_budget : int
    training : str
        ``"pinned"`` or ``"retrained"``.
    """

    policies: dict
    slugs: dict
    groups: dict
    logs: dict
    stopped: dict = field(default_factory=dict)
    paper_budget: int = 1000
    training: str = "pinned"


def _pinned_grid(models_dir=None) -> GridModels:
    from crowdnav.policies.grid_cadrl import GridSACADRLPolicy

    entries = manifest.read_manifest(models_dir)
    seeds = sorted(item["seed"] for name, item in entries.items()
                   if item.get("kind") == "grid-sacadrl" and name.endswith(f"seed{item['seed']}"))
    if not seeds:
        raise manifest.ModelFileError(
            "models/MANIFEST lists no Grid-SA-CADRL: train it with `crowdnav train "
            "grid-sacadrl` or run `crowdnav reproduce --retrain`")
    folder = manifest.default_models_dir() if models_dir is None else models_dir
    policies, slugs, logs, stopped = {}, {}, {}, {}
    converged, budget = [], []
    paper = 1000
    for seed in seeds:
        name = f"grid_sacadrl_seed{seed}"
        final = GridSACADRLPolicy.load(manifest.verify_file(name, models_dir))
        snap_name = f"{name}_{paper}"
        snapshot = GridSACADRLPolicy.load(manifest.verify_file(snap_name, models_dir))
        stopped[seed] = entries[name]["stopped"]
        state = "converged" if stopped[seed]["converged"] else "NOT converged"
        label = (f"Grid-SA-CADRL, {state} at {stopped[seed]['episodes']} episodes, "
                 f"seed {seed}")
        snap_label = f"Grid-SA-CADRL, {paper} episodes (the paper's budget), seed {seed}"
        policies[label], slugs[label] = final, f"Grid-SA-CADRL-final-seed{seed}"
        policies[snap_label], slugs[snap_label] = snapshot, f"Grid-SA-CADRL-{paper}-seed{seed}"
        converged.append(label)
        budget.append(snap_label)
        logs[seed] = pd.read_csv(folder / entries[name]["log"])
    k = len(seeds)
    groups = {f"Grid-SA-CADRL, trained to its stopping rule ({k} seeds)": converged,
              f"Grid-SA-CADRL, {paper} episodes, the paper's budget ({k} seeds)": budget}
    return GridModels(policies, slugs, groups, logs, stopped, paper, "pinned")


def grid_sacadrl(scene, smoke: bool = False, seed: int = 0, data_home=None,
                 retrain: bool = False) -> GridModels:
    """Notebook 04's Grid-SA-CADRL policies: pinned, or (``retrain``) trained
    again at the run's budgets (:func:`crowdnav.experiment.grid_sacadrl`)."""
    if not retrain:
        return _pinned_grid()
    policies, log, _ = experiment.grid_sacadrl(scene, smoke, seed, data_home)
    first, last = experiment.GRID_SACADRL_BUDGETS[bool(smoke)]
    scale = "smoke" if smoke else "this run's"
    labels = {n: f"Grid-SA-CADRL, {n} episodes (retrained, {scale} budget), seed {seed}"
              for n in (first, last)}
    return GridModels({labels[n]: policies[n] for n in (last, first)},
                      {labels[n]: f"Grid-SA-CADRL-{n}-retrained" for n in (last, first)},
                      {f"Grid-SA-CADRL, {last} episodes, retrained (1 seed)": [labels[last]],
                       f"Grid-SA-CADRL, {first} episodes, retrained (1 seed)": [labels[first]]},
                      {seed: log}, {seed: {"episodes": last, "reason": f"{scale} budget",
                                           "converged": False}}, first, "retrained")
