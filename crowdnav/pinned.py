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

__all__ = ["ROBOT_NAMES", "GridModels", "behavior_cnns", "grid_sacadrl", "is_pinned",
           "pinned_behavior_cnn", "pinned_robots"]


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


ROBOT_NAMES = {"grid-sacadrl": "Grid-SA-CADRL", "ego-grid": "Ego-grid PPO (not in the paper)"}
"""How tables name each pinned RL robot."""


def is_pinned(kind: str, models_dir=None) -> bool:
    """Whether the MANIFEST lists any seed of the RL robot ``kind``."""
    return any(item.get("kind") == kind for item in manifest.read_manifest(models_dir).values())


def pinned_robots(kind: str = "grid-sacadrl", models_dir=None,
                  snapshots: bool = True) -> GridModels:
    """Every pinned seed of an RL robot (``kind`` as in the MANIFEST), its sha256
    checked: the policy trained to its stopping rule and (``snapshots``) the
    one at the paper's budget of 1000 episodes."""
    from crowdnav.training.ppo import ROBOTS

    display, prefix = ROBOT_NAMES[kind], kind.replace("-", "_")
    entries = manifest.read_manifest(models_dir)
    seeds = sorted(item["seed"] for name, item in entries.items()
                   if item.get("kind") == kind and name == f"{prefix}_seed{item['seed']}")
    if not seeds:
        raise manifest.ModelFileError(
            f"models/MANIFEST lists no {display}: train it with `crowdnav train {kind}` "
            "or run `crowdnav reproduce --retrain`")
    load = ROBOTS[kind].code.POLICY.load
    folder = manifest.default_models_dir() if models_dir is None else models_dir
    policies, slugs, logs, stopped = {}, {}, {}, {}
    final_labels, budget_labels = [], []
    slug = display.split(" (")[0].replace(" ", "-")
    for seed in seeds:
        name = f"{prefix}_seed{seed}"
        paper = entries[name]["settings"]["paper_budget"]
        stopped[seed] = entries[name]["stopped"]
        state = "converged" if stopped[seed]["converged"] else "NOT converged"
        label = f"{display}, {state} at {stopped[seed]['episodes']} episodes, seed {seed}"
        policies[label] = load(manifest.verify_file(name, models_dir))
        slugs[label] = f"{slug}-final-seed{seed}"
        final_labels.append(label)
        if snapshots:
            snap = f"{display}, {paper} episodes (the paper's budget), seed {seed}"
            policies[snap] = load(manifest.verify_file(f"{name}_{paper}", models_dir))
            slugs[snap] = f"{slug}-{paper}-seed{seed}"
            budget_labels.append(snap)
        logs[seed] = pd.read_csv(folder / entries[name]["log"])
    k = f"{len(seeds)} seed" + ("s" if len(seeds) > 1 else "")
    groups = {f"{display}, trained to its stopping rule ({k})": final_labels}
    if snapshots:
        groups[f"{display}, {paper} episodes, the paper's budget ({k})"] = budget_labels
    return GridModels(policies, slugs, groups, logs, stopped, paper, "pinned")


def grid_sacadrl(scene, smoke: bool = False, seed: int = 0, data_home=None,
                 retrain: bool = False) -> GridModels:
    """Notebook 04's Grid-SA-CADRL policies: pinned, or (``retrain``) trained
    again at the run's budgets (:func:`crowdnav.experiment.grid_sacadrl`)."""
    if not retrain:
        return pinned_robots("grid-sacadrl")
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
